//! A chordal bound on any metric source (`adapt --hausd`, MMG3D's `-hausd`): near a curved
//! face the desired size is at most what keeps a boundary triangle within a deviation `D` of
//! the face.
//!
//! A chord of length `a` across a surface of curvature `k` leaves it by about `k a² / 8` at
//! its mid-point, and an equilateral triangle of side `a` by `k a² / 6` at its centroid. An
//! adapted edge may be `L_up` times its desired size `h` (default √2), so the centroid stays
//! within `D` when `h ≤ √(6 D / k) / L_up`. At a point `x`, over the closest points `p_f` of
//! each curved face `f` (the faces of [`CurvedFaces`]), with largest |principal curvature|
//! `k_f` there and `d_f = |x − p_f|`, the bound is
//!
//! ```text
//! h_c(x) = min_f  √(6 D(k_f) / k_f) / L_up + GROWTH · d_f
//! ```
//!
//! (found by branch and bound, [`CurvedFaces::min_over_faces`]: a small hole just beyond a
//! large cylinder still bounds the sizes around it), isotropic, intersected with the source's metric (the smaller size in every direction):
//! exact on the wall, graded linearly into the volume. `D(k)` is [`ChordalBound::deviation`]:
//! a fixed `D` (`--hausd D`, model units), or by default `ε / k`, a fraction `ε` of the local
//! radius of curvature ([`ChordalBound::DEFAULT`], `ε` = [`DEFAULT_RELATIVE`]).
//!
//! Why the relative default is safe for volumes: with `D = ε R` the longest allowed chord is
//! `a = L_up h = √(6 ε) R`, and a polygon of chords `a` inscribed in a circle of radius `R`
//! misses `a² / (6 R²) = ε` of its area. A cylinder, bolt or hole of any radius, however much
//! smaller than the requested size (down to the floor below), keeps its cross-section within
//! `ε` (0.5 %), where a fixed `D` either leaves a small feature a prism or refines the large
//! ones for nothing. It asks for `√(6 ε) / L_up ≈ 0.12 R` on the wall (about 51 edges round
//! a full circle), and nothing on planes. It stops at [`RELATIVE_FLOOR`] of the model's size
//! ([`ChordalBound::for_model`]), which is what keeps a cone's tip from asking for sizes
//! without limit; where the curvature is undefined (a pole) the point takes twice its
//! face's sampled largest (the peak the branch and bound assumes). Elsewhere a point's own
//! curvature counts even past that peak: a cap there let one triangle per model cut up to
//! 1.2 × the bound (Kurbelwelle's cone tip, which passes `check --hausd auto` without it).
//! Along a curved model edge (its curve sampled, [`super::curved_edges`]) the size along
//! the tangent keeps its segments' sag `k L² / 8` within the bound too: an edge can bend
//! more than the faces it bounds (a curved outline of a planar face, or mambo's and
//! Zylkopf's edges at twice their faces' curvature); a relative deviation there is taken at
//! the larger of the edge's and its faces' curvature, as `check` measures the segment
//! against the face. Along each face the sizes are graded too ([`AlongFace`]): at most a
//! dense sample's own size plus [`GROWTH`] times the distance to it, so that a triangle
//! whose vertices sit where a B-spline face is flat cannot span the peak between them.
//! Those dense samples count a face's curvature up to `DENSE_PEAK` times its coarse
//! sampling's largest: a strip's true peak and a singular point's unbounded one look alike
//! here. Where a face peaks past that, the driver's chord feedback ([`crate::adapt`],
//! [`super::SizeSpots`]) measures the triangles of the adapted boundary and asks finer sizes
//! around those still past the bound. Model units throughout.

use super::along_face::AlongFace;
use super::curved_edges::CurvedEdges;
use super::memo::PointMemo;
use super::{CurvedFaces, Metric, MetricSource, SourceError};
use crate::mesh::Mesh;
use cadapt_geometry::GeometricModel;
use glam::DVec3;

/// How fast the chordal size grows away from the curved faces (size per distance): sizes
/// of neighbouring tets then differ by about this factor plus one, MMG3D's default
/// gradation 1.3.
pub const GROWTH: f64 = 0.3;

/// How far past its coarsely sampled largest curvature a face's dense samples
/// ([`AlongFace`]) may count it: wing_fuselage's face 14 peaks at 2.21-3.44 per unit where
/// twice the coarse grid's largest (the cap the point's own curvature had) saw less, and a
/// triangle there cut 1.75 × the bound. A cap still, since towards a singular point (a cone's
/// apex, a wing tip) the curvature has no bound: at 8 Kurbelwelle's cone tips asked for an
/// estimated 1.38e7 tets (refused), at 16 wing_fuselage's tips no longer converged.
const DENSE_PEAK: f64 = 4.0;

/// An equilateral triangle of side `a` on a face of curvature `k` leaves it by `k a² / 6`
/// at its centroid, the farthest point from its vertices.
const TRIANGLE_SAG: f64 = 6.0;

/// A segment of length `a` on a curve of curvature `k` leaves it by `k a² / 8` at its
/// mid-point.
const SEGMENT_SAG: f64 = 8.0;

/// The default relative chordal deviation `ε`: boundary triangles within `ε` times the
/// local radius of curvature of their face (0.5 %; see the module's doc for why).
pub const DEFAULT_RELATIVE: f64 = 0.005;

/// The smallest deviation a relative bound allows, as a fraction of the model's size (its
/// bounding-box diagonal): a relative bound alone asks `0.12 R` on a face of radius `R`,
/// without limit as `R` vanishes (the tip of a cone, a fillet of a hundredth of a
/// millimetre), where a user asked for the part, not that feature, to be exact. Below radius
/// `RELATIVE_FLOOR / ε` times the model's size (2 %) the deviation is this absolute one.
pub const RELATIVE_FLOOR: f64 = 1e-4;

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

/// How far a boundary triangle may leave its curved face (`--hausd`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ChordalBound {
    /// No bound: the metric alone sizes the boundary (`--hausd none`).
    Off,
    /// At most this distance, model units (`--hausd D`), everywhere.
    Absolute(f64),
    /// At most `fraction` (dimensionless) of the local radius of curvature `1 / k`, but
    /// never less than `floor` (model units; 0 until [`ChordalBound::for_model`] sets it).
    Relative {
        /// The fraction of the radius of curvature, in (0, 1).
        fraction: f64,
        /// The smallest deviation allowed, model units.
        floor: f64,
    },
}

impl ChordalBound {
    /// `--hausd auto`: [`DEFAULT_RELATIVE`] of the local radius of curvature, floored by
    /// [`ChordalBound::for_model`] at [`RELATIVE_FLOOR`] of the model's size (not yet the
    /// command's default, which is none: see the README's chordal bound paragraph).
    pub const DEFAULT: ChordalBound = ChordalBound::Relative {
        fraction: DEFAULT_RELATIVE,
        floor: 0.0,
    };

    /// This bound on a model of size `model_size` (its bounding-box diagonal, model units):
    /// a relative bound gets its floor, [`RELATIVE_FLOOR`] of the size; others are as they
    /// are.
    pub fn for_model(self, model_size: f64) -> Self {
        match self {
            Self::Relative { fraction, floor } if floor == 0.0 && model_size.is_finite() => {
                Self::Relative {
                    fraction,
                    floor: RELATIVE_FLOOR * model_size,
                }
            }
            b => b,
        }
    }

    /// Whether this is `--hausd auto` (whatever its floor).
    pub fn is_default(&self) -> bool {
        matches!(*self, Self::Relative { fraction, .. } if fraction == DEFAULT_RELATIVE)
    }

    /// Parse `--hausd` (`{prefix}hausd` in messages): `auto` ([`ChordalBound::DEFAULT`]),
    /// `none`, or a positive number of model units.
    pub fn parse(s: &str, prefix: &str) -> Result<Self, String> {
        match s.trim() {
            "auto" => Ok(Self::DEFAULT),
            "none" | "off" => Ok(Self::Off),
            t => {
                let d: f64 = t.parse().map_err(|_| {
                    format!(
                        "{prefix}hausd {t}: expected auto, none or a positive number of model \
                         units"
                    )
                })?;
                check_hausd(d, prefix)?;
                Ok(Self::Absolute(d))
            }
        }
    }

    /// The allowed deviation from a face of curvature `k` (1 / model units) where the bound
    /// applies, model units (infinite when off, or relative on a flat face).
    pub fn deviation(&self, k: f64) -> f64 {
        match *self {
            Self::Off => f64::INFINITY,
            Self::Absolute(d) => d,
            Self::Relative { fraction, floor } if k > 0.0 => (fraction / k).max(floor),
            Self::Relative { .. } => f64::INFINITY,
        }
    }

    /// As `--hausd` takes it: `auto` for the default, `none`, or the number of model units
    /// (a relative bound other than the default: `rel:ε`).
    pub fn spec(&self) -> String {
        match *self {
            Self::Off => "none".to_string(),
            Self::Absolute(d) => format!("{d}"),
            b if b.is_default() => "auto".to_string(),
            Self::Relative { fraction, .. } => format!("rel:{fraction}"),
        }
    }

    /// In words, for reports: `0.002 model units` or `0.5 % of the local radius of curvature,
    /// at least 6.831e-3 model units`.
    pub fn describe(&self) -> String {
        match *self {
            Self::Off => "none".to_string(),
            Self::Absolute(d) => format!("{d} model units"),
            Self::Relative { fraction, floor } if floor > 0.0 => format!(
                "{} % of the local radius of curvature, at least {floor:.3e} model units",
                100.0 * fraction
            ),
            Self::Relative { fraction, .. } => {
                format!("{} % of the local radius of curvature", 100.0 * fraction)
            }
        }
    }
}

/// The size whose chords of `l_up` times it across curvature `k` (1 / model units) sag by
/// `k L² / sag` no more than `bound`'s deviation at curvature `k_dev`, model units; infinite
/// where `k` is zero ([`Chordal::chord_size`]).
fn chord_size(bound: ChordalBound, l_up: f64, sag: f64, k: f64, k_dev: f64) -> f64 {
    if k.is_finite() && k > 0.0 {
        (sag * bound.deviation(k_dev) / k).sqrt() / l_up
    } else {
        f64::INFINITY
    }
}

/// A source whose sizes near curved faces keep boundary triangles within the bound's
/// deviation of them.
pub struct Chordal<'s, 'm> {
    inner: Box<dyn MetricSource + 's>,
    faces: CurvedFaces<'m>,
    /// The curved faces' dense samples, grading the bound along each face.
    along: AlongFace,
    /// The model's curved edges: their segments are chords of the edge's own curve.
    edges: CurvedEdges,
    bound: ChordalBound,
    l_up: f64,
    /// New vertices' bounds by position and inner metric, exact (`memo.rs`).
    memo: PointMemo,
}

impl<'s, 'm> Chordal<'s, 'm> {
    /// Bound `inner` by the chordal `bound` from `model`'s curved faces, for edges up to
    /// `l_up` times their desired size. An absolute deviation must be positive and finite,
    /// a relative one in (0, 1); [`ChordalBound::Off`] is refused (do not wrap the source).
    pub fn new(
        inner: Box<dyn MetricSource + 's>,
        model: &'m dyn GeometricModel,
        bound: ChordalBound,
        l_up: f64,
    ) -> Result<Self, SourceError> {
        Self::keeping(inner, model, bound, l_up, &[])
    }

    /// [`Chordal::new`] with the faces of `kept`, and the edges bounding them, left out.
    fn keeping(
        inner: Box<dyn MetricSource + 's>,
        model: &'m dyn GeometricModel,
        bound: ChordalBound,
        l_up: f64,
        kept: &[cadapt_geometry::GeomEntity],
    ) -> Result<Self, SourceError> {
        let bad = |why: String| SourceError::BadSpec {
            spec: format!("{} --hausd {}", inner.describe(), bound.describe()),
            why,
        };
        match bound {
            ChordalBound::Off => return Err(bad("no bound to apply".to_string())),
            ChordalBound::Absolute(d) => check_hausd(d, "--").map_err(bad)?,
            ChordalBound::Relative { fraction, .. } if !(fraction > 0.0 && fraction < 1.0) => {
                return Err(bad(format!(
                    "a relative deviation {fraction} must be in (0, 1)"
                )))
            }
            ChordalBound::Relative { .. } => {}
        }
        let size = crate::model::model_size(model).map_err(|e| bad(format!("the model: {e}")))?;
        let bound = bound.for_model(size);
        let faces = CurvedFaces::of(model)
            .map_err(|e| bad(format!("the model: {e}")))?
            .without(kept);
        // The dense samples count a face's curvature up to DENSE_PEAK times its coarsely
        // sampled largest; the face's sampled largest then rises to half what they found,
        // which `lower` doubles, so its lower bounds hold.
        let caps: Vec<_> = faces
            .sampled_curvatures()
            .into_iter()
            .map(|(f, k)| (f, DENSE_PEAK * k))
            .collect();
        let along = AlongFace::of(model, &caps, |k, k_dev| {
            chord_size(bound, l_up, TRIANGLE_SAG, k, k_dev)
        });
        let faces = faces.raise_sampled_curvatures(|f| 0.5 * along.largest_curvature(f));
        let caps: Vec<_> = faces
            .sampled_curvatures()
            .into_iter()
            .map(|(f, k)| (f, 2.0 * k))
            .collect();
        let edges = CurvedEdges::of(model, size, kept, &caps);
        Ok(Chordal {
            inner,
            faces,
            along,
            edges,
            bound,
            l_up,
            memo: PointMemo::new(),
        })
    }

    /// Bound `inner` as `bound` says, or return it as it is when the bound is off or the
    /// model has no curved face or edge; the number of curved faces measured (0 when off
    /// or none). The faces in `kept` (those the
    /// mesh keeps as they are, `--required`) are not measured: their mesh cannot follow.
    pub fn wrap(
        inner: Box<dyn MetricSource + 's>,
        model: &'m dyn GeometricModel,
        bound: ChordalBound,
        l_up: f64,
        kept: &[cadapt_geometry::GeomEntity],
    ) -> Result<(Box<dyn MetricSource + 's>, usize), SourceError>
    where
        'm: 's,
    {
        if bound == ChordalBound::Off {
            return Ok((inner, 0));
        }
        let c = Chordal::keeping(inner, model, bound, l_up, kept)?;
        let n = c.curved_faces();
        // A model with no curved face or edge (the cube): the bound changes nothing, and the
        // source is given back as it was (its description too).
        if n == 0 && c.edges.is_empty() {
            return Ok((c.inner, 0));
        }
        Ok((Box::new(c), n))
    }

    /// How many curved faces the bound measures curvature on (0: it changes nothing).
    pub fn curved_faces(&self) -> usize {
        self.faces.faces().len()
    }

    /// The size on the wall that keeps chords across curvature `k` (1 / model units) within
    /// the bound, when the point's largest |principal curvature| is `k_max` (which sets a
    /// relative deviation), model units; infinite where `k` is zero.
    fn on_wall(&self, k: f64, k_max: f64) -> f64 {
        self.chord_size(TRIANGLE_SAG, k, k_max)
    }

    /// The size whose chords of `L_up` times it, across curvature `k` (1 / model units),
    /// sag by `k L² / sag` ([`TRIANGLE_SAG`] or [`SEGMENT_SAG`]) no more than the bound's
    /// deviation at curvature `k_dev`, model units; infinite where `k` is zero.
    fn chord_size(&self, sag: f64, k: f64, k_dev: f64) -> f64 {
        chord_size(self.bound, self.l_up, sag, k, k_dev)
    }

    /// The smallest size any point of a face whose sampled largest curvature is `k_max` can
    /// ask at distance `d` from the face's box: the sampled curvature is doubled in case the
    /// grid missed the peak.
    fn lower(&self, k_max: f64, d: f64) -> f64 {
        self.on_wall(2.0 * k_max, 2.0 * k_max) + GROWTH * d
    }

    /// The bound's principal sizes at a face point `p` (model units, graded by its distance)
    /// with their directions: `(sizes, Some(directions))` along the two principal directions
    /// and the normal, the normal taking the smaller tangential size; `(sizes, None)`
    /// isotropic (all three the smallest) where the directions are undefined.
    fn face_sizes(&self, x: DVec3, p: &super::wall::FacePoint) -> ([f64; 3], Option<[DVec3; 3]>) {
        let model = self.faces.model();
        let frame = model.curvature_frame(p.face, p.params);
        // Where the curvature is undefined (a pole, a wing tip's singular point): twice the
        // face's sampled largest, as `lower` assumes, at most the model's largest.
        let (k, dirs) = match frame {
            Ok(f) => ([f.k[0].abs(), f.k[1].abs()], f.directions),
            Err(_) => (
                [self.faces.max_curvature().min(2.0 * p.sampled_curvature); 2],
                None,
            ),
        };
        let k_max = k[0].max(k[1]);
        let g = GROWTH * p.distance;
        let mut h = [self.on_wall(k[0], k_max) + g, self.on_wall(k[1], k_max) + g];
        // Across each direction, no more than the face asks nearby.
        let i = usize::from(h[1] < h[0]);
        let along = self.along.graded(p.face, x, GROWTH, [h[i], h[1 - i]]);
        h[i] = along[0];
        h[1 - i] = along[1];
        let hn = h[0].min(h[1]);
        match dirs {
            Some([d0, d1]) => {
                let n = d0.cross(d1);
                if n.length() > 0.5 {
                    return ([h[0], h[1], hn], Some([d0, d1, n.normalize()]));
                }
                ([hn; 3], None)
            }
            None => ([hn; 3], None),
        }
    }

    /// The smallest chordal size at `x` (model units): over the curved faces, the size
    /// across the most curved direction at the face's closest point plus [`GROWTH`] times
    /// the distance to it; infinite away from every curved face. Faces that cannot give
    /// less than `cap` are not measured (the answer is then `cap` or more).
    pub fn size_at_most(&self, x: DVec3, cap: f64) -> f64 {
        self.faces.search(
            x,
            |k, d| self.lower(k, d),
            cap,
            |p| {
                self.face_sizes(x, p)
                    .0
                    .iter()
                    .fold(f64::INFINITY, |a, h| a.min(*h))
            },
        )
    }

    /// The chordal size bound at `x`, model units ([`Chordal::size_at_most`] with no cap).
    pub fn size_at(&self, x: DVec3) -> f64 {
        self.size_at_most(x, f64::INFINITY)
    }

    /// `m` intersected with the bound of every curved face near `x`: at each face's closest
    /// point, sizes across the principal directions that keep chords within the bound
    /// (none along a direction of zero curvature, a cylinder's axis), the normal taking the
    /// smaller, graded by the distance. Faces whose smallest size cannot pass the
    /// intersection's largest are skipped.
    fn bound(&self, x: DVec3, m: Metric) -> Metric {
        let largest = |m: &Metric| {
            1.0 / m
                .eigen()
                .values
                .iter()
                .fold(f64::INFINITY, |a, v| a.min(*v))
                .sqrt()
        };
        let mut acc = m;
        // The intersection's largest size, kept as `acc` shrinks.
        let mut cap = largest(&acc);
        self.faces.search(
            x,
            |k, d| self.lower(k, d),
            cap,
            |p| {
                let (h, dirs) = self.face_sizes(x, p);
                if h.iter().all(|h| *h >= cap) {
                    return cap;
                }
                // Unbounded directions take the intersection's largest size: no change.
                let h = h.map(|h| h.min(cap));
                let face = match dirs {
                    Some(d) => Metric::from_sizes(d, h),
                    None => Metric::isotropic(h[0]),
                };
                if let Ok(f) = face {
                    acc = acc.intersect(&f);
                    cap = largest(&acc);
                }
                cap
            },
        );
        // Along each curved edge near x, the size whose chord of the edge's curve keeps the
        // bound; across it, nothing (the faces' bound covers that).
        self.edges.search(
            x,
            |k, kd, d| self.chord_size(SEGMENT_SAG, 2.0 * k, 2.0 * kd) + GROWTH * d,
            cap,
            |s, d| {
                let h =
                    self.chord_size(SEGMENT_SAG, s.curvature, s.deviation_curvature) + GROWTH * d;
                if h >= cap {
                    return cap;
                }
                let t = s.tangent;
                let a = t.any_orthonormal_vector();
                if let Ok(e) = Metric::from_sizes([t, a, t.cross(a)], [h, cap, cap]) {
                    acc = acc.intersect(&e);
                    cap = largest(&acc);
                }
                cap
            },
        );
        acc
    }
}

impl MetricSource for Chordal<'_, '_> {
    fn describe(&self) -> String {
        format!(
            "{} --hausd {}",
            self.inner.describe(),
            self.bound.describe()
        )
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
        let m = self.inner.new_vertex(x, parents);
        self.memo.get_or(x, m, |x, m| self.bound(x, m))
    }
    fn is_analytic(&self) -> bool {
        self.inner.is_analytic()
    }
    fn warnings(&self) -> Vec<String> {
        let mut w = self.inner.warnings();
        if self.faces.faces().is_empty() {
            if let ChordalBound::Absolute(d) = self.bound {
                w.push(format!(
                    "--hausd {d}: the model has no curved face, so the chordal bound changes \
                     nothing"
                ));
            }
        }
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::Isotropic;
    use cadapt_geometry::occt::OccModel;

    /// `models/cube_hole`: the unit cube less a cylinder of radius 0.25 along z through its
    /// centre.
    fn cube_hole() -> OccModel {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("models/cube_hole/cube_hole.step");
        OccModel::load(&path).unwrap()
    }

    #[test]
    fn the_bound_follows_the_curvature_and_grows_away_from_the_face() {
        let model = cube_hole();
        let iso = Box::new(Isotropic::new(0.1).unwrap());
        let c = Chordal::new(iso, &model, ChordalBound::Absolute(1e-3), 2f64.sqrt()).unwrap();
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
        // Where the bound is finer than the source, it wins across the curvature (round
        // the hole and along the normal); along the axis, where the wall is straight, the
        // source's 0.1 stays. Where the bound is coarser (0.156 at the corner below), the
        // source everywhere.
        let m = c.new_vertex(on_wall, &[]);
        let size = |d: DVec3| 1.0 / m.length(d);
        assert!((size(DVec3::Z) - 0.1).abs() < 1e-9, "{}", size(DVec3::Z));
        assert!((size(DVec3::X) - want).abs() < 1e-6, "{}", size(DVec3::X));
        assert!((size(DVec3::Y) - want).abs() < 1e-6, "{}", size(DVec3::Y));
        let far = DVec3::new(0.98, 0.98, 0.5);
        let m = c.new_vertex(far, &[]);
        let sizes = m.eigen().values.map(|l| 1.0 / l.sqrt());
        assert!(sizes.iter().all(|h| (h - 0.1).abs() < 1e-9), "{sizes:?}");
        let iso = || Box::new(Isotropic::new(0.2).unwrap());
        assert!(Chordal::new(iso(), &model, ChordalBound::Absolute(0.0), 1.4).is_err());
        assert!(Chordal::new(iso(), &model, ChordalBound::Off, 1.4).is_err());
        // Relative: 0.5 % of the hole's radius, the same size on a hole of any radius
        // relative to it.
        let c = Chordal::new(iso(), &model, ChordalBound::DEFAULT, 2f64.sqrt()).unwrap();
        let want = (6.0 * DEFAULT_RELATIVE).sqrt() * 0.25 / 2f64.sqrt();
        assert!((c.size_at(on_wall) - want).abs() < 1e-6 * want);
    }

    #[test]
    fn hausd_parses_auto_none_and_model_units() {
        assert_eq!(ChordalBound::parse("auto", "--"), Ok(ChordalBound::DEFAULT));
        assert_eq!(ChordalBound::parse("none", "--"), Ok(ChordalBound::Off));
        assert_eq!(
            ChordalBound::parse("0.01", "--"),
            Ok(ChordalBound::Absolute(0.01))
        );
        for bad in ["0", "-1", "nan", "inf", "x"] {
            let e = ChordalBound::parse(bad, "--").unwrap_err();
            assert!(e.contains("--hausd"), "{e}");
        }
        assert_eq!(ChordalBound::DEFAULT.deviation(4.0), DEFAULT_RELATIVE / 4.0);
        assert_eq!(ChordalBound::DEFAULT.deviation(0.0), f64::INFINITY);
        assert_eq!(ChordalBound::Absolute(0.1).deviation(4.0), 0.1);
    }

    #[test]
    fn a_relative_bound_on_a_model_stops_at_its_floor() {
        // On a model of size 100 the floor is 0.01: radii above 2 keep 0.5 % of theirs, a
        // cone's tip of radius 0.05 gets 0.01 (0.5 % would be 2.5e-4).
        let b = ChordalBound::DEFAULT.for_model(100.0);
        assert!(b.is_default());
        assert_eq!(b.spec(), "auto");
        assert!(
            b.describe().contains("at least 1.000e-2"),
            "{}",
            b.describe()
        );
        assert_eq!(b.deviation(1.0 / 4.0), DEFAULT_RELATIVE * 4.0);
        assert_eq!(b.deviation(1.0 / 0.05), RELATIVE_FLOOR * 100.0);
        assert_eq!(b.deviation(0.0), f64::INFINITY);
        // Once set, the floor stays; absolute bounds have none.
        assert_eq!(b.for_model(1.0), b);
        assert_eq!(
            ChordalBound::Absolute(0.1).for_model(100.0),
            ChordalBound::Absolute(0.1)
        );
    }

    #[test]
    fn a_spot_sharper_than_the_face_sampled_asks_for_its_own_curvature() {
        // cube_hole's hole has radius 0.25 (k = 4) everywhere. Told its face's sampled
        // curvature is 1, a point on the wall still asks for what k = 4 asks: the bound
        // holds where the sampling grid missed a peak.
        let model = cube_hole();
        let iso = Box::new(Isotropic::new(0.2).unwrap());
        let c = Chordal::new(iso, &model, ChordalBound::Absolute(1e-3), 2f64.sqrt()).unwrap();
        let on_wall = DVec3::new(0.75, 0.5, 0.5);
        let p = c.faces.nearest_point(on_wall).unwrap();
        assert!((p.sampled_curvature - 4.0).abs() < 1e-6, "{p:?}");
        let sharp = super::super::wall::FacePoint {
            sampled_curvature: 1.0,
            ..p
        };
        let (h, _) = c.face_sizes(on_wall, &sharp);
        let want = (6.0 * 1e-3 / 4.0f64).sqrt() / 2f64.sqrt();
        assert!((h[0].min(h[1]) - want).abs() < 1e-6 * want, "{h:?} {want}");
    }
}
