//! A chordal bound on any metric source (`adapt --hausd D`, MMG3D's `-hausd`): near a curved
//! face the desired size is at most what keeps a boundary triangle within `D` of the face.
//!
//! A chord of length `a` across a surface of curvature `k` leaves it by about `k a² / 8` at
//! its mid-point, and an equilateral triangle of side `a` by `k a² / 6` at its centroid. An
//! adapted edge may be `L_up` times its desired size `h` (default √2), so the centroid stays
//! within `D` when `h ≤ √(6 D / k) / L_up`. At a point `x` whose nearest curved face point `p`
//! (the faces of [`CurvedFaces`], through [`CurvedFaces::nearest_point`]) has largest
//! |principal curvature| `k` and lies `d` away, the bound is
//!
//! ```text
//! h_c(x) = √(6 D / k) / L_up + GROWTH · d
//! ```
//!
//! isotropic, intersected with the source's metric (the smaller size in every direction):
//! exact on the wall, graded linearly into the volume. Edges' own curvature (a curved
//! outline of a planar face) is not measured: such an edge is bounded only through the
//! curved faces it borders. Model units throughout.

use super::{CurvedFaces, Metric, MetricSource, SourceError};
use crate::mesh::Mesh;
use cadapt_geometry::GeometricModel;
use glam::DVec3;

/// How fast the chordal size grows away from the curved faces (size per distance): sizes
/// of neighbouring tets then differ by about this factor plus one, MMG3D's default
/// gradation 1.3.
pub const GROWTH: f64 = 0.3;

/// Why the chordal bound `hausd` cannot be used, naming it `{prefix}hausd` (`--` on the
/// command line): it must be a positive, finite number of model units.
pub fn check_hausd(hausd: f64, prefix: &str) -> Result<(), String> {
    if hausd.is_finite() && hausd > 0.0 {
        Ok(())
    } else {
        Err(format!(
            "{prefix}hausd {hausd} must be a positive number of model units"
        ))
    }
}

/// A source whose sizes near curved faces keep boundary triangles within `hausd` of them.
pub struct Chordal<'s, 'm> {
    inner: Box<dyn MetricSource + 's>,
    faces: CurvedFaces<'m>,
    hausd: f64,
    l_up: f64,
}

impl<'s, 'm> Chordal<'s, 'm> {
    /// Bound `inner` by the chordal deviation `hausd` (model units, positive and finite)
    /// from `model`'s curved faces, for edges up to `l_up` times their desired size.
    pub fn new(
        inner: Box<dyn MetricSource + 's>,
        model: &'m dyn GeometricModel,
        hausd: f64,
        l_up: f64,
    ) -> Result<Self, SourceError> {
        let bad = |why: String| SourceError::BadSpec {
            spec: format!("{} --hausd {hausd}", inner.describe()),
            why,
        };
        check_hausd(hausd, "--").map_err(bad)?;
        let faces = CurvedFaces::of(model).map_err(|e| bad(format!("the model: {e}")))?;
        Ok(Chordal {
            inner,
            faces,
            hausd,
            l_up,
        })
    }

    /// How many curved faces the bound measures curvature on (0: it changes nothing).
    pub fn curved_faces(&self) -> usize {
        self.faces.faces().len()
    }

    /// The chordal size bound at `x` (model units; infinite away from every curved face or
    /// where the curvature is zero).
    pub fn size_at(&self, x: DVec3) -> f64 {
        let Some(foot) = self.faces.nearest_point(x) else {
            return f64::INFINITY;
        };
        let k = self
            .faces
            .model()
            .curvature(foot.face, foot.params)
            .map(|c| c[0].abs().max(c[1].abs()))
            .unwrap_or(self.faces.max_curvature());
        if !(k.is_finite() && k > 0.0) {
            return f64::INFINITY;
        }
        (6.0 * self.hausd / k).sqrt() / self.l_up + GROWTH * foot.distance
    }

    /// `m` intersected with the bound at `x`.
    fn bound(&self, x: DVec3, m: Metric) -> Metric {
        let h = self.size_at(x);
        if !h.is_finite() {
            return m;
        }
        let l = 1.0 / (h * h);
        // Only where the bound asks for more than `m` in some direction.
        if m.eigen().values.iter().all(|v| *v >= l) {
            return m;
        }
        m.intersect(&Metric([l, 0.0, l, 0.0, 0.0, l]))
    }
}

impl MetricSource for Chordal<'_, '_> {
    fn describe(&self) -> String {
        format!("{} --hausd {}", self.inner.describe(), self.hausd)
    }
    fn vertex_metrics(&self, mesh: &Mesh) -> Result<Vec<Metric>, SourceError> {
        use rayon::prelude::*;
        let mut ms = self.inner.vertex_metrics(mesh)?;
        ms.par_iter_mut().enumerate().for_each(|(i, m)| {
            let v = crate::mesh::VertId::from_idx(i);
            if mesh.is_vert_alive(v) {
                *m = self.bound(mesh.coord(v), *m);
            }
        });
        Ok(ms)
    }
    fn new_vertex(&self, x: DVec3, parents: &[(Metric, f64)]) -> Metric {
        self.bound(x, self.inner.new_vertex(x, parents))
    }
    fn is_analytic(&self) -> bool {
        self.inner.is_analytic()
    }
    fn warnings(&self) -> Vec<String> {
        let mut w = self.inner.warnings();
        if self.faces.faces().is_empty() {
            w.push(format!(
                "--hausd {}: the model has no curved face, so the chordal bound changes nothing",
                self.hausd
            ));
        }
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::Isotropic;
    use cadapt_geometry::occt::OccModel;

    #[test]
    fn the_bound_follows_the_curvature_and_grows_away_from_the_face() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("models/cube_hole/cube_hole.step");
        let model = OccModel::load(&path).unwrap();
        let iso = Box::new(Isotropic::new(0.1).unwrap());
        let c = Chordal::new(iso, &model, 1e-3, 2f64.sqrt()).unwrap();
        // cube_hole: the unit cube less a cylinder of radius 0.25 along z through its centre.
        let on_wall = DVec3::new(0.5 + 0.25, 0.5, 0.5);
        let want = (6.0 * 1e-3 * 0.25f64).sqrt() / 2f64.sqrt();
        assert!(
            (c.size_at(on_wall) - want).abs() < 1e-6 * want,
            "{}",
            c.size_at(on_wall)
        );
        let away = DVec3::new(0.5 + 0.35, 0.5, 0.5);
        assert!((c.size_at(away) - (want + GROWTH * 0.1)).abs() < 1e-6);
        // Where the bound is finer than the source, it wins; where coarser (0.156 at the
        // corner below), the source.
        let m = c.new_vertex(on_wall, &[]);
        let sizes = m.eigen().values.map(|l| 1.0 / l.sqrt());
        assert!(sizes.iter().all(|h| (h - want).abs() < 1e-6), "{sizes:?}");
        let far = DVec3::new(0.98, 0.98, 0.5);
        let m = c.new_vertex(far, &[]);
        let sizes = m.eigen().values.map(|l| 1.0 / l.sqrt());
        assert!(sizes.iter().all(|h| (h - 0.1).abs() < 1e-9), "{sizes:?}");
        assert!(Chordal::new(Box::new(Isotropic::new(0.2).unwrap()), &model, 0.0, 1.4).is_err());
    }
}
