//! Gmsh MSH: 4.1 ASCII and binary (read and write) and 2.2 ASCII (read).
//!
//! Classification comes from the file: each node sits in the block of its lowest-dimension
//! entity, with its parametric coordinates when the file has them (`Mesh.SaveParametric`);
//! each element's block names its entity; `$Entities` gives the model topology. Only linear
//! tetrahedra, triangles, lines and points are accepted; any other element type is an error.

use super::{coord_fault, read_bytes, write_atomic, Cursor, IoError, MeshFile, NodeData};
use crate::mesh::{
    EntityRecord, GeomEntity, Mesh, ModelTopology, PhysicalGroup, PhysicalGroups, VertId, NO_PARAMS,
};
use crate::solution::Field;
use glam::DVec3;
use std::collections::{BTreeMap, HashMap};
use std::io::Write;
use std::path::Path;

/// Text or binary MSH 4.1 output.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// ASCII (`file-type 0`).
    Ascii,
    /// Binary little-endian with 8-byte `size_t` (`file-type 1`).
    Binary,
}

/// Gmsh element types cadapt reads: (type, nodes, dimension).
const POINT: i32 = 15;
const LINE: i32 = 1;
const TRIANGLE: i32 = 2;
const TET: i32 = 4;

fn element_shape(ty: i32) -> Option<(usize, u8)> {
    match ty {
        POINT => Some((1, 0)),
        LINE => Some((2, 1)),
        TRIANGLE => Some((3, 2)),
        TET => Some((4, 3)),
        _ => None,
    }
}

fn element_name(ty: i32) -> &'static str {
    match ty {
        3 => "4-node quadrangle",
        5 => "8-node hexahedron",
        6 => "6-node prism",
        7 => "5-node pyramid",
        8 => "3-node line",
        9 => "6-node triangle",
        11 => "10-node tetrahedron",
        _ => "element",
    }
}

/// Node tag to vertex id.
#[derive(Default)]
struct NodeIndex {
    map: HashMap<u64, VertId>,
}

impl NodeIndex {
    fn get(&self, c: &Cursor, tag: u64) -> Result<VertId, IoError> {
        self.map
            .get(&tag)
            .copied()
            .ok_or_else(|| c.err(format!("node tag {tag} is not defined in $Nodes")))
    }
}

/// Read an MSH file (4.1 ASCII or binary, 2.2 ASCII).
pub fn read(path: &Path) -> Result<MeshFile, IoError> {
    parse(path, &read_bytes(path)?)
}

/// Parse the bytes of an MSH file (4.1 ASCII or binary, 2.2 ASCII); `path` names it in errors.
pub fn parse(path: &Path, data: &[u8]) -> Result<MeshFile, IoError> {
    let mut c = Cursor::new(path, data);
    match c.try_token()? {
        Some("$MeshFormat") => {}
        _ => {
            return Err(IoError::new(
                path,
                "not a Gmsh MSH file (it does not start with $MeshFormat)",
            ))
        }
    }
    let version: String = c.parse("the format version")?;
    let file_type: i32 = c.parse("the file type (0 ASCII, 1 binary)")?;
    let data_size: usize = c.parse("the data size")?;
    let binary = match file_type {
        0 => false,
        1 => true,
        t => return Err(c.err(format!("file type {t} is neither 0 (ASCII) nor 1 (binary)"))),
    };
    if binary {
        if data_size != 8 && data_size != 4 {
            return Err(c.err(format!("data size {data_size} is neither 4 nor 8")));
        }
        c.size_t = data_size;
        c.next_line();
        c.binary = true;
        let one = c.int("the endianness marker")?;
        c.binary = false;
        if one != 1 {
            return Err(c.err("big-endian binary MSH is not supported"));
        }
    }
    c.expect("$EndMeshFormat")?;
    match version.as_str() {
        "4.1" => read_v4(&mut c, binary),
        v if v.starts_with("2.") => {
            if binary {
                Err(c.err("binary MSH 2 is not supported; save as MSH 4.1 or ASCII 2.2"))
            } else {
                read_v2(&mut c)
            }
        }
        v => Err(c.err(format!(
            "MSH version {v} is not supported (expected 4.1 or 2.2)"
        ))),
    }
}

fn read_v4(c: &mut Cursor, binary: bool) -> Result<MeshFile, IoError> {
    let mut file = MeshFile::default();
    let mut index = NodeIndex::default();
    let mut seen_nodes = false;
    let mut records: Vec<EntityRecord> = Vec::new();
    let mut names: Vec<(u8, i32, String)> = Vec::new();
    let mut parameters: Option<NodeData> = None;
    // Element counts are bounded by the bytes left: each element takes at least one byte.
    while let Some(section) = c.try_token()? {
        match section {
            "$PhysicalNames" => {
                names.extend(read_physical_names(c)?);
                c.expect("$EndPhysicalNames")?;
            }
            "$Entities" => {
                c.binary = binary;
                if binary {
                    c.next_line();
                }
                records = read_entities(c)?;
                c.binary = false;
                c.expect("$EndEntities")?;
            }
            "$PartitionedEntities" => {
                return Err(c.err(
                    "partitioned MSH files are not supported yet; save the mesh unpartitioned",
                ))
            }
            "$Nodes" => {
                if seen_nodes {
                    return Err(c.err("a second $Nodes section (only one is allowed)"));
                }
                c.binary = binary;
                if binary {
                    c.next_line();
                }
                read_nodes(c, &mut file, &mut index)?;
                c.binary = false;
                c.expect("$EndNodes")?;
                seen_nodes = true;
            }
            "$Elements" => {
                if !seen_nodes {
                    return Err(c.err("$Elements comes before $Nodes"));
                }
                c.binary = binary;
                if binary {
                    c.next_line();
                }
                read_elements(c, &mut file.mesh, &index)?;
                c.binary = false;
                c.expect("$EndElements")?;
            }
            "$NodeData" => {
                let d = read_node_data_section(c, binary)?;
                if d.name == PARAMETERS_FIELD {
                    parameters = Some(d);
                } else {
                    file.node_data.push(d);
                }
                c.expect("$EndNodeData")?;
            }
            s if s.starts_with("$End") => {
                return Err(c.err(format!("`{s}` without its section start")));
            }
            s if s.starts_with('$') => {
                let end = format!("$End{}", &s[1..]);
                skip_to_end(c, &end)?;
            }
            s => return Err(c.err(format!("expected a section such as $Nodes, found `{s}`"))),
        }
    }
    if !seen_nodes {
        return Err(c.err("the file has no $Nodes section"));
    }
    file.mesh.physical = PhysicalGroups::from_entity_tags(
        records.iter().map(|r| (r.entity, &r.physical[..])),
        &names,
    );
    file.mesh.topology = ModelTopology::from_records(records);
    if let Some(p) = parameters {
        restore_parameters(c, &mut file.mesh, &index, &p)?;
    }
    infer_embedded_and_degenerate(&mut file.mesh);
    // A mesh split along an embedded face (duplicated nodes) is recognised from its
    // triangles: each is then a face of one tet.
    file.mesh.update_slit_faces();
    Ok(file)
}

/// Complete a topology read from `$Entities`, which lists only bounding relations: an
/// entity that bounds nothing of the next dimension yet is meshed inside higher-dimension
/// cells is embedded in their entities; a curve whose box is a point (Gmsh pads boxes by
/// 1e-7) is degenerate.
fn infer_embedded_and_degenerate(mesh: &mut Mesh) {
    let topo = &mesh.topology;
    if topo.is_empty() {
        return;
    }
    let size = topo
        .all()
        .map(|r| {
            (0..3)
                .map(|k| r.bbox[k + 3] - r.bbox[k])
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    let degenerate: Vec<GeomEntity> = topo
        .of_dim(1)
        .iter()
        .filter(|r| {
            let diag = (0..3)
                .map(|k| (r.bbox[k + 3] - r.bbox[k]).powi(2))
                .sum::<f64>();
            diag.sqrt() <= 1e-6 * size.max(1.0)
        })
        .map(|r| r.entity)
        .collect();
    let loose: Vec<GeomEntity> = (0..3u8)
        .flat_map(|d| topo.of_dim(d).iter().map(|r| r.entity))
        .filter(|e| !topo.bounds_something(*e))
        .collect();
    let mut pairs: Vec<(GeomEntity, GeomEntity)> = Vec::new();
    if !loose.is_empty() {
        // Higher-dimension cells through the mesh entities of each loose entity.
        let faces = mesh.faces();
        let lookup = |key: [VertId; 3]| faces.binary_search_by(|f| f.verts.cmp(&key)).ok();
        for f in mesh.tris() {
            let e = GeomEntity::face(mesh.tri_face(f));
            if !loose.contains(&e) {
                continue;
            }
            let mut key = mesh.tri(f);
            key.sort();
            if let Some(i) = lookup(key) {
                for t in faces[i].tets.iter().flatten() {
                    pairs.push((GeomEntity::region(mesh.tet_region(*t)), e));
                }
            }
        }
        for v in mesh.verts() {
            let Some(e) = mesh
                .vert_class(v)
                .filter(|e| e.dim < 2 && loose.contains(e))
            else {
                continue;
            };
            for t in mesh.vert_tets(v) {
                pairs.push((GeomEntity::region(mesh.tet_region(*t)), e));
            }
        }
        let mut loose_segs: HashMap<(VertId, VertId), GeomEntity> = HashMap::new();
        for s in mesh.segs() {
            let e = GeomEntity::edge(mesh.seg_edge(s));
            if loose.contains(&e) {
                let [a, b] = mesh.seg(s);
                loose_segs.insert((a.min(b), a.max(b)), e);
            }
        }
        if !loose_segs.is_empty() {
            for f in mesh.tris() {
                let tv = mesh.tri(f);
                for (i, j) in [(0, 1), (1, 2), (0, 2)] {
                    let k = (tv[i].min(tv[j]), tv[i].max(tv[j]));
                    if let Some(e) = loose_segs.get(&k) {
                        pairs.push((GeomEntity::face(mesh.tri_face(f)), *e));
                    }
                }
            }
        }
    }
    pairs.sort();
    pairs.dedup();
    let topo = &mut mesh.topology;
    for (host, e) in pairs {
        if host.dim > e.dim && !topo.is_in_closure_of(e, host) {
            if let Some(r) = topo.get_mut(host) {
                r.embedded.push(e);
            }
        }
    }
    for e in degenerate {
        if let Some(r) = topo.get_mut(e) {
            r.degenerate = true;
        }
    }
}

fn skip_to_end(c: &mut Cursor, end: &str) -> Result<(), IoError> {
    if !c.seek_line(end) {
        return Err(c.err(format!("missing `{end}` (truncated file?)")));
    }
    c.expect(end)
}

/// The records of a `$PhysicalNames` section (ASCII in every encoding): `(dim, tag, name)`,
/// the name without its quotes.
fn read_physical_names(c: &mut Cursor) -> Result<Vec<(u8, i32, String)>, IoError> {
    let limit = c.remaining() as u64;
    // Each record takes at least 6 bytes ("2 1 \"\"\n" is 7).
    let n = c.count("the number of physical names", limit)?;
    let mut out = Vec::with_capacity(c.capacity_for(n, 6));
    for _ in 0..n {
        let dim = c.parse::<i32>("a physical group dimension")?;
        let dim = read_dim(c, dim)?;
        let tag = c.parse::<i32>("a physical tag")?;
        let rest = c.rest_of_line()?.trim();
        let name = rest
            .strip_prefix('"')
            .and_then(|r| r.strip_suffix('"'))
            .ok_or_else(|| {
                c.err(format!(
                    "physical group ({dim}, {tag}): its name `{rest}` is not in double quotes"
                ))
            })?;
        out.push((dim, tag, name.to_string()));
    }
    Ok(out)
}

/// Give the vertices the parameters of a [`PARAMETERS_FIELD`] node data, where their node
/// block carried none (a parametric block's own values win).
fn restore_parameters(
    c: &Cursor,
    mesh: &mut Mesh,
    index: &NodeIndex,
    d: &NodeData,
) -> Result<(), IoError> {
    if d.components != 2 {
        return Err(c.err(format!(
            "`{PARAMETERS_FIELD}` has {} components per node; it needs 2",
            d.components
        )));
    }
    for (tag, p) in &d.values {
        let v = index.get(c, *tag)?;
        let Some(e) = mesh.vert_class(v) else {
            continue;
        };
        let had = mesh.vert_params(v);
        let new = match e.dim {
            1 => [p[0], f64::NAN],
            2 => [p[0], p[1]],
            _ => continue,
        };
        if had[0].is_nan() && new[..e.dim as usize].iter().all(|x| x.is_finite()) {
            mesh.set_vert_class(v, Some(e), new);
        }
    }
    Ok(())
}

fn read_entities(c: &mut Cursor) -> Result<Vec<EntityRecord>, IoError> {
    let limit = c.remaining() as u64;
    let counts = [
        c.count("the number of points", limit)?,
        c.count("the number of curves", limit)?,
        c.count("the number of surfaces", limit)?,
        c.count("the number of volumes", limit)?,
    ];
    // Each record takes at least a tag and three coordinates.
    let mut out = Vec::with_capacity(c.capacity_for(counts.iter().sum(), 4));
    for (dim, &n) in counts.iter().enumerate() {
        for _ in 0..n {
            let tag = c.int("an entity tag")?;
            let bbox = if dim == 0 {
                let p = [c.real("x")?, c.real("y")?, c.real("z")?];
                [p[0], p[1], p[2], p[0], p[1], p[2]]
            } else {
                let mut b = [0.0; 6];
                for x in &mut b {
                    *x = c.real("a bounding-box coordinate")?;
                }
                b
            };
            let np = c.count("the number of physical tags", limit)?;
            let physical = (0..np)
                .map(|_| c.int("a physical tag"))
                .collect::<Result<_, _>>()?;
            let bounding = if dim == 0 {
                Vec::new()
            } else {
                let nb = c.count("the number of bounding entities", limit)?;
                (0..nb)
                    .map(|_| c.int("a bounding entity tag"))
                    .collect::<Result<_, _>>()?
            };
            let mut r = EntityRecord::new(GeomEntity::new(dim as u8, tag), bbox, bounding);
            r.physical = physical;
            out.push(r);
        }
    }
    Ok(out)
}

fn read_dim(c: &Cursor, d: i32) -> Result<u8, IoError> {
    u8::try_from(d)
        .ok()
        .filter(|d| *d <= 3)
        .ok_or_else(|| c.err(format!("entity dimension {d} is not 0..3")))
}

fn read_nodes(c: &mut Cursor, file: &mut MeshFile, index: &mut NodeIndex) -> Result<(), IoError> {
    let limit = c.remaining() as u64;
    let blocks = c.count("the number of node blocks", limit)?;
    let n = c.count("the number of nodes", limit)?;
    c.size("the minimum node tag")?;
    c.size("the maximum node tag")?;
    // A node takes at least a tag and three coordinates: 8 bytes of text ("1\n0 0 0\n"),
    // `size_t` + 24 in binary.
    let cap = c.capacity_for(n, if c.binary { c.size_t + 24 } else { 8 });
    file.mesh.reserve(cap, 0);
    file.node_tags.reserve(cap);
    index.map.reserve(cap);
    let mut total = 0usize;
    for _ in 0..blocks {
        let dim = c.int("an entity dimension")?;
        let dim = read_dim(c, dim)?;
        let tag = c.int("an entity tag")?;
        let parametric = c.int("the parametric flag")? != 0;
        let k = c.count("the number of nodes in the block", limit)?;
        total += k;
        if total > n {
            return Err(c.err(format!(
                "node blocks hold more nodes than the {n} the header announces"
            )));
        }
        let mut tags = Vec::with_capacity(c.capacity_for(k, 2));
        for _ in 0..k {
            tags.push(c.size("a node tag")?);
        }
        let class = Some(GeomEntity::new(dim, tag));
        let n_params = if parametric { dim as usize } else { 0 };
        for t in tags {
            let x = DVec3::new(c.real("x")?, c.real("y")?, c.real("z")?);
            // u, v, w as present; a volume node's w is read and dropped.
            let mut uvw = [f64::NAN; 3];
            for slot in uvw.iter_mut().take(n_params) {
                *slot = c.real("a parametric coordinate")?;
            }
            let params = [uvw[0], uvw[1]];
            if let Some(fault) = coord_fault(x) {
                return Err(c.err(format!("node {t} {fault}")));
            }
            let v = file.mesh.add_vertex(x, class, params);
            if index.map.insert(t, v).is_some() {
                return Err(c.err(format!("node tag {t} is defined twice")));
            }
            file.node_tags.push(t);
        }
    }
    if total != n {
        return Err(c.err(format!(
            "the header announces {n} nodes but the blocks hold {total}"
        )));
    }
    Ok(())
}

fn read_elements(c: &mut Cursor, mesh: &mut Mesh, index: &NodeIndex) -> Result<(), IoError> {
    let limit = c.remaining() as u64;
    let blocks = c.count("the number of element blocks", limit)?;
    let n = c.count("the number of elements", limit)?;
    // An element takes at least a tag and a node: 4 bytes of text, 2 `size_t` in binary.
    mesh.reserve(
        0,
        c.capacity_for(n, if c.binary { 2 * c.size_t } else { 4 }),
    );
    c.size("the minimum element tag")?;
    c.size("the maximum element tag")?;
    let mut total = 0usize;
    for _ in 0..blocks {
        let dim = c.int("an entity dimension")?;
        let dim = read_dim(c, dim)?;
        let tag = c.int("an entity tag")?;
        let ty = c.int("an element type")?;
        let k = c.count("the number of elements in the block", limit)?;
        total += k;
        let Some((nodes, edim)) = element_shape(ty) else {
            return Err(c.err(format!(
                "element type {ty} ({}) is not supported: cadapt reads linear tetrahedra, \
                 triangles, lines and points",
                element_name(ty)
            )));
        };
        if edim != dim {
            return Err(c.err(format!(
                "element type {ty} of dimension {edim} in a block of dimension {dim}"
            )));
        }
        let mut v = [VertId(0); 4];
        for _ in 0..k {
            let etag = c.size("an element tag")?;
            for slot in v.iter_mut().take(nodes) {
                let t = c.size("a node tag")?;
                *slot = index.get(c, t)?;
            }
            let distinct = (0..nodes).all(|i| (0..i).all(|j| v[i] != v[j]));
            if !distinct {
                return Err(c.err(format!("element {etag} repeats a node")));
            }
            match ty {
                TET => {
                    mesh.add_tet(v, tag);
                }
                TRIANGLE => {
                    mesh.add_tri([v[0], v[1], v[2]], tag);
                }
                LINE => {
                    mesh.add_seg([v[0], v[1]], tag);
                }
                _ => {}
            }
        }
    }
    if total != n {
        return Err(c.err(format!(
            "the header announces {n} elements but the blocks hold {total}"
        )));
    }
    Ok(())
}

fn read_node_data_section(c: &mut Cursor, binary: bool) -> Result<NodeData, IoError> {
    // Tag counts are bounded by the bytes left: each tag takes a line or a token.
    let limit = c.remaining() as u64;
    let ns = c.count("the number of string tags", limit)?;
    let mut name = String::new();
    for i in 0..ns {
        c.next_line();
        if c.remaining() == 0 {
            return Err(c.err("unexpected end of file, expected a string tag (truncated file?)"));
        }
        let s = c.rest_of_line()?.trim().trim_matches('"').to_string();
        if i == 0 {
            name = s;
        }
    }
    let nr = c.count("the number of real tags", limit)?;
    for _ in 0..nr {
        c.parse::<f64>("a real tag")?;
    }
    let ni = c.count("the number of integer tags", limit)?;
    let mut ints = Vec::with_capacity(c.capacity_for(ni, 2));
    for _ in 0..ni {
        ints.push(c.parse::<i64>("an integer tag")?);
    }
    if ints.len() < 3 {
        return Err(c.err("$NodeData needs 3 integer tags (step, components, entries)"));
    }
    let components = usize::try_from(ints[1])
        .ok()
        .filter(|k| (1..=9).contains(k))
        .ok_or_else(|| c.err(format!("{} components per node is not 1..9", ints[1])))?;
    let entries = usize::try_from(ints[2])
        .ok()
        .filter(|&e| e <= c.remaining())
        .ok_or_else(|| c.err(format!("{} entries is not a valid count", ints[2])))?;
    c.binary = binary;
    if binary {
        c.next_line();
    }
    // An entry takes at least a tag and one value: 4 bytes of text, 12 in binary.
    let mut values = Vec::with_capacity(c.capacity_for(entries, if binary { 12 } else { 4 }));
    for _ in 0..entries {
        let tag = if binary {
            c.int("a node tag")? as u64
        } else {
            c.parse("a node tag")?
        };
        let mut v = Vec::with_capacity(components);
        for _ in 0..components {
            v.push(c.real("a field value")?);
        }
        values.push((tag, v));
    }
    c.binary = false;
    Ok(NodeData {
        name,
        components,
        values,
    })
}

fn read_v2(c: &mut Cursor) -> Result<MeshFile, IoError> {
    let mut file = MeshFile::default();
    let mut names: Vec<(u8, i32, String)> = Vec::new();
    // (dimension, physical tag, elementary tag) of every element with a physical tag.
    let mut grouped: Vec<(u8, i32, i32)> = Vec::new();
    let mut index = NodeIndex::default();
    let mut seen_nodes = false;
    // Lowest element dimension seen at each vertex and that element's entity tag.
    let mut lowest: Vec<(u8, i32)> = Vec::new();
    while let Some(section) = c.try_token()? {
        match section {
            "$Nodes" => {
                if seen_nodes {
                    return Err(c.err("a second $Nodes section (only one is allowed)"));
                }
                let limit = c.remaining() as u64;
                let n = c.count("the number of nodes", limit)?;
                // A node line takes at least 8 bytes ("1 0 0 0\n").
                let cap = c.capacity_for(n, 8);
                file.mesh.reserve(cap, 0);
                for _ in 0..n {
                    let t: u64 = c.parse("a node tag")?;
                    let x = DVec3::new(c.parse("x")?, c.parse("y")?, c.parse("z")?);
                    if let Some(fault) = coord_fault(x) {
                        return Err(c.err(format!("node {t} {fault}")));
                    }
                    let v = file.mesh.add_vertex(x, None, NO_PARAMS);
                    if index.map.insert(t, v).is_some() {
                        return Err(c.err(format!("node tag {t} is defined twice")));
                    }
                    file.node_tags.push(t);
                }
                lowest = vec![(4, 0); n];
                c.expect("$EndNodes")?;
                seen_nodes = true;
            }
            "$Elements" => {
                if !seen_nodes {
                    return Err(c.err("$Elements comes before $Nodes"));
                }
                let limit = c.remaining() as u64;
                let n = c.count("the number of elements", limit)?;
                // An element line takes at least 10 bytes ("1 15 0 1\n").
                file.mesh.reserve(0, c.capacity_for(n, 10));
                for _ in 0..n {
                    let etag: u64 = c.parse("an element tag")?;
                    let ty: i32 = c.parse("an element type")?;
                    let nt = c.count("the number of tags", limit)?;
                    let mut tags = Vec::with_capacity(c.capacity_for(nt, 2));
                    for _ in 0..nt {
                        tags.push(c.parse::<i32>("an element tag value")?);
                    }
                    let entity = tags.get(1).or(tags.first()).copied().unwrap_or(0);
                    let physical = if tags.len() >= 2 { tags[0] } else { 0 };
                    let Some((nodes, dim)) = element_shape(ty) else {
                        return Err(c.err(format!(
                            "element type {ty} ({}) is not supported: cadapt reads linear \
                             tetrahedra, triangles, lines and points",
                            element_name(ty)
                        )));
                    };
                    let mut v = [VertId(0); 4];
                    for slot in v.iter_mut().take(nodes) {
                        let t: u64 = c.parse("a node tag")?;
                        *slot = index.get(c, t)?;
                    }
                    if !(0..nodes).all(|i| (0..i).all(|j| v[i] != v[j])) {
                        return Err(c.err(format!("element {etag} repeats a node")));
                    }
                    if physical != 0 {
                        grouped.push((dim, physical, entity));
                    }
                    for x in v.iter().take(nodes) {
                        let l = &mut lowest[x.idx()];
                        if dim < l.0 {
                            *l = (dim, entity);
                        }
                    }
                    match ty {
                        TET => {
                            file.mesh.add_tet(v, entity);
                        }
                        TRIANGLE => {
                            file.mesh.add_tri([v[0], v[1], v[2]], entity);
                        }
                        LINE => {
                            file.mesh.add_seg([v[0], v[1]], entity);
                        }
                        _ => {}
                    }
                }
                c.expect("$EndElements")?;
            }
            "$NodeData" => {
                let d = read_node_data_section(c, false)?;
                file.node_data.push(d);
                c.expect("$EndNodeData")?;
            }
            "$PhysicalNames" => {
                names.extend(read_physical_names(c)?);
                c.expect("$EndPhysicalNames")?;
            }
            s if s.starts_with('$') && !s.starts_with("$End") => {
                let end = format!("$End{}", &s[1..]);
                skip_to_end(c, &end)?;
            }
            s => return Err(c.err(format!("expected a section such as $Nodes, found `{s}`"))),
        }
    }
    if !seen_nodes {
        return Err(c.err("the file has no $Nodes section"));
    }
    if file.mesh.n_tris() > 0 {
        grouped.sort_unstable();
        grouped.dedup();
        file.mesh.physical = PhysicalGroups::new(
            grouped
                .into_iter()
                .map(|(dim, tag, e)| PhysicalGroup {
                    dim,
                    tag,
                    name: String::new(),
                    entities: vec![e],
                })
                .chain(names.into_iter().map(|(dim, tag, name)| PhysicalGroup {
                    dim,
                    tag,
                    name,
                    entities: Vec::new(),
                })),
        );
        for (i, (dim, tag)) in lowest.iter().enumerate() {
            if *dim <= 3 {
                file.mesh.set_vert_class(
                    VertId::from_idx(i),
                    Some(GeomEntity::new(*dim, *tag)),
                    NO_PARAMS,
                );
            }
        }
    } else {
        // Without triangles the file does not say which vertices are on the boundary; its
        // groups would name regions this clears, so they go too.
        file.mesh.clear_classification();
    }
    Ok(file)
}

// ---------------------------------------------------------------- writing

/// The entities to write: the mesh's topology plus any entity its cells use that the
/// topology lacks, with bounding boxes from the mesh where the record has none.
fn entities_for_output(mesh: &Mesh, vert_entity: &[GeomEntity]) -> Vec<EntityRecord> {
    let mut boxes: BTreeMap<GeomEntity, [f64; 6]> = BTreeMap::new();
    let mut grow = |e: GeomEntity, x: DVec3| {
        let b = boxes.entry(e).or_insert(crate::fit::EMPTY_BBOX);
        for k in 0..3 {
            b[k] = b[k].min(x[k]);
            b[k + 3] = b[k + 3].max(x[k]);
        }
    };
    for v in mesh.verts() {
        grow(vert_entity[v.idx()], mesh.coord(v));
    }
    for t in mesh.tets() {
        for v in mesh.tet(t) {
            grow(GeomEntity::region(mesh.tet_region(t)), mesh.coord(v));
        }
    }
    for f in mesh.tris() {
        for v in mesh.tri(f) {
            grow(GeomEntity::face(mesh.tri_face(f)), mesh.coord(v));
        }
    }
    for s in mesh.segs() {
        for v in mesh.seg(s) {
            grow(GeomEntity::edge(mesh.seg_edge(s)), mesh.coord(v));
        }
    }
    let mut out: BTreeMap<GeomEntity, EntityRecord> = BTreeMap::new();
    for r in mesh.topology.all() {
        let mut r = r.clone();
        if !r.bbox.iter().all(|x| x.is_finite()) {
            r.bbox = boxes.get(&r.entity).copied().unwrap_or([0.0; 6]);
        }
        out.insert(r.entity, r);
    }
    for (e, b) in boxes {
        out.entry(e).or_insert(EntityRecord::new(e, b, Vec::new()));
    }
    out.into_values().collect()
}

/// The entity each live vertex is written under: its classification, else the region of
/// one of its tets (an unclassified mesh written to MSH comes back classified that way).
fn vertex_entities(mesh: &Mesh) -> Vec<GeomEntity> {
    let mut out = vec![GeomEntity::region(0); mesh.vert_capacity()];
    for v in mesh.verts() {
        out[v.idx()] = mesh.vert_class(v).unwrap_or_else(|| {
            let r = mesh
                .vert_tets(v)
                .first()
                .map(|t| mesh.tet_region(*t))
                .unwrap_or(0);
            GeomEntity::region(r)
        });
    }
    out
}

struct Out<'w> {
    w: &'w mut dyn Write,
    binary: bool,
}

impl Out<'_> {
    fn size(&mut self, x: u64) -> std::io::Result<()> {
        if self.binary {
            self.w.write_all(&x.to_le_bytes())
        } else {
            write!(self.w, "{x} ")
        }
    }
    fn int(&mut self, x: i32) -> std::io::Result<()> {
        if self.binary {
            self.w.write_all(&x.to_le_bytes())
        } else {
            write!(self.w, "{x} ")
        }
    }
    fn real(&mut self, x: f64) -> std::io::Result<()> {
        if self.binary {
            self.w.write_all(&x.to_le_bytes())
        } else {
            write!(self.w, "{x:?} ")
        }
    }
    fn nl(&mut self) -> std::io::Result<()> {
        if self.binary {
            Ok(())
        } else {
            writeln!(self.w)
        }
    }
    fn section_start(&mut self, name: &str) -> std::io::Result<()> {
        writeln!(self.w, "${name}")
    }
    fn section_end(&mut self, name: &str) -> std::io::Result<()> {
        if self.binary {
            writeln!(self.w)?;
        }
        writeln!(self.w, "$End{name}")
    }
    /// A `$NodeData` of `components` values per node at the nodes `order` (whose tags are
    /// 1, 2, ... in that order), filled by `value`.
    fn node_data(
        &mut self,
        name: &str,
        components: usize,
        order: &[VertId],
        mut value: impl FnMut(VertId, &mut [f64]),
    ) -> std::io::Result<()> {
        self.section_start("NodeData")?;
        writeln!(
            self.w,
            "1\n\"{}\"\n1\n0.0\n3\n0\n{components}\n{}",
            name.replace('"', "'"),
            order.len()
        )?;
        let mut vals = vec![0.0; components];
        for (i, v) in order.iter().enumerate() {
            if self.binary {
                self.int(i as i32 + 1)?;
            } else {
                write!(self.w, "{} ", i + 1)?;
            }
            value(*v, &mut vals);
            for x in &vals {
                self.real(*x)?;
            }
            self.nl()?;
        }
        self.section_end("NodeData")
    }
}

/// How MSH output is written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MshOptions {
    /// ASCII or binary.
    pub encoding: Encoding,
    /// Write vertex parameters as Gmsh's own parametric node blocks (`Mesh.SaveParametric`),
    /// which Gmsh reads and meshio refuses ("parametric nodes not implemented"). Off by
    /// default: the parameters then go into a `$NodeData` named [`PARAMETERS_FIELD`], which
    /// every MSH reader accepts and which cadapt's reader turns back into parameters.
    pub native_parametric: bool,
    /// Write the elements of every entity even when the mesh has physical groups (Gmsh's
    /// `Mesh.SaveAll = 1`). Off by default: with groups, as Gmsh does by default, only the
    /// elements of grouped entities are written, and tets always; meshio reads a file only
    /// when every element block has a physical group or none has.
    pub all_elements: bool,
}

impl Default for MshOptions {
    fn default() -> Self {
        MshOptions {
            encoding: Encoding::Ascii,
            native_parametric: false,
            all_elements: false,
        }
    }
}

impl From<Encoding> for MshOptions {
    fn from(encoding: Encoding) -> Self {
        MshOptions {
            encoding,
            ..MshOptions::default()
        }
    }
}

/// Name of the `$NodeData` that carries vertex parameters when they are not written as
/// parametric node blocks: two components per node, `t` and NaN on a model edge, `u` and `v`
/// on a model face, NaN and NaN elsewhere. Every node is listed, in tag order, so that
/// readers that index node data by position (meshio) line it up with the nodes.
pub const PARAMETERS_FIELD: &str = "cadapt:parameters";

/// Write `mesh` as MSH 4.1 with its classification: `$PhysicalNames`, `$Entities` (with
/// each entity's physical groups), one node block per entity, the vertex parameters (see
/// [`MshOptions`]) and element blocks for points, segments, triangles and tets (with
/// physical groups, by default only those of grouped entities, and every tet). Node tags
/// are 1-based in the order the nodes are written (by entity, then vertex id), so that the
/// n-th node written has tag n. Atomic: no partial file on failure.
pub fn write(path: &Path, mesh: &Mesh, options: impl Into<MshOptions>) -> Result<(), IoError> {
    let options = options.into();
    write_atomic(path, |w| write_to(w, mesh, &options, &[]))
}

/// The entity each live vertex is written under and the order of node blocks: live
/// vertices grouped by entity (in entity order), by id within a block.
fn node_blocks(mesh: &Mesh) -> BTreeMap<GeomEntity, Vec<VertId>> {
    let vent = vertex_entities(mesh);
    let mut blocks: BTreeMap<GeomEntity, Vec<VertId>> = BTreeMap::new();
    for v in mesh.verts() {
        blocks.entry(vent[v.idx()]).or_default().push(v);
    }
    blocks
}

/// The node tag [`write()`] gives each vertex, indexed by vertex id (0 at dead slots): its
/// 1-based position in the file.
pub fn node_tags(mesh: &Mesh) -> Vec<u64> {
    let mut tags = vec![0u64; mesh.vert_capacity()];
    for (i, v) in node_blocks(mesh).values().flatten().enumerate() {
        tags[v.idx()] = i as u64 + 1;
    }
    tags
}

/// [`write()`] to a writer, followed by one `$NodeData` per field of `fields` (indexed by
/// vertex id), keyed by the written node tags.
pub fn write_to(
    w: &mut dyn Write,
    mesh: &Mesh,
    options: &MshOptions,
    fields: &[Field],
) -> std::io::Result<()> {
    let binary = options.encoding == Encoding::Binary;
    let blocks = node_blocks(mesh);
    let order: Vec<VertId> = blocks.values().flatten().copied().collect();
    let mut node_tag = vec![0u64; mesh.vert_capacity()];
    for (i, v) in order.iter().enumerate() {
        node_tag[v.idx()] = i as u64 + 1;
    }
    let vent = vertex_entities(mesh);
    let entities = entities_for_output(mesh, &vent);
    let mut o = Out { w, binary };
    o.section_start("MeshFormat")?;
    writeln!(o.w, "4.1 {} 8", binary as i32)?;
    if binary {
        o.w.write_all(&1i32.to_le_bytes())?;
        writeln!(o.w)?;
    }
    writeln!(o.w, "$EndMeshFormat")?;

    // Names are ASCII in both encodings.
    let named: Vec<&crate::mesh::PhysicalGroup> = mesh
        .physical
        .all()
        .iter()
        .filter(|g| !g.name.is_empty())
        .collect();
    if !named.is_empty() {
        writeln!(o.w, "$PhysicalNames\n{}", named.len())?;
        for g in named {
            writeln!(o.w, "{} {} \"{}\"", g.dim, g.tag, g.name.replace('"', "'"))?;
        }
        writeln!(o.w, "$EndPhysicalNames")?;
    }

    o.section_start("Entities")?;
    let count = |d: u8| entities.iter().filter(|r| r.entity.dim == d).count() as u64;
    for d in 0..4 {
        o.size(count(d))?;
    }
    o.nl()?;
    for r in &entities {
        o.int(r.entity.tag)?;
        let nb = if r.entity.dim == 0 { 3 } else { 6 };
        for x in &r.bbox[..nb] {
            o.real(*x)?;
        }
        let physical = mesh.physical.tags_of(r.entity);
        o.size(physical.len() as u64)?;
        for p in &physical {
            o.int(*p)?;
        }
        if r.entity.dim > 0 {
            o.size(r.bounding.len() as u64)?;
            for b in &r.bounding {
                o.int(*b)?;
            }
        }
        o.nl()?;
    }
    o.section_end("Entities")?;

    let has_params = |v: VertId, dim: u8| {
        let p = mesh.vert_params(v);
        (dim == 1 || dim == 2) && p[..dim as usize].iter().all(|x| x.is_finite())
    };
    o.section_start("Nodes")?;
    o.size(blocks.len() as u64)?;
    o.size(mesh.n_verts() as u64)?;
    o.size(1.min(mesh.n_verts() as u64))?;
    o.size(mesh.n_verts() as u64)?;
    o.nl()?;
    for (e, vs) in &blocks {
        let parametric = options.native_parametric && vs.iter().all(|v| has_params(*v, e.dim));
        o.int(e.dim as i32)?;
        o.int(e.tag)?;
        o.int(parametric as i32)?;
        o.size(vs.len() as u64)?;
        o.nl()?;
        for v in vs {
            o.size(node_tag[v.idx()])?;
            o.nl()?;
        }
        for v in vs {
            let x = mesh.coord(*v);
            o.real(x.x)?;
            o.real(x.y)?;
            o.real(x.z)?;
            if parametric {
                let p = mesh.vert_params(*v);
                for u in &p[..e.dim as usize] {
                    o.real(*u)?;
                }
            }
            o.nl()?;
        }
    }
    o.section_end("Nodes")?;

    // Element blocks: points on model vertices, then segments, triangles, tets.
    let mut eblocks: BTreeMap<(u8, i32), Vec<Vec<u64>>> = BTreeMap::new();
    let every = options.all_elements || mesh.physical.is_empty();
    let written = |dim: u8, tag: i32| {
        every
            || dim == 3
            || mesh
                .physical
                .first_tag_of(GeomEntity::new(dim, tag))
                .is_some()
    };
    for (e, vs) in blocks.iter().filter(|(e, _)| e.dim == 0) {
        for v in vs {
            eblocks
                .entry((0, e.tag))
                .or_default()
                .push(vec![node_tag[v.idx()]]);
        }
    }
    for s in mesh.segs() {
        let n = mesh.seg(s).map(|v| node_tag[v.idx()]).to_vec();
        eblocks.entry((1, mesh.seg_edge(s))).or_default().push(n);
    }
    for f in mesh.tris() {
        let n = mesh.tri(f).map(|v| node_tag[v.idx()]).to_vec();
        eblocks.entry((2, mesh.tri_face(f))).or_default().push(n);
    }
    for t in mesh.tets() {
        let n = mesh.tet(t).map(|v| node_tag[v.idx()]).to_vec();
        eblocks.entry((3, mesh.tet_region(t))).or_default().push(n);
    }
    eblocks.retain(|(dim, tag), _| written(*dim, *tag));
    let total: usize = eblocks.values().map(Vec::len).sum();
    o.section_start("Elements")?;
    o.size(eblocks.len() as u64)?;
    o.size(total as u64)?;
    o.size(1.min(total as u64))?;
    o.size(total as u64)?;
    o.nl()?;
    let mut etag = 1u64;
    for ((dim, tag), elems) in &eblocks {
        let ty = [POINT, LINE, TRIANGLE, TET][*dim as usize];
        o.int(*dim as i32)?;
        o.int(*tag)?;
        o.int(ty)?;
        o.size(elems.len() as u64)?;
        o.nl()?;
        for nodes in elems {
            o.size(etag)?;
            etag += 1;
            for n in nodes {
                o.size(*n)?;
            }
            o.nl()?;
        }
    }
    o.section_end("Elements")?;

    let any_params = blocks
        .iter()
        .any(|(e, vs)| vs.iter().any(|v| has_params(*v, e.dim)));
    if !options.native_parametric && any_params {
        o.node_data(PARAMETERS_FIELD, 2, &order, |v, out| {
            let dim = vent[v.idx()].dim;
            let p = mesh.vert_params(v);
            out[0] = if dim == 1 || dim == 2 { p[0] } else { f64::NAN };
            out[1] = if dim == 2 { p[1] } else { f64::NAN };
        })?;
    }
    for f in fields {
        o.node_data(&f.name, f.components, &order, |v, out| {
            out.copy_from_slice(f.at(v))
        })?;
    }
    Ok(())
}

/// Read only the `$NodeData` sections of an MSH file (4.1 or 2.2, ASCII or binary 4.1),
/// for a metric stored apart from its mesh. Node tags refer to the mesh's nodes.
pub fn read_node_data(path: &Path) -> Result<Vec<NodeData>, IoError> {
    parse_node_data(path, &read_bytes(path)?)
}

/// [`read_node_data`] on the bytes of the file; `path` names it in errors.
pub fn parse_node_data(path: &Path, data: &[u8]) -> Result<Vec<NodeData>, IoError> {
    let mut c = Cursor::new(path, data);
    if c.try_token()? != Some("$MeshFormat") {
        return Err(IoError::new(
            path,
            "not a Gmsh MSH file (it does not start with $MeshFormat)",
        ));
    }
    c.token("the format version")?;
    let binary = c.parse::<i32>("the file type")? == 1;
    c.parse::<usize>("the data size")?;
    if !c.seek_line("$EndMeshFormat") {
        return Err(c.err("missing $EndMeshFormat"));
    }
    c.expect("$EndMeshFormat")?;
    let mut out = Vec::new();
    while let Some(section) = c.try_token()? {
        if section == "$NodeData" {
            let d = read_node_data_section(&mut c, binary)?;
            if d.name != PARAMETERS_FIELD {
                out.push(d);
            }
            c.expect("$EndNodeData")?;
        } else if let Some(name) = section.strip_prefix('$').filter(|s| !s.starts_with("End")) {
            skip_to_end(&mut c, &format!("$End{name}"))?;
        } else {
            return Err(c.err(format!("expected a section, found `{section}`")));
        }
    }
    Ok(out)
}
