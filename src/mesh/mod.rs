//! The tetrahedral mesh: arrays of vertices, tetrahedra, boundary triangles and model-edge
//! segments with typed ids, vertex-to-tet adjacency and classification on model entities.
//!
//! Data design (DESIGN section 3): coordinates are physical, in model units. Tetrahedra are
//! stored positively oriented (`det(v1-v0, v2-v0, v3-v0) > 0`); [`Mesh::check`] reports any
//! that is not. Triangles classified on model faces and segments classified on model edges are
//! cells of their own; interior edges and faces are classified implicitly on the region of
//! their tets. A vertex carries its lowest-dimension model entity and its parameters there.
//! An embedded model face is held either by interface triangles (a face of two tets each) or,
//! split along it (seed §4.3), as a *slit*: vertices inside it duplicated, one triangle per
//! side (see [`Mesh::slit_faces`]).
//!
//! Removed entities leave a dead slot on a free list that a later addition reuses, so ids are
//! stable until [`Mesh::compact`], which renumbers densely and returns the old-to-new maps.

mod check;
mod compact;
mod entities;
pub mod fixtures;
pub mod id_map;
mod ids;
mod journal;
mod physical;
pub mod reorder;
mod slit;
mod topology;

pub use cadapt_geometry::GeomEntity;
pub use check::Violation;
pub use compact::Compaction;
pub use entities::{EntityRecord, ModelTopology};
pub use id_map::IdMap;
pub use ids::{SegId, TetId, TriId, VertId};
pub use journal::Journal;
pub(crate) use journal::NestedLog;
pub use physical::{PhysicalGroup, PhysicalGroups};
pub use topology::{Face, TET_EDGES, TET_FACES};

use glam::DVec3;

/// Marks a dead cell slot: the first vertex of a removed tet, triangle or segment.
const DEAD: VertId = VertId(u32::MAX);

/// Parameters of a vertex on its model entity: `[t, unused]` on an edge, `[u, v]` on a face.
/// `NO_PARAMS` (NaN) where the vertex has none (interior vertices, or not yet computed).
pub use cadapt_geometry::Params;

/// The parameters of a vertex that has none.
pub const NO_PARAMS: Params = [f64::NAN, f64::NAN];

/// A tetrahedral mesh with classification. See the module documentation for its invariants.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    coords: Vec<DVec3>,
    vert_class: Vec<Option<GeomEntity>>,
    vert_params: Vec<Params>,
    vert_alive: Vec<bool>,
    vert_tets: Vec<Vec<TetId>>,
    vert_tris: Vec<Vec<TriId>>,
    vert_segs: Vec<Vec<SegId>>,
    vert_birth: Vec<u64>,
    /// Per vertex, the clock when a tet holding it was last added or removed (its birth when
    /// none was yet): see [`Mesh::star_stamp`].
    vert_stamp: Vec<u64>,
    free_verts: Vec<VertId>,
    n_verts: usize,

    tet_verts: Vec<[VertId; 4]>,
    tet_region: Vec<i32>,
    tet_birth: Vec<u64>,
    free_tets: Vec<TetId>,
    n_tets: usize,

    tri_verts: Vec<[VertId; 3]>,
    tri_face: Vec<i32>,
    free_tris: Vec<TriId>,
    n_tris: usize,

    seg_verts: Vec<[VertId; 2]>,
    seg_edge: Vec<i32>,
    free_segs: Vec<SegId>,
    n_segs: usize,

    /// Live triangles per model face tag, and live segments per model edge tag: so that "a
    /// model entity keeps a cell" is O(1) instead of a scan of every cell.
    face_tris: TagCounts,
    edge_segs: TagCounts,

    /// Tags of the slit embedded faces, sorted (see the `slit` module): kept so that
    /// cavities can refuse to join a slit's sides without scanning the triangles.
    slit_faces: Vec<i32>,

    /// Monotone counter stamped on every vertex and tet at creation (see [`VertHandle`]) and
    /// advanced by every tet removal (see [`Mesh::star_stamp`]).
    clock: u64,

    /// The model topology the mesh is classified on, as read from a mesh file's `$Entities`
    /// or built from a geometric model; empty for an unclassified mesh.
    pub topology: ModelTopology,

    /// Physical groups over the model entities (boundary conditions, materials), as read
    /// from the mesh file. Kept by adaptation; carried onto the new entities by
    /// classification; left alone by [`Mesh::clear_classification`].
    pub physical: PhysicalGroups,

    /// Model entities whose cells adaptation keeps as they are (sorted, deduplicated):
    /// see [`Mesh::set_required`].
    required: Vec<GeomEntity>,

    /// The open undo log of primitive changes, if any (see [`Mesh::open_journal`]): the
    /// changes of every open journal, outermost first.
    journal: journal::NestedLog<journal::Change>,
}

/// A vertex id pinned to one life of its slot: after the vertex is removed and the free list
/// gives the slot to a new vertex, [`Mesh::resolve_vert`] returns None for the old handle.
/// Dynamic lists (coarsening, shape correction) hold handles, never bare ids.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct VertHandle {
    /// The slot.
    pub id: VertId,
    /// The mesh clock when the vertex was created.
    pub birth: u64,
}

/// A tet id pinned to one life of its slot (as [`VertHandle`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TetHandle {
    /// The slot.
    pub id: TetId,
    /// The mesh clock when the tet was created.
    pub birth: u64,
}

/// Live cells per model entity tag (tags are small positive integers; others go to a map).
#[derive(Clone, Debug, Default)]
struct TagCounts {
    dense: Vec<usize>,
    other: std::collections::BTreeMap<i32, usize>,
}

impl TagCounts {
    fn slot(&mut self, tag: i32) -> &mut usize {
        match usize::try_from(tag) {
            Ok(i) if i < 1 << 20 => {
                if i >= self.dense.len() {
                    self.dense.resize(i + 1, 0);
                }
                &mut self.dense[i]
            }
            _ => self.other.entry(tag).or_insert(0),
        }
    }
    fn add(&mut self, tag: i32) {
        *self.slot(tag) += 1;
    }
    fn remove(&mut self, tag: i32) {
        let c = self.slot(tag);
        *c = c.saturating_sub(1);
    }
    fn get(&self, tag: i32) -> usize {
        match usize::try_from(tag) {
            Ok(i) if i < 1 << 20 => self.dense.get(i).copied().unwrap_or(0),
            _ => self.other.get(&tag).copied().unwrap_or(0),
        }
    }
}

/// Reuse a free slot or push a new one; returns the index.
fn take_slot<I: Copy>(free: &mut Vec<I>, len: usize, idx: impl Fn(I) -> usize) -> usize {
    free.pop().map(idx).unwrap_or(len)
}

/// Remove cell `x` from the adjacency list of each of its vertices `verts` (`lists` is
/// indexed by vertex), by `swap_remove`; returns where it stood in each list (`u32::MAX`
/// where it was missing), which a journal needs to put it back in place.
fn detach<I: Copy + PartialEq, const N: usize>(
    lists: &mut [Vec<I>],
    verts: [VertId; N],
    x: I,
) -> [u32; N] {
    verts.map(|v| {
        let list = &mut lists[v.idx()];
        match list.iter().position(|&y| y == x) {
            Some(p) => {
                list.swap_remove(p);
                p as u32
            }
            None => u32::MAX,
        }
    })
}

fn put<T>(v: &mut Vec<T>, i: usize, x: T) {
    if i == v.len() {
        v.push(x);
    } else {
        v[i] = x;
    }
}

impl Mesh {
    /// An empty mesh.
    pub fn new() -> Self {
        Self::default()
    }

    /// Reserve room for `verts` vertices and `tets` tetrahedra (a hint; amortized otherwise).
    pub fn reserve(&mut self, verts: usize, tets: usize) {
        self.coords.reserve(verts);
        self.vert_class.reserve(verts);
        self.vert_params.reserve(verts);
        self.vert_alive.reserve(verts);
        self.vert_tets.reserve(verts);
        self.vert_birth.reserve(verts);
        self.vert_stamp.reserve(verts);
        self.tet_birth.reserve(tets);
        self.vert_tris.reserve(verts);
        self.vert_segs.reserve(verts);
        self.tet_verts.reserve(tets);
        self.tet_region.reserve(tets);
    }

    // ----- vertices -----

    /// Add a vertex at physical position `x`, classified on `class` (None: not classified yet)
    /// with parameters `params` there. O(1).
    pub fn add_vertex(&mut self, x: DVec3, class: Option<GeomEntity>, params: Params) -> VertId {
        let i = take_slot(&mut self.free_verts, self.coords.len(), VertId::idx);
        self.record(|m| {
            let fresh = i == m.coords.len();
            let old = if fresh {
                (DVec3::ZERO, NO_PARAMS, 0, 0)
            } else {
                (
                    m.coords[i],
                    m.vert_params[i],
                    m.vert_birth[i],
                    m.vert_stamp[i],
                )
            };
            journal::Change::VertAdded {
                i: i as u32,
                fresh,
                old,
            }
        });
        put(&mut self.coords, i, x);
        put(&mut self.vert_class, i, class);
        put(&mut self.vert_params, i, params);
        put(&mut self.vert_alive, i, true);
        put(&mut self.vert_tets, i, Vec::new());
        put(&mut self.vert_tris, i, Vec::new());
        put(&mut self.vert_segs, i, Vec::new());
        self.clock += 1;
        put(&mut self.vert_birth, i, self.clock);
        put(&mut self.vert_stamp, i, self.clock);
        self.n_verts += 1;
        VertId::from_idx(i)
    }

    /// The handle of live vertex `v`.
    #[inline]
    pub fn vert_handle(&self, v: VertId) -> VertHandle {
        VertHandle {
            id: v,
            birth: self.vert_birth[v.idx()],
        }
    }
    /// The vertex `h` names, if that life of the slot is still alive.
    #[inline]
    pub fn resolve_vert(&self, h: VertHandle) -> Option<VertId> {
        (self.is_vert_alive(h.id) && self.vert_birth[h.id.idx()] == h.birth).then_some(h.id)
    }
    /// The clock stamp of `v`'s creation: vertices created after a reading of
    /// [`Mesh::clock`] have a larger stamp.
    #[inline]
    pub fn vert_birth(&self, v: VertId) -> u64 {
        self.vert_birth[v.idx()]
    }
    /// The mesh clock: the stamp of the last vertex or tet created or tet removed.
    pub fn clock(&self) -> u64 {
        self.clock
    }
    /// The clock when `v`'s star (the tets holding it) last changed: a tet holding it was
    /// added or removed, or it was created. A moved vertex's star is rebuilt (a cavity
    /// removes and adds its tets), and a vertex's metric changes only with its position, so
    /// anything computed from `v`'s star alone (positions, metrics, cells) at a reading `c`
    /// of [`Mesh::clock`] still holds while `star_stamp(v) <= c`. O(1).
    #[inline]
    pub fn star_stamp(&self, v: VertId) -> u64 {
        self.vert_stamp[v.idx()]
    }
    /// Vertices sharing an edge with `v`, sorted by id. O(local): the tets around `v`.
    pub fn vert_neighbours(&self, v: VertId) -> Vec<VertId> {
        // Room for every tet's three others at once: collected from a filter, the list grew
        // by doubling, five or six times for a star of 20-30 tets.
        let star = self.vert_tets(v);
        let mut out: Vec<VertId> = Vec::with_capacity(3 * star.len());
        out.extend(star.iter().flat_map(|t| self.tet(*t)).filter(|w| *w != v));
        out.sort_unstable();
        out.dedup();
        out
    }
    /// The tets around edge `ab` in cyclic order, with the ring vertex each consecutive pair
    /// shares: for ring position `i`, tet `tets[i]` has vertices `a, b, ring[i], ring[i+1]`.
    /// Closed rings (interior edges) have as many ring vertices as tets; open ones (edges on
    /// the boundary of the tet complex) have one more and start at a boundary face. None if
    /// `ab` is not an edge or its tets do not form one fan (a non-manifold edge).
    /// O(k²) for k tets around the edge.
    pub fn edge_ring(&self, a: VertId, b: VertId) -> Option<EdgeRing> {
        let tets = self.edge_tets(a, b);
        if tets.is_empty() {
            return None;
        }
        // The two other vertices of each tet, ordered so that (a, b, c, d) is positive. (Every
        // list is sized at once: this runs for every swap judged.)
        let k = tets.len();
        let mut others: Vec<[VertId; 2]> = Vec::with_capacity(k);
        for t in &tets {
            let tv = self.tet(*t);
            let mut rest = tv.iter().copied().filter(|x| *x != a && *x != b);
            let (c, d) = (rest.next()?, rest.next()?);
            others.push(if parity_of(tv, [a, b, c, d]) {
                [c, d]
            } else {
                [d, c]
            });
        }
        // Start at a tet whose first ring vertex ends no other tet (an open fan's start).
        let start = (0..k)
            .find(|&i| !others.iter().any(|o| o[1] == others[i][0]))
            .unwrap_or(0);
        let mut used = vec![false; k];
        used[start] = true;
        let mut in_order = Vec::with_capacity(k);
        in_order.push(tets[start]);
        let mut ring = Vec::with_capacity(k + 1);
        ring.extend(others[start]);
        while in_order.len() < k {
            let last = *ring.last()?;
            let next = (0..k).find(|&j| !used[j] && others[j][0] == last)?;
            used[next] = true;
            in_order.push(tets[next]);
            ring.push(others[next][1]);
        }
        let closed = ring.first() == ring.last();
        if closed {
            ring.pop();
        }
        Some(EdgeRing {
            tets: in_order,
            ring,
            closed,
        })
    }

    /// Remove vertex `v`. Requires that no tet, triangle or segment uses it (cells are the
    /// caller's to remove first); returns false and does nothing otherwise or if `v` is dead.
    pub fn remove_vertex(&mut self, v: VertId) -> bool {
        if !self.is_vert_alive(v)
            || !self.vert_tets[v.idx()].is_empty()
            || !self.vert_tris[v.idx()].is_empty()
            || !self.vert_segs[v.idx()].is_empty()
        {
            return false;
        }
        self.record(|m| journal::Change::VertRemoved {
            i: v.0,
            class: m.vert_class[v.idx()],
        });
        self.vert_alive[v.idx()] = false;
        self.vert_class[v.idx()] = None;
        self.free_verts.push(v);
        self.n_verts -= 1;
        true
    }

    /// Number of live vertices.
    pub fn n_verts(&self) -> usize {
        self.n_verts
    }
    /// One past the largest vertex index ever used (live or dead); arrays indexed by vertex
    /// id must have this length.
    pub fn vert_capacity(&self) -> usize {
        self.coords.len()
    }
    /// Whether `v` is a live vertex of this mesh.
    pub fn is_vert_alive(&self, v: VertId) -> bool {
        self.vert_alive.get(v.idx()).copied().unwrap_or(false)
    }
    /// Live vertex ids in increasing order.
    pub fn verts(&self) -> impl Iterator<Item = VertId> + '_ {
        (0..self.coords.len())
            .filter(|&i| self.vert_alive[i])
            .map(VertId::from_idx)
    }
    /// Physical position of `v`.
    #[inline]
    pub fn coord(&self, v: VertId) -> DVec3 {
        self.coords[v.idx()]
    }
    /// All positions, indexed by vertex id (dead slots included).
    pub fn coords(&self) -> &[DVec3] {
        &self.coords
    }
    /// Move `v` to `x`. Does not check validity; evaluate the move first.
    pub fn set_coord(&mut self, v: VertId, x: DVec3) {
        self.record(|m| journal::Change::Moved {
            i: v.0,
            old: m.coords[v.idx()],
        });
        self.coords[v.idx()] = x;
    }
    /// Model entity `v` is classified on, or None if not classified yet.
    #[inline]
    pub fn vert_class(&self, v: VertId) -> Option<GeomEntity> {
        self.vert_class[v.idx()]
    }
    /// Parameters of `v` on its model entity ([`NO_PARAMS`] if none).
    #[inline]
    pub fn vert_params(&self, v: VertId) -> Params {
        self.vert_params[v.idx()]
    }
    /// Set the classification and parameters of `v`.
    pub fn set_vert_class(&mut self, v: VertId, class: Option<GeomEntity>, params: Params) {
        self.record(|m| journal::Change::Reclassified {
            i: v.0,
            class: m.vert_class[v.idx()],
            params: m.vert_params[v.idx()],
        });
        self.vert_class[v.idx()] = class;
        self.vert_params[v.idx()] = params;
    }
    /// Tets that use `v`, in no particular order.
    #[inline]
    pub fn vert_tets(&self, v: VertId) -> &[TetId] {
        &self.vert_tets[v.idx()]
    }
    /// Triangles that use `v`, in no particular order.
    #[inline]
    pub fn vert_tris(&self, v: VertId) -> &[TriId] {
        &self.vert_tris[v.idx()]
    }
    /// Segments that use `v`, in no particular order.
    #[inline]
    pub fn vert_segs(&self, v: VertId) -> &[SegId] {
        &self.vert_segs[v.idx()]
    }
    /// Tets that use both `a` and `b` (the tets around edge `ab`). O(adjacency of `a`).
    pub fn edge_tets(&self, a: VertId, b: VertId) -> Vec<TetId> {
        // Room for a usual ring at once (a filter's collect starts at 4 and doubles).
        let mut out = Vec::with_capacity(8);
        out.extend(self.edge_tets_iter(a, b));
        out
    }
    /// [`Mesh::edge_tets`] without collecting them, in the same order (`a`'s adjacency).
    #[inline]
    pub fn edge_tets_iter(&self, a: VertId, b: VertId) -> impl Iterator<Item = TetId> + '_ {
        self.vert_tets(a)
            .iter()
            .copied()
            .filter(move |t| self.tet(*t).contains(&b))
    }
    /// Whether some tet uses both `a` and `b` (`ab` is an edge of the mesh), without
    /// collecting them. O(adjacency of `a`).
    #[inline]
    pub fn has_edge(&self, a: VertId, b: VertId) -> bool {
        self.edge_tets_iter(a, b).next().is_some()
    }
    /// Whether some triangle uses both `a` and `b` (`ab` lies on a model face or edge).
    #[inline]
    pub fn has_edge_tri(&self, a: VertId, b: VertId) -> bool {
        self.vert_tris(a).iter().any(|f| self.tri(*f).contains(&b))
    }
    /// Whether a segment joins `a` and `b` (`ab` lies on a model edge).
    #[inline]
    pub fn has_edge_seg(&self, a: VertId, b: VertId) -> bool {
        self.vert_segs(a).iter().any(|s| self.seg(*s).contains(&b))
    }
    /// Triangles that use both `a` and `b`.
    pub fn edge_tris(&self, a: VertId, b: VertId) -> Vec<TriId> {
        self.vert_tris(a)
            .iter()
            .copied()
            .filter(|f| self.tri(*f).contains(&b))
            .collect()
    }
    /// Segments on `a` and `b` (at most one in a valid mesh).
    pub fn edge_segs(&self, a: VertId, b: VertId) -> Vec<SegId> {
        self.vert_segs(a)
            .iter()
            .copied()
            .filter(|s| self.seg(*s).contains(&b))
            .collect()
    }

    // ----- tetrahedra -----

    /// Add a tet over `verts` in region `region` (model region tag; 0: not classified yet).
    /// The tet must be positively oriented; that is checked by [`Mesh::check`], not here.
    /// O(1) amortized.
    pub fn add_tet(&mut self, verts: [VertId; 4], region: i32) -> TetId {
        let i = take_slot(&mut self.free_tets, self.tet_verts.len(), TetId::idx);
        self.record(|m| {
            let fresh = i == m.tet_verts.len();
            journal::Change::TetAdded {
                i: i as u32,
                fresh,
                region: if fresh { 0 } else { m.tet_region[i] },
                birth: if fresh { 0 } else { m.tet_birth[i] },
                stamps: m.stamps(verts),
            }
        });
        put(&mut self.tet_verts, i, verts);
        put(&mut self.tet_region, i, region);
        self.clock += 1;
        put(&mut self.tet_birth, i, self.clock);
        let t = TetId::from_idx(i);
        for v in verts {
            self.vert_tets[v.idx()].push(t);
            self.vert_stamp[v.idx()] = self.clock;
        }
        self.n_tets += 1;
        t
    }

    /// Mark the model entities whose mesh every modification keeps as it is (`adapt
    /// --required`, MMG3D's required entities): the tets of a required region, the triangles
    /// of a required face and the segments of a required edge are never removed, and no
    /// vertex on them moves or goes ([`crate::cavity::Cavity::keeps_required`]); an edge
    /// touching one is never split ([`Mesh::edge_touches_required`]). Entity tags are the
    /// mesh's classification's: set them after classifying.
    pub fn set_required(&mut self, entities: &[GeomEntity]) {
        let mut r = entities.to_vec();
        r.sort_unstable();
        r.dedup();
        self.required = r;
    }

    /// The required model entities, sorted ([`Mesh::set_required`]).
    pub fn required(&self) -> &[GeomEntity] {
        &self.required
    }

    /// Whether model entity `e` is required. O(log required).
    pub fn is_required(&self, e: GeomEntity) -> bool {
        !self.required.is_empty() && self.required.binary_search(&e).is_ok()
    }

    /// Whether a split of edge `ab` would change the mesh of a required entity: a tet
    /// around it in a required region, a triangle on it in a required face, a segment on it
    /// in a required edge, or an end classified on a required entity. O(local); false at
    /// once without required entities.
    pub fn edge_touches_required(&self, a: VertId, b: VertId) -> bool {
        if self.required.is_empty() {
            return false;
        }
        [a, b]
            .iter()
            .any(|v| self.vert_class(*v).is_some_and(|c| self.is_required(c)))
            || self
                .edge_tets(a, b)
                .iter()
                .any(|t| self.is_required(GeomEntity::region(self.tet_region(*t))))
            || self
                .edge_tris(a, b)
                .iter()
                .any(|f| self.is_required(GeomEntity::face(self.tri_face(*f))))
            || self
                .edge_segs(a, b)
                .iter()
                .any(|g| self.is_required(GeomEntity::edge(self.seg_edge(*g))))
    }

    /// Make live tet `t` anew in its own slot, over the same vertices: a new birth (so its old
    /// handle no longer resolves) and a changed star for each of its vertices, as removing
    /// and adding it back would, without the adjacency updates. For a cavity that moves
    /// vertices. O(1).
    pub fn renew_tet(&mut self, t: TetId) {
        self.record(|m| journal::Change::TetRenewed {
            i: t.0,
            birth: m.tet_birth[t.idx()],
            stamps: m.stamps(m.tet_verts[t.idx()]),
        });
        self.clock += 1;
        self.tet_birth[t.idx()] = self.clock;
        for v in self.tet_verts[t.idx()] {
            self.vert_stamp[v.idx()] = self.clock;
        }
    }

    /// Remove tet `t`; its slot goes to the free list. O(adjacency of its vertices).
    /// Returns false if `t` is already dead.
    pub fn remove_tet(&mut self, t: TetId) -> bool {
        if !self.is_tet_alive(t) {
            return false;
        }
        self.clock += 1;
        let verts = self.tet_verts[t.idx()];
        let stamps = self.stamps(verts);
        let positions = detach(&mut self.vert_tets, verts, t);
        for v in verts {
            self.vert_stamp[v.idx()] = self.clock;
        }
        self.record(|_| journal::Change::TetRemoved {
            i: t.0,
            verts,
            positions,
            stamps,
        });
        self.tet_verts[t.idx()] = [DEAD; 4];
        self.free_tets.push(t);
        self.n_tets -= 1;
        true
    }

    /// Number of live tets.
    pub fn n_tets(&self) -> usize {
        self.n_tets
    }
    /// One past the largest tet index ever used.
    pub fn tet_capacity(&self) -> usize {
        self.tet_verts.len()
    }
    /// Whether `t` is a live tet.
    pub fn is_tet_alive(&self, t: TetId) -> bool {
        self.tet_verts.get(t.idx()).is_some_and(|v| v[0] != DEAD)
    }
    /// Live tet ids in increasing order.
    pub fn tets(&self) -> impl Iterator<Item = TetId> + '_ {
        (0..self.tet_verts.len())
            .filter(|&i| self.tet_verts[i][0] != DEAD)
            .map(TetId::from_idx)
    }
    /// Vertices of `t`.
    #[inline]
    pub fn tet(&self, t: TetId) -> [VertId; 4] {
        self.tet_verts[t.idx()]
    }
    /// Raw tet array indexed by tet id; dead slots have `u32::MAX` as their first vertex.
    pub fn tet_slots(&self) -> &[[VertId; 4]] {
        &self.tet_verts
    }
    /// The handle of live tet `t`.
    #[inline]
    pub fn tet_handle(&self, t: TetId) -> TetHandle {
        TetHandle {
            id: t,
            birth: self.tet_birth[t.idx()],
        }
    }
    /// The tet `h` names, if that life of the slot is still alive.
    #[inline]
    pub fn resolve_tet(&self, h: TetHandle) -> Option<TetId> {
        (self.is_tet_alive(h.id) && self.tet_birth[h.id.idx()] == h.birth).then_some(h.id)
    }
    /// Region tag of `t` (0: not classified yet).
    #[inline]
    pub fn tet_region(&self, t: TetId) -> i32 {
        self.tet_region[t.idx()]
    }
    /// Set the region tag of `t`.
    pub fn set_tet_region(&mut self, t: TetId, region: i32) {
        self.tet_region[t.idx()] = region;
    }
    /// Physical positions of the vertices of `t`.
    #[inline]
    pub fn tet_points(&self, t: TetId) -> [DVec3; 4] {
        self.tet_verts[t.idx()].map(|v| self.coords[v.idx()])
    }
    /// Signed physical volume of `t` (positive for a correctly oriented tet), model units³.
    pub fn tet_volume(&self, t: TetId) -> f64 {
        signed_volume(self.tet_points(t))
    }

    // ----- boundary triangles -----

    /// Add a triangle classified on model face `face` (tag). O(1) amortized.
    pub fn add_tri(&mut self, verts: [VertId; 3], face: i32) -> TriId {
        let i = take_slot(&mut self.free_tris, self.tri_verts.len(), TriId::idx);
        self.record(|m| {
            let fresh = i == m.tri_verts.len();
            journal::Change::TriAdded {
                i: i as u32,
                fresh,
                face: if fresh { 0 } else { m.tri_face[i] },
            }
        });
        put(&mut self.tri_verts, i, verts);
        put(&mut self.tri_face, i, face);
        self.face_tris.add(face);
        self.n_tris += 1;
        let f = TriId::from_idx(i);
        for v in verts {
            self.vert_tris[v.idx()].push(f);
        }
        f
    }
    /// Remove triangle `f`; returns false if already dead.
    pub fn remove_tri(&mut self, f: TriId) -> bool {
        if !self.is_tri_alive(f) {
            return false;
        }
        let verts = self.tri_verts[f.idx()];
        let positions = detach(&mut self.vert_tris, verts, f);
        self.record(|_| journal::Change::TriRemoved {
            i: f.0,
            verts,
            positions,
        });
        self.tri_verts[f.idx()] = [DEAD; 3];
        self.face_tris.remove(self.tri_face[f.idx()]);
        self.free_tris.push(f);
        self.n_tris -= 1;
        true
    }
    /// Number of live triangles.
    pub fn n_tris(&self) -> usize {
        self.n_tris
    }
    /// Whether `f` is a live triangle.
    pub fn is_tri_alive(&self, f: TriId) -> bool {
        self.tri_verts.get(f.idx()).is_some_and(|v| v[0] != DEAD)
    }
    /// Live triangle ids in increasing order.
    pub fn tris(&self) -> impl Iterator<Item = TriId> + '_ {
        (0..self.tri_verts.len())
            .filter(|&i| self.tri_verts[i][0] != DEAD)
            .map(TriId::from_idx)
    }
    /// Vertices of triangle `f`.
    #[inline]
    pub fn tri(&self, f: TriId) -> [VertId; 3] {
        self.tri_verts[f.idx()]
    }
    /// Model face tag of triangle `f`.
    #[inline]
    pub fn tri_face(&self, f: TriId) -> i32 {
        self.tri_face[f.idx()]
    }
    /// Set the model face tag of triangle `f`.
    pub fn set_tri_face(&mut self, f: TriId, face: i32) {
        if self.is_tri_alive(f) {
            self.face_tris.remove(self.tri_face[f.idx()]);
            self.face_tris.add(face);
        }
        self.tri_face[f.idx()] = face;
    }
    /// Live triangles on model face `face`. O(1).
    pub fn face_tri_count(&self, face: i32) -> usize {
        self.face_tris.get(face)
    }

    // ----- model-edge segments -----

    /// Add a segment classified on model edge `edge` (tag). O(1) amortized.
    pub fn add_seg(&mut self, verts: [VertId; 2], edge: i32) -> SegId {
        let i = take_slot(&mut self.free_segs, self.seg_verts.len(), SegId::idx);
        self.record(|m| {
            let fresh = i == m.seg_verts.len();
            journal::Change::SegAdded {
                i: i as u32,
                fresh,
                edge: if fresh { 0 } else { m.seg_edge[i] },
            }
        });
        put(&mut self.seg_verts, i, verts);
        put(&mut self.seg_edge, i, edge);
        self.edge_segs.add(edge);
        self.n_segs += 1;
        let s = SegId::from_idx(i);
        for v in verts {
            self.vert_segs[v.idx()].push(s);
        }
        s
    }
    /// Remove segment `s`; returns false if already dead.
    pub fn remove_seg(&mut self, s: SegId) -> bool {
        if !self.is_seg_alive(s) {
            return false;
        }
        let verts = self.seg_verts[s.idx()];
        let positions = detach(&mut self.vert_segs, verts, s);
        self.record(|_| journal::Change::SegRemoved {
            i: s.0,
            verts,
            positions,
        });
        self.seg_verts[s.idx()] = [DEAD; 2];
        self.edge_segs.remove(self.seg_edge[s.idx()]);
        self.free_segs.push(s);
        self.n_segs -= 1;
        true
    }
    /// Number of live segments.
    pub fn n_segs(&self) -> usize {
        self.n_segs
    }
    /// Whether `s` is a live segment.
    pub fn is_seg_alive(&self, s: SegId) -> bool {
        self.seg_verts.get(s.idx()).is_some_and(|v| v[0] != DEAD)
    }
    /// Live segment ids in increasing order.
    pub fn segs(&self) -> impl Iterator<Item = SegId> + '_ {
        (0..self.seg_verts.len())
            .filter(|&i| self.seg_verts[i][0] != DEAD)
            .map(SegId::from_idx)
    }
    /// Vertices of segment `s`.
    #[inline]
    pub fn seg(&self, s: SegId) -> [VertId; 2] {
        self.seg_verts[s.idx()]
    }
    /// Model edge tag of segment `s`.
    #[inline]
    pub fn seg_edge(&self, s: SegId) -> i32 {
        self.seg_edge[s.idx()]
    }
    /// Set the model edge tag of segment `s`.
    pub fn set_seg_edge(&mut self, s: SegId, edge: i32) {
        if self.is_seg_alive(s) {
            self.edge_segs.remove(self.seg_edge[s.idx()]);
            self.edge_segs.add(edge);
        }
        self.seg_edge[s.idx()] = edge;
    }
    /// Live segments on model edge `edge`. O(1).
    pub fn edge_seg_count(&self, edge: i32) -> usize {
        self.edge_segs.get(edge)
    }

    /// Whether the mesh carries classification: boundary triangles or a model topology.
    /// A bare tet mesh (from a Medit file without triangles, say) is not classified and must
    /// be classified against a geometric model before adaptation.
    pub fn is_classified(&self) -> bool {
        self.n_tris > 0 || !self.topology.is_empty()
    }

    /// Drop all classification: vertex entities and parameters, regions, triangles, segments
    /// and the model topology. Leaves the tets, the vertices and the physical groups (which
    /// classification carries over) as they are.
    pub fn clear_classification(&mut self) {
        self.vert_class.iter_mut().for_each(|c| *c = None);
        self.vert_params.iter_mut().for_each(|p| *p = NO_PARAMS);
        self.tet_region.iter_mut().for_each(|r| *r = 0);
        self.tri_verts.clear();
        self.tri_face.clear();
        self.free_tris.clear();
        self.n_tris = 0;
        self.seg_verts.clear();
        self.seg_edge.clear();
        self.free_segs.clear();
        self.n_segs = 0;
        self.vert_tris.iter_mut().for_each(Vec::clear);
        self.vert_segs.iter_mut().for_each(Vec::clear);
        self.slit_faces.clear();
        self.topology = ModelTopology::default();
    }

    /// Approximate heap bytes held by the mesh structure (arrays and adjacency lists).
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        let adj: usize = self
            .vert_tets
            .iter()
            .map(|l| l.capacity() * size_of::<TetId>())
            .sum::<usize>()
            + self
                .vert_tris
                .iter()
                .map(|l| l.capacity() * size_of::<TriId>() + size_of::<Vec<TriId>>())
                .sum::<usize>()
            + self
                .vert_segs
                .iter()
                .map(|l| l.capacity() * size_of::<SegId>() + size_of::<Vec<SegId>>())
                .sum::<usize>();
        self.coords.capacity() * size_of::<DVec3>()
            + self.vert_class.capacity() * size_of::<Option<GeomEntity>>()
            + self.vert_params.capacity() * size_of::<Params>()
            + self.vert_alive.capacity()
            + self.vert_tets.capacity() * size_of::<Vec<TetId>>()
            + adj
            + self.tet_verts.capacity() * size_of::<[VertId; 4]>()
            + self.tet_region.capacity() * size_of::<i32>()
            + (self.vert_birth.capacity() + self.vert_stamp.capacity() + self.tet_birth.capacity())
                * size_of::<u64>()
            + self.tri_verts.capacity() * size_of::<[VertId; 3]>()
            + self.tri_face.capacity() * size_of::<i32>()
            + self.seg_verts.capacity() * size_of::<[VertId; 2]>()
            + self.seg_edge.capacity() * size_of::<i32>()
    }
}

/// The ordered ring of tets around an edge: see [`Mesh::edge_ring`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EdgeRing {
    /// Tets in cyclic order around the edge.
    pub tets: Vec<TetId>,
    /// Ring vertices: tet `i` spans `ring[i]` and `ring[(i + 1) % ring.len()]`.
    pub ring: Vec<VertId>,
    /// Whether the ring closes (an edge interior to the tet complex).
    pub closed: bool,
}

/// Whether `p` is an even permutation of `tv` (both hold the same four vertices).
fn parity_of(tv: [VertId; 4], p: [VertId; 4]) -> bool {
    let mut perm = p.map(|x| tv.iter().position(|y| *y == x).unwrap_or(0));
    let mut even = true;
    for i in 0..4 {
        while perm[i] != i {
            let j = perm[i];
            perm.swap(i, j);
            even = !even;
        }
    }
    even
}

/// Signed volume of the tet `p` (physical, model units³): `det(p1-p0, p2-p0, p3-p0) / 6`.
#[inline]
pub fn signed_volume(p: [DVec3; 4]) -> f64 {
    (p[1] - p[0]).cross(p[2] - p[0]).dot(p[3] - p[0]) / 6.0
}

/// Whether `x` lies strictly inside the tet `p` of signed volume `vol` (its
/// [`signed_volume`], positive; physical space, model units): each of the four tets with `x`
/// in place of one vertex has more than a relative 1e-9 of `vol`. The test of an overlap
/// (a vertex inside a tet it does not belong to, which positive tets allow at the boundary).
pub fn strictly_inside(p: [DVec3; 4], vol: f64, x: DVec3) -> bool {
    (0..4).all(|k| {
        let mut r = p;
        r[k] = x;
        signed_volume(r) > 1e-9 * vol
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_slots_are_reused_and_adjacency_follows() {
        let mut m = fixtures::two_tets();
        let t0 = TetId(0);
        let before: Vec<_> = m.tet(t0).to_vec();
        assert!(m.remove_tet(t0));
        assert!(!m.remove_tet(t0), "removing twice is refused");
        assert_eq!(m.n_tets(), 1);
        for v in &before {
            assert!(!m.vert_tets(*v).contains(&t0));
        }
        let t = m.add_tet([before[0], before[1], before[2], before[3]], 1);
        assert_eq!(t, t0, "the free slot is reused");
        assert!(m.check().is_empty(), "{:?}", m.check());
    }

    #[test]
    fn vertex_in_use_is_not_removed() {
        let mut m = fixtures::one_tet();
        assert!(!m.remove_vertex(VertId(0)));
        assert_eq!(m.n_verts(), 4);
    }
}
