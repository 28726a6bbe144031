//! Edge marking (seed eq. 13, Fig. 6 lines 7-10): measure every edge in metric space and
//! select those longer than `L'_ref`.

use crate::mesh::{Mesh, VertId};
use crate::metric::MeshMetric;
use rayon::prelude::*;

/// Every edge of `mesh` with its metric length (eq. 6, dimensionless), edges sorted by vertex
/// ids with the smaller id first. Computed in parallel; deterministic. O(T log T).
pub fn measure_edges(mesh: &Mesh, field: &MeshMetric) -> Vec<([VertId; 2], f64)> {
    let edges = mesh.edges();
    let lens = crate::stats::edge_lengths(mesh, &edges, field.all());
    edges.into_iter().zip(lens).collect()
}

/// Of `measured` edges, those longer than `l_ref` (metric space), by decreasing length, ties
/// by vertex ids. The order matters only to [`super::Scheme::Bisection`].
pub fn select_longer(measured: &[([VertId; 2], f64)], l_ref: f64) -> Vec<[VertId; 2]> {
    let mut marked: Vec<([VertId; 2], f64)> = measured
        .par_iter()
        .filter(|(_, l)| *l > l_ref)
        .copied()
        .collect();
    marked.par_sort_unstable_by(|x, y| y.1.total_cmp(&x.1).then(x.0.cmp(&y.0)));
    marked.into_iter().map(|(e, _)| e).collect()
}

/// Edges of `mesh` longer than `l_ref` in metric space ([`measure_edges`] then
/// [`select_longer`]).
pub fn mark_edges(mesh: &Mesh, field: &MeshMetric, l_ref: f64) -> Vec<[VertId; 2]> {
    select_longer(&measure_edges(mesh, field), l_ref)
}
