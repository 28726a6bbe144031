//! Property tests over random operation sequences and random metrics.

use cadapt::mesh::{fixtures, Mesh, TetId, VertId};
use cadapt::metric::{edge_length, metric_midpoint, Isotropic, MeshMetric, Metric};
use cadapt::ops::split_edge;
use cadapt::quality::mean_ratio_cubed;
use glam::DVec3;
use proptest::prelude::*;

/// A random SPD metric: sizes in [1e-3, 1] along a random rotation.
fn metric() -> impl Strategy<Value = Metric> {
    (
        prop::array::uniform3(-3.0f64..0.0),
        prop::array::uniform3(-1.0f64..1.0),
        0.0f64..std::f64::consts::TAU,
    )
        .prop_map(|(logh, axis, angle)| {
            let a = DVec3::from_array(axis);
            let a = if a.length() < 1e-3 {
                DVec3::Z
            } else {
                a.normalize()
            };
            let q = glam::DQuat::from_axis_angle(a, angle);
            let h = logh.map(|x| 10f64.powf(x));
            Metric::from_sizes([q * DVec3::X, q * DVec3::Y, q * DVec3::Z], h).unwrap()
        })
}

fn point() -> impl Strategy<Value = DVec3> {
    prop::array::uniform3(-1.0f64..1.0).prop_map(DVec3::from_array)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn interpolation_and_intersection_stay_spd(a in metric(), b in metric(), w in 0.0f64..1.0) {
        let i = Metric::interpolate(&[(a, w), (b, 1.0 - w + 1e-12)]);
        prop_assert!(Metric::from_components(i.0).is_ok());
        let x = a.intersect(&b);
        prop_assert!(Metric::from_components(x.0).is_ok());
        // The intersection asks for sizes no larger than either input in any direction.
        for d in [DVec3::X, DVec3::Y, DVec3::Z, DVec3::ONE.normalize()] {
            let hx = x.desired_length(d);
            prop_assert!(hx <= a.desired_length(d) * (1.0 + 1e-6));
            prop_assert!(hx <= b.desired_length(d) * (1.0 + 1e-6));
        }
    }

    #[test]
    fn edge_length_is_symmetric_bounded_and_split_additive(
        p in point(), q in point(), a in metric(), b in metric()
    ) {
        prop_assume!(p.distance(q) > 1e-6);
        let l = edge_length(p, q, &a, &b);
        prop_assert!((l - edge_length(q, p, &b, &a)).abs() <= 1e-12 * l);
        let (la, lb) = (a.length(q - p), b.length(q - p));
        prop_assert!(l >= la.min(lb) * (1.0 - 1e-12) && l <= la.max(lb) * (1.0 + 1e-12));
        // Along one direction the metric mid-point splits eq. 6 exactly in half when the
        // mid-point's metric is the one eq. 15's linear h implies; with isotropic ends it is.
        let ia = Metric::isotropic(1.0 / a.length(DVec3::X)).unwrap();
        let ib = Metric::isotropic(1.0 / b.length(DVec3::X)).unwrap();
        let c = metric_midpoint(p, q, &ia, &ib);
        let s = (c - p).length() / (q - p).length();
        let hc = (1.0 - s) / ia.length(DVec3::X) + s / ib.length(DVec3::X);
        let ic = Metric::isotropic(hc).unwrap();
        let whole = edge_length(p, q, &ia, &ib);
        let first = edge_length(p, c, &ia, &ic);
        prop_assert!((2.0 * first - whole).abs() <= 1e-9 * whole);
    }

    #[test]
    fn quality_is_invariant_under_the_metric_map(m in metric(), pts in prop::array::uniform4(point())) {
        // η' under metric T of a tet equals η' under the identity of the mapped tet.
        let e = m.eigen();
        let mapped = pts.map(|x| e.map(x));
        let q1 = mean_ratio_cubed(pts, &m);
        let q2 = mean_ratio_cubed(mapped, &Metric::IDENTITY);
        // To the eigen-decomposition's accuracy: with sizes down to 1e-3 the map's entries
        // reach 1e3 and the mapped points carry relative errors of about 1e-8 (a seed that
        // failed an absolute 1e-9 is kept in properties.proptest-regressions).
        prop_assert!(
            (q1.abs() - q2.abs()).abs() <= 1e-9 + 1e-7 * q1.abs().max(q2.abs()),
            "{} vs {}",
            q1,
            q2
        );
        prop_assert!(q1.abs() <= 1.0 + 1e-12);
    }

    #[test]
    fn random_remove_add_compact_keeps_structure(ops in prop::collection::vec((0usize..48, any::<bool>()), 1..60)) {
        let mut m = fixtures::kuhn_grid(2);
        m.clear_classification();
        let original: Vec<[VertId; 4]> = m.tets().map(|t| m.tet(t)).collect();
        let mut removed: Vec<[VertId; 4]> = Vec::new();
        for (i, re_add) in ops {
            let t = TetId::from_idx(i % m.tet_capacity());
            if m.is_tet_alive(t) {
                removed.push(m.tet(t));
                m.remove_tet(t);
            } else if re_add {
                if let Some(tv) = removed.pop() {
                    m.add_tet(tv, 1);
                }
            }
            assert_structure(&m);
        }
        let before: std::collections::BTreeSet<[VertId; 4]> = m.tets().map(|t| m.tet(t)).collect();
        let c = m.compact();
        assert_structure(&m);
        let after: std::collections::BTreeSet<[VertId; 4]> = m.tets().map(|t| m.tet(t)).collect();
        let mapped: std::collections::BTreeSet<[VertId; 4]> =
            before.iter().map(|tv| tv.map(|v| c.verts[v.idx()].unwrap())).collect();
        prop_assert_eq!(after, mapped);
        prop_assert_eq!(m.n_tets() + removed.len(), original.len());
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn random_split_sequences_keep_a_valid_classified_mesh(
        picks in prop::collection::vec((any::<prop::sample::Index>(), 0.05f64..0.95), 1..40)
    ) {
        let mut m = fixtures::two_tets();
        let src = Isotropic::new(0.3).unwrap();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        let vol: f64 = m.tets().map(|t| m.tet_volume(t)).sum();
        for (pick, s) in picks {
            let edges = m.edges();
            let [a, b] = edges[pick.index(edges.len())];
            let c = split_edge(&m, a, b, s).unwrap();
            prop_assert!(c.evaluate(&m, &field).is_valid());
            c.apply(&mut m, &mut field);
            let v = m.check();
            prop_assert!(v.is_empty(), "{:?}", v);
        }
        let vol2: f64 = m.tets().map(|t| m.tet_volume(t)).sum();
        prop_assert!((vol - vol2).abs() <= 1e-13);
        prop_assert_eq!(field.len(), m.vert_capacity());
    }
}

/// Adjacency agrees with the tets and live tets have positive volume.
fn assert_structure(m: &Mesh) {
    for t in m.tets() {
        for v in m.tet(t) {
            assert!(m.vert_tets(v).contains(&t));
        }
        assert!(m.tet_volume(t) > 0.0);
    }
    let total: usize = m.verts().map(|v| m.vert_tets(v).len()).sum();
    assert_eq!(total, 4 * m.n_tets());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Random sequences of splits, collapses, swaps and relocations, each applied only when
    /// its builder and the cavity rules accept it (and sometimes undone), keep a valid,
    /// conforming, classified mesh with the same volume, and every handle held to a removed
    /// vertex stays dead.
    #[test]
    fn random_modification_sequences_keep_a_valid_classified_mesh(
        ops in prop::collection::vec((0u8..8, any::<prop::sample::Index>(), any::<bool>()), 1..60)
    ) {
        use cadapt::cavity::{QualityRule, Rules};
        use cadapt::geometry::analytic::AxisBox;
        use cadapt::ops::{
            best_boundary_swap, best_edge_swap, collapse_edge, face_swap_2_3, relocate_vertex,
            split_face, RelocateGoal,
        };
        let model = AxisBox::unit();
        let mut m = fixtures::kuhn_grid(2);
        let src = Isotropic::new(0.3).unwrap();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        let vol: f64 = m.tets().map(|t| m.tet_volume(t)).sum();
        let rules = Rules { flat: 1e-6, max_length: f64::INFINITY, quality: QualityRule::Floor(0.0) };
        let mut dead = Vec::new();
        for (kind, pick, flip) in ops {
            let edges = m.edges();
            let [a, b] = edges[pick.index(edges.len())];
            let (a, b) = if flip { (b, a) } else { (a, b) };
            let cavity = match kind {
                0 => split_edge(&m, a, b, 0.5).ok_or(cadapt::cavity::Veto::Topology("not an edge")),
                1 | 4 => collapse_edge(&m, a, b),
                2 => best_edge_swap(&m, &field, a, b).map(|s| s.cavity),
                5 => best_boundary_swap(&m, &field, &model, a, b).map(|s| s.cavity),
                6 | 7 => {
                    // A face on the edge: the one through the lowest third vertex.
                    let third = m.edge_tets(a, b).iter().flat_map(|t| m.tet(*t)).filter(|v| *v != a && *v != b).min();
                    match third {
                        None => Err(cadapt::cavity::Veto::Topology("not an edge")),
                        Some(c) if kind == 6 => face_swap_2_3(&m, [a, b, c]),
                        Some(c) => {
                            let w = [0.3, 0.3, 0.4];
                            let x = m.coord(a) * w[0] + m.coord(b) * w[1] + m.coord(c) * w[2];
                            split_face(&m, [a, b, c], x, w)
                        }
                    }
                }
                _ => relocate_vertex(&m, &field, &model, a, RelocateGoal::WorstQuality),
            };
            let Ok(c) = cavity.and_then(|c| c.assess(&m, &field, &rules).map(|_| c)) else {
                continue;
            };
            let removed: Vec<_> = c.remove_verts.iter().map(|v| m.vert_handle(*v)).collect();
            let before = m.n_tets();
            let (_, undo) = c.apply_undoable(&mut m, &mut field);
            let v = m.check();
            prop_assert!(v.is_empty(), "kind {}: {:?}", kind, v);
            if kind == 4 {
                undo.undo(&mut m, &mut field);
                prop_assert_eq!(m.n_tets(), before);
                let v = m.check();
                prop_assert!(v.is_empty(), "undo: {:?}", v);
            } else {
                dead.extend(removed);
            }
            for h in &dead {
                prop_assert!(m.resolve_vert(*h).is_none());
            }
        }
        let vol2: f64 = m.tets().map(|t| m.tet_volume(t)).sum();
        prop_assert!((vol - vol2).abs() <= 1e-12);
    }
}
