//! Sizes asked after the fact at places of the mesh: [`SizeSpots`].
//!
//! The chordal bound ([`super::Chordal`]) sizes the boundary from the faces' curvature, which
//! it samples; where a face's curvature peaks between its samples past what the sampling may
//! assume (a thin B-spline strip, a cone's tip), a boundary triangle of the adapted mesh can
//! still leave its face by more than the bound allows. The driver then measures that
//! triangle ([`crate::chord`]) and asks, around it, for the size that brings its chord within
//! the bound ([`crate::adapt`]'s chord feedback): a spot. A spot is isotropic, holds its size
//! within a radius of its centre (the triangle's vertices) and grows by
//! [`super::chordal::GROWTH`] per unit of distance beyond, as the chordal bound grades into
//! the volume. The field ([`super::MeshMetric`]) intersects every vertex's metric, and every
//! new vertex's, with the spots' sizes. Model units throughout.

use super::chordal::GROWTH;
use super::Metric;
use glam::DVec3;

/// One spot: `size` (model units) within `radius` of `centre`, growing by [`GROWTH`] per
/// unit of distance beyond.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SizeSpot {
    /// Its centre, model units.
    pub centre: DVec3,
    /// The radius within which it asks its size, model units.
    pub radius: f64,
    /// The size it asks, model units (positive).
    pub size: f64,
}

impl SizeSpot {
    /// The size this spot asks at `x`, model units.
    pub fn size_at(&self, x: DVec3) -> f64 {
        self.size + GROWTH * (x.distance(self.centre) - self.radius).max(0.0)
    }
}

/// The spots a field has been given, in the order given (the order changes no size).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SizeSpots {
    spots: Vec<SizeSpot>,
}

impl SizeSpots {
    /// Whether there is none.
    pub fn is_empty(&self) -> bool {
        self.spots.is_empty()
    }

    /// How many.
    pub fn len(&self) -> usize {
        self.spots.len()
    }

    /// Add `spot`. A spot whose size is not a positive finite number is ignored.
    pub fn push(&mut self, spot: SizeSpot) {
        if spot.size.is_finite() && spot.size > 0.0 && spot.radius.is_finite() {
            self.spots.push(spot);
        }
    }

    /// The smallest size any spot asks at `x`, model units; infinite with none.
    pub fn size_at(&self, x: DVec3) -> f64 {
        self.spots
            .iter()
            .map(|s| s.size_at(x))
            .fold(f64::INFINITY, f64::min)
    }

    /// `m` (a metric at `x`) intersected with the spots' size there: unchanged, bit for bit,
    /// where no spot asks less than `m`'s largest size.
    pub fn bound(&self, x: DVec3, m: Metric) -> Metric {
        let h = self.size_at(x);
        if !h.is_finite() {
            return m;
        }
        let largest = m.eigen().sizes().into_iter().fold(0.0, f64::max);
        if largest <= h {
            return m;
        }
        match Metric::isotropic(h) {
            Ok(s) => m.intersect(&s),
            Err(_) => m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spot_holds_its_size_within_its_radius_and_grows_beyond() {
        let mut spots = SizeSpots::default();
        assert_eq!(spots.size_at(DVec3::ZERO), f64::INFINITY);
        spots.push(SizeSpot {
            centre: DVec3::ZERO,
            radius: 0.1,
            size: 0.01,
        });
        spots.push(SizeSpot {
            centre: DVec3::X,
            radius: 0.0,
            size: f64::NAN,
        });
        assert_eq!(spots.len(), 1, "a NaN size is ignored");
        assert_eq!(spots.size_at(DVec3::new(0.05, 0.0, 0.0)), 0.01);
        let far = spots.size_at(DVec3::new(0.0, 1.1, 0.0));
        assert!((far - (0.01 + GROWTH)).abs() < 1e-12, "{far}");
        // Finer than the metric near it: the metric takes the spot's size in every
        // direction; far away, where the spot asks more, the metric is unchanged.
        let m = Metric::isotropic(0.1).unwrap();
        let near = spots.bound(DVec3::ZERO, m);
        for d in [DVec3::X, DVec3::Y, DVec3::Z] {
            assert!((1.0 / near.length(d) - 0.01).abs() < 1e-12);
        }
        let away = spots.bound(DVec3::new(5.0, 0.0, 0.0), m);
        assert_eq!(away, m);
        // Anisotropic: only the direction coarser than the spot is bounded.
        let aniso = Metric::from_sizes([DVec3::X, DVec3::Y, DVec3::Z], [0.001, 0.5, 0.5]).unwrap();
        let b = spots.bound(DVec3::ZERO, aniso);
        assert!((1.0 / b.length(DVec3::X) - 0.001).abs() < 1e-12);
        assert!((1.0 / b.length(DVec3::Y) - 0.01).abs() < 1e-12);
    }
}
