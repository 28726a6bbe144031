//! Edge collapse (seed §3.2, Fig. 12): vertex `remove` is pulled along edge `(remove, keep)`
//! and merged with `keep`. The builder checks the topological rules (Fig. 14 against the
//! model topology, the link condition, doubled and pinched cells) and returns a cavity or the
//! named [`Veto`]; the caller then assesses the cavity's shape and lengths in metric space
//! under its own [`crate::cavity::Rules`] (SCOREC `maCollapse`: set edge, check class, check
//! topology, build, evaluate, apply or cancel).

use super::edge_entity;
use crate::cavity::{Cavity, MovedVertex, Veto, V};
use crate::mesh::{Mesh, TetId, TriId, VertId, NO_PARAMS, TET_FACES};
use crate::metric::MeshMetric;
use glam::DVec3;

/// Largest angle, degrees, between a boundary triangle's normal before and after a collapse.
/// Beyond it the surface folds or leaves the model too far (tucanos uses 25°).
pub const MAX_NORMAL_TURN_DEG: f64 = 30.0;

/// Fig. 14, the model side: `remove` may go only along an edge classified on its own model
/// entity, and never if it is a model vertex.
fn check_classification(mesh: &Mesh, remove: VertId, keep: VertId) -> Result<(), Veto> {
    let Some(class) = mesh.vert_class(remove) else {
        return Err(Veto::Classification("unclassified vertex"));
    };
    if class.dim == 0 {
        return Err(Veto::Classification("a model vertex is never removed"));
    }
    if edge_entity(mesh, remove, keep) != Some(class) {
        return Err(Veto::Classification(
            "the edge is not classified on the removed vertex's model entity",
        ));
    }
    Ok(())
}

/// Every re-attached tet keeps a positive volume with the merged vertex at `pos` (`keep`'s
/// own position for a plain collapse, where `keep`'s other tets do not change; any other
/// point moves them too, so they are checked as well): checked first because it refuses most
/// collapses and costs one determinant per tet.
fn check_volumes(mesh: &Mesh, remove: VertId, keep: VertId, pos: DVec3) -> Result<(), Veto> {
    let keep_moves = pos != mesh.coord(keep);
    for (v, other) in [(remove, keep), (keep, remove)] {
        if v == keep && !keep_moves {
            break;
        }
        for t in mesh.vert_tets(v) {
            let tv = mesh.tet(*t);
            if tv.contains(&other) {
                continue;
            }
            let p = tv.map(|x| if x == v { pos } else { mesh.coord(x) });
            if crate::mesh::signed_volume(p) <= 0.0 {
                return Err(Veto::Inverted);
            }
        }
    }
    Ok(())
}

fn common_sorted(a: &[VertId], b: &[VertId]) -> Vec<VertId> {
    a.iter()
        .copied()
        .filter(|x| b.binary_search(x).is_ok())
        .collect()
}

fn sorted_dedup(mut v: Vec<VertId>) -> Vec<VertId> {
    v.sort_unstable();
    v.dedup();
    v
}

/// The link condition at each level of the complex: vertices joined to both ends by tets,
/// by boundary triangles and by segments must be exactly those of the cells around the edge.
/// Violating it pinches the mesh (two cells glued along a face or edge they should not
/// share). `tets` are the tets around the edge ([`Mesh::edge_tets`]), which every caller
/// has already found.
fn check_link(mesh: &Mesh, a: VertId, b: VertId, tets: &[TetId]) -> Result<(), Veto> {
    let mut ring = Vec::with_capacity(2 * tets.len());
    ring.extend(
        tets.iter()
            .flat_map(|t| mesh.tet(*t))
            .filter(|x| *x != a && *x != b),
    );
    let ring = sorted_dedup(ring);
    // Every common neighbour in the ring: `b`'s neighbours are scanned with repeats
    // against `a`'s sorted ones, which costs less than sorting them too.
    let na = mesh.vert_neighbours(a);
    if mesh
        .vert_tets(b)
        .iter()
        .flat_map(|t| mesh.tet(*t))
        .any(|x| {
            x != a && x != b && na.binary_search(&x).is_ok() && ring.binary_search(&x).is_err()
        })
    {
        return Err(Veto::Topology("link condition (tets)"));
    }
    let tri_nbrs = |v: VertId| {
        sorted_dedup(
            mesh.vert_tris(v)
                .iter()
                .flat_map(|f| mesh.tri(*f))
                .filter(|x| *x != v)
                .collect(),
        )
    };
    let tri_ring = sorted_dedup(
        mesh.edge_tris(a, b)
            .iter()
            .flat_map(|f| mesh.tri(*f))
            .filter(|x| *x != a && *x != b)
            .collect(),
    );
    if common_sorted(&tri_nbrs(a), &tri_nbrs(b))
        .iter()
        .any(|x| tri_ring.binary_search(x).is_err())
    {
        return Err(Veto::Topology("link condition (boundary triangles)"));
    }
    let seg_nbrs = |v: VertId| {
        sorted_dedup(
            mesh.vert_segs(v)
                .iter()
                .flat_map(|s| mesh.seg(*s))
                .filter(|x| *x != v)
                .collect(),
        )
    };
    let sa = seg_nbrs(a);
    if common_sorted(&sa, &seg_nbrs(b))
        .iter()
        .any(|x| *x != a && *x != b)
    {
        return Err(Veto::Topology("link condition (segments)"));
    }
    Ok(())
}

fn sorted4(v: [VertId; 4]) -> [VertId; 4] {
    let mut s = v;
    s.sort_unstable();
    s
}

fn sorted3(v: [VertId; 3]) -> [VertId; 3] {
    let mut s = v;
    s.sort_unstable();
    s
}

/// A sorted triple of vertex ids as one integer, to sort and search faces.
#[inline]
fn face_key(f: [VertId; 3]) -> u128 {
    let [a, b, c] = sorted3(f);
    (u128::from(a.0) << 64) | (u128::from(b.0) << 32) | u128::from(c.0)
}

fn normal(mesh: &Mesh, f: [VertId; 3]) -> DVec3 {
    let p = f.map(|v| mesh.coord(v));
    (p[1] - p[0]).cross(p[2] - p[0])
}

/// The tets around edge `(remove, keep)` ([`Mesh::edge_tets`]), or a veto when it is not an
/// edge of the mesh.
fn tets_of_edge(mesh: &Mesh, remove: VertId, keep: VertId) -> Result<Vec<TetId>, Veto> {
    let tets = if remove == keep {
        Vec::new()
    } else {
        mesh.edge_tets(remove, keep)
    };
    if tets.is_empty() {
        return Err(Veto::Topology("not an edge"));
    }
    Ok(tets)
}

/// The cavity of collapsing edge `(remove, keep)` with `remove` merged into `keep`, or the
/// rule that forbids it. Checked here: Fig. 14 against the model topology (the removed
/// vertex's own entity, model vertices stay), the link condition, no doubled tet, triangle
/// or segment, no boundary triangle turned interior, every model edge and face keeps a mesh
/// entity, no boundary normal turns by more than [`MAX_NORMAL_TURN_DEG`]. `keep` does not
/// move, so a boundary vertex that survives stays on the CAD. Shape and metric lengths are
/// the caller's to assess. Cost: O(local) (the stars of both vertices).
pub fn collapse_edge(mesh: &Mesh, remove: VertId, keep: VertId) -> Result<Cavity, Veto> {
    let edge_tets = tets_of_edge(mesh, remove, keep)?;
    check_classification(mesh, remove, keep)?;
    check_volumes(mesh, remove, keep, mesh.coord(keep))?;
    check_link(mesh, remove, keep, &edge_tets)?;
    build(mesh, remove, keep)
}

/// [`collapse_edge`] under a length cap: a collapse that would make an edge longer than
/// `max_length` in metric space is refused as [`Veto::TooLong`] right after the volume check,
/// before the link condition is checked and the cells are built (most collapses that
/// coarsening tries fail on one of these two, and both are cheap). `keep` does not move, so
/// the new edges are those from `keep` to the neighbours of `remove` outside the edge's ring,
/// measured with the vertices' own metrics: exactly the lengths [`Cavity::assess`] finds on
/// the cavity (a neighbour of both outside the ring fails the link condition instead).
pub fn collapse_edge_within(
    mesh: &Mesh,
    field: &MeshMetric,
    remove: VertId,
    keep: VertId,
    max_length: f64,
) -> Result<Cavity, Veto> {
    let edge_tets = tets_of_edge(mesh, remove, keep)?;
    check_classification(mesh, remove, keep)?;
    check_volumes(mesh, remove, keep, mesh.coord(keep))?;
    // Both lists sized at once (collected from flat maps, they grew by doubling).
    let mut ring: Vec<VertId> = Vec::with_capacity(4 * edge_tets.len());
    ring.extend(edge_tets.iter().flat_map(|t| mesh.tet(*t)));
    ring.sort_unstable();
    ring.dedup();
    let star = mesh.vert_tets(remove);
    let mut far: Vec<VertId> = Vec::with_capacity(2 * star.len());
    far.extend(
        star.iter()
            .flat_map(|t| mesh.tet(*t))
            .filter(|u| ring.binary_search(u).is_err()),
    );
    far.sort_unstable();
    far.dedup();
    if far
        .iter()
        .any(|u| field.length(mesh, keep, *u) > max_length)
    {
        return Err(Veto::TooLong);
    }
    check_link(mesh, remove, keep, &edge_tets)?;
    build(mesh, remove, keep)
}

/// The cells of collapsing `remove` into `keep`, with the rules that need them built.
fn build(mesh: &Mesh, remove: VertId, keep: VertId) -> Result<Cavity, Veto> {
    let sub = |x: VertId| if x == remove { keep } else { x };
    let mut c = Cavity {
        remove_verts: vec![remove],
        ..Default::default()
    };
    // Tets: those on the edge vanish, the rest of the removed vertex's star is re-attached.
    // Every list sized at once (filled by pushes and filters, they grew by doubling).
    let star: Vec<TetId> = mesh.vert_tets(remove).to_vec();
    let keep_star = mesh.vert_tets(keep);
    let mut keep_only: Vec<TetId> = Vec::with_capacity(keep_star.len());
    keep_only.extend(
        keep_star
            .iter()
            .copied()
            .filter(|t| !mesh.tet(*t).contains(&remove)),
    );
    let keep_keys: Vec<[VertId; 4]> = keep_only.iter().map(|t| sorted4(mesh.tet(*t))).collect();
    let mut new_tets: Vec<[VertId; 4]> = Vec::with_capacity(star.len());
    c.remove_tets.reserve_exact(star.len());
    c.add_tets.reserve_exact(star.len());
    for t in &star {
        c.remove_tets.push(*t);
        let tv = mesh.tet(*t);
        if tv.contains(&keep) {
            continue;
        }
        let nv = tv.map(sub);
        if keep_keys.contains(&sorted4(nv)) {
            return Err(Veto::Topology("a tet would be doubled"));
        }
        new_tets.push(nv);
        c.add_tets.push((nv.map(V::Old), mesh.tet_region(*t)));
    }
    // Faces of the new tets must keep their number of users; a boundary triangle must not
    // gain a tet on its outer side.
    let mut face_uses: Vec<u128> = Vec::with_capacity(3 * (keep_only.len() + new_tets.len()));
    for tv in keep_only
        .iter()
        .map(|t| mesh.tet(*t))
        .chain(new_tets.iter().copied())
    {
        for lf in TET_FACES {
            let f = [tv[lf[0]], tv[lf[1]], tv[lf[2]]];
            if f.contains(&keep) {
                face_uses.push(face_key(f));
            }
        }
    }
    face_uses.sort_unstable();
    let uses_after = |f: [VertId; 3]| {
        let k = face_key(f);
        let lo = face_uses.partition_point(|x| *x < k);
        let hi = face_uses.partition_point(|x| *x <= k);
        hi - lo
    };
    if face_uses.windows(3).any(|w| w[0] == w[2]) {
        return Err(Veto::Topology("a face would be shared by three tets"));
    }
    // Triangles.
    let keep_tris: Vec<TriId> = mesh
        .vert_tris(keep)
        .iter()
        .copied()
        .filter(|f| !mesh.tri(*f).contains(&remove))
        .collect();
    let keep_tri_keys: Vec<[VertId; 3]> = keep_tris.iter().map(|f| sorted3(mesh.tri(*f))).collect();
    let cos_max = MAX_NORMAL_TURN_DEG.to_radians().cos();
    for f in mesh.vert_tris(remove) {
        c.remove_tris.push(*f);
        let fv = mesh.tri(*f);
        if fv.contains(&keep) {
            continue;
        }
        let nv = fv.map(sub);
        let k = sorted3(nv);
        if keep_tri_keys.contains(&k) {
            return Err(Veto::Topology("a triangle would be doubled"));
        }
        let before = mesh.vert_tets(remove).iter().filter(|t| {
            let tv = mesh.tet(**t);
            fv.iter().all(|x| tv.contains(x))
        });
        if uses_after(k) != before.count() {
            return Err(Veto::Topology("a boundary triangle would turn interior"));
        }
        let (n0, n1) = (normal(mesh, fv), normal(mesh, nv));
        if n0.dot(n1) < cos_max * n0.length() * n1.length() {
            return Err(Veto::Geometry("a boundary normal would turn too far"));
        }
        c.add_tris.push((nv.map(V::Old), mesh.tri_face(*f)));
    }
    for f in &keep_tris {
        let fv = mesh.tri(*f);
        let before = mesh.vert_tets(keep).iter().filter(|t| {
            let tv = mesh.tet(**t);
            fv.iter().all(|x| tv.contains(x))
        });
        if uses_after(sorted3(fv)) != before.count() {
            return Err(Veto::Topology("a boundary triangle would turn interior"));
        }
    }
    // Segments.
    for s in mesh.vert_segs(remove) {
        c.remove_segs.push(*s);
        let sv = mesh.seg(*s);
        if sv.contains(&keep) {
            continue;
        }
        c.add_segs
            .push((sv.map(|x| V::Old(sub(x))), mesh.seg_edge(*s)));
    }
    check_entities_keep_cells(mesh, &c)?;
    Ok(c)
}

/// The cavity of merging the interior edge `(remove, keep)` at the physical point `pos`:
/// `remove` goes and `keep` moves to `pos` (an edge contraction to a point, as an edge
/// collapse followed by the relocation of the kept vertex, in one cavity). Offered where
/// [`collapse_edge`] would invert a tet whichever end is kept: in the seed's shock front
/// 1,176 of the 3,188 short edges in that state merge at an interior point without
/// inverting (measured at 02c179d). Both vertices must lie inside a region (so no boundary
/// cell changes and no vertex leaves the CAD); the topological rules are
/// [`collapse_edge`]'s, and `pos` must leave every re-attached and moved tet with a
/// positive volume. Shape and metric lengths are the caller's to assess (the moved vertex's
/// metric is re-evaluated there).
pub fn collapse_edge_to(
    mesh: &Mesh,
    remove: VertId,
    keep: VertId,
    pos: DVec3,
) -> Result<Cavity, Veto> {
    let interior = |v: VertId| mesh.vert_class(v).is_some_and(|e| e.dim == 3);
    if !interior(remove) || !interior(keep) {
        return Err(Veto::Classification(
            "an edge is merged at a point only inside a region",
        ));
    }
    if !pos.is_finite() {
        return Err(Veto::Geometry("the merge point is not finite"));
    }
    let edge_tets = tets_of_edge(mesh, remove, keep)?;
    check_volumes(mesh, remove, keep, pos)?;
    check_classification(mesh, remove, keep)?;
    check_link(mesh, remove, keep, &edge_tets)?;
    let mut c = build(mesh, remove, keep)?;
    // The kept vertex's own tets are rebuilt over the same vertices, so that the evaluation
    // sees them at its new position.
    for t in mesh.vert_tets(keep) {
        let tv = mesh.tet(*t);
        if tv.contains(&remove) {
            continue;
        }
        c.remove_tets.push(*t);
        c.add_tets.push((tv.map(V::Old), mesh.tet_region(*t)));
    }
    c.move_verts.push(MovedVertex {
        vert: keep,
        pos,
        params: NO_PARAMS,
    });
    Ok(c)
}

/// No model face or edge may lose its last triangle or segment. O(cells of the cavity),
/// from the mesh's per-entity counts.
pub(crate) fn check_entities_keep_cells(mesh: &Mesh, c: &Cavity) -> Result<(), Veto> {
    for f in &c.remove_tris {
        let tag = mesh.tri_face(*f);
        if c.add_tris.iter().any(|(_, t)| *t == tag) {
            continue;
        }
        let removed = c
            .remove_tris
            .iter()
            .filter(|g| mesh.tri_face(**g) == tag)
            .count();
        if mesh.face_tri_count(tag) <= removed {
            return Err(Veto::Topology("a model face would lose its last triangle"));
        }
    }
    for s in &c.remove_segs {
        let tag = mesh.seg_edge(*s);
        if c.add_segs.iter().any(|(_, t)| *t == tag) {
            continue;
        }
        let removed = c
            .remove_segs
            .iter()
            .filter(|g| mesh.seg_edge(**g) == tag)
            .count();
        if mesh.edge_seg_count(tag) <= removed {
            return Err(Veto::Topology("a model edge would lose its last segment"));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cavity::{QualityRule, Rules};
    use crate::mesh::{fixtures, GeomEntity, NO_PARAMS};
    use crate::metric::Isotropic;

    use crate::mesh::fixtures::vertex_at as find;

    #[test]
    fn a_model_vertex_is_never_removed() {
        let m = fixtures::kuhn_grid(2);
        let corner = find(&m, DVec3::ZERO);
        for w in m.vert_neighbours(corner) {
            assert_eq!(
                collapse_edge(&m, corner, w).unwrap_err(),
                Veto::Classification("a model vertex is never removed")
            );
        }
    }

    #[test]
    fn a_vertex_moves_only_along_its_own_entity() {
        let m = fixtures::kuhn_grid(2);
        // A vertex of face z = 0 pulled into the interior, and a vertex of a box edge pulled
        // across a face: both would leave their model entity (Fig. 14).
        let on_face = find(&m, DVec3::new(0.5, 0.5, 0.0));
        let inside = find(&m, DVec3::new(0.5, 0.5, 0.5));
        let on_edge = find(&m, DVec3::new(0.5, 0.0, 0.0));
        let face_vertex = find(&m, DVec3::new(0.5, 0.5, 0.0));
        let why =
            Veto::Classification("the edge is not classified on the removed vertex's model entity");
        assert_eq!(collapse_edge(&m, on_face, inside).unwrap_err(), why);
        assert_eq!(collapse_edge(&m, on_edge, face_vertex).unwrap_err(), why);
        // Along its own face it may go.
        let along = find(&m, DVec3::new(1.0, 0.5, 0.0));
        assert!(
            collapse_edge(&m, on_face, along).is_ok() || m.edge_tets(on_face, along).is_empty()
        );
    }

    #[test]
    fn the_link_condition_refuses_a_pinch() {
        // Tet abcd, plus two tets far away that share vertex x, one with a and one with b: a
        // and b have the common neighbour x, which is not in the ring of edge ab.
        let mut m = Mesh::new();
        let r = Some(GeomEntity::region(1));
        let p =
            |m: &mut Mesh, x: f64, y: f64, z: f64| m.add_vertex(DVec3::new(x, y, z), r, NO_PARAMS);
        let a = p(&mut m, 0.0, 0.0, 0.0);
        let b = p(&mut m, 1.0, 0.0, 0.0);
        let c = p(&mut m, 0.0, 1.0, 0.0);
        let d = p(&mut m, 0.0, 0.0, 1.0);
        let x = p(&mut m, 0.5, -5.0, 0.0);
        let y2 = p(&mut m, 2.0, -6.0, 0.0);
        let z2 = p(&mut m, 0.5, -6.0, 2.0);
        let y3 = p(&mut m, -1.0, -6.0, 0.0);
        let z3 = p(&mut m, 0.5, -6.0, -2.0);
        for mut tv in [[a, b, c, d], [b, x, y2, z2], [a, x, y3, z3]] {
            if crate::mesh::signed_volume(tv.map(|v| m.coord(v))) < 0.0 {
                tv.swap(2, 3);
            }
            m.add_tet(tv, 1);
        }
        assert_eq!(
            collapse_edge(&m, b, a).unwrap_err(),
            Veto::Topology("link condition (tets)")
        );
    }

    #[test]
    fn a_collapse_that_would_double_a_triangle_is_refused() {
        // One tet whose four faces are all triangles of one model face (a closed surface, as
        // a sphere meshed by a single tet): every link holds, but pulling d onto a turns
        // triangle bcd into a second copy of abc.
        let mut m = Mesh::new();
        let f = Some(GeomEntity::face(1));
        let a = m.add_vertex(DVec3::new(0.0, 0.0, 0.0), f, NO_PARAMS);
        let b = m.add_vertex(DVec3::new(1.0, 0.0, 0.0), f, NO_PARAMS);
        let c = m.add_vertex(DVec3::new(0.0, 1.0, 0.0), f, NO_PARAMS);
        let d = m.add_vertex(DVec3::new(0.0, 0.0, 1.0), f, NO_PARAMS);
        m.add_tet([a, b, c, d], 1);
        for tri in [[b, c, d], [a, d, c], [a, b, d], [a, c, b]] {
            m.add_tri(tri, 1);
        }
        assert_eq!(
            collapse_edge(&m, d, a).unwrap_err(),
            Veto::Topology("a triangle would be doubled")
        );
    }

    #[test]
    fn an_inverting_collapse_is_refused_before_anything_else() {
        let m = fixtures::kuhn_grid(2);
        let inside = find(&m, DVec3::new(0.5, 0.5, 0.5));
        let vetoes: Vec<Veto> = m
            .vert_neighbours(inside)
            .into_iter()
            .filter_map(|w| collapse_edge(&m, inside, w).err())
            .collect();
        assert!(vetoes.contains(&Veto::Inverted), "{vetoes:?}");
    }

    #[test]
    fn a_model_entity_keeps_its_last_cells() {
        let m = fixtures::kuhn_grid(1);
        // A cavity that takes away every triangle of face z = 0 and adds none back.
        let tag = m.tri_face(
            m.tris()
                .find(|f| m.tri(*f).iter().all(|v| m.coord(*v).z == 0.0))
                .unwrap(),
        );
        let c = Cavity {
            remove_tris: m.tris().filter(|f| m.tri_face(*f) == tag).collect(),
            ..Default::default()
        };
        assert_eq!(
            check_entities_keep_cells(&m, &c).unwrap_err(),
            Veto::Topology("a model face would lose its last triangle")
        );
        let tag = m.seg_edge(m.segs().next().unwrap());
        let c = Cavity {
            remove_segs: m.segs().filter(|s| m.seg_edge(*s) == tag).collect(),
            ..Default::default()
        };
        assert_eq!(
            check_entities_keep_cells(&m, &c).unwrap_err(),
            Veto::Topology("a model edge would lose its last segment")
        );
    }

    #[test]
    fn every_allowed_collapse_leaves_a_valid_classified_mesh() {
        // Every directed edge of a 3×3×3 grid: the refused ones say why, the accepted ones
        // leave Mesh::check clean (conformity, classification closure, every model entity
        // meshed), the volume unchanged and the kept vertex where it was.
        let src = Isotropic::new(0.5).unwrap();
        let base = fixtures::kuhn_grid(3);
        let vol: f64 = base.tets().map(|t| base.tet_volume(t)).sum();
        let rules = Rules {
            flat: 1e-6,
            max_length: f64::INFINITY,
            quality: QualityRule::Floor(0.0),
        };
        let (mut applied, mut refused) = (0, 0);
        for [a, b] in base.edges() {
            for (remove, keep) in [(a, b), (b, a)] {
                let mut m = base.clone();
                let mut field = MeshMetric::new(&src, &m).unwrap();
                let Ok(c) = collapse_edge(&m, remove, keep)
                    .and_then(|c| c.assess(&m, &field, &rules).map(|_| c))
                else {
                    refused += 1;
                    continue;
                };
                let x = m.coord(keep);
                c.apply(&mut m, &mut field);
                applied += 1;
                assert!(
                    m.check().is_empty(),
                    "collapse {remove}->{keep}: {:?}",
                    m.check()
                );
                assert!(!m.is_vert_alive(remove));
                assert_eq!(m.coord(keep), x, "the kept vertex does not move");
                let v2: f64 = m.tets().map(|t| m.tet_volume(t)).sum();
                assert!((vol - v2).abs() < 1e-12);
            }
        }
        assert!(
            applied > 50 && refused > 50,
            "{applied} applied, {refused} refused"
        );
    }

    #[test]
    fn merging_interior_edges_at_points_leaves_a_valid_mesh() {
        // Every interior edge of a 4×4×4 grid merged at its mid-point and quarter points:
        // the accepted ones leave Mesh::check clean, no inverted tet, the volume unchanged and
        // the kept vertex at the merge point; an edge with a boundary end is refused.
        let src = Isotropic::new(0.5).unwrap();
        let base = fixtures::kuhn_grid(4);
        let vol: f64 = base.tets().map(|t| base.tet_volume(t)).sum();
        let rules = Rules {
            flat: 1e-6,
            max_length: f64::INFINITY,
            quality: QualityRule::Floor(0.0),
        };
        let interior = |m: &Mesh, v: VertId| m.vert_class(v).is_some_and(|e| e.dim == 3);
        let (mut applied, mut boundary) = (0, 0);
        for [a, b] in base.edges() {
            let (pa, pb) = (base.coord(a), base.coord(b));
            if !interior(&base, a) || !interior(&base, b) {
                boundary += 1;
                assert!(matches!(
                    collapse_edge_to(&base, a, b, (pa + pb) / 2.0),
                    Err(Veto::Classification(_))
                ));
                continue;
            }
            for s in [0.25, 0.5, 0.75] {
                let x = pa + (pb - pa) * s;
                let mut m = base.clone();
                let mut field = MeshMetric::new(&src, &m).unwrap();
                let c = collapse_edge_to(&m, a, b, x).unwrap();
                c.assess(&m, &field, &rules).unwrap();
                c.apply(&mut m, &mut field);
                applied += 1;
                assert!(m.check().is_empty(), "{a}-{b} at {s}: {:?}", m.check());
                assert!(!m.is_vert_alive(a));
                assert_eq!(m.coord(b), x);
                assert!(m.tets().all(|t| m.tet_volume(t) > 0.0));
                let v2: f64 = m.tets().map(|t| m.tet_volume(t)).sum();
                assert!((vol - v2).abs() < 1e-12);
            }
        }
        assert!(
            applied >= 3 * 20 && boundary > 100,
            "{applied} applied, {boundary} on the boundary"
        );
    }

    #[test]
    fn a_merge_point_that_inverts_a_tet_is_refused() {
        let m = fixtures::kuhn_grid(4);
        let a = find(&m, DVec3::new(0.5, 0.5, 0.5));
        let b = find(&m, DVec3::new(0.75, 0.5, 0.5));
        // Far beyond the edge, outside both stars.
        let out = collapse_edge_to(&m, a, b, DVec3::new(2.0, 0.5, 0.5));
        assert_eq!(out.unwrap_err(), Veto::Inverted);
        assert_eq!(
            collapse_edge_to(&m, a, b, DVec3::new(f64::NAN, 0.5, 0.5)).unwrap_err(),
            Veto::Geometry("the merge point is not finite")
        );
    }
}
