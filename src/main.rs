//! The `cadapt` command line. Parsing, progress and exit codes only; the work is the
//! library's. Exit status: 0 success, 1 a failure or a check that found violations, 2 a usage
//! error (from clap).

use anyhow::{bail, Context, Result};
use cadapt::io::{self, write_atomic};
use cadapt::metric::load_metric;
use cadapt::stats::mesh_stats;
use clap::{Args, Parser, Subcommand};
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
    /// The mesh (.msh 4.1/2.2 or .mesh).
    #[arg(long)]
    mesh: PathBuf,
    /// The metric: shock:T, iso:H, a .sol or a .msh with $NodeData.
    #[arg(long, value_name = "SPEC")]
    metric: String,
    /// Also write the figures as JSON to this file.
    #[arg(long, value_name = "OUT")]
    json: Option<PathBuf>,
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
    if let Some(out) = &a.json {
        write_json(out, &s)?;
    }
    Ok(ExitCode::SUCCESS)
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

fn run() -> Result<ExitCode> {
    let cli = Cli::parse();
    match &cli.command {
        Command::Stats(a) => stats(a),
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
