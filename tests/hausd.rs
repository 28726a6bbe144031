//! `adapt --hausd D` (issue 22 item 3): the chordal bound keeps every boundary triangle of a
//! curved model within D of its face, and the deviation follows D. Measured by `check`,
//! which samples each boundary triangle's centroid and edge mid-points against the face.

mod common;

use common::{cadapt, repo_arg, text};

/// Adapt the sphere (radius 0.5) to `iso:0.3`, with `--hausd` when given (else the default,
/// `auto`); the check report.
fn adapt_and_check(dir: &std::path::Path, hausd: Option<&str>) -> serde_json::Value {
    let tag = hausd.unwrap_or("default");
    let out = dir.join(format!("sphere-{tag}.msh"));
    let json = dir.join(format!("check-{tag}.json"));
    let model = repo_arg("models/sphere/sphere.step");
    let mut args = vec![
        "adapt",
        "--model",
        &model,
        "--mesh",
        "",
        "--metric",
        "iso:0.3",
        "-o",
        out.to_str().unwrap(),
    ];
    let mesh = repo_arg("models/sphere/sphere.msh");
    args[4] = &mesh;
    if let Some(d) = hausd {
        args.extend(["--hausd", d]);
    }
    let o = cadapt(&args);
    assert!(o.status.success(), "{tag}: {}", text(&o));
    match hausd {
        Some("none") => assert!(!text(&o).contains("chordal bound"), "{}", text(&o)),
        Some(d) => assert!(
            text(&o).contains(&format!("chordal bound --hausd {d}:")),
            "{}",
            text(&o)
        ),
        None => assert!(
            text(&o).contains("chordal bound --hausd auto: 0.5 % of the local radius"),
            "{}",
            text(&o)
        ),
    }
    let o = cadapt(&[
        "check",
        "--model",
        &model,
        "--mesh",
        out.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{tag}: {}", text(&o));
    serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap()
}

#[test]
fn the_chordal_deviation_stays_below_hausd_and_halves_with_it() {
    let dir = tempfile::tempdir().unwrap();
    let chord = |r: &serde_json::Value| r["max_chord_error"].as_f64().unwrap();
    let volume_error =
        |r: &serde_json::Value| r["volumes"][0]["relative_error"].as_f64().unwrap().abs();
    let free = adapt_and_check(dir.path(), Some("none"));
    let d = 0.004;
    let coarse = adapt_and_check(dir.path(), Some("0.004"));
    let fine = adapt_and_check(dir.path(), Some("0.002"));
    // Without the bound, iso:0.3 on a sphere of radius 0.5 cuts chords far deeper than D.
    assert!(chord(&free) > 2.0 * d, "{}", chord(&free));
    assert!(chord(&coarse) < d, "{} against {d}", chord(&coarse));
    assert!(
        chord(&fine) < d / 2.0,
        "{} against {}",
        chord(&fine),
        d / 2.0
    );
    let ratio = chord(&fine) / chord(&coarse);
    assert!(
        (0.35..=0.65).contains(&ratio),
        "halving D: deviation ratio {ratio}"
    );
    // The volume follows: the chords cut off less of the ball.
    assert!(
        volume_error(&fine) < volume_error(&coarse) && volume_error(&coarse) < volume_error(&free),
        "{} {} {}",
        volume_error(&free),
        volume_error(&coarse),
        volume_error(&fine)
    );
    // check holds a mesh to a chordal bound: the coarse input fails one the adapted mesh
    // meets, naming the chord.
    let sphere = repo_arg("models/sphere/sphere.step");
    let input = repo_arg("models/sphere/sphere.msh");
    let adapted = dir.path().join("sphere-0.002.msh");
    for (mesh, pass) in [(input.as_str(), false), (adapted.to_str().unwrap(), true)] {
        let o = cadapt(&[
            "check", "--model", &sphere, "--mesh", mesh, "--hausd", "0.002",
        ]);
        let t = text(&o);
        assert_eq!(o.status.success(), pass, "{mesh}: {t}");
        assert!(t.contains("chordal bound 0.002 model units"), "{t}");
        if !pass {
            assert!(
                t.contains("times the chordal bound 0.002 model units allows there"),
                "{t}"
            );
        }
    }
    // The default is `auto`: the default run meets the relative bound that `check --hausd
    // auto` holds it to, which the unbounded run does not.
    let default = adapt_and_check(dir.path(), None);
    assert!(chord(&default) < chord(&free), "{}", chord(&default));
    for (tag, pass) in [("default", true), ("none", false)] {
        let mesh = dir.path().join(format!("sphere-{tag}.msh"));
        let o = cadapt(&[
            "check",
            "--model",
            &sphere,
            "--mesh",
            mesh.to_str().unwrap(),
            "--hausd",
            "auto",
        ]);
        assert_eq!(o.status.success(), pass, "{tag}: {}", text(&o));
    }
    // A bound that is not a positive length is a usage error.
    let o = cadapt(&[
        "adapt",
        "--model",
        &repo_arg("models/sphere/sphere.step"),
        "--mesh",
        &repo_arg("models/sphere/sphere.msh"),
        "--metric",
        "iso:0.3",
        "-o",
        dir.path().join("x.msh").to_str().unwrap(),
        "--hausd",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("--hausd 0 must be a positive"),
        "{}",
        text(&o)
    );
}
