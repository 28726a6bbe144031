use crate::cavity::{Cavity, NewVertex, V};
use crate::mesh::{GeomEntity, Mesh, Params, VertId, NO_PARAMS};
use crate::metric::{midpoint_parameter, MeshMetric};

/// The split parameter `s` of edge `ab` at its metric mid-point (eq. 16): the new vertex goes
/// at `a + s (b − a)`.
pub fn split_parameter(mesh: &Mesh, field: &MeshMetric, a: VertId, b: VertId) -> f64 {
    midpoint_parameter(mesh.coord(a), mesh.coord(b), field.at(a), field.at(b))
}

/// The parameters on `class` of the first of `a`, `b` classified on it with parameters: the
/// seed of the projection of a point on edge `ab` onto that entity.
pub fn parent_params(mesh: &Mesh, class: GeomEntity, a: VertId, b: VertId) -> Option<Params> {
    [a, b]
        .into_iter()
        .find(|v| mesh.vert_class(*v) == Some(class) && mesh.vert_params(*v)[0].is_finite())
        .map(|v| mesh.vert_params(v))
}

/// The cavity of splitting edge `ab` at parameter `s` in (0, 1): every tet, triangle and
/// segment on `ab` is replaced by two, keeping orientation, region and entity.
///
/// The new vertex is classified on the lowest-dimension entity holding the edge: the model
/// edge of its segment, else the model face of its triangles, else its tets' region. It is
/// placed on the straight edge (snapping to the CAD comes after the refinement pass, seed
/// §3.4); its parameters are those of a parent on the same entity, as a seed for the
/// projection, or none. Returns None when `ab` is not an edge of the mesh.
pub fn split_edge(mesh: &Mesh, a: VertId, b: VertId, s: f64) -> Option<Cavity> {
    let tets = if a == b {
        Vec::new()
    } else {
        mesh.edge_tets(a, b)
    };
    if tets.is_empty() {
        return None;
    }
    let tris = mesh.edge_tris(a, b);
    let segs = mesh.edge_segs(a, b);
    let class = super::edge_entity(mesh, a, b)?;
    let params = parent_params(mesh, class, a, b).unwrap_or(NO_PARAMS);
    let pos = mesh.coord(a) + (mesh.coord(b) - mesh.coord(a)) * s;
    let mut c = Cavity {
        new_verts: vec![NewVertex {
            pos,
            class,
            params,
            parents: vec![(a, 1.0 - s), (b, s)],
        }],
        ..Default::default()
    };
    let sub = |x: VertId, from: VertId| if x == from { V::New(0) } else { V::Old(x) };
    for t in tets {
        let tv = mesh.tet(t);
        let r = mesh.tet_region(t);
        c.add_tets.push((tv.map(|x| sub(x, b)), r));
        c.add_tets.push((tv.map(|x| sub(x, a)), r));
        c.remove_tets.push(t);
    }
    for f in tris {
        let fv = mesh.tri(f);
        let tag = mesh.tri_face(f);
        c.add_tris.push((fv.map(|x| sub(x, b)), tag));
        c.add_tris.push((fv.map(|x| sub(x, a)), tag));
        c.remove_tris.push(f);
    }
    for sg in segs {
        let sv = mesh.seg(sg);
        let tag = mesh.seg_edge(sg);
        c.add_segs.push((sv.map(|x| sub(x, b)), tag));
        c.add_segs.push((sv.map(|x| sub(x, a)), tag));
        c.remove_segs.push(sg);
    }
    Some(c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{fixtures, VertId};
    use crate::metric::{Isotropic, MeshMetric};

    #[test]
    fn splitting_every_edge_of_two_tets_keeps_a_valid_classified_mesh() {
        let src = Isotropic::new(0.3).unwrap();
        for k in 0..9 {
            let mut m = fixtures::two_tets();
            let mut field = MeshMetric::new(&src, &m).unwrap();
            let edges = m.edges();
            let [a, b] = edges[k];
            let vol: f64 = m.tets().map(|t| m.tet_volume(t)).sum();
            let c = split_edge(&m, a, b, 0.5).unwrap();
            let e = c.evaluate(&m, &field);
            assert!(e.is_valid(), "{e:?}");
            let applied = c.apply(&mut m, &mut field);
            let nv = applied.verts[0];
            assert!(m.check().is_empty(), "edge {k}: {:?}", m.check());
            let vol2: f64 = m.tets().map(|t| m.tet_volume(t)).sum();
            assert!((vol - vol2).abs() < 1e-15);
            // The new vertex sits on its parent edge's entity: a model edge here.
            assert_eq!(m.vert_class(nv).unwrap().dim, 1);
            assert_eq!(field.len(), m.vert_capacity());
        }
        let m = fixtures::two_tets();
        assert!(split_edge(&m, VertId(0), VertId(0), 0.5).is_none());
        assert!(
            split_edge(&m, VertId(0), VertId(4), 0.5).is_none(),
            "not an edge"
        );
    }
}
