//! The `cadapt` command line. Parsing, progress and exit codes only; the work is the
//! library's. Exit status: 0 success; 1 a failure (bad input, a failed write, a check that
//! found violations, an adaptation that did not converge); 2 a usage error: what clap
//! refuses, and option values out of their range, which are refused the same way; 128 + N
//! when killed by signal N (SIGINT, SIGTERM, SIGHUP), after removing unfinished outputs.

use anyhow::{Context, Result};
use cadapt::adapt::Options;
use cadapt::budget::{default_max_tets, estimated_tets};
use cadapt::classify::MAX_RELATIVE_TOL;
use cadapt::classify::{classify, ClassifyOptions, ClassifyReport};
use cadapt::geometry::GeometricModel;
use cadapt::geometry_check::{check_against_model, ModelCheckReport};
use cadapt::io::{self, OutputId, Outputs};
use cadapt::mesh::Mesh;
use cadapt::metric::{check_vertex_metrics, load_metric_with_model};
use cadapt::metric::{ChordalBound, MeshMetric};
use cadapt::model::{load_model, model_size};
use cadapt::stats::cad_distance::{cad_distance, CadDistance};
use cadapt::stats::mesh_stats;
use cadapt::stats::metric_fields;
use cadapt::stats::plots;
use clap::{Args, Parser, Subcommand};
use std::fmt;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// An option value out of its range: a usage error, exit status 2 as for what clap refuses.
#[derive(Debug)]
struct UsageError(String);

impl fmt::Display for UsageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// Fail with a usage error.
macro_rules! usage {
    ($($t:tt)*) => { return Err(UsageError(format!($($t)*)).into()) };
}

/// Print a line to standard output. A reader that went away (`cadapt stats | head -1`) is
/// not a failure: the rest is dropped. Any other failure to print (a full disk) is an error.
macro_rules! say {
    ($($t:tt)*) => { emit(format_args!("{}\n", format_args!($($t)*)))? };
}

fn emit(args: fmt::Arguments) -> Result<()> {
    if verbosity() == 0 {
        return Ok(());
    }
    let mut out = std::io::stdout().lock();
    match out.write_fmt(args).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(e).context("writing to standard output")
        }
        _ => Ok(()),
    }
}

#[derive(Parser)]
#[command(
    name = "cadapt",
    version,
    about = "Anisotropic tetrahedral mesh adaptation on CAD models",
    long_about = "Anisotropic tetrahedral mesh adaptation on CAD models by local mesh \
                  modification (Li, Shephard & Beall 2005).\n\nMetric SPEC is a preset \
                  (`shock:T`, the seed's expanding spherical shock; `plane:T`, the same \
                  front made planar at z = T; `iso:H`, uniform size H; \
                  `wall:HN,HT,W[,HF]`, for `adapt` and `stats --model`: size HN across the model's curved faces, \
                  growing to HT beyond about W from them, HT along them) or a file: Medit .sol or .solb (SolAtVertices type 1 or 3) or Gmsh .msh with a \
                  $NodeData field of 1, 6 or 9 components."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Print nothing on standard output (errors and warnings still go to standard error);
    /// the same as -v 0.
    #[arg(long, global = true)]
    quiet: bool,
    /// How much to print: 0 nothing on standard output, 1 the summaries (default), 2 also
    /// `adapt`'s progress as a plain line per iteration on standard error, with or without
    /// a terminal.
    #[arg(short = 'v', long = "verbose", value_name = "N", global = true)]
    verbosity: Option<u8>,
}

/// The process's verbosity, set once from the command line before any command runs (0:
/// nothing on standard output; 1: summaries; 2: progress lines too). The one process-wide
/// setting of the binary; the library has none.
static VERBOSITY: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(1);

fn verbosity() -> u8 {
    VERBOSITY.load(std::sync::atomic::Ordering::Relaxed)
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
    Adapt(Box<AdaptArgs>),
    /// Build a metric from solution fields: Hessian recovery, Lp error equidistribution for
    /// a target number of tets or an error, size and anisotropy bounds, gradation.
    Metric(MetricArgs),
}

#[derive(Args)]
struct MetricArgs {
    /// The mesh the fields live on (.msh 4.1/2.2, .mesh, .meshb or .vtu).
    #[arg(long)]
    mesh: PathBuf,
    /// A file of vertex fields: .msh ($NodeData), .sol (SolAtVertices) or .vtu (point
    /// data). Repeatable; may be the mesh file. Several fields (and the components of a
    /// vector) give one metric by intersection.
    #[arg(long, value_name = "F", required = true)]
    field: Vec<PathBuf>,
    /// Use only the field of this name (repeatable) [default: every field except one named
    /// `metric`].
    #[arg(long, value_name = "NAME")]
    name: Vec<String>,
    /// Aim at about this many tets in the adapted mesh.
    #[arg(
        long,
        value_name = "N",
        conflicts_with = "error",
        required_unless_present = "error"
    )]
    target_tets: Option<f64>,
    /// Aim at this Lp norm of the linear interpolation error, field units.
    #[arg(long, value_name = "E")]
    error: Option<f64>,
    /// The norm's exponent p >= 1, or `inf` [default 2].
    #[arg(long, value_name = "P", default_value = "2")]
    norm: f64,
    /// Smallest desired size, model units [default: 1e-6 of the mesh's bounding box
    /// diagonal].
    #[arg(long, value_name = "A")]
    hmin: Option<f64>,
    /// Largest desired size, model units [default: the mesh's bounding box diagonal].
    #[arg(long, value_name = "B")]
    hmax: Option<f64>,
    /// Largest ratio of desired sizes at a vertex [default 1000].
    #[arg(long, value_name = "R", default_value = "1000")]
    aniso_max: f64,
    /// Gradation β > 1: a size grows at most by this factor per unit of metric length
    /// (Alauzet's metric-space law) [default 1.5].
    #[arg(
        long,
        value_name = "BETA",
        default_value = "1.5",
        conflicts_with = "no_gradation"
    )]
    gradation: f64,
    /// Do not grade the metric.
    #[arg(long)]
    no_gradation: bool,
    /// Output metric: .sol or .solb (Medit tensors, the mesh's vertex order) or .msh
    /// ($NodeData `metric` keyed by the mesh file's node tags, nothing else).
    #[arg(short = 'o', long = "output")]
    output: PathBuf,
}

#[derive(Args)]
struct AdaptArgs {
    #[command(flatten)]
    input: ModelMesh,
    /// The metric: shock:T, plane:T, iso:H, wall:HN,HT,W[,HF], a .sol/.solb or a .msh with
    /// $NodeData. `wall:HN,HT,W,HF` is aligned to the model's curved (non-planar) faces: at
    /// a point at distance d from the nearest of them, size HF − (HF − HN)·exp(−3d/W) along
    /// that face's normal (HN on the wall, within 5 % of HF at d = W) and HF − (HF −
    /// HT)·exp(−3d/W) across it, model units (HF defaults to HT); re-evaluated at every new
    /// vertex.
    #[arg(long, value_name = "SPEC")]
    metric: String,
    /// Output mesh: .msh (MSH 4.1 with classification, physical groups and parameters),
    /// .mesh or .meshb (Medit ASCII or binary, as MMG3D reads them).
    #[arg(short = 'o', long = "output")]
    output: PathBuf,
    #[command(flatten)]
    format: MeshOutputArgs,
    /// Write the report (input and output statistics, iterations, operation counts, snap
    /// failures, times) as JSON.
    #[arg(long, value_name = "R.json")]
    report: Option<PathBuf>,
    /// Write the adapted mesh as VTU: tets and boundary triangles with their model entity
    /// and physical group, η', metric edge lengths, desired sizes and carried fields.
    #[arg(long, value_name = "V.vtu")]
    vtu: Option<PathBuf>,
    /// How the VTU's arrays are stored: raw (appended binary), zlib (compressed appended
    /// binary) or ascii.
    #[arg(long, value_name = "ENC", default_value = "raw")]
    vtu_format: io::vtu::VtuEncoding,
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
    /// Rounds of the closing stage once L'max ≤ L_up: coarsening of every short edge, then
    /// shape correction of every tet below η' 0.2, over the whole mesh [default 1; 0 skips
    /// it: faster, with fewer well-shaped tets].
    #[arg(long, value_name = "N")]
    final_rounds: Option<usize>,
    /// Optimization after the closing stage (swaps and vertex smoothing of the tets below
    /// --optimize-target and the vertices around them, in metric space): passes at most
    /// [default 2; 0 turns it off].
    #[arg(long, value_name = "N")]
    optimize_passes: Option<usize>,
    /// The η' (mean ratio cubed, eq. 10, in metric space) optimization aims for: tets below
    /// it are improved [default 0.7, in (0, 1]].
    #[arg(long, value_name = "Q")]
    optimize_target: Option<f64>,
    /// Only optimize: swaps and smoothing of the given mesh, no coarsening, refinement or
    /// snapping (its vertices and their number stay; exit 0 whatever its edge lengths).
    #[arg(long)]
    optimize_only: bool,
    /// Split the input's coarse chords first: boundary edges across more than about 25° of a
    /// curved face or edge, split and snapped before the first stage while the cells behind
    /// them are the input's. It can unstick a run whose splits on a small hole are undone
    /// (the new vertex could not be snapped); on other inputs it can cause that.
    #[arg(long)]
    chords_first: bool,
    /// Smallest desired size in any direction, model units: the metric's eigenvalues are
    /// clamped to at most 1/hmin², at the input's vertices and at every new one.
    #[arg(long, value_name = "H")]
    hmin: Option<f64>,
    /// Largest desired size in any direction, model units (eigenvalues at least 1/hmax²).
    #[arg(long, value_name = "H")]
    hmax: Option<f64>,
    /// Grade the metric at the input's vertices so that sizes grow by at most this factor
    /// per unit metric length (> 1, as MMG3D's -hgrad; Alauzet's metric-space gradation,
    /// which only refines); new vertices then interpolate the graded field, as MMG3D
    /// interpolates its .sol [default: no gradation].
    #[arg(long, value_name = "B")]
    hgrad: Option<f64>,
    /// Chordal bound (as MMG3D's -hausd): `D` in model units, `auto` (0.5 % of the local
    /// radius of curvature 1/k, so a hole or bolt of any size keeps its section within
    /// 0.5 %, but never less than 1e-4 × the model's bounding-box diagonal, so that a cone's
    /// tip or a tiny fillet does not ask for sizes without limit), or `none`. Near the model's curved faces the desired size across each
    /// principal direction is at most sqrt(6 D / k) / L_up (k that direction's curvature at
    /// the face's closest point; the normal takes the smaller), growing by 0.3 per unit
    /// distance into the volume, so that boundary triangles stay within about D of their
    /// faces. Faces given to --required are left out.
    #[arg(long, value_name = "D", default_value = "auto")]
    hausd: String,
    /// Model entities whose mesh is kept as it is, comma-separated: `face:N`, `edge:N`,
    /// `region:N` (or `vertex:N`) by the CAD's tags, or the name of a physical group (all
    /// its entities). Their tets, triangles, segments and vertices are not split,
    /// collapsed, swapped or moved, and the loop does not wait for their edges.
    #[arg(long, value_name = "LIST")]
    required: Option<String>,
    /// Worker threads [default: all cores]. The result does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Refuse to start when the metric asks for more tets than this, estimated as the
    /// metric volume ∫√det M dV over the volume of the unit regular tet [default: half of
    /// the machine's memory at 1 KiB per tet].
    #[arg(long, value_name = "N")]
    max_tets: Option<u64>,
    /// Vertex fields to carry onto the adapted mesh (.msh $NodeData, .sol, .vtu point
    /// data; repeatable): linear interpolation in the input tet holding each output vertex,
    /// written as $NodeData in OUT.msh and as point data in the VTU.
    #[arg(long, value_name = "F")]
    field: Vec<PathBuf>,
    /// Write the adapted mesh's edge-length and η' histograms (seed Fig. 32) as SVG: into
    /// this directory if it exists (edge-lengths.svg, quality.svg), else as
    /// PLOTS-edge-lengths.svg and PLOTS-quality.svg.
    #[arg(long, value_name = "PLOTS")]
    plots: Option<PathBuf>,
    /// Seconds between progress lines on standard error when it is not a terminal (a line
    /// is also printed as each new phase is seen, polled every 0.1 s); on a terminal a live
    /// bar is shown instead.
    /// Nothing with --quiet.
    #[arg(long, value_name = "S", default_value_t = 5.0, value_parser = positive_seconds)]
    progress_every: f64,
}

/// The live progress bar of `adapt` on a terminal: elapsed time, how far the loop has
/// brought the longest edge toward L_up, and the status line.
fn progress_bar() -> indicatif::ProgressBar {
    let b = indicatif::ProgressBar::new(1000);
    let style = indicatif::ProgressStyle::with_template(
        "{spinner} {elapsed_precise} [{bar:20}] {wide_msg}",
    )
    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
    .progress_chars("=> ");
    b.set_style(style);
    b.enable_steady_tick(std::time::Duration::from_millis(200));
    b
}

/// A positive, finite number of seconds.
fn positive_seconds(s: &str) -> std::result::Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("`{s}` is not a positive number of seconds")),
    }
}

/// How mesh outputs are written (`-o`), per format.
#[derive(Args)]
struct MeshOutputArgs {
    /// Write MSH 4.1 binary instead of ASCII.
    #[arg(long)]
    binary: bool,
    /// Write vertex parameters into MSH as Gmsh's own parametric node blocks (as Gmsh's
    /// Mesh.SaveParametric does), which Gmsh reads and meshio refuses. By default they go
    /// into a $NodeData named `cadapt:parameters`, which every MSH reader accepts and from
    /// which cadapt takes them back.
    #[arg(long)]
    msh_parametric: bool,
    /// With physical groups, write the MSH elements of every entity (Gmsh's Mesh.SaveAll),
    /// not only those of grouped entities and the tets. meshio then refuses the file when
    /// some entity is in no group.
    #[arg(long)]
    msh_all_elements: bool,
    /// References of a written Medit .mesh/.meshb: `entity` (the model entity's tag, the
    /// classification), `physical` (the cell's physical group, 0 for none: the boundary
    /// condition numbers a solver reads), or `auto`: per cell kind, physical where the
    /// mesh has physical groups of that dimension, else entity.
    #[arg(long, value_name = "KIND", default_value = "auto", value_parser = parse_refs)]
    medit_refs: io::medit::Refs,
}

impl MeshOutputArgs {
    fn options(&self) -> io::WriteOptions {
        io::WriteOptions {
            msh: io::msh::MshOptions {
                encoding: if self.binary {
                    io::msh::Encoding::Binary
                } else {
                    io::msh::Encoding::Ascii
                },
                native_parametric: self.msh_parametric,
                all_elements: self.msh_all_elements,
            },
            medit_refs: self.medit_refs,
        }
    }
}

fn parse_refs(s: &str) -> Result<io::medit::Refs, String> {
    match s {
        "auto" => Ok(io::medit::Refs::Auto),
        "entity" => Ok(io::medit::Refs::Entity),
        "physical" => Ok(io::medit::Refs::Physical),
        _ => Err(format!("`{s}` is not auto, entity or physical")),
    }
}

/// Refuse `-o` of a format that keeps no classification before any work, pointing a VTU to
/// `--vtu` (a usage error).
fn check_output(path: &Path) -> Result<()> {
    if io::extension(path) == "vtu" {
        usage!(
            "-o {}: VTU keeps no classification, so it cannot be the adapted mesh; give -o \
             OUT.msh (or .mesh, .meshb) and add --vtu {} for ParaView",
            path.display(),
            path.display()
        );
    }
    io::check_mesh_output(path)?;
    Ok(())
}

#[derive(Args)]
struct ModelMesh {
    /// The CAD model (.step/.stp, .brep, .igs/.iges).
    #[arg(long)]
    model: PathBuf,
    /// The mesh (.msh 4.1/2.2, .mesh, .meshb or .vtu).
    #[arg(long)]
    mesh: PathBuf,
    /// Distance within which a vertex is on a model entity, model units, one value for
    /// every entity. By default each entity has its own: max(1e-6 × model size, 2 × OCCT's
    /// tolerance of it), for model vertices and edges at most a quarter of the vertex's
    /// shortest mesh edge; `check` then holds vertices to the largest of those, or, on a
    /// mesh it does not reclassify, to max(1e-6 × model size, 10 × the largest CAD
    /// tolerance).
    #[arg(long)]
    tol: Option<f64>,
}

#[derive(Args)]
struct ClassifyArgs {
    #[command(flatten)]
    input: ModelMesh,
    /// Output mesh: .msh (MSH 4.1), .mesh or .meshb (Medit).
    #[arg(short = 'o', long = "output")]
    output: PathBuf,
    #[command(flatten)]
    format: MeshOutputArgs,
    /// Split the mesh along every face embedded in a solid (seed §4.3, the parachute
    /// canopy): each vertex inside the face gets a copy used by the tets on one side, each
    /// interface triangle becomes one triangle per side; the face's rim stays shared. A
    /// field may then be discontinuous across the face (`adapt --field` keeps both sides).
    /// An error when the model has no embedded face.
    #[arg(long)]
    split_embedded: bool,
}

#[derive(Args)]
struct CheckArgs {
    #[command(flatten)]
    input: ModelMesh,
    /// Hold the boundary to this chordal bound (as adapt --hausd: `D` in model units,
    /// `auto` for 0.5 % of the local radius of curvature, at least 1e-4 × the model's
    /// diagonal, or `none`): fail when a boundary
    /// triangle's centroid or edge mid-point is farther from its face, or a region's volume
    /// is off its solid's by more than such chords cut off.
    #[arg(long, value_name = "D", default_value = "none")]
    hausd: String,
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
            usage!("the length band [{lo}, {up}] must satisfy 0 < l_low < l_up");
        }
        Ok((lo, up))
    }
}

#[derive(Args)]
struct StatsArgs {
    /// The mesh (.msh 4.1/2.2, .mesh, .meshb or .vtu).
    #[arg(long)]
    mesh: PathBuf,
    /// The metric: shock:T, iso:H, a .sol/.solb or a .msh with $NodeData. Without it only
    /// the counts, the tets' volumes and the edge lengths in model units are given (and the
    /// CAD distance with --model); --vtu, --plots and --write-sol need it.
    #[arg(long, value_name = "SPEC")]
    metric: Option<String>,
    /// Also write the figures as JSON to this file.
    #[arg(long, value_name = "OUT")]
    json: Option<PathBuf>,
    /// Also write the mesh as VTU with per-tet η' and shortest/longest metric edge and
    /// per-vertex desired sizes, to see in ParaView where the mesh misses the metric.
    #[arg(long, value_name = "V.vtu")]
    vtu: Option<PathBuf>,
    /// How the VTU's arrays are stored: raw (appended binary), zlib or ascii.
    #[arg(long, value_name = "ENC", default_value = "raw")]
    vtu_format: io::vtu::VtuEncoding,
    /// Write the edge-length and η' histograms (seed Fig. 32) as SVG: into this directory
    /// if it exists (edge-lengths.svg, quality.svg), else as PLOTS-edge-lengths.svg and
    /// PLOTS-quality.svg.
    #[arg(long, value_name = "PLOTS")]
    plots: Option<PathBuf>,
    /// Write the metric evaluated at the mesh's vertices as a Medit .sol or binary .solb
    /// (type 3 tensors, in the mesh file's vertex order), for another mesher such as MMG3D.
    #[arg(long, value_name = "OUT.sol")]
    write_sol: Option<PathBuf>,
    /// Also measure how far the mesh's boundary vertices lie from this CAD model's faces
    /// (no classification needed); with it the metric may be `wall:HN,HT,W[,HF]`.
    #[arg(long, value_name = "CAD")]
    model: Option<PathBuf>,
    #[command(flatten)]
    band: Band,
}

/// What `stats --json` writes: the statistics, and with `--model` the boundary's distance
/// to the CAD.
#[derive(serde::Serialize)]
struct StatsJson<'a> {
    #[serde(flatten)]
    stats: &'a cadapt::stats::MeshStats,
    #[serde(skip_serializing_if = "Option::is_none")]
    cad_distance: Option<CadDistanceJson>,
}

/// The boundary's distance to the CAD, model units, and relative to the model's size.
#[derive(serde::Serialize)]
struct CadDistanceJson {
    #[serde(flatten)]
    distance: CadDistance,
    model_size: f64,
    relative_max: f64,
}

/// The two SVG files of `--plots DIR`, staged.
struct PlotOutputs {
    lengths: OutputId,
    quality: OutputId,
}

/// Stage the files of `--plots DIR` (see [`plots`]); the directory must exist.
fn stage_plots(outputs: &mut Outputs, dir: Option<&Path>) -> Result<Option<PlotOutputs>> {
    let Some(target) = dir else { return Ok(None) };
    let (lengths, quality) = plots::plot_paths(target).map_err(|e| anyhow::anyhow!(e))?;
    Ok(Some(PlotOutputs {
        lengths: outputs.add(&lengths)?,
        quality: outputs.add(&quality)?,
    }))
}

/// Write the Fig. 32 histograms of `s` (the seed's figures marked where `metric` is its
/// example 4.1's) to the staged `--plots` files.
fn write_plots(
    outputs: &mut Outputs,
    ids: PlotOutputs,
    s: &cadapt::stats::MeshStats,
    metric: &str,
    title: &str,
) -> Result<()> {
    let seed = plots::seed_figures_for(metric);
    let title = format!("{title} — metric {metric}");
    let svg = plots::length_svg(s, seed.as_ref(), &title);
    outputs.write(ids.lengths, |w| w.write_all(svg.as_bytes()))?;
    let svg = plots::quality_svg(s, seed.as_ref(), &title);
    outputs.write(ids.quality, |w| w.write_all(svg.as_bytes()))?;
    Ok(())
}

/// `stats` without a metric: what a mesh is, in model units.
#[derive(serde::Serialize)]
struct CountsJson {
    vertices: usize,
    tets: usize,
    edges: usize,
    boundary_faces: usize,
    triangles: usize,
    segments: usize,
    inverted_tets: usize,
    min_volume: f64,
    /// Edge lengths in model units.
    edge_length: [f64; 3],
    #[serde(skip_serializing_if = "Option::is_none")]
    cad_distance: Option<CadDistanceJson>,
}

fn stats(a: &StatsArgs) -> Result<ExitCode> {
    if a.metric.is_none() {
        for (given, what) in [
            (a.vtu.is_some(), "--vtu"),
            (a.plots.is_some(), "--plots"),
            (a.write_sol.is_some(), "--write-sol"),
        ] {
            if given {
                usage!("{what} needs --metric (its fields are measured in the metric)");
            }
        }
    }
    let (l_low, l_up) = a.band.resolve()?;
    let mut outputs = Outputs::new();
    let json = stage(&mut outputs, a.json.as_deref())?;
    let vtu = stage(&mut outputs, a.vtu.as_deref())?;
    let sol = stage(&mut outputs, a.write_sol.as_deref())?;
    let plot_files = stage_plots(&mut outputs, a.plots.as_deref())?;
    let mut inputs = vec![a.mesh.as_path()];
    inputs.extend(a.metric.as_deref().map(Path::new));
    inputs.extend(a.model.as_deref());
    outputs.refuse_inputs(&inputs)?;
    let model = a.model.as_deref().map(load_model).transpose()?;
    let file = io::read_mesh(&a.mesh)?;
    // Without a metric, the identity: lengths in model units, and no figure of the metric.
    let unit = cadapt::metric::Isotropic::new(1.0)?;
    let source: Box<dyn cadapt::metric::MetricSource + '_> = match &a.metric {
        Some(spec) => load_metric_with_model(spec, &a.mesh, &file, model.as_deref())?,
        None => Box::new(unit),
    };
    let metrics = source.vertex_metrics(&file.mesh)?;
    check_vertex_metrics(&source.describe(), &file.mesh, &metrics)?;
    let s = mesh_stats(&file.mesh, &metrics, l_low, l_up);
    if a.metric.is_some() {
        say!(
            "mesh   {}\nmetric {}\n",
            a.mesh.display(),
            source.describe()
        );
        say!("{}", s.to_string().trim_end());
    } else {
        say!(
            "mesh   {}\nmetric none given: counts and lengths in model units\n",
            a.mesh.display()
        );
        say!(
            "vertices        {:>12}\ntetrahedra      {:>12}\nedges           {:>12}\n\
             boundary faces  {:>12}\ntriangles       {:>12}\nsegments        {:>12}\n\
             inverted tets   {:>12}\nmin volume      {:>12.4e}\n\
             edge length     min {:.4e}  max {:.4e}  mean {:.4e} (model units)",
            s.vertices,
            s.tets,
            s.edges,
            s.boundary_faces,
            s.triangles,
            s.segments,
            s.inverted_tets,
            s.min_volume,
            s.length.min,
            s.length.max,
            s.length.mean
        );
    }
    let cad = match (&model, &a.model) {
        (Some(model), Some(path)) => {
            let distance = cad_distance(&file.mesh, model.as_ref()).with_context(|| {
                format!("measuring {} against {}", a.mesh.display(), path.display())
            })?;
            let size = model_size(model.as_ref())?;
            say!(
                "\nboundary vertices vs the CAD faces of {}: {} measured, max distance {:.3e} \
                 ({:.3e} × model size {size:.4}), mean {:.3e}",
                path.display(),
                distance.boundary_vertices,
                distance.max,
                distance.max / size,
                distance.mean
            );
            Some(CadDistanceJson {
                relative_max: distance.max / size,
                distance,
                model_size: size,
            })
        }
        _ => None,
    };
    if let Some(id) = json {
        if a.metric.is_some() {
            let out = StatsJson {
                stats: &s,
                cad_distance: cad,
            };
            write_json(&mut outputs, id, &out)?;
        } else {
            let out = CountsJson {
                vertices: s.vertices,
                tets: s.tets,
                edges: s.edges,
                boundary_faces: s.boundary_faces,
                triangles: s.triangles,
                segments: s.segments,
                inverted_tets: s.inverted_tets,
                min_volume: s.min_volume,
                edge_length: [s.length.min, s.length.max, s.length.mean],
                cad_distance: cad,
            };
            write_json(&mut outputs, id, &out)?;
        }
    }
    if let Some(id) = sol {
        let tensors: Vec<[f64; 6]> = file.mesh.verts().map(|v| metrics[v.idx()].0).collect();
        let binary = a.write_sol.as_deref().map(io::extension).as_deref() == Some("solb");
        outputs.write(id, |w| {
            if binary {
                io::meshb::write_sol_to(w, tensors.len(), &[3], tensors.iter().flatten().copied())
            } else {
                io::medit::write_sol_to(w, &tensors)
            }
        })?;
    }
    if let Some(ids) = plot_files {
        write_plots(
            &mut outputs,
            ids,
            &s,
            &source.describe(),
            &a.mesh.display().to_string(),
        )?;
    }
    if let Some(id) = vtu {
        let fields = metric_fields(&file.mesh, &metrics);
        outputs.write(id, |w| {
            io::vtu::write_encoded_to(w, &file.mesh, &fields, &[], a.vtu_format)
        })?;
    }
    outputs.commit()?;
    Ok(ExitCode::SUCCESS)
}

/// Stage an optional output (see [`Outputs::add`]).
fn stage(outputs: &mut Outputs, path: Option<&Path>) -> Result<Option<OutputId>> {
    Ok(match path {
        Some(p) => Some(outputs.add(p)?),
        None => None,
    })
}

/// Write `value` as pretty JSON to staged output `id`.
fn write_json(outputs: &mut Outputs, id: OutputId, value: &impl serde::Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value).context("serializing the report")?;
    outputs.write(id, |w| {
        w.write_all(text.as_bytes())?;
        w.write_all(b"\n")
    })?;
    Ok(())
}

/// Refuse a mesh whose tet complex is broken (inverted, duplicated or overlapping tets...)
/// before classifying it, which would otherwise fail in ways that do not name the fault.
fn validate_cells(path: &Path, mesh: &Mesh) -> Result<()> {
    let violations = mesh.check_cells();
    if let Some(v) = violations.first() {
        let more = match violations.len() {
            1 => String::new(),
            n => format!(" (and {} more)", n - 1),
        };
        anyhow::bail!("{}: invalid mesh: {v}{more}", path.display());
    }
    Ok(())
}

/// Read the model and the mesh, check the mesh's tets and classify it from scratch
/// (`always`) or when it carries no classification.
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
            usage!("--tol {t} must be a positive number");
        }
    }
    let model = load_model(&a.model)?;
    if let Some(t) = a.tol {
        let size = model_size(model.as_ref())?;
        if t > MAX_RELATIVE_TOL * size {
            usage!(
                "--tol {t} is not small against the model {} (size {size:.3e}): at most \
                 {MAX_RELATIVE_TOL:e} of it",
                a.model.display()
            );
        }
    }
    let mut file = io::read_mesh(&a.mesh)?;
    // A classified mesh that is not reclassified goes to the check whole, which lists
    // every violation.
    let report = if always || !file.mesh.is_classified() {
        validate_cells(&a.mesh, &file.mesh)?;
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

fn print_classify_report(r: &ClassifyReport) -> Result<()> {
    let d = r.vertices_by_dim;
    say!(
        "classified: {} vertices on model vertices, {} on edges, {} on faces, {} in regions",
        d[0],
        d[1],
        d[2],
        d[3]
    );
    say!(
        "            {} triangles, {} segments, {} tet components (tolerance {:.2e})",
        r.triangles,
        r.segments,
        r.tet_components,
        r.tolerance
    );
    if let Some(a) = r.agreement {
        let pct = |x: [usize; 2]| 100.0 * x[0] as f64 / x[1].max(1) as f64;
        say!(
            "agreement with the mesh file's tags: vertices {:.2} %, triangles {:.2} %, \
             segments {:.2} %, tets {:.2} %",
            pct(a.vertices),
            pct(a.triangles),
            pct(a.segments),
            pct(a.tets)
        );
    }
    Ok(())
}

/// Print the figures of a model check and its violations (at most 50).
fn print_check_report(r: &ModelCheckReport) -> Result<()> {
    say!(
        "boundary vertices: {}, max distance from their entity {:.3e} (tolerance {:.1e})",
        r.boundary_vertices,
        r.max_vertex_distance,
        r.tolerance
    );
    say!(
        "chord error of boundary triangles: max {:.3e} ({:.3e} of the triangle's longest edge){}",
        r.max_chord_error,
        r.max_chord_error_relative,
        match (&r.chordal_bound, r.max_chord_over_hausd) {
            (Some(b), Some(x)) => format!("; chordal bound {b}, at most {x:.3} of it"),
            _ => String::new(),
        }
    );
    for v in &r.volumes {
        say!(
            "region {}: mesh volume {:.6e}, CAD volume {:.6e}, relative error {:+.3e}",
            v.region,
            v.mesh,
            v.cad,
            v.relative_error
        );
    }
    if r.passes() {
        say!("check passed");
    } else {
        say!("{} violations:", r.violations.len());
        for v in r.violations.iter().take(50) {
            say!("  {v}");
        }
        if r.violations.len() > 50 {
            say!("  ... and {} more", r.violations.len() - 50);
        }
    }
    Ok(())
}

fn classify_cmd(a: &ClassifyArgs) -> Result<ExitCode> {
    check_output(&a.output)?;
    let mut outputs = Outputs::new();
    let out = outputs.add(&a.output)?;
    outputs.refuse_inputs(&[&a.input.mesh, &a.input.model])?;
    let (model, mut file, report) = load_and_classify(&a.input, true)?;
    let Some(report) = report else {
        anyhow::bail!("classification did not run (a cadapt bug)");
    };
    print_classify_report(&report)?;
    if a.split_embedded {
        let r = cadapt::slit::split_embedded(&mut file.mesh, Some(model.as_ref())).with_context(
            || {
                format!(
                    "--split-embedded: {} on {}",
                    a.input.mesh.display(),
                    a.input.model.display()
                )
            },
        )?;
        if r.faces.is_empty() {
            say!(
                "--split-embedded: model face(s) {:?} already split; nothing to do",
                r.already_slit
            );
        } else {
            say!(
                "split along model face(s) {:?}: {} chord(s) split first, {} vertices \
                 duplicated, {} interface triangles -> {} (one per side)",
                r.faces,
                r.chords_split,
                r.copies.len(),
                r.triangles[0],
                r.triangles[1]
            );
        }
    }
    // What classify writes must pass the check `check` would run on it (which sets the
    // topology from the model, as classification already did).
    let r = check_against_model(&mut file.mesh, model.as_ref(), report.tolerance)?;
    if !r.passes() {
        print_check_report(&r)?;
        anyhow::bail!(
            "{}: the classified mesh fails the check ({} violations, listed above; the first: \
             {}); nothing written",
            a.input.mesh.display(),
            r.violations.len(),
            r.violations[0]
        );
    }
    let opts = a.format.options();
    outputs.write(out, |w| {
        io::write_mesh_with(w, &a.output, &file.mesh, &opts, &[])
    })?;
    outputs.commit()?;
    say!("wrote {}", a.output.display());
    Ok(ExitCode::SUCCESS)
}

fn check_cmd(a: &CheckArgs) -> Result<ExitCode> {
    let hausd = ChordalBound::parse(&a.hausd, "--").map_err(UsageError)?;
    let mut outputs = Outputs::new();
    let json = stage(&mut outputs, a.json.as_deref())?;
    outputs.refuse_inputs(&[&a.input.mesh, &a.input.model])?;
    let (model, mut file, mut report) = load_and_classify(&a.input, false)?;
    if let Some(r) = &report {
        say!("the mesh carried no classification; classified it first");
        print_classify_report(r)?;
    } else {
        // The file's tags are checked as they are if they follow the model's numbering; a
        // mesh made from another export of the part has tags of its own, and is checked as
        // classified from scratch, as adapt would use it.
        let mut fresh = file.mesh.clone();
        let opts = ClassifyOptions {
            tolerance: a.input.tol,
        };
        match classify(&mut fresh, model.as_ref(), &opts) {
            Ok(r)
                if r.agreement
                    .is_some_and(|g| g.min_share() < cadapt::classify::TAGS_MATCH_SHARE) =>
            {
                say!(
                    "the mesh file's entity tags do not follow the model's numbering (at most \
                     {:.2} % agree): checking the mesh classified from scratch, as adapt does",
                    100.0 * r.agreement.map_or(0.0, |g| g.min_share())
                );
                print_classify_report(&r)?;
                file.mesh = fresh;
                report = Some(r);
            }
            Ok(_) => {}
            Err(e) => eprintln!(
                "cadapt: warning: {} could not be classified onto {} from scratch ({e}); \
                 checking the file's own tags",
                a.input.mesh.display(),
                a.input.model.display()
            ),
        }
    }
    let tol = match (a.input.tol, &report) {
        (Some(t), _) => t,
        (None, Some(r)) => r.tolerance,
        (None, None) => cadapt::classify::default_tolerance(model.as_ref())?,
    };
    let mut r = check_against_model(&mut file.mesh, model.as_ref(), tol)?;
    r.hold_to_chordal_bound(hausd);
    print_check_report(&r)?;
    if let Some(id) = json {
        write_json(&mut outputs, id, &r)?;
    }
    outputs.commit()?;
    Ok(if r.passes() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn adapt_cmd(a: &AdaptArgs) -> Result<ExitCode> {
    // Its clock is the command's: progress lines count from here.
    let status = cadapt::progress::Status::new();
    let mut opts = Options::new(a.l_up, a.l_low, a.alpha).map_err(|e| UsageError(e.to_string()))?;
    if let Some(n) = a.max_iterations {
        if n == 0 {
            usage!("--max-iterations must be at least 1");
        }
        opts.max_iterations = n;
    }
    if let Some(n) = a.final_rounds {
        opts.final_rounds = n;
    }
    if let Some(n) = a.optimize_passes {
        opts.optimize_passes = n;
    }
    if let Some(q) = a.optimize_target {
        if !(q > 0.0 && q <= 1.0) {
            usage!("--optimize-target {q} must be in (0, 1]");
        }
        opts.optimize_target = q;
    }
    opts.optimize_only = a.optimize_only;
    opts.chords_first = a.chords_first;
    cadapt::metric::check_size_bounds(a.hmin, a.hmax, "--").map_err(UsageError)?;
    let hausd = ChordalBound::parse(&a.hausd, "--").map_err(UsageError)?;
    opts.chordal = hausd;
    if let Some(b) = a.hgrad {
        cadapt::metric::check_gradation(b, "--").map_err(UsageError)?;
    }
    let max_tets = match a.max_tets {
        Some(0) => usage!("--max-tets must be at least 1"),
        Some(n) => n,
        None => default_max_tets(),
    };
    check_output(&a.output)?;
    if !a.field.is_empty() && io::extension(&a.output) != "msh" && a.vtu.is_none() {
        usage!(
            "--field: {} keeps no fields (Medit); write .msh or add --vtu",
            a.output.display()
        );
    }
    let mut outputs = Outputs::new();
    let out = outputs.add(&a.output)?;
    let vtu = stage(&mut outputs, a.vtu.as_deref())?;
    let report_out = stage(&mut outputs, a.report.as_deref())?;
    let plot_files = stage_plots(&mut outputs, a.plots.as_deref())?;
    let mut inputs = vec![
        a.input.mesh.as_path(),
        a.input.model.as_path(),
        Path::new(&a.metric),
    ];
    inputs.extend(a.field.iter().map(|f| f.as_path()));
    outputs.refuse_inputs(&inputs)?;

    let (model, mut file, report) = load_and_classify(&a.input, true)?;
    if let Some(r) = &report {
        print_classify_report(r)?;
    }
    let mut required = Vec::new();
    if let Some(list) = &a.required {
        required = cadapt::required::parse_required(list, model.as_ref(), &file.mesh.physical)
            .map_err(anyhow::Error::msg)?;
        file.mesh.set_required(&required);
        say!(
            "required (kept as they are): {}",
            required
                .iter()
                .map(|e| format!(
                    "{} {}",
                    ["vertex", "edge", "face", "region"][e.dim as usize],
                    e.tag
                ))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let mut carried = Vec::new();
    for f in &a.field {
        carried.extend(io::fields::read_fields(f, &a.input.mesh, &file)?);
    }
    let before = (!carried.is_empty()).then(|| file.mesh.clone());
    let source = load_metric_with_model(&a.metric, &a.input.mesh, &file, Some(model.as_ref()))?;
    // The chordal bound first, so that --hmin and --hmax bound it too (as MMG3D's -hmin
    // overrides its -hausd).
    let (source, curved) =
        cadapt::metric::Chordal::wrap(source, model.as_ref(), hausd, opts.l_up, &required)?;
    let source: Box<dyn cadapt::metric::MetricSource + '_> = if a.hmin.is_some() || a.hmax.is_some()
    {
        Box::new(cadapt::metric::Bounded::new(source, a.hmin, a.hmax)?)
    } else {
        source
    };
    if curved > 0 {
        say!(
            "chordal bound --hausd {}: {}, on the model's {curved} curved faces",
            a.hausd,
            hausd.for_model(model_size(model.as_ref())?).describe()
        );
    }
    for w in source.warnings() {
        eprintln!("cadapt: warning: metric {w}");
    }
    let source: Box<dyn cadapt::metric::MetricSource + '_> = match a.hgrad {
        Some(beta) => {
            let (graded, changed) =
                cadapt::metric::VertexField::graded(source.as_ref(), &file.mesh, beta)?;
            say!(
                "gradation --hgrad {beta}: {changed} of {} vertex metrics made finer",
                file.mesh.n_verts()
            );
            Box::new(graded)
        }
        None => source,
    };
    let mut field = MeshMetric::new(source.as_ref(), &file.mesh)?;
    check_vertex_metrics(&source.describe(), &file.mesh, field.all())?;
    let estimate = estimated_tets(&file.mesh, field.all(), opts.l_low, opts.l_up)
        .max(file.mesh.n_tets() as f64);
    if estimate.is_nan() || estimate > max_tets as f64 {
        anyhow::bail!(
            "metric {}: the adapted mesh would have about {estimate:.2e} tets (its volume in \
             metric space over that of a unit tet), more than --max-tets {max_tets}{}; \
             coarsen the metric or raise --max-tets",
            source.describe(),
            if a.max_tets.is_none() {
                " (the default: half of this machine's memory at 1 KiB per tet)"
            } else {
                ""
            }
        );
    }
    // A live bar on a terminal, else a plain line as each phase begins and every
    // --progress-every seconds; with -v 2 also a line per iteration; nothing with --quiet.
    let lines = verbosity() >= 2;
    let live = verbosity() >= 1;
    let bar = (live && std::io::stderr().is_terminal()).then(progress_bar);
    let r = cadapt::progress::watch(
        &status,
        std::time::Duration::from_millis(100),
        if bar.is_some() {
            std::time::Duration::from_millis(200)
        } else {
            std::time::Duration::from_secs_f64(a.progress_every)
        },
        |snap, _| {
            if let Some(b) = &bar {
                let at = match snap.phase {
                    cadapt::progress::Phase::Starting | cadapt::progress::Phase::First => 0.0,
                    cadapt::progress::Phase::Loop => snap.loop_fraction().unwrap_or(0.0),
                    _ => 1.0,
                };
                b.set_position((1000.0 * at) as u64);
                b.set_message(snap.brief());
            } else if live {
                eprintln!("cadapt: {:.1} s, {}", snap.elapsed, snap.describe());
            }
        },
        || {
            cadapt::adapt::adapt_watched(
                &mut file.mesh,
                model.as_ref(),
                &mut field,
                &opts,
                Some(&status),
                |it| {
                    if lines {
                        let line = format!(
                            "cadapt: iteration {}: L'max {:.3}, split {} edges, {} tets",
                            it.iteration, it.l_max, it.splits, it.tets
                        );
                        match &bar {
                            Some(b) => b.println(line),
                            None => eprintln!("{line}"),
                        }
                    }
                },
            )
        },
    );
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let r = r?;
    say!("stages run: {}", r.stages_run.join(", "));
    if r.chord_splits > 0 {
        say!(
            "coarse chords first: {} boundary edges across more than about 25° of their curved \
             face or edge split and snapped before the first stage ({} new vertices not placed)",
            r.chord_splits,
            r.chord_snap_failures
        );
    }
    let c0 = &r.initial_coarsening;
    say!(
        "initial coarsening: {} tets -> {} ({} collapses, {} swap-collapses, {} relocations; {} refused)",
        r.input.as_ref().map_or(0, |s| s.tets),
        r.tets_after_initial_coarsening,
        c0.collapses,
        c0.swap_collapses,
        c0.relocations,
        c0.vetoes.total()
    );
    let sh = &r.operations.shape;
    say!(
        "shape correction (sliver removal; the counts of the seed's Table 3): {} edge swaps, {} boundary swaps, {} split+relocate, \
         {} double split+collapse, {} split+collapse, {} face swaps, {} relocations, \
         {} short-edge collapses; {} slivers of type I, {} of type II (Table 1: \
         a tet with two opposite edges close, or a vertex close to the opposite face)",
        sh.edge_swaps,
        sh.boundary_swaps,
        sh.split_relocations,
        sh.double_split_collapses,
        sh.split_collapses,
        sh.face_swaps,
        sh.relocations,
        sh.short_edge_collapses,
        sh.type_i,
        sh.type_ii
    );
    let op = &r.optimization;
    if op.passes > 0 {
        say!(
            "optimization: {} swaps, {} vertices smoothed in {} pass{}; tets with η' >= {}: \
             {:.1} % -> {:.1} %",
            op.swaps,
            op.smoothed,
            op.passes,
            if op.passes == 1 { "" } else { "es" },
            opts.optimize_target,
            100.0 * op.above_target_before,
            100.0 * op.above_target_after
        );
    }
    say!(
        "refinement loop, one line per iteration (L'max: the longest edge in metric space, 1 \
         = the asked size; L'ref: edges longer than this were split; snapped/failed: new \
         boundary vertices moved onto the CAD or left off it; collapses: short edges removed)"
    );
    say!(" iter    L'max    L'ref    splits  snapped  failed collapses      tets");
    for it in &r.iterations {
        say!(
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
    say!(
        "final L'max (longest edge in metric space) {:.4} ({}), snap failures {}, {:.2} s (mark {:.2}, coarsen {:.2}, shape {:.2}, refine {:.2}, snap {:.2})",
        r.l_max,
        match r.stop {
            cadapt::adapt::Stop::Converged => format!("<= L_up = {:.4}: converged", opts.l_up),
            cadapt::adapt::Stop::Stalled =>
                "NOT converged: stalled, no marked edge could be split".to_string(),
            cadapt::adapt::Stop::IterationCap => "NOT converged: iteration cap".to_string(),
            cadapt::adapt::Stop::NoProgress => format!(
                "NOT converged: L'max made no new low in {} iterations, the splits remake \
                 edges as long as those they split; a smaller --alpha may converge",
                cadapt::adapt::NO_PROGRESS_ITERATIONS
            ),
            cadapt::adapt::Stop::Stuck => format!(
                "NOT converged: the edges left to split are ones whose splits come to nothing \
                 (the new vertex could not be placed on the CAD, or was removed again), named \
                 below{}",
                if opts.chords_first {
                    ""
                } else {
                    "; where they lie on a small hole of a coarse input, --chords-first may help"
                }
            ),
            cadapt::adapt::Stop::NotRun => "not refined (--optimize-only)".to_string(),
        },
        r.snap_failures,
        r.times.total,
        r.times.mark,
        r.times.coarsen,
        r.times.shape,
        r.times.refine,
        r.times.snap
    );
    if !r.stuck_edges.is_empty() {
        say!(
            "edges still longer than L_up = {:.4} (longest first; all {} in the report's \
             stuck_edges):",
            opts.l_up,
            r.stuck_edges.len()
        );
        for e in r.stuck_edges.iter().take(5) {
            say!(
                "  L' {:.3} on {}{}, from ({:.6}, {:.6}, {:.6}) to ({:.6}, {:.6}, {:.6})",
                e.length,
                e.entity,
                e.left_alone
                    .map_or_else(String::new, |why| format!(" ({why})")),
                e.ends[0][0],
                e.ends[0][1],
                e.ends[0][2],
                e.ends[1][0],
                e.ends[1][1],
                e.ends[1][2]
            );
        }
    }
    if let Some(o) = &r.output {
        say!("\n{o}");
    }
    let carried = match &before {
        Some(before) => {
            let (fields, t) = cadapt::transfer::transfer(before, &carried, &file.mesh);
            say!(
                "fields carried: {} ({} vertices on an input vertex, {} inside an input tet, \
                 {} outside the input mesh, at most {:.3e} away: nearest tet)",
                fields
                    .iter()
                    .map(|f| f.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
                t.on_input_vertex,
                t.inside,
                t.outside,
                t.max_outside_distance
            );
            fields
        }
        None => Vec::new(),
    };
    let in_mesh_file = if io::extension(&a.output) == "msh" {
        &carried[..]
    } else {
        &[]
    };
    let write_opts = a.format.options();
    outputs.write(out, |w| {
        io::write_mesh_with(w, &a.output, &file.mesh, &write_opts, in_mesh_file)
    })?;
    if let Some(id) = vtu {
        let fields = metric_fields(&file.mesh, field.all());
        outputs.write(id, |w| {
            io::vtu::write_encoded_to(w, &file.mesh, &fields, &carried, a.vtu_format)
        })?;
    }
    if let Some(id) = report_out {
        write_json(&mut outputs, id, &r)?;
    }
    if let Some(ids) = plot_files {
        let s = match &r.output {
            Some(s) => s.clone(),
            None => mesh_stats(&file.mesh, field.all(), opts.l_low, opts.l_up),
        };
        let title = format!("{} adapted", a.input.mesh.display());
        write_plots(&mut outputs, ids, &s, &r.metric, &title)?;
    }
    outputs.commit()?;
    say!("wrote {}", a.output.display());
    if r.output_violation_count > 0 {
        eprintln!(
            "cadapt: error: the output mesh fails its check ({} violations), the first:",
            r.output_violation_count
        );
        for v in &r.output_violations {
            eprintln!("  {v}");
        }
    }
    Ok(
        if (r.converged || opts.optimize_only)
            && r.snap_failures == 0
            && r.output_violation_count == 0
        {
            ExitCode::SUCCESS
        } else {
            eprintln!("cadapt: warning: the adaptation did not fully succeed (see above)");
            ExitCode::FAILURE
        },
    )
}

fn metric_cmd(a: &MetricArgs) -> Result<ExitCode> {
    use cadapt::solution::error_metric::{ErrorMetricOptions, Target};
    let ext = io::extension(&a.output);
    if !matches!(ext.as_str(), "sol" | "solb" | "msh") {
        usage!(
            "{}: a metric is written as .sol, .solb or .msh, not `.{ext}`",
            a.output.display()
        );
    }
    if !(a.no_gradation || a.gradation.is_finite() && a.gradation > 1.0) {
        usage!("--gradation {} must be a number above 1", a.gradation);
    }
    let mut outputs = Outputs::new();
    let out = outputs.add(&a.output)?;
    let mut inputs = vec![a.mesh.as_path()];
    inputs.extend(a.field.iter().map(|f| f.as_path()));
    outputs.refuse_inputs(&inputs)?;
    let file = io::read_mesh(&a.mesh)?;
    let mut fields = Vec::new();
    for f in &a.field {
        fields.extend(io::fields::read_fields(f, &a.mesh, &file)?);
    }
    if a.name.is_empty() {
        fields.retain(|f| f.name != "metric");
    } else {
        for n in &a.name {
            if !fields.iter().any(|f| &f.name == n) {
                let known: Vec<&str> = fields.iter().map(|f| f.name.as_str()).collect();
                anyhow::bail!("--name {n}: no such field (found: {})", known.join(", "));
            }
        }
        fields.retain(|f| a.name.contains(&f.name));
    }
    let diag = cadapt::fit::diagonal(&cadapt::fit::mesh_bbox(&file.mesh));
    let o = ErrorMetricOptions {
        norm: a.norm,
        target: match (a.target_tets, a.error) {
            (Some(n), _) => Target::Tets(n),
            (None, Some(e)) => Target::Error(e),
            (None, None) => usage!("give --target-tets N or --error E"),
        },
        h_min: a.hmin.unwrap_or(1e-6 * diag),
        h_max: a.hmax.unwrap_or(diag),
        aniso_max: a.aniso_max,
        l_low: 0.5f64.sqrt(),
        l_up: 2f64.sqrt(),
    };
    o.validate().map_err(|e| UsageError(e.to_string()))?;
    let beta = (!a.no_gradation).then_some(a.gradation);
    let (metrics, r) =
        cadapt::solution::pipeline::metric_from_fields(&file.mesh, &fields, &o, beta)
            .with_context(|| format!("building a metric on {}", a.mesh.display()))?;
    check_vertex_metrics(&a.output.display().to_string(), &file.mesh, &metrics)?;
    say!("fields: {}", r.components.join(", "));
    if !r.linear.is_empty() {
        say!("linear (ask for no size, skipped): {}", r.linear.join(", "));
    }
    if let Some(g) = &r.gradation {
        say!(
            "gradation β {}: {} metrics reduced{}",
            a.gradation,
            g.updates,
            if g.converged {
                ""
            } else {
                " (stopped at its update cap)"
            }
        );
    }
    let (mut h_lo, mut h_hi) = (f64::INFINITY, 0.0f64);
    for v in file.mesh.verts() {
        let s = metrics[v.idx()].eigen().sizes();
        h_lo = h_lo.min(s[2]);
        h_hi = h_hi.max(s[0]);
    }
    say!(
        "estimated tets {:.0}, desired sizes {h_lo:.3e} to {h_hi:.3e}",
        r.estimated_tets
    );
    let field = cadapt::solution::Field {
        name: "metric".into(),
        components: 6,
        values: metrics
            .iter()
            .flat_map(|m| {
                let [m11, m12, m22, m13, m23, m33] = m.0;
                if ext != "msh" {
                    m.0
                } else {
                    [m11, m12, m13, m22, m23, m33]
                }
            })
            .collect(),
    };
    outputs.write(out, |w| {
        if ext == "sol" {
            io::fields::write_sol_fields_to(w, &file.mesh, std::slice::from_ref(&field))
        } else if ext == "solb" {
            io::fields::write_solb_fields_to(w, &file.mesh, std::slice::from_ref(&field))
        } else {
            io::fields::write_node_data_only_to(
                w,
                &file.mesh,
                &file.node_tags,
                std::slice::from_ref(&field),
            )
        }
    })?;
    outputs.commit()?;
    say!("wrote {}", a.output.display());
    Ok(ExitCode::SUCCESS)
}

fn run(cli: &Cli) -> Result<ExitCode> {
    io::install_signal_cleanup().context("installing the signal handlers")?;
    if let Command::Adapt(a) = &cli.command {
        if let Some(n) = a.threads {
            if n == 0 {
                usage!("--threads must be at least 1");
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
        Command::Metric(a) => metric_cmd(a),
    }
}

fn main() -> ExitCode {
    // Freed transient buffers go back to the system, not to idle arenas: a lower peak.
    cadapt::geometry::occt::release_freed_memory_eagerly();
    let cli = Cli::parse();
    let level = match (cli.quiet, cli.verbosity) {
        (true, Some(n)) if n > 0 => {
            eprintln!("cadapt: error: --quiet and -v {n} contradict each other");
            return ExitCode::from(2);
        }
        (true, _) => 0,
        (false, Some(n)) if n > 2 => {
            eprintln!("cadapt: error: -v {n}: the verbosity is 0, 1 or 2");
            return ExitCode::from(2);
        }
        (false, n) => n.unwrap_or(1),
    };
    VERBOSITY.store(level, std::sync::atomic::Ordering::Relaxed);
    // A panic is a bug in cadapt, never the user's fault: report it as such, without the
    // default hook's backtrace noise, and exit non-zero.
    std::panic::set_hook(Box::new(|info| {
        eprintln!("cadapt: internal error: {info}\nplease report this with the input files");
    }));
    match std::panic::catch_unwind(|| run(&cli)) {
        Ok(Ok(code)) => code,
        Ok(Err(e)) => {
            let _ = writeln!(std::io::stderr(), "cadapt: error: {e:#}");
            if e.downcast_ref::<UsageError>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
        Err(_) => ExitCode::FAILURE,
    }
}
