//! A cadquery part meshed by Gmsh at its defaults (`models/cq_part`: a 40 × 30 × 10 box with a
//! Ø12 hole, R4 fillets and four Ø3 counterbored holes), adapted to a wall metric within the
//! curvature limit with the default options (issue 20): the run converges (exit 0), places
//! every new boundary vertex on the CAD, and `cadapt check` passes on the output.
//!
//! Before the refinement left alone an edge whose new vertex snapping had to remove, the run
//! stopped after 0.8 s at L'max 13.6: one chord across a Ø3 hole was split, its mid-point
//! could not be placed on the cylinder and was removed, and the same chord was marked again
//! in every iteration.

mod common;

use std::path::Path;

/// Adapt the part to `metric` with `extra` options; asserts exit 0, a converged run with
/// every new boundary vertex on the CAD and `cadapt check` passing on the output (held to
/// the chordal bound `auto` unless `extra` sets one); returns the report.
fn adapt_converged_and_checked(metric: &str, extra: &[&str]) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.msh");
    let report = dir.path().join("report.json");
    let out_s = out.to_str().unwrap();
    let model = common::repo_arg("models/cq_part/part.step");
    let mesh = common::repo_arg("models/cq_part/part.msh");
    let mut args = vec![
        "adapt", "--model", &model, "--mesh", &mesh, "--metric", metric,
    ];
    args.extend_from_slice(extra);
    args.extend(["-o", out_s, "--report", report.to_str().unwrap()]);
    let o = common::cadapt(&args);
    assert!(o.status.success(), "{}", common::text(&o));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["stop"], "converged", "{}", r["stop"]);
    assert_eq!(r["snap_failures"], 0);
    assert_eq!(r["output_violation_count"], 0, "{}", r["output_violations"]);
    // Under adapt's default chordal bound (`auto`) the output meets it.
    let hausd = if extra.contains(&"--hausd") {
        "none"
    } else {
        "auto"
    };
    let c = common::cadapt(&[
        "check", "--model", &model, "--mesh", out_s, "--hausd", hausd,
    ]);
    assert!(c.status.success(), "{}", common::text(&c));
    assert!(Path::new(out_s).exists());
    r
}

#[test]
fn the_cadquery_part_at_gmsh_defaults_converges_on_the_cad() {
    let r = adapt_converged_and_checked("wall:0.05,1,0.5", &[]);
    assert!(r["stuck_edges"].as_array().unwrap().is_empty());
    let l_max = r["l_max"].as_f64().unwrap();
    assert!(l_max <= 2f64.sqrt(), "{l_max}");
    // Sized: most edges in the band (88.5 % measured).
    let band = r["output"]["length"]["in_band"].as_f64().unwrap();
    assert!(band > 0.8, "{band}");
}

/// Under `wall:0.1,0.5,0.5` (h_n 0.1 at every curved wall, within the curvature limit of the
/// Ø3 holes) the default run used to stall: splits of chords across a Ø3 hole were undone,
/// their mid-points blocked by flat tets with every vertex on the hole's wall (measured at
/// 95cc2f2: `L'_max` 5.2, 4 snap failures; 22.6 and 23 before the snapping repair worked on
/// the wall's own tets, 8079a6b). The repair refused every change there, because the mesh
/// near the unsnapped vertex already had a vertex inside a tet not its own; it now refuses
/// only a change that adds to that, and the run converges with the defaults (1,053,771
/// tets; `--chords-first` was needed before). Under the default chordal bound since it is
/// `auto`: 1,114,166 tets, `check --hausd auto` passing (1,054,149 tets without the bound,
/// whose output cuts 3.16 × it).
#[test]
fn the_cadquery_part_converges_with_the_defaults_under_a_fine_wall_metric() {
    let r = adapt_converged_and_checked("wall:0.1,0.5,0.5", &[]);
    assert!(r["stuck_edges"].as_array().unwrap().is_empty());
    let band = r["output"]["length"]["in_band"].as_f64().unwrap();
    assert!(band > 0.9, "{band}");
}
