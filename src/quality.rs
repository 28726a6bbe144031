//! Element quality in metric space: the mean ratio cubed η' of seed eq. 10.

use crate::mesh::{signed_volume, Mesh, TetId, TET_EDGES};
use crate::metric::Metric;
use glam::DVec3;

/// Mean ratio cubed of the tet `p` (physical positions) under the constant metric `m`
/// (eq. 10): `η' = 15552 V'² / (Σ l'ᵢ²)³` with `V' = V sqrt(det T)` and `l'ᵢ² = dᵢᵀ T dᵢ`.
///
/// 1 for a tet that is regular in metric space, 0 for a flat one. Returned with the sign of
/// the physical volume, so a negative value marks an inverted tet (its magnitude is the
/// quality the tet would have if it were turned over). Dimensionless.
#[inline]
pub fn mean_ratio_cubed(p: [DVec3; 4], m: &Metric) -> f64 {
    let v = signed_volume(p);
    let vm2 = v * v * m.det();
    let s: f64 = TET_EDGES.iter().map(|[a, b]| m.quad(p[*b] - p[*a])).sum();
    if s <= 0.0 {
        return 0.0;
    }
    let q = 15552.0 * vm2 / (s * s * s);
    if v < 0.0 {
        -q
    } else {
        q
    }
}

/// Which vertices of a tet are of highest aspect ratio (Remark 3), given the per-vertex
/// aspect ratios: ratios within 1e-9 relative of the highest count as tied, so the choice
/// does not hang on eigen-solver round-off. A NaN ratio is never among them.
#[inline]
pub fn most_anisotropic(aspect: [f64; 4]) -> [bool; 4] {
    let top = aspect.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    aspect.map(|a| a * (1.0 + 1e-9) >= top)
}

/// The vertex whose metric measures the tet at positions `p` (Remark 3), and η' in it: of
/// highest aspect ratio ([`most_anisotropic`]), and among tied vertices the one whose metric
/// gives the lowest η' (exactly equal values: by the metrics' components). η' thus does not
/// change when a tet's vertices are listed in another (even) order, and where tied metrics
/// give nearly the same η' neither does the value, whatever the round-off; the chosen vertex
/// (which the sliver analysis projects in) follows the order only where two tied metrics' η'
/// differ by round-off alone. Vertices on a wall under a wall-aligned metric tie with
/// differently oriented metrics; with ties to the first listed vertex, listing the tets of an
/// adapted cube_hole at 1:100 in another even order changed its share of η' > 0.1 from
/// 74.60 % to 74.02 % (measured at 9a7e012). Without a finite aspect ratio, the first
/// vertex.
#[inline]
fn measure(p: [DVec3; 4], metrics: [&Metric; 4], aspect: [f64; 4]) -> (usize, f64) {
    let tied = most_anisotropic(aspect);
    let mut best: Option<(usize, f64)> = None;
    for i in (0..4).filter(|i| tied[*i]) {
        // A metric equal to one already measured gives the same η' and the same order
        // (uniform and isotropic metrics tie at every vertex with equal tensors).
        if (0..i).any(|j| tied[j] && metrics[j].0 == metrics[i].0) {
            continue;
        }
        let q = mean_ratio_cubed(p, metrics[i]);
        let lower = best.is_none_or(|(b, qb)| {
            q.total_cmp(&qb)
                .then_with(|| by_components(metrics[i], metrics[b]))
                .is_lt()
        });
        if lower {
            best = Some((i, q));
        }
    }
    best.unwrap_or_else(|| (0, mean_ratio_cubed(p, metrics[0])))
}

/// Index (0..4) of the vertex whose metric measures the tet at positions `p` (see
/// [`eta`]).
#[inline]
pub fn measuring_vertex(p: [DVec3; 4], metrics: [&Metric; 4], aspect: [f64; 4]) -> usize {
    measure(p, metrics, aspect).0
}

/// A total order on metrics by their components, for metrics that give a tet the same η'
/// (a mirror-symmetric tet): the metric chosen then still follows the metrics, not the
/// vertex order.
fn by_components(a: &Metric, b: &Metric) -> std::cmp::Ordering {
    a.0.iter()
        .zip(&b.0)
        .map(|(x, y)| x.total_cmp(y))
        .find(|o| o.is_ne())
        .unwrap_or(std::cmp::Ordering::Equal)
}

/// η' (eq. 10, signed) of the tet at positions `p` with vertex metrics `metrics` of aspect
/// ratios `aspect`, in the metric of the vertex of highest aspect ratio (Remark 3); among
/// vertices tied for it, the lowest of their metrics' values, so η' does not depend on the
/// order the tet lists its vertices in (the rule and its reason: [`measuring_vertex`]'s
/// private core, `measure`).
#[inline]
pub fn eta(p: [DVec3; 4], metrics: [&Metric; 4], aspect: [f64; 4]) -> f64 {
    measure(p, metrics, aspect).1
}

/// η' of tet `t` of `mesh`, with `metrics` and `aspect` (from [`aspect_ratios`]) indexed by
/// vertex id, using the metric of highest aspect ratio among its vertices (Remark 3).
pub fn tet_quality(mesh: &Mesh, t: TetId, metrics: &[Metric], aspect: &[f64]) -> f64 {
    let tv = mesh.tet(t);
    eta(
        mesh.tet_points(t),
        tv.map(|v| &metrics[v.idx()]),
        tv.map(|v| aspect[v.idx()]),
    )
}

/// Aspect ratio of every metric (see [`Metric::aspect_ratio`]), in parallel.
pub fn aspect_ratios(metrics: &[Metric]) -> Vec<f64> {
    use rayon::prelude::*;
    metrics.par_iter().map(Metric::aspect_ratio).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn regular() -> [DVec3; 4] {
        [
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(1.0, -1.0, -1.0),
            DVec3::new(-1.0, 1.0, -1.0),
            DVec3::new(-1.0, -1.0, 1.0),
        ]
    }

    #[test]
    fn regular_tet_has_quality_one() {
        let mut p = regular();
        if signed_volume(p) < 0.0 {
            p.swap(2, 3);
        }
        let q = mean_ratio_cubed(p, &Metric::IDENTITY);
        assert!((q - 1.0).abs() < 1e-12, "{q}");
        let q = mean_ratio_cubed(p, &Metric::isotropic(0.01).unwrap());
        assert!((q - 1.0).abs() < 1e-12, "scale does not matter: {q}");
    }

    #[test]
    fn tet_regular_only_after_the_transformation_has_quality_one() {
        let mut p = regular();
        if signed_volume(p) < 0.0 {
            p.swap(2, 3);
        }
        // Stretch by 100 along x in physical space; a metric with size 100 along x maps it back.
        let q = p.map(|x| DVec3::new(100.0 * x.x, x.y, x.z));
        let m = Metric::from_sizes([DVec3::X, DVec3::Y, DVec3::Z], [100.0, 1.0, 1.0]).unwrap();
        assert!(mean_ratio_cubed(q, &Metric::IDENTITY) < 0.01);
        let eta = mean_ratio_cubed(q, &m);
        assert!((eta - 1.0).abs() < 1e-12, "{eta}");
    }

    #[test]
    fn flat_sliver_is_zero_and_inverted_is_negative() {
        let flat = [
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 1e-9),
        ];
        let q = mean_ratio_cubed(flat, &Metric::IDENTITY);
        assert!(q.abs() < 1e-15, "{q}");
        let mut p = regular();
        if signed_volume(p) > 0.0 {
            p.swap(2, 3);
        }
        assert!((mean_ratio_cubed(p, &Metric::IDENTITY) + 1.0).abs() < 1e-12);
    }

    #[test]
    fn eta_does_not_depend_on_the_order_a_tet_lists_its_vertices() {
        // Two vertices tie in aspect ratio (1:10) with differently oriented metrics, as
        // vertices on a wall under a wall-aligned metric do; the other two are isotropic.
        let p = [
            DVec3::ZERO,
            DVec3::X,
            DVec3::new(0.3, 1.0, 0.0),
            DVec3::new(0.2, 0.3, 1.0),
        ];
        let n = DVec3::new(1.0, 1.0, 0.0).normalize();
        let across = DVec3::new(1.0, -1.0, 0.0).normalize();
        let m = [
            Metric::from_sizes([DVec3::X, DVec3::Y, DVec3::Z], [0.1, 1.0, 1.0]).unwrap(),
            Metric::from_sizes([n, across, DVec3::Z], [0.1, 1.0, 1.0]).unwrap(),
            Metric::isotropic(1.0).unwrap(),
            Metric::isotropic(0.5).unwrap(),
        ];
        let aspect = m.map(|x| x.aspect_ratio());
        let eta = |order: [usize; 4]| {
            crate::metric::MeshMetric::quality_of(
                order.map(|i| p[i]),
                order.map(|i| &m[i]),
                order.map(|i| aspect[i]),
            )
        };
        let first = eta([0, 1, 2, 3]);
        // The even permutations: same tet, same orientation (equal up to the rounding of
        // the volume and the edge sum, which follow the order).
        for order in [
            [1, 2, 0, 3],
            [2, 0, 1, 3],
            [1, 0, 3, 2],
            [0, 3, 1, 2],
            [3, 1, 0, 2],
        ] {
            let q = eta(order);
            assert!(
                (q - first).abs() <= 1e-12 * first.abs(),
                "{order:?}: {q} {first}"
            );
        }
        // And the tie is real: each tied metric alone gives a different η'.
        assert!((mean_ratio_cubed(p, &m[0]) - mean_ratio_cubed(p, &m[1])).abs() > 1e-3);
    }

    #[test]
    fn kuhn_tet_has_closed_form_quality() {
        // Edges 1,1,1,√2,√2,√3: Σl² = 10, V = 1/6, η' = 15552/36/1000 = 0.432.
        let p = [DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::ONE];
        let q = mean_ratio_cubed(p, &Metric::IDENTITY).abs();
        assert!((q - 0.432).abs() < 1e-12, "{q}");
    }
}
