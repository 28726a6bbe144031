//! `cadapt adapt` end to end: outputs, report, and refusals that leave nothing behind.

mod common;

use common::{cadapt, repo_arg as repo, text};
use std::path::Path;

#[test]
fn adapt_writes_mesh_vtu_and_report_and_the_mesh_passes_check() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.msh");
    let vtu = dir.path().join("out.vtu");
    let rep = dir.path().join("r.json");
    let o = cadapt(&[
        "adapt",
        "--model",
        &repo("models/cube_hole/cube_hole.step"),
        "--mesh",
        &repo("models/cube_hole/cube_hole_coarse.msh"),
        "--metric",
        "iso:0.15",
        "-o",
        out.to_str().unwrap(),
        "--vtu",
        vtu.to_str().unwrap(),
        "--report",
        rep.to_str().unwrap(),
        "--threads",
        "2",
        "--plots",
        dir.path().to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("shape correction (sliver removal; the counts of the seed's Table 3)")
            && t.contains("coarsening")
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&rep).unwrap()).unwrap();
    assert_eq!(r["snap_failures"], 0);
    assert_eq!(r["converged"], true);
    assert!(r["output"]["length"]["max"].as_f64().unwrap() <= 2f64.sqrt());
    assert!(r["input"]["tets"].as_u64().unwrap() < r["output"]["tets"].as_u64().unwrap());
    let its = r["iterations"].as_array().unwrap();
    assert!(!its.is_empty() && its[0]["l_max"].as_f64().unwrap() > 2f64.sqrt());
    assert!(r["operations"]["edge_splits"].as_u64().unwrap() > 0);
    let v = String::from_utf8_lossy(&std::fs::read(&vtu).unwrap()).into_owned();
    for f in ["eta", "len_min", "len_max", "h_min", "h_max"] {
        assert!(v.contains(&format!("Name=\"{f}\"")), "{f}");
    }
    // --plots draws the output's histograms, as the report counts them.
    for (file, key) in [("edge-lengths.svg", "length"), ("quality.svg", "quality")] {
        let svg = std::fs::read_to_string(dir.path().join(file)).unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let bars: Vec<serde_json::Value> = doc
            .descendants()
            .filter(|n| n.attribute("class") == Some("bar"))
            .map(|n| {
                n.attribute("data-count")
                    .unwrap()
                    .parse::<u64>()
                    .unwrap()
                    .into()
            })
            .collect();
        assert_eq!(
            &serde_json::Value::from(bars),
            &r["output"][key]["histogram"]["counts"],
            "{file}"
        );
    }
    let o = cadapt(&[
        "check",
        "--model",
        &repo("models/cube_hole/cube_hole.step"),
        "--mesh",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn adapt_with_a_discrete_metric_interpolates_at_new_vertices() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = common::read("models/sphere/sphere_coarse.msh").mesh;
    // A .sol of size 0.15 at every vertex, in the mesh's vertex order.
    let l = 1.0 / (0.15f64 * 0.15);
    let sol = vec![[l, 0.0, l, 0.0, 0.0, l]; mesh.n_verts()];
    let solp = dir.path().join("m.sol");
    cadapt::io::medit::write_sol(&solp, &sol).unwrap();
    let out = dir.path().join("out.mesh");
    let o = cadapt(&[
        "adapt",
        "--model",
        &repo("models/sphere/sphere.step"),
        "--mesh",
        &repo("models/sphere/sphere_coarse.msh"),
        "--metric",
        solp.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let back = cadapt::io::read_mesh(&out).unwrap().mesh;
    assert!(back.n_tets() > mesh.n_tets());
}

fn assert_refused(args: &[&str], status: i32, want: &str, outputs: &[&Path]) {
    let o = cadapt(args);
    assert_eq!(o.status.code(), Some(status), "{args:?}: {}", text(&o));
    let t = text(&o);
    assert!(t.contains(want), "expected `{want}` in: {t}");
    assert!(!t.contains("panicked"), "{t}");
    for p in outputs {
        assert!(!p.exists(), "{} was left behind", p.display());
    }
}

#[test]
fn bad_inputs_are_refused_and_leave_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.msh");
    let rep = dir.path().join("r.json");
    let model = repo("models/cube/cube.step");
    let mesh = repo("models/cube/cube.msh");
    let outs = [out.as_path(), rep.as_path()];

    // A non-SPD metric, named by file and vertex.
    let n = common::read("models/cube/cube.msh").mesh.n_verts();
    let mut sol = vec![[1.0, 0.0, 1.0, 0.0, 0.0, 1.0]; n];
    sol[41] = [1.0, 0.0, -1.0, 0.0, 0.0, 1.0];
    let solp = dir.path().join("bad.sol");
    cadapt::io::medit::write_sol(&solp, &sol).unwrap();
    let base = |metric: &str| {
        vec![
            "adapt".to_string(),
            "--model".into(),
            model.clone(),
            "--mesh".into(),
            mesh.clone(),
            "--metric".into(),
            metric.to_string(),
            "-o".into(),
            out.display().to_string(),
            "--report".into(),
            rep.display().to_string(),
        ]
    };
    let args = base(solp.to_str().unwrap());
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    assert_refused(&a, 1, "vertex 42", &outs);

    // An inverted tet in the input.
    let mut m = common::read("models/cube/cube.msh").mesh;
    let t = cadapt::mesh::TetId(3);
    let mut tv = m.tet(t);
    let r = m.tet_region(t);
    tv.swap(1, 2);
    m.remove_tet(t);
    m.add_tet(tv, r);
    let bad_mesh = dir.path().join("inverted.msh");
    cadapt::io::msh::write(&bad_mesh, &m, cadapt::io::msh::Encoding::Ascii).unwrap();
    let mut args = base("iso:0.2");
    args[4] = bad_mesh.display().to_string();
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    assert_refused(&a, 1, "inverted or flat", &outs);

    // Options outside their ranges: usage errors, exit 2.
    let mut args = base("iso:0.2");
    args.extend(["--alpha".to_string(), "0.5".to_string()]);
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    assert_refused(&a, 2, "alpha = 0.5 is outside", &outs);
    let mut args = base("iso:0.2");
    args.push("--l-low=-1".to_string());
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    assert_refused(&a, 2, "positive finite", &outs);
    // The mesh does not match the CAD.
    let mut args = base("iso:0.2");
    args[2] = repo("models/sphere/sphere.step");
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    assert_refused(&a, 1, "does the mesh match the model", &outs);
    // Both ends of the band given: clap refuses (usage error, exit 2).
    let mut args = base("iso:0.2");
    args.extend(["--l-up".into(), "2".into(), "--l-low".into(), "1".into()]);
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    assert_eq!(cadapt(&a).status.code(), Some(2));
}

/// A refinement loop whose longest edge stops falling marks every edge longer than L_up
/// ([`cadapt::adapt::STALL_ITERATIONS`] iterations after its last new low) and converges,
/// where it used to split a few edges per iteration until it gave up after 30: the seed's
/// shock under `--alpha 0.9`, where splits near the front remake edges as long as those
/// they split.
#[test]
fn a_loop_without_progress_marks_every_long_edge_and_converges() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.msh");
    let rep = dir.path().join("r.json");
    let o = cadapt(&[
        "adapt",
        "--model",
        &repo("models/cube/cube.step"),
        "--mesh",
        &repo("models/cube/cube.msh"),
        "--metric",
        "shock:0.6",
        "--alpha",
        "0.9",
        "-o",
        out.to_str().unwrap(),
        "--report",
        rep.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&rep).unwrap()).unwrap();
    assert_eq!(r["stop"], "converged");
    let l_up = r["options"]["l_up"].as_f64().unwrap();
    let its = r["iterations"].as_array().unwrap();
    assert!(its.len() < 100, "{} iterations", its.len());
    // Some iteration marked every long edge although alpha * L'max was above L_up.
    let jumped = its.iter().any(|it| {
        it["l_ref"].as_f64().unwrap() == l_up && 0.9 * it["l_max"].as_f64().unwrap() > l_up
    });
    assert!(jumped, "no iteration marked every edge longer than L_up");
}

#[test]
fn a_vtu_output_is_refused_with_a_pointer_to_vtu_and_solb_is_a_metric() {
    let dir = tempfile::tempdir().unwrap();
    let model = repo("models/cube_hole/cube_hole.step");
    let mesh = repo("models/cube_hole/cube_hole_coarse.msh");
    let bad = dir.path().join("x.vtu");
    let o = cadapt(&[
        "adapt",
        "--model",
        &model,
        "--mesh",
        &mesh,
        "--metric",
        "iso:0.3",
        "-o",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("give -o OUT.msh (or .mesh, .meshb) and add --vtu"),
        "{}",
        text(&o)
    );
    assert!(!bad.exists());
    // A binary .solb of sizes as the metric, a .meshb out with physical references.
    let n = common::read("models/cube_hole/cube_hole_coarse.msh")
        .mesh
        .n_verts();
    let solb = dir.path().join("h.solb");
    cadapt::io::write_atomic(&solb, |w| {
        cadapt::io::meshb::write_sol_to(w, n, &[1], std::iter::repeat_n(0.3, n))
    })
    .unwrap();
    let out = dir.path().join("out.meshb");
    let o = cadapt(&[
        "adapt",
        "--model",
        &model,
        "--mesh",
        &mesh,
        "--metric",
        solb.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--medit-refs",
        "entity",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let back = cadapt::io::read_mesh(&out).unwrap().mesh;
    let faces: std::collections::BTreeSet<i32> = back.tris().map(|f| back.tri_face(f)).collect();
    assert_eq!(faces.len(), 7, "the model's seven faces, by entity tag");
}

#[test]
fn a_wall_metric_past_the_curvature_limit_is_warned_about_and_one_within_it_is_not() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.msh");
    // --max-tets 10 refuses either run after the metric is loaded: the warning comes first.
    let run = |spec: &str| {
        cadapt(&[
            "adapt",
            "--model",
            &repo("models/cube_hole/cube_hole.step"),
            "--mesh",
            &repo("models/cube_hole/cube_hole_coarse.msh"),
            "--metric",
            spec,
            "--max-tets",
            "10",
            "-o",
            out.to_str().unwrap(),
        ])
    };
    // R = 0.25: κ = HT² / (2 R HN) = 0.01 / 0.0005 = 20.
    let past = run("wall:0.001,0.1,0.05");
    let t = text(&past);
    assert!(
        t.contains("warning: metric wall:0.001,0.1,0.05: past the curvature limit")
            && t.contains("= 20.000 > 1")
            && t.contains("HN >= 2.000e-2"),
        "{t}"
    );
    // κ = 0.8.
    let within = run("wall:0.001,0.02,0.05,0.1");
    assert!(
        !text(&within).contains("curvature limit"),
        "{}",
        text(&within)
    );
    assert!(!past.status.success() && !within.status.success() && !out.exists());
}

/// `adapt` of `models/cube_hole/MESH.msh` to `spec` with `extra` options, without the
/// default chordal bound (these tests compare the sizes the metric options give): the exit
/// status, the report and the printed text.
fn adapt_report(mesh: &str, spec: &str, extra: &[&str]) -> (bool, serde_json::Value, String) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.msh");
    let rep = dir.path().join("r.json");
    let mesh = repo(&format!("models/cube_hole/{mesh}.msh"));
    let mut args = vec![
        "adapt",
        "--model",
        "",
        "--mesh",
        &mesh,
        "--metric",
        spec,
        "-o",
        out.to_str().unwrap(),
        "--report",
        rep.to_str().unwrap(),
    ];
    let model = repo("models/cube_hole/cube_hole.step");
    args[2] = &model;
    args.extend_from_slice(&["--hausd", "none"]);
    args.extend_from_slice(extra);
    let o = cadapt(&args);
    let r = std::fs::read_to_string(&rep)
        .map(|s| serde_json::from_str(&s).unwrap())
        .unwrap_or(serde_json::Value::Null);
    (o.status.success(), r, text(&o))
}

fn tets(r: &serde_json::Value) -> u64 {
    r["output"]["tets"].as_u64().unwrap()
}

#[test]
fn hmin_and_hmax_bound_the_sizes_of_any_metric() {
    let (ok, plain, t) = adapt_report("cube_hole_coarse", "iso:0.1", &[]);
    assert!(ok, "{t}");
    // --hmin 0.2 makes iso:0.1 iso:0.2: about 8× fewer tets.
    let (ok, min, t) = adapt_report("cube_hole_coarse", "iso:0.1", &["--hmin", "0.2"]);
    assert!(ok, "{t}");
    assert!(
        tets(&min) * 4 < tets(&plain),
        "{} vs {}",
        tets(&min),
        tets(&plain)
    );
    assert_eq!(min["metric"], "iso:0.1 --hmin 0.2");
    let (ok, iso2, _) = adapt_report("cube_hole_coarse", "iso:0.2", &[]);
    assert!(ok);
    let ratio = tets(&min) as f64 / tets(&iso2) as f64;
    assert!((0.8..1.25).contains(&ratio), "{ratio}");
    // --hmax 0.1 makes iso:0.2 iso:0.1, and the output's edges are in the band of the bounded
    // metric.
    let (ok, max, t) = adapt_report("cube_hole_coarse", "iso:0.2", &["--hmax", "0.1"]);
    assert!(ok, "{t}");
    assert!(
        tets(&max) > 4 * tets(&iso2),
        "{} vs {}",
        tets(&max),
        tets(&iso2)
    );
    assert!(max["output"]["length"]["max"].as_f64().unwrap() <= 2f64.sqrt());
    // Bounds that cannot hold are usage errors.
    let (ok, _, t) = adapt_report(
        "cube_hole_coarse",
        "iso:0.2",
        &["--hmin", "0.3", "--hmax", "0.1"],
    );
    assert!(
        !ok && t.contains("--hmin 0.3 must be below --hmax 0.1"),
        "{t}"
    );
}

#[test]
fn hgrad_grades_the_input_metric_and_refines_away_from_the_wall() {
    let spec = "wall:0.005,0.1,0.05";
    let (ok, plain, t) = adapt_report("cube_hole_coarse", spec, &[]);
    assert!(ok, "{t}");
    let (ok, graded, t) = adapt_report("cube_hole_coarse", spec, &["--hgrad", "1.3"]);
    assert!(ok, "{t}");
    let changed: usize = t
        .split("gradation --hgrad 1.3: ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{t}"));
    assert!(changed > 0, "{t}");
    assert_eq!(graded["metric"], format!("{spec} --hgrad 1.3"));
    // Gradation only refines: the sizes away from the wall shrink towards it.
    assert!(
        tets(&graded) > tets(&plain),
        "{} vs {}",
        tets(&graded),
        tets(&plain)
    );
    let (ok, _, t) = adapt_report("cube_hole_coarse", spec, &["--hgrad", "1"]);
    assert!(
        !ok && t.contains("--hgrad 1 must be a number above 1"),
        "{t}"
    );
}

#[test]
fn optimize_only_keeps_the_vertices_and_raises_the_shapes() {
    let (ok, r, t) = adapt_report("cube_hole", "iso:0.1", &["--optimize-only"]);
    assert!(ok, "{t}");
    assert_eq!(r["stop"], "not_run");
    assert_eq!(r["input"]["vertices"], r["output"]["vertices"]);
    assert_eq!(r["operations"]["edge_splits"], 0);
    assert_eq!(r["operations"]["edge_collapses"], 0);
    let o = &r["optimization"];
    let (before, after) = (
        o["above_target_before"].as_f64().unwrap(),
        o["above_target_after"].as_f64().unwrap(),
    );
    assert!(after > before && o["smoothed"].as_u64().unwrap() > 0, "{o}");
    let q = |s: &str| r[s]["quality"]["min"].as_f64().unwrap();
    assert!(
        q("output") >= q("input"),
        "{} < {}",
        q("output"),
        q("input")
    );
}

/// The triangles of `mesh` on model face `face`, each as its sorted vertex coordinates.
fn face_triangles(mesh: &cadapt::mesh::Mesh, face: i32) -> Vec<[[u64; 3]; 3]> {
    let mut out: Vec<[[u64; 3]; 3]> = mesh
        .tris()
        .filter(|f| mesh.tri_face(*f) == face)
        .map(|f| {
            let mut p = mesh
                .tri(f)
                .map(|v| mesh.coord(v).to_array().map(f64::to_bits));
            p.sort_unstable();
            p
        })
        .collect();
    out.sort_unstable();
    out
}

#[test]
fn required_faces_keep_their_mesh_while_the_rest_is_adapted() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.msh");
    let mesh = repo("models/cube_hole/cube_hole_coarse.msh");
    let o = cadapt(&[
        "adapt",
        "--model",
        &repo("models/cube_hole/cube_hole.step"),
        "--mesh",
        &mesh,
        "--metric",
        "iso:0.08",
        "--required",
        "face:1, face:7",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("required (kept as they are): face 1, face 7"));
    let before = cadapt::io::read_mesh(Path::new(&mesh)).unwrap().mesh;
    let after = cadapt::io::read_mesh(&out).unwrap().mesh;
    for face in [1, 7] {
        let (b, a) = (face_triangles(&before, face), face_triangles(&after, face));
        assert!(!b.is_empty());
        assert_eq!(a, b, "face {face} changed");
    }
    // The other faces were refined.
    let other = |m: &cadapt::mesh::Mesh| (2..=6).map(|f| face_triangles(m, f).len()).sum::<usize>();
    assert!(
        other(&after) > 3 * other(&before),
        "{} vs {}",
        other(&after),
        other(&before)
    );
    assert!(after.n_tets() > 5 * before.n_tets());
    // Entities the model lacks, and names that are no group, are refused.
    for (bad, want) in [
        (
            "face:99",
            "--required face:99: the model has no such entity",
        ),
        ("face:x", "--required face:x: the tag is not an integer"),
        ("inlet", "--required inlet: neither face:N"),
    ] {
        let o = cadapt(&[
            "adapt",
            "--model",
            &repo("models/cube_hole/cube_hole.step"),
            "--mesh",
            &mesh,
            "--metric",
            "iso:0.08",
            "--required",
            bad,
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(
            !o.status.success() && text(&o).contains(want),
            "{}",
            text(&o)
        );
    }
}

#[test]
fn progress_lines_without_a_terminal_nothing_when_quiet_and_a_line_per_iteration_with_v2() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.msh");
    let run = |extra: &[&str]| {
        let mesh = repo("models/cube_hole/cube_hole_coarse.msh");
        let model = repo("models/cube_hole/cube_hole.step");
        let mut args = vec![
            "adapt",
            "--model",
            &model,
            "--mesh",
            &mesh,
            "--metric",
            "iso:0.15",
            "-o",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        cadapt(&args)
    };
    let loud = run(&[]);
    assert!(loud.status.success() && !loud.stdout.is_empty());
    // Without a terminal, progress is plain lines on standard error: the first as the run
    // starts, the last when it is done, the rest at phase changes and every few seconds.
    let err = String::from_utf8_lossy(&loud.stderr);
    let progress: Vec<&str> = err.lines().filter(|l| l.starts_with("cadapt: ")).collect();
    assert!(
        progress.first().is_some_and(|l| l.contains("starting"))
            && progress
                .last()
                .is_some_and(|l| l.contains(", done; ") && l.contains(" tets")),
        "{err}"
    );
    for quiet in [&["--quiet"][..], &["-v", "0"]] {
        let o = run(quiet);
        assert!(
            o.status.success() && o.stdout.is_empty() && o.stderr.is_empty(),
            "{quiet:?}: {}",
            text(&o)
        );
        assert!(out.exists());
    }
    let o = run(&["-v", "2"]);
    let err = String::from_utf8_lossy(&o.stderr);
    let lines = err
        .lines()
        .filter(|l| l.starts_with("cadapt: iteration "))
        .count();
    let r = run(&["--report", dir.path().join("r.json").to_str().unwrap()]);
    assert!(r.status.success());
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("r.json")).unwrap()).unwrap();
    assert_eq!(lines, rep["iterations"].as_array().unwrap().len(), "{err}");
    assert!(lines > 0);
    for bad in [
        &["--quiet", "-v", "1"][..],
        &["-v", "3"],
        &["--progress-every", "0"],
        &["--progress-every", "nan"],
    ] {
        let o = run(bad);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", text(&o));
    }
}

#[test]
fn an_input_given_as_an_output_is_refused_and_left_as_it_was() {
    let dir = tempfile::tempdir().unwrap();
    let (mesh, model) = (dir.path().join("in.msh"), dir.path().join("m.step"));
    std::fs::copy(repo("models/cube_hole/cube_hole_coarse.msh"), &mesh).unwrap();
    std::fs::copy(repo("models/cube_hole/cube_hole.step"), &model).unwrap();
    let link = dir.path().join("link.msh");
    std::os::unix::fs::symlink(&mesh, &link).unwrap();
    let before = [&mesh, &model].map(|p| std::fs::read(p).unwrap());
    let (m, s) = (mesh.to_str().unwrap(), model.to_str().unwrap());
    let other = dir.path().join("out.msh");
    let o_ = other.to_str().unwrap();
    let l = link.to_str().unwrap();
    for args in [
        vec![
            "adapt", "--model", s, "--mesh", m, "--metric", "iso:0.2", "-o", m,
        ],
        vec![
            "adapt", "--model", s, "--mesh", m, "--metric", "iso:0.2", "-o", o_, "--report", s,
        ],
        vec![
            "adapt", "--model", s, "--mesh", m, "--metric", "iso:0.2", "-o", l,
        ],
        vec!["classify", "--model", s, "--mesh", m, "-o", m],
        vec!["stats", "--mesh", m, "--metric", "iso:0.2", "--json", m],
        vec!["check", "--model", s, "--mesh", m, "--json", s],
    ] {
        let o = cadapt(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", text(&o));
        assert!(
            text(&o).contains("an output may not replace a file the command reads"),
            "{}",
            text(&o)
        );
        assert!(!other.exists(), "{args:?}");
    }
    assert_eq!(before, [&mesh, &model].map(|p| std::fs::read(p).unwrap()));
    // No temporaries left beside them.
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n.to_string_lossy().starts_with(".cadapt-"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}
