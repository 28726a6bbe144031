//! Scale figures for the foundation, run by hand (`cargo bench --bench scale`), never in CI:
//! build an n×n×n Kuhn grid (n = 55: 998,250 tets), write it as binary MSH 4.1, then time
//! `cadapt stats` on it end to end and report the mesh structure's heap bytes per tet.
//! Set CADAPT_SCALE_N to change n.

use std::process::Command;
use std::time::Instant;

fn main() {
    let n: usize = std::env::var("CADAPT_SCALE_N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(55);
    let t0 = Instant::now();
    let mesh = cadapt::mesh::fixtures::kuhn_grid(n);
    println!(
        "kuhn_grid({n}): {} verts, {} tets, {} tris, built in {:.2} s",
        mesh.n_verts(),
        mesh.n_tets(),
        mesh.n_tris(),
        t0.elapsed().as_secs_f64()
    );
    println!(
        "mesh structure: {:.1} heap bytes per tet ({:.1} MB)",
        mesh.heap_bytes() as f64 / mesh.n_tets() as f64,
        mesh.heap_bytes() as f64 / 1e6
    );
    let dir = std::env::temp_dir().join(format!("cadapt-scale-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("kuhn.msh");
    cadapt::io::msh::write(&path, &mesh, cadapt::io::msh::Encoding::Binary).expect("write");
    drop(mesh);

    let t = Instant::now();
    let f = cadapt::io::read_mesh(&path).expect("read");
    let read = t.elapsed().as_secs_f64();
    let src = cadapt::metric::parse_preset("shock:0.6").unwrap().unwrap();
    let t = Instant::now();
    let ms = src.vertex_metrics(&f.mesh).unwrap();
    let metric = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let s = cadapt::stats::mesh_stats(&f.mesh, &ms, 0.5f64.sqrt(), 2f64.sqrt());
    let stats = t.elapsed().as_secs_f64();
    println!(
        "library, {} threads: read {read:.2} s, metric {metric:.2} s, stats {stats:.2} s \
         ({} edges)",
        rayon::current_num_threads(),
        s.edges
    );
    let exe = env!("CARGO_BIN_EXE_cadapt");
    for threads in ["1", "2"] {
        let t = Instant::now();
        let out = Command::new("/usr/bin/time")
            .args(["-f", "%M"])
            .arg(exe)
            .args(["stats", "--mesh"])
            .arg(&path)
            .args(["--metric", "shock:0.6"])
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .expect("run cadapt (needs /usr/bin/time)");
        let wall = t.elapsed().as_secs_f64();
        let rss_kb: f64 = String::from_utf8_lossy(&out.stderr)
            .lines()
            .last()
            .and_then(|l| l.trim().parse().ok())
            .unwrap_or(f64::NAN);
        println!(
            "cadapt stats, {threads} thread(s): {wall:.2} s wall, peak RSS {:.0} MB ({:.0} B/tet)",
            rss_kb / 1024.0,
            rss_kb * 1024.0 / (6 * n * n * n) as f64
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
