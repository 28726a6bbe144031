//! Edge length in metric space (seed eqs. 5-6) and the metric mid-point (eq. 16).

use super::Metric;
use glam::DVec3;

/// `r ln r / (r - 1)`, continuous at `r = 1` (where it is 1).
fn log_ratio_factor(r: f64) -> f64 {
    let d = r - 1.0;
    if d.abs() < 1e-5 {
        1.0 + d / 2.0 - d * d / 6.0
    } else {
        r * r.ln() / d
    }
}

/// Metric length of edge `AB` by eq. 6: the desired length varies linearly along the edge
/// between `h(A, e)` and `h(B, e)`, each from the metric at that end (dimensionless).
///
/// Written with `la = |AB|/h(A,e)` and `lb = |AB|/h(B,e)`, eq. 6 is `la·r·ln r/(r−1)` with
/// `r = lb/la`, which reduces to `la` when both ends agree.
#[inline]
pub fn edge_length(a: DVec3, b: DVec3, ma: &Metric, mb: &Metric) -> f64 {
    let d = b - a;
    let la = ma.length(d);
    let lb = mb.length(d);
    if la <= 0.0 || lb <= 0.0 {
        return la.max(lb);
    }
    la * log_ratio_factor(lb / la)
}

/// Parameter `s` in `[0, 1]` of the metric mid-point of edge `AB` (eq. 16):
/// `x_c = a + s (b − a)` with `s = 1 / (1 + sqrt(h_B / h_A))`. Exact when `h` varies
/// linearly along the edge, as eq. 6 assumes.
#[inline]
pub fn midpoint_parameter(a: DVec3, b: DVec3, ma: &Metric, mb: &Metric) -> f64 {
    let d = b - a;
    let la = ma.length(d);
    let lb = mb.length(d);
    // h_B/h_A = la/lb.
    1.0 / (1.0 + (la / lb).sqrt())
}

/// Physical position of the metric mid-point of `AB` (eq. 16).
pub fn metric_midpoint(a: DVec3, b: DVec3, ma: &Metric, mb: &Metric) -> DVec3 {
    a + (b - a) * midpoint_parameter(a, b, ma, mb)
}

const GAUSS5: [(f64, f64); 5] = [
    (0.0, 0.568_888_888_888_888_9),
    (-0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
    (0.906_179_845_938_664, 0.236_926_885_056_189_1),
];

/// Metric length of `AB` by eq. 5, `∫ sqrt(dᵀ T(x) d) dt` along the edge, with the metric
/// field `field` evaluated at quadrature points: composite 5-point Gauss-Legendre on
/// `pieces` equal sub-intervals. Used for analytic fields and to validate eq. 6.
pub fn edge_length_quadrature(
    a: DVec3,
    b: DVec3,
    field: impl Fn(DVec3) -> Metric,
    pieces: usize,
) -> f64 {
    let d = b - a;
    let n = pieces.max(1);
    let w = 1.0 / n as f64;
    let mut sum = 0.0;
    for k in 0..n {
        let t0 = k as f64 * w;
        for (x, wt) in GAUSS5 {
            let t = t0 + 0.5 * w * (x + 1.0);
            sum += 0.5 * w * wt * field(a + d * t).length(d);
        }
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An isotropic field whose size varies linearly along x from `h0` at x=0 to `h1` at x=1.
    fn linear_h(h0: f64, h1: f64) -> impl Fn(DVec3) -> Metric {
        move |x: DVec3| Metric::isotropic(h0 + (h1 - h0) * x.x).unwrap()
    }

    #[test]
    fn eq6_equals_the_integral_when_h_is_linear() {
        for (h0, h1) in [(0.1, 0.1), (0.1, 0.3), (0.5, 0.01), (0.2, 0.2000001)] {
            let f = linear_h(h0, h1);
            let (a, b) = (DVec3::ZERO, DVec3::X);
            let l6 = edge_length(a, b, &f(a), &f(b));
            let l5 = edge_length_quadrature(a, b, &f, 64);
            assert!((l6 - l5).abs() < 1e-9 * l5, "h0={h0} h1={h1}: {l6} vs {l5}");
        }
    }

    #[test]
    fn eq6_for_constant_metric_is_metric_norm() {
        let m = Metric::isotropic(0.25).unwrap();
        let l = edge_length(DVec3::ZERO, DVec3::new(1.0, 0.0, 0.0), &m, &m);
        assert!((l - 4.0).abs() < 1e-14);
    }

    #[test]
    fn midpoint_halves_the_metric_length() {
        for (h0, h1) in [(0.1, 0.1), (0.1, 0.4), (0.7, 0.02)] {
            let f = linear_h(h0, h1);
            let (a, b) = (DVec3::ZERO, DVec3::X);
            let c = metric_midpoint(a, b, &f(a), &f(b));
            let whole = edge_length(a, b, &f(a), &f(b));
            let first = edge_length(a, c, &f(a), &f(c));
            let second = edge_length(c, b, &f(c), &f(b));
            assert!(
                (first - second).abs() < 1e-12 * whole,
                "{first} vs {second}"
            );
            assert!((first + second - whole).abs() < 1e-12 * whole);
        }
    }

    #[test]
    fn length_is_symmetric_in_its_ends() {
        let ma = Metric::isotropic(0.1).unwrap();
        let mb = Metric::isotropic(0.3).unwrap();
        let (a, b) = (DVec3::ZERO, DVec3::new(0.2, 0.1, 0.0));
        let l1 = edge_length(a, b, &ma, &mb);
        let l2 = edge_length(b, a, &mb, &ma);
        assert!((l1 - l2).abs() < 1e-14);
    }
}
