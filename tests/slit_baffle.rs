//! The non-manifold case of seed §4.3 (the parachute canopy) on `models/baffle`: the unit
//! cube with the embedded plate `x = 0.5`, `0.25 <= y, z <= 0.75`. The mesh is split along
//! the plate (`classify --split-embedded`), carries a field discontinuous across the plate
//! and continuous elsewhere, and is adapted to `iso:0.06` with the field carried
//! (`adapt --field`). Both sides must survive: every plate triangle has one tet, no tet uses
//! copies from both sides, new plate vertices appear on both sides, and each side's field
//! keeps its sign and magnitude.
//!
//! Run it with `cargo test --release --test slit_baffle -- --nocapture` (prints the figures).

mod common;

use cadapt::geometry::GeometricModel;
use cadapt::mesh::{GeomEntity, Mesh, VertId};
use cadapt::model::load_model;
use cadapt::slit::{side_of_vertex, split_embedded, Side};
use cadapt::solution::Field;
use glam::DVec3;
use std::time::Instant;

/// The plate's model face in `baffle.brep`.
const PLATE: i32 = 7;

/// The plate's bump: 1 at its centre, 0 on its rim and outside its yz extent (issue 11's
/// `16 (y−.25)(.75−y)(z−.25)(.75−z)` scaled by 16 so that the jump across the plate is 2 at
/// its centre, far above the interpolation error).
fn w(y: f64, z: f64) -> f64 {
    if (0.25..=0.75).contains(&y) && (0.25..=0.75).contains(&z) {
        256.0 * (y - 0.25) * (0.75 - y) * (z - 0.25) * (0.75 - z)
    } else {
        0.0
    }
}

/// The field on side `sign` (+1: x > 0.5, −1: x < 0.5): discontinuous across the plate,
/// continuous elsewhere (w = 0 off the plate's extent), plus a linear part.
fn field(x: DVec3, sign: f64) -> f64 {
    sign * w(x.y, x.z) * (-(x.x - 0.5).abs() / 0.2).exp() + 0.3 + 0.5 * x.x - 0.2 * x.y + 0.1 * x.z
}

/// +1 or −1: the side of the plate a vertex's tets lie on (x of their centroids).
fn side_sign(mesh: &Mesh, v: VertId) -> f64 {
    let x = mesh.coord(v).x;
    if x != 0.5 {
        return (x - 0.5).signum();
    }
    let c: f64 = mesh
        .vert_tets(v)
        .iter()
        .map(|t| mesh.tet_points(*t).iter().map(|p| p.x).sum::<f64>() / 4.0 - 0.5)
        .sum();
    c.signum()
}

fn plate_verts(mesh: &Mesh) -> Vec<VertId> {
    mesh.verts()
        .filter(|v| mesh.vert_class(*v) == Some(GeomEntity::face(PLATE)))
        .collect()
}

/// Plate vertices per side, by the CAD normal ([`side_of_vertex`]), checked against the
/// tets' side: `[front, back]`.
fn per_side(mesh: &Mesh, model: &dyn GeometricModel) -> [usize; 2] {
    let mut n = [0, 0];
    let mut pairs: Vec<(Side, i64)> = Vec::new();
    for v in plate_verts(mesh) {
        let s = side_of_vertex(mesh, model, v)
            .unwrap()
            .expect("on the slit");
        n[(s == Side::Back) as usize] += 1;
        pairs.push((s, side_sign(mesh, v) as i64));
    }
    // The BREP's plate normal is +x or −x: either way each CAD side is one side in x.
    pairs.sort();
    pairs.dedup();
    assert_eq!(pairs.len(), 2, "CAD sides against tet sides: {pairs:?}");
    n
}

/// Every triangle on the plate is a face of exactly one tet, and no tet mixes sides.
fn assert_open(mesh: &Mesh, what: &str) {
    let tris: Vec<_> = mesh.tris().filter(|f| mesh.tri_face(*f) == PLATE).collect();
    assert!(!tris.is_empty(), "{what}: no plate triangle");
    for f in tris {
        assert_eq!(mesh.tri_tets(f).len(), 1, "{what}: plate triangle {f}");
    }
    for v in plate_verts(mesh) {
        let s = side_sign(mesh, v);
        for t in mesh.vert_tets(v) {
            for u in mesh.tet(*t) {
                if mesh.vert_class(u) == Some(GeomEntity::face(PLATE)) {
                    assert_eq!(side_sign(mesh, u), s, "{what}: tet {t} uses both sides");
                }
            }
        }
    }
}

#[test]
fn the_split_baffle_keeps_both_sides_of_a_discontinuous_field_through_adaptation() {
    let dir = tempfile::tempdir().unwrap();
    let brep = common::cad("baffle");
    let brep_s = brep.to_str().unwrap();
    let gmsh = common::repo("models/baffle/baffle.msh");
    let split = dir.path().join("split.msh");
    let out = common::cadapt(&[
        "classify",
        "--model",
        brep_s,
        "--mesh",
        gmsh.to_str().unwrap(),
        "-o",
        split.to_str().unwrap(),
        "--split-embedded",
    ]);
    assert!(out.status.success(), "{}", common::text(&out));
    assert!(common::text(&out).contains("split along model face(s) [7]"));
    let model = load_model(&brep).unwrap();

    // The split mesh read back: duplicated nodes, one tet per plate triangle, valid.
    let input = cadapt::io::read_mesh(&split).unwrap().mesh;
    assert_eq!(input.slit_faces(), &[PLATE]);
    assert!(input.check().is_empty(), "{:?}", input.check());
    assert_open(&input, "split input");
    let in_sides = per_side(&input, model.as_ref());
    assert_eq!(
        in_sides[0], in_sides[1],
        "copies come in pairs: {in_sides:?}"
    );
    assert!(in_sides[0] > 0);

    // The field, in the split mesh's vertex order, each plate copy with its side's sign.
    let values: Vec<f64> = (0..input.vert_capacity())
        .map(|i| {
            let v = VertId(i as u32);
            if input.is_vert_alive(v) {
                field(input.coord(v), side_sign(&input, v))
            } else {
                0.0
            }
        })
        .collect();
    let f = Field {
        name: "f".into(),
        components: 1,
        values,
    };
    let sol = dir.path().join("f.sol");
    let mut bytes = Vec::new();
    cadapt::io::fields::write_sol_fields_to(&mut bytes, &input, &[f]).unwrap();
    std::fs::write(&sol, bytes).unwrap();

    let adapted = dir.path().join("adapted.msh");
    let report = dir.path().join("report.json");
    let start = Instant::now();
    let out = common::cadapt(&[
        "adapt",
        "--model",
        brep_s,
        "--mesh",
        split.to_str().unwrap(),
        "--metric",
        "iso:0.06",
        "--field",
        sol.to_str().unwrap(),
        "-o",
        adapted.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    let secs = start.elapsed().as_secs_f64();
    assert!(out.status.success(), "{}", common::text(&out));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["snap_failures"], 0);

    let out = common::cadapt(&[
        "check",
        "--model",
        brep_s,
        "--mesh",
        adapted.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", common::text(&out));

    let file = cadapt::io::read_mesh(&adapted).unwrap();
    let mesh = &file.mesh;
    assert_eq!(mesh.slit_faces(), &[PLATE]);
    assert!(mesh.check().is_empty(), "{:?}", &mesh.check()[..3]);
    assert_open(mesh, "adapted");
    let out_sides = per_side(mesh, model.as_ref());
    assert!(
        out_sides[0] > 2 * in_sides[0] && out_sides[1] > 2 * in_sides[1],
        "the plate was refined on both sides: {in_sides:?} -> {out_sides:?}"
    );
    // Coincident pairs: both sides are refined on their own, so only some copies still
    // face each other.
    let plate = plate_verts(mesh);
    let pairs = plate
        .iter()
        .filter(|a| plate.iter().any(|b| mesh.are_slit_copies(**a, *b)))
        .count();

    // The carried field: each side keeps its sign and magnitude.
    let fields = cadapt::io::fields::read_fields(&adapted, &adapted, &file).unwrap();
    let g = fields
        .iter()
        .find(|f| f.name == "f")
        .expect("field f carried");
    let (mut err_plate, mut err_all) = ([0.0f64; 2], 0.0f64);
    let mut bumps = [0usize; 2];
    for v in mesh.verts() {
        let s = side_sign(mesh, v);
        let e = (g.at(v)[0] - field(mesh.coord(v), s)).abs();
        err_all = err_all.max(e);
        if mesh.vert_class(v) == Some(GeomEntity::face(PLATE)) {
            let k = (s < 0.0) as usize;
            err_plate[k] = err_plate[k].max(e);
            let x = mesh.coord(v);
            // Where the bump is large, the value has its side's sign (the linear part is
            // 0.25..0.65 on the plate, the bump 1 at the centre).
            let lin = field(x, 0.0);
            if w(x.y, x.z) > 0.5 {
                assert!(
                    (g.at(v)[0] - lin) * s > 0.4,
                    "vertex {v} at {x} on side {s}: {} (linear part {lin})",
                    g.at(v)[0]
                );
                bumps[k] += 1;
            }
        }
    }
    println!(
        "baffle split: tets {} -> {} in {secs:.1} s; plate vertices per side (front, back) \
         {in_sides:?} -> {out_sides:?}, {pairs} of {} still in coincident pairs; field error \
         max on the plate (x > 0.5 side, x < 0.5 side) {:.3e}, {:.3e}, everywhere {:.3e}; \
         {} / {} plate vertices under the bump's top",
        input.n_tets(),
        mesh.n_tets(),
        plate.len(),
        err_plate[0],
        err_plate[1],
        err_all,
        bumps[0],
        bumps[1]
    );
    assert!(bumps[0] > 0 && bumps[1] > 0, "{bumps:?}");
    // Linear interpolation on the input mesh (h = 0.15): |f''| h² / 8, with |f''| up to 32
    // along the plate (the bump's second derivatives: 0.09) and about 25 more across it
    // (exp(−d/0.2)). Measured: 0.091 on the plate, 0.20 everywhere. Taking a value from the
    // other side would be off by up to 2 (the jump).
    assert!(
        err_plate[0] < 0.12 && err_plate[1] < 0.12,
        "plate error {err_plate:?}"
    );
    assert!(err_all < 0.25, "error {err_all}");
}

#[test]
fn a_split_mesh_survives_a_write_and_a_classification_from_scratch() {
    let model = load_model(&common::cad("baffle")).unwrap();
    let mut m = common::read("models/baffle/baffle.msh").mesh;
    cadapt::classify::classify(&mut m, model.as_ref(), &Default::default()).unwrap();
    let plate_tris = m.tris().filter(|f| m.tri_face(*f) == PLATE).count();
    let inside = plate_verts(&m).len();
    let (nv, nt) = (m.n_verts(), m.n_tets());
    let r = split_embedded(&mut m, Some(model.as_ref())).unwrap();
    assert_eq!(r.faces, vec![PLATE]);
    // Gmsh's plate mesh has no chord here; every inside vertex is copied once.
    assert_eq!(r.chords_split, 0);
    assert_eq!(r.copies.len(), inside);
    assert_eq!((m.n_verts(), m.n_tets()), (nv + inside, nt));
    assert_eq!(r.triangles, [plate_tris, 2 * plate_tris]);
    let report = cadapt::geometry_check::check_against_model(&mut m, model.as_ref(), 1e-6).unwrap();
    assert!(report.passes(), "{:?}", report.violations);

    let dir = tempfile::tempdir().unwrap();
    for (name, enc) in [
        ("a.msh", cadapt::io::msh::Encoding::Ascii),
        ("b.msh", cadapt::io::msh::Encoding::Binary),
    ] {
        let p = dir.path().join(name);
        cadapt::io::write_mesh(&p, &m, enc).unwrap();
        let mut back = cadapt::io::read_mesh(&p).unwrap().mesh;
        assert_eq!(back.slit_faces(), &[PLATE], "{name}");
        assert!(back.check().is_empty(), "{name}: {:?}", back.check());
        // From scratch, as `adapt` does: the same cells and the rim segments found again.
        let segs = back.n_segs();
        cadapt::classify::classify(&mut back, model.as_ref(), &Default::default()).unwrap();
        assert_eq!(back.slit_faces(), &[PLATE], "{name}");
        assert_eq!(
            (back.n_verts(), back.n_tets(), back.n_tris(), back.n_segs()),
            (m.n_verts(), m.n_tets(), m.n_tris(), segs),
            "{name}"
        );
        assert!(back.check().is_empty(), "{name}: {:?}", back.check());
    }
    let vtu = dir.path().join("c.vtu");
    cadapt::io::vtu::write(&vtu, &m, &Default::default()).unwrap();
    let mut bare = cadapt::io::read_mesh(&vtu).unwrap().mesh;
    assert!(bare.check_cells().is_empty(), "{:?}", bare.check_cells());
    cadapt::classify::classify(&mut bare, model.as_ref(), &Default::default()).unwrap();
    assert_eq!(bare.slit_faces(), &[PLATE]);
    assert!(bare.check().is_empty(), "{:?}", bare.check());
}
