//! Operations on a face of the mesh (seed §3.3.2, Table 2): the 2 → 3 face swap and the
//! face split. The 3 → 2 face swap is the edge swap of a ring of three
//! ([`super::best_edge_swap`] with n = 3), so it is not repeated here.

use crate::cavity::{Cavity, NewVertex, Veto, V};
use crate::mesh::{GeomEntity, Mesh, TetId, TriId, VertId, NO_PARAMS};
use glam::DVec3;

/// The tets on face `f` (one or two), in increasing id order.
pub fn face_tets(mesh: &Mesh, f: [VertId; 3]) -> Vec<TetId> {
    let mut t: Vec<TetId> = mesh
        .vert_tets(f[0])
        .iter()
        .copied()
        .filter(|t| {
            let tv = mesh.tet(*t);
            tv.contains(&f[1]) && tv.contains(&f[2])
        })
        .collect();
    t.sort_unstable();
    t
}

/// The boundary triangle on face `f`, if any.
pub fn face_tri(mesh: &Mesh, f: [VertId; 3]) -> Option<TriId> {
    mesh.vert_tris(f[0]).iter().copied().find(|t| {
        let fv = mesh.tri(*t);
        fv.contains(&f[1]) && fv.contains(&f[2])
    })
}

/// Tet `tv` with every vertex of `face` in its place and the fourth one first found: the
/// index of the vertex of `tv` not on `face`.
fn apex_index(tv: [VertId; 4], face: [VertId; 3]) -> usize {
    (0..4)
        .find(|i| !face.contains(&tv[*i]))
        .expect("a tet on the face has one vertex off it")
}

/// The cavity of the 2 → 3 swap of interior face `f`: its two tets `(f, d)` and `(f, e)` are
/// replaced by the three tets around the new edge `de`. Refused on a boundary or
/// inter-region face, and when `de` is already an edge (the new tets would double cells).
/// Shape is the caller's to assess. O(local).
pub fn face_swap_2_3(mesh: &Mesh, f: [VertId; 3]) -> Result<Cavity, Veto> {
    let tets = face_tets(mesh, f);
    if tets.len() != 2 {
        return Err(Veto::Classification("a boundary face is not swapped"));
    }
    if face_tri(mesh, f).is_some() {
        return Err(Veto::Classification(
            "a face on a model face is not swapped",
        ));
    }
    let region = mesh.tet_region(tets[0]);
    if mesh.tet_region(tets[1]) != region {
        return Err(Veto::Classification("the face separates two regions"));
    }
    let t1 = mesh.tet(tets[0]);
    let d = t1[apex_index(t1, f)];
    let t2 = mesh.tet(tets[1]);
    let e = t2[apex_index(t2, f)];
    if mesh.has_edge(d, e) {
        return Err(Veto::Topology("the new edge already exists"));
    }
    // Replacing one face vertex of the positive tet (f, d) by e gives the three new tets,
    // positive exactly when the swap is geometrically valid.
    let add_tets = f
        .iter()
        .map(|x| (t1.map(|w| V::Old(if w == *x { e } else { w })), region))
        .collect();
    Ok(Cavity {
        remove_tets: tets,
        add_tets,
        ..Default::default()
    })
}

/// The cavity of splitting face `f` at physical point `pos` (meant to be inside it): each
/// tet on the face becomes three around the new vertex, and a boundary triangle on it
/// becomes three on the same model face. The new vertex is classified on the model face of
/// that triangle, else on the tets' region; a vertex on a model face is placed as given (the
/// caller projects it onto the CAD, or it is snapped later). Refused on an inter-region
/// face without a triangle (not a valid mesh) and on a face that is not in the mesh.
/// `weights` are the barycentric weights of `pos` on `f`, used for the metric of the new
/// vertex. O(local).
pub fn split_face(
    mesh: &Mesh,
    f: [VertId; 3],
    pos: DVec3,
    weights: [f64; 3],
) -> Result<Cavity, Veto> {
    let tets = face_tets(mesh, f);
    if tets.is_empty() {
        return Err(Veto::Topology("not a face of the mesh"));
    }
    let tri = face_tri(mesh, f);
    let class = match tri {
        Some(t) => GeomEntity::face(mesh.tri_face(t)),
        None => {
            let r = mesh.tet_region(tets[0]);
            if tets.iter().any(|t| mesh.tet_region(*t) != r) {
                return Err(Veto::Topology("an inter-region face without a triangle"));
            }
            GeomEntity::region(r)
        }
    };
    let params = f
        .iter()
        .find(|v| mesh.vert_class(**v) == Some(class) && mesh.vert_params(**v)[0].is_finite())
        .map(|v| mesh.vert_params(*v))
        .unwrap_or(NO_PARAMS);
    let mut c = Cavity {
        new_verts: vec![NewVertex {
            pos,
            class,
            params,
            parents: (0..3).map(|i| (f[i], weights[i])).collect(),
        }],
        ..Default::default()
    };
    for t in tets {
        let tv = mesh.tet(t);
        let r = mesh.tet_region(t);
        for x in f {
            c.add_tets
                .push((tv.map(|w| if w == x { V::New(0) } else { V::Old(w) }), r));
        }
        c.remove_tets.push(t);
    }
    if let Some(t) = tri {
        let fv = mesh.tri(t);
        let tag = mesh.tri_face(t);
        for x in fv {
            c.add_tris
                .push((fv.map(|w| if w == x { V::New(0) } else { V::Old(w) }), tag));
        }
        c.remove_tris.push(t);
    }
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures;
    use crate::metric::{Isotropic, MeshMetric};

    #[test]
    fn face_swap_turns_two_tets_into_three_around_the_new_edge() {
        // Two tets on the face (1,0,0),(0,1,0),(0,0,1) with apexes on either side: in the
        // two_tets fixture the face is an interface, so build one region.
        let mut m = fixtures::two_tets();
        let ts: Vec<_> = m.tets().collect();
        m.set_tet_region(ts[1], 1);
        let f = [1u32, 2, 3].map(VertId);
        // Still a model face (a triangle on it): refused.
        assert!(face_swap_2_3(&m, f).is_err());
        let tri = face_tri(&m, f).unwrap();
        m.remove_tri(tri);
        let src = Isotropic::new(1.0).unwrap();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        let c = face_swap_2_3(&m, f).unwrap();
        let e = c.evaluate(&m, &field);
        assert!(e.min_volume > 0.0, "{e:?}");
        let vol: f64 = m.tets().map(|t| m.tet_volume(t)).sum();
        c.apply(&mut m, &mut field);
        assert_eq!(m.n_tets(), 3);
        assert!(!m.edge_tets(VertId(0), VertId(4)).is_empty());
        let v2: f64 = m.tets().map(|t| m.tet_volume(t)).sum();
        assert!((vol - v2).abs() < 1e-14);
        // Back with the 3 → 2 swap of the new edge's ring.
        let s = crate::ops::best_edge_swap(&m, &field, VertId(0), VertId(4)).unwrap();
        s.cavity.apply(&mut m, &mut field);
        assert_eq!(m.n_tets(), 2);
    }

    #[test]
    fn face_split_makes_three_tets_per_side_and_three_triangles() {
        let m0 = fixtures::two_tets();
        let f = [1u32, 2, 3].map(VertId);
        let src = Isotropic::new(1.0).unwrap();
        let mut m = m0.clone();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        let w = [1.0 / 3.0; 3];
        let pos = f.iter().fold(DVec3::ZERO, |s, v| s + m.coord(*v)) / 3.0;
        let c = split_face(&m, f, pos, w).unwrap();
        assert_eq!(
            c.new_verts[0].class,
            GeomEntity::face(m.tri_face(face_tri(&m, f).unwrap()))
        );
        assert!(c.evaluate(&m, &field).is_valid());
        let a = c.apply(&mut m, &mut field);
        assert_eq!((m.n_tets(), m.n_tris()), (6, m0.n_tris() + 2));
        assert!(m.check().is_empty(), "{:?}", m.check());
        assert_eq!(m.vert_tris(a.verts[0]).len(), 3);
    }
}
