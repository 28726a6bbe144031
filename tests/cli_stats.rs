//! `cadapt stats` end to end: the binary's JSON against figures computed independently here.

mod common;

use common::{cadapt, repo_arg, text};
use glam::DVec3;
use nalgebra::{Matrix3, Vector3};
use serde_json::Value;
use std::collections::HashSet;

/// The shock metric of eqs. 17-18 built from its explicit orthonormal frame.
fn shock_frame(x: DVec3, t: f64) -> ([Vector3<f64>; 3], [f64; 3]) {
    let r = x.length();
    if r < 1e-12 {
        return ([Vector3::x(), Vector3::y(), Vector3::z()], [0.125; 3]);
    }
    let er = Vector3::new(x.x / r, x.y / r, x.z / r);
    let any = if er.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let et = er.cross(&any).normalize();
    let ep = et.cross(&er);
    let hr = 0.125 * (1.0 - (-3.0 * (r * r - t * t).abs()).exp()) + 0.00125;
    ([er, et, ep], [hr, 0.125, 0.125])
}

fn tensor(frame: &([Vector3<f64>; 3], [f64; 3])) -> Matrix3<f64> {
    let mut m = Matrix3::zeros();
    for i in 0..3 {
        m += frame.0[i] * frame.0[i].transpose() / (frame.1[i] * frame.1[i]);
    }
    m
}

/// h(P, e) of eq. 2.
fn h(m: &Matrix3<f64>, e: Vector3<f64>) -> f64 {
    1.0 / (e.transpose() * m * e)[0].sqrt()
}

fn v3(x: DVec3) -> Vector3<f64> {
    Vector3::new(x.x, x.y, x.z)
}

#[test]
fn stats_on_gmsh_cube_with_shock_matches_an_independent_computation() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("s.json");
    let mesh = common::repo("models/cube/cube.msh");
    let out = cadapt(&[
        "stats",
        "--mesh",
        mesh.to_str().unwrap(),
        "--metric",
        "shock:0.6",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8_lossy(&out.stdout);
    let vtu_path = dir.path().join("s.vtu");
    let o = cadapt(&[
        "stats",
        "--mesh",
        mesh.to_str().unwrap(),
        "--metric",
        "shock:0.6",
        "--vtu",
        vtu_path.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let vtu = String::from_utf8_lossy(&std::fs::read(&vtu_path).unwrap()).into_owned();
    for f in ["eta", "len_min", "len_max", "h_min", "h_max"] {
        assert!(vtu.contains(&format!("Name=\"{f}\"")), "{f}");
    }
    assert!(table.contains("edge length in metric space") && table.contains("mean ratio"));
    let s: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();

    let m = common::read("models/cube/cube.msh").mesh;
    let frames: Vec<_> = m.verts().map(|v| shock_frame(m.coord(v), 0.6)).collect();
    let tensors: Vec<_> = frames.iter().map(tensor).collect();
    let mut edges = HashSet::new();
    for t in m.tets() {
        let tv = m.tet(t);
        for i in 0..4 {
            for j in i + 1..4 {
                edges.insert((tv[i].min(tv[j]), tv[i].max(tv[j])));
            }
        }
    }
    let (mut in_band, mut in0715) = (0usize, 0usize);
    let mut lmax = 0.0f64;
    for (a, b) in &edges {
        let d = v3(m.coord(*b) - m.coord(*a));
        let l = d.norm();
        let e = d / l;
        let (ha, hb) = (h(&tensors[a.idx()], e), h(&tensors[b.idx()], e));
        // Eq. 6 as printed.
        let lm = if (ha - hb).abs() < 1e-14 * ha {
            l / ha
        } else {
            l / (ha - hb) * (ha / hb).ln()
        };
        lmax = lmax.max(lm);
        in_band += (lm >= 0.5f64.sqrt() && lm <= 2f64.sqrt()) as usize;
        in0715 += (0.7..=1.5).contains(&lm) as usize;
    }
    let ne = edges.len() as f64;
    assert_eq!(s["edges"].as_u64().unwrap() as usize, edges.len());
    let close = |a: f64, b: f64, tol: f64| (a - b).abs() <= tol * b.abs().max(1e-300);
    assert!(close(s["length"]["max"].as_f64().unwrap(), lmax, 1e-9));
    assert!(close(
        s["length"]["in_band"].as_f64().unwrap(),
        in_band as f64 / ne,
        1e-12
    ));
    assert!(close(
        s["length"]["in_07_15"].as_f64().unwrap(),
        in0715 as f64 / ne,
        1e-12
    ));

    // Eq. 10 with the metric of highest aspect ratio among the tet's vertices (Remark 3).
    let (mut qmin, mut qsum, mut above01) = (f64::INFINITY, 0.0, 0usize);
    for t in m.tets() {
        let tv = m.tet(t);
        let aspect = |k: usize| {
            let f = &frames[tv[k].idx()].1;
            f.iter().cloned().fold(0.0, f64::max) / f.iter().cloned().fold(f64::INFINITY, f64::min)
        };
        // Among vertices tied for the highest aspect ratio (within 1e-9), the lowest η'.
        let top = (0..4).map(aspect).fold(0.0, f64::max);
        let p: Vec<Vector3<f64>> = tv.iter().map(|v| v3(m.coord(*v))).collect();
        let vol = (p[1] - p[0]).cross(&(p[2] - p[0])).dot(&(p[3] - p[0])) / 6.0;
        let q = (0..4)
            .filter(|k| aspect(*k) * (1.0 + 1e-9) >= top)
            .map(|k| {
                let mt = &tensors[tv[k].idx()];
                let vm = vol * mt.determinant().sqrt();
                let mut s2 = 0.0;
                for i in 0..4 {
                    for j in i + 1..4 {
                        let d = p[j] - p[i];
                        s2 += (d.transpose() * mt * d)[0];
                    }
                }
                15552.0 * vm * vm / (s2 * s2 * s2)
            })
            .fold(f64::INFINITY, f64::min);
        qmin = qmin.min(q);
        qsum += q;
        above01 += (q > 0.1) as usize;
    }
    let nt = m.n_tets() as f64;
    assert!(close(s["quality"]["min"].as_f64().unwrap(), qmin, 1e-6));
    assert!(close(
        s["quality"]["mean"].as_f64().unwrap(),
        qsum / nt,
        1e-9
    ));
    assert!(close(
        s["quality"]["above_01"].as_f64().unwrap(),
        above01 as f64 / nt,
        1e-12
    ));
}

#[test]
fn stats_on_a_kuhn_grid_match_closed_form() {
    let dir = tempfile::tempdir().unwrap();
    let n = 5usize;
    let p = dir.path().join("kuhn.msh");
    cadapt::io::msh::write(
        &p,
        &cadapt::mesh::fixtures::kuhn_grid(n),
        cadapt::io::msh::Encoding::Binary,
    )
    .unwrap();
    let json = dir.path().join("k.json");
    // iso:H with H = 0.8/n: lengths 1.25 (axis), 1.768 (face), 2.165 (body).
    let spec = format!("iso:{}", 0.8 / n as f64);
    let out = cadapt(&[
        "stats",
        "--mesh",
        p.to_str().unwrap(),
        "--metric",
        &spec,
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let axis = 3 * n * (n + 1) * (n + 1);
    let face = 3 * n * n * (n + 1);
    let body = n * n * n;
    let e = (axis + face + body) as f64;
    assert_eq!(s["edges"].as_u64().unwrap() as usize, axis + face + body);
    assert_eq!(s["tets"].as_u64().unwrap() as usize, 6 * n * n * n);
    assert_eq!(s["boundary_faces"].as_u64().unwrap() as usize, 12 * n * n);
    assert!((s["length"]["in_band"].as_f64().unwrap() - axis as f64 / e).abs() < 1e-15);
    assert!((s["length"]["in_07_15"].as_f64().unwrap() - axis as f64 / e).abs() < 1e-15);
    let hist: Vec<u64> = s["length"]["histogram"]["counts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect();
    assert_eq!(
        hist,
        vec![0, 0, 0, 0, axis as u64, face as u64, body as u64, 0]
    );
    assert!((s["quality"]["min"].as_f64().unwrap() - 0.432).abs() < 1e-12);
}

#[test]
fn stats_errors_exit_nonzero_name_the_file_and_leave_no_json() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("never.json");
    let out = cadapt(&[
        "stats",
        "--mesh",
        "/no/such/mesh.msh",
        "--metric",
        "iso:0.1",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("/no/such/mesh.msh") && err.contains("cannot read"),
        "{err}"
    );
    assert!(!json.exists());

    let mesh = common::repo("models/cube/cube.msh");
    for (spec, want) in [
        ("iso:-1", "not a positive finite"),
        ("wave:2", "unknown preset"),
        ("nothing.txt", "neither a preset"),
    ] {
        let out = cadapt(&["stats", "--mesh", mesh.to_str().unwrap(), "--metric", spec]);
        assert_eq!(out.status.code(), Some(1), "{spec}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(want), "{spec}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let out = cadapt(&[
        "stats",
        "--mesh",
        mesh.to_str().unwrap(),
        "--metric",
        "iso:1",
        "--l-low",
        "2",
        "--l-up",
        "1",
    ]);
    assert_eq!(
        out.status.code(),
        Some(2),
        "an option out of range is a usage error"
    );
    // All outputs or none: a VTU that cannot be written takes the JSON with it.
    let json = dir.path().join("kept.json");
    let out = cadapt(&[
        "stats",
        "--mesh",
        mesh.to_str().unwrap(),
        "--metric",
        "iso:0.1",
        "--json",
        json.to_str().unwrap(),
        "--vtu",
        "/no/such/dir/s.vtu",
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/no/such/dir/s.vtu"));
    assert!(!json.exists(), "the JSON of a failed run was left behind");
    // A usage error is clap's exit 2.
    assert_eq!(cadapt(&["stats"]).status.code(), Some(2));
}

#[test]
fn stats_writes_plots_a_sol_and_the_distance_to_the_cad() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let mesh = common::repo("models/cube/cube.msh");
    let model = common::repo("models/cube/cube.step");
    let out = cadapt(&[
        "stats",
        "--mesh",
        mesh.to_str().unwrap(),
        "--metric",
        "shock:0.6",
        "--model",
        model.to_str().unwrap(),
        "--json",
        &p("s.json"),
        "--write-sol",
        &p("m.sol"),
        "--plots",
        dir.path().to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", common::text(&out));
    let s: Value = serde_json::from_str(&std::fs::read_to_string(p("s.json")).unwrap()).unwrap();
    let m = common::read("models/cube/cube.msh").mesh;

    // The .sol holds the shock of eqs. 17-18 at each vertex, in the file's vertex order.
    let cadapt::io::medit::Sol::Tensor(sol) =
        cadapt::io::medit::read_sol(dir.path().join("m.sol").as_path()).unwrap()
    else {
        panic!("a tensor .sol")
    };
    assert_eq!(sol.len(), m.n_verts());
    for (v, t) in m.verts().zip(&sol) {
        let want = tensor(&shock_frame(m.coord(v), 0.6));
        let got = Matrix3::new(t[0], t[1], t[3], t[1], t[2], t[4], t[3], t[4], t[5]);
        assert!((got - want).norm() <= 1e-9 * want.norm(), "{v:?}");
    }

    // Gmsh put the boundary nodes on the cube's faces: the vertices with a coordinate at 0
    // or 1, all within round-off of the CAD.
    let on_faces = m
        .verts()
        .filter(|v| {
            let x = m.coord(*v).to_array();
            x.iter().any(|c| c.abs() < 1e-12 || (c - 1.0).abs() < 1e-12)
        })
        .count();
    let d = &s["cad_distance"];
    assert_eq!(d["boundary_vertices"].as_u64().unwrap() as usize, on_faces);
    assert!(d["max"].as_f64().unwrap() < 1e-9, "{d}");
    assert!((d["model_size"].as_f64().unwrap() - 3f64.sqrt()).abs() < 1e-6);

    // The SVG files are XML whose bars hold the histogram's counts.
    for (file, key, total) in [
        ("edge-lengths.svg", "length", s["edges"].as_u64().unwrap()),
        ("quality.svg", "quality", s["tets"].as_u64().unwrap()),
    ] {
        let text = std::fs::read_to_string(dir.path().join(file)).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap();
        let counts: Vec<u64> = doc
            .descendants()
            .filter(|n| n.attribute("class") == Some("bar"))
            .map(|n| n.attribute("data-count").unwrap().parse().unwrap())
            .collect();
        let want: Vec<u64> = s[key]["histogram"]["counts"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_u64().unwrap())
            .collect();
        assert_eq!(counts, want, "{file}");
        assert_eq!(counts.iter().sum::<u64>(), total, "{file}");
        assert!(
            text.contains("the seed's adapted mesh"),
            "{file}: the seed's figure"
        );
    }

    // A --plots directory that does not exist fails before any output is written.
    let out = cadapt(&[
        "stats",
        "--mesh",
        mesh.to_str().unwrap(),
        "--metric",
        "shock:0.6",
        "--json",
        &p("never.json"),
        "--plots",
        &p("no-such-dir/run"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(common::text(&out).contains("no-such-dir/run"));
    assert!(!dir.path().join("never.json").exists());
}

#[test]
fn stats_without_a_metric_gives_the_counts_in_model_units() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("c.json");
    let mesh = repo_arg("models/cube/cube.msh");
    let o = cadapt(&["stats", "--mesh", &mesh, "--json", json.to_str().unwrap()]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("metric none given") && t.contains("(model units)"),
        "{t}"
    );
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(c["tets"].as_u64(), Some(4891));
    assert_eq!(c["inverted_tets"].as_u64(), Some(0));
    let [min, max, mean] = [0, 1, 2].map(|k| c["edge_length"][k].as_f64().unwrap());
    // The unit cube's Gmsh mesh: edges between 0 and the diagonal, none longer.
    assert!(
        0.0 < min && min <= mean && mean <= max && max < 3f64.sqrt(),
        "{c}"
    );
    assert!(c.get("quality").is_none(), "no η' without a metric: {c}");
    for needs in [
        ["--plots", "."],
        ["--vtu", "x.vtu"],
        ["--write-sol", "x.sol"],
    ] {
        let mut a = vec!["stats", "--mesh", &mesh];
        a.extend(needs);
        let o = cadapt(&a);
        assert_eq!(o.status.code(), Some(2), "{needs:?}: {}", text(&o));
        assert!(text(&o).contains("needs --metric"), "{}", text(&o));
    }
}

#[test]
fn plots_go_into_a_directory_or_under_a_prefix() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = repo_arg("models/cube/cube.msh");
    let plots_to = |target: &std::path::Path| {
        cadapt(&[
            "stats",
            "--mesh",
            &mesh,
            "--metric",
            "iso:0.2",
            "--plots",
            target.to_str().unwrap(),
        ])
    };
    let o = plots_to(&dir.path().join("run1"));
    assert!(o.status.success(), "{}", text(&o));
    for f in ["run1-edge-lengths.svg", "run1-quality.svg"] {
        assert!(dir.path().join(f).is_file(), "{f}");
    }
    assert!(!dir.path().join("edge-lengths.svg").exists());
    let o = plots_to(&dir.path().join("missing/run2"));
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("neither an existing directory nor a file prefix"));
}
