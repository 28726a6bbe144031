//! VTK XML unstructured grid (`.vtu`) for ParaView, meshio and the like: the tets and the
//! boundary triangles, each cell with its model entity and physical group, the names of the
//! groups, and per-tet and per-vertex fields (η', metric edge lengths, desired sizes,
//! carried solutions).
//!
//! Written as raw appended binary by default ([`VtuEncoding::Raw`]: one `<AppendedData>`
//! block after the XML, each array a 64-bit byte count then its little-endian values), or
//! zlib-compressed appended ([`VtuEncoding::Zlib`], VTK's `vtkZLibDataCompressor` block
//! layout), or ASCII. Read in all three, and in inline base64 `binary` arrays as meshio
//! writes them; a mesh read from VTU is its tets only, unclassified.
//!
//! Cells: tets (VTK type 10), then stored triangles (type 5). Cell data: `entity` (a tet's
//! region, a triangle's model face), `physical` (the lowest physical group of that entity,
//! 0 for none), then the per-tet fields (NaN on triangles). Field data: one `Int32` array
//! of two values `[tag, dimension]` per named physical group, named by the group (the form
//! meshio gives Gmsh's `$PhysicalNames` as `field_data`).

use super::{write_atomic, IoError, Location};
use crate::mesh::{GeomEntity, Mesh, VertId, NO_PARAMS};
use crate::solution::Field;
use std::io::{Read, Write};
use std::path::Path;

/// Named scalar diagnostic fields to write (η', metric lengths, sizes). Each vector is indexed
/// by id (tet id for `cell`, vertex id for `point`), of length at least the mesh's capacity;
/// dead slots are skipped. They are written as `Float32` in every encoding: 7 significant
/// digits are more than a plot or a threshold needs, and half the bytes of `Float64` (whose
/// random low mantissa bits no compressor removes). Carried solution fields and the points
/// stay `Float64`.
#[derive(Clone, Debug, Default)]
pub struct Fields {
    /// Per-tet fields.
    pub cell: Vec<(String, Vec<f64>)>,
    /// Per-vertex fields.
    pub point: Vec<(String, Vec<f64>)>,
}

/// How the data arrays of a written VTU are stored.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum VtuEncoding {
    /// Raw little-endian binary in one appended block: the smallest uncompressed form and
    /// the fastest to write and read.
    #[default]
    Raw,
    /// Appended binary, each array zlib-compressed in 64 KiB blocks (level 1, the fastest).
    Zlib,
    /// Text, one value after another (readable; 1.8× the raw size on a 1M-tet adapted cube
    /// and on a Kuhn grid, measured at ed763d2 with `cargo bench --bench vtu`).
    Ascii,
}

impl std::str::FromStr for VtuEncoding {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "raw" | "binary" => Ok(VtuEncoding::Raw),
            "zlib" => Ok(VtuEncoding::Zlib),
            "ascii" => Ok(VtuEncoding::Ascii),
            _ => Err(format!("`{s}` is not a VTU encoding (raw, zlib or ascii)")),
        }
    }
}

/// A run of an array's values, made on demand: `fill(start, out)` writes values
/// `start..start + out.len()` into `out`. Arrays are made a run at a time where they are
/// written or compressed, never whole: a 1M-tet mesh's arrays would be some 55 MB of fresh
/// memory, whose page faults alone cost as much as making the values.
type Fill<'a, T> = Box<dyn Fn(usize, &mut [T]) + Sync + 'a>;

/// The values of one data array: how many, and how to make any run of them.
struct Gen<'a, T> {
    len: usize,
    fill: Fill<'a, T>,
}

impl<'a, T: Copy + Sync + 'a> Gen<'a, T> {
    /// `len` values, value `k` being `at(k)`.
    fn new(len: usize, at: impl Fn(usize) -> T + Sync + 'a) -> Self {
        Gen {
            len,
            fill: Box::new(move |start, out| {
                for (j, o) in out.iter_mut().enumerate() {
                    *o = at(start + j);
                }
            }),
        }
    }
    /// The values of `v`.
    fn of(v: Vec<T>) -> Self
    where
        T: Send,
    {
        Gen {
            len: v.len(),
            fill: Box::new(move |start, out| out.copy_from_slice(&v[start..start + out.len()])),
        }
    }
}

/// The values of one data array, by type.
enum Values<'a> {
    F64(Gen<'a, f64>),
    F32(Gen<'a, f32>),
    I32(Gen<'a, i32>),
    I64(Gen<'a, i64>),
    U8(Gen<'a, u8>),
}

/// Values made per run: enough for a few KiB of bytes, and a whole number of lines of up
/// to this many components.
const RUN: usize = 1 << 10;

impl Values<'_> {
    fn vtk_type(&self) -> &'static str {
        match self {
            Values::F64(_) => "Float64",
            Values::F32(_) => "Float32",
            Values::I32(_) => "Int32",
            Values::I64(_) => "Int64",
            Values::U8(_) => "UInt8",
        }
    }
    /// Number of values.
    fn len(&self) -> usize {
        match self {
            Values::F64(g) => g.len,
            Values::F32(g) => g.len,
            Values::I32(g) => g.len,
            Values::I64(g) => g.len,
            Values::U8(g) => g.len,
        }
    }
    fn byte_len(&self) -> usize {
        self.value_size() * self.len()
    }
    /// The values little-endian to `w`, through a small buffer.
    fn write_le(&self, w: &mut dyn Write) -> std::io::Result<()> {
        self.le_chunks(0..self.len(), &mut |c| w.write_all(c))
    }
    /// The values `range` (value indices) little-endian, handed to `f` a few KiB at a
    /// time, through buffers on the stack: no allocation.
    fn le_chunks(
        &self,
        range: std::ops::Range<usize>,
        f: &mut dyn FnMut(&[u8]) -> std::io::Result<()>,
    ) -> std::io::Result<()> {
        macro_rules! stream {
            ($g:expr, $t:ty) => {{
                const SIZE: usize = std::mem::size_of::<$t>();
                let mut vals = [<$t>::default(); RUN];
                let mut buf = [0u8; RUN * SIZE];
                let mut at = range.start;
                while at < range.end {
                    let n = RUN.min(range.end - at);
                    ($g.fill)(at, &mut vals[..n]);
                    for (x, out) in vals[..n].iter().zip(buf.chunks_exact_mut(SIZE)) {
                        out.copy_from_slice(&x.to_le_bytes());
                    }
                    f(&buf[..n * SIZE])?;
                    at += n;
                }
            }};
        }
        match self {
            Values::F64(g) => stream!(g, f64),
            Values::F32(g) => stream!(g, f32),
            Values::I32(g) => stream!(g, i32),
            Values::I64(g) => stream!(g, i64),
            Values::U8(g) => stream!(g, u8),
        }
        Ok(())
    }
    /// The value indices of zlib block `k` ([`ZLIB_BLOCK`] bytes each, the last one short).
    fn block_range(&self, k: usize) -> std::ops::Range<usize> {
        let per_block = ZLIB_BLOCK / self.value_size();
        k * per_block..((k + 1) * per_block).min(self.len())
    }
    /// Bytes per value.
    fn value_size(&self) -> usize {
        match self {
            Values::F64(_) | Values::I64(_) => 8,
            Values::F32(_) | Values::I32(_) => 4,
            Values::U8(_) => 1,
        }
    }
    /// The values as text, `per_line` to a line.
    fn write_ascii(&self, w: &mut dyn Write, per_line: usize) -> std::io::Result<()> {
        let per_line = per_line.max(1);
        // Runs of whole lines.
        let run = per_line * RUN.div_ceil(per_line);
        macro_rules! lines {
            ($g:expr, $t:ty, $fmt:literal) => {{
                let mut vals = vec![<$t>::default(); run];
                let mut at = 0;
                while at < $g.len {
                    let n = run.min($g.len - at);
                    ($g.fill)(at, &mut vals[..n]);
                    for line in vals[..n].chunks(per_line) {
                        let mut first = true;
                        for x in line {
                            if !first {
                                w.write_all(b" ")?;
                            }
                            write!(w, $fmt, x)?;
                            first = false;
                        }
                        w.write_all(b"\n")?;
                    }
                    at += n;
                }
            }};
        }
        match self {
            Values::F64(g) => lines!(g, f64, "{:?}"),
            Values::F32(g) => lines!(g, f32, "{:?}"),
            Values::I32(g) => lines!(g, i32, "{}"),
            Values::I64(g) => lines!(g, i64, "{}"),
            Values::U8(g) => lines!(g, u8, "{}"),
        }
        Ok(())
    }
}

/// One data array to write.
struct Array<'a> {
    name: String,
    components: usize,
    values: Values<'a>,
}

/// An array whose first block deflates to more than this share of its size is stored.
const STORE_ABOVE: f64 = 0.85;

/// Bytes per zlib block, before compression.
const ZLIB_BLOCK: usize = 1 << 16;

/// One array's appended block: raw and stored ones are streamed from the values when
/// written; deflated ones are made first (their size goes in the header).
enum Block {
    /// Raw: a `UInt64` byte count, then the values; this many bytes in all.
    Raw(usize),
    /// zlib: VTK's header words and the compressed sizes, then the compressed blocks.
    Zlib {
        header: Vec<u8>,
        blocks: Vec<Vec<u8>>,
    },
    /// zlib whose blocks are stored, not deflated (an array deflate barely shrinks): VTK's
    /// header words and sizes, and each block's Adler-32; each block's zlib stream is made
    /// from the values as it is written ([`stored_len`] bytes).
    Stored {
        header: Vec<u8>,
        adlers: Vec<u32>,
        /// Bytes in all: the header and every block's stream.
        len: usize,
    },
}

/// The header of a zlib stream of deflate's stored blocks (CMF 0x78: deflate, 32 KiB
/// window; FLG 0x01: the fastest level, check bits making CMF·256 + FLG a multiple of 31).
const ZLIB_STORED_HEADER: [u8; 2] = [0x78, 0x01];

/// Bytes of a stored block of deflate: at most this many (its length field is 16 bits).
const STORED_MAX: usize = u16::MAX as usize;

/// Bytes of the zlib stream of `n` bytes in stored blocks: the 2-byte header, 5 bytes per
/// stored block (one at least, for `n` = 0), the bytes, the 4-byte Adler-32.
fn stored_len(n: usize) -> usize {
    2 + 5 * stored_pieces(n) + n + 4
}

/// Stored blocks of deflate holding `n` bytes: one at least, for `n` = 0.
fn stored_pieces(n: usize) -> usize {
    n.div_ceil(STORED_MAX).max(1)
}

/// The zlib stream of `bytes` in stored blocks, with its Adler-32 `adler`, to `w`.
fn write_stored(w: &mut dyn Write, bytes: &[u8], adler: u32) -> std::io::Result<()> {
    w.write_all(&ZLIB_STORED_HEADER)?;
    let pieces = stored_pieces(bytes.len());
    let mut chunks = bytes.chunks(STORED_MAX);
    for k in 0..pieces {
        let c = chunks.next().unwrap_or(&[]);
        let len = c.len() as u16;
        // BFINAL on the last block; BTYPE 00 (stored); then LEN and its complement.
        w.write_all(&[u8::from(k + 1 == pieces)])?;
        w.write_all(&len.to_le_bytes())?;
        w.write_all(&(!len).to_le_bytes())?;
        w.write_all(c)?;
    }
    w.write_all(&adler.to_be_bytes())
}

/// A deflate implementation, at its fastest level that compresses. Measured on a 1.13M-tet
/// adapted mesh's arrays at 85c2a37, one thread: connectivity (18.3 MB)
/// 4.70 MB in 0.10 s by libdeflate, 5.07 MB in 0.15 s by miniz_oxide; offsets (4.6 MB)
/// 3.03 MB and 1.35 MB in 0.04 s each. So each array takes the one whose first block
/// comes out smaller.
#[derive(Clone, Copy)]
enum Codec {
    /// libdeflate level 1 (its level 0 does not compress).
    Libdeflate,
    /// miniz_oxide (flate2's backend) level 1.
    Miniz,
}

/// One task's compressor and buffer, reused across the blocks it deflates.
struct Deflater {
    libdeflate: libdeflater::Compressor,
    /// The block being deflated, little-endian.
    raw: Vec<u8>,
}

impl Deflater {
    fn new() -> Self {
        let level = libdeflater::CompressionLvl::new(1).unwrap_or_default();
        Deflater {
            libdeflate: libdeflater::Compressor::new(level),
            raw: Vec::with_capacity(ZLIB_BLOCK),
        }
    }
    /// `raw` as one zlib stream.
    fn deflate(&mut self, codec: Codec) -> std::io::Result<Vec<u8>> {
        match codec {
            Codec::Libdeflate => {
                let mut out = vec![0u8; self.libdeflate.zlib_compress_bound(self.raw.len())];
                let n = self
                    .libdeflate
                    .zlib_compress(&self.raw, &mut out)
                    .map_err(|e| std::io::Error::other(format!("zlib: {e}")))?;
                out.truncate(n);
                Ok(out)
            }
            Codec::Miniz => {
                let mut z = flate2::write::ZlibEncoder::new(
                    Vec::with_capacity(self.raw.len() / 2),
                    flate2::Compression::fast(),
                );
                z.write_all(&self.raw)?;
                z.finish()
            }
        }
    }
}

impl Block {
    fn of(a: &Array, encoding: VtuEncoding) -> std::io::Result<Block> {
        if encoding != VtuEncoding::Zlib {
            return Ok(Block::Raw(8 + a.values.byte_len()));
        }
        use rayon::prelude::*;
        let bytes = a.values.byte_len();
        let n_blocks = bytes.div_ceil(ZLIB_BLOCK);
        let range = |k: usize| a.values.block_range(k);
        // Each task's block, made little-endian, then deflated at the fastest level by the
        // codec its first block chose.
        let deflate = |(codec, task): &mut (Codec, Deflater), k: usize| {
            task.raw.clear();
            a.values.le_chunks(range(k), &mut |c| {
                task.raw.extend_from_slice(c);
                Ok(())
            })?;
            task.deflate(*codec)
        };
        let last = bytes % ZLIB_BLOCK;
        let header = |sizes: &mut dyn Iterator<Item = usize>| {
            let mut out = Vec::with_capacity(8 * (3 + n_blocks));
            for word in [n_blocks as u64, ZLIB_BLOCK as u64, last as u64] {
                out.extend_from_slice(&word.to_le_bytes());
            }
            for size in sizes {
                out.extend_from_slice(&(size as u64).to_le_bytes());
            }
            out
        };
        // The first block is deflated by both codecs; the smaller output chooses the
        // codec of the other blocks.
        let mut first = None;
        let mut codec = Codec::Libdeflate;
        if n_blocks > 0 {
            let mut task = (Codec::Libdeflate, Deflater::new());
            let by_libdeflate = deflate(&mut task, 0)?;
            let by_miniz = task.1.deflate(Codec::Miniz)?;
            first = Some(if by_miniz.len() < by_libdeflate.len() {
                codec = Codec::Miniz;
                by_miniz
            } else {
                by_libdeflate
            });
        }
        let block_bytes = |k: usize| range(k).len() * a.values.value_size();
        // An array whose first block deflate barely shrinks (coordinates, η') is stored in
        // zlib's uncompressed blocks: a readable zlib stream at memcpy speed, for a few
        // percent of size. Blocks are compressed independently (VTK's layout), so in
        // parallel, each made little-endian by its own task; the output is the same for
        // any thread count.
        if first
            .as_ref()
            .is_some_and(|f| f.len() as f64 > STORE_ABOVE * block_bytes(0) as f64)
        {
            let adlers = (0..n_blocks)
                .into_par_iter()
                .map(|k| {
                    let mut adler = adler2::Adler32::new();
                    a.values.le_chunks(range(k), &mut |c| {
                        adler.write_slice(c);
                        Ok(())
                    })?;
                    Ok(adler.checksum())
                })
                .collect::<std::io::Result<Vec<u32>>>()?;
            let sizes: Vec<usize> = (0..n_blocks).map(|k| stored_len(block_bytes(k))).collect();
            let header = header(&mut sizes.iter().copied());
            let len = header.len() + sizes.iter().sum::<usize>();
            return Ok(Block::Stored {
                header,
                adlers,
                len,
            });
        }
        let rest = (1..n_blocks.max(1))
            .into_par_iter()
            .map_init(|| (codec, Deflater::new()), deflate)
            .collect::<std::io::Result<Vec<Vec<u8>>>>()?;
        let blocks: Vec<Vec<u8>> = first.into_iter().chain(rest).collect();
        let header = header(&mut blocks.iter().map(Vec::len));
        Ok(Block::Zlib { header, blocks })
    }
    fn len(&self) -> usize {
        match self {
            Block::Raw(n) => *n,
            Block::Zlib { header, blocks } => {
                header.len() + blocks.iter().map(Vec::len).sum::<usize>()
            }
            Block::Stored { len, .. } => *len,
        }
    }
    fn write(&self, a: &Array, w: &mut dyn Write) -> std::io::Result<()> {
        match self {
            Block::Zlib { header, blocks } => {
                w.write_all(header)?;
                blocks.iter().try_for_each(|b| w.write_all(b))
            }
            Block::Stored { header, adlers, .. } => {
                w.write_all(header)?;
                let mut buf = Vec::with_capacity(ZLIB_BLOCK);
                for (k, adler) in adlers.iter().enumerate() {
                    buf.clear();
                    a.values.le_chunks(a.values.block_range(k), &mut |c| {
                        buf.extend_from_slice(c);
                        Ok(())
                    })?;
                    write_stored(w, &buf, *adler)?;
                }
                Ok(())
            }
            Block::Raw(_) => {
                w.write_all(&(a.values.byte_len() as u64).to_le_bytes())?;
                a.values.write_le(w)
            }
        }
    }
}

/// Write the tets and triangles of `mesh` with `fields` as raw binary VTU. Atomic.
pub fn write(path: &Path, mesh: &Mesh, fields: &Fields) -> Result<(), IoError> {
    write_atomic(path, |w| write_to(w, mesh, fields))
}

/// [`write()`] to a writer. A field shorter than the mesh's capacity is an error.
pub fn write_to(w: &mut dyn Write, mesh: &Mesh, fields: &Fields) -> std::io::Result<()> {
    write_with_point_fields_to(w, mesh, fields, &[])
}

/// [`write_to`], with vertex fields of any number of components (a transferred solution)
/// as point data after `fields`' own.
pub fn write_with_point_fields_to(
    w: &mut dyn Write,
    mesh: &Mesh,
    fields: &Fields,
    solution: &[Field],
) -> std::io::Result<()> {
    write_encoded_to(w, mesh, fields, solution, VtuEncoding::default())
}

/// XML attribute text: `&`, `<`, `>` and `"` escaped.
fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// [`write_with_point_fields_to`] in the given encoding.
pub fn write_encoded_to(
    w: &mut dyn Write,
    mesh: &Mesh,
    fields: &Fields,
    solution: &[Field],
    encoding: VtuEncoding,
) -> std::io::Result<()> {
    let short = |kind: &str, name: &str| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{kind} field `{name}` is too short"),
        )
    };
    for (name, v) in &fields.cell {
        if v.len() < mesh.tet_capacity() {
            return Err(short("cell", name));
        }
    }
    for (name, v) in &fields.point {
        if v.len() < mesh.vert_capacity() {
            return Err(short("point", name));
        }
    }
    use rayon::prelude::*;
    let verts: Vec<VertId> = mesh.verts().collect();
    let tets: Vec<_> = mesh.tets().collect();
    let tris: Vec<_> = mesh.tris().collect();
    let mut index = vec![0usize; mesh.vert_capacity()];
    for (i, v) in verts.iter().enumerate() {
        index[v.idx()] = i;
    }
    let (n_tets, n_tris) = (tets.len(), tris.len());
    let n_cells = n_tets + n_tris;
    let wide = verts.len() > i32::MAX as usize || 4 * n_cells > i32::MAX as usize;
    // Connectivity and offsets, in the narrowest integer type that holds them.
    let conn = |k: usize| {
        let id = if k < 4 * n_tets {
            mesh.tet(tets[k / 4])[k % 4]
        } else {
            let k = k - 4 * n_tets;
            mesh.tri(tris[k / 3])[k % 3]
        };
        index[id.idx()]
    };
    let offset = |c: usize| {
        if c < n_tets {
            4 * (c + 1)
        } else {
            4 * n_tets + 3 * (c - n_tets) + 3
        }
    };
    let n_conn = 4 * n_tets + 3 * n_tris;
    let (conn, offsets) = if wide {
        (
            Values::I64(Gen::new(n_conn, move |k| conn(k) as i64)),
            Values::I64(Gen::new(n_cells, move |c| offset(c) as i64)),
        )
    } else {
        (
            Values::I32(Gen::new(n_conn, move |k| conn(k) as i32)),
            Values::I32(Gen::new(n_cells, move |c| offset(c) as i32)),
        )
    };
    let points = Array {
        name: "Points".into(),
        components: 3,
        values: Values::F64(Gen::new(3 * verts.len(), |k| {
            mesh.coord(verts[k / 3]).to_array()[k % 3]
        })),
    };
    let cell_arrays = vec![
        Array {
            name: "connectivity".into(),
            components: 1,
            values: conn,
        },
        Array {
            name: "offsets".into(),
            components: 1,
            values: offsets,
        },
        Array {
            name: "types".into(),
            components: 1,
            values: Values::U8(Gen::new(n_cells, move |c| if c < n_tets { 10 } else { 5 })),
        },
    ];
    let entity = |c: usize| {
        if c < n_tets {
            GeomEntity::region(mesh.tet_region(tets[c]))
        } else {
            GeomEntity::face(mesh.tri_face(tris[c - n_tets]))
        }
    };
    let first_tags = mesh.physical.first_tags();
    let mut cell_data = vec![
        Array {
            name: "entity".into(),
            components: 1,
            values: Values::I32(Gen::new(n_cells, move |c| entity(c).tag)),
        },
        Array {
            name: "physical".into(),
            components: 1,
            // Cells come in long runs of one entity: each run's tag is looked up once.
            values: Values::I32(Gen {
                len: n_cells,
                fill: Box::new(move |start, out| {
                    let mut last: Option<(GeomEntity, i32)> = None;
                    for (j, o) in out.iter_mut().enumerate() {
                        let e = entity(start + j);
                        *o = match last {
                            Some((l, tag)) if l == e => tag,
                            _ => {
                                let tag = first_tags.get(&e).copied().unwrap_or(0);
                                last = Some((e, tag));
                                tag
                            }
                        };
                    }
                }),
            }),
        },
    ];
    for (name, vals) in &fields.cell {
        let tets = &tets;
        cell_data.push(Array {
            name: name.clone(),
            components: 1,
            values: Values::F32(Gen::new(n_cells, move |c| {
                if c < n_tets {
                    vals[tets[c].idx()] as f32
                } else {
                    f32::NAN
                }
            })),
        });
    }
    let mut point_data = Vec::new();
    for (name, vals) in &fields.point {
        let verts = &verts;
        point_data.push(Array {
            name: name.clone(),
            components: 1,
            values: Values::F32(Gen::new(verts.len(), move |k| vals[verts[k].idx()] as f32)),
        });
    }
    for f in solution {
        let (verts, c) = (&verts, f.components);
        point_data.push(Array {
            name: f.name.clone(),
            components: f.components,
            values: Values::F64(Gen::new(c * verts.len(), move |k| {
                f.at(verts[k / c])[k % c]
            })),
        });
    }
    let field_data: Vec<Array> = mesh
        .physical
        .all()
        .iter()
        .filter(|g| !g.name.is_empty())
        .map(|g| Array {
            name: g.name.clone(),
            components: 1,
            values: Values::I32(Gen::of(vec![g.tag, g.dim as i32])),
        })
        .collect();

    // Appended data of every array, in the order the header names them.
    let sections: [(&str, &[Array]); 5] = [
        ("FieldData", &field_data),
        ("Points", std::slice::from_ref(&points)),
        ("Cells", &cell_arrays),
        ("CellData", &cell_data),
        ("PointData", &point_data),
    ];
    let appended: Vec<Vec<Block>> = if encoding == VtuEncoding::Ascii {
        Vec::new()
    } else {
        // Every array's blocks at once, so small arrays do not leave a thread idle.
        sections
            .par_iter()
            .map(|(_, arrays)| {
                arrays
                    .par_iter()
                    .map(|a| Block::of(a, encoding))
                    .collect::<std::io::Result<Vec<_>>>()
            })
            .collect::<std::io::Result<Vec<_>>>()?
    };
    writeln!(w, r#"<?xml version="1.0"?>"#)?;
    write!(
        w,
        r#"<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64""#
    )?;
    if encoding == VtuEncoding::Zlib {
        write!(w, r#" compressor="vtkZLibDataCompressor""#)?;
    }
    writeln!(w, ">\n<UnstructuredGrid>")?;
    // The appended blocks go in the reverse order of the header's arrays. A reader may
    // rewrite each array's offset as it converts the blocks one after another (meshio does,
    // to base64 offsets) and then look the next block up by its offset: with the header in
    // the reverse order, the array still to convert always comes before every rewritten
    // one, so a rewritten offset that happens to equal it is never found first.
    let order: Vec<(usize, usize)> = appended
        .iter()
        .enumerate()
        .flat_map(|(s, arrays)| (0..arrays.len()).map(move |k| (s, k)))
        .rev()
        .collect();
    let mut offsets = vec![Vec::new(); appended.len()];
    for (s, arrays) in appended.iter().enumerate() {
        offsets[s] = vec![0usize; arrays.len()];
    }
    let mut at = 0usize;
    for &(s, k) in &order {
        offsets[s][k] = at;
        at += appended[s][k].len();
    }
    let array = |w: &mut dyn Write, s: usize, k: usize, a: &Array| -> std::io::Result<()> {
        let nc = if a.components > 1 || a.name == "Points" {
            format!(r#" NumberOfComponents="{}""#, a.components)
        } else {
            String::new()
        };
        let tuples = if s == 0 { r#" NumberOfTuples="2""# } else { "" };
        let head = format!(
            r#"<DataArray type="{}" Name="{}"{nc}{tuples}"#,
            a.values.vtk_type(),
            xml_escape(&a.name)
        );
        if encoding == VtuEncoding::Ascii {
            writeln!(w, r#"{head} format="ascii">"#)?;
            a.values.write_ascii(w, a.components)?;
            writeln!(w, "</DataArray>")
        } else {
            writeln!(
                w,
                r#"{head} format="appended" offset="{}"/>"#,
                offsets[s][k]
            )
        }
    };
    if !field_data.is_empty() {
        writeln!(w, "<FieldData>")?;
        for (k, a) in field_data.iter().enumerate() {
            array(w, 0, k, a)?;
        }
        writeln!(w, "</FieldData>")?;
    }
    writeln!(
        w,
        r#"<Piece NumberOfPoints="{}" NumberOfCells="{n_cells}">"#,
        mesh.n_verts()
    )?;
    for (s, (tag, arrays)) in sections.iter().enumerate().skip(1) {
        writeln!(w, "<{tag}>")?;
        for (k, a) in arrays.iter().enumerate() {
            array(w, s, k, a)?;
        }
        writeln!(w, "</{tag}>")?;
    }
    writeln!(w, "</Piece>\n</UnstructuredGrid>")?;
    if encoding != VtuEncoding::Ascii {
        w.write_all(b"<AppendedData encoding=\"raw\">\n_")?;
        for &(s, k) in &order {
            appended[s][k].write(&sections[s].1[k], w)?;
        }
        // A newline before the closing tag: readers (meshio) cut the data at the last one.
        w.write_all(b"\n</AppendedData>\n")?;
    }
    writeln!(w, "</VTKFile>")
}

// ---------------------------------------------------------------- reading

/// A VTU file split into its XML text and its appended data.
struct VtuFile<'a> {
    path: &'a Path,
    /// The XML up to `<AppendedData` (the whole file when there is none).
    text: &'a str,
    /// The appended bytes after the `_` marker, and whether they are base64.
    appended: Option<(&'a [u8], bool)>,
    /// `compressor="vtkZLibDataCompressor"`.
    zlib: bool,
    /// Header words are 64-bit (`header_type="UInt64"`), else 32-bit.
    header64: bool,
}

/// One `<DataArray>`: its attributes, and where its inline text is.
struct ArrayRef<'a> {
    head: &'a str,
    body: &'a str,
    /// Byte offset of the array's start tag in the file.
    at: usize,
}

fn attr(head: &str, key: &str) -> Option<String> {
    let pat = format!(" {key}=\"");
    let k = head.find(&pat)? + pat.len();
    let end = head[k..].find('"')?;
    Some(head[k..k + end].to_string())
}

/// Decode standard base64 (padding optional, whitespace ignored); None on a bad character.
fn base64_decode(text: &[u8]) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(text.len() / 4 * 3);
    let (mut acc, mut bits) = (0u32, 0u32);
    for &c in text {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            b'=' => {
                // Padding ends a block; base64 streams may be concatenated after it.
                acc = 0;
                bits = 0;
                continue;
            }
            c if c.is_ascii_whitespace() => continue,
            _ => return None,
        };
        acc = (acc << 6) | v as u32;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Some(out)
}

impl<'a> VtuFile<'a> {
    fn new(path: &'a Path, bytes: &'a [u8]) -> Result<Self, IoError> {
        let marker = b"<AppendedData";
        let split = bytes.windows(marker.len()).position(|w| w == marker);
        let text_bytes = &bytes[..split.unwrap_or(bytes.len())];
        let text = std::str::from_utf8(text_bytes).map_err(|e| {
            IoError::new(
                path,
                format!(
                    "byte {} is not text (UTF-8) in the XML part of the file",
                    e.valid_up_to()
                ),
            )
        })?;
        if !text.contains("<VTKFile") || !text.contains("UnstructuredGrid") {
            return Err(IoError::new(path, "not a VTK UnstructuredGrid (.vtu) file"));
        }
        let root_end = text
            .find("<VTKFile")
            .and_then(|s| text[s..].find('>').map(|e| s + e));
        let root = root_end.map_or("", |e| &text[..e]);
        if root.contains("byte_order=\"BigEndian\"") {
            return Err(IoError::new(path, "big-endian VTU is not supported"));
        }
        let zlib = match attr(root, "compressor").as_deref() {
            None => false,
            Some("vtkZLibDataCompressor") => true,
            Some(c) => {
                return Err(IoError::new(
                    path,
                    format!("compressor {c} is not supported (only vtkZLibDataCompressor)"),
                ))
            }
        };
        let header64 = attr(root, "header_type").as_deref() == Some("UInt64");
        let appended = match split {
            None => None,
            Some(s) => {
                let rest = &bytes[s..];
                let close = rest
                    .iter()
                    .position(|b| *b == b'>')
                    .ok_or_else(|| IoError::new(path, "<AppendedData is not closed".to_string()))?;
                let tag = String::from_utf8_lossy(&rest[..close]).into_owned();
                let base64 = tag.contains("encoding=\"base64\"");
                let under = rest[close..]
                    .iter()
                    .position(|b| *b == b'_')
                    .ok_or_else(|| IoError::new(path, "appended data without its `_` marker"))?;
                Some((&rest[close + under + 1..], base64))
            }
        };
        Ok(VtuFile {
            path,
            text,
            appended,
            zlib,
            header64,
        })
    }

    fn line_of(&self, off: usize) -> usize {
        1 + self.text[..off.min(self.text.len())].matches('\n').count()
    }

    fn err(&self, off: usize, fault: String) -> IoError {
        IoError {
            path: self.path.to_path_buf(),
            location: Some(Location::Line(self.line_of(off))),
            fault,
        }
    }

    /// The `<DataArray>`s inside the first `<section>` (all when `name` is None, else the
    /// one named `name`).
    fn arrays(&self, section: &str) -> Result<Vec<ArrayRef<'a>>, IoError> {
        let text = self.text;
        let Some(start) = text.find(&format!("<{section}")) else {
            return Ok(Vec::new());
        };
        // A self-closed section (`<PointData/>`) has no arrays.
        let open_end = start + text[start..].find('>').unwrap_or(0);
        if text[..open_end].ends_with('/') {
            return Ok(Vec::new());
        }
        let end = text[start..]
            .find(&format!("</{section}>"))
            .map(|e| start + e)
            .ok_or_else(|| self.err(start, format!("<{section}> is not closed")))?;
        let mut out = Vec::new();
        let mut pos = start;
        while let Some(k) = text[pos..end].find("<DataArray") {
            let open = pos + k;
            let close = open
                + text[open..end]
                    .find('>')
                    .ok_or_else(|| self.err(open, "unclosed <DataArray".into()))?;
            let head = &text[open..close];
            if head.ends_with('/') {
                out.push(ArrayRef {
                    head,
                    body: "",
                    at: open,
                });
                pos = close + 1;
                continue;
            }
            let body_end = close
                + text[close..end]
                    .find("</DataArray>")
                    .ok_or_else(|| self.err(open, "<DataArray> is not closed".into()))?;
            out.push(ArrayRef {
                head,
                body: &text[close + 1..body_end],
                at: open,
            });
            pos = body_end;
        }
        Ok(out)
    }

    fn named(&self, section: &str, name: &str) -> Result<ArrayRef<'a>, IoError> {
        self.arrays(section)?
            .into_iter()
            .find(|a| attr(a.head, "Name").as_deref() == Some(name))
            .ok_or_else(|| IoError::new(self.path, format!("no {name} data array in <{section}>")))
    }

    /// A header word of a binary block at `b[at..]`.
    fn word(&self, b: &[u8], at: usize) -> Option<u64> {
        if self.header64 {
            let s = b.get(at..at + 8)?;
            Some(u64::from_le_bytes(s.try_into().ok()?))
        } else {
            let s = b.get(at..at + 4)?;
            Some(u32::from_le_bytes(s.try_into().ok()?) as u64)
        }
    }

    /// The data bytes of one binary block (header + data) at the start of `b`, with the
    /// number of bytes the block takes.
    fn block(&self, b: &[u8], a: &ArrayRef) -> Result<(Vec<u8>, usize), IoError> {
        let bad = |what: &str| self.err(a.at, format!("{}: {what}", array_name(a)));
        let ws: usize = if self.header64 { 8 } else { 4 };
        if !self.zlib {
            let n = self
                .word(b, 0)
                .ok_or_else(|| bad("truncated block header"))? as usize;
            let data = b
                .get(ws..ws.saturating_add(n))
                .ok_or_else(|| bad("the data is shorter than its header says"))?;
            return Ok((data.to_vec(), ws + n));
        }
        let blocks = self
            .word(b, 0)
            .ok_or_else(|| bad("truncated block header"))? as usize;
        if blocks > b.len() / ws {
            return Err(bad("more compressed blocks than the file holds"));
        }
        let mut sizes = Vec::with_capacity(blocks);
        for k in 0..blocks {
            sizes.push(
                self.word(b, (3 + k) * ws)
                    .ok_or_else(|| bad("truncated block header"))? as usize,
            );
        }
        let block_size = self.word(b, ws).ok_or_else(|| bad("truncated header"))? as usize;
        let mut at = (3 + blocks) * ws;
        let mut out = Vec::new();
        for s in sizes {
            let c = b
                .get(at..at.saturating_add(s))
                .ok_or_else(|| bad("a compressed block runs past the end of the file"))?;
            let cap = block_size.clamp(1, 1 << 30) as u64 + 1;
            let mut z = flate2::read::ZlibDecoder::new(c).take(cap);
            z.read_to_end(&mut out)
                .map_err(|e| bad(&format!("bad zlib data: {e}")))?;
            at += s;
        }
        Ok((out, at))
    }

    /// The values of an array, as f64 (every VTK numeric type).
    fn values(&self, a: &ArrayRef) -> Result<Vec<f64>, IoError> {
        let name = array_name(a);
        let format = attr(a.head, "format").unwrap_or_else(|| "ascii".into());
        let ty = attr(a.head, "type").unwrap_or_default();
        let bytes = match format.as_str() {
            "ascii" => {
                return a
                    .body
                    .split_ascii_whitespace()
                    .map(|t| {
                        t.parse::<f64>()
                            .map_err(|_| self.err(a.at, format!("{name}: `{t}` is not a number")))
                    })
                    .collect();
            }
            "binary" => {
                let raw = base64_decode(a.body.trim().as_bytes())
                    .ok_or_else(|| self.err(a.at, format!("{name}: not valid base64")))?;
                self.decode_inline(&raw, a)?
            }
            "appended" => {
                let (data, base64) = self.appended.ok_or_else(|| {
                    self.err(
                        a.at,
                        format!("{name}: appended, but there is no <AppendedData>"),
                    )
                })?;
                let off: usize = attr(a.head, "offset")
                    .and_then(|o| o.trim().parse().ok())
                    .ok_or_else(|| self.err(a.at, format!("{name}: no valid offset")))?;
                if base64 {
                    let rest = data
                        .get(off..)
                        .ok_or_else(|| self.err(a.at, format!("{name}: offset past the end")))?;
                    let end = rest
                        .iter()
                        .position(|b| *b == b'<' || b.is_ascii_whitespace())
                        .unwrap_or(rest.len());
                    let raw = base64_decode(&rest[..end])
                        .ok_or_else(|| self.err(a.at, format!("{name}: not valid base64")))?;
                    self.block(&raw, a)?.0
                } else {
                    let rest = data
                        .get(off..)
                        .ok_or_else(|| self.err(a.at, format!("{name}: offset past the end")))?;
                    self.block(rest, a)?.0
                }
            }
            f => return Err(self.err(a.at, format!("{name}: unknown format `{f}`"))),
        };
        decode_numbers(&bytes, &ty).ok_or_else(|| {
            self.err(
                a.at,
                format!(
                    "{name}: {} bytes are not a whole number of {ty}",
                    bytes.len()
                ),
            )
        })
    }

    /// Inline base64 data: the header and data may be encoded together or apart (VTK
    /// encodes them apart when compressed); decoding them as one stream covers both.
    fn decode_inline(&self, raw: &[u8], a: &ArrayRef) -> Result<Vec<u8>, IoError> {
        self.block(raw, a).map(|(d, _)| d)
    }
}

fn array_name(a: &ArrayRef) -> String {
    match attr(a.head, "Name") {
        Some(n) => format!("data array `{n}`"),
        None => "data array".into(),
    }
}

/// Little-endian numbers of VTK type `ty` as f64; None for an unknown type or a length that
/// is not a multiple of the type's size.
fn decode_numbers(b: &[u8], ty: &str) -> Option<Vec<f64>> {
    macro_rules! dec {
        ($t:ty, $n:literal) => {{
            if b.len() % $n != 0 {
                return None;
            }
            b.chunks_exact($n)
                .map(|c| <$t>::from_le_bytes(c.try_into().unwrap_or([0; $n])) as f64)
                .collect()
        }};
    }
    Some(match ty {
        "Float64" => dec!(f64, 8),
        "Float32" => dec!(f32, 4),
        "Int64" => dec!(i64, 8),
        "UInt64" => dec!(u64, 8),
        "Int32" => dec!(i32, 4),
        "UInt32" => dec!(u32, 4),
        "Int16" => dec!(i16, 2),
        "UInt16" => dec!(u16, 2),
        "Int8" => b.iter().map(|x| *x as i8 as f64).collect(),
        "UInt8" => b.iter().map(|x| *x as f64).collect(),
        _ => return None,
    })
}

/// Every point data array of a VTU file (ASCII or binary): `(name, components, values)`,
/// values point after point. An array whose value count is not a multiple of its
/// components is refused naming the line of its start tag.
pub fn point_data(path: &Path, bytes: &[u8]) -> Result<Vec<(String, usize, Vec<f64>)>, IoError> {
    let f = VtuFile::new(path, bytes)?;
    let mut out = Vec::new();
    for a in f.arrays("PointData")? {
        let name = attr(a.head, "Name").unwrap_or_else(|| format!("array_{}", out.len() + 1));
        let k: usize = match attr(a.head, "NumberOfComponents") {
            None => 1,
            Some(s) => s
                .parse()
                .ok()
                .filter(|k| (1..=9).contains(k))
                .ok_or_else(|| f.err(a.at, format!("point data `{name}`: {s} components")))?,
        };
        let values = f.values(&a)?;
        if values.len() % k != 0 {
            return Err(f.err(
                a.at,
                format!(
                    "point data `{name}`: {} values for {k} components",
                    values.len()
                ),
            ));
        }
        out.push((name, k, values));
    }
    Ok(out)
}

/// Read a VTU of linear tets (VTK type 10), as cadapt, meshio and ParaView write it; the
/// triangles, lines and vertices beside them (VTK types 5, 3, 1) are skipped. The mesh
/// carries no classification; classify it onto a model. Other cell types are refused,
/// naming the fault.
pub fn read(path: &Path) -> Result<crate::io::MeshFile, IoError> {
    parse(path, &crate::io::read_bytes(path)?)
}

/// Parse the bytes of a VTU file; `path` names it in errors.
pub fn parse(path: &Path, bytes: &[u8]) -> Result<crate::io::MeshFile, IoError> {
    let f = VtuFile::new(path, bytes)?;
    let pts_ref = f
        .arrays("Points")?
        .into_iter()
        .next()
        .ok_or_else(|| IoError::new(path, "no points data array in <Points>"))?;
    let pts = f.values(&pts_ref)?;
    if pts.len() % 3 != 0 {
        return Err(f.err(
            pts_ref.at,
            format!("{} point coordinates is not a multiple of 3", pts.len()),
        ));
    }
    let conn_ref = f.named("Cells", "connectivity")?;
    let offs_ref = f.named("Cells", "offsets")?;
    let types_ref = f.named("Cells", "types")?;
    let conn = f.values(&conn_ref)?;
    let offs = f.values(&offs_ref)?;
    let types = f.values(&types_ref)?;
    let mut file = crate::io::MeshFile::default();
    let n = pts.len() / 3;
    file.mesh.reserve(n, types.len());
    for i in 0..n {
        let x = glam::DVec3::new(pts[3 * i], pts[3 * i + 1], pts[3 * i + 2]);
        if let Some(fault) = crate::io::coord_fault(x) {
            return Err(f.err(pts_ref.at, format!("point {i} {fault}")));
        }
        file.mesh.add_vertex(x, None, NO_PARAMS);
        file.node_tags.push(i as u64 + 1);
    }
    if offs.len() != types.len() {
        return Err(f.err(
            offs_ref.at,
            format!("{} offsets for {} cells", offs.len(), types.len()),
        ));
    }
    let mut start = 0usize;
    for (c, (o, ty)) in offs.iter().zip(&types).enumerate() {
        let nodes = match *ty as i64 {
            10 => 4,
            5 => 3,
            3 => 2,
            1 => 1,
            t => {
                return Err(f.err(
                    types_ref.at,
                    format!(
                        "cell {c} has VTK type {t}: only linear tetrahedra (10) are supported, \
                         with triangles, lines and vertices beside them"
                    ),
                ))
            }
        };
        let end = *o as usize;
        if *o < 0.0 || o.fract() != 0.0 || end != start + nodes || end > conn.len() {
            return Err(f.err(
                offs_ref.at,
                format!("cell {c}: offset {o} does not close {nodes} nodes"),
            ));
        }
        if nodes == 4 {
            let mut v = [VertId(0); 4];
            for (k, slot) in v.iter_mut().enumerate() {
                let i = conn[start + k];
                if !(i >= 0.0 && i.fract() == 0.0 && (i as usize) < n) {
                    return Err(f.err(
                        conn_ref.at,
                        format!("cell {c} uses point {i}, but there are {n}"),
                    ));
                }
                *slot = VertId::from_idx(i as usize);
            }
            if (0..4).any(|i| (0..i).any(|j| v[i] == v[j])) {
                return Err(f.err(conn_ref.at, format!("cell {c} repeats a point")));
            }
            file.mesh.add_tet(v, 0);
        }
        start = end;
    }
    Ok(file)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{fixtures, PhysicalGroup, PhysicalGroups};

    #[test]
    fn every_encoding_reads_back_the_same_mesh_and_fields() {
        let mut mesh = fixtures::kuhn_grid(2);
        mesh.physical = PhysicalGroups::new([PhysicalGroup {
            dim: 3,
            tag: 7,
            name: "fluid & <air>".into(),
            entities: vec![1],
        }]);
        let f = Field::sample("u", 3, &mesh, |x, o| o.copy_from_slice(&[x.x, x.y, -x.z]));
        let fields = Fields {
            cell: vec![("eta".into(), vec![0.5; mesh.tet_capacity()])],
            point: vec![("h".into(), vec![0.25; mesh.vert_capacity()])],
        };
        let mut sizes = Vec::new();
        for enc in [VtuEncoding::Raw, VtuEncoding::Zlib, VtuEncoding::Ascii] {
            let mut buf = Vec::new();
            write_encoded_to(&mut buf, &mesh, &fields, std::slice::from_ref(&f), enc).unwrap();
            sizes.push(buf.len());
            let p = Path::new("m.vtu");
            let back = parse(p, &buf).unwrap();
            assert_eq!(back.mesh.n_tets(), mesh.n_tets(), "{enc:?}");
            assert_eq!(back.mesh.n_tris(), 0, "triangles are skipped on reading");
            let pd = point_data(p, &buf).unwrap();
            assert_eq!(pd.len(), 2);
            assert_eq!((pd[1].0.as_str(), pd[1].1), ("u", 3));
            let want: Vec<f64> = mesh.verts().flat_map(|v| f.at(v).to_vec()).collect();
            assert_eq!(pd[1].2, want, "{enc:?}");
        }
        assert!(sizes[1] < sizes[0], "zlib smaller than raw: {sizes:?}");
    }

    /// Pseudo-random values (a linear congruential sequence): what deflate cannot shrink.
    fn noise(n: usize) -> Vec<f64> {
        let mut x = 0x2545_f491_4f6c_dd1du64;
        (0..n)
            .map(|_| {
                x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                f64::from_bits(0x3ff0_0000_0000_0000 | (x >> 12))
            })
            .collect()
    }

    #[test]
    fn stored_streams_are_zlib_of_their_stated_length_and_checksum() {
        use std::io::Read;
        for n in [
            0,
            1,
            STORED_MAX,
            STORED_MAX + 1,
            ZLIB_BLOCK,
            3 * STORED_MAX + 7,
        ] {
            let data: Vec<u8> = (0..n).map(|k| (k * 7 + k / 251) as u8).collect();
            let mut z = Vec::new();
            write_stored(&mut z, &data, adler2::adler32_slice(&data)).unwrap();
            assert_eq!(z.len(), stored_len(n), "n = {n}");
            let mut back = Vec::new();
            flate2::read::ZlibDecoder::new(&z[..])
                .read_to_end(&mut back)
                .unwrap();
            assert_eq!(back, data, "n = {n}");
            // The decoder checks the checksum: a wrong one is refused.
            let mut bad = Vec::new();
            write_stored(&mut bad, &data, adler2::adler32_slice(&data) ^ 1).unwrap();
            let mut sink = Vec::new();
            let refused = flate2::read::ZlibDecoder::new(&bad[..]).read_to_end(&mut sink);
            assert!(refused.is_err(), "n = {n}: a wrong Adler-32 was accepted");
        }
    }

    #[test]
    fn zlib_blocks_decode_to_the_values_whether_stored_or_deflated() {
        use std::io::Read;
        let n = ZLIB_BLOCK / 8 * 3 + 100; // three whole blocks and a partial one
        for (values, stored) in [(noise(n), true), (vec![0.5; n], false)] {
            let a = Array {
                name: "x".into(),
                components: 1,
                values: Values::F64(Gen::of(values.clone())),
            };
            let block = Block::of(&a, VtuEncoding::Zlib).unwrap();
            assert_eq!(matches!(block, Block::Stored { .. }), stored);
            let mut out = Vec::new();
            block.write(&a, &mut out).unwrap();
            assert_eq!(out.len(), block.len());
            let word = |k: usize| u64::from_le_bytes(out[8 * k..8 * k + 8].try_into().unwrap());
            let (blocks, size, last) = (word(0) as usize, word(1) as usize, word(2) as usize);
            assert_eq!((blocks, size, last), (4, ZLIB_BLOCK, 8 * n % ZLIB_BLOCK));
            let mut at = 8 * (3 + blocks);
            let mut back = Vec::new();
            for k in 0..blocks {
                let len = word(3 + k) as usize;
                flate2::read::ZlibDecoder::new(&out[at..at + len])
                    .read_to_end(&mut back)
                    .unwrap();
                at += len;
            }
            assert_eq!(at, out.len());
            let back: Vec<f64> = back
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                .collect();
            assert_eq!(back, values);
        }
    }

    #[test]
    fn base64_decodes_padded_and_concatenated_streams() {
        assert_eq!(base64_decode(b"TWFu").unwrap(), b"Man");
        assert_eq!(base64_decode(b"TWE=TQ==").unwrap(), b"MaM");
        assert!(base64_decode(b"TW!u").is_none());
    }
}
