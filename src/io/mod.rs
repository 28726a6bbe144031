//! Mesh and field file formats: Gmsh MSH 4.1 (ASCII and binary, read and write) and 2.2
//! (ASCII, read), Medit `.mesh`/`.sol` (ASCII, read and write), VTU (ASCII, write and read).
//!
//! Readers never panic on user input: every fault is an [`IoError`] naming the file, the line
//! (ASCII) or byte offset (binary) and what is wrong. Writers go through [`write_atomic`],
//! so a failed write leaves no partial file behind.

mod cursor;
pub mod medit;
pub mod msh;
pub mod vtu;

pub use cursor::Cursor;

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

/// Read a whole file, naming it in the error.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>, IoError> {
    std::fs::read(path).map_err(|e| IoError::new(path, format!("cannot read: {e}")))
}

/// Read a tet mesh, choosing the format by extension: `.msh` (MSH 4.1 or 2.2, ASCII or
/// binary 4.1), `.mesh` (Medit ASCII), `.vtu` (ASCII, unclassified). A mesh without
/// tetrahedra is refused.
pub fn read_mesh(path: &Path) -> Result<MeshFile, IoError> {
    let ext = extension(path);
    let file = match ext.as_str() {
        "msh" => msh::read(path)?,
        "mesh" => medit::read(path)?,
        "vtu" => vtu::read(path)?,
        "meshb" => {
            return Err(IoError::new(
                path,
                "binary Medit (.meshb) is not supported; convert to ASCII .mesh or .msh",
            ))
        }
        _ => {
            return Err(IoError::new(
                path,
                format!("unknown mesh format `.{ext}` (expected .msh, .mesh or .vtu)"),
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

/// Write a mesh with its classification, choosing the format by extension: `.msh` (MSH 4.1
/// in `encoding`, parameters kept) or `.mesh` (Medit). VTU, which keeps no classification,
/// is written by [`vtu::write`] with its fields.
pub fn write_mesh(path: &Path, mesh: &Mesh, encoding: msh::Encoding) -> Result<(), IoError> {
    match extension(path).as_str() {
        "msh" => msh::write(path, mesh, encoding),
        "mesh" => medit::write(path, mesh),
        e => Err(IoError::new(
            path,
            format!("unknown output format `.{e}` (expected .msh or .mesh)"),
        )),
    }
}

/// Lower-case extension of `path` ("" if none).
pub fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase()
}

/// Write `path` through a temporary sibling that is renamed into place only when `body`
/// succeeds, so no partial file is ever left behind. `body` writes to a buffered writer.
pub fn write_atomic(
    path: &Path,
    body: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), IoError> {
    let name = path
        .file_name()
        .ok_or_else(|| IoError::new(path, "not a file name"))?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".{}.tmp", std::process::id()));
    let tmp = path.with_file_name(tmp_name);
    let result = (|| {
        let f = std::fs::File::create(&tmp)?;
        let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
        body(&mut w)?;
        w.flush()?;
        w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        IoError::new(path, format!("cannot write: {e}"))
    })
}
