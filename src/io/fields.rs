//! Vertex fields (solutions) in and out: MSH `$NodeData`, Medit `.sol` `SolAtVertices`
//! (type 1 scalar, 2 vector, 3 symmetric tensor), VTU point data. Values come out as
//! [`Field`]s indexed by the mesh's vertex ids; a field that misses a vertex, has values
//! for vertices the mesh lacks, or holds a non-finite number is refused, naming the file.

use super::{extension, msh, read_bytes, vtu, IoError, MeshFile, NodeData};
use crate::mesh::Mesh;
use crate::solution::Field;
use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

/// Every vertex field in `path` for the mesh `mesh_file` (read from `mesh_path`):
///
/// - `.msh`: each `$NodeData` section, keyed by the mesh's node tags (the mesh file itself
///   may carry them);
/// - `.sol`: each solution of the first `SolAtVertices`, in the mesh's vertex order, named
///   after the file (`u.sol` gives `u`, or `u_1`, `u_2`... for several);
/// - `.vtu`: each point data array, in the mesh's vertex order.
pub fn read_fields(
    path: &Path,
    mesh_path: &Path,
    mesh_file: &MeshFile,
) -> Result<Vec<Field>, IoError> {
    let mesh = &mesh_file.mesh;
    let origin = path.display().to_string();
    let check = |name: String, k: usize, values: Vec<f64>| {
        Field::new(&origin, name, k, values, mesh).map_err(|e| IoError::new(path, e.to_string()))
    };
    let fields = match extension(path).as_str() {
        "msh" => {
            let data = if path == mesh_path {
                mesh_file.node_data.clone()
            } else {
                msh::read_node_data(path)?
            };
            data.iter()
                .map(|d| {
                    let values = by_node_tag(path, d, &mesh_file.node_tags)?;
                    check(d.name.clone(), d.components, values)
                })
                .collect::<Result<Vec<_>, _>>()?
        }
        "sol" | "solb" => {
            let sols = parse_sol_fields(path, &read_bytes(path)?)?;
            let stem = path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("field")
                .to_string();
            let several = sols.len() > 1;
            sols.into_iter()
                .enumerate()
                .map(|(i, (k, values))| {
                    let name = if several {
                        format!("{stem}_{}", i + 1)
                    } else {
                        stem.clone()
                    };
                    if values.len() != k * mesh.n_verts() {
                        return Err(IoError::new(
                            path,
                            format!(
                                "{} values for a mesh of {} vertices",
                                values.len() / k,
                                mesh.n_verts()
                            ),
                        ));
                    }
                    check(name, k, values)
                })
                .collect::<Result<Vec<_>, _>>()?
        }
        "vtu" => vtu::point_data(path, &read_bytes(path)?)?
            .into_iter()
            .map(|(name, k, values)| {
                if values.len() != k * mesh.n_verts() {
                    return Err(IoError::new(
                        path,
                        format!(
                            "point data `{name}` has {} values for a mesh of {} vertices",
                            values.len() / k,
                            mesh.n_verts()
                        ),
                    ));
                }
                check(name, k, values)
            })
            .collect::<Result<Vec<_>, _>>()?,
        e => {
            return Err(IoError::new(
                path,
                format!("unknown field format `.{e}` (expected .msh, .sol, .solb or .vtu)"),
            ))
        }
    };
    if fields.is_empty() {
        return Err(IoError::new(path, "the file holds no vertex field"));
    }
    Ok(fields)
}

/// A `$NodeData` field's values in vertex order (`node_tags` indexed by vertex id).
fn by_node_tag(path: &Path, d: &NodeData, node_tags: &[u64]) -> Result<Vec<f64>, IoError> {
    let by_tag: HashMap<u64, &[f64]> = d.values.iter().map(|(t, v)| (*t, v.as_slice())).collect();
    if by_tag.len() != d.values.len() {
        return Err(IoError::new(
            path,
            format!("field `{}` gives a node's value twice", d.name),
        ));
    }
    let mut out = Vec::with_capacity(d.components * node_tags.len());
    for tag in node_tags {
        let v = by_tag.get(tag).ok_or_else(|| {
            IoError::new(
                path,
                format!("field `{}` has no value at node {tag}", d.name),
            )
        })?;
        out.extend_from_slice(v);
    }
    if d.values.len() != node_tags.len() {
        return Err(IoError::new(
            path,
            format!(
                "field `{}` has values at {} nodes, the mesh has {}",
                d.name,
                d.values.len(),
                node_tags.len()
            ),
        ));
    }
    Ok(out)
}

/// The solutions of the `SolAtVertices` of a `.sol` file: per solution its components
/// (type 1: 1, type 2: 3, type 3: 6) and values vertex after vertex.
/// A `.solb` path is parsed as binary.
pub fn parse_sol_fields(path: &Path, data: &[u8]) -> Result<Vec<(usize, Vec<f64>)>, IoError> {
    let sols = if extension(path) == "solb" {
        crate::io::meshb::parse_sol_solutions(path, data, |_| Ok(()))?
    } else {
        crate::io::medit::parse_sol_solutions(path, data, |_| Ok(()))?
    };
    Ok(sols
        .into_iter()
        .map(|(t, v)| (crate::io::medit::sol_type_width(t).unwrap_or(1), v))
        .collect())
}

/// `fields` as `$NodeData` keyed by the given `node_tags` (indexed by vertex id: the tags of
/// the file the mesh was read from), in an MSH 4.1 ASCII file holding nothing else, so that
/// a metric or field computed on a mesh can be read with that mesh file.
pub fn write_node_data_only_to(
    w: &mut dyn Write,
    mesh: &Mesh,
    node_tags: &[u64],
    fields: &[Field],
) -> std::io::Result<()> {
    writeln!(w, "$MeshFormat\n4.1 0 8\n$EndMeshFormat")?;
    for f in fields {
        writeln!(
            w,
            "$NodeData\n1\n\"{}\"\n1\n0.0\n3\n0\n{}\n{}",
            f.name,
            f.components,
            mesh.n_verts()
        )?;
        for v in mesh.verts() {
            write!(w, "{}", node_tags[v.idx()])?;
            for x in f.at(v) {
                write!(w, " {x:?}")?;
            }
            writeln!(w)?;
        }
        writeln!(w, "$EndNodeData")?;
    }
    Ok(())
}

/// `fields` as a Medit `.sol` `SolAtVertices` (type 1 for 1 component, 2 for 3, 3 for 6;
/// other counts are an error) in vertex order.
pub fn write_sol_fields_to(
    w: &mut dyn Write,
    mesh: &Mesh,
    fields: &[Field],
) -> std::io::Result<()> {
    let types = sol_types(fields)?;
    writeln!(w, "MeshVersionFormatted 2\n\nDimension 3\n")?;
    write!(w, "SolAtVertices\n{}\n{}", mesh.n_verts(), fields.len())?;
    for t in &types {
        write!(w, " {t}")?;
    }
    writeln!(w)?;
    for v in mesh.verts() {
        let mut first = true;
        for f in fields {
            for x in f.at(v) {
                if !first {
                    write!(w, " ")?;
                }
                write!(w, "{x:?}")?;
                first = false;
            }
        }
        writeln!(w)?;
    }
    writeln!(w, "\nEnd")
}

/// [`write_sol_fields_to`] as a binary `.solb` ([`crate::io::meshb`]).
pub fn write_solb_fields_to(
    w: &mut dyn Write,
    mesh: &Mesh,
    fields: &[Field],
) -> std::io::Result<()> {
    let types = sol_types(fields)?;
    let values = mesh
        .verts()
        .flat_map(|v| fields.iter().flat_map(move |f| f.at(v).iter().copied()));
    crate::io::meshb::write_sol_to(w, mesh.n_verts(), &types, values)
}

/// The `.sol` type of each field: 1 for 1 component, 2 for 3, 3 for 6; other counts are an
/// error.
fn sol_types(fields: &[Field]) -> std::io::Result<Vec<i32>> {
    fields
        .iter()
        .map(|f| match f.components {
            1 => Ok(1),
            3 => Ok(2),
            6 => Ok(3),
            k => Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "field `{}` has {k} components: .sol holds 1, 3 or 6",
                    f.name
                ),
            )),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures;

    fn fields(mesh: &Mesh) -> Vec<Field> {
        vec![
            Field::sample("p", 1, mesh, |x, o| o[0] = x.x - 2.0 * x.y),
            Field::sample("vel", 3, mesh, |x, o| o.copy_from_slice(&[x.z, 1.5, -x.x])),
        ]
    }

    #[test]
    fn fields_round_trip_through_msh_sol_and_vtu() {
        let dir = tempfile::tempdir().unwrap();
        let mesh = fixtures::kuhn_grid(2);
        let f = fields(&mesh);
        // MSH: the mesh with $NodeData, read back as one file.
        let p = dir.path().join("a.msh");
        let mut buf = Vec::new();
        msh::write_to(&mut buf, &mesh, &msh::Encoding::Ascii.into(), &f).unwrap();
        std::fs::write(&p, &buf).unwrap();
        let file = msh::read(&p).unwrap();
        // The writer orders nodes by entity, so the read mesh's vertices are in another
        // order: the values must follow them.
        let g = fields(&file.mesh);
        assert_eq!(read_fields(&p, &p, &file).unwrap(), g);
        // A data-only MSH keyed by the mesh file's tags.
        let q = dir.path().join("data.msh");
        let mut buf = Vec::new();
        write_node_data_only_to(&mut buf, &file.mesh, &file.node_tags, &g).unwrap();
        std::fs::write(&q, &buf).unwrap();
        assert_eq!(read_fields(&q, &p, &file).unwrap(), g);
        // .sol in vertex order.
        let s = dir.path().join("u.sol");
        let mut buf = Vec::new();
        write_sol_fields_to(&mut buf, &mesh, &f).unwrap();
        std::fs::write(&s, &buf).unwrap();
        let same = MeshFile {
            mesh: mesh.clone(),
            node_tags: (1..=mesh.n_verts() as u64).collect(),
            node_data: vec![],
        };
        let back = read_fields(&s, &p, &same).unwrap();
        assert_eq!(back[0].values, f[0].values);
        assert_eq!((back[1].name.as_str(), back[1].components), ("u_2", 3));
        assert_eq!(back[1].values, f[1].values);
        // VTU point data.
        let v = dir.path().join("m.vtu");
        let mut buf = Vec::new();
        vtu::write_with_point_fields_to(&mut buf, &mesh, &Default::default(), &f).unwrap();
        std::fs::write(&v, &buf).unwrap();
        let vfile = vtu::read(&v).unwrap();
        assert_eq!(read_fields(&v, &v, &vfile).unwrap(), f);
    }

    #[test]
    fn a_short_or_bad_field_names_the_file_and_fault() {
        let dir = tempfile::tempdir().unwrap();
        let mesh = fixtures::kuhn_grid(1);
        let mut file = MeshFile {
            mesh: mesh.clone(),
            node_tags: (1..=mesh.n_verts() as u64).collect(),
            node_data: vec![],
        };
        let s = dir.path().join("short.sol");
        std::fs::write(
            &s,
            "MeshVersionFormatted 2\nDimension 3\nSolAtVertices\n3\n1 1\n1\n2\n3\nEnd\n",
        )
        .unwrap();
        let e = read_fields(&s, &s, &file).unwrap_err().to_string();
        assert!(
            e.contains("short.sol") && e.contains("3 values for a mesh of 8"),
            "{e}"
        );
        let n = dir.path().join("nan.sol");
        let vals: String = (0..8)
            .map(|i| {
                if i == 4 {
                    "nan\n".into()
                } else {
                    format!("{i}\n")
                }
            })
            .collect();
        std::fs::write(
            &n,
            format!("MeshVersionFormatted 2\nDimension 3\nSolAtVertices\n8\n1 1\n{vals}End\n"),
        )
        .unwrap();
        let e = read_fields(&n, &n, &file).unwrap_err().to_string();
        assert!(
            e.contains("nan.sol") && e.contains("vertex 5") && e.contains("non-finite"),
            "{e}"
        );
        file.node_data = vec![NodeData {
            name: "p".into(),
            components: 1,
            values: vec![(1, vec![0.0]), (2, vec![1.0])],
        }];
        let m = dir.path().join("m.msh");
        let e = read_fields(&m, &m, &file).unwrap_err().to_string();
        assert!(
            e.contains("m.msh") && e.contains("no value at node 3"),
            "{e}"
        );
    }
}
