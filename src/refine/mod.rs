//! Refinement (seed §3.4, Fig. 25): mark the edges longer than `L'_ref` in metric space and
//! subdivide every tet, triangle and segment they bound.
//!
//! The subdivision is realized as bisection of the marked edges one after another in one
//! global order: decreasing metric length, ties by vertex ids. Each face's triangulation then
//! depends only on the order of its own marked edges, so the two tets sharing a face always
//! agree (conformity without communication, as Ruprecht-Müller's length rule, made total by
//! the id tie-break), and all 2⁶ marking patterns are covered with no Steiner point: an
//! acyclic order can never produce the twisted prisms that independent per-face choices can.
//! A face with two marked edges gets the diagonal from the mid-point of the longer edge to
//! the opposite vertex: the median to the longer side, which is the shorter median
//! (`m_a = ½√(2b² + 2c² − a²)`), i.e. the shortest diagonal in metric space where the metric
//! is constant over the face (§3.4.2). New vertices go at metric mid-points (eq. 16). Every
//! marked edge of the pass still exists when its turn comes (a split removes only its own
//! edge), and a split inside its edge never inverts a tet, so a pass always completes; its
//! cost is linear in the number of tets touched.

use crate::mesh::{Mesh, VertId};
use crate::metric::MeshMetric;
use crate::ops::{split_edge, split_parameter};
use rayon::prelude::*;

/// Every edge of `mesh` with its metric length (eq. 6), edges sorted by vertex ids.
/// Computed in parallel; deterministic. O(T log T).
pub fn measure_edges(mesh: &Mesh, field: &MeshMetric) -> Vec<([VertId; 2], f64)> {
    let edges = mesh.edges();
    let lens = crate::stats::edge_lengths(mesh, &edges, field.all());
    edges.into_iter().zip(lens).collect()
}

/// Of `measured` edges, those longer than `l_ref`, in the order they are to be split:
/// decreasing length, ties by vertex ids.
pub fn select_longer(measured: &[([VertId; 2], f64)], l_ref: f64) -> Vec<[VertId; 2]> {
    let mut marked: Vec<([VertId; 2], f64)> = measured
        .par_iter()
        .filter(|(_, l)| *l > l_ref)
        .copied()
        .collect();
    marked.par_sort_unstable_by(|x, y| y.1.total_cmp(&x.1).then(x.0.cmp(&y.0)));
    marked.into_iter().map(|(e, _)| e).collect()
}

/// Edges of `mesh` longer than `l_ref` in metric space, in split order
/// ([`measure_edges`] then [`select_longer`]).
pub fn mark_edges(mesh: &Mesh, field: &MeshMetric, l_ref: f64) -> Vec<[VertId; 2]> {
    select_longer(&measure_edges(mesh, field), l_ref)
}

/// What one refinement pass did.
#[derive(Clone, Debug, Default)]
pub struct RefinePass {
    /// Edges split.
    pub splits: usize,
    /// New vertices classified on model edges or faces, to be snapped onto the CAD.
    pub new_boundary: Vec<VertId>,
}

/// Split `edges` in the given order, each at its metric mid-point (eq. 16), with its tets,
/// triangles and segments. An edge that no longer exists is skipped (it cannot happen for
/// edges from [`mark_edges`] on the same mesh).
pub fn refine_edges(mesh: &mut Mesh, field: &mut MeshMetric, edges: &[[VertId; 2]]) -> RefinePass {
    let mut pass = RefinePass::default();
    for &[a, b] in edges {
        let s = split_parameter(mesh, field, a, b);
        let Some(c) = split_edge(mesh, a, b, s) else {
            continue;
        };
        let applied = c.apply(mesh, field);
        pass.splits += 1;
        let v = applied.verts[0];
        if mesh.vert_class(v).is_some_and(|e| e.dim < 3) {
            pass.new_boundary.push(v);
        }
    }
    pass
}
