//! Solution-driven adaptation end to end (issue 11): Hessian recovery on a Gmsh mesh,
//! `cadapt metric`, and `cadapt adapt --field` carrying fields onto the adapted mesh.

mod common;

use cadapt::io::fields::{read_fields, write_sol_fields_to};
use cadapt::solution::hessian::recover_hessians;
use cadapt::solution::Field;
use common::{cadapt, repo_arg as repo, text};
use glam::DVec3;

fn write_sol(path: &std::path::Path, mesh: &cadapt::mesh::Mesh, fields: &[Field]) {
    let mut buf = Vec::new();
    write_sol_fields_to(&mut buf, mesh, fields).unwrap();
    std::fs::write(path, buf).unwrap();
}

fn is_interior(mesh: &cadapt::mesh::Mesh, v: cadapt::mesh::VertId) -> bool {
    mesh.vert_class(v).is_some_and(|e| e.dim == 3)
}

#[test]
fn hessians_of_quadratics_are_exact_at_the_vertices_of_a_gmsh_mesh() {
    let file = common::read("models/cube/cube.msh");
    let m = &file.mesh;
    let q = |x: DVec3| 1.0 - x.y + 3.0 * x.x * x.x - 5.0 * x.x * x.z + 0.5 * x.y * x.y + x.y * x.z;
    let vals: Vec<f64> = m.coords().iter().map(|x| q(*x)).collect();
    let h = recover_hessians(m, &vals).unwrap();
    let want = [6.0, 0.0, 1.0, -5.0, 1.0, 0.0];
    let (mut interior, mut worst) = (0, 0.0f64);
    let mut worst_boundary = 0.0f64;
    for v in m.verts() {
        let err = (0..6)
            .map(|k| (h[v.idx()][k] - want[k]).abs())
            .fold(0.0, f64::max);
        if is_interior(m, v) {
            interior += 1;
            worst = worst.max(err);
        } else {
            worst_boundary = worst_boundary.max(err);
        }
    }
    eprintln!(
        "{interior} interior vertices: worst error {worst:.2e}; boundary {worst_boundary:.2e}"
    );
    assert!(interior > 300);
    assert!(worst < 1e-9, "interior {worst}");
    assert!(worst_boundary < 1e-9, "boundary {worst_boundary}");
}

#[test]
fn the_metric_of_x2_plus_100y2_has_sizes_10_to_1_between_x_and_y() {
    let dir = tempfile::tempdir().unwrap();
    let file = common::read("models/cube/cube.msh");
    let u = Field::sample("u", 1, &file.mesh, |x, o| {
        o[0] = x.x * x.x + 100.0 * x.y * x.y
    });
    let sol = dir.path().join("u.sol");
    write_sol(&sol, &file.mesh, &[u]);
    let out = dir.path().join("m.sol");
    let o = cadapt(&[
        "metric",
        "--mesh",
        &repo("models/cube/cube.msh"),
        "--field",
        sol.to_str().unwrap(),
        "--target-tets",
        "20000",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let cadapt::io::medit::Sol::Tensor(t) = cadapt::io::medit::read_sol(&out).unwrap() else {
        panic!("not a tensor .sol");
    };
    let mut worst = 0.0f64;
    for v in file.mesh.verts().filter(|v| is_interior(&file.mesh, *v)) {
        let m = cadapt::metric::Metric::from_components(t[v.idx()]).unwrap();
        let ratio = m.desired_length(DVec3::X) / m.desired_length(DVec3::Y);
        worst = worst.max((ratio / 10.0 - 1.0).abs());
    }
    assert!(worst < 0.05, "size ratio off 10 by {worst}");
    // The same metric as a data-only .msh, read by `stats` with the mesh.
    let msh = dir.path().join("m.msh");
    let o = cadapt(&[
        "metric",
        "--mesh",
        &repo("models/cube/cube.msh"),
        "--field",
        sol.to_str().unwrap(),
        "--target-tets",
        "20000",
        "-o",
        msh.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let o = cadapt(&[
        "stats",
        "--mesh",
        &repo("models/cube/cube.msh"),
        "--metric",
        msh.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn adapt_carries_a_linear_field_exactly_and_writes_it_to_msh_and_vtu() {
    let dir = tempfile::tempdir().unwrap();
    let file = common::read("models/cube/cube.msh");
    let lin = |x: DVec3| 2.0 + 3.0 * x.x - 1.5 * x.y + 0.25 * x.z;
    let p = Field::sample("p", 1, &file.mesh, |x, o| o[0] = lin(x));
    let vel = Field::sample("vel", 3, &file.mesh, |x, o| {
        o.copy_from_slice(&[lin(x), -x.z, 7.0])
    });
    let sol = dir.path().join("sol.sol");
    write_sol(&sol, &file.mesh, &[p, vel]);
    let out = dir.path().join("out.msh");
    let vtu = dir.path().join("out.vtu");
    let o = cadapt(&[
        "adapt",
        "--model",
        &repo("models/cube/cube.step"),
        "--mesh",
        &repo("models/cube/cube.msh"),
        "--metric",
        "iso:0.2",
        "--field",
        sol.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--vtu",
        vtu.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("fields carried: sol_1, sol_2"),
        "{}",
        text(&o)
    );
    let adapted = cadapt::io::read_mesh(&out).unwrap();
    assert!(
        adapted.mesh.n_tets() < file.mesh.n_tets() / 2,
        "the mesh did change"
    );
    let fields = read_fields(&out, &out, &adapted).unwrap();
    assert_eq!(fields.len(), 2);
    let mut worst = 0.0f64;
    for v in adapted.mesh.verts() {
        let x = adapted.mesh.coord(v);
        worst = worst
            .max((fields[0].at(v)[0] - lin(x)).abs())
            .max((fields[1].at(v)[0] - lin(x)).abs())
            .max((fields[1].at(v)[1] + x.z).abs())
            .max((fields[1].at(v)[2] - 7.0).abs());
    }
    assert!(worst < 1e-12, "linear field off by {worst}");
    let v = String::from_utf8_lossy(&std::fs::read(&vtu).unwrap()).into_owned();
    assert!(v.contains(r#"Name="sol_1""#) && v.contains(r#"Name="sol_2" NumberOfComponents="3""#));
    let vf = cadapt::io::vtu::read(&vtu).unwrap();
    let back = read_fields(&vtu, &vtu, &vf).unwrap();
    assert!(back.iter().any(|f| f.name == "sol_2" && f.components == 3));
}

#[test]
fn bad_field_input_is_refused_with_nothing_written() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("short.sol");
    std::fs::write(
        &bad,
        "MeshVersionFormatted 2\nDimension 3\nSolAtVertices\n2\n1 1\n1\n2\nEnd\n",
    )
    .unwrap();
    let out = dir.path().join("m.sol");
    let o = cadapt(&[
        "metric",
        "--mesh",
        &repo("models/cube/cube.msh"),
        "--field",
        bad.to_str().unwrap(),
        "--target-tets",
        "1000",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("short.sol") && text(&o).contains("2 values for a mesh of 1189"));
    assert!(!out.exists());
    let o = cadapt(&[
        "metric",
        "--mesh",
        &repo("models/cube/cube.msh"),
        "--field",
        bad.to_str().unwrap(),
        "--target-tets",
        "1000",
        "--gradation",
        "0.5",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--gradation 0.5"));
}

/// `--target-tets N` gives an adapted mesh within ±30 % of N (issue 11). The field is smooth
/// and not polynomial, and was not among the cases that set
/// `budget::ADAPTED_TET_VOLUME_FRACTION`; its sizes stay well below the cube's side.
#[test]
fn target_tets_gives_an_adapted_mesh_within_30_percent() {
    let dir = tempfile::tempdir().unwrap();
    let file = common::read("models/cube/cube.msh");
    let u = Field::sample("u", 1, &file.mesh, |x, o| {
        o[0] = (4.0 * x.x).sin() * (3.0 * x.y).cos() + x.z * x.z
    });
    let sol = dir.path().join("u.sol");
    write_sol(&sol, &file.mesh, &[u]);
    for n in [5000usize, 12000] {
        let metric = dir.path().join(format!("m{n}.sol"));
        let o = cadapt(&[
            "metric",
            "--mesh",
            &repo("models/cube/cube.msh"),
            "--field",
            sol.to_str().unwrap(),
            "--target-tets",
            &n.to_string(),
            "-o",
            metric.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", text(&o));
        let out = dir.path().join(format!("a{n}.msh"));
        let o = cadapt(&[
            "adapt",
            "--model",
            &repo("models/cube/cube.step"),
            "--mesh",
            &repo("models/cube/cube.msh"),
            "--metric",
            metric.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", text(&o));
        let tets = cadapt::io::read_mesh(&out).unwrap().mesh.n_tets();
        let ratio = tets as f64 / n as f64;
        eprintln!("target {n}: {tets} tets ({ratio:.3})");
        assert!((0.7..=1.3).contains(&ratio), "target {n}: {tets} tets");
    }
}
