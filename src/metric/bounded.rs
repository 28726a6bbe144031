//! Size bounds on any metric source (`adapt --hmin`, `--hmax`, as MMG3D users expect): every
//! metric the source gives, at the input's vertices and at every new vertex, has its
//! eigenvalues clamped into `[1/h_max², 1/h_min²]` (model units⁻²), so no desired size, in any
//! direction, is below `h_min` or above `h_max`; the eigenvectors are kept.

use super::{Metric, MetricSource, SourceError};
use crate::mesh::Mesh;
use glam::DVec3;

/// Why the size bounds `h_min`, `h_max` (model units; None: unbounded) cannot be used,
/// naming them `{prefix}hmin` and `{prefix}hmax` (`--` on the command line): each given one
/// must be finite and positive, and `h_min` below `h_max`.
pub fn check_size_bounds(
    h_min: Option<f64>,
    h_max: Option<f64>,
    prefix: &str,
) -> Result<(), String> {
    for (name, h) in [("hmin", h_min), ("hmax", h_max)] {
        if let Some(h) = h {
            if !(h.is_finite() && h > 0.0) {
                return Err(format!(
                    "{prefix}{name} {h} must be a positive number of model units"
                ));
            }
        }
    }
    if let (Some(lo), Some(hi)) = (h_min, h_max) {
        if lo >= hi {
            return Err(format!("{prefix}hmin {lo} must be below {prefix}hmax {hi}"));
        }
    }
    Ok(())
}

/// Why gradation `beta` cannot be used, naming it `{prefix}hgrad`: it must be a finite
/// number above 1 ([`super::VertexField::graded`]).
pub fn check_gradation(beta: f64, prefix: &str) -> Result<(), String> {
    if beta.is_finite() && beta > 1.0 {
        Ok(())
    } else {
        Err(format!("{prefix}hgrad {beta} must be a number above 1"))
    }
}

/// A source whose desired sizes are bounded to `[h_min, h_max]` (model units). Either bound
/// may be absent (0 and infinity).
pub struct Bounded<'s> {
    inner: Box<dyn MetricSource + 's>,
    h_min: f64,
    h_max: f64,
}

impl<'s> Bounded<'s> {
    /// Bound `inner` to `[h_min, h_max]` (model units; None: unbounded on that side). Refused
    /// unless each given bound is finite and positive and `h_min < h_max`.
    pub fn new(
        inner: Box<dyn MetricSource + 's>,
        h_min: Option<f64>,
        h_max: Option<f64>,
    ) -> Result<Self, SourceError> {
        check_size_bounds(h_min, h_max, "--").map_err(|why| SourceError::BadSpec {
            spec: inner.describe(),
            why,
        })?;
        Ok(Bounded {
            h_min: h_min.unwrap_or(0.0),
            h_max: h_max.unwrap_or(f64::INFINITY),
            inner,
        })
    }

    /// `m` with its eigenvalues clamped into `[1/h_max², 1/h_min²]`; `m` itself when they
    /// are already inside.
    pub fn clamp(&self, m: Metric) -> Metric {
        let (lo, hi) = (
            1.0 / (self.h_max * self.h_max),
            1.0 / (self.h_min * self.h_min),
        );
        let e = m.eigen();
        if e.values.iter().all(|l| *l >= lo && *l <= hi) {
            return m;
        }
        e.rebuild(|l| l.clamp(lo, hi))
    }
}

impl MetricSource for Bounded<'_> {
    fn describe(&self) -> String {
        let mut s = self.inner.describe();
        if self.h_min > 0.0 {
            s += &format!(" --hmin {}", self.h_min);
        }
        if self.h_max.is_finite() {
            s += &format!(" --hmax {}", self.h_max);
        }
        s
    }
    fn vertex_metrics(&self, mesh: &Mesh) -> Result<Vec<Metric>, SourceError> {
        use rayon::prelude::*;
        let mut ms = self.inner.vertex_metrics(mesh)?;
        ms.par_iter_mut().for_each(|m| *m = self.clamp(*m));
        Ok(ms)
    }
    fn new_vertex(&self, x: DVec3, parents: &[(Metric, f64)]) -> Metric {
        self.clamp(self.inner.new_vertex(x, parents))
    }
    fn is_analytic(&self) -> bool {
        self.inner.is_analytic()
    }
    fn warnings(&self) -> Vec<String> {
        self.inner.warnings()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::{Isotropic, Shock};

    /// The desired sizes of `m` (model units), ascending.
    fn sizes(m: &Metric) -> [f64; 3] {
        let v = m.eigen().values;
        [v[2], v[1], v[0]].map(|l| 1.0 / l.sqrt())
    }

    #[test]
    fn sizes_are_clamped_and_directions_kept() {
        let shock = Box::new(Shock { t: 0.6 });
        let b = Bounded::new(shock, Some(0.01), Some(0.1)).unwrap();
        let x = DVec3::new(0.6, 0.0, 0.0);
        let raw = Shock { t: 0.6 };
        let (m0, m) = (
            crate::metric::AnalyticMetric::at(&raw, x),
            b.new_vertex(x, &[]),
        );
        // On the front: 0.00125 radially and 0.125 across, clamped to 0.01 and 0.1.
        let s0 = sizes(&m0);
        assert!(
            (s0[0] - 0.00125).abs() < 1e-9 && (s0[2] - 0.125).abs() < 1e-9,
            "{s0:?}"
        );
        let s = sizes(&m);
        assert!(
            (s[0] - 0.01).abs() < 1e-12 && (s[2] - 0.1).abs() < 1e-12,
            "{s:?}"
        );
        // The radial direction stays the finest.
        let r = x.normalize();
        assert!((m.desired_length(r) - 0.01).abs() < 1e-12);
        // A metric within the bounds is returned as it is.
        let iso = Bounded::new(Box::new(Isotropic::new(0.05).unwrap()), Some(0.01), None).unwrap();
        let m = iso.new_vertex(x, &[]);
        assert_eq!(
            m,
            crate::metric::AnalyticMetric::at(&Isotropic::new(0.05).unwrap(), x)
        );
        assert!(iso.describe().ends_with("--hmin 0.01"));
    }

    #[test]
    fn nonsense_bounds_are_refused() {
        let src = || Box::new(Isotropic::new(0.05).unwrap()) as Box<dyn MetricSource>;
        for (lo, hi) in [
            (Some(0.0), None),
            (None, Some(f64::NAN)),
            (Some(-1.0), None),
            (Some(0.2), Some(0.1)),
            (Some(0.1), Some(0.1)),
        ] {
            assert!(Bounded::new(src(), lo, hi).is_err(), "{lo:?} {hi:?}");
        }
    }
}
