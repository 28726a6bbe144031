//! Refinement (seed §3.4, Fig. 25): mark the edges longer than `L'_ref` in metric space
//! ([`mark_edges`]) and subdivide every tet, triangle and segment they bound, with new vertices
//! at metric mid-points (eq. 16) classified as [`crate::ops::split_edge`] classifies them.
//!
//! Two schemes ([`Scheme`]): the seed's subdivision templates (the default: each face split by
//! itself, two-marked faces by their shortest diagonal in metric space, three-marked faces into
//! the mid-point triangle, fully marked tets by the octahedron's shortest diagonal, an interior
//! vertex in twisted pieces), and ordered bisection of the marked edges, kept for comparison.

mod bisection;
mod chords;
mod faces;
mod marking;
mod templates;
mod tets;

pub use chords::{coarse_chords, sag_move};
pub use marking::{mark_edges, measure_edges, new_short_edges, select_longer};

use crate::mesh::{Mesh, VertId};
use crate::metric::MeshMetric;

/// How marked edges and the cells they bound are subdivided.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Scheme {
    /// The seed's templates (Fig. 25, §3.4.2), applied as one cavity per pass. Order of the
    /// marked edges does not matter.
    #[default]
    Templates,
    /// Bisection of the marked edges one by one in the given order, one cavity each.
    Bisection,
}

/// What one refinement pass did.
#[derive(Clone, Debug, Default)]
pub struct RefinePass {
    /// Edges split.
    pub splits: usize,
    /// New vertices classified on model edges or faces, to be snapped onto the CAD.
    pub new_boundary: Vec<VertId>,
    /// The edge each of [`RefinePass::new_boundary`] split (its two ends), in the same order.
    pub boundary_parents: Vec<[VertId; 2]>,
    /// Every vertex the pass created, edge mid-points first (in edge order), then interior
    /// vertices. Every new edge has one of them at an end, so the short edges the pass made
    /// (Fig. 6 line 13) are among their edges.
    pub new_verts: Vec<VertId>,
    /// Interior vertices added inside twisted pieces, which no tets on their own points fill
    /// ([`Scheme::Templates`] only).
    pub interior_vertices: usize,
}

/// Split `edges` (pairs of vertex ids, either orientation) at their metric mid-points with
/// their tets, triangles and segments, by [`Scheme::Templates`]. Edges that are not edges of
/// the mesh, or repeated, are skipped.
pub fn refine_edges(mesh: &mut Mesh, field: &mut MeshMetric, edges: &[[VertId; 2]]) -> RefinePass {
    refine_edges_with(mesh, field, edges, Scheme::Templates)
}

/// [`refine_edges`] by the given scheme. For [`Scheme::Bisection`] the order of `edges` is the
/// split order ([`select_longer`]'s: decreasing metric length).
pub fn refine_edges_with(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    edges: &[[VertId; 2]],
    scheme: Scheme,
) -> RefinePass {
    match scheme {
        Scheme::Templates => templates::subdivide(mesh, field, edges),
        Scheme::Bisection => bisection::bisect_edges(mesh, field, edges),
    }
}
