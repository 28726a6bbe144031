//! Splitting a classified mesh along its embedded model faces (seed §4.3, the parachute
//! canopy: "the volume mesh has been split by the canopy surface such that two duplicated
//! pieces of surface meshes exist, one classified on the upper side ... another on the
//! lower side"), so that a field may be discontinuous across them.
//!
//! [`split_embedded`] turns each embedded face held by interface triangles (DESIGN §3) into a
//! *slit* (see `mesh::slit` for the invariants): every vertex classified on the face itself
//! gets a copy at the same position, used by the tets on one side, and each interface
//! triangle becomes two triangles on the same model face, one a face of each side's tet,
//! oriented away from its tet. The rim (vertices on the face's bounding model edges and
//! vertices) stays shared. Which side keeps the original vertex is decided per vertex by tet
//! ids (the side holding the vertex's lowest tet id keeps it), so the result is
//! deterministic; a side is named against the CAD normal by [`side_of_vertex`].
//!
//! An edge of the face's triangles joining two rim vertices (a *chord*, common at the corners
//! of a Gmsh surface mesh) would leave the sides joined along it and a triangle without an
//! inside vertex to copy; each is split first at its mid-point, which is placed on the face
//! (the model's closest point, when a model is given).

use crate::mesh::{GeomEntity, Mesh, TetId, TriId, VertId, NO_PARAMS};
use cadapt_geometry::{GeomError, GeometricModel, Params};
use glam::DVec3;
use std::collections::BTreeMap;
use thiserror::Error;

/// Why a mesh could not be split along its embedded faces.
#[derive(Debug, Error)]
pub enum SlitError {
    /// The mesh's model topology lists no face embedded in a region.
    #[error(
        "the model has no face embedded in a solid (a face inside a solid that bounds \
         nothing): there is nothing to split"
    )]
    NoEmbeddedFace,
    /// A triangle on an embedded face is not a face of two tets.
    #[error(
        "model face {face}: triangle {tri} is a face of {tets} tet(s), not 2 (an embedded \
         face is split from interface triangles)"
    )]
    NotAnInterface { face: i32, tri: TriId, tets: usize },
    /// A triangle of the face has all its edges on the rim: the face is a single triangle.
    #[error(
        "model face {face}: triangle ({}, {}, {}) lies on the face's rim with every edge a \
         segment (the face is one triangle); refine its mesh before splitting",
        verts[0], verts[1], verts[2]
    )]
    OneTriangleFace { face: i32, verts: [VertId; 3] },
    /// The tets around a vertex inside the face do not fall into two sides.
    #[error(
        "vertex {vert} inside model face {face}: its tets form {pieces} piece(s) around the \
         face, not 2 (is the face's mesh conforming and the vertex inside it?)"
    )]
    NotTwoSides {
        vert: VertId,
        face: i32,
        pieces: usize,
    },
    /// Placing a chord's mid-point on the face would invert a tet.
    #[error(
        "model face {face}: splitting the chord ({}, {}) at its point on the face inverts a \
         tet (the face is too coarsely meshed there)",
        edge[0], edge[1]
    )]
    ChordSplitInverts { face: i32, edge: [VertId; 2] },
    /// A model query failed.
    #[error(transparent)]
    Geom(#[from] GeomError),
}

/// What [`split_embedded`] did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SlitReport {
    /// Faces split now, in increasing tag order.
    pub faces: Vec<i32>,
    /// Embedded faces that were already slit and were left as they were.
    pub already_slit: Vec<i32>,
    /// Chords split first (one new vertex inside the face each).
    pub chords_split: usize,
    /// Each vertex inside a split face with its copy, in increasing original id.
    pub copies: Vec<(VertId, VertId)>,
    /// Triangles on the split faces before (interface triangles) and after (two per).
    pub triangles: [usize; 2],
}

/// A side of a model face: `Front` is the side its CAD normal points to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
pub enum Side {
    /// The side the face's normal points to.
    Front,
    /// The other side.
    Back,
}

/// Split `mesh` along every embedded face not yet slit (see the module documentation).
/// `model`, when given, places chord mid-points at the face's closest point with their
/// parameters; without it they stay at the straight mid-point (exact on planar faces).
///
/// Errors: [`SlitError::NoEmbeddedFace`] when the topology has no embedded face; the others
/// when the face's mesh is not a conforming interface. On error the mesh may have chords
/// split already (still a valid unslit mesh). Ids of existing vertices and triangles stay
/// valid except the split faces' triangles; tets keep their slots. O(T) for the face's
/// neighbourhood plus a scan of the triangles.
pub fn split_embedded(
    mesh: &mut Mesh,
    model: Option<&dyn GeometricModel>,
) -> Result<SlitReport, SlitError> {
    let embedded = mesh.embedded_faces();
    if embedded.is_empty() {
        return Err(SlitError::NoEmbeddedFace);
    }
    mesh.update_slit_faces();
    let mut report = SlitReport::default();
    for f in &embedded {
        if mesh.is_slit_face(*f) {
            report.already_slit.push(*f);
        } else {
            report.faces.push(*f);
        }
    }
    let faces = report.faces.clone();
    if faces.is_empty() {
        return Ok(report);
    }
    let on_faces = |mesh: &Mesh| -> Vec<TriId> {
        mesh.tris()
            .filter(|f| faces.binary_search(&mesh.tri_face(*f)).is_ok())
            .collect()
    };
    for f in on_faces(mesh) {
        let n = mesh.tri_tets(f).len();
        if n != 2 {
            return Err(SlitError::NotAnInterface {
                face: mesh.tri_face(f),
                tri: f,
                tets: n,
            });
        }
    }
    report.chords_split = split_chords(mesh, model, &faces)?;
    let tris = on_faces(mesh);
    for f in &tris {
        let tag = mesh.tri_face(*f);
        let tv = mesh.tri(*f);
        if !tv
            .iter()
            .any(|v| mesh.vert_class(*v) == Some(GeomEntity::face(tag)))
        {
            return Err(SlitError::OneTriangleFace {
                face: tag,
                verts: tv,
            });
        }
    }
    report.triangles[0] = tris.len();
    // The tets of each triangle, by slot: tets keep their slots below.
    let tri_tets: Vec<(TriId, Vec<TetId>)> = tris.iter().map(|f| (*f, mesh.tri_tets(*f))).collect();
    let inside: Vec<VertId> = mesh
        .verts()
        .filter(|v| {
            mesh.vert_class(*v)
                .is_some_and(|e| e.dim == 2 && faces.binary_search(&e.tag).is_ok())
        })
        .collect();
    let mut copy_of: BTreeMap<VertId, VertId> = BTreeMap::new();
    for v in inside {
        let face = mesh.vert_class(v).map_or(0, |e| e.tag);
        let sides = star_sides(mesh, v, face);
        if sides.len() != 2 {
            return Err(SlitError::NotTwoSides {
                vert: v,
                face,
                pieces: sides.len(),
            });
        }
        let copy = mesh.add_vertex(mesh.coord(v), mesh.vert_class(v), mesh.vert_params(v));
        for t in &sides[1] {
            let tv = mesh.tet(*t);
            let region = mesh.tet_region(*t);
            mesh.remove_tet(*t);
            let nt = mesh.add_tet(tv.map(|x| if x == v { copy } else { x }), region);
            debug_assert_eq!(nt, *t, "a freed tet slot is reused first");
        }
        copy_of.insert(v, copy);
        report.copies.push((v, copy));
    }
    for (f, tets) in tri_tets {
        let tv = mesh.tri(f);
        let tag = mesh.tri_face(f);
        mesh.remove_tri(f);
        for t in tets {
            let own = mesh.tet(t);
            let mut key = tv.map(|x| match copy_of.get(&x) {
                Some(c) if own.contains(c) => *c,
                _ => x,
            });
            key.sort_unstable();
            let oriented = mesh.oriented_face(t, key).unwrap_or(key);
            mesh.add_tri(oriented, tag);
        }
    }
    report.triangles[1] = on_faces(mesh).len();
    mesh.update_slit_faces();
    Ok(report)
}

/// Split every edge of the faces' triangles that joins two vertices off the face's inside
/// and carries no segment. Returns how many.
fn split_chords(
    mesh: &mut Mesh,
    model: Option<&dyn GeometricModel>,
    faces: &[i32],
) -> Result<usize, SlitError> {
    let mut chords: Vec<([VertId; 2], i32)> = Vec::new();
    for f in mesh.tris() {
        let tag = mesh.tri_face(f);
        if faces.binary_search(&tag).is_err() {
            continue;
        }
        let tv = mesh.tri(f);
        let inside = |v: VertId| mesh.vert_class(v) == Some(GeomEntity::face(tag));
        for (a, b) in [(0, 1), (1, 2), (0, 2)] {
            let (x, y) = (tv[a].min(tv[b]), tv[a].max(tv[b]));
            if !inside(x) && !inside(y) && !mesh.has_edge_seg(x, y) {
                chords.push(([x, y], tag));
            }
        }
    }
    chords.sort_unstable();
    chords.dedup();
    for ([a, b], tag) in &chords {
        split_chord(mesh, model, *a, *b, *tag)?;
    }
    Ok(chords.len())
}

/// Split chord `ab` of face `tag` at its mid-point on the face.
fn split_chord(
    mesh: &mut Mesh,
    model: Option<&dyn GeometricModel>,
    a: VertId,
    b: VertId,
    tag: i32,
) -> Result<(), SlitError> {
    let face = GeomEntity::face(tag);
    let mid = 0.5 * (mesh.coord(a) + mesh.coord(b));
    let (pos, params): (DVec3, Params) = match model {
        Some(m) => m.closest_point(face, mid, None)?,
        None => (mid, NO_PARAMS),
    };
    let tets = mesh.edge_tets(a, b);
    let inverts = tets.iter().any(|t| {
        let tv = mesh.tet(*t);
        [a, b].iter().any(|end| {
            let p = tv.map(|x| if x == *end { pos } else { mesh.coord(x) });
            crate::mesh::signed_volume(p) <= 0.0
        })
    });
    if inverts {
        return Err(SlitError::ChordSplitInverts {
            face: tag,
            edge: [a, b],
        });
    }
    let m = mesh.add_vertex(pos, Some(face), params);
    for t in tets {
        let tv = mesh.tet(t);
        let region = mesh.tet_region(t);
        mesh.remove_tet(t);
        for end in [a, b] {
            mesh.add_tet(tv.map(|x| if x == end { m } else { x }), region);
        }
    }
    for f in mesh.edge_tris(a, b) {
        let fv = mesh.tri(f);
        let ftag = mesh.tri_face(f);
        mesh.remove_tri(f);
        for end in [a, b] {
            mesh.add_tri(fv.map(|x| if x == end { m } else { x }), ftag);
        }
    }
    Ok(())
}

/// The tets around `v` grouped into the pieces that faces through `v` join, not counting
/// the triangles of model face `face` (which separate the two sides). Each piece sorted by
/// id, pieces ordered by their lowest tet id.
fn star_sides(mesh: &Mesh, v: VertId, face: i32) -> Vec<Vec<TetId>> {
    let mut star: Vec<TetId> = mesh.vert_tets(v).to_vec();
    star.sort_unstable();
    let on_face: Vec<[VertId; 3]> = mesh
        .vert_tris(v)
        .iter()
        .filter(|f| mesh.tri_face(**f) == face)
        .map(|f| {
            let mut k = mesh.tri(*f);
            k.sort_unstable();
            k
        })
        .collect();
    let mut by_face: BTreeMap<[VertId; 3], Vec<usize>> = BTreeMap::new();
    for (i, t) in star.iter().enumerate() {
        let tv = mesh.tet(*t);
        for lf in crate::mesh::TET_FACES {
            let mut k = [tv[lf[0]], tv[lf[1]], tv[lf[2]]];
            if !k.contains(&v) {
                continue;
            }
            k.sort_unstable();
            if !on_face.contains(&k) {
                by_face.entry(k).or_default().push(i);
            }
        }
    }
    let mut piece: Vec<usize> = (0..star.len()).collect();
    fn root(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for users in by_face.values() {
        for w in users.windows(2) {
            let (ra, rb) = (root(&mut piece, w[0]), root(&mut piece, w[1]));
            piece[ra.max(rb)] = ra.min(rb);
        }
    }
    let mut groups: BTreeMap<usize, Vec<TetId>> = BTreeMap::new();
    for (i, t) in star.iter().enumerate() {
        let r = root(&mut piece, i);
        groups.entry(r).or_default().push(*t);
    }
    groups.into_values().collect()
}

/// The side of model face `face`'s CAD normal that vertex `v` (inside that slit face) and
/// its tets are on: [`Side::Front`] when its tets lie where the normal points. None when
/// `v` is not inside a slit face. One closest-point query (seeded by the vertex's
/// parameters) and one normal evaluation.
pub fn side_of_vertex(
    mesh: &Mesh,
    model: &dyn GeometricModel,
    v: VertId,
) -> Result<Option<Side>, GeomError> {
    let Some(face) = mesh.slit_face_of(v) else {
        return Ok(None);
    };
    let Some(away) = mesh.slit_away_normal(v) else {
        return Ok(None);
    };
    let e = GeomEntity::face(face);
    let p = mesh.vert_params(v);
    let hint = p.iter().all(|x| x.is_finite()).then_some(p);
    let (_, uv) = model.closest_point(e, mesh.coord(v), hint)?;
    let n = model.normal(e, uv, None)?;
    Ok(Some(if away.dot(n) < 0.0 {
        Side::Front
    } else {
        Side::Back
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{fixtures, Violation};

    fn inside_plate(m: &Mesh) -> Vec<VertId> {
        m.verts()
            .filter(|v| m.vert_class(*v) == Some(GeomEntity::face(7)))
            .collect()
    }

    #[test]
    fn the_fixture_holds_the_plate_as_interface_triangles() {
        let m = fixtures::kuhn_grid_with_plate(4);
        assert!(m.check().is_empty(), "{:?}", m.check());
        assert_eq!(m.embedded_faces(), vec![7]);
        assert!(m.slit_faces().is_empty());
        assert_eq!(m.tris().filter(|f| m.tri_face(*f) == 7).count(), 8);
    }

    #[test]
    fn splitting_copies_every_inside_vertex_and_doubles_the_triangles() {
        for (n, chords) in [(4, 2), (8, 2)] {
            let mut m = fixtures::kuhn_grid_with_plate(n);
            let (nv, nt) = (m.n_verts(), m.n_tets());
            let plate_tris = m.tris().filter(|f| m.tri_face(*f) == 7).count();
            let inside = inside_plate(&m).len();
            let r = split_embedded(&mut m, None).unwrap();
            assert_eq!(r.faces, vec![7]);
            assert_eq!(r.chords_split, chords, "n = {n}");
            // A chord split adds one inside vertex, two plate triangles and two tets per
            // tet around it.
            let inside_now = inside + chords;
            assert_eq!(r.copies.len(), inside_now, "n = {n}");
            assert_eq!(
                m.n_verts(),
                nv + chords + inside_now,
                "chord vertices and copies"
            );
            assert_eq!(
                r.triangles,
                [plate_tris + 2 * chords, 2 * (plate_tris + 2 * chords)]
            );
            assert!(m.n_tets() > nt);
            assert_eq!(m.slit_faces(), &[7]);
            assert!(m.check().is_empty(), "n = {n}: {:?}", m.check());
            for f in m.tris().filter(|f| m.tri_face(*f) == 7) {
                assert_eq!(m.tri_tets(f).len(), 1, "triangle {f}");
            }
            for (a, b) in &r.copies {
                assert!(m.are_slit_copies(*a, *b), "{a} {b}");
            }
            // The rim stays shared: rim vertices are used by tets on both sides.
            let corner = fixtures::vertex_at(&m, DVec3::new(0.5, 0.25, 0.25));
            let xs: Vec<f64> = m
                .vert_tets(corner)
                .iter()
                .map(|t| m.tet_points(*t).iter().map(|p| p.x).sum::<f64>() / 4.0)
                .collect();
            assert!(xs.iter().any(|x| *x < 0.5) && xs.iter().any(|x| *x > 0.5));
        }
    }

    #[test]
    fn splitting_is_deterministic_and_twice_is_a_no_op() {
        let mut a = fixtures::kuhn_grid_with_plate(8);
        let mut b = a.clone();
        let ra = split_embedded(&mut a, None).unwrap();
        let rb = split_embedded(&mut b, None).unwrap();
        assert_eq!(ra, rb);
        assert_eq!(a.tet_slots(), b.tet_slots());
        let again = split_embedded(&mut a, None).unwrap();
        assert!(again.faces.is_empty() && again.already_slit == vec![7]);
        assert_eq!(a.tet_slots(), b.tet_slots());
    }

    #[test]
    fn a_model_without_embedded_faces_is_refused_by_name() {
        let mut m = fixtures::kuhn_grid(2);
        let e = split_embedded(&mut m, None).unwrap_err();
        assert!(matches!(e, SlitError::NoEmbeddedFace), "{e}");
        assert!(e.to_string().contains("nothing to split"));
    }

    #[test]
    fn the_check_finds_a_tet_that_joins_the_sides_and_a_sewn_triangle() {
        let mut m = fixtures::kuhn_grid_with_plate(8);
        let r = split_embedded(&mut m, None).unwrap();
        // Give one tet of the copy's side the original vertex back.
        let (orig, copy) = r.copies[4];
        let t = m.vert_tets(copy)[0];
        let tv = m.tet(t);
        m.remove_tet(t);
        m.add_tet(tv.map(|x| if x == copy { orig } else { x }), 1);
        let v = m.check();
        assert!(
            v.iter()
                .any(|x| matches!(x, Violation::SlitTetOnOtherSide { .. })),
            "{v:?}"
        );
        // A slit face that the mesh forgot is reported: operations would sew it.
        let mut m = fixtures::kuhn_grid_with_plate(4);
        split_embedded(&mut m, None).unwrap();
        m.set_slit_faces(Vec::new());
        assert!(m
            .check()
            .iter()
            .any(|x| matches!(x, Violation::SlitFaceNotRecorded { face: 7, .. })));
    }
}
