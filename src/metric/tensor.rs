use glam::DVec3;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use thiserror::Error;

/// Why a tensor is not a valid metric.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MetricError {
    /// A component is NaN or infinite.
    #[error("metric has a non-finite component {0:?}")]
    NonFinite([f64; 6]),
    /// The tensor is not positive definite (smallest eigenvalue given, units⁻²).
    #[error("metric is not positive definite (smallest eigenvalue {min_eigenvalue:e})")]
    NotPositiveDefinite { min_eigenvalue: f64 },
    /// A full 3×3 tensor is not symmetric.
    #[error("metric tensor is not symmetric (|m_ij - m_ji| = {0:e})")]
    NotSymmetric(f64),
    /// A size is not a positive finite number.
    #[error("desired size {0} is not a positive finite number")]
    BadSize(f64),
}

/// A symmetric positive definite mesh metric tensor `T` (seed section 2.1), in model units⁻².
///
/// Stored as six numbers in the order MMG and the Medit `.sol` format use:
/// `[m11, m12, m22, m13, m23, m33]`. Invariant: SPD with finite components, enforced by every
/// constructor except [`Metric::from_components_unchecked`]. The desired length in direction
/// `e` (unit) is `h = 1 / sqrt(eᵀ T e)` (eq. 2); a vector `d` has metric length
/// `sqrt(dᵀ T d)`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Metric(pub [f64; 6]);

/// Eigen-decomposition of a metric: `T = Σ λ_i e_i e_iᵀ`, eigenvalues ascending.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MetricEigen {
    /// Eigenvalues `λ_1 ≤ λ_2 ≤ λ_3` (model units⁻²); `h_i = 1/sqrt(λ_i)`.
    pub values: [f64; 3],
    /// Orthonormal eigenvectors, `vectors[i]` for `values[i]`.
    pub vectors: [DVec3; 3],
}

impl MetricEigen {
    /// The transformation of eqs. 3-4 applied to a physical vector `d`: the coordinates of
    /// `d` in the eigenbasis scaled by `sqrt(λ_i)`. `|map(d)|² = dᵀ T d`, so `map` sends the
    /// metric's ellipsoid onto the unit sphere (seed Fig. 2).
    pub fn map(&self, d: DVec3) -> DVec3 {
        DVec3::new(
            self.values[0].sqrt() * self.vectors[0].dot(d),
            self.values[1].sqrt() * self.vectors[1].dot(d),
            self.values[2].sqrt() * self.vectors[2].dot(d),
        )
    }
    /// Desired sizes `h_i = 1/sqrt(λ_i)` along the eigenvectors, model units (descending).
    pub fn sizes(&self) -> [f64; 3] {
        self.values.map(|l| 1.0 / l.sqrt())
    }
    /// Rebuild the tensor from eigenpairs with eigenvalues transformed by `f`.
    pub(crate) fn rebuild(&self, f: impl Fn(f64) -> f64) -> Metric {
        let mut m = Matrix3::zeros();
        for i in 0..3 {
            let v = Vector3::new(self.vectors[i].x, self.vectors[i].y, self.vectors[i].z);
            m += v * v.transpose() * f(self.values[i]);
        }
        Metric::from_matrix_unchecked(&m)
    }
}

impl Metric {
    /// The identity metric: desired length 1 in every direction.
    pub const IDENTITY: Metric = Metric([1.0, 0.0, 1.0, 0.0, 0.0, 1.0]);

    /// A metric from `[m11, m12, m22, m13, m23, m33]`, checked to be finite and SPD.
    pub fn from_components(m: [f64; 6]) -> Result<Self, MetricError> {
        if m.iter().any(|x| !x.is_finite()) {
            return Err(MetricError::NonFinite(m));
        }
        let t = Metric(m);
        let min = t.eigen().values[0];
        let scale = m.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        if !(min > 1e-300 && min > scale * 1e-30) {
            return Err(MetricError::NotPositiveDefinite {
                min_eigenvalue: min,
            });
        }
        Ok(t)
    }

    /// A metric from components already known to be SPD (computed by this crate).
    pub const fn from_components_unchecked(m: [f64; 6]) -> Self {
        Metric(m)
    }

    /// A metric from a full row-major 3×3 tensor, checked symmetric (to 1e-10 relative),
    /// finite and SPD.
    pub fn from_full(m: [f64; 9]) -> Result<Self, MetricError> {
        let asym = [(1, 3), (2, 6), (5, 7)]
            .iter()
            .map(|&(a, b)| (m[a] - m[b]).abs())
            .fold(0.0f64, f64::max);
        let scale = m.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        if asym > 1e-10 * scale {
            return Err(MetricError::NotSymmetric(asym));
        }
        Self::from_components([m[0], m[1], m[4], m[2], m[5], m[8]])
    }

    /// The isotropic metric of desired size `h` (model units): `T = I / h²`.
    pub fn isotropic(h: f64) -> Result<Self, MetricError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(MetricError::BadSize(h));
        }
        let l = 1.0 / (h * h);
        Ok(Metric([l, 0.0, l, 0.0, 0.0, l]))
    }

    /// The metric with desired sizes `h[i]` (model units, positive) along the orthonormal
    /// directions `dirs[i]`: `T = Σ e_i e_iᵀ / h_i²` (eq. 17 squared).
    pub fn from_sizes(dirs: [DVec3; 3], h: [f64; 3]) -> Result<Self, MetricError> {
        for s in h {
            if !(s.is_finite() && s > 0.0) {
                return Err(MetricError::BadSize(s));
            }
        }
        let e = MetricEigen {
            values: h.map(|s| 1.0 / (s * s)),
            vectors: dirs,
        };
        Ok(e.rebuild(|l| l))
    }

    fn from_matrix_unchecked(m: &Matrix3<f64>) -> Self {
        Metric([
            m[(0, 0)],
            0.5 * (m[(0, 1)] + m[(1, 0)]),
            m[(1, 1)],
            0.5 * (m[(0, 2)] + m[(2, 0)]),
            0.5 * (m[(1, 2)] + m[(2, 1)]),
            m[(2, 2)],
        ])
    }

    /// The tensor as a nalgebra matrix.
    pub fn matrix(&self) -> Matrix3<f64> {
        let [a, b, c, d, e, f] = self.0;
        Matrix3::new(a, b, d, b, c, e, d, e, f)
    }

    /// `dᵀ T d` for a physical vector `d`: the squared metric length of `d` (dimensionless).
    #[inline]
    pub fn quad(&self, d: DVec3) -> f64 {
        let [a, b, c, e, f, g] = self.0;
        a * d.x * d.x
            + c * d.y * d.y
            + g * d.z * d.z
            + 2.0 * (b * d.x * d.y + e * d.x * d.z + f * d.y * d.z)
    }

    /// Metric length `sqrt(dᵀ T d)` of the physical vector `d` under this constant metric.
    #[inline]
    pub fn length(&self, d: DVec3) -> f64 {
        self.quad(d).sqrt()
    }

    /// Desired length `h(P, e)` along unit direction `e`, model units (eq. 2).
    pub fn desired_length(&self, e: DVec3) -> f64 {
        1.0 / self.quad(e.normalize()).sqrt()
    }

    /// Determinant of `T` (model units⁻⁶); `sqrt(det)` scales physical volume to metric volume.
    #[inline]
    pub fn det(&self) -> f64 {
        let [a, b, c, d, e, f] = self.0;
        a * (c * f - e * e) - b * (b * f - e * d) + d * (b * e - c * d)
    }

    /// Eigenvalues (ascending) and orthonormal eigenvectors.
    pub fn eigen(&self) -> MetricEigen {
        let se = SymmetricEigen::new(self.matrix());
        let mut idx = [0usize, 1, 2];
        idx.sort_by(|&i, &j| se.eigenvalues[i].total_cmp(&se.eigenvalues[j]));
        let col = |i: usize| {
            let c = se.eigenvectors.column(i);
            DVec3::new(c[0], c[1], c[2])
        };
        MetricEigen {
            values: idx.map(|i| se.eigenvalues[i]),
            vectors: idx.map(col),
        }
    }

    /// Aspect ratio `sqrt(λ_max / λ_min) ≥ 1` (ratio of largest to smallest desired size).
    pub fn aspect_ratio(&self) -> f64 {
        let v = self.eigen().values;
        (v[2] / v[0]).sqrt()
    }

    /// Matrix logarithm (symmetric, not SPD in general); the space of log-Euclidean means.
    pub fn log(&self) -> [f64; 6] {
        self.eigen().rebuild(f64::ln).0
    }

    /// Matrix exponential of a symmetric tensor: the inverse of [`Metric::log`].
    pub fn exp(log: [f64; 6]) -> Metric {
        Metric(log).eigen().rebuild(f64::exp)
    }

    /// Log-Euclidean mean `exp(Σ w_i log T_i) ` with weights `w_i` (need not sum to 1; they are
    /// normalized). SPD whenever the inputs are; used to give new vertices a metric from a
    /// discrete field.
    pub fn interpolate(items: &[(Metric, f64)]) -> Metric {
        let wsum: f64 = items.iter().map(|x| x.1).sum();
        let mut acc = [0.0; 6];
        for (m, w) in items {
            let l = m.log();
            for k in 0..6 {
                acc[k] += l[k] * w / wsum;
            }
        }
        Metric::exp(acc)
    }

    /// Intersection of two metrics: the largest metric ellipsoid inside both (smallest sizes
    /// in every direction), by simultaneous reduction. SPD.
    pub fn intersect(&self, other: &Metric) -> Metric {
        let e = self.eigen();
        let sqrt = e.rebuild(f64::sqrt).matrix();
        let inv_sqrt = e.rebuild(|l| 1.0 / l.sqrt()).matrix();
        let a = inv_sqrt * other.matrix() * inv_sqrt;
        let ae = Metric::from_matrix_unchecked(&a).eigen();
        let mid = ae.rebuild(|l| l.max(1.0)).matrix();
        Metric::from_matrix_unchecked(&(sqrt * mid * sqrt))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn aniso() -> Metric {
        let e0 = DVec3::new(1.0, 1.0, 0.0).normalize();
        let e1 = DVec3::new(-1.0, 1.0, 0.0).normalize();
        Metric::from_sizes([e0, e1, DVec3::Z], [0.01, 0.2, 0.5]).unwrap()
    }

    #[test]
    fn eigen_recovers_sizes_and_map_is_the_metric_norm() {
        let m = aniso();
        let e = m.eigen();
        let h = e.sizes();
        assert!(
            (h[0] - 0.5).abs() < 1e-12 && (h[2] - 0.01).abs() < 1e-14,
            "{h:?}"
        );
        let d = DVec3::new(0.3, -0.1, 0.7);
        assert!((e.map(d).length_squared() - m.quad(d)).abs() < 1e-9 * m.quad(d));
        assert!((m.aspect_ratio() - 50.0).abs() < 1e-9);
        assert!((m.det() - 1.0 / (0.01f64 * 0.2 * 0.5).powi(2)).abs() < 1e-6 * m.det());
    }

    #[test]
    fn desired_length_is_eq2() {
        let m = aniso();
        let e0 = DVec3::new(1.0, 1.0, 0.0);
        assert!((m.desired_length(e0) - 0.01).abs() < 1e-14);
    }

    #[test]
    fn non_spd_nan_and_asymmetric_are_refused() {
        assert!(matches!(
            Metric::from_components([1.0, 0.0, -1.0, 0.0, 0.0, 1.0]),
            Err(MetricError::NotPositiveDefinite { .. })
        ));
        assert!(matches!(
            Metric::from_components([f64::NAN, 0.0, 1.0, 0.0, 0.0, 1.0]),
            Err(MetricError::NonFinite(_))
        ));
        assert!(matches!(
            Metric::from_full([1.0, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]),
            Err(MetricError::NotSymmetric(_))
        ));
        assert!(Metric::isotropic(0.0).is_err());
    }

    #[test]
    fn log_exp_round_trip_and_interpolation_endpoints() {
        let m = aniso();
        let back = Metric::exp(m.log());
        for k in 0..6 {
            assert!((back.0[k] - m.0[k]).abs() < 1e-8 * m.0[0].abs());
        }
        let a = Metric::isotropic(0.1).unwrap();
        let b = Metric::isotropic(0.4).unwrap();
        let mid = Metric::interpolate(&[(a, 1.0), (b, 1.0)]);
        // Log-Euclidean mean of sizes 0.1 and 0.4 is the geometric mean 0.2.
        assert!((mid.desired_length(DVec3::X) - 0.2).abs() < 1e-12);
    }

    #[test]
    fn intersection_takes_smallest_size_per_direction() {
        let a = Metric::from_sizes([DVec3::X, DVec3::Y, DVec3::Z], [0.1, 1.0, 1.0]).unwrap();
        let b = Metric::from_sizes([DVec3::X, DVec3::Y, DVec3::Z], [1.0, 0.2, 1.0]).unwrap();
        let c = a.intersect(&b);
        assert!((c.desired_length(DVec3::X) - 0.1).abs() < 1e-12);
        assert!((c.desired_length(DVec3::Y) - 0.2).abs() < 1e-12);
        assert!((c.desired_length(DVec3::Z) - 1.0).abs() < 1e-12);
        let s = aniso().intersect(&aniso());
        for k in 0..6 {
            assert!((s.0[k] - aniso().0[k]).abs() < 1e-8 * aniso().0[0]);
        }
    }
}
