//! Small fixture meshes shared by all tests, as refine's `ref_fixture`: one tet, two tets
//! sharing a face, the 6-tet Kuhn cube and an n×n×n Kuhn grid of the unit cube. Every
//! fixture is fully classified on [`AxisBox`] (boundary triangles, segments, vertex entities
//! with parameters, region 1 and the box's topology), so [`Mesh::check`] holds on each.

use super::{EntityRecord, GeomEntity, Mesh, ModelTopology, VertId, NO_PARAMS};
use cadapt_geometry::analytic::AxisBox;
use cadapt_geometry::GeometricModel;
use glam::DVec3;

/// Classify a mesh of (part of) an axis-aligned box onto it: vertex entities and
/// parameters, boundary triangles from the open faces, segments on box edges, region 1.
/// `tol` is in model units. Tets keep their vertices; previous classification is dropped.
pub fn classify_on_box(mesh: &mut Mesh, model: &AxisBox, tol: f64) {
    mesh.clear_classification();
    let verts: Vec<VertId> = mesh.verts().collect();
    for v in verts {
        let x = mesh.coord(v);
        let class = model.entity_of_point(x, tol);
        let params = match class {
            Some(e) if e.dim == 1 || e.dim == 2 => model
                .closest_point(e, x, None)
                .map(|r| r.1)
                .unwrap_or(NO_PARAMS),
            _ => NO_PARAMS,
        };
        mesh.set_vert_class(v, class, params);
    }
    let tets: Vec<_> = mesh.tets().collect();
    for t in tets {
        mesh.set_tet_region(t, 1);
    }
    for (f, _) in mesh.open_faces() {
        let c = f.iter().fold(DVec3::ZERO, |a, v| a + mesh.coord(*v)) / 3.0;
        if let Some(e) = model.entity_of_point(c, tol).filter(|e| e.dim == 2) {
            mesh.add_tri(f, e.tag);
        }
    }
    for [a, b] in mesh.edges() {
        let mid = 0.5 * (mesh.coord(a) + mesh.coord(b));
        if let Some(e) = model.entity_of_point(mid, tol).filter(|e| e.dim == 1) {
            mesh.add_seg([a, b], e.tag);
        }
    }
    mesh.topology = ModelTopology::from_model(model);
}

fn from_raw(points: &[DVec3], tets: &[[u32; 4]]) -> Mesh {
    let mut m = Mesh::new();
    for p in points {
        m.add_vertex(*p, None, NO_PARAMS);
    }
    for t in tets {
        let mut v = t.map(VertId);
        if super::signed_volume(v.map(|x| points[x.idx()])) < 0.0 {
            v.swap(2, 3);
        }
        m.add_tet(v, 1);
    }
    m
}

/// A single right-corner tet `(0,0,0), (1,0,0), (0,1,0), (0,0,1)` classified on a model of its
/// own: every vertex, edge and face of the tet is a model entity (4 vertices, 6 edges,
/// 4 faces, 1 region).
pub fn one_tet() -> Mesh {
    let p = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z];
    let mut m = from_raw(&p, &[[0, 1, 2, 3]]);
    classify_as_own_model(&mut m);
    m
}

/// Two tets sharing the face `(1,0,0), (0,1,0), (0,0,1)`, the second apex at `(1,1,1)`;
/// classified with every boundary vertex, edge and face a model entity and the shared face an
/// interface between regions 1 and 2 (a non-manifold model of two solids).
pub fn two_tets() -> Mesh {
    let p = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z, DVec3::ONE];
    let mut m = from_raw(&p, &[[0, 1, 2, 3], [4, 1, 2, 3]]);
    m.set_tet_region(super::TetId(1), 2);
    classify_as_own_model(&mut m);
    m
}

/// Give a tiny mesh a model of its own: every vertex a model vertex, every edge of a
/// boundary or interface face a model edge, every such face a model face, each tet's region
/// tag its region. Tags are 1-based in mesh order.
fn classify_as_own_model(m: &mut Mesh) {
    let verts: Vec<VertId> = m.verts().collect();
    let mut records = Vec::new();
    for v in &verts {
        let x = m.coord(*v);
        m.set_vert_class(*v, Some(GeomEntity::vertex(v.0 as i32 + 1)), NO_PARAMS);
        records.push(EntityRecord::new(
            GeomEntity::vertex(v.0 as i32 + 1),
            [x.x, x.y, x.z, x.x, x.y, x.z],
            Vec::new(),
        ));
    }
    let faces: Vec<_> = m
        .faces()
        .into_iter()
        .filter(|f| {
            f.uses == 1
                || f.tets[1].is_some_and(|t1| {
                    f.tets[0].is_some_and(|t0| m.tet_region(t0) != m.tet_region(t1))
                })
        })
        .collect();
    let mut edges: Vec<[VertId; 2]> = Vec::new();
    for f in &faces {
        for (a, b) in [(0, 1), (0, 2), (1, 2)] {
            edges.push([f.verts[a], f.verts[b]]);
        }
    }
    edges.sort();
    edges.dedup();
    let bbox_of = |m: &Mesh, vs: &[VertId]| {
        let lo = vs.iter().fold(DVec3::INFINITY, |a, v| a.min(m.coord(*v)));
        let hi = vs
            .iter()
            .fold(DVec3::NEG_INFINITY, |a, v| a.max(m.coord(*v)));
        [lo.x, lo.y, lo.z, hi.x, hi.y, hi.z]
    };
    for (i, e) in edges.iter().enumerate() {
        m.add_seg(*e, i as i32 + 1);
        records.push(EntityRecord::new(
            GeomEntity::edge(i as i32 + 1),
            bbox_of(m, e),
            e.iter().map(|v| v.0 as i32 + 1).collect(),
        ));
    }
    let mut region_faces: Vec<Vec<i32>> = vec![Vec::new(); 3];
    for (i, f) in faces.iter().enumerate() {
        let tag = i as i32 + 1;
        let fv = f.tets[0]
            .and_then(|t| m.oriented_face(t, f.verts))
            .unwrap_or(f.verts);
        m.add_tri(fv, tag);
        for t in f.tets.iter().flatten() {
            region_faces[m.tet_region(*t) as usize].push(tag);
        }
        let bounding = [(0, 1), (0, 2), (1, 2)]
            .iter()
            .filter_map(|&(a, b)| {
                edges
                    .binary_search(&[f.verts[a], f.verts[b]])
                    .ok()
                    .map(|k| k as i32 + 1)
            })
            .collect();
        records.push(EntityRecord::new(
            GeomEntity::face(tag),
            bbox_of(m, &f.verts),
            bounding,
        ));
    }
    for (r, fs) in region_faces.iter().enumerate().skip(1) {
        if fs.is_empty() {
            continue;
        }
        let vs: Vec<VertId> = m.verts().collect();
        records.push(EntityRecord::new(
            GeomEntity::region(r as i32),
            bbox_of(m, &vs),
            fs.clone(),
        ));
    }
    m.topology = ModelTopology::from_records(records);
}

/// The live vertex of `mesh` at physical position `x` (within 1e-12), for tests that pick a
/// vertex of a grid by where it is.
///
/// # Panics
/// If there is none: fixtures are the tests' own data.
pub fn vertex_at(mesh: &Mesh, x: DVec3) -> VertId {
    mesh.verts()
        .find(|v| mesh.coord(*v).distance(x) < 1e-12)
        .unwrap_or_else(|| panic!("no vertex at {x}"))
}

/// The unit cube split into the six Kuhn tets around its main diagonal, classified on the
/// unit box (seed Fig. 29's initial mesh).
pub fn kuhn_cube() -> Mesh {
    kuhn_grid(1)
}

/// The unit cube as an `n×n×n` grid of cells of side `1/n`, each split into six Kuhn tets
/// around the diagonal from its lowest to its highest corner; classified on the unit box.
/// Counts: `(n+1)³` vertices, `6 n³` tets, `3n(n+1)² + 3n²(n+1) + n³` edges, all tets
/// congruent with η' = 0.432 under the identity metric.
pub fn kuhn_grid(n: usize) -> Mesh {
    let mut m = kuhn_grid_unclassified(n);
    classify_on_box(&mut m, &AxisBox::unit(), 1e-9 / n as f64);
    m
}

/// [`kuhn_grid`] without any classification (region tags 1, no triangles, no topology).
pub fn kuhn_grid_unclassified(n: usize) -> Mesh {
    assert!(n > 0, "a grid needs at least one cell");
    let s = 1.0 / n as f64;
    let id = |i: usize, j: usize, k: usize| ((i * (n + 1) + j) * (n + 1) + k) as u32;
    let mut m = Mesh::new();
    m.reserve((n + 1).pow(3), 6 * n.pow(3));
    for i in 0..=n {
        for j in 0..=n {
            for k in 0..=n {
                m.add_vertex(
                    DVec3::new(i as f64 * s, j as f64 * s, k as f64 * s),
                    None,
                    NO_PARAMS,
                );
            }
        }
    }
    const PERMS: [[usize; 3]; 6] = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                for p in PERMS {
                    let mut c = [i, j, k];
                    let mut v = [VertId(id(i, j, k)); 4];
                    for (step, axis) in p.iter().enumerate() {
                        c[*axis] += 1;
                        v[step + 1] = VertId(id(c[0], c[1], c[2]));
                    }
                    if super::signed_volume(v.map(|x| m.coord(x))) < 0.0 {
                        v.swap(2, 3);
                    }
                    m.add_tet(v, 1);
                }
            }
        }
    }
    m
}

/// [`kuhn_grid`] with an embedded plate, as `models/baffle`: the square `x = 0.5`,
/// `0.25 <= y, z <= 0.75` is model face 7 embedded in region 1, bounded by model edges
/// 13 (`z = 0.25`), 14 (`y = 0.75`), 15 (`z = 0.75`), 16 (`y = 0.25`) and model vertices
/// 9 `(y, z) = (0.25, 0.25)`, 10 `(0.75, 0.25)`, 11 `(0.75, 0.75)`, 12 `(0.25, 0.75)`. The
/// plate is held by interface triangles (each a face of two tets); face parameters are
/// `(y, z)`, edge parameters the coordinate along the edge. `n` must be a multiple of 4
/// (the plate's rim on grid lines).
///
/// # Panics
/// If `n` is not a positive multiple of 4: fixtures are the tests' own data.
pub fn kuhn_grid_with_plate(n: usize) -> Mesh {
    assert!(
        n > 0 && n % 4 == 0,
        "the plate's rim must lie on grid lines"
    );
    let mut m = kuhn_grid(n);
    let tol = 1e-9;
    let near = |a: f64, b: f64| (a - b).abs() < tol;
    let in_span = |a: f64| (0.25 - tol..=0.75 + tol).contains(&a);
    let on_plate = |x: DVec3| near(x.x, 0.5) && in_span(x.y) && in_span(x.z);
    // (vertex tag, y, z) of the corners; (edge tag, fixed axis: 1 = y / 2 = z, value, ends).
    let corners = [
        (9, 0.25, 0.25),
        (10, 0.75, 0.25),
        (11, 0.75, 0.75),
        (12, 0.25, 0.75),
    ];
    let edges: [(i32, usize, f64, [i32; 2]); 4] = [
        (13, 2, 0.25, [9, 10]),
        (14, 1, 0.75, [10, 11]),
        (15, 2, 0.75, [11, 12]),
        (16, 1, 0.25, [12, 9]),
    ];
    let entity_at = |x: DVec3| -> Option<(GeomEntity, super::Params)> {
        if !on_plate(x) {
            return None;
        }
        for (tag, y, z) in corners {
            if near(x.y, y) && near(x.z, z) {
                return Some((GeomEntity::vertex(tag), NO_PARAMS));
            }
        }
        for (tag, axis, value, _) in edges {
            let (fixed, free) = if axis == 1 { (x.y, x.z) } else { (x.z, x.y) };
            if near(fixed, value) {
                return Some((GeomEntity::edge(tag), [free, f64::NAN]));
            }
        }
        Some((GeomEntity::face(7), [x.y, x.z]))
    };
    let verts: Vec<VertId> = m.verts().collect();
    for v in verts {
        if let Some((e, p)) = entity_at(m.coord(v)) {
            m.set_vert_class(v, Some(e), p);
        }
    }
    for f in m.faces() {
        if f.uses == 2 && f.verts.iter().all(|v| on_plate(m.coord(*v))) {
            let fv = f.tets[0]
                .and_then(|t| m.oriented_face(t, f.verts))
                .unwrap_or(f.verts);
            m.add_tri(fv, 7);
        }
    }
    for [a, b] in m.edges() {
        let mid = 0.5 * (m.coord(a) + m.coord(b));
        if let Some((e, _)) = entity_at(mid).filter(|(e, _)| e.dim == 1) {
            if on_plate(m.coord(a)) && on_plate(m.coord(b)) {
                m.add_seg([a, b], e.tag);
            }
        }
    }
    let mut records: Vec<EntityRecord> = m.topology.all().cloned().collect();
    for (tag, y, z) in corners {
        records.push(EntityRecord::new(
            GeomEntity::vertex(tag),
            [0.5, y, z, 0.5, y, z],
            Vec::new(),
        ));
    }
    for (tag, axis, value, ends) in edges {
        let bbox = if axis == 1 {
            [0.5, value, 0.25, 0.5, value, 0.75]
        } else {
            [0.5, 0.25, value, 0.5, 0.75, value]
        };
        records.push(EntityRecord::new(
            GeomEntity::edge(tag),
            bbox,
            ends.to_vec(),
        ));
    }
    records.push(EntityRecord::new(
        GeomEntity::face(7),
        [0.5, 0.25, 0.25, 0.5, 0.75, 0.75],
        vec![13, 14, 15, 16],
    ));
    for r in records.iter_mut() {
        if r.entity == GeomEntity::region(1) {
            r.embedded.push(GeomEntity::face(7));
        }
    }
    m.topology = ModelTopology::from_records(records);
    m
}
