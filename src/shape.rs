//! Shape correction (seed §3.3, Fig. 21, Tables 1-2): a dynamic list of the tets whose η'
//! (metric space) is below a threshold; each popped tet is analysed (Table 1, [`crate::sliver`])
//! and the operations of Table 2 for its type are evaluated in three priority levels, the
//! next level only when the previous one has nothing to apply:
//!
//! | type | level 1 | level 2 | level 3 |
//! |---|---|---|---|
//! | I (key edges `e`, `f`) | swap `e` or `f` | split `e` or `f` at its closest point to the other, then collapse or relocate the new vertex; split both and collapse the new edge (Fig. 24a) | relocate a vertex |
//! | II (key vertex `v`, face `F`) | swap `F` (2 → 3), or an edge of `F` | split `F` at the foot of `v`, then collapse or relocate the new vertex | relocate a vertex |
//!
//! Compounds split only inside regions (a split on the boundary is refinement's and snapping's
//! business). Edge swaps of edges on a model face are boundary swaps ([`crate::ops::best_boundary_swap`]);
//! edges on model edges are never swapped. Within a level the candidate leaving the best worst
//! η' wins; it is applied only if it raises the worst η' of the tets it replaces and creates
//! no edge longer than the cap (§3.3.2). A tet bounded by a short edge is not a sliver
//! (§3.3.1): the collapse of that edge is tried first, under the same rule. New edges shorter
//! than `L_low` that an operation creates are returned for the coarsening that follows.
//!
//! The list holds [`TetHandle`]s, so a tet removed by an earlier operation is skipped and never
//! mistaken for the tet that reuses its slot. Deterministic: the list starts in increasing
//! quality (ties by handle) and new poor tets are appended in creation order.
//!
//! **Rounds, in parallel.** The list is worked in rounds. A round takes, from the list's
//! front, the tets whose stars (the tets around their four vertices) share no tet with the
//! stars of those taken before it (at most 128 among the first 1,024 listed), and puts the
//! others back, ahead of what the round creates. Everything of Table 2 that only reads the
//! mesh (the short edge's collapse, the analysis, level 1's swaps, level 3's relocations) is
//! found for all taken tets at once on the rayon pool (`Judge`). Each taken tet is then
//! finished in list order on the calling thread: level 2's compounds, which are tried by
//! applying and undoing them, and the operation is applied. An operation for a tet changes
//! only tets of its stars, and what was found for a tet reads only its stars, so what was
//! found still holds when its turn comes (on a mesh with slit faces, whose rule reads
//! triangles beyond the stars, a round takes one tet). The rounds are made the same way for
//! any number of threads, so the result does not depend on it (tested). With one tet per
//! round this is the one-at-a-time order; measured on the seed's 4.1 at eb6732f, the rounds
//! change the figures by under 0.4 points.

use crate::cavity::{Cavity, Evaluation, MovedVertex, QualityRule, Rules, Undo, Veto, VetoCounts};
use crate::mesh::{IdMap, Mesh, TetHandle, TetId, VertId, TET_EDGES};
use crate::metric::{MeshMetric, Metric};
use crate::ops::{
    collapse_edge_within, face_swap_2_3, planar_face, raising_swap, relocate_vertex, split_edge,
    split_face, RelocateGoal,
};
use crate::rounds::{mark_closed_neighbourhood, push_front};
use crate::sliver::{analyse, edge_extremes, tet_metric, SliverType};
use cadapt_geometry::GeometricModel;
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::VecDeque;

/// Limits of one shape-correction run, in metric space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeRules {
    /// Tets with η' below this are corrected.
    pub threshold: f64,
    /// No new edge may be longer than this.
    pub l_cap: f64,
    /// An edge shorter than this is short: a tet bounded by one is first offered its
    /// collapse, and new ones are reported for coarsening.
    pub l_low: f64,
    /// A tet with η' below this counts as flat.
    pub flat: f64,
    /// Only tets whose edges are all at most this long are listed: a poor tet with a longer
    /// edge is one the refinement still has to split (a needle of the metric's anisotropy,
    /// not a sliver, which "is not bounded by any relatively short edge", §3.3.1).
    pub l_sized: f64,
}

/// What a shape-correction run did (the seed's Table 3, plus what it has not).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ShapeStats {
    /// Tets below the threshold at the start.
    pub listed: usize,
    /// Listed tets analysed as type I (two edges almost intersect).
    pub type_i: usize,
    /// Listed tets analysed as type II (a vertex close to its opposite face).
    pub type_ii: usize,
    /// Interior edge swaps applied.
    pub edge_swaps: usize,
    /// Boundary edge swaps applied (an edge on a model face).
    pub boundary_swaps: usize,
    /// 2 → 3 face swaps applied.
    pub face_swaps: usize,
    /// Split + collapse compounds applied (an edge or face split, then a collapse).
    pub split_collapses: usize,
    /// Split + relocate compounds applied.
    pub split_relocations: usize,
    /// Double split + collapse compounds applied (Fig. 24a).
    pub double_split_collapses: usize,
    /// Relocations applied.
    pub relocations: usize,
    /// Collapses of the short edge of a poor tet applied.
    pub short_edge_collapses: usize,
    /// Listed tets still alive and below the threshold at the end.
    pub left: usize,
    /// Tets judged (Table 2's read-only part run for them).
    pub judged: usize,
    /// Candidate modifications assessed (single operations and compounds).
    pub candidates: usize,
    /// Compounds not tried because their first split had already failed for the same tet
    /// (a failed split changes nothing, so they would fail the same way; counted in
    /// `candidates` and their veto in `vetoes`).
    pub compounds_remembered: usize,
    /// Split + collapse compounds not tried because they make a triangulation that level 1
    /// found no better than the tets it replaces (counted in `candidates` and as quality
    /// drops in `vetoes`).
    pub compounds_as_swaps: usize,
    /// Relocation searches run (level 3; the split + relocate compounds' second step is
    /// counted with the compounds).
    pub relocations_searched: usize,
    /// Relocation searches skipped because the vertex's star had not changed since its last
    /// failure.
    pub relocations_remembered: usize,
    /// Rounds of the list: tets with disjoint stars, judged together ([`correct_shapes`]).
    pub rounds: usize,
    /// Rounds of at least `MIN_PARALLEL` (8) tets, whose judging runs on the thread pool
    /// when it has more than one thread (the count does not depend on it).
    pub parallel_rounds: usize,
    /// Refusals by reason.
    pub vetoes: VetoCounts,
}

impl ShapeStats {
    /// Add every count of `other` (`listed` and `left` included).
    pub fn merge(&mut self, other: &ShapeStats) {
        self.listed += other.listed;
        self.type_i += other.type_i;
        self.type_ii += other.type_ii;
        self.edge_swaps += other.edge_swaps;
        self.boundary_swaps += other.boundary_swaps;
        self.face_swaps += other.face_swaps;
        self.split_collapses += other.split_collapses;
        self.split_relocations += other.split_relocations;
        self.double_split_collapses += other.double_split_collapses;
        self.relocations += other.relocations;
        self.short_edge_collapses += other.short_edge_collapses;
        self.left += other.left;
        self.judged += other.judged;
        self.candidates += other.candidates;
        self.compounds_remembered += other.compounds_remembered;
        self.compounds_as_swaps += other.compounds_as_swaps;
        self.relocations_searched += other.relocations_searched;
        self.relocations_remembered += other.relocations_remembered;
        self.rounds += other.rounds;
        self.parallel_rounds += other.parallel_rounds;
        self.vetoes.merge(&other.vetoes);
    }
    /// Operations applied, all kinds.
    pub fn applied(&self) -> usize {
        self.edge_swaps
            + self.boundary_swaps
            + self.face_swaps
            + self.split_collapses
            + self.split_relocations
            + self.double_split_collapses
            + self.relocations
            + self.short_edge_collapses
    }
}

/// Which tets a shape-correction run lists (those below the threshold among them).
#[derive(Clone, Copy, Debug)]
pub enum Scope<'a> {
    /// Every tet of the mesh (Fig. 6 lines 4-5).
    All,
    /// The tets around these vertices (Fig. 6 line 14: the vertices snapping moved).
    AroundVertices(&'a [VertId]),
}

/// Operations per listed tet before the run stops (each strictly raises a local worst η', so
/// the run ends anyway; the cap bounds its cost).
const MAX_OPS_PER_LISTED: usize = 4;

/// A round of shape correction takes at most this many tets, among at most
/// [`ROUND_SCAN`] listed ones from the list's front (constants: which tets a round takes
/// must not depend on the number of threads).
const ROUND_TAKE: usize = 128;
/// Listed tets a round looks at, from the front of the list.
const ROUND_SCAN: usize = 1024;
/// Fewer taken tets than this are judged on the calling thread.
const MIN_PARALLEL: usize = 8;

/// Where a compound's split goes on an edge, as a fraction kept away from the ends.
const SPLIT_MARGIN: f64 = 0.1;

/// The kinds of operation, for the counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    EdgeSwap,
    BoundarySwap,
    FaceSwap,
    SplitCollapse,
    SplitRelocate,
    DoubleSplitCollapse,
    Relocate,
    ShortCollapse,
}

/// A split step of a compound: an edge at parameter `s`, or a face at barycentric weights.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Split {
    Edge([VertId; 2], f64),
    Face([VertId; 3], [f64; 3]),
}

/// The second step of a compound, on the vertex the split created.
#[derive(Clone, Copy, Debug)]
enum Then {
    /// Collapse the new vertex onto this existing one.
    CollapseOnto(VertId),
    /// Collapse this existing vertex onto the new one.
    CollapseInto(VertId),
    /// Relocate the new vertex.
    Relocate,
    /// Split a second edge and collapse the first new vertex onto the second, or the reverse.
    SplitAndCollapse(Split, bool),
}

/// One candidate modification, rebuildable on the mesh it was found on.
#[derive(Clone, Debug)]
enum Candidate {
    Single(Cavity, Kind),
    Compound(Split, Then),
}

struct Corrector<'a, 'm, 's> {
    mesh: &'a mut Mesh,
    field: &'a mut MeshMetric<'s>,
    model: &'m dyn GeometricModel,
    rules: ShapeRules,
    cavity_rules: Rules,
    stats: ShapeStats,
    short: Vec<[VertId; 2]>,
    /// Per vertex, the mesh clock when its relocation last failed and why. A relocation
    /// depends only on the vertex's star (its tets' vertices, their positions and metrics),
    /// and any change to the star creates a tet holding the vertex (a moved neighbour's
    /// tets are created anew too), so while no tet of the star is younger, it fails again
    /// the same way and is not searched again.
    failed_relocations: IdMap<VertId, (u64, Veto)>,
}

/// The read-only evaluations of Table 2 for one tet: the collapse of its short edge, the
/// sliver analysis, level 1 and level 3. None modifies the mesh, so several judges can work
/// on one mesh at once (the tets of a round, see [`correct_shapes`]); level 2's
/// compounds are tried by applying and undoing them and stay with [`Corrector`]. What a judge
/// counts and the relocation failures it finds go back to the corrector
/// ([`Corrector::absorb`]).
struct Judge<'a, 's> {
    mesh: &'a Mesh,
    field: &'a MeshMetric<'s>,
    model: &'a dyn GeometricModel,
    rules: ShapeRules,
    cavity_rules: Rules,
    memory: &'a IdMap<VertId, (u64, Veto)>,
    stats: ShapeStats,
    failed: Vec<(VertId, u64, Veto)>,
}

/// What a [`Judge`] counted, and the relocations that failed: (vertex, clock, veto).
type Counts = (ShapeStats, Vec<(VertId, u64, Veto)>);

/// How far Table 2's read-only part got for one tet.
enum Prefix {
    /// The choice is made: an operation of the first level that had one, or none.
    Chosen(Option<Box<Candidate>>),
    /// A sliver proper whose level 1 found nothing: level 2's compounds come next, then
    /// level 3's relocation found here, used if no compound applies. Compounds are tried by
    /// applying and undoing them, which gives the mesh back exactly as it was, so level 3
    /// finds the same move after them.
    Compounds(Compounds),
}

/// A compound of level 2: a split, then a step on its new vertex.
type Compound = (Split, Then);

/// Why a compound's split was refused when [`split_cavity`] has none.
const SPLIT_NOT_POSSIBLE: Veto = Veto::Topology("the split is not possible");

/// A compound's first split, prepared: the split, and its cavity with that cavity's
/// evaluation, or None when the split is not possible.
type PreparedSplit = (Split, Option<(Cavity, Evaluation)>);

/// Each distinct first split of `compounds`, in order, prepared on `mesh` as it is.
fn prepare_splits(mesh: &Mesh, field: &MeshMetric, compounds: &[Compound]) -> Vec<PreparedSplit> {
    let mut out: Vec<PreparedSplit> = Vec::new();
    for (s, _) in compounds {
        if out.iter().any(|(p, _)| p == s) {
            continue;
        }
        let c = split_cavity(mesh, *s).map(|c| {
            let e = c.evaluate(mesh, field);
            (c, e)
        });
        out.push((*s, c));
    }
    out
}

/// The cavity of a split step inside a region. None when the split is not possible or its
/// new vertex would lie on a model face or edge.
fn split_cavity(mesh: &Mesh, s: Split) -> Option<Cavity> {
    let c = match s {
        Split::Edge([a, b], t) => split_edge(mesh, a, b, t)?,
        Split::Face(f, w) => {
            let pos = f
                .iter()
                .zip(w)
                .fold(DVec3::ZERO, |acc, (v, wi)| acc + mesh.coord(*v) * wi);
            split_face(mesh, f, pos, w).ok()?
        }
    };
    // Only interior splits: a vertex placed on a model face or edge here would need the
    // snapping's parameter seeding (on a periodic face a parent's parameters may lie on
    // another branch); boundary slivers get boundary swaps and relocation instead.
    (c.new_verts[0].class.dim == 3).then_some(c)
}

/// Level 2's compounds for one tet and level 3's move after them.
struct Compounds {
    /// The compounds to try, in order.
    tried: Vec<Compound>,
    /// Each distinct first split of `tried`, in order, as a cavity with its evaluation
    /// (None where the split is not possible): found with the read-only part, on the pool,
    /// over the stars of the tet's vertices, which no other candidate of the round touches,
    /// so they hold when the compounds are tried.
    splits: Vec<PreparedSplit>,
    /// Split + collapse compounds known to fail without trying: each makes a triangulation
    /// that level 1 found no better than the tets it replaces (the fan of a key edge's
    /// ring from a ring vertex, or the 2 → 3 swap of the key face). Debug builds try them
    /// anyway and check it.
    futile: Vec<Compound>,
    /// Level 3's move (a vertex and where it goes), used if no compound applies.
    relocation: Option<MovedVertex>,
}

impl Compounds {
    /// Part `all` into (to try, futile): a collapse of the new vertex onto an existing
    /// one after a split for which `hopeless` holds is futile.
    fn sort_out(
        all: Vec<Compound>,
        hopeless: impl Fn(Split) -> bool,
    ) -> (Vec<Compound>, Vec<Compound>) {
        all.into_iter()
            .partition(|(s, t)| !(matches!(t, Then::CollapseOnto(_)) && hopeless(*s)))
    }
}

impl Judge<'_, '_> {
    fn into_counts(self) -> Counts {
        (self.stats, self.failed)
    }

    /// [`relocate_vertex`] for shape ([`RelocateGoal::WorstQuality`]), skipped with the same
    /// veto while the star is as it was when the search failed or the cavity rules refused
    /// the move it found (see [`Judge::level3`]): both read only the star.
    fn relocate(&mut self, v: VertId) -> Result<Cavity, Veto> {
        let remembered = self
            .memory
            .get(&v)
            .filter(|(at, _)| self.mesh.star_stamp(v) <= *at)
            .map(|(_, veto)| *veto);
        if let Some(veto) = remembered {
            self.stats.relocations_remembered += 1;
            // Debug builds (the tests) search anyway and check the claim.
            if !cfg!(debug_assertions) {
                return Err(veto);
            }
        } else {
            self.stats.relocations_searched += 1;
        }
        let r = relocate_vertex(
            self.mesh,
            self.field,
            self.model,
            v,
            RelocateGoal::WorstQuality,
        );
        if let Some(veto) = remembered {
            match &r {
                Err(found) => assert_eq!(*found, veto, "a remembered relocation of {v:?}"),
                Ok(c) => assert!(
                    c.assess(self.mesh, self.field, &self.cavity_rules).is_err(),
                    "a remembered refusal of the relocation of {v:?}"
                ),
            }
        }
        if let Err(veto) = r {
            self.failed.push((v, self.mesh.clock(), veto));
        }
        r
    }

    /// The swap of edge `ab`: interior or on a model face. Also whether no triangulation of
    /// an interior edge's ring raises its worst η' (none is positive, or the best is no
    /// better than the ring): then neither does any split of `ab` followed by the collapse
    /// of the new vertex onto a ring vertex, which makes the fan triangulation from it.
    fn edge_swap(&mut self, a: VertId, b: VertId) -> (Option<(Cavity, Kind)>, bool) {
        // The best configuration with the worst η' of the ring and of the configuration.
        let on_face = self.mesh.has_edge_tri(a, b);
        let kind = if on_face {
            Kind::BoundarySwap
        } else {
            Kind::EdgeSwap
        };
        // Only a configuration that raises the ring's worst η' can pass the rules (strict
        // improvement); QualityDrop says no configuration does (none positive, or none
        // better than the ring), which also makes the fans hopeless.
        let r = raising_swap(self.mesh, self.field, self.model, a, b);
        let fans_hopeless = !on_face && r.as_ref().err() == Some(&Veto::QualityDrop);
        match r {
            Err(v) => {
                if v == Veto::QualityDrop {
                    self.stats.candidates += 1;
                }
                self.stats.vetoes.add(v);
                (None, fans_hopeless)
            }
            Ok(s) => (Some((s.cavity, kind)), fans_hopeless),
        }
    }

    /// The best of `cands` that passes the rules: (worst η' after, candidate).
    fn best_single(&mut self, cands: Vec<(Cavity, Kind)>) -> Option<(f64, Candidate)> {
        self.best_single_refusing(cands, |_, _| {})
    }

    /// [`Judge::best_single`], telling `refused` the index in `cands` and the veto of each
    /// refused candidate. A quality drop may only mean "not better than the best so far"
    /// when some candidate before it passed.
    fn best_single_refusing(
        &mut self,
        cands: Vec<(Cavity, Kind)>,
        mut refused: impl FnMut(usize, Veto),
    ) -> Option<(f64, Candidate)> {
        let mut best: Option<(f64, Candidate)> = None;
        self.stats.candidates += cands.len();
        for (i, (c, k)) in cands.into_iter().enumerate() {
            // Only a candidate better than the best so far matters: one at most as good is
            // refused as soon as a new tet shows it.
            let bound = best.as_ref().map_or(f64::NEG_INFINITY, |(w, _)| *w);
            match c.assess_above(self.mesh, self.field, &self.cavity_rules, bound) {
                Ok(e) => best = Some((e.worst_quality, Candidate::Single(c, k))),
                Err(v) => {
                    refused(i, v);
                    self.stats.vetoes.add(v);
                }
            }
        }
        best
    }

    /// Table 2's read-only part for one tet: the short edge's collapse, the analysis, level
    /// 1, and level 3 unless level 2 has compounds to try (a sliver proper).
    fn prefix(&mut self, tv: [VertId; 4]) -> Prefix {
        self.stats.judged += 1;
        // A poor tet with a short edge is no sliver: collapse that edge if it helps.
        let (mut short, mut l_short) = (None, self.rules.l_low);
        for [i, j] in TET_EDGES {
            let l = self.field.length(self.mesh, tv[i], tv[j]);
            if l < l_short {
                (short, l_short) = (Some([tv[i], tv[j]]), l);
            }
        }
        if let Some([a, b]) = short {
            let cands: Vec<(Cavity, Kind)> = [(a, b), (b, a)]
                .iter()
                .filter_map(|(r, k)| {
                    collapse_edge_within(self.mesh, self.field, *r, *k, self.rules.l_cap)
                        .map_err(|v| self.stats.vetoes.add(v))
                        .ok()
                })
                .map(|c| (c, Kind::ShortCollapse))
                .collect();
            if let Some((_, c)) = self.best_single(cands) {
                return Prefix::Chosen(Some(Box::new(c)));
            }
        }
        let Some(analysis) = analyse(self.mesh, self.field, tv) else {
            return Prefix::Chosen(None);
        };
        let m = *tet_metric(self.mesh, self.field, tv);
        // Compounds add vertices: only for slivers proper, bounded by no short edge and
        // sized (a poor tet of a mesh that does not match the metric yet is refinement's or
        // coarsening's, and splitting it would refine by shape).
        let sliver = short.is_none();
        match analysis.kind {
            SliverType::EdgeEdge { a, b } => {
                self.stats.type_i += 1;
                // Level 1: swap either key edge.
                let mut l1 = Vec::new();
                let mut hopeless = [false; 2];
                for (k, [x, y]) in [a, b].into_iter().enumerate() {
                    let (c, h) = self.edge_swap(x, y);
                    l1.extend(c);
                    hopeless[k] = h;
                }
                if let Some((_, c)) = self.best_single(l1) {
                    return Prefix::Chosen(Some(Box::new(c)));
                }
                if !sliver {
                    return Prefix::Chosen(self.level3(tv).map(Box::new));
                }
                // Level 2: split either key edge near the other, then collapse or relocate
                // the new vertex; split both and collapse the new edge between them.
                let pos = |e: [VertId; 2]| e.map(|v| self.mesh.coord(v));
                let sa = Split::Edge(a, closest_parameter(pos(a), pos(b), &m));
                let sb = Split::Edge(b, closest_parameter(pos(b), pos(a), &m));
                let mut l2 = Vec::new();
                for (s, other) in [(sa, b), (sb, a)] {
                    l2.extend(Corrector::after_split(s, &other));
                }
                l2.push((sa, Then::SplitAndCollapse(sb, true)));
                l2.push((sa, Then::SplitAndCollapse(sb, false)));
                let (l2, futile) = Compounds::sort_out(l2, |s| {
                    (s == sa && hopeless[0]) || (s == sb && hopeless[1])
                });
                Prefix::Compounds(Compounds {
                    splits: prepare_splits(self.mesh, self.field, &l2),
                    tried: l2,
                    futile,
                    relocation: self.level3_move(tv),
                })
            }
            SliverType::VertexFace { vertex, face } => {
                self.stats.type_ii += 1;
                // Level 1: the 2 → 3 swap of the key face, or a swap of one of its edges.
                let mut l1 = Vec::new();
                match face_swap_2_3(self.mesh, face) {
                    Ok(c) => l1.push((c, Kind::FaceSwap)),
                    Err(v) => self.stats.vetoes.add(v),
                }
                let face_swapped = !l1.is_empty();
                for (i, j) in [(0, 1), (1, 2), (0, 2)] {
                    l1.extend(self.edge_swap(face[i], face[j]).0);
                }
                // Whether the 2 → 3 swap, when it was offered, is inverted or no better than
                // the two tets: as nothing of level 1 passed, a quality drop is that.
                let mut face_hopeless = false;
                let chosen = self.best_single_refusing(l1, |i, v| {
                    if face_swapped && i == 0 {
                        face_hopeless = matches!(v, Veto::QualityDrop | Veto::Inverted);
                    }
                });
                if let Some((_, c)) = chosen {
                    return Prefix::Chosen(Some(Box::new(c)));
                }
                if !sliver {
                    return Prefix::Chosen(self.level3(tv).map(Box::new));
                }
                // Level 2: split the key face at the foot of the key vertex, then collapse or
                // relocate the new vertex.
                let p = face.map(|v| self.mesh.coord(v));
                let w = crate::sliver::project_on_base(p, self.mesh.coord(vertex), &m)
                    .map(|l| {
                        let l = l.map(|x| x.max(SPLIT_MARGIN));
                        let s: f64 = l.iter().sum();
                        l.map(|x| x / s)
                    })
                    .unwrap_or([1.0 / 3.0; 3]);
                // Splitting the face and collapsing the new vertex onto the key vertex makes
                // the 2 → 3 swap's three tets.
                let (tried, futile) = Compounds::sort_out(
                    Corrector::after_split(Split::Face(face, w), &[vertex]),
                    |_| face_hopeless,
                );
                Prefix::Compounds(Compounds {
                    splits: prepare_splits(self.mesh, self.field, &tried),
                    tried,
                    futile,
                    relocation: self.level3_move(tv),
                })
            }
        }
    }

    /// Whether level 3 may relocate `v`: inside a region, or inside a model face with no
    /// curvature where it lies (a plane: its chords stay on it wherever the vertex goes).
    fn movable(&self, v: VertId) -> bool {
        match self.mesh.vert_class(v) {
            Some(e) if e.dim == 3 => true,
            Some(e) if e.dim == 2 => planar_face(self.mesh, self.model, v).is_some(),
            _ => false,
        }
    }

    /// [`Judge::level3`]'s choice as the move it makes.
    fn level3_move(&mut self, tv: [VertId; 4]) -> Option<MovedVertex> {
        match self.level3(tv)? {
            Candidate::Single(c, Kind::Relocate) => c.move_verts.first().copied(),
            _ => None,
        }
    }

    /// Level 3: relocate a vertex of the tet.
    fn level3(&mut self, tv: [VertId; 4]) -> Option<Candidate> {
        // Interior vertices and vertices inside planar model faces only: moving a boundary
        // vertex along a curved face moves its chords, and on the pump housing that left a
        // later boundary vertex that snapping could not place.
        let mut l3 = Vec::new();
        let mut moved = Vec::new();
        for v in tv {
            if !self.movable(v) {
                continue;
            }
            match self.relocate(v) {
                Ok(c) => {
                    l3.push((c, Kind::Relocate));
                    moved.push(v);
                }
                Err(veto) => self.stats.vetoes.add(veto),
            }
        }
        // A move the rules refuse is refused whatever the other moves: remembered like a
        // failed search.
        let clock = self.mesh.clock();
        let mut refusals = Vec::new();
        let best = self.best_single_refusing(l3, |i, veto| {
            if veto != Veto::QualityDrop {
                refusals.push((i, veto));
            }
        });
        for (i, veto) in refusals {
            self.failed.push((moved[i], clock, veto));
        }
        best.map(|(_, c)| c)
    }
}

/// Parameter on `p0 p1` of its point closest to the line `q0 q1` under `m`, clamped to
/// `[SPLIT_MARGIN, 1 − SPLIT_MARGIN]`.
fn closest_parameter(p: [DVec3; 2], q: [DVec3; 2], m: &Metric) -> f64 {
    let dot = |a: DVec3, b: DVec3| 0.5 * (m.quad(a + b) - m.quad(a) - m.quad(b));
    let (u, v, w) = (p[1] - p[0], q[1] - q[0], p[0] - q[0]);
    let (a, b, c, d, e) = (dot(u, u), dot(u, v), dot(v, v), dot(u, w), dot(v, w));
    let den = a * c - b * b;
    let s = if den > 1e-14 * a * c {
        (b * e - c * d) / den
    } else {
        0.5
    };
    s.clamp(SPLIT_MARGIN, 1.0 - SPLIT_MARGIN)
}

impl<'s> Corrector<'_, '_, 's> {
    fn longest_edge(&self, t: TetId) -> f64 {
        edge_extremes(self.mesh, self.field, self.mesh.tet(t)).1
    }

    fn listable(&self, t: TetId) -> bool {
        self.listable_with(t, self.longest_edge(t))
    }

    /// [`Corrector::listable`] of tet `t` whose longest edge (metric space) is `longest`.
    fn listable_with(&self, t: TetId, longest: f64) -> bool {
        self.field.tet_quality(self.mesh, t) < self.rules.threshold && longest <= self.rules.l_sized
    }

    /// Per tet of `created` (live, in order): its edges shorter than `L_low` (ends in id
    /// order) and whether it is [`Corrector::listable`]. On the pool when there are enough.
    fn measure_created(&self, created: &[TetHandle]) -> Vec<NewTet> {
        let measure = |h: &TetHandle| {
            debug_assert!(
                self.mesh.resolve_tet(*h).is_some(),
                "a later candidate of the round removed a new tet"
            );
            let nv = self.mesh.tet(h.id);
            let mut short = Vec::new();
            let mut longest = 0.0f64;
            for [a, b] in TET_EDGES {
                let l = self.field.length(self.mesh, nv[a], nv[b]);
                longest = longest.max(l);
                if l < self.rules.l_low {
                    short.push([nv[a].min(nv[b]), nv[a].max(nv[b])]);
                }
            }
            NewTet {
                handle: *h,
                short,
                listable: self.listable_with(h.id, longest),
            }
        };
        if created.len() < MIN_PARALLEL || rayon::current_num_threads() == 1 {
            created.iter().map(measure).collect()
        } else {
            created.par_iter().map(measure).collect()
        }
    }

    /// Apply `c` undoably, adding its tets' worst-before and tracking what it created.
    fn step(&mut self, c: Cavity, log: &mut Steps) -> Result<Vec<VertId>, Veto> {
        let e = c.evaluate(self.mesh, self.field);
        self.step_evaluated(c, e, log)
    }

    /// [`Corrector::step`] with `e`, the evaluation of `c` on the mesh as it is.
    fn step_evaluated(
        &mut self,
        c: Cavity,
        e: Evaluation,
        log: &mut Steps,
    ) -> Result<Vec<VertId>, Veto> {
        if !e.is_valid() || e.worst_quality < self.cavity_rules.flat_limit(e.worst_quality_before) {
            return Err(if !e.classification_ok {
                Veto::Classification("a new cell leaves its model entity")
            } else if !e.slit_ok {
                Veto::Topology(crate::cavity::SEWS_SLIT)
            } else {
                Veto::Inverted
            });
        }
        if e.max_length > self.rules.l_cap {
            return Err(Veto::TooLong);
        }
        for t in &c.remove_tets {
            if self.mesh.tet_handle(*t).birth <= log.clock {
                log.before = log.before.min(self.field.tet_quality(self.mesh, *t));
            }
        }
        let (applied, undo) = c.apply_undoable(self.mesh, self.field);
        log.created
            .extend(applied.tets.iter().map(|t| self.mesh.tet_handle(*t)));
        log.undo.push(undo);
        Ok(applied.verts)
    }

    /// Run a compound's split undoably; returns the new vertex. The mesh is left modified
    /// and `log` holds the undo record (none when it is refused).
    fn run_split(&mut self, split: Split, log: &mut Steps) -> Result<VertId, Veto> {
        let c = split_cavity(self.mesh, split).ok_or(SPLIT_NOT_POSSIBLE)?;
        Ok(self.step(c, log)?[0])
    }

    /// [`Corrector::run_split`] of a prepared split (its cavity and evaluation found on the
    /// mesh as it is now).
    fn run_prepared_split(
        &mut self,
        prepared: Option<(Cavity, Evaluation)>,
        log: &mut Steps,
    ) -> Result<VertId, Veto> {
        let (c, e) = prepared.ok_or(SPLIT_NOT_POSSIBLE)?;
        Ok(self.step_evaluated(c, e, log)?[0])
    }

    /// Run a compound's second step undoably on `m`, the vertex its split made; `log`
    /// holds the undo records.
    fn run_second(&mut self, m: VertId, then: Then, log: &mut Steps) -> Result<(), Veto> {
        // Collapses refuse a new edge past the cap before their cells are built (the step
        // would refuse it after measuring them: the same decision, sooner).
        let l_cap = self.rules.l_cap;
        let second = match then {
            Then::CollapseOnto(x) => collapse_edge_within(self.mesh, self.field, m, x, l_cap)?,
            Then::CollapseInto(x) => collapse_edge_within(self.mesh, self.field, x, m, l_cap)?,
            Then::Relocate => relocate_vertex(
                self.mesh,
                self.field,
                self.model,
                m,
                RelocateGoal::WorstQuality,
            )?,
            Then::SplitAndCollapse(s2, forward) => {
                let m2 = self.run_split(s2, log)?;
                if forward {
                    collapse_edge_within(self.mesh, self.field, m, m2, l_cap)?
                } else {
                    collapse_edge_within(self.mesh, self.field, m2, m, l_cap)?
                }
            }
        };
        self.step(second, log)?;
        Ok(())
    }

    /// Run compound `(split, then)` undoably. The mesh is left modified and `log` holds the
    /// undo records.
    fn run_compound(&mut self, split: Split, then: Then, log: &mut Steps) -> Result<(), Veto> {
        let m = self.run_split(split, log)?;
        self.run_second(m, then, log)
    }

    /// Worst η' of what `log` created that is still alive.
    fn worst_created(&self, log: &Steps) -> f64 {
        log.created
            .iter()
            .filter_map(|h| self.mesh.resolve_tet(*h))
            .map(|t| self.field.tet_quality(self.mesh, t))
            .fold(f64::INFINITY, f64::min)
    }

    fn undo_all(&mut self, log: Steps) {
        for u in log.undo.into_iter().rev() {
            u.undo(self.mesh, self.field);
        }
    }

    /// Count the compounds known to fail ([`Compounds::futile`]) as refused for quality;
    /// debug builds (the tests) try each and check that it fails.
    fn skip_futile(&mut self, futile: &[Compound]) {
        self.stats.candidates += futile.len();
        self.stats.compounds_as_swaps += futile.len();
        for (s, t) in futile {
            self.stats.vetoes.add(Veto::QualityDrop);
            if cfg!(debug_assertions) {
                let mut log = Steps::new(self.mesh.clock());
                let r = self.run_compound(*s, *t, &mut log);
                let (after, before) = (self.worst_created(&log), log.before);
                self.undo_all(log);
                assert!(
                    r.is_err() || after <= before,
                    "a futile compound {s:?} {t:?} raised the worst η' from {before} to {after}"
                );
            }
        }
    }

    /// Evaluate compounds by trying each and undoing it: the best that raises the local worst
    /// η', as (worst after, candidate). Consecutive compounds with the same split share it:
    /// it is applied once and its second steps are tried on it one after the other, each
    /// undone before the next. An undo gives the mesh back exactly (slots and handles
    /// included, see [`crate::mesh::Journal`]), so each second step finds the mesh its own
    /// split would have made, and the outcome is that of trying every compound alone.
    fn best_compound(
        &mut self,
        cands: Vec<Compound>,
        splits: Vec<PreparedSplit>,
    ) -> Option<(f64, Candidate)> {
        let mut best: Option<(f64, Candidate)> = None;
        self.stats.candidates += cands.len();
        // First splits that failed, with why: a failed split changed nothing, so every
        // other compound starting with it fails the same way without being tried.
        let mut failed_splits: Vec<(Split, Veto)> = Vec::new();
        // The split applied now, its record and its new vertex.
        let mut applied: Option<(Split, Steps, VertId)> = None;
        for (s, t) in cands {
            if applied.as_ref().is_some_and(|(a, _, _)| *a != s) {
                let (_, log, _) = applied.take().expect("checked");
                self.undo_all(log);
            }
            if let Some((_, v)) = failed_splits.iter().find(|(f, _)| *f == s) {
                let v = *v;
                // Debug builds (the tests) try it anyway and check the claim.
                if cfg!(debug_assertions) {
                    let mut log = Steps::new(self.mesh.clock());
                    let r = self.run_compound(s, t, &mut log);
                    assert!(log.undo.is_empty(), "a remembered failed split applied");
                    assert_eq!(r, Err(v), "a remembered failed split");
                }
                self.stats.vetoes.add(v);
                self.stats.compounds_remembered += 1;
                continue;
            }
            if applied.is_none() {
                let mut log = Steps::new(self.mesh.clock());
                // From the split's preparation when it has one (the tests' compounds come
                // without). A split may come back after others (a double split starts with
                // the first key edge's): every undo gives the mesh back exactly, so its
                // preparation still holds.
                let prepared = splits.iter().find(|(p, _)| *p == s).map(|(_, c)| c.clone());
                let r = match prepared {
                    Some(c) => self.run_prepared_split(c, &mut log),
                    None => self.run_split(s, &mut log),
                };
                match r {
                    Ok(m) => applied = Some((s, log, m)),
                    Err(v) => {
                        debug_assert!(log.undo.is_empty(), "a refused split applied");
                        failed_splits.push((s, v));
                        self.stats.vetoes.add(v);
                        continue;
                    }
                }
            }
            let Some((_, split_log, m)) = applied.as_ref() else {
                unreachable!("the split is applied above");
            };
            let mut log = Steps::new(split_log.clock);
            let r = self.run_second(*m, t, &mut log);
            let after = self.worst_created(split_log).min(self.worst_created(&log));
            let before = split_log.before.min(log.before);
            self.undo_all(log);
            match r {
                Err(v) => self.stats.vetoes.add(v),
                Ok(()) if after <= before => self.stats.vetoes.add(Veto::QualityDrop),
                Ok(()) => {
                    if best.as_ref().is_none_or(|(w, _)| after > *w) {
                        best = Some((after, Candidate::Compound(s, t)));
                    }
                }
            }
        }
        if let Some((_, log, _)) = applied {
            self.undo_all(log);
        }
        best
    }

    /// The second steps offered after a split: collapse the new vertex onto, or collapse
    /// into it, each vertex of `around`, and relocate it.
    fn after_split(split: Split, around: &[VertId]) -> Vec<(Split, Then)> {
        around
            .iter()
            .flat_map(|x| {
                [
                    (split, Then::CollapseOnto(*x)),
                    (split, Then::CollapseInto(*x)),
                ]
            })
            .chain([(split, Then::Relocate)])
            .collect()
    }

    /// A read-only evaluator on the mesh as it is now.
    fn judge(&self) -> Judge<'_, 's> {
        Judge {
            mesh: self.mesh,
            field: self.field,
            model: self.model,
            rules: self.rules,
            cavity_rules: self.cavity_rules,
            memory: &self.failed_relocations,
            stats: ShapeStats::default(),
            failed: Vec::new(),
        }
    }

    /// Take in what a [`Judge`] counted and the relocation failures it found.
    fn absorb(&mut self, (stats, failed): Counts) {
        self.stats.merge(&stats);
        for (v, at, veto) in failed {
            self.failed_relocations.insert(v, (at, veto));
        }
    }

    /// Table 2's read-only part for each of `tets`, on the mesh as it is now, in parallel;
    /// the result does not depend on the number of threads.
    fn read_only_parts(&self, tets: &[[VertId; 4]]) -> Vec<(Prefix, Counts)> {
        let part = |tv: &[VertId; 4]| {
            let mut j = self.judge();
            let p = j.prefix(*tv);
            (p, j.into_counts())
        };
        // Handing a few tets to the pool costs more than it saves.
        if tets.len() < MIN_PARALLEL || rayon::current_num_threads() == 1 {
            tets.iter().map(part).collect()
        } else {
            // One task per tet: a round holds at most ROUND_TAKE, and judgements differ in
            // cost by more than rayon's default splitting evens out (on cube_hole's wall,
            // rounds of 64 tets or more ran 1.54x faster on 2 threads than on 1).
            tets.par_iter().with_max_len(1).map(part).collect()
        }
    }

    /// The rest of Table 2 after its read-only part: level 2's compounds (tried by applying
    /// and undoing them), else level 3's move found with the read-only part, rebuilt over the
    /// star as the trials left it.
    fn finish(&mut self, prefix: Prefix) -> Option<Candidate> {
        match prefix {
            Prefix::Chosen(c) => c.map(|c| *c),
            Prefix::Compounds(Compounds {
                tried,
                splits,
                futile,
                relocation,
            }) => {
                self.skip_futile(&futile);
                if let Some((_, c)) = self.best_compound(tried, splits) {
                    return Some(c);
                }
                let mv = relocation?;
                let c = Cavity::move_vertex(self.mesh, mv.vert, mv.pos, mv.params);
                match c.assess(self.mesh, self.field, &self.cavity_rules) {
                    Ok(_) => Some(Candidate::Single(c, Kind::Relocate)),
                    Err(veto) => {
                        self.stats.vetoes.add(veto);
                        None
                    }
                }
            }
        }
    }

    /// Apply the chosen candidate; returns the tets it created.
    fn apply(&mut self, c: Candidate) -> Vec<TetId> {
        match c {
            Candidate::Single(c, k) => {
                self.count(k);
                c.apply(self.mesh, self.field).tets
            }
            Candidate::Compound(s, t) => {
                let mut log = Steps::new(self.mesh.clock());
                let ok = self.run_compound(s, t, &mut log).is_ok();
                debug_assert!(ok, "a compound that was evaluated applies again");
                if !ok {
                    self.undo_all(log);
                    return Vec::new();
                }
                self.count(match t {
                    Then::CollapseOnto(_) | Then::CollapseInto(_) => Kind::SplitCollapse,
                    Then::Relocate => Kind::SplitRelocate,
                    Then::SplitAndCollapse(..) => Kind::DoubleSplitCollapse,
                });
                log.created
                    .iter()
                    .filter_map(|h| self.mesh.resolve_tet(*h))
                    .collect()
            }
        }
    }

    fn count(&mut self, k: Kind) {
        let s = &mut self.stats;
        match k {
            Kind::EdgeSwap => s.edge_swaps += 1,
            Kind::BoundarySwap => s.boundary_swaps += 1,
            Kind::FaceSwap => s.face_swaps += 1,
            Kind::SplitCollapse => s.split_collapses += 1,
            Kind::SplitRelocate => s.split_relocations += 1,
            Kind::DoubleSplitCollapse => s.double_split_collapses += 1,
            Kind::Relocate => s.relocations += 1,
            Kind::ShortCollapse => s.short_edge_collapses += 1,
        }
    }
}

/// A tet an operation of a round created, as [`Corrector::measure_created`] found it.
struct NewTet {
    handle: TetHandle,
    /// Its edges shorter than `L_low`, ends in id order.
    short: Vec<[VertId; 2]>,
    /// Whether it goes on the list ([`Corrector::listable`]).
    listable: bool,
}

/// Undo records and measures of a compound being tried.
struct Steps {
    clock: u64,
    before: f64,
    created: Vec<TetHandle>,
    undo: Vec<Undo>,
}

impl Steps {
    fn new(clock: u64) -> Self {
        Steps {
            clock,
            before: f64::INFINITY,
            created: Vec::new(),
            undo: Vec::new(),
        }
    }
}

/// Improve the tets below `rules.threshold` (Fig. 21 with Tables 1-2). Every applied
/// operation strictly raises the worst η' of the tets it replaces, creates no edge longer than
/// `rules.l_cap` and no tet below `rules.flat` (unless in place of a flatter one), and keeps
/// every cell on its model entity
/// (boundary vertices it creates are placed on the CAD). Returns the statistics and the new
/// edges shorter than `rules.l_low` it created, for coarsening.
pub fn correct_shapes(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    model: &dyn GeometricModel,
    rules: &ShapeRules,
    scope: Scope,
    status: Option<&crate::progress::Status>,
) -> (ShapeStats, Vec<[VertId; 2]>) {
    let mut c = Corrector {
        mesh,
        field,
        model,
        rules: *rules,
        cavity_rules: Rules {
            flat: rules.flat,
            max_length: rules.l_cap,
            quality: QualityRule::Improve,
        },
        stats: ShapeStats::default(),
        short: Vec::new(),
        failed_relocations: IdMap::default(),
    };
    let tets: Vec<TetId> = match scope {
        Scope::All => c.mesh.tets().collect(),
        Scope::AroundVertices(vs) => {
            let mut t: Vec<TetId> = vs
                .iter()
                .filter(|v| c.mesh.is_vert_alive(**v))
                .flat_map(|v| c.mesh.vert_tets(*v).iter().copied())
                .collect();
            t.sort_unstable();
            t.dedup();
            t
        }
    };
    let mut poor: Vec<(f64, TetHandle)> = tets
        .into_iter()
        .map(|t| c.mesh.tet_handle(t))
        .filter(|h| c.listable(h.id))
        .map(|h| (c.field.tet_quality(c.mesh, h.id), h))
        .collect();
    poor.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    // A deque: a round takes from the front and puts back only what it looked at, so it
    // costs O(ROUND_SCAN), not O(list).
    let mut list: VecDeque<TetHandle> = poor.into_iter().map(|(_, h)| h).collect();
    c.stats.listed = list.len();
    let budget = list.len() * MAX_OPS_PER_LISTED;
    // Rounds: the listed tets whose stars touch no star of a tet taken before them in this
    // round are taken, Table 2's read-only part is found for all of them at once (in
    // parallel), and each is finished and applied in list order; the others wait for the
    // next round, ahead of the tets the round creates. An operation for a tet changes only
    // tets of its stars, and its read-only part reads only those, so what was found for each
    // taken tet still holds when its turn comes.
    let mut ever: Vec<TetHandle> = list.iter().copied().collect();
    // Per vertex, the last round in which it was a vertex of a taken tet's star: two tets'
    // stars share a tet exactly when a vertex of one is in the other's stars.
    let mut taken_in: Vec<u32> = Vec::new();
    let mut round = 0u32;
    // On a mesh with slit faces one tet per round (the one-at-a-time order): a cavity's slit
    // rule reads the away normal of each of its vertices on a slit, from triangles beyond
    // the stars, which another tet of the round could turn.
    let take = if c.mesh.slit_faces().is_empty() {
        ROUND_TAKE
    } else {
        1
    };
    while !list.is_empty() && c.stats.applied() < budget {
        round += 1;
        taken_in.resize(c.mesh.vert_capacity(), 0);
        let mut waiting = Vec::new();
        let mut taken = Vec::new();
        let scan = list.len().min(ROUND_SCAN);
        for h in list.drain(..scan) {
            if taken.len() == take {
                waiting.push(h);
                continue;
            }
            let Some(t) = c.mesh.resolve_tet(h) else {
                continue;
            };
            let tv = c.mesh.tet(t);
            if c.field.tet_quality(c.mesh, t) >= rules.threshold {
                continue;
            }
            if tv.iter().any(|v| taken_in[v.idx()] == round) {
                waiting.push(h);
                continue;
            }
            for v in tv {
                mark_closed_neighbourhood(c.mesh, v, &mut taken_in, round);
            }
            taken.push(tv);
        }
        // The waiting ones go back to the front, ahead of the rest and of what the round
        // creates (appended at the back).
        push_front(&mut list, waiting);
        c.stats.rounds += 1;
        c.stats.parallel_rounds += usize::from(taken.len() >= MIN_PARALLEL);
        let found = c.read_only_parts(&taken);
        let mut created = Vec::new();
        for (prefix, counted) in found {
            if c.stats.applied() >= budget {
                break;
            }
            c.absorb(counted);
            let Some(cand) = c.finish(prefix) else {
                continue;
            };
            let made = c.apply(cand);
            created.extend(made.into_iter().map(|t| c.mesh.tet_handle(t)));
        }
        // The round's new tets, measured on the pool: each is within the stars of its own
        // candidate, which no later candidate of the round touched, so it is as its
        // operation left it.
        for t in c.measure_created(&created) {
            c.short.extend(t.short);
            if t.listable {
                list.push_back(t.handle);
                ever.push(t.handle);
            }
        }
        if let Some(st) = status {
            st.set_tets(c.mesh.n_tets());
            st.set_work(ever.len().saturating_sub(list.len()), ever.len());
        }
    }
    c.stats.left = ever
        .iter()
        .filter_map(|h| c.mesh.resolve_tet(*h))
        .filter(|t| c.field.tet_quality(c.mesh, *t) < rules.threshold)
        .count();
    let mut short = std::mem::take(&mut c.short);
    // Equal keys are equal values: any unstable sort gives this order.
    short.par_sort_unstable();
    short.dedup();
    short.retain(|[a, b]| c.mesh.is_vert_alive(*a) && c.mesh.has_edge(*a, *b));
    (c.stats, short)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures;
    use crate::metric::Isotropic;
    use cadapt_geometry::analytic::AxisBox;

    fn worst(mesh: &Mesh, field: &MeshMetric) -> f64 {
        mesh.tets()
            .map(|t| field.quality(mesh, mesh.tet(t)))
            .fold(f64::INFINITY, f64::min)
    }

    /// A Kuhn grid with one interior vertex pushed almost onto a face of its star: a type II
    /// sliver (and type I ones around it), all edges still of unit size.
    fn sliver_mesh() -> (Mesh, VertId) {
        let mut m = fixtures::kuhn_grid(3);
        let v = fixtures::vertex_at(&m, DVec3::splat(1.0 / 3.0));
        // The tet of v's star whose opposite face is farthest: move v to 97 % of the way
        // to that face's centroid.
        let (t, _) = m
            .vert_tets(v)
            .iter()
            .map(|t| (*t, m.tet_volume(*t)))
            .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
            .unwrap();
        let face: Vec<VertId> = m.tet(t).into_iter().filter(|w| *w != v).collect();
        let c = face.iter().fold(DVec3::ZERO, |s, w| s + m.coord(*w)) / 3.0;
        let x = m.coord(v) + (c - m.coord(v)) * 0.97;
        m.set_coord(v, x);
        (m, v)
    }

    #[test]
    fn table_2_removes_a_sliver_and_leaves_a_valid_mesh() {
        let model = AxisBox::unit();
        let src = Isotropic::new(1.0 / 3.0).unwrap();
        let (mut m, _) = sliver_mesh();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        let w0 = worst(&m, &field);
        assert!(w0 > 0.0 && w0 < 0.05, "a sliver to start with: {w0}");
        let rules = ShapeRules {
            threshold: 0.2,
            l_cap: 2f64.sqrt() * 1.5,
            l_low: 0.5f64.sqrt(),
            flat: 1e-6,
            l_sized: f64::INFINITY,
        };
        let vol: f64 = m.tets().map(|t| m.tet_volume(t)).sum();
        let (s, _short) = correct_shapes(&mut m, &mut field, &model, &rules, Scope::All, None);
        assert!(s.listed > 0 && s.applied() > 0, "{s:?}");
        assert!(s.type_i + s.type_ii > 0);
        let w1 = worst(&m, &field);
        assert!(w1 > 4.0 * w0, "worst η' {w0} -> {w1}: {s:?}");
        assert!(m.check().is_empty(), "{:?}", m.check());
        let v2: f64 = m.tets().map(|t| m.tet_volume(t)).sum();
        assert!((vol - v2).abs() < 1e-12);
    }

    #[test]
    fn a_compound_is_tried_undone_and_leaves_the_mesh_as_it_was() {
        let model = AxisBox::unit();
        let src = Isotropic::new(1.0 / 3.0).unwrap();
        let (mut m, _) = sliver_mesh();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        let before = m.clone();
        let mut c = test_corrector(&mut m, &mut field, &model);
        let t = c.mesh.tets().next().unwrap();
        let tv = c.mesh.tet(t);
        let split = Split::Edge([tv[0], tv[1]], 0.5);
        let cands = vec![(split, Then::Relocate), (split, Then::CollapseOnto(tv[2]))];
        let _ = c.best_compound(cands, Vec::new());
        assert!(m.check().is_empty());
        // Exactly as it was: the same tets in the same slots with the same handles.
        assert_eq!(m.exact_state(), before.exact_state());
    }

    /// A corrector with a 0.2 threshold and a length cap of 10 (metric space).
    fn test_corrector<'a, 'm, 's>(
        mesh: &'a mut Mesh,
        field: &'a mut MeshMetric<'s>,
        model: &'m dyn GeometricModel,
    ) -> Corrector<'a, 'm, 's> {
        Corrector {
            mesh,
            field,
            model,
            rules: ShapeRules {
                threshold: 0.2,
                l_cap: 10.0,
                l_low: 0.1,
                flat: 1e-6,
                l_sized: f64::INFINITY,
            },
            cavity_rules: Rules {
                flat: 1e-6,
                max_length: 10.0,
                quality: QualityRule::Improve,
            },
            stats: ShapeStats::default(),
            short: Vec::new(),
            failed_relocations: IdMap::default(),
        }
    }

    /// Compounds that share a split are tried on one application of it: the choice and its
    /// worst η' are those of trying each compound alone, from scratch.
    #[test]
    fn compounds_sharing_a_split_choose_as_compounds_tried_alone() {
        let model = AxisBox::unit();
        let src = Isotropic::new(1.0 / 6.0).unwrap();
        let mut m = scrambled_grid();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        let mut c = test_corrector(&mut m, &mut field, &model);
        // The poor tets' own level 2 lists, as Table 2's read-only part makes them.
        let poor: Vec<TetId> = c
            .mesh
            .tets()
            .filter(|t| c.field.tet_quality(c.mesh, *t) < 0.2)
            .collect();
        let (mut compared, mut chosen) = (0, 0);
        for t in poor {
            let tv = c.mesh.tet(t);
            let Prefix::Compounds(Compounds {
                mut tried, futile, ..
            }) = c.judge().prefix(tv)
            else {
                continue;
            };
            // The futile ones too, to compare more.
            tried.extend(futile);
            let cands = tried;
            // Alone: each compound applied from scratch and undone.
            let mut alone: Option<(f64, usize)> = None;
            for (i, (s, th)) in cands.iter().enumerate() {
                let mut log = Steps::new(c.mesh.clock());
                let r = c.run_compound(*s, *th, &mut log);
                let (after, before) = (c.worst_created(&log), log.before);
                c.undo_all(log);
                if r.is_ok() && after > before && alone.is_none_or(|(w, _)| after > w) {
                    alone = Some((after, i));
                }
            }
            let before = c.mesh.exact_state();
            let shared = c.best_compound(cands.clone(), Vec::new());
            assert_eq!(
                c.mesh.exact_state(),
                before,
                "tet {t:?}: the mesh is given back"
            );
            match (alone, shared) {
                (None, None) => {}
                (Some((w, i)), Some((ws, Candidate::Compound(s, th)))) => {
                    assert_eq!(w.to_bits(), ws.to_bits(), "tet {t:?}");
                    assert_eq!(
                        (cands[i].0, format!("{:?}", cands[i].1)),
                        (s, format!("{th:?}"))
                    );
                    chosen += 1;
                }
                (a, b) => panic!("tet {t:?}: alone {a:?}, shared {:?}", b.map(|x| x.0)),
            }
            compared += 1;
        }
        assert!(
            compared >= 20 && chosen > 0,
            "{compared} compared, {chosen} chosen"
        );
    }

    /// A 6³ Kuhn grid whose interior vertices are all moved by up to a quarter cell, in
    /// directions from a fixed hash: poor tets everywhere, many with disjoint stars.
    fn scrambled_grid() -> Mesh {
        let n = 6;
        let mut m = fixtures::kuhn_grid(n);
        let h = 1.0 / n as f64;
        let vs: Vec<VertId> = m.verts().collect();
        for v in vs {
            if m.vert_class(v).is_some_and(|e| e.dim == 3) {
                let k = u64::from(v.0).wrapping_mul(0x9e37_79b9_7f4a_7c15);
                let c = |s: u32| ((k >> s) & 0xff) as f64 / 255.0 - 0.5;
                let d = DVec3::new(c(8), c(24), c(40)) * (0.5 * h);
                m.set_coord(v, m.coord(v) + d);
            }
        }
        assert!(m.check().is_empty(), "{:?}", m.check());
        m
    }

    #[test]
    fn shape_correction_does_not_depend_on_the_thread_count() {
        let model = AxisBox::unit();
        let src = Isotropic::new(1.0 / 6.0).unwrap();
        let rules = ShapeRules {
            threshold: 0.2,
            l_cap: 2.0,
            l_low: 0.5,
            flat: 1e-6,
            l_sized: f64::INFINITY,
        };
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut m = scrambled_grid();
                let mut field = MeshMetric::new(&src, &m).unwrap();
                let (s, short) =
                    correct_shapes(&mut m, &mut field, &model, &rules, Scope::All, None);
                (m, s, short)
            })
        };
        let (a, sa, short_a) = run(1);
        // The rounds judged together must be there, or the threads had nothing to share.
        assert!(
            sa.parallel_rounds > 0 && sa.applied() > 50,
            "{} parallel rounds of {}, {} operations",
            sa.parallel_rounds,
            sa.rounds,
            sa.applied()
        );
        assert!(a.check().is_empty(), "{:?}", a.check());
        for threads in [2, 3] {
            let (b, sb, short_b) = run(threads);
            assert_eq!(sa, sb, "{threads} threads");
            assert_eq!(short_a, short_b);
            assert_eq!(a.vert_capacity(), b.vert_capacity());
            for v in a.verts() {
                assert_eq!(a.coord(v).to_array(), b.coord(v).to_array());
            }
            let ta: Vec<_> = a.tets().map(|t| a.tet(t)).collect();
            let tb: Vec<_> = b.tets().map(|t| b.tet(t)).collect();
            assert_eq!(ta, tb, "{threads} threads");
        }
    }
}
