//! Geometric classification of a tet mesh onto a geometric model (DESIGN section 5).
//!
//! From scratch, whatever the mesh file said (its tags are only compared with the result,
//! and its parameters only seed the projection onto the entity they belong to):
//! 1. vertices on the boundary of the tet complex, and vertices near faces that lie inside the
//!    model (faces shared by two solids, embedded faces), go onto the lowest-dimension entity
//!    within tolerance: the faces within tolerance, then the edges and vertices of those faces;
//! 2. open faces of the tet complex, and interior faces whose vertices all lie on one inner
//!    model face, become triangles on the model face common to their vertices' closures (ties
//!    broken by the centroid's distance);
//! 3. triangle edges where model faces meet or end, and seam crossings of a periodic face,
//!    become segments on the model edge common to both vertices' closures;
//! 4. tets are grouped into components across faces that carry no triangle, and each
//!    component goes to the region holding its first tet's centroid;
//! 5. the remaining vertices go to the region of their tets, and the mesh gets the model's
//!    topology.
//!
//! Cost: O(T log T) for the face and edge sorts, plus one projection per candidate vertex
//! and face (in parallel), plus one point-in-solid query per tet component.

use crate::fit::{mesh_bbox, BBox, Fit};
use crate::mesh::{Face, GeomEntity, Mesh, ModelTopology, TetId, VertId, NO_PARAMS};
use cadapt_geometry::{GeomError, GeometricModel, Params};
use glam::DVec3;
use rayon::prelude::*;
use std::collections::{HashMap, HashSet};
use thiserror::Error;

/// Why a mesh could not be classified onto a model.
#[derive(Debug, Error)]
pub enum ClassifyError {
    /// A vertex on the mesh boundary is on no model face.
    #[error(
        "vertex {vert} at {pos}: on the mesh boundary but on no model face within {tol:e} \
         (does the mesh match the model?); {fit}"
    )]
    BoundaryVertexOffModel {
        vert: VertId,
        pos: DVec3,
        tol: f64,
        /// The mesh's and the model's boxes, and the likely cause.
        fit: Box<Fit>,
    },
    /// A boundary triangle's vertices share no model face.
    #[error("boundary triangle ({}, {}, {}) with centroid {pos}: its vertices share no model face", verts[0], verts[1], verts[2])]
    TriangleOnNoFace { verts: [VertId; 3], pos: DVec3 },
    /// Model faces meet at a mesh edge whose vertices share no model edge.
    #[error(
        "mesh edge ({}, {}) at {pos}: model faces {faces:?} meet or end there but no model \
         edge holds both vertices", verts[0], verts[1]
    )]
    EdgeOnNoCurve {
        verts: [VertId; 2],
        pos: DVec3,
        faces: Vec<i32>,
    },
    /// A tet's centroid lies in no region.
    #[error("tet {tet} with centroid {pos}: in no region of the model; {fit}")]
    TetInNoRegion {
        tet: TetId,
        pos: DVec3,
        /// The mesh's and the model's boxes, and the likely cause.
        fit: Box<Fit>,
    },
    /// A geometric query failed.
    #[error(transparent)]
    Geom(#[from] GeomError),
}

/// Options of [`classify`].
#[derive(Clone, Copy, Debug, Default)]
pub struct ClassifyOptions {
    /// Distance (model units) within which a vertex is on an entity, the same for every
    /// entity. By default each entity has its own: `max(1e-6 × model size, 2 × OCCT's
    /// tolerance)` of it (a face's and an edge's also cover their boundary's, where a vertex
    /// on a loose edge sits off the face's surface), bounded for edges, vertices and the final
    /// face choice by a quarter of the vertex's shortest mesh edge.
    pub tolerance: Option<f64>,
}

/// How far a new classification agrees with the one the mesh had (its file's tags).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Agreement {
    /// Vertices with the same entity, of all vertices.
    pub vertices: [usize; 2],
    /// Triangles present before with the same face, of all triangles after.
    pub triangles: [usize; 2],
    /// Segments present before with the same edge, of all segments after.
    pub segments: [usize; 2],
    /// Tets with the same region, of all tets.
    pub tets: [usize; 2],
}

/// Below this share of agreeing vertices, triangles, segments or tets, a mesh file's tags
/// do not follow the model's numbering (a mesh of the same part made from another export of
/// it): `check` then checks the classification made from scratch, as `adapt` uses.
pub const TAGS_MATCH_SHARE: f64 = 0.99;

impl Agreement {
    /// The lowest share of agreement over vertices, triangles, segments and tets (1 for
    /// kinds the mesh has none of).
    pub fn min_share(&self) -> f64 {
        [self.vertices, self.triangles, self.segments, self.tets]
            .iter()
            .map(|[a, b]| if *b == 0 { 1.0 } else { *a as f64 / *b as f64 })
            .fold(1.0, f64::min)
    }
    /// Whether everything agrees.
    pub fn is_total(&self) -> bool {
        [self.vertices, self.triangles, self.segments, self.tets]
            .iter()
            .all(|[a, b]| a == b)
    }
}

/// What [`classify`] did.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ClassifyReport {
    /// The largest per-entity distance tolerance, model units (the user's one if given).
    pub tolerance: f64,
    /// Vertices classified on model vertices, edges, faces and regions.
    pub vertices_by_dim: [usize; 4],
    /// Triangles created (boundary and interface).
    pub triangles: usize,
    /// Segments created.
    pub segments: usize,
    /// Connected tet components between triangles.
    pub tet_components: usize,
    /// Agreement with the classification the mesh had, if it had one.
    pub agreement: Option<Agreement>,
}

/// The previous classification, for [`Agreement`].
struct Before {
    verts: Vec<Option<GeomEntity>>,
    /// Each vertex's parameters on its entity, which seed the projections onto it.
    params: Vec<Params>,
    tris: HashMap<[VertId; 3], i32>,
    segs: HashMap<[VertId; 2], i32>,
    regions: Vec<i32>,
}

fn sorted3(mut v: [VertId; 3]) -> [VertId; 3] {
    v.sort();
    v
}

fn sorted2(a: VertId, b: VertId) -> [VertId; 2] {
    [a.min(b), a.max(b)]
}

fn inflate(b: [f64; 6], tol: f64) -> [f64; 6] {
    [
        b[0] - tol,
        b[1] - tol,
        b[2] - tol,
        b[3] + tol,
        b[4] + tol,
        b[5] + tol,
    ]
}

fn in_box(b: &[f64; 6], x: DVec3) -> bool {
    x.x >= b[0] && x.y >= b[1] && x.z >= b[2] && x.x <= b[3] && x.y <= b[4] && x.z <= b[5]
}

/// The largest tolerance a caller may give (`--tol`), as a fraction of the model's size
/// ([`crate::model::model_size`]): a tolerance near the model's size puts every boundary
/// vertex on a model vertex.
pub const MAX_RELATIVE_TOL: f64 = 1e-2;

/// The default distance tolerance for `model`: `max(1e-6 × model size, 10 × the largest
/// entity tolerance)`, model units. It is what `check` holds vertices to; classification
/// itself uses per-entity tolerances ([`ClassifyOptions::tolerance`]).
pub fn default_tolerance(model: &dyn GeometricModel) -> Result<f64, GeomError> {
    let index = ModelIndex::new(model, &ClassifyOptions::default())?;
    Ok((1e-6 * index.size).max(10.0 * index.max_occ_tol))
}

/// A vertex is on a lower-dimension entity only within this fraction of its shortest mesh
/// edge: the nearest other mesh vertex is at least that edge away, so a tolerance of a
/// quarter of it cannot pull a vertex onto an entity another vertex of the mesh holds (a
/// short model curve's end vertex, on a file with loose tolerances).
const LOCAL_SIZE_FRACTION: f64 = 0.25;

/// How many times OCCT's own tolerance of an entity a mesh vertex may be from it: OCCT
/// guarantees its tolerance, a mesher's node placement adds round-off.
const OCC_TOL_FACTOR: f64 = 2.0;

/// The model's entities with the lookups classification needs, computed once.
struct ModelIndex<'a> {
    model: &'a dyn GeometricModel,
    /// Bounding-box diagonal of the model, model units.
    size: f64,
    /// The box of every entity of the model.
    bbox: BBox,
    /// The largest OCCT tolerance of a vertex, edge or face, model units.
    max_occ_tol: f64,
    /// The user's tolerance, which replaces every per-entity one.
    user_tol: Option<f64>,
    /// Per vertex, edge and face: the distance within which a mesh vertex may be on it
    /// (before the local-size bound), model units. A face's covers its boundary's, since a
    /// vertex on a loose edge is that edge's tolerance off the face's surface.
    tol: HashMap<GeomEntity, f64>,
    /// Faces with their boxes inflated by their tolerance.
    faces: Vec<(GeomEntity, [f64; 6])>,
    /// Faces inside the model: shared by two solids, bounding none, or embedded in one.
    inner_faces: HashSet<GeomEntity>,
    boxes: HashMap<GeomEntity, [f64; 6]>,
    closure_edges: HashMap<GeomEntity, Vec<GeomEntity>>,
    closure_verts: HashMap<GeomEntity, Vec<GeomEntity>>,
    up_faces: HashMap<GeomEntity, Vec<GeomEntity>>,
    up_edges: HashMap<GeomEntity, Vec<GeomEntity>>,
    /// Regions whose closure holds each face, edge and vertex (empty for a free face).
    up_regions: HashMap<GeomEntity, Vec<GeomEntity>>,
}

impl<'a> ModelIndex<'a> {
    fn new(model: &'a dyn GeometricModel, opts: &ClassifyOptions) -> Result<Self, GeomError> {
        let mut lo = DVec3::INFINITY;
        let mut hi = DVec3::NEG_INFINITY;
        let mut max_occ_tol: f64 = 0.0;
        let mut boxes = HashMap::new();
        for d in 0..4 {
            for e in model.entities(d) {
                let b = model.bbox(e)?;
                lo = lo.min(DVec3::new(b[0], b[1], b[2]));
                hi = hi.max(DVec3::new(b[3], b[4], b[5]));
                if d < 3 {
                    max_occ_tol = max_occ_tol.max(model.tolerance(e));
                }
                boxes.insert(e, b);
            }
        }
        let size = (hi - lo).length().max(f64::MIN_POSITIVE);
        let bbox = [lo.x, lo.y, lo.z, hi.x, hi.y, hi.z];
        let floor = 1e-6 * size;
        let own = |e: GeomEntity| -> f64 {
            opts.tolerance
                .unwrap_or_else(|| floor.max(OCC_TOL_FACTOR * model.tolerance(e)))
        };
        let mut tol = HashMap::new();
        let mut embedded = HashSet::new();
        for r in model.entities(3) {
            embedded.extend(model.embedded(r));
        }
        let mut closure_edges = HashMap::new();
        let mut closure_verts = HashMap::new();
        let mut up_regions = HashMap::new();
        for v in model.entities(0) {
            tol.insert(v, own(v));
            up_regions.insert(v, model.adjacent(v, 3)?);
        }
        for e in model.entities(1) {
            let verts = model.adjacent(e, 0)?;
            let t = verts.iter().map(|v| tol[v]).fold(own(e), f64::max);
            tol.insert(e, t);
            closure_verts.insert(e, verts);
            up_regions.insert(e, model.adjacent(e, 3)?);
        }
        let mut faces = Vec::new();
        let mut inner_faces = HashSet::new();
        for f in model.entities(2) {
            let regions = model.adjacent(f, 3)?;
            if regions.len() != 1 || embedded.contains(&f) {
                inner_faces.insert(f);
            }
            up_regions.insert(f, regions);
            let all_edges = model.adjacent(f, 1)?;
            let t = all_edges.iter().map(|e| tol[e]).fold(own(f), f64::max);
            tol.insert(f, t);
            faces.push((f, inflate(boxes[&f], t)));
            let edges: Vec<GeomEntity> = all_edges
                .into_iter()
                .filter(|e| !model.is_degenerate(*e))
                .collect();
            closure_edges.insert(f, edges);
            closure_verts.insert(f, model.adjacent(f, 0)?);
        }
        let mut up_faces = HashMap::new();
        let mut up_edges = HashMap::new();
        for e in model.entities(1) {
            up_faces.insert(e, model.adjacent(e, 2)?);
        }
        for v in model.entities(0) {
            up_faces.insert(v, model.adjacent(v, 2)?);
            let edges: Vec<GeomEntity> = model
                .adjacent(v, 1)?
                .into_iter()
                .filter(|e| !model.is_degenerate(*e))
                .collect();
            up_edges.insert(v, edges);
        }
        Ok(ModelIndex {
            bbox,
            model,
            size,
            max_occ_tol,
            user_tol: opts.tolerance,
            tol,
            faces,
            inner_faces,
            boxes,
            closure_edges,
            closure_verts,
            up_faces,
            up_edges,
            up_regions,
        })
    }

    /// The tolerance of entity `e` for a vertex whose shortest mesh edge is `local` long:
    /// the entity's own, bounded by a fraction of the local size (unless the user gave one).
    fn tol_at(&self, e: GeomEntity, local: f64) -> f64 {
        let t = self.tol.get(&e).copied().unwrap_or(0.0);
        match self.user_tol {
            Some(_) => t,
            None => t.min(LOCAL_SIZE_FRACTION * local),
        }
    }

    /// Whether some region's closure holds every one of `faces` (then the faces cannot be
    /// coincident faces of different solids).
    fn share_a_region(&self, faces: &[GeomEntity]) -> bool {
        let Some(first) = faces.first() else {
            return true;
        };
        self.up_regions[first]
            .iter()
            .any(|r| faces.iter().all(|f| self.up_regions[f].contains(r)))
    }

    /// The lowest-dimension entity near `x` with its parameters, or None when no model
    /// face is within tolerance. `local` is the vertex's shortest mesh edge (model units);
    /// `region` finds the region its tets are in, asked only when the faces near `x` belong
    /// to different solids (an assembly's coincident faces): only entities in that region's
    /// closure are then candidates, since a vertex's entity bounds every region of its tets.
    fn locate(
        &self,
        x: DVec3,
        local: f64,
        seed: Option<(GeomEntity, Params)>,
        region: impl Fn() -> Result<Option<GeomEntity>, GeomError>,
    ) -> Result<Option<(GeomEntity, Params)>, GeomError> {
        let m = self.model;
        // The mesh file's entity and parameters seed Newton on that one entity: the closest
        // point is the same (a vertex on the entity is its own foot), found without OCCT's
        // global search, which costs 10 ms on a periodic B-spline face.
        // Parameters that lead elsewhere (a file from another tool) fall back to the search.
        let closest = |e: GeomEntity, tol: f64| -> Result<(DVec3, Params), GeomError> {
            if let Some((_, p)) = seed.filter(|(s, _)| *s == e) {
                let r = m.closest_point(e, x, Some(p))?;
                if r.0.distance(x) <= tol {
                    return Ok(r);
                }
            }
            m.closest_point(e, x, None)
        };
        let mut near_faces = Vec::new();
        for (f, b) in &self.faces {
            if in_box(b, x) {
                let (p, uv) = closest(*f, self.tol[f])?;
                let d = p.distance(x);
                if d <= self.tol[f] {
                    near_faces.push((*f, uv, d));
                }
            }
        }
        if near_faces.is_empty() {
            return Ok(None);
        }
        let face_list: Vec<GeomEntity> = near_faces.iter().map(|f| f.0).collect();
        let mut allowed: Option<GeomEntity> = None;
        if !self.share_a_region(&face_list) {
            allowed = region()?;
            if let Some(r) = allowed {
                near_faces.retain(|(f, _, _)| self.up_regions[f].contains(&r));
                if near_faces.is_empty() {
                    return Ok(None);
                }
            }
        }
        let in_allowed = |e: &GeomEntity| allowed.is_none_or(|r| self.up_regions[e].contains(&r));
        let mut edges: Vec<GeomEntity> = near_faces
            .iter()
            .flat_map(|(f, _, _)| self.closure_edges[f].iter().copied())
            .filter(in_allowed)
            .collect();
        edges.sort();
        edges.dedup();
        let mut near_edges = Vec::new();
        for e in edges {
            let t = self.tol_at(e, local);
            if in_box(&inflate(self.boxes[&e], t), x) {
                let (p, par) = closest(e, t)?;
                let d = p.distance(x);
                if d <= t {
                    near_edges.push((e, par, d));
                }
            }
        }
        let mut verts: Vec<GeomEntity> = near_faces
            .iter()
            .flat_map(|(f, _, _)| self.closure_verts[f].iter().copied())
            .filter(in_allowed)
            .collect();
        verts.sort();
        verts.dedup();
        let mut best_vertex: Option<(GeomEntity, f64)> = None;
        for v in verts {
            let b = self.boxes[&v];
            let d = DVec3::new(b[0], b[1], b[2]).distance(x);
            if d <= self.tol_at(v, local) && best_vertex.is_none_or(|(_, bd)| d < bd) {
                best_vertex = Some((v, d));
            }
        }
        if let Some((v, _)) = best_vertex {
            return Ok(Some((v, NO_PARAMS)));
        }
        let nearest = |a: &(GeomEntity, Params, f64), b: &(GeomEntity, Params, f64)| {
            a.2.total_cmp(&b.2).then(a.0.cmp(&b.0))
        };
        if let Some((e, t, _)) = near_edges.iter().min_by(|a, b| nearest(a, b)) {
            return Ok(Some((*e, [t[0], f64::NAN])));
        }
        // A vertex is on a face within the face's own tolerance, bounded by the local size.
        Ok(near_faces
            .iter()
            .filter(|(f, _, d)| *d <= self.tol_at(*f, local))
            .min_by(|a, b| nearest(a, b))
            .map(|(f, uv, _)| (*f, *uv)))
    }

    /// Model faces whose closure holds entity `e` (of dimension 0..2).
    fn faces_of(&self, e: GeomEntity) -> Vec<GeomEntity> {
        match e.dim {
            2 => vec![e],
            0 | 1 => self.up_faces.get(&e).cloned().unwrap_or_default(),
            _ => Vec::new(),
        }
    }

    /// Model edges whose closure holds entity `e` (of dimension 0..1).
    fn edges_of(&self, e: GeomEntity) -> Vec<GeomEntity> {
        match e.dim {
            1 => vec![e],
            0 => self.up_edges.get(&e).cloned().unwrap_or_default(),
            _ => Vec::new(),
        }
    }
}

fn intersect(a: &[GeomEntity], b: &[GeomEntity]) -> Vec<GeomEntity> {
    a.iter().filter(|x| b.contains(x)).copied().collect()
}

/// Classify `mesh` onto `model` from scratch (see the module documentation). The mesh's
/// previous classification, if any, is only compared with the result ([`Agreement`]).
/// Tets and vertices are kept; triangles, segments, vertex entities and parameters, regions
/// and the topology are replaced.
pub fn classify(
    mesh: &mut Mesh,
    model: &dyn GeometricModel,
    opts: &ClassifyOptions,
) -> Result<ClassifyReport, ClassifyError> {
    let index = ModelIndex::new(model, opts)?;
    // The largest per-entity tolerance: for box tests and messages, never for deciding
    // which entity a vertex is on.
    let tol = index.tol.values().copied().fold(0.0, f64::max);
    let before = mesh.is_classified().then(|| Before {
        verts: (0..mesh.vert_capacity())
            .map(|i| mesh.vert_class(VertId::from_idx(i)))
            .collect(),
        params: (0..mesh.vert_capacity())
            .map(|i| mesh.vert_params(VertId::from_idx(i)))
            .collect(),
        tris: mesh
            .tris()
            .map(|f| (sorted3(mesh.tri(f)), mesh.tri_face(f)))
            .collect(),
        segs: mesh
            .segs()
            .map(|s| {
                let [a, b] = mesh.seg(s);
                (sorted2(a, b), mesh.seg_edge(s))
            })
            .collect(),
        regions: (0..mesh.tet_capacity())
            .map(|i| mesh.tet_region(TetId::from_idx(i)))
            .collect(),
    });
    mesh.clear_classification();

    // 1. Vertices.
    let faces = mesh.faces();
    let open: Vec<([VertId; 3], TetId)> = mesh.open_faces_of(&faces);
    let mut on_boundary = vec![false; mesh.vert_capacity()];
    for (f, _) in &open {
        for v in f {
            on_boundary[v.idx()] = true;
        }
    }
    let inner_boxes: Vec<[f64; 6]> = index
        .inner_faces
        .iter()
        .map(|f| inflate(index.boxes[f], tol))
        .collect();
    let candidates: Vec<VertId> = mesh
        .verts()
        .filter(|v| on_boundary[v.idx()] || inner_boxes.iter().any(|b| in_box(b, mesh.coord(*v))))
        .collect();
    let local = shortest_edges(mesh);
    let regions = model.entities(3);
    let region_boxes: Vec<[f64; 6]> = regions
        .iter()
        .map(|r| inflate(index.boxes[r], tol))
        .collect();
    let region_at = |c: DVec3| -> Result<Option<GeomEntity>, GeomError> {
        for (r, b) in regions.iter().zip(&region_boxes) {
            if in_box(b, c) && model.is_point_in_region(*r, c)? {
                return Ok(Some(*r));
            }
        }
        Ok(None)
    };
    // Where faces of different solids meet (an assembly's coincident faces), a vertex goes
    // to the entities of its tets' region: the region of its connected piece of mesh.
    let (piece_of_tet, piece_region) = if regions.len() > 1 {
        let mut uf = UnionFind::new(mesh.tet_capacity());
        for f in &faces {
            if let [Some(a), Some(b)] = f.tets {
                uf.union(a.idx(), b.idx());
            }
        }
        let roots: Vec<usize> = (0..mesh.tet_capacity()).map(|i| uf.find(i)).collect();
        let by_root = component_regions(mesh, &roots, &region_at)?;
        (roots, by_root)
    } else {
        (Vec::new(), HashMap::new())
    };
    let region_of_vertex = |v: VertId| -> Result<Option<GeomEntity>, GeomError> {
        if regions.len() <= 1 {
            return Ok(regions.first().copied());
        }
        Ok(mesh
            .vert_tets(v)
            .first()
            .and_then(|t| piece_region.get(&piece_of_tet[t.idx()]))
            .and_then(|(r, _)| *r))
    };
    let located: Vec<Result<Option<(GeomEntity, Params)>, GeomError>> = candidates
        .par_iter()
        .map(|v| {
            let seed = before.as_ref().and_then(|b| {
                let e = b.verts.get(v.idx()).copied().flatten()?;
                let p = b.params[v.idx()];
                let n = e.dim as usize;
                (n > 0 && n < 3 && p[..n].iter().all(|x| x.is_finite())).then_some((e, p))
            });
            index.locate(mesh.coord(*v), local[v.idx()], seed, || {
                region_of_vertex(*v)
            })
        })
        .collect();
    for (v, r) in candidates.iter().zip(located) {
        match r? {
            Some((e, p)) => mesh.set_vert_class(*v, Some(e), p),
            None if on_boundary[v.idx()] => {
                return Err(ClassifyError::BoundaryVertexOffModel {
                    vert: *v,
                    pos: mesh.coord(*v),
                    tol,
                    fit: Box::new(Fit {
                        mesh: mesh_bbox(mesh),
                        model: index.bbox,
                    }),
                })
            }
            None => {}
        }
    }

    // 2. Triangles.
    let faces_at = |mesh: &Mesh, v: VertId| -> Vec<GeomEntity> {
        mesh.vert_class(v)
            .map(|e| index.faces_of(e))
            .unwrap_or_default()
    };
    let common_faces = |mesh: &Mesh, f: &[VertId; 3]| -> Vec<GeomEntity> {
        let a = faces_at(mesh, f[0]);
        let b = intersect(&a, &faces_at(mesh, f[1]));
        intersect(&b, &faces_at(mesh, f[2]))
    };
    let centroid = |mesh: &Mesh, f: &[VertId; 3]| -> DVec3 {
        (mesh.coord(f[0]) + mesh.coord(f[1]) + mesh.coord(f[2])) / 3.0
    };
    let nearest_face = |c: DVec3, cands: &[GeomEntity]| -> Result<(GeomEntity, f64), GeomError> {
        let mut best = (cands[0], f64::INFINITY);
        for f in cands {
            let d = model.closest_point(*f, c, None)?.0.distance(c);
            if d < best.1 {
                best = (*f, d);
            }
        }
        Ok(best)
    };
    let mut new_tris: Vec<([VertId; 3], i32)> = Vec::with_capacity(open.len());
    // The normal of each open-face triangle pointing away from its tet (faces come oriented
    // outward), to tell the two sides of a slit face apart at its rim (step 3).
    let mut away: HashMap<[VertId; 3], DVec3> = HashMap::new();
    for (f, _) in &open {
        let p = f.map(|v| mesh.coord(v));
        away.insert(sorted3(*f), (p[1] - p[0]).cross(p[2] - p[0]));
        let cands = common_faces(mesh, f);
        let face = match cands.len() {
            0 => {
                return Err(ClassifyError::TriangleOnNoFace {
                    verts: *f,
                    pos: centroid(mesh, f),
                })
            }
            1 => cands[0],
            _ => nearest_face(centroid(mesh, f), &cands)?.0,
        };
        new_tris.push((*f, face.tag));
    }
    if !index.inner_faces.is_empty() {
        let inner: Vec<&Face> = faces
            .iter()
            .filter(|f| f.uses == 2)
            .filter(|f| {
                f.verts
                    .iter()
                    .all(|v| mesh.vert_class(*v).is_some_and(|e| e.dim <= 2))
            })
            .collect();
        for f in inner {
            let cands: Vec<GeomEntity> = common_faces(mesh, &f.verts)
                .into_iter()
                .filter(|g| index.inner_faces.contains(g))
                .collect();
            if cands.is_empty() {
                continue;
            }
            let c = centroid(mesh, &f.verts);
            let (face, d) = nearest_face(c, &cands)?;
            let shortest = [(0, 1), (1, 2), (0, 2)]
                .iter()
                .map(|&(a, b)| mesh.coord(f.verts[a]).distance(mesh.coord(f.verts[b])))
                .fold(f64::INFINITY, f64::min);
            // A face whose vertices lie on an inner model face but which cuts across it (a
            // chord of a curved face, or outside a trimmed one) is not on it.
            if d <= tol.max(0.1 * shortest) {
                let oriented = f
                    .tets
                    .first()
                    .copied()
                    .flatten()
                    .and_then(|t| mesh.oriented_face(t, f.verts))
                    .unwrap_or(f.verts);
                new_tris.push((oriented, face.tag));
            }
        }
    }
    for (v, tag) in &new_tris {
        mesh.add_tri(*v, *tag);
    }

    // 3. Segments.
    let mut edge_uses: HashMap<[VertId; 2], Vec<(i32, VertId)>> = HashMap::new();
    for (v, tag) in &new_tris {
        for (a, b, c) in [(0, 1, 2), (1, 2, 0), (0, 2, 1)] {
            edge_uses
                .entry(sorted2(v[a], v[b]))
                .or_default()
                .push((*tag, v[c]));
        }
    }
    let mut keys: Vec<[VertId; 2]> = edge_uses.keys().copied().collect();
    keys.sort();
    let edges_at = |mesh: &Mesh, v: VertId| -> Vec<GeomEntity> {
        mesh.vert_class(v)
            .map(|e| index.edges_of(e))
            .unwrap_or_default()
    };
    for key in keys {
        let uses = &edge_uses[&key];
        let mut face_tags: Vec<i32> = uses.iter().map(|u| u.0).collect();
        face_tags.sort();
        let distinct: Vec<i32> = {
            let mut d = face_tags.clone();
            d.dedup();
            d
        };
        let ends = distinct
            .iter()
            .any(|t| face_tags.iter().filter(|x| *x == t).count() == 1);
        let cands = intersect(&edges_at(mesh, key[0]), &edges_at(mesh, key[1]));
        let mid = 0.5 * (mesh.coord(key[0]) + mesh.coord(key[1]));
        // A segment where some face's triangles end at this edge. Where several faces' all
        // pass over it (each uses it twice), it is a chord of each and they meet elsewhere:
        // a coarse mesh of a cylinder split in halves has its diameter on both halves.
        let chosen = if ends {
            let on_all: Vec<GeomEntity> = cands
                .iter()
                .filter(|e| {
                    distinct
                        .iter()
                        .all(|t| index.faces_of(**e).contains(&GeomEntity::face(*t)))
                })
                .copied()
                .collect();
            let pool = if on_all.is_empty() { &cands } else { &on_all };
            if pool.is_empty() {
                return Err(ClassifyError::EdgeOnNoCurve {
                    verts: key,
                    pos: mid,
                    faces: distinct,
                });
            }
            Some(nearest_edge(model, mid, pool)?)
        } else if distinct.len() > 1 {
            None
        } else if uses.len() == 2
            && index.inner_faces.contains(&GeomEntity::face(distinct[0]))
            && opposite_sides(&away, key, uses[0].1, uses[1].1)
        {
            // The rim of a slit face: its two triangles there, one per side, are faces of
            // tets on opposite sides, so the face ends here on each side.
            let face = GeomEntity::face(distinct[0]);
            let rim: Vec<GeomEntity> = cands
                .iter()
                .filter(|e| index.faces_of(**e).contains(&face))
                .copied()
                .collect();
            if rim.is_empty() {
                None
            } else {
                Some(nearest_edge(model, mid, &rim)?)
            }
        } else {
            // One face on both sides: a segment only where the edge is a seam of the face
            // and the two triangles lie on opposite sides of it in parameter space.
            let face = GeomEntity::face(distinct[0]);
            let seams: Vec<GeomEntity> = cands
                .iter()
                .filter(|e| index.faces_of(**e) == vec![face])
                .copied()
                .collect();
            if seams.is_empty() || uses.len() != 2 {
                None
            } else if crosses_seam(model, face, mesh.coord(uses[0].1), mesh.coord(uses[1].1))? {
                Some(nearest_edge(model, mid, &seams)?)
            } else {
                None
            }
        };
        if let Some(e) = chosen {
            mesh.add_seg(key, e.tag);
        }
    }

    // 4. Regions, a vote of a few point-in-solid queries per component of tets between
    // triangles.
    let tri_keys: HashSet<[VertId; 3]> = new_tris.iter().map(|(v, _)| sorted3(*v)).collect();
    let mut uf = UnionFind::new(mesh.tet_capacity());
    for f in &faces {
        if let [Some(a), Some(b)] = f.tets {
            if !tri_keys.contains(&f.verts) {
                uf.union(a.idx(), b.idx());
            }
        }
    }
    let roots: Vec<usize> = (0..mesh.tet_capacity()).map(|i| uf.find(i)).collect();
    let component_region = component_regions(mesh, &roots, &region_at)?;
    for t in mesh.tets().collect::<Vec<_>>() {
        let (r, first) = component_region[&roots[t.idx()]];
        let r = r.ok_or_else(|| {
            let p = mesh.tet_points(first);
            ClassifyError::TetInNoRegion {
                tet: first,
                pos: (p[0] + p[1] + p[2] + p[3]) / 4.0,
                fit: Box::new(Fit {
                    mesh: mesh_bbox(mesh),
                    model: index.bbox,
                }),
            }
        })?;
        mesh.set_tet_region(t, r.tag);
    }

    // 5. Interior vertices and the topology.
    let verts: Vec<VertId> = mesh.verts().collect();
    for v in &verts {
        if mesh.vert_class(*v).is_none() {
            let r = mesh
                .vert_tets(*v)
                .first()
                .map(|t| mesh.tet_region(*t))
                .unwrap_or(0);
            mesh.set_vert_class(*v, Some(GeomEntity::region(r)), NO_PARAMS);
        }
    }
    mesh.topology = ModelTopology::from_model(model);
    mesh.update_slit_faces();

    let mut report = ClassifyReport {
        tolerance: tol,
        triangles: mesh.n_tris(),
        segments: mesh.n_segs(),
        tet_components: component_region.len(),
        ..Default::default()
    };
    for v in &verts {
        if let Some(e) = mesh.vert_class(*v) {
            report.vertices_by_dim[e.dim as usize] += 1;
        }
    }
    if let Some(b) = &before {
        if !mesh.physical.is_empty() {
            mesh.physical = mesh.physical.carried(&predecessors(mesh, b));
        }
    }
    report.agreement = before.map(|b| agreement(mesh, &b));
    Ok(report)
}

/// For each entity of the new classification, the entity of the old one that held most of
/// its cells (tets, triangles and segments by their vertices, model vertices by the vertex;
/// ties to the lowest old tag): how physical groups follow entities that classification
/// renamed. A new entity none of whose cells had an old entity of its dimension is absent.
fn predecessors(mesh: &Mesh, b: &Before) -> HashMap<GeomEntity, GeomEntity> {
    let mut votes: HashMap<(GeomEntity, GeomEntity), usize> = HashMap::new();
    let mut vote = |new: GeomEntity, old: GeomEntity| *votes.entry((new, old)).or_default() += 1;
    for t in mesh.tets() {
        if let Some(&r) = b.regions.get(t.idx()) {
            vote(
                GeomEntity::region(mesh.tet_region(t)),
                GeomEntity::region(r),
            );
        }
    }
    for f in mesh.tris() {
        if let Some(&old) = b.tris.get(&sorted3(mesh.tri(f))) {
            vote(GeomEntity::face(mesh.tri_face(f)), GeomEntity::face(old));
        }
    }
    for s in mesh.segs() {
        let [x, y] = mesh.seg(s);
        if let Some(&old) = b.segs.get(&sorted2(x, y)) {
            vote(GeomEntity::edge(mesh.seg_edge(s)), GeomEntity::edge(old));
        }
    }
    for v in mesh.verts() {
        let new = mesh.vert_class(v).filter(|e| e.dim == 0);
        let old = b
            .verts
            .get(v.idx())
            .copied()
            .flatten()
            .filter(|e| e.dim == 0);
        if let (Some(new), Some(old)) = (new, old) {
            vote(new, old);
        }
    }
    let mut best: HashMap<GeomEntity, (usize, GeomEntity)> = HashMap::new();
    for ((new, old), n) in votes {
        let e = best.entry(new).or_insert((n, old));
        if n > e.0 || (n == e.0 && old.tag < e.1.tag) {
            *e = (n, old);
        }
    }
    best.into_iter().map(|(new, (_, old))| (new, old)).collect()
}

/// Tets sampled per component when voting for its region.
const REGION_VOTES: usize = 25;

/// The region of each component of tets (keyed by the component's root in `roots`, indexed
/// by tet), with the component's first tet: a vote of up to [`REGION_VOTES`] tets spread
/// evenly over it, each weighted by its volume, for the region holding its centroid (ties
/// to the lowest tag; None when no centroid is in any region). One centroid is not enough:
/// on a coarse mesh of a concave curved face a tet cuts the chord and its centroid can lie
/// in the solid beyond (as1's rod in its hole).
fn component_regions(
    mesh: &Mesh,
    roots: &[usize],
    region_at: &dyn Fn(DVec3) -> Result<Option<GeomEntity>, GeomError>,
) -> Result<HashMap<usize, (Option<GeomEntity>, TetId)>, GeomError> {
    let mut members: HashMap<usize, Vec<TetId>> = HashMap::new();
    for t in mesh.tets() {
        members.entry(roots[t.idx()]).or_default().push(t);
    }
    let mut out = HashMap::new();
    for (root, tets) in members {
        let k = tets.len().min(REGION_VOTES);
        let mut votes: Vec<(GeomEntity, f64)> = Vec::new();
        for i in 0..k {
            let t = tets[i * tets.len() / k];
            let p = mesh.tet_points(t);
            if let Some(r) = region_at((p[0] + p[1] + p[2] + p[3]) / 4.0)? {
                let w = mesh.tet_volume(t).abs();
                match votes.iter_mut().find(|(e, _)| *e == r) {
                    Some((_, total)) => *total += w,
                    None => votes.push((r, w)),
                }
            }
        }
        let winner = votes
            .iter()
            .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
            .map(|(r, _)| *r);
        out.insert(root, (winner, tets[0]));
    }
    Ok(out)
}

/// The shortest mesh edge at each vertex (by vertex index), model units; infinite for a
/// vertex without tets.
fn shortest_edges(mesh: &Mesh) -> Vec<f64> {
    let mut out = vec![f64::INFINITY; mesh.vert_capacity()];
    for t in mesh.tets() {
        let v = mesh.tet(t);
        for [a, b] in crate::mesh::TET_EDGES {
            let d = mesh.coord(v[a]).distance(mesh.coord(v[b]));
            for w in [v[a], v[b]] {
                out[w.idx()] = out[w.idx()].min(d);
            }
        }
    }
    out
}

fn nearest_edge(
    model: &dyn GeometricModel,
    x: DVec3,
    cands: &[GeomEntity],
) -> Result<GeomEntity, GeomError> {
    if cands.len() == 1 {
        return Ok(cands[0]);
    }
    let mut best = (cands[0], f64::INFINITY);
    for e in cands {
        let d = model.closest_point(*e, x, None)?.0.distance(x);
        if d < best.1 {
            best = (*e, d);
        }
    }
    Ok(best.0)
}

/// Whether the open-face triangles on edge `key` with third vertices `c` and `d` lie on
/// opposite sides of their face: their normals away from their tets are opposed. False when
/// either is not an open face (an interface triangle has tets on both sides).
fn opposite_sides(
    away: &HashMap<[VertId; 3], DVec3>,
    key: [VertId; 2],
    c: VertId,
    d: VertId,
) -> bool {
    let (Some(n1), Some(n2)) = (
        away.get(&sorted3([key[0], key[1], c])),
        away.get(&sorted3([key[0], key[1], d])),
    ) else {
        return false;
    };
    n1.dot(*n2) < 0.0
}

/// Whether points `a` and `b` of periodic face `f` lie on opposite sides of its seam: their
/// parameters differ by more than half a period in a periodic direction.
fn crosses_seam(
    model: &dyn GeometricModel,
    f: GeomEntity,
    a: DVec3,
    b: DVec3,
) -> Result<bool, GeomError> {
    let per = model.period(f)?;
    let (_, pa) = model.closest_point(f, a, None)?;
    let (_, pb) = model.closest_point(f, b, None)?;
    Ok((0..2).any(|k| per[k].is_some_and(|p| (pa[k] - pb[k]).abs() > 0.5 * p)))
}

fn agreement(mesh: &Mesh, b: &Before) -> Agreement {
    let mut a = Agreement::default();
    for v in mesh.verts() {
        a.vertices[1] += 1;
        a.vertices[0] += (b.verts.get(v.idx()).copied().flatten() == mesh.vert_class(v)) as usize;
    }
    for f in mesh.tris() {
        a.triangles[1] += 1;
        a.triangles[0] += (b.tris.get(&sorted3(mesh.tri(f))) == Some(&mesh.tri_face(f))) as usize;
    }
    for s in mesh.segs() {
        let [x, y] = mesh.seg(s);
        a.segments[1] += 1;
        a.segments[0] += (b.segs.get(&sorted2(x, y)) == Some(&mesh.seg_edge(s))) as usize;
    }
    for t in mesh.tets() {
        a.tets[1] += 1;
        a.tets[0] += (b.regions.get(t.idx()) == Some(&mesh.tet_region(t))) as usize;
    }
    a
}

/// Disjoint sets over `0..n` with path halving and union by index (deterministic).
struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n).collect(),
        }
    }
    fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }
    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            let (lo, hi) = (ra.min(rb), ra.max(rb));
            self.parent[hi] = lo;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures;
    use cadapt_geometry::analytic::AxisBox;

    #[test]
    fn kuhn_grid_reclassifies_onto_the_unit_box_exactly_as_the_fixture() {
        let mut m = fixtures::kuhn_grid(3);
        let r = classify(&mut m, &AxisBox::unit(), &ClassifyOptions::default()).unwrap();
        let a = r.agreement.unwrap();
        assert!(a.is_total(), "{a:?}");
        assert_eq!(r.vertices_by_dim, [8, 12 * 2, 6 * 4, 8]);
        assert!(m.check().is_empty(), "{:?}", m.check());
    }

    #[test]
    fn a_bare_mesh_is_classified_from_scratch() {
        let mut m = fixtures::kuhn_grid_unclassified(2);
        let r = classify(&mut m, &AxisBox::unit(), &ClassifyOptions::default()).unwrap();
        assert!(r.agreement.is_none());
        assert_eq!(r.triangles, 12 * 4);
        assert_eq!(m.n_segs(), 12 * 2);
        assert!(m.check().is_empty(), "{:?}", m.check());
    }

    /// The unit box as a file with loose tolerances would describe it: every entity's
    /// tolerance is `tol`.
    struct LooseBox {
        inner: AxisBox,
        tol: f64,
    }

    impl GeometricModel for LooseBox {
        fn entities(&self, dim: u8) -> Vec<GeomEntity> {
            self.inner.entities(dim)
        }
        fn adjacent(&self, e: GeomEntity, dim: u8) -> Result<Vec<GeomEntity>, GeomError> {
            self.inner.adjacent(e, dim)
        }
        fn supports(&self, q: cadapt_geometry::Query) -> bool {
            self.inner.supports(q)
        }
        fn eval(&self, e: GeomEntity, p: Params) -> Result<DVec3, GeomError> {
            self.inner.eval(e, p)
        }
        fn closest_point(
            &self,
            e: GeomEntity,
            x: DVec3,
            hint: Option<Params>,
        ) -> Result<(DVec3, Params), GeomError> {
            self.inner.closest_point(e, x, hint)
        }
        fn range(&self, e: GeomEntity) -> Result<[[f64; 2]; 2], GeomError> {
            self.inner.range(e)
        }
        fn bbox(&self, e: GeomEntity) -> Result<[f64; 6], GeomError> {
            self.inner.bbox(e)
        }
        fn is_point_in_region(&self, e: GeomEntity, x: DVec3) -> Result<bool, GeomError> {
            self.inner.is_point_in_region(e, x)
        }
        fn volume(&self, e: GeomEntity) -> Result<f64, GeomError> {
            self.inner.volume(e)
        }
        fn tolerance(&self, _e: GeomEntity) -> f64 {
            self.tol
        }
    }

    #[test]
    fn loose_cad_tolerances_are_bounded_by_the_local_mesh_size() {
        // Tolerance 0.2 on a grid of edge 1/3: twice (or ten times) the CAD's tolerance would
        // put the vertices at 1/3 along each box edge onto its end vertices. A quarter of the
        // shortest mesh edge (1/12) keeps them on their edges, as the fixture has them.
        let model = LooseBox {
            inner: AxisBox::unit(),
            tol: 0.2,
        };
        let mut m = fixtures::kuhn_grid(3);
        let r = classify(&mut m, &model, &ClassifyOptions::default()).unwrap();
        let a = r.agreement.unwrap();
        assert!(a.is_total(), "{a:?}");
        assert_eq!(r.vertices_by_dim, [8, 12 * 2, 6 * 4, 8]);
        assert!(r.tolerance >= 0.4, "{}", r.tolerance);
    }

    #[test]
    fn a_mesh_off_the_model_is_refused_naming_the_vertex() {
        let mut m = fixtures::kuhn_grid_unclassified(2);
        let big = AxisBox::new(DVec3::splat(-1.0), DVec3::splat(2.0)).unwrap();
        let e = classify(&mut m, &big, &ClassifyOptions::default()).unwrap_err();
        assert!(
            matches!(e, ClassifyError::BoundaryVertexOffModel { .. }),
            "{e}"
        );
        assert!(e.to_string().contains("does the mesh match the model"));
    }
}
