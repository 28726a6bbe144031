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

/// The edges of `mesh` with an end born after clock `since` ([`Mesh::vert_birth`]) and
/// shorter than `l_low` in metric space, sorted by vertex ids with the smaller id first:
/// what [`measure_edges`] followed by that filter gives, found from the new vertices' stars
/// instead of every edge of the mesh. In parallel; deterministic. O(V + new vertices' stars).
pub fn new_short_edges(
    mesh: &Mesh,
    field: &MeshMetric,
    since: u64,
    l_low: f64,
) -> Vec<[VertId; 2]> {
    let born = |v: VertId| mesh.vert_birth(v) > since;
    let new: Vec<VertId> = (0..mesh.vert_capacity())
        .into_par_iter()
        .map(VertId::from_idx)
        .filter(|v| mesh.is_vert_alive(*v) && born(*v))
        .collect();
    let mut short: Vec<[VertId; 2]> = new
        .par_iter()
        .flat_map_iter(|&v| {
            mesh.vert_neighbours(v)
                .into_iter()
                // An edge between two new vertices once, from its smaller end.
                .filter(move |&w| !(born(w) && w < v))
                .map(move |w| [v.min(w), v.max(w)])
        })
        .filter(|[a, b]| field.length(mesh, *a, *b) < l_low)
        .collect();
    short.par_sort_unstable();
    short
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures;
    use crate::metric::Isotropic;

    #[test]
    fn new_short_edges_are_the_full_measures_short_edges_with_a_new_end() {
        // A 4³ Kuhn grid sized 0.3, refined twice (every edge longer than 0.5 split the
        // second time): the second pass's new vertices make edges between two new vertices
        // and between a new and an old one, short and not (with no bound, every edge with a
        // new end).
        let src = Isotropic::new(0.3).unwrap();
        let mut m = fixtures::kuhn_grid(4);
        let mut field = MeshMetric::new(&src, &m).unwrap();
        let first = mark_edges(&m, &field, 1.2);
        crate::refine::refine_edges(&mut m, &mut field, &first);
        let clock = m.clock();
        let second = mark_edges(&m, &field, 0.5);
        assert!(!second.is_empty());
        crate::refine::refine_edges(&mut m, &mut field, &second);
        for l_low in [0.5, 0.7, 0.9, f64::INFINITY] {
            let expected: Vec<[VertId; 2]> = measure_edges(&m, &field)
                .into_iter()
                .filter(|([a, b], l)| {
                    *l < l_low && (m.vert_birth(*a) > clock || m.vert_birth(*b) > clock)
                })
                .map(|(e, _)| e)
                .collect();
            let found = new_short_edges(&m, &field, clock, l_low);
            assert_eq!(found, expected, "l_low {l_low}");
            if l_low == f64::INFINITY {
                assert!(
                    found
                        .iter()
                        .any(|e| e.iter().all(|v| m.vert_birth(*v) > clock)),
                    "an edge between two new vertices is among them"
                );
                assert!(found
                    .iter()
                    .any(|e| e.iter().any(|v| m.vert_birth(*v) <= clock)));
            }
        }
    }
}
