//! Refinement throughput, run by hand (`cargo bench --bench refine`), never in CI: the
//! committed cube mesh (4,891 tets) refined onto models/cube/cube.step to iso:H (default
//! H = 0.0135, ending above 1M tets), on 1 and 2 threads; tets created per second of
//! refinement time and of the whole run. Set CADAPT_BENCH_H to change H.

use cadapt::adapt::{adapt, Options};
use cadapt::classify::{classify, ClassifyOptions};
use cadapt::metric::{parse_preset, MeshMetric};
use std::path::Path;

fn main() {
    let h: f64 = std::env::var("CADAPT_BENCH_H")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.0135);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/cube");
    let model = cadapt::model::load_model(&root.join("cube.step")).unwrap();
    let input = cadapt::io::read_mesh(&root.join("cube.msh")).unwrap().mesh;
    let spec = format!("iso:{h}");
    let src = parse_preset(&spec).unwrap().unwrap();
    let mut first: Option<Vec<[cadapt::mesh::VertId; 4]>> = None;
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut m = input.clone();
        let r = pool.install(|| {
            classify(&mut m, model.as_ref(), &ClassifyOptions::default()).unwrap();
            let mut field = MeshMetric::new(src.as_ref(), &m).unwrap();
            adapt(
                &mut m,
                model.as_ref(),
                &mut field,
                &Options::default(),
                |_| {},
            )
            .unwrap()
        });
        let created = m.n_tets() - input.n_tets();
        println!(
            "{spec}, {threads} thread(s): {} -> {} tets in {} iterations; refine {:.2} s \
             ({:.2} M tets/s), mark {:.2} s, snap {:.2} s, total {:.2} s ({:.2} M tets/s)",
            input.n_tets(),
            m.n_tets(),
            r.iterations.len(),
            r.times.refine,
            created as f64 / r.times.refine / 1e6,
            r.times.mark,
            r.times.snap,
            r.times.total,
            created as f64 / r.times.total / 1e6
        );
        let tets: Vec<_> = m.tets().map(|t| m.tet(t)).collect();
        match &first {
            None => first = Some(tets),
            Some(f) => println!("same mesh as with 1 thread: {}", *f == tets),
        }
    }
}
