//! Mesh optimization past sliver removal (issue 21): after the loop has sized the mesh, the
//! tets below a target η' (metric space) and the vertices around them are improved by edge
//! swaps and vertex smoothing, in passes, until a pass gains less than a stated amount.
//!
//! - **Swaps.** Each edge of a listed tet below [`OptimizeRules::swap_below`] (its three
//!   longest in metric space, of small enough rings: [`MAX_SWAP_RING`],
//!   [`MAX_FACE_SWAP_RING`]) offers its best swap (interior edges: every triangulation of the
//!   ring; edges on a model face: the two half-rings within it; model edges are never
//!   swapped), applied if it raises the worst η' of the tets it replaces
//!   ([`crate::ops::raising_swap_reading`]).
//! - **Smoothing.** Each vertex of a listed tet is moved towards the length-weighted mean of
//!   its edges' mid-points, then up its star's Σ log η' ([`crate::ops::smooth_vertex`]),
//!   where that raises its star's worst η', or keeps it and raises the star's sum;
//!   boundary vertices move on their model entity, model vertices stay.
//!
//! Every change is a cavity judged under the loop's rules: no inverted or flat tet, no new
//! edge longer than `L_up`, no worst η' lower than before, no cell off its model entity.
//!
//! **Rounds, in parallel.** Both are worked in rounds, as coarsening is: a round takes, in
//! list order, candidates whose closed neighbourhoods (a vertex and its neighbours; a tet's
//! four vertices and theirs) are disjoint from those taken before it, judges them on the
//! rayon pool over the unchanged mesh, and applies them in list order, each only if what it
//! read still holds; a stale one waits for the next round. A smoothing reads only its
//! vertex's star, so it holds while no tet around the vertex has changed since the round
//! began ([`Mesh::star_stamp`]); a found swap, while its new edges exist nowhere else (its
//! ring is its own); a refused swap, always when it read only the tets around its edge
//! (which the round gave it alone), else while no tet around its ring's vertices has
//! changed.
//! The result does not depend on the number of threads.
//!
//! Only the choice of a round's candidates and the application are serial: the vertices a
//! judgement's holding depends on (its region) are found by the judgement itself, on the
//! pool, and a round's choice of swaps walks the edge's tets without collecting them. On
//! `iso:0.025` that took the serial part of the stage's swap rounds from 0.84 s to 0.36 s
//! (2 threads), with the same output.

use crate::cavity::{Cavity, QualityRule, Rules, VetoCounts, V};
use crate::mesh::{IdMap, Mesh, TetId, VertId, TET_EDGES};
use crate::metric::MeshMetric;
use crate::ops::{raising_swap_reading, smooth_vertex};
use crate::rounds::{mark_closed_neighbourhood, push_front};
use crate::stats::{quality_histogram, Histogram};
use cadapt_geometry::GeometricModel;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::VecDeque;

/// Limits of an optimization run, in metric space.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct OptimizeRules {
    /// Tets below this η' are listed, with the vertices around them.
    pub target: f64,
    /// Listed tets below this η' also offer their edges' swaps (swaps cost tens of
    /// evaluations each; smoothing, a few). The driver sets it to `target`: on `iso:0.025`
    /// (one pass) 0.35 gave 32.4 % of tets at η' ≥ 0.7, 0.5 gave 35.0 % and 0.7 35.4 %, for
    /// a stage time within the host's noise (4.1-4.6 s).
    pub swap_below: f64,
    /// Passes at most.
    pub passes: usize,
    /// A pass that raises the share of tets at or above `target` by less than this (a
    /// fraction of all tets) is the last.
    pub min_gain: f64,
    /// No new edge may be longer than this (`L_up`).
    pub l_cap: f64,
    /// The lower end of the length band (`L_low`): smoothing may not move an edge of the
    /// vertex out of `[l_low, l_cap]`.
    pub l_low: f64,
    /// A tet with η' below this counts as flat.
    pub flat: f64,
}

/// What an optimization run did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct OptimizeStats {
    /// Passes made.
    pub passes: usize,
    /// Share of tets with η' at or above the target before the first pass.
    pub above_target_before: f64,
    /// The same after the last.
    pub above_target_after: f64,
    /// The η' histogram of every tet before the first pass (ten bins on [0, 1]; None when
    /// no pass ran).
    pub quality_before: Option<Histogram>,
    /// The same after the last pass.
    pub quality_after: Option<Histogram>,
    /// Vertices judged for smoothing.
    pub smooth_judged: usize,
    /// Vertices moved.
    pub smoothed: usize,
    /// Edges whose swap was judged.
    pub swap_judged: usize,
    /// Swaps applied (interior and on model faces).
    pub swaps: usize,
    /// Judgements dropped because an earlier change of their round reached their region.
    pub stale: usize,
    /// Rounds made (smoothing and swaps).
    pub rounds: usize,
    /// Rounds with enough candidates to be judged on the rayon pool (they are when it has
    /// more than one thread; the count does not depend on it).
    pub parallel_rounds: usize,
    /// Refusals by reason.
    pub vetoes: VetoCounts,
}

impl OptimizeStats {
    /// Add every count of `o` (the shares are `o`'s when it ran).
    pub fn merge(&mut self, o: &OptimizeStats) {
        if o.passes > 0 {
            if self.passes == 0 {
                self.above_target_before = o.above_target_before;
                self.quality_before.clone_from(&o.quality_before);
            }
            self.above_target_after = o.above_target_after;
            self.quality_after.clone_from(&o.quality_after);
        }
        self.passes += o.passes;
        self.smooth_judged += o.smooth_judged;
        self.smoothed += o.smoothed;
        self.swap_judged += o.swap_judged;
        self.swaps += o.swaps;
        self.stale += o.stale;
        self.rounds += o.rounds;
        self.parallel_rounds += o.parallel_rounds;
        self.vetoes.merge(&o.vetoes);
    }
}

/// A round takes at most this many candidates, among at most [`ROUND_SCAN`] waiting ones.
const ROUND_TAKE: usize = 512;
/// Waiting candidates a round looks at.
const ROUND_SCAN: usize = 4096;
/// Fewer taken candidates than this are judged on the calling thread.
const MIN_PARALLEL: usize = 8;

/// Share of live tets with η' at or above `target`.
fn share_above(mesh: &Mesh, field: &MeshMetric, target: f64) -> f64 {
    let n = mesh.n_tets().max(1);
    let above = (0..mesh.tet_capacity())
        .into_par_iter()
        .map(TetId::from_idx)
        .filter(|t| mesh.is_tet_alive(*t) && field.tet_quality(mesh, *t) >= target)
        .count();
    above as f64 / n as f64
}

/// The live tets below `target`, in id order.
fn below(mesh: &Mesh, field: &MeshMetric, target: f64) -> Vec<TetId> {
    (0..mesh.tet_capacity())
        .into_par_iter()
        .map(TetId::from_idx)
        .filter(|t| mesh.is_tet_alive(*t) && field.tet_quality(mesh, *t) < target)
        .collect()
}

/// Whether optimization judges the swap of edge `ab`: an interior edge of at most
/// [`MAX_SWAP_RING`] tets, or one on a model face of at most [`MAX_FACE_SWAP_RING`]. The
/// larger rings cost the most triangulations (14 and 42 for 6 and 7 tets) and almost never
/// have one that raises their worst η' once the loop has corrected the slivers: judged on
/// the seed's 4.1, the planar 4.1, the curved wall and `iso:0.025` (one pass after b179f01,
/// every listed edge), swaps raised 0.1-0.4 % of the interior rings of 6 tets,
/// none of 7 or 8, and 0.1-0.4 % of the face edges with 3 tets, against 16-17 % of the
/// interior rings of 4 and of the face edges with 2. On `iso:0.025` the larger rings were
/// 235K of the 580K judged edges and gave 734 of the 45.6K swaps.
fn swap_judged(mesh: &Mesh, a: VertId, b: VertId) -> bool {
    let n = mesh.edge_tets_iter(a, b).count();
    if mesh.has_edge_tri(a, b) {
        n <= MAX_FACE_SWAP_RING
    } else {
        n <= MAX_SWAP_RING
    }
}

/// The largest ring of an interior edge whose swap optimization judges.
pub const MAX_SWAP_RING: usize = 5;
/// The largest ring (tets around it) of an edge on a model face whose swap optimization
/// judges.
pub const MAX_FACE_SWAP_RING: usize = 2;

/// Edges of tet `t` a swap is tried on: its [`SWAP_EDGES_PER_TET`] longest in metric space
/// (ends in id order). A sliver's two nearly crossing edges and a cap's base are its longest;
/// swapping the short edges of a bad tet rarely raises it.
fn longest_edges(mesh: &Mesh, field: &MeshMetric, t: TetId) -> Vec<[VertId; 2]> {
    let tv = mesh.tet(t);
    let mut e: Vec<(f64, [VertId; 2])> = TET_EDGES
        .iter()
        .map(|[i, j]| {
            let (a, b) = (tv[*i].min(tv[*j]), tv[*i].max(tv[*j]));
            (field.length(mesh, a, b), [a, b])
        })
        .collect();
    e.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)));
    e.into_iter()
        .take(SWAP_EDGES_PER_TET)
        .map(|(_, e)| e)
        .collect()
}

/// Edges per listed tet whose swap is tried: its longest in metric space (a sliver's two
/// nearly crossing edges and a cap's base are among them).
pub const SWAP_EDGES_PER_TET: usize = 3;

/// Optimize `mesh` under `rules` (see the module documentation). Every applied change keeps
/// every tet positive and at least as good as the worst it replaces, every new edge at most
/// `rules.l_cap` long, and every cell on its model entity.
pub fn optimize(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    model: &dyn GeometricModel,
    rules: &OptimizeRules,
    status: Option<&crate::progress::Status>,
) -> OptimizeStats {
    let mut stats = OptimizeStats::default();
    if rules.passes == 0 {
        return stats;
    }
    let cavity_rules = Rules {
        flat: rules.flat,
        max_length: rules.l_cap,
        quality: QualityRule::NoDrop,
    };
    // A swap must raise the worst of what it replaces: the rule shape correction uses.
    let swap_rules = Rules {
        quality: QualityRule::Improve,
        ..cavity_rules
    };
    let mut share = share_above(mesh, field, rules.target);
    stats.above_target_before = share;
    let histogram = |mesh: &Mesh, field: &MeshMetric| {
        quality_histogram(mesh.tets().map(|t| field.tet_quality(mesh, t)))
    };
    stats.quality_before = Some(histogram(mesh, field));
    let mut memory = Refusals::default();
    for pass in 0..rules.passes {
        // A pass reads only the refusals of the passes before it: the last one records none
        // (on `iso:0.016`, 2.9M tets, they were millions of entries).
        memory.recording = pass + 1 < rules.passes;
        stats.passes += 1;
        let listed = below(mesh, field, rules.target);
        let band = [rules.l_low, rules.l_cap];
        swap_listed(
            mesh,
            field,
            model,
            &swap_rules,
            rules.swap_below,
            &listed,
            &mut stats,
        );
        smooth_listed(
            mesh,
            field,
            model,
            &cavity_rules,
            band,
            &listed,
            &mut memory,
            &mut stats,
        );
        if let Some(st) = status {
            st.set_tets(mesh.n_tets());
        }
        let now = share_above(mesh, field, rules.target);
        let gain = now - share;
        share = now;
        if gain < rules.min_gain {
            break;
        }
    }
    stats.above_target_after = share;
    stats.quality_after = Some(histogram(mesh, field));
    stats
}

/// The swap pass of one optimization pass: the listed tets' edges (see the module
/// documentation) judged and applied in rounds.
#[allow(clippy::too_many_arguments)]
fn swap_listed(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    model: &dyn GeometricModel,
    rules: &Rules,
    swap_below: f64,
    listed: &[TetId],
    stats: &mut OptimizeStats,
) {
    // Each edge once, though several listed tets hold it.
    // The lists are built on the pool (sorted, so in an order that does not depend on
    // it): hundreds of thousands of listed tets on an `iso:0.025` run.
    let mut edges: Vec<[VertId; 2]> = listed
        .par_iter()
        .filter(|t| field.tet_quality(mesh, **t) < swap_below)
        .flat_map_iter(|t| longest_edges(mesh, field, *t))
        .collect();
    edges.par_sort_unstable();
    edges.dedup();
    // The ring sizes on the pool too (on the driver thread they were an eighth of the
    // stage's serial samples on `iso:0.025`), the list kept in place (a second list beside
    // the first, with its capacity from before `dedup`, raised the peak at 3M tets by 5 %).
    let keep: Vec<bool> = edges
        .par_iter()
        .map(|[a, b]| swap_judged(mesh, *a, *b))
        .collect();
    let mut kept = keep.iter();
    edges.retain(|_| kept.next() == Some(&true));
    edges.shrink_to_fit();
    swap_pass(mesh, field, model, rules, edges, stats);
}

/// The smoothing pass of one optimization pass: every vertex of the listed tets still alive,
/// judged and applied in rounds.
#[allow(clippy::too_many_arguments)]
fn smooth_listed(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    model: &dyn GeometricModel,
    rules: &Rules,
    band: [f64; 2],
    listed: &[TetId],
    memory: &mut Refusals,
    stats: &mut OptimizeStats,
) {
    let mut verts: Vec<VertId> = listed
        .par_iter()
        .filter(|t| mesh.is_tet_alive(**t))
        .flat_map_iter(|t| mesh.tet(*t))
        .collect();
    verts.par_sort_unstable();
    verts.dedup();
    verts.shrink_to_fit();
    smooth_pass(mesh, field, model, rules, band, verts, memory, stats);
}

/// Refused vertices, with the mesh clock of the refusal: a vertex's smoothing reads only
/// its star (positions, metrics and cells around it), so while [`Mesh::star_stamp`] of the
/// vertex is not younger it is refused again and not judged. A smoothed vertex is kept here
/// too, with the clock after its move: it is smoothed again only once a change around it
/// renews its star (on `iso:0.025`, two passes, that skipped 5,400 of 270,000 judgements).
/// Swaps are not remembered: their refusals, kept by the stamps of the edge's two ends until
/// 3a47304, spared 21 of 737,000 judgements there (the smoothing between the passes renews
/// nearly every ring) for millions of entries at 3M tets.
#[derive(Default)]
struct Refusals {
    verts: IdMap<VertId, (u64, u64)>,
    /// Whether refusals are remembered (a pass after this one may read them).
    recording: bool,
}

impl Refusals {
    fn vert_holds(&self, mesh: &Mesh, v: VertId) -> bool {
        self.verts
            .get(&v)
            .is_some_and(|(birth, at)| mesh.vert_birth(v) == *birth && mesh.star_stamp(v) <= *at)
    }
    fn refuse_vert(&mut self, mesh: &Mesh, v: VertId) {
        if self.recording {
            self.verts.insert(v, (mesh.vert_birth(v), mesh.clock()));
        }
    }
}

/// Whether a judgement made at `began` still holds for a candidate with closed
/// neighbourhood `region`: no tet around any of its vertices changed since.
fn unchanged(mesh: &Mesh, region: &[VertId], began: u64) -> bool {
    region.iter().all(|u| mesh.star_stamp(*u) <= began)
}

/// Whether every edge of `c`'s new tets between existing vertices is either one of its
/// removed tets' or not in the mesh: applying `c` makes no edge that exists elsewhere.
fn new_edges_free(mesh: &Mesh, c: &Cavity) -> bool {
    c.add_tets.iter().all(|(tv, _)| {
        TET_EDGES.iter().all(|[i, j]| match (tv[*i], tv[*j]) {
            (V::Old(p), V::Old(q)) => {
                c.remove_tets.iter().any(|t| {
                    let x = mesh.tet(*t);
                    x.contains(&p) && x.contains(&q)
                }) || !mesh.has_edge(p, q)
            }
            _ => true,
        })
    })
}

/// Take, from the front of `queue`, candidates that `claim` accepts (at most [`ROUND_TAKE`]
/// among [`ROUND_SCAN`]); the others go back to the front of the queue, in their order.
/// `claim` answers None for a dead candidate (dropped), `Some(false)` for one in conflict
/// with those taken (it waits), and `Some(true)` for one it takes. O(scanned): the queue is
/// a deque, so a round never moves the candidates it does not look at.
fn take_round<H: Copy>(
    mesh: &Mesh,
    queue: &mut VecDeque<H>,
    mut claim: impl FnMut(&Mesh, H) -> Option<bool>,
) -> Vec<H> {
    let scan = queue.len().min(ROUND_SCAN);
    let mut taken = Vec::new();
    let mut waiting = Vec::new();
    for h in queue.drain(..scan) {
        if taken.len() == ROUND_TAKE {
            waiting.push(h);
            continue;
        }
        match claim(mesh, h) {
            None => {}
            Some(false) => waiting.push(h),
            Some(true) => taken.push(h),
        }
    }
    push_front(queue, waiting);
    taken
}

/// A judgement of one candidate: the cavity to apply or why not, and the vertices whose
/// stars it read (its region), checked at application. Found with the judgement, on the
/// pool, over the unchanged mesh.
struct Judgement {
    found: Result<Cavity, crate::cavity::Veto>,
    region: Vec<VertId>,
}

/// Judge `taken` with `judge`, in parallel when there are enough; the result does not depend
/// on the number of threads.
fn judge_all<H: Sync>(
    taken: &[H],
    stats: &mut OptimizeStats,
    judge: impl Fn(&H) -> Judgement + Sync,
) -> Vec<Judgement> {
    stats.rounds += 1;
    if taken.len() < MIN_PARALLEL {
        return taken.iter().map(judge).collect();
    }
    stats.parallel_rounds += 1;
    if rayon::current_num_threads() == 1 {
        taken.iter().map(judge).collect()
    } else {
        taken.par_iter().map(&judge).collect()
    }
}

/// What applying one round's judgements did ([`apply_round`]).
struct RoundApplied<H> {
    /// Candidates whose region changed since the round began, in list order: they wait for
    /// the next round.
    stale: Vec<H>,
    /// Judgements that held.
    judged: usize,
    /// Of those, cavities applied.
    applied: usize,
}

/// Apply a round's judgements `found` (one per `taken` candidate) in list order: a
/// candidate for which `holds` (given the mesh as it is now, the candidate's region, its
/// judgement and the clock when the round began) says no is stale; else its cavity is
/// applied, or its veto counted in `vetoes`, and `judged` is told of it.
fn apply_round<H>(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    taken: Vec<H>,
    found: Vec<Judgement>,
    vetoes: &mut VetoCounts,
    mut judged: impl FnMut(&Mesh, H),
    holds: impl Fn(&Mesh, &[VertId], &Result<Cavity, crate::cavity::Veto>, u64) -> bool,
) -> RoundApplied<H> {
    let began = mesh.clock();
    let mut done = RoundApplied {
        stale: Vec::new(),
        judged: 0,
        applied: 0,
    };
    for (h, j) in taken.into_iter().zip(found) {
        if !holds(mesh, &j.region, &j.found, began) {
            done.stale.push(h);
            continue;
        }
        done.judged += 1;
        match j.found {
            Ok(c) => {
                // Candidates are bare ids, valid for the whole stage: it removes no vertex.
                debug_assert!(c.remove_verts.is_empty());
                c.apply(mesh, field);
                done.applied += 1;
                judged(mesh, h);
            }
            Err(v) => {
                vetoes.add(v);
                judged(mesh, h);
            }
        }
    }
    done
}

#[allow(clippy::too_many_arguments)]
fn smooth_pass(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    model: &dyn GeometricModel,
    rules: &Rules,
    band: [f64; 2],
    verts: Vec<VertId>,
    memory: &mut Refusals,
    stats: &mut OptimizeStats,
) {
    let mut verts = verts;
    verts.retain(|v| !memory.vert_holds(mesh, *v));
    let mut taken_in = vec![0u32; mesh.vert_capacity()];
    let mut round = 0u32;
    let mut queue = VecDeque::from(verts);
    while !queue.is_empty() {
        round += 1;
        taken_in.resize(mesh.vert_capacity(), 0);
        // Vertices never neighbours of one another: a move changes only the tets around its
        // vertex, which no other taken vertex's smoothing reads. A smoothing reads only its
        // vertex's star, and any change to that star makes a tet holding the vertex, so the
        // vertex's own stamp is all that is checked at application: a move of a vertex two
        // edges away renews its neighbours' stars but not this one. (Checking the whole
        // closed neighbourhood, as until 65e5404, dropped as stale 87,959 smoothing
        // judgements of an `iso:0.025` run on the cube, each of which still held.) On a
        // mesh with slit faces, whose rule reads triangles beyond the star, the
        // neighbourhood is checked.
        let slit = !mesh.slit_faces().is_empty();
        let taken = take_round(mesh, &mut queue, |m, h| {
            let v = h;
            debug_assert!(m.is_vert_alive(v), "optimization removes no vertex");
            if taken_in[v.idx()] == round {
                return Some(false);
            }
            mark_closed_neighbourhood(m, v, &mut taken_in, round);
            Some(true)
        });
        let found = {
            let (m, f) = (&*mesh, &*field);
            judge_all(&taken, stats, |h| {
                let v = *h;
                let found = smooth_vertex(m, f, model, v, band)
                    .and_then(|c| c.assess(m, f, rules).map(|_| c));
                let mut region = if slit {
                    m.vert_neighbours(v)
                } else {
                    Vec::new()
                };
                region.push(v);
                Judgement { found, region }
            })
        };
        let done = apply_round(
            mesh,
            field,
            taken,
            found,
            &mut stats.vetoes,
            |m, v| memory.refuse_vert(m, v),
            |m, region, _, began| unchanged(m, region, began),
        );
        stats.smooth_judged += done.judged;
        stats.smoothed += done.applied;
        stats.stale += done.stale.len();
        push_front(&mut queue, done.stale);
    }
}

/// The best swap of edge `ab`, judged under `rules` (strict improvement, as the stage's swap
/// rules are): interior edges by every triangulation of their ring, edges on a model face by
/// the half-rings within it, edges on a model edge never. A veto if it does not raise the
/// worst η' of the tets it replaces ([`raising_swap_reading`] gives up on those early). With
/// it, whether the answer read the mesh beyond the tets around `ab` (see
/// [`raising_swap_reading`]; the rules' own tests read only the new tets' vertices).
fn swap_of(
    mesh: &Mesh,
    field: &MeshMetric,
    model: &dyn GeometricModel,
    rules: &Rules,
    [a, b]: [VertId; 2],
) -> (Result<Cavity, crate::cavity::Veto>, bool) {
    if mesh.has_edge_seg(a, b) {
        let veto = crate::cavity::Veto::Classification("an edge on a model edge is never swapped");
        return (Err(veto), false);
    }
    debug_assert_eq!(rules.quality, QualityRule::Improve);
    let (s, beyond) = raising_swap_reading(mesh, field, model, a, b);
    let found = s.and_then(|s| {
        s.cavity
            .assess_above(mesh, field, rules, f64::NEG_INFINITY)?;
        Ok(s.cavity)
    });
    (found, beyond)
}

fn swap_pass(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    model: &dyn GeometricModel,
    rules: &Rules,
    edges: Vec<[VertId; 2]>,
    stats: &mut OptimizeStats,
) {
    let mut taken_in = vec![0u32; mesh.tet_capacity()];
    let mut round = 0u32;
    let mut queue = VecDeque::from(edges);
    // On a mesh with slit faces a round takes one edge (shape correction's reason: the slit
    // rule reads triangles beyond the stars).
    let one = !mesh.slit_faces().is_empty();
    while !queue.is_empty() {
        round += 1;
        taken_in.resize(mesh.tet_capacity(), 0);
        // Edges with no tet around both: a swap changes only the tets around its edge; what
        // it reads beyond them (the edges of its ring's vertices) is checked at application.
        let mut taken = take_round(mesh, &mut queue, |m, h| {
            let [a, b] = h;
            debug_assert!(a != b && m.is_vert_alive(a) && m.is_vert_alive(b));
            let ring = || m.edge_tets_iter(a, b);
            let mut any = false;
            for t in ring() {
                if taken_in[t.idx()] == round {
                    return Some(false);
                }
                any = true;
            }
            if !any {
                return None;
            }
            for t in ring() {
                taken_in[t.idx()] = round;
            }
            Some(true)
        });
        if one && taken.len() > 1 {
            let later: Vec<_> = taken.drain(1..).collect();
            push_front(&mut queue, later);
        }
        let found = {
            let (m, f) = (&*mesh, &*field);
            judge_all(&taken, stats, |h| {
                let [a, b] = *h;
                let (found, beyond) = swap_of(m, f, model, rules, [a, b]);
                // A found swap is checked by its new edges alone (unless one edge a round),
                // and a refusal that read only the tets around the edge holds (no other
                // swap of the round changes them, and swaps move no vertex): the region is
                // only needed for a refusal that read beyond them.
                let region = if (found.is_err() && beyond) || one {
                    let mut r: Vec<VertId> =
                        m.edge_tets_iter(a, b).flat_map(|t| m.tet(t)).collect();
                    r.sort_unstable();
                    r.dedup();
                    r
                } else {
                    Vec::new()
                };
                Judgement { found, region }
            })
        };
        // A found swap changes only its ring, which no earlier swap of the round touched;
        // beyond the ring it reads only whether its new edges exist elsewhere, which an
        // earlier swap may have changed: checked as such. A refusal that gave up a
        // configuration for an edge or face found elsewhere may have come from one an
        // earlier swap removed, so it holds only if nothing around it changed; any other
        // refusal read only its ring (its region is empty) and holds.
        let done = apply_round(
            mesh,
            field,
            taken,
            found,
            &mut stats.vetoes,
            |_, _| {},
            |m, region, r, began| match r {
                Ok(c) if !one => new_edges_free(m, c),
                _ => unchanged(m, region, began),
            },
        );
        stats.swap_judged += done.judged;
        stats.swaps += done.applied;
        stats.stale += done.stale.len();
        push_front(&mut queue, done.stale);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures;
    use crate::metric::Isotropic;
    use cadapt_geometry::analytic::AxisBox;
    use glam::DVec3;

    /// A Kuhn grid of the unit box with every vertex but the corners moved by up to a fifth
    /// of the spacing (boundary vertices within their face or edge, back on the box).
    fn jittered(n: usize) -> (Mesh, AxisBox) {
        let model = AxisBox::unit();
        let mut m = fixtures::kuhn_grid(n);
        let h = 1.0 / n as f64;
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let verts: Vec<VertId> = m.verts().collect();
        for v in verts {
            let class = m.vert_class(v).unwrap();
            let off = DVec3::new(next(), next(), next()) * (0.4 * h);
            if class.dim == 0 {
                continue;
            }
            let (y, p) = model.closest_point(class, m.coord(v) + off, None).unwrap();
            m.set_coord(v, y);
            m.set_vert_class(v, Some(class), p);
        }
        assert!(m.check().is_empty(), "{:?}", m.check());
        (m, model)
    }

    fn rules() -> OptimizeRules {
        OptimizeRules {
            target: 0.7,
            swap_below: 0.35,
            passes: 2,
            min_gain: 0.0,
            l_cap: f64::INFINITY,
            l_low: 0.0,
            flat: 1e-6,
        }
    }

    #[test]
    fn optimization_raises_the_share_above_target_and_keeps_a_valid_mesh_on_the_cad() {
        let (mut m, model) = jittered(8);
        let src = Isotropic::new(0.125).unwrap();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        let worst = |m: &Mesh, f: &MeshMetric| {
            m.tets()
                .map(|t| f.tet_quality(m, t))
                .fold(f64::INFINITY, f64::min)
        };
        let worst0 = worst(&m, &field);
        let l_max = |m: &Mesh, f: &MeshMetric| {
            m.edges()
                .into_iter()
                .map(|[a, b]| f.length(m, a, b))
                .fold(0.0, f64::max)
        };
        let rules = OptimizeRules {
            l_cap: l_max(&m, &field).max(2f64.sqrt()),
            ..rules()
        };
        let n0 = m.n_tets();
        let s = optimize(&mut m, &mut field, &model, &rules, None);
        assert!(m.check().is_empty(), "{:?}", m.check());
        assert!(s.swaps > 0 && s.smoothed > 0, "{s:?}");
        assert!(s.above_target_after > s.above_target_before + 0.05, "{s:?}");
        assert_eq!(s.above_target_after, share_above(&m, &field, 0.7));
        // The histograms count every tet, and more of them are in the top three bins after.
        let (hb, ha) = (
            s.quality_before.clone().unwrap(),
            s.quality_after.clone().unwrap(),
        );
        let top = |h: &Histogram| h.counts[7..].iter().sum::<usize>();
        assert_eq!(ha.counts.iter().sum::<usize>(), m.n_tets());
        assert_eq!(hb.counts.iter().sum::<usize>(), n0);
        assert!(top(&ha) > top(&hb), "{hb:?} -> {ha:?}");
        assert!(
            worst(&m, &field) >= worst0,
            "{} < {worst0}",
            worst(&m, &field)
        );
        assert!(l_max(&m, &field) <= rules.l_cap * (1.0 + 1e-12));
        // Every boundary vertex is still on its entity of the box.
        for v in m.verts() {
            let class = m.vert_class(v).unwrap();
            let (y, _) = model.closest_point(class, m.coord(v), None).unwrap();
            assert!(y.distance(m.coord(v)) < 1e-14, "{class:?}: {}", m.coord(v));
        }
    }

    #[test]
    fn optimization_does_not_depend_on_the_thread_count() {
        let src = Isotropic::new(0.1).unwrap();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let (mut m, model) = jittered(10);
                let mut field = MeshMetric::new(&src, &m).unwrap();
                let s = optimize(&mut m, &mut field, &model, &rules(), None);
                (m, s)
            })
        };
        let (a, sa) = run(1);
        assert!(a.check().is_empty(), "{:?}", a.check());
        assert!(sa.swaps > 10 && sa.smoothed > 100, "{sa:?}");
        for threads in [2, 3] {
            let (b, sb) = run(threads);
            // Rounds big enough for the pool, or the threads had nothing to share.
            assert!(sb.parallel_rounds > 0, "{threads} threads: {sb:?}");
            assert_eq!(sa, sb, "{threads} threads");
            assert_eq!(a.tet_slots(), b.tet_slots(), "{threads} threads");
            for v in a.verts() {
                assert_eq!(a.coord(v).to_array(), b.coord(v).to_array());
            }
        }
    }
}
