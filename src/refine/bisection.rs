//! [`super::Scheme::Bisection`]: the marked edges split one after another in the given
//! order, each as its own [`crate::ops::split_edge`] cavity.
//!
//! A face's triangulation then depends only on the order of its own marked edges, so the two
//! tets sharing a face agree, and an acyclic order never produces a twisted prism, so no
//! interior vertex is needed. A face with two marked edges gets the median from the first
//! split edge's mid-point; a face with three gets longest-edge bisection's four triangles
//! rather than the mid-point triangle (seed Fig. 8, right).

use super::RefinePass;
use crate::mesh::{Mesh, VertId};
use crate::metric::MeshMetric;
use crate::ops::{split_edge, split_parameter};

/// Split `edges` in the given order at their metric mid-points (eq. 16). An edge that no
/// longer exists is skipped.
pub(super) fn bisect_edges(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    edges: &[[VertId; 2]],
) -> RefinePass {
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
            pass.boundary_parents.push([a, b]);
        }
        pass.new_verts.push(v);
    }
    pass
}
