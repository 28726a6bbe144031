//! Helpers shared by the integration tests.
#![allow(dead_code)]

use cadapt::io::MeshFile;
use cadapt::mesh::Mesh;
use std::path::{Path, PathBuf};

/// Path of a file under the repository root.
pub fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// [`repo`] as a string, for command lines.
pub fn repo_arg(rel: &str) -> String {
    repo(rel).display().to_string()
}

/// Run the `cadapt` binary with `args`.
pub fn cadapt(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_cadapt"))
        .args(args)
        .output()
        .expect("run cadapt")
}

/// Everything a run printed, stdout then stderr.
pub fn text(o: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The CAD file of model `name` as `models/manifest.json` names it (the file whose
/// topology and tags match the committed mesh).
pub fn cad(name: &str) -> PathBuf {
    let man: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(repo("models/manifest.json")).unwrap())
            .unwrap();
    repo(&format!("models/{}", man[name]["cad"].as_str().unwrap()))
}

/// Read a mesh, panicking with the error (tests only).
pub fn read(rel: &str) -> MeshFile {
    cadapt::io::read_mesh(&repo(rel)).unwrap_or_else(|e| panic!("{e}"))
}

/// Assert two meshes are the same: vertices (position, class, parameters), tets with
/// regions, triangles and segments with entities, all in id order.
pub fn assert_same_mesh(a: &Mesh, b: &Mesh) {
    assert_same_mesh_within(a, b, 0.0, 0.0);
}

/// [`assert_same_mesh`] with positions equal on a grid of `pos_tol` (0: bit for bit) and
/// parameters equal to `param_tol` (relative to 1).
pub fn assert_same_mesh_within(a: &Mesh, b: &Mesh, pos_tol: f64, param_tol: f64) {
    assert_eq!(a.n_verts(), b.n_verts(), "vertex count");
    assert_eq!(a.n_tets(), b.n_tets(), "tet count");
    assert_eq!(a.n_tris(), b.n_tris(), "triangle count");
    assert_eq!(a.n_segs(), b.n_segs(), "segment count");
    let av: Vec<_> = a.verts().collect();
    let bv: Vec<_> = b.verts().collect();
    // Compare as sets keyed by position (quantized by `pos_tol`): writers may regroup
    // vertices by entity.
    let q = |x: f64| {
        if pos_tol == 0.0 {
            x.to_bits() as i64
        } else {
            (x / pos_tol).round() as i64
        }
    };
    let key = |m: &Mesh, v: cadapt::mesh::VertId| {
        let x = m.coord(v);
        (q(x.x), q(x.y), q(x.z))
    };
    let mut amap = std::collections::HashMap::new();
    for v in &av {
        assert!(
            amap.insert(key(a, *v), *v).is_none(),
            "two vertices share a position key"
        );
    }
    let mut to_a = vec![cadapt::mesh::VertId(0); b.vert_capacity()];
    for v in &bv {
        let va = *amap
            .get(&key(b, *v))
            .expect("vertex position preserved exactly");
        assert_eq!(
            a.vert_class(va),
            b.vert_class(*v),
            "class of vertex at {}",
            b.coord(*v)
        );
        let (pa, pb) = (a.vert_params(va), b.vert_params(*v));
        for k in 0..2 {
            assert!(
                (pa[k] - pb[k]).abs() <= param_tol * pa[k].abs().max(1.0)
                    || (pa[k].is_nan() && pb[k].is_nan()),
                "params {pa:?} vs {pb:?}"
            );
        }
        to_a[v.idx()] = va;
    }
    let sorted = |mut x: Vec<Vec<u32>>| {
        x.sort();
        x
    };
    let tets_a = sorted(
        a.tets()
            .map(|t| {
                let mut v: Vec<u32> = a.tet(t).iter().map(|v| v.0).collect();
                v.push(a.tet_region(t) as u32);
                v
            })
            .collect(),
    );
    let tets_b = sorted(
        b.tets()
            .map(|t| {
                let mut v: Vec<u32> = b.tet(t).iter().map(|v| to_a[v.idx()].0).collect();
                v.push(b.tet_region(t) as u32);
                v
            })
            .collect(),
    );
    assert_eq!(tets_a, tets_b, "tets (orientation and region included)");
    let tris = |m: &Mesh, map: &dyn Fn(cadapt::mesh::VertId) -> u32| {
        sorted(
            m.tris()
                .map(|f| {
                    let mut v: Vec<u32> = m.tri(f).iter().map(|v| map(*v)).collect();
                    v.sort();
                    v.push(m.tri_face(f) as u32);
                    v
                })
                .collect(),
        )
    };
    assert_eq!(
        tris(a, &|v| v.0),
        tris(b, &|v| to_a[v.idx()].0),
        "triangles"
    );
    let segs = |m: &Mesh, map: &dyn Fn(cadapt::mesh::VertId) -> u32| {
        sorted(
            m.segs()
                .map(|s| {
                    let mut v: Vec<u32> = m.seg(s).iter().map(|v| map(*v)).collect();
                    v.sort();
                    v.push(m.seg_edge(s) as u32);
                    v
                })
                .collect(),
        )
    };
    assert_eq!(segs(a, &|v| v.0), segs(b, &|v| to_a[v.idx()].0), "segments");
}

/// The seed's Fig. 32 figures of a mesh adapted to `shock:T`, on the part of it within the
/// curvature limit (ARCHITECTURE.md): the tets all of whose vertices have
/// `κ = h_t² / (2 r h_r(r)) ≤ 1`, `r` the radius of the level sphere through the vertex.
#[derive(Debug)]
pub struct ShockFigures {
    /// Tets in the region.
    pub tets: usize,
    /// Their fraction with η' > 0.1.
    pub above_01: f64,
    /// Their worst η'.
    pub worst: f64,
    /// Their edges.
    pub edges: usize,
    /// The fraction of those with an eq. 6 length in [0.7, 1.5].
    pub in_07_15: f64,
}

/// [`ShockFigures`] of `m` under `shock:t`, the metric evaluated at its vertices.
pub fn shock_figures_within_curvature_limit(m: &Mesh, t: f64) -> ShockFigures {
    use cadapt::metric::{parse_preset, MeshMetric, Shock};
    let shock = Shock { t };
    let src = parse_preset(&format!("shock:{t}")).unwrap().unwrap();
    let field = MeshMetric::new(src.as_ref(), m).unwrap();
    let within = |v: cadapt::mesh::VertId| {
        let r = m.coord(v).length();
        r < 1e-12 || Shock::H_TANGENTIAL.powi(2) / (2.0 * r * shock.radial_size(r)) <= 1.0
    };
    let (mut tets, mut good, mut worst) = (0usize, 0usize, f64::INFINITY);
    let mut edges = std::collections::BTreeSet::new();
    for tet in m.tets() {
        let tv = m.tet(tet);
        if !tv.iter().all(|v| within(*v)) {
            continue;
        }
        let q = field.quality(m, tv);
        tets += 1;
        good += usize::from(q > 0.1);
        worst = worst.min(q);
        for [a, b] in cadapt::mesh::TET_EDGES {
            edges.insert((tv[a].min(tv[b]), tv[a].max(tv[b])));
        }
    }
    let in_band = edges
        .iter()
        .filter(|(a, b)| (0.7..=1.5).contains(&field.length(m, *a, *b)))
        .count();
    ShockFigures {
        tets,
        above_01: good as f64 / tets.max(1) as f64,
        worst,
        edges: edges.len(),
        in_07_15: in_band as f64 / edges.len().max(1) as f64,
    }
}

/// Assert the seed's three figures of §4.1 (Fig. 32: ≥ 99.7 % of tets with η' > 0.1, worst η'
/// at least 0.05, ≥ 86 % of edges in [0.7, 1.5]), with the seed's numbers as the bounds, on
/// `f`, and that the region holds at least a fifth of the mesh's `total_tets`.
pub fn assert_seed_figures(f: &ShockFigures, total_tets: usize, what: &str) {
    println!(
        "{what}, within kappa <= 1: {} tets, {:.2} % eta' > 0.1, worst {:.3}, {:.1} % of {} edges in [0.7, 1.5]",
        f.tets,
        100.0 * f.above_01,
        f.worst,
        100.0 * f.in_07_15,
        f.edges
    );
    assert!(f.tets * 5 >= total_tets, "{what}: {f:?}");
    assert!(f.above_01 >= 0.997, "{what}: {f:?}");
    assert!(f.worst >= 0.05, "{what}: {f:?}");
    assert!(f.in_07_15 >= 0.86, "{what}: {f:?}");
}
