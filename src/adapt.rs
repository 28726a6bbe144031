//! The overall procedure of the seed's Fig. 6: coarsening and shape correction of the input
//! (lines 1-5), then refinement iterations until `L'_max ≤ L_up` (lines 7-16), each one
//! marking the edges longer than `L'_ref = max(α L'_max, L_up)` (eq. 13), subdividing them,
//! snapping the new boundary vertices onto the model, and then coarsening and shape
//! correction of what that created.

use crate::cavity::{QualityRule, VetoCounts};
use crate::chord::spots_over_bound;
use crate::coarsen::{coarsen, CoarsenRules, CoarsenStats};
use crate::mesh::{Mesh, VertHandle, VertId};
use crate::metric::{curved_face_tags, ChordalBound, MeshMetric};
use crate::ops::{edge_entity, split_edge};
use crate::optimize::{optimize, OptimizeRules, OptimizeStats};
use crate::progress::{Phase, Status};
use crate::refine::{
    coarse_chords, measure_edges, new_short_edges, refine_edges, select_longer, RefinePass,
};
use crate::shape::{correct_shapes, Scope, ShapeRules, ShapeStats};
use crate::snap::{snap_vertices, SnapOptions, SnapStats};
use crate::stats::{mesh_stats, MeshStats};
use cadapt_geometry::{GeomError, GeometricModel};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::{HashMap, HashSet};
use std::time::Instant;
use thiserror::Error;

/// Invalid adaptation options.
#[derive(Debug, Error, PartialEq)]
pub enum OptionsError {
    /// A length is not a positive finite number.
    #[error("{name} = {value} must be a positive finite number")]
    NotPositive { name: &'static str, value: f64 },
    /// Eq. 7 does not hold.
    #[error("L_low = {l_low} and L_up = {l_up} violate L_low <= 0.5 L_up (eq. 7)")]
    Eq7 { l_low: f64, l_up: f64 },
    /// α outside `[√2/2, 1]`.
    #[error("alpha = {0} is outside [√2/2, 1] (seed §3.1, eq. 13)")]
    Alpha(f64),
    /// An iteration cap of zero.
    #[error("max_iterations must be at least 1")]
    NoIterations,
}

/// All thresholds of the procedure, validated once at construction (STYLE: Omega_h's
/// `AdaptOpts`). Lengths are in metric space (dimensionless).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Options {
    /// Upper end of the accepted edge length band; default √2.
    pub l_up: f64,
    /// Lower end; `l_low ≤ 0.5 l_up` (eq. 7); default `l_up / 2`.
    pub l_low: f64,
    /// Length reduction rate α of eq. 13, in `[√2/2, 1]`; default 0.8.
    pub alpha: f64,
    /// Refinement iterations before the driver stops and reports.
    pub max_iterations: usize,
    /// Fig. 6 lines 1-2 may lower shape, but not below this η' (unless a tet was already
    /// worse): the first coarsening's floor. Default 0.02.
    pub coarsen_floor: f64,
    /// A tet with η' below this counts as flat, and no modification creates one except in
    /// place of a flatter tet (`cavity::Rules::flat_limit`). Default 1e-6.
    pub flat: f64,
    /// Shape correction works on the tets with η' below this (seed §3.3). Default 0.2.
    pub sliver_threshold: f64,
    /// Rounds of coarsening and shape correction in the first stage (Fig. 6 lines 1-5),
    /// repeated while a round still collapses something. Default 5.
    pub initial_rounds: usize,
    /// Rounds of the closing stage after the loop converged (a departure from Fig. 6, see
    /// [`adapt`]): coarsening of every short edge without shape drop, then shape correction
    /// of every poor tet, repeated while a round changes something. 0 turns it off.
    /// Default 1: the loop's line 14 sees only the stars snapping moved, so poor tets that
    /// refinement left elsewhere reach no shape correction without it. Measured at 4a49f64
    /// (tets with η' > 0.1, without → with one round): the sphere under
    /// `wall:0.005,0.05,0.05` 89.7 % → 99.9 %, the seed's 4.1 36.4 % → 51.8 % (about 2.7×
    /// the time). A second round adds under 0.3 points.
    pub final_rounds: usize,
    /// Optimization after the closing stage ([`crate::optimize`]): the η' it aims for (tets
    /// below it are listed). Default 0.7.
    pub optimize_target: f64,
    /// Only the optimization stage: no coarsening, shape correction, refinement or
    /// snapping (the mesh keeps its vertices, and its edges whatever their lengths; the
    /// report's `stop` is `not_run`). Default false.
    pub optimize_only: bool,
    /// Optimization passes; 0 turns the stage off. Default 2. Measured at 69c75c6 (2
    /// threads; share of tets with η' ≥ 0.7, the stage's share of the run): `iso:0.025` on
    /// the cube, none 23.5 %, one pass 35.1 % (18-24 %), two 39.4 % (26-40 %; MMG3D 38.8 %);
    /// `plane:0.6` (two outer passes) 35.7 % → 39.5 %, the wall 11.9 % → 13.3 %, the shock
    /// 8.1 % → 9.3 % (each under 10 % of its run); four passes gave the plane 41.2 %.
    pub optimize_passes: usize,
    /// Coarse chords first ([`crate::refine::coarse_chords`]): before Fig. 6's first stage,
    /// boundary edges longer than `L_up` that cut across an arc wider than about 25° of their
    /// curved entity are split and snapped, up to four levels, while the tets behind them are
    /// the input's. Default false. It was the way through `models/cq_part` under
    /// `wall:0.1,0.5,0.5` until the snapping repair stopped refusing every change near a fold
    /// that was already there (measured at 95cc2f2, without → with: `L'_max` 5.2 with 4 snap
    /// failures → converged). Since then, one run each, `--hausd none`, without → with: that
    /// case converges either way (1,053,771 tets without); the same part under
    /// `wall:0.05,1,0.5` converges (150,003 tets) → stops with 3 snap failures; `models/torus`
    /// (coarse mesh) under `wall:0.01,0.1,0.1` converges without (45,066 tets, 47,478 with
    /// at 95cc2f2).
    pub chords_first: bool,
    /// The chordal bound the boundary is held to after the loop (`--hausd`; off by
    /// default): the source carries its size field ([`crate::metric::Chordal`]), and the
    /// driver measures the boundary triangles against it, asking finer sizes where one is
    /// still past it (the chord feedback, [`ChordFeedback`]). A relative bound gets its floor from the
    /// model ([`ChordalBound::for_model`]).
    #[serde(skip)]
    pub chordal: ChordalBound,
    /// Snapping limits.
    #[serde(skip)]
    pub snap: SnapOptions,
}

impl Options {
    /// Options from what the user gave: at most one of `l_up`, `l_low` (the other follows
    /// eq. 7 with equality), and `alpha`.
    pub fn new(
        l_up: Option<f64>,
        l_low: Option<f64>,
        alpha: Option<f64>,
    ) -> Result<Self, OptionsError> {
        let (l_up, l_low) = match (l_up, l_low) {
            (Some(u), Some(l)) => (u, l),
            (Some(u), None) => (u, 0.5 * u),
            (None, Some(l)) => (2.0 * l, l),
            (None, None) => (2f64.sqrt(), 0.5f64.sqrt()),
        };
        for (name, value) in [("L_up", l_up), ("L_low", l_low)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(OptionsError::NotPositive { name, value });
            }
        }
        if l_low > 0.5 * l_up * (1.0 + 1e-12) {
            return Err(OptionsError::Eq7 { l_low, l_up });
        }
        let alpha = alpha.unwrap_or(0.8);
        if !(alpha >= 0.5f64.sqrt() - 1e-12 && alpha <= 1.0) {
            return Err(OptionsError::Alpha(alpha));
        }
        Ok(Options {
            l_up,
            l_low,
            alpha,
            ..Options::default()
        })
    }
}

impl Default for Options {
    fn default() -> Self {
        Options {
            l_up: 2f64.sqrt(),
            l_low: 0.5f64.sqrt(),
            alpha: 0.8,
            max_iterations: 200,
            coarsen_floor: 0.02,
            flat: 1e-6,
            sliver_threshold: 0.2,
            final_rounds: 1,
            initial_rounds: 5,
            optimize_target: 0.7,
            optimize_passes: 2,
            optimize_only: false,
            chords_first: false,
            chordal: ChordalBound::Off,
            snap: SnapOptions::default(),
        }
    }
}

/// One refinement iteration (Fig. 6, lines 8-15).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Iteration {
    /// 1-based iteration number.
    pub iteration: usize,
    /// `L'_max` before the iteration.
    pub l_max: f64,
    /// `L'_ref` of eq. 13.
    pub l_ref: f64,
    /// Edges marked (and split).
    pub splits: usize,
    /// Snapping of the new boundary vertices.
    pub snap: SnapStats,
    /// New short edges given to coarsening (line 13).
    pub new_short_edges: usize,
    /// Collapses (plain and compound) of line 13.
    pub collapses: usize,
    /// Tets after the iteration.
    pub tets: usize,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// Counts of performed operations (the seed's Table 3 will extend this with shape
/// correction).
#[derive(Clone, Debug, Default, Serialize)]
pub struct OperationCounts {
    /// Edge splits.
    pub edge_splits: usize,
    /// Interior vertices the templates added inside twisted pieces (§3.4).
    pub template_interior_vertices: usize,
    /// Edge collapses (Fig. 12).
    pub edge_collapses: usize,
    /// Swap-then-collapse compounds (Fig. 13).
    pub swap_collapses: usize,
    /// Interior edges merged at a point between their ends in coarsening.
    pub point_merges: usize,
    /// Vertex relocations in coarsening.
    pub relocations: usize,
    /// Shape correction's operations, all stages (the seed's Table 3).
    pub shape: ShapeStats,
    /// Collapses evaluated.
    pub collapses_evaluated: usize,
    /// Refused modifications by reason.
    pub vetoes: VetoCounts,
    /// Boundary vertices snapped onto the model.
    pub snaps: usize,
    /// Part-way snapping moves.
    pub snap_partial_moves: usize,
    /// Interior vertices moved to make room for snapping.
    pub snap_smoothing_moves: usize,
    /// Boundary edges split again a third of the way along after snapping undid their
    /// split at the mid-point, whose new vertex then reached the model (counted in
    /// `edge_splits` too).
    pub off_centre_splits: usize,
}

/// Wall time per stage, seconds.
#[derive(Clone, Debug, Default, Serialize)]
pub struct StageTimes {
    /// Measuring lengths and marking.
    pub mark: f64,
    /// Coarsening (lines 1-2 and 13).
    pub coarsen: f64,
    /// Shape correction (lines 4-5).
    pub shape: f64,
    /// Subdivision.
    pub refine: f64,
    /// Snapping.
    pub snap: f64,
    /// Optimization.
    pub optimize: f64,
    /// Whole run, statistics included.
    pub total: f64,
}

/// The procedure's stages, for timing and counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Measuring every edge's metric length and marking (Fig. 6 lines 7, 9, 15).
    Mark,
    /// Coarsening (lines 1-2 and 13).
    Coarsen,
    /// Shape correction (lines 4-5 and 14).
    Shape,
    /// Subdivision (lines 10-11).
    Refine,
    /// Snapping (line 12).
    Snap,
    /// Optimization after the closing stage.
    Optimize,
}

/// What one stage did over the run: wall time, candidates judged, modifications applied and
/// refusals by reason. What counts as a candidate: coarsening, a collapse evaluated;
/// shape correction, a candidate modification assessed; refinement, an edge marked;
/// snapping, a boundary vertex to place.
#[derive(Clone, Debug, Default, Serialize)]
pub struct StageReport {
    /// Wall time, seconds.
    pub seconds: f64,
    /// Candidates judged.
    pub judged: usize,
    /// Modifications applied (refinement: edges split; snapping: vertices placed).
    pub applied: usize,
    /// Refusals by reason.
    pub vetoes: VetoCounts,
}

impl StageReport {
    fn add(&mut self, judged: usize, applied: usize, vetoes: &VetoCounts) {
        self.judged += judged;
        self.applied += applied;
        self.vetoes.merge(vetoes);
    }
}

/// [`StageReport`] per stage.
#[derive(Clone, Debug, Default, Serialize)]
pub struct StageReports {
    /// [`Stage::Mark`] (judged and applied are 0).
    pub mark: StageReport,
    /// [`Stage::Coarsen`].
    pub coarsen: StageReport,
    /// [`Stage::Shape`].
    pub shape: StageReport,
    /// [`Stage::Refine`].
    pub refine: StageReport,
    /// [`Stage::Snap`].
    pub snap: StageReport,
    /// [`Stage::Optimize`].
    pub optimize: StageReport,
}

impl StageReports {
    fn get_mut(&mut self, stage: Stage) -> &mut StageReport {
        match stage {
            Stage::Mark => &mut self.mark,
            Stage::Coarsen => &mut self.coarsen,
            Stage::Shape => &mut self.shape,
            Stage::Refine => &mut self.refine,
            Stage::Snap => &mut self.snap,
            Stage::Optimize => &mut self.optimize,
        }
    }
}

/// An edge still longer than `L_up` when the run ended (named in the report when it did not
/// converge).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StuckEdge {
    /// Its two ends, model units.
    pub ends: [[f64; 3]; 2],
    /// The lowest model entity holding it (a model edge or face, or a region for an
    /// interior edge), as `model face 19`.
    pub entity: String,
    /// Its metric length (eq. 6).
    pub length: f64,
    /// Why the refinement left it alone, if it did: its split was undone (by snapping, or
    /// by the iteration's coarsening or shape correction) and no tet around it has changed
    /// since, or that happened [`LEFT_ALONE_TRIES`] times.
    pub left_alone: Option<InVain>,
}

/// Stuck edges named in a report, at most.
pub const MAX_STUCK_EDGES: usize = 20;

/// Why the refinement loop ended.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stop {
    /// `L'_max ≤ L_up` (Fig. 6 line 8).
    #[default]
    Converged,
    /// An iteration could split no marked edge: nothing would change in the next one.
    Stalled,
    /// The iteration cap was reached with `L'_max > L_up`.
    IterationCap,
    /// `L'_max` reached no new low in [`NO_PROGRESS_ITERATIONS`] iterations: the splits
    /// make edges as long as those they split (the seed's shock under `α = 0.9` did, until
    /// a stall made the loop mark every long edge, [`STALL_ITERATIONS`]).
    NoProgress,
    /// Every edge longer than `L_up` is one whose split snapping had to undo, with its
    /// neighbourhood unchanged since, or, with every long edge marked
    /// ([`STALL_ITERATIONS`]), their number made no new low in that many iterations: those
    /// left are split and remade each time ([`Report::stuck_edges`] names them).
    Stuck,
    /// The loop did not run ([`Options::optimize_only`]).
    NotRun,
}

/// Iterations of the refinement loop without a new lowest `L'_max` (lower by 0.1 %) after
/// which it stops ([`Stop::NoProgress`]). Measured at 284992b on the seed's shock: with
/// `α = 0.8`, the default, a new low comes within 5 iterations of the last; with `α = 0.9`
/// none comes after iteration 27, while the mesh grows to 153,466 tets by the 200-iteration
/// cap.
pub const NO_PROGRESS_ITERATIONS: usize = 30;

/// Iterations without a new lowest `L'_max` after which the loop marks every edge longer
/// than `L_up` (`L'_ref = L_up`) until a new low: a few edges whose splits come to nothing
/// (remade by coarsening, or undone by snapping, each time with new vertices) would
/// otherwise hold `L'_ref` above the rest of the mesh, refined one edge per iteration. Six,
/// above the gaps of the default α's runs (a new low at least every 5 iterations, see
/// [`NO_PROGRESS_ITERATIONS`]): the seed's shock is unchanged by it (31,587 tets), and
/// under `--alpha 0.9` it converges in 68 iterations where it used to give up after 54.
/// With 3 (tried in the benchmark before settling), the shock's band fell from 72.6 % to
/// 70.8 %.
pub const STALL_ITERATIONS: usize = 6;

/// Iterations with every long edge marked ([`STALL_ITERATIONS`]) in which their number
/// makes no new low, after which the loop stops ([`Stop::Stuck`]): those left are split
/// and remade each time.
pub const STUCK_ITERATIONS: usize = 10;

/// What [`adapt`] did.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Report {
    /// The options used.
    pub options: Option<Options>,
    /// Description of the metric.
    pub metric: String,
    /// Stages of Fig. 6 that ran.
    pub stages_run: Vec<String>,
    /// Statistics of the input mesh.
    pub input: Option<MeshStats>,
    /// Statistics of the output mesh.
    pub output: Option<MeshStats>,
    /// Coarse chords split before the first stage ([`Options::chords_first`]), all levels.
    pub chord_splits: usize,
    /// Of their new vertices, those snapping could not place (their splits undone).
    pub chord_snap_failures: usize,
    /// The first coarsening (Fig. 6 lines 1-2).
    pub initial_coarsening: CoarsenStats,
    /// Tets after the first coarsening.
    pub tets_after_initial_coarsening: usize,
    /// The coarsening inside the loop (line 13), summed over iterations.
    pub loop_coarsening: CoarsenStats,
    /// Shape correction of the first stage (lines 4-5), summed over its rounds.
    pub initial_shape: ShapeStats,
    /// Shape correction inside the loop (line 14).
    pub loop_shape: ShapeStats,
    /// Coarsening of the closing stage, after the loop.
    pub final_coarsening: CoarsenStats,
    /// Shape correction of the closing stage, after the loop.
    pub final_shape: ShapeStats,
    /// Optimization after the closing stage.
    pub optimization: OptimizeStats,
    /// The chord feedback after the loop ([`Options::chordal`]).
    pub chord_feedback: ChordFeedback,
    /// Refinement iterations.
    pub iterations: Vec<Iteration>,
    /// Operation counts.
    pub operations: OperationCounts,
    /// Boundary vertices left off the model (target 0).
    pub snap_failures: usize,
    /// Whether `L'_max ≤ L_up` at the end.
    pub converged: bool,
    /// Why the loop ended.
    pub stop: Stop,
    /// Final `L'_max`.
    pub l_max: f64,
    /// Time per stage.
    pub times: StageTimes,
    /// Per stage: time, candidates judged, applied and refused.
    pub stages: StageReports,
    /// When the run did not converge, the edges still longer than `L_up`, longest first (at
    /// most [`MAX_STUCK_EDGES`]).
    pub stuck_edges: Vec<StuckEdge>,
    /// What [`Mesh::check`] finds wrong with the output (overlapping tets, say), the first
    /// [`MAX_STUCK_EDGES`]; empty for a valid mesh.
    pub output_violations: Vec<String>,
    /// How many violations [`Mesh::check`] finds in the output.
    pub output_violation_count: usize,
    /// Times the loop renumbered the mesh for locality ([`REORDER_GROWTH`]).
    pub reorders: usize,
}

impl Report {
    /// Count a snapping's moves in the operations and its attempts in the snap stage.
    fn count_snaps(&mut self, s: &SnapStats) {
        let ops = &mut self.operations;
        ops.snaps += s.snapped;
        ops.snap_partial_moves += s.partial_moves;
        ops.snap_smoothing_moves += s.smoothed;
        self.stages
            .snap
            .add(s.attempted, s.snapped, &VetoCounts::default());
    }
}

/// What the chord feedback ([`Options::chordal`]) found and did: after the loop, the closing
/// stage and optimization, the boundary triangles on curved faces are measured against the
/// chordal bound ([`crate::chord::spots_over_bound`]); where one is past it, the sizes around
/// it are made finer ([`crate::metric::MeshMetric::add_spots`]) and the loop, the closing
/// stage and optimization run again, at most [`CHORD_FEEDBACK_ROUNDS`] times.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ChordFeedback {
    /// Rounds that found triangles past the bound and ran the loop again.
    pub rounds: usize,
    /// Per measurement, the boundary triangles past the bound (the last: those left).
    pub over_bound: Vec<usize>,
    /// Per measurement, the largest ratio of a triangle's sampled chord to the deviation
    /// allowed there.
    pub worst_over: Vec<f64>,
    /// Vertices whose metric the spots made finer, all rounds.
    pub vertices_refined: usize,
    /// Wall time measuring the chords, seconds (also in the mark stage's).
    pub seconds: f64,
}

/// Rounds of the chord feedback at most ([`ChordFeedback`]).
pub const CHORD_FEEDBACK_ROUNDS: usize = 3;

/// Why adaptation could not run.
#[derive(Debug, Error)]
pub enum AdaptError {
    /// The input mesh is invalid.
    #[error("the input mesh is invalid: {0}")]
    InvalidInput(String),
    /// A geometric query failed.
    #[error(transparent)]
    Geom(#[from] GeomError),
    /// The progress callback asked to stop (an interrupted caller); the mesh is partly
    /// adapted and should be dropped.
    #[error("stopped at the caller's request after iteration {0}")]
    Stopped(usize),
}

/// What a progress callback of [`adapt`] answers: `()` always goes on;
/// [`std::ops::ControlFlow::Break`] stops the adaptation with [`AdaptError::Stopped`].
pub trait ProgressReply {
    /// Whether the caller asks to stop.
    fn wants_stop(&self) -> bool;
}

impl ProgressReply for () {
    fn wants_stop(&self) -> bool {
        false
    }
}

impl ProgressReply for std::ops::ControlFlow<()> {
    fn wants_stop(&self) -> bool {
        self.is_break()
    }
}

/// The longest measured edge; NaN if any length is NaN (so a broken metric cannot read as
/// converged).
fn max_length(measured: &[([VertId; 2], f64)]) -> f64 {
    measured.par_iter().map(|e| e.1).reduce(|| 0.0, nan_max)
}

/// The larger of `a` and `b`, NaN if either is.
fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// Edges shorter than `l_low`, in measured (vertex id) order, those with an end accepted by
/// `keep`.
fn select_shorter(
    measured: &[([VertId; 2], f64)],
    l_low: f64,
    keep: impl Fn(VertId) -> bool + Sync,
) -> Vec<[VertId; 2]> {
    measured
        .par_iter()
        .filter(|(e, l)| *l < l_low && (keep(e[0]) || keep(e[1])))
        .map(|(e, _)| *e)
        .collect()
}

/// Where [`Driver::split_off_centre`] splits an edge again, as a fraction of it from one end:
/// a third, so that an edge up to `1.5 L_up` long leaves both children within `L_up`.
const OFF_CENTRE: f64 = 1.0 / 3.0;

/// Edges left alone by the refinement: a split of each was undone (snapping could not place
/// its new vertex on the CAD and removed it). An edge is left alone while no tet around
/// either end has changed since ([`Mesh::star_stamp`]): refining its neighbourhood, which
/// the other edges' splits do, gives snapping room, and the edge is then tried again. After
/// [`LEFT_ALONE_TRIES`] splits in vain it is left alone for the rest of the run (while both
/// ends live): two such edges near one another otherwise take turns, each one's undone split
/// changing the other's star, one split per iteration until the loop stops making progress.
#[derive(Default)]
struct LeftAlone {
    /// (ends, their births, the clock when the split was last undone, splits in vain, why).
    edges: HashMap<[VertId; 2], ([u64; 2], u64, u32, InVain)>,
    /// The edges marked by the last [`REMARK_WINDOW`] iterations, by their ends' handles,
    /// newest last: an edge marked again was remade after its split.
    recent: std::collections::VecDeque<HashSet<[VertHandle; 2]>>,
}

/// Iterations over which an edge marked again counts as split in vain: cycles of that many
/// iterations (a split, then a collapse elsewhere that remakes the edge) are caught.
const REMARK_WINDOW: usize = 3;

/// Why a split of an edge was in vain: the edge is there again after the iteration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InVain {
    /// Snapping could not place the new boundary vertex on the CAD, and removed it.
    SnapUndone,
    /// Coarsening or shape correction removed the vertex its split made, remaking the
    /// edge (its children were too short, or spoiled shape).
    Remade,
}

impl std::fmt::Display for InVain {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            InVain::SnapUndone => "its split was undone: the new vertex could not be snapped",
            InVain::Remade => {
                "its split was undone: coarsening or shape correction removed the new vertex"
            }
        })
    }
}

/// Splits of one edge in vain after which it is left alone for good.
pub const LEFT_ALONE_TRIES: u32 = 3;

impl LeftAlone {
    fn key(a: VertId, b: VertId) -> [VertId; 2] {
        if a < b {
            [a, b]
        } else {
            [b, a]
        }
    }

    /// Record the edge `ab` (both alive) as split in vain now, for `why`; an edge whose
    /// split snapping once undid keeps that reason.
    fn add(&mut self, mesh: &Mesh, a: VertId, b: VertId, why: InVain) {
        if mesh.is_vert_alive(a) && mesh.is_vert_alive(b) {
            let k = Self::key(a, b);
            let births = k.map(|v| mesh.vert_birth(v));
            let (tries, why) = match self.edges.get(&k) {
                Some((b0, _, n, was)) if *b0 == births => (
                    n + 1,
                    if *was == InVain::SnapUndone {
                        *was
                    } else {
                        why
                    },
                ),
                _ => (1, why),
            };
            self.edges.insert(k, (births, mesh.clock(), tries, why));
        }
    }

    /// Note the edges marked in this iteration. One marked in one of the last
    /// [`REMARK_WINDOW`] iterations too, with the same two vertices, was remade after its
    /// split (the vertex its split made was removed): it is recorded as split in vain, so
    /// that after [`LEFT_ALONE_TRIES`] such cycles it is left alone for good.
    fn marked(&mut self, mesh: &Mesh, marked: &[[VertId; 2]]) {
        let now: HashSet<[VertHandle; 2]> = marked
            .iter()
            .map(|&[a, b]| Self::key(a, b).map(|v| mesh.vert_handle(v)))
            .collect();
        let again: Vec<[VertHandle; 2]> = now
            .iter()
            .filter(|k| self.recent.iter().any(|r| r.contains(*k)))
            .copied()
            .collect();
        for [a, b] in again {
            self.add(mesh, a.id, b.id, InVain::Remade);
        }
        if self.recent.len() == REMARK_WINDOW {
            self.recent.pop_front();
        }
        self.recent.push_back(now);
    }

    /// Why edge `ab` is left alone now, if it is.
    fn why(&self, mesh: &Mesh, a: VertId, b: VertId) -> Option<InVain> {
        if self.edges.is_empty() {
            return None;
        }
        let k = Self::key(a, b);
        let (births, at, tries, why) = self.edges.get(&k)?;
        k.iter()
            .zip(births)
            .all(|(v, birth)| {
                mesh.is_vert_alive(*v)
                    && mesh.vert_birth(*v) == *birth
                    && (*tries >= LEFT_ALONE_TRIES || mesh.star_stamp(*v) <= *at)
            })
            .then_some(*why)
    }

    /// Whether edge `ab` is left alone now.
    fn holds(&self, mesh: &Mesh, a: VertId, b: VertId) -> bool {
        self.why(mesh, a, b).is_some()
    }

    /// Follow the mesh's renumbering `ids` (births and stamps move with their vertices):
    /// edges whose ends are gone are dropped.
    fn remap(&mut self, ids: &crate::mesh::Compaction) {
        let map = |v: VertId| ids.verts.get(v.idx()).copied().flatten();
        self.edges = std::mem::take(&mut self.edges)
            .into_iter()
            .filter_map(|([a, b], e)| Some((Self::key(map(a)?, map(b)?), e)))
            .collect();
        for marked in &mut self.recent {
            *marked = std::mem::take(marked)
                .into_iter()
                .filter_map(|[a, b]| {
                    let h = |x: VertHandle| map(x.id).map(|id| VertHandle { id, birth: x.birth });
                    let (a, b) = (h(a)?, h(b)?);
                    Some(if a.id < b.id { [a, b] } else { [b, a] })
                })
                .collect();
        }
    }
}

/// What one measurement of every edge gives the loop: the edges with their metric lengths,
/// `L'_max` over them all, and over those not left alone (what marking works from).
struct Measured {
    edges: Vec<([VertId; 2], f64)>,
    l_max: f64,
    l_max_free: f64,
    /// Edges longer than `L_up` not left alone.
    long_free: usize,
}

/// The driver renumbers the mesh for locality ([`Mesh::reorder_for_locality`]) after a refinement
/// iteration that leaves it with this many times the tets it had when last renumbered.
pub const REORDER_GROWTH: usize = 2;

/// Levels of [`Driver::chord_stage`]: 120° chords become 15° ones in three.
const CHORD_LEVELS: usize = 4;
/// Sag over length above which [`Driver::chord_stage`] splits a chord (about a 25° arc).
const CHORD_SAG: f64 = 0.055;

/// The Fig. 6 driver's state: the mesh, the metric and what the run has reported so far.
struct Driver<'a, 'm, 's> {
    mesh: &'a mut Mesh,
    model: &'m dyn GeometricModel,
    field: &'a mut MeshMetric<'s>,
    opts: Options,
    report: Report,
    /// Boundary vertices not yet placed on the CAD, retried at the end (handles: coarsening
    /// may remove such a vertex and its slot be reused).
    unsnapped: Vec<VertHandle>,
    left_alone: LeftAlone,
    /// Tets when the mesh was last renumbered ([`Driver::reorder`]; the input's count
    /// before).
    reordered_at: usize,
    /// Where a watcher reads the run's progress ([`crate::progress`]).
    status: Option<&'a Status>,
}

impl<'s> Driver<'_, '_, 's> {
    /// Run `f` as `stage`: its wall time goes to the report.
    fn timed<T>(&mut self, stage: Stage, f: impl FnOnce(&mut Self) -> T) -> T {
        let t = Instant::now();
        if let Some(st) = self.status {
            st.set_stage(Some(stage));
        }
        let out = f(self);
        if let Some(st) = self.status {
            st.set_stage(None);
            st.set_tets(self.mesh.n_tets());
        }
        let s = t.elapsed().as_secs_f64();
        let times = &mut self.report.times;
        *match stage {
            Stage::Mark => &mut times.mark,
            Stage::Coarsen => &mut times.coarsen,
            Stage::Shape => &mut times.shape,
            Stage::Refine => &mut times.refine,
            Stage::Snap => &mut times.snap,
            Stage::Optimize => &mut times.optimize,
        } += s;
        self.report.stages.get_mut(stage).seconds += s;
        out
    }

    /// Tell the watcher, if any, that `phase` begins.
    fn phase(&self, phase: Phase) {
        if let Some(st) = self.status {
            st.set_phase(phase);
            st.set_tets(self.mesh.n_tets());
        }
    }

    /// Renumber the mesh for locality ([`Mesh::reorder_for_locality`]: vertices along a
    /// Hilbert curve, tets by lowest vertex), the field and every id the driver holds
    /// following. Refinement appends new vertices and tets and coarsening frees slots all
    /// over, so a mesh that has grown several times over is scattered in memory; renumbered,
    /// its stars are near one another again.
    fn reorder(&mut self) {
        let ids = self.timed(Stage::Mark, |d| {
            let ids = d.mesh.reorder_for_locality();
            d.field.remap(&ids);
            ids
        });
        self.left_alone.remap(&ids);
        // A handle of a removed vertex maps to whatever now holds its slot's old id, under
        // the removed one's birth: it still resolves to nothing.
        self.unsnapped = self
            .unsnapped
            .iter()
            .filter_map(|h| {
                ids.verts
                    .get(h.id.idx())
                    .copied()
                    .flatten()
                    .map(|id| VertHandle { id, birth: h.birth })
            })
            .collect();
        self.report.reorders += 1;
        self.reordered_at = self.mesh.n_tets();
    }

    /// Every edge measured in metric space (Fig. 6 lines 7 and 15), but those touching a
    /// required model entity ([`Mesh::edge_touches_required`]): they are kept as they are,
    /// so the loop neither marks them nor waits for them.
    fn measure(&mut self) -> Measured {
        self.timed(Stage::Mark, |d| {
            let mut edges = measure_edges(d.mesh, d.field);
            if !d.mesh.required().is_empty() {
                edges.retain(|(e, _)| !d.mesh.edge_touches_required(e[0], e[1]));
            }
            let l_max = max_length(&edges);
            if let Some(st) = d.status {
                st.set_l_max(l_max);
            }
            let l_up = d.opts.l_up;
            let (l_max_free, long_free) = edges
                .iter()
                .filter(|(e, l)| *l > l_up && !d.left_alone.holds(d.mesh, e[0], e[1]))
                .fold((0.0, 0), |(m, n), e| (nan_max(m, e.1), n + 1));
            let l_max_free = if long_free == 0 {
                l_max.min(l_up)
            } else {
                l_max_free
            };
            Measured {
                edges,
                l_max,
                l_max_free,
                long_free,
            }
        })
    }

    /// Coarsening (Fig. 15) of `short` under `rules`.
    fn coarsen(&mut self, short: &[[VertId; 2]], rules: &CoarsenRules) -> CoarsenStats {
        self.timed(Stage::Coarsen, |d| {
            let s = coarsen(d.mesh, d.field, d.model, short, rules, d.status);
            let ops = &mut d.report.operations;
            ops.edge_collapses += s.collapses;
            ops.swap_collapses += s.swap_collapses;
            ops.point_merges += s.point_merges;
            ops.relocations += s.relocations;
            ops.collapses_evaluated += s.collapses_evaluated;
            ops.vetoes.merge(&s.vetoes);
            d.report.stages.coarsen.add(
                s.collapses_evaluated,
                s.vertices_removed() + s.relocations,
                &s.vetoes,
            );
            s
        })
    }

    /// Shape correction (Fig. 21) of `scope` under `rules`; returns the new short edges too.
    fn correct(&mut self, rules: &ShapeRules, scope: Scope) -> (ShapeStats, Vec<[VertId; 2]>) {
        self.timed(Stage::Shape, |d| {
            let (s, short) = correct_shapes(d.mesh, d.field, d.model, rules, scope, d.status);
            d.report.operations.shape.merge(&s);
            d.report.operations.vetoes.merge(&s.vetoes);
            d.report
                .stages
                .shape
                .add(s.candidates, s.applied(), &s.vetoes);
            (s, short)
        })
    }

    /// Subdivision of `marked` (Fig. 6 lines 10-11) and snapping of its new boundary
    /// vertices (line 12): returns the pass, the snapping figures and the vertices snapping
    /// moved onto the CAD. An edge whose new vertex snapping had to remove is left alone.
    fn refine_and_snap(
        &mut self,
        marked: &[[VertId; 2]],
    ) -> Result<(RefinePass, SnapStats, Vec<VertHandle>), AdaptError> {
        let mut pass = self.timed(Stage::Refine, |d| refine_edges(d.mesh, d.field, marked));
        self.report.operations.edge_splits += pass.splits;
        self.report.operations.template_interior_vertices += pass.interior_vertices;
        self.report
            .stages
            .refine
            .add(marked.len(), pass.splits, &VetoCounts::default());
        // Handles, not slots: snapping's repairs free slots that later splits reuse.
        let made: Vec<VertHandle> = pass
            .new_boundary
            .iter()
            .map(|v| self.mesh.vert_handle(*v))
            .collect();
        let (mut snap, failed) = self.snap(&pass.new_boundary)?;
        let unsnapped: Vec<VertHandle> = failed.iter().map(|v| self.mesh.vert_handle(*v)).collect();
        let mut moved = Vec::new();
        for (h, [a, b]) in made.iter().zip(&pass.boundary_parents) {
            if self.mesh.resolve_vert(*h).is_some() {
                if !unsnapped.contains(h) {
                    moved.push(*h);
                }
                continue;
            }
            match self.split_off_centre(*a, *b)? {
                Some((m, s)) => {
                    snap.merge(&s);
                    pass.splits += 1;
                    moved.push(m);
                }
                None => self.left_alone.add(self.mesh, *a, *b, InVain::SnapUndone),
            }
        }
        self.unsnapped.extend(unsnapped);
        Ok((pass, snap, moved))
    }

    /// A boundary edge `ab` whose split snapping undid, split again away from its middle (at
    /// [`OFF_CENTRE`] of it from either end, in turn) and the new vertex snapped: the vertex
    /// and the snapping's figures, or None with the mesh and the metrics exactly as they were
    /// (each try is journalled and rolled back whole when its vertex does not reach the
    /// model). Where a chord's mid-point projects onto the model right beside another vertex
    /// (a flat boundary triangle whose apex lies near the middle of the chord, as on
    /// wing_fuselage's thin faces), the new vertex cannot reach that point without flattening
    /// its tets, while a point a third of the way along projects clear of it.
    fn split_off_centre(
        &mut self,
        a: VertId,
        b: VertId,
    ) -> Result<Option<(VertHandle, SnapStats)>, AdaptError> {
        for s in [OFF_CENTRE, 1.0 - OFF_CENTRE] {
            let Some(c) = split_edge(self.mesh, a, b, s) else {
                return Ok(None);
            };
            if c.new_verts.first().is_none_or(|n| n.class.dim == 3) {
                return Ok(None);
            }
            let e = c.evaluate(self.mesh, self.field);
            if !e.is_valid() {
                continue;
            }
            self.mesh.open_journal();
            self.field.open_journal();
            let m = c.apply(self.mesh, self.field).verts[0];
            let h = self.mesh.vert_handle(m);
            let snapped = self.timed(Stage::Snap, |d| {
                snap_vertices(d.mesh, d.model, d.field, &[m], &d.opts.snap)
            });
            let (field_log, mesh_log) = (self.field.close_journal(), self.mesh.close_journal());
            if let Ok((st, failed)) = &snapped {
                if failed.is_empty() && self.mesh.resolve_vert(h).is_some() {
                    let ops = &mut self.report.operations;
                    ops.edge_splits += 1;
                    ops.off_centre_splits += 1;
                    self.report.count_snaps(st);
                    return Ok(Some((h, st.clone())));
                }
            }
            // Not placed, or a geometry error: the try is taken back whole either way.
            self.field.roll_back(field_log);
            self.mesh.roll_back(mesh_log);
            snapped?;
        }
        Ok(None)
    }

    /// Snapping of `verts` onto the CAD (seed §3.4): returns its figures and the vertices
    /// left off it.
    fn snap(&mut self, verts: &[VertId]) -> Result<(SnapStats, Vec<VertId>), AdaptError> {
        self.timed(Stage::Snap, |d| {
            let (s, failed) = snap_vertices(d.mesh, d.model, d.field, verts, &d.opts.snap)?;
            d.report.count_snaps(&s);
            Ok((s, failed))
        })
    }

    /// Before Fig. 6: boundary edges that cut across their curved entity (chords of arcs
    /// wider than about 25°) and that the metric would split anyway are split and snapped
    /// first, level by level, while the cells behind them are the input's.
    fn chord_stage(&mut self) -> Result<(), AdaptError> {
        if !self.opts.chords_first {
            return Ok(());
        }
        for _ in 0..CHORD_LEVELS {
            let measured = self.measure();
            let chords = self.timed(Stage::Mark, |d| {
                coarse_chords(
                    d.mesh,
                    d.field,
                    d.model,
                    &measured.edges,
                    d.opts.l_up,
                    CHORD_SAG,
                )
            })?;
            if chords.is_empty() {
                break;
            }
            let (pass, snap, _) = self.refine_and_snap(&chords)?;
            self.report.chord_splits += pass.splits;
            self.report.chord_snap_failures += snap.attempted - snap.snapped;
            if pass.splits == 0 {
                break;
            }
        }
        Ok(())
    }

    /// Fig. 6 lines 1-5: the first coarsening may lower shape (down to the floor) and lets
    /// new edges grow up to L'_max (at least L_up, so a fine mesh can come back to unit
    /// lengths); shape correction follows. Both repeat while coarsening still finds
    /// something to collapse, since corrected shapes free collapses that were refused.
    fn first_stage(&mut self) {
        self.phase(Phase::First);
        let o = self.opts;
        let measured = self.measure();
        let l_cap = measured.l_max.max(o.l_up);
        let coarsening = CoarsenRules {
            l_low: o.l_low,
            l_cap,
            quality: QualityRule::Floor(o.coarsen_floor),
            flat: o.flat,
        };
        let shape = ShapeRules {
            threshold: o.sliver_threshold,
            l_cap,
            l_low: o.l_low,
            flat: o.flat,
            l_sized: o.l_up,
        };
        let mut short = select_shorter(&measured.edges, o.l_low, |_| true);
        for _round in 0..o.initial_rounds.max(1) {
            let c = self.coarsen(&short, &coarsening);
            self.report.initial_coarsening.merge(&c);
            let (s, _short_made) = self.correct(&shape, Scope::All);
            self.report.initial_shape.merge(&s);
            if c.vertices_removed() == 0 {
                break;
            }
            short = select_shorter(&self.measure().edges, o.l_low, |_| true);
        }
        self.report.tets_after_initial_coarsening = self.mesh.n_tets();
    }

    /// Inside the loop, coarsening may not drop shape nor lengthen edges beyond L_up (line
    /// 13), and shape correction works on what is sized (line 14).
    fn loop_rules(&self) -> (CoarsenRules, ShapeRules) {
        let o = &self.opts;
        (
            CoarsenRules {
                l_low: o.l_low,
                l_cap: o.l_up,
                quality: QualityRule::NoDrop,
                flat: o.flat,
            },
            ShapeRules {
                threshold: o.sliver_threshold,
                l_cap: o.l_up,
                l_low: o.l_low,
                flat: o.flat,
                l_sized: o.l_up,
            },
        )
    }

    /// Fig. 6 lines 8-16: while `L'_max > L_up`, refine. Returns the last measurement.
    fn refine_loop<R: ProgressReply>(
        &mut self,
        progress: &mut impl FnMut(&Iteration) -> R,
    ) -> Result<Measured, AdaptError> {
        self.phase(Phase::Loop);
        let o = self.opts;
        let mut retried = false;
        // Line 7 (and 15): one measurement of every edge gives both L'_max and the marks.
        let mut measured = self.measure();
        self.report.stop = Stop::Converged;
        let (mut lowest, mut lowest_at) = (f64::INFINITY, 0usize);
        let (mut fewest_long, mut fewest_at) = (usize::MAX, 0usize);
        loop {
            if measured.l_max.is_nan() {
                return Err(AdaptError::InvalidInput(
                    "an edge has a NaN metric length: the metric is not finite".into(),
                ));
            }
            if measured.l_max <= o.l_up {
                // A last repair attempt on what could not be placed, after the mesh around
                // it changed; if the moves lengthened edges beyond L_up, the loop goes on.
                let pending: Vec<VertId> = self
                    .unsnapped
                    .iter()
                    .filter_map(|h| self.mesh.resolve_vert(*h))
                    .collect();
                if pending.is_empty() || retried {
                    break;
                }
                retried = true;
                let (_, left) = self.snap(&pending)?;
                self.unsnapped = left.iter().map(|v| self.mesh.vert_handle(*v)).collect();
                measured = self.measure();
                continue;
            }
            if measured.l_max_free <= o.l_up {
                // Every edge left to split is one whose split was undone, its neighbourhood
                // unchanged since: they are named in the report.
                self.report.stop = Stop::Stuck;
                break;
            }
            if self.report.iterations.len() >= o.max_iterations {
                self.report.stop = Stop::IterationCap;
                break;
            }
            // A new low must beat the last by 0.1 %: the stuck shock run alternates between
            // two values that differ in the last digits.
            if measured.l_max_free < lowest * (1.0 - 1e-3) {
                lowest = measured.l_max_free;
                lowest_at = self.report.iterations.len();
            } else if self.report.iterations.len() - lowest_at >= NO_PROGRESS_ITERATIONS {
                self.report.stop = Stop::NoProgress;
                break;
            }
            if let Some(st) = self.status {
                st.set_iteration(self.report.iterations.len() + 1);
            }
            // A stalled L'_max (held by a few edges whose splits come to nothing) must not
            // hold L'_ref above the rest of the mesh: after STALL_ITERATIONS without a new
            // low, every edge longer than L_up is marked.
            let stalled = self.report.iterations.len() - lowest_at >= STALL_ITERATIONS;
            // Once every long edge is marked, the loop ends when their number makes no new
            // low: those left are split and remade, or undone, each time.
            if stalled {
                if measured.long_free < fewest_long {
                    fewest_long = measured.long_free;
                    fewest_at = self.report.iterations.len();
                } else if self.report.iterations.len() - fewest_at >= STUCK_ITERATIONS {
                    self.report.stop = Stop::Stuck;
                    break;
                }
            }
            let it = self.refine_iteration(&measured, stalled)?;
            if it.splits == 0 {
                self.report.stop = Stop::Stalled;
                break;
            }
            if self.mesh.n_tets() >= REORDER_GROWTH * self.reordered_at.max(1) {
                self.reorder();
            }
            measured = self.measure();
            let it = Iteration {
                l_max: measured.l_max,
                ..it
            };
            let stop = progress(&it).wants_stop();
            self.report.iterations.push(it);
            if stop {
                return Err(AdaptError::Stopped(self.report.iterations.len()));
            }
        }
        Ok(measured)
    }

    /// One refinement iteration, Fig. 6 lines 9-14, from `measured`; `stalled`: mark every
    /// edge longer than `L_up` (`L'_ref = L_up`).
    fn refine_iteration(
        &mut self,
        measured: &Measured,
        stalled: bool,
    ) -> Result<Iteration, AdaptError> {
        let o = self.opts;
        let it_start = Instant::now();
        // Line 9. With α = 1, L'_ref = L'_max, and the longest edges are marked themselves.
        let l_max = measured.l_max_free;
        let l_ref = if stalled {
            o.l_up
        } else {
            (o.alpha * l_max).max(o.l_up)
        };
        let threshold = if l_ref >= l_max {
            f64::from_bits(l_max.to_bits() - 1) // the next float below (l_max > 0)
        } else {
            l_ref
        };
        let marked = self.timed(Stage::Mark, |d| {
            let mut marked = select_longer(&measured.edges, threshold);
            marked.retain(|[a, b]| !d.left_alone.holds(d.mesh, *a, *b));
            d.left_alone.marked(d.mesh, &marked);
            marked
        });
        let clock = self.mesh.clock();
        // Lines 10-12.
        let (pass, snap, moved) = self.refine_and_snap(&marked)?;
        let (coarsening, shape) = self.loop_rules();
        let mut it = Iteration {
            iteration: self.report.iterations.len() + 1,
            l_max,
            l_ref,
            splits: pass.splits,
            snap,
            ..Default::default()
        };
        if pass.splits == 0 {
            return Ok(it);
        }
        // Line 13: the short edges this iteration created, with no shape drop and no edge
        // longer than L_up.
        let new_short = self.timed(Stage::Mark, |d| {
            let mut e = new_short_edges(d.mesh, d.field, clock, o.l_low);
            if !d.mesh.required().is_empty() {
                e.retain(|e| !d.mesh.edge_touches_required(e[0], e[1]));
            }
            e
        });
        let c = self.coarsen(&new_short, &coarsening);
        self.report.loop_coarsening.merge(&c);
        // Line 14: the slivers snapping created, around the vertices it moved; the short
        // edges shape correction creates go back to coarsening.
        let moved: Vec<VertId> = moved
            .iter()
            .filter_map(|h| self.mesh.resolve_vert(*h))
            .collect();
        let (s, short_made) = self.correct(&shape, Scope::AroundVertices(&moved));
        self.report.loop_shape.merge(&s);
        let after = self.coarsen(&short_made, &coarsening);
        self.report.loop_coarsening.merge(&after);
        it.new_short_edges = new_short.len();
        it.collapses = c.vertices_removed();
        it.tets = self.mesh.n_tets();
        it.seconds = it_start.elapsed().as_secs_f64();
        Ok(it)
    }

    /// After Fig. 6 line 16: the loop's coarsening and shape correction only see what each
    /// iteration created, so short edges and poor tets left from earlier iterations (whose
    /// collapses were refused then) are offered once more, over the whole mesh, under the
    /// loop's rules (no shape drop, no edge beyond L_up): L'_max stays at most L_up.
    /// `measured` is the loop's last measurement, of the mesh as it is: the first round's
    /// short edges come from it.
    fn closing_stage(&mut self, measured: &Measured) {
        self.phase(Phase::Closing);
        let (coarsening, shape) = self.loop_rules();
        for round in 0..self.opts.final_rounds {
            let again;
            let edges = if round == 0 {
                &measured.edges
            } else {
                again = self.measure();
                &again.edges
            };
            let short = select_shorter(edges, self.opts.l_low, |_| true);
            let c = self.coarsen(&short, &coarsening);
            self.report.final_coarsening.merge(&c);
            let (s, short_made) = self.correct(&shape, Scope::All);
            self.report.final_shape.merge(&s);
            let after = self.coarsen(&short_made, &coarsening);
            self.report.final_coarsening.merge(&after);
            if c.vertices_removed() + s.applied() + after.collapses == 0 {
                break;
            }
        }
    }

    /// The chord feedback ([`ChordFeedback`]) on a converged, closed and optimized mesh:
    /// returns the last measurement of its edges.
    fn chord_feedback<R: ProgressReply>(
        &mut self,
        progress: &mut impl FnMut(&Iteration) -> R,
    ) -> Result<Measured, AdaptError> {
        if self.opts.chordal == ChordalBound::Off {
            return Ok(self.measure());
        }
        let t = Instant::now();
        let (bound, curved) = self.timed(Stage::Mark, |d| {
            let bound = d.opts.chordal.for_model(crate::model::model_size(d.model)?);
            let mut curved = curved_face_tags(d.model)?;
            curved.sort_unstable();
            Ok::<_, GeomError>((bound, curved))
        })?;
        self.report.chord_feedback.seconds += t.elapsed().as_secs_f64();
        for round in 0..=CHORD_FEEDBACK_ROUNDS {
            let t = Instant::now();
            let found = self.timed(Stage::Mark, |d| {
                spots_over_bound(d.mesh, d.model, bound, d.opts.l_up, &curved)
            })?;
            let fb = &mut self.report.chord_feedback;
            fb.seconds += t.elapsed().as_secs_f64();
            fb.over_bound.push(found.spots.len());
            fb.worst_over.push(found.worst);
            if found.spots.is_empty() || round == CHORD_FEEDBACK_ROUNDS {
                break;
            }
            fb.rounds += 1;
            fb.vertices_refined += self.field.add_spots(self.mesh, &found.spots);
            let measured = self.refine_loop(progress)?;
            if !(measured.l_max <= self.opts.l_up && self.report.stop == Stop::Converged) {
                return Ok(measured);
            }
            self.closing_stage(&measured);
            self.optimize();
        }
        Ok(self.measure())
    }

    /// Optimization ([`crate::optimize`]) under the loop's rules.
    fn optimize(&mut self) {
        self.phase(Phase::Optimize);
        let o = self.opts;
        // Alone, on a mesh the loop did not size, no new edge may be longer than the longest
        // one already there (or than L_up): the sizes are the mesh's.
        let l_cap = if o.optimize_only {
            self.measure().l_max.max(o.l_up)
        } else {
            o.l_up
        };
        let rules = OptimizeRules {
            target: o.optimize_target,
            swap_below: o.optimize_target,
            passes: o.optimize_passes,
            min_gain: 0.005,
            l_cap,
            l_low: o.l_low,
            flat: o.flat,
        };
        self.timed(Stage::Optimize, |d| {
            let s = optimize(d.mesh, d.field, d.model, &rules, d.status);
            d.report.stages.optimize.add(
                s.smooth_judged + s.swap_judged,
                s.smoothed + s.swaps,
                &s.vetoes,
            );
            d.report.optimization.merge(&s);
        });
    }

    /// The edges still longer than L_up after the loop, longest first (at most
    /// [`MAX_STUCK_EDGES`]): where they are, on which model entity, how long.
    fn stuck_edges(&self, measured: &[([VertId; 2], f64)]) -> Vec<StuckEdge> {
        let mut long: Vec<&([VertId; 2], f64)> = measured
            .iter()
            .filter(|(_, l)| *l > self.opts.l_up || l.is_nan())
            .collect();
        long.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        long.iter()
            .take(MAX_STUCK_EDGES)
            .map(|([a, b], l)| StuckEdge {
                ends: [*a, *b].map(|v| self.mesh.coord(v).to_array()),
                entity: edge_entity(self.mesh, *a, *b)
                    .map_or_else(|| "no model entity".to_string(), |e| e.to_string()),
                length: *l,
                left_alone: self.left_alone.why(self.mesh, *a, *b),
            })
            .collect()
    }
}

/// Adapt `mesh` (classified on `model`) to the metric in `field` (Fig. 6). The mesh must pass
/// [`Mesh::check`]; `progress` is called after every iteration, and may ask to stop
/// ([`ProgressReply`]). Deterministic for a given input; terminates (splits always apply;
/// the iteration cap reports rather than hangs).
///
/// The procedure, in stages (each timed in [`Report::stages`]):
/// 1. lines 1-5, the first stage: coarsening and shape correction of the input;
/// 2. lines 7-16, the loop: mark the edges longer than `L'_ref`, split them, snap the new
///    boundary vertices, coarsen what that made short and correct the shapes snapping
///    spoiled, until `L'_max ≤ L_up`;
/// 3. the closing stage (a departure from Fig. 6, [`Options::final_rounds`]): coarsening
///    and shape correction over the whole mesh;
/// 4. optimization ([`crate::optimize`], past the seed): swaps and smoothing that raise η'
///    toward [`Options::optimize_target`] without taking an edge out of the band.
///
/// On return the mesh is compact and its ids are in space order
/// ([`Mesh::reorder_for_locality`]), and `field` follows them: ids held before the call are
/// invalid.
pub fn adapt<R: ProgressReply>(
    mesh: &mut Mesh,
    model: &dyn GeometricModel,
    field: &mut MeshMetric,
    opts: &Options,
    progress: impl FnMut(&Iteration) -> R,
) -> Result<Report, AdaptError> {
    adapt_watched(mesh, model, field, opts, None, progress)
}

/// [`adapt`], telling `status` (when given) what it is doing as it goes, for a watcher on
/// another thread ([`crate::progress::watch`]). The result is the same with or without.
pub fn adapt_watched<R: ProgressReply>(
    mesh: &mut Mesh,
    model: &dyn GeometricModel,
    field: &mut MeshMetric,
    opts: &Options,
    status: Option<&Status>,
    mut progress: impl FnMut(&Iteration) -> R,
) -> Result<Report, AdaptError> {
    let start = Instant::now();
    if let Some(st) = status {
        st.set_l_up(opts.l_up);
        st.set_tets(mesh.n_tets());
    }
    let violations = mesh.check();
    if let Some(v) = violations.first() {
        return Err(AdaptError::InvalidInput(format!(
            "{v}{}",
            if violations.len() > 1 {
                format!(" (and {} more)", violations.len() - 1)
            } else {
                String::new()
            }
        )));
    }
    let report = Report {
        options: Some(*opts),
        metric: field.source().describe(),
        input: Some(mesh_stats(mesh, field.all(), opts.l_low, opts.l_up)),
        stages_run: vec![
            "coarsening (lines 1-2, 13)".into(),
            "shape correction by sliver analysis and Table 2's operations (lines 4-5, 14)".into(),
            "refinement (lines 7-12, 15)".into(),
            "snapping (line 12)".into(),
        ],
        ..Default::default()
    };
    let mut report = report;
    if opts.optimize_passes > 0 {
        report
            .stages_run
            .push("optimization (edge swaps and vertex smoothing)".into());
    }
    let mesh_tets_in = mesh.n_tets();
    let mut d = Driver {
        mesh,
        model,
        field,
        opts: *opts,
        report,
        unsnapped: Vec::new(),
        left_alone: LeftAlone::default(),
        reordered_at: mesh_tets_in,
        status,
    };
    let measured = if opts.optimize_only {
        d.report.stages_run = vec!["optimization (edge swaps and vertex smoothing)".into()];
        d.report.stop = Stop::NotRun;
        d.optimize();
        d.measure()
    } else {
        d.chord_stage()?;
        d.first_stage();
        let measured = d.refine_loop(&mut progress)?;
        if measured.l_max <= opts.l_up && d.report.stop == Stop::Converged {
            d.closing_stage(&measured);
            d.optimize();
            d.chord_feedback(&mut progress)?
        } else {
            measured
        }
    };
    let mut report = std::mem::take(&mut d.report);
    // A vertex left off its entity and then removed by coarsening is no failure.
    report.snap_failures = d
        .unsnapped
        .iter()
        .filter_map(|h| d.mesh.resolve_vert(*h))
        .filter(|v| {
            d.mesh
                .vert_class(*v)
                .is_some_and(|e| e.dim == 1 || e.dim == 2)
        })
        .count();
    report.l_max = measured.l_max;
    report.converged = measured.l_max <= opts.l_up;
    if opts.optimize_only {
        // Nothing was asked of the lengths.
    } else if report.converged {
        report.stop = Stop::Converged;
    } else {
        report.stuck_edges = d.stuck_edges(&measured.edges);
    }
    // Output ids in space order (vertices along a Hilbert curve, tets by lowest vertex).
    let ids = d.mesh.reorder_for_locality();
    d.field.remap(&ids);
    // The output is checked as the input was: every modification was judged locally, and
    // a fold (a vertex inside a tet not its own, which positive tets allow at the boundary)
    // is only seen globally.
    let violations = d.mesh.check();
    report.output_violation_count = violations.len();
    report.output_violations = violations
        .iter()
        .take(MAX_STUCK_EDGES)
        .map(|v| v.to_string())
        .collect();
    let mesh_tets = d.mesh.n_tets();
    report.output = Some(mesh_stats(d.mesh, d.field.all(), opts.l_low, opts.l_up));
    report.times.total = start.elapsed().as_secs_f64();
    if let Some(st) = status {
        st.set_tets(mesh_tets);
        st.set_phase(Phase::Done);
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_edge_split_in_vain_three_times_is_left_alone_for_good() {
        let mut m = crate::mesh::fixtures::kuhn_grid(2);
        let [a, b] = m.edges()[0];
        let t = m.vert_tets(a)[0];
        let mut left = LeftAlone::default();
        assert!(!left.holds(&m, a, b));
        left.add(&m, a, b, InVain::Remade);
        assert!(left.holds(&m, a, b) && left.holds(&m, b, a));
        // A tet around an end changes: the edge is tried again.
        m.renew_tet(t);
        assert!(!left.holds(&m, a, b));
        for _ in 1..LEFT_ALONE_TRIES {
            left.add(&m, a, b, InVain::Remade);
        }
        m.renew_tet(t);
        assert!(
            left.holds(&m, a, b),
            "left alone after {LEFT_ALONE_TRIES} tries"
        );
        // An edge never split in vain is not.
        let c = m.tet(t).into_iter().find(|v| *v != a && *v != b).unwrap();
        assert!(!left.holds(&m, a, c));
    }

    #[test]
    fn an_edge_marked_again_with_the_same_ends_is_split_in_vain() {
        let m = crate::mesh::fixtures::kuhn_grid(2);
        let edges = m.edges();
        let (e, f) = (edges[0], edges[1]);
        let mut left = LeftAlone::default();
        left.marked(&m, &[e, f]);
        assert!(!left.holds(&m, e[0], e[1]), "marked once: not in vain");
        // Marked again (its split's vertex was removed, remaking it): in vain, and left
        // alone while its neighbourhood does not change.
        left.marked(&m, &[e]);
        assert_eq!(left.why(&m, e[0], e[1]), Some(InVain::Remade));
        assert!(!left.holds(&m, f[0], f[1]));
        // f, marked in the first of these calls, marked again REMARK_WINDOW calls later
        // still counts.
        for _ in 2..REMARK_WINDOW {
            left.marked(&m, &[]);
        }
        left.marked(&m, &[f]);
        assert!(left.holds(&m, f[0], f[1]));
        // After a gap longer than the window it does not.
        let g = edges[2];
        left.marked(&m, &[g]);
        for _ in 0..REMARK_WINDOW {
            left.marked(&m, &[]);
        }
        left.marked(&m, &[g]);
        assert!(!left.holds(&m, g[0], g[1]));
    }

    #[test]
    fn options_follow_eq7_and_validate_alpha() {
        let o = Options::new(None, None, None).unwrap();
        assert!((o.l_low - 0.5 * o.l_up).abs() < 1e-15 && o.alpha == 0.8);
        let o = Options::new(Some(2.0), None, None).unwrap();
        assert_eq!(o.l_low, 1.0);
        let o = Options::new(None, Some(0.4), None).unwrap();
        assert_eq!(o.l_up, 0.8);
        assert!(matches!(
            Options::new(Some(1.0), Some(0.6), None),
            Err(OptionsError::Eq7 { .. })
        ));
        assert!(matches!(
            Options::new(None, None, Some(0.5)),
            Err(OptionsError::Alpha(_))
        ));
        assert!(Options::new(Some(f64::NAN), None, None).is_err());
    }
}
