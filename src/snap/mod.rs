//! Placing new boundary vertices on the model (seed §3.4, Fig. 11) and repairing what that
//! breaks.
//!
//! A vertex created on a model edge or face sits on its parent mesh edge until the pass is
//! over; then it moves to the closest point of its entity, seeded by its parameters (so on a
//! periodic face it stays on its branch of the seam). A move that would invert or flatten an
//! adjacent tet, or make more tets overlap around it (a boundary vertex's star is open, so
//! positive tets alone allow that), is not made; instead, in rounds: smooth the interior vertices around it
//! (each to the centroid of its neighbours, kept only if it does not lower their worst
//! quality) and retry; then repair the tets in the way by mesh modification ([`repair`]:
//! relocation, edge and face swap, collapse, split, then on the model's faces boundary swap,
//! cap removal and collapse, last the same swaps and collapses made jointly with the move;
//! each a judged cavity) until the move can be made; otherwise move part of the way (1/2,
//! 1/4, 1/8) and retry next round, after neighbours have changed. A vertex still off the model after the last round is removed by
//! a collapse onto a neighbour on its entity where that is valid; those left after that are
//! reported as failures (an error path: the target is none).

pub mod repair;

use crate::cavity::Cavity;
use crate::mesh::{GeomEntity, Mesh, Params, VertId};
use crate::metric::MeshMetric;
use cadapt_geometry::{GeomError, GeometricModel};
use glam::DVec3;
use repair::{RepairCounts, Step, Target};
use serde::Serialize;

/// Limits of [`snap_vertices`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SnapOptions {
    /// Repair rounds before a vertex counts as failed.
    pub rounds: usize,
    /// A tet whose η' (metric space) would fall below this counts as flattened.
    pub min_quality: f64,
    /// Repair steps ([`repair::repair_step`]) per vertex and round.
    pub repair_steps: usize,
}

impl Default for SnapOptions {
    fn default() -> Self {
        SnapOptions {
            rounds: 8,
            min_quality: 1e-10,
            repair_steps: 24,
        }
    }
}

/// What [`snap_vertices`] did.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct SnapStats {
    /// Boundary vertices given.
    pub attempted: usize,
    /// Vertices now on their model entity.
    pub snapped: usize,
    /// Part-way moves made on the way.
    pub partial_moves: usize,
    /// Interior vertices moved to make room.
    pub smoothed: usize,
    /// Modifications made by the repair, by kind.
    pub repairs: RepairCounts,
    /// Vertices left off their entity (the target is 0).
    pub failed: usize,
    /// Longest snapping move, model units.
    pub max_move: f64,
}

impl SnapStats {
    /// Add `o`'s counts (the longest move is the larger of the two).
    pub fn merge(&mut self, o: &SnapStats) {
        self.attempted += o.attempted;
        self.snapped += o.snapped;
        self.partial_moves += o.partial_moves;
        self.smoothed += o.smoothed;
        self.repairs.merge(&o.repairs);
        self.failed += o.failed;
        self.max_move = self.max_move.max(o.max_move);
    }
}

/// Whether moving `v` to `x` keeps every tet around it positive with η' at least
/// `min_quality`; returns the worst η' it would leave (None if invalid).
fn worst_if_moved(
    mesh: &Mesh,
    field: &MeshMetric,
    v: VertId,
    x: DVec3,
    min_quality: f64,
) -> Option<f64> {
    let m = field.for_new_vertex(x, &[(v, 1.0)]);
    let m_aspect = m.aspect_ratio();
    let mut worst = f64::INFINITY;
    for t in mesh.vert_tets(v) {
        let tv = mesh.tet(*t);
        let p = tv.map(|w| if w == v { x } else { mesh.coord(w) });
        if crate::mesh::signed_volume(p) <= 0.0 {
            return None;
        }
        let ms = tv.map(|w| if w == v { m } else { *field.at(w) });
        let asp = tv.map(|w| if w == v { m_aspect } else { field.aspect(w) });
        let q = MeshMetric::quality_of(p, [&ms[0], &ms[1], &ms[2], &ms[3]], asp);
        if q < min_quality {
            return None;
        }
        worst = worst.min(q);
    }
    Some(worst)
}

/// Move `v` to `x` (with parameters `params` on its entity) through the cavity, the one place
/// where positions and metrics change.
fn move_vertex(mesh: &mut Mesh, field: &mut MeshMetric, v: VertId, x: DVec3, params: Params) {
    Cavity::move_vertex(mesh, v, x, params).apply(mesh, field);
}

/// Move the boundary vertex `v` to `x` (with `params`) unless the mesh then has more
/// overlapping tets around it than before ([`repair::overlaps_of`]: the pairs of a tet and
/// a vertex strictly inside it that involve `v`, over its 2-ring); whether it moved.
///
/// Positive tets do not keep a boundary vertex's star from overlapping its neighbours: the
/// star is open, so a vertex moved onto a curved face can pass over a tet next to its star
/// (seen on Kurbelwelle's cones under `--hausd auto`, where a repaired snap left a vertex
/// strictly inside another tet). As in the repair's relocation
/// ([`repair::apply_unless_folding`]).
fn move_unless_folding(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    v: VertId,
    x: DVec3,
    params: Params,
) -> bool {
    let c = Cavity::move_vertex(mesh, v, x, params);
    repair::apply_unless_folding(
        mesh,
        field,
        c,
        |m| Cavity::move_vertex(m, v, x, params),
        |m| repair::overlaps_of(m, v),
    )
}

fn worst_around(mesh: &Mesh, field: &MeshMetric, v: VertId) -> f64 {
    mesh.vert_tets(v)
        .iter()
        .map(|t| field.tet_quality(mesh, *t))
        .fold(f64::INFINITY, f64::min)
}

/// Move interior vertices around `v` to the centroid of their edge neighbours where that
/// does not lower their worst quality. Returns how many moved.
fn smooth_interior_neighbours(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    v: VertId,
    min_quality: f64,
) -> usize {
    let mut around = mesh.vert_neighbours(v);
    around.retain(|w| mesh.vert_class(*w).is_some_and(|e| e.dim == 3));
    let mut moved = 0;
    for w in around {
        let nbrs = mesh.vert_neighbours(w);
        let c = nbrs.iter().fold(DVec3::ZERO, |a, u| a + mesh.coord(*u)) / nbrs.len() as f64;
        let before = worst_around(mesh, field, w);
        if let Some(after) = worst_if_moved(mesh, field, w, c, min_quality) {
            if after > before {
                move_vertex(mesh, field, w, c, mesh.vert_params(w));
                moved += 1;
            }
        }
    }
    moved
}

/// The parameter half-way between `v`'s two neighbours along its model edge `e` (by its
/// segments), as a seed for the projection; None unless there are exactly two.
fn edge_midpoint_hint(
    mesh: &Mesh,
    model: &dyn GeometricModel,
    v: VertId,
    e: GeomEntity,
) -> Result<Option<Params>, GeomError> {
    let ends: Vec<VertId> = mesh
        .vert_segs(v)
        .iter()
        .filter(|s| mesh.seg_edge(**s) == e.tag)
        .flat_map(|s| mesh.seg(*s))
        .filter(|u| *u != v)
        .collect();
    let [a, b] = ends[..] else {
        return Ok(None);
    };
    let param = |u: VertId| -> Result<f64, GeomError> {
        let p = mesh.vert_params(u);
        if mesh.vert_class(u) == Some(e) && p[0].is_finite() {
            Ok(p[0])
        } else {
            Ok(model.closest_point(e, mesh.coord(u), None)?.1[0])
        }
    };
    let (ta, mut tb) = (param(a)?, param(b)?);
    if let Some(period) = model.period(e)?[0] {
        tb -= period * ((tb - ta) / period).round();
    }
    Ok(Some([0.5 * (ta + tb), 0.0]))
}

/// The point of `v`'s entity `e` it goes to, with its parameters: the closest point, seeded
/// by `v`'s parameters. On a model edge the projection is also seeded half-way (in
/// parameter) between `v`'s neighbours along the edge, and that answer is kept unless the
/// first is closer: the mid-point of a chord across a half circle is equidistant from the
/// whole arc, where an unseeded search may return an end of the arc, on a neighbour.
fn target_of(
    mesh: &Mesh,
    model: &dyn GeometricModel,
    v: VertId,
    e: GeomEntity,
) -> Result<(DVec3, Params), GeomError> {
    let x = mesh.coord(v);
    let p0 = mesh.vert_params(v);
    let hint = p0[0].is_finite().then_some(p0);
    let first = model.closest_point(e, x, hint)?;
    if e.dim != 1 {
        return Ok(first);
    }
    let Some(mid) = edge_midpoint_hint(mesh, model, v, e)? else {
        return Ok(first);
    };
    let seeded = model.closest_point(e, x, Some(mid))?;
    let (d0, d1) = (first.0.distance(x), seeded.0.distance(x));
    Ok(if d1 <= d0 * (1.0 + 1e-9) + 1e-300 {
        seeded
    } else {
        first
    })
}

/// Repair the blocking tets of `v`'s move to `target` ([`repair::repair_step`], at most
/// `opts.repair_steps` times) and make the move. Returns whether `v` is now at `target`.
#[allow(clippy::too_many_arguments)]
fn repair_and_move(
    mesh: &mut Mesh,
    model: &dyn GeometricModel,
    field: &mut MeshMetric,
    v: VertId,
    target: DVec3,
    params: Params,
    opts: &SnapOptions,
    counts: &mut RepairCounts,
) -> bool {
    let tgt = Target::new(field, v, target, params);
    for _ in 0..opts.repair_steps {
        match repair::repair_step(mesh, field, model, &tgt, opts.min_quality, counts) {
            Step::Snapped => return true,
            Step::Stuck => return false,
            Step::Improved => {
                if repair::deficit(mesh, field, &tgt, &[], opts.min_quality).is_zero()
                    && worst_if_moved(mesh, field, v, target, opts.min_quality).is_some()
                    && move_unless_folding(mesh, field, v, target, params)
                {
                    return true;
                }
            }
        }
    }
    false
}

/// Snap `verts` (those classified on model edges or faces; others are skipped) onto their
/// entities. Deterministic: vertices are processed in the given order.
pub fn snap_vertices(
    mesh: &mut Mesh,
    model: &dyn GeometricModel,
    field: &mut MeshMetric,
    verts: &[VertId],
    opts: &SnapOptions,
) -> Result<(SnapStats, Vec<VertId>), GeomError> {
    let mut pending: Vec<VertId> = verts
        .iter()
        .copied()
        .filter(|v| {
            mesh.is_vert_alive(*v)
                && mesh
                    .vert_class(*v)
                    .is_some_and(|e| e.dim == 1 || e.dim == 2)
        })
        .collect();
    pending.sort();
    pending.dedup();
    let mut stats = SnapStats {
        attempted: pending.len(),
        ..Default::default()
    };
    for _round in 0..opts.rounds.max(1) {
        let mut next = Vec::new();
        let mut progress = false;
        for &v in &pending {
            let Some(e) = mesh.vert_class(v) else {
                continue;
            };
            let x = mesh.coord(v);
            let (target, params) = target_of(mesh, model, v, e)?;
            let d = target.distance(x);
            let on = d <= 1e-14 * (1.0 + target.length());
            if on
                || (worst_if_moved(mesh, field, v, target, opts.min_quality).is_some()
                    && move_unless_folding(mesh, field, v, target, params))
            {
                if on {
                    mesh.set_vert_class(v, Some(e), params);
                }
                stats.snapped += 1;
                stats.max_move = stats.max_move.max(d);
                progress = true;
                continue;
            }
            let smoothed = smooth_interior_neighbours(mesh, field, v, opts.min_quality);
            stats.smoothed += smoothed;
            if smoothed > 0
                && worst_if_moved(mesh, field, v, target, opts.min_quality).is_some()
                && move_unless_folding(mesh, field, v, target, params)
            {
                stats.snapped += 1;
                stats.max_move = stats.max_move.max(d);
                progress = true;
                continue;
            }
            if repair_and_move(
                mesh,
                model,
                field,
                v,
                target,
                params,
                opts,
                &mut stats.repairs,
            ) {
                stats.snapped += 1;
                stats.max_move = stats.max_move.max(d);
                progress = true;
                continue;
            }
            for f in [0.5, 0.25, 0.125] {
                let q = x + (target - x) * f;
                if worst_if_moved(mesh, field, v, q, opts.min_quality).is_some()
                    && move_unless_folding(mesh, field, v, q, mesh.vert_params(v))
                {
                    stats.partial_moves += 1;
                    progress = true;
                    break;
                }
            }
            next.push(v);
        }
        pending = next;
        if pending.is_empty() || !progress {
            break;
        }
    }
    pending.retain(|v| {
        let gone = repair::remove_vertex(mesh, field, *v, opts.min_quality);
        stats.repairs.removed += gone as usize;
        !gone
    });
    stats.failed = pending.len();
    Ok((stats, pending))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{fixtures, GeomEntity};
    use crate::metric::Isotropic;
    use cadapt_geometry::analytic::AxisBox;

    use crate::mesh::fixtures::vertex_at as find;

    #[test]
    fn an_interior_vertex_in_the_way_is_smoothed_aside() {
        let model = AxisBox::unit();
        let mut m = fixtures::kuhn_grid(2);
        let src = Isotropic::new(0.5).unwrap();
        // v belongs on face z = 0 but sits below it; interior w sits between v and the face,
        // so moving v straight back would turn the tets on edge vw inside out.
        let v = find(&m, DVec3::new(0.5, 0.5, 0.0));
        let w = find(&m, DVec3::new(0.5, 0.5, 0.5));
        m.set_coord(v, DVec3::new(0.5, 0.5, -0.2));
        m.set_coord(w, DVec3::new(0.5, 0.5, -0.1));
        let mut field = MeshMetric::new(&src, &m).unwrap();
        assert!(m.tets().all(|t| m.tet_volume(t) > 0.0), "a valid start");
        assert!(worst_if_moved(&m, &field, v, DVec3::new(0.5, 0.5, 0.0), 1e-10).is_none());
        let (s, failed) =
            snap_vertices(&mut m, &model, &mut field, &[v], &SnapOptions::default()).unwrap();
        assert!(failed.is_empty(), "{s:?}");
        assert_eq!((s.snapped, s.failed), (1, 0));
        assert!(s.smoothed >= 1, "{s:?}");
        assert!(m.coord(v).distance(DVec3::new(0.5, 0.5, 0.0)) < 1e-15);
        assert!(m.coord(w).z > 0.0);
        assert!(m.check().is_empty(), "{:?}", m.check());
    }

    #[test]
    fn a_move_that_cannot_be_made_is_made_part_way_and_reported() {
        let model = AxisBox::unit();
        let mut m = fixtures::kuhn_grid(2);
        let src = Isotropic::new(0.5).unwrap();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        // A vertex of face z = 0 wrongly classified on face z = 1: its target lies across
        // the whole mesh, so every round can only move it part of the way.
        let v = find(&m, DVec3::new(0.5, 0.5, 0.0));
        m.set_vert_class(v, Some(GeomEntity::face(6)), [0.5, 0.5]);
        let opts = SnapOptions {
            rounds: 3,
            ..Default::default()
        };
        let (s, failed) = snap_vertices(&mut m, &model, &mut field, &[v], &opts).unwrap();
        assert_eq!(failed, vec![v]);
        assert_eq!((s.snapped, s.failed), (0, 1));
        assert!(s.partial_moves >= 1, "{s:?}");
        assert!(m.coord(v).z > 0.0 && m.coord(v).z < 1.0);
        assert!(
            m.tets().all(|t| m.tet_volume(t) > 0.0),
            "no tet inverted on the way"
        );
    }
}
