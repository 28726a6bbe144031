//! Vertex smoothing for mesh optimization (issue 21): a vertex is moved towards the mean of
//! its edges' mid-points weighted by their metric lengths (a length-weighted Laplacian: long
//! edges pull, short ones push, so the star's edges even out in metric space; for a vertex
//! between two neighbours on a line it is the point that makes both edges equally long), by
//! the first of a few relaxation factors whose position raises the star's worst η', or keeps
//! it and raises the star's sum of η'. A boundary vertex moves within its model entity (towards its
//! neighbours on that entity, every trial point put back on the CAD: inside a plane by
//! projecting onto it, else by the model's closest point seeded by the vertex's parameters),
//! and its boundary triangles may not turn by more than [`MAX_NORMAL_TURN_DEG`]. A model
//! vertex never moves.
//!
//! The search measures the star with the vertex's metric fixed where it is (as relocation
//! does, [`super::relocate_vertex`]); the caller assesses the cavity, which evaluates the
//! metric at the chosen point.

use super::relocate::star;
use super::{planar_face, MAX_NORMAL_TURN_DEG};
use crate::cavity::{Cavity, Veto};
use crate::mesh::{GeomEntity, Mesh, Params, VertId};
use crate::metric::MeshMetric;
use cadapt_geometry::GeometricModel;
use glam::DVec3;

/// Relaxation factors tried, in order: the move goes this fraction of the way to the
/// length-weighted mean.
pub const RELAXATION: [f64; 3] = [1.0, 0.5, 0.25];

/// A move must raise the star's worst η', or its sum, by at least this fraction, so that
/// moves of round-off size do not follow one another.
pub const MIN_SUM_GAIN: f64 = 1e-3;

/// Whether `u` (a neighbour of a vertex on entity `class`) counts for its smoothing: any
/// neighbour of an interior vertex; for a vertex on a model face or edge, a neighbour on the
/// same entity or on one in its closure (the face's edges and vertices).
fn pulls(mesh: &Mesh, class: GeomEntity, u: VertId) -> bool {
    let Some(cu) = mesh.vert_class(u) else {
        return false;
    };
    if class.dim == 3 {
        return true;
    }
    cu == class
        || (cu.dim < class.dim
            && (mesh.topology.is_empty() || mesh.topology.is_in_closure_of(cu, class)))
}

/// The unit normals of `v`'s boundary triangles with `v` at `x`.
fn tri_normals(mesh: &Mesh, v: VertId, x: DVec3) -> Vec<DVec3> {
    mesh.vert_tris(v)
        .iter()
        .map(|f| {
            let p = mesh.tri(*f).map(|w| if w == v { x } else { mesh.coord(w) });
            (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero()
        })
        .collect()
}

/// The cavity moving `v` to a smoother position (see the module documentation), or why
/// there is none: a model vertex, too few neighbours on its entity, or no trial position
/// that raises the star's worst η' by [`MIN_SUM_GAIN`], or keeps it and raises the star's
/// sum of η' by that fraction, without lowering the number of `v`'s edges whose metric
/// length is in `band` (`[L_low, L_up]`). Cost: one star
/// evaluation per trial ([`RELAXATION`]), plus a CAD projection per trial for a vertex on a
/// curved face or a model edge.
pub fn smooth_vertex(
    mesh: &Mesh,
    field: &MeshMetric,
    model: &dyn GeometricModel,
    v: VertId,
    band: [f64; 2],
) -> Result<Cavity, Veto> {
    let Some(class) = mesh.vert_class(v) else {
        return Err(Veto::Classification("unclassified vertex"));
    };
    if class.dim == 0 {
        return Err(Veto::Classification("a model vertex does not move"));
    }
    let all_nbrs = mesh.vert_neighbours(v);
    let nbrs: Vec<VertId> = all_nbrs
        .iter()
        .copied()
        .filter(|u| pulls(mesh, class, *u))
        .collect();
    if nbrs.len() < 2 {
        return Err(Veto::Topology("too few neighbours to smooth towards"));
    }
    let x0 = mesh.coord(v);
    let (mut sum_w, mut mean) = (0.0, DVec3::ZERO);
    for u in &nbrs {
        let l = field.length(mesh, v, *u);
        sum_w += l;
        mean += (mesh.coord(*u) + x0) * (0.5 * l);
    }
    if sum_w.is_nan() || sum_w <= 0.0 {
        return Err(Veto::Geometry("no neighbour at a positive metric distance"));
    }
    let mean = mean / sum_w;
    let p0 = mesh.vert_params(v);
    let plane = planar_face(mesh, model, v).map(|n| (x0, n));
    let place = |x: DVec3| -> Option<(DVec3, Params)> {
        if let Some((o, n)) = plane {
            Some((x - n * n.dot(x - o), p0))
        } else if class.dim < 3 {
            let hint = p0[0].is_finite().then_some(p0);
            model.closest_point(class, x, hint).ok()
        } else {
            Some((x, p0))
        }
    };
    let tets = star(mesh, field, v);
    let q0: Vec<f64> = tets.iter().map(|t| t.quality(x0)).collect();
    let min0 = q0.iter().copied().fold(f64::INFINITY, f64::min);
    let sum0: f64 = q0.iter().sum();
    let normals0 = tri_normals(mesh, v, x0);
    // Edges of `v` in the length band [L_low, L_up] (metric space) with `v` at `x`, its metric
    // fixed: a move may not lower their number.
    let m = *field.at(v);
    let in_band = |x: DVec3| {
        all_nbrs
            .iter()
            .filter(|u| {
                let l = crate::metric::edge_length(x, mesh.coord(**u), &m, field.at(**u));
                l >= band[0] && l <= band[1]
            })
            .count()
    };
    let band0 = in_band(x0);
    let cos_max = MAX_NORMAL_TURN_DEG.to_radians().cos();
    for w in RELAXATION {
        let Some((x, params)) = place(x0 + (mean - x0) * w) else {
            continue;
        };
        if x == x0 || !x.is_finite() {
            continue;
        }
        let (mut min, mut sum) = (f64::INFINITY, 0.0);
        for t in &tets {
            let q = t.quality(x);
            min = min.min(q);
            sum += q;
        }
        let better =
            min > min0 * (1.0 + MIN_SUM_GAIN) || (min >= min0 && sum > sum0 * (1.0 + MIN_SUM_GAIN));
        if !(min > 0.0 && better) {
            continue;
        }
        if in_band(x) < band0 {
            continue;
        }
        let turned = tri_normals(mesh, v, x)
            .iter()
            .zip(&normals0)
            .any(|(n, n0)| n.dot(*n0) < cos_max);
        if turned {
            continue;
        }
        let (x, params) = match plane {
            Some(_) => {
                // The point chosen inside a plane is placed on the trimmed face once; one the
                // trim moves lies outside the face (between a curved trim edge and its chord).
                let h = params[0].is_finite().then_some(params);
                let (y, py) = model
                    .closest_point(class, x, h)
                    .map_err(|_| Veto::Geometry("the point found is not on the face"))?;
                if y.distance(x) > model.tolerance(class) {
                    continue;
                }
                (y, py)
            }
            None => (x, params),
        };
        return Ok(Cavity::move_vertex(mesh, v, x, params));
    }
    Err(Veto::QualityDrop)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cavity::{QualityRule, Rules};
    use crate::mesh::fixtures;
    use crate::metric::Isotropic;
    use cadapt_geometry::analytic::AxisBox;

    #[test]
    fn a_displaced_vertex_is_smoothed_back_with_a_valid_star_on_its_entity() {
        let model = AxisBox::unit();
        let src = Isotropic::new(0.5).unwrap();
        for (x, off) in [
            (DVec3::new(0.5, 0.5, 0.5), DVec3::new(0.15, -0.1, 0.12)),
            (DVec3::new(0.5, 0.5, 0.0), DVec3::new(0.15, -0.1, 0.0)),
            (DVec3::new(0.5, 0.0, 0.0), DVec3::new(0.15, 0.0, 0.0)),
        ] {
            let mut m = fixtures::kuhn_grid(2);
            let v = fixtures::vertex_at(&m, x);
            let class = m.vert_class(v).unwrap();
            let (y, p) = model.closest_point(class, x + off, None).unwrap();
            m.set_coord(v, y);
            m.set_vert_class(v, Some(class), p);
            let mut field = MeshMetric::new(&src, &m).unwrap();
            let c = smooth_vertex(&m, &field, &model, v, [0.0, f64::INFINITY]).unwrap();
            let rules = Rules {
                flat: 1e-6,
                max_length: f64::INFINITY,
                quality: QualityRule::NoDrop,
            };
            let e = c.assess(&m, &field, &rules).unwrap();
            assert!(e.worst_quality >= e.worst_quality_before, "{e:?}");
            c.apply(&mut m, &mut field);
            assert!(m.check().is_empty(), "{:?}", m.check());
            let z = m.coord(v);
            assert!(
                z.distance(x) < y.distance(x),
                "{class:?}: {y} -> {z}, towards {x}"
            );
            let (on, _) = model.closest_point(class, z, None).unwrap();
            assert!(on.distance(z) < 1e-14, "{class:?} left: {z}");
        }
        // A model vertex stays, and a vertex already where its neighbours put it has no move.
        let m = fixtures::kuhn_grid(2);
        let field = MeshMetric::new(&src, &m).unwrap();
        let corner = fixtures::vertex_at(&m, DVec3::ZERO);
        assert!(smooth_vertex(&m, &field, &model, corner, [0.0, f64::INFINITY]).is_err());
    }
}
