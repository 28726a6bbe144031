//! Coarsening (seed §3.2, Figs. 15, 18 and 19): eliminate edges shorter than `L_low` in
//! metric space by collapsing, for each vertex of a dynamic list, its shortest edge with the
//! vertex removed; where that would create an edge longer than the cap the vertex is
//! relocated instead, and where it would create a flat or inverted tet a merge at a point of
//! the edge or a swap-then-collapse compound (Fig. 13) is tried. Vertices are taken
//! "topologically every other one" (Figs. 18-19): after a change, the neighbours are tagged
//! *not collapsible* for the rest of the sweep.
//!
//! **Rounds, in parallel.** A sweep works through the list in rounds. A round takes, in list
//! order, the vertices whose closed neighbourhoods (the vertex and its neighbours) are
//! disjoint from those of the vertices taken before it, among the first [`ROUND_SCAN`]
//! waiting; the others wait for the next round. What each taken vertex's processing decides
//! (Fig. 15 lines 13-29: its shortest edge, the relocation and merge fallbacks, its other
//! short edges) only reads the mesh, within the vertex's region (the tets around it and its
//! neighbours), and is found for the whole round on the rayon pool; the decisions are then
//! applied in list order on the calling thread, where the one fallback that changes the mesh
//! to try it (the swap before a collapse, applied and undone) runs too. A decision is applied
//! only if no tet of its region was added or removed since the round began
//! ([`Mesh::star_stamp`] of the vertex and its neighbours); one that an earlier application
//! made stale is judged again in the next round (at 8743a77, 0.8 % of judgements on the
//! seed's 4.1; requiring disjoint regions outright instead cost 15 % of an `iso:0.025` run
//! in marking them). Which vertices a round takes and which decisions go stale depend only
//! on the mesh and the list, so the result does not depend on the number of threads
//! (tested). Taken vertices are never neighbours, and a change tags its neighbours not
//! collapsible until the sweep ends: the seed's order.
//!
//! **No refusal is judged twice.** A refused vertex is processed again only after a change
//! beside it (a neighbour collapsed or moved) has tagged it unprocessed, and that change
//! rebuilt tets of its region, which is all its processing reads: so the same judgement is
//! never repeated within a run. Remembering refusals across runs (per vertex, until a tet of
//! its region changes) was measured and dropped: on the seed's 4.1 at 86f9fac, 142 of
//! 12,926 vertices of the closing coarsening were skipped, and since a new run tries each
//! vertex's fallbacks again, skipping them lowered the share of tets with η' > 0.1 from
//! 52.0 % to 51.3 %.
//!
//! The dynamic list holds [`VertHandle`]s, so an entry whose vertex was collapsed never comes
//! to mean the vertex that later reuses its slot. Tags are per vertex slot and O(1).
//! Deterministic: the list is in the order of the given short edges, and every choice breaks
//! ties by vertex ids.

use crate::cavity::{Cavity, QualityRule, Rules, Veto, VetoCounts, V};
use crate::mesh::{Mesh, VertHandle, VertId};
use crate::metric::MeshMetric;
use crate::ops::{
    best_edge_swap, collapse_edge, collapse_edge_to, collapse_edge_within, relocate_vertex,
    split_parameter, RelocateGoal,
};
use crate::rounds::{mark_closed_neighbourhood, push_front};
use cadapt_geometry::GeometricModel;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::VecDeque;

/// Limits of one coarsening run, in metric space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoarsenRules {
    /// An edge shorter than this is short.
    pub l_low: f64,
    /// No new edge may be longer than this (`L'_max`).
    pub l_cap: f64,
    /// Shape rule for every modification (Fig. 6: may drop in the first stage, not inside
    /// the refinement loop).
    pub quality: QualityRule,
    /// A tet with η' below this counts as flat.
    pub flat: f64,
}

impl CoarsenRules {
    fn cavity_rules(&self) -> Rules {
        Rules {
            flat: self.flat,
            max_length: self.l_cap,
            quality: self.quality,
        }
    }
}

/// What a coarsening run did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct CoarsenStats {
    /// Vertices put in the dynamic list.
    pub listed: usize,
    /// Collapses evaluated (shortest edges tried).
    pub collapses_evaluated: usize,
    /// Edge collapses applied.
    pub collapses: usize,
    /// Swap-then-collapse compounds applied.
    pub swap_collapses: usize,
    /// Interior edges merged at a point between their ends ([`collapse_edge_to`]), where
    /// keeping either end would invert or flatten a tet.
    pub point_merges: usize,
    /// Relocations applied.
    pub relocations: usize,
    /// Sweeps over the list (Fig. 18's outer loop).
    pub sweeps: usize,
    /// Rounds of vertices judged together (see the module documentation).
    pub rounds: usize,
    /// Rounds of at least `MIN_PARALLEL` (8) vertices, whose judging runs on the thread
    /// pool when it has more than one thread (the count does not depend on it).
    pub parallel_rounds: usize,
    /// Vertices processed (judged).
    pub processed: usize,
    /// Judgements dropped because an earlier application in their round changed their
    /// region (the vertex is judged again in the next round).
    pub stale: usize,
    /// Refusals by reason.
    pub vetoes: VetoCounts,
}

impl CoarsenStats {
    /// Vertices the run removed: collapses, swap-collapses and point merges.
    pub fn vertices_removed(&self) -> usize {
        self.collapses + self.swap_collapses + self.point_merges
    }

    /// Add every count of `other`.
    pub fn merge(&mut self, other: &CoarsenStats) {
        self.listed += other.listed;
        self.collapses_evaluated += other.collapses_evaluated;
        self.collapses += other.collapses;
        self.swap_collapses += other.swap_collapses;
        self.point_merges += other.point_merges;
        self.relocations += other.relocations;
        self.sweeps += other.sweeps;
        self.rounds += other.rounds;
        self.parallel_rounds += other.parallel_rounds;
        self.processed += other.processed;
        self.stale += other.stale;
        self.vetoes.merge(&other.vetoes);
    }

    /// Count what processing one vertex counted (`collapses_evaluated`, `processed`,
    /// vetoes).
    fn absorb(&mut self, judged: &CoarsenStats) {
        self.collapses_evaluated += judged.collapses_evaluated;
        self.processed += judged.processed;
        self.vetoes.merge(&judged.vetoes);
    }
}

const IN_LIST: u8 = 1;
const PROCESSED: u8 = 2;
const NOT_COLLAPSIBLE: u8 = 4;

/// Fallbacks are tried once per vertex and run: relocation (which does not remove the vertex,
/// so neighbours could otherwise re-tag each other forever), swap-collapse (whose cost is
/// tens of evaluations) and merge at a point (three evaluations; retried at every sweep it
/// cost the shock case 2.0 s of coarsening for 0.1 points more of edges in [0.7, 1.5] and
/// 0.7 points more of tets with η' > 0.1, measured at 5032ac8).
const TRIED_RELOCATION: u8 = 1;
const TRIED_SWAP: u8 = 2;
const TRIED_MERGE: u8 = 4;

/// Candidate edges swapped before a collapse: those of the face the removed vertex leaves in
/// the worst tet (the flat element's analysis, seed §3.2 and its ref. [26]).
const MAX_PRE_SWAPS: usize = 3;

/// A round takes at most this many vertices, among at most [`ROUND_SCAN`] waiting ones
/// (constants: which vertices a round takes must not depend on the number of threads).
const ROUND_TAKE: usize = 512;
/// Waiting vertices a round looks at, from the front of the sweep's queue.
pub const ROUND_SCAN: usize = 4096;
/// Fewer taken vertices than this are judged on the calling thread.
const MIN_PARALLEL: usize = 8;

/// What applying a decision does to the list and the tags.
enum Outcome {
    /// Its shortest edge is not short any more: it leaves the list.
    NotShort,
    /// Collapsed (possibly after a swap): it is gone.
    Collapsed { keep: VertId },
    /// Moved.
    Relocated,
    /// Nothing could be done.
    Refused,
}

/// The kind of an applied modification, for the counts.
#[derive(Clone, Copy)]
enum Kind {
    Collapse,
    PointMerge,
    Relocation,
}

/// What the read-only part of processing one vertex found.
enum Decision {
    /// No short edge left.
    NotShort,
    /// Apply this cavity.
    Apply {
        cavity: Box<Cavity>,
        kind: Kind,
        keep: Option<VertId>,
    },
    /// Try the swap before collapsing `(v, w)` (it changes the mesh, so the caller does it),
    /// then the vertex's other short edges.
    SwapFirst {
        w: VertId,
        swaps: Vec<[VertId; 2]>,
        others: Vec<VertId>,
    },
    /// Refused.
    Refused,
}

/// The read-only part of processing vertices (Fig. 15 lines 13-29), on a mesh that does not
/// change while it works.
struct Judge<'a, 's> {
    mesh: &'a Mesh,
    field: &'a MeshMetric<'s>,
    model: &'a dyn GeometricModel,
    rules: CoarsenRules,
    tried: &'a [u8],
}

/// What judging one vertex found: the decision, the fallbacks it tried (to tag), counts,
/// and the vertex's neighbours before any change (to tag after one).
struct Judged {
    decision: Decision,
    tried: u8,
    stats: CoarsenStats,
    nbrs: Vec<VertId>,
}

impl Judge<'_, '_> {
    /// The edges from `v` to its neighbours `nbrs` shorter than `L_low` in metric space,
    /// shortest first (ties to the lower id).
    fn short_edges(&self, v: VertId, nbrs: &[VertId]) -> Vec<(VertId, f64)> {
        let mut out: Vec<(VertId, f64)> = nbrs
            .iter()
            .map(|&w| (w, self.field.length(self.mesh, v, w)))
            .filter(|(_, l)| *l < self.rules.l_low)
            .collect();
        out.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        out
    }

    /// The collapse of `v` into `w` if the rules allow it: the cheap rules (classification,
    /// volumes, the new edges' lengths) before the link condition and the cells are built,
    /// η' last.
    fn collapse(&self, v: VertId, w: VertId, stats: &mut CoarsenStats) -> Result<Cavity, Veto> {
        stats.collapses_evaluated += 1;
        let cavity = collapse_edge_within(self.mesh, self.field, v, w, self.rules.l_cap)?;
        cavity.assess_measured(self.mesh, self.field, &self.rules.cavity_rules())?;
        Ok(cavity)
    }

    /// Fig. 15 lines 13-29 for one vertex, up to what changes the mesh: its shortest edge,
    /// with the seed's fallbacks (relocation for a long edge; for a flat or inverted tet a
    /// merge at a point of the edge, then the swap-collapse, which the caller tries). Where
    /// those fail too, the vertex's other short edges are tried in increasing length, as
    /// refine does: the seed's argument for the shortest edge (Fig. 16) says it succeeds most
    /// often, not that the others cannot.
    fn process(&self, v: VertId) -> Judged {
        let nbrs = self.mesh.vert_neighbours(v);
        let mut stats = CoarsenStats {
            processed: 1,
            ..Default::default()
        };
        let mut tried = 0u8;
        let decision = self.decide(v, &nbrs, &mut tried, &mut stats);
        Judged {
            decision,
            tried,
            stats,
            nbrs,
        }
    }

    fn decide(
        &self,
        v: VertId,
        nbrs: &[VertId],
        tried: &mut u8,
        stats: &mut CoarsenStats,
    ) -> Decision {
        let short = self.short_edges(v, nbrs);
        let Some(&(w, l)) = short.first() else {
            return Decision::NotShort;
        };
        match self.collapse(v, w, stats) {
            Ok(cavity) => {
                return Decision::Apply {
                    cavity: Box::new(cavity),
                    kind: Kind::Collapse,
                    keep: Some(w),
                }
            }
            Err(veto) => {
                stats.vetoes.add(veto);
                match veto {
                    Veto::TooLong => {
                        if let Some(c) = self.relocate(v, l, tried, stats) {
                            return Decision::Apply {
                                cavity: Box::new(c),
                                kind: Kind::Relocation,
                                keep: None,
                            };
                        }
                    }
                    Veto::Inverted | Veto::Flat => {
                        if let Some(c) = self.merge_at_point(v, w, tried, stats) {
                            return Decision::Apply {
                                cavity: Box::new(c),
                                kind: Kind::PointMerge,
                                keep: Some(w),
                            };
                        }
                        if self.tried[v.idx()] & TRIED_SWAP == 0 {
                            *tried |= TRIED_SWAP;
                            let swaps = self.swaps_before_collapse(v, w);
                            if !swaps.is_empty() {
                                return Decision::SwapFirst {
                                    w,
                                    swaps,
                                    others: short[1..].iter().map(|(u, _)| *u).collect(),
                                };
                            }
                        }
                    }
                    _ => {}
                }
            }
        }
        self.other_edges(v, short[1..].iter().map(|(u, _)| *u), stats)
    }

    /// The collapse of `v` into the first of `others` (in order) that the rules allow.
    fn other_edges(
        &self,
        v: VertId,
        others: impl IntoIterator<Item = VertId>,
        stats: &mut CoarsenStats,
    ) -> Decision {
        for u in others {
            match self.collapse(v, u, stats) {
                Ok(cavity) => {
                    return Decision::Apply {
                        cavity: Box::new(cavity),
                        kind: Kind::Collapse,
                        keep: Some(u),
                    }
                }
                Err(veto) => stats.vetoes.add(veto),
            }
        }
        Decision::Refused
    }

    /// Merge the interior edge `(v, w)` at a point between its ends, where keeping either end
    /// would invert or flatten a tet: the metric mid-point (eq. 16) and the quarter points are
    /// assessed, and the best worst η' that passes the rules is chosen. `v` is removed.
    fn merge_at_point(
        &self,
        v: VertId,
        w: VertId,
        tried: &mut u8,
        stats: &mut CoarsenStats,
    ) -> Option<Cavity> {
        let interior = |x: VertId| self.mesh.vert_class(x).is_some_and(|e| e.dim == 3);
        if !interior(v) || !interior(w) || self.tried[v.idx()] & TRIED_MERGE != 0 {
            return None;
        }
        *tried |= TRIED_MERGE;
        let rules = self.rules.cavity_rules();
        let (a, b) = (self.mesh.coord(v), self.mesh.coord(w));
        let mid = split_parameter(self.mesh, self.field, v, w);
        let mut best: Option<(f64, Cavity)> = None;
        for s in [mid, 0.25, 0.75] {
            stats.collapses_evaluated += 1;
            // Only a point better than the best so far matters: one at most as good is
            // refused at its first new tet that shows it.
            let bound = best.as_ref().map_or(f64::NEG_INFINITY, |(q, _)| *q);
            let found = collapse_edge_to(self.mesh, v, w, a + (b - a) * s).and_then(|c| {
                c.assess_above(self.mesh, self.field, &rules, bound)
                    .map(|e| (e, c))
            });
            match found {
                Ok((e, c)) => {
                    if best.as_ref().is_none_or(|(q, _)| e.worst_quality > *q) {
                        best = Some((e.worst_quality, c));
                    }
                }
                Err(veto) => stats.vetoes.add(veto),
            }
        }
        best.map(|(_, c)| c)
    }

    /// Relocate `v` so its shortest edge (now `l`) gets longer, within the rules.
    fn relocate(
        &self,
        v: VertId,
        l: f64,
        tried: &mut u8,
        stats: &mut CoarsenStats,
    ) -> Option<Cavity> {
        if self.tried[v.idx()] & TRIED_RELOCATION != 0 {
            return None;
        }
        *tried |= TRIED_RELOCATION;
        let rules = self.rules.cavity_rules();
        let moved = relocate_vertex(
            self.mesh,
            self.field,
            self.model,
            v,
            RelocateGoal::ShortestEdge,
        )
        .and_then(|c| c.assess(self.mesh, self.field, &rules).map(|e| (c, e)));
        match moved {
            Ok((c, e)) if e.min_length > l => Some(c),
            Ok(_) => None,
            Err(veto) => {
                stats.vetoes.add(veto);
                None
            }
        }
    }
}

impl Judge<'_, '_> {
    /// The swaps worth trying before collapsing `v` into `w` (Fig. 13): the edges of the face
    /// opposite `v` in the tet the collapse would flatten or invert worst (the face `v`
    /// would be pulled through), each kept only if its swap passes the rules and the collapse
    /// after it would invert no tet and pass the rules on shape (flatness, quality).
    /// Read only: a swap changes only the tets around its edge, so `v`'s star after it is its
    /// star now less those, plus the swap's new tets that hold `v`, and what the collapse
    /// makes of it is known without making either. Lengths and topology (the link condition
    /// after the swap) are left to the trial.
    fn swaps_before_collapse(&self, v: VertId, w: VertId) -> Vec<[VertId; 2]> {
        let rules = self.rules.cavity_rules();
        let worst = self
            .mesh
            .vert_tets(v)
            .iter()
            .map(|t| self.mesh.tet(*t))
            .filter(|tv| !tv.contains(&w))
            .map(|tv| {
                let moved = tv.map(|x| if x == v { w } else { x });
                (self.field.quality(self.mesh, moved), tv)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let Some((_, tv)) = worst else {
            return Vec::new();
        };
        let face: Vec<VertId> = tv.iter().copied().filter(|x| *x != v).collect();
        let candidates = [[face[0], face[1]], [face[1], face[2]], [face[0], face[2]]];
        debug_assert_eq!(candidates.len(), MAX_PRE_SWAPS);
        let to = self.mesh.coord(w);
        let inverts = |tv: [VertId; 4]| {
            let p = tv.map(|x| if x == v { to } else { self.mesh.coord(x) });
            crate::mesh::signed_volume(p) <= 0.0
        };
        candidates
            .into_iter()
            .filter(|&[a, b]| {
                let Ok(swap) = best_edge_swap(self.mesh, self.field, a, b) else {
                    return false;
                };
                if swap.cavity.assess(self.mesh, self.field, &rules).is_err() {
                    return false;
                }
                let ring = &swap.cavity.remove_tets;
                let kept = self
                    .mesh
                    .vert_tets(v)
                    .iter()
                    .filter(|t| !ring.contains(t))
                    .map(|t| (self.mesh.tet(*t), self.field.tet_quality(self.mesh, *t)));
                let made = swap.cavity.add_tets.iter().filter_map(|(tv, _)| {
                    let tv = tv.map(|x| match x {
                        V::Old(x) => Some(x),
                        V::New(_) => None,
                    });
                    let tv = [tv[0]?, tv[1]?, tv[2]?, tv[3]?];
                    tv.contains(&v)
                        .then(|| (tv, self.field.quality(self.mesh, tv)))
                });
                // The collapse after the swap: v's star then, and what it becomes.
                let star: Vec<([VertId; 4], f64)> = kept.chain(made).collect();
                let before = star.iter().map(|s| s.1).fold(f64::INFINITY, f64::min);
                let mut after = f64::INFINITY;
                for (tv, _) in &star {
                    if tv.contains(&w) {
                        continue;
                    }
                    if inverts(*tv) {
                        return false;
                    }
                    let moved = tv.map(|x| if x == v { w } else { x });
                    after = after.min(self.field.quality(self.mesh, moved));
                }
                after >= rules.flat_limit(before) && rules.quality.allows(after, before)
            })
            .collect()
    }
}

struct Coarsener<'a, 'm, 's> {
    mesh: &'a mut Mesh,
    field: &'a mut MeshMetric<'s>,
    model: &'m dyn GeometricModel,
    rules: CoarsenRules,
    tags: Vec<u8>,
    tried: Vec<u8>,
    list: Vec<VertHandle>,
    stats: CoarsenStats,
    status: Option<&'a crate::progress::Status>,
}

/// Coarsen around `short_edges` (Fig. 15 with Figs. 18-19's order, in rounds). Every applied
/// modification
/// passed [`crate::cavity::Evaluation::judge`] under `rules`, so no tet is inverted, none
/// falls below `rules.flat` unless it replaces a flatter one, no new edge exceeds
/// `rules.l_cap`, and shape follows `rules.quality`. Terminates: every sweep processes at
/// least one vertex, collapses remove vertices and relocations are capped per vertex. Cost:
/// O(local) per evaluation. The result does not depend on the number of threads.
pub fn coarsen(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    model: &dyn GeometricModel,
    short_edges: &[[VertId; 2]],
    rules: &CoarsenRules,
    status: Option<&crate::progress::Status>,
) -> CoarsenStats {
    let cap = mesh.vert_capacity();
    let mut c = Coarsener {
        mesh,
        field,
        model,
        rules: *rules,
        tags: vec![0; cap],
        tried: vec![0; cap],
        list: Vec::new(),
        stats: CoarsenStats::default(),
        status,
    };
    // Fig. 15 lines 1-9.
    for e in short_edges {
        for &v in e {
            if c.mesh.is_vert_alive(v) && c.tags[v.idx()] & IN_LIST == 0 {
                c.tags[v.idx()] |= IN_LIST;
                c.list.push(c.mesh.vert_handle(v));
            }
        }
    }
    c.stats.listed = c.list.len();
    c.run();
    c.stats
}

impl Coarsener<'_, '_, '_> {
    fn waiting(&self, h: &VertHandle) -> bool {
        self.mesh.resolve_vert(*h).is_some()
            && self.tags[h.id.idx()] & (IN_LIST | PROCESSED) == IN_LIST
    }

    /// Fig. 18, in rounds.
    fn run(&mut self) {
        let mut touched: Vec<VertId> = Vec::new();
        // Per vertex, the last round in which it was in a taken vertex's region.
        let mut taken_in: Vec<u32> = Vec::new();
        let mut round = 0u32;
        loop {
            self.list.retain(|h| {
                self.mesh.resolve_vert(*h).is_some() && self.tags[h.id.idx()] & IN_LIST != 0
            });
            // A deque: a round takes from the front and puts back only what it looked at,
            // so it costs O(ROUND_SCAN), not O(queue).
            let mut queue: VecDeque<VertHandle> = self
                .list
                .iter()
                .copied()
                .filter(|h| self.waiting(h))
                .collect();
            if queue.is_empty() {
                break;
            }
            self.stats.sweeps += 1;
            while !queue.is_empty() {
                round += 1;
                taken_in.resize(self.mesh.vert_capacity(), 0);
                let scan = queue.len().min(ROUND_SCAN);
                let mut next = Vec::new();
                let mut taken: Vec<VertHandle> = Vec::new();
                for h in queue.drain(..scan) {
                    if !self.waiting(&h) {
                        continue;
                    }
                    let v = h.id;
                    // Not collapsible until the sweep ends: the next sweep takes it.
                    if self.tags[v.idx()] & NOT_COLLAPSIBLE != 0 {
                        continue;
                    }
                    if taken.len() == ROUND_TAKE {
                        next.push(h);
                        continue;
                    }
                    // Taken vertices have disjoint closed neighbourhoods (they are at least
                    // three edges apart); their regions may still share tets, which the
                    // application below checks.
                    let conflict = self
                        .mesh
                        .vert_tets(v)
                        .iter()
                        .any(|t| self.mesh.tet(*t).iter().any(|u| taken_in[u.idx()] == round));
                    if conflict {
                        next.push(h);
                        continue;
                    }
                    // The judges collect the neighbours themselves.
                    mark_closed_neighbourhood(self.mesh, v, &mut taken_in, round);
                    taken.push(h);
                }
                let judged = if taken.is_empty() {
                    Vec::new()
                } else {
                    self.stats.rounds += 1;
                    self.stats.parallel_rounds += usize::from(taken.len() >= MIN_PARALLEL);
                    self.judge_all(&taken)
                };
                // A decision holds while no tet of the vertex's region has changed: none
                // around it or a neighbour was added or removed since the round began. One
                // that an earlier application made stale waits for the next round, ahead of
                // the rest.
                let began = self.mesh.clock();
                let mut stale = Vec::new();
                for (h, j) in taken.into_iter().zip(judged) {
                    let v = h.id;
                    let unchanged = std::iter::once(v)
                        .chain(j.nbrs.iter().copied())
                        .all(|u| self.mesh.star_stamp(u) <= began);
                    if !unchanged {
                        stale.push(h);
                        continue;
                    }
                    self.stats.absorb(&j.stats);
                    self.tried[v.idx()] |= j.tried;
                    let nbrs = j.nbrs;
                    let outcome = self.finish(v, j.decision);
                    match outcome {
                        Outcome::NotShort => self.tags[v.idx()] &= !IN_LIST,
                        Outcome::Refused => self.tags[v.idx()] |= PROCESSED,
                        Outcome::Collapsed { keep } => {
                            self.tags[v.idx()] = 0;
                            if self.tags[keep.idx()] & IN_LIST == 0 {
                                self.tags[keep.idx()] |= IN_LIST;
                                self.list.push(self.mesh.vert_handle(keep));
                            }
                            self.tag_neighbours(&nbrs, &mut touched);
                        }
                        Outcome::Relocated => {
                            self.tags[v.idx()] |= PROCESSED;
                            self.tag_neighbours(&nbrs, &mut touched);
                        }
                    }
                }
                self.stats.stale += stale.len();
                stale.append(&mut next);
                push_front(&mut queue, stale);
                if let Some(st) = self.status {
                    st.set_tets(self.mesh.n_tets());
                    st.set_work(self.list.len().saturating_sub(queue.len()), self.list.len());
                }
            }
            for v in touched.drain(..) {
                self.tags[v.idx()] &= !NOT_COLLAPSIBLE;
            }
        }
    }

    /// The read-only part of processing each of `taken` (vertices of disjoint closed
    /// neighbourhoods), in parallel; the result does not depend on the number of threads.
    fn judge_all(&self, taken: &[VertHandle]) -> Vec<Judged> {
        let judge = self.judge();
        let part = |h: &VertHandle| judge.process(h.id);
        // Handing a few vertices to the pool costs more than it saves.
        if taken.len() < MIN_PARALLEL || rayon::current_num_threads() == 1 {
            taken.iter().map(part).collect()
        } else {
            taken.par_iter().map(part).collect()
        }
    }

    fn judge(&self) -> Judge<'_, '_> {
        Judge {
            mesh: self.mesh,
            field: self.field,
            model: self.model,
            rules: self.rules,
            tried: &self.tried,
        }
    }

    /// Apply what was decided for `v`, trying the swap-collapse first where asked.
    fn finish(&mut self, v: VertId, decision: Decision) -> Outcome {
        match decision {
            Decision::NotShort => Outcome::NotShort,
            Decision::Refused => Outcome::Refused,
            Decision::Apply { cavity, kind, keep } => self.apply(*cavity, kind, keep),
            Decision::SwapFirst { w, swaps, others } => {
                if self.swap_then_collapse(v, w, &swaps) {
                    self.stats.swap_collapses += 1;
                    return Outcome::Collapsed { keep: w };
                }
                // The trial was undone; the other edges are judged on the mesh as it is.
                let mut stats = CoarsenStats::default();
                let found = self.judge().other_edges(v, others, &mut stats);
                self.stats.absorb(&stats);
                match found {
                    Decision::Apply { cavity, kind, keep } => self.apply(*cavity, kind, keep),
                    _ => Outcome::Refused,
                }
            }
        }
    }

    fn apply(&mut self, cavity: Cavity, kind: Kind, keep: Option<VertId>) -> Outcome {
        // The last cell of a model entity is a count over the whole mesh, which another
        // vertex of the round may have changed: checked again (O(cells of the cavity)).
        if let Err(veto) = crate::ops::check_entities_keep_cells(self.mesh, &cavity) {
            self.stats.vetoes.add(veto);
            return Outcome::Refused;
        }
        cavity.apply(self.mesh, self.field);
        match kind {
            Kind::Collapse => self.stats.collapses += 1,
            Kind::PointMerge => self.stats.point_merges += 1,
            Kind::Relocation => self.stats.relocations += 1,
        }
        match keep {
            Some(keep) => Outcome::Collapsed { keep },
            None => Outcome::Relocated,
        }
    }

    /// Fig. 19 line 2: the neighbours become unprocessed and not collapsible for the rest of
    /// the sweep.
    fn tag_neighbours(&mut self, nbrs: &[VertId], touched: &mut Vec<VertId>) {
        for &w in nbrs {
            if !self.mesh.is_vert_alive(w) {
                continue;
            }
            self.tags[w.idx()] = (self.tags[w.idx()] & !PROCESSED) | NOT_COLLAPSIBLE;
            touched.push(w);
        }
    }

    /// Fig. 13, on the mesh as the judges left it: swap each of `swaps` in turn, then
    /// collapse `v` into `w`; a swap is undone if the collapse still fails.
    fn swap_then_collapse(&mut self, v: VertId, w: VertId, swaps: &[[VertId; 2]]) -> bool {
        let rules = self.rules.cavity_rules();
        for &[a, b] in swaps {
            let Ok(swap) = best_edge_swap(self.mesh, self.field, a, b) else {
                continue;
            };
            if swap.cavity.assess(self.mesh, self.field, &rules).is_err() {
                continue;
            }
            let (_, undo) = swap.cavity.apply_undoable(self.mesh, self.field);
            let collapsed = collapse_edge(self.mesh, v, w)
                .and_then(|c| c.assess(self.mesh, self.field, &rules).map(|_| c));
            match collapsed {
                Ok(c) => {
                    c.apply(self.mesh, self.field);
                    return true;
                }
                Err(_) => undo.undo(self.mesh, self.field),
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures;
    use crate::metric::Isotropic;
    use cadapt_geometry::analytic::AxisBox;

    fn rules() -> CoarsenRules {
        CoarsenRules {
            l_low: 0.5f64.sqrt(),
            l_cap: 2f64.sqrt(),
            quality: QualityRule::Floor(0.02),
            flat: 1e-6,
        }
    }

    fn short_edges(m: &Mesh, field: &MeshMetric) -> Vec<[VertId; 2]> {
        m.edges()
            .iter()
            .copied()
            .filter(|[a, b]| field.length(m, *a, *b) < 0.5f64.sqrt())
            .collect()
    }

    #[test]
    fn a_fine_grid_coarsens_to_a_valid_mesh_without_long_edges() {
        let model = AxisBox::unit();
        let mut m = fixtures::kuhn_grid(6);
        let src = Isotropic::new(0.5).unwrap();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        let short = short_edges(&m, &field);
        assert!(!short.is_empty());
        let rules = rules();
        let (t0, v0) = (m.n_tets(), m.n_verts());
        let s = coarsen(&mut m, &mut field, &model, &short, &rules, None);
        assert!(m.check().is_empty(), "{:?}", m.check());
        assert!(
            s.collapses > 0 && m.n_verts() == v0 - s.vertices_removed(),
            "{s:?}"
        );
        assert!(m.n_tets() < t0 / 2, "{} of {t0} tets left", m.n_tets());
        let longest = m
            .edges()
            .iter()
            .map(|[a, b]| field.length(&m, *a, *b))
            .fold(0.0, f64::max);
        assert!(longest <= rules.l_cap, "{longest}");
        // Deterministic: the same input gives the same mesh.
        let mut m2 = fixtures::kuhn_grid(6);
        let mut f2 = MeshMetric::new(&src, &m2).unwrap();
        let s2 = coarsen(&mut m2, &mut f2, &model, &short, &rules, None);
        assert_eq!(s, s2);
        assert_eq!(m.tet_slots(), m2.tet_slots());
    }

    #[test]
    fn coarsening_does_not_depend_on_the_thread_count() {
        let model = AxisBox::unit();
        let src = Isotropic::new(0.3).unwrap();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut m = fixtures::kuhn_grid(16);
                let mut field = MeshMetric::new(&src, &m).unwrap();
                let short = short_edges(&m, &field);
                let s = coarsen(&mut m, &mut field, &model, &short, &rules(), None);
                (m, s)
            })
        };
        let (a, sa) = run(1);
        // Rounds big enough for the pool, or the threads had nothing to share.
        assert!(
            sa.parallel_rounds > 0 && sa.collapses > 100,
            "{} parallel rounds of {}: {sa:?}",
            sa.parallel_rounds,
            sa.rounds
        );
        assert!(a.check().is_empty(), "{:?}", a.check());
        for threads in [2, 3] {
            let (b, sb) = run(threads);
            assert_eq!(sa, sb, "{threads} threads");
            assert_eq!(a.tet_slots(), b.tet_slots(), "{threads} threads");
            for v in a.verts() {
                assert_eq!(a.coord(v).to_array(), b.coord(v).to_array());
            }
        }
    }
}
