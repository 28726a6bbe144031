//! The OCCT backend on the committed CAD models: counts, exact closest points against
//! analytic answers, trims, seams, per-side normals, failures as errors, thread safety.

use cadapt_geometry::occt::OccModel;
use cadapt_geometry::{GeomEntity, GeomError, GeometricModel};
use glam::DVec3;
use std::path::{Path, PathBuf};

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models")
}

fn manifest() -> serde_json::Value {
    let text = std::fs::read_to_string(models().join("manifest.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn load(rel: &str) -> OccModel {
    OccModel::load(&models().join(rel)).unwrap_or_else(|e| panic!("{e}"))
}

/// Deterministic pseudo-random points in a box (a small LCG; no dependency needed).
fn points(n: usize, lo: DVec3, hi: DVec3, seed: u64) -> Vec<DVec3> {
    let mut s = seed;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| lo + (hi - lo) * DVec3::new(next(), next(), next()))
        .collect()
}

#[test]
fn every_model_loads_with_its_manifest_counts_and_volumes() {
    let man = manifest();
    for (name, entry) in man.as_object().unwrap() {
        // The STEP keeps the topology unless the manifest says it does not (an embedded face
        // does not survive a round trip through STEP; the BREP is the model then).
        let keys: &[&str] = if entry["step_keeps_topology"].as_bool().unwrap() {
            &["cad", "step"]
        } else {
            &["cad"]
        };
        for key in keys {
            let m = load(entry[*key].as_str().unwrap());
            let c = &entry["counts"];
            let got: Vec<usize> = (0..4).map(|d| m.entities(d).len()).collect();
            let want: Vec<usize> = ["vertices", "edges", "faces", "solids"]
                .iter()
                .map(|k| c[k].as_u64().unwrap() as usize)
                .collect();
            assert_eq!(got, want, "{name} ({key})");
            for (i, v) in entry["solid_volumes"]
                .as_array()
                .unwrap()
                .iter()
                .enumerate()
            {
                let vol = m.volume(GeomEntity::region(i as i32 + 1)).unwrap();
                let want = v.as_f64().unwrap();
                assert!(
                    (vol - want).abs() < 1e-9 * want,
                    "{name}: volume {vol} vs {want}"
                );
            }
        }
    }
}

#[test]
fn closest_points_on_cylinder_sphere_and_torus_match_the_analytic_answer() {
    // Cylinder: the hole of cube_hole, radius 0.25 around the z axis through (0.5, 0.5).
    let m = load("cube_hole/cube_hole.step");
    let cyl = m
        .entities(2)
        .into_iter()
        .find(|f| m.period(*f).unwrap()[0].is_some())
        .expect("the cylindrical face");
    let c = DVec3::new(0.5, 0.5, 0.0);
    let mut worst: f64 = 0.0;
    for x in points(
        300,
        DVec3::new(0.0, 0.0, 0.05),
        DVec3::new(1.0, 1.0, 0.95),
        1,
    ) {
        let d = DVec3::new(x.x - c.x, x.y - c.y, 0.0);
        if d.length() < 1e-3 {
            continue;
        }
        let exact = DVec3::new(c.x, c.y, x.z) + d.normalize() * 0.25;
        let (p, uv) = m.closest_point(cyl, x, None).unwrap();
        worst = worst.max(p.distance(exact));
        assert!(m.eval(cyl, uv).unwrap().distance(p) < 1e-12);
    }
    assert!(worst <= 1e-10, "cylinder: worst error {worst:e}");

    // Sphere of radius 0.5 at the origin.
    let m = load("sphere/sphere.step");
    let f = GeomEntity::face(1);
    let mut worst: f64 = 0.0;
    for x in points(300, DVec3::splat(-1.0), DVec3::splat(1.0), 2) {
        if x.length() < 1e-3 {
            continue;
        }
        let exact = x.normalize() * 0.5;
        let (p, _) = m.closest_point(f, x, None).unwrap();
        worst = worst.max(p.distance(exact));
    }
    assert!(worst <= 1e-10 * 0.5, "sphere: worst error {worst:e}");

    // Torus: major radius 1 around z, minor radius 0.3.
    let m = load("torus/torus.step");
    let f = GeomEntity::face(1);
    let mut worst: f64 = 0.0;
    for x in points(
        300,
        DVec3::new(-1.5, -1.5, -0.5),
        DVec3::new(1.5, 1.5, 0.5),
        3,
    ) {
        let rho = (x.x * x.x + x.y * x.y).sqrt();
        if rho < 0.2 {
            continue;
        }
        let ring = DVec3::new(x.x / rho, x.y / rho, 0.0);
        let d = x - ring;
        if d.length() < 1e-3 {
            continue;
        }
        let exact = ring + d.normalize() * 0.3;
        let (p, _) = m.closest_point(f, x, None).unwrap();
        worst = worst.max(p.distance(exact));
    }
    assert!(worst <= 1e-10 * 1.3, "torus: worst error {worst:e}");
}

#[test]
fn projection_respects_the_trim() {
    // A point above the hole of cube_hole projects onto the top face's boundary circle, not
    // into the hole where the untrimmed plane would put it.
    let m = load("cube_hole/cube_hole.step");
    let top = m
        .entities(2)
        .into_iter()
        .find(|f| {
            let b = m.bbox(*f).unwrap();
            (b[2] - 1.0).abs() < 1e-6 && (b[5] - 1.0).abs() < 1e-6
        })
        .unwrap();
    let (p, _) = m
        .closest_point(top, DVec3::new(0.55, 0.5, 1.3), None)
        .unwrap();
    assert!((p - DVec3::new(0.75, 0.5, 1.0)).length() < 1e-7, "{p}");
    // The same with a hint inside the hole (as a chord mid-point across it gets): Newton's
    // foot lands in the hole, the answer is still on the rim, with the rim's (u, v), and
    // BRepExtrema agrees on the distance.
    let x = DVec3::new(0.55, 0.5, 1.0);
    let foot = m.closest_point(top, x, None).unwrap();
    let a = m
        .closest_point(top, DVec3::new(0.8, 0.5, 1.0), None)
        .unwrap()
        .1;
    let b = m
        .closest_point(top, DVec3::new(0.2, 0.5, 1.0), None)
        .unwrap()
        .1;
    let inside = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
    assert!(
        m.eval(top, inside)
            .unwrap()
            .distance(DVec3::new(0.5, 0.5, 1.0))
            < 1e-12
    );
    let (q, uv) = m.closest_point(top, x, Some(inside)).unwrap();
    assert!((q - DVec3::new(0.75, 0.5, 1.0)).length() < 1e-7, "{q}");
    assert!((q - foot.0).length() < 1e-12);
    assert!(m.eval(top, uv).unwrap().distance(q) < 1e-9);
    let d = m.reference_distance(top, x).unwrap();
    assert!((d - q.distance(x)).abs() < 1e-9, "{d}");
}

#[test]
fn seam_parameters_follow_the_hint_and_reparam_agrees_with_eval() {
    let m = load("cube_hole/cube_hole.step");
    let cyl = m
        .entities(2)
        .into_iter()
        .find(|f| m.period(*f).unwrap()[0].is_some())
        .unwrap();
    let per = m.period(cyl).unwrap()[0].unwrap();
    let range = m.range(cyl).unwrap();
    let v = 0.5 * (range[1][0] + range[1][1]);
    let x = m.eval(cyl, [range[0][0] + 1e-4, v]).unwrap();
    let (_, a) = m.closest_point(cyl, x, None).unwrap();
    let (_, b) = m
        .closest_point(cyl, x, Some([range[0][0] + per - 0.1, v]))
        .unwrap();
    assert!((b[0] - a[0] - per).abs() < 1e-9, "{a:?} {b:?}");
    for e in m.adjacent(cyl, 1).unwrap() {
        let r = m.range(e).unwrap()[0];
        let t = 0.3 * r[0] + 0.7 * r[1];
        let uv = m.reparam(e, t, cyl, None).unwrap();
        let d = m
            .eval(cyl, uv)
            .unwrap()
            .distance(m.eval(e, [t, 0.0]).unwrap());
        assert!(d < 1e-9, "{e}: {d:e}");
    }
}

#[test]
fn shared_face_normal_is_given_per_side_and_internal_faces_are_adjacent() {
    let m = load("two_boxes/two_boxes.brep");
    let shared: Vec<_> = m
        .entities(2)
        .into_iter()
        .filter(|f| m.adjacent(*f, 3).unwrap().len() == 2)
        .collect();
    assert_eq!(shared.len(), 1);
    let f = shared[0];
    let r = m.range(f).unwrap();
    let uv = [0.5 * (r[0][0] + r[0][1]), 0.5 * (r[1][0] + r[1][1])];
    let n1 = m.normal(f, uv, Some(GeomEntity::region(1))).unwrap();
    let n2 = m.normal(f, uv, Some(GeomEntity::region(2))).unwrap();
    assert!((n1 + n2).length() < 1e-12 && (n1.length() - 1.0).abs() < 1e-12);
    // Region 1 is the box at x in [0, 1]; its outward normal on x = 1 is +x.
    assert!((n1 - DVec3::X).length() < 1e-12, "{n1}");

    let b = load("baffle/baffle.brep");
    let plate = b
        .entities(2)
        .into_iter()
        .find(|f| {
            let bb = b.bbox(*f).unwrap();
            (bb[0] - 0.5).abs() < 1e-6 && (bb[3] - 0.5).abs() < 1e-6
        })
        .unwrap();
    assert!(b.is_in_closure_of(plate, GeomEntity::region(1)).unwrap());
    assert_eq!(b.adjacent(plate, 3).unwrap(), vec![GeomEntity::region(1)]);
    assert_eq!(b.embedded(GeomEntity::region(1)), vec![plate]);
    assert!(m.embedded(GeomEntity::region(1)).is_empty());
}

#[test]
fn degenerate_edges_are_flagged() {
    let m = load("sphere/sphere.step");
    let n = m
        .entities(1)
        .iter()
        .filter(|e| m.is_degenerate(**e))
        .count();
    assert_eq!(n, 2, "the two poles");
    let e = m
        .entities(1)
        .into_iter()
        .find(|e| m.is_degenerate(*e))
        .unwrap();
    let (p, _) = m.closest_point(e, DVec3::new(0.3, 0.1, 0.0), None).unwrap();
    assert!((p.length() - 0.5).abs() < 1e-12 && p.x.abs() < 1e-9);
}

#[test]
fn kernel_failures_are_errors_not_aborts() {
    // OCCT's own exception (LProp_NotDefined: no curvature at the pole) arrives as Err.
    let m = load("sphere/sphere.step");
    let f = GeomEntity::face(1);
    let r = m.range(f).unwrap();
    let pole = [r[0][0], r[1][1]];
    match m.curvature(f, pole) {
        Err(GeomError::Kernel(msg)) => assert!(msg.contains("OCCT"), "{msg}"),
        other => panic!("expected a kernel error, got {other:?}"),
    }
    assert!(matches!(
        m.closest_point(GeomEntity::face(99), DVec3::ZERO, None),
        Err(GeomError::NoSuchEntity(_))
    ));
    assert!(matches!(
        m.closest_point(f, DVec3::new(f64::NAN, 0.0, 0.0), None),
        Err(GeomError::Kernel(_))
    ));
    let dir = std::env::temp_dir().join(format!("cadapt-occt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let corrupt = dir.join("corrupt.step");
    let text = std::fs::read_to_string(models().join("cube/cube.step")).unwrap();
    std::fs::write(&corrupt, &text[..text.len() / 3]).unwrap();
    let e = OccModel::load(&corrupt)
        .err()
        .expect("a corrupt STEP is refused");
    assert!(e.to_string().contains("corrupt.step"), "{e}");
    let junk = dir.join("junk.brep");
    std::fs::write(&junk, "not a brep at all").unwrap();
    assert!(OccModel::load(&junk).is_err());
    assert!(OccModel::load(&dir.join("missing.step")).is_err());
    std::fs::write(dir.join("model.obj"), "v 0 0 0").unwrap();
    assert!(OccModel::load(&dir.join("model.obj")).is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn threaded_projections_equal_serial_ones() {
    use rayon::prelude::*;
    let m = load("bracket/bracket.step");
    let b = m.bbox(GeomEntity::region(1)).unwrap();
    let pts = points(
        1500,
        DVec3::new(b[0], b[1], b[2]),
        DVec3::new(b[3], b[4], b[5]),
        4,
    );
    let faces = m.entities(2);
    let job = |i: usize| {
        let f = faces[i % faces.len()];
        m.closest_point(f, pts[i], None).unwrap()
    };
    let serial: Vec<_> = (0..pts.len()).map(job).collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(4)
        .build()
        .unwrap();
    for _ in 0..3 {
        let threaded: Vec<_> = pool.install(|| (0..pts.len()).into_par_iter().map(job).collect());
        for (a, b) in serial.iter().zip(&threaded) {
            assert_eq!(
                a.0.to_array().map(f64::to_bits),
                b.0.to_array().map(f64::to_bits)
            );
        }
    }
    let inside: Vec<bool> = pts
        .iter()
        .map(|p| m.is_point_in_region(GeomEntity::region(1), *p).unwrap())
        .collect();
    let par: Vec<bool> = pool.install(|| {
        pts.par_iter()
            .map(|p| m.is_point_in_region(GeomEntity::region(1), *p).unwrap())
            .collect()
    });
    assert_eq!(inside, par);
    assert!(inside.iter().any(|x| *x) && inside.iter().any(|x| !*x));
}

#[test]
fn threaded_hinted_projections_on_real_cad_equal_serial_ones() {
    // Points near as1's B-spline and planar faces, half with parameter hints (Newton, the
    // cached trim classifier), half without (OCCT's global extrema), on 8 threads. The
    // trim classifier once shared unlocked between threads crashed here about one run in
    // four.
    use rayon::prelude::*;
    let m = load("realcad/as1-tu-203.stp");
    let faces = m.entities(2);
    let mut s: u64 = 7;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let queries: Vec<(GeomEntity, DVec3, Option<[f64; 2]>)> = (0..6000)
        .map(|i| {
            let f = faces[i % faces.len()];
            let r = m.range(f).unwrap();
            let uv = [
                r[0][0] + next() * (r[0][1] - r[0][0]),
                r[1][0] + next() * (r[1][1] - r[1][0]),
            ];
            let off = DVec3::new(next() - 0.5, next() - 0.5, next() - 0.5);
            let x = m.eval(f, uv).unwrap() + off;
            (f, x, (i % 2 == 0).then_some(uv))
        })
        .collect();
    let job = |q: &(GeomEntity, DVec3, Option<[f64; 2]>)| {
        m.closest_point(q.0, q.1, q.2)
            .unwrap()
            .0
            .to_array()
            .map(f64::to_bits)
    };
    let serial: Vec<_> = queries.iter().map(job).collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(8)
        .build()
        .unwrap();
    for _ in 0..2 {
        let threaded: Vec<_> = pool.install(|| queries.par_iter().map(job).collect());
        assert_eq!(serial, threaded);
    }
}

#[test]
fn iges_faces_are_sewn_into_a_solid() {
    // IGES carries trimmed faces without shared edges (24 vertices, 24 edges, 6 faces for
    // the cube); loading sews them and makes the closed shell a solid.
    let m = load("cube/cube.igs");
    let counts: Vec<usize> = (0..4).map(|d| m.entities(d).len()).collect();
    assert_eq!(counts, vec![8, 12, 6, 1]);
    let vol = m.volume(GeomEntity::region(1)).unwrap();
    assert!((vol - 1.0).abs() < 1e-9, "{vol}");
    assert!(m
        .is_point_in_region(GeomEntity::region(1), DVec3::splat(0.5))
        .unwrap());
    let f = GeomEntity::face(1);
    let (p, _) = m.closest_point(f, DVec3::splat(0.5), None).unwrap();
    let on_a_side = (0..3).any(|k| p[k].abs() < 1e-9 || (p[k] - 1.0).abs() < 1e-9);
    assert!(on_a_side, "{p}");
}

#[test]
fn concurrent_loads_are_serialized_and_all_succeed() {
    let files = [
        "two_boxes/two_boxes.step",
        "cube/cube.step",
        "bracket/bracket.step",
        "two_boxes/two_boxes.step",
        "cube_hole/cube_hole.step",
        "two_boxes/two_boxes.step",
    ];
    let counts: Vec<Vec<usize>> = std::thread::scope(|s| {
        let handles: Vec<_> = files
            .iter()
            .map(|f| s.spawn(move || (0..4).map(|d| load(f).entities(d).len()).collect()))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (f, c) in files.iter().zip(&counts) {
        let serial: Vec<usize> = (0..4).map(|d| load(f).entities(d).len()).collect();
        assert_eq!(c, &serial, "{f}");
    }
    assert_eq!(counts[0], vec![12, 20, 11, 2]);
}

/// The trim grid (the cached inside-the-trim answers behind every projection) answers as
/// OCCT's classifier does on every face of every committed STEP file, our own and the
/// public ones, and answers most queries itself.
#[test]
fn the_trim_grid_answers_as_the_classifier_on_every_face() {
    let mut files: Vec<PathBuf> = Vec::new();
    for dir in std::fs::read_dir(models()).unwrap() {
        let dir = dir.unwrap().path();
        if !dir.is_dir() {
            continue;
        }
        for f in std::fs::read_dir(&dir).unwrap() {
            let f = f.unwrap().path();
            let ext = f.extension().and_then(|e| e.to_str()).unwrap_or("");
            if ["step", "stp"].contains(&ext.to_ascii_lowercase().as_str()) {
                files.push(f);
            }
        }
    }
    files.sort();
    assert!(files.len() >= 10, "{files:?}");
    let (mut points, mut known, mut gridded, mut faces) = (0, 0, 0, 0);
    for f in &files {
        let model = OccModel::load(f).unwrap_or_else(|e| panic!("{e}"));
        for face in model.entities(2) {
            let c = model.trim_grid_check(face, 24).unwrap();
            assert_eq!(c.differ, 0, "{} {face}: {c:?}", f.display());
            points += c.points;
            known += c.known;
            gridded += usize::from(c.gridded);
            faces += 1;
        }
    }
    println!(
        "{} files, {faces} faces ({gridded} with a grid), {points} points, {known} answered \
         by the grid",
        files.len()
    );
    assert!(gridded * 10 >= faces * 9, "{gridded} of {faces} faces");
    assert!(known * 2 >= points, "{known} of {points}");
}
