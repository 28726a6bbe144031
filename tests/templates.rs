//! Refinement on every marking pattern by both schemes, the face diagonals the templates
//! choose, the regular tet in one pass, random near-regular tets, and the seed's Fig. 29 test.

use cadapt::mesh::{fixtures, GeomEntity, Mesh, VertId, NO_PARAMS, TET_EDGES};
use cadapt::metric::{Isotropic, MeshMetric, Metric, MetricSource, VertexField};
use cadapt::quality::mean_ratio_cubed;
use cadapt::refine::{mark_edges, refine_edges, refine_edges_with, RefinePass, Scheme};
use glam::DVec3;

fn volume(m: &Mesh) -> f64 {
    m.tets().map(|t| m.tet_volume(t)).sum()
}

/// Refine `edges` of a copy of `base` under `src`; assert the result is valid.
fn refine_and_check(
    base: &Mesh,
    src: &dyn MetricSource,
    edges: &[[VertId; 2]],
    scheme: Scheme,
    what: &str,
) -> (Mesh, RefinePass) {
    let mut m = base.clone();
    let mut field = MeshMetric::new(src, &m).unwrap();
    let pass = refine_edges_with(&mut m, &mut field, edges, scheme);
    assert_eq!(pass.splits, edges.len(), "{what}");
    let v = m.check();
    assert!(v.is_empty(), "{what}: {v:?}");
    assert!(
        (volume(&m) - volume(base)).abs() < 1e-14 * volume(base).max(1.0),
        "{what}: volume changed"
    );
    assert!(
        m.tets().all(|t| m.tet_volume(t) > 0.0),
        "{what}: inverted tet"
    );
    // Every new edge ends at a vertex the pass reports as new.
    assert_eq!(pass.new_verts.len(), pass.splits + pass.interior_vertices);
    let old = base.edges();
    assert!(m
        .edges()
        .iter()
        .all(|e| old.binary_search(e).is_ok() || e.iter().any(|v| pass.new_verts.contains(v))));
    (m, pass)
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

fn subset(edges: &[[VertId; 2]], mask: u32) -> Vec<[VertId; 2]> {
    (0..edges.len())
        .filter(|k| mask & (1 << k) != 0)
        .map(|k| edges[k])
        .collect()
}

fn sorted_tets(m: &Mesh) -> Vec<[VertId; 4]> {
    let mut t: Vec<_> = m
        .tets()
        .map(|t| {
            let mut v = m.tet(t);
            v.sort_unstable();
            v
        })
        .collect();
    t.sort_unstable();
    t
}

/// A mesh of one tet at `p` (reordered to positive orientation), its vertices in region 1.
fn tet_mesh(p: [DVec3; 4]) -> Mesh {
    let mut m = Mesh::new();
    for x in p {
        m.add_vertex(x, Some(GeomEntity::region(1)), NO_PARAMS);
    }
    let mut v = [0, 1, 2, 3].map(VertId);
    if cadapt::mesh::signed_volume(p) < 0.0 {
        v.swap(2, 3);
    }
    m.add_tet(v, 1);
    m
}

fn regular_tet(side: f64) -> [DVec3; 4] {
    let h = side * (2.0f64 / 3.0).sqrt();
    [
        DVec3::ZERO,
        DVec3::new(side, 0.0, 0.0),
        DVec3::new(side / 2.0, side * 3f64.sqrt() / 2.0, 0.0),
        DVec3::new(side / 2.0, side * 3f64.sqrt() / 6.0, h),
    ]
}

/// Longest edge and worst η' of `m` in the metric of `field`.
fn figures(m: &Mesh, field: &MeshMetric) -> (f64, f64) {
    let lmax = m
        .edges()
        .iter()
        .map(|[a, b]| field.length(m, *a, *b))
        .fold(0.0, f64::max);
    let worst = m
        .tets()
        .map(|t| field.quality(m, m.tet(t)))
        .fold(f64::INFINITY, f64::min);
    (lmax, worst)
}

#[test]
fn all_64_patterns_on_one_tet() {
    let base = fixtures::one_tet();
    let edges = base.edges();
    let src = Isotropic::new(0.5).unwrap();
    let mut runs = 0;
    for mask in 1u32..64 {
        let marked = subset(&edges, mask);
        // Templates: the order of the marked edges does not matter.
        let (m, _) = refine_and_check(&base, &src, &marked, Scheme::Templates, "");
        for order in permutations(&marked) {
            let what = format!("mask {mask:06b} {order:?}");
            let (t, _) = refine_and_check(&base, &src, &order, Scheme::Templates, &what);
            assert_eq!(sorted_tets(&t), sorted_tets(&m), "{what}");
            let (b, _) = refine_and_check(&base, &src, &order, Scheme::Bisection, &what);
            assert!(b.n_tets() > marked.len());
            runs += 1;
        }
    }
    assert_eq!(runs, 1956, "every order of every pattern");
}

/// Whether `m` has an edge from `corner` to a new vertex on the segment `a`–`b`.
fn has_diagonal(m: &Mesh, base: &Mesh, corner: VertId, a: VertId, b: VertId) -> bool {
    let (pa, pb) = (base.coord(a), base.coord(b));
    m.edges().iter().any(|&[x, y]| {
        let other = if x == corner {
            y
        } else if y == corner {
            x
        } else {
            return false;
        };
        let p = m.coord(other);
        other.idx() >= base.n_verts()
            && (p - pa).cross(pb - pa).length() < 1e-12
            && (p - pa).dot(pb - p) > 0.0
    })
}

#[test]
fn all_511_patterns_on_two_tets_with_every_shared_face_diagonal() {
    let base = fixtures::two_tets();
    let edges = base.edges();
    assert_eq!(edges.len(), 9);
    let shared = [VertId(1), VertId(2), VertId(3)];
    let on_shared = |e: &[VertId; 2]| shared.contains(&e[0]) && shared.contains(&e[1]);
    // Uniform sizes (ties, broken by ids), then a larger size at each shared corner in turn,
    // which makes the diagonals to that corner the shorter ones in metric space.
    let fields: Vec<VertexField> = (0..4)
        .map(|k| {
            let sizes: Vec<f64> = (0..5)
                .map(|v| if v == k && k > 0 { 1.5 } else { 0.5 })
                .collect();
            VertexField::from_sizes("test", &sizes).unwrap()
        })
        .collect();
    let mut two_marked = 0;
    for mask in 1u32..512 {
        let marked = subset(&edges, mask);
        let (face, rest): (Vec<[VertId; 2]>, Vec<[VertId; 2]>) =
            marked.iter().partition(|e| on_shared(e));
        let mut seen = [false; 2];
        for src in &fields {
            let what = format!("mask {mask:09b}");
            let (m, _) = refine_and_check(&base, src, &marked, Scheme::Templates, &what);
            if face.len() == 2 {
                // Corner i shared by the marked edges, j and k the other two.
                let i = shared
                    .into_iter()
                    .find(|v| face.iter().all(|e| e.contains(v)))
                    .unwrap();
                let [j, k] = [0, 1].map(|n| shared.into_iter().filter(|v| *v != i).nth(n).unwrap());
                let to_j = has_diagonal(&m, &base, j, i, k);
                let to_k = has_diagonal(&m, &base, k, i, j);
                assert!(to_j != to_k, "{what}: exactly one diagonal");
                seen[usize::from(to_k)] = true;
            }
        }
        if face.len() == 2 {
            assert_eq!(
                seen,
                [true, true],
                "mask {mask:09b}: both diagonals reached"
            );
            two_marked += 1;
        }
        // Bisection: every order of the shared face's marked edges, with the others before,
        // after and around them.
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
                let what = format!("mask {mask:09b} {order:?}");
                refine_and_check(&base, &fields[0], &order, Scheme::Bisection, &what);
            }
        }
    }
    // 3 ways to pick the shared face's two marked edges, times the 2⁶ other patterns.
    assert_eq!(two_marked, 3 * 64);
}

#[test]
fn a_face_with_two_marked_edges_gets_the_shortest_diagonal() {
    // Triangle (0,0,0), (1,0,0), (0,2,0) of a tet; mark the two edges from (0,0,0).
    let base = tet_mesh([
        DVec3::ZERO,
        DVec3::X,
        DVec3::new(0.0, 2.0, 0.0),
        DVec3::new(0.2, 0.3, 1.0),
    ]);
    let src = Isotropic::new(0.1).unwrap();
    let marked = [[VertId(0), VertId(1)], [VertId(0), VertId(2)]];
    for scheme in [Scheme::Templates, Scheme::Bisection] {
        let field = MeshMetric::new(&src, &base).unwrap();
        let order = mark_edges(&base, &field, 0.0);
        let order: Vec<_> = order.into_iter().filter(|e| marked.contains(e)).collect();
        let (m, _) = refine_and_check(&base, &src, &order, scheme, "two marked edges");
        // Candidates: m02 = (0,1,0) to (1,0,0): √2; m01 = (0.5,0,0) to (0,2,0): √4.25.
        assert!(has_diagonal(&m, &base, VertId(1), VertId(0), VertId(2)));
        assert!(!has_diagonal(&m, &base, VertId(2), VertId(0), VertId(1)));
    }
}

#[test]
fn the_regular_tet_at_iso_half_is_done_in_one_pass() {
    // Every edge has metric length 2: the 1:8 template with the octahedron's shortest
    // diagonal (Fig. 28b) leaves four corner tets and four tets of five edges a/2 and one
    // a/√2, η' = 15552 V² / (Σl²)³ = 0.630, and every edge ≤ √2 in metric space.
    let base = tet_mesh(regular_tet(1.0));
    let src = Isotropic::new(0.5).unwrap();
    let mut m = base.clone();
    let mut field = MeshMetric::new(&src, &m).unwrap();
    let marked = mark_edges(&m, &field, 2f64.sqrt());
    assert_eq!(marked.len(), 6);
    let pass = refine_edges(&mut m, &mut field, &marked);
    assert!(m.check().is_empty());
    assert_eq!((pass.splits, pass.interior_vertices, m.n_tets()), (6, 0, 8));
    let (lmax, worst) = figures(&m, &field);
    assert!(lmax <= 2f64.sqrt() * (1.0 + 1e-12), "L'max {lmax}");
    assert!(
        worst >= 0.62 && (worst - 0.630).abs() < 5e-4,
        "worst η' {worst}"
    );

    // Bisection, for comparison, leaves the medians of the three-marked faces, √3 long, and
    // needs a second pass.
    let mut m = base.clone();
    let mut field = MeshMetric::new(&src, &m).unwrap();
    refine_edges_with(&mut m, &mut field, &marked, Scheme::Bisection);
    let (lmax, _) = figures(&m, &field);
    assert!((lmax - 3f64.sqrt()).abs() < 1e-9, "bisection L'max {lmax}");
    let again = mark_edges(&m, &field, 2f64.sqrt());
    refine_edges_with(&mut m, &mut field, &again, Scheme::Bisection);
    let (lmax, worst) = figures(&m, &field);
    assert!(lmax <= 2f64.sqrt() * (1.0 + 1e-12));
    assert_eq!(m.n_tets(), 18);
    assert!((worst - 0.1756).abs() < 1e-4, "bisection worst η' {worst}");
}

/// A deterministic generator of numbers in [0, 1) (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn vec(&mut self) -> DVec3 {
        DVec3::new(self.next(), self.next(), self.next()) * 2.0 - DVec3::ONE
    }
}

#[test]
fn random_near_regular_tets_refine_validly_in_every_pattern() {
    // Regular tets of side 1 with corners moved by up to 0.15, first with per-vertex sizes in
    // [0.35, 0.65], then with per-vertex anisotropic metrics (sizes in [0.3, 0.9], random
    // axes): every pattern stays valid; fully marked, one pass gives 8 tets. Under a metric
    // constant over the tet the shortest diagonal is the one from the longer edge's
    // mid-point, an acyclic rule, so twisted faces never meet; a varying anisotropic metric
    // makes them, and the interior vertex handles them.
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut interior = 0;
    let mut worst_full = f64::INFINITY;
    for trial in 0..40 {
        let p = regular_tet(1.0).map(|x| x + rng.vec() * 0.15);
        let base = tet_mesh(p);
        let src = if trial < 20 {
            let sizes: Vec<f64> = (0..4).map(|_| 0.35 + 0.3 * rng.next()).collect();
            VertexField::from_sizes("random", &sizes).unwrap()
        } else {
            let raw = (0..4)
                .map(|_| {
                    let a = rng.vec().normalize();
                    let b = a.any_orthonormal_vector();
                    let (t, c) = (rng.next() * std::f64::consts::TAU, a.cross(b));
                    let u = b * t.cos() + c * t.sin();
                    let h = [0.3, 0.3, 0.3].map(|x| x + 0.6 * rng.next());
                    Metric::from_sizes([a, u, a.cross(u)], h).unwrap().0
                })
                .collect();
            VertexField::new("random", raw).unwrap()
        };
        let edges = base.edges();
        for mask in 1u32..64 {
            let what = format!("trial {trial} mask {mask:06b}");
            let marked = subset(&edges, mask);
            let (m, pass) = refine_and_check(&base, &src, &marked, Scheme::Templates, &what);
            interior += pass.interior_vertices;
            if mask == 63 {
                assert_eq!(m.n_tets(), 8, "{what}");
            }
            if mask == 63 && trial < 20 {
                let mut m = base.clone();
                let mut field = MeshMetric::new(&src, &m).unwrap();
                refine_edges(&mut m, &mut field, &marked);
                worst_full = worst_full.min(figures(&m, &field).1);
            }
        }
    }
    assert!(interior > 0, "no twisted configuration met");
    // Near-regular under near-isotropic sizes: the 1:8 template keeps a fair shape (0.44 here).
    assert!(worst_full > 0.4, "worst η' of a 1:8 template {worst_full}");
}

#[test]
fn fig29_three_uniform_refinements_of_the_kuhn_cube() {
    // Seed Fig. 29: three uniform refinements of the 6-tet cube, creating the shortest
    // diagonal, bring the maximal edge length down to 1/8 and leave only tets similar to the
    // initial six.
    for scheme in [Scheme::Templates, Scheme::Bisection] {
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
            refine_edges_with(&mut m, &mut field, &marked, scheme);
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
            "{scheme:?}: {lmax} vs {}",
            lmax0 / 8.0
        );
        // Similar to a Kuhn tet: sorted edge lengths proportional to 1, 1, 1, √2, √2, √3.
        let want = [1.0, 1.0, 1.0, 2f64.sqrt(), 2f64.sqrt(), 3f64.sqrt()];
        for t in m.tets() {
            let p = m.tet_points(t);
            let mut l: Vec<f64> = TET_EDGES
                .iter()
                .map(|[a, b]| p[*a].distance(p[*b]))
                .collect();
            l.sort_by(f64::total_cmp);
            for (x, w) in l.iter().zip(want) {
                assert!((x / l[0] - w).abs() < 1e-9, "{scheme:?} tet {t}: {l:?}");
            }
            let q = mean_ratio_cubed(p, &Metric::IDENTITY);
            assert!((q - 0.432).abs() < 1e-9);
        }
    }
}
