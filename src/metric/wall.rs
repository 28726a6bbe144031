//! An analytic anisotropic metric aligned to the curved walls of a CAD model
//! (`wall:HN,HT,W[,HF]`):
//! fine across the wall, coarse along it, the "strongly anisotropic metric aligned to the
//! wall of a curved model" of issue 8's snapping and benchmark cases.
//!
//! At a physical point `x` let `p` be the closest point of the model's non-planar faces
//! (found through [`GeometricModel::closest_point`], trimmed faces included), `d = |x − p|`
//! and `n` that face's unit normal at `p`. The metric is
//!
//! ```text
//! T(x) = I / h_t(d)² + (1 / h_n(d)² − 1 / h_t(d)²) n nᵀ,
//! h_n(d) = HF − (HF − HN) exp(−3 d / W),    h_t(d) = HF − (HF − HT) exp(−3 d / W)
//! ```
//!
//! so the desired size is `HN` along the normal and `HT` along the wall on the wall, and both
//! grow smoothly (C∞ in `d`) to within 5 % of the far-field size `HF` at `d = W`. Without `HF`
//! it is `HT`: the tangential size is then `HT` everywhere (the three-number form). A far
//! field coarser than the wall's tangential size is what a boundary layer within the
//! curvature limit (`HT² ≤ 2 R HN`, ARCHITECTURE's "The curvature limit") needs, so that the
//! fine tangential size stays near the wall. Lengths are model units. Being analytic, it is
//! re-evaluated exactly at every new vertex.

use super::{AnalyticMetric, Metric, SourceError, SIZE_RANGE};
use cadapt_geometry::{GeomEntity, GeometricModel};
use glam::DVec3;

/// A model's non-planar faces, and the nearest point of them to any point: what the wall
/// metric follows and what the chordal bound ([`super::Chordal`]) measures curvature on.
pub struct CurvedFaces<'m> {
    model: &'m dyn GeometricModel,
    /// The non-planar faces with their bounding boxes `[min, max]`, model units.
    walls: Vec<(GeomEntity, [DVec3; 2])>,
    /// Each wall's largest |principal curvature| sampled on a grid, 1 / model units.
    wall_curvature: Vec<f64>,
    /// Each wall's points on a [`HINT_SAMPLES`]² grid of its parameter range that lie inside
    /// its trim, with their parameters: the start of a projection near them, and the
    /// stand-in foot where the local one leaves the trim (model units).
    wall_samples: Vec<Vec<(DVec3, cadapt_geometry::Params)>>,
    /// The largest |principal curvature| sampled on the walls, 1 / model units.
    max_curvature: f64,
}

/// The wall-aligned metric of the module documentation, over a borrowed model.
pub struct WallMetric<'m> {
    faces: CurvedFaces<'m>,
    hn: f64,
    ht: f64,
    hf: f64,
    w: f64,
}

/// The closest point of a set of faces, for [`CurvedFaces::nearest_point`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FacePoint {
    /// The face.
    pub face: GeomEntity,
    /// The closest point on it, model units.
    pub point: DVec3,
    /// Its parameters on the face.
    pub params: cadapt_geometry::Params,
    /// Distance from the query point, model units.
    pub distance: f64,
    /// The face's largest |principal curvature| sampled on a grid, 1 / model units (a
    /// point's own curvature may pass it where the grid missed a peak).
    pub sampled_curvature: f64,
}

/// Where the nearest wall is, for [`WallMetric::nearest_wall`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallFoot {
    /// The face.
    pub face: GeomEntity,
    /// The closest point on it, model units.
    pub point: DVec3,
    /// The face's unit normal there (its own orientation).
    pub normal: DVec3,
    /// Distance from the query point, model units.
    pub distance: f64,
    /// The closest point's parameters on the face.
    pub params: cadapt_geometry::Params,
}

/// Samples per parameter direction when deciding whether a face is planar.
const PLANARITY_SAMPLES: usize = 5;

/// Samples per parameter direction of a wall's grid of projection starts: Newton from the
/// nearest of them instead of OCCT's own grid search per projection.
const HINT_SAMPLES: usize = 12;

impl<'m> WallMetric<'m> {
    /// The metric of sizes `hn` (normal, at the wall) and `ht` (tangential, and both
    /// directions far from the wall) with growth distance `w`, all model units, over
    /// `model`'s non-planar faces. Requires `0 < hn ≤ ht` in [`SIZE_RANGE`], `w > 0`, and at
    /// least one face whose principal curvatures, sampled on a 5 × 5 grid of its parameter
    /// range, are not all below `1e-9 / size` (size: the model's bounding-box diagonal).
    pub fn new(
        model: &'m dyn GeometricModel,
        hn: f64,
        ht: f64,
        w: f64,
    ) -> Result<Self, SourceError> {
        Self::with_far_field(model, hn, ht, w, ht)
    }

    /// [`WallMetric::new`] with a far-field size `hf ≥ ht` (model units) that both desired
    /// sizes grow to away from the wall (see the module documentation).
    pub fn with_far_field(
        model: &'m dyn GeometricModel,
        hn: f64,
        ht: f64,
        w: f64,
        hf: f64,
    ) -> Result<Self, SourceError> {
        let spec = if hf == ht {
            format!("wall:{hn},{ht},{w}")
        } else {
            format!("wall:{hn},{ht},{w},{hf}")
        };
        let bad = |why: String| SourceError::BadSpec {
            spec: spec.clone(),
            why,
        };
        if !(hn.is_finite() && ht.is_finite() && w.is_finite() && hn > 0.0 && w > 0.0) {
            return Err(bad("HN, HT and W must be positive numbers".into()));
        }
        if hn > ht {
            return Err(bad(format!(
                "the normal size HN = {hn} is larger than the tangential size HT = {ht}"
            )));
        }
        if !(hf.is_finite() && hf >= ht) {
            return Err(bad(format!(
                "the far-field size HF = {hf} is smaller than the tangential size HT = {ht}"
            )));
        }
        if hn < SIZE_RANGE.0 || hf > SIZE_RANGE.1 {
            return Err(bad(format!(
                "sizes outside {:e}..{:e} model units",
                SIZE_RANGE.0, SIZE_RANGE.1
            )));
        }
        let faces = CurvedFaces::of(model).map_err(|e| bad(format!("the model: {e}")))?;
        if faces.walls.is_empty() {
            return Err(bad(
                "the model has no curved face to align the metric to".into()
            ));
        }
        Ok(WallMetric {
            faces,
            hn,
            ht,
            hf,
            w,
        })
    }
}

impl<'m> CurvedFaces<'m> {
    /// The faces of `model` whose principal curvatures, sampled on a 5 × 5 grid of their
    /// parameter range, are not all below `1e-9 / size` (size: the model's bounding-box
    /// diagonal); degenerate faces left out. May be empty.
    pub fn of(model: &'m dyn GeometricModel) -> Result<Self, cadapt_geometry::GeomError> {
        let geom = |e: cadapt_geometry::GeomError| e;
        let mut lo = DVec3::INFINITY;
        let mut hi = DVec3::NEG_INFINITY;
        let mut faces = Vec::new();
        for f in model.entities(2) {
            let b = model.bbox(f).map_err(geom)?;
            let (a, c) = (DVec3::new(b[0], b[1], b[2]), DVec3::new(b[3], b[4], b[5]));
            lo = lo.min(a);
            hi = hi.max(c);
            faces.push((f, [a, c]));
        }
        let size = (hi - lo).length();
        let mut walls = Vec::new();
        let mut wall_curvature = Vec::new();
        let mut wall_samples = Vec::new();
        let mut k_max = 0.0f64;
        for (f, b) in faces {
            if let Some(k) = curved_face_curvature(model, f, size).map_err(geom)? {
                walls.push((f, b));
                wall_curvature.push(k);
                wall_samples.push(grid_points(model, f, HINT_SAMPLES));
                k_max = k_max.max(k);
            }
        }
        Ok(CurvedFaces {
            model,
            walls,
            wall_curvature,
            wall_samples,
            max_curvature: k_max,
        })
    }

    /// Leave the faces in `skip` out (faces the mesh keeps as they are, say).
    pub fn without(mut self, skip: &[GeomEntity]) -> Self {
        let keep: Vec<bool> = self.walls.iter().map(|w| !skip.contains(&w.0)).collect();
        let mut it = keep.iter();
        self.walls.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        self.wall_curvature.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        self.wall_samples.retain(|_| *it.next().unwrap());
        self
    }

    /// The faces (in tag order).
    pub fn faces(&self) -> Vec<GeomEntity> {
        self.walls.iter().map(|w| w.0).collect()
    }

    /// Each face (in tag order) with its largest |principal curvature| sampled on a 5 × 5
    /// grid, 1 / model units (a point's own curvature may pass it).
    pub fn sampled_curvatures(&self) -> Vec<(GeomEntity, f64)> {
        self.walls
            .iter()
            .zip(&self.wall_curvature)
            .map(|(w, k)| (w.0, *k))
            .collect()
    }

    /// Raise each face's sampled largest |principal curvature| to `at_least(face)` where that
    /// is larger (1 / model units): what a denser sampling found.
    pub fn raise_sampled_curvatures(mut self, at_least: impl Fn(GeomEntity) -> f64) -> Self {
        for (w, k) in self.walls.iter().zip(self.wall_curvature.iter_mut()) {
            *k = k.max(at_least(w.0));
            self.max_curvature = self.max_curvature.max(*k);
        }
        self
    }

    /// The largest |principal curvature| sampled on them, 1 / model units.
    pub fn max_curvature(&self) -> f64 {
        self.max_curvature
    }

    /// The model they are faces of.
    pub fn model(&self) -> &'m dyn GeometricModel {
        self.model
    }
}

impl WallMetric<'_> {
    /// κ = HT² / (2 R HN) at the most curved point sampled on the walls (R = 1 / |k|max):
    /// the normal part, in normal sizes, of a chord one tangential size long between two
    /// points of the wall. Above 1 the tets on the wall cannot be both sized and well shaped
    /// (ARCHITECTURE's "The curvature limit"). Dimensionless.
    pub fn curvature_ratio(&self) -> f64 {
        self.ht * self.ht * self.faces.max_curvature / (2.0 * self.hn)
    }

    /// The faces the metric follows (those found non-planar), in tag order.
    pub fn walls(&self) -> Vec<GeomEntity> {
        self.faces.faces()
    }

    /// The desired size along the wall normal at distance `d` from the wall, model units.
    pub fn normal_size(&self, d: f64) -> f64 {
        self.hf - (self.hf - self.hn) * (-3.0 * d.max(0.0) / self.w).exp()
    }

    /// The desired size along the wall at distance `d` from the wall, model units.
    pub fn tangential_size(&self, d: f64) -> f64 {
        self.hf - (self.hf - self.ht) * (-3.0 * d.max(0.0) / self.w).exp()
    }

    /// The closest point of the non-planar faces to `x` (faces whose bounding box is farther
    /// than the best distance so far are skipped; ties go to the lower tag). None if every
    /// projection failed.
    pub fn nearest_wall(&self, x: DVec3) -> Option<WallFoot> {
        self.faces.nearest(x)
    }
}

impl CurvedFaces<'_> {
    /// The closest point of the faces to `x` (faces whose bounding box is farther than the
    /// best distance so far are skipped; ties go to the lower tag), without its normal. None
    /// if every projection failed.
    pub fn nearest_point(&self, x: DVec3) -> Option<FacePoint> {
        let mut order: Vec<(f64, usize)> = self
            .walls
            .iter()
            .enumerate()
            .map(|(i, (_, b))| (box_distance(x, b), i))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut best: Option<FacePoint> = None;
        for (bd, i) in order {
            if best.as_ref().is_some_and(|b| bd > b.distance) {
                break;
            }
            let face = self.walls[i].0;
            let Ok((point, params)) = self.model.closest_point(face, x, None) else {
                continue;
            };
            let distance = point.distance(x);
            if best.as_ref().is_none_or(|b| distance < b.distance) {
                best = Some(FacePoint {
                    face,
                    point,
                    params,
                    distance,
                    sampled_curvature: self.wall_curvature[i],
                });
            }
        }
        best
    }

    /// Visit the closest points `p` of the faces to `x` by branch and bound: faces are taken
    /// in increasing `lower(k, d)`, where `k` is the face's largest sampled |principal
    /// curvature| and `d` the distance from `x` to its bounding box, while `lower` is below
    /// `cap`; `visit(p)` returns the new `cap` (never more than the old). `lower` must not
    /// exceed what `visit` could make of that face (it may, where the sampling missed a more
    /// curved spot). `p` is the local foot on the surface by Newton from the face's in-trim
    /// grid point nearest `x` ([`GeometricModel::surface_foot`], no global search), or that
    /// grid point where the foot leaves the trim. Returns the final `cap`.
    pub fn search(
        &self,
        x: DVec3,
        lower: impl Fn(f64, f64) -> f64,
        mut cap: f64,
        mut visit: impl FnMut(&FacePoint) -> f64,
    ) -> f64 {
        let mut order: Vec<(f64, usize)> = self
            .walls
            .iter()
            .zip(&self.wall_curvature)
            .enumerate()
            .map(|(i, ((_, b), k))| (lower(*k, box_distance(x, b)), i))
            .filter(|(lb, _)| *lb < cap)
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for (lb, i) in order {
            if lb >= cap {
                break;
            }
            let face = self.walls[i].0;
            let nearest = self.wall_samples[i]
                .iter()
                .min_by(|a, b| a.0.distance_squared(x).total_cmp(&b.0.distance_squared(x)));
            // The local foot from the nearest sample; where it leaves the trim, the sample
            // itself (farther than the true closest point by at most a grid cell, so the
            // bound is a little looser there, never tighter). A face too narrow for any
            // sample of the grid is projected onto in full.
            let (point, params) = match nearest {
                Some(&(sample, uv)) => match self.model.surface_foot(face, x, Some(uv)) {
                    Ok(Some(f)) if f.inside => (f.point, f.params),
                    _ => (sample, uv),
                },
                None => match self.model.closest_point(face, x, None) {
                    Ok(f) => f,
                    Err(_) => continue,
                },
            };
            let p = FacePoint {
                face,
                point,
                params,
                distance: point.distance(x),
                sampled_curvature: self.wall_curvature[i],
            };
            cap = cap.min(visit(&p));
        }
        cap
    }

    /// [`CurvedFaces::nearest_point`] with the face's unit normal there. None also where the
    /// normal is undefined at a point on the faces.
    pub fn nearest(&self, x: DVec3) -> Option<WallFoot> {
        let p = self.nearest_point(x)?;
        let n = self
            .model
            .normal(p.face, p.params, None)
            .ok()
            .filter(|n| n.is_finite() && (n.length() - 1.0).abs() < 1e-6);
        let normal = match n {
            Some(n) => n,
            // A singular point of the surface (a sphere's pole): the distance gradient.
            None if p.distance > 0.0 => (x - p.point) / p.distance,
            None => return None,
        };
        Some(WallFoot {
            face: p.face,
            point: p.point,
            normal,
            distance: p.distance,
            params: p.params,
        })
    }
}

impl AnalyticMetric for WallMetric<'_> {
    /// The metric at `x`; isotropic `HF` where no wall could be found (every projection
    /// failed, or the normal is undefined at a point on the wall).
    fn at(&self, x: DVec3) -> Metric {
        let Some(foot) = self.nearest_wall(x) else {
            let lf = 1.0 / (self.hf * self.hf);
            return Metric([lf, 0.0, lf, 0.0, 0.0, lf]);
        };
        let ht = self.tangential_size(foot.distance);
        let lt = 1.0 / (ht * ht);
        let h = self.normal_size(foot.distance);
        let c = 1.0 / (h * h) - lt;
        let n = foot.normal;
        Metric([
            lt + c * n.x * n.x,
            c * n.x * n.y,
            lt + c * n.y * n.y,
            c * n.x * n.z,
            c * n.y * n.z,
            lt + c * n.z * n.z,
        ])
    }
    fn describe(&self) -> String {
        if self.hf == self.ht {
            format!("wall:{},{},{}", self.hn, self.ht, self.w)
        } else {
            format!("wall:{},{},{},{}", self.hn, self.ht, self.w, self.hf)
        }
    }
    /// Past the curvature limit ([`WallMetric::curvature_ratio`] above 1, beyond rounding) a
    /// warning that the tets on the wall cannot be both sized and well shaped, with the `HN`
    /// and `HT` that would be within it.
    fn warnings(&self) -> Vec<String> {
        let k = self.curvature_ratio();
        // At κ = 1 to rounding (HT = sqrt(2 R HN) given exactly) the request is at the limit.
        if k > 1.0 + 1e-9 {
            vec![format!(
                "{}: past the curvature limit (HT^2 kmax / (2 HN) = {k:.3} > 1): on the most \
                 curved wall a chord HT long leaves the wall by more than HN, so tets there \
                 cannot be both sized and well shaped and the loop may not converge; HN >= \
                 {:.3e} or HT <= {:.3e} is within the limit",
                AnalyticMetric::describe(self),
                self.hn * k,
                self.ht / k.sqrt()
            )]
        } else {
            Vec::new()
        }
    }
}

/// Distance from `x` to the box `[min, max]` (0 inside), model units.
pub(super) fn box_distance(x: DVec3, b: &[DVec3; 2]) -> f64 {
    (b[0] - x).max(x - b[1]).max(DVec3::ZERO).length()
}

/// The parameters of the cell centres of an `n`² grid over the parameter range `r`.
fn grid_params(r: [[f64; 2]; 2], n: usize) -> impl Iterator<Item = cadapt_geometry::Params> {
    (0..n).flat_map(move |i| {
        (0..n).map(move |j| {
            let s = (i as f64 + 0.5) / n as f64;
            let t = (j as f64 + 0.5) / n as f64;
            [
                r[0][0] + s * (r[0][1] - r[0][0]),
                r[1][0] + t * (r[1][1] - r[1][0]),
            ]
        })
    })
}

/// The points of face `f` on an `n`² grid of its parameter range ([`grid_params`]) inside
/// its trim, with their parameters.
pub(super) fn grid_points(
    model: &dyn GeometricModel,
    f: GeomEntity,
    n: usize,
) -> Vec<(DVec3, cadapt_geometry::Params)> {
    let Ok(r) = model.range(f) else {
        return Vec::new();
    };
    grid_params(r, n)
        .filter_map(|uv| {
            let x = model.eval(f, uv).ok()?;
            // Kept where the face holds it: inside the trim.
            let foot = model.surface_foot(f, x, Some(uv)).ok()??;
            (foot.inside && foot.point.distance(x) <= 1e-9 * (1.0 + x.length())).then_some((x, uv))
        })
        .collect()
}

/// Face `f`'s sampled largest |principal curvature| ([`max_curvature`]) if it is curved: not
/// degenerate, and that curvature above `1e-9 / size` (`size`: the model's diagonal, model
/// units); None for a plane. What [`CurvedFaces::of`] and [`curved_face_tags`] tell curved
/// faces from planes by.
fn curved_face_curvature(
    model: &dyn GeometricModel,
    f: GeomEntity,
    size: f64,
) -> Result<Option<f64>, cadapt_geometry::GeomError> {
    if model.is_degenerate(f) {
        return Ok(None);
    }
    let k = max_curvature(model, f)?;
    Ok((k * size > 1e-9).then_some(k))
}

/// The tags of `model`'s curved faces, as [`CurvedFaces::of`] tells them from planes (not
/// degenerate, a sampled largest |principal curvature| above 1e-9 over the model's size), in
/// the model's order.
pub fn curved_face_tags(
    model: &dyn GeometricModel,
) -> Result<Vec<i32>, cadapt_geometry::GeomError> {
    let size = crate::model::model_size(model)?;
    let mut tags = Vec::new();
    for f in model.entities(2) {
        if curved_face_curvature(model, f, size)?.is_some() {
            tags.push(f.tag);
        }
    }
    Ok(tags)
}

/// The largest |principal curvature| of face `f` over a grid of its parameter range.
fn max_curvature(
    model: &dyn GeometricModel,
    f: GeomEntity,
) -> Result<f64, cadapt_geometry::GeomError> {
    let r = model.range(f)?;
    let mut k = 0.0f64;
    for uv in grid_params(r, PLANARITY_SAMPLES) {
        if let Ok(c) = model.curvature(f, uv) {
            k = k.max(c[0].abs()).max(c[1].abs());
        }
    }
    Ok(k)
}

/// Parse `wall:HN,HT,W` or `wall:HN,HT,W,HF` against `model`; None when `spec` is not a
/// wall preset.
pub fn parse_wall<'m>(
    spec: &str,
    model: &'m dyn GeometricModel,
) -> Option<Result<WallMetric<'m>, SourceError>> {
    let arg = spec.strip_prefix("wall:")?;
    let v: Vec<&str> = arg.split(',').map(str::trim).collect();
    let nums: Result<Vec<f64>, _> = v.iter().map(|s| s.parse::<f64>()).collect();
    Some(match nums {
        Ok(n) if n.len() == 3 => WallMetric::new(model, n[0], n[1], n[2]),
        Ok(n) if n.len() == 4 => WallMetric::with_far_field(model, n[0], n[1], n[2], n[3]),
        _ => Err(SourceError::BadSpec {
            spec: spec.to_string(),
            why: "expected wall:HN,HT,W or wall:HN,HT,W,HF (three or four numbers, model units)"
                .into(),
        }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use cadapt_geometry::occt::OccModel;

    fn model(name: &str) -> OccModel {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("models/{name}/{name}.step"));
        OccModel::load(&p).unwrap()
    }

    /// Desired sizes of `m` along `n` and along two directions across it.
    fn sizes(m: &Metric, n: DVec3) -> (f64, f64, f64) {
        let t1 = n.any_orthonormal_vector();
        let t2 = n.cross(t1);
        (
            m.desired_length(n),
            m.desired_length(t1),
            m.desired_length(t2),
        )
    }

    #[test]
    fn on_the_cube_holes_cylinder_the_metric_is_fine_radially() {
        // cube_hole.step: the unit cube minus a cylinder of radius 0.25 along z through
        // (0.5, 0.5); its other six faces are planes.
        let m = model("cube_hole");
        let w = WallMetric::new(&m, 0.002, 0.1, 0.05).unwrap();
        assert_eq!(w.walls().len(), 1, "only the cylinder is curved");
        for (x, r) in [
            (DVec3::new(0.75, 0.5, 0.5), DVec3::X),
            (DVec3::new(0.5, 0.25, 0.3), -DVec3::Y),
            (
                DVec3::new(0.9, 0.9, 0.7),
                DVec3::new(1.0, 1.0, 0.0).normalize(),
            ),
        ] {
            let d = (DVec3::new(x.x - 0.5, x.y - 0.5, 0.0).length() - 0.25).max(0.0);
            let (hn, h1, h2) = sizes(&w.at(x), r);
            assert!((hn - w.normal_size(d)).abs() < 1e-9 * hn, "{x}: {hn}");
            assert!((h1 - 0.1).abs() < 1e-9 && (h2 - 0.1).abs() < 1e-9, "{x}");
        }
        // On the wall: HN across it; far from it HT within 5 % at W and beyond.
        let (hn, ..) = sizes(&w.at(DVec3::new(0.75, 0.5, 0.5)), DVec3::X);
        assert!((hn - 0.002).abs() < 1e-12, "{hn}");
        assert!(w.normal_size(0.05) > 0.095 && w.normal_size(0.05) < 0.1);
        let (h, ..) = sizes(&w.at(DVec3::new(0.95, 0.95, 0.5)), DVec3::X);
        assert!((h - 0.1).abs() < 1e-6, "{h}");
    }

    #[test]
    fn a_far_field_size_coarsens_both_directions_away_from_the_wall() {
        let m = model("cube_hole");
        let w = parse_wall("wall:0.001,0.02,0.05,0.1", &m).unwrap().unwrap();
        assert_eq!(w.describe(), "wall:0.001,0.02,0.05,0.1");
        // On the wall: HN across, HT along.
        let (hn, h1, h2) = sizes(&w.at(DVec3::new(0.75, 0.5, 0.5)), DVec3::X);
        assert!(
            (hn - 0.001).abs() < 1e-12 && (h1 - 0.02).abs() < 1e-12,
            "{hn} {h1}"
        );
        assert!((h2 - 0.02).abs() < 1e-12);
        // Far from it: both near HF.
        let (hn, h1, _) = sizes(&w.at(DVec3::new(0.98, 0.98, 0.5)), DVec3::X);
        assert!(
            hn > 0.095 && hn < 0.1 && h1 > 0.095 && h1 < 0.1,
            "{hn} {h1}"
        );
        // R = 0.25: κ = HT² / (2 R HN) = 0.8.
        assert!(
            (w.curvature_ratio() - 0.8).abs() < 1e-6,
            "{}",
            w.curvature_ratio()
        );
        assert!(parse_wall("wall:0.001,0.02,0.05,0.01", &m)
            .unwrap()
            .is_err());
    }

    #[test]
    fn in_the_sphere_the_metric_is_fine_along_the_radius() {
        // sphere.step: radius 0.5 about the origin.
        let m = model("sphere");
        let w = WallMetric::new(&m, 0.001, 0.05, 0.1).unwrap();
        for x in [
            DVec3::new(0.5, 0.0, 0.0),
            DVec3::new(0.0, 0.3, 0.2),
            DVec3::new(0.1, -0.2, -0.35),
            DVec3::new(0.0, 0.0, 0.45),
        ] {
            let d = 0.5 - x.length();
            let (hn, h1, h2) = sizes(&w.at(x), x.normalize());
            assert!((hn - w.normal_size(d)).abs() < 1e-7 * hn, "{x}: {hn}");
            assert!((h1 - 0.05).abs() < 1e-9 && (h2 - 0.05).abs() < 1e-9, "{x}");
        }
    }

    #[test]
    fn a_model_without_curved_faces_or_bad_sizes_are_refused() {
        let cube = model("cube");
        let e = WallMetric::new(&cube, 0.01, 0.1, 0.1)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("no curved face"), "{e}");
        let hole = model("cube_hole");
        for spec in [
            "wall:0.1,0.01,0.1",
            "wall:0,0.1,0.1",
            "wall:0.01,0.1",
            "wall:a,b,c",
        ] {
            assert!(parse_wall(spec, &hole).unwrap().is_err(), "{spec}");
        }
        assert!(parse_wall("iso:0.1", &hole).is_none());
    }
}
