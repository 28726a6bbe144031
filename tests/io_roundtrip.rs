//! Round trips through every format, and files written by Gmsh itself.

mod common;

use cadapt::io::{self, medit, msh, IoError};
use cadapt::mesh::{fixtures, GeomEntity};
use common::{assert_same_mesh, assert_same_mesh_within, read, repo};

#[test]
fn every_model_mesh_from_gmsh_passes_check() {
    for name in [
        "cube",
        "cube_hole",
        "sphere",
        "torus",
        "bracket",
        "two_boxes",
        "baffle",
    ] {
        let m = read(&format!("models/{name}/{name}.msh")).mesh;
        let v = m.check();
        assert!(v.is_empty(), "{name}: {:?}", &v[..v.len().min(5)]);
    }
    // The baffle's plate is embedded in the region, found though $Entities omits it.
    let b = read("models/baffle/baffle.msh").mesh;
    assert_eq!(
        b.topology.get(GeomEntity::region(1)).unwrap().embedded,
        vec![GeomEntity::face(7)]
    );
    // The sphere's pole edges are degenerate and carry no mesh.
    let s = read("models/sphere/sphere.msh").mesh;
    assert!(s.topology.of_dim(1).iter().filter(|r| r.degenerate).count() == 2);
}

#[test]
fn gmsh_mesh_is_read_with_its_classification_and_is_valid() {
    let f = read("models/cube/cube.msh");
    let m = &f.mesh;
    assert_eq!(m.topology.of_dim(0).len(), 8);
    assert_eq!(m.topology.of_dim(1).len(), 12);
    assert_eq!(m.topology.of_dim(2).len(), 6);
    assert_eq!(m.topology.of_dim(3).len(), 1);
    let v = m.check();
    assert!(v.is_empty(), "{:?}", &v[..v.len().min(5)]);
    // SaveParametric: every face and edge vertex carries finite parameters.
    for x in m.verts() {
        let c = m.vert_class(x).unwrap();
        let p = m.vert_params(x);
        if c.dim == 1 || c.dim == 2 {
            assert!(p[..c.dim as usize].iter().all(|u| u.is_finite()), "{c}");
        }
    }
}

#[test]
fn msh41_ascii_and_binary_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    for (name, mesh) in [
        ("cube", read("models/cube/cube.msh").mesh),
        ("two_boxes", read("models/two_boxes/two_boxes.msh").mesh),
        ("baffle", read("models/baffle/baffle.msh").mesh),
        ("sphere", read("models/sphere/sphere.msh").mesh),
        ("kuhn", fixtures::kuhn_grid(3)),
    ] {
        for enc in [msh::Encoding::Ascii, msh::Encoding::Binary] {
            let p = dir.path().join(format!("{name}-{enc:?}.msh"));
            msh::write(&p, &mesh, enc).unwrap();
            let back = io::read_mesh(&p).unwrap_or_else(|e| panic!("{e}"));
            assert_same_mesh(&mesh, &back.mesh);
            assert_eq!(
                back.mesh.topology.of_dim(2).len(),
                mesh.topology.of_dim(2).len()
            );
            for r in mesh.topology.all() {
                let b = back.mesh.topology.get(r.entity).expect("entity kept");
                assert_eq!(b.bounding, r.bounding, "{}", r.entity);
            }
            assert!(back.mesh.check().is_empty(), "{name} {enc:?}");
        }
    }
}

#[test]
fn gmsh_binary_41_and_ascii_22_read_like_ascii_41() {
    let a = read("tests/data/cube_coarse_41.msh").mesh;
    let b = read("tests/data/cube_coarse_bin41.msh").mesh;
    // Gmsh prints 16 significant digits in ASCII, so positions agree to 1 ulp-ish only.
    assert_same_mesh_within(&a, &b, 1e-12, 1e-12);
    let c = read("tests/data/cube_coarse_22.msh").mesh;
    assert_eq!(c.n_tets(), a.n_tets());
    assert_eq!(c.n_tris(), a.n_tris());
    assert_eq!(c.n_segs(), a.n_segs());
    // MSH 2.2 has no parameters or $Entities but the same vertex entities.
    let mut ca: Vec<_> = a.verts().map(|v| a.vert_class(v)).collect();
    let mut cc: Vec<_> = c.verts().map(|v| c.vert_class(v)).collect();
    ca.sort();
    cc.sort();
    assert_eq!(ca, cc);
    assert!(c.check().is_empty(), "{:?}", c.check());
}

#[test]
fn medit_round_trip_keeps_cells_and_derives_vertex_classes() {
    let dir = tempfile::tempdir().unwrap();
    let m = read("models/cube/cube.msh").mesh;
    let p = dir.path().join("cube.mesh");
    medit::write(&p, &m).unwrap();
    let mut back = io::read_mesh(&p).unwrap().mesh;
    // Medit carries no parameters and no topology: restore them to compare the rest.
    for v in back.verts().collect::<Vec<_>>() {
        let c = back.vert_class(v);
        back.set_vert_class(v, c, m.vert_params(v));
    }
    back.topology = m.topology.clone();
    assert_same_mesh(&m, &back);
}

#[test]
fn medit_without_triangles_reads_as_unclassified() {
    let dir = tempfile::tempdir().unwrap();
    let mut m = fixtures::kuhn_grid(2);
    m.clear_classification();
    let p = dir.path().join("bare.mesh");
    medit::write(&p, &m).unwrap();
    let back = io::read_mesh(&p).unwrap().mesh;
    assert!(!back.is_classified());
    assert!(back.verts().all(|v| back.vert_class(v).is_none()));
    assert!(back.check().is_empty());
}

#[test]
fn sol_round_trip_and_gmsh_node_data_metric() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("m.sol");
    let vals = vec![
        [1.0, 0.25, 2.0, 0.0, 0.1, 3.0],
        [4.0, 0.0, 4.0, 0.0, 0.0, 4.0],
    ];
    medit::write_sol(&p, &vals).unwrap();
    assert_eq!(medit::read_sol(&p).unwrap(), medit::Sol::Tensor(vals));

    let mesh_path = repo("tests/data/cube_coarse_41.msh");
    let f = io::read_mesh(&mesh_path).unwrap();
    for data in ["cube_coarse_metric_41.msh", "cube_coarse_metric_bin41.msh"] {
        let spec = repo(&format!("tests/data/{data}"));
        let src = cadapt::metric::load_metric(spec.to_str().unwrap(), &mesh_path, &f).unwrap();
        let ms = src.vertex_metrics(&f.mesh).unwrap();
        for v in f.mesh.verts() {
            // The sample script wrote h = 0.1 + 0.2 x along x, h/2 along y, h/3 along z.
            let h = 0.1 + 0.2 * f.mesh.coord(v).x;
            let m = &ms[v.idx()];
            assert!((m.desired_length(glam::DVec3::X) - h).abs() < 1e-12 * h.max(1.0));
            assert!((m.desired_length(glam::DVec3::Z) - h / 3.0).abs() < 1e-12);
        }
    }
}

#[test]
fn vtu_is_written_with_fields() {
    let dir = tempfile::tempdir().unwrap();
    let m = fixtures::kuhn_grid(2);
    let p = dir.path().join("k.vtu");
    let eta = vec![0.432; m.tet_capacity()];
    let fields = io::vtu::Fields {
        cell: vec![("eta".into(), eta)],
        point: vec![("h".into(), vec![0.5; m.vert_capacity()])],
    };
    io::vtu::write(&p, &m, &fields).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.contains(r#"NumberOfCells="48""#));
    assert!(text.contains(r#"Name="eta""#) && text.contains(r#"Name="h""#));
    assert_eq!(
        text.lines().filter(|l| *l == "10").count(),
        48,
        "one VTK_TETRA type per tet"
    );
    let short = io::vtu::Fields {
        cell: vec![("eta".into(), vec![1.0])],
        point: vec![],
    };
    let e: IoError = io::vtu::write(&p, &m, &short).unwrap_err();
    assert!(e.fault.contains("too short"));
}

#[test]
fn entity_kinds_survive_in_two_solid_model() {
    let m = read("models/two_boxes/two_boxes.msh").mesh;
    let regions: std::collections::BTreeSet<i32> = m.tets().map(|t| m.tet_region(t)).collect();
    assert_eq!(regions.len(), 2);
    // The shared face bounds both volumes.
    let shared: Vec<_> = m
        .topology
        .of_dim(2)
        .iter()
        .filter(|f| {
            m.topology.of_dim(3).iter().all(|v| {
                m.topology
                    .is_in_closure_of(f.entity, GeomEntity::region(v.entity.tag))
            })
        })
        .collect();
    assert_eq!(shared.len(), 1);
}
