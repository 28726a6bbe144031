//! Vertex relocation (seed §3.2's fallback when a collapse would make a long edge, and §3.3's
//! shape-correction move). The vertex is moved to improve an objective measured in metric
//! space over its star, by a compass search started from the better of its position and the
//! centroid of its neighbours. A vertex on a model face or edge moves within its entity: every
//! trial point is put back on the CAD by the model's closest point, seeded by the vertex's
//! own parameters (so it stays on its branch of a periodic face), and the parameters found
//! there are the ones stored. A model vertex never moves.

use crate::cavity::{Cavity, Veto};
use crate::mesh::{Mesh, Params, VertId};
use crate::metric::{MeshMetric, Metric};
use crate::quality::most_anisotropic;
use cadapt_geometry::GeometricModel;
use glam::DVec3;

/// What a relocation maximizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RelocateGoal {
    /// The worst η' of the star.
    WorstQuality,
    /// The shortest metric length of the vertex's edges (to lengthen a short edge that
    /// cannot be collapsed), with the star kept valid.
    ShortestEdge,
}

/// Compass-search step sizes (each half the last). A boundary vertex, whose every trial costs
/// a CAD projection, gets one for its quality and none (its projected centroid only) when
/// coarsening lengthens its short edge: there one step cost 12 % of the shock case's run for
/// a handful of relocations (measured at 92d2c30).
const STEPS: usize = 4;

/// The six axis directions of a compass search (physical space).
pub const COMPASS: [DVec3; 6] = [
    DVec3::X,
    DVec3::NEG_X,
    DVec3::Y,
    DVec3::NEG_Y,
    DVec3::Z,
    DVec3::NEG_Z,
];

fn steps(on_model: bool, goal: RelocateGoal) -> usize {
    match (on_model, goal) {
        (false, _) => STEPS,
        (true, RelocateGoal::WorstQuality) => 1,
        (true, RelocateGoal::ShortestEdge) => 0,
    }
}
/// A move for [`RelocateGoal::WorstQuality`] must raise the star's worst η' by at least this
/// fraction. Shape correction applies a relocation whenever it helps and lists the star's
/// tets again, so moves of a fraction of a percent followed one another: on the seed's 4.1
/// (measured at f29dc26) the closing stage applied 56,477 relocations for 26,346 listed
/// tets. With 5 %: 32,751, the shape correction 35 % faster, and the same quality (52.1 %
/// of tets with η' > 0.1 against 51.9 %; sphere under `wall:0.005,0.05,0.05` 99.94 %
/// against 99.92 %, worst 0.037 against 0.008). With 20 %: 51.3 % on the shock.
pub const MIN_QUALITY_GAIN: f64 = 0.05;

/// Moves tried at one step size before it is halved.
const MOVES_PER_STEP: usize = 4;

/// One tet of the star of the vertex being moved, reduced to what changes with the moved
/// vertex's position `x`: its η' (eq. 10) in the metric of highest aspect ratio among its
/// vertices (Remark 3). The search keeps the vertex's own metric (a trial point is within its
/// star); the chosen point is measured with its true metric when the caller assesses the
/// cavity, since an analytic metric may be costly to evaluate (a wall distance is a CAD
/// projection). So which vertices' metrics a tet may use does not change during the search,
/// and they are fixed once here (the vertices tied for the highest aspect ratio, of which η'
/// takes the lowest), with the parts of eq. 10 that do not depend on `x`.
pub(super) struct StarTet {
    /// The tet's other three vertices (physical, model units), in an order for which the
    /// signed volume with the moved vertex at `x` is `normal · (x − others[0]) / 6`.
    others: [DVec3; 3],
    /// `(others[2] − others[0]) × (others[1] − others[0])`, so that a positive `normal · (x −
    /// others[0])` is a positive tet: model units².
    normal: DVec3,
    /// The metrics η' may be measured in (the first `n`), each with `15552 det(m)` (eq. 10's
    /// constant times the squared metric volume per physical one) and the sum of the squared
    /// metric lengths of the three edges without the moved vertex.
    metrics: [(Metric, f64, f64); 4],
    /// How many of `metrics` are used (1 unless aspect ratios tie).
    n: usize,
}

impl StarTet {
    /// The star tet at `p` whose vertex `slot` moves, measured in those of `metrics` that are
    /// `tied` for the highest aspect ratio (where none is, with NaN ratios, η' is 0).
    fn new(p: [DVec3; 4], slot: usize, metrics: [&Metric; 4], tied: [bool; 4]) -> Self {
        // Even permutations of (0, 1, 2, 3) that bring `slot` first keep the orientation:
        // V = det(p_b − x, p_c − x, p_d − x) / 6 with (x, b, c, d) one of them.
        let [b, c, d] = match slot {
            0 => [1, 2, 3],
            1 => [0, 3, 2],
            2 => [0, 1, 3],
            _ => [0, 2, 1],
        };
        let others = [p[b], p[c], p[d]];
        // det(b − x, c − x, d − x) = (b − x) · ((c − b) × (d − b)) = −(x − b) · n.
        let normal = -(others[1] - others[0]).cross(others[2] - others[0]);
        let mut used = [(Metric::IDENTITY, 0.0, 0.0); 4];
        let mut n = 0;
        for (m, _) in metrics.iter().zip(tied).filter(|(_, t)| *t) {
            // Equal tensors give equal η': each is measured once.
            if used[..n].iter().any(|(u, _, _)| u.0 == m.0) {
                continue;
            }
            let fixed = m.quad(others[1] - others[0])
                + m.quad(others[2] - others[0])
                + m.quad(others[2] - others[1]);
            used[n] = (**m, 15552.0 * m.det(), fixed);
            n += 1;
        }
        StarTet {
            others,
            normal,
            metrics: used,
            n: n.max(1),
        }
    }

    /// Whether the tet keeps a positive volume with the moved vertex at `x` (where η' is
    /// positive: the same sign, without the metric).
    #[inline]
    fn positive(&self, x: DVec3) -> bool {
        self.normal.dot(x - self.others[0]) > 0.0
    }

    /// η' with the moved vertex at `x`, negative when the tet is inverted there (as
    /// [`mean_ratio_cubed`], up to rounding): the lowest over the tied metrics.
    #[inline]
    pub(super) fn quality(&self, x: DVec3) -> f64 {
        let v = self.normal.dot(x - self.others[0]) / 6.0;
        let mut worst = f64::INFINITY;
        for (m, scale, fixed) in &self.metrics[..self.n] {
            let s = fixed
                + m.quad(x - self.others[0])
                + m.quad(x - self.others[1])
                + m.quad(x - self.others[2]);
            let q = if s <= 0.0 {
                0.0
            } else {
                let q = scale * v * v / (s * s * s);
                if v < 0.0 {
                    -q
                } else {
                    q
                }
            };
            worst = worst.min(q);
        }
        worst
    }
}

impl StarTet {
    /// η' with the moved vertex at `x` and its gradient in `x` (model units⁻¹), in the tied
    /// metric giving the lowest η'. From eq. 10, `η' = c V² / S³` with `V` the volume
    /// (linear in `x`) and `S` the sum of squared metric edge lengths (quadratic in `x`):
    /// `∇η' = η' (2 ∇V / V − 3 ∇S / S)`.
    pub(super) fn quality_and_gradient(&self, x: DVec3) -> (f64, DVec3) {
        let v = self.normal.dot(x - self.others[0]) / 6.0;
        let mut best = (f64::INFINITY, DVec3::ZERO);
        for (m, scale, fixed) in &self.metrics[..self.n] {
            let d = self.others.map(|o| x - o);
            let s = fixed + m.quad(d[0]) + m.quad(d[1]) + m.quad(d[2]);
            if s <= 0.0 || v == 0.0 {
                return (0.0, DVec3::ZERO);
            }
            let q = scale * v * v / (s * s * s) * v.signum();
            if q < best.0 {
                let [a, b, c, e, f, g] = m.0;
                let sum = d[0] + d[1] + d[2];
                let grad_s = 2.0
                    * DVec3::new(
                        a * sum.x + b * sum.y + e * sum.z,
                        b * sum.x + c * sum.y + f * sum.z,
                        e * sum.x + f * sum.y + g * sum.z,
                    );
                let grad_v = self.normal / 6.0;
                best = (q, q * (2.0 * grad_v / v - 3.0 * grad_s / s));
            }
        }
        best
    }
}

/// Gradient-ascent steps of [`relocate_vertex`] for an interior vertex under
/// [`RelocateGoal::WorstQuality`]: each goes along the gradient of the star's worst tet
/// (`StarTet::quality_and_gradient`), with a line search that starts at half the shortest
/// edge, halves up to 5 times until the star's worst η' rises, and grows by 1.5 after a
/// step taken. In place of the compass search (6 directions, 4 step sizes, up to 4 moves
/// each). Measured in one benchmark run each way (`benches/mmg`, 2 threads, a642ec3 and
/// this change; the host's speed drifted by up to 26 % between the runs, see MMG3D's times),
/// compass → gradient: shock 9.14 → 7.43 s, 72.6 → 73.6 % of edges in the band, worst η'
/// 9.4e-5 → 3.4e-4, η' > 0.1 52.0 → 51.9 %; plane 4.04 → 3.20 s, 98.4 → 98.6 %, worst
/// 0.194 → 0.206; wall 24.3 → 20.5 s, 87.8 → 88.4 %, worst 5.1e-4 → 5.0e-4, η' > 0.1
/// 99.0 → 98.7 %, η' > 0.7 10.3 → 10.7 %; iso 16.1 → 12.5 s, worst 0.162 → 0.167, η' > 0.7
/// 30.5 → 30.6 %. Interleaved single-thread shock runs: 9.02 → 8.32 s (mean of 3). 6
/// steps gave 51.95 % and 20 gave 51.80 % η' > 0.1 on the shock (worst 2.8e-4, 2.0e-5).
pub const GRADIENT_STEPS: usize = 12;

/// The star of `v` as [`StarTet`]s.
pub(super) fn star(mesh: &Mesh, field: &MeshMetric, v: VertId) -> Vec<StarTet> {
    let asp = field.aspect(v);
    mesh.vert_tets(v)
        .iter()
        .map(|t| {
            let tv = mesh.tet(*t);
            let slot = tv
                .iter()
                .position(|w| *w == v)
                .expect("a star tet holds its vertex");
            let a = tv.map(|w| if w == v { asp } else { field.aspect(w) });
            StarTet::new(
                mesh.tet_points(*t),
                slot,
                tv.map(|w| field.at(w)),
                most_anisotropic(a),
            )
        })
        .collect()
}

/// The worst η' of `star` with its vertex at `x`, or `NEG_INFINITY` when a tet inverts. Once
/// a tet's η' is at most `bound` the value is returned at once (the caller only wants to know
/// whether `x` beats `bound`); that tet's index goes to `first`, which is tried first next
/// time: the tet that failed one trial point is likely to fail the next one. After a full
/// pass `first` is the worst tet's index.
fn worst_quality(star: &[StarTet], x: DVec3, bound: f64, first: &mut usize) -> f64 {
    let n = star.len();
    let mut worst = f64::INFINITY;
    let mut argmin = *first;
    for k in 0..n {
        let i = (*first + k) % n;
        let s = &star[i];
        let q = s.quality(x);
        if q <= 0.0 {
            *first = i;
            return f64::NEG_INFINITY;
        }
        if q < worst {
            (worst, argmin) = (q, i);
        }
        if worst <= bound {
            *first = i;
            return worst;
        }
    }
    // A full pass: the worst tet comes first next time (and is the one whose gradient the
    // search climbs).
    *first = argmin;
    worst
}

/// What [`relocate_vertex`] maximizes at trial point `x`, exact when it exceeds `bound`
/// (else some value at most `bound`).
struct Objective<'a> {
    mesh: &'a Mesh,
    field: &'a MeshMetric<'a>,
    v: VertId,
    nbrs: &'a [VertId],
    star: Vec<StarTet>,
    goal: RelocateGoal,
    first: usize,
}

impl Objective<'_> {
    fn at(&mut self, x: DVec3, bound: f64) -> f64 {
        match self.goal {
            RelocateGoal::WorstQuality => worst_quality(&self.star, x, bound, &mut self.first),
            RelocateGoal::ShortestEdge => {
                // Lengths first, stopping at the first one at most `bound` (most trial
                // points fail so; exact when they all beat it), then the volumes' signs.
                let m = self.field.at(self.v);
                let mut shortest = f64::INFINITY;
                for w in self.nbrs {
                    let l =
                        crate::metric::edge_length(x, self.mesh.coord(*w), m, self.field.at(*w));
                    if l <= bound {
                        return l;
                    }
                    shortest = shortest.min(l);
                }
                if !self.star.iter().all(|t| t.positive(x)) {
                    return f64::NEG_INFINITY;
                }
                shortest
            }
        }
    }
}

/// The cavity moving `v` to a point that improves `goal` over its star, or why there is
/// none: a model vertex, or no trial point better than where it is (for
/// [`RelocateGoal::WorstQuality`], by [`MIN_QUALITY_GAIN`]). The caller assesses the
/// cavity (its rules decide whether the move is worth it). The search: the centroid of the
/// neighbours, then for an interior vertex and the quality goal [`GRADIENT_STEPS`] steps up
/// the worst tet's gradient (at most 6 star evaluations and one gradient sweep each), and
/// otherwise a compass search (about 100 star evaluations, plus one closest-point query per
/// trial for a boundary vertex).
pub fn relocate_vertex(
    mesh: &Mesh,
    field: &MeshMetric,
    model: &dyn GeometricModel,
    v: VertId,
    goal: RelocateGoal,
) -> Result<Cavity, Veto> {
    let Some(class) = mesh.vert_class(v) else {
        return Err(Veto::Classification("unclassified vertex"));
    };
    if class.dim == 0 {
        return Err(Veto::Classification("a model vertex does not move"));
    }
    let nbrs = mesh.vert_neighbours(v);
    if nbrs.is_empty() {
        return Err(Veto::Topology("isolated vertex"));
    }
    let on_model = class.dim < 3;
    let x0 = mesh.coord(v);
    let p0 = mesh.vert_params(v);
    // Inside a plane, trial points are projected onto it directly; the point chosen is
    // placed on the trimmed face by the model once, at the end.
    let plane = planar_face(mesh, model, v).map(|n| (x0, n));
    let place = |x: DVec3, hint: Params| -> Option<(DVec3, Params)> {
        if let Some((o, n)) = plane {
            Some((x - n * n.dot(x - o), hint))
        } else if on_model {
            let h = hint[0].is_finite().then_some(hint);
            model.closest_point(class, x, h).ok()
        } else {
            Some((x, hint))
        }
    };
    let mut objective = Objective {
        mesh,
        field,
        v,
        nbrs: &nbrs,
        star: star(mesh, field, v),
        goal,
        first: 0,
    };
    let f0 = objective.at(x0, f64::NEG_INFINITY);
    let centroid = nbrs.iter().fold(DVec3::ZERO, |s, w| s + mesh.coord(*w)) / nbrs.len() as f64;
    let (mut x, mut params, mut fx) = (x0, p0, f0);
    // Whether `objective.first` is the worst tet at `x`: the full pass at x0 left it there,
    // as does every evaluation that beats its bound (a full pass too).
    let mut worst_at_x = true;
    if let Some((c, pc)) = place(centroid, p0) {
        let fc = objective.at(c, fx);
        if fc > fx {
            (x, params, fx) = (c, pc, fc);
        } else {
            worst_at_x = false;
        }
    }
    let mut step = nbrs
        .iter()
        .map(|w| mesh.coord(*w).distance(x0))
        .fold(f64::INFINITY, f64::min)
        * 0.25;
    let dirs = COMPASS;
    // An interior vertex climbs the gradient of its star's worst tet; a vertex on a model
    // entity (each trial a projection) and the edge-length goal keep the compass search.
    let gradient = !on_model && goal == RelocateGoal::WorstQuality;
    if gradient {
        let mut s = step * 2.0;
        if !worst_at_x {
            objective.at(x, f64::NEG_INFINITY);
        }
        for _ in 0..GRADIENT_STEPS {
            let Some(worst) = objective.star.get(objective.first) else {
                break;
            };
            let (_, g) = worst.quality_and_gradient(x);
            let Some(dir) = g.try_normalize() else {
                break;
            };
            let bound = fx * (1.0 + 1e-9);
            let mut moved = false;
            for _ in 0..5 {
                let y = x + dir * s;
                let fy = objective.at(y, bound);
                if fy > bound {
                    (x, fx) = (y, fy);
                    moved = true;
                    s *= 1.5;
                    break;
                }
                s *= 0.5;
            }
            if !moved {
                break;
            }
        }
    }
    let compass_steps = if gradient { 0 } else { steps(on_model, goal) };
    for _ in 0..compass_steps {
        for _ in 0..MOVES_PER_STEP {
            let mut improved = false;
            for d in dirs {
                let Some((y, py)) = place(x + d * step, params) else {
                    continue;
                };
                let bound = fx * (1.0 + 1e-9);
                let fy = objective.at(y, bound);
                if fy > bound {
                    (x, params, fx) = (y, py, fy);
                    improved = true;
                }
            }
            if !improved {
                break;
            }
        }
        step *= 0.5;
    }
    let gain = match goal {
        RelocateGoal::WorstQuality => MIN_QUALITY_GAIN,
        RelocateGoal::ShortestEdge => 0.0,
    };
    if fx <= f0 * (1.0 + gain) || x == x0 {
        return Err(Veto::QualityDrop);
    }
    if plane.is_some() {
        let h = params[0].is_finite().then_some(params);
        let (y, py) = model
            .closest_point(class, x, h)
            .map_err(|_| Veto::Geometry("the point found is not on the face"))?;
        // A point the trim moved (between a curved trim edge and its chord, say) lies
        // outside the face: its star was searched at another point.
        if y.distance(x) > model.tolerance(class) {
            return Err(Veto::Geometry(
                "the point found lies outside the face's trim",
            ));
        }
        (x, params) = (y, py);
    }
    Ok(Cavity::move_vertex(mesh, v, x, params))
}

/// The unit normal of the model face `v` lies inside, where that face has no curvature at
/// `v` (a plane; curvatures below 1e-12 per model unit); None for any other vertex, or where
/// the model does not answer.
pub fn planar_face(mesh: &Mesh, model: &dyn GeometricModel, v: VertId) -> Option<DVec3> {
    let e = mesh.vert_class(v).filter(|e| e.dim == 2)?;
    let params = mesh.vert_params(v);
    let k = model.curvature(e, params).ok()?;
    if !k.iter().all(|x| x.abs() < 1e-12) {
        return None;
    }
    model.normal(e, params, None).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures;
    use crate::metric::Isotropic;
    use cadapt_geometry::analytic::AxisBox;

    use crate::mesh::fixtures::vertex_at as find;

    #[test]
    fn a_star_tets_gradient_matches_finite_differences() {
        let m = Metric([4.0, 0.3, 9.0, -0.2, 0.5, 100.0]);
        let m2 = Metric([9.0, -0.3, 4.0, 0.2, 0.5, 100.0]);
        let p = [
            DVec3::new(0.1, 0.0, 0.05),
            DVec3::new(1.0, 0.2, 0.0),
            DVec3::new(0.3, 0.9, 0.1),
            DVec3::new(0.2, 0.3, 0.8),
        ];
        for slot in 0..4 {
            for tied in [[true, false, false, false], [true, false, true, false]] {
                let s = StarTet::new(p, slot, [&m2, &m, &m, &m], tied);
                for x in [p[slot], DVec3::new(0.4, 0.4, 0.3), p[slot] * 0.9] {
                    let (q, g) = s.quality_and_gradient(x);
                    assert!((q - s.quality(x)).abs() <= 1e-12 * q.abs().max(1e-12));
                    let h = 1e-7;
                    for d in [DVec3::X, DVec3::Y, DVec3::Z] {
                        let fd = (s.quality(x + d * h) - s.quality(x - d * h)) / (2.0 * h);
                        assert!(
                            (fd - g.dot(d)).abs() <= 1e-5 * g.length().max(1e-6),
                            "slot {slot} {d}: {fd} vs {}",
                            g.dot(d)
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn a_star_tet_measures_as_mean_ratio_cubed_at_every_slot() {
        use crate::quality::mean_ratio_cubed;
        let m = Metric([4.0, 0.3, 9.0, -0.2, 0.5, 100.0]);
        let p = [
            DVec3::new(0.1, 0.0, 0.05),
            DVec3::new(1.0, 0.2, 0.0),
            DVec3::new(0.3, 0.9, 0.1),
            DVec3::new(0.2, 0.3, 0.8),
        ];
        // With two tied metrics η' is the lower of the two.
        let m2 = Metric([9.0, -0.3, 4.0, 0.2, 0.5, 100.0]);
        for slot in 0..4 {
            let s = StarTet::new(p, slot, [&m; 4], [true, false, false, false]);
            let s2 = StarTet::new(p, slot, [&m2, &m, &m, &m], [true, false, true, false]);
            for x in [
                p[slot],
                DVec3::new(0.4, 0.4, 0.3),
                DVec3::new(2.0, -1.0, 3.0),
            ] {
                let mut q = p;
                q[slot] = x;
                let want = mean_ratio_cubed(q, &m);
                let got = s.quality(x);
                let want2 = want.min(mean_ratio_cubed(q, &m2));
                let got2 = s2.quality(x);
                assert!(
                    (got2 - want2).abs() <= 1e-12 * want2.abs().max(1e-12),
                    "slot {slot}, two metrics: {got2} vs {want2}"
                );
                assert!(
                    (got - want).abs() <= 1e-12 * want.abs().max(1e-12),
                    "slot {slot}: {got} vs {want}"
                );
            }
            // The moved vertex through its opposite face inverts the tet.
            let far = p[slot] + 3.0 * (p.iter().sum::<DVec3>() / 4.0 - p[slot]) * 4.0 / 3.0;
            assert!(s.quality(far) < 0.0, "slot {slot}");
        }
    }

    #[test]
    fn a_relocated_vertex_improves_its_star_and_stays_on_its_entity() {
        let model = AxisBox::unit();
        let src = Isotropic::new(0.5).unwrap();
        for (x, off) in [
            (DVec3::new(0.5, 0.5, 0.5), DVec3::new(0.2, 0.15, -0.1)),
            (DVec3::new(0.5, 0.5, 0.0), DVec3::new(0.2, -0.15, 0.0)),
            (DVec3::new(0.5, 0.0, 0.0), DVec3::new(0.2, 0.0, 0.0)),
        ] {
            let mut m = fixtures::kuhn_grid(2);
            let v = find(&m, x);
            let class = m.vert_class(v).unwrap();
            m.set_coord(v, x + off);
            let (_, p) = model.closest_point(class, x + off, None).unwrap();
            m.set_vert_class(v, Some(class), p);
            let mut field = MeshMetric::new(&src, &m).unwrap();
            let c = relocate_vertex(&m, &field, &model, v, RelocateGoal::WorstQuality).unwrap();
            let e = c.evaluate(&m, &field);
            assert!(e.worst_quality > e.worst_quality_before, "{e:?}");
            c.apply(&mut m, &mut field);
            assert!(m.check().is_empty(), "{:?}", m.check());
            let y = m.coord(v);
            let (on, _) = model.closest_point(class, y, None).unwrap();
            assert!(on.distance(y) < 1e-14, "{class:?} left: {y}");
        }
        let m = fixtures::kuhn_grid(2);
        let field = MeshMetric::new(&src, &m).unwrap();
        assert_eq!(
            relocate_vertex(
                &m,
                &field,
                &model,
                find(&m, DVec3::ZERO),
                RelocateGoal::WorstQuality
            )
            .unwrap_err(),
            Veto::Classification("a model vertex does not move")
        );
    }
}
