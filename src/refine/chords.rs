//! Coarse chords: boundary edges of the input that cut across their curved model entity, split
//! and snapped before the loop refines the cells behind them.
//!
//! A new boundary vertex is placed on its straight parent edge and then moved onto the CAD
//! (seed §3.4). Gmsh's default mesh of a small hole cuts its circle into three chords, so
//! that move is half the radius. Left to the loop, which marks edges by decreasing metric
//! length (eq. 13), the tets behind such a chord are refined first under a boundary-layer
//! metric, some of them with every vertex on the hole's wall and inside its circle. When the
//! chord's turn comes, its mid-point must cross them: no repair can make the move, the split
//! is undone and `L'_max` stalls there (`../shared/cases/cq-part`).
//!
//! [`coarse_chords`] finds the edges to split first: long in metric space (the loop would split
//! them anyway) and with a [`sag_move`] longer than a stated fraction of their length, which
//! for a chord of a circle of radius `R` across an angle `θ` is `(1 − cos θ/2) / (2 sin θ/2)`,
//! about `θ / 8`: 0.29 at 120°, 0.13 at 60°, 0.066 at 30°.

use crate::mesh::{Mesh, VertId};
use crate::metric::MeshMetric;
use crate::ops::{edge_entity, parent_params, split_parameter};
use cadapt_geometry::{GeomError, GeometricModel};
use glam::DVec3;
use rayon::prelude::*;

/// The move snapping would give the split point of edge `ab` (eq. 16's parameter, on the
/// straight edge): from there to the closest point of the edge's model entity, seeded as
/// snapping seeds it ([`parent_params`], the new vertex's parameters), model units.
/// None for an edge inside a region.
pub fn sag_move(
    mesh: &Mesh,
    field: &MeshMetric,
    model: &dyn GeometricModel,
    a: VertId,
    b: VertId,
) -> Result<Option<DVec3>, GeomError> {
    let Some(e) = edge_entity(mesh, a, b) else {
        return Ok(None);
    };
    if e.dim > 2 {
        return Ok(None);
    }
    let s = split_parameter(mesh, field, a, b);
    let x = mesh.coord(a) + (mesh.coord(b) - mesh.coord(a)) * s;
    let (foot, _) = model.closest_point(e, x, parent_params(mesh, e, a, b))?;
    Ok(Some(foot - x))
}

/// Of `measured` edges, the boundary ones longer than `l_up` (metric space) whose [`sag_move`]
/// is longer than `ratio` times their own length (both model units): chords across arcs of
/// more than about `8 ratio` radians. In id order; computed in parallel; deterministic.
pub fn coarse_chords(
    mesh: &Mesh,
    field: &MeshMetric,
    model: &dyn GeometricModel,
    measured: &[([VertId; 2], f64)],
    l_up: f64,
    ratio: f64,
) -> Result<Vec<[VertId; 2]>, GeomError> {
    let found: Result<Vec<Option<[VertId; 2]>>, GeomError> = measured
        .par_iter()
        .filter(|(e, l)| {
            *l > l_up && (mesh.has_edge_tri(e[0], e[1]) || mesh.has_edge_seg(e[0], e[1]))
        })
        .map(|(e, _)| {
            let len = mesh.coord(e[0]).distance(mesh.coord(e[1]));
            Ok(sag_move(mesh, field, model, e[0], e[1])?
                .filter(|d| d.length() > ratio * len)
                .map(|_| *e))
        })
        .collect();
    Ok(found?.into_iter().flatten().collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures::{self, vertex_at as find};
    use crate::metric::Isotropic;
    use cadapt_geometry::analytic::AxisBox;

    #[test]
    fn a_flat_boundary_has_no_coarse_chords_and_a_bent_one_has() {
        let model = AxisBox::unit();
        let src = Isotropic::new(0.1).unwrap();
        let mut m = fixtures::kuhn_grid(2);
        let field = MeshMetric::new(&src, &m).unwrap();
        let measured = crate::refine::measure_edges(&m, &field);
        assert!(measured.iter().all(|(_, l)| *l > 2f64.sqrt()), "all long");
        let flat = coarse_chords(&m, &field, &model, &measured, 2f64.sqrt(), 0.055).unwrap();
        assert!(flat.is_empty(), "{flat:?}");

        // The centre of face z = 0 pushed 0.2 into the box: each boundary edge from it has its
        // mid-point 0.1 off the face, over a length of at most 0.73 (ratio at least 0.137).
        let v = find(&m, DVec3::new(0.5, 0.5, 0.0));
        m.set_coord(v, DVec3::new(0.5, 0.5, 0.2));
        let field = MeshMetric::new(&src, &m).unwrap();
        let measured = crate::refine::measure_edges(&m, &field);
        let bent = coarse_chords(&m, &field, &model, &measured, 2f64.sqrt(), 0.055).unwrap();
        assert!(!bent.is_empty());
        for e in &bent {
            assert!(e.contains(&v), "{e:?}");
            assert!(m.has_edge_tri(e[0], e[1]));
        }
        let on_face = m.vert_tris(v).len();
        assert!(bent.len() >= on_face.min(4), "{} of {on_face}", bent.len());
        // An edge long in metric space only: none when L_up is above every length.
        let none = coarse_chords(&m, &field, &model, &measured, 1e9, 0.055).unwrap();
        assert!(none.is_empty());
    }
}
