//! Classification of every committed model's Gmsh mesh onto its CAD through OCCT, from
//! scratch, compared with Gmsh's own entity tags (equal to OCCT's indices for an imported
//! STEP or BREP).

mod common;

use cadapt::classify::{classify, ClassifyOptions};
use cadapt::model::load_model;

const MODELS: [&str; 7] = [
    "cube",
    "cube_hole",
    "sphere",
    "torus",
    "bracket",
    "two_boxes",
    "baffle",
];

#[test]
fn classification_agrees_with_gmsh_on_every_entity_of_every_model() {
    for name in MODELS {
        let model = load_model(&common::cad(name)).unwrap();
        let mut m = common::read(&format!("models/{name}/{name}.msh")).mesh;
        let (nt, nf, ns) = (m.n_tets(), m.n_tris(), m.n_segs());
        let r = classify(&mut m, model.as_ref(), &ClassifyOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let a = r.agreement.unwrap();
        assert!(a.is_total(), "{name}: {a:?}");
        assert_eq!((m.n_tets(), m.n_tris(), m.n_segs()), (nt, nf, ns), "{name}");
        let v = m.check();
        assert!(v.is_empty(), "{name}: {:?}", &v[..v.len().min(5)]);
    }
}

#[test]
fn an_unclassified_mesh_gets_the_same_classification() {
    for name in ["cube_hole", "two_boxes", "baffle", "sphere"] {
        let model = load_model(&common::cad(name)).unwrap();
        let gmsh = common::read(&format!("models/{name}/{name}.msh")).mesh;
        let mut bare = gmsh.clone();
        bare.clear_classification();
        classify(&mut bare, model.as_ref(), &ClassifyOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        common::assert_same_mesh_within(&gmsh, &bare, 0.0, 1e-9);
    }
}

#[test]
fn a_bare_vtu_is_read_and_classified_from_scratch() {
    let dir = tempfile::tempdir().unwrap();
    let gmsh = common::read("models/cube_hole/cube_hole.msh").mesh;
    let p = dir.path().join("bare.vtu");
    cadapt::io::vtu::write(&p, &gmsh, &Default::default()).unwrap();
    let mut bare = cadapt::io::read_mesh(&p).unwrap().mesh;
    assert!(!bare.is_classified());
    let model = load_model(&common::cad("cube_hole")).unwrap();
    classify(&mut bare, model.as_ref(), &ClassifyOptions::default()).unwrap();
    common::assert_same_mesh_within(&gmsh, &bare, 0.0, 1e-9);
}
