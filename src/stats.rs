//! Mesh statistics in metric space: edge lengths by eq. 6 and η' by eq. 10, with the
//! histograms of the seed's Fig. 32. What `cadapt stats` prints and the adaptation report
//! holds for its input and output.

pub mod cad_distance;
pub mod plots;

use crate::mesh::{Mesh, TetId, VertId};
use crate::metric::{edge_length, Metric};
use crate::quality::{aspect_ratios, tet_quality};
use rayon::prelude::*;
use serde::Serialize;
use std::fmt;

/// Bin edges of the edge-length histogram (metric space, dimensionless); the last bin is
/// open to infinity.
pub const LENGTH_BINS: [f64; 8] = [0.0, 0.25, 0.5, 0.707, 1.0, 1.414, 2.0, 3.0];

/// A histogram: `counts[i]` values in `[edges[i], edges[i+1])`, the last bin closed at 1 for
/// quality and open to infinity for length.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Histogram {
    /// Lower bin edges.
    pub edges: Vec<f64>,
    /// Counts per bin.
    pub counts: Vec<usize>,
}

impl Histogram {
    fn new(edges: Vec<f64>) -> Self {
        let n = edges.len();
        Histogram {
            edges,
            counts: vec![0; n],
        }
    }
    fn add(&mut self, x: f64) {
        let i = self.edges.partition_point(|e| *e <= x).saturating_sub(1);
        self.counts[i] += 1;
    }
    fn merge(mut self, o: Histogram) -> Self {
        for (a, b) in self.counts.iter_mut().zip(o.counts) {
            *a += b;
        }
        self
    }
}

/// The η' histogram (ten bins of width 0.1 on [0, 1], as [`QualityStats::histogram`]) of
/// `qualities`; inverted tets (η' ≤ 0) fall in the first bin.
pub fn quality_histogram(qualities: impl IntoIterator<Item = f64>) -> Histogram {
    let mut h = Histogram::new((0..10).map(|i| i as f64 / 10.0).collect());
    for q in qualities {
        h.add(q.clamp(0.0, 1.0));
    }
    h
}

/// Edge-length figures in metric space (eq. 6), dimensionless.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LengthStats {
    /// Shortest edge.
    pub min: f64,
    /// Longest edge (`L'_max`).
    pub max: f64,
    /// Mean edge length.
    pub mean: f64,
    /// Fraction of edges with length in `[l_low, l_up]`.
    pub in_band: f64,
    /// Fraction of edges with length in `[0.7, 1.5]` (the seed's Fig. 32 figure).
    pub in_07_15: f64,
    /// Histogram over [`LENGTH_BINS`].
    pub histogram: Histogram,
}

/// Quality figures: η' (eq. 10) over tets that are not inverted.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct QualityStats {
    /// Worst η'.
    pub min: f64,
    /// Mean η'.
    pub mean: f64,
    /// Fraction of tets with η' > 0.1.
    pub above_01: f64,
    /// Fraction of tets with η' > 0.2.
    pub above_02: f64,
    /// Ten bins of width 0.1 on [0, 1].
    pub histogram: Histogram,
}

/// All statistics of a mesh under a metric.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MeshStats {
    /// Live vertices.
    pub vertices: usize,
    /// Live tets.
    pub tets: usize,
    /// Distinct edges of the tets.
    pub edges: usize,
    /// Faces on the boundary of the tet complex (used by one tet).
    pub boundary_faces: usize,
    /// Stored boundary and interface triangles.
    pub triangles: usize,
    /// Stored model-edge segments.
    pub segments: usize,
    /// Tets with negative signed volume.
    pub inverted_tets: usize,
    /// Tets with zero volume or η' below 1e-12 under the identity metric.
    pub flat_tets: usize,
    /// Smallest signed tet volume, model units³.
    pub min_volume: f64,
    /// Lower end of the length band, metric space.
    pub l_low: f64,
    /// Upper end of the length band, metric space.
    pub l_up: f64,
    /// Edge lengths in metric space.
    pub length: LengthStats,
    /// η' in metric space.
    pub quality: QualityStats,
}

/// Metric length of every edge of `mesh` (as [`Mesh::edges`] lists them), in parallel.
pub fn edge_lengths(mesh: &Mesh, edges: &[[VertId; 2]], metrics: &[Metric]) -> Vec<f64> {
    edges
        .par_iter()
        .map(|[a, b]| {
            edge_length(
                mesh.coord(*a),
                mesh.coord(*b),
                &metrics[a.idx()],
                &metrics[b.idx()],
            )
        })
        .collect()
}

/// η' of every tet slot (0 for dead slots), indexed by tet id, in parallel.
pub fn tet_qualities(mesh: &Mesh, metrics: &[Metric]) -> Vec<f64> {
    let aspect = aspect_ratios(metrics);
    (0..mesh.tet_capacity())
        .into_par_iter()
        .map(|i| {
            let t = TetId::from_idx(i);
            if mesh.is_tet_alive(t) {
                tet_quality(mesh, t, metrics, &aspect)
            } else {
                0.0
            }
        })
        .collect()
}

fn frac(n: usize, d: usize) -> f64 {
    if d == 0 {
        0.0
    } else {
        n as f64 / d as f64
    }
}

/// Compute the statistics of `mesh` under per-vertex `metrics` (indexed by vertex id) with
/// the length band `[l_low, l_up]`. Cost: O(T) in parallel; each edge is measured from its
/// lower end ([`Mesh::upper_neighbours`]) as it is found, and no edge or face list is built
/// (the boundary faces are counted from the tets' stars), so the transient memory is one η'
/// per tet. A 3M-tet mesh's edge keys and face list took about 130 bytes a tet, the peak of
/// a run when it ended; the edge list with its lengths (through [`Mesh::edges`]) measured
/// 1,177,544 KB at the peak of that run against 1,062,676-1,079,236 KB this way.
pub fn mesh_stats(mesh: &Mesh, metrics: &[Metric], l_low: f64, l_up: f64) -> MeshStats {
    // (min, max, sum, in band, in [0.7, 1.5], histogram, edges)
    let empty_lengths = || {
        (
            f64::INFINITY,
            0.0f64,
            0.0,
            0usize,
            0usize,
            Histogram::new(LENGTH_BINS.to_vec()),
            0usize,
        )
    };
    let (lmin, lmax, lsum, band, b0715, lhist, ne) = (0..mesh.vert_capacity())
        .into_par_iter()
        .map(VertId::from_idx)
        .filter(|v| mesh.is_vert_alive(*v))
        .fold(empty_lengths, |mut a, v| {
            let upper = mesh.upper_neighbours(v);
            for &w in &upper {
                let l = edge_length(
                    mesh.coord(v),
                    mesh.coord(w),
                    &metrics[v.idx()],
                    &metrics[w.idx()],
                );
                a.0 = a.0.min(l);
                a.1 = a.1.max(l);
                a.2 += l;
                a.3 += (l >= l_low && l <= l_up) as usize;
                a.4 += (0.7..=1.5).contains(&l) as usize;
                a.5.add(l);
            }
            a.6 += upper.len();
            a
        })
        .reduce(empty_lengths, |a, b| {
            (
                a.0.min(b.0),
                a.1.max(b.1),
                a.2 + b.2,
                a.3 + b.3,
                a.4 + b.4,
                a.5.merge(b.5),
                a.6 + b.6,
            )
        });

    let qual = tet_qualities(mesh, metrics);
    let qbins: Vec<f64> = (0..10).map(|i| i as f64 / 10.0).collect();
    let flat_limit = 1e-12;
    #[derive(Clone)]
    struct Acc {
        inverted: usize,
        flat: usize,
        min_vol: f64,
        qmin: f64,
        qsum: f64,
        n: usize,
        a01: usize,
        a02: usize,
        hist: Histogram,
    }
    let empty = Acc {
        inverted: 0,
        flat: 0,
        min_vol: f64::INFINITY,
        qmin: f64::INFINITY,
        qsum: 0.0,
        n: 0,
        a01: 0,
        a02: 0,
        hist: Histogram::new(qbins),
    };
    let acc = (0..mesh.tet_capacity())
        .into_par_iter()
        .filter(|&i| mesh.is_tet_alive(TetId::from_idx(i)))
        .fold(
            || empty.clone(),
            |mut a, i| {
                let t = TetId::from_idx(i);
                let vol = mesh.tet_volume(t);
                a.min_vol = a.min_vol.min(vol);
                let phys = crate::quality::mean_ratio_cubed(mesh.tet_points(t), &Metric::IDENTITY);
                if vol < 0.0 {
                    a.inverted += 1;
                    return a;
                }
                if vol == 0.0 || phys < flat_limit {
                    a.flat += 1;
                }
                let q = qual[i].max(0.0);
                a.qmin = a.qmin.min(q);
                a.qsum += q;
                a.n += 1;
                a.a01 += (q > 0.1) as usize;
                a.a02 += (q > 0.2) as usize;
                a.hist.add(q.min(1.0));
                a
            },
        )
        .reduce(
            || empty.clone(),
            |a, b| Acc {
                inverted: a.inverted + b.inverted,
                flat: a.flat + b.flat,
                min_vol: a.min_vol.min(b.min_vol),
                qmin: a.qmin.min(b.qmin),
                qsum: a.qsum + b.qsum,
                n: a.n + b.n,
                a01: a.a01 + b.a01,
                a02: a.a02 + b.a02,
                hist: a.hist.merge(b.hist),
            },
        );
    let boundary_faces = mesh.boundary_face_count();
    MeshStats {
        vertices: mesh.n_verts(),
        tets: mesh.n_tets(),
        edges: ne,
        boundary_faces,
        triangles: mesh.n_tris(),
        segments: mesh.n_segs(),
        inverted_tets: acc.inverted,
        flat_tets: acc.flat,
        min_volume: if mesh.n_tets() > 0 { acc.min_vol } else { 0.0 },
        l_low,
        l_up,
        length: LengthStats {
            min: if ne > 0 { lmin } else { 0.0 },
            max: lmax,
            mean: if ne > 0 { lsum / ne as f64 } else { 0.0 },
            in_band: frac(band, ne),
            in_07_15: frac(b0715, ne),
            histogram: lhist,
        },
        quality: QualityStats {
            min: if acc.n > 0 { acc.qmin } else { 0.0 },
            mean: if acc.n > 0 {
                acc.qsum / acc.n as f64
            } else {
                0.0
            },
            above_01: frac(acc.a01, acc.n),
            above_02: frac(acc.a02, acc.n),
            histogram: acc.hist,
        },
    }
}

fn bar(count: usize, total: usize) -> String {
    let w = if total == 0 {
        0
    } else {
        (40.0 * count as f64 / total as f64).round() as usize
    };
    "#".repeat(w)
}

impl fmt::Display for MeshStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "vertices        {:>12}", self.vertices)?;
        writeln!(f, "tetrahedra      {:>12}", self.tets)?;
        writeln!(f, "edges           {:>12}", self.edges)?;
        writeln!(f, "boundary faces  {:>12}", self.boundary_faces)?;
        writeln!(f, "triangles       {:>12}", self.triangles)?;
        writeln!(f, "segments        {:>12}", self.segments)?;
        writeln!(f, "inverted tets   {:>12}", self.inverted_tets)?;
        writeln!(f, "flat tets       {:>12}", self.flat_tets)?;
        writeln!(f, "min volume      {:>12.4e}", self.min_volume)?;
        let l = &self.length;
        writeln!(
            f,
            "\nedge length in metric space (eq. 6; 1 = the size the metric asks, the band \
             [L_low, L_up] is the goal)"
        )?;
        writeln!(
            f,
            "  min {:.4}  max {:.4}  mean {:.4}",
            l.min, l.max, l.mean
        )?;
        writeln!(
            f,
            "  in [{:.3}, {:.3}]: {:6.2} %   in [0.7, 1.5]: {:6.2} %",
            self.l_low,
            self.l_up,
            100.0 * l.in_band,
            100.0 * l.in_07_15
        )?;
        let n = self.edges;
        for (i, c) in l.histogram.counts.iter().enumerate() {
            let hi = l
                .histogram
                .edges
                .get(i + 1)
                .map(|x| format!("{x:<5}"))
                .unwrap_or_else(|| "inf  ".into());
            writeln!(
                f,
                "  [{:<5}, {hi}) {c:>10} {:6.2} % {}",
                l.histogram.edges[i],
                100.0 * frac(*c, n),
                bar(*c, n)
            )?;
        }
        let q = &self.quality;
        writeln!(
            f,
            "\nelement shape: mean ratio cubed in metric space (η', eq. 10; 1 = a regular tet \
             of the asked size, near 0 = flat, a sliver)"
        )?;
        writeln!(
            f,
            "  min {:.4e}  mean {:.4}  > 0.1: {:6.2} %  > 0.2: {:6.2} %",
            q.min,
            q.mean,
            100.0 * q.above_01,
            100.0 * q.above_02
        )?;
        let nt = self.tets - self.inverted_tets;
        for (i, c) in q.histogram.counts.iter().enumerate() {
            writeln!(
                f,
                "  [{:.1}, {:.1}{} {c:>10} {:6.2} % {}",
                i as f64 / 10.0,
                (i + 1) as f64 / 10.0,
                if i == 9 { "]" } else { ")" },
                100.0 * frac(*c, nt),
                bar(*c, nt)
            )?;
        }
        Ok(())
    }
}

/// Per-tet and per-vertex fields that show where a mesh misses its metric, for VTU output:
/// per tet `eta` (η', eq. 10), `len_min` and `len_max` (its shortest and longest edge in
/// metric space); per vertex `h_min` and `h_max` (the metric's smallest and largest desired
/// size, model units).
pub fn metric_fields(mesh: &Mesh, metrics: &[Metric]) -> crate::io::vtu::Fields {
    let eta = tet_qualities(mesh, metrics);
    let lens: Vec<(f64, f64)> = (0..mesh.tet_capacity())
        .into_par_iter()
        .map(|i| {
            let t = TetId::from_idx(i);
            if !mesh.is_tet_alive(t) {
                return (0.0, 0.0);
            }
            let tv = mesh.tet(t);
            crate::mesh::TET_EDGES
                .iter()
                .map(|[a, b]| {
                    let (x, y) = (tv[*a], tv[*b]);
                    edge_length(
                        mesh.coord(x),
                        mesh.coord(y),
                        &metrics[x.idx()],
                        &metrics[y.idx()],
                    )
                })
                .fold((f64::INFINITY, 0.0f64), |(lo, hi), l| {
                    (lo.min(l), hi.max(l))
                })
        })
        .collect();
    let sizes: Vec<[f64; 3]> = metrics.par_iter().map(|m| m.eigen().sizes()).collect();
    crate::io::vtu::Fields {
        cell: vec![
            ("eta".into(), eta),
            ("len_min".into(), lens.iter().map(|l| l.0).collect()),
            ("len_max".into(), lens.iter().map(|l| l.1).collect()),
        ],
        point: vec![
            ("h_min".into(), sizes.iter().map(|s| s[2]).collect()),
            ("h_max".into(), sizes.iter().map(|s| s[0]).collect()),
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures;

    #[test]
    fn histogram_bins_are_half_open() {
        let mut h = Histogram::new(LENGTH_BINS.to_vec());
        for x in [0.0, 0.25, 0.7, 1.0, 2.99, 3.0, 100.0] {
            h.add(x);
        }
        assert_eq!(h.counts, vec![1, 1, 1, 0, 1, 0, 1, 2]);
    }

    #[test]
    fn kuhn_grid_stats_match_closed_form() {
        // Grid spacing s = 1/n, metric iso:H with H = 0.9 s: axis edges 1/0.9, face
        // diagonals √2/0.9, body diagonals √3/0.9 in metric space; all tets η' = 0.432.
        let n = 4;
        let m = fixtures::kuhn_grid(n);
        let h = 0.9 / n as f64;
        let metrics = vec![Metric::isotropic(h).unwrap(); m.vert_capacity()];
        let s = mesh_stats(&m, &metrics, 1.0 / 2f64.sqrt(), 2f64.sqrt());
        let (axis, face, body) = (3 * n * (n + 1) * (n + 1), 3 * n * n * (n + 1), n * n * n);
        let e = axis + face + body;
        assert_eq!(s.edges, e);
        assert!((s.length.min - 1.0 / 0.9).abs() < 1e-12);
        assert!((s.length.max - 3f64.sqrt() / 0.9).abs() < 1e-12);
        // Only axis edges (1.111) are inside [0.707, 1.414]; 1.571 and 1.925 are not.
        assert!((s.length.in_band - axis as f64 / e as f64).abs() < 1e-15);
        // [0.7, 1.5] also holds only the axis edges.
        assert!((s.length.in_07_15 - axis as f64 / e as f64).abs() < 1e-15);
        let mean = (axis as f64 + face as f64 * 2f64.sqrt() + body as f64 * 3f64.sqrt())
            / (0.9 * e as f64);
        assert!((s.length.mean - mean).abs() < 1e-12);
        assert_eq!(s.length.histogram.counts[4], axis);
        assert_eq!(s.length.histogram.counts[5], face + body);
        assert!((s.quality.min - 0.432).abs() < 1e-12 && (s.quality.mean - 0.432).abs() < 1e-12);
        assert_eq!(s.quality.histogram.counts[4], 6 * n * n * n);
        assert_eq!(s.boundary_faces, 12 * n * n);
        assert_eq!(s.inverted_tets, 0);
        assert!((s.min_volume - 1.0 / (6.0 * (n * n * n) as f64)).abs() < 1e-15);
    }
}
