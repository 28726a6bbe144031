//! VTK XML unstructured grid (`.vtu`) output for ParaView: the tets, their region, and any
//! per-tet and per-vertex scalar fields (η', metric edge lengths, desired sizes...).

use super::{write_atomic, IoError};
use crate::mesh::Mesh;
use std::path::Path;

/// Named scalar fields to write. Each vector is indexed by id (tet id for `cell`, vertex id
/// for `point`), of length at least the mesh's capacity; dead slots are skipped.
#[derive(Clone, Debug, Default)]
pub struct Fields {
    /// Per-tet fields.
    pub cell: Vec<(String, Vec<f64>)>,
    /// Per-vertex fields.
    pub point: Vec<(String, Vec<f64>)>,
}

/// Write the tets of `mesh` with their region tag and `fields` as ASCII VTU. Atomic.
pub fn write(path: &Path, mesh: &Mesh, fields: &Fields) -> Result<(), IoError> {
    for (name, v) in &fields.cell {
        if v.len() < mesh.tet_capacity() {
            return Err(IoError::new(
                path,
                format!("cell field `{name}` is too short"),
            ));
        }
    }
    for (name, v) in &fields.point {
        if v.len() < mesh.vert_capacity() {
            return Err(IoError::new(
                path,
                format!("point field `{name}` is too short"),
            ));
        }
    }
    let mut index = vec![0usize; mesh.vert_capacity()];
    for (i, v) in mesh.verts().enumerate() {
        index[v.idx()] = i;
    }
    write_atomic(path, |w| {
        writeln!(w, r#"<?xml version="1.0"?>"#)?;
        writeln!(
            w,
            r#"<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">"#
        )?;
        writeln!(w, "<UnstructuredGrid>")?;
        writeln!(
            w,
            r#"<Piece NumberOfPoints="{}" NumberOfCells="{}">"#,
            mesh.n_verts(),
            mesh.n_tets()
        )?;
        writeln!(w, "<Points>")?;
        writeln!(
            w,
            r#"<DataArray type="Float64" NumberOfComponents="3" format="ascii">"#
        )?;
        for v in mesh.verts() {
            let x = mesh.coord(v);
            writeln!(w, "{:?} {:?} {:?}", x.x, x.y, x.z)?;
        }
        writeln!(w, "</DataArray>\n</Points>")?;
        writeln!(w, "<Cells>")?;
        writeln!(
            w,
            r#"<DataArray type="Int64" Name="connectivity" format="ascii">"#
        )?;
        for t in mesh.tets() {
            let [a, b, c, d] = mesh.tet(t).map(|v| index[v.idx()]);
            writeln!(w, "{a} {b} {c} {d}")?;
        }
        writeln!(w, "</DataArray>")?;
        writeln!(
            w,
            r#"<DataArray type="Int64" Name="offsets" format="ascii">"#
        )?;
        for i in 0..mesh.n_tets() {
            writeln!(w, "{}", 4 * (i + 1))?;
        }
        writeln!(w, "</DataArray>")?;
        writeln!(w, r#"<DataArray type="UInt8" Name="types" format="ascii">"#)?;
        for _ in 0..mesh.n_tets() {
            writeln!(w, "10")?;
        }
        writeln!(w, "</DataArray>\n</Cells>")?;
        writeln!(w, "<CellData>")?;
        writeln!(
            w,
            r#"<DataArray type="Int32" Name="region" format="ascii">"#
        )?;
        for t in mesh.tets() {
            writeln!(w, "{}", mesh.tet_region(t))?;
        }
        writeln!(w, "</DataArray>")?;
        for (name, vals) in &fields.cell {
            writeln!(
                w,
                r#"<DataArray type="Float64" Name="{name}" format="ascii">"#
            )?;
            for t in mesh.tets() {
                writeln!(w, "{:?}", vals[t.idx()])?;
            }
            writeln!(w, "</DataArray>")?;
        }
        writeln!(w, "</CellData>")?;
        writeln!(w, "<PointData>")?;
        for (name, vals) in &fields.point {
            writeln!(
                w,
                r#"<DataArray type="Float64" Name="{name}" format="ascii">"#
            )?;
            for v in mesh.verts() {
                writeln!(w, "{:?}", vals[v.idx()])?;
            }
            writeln!(w, "</DataArray>")?;
        }
        writeln!(w, "</PointData>")?;
        writeln!(w, "</Piece>\n</UnstructuredGrid>\n</VTKFile>")
    })
}
