//! Coarsening end to end (seed §3.2, Fig. 6 lines 1-2 and 13): a fine mesh of a curved CAD
//! model re-adapted to a coarse metric, and the seed's shock re-adaptation (§4.1).

mod common;

use cadapt::adapt::{adapt, Options, Report, Stop};
use cadapt::classify::{classify, ClassifyOptions};
use cadapt::geometry::{GeomEntity, GeometricModel};
use cadapt::geometry_check::check_against_model;
use cadapt::mesh::Mesh;
use cadapt::metric::{parse_preset, MeshMetric};

fn adapt_to(m: &mut Mesh, model: &dyn GeometricModel, spec: &str, opts: &Options) -> Report {
    let src = parse_preset(spec).unwrap().unwrap();
    let mut field = MeshMetric::new(src.as_ref(), m).unwrap();
    adapt(m, model, &mut field, opts, |_| {}).unwrap()
}

fn load(name: &str, mesh: &str) -> (Mesh, Box<dyn GeometricModel>) {
    let model = cadapt::model::load_model(&common::cad(name)).unwrap();
    let mut m = common::read(&format!("models/{name}/{mesh}.msh")).mesh;
    classify(&mut m, model.as_ref(), &ClassifyOptions::default()).unwrap();
    (m, model)
}

fn diagonal(model: &dyn GeometricModel) -> f64 {
    let b = model.bbox(GeomEntity::region(1)).unwrap();
    ((b[3] - b[0]).powi(2) + (b[4] - b[1]).powi(2) + (b[5] - b[2]).powi(2)).sqrt()
}

#[test]
fn a_fine_mesh_of_the_cube_with_a_hole_comes_back_coarse_and_on_the_cad() {
    let (mut m, model) = load("cube_hole", "cube_hole");
    let opts = Options::default();
    let fine = adapt_to(&mut m, model.as_ref(), "iso:0.04", &opts);
    assert!(fine.converged);
    let fine_tets = m.n_tets();
    assert!(fine_tets >= 100_000, "the fine mesh has {fine_tets} tets");
    let r = adapt_to(&mut m, model.as_ref(), "iso:0.2", &opts);
    assert_eq!(r.stop, Stop::Converged);
    let out = r.output.as_ref().unwrap();
    println!(
        "cube_hole iso:0.04 -> iso:0.2: {fine_tets} -> {} tets ({:.0}x), {:.1} % of edges in [1/sqrt2, sqrt2], {:.2} % eta' > 0.1, {} collapses evaluated",
        out.tets,
        fine_tets as f64 / out.tets as f64,
        100.0 * out.length.in_band,
        100.0 * out.quality.above_01,
        r.operations.collapses_evaluated
    );
    assert!(
        out.tets * 40 <= fine_tets,
        "{} tets left of {fine_tets}",
        out.tets
    );
    assert!(
        out.length.in_band >= 0.90,
        "{:.3} of edges in the band",
        out.length.in_band
    );
    assert_eq!(out.inverted_tets, 0);
    assert_eq!(r.snap_failures, 0);
    let size = diagonal(model.as_ref());
    let c = check_against_model(&mut m, model.as_ref(), 1e-9 * size).unwrap();
    assert!(
        c.passes(),
        "{:?}",
        &c.violations[..c.violations.len().min(5)]
    );
    assert!(
        c.max_vertex_distance <= 1e-9 * size,
        "{}",
        c.max_vertex_distance
    );
}

#[test]
fn the_shock_re_adaptation_collapses_behind_the_front_and_refines_ahead_of_it() {
    let (mut m, model) = load("cube", "cube");
    let opts = Options::default();
    let first = adapt_to(&mut m, model.as_ref(), "shock:0.6", &opts);
    assert!(first.converged);
    let tets_06 = m.n_tets();
    // Where the mesh is fine (|r - 0.6| small) before and after.
    let near = |m: &Mesh, r0: f64| {
        m.verts()
            .filter(|v| (m.coord(*v).length() - r0).abs() < 0.01)
            .count()
    };
    let (at_06, at_062) = (near(&m, 0.6), near(&m, 0.62));
    let r = adapt_to(&mut m, model.as_ref(), "shock:0.62", &opts);
    assert_eq!(r.stop, Stop::Converged);
    println!(
        "shock 0.6 -> 0.62: {tets_06} -> {} after the first coarsening -> {} tets (seed: 40,250 -> 19,563 -> 36,839); vertices within 0.01 of r = 0.6: {at_06} -> {}, of r = 0.62: {at_062} -> {}",
        r.tets_after_initial_coarsening,
        m.n_tets(),
        near(&m, 0.6),
        near(&m, 0.62)
    );
    assert!(r.initial_coarsening.collapses > 0);
    assert!(r.tets_after_initial_coarsening < tets_06);
    assert!(r.operations.edge_splits > 0);
    // The front moved: the old one lost vertices, the new one gained them.
    assert!(near(&m, 0.6) < at_06);
    assert!(near(&m, 0.62) > at_062);
    assert_eq!(r.output.as_ref().unwrap().inverted_tets, 0);
    // The same quality as the first adaptation's where the metric allows it (the seed:
    // "the mesh is updated to align to the new mesh metric field").
    let f = common::shock_figures_within_curvature_limit(&m, 0.62);
    common::assert_seed_figures(&f, m.n_tets(), "shock:0.6 -> 0.62");
    let c = check_against_model(&mut m, model.as_ref(), 1e-9 * 3f64.sqrt()).unwrap();
    assert!(
        c.passes(),
        "{:?}",
        &c.violations[..c.violations.len().min(5)]
    );
}

#[test]
fn alpha_one_marks_the_longest_edges_and_converges() {
    let (mut m, model) = load("cube", "cube");
    let opts = Options::new(None, None, Some(1.0)).unwrap();
    let r = adapt_to(&mut m, model.as_ref(), "iso:0.3", &opts);
    assert_eq!(r.stop, Stop::Converged);
    assert!(r.iterations.iter().all(|it| it.splits > 0));
}
