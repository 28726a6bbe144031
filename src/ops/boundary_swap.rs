//! Boundary edge swap (seed §3.3, Table 2 on a model face): an edge on a model face is
//! swapped as two half-rings within that face. The two boundary triangles on the edge, `abp`
//! and `abq`, become `apq` and `bqp` on the same model face, and the tets on each side of the
//! face are rebuilt over a triangulation of that side's half-ring polygon `p … q` closed by
//! the new edge `pq`. An edge on a model edge (a segment) is never swapped.
//!
//! The new boundary triangles must follow the CAD: each one's normal stays within
//! [`super::MAX_NORMAL_TURN_DEG`] of the model face's normal at the closest point to its
//! centroid, and neither turns over against the triangles it replaces.

use super::swap::{ring_triangulations, EdgeSwap, MAX_RING};
use crate::cavity::{Cavity, Veto, V};
use crate::mesh::{GeomEntity, Mesh, TriId, VertId};
use crate::metric::MeshMetric;
use cadapt_geometry::GeometricModel;
use glam::DVec3;

fn tri_normal(p: [DVec3; 3]) -> DVec3 {
    (p[1] - p[0]).cross(p[2] - p[0])
}

/// An edge inside one model face: its two boundary triangles, their apexes and the face.
struct FaceEdge {
    tris: [TriId; 2],
    p: VertId,
    q: VertId,
    tag: i32,
}

/// Edge `ab` as an edge inside one model face, or why it is not: on a model edge, or not on
/// exactly two boundary triangles of one face.
fn face_edge(mesh: &Mesh, a: VertId, b: VertId) -> Result<FaceEdge, Veto> {
    if mesh.has_edge_seg(a, b) {
        return Err(Veto::Classification("the edge lies on a model edge"));
    }
    let tris = mesh.edge_tris(a, b);
    let [t0, t1] = tris[..] else {
        return Err(Veto::Classification("not an edge inside one model face"));
    };
    if mesh.tri_face(t0) != mesh.tri_face(t1) {
        return Err(Veto::Classification("not an edge inside one model face"));
    }
    let apex = |t| mesh.tri(t).into_iter().find(|v| *v != a && *v != b);
    let (Some(p), Some(q)) = (apex(t0), apex(t1)) else {
        return Err(Veto::Topology("a degenerate boundary triangle"));
    };
    Ok(FaceEdge {
        tris: [t0, t1],
        p,
        q,
        tag: mesh.tri_face(t0),
    })
}

/// The best swap of edge `ab` lying on a model face, or why there is none. Each side's
/// half-ring (2 to 6 tets) is triangulated in every way and the best worst η' kept per side
/// (the sides only share the two new boundary triangles). O(local) plus two closest-point
/// queries and two normal evaluations on the CAD.
pub fn best_boundary_swap(
    mesh: &Mesh,
    field: &MeshMetric,
    model: &dyn GeometricModel,
    a: VertId,
    b: VertId,
) -> Result<EdgeSwap, Veto> {
    boundary_swap_above(mesh, field, model, a, b, false)
}

/// [`best_boundary_swap`], or with `raise` only a swap whose every half-ring's best
/// configuration is above the worst η' of the ring's tets ([`super::raising_swap`]): else
/// [`Veto::QualityDrop`].
pub(super) fn boundary_swap_above(
    mesh: &Mesh,
    field: &MeshMetric,
    model: &dyn GeometricModel,
    a: VertId,
    b: VertId,
    raise: bool,
) -> Result<EdgeSwap, Veto> {
    let FaceEdge { tris, p, q, tag } = face_edge(mesh, a, b)?;
    if mesh.has_edge(p, q) {
        return Err(Veto::Topology("the new edge already exists"));
    }
    let Some(ring) = mesh.edge_ring(a, b) else {
        return Err(Veto::Topology("not a manifold edge"));
    };
    let r = &ring.ring;
    let n = r.len();
    let pos = |x: VertId| r.iter().position(|w| *w == x);
    let (Some(ip), Some(iq)) = (pos(p), pos(q)) else {
        return Err(Veto::Topology("boundary triangles off the edge's ring"));
    };
    // The half-rings, each in ring order (tet i spans r[i], r[i+1]): from one boundary apex
    // to the other. An open ring (the domain's boundary) has one; a closed one (a face
    // between two regions, or embedded) has two.
    let mut halves: Vec<Vec<usize>> = Vec::new();
    if ring.closed {
        let walk = |from: usize, to: usize| {
            let mut h = vec![from];
            let mut i = from;
            while i != to {
                i = (i + 1) % n;
                h.push(i);
            }
            h
        };
        halves.push(walk(ip, iq));
        halves.push(walk(iq, ip));
    } else {
        if !((ip == 0 && iq == n - 1) || (iq == 0 && ip == n - 1)) {
            return Err(Veto::Topology("boundary triangles are not the fan's ends"));
        }
        halves.push((0..n).collect());
    }
    let worst_before = ring
        .tets
        .iter()
        .map(|t| field.tet_quality(mesh, *t))
        .fold(f64::INFINITY, f64::min);
    // What each half's configuration must beat, besides the best so far.
    let floor = if raise {
        worst_before
    } else {
        f64::NEG_INFINITY
    };
    let mut cavity = Cavity {
        remove_tets: ring.tets.clone(),
        remove_tris: tris.to_vec(),
        ..Default::default()
    };
    let mut worst_after = f64::INFINITY;
    for h in &halves {
        let m = h.len();
        if !(3..=MAX_RING).contains(&m) {
            return Err(Veto::Topology("half-ring size outside 3..7"));
        }
        // The tets of this side: tet index i spans ring positions i, i+1.
        let side_tets: Vec<_> = h[..m - 1].iter().map(|i| ring.tets[*i]).collect();
        let region = mesh.tet_region(side_tets[0]);
        if side_tets.iter().any(|t| mesh.tet_region(*t) != region) {
            return Err(Veto::Classification("a half-ring spans two regions"));
        }
        let v = |i: usize| r[h[i]];
        let exists_edge = |i: usize, j: usize| !mesh.edge_tets(v(i), v(j)).is_empty();
        let exists_face = |[i, j, k]: [usize; 3]| {
            mesh.vert_tets(v(i)).iter().any(|t| {
                let tv = mesh.tet(*t);
                tv.contains(&v(j)) && tv.contains(&v(k))
            })
        };
        let tets_of = |[i, j, k]: [usize; 3]| [[v(i), v(k), v(j), a], [v(i), v(j), v(k), b]];
        let mut best: Option<(f64, &Vec<[usize; 3]>)> = None;
        for tri in &ring_triangulations()[m] {
            let bar = best.map_or(floor, |(bw, _)| bw);
            let mut w = f64::INFINITY;
            for t in tri {
                let interior = [(t[0], t[1]), (t[1], t[2]), (t[0], t[2])]
                    .iter()
                    .any(|&(i, j)| j - i > 1 && !(i == 0 && j == m - 1) && exists_edge(i, j));
                if interior || exists_face(*t) {
                    w = f64::NEG_INFINITY;
                    break;
                }
                for tv in tets_of(*t) {
                    w = w.min(field.quality(mesh, tv));
                }
                // This triangulation cannot win any more.
                if w <= 0.0 || w <= bar {
                    break;
                }
            }
            if w > 0.0 && w > bar {
                best = Some((w, tri));
            }
        }
        let Some((w, tri)) = best else {
            return Err(if raise {
                Veto::QualityDrop
            } else {
                Veto::Inverted
            });
        };
        worst_after = worst_after.min(w);
        for t in tri {
            for tv in tets_of(*t) {
                cavity.add_tets.push((tv.map(V::Old), region));
            }
        }
    }
    cavity.add_tris = new_boundary_tris(mesh, model, tris, [a, b, p, q], tag)?;
    Ok(EdgeSwap {
        cavity,
        worst_before,
        worst_after,
    })
}

/// The two triangles `a p q` and `b q p` that replace the boundary triangles `tris` on edge
/// `ab` (apexes `p`, `q`) in model face `tag`, oriented like them, each checked against the
/// CAD's normal at the closest point to its centroid.
fn new_boundary_tris(
    mesh: &Mesh,
    model: &dyn GeometricModel,
    tris: [TriId; 2],
    [a, b, p, q]: [VertId; 4],
    tag: i32,
) -> Result<Vec<([V; 3], i32)>, Veto> {
    let stored = |t| tri_normal(mesh.tri(t).map(|x| mesh.coord(x)));
    let (n1, n2) = (stored(tris[0]), stored(tris[1]));
    let surface = n1 + if n1.dot(n2) >= 0.0 { n2 } else { -n2 };
    let face = GeomEntity::face(tag);
    let cos_max = super::MAX_NORMAL_TURN_DEG.to_radians().cos();
    let mut out = Vec::with_capacity(2);
    for mut fv in [[a, p, q], [b, q, p]] {
        let pts = fv.map(|x| mesh.coord(x));
        let mut nn = tri_normal(pts);
        if nn.dot(surface) < 0.0 {
            fv.swap(1, 2);
            nn = -nn;
        }
        if nn.length_squared() == 0.0 {
            return Err(Veto::Geometry("a new boundary triangle is degenerate"));
        }
        let centroid = (pts[0] + pts[1] + pts[2]) / 3.0;
        let hint = fv
            .iter()
            .filter(|x| mesh.vert_class(**x) == Some(face))
            .map(|x| mesh.vert_params(*x))
            .find(|pp| pp[0].is_finite());
        let cad = model
            .closest_point(face, centroid, hint)
            .and_then(|(_, params)| model.normal(face, params, None))
            .map_err(|_| Veto::Geometry("no CAD normal under a new boundary triangle"))?;
        if nn.normalize().dot(cad).abs() < cos_max {
            return Err(Veto::Geometry(
                "a new boundary triangle leaves the CAD normal",
            ));
        }
        out.push((fv.map(V::Old), tag));
    }
    Ok(out)
}

/// The removal of the one tet `a b p q` on edge `ab` when it lies on the domain's boundary
/// with two faces, `abp` and `abq`, on one model face (a cap, as a surface sliver is when all
/// four vertices are on a curved face): the tet leaves the domain, and its faces `apq` and
/// `bqp` become the boundary in their place, checked against the CAD as a boundary swap's
/// triangles are. Refused when `ab` is on a model edge, has other tets, or either new face is
/// already a boundary triangle. Shape is the caller's to assess (the cavity adds no tet).
pub fn remove_cap(
    mesh: &Mesh,
    model: &dyn GeometricModel,
    a: VertId,
    b: VertId,
) -> Result<Cavity, Veto> {
    let FaceEdge { tris, p, q, tag } = face_edge(mesh, a, b)?;
    let tets = mesh.edge_tets(a, b);
    let [t] = tets[..] else {
        return Err(Veto::Topology("not a cap: the edge has more than one tet"));
    };
    let tv = mesh.tet(t);
    if p == q || !tv.contains(&p) || !tv.contains(&q) {
        return Err(Veto::Topology(
            "the boundary triangles are not the tet's faces",
        ));
    }
    if super::face_tri(mesh, [a, p, q]).is_some() || super::face_tri(mesh, [b, p, q]).is_some() {
        return Err(Veto::Topology("a third face of the cap is on the boundary"));
    }
    Ok(Cavity {
        remove_tets: vec![t],
        remove_tris: tris.to_vec(),
        add_tris: new_boundary_tris(mesh, model, tris, [a, b, p, q], tag)?,
        ..Default::default()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures;
    use crate::metric::Isotropic;
    use cadapt_geometry::analytic::AxisBox;

    #[test]
    fn every_boundary_swap_keeps_a_valid_classified_mesh_on_the_face() {
        let model = AxisBox::unit();
        let src = Isotropic::new(0.4).unwrap();
        let base = fixtures::kuhn_grid(2);
        let vol: f64 = base.tets().map(|t| base.tet_volume(t)).sum();
        let (mut swapped, mut on_edges) = (0, 0);
        for [a, b] in base.edges() {
            let mut m = base.clone();
            let mut field = MeshMetric::new(&src, &m).unwrap();
            if !m.edge_segs(a, b).is_empty() {
                on_edges += 1;
                assert!(best_boundary_swap(&m, &field, &model, a, b).is_err());
                continue;
            }
            let Ok(s) = best_boundary_swap(&m, &field, &model, a, b) else {
                continue;
            };
            let e = s.cavity.evaluate(&m, &field);
            assert!(e.is_valid(), "{a}-{b}: {e:?}");
            assert!((e.worst_quality - s.worst_after).abs() < 1e-12);
            let (nt, nf) = (m.n_tets(), m.n_tris());
            s.cavity.apply(&mut m, &mut field);
            swapped += 1;
            assert!(m.check().is_empty(), "swap {a}-{b}: {:?}", m.check());
            assert!(m.edge_tets(a, b).is_empty() && m.edge_tris(a, b).is_empty());
            assert_eq!(
                (m.n_tets(), m.n_tris()),
                (nt, nf),
                "a 2-tet half-ring stays 2"
            );
            let v2: f64 = m.tets().map(|t| m.tet_volume(t)).sum();
            assert!((vol - v2).abs() < 1e-12);
            // Every boundary triangle still lies in one face of the box.
            for f in m.tris() {
                let p = m.tri(f).map(|v| m.coord(v));
                let flat = (0..3).any(|k| {
                    (p[0][k] - p[1][k]).abs() < 1e-15 && (p[0][k] - p[2][k]).abs() < 1e-15
                });
                assert!(flat, "triangle {f} leaves its face");
            }
        }
        assert!(on_edges > 0 && swapped > 0, "{on_edges} {swapped}");
    }

    /// The Kuhn cube with its bottom face fanned around a vertex `e` 0.03 below it (off the
    /// diagonal, so that a cap's inner face is not vertical): the two
    /// tets under the bottom's diagonal are caps (two boundary faces each on face z = 0).
    fn cube_with_caps() -> (Mesh, VertId) {
        let mut m = fixtures::kuhn_cube();
        let at = |m: &Mesh, x, y| fixtures::vertex_at(m, DVec3::new(x, y, 0.0));
        let [c00, c10, c11, c01] = [
            at(&m, 0.0, 0.0),
            at(&m, 1.0, 0.0),
            at(&m, 1.0, 1.0),
            at(&m, 0.0, 1.0),
        ];
        let e = m.add_vertex(DVec3::new(0.6, 0.4, -0.03), None, crate::mesh::NO_PARAMS);
        for mut t in [[e, c00, c10, c11], [e, c11, c01, c00]] {
            if crate::mesh::signed_volume(t.map(|v| m.coord(v))) < 0.0 {
                t.swap(2, 3);
            }
            m.add_tet(t, 1);
        }
        fixtures::classify_on_box(&mut m, &AxisBox::unit(), 0.05);
        assert!(m.check().is_empty(), "{:?}", m.check());
        (m, e)
    }

    #[test]
    fn a_cap_is_removed_and_its_inner_faces_become_the_boundary() {
        let model = AxisBox::unit();
        let src = Isotropic::new(0.4).unwrap();
        let (mut m, e) = cube_with_caps();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        let c10 = fixtures::vertex_at(&m, DVec3::X);
        let c00 = fixtures::vertex_at(&m, DVec3::ZERO);
        // e–c00 is on both caps: not a cap's edge.
        assert!(matches!(
            remove_cap(&m, &model, e, c00),
            Err(Veto::Topology(_))
        ));
        let vol: f64 = m.tets().map(|t| m.tet_volume(t)).sum();
        let (nt, nf) = (m.n_tets(), m.n_tris());
        let c = remove_cap(&m, &model, e, c10)
            .map_err(|v| format!("{v:?}"))
            .unwrap();
        assert!(c.add_tets.is_empty() && c.remove_tets.len() == 1);
        assert!(c.evaluate(&m, &field).is_valid());
        c.apply(&mut m, &mut field);
        assert!(m.check().is_empty(), "{:?}", m.check());
        assert_eq!((m.n_tets(), m.n_tris()), (nt - 1, nf));
        assert!(m.edge_tets(e, c10).is_empty() && m.edge_tris(e, c10).is_empty());
        let v2: f64 = m.tets().map(|t| m.tet_volume(t)).sum();
        assert!((vol - v2 - 0.5 * 0.03 / 3.0).abs() < 1e-12, "{vol} {v2}");
        // The other cap now has three boundary faces: removing it would leave a face with
        // no tet, so it is refused.
        let c01 = fixtures::vertex_at(&m, DVec3::Y);
        assert!(matches!(
            remove_cap(&m, &model, e, c01),
            Err(Veto::Topology(_))
        ));
    }

    #[test]
    fn a_swap_that_tilts_the_surface_off_the_cad_is_refused() {
        // Lift an interior vertex of the z = 0 face: a triangle over it would leave the plane.
        let model = AxisBox::unit();
        let src = Isotropic::new(0.4).unwrap();
        let mut m = fixtures::kuhn_grid(2);
        let c = fixtures::vertex_at(&m, DVec3::new(0.5, 0.5, 0.0));
        m.set_coord(c, DVec3::new(0.5, 0.5, 0.3));
        let field = MeshMetric::new(&src, &m).unwrap();
        let mut geometry = 0;
        for [a, b] in m.edges() {
            if let Err(Veto::Geometry(_)) = best_boundary_swap(&m, &field, &model, a, b) {
                geometry += 1;
            }
        }
        assert!(geometry > 0);
    }
}
