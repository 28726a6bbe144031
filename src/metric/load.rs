//! Turning a metric specification (`shock:0.6`, `iso:0.05`, `size.sol`, `field.msh`) into a
//! [`MetricSource`] for a given mesh.

use super::{parse_preset, parse_wall, MetricSource, SourceError, VertexField};
use crate::io::{self, medit, msh, IoError, MeshFile, NodeData};
use cadapt_geometry::GeometricModel;
use std::collections::HashMap;
use std::path::Path;
use thiserror::Error;

/// Why a metric could not be loaded.
#[derive(Debug, Error)]
pub enum LoadError {
    /// Reading the file failed.
    #[error(transparent)]
    Io(#[from] IoError),
    /// The values are not a valid metric for this mesh.
    #[error(transparent)]
    Source(#[from] SourceError),
}

/// The metric named by `spec` for the mesh in `mesh_file` (read from `mesh_path`).
///
/// - `shock:T`, `iso:H`: analytic presets (see [`parse_preset`]).
/// - `*.sol`: Medit `SolAtVertices` of type 1 (size `h`, metric `I/h²`) or 3 (tensor
///   `m11 m12 m22 m13 m23 m33`), one value per mesh vertex in file order.
/// - `*.msh`: a `$NodeData` field (the one named `metric` if there is one, else the first)
///   keyed by the mesh's node tags: 1 component is a size `h`, 6 the upper triangle row by row
///   (`m11 m12 m13 m22 m23 m33`), 9 the full row-major tensor (checked symmetric). The mesh
///   file itself may carry it.
pub fn load_metric(
    spec: &str,
    mesh_path: &Path,
    mesh_file: &MeshFile,
) -> Result<Box<dyn MetricSource>, LoadError> {
    load_metric_with_model(spec, mesh_path, mesh_file, None)
}

/// [`load_metric`], and with a model also `wall:HN,HT,W[,HF]` ([`super::WallMetric`]: size HN
/// across the model's curved faces and HT along them, both growing to HF (default HT) at
/// distances beyond about W; model units), which borrows the model.
pub fn load_metric_with_model<'m>(
    spec: &str,
    mesh_path: &Path,
    mesh_file: &MeshFile,
    model: Option<&'m dyn GeometricModel>,
) -> Result<Box<dyn MetricSource + 'm>, LoadError> {
    if let Some(model) = model {
        if let Some(wall) = parse_wall(spec, model) {
            return Ok(Box::new(wall?));
        }
    }
    if let Some(preset) = parse_preset(spec) {
        return Ok(preset?);
    }
    let path = Path::new(spec);
    match io::extension(path).as_str() {
        "sol" | "solb" => {
            let origin = path.display().to_string();
            Ok(Box::new(match medit::read_sol(path)? {
                medit::Sol::Scalar(h) => VertexField::from_sizes(origin, &h)?,
                medit::Sol::Tensor(t) => VertexField::new(origin, t)?,
            }))
        }
        "msh" => {
            let data = if path == mesh_path {
                mesh_file.node_data.clone()
            } else {
                msh::read_node_data(path)?
            };
            let field = data
                .iter()
                .find(|d| d.name == "metric")
                .or_else(|| data.iter().find(|d| matches!(d.components, 1 | 6 | 9)))
                .ok_or_else(|| {
                    IoError::new(path, "no $NodeData field with 1, 6 or 9 components")
                })?;
            let values = node_values(path, field, &mesh_file.node_tags)?;
            let origin = path.display().to_string();
            Ok(Box::new(if field.components == 1 {
                VertexField::from_sizes(origin, &values.iter().map(|v| v[0]).collect::<Vec<_>>())?
            } else {
                VertexField::new(origin, values)?
            }))
        }
        _ => Err(LoadError::Source(SourceError::BadSpec {
            spec: spec.to_string(),
            why: "neither a preset (shock:T, plane:T, iso:H, wall:HN,HT,W[,HF]) nor a .sol, \
                  .solb or .msh file"
                .into(),
        })),
    }
}

/// Values in vertex order from a `$NodeData` field keyed by node tag: for 1 component the
/// size in slot 0, else the tensor as `[m11, m12, m22, m13, m23, m33]`.
fn node_values(path: &Path, field: &NodeData, node_tags: &[u64]) -> Result<Vec<[f64; 6]>, IoError> {
    let by_tag: HashMap<u64, &[f64]> = field
        .values
        .iter()
        .map(|(t, v)| (*t, v.as_slice()))
        .collect();
    node_tags
        .iter()
        .map(|tag| {
            let v = by_tag.get(tag).ok_or_else(|| {
                IoError::new(
                    path,
                    format!("field `{}` has no value at node {tag}", field.name),
                )
            })?;
            Ok(match field.components {
                1 => [v[0], 0.0, 0.0, 0.0, 0.0, 0.0],
                6 => [v[0], v[1], v[3], v[2], v[4], v[5]],
                9 => {
                    let asym = (v[1] - v[3]).abs() + (v[2] - v[6]).abs() + (v[5] - v[7]).abs();
                    let scale = v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
                    if asym > 1e-10 * scale || !asym.is_finite() {
                        return Err(IoError::new(
                            path,
                            format!(
                                "field `{}`: tensor at node {tag} is not symmetric",
                                field.name
                            ),
                        ));
                    }
                    [v[0], v[1], v[4], v[2], v[5], v[8]]
                }
                k => {
                    return Err(IoError::new(
                        path,
                        format!(
                            "field `{}` has {k} components; a metric needs 1, 6 or 9",
                            field.name
                        ),
                    ))
                }
            })
        })
        .collect()
}
