//! Live progress of a running adaptation, for a watcher on another thread: the driver and
//! its stages write what they are doing into a [`Status`] (atomics only: writing never
//! waits, and costs a relaxed store), and [`watch`] runs the adaptation while a second
//! thread reads the status and reports it, on phase changes and at a fixed interval.
//!
//! The status is owned by the caller and lives only for one run: no global state, and the
//! adaptation's result does not depend on whether anyone watches.

use crate::adapt::Stage;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, AtomicUsize, Ordering::Relaxed};
use std::time::{Duration, Instant};

/// The part of the procedure (seed Fig. 6) running.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Not started: the input is read and classified.
    Starting,
    /// Lines 1-5: coarsening and shape correction of the input.
    First,
    /// Lines 7-16: the refinement loop.
    Loop,
    /// The closing coarsening and shape correction over the whole mesh.
    Closing,
    /// Swaps and smoothing toward the quality target.
    Optimize,
    /// Finished.
    Done,
}

impl Phase {
    const ALL: [Phase; 6] = [
        Phase::Starting,
        Phase::First,
        Phase::Loop,
        Phase::Closing,
        Phase::Optimize,
        Phase::Done,
    ];
    /// Plain words for it.
    pub fn describe(self) -> &'static str {
        match self {
            Phase::Starting => "starting (input read and classified)",
            Phase::First => "first stage (coarsening the input, Fig. 6 lines 1-5)",
            Phase::Loop => "refinement loop (Fig. 6 lines 7-16)",
            Phase::Closing => "closing stage",
            Phase::Optimize => "optimization",
            Phase::Done => "done",
        }
    }
}

const STAGES: [Stage; 6] = [
    Stage::Mark,
    Stage::Coarsen,
    Stage::Shape,
    Stage::Refine,
    Stage::Snap,
    Stage::Optimize,
];

/// Plain words for a stage.
pub fn stage_words(s: Stage) -> &'static str {
    match s {
        Stage::Mark => "measuring edges",
        Stage::Coarsen => "coarsening",
        Stage::Shape => "correcting slivers",
        Stage::Refine => "splitting long edges",
        Stage::Snap => "snapping onto the CAD",
        Stage::Optimize => "swaps and smoothing",
    }
}

/// What a running adaptation is doing, written by the driver, read by a watcher.
#[derive(Debug)]
pub struct Status {
    started: Instant,
    phase: AtomicU8,
    /// 1 + index in `STAGES`; 0 for none.
    stage: AtomicU8,
    iteration: AtomicUsize,
    tets: AtomicUsize,
    /// f64 bits; NaN until measured.
    l_max: AtomicU64,
    l_max_first: AtomicU64,
    l_max_lowest: AtomicU64,
    l_up: AtomicU64,
    /// Items of the current stage's work list done, and listed (0 when unknown).
    done: AtomicUsize,
    listed: AtomicUsize,
}

impl Default for Status {
    fn default() -> Self {
        Status::new()
    }
}

/// A copy of a [`Status`] at one moment.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// Seconds since the status was made.
    pub elapsed: f64,
    /// The phase.
    pub phase: Phase,
    /// The stage within it, if one is running.
    pub stage: Option<Stage>,
    /// Refinement iterations begun (0 before the loop).
    pub iteration: usize,
    /// Tets in the mesh when last told.
    pub tets: usize,
    /// The longest edge in metric space at the last measurement, the first measurement and
    /// the lowest so far (None before any).
    pub l_max: Option<f64>,
    /// First measured `L'max`.
    pub l_max_first: Option<f64>,
    /// Lowest measured `L'max`.
    pub l_max_lowest: Option<f64>,
    /// `L_up`, the goal for `L'max`.
    pub l_up: f64,
    /// Work-list items of the running stage done and listed (listed 0: not known).
    pub done: usize,
    /// See `done`.
    pub listed: usize,
}

fn load_f64(a: &AtomicU64) -> Option<f64> {
    let x = f64::from_bits(a.load(Relaxed));
    (!x.is_nan()).then_some(x)
}

impl Status {
    /// A status at [`Phase::Starting`], its clock started now.
    pub fn new() -> Status {
        let nan = f64::NAN.to_bits();
        Status {
            started: Instant::now(),
            phase: AtomicU8::new(0),
            stage: AtomicU8::new(0),
            iteration: AtomicUsize::new(0),
            tets: AtomicUsize::new(0),
            l_max: AtomicU64::new(nan),
            l_max_first: AtomicU64::new(nan),
            l_max_lowest: AtomicU64::new(nan),
            l_up: AtomicU64::new(std::f64::consts::SQRT_2.to_bits()),
            done: AtomicUsize::new(0),
            listed: AtomicUsize::new(0),
        }
    }
    /// Enter `phase`.
    pub fn set_phase(&self, phase: Phase) {
        let i = Phase::ALL.iter().position(|p| *p == phase).unwrap_or(0);
        self.phase.store(i as u8, Relaxed);
        self.stage.store(0, Relaxed);
    }
    /// Enter `stage` (None: between stages); its work list is not known yet.
    pub fn set_stage(&self, stage: Option<Stage>) {
        let i = stage.map_or(0, |s| 1 + STAGES.iter().position(|x| *x == s).unwrap_or(0));
        self.stage.store(i as u8, Relaxed);
        self.done.store(0, Relaxed);
        self.listed.store(0, Relaxed);
    }
    /// Refinement iteration `i` has begun.
    pub fn set_iteration(&self, i: usize) {
        self.iteration.store(i, Relaxed);
    }
    /// The mesh now has `n` tets.
    pub fn set_tets(&self, n: usize) {
        self.tets.store(n, Relaxed);
    }
    /// The goal for `L'max`.
    pub fn set_l_up(&self, l_up: f64) {
        self.l_up.store(l_up.to_bits(), Relaxed);
    }
    /// `L'max` was measured (NaN is ignored).
    pub fn set_l_max(&self, l: f64) {
        if l.is_nan() {
            return;
        }
        self.l_max.store(l.to_bits(), Relaxed);
        if load_f64(&self.l_max_first).is_none() {
            self.l_max_first.store(l.to_bits(), Relaxed);
        }
        if load_f64(&self.l_max_lowest).is_none_or(|low| l < low) {
            self.l_max_lowest.store(l.to_bits(), Relaxed);
        }
    }
    /// Of the running stage's work list, `done` items of `listed` are done.
    pub fn set_work(&self, done: usize, listed: usize) {
        self.done.store(done, Relaxed);
        self.listed.store(listed, Relaxed);
    }
    /// The status now.
    pub fn snapshot(&self) -> Snapshot {
        let stage = self.stage.load(Relaxed) as usize;
        Snapshot {
            elapsed: self.started.elapsed().as_secs_f64(),
            phase: Phase::ALL[(self.phase.load(Relaxed) as usize).min(Phase::ALL.len() - 1)],
            stage: stage.checked_sub(1).and_then(|i| STAGES.get(i).copied()),
            iteration: self.iteration.load(Relaxed),
            tets: self.tets.load(Relaxed),
            l_max: load_f64(&self.l_max),
            l_max_first: load_f64(&self.l_max_first),
            l_max_lowest: load_f64(&self.l_max_lowest),
            l_up: f64::from_bits(self.l_up.load(Relaxed)),
            done: self.done.load(Relaxed),
            listed: self.listed.load(Relaxed),
        }
    }
}

impl Snapshot {
    /// How far the refinement loop has brought `L'max` toward `L_up`, in [0, 1], on a log
    /// scale: 0 at the first measurement, 1 at `L_up`, from the lowest `L'max` so far
    /// (`L'max` is not monotone: snapping and coarsening make long edges too). None before
    /// the loop or when the first `L'max` is already within `L_up`.
    pub fn loop_fraction(&self) -> Option<f64> {
        let (first, low) = (self.l_max_first?, self.l_max_lowest?);
        if !matches!(self.phase, Phase::Loop) || first <= self.l_up {
            return None;
        }
        let f = 1.0 - (low / self.l_up).max(1.0).ln() / (first / self.l_up).ln();
        Some(f.clamp(0.0, 1.0))
    }
    /// An estimate of the refinement iterations left: each iteration splits the longest
    /// edges at their metric mid-point, halving them, so about log₂(L'max / L_up) more. A
    /// guess, not a bound (snapping and coarsening lengthen edges too). None outside the
    /// loop.
    pub fn iterations_left(&self) -> Option<u32> {
        let l = self.l_max?;
        if !matches!(self.phase, Phase::Loop) {
            return None;
        }
        Some((l / self.l_up).max(1.0).log2().ceil() as u32)
    }
    /// [`Snapshot::describe`] short enough for a terminal's status bar.
    pub fn brief(&self) -> String {
        let mut s = match self.phase {
            Phase::Starting => "starting".to_string(),
            Phase::First => "first stage".to_string(),
            Phase::Loop => format!("loop, iteration {}", self.iteration),
            Phase::Closing => "closing".to_string(),
            Phase::Optimize => "optimization".to_string(),
            Phase::Done => "done".to_string(),
        };
        if let Some(st) = self.stage {
            s.push_str(&format!(": {}", stage_words(st)));
            if self.listed > 0 {
                s.push_str(&format!(" {}/{}", self.done.min(self.listed), self.listed));
            }
        }
        s.push_str(&format!(" | {} tets", self.tets));
        if let Some(l) = self.l_max {
            s.push_str(&format!(" | L'max {l:.3} (goal {:.3})", self.l_up));
        }
        if let Some(k) = self.iterations_left() {
            s.push_str(&format!(" | ~{k} more"));
        }
        s
    }
    /// One line in plain words: phase, stage, work done, tets, `L'max` and the estimate.
    pub fn describe(&self) -> String {
        let mut s = self.phase.describe().to_string();
        if self.phase == Phase::Loop && self.iteration > 0 {
            s.push_str(&format!(", iteration {}", self.iteration));
        }
        if let Some(st) = self.stage {
            s.push_str(&format!(": {}", stage_words(st)));
            if self.listed > 0 {
                s.push_str(&format!(
                    " ({} of {} listed)",
                    self.done.min(self.listed),
                    self.listed
                ));
            }
        }
        s.push_str(&format!("; {} tets", self.tets));
        if let Some(l) = self.l_max {
            s.push_str(&format!(
                "; longest edge {l:.3} in metric space (goal <= {:.3})",
                self.l_up
            ));
        }
        if let Some(k) = self.iterations_left() {
            s.push_str(&format!(
                "; about {k} iteration{} left",
                if k == 1 { "" } else { "s" }
            ));
        }
        s
    }
}

/// Why a watcher was called.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Event {
    /// The phase changed.
    Phase,
    /// The interval passed without a phase change.
    Tick,
}

/// Run `work` while a second thread reads `status` every `poll` and calls `show` on every
/// phase change and whenever `every` has passed since it last did. `work` starts after the
/// first call, which shows the phase the status is in then; the last call, after `work`
/// returns, shows the phase it ended in (such as [`Phase::Done`]) if not shown yet. Returns
/// `work`'s result once the watcher has stopped.
pub fn watch<T>(
    status: &Status,
    poll: Duration,
    every: Duration,
    mut show: impl FnMut(&Snapshot, Event) + Send,
    work: impl FnOnce() -> T,
) -> T {
    let stop = AtomicBool::new(false);
    // The work waits for the watcher's first report, so that it always shows the phase the
    // run starts in.
    let started = AtomicBool::new(false);
    std::thread::scope(|scope| {
        let watcher = scope.spawn(|| {
            let mut last_phase = None;
            let mut last_shown = Instant::now();
            loop {
                let finished = stop.load(Relaxed);
                let snap = status.snapshot();
                if last_phase != Some(snap.phase) {
                    last_phase = Some(snap.phase);
                    last_shown = Instant::now();
                    show(&snap, Event::Phase);
                    started.store(true, Relaxed);
                } else if last_shown.elapsed() >= every && !finished {
                    last_shown = Instant::now();
                    show(&snap, Event::Tick);
                }
                if finished {
                    break;
                }
                std::thread::sleep(poll);
            }
        });
        while !started.load(Relaxed) && !watcher.is_finished() {
            std::thread::yield_now();
        }
        // Set on the way out even when `work` panics: the scope joins the watcher before
        // the panic goes on, and a watcher never told to stop would hang the process.
        let stopper = StopOnDrop(&stop);
        let out = work();
        drop(stopper);
        let _ = watcher.join();
        out
    })
}

/// Sets its flag when dropped (by the normal return or by an unwinding panic).
struct StopOnDrop<'a>(&'a AtomicBool);

impl Drop for StopOnDrop<'_> {
    fn drop(&mut self) {
        self.0.store(true, Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panicking_work_stops_the_watcher_and_the_panic_goes_on() {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let status = Status::new();
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                watch(
                    &status,
                    Duration::from_millis(1),
                    Duration::from_secs(60),
                    |_, _| {},
                    || panic!("work failed"),
                )
            }));
            let _ = tx.send(r.is_err());
        });
        let panicked = rx
            .recv_timeout(Duration::from_secs(30))
            .expect("watch returned within 30 s of its work panicking");
        assert!(panicked);
    }

    #[test]
    fn a_snapshot_reads_what_was_written() {
        let s = Status::new();
        assert_eq!(s.snapshot().phase, Phase::Starting);
        assert_eq!(s.snapshot().l_max, None);
        s.set_phase(Phase::Loop);
        s.set_stage(Some(Stage::Coarsen));
        s.set_work(3, 10);
        s.set_iteration(4);
        s.set_tets(1234);
        s.set_l_max(8.0);
        s.set_l_max(2.0);
        s.set_l_max(4.0);
        s.set_l_max(f64::NAN);
        let snap = s.snapshot();
        assert_eq!(snap.stage, Some(Stage::Coarsen));
        assert_eq!((snap.done, snap.listed), (3, 10));
        assert_eq!(snap.iteration, 4);
        assert_eq!(snap.tets, 1234);
        assert_eq!(snap.l_max, Some(4.0));
        assert_eq!(snap.l_max_first, Some(8.0));
        assert_eq!(snap.l_max_lowest, Some(2.0));
        // 4 / √2 → 1.5 halvings: 2 left.
        assert_eq!(snap.iterations_left(), Some(2));
        // log(2/√2) / log(8/√2) = 0.5 / 2.5 of the way left.
        let f = snap.loop_fraction().unwrap();
        assert!((f - 0.8).abs() < 1e-12, "{f}");
        let line = snap.describe();
        for part in [
            "iteration 4",
            "coarsening (3 of 10 listed)",
            "1234 tets",
            "4.000",
        ] {
            assert!(line.contains(part), "{line}");
        }
        s.set_phase(Phase::Closing);
        assert_eq!(s.snapshot().stage, None, "a phase change ends the stage");
        assert_eq!(s.snapshot().iterations_left(), None);
        assert_eq!(s.snapshot().loop_fraction(), None);
    }

    #[test]
    fn the_watcher_sees_every_phase_change_and_returns_the_work() {
        let s = Status::new();
        let seen = std::sync::Mutex::new(Vec::new());
        let out = watch(
            &s,
            Duration::from_millis(1),
            Duration::from_secs(3600),
            |snap, ev| seen.lock().unwrap().push((snap.phase, ev)),
            || {
                while seen.lock().unwrap().is_empty() {
                    std::thread::sleep(Duration::from_millis(1));
                }
                for p in [Phase::First, Phase::Loop, Phase::Done] {
                    s.set_phase(p);
                    // Wait until the watcher has seen it.
                    while !seen.lock().unwrap().iter().any(|x| x.0 == p) {
                        std::thread::sleep(Duration::from_millis(1));
                    }
                }
                42
            },
        );
        assert_eq!(out, 42);
        let seen = seen.into_inner().unwrap();
        let phases: Vec<Phase> = seen.iter().map(|x| x.0).collect();
        assert_eq!(
            phases,
            [Phase::Starting, Phase::First, Phase::Loop, Phase::Done]
        );
        assert!(
            seen.iter().all(|x| x.1 == Event::Phase),
            "no tick in an hour"
        );
    }
}
