//! [`super::Scheme::Templates`]: the seed's subdivision templates (Fig. 25) as one cavity for
//! the whole pass. Bottom-up as in Fig. 25: a new vertex per marked edge (eq. 16), then each
//! face's triangulation decided once by the face alone ([`super::faces`]), then each tet filled
//! from its faces ([`super::tets`]); the triangles and segments on the marked edges follow the
//! same face decisions. Cost: linear in the tets touched, plus a hash look-up per face.

use super::faces::{diagonal_corner, split_triangle};
use super::tets::{fill_tet, mid, Local, INTERIOR};
use super::RefinePass;
use crate::cavity::{Cavity, NewVertex, V};
use crate::mesh::{GeomEntity, IdMap, Mesh, TetId, VertId, NO_PARAMS, TET_EDGES, TET_FACES};
use crate::metric::{edge_length, MeshMetric, Metric};
use crate::ops::{split_edge, split_parameter};
use glam::{DMat3, DVec3};
use rayon::prelude::*;

/// Tets filled at once on the pool before their fills join the cavity: enough to keep both
/// threads busy, few enough that the fills waiting (about 190 bytes a tet with their
/// vertex maps) stay a few MB, where a pass of millions of tets held them all.
const FILL_CHUNK: usize = 16_384;

fn edge_key(a: VertId, b: VertId) -> [VertId; 2] {
    if a < b {
        [a, b]
    } else {
        [b, a]
    }
}

fn face_key(mut f: [VertId; 3]) -> [VertId; 3] {
    f.sort_unstable();
    f
}

/// The new vertices of a pass, one per marked edge, with their metrics.
struct EdgePoints {
    index: IdMap<[VertId; 2], usize>,
    verts: Vec<NewVertex>,
    metric: Vec<Metric>,
    aspect: Vec<f64>,
}

impl EdgePoints {
    fn of(&self, a: VertId, b: VertId) -> Option<usize> {
        self.index.get(&edge_key(a, b)).copied()
    }
}

/// A point of the pass: an existing vertex or a marked edge's new one.
fn point(mesh: &Mesh, field: &MeshMetric, pts: &EdgePoints, v: V) -> (DVec3, Metric) {
    match v {
        V::Old(x) => (mesh.coord(x), *field.at(x)),
        V::New(i) => (pts.verts[i as usize].pos, pts.metric[i as usize]),
    }
}

/// The corner the diagonal of face `c` ends at, if the face has exactly two marked edges.
fn decide_face(
    mesh: &Mesh,
    field: &MeshMetric,
    pts: &EdgePoints,
    c: [VertId; 3],
) -> Option<VertId> {
    let mids = [0, 1, 2].map(|e| pts.of(c[e], c[(e + 1) % 3]));
    if mids.iter().filter(|m| m.is_some()).count() != 2 {
        return None;
    }
    // Corner i is the one off the unmarked edge (j, k).
    let r = (0..3).find(|&e| mids[(e + 1) % 3].is_none())?;
    let (j, k) = (c[(r + 1) % 3], c[(r + 2) % 3]);
    let (mij, mik) = (mids[r]?, mids[(r + 2) % 3]?);
    let len = |m: usize, x: VertId| {
        let (pm, mm) = point(mesh, field, pts, V::new_vertex(m));
        let (px, mx) = point(mesh, field, pts, V::Old(x));
        edge_length(pm, px, &mm, &mx)
    };
    Some(diagonal_corner(j, k, len(mik, j), len(mij, k)))
}

/// Subdivide every tet, triangle and segment on `edges` by the templates.
pub(super) fn subdivide(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    edges: &[[VertId; 2]],
) -> RefinePass {
    // Fig. 25 lines 2-15: the marked edges' new vertices, and the cells on them.
    let mut pts = EdgePoints {
        index: IdMap::with_capacity_and_hasher(edges.len(), Default::default()),
        verts: Vec::with_capacity(edges.len()),
        metric: Vec::with_capacity(edges.len()),
        aspect: Vec::with_capacity(edges.len()),
    };
    let (mut tets, mut tris, mut segs) = (Vec::new(), Vec::new(), Vec::new());
    // In id order, so that the result does not depend on the order of `edges`.
    let mut keys: Vec<[VertId; 2]> = edges.iter().map(|&[a, b]| edge_key(a, b)).collect();
    keys.sort_unstable();
    keys.dedup();
    let mut split_keys: Vec<[VertId; 2]> = Vec::with_capacity(keys.len());
    // Each edge's split (its point, cells and metric: an analytic metric may cost a CAD
    // query) found on the pool, read only; gathered in key order.
    let splits: Vec<_> = {
        let (mesh, field) = (&*mesh, &*field);
        keys.par_iter()
            .map(|&key| {
                let s = split_parameter(mesh, field, key[0], key[1]);
                let mut split = split_edge(mesh, key[0], key[1], s)?;
                let nv = std::mem::take(&mut split.new_verts).into_iter().next()?;
                let m = field.for_new_vertex(nv.pos, &nv.parents);
                Some((key, split, nv, m))
            })
            .collect()
    };
    for (key, split, nv, m) in splits.into_iter().flatten() {
        pts.aspect.push(m.aspect_ratio());
        pts.metric.push(m);
        pts.index.insert(key, pts.verts.len());
        pts.verts.push(nv);
        split_keys.push(key);
        tets.extend(split.remove_tets);
        tris.extend(split.remove_tris);
        segs.extend(split.remove_segs);
    }
    tets.sort_unstable();
    tets.dedup();
    tris.sort_unstable();
    tris.dedup();

    // Lines 17-30: each face decided once, by itself (on the pool: a decision reads only
    // its face).
    let mut faces: Vec<[VertId; 3]> = tets
        .par_iter()
        .flat_map_iter(|&t| {
            let tv = mesh.tet(t);
            TET_FACES.map(|f| face_key(f.map(|i| tv[i])))
        })
        .collect();
    faces.par_sort_unstable();
    faces.dedup();
    let diagonals: IdMap<[VertId; 3], VertId> = {
        let (mesh, field, pts) = (&*mesh, &*field, &pts);
        let decided: Vec<([VertId; 3], VertId)> = faces
            .par_iter()
            .filter_map(|&key| decide_face(mesh, field, pts, key).map(|d| (key, d)))
            .collect();
        decided.into_iter().collect()
    };

    // Lines 32-37: each tet filled from its faces, in parallel, a chunk of tets at a time
    // (so the fills waiting to be added are bounded, not one per tet of the pass); the
    // result is in tet order.
    let n_edge_points = pts.verts.len();
    let mut cavity = Cavity::default();
    // The fills' interior vertices, numbered after the edge points.
    let mut interiors: Vec<NewVertex> = Vec::new();
    for chunk in tets.chunks(FILL_CHUNK) {
        let fills: Vec<_> = chunk
            .par_iter()
            .map(|&t| fill(mesh, field, &pts, &diagonals, t))
            .collect();
        for (&t, (f, local)) in chunk.iter().zip(fills) {
            let region = mesh.tet_region(t);
            if let Some(x) = f.interior {
                let corners = mesh.tet(t);
                interiors.push(NewVertex {
                    pos: x,
                    class: GeomEntity::region(region),
                    params: NO_PARAMS,
                    parents: barycentric(corners.map(|v| mesh.coord(v)), x)
                        .into_iter()
                        .zip(corners)
                        .map(|(w, v)| (v, w))
                        .collect(),
                });
            }
            let n = n_edge_points + interiors.len();
            let to_v = |p: u8| {
                if p == INTERIOR {
                    V::new_vertex(n - 1)
                } else {
                    local[usize::from(p)]
                }
            };
            cavity
                .add_tets
                .extend(f.tets.iter().map(|tv| (tv.map(to_v), region)));
        }
    }
    let interior_vertices = interiors.len();
    cavity.new_verts = std::mem::take(&mut pts.verts);
    cavity.new_verts.append(&mut interiors);
    cavity.remove_tets = tets;

    for &f in &tris {
        let c = mesh.tri(f);
        let mids = [0, 1, 2].map(|e| pts.of(c[e], c[(e + 1) % 3]).map(V::new_vertex));
        let diagonal = diagonals.get(&face_key(c)).map(|v| V::Old(*v));
        let tag = mesh.tri_face(f);
        cavity.add_tris.extend(
            split_triangle(c.map(V::Old), mids, diagonal)
                .into_iter()
                .map(|t| (t, tag)),
        );
    }
    cavity.remove_tris = tris;
    for &s in &segs {
        let [a, b] = mesh.seg(s);
        let Some(m) = pts.of(a, b) else { continue };
        let tag = mesh.seg_edge(s);
        cavity.add_segs.push(([V::Old(a), V::new_vertex(m)], tag));
        cavity.add_segs.push(([V::new_vertex(m), V::Old(b)], tag));
    }
    cavity.remove_segs = segs;

    // The new vertices' metrics and the new tets' η' on the pool: apply would measure them
    // one by one (measured at cd48b9c on iso:0.025, that was a fifth of the refinement's
    // serial time).
    cavity.measure_in_parallel(mesh, field);
    let applied = cavity.apply(mesh, field);
    let (new_boundary, boundary_parents) = applied.verts[..n_edge_points]
        .iter()
        .zip(split_keys)
        .filter(|(v, _)| mesh.vert_class(**v).is_some_and(|e| e.dim < 3))
        .map(|(v, k)| (*v, k))
        .unzip();
    RefinePass {
        splits: n_edge_points,
        new_boundary,
        boundary_parents,
        new_verts: applied.verts,
        interior_vertices,
    }
}

/// The fill of tet `t`, with the cavity vertex of each local number.
fn fill(
    mesh: &Mesh,
    field: &MeshMetric,
    pts: &EdgePoints,
    diagonals: &IdMap<[VertId; 3], VertId>,
    t: TetId,
) -> (super::tets::Fill, [V; 10]) {
    let tv = mesh.tet(t);
    let mut local = [V::Old(tv[0]); 10];
    for c in 1..4 {
        local[c] = V::Old(tv[c]);
    }
    let mut mask = 0u8;
    for (e, [i, j]) in TET_EDGES.into_iter().enumerate() {
        if let Some(m) = pts.of(tv[i], tv[j]) {
            mask |= 1 << e;
            local[usize::from(mid(i, j))] = V::new_vertex(m);
        }
    }
    let diagonal = TET_FACES.map(|f| {
        let d = diagonals.get(&face_key(f.map(|i| tv[i])))?;
        (0..4u8).find(|&c| tv[usize::from(c)] == *d)
    });
    let mut geo = Local {
        pos: [DVec3::ZERO; 11],
        metric: [Metric::IDENTITY; 11],
        aspect: [0.0; 11],
    };
    for (k, v) in local.iter().enumerate() {
        let (p, m) = point(mesh, field, pts, *v);
        geo.pos[k] = p;
        geo.metric[k] = m;
        geo.aspect[k] = match v {
            V::Old(x) => field.aspect(*x),
            V::New(i) => pts.aspect[*i as usize],
        };
    }
    (fill_tet(mask, diagonal, &geo), local)
}

/// Barycentric coordinates of `x` in the tet `p` (non-degenerate).
fn barycentric(p: [DVec3; 4], x: DVec3) -> [f64; 4] {
    let m = DMat3::from_cols(p[1] - p[0], p[2] - p[0], p[3] - p[0]);
    let l = m.inverse() * (x - p[0]);
    [1.0 - l.x - l.y - l.z, l.x, l.y, l.z]
}
