//! Real-world CAD (issue 9): six public STEP files written by other CAD systems
//! (`models/realcad/README.md`), each classified against Gmsh's own tags, checked, and
//! adapted, with boundary vertices measured against the trimmed CAD by a route independent
//! of the projection under test (`OccModel::reference_distance`).

mod common;

use cadapt::classify::{classify, ClassifyOptions};
use cadapt::geometry::occt::OccModel;
use cadapt::mesh::{Mesh, Violation};

/// The models with their committed meshes (names of `models/realcad/manifest.json`).
const MODELS: [&str; 6] = ["pump", "zylkopf", "as1", "angled", "part", "periodic_u_cst"];

fn manifest() -> serde_json::Value {
    serde_json::from_str(
        &std::fs::read_to_string(common::repo("models/realcad/manifest.json")).unwrap(),
    )
    .unwrap()
}

/// The model and Gmsh's mesh of `name`, unclassified by us (Gmsh's tags).
fn load(name: &str) -> (OccModel, Mesh, serde_json::Value) {
    let man = manifest();
    let entry = man[name].clone();
    let step = common::repo(&format!(
        "models/realcad/{}",
        entry["step"].as_str().unwrap()
    ));
    let model = OccModel::load(&step).unwrap_or_else(|e| panic!("{name}: {e}"));
    let mesh = common::read(&format!(
        "models/realcad/{}",
        entry["mesh"].as_str().unwrap()
    ))
    .mesh;
    (model, mesh, entry)
}

/// Classify from scratch and require every vertex, triangle, segment and tet to agree with
/// Gmsh's tags.
fn classify_as_gmsh(name: &str, model: &OccModel, m: &mut Mesh) {
    let (nt, nf, ns) = (m.n_tets(), m.n_tris(), m.n_segs());
    let r =
        classify(m, model, &ClassifyOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
    let a = r.agreement.unwrap();
    println!("{name}: {a:?}");
    assert!(a.is_total(), "{name}: {a:?}");
    assert_eq!((m.n_tets(), m.n_tris(), m.n_segs()), (nt, nf, ns), "{name}");
}

#[test]
fn classification_agrees_with_gmsh_on_every_model() {
    for name in MODELS {
        let (model, mut m, _) = load(name);
        classify_as_gmsh(name, &model, &mut m);
        let v = m.check();
        assert!(v.is_empty(), "{name}: {:?}", &v[..v.len().min(5)]);
    }
}

#[test]
fn the_pump_at_gmsh_defaults_classifies_with_chords_across_split_holes() {
    // Gmsh's default mesh spans each half of the pump's small split holes by one chord, the
    // diameter, which both halves' triangles share. No model edge holds it: classification
    // puts no segment there, as Gmsh does. Mesh::check still asks for one (an edge on two
    // model faces), which is all it finds.
    let (model, mut m, _) = load("pump_default");
    classify_as_gmsh("pump_default", &model, &mut m);
    let v = m.check();
    assert!(!v.is_empty());
    assert!(
        v.iter()
            .all(|x| matches!(x, Violation::CurveEdgeWithoutSegment { .. })),
        "{:?}",
        &v[..v.len().min(5)]
    );
}
