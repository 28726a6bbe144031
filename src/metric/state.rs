use super::{edge_length, Metric, MetricSource, SizeSpot, SizeSpots, SourceError};
use crate::mesh::{Mesh, TetId, VertId};
use crate::quality::eta;
use glam::DVec3;

/// The metric at every vertex of a mesh, with the source that gives new vertices theirs.
///
/// Invariant: `len() >= mesh.vert_capacity()` for the mesh it was built for, kept by
/// [`MeshMetric::set`] whenever a vertex is added (the cavity does it at apply, the one
/// place metrics are transferred). Aspect ratios are cached for Remark 3's choice, and each
/// tet's η' under the tet's birth ([`MeshMetric::tet_quality`]): it holds while the tet's
/// vertices keep their positions and metrics, which change only through a cavity, which
/// rebuilds every tet around a vertex it moves, or [`MeshMetric::add_spots`], which renews
/// every tet around a vertex it gives a finer metric.
pub struct MeshMetric<'s> {
    source: &'s dyn MetricSource,
    metrics: Vec<Metric>,
    aspect: Vec<f64>,
    /// Per tet slot: (the tet's birth, its η'); birth 0 for none.
    tet_q: Vec<(u64, f64)>,
    /// Sizes asked at places after the fact ([`MeshMetric::add_spots`]): every vertex's
    /// metric, and every new one's, is intersected with them.
    spots: SizeSpots,
    /// The open undo log, if any (see [`MeshMetric::open_journal`]): the changes of every
    /// open journal, outermost first.
    journal: crate::mesh::NestedLog<FieldChange>,
}

/// One change to a [`MeshMetric`], with what it overwrote.
#[derive(Clone, Debug)]
enum FieldChange {
    /// The metric arrays grew from this length.
    Grown(usize),
    /// Vertex `i`'s metric and aspect ratio were these.
    Metric(u32, Metric, f64),
    /// The η' cache grew from this length.
    TetsGrown(usize),
    /// Tet slot `i`'s cached (birth, η') was this.
    TetQuality(u32, (u64, f64)),
}

/// The changes made to a [`MeshMetric`] while its journal was open, to take back with
/// [`MeshMetric::roll_back`] (the field's half of [`crate::mesh::Journal`]).
#[derive(Clone, Debug, Default)]
pub struct FieldJournal {
    changes: Vec<FieldChange>,
    /// How many journals were open around it when it was closed.
    depth: usize,
}

impl<'s> MeshMetric<'s> {
    /// Evaluate `source` at every vertex of `mesh`.
    pub fn new(source: &'s dyn MetricSource, mesh: &Mesh) -> Result<Self, SourceError> {
        use rayon::prelude::*;
        let metrics = source.vertex_metrics(mesh)?;
        let aspect = crate::quality::aspect_ratios(&metrics);
        let mut field = MeshMetric {
            source,
            metrics,
            aspect,
            tet_q: Vec::new(),
            spots: SizeSpots::default(),
            journal: Default::default(),
        };
        field.tet_q = (0..mesh.tet_capacity())
            .into_par_iter()
            .map(|i| {
                let t = TetId::from_idx(i);
                if mesh.is_tet_alive(t) {
                    (mesh.tet_handle(t).birth, field.quality(mesh, mesh.tet(t)))
                } else {
                    (0, 0.0)
                }
            })
            .collect();
        Ok(field)
    }
    /// The source.
    pub fn source(&self) -> &'s dyn MetricSource {
        self.source
    }
    /// Metric at vertex `v`.
    #[inline]
    pub fn at(&self, v: VertId) -> &Metric {
        &self.metrics[v.idx()]
    }
    /// All metrics, indexed by vertex id.
    pub fn all(&self) -> &[Metric] {
        &self.metrics
    }
    /// Number of slots.
    pub fn len(&self) -> usize {
        self.metrics.len()
    }
    /// Whether there are no slots.
    pub fn is_empty(&self) -> bool {
        self.metrics.is_empty()
    }
    /// The metric a vertex at physical `x` created from `parents` (vertex, weight) would get:
    /// the source's, intersected with the spots' sizes ([`MeshMetric::add_spots`]).
    pub fn for_new_vertex(&self, x: DVec3, parents: &[(VertId, f64)]) -> Metric {
        let p: Vec<(Metric, f64)> = parents
            .iter()
            .map(|(v, w)| (self.metrics[v.idx()], *w))
            .collect();
        let m = self.source.new_vertex(x, &p);
        if self.spots.is_empty() {
            m
        } else {
            self.spots.bound(x, m)
        }
    }

    /// The spots given so far ([`MeshMetric::add_spots`]).
    pub fn spots(&self) -> &SizeSpots {
        &self.spots
    }

    /// Ask the sizes of `spots` from now on: every live vertex of `mesh` whose metric they
    /// make finer gets the intersection ([`SizeSpots::bound`]), and every tet around such a
    /// vertex is renewed ([`Mesh::renew_tet`]: what was refused around it may be tried
    /// again) with its η' measured anew. New vertices take the spots' sizes too
    /// ([`MeshMetric::for_new_vertex`]). Returns how many vertices changed. Outside any
    /// journal (the cavity's trials are over).
    pub fn add_spots(&mut self, mesh: &mut Mesh, spots: &[SizeSpot]) -> usize {
        use rayon::prelude::*;
        let mut added = SizeSpots::default();
        for s in spots {
            added.push(*s);
            self.spots.push(*s);
        }
        if added.is_empty() {
            return 0;
        }
        let changed: Vec<(VertId, Metric)> = mesh
            .verts()
            .collect::<Vec<_>>()
            .par_iter()
            .filter_map(|&v| {
                let m = self.metrics[v.idx()];
                let b = added.bound(mesh.coord(v), m);
                (b != m).then_some((v, b))
            })
            .collect();
        let mut tets = Vec::new();
        for (v, m) in &changed {
            self.set(*v, *m);
            tets.extend_from_slice(mesh.vert_tets(*v));
        }
        tets.sort_unstable();
        tets.dedup();
        for t in tets {
            mesh.renew_tet(t);
            self.remember_tet(mesh, t);
        }
        changed.len()
    }
    /// Store the metric of vertex `v` (growing the arrays as needed).
    pub fn set(&mut self, v: VertId, m: Metric) {
        if v.idx() >= self.metrics.len() {
            self.record(FieldChange::Grown(self.metrics.len()));
            self.metrics.resize(v.idx() + 1, Metric::IDENTITY);
            self.aspect.resize(v.idx() + 1, 1.0);
        }
        self.record(FieldChange::Metric(
            v.0,
            self.metrics[v.idx()],
            self.aspect[v.idx()],
        ));
        self.metrics[v.idx()] = m;
        self.aspect[v.idx()] = m.aspect_ratio();
    }
    /// Metric length (eq. 6) of edge `ab` of `mesh`.
    #[inline]
    pub fn length(&self, mesh: &Mesh, a: VertId, b: VertId) -> f64 {
        edge_length(mesh.coord(a), mesh.coord(b), self.at(a), self.at(b))
    }
    /// Cached aspect ratio of the metric at vertex `v`.
    #[inline]
    pub fn aspect(&self, v: VertId) -> f64 {
        self.aspect[v.idx()]
    }
    /// η' (eq. 10, signed) of a tet at positions `pos` whose vertex metrics are `metrics`
    /// with aspect ratios `aspect`, using the metric of the highest aspect ratio (Remark 3).
    pub fn quality_of(pos: [DVec3; 4], metrics: [&Metric; 4], aspect: [f64; 4]) -> f64 {
        eta(pos, metrics, aspect)
    }
    /// η' (signed) of live tet `t` of `mesh`: the value stored when the tet was made (see
    /// [`MeshMetric::remember_tet`]) if it is this tet's, else computed. O(1) when stored.
    #[inline]
    pub fn tet_quality(&self, mesh: &Mesh, t: TetId) -> f64 {
        match self.tet_q.get(t.idx()) {
            Some(&(birth, q)) if birth == mesh.tet_handle(t).birth => {
                debug_assert_eq!(
                    q.to_bits(),
                    self.quality(mesh, mesh.tet(t)).to_bits(),
                    "the stored η' of {t:?} is stale: a vertex moved or changed its metric \
                     outside a cavity"
                );
                q
            }
            _ => self.quality(mesh, mesh.tet(t)),
        }
    }
    /// Store the η' of live tet `t` of `mesh` under its birth (the cavity does it for every
    /// tet it adds).
    pub fn remember_tet(&mut self, mesh: &Mesh, t: TetId) {
        let q = self.quality(mesh, mesh.tet(t));
        self.store_tet_quality(t, mesh.tet_handle(t).birth, q);
    }
    /// Store `q` as the η' of live tet `t` of `mesh` under its birth: the value a cavity's
    /// evaluation measured for it, from the same positions and metrics (debug builds check
    /// it against a fresh measurement).
    pub fn remember_tet_quality(&mut self, mesh: &Mesh, t: TetId, q: f64) {
        debug_assert_eq!(
            q.to_bits(),
            self.quality(mesh, mesh.tet(t)).to_bits(),
            "the η' a cavity measured for {t:?} is not the tet's"
        );
        self.store_tet_quality(t, mesh.tet_handle(t).birth, q);
    }
    fn store_tet_quality(&mut self, t: TetId, birth: u64, q: f64) {
        if t.idx() >= self.tet_q.len() {
            self.record(FieldChange::TetsGrown(self.tet_q.len()));
            self.tet_q.resize(t.idx() + 1, (0, 0.0));
        }
        self.record(FieldChange::TetQuality(t.0, self.tet_q[t.idx()]));
        self.tet_q[t.idx()] = (birth, q);
    }
    /// Every stored figure as bits (metrics, aspect ratios, η' cache, with the arrays'
    /// lengths): for tests that a roll-back is exact.
    #[cfg(test)]
    pub(crate) fn exact_state(&self) -> Vec<u64> {
        let mut out = vec![self.metrics.len() as u64, self.tet_q.len() as u64];
        out.extend(self.metrics.iter().flat_map(|m| m.0.map(f64::to_bits)));
        out.extend(self.aspect.iter().map(|a| a.to_bits()));
        out.extend(self.tet_q.iter().flat_map(|(b, q)| [*b, q.to_bits()]));
        out
    }
    /// Record `c` if a journal is open.
    #[inline]
    fn record(&mut self, c: FieldChange) {
        self.journal.push(c);
    }
    /// Start recording every change (metrics set, η' stored), as [`Mesh::open_journal`]
    /// does for the mesh, inside the journals already open, if any.
    pub fn open_journal(&mut self) {
        self.journal.open();
    }
    /// Stop recording into the innermost open journal and return what it recorded; the
    /// journals around it keep those changes. Panics if no journal is open.
    pub fn close_journal(&mut self) -> FieldJournal {
        let (changes, depth) = self.journal.close("metric");
        FieldJournal { changes, depth }
    }
    /// Take back every change of `journal`, newest first: the field is then exactly as it
    /// was when the journal was opened. Last-in first-out, as [`Mesh::roll_back`].
    pub fn roll_back(&mut self, journal: FieldJournal) {
        self.journal
            .take_back(journal.changes.len(), journal.depth, "metric");
        for c in journal.changes.into_iter().rev() {
            match c {
                FieldChange::Grown(n) => {
                    self.metrics.truncate(n);
                    self.aspect.truncate(n);
                }
                FieldChange::Metric(i, m, a) => {
                    self.metrics[i as usize] = m;
                    self.aspect[i as usize] = a;
                }
                FieldChange::TetsGrown(n) => self.tet_q.truncate(n),
                FieldChange::TetQuality(i, old) => self.tet_q[i as usize] = old,
            }
        }
    }
    /// Follow a renumbering of the mesh ([`Mesh::compact`], [`Mesh::reorder_for_locality`]):
    /// every slot moves to its new id, dead ones are dropped.
    pub fn remap(&mut self, map: &crate::mesh::Compaction) {
        let nv = map.verts.iter().flatten().count();
        let nt = map.tets.iter().flatten().count();
        let mut metrics = vec![Metric::IDENTITY; nv];
        let mut aspect = vec![1.0; nv];
        for (old, new) in map.verts.iter().enumerate() {
            if let (Some(new), Some(m)) = (new, self.metrics.get(old)) {
                metrics[new.idx()] = *m;
                aspect[new.idx()] = self.aspect[old];
            }
        }
        let mut tet_q = vec![(0, 0.0); nt];
        for (old, new) in map.tets.iter().enumerate() {
            if let (Some(new), Some(q)) = (new, self.tet_q.get(old)) {
                tet_q[new.idx()] = *q;
            }
        }
        self.metrics = metrics;
        self.aspect = aspect;
        self.tet_q = tet_q;
    }
    /// η' (signed) of the tet `verts` of `mesh`.
    pub fn quality(&self, mesh: &Mesh, verts: [VertId; 4]) -> f64 {
        eta(
            verts.map(|v| mesh.coord(v)),
            verts.map(|v| &self.metrics[v.idx()]),
            verts.map(|v| self.aspect[v.idx()]),
        )
    }
}
