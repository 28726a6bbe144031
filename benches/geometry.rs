//! Geometry figures, run by hand (`cargo bench --bench geometry`), never in CI:
//! projections per second through OCCT on 1 and 2 threads; projections per second per
//! surface type on the real-world STEP files of `models/realcad/`, as snapping asks them
//! (a chord mid-point with its vertices' parameters as hint) and as classification does (no
//! hint); and classification time of a ~1M-tet mesh (a Kuhn grid of the unit cube onto models/cube/cube.step; and, when
//! CADAPT_BENCH_MESH and CADAPT_BENCH_MODEL name a mesh and its model, that one too).

use cadapt::classify::{classify, ClassifyOptions};
use cadapt::geometry::{GeomEntity, GeometricModel};
use glam::DVec3;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

fn points(n: usize, lo: DVec3, hi: DVec3) -> Vec<DVec3> {
    let mut s: u64 = 12345;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| lo + (hi - lo) * DVec3::new(next(), next(), next()))
        .collect()
}

fn projection_rate(name: &str, model: &dyn GeometricModel, n: usize) {
    let b = model.bbox(GeomEntity::region(1)).unwrap();
    let pts = points(
        n,
        DVec3::new(b[0], b[1], b[2]),
        DVec3::new(b[3], b[4], b[5]),
    );
    let faces = model.entities(2);
    let job = |i: usize| {
        let f = faces[i % faces.len()];
        model.closest_point(f, pts[i], None).unwrap().0
    };
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let t = Instant::now();
        let out: Vec<DVec3> = pool.install(|| (0..n).into_par_iter().map(job).collect());
        let dt = t.elapsed().as_secs_f64();
        assert_eq!(out.len(), n);
        println!(
            "{name}: {n} face projections on {threads} thread(s): {:.0} per second",
            n as f64 / dt
        );
    }
}

/// A face query: the face, the point, the (u, v) hint.
type Query = (GeomEntity, DVec3, [f64; 2]);

/// Snapping-like queries on `model` from its Gmsh mesh `mesh`: for every boundary triangle
/// whose three vertices lie inside one model face, the mid-point of each edge, with the mean
/// of the two ends' (u, v) as hint (as a new vertex's parameters are made). Grouped by the
/// face's surface kind.
fn queries_by_kind(
    model: &cadapt::geometry::occt::OccModel,
    mesh: &cadapt::mesh::Mesh,
) -> BTreeMap<String, Vec<Query>> {
    let mut out: BTreeMap<String, Vec<Query>> = BTreeMap::new();
    for t in mesh.tris() {
        let face = GeomEntity::face(mesh.tri_face(t));
        let v = mesh.tri(t);
        if !v.iter().all(|w| mesh.vert_class(*w) == Some(face)) {
            continue;
        }
        let kind = model.surface_kind(face).unwrap();
        for (a, b) in [(0, 1), (1, 2), (0, 2)] {
            let (pa, pb) = (mesh.vert_params(v[a]), mesh.vert_params(v[b]));
            let x = 0.5 * (mesh.coord(v[a]) + mesh.coord(v[b]));
            let hint = [0.5 * (pa[0] + pb[0]), 0.5 * (pa[1] + pb[1])];
            out.entry(kind.clone()).or_default().push((face, x, hint));
        }
    }
    out
}

/// Projection throughput per surface kind over the realcad models, one thread.
fn projection_rate_by_kind(root: &Path) {
    let man: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("realcad/manifest.json")).unwrap())
            .unwrap();
    // Queries with the index of their model.
    let mut all: BTreeMap<String, Vec<(usize, Query)>> = BTreeMap::new();
    let mut models = Vec::new();
    for name in ["pump", "zylkopf", "as1", "angled", "part", "periodic_u_cst"] {
        let dir = root.join("realcad");
        let step = dir.join(man[name]["step"].as_str().unwrap());
        let model = cadapt::geometry::occt::OccModel::load(&step).unwrap();
        let mesh = cadapt::io::read_mesh(&dir.join(man[name]["mesh"].as_str().unwrap()))
            .unwrap()
            .mesh;
        for (kind, q) in queries_by_kind(&model, &mesh) {
            let e = all.entry(kind).or_default();
            e.extend(q.into_iter().map(|q| (models.len(), q)));
        }
        models.push(model);
    }
    println!("surface kind       queries   with hint /s   without hint /s   (1 thread)");
    // CADAPT_BENCH_KIND limits the table to one kind (for profiling it).
    let only = std::env::var("CADAPT_BENCH_KIND").ok();
    for (kind, q) in &all {
        if only.as_ref().is_some_and(|k| k != kind) {
            continue;
        }
        let q = &q[..q.len().min(4000)];
        let mut rates = [0.0; 2];
        for (k, with_hint) in [true, false].into_iter().enumerate() {
            // CADAPT_BENCH_HINTED_ONLY skips the slow unhinted pass (for profiling).
            if !with_hint && std::env::var("CADAPT_BENCH_HINTED_ONLY").is_ok() {
                continue;
            }
            let t = Instant::now();
            for (m, (f, x, h)) in q {
                let hint = with_hint.then_some(*h);
                models[*m].closest_point(*f, *x, hint).unwrap();
            }
            rates[k] = q.len() as f64 / t.elapsed().as_secs_f64();
        }
        println!(
            "{kind:18} {:>7} {:>14.0} {:>17.0}",
            q.len(),
            rates[0],
            rates[1]
        );
    }
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    projection_rate_by_kind(&root);
    for (name, file) in [
        ("sphere", "sphere/sphere.step"),
        ("torus", "torus/torus.step"),
        ("cube_hole", "cube_hole/cube_hole.step"),
        ("bracket", "bracket/bracket.step"),
    ] {
        let m = cadapt::model::load_model(&root.join(file)).unwrap();
        projection_rate(name, m.as_ref(), 20_000);
    }

    let cube = cadapt::model::load_model(&root.join("cube/cube.step")).unwrap();
    let mut mesh = cadapt::mesh::fixtures::kuhn_grid_unclassified(55);
    let t = Instant::now();
    let r = classify(&mut mesh, cube.as_ref(), &ClassifyOptions::default()).unwrap();
    println!(
        "classify Kuhn grid of {} tets onto cube.step: {:.2} s ({} triangles, {} segments)",
        mesh.n_tets(),
        t.elapsed().as_secs_f64(),
        r.triangles,
        r.segments
    );
    if let (Ok(mp), Ok(gp)) = (
        std::env::var("CADAPT_BENCH_MESH"),
        std::env::var("CADAPT_BENCH_MODEL"),
    ) {
        let model = cadapt::model::load_model(Path::new(&gp)).unwrap();
        let mut f = cadapt::io::read_mesh(Path::new(&mp)).unwrap();
        f.mesh.clear_classification();
        let t = Instant::now();
        let r = classify(&mut f.mesh, model.as_ref(), &ClassifyOptions::default()).unwrap();
        println!(
            "classify {mp} ({} tets) onto {gp}: {:.2} s ({} triangles, {} segments)",
            f.mesh.n_tets(),
            t.elapsed().as_secs_f64(),
            r.triangles,
            r.segments
        );
    }
}
