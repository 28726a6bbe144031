//! Binary Medit (libMeshb's "Gamma Mesh Format"): `.meshb` meshes and `.solb` solutions, as
//! MMG3D, refine and tucanos read and write them.
//!
//! Layout (little- or big-endian, told by the first word): a 32-bit `1`, a 32-bit format
//! version, then keywords until `End`. Each keyword is its 32-bit code, the absolute offset
//! of the next keyword (32-bit in versions 1-2, 64-bit in 3-4; 0 after `End`), then for a
//! record keyword the record count (32-bit, 64-bit in version 4), for a solution keyword the
//! number of solutions and their types (32-bit each), then the records. Reals are 32-bit in
//! version 1, 64-bit after; integers (indices, references) 32-bit in versions 1-3, 64-bit in
//! 4. Readers jump from keyword to keyword by the offsets, so keywords they do not know
//! (normals, tangents, required entities...) are skipped whole.
//!
//! The records mean what they mean in the ASCII form ([`super::medit`]). The writer picks
//! the smallest version that holds the file: 2 below 2 GiB, 3 up to `i32::MAX` entities,
//! 4 beyond.

use super::medit::{self, Records, Refs, Sol};
use super::{coord_fault, read_bytes, write_atomic, IoError, Location, MeshFile};
use crate::mesh::{Mesh, VertId, NO_PARAMS};
use glam::DVec3;
use std::io::Write;
use std::path::Path;

/// Keyword codes (libMeshb's `GmfKwdCod` numbering).
const DIMENSION: i32 = 3;
const VERTICES: i32 = 4;
const EDGES: i32 = 5;
const TRIANGLES: i32 = 6;
const QUADRILATERALS: i32 = 7;
const TETRAHEDRA: i32 = 8;
const PRISMS: i32 = 9;
const HEXAHEDRA: i32 = 10;
const CORNERS: i32 = 13;
const RIDGES: i32 = 14;
const PYRAMIDS: i32 = 49;
const END: i32 = 54;
const SOL_AT_VERTICES: i32 = 62;

/// A read position in a binary Medit file, with the file's version and byte order; every
/// fault is an [`IoError`] at its byte offset.
struct Reader<'a> {
    path: &'a Path,
    data: &'a [u8],
    pos: usize,
    version: i32,
    big_endian: bool,
}

impl<'a> Reader<'a> {
    /// Check the header (endianness word, version 1..4).
    fn open(path: &'a Path, data: &'a [u8]) -> Result<Self, IoError> {
        let mut r = Reader {
            path,
            data,
            pos: 0,
            version: 0,
            big_endian: false,
        };
        let code = r.bytes4("the endianness word")?;
        r.big_endian = match (u32::from_le_bytes(code), u32::from_be_bytes(code)) {
            (1, _) => false,
            (_, 1) => true,
            _ => {
                return Err(IoError::new(
                    path,
                    "not a binary Medit file (it does not start with the word 1); an ASCII \
                     file should be named .mesh or .sol",
                ))
            }
        };
        let v = r.i32("the format version")?;
        if !(1..=4).contains(&v) {
            return Err(r.err(format!("format version {v} is not 1..4")));
        }
        r.version = v;
        Ok(r)
    }

    fn err(&self, fault: impl Into<String>) -> IoError {
        IoError {
            path: self.path.to_path_buf(),
            location: Some(Location::Byte(self.pos)),
            fault: fault.into(),
        }
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], IoError> {
        if self.data.len() - self.pos.min(self.data.len()) < n {
            return Err(self.err(format!(
                "unexpected end of file, expected {what} (truncated file?)"
            )));
        }
        let b = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(b)
    }

    fn bytes4(&mut self, what: &str) -> Result<[u8; 4], IoError> {
        let b = self.take(4, what)?;
        Ok([b[0], b[1], b[2], b[3]])
    }

    fn bytes8(&mut self, what: &str) -> Result<[u8; 8], IoError> {
        let b = self.take(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(a)
    }

    fn i32(&mut self, what: &str) -> Result<i32, IoError> {
        let b = self.bytes4(what)?;
        Ok(if self.big_endian {
            i32::from_be_bytes(b)
        } else {
            i32::from_le_bytes(b)
        })
    }

    fn i64(&mut self, what: &str) -> Result<i64, IoError> {
        let b = self.bytes8(what)?;
        Ok(if self.big_endian {
            i64::from_be_bytes(b)
        } else {
            i64::from_le_bytes(b)
        })
    }

    /// An integer of the file's width (references, indices).
    fn int(&mut self, what: &str) -> Result<i64, IoError> {
        if self.version >= 4 {
            self.i64(what)
        } else {
            self.i32(what).map(i64::from)
        }
    }

    /// A real of the file's width.
    fn real(&mut self, what: &str) -> Result<f64, IoError> {
        if self.version == 1 {
            let b = self.bytes4(what)?;
            Ok(if self.big_endian {
                f32::from_be_bytes(b)
            } else {
                f32::from_le_bytes(b)
            } as f64)
        } else {
            let b = self.bytes8(what)?;
            Ok(if self.big_endian {
                f64::from_be_bytes(b)
            } else {
                f64::from_le_bytes(b)
            })
        }
    }

    /// A keyword's next-keyword offset.
    fn next_offset(&mut self) -> Result<u64, IoError> {
        let p = if self.version >= 3 {
            self.i64("the next keyword's offset")?
        } else {
            self.i32("the next keyword's offset")? as i64
        };
        u64::try_from(p).map_err(|_| self.err(format!("negative keyword offset {p}")))
    }

    /// A record count, refused above what the bytes left could hold at `min_bytes` each.
    fn count(&mut self, what: &str, min_bytes: usize) -> Result<usize, IoError> {
        let n = if self.version >= 4 {
            self.i64(what)?
        } else {
            self.i32(what)? as i64
        };
        let left = (self.data.len() - self.pos.min(self.data.len())) / min_bytes.max(1);
        usize::try_from(n)
            .ok()
            .filter(|n| *n <= left)
            .ok_or_else(|| self.err(format!("{what} {n} is larger than the file can hold")))
    }

    fn int_bytes(&self) -> usize {
        if self.version >= 4 {
            8
        } else {
            4
        }
    }

    fn real_bytes(&self) -> usize {
        if self.version == 1 {
            4
        } else {
            8
        }
    }

    /// A 1-based vertex index, checked against `nv` vertices.
    fn index(&mut self, nv: usize) -> Result<VertId, IoError> {
        let i = self.int("a vertex index")?;
        if i < 1 || i as u64 > nv as u64 {
            return Err(self.err(format!("vertex index {i} is out of range 1..{nv}")));
        }
        Ok(VertId::from_idx(i as usize - 1))
    }

    /// A reference (an entity or group tag), which must fit `i32`.
    fn reference(&mut self, what: &str) -> Result<i32, IoError> {
        let r = self.int(what)?;
        i32::try_from(r).map_err(|_| self.err(format!("{what} {r} does not fit 32 bits")))
    }

    /// Visit every keyword: `visit(reader, code)` reads its body (or not); the reader then
    /// moves to the next keyword by its offset. Offsets must move forward, so a corrupt
    /// file cannot loop.
    fn keywords(
        &mut self,
        mut visit: impl FnMut(&mut Self, i32) -> Result<(), IoError>,
    ) -> Result<(), IoError> {
        loop {
            if self.pos >= self.data.len() {
                return Err(self.err("the file ends without the End keyword (truncated file?)"));
            }
            let start = self.pos;
            let code = self.i32("a keyword code")?;
            let next = self.next_offset()?;
            if code == END {
                return Ok(());
            }
            let body = self.pos;
            visit(self, code)?;
            if next == 0 {
                return Err(self.err(format!(
                    "keyword {code} at byte {start} is the last but is not End"
                )));
            }
            if next as usize <= start || next > self.data.len() as u64 {
                return Err(IoError {
                    path: self.path.to_path_buf(),
                    location: Some(Location::Byte(body)),
                    fault: format!(
                        "keyword {code} at byte {start} points to byte {next} for the next one, \
                         outside the file or backwards"
                    ),
                });
            }
            self.pos = next as usize;
        }
    }
}

/// Read a `.meshb` file.
pub fn read(path: &Path) -> Result<MeshFile, IoError> {
    parse(path, &read_bytes(path)?)
}

/// Parse the bytes of a `.meshb` file; `path` names it in errors.
pub fn parse(path: &Path, data: &[u8]) -> Result<MeshFile, IoError> {
    let mut r = Reader::open(path, data)?;
    let mut file = MeshFile::default();
    let mut vert_ref: Vec<i32> = Vec::new();
    let mut corners: Vec<usize> = Vec::new();
    let mut nv = 0usize;
    let mut saw_vertices = false;
    r.keywords(|r, code| {
        let ib = r.int_bytes();
        match code {
            DIMENSION => {
                let d = r.i32("the dimension")?;
                if d != 3 {
                    return Err(r.err(format!(
                        "dimension {d}: cadapt adapts 3D meshes (Dimension 3)"
                    )));
                }
            }
            VERTICES => {
                if saw_vertices {
                    return Err(r.err("a second Vertices keyword (only one is allowed)"));
                }
                saw_vertices = true;
                nv = r.count("the number of vertices", 3 * r.real_bytes() + ib)?;
                file.mesh.reserve(nv, 0);
                file.node_tags.reserve(nv);
                vert_ref.reserve(nv);
                for i in 0..nv {
                    let x = DVec3::new(r.real("x")?, r.real("y")?, r.real("z")?);
                    let rf = r.reference("a vertex reference")?;
                    if let Some(fault) = coord_fault(x) {
                        return Err(r.err(format!("vertex {} {fault}", i + 1)));
                    }
                    file.mesh.add_vertex(x, None, NO_PARAMS);
                    file.node_tags.push(i as u64 + 1);
                    vert_ref.push(rf);
                }
            }
            EDGES => {
                let n = r.count("the number of edges", 3 * ib)?;
                for _ in 0..n {
                    let v = [r.index(nv)?, r.index(nv)?];
                    let rf = r.reference("an edge reference")?;
                    if v[0] == v[1] {
                        return Err(r.err("an edge repeats a vertex"));
                    }
                    file.mesh.add_seg(v, rf);
                }
            }
            TRIANGLES => {
                let n = r.count("the number of triangles", 4 * ib)?;
                for _ in 0..n {
                    let v = [r.index(nv)?, r.index(nv)?, r.index(nv)?];
                    let rf = r.reference("a triangle reference")?;
                    if v[0] == v[1] || v[1] == v[2] || v[0] == v[2] {
                        return Err(r.err("a triangle repeats a vertex"));
                    }
                    file.mesh.add_tri(v, rf);
                }
            }
            TETRAHEDRA => {
                let n = r.count("the number of tetrahedra", 5 * ib)?;
                file.mesh.reserve(0, n);
                for _ in 0..n {
                    let mut v = [VertId(0); 4];
                    for s in &mut v {
                        *s = r.index(nv)?;
                    }
                    let rf = r.reference("a tetrahedron reference")?;
                    if (0..4).any(|i| (0..i).any(|j| v[i] == v[j])) {
                        return Err(r.err("a tetrahedron repeats a vertex"));
                    }
                    file.mesh.add_tet(v, rf);
                }
            }
            CORNERS => {
                let n = r.count("the number of corners", ib)?;
                for _ in 0..n {
                    corners.push(r.index(nv)?.idx());
                }
            }
            QUADRILATERALS | PRISMS | HEXAHEDRA | PYRAMIDS => {
                let kind = match code {
                    QUADRILATERALS => "Quadrilaterals",
                    PRISMS => "Prisms",
                    HEXAHEDRA => "Hexahedra",
                    _ => "Pyramids",
                };
                let n = r.count("a record count", ib)?;
                if n > 0 {
                    return Err(r.err(format!(
                        "`{kind}` is not supported: cadapt reads tetrahedral meshes"
                    )));
                }
            }
            _ => {}
        }
        Ok(())
    })?;
    if !saw_vertices {
        return Err(IoError::new(path, "no Vertices keyword"));
    }
    medit::complete_from_references(&mut file, &vert_ref, &corners);
    Ok(file)
}

/// The solutions of the first `SolAtVertices` keyword of a `.solb` file: per solution its
/// type (1 scalar, 2 vector, 3 symmetric tensor) and its values vertex after vertex, as
/// [`medit::parse_sol_solutions`] gives them for ASCII. `check` sees the types first.
pub fn parse_sol_solutions(
    path: &Path,
    data: &[u8],
    check: impl Fn(&[i32]) -> Result<(), String>,
) -> Result<Vec<(i32, Vec<f64>)>, IoError> {
    let mut r = Reader::open(path, data)?;
    let mut out: Option<Vec<(i32, Vec<f64>)>> = None;
    r.keywords(|r, code| {
        match code {
            DIMENSION => {
                let d = r.i32("the dimension")?;
                if d != 3 {
                    return Err(r.err(format!("dimension {d}: expected 3")));
                }
            }
            SOL_AT_VERTICES if out.is_none() => {
                let n = r.count("the number of vertices", r.real_bytes())?;
                let k = r.i32("the number of solutions")?;
                if k <= 0 || k as usize > r.data.len() {
                    return Err(r.err(format!("{k} solutions is not a valid count")));
                }
                let mut types = Vec::with_capacity(k as usize);
                for _ in 0..k {
                    types.push(r.i32("a solution type")?);
                }
                if let Some(t) = types.iter().find(|t| medit::sol_type_width(**t).is_none()) {
                    return Err(r.err(format!("unknown solution type {t}")));
                }
                check(&types).map_err(|m| r.err(m))?;
                let widths: Vec<usize> = types
                    .iter()
                    .map(|t| medit::sol_type_width(*t).unwrap_or(1))
                    .collect();
                let per_vertex: usize = widths.iter().sum();
                if n.saturating_mul(per_vertex) > r.data.len() / r.real_bytes() {
                    return Err(r.err(format!(
                        "{n} vertices of {per_vertex} values are more than the file holds"
                    )));
                }
                let mut sols: Vec<Vec<f64>> =
                    widths.iter().map(|w| Vec::with_capacity(n * w)).collect();
                for _ in 0..n {
                    for (vals, w) in sols.iter_mut().zip(&widths) {
                        for _ in 0..*w {
                            vals.push(r.real("a solution value")?);
                        }
                    }
                }
                out = Some(types.into_iter().zip(sols).collect());
            }
            _ => {}
        }
        Ok(())
    })?;
    out.ok_or_else(|| IoError::new(path, "no SolAtVertices keyword"))
}

/// Read the first solution of a `.solb` file as a metric ([`Sol`]: type 1 sizes or type 3
/// tensors).
pub fn read_sol(path: &Path) -> Result<Sol, IoError> {
    let sols = parse_sol_solutions(path, &read_bytes(path)?, |types| {
        if matches!(types[0], 1 | 3) {
            Ok(())
        } else {
            Err(format!(
                "solution type {} is not a metric (expected 1 scalar or 3 tensor)",
                types[0]
            ))
        }
    })?;
    Ok(medit::sol_from_solutions(sols))
}

/// A binary keyword writer for one version.
struct Writer<'w> {
    w: &'w mut dyn Write,
    version: i32,
    /// Bytes written so far: the next keyword's offset.
    pos: u64,
}

impl Writer<'_> {
    fn bytes(&mut self, b: &[u8]) -> std::io::Result<()> {
        self.pos += b.len() as u64;
        self.w.write_all(b)
    }
    fn i32(&mut self, x: i32) -> std::io::Result<()> {
        self.bytes(&x.to_le_bytes())
    }
    fn int(&mut self, x: i64) -> std::io::Result<()> {
        if self.version >= 4 {
            self.bytes(&x.to_le_bytes())
        } else {
            self.i32(x as i32)
        }
    }
    fn real(&mut self, x: f64) -> std::io::Result<()> {
        self.bytes(&x.to_le_bytes())
    }
    fn pos_width(&self) -> u64 {
        if self.version >= 3 {
            8
        } else {
            4
        }
    }
    fn count_width(&self) -> u64 {
        if self.version >= 4 {
            8
        } else {
            4
        }
    }
    /// A keyword header whose body takes `body` bytes after it.
    fn keyword(&mut self, code: i32, body: u64) -> std::io::Result<()> {
        let next = if code == END {
            0
        } else {
            self.pos + 4 + self.pos_width() + body
        };
        self.i32(code)?;
        if self.version >= 3 {
            self.bytes(&(next as i64).to_le_bytes())
        } else {
            self.i32(next as i32)
        }
    }
    /// A record keyword's header for `n` records of `record` bytes each.
    fn records(&mut self, code: i32, n: usize, record: u64) -> std::io::Result<()> {
        self.keyword(code, self.count_width() + n as u64 * record)?;
        self.int(n as i64)
    }
}

/// The version that holds a file of about `bytes` bytes and `entities` records of one kind.
fn version_for(bytes: u64, entities: usize) -> i32 {
    if entities as u64 > i32::MAX as u64 {
        4
    } else if bytes >= 1 << 31 {
        3
    } else {
        2
    }
}

/// Write `mesh` as `.meshb` (the records of [`medit::write_with`], references by `refs`).
/// Atomic.
pub fn write(path: &Path, mesh: &Mesh, refs: Refs) -> Result<(), IoError> {
    write_atomic(path, |w| write_to(w, mesh, refs))
}

/// [`write()`] to a writer.
pub fn write_to(w: &mut dyn Write, mesh: &Mesh, refs: Refs) -> std::io::Result<()> {
    let r = Records::of(mesh, refs);
    let most = [r.verts.len(), r.tris.len(), r.tets.len(), r.edges.len()]
        .into_iter()
        .max()
        .unwrap_or(0);
    let guess = 32 * r.verts.len() as u64
        + 16 * r.tris.len() as u64
        + 20 * r.tets.len() as u64
        + 24 * r.edges.len() as u64
        + 4 * r.corners.len() as u64;
    let version = version_for(guess, most);
    let mut o = Writer { w, version, pos: 0 };
    let ib = o.count_width();
    o.i32(1)?;
    o.i32(version)?;
    o.keyword(DIMENSION, 4)?;
    o.i32(3)?;
    o.records(VERTICES, r.verts.len(), 24 + ib)?;
    for (x, rf) in &r.verts {
        o.real(x.x)?;
        o.real(x.y)?;
        o.real(x.z)?;
        o.int(*rf as i64)?;
    }
    if !r.edges.is_empty() {
        o.records(EDGES, r.edges.len(), 3 * ib)?;
        for ([a, b], rf) in &r.edges {
            o.int(*a as i64)?;
            o.int(*b as i64)?;
            o.int(*rf as i64)?;
        }
        o.records(RIDGES, r.edges.len(), ib)?;
        for i in 0..r.edges.len() {
            o.int(i as i64 + 1)?;
        }
    }
    if !r.corners.is_empty() {
        o.records(CORNERS, r.corners.len(), ib)?;
        for c in &r.corners {
            o.int(*c as i64)?;
        }
    }
    if !r.tris.is_empty() {
        o.records(TRIANGLES, r.tris.len(), 4 * ib)?;
        for (v, rf) in &r.tris {
            for i in v {
                o.int(*i as i64)?;
            }
            o.int(*rf as i64)?;
        }
    }
    o.records(TETRAHEDRA, r.tets.len(), 5 * ib)?;
    for (v, rf) in &r.tets {
        for i in v {
            o.int(*i as i64)?;
        }
        o.int(*rf as i64)?;
    }
    o.keyword(END, 0)
}

/// Write solutions at `n` vertices as `.solb` `SolAtVertices`: `types` (1, 2 or 3 each) and
/// `values` vertex after vertex, all solutions of a vertex together (`sum of widths` reals
/// per vertex, [`medit::sol_type_width`]).
pub fn write_sol_to(
    w: &mut dyn Write,
    n: usize,
    types: &[i32],
    values: impl Iterator<Item = f64>,
) -> std::io::Result<()> {
    let width: usize = types
        .iter()
        .map(|t| medit::sol_type_width(*t).unwrap_or(1))
        .sum();
    let version = version_for(8 * (n * width) as u64, n);
    let mut o = Writer { w, version, pos: 0 };
    o.i32(1)?;
    o.i32(version)?;
    o.keyword(DIMENSION, 4)?;
    o.i32(3)?;
    let body = o.count_width() + 4 + 4 * types.len() as u64 + (n * width) as u64 * 8;
    o.keyword(SOL_AT_VERTICES, body)?;
    o.int(n as i64)?;
    o.i32(types.len() as i32)?;
    for t in types {
        o.i32(*t)?;
    }
    let mut written = 0usize;
    for x in values {
        o.real(x)?;
        written += 1;
    }
    if written != n * width {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{written} solution values for {n} vertices of {width} (a cadapt bug)"),
        ));
    }
    o.keyword(END, 0)
}

/// Write per-vertex metric tensors (`[m11, m12, m22, m13, m23, m33]`, MMG's order) as a
/// `.solb` of type 3. Atomic.
pub fn write_metric_sol(path: &Path, tensors: &[[f64; 6]]) -> Result<(), IoError> {
    write_atomic(path, |w| {
        write_sol_to(w, tensors.len(), &[3], tensors.iter().flatten().copied())
    })
}
