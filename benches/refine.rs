//! Refinement throughput and the templates-against-bisection comparison, run by hand
//! (`cargo bench --bench refine`), never in CI. The committed cube mesh (4,891 tets) on
//! models/cube/cube.step, refined by Fig. 6 lines 7-12 and 15 only (mark, subdivide, snap;
//! no coarsening or shape correction) with each [`Scheme`], to `iso:H` (default H = 0.0135,
//! ending at 6.6M tets, a few minutes; set CADAPT_BENCH_H) and to the seed's example 4.1 (`shock:0.6`).
//! Prints tets, iterations, L'max, worst η', the share of edges in [0.7, 1.5] and of tets
//! with η' > 0.1, interior vertices, and tets created per second of subdivision time; then
//! checks that the templates give the same mesh on 1 and 2 threads.

use cadapt::adapt::Options;
use cadapt::classify::{classify, ClassifyOptions};
use cadapt::mesh::Mesh;
use cadapt::metric::{parse_preset, MeshMetric, MetricSource};
use cadapt::refine::{measure_edges, refine_edges_with, select_longer, Scheme};
use cadapt_geometry::GeometricModel;
use std::path::Path;
use std::time::Instant;

/// Fig. 6 lines 7-12 and 15 on `mesh`; returns (iterations, subdivision seconds, interior
/// vertices).
fn refine_only(
    mesh: &mut Mesh,
    model: &dyn GeometricModel,
    field: &mut MeshMetric,
    scheme: Scheme,
) -> (usize, f64, usize) {
    let opts = Options::default();
    let (mut iterations, mut seconds, mut interior) = (0, 0.0, 0);
    let mut measured = measure_edges(mesh, field);
    let mut l_max = measured.iter().map(|e| e.1).fold(0.0, f64::max);
    while l_max > opts.l_up && iterations < opts.max_iterations {
        let marked = select_longer(&measured, (opts.alpha * l_max).max(opts.l_up));
        let t = Instant::now();
        let pass = refine_edges_with(mesh, field, &marked, scheme);
        seconds += t.elapsed().as_secs_f64();
        interior += pass.interior_vertices;
        cadapt::snap::snap_vertices(mesh, model, field, &pass.new_boundary, &opts.snap).unwrap();
        iterations += 1;
        measured = measure_edges(mesh, field);
        l_max = measured.iter().map(|e| e.1).fold(0.0, f64::max);
        if pass.splits == 0 {
            break;
        }
    }
    (iterations, seconds, interior)
}

fn main() {
    let h: f64 = std::env::var("CADAPT_BENCH_H")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.0135);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/cube");
    let model = cadapt::model::load_model(&root.join("cube.step")).unwrap();
    let mut input = cadapt::io::read_mesh(&root.join("cube.msh")).unwrap().mesh;
    classify(&mut input, model.as_ref(), &ClassifyOptions::default()).unwrap();
    let opts = Options::default();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let run = |spec: &str, scheme: Scheme| {
        let src: Box<dyn MetricSource> = parse_preset(spec).unwrap().unwrap();
        let mut m = input.clone();
        let mut field = MeshMetric::new(src.as_ref(), &m).unwrap();
        let (it, secs, interior) = refine_only(&mut m, model.as_ref(), &mut field, scheme);
        let s = cadapt::stats::mesh_stats(&m, field.all(), opts.l_low, opts.l_up);
        println!(
            "{spec:>12} {scheme:>10?}: {} -> {} tets, {it} iterations, L'max {:.4}, worst η' \
             {:.3e}, [0.7,1.5] {:.2} %, η'>0.1 {:.2} %, interior vertices {interior}; \
             subdivision {secs:.2} s ({:.2} M tets/s)",
            input.n_tets(),
            m.n_tets(),
            s.length.max,
            s.quality.min,
            100.0 * s.length.in_07_15,
            100.0 * s.quality.above_01,
            (m.n_tets() - input.n_tets()) as f64 / secs / 1e6,
        );
        m
    };
    let iso = format!("iso:{h}");
    for spec in ["shock:0.6", iso.as_str()] {
        for scheme in [Scheme::Templates, Scheme::Bisection] {
            one.install(|| run(spec, scheme));
        }
    }
    let serial = one.install(|| run(&iso, Scheme::Templates));
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let parallel = two.install(|| run(&iso, Scheme::Templates));
    let tets = |m: &Mesh| m.tets().map(|t| m.tet(t)).collect::<Vec<_>>();
    println!(
        "templates, same mesh on 1 and 2 threads: {}",
        tets(&serial) == tets(&parallel)
    );
}
