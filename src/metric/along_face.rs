//! The chordal bound graded along each curved face as well as away from it
//! ([`super::Chordal`]).
//!
//! The bound at a point takes the curvature at its foot on each face. Where a face's
//! curvature varies (a B-spline), a triangle whose vertices sit where the face is flat can
//! span a peak between them: wrenchnut's face 7 rises from 0.029 at one vertex to 0.069
//! at the foot of the triangle's centroid, and that triangle sagged twice what the bound
//! allows there while its edges all measured within `L_up` in their end points' metrics.
//! So each curved face is sampled on a dense grid inside its trim and along its edges, each
//! sample with the wall sizes its own principal curvatures ask, and the bound at `x` across
//! each direction is at most
//! `min_y (h(y) + GROWTH · |x − y|)` over the samples `y`: the size field is then
//! `GROWTH`-Lipschitz along the face too, and a vertex a few sizes from a peak already asks
//! for what the peak needs. The same grading keeps a point on a face's boundary (whose local
//! foot leaves the trim, so that the search takes a sample a grid cell away) near the sizes
//! of the face around it. Model units throughout.

use super::wall::{box_distance, grid_points};
use cadapt_geometry::{GeomEntity, GeometricModel};
use glam::DVec3;
use rayon::prelude::*;

/// Samples per parameter direction of a face's grid. 48² = 2,304 curvature evaluations per
/// curved face, on the pool; wrenchnut's 254-long face 7 gets a sample every 5.3 units along
/// it.
pub const ALONG_FACE_SAMPLES: usize = 48;

/// Samples per bounding edge of a face, evenly spaced in the edge's parameter: the points on
/// a face's boundary are where its grid is farthest from the mesh's vertices (on the model
/// edges), and where the bound's search falls back on a grid sample.
pub const BOUNDARY_SAMPLES: usize = 256;

/// The points of face `face`'s bounding edges, [`BOUNDARY_SAMPLES`] + 1 per edge, with their
/// parameters on the face (a seam edge's on one side); none of a degenerate edge, or where
/// the model cannot map the edge's parameter onto the face.
fn boundary_points(
    model: &dyn GeometricModel,
    face: GeomEntity,
) -> impl Iterator<Item = (DVec3, cadapt_geometry::Params)> + '_ {
    let edges = model.adjacent(face, 1).unwrap_or_default();
    edges
        .into_iter()
        .filter(|e| !model.is_degenerate(*e))
        .filter_map(|e| Some((e, model.range(e).ok()?[0])))
        .flat_map(move |(e, r)| {
            (0..=BOUNDARY_SAMPLES).filter_map(move |i| {
                let t = r[0] + (r[1] - r[0]) * i as f64 / BOUNDARY_SAMPLES as f64;
                let x = model.eval(e, [t, 0.0]).ok()?;
                let uv = model.reparam(e, t, face, None).ok()?;
                Some((x, uv))
            })
        })
}

/// Samples per cluster of a face's samples, at most.
const CLUSTER_SAMPLES: usize = 64;

/// A box of nearby samples: each in-trim grid or boundary point with the wall sizes its own
/// largest and smallest |principal curvature| ask (model units; the second at least the
/// first); the box around them and their smallest sizes.
struct Cluster {
    bbox: [DVec3; 2],
    min_h: [f64; 2],
    samples: Vec<([f64; 2], DVec3)>,
}

/// Split `samples` at the median of their box's longest side until each part holds at most
/// [`CLUSTER_SAMPLES`].
fn clusters(mut samples: Vec<([f64; 2], DVec3)>, out: &mut Vec<Cluster>) {
    let bbox = samples.iter().fold(
        [DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)],
        |b, s| [b[0].min(s.1), b[1].max(s.1)],
    );
    if samples.len() <= CLUSTER_SAMPLES {
        if samples.is_empty() {
            return;
        }
        let min_h = samples.iter().fold([f64::INFINITY; 2], |m, s| {
            [m[0].min(s.0[0]), m[1].min(s.0[1])]
        });
        out.push(Cluster {
            bbox,
            min_h,
            samples,
        });
        return;
    }
    let side = bbox[1] - bbox[0];
    let axis = if side.x >= side.y && side.x >= side.z {
        0
    } else if side.y >= side.z {
        1
    } else {
        2
    };
    samples.sort_by(|a, b| a.1[axis].total_cmp(&b.1[axis]));
    let upper = samples.split_off(samples.len() / 2);
    clusters(samples, out);
    clusters(upper, out);
}

/// One face's samples, in clusters.
struct FaceSamples {
    face: GeomEntity,
    clusters: Vec<Cluster>,
    /// The largest |principal curvature| the samples counted, 1 / model units.
    k_max: f64,
}

/// The curved faces' dense samples, in the order of the faces given to [`AlongFace::of`].
pub struct AlongFace {
    faces: Vec<FaceSamples>,
}

impl AlongFace {
    /// Sample each face of `faces`, given as `(face, k_cap)`, on an [`ALONG_FACE_SAMPLES`]²
    /// grid inside its trim and along its bounding edges. A sample's sizes are
    /// `size_at(k, k_dev)` (model units) across its largest and its smallest |principal
    /// curvature| `k`, each at most `k_cap`, with the deviation taken at the largest,
    /// `k_dev` (1 / model units; `k_cap` is what the bound's
    /// branch and bound assumes the face can ask, so that its lower bounds stay lower
    /// bounds). Samples where the curvature is undefined (a pole) or whose size is infinite
    /// are left out.
    pub fn of(
        model: &dyn GeometricModel,
        faces: &[(GeomEntity, f64)],
        size_at: impl Fn(f64, f64) -> f64 + Sync,
    ) -> Self {
        let mut faces: Vec<FaceSamples> = faces
            .par_iter()
            .map(|&(face, k_cap)| {
                let sample = |x: DVec3, uv: cadapt_geometry::Params| {
                    let k = model.curvature(face, uv).ok()?;
                    let (k0, k1) = (k[0].abs().min(k_cap), k[1].abs().min(k_cap));
                    let k = k0.max(k1);
                    // The relative deviation is the largest curvature's, as at the foot.
                    let h = [size_at(k, k), size_at(k0.min(k1), k)];
                    h[0].is_finite().then_some((h, x, k))
                };
                let mut all: Vec<([f64; 2], DVec3, f64)> =
                    grid_points(model, face, ALONG_FACE_SAMPLES)
                        .into_iter()
                        .filter_map(|(x, uv)| sample(x, uv))
                        .collect();
                all.extend(boundary_points(model, face).filter_map(|(x, uv)| sample(x, uv)));
                let mut cs = Vec::new();
                let k_max = all.iter().map(|s| s.2).fold(0.0, f64::max);
                clusters(all.into_iter().map(|(h, x, _)| (h, x)).collect(), &mut cs);
                FaceSamples {
                    face,
                    k_max,
                    clusters: cs,
                }
            })
            .collect();
        faces.sort_by_key(|f| f.face.tag);
        AlongFace { faces }
    }

    /// The largest |principal curvature| face `face`'s samples counted, 1 / model units (0
    /// for a face that was not sampled).
    pub fn largest_curvature(&self, face: GeomEntity) -> f64 {
        self.faces
            .binary_search_by_key(&face.tag, |f| f.face.tag)
            .map_or(0.0, |i| self.faces[i].k_max)
    }

    /// `min_y (h_i(y) + grow · |x − y|)` over the samples `y` of face `face`, for the sizes
    /// across the largest (`i` = 0) and the smallest (`i` = 1) curvature (model units;
    /// `grow` dimensionless), each at most its `cap`; `cap` for a face that was not sampled.
    /// A cluster of samples that can lower neither (its smallest sizes plus `grow` times its
    /// distance reach the smallest so far) is not measured, so that only the clusters near
    /// `x` and below the sizes asked at the foot are scanned (a cylinder's `h_1` is
    /// infinite and never asks for one).
    pub fn graded(&self, face: GeomEntity, x: DVec3, grow: f64, cap: [f64; 2]) -> [f64; 2] {
        let Ok(i) = self.faces.binary_search_by_key(&face.tag, |f| f.face.tag) else {
            return cap;
        };
        let mut best = cap;
        for c in &self.faces[i].clusters {
            let near = grow * box_distance(x, &c.bbox);
            if c.min_h[0] + near >= best[0] && c.min_h[1] + near >= best[1] {
                continue;
            }
            for &(h, y) in &c.samples {
                let g = grow * x.distance(y);
                best = [best[0].min(h[0] + g), best[1].min(h[1] + g)];
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One face's samples (each with a second size twice its first), clustered as `of` leaves
    /// them.
    fn along(samples: Vec<(f64, DVec3)>) -> AlongFace {
        let mut cs = Vec::new();
        clusters(
            samples
                .into_iter()
                .map(|(h, x)| ([h, 2.0 * h], x))
                .collect(),
            &mut cs,
        );
        AlongFace {
            faces: vec![FaceSamples {
                face: GeomEntity::face(1),
                clusters: cs,
                k_max: 1.0,
            }],
        }
    }

    #[test]
    fn a_peak_a_few_sizes_away_bounds_the_size_by_its_own_plus_the_growth() {
        let a = along(vec![
            (4.0, DVec3::ZERO),
            (1.0, DVec3::new(3.0, 0.0, 0.0)),
            (4.0, DVec3::new(6.0, 0.0, 0.0)),
        ]);
        let g = a.graded(GeomEntity::face(1), DVec3::ZERO, 0.3, [4.0, 8.0]);
        assert!((g[0] - 1.9).abs() < 1e-12, "{g:?}");
        assert!((g[1] - 2.9).abs() < 1e-12, "{g:?}");
        // Past its reach the peak changes nothing.
        let far = a.graded(
            GeomEntity::face(1),
            DVec3::new(-20.0, 0.0, 0.0),
            0.3,
            [4.0, 8.0],
        );
        assert_eq!(far, [4.0, 8.0]);
    }

    #[test]
    fn clusters_find_what_a_scan_of_every_sample_finds() {
        // 500 samples on a helix, sizes varying along it: the clustered search gives the
        // minimum over all of them, from points near and far.
        let pts: Vec<(f64, DVec3)> = (0..500)
            .map(|i| {
                let t = i as f64 * 0.05;
                (
                    1.0 + 0.5 * (3.0 * t).sin(),
                    DVec3::new(t.cos() * 4.0, t.sin() * 4.0, 0.3 * t),
                )
            })
            .collect();
        let a = along(pts.clone());
        assert!(a.faces[0].clusters.len() > 1);
        for x in [
            DVec3::ZERO,
            DVec3::new(5.0, 1.0, 2.0),
            DVec3::new(-30.0, 4.0, 9.0),
        ] {
            let want = pts
                .iter()
                .map(|(h, y)| h + 0.3 * x.distance(*y))
                .fold(10.0, f64::min);
            let got = a.graded(GeomEntity::face(1), x, 0.3, [10.0, 20.0]);
            assert!((got[0] - want).abs() < 1e-12, "{x}: {got:?} {want}");
            let want = pts
                .iter()
                .map(|(h, y)| 2.0 * h + 0.3 * x.distance(*y))
                .fold(20.0, f64::min);
            assert!((got[1] - want).abs() < 1e-12, "{x}: {got:?} {want}");
        }
    }

    #[test]
    fn a_face_that_was_not_sampled_gives_the_cap() {
        let a = along(vec![(1.0, DVec3::ZERO)]);
        assert_eq!(
            a.graded(GeomEntity::face(2), DVec3::ZERO, 0.3, [7.0, 9.0]),
            [7.0, 9.0]
        );
    }
}
