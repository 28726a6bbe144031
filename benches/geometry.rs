//! Geometry figures, run by hand (`cargo bench --bench geometry`), never in CI:
//! projections per second through OCCT on 1 and 2 threads, and classification time of a
//! ~1M-tet mesh (a Kuhn grid of the unit cube onto models/cube/cube.step; and, when
//! CADAPT_BENCH_MESH and CADAPT_BENCH_MODEL name a mesh and its model, that one too).

use cadapt::classify::{classify, ClassifyOptions};
use cadapt::geometry::{GeomEntity, GeometricModel};
use glam::DVec3;
use rayon::prelude::*;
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

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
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
