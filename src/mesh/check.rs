//! The mesh invariants that need no geometry (DESIGN section 3). [`Mesh::check`] returns every
//! violation found, each naming the entities at fault, so a test or `cadapt check` can say
//! exactly what is wrong rather than that something is.

use super::topology::{edge_key, sort3};
use super::{GeomEntity, Mesh, SegId, TetId, TriId, VertId};
use glam::DVec3;
use std::collections::HashSet;
use std::fmt;

/// Grid cells a tet's box may span for the overlap search (see [`Mesh::check_cells`]).
const MAX_CELLS_PER_TET: u64 = 4096;

/// One broken invariant.
#[derive(Clone, Debug, PartialEq)]
pub enum Violation {
    /// A live vertex has a NaN or infinite coordinate.
    NonFiniteCoordinate { vert: VertId },
    /// A tet refers to a dead or out-of-range vertex.
    TetDeadVertex { tet: TetId, vert: VertId },
    /// A tet uses the same vertex twice.
    TetRepeatedVertex { tet: TetId },
    /// A tet has zero or negative signed volume (model units³).
    TetNotPositive { tet: TetId, volume: f64 },
    /// The vertex-to-tet adjacency of a vertex disagrees with the tets.
    AdjacencyMismatch { vert: VertId },
    /// A live vertex is used by no tet.
    OrphanVertex { vert: VertId },
    /// Two tets have the same four vertices.
    TetDuplicate { tet: TetId, other: TetId },
    /// Two live vertices used by tets of one region have the same coordinates (a mesh given
    /// twice, or glued badly); touching parts of an assembly, in different regions, may.
    CoincidentVertices { vert: VertId, other: VertId },
    /// A vertex lies strictly inside a tet of its own region that it does not belong to: the
    /// tets overlap.
    VertexInsideTet { vert: VertId, tet: TetId },
    /// A face is used by more than two tets (non-conforming or overlapping mesh).
    FaceOverused { face: [VertId; 3], uses: u32 },
    /// Two tets lie on the same side of their shared face (they overlap).
    FaceSameSide { face: [VertId; 3] },
    /// A face on the boundary of the tet complex carries no triangle.
    OpenFaceWithoutTriangle { face: [VertId; 3] },
    /// A face between tets of two regions carries no interface triangle.
    InterfaceWithoutTriangle {
        face: [VertId; 3],
        regions: [i32; 2],
    },
    /// A stored triangle is not a face of any live tet.
    TriangleNotAFace { tri: TriId },
    /// A stored triangle refers to a dead vertex or repeats one.
    TriangleBadVertex { tri: TriId },
    /// Two stored triangles have the same vertices.
    TriangleDuplicate { tri: TriId, other: TriId },
    /// A stored segment is not an edge of any live tet.
    SegmentNotAnEdge { seg: SegId },
    /// A stored segment refers to a dead vertex or repeats one.
    SegmentBadVertex { seg: SegId },
    /// Two stored segments have the same vertices.
    SegmentDuplicate { seg: SegId, other: SegId },
    /// An edge where triangles of two model faces meet, or where one model face ends, lies on
    /// a model edge but carries no segment.
    CurveEdgeWithoutSegment {
        /// The edge's ends.
        edge: [VertId; 2],
        /// The model faces of its triangles.
        faces: Vec<i32>,
        /// Its length, model units.
        length: f64,
        /// Its mid-point, model units.
        at: glam::DVec3,
    },
    /// A vertex where two model edges meet, or where one ends, is not on a model vertex.
    CurveEndNotModelVertex { vert: VertId },
    /// A vertex of a classified mesh has no classification.
    VertexUnclassified { vert: VertId },
    /// A tet of a classified mesh has no region (tag 0).
    TetUnclassified { tet: TetId },
    /// A vertex is classified on an entity that is not in the closure of a cell it bounds
    /// (Fig. 14's rule: a mesh entity may bound only mesh entities classified on the same
    /// model entity or on ones whose closure holds it).
    VertexNotInClosure {
        vert: VertId,
        class: GeomEntity,
        cell: GeomEntity,
    },
    /// A cell is classified on an entity missing from the mesh's model topology.
    UnknownEntity { entity: GeomEntity },
    /// A model entity has no mesh entity classified on it.
    EntityWithoutMesh { entity: GeomEntity },
    /// An embedded face's triangles say it is slit (or not) but the mesh's set of slit
    /// faces says otherwise, so operations would not keep its sides apart.
    SlitFaceNotRecorded { face: i32, recorded: bool },
    /// A triangle on a slit face is a face of two tets: the slit is sewn there.
    SlitTriangleShared { tri: TriId },
    /// A triangle on a slit face has no vertex inside the face (all on its rim): it cannot
    /// have a copy on each side.
    SlitTriangleOnRim { tri: TriId },
    /// An edge of a slit face's triangles joins two rim vertices across the face without
    /// being a model-edge segment: the two sides would meet along it.
    SlitChord { edge: [VertId; 2] },
    /// A vertex inside a slit face has triangles on both sides of it.
    SlitVertexSides { vert: VertId },
    /// A tet uses a vertex inside a slit face but lies on the other side: it joins the
    /// copies of the two sides.
    SlitTetOnOtherSide { vert: VertId, tet: TetId },
}

impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use Violation::*;
        let v3 = |x: &[VertId; 3]| format!("({}, {}, {})", x[0], x[1], x[2]);
        match self {
            NonFiniteCoordinate { vert } => write!(f, "vertex {vert}: non-finite coordinate"),
            TetDeadVertex { tet, vert } => write!(f, "tet {tet}: uses dead vertex {vert}"),
            TetRepeatedVertex { tet } => write!(f, "tet {tet}: repeats a vertex"),
            TetNotPositive { tet, volume } => {
                write!(f, "tet {tet}: inverted or flat (signed volume {volume:e})")
            }
            AdjacencyMismatch { vert } => write!(f, "vertex {vert}: adjacency out of date"),
            TetDuplicate { tet, other } => {
                write!(f, "tet {tet}: duplicates tet {other} (same four vertices)")
            }
            CoincidentVertices { vert, other } => write!(
                f,
                "vertex {vert}: at the same position as vertex {other} (overlapping copies?)"
            ),
            VertexInsideTet { vert, tet } => {
                write!(f, "vertex {vert}: strictly inside tet {tet} (tets overlap)")
            }
            OrphanVertex { vert } => write!(f, "vertex {vert}: used by no tet"),
            FaceOverused { face, uses } => {
                write!(f, "face {}: used by {uses} tets (at most 2)", v3(face))
            }
            FaceSameSide { face } => {
                write!(f, "face {}: two tets on the same side (overlap)", v3(face))
            }
            OpenFaceWithoutTriangle { face } => {
                write!(f, "boundary face {}: no boundary triangle", v3(face))
            }
            InterfaceWithoutTriangle { face, regions } => write!(
                f,
                "face {} between regions {} and {}: no interface triangle",
                v3(face),
                regions[0],
                regions[1]
            ),
            TriangleNotAFace { tri } => write!(f, "triangle {tri}: not a face of any tet"),
            TriangleBadVertex { tri } => write!(f, "triangle {tri}: dead or repeated vertex"),
            TriangleDuplicate { tri, other } => {
                write!(f, "triangle {tri}: duplicates triangle {other}")
            }
            SegmentNotAnEdge { seg } => write!(f, "segment {seg}: not an edge of any tet"),
            SegmentBadVertex { seg } => write!(f, "segment {seg}: dead or repeated vertex"),
            SegmentDuplicate { seg, other } => {
                write!(f, "segment {seg}: duplicates segment {other}")
            }
            CurveEdgeWithoutSegment {
                edge,
                faces,
                length,
                at,
            } => write!(
                f,
                "edge ({}, {}) at ({:.6e}, {:.6e}, {:.6e}), {length:.3e} long: model faces \
                 {faces:?} meet or end there but no segment lies on it. If no model edge runs \
                 there, it is a chord across a feature smaller than the mesh (a small hole or \
                 slot split into faces, as Gmsh's default mesh leaves it): remesh finer there, \
                 for example with Gmsh's Mesh.MeshSizeFromCurvature = 12 or a smaller \
                 Mesh.MeshSizeMax",
                edge[0], edge[1], at.x, at.y, at.z
            ),
            CurveEndNotModelVertex { vert } => write!(
                f,
                "vertex {vert}: model edges meet or end there but it is not on a model vertex"
            ),
            VertexUnclassified { vert } => write!(f, "vertex {vert}: not classified"),
            TetUnclassified { tet } => write!(f, "tet {tet}: no region"),
            VertexNotInClosure { vert, class, cell } => write!(
                f,
                "vertex {vert}: classified on {class}, which is not in the closure of {cell} \
                 that a cell of the vertex is classified on"
            ),
            UnknownEntity { entity } => write!(f, "{entity}: used by cells, not in the model"),
            EntityWithoutMesh { entity } => write!(f, "{entity}: no mesh entity on it"),
            SlitFaceNotRecorded { face, recorded } => write!(
                f,
                "model face {face}: its triangles say it is {}slit but the mesh records it \
                 {}as slit",
                if *recorded { "not " } else { "" },
                if *recorded { "" } else { "not " }
            ),
            SlitTriangleShared { tri } => {
                write!(
                    f,
                    "triangle {tri}: on a slit face but a face of two tets (sewn)"
                )
            }
            SlitTriangleOnRim { tri } => write!(
                f,
                "triangle {tri}: on a slit face but no vertex inside the face (all on its rim)"
            ),
            SlitChord { edge } => write!(
                f,
                "edge ({}, {}): joins two rim vertices across a slit face (no segment)",
                edge[0], edge[1]
            ),
            SlitVertexSides { vert } => write!(
                f,
                "vertex {vert}: inside a slit face with triangles on both of its sides"
            ),
            SlitTetOnOtherSide { vert, tet } => write!(
                f,
                "tet {tet}: uses vertex {vert} of a slit face but lies on the face's other \
                 side (the sides are joined)"
            ),
        }
    }
}

impl Mesh {
    /// Verify every invariant that needs no geometry; an empty list means the mesh is valid.
    ///
    /// Always: finite coordinates, tets on live distinct vertices with positive volume,
    /// adjacency in step with the tets, no orphan vertex, each face used by at most two tets
    /// from opposite sides. For a classified mesh ([`Mesh::is_classified`]) also: every open
    /// face and every face between two regions covered by a triangle, triangles and segments
    /// that are faces and edges of tets and not duplicated, segments wherever model faces meet
    /// or end, model vertices wherever model edges meet or end, every vertex and tet
    /// classified, each vertex's entity in the closure of the entity of every cell it bounds
    /// (by the model topology where the mesh has one, else by equal dimension), and with a
    /// topology, every cell's entity known and every entity meshed. On a slit face (see
    /// [`Mesh::slit_faces`]): the recorded set agrees with the triangles, each triangle is a
    /// face of one tet and has a vertex inside the face, no edge between two rim vertices
    /// crosses it without a segment, and every tet of a vertex inside it lies on that
    /// vertex's side (no tet uses copies from both sides).
    ///
    /// Cost: O(T log T) time, O(T) memory.
    pub fn check(&self) -> Vec<Violation> {
        let mut out = Vec::new();
        let faces = self.check_cells_into(&mut out);
        if let (Some(faces), true) = (faces, self.is_classified()) {
            self.check_classification(&faces, &mut out);
        }
        out
    }

    /// The invariants of [`Mesh::check`] that do not involve classification: those of the
    /// tet complex alone. This is what an unclassified mesh must pass before it is
    /// classified. Also: no two tets on the same four vertices, no two vertices at the same
    /// position (but the two copies of a vertex across a slit: on a classified mesh, inside
    /// one slit face on opposite sides; on a bare one, on the boundary of the tet complex
    /// with their open faces turned away from each other), and no vertex strictly inside a tet it does not belong to (an overlap; an
    /// overlap where no vertex is inside another tet, such as two tets crossing edge through
    /// face, is not found).
    ///
    /// Cost: O(T log T) time, O(T) memory, plus the overlap search over a uniform grid of
    /// about one vertex per cell.
    pub fn check_cells(&self) -> Vec<Violation> {
        let mut out = Vec::new();
        self.check_cells_into(&mut out);
        out
    }

    /// [`Mesh::check_cells`] into `out`; the faces, unless the tets are too broken for them.
    fn check_cells_into(&self, out: &mut Vec<Violation>) -> Option<Vec<super::Face>> {
        self.check_tets(out);
        // Face and classification checks assume tets with valid vertex references.
        if out
            .iter()
            .any(|v| matches!(v, Violation::TetDeadVertex { .. }))
        {
            return None;
        }
        let faces = self.faces();
        self.check_duplicates(out, &faces);
        for f in &faces {
            if f.uses > 2 {
                out.push(Violation::FaceOverused {
                    face: f.verts,
                    uses: f.uses,
                });
            } else if f.same_side {
                out.push(Violation::FaceSameSide { face: f.verts });
            }
        }
        if out.iter().all(|v| {
            !matches!(
                v,
                Violation::NonFiniteCoordinate { .. } | Violation::TetRepeatedVertex { .. }
            )
        }) {
            self.check_overlap(out);
        }
        Some(faces)
    }

    /// Tets on the same vertex set, and vertices at the same position (except the two
    /// copies of a vertex across a slit face).
    fn check_duplicates(&self, out: &mut Vec<Violation>, faces: &[super::Face]) {
        use rayon::prelude::*;
        // Keys are unique (a tet or vertex id in each), so the parallel sorts' order does not
        // depend on the number of threads.
        let mut tets: Vec<([VertId; 4], TetId)> = self
            .tets()
            .map(|t| {
                let mut k = self.tet(t);
                k.sort();
                (k, t)
            })
            .collect();
        tets.par_sort_unstable();
        for w in tets.windows(2) {
            if w[0].0 == w[1].0 {
                out.push(Violation::TetDuplicate {
                    tet: w[1].1,
                    other: w[0].1,
                });
            }
        }
        let mut at: Vec<([u64; 3], VertId)> = self
            .verts()
            .map(|v| (self.coord(v).to_array().map(|x| (x + 0.0).to_bits()), v))
            .collect();
        at.par_sort_unstable();
        // Parts of an assembly may touch without sharing vertices: only coincident vertices
        // used by tets of one region are copies.
        let share_region = |a: VertId, b: VertId| {
            self.vert_tets(a).iter().any(|t| {
                let r = self.tet_region(*t);
                self.vert_tets(b).iter().any(|u| self.tet_region(*u) == r)
            })
        };
        // A slit's copies: on a classified mesh both inside one slit face on opposite sides;
        // on a bare one (before classification) on the boundary of the tet complex with
        // their open faces turned away from each other.
        let copies = |a: VertId, b: VertId| match (self.vert_class(a), self.vert_class(b)) {
            (Some(_), Some(_)) => self.are_slit_copies(a, b),
            _ => self.open_copies(a, b, faces),
        };
        for w in at.windows(2) {
            if w[0].0 == w[1].0 && share_region(w[0].1, w[1].1) && !copies(w[0].1, w[1].1) {
                out.push(Violation::CoincidentVertices {
                    vert: w[1].1,
                    other: w[0].1,
                });
            }
        }
    }

    /// The sum of the outward normals of the open faces (used by one tet) at `v`, each of
    /// length twice its area, model units².
    fn open_normal(&self, v: VertId, faces: &[super::Face]) -> DVec3 {
        let mut n = DVec3::ZERO;
        for t in self.vert_tets(v) {
            let tv = self.tet(*t);
            for lf in super::TET_FACES {
                let fv = [tv[lf[0]], tv[lf[1]], tv[lf[2]]];
                if !fv.contains(&v) {
                    continue;
                }
                let key = sort3(fv).0;
                let open = faces
                    .binary_search_by(|f| f.verts.cmp(&key))
                    .is_ok_and(|i| faces[i].uses == 1);
                if open {
                    let p = fv.map(|x| self.coord(x));
                    n += (p[1] - p[0]).cross(p[2] - p[0]);
                }
            }
        }
        n
    }

    /// Whether unclassified vertices `a` and `b` (at one position) look like a slit's copies:
    /// no common tet, both on the boundary of the tet complex, their open faces turned away
    /// from each other.
    fn open_copies(&self, a: VertId, b: VertId, faces: &[super::Face]) -> bool {
        if self.has_edge(a, b) {
            return false;
        }
        let (na, nb) = (self.open_normal(a, faces), self.open_normal(b, faces));
        na != DVec3::ZERO && nb != DVec3::ZERO && na.dot(nb) < 0.0
    }

    /// Vertices strictly inside tets they do not belong to, found through a uniform grid
    /// of the vertices. A tet whose box spans more than [`MAX_CELLS_PER_TET`] cells is not
    /// searched (a far larger tet than its neighbours; the cost would be quadratic).
    fn check_overlap(&self, out: &mut Vec<Violation>) {
        use rayon::prelude::*;
        let verts: Vec<VertId> = self.verts().collect();
        if verts.len() < 5 {
            return;
        }
        let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
        for v in &verts {
            lo = lo.min(self.coord(*v));
            hi = hi.max(self.coord(*v));
        }
        let extent = (hi - lo).max(DVec3::splat(f64::MIN_POSITIVE));
        let n = verts.len() as f64;
        // About one vertex per cell; flat directions get one layer.
        let cell = (extent.x * extent.y * extent.z / n)
            .cbrt()
            .max(extent.max_element() / 1024.0);
        let dims = ((extent / cell).ceil().max(DVec3::ONE)).min(DVec3::splat(1024.0));
        let cell_of = |x: DVec3| -> [u64; 3] {
            let c = ((x - lo) / extent * dims).floor();
            [0, 1, 2].map(|k| (c[k].max(0.0) as u64).min(dims[k] as u64 - 1))
        };
        let key = |c: [u64; 3]| (c[2] * dims.y as u64 + c[1]) * dims.x as u64 + c[0];
        let mut grid: Vec<(u64, VertId)> = verts
            .iter()
            .map(|&v| (key(cell_of(self.coord(v))), v))
            .collect();
        grid.par_sort_unstable();
        let tets: Vec<TetId> = self.tets().collect();
        let found: Vec<(VertId, TetId)> = tets
            .par_iter()
            .filter_map(|&t| {
                let tv = self.tet(t);
                let region = self.tet_region(t);
                let p = tv.map(|v| self.coord(v));
                let vol = self.tet_volume(t);
                if vol.is_nan() || vol <= 0.0 {
                    return None;
                }
                let (a, b) = (
                    cell_of(p[0].min(p[1]).min(p[2]).min(p[3])),
                    cell_of(p[0].max(p[1]).max(p[2]).max(p[3])),
                );
                let span = (0..3).map(|k| b[k] - a[k] + 1).product::<u64>();
                if span > MAX_CELLS_PER_TET {
                    return None;
                }
                for z in a[2]..=b[2] {
                    for y in a[1]..=b[1] {
                        let row = key([a[0], y, z])..=key([b[0], y, z]);
                        let start = grid.partition_point(|e| e.0 < *row.start());
                        for &(k, v) in &grid[start..] {
                            if k > *row.end() {
                                break;
                            }
                            // Touching parts of an assembly (other regions) may cross
                            // where both approximate one curved face by chords. The
                            // region is looked at only for a vertex inside (rare; the
                            // test of position is the cheaper).
                            if tv.contains(&v) || !super::strictly_inside(p, vol, self.coord(v)) {
                                continue;
                            }
                            if self
                                .vert_tets(v)
                                .iter()
                                .any(|u| self.tet_region(*u) == region)
                            {
                                return Some((v, t));
                            }
                        }
                    }
                }
                None
            })
            .collect();
        out.extend(
            found
                .into_iter()
                .map(|(vert, tet)| Violation::VertexInsideTet { vert, tet }),
        );
    }

    fn check_tets(&self, out: &mut Vec<Violation>) {
        let mut used = vec![false; self.vert_capacity()];
        for v in self.verts() {
            if !self.coord(v).is_finite() {
                out.push(Violation::NonFiniteCoordinate { vert: v });
            }
        }
        // Each tet on its own, on the pool; the violations come out in tet order.
        use rayon::prelude::*;
        let tets: Vec<TetId> = self.tets().collect();
        let per_tet: Vec<Violation> = tets
            .par_iter()
            .flat_map_iter(|&t| {
                let mut found = Vec::new();
                let tv = self.tet(t);
                let mut ok = true;
                for v in tv {
                    if !self.is_vert_alive(v) {
                        found.push(Violation::TetDeadVertex { tet: t, vert: v });
                        ok = false;
                    } else if !self.vert_tets(v).contains(&t) {
                        found.push(Violation::AdjacencyMismatch { vert: v });
                    }
                }
                if ok {
                    let mut s = tv;
                    s.sort();
                    if s.windows(2).any(|w| w[0] == w[1]) {
                        found.push(Violation::TetRepeatedVertex { tet: t });
                    } else {
                        let vol = self.tet_volume(t);
                        if vol.is_nan() || vol <= 0.0 {
                            found.push(Violation::TetNotPositive {
                                tet: t,
                                volume: vol,
                            });
                        }
                    }
                }
                found
            })
            .collect();
        out.extend(per_tet);
        for t in &tets {
            for v in self.tet(*t) {
                if self.is_vert_alive(v) {
                    used[v.idx()] = true;
                }
            }
        }
        for v in self.verts() {
            if !used[v.idx()] {
                out.push(Violation::OrphanVertex { vert: v });
            }
            if self
                .vert_tets(v)
                .iter()
                .any(|&t| !self.is_tet_alive(t) || !self.tet(t).contains(&v))
                || self
                    .vert_tris(v)
                    .iter()
                    .any(|&f| !self.is_tri_alive(f) || !self.tri(f).contains(&v))
                || self
                    .vert_segs(v)
                    .iter()
                    .any(|&s| !self.is_seg_alive(s) || !self.seg(s).contains(&v))
            {
                out.push(Violation::AdjacencyMismatch { vert: v });
            }
        }
    }

    fn check_classification(&self, faces: &[super::Face], out: &mut Vec<Violation>) {
        let topo = &self.topology;
        let has_topo = !topo.is_empty();
        // Triangles: valid, a face of a tet, unique.
        let mut tri_keys: Vec<([VertId; 3], TriId)> = Vec::with_capacity(self.n_tris());
        for f in self.tris() {
            let tv = self.tri(f);
            let key = sort3(tv).0;
            if tv.iter().any(|v| !self.is_vert_alive(*v)) || key[0] == key[1] || key[1] == key[2] {
                out.push(Violation::TriangleBadVertex { tri: f });
                continue;
            }
            tri_keys.push((key, f));
        }
        tri_keys.sort();
        for w in tri_keys.windows(2) {
            if w[0].0 == w[1].0 {
                out.push(Violation::TriangleDuplicate {
                    tri: w[1].1,
                    other: w[0].1,
                });
            }
        }
        for (key, f) in &tri_keys {
            if faces.binary_search_by(|x| x.verts.cmp(key)).is_err() {
                out.push(Violation::TriangleNotAFace { tri: *f });
            }
        }
        let has_tri = |key: &[VertId; 3]| tri_keys.binary_search_by(|x| x.0.cmp(key)).is_ok();
        for f in faces {
            match f.tets {
                [Some(_), None] if !has_tri(&f.verts) => {
                    out.push(Violation::OpenFaceWithoutTriangle { face: f.verts })
                }
                [Some(a), Some(b)]
                    if self.tet_region(a) != self.tet_region(b) && !has_tri(&f.verts) =>
                {
                    out.push(Violation::InterfaceWithoutTriangle {
                        face: f.verts,
                        regions: [self.tet_region(a), self.tet_region(b)],
                    })
                }
                _ => {}
            }
        }

        // Segments: valid, an edge of a tet, unique.
        let edges = self.edges();
        let mut seg_keys: Vec<(u64, SegId)> = Vec::with_capacity(self.n_segs());
        for s in self.segs() {
            let [a, b] = self.seg(s);
            if !self.is_vert_alive(a) || !self.is_vert_alive(b) || a == b {
                out.push(Violation::SegmentBadVertex { seg: s });
                continue;
            }
            seg_keys.push((edge_key(a, b), s));
        }
        seg_keys.sort();
        for w in seg_keys.windows(2) {
            if w[0].0 == w[1].0 {
                out.push(Violation::SegmentDuplicate {
                    seg: w[1].1,
                    other: w[0].1,
                });
            }
        }
        for (k, s) in &seg_keys {
            let [a, b] = [VertId((k >> 32) as u32), VertId(*k as u32)];
            if edges.binary_search(&[a, b]).is_err() {
                out.push(Violation::SegmentNotAnEdge { seg: *s });
            }
        }

        // Where model faces meet or end there must be a segment.
        let mut tri_edges: Vec<(u64, i32)> = Vec::with_capacity(3 * tri_keys.len());
        for (key, f) in &tri_keys {
            let tag = self.tri_face(*f);
            for (a, b) in [(0, 1), (0, 2), (1, 2)] {
                tri_edges.push((edge_key(key[a], key[b]), tag));
            }
        }
        tri_edges.sort_unstable();
        let has_seg = |k: u64| seg_keys.binary_search_by(|x| x.0.cmp(&k)).is_ok();
        for group in tri_edges.chunk_by(|a, b| a.0 == b.0) {
            let distinct = group.chunk_by(|a, b| a.1 == b.1).count();
            let ends = group.chunk_by(|a, b| a.1 == b.1).any(|g| g.len() == 1);
            if (distinct > 1 || ends) && !has_seg(group[0].0) {
                let k = group[0].0;
                let edge = [VertId((k >> 32) as u32), VertId(k as u32)];
                let [p, q] = edge.map(|v| self.coord(v));
                out.push(Violation::CurveEdgeWithoutSegment {
                    edge,
                    faces: group.chunk_by(|a, b| a.1 == b.1).map(|g| g[0].1).collect(),
                    length: p.distance(q),
                    at: 0.5 * (p + q),
                });
            }
        }
        // Where model edges meet or end there must be a model vertex.
        let mut seg_ends: Vec<(VertId, i32)> = Vec::with_capacity(2 * seg_keys.len());
        for (_, s) in &seg_keys {
            for v in self.seg(*s) {
                seg_ends.push((v, self.seg_edge(*s)));
            }
        }
        seg_ends.sort_unstable();
        for group in seg_ends.chunk_by(|a, b| a.0 == b.0) {
            let distinct = group.chunk_by(|a, b| a.1 == b.1).count();
            let ends = group.chunk_by(|a, b| a.1 == b.1).any(|g| g.len() == 1);
            let v = group[0].0;
            if (distinct > 1 || ends) && self.vert_class(v).is_none_or(|c| c.dim != 0) {
                out.push(Violation::CurveEndNotModelVertex { vert: v });
            }
        }

        // Every vertex and tet classified; each vertex in the closure of its cells.
        let closure_ok = |class: GeomEntity, cell: GeomEntity| {
            if has_topo {
                topo.is_in_closure_of(class, cell)
            } else {
                class.dim < cell.dim || class == cell
            }
        };
        let mut flagged: HashSet<(VertId, GeomEntity)> = HashSet::new();
        let mut check_vert = |v: VertId, cell: GeomEntity, out: &mut Vec<Violation>| {
            if let Some(class) = self.vert_class(v) {
                if !closure_ok(class, cell) && flagged.insert((v, cell)) {
                    out.push(Violation::VertexNotInClosure {
                        vert: v,
                        class,
                        cell,
                    });
                }
            }
        };
        for v in self.verts() {
            if self.vert_class(v).is_none() {
                out.push(Violation::VertexUnclassified { vert: v });
            }
        }
        for t in self.tets() {
            let r = self.tet_region(t);
            if r == 0 {
                out.push(Violation::TetUnclassified { tet: t });
                continue;
            }
            for v in self.tet(t) {
                check_vert(v, GeomEntity::region(r), out);
            }
        }
        for (_, f) in &tri_keys {
            for v in self.tri(*f) {
                check_vert(v, GeomEntity::face(self.tri_face(*f)), out);
            }
        }
        for (_, s) in &seg_keys {
            for v in self.seg(*s) {
                check_vert(v, GeomEntity::edge(self.seg_edge(*s)), out);
            }
        }

        self.check_slits(faces, &tri_keys, &has_seg, out);

        if has_topo {
            let mut used: HashSet<GeomEntity> = HashSet::new();
            used.extend(self.tets().map(|t| GeomEntity::region(self.tet_region(t))));
            used.extend(self.tris().map(|f| GeomEntity::face(self.tri_face(f))));
            used.extend(self.segs().map(|s| GeomEntity::edge(self.seg_edge(s))));
            used.extend(self.verts().filter_map(|v| self.vert_class(v)));
            let mut unknown: Vec<_> = used.iter().filter(|e| topo.get(**e).is_none()).collect();
            unknown.sort();
            for e in unknown {
                if e.tag != 0 {
                    out.push(Violation::UnknownEntity { entity: *e });
                }
            }
            for r in topo.all() {
                if !used.contains(&r.entity) && !r.degenerate {
                    out.push(Violation::EntityWithoutMesh { entity: r.entity });
                }
            }
        }
    }
}

impl Mesh {
    /// The invariants of slit faces (see the `slit` module): the recorded set agrees with
    /// the triangles; each triangle on a slit face is a face of one tet, has a vertex inside
    /// the face, and its edges between rim vertices are segments; each vertex inside a slit
    /// face has its triangles on one side and every tet of it on that side.
    fn check_slits(
        &self,
        faces: &[super::Face],
        tri_keys: &[([VertId; 3], TriId)],
        has_seg: &dyn Fn(u64) -> bool,
        out: &mut Vec<Violation>,
    ) {
        let embedded = self.embedded_faces();
        if embedded.is_empty() && self.slit_faces().is_empty() {
            return;
        }
        let uses = |key: &[VertId; 3]| {
            faces
                .binary_search_by(|f| f.verts.cmp(key))
                .map_or(0, |i| faces[i].uses)
        };
        let mut derived: Vec<i32> = tri_keys
            .iter()
            .filter(|(key, f)| embedded.binary_search(&self.tri_face(*f)).is_ok() && uses(key) == 1)
            .map(|(_, f)| self.tri_face(*f))
            .collect();
        derived.sort_unstable();
        derived.dedup();
        for tag in &derived {
            if !self.is_slit_face(*tag) {
                out.push(Violation::SlitFaceNotRecorded {
                    face: *tag,
                    recorded: false,
                });
            }
        }
        for tag in self.slit_faces() {
            if derived.binary_search(tag).is_err() {
                out.push(Violation::SlitFaceNotRecorded {
                    face: *tag,
                    recorded: true,
                });
            }
        }
        let mut chords: Vec<u64> = Vec::new();
        for (key, f) in tri_keys {
            let tag = self.tri_face(*f);
            if !self.is_slit_face(tag) {
                continue;
            }
            if uses(key) > 1 {
                out.push(Violation::SlitTriangleShared { tri: *f });
            }
            let inside = |v: VertId| self.vert_class(v) == Some(GeomEntity::face(tag));
            if !key.iter().any(|v| inside(*v)) {
                out.push(Violation::SlitTriangleOnRim { tri: *f });
            }
            for (a, b) in [(0, 1), (0, 2), (1, 2)] {
                let (x, y) = (key[a], key[b]);
                if !inside(x) && !inside(y) && !has_seg(edge_key(x, y)) {
                    chords.push(edge_key(x, y));
                }
            }
        }
        chords.sort_unstable();
        chords.dedup();
        out.extend(chords.into_iter().map(|k| Violation::SlitChord {
            edge: [VertId((k >> 32) as u32), VertId(k as u32)],
        }));
        for v in self.verts() {
            let Some(face) = self.slit_face_of(v) else {
                continue;
            };
            let Some(away) = self.slit_away_normal(v) else {
                out.push(Violation::SlitVertexSides { vert: v });
                continue;
            };
            let turned = self.vert_tris(v).iter().any(|f| {
                self.tri_face(*f) == face
                    && self
                        .tri_tets(*f)
                        .first()
                        .is_some_and(|t| self.tri_normal_away_from(*f, *t).dot(away) <= 0.0)
            });
            if turned {
                out.push(Violation::SlitVertexSides { vert: v });
                continue;
            }
            let x = self.coord(v);
            if let Some(t) = self
                .vert_tets(v)
                .iter()
                .find(|t| !Mesh::on_side_of(x, away, self.tet_points(**t)))
            {
                out.push(Violation::SlitTetOnOtherSide { vert: v, tet: *t });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures;
    use super::*;

    #[test]
    fn fixtures_are_valid() {
        for (name, m) in [
            ("one_tet", fixtures::one_tet()),
            ("two_tets", fixtures::two_tets()),
            ("kuhn_cube", fixtures::kuhn_cube()),
            ("kuhn_grid(3)", fixtures::kuhn_grid(3)),
        ] {
            let v = m.check();
            assert!(v.is_empty(), "{name}: {v:?}");
        }
    }

    #[test]
    fn flipped_tet_is_reported() {
        let mut m = fixtures::kuhn_cube();
        let t = TetId(2);
        let mut tv = m.tet(t);
        tv.swap(0, 1);
        m.remove_tet(t);
        let t2 = m.add_tet(tv, 1);
        let v = m.check();
        assert!(
            v.iter()
                .any(|x| matches!(x, Violation::TetNotPositive { tet, .. } if *tet == t2)),
            "{v:?}"
        );
    }

    #[test]
    fn missing_boundary_triangle_is_reported() {
        let mut m = fixtures::kuhn_cube();
        let f = m.tris().next().unwrap();
        m.remove_tri(f);
        let v = m.check();
        assert!(v
            .iter()
            .any(|x| matches!(x, Violation::OpenFaceWithoutTriangle { .. })));
    }

    #[test]
    fn missing_interface_triangle_is_reported() {
        let mut m = fixtures::two_tets();
        let f = m
            .tris()
            .find(|f| sort3(m.tri(*f)).0 == [VertId(1), VertId(2), VertId(3)])
            .unwrap();
        m.remove_tri(f);
        let v = m.check();
        assert!(
            v.iter()
                .any(|x| matches!(x, Violation::InterfaceWithoutTriangle { .. })),
            "{v:?}"
        );
    }

    #[test]
    fn overlapping_tets_are_reported() {
        let mut m = fixtures::one_tet();
        m.add_tet([VertId(0), VertId(1), VertId(2), VertId(3)], 1);
        let v = m.check();
        assert!(v.iter().any(|x| matches!(x, Violation::FaceOverused { .. })
            || matches!(x, Violation::FaceSameSide { .. })));
    }

    #[test]
    fn vertex_off_its_closure_is_reported() {
        let mut m = fixtures::kuhn_grid(2);
        let v = m
            .verts()
            .find(|v| m.vert_class(*v).is_some_and(|c| c.dim == 2))
            .unwrap();
        // A face vertex reclassified into the region lies on triangles it no longer may bound.
        m.set_vert_class(v, Some(GeomEntity::region(1)), super::super::NO_PARAMS);
        let found = m.check();
        assert!(found
            .iter()
            .any(|x| matches!(x, Violation::VertexNotInClosure { vert, .. } if *vert == v)));
    }

    #[test]
    fn missing_segment_and_unmeshed_entity_are_reported() {
        let mut m = fixtures::kuhn_cube();
        let s = m.segs().next().unwrap();
        let tag = m.seg_edge(s);
        m.remove_seg(s);
        let v = m.check();
        assert!(v
            .iter()
            .any(|x| matches!(x, Violation::CurveEdgeWithoutSegment { .. })));
        assert!(v.iter().any(
            |x| matches!(x, Violation::EntityWithoutMesh { entity } if *entity == GeomEntity::edge(tag))
        ));
    }
}
