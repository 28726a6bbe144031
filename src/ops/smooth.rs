//! Vertex smoothing for mesh optimization (issue 21), in two steps:
//! 1. **Laplacian.** The vertex moves towards the mean of its edges' mid-points weighted by
//!    their metric lengths (long edges pull, short ones push, so the star's edges even out in
//!    metric space; for a vertex between two neighbours on a line it is the point that makes
//!    both edges equally long), by the first of a few relaxation factors whose position
//!    raises the star's worst η', or keeps it and raises the star's sum of η'.
//! 2. **Ascent.** From there (or from where it is when no factor passed), an interior vertex
//!    or one inside a planar face climbs the star's Σ log η' by a few gradient steps in
//!    metric space ([`ASCENT_STEPS`]), never lowering the star's worst η'; the point reached
//!    replaces the Laplacian one where it passes the same rules. The Laplacian start matters:
//!    ascending from the vertex's own position gave 31.1 % of η' ≥ 0.7 on `iso:0.025` against
//!    32.4 %, and a worst η' on the curved wall of 5.0e-5 against 1.2e-4.
//!
//! A boundary vertex moves within its model entity (towards its neighbours on that entity,
//! every trial point put back on the CAD: inside a plane by projecting onto it, else by the
//! model's closest point seeded by the vertex's parameters; only a plane's vertices climb,
//! a curved face's would cost a projection per trial), and its boundary triangles may not
//! turn by more than [`MAX_NORMAL_TURN_DEG`]. A model vertex never moves.
//!
//! The search measures the star with the vertex's metric fixed where it is (as relocation
//! does, [`super::relocate_vertex`]); the caller assesses the cavity, which evaluates the
//! metric at the chosen point.

use super::relocate::{star, StarTet};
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

/// Steps of the ascent on the star's Σ log η' that follows the Laplacian trial. On
/// `iso:0.025` (one pass) 2 steps gave 35.14 % of tets at η' ≥ 0.7 and 4 gave 35.18 %, with
/// 12 % more vertices moved than with none (33.41 %).
pub const ASCENT_STEPS: usize = 2;

/// The first step of the ascent, and the longest, in the moved vertex's metric (metric
/// units: an edge in the band is about 1 long).
const ASCENT_STEP: [f64; 2] = [0.1, 0.3];

/// The star's Σ log η' and worst η' with its vertex at `x` (None when a tet inverts).
fn log_sum(tets: &[StarTet], x: DVec3) -> Option<(f64, f64)> {
    // The product of the η' (each in (0, 1]), its log taken only when it gets small: one
    // logarithm per star instead of one per tet.
    let (mut sum, mut product, mut min) = (0.0, 1.0, f64::INFINITY);
    for t in tets {
        let q = t.quality(x);
        if q <= 0.0 {
            return None;
        }
        product *= q;
        if product < 1e-200 {
            sum += product.ln();
            product = 1.0;
        }
        min = min.min(q);
    }
    Some((sum + product.ln(), min))
}

/// Gradient ascent of the star's Σ log η' (the log of its geometric mean: every tet counts
/// and a poor one counts most, and it is smooth where the star is valid) from `start`, its
/// worst η' kept at `min0` or more. The direction is the gradient mapped by the inverse of
/// the vertex's metric `m` (steepest ascent in metric space, so an anisotropic star moves
/// as an isotropic one would), within the plane of `normal` when given; each step is a
/// metric length in [`ASCENT_STEP`], tried at up to 5 lengths until the sum rises, each
/// after the first at the top of the parabola through the sum at the start, its slope and
/// the sum at the last length (between a tenth and half of it; half where the parabola has
/// no top), and grown by 1.5 after a step taken. None when no step rises. Against plain
/// halving, on `iso:0.025` (two passes): 11 % fewer star sums measured, the same share of
/// η' ≥ 0.7 (39.37 %); with 3 lengths instead of 5, 39.14 %.
fn ascend(
    tets: &[StarTet],
    m: &crate::metric::Metric,
    normal: Option<DVec3>,
    start: DVec3,
    min0: f64,
) -> Option<DVec3> {
    let inv = m.matrix().try_inverse()?;
    let (mut f, _) = log_sum(tets, start)?;
    let (mut x, mut step, mut moved) = (start, ASCENT_STEP[0], false);
    for _ in 0..ASCENT_STEPS {
        let g = tets.iter().fold(DVec3::ZERO, |acc, t| {
            let (q, dq) = t.quality_and_gradient(x);
            acc + dq / q
        });
        let d = inv * nalgebra::Vector3::new(g.x, g.y, g.z);
        let mut d = DVec3::new(d.x, d.y, d.z);
        if let Some(n) = normal {
            d -= n * n.dot(d);
        }
        let len = m.length(d);
        if !(len.is_finite() && len > 0.0) {
            break;
        }
        let dir = d / len;
        // The slope of the sum along `dir`, per metric unit.
        let slope = g.dot(dir);
        let mut rose = false;
        for _ in 0..5 {
            let y = x + dir * step;
            let fy = log_sum(tets, y);
            if let Some((fy, my)) = fy {
                if my >= min0 && fy > f {
                    (x, f, rose, moved) = (y, fy, true, true);
                    step = (step * 1.5).min(ASCENT_STEP[1]);
                    break;
                }
            }
            // The next trial at the top of the parabola through f(0), its slope and f(step),
            // kept within [0.1, 0.5] of the last step (plain halving where there is none).
            let next = match fy {
                Some((fy, _)) if slope > 0.0 => {
                    let curv = fy - f - slope * step;
                    if curv < 0.0 {
                        -slope * step * step / (2.0 * curv)
                    } else {
                        0.5 * step
                    }
                }
                _ => 0.5 * step,
            };
            step = next.clamp(0.1 * step, 0.5 * step);
        }
        if !rose {
            break;
        }
    }
    moved.then_some(x)
}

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
    // Whether `x` (on the entity) may replace `x0`: a better star, no edge leaving the band,
    // no boundary triangle turned too far.
    let acceptable = |x: DVec3| {
        if x == x0 || !x.is_finite() {
            return false;
        }
        let (mut min, mut sum) = (f64::INFINITY, 0.0);
        for t in &tets {
            let q = t.quality(x);
            min = min.min(q);
            sum += q;
        }
        let better =
            min > min0 * (1.0 + MIN_SUM_GAIN) || (min >= min0 && sum > sum0 * (1.0 + MIN_SUM_GAIN));
        min > 0.0
            && better
            && in_band(x) >= band0
            && !tri_normals(mesh, v, x)
                .iter()
                .zip(&normals0)
                .any(|(n, n0)| n.dot(*n0) < cos_max)
    };
    let climbs = class.dim == 3 || plane.is_some();
    let mut chosen = None;
    for w in RELAXATION {
        let Some((x, params)) = place(x0 + (mean - x0) * w) else {
            continue;
        };
        if acceptable(x) {
            chosen = Some((x, params));
            break;
        }
    }
    // Inside the volume or a plane, the point found climbs the star's Σ log η' from there.
    if climbs {
        let start = chosen.map_or(x0, |(x, _)| x);
        let normal = plane.map(|(_, n)| n);
        if let Some(x) = ascend(&tets, &m, normal, start, min0) {
            if acceptable(x) {
                chosen = Some((x, p0));
            }
        }
    }
    if let Some((x, params)) = chosen {
        let (x, params) = match plane {
            Some(_) => {
                // The point chosen inside a plane is placed on the trimmed face once; one the
                // trim moves lies outside the face (between a curved trim edge and its chord).
                let h = params[0].is_finite().then_some(params);
                let (y, py) = model
                    .closest_point(class, x, h)
                    .map_err(|_| Veto::Geometry("the point found is not on the face"))?;
                if y.distance(x) > model.tolerance(class) {
                    return Err(Veto::QualityDrop);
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

    /// A constant metric, `m` everywhere.
    struct Flat {
        m: crate::metric::Metric,
    }
    impl crate::metric::AnalyticMetric for Flat {
        fn at(&self, _x: DVec3) -> crate::metric::Metric {
            self.m
        }
        fn describe(&self) -> String {
            "flat".into()
        }
    }

    #[test]
    fn the_ascent_raises_the_stars_geometric_mean_and_never_its_worst() {
        use crate::metric::Metric;
        let aniso = Flat {
            m: Metric::from_sizes([DVec3::X, DVec3::Y, DVec3::Z], [0.5, 0.5, 0.1]).unwrap(),
        };
        let iso = Isotropic::new(0.5).unwrap();
        let sources: [&dyn crate::metric::MetricSource; 2] = [&iso, &aniso];
        let centre = DVec3::splat(0.5);
        for (k, src) in sources.into_iter().enumerate() {
            for off in [
                DVec3::new(0.12, -0.08, 0.1),
                DVec3::new(-0.05, 0.02, 0.03),
                DVec3::new(0.0, 0.0, 0.14),
            ] {
                let mut m = fixtures::kuhn_grid(2);
                let v = fixtures::vertex_at(&m, centre);
                m.set_coord(v, centre + off);
                let field = MeshMetric::new(src, &m).unwrap();
                let tets = star(&m, &field, v);
                let x0 = m.coord(v);
                let (f0, min0) = log_sum(&tets, x0).unwrap();
                let x = ascend(&tets, field.at(v), None, x0, min0)
                    .unwrap_or_else(|| panic!("source {k}, offset {off}: no step rose"));
                let (f, min) = log_sum(&tets, x).unwrap();
                assert!(
                    f > f0 && min >= min0,
                    "source {k}: {f0} -> {f}, {min0} -> {min}"
                );
                // Within a plane the ascent stays in it.
                let n = DVec3::Z;
                if let Some(y) = ascend(&tets, field.at(v), Some(n), x0, min0) {
                    assert!((y - x0).dot(n).abs() < 1e-15, "left the plane: {y}");
                    assert!(log_sum(&tets, y).unwrap().0 > f0);
                }
            }
        }
        // A regular enough star at its optimum gives no step: the centre of the grid,
        // where symmetry puts the gradient at zero.
        let m = fixtures::kuhn_grid(2);
        let field = MeshMetric::new(&iso, &m).unwrap();
        let v = fixtures::vertex_at(&m, centre);
        let tets = star(&m, &field, v);
        let (_, min0) = log_sum(&tets, centre).unwrap();
        assert!(ascend(&tets, field.at(v), None, centre, min0).is_none());
    }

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
