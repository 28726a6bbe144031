//! Snapping under a strongly anisotropic metric aligned to a curved wall (issue 8): on each
//! curved model, `wall:HN,HT,W` with HN/HT between 1/40 and 1/100, adaptation must place
//! every new boundary vertex on the CAD (0 snap failures) and leave every boundary vertex
//! within 1e-9 × model size of its trimmed entity, measured by OCCT's
//! `BRepExtrema_DistShapeShape` (`OccModel::reference_distance`), not by the projection
//! snapping uses.
//!
//! Under a wall metric whose tangential size is at most `sqrt(2 R HN)` (R: the wall's smallest
//! radius of curvature) the adapted mesh must also be well shaped: at least 99 % of its tets
//! with η' > 0.1. Above that size, a chord of two wall vertices one tangential size apart
//! leaves the tangent plane by more than one normal size, so a tet with a face on the wall
//! cannot be both sized and well shaped in one vertex's metric (Remark 3); the 1:40 to
//! 1:100 cases are past it and are held to snapping only (see ARCHITECTURE.md, "the
//! curvature limit").

mod common;

use cadapt::adapt::{adapt, Options};
use cadapt::classify::{classify, ClassifyOptions};
use cadapt::geometry::occt::OccModel;
use cadapt::geometry::GeometricModel;
use cadapt::geometry_check::check_against_model;
use cadapt::metric::{MeshMetric, WallMetric};
use rayon::prelude::*;

/// Bounding-box diagonal of the model's regions, model units.
fn size(model: &OccModel) -> f64 {
    let mut lo = glam::DVec3::INFINITY;
    let mut hi = glam::DVec3::NEG_INFINITY;
    for r in model.entities(3) {
        let b = model.bbox(r).unwrap();
        lo = lo.min(glam::DVec3::new(b[0], b[1], b[2]));
        hi = hi.max(glam::DVec3::new(b[3], b[4], b[5]));
    }
    (hi - lo).length()
}

/// Adapt model `name` to `wall:hn,ht,w` and check snapping's result; returns what failed
/// and the fraction of tets with η' > 0.1.
fn run(name: &str, hn: f64, ht: f64, w: f64) -> (Vec<String>, f64) {
    let model = OccModel::load(&common::cad(name)).unwrap();
    let mut m = common::read(&format!("models/{name}/{name}.msh")).mesh;
    classify(&mut m, &model, &ClassifyOptions::default()).unwrap();
    let wall = WallMetric::new(&model, hn, ht, w).unwrap();
    let mut field = MeshMetric::new(&wall, &m).unwrap();
    let r = adapt(&mut m, &model, &mut field, &Options::default(), |_| {}).unwrap();
    let out = r.output.as_ref().unwrap();
    let size = size(&model);
    let on_model: Vec<_> = m
        .verts()
        .filter_map(|v| m.vert_class(v).filter(|e| e.dim <= 2).map(|e| (v, e)))
        .collect();
    let max_distance = on_model
        .par_iter()
        .map(|(v, e)| model.reference_distance(*e, m.coord(*v)).unwrap())
        .reduce(|| 0.0, f64::max);
    let c = check_against_model(&mut m, &model, 1e-9 * size).unwrap();
    let repairs = r.iterations.iter().fold(Default::default(), |mut a, it| {
        cadapt::snap::repair::RepairCounts::merge(&mut a, &it.snap.repairs);
        a
    });
    println!(
        "{name:9} wall:{hn},{ht},{w}  {:>6} tets  L'max {:.3}  snap failures {}  {} boundary \
         vertices, max distance {:.1e} × size  η'>0.1 {:.1} %  repairs {repairs:?}",
        out.tets,
        r.l_max,
        r.snap_failures,
        on_model.len(),
        max_distance / size,
        100.0 * out.quality.above_01,
    );
    let mut failed = Vec::new();
    let mut expect = |ok: bool, what: String| {
        if !ok {
            failed.push(format!("{name}: {what}"));
        }
    };
    expect(r.converged, format!("not converged, L'max {}", r.l_max));
    expect(
        r.snap_failures == 0,
        format!("{} snap failures", r.snap_failures),
    );
    expect(
        max_distance <= 1e-9 * size,
        format!(
            "a boundary vertex {:.2e} × size off the CAD",
            max_distance / size
        ),
    );
    expect(
        out.inverted_tets == 0,
        format!("{} inverted", out.inverted_tets),
    );
    expect(
        c.passes(),
        format!("{:?}", &c.violations[..c.violations.len().min(3)]),
    );
    (failed, out.quality.above_01)
}

#[test]
fn curved_walls_under_a_wall_aligned_metric_snap_every_vertex_onto_the_cad() {
    let mut failed = Vec::new();
    // cube_hole: the cylinder of radius 0.25, normal size 1e-3 (1:100), issue 8's case
    // that left 18 boundary vertices off the CAD.
    failed.extend(run("cube_hole", 0.001, 0.1, 0.05).0);
    // sphere of radius 0.5 (1:50), torus of radii 1 and 0.3 (1:50), bracket's fillet,
    // rounds and holes (1:40).
    failed.extend(run("sphere", 0.002, 0.1, 0.05).0);
    failed.extend(run("torus", 0.004, 0.2, 0.1).0);
    failed.extend(run("bracket", 0.005, 0.2, 0.1).0);
    assert!(failed.is_empty(), "{failed:#?}");
}

#[test]
fn curved_walls_under_a_realizable_wall_metric_give_99_percent_well_shaped_tets() {
    let mut failed = Vec::new();
    // (model, HN, HT, W, the wall's smallest radius of curvature R): HT ≤ sqrt(2 R HN) in
    // each, at anisotropy 1:3 to 1:7. The bracket's smallest rounds have radius 0.15
    // (models/regenerate.py).
    for (name, hn, ht, w, r) in [
        ("cube_hole", 0.015, 0.08, 0.05, 0.25),
        ("sphere", 0.01, 0.07, 0.1, 0.5),
        ("torus", 0.02, 0.1, 0.1, 0.3),
        ("bracket", 0.03, 0.09, 0.1, 0.15),
    ] {
        assert!(
            ht <= (2.0_f64 * r * hn).sqrt(),
            "{name}: past the curvature limit"
        );
        let (f, good) = run(name, hn, ht, w);
        failed.extend(f);
        if good < 0.99 {
            failed.push(format!(
                "{name}: {:.2} % of tets with η' > 0.1",
                100.0 * good
            ));
        }
    }
    assert!(failed.is_empty(), "{failed:#?}");
}
