//! The `cadapt` command line. Parsing, progress and exit codes only; the work is the
//! library's. Exit status: 0 success, 1 a failure or a check that found violations, 2 a usage
//! error (from clap).

use anyhow::{bail, Context, Result};
use cadapt::adapt::{adapt, Options};
use cadapt::classify::{classify, ClassifyOptions, ClassifyReport};
use cadapt::geometry::GeometricModel;
use cadapt::geometry_check::check_against_model;
use cadapt::io::{self, write_atomic};
use cadapt::metric::load_metric;
use cadapt::metric::MeshMetric;
use cadapt::model::load_model;
use cadapt::stats::mesh_stats;
use cadapt::stats::metric_fields;
use clap::{Args, Parser, Subcommand};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "cadapt",
    version,
    about = "Anisotropic tetrahedral mesh adaptation on CAD models",
    long_about = "Anisotropic tetrahedral mesh adaptation on CAD models by local mesh \
                  modification (Li, Shephard & Beall 2005).\n\nMetric SPEC is a preset \
                  (`shock:T`, the seed's expanding spherical shock; `iso:H`, uniform size H) \
                  or a file: Medit .sol (SolAtVertices type 1 or 3) or Gmsh .msh with a \
                  $NodeData field of 1, 6 or 9 components."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Edge-length and quality statistics of a mesh in metric space (seed Fig. 32).
    Stats(StatsArgs),
    /// Classify a mesh onto a CAD model from scratch and write it as MSH 4.1 whose $Entities
    /// mirror the CAD topology, with parametric coordinates.
    Classify(ClassifyArgs),
    /// Check a mesh against a CAD model (an unclassified mesh is classified first); exit 1
    /// on any violation.
    Check(CheckArgs),
    /// Adapt a mesh of a CAD model to a metric (seed Fig. 6), snapping new boundary
    /// vertices onto the CAD.
    Adapt(AdaptArgs),
}

#[derive(Args)]
struct AdaptArgs {
    #[command(flatten)]
    input: ModelMesh,
    /// The metric: shock:T, iso:H, a .sol or a .msh with $NodeData.
    #[arg(long, value_name = "SPEC")]
    metric: String,
    /// Output mesh: .msh (MSH 4.1 with classification and parameters) or .mesh (Medit).
    #[arg(short = 'o', long = "output")]
    output: PathBuf,
    /// Write the report (input and output statistics, iterations, operation counts, snap
    /// failures, times) as JSON.
    #[arg(long, value_name = "R.json")]
    report: Option<PathBuf>,
    /// Write the adapted mesh as VTU with η', metric edge lengths and desired sizes.
    #[arg(long, value_name = "V.vtu")]
    vtu: Option<PathBuf>,
    /// Upper end of the edge length band in metric space [default √2]; L_low follows eq. 7.
    #[arg(long, conflicts_with = "l_low")]
    l_up: Option<f64>,
    /// Lower end of the band [default 1/√2]; L_up follows eq. 7.
    #[arg(long)]
    l_low: Option<f64>,
    /// Length reduction rate α in [√2/2, 1] (eq. 13) [default 0.8].
    #[arg(long)]
    alpha: Option<f64>,
    /// Refinement iterations before stopping [default 200].
    #[arg(long)]
    max_iterations: Option<usize>,
    /// Worker threads [default: all cores]. The result does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
}

#[derive(Args)]
struct ModelMesh {
    /// The CAD model (.step/.stp, .brep, .igs/.iges).
    #[arg(long)]
    model: PathBuf,
    /// The mesh (.msh 4.1/2.2, .mesh or ASCII .vtu).
    #[arg(long)]
    mesh: PathBuf,
    /// Distance within which a vertex is on a model entity, model units [default:
    /// max(1e-6 × model size, 10 × the largest CAD tolerance)].
    #[arg(long)]
    tol: Option<f64>,
}

#[derive(Args)]
struct ClassifyArgs {
    #[command(flatten)]
    input: ModelMesh,
    /// Output mesh: .msh (MSH 4.1) or .mesh (Medit).
    #[arg(short = 'o', long = "output")]
    output: PathBuf,
    /// Write MSH 4.1 binary instead of ASCII.
    #[arg(long)]
    binary: bool,
}

#[derive(Args)]
struct CheckArgs {
    #[command(flatten)]
    input: ModelMesh,
    /// Also write the report as JSON to this file.
    #[arg(long, value_name = "OUT")]
    json: Option<PathBuf>,
}

#[derive(Args)]
struct Band {
    /// Lower end of the accepted edge length band in metric space [default: l_up / 2, or
    /// 1/√2 when neither is given].
    #[arg(long)]
    l_low: Option<f64>,
    /// Upper end of the band [default: 2 l_low, or √2 when neither is given].
    #[arg(long)]
    l_up: Option<f64>,
}

impl Band {
    /// The band, the missing end derived by eq. 7 (`L_low = 0.5 L_up`).
    fn resolve(&self) -> Result<(f64, f64)> {
        let (lo, up) = match (self.l_low, self.l_up) {
            (None, None) => (0.5f64.sqrt(), 2f64.sqrt()),
            (Some(lo), None) => (lo, 2.0 * lo),
            (None, Some(up)) => (0.5 * up, up),
            (Some(lo), Some(up)) => (lo, up),
        };
        if !(lo.is_finite() && up.is_finite() && lo > 0.0 && lo < up) {
            bail!("the length band [{lo}, {up}] must satisfy 0 < l_low < l_up");
        }
        Ok((lo, up))
    }
}

#[derive(Args)]
struct StatsArgs {
    /// The mesh (.msh 4.1/2.2, .mesh or ASCII .vtu).
    #[arg(long)]
    mesh: PathBuf,
    /// The metric: shock:T, iso:H, a .sol or a .msh with $NodeData.
    #[arg(long, value_name = "SPEC")]
    metric: String,
    /// Also write the figures as JSON to this file.
    #[arg(long, value_name = "OUT")]
    json: Option<PathBuf>,
    /// Also write the mesh as VTU with per-tet η' and shortest/longest metric edge and
    /// per-vertex desired sizes, to see in ParaView where the mesh misses the metric.
    #[arg(long, value_name = "V.vtu")]
    vtu: Option<PathBuf>,
    #[command(flatten)]
    band: Band,
}

fn stats(a: &StatsArgs) -> Result<ExitCode> {
    let (l_low, l_up) = a.band.resolve()?;
    let file = io::read_mesh(&a.mesh)?;
    let source = load_metric(&a.metric, &a.mesh, &file)?;
    let metrics = source.vertex_metrics(&file.mesh)?;
    let s = mesh_stats(&file.mesh, &metrics, l_low, l_up);
    println!(
        "mesh   {}\nmetric {}\n",
        a.mesh.display(),
        source.describe()
    );
    print!("{s}");
    let mut outputs: Vec<Output> = Vec::new();
    if let Some(out) = &a.json {
        outputs.push((out, Box::new(|| write_json(out, &s))));
    }
    if let Some(v) = &a.vtu {
        outputs.push((
            v,
            Box::new(|| {
                let fields = metric_fields(&file.mesh, &metrics);
                Ok(io::vtu::write(v, &file.mesh, &fields)?)
            }),
        ));
    }
    write_all_or_none(outputs)?;
    Ok(ExitCode::SUCCESS)
}

/// An output file and how to write it.
type Output<'a> = (&'a Path, Box<dyn FnOnce() -> Result<()> + 'a>);

/// Write `outputs` in order, all or none: on the first failure, remove what this run
/// already wrote and return the error.
fn write_all_or_none(outputs: Vec<Output>) -> Result<()> {
    let mut written: Vec<&Path> = Vec::new();
    for (path, write) in outputs {
        if let Err(e) = write() {
            for p in written {
                let _ = std::fs::remove_file(p);
            }
            return Err(e);
        }
        written.push(path);
    }
    Ok(())
}

/// Write `value` as pretty JSON through an atomic write.
fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value).context("serializing the report")?;
    write_atomic(path, |w| {
        w.write_all(text.as_bytes())?;
        w.write_all(b"\n")
    })?;
    Ok(())
}

/// Read the model and the mesh and classify the mesh from scratch.
fn load_and_classify(
    a: &ModelMesh,
    always: bool,
) -> Result<(
    Box<dyn GeometricModel>,
    io::MeshFile,
    Option<ClassifyReport>,
)> {
    if let Some(t) = a.tol {
        if !(t.is_finite() && t > 0.0) {
            bail!("--tol {t} must be a positive number");
        }
    }
    let model = load_model(&a.model)?;
    let mut file = io::read_mesh(&a.mesh)?;
    let report = if always || !file.mesh.is_classified() {
        let opts = ClassifyOptions { tolerance: a.tol };
        Some(
            classify(&mut file.mesh, model.as_ref(), &opts).with_context(|| {
                format!(
                    "classifying {} onto {}",
                    a.mesh.display(),
                    a.model.display()
                )
            })?,
        )
    } else {
        None
    };
    Ok((model, file, report))
}

fn print_classify_report(r: &ClassifyReport) {
    let d = r.vertices_by_dim;
    println!(
        "classified: {} vertices on model vertices, {} on edges, {} on faces, {} in regions",
        d[0], d[1], d[2], d[3]
    );
    println!(
        "            {} triangles, {} segments, {} tet components (tolerance {:.2e})",
        r.triangles, r.segments, r.tet_components, r.tolerance
    );
    if let Some(a) = r.agreement {
        let pct = |x: [usize; 2]| 100.0 * x[0] as f64 / x[1].max(1) as f64;
        println!(
            "agreement with the mesh file's tags: vertices {:.2} %, triangles {:.2} %, \
             segments {:.2} %, tets {:.2} %",
            pct(a.vertices),
            pct(a.triangles),
            pct(a.segments),
            pct(a.tets)
        );
    }
}

fn classify_cmd(a: &ClassifyArgs) -> Result<ExitCode> {
    let (_, file, report) = load_and_classify(&a.input, true)?;
    if let Some(r) = &report {
        print_classify_report(r);
    }
    let enc = if a.binary {
        io::msh::Encoding::Binary
    } else {
        io::msh::Encoding::Ascii
    };
    io::write_mesh(&a.output, &file.mesh, enc)?;
    println!("wrote {}", a.output.display());
    Ok(ExitCode::SUCCESS)
}

fn check_cmd(a: &CheckArgs) -> Result<ExitCode> {
    let (model, mut file, report) = load_and_classify(&a.input, false)?;
    if let Some(r) = &report {
        println!("the mesh carried no classification; classified it first");
        print_classify_report(r);
    }
    let tol = match (a.input.tol, &report) {
        (Some(t), _) => t,
        (None, Some(r)) => r.tolerance,
        (None, None) => cadapt::classify::default_tolerance(model.as_ref())?,
    };
    let r = check_against_model(&mut file.mesh, model.as_ref(), tol)?;
    println!(
        "boundary vertices: {}, max distance from their entity {:.3e} (tolerance {:.1e})",
        r.boundary_vertices, r.max_vertex_distance, r.tolerance
    );
    println!(
        "chord error of boundary triangles: max {:.3e} ({:.3e} of the triangle's longest edge)",
        r.max_chord_error, r.max_chord_error_relative
    );
    for v in &r.volumes {
        println!(
            "region {}: mesh volume {:.6e}, CAD volume {:.6e}, relative error {:+.3e}",
            v.region, v.mesh, v.cad, v.relative_error
        );
    }
    if let Some(out) = &a.json {
        write_json(out, &r)?;
    }
    if r.passes() {
        println!("check passed");
        Ok(ExitCode::SUCCESS)
    } else {
        println!("{} violations:", r.violations.len());
        for v in r.violations.iter().take(50) {
            println!("  {v}");
        }
        if r.violations.len() > 50 {
            println!("  ... and {} more", r.violations.len() - 50);
        }
        Ok(ExitCode::FAILURE)
    }
}

fn adapt_cmd(a: &AdaptArgs) -> Result<ExitCode> {
    let mut opts = Options::new(a.l_up, a.l_low, a.alpha)?;
    if let Some(n) = a.max_iterations {
        if n == 0 {
            bail!("--max-iterations must be at least 1");
        }
        opts.max_iterations = n;
    }
    let (model, mut file, report) = load_and_classify(&a.input, true)?;
    if let Some(r) = &report {
        print_classify_report(r);
    }
    let source = load_metric(&a.metric, &a.input.mesh, &file)?;
    let mut field = MeshMetric::new(source.as_ref(), &file.mesh)?;
    let tty = std::io::stderr().is_terminal();
    let r = adapt(&mut file.mesh, model.as_ref(), &mut field, &opts, |it| {
        if tty {
            eprint!(
                "\riteration {:>2}: L'max {:>9.3} -> split {:>8} edges, {:>9} tets",
                it.iteration, it.l_max, it.splits, it.tets
            );
        }
    })?;
    if tty {
        eprintln!();
    }
    println!("stages run: {}", r.stages_run.join(", "));
    println!(
        "stages not implemented yet (skipped): {}",
        r.stages_pending.join(", ")
    );
    let c0 = &r.initial_coarsening;
    println!(
        "initial coarsening: {} tets -> {} ({} collapses, {} swap-collapses, {} relocations; {} refused)",
        r.input.as_ref().map_or(0, |s| s.tets),
        r.tets_after_initial_coarsening,
        c0.collapses,
        c0.swap_collapses,
        c0.relocations,
        c0.vetoes.total()
    );
    println!(" iter    L'max    L'ref    splits  snapped  failed collapses      tets");
    for it in &r.iterations {
        println!(
            " {:>4} {:>8.3} {:>8.3} {:>9} {:>8} {:>7} {:>9} {:>9}",
            it.iteration,
            it.l_max,
            it.l_ref,
            it.splits,
            it.snap.snapped,
            it.snap.failed,
            it.collapses,
            it.tets
        );
    }
    println!(
        "final L'max {:.4} ({}), snap failures {}, {:.2} s (mark {:.2}, coarsen {:.2}, refine {:.2}, snap {:.2})",
        r.l_max,
        match r.stop {
            cadapt::adapt::Stop::Converged => "<= L_up",
            cadapt::adapt::Stop::Stalled => "NOT converged: stalled, no marked edge could be split",
            cadapt::adapt::Stop::IterationCap => "NOT converged: iteration cap",
        },
        r.snap_failures,
        r.times.total,
        r.times.mark,
        r.times.coarsen,
        r.times.refine,
        r.times.snap
    );
    if let Some(out) = &r.output {
        println!("\n{out}");
    }
    let mut outputs: Vec<Output> = vec![(
        &a.output,
        Box::new(|| {
            Ok(io::write_mesh(
                &a.output,
                &file.mesh,
                io::msh::Encoding::Ascii,
            )?)
        }),
    )];
    if let Some(v) = &a.vtu {
        outputs.push((
            v,
            Box::new(|| {
                let fields = metric_fields(&file.mesh, field.all());
                Ok(io::vtu::write(v, &file.mesh, &fields)?)
            }),
        ));
    }
    if let Some(p) = &a.report {
        outputs.push((p, Box::new(|| write_json(p, &r))));
    }
    write_all_or_none(outputs)?;
    println!("wrote {}", a.output.display());
    Ok(if r.converged && r.snap_failures == 0 {
        ExitCode::SUCCESS
    } else {
        eprintln!("cadapt: warning: the adaptation did not fully succeed (see above)");
        ExitCode::FAILURE
    })
}

fn run() -> Result<ExitCode> {
    let cli = Cli::parse();
    if let Command::Adapt(a) = &cli.command {
        if let Some(n) = a.threads {
            if n == 0 {
                bail!("--threads must be at least 1");
            }
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build_global()
                .context("setting up the thread pool")?;
        }
    }
    match &cli.command {
        Command::Adapt(a) => adapt_cmd(a),
        Command::Stats(a) => stats(a),
        Command::Classify(a) => classify_cmd(a),
        Command::Check(a) => check_cmd(a),
    }
}

fn main() -> ExitCode {
    // A panic is a bug in cadapt, never the user's fault: report it as such, without the
    // default hook's backtrace noise, and exit non-zero.
    std::panic::set_hook(Box::new(|info| {
        eprintln!("cadapt: internal error: {info}\nplease report this with the input files");
    }));
    match std::panic::catch_unwind(run) {
        Ok(Ok(code)) => code,
        Ok(Err(e)) => {
            eprintln!("cadapt: error: {e:#}");
            ExitCode::FAILURE
        }
        Err(_) => ExitCode::FAILURE,
    }
}
