//! Where metrics come from: analytic presets, re-evaluated exactly at every new vertex, and
//! per-vertex fields read from files, interpolated (log-Euclidean) at new vertices.

use super::{Metric, MetricError};
use crate::mesh::{Mesh, VertId};
use glam::DVec3;
use thiserror::Error;

/// A metric source failure, naming where the bad value came from.
#[derive(Debug, Error)]
pub enum SourceError {
    /// A bad tensor at a vertex of a field read from a file.
    #[error("{origin}: vertex {vertex}: {fault}")]
    BadValue {
        origin: String,
        vertex: usize,
        fault: MetricError,
    },
    /// The field has a different number of values than the mesh has vertices.
    #[error("{origin}: {found} metric values for a mesh of {expected} vertices")]
    CountMismatch {
        origin: String,
        found: usize,
        expected: usize,
    },
    /// The preset specification could not be parsed.
    #[error("metric `{spec}`: {why}")]
    BadSpec { spec: String, why: String },
    /// A metric's desired sizes leave [`SIZE_RANGE`] (or are not numbers).
    #[error(
        "{origin}: vertex {vertex}: desired sizes {h_min:e} to {h_max:e} are outside \
         {:e}..{:e} model units (the tensor or its determinant would overflow or underflow)",
        SIZE_RANGE.0,
        SIZE_RANGE.1
    )]
    SizeOutOfRange {
        origin: String,
        vertex: usize,
        h_min: f64,
        h_max: f64,
    },
}

/// Desired sizes a metric may ask for, model units. A size `h` gives eigenvalue `1/h²` and
/// determinant down to `1/h⁶` (the metric volume scale): outside `1e-50..1e50` the latter
/// leaves double precision, and lengths and volumes become 0, inf or NaN.
pub const SIZE_RANGE: (f64, f64) = (1e-50, 1e50);

/// The smallest and largest desired size of `m`, model units: `1/√λ_max`, `1/√λ_min`.
fn size_span(m: &Metric) -> (f64, f64) {
    let v = m.eigen().values;
    (1.0 / v[2].sqrt(), 1.0 / v[0].sqrt())
}

/// Whether sizes `h_min..h_max` are inside [`SIZE_RANGE`] (false for NaN).
fn in_range(h_min: f64, h_max: f64) -> bool {
    h_min >= SIZE_RANGE.0 && h_max <= SIZE_RANGE.1
}

/// Check metrics evaluated at a mesh's vertices (`metrics` indexed by vertex id): each live
/// vertex's desired sizes must lie in [`SIZE_RANGE`]. `origin` names the source (a preset or
/// file) in the error, which names the first vertex at fault (1-based, in file order).
pub fn check_vertex_metrics(
    origin: &str,
    mesh: &Mesh,
    metrics: &[Metric],
) -> Result<(), SourceError> {
    use rayon::prelude::*;
    let bad = (0..mesh.vert_capacity())
        .into_par_iter()
        .filter(|&i| mesh.is_vert_alive(VertId::from_idx(i)))
        .map(|i| (i, size_span(&metrics[i])))
        .find_first(|(_, (lo, hi))| !in_range(*lo, *hi));
    match bad {
        Some((i, (h_min, h_max))) => Err(SourceError::SizeOutOfRange {
            origin: origin.to_string(),
            vertex: i + 1,
            h_min,
            h_max,
        }),
        None => Ok(()),
    }
}

/// A metric field over the domain.
///
/// `vertex_metrics` gives the metric at every vertex of a mesh; `new_vertex` gives the metric
/// for a vertex about to be created at `x` from parents with weights (for instance an edge's
/// two ends and the split parameter). Analytic sources evaluate at `x`; discrete ones
/// interpolate the parents'. Implementations are deterministic and thread-safe.
pub trait MetricSource: Send + Sync {
    /// A short description for reports (`shock:0.6`, `file.sol`).
    fn describe(&self) -> String;
    /// Metrics indexed by vertex id (length [`Mesh::vert_capacity`]; dead slots identity).
    fn vertex_metrics(&self, mesh: &Mesh) -> Result<Vec<Metric>, SourceError>;
    /// Metric for a new vertex at physical `x` whose parents have metrics and weights
    /// `parents`.
    fn new_vertex(&self, x: DVec3, parents: &[(Metric, f64)]) -> Metric;
    /// Whether the field is known everywhere (analytic) rather than only at vertices.
    fn is_analytic(&self) -> bool;
    /// What the user should know about the field before adapting to it (a request past what
    /// the mesh can meet, say), one sentence each; none by default.
    fn warnings(&self) -> Vec<String> {
        Vec::new()
    }
}

/// An analytic field: a metric at every physical point.
pub trait AnalyticMetric: Send + Sync {
    /// Metric at physical point `x` (SPD by construction).
    fn at(&self, x: DVec3) -> Metric;
    /// A short description.
    fn describe(&self) -> String;
    /// [`MetricSource::warnings`]; none by default.
    fn warnings(&self) -> Vec<String> {
        Vec::new()
    }
}

impl<A: AnalyticMetric> MetricSource for A {
    fn describe(&self) -> String {
        AnalyticMetric::describe(self)
    }
    fn vertex_metrics(&self, mesh: &Mesh) -> Result<Vec<Metric>, SourceError> {
        use rayon::prelude::*;
        Ok((0..mesh.vert_capacity())
            .into_par_iter()
            .map(|i| {
                let v = VertId::from_idx(i);
                if mesh.is_vert_alive(v) {
                    self.at(mesh.coord(v))
                } else {
                    Metric::IDENTITY
                }
            })
            .collect())
    }
    fn new_vertex(&self, x: DVec3, _parents: &[(Metric, f64)]) -> Metric {
        self.at(x)
    }
    fn is_analytic(&self) -> bool {
        true
    }
    fn warnings(&self) -> Vec<String> {
        AnalyticMetric::warnings(self)
    }
}

/// The uniform isotropic field of size `h` (model units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Isotropic {
    h: f64,
    metric: Metric,
}

impl Isotropic {
    /// Size `h` in [`SIZE_RANGE`], model units.
    pub fn new(h: f64) -> Result<Self, SourceError> {
        let metric = Metric::isotropic(h).map_err(|fault| SourceError::BadSpec {
            spec: format!("iso:{h}"),
            why: fault.to_string(),
        })?;
        if !in_range(h, h) {
            return Err(SourceError::BadSpec {
                spec: format!("iso:{h}"),
                why: format!(
                    "size {h:e} is outside {:e}..{:e} model units (the tensor 1/h² or its \
                     determinant would overflow or underflow)",
                    SIZE_RANGE.0, SIZE_RANGE.1
                ),
            });
        }
        Ok(Isotropic { h, metric })
    }
}

impl AnalyticMetric for Isotropic {
    fn at(&self, _x: DVec3) -> Metric {
        self.metric
    }
    fn describe(&self) -> String {
        format!("iso:{}", self.h)
    }
}

/// The expanding spherical shock of the seed's example 4.1 (eqs. 17-18), centred at the
/// origin (a corner of the unit cube): radial size
/// `h_r = 0.125 (1 − exp(−3 |r² − t²|)) + 0.00125`, tangential sizes 0.125, isotropic 0.125 at
/// `r = 0`. Lengths in model units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shock {
    /// Shock parameter `t` (the radius of the shock front), model units.
    pub t: f64,
}

impl Shock {
    /// Tangential size, model units.
    pub const H_TANGENTIAL: f64 = 0.125;

    /// The radial desired size at radius `r`, model units.
    pub fn radial_size(&self, r: f64) -> f64 {
        0.125 * (1.0 - (-3.0 * (r * r - self.t * self.t).abs()).exp()) + 0.00125
    }
}

impl AnalyticMetric for Shock {
    fn at(&self, x: DVec3) -> Metric {
        let r = x.length();
        let lt = 1.0 / (Self::H_TANGENTIAL * Self::H_TANGENTIAL);
        if r < 1e-12 {
            return Metric([lt, 0.0, lt, 0.0, 0.0, lt]);
        }
        let e = x / r;
        let hr = self.radial_size(r);
        let c = 1.0 / (hr * hr) - lt;
        // T = lt I + (1/h_r² − lt) e eᵀ: h_r along e_r, 0.125 across.
        Metric([
            lt + c * e.x * e.x,
            c * e.x * e.y,
            lt + c * e.y * e.y,
            c * e.x * e.z,
            c * e.y * e.z,
            lt + c * e.z * e.z,
        ])
    }
    fn describe(&self) -> String {
        format!("shock:{}", self.t)
    }
}

/// The seed's example 4.1 made planar (its footnote 3, "planar anisotropy over the cubic
/// domain"): eq. 18 with the radius `r` replaced by the coordinate `z`, so the front is the
/// plane `z = t`. Size `h_z = 0.125 (1 − exp(−3 |z² − t²|)) + 0.00125` along z and 0.125
/// along x and y. Lengths in model units. Being analytic, it is evaluated exactly at every
/// new vertex, as [`Shock`] is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Planar {
    /// The front's height `t`, model units.
    pub t: f64,
}

impl Planar {
    /// The size along x and y, model units.
    pub const H_TANGENTIAL: f64 = Shock::H_TANGENTIAL;

    /// The desired size along z at height `z`, model units (eq. 18 with `r → z`).
    pub fn normal_size(&self, z: f64) -> f64 {
        Shock { t: self.t }.radial_size(z)
    }
}

impl AnalyticMetric for Planar {
    fn at(&self, x: DVec3) -> Metric {
        let lt = 1.0 / (Self::H_TANGENTIAL * Self::H_TANGENTIAL);
        let hz = self.normal_size(x.z);
        Metric([lt, 0.0, lt, 0.0, 0.0, 1.0 / (hz * hz)])
    }
    fn describe(&self) -> String {
        format!("plane:{}", self.t)
    }
}

/// A per-vertex field read from a file (`.sol` or MSH `$NodeData`), values in the mesh's
/// vertex order; new vertices get the log-Euclidean mean of their parents.
#[derive(Clone, Debug)]
pub struct VertexField {
    origin: String,
    values: Vec<Metric>,
}

impl VertexField {
    /// A field from raw values in vertex order, each checked SPD with desired sizes in
    /// [`SIZE_RANGE`]; `origin` names the file for messages. Raw values are
    /// `[m11, m12, m22, m13, m23, m33]`.
    pub fn new(origin: impl Into<String>, raw: Vec<[f64; 6]>) -> Result<Self, SourceError> {
        let origin = origin.into();
        let mut values = Vec::with_capacity(raw.len());
        for (i, m) in raw.into_iter().enumerate() {
            let m = Metric::from_components(m).map_err(|fault| SourceError::BadValue {
                origin: origin.clone(),
                vertex: i + 1,
                fault,
            })?;
            let (h_min, h_max) = size_span(&m);
            if !in_range(h_min, h_max) {
                return Err(SourceError::SizeOutOfRange {
                    origin,
                    vertex: i + 1,
                    h_min,
                    h_max,
                });
            }
            values.push(m);
        }
        Ok(VertexField { origin, values })
    }
    /// `source`'s metrics at `mesh`'s vertices graded over its edges with growth `beta`
    /// (> 1: the largest size ratio per unit metric length, as MMG3D's `-hgrad`; Alauzet's
    /// metric-space gradation, [`crate::solution::gradation::grade`], which only refines), as
    /// a discrete field: new vertices interpolate it, as MMG3D interpolates its `.sol`.
    /// Returns the field and the number of vertices whose metric the gradation made finer.
    pub fn graded(
        source: &dyn MetricSource,
        mesh: &Mesh,
        beta: f64,
    ) -> Result<(Self, usize), SourceError> {
        super::check_gradation(beta, "--").map_err(|why| SourceError::BadSpec {
            spec: source.describe(),
            why,
        })?;
        if mesh.n_verts() != mesh.vert_capacity() {
            return Err(SourceError::CountMismatch {
                origin: source.describe(),
                found: mesh.n_verts(),
                expected: mesh.vert_capacity(),
            });
        }
        let mut values = source.vertex_metrics(mesh)?;
        let before = values.clone();
        crate::solution::gradation::grade(mesh, &mut values, beta);
        let changed = before.iter().zip(&values).filter(|(a, b)| a != b).count();
        let origin = format!("{} --hgrad {beta}", source.describe());
        Ok((VertexField { origin, values }, changed))
    }

    /// A field of isotropic sizes `h` (model units) in vertex order, each checked in
    /// [`SIZE_RANGE`].
    pub fn from_sizes(origin: impl Into<String>, sizes: &[f64]) -> Result<Self, SourceError> {
        let origin = origin.into();
        let mut values = Vec::with_capacity(sizes.len());
        for (i, &h) in sizes.iter().enumerate() {
            let m = Metric::isotropic(h).map_err(|fault| SourceError::BadValue {
                origin: origin.clone(),
                vertex: i + 1,
                fault,
            })?;
            if !in_range(h, h) {
                return Err(SourceError::SizeOutOfRange {
                    origin,
                    vertex: i + 1,
                    h_min: h,
                    h_max: h,
                });
            }
            values.push(m);
        }
        Ok(VertexField { origin, values })
    }
    /// Number of values.
    pub fn len(&self) -> usize {
        self.values.len()
    }
    /// Whether there are no values.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
}

impl MetricSource for VertexField {
    fn describe(&self) -> String {
        self.origin.clone()
    }
    fn vertex_metrics(&self, mesh: &Mesh) -> Result<Vec<Metric>, SourceError> {
        if self.values.len() != mesh.n_verts() || mesh.n_verts() != mesh.vert_capacity() {
            return Err(SourceError::CountMismatch {
                origin: self.origin.clone(),
                found: self.values.len(),
                expected: mesh.n_verts(),
            });
        }
        Ok(self.values.clone())
    }
    fn new_vertex(&self, _x: DVec3, parents: &[(Metric, f64)]) -> Metric {
        Metric::interpolate(parents)
    }
    fn is_analytic(&self) -> bool {
        false
    }
}

/// Parse a preset specification: `shock:T`, `plane:T` or `iso:H`. Returns None when `spec` is not a
/// preset name (then it is a file path). `wall:HN,HT,W` needs the model and is refused here
/// with a message saying so; [`super::load_metric_with_model`] builds it.
pub fn parse_preset(spec: &str) -> Option<Result<Box<dyn MetricSource>, SourceError>> {
    let (name, arg) = spec.split_once(':')?;
    let bad = |why: String| SourceError::BadSpec {
        spec: spec.to_string(),
        why,
    };
    let value = || -> Result<f64, SourceError> {
        let v: f64 = arg
            .trim()
            .parse()
            .map_err(|_| bad(format!("`{arg}` is not a number")))?;
        if !v.is_finite() {
            return Err(bad(format!("`{arg}` is not finite")));
        }
        Ok(v)
    };
    Some(match name {
        "shock" => value().map(|t| Box::new(Shock { t }) as Box<dyn MetricSource>),
        "plane" => value().map(|t| Box::new(Planar { t }) as Box<dyn MetricSource>),
        "iso" => value().and_then(|h| {
            Isotropic::new(h)
                .map(|m| Box::new(m) as Box<dyn MetricSource>)
                .map_err(|e| match e {
                    SourceError::BadSpec { why, .. } => bad(why),
                    e => e,
                })
        }),
        "wall" => Err(bad(
            "wall:HN,HT,W follows the CAD model's curved faces and needs the model \
             (`adapt --model`, or `stats --model`)"
                .into(),
        )),
        _ => Err(bad(format!(
            "unknown preset `{name}` (known: shock:T, plane:T, iso:H, wall:HN,HT,W[,HF])"
        ))),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shock_sizes_follow_eq18() {
        let s = Shock { t: 0.6 };
        let x = DVec3::new(0.6, 0.0, 0.0);
        let m = s.at(x);
        assert!((m.desired_length(DVec3::X) - 0.00125).abs() < 1e-15);
        assert!((m.desired_length(DVec3::Y) - 0.125).abs() < 1e-12);
        let y = DVec3::new(0.3, 0.4, 0.0);
        let hr = 0.125 * (1.0 - (-3.0f64 * (0.25f64 - 0.36).abs()).exp()) + 0.00125;
        assert!((s.at(y).desired_length(y) - hr).abs() < 1e-12);
        let o = s.at(DVec3::ZERO);
        assert!((o.desired_length(DVec3::new(1.0, 2.0, 3.0)) - 0.125).abs() < 1e-12);
        assert!(Metric::from_components(s.at(DVec3::new(0.1, 0.7, 0.2)).0).is_ok());
    }

    #[test]
    fn the_planar_shock_follows_eq18_along_z() {
        let p = Planar { t: 0.6 };
        let on = p.at(DVec3::new(0.3, 0.9, 0.6));
        assert!((on.desired_length(DVec3::Z) - 0.00125).abs() < 1e-15);
        assert!((on.desired_length(DVec3::X) - 0.125).abs() < 1e-12);
        assert!((on.desired_length(DVec3::new(1.0, 1.0, 0.0)) - 0.125).abs() < 1e-12);
        let z: f64 = 0.2;
        let hz = 0.125 * (1.0 - (-3.0 * (z * z - 0.36).abs()).exp()) + 0.00125;
        let m = p.at(DVec3::new(0.7, 0.1, z));
        assert!((m.desired_length(DVec3::Z) - hz).abs() < 1e-12);
        // x and y do not matter.
        assert_eq!(m, p.at(DVec3::new(0.0, 0.5, z)));
        assert_eq!(
            parse_preset("plane:0.6").unwrap().unwrap().describe(),
            "plane:0.6"
        );
    }

    #[test]
    fn presets_parse_and_refuse_nonsense() {
        assert!(parse_preset("mesh.sol").is_none());
        assert_eq!(
            parse_preset("shock:0.6").unwrap().unwrap().describe(),
            "shock:0.6"
        );
        assert!(parse_preset("iso:0").unwrap().is_err());
        assert!(parse_preset("iso:abc").unwrap().is_err());
        assert!(parse_preset("shock:nan").unwrap().is_err());
        for spec in ["iso:1e-200", "iso:1e300"] {
            let e = parse_preset(spec).unwrap().err().unwrap().to_string();
            assert!(e.contains(spec) && e.contains("outside"), "{e}");
        }
        let e = parse_preset("wave:1").unwrap().err().unwrap().to_string();
        assert!(e.contains("unknown preset"), "{e}");
    }

    #[test]
    fn vertex_field_names_the_bad_vertex() {
        let e = VertexField::new(
            "m.sol",
            vec![
                [1.0, 0.0, 1.0, 0.0, 0.0, 1.0],
                [1.0, 2.0, 1.0, 0.0, 0.0, 1.0],
            ],
        )
        .err()
        .unwrap()
        .to_string();
        assert!(e.contains("m.sol") && e.contains("vertex 2"), "{e}");
    }
}
