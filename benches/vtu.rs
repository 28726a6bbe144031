//! VTU output at scale, run by hand (`cargo bench --bench vtu`), never in CI: an n×n×n Kuhn
//! grid (n = 55: 998,250 tets and its 36,300 boundary triangles) with the fields `adapt
//! --vtu` writes under the seed's `shock:0.6` metric (η', shortest and longest metric edge
//! per tet, two sizes per vertex), written in each encoding to a file (best of 5 runs,
//! flushed to the page cache, not synced) and read back by cadapt's reader. Set
//! CADAPT_VTU_N to change n, or CADAPT_VTU_MESH (a mesh file) and CADAPT_VTU_METRIC (a
//! SPEC, default `shock:0.6`) to measure another mesh, such as an adapted one, and
//! CADAPT_VTU_KEEP (a directory) to keep the written files there. CADAPT_VTU_ONLY (an
//! encoding: ascii, raw or zlib) writes only that one, for a profile of it.

use cadapt::io::vtu::{write_encoded_to, VtuEncoding};
use std::io::{BufWriter, Write};
use std::time::Instant;

fn main() {
    let n: usize = std::env::var("CADAPT_VTU_N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(55);
    let (mesh, name) = match std::env::var_os("CADAPT_VTU_MESH") {
        Some(p) => (
            cadapt::io::read_mesh(std::path::Path::new(&p))
                .expect("CADAPT_VTU_MESH")
                .mesh,
            p.to_string_lossy().into_owned(),
        ),
        None => (
            cadapt::mesh::fixtures::kuhn_grid(n),
            format!("kuhn_grid({n})"),
        ),
    };
    let spec = std::env::var("CADAPT_VTU_METRIC").unwrap_or_else(|_| "shock:0.6".into());
    let src = cadapt::metric::parse_preset(&spec)
        .expect("CADAPT_VTU_METRIC: a preset")
        .expect("CADAPT_VTU_METRIC: a valid preset");
    let metrics = src.vertex_metrics(&mesh).unwrap();
    let fields = cadapt::stats::metric_fields(&mesh, &metrics);
    println!(
        "{name}: {} vertices, {} tets, {} triangles; {} threads",
        mesh.n_verts(),
        mesh.n_tets(),
        mesh.n_tris(),
        rayon::current_num_threads()
    );
    let keep = std::env::var_os("CADAPT_VTU_KEEP");
    let dir = match &keep {
        Some(d) => std::path::PathBuf::from(d),
        None => std::env::temp_dir().join(format!("cadapt-vtu-{}", std::process::id())),
    };
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut rows = Vec::new();
    let encodings = match std::env::var("CADAPT_VTU_ONLY") {
        Ok(e) => vec![e.parse::<VtuEncoding>().expect("CADAPT_VTU_ONLY")],
        Err(_) => vec![VtuEncoding::Ascii, VtuEncoding::Raw, VtuEncoding::Zlib],
    };
    for enc in encodings {
        let path = dir.join(format!("{enc:?}.vtu"));
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let t = Instant::now();
            let f = std::fs::File::create(&path).expect("create");
            let mut w = BufWriter::with_capacity(1 << 20, f);
            write_encoded_to(&mut w, &mesh, &fields, &[], enc).expect("write");
            w.flush().expect("flush");
            drop(w);
            best = best.min(t.elapsed().as_secs_f64());
        }
        let bytes = std::fs::metadata(&path).expect("size").len();
        let t = Instant::now();
        let back = cadapt::io::read_mesh(&path).expect("read back");
        let read = t.elapsed().as_secs_f64();
        assert_eq!(back.mesh.n_tets(), mesh.n_tets());
        rows.push((enc, bytes, best, read));
    }
    // Ratios to ASCII, NaN when it was not written.
    let (ascii_bytes, ascii_time) = match rows.iter().find(|r| r.0 == VtuEncoding::Ascii) {
        Some(r) => (r.1 as f64, r.2),
        None => (f64::NAN, f64::NAN),
    };
    println!(
        "| encoding | size | write (best of 5) | read back | size vs ASCII | write vs ASCII |"
    );
    println!("|---|---|---|---|---|---|");
    for (enc, bytes, write, read) in &rows {
        println!(
            "| {enc:?} | {:.1} MB | {write:.2} s | {read:.2} s | {:.2}× smaller | {:.2}× faster |",
            *bytes as f64 / 1e6,
            ascii_bytes / *bytes as f64,
            ascii_time / write
        );
    }
    if keep.is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    }
}
