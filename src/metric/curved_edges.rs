//! Curved model edges for the chordal bound ([`super::Chordal`]): a mesh segment on a model
//! edge is a chord of the edge's curve, and the curve can bend more than the faces it bounds
//! (Zylkopf's edge 13 bends at 0.58 per unit on a face whose largest curvature is 0.33, and
//! its segments cut 1.10 × the bound the face alone asked for). Each edge is sampled along
//! its parameter; a point near it gets, along the edge's tangent, the size whose chord keeps
//! the bound. Model units throughout.

use cadapt_geometry::{GeomEntity, GeometricModel};
use glam::DVec3;

/// Samples per edge, evenly spaced in its parameter.
const EDGE_SAMPLES: usize = 64;

/// One sample of a curved edge.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeSample {
    /// The point on the edge, model units.
    pub point: DVec3,
    /// The unit tangent there.
    pub tangent: DVec3,
    /// The curve's curvature there, 1 / model units: the largest of this sample's and its
    /// two neighbours' (a peak between samples is not missed by less than that).
    pub curvature: f64,
    /// The curvature the bound's relative deviation is taken at, 1 / model units: the
    /// largest of [`EdgeSample::curvature`] and the edge's faces' largest |principal
    /// curvature| there, as `check` measures a segment against the face it bounds.
    pub deviation_curvature: f64,
}

/// One curved edge: its samples, the box around them, their largest curvature and the
/// largest distance between consecutive samples (model units).
struct CurvedEdge {
    samples: Vec<EdgeSample>,
    bbox: [DVec3; 2],
    max_curvature: f64,
    max_deviation_curvature: f64,
    spacing: f64,
}

/// The model's curved edges (those whose sampled curvature times the model's size passes
/// 1e-6: straight ones ask for nothing).
pub struct CurvedEdges {
    edges: Vec<CurvedEdge>,
}

/// The curvature `|r' × r''| / |r'|³` of edge `e` at `t`, with `r''` by central differences
/// of the first derivative (one-sided at the ends of `range`); None where the model cannot
/// say or the tangent vanishes.
fn curvature_at(
    model: &dyn GeometricModel,
    e: GeomEntity,
    t: f64,
    range: [f64; 2],
) -> Option<(DVec3, f64)> {
    let d = |s: f64| model.first_derivative(e, [s, 0.0]).ok().map(|d| d[0]);
    let step = 1e-4 * (range[1] - range[0]);
    let (a, b) = ((t - step).max(range[0]), (t + step).min(range[1]));
    let (d1, da, db) = (d(t)?, d(a)?, d(b)?);
    let speed = d1.length();
    if !(speed > 0.0 && b > a) {
        return None;
    }
    let d2 = (db - da) / (b - a);
    let k = d1.cross(d2).length() / (speed * speed * speed);
    k.is_finite().then_some((d1 / speed, k))
}

impl CurvedEdges {
    /// Sample every non-degenerate edge of `model` but those bounding a face of `kept` (the
    /// mesh keeps them as they are); `model_size` (model units) sets what counts as straight.
    /// `faces` are the curved faces with the largest curvature each may count (1 / model
    /// units; a singular point's can be without bound) for [`EdgeSample::deviation_curvature`];
    /// other faces count as flat.
    pub fn of(
        model: &dyn GeometricModel,
        model_size: f64,
        kept: &[GeomEntity],
        faces: &[(GeomEntity, f64)],
    ) -> Self {
        let mut edges = Vec::new();
        for e in model.entities(1) {
            if model.is_degenerate(e) {
                continue;
            }
            let next_to_kept = model
                .adjacent(e, 2)
                .map(|fs| fs.iter().any(|f| kept.contains(f)))
                .unwrap_or(false);
            if next_to_kept {
                continue;
            }
            let Ok(r) = model.range(e) else {
                continue;
            };
            let range = r[0];
            if range[1] <= range[0] || !range.iter().all(|x| x.is_finite()) {
                continue;
            }
            let bounded: Vec<(GeomEntity, f64)> = model
                .adjacent(e, 2)
                .unwrap_or_default()
                .into_iter()
                .filter_map(|f| faces.iter().find(|c| c.0 == f).copied())
                .collect();
            let raw: Vec<(DVec3, DVec3, f64, f64)> = (0..=EDGE_SAMPLES)
                .filter_map(|i| {
                    let t = range[0] + (range[1] - range[0]) * i as f64 / EDGE_SAMPLES as f64;
                    let p = model.eval(e, [t, 0.0]).ok()?;
                    let (tangent, k) = curvature_at(model, e, t, range)?;
                    let k_faces = bounded
                        .iter()
                        .filter_map(|&(f, cap)| {
                            let uv = model.reparam(e, t, f, None).ok()?;
                            let c = model.curvature(f, uv).ok()?;
                            Some(c[0].abs().max(c[1].abs()).min(cap))
                        })
                        .fold(0.0, f64::max);
                    Some((p, tangent, k, k_faces))
                })
                .collect();
            if raw.len() < 2 {
                continue;
            }
            let samples: Vec<EdgeSample> = (0..raw.len())
                .map(|i| {
                    let lo = i.saturating_sub(1);
                    let hi = (i + 1).min(raw.len() - 1);
                    let curvature = raw[lo..=hi].iter().map(|s| s.2).fold(0.0, f64::max);
                    EdgeSample {
                        point: raw[i].0,
                        tangent: raw[i].1,
                        curvature,
                        deviation_curvature: raw[lo..=hi]
                            .iter()
                            .map(|s| s.3)
                            .fold(curvature, f64::max),
                    }
                })
                .collect();
            let max_curvature = samples.iter().map(|s| s.curvature).fold(0.0, f64::max);
            if max_curvature * model_size <= 1e-6 {
                continue;
            }
            let max_deviation_curvature = samples
                .iter()
                .map(|s| s.deviation_curvature)
                .fold(0.0, f64::max);
            let spacing = samples
                .windows(2)
                .map(|w| w[0].point.distance(w[1].point))
                .fold(0.0, f64::max);
            let bbox = samples.iter().fold(
                [DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)],
                |b, s| [b[0].min(s.point), b[1].max(s.point)],
            );
            edges.push(CurvedEdge {
                samples,
                bbox,
                max_curvature,
                max_deviation_curvature,
                spacing,
            });
        }
        CurvedEdges { edges }
    }

    /// Whether no model edge is curved (the bound asks nothing along edges).
    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }

    /// Branch and bound over the curved edges near `x`, as [`super::CurvedFaces::search`]
    /// over faces: an edge whose `lower(largest curvature, largest deviation curvature,
    /// distance to its box)` is not below
    /// `cap` is skipped; otherwise `visit(sample nearest x, distance)` is called, the distance
    /// less half the sample spacing (so at most the true one), and `cap` becomes what it
    /// returns. Returns the final `cap`.
    pub fn search(
        &self,
        x: DVec3,
        lower: impl Fn(f64, f64, f64) -> f64,
        mut cap: f64,
        mut visit: impl FnMut(&EdgeSample, f64) -> f64,
    ) -> f64 {
        for e in &self.edges {
            let d_box = super::wall::box_distance(x, &e.bbox);
            if lower(e.max_curvature, e.max_deviation_curvature, d_box) >= cap {
                continue;
            }
            let Some(s) = e.samples.iter().min_by(|a, b| {
                a.point
                    .distance_squared(x)
                    .total_cmp(&b.point.distance_squared(x))
            }) else {
                continue;
            };
            let d = (s.point.distance(x) - 0.5 * e.spacing).max(0.0);
            cap = cap.min(visit(s, d));
        }
        cap
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cadapt_geometry::occt::OccModel;

    #[test]
    fn a_circle_of_radius_a_quarter_has_curvature_four_and_a_straight_edge_is_left_out() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/models/cube_hole/cube_hole.step"
        );
        let model = OccModel::load(std::path::Path::new(path)).unwrap();
        let edges = CurvedEdges::of(&model, 3f64.sqrt(), &[], &[]);
        // The hole's two rims (each one closed edge, or split in two): all curved, and no
        // edge of the cube.
        assert!(!edges.edges.is_empty());
        for e in &edges.edges {
            assert!((e.max_curvature - 4.0).abs() < 1e-3, "{}", e.max_curvature);
            for s in &e.samples {
                assert!((s.curvature - 4.0).abs() < 1e-3, "{s:?}");
                assert!((s.tangent.length() - 1.0).abs() < 1e-9);
            }
        }
        let on_rim = edges.edges[0].samples[10].point;
        // Every edge is visited (the lower bound is 0); the nearest sample of the rim the
        // point lies on is the point itself, at distance 0.
        let mut seen: Vec<(DVec3, f64)> = Vec::new();
        edges.search(
            on_rim,
            |_, _, _| 0.0,
            f64::INFINITY,
            |s, d| {
                seen.push((s.point, d));
                1.0
            },
        );
        assert_eq!(seen.len(), edges.edges.len());
        assert!(seen
            .iter()
            .any(|(p, d)| p.distance(on_rim) < 1e-12 && *d == 0.0));
    }
}
