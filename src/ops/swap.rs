//! Edge swap (seed §3.2's swap-collapse, §3.3's shape correction): the n tets around an
//! interior edge `ab` (n = 3..7) are replaced by 2(n − 2) tets over a triangulation of the
//! ring polygon, one tet on each side of every triangle. Every triangulation is evaluated
//! (1, 2, 5, 14 and 42 of them) and the one with the best worst η' is kept (Omega_h's choice,
//! not SCOREC's first improving one).
//!
//! Only interior edges are swapped here: an edge with boundary triangles (on a model face or
//! edge) has an open or constrained ring; the boundary swap is shape correction's.

use crate::cavity::{Cavity, Veto, V};
use crate::mesh::{Mesh, VertId};
use crate::metric::MeshMetric;

/// Largest ring swapped (7 ring vertices: 42 triangulations).
pub const MAX_RING: usize = 7;

/// Every triangulation of a convex polygon with vertices `0..n` (n ≥ 3), each as `n − 2`
/// triangles `[i, j, k]` with `i < j < k`, in a fixed order. There are Catalan(n − 2) of them.
pub fn triangulations(n: usize) -> Vec<Vec<[usize; 3]>> {
    fn rec(lo: usize, hi: usize) -> Vec<Vec<[usize; 3]>> {
        if hi < lo + 2 {
            return vec![Vec::new()];
        }
        let mut out = Vec::new();
        for k in lo + 1..hi {
            for l in rec(lo, k) {
                for r in rec(k, hi) {
                    let mut t = vec![[lo, k, hi]];
                    t.extend(l.iter().copied());
                    t.extend(r.iter().copied());
                    out.push(t);
                }
            }
        }
        out
    }
    if n < 3 {
        return Vec::new();
    }
    rec(0, n - 1)
}

/// [`triangulations`] of rings of 0 to [`MAX_RING`] vertices, computed once per process (an
/// immutable table).
pub(super) fn ring_triangulations() -> &'static [Vec<Vec<[usize; 3]>>] {
    static TABLE: std::sync::OnceLock<Vec<Vec<Vec<[usize; 3]>>>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| (0..=MAX_RING).map(triangulations).collect())
}

/// The best swap of one edge, interior ([`best_edge_swap`]) or on a model face
/// ([`super::best_boundary_swap`]).
#[derive(Clone, Debug)]
pub struct EdgeSwap {
    /// The modification (the tets around the edge out, new tets in).
    pub cavity: Cavity,
    /// Worst η' of the tets around the edge before.
    pub worst_before: f64,
    /// Worst η' of the chosen configuration.
    pub worst_after: f64,
}

impl EdgeSwap {
    /// Whether the configuration raises the worst η' of the tets it replaces (what a rule
    /// of strict improvement asks; one that does not is refused once its cavity is
    /// measured again).
    pub fn raises(&self) -> bool {
        self.worst_after > self.worst_before
    }
}

/// The best swap of edge `ab`: within its model face by [`super::best_boundary_swap`] when
/// it lies on one, else of its whole ring by [`best_edge_swap`].
pub fn best_swap(
    mesh: &Mesh,
    field: &MeshMetric,
    model: &dyn cadapt_geometry::GeometricModel,
    a: VertId,
    b: VertId,
) -> Result<EdgeSwap, Veto> {
    swap_above(mesh, field, model, [a, b], false)
}

/// The swap of edge `ab` on its model face or of its whole ring; with `raise`, only one that
/// raises the ring's worst η'.
fn swap_above(
    mesh: &Mesh,
    field: &MeshMetric,
    model: &dyn cadapt_geometry::GeometricModel,
    [a, b]: [VertId; 2],
    raise: bool,
) -> Result<EdgeSwap, Veto> {
    if mesh.has_edge_tri(a, b) {
        super::boundary_swap::boundary_swap_above(mesh, field, model, a, b, raise)
    } else {
        edge_swap_above(mesh, field, a, b, raise, &std::cell::Cell::new(false))
    }
}

/// [`best_swap`] for a rule of strict improvement: the best swap of edge `ab` when it
/// raises the worst η' of the tets it replaces ([`EdgeSwap::raises`]), else
/// [`Veto::QualityDrop`] (also when no configuration is positive at all). The same swap as
/// [`best_swap`] where that one raises, found with fewer tets measured: a triangulation is
/// given up at its first triangle no better than the ring, so on a ring that no swap can
/// improve (most of them, in shape correction and optimization) a few triangles are
/// measured instead of all.
pub fn raising_swap(
    mesh: &Mesh,
    field: &MeshMetric,
    model: &dyn cadapt_geometry::GeometricModel,
    a: VertId,
    b: VertId,
) -> Result<EdgeSwap, Veto> {
    raising_swap_reading(mesh, field, model, a, b).0
}

/// [`raising_swap`], and whether its answer read the mesh beyond the tets around `ab`: true
/// when an edge or face that a configuration would have made was found elsewhere (that
/// configuration was given up for it), and for every edge on a model face (whose half-rings
/// are not tracked). When false, the answer depends only on the tets around `ab` (their
/// vertices' positions, metrics and classification): a round that changes none of them,
/// and moves none of their vertices, leaves it as it was.
pub fn raising_swap_reading(
    mesh: &Mesh,
    field: &MeshMetric,
    model: &dyn cadapt_geometry::GeometricModel,
    a: VertId,
    b: VertId,
) -> (Result<EdgeSwap, Veto>, bool) {
    if mesh.has_edge_tri(a, b) {
        let r = super::boundary_swap::boundary_swap_above(mesh, field, model, a, b, true);
        (r, true)
    } else {
        let beyond = std::cell::Cell::new(false);
        (
            edge_swap_above(mesh, field, a, b, true, &beyond),
            beyond.get(),
        )
    }
}

/// The best triangulation of the ring of interior edge `ab`, or why it has none. A
/// configuration is admissible when all its tets are positive and none of its new edges or
/// faces already exists elsewhere in the mesh; among those the best worst η' wins, ties to
/// the first in [`triangulations`] order (deterministic). Cost: O(35) tet qualities for a
/// 7-ring plus O(local) existence queries.
pub fn best_edge_swap(
    mesh: &Mesh,
    field: &MeshMetric,
    a: VertId,
    b: VertId,
) -> Result<EdgeSwap, Veto> {
    edge_swap_above(mesh, field, a, b, false, &std::cell::Cell::new(false))
}

/// [`best_edge_swap`], or with `raise` only a configuration whose worst η' is above the
/// ring's ([`raising_swap`]). `beyond` is set when a configuration was given up for an edge
/// or face found elsewhere in the mesh ([`raising_swap_reading`]).
fn edge_swap_above(
    mesh: &Mesh,
    field: &MeshMetric,
    a: VertId,
    b: VertId,
    raise: bool,
    beyond: &std::cell::Cell<bool>,
) -> Result<EdgeSwap, Veto> {
    if mesh.has_edge_tri(a, b) || mesh.has_edge_seg(a, b) {
        return Err(Veto::Classification("a boundary edge is not swapped here"));
    }
    let Some(ring) = mesh.edge_ring(a, b) else {
        return Err(Veto::Topology("not a manifold edge"));
    };
    let n = ring.ring.len();
    if !ring.closed || !(3..=MAX_RING).contains(&n) {
        return Err(Veto::Topology("ring size outside 3..7"));
    }
    let region = mesh.tet_region(ring.tets[0]);
    if ring.tets.iter().any(|t| mesh.tet_region(*t) != region) {
        return Err(Veto::Classification("the ring spans two regions"));
    }
    let r = &ring.ring;
    let worst_before = ring
        .tets
        .iter()
        .map(|t| field.tet_quality(mesh, *t))
        .fold(f64::INFINITY, f64::min);
    // Whether diagonal `ij` of the ring is already an edge, asked once per diagonal (a
    // 7-ring's 35 triangles ask about its 14 diagonals 70 times).
    let mut edge_memo = [[None::<bool>; MAX_RING]; MAX_RING];
    let mut exists_edge = |i: usize, j: usize| {
        *edge_memo[i.min(j)][i.max(j)].get_or_insert_with(|| mesh.has_edge(r[i], r[j]))
    };
    let exists_face = |[i, j, k]: [usize; 3]| {
        mesh.vert_tets(r[i]).iter().any(|t| {
            let tv = mesh.tet(*t);
            tv.contains(&r[j]) && tv.contains(&r[k])
        })
    };
    // Each triangle's two tets: the ring turns clockwise seen from `a` (tet `a b r_i r_i+1`
    // is positive), so `r_i r_k r_j a` and `r_i r_j r_k b` are the positive orientations.
    let tets_of = |[i, j, k]: [usize; 3]| [[r[i], r[k], r[j], a], [r[i], r[j], r[k], b]];
    // Each ring triangle's quality, computed once (NaN: not yet).
    let mut memo = [f64::NAN; MAX_RING * MAX_RING * MAX_RING];
    let mut tri_quality = |t: [usize; 3]| -> f64 {
        let slot = &mut memo[(t[0] * MAX_RING + t[1]) * MAX_RING + t[2]];
        if slot.is_nan() {
            *slot = {
                let interior = [(t[0], t[1]), (t[1], t[2]), (t[0], t[2])]
                    .iter()
                    .any(|&(i, j)| (j - i) % n > 1 && (i + n - j) % n > 1 && exists_edge(i, j));
                if interior || exists_face(t) {
                    beyond.set(true);
                    f64::NEG_INFINITY
                } else {
                    tets_of(t)
                        .iter()
                        .map(|tv| field.quality(mesh, *tv))
                        .fold(f64::INFINITY, f64::min)
                }
            };
        }
        *slot
    };
    // What a configuration must beat: the best so far, and with `raise` the ring itself.
    let floor = if raise {
        worst_before
    } else {
        f64::NEG_INFINITY
    };
    let mut best: Option<(f64, &[[usize; 3]])> = None;
    for tri in &ring_triangulations()[n] {
        // A triangulation is done with as soon as it cannot win: a triangle no better than
        // what it must beat, or not positive (the triangles it leaves unmeasured may never
        // be asked for).
        let bar = best.map_or(floor, |(bw, _)| bw);
        let mut w = f64::INFINITY;
        for t in tri {
            w = w.min(tri_quality(*t));
            if w <= 0.0 || w <= bar {
                break;
            }
        }
        if w > 0.0 && w > bar {
            best = Some((w, tri));
        }
    }
    let Some((worst_after, tri)) = best else {
        return Err(if raise {
            Veto::QualityDrop
        } else {
            Veto::Inverted
        });
    };
    let mut cavity = Cavity {
        remove_tets: ring.tets.clone(),
        ..Default::default()
    };
    for t in tri {
        for tv in tets_of(*t) {
            cavity.add_tets.push((tv.map(V::Old), region));
        }
    }
    Ok(EdgeSwap {
        cavity,
        worst_before,
        worst_after,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangulation_counts_are_catalan_numbers() {
        let counts: Vec<usize> = (3..=7).map(|n| triangulations(n).len()).collect();
        assert_eq!(counts, vec![1, 2, 5, 14, 42]);
        for n in 3..=7 {
            for t in triangulations(n) {
                assert_eq!(t.len(), n - 2);
                // Each polygon side is used once, each diagonal twice: 3(n-2) = n + 2(n-3).
                let mut sides = 0;
                for tri in &t {
                    for (i, j) in [(tri[0], tri[1]), (tri[1], tri[2]), (tri[0], tri[2])] {
                        if j - i == 1 || (i == 0 && j == n - 1) {
                            sides += 1;
                        }
                    }
                }
                assert_eq!(sides, n);
            }
        }
    }

    #[test]
    fn a_raising_swap_is_the_best_swap_where_that_one_raises_and_refused_elsewhere() {
        use crate::mesh::fixtures;
        use crate::metric::{Isotropic, MeshMetric};
        use cadapt_geometry::analytic::AxisBox;
        use glam::DVec3;
        let model = AxisBox::unit();
        let src = Isotropic::new(0.4).unwrap();
        let mut m = fixtures::kuhn_grid(3);
        // Displaced interior vertices make some rings worth swapping.
        for (i, v) in m.verts().collect::<Vec<_>>().into_iter().enumerate() {
            if m.vert_class(v).is_some_and(|c| c.dim == 3) {
                let d = [0.07, -0.05, 0.06, -0.08][i % 4];
                m.set_coord(v, m.coord(v) + DVec3::new(d, -0.6 * d, 0.4 * d));
            }
        }
        assert!(m.check().is_empty());
        let field = MeshMetric::new(&src, &m).unwrap();
        let (mut raised, mut refused) = (0, 0);
        for [a, b] in m.edges() {
            let best = best_swap(&m, &field, &model, a, b);
            let raising = raising_swap(&m, &field, &model, a, b);
            match (&best, &raising) {
                (Ok(s), Ok(r)) => {
                    assert!(s.raises() && r.raises());
                    assert_eq!(s.cavity.add_tets, r.cavity.add_tets);
                    assert_eq!(s.worst_after, r.worst_after);
                    raised += 1;
                }
                (Ok(s), Err(Veto::QualityDrop)) => {
                    assert!(!s.raises(), "{a}-{b}: a raising swap was missed");
                    refused += 1;
                }
                (Err(Veto::Inverted), Err(Veto::QualityDrop)) => refused += 1,
                (Err(x), Err(y)) => assert_eq!(x, y),
                _ => panic!("{a}-{b}: {best:?} against {raising:?}"),
            }
        }
        assert!(
            raised > 0 && refused > 0,
            "{raised} raised, {refused} refused"
        );
    }

    #[test]
    fn every_interior_edge_swap_leaves_a_valid_mesh_with_the_best_worst_quality() {
        use crate::mesh::fixtures;
        use crate::metric::{Isotropic, MeshMetric};
        let src = Isotropic::new(0.4).unwrap();
        let base = fixtures::kuhn_grid(3);
        let vol: f64 = base.tets().map(|t| base.tet_volume(t)).sum();
        let mut swapped = 0;
        for [a, b] in base.edges() {
            let mut m = base.clone();
            let mut field = MeshMetric::new(&src, &m).unwrap();
            let Ok(s) = best_edge_swap(&m, &field, a, b) else {
                continue;
            };
            let ring = m.edge_ring(a, b).unwrap();
            assert_eq!(s.cavity.add_tets.len(), 2 * (ring.ring.len() - 2));
            let e = s.cavity.evaluate(&m, &field);
            assert!((e.worst_quality - s.worst_after).abs() < 1e-12 && e.is_valid());
            s.cavity.apply(&mut m, &mut field);
            swapped += 1;
            assert!(m.check().is_empty(), "swap {a}-{b}: {:?}", m.check());
            assert!(m.edge_tets(a, b).is_empty(), "the edge is gone");
            let v2: f64 = m.tets().map(|t| m.tet_volume(t)).sum();
            assert!((vol - v2).abs() < 1e-12);
        }
        assert!(swapped > 0);
        // A boundary edge is refused with its reason.
        let m = fixtures::kuhn_grid(1);
        let field = MeshMetric::new(&src, &m).unwrap();
        let [a, b] = m.segs().map(|s| m.seg(s)).next().unwrap();
        assert!(matches!(
            best_edge_swap(&m, &field, a, b),
            Err(Veto::Classification(_))
        ));
    }
}
