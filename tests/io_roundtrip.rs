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
    let mut buf = Vec::new();
    io::vtu::write_encoded_to(&mut buf, &m, &fields, &[], io::vtu::VtuEncoding::Ascii).unwrap();
    let text = String::from_utf8(buf).unwrap();
    let cells = 48 + m.n_tris();
    assert!(text.contains(&format!(r#"NumberOfCells="{cells}""#)));
    assert!(text.contains(r#"Name="eta""#) && text.contains(r#"Name="h""#));
    assert!(text.contains(r#"Name="entity""#) && text.contains(r#"Name="physical""#));
    let types = &text[text.find(r#"Name="types""#).unwrap()..];
    let types = &types[types.find('>').unwrap() + 1..types.find("</DataArray>").unwrap()];
    let types: Vec<&str> = types.split_whitespace().collect();
    assert_eq!(types.len(), cells);
    assert_eq!(
        types.iter().filter(|t| **t == "10").count(),
        48,
        "VTK_TETRA per tet"
    );
    assert_eq!(
        types.iter().filter(|t| **t == "5").count(),
        m.n_tris(),
        "VTK_TRIANGLE"
    );
    // The default is raw appended binary, which reads back to the same tets.
    io::vtu::write(&p, &m, &fields).unwrap();
    let raw = std::fs::read(&p).unwrap();
    assert!(raw.windows(13).any(|w| w == b"<AppendedData"));
    assert_eq!(io::read_mesh(&p).unwrap().mesh.n_tets(), 48);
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

/// The cube with named groups: two walls and the rest, and the volume.
fn cube_with_groups() -> cadapt::mesh::Mesh {
    use cadapt::mesh::{PhysicalGroup, PhysicalGroups};
    let mut m = read("models/cube/cube.msh").mesh;
    let g = |dim, tag, name: &str, entities: Vec<i32>| PhysicalGroup {
        dim,
        tag,
        name: name.into(),
        entities,
    };
    m.physical = PhysicalGroups::new([
        g(2, 1, "inlet", vec![1]),
        g(2, 2, "outlet", vec![2]),
        g(2, 3, "walls", vec![3, 4, 5, 6]),
        g(3, 10, "fluid", vec![1]),
    ]);
    m
}

#[test]
fn physical_groups_and_parameters_survive_msh_in_both_encodings() {
    let dir = tempfile::tempdir().unwrap();
    let m = cube_with_groups();
    for enc in [msh::Encoding::Ascii, msh::Encoding::Binary] {
        let p = dir.path().join(format!("g-{enc:?}.msh"));
        msh::write(&p, &m, enc).unwrap();
        let back = io::read_mesh(&p).unwrap().mesh;
        assert_eq!(back.physical, m.physical, "{enc:?}");
        // With groups, only grouped elements are written (Gmsh's default): no segments,
        // every triangle and tet.
        assert_eq!((back.n_segs(), back.n_tris()), (0, m.n_tris()));
        assert_eq!(back.n_tets(), m.n_tets());
        // Parameters come back from the `cadapt:parameters` node data, bit for bit.
        for v in back.verts() {
            let x = back.coord(v);
            let w = m.verts().find(|w| m.coord(*w) == x).unwrap();
            let (a, b) = (m.vert_params(w), back.vert_params(v));
            assert!(
                a.iter()
                    .zip(&b)
                    .all(|(a, b)| a == b || a.is_nan() && b.is_nan()),
                "{a:?} {b:?}"
            );
        }
        let data = io::msh::read_node_data(&p).unwrap();
        assert!(data.is_empty(), "the parameters are not a field: {data:?}");
        // Every element, as Gmsh's Mesh.SaveAll, on request.
        let opts = msh::MshOptions {
            encoding: enc,
            native_parametric: true,
            all_elements: true,
        };
        msh::write(&p, &m, opts).unwrap();
        let text = std::fs::read(&p).unwrap();
        assert!(!text.windows(17).any(|w| w == b"cadapt:parameters"));
        let back = io::read_mesh(&p).unwrap().mesh;
        assert_eq!(
            (back.n_segs(), back.physical.clone()),
            (m.n_segs(), m.physical.clone())
        );
        assert_same_mesh(&m, &back);
    }
}

#[test]
fn medit_references_are_entities_or_physical_groups_in_ascii_and_binary() {
    let dir = tempfile::tempdir().unwrap();
    let m = cube_with_groups();
    for ext in ["mesh", "meshb"] {
        let p = dir.path().join(format!("g.{ext}"));
        for (refs, want_face1, want_region) in [
            (medit::Refs::Auto, 1, 10),
            (medit::Refs::Physical, 1, 10),
            (medit::Refs::Entity, 1, 1),
        ] {
            let opts = io::WriteOptions {
                medit_refs: refs,
                ..Default::default()
            };
            io::write_atomic(&p, |w| io::write_mesh_with(w, &p, &m, &opts, &[])).unwrap();
            let back = io::read_mesh(&p).unwrap().mesh;
            assert_eq!(back.n_tets(), m.n_tets());
            let regions: std::collections::BTreeSet<i32> =
                back.tets().map(|t| back.tet_region(t)).collect();
            assert_eq!(regions, [want_region].into(), "{ext} {refs:?}");
            // Faces 3-6 share the group `walls`, so physical references merge them.
            let faces: std::collections::BTreeSet<i32> =
                back.tris().map(|f| back.tri_face(f)).collect();
            assert!(faces.contains(&want_face1));
            assert_eq!(faces.len(), if refs == medit::Refs::Entity { 6 } else { 3 });
            // The references come back as unnamed groups.
            assert!(back
                .physical
                .all()
                .iter()
                .any(|g| g.dim == 3 && g.tag == want_region));
        }
    }
    // The binary file holds the same mesh as the ASCII one.
    let (a, b) = (dir.path().join("e.mesh"), dir.path().join("e.meshb"));
    medit::write(&a, &read("models/cube/cube.msh").mesh).unwrap();
    io::meshb::write(&b, &read("models/cube/cube.msh").mesh, medit::Refs::Auto).unwrap();
    assert_same_mesh(
        &io::read_mesh(&a).unwrap().mesh,
        &io::read_mesh(&b).unwrap().mesh,
    );
    assert!(std::fs::metadata(&b).unwrap().len() < std::fs::metadata(&a).unwrap().len());
}

#[test]
fn solb_round_trip_as_metric_and_as_fields() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("m.solb");
    let vals = vec![
        [1.0, 0.25, 2.0, 0.0, 0.1, 3.0],
        [4.0, 0.0, 4.0, 0.0, 0.0, 4.0],
    ];
    io::meshb::write_metric_sol(&p, &vals).unwrap();
    assert_eq!(medit::read_sol(&p).unwrap(), medit::Sol::Tensor(vals));
    let mesh = fixtures::kuhn_grid(1);
    let f = vec![
        cadapt::solution::Field::sample("p", 1, &mesh, |x, o| o[0] = x.x + 2.0 * x.z),
        cadapt::solution::Field::sample("v", 3, &mesh, |x, o| o.copy_from_slice(&[x.y, 1.0, 2.0])),
    ];
    let q = dir.path().join("u.solb");
    io::write_atomic(&q, |w| io::fields::write_solb_fields_to(w, &mesh, &f)).unwrap();
    let file = io::MeshFile {
        node_tags: (1..=mesh.n_verts() as u64).collect(),
        mesh,
        node_data: vec![],
    };
    let back = io::fields::read_fields(&q, &q, &file).unwrap();
    assert_eq!(
        (back[0].values.clone(), back[1].values.clone()),
        (f[0].values.clone(), f[1].values.clone())
    );
}
