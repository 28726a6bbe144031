//! The chord feedback (issue 22 item 3): after the loop the driver measures every boundary
//! triangle against the chordal bound, as `check` does, and asks finer sizes around those
//! past it. Shown here on its own: `cube_hole`'s hole (radius 0.25) under `iso:0.2`, a size
//! whose chords sag about 20 times a bound of 0.002, with a source that knows nothing of the
//! bound (no `Chordal` size field), so that whatever brings the chords within it is the
//! feedback.

mod common;

use cadapt::adapt::{adapt, Options, Report};
use cadapt::classify::{classify, ClassifyOptions};
use cadapt::geometry_check::{check_against_model, ModelCheckReport};
use cadapt::metric::{ChordalBound, Isotropic, MeshMetric};

/// Adapt `cube_hole_coarse` to `iso:0.2` with the driver holding the boundary to `chordal`;
/// the report, and the check of the output held to a bound of 0.002.
fn run(chordal: ChordalBound) -> (Report, ModelCheckReport, usize) {
    let model = cadapt::model::load_model(&common::cad("cube_hole")).unwrap();
    let mut m = common::read("models/cube_hole/cube_hole_coarse.msh").mesh;
    classify(&mut m, model.as_ref(), &ClassifyOptions::default()).unwrap();
    let src = Isotropic::new(0.2).unwrap();
    let mut field = MeshMetric::new(&src, &m).unwrap();
    let opts = Options {
        chordal,
        ..Default::default()
    };
    let r = adapt(&mut m, model.as_ref(), &mut field, &opts, |_| {}).unwrap();
    let size = cadapt::model::model_size(model.as_ref()).unwrap();
    let mut c = check_against_model(&mut m, model.as_ref(), 1e-9 * size).unwrap();
    c.hold_to_chordal_bound(ChordalBound::Absolute(0.002));
    (r, c, m.n_tets())
}

#[test]
fn the_feedback_alone_brings_every_boundary_triangle_within_the_bound() {
    let (plain, without, tets_without) = run(ChordalBound::Off);
    let over = without.max_chord_over_hausd.unwrap();
    assert!(
        over > 5.0,
        "without the feedback the hole's chords pass: {over}"
    );
    assert!(plain.chord_feedback.over_bound.is_empty());

    let (r, with, tets_with) = run(ChordalBound::Absolute(0.002));
    println!(
        "feedback: {:?}; tets {tets_without} -> {tets_with}; {over:.2} -> {:.3} × the bound",
        r.chord_feedback,
        with.max_chord_over_hausd.unwrap()
    );
    assert!(r.converged && r.snap_failures == 0, "{:?}", r.stop);
    let fb = &r.chord_feedback;
    assert!(fb.rounds >= 1 && fb.vertices_refined > 0, "{fb:?}");
    assert_eq!(fb.over_bound.last(), Some(&0), "{fb:?}");
    assert_eq!(fb.over_bound.len(), fb.rounds + 1, "{fb:?}");
    assert!(
        with.passes(),
        "{:?}",
        &with.violations[..with.violations.len().min(3)]
    );
    assert!(with.max_chord_over_hausd.unwrap() <= 1.0);
    assert!(tets_with > tets_without);
}
