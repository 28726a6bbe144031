//! The one mechanism every modification goes through (DESIGN section 4): a set of tets to
//! remove, new tets over the same cavity boundary, new, moved and removed vertices, and the
//! boundary cells that change. A cavity is *evaluated* without touching the mesh (figures in
//! metric space, then a typed [`Veto`] or acceptance under [`Rules`]), then *applied*;
//! metric transfer to new and moved vertices happens at apply and nowhere else. An applied
//! cavity can be undone ([`Cavity::apply_undoable`]), exactly (the mesh's and the field's
//! journals, [`crate::mesh::Journal`]), which is how compound operations (swap then collapse,
//! split then collapse) try a second step and back out of the first without a trace.

use crate::mesh::{GeomEntity, Mesh, Params, SegId, TetId, TriId, VertId, TET_EDGES};
use crate::metric::{MeshMetric, Metric};
use glam::DVec3;
use serde::Serialize;

/// A vertex of a new cell: an existing one, or the `i`-th new vertex of the cavity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum V {
    /// An existing vertex.
    Old(VertId),
    /// Index into [`Cavity::new_verts`] (32 bits: a refinement pass's cavity holds millions
    /// of new tets, and this halves what each of their vertices costs).
    New(u32),
}

impl V {
    /// The `i`-th new vertex of the cavity.
    #[inline]
    pub fn new_vertex(i: usize) -> V {
        debug_assert!(i <= u32::MAX as usize);
        V::New(i as u32)
    }
}

/// A vertex the cavity creates.
#[derive(Clone, Debug, PartialEq)]
pub struct NewVertex {
    /// Physical position.
    pub pos: DVec3,
    /// Model entity it is classified on.
    pub class: GeomEntity,
    /// Parameters on that entity ([`crate::mesh::NO_PARAMS`] if not known yet).
    pub params: Params,
    /// Existing vertices it is made from, with weights, for metric transfer.
    pub parents: Vec<(VertId, f64)>,
}

/// An existing vertex the cavity moves (relocation, snapping). It keeps its id and its model
/// entity; every tet around it must be among [`Cavity::remove_tets`] and be added back.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MovedVertex {
    /// The vertex.
    pub vert: VertId,
    /// New physical position.
    pub pos: DVec3,
    /// New parameters on its model entity.
    pub params: Params,
}

/// A local modification, not yet applied.
#[derive(Clone, Debug, Default)]
pub struct Cavity {
    /// Tets removed.
    pub remove_tets: Vec<TetId>,
    /// Tets added, with their region tag; must fill exactly the removed tets' union.
    pub add_tets: Vec<([V; 4], i32)>,
    /// Vertices created.
    pub new_verts: Vec<NewVertex>,
    /// Triangles removed.
    pub remove_tris: Vec<TriId>,
    /// Triangles added, with their model face tag.
    pub add_tris: Vec<([V; 3], i32)>,
    /// Segments removed.
    pub remove_segs: Vec<SegId>,
    /// Segments added, with their model edge tag.
    pub add_segs: Vec<([V; 2], i32)>,
    /// Vertices moved.
    pub move_verts: Vec<MovedVertex>,
    /// Vertices removed (a collapse's): no cell may use them once the cavity is applied.
    pub remove_verts: Vec<VertId>,
    /// The metrics of the new and moved vertices, computed at the first evaluation and used
    /// again by later ones and by [`Cavity::apply`] (an analytic metric may cost a CAD
    /// projection per point). A cavity is not changed once evaluated.
    pub metrics: MetricCache,
    /// The η' of each new tet (in [`Cavity::add_tets`] order) from the first evaluation
    /// that measured them all, stored by [`Cavity::apply`] with the tets it makes instead
    /// of measuring them again.
    pub qualities: QualityCache,
}

/// The metrics a cavity's evaluation found for its new vertices, then its moved ones (see
/// [`Cavity::metrics`]); empty until the first evaluation.
#[derive(Clone, Debug, Default)]
pub struct MetricCache(std::cell::OnceCell<Vec<Metric>>);

/// The η' (signed, eq. 10) a cavity's evaluation found for its new tets (see
/// [`Cavity::qualities`]); empty until an evaluation measures every new tet.
#[derive(Clone, Debug, Default)]
pub struct QualityCache(std::cell::OnceCell<Vec<f64>>);

/// The metric and its aspect ratio at each vertex of a cavity's new tets: the field's for an
/// old vertex that stays, the cavity's (`metrics`: its new vertices', then its moved ones')
/// for a new or moved one.
struct CellMetrics<'c, 'f> {
    field: &'c MeshMetric<'f>,
    move_verts: &'c [MovedVertex],
    n_new: usize,
    metrics: &'c [Metric],
    aspects: Vec<f64>,
}

impl CellMetrics<'_, '_> {
    fn moved_index(&self, x: VertId) -> Option<usize> {
        self.move_verts.iter().position(|m| m.vert == x)
    }
    fn metric(&self, v: V) -> Metric {
        match v {
            V::Old(x) => self
                .moved_index(x)
                .map_or(*self.field.at(x), |k| self.metrics[self.n_new + k]),
            V::New(i) => self.metrics[i as usize],
        }
    }
    fn aspect(&self, v: V) -> f64 {
        match v {
            V::Old(x) => self
                .moved_index(x)
                .map_or(self.field.aspect(x), |k| self.aspects[self.n_new + k]),
            V::New(i) => self.aspects[i as usize],
        }
    }
    /// η' (eq. 10, signed) of new tet `tv` at positions `p`.
    fn quality(&self, tv: [V; 4], p: [DVec3; 4]) -> f64 {
        let m = tv.map(|v| self.metric(v));
        MeshMetric::quality_of(p, [&m[0], &m[1], &m[2], &m[3]], tv.map(|v| self.aspect(v)))
    }
}

/// Where vertex `v` of a cavity is: a new one's position, a moved one's new position, else
/// where it is in `mesh` (model units).
fn vertex_pos(mesh: &Mesh, new_verts: &[NewVertex], move_verts: &[MovedVertex], v: V) -> DVec3 {
    match v {
        V::Old(x) => move_verts
            .iter()
            .find(|m| m.vert == x)
            .map_or_else(|| mesh.coord(x), |m| m.pos),
        V::New(i) => new_verts[i as usize].pos,
    }
}

/// The metrics of a cavity's new vertices, then of its moved ones, from `field`'s source
/// (the new ones on the rayon pool when `parallel`).
fn vertex_metrics(
    new_verts: &[NewVertex],
    move_verts: &[MovedVertex],
    field: &MeshMetric,
    parallel: bool,
) -> Vec<Metric> {
    use rayon::prelude::*;
    let of_new = |n: &NewVertex| field.for_new_vertex(n.pos, &n.parents);
    let mut m: Vec<Metric> = if parallel {
        new_verts.par_iter().map(of_new).collect()
    } else {
        new_verts.iter().map(of_new).collect()
    };
    m.extend(
        move_verts
            .iter()
            .map(|mv| field.for_new_vertex(mv.pos, &[(mv.vert, 1.0)])),
    );
    m
}

/// What a cavity would do, measured in metric space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Evaluation {
    /// Smallest signed physical volume of a new tet, model units³ (≤ 0: inverted or flat).
    pub min_volume: f64,
    /// Worst η' of the new tets (signed; eq. 10).
    pub worst_quality: f64,
    /// Worst η' of the removed tets, for "improves" and "no shape drop" decisions.
    pub worst_quality_before: f64,
    /// Longest new edge in metric space: every edge of a new tet that is not an edge of a
    /// removed tet, or that ends at a new or moved vertex (infinite-free: 0 if none).
    pub max_length: f64,
    /// Shortest new edge in metric space (∞ if none).
    pub min_length: f64,
    /// Whether every new cell's vertices lie in the closure of its entity (Fig. 14).
    pub classification_ok: bool,
    /// Whether the cavity leaves the mesh of every required model entity as it is
    /// ([`Mesh::required`]).
    pub required_ok: bool,
    /// Whether the two sides of every slit face stay apart (see [`Cavity::keeps_slits`]);
    /// true on a mesh without slit faces.
    pub slit_ok: bool,
}

impl Evaluation {
    /// Whether applying leaves no inverted or flat tet, a valid classification and every
    /// slit open.
    pub fn is_valid(&self) -> bool {
        self.min_volume > 0.0 && self.classification_ok && self.required_ok && self.slit_ok
    }
}

/// Why a modification was refused: the named predicate that refused it (STYLE: refine's
/// veto predicates). Counted by reason in the report.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Veto {
    /// A new tet would have non-positive physical volume.
    Inverted,
    /// A new tet would have η' below the flat threshold and below every tet it replaces
    /// ([`Rules::flat_limit`]).
    Flat,
    /// A new edge would be longer than allowed in metric space.
    TooLong,
    /// The worst η' would fall below what the rule allows.
    QualityDrop,
    /// A cell would leave its model entity, or a vertex would move off its own (Fig. 14).
    Classification(&'static str),
    /// The mesh topology would break: link condition, doubled or pinched cells, a model
    /// entity left without mesh entities.
    Topology(&'static str),
    /// The boundary surface would deviate from the model (normals turning over).
    Geometry(&'static str),
}

impl std::fmt::Display for Veto {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Veto::Inverted => write!(f, "inverted"),
            Veto::Flat => write!(f, "flat"),
            Veto::TooLong => write!(f, "too_long"),
            Veto::QualityDrop => write!(f, "quality_drop"),
            Veto::Classification(why) => write!(f, "classification: {why}"),
            Veto::Topology(why) => write!(f, "topology: {why}"),
            Veto::Geometry(why) => write!(f, "geometry: {why}"),
        }
    }
}

/// The reason [`Evaluation::judge`] gives for a cavity that fails [`Cavity::keeps_slits`].
pub const SEWS_SLIT: &str = "a new cell would join the two sides of a slit face";

/// The veto of a cavity that would change the mesh of a required model entity
/// ([`Mesh::required`], `adapt --required`).
pub const CHANGES_REQUIRED: &str = "the mesh of a required model entity is kept as it is";

/// Refusals counted by reason.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct VetoCounts {
    /// [`Veto::Inverted`].
    pub inverted: usize,
    /// [`Veto::Flat`].
    pub flat: usize,
    /// [`Veto::TooLong`].
    pub too_long: usize,
    /// [`Veto::QualityDrop`].
    pub quality_drop: usize,
    /// [`Veto::Classification`].
    pub classification: usize,
    /// [`Veto::Topology`].
    pub topology: usize,
    /// [`Veto::Geometry`].
    pub geometry: usize,
}

impl VetoCounts {
    /// Count one refusal.
    pub fn add(&mut self, v: Veto) {
        match v {
            Veto::Inverted => self.inverted += 1,
            Veto::Flat => self.flat += 1,
            Veto::TooLong => self.too_long += 1,
            Veto::QualityDrop => self.quality_drop += 1,
            Veto::Classification(_) => self.classification += 1,
            Veto::Topology(_) => self.topology += 1,
            Veto::Geometry(_) => self.geometry += 1,
        }
    }
    /// Add every count of `other`.
    pub fn merge(&mut self, other: &VetoCounts) {
        self.inverted += other.inverted;
        self.flat += other.flat;
        self.too_long += other.too_long;
        self.quality_drop += other.quality_drop;
        self.classification += other.classification;
        self.topology += other.topology;
        self.geometry += other.geometry;
    }
    /// All refusals.
    pub fn total(&self) -> usize {
        self.inverted
            + self.flat
            + self.too_long
            + self.quality_drop
            + self.classification
            + self.topology
            + self.geometry
    }
}

/// What the new worst η' may be relative to the removed tets' worst.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum QualityRule {
    /// No shape drop: new worst ≥ old worst (Fig. 6 line 13's coarsening).
    NoDrop,
    /// New worst ≥ min(floor, old worst): shape may drop, but not below `floor` unless it
    /// was already lower (Fig. 6 lines 1-2).
    Floor(f64),
    /// Strict improvement: new worst > old worst (shape correction, relocation).
    Improve,
}

impl QualityRule {
    /// Whether a new worst η' of `worst` is allowed where the removed tets' worst was
    /// `before`.
    pub fn allows(self, worst: f64, before: f64) -> bool {
        match self {
            QualityRule::NoDrop => worst >= before,
            QualityRule::Floor(f) => worst >= f.min(before),
            QualityRule::Improve => worst > before,
        }
    }
}

/// Acceptance limits for a cavity, in metric space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rules {
    /// A new tet with η' below this is flat, unless a removed tet was flatter still (see
    /// [`Rules::flat_limit`]).
    pub flat: f64,
    /// Longest new edge allowed.
    pub max_length: f64,
    /// Shape rule.
    pub quality: QualityRule,
}

impl Rules {
    /// The η' below which a new tet is refused as flat, where the removed tets' worst was
    /// `before`: [`Rules::flat`], or `before` when that is lower. An operation may thus
    /// replace a flat tet by less flat ones; refusing every new tet below `flat` outright
    /// left the flattest tets (which refinement's templates and snapping make, as they must
    /// split and move whatever the shape) without any operation that could remove them.
    pub fn flat_limit(&self, before: f64) -> f64 {
        self.flat.min(before)
    }
}

impl Evaluation {
    /// Accept or refuse under `rules`, checking in the order of what each figure costs to
    /// measure: classification, inversion (signed volumes), length (two metrics per new
    /// edge), flatness, shape (η', a metric per tied vertex per new tet).
    pub fn judge(&self, rules: &Rules) -> Result<(), Veto> {
        if !self.classification_ok {
            return Err(Veto::Classification("a new cell leaves its model entity"));
        }
        if !self.required_ok {
            return Err(Veto::Classification(CHANGES_REQUIRED));
        }
        if !self.slit_ok {
            return Err(Veto::Topology(SEWS_SLIT));
        }
        if self.min_volume <= 0.0 || self.worst_quality <= 0.0 {
            return Err(Veto::Inverted);
        }
        if self.max_length > rules.max_length {
            return Err(Veto::TooLong);
        }
        if self.worst_quality < rules.flat_limit(self.worst_quality_before) {
            return Err(Veto::Flat);
        }
        if rules
            .quality
            .allows(self.worst_quality, self.worst_quality_before)
        {
            Ok(())
        } else {
            Err(Veto::QualityDrop)
        }
    }
}

/// What an applied cavity created.
#[derive(Clone, Debug, Default)]
pub struct Applied {
    /// Ids of the new vertices, in [`Cavity::new_verts`] order.
    pub verts: Vec<VertId>,
    /// Ids of the new tets.
    pub tets: Vec<TetId>,
}

/// Everything needed to take an applied cavity back (see [`Undo::undo`]): the journals of
/// the mesh's and the metric field's primitive changes.
#[derive(Clone, Debug, Default)]
pub struct Undo {
    mesh: crate::mesh::Journal,
    field: crate::metric::FieldJournal,
}

impl Undo {
    /// Restore the mesh and metrics exactly as they were before the cavity was applied: the
    /// same cells in the same slots with the same handles, the same free lists and adjacency
    /// order (see [`Mesh::roll_back`]), so a trial applied and undone leaves no trace. Must
    /// be called last-in first-out (nothing else applied in between that is not undone
    /// first).
    pub fn undo(self, mesh: &mut Mesh, field: &mut MeshMetric) {
        mesh.roll_back(self.mesh);
        field.roll_back(self.field);
    }
}

fn key(a: V, b: V) -> (V, V) {
    if a < b {
        (a, b)
    } else {
        (b, a)
    }
}

/// New vertices of a cavity are numbered down from the top of the `u32` range in edge keys:
/// a mesh never has that many vertices.
const NEW_BASE: u32 = u32::MAX;

/// A `u32` image of `v`, injective for any real mesh (fewer than 2³² − 2¹⁶ vertices and
/// cavities of fewer than 2¹⁶ new vertices).
#[inline]
fn packed(v: V) -> u32 {
    match v {
        V::Old(x) => x.0,
        V::New(i) => NEW_BASE - i,
    }
}

/// The edge `{a, b}` as one integer, for sets and searching only.
#[inline]
fn edge_key(a: V, b: V) -> u64 {
    let (a, b) = (packed(a), packed(b));
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    (u64::from(lo) << 32) | u64::from(hi)
}

/// A set of [`edge_key`]s by open addressing with linear probing, sized once for at most
/// `n` keys (at most half full). No key is `u64::MAX` (an edge's two ends differ).
struct KeySet(Vec<u64>);

impl KeySet {
    const EMPTY: u64 = u64::MAX;
    fn with_room(n: usize) -> Self {
        KeySet(vec![Self::EMPTY; (2 * n).next_power_of_two().max(8)])
    }
    #[inline]
    fn slot(&self, k: u64) -> usize {
        (k.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 32) as usize & (self.0.len() - 1)
    }
    /// Add `k`; whether it was not there.
    #[inline]
    fn insert(&mut self, k: u64) -> bool {
        let mask = self.0.len() - 1;
        let mut i = self.slot(k);
        loop {
            match self.0[i] {
                Self::EMPTY => {
                    self.0[i] = k;
                    return true;
                }
                x if x == k => return false,
                _ => i = (i + 1) & mask,
            }
        }
    }
    /// Whether `k` is in.
    #[inline]
    fn contains(&self, k: u64) -> bool {
        let mask = self.0.len() - 1;
        let mut i = self.slot(k);
        loop {
            match self.0[i] {
                Self::EMPTY => return false,
                x if x == k => return true,
                _ => i = (i + 1) & mask,
            }
        }
    }
}

/// How far [`Cavity::evaluate_until`] goes before it refuses.
#[derive(Clone, Copy)]
enum Mode<'r> {
    /// Every figure, no refusal.
    Full,
    /// Judged under the rules in [`Evaluation::judge`]'s order: volumes, lengths (unless
    /// the flag says the caller measured them), then η', stopping at the first that refuses.
    Judge(&'r Rules, bool),
    /// Volumes, then η' refused at the first new tet no better than the bound (or that the
    /// rules refuse), then lengths.
    Above(&'r Rules, f64),
}

impl Cavity {
    /// The cavity moving `v` to physical `pos` with parameters `params` on its entity: its
    /// star is removed and added back over the same vertices (relocation, snapping).
    pub fn move_vertex(mesh: &Mesh, v: VertId, pos: DVec3, params: Params) -> Cavity {
        let star = mesh.vert_tets(v).to_vec();
        Cavity {
            add_tets: star
                .iter()
                .map(|t| (mesh.tet(*t).map(V::Old), mesh.tet_region(*t)))
                .collect(),
            remove_tets: star,
            move_verts: vec![MovedVertex {
                vert: v,
                pos,
                params,
            }],
            ..Default::default()
        }
    }

    fn moved(&self, x: VertId) -> Option<&MovedVertex> {
        self.move_verts.iter().find(|m| m.vert == x)
    }

    fn pos(&self, mesh: &Mesh, v: V) -> DVec3 {
        vertex_pos(mesh, &self.new_verts, &self.move_verts, v)
    }

    fn class(&self, mesh: &Mesh, v: V) -> Option<GeomEntity> {
        match v {
            V::Old(x) => mesh.vert_class(x),
            V::New(i) => Some(self.new_verts[i as usize].class),
        }
    }

    /// Measure the cavity without changing the mesh. Cost: O(cells of the cavity) metric
    /// evaluations (new vertices' metrics come from the field's source).
    pub fn evaluate(&self, mesh: &Mesh, field: &MeshMetric) -> Evaluation {
        match self.evaluate_until(mesh, field, Mode::Full) {
            Ok(e) => e,
            Err(_) => unreachable!("no early refusal asked for"),
        }
    }

    /// [`Cavity::evaluate`], stopping early as `mode` asks (see [`Mode`]). The cheap figures
    /// come first: the new tets' signed volumes (no metric needed), then, judging under
    /// rules, the new edges' metric lengths, and η' last (a metric per tied vertex per tet).
    fn evaluate_until(
        &self,
        mesh: &Mesh,
        field: &MeshMetric,
        mode: Mode,
    ) -> Result<Evaluation, Veto> {
        let positions: Vec<[DVec3; 4]> = self
            .add_tets
            .iter()
            .map(|(tv, _)| tv.map(|v| self.pos(mesh, v)))
            .collect();
        let min_volume = positions
            .iter()
            .map(|p| crate::mesh::signed_volume(*p))
            .fold(f64::INFINITY, f64::min);
        let mut e = Evaluation {
            min_volume,
            worst_quality: f64::INFINITY,
            worst_quality_before: f64::INFINITY,
            max_length: 0.0,
            min_length: f64::INFINITY,
            classification_ok: true,
            required_ok: self.keeps_required(mesh),
            slit_ok: self.keeps_slits(mesh),
        };
        // Under rules, a fault of classification or slits is named before any other, as
        // `judge` names it.
        let fault = |e: &Evaluation, veto: Veto| -> Veto {
            match mode {
                Mode::Judge(..) => self.first_fault(mesh, e).unwrap_or(veto),
                _ => veto,
            }
        };
        if !matches!(mode, Mode::Full) && min_volume <= 0.0 {
            return Err(fault(&e, Veto::Inverted));
        }
        let new_metrics = self.new_metrics(field);
        let cells = CellMetrics {
            field,
            move_verts: &self.move_verts,
            n_new: self.new_verts.len(),
            metrics: new_metrics,
            aspects: new_metrics.iter().map(Metric::aspect_ratio).collect(),
        };
        let metric = |v: V| cells.metric(v);
        let pure_move = self.is_pure_move(mesh);
        if let Mode::Judge(rules, true) = mode {
            self.measure_edges(mesh, &metric, pure_move, &mut e);
            if e.max_length > rules.max_length {
                return Err(fault(&e, Veto::TooLong));
            }
        }
        e.worst_quality_before = self
            .remove_tets
            .iter()
            .map(|t| field.tet_quality(mesh, *t))
            .fold(f64::INFINITY, f64::min);
        let cache = self.qualities.0.get().is_none();
        let mut qualities = Vec::with_capacity(if cache { self.add_tets.len() } else { 0 });
        for ((tv, _), p) in self.add_tets.iter().zip(&positions) {
            let q = cells.quality(*tv, *p);
            if cache {
                qualities.push(q);
            }
            e.worst_quality = e.worst_quality.min(q);
            let refused = match mode {
                Mode::Full => None,
                Mode::Judge(rules, _) => {
                    if q <= 0.0 {
                        Some(Veto::Inverted)
                    } else {
                        (q < rules.flat_limit(e.worst_quality_before)).then_some(Veto::Flat)
                    }
                }
                Mode::Above(rules, bound) => {
                    if q <= 0.0 {
                        Some(Veto::Inverted)
                    } else if q < rules.flat_limit(e.worst_quality_before) {
                        Some(Veto::Flat)
                    } else {
                        // The worst new η' is at most `q`: a tet the rule refuses refuses the
                        // cavity.
                        (q <= bound || !rules.quality.allows(q, e.worst_quality_before))
                            .then_some(Veto::QualityDrop)
                    }
                }
            };
            if let Some(veto) = refused {
                return Err(fault(&e, veto));
            }
        }
        if cache {
            let _ = self.qualities.0.set(qualities);
        }
        if !matches!(mode, Mode::Judge(..)) {
            self.measure_edges(mesh, &metric, pure_move, &mut e);
        }
        // A pure move's cells are the mesh's own, over vertices that keep their entities.
        e.classification_ok = pure_move || self.classification_ok(mesh);
        Ok(e)
    }

    /// Whether the cavity only moves vertices: it adds back exactly the tets it removes, in
    /// the same order, over the same vertices, and changes no other cell
    /// ([`Cavity::move_vertex`]'s form).
    fn is_pure_move(&self, mesh: &Mesh) -> bool {
        !self.move_verts.is_empty()
            && self.new_verts.is_empty()
            && self.remove_verts.is_empty()
            && self.remove_tris.is_empty()
            && self.add_tris.is_empty()
            && self.remove_segs.is_empty()
            && self.add_segs.is_empty()
            && self.add_tets.len() == self.remove_tets.len()
            && self
                .remove_tets
                .iter()
                .zip(&self.add_tets)
                .all(|(t, (tv, r))| *tv == mesh.tet(*t).map(V::Old) && *r == mesh.tet_region(*t))
    }

    /// Fill the caches [`Cavity::apply`] reads, the new and moved vertices' metrics and every
    /// new tet's η' (metric space), on the rayon pool: for a cavity of many cells, such as a
    /// refinement pass's (one cavity for every split tet), whose apply would otherwise measure
    /// them one by one. The values are those an evaluation finds (the same functions), so the
    /// mesh an apply leaves does not change. Cost: O(cells), parallel.
    pub fn measure_in_parallel(&self, mesh: &Mesh, field: &MeshMetric) {
        use rayon::prelude::*;
        // The parts the pool reads (the caches are not shared across threads).
        let (new_verts, move_verts) = (&self.new_verts, &self.move_verts);
        let metrics = self
            .metrics
            .0
            .get_or_init(|| vertex_metrics(new_verts, move_verts, field, true));
        if self.qualities.0.get().is_some() {
            return;
        }
        let cells = CellMetrics {
            field,
            move_verts,
            n_new: new_verts.len(),
            metrics,
            aspects: metrics.par_iter().map(Metric::aspect_ratio).collect(),
        };
        let qualities: Vec<f64> = self
            .add_tets
            .par_iter()
            .map(|(tv, _)| {
                let p = tv.map(|v| vertex_pos(mesh, new_verts, move_verts, v));
                cells.quality(*tv, p)
            })
            .collect();
        let _ = self.qualities.0.set(qualities);
    }

    /// The metrics of the new vertices, then the moved ones, from the field's source (once
    /// per cavity, see [`Cavity::metrics`]).
    fn new_metrics(&self, field: &MeshMetric) -> &[Metric] {
        self.metrics
            .0
            .get_or_init(|| vertex_metrics(&self.new_verts, &self.move_verts, field, false))
    }

    /// Every new edge's metric length into `e`: each edge of a new tet that is not an edge of
    /// a removed tet, or that ends at a new or moved vertex. `pure_move` is
    /// [`Cavity::is_pure_move`].
    fn measure_edges(
        &self,
        mesh: &Mesh,
        metric: &impl Fn(V) -> Metric,
        pure_move: bool,
        e: &mut Evaluation,
    ) {
        let changed = |v: V| match v {
            V::New(_) => true,
            V::Old(x) => self.moved(x).is_some(),
        };
        // Old and new edges in small open-addressing sets (a cavity has tens of edges):
        // sorting them cost 4.4 % of the planar case's instructions. A pure move (smoothing,
        // relocation) adds back its removed tets, so every edge of a new tet is an old one
        // and only those at a moved vertex are measured: no set of old edges is needed.
        let old_edges = (!pure_move).then(|| {
            let mut old = KeySet::with_room(6 * self.remove_tets.len());
            for t in &self.remove_tets {
                let tv = mesh.tet(*t);
                for [a, b] in TET_EDGES {
                    old.insert(edge_key(V::Old(tv[a]), V::Old(tv[b])));
                }
            }
            old
        });
        // Each new edge measured once; max and min lengths do not depend on the order.
        // (A tet of a pure move has at most three edges at its moved vertex.)
        let mut seen = KeySet::with_room(if pure_move { 3 } else { 6 } * self.add_tets.len());
        for (tv, _) in &self.add_tets {
            for [a, b] in TET_EDGES {
                let (x, y) = (tv[a], tv[b]);
                let k = edge_key(x, y);
                let new_edge = changed(x)
                    || changed(y)
                    || old_edges.as_ref().is_some_and(|old| !old.contains(k));
                if new_edge && seen.insert(k) {
                    let l = crate::metric::edge_length(
                        self.pos(mesh, x),
                        self.pos(mesh, y),
                        &metric(x),
                        &metric(y),
                    );
                    e.max_length = e.max_length.max(l);
                    e.min_length = e.min_length.min(l);
                }
            }
        }
    }

    /// Whether every new cell's vertices lie in the closure of its entity (Fig. 14).
    fn classification_ok(&self, mesh: &Mesh) -> bool {
        let topo = &mesh.topology;
        let closure = |c: Option<GeomEntity>, cell: GeomEntity| match c {
            None => false,
            Some(c) if topo.is_empty() => c.dim < cell.dim || c == cell,
            Some(c) => topo.is_in_closure_of(c, cell),
        };
        // A vertex classified on the cell's own entity is in its closure: only the others
        // (boundary vertices, mostly) need the walk.
        let mut pairs: Vec<(Option<GeomEntity>, GeomEntity)> = Vec::new();
        let mut check = |c: Option<GeomEntity>, cell: GeomEntity| {
            if c != Some(cell) {
                pairs.push((c, cell));
            }
        };
        for (tv, region) in &self.add_tets {
            for v in tv {
                check(self.class(mesh, *v), GeomEntity::region(*region));
            }
        }
        for (fv, face) in &self.add_tris {
            for v in fv {
                check(self.class(mesh, *v), GeomEntity::face(*face));
            }
        }
        for (sv, edge) in &self.add_segs {
            for v in sv {
                check(self.class(mesh, *v), GeomEntity::edge(*edge));
            }
        }
        // The closure walk is recursive over the model topology: each distinct pair once.
        pairs.sort_unstable();
        pairs.dedup();
        pairs.iter().all(|(c, cell)| closure(*c, *cell))
    }

    /// The classification or slit fault of a partly evaluated cavity, which
    /// [`Evaluation::judge`] names before any other.
    fn first_fault(&self, mesh: &Mesh, e: &Evaluation) -> Option<Veto> {
        if !self.classification_ok(mesh) {
            Some(Veto::Classification("a new cell leaves its model entity"))
        } else if !e.required_ok {
            Some(Veto::Classification(CHANGES_REQUIRED))
        } else if !e.slit_ok {
            Some(Veto::Topology(SEWS_SLIT))
        } else {
            None
        }
    }

    /// Whether the cavity leaves the cells of every required model entity
    /// ([`Mesh::required`]) as they are: it removes no tet of a required region, no triangle
    /// of a required face, no segment of a required edge, and moves or removes no vertex
    /// classified on a required entity or holding a triangle or segment of one. O(cells of
    /// the cavity); true at once without required entities.
    pub fn keeps_required(&self, mesh: &Mesh) -> bool {
        if mesh.required().is_empty() {
            return true;
        }
        let req = |e: GeomEntity| mesh.is_required(e);
        let vertex_free = |v: VertId| {
            mesh.vert_class(v).is_none_or(|c| !req(c))
                && mesh
                    .vert_tris(v)
                    .iter()
                    .all(|f| !req(GeomEntity::face(mesh.tri_face(*f))))
                && mesh
                    .vert_segs(v)
                    .iter()
                    .all(|g| !req(GeomEntity::edge(mesh.seg_edge(*g))))
        };
        self.remove_tets
            .iter()
            .all(|t| !req(GeomEntity::region(mesh.tet_region(*t))))
            && self
                .remove_tris
                .iter()
                .all(|f| !req(GeomEntity::face(mesh.tri_face(*f))))
            && self
                .remove_segs
                .iter()
                .all(|g| !req(GeomEntity::edge(mesh.seg_edge(*g))))
            && self.move_verts.iter().all(|m| vertex_free(m.vert))
            && self.remove_verts.iter().all(|v| vertex_free(*v))
    }

    /// Whether the cavity keeps every slit face of `mesh` open (see `mesh::slit`): each new
    /// tet lies on the side of every vertex of it inside a slit face (for an existing vertex
    /// its away normal now; for a new one, that of a parent inside the same face), and each
    /// new triangle on a slit face has a vertex inside the face and no edge between two
    /// rim vertices that is not a segment. Always true without slit faces. O(cells of the
    /// cavity × local).
    pub fn keeps_slits(&self, mesh: &Mesh) -> bool {
        if mesh.slit_faces().is_empty() {
            return true;
        }
        let mut normals: Vec<(VertId, Option<DVec3>)> = Vec::new();
        let mut away_of = |x: VertId| -> Option<DVec3> {
            mesh.slit_face_of(x)?;
            if let Some((_, n)) = normals.iter().find(|(y, _)| *y == x) {
                return *n;
            }
            let n = mesh.slit_away_normal(x);
            normals.push((x, n));
            n
        };
        // A vertex's side: its own away normal, or a new vertex's parent's on the same face.
        let mut side = |v: V| -> Option<(DVec3, DVec3)> {
            match v {
                V::Old(x) => away_of(x).map(|n| (self.pos(mesh, v), n)),
                V::New(i) => {
                    let nv = &self.new_verts[i as usize];
                    if nv.class.dim != 2 || !mesh.is_slit_face(nv.class.tag) {
                        return None;
                    }
                    nv.parents
                        .iter()
                        .filter(|(p, _)| mesh.vert_class(*p) == Some(nv.class))
                        .find_map(|(p, _)| away_of(*p))
                        .map(|n| (nv.pos, n))
                }
            }
        };
        for (tv, _) in &self.add_tets {
            let p = tv.map(|v| self.pos(mesh, v));
            for v in tv {
                if let Some((x, n)) = side(*v) {
                    if !Mesh::on_side_of(x, n, p) {
                        return false;
                    }
                }
            }
        }
        let segment = |a: V, b: V| -> bool {
            let added = self
                .add_segs
                .iter()
                .any(|(sv, _)| key(sv[0], sv[1]) == key(a, b));
            added
                || match (a, b) {
                    (V::Old(x), V::Old(y)) => mesh
                        .edge_segs(x, y)
                        .iter()
                        .any(|s| !self.remove_segs.contains(s)),
                    _ => false,
                }
        };
        for (fv, tag) in &self.add_tris {
            if !mesh.is_slit_face(*tag) {
                continue;
            }
            let face = GeomEntity::face(*tag);
            let inside = |v: V| self.class(mesh, v) == Some(face);
            if !fv.iter().any(|v| inside(*v)) {
                return false;
            }
            for (a, b) in [(0, 1), (0, 2), (1, 2)] {
                if !inside(fv[a]) && !inside(fv[b]) && !segment(fv[a], fv[b]) {
                    return false;
                }
            }
        }
        true
    }

    /// [`Cavity::evaluate`], then [`Evaluation::judge`] under `rules`, stopping at the first
    /// figure that refuses it, in [`Evaluation::judge`]'s order, so the veto is the one
    /// `judge` names on a full evaluation. The cheap figures come first: volumes, then
    /// lengths, then η'.
    pub fn assess(
        &self,
        mesh: &Mesh,
        field: &MeshMetric,
        rules: &Rules,
    ) -> Result<Evaluation, Veto> {
        let e = self.evaluate_until(mesh, field, Mode::Judge(rules, true))?;
        e.judge(rules).map(|()| e)
    }

    /// [`Cavity::assess`] for a caller that has checked every new edge against
    /// `rules.max_length` itself ([`crate::ops::collapse_edge_within`]): the lengths are not
    /// measured again, and the evaluation's `max_length` and `min_length` are left at 0 and
    /// ∞.
    pub fn assess_measured(
        &self,
        mesh: &Mesh,
        field: &MeshMetric,
        rules: &Rules,
    ) -> Result<Evaluation, Veto> {
        let e = self.evaluate_until(mesh, field, Mode::Judge(rules, false))?;
        e.judge(rules).map(|()| e)
    }

    /// [`Cavity::assess`], also refusing (as a quality drop) a cavity whose worst new η' is
    /// at most `bound`: the caller keeps only a candidate better than one it has. A cavity
    /// refused on shape stops being evaluated at its first new tet that fails, before its
    /// edges are measured, so its veto may be the shape one where [`Cavity::assess`] would
    /// have named another fault first (a caller whose next step depends on the veto's kind,
    /// as coarsening's fallbacks do, uses `assess`); what is accepted does not change.
    pub fn assess_above(
        &self,
        mesh: &Mesh,
        field: &MeshMetric,
        rules: &Rules,
        bound: f64,
    ) -> Result<Evaluation, Veto> {
        // Every new tet beat `bound`, so the worst does.
        let e = self.evaluate_until(mesh, field, Mode::Above(rules, bound))?;
        e.judge(rules).map(|()| e)
    }

    /// Apply the cavity: create the vertices (with their metric from the field's source),
    /// move and remove vertices, remove and add the cells. The caller has evaluated it.
    pub fn apply(self, mesh: &mut Mesh, field: &mut MeshMetric) -> Applied {
        let mut out = Applied::default();
        let metrics = self.new_metrics(field).to_vec();
        let nn = self.new_verts.len();
        if self.is_pure_move(mesh) {
            // The star comes back over the same vertices: the tets keep their slots and are
            // made anew in place (new births, so handles to them lapse as for any rebuilt
            // tet), instead of being removed and added back.
            for (mv, m) in self.move_verts.iter().zip(&metrics) {
                mesh.set_coord(mv.vert, mv.pos);
                mesh.set_vert_class(mv.vert, mesh.vert_class(mv.vert), mv.params);
                field.set(mv.vert, *m);
            }
            let qs = self.qualities.0.get();
            for (k, t) in self.remove_tets.iter().enumerate() {
                mesh.renew_tet(*t);
                match qs {
                    Some(qs) => field.remember_tet_quality(mesh, *t, qs[k]),
                    None => field.remember_tet(mesh, *t),
                }
            }
            out.tets = self.remove_tets;
            return out;
        }
        for (n, m) in self.new_verts.iter().zip(&metrics) {
            let v = mesh.add_vertex(n.pos, Some(n.class), n.params);
            field.set(v, *m);
            out.verts.push(v);
        }
        for (mv, m) in self.move_verts.iter().zip(&metrics[nn..]) {
            let m = *m;
            mesh.set_coord(mv.vert, mv.pos);
            mesh.set_vert_class(mv.vert, mesh.vert_class(mv.vert), mv.params);
            field.set(mv.vert, m);
        }
        let id = |v: V| match v {
            V::Old(x) => x,
            V::New(i) => out.verts[i as usize],
        };
        for t in &self.remove_tets {
            mesh.remove_tet(*t);
        }
        for f in &self.remove_tris {
            mesh.remove_tri(*f);
        }
        for s in &self.remove_segs {
            mesh.remove_seg(*s);
        }
        let qs = self.qualities.0.get();
        for (k, (tv, r)) in self.add_tets.iter().enumerate() {
            let t = mesh.add_tet(tv.map(id), *r);
            match qs {
                Some(qs) => field.remember_tet_quality(mesh, t, qs[k]),
                None => field.remember_tet(mesh, t),
            }
            out.tets.push(t);
        }
        for (fv, face) in &self.add_tris {
            mesh.add_tri(fv.map(id), *face);
        }
        for (sv, edge) in &self.add_segs {
            mesh.add_seg(sv.map(id), *edge);
        }
        for v in &self.remove_verts {
            mesh.remove_vertex(*v);
        }
        out
    }

    /// [`Cavity::apply`], also returning what [`Undo::undo`] needs to take it back: the
    /// mesh's and the field's journals of the primitive changes it made.
    pub fn apply_undoable(self, mesh: &mut Mesh, field: &mut MeshMetric) -> (Applied, Undo) {
        mesh.open_journal();
        field.open_journal();
        let applied = self.apply(mesh, field);
        let undo = Undo {
            mesh: mesh.close_journal(),
            field: field.close_journal(),
        };
        (applied, undo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures;
    use crate::metric::Isotropic;
    use crate::ops::{best_edge_swap, collapse_edge};

    /// The mesh as sets of cells by content, positions and classification by vertex id.
    type Snapshot = (
        Vec<[VertId; 4]>,
        Vec<[VertId; 3]>,
        Vec<[VertId; 2]>,
        Vec<(VertId, DVec3, Option<GeomEntity>)>,
    );

    fn snapshot(m: &Mesh) -> Snapshot {
        let mut tets: Vec<[VertId; 4]> = m.tets().map(|t| m.tet(t)).collect();
        let mut tris: Vec<[VertId; 3]> = m.tris().map(|f| m.tri(f)).collect();
        let mut segs: Vec<[VertId; 2]> = m.segs().map(|s| m.seg(s)).collect();
        tets.sort();
        tris.sort();
        segs.sort();
        let verts = m
            .verts()
            .map(|v| (v, m.coord(v), m.vert_class(v)))
            .collect();
        (tets, tris, segs, verts)
    }

    /// The first collapse of `v` into a neighbour that leaves no tet inverted.
    fn valid_collapse(m: &Mesh, field: &MeshMetric, v: VertId) -> Option<Cavity> {
        m.vert_neighbours(v).into_iter().find_map(|w| {
            collapse_edge(m, v, w)
                .ok()
                .filter(|c| c.evaluate(m, field).is_valid())
        })
    }

    #[test]
    fn a_handle_does_not_survive_the_reuse_of_its_slot() {
        let mut m = fixtures::kuhn_grid(2);
        let src = Isotropic::new(0.5).unwrap();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        // Collapse a face vertex along its face; its slot is then reused by a split.
        let v = m
            .verts()
            .find(|v| m.vert_class(*v).is_some_and(|e| e.dim == 2))
            .unwrap();
        let h = m.vert_handle(v);
        let c = valid_collapse(&m, &field, v).expect("a valid collapse of a face vertex");
        let t = m.tets().next().unwrap();
        let th = m.tet_handle(t);
        c.apply(&mut m, &mut field);
        assert_eq!(m.resolve_vert(h), None);
        let [a, b] = m.edges()[0];
        let split = crate::ops::split_edge(&m, a, b, 0.5)
            .unwrap()
            .apply(&mut m, &mut field);
        assert_eq!(split.verts[0], v, "the free list gave the slot back");
        assert_eq!(
            m.resolve_vert(h),
            None,
            "the old handle does not name the new vertex"
        );
        assert_eq!(m.resolve_vert(m.vert_handle(v)), Some(v));
        if m.is_tet_alive(t) && m.resolve_tet(th).is_none() {
            assert_ne!(m.tet_handle(t), th);
        }
        assert!(m.check().is_empty(), "{:?}", m.check());
    }

    #[test]
    fn undo_restores_the_mesh_after_a_swap_and_after_a_collapse() {
        let mut m = fixtures::kuhn_grid(2);
        let src = Isotropic::new(0.5).unwrap();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        let before = snapshot(&m);
        let metrics_before = field.all().to_vec();
        let swaps: Vec<Cavity> = m
            .edges()
            .into_iter()
            .filter_map(|[a, b]| best_edge_swap(&m, &field, a, b).ok())
            .map(|s| s.cavity)
            .collect();
        assert!(!swaps.is_empty());
        let (_, undo) = swaps
            .into_iter()
            .next()
            .unwrap()
            .apply_undoable(&mut m, &mut field);
        assert!(m.check().is_empty());
        assert_ne!(snapshot(&m).0, before.0);
        undo.undo(&mut m, &mut field);
        assert_eq!(snapshot(&m), before);
        // A collapse removes a vertex; undo brings it back with its id, handle and metric.
        let v = m
            .verts()
            .find(|v| m.vert_class(*v).is_some_and(|e| e.dim == 3))
            .unwrap();
        let h = m.vert_handle(v);
        let c = valid_collapse(&m, &field, v).expect("a valid collapse of the interior vertex");
        let (_, undo) = c.apply_undoable(&mut m, &mut field);
        assert!(m.resolve_vert(h).is_none());
        undo.undo(&mut m, &mut field);
        assert_eq!(snapshot(&m), before);
        assert_eq!(m.resolve_vert(h), Some(v));
        assert_eq!(&field.all()[..metrics_before.len()], &metrics_before[..]);
        assert!(m.check().is_empty(), "{:?}", m.check());
    }

    /// Everything a mesh and its field store, slots, births, free lists and adjacency order
    /// included; all but the clock, which an undo does not wind back.
    fn exact(m: &Mesh, field: &MeshMetric) -> (String, Vec<u64>) {
        (m.exact_state(), field.exact_state())
    }

    /// Random cavities of every kind (interior and boundary splits, collapses, swaps, face
    /// splits, moves), applied undoably up to three deep and taken back last-in first-out:
    /// each undo gives back the mesh and field exactly, slot for slot, as they were before
    /// its cavity, and the mesh stays valid.
    #[test]
    fn undo_gives_back_the_exact_mesh_after_random_nested_cavities() {
        let src = crate::metric::Shock { t: 0.6 };
        let mut m = fixtures::kuhn_grid(3);
        let mut field = MeshMetric::new(&src, &m).unwrap();
        // Some history first, so that free lists are not empty.
        let mut rng = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move |n: usize| {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng % n as u64) as usize
        };
        let mut kinds = [0usize; 5];
        for step in 0..400 {
            let pick = next(5);
            let edges = m.edges();
            let [a, b] = edges[next(edges.len())];
            let tets: Vec<TetId> = m.tets().collect();
            let t = tets[next(tets.len())];
            let c = match pick {
                0 => crate::ops::split_edge(&m, a, b, 0.3 + 0.4 * next(100) as f64 / 100.0),
                1 => collapse_edge(&m, a, b).ok(),
                2 => best_edge_swap(&m, &field, a, b).ok().map(|s| s.cavity),
                3 => {
                    let tv = m.tet(t);
                    let f = [tv[0], tv[1], tv[2]];
                    let pos = f.iter().fold(DVec3::ZERO, |s, v| s + m.coord(*v)) / 3.0;
                    crate::ops::split_face(&m, f, pos, [1.0 / 3.0; 3]).ok()
                }
                _ => {
                    let v = m.tet(t)[next(4)];
                    (m.vert_class(v).is_some_and(|e| e.dim == 3)).then(|| {
                        Cavity::move_vertex(
                            &m,
                            v,
                            m.coord(v) + DVec3::new(0.003, -0.002, 0.001),
                            crate::mesh::NO_PARAMS,
                        )
                    })
                }
            };
            let Some(c) = c else { continue };
            if !c.evaluate(&m, &field).is_valid() {
                continue;
            }
            kinds[pick] += 1;
            // Every third valid cavity stays; the others are tried, with up to two more
            // nested on top, and all taken back.
            if step % 3 == 0 {
                c.apply(&mut m, &mut field);
                continue;
            }
            let before = exact(&m, &field);
            let (applied, u1) = c.apply_undoable(&mut m, &mut field);
            let mut nested = Vec::new();
            for v in applied.verts.iter().take(2) {
                let Some(w) = m.vert_neighbours(*v).first().copied() else {
                    continue;
                };
                let inner = exact(&m, &field);
                if let Ok(c2) = collapse_edge(&m, *v, w) {
                    if c2.evaluate(&m, &field).is_valid() {
                        nested.push((inner, c2.apply_undoable(&mut m, &mut field).1));
                    }
                }
            }
            for (inner, u) in nested.into_iter().rev() {
                u.undo(&mut m, &mut field);
                assert_eq!(exact(&m, &field), inner, "step {step}: nested undo");
            }
            u1.undo(&mut m, &mut field);
            assert_eq!(exact(&m, &field), before, "step {step}: kind {pick}");
        }
        assert!(kinds.iter().all(|k| *k > 5), "every kind tried: {kinds:?}");
        assert!(m.check().is_empty(), "{:?}", m.check());
    }

    /// Journals nest: inside an outer journal, cavities applied plainly, applied undoably
    /// and kept, and applied undoably and taken back all count in it, and rolling the outer
    /// back gives the mesh and field back exactly as they were when it was opened.
    #[test]
    fn an_outer_journal_takes_back_kept_and_undone_inner_trials() {
        let src = crate::metric::Shock { t: 0.6 };
        let mut m = fixtures::kuhn_grid(3);
        let mut field = MeshMetric::new(&src, &m).unwrap();
        let mut rounds = 0;
        for (k, [a, b]) in m.edges().into_iter().enumerate().step_by(7).take(30) {
            if !m.has_edge(a, b) {
                continue;
            }
            let before = exact(&m, &field);
            m.open_journal();
            field.open_journal();
            let mut changed = 0;
            // A split kept by the outer journal alone.
            let Some(split) = crate::ops::split_edge(&m, a, b, 0.4) else {
                continue;
            };
            let v = split.apply(&mut m, &mut field).verts[0];
            changed += 1;
            for (i, w) in m.vert_neighbours(v).into_iter().take(4).enumerate() {
                let Ok(c) = collapse_edge(&m, w, v) else {
                    continue;
                };
                if !c.evaluate(&m, &field).is_valid() {
                    continue;
                }
                let inner = exact(&m, &field);
                let (_, undo) = c.apply_undoable(&mut m, &mut field);
                if (i + k) % 2 == 0 {
                    undo.undo(&mut m, &mut field);
                    assert_eq!(exact(&m, &field), inner, "edge {k}: inner undo");
                } else {
                    // Kept: dropping the inner record leaves the change in the outer one.
                    drop(undo);
                    changed += 1;
                    break;
                }
            }
            let (fj, mj) = (field.close_journal(), m.close_journal());
            assert!(m.check().is_empty(), "{:?}", m.check());
            m.roll_back(mj);
            field.roll_back(fj);
            assert_eq!(exact(&m, &field), before, "edge {k}: outer roll-back");
            rounds += usize::from(changed > 1);
        }
        assert!(rounds > 3, "{rounds} rounds kept an inner trial");
        assert!(m.check().is_empty(), "{:?}", m.check());
    }

    /// A journal closed inside another may not be rolled back after the outer one closed:
    /// its changes are no longer the last ones recorded.
    #[test]
    #[should_panic(expected = "inside other journals")]
    fn an_inner_journal_is_not_rolled_back_outside_its_outer_one() {
        let mut m = fixtures::kuhn_grid(2);
        m.open_journal();
        m.open_journal();
        let [a, b] = m.edges()[3];
        let c = crate::ops::split_edge(&m, a, b, 0.5).unwrap();
        let src = Isotropic::new(0.5).unwrap();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        c.apply(&mut m, &mut field);
        let inner = m.close_journal();
        let _outer = m.close_journal();
        m.roll_back(inner);
    }

    #[test]
    fn caches_measured_in_parallel_are_an_evaluations() {
        // An anisotropic field (the seed's shock) on a Kuhn grid: a split's new vertex and a
        // relocation's moved one get metrics of their own, and every new tet an η' from them.
        let src = crate::metric::Shock { t: 0.6 };
        let m = fixtures::kuhn_grid(3);
        let field = MeshMetric::new(&src, &m).unwrap();
        let [a, b] = m.edges()[7];
        let split = crate::ops::split_edge(&m, a, b, 0.37).expect("an interior split");
        let v = m
            .verts()
            .find(|v| m.vert_class(*v).is_some_and(|e| e.dim == 3))
            .unwrap();
        let moved = Cavity::move_vertex(
            &m,
            v,
            m.coord(v) + DVec3::new(0.01, -0.02, 0.015),
            crate::mesh::NO_PARAMS,
        );
        for c in [split, moved] {
            let (serial, parallel) = (c.clone(), c);
            serial.evaluate(&m, &field);
            parallel.measure_in_parallel(&m, &field);
            let bits = |x: &[f64]| x.iter().map(|q| q.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(serial.qualities.0.get().unwrap()),
                bits(parallel.qualities.0.get().unwrap())
            );
            let metrics = |c: &Cavity| {
                c.metrics
                    .0
                    .get()
                    .unwrap()
                    .iter()
                    .map(|m| m.0)
                    .collect::<Vec<_>>()
            };
            assert_eq!(metrics(&serial), metrics(&parallel));
            assert!(!parallel.qualities.0.get().unwrap().is_empty());
        }
    }

    #[test]
    fn nested_undo_restores_a_split_then_collapse() {
        // A compound: split an edge, collapse the new vertex onto a neighbour, then take both
        // back last-in first-out.
        let mut m = fixtures::kuhn_grid(2);
        let src = Isotropic::new(0.5).unwrap();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        let before = snapshot(&m);
        let mut undone = 0;
        for [a, b] in m.edges() {
            let split = crate::ops::split_edge(&m, a, b, 0.5).unwrap();
            let (applied, u1) = split.apply_undoable(&mut m, &mut field);
            let n = applied.verts[0];
            let Some(c) = valid_collapse(&m, &field, n) else {
                u1.undo(&mut m, &mut field);
                continue;
            };
            let (_, u2) = c.apply_undoable(&mut m, &mut field);
            u2.undo(&mut m, &mut field);
            u1.undo(&mut m, &mut field);
            assert!(m.check().is_empty(), "{a}-{b}: {:?}", m.check());
            assert_eq!(snapshot(&m), before, "{a}-{b}");
            undone += 1;
        }
        assert!(undone > 10, "{undone}");
    }

    #[test]
    fn every_new_edge_is_measured_and_the_rules_name_their_veto() {
        let m = fixtures::kuhn_grid(2);
        let src = Isotropic::new(0.5).unwrap();
        let field = MeshMetric::new(&src, &m).unwrap();
        // A swap creates edges between old vertices only; they are measured all the same.
        let s = m
            .edges()
            .into_iter()
            .find_map(|[a, b]| best_edge_swap(&m, &field, a, b).ok())
            .unwrap();
        let e = s.cavity.evaluate(&m, &field);
        assert!(e.max_length > 0.0 && e.min_length.is_finite(), "{e:?}");
        assert_eq!(e.worst_quality_before, s.worst_before);
        let strict = Rules {
            flat: 1e-6,
            max_length: e.max_length * 0.99,
            quality: QualityRule::Floor(0.0),
        };
        assert_eq!(e.judge(&strict), Err(Veto::TooLong));
        let no_drop = Rules {
            max_length: f64::INFINITY,
            quality: QualityRule::NoDrop,
            ..strict
        };
        if e.worst_quality < e.worst_quality_before {
            assert_eq!(e.judge(&no_drop), Err(Veto::QualityDrop));
        } else {
            assert_eq!(e.judge(&no_drop), Ok(()));
        }
        // Every new tet of the swap lies below this flat threshold, and so does a removed
        // one: the swap is refused as flat exactly when it does not beat the removed worst.
        let flat = Rules {
            flat: 2.0,
            quality: QualityRule::Floor(0.0),
            ..no_drop
        };
        if e.worst_quality < e.worst_quality_before {
            assert_eq!(e.judge(&flat), Err(Veto::Flat));
        } else {
            assert_eq!(e.judge(&flat), Ok(()));
        }
    }

    #[test]
    fn a_flat_tet_may_be_replaced_by_less_flat_ones_but_no_tet_may_be_made_flat() {
        let e = |worst_quality: f64, worst_quality_before: f64| Evaluation {
            min_volume: 1e-12,
            worst_quality,
            worst_quality_before,
            max_length: 1.0,
            min_length: 1.0,
            classification_ok: true,
            required_ok: true,
            slit_ok: true,
        };
        for quality in [
            QualityRule::Improve,
            QualityRule::NoDrop,
            QualityRule::Floor(0.02),
        ] {
            let rules = Rules {
                flat: 1e-6,
                max_length: 2.0,
                quality,
            };
            // Below the threshold, but better than the flat tet it replaces.
            assert_eq!(e(1e-7, 1e-9).judge(&rules), Ok(()), "{quality:?}");
            // Below the threshold where nothing was that flat.
            assert_eq!(e(1e-7, 1e-5).judge(&rules), Err(Veto::Flat), "{quality:?}");
            assert_eq!(e(1e-7, 0.5).judge(&rules), Err(Veto::Flat), "{quality:?}");
            // Flatter than the flat tet it replaces.
            assert_eq!(e(1e-10, 1e-9).judge(&rules), Err(Veto::Flat), "{quality:?}");
        }
    }
}
