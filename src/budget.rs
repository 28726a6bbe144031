//! How big an adaptation's output will be, estimated before it runs, so that a metric asking
//! for more tets than the machine can hold is refused with a message instead of growing
//! until memory runs out.
//!
//! A mesh that satisfies a metric has edges of about unit length in metric space, so its
//! number of tets is the domain's volume in metric space, `∫ √det M dV`, over the mean
//! metric volume of one of its tets. That mean is not the regular unit tet's volume: regular
//! tets do not tile space, so an adapted mesh's tets have η' spread over (0, 1] and edges
//! spread over the band, and a tet's metric volume is `V_reg √η' (l_rms)³`. The mean over
//! cadapt's conforming outputs is [`ADAPTED_TET_VOLUME_FRACTION`] of the regular tet's.

use crate::mesh::Mesh;
use crate::metric::Metric;
use rayon::prelude::*;

/// Volume of the regular tet of unit edge, `√2 / 12`.
pub const UNIT_TET_VOLUME: f64 = std::f64::consts::SQRT_2 / 12.0;

/// Mean metric volume of a tet of an adapted mesh over that of the regular tet of unit edge
/// (dimensionless). Measured at 284992b on cadapt's outputs that meet their metric
/// (`L'max <= L_up`, about 86 % of edges in `[0.7, 1.5]`): the cube at `iso:0.08` 0.636
/// (26,044 tets); the cube at a `cadapt metric` L2 metric of `tanh(20 (x+y+z-1.5)) + x²/2` for
/// 20,000 and 80,000 tets 0.607 and 0.610 (32,641 and 129,268 tets); the mean of their √η'
/// is 0.62-0.70. The bifurcation loop's four cycles, not used to set it, made 1.58-1.86
/// times the regular tet's estimate (0.54-0.63). A mesh far from its metric (the seed's
/// shock at 4.1, with a third of its edges short) has smaller tets still (0.27).
pub const ADAPTED_TET_VOLUME_FRACTION: f64 = 0.62;

/// Memory one *estimated* tet costs an adaptation, bytes, for the default limit. Measured
/// at 82b51b1 on the cube adapted to `iso:0.04` (one thread): 144 MB peak RSS for 262,092
/// output tets, 550 B each, where [`estimated_tets`] says 2.1e5: 690 B per estimated tet,
/// rounded up for the adaptations that overshoot their estimate.
pub const BYTES_PER_TET: u64 = 1024;

/// The limit used when the machine's memory cannot be read.
pub const FALLBACK_MAX_TETS: u64 = 10_000_000;

/// Estimated number of tets after adapting `mesh` to `metrics` (indexed by vertex id) with
/// the edge-length band `[l_low, l_up]` (metric space): the metric volume `Σ vol(t) · mean
/// over t's vertices of √det M` over [`ADAPTED_TET_VOLUME_FRACTION`] of the volume of the
/// regular tet of edge `√(l_low l_up)`, the band's centre (1 for the default band
/// `[1/√2, √2]`). Dimensionless; +inf when the metric volume overflows.
pub fn estimated_tets(mesh: &Mesh, metrics: &[Metric], l_low: f64, l_up: f64) -> f64 {
    let tets: Vec<_> = mesh.tets().collect();
    let metric_volume: f64 = tets
        .par_iter()
        .map(|&t| {
            let scale = mesh
                .tet(t)
                .iter()
                .map(|v| metrics[v.idx()].det().max(0.0).sqrt())
                .sum::<f64>()
                / 4.0;
            mesh.tet_volume(t).abs() * scale
        })
        .sum();
    let edge = (l_low * l_up).sqrt();
    metric_volume / (ADAPTED_TET_VOLUME_FRACTION * UNIT_TET_VOLUME * edge * edge * edge)
}

/// The default `--max-tets`: half of the machine's physical memory (`/proc/meminfo`) at
/// [`BYTES_PER_TET`] each, or [`FALLBACK_MAX_TETS`] when it cannot be read.
pub fn default_max_tets() -> u64 {
    physical_memory()
        .map(|bytes| bytes / 2 / BYTES_PER_TET)
        .unwrap_or(FALLBACK_MAX_TETS)
}

/// Physical memory, bytes, from `/proc/meminfo`'s `MemTotal`.
pub fn physical_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures;

    #[test]
    fn the_estimate_scales_with_the_metric_volume() {
        let m = fixtures::kuhn_grid(2);
        let at = |h: f64| {
            let metric = Metric::isotropic(h).unwrap();
            estimated_tets(
                &m,
                &vec![metric; m.vert_capacity()],
                0.5f64.sqrt(),
                2f64.sqrt(),
            )
        };
        // The unit cube at size h has metric volume 1/h³.
        let expected = 1e3 / (ADAPTED_TET_VOLUME_FRACTION * UNIT_TET_VOLUME);
        assert!((at(0.1) - expected).abs() < 1e-6 * at(0.1));
        assert!((at(0.05) / at(0.1) - 8.0).abs() < 1e-9);
        assert!(at(1e-9) > 1e27);
    }

    #[test]
    fn the_default_limit_follows_memory() {
        let mem = physical_memory().expect("/proc/meminfo on Linux");
        assert_eq!(default_max_tets(), mem / 2 / BYTES_PER_TET);
    }
}
