//! `--required` lists (`adapt --required`, the Python `adapt(required=...)`): which model
//! entities keep their mesh as it is ([`crate::mesh::Mesh::set_required`]).

use crate::mesh::{GeomEntity, PhysicalGroups};
use cadapt_geometry::GeometricModel;

/// The entities `list` names, comma-separated: `face:N`, `edge:N`, `region:N` (or
/// `solid:N`), `vertex:N` by the model's tags, each checked to exist in `model`, or names of
/// `physical` groups (all their entities). An error names the token at fault.
pub fn parse_required(
    list: &str,
    model: &dyn GeometricModel,
    physical: &PhysicalGroups,
) -> Result<Vec<GeomEntity>, String> {
    let mut out = Vec::new();
    for token in list.split(',').map(str::trim).filter(|t| !t.is_empty()) {
        let by_kind = token.split_once(':').and_then(|(kind, tag)| {
            let dim = match kind {
                "vertex" => 0,
                "edge" => 1,
                "face" => 2,
                "region" | "solid" => 3,
                _ => return None,
            };
            Some((dim, tag.trim().parse::<i32>().ok()))
        });
        match by_kind {
            Some((dim, Some(tag))) => {
                let e = GeomEntity { dim, tag };
                if !model.find(e) {
                    return Err(format!("--required {token}: the model has no such entity"));
                }
                out.push(e);
            }
            Some((_, None)) => {
                return Err(format!("--required {token}: the tag is not an integer"))
            }
            None => {
                let groups: Vec<_> = physical.all().iter().filter(|g| g.name == token).collect();
                if groups.is_empty() {
                    return Err(format!(
                        "--required {token}: neither face:N, edge:N, region:N, vertex:N nor \
                         the name of one of the mesh's physical groups"
                    ));
                }
                for g in groups {
                    out.extend(g.entities.iter().map(|t| GeomEntity {
                        dim: g.dim,
                        tag: *t,
                    }));
                }
            }
        }
    }
    if out.is_empty() {
        return Err("--required names no entity".into());
    }
    out.sort_unstable();
    out.dedup();
    Ok(out)
}
