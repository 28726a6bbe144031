//! End-to-end adaptation on the CAD models: isotropic refinement with snapping converges to
//! the CAD (volume error falling as H²), and the seed's shock case terminates valid and meets
//! the seed's Fig. 32 figures wherever its metric is within the curvature limit.

mod common;

use cadapt::adapt::{adapt, Options, Report};
use cadapt::classify::{classify, ClassifyOptions};
use cadapt::geometry::{GeomEntity, GeometricModel};
use cadapt::geometry_check::check_against_model;
use cadapt::mesh::Mesh;
use cadapt::metric::{parse_preset, MeshMetric};

/// Adapt `models/NAME/MESH.msh` onto `models/NAME/NAME.step` to preset `spec`.
fn run(
    name: &str,
    mesh: &str,
    spec: &str,
    threads: usize,
) -> (Mesh, Report, Box<dyn GeometricModel>) {
    let model = cadapt::model::load_model(&common::cad(name)).unwrap();
    let mut m = common::read(&format!("models/{name}/{mesh}.msh")).mesh;
    classify(&mut m, model.as_ref(), &ClassifyOptions::default()).unwrap();
    let src = parse_preset(spec).unwrap().unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let report = pool.install(|| {
        let mut field = MeshMetric::new(src.as_ref(), &m).unwrap();
        adapt(
            &mut m,
            model.as_ref(),
            &mut field,
            &Options::default(),
            |_| {},
        )
        .unwrap()
    });
    (m, report, model)
}

fn model_size(model: &dyn GeometricModel) -> f64 {
    let b = model.bbox(GeomEntity::region(1)).unwrap();
    ((b[3] - b[0]).powi(2) + (b[4] - b[1]).powi(2) + (b[5] - b[2]).powi(2)).sqrt()
}

#[test]
fn iso_refinement_snaps_onto_the_cad_and_volume_error_falls_as_h_squared() {
    // From meshes coarser than every H, so that each halving refines the boundary.
    println!("model      H      tets     snap fails  max dist/size  volume error");
    for name in ["cube_hole", "sphere", "torus"] {
        let mut errs = Vec::new();
        for h in [0.2, 0.1, 0.05] {
            let coarse = format!("{name}_coarse");
            let (mut m, r, model) = run(name, &coarse, &format!("iso:{h}"), 2);
            assert!(r.converged && r.l_max <= 2f64.sqrt(), "{name} H={h}");
            assert_eq!(r.snap_failures, 0, "{name} H={h}");
            assert_eq!(r.output.as_ref().unwrap().inverted_tets, 0);
            let size = model_size(model.as_ref());
            let c = check_against_model(&mut m, model.as_ref(), 1e-9 * size).unwrap();
            assert!(
                c.passes(),
                "{name} H={h}: {:?}",
                &c.violations[..c.violations.len().min(5)]
            );
            let e = c.volumes[0].relative_error.abs();
            println!(
                "{name:10} {h:<5} {:>8} {:>10} {:>14.2e} {:>13.3e}",
                m.n_tets(),
                r.snap_failures,
                c.max_vertex_distance / size,
                e
            );
            errs.push(e);
        }
        for w in errs.windows(2) {
            let ratio = w[0] / w[1];
            assert!(
                (2.0..=8.0).contains(&ratio),
                "{name}: volume error ratio {ratio:.2} per halving of H (expected about 4)"
            );
        }
    }
}

#[test]
fn shock_on_the_unit_cube_is_valid_on_the_cad_and_meets_the_seeds_figures_within_the_curvature_limit(
) {
    let (mut m, r, model) = run("cube", "cube", "shock:0.6", 2);
    assert!(r.converged, "L'max {}", r.l_max);
    let out = r.output.as_ref().unwrap();
    assert_eq!(out.inverted_tets, 0);
    assert!(out.length.max <= 2f64.sqrt());
    let c = check_against_model(&mut m, model.as_ref(), 1e-9 * 3f64.sqrt()).unwrap();
    assert!(
        c.passes(),
        "{:?}",
        &c.violations[..c.violations.len().min(5)]
    );
    println!(
        "shock:0.6: {} tets, {:.1} % edges in [0.7, 1.5], {:.1} % tets eta' > 0.1, worst {:.2e}, {} iterations",
        out.tets,
        100.0 * out.length.in_07_15,
        100.0 * out.quality.above_01,
        out.quality.min,
        r.iterations.len()
    );
    // No tet is left flatter than the flat threshold, at the front too: refinement's
    // templates make such tets there, and shape correction must be able to replace them.
    let flat = r.options.as_ref().unwrap().flat;
    assert!(out.quality.min >= flat, "worst eta' {}", out.quality.min);

    // The seed's three figures, with the seed's bounds, where the metric is within the
    // curvature limit. Closer to the front no mesh of sized tets with a face on a level
    // sphere is well shaped, and the whole mesh misses them there (printed above).
    let f = common::shock_figures_within_curvature_limit(&m, 0.6);
    common::assert_seed_figures(&f, out.tets, "shock:0.6");
}

#[test]
fn the_result_does_not_depend_on_the_thread_count() {
    // The seed's 4.1: tens of thousands of collapses and swaps, in parallel rounds.
    let (a, ra, _) = run("cube", "cube", "shock:0.6", 1);
    let (b, rb, _) = run("cube", "cube", "shock:0.6", 2);
    let ops = &rb.operations;
    let swaps = ops.shape.edge_swaps
        + ops.shape.boundary_swaps
        + ops.shape.face_swaps
        + rb.optimization.swaps;
    assert!(
        ops.edge_collapses + swaps >= 10_000,
        "{} collapses, {swaps} swaps",
        ops.edge_collapses
    );
    // With two threads the rounds were judged on the pool: coarsening, shape correction and
    // optimization each had rounds big enough to share.
    for (what, n) in [
        ("first coarsening", rb.initial_coarsening.parallel_rounds),
        ("loop coarsening", rb.loop_coarsening.parallel_rounds),
        ("shape correction", ops.shape.parallel_rounds),
        ("optimization", rb.optimization.parallel_rounds),
    ] {
        assert!(n > 0, "{what}: no parallel round");
    }
    let counts = |r: &Report| {
        (
            serde_json::to_value(&r.operations).unwrap(),
            serde_json::to_value(&r.optimization).unwrap(),
            serde_json::to_value(&r.loop_coarsening).unwrap(),
            r.iterations.len(),
        )
    };
    assert_eq!(counts(&ra), counts(&rb));
    assert_eq!(a.n_verts(), b.n_verts());
    for v in a.verts() {
        assert_eq!(a.coord(v).to_array(), b.coord(v).to_array());
        assert_eq!(a.vert_class(v), b.vert_class(v));
        // Bit for bit: interior vertices have NaN parameters.
        let bits = |m: &Mesh| m.vert_params(v).map(f64::to_bits);
        assert_eq!(bits(&a), bits(&b));
    }
    let ta: Vec<_> = a.tets().map(|t| a.tet(t)).collect();
    let tb: Vec<_> = b.tets().map(|t| b.tet(t)).collect();
    assert_eq!(ta, tb);
    let fa: Vec<_> = a.tris().map(|f| (a.tri(f), a.tri_face(f))).collect();
    let fb: Vec<_> = b.tris().map(|f| (b.tri(f), b.tri_face(f))).collect();
    assert_eq!(fa, fb);
}

#[test]
fn non_manifold_models_refine_on_both_sides_of_shared_and_embedded_faces() {
    for name in ["two_boxes", "baffle"] {
        let (mut m, r, model) = run(name, name, "iso:0.08", 2);
        assert!(r.converged && r.snap_failures == 0, "{name}");
        let c = check_against_model(&mut m, model.as_ref(), 1e-9).unwrap();
        assert!(
            c.passes(),
            "{name}: {:?}",
            &c.violations[..c.violations.len().min(5)]
        );
        for v in &c.volumes {
            assert!(
                v.relative_error.abs() < 1e-12,
                "{name}: planar faces keep the volume"
            );
        }
        // Every model face, the shared or embedded one included, was refined along.
        let mut per_face = std::collections::BTreeMap::new();
        for f in m.tris() {
            *per_face.entry(m.tri_face(f)).or_insert(0usize) += 1;
        }
        assert_eq!(per_face.len(), model.entities(2).len(), "{name}");
        assert!(per_face.values().all(|n| *n > 20), "{name}: {per_face:?}");
    }
}

/// The seed's 4.1 made planar (footnote 3: eq. 18 with r → z), one adapt with the default
/// options. The optimization stage must raise the share of tets at η' ≥ 0.7 by 8 points or
/// more (measured: 15.6 % → 25.3 %, with 22.6 % before its smoothing climbed the star's
/// Σ log η'), keep the worst η' at 0.1 or more and 90 % of the edges in the band. The seed's
/// own figures for planar anisotropy (60 % of tets above 0.7, the peak in [0.8, 0.9]) are not
/// met yet: the peak is in [0.5, 0.6].
#[test]
fn the_planar_shock_is_optimized_towards_the_seeds_planar_quality() {
    let (m, r, _) = run("cube", "cube", "plane:0.6", 2);
    assert!(r.converged, "L'max {}", r.l_max);
    let out = r.output.as_ref().unwrap();
    assert_eq!(out.inverted_tets, 0);
    let o = &r.optimization;
    println!(
        "plane:0.6: {} tets, {:.1} % of edges in the band, worst eta' {:.3}, eta' >= 0.7: {:.1} % -> {:.1} %",
        out.tets,
        100.0 * out.length.in_band,
        out.quality.min,
        100.0 * o.above_target_before,
        100.0 * o.above_target_after
    );
    assert!(o.passes >= 1 && o.smoothed > 0 && o.swaps > 0, "{o:?}");
    assert!(
        o.above_target_after >= 0.24 && o.above_target_after - o.above_target_before >= 0.08,
        "{o:?}"
    );
    assert!(out.quality.min >= 0.1, "worst eta' {}", out.quality.min);
    assert!(out.length.in_band >= 0.9, "{}", out.length.in_band);
    // The report's histogram after optimization is the output's.
    let after = o.quality_after.as_ref().unwrap();
    assert_eq!(after.counts.iter().sum::<usize>(), m.n_tets());
}
