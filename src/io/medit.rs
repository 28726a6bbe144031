//! Medit `.mesh` (ASCII, read and write) and `.sol` (ASCII `SolAtVertices`, read and write),
//! the formats MMG and refine read; their binary forms `.meshb`/`.solb` are in
//! [`super::meshb`], which shares this module's records and their meaning.
//!
//! References: read, a tet's is taken as its region tag, a triangle's as its model face, an
//! edge's as its model edge, and each distinct reference of a cell kind also becomes an
//! unnamed physical group of that dimension (Medit's references are what a solver reads its
//! boundary conditions from; classification onto a CAD model renames entities but carries
//! the groups). Written, a cell's reference is its entity tag or its physical group's
//! ([`Refs`]). A vertex's reference carries no dimension, so vertex classification is
//! derived from the cells: the lowest-dimension cell kind that holds it, when all such cells
//! agree on one entity; where segments of several model edges meet (or `Corners` lists the
//! vertex) it is a model vertex tagged by its reference. A file without triangles carries no
//! boundary classification and is read as an unclassified mesh.

use super::{coord_fault, read_bytes, write_atomic, Cursor, IoError, MeshFile};
use crate::mesh::{GeomEntity, Mesh, PhysicalGroup, PhysicalGroups, VertId, NO_PARAMS};
use glam::DVec3;
use std::path::Path;

/// Keywords whose records are skipped, with the numbers per record.
fn skipped_width(kw: &str) -> Option<usize> {
    Some(match kw {
        "Corners" | "Ridges" | "RequiredVertices" | "RequiredEdges" | "RequiredTriangles"
        | "RequiredTetrahedra" => 1,
        "NormalAtVertices" | "TangentAtVertices" => 2,
        "Normals" | "Tangents" => 3,
        _ => return None,
    })
}

/// Read a Medit ASCII `.mesh` file. `#` starts a comment that runs to the end of its line.
pub fn read(path: &Path) -> Result<MeshFile, IoError> {
    parse(path, &read_bytes(path)?)
}

/// Parse the bytes of a Medit ASCII `.mesh` file; `path` names it in errors.
pub fn parse(path: &Path, data: &[u8]) -> Result<MeshFile, IoError> {
    let mut c = Cursor::new(path, data);
    c.comment = Some(b'#');
    let mut file = MeshFile::default();
    let mut corners: Vec<usize> = Vec::new();
    let mut vert_ref: Vec<i32> = Vec::new();
    let mut saw_version = false;
    let mut nv = 0usize;
    let index = |c: &mut Cursor, nv: usize| -> Result<VertId, IoError> {
        let i: i64 = c.parse("a vertex index")?;
        if i < 1 || i as usize > nv {
            return Err(c.err(format!("vertex index {i} is out of range 1..{nv}")));
        }
        Ok(VertId::from_idx(i as usize - 1))
    };
    while let Some(kw) = c.try_token()? {
        let limit = c.remaining() as u64;
        match kw {
            "MeshVersionFormatted" => {
                let v: i32 = c.parse("the format version")?;
                if !(1..=4).contains(&v) {
                    return Err(c.err(format!("MeshVersionFormatted {v} is not 1..4")));
                }
                saw_version = true;
            }
            "Dimension" => {
                let d: i32 = c.parse("the dimension")?;
                if d != 3 {
                    return Err(c.err(format!(
                        "dimension {d}: cadapt adapts 3D meshes (Dimension 3)"
                    )));
                }
            }
            "Vertices" => {
                if nv > 0 {
                    return Err(c.err("a second `Vertices` section (only one is allowed)"));
                }
                nv = c.count("the number of vertices", limit)?;
                // A vertex line takes at least 8 bytes ("0 0 0 0\n").
                let cap = c.capacity_for(nv, 8);
                file.mesh.reserve(cap, 0);
                for i in 0..nv {
                    let x = DVec3::new(c.parse("x")?, c.parse("y")?, c.parse("z")?);
                    let r: i32 = c.parse("a vertex reference")?;
                    if let Some(fault) = coord_fault(x) {
                        return Err(c.err(format!("vertex {} {fault}", i + 1)));
                    }
                    file.mesh.add_vertex(x, None, NO_PARAMS);
                    file.node_tags.push(i as u64 + 1);
                    vert_ref.push(r);
                }
            }
            "Edges" => {
                let n = c.count("the number of edges", limit)?;
                for _ in 0..n {
                    let v = [index(&mut c, nv)?, index(&mut c, nv)?];
                    let r: i32 = c.parse("an edge reference")?;
                    if v[0] == v[1] {
                        return Err(c.err("an edge repeats a vertex"));
                    }
                    file.mesh.add_seg(v, r);
                }
            }
            "Triangles" => {
                let n = c.count("the number of triangles", limit)?;
                for _ in 0..n {
                    let v = [index(&mut c, nv)?, index(&mut c, nv)?, index(&mut c, nv)?];
                    let r: i32 = c.parse("a triangle reference")?;
                    if v[0] == v[1] || v[1] == v[2] || v[0] == v[2] {
                        return Err(c.err("a triangle repeats a vertex"));
                    }
                    file.mesh.add_tri(v, r);
                }
            }
            "Tetrahedra" => {
                let n = c.count("the number of tetrahedra", limit)?;
                // A tetrahedron line takes at least 10 bytes ("1 2 3 4 0\n").
                file.mesh.reserve(0, c.capacity_for(n, 10));
                for _ in 0..n {
                    let mut v = [VertId(0); 4];
                    for s in &mut v {
                        *s = index(&mut c, nv)?;
                    }
                    let r: i32 = c.parse("a tetrahedron reference")?;
                    if (0..4).any(|i| (0..i).any(|j| v[i] == v[j])) {
                        return Err(c.err("a tetrahedron repeats a vertex"));
                    }
                    file.mesh.add_tet(v, r);
                }
            }
            "Corners" => {
                let n = c.count("the number of corners", limit)?;
                for _ in 0..n {
                    corners.push(index(&mut c, nv)?.idx());
                }
            }
            "End" => break,
            "Quadrilaterals" | "Hexahedra" | "Prisms" | "Pyramids" => {
                return Err(c.err(format!(
                    "`{kw}` is not supported: cadapt reads tetrahedral meshes"
                )))
            }
            kw if skipped_width(kw).is_some() => {
                let n = c.count("a record count", limit)?;
                for _ in 0..n * skipped_width(kw).unwrap_or(1) {
                    c.token("a record value")?;
                }
            }
            kw => return Err(c.err(format!("unknown Medit keyword `{kw}`"))),
        }
    }
    if !saw_version {
        return Err(IoError::new(
            path,
            "not a Medit mesh (no MeshVersionFormatted)",
        ));
    }
    complete_from_references(&mut file, &vert_ref, &corners);
    Ok(file)
}

/// Complete a mesh whose cells carry Medit references (read from `.mesh`/`.meshb`, or built
/// from arrays): vertex classification derived from the cells (`vert_ref`: each vertex's
/// reference, `corners`: 0-based vertices on model vertices) and an unnamed physical group
/// per distinct reference of each cell kind. A mesh without triangles is left unclassified.
pub fn complete_from_references(file: &mut MeshFile, vert_ref: &[i32], corners: &[usize]) {
    derive_vertex_classification(&mut file.mesh, vert_ref, corners);
    if file.mesh.n_tris() == 0 {
        return;
    }
    let mesh = &file.mesh;
    let mut refs: Vec<(u8, i32)> = mesh
        .segs()
        .map(|s| (1, mesh.seg_edge(s)))
        .chain(mesh.tris().map(|f| (2, mesh.tri_face(f))))
        .chain(mesh.tets().map(|t| (3, mesh.tet_region(t))))
        .collect();
    refs.sort_unstable();
    refs.dedup();
    file.mesh.physical = PhysicalGroups::new(refs.into_iter().map(|(dim, r)| PhysicalGroup {
        dim,
        tag: r,
        name: String::new(),
        entities: vec![r],
    }));
}

/// Vertex classification from the cells (see the module documentation).
fn derive_vertex_classification(mesh: &mut Mesh, vert_ref: &[i32], corners: &[usize]) {
    if mesh.n_tris() == 0 {
        mesh.clear_classification();
        return;
    }
    const NONE: i64 = i64::MIN;
    const MIXED: i64 = i64::MAX;
    let n = mesh.vert_capacity();
    // Per dimension, the single tag seen at each vertex (or MIXED, or NONE).
    let mut seen = vec![[NONE; 3]; n];
    let mut note = |v: VertId, d: usize, tag: i32| {
        let s = &mut seen[v.idx()][d];
        *s = match *s {
            NONE => tag as i64,
            x if x == tag as i64 => x,
            _ => MIXED,
        };
    };
    for s in mesh.segs() {
        for v in mesh.seg(s) {
            note(v, 0, mesh.seg_edge(s));
        }
    }
    for f in mesh.tris() {
        for v in mesh.tri(f) {
            note(v, 1, mesh.tri_face(f));
        }
    }
    for t in mesh.tets() {
        for v in mesh.tet(t) {
            note(v, 2, mesh.tet_region(t));
        }
    }
    // A vertex ending a model edge (one segment of it) is a model vertex too.
    let mut seg_uses = vec![0u32; n];
    for s in mesh.segs() {
        for v in mesh.seg(s) {
            seg_uses[v.idx()] += 1;
        }
    }
    let mut is_corner = vec![false; n];
    for &i in corners {
        is_corner[i] = true;
    }
    let verts: Vec<VertId> = mesh.verts().collect();
    for v in verts {
        let s = seen[v.idx()];
        let i = v.idx();
        let class = if is_corner[i] || s[0] == MIXED || seg_uses[i] == 1 {
            Some(GeomEntity::vertex(vert_ref[i]))
        } else if s[0] != NONE {
            Some(GeomEntity::edge(s[0] as i32))
        } else if s[1] != NONE && s[1] != MIXED {
            Some(GeomEntity::face(s[1] as i32))
        } else if s[1] == NONE && s[2] != NONE && s[2] != MIXED {
            Some(GeomEntity::region(s[2] as i32))
        } else {
            None
        };
        mesh.set_vert_class(v, class, NO_PARAMS);
    }
}

/// What a written cell's reference is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Refs {
    /// Per cell kind: the physical group's tag where the mesh has physical groups of that
    /// dimension, else the entity tag.
    #[default]
    Auto,
    /// The model entity's tag (the classification; what cadapt's own reader takes back).
    Entity,
    /// The tag of the entity's physical group (the lowest, for an entity in several), 0 for
    /// an entity in none: the boundary-condition numbers a solver reads. Group names have
    /// no place in the format and are lost.
    Physical,
}

/// A mesh as Medit records: 1-based vertex indices, references chosen by [`Refs`].
pub(crate) struct Records {
    /// Position and reference of each vertex.
    pub verts: Vec<(DVec3, i32)>,
    /// Segments on model edges (written as `Edges`, every one also a `Ridges` entry).
    pub edges: Vec<([usize; 2], i32)>,
    /// Vertices on model vertices.
    pub corners: Vec<usize>,
    /// Triangles.
    pub tris: Vec<([usize; 3], i32)>,
    /// Tetrahedra.
    pub tets: Vec<([usize; 4], i32)>,
}

impl Records {
    /// The records of `mesh`, live entities renumbered densely in id order.
    pub(crate) fn of(mesh: &Mesh, refs: Refs) -> Self {
        let groups = &mesh.physical;
        let physical = |dim: u8| match refs {
            Refs::Entity => false,
            Refs::Physical => true,
            Refs::Auto => groups.has_dim(dim),
        };
        let by_dim = [physical(0), physical(1), physical(2), physical(3)];
        let first_tags = groups.first_tags();
        let reference = |e: GeomEntity| {
            if by_dim[e.dim as usize] {
                first_tags.get(&e).copied().unwrap_or(0)
            } else {
                e.tag
            }
        };
        let mut index = vec![0usize; mesh.vert_capacity()];
        for (i, v) in mesh.verts().enumerate() {
            index[v.idx()] = i + 1;
        }
        Records {
            verts: mesh
                .verts()
                .map(|v| (mesh.coord(v), mesh.vert_class(v).map_or(0, reference)))
                .collect(),
            edges: mesh
                .segs()
                .map(|s| {
                    let [a, b] = mesh.seg(s);
                    (
                        [index[a.idx()], index[b.idx()]],
                        reference(GeomEntity::edge(mesh.seg_edge(s))),
                    )
                })
                .collect(),
            corners: mesh
                .verts()
                .filter(|v| mesh.vert_class(*v).is_some_and(|e| e.dim == 0))
                .map(|v| index[v.idx()])
                .collect(),
            tris: mesh
                .tris()
                .map(|f| {
                    (
                        mesh.tri(f).map(|v| index[v.idx()]),
                        reference(GeomEntity::face(mesh.tri_face(f))),
                    )
                })
                .collect(),
            tets: mesh
                .tets()
                .map(|t| {
                    (
                        mesh.tet(t).map(|v| index[v.idx()]),
                        reference(GeomEntity::region(mesh.tet_region(t))),
                    )
                })
                .collect(),
        }
    }
}

/// Write `mesh` as Medit ASCII (version 2, double precision): vertices, `Edges` (segments),
/// `Triangles`, `Tetrahedra`, and `Corners` and `Ridges` for vertices on model vertices and
/// all segments, so MMG keeps them; references by [`Refs::Auto`]. Live entities are
/// renumbered densely in id order. Atomic.
pub fn write(path: &Path, mesh: &Mesh) -> Result<(), IoError> {
    write_atomic(path, |w| write_to(w, mesh))
}

/// [`write()`] to a writer.
pub fn write_to(w: &mut dyn std::io::Write, mesh: &Mesh) -> std::io::Result<()> {
    write_with(w, mesh, Refs::Auto)
}

/// [`write_to`] with the references chosen by `refs`.
pub fn write_with(w: &mut dyn std::io::Write, mesh: &Mesh, refs: Refs) -> std::io::Result<()> {
    let r = Records::of(mesh, refs);
    writeln!(w, "MeshVersionFormatted 2\n\nDimension 3\n")?;
    writeln!(w, "Vertices\n{}", r.verts.len())?;
    for (x, rf) in &r.verts {
        writeln!(w, "{:?} {:?} {:?} {rf}", x.x, x.y, x.z)?;
    }
    if !r.edges.is_empty() {
        writeln!(w, "\nEdges\n{}", r.edges.len())?;
        for ([a, b], rf) in &r.edges {
            writeln!(w, "{a} {b} {rf}")?;
        }
        writeln!(w, "\nRidges\n{}", r.edges.len())?;
        for i in 0..r.edges.len() {
            writeln!(w, "{}", i + 1)?;
        }
    }
    if !r.corners.is_empty() {
        writeln!(w, "\nCorners\n{}", r.corners.len())?;
        for c in &r.corners {
            writeln!(w, "{c}")?;
        }
    }
    if !r.tris.is_empty() {
        writeln!(w, "\nTriangles\n{}", r.tris.len())?;
        for ([a, b, c], rf) in &r.tris {
            writeln!(w, "{a} {b} {c} {rf}")?;
        }
    }
    writeln!(w, "\nTetrahedra\n{}", r.tets.len())?;
    for ([a, b, c, d], rf) in &r.tets {
        writeln!(w, "{a} {b} {c} {d} {rf}")?;
    }
    writeln!(w, "\nEnd")
}

/// Values of a `.sol` file: per vertex, one size (`SolAtVertices` type 1) or a symmetric
/// tensor (type 3, `[m11, m12, m22, m13, m23, m33]`).
#[derive(Clone, Debug, PartialEq)]
pub enum Sol {
    /// Desired isotropic size per vertex, model units.
    Scalar(Vec<f64>),
    /// Metric tensor per vertex, model units⁻².
    Tensor(Vec<[f64; 6]>),
}

/// Read the first solution of an ASCII `.sol` file (`SolAtVertices`, type 1 or 3; later
/// solutions of the section are read and dropped). `#` starts a comment that runs to the end
/// of its line.
/// A `.solb` (by its extension) is read as binary ([`super::meshb::read_sol`]).
pub fn read_sol(path: &Path) -> Result<Sol, IoError> {
    if super::extension(path) == "solb" {
        return super::meshb::read_sol(path);
    }
    parse_sol(path, &read_bytes(path)?)
}

/// Parse the bytes of an ASCII `.sol` file; `path` names it in errors.
pub fn parse_sol(path: &Path, data: &[u8]) -> Result<Sol, IoError> {
    let mut sols = parse_sol_solutions(path, data, |types| {
        if matches!(types[0], 1 | 3) {
            Ok(())
        } else {
            Err(format!(
                "solution type {} is not a metric (expected 1 scalar or 3 tensor)",
                types[0]
            ))
        }
    })?;
    sols.truncate(1);
    Ok(sol_from_solutions(sols))
}

/// The first of `solutions` (type 1 or 3, checked by the reader; at least one) as a [`Sol`].
pub(crate) fn sol_from_solutions(mut solutions: Vec<(i32, Vec<f64>)>) -> Sol {
    let (t, vals) = if solutions.is_empty() {
        (1, Vec::new())
    } else {
        solutions.swap_remove(0)
    };
    if t == 1 {
        Sol::Scalar(vals)
    } else {
        Sol::Tensor(
            vals.chunks_exact(6)
                .map(|m| [m[0], m[1], m[2], m[3], m[4], m[5]])
                .collect(),
        )
    }
}

/// Components per vertex of `.sol` solution type `t` (1 scalar, 2 vector, 3 symmetric
/// tensor), or None for a type cadapt does not know.
pub fn sol_type_width(t: i32) -> Option<usize> {
    match t {
        1 => Some(1),
        2 => Some(3),
        3 => Some(6),
        _ => None,
    }
}

/// The solutions of the one `SolAtVertices` section of an ASCII `.sol` file: per solution its
/// type and its values, vertex after vertex ([`sol_type_width`] of them per vertex). `check`
/// sees the types (at least one) before any value is read and may refuse them with a message;
/// an unknown type is refused. The format version must come first; `#` starts a comment that
/// runs to the end of its line; nothing but `End` may follow the section.
pub fn parse_sol_solutions(
    path: &Path,
    data: &[u8],
    check: impl Fn(&[i32]) -> Result<(), String>,
) -> Result<Vec<(i32, Vec<f64>)>, IoError> {
    let mut c = Cursor::new(path, data);
    c.comment = Some(b'#');
    let mut out: Option<Vec<(i32, Vec<f64>)>> = None;
    let mut saw_version = false;
    while let Some(kw) = c.try_token()? {
        match kw {
            "MeshVersionFormatted" => {
                c.parse::<i32>("the format version")?;
                saw_version = true;
            }
            "Dimension" => {
                let d: i32 = c.parse("the dimension")?;
                if d != 3 {
                    return Err(c.err(format!("dimension {d}: expected 3")));
                }
            }
            "SolAtVertices" if !saw_version => break,
            "SolAtVertices" if out.is_some() => {
                return Err(c.err("a second SolAtVertices section (cadapt reads one)"));
            }
            "SolAtVertices" => {
                let limit = c.remaining() as u64;
                let n = c.count("the number of vertices", limit)?;
                let k = c.count("the number of solutions", limit)?;
                if k == 0 {
                    return Err(c.err("SolAtVertices holds no solution"));
                }
                let mut types = Vec::with_capacity(c.capacity_for(k, 2));
                for _ in 0..k {
                    types.push(c.parse::<i32>("a solution type")?);
                }
                if let Some(t) = types.iter().find(|t| sol_type_width(**t).is_none()) {
                    return Err(c.err(format!("unknown solution type {t}")));
                }
                check(&types).map_err(|m| c.err(m))?;
                let mut sols: Vec<(i32, usize, Vec<f64>)> = types
                    .iter()
                    .map(|t| {
                        let w = sol_type_width(*t).unwrap_or(1);
                        (*t, w, Vec::with_capacity(c.capacity_for(n * w, 2)))
                    })
                    .collect();
                for _ in 0..n {
                    for (_, w, vals) in sols.iter_mut() {
                        for _ in 0..*w {
                            vals.push(c.parse::<f64>("a solution value")?);
                        }
                    }
                }
                out = Some(sols.into_iter().map(|(t, _, v)| (t, v)).collect());
            }
            "End" => break,
            kw => return Err(c.err(format!("unknown .sol keyword `{kw}`"))),
        }
    }
    if !saw_version {
        return Err(IoError::new(
            path,
            "not a Medit .sol file (no MeshVersionFormatted before its data)",
        ));
    }
    out.ok_or_else(|| IoError::new(path, "no SolAtVertices section"))
}

/// Write per-vertex metric tensors as a `.sol` file (type 3), the order MMG reads. Atomic.
pub fn write_sol(path: &Path, tensors: &[[f64; 6]]) -> Result<(), IoError> {
    write_atomic(path, |w| write_sol_to(w, tensors))
}

/// [`write_sol()`] to a writer.
pub fn write_sol_to(w: &mut dyn std::io::Write, tensors: &[[f64; 6]]) -> std::io::Result<()> {
    writeln!(w, "MeshVersionFormatted 2\n\nDimension 3\n")?;
    writeln!(w, "SolAtVertices\n{}\n1 3", tensors.len())?;
    for m in tensors {
        writeln!(
            w,
            "{:?} {:?} {:?} {:?} {:?} {:?}",
            m[0], m[1], m[2], m[3], m[4], m[5]
        )?;
    }
    writeln!(w, "\nEnd")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sol(text: &str) -> Result<Sol, String> {
        parse_sol(Path::new("m.sol"), text.as_bytes()).map_err(|e| e.to_string())
    }

    #[test]
    fn a_sol_file_gives_its_first_solution_and_refuses_what_it_cannot_read() {
        let head = "MeshVersionFormatted 2\nDimension 3\n";
        // Scalar first, a vector after it read and dropped; a comment anywhere.
        assert_eq!(
            sol(&format!(
                "{head}SolAtVertices\n2\n2 1 2\n0.1 1 2 3\n0.2 4 5 6 # c\nEnd\n"
            )),
            Ok(Sol::Scalar(vec![0.1, 0.2]))
        );
        assert_eq!(
            sol(&format!("{head}SolAtVertices 1 1 3\n1 0 2 0 0 3\nEnd\n")),
            Ok(Sol::Tensor(vec![[1.0, 0.0, 2.0, 0.0, 0.0, 3.0]]))
        );
        for (text, fault) in [
            (
                format!("{head}SolAtVertices 1 1 2\n1 2 3\nEnd\n"),
                "type 2 is not a metric",
            ),
            (
                format!("{head}SolAtVertices 1 1 7\n1\nEnd\n"),
                "unknown solution type 7",
            ),
            (
                format!("{head}SolAtVertices 1 0\nEnd\n"),
                "holds no solution",
            ),
            (
                format!("{head}SolAtVertices 1 1 1\n1\nSolAtVertices 1 1 1\n2\nEnd\n"),
                "a second SolAtVertices",
            ),
            (
                "Dimension 3\nSolAtVertices 1 1 1\n1\nEnd\n".to_string(),
                "no MeshVersionFormatted",
            ),
            (format!("{head}End\n"), "no SolAtVertices"),
            (
                format!("{head}SolAtVertices 2 1 1\n1\n"),
                "a solution value",
            ),
            (
                format!("{head}Vertices 2\n"),
                "unknown .sol keyword `Vertices`",
            ),
        ] {
            let e = sol(&text).unwrap_err();
            assert!(e.contains("m.sol") && e.contains(fault), "{fault}: {e}");
        }
    }
}
