//! Edge collapse (seed §3.2, Fig. 12): vertex `remove` is pulled along edge `(remove, keep)`
//! and merged with `keep`. The builder checks the topological rules (Fig. 14 against the
//! model topology, the link condition, doubled and pinched cells) and returns a cavity or the
//! named [`Veto`]; the caller then assesses the cavity's shape and lengths in metric space
//! under its own [`crate::cavity::Rules`] (SCOREC `maCollapse`: set edge, check class, check
//! topology, build, evaluate, apply or cancel).

use super::edge_entity;
use crate::cavity::{Cavity, Veto, V};
use crate::mesh::{Mesh, TetId, TriId, VertId, TET_FACES};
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

/// Every re-attached tet keeps a positive volume: checked first because it refuses most
/// collapses and costs one determinant per tet.
fn check_volumes(mesh: &Mesh, remove: VertId, keep: VertId) -> Result<(), Veto> {
    let x = mesh.coord(keep);
    for t in mesh.vert_tets(remove) {
        let tv = mesh.tet(*t);
        if tv.contains(&keep) {
            continue;
        }
        let p = tv.map(|v| if v == remove { x } else { mesh.coord(v) });
        if crate::mesh::signed_volume(p) <= 0.0 {
            return Err(Veto::Inverted);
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
/// share).
fn check_link(mesh: &Mesh, a: VertId, b: VertId) -> Result<(), Veto> {
    let ring = sorted_dedup(
        mesh.edge_tets(a, b)
            .iter()
            .flat_map(|t| mesh.tet(*t))
            .filter(|x| *x != a && *x != b)
            .collect(),
    );
    let na = mesh.vert_neighbours(a);
    let nb = mesh.vert_neighbours(b);
    if common_sorted(&na, &nb)
        .iter()
        .any(|x| ring.binary_search(x).is_err())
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

fn normal(mesh: &Mesh, f: [VertId; 3]) -> DVec3 {
    let p = f.map(|v| mesh.coord(v));
    (p[1] - p[0]).cross(p[2] - p[0])
}

/// The cavity of collapsing edge `(remove, keep)` with `remove` merged into `keep`, or the
/// rule that forbids it. Checked here: Fig. 14 against the model topology (the removed
/// vertex's own entity, model vertices stay), the link condition, no doubled tet, triangle
/// or segment, no boundary triangle turned interior, every model edge and face keeps a mesh
/// entity, no boundary normal turns by more than [`MAX_NORMAL_TURN_DEG`]. `keep` does not
/// move, so a boundary vertex that survives stays on the CAD. Shape and metric lengths are
/// the caller's to assess. Cost: O(local) (the stars of both vertices).
pub fn collapse_edge(mesh: &Mesh, remove: VertId, keep: VertId) -> Result<Cavity, Veto> {
    let edge_tets = if remove == keep {
        Vec::new()
    } else {
        mesh.edge_tets(remove, keep)
    };
    if edge_tets.is_empty() {
        return Err(Veto::Topology("not an edge"));
    }
    check_classification(mesh, remove, keep)?;
    check_volumes(mesh, remove, keep)?;
    check_link(mesh, remove, keep)?;
    let sub = |x: VertId| if x == remove { keep } else { x };
    let mut c = Cavity {
        remove_verts: vec![remove],
        ..Default::default()
    };
    // Tets: those on the edge vanish, the rest of the removed vertex's star is re-attached.
    let star: Vec<TetId> = mesh.vert_tets(remove).to_vec();
    let keep_only: Vec<TetId> = mesh
        .vert_tets(keep)
        .iter()
        .copied()
        .filter(|t| !mesh.tet(*t).contains(&remove))
        .collect();
    let keep_keys: Vec<[VertId; 4]> = keep_only.iter().map(|t| sorted4(mesh.tet(*t))).collect();
    let mut new_tets: Vec<[VertId; 4]> = Vec::new();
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
    let mut face_uses: Vec<[VertId; 3]> = Vec::new();
    for tv in keep_only
        .iter()
        .map(|t| mesh.tet(*t))
        .chain(new_tets.iter().copied())
    {
        for lf in TET_FACES {
            let f = sorted3([tv[lf[0]], tv[lf[1]], tv[lf[2]]]);
            if f.contains(&keep) {
                face_uses.push(f);
            }
        }
    }
    face_uses.sort_unstable();
    let uses_after = |f: [VertId; 3]| {
        let lo = face_uses.partition_point(|x| *x < f);
        let hi = face_uses.partition_point(|x| *x <= f);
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

/// No model face or edge may lose its last triangle or segment.
fn check_entities_keep_cells(mesh: &Mesh, c: &Cavity) -> Result<(), Veto> {
    for f in &c.remove_tris {
        let tag = mesh.tri_face(*f);
        if c.add_tris.iter().any(|(_, t)| *t == tag) {
            continue;
        }
        let survives = mesh
            .tris()
            .any(|g| mesh.tri_face(g) == tag && !c.remove_tris.contains(&g));
        if !survives {
            return Err(Veto::Topology("a model face would lose its last triangle"));
        }
    }
    for s in &c.remove_segs {
        let tag = mesh.seg_edge(*s);
        if c.add_segs.iter().any(|(_, t)| *t == tag) {
            continue;
        }
        let survives = mesh
            .segs()
            .any(|g| mesh.seg_edge(g) == tag && !c.remove_segs.contains(&g));
        if !survives {
            return Err(Veto::Topology("a model edge would lose its last segment"));
        }
    }
    Ok(())
}
