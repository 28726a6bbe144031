//! Local mesh modifications. Each builds a [`crate::cavity::Cavity`] (or says with a
//! [`crate::cavity::Veto`] why it cannot); the caller evaluates and applies it.

mod boundary_swap;
mod collapse;
mod face;
mod relocate;
mod smooth;
mod split;
mod swap;

pub use boundary_swap::{best_boundary_swap, remove_cap};
pub(crate) use collapse::check_entities_keep_cells;
pub use collapse::{collapse_edge, collapse_edge_to, collapse_edge_within, MAX_NORMAL_TURN_DEG};
pub use face::{face_swap_2_3, face_tets, face_tri, split_face};
pub use relocate::{
    planar_face, relocate_vertex, RelocateGoal, COMPASS, GRADIENT_STEPS, MIN_QUALITY_GAIN,
};
pub use smooth::{smooth_vertex, MIN_SUM_GAIN, RELAXATION};
pub use split::{parent_params, split_edge, split_parameter};
pub use swap::{
    best_edge_swap, best_swap, raising_swap, raising_swap_reading, triangulations, EdgeSwap,
};

use crate::mesh::{GeomEntity, Mesh, VertId};

/// The model entity mesh edge `ab` is classified on: the lowest-dimension entity holding it,
/// i.e. the model edge of its segment, else the model face of its triangles, else its tets'
/// region. None if `ab` is not an edge of the mesh. O(local).
pub fn edge_entity(mesh: &Mesh, a: VertId, b: VertId) -> Option<GeomEntity> {
    if let Some(s) = mesh.edge_segs(a, b).first() {
        return Some(GeomEntity::edge(mesh.seg_edge(*s)));
    }
    if let Some(f) = mesh.edge_tris(a, b).first() {
        return Some(GeomEntity::face(mesh.tri_face(*f)));
    }
    mesh.vert_tets(a)
        .iter()
        .find(|t| mesh.tet(**t).contains(&b))
        .map(|t| GeomEntity::region(mesh.tet_region(*t)))
}
