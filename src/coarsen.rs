//! Coarsening (seed §3.2, Figs. 15, 18 and 19): eliminate edges shorter than `L_low` in
//! metric space by collapsing, for each vertex of a dynamic list, its shortest edge with the
//! vertex removed; where that would create an edge longer than the cap the vertex is
//! relocated instead, and where it would create a flat or inverted tet a swap-then-collapse
//! compound (Fig. 13) is tried. Vertices are taken "topologically every other one" (Figs.
//! 18-19): after a change, the neighbours are tagged *not collapsible* for the rest of the
//! sweep, and only vertices next to a tagged one are processed until the sweep ends.
//!
//! The dynamic list holds [`VertHandle`]s, so an entry whose vertex was collapsed never comes
//! to mean the vertex that later reuses its slot. Tags are per vertex slot and O(1).
//! Deterministic: the list is in the order of the given short edges, and every choice breaks
//! ties by vertex ids.

use crate::cavity::{QualityRule, Rules, Veto, VetoCounts};
use crate::mesh::{Mesh, VertHandle, VertId};
use crate::metric::MeshMetric;
use crate::ops::{
    best_edge_swap, collapse_edge, collapse_edge_to, relocate_vertex, split_parameter, RelocateGoal,
};
use cadapt_geometry::GeometricModel;
use serde::Serialize;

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
        self.vetoes.merge(&other.vetoes);
    }
}

const IN_LIST: u8 = 1;
const PROCESSED: u8 = 2;
const NOT_COLLAPSIBLE: u8 = 4;
/// Next to a vertex tagged not collapsible: kept with the tags so Fig. 18's "connected to a
/// tagged vertex" test is O(1).
const NEAR_TAGGED: u8 = 8;

/// Fallbacks are tried once per vertex and run: relocation (which does not remove the vertex,
/// so neighbours could otherwise re-tag each other forever), swap-collapse (whose cost is
/// tens of evaluations) and merge at a point (three evaluations; retried at every sweep it
/// cost the shock case 2.0 s of coarsening for 0.1 points more of edges in [0.7, 1.5] and
/// 0.7 points more of tets with η' > 0.1).
const TRIED_RELOCATION: u8 = 1;
const TRIED_SWAP: u8 = 2;
const TRIED_MERGE: u8 = 4;

/// Candidate edges swapped before a collapse: those of the face the removed vertex leaves in
/// the worst tet (the flat element's analysis, seed §3.2 and its ref. [26]).
const MAX_PRE_SWAPS: usize = 3;

/// What processing one vertex did.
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

struct Coarsener<'a, 'm, 's> {
    mesh: &'a mut Mesh,
    field: &'a mut MeshMetric<'s>,
    model: &'m dyn GeometricModel,
    rules: CoarsenRules,
    tags: Vec<u8>,
    tried: Vec<u8>,
    list: Vec<VertHandle>,
    stats: CoarsenStats,
}

/// Coarsen around `short_edges` (Fig. 15 with Figs. 18-19's order). Every applied
/// modification passed [`crate::cavity::Evaluation::judge`] under `rules`, so no tet is
/// inverted, none falls below `rules.flat` unless it replaces a flatter one, no new edge
/// exceeds `rules.l_cap`, and shape
/// follows `rules.quality`. Terminates: every sweep processes at least one vertex, collapses
/// remove vertices and relocations are capped per vertex. Cost: O(local) per evaluation.
pub fn coarsen(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    model: &dyn GeometricModel,
    short_edges: &[[VertId; 2]],
    rules: &CoarsenRules,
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
    /// Fig. 18.
    fn run(&mut self) {
        let mut touched: Vec<VertId> = Vec::new();
        loop {
            self.list.retain(|h| {
                self.mesh.resolve_vert(*h).is_some() && self.tags[h.id.idx()] & IN_LIST != 0
            });
            if self
                .list
                .iter()
                .all(|h| self.tags[h.id.idx()] & PROCESSED != 0)
            {
                break;
            }
            self.stats.sweeps += 1;
            let mut tagged_any = false;
            for i in 0..self.list.len() {
                let Some(v) = self.mesh.resolve_vert(self.list[i]) else {
                    continue;
                };
                let t = self.tags[v.idx()];
                if t & IN_LIST == 0 || t & PROCESSED != 0 {
                    continue;
                }
                if tagged_any && (t & NOT_COLLAPSIBLE != 0 || t & NEAR_TAGGED == 0) {
                    continue;
                }
                // Fig. 19.
                let nbrs = self.mesh.vert_neighbours(v);
                match self.process(v, &nbrs) {
                    Outcome::NotShort => self.tags[v.idx()] &= !IN_LIST,
                    Outcome::Refused => self.tags[v.idx()] |= PROCESSED,
                    Outcome::Collapsed { keep } => {
                        self.tags[v.idx()] = 0;
                        if self.tags[keep.idx()] & IN_LIST == 0 {
                            self.tags[keep.idx()] |= IN_LIST;
                            self.list.push(self.mesh.vert_handle(keep));
                        }
                        self.tag_neighbours(&nbrs, &mut touched);
                        tagged_any = true;
                    }
                    Outcome::Relocated => {
                        self.tags[v.idx()] |= PROCESSED;
                        self.tag_neighbours(&nbrs, &mut touched);
                        tagged_any = true;
                    }
                }
            }
            for v in touched.drain(..) {
                self.tags[v.idx()] &= !(NOT_COLLAPSIBLE | NEAR_TAGGED);
            }
        }
    }

    /// Fig. 19 line 2: the neighbours become unprocessed and not collapsible, and their own
    /// neighbours are marked as next to a tagged vertex.
    fn tag_neighbours(&mut self, nbrs: &[VertId], touched: &mut Vec<VertId>) {
        for &w in nbrs {
            if !self.mesh.is_vert_alive(w) {
                continue;
            }
            self.tags[w.idx()] = (self.tags[w.idx()] & !PROCESSED) | NOT_COLLAPSIBLE;
            touched.push(w);
            for t in self.mesh.vert_tets(w) {
                for u in self.mesh.tet(*t) {
                    if self.tags[u.idx()] & NEAR_TAGGED == 0 {
                        self.tags[u.idx()] |= NEAR_TAGGED;
                        touched.push(u);
                    }
                }
            }
        }
    }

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

    /// Collapse `v` into `w` if the rules allow it.
    fn try_collapse(&mut self, v: VertId, w: VertId) -> Result<(), Veto> {
        self.stats.collapses_evaluated += 1;
        let cavity = collapse_edge(self.mesh, v, w)?;
        cavity.assess(self.mesh, self.field, &self.rules.cavity_rules())?;
        cavity.apply(self.mesh, self.field);
        self.stats.collapses += 1;
        Ok(())
    }

    /// Fig. 15 lines 13-29 for one vertex: its shortest edge, with the seed's fallbacks
    /// (relocation for a long edge, swap-collapse for a flat or inverted tet). Where those
    /// fail too, the vertex's other short edges are tried in increasing length, as refine
    /// does: the seed's argument for the shortest edge (Fig. 16) says it succeeds most
    /// often, not that the others cannot. `nbrs` are `v`'s neighbours, found once by the
    /// caller, which also tags them after a change.
    fn process(&mut self, v: VertId, nbrs: &[VertId]) -> Outcome {
        let short = self.short_edges(v, nbrs);
        let Some(&(w, l)) = short.first() else {
            return Outcome::NotShort;
        };
        let fallback = match self.try_collapse(v, w) {
            Ok(()) => return Outcome::Collapsed { keep: w },
            Err(veto) => {
                self.stats.vetoes.add(veto);
                match veto {
                    Veto::TooLong => self.relocate(v, l),
                    Veto::Inverted | Veto::Flat => match self.merge_at_point(v, w) {
                        Outcome::Refused => self.swap_then_collapse(v, w),
                        done => done,
                    },
                    _ => Outcome::Refused,
                }
            }
        };
        if !matches!(fallback, Outcome::Refused) {
            return fallback;
        }
        for &(u, _) in &short[1..] {
            match self.try_collapse(v, u) {
                Ok(()) => return Outcome::Collapsed { keep: u },
                Err(veto) => self.stats.vetoes.add(veto),
            }
        }
        Outcome::Refused
    }

    /// Merge the interior edge `(v, w)` at a point between its ends, where keeping either end
    /// would invert or flatten a tet: the metric mid-point (eq. 16) and the quarter points are
    /// assessed, and the best worst η' that passes the rules is applied. `v` is removed.
    fn merge_at_point(&mut self, v: VertId, w: VertId) -> Outcome {
        let interior = |x: VertId| self.mesh.vert_class(x).is_some_and(|e| e.dim == 3);
        if !interior(v) || !interior(w) || self.tried[v.idx()] & TRIED_MERGE != 0 {
            return Outcome::Refused;
        }
        self.tried[v.idx()] |= TRIED_MERGE;
        let rules = self.rules.cavity_rules();
        let (a, b) = (self.mesh.coord(v), self.mesh.coord(w));
        let mid = split_parameter(self.mesh, self.field, v, w);
        let mut best: Option<(f64, crate::cavity::Cavity)> = None;
        for s in [mid, 0.25, 0.75] {
            self.stats.collapses_evaluated += 1;
            let tried = collapse_edge_to(self.mesh, v, w, a + (b - a) * s)
                .and_then(|c| c.assess(self.mesh, self.field, &rules).map(|e| (e, c)));
            match tried {
                Ok((e, c)) => {
                    if best.as_ref().is_none_or(|(q, _)| e.worst_quality > *q) {
                        best = Some((e.worst_quality, c));
                    }
                }
                Err(veto) => self.stats.vetoes.add(veto),
            }
        }
        match best {
            Some((_, c)) => {
                c.apply(self.mesh, self.field);
                self.stats.point_merges += 1;
                Outcome::Collapsed { keep: w }
            }
            None => Outcome::Refused,
        }
    }

    /// Relocate `v` so its shortest edge (now `l`) gets longer, within the rules.
    fn relocate(&mut self, v: VertId, l: f64) -> Outcome {
        if self.tried[v.idx()] & TRIED_RELOCATION != 0 {
            return Outcome::Refused;
        }
        self.tried[v.idx()] |= TRIED_RELOCATION;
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
            Ok((c, e)) if e.min_length > l => {
                c.apply(self.mesh, self.field);
                self.stats.relocations += 1;
                Outcome::Relocated
            }
            Ok(_) => Outcome::Refused,
            Err(veto) => {
                self.stats.vetoes.add(veto);
                Outcome::Refused
            }
        }
    }

    /// Fig. 13: swap an edge of the tet the collapse would flatten or invert worst, then
    /// collapse; the swap is undone if the collapse still fails. The candidates are the edges
    /// of that tet's face opposite `v`, the face `v` would be pulled through.
    fn swap_then_collapse(&mut self, v: VertId, w: VertId) -> Outcome {
        if self.tried[v.idx()] & TRIED_SWAP != 0 {
            return Outcome::Refused;
        }
        self.tried[v.idx()] |= TRIED_SWAP;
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
            return Outcome::Refused;
        };
        let face: Vec<VertId> = tv.iter().copied().filter(|x| *x != v).collect();
        let candidates = [[face[0], face[1]], [face[1], face[2]], [face[0], face[2]]];
        debug_assert_eq!(candidates.len(), MAX_PRE_SWAPS);
        for [a, b] in candidates {
            if !self.mesh.is_vert_alive(a) || !self.mesh.is_vert_alive(b) {
                continue;
            }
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
                    self.stats.swap_collapses += 1;
                    return Outcome::Collapsed { keep: w };
                }
                Err(_) => undo.undo(self.mesh, self.field),
            }
        }
        Outcome::Refused
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures;
    use crate::metric::Isotropic;
    use cadapt_geometry::analytic::AxisBox;

    #[test]
    fn a_fine_grid_coarsens_to_a_valid_mesh_without_long_edges() {
        let model = AxisBox::unit();
        let mut m = fixtures::kuhn_grid(6);
        let src = Isotropic::new(0.5).unwrap();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        let edges = m.edges();
        let short: Vec<[VertId; 2]> = edges
            .iter()
            .copied()
            .filter(|[a, b]| field.length(&m, *a, *b) < 0.5f64.sqrt())
            .collect();
        assert!(!short.is_empty());
        let rules = CoarsenRules {
            l_low: 0.5f64.sqrt(),
            l_cap: 2f64.sqrt(),
            quality: QualityRule::Floor(0.02),
            flat: 1e-6,
        };
        let (t0, v0) = (m.n_tets(), m.n_verts());
        let s = coarsen(&mut m, &mut field, &model, &short, &rules);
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
        let s2 = coarsen(&mut m2, &mut f2, &model, &short, &rules);
        assert_eq!(s, s2);
        assert_eq!(m.tet_slots(), m2.tet_slots());
    }
}
