//! The overall procedure of the seed's Fig. 6: coarsening and shape correction of the input
//! (lines 1-5), then refinement iterations until `L'_max ≤ L_up` (lines 7-16), each one
//! marking the edges longer than `L'_ref = max(α L'_max, L_up)` (eq. 13), subdividing them,
//! snapping the new boundary vertices onto the model, and then coarsening and shape
//! correction of what that created.

use crate::cavity::{QualityRule, VetoCounts};
use crate::coarsen::{coarsen, CoarsenRules, CoarsenStats};
use crate::mesh::{Mesh, VertHandle, VertId};
use crate::metric::MeshMetric;
use crate::refine::{measure_edges, refine_edges, select_longer};
use crate::shape::{correct_shapes, Scope, ShapeRules, ShapeStats};
use crate::snap::{snap_vertices, SnapOptions, SnapStats};
use crate::stats::{mesh_stats, MeshStats};
use cadapt_geometry::{GeomError, GeometricModel};
use rayon::prelude::*;
use serde::Serialize;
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
    /// worse): the first coarsening's floor. Default 0.1.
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
    /// refinement left elsewhere reach no shape correction without it. Measured (tets with
    /// η' > 0.1, without → with one round): the sphere under `wall:0.005,0.05,0.05`
    /// 89.7 % → 99.9 %, the seed's 4.1 36.4 % → 51.8 % (about 2.7× the time). A
    /// second round adds under 0.3 points.
    pub final_rounds: usize,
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
    /// Whole run, statistics included.
    pub total: f64,
}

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
    /// make edges as long as those they split (the seed's shock under `α = 0.9`).
    NoProgress,
}

/// Iterations of the refinement loop without a new lowest `L'_max` (lower by 0.1 %) after
/// which it stops ([`Stop::NoProgress`]). On the seed's shock with `α = 0.8`, the default, a
/// new low comes within 5 iterations of the last; with `α = 0.9` none comes after iteration
/// 27, while the mesh grows to 153,466 tets by the 200-iteration cap.
pub const NO_PROGRESS_ITERATIONS: usize = 30;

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
}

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
    measured.par_iter().map(|e| e.1).reduce(
        || 0.0,
        |a, b| {
            if a.is_nan() || b.is_nan() {
                f64::NAN
            } else {
                a.max(b)
            }
        },
    )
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

fn count_shape(ops: &mut OperationCounts, s: &ShapeStats) {
    ops.shape.merge(s);
    ops.vetoes.merge(&s.vetoes);
}

fn count_coarsening(ops: &mut OperationCounts, c: &CoarsenStats) {
    ops.edge_collapses += c.collapses;
    ops.swap_collapses += c.swap_collapses;
    ops.point_merges += c.point_merges;
    ops.relocations += c.relocations;
    ops.collapses_evaluated += c.collapses_evaluated;
    ops.vetoes.merge(&c.vetoes);
}

impl Report {
    fn converged_at_loop_end(&self, l_max: f64, opts: &Options) -> bool {
        l_max <= opts.l_up && self.stop == Stop::Converged
    }
}

/// Adapt `mesh` (classified on `model`) to the metric in `field` (Fig. 6). The mesh must pass
/// [`Mesh::check`]; `progress` is called after every iteration, and may ask to stop
/// ([`ProgressReply`]). Deterministic for a given input; terminates (splits always apply;
/// the iteration cap reports rather than hangs).
pub fn adapt<R: ProgressReply>(
    mesh: &mut Mesh,
    model: &dyn GeometricModel,
    field: &mut MeshMetric,
    opts: &Options,
    mut progress: impl FnMut(&Iteration) -> R,
) -> Result<Report, AdaptError> {
    let start = Instant::now();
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
    let mut report = Report {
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

    // Lines 1-5: the first coarsening may lower shape (down to the floor) and lets new edges
    // grow up to L'_max (at least L_up, so a fine mesh can come back to unit lengths); shape
    // correction follows. Both repeat while coarsening still finds something to collapse,
    // since corrected shapes free collapses that were refused.
    let t = Instant::now();
    let measured = measure_edges(mesh, field);
    let l_cap = max_length(&measured).max(opts.l_up);
    report.times.mark += t.elapsed().as_secs_f64();
    let mut short = select_shorter(&measured, opts.l_low, |_| true);
    for _round in 0..opts.initial_rounds.max(1) {
        let t = Instant::now();
        let stage = coarsen(
            mesh,
            field,
            model,
            &short,
            &CoarsenRules {
                l_low: opts.l_low,
                l_cap,
                quality: QualityRule::Floor(opts.coarsen_floor),
                flat: opts.flat,
            },
        );
        count_coarsening(&mut report.operations, &stage);
        report.initial_coarsening.merge(&stage);
        report.times.coarsen += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let (shape, _short_made) = correct_shapes(
            mesh,
            field,
            model,
            &ShapeRules {
                threshold: opts.sliver_threshold,
                l_cap,
                l_low: opts.l_low,
                flat: opts.flat,
                l_sized: opts.l_up,
            },
            Scope::All,
        );
        count_shape(&mut report.operations, &shape);
        report.initial_shape.merge(&shape);
        report.times.shape += t.elapsed().as_secs_f64();
        if stage.vertices_removed() == 0 {
            break;
        }
        short = select_shorter(&measure_edges(mesh, field), opts.l_low, |_| true);
    }
    report.tets_after_initial_coarsening = mesh.n_tets();

    // Vertices that could not be placed in their iteration, retried at the end.
    // Held as handles: coarsening may remove such a vertex and its slot be reused.
    let mut unsnapped: Vec<VertHandle> = Vec::new();
    let mut retried = false;
    // Line 7 (and 15): one measurement of every edge gives both L'_max and the marks.
    let t = Instant::now();
    let mut measured = measure_edges(mesh, field);
    let mut l_max = max_length(&measured);
    report.times.mark += t.elapsed().as_secs_f64();
    report.stop = Stop::Converged;
    let (mut lowest_l_max, mut lowest_at) = (f64::INFINITY, 0usize);
    // Inside the loop, coarsening may not drop shape nor lengthen edges beyond L_up (line 13),
    // and shape correction works on what is sized (line 14).
    let loop_coarsen = CoarsenRules {
        l_low: opts.l_low,
        l_cap: opts.l_up,
        quality: QualityRule::NoDrop,
        flat: opts.flat,
    };
    let loop_shape = ShapeRules {
        threshold: opts.sliver_threshold,
        l_cap: opts.l_up,
        l_low: opts.l_low,
        flat: opts.flat,
        l_sized: opts.l_up,
    };
    // Lines 8-16.
    loop {
        if l_max <= opts.l_up {
            // A last repair attempt on what could not be placed, after the mesh around it
            // changed; if the moves lengthened edges beyond L_up, the loop goes on.
            let pending: Vec<VertId> = unsnapped
                .iter()
                .filter_map(|h| mesh.resolve_vert(*h))
                .collect();
            if pending.is_empty() || retried {
                break;
            }
            retried = true;
            let t = Instant::now();
            let (last, left) = snap_vertices(mesh, model, field, &pending, &opts.snap)?;
            report.operations.snaps += last.snapped;
            report.operations.snap_partial_moves += last.partial_moves;
            report.operations.snap_smoothing_moves += last.smoothed;
            unsnapped = left.iter().map(|v| mesh.vert_handle(*v)).collect();
            report.times.snap += t.elapsed().as_secs_f64();
            let t = Instant::now();
            measured = measure_edges(mesh, field);
            l_max = max_length(&measured);
            report.times.mark += t.elapsed().as_secs_f64();
            continue;
        }
        if l_max.is_nan() {
            return Err(AdaptError::InvalidInput(
                "an edge has a NaN metric length: the metric is not finite".into(),
            ));
        }
        if report.iterations.len() >= opts.max_iterations {
            report.stop = Stop::IterationCap;
            break;
        }
        // A new low must beat the last by 0.1 %: the stuck shock run alternates between two
        // values that differ in the last digits.
        if l_max < lowest_l_max * (1.0 - 1e-3) {
            lowest_l_max = l_max;
            lowest_at = report.iterations.len();
        } else if report.iterations.len() - lowest_at >= NO_PROGRESS_ITERATIONS {
            report.stop = Stop::NoProgress;
            break;
        }
        let it_start = Instant::now();
        // Line 9. With α = 1, L'_ref = L'_max, and the longest edges are marked themselves.
        let l_ref = (opts.alpha * l_max).max(opts.l_up);
        let t = Instant::now();
        let marked = select_longer(
            &measured,
            if l_ref >= l_max {
                f64::from_bits(l_max.to_bits() - 1) // the next float below (l_max > 0)
            } else {
                l_ref
            },
        );
        report.times.mark += t.elapsed().as_secs_f64();
        // Lines 10-11.
        let clock = mesh.clock();
        let t = Instant::now();
        let pass = refine_edges(mesh, field, &marked);
        report.times.refine += t.elapsed().as_secs_f64();
        // Line 12.
        let t = Instant::now();
        let (snap, failed) = snap_vertices(mesh, model, field, &pass.new_boundary, &opts.snap)?;
        unsnapped.extend(failed.iter().map(|v| mesh.vert_handle(*v)));
        let moved: Vec<VertHandle> = pass
            .new_boundary
            .iter()
            .filter(|v| !failed.contains(v))
            .map(|v| mesh.vert_handle(*v))
            .collect();
        report.times.snap += t.elapsed().as_secs_f64();
        report.operations.edge_splits += pass.splits;
        report.operations.template_interior_vertices += pass.interior_vertices;
        report.operations.snaps += snap.snapped;
        report.operations.snap_partial_moves += snap.partial_moves;
        report.operations.snap_smoothing_moves += snap.smoothed;
        if pass.splits == 0 {
            report.stop = Stop::Stalled;
            break;
        }
        // Line 13: the short edges this iteration created, with no shape drop and no edge
        // longer than the current L'_max.
        let t = Instant::now();
        measured = measure_edges(mesh, field);
        l_max = max_length(&measured);
        report.times.mark += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let new_short = select_shorter(&measured, opts.l_low, |v| mesh.vert_birth(v) > clock);
        let stage = coarsen(mesh, field, model, &new_short, &loop_coarsen);
        count_coarsening(&mut report.operations, &stage);
        report.loop_coarsening.merge(&stage);
        report.times.coarsen += t.elapsed().as_secs_f64();
        // Line 14: the slivers snapping created, around the vertices it moved; the short
        // edges shape correction creates go back to coarsening.
        let t = Instant::now();
        let moved: Vec<VertId> = moved.iter().filter_map(|h| mesh.resolve_vert(*h)).collect();
        let (shape, short_made) = correct_shapes(
            mesh,
            field,
            model,
            &loop_shape,
            Scope::AroundVertices(&moved),
        );
        count_shape(&mut report.operations, &shape);
        report.loop_shape.merge(&shape);
        report.times.shape += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let after_shape = coarsen(mesh, field, model, &short_made, &loop_coarsen);
        count_coarsening(&mut report.operations, &after_shape);
        report.loop_coarsening.merge(&after_shape);
        report.times.coarsen += t.elapsed().as_secs_f64();
        // Line 15.
        if stage.vertices_removed() + stage.relocations + shape.applied() > 0 {
            let t = Instant::now();
            measured = measure_edges(mesh, field);
            l_max = max_length(&measured);
            report.times.mark += t.elapsed().as_secs_f64();
        }
        let it = Iteration {
            iteration: report.iterations.len() + 1,
            l_max,
            l_ref,
            splits: pass.splits,
            snap,
            new_short_edges: new_short.len(),
            collapses: stage.vertices_removed(),
            tets: mesh.n_tets(),
            seconds: it_start.elapsed().as_secs_f64(),
        };
        if progress(&it).wants_stop() {
            return Err(AdaptError::Stopped(it.iteration));
        }
        report.iterations.push(it);
    }
    // After line 16: the loop's coarsening and shape correction only see what each
    // iteration created, so short edges and poor tets left from earlier iterations (whose
    // collapses were refused then) are offered once more, over the whole mesh, under the
    // loop's rules (no shape drop, no edge beyond L_up): L'_max stays at most L_up.
    if report.converged_at_loop_end(l_max, opts) {
        for _ in 0..opts.final_rounds {
            let t = Instant::now();
            let short = select_shorter(&measure_edges(mesh, field), opts.l_low, |_| true);
            report.times.mark += t.elapsed().as_secs_f64();
            let t = Instant::now();
            let stage = coarsen(mesh, field, model, &short, &loop_coarsen);
            count_coarsening(&mut report.operations, &stage);
            report.final_coarsening.merge(&stage);
            report.times.coarsen += t.elapsed().as_secs_f64();
            let t = Instant::now();
            let (shape, short_made) = correct_shapes(mesh, field, model, &loop_shape, Scope::All);
            count_shape(&mut report.operations, &shape);
            report.final_shape.merge(&shape);
            report.times.shape += t.elapsed().as_secs_f64();
            let t = Instant::now();
            let after = coarsen(mesh, field, model, &short_made, &loop_coarsen);
            count_coarsening(&mut report.operations, &after);
            report.final_coarsening.merge(&after);
            report.times.coarsen += t.elapsed().as_secs_f64();
            if stage.vertices_removed() + shape.applied() + after.collapses == 0 {
                break;
            }
        }
        let t = Instant::now();
        l_max = max_length(&measure_edges(mesh, field));
        report.times.mark += t.elapsed().as_secs_f64();
    }
    // A vertex left off its entity and then removed by coarsening is no failure.
    report.snap_failures = unsnapped
        .iter()
        .filter_map(|h| mesh.resolve_vert(*h))
        .filter(|v| {
            mesh.vert_class(*v)
                .is_some_and(|e| e.dim == 1 || e.dim == 2)
        })
        .count();
    report.l_max = l_max;
    report.converged = l_max <= opts.l_up;
    if report.converged {
        report.stop = Stop::Converged;
    }
    report.output = Some(mesh_stats(mesh, field.all(), opts.l_low, opts.l_up));
    report.times.total = start.elapsed().as_secs_f64();
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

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
