//! Mesh and field file formats: Gmsh MSH 4.1 (ASCII and binary, read and write) and 2.2
//! (ASCII, read), Medit `.mesh`/`.sol` (ASCII) and `.meshb`/`.solb` (binary, libMeshb
//! versions 1-4), read and write, VTU (raw or zlib-compressed appended binary, or ASCII;
//! write and read).
//!
//! Readers never panic on user input: every fault is an [`IoError`] naming the file, the line
//! (ASCII) or byte offset (binary) and what is wrong. Writers go through [`Outputs`]
//! or [`write_atomic`], so a failed or interrupted write leaves no partial file behind.

mod cursor;
pub mod fields;
pub mod medit;
pub mod meshb;
pub mod msh;
mod output;
pub mod vtu;

pub use cursor::Cursor;
pub use output::{install_signal_cleanup, write_atomic, OutputId, Outputs};

use crate::mesh::Mesh;
use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Where in a file a fault was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Location {
    /// 1-based line of a text file or text section.
    Line(usize),
    /// 0-based byte offset in a binary section.
    Byte(usize),
}

/// A reading or writing failure: the file, where in it, and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct IoError {
    /// The file.
    pub path: PathBuf,
    /// Where in the file, when known.
    pub location: Option<Location>,
    /// What is wrong, in words a user can act on.
    pub fault: String,
}

impl IoError {
    /// A fault in `path` with no location (a missing file, say).
    pub fn new(path: &Path, fault: impl Into<String>) -> Self {
        IoError {
            path: path.to_path_buf(),
            location: None,
            fault: fault.into(),
        }
    }
}

impl fmt::Display for IoError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.location {
            Some(Location::Line(l)) => write!(f, "{}:{l}: {}", self.path.display(), self.fault),
            Some(Location::Byte(b)) => {
                write!(f, "{}: byte {b}: {}", self.path.display(), self.fault)
            }
            None => write!(f, "{}: {}", self.path.display(), self.fault),
        }
    }
}

impl std::error::Error for IoError {}

/// A mesh as read from a file, with what the file says beyond the mesh itself.
#[derive(Clone, Debug, Default)]
pub struct MeshFile {
    /// The mesh; vertex ids follow the order of nodes in the file.
    pub mesh: Mesh,
    /// The file's tag of each vertex, indexed by vertex id (Medit: 1-based position).
    pub node_tags: Vec<u64>,
    /// Node-based fields found in the file (MSH `$NodeData`).
    pub node_data: Vec<NodeData>,
}

/// A node-based field (MSH `$NodeData`): `components` numbers per node.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NodeData {
    /// The field's name (first string tag).
    pub name: String,
    /// Components per node (1, 3, 6 or 9 in practice).
    pub components: usize,
    /// `(node tag, values)` pairs as in the file.
    pub values: Vec<(u64, Vec<f64>)>,
}

/// Largest coordinate magnitude a reader accepts, model units. Volumes are cubes of lengths
/// and metric lengths squares of them: beyond about 1e100 these overflow double precision
/// and every later figure is inf or NaN, so such a file is refused where it is read.
pub const MAX_COORD: f64 = 1e100;

/// What is wrong with a vertex position read from a file, if anything ("has a non-finite
/// coordinate", ...), to follow the vertex's name in an error.
pub fn coord_fault(x: glam::DVec3) -> Option<String> {
    if !x.is_finite() {
        Some("has a non-finite coordinate".into())
    } else if x.abs().max_element() > MAX_COORD {
        Some(format!(
            "has a coordinate beyond ±{MAX_COORD:e} ({x}): volumes would overflow"
        ))
    } else {
        None
    }
}

/// Read a whole file, naming it in the error.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>, IoError> {
    std::fs::read(path).map_err(|e| IoError::new(path, format!("cannot read: {e}")))
}

/// Read a tet mesh, choosing the format by extension: `.msh` (MSH 4.1 or 2.2, ASCII or
/// binary 4.1), `.mesh` (Medit ASCII), `.meshb` (Medit binary), `.vtu` (unclassified). A
/// mesh without tetrahedra is refused.
pub fn read_mesh(path: &Path) -> Result<MeshFile, IoError> {
    let ext = extension(path);
    let file = match ext.as_str() {
        "msh" => msh::read(path)?,
        "mesh" => medit::read(path)?,
        "meshb" => meshb::read(path)?,
        "vtu" => vtu::read(path)?,
        _ => {
            return Err(IoError::new(
                path,
                format!("unknown mesh format `.{ext}` (expected .msh, .mesh, .meshb or .vtu)"),
            ))
        }
    };
    if file.mesh.n_tets() == 0 {
        return Err(IoError::new(
            path,
            "the file has no tetrahedra (a surface or 2D mesh cannot be adapted)",
        ));
    }
    Ok(file)
}

/// How mesh files are written, per format (each format reads only its own part).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WriteOptions {
    /// MSH: encoding and where vertex parameters go.
    pub msh: msh::MshOptions,
    /// Medit `.mesh`/`.meshb`: what a cell's reference is.
    pub medit_refs: medit::Refs,
}

/// Write a mesh with its classification, choosing the format by extension: `.msh` (MSH 4.1
/// in `encoding`, parameters kept), `.mesh` or `.meshb` (Medit). VTU, which keeps no
/// classification, is written by [`vtu::write`] with its fields.
pub fn write_mesh(path: &Path, mesh: &Mesh, encoding: msh::Encoding) -> Result<(), IoError> {
    check_mesh_output(path)?;
    let opts = WriteOptions {
        msh: encoding.into(),
        ..WriteOptions::default()
    };
    write_atomic(path, |w| write_mesh_with(w, path, mesh, &opts, &[]))
}

/// Refuse an output path whose extension names no mesh format cadapt writes with its
/// classification, so that a command can say so before its work rather than after.
pub fn check_mesh_output(path: &Path) -> Result<(), IoError> {
    match extension(path).as_str() {
        "msh" | "mesh" | "meshb" => Ok(()),
        e => Err(IoError::new(
            path,
            format!("unknown output format `.{e}` (expected .msh, .mesh or .meshb)"),
        )),
    }
}

/// [`write_mesh`] to a writer, the format chosen by `path`'s extension (checked by
/// [`check_mesh_output`]; anything but `.mesh` and `.meshb` is written as MSH).
pub fn write_mesh_to(
    w: &mut dyn Write,
    path: &Path,
    mesh: &Mesh,
    encoding: msh::Encoding,
) -> std::io::Result<()> {
    let opts = WriteOptions {
        msh: encoding.into(),
        ..WriteOptions::default()
    };
    write_mesh_with(w, path, mesh, &opts, &[])
}

/// [`write_mesh_to`] with vertex fields, written as `$NodeData` after the mesh in MSH
/// output; Medit keeps no fields, so `fields` must then be empty (an error otherwise).
pub fn write_mesh_with_fields_to(
    w: &mut dyn Write,
    path: &Path,
    mesh: &Mesh,
    encoding: msh::Encoding,
    fields: &[crate::solution::Field],
) -> std::io::Result<()> {
    let opts = WriteOptions {
        msh: encoding.into(),
        ..WriteOptions::default()
    };
    write_mesh_with(w, path, mesh, &opts, fields)
}

/// Write `mesh` in the format of `path`'s extension with `opts`, and `fields` (MSH only:
/// a Medit file keeps no vertex fields, and `fields` must then be empty).
pub fn write_mesh_with(
    w: &mut dyn Write,
    path: &Path,
    mesh: &Mesh,
    opts: &WriteOptions,
    fields: &[crate::solution::Field],
) -> std::io::Result<()> {
    let ext = extension(path);
    if matches!(ext.as_str(), "mesh" | "meshb") && !fields.is_empty() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "a Medit mesh keeps no vertex fields",
        ));
    }
    match ext.as_str() {
        "mesh" => medit::write_with(w, mesh, opts.medit_refs),
        "meshb" => meshb::write_to(w, mesh, opts.medit_refs),
        _ => msh::write_to(w, mesh, &opts.msh, fields),
    }
}

/// Lower-case extension of `path` ("" if none).
pub fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase()
}
