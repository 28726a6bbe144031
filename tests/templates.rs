//! Edge-based subdivision (Fig. 25) on every marking pattern, and the seed's Fig. 29 test.

use cadapt::mesh::{fixtures, Mesh, VertId};
use cadapt::metric::{Isotropic, MeshMetric, Metric};
use cadapt::quality::mean_ratio_cubed;
use cadapt::refine::{mark_edges, refine_edges};

fn volume(m: &Mesh) -> f64 {
    m.tets().map(|t| m.tet_volume(t)).sum()
}

/// Refine `edges` of a copy of `base` in the given order; assert the result is valid.
fn refine_and_check(base: &Mesh, edges: &[[VertId; 2]], what: &str) -> Mesh {
    let src = Isotropic::new(0.5).unwrap();
    let mut m = base.clone();
    let mut field = MeshMetric::new(&src, &m).unwrap();
    let pass = refine_edges(&mut m, &mut field, edges);
    assert_eq!(pass.splits, edges.len(), "{what}");
    let v = m.check();
    assert!(v.is_empty(), "{what}: {v:?}");
    assert!(
        (volume(&m) - volume(base)).abs() < 1e-14,
        "{what}: volume changed"
    );
    assert!(
        m.tets().all(|t| m.tet_volume(t) > 0.0),
        "{what}: inverted tet"
    );
    m
}

fn permutations(items: &[[VertId; 2]]) -> Vec<Vec<[VertId; 2]>> {
    if items.len() <= 1 {
        return vec![items.to_vec()];
    }
    let mut out = Vec::new();
    for i in 0..items.len() {
        let mut rest = items.to_vec();
        let x = rest.remove(i);
        for mut p in permutations(&rest) {
            p.insert(0, x);
            out.push(p);
        }
    }
    out
}

#[test]
fn all_64_patterns_on_one_tet_in_every_order() {
    let base = fixtures::one_tet();
    let edges = base.edges();
    let mut runs = 0;
    for mask in 1u32..64 {
        let marked: Vec<[VertId; 2]> = (0..6)
            .filter(|k| mask & (1 << k) != 0)
            .map(|k| edges[k])
            .collect();
        for order in permutations(&marked) {
            let m = refine_and_check(&base, &order, &format!("mask {mask:06b} {order:?}"));
            // Each split of an edge used by the tets adds as many tets as it cuts.
            assert!(m.n_tets() > marked.len());
            runs += 1;
        }
    }
    assert_eq!(runs, 1956, "every order of every pattern");
}

#[test]
fn all_512_patterns_on_two_tets_with_every_shared_face_order() {
    let base = fixtures::two_tets();
    let edges = base.edges();
    assert_eq!(edges.len(), 9);
    let shared = [VertId(1), VertId(2), VertId(3)];
    let on_shared = |e: &[VertId; 2]| shared.contains(&e[0]) && shared.contains(&e[1]);
    for mask in 1u32..512 {
        let marked: Vec<[VertId; 2]> = (0..9)
            .filter(|k| mask & (1 << k) != 0)
            .map(|k| edges[k])
            .collect();
        let (face, rest): (Vec<_>, Vec<_>) = marked.iter().partition(|e| on_shared(e));
        // Every order of the shared face's marked edges (every diagonal choice on it), with
        // the other marked edges before, after and around them.
        for fo in permutations(&face) {
            for variant in 0..3 {
                let mut order: Vec<[VertId; 2]> = Vec::new();
                match variant {
                    0 => {
                        order.extend(&fo);
                        order.extend(&rest);
                    }
                    1 => {
                        order.extend(rest.iter().rev());
                        order.extend(&fo);
                    }
                    _ => {
                        let (h1, h2) = rest.split_at(rest.len() / 2);
                        order.extend(h1);
                        order.extend(&fo);
                        order.extend(h2);
                    }
                }
                refine_and_check(&base, &order, &format!("mask {mask:09b} {order:?}"));
            }
        }
    }
}

#[test]
fn a_face_with_two_marked_edges_gets_the_shortest_diagonal() {
    // Triangle (0,0,0), (1,0,0), (0,2,0) of a tet; mark the two edges from (0,0,0).
    let mut base = Mesh::new();
    let p = [
        glam::DVec3::ZERO,
        glam::DVec3::X,
        glam::DVec3::new(0.0, 2.0, 0.0),
        glam::DVec3::new(0.2, 0.3, 1.0),
    ];
    for x in p {
        base.add_vertex(x, Some(cadapt::mesh::GeomEntity::region(1)), [f64::NAN; 2]);
    }
    base.add_tet([VertId(0), VertId(1), VertId(2), VertId(3)], 1);
    let src = Isotropic::new(0.1).unwrap();
    let field = MeshMetric::new(&src, &base).unwrap();
    let all = mark_edges(&base, &field, 0.0);
    let marked: Vec<[VertId; 2]> = all
        .into_iter()
        .filter(|e| *e == [VertId(0), VertId(1)] || *e == [VertId(0), VertId(2)])
        .collect();
    let m = refine_and_check(&base, &marked, "two marked edges");
    // Candidates: m02 = (0,1,0) to (1,0,0): √2; m01 = (0.5,0,0) to (0,2,0): √4.25.
    let has = |a: glam::DVec3, b: glam::DVec3| {
        m.edges().iter().any(|[x, y]| {
            let (px, py) = (m.coord(*x), m.coord(*y));
            (px.distance(a) < 1e-12 && py.distance(b) < 1e-12)
                || (px.distance(b) < 1e-12 && py.distance(a) < 1e-12)
        })
    };
    assert!(has(glam::DVec3::new(0.0, 1.0, 0.0), glam::DVec3::X));
    assert!(!has(
        glam::DVec3::new(0.5, 0.0, 0.0),
        glam::DVec3::new(0.0, 2.0, 0.0)
    ));
}

#[test]
fn fig29_three_uniform_refinements_of_the_kuhn_cube() {
    // Seed Fig. 29: three uniform refinements of the 6-tet cube, creating the shortest
    // diagonal, bring the maximal edge length down to 1/8 and leave only tets similar to the
    // initial six.
    let mut m = fixtures::kuhn_cube();
    let src = Isotropic::new(1.0).unwrap();
    let mut field = MeshMetric::new(&src, &m).unwrap();
    let lmax0 = m
        .edges()
        .iter()
        .map(|[a, b]| m.coord(*a).distance(m.coord(*b)))
        .fold(0.0, f64::max);
    for _ in 0..3 {
        let marked = mark_edges(&m, &field, 0.0);
        refine_edges(&mut m, &mut field, &marked);
        assert!(m.check().is_empty());
    }
    assert_eq!(m.n_tets(), 6 * 512);
    let lmax = m
        .edges()
        .iter()
        .map(|[a, b]| m.coord(*a).distance(m.coord(*b)))
        .fold(0.0, f64::max);
    assert!(
        (lmax - lmax0 / 8.0).abs() < 1e-12,
        "{lmax} vs {}",
        lmax0 / 8.0
    );
    // Similar to a Kuhn tet: sorted edge lengths proportional to 1, 1, 1, √2, √2, √3.
    let want = [1.0, 1.0, 1.0, 2f64.sqrt(), 2f64.sqrt(), 3f64.sqrt()];
    for t in m.tets() {
        let p = m.tet_points(t);
        let mut l: Vec<f64> = cadapt::mesh::TET_EDGES
            .iter()
            .map(|[a, b]| p[*a].distance(p[*b]))
            .collect();
        l.sort_by(f64::total_cmp);
        for (x, w) in l.iter().zip(want) {
            assert!((x / l[0] - w).abs() < 1e-9, "tet {t}: {l:?}");
        }
        let q = mean_ratio_cubed(p, &Metric::IDENTITY);
        assert!((q - 0.432).abs() < 1e-9);
    }
}
