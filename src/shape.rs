//! Shape correction (seed §3.3, Fig. 21), the part that exists today: a dynamic list of the
//! tets whose η' (metric space) is below a threshold, each improved by the best of the edge
//! swaps of its six edges and the relocations of its four vertices. The sliver analysis of
//! Table 1 and the compound operations of Table 2 (split + collapse, split + relocate, double
//! split + collapse, face swap) arrive with the shape-correction issue; this module is where
//! they go.
//!
//! The list holds [`TetHandle`]s, so a tet removed by an earlier operation is skipped and never
//! mistaken for the tet that reuses its slot. Deterministic: the list starts in increasing
//! quality (ties by id) and new poor tets are appended in creation order.

use crate::cavity::{Cavity, QualityRule, Rules, VetoCounts};
use crate::mesh::{Mesh, TetHandle, TET_EDGES};
use crate::metric::MeshMetric;
use crate::ops::{best_edge_swap, relocate_vertex, RelocateGoal};
use cadapt_geometry::GeometricModel;
use serde::Serialize;

/// Limits of one shape-correction run, in metric space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeRules {
    /// Tets with η' below this are corrected.
    pub threshold: f64,
    /// No new edge may be longer than this.
    pub l_cap: f64,
    /// A tet with η' below this counts as flat.
    pub flat: f64,
    /// Only tets created after this reading of [`Mesh::clock`] are listed (0: all).
    pub since: u64,
    /// Only tets whose edges are all at most this long are listed: a poor tet with a longer
    /// edge is one the refinement still has to split (a needle of the metric's anisotropy,
    /// not a sliver, which "is not bounded by any relatively short edge", §3.3.1).
    pub l_sized: f64,
}

/// What a shape-correction run did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ShapeStats {
    /// Tets below the threshold at the start.
    pub listed: usize,
    /// Edge swaps applied.
    pub edge_swaps: usize,
    /// Relocations applied.
    pub relocations: usize,
    /// Listed tets still alive and below the threshold at the end.
    pub left: usize,
    /// Refusals by reason.
    pub vetoes: VetoCounts,
}

impl ShapeStats {
    /// Add every count of `other` (`listed` and `left` included).
    pub fn merge(&mut self, other: &ShapeStats) {
        self.listed += other.listed;
        self.edge_swaps += other.edge_swaps;
        self.relocations += other.relocations;
        self.left += other.left;
        self.vetoes.merge(&other.vetoes);
    }
}

/// Operations per listed tet before the run stops (each strictly raises a local worst η', so
/// the run ends anyway; the cap bounds its cost).
const MAX_OPS_PER_LISTED: usize = 4;

fn longest_edge(mesh: &Mesh, field: &MeshMetric, t: crate::mesh::TetId) -> f64 {
    let tv = mesh.tet(t);
    TET_EDGES
        .iter()
        .map(|[a, b]| field.length(mesh, tv[*a], tv[*b]))
        .fold(0.0, f64::max)
}

/// Improve the tets below `rules.threshold` (Fig. 21). Every applied operation strictly raises
/// the worst η' of the tets it replaces, creates no edge longer than `rules.l_cap` and no tet
/// below `rules.flat`.
pub fn correct_shapes(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    model: &dyn GeometricModel,
    rules: &ShapeRules,
) -> ShapeStats {
    let mut poor: Vec<(f64, TetHandle)> = mesh
        .tets()
        .map(|t| mesh.tet_handle(t))
        .filter(|h| h.birth > rules.since)
        .map(|h| (field.quality(mesh, mesh.tet(h.id)), h))
        .filter(|(q, h)| *q < rules.threshold && longest_edge(mesh, field, h.id) <= rules.l_sized)
        .collect();
    poor.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut list: Vec<TetHandle> = poor.into_iter().map(|(_, h)| h).collect();
    let mut stats = ShapeStats {
        listed: list.len(),
        ..Default::default()
    };
    let cavity_rules = Rules {
        flat: rules.flat,
        max_length: rules.l_cap,
        quality: QualityRule::Improve,
    };
    let budget = list.len() * MAX_OPS_PER_LISTED;
    let mut i = 0;
    while i < list.len() && stats.edge_swaps + stats.relocations < budget {
        let h = list[i];
        i += 1;
        let Some(t) = mesh.resolve_tet(h) else {
            continue;
        };
        let tv = mesh.tet(t);
        if field.quality(mesh, tv) >= rules.threshold {
            continue;
        }
        // The best of every candidate, by the worst η' it leaves.
        let mut best: Option<(f64, Cavity, bool)> = None;
        let consider =
            |c: Cavity, swap: bool, best: &mut Option<(f64, Cavity, bool)>, st: &mut ShapeStats| {
                match c.assess(mesh, field, &cavity_rules) {
                    Ok(e) if best.as_ref().is_none_or(|(w, _, _)| e.worst_quality > *w) => {
                        *best = Some((e.worst_quality, c, swap));
                    }
                    Ok(_) => {}
                    Err(v) => st.vetoes.add(v),
                }
            };
        for [a, b] in TET_EDGES {
            match best_edge_swap(mesh, field, tv[a], tv[b]) {
                Ok(s) => consider(s.cavity, true, &mut best, &mut stats),
                Err(v) => stats.vetoes.add(v),
            }
        }
        // Relocation costs a hundred star evaluations (and CAD projections on the boundary):
        // it is tried only where no swap helps.
        if best.is_none() {
            for v in tv {
                match relocate_vertex(mesh, field, model, v, RelocateGoal::WorstQuality) {
                    Ok(c) => consider(c, false, &mut best, &mut stats),
                    Err(veto) => stats.vetoes.add(veto),
                }
            }
        }
        let Some((_, c, swap)) = best else {
            continue;
        };
        let applied = c.apply(mesh, field);
        if swap {
            stats.edge_swaps += 1;
        } else {
            stats.relocations += 1;
        }
        for nt in applied.tets {
            if field.quality(mesh, mesh.tet(nt)) < rules.threshold
                && longest_edge(mesh, field, nt) <= rules.l_sized
            {
                list.push(mesh.tet_handle(nt));
            }
        }
    }
    stats.left = list
        .iter()
        .filter_map(|h| mesh.resolve_tet(*h))
        .filter(|t| field.quality(mesh, mesh.tet(*t)) < rules.threshold)
        .count();
    stats
}
