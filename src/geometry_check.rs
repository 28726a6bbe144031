//! Checking a classified mesh against its geometric model: the invariants of
//! [`Mesh::check`] under the model's topology, plus what needs the geometry — every vertex on
//! its entity within tolerance (and at its stored parameters), the chord error of boundary
//! triangles, and mesh volume against CAD volume per region.

use crate::chord::{triangle_sag, TriangleSag};
use crate::mesh::{GeomEntity, Mesh, ModelTopology, VertId};
use crate::metric::ChordalBound;
use cadapt_geometry::{GeomError, GeometricModel};
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

/// Mesh volume against CAD volume for one region, model units³.
#[derive(Clone, Debug, Serialize)]
pub struct RegionVolume {
    /// Region tag.
    pub region: i32,
    /// Sum of the signed volumes of the region's tets.
    pub mesh: f64,
    /// The model's volume of the region.
    pub cad: f64,
    /// `(mesh − cad) / cad`.
    pub relative_error: f64,
}

/// The outcome of [`check_against_model`]. `violations` empty means the mesh passes.
#[derive(Clone, Debug, Serialize)]
pub struct ModelCheckReport {
    /// Distance tolerance used, model units.
    pub tolerance: f64,
    /// Every violation found, in words naming the entity and the fault.
    pub violations: Vec<String>,
    /// Vertices classified on model vertices, edges or faces that were measured.
    pub boundary_vertices: usize,
    /// Largest distance of such a vertex from its entity, model units.
    pub max_vertex_distance: f64,
    /// Largest sampled distance of a boundary triangle from its model face (chord error),
    /// model units: at its centroid and edge mid-points.
    pub max_chord_error: f64,
    /// The same relative to that triangle's longest edge.
    pub max_chord_error_relative: f64,
    /// The largest ratio, over the same samples, of the distance to the trimmed face to the
    /// distance to the triangle's nearest vertex (plus the tolerance). The vertices lie on the
    /// face, so the closest point of the face is never farther than they are: at most 1 (at
    /// a mid-point, at most half its edge); above 1 is a violation, a projection that missed
    /// the closest point.
    pub max_chord_over_bound: f64,
    /// Per-region volumes.
    pub volumes: Vec<RegionVolume>,
    /// Total area of the boundary and interface triangles, model units².
    pub boundary_area: f64,
    /// The chordal bound the boundary was held to ([`ModelCheckReport::hold_to_chordal_bound`]),
    /// in words; None when not asked.
    pub chordal_bound: Option<String>,
    /// The largest ratio of a boundary triangle's sampled distance from its face to the
    /// chordal bound's allowed deviation there (≤ 1 passes); None when not held to one.
    pub max_chord_over_hausd: Option<f64>,
    /// Per boundary triangle: its area (model units²), its largest sampled distance from its
    /// face (model units), the face's largest |principal curvature| at that sample (1 /
    /// model units, 0 on planes) and the regions on its sides.
    #[serde(skip)]
    triangles: Vec<TriangleChord>,
    /// The model's size (`crate::model::model_size`), model units: what a relative chordal
    /// bound's floor is a fraction of.
    #[serde(skip)]
    model_size: f64,
}

/// One boundary triangle's figures for the chordal bound (model units).
#[derive(Clone, Debug)]
struct TriangleChord {
    /// The model face it lies on.
    face: i32,
    /// Its centroid, model units.
    centroid: DVec3,
    area: f64,
    chord: f64,
    curvature: f64,
    regions: [Option<i32>; 2],
}

impl ModelCheckReport {
    /// Hold the boundary to the chordal bound `bound` (as `adapt --hausd`; nothing when
    /// off): a violation when a boundary triangle's sampled distance from its face passes
    /// the deviation the bound allows at the face's curvature there (plus the largest distance
    /// of a boundary vertex from its entity, at most the tolerance), or
    /// a region's volume is off its solid's by more than twice what its boundary triangles'
    /// allowed deviations times their areas could cut off. A relative bound gets the
    /// floor `adapt` gives it on this model ([`ChordalBound::for_model`]).
    pub fn hold_to_chordal_bound(&mut self, bound: ChordalBound) {
        if bound == ChordalBound::Off {
            return;
        }
        let bound = bound.for_model(self.model_size);
        self.chordal_bound = Some(bound.describe());
        // The slack is what the vertices were measured off the model, not the tolerance
        // they were allowed: `check`'s default tolerance is the classification's (4.6e-4 ×
        // periodic_u_cst's diagonal, 4.6 times its floor), which let a triangle pass at up
        // to 5.6 × the bound; an adapted mesh's vertices lie within about 1e-13 of it.
        let tol = self.max_vertex_distance.min(self.tolerance);
        let mut worst: f64 = 0.0;
        let mut worst_at = None;
        let mut allowed: std::collections::HashMap<i32, f64> = Default::default();
        for t in &self.triangles {
            let dev = bound.deviation(t.curvature);
            // NaN fails too.
            let over = if t.chord.is_nan() {
                f64::INFINITY
            } else {
                t.chord / (dev + tol)
            };
            if over > worst {
                worst = over;
                worst_at = Some(t);
            }
            // What the triangle may cut off: no more than its allowed deviation, nor more
            // than the mesh's largest chord error where the bound is infinite (a plane).
            let cut = t.area * (dev.min(self.max_chord_error) + tol);
            for r in t.regions.iter().flatten() {
                *allowed.entry(*r).or_insert(0.0) += cut;
            }
        }
        self.max_chord_over_hausd = Some(worst);
        if worst > 1.0 {
            let t = worst_at.expect("a worst triangle");
            self.violations.push(format!(
                "a boundary triangle on model face {} (centroid {:.6e}, {:.6e}, {:.6e}) is \
                 {:.3e} from its model face, {worst:.2} times the chordal bound {} allows there \
                 ({:.3e}, at its centroid or an edge mid-point)",
                t.face,
                t.centroid.x,
                t.centroid.y,
                t.centroid.z,
                t.chord,
                bound.describe(),
                bound.deviation(t.curvature)
            ));
        }
        for v in &self.volumes {
            let allowed = 2.0 * allowed.get(&v.region).copied().unwrap_or(0.0);
            let off = (v.mesh - v.cad).abs();
            if off.is_nan() || off > allowed + 1e-9 * v.cad.abs() {
                self.violations.push(format!(
                    "region {}: mesh volume {:.6e} is off the CAD volume {:.6e} by {off:.1e} \
                     ({:+.2} %), more than the chordal bound {} allows ({allowed:.1e})",
                    v.region,
                    v.mesh,
                    v.cad,
                    100.0 * v.relative_error,
                    bound.describe()
                ));
            }
        }
    }
}

impl ModelCheckReport {
    /// Whether no violation was found.
    pub fn passes(&self) -> bool {
        self.violations.is_empty()
    }
}

/// Check `mesh` (already classified, with tags of `model`) against `model`. Replaces the
/// mesh's topology by the model's. `tol` is the distance (model units) within which a vertex
/// is on its entity.
pub fn check_against_model(
    mesh: &mut Mesh,
    model: &dyn GeometricModel,
    tol: f64,
) -> Result<ModelCheckReport, GeomError> {
    mesh.topology = ModelTopology::from_model(model);
    mesh.update_slit_faces();
    let mut violations: Vec<String> = mesh.check().iter().map(|v| v.to_string()).collect();

    let on_model: Vec<(VertId, GeomEntity)> = mesh
        .verts()
        .filter_map(|v| mesh.vert_class(v).map(|e| (v, e)))
        .filter(|(_, e)| e.dim <= 2 && model.find(*e))
        .collect();
    let measured: Vec<Result<(f64, f64), GeomError>> = on_model
        .par_iter()
        .map(|(v, e)| {
            let x = mesh.coord(*v);
            let p = mesh.vert_params(*v);
            let hint = p[0].is_finite().then_some(p);
            let (q, _) = model.closest_point(*e, x, hint)?;
            let at_params = if e.dim > 0 && p[..e.dim as usize].iter().all(|u| u.is_finite()) {
                model.eval(*e, p)?.distance(x)
            } else {
                0.0
            };
            Ok((q.distance(x), at_params))
        })
        .collect();
    let mut max_vertex_distance: f64 = 0.0;
    for ((v, e), r) in on_model.iter().zip(measured) {
        let (d, dp) = r?;
        max_vertex_distance = max_vertex_distance.max(d);
        if d > tol {
            violations.push(format!(
                "vertex {v} at {}: classified on {e} but {d:.3e} from it (tolerance {tol:.1e})",
                mesh.coord(*v)
            ));
        } else if dp > tol {
            violations.push(format!(
                "vertex {v}: its parameters on {e} give a point {dp:.3e} away from it"
            ));
        }
    }

    let tris: Vec<_> = mesh
        .tris()
        .filter(|f| model.find(GeomEntity::face(mesh.tri_face(*f))))
        .collect();
    let chords: Vec<Result<TriangleSag, GeomError>> = tris
        .par_iter()
        .map(|f| triangle_sag(mesh, model, *f, tol))
        .collect();
    let (mut max_chord, mut max_rel, mut max_over) = (0.0f64, 0.0f64, 0.0f64);
    let mut triangles = Vec::with_capacity(tris.len());
    for (f, c) in tris.iter().zip(chords) {
        let c = c?;
        let a = c.worst;
        max_chord = max_chord.max(a);
        max_rel = max_rel.max(a / c.longest.max(f64::MIN_POSITIVE));
        max_over = max_over.max(c.over_nearest);
        let p = mesh.tri(*f).map(|v| mesh.coord(v));
        let mut regions = [None; 2];
        for (slot, t) in regions.iter_mut().zip(mesh.tri_tets(*f)) {
            *slot = Some(mesh.tet_region(t));
        }
        triangles.push(TriangleChord {
            face: mesh.tri_face(*f),
            centroid: (p[0] + p[1] + p[2]) / 3.0,
            area: 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length(),
            chord: a,
            curvature: c.curvature,
            regions,
        });
    }
    if max_over > 1.0 {
        violations.push(format!(
            "a boundary triangle is {max_over:.3} times farther from its model face than from \
             its nearest vertex: the face projection missed the closest point"
        ));
    }

    let mut by_region: std::collections::HashMap<i32, f64> = std::collections::HashMap::new();
    for t in mesh.tets() {
        *by_region.entry(mesh.tet_region(t)).or_insert(0.0) += mesh.tet_volume(t);
    }
    let mut volumes = Vec::new();
    for r in model.entities(3) {
        let mesh_vol = by_region.get(&r.tag).copied().unwrap_or(0.0);
        let cad = model.volume(r)?;
        volumes.push(RegionVolume {
            region: r.tag,
            mesh: mesh_vol,
            cad,
            relative_error: (mesh_vol - cad) / cad,
        });
    }
    // A mesh's volume misses the CAD's by what the chords of its boundary triangles cut off,
    // at most about their area times the chord error; beyond twice that the mesh holds too
    // much or too little (overlapping copies, a missing part).
    let area: f64 = mesh
        .tris()
        .map(|f| {
            let p = mesh.tri(f).map(|v| mesh.coord(v));
            0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length()
        })
        .sum();
    let allowed = 2.0 * (max_chord + tol) * area;
    for v in &volumes {
        let off = (v.mesh - v.cad).abs();
        if off.is_nan() || off > allowed + 1e-9 * v.cad.abs() {
            violations.push(format!(
                "region {}: mesh volume {:.6e} is off the CAD volume {:.6e} by more than the \
                 boundary's chord error and tolerance allow ({allowed:.1e})",
                v.region, v.mesh, v.cad
            ));
        }
    }
    Ok(ModelCheckReport {
        tolerance: tol,
        violations,
        boundary_vertices: on_model.len(),
        max_vertex_distance,
        max_chord_error: max_chord,
        max_chord_error_relative: max_rel,
        max_chord_over_bound: max_over,
        volumes,
        boundary_area: area,
        chordal_bound: None,
        max_chord_over_hausd: None,
        triangles,
        model_size: crate::model::model_size(model)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures;
    use cadapt_geometry::analytic::AxisBox;

    #[test]
    fn a_fixture_passes_and_a_moved_vertex_fails() {
        let model = AxisBox::unit();
        let mut m = fixtures::kuhn_grid(3);
        let r = check_against_model(&mut m, &model, 1e-9).unwrap();
        assert!(r.passes(), "{:?}", r.violations);
        assert!(r.max_chord_error < 1e-15);
        assert!(r.volumes[0].relative_error.abs() < 1e-14);
        let v = m
            .verts()
            .find(|v| m.vert_class(*v).is_some_and(|e| e.dim == 2))
            .unwrap();
        let x = m.coord(v);
        let e = m.vert_class(v).unwrap();
        let n = model.normal(e, [0.0, 0.0], None).unwrap();
        m.set_coord(v, x + n * 1e-3);
        let r = check_against_model(&mut m, &model, 1e-9).unwrap();
        assert!(
            r.violations
                .iter()
                .any(|s| s.contains(&format!("vertex {v} ")) && s.contains("1.000e-3")),
            "{:?}",
            r.violations
        );
    }
}
