//! `cadapt classify` and `cadapt check` end to end on the committed models, and the failures
//! they must report.

mod common;

use cadapt::mesh::{GeomEntity, TetId};
use common::{cadapt, text};

fn cad(name: &str) -> String {
    common::cad(name).display().to_string()
}

fn mesh(name: &str) -> String {
    common::repo(&format!("models/{name}/{name}.msh"))
        .display()
        .to_string()
}

#[test]
fn check_passes_on_every_model() {
    for name in [
        "cube",
        "cube_hole",
        "sphere",
        "torus",
        "bracket",
        "two_boxes",
        "baffle",
    ] {
        let dir = tempfile::tempdir().unwrap();
        let json = dir.path().join("r.json");
        let o = cadapt(&[
            "check",
            "--model",
            &cad(name),
            "--mesh",
            &mesh(name),
            "--json",
            json.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{name}: {}", text(&o));
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        assert!(r["violations"].as_array().unwrap().is_empty());
        assert!(r["max_vertex_distance"].as_f64().unwrap() < 1e-9, "{name}");
        for v in r["volumes"].as_array().unwrap() {
            // Coarse meshes of curved models lose some volume to chords; planar ones none.
            assert!(
                v["relative_error"].as_f64().unwrap().abs() < 0.05,
                "{name}: {v}"
            );
        }
    }
}

#[test]
fn classify_writes_msh_mirroring_the_cad_that_passes_check() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("two_boxes.msh");
    // Start from a bare copy (Medit, no triangles) so nothing comes from Gmsh's tags.
    let mut bare = common::read("models/two_boxes/two_boxes.msh").mesh;
    bare.clear_classification();
    let bare_path = dir.path().join("bare.mesh");
    cadapt::io::medit::write(&bare_path, &bare).unwrap();
    let o = cadapt(&[
        "classify",
        "--model",
        &cad("two_boxes"),
        "--mesh",
        bare_path.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let back = cadapt::io::read_mesh(&out).unwrap().mesh;
    let counts: Vec<usize> = (0..4).map(|d| back.topology.of_dim(d).len()).collect();
    assert_eq!(counts, vec![12, 20, 11, 2]);
    let gmsh = common::read("models/two_boxes/two_boxes.msh").mesh;
    common::assert_same_mesh_within(&gmsh, &back, 0.0, 1e-9);
    let o = cadapt(&[
        "check",
        "--model",
        &cad("two_boxes"),
        "--mesh",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    // An unclassified mesh given to check is classified first.
    let o = cadapt(&[
        "check",
        "--model",
        &cad("two_boxes"),
        "--mesh",
        bare_path.to_str().unwrap(),
    ]);
    assert!(o.status.success() && text(&o).contains("classified it first"));
}

#[test]
fn check_against_the_wrong_model_fails() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("r.json");
    let o = cadapt(&[
        "check",
        "--model",
        &cad("sphere"),
        "--mesh",
        &mesh("cube"),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("violations"));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let v: Vec<&str> = r["violations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    // The cube's faces 2..6 do not exist in the sphere; its vertices are far from face 1.
    assert!(v
        .iter()
        .any(|s| s.contains("model face 6: used by cells, not in the model")));
    assert!(v
        .iter()
        .any(|s| s.contains("classified on model face 1 but")));
}

#[test]
fn a_boundary_vertex_moved_off_its_face_fails() {
    let dir = tempfile::tempdir().unwrap();
    let mut m = common::read("models/cube_hole/cube_hole.msh").mesh;
    let v = m
        .verts()
        .find(|v| m.vert_class(*v) == Some(GeomEntity::face(1)))
        .expect("a vertex on face 1");
    let model = cadapt::model::load_model(std::path::Path::new(&cad("cube_hole"))).unwrap();
    let n = model
        .normal(GeomEntity::face(1), m.vert_params(v), None)
        .unwrap();
    m.set_coord(v, m.coord(v) + n * 1e-3);
    let p = dir.path().join("moved.msh");
    cadapt::io::msh::write(&p, &m, cadapt::io::msh::Encoding::Ascii).unwrap();
    let o = cadapt(&[
        "check",
        "--model",
        &cad("cube_hole"),
        "--mesh",
        p.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let t = text(&o);
    assert!(
        t.contains(&format!("vertex {v} at")) && t.contains("model face 1 but 1.000e-3 from it"),
        "{t}"
    );
}

#[test]
fn a_flipped_tet_fails() {
    let dir = tempfile::tempdir().unwrap();
    let mut m = common::read("models/cube/cube.msh").mesh;
    let t = TetId(10);
    let mut tv = m.tet(t);
    let r = m.tet_region(t);
    tv.swap(0, 1);
    m.remove_tet(t);
    m.add_tet(tv, r);
    let p = dir.path().join("flipped.msh");
    cadapt::io::msh::write(&p, &m, cadapt::io::msh::Encoding::Binary).unwrap();
    let o = cadapt(&[
        "check",
        "--model",
        &cad("cube"),
        "--mesh",
        p.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).contains("inverted or flat"), "{}", text(&o));
}

#[test]
fn model_errors_name_the_file_and_exit_1() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.step");
    std::fs::write(&bad, "ISO-10303-21;\nHEADER;\nENDSEC;\n").unwrap();
    for args in [
        vec![
            "check",
            "--model",
            bad.to_str().unwrap(),
            "--mesh",
            &mesh("cube"),
        ],
        vec!["check", "--model", "/no/such.step", "--mesh", &mesh("cube")],
        vec![
            "classify",
            "--model",
            &cad("sphere"),
            "--mesh",
            &mesh("cube"),
            "-o",
            "/tmp/never-written.msh",
        ],
    ] {
        let o = cadapt(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", text(&o));
        let t = text(&o);
        assert!(t.contains("error"), "{t}");
        assert!(!t.contains("panicked") && !t.contains("terminate"), "{t}");
    }
    let o = cadapt(&[
        "check",
        "--model",
        bad.to_str().unwrap(),
        "--mesh",
        &mesh("cube"),
    ]);
    assert!(text(&o).contains("broken.step"));
    let o = cadapt(&[
        "classify",
        "--model",
        &cad("sphere"),
        "--mesh",
        &mesh("cube"),
        "-o",
        "/tmp/never-written.msh",
    ]);
    assert!(
        text(&o).contains("does the mesh match the model"),
        "{}",
        text(&o)
    );
    assert!(!std::path::Path::new("/tmp/never-written.msh").exists());
}

#[test]
fn a_non_manifold_step_read_first_in_a_process_keeps_its_solids() {
    // Each run is a fresh process, so the STEP reader's settings start from scratch. The
    // STEP numbers entities otherwise than the BREP the mesh was made from, so the mesh is
    // classified onto it first.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("onto_step.msh");
    let step = common::repo("models/two_boxes/two_boxes.step");
    let step = step.to_str().unwrap();
    let o = cadapt(&[
        "classify",
        "--model",
        step,
        "--mesh",
        &mesh("two_boxes"),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let o = cadapt(&["check", "--model", step, "--mesh", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let t = text(&o);
    assert!(t.contains("region 1:") && t.contains("region 2:"), "{t}");
    // With the BREP's numbering the mesh's tags do not follow the STEP's: check says so and
    // checks the mesh classified from scratch (issue 22 item 5).
    let o = cadapt(&["check", "--model", step, "--mesh", &mesh("two_boxes")]);
    let t = text(&o);
    assert!(
        o.status.success() && t.contains("do not follow the model's numbering"),
        "{t}"
    );
}

#[test]
fn check_reclassifies_a_mesh_whose_tags_follow_another_numbering_and_says_so() {
    // The cube's mesh with its model faces renumbered (tag f becomes f mod 6 + 1), as a
    // mesh made from another export of the same part would carry.
    let mut m = common::read("models/cube/cube.msh").mesh;
    let renumber = |f: i32| f % 6 + 1;
    for f in m.tris().collect::<Vec<_>>() {
        let t = m.tri_face(f);
        m.set_tri_face(f, renumber(t));
    }
    for v in m.verts().collect::<Vec<_>>() {
        if let Some(e) = m.vert_class(v).filter(|e| e.dim == 2) {
            let p = m.vert_params(v);
            m.set_vert_class(v, Some(GeomEntity::face(renumber(e.tag))), p);
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("renumbered.msh");
    cadapt::io::msh::write(&path, &m, cadapt::io::msh::Encoding::Ascii).unwrap();
    let o = cadapt(&[
        "check",
        "--model",
        &cad("cube"),
        "--mesh",
        path.to_str().unwrap(),
    ]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("the mesh file's entity tags do not follow the model's numbering")
            && t.contains("agreement with the mesh file's tags"),
        "{t}"
    );
    // The mesh as committed follows the model's numbering: checked as it is, no note.
    let o = cadapt(&["check", "--model", &cad("cube"), "--mesh", &mesh("cube")]);
    assert!(
        o.status.success() && !text(&o).contains("do not follow"),
        "{}",
        text(&o)
    );
}

#[test]
fn a_vertex_on_its_faces_surface_but_outside_its_trim_fails_the_check() {
    // cube_hole's top face z = 1 is the plane trimmed by the hole of radius 0.25 around
    // (0.5, 0.5). Its vertex nearest the hole, moved along the plane to just inside the
    // circle, is on the face's surface but outside its trim.
    use cadapt::geometry_check::check_against_model;
    let model = cadapt::model::load_model(&common::cad("cube_hole")).unwrap();
    let mut m = common::read("models/cube_hole/cube_hole.msh").mesh;
    let size = cadapt::model::model_size(model.as_ref()).unwrap();
    let tol = 1e-6 * size;
    let clean = check_against_model(&mut m.clone(), model.as_ref(), tol).unwrap();
    assert!(
        clean.violations.is_empty(),
        "{:?}",
        clean.violations.first()
    );
    let centre = glam::DVec2::new(0.5, 0.5);
    let r =
        |v: cadapt::mesh::VertId, m: &cadapt::mesh::Mesh| (m.coord(v).truncate() - centre).length();
    let v = m
        .verts()
        .filter(|v| m.vert_class(*v).is_some_and(|e| e.dim == 2))
        .filter(|v| (m.coord(*v).z - 1.0).abs() < 1e-12)
        .min_by(|a, b| r(*a, &m).total_cmp(&r(*b, &m)))
        .expect("a vertex on the top face");
    let x = m.coord(v);
    let dir = (x.truncate() - centre).normalize();
    let inside = centre + dir * (0.25 - 0.01);
    m.set_coord(v, glam::DVec3::new(inside.x, inside.y, 1.0));
    let report = check_against_model(&mut m, model.as_ref(), tol).unwrap();
    let named = format!("vertex {v} at");
    let hit = report
        .violations
        .iter()
        .find(|s| s.starts_with(&named) && s.contains("from it"));
    assert!(hit.is_some(), "{:?}", report.violations);
    // Its distance to the trimmed face is its distance to the hole's rim, about 0.01.
    assert!(
        report.max_vertex_distance > 0.009,
        "{}",
        report.max_vertex_distance
    );
}

/// `check --hausd auto` holds the boundary to 0.5 % of the local radius of curvature: Gmsh's
/// coarse mesh of cube_hole (chords across the hole 6.5 times that) fails it and names the
/// bound, where the plain check passes.
#[test]
fn a_chord_past_the_relative_chordal_bound_fails_check() {
    let args = |h: &'static str| {
        vec![
            "check".to_string(),
            "--model".to_string(),
            cad("cube_hole"),
            "--mesh".to_string(),
            mesh("cube_hole"),
            "--hausd".to_string(),
            h.to_string(),
        ]
    };
    let run = |h| {
        let a = args(h);
        cadapt(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let o = run("none");
    assert!(o.status.success(), "{}", text(&o));
    let o = run("auto");
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("times the chordal bound 0.5 % of the local radius of curvature"),
        "{}",
        text(&o)
    );
    let o = run("0");
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
}

/// The chordal test's slack is how far the vertices lie off the model, not the distance
/// tolerance they are allowed (the classification's by default): a bound just below
/// cube_hole's largest chord, by half that tolerance, fails although the chord is within
/// the bound plus the tolerance; a bound just above it passes.
#[test]
fn a_chord_past_an_absolute_bound_by_less_than_the_tolerance_fails_check() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("r.json");
    let run = |hausd: &str, json: Option<&std::path::Path>| {
        let (model, m) = (cad("cube_hole"), mesh("cube_hole"));
        let mut a = vec!["check", "--model", &model, "--mesh", &m, "--hausd", hausd];
        if let Some(j) = json {
            a.extend(["--json", j.to_str().unwrap()]);
        }
        cadapt(&a)
    };
    let o = run("none", Some(&json));
    assert!(o.status.success(), "{}", text(&o));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let chord = r["max_chord_error"].as_f64().unwrap();
    let tol = r["tolerance"].as_f64().unwrap();
    let off = r["max_vertex_distance"].as_f64().unwrap();
    assert!(chord > 0.0 && off < 0.1 * tol, "{chord} {tol} {off}");
    let below = format!("{:e}", chord - 0.5 * tol);
    let o = run(&below, None);
    assert_eq!(o.status.code(), Some(1), "--hausd {below}: {}", text(&o));
    assert!(text(&o).contains("times the chordal bound"), "{}", text(&o));
    let above = format!("{:e}", chord * (1.0 + 1e-6));
    let o = run(&above, None);
    assert!(o.status.success(), "--hausd {above}: {}", text(&o));
}
