//! Property test: random local modifications of a mesh split along an embedded plate never
//! sew its two sides together. The plate is `fixtures::kuhn_grid_with_plate`'s face 7 at
//! `x = 0.5`; its sides are told apart here by plain geometry (the x of tet centroids),
//! independently of `Mesh::check`'s away normals.

use cadapt::cavity::{Cavity, QualityRule, Rules, Veto};
use cadapt::geometry::analytic::AxisBox;
use cadapt::mesh::{fixtures, GeomEntity, Mesh, VertId};
use cadapt::metric::{Isotropic, MeshMetric};
use cadapt::ops::{
    best_edge_swap, collapse_edge, face_swap_2_3, relocate_vertex, split_edge, split_face,
    RelocateGoal,
};
use cadapt::slit::split_embedded;
use glam::DVec3;
use proptest::prelude::*;

fn centroid_x(m: &Mesh, t: cadapt::mesh::TetId) -> f64 {
    m.tet_points(t).iter().map(|p| p.x).sum::<f64>() / 4.0
}

/// Every tet using a vertex inside the plate lies on one side (x of its centroid), and all
/// such vertices of a tet agree; every plate triangle is a face of one tet.
fn sides_apart(m: &Mesh) -> Result<(), String> {
    let inside = |v: VertId| m.vert_class(v) == Some(GeomEntity::face(7));
    for v in m.verts().filter(|v| inside(*v)) {
        let sides: Vec<bool> = m
            .vert_tets(v)
            .iter()
            .map(|t| centroid_x(m, *t) > 0.5)
            .collect();
        if sides.iter().any(|s| *s != sides[0]) {
            return Err(format!("vertex {v} has tets on both sides"));
        }
    }
    for f in m.tris().filter(|f| m.tri_face(*f) == 7) {
        if m.tri_tets(f).len() != 1 {
            return Err(format!("plate triangle {f} is a face of two tets"));
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Splits, collapses, edge and face swaps, face splits, relocations and free moves of
    /// vertices near the plate, each applied when its builder and the cavity rules accept
    /// it, keep the mesh valid and the plate's sides apart.
    #[test]
    fn random_modifications_never_sew_a_slit(
        ops in prop::collection::vec(
            (0u8..8, any::<prop::sample::Index>(), any::<bool>(), prop::array::uniform3(-1.0f64..1.0)),
            1..80,
        )
    ) {
        let model = AxisBox::unit();
        let mut m = fixtures::kuhn_grid_with_plate(4);
        split_embedded(&mut m, None).unwrap();
        let src = Isotropic::new(0.2).unwrap();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        let vol: f64 = m.tets().map(|t| m.tet_volume(t)).sum();
        let rules = Rules { flat: 1e-9, max_length: f64::INFINITY, quality: QualityRule::Floor(0.0) };
        for (kind, pick, flip, jitter) in ops {
            // Edges near the plate, where sewing could happen.
            let edges: Vec<[VertId; 2]> = m
                .edges()
                .into_iter()
                .filter(|e| e.iter().any(|v| {
                    let x = m.coord(*v);
                    (x.x - 0.5).abs() <= 0.26 && (0.2..=0.8).contains(&x.y) && (0.2..=0.8).contains(&x.z)
                }))
                .collect();
            let [a, b] = edges[pick.index(edges.len())];
            let (a, b) = if flip { (b, a) } else { (a, b) };
            let cavity = match kind {
                0 => split_edge(&m, a, b, 0.5).ok_or(Veto::Topology("not an edge")),
                1 | 2 => collapse_edge(&m, a, b),
                3 => best_edge_swap(&m, &field, a, b).map(|s| s.cavity),
                4 | 5 => {
                    let third = m.edge_tets(a, b).iter().flat_map(|t| m.tet(*t)).filter(|v| *v != a && *v != b).min();
                    match third {
                        None => Err(Veto::Topology("not an edge")),
                        Some(c) if kind == 4 => face_swap_2_3(&m, [a, b, c]),
                        Some(c) => {
                            let w = [0.3, 0.3, 0.4];
                            let x = m.coord(a) * w[0] + m.coord(b) * w[1] + m.coord(c) * w[2];
                            split_face(&m, [a, b, c], x, w)
                        }
                    }
                }
                6 if m.vert_class(a).is_some_and(|e| e.dim == 3) => {
                    relocate_vertex(&m, &field, &model, a, RelocateGoal::WorstQuality)
                }
                _ if m.vert_class(a).is_some_and(|e| e.dim == 3) => {
                    // A free move of a region vertex by up to a cell, possibly across the plate.
                    let x = m.coord(a) + DVec3::from_array(jitter) * 0.25;
                    Ok(Cavity::move_vertex(&m, a, x, cadapt::mesh::NO_PARAMS))
                }
                _ => Err(Veto::Classification("only region vertices move here")),
            };
            let Ok(c) = cavity else { continue };
            if c.assess(&m, &field, &rules).is_err() {
                continue;
            }
            c.apply(&mut m, &mut field);
            let v = m.check();
            prop_assert!(v.is_empty(), "kind {}: {:?}", kind, &v[..v.len().min(4)]);
            if let Err(e) = sides_apart(&m) {
                prop_assert!(false, "kind {}: {}", kind, e);
            }
        }
        let vol2: f64 = m.tets().map(|t| m.tet_volume(t)).sum();
        prop_assert!((vol - vol2).abs() <= 1e-12);
    }
}
