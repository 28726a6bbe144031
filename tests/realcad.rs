//! Real-world CAD (issues 9 and 22): eleven public STEP files written by other CAD systems
//! (`models/realcad/README.md`), each classified against Gmsh's own tags, checked, and
//! adapted, with boundary vertices measured against the trimmed CAD by a route independent
//! of the projection under test (`OccModel::reference_distance`).

mod common;

use cadapt::classify::{classify, ClassifyOptions};
use cadapt::geometry::occt::OccModel;
use cadapt::mesh::{Mesh, Violation};

/// The models with their committed meshes (names of `models/realcad/manifest.json`).
const MODELS: [&str; 11] = [
    "pump",
    "zylkopf",
    "as1",
    "angled",
    "part",
    "periodic_u_cst",
    "kurbelwelle",
    "wrenchnut",
    "wing_fuselage",
    "mambo",
    "t20",
];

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

/// Bounding-box diagonal of the whole model, model units.
fn diagonal(model: &OccModel) -> f64 {
    use cadapt::geometry::GeometricModel;
    let mut lo = glam::DVec3::INFINITY;
    let mut hi = glam::DVec3::NEG_INFINITY;
    for r in model.entities(3) {
        let b = model.bbox(r).unwrap();
        lo = lo.min(glam::DVec3::new(b[0], b[1], b[2]));
        hi = hi.max(glam::DVec3::new(b[3], b[4], b[5]));
    }
    (hi - lo).length()
}

/// Boundary vertices measured against their trimmed model entity: the largest distance as
/// `BRepExtrema_DistShapeShape` finds it (not the projection snapping used), how many are
/// farther than `off`, and the largest disagreement between that distance and the one
/// `closest_point` (the projection under test) gives, model units.
struct Distances {
    max: f64,
    off: usize,
    projection_error: f64,
    vertices: usize,
}

fn measure_distances(model: &OccModel, m: &Mesh, off: f64) -> Distances {
    use cadapt::geometry::GeometricModel;
    use rayon::prelude::*;
    let on_model: Vec<_> = m
        .verts()
        .filter_map(|v| m.vert_class(v).filter(|e| e.dim <= 2).map(|e| (v, e)))
        .collect();
    let d: Vec<(f64, f64)> = on_model
        .par_iter()
        .map(|(v, e)| {
            let x = m.coord(*v);
            let reference = model.reference_distance(*e, x).unwrap();
            let p = m.vert_params(*v);
            let hint = p[0].is_finite().then_some(p);
            let ours = model.closest_point(*e, x, hint).unwrap().0.distance(x);
            (reference, (ours - reference).abs())
        })
        .collect();
    Distances {
        max: d.iter().map(|x| x.0).fold(0.0, f64::max),
        off: d.iter().filter(|x| x.0 > off).count(),
        projection_error: d.iter().map(|x| x.1).fold(0.0, f64::max),
        vertices: on_model.len(),
    }
}

/// A constant anisotropic metric as a Medit `.sol` (type 3, `m11 m12 m22 m13 m23 m33`):
/// size `h` along (1, 1, 1)/√3 and `3 h` across it.
fn write_anisotropic_sol(path: &std::path::Path, n: usize, h: f64) {
    let d = glam::DVec3::ONE.normalize();
    let (fine, coarse) = (1.0 / (h * h), 1.0 / (9.0 * h * h));
    let m = glam::DMat3::from_diagonal(glam::DVec3::splat(coarse))
        + (fine - coarse) * glam::DMat3::from_cols(d * d.x, d * d.y, d * d.z);
    let row = format!(
        "{} {} {} {} {} {}\n",
        m.x_axis.x, m.y_axis.x, m.y_axis.y, m.z_axis.x, m.z_axis.y, m.z_axis.z
    );
    let mut s = format!("MeshVersionFormatted 2\nDimension 3\nSolAtVertices\n{n}\n1 3\n");
    for _ in 0..n {
        s.push_str(&row);
    }
    s.push_str("End\n");
    std::fs::write(path, s).unwrap();
}

/// Adapt `m` on `model` to `src` with the default options.
fn adapt_to(
    m: &mut Mesh,
    model: &OccModel,
    src: &dyn cadapt::metric::MetricSource,
    chordal: cadapt::metric::ChordalBound,
) -> Result<cadapt::adapt::Report, cadapt::adapt::AdaptError> {
    let mut field = cadapt::metric::MeshMetric::new(src, m).unwrap();
    let opts = cadapt::adapt::Options {
        chordal,
        ..Default::default()
    };
    cadapt::adapt::adapt(m, model, &mut field, &opts, |_| {})
}

/// The largest |relative volume error| over the regions of a check.
fn worst_volume_error(c: &cadapt::geometry_check::ModelCheckReport) -> f64 {
    c.volumes
        .iter()
        .map(|v| v.relative_error.abs())
        .fold(0.0, f64::max)
}

/// Classify, check, adapt to `spec` (`iso:H` or `aniso`) and check again; print the figures
/// and return what failed, so that one run reports on every model.
fn adapt_and_measure(name: &str, spec: &str, h: f64) -> Vec<String> {
    let (model, mut m, _) = load(name);
    let diag = diagonal(&model);
    classify_as_gmsh(name, &model, &mut m);
    let tol = cadapt::classify::default_tolerance(&model).unwrap();
    let c = cadapt::geometry_check::check_against_model(&mut m, &model, tol).unwrap();
    assert!(
        c.passes(),
        "{name}: {:?}",
        &c.violations[..c.violations.len().min(5)]
    );
    let kind = if spec == "aniso" { "aniso" } else { "iso" };
    let dir = tempfile::tempdir().unwrap();
    let spec = if spec == "aniso" {
        let p = dir.path().join("aniso.sol");
        write_anisotropic_sol(&p, m.n_verts(), h);
        p.display().to_string()
    } else {
        spec.to_string()
    };
    let file = cadapt::io::MeshFile {
        mesh: m.clone(),
        node_tags: (1..=m.n_verts() as u64).collect(),
        node_data: Vec::new(),
    };
    let src = cadapt::metric::load_metric(&spec, std::path::Path::new("in.msh"), &file).unwrap();
    let r = adapt_to(
        &mut m,
        &model,
        src.as_ref(),
        cadapt::metric::ChordalBound::Off,
    )
    .unwrap_or_else(|e| panic!("{name} {kind}: {e}"));
    let out = r.output.as_ref().unwrap();
    let d = measure_distances(&model, &m, 1e-9 * diag);
    let c = cadapt::geometry_check::check_against_model(&mut m, &model, 1e-9 * diag).unwrap();
    let vol = worst_volume_error(&c);
    println!(
        "{name:15} {kind:5} {:>7} tets  L'max {:.3}  snap failures {:>2}  snap {:.2} of {:.2} s \
         ({:.0} %)  {} boundary vertices, max distance {:.1e} × diagonal, {} off  \
         projection vs BRepExtrema {:.1e} × diagonal  max |volume error| {vol:.2e}  \
         chord/bound {:.3}",
        out.tets,
        r.l_max,
        r.snap_failures,
        r.times.snap,
        r.times.total,
        100.0 * r.times.snap / r.times.total,
        d.vertices,
        d.max / diag,
        d.off,
        d.projection_error / diag,
        c.max_chord_over_bound,
    );
    let mut failed = Vec::new();
    let mut expect = |ok: bool, what: String| {
        if !ok {
            failed.push(format!("{name} {kind}: {what}"));
        }
    };
    expect(
        out.inverted_tets == 0,
        format!("{} inverted tets", out.inverted_tets),
    );
    expect(
        d.projection_error <= 1e-9 * diag,
        format!(
            "closest_point and BRepExtrema differ by {:.2e} × diagonal",
            d.projection_error / diag
        ),
    );
    expect(
        d.off == r.snap_failures,
        format!(
            "{} vertices off the CAD, {} reported",
            d.off, r.snap_failures
        ),
    );
    expect(
        c.max_chord_over_bound <= 1.0,
        format!("chord error {:.3} × its bound", c.max_chord_over_bound),
    );
    expect(r.converged, format!("not converged, L'max {}", r.l_max));
    expect(
        r.snap_failures == 0,
        format!("{} snap failures", r.snap_failures),
    );
    expect(
        d.off == 0,
        format!("{} vertices farther than 1e-9 × diagonal", d.off),
    );
    expect(
        c.passes(),
        format!("{:?}", &c.violations[..c.violations.len().min(3)]),
    );
    failed
}

#[test]
fn every_model_adapts_to_iso_a_third_of_its_mesh_size_onto_the_cad() {
    let man = manifest();
    let mut failed = Vec::new();
    for name in MODELS {
        let h = man[name]["mesh_size"].as_f64().unwrap() / 3.0;
        failed.extend(adapt_and_measure(name, &format!("iso:{h}"), h));
    }
    assert!(failed.is_empty(), "{failed:#?}");
}

#[test]
fn every_model_adapts_to_an_anisotropic_sol_metric_onto_the_cad() {
    let man = manifest();
    let mut failed = Vec::new();
    for name in MODELS {
        let h = man[name]["mesh_size"].as_f64().unwrap() / 3.0;
        failed.extend(adapt_and_measure(name, "aniso", h));
    }
    assert!(failed.is_empty(), "{failed:#?}");
}

/// Adapt as1 to `iso:H` (H a third of its mesh size, 4.4, against bolts and rods of radius
/// 5) under `bound`; the largest |relative volume error| over its 18 solids and the check
/// held to `bound`.
fn as1_volumes(
    bound: cadapt::metric::ChordalBound,
) -> (f64, cadapt::geometry_check::ModelCheckReport) {
    let (curved, c) = adapt_under("as1", bound);
    if bound != cadapt::metric::ChordalBound::Off {
        assert_eq!(curved, 70, "as1's cylinders, tori and B-spline faces");
    }
    (worst_volume_error(&c), c)
}

/// Issue 22 item 3: with `--hausd auto` (0.5 % of the local radius) every part of the
/// assembly keeps its volume within 1 % although the asked size is near the parts' radius;
/// without a bound the mid-size parts lose about a tenth.
#[test]
fn as1_keeps_every_part_within_one_percent_under_the_relative_chordal_bound() {
    use cadapt::metric::ChordalBound;
    let (plain, _) = as1_volumes(ChordalBound::Off);
    assert!(plain > 0.05, "without a bound: {plain}");
    let (bounded, c) = as1_volumes(ChordalBound::DEFAULT);
    assert!(bounded <= 0.01, "{bounded}");
    assert!(
        c.passes(),
        "{:?}",
        &c.violations[..c.violations.len().min(3)]
    );
    assert!(c.max_chord_over_hausd.unwrap() <= 1.0);
}

/// Adapt `name` to `iso:H` (a third of its mesh size) under `bound`: the number of curved
/// faces the bound measures, and the check held to it (at 1e-9 × diagonal). Asserts
/// convergence, no snap failure, a mesh with no overlapping tets (`Mesh::check`) and every
/// boundary vertex within 1e-9 × diagonal of its trimmed entity by BRepExtrema.
fn adapt_under(
    name: &str,
    bound: cadapt::metric::ChordalBound,
) -> (usize, cadapt::geometry_check::ModelCheckReport) {
    let (model, mut m, man) = load(name);
    classify_as_gmsh(name, &model, &mut m);
    let h = man["mesh_size"].as_f64().unwrap() / 3.0;
    let src: Box<dyn cadapt::metric::MetricSource> =
        Box::new(cadapt::metric::Isotropic::new(h).unwrap());
    let l_up = cadapt::adapt::Options::default().l_up;
    let (src, curved) = cadapt::metric::Chordal::wrap(src, &model, bound, l_up, &[]).unwrap();
    let r = adapt_to(&mut m, &model, src.as_ref(), bound).unwrap();
    assert!(r.converged, "{name}: L'max {}", r.l_max);
    assert_eq!(r.snap_failures, 0, "{name}");
    let cells = m.check();
    assert!(
        cells.is_empty(),
        "{name}: {:?}",
        &cells[..cells.len().min(3)]
    );
    let diag = diagonal(&model);
    // Every boundary vertex inside its trimmed entity, measured by BRepExtrema, not by the
    // projection snapping and `check` use.
    let d = measure_distances(&model, &m, 1e-9 * diag);
    assert!(
        d.off == 0 && d.max <= 1e-9 * diag,
        "{name}: {} of {} boundary vertices farther than 1e-9 × diagonal from their trimmed \
         entity (BRepExtrema; max {:.1e} × diagonal)",
        d.off,
        d.vertices,
        d.max / diag
    );
    let mut c = cadapt::geometry_check::check_against_model(&mut m, &model, 1e-9 * diag).unwrap();
    c.hold_to_chordal_bound(bound);
    println!(
        "{name} under {bound:?}: {} tets, worst region volume error {:.3} %, chord error \
         {:.3e}, {:.3} × the bound",
        m.n_tets(),
        100.0 * worst_volume_error(&c),
        c.max_chord_error,
        c.max_chord_over_hausd.unwrap_or(f64::NAN)
    );
    (curved, c)
}

/// Under `--hausd auto` snapping once moved boundary vertices of Kurbelwelle's
/// centre-drill cones and pump's faces past the tets beside their open stars (the outputs
/// had 2 and 3 vertices strictly inside other tets), and on periodic_u_cst's periodic
/// B-spline face it folded the surface until the loop ran for more than ten minutes with
/// L'max near 40. A snap move that adds an overlap around its vertex is now refused. Every
/// model (but as1, which its own test holds to the same) converges with no snap failure,
/// keeps every region within 1 %, and passes `check --hausd auto`, with no boundary
/// triangle past the bound (Kurbelwelle's cone tip cut 1.16 × the bound while a point's
/// curvature was capped at twice its face's sampled largest).
///
/// wrenchnut and Zylkopf pass since the bound is graded along each face
/// (`metric/along_face.rs`): they cut 3.57 and 1.04 × the bound before (a vertex where
/// B-spline face 7 is flat, beside the peak its triangle spans; a boundary vertex taking a
/// grid sample 10 units off), and 0.97 and 0.74 × after. mambo passes since the bound
/// follows the model edges' own curvature (it cut 1.17 × along an edge bending twice as much
/// as its face).
///
/// wing_fuselage converges with no snap failure and keeps its regions within 1 % since an
/// edge whose mid-point snapping undid is split again a third of the way along (it stopped
/// at L'max 2.06 on such a split of face 3, whose mid-point projected 0.04 × the edge from a
/// vertex of model edge 15), and passes since the driver measures the boundary against the
/// bound after the loop and asks finer sizes where a triangle is past it (the chord
/// feedback): its thin faces 13 and 14 curve at up to 4.5 times what their coarse sampling
/// saw, past the 4 times the size field may assume, and two triangles of face 13 cut up to
/// 1.13 × the bound before it.
#[test]
fn under_the_relative_chordal_bound_snapping_folds_no_tet_over_another() {
    for name in MODELS.iter().filter(|n| **n != "as1") {
        let (_, c) = adapt_under(name, cadapt::metric::ChordalBound::DEFAULT);
        assert!(worst_volume_error(&c) <= 0.01, "{name}: {:?}", c.volumes);
        assert!(
            c.passes(),
            "{name}: {:?}",
            &c.violations[..c.violations.len().min(3)]
        );
        assert!(c.max_chord_over_hausd.unwrap() <= 1.0, "{name}");
    }
}
