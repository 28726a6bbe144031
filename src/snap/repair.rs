//! Snapping repair by mesh modification (seed §3.4; Li, Shephard & Beall, "Accounting for
//! curved domains in mesh adaptation", IJNME 2003).
//!
//! A boundary vertex `v` at `x` must go to its target `t` on the CAD. The tets of its star
//! that moving it would leave with η' (metric space, signed) below the flat threshold are
//! its *blocking tets*; their number and how far below the threshold they fall is the
//! [`Deficit`]. The repair lowers the deficit to zero by local modifications of the blocking
//! tets, each a [`Cavity`] judged valid (no inverted or flat tet, classification kept) and
//! kept only if it lowers the deficit and folds the mesh no further (otherwise undone). A
//! change may not add to the vertices lying inside a tet not their own around it (positive
//! tets alone do not exclude that at the boundary), but such a fold already there does not
//! forbid it: near an unsnapped vertex on a curved wall there often is one, and refusing
//! every change there stalled `models/cq_part` under `wall:0.1,0.5,0.5` with the
//! defaults. The steps:
//!
//! 1. relocation of a vertex of a blocking tet (interior vertices freely, boundary ones on
//!    their entity through the model's closest point, model vertices never), to the trial
//!    point that lowers the deficit most; a move that is only valid with `v` already at `t`
//!    is made jointly with `v`'s, as one cavity;
//! 2. edge swap ([`ops::best_edge_swap`]) of an interior edge of a blocking tet;
//! 3. face swap 2 → 3 across the face of a blocking tet opposite `v`, which puts an edge from
//!    `v` through the face in the way;
//! 4. edge collapse ([`ops::collapse_edge`]) removing an interior vertex of a blocking tet;
//! 5. edge split ([`ops::split_edge`]) of an interior edge of a blocking tet, the new vertex
//!    placed (on the edge, or pushed along `t − x`) where the deficit is lowest; it is then
//!    free for step 1;
//! 6. on the model's faces: boundary swap ([`ops::best_boundary_swap`]) of a face edge of a
//!    blocking tet, or removal of the cap on it ([`ops::remove_cap`]: a tet with two faces
//!    on one model face, such as the slivers of four vertices on a curved face);
//! 7. collapse of a vertex of a blocking tet on a model edge or face, within its entity's
//!    closure;
//! 8. jointly with the move: an edge swap, boundary swap, cap removal, face swap or
//!    collapse of step 2-7's entities computed with `v` already at `t` (so that the swaps
//!    pick the configuration best there), made together with `v`'s move as one cavity.
//!
//! Steps 6-8 come last, so a vertex the interior steps can place is placed as before.
//! When the deficit cannot be brought to zero, `v` itself may be removed by a collapse onto
//! a neighbour on its entity's closure ([`remove_vertex`]); only then is it a failure.

use crate::cavity::{Cavity, MovedVertex, V};
use crate::mesh::{Mesh, Params, TetId, VertId, TET_EDGES};
use crate::metric::{MeshMetric, Metric};
use crate::ops;
use cadapt_geometry::{GeometricModel, ModelDim};
use glam::DVec3;
use serde::Serialize;

/// Modifications the repair made, by kind.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq, Eq)]
pub struct RepairCounts {
    /// Vertices of blocking tets relocated (alone, or jointly with the snap).
    pub relocations: usize,
    /// Edge swaps.
    pub edge_swaps: usize,
    /// Boundary edge swaps (within a model face).
    pub boundary_swaps: usize,
    /// Caps removed ([`ops::remove_cap`]: a tet with two faces on one model face).
    pub caps_removed: usize,
    /// Face swaps 2 → 3.
    pub face_swaps: usize,
    /// Interior vertices collapsed away.
    pub collapses: usize,
    /// Vertices on a model edge or face collapsed away within their entity's closure.
    pub boundary_collapses: usize,
    /// Edge splits.
    pub splits: usize,
    /// Swaps or collapses made together with the snap (chosen with the vertex at its
    /// target).
    pub joint: usize,
    /// Vertices that could not be snapped and were removed by a collapse instead.
    pub removed: usize,
}

impl RepairCounts {
    /// Add `o`'s counts.
    pub fn merge(&mut self, o: &RepairCounts) {
        self.relocations += o.relocations;
        self.edge_swaps += o.edge_swaps;
        self.boundary_swaps += o.boundary_swaps;
        self.caps_removed += o.caps_removed;
        self.face_swaps += o.face_swaps;
        self.collapses += o.collapses;
        self.boundary_collapses += o.boundary_collapses;
        self.splits += o.splits;
        self.joint += o.joint;
        self.removed += o.removed;
    }
}

/// How far a vertex is from being movable to its target: the blocking tets of its star and
/// the sum of their η' shortfalls below the flat threshold (η' is in [-1, 1], so the sum is
/// at most 2 per tet).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Deficit {
    /// Tets of the star that the move would leave below the flat threshold.
    pub blocked: usize,
    /// Σ (threshold − η') over them.
    pub shortfall: f64,
}

impl Deficit {
    /// Whether the move can be made.
    pub fn is_zero(&self) -> bool {
        self.blocked == 0
    }
    /// Fewer blocking tets, or as many with a shortfall smaller by a relative 1e-9.
    pub fn better_than(&self, o: &Deficit) -> bool {
        self.blocked < o.blocked
            || (self.blocked == o.blocked && self.shortfall < o.shortfall * (1.0 - 1e-9) - 1e-15)
    }
}

/// A vertex, the point of its entity it must move to, and the metric it will have there.
#[derive(Clone, Copy, Debug)]
pub struct Target {
    /// The vertex.
    pub v: VertId,
    /// The target, model units.
    pub pos: DVec3,
    /// Its parameters on the vertex's entity.
    pub params: Params,
    metric: Metric,
    aspect: f64,
}

impl Target {
    /// `v` going to `pos` (parameters `params`), its metric there from the field's source.
    pub fn new(field: &MeshMetric, v: VertId, pos: DVec3, params: Params) -> Self {
        let metric = field.for_new_vertex(pos, &[(v, 1.0)]);
        Target {
            v,
            pos,
            params,
            aspect: metric.aspect_ratio(),
            metric,
        }
    }
}

/// A vertex placed elsewhere for an evaluation: id, position, metric, aspect ratio.
type Override = (VertId, DVec3, Metric, f64);

fn overridden(mesh: &Mesh, field: &MeshMetric, over: &[Override], w: VertId) -> Override {
    over.iter()
        .find(|o| o.0 == w)
        .copied()
        .unwrap_or_else(|| (w, mesh.coord(w), *field.at(w), field.aspect(w)))
}

/// η' (signed) of tet `t` with the vertices of `over` placed there.
fn quality_with(mesh: &Mesh, field: &MeshMetric, t: TetId, over: &[Override]) -> f64 {
    let tv = mesh.tet(t).map(|w| overridden(mesh, field, over, w));
    MeshMetric::quality_of(
        tv.map(|o| o.1),
        [&tv[0].2, &tv[1].2, &tv[2].2, &tv[3].2],
        tv.map(|o| o.3),
    )
}

/// Whether a tet of η' `q` blocks: below `flat`, or NaN.
fn blocks(q: f64, flat: f64) -> bool {
    q.is_nan() || q < flat
}

/// The deficit of moving `tgt.v` to its target, the vertices of `over` placed there too.
pub fn deficit(
    mesh: &Mesh,
    field: &MeshMetric,
    tgt: &Target,
    over: &[Override],
    flat: f64,
) -> Deficit {
    let mut all = over.to_vec();
    all.push((tgt.v, tgt.pos, tgt.metric, tgt.aspect));
    let mut d = Deficit {
        blocked: 0,
        shortfall: 0.0,
    };
    for t in mesh.vert_tets(tgt.v) {
        let q = quality_with(mesh, field, *t, &all);
        if blocks(q, flat) {
            d.blocked += 1;
            d.shortfall += if q.is_finite() { flat - q } else { 2.0 };
        }
    }
    d
}

/// The tets of `v`'s star that block its move to the target, in id order.
pub fn blocking_tets(mesh: &Mesh, field: &MeshMetric, tgt: &Target, flat: f64) -> Vec<TetId> {
    let over = [(tgt.v, tgt.pos, tgt.metric, tgt.aspect)];
    let mut b: Vec<TetId> = mesh
        .vert_tets(tgt.v)
        .iter()
        .copied()
        .filter(|t| blocks(quality_with(mesh, field, *t, &over), flat))
        .collect();
    b.sort();
    b
}

/// Whether every tet of `tets` is at least `flat` with `over` applied.
fn all_valid(
    mesh: &Mesh,
    field: &MeshMetric,
    tets: &[TetId],
    over: &[Override],
    flat: f64,
) -> bool {
    tets.iter()
        .all(|t| quality_with(mesh, field, *t, over) >= flat)
}

/// The tets holding a vertex of `near` or one of their neighbours, and the vertices of
/// these tets: where [`overlaps_near`] and [`overlaps_of`] look. Sorted, no repeats.
fn two_ring(mesh: &Mesh, near: &[VertId]) -> (Vec<TetId>, Vec<VertId>) {
    let mut ring: Vec<VertId> = near.to_vec();
    for &w in near {
        ring.extend(mesh.vert_neighbours(w));
    }
    ring.sort();
    ring.dedup();
    let mut tets: Vec<TetId> = Vec::new();
    for &u in &ring {
        tets.extend_from_slice(mesh.vert_tets(u));
    }
    tets.sort();
    tets.dedup();
    let mut verts: Vec<VertId> = tets.iter().flat_map(|t| mesh.tet(*t)).collect();
    verts.sort();
    verts.dedup();
    (tets, verts)
}

/// How many (tet, vertex) pairs around the vertices `near` have the vertex strictly inside a
/// tet it is not a vertex of ([`crate::mesh::strictly_inside`]: tets overlapping without any
/// of them inverted; a boundary vertex's star is open, so positive tets alone do not exclude
/// it). The tets are those holding a vertex of `near` or one of their neighbours, the
/// vertices those of these tets. O(2-ring).
fn overlaps_near(mesh: &Mesh, near: &[VertId]) -> usize {
    let (tets, verts) = two_ring(mesh, near);
    tets.iter()
        .map(|t| {
            let tv = mesh.tet(*t);
            let p = tv.map(|x| mesh.coord(x));
            let vol = crate::mesh::signed_volume(p);
            verts
                .iter()
                .filter(|x| {
                    !tv.contains(x) && crate::mesh::strictly_inside(p, vol, mesh.coord(**x))
                })
                .count()
        })
        .sum()
}

/// The (tet, vertex) pairs of [`overlaps_near`] around `v` alone that involve `v`: `v`
/// strictly inside a tet of the 2-ring it is not a vertex of, or a vertex of the 2-ring
/// strictly inside a tet of `v`'s star. Moving `v` changes only these pairs, so comparing
/// them before and after a move of `v` tells whether it adds an overlap there, at a
/// fraction of [`overlaps_near`]'s cost (which tests every pair of the 2-ring).
pub(super) fn overlaps_of(mesh: &Mesh, v: VertId) -> usize {
    let (tets, verts) = two_ring(mesh, &[v]);
    let x = mesh.coord(v);
    let corners = |t: TetId| {
        let p = mesh.tet(t).map(|w| mesh.coord(w));
        (p, crate::mesh::signed_volume(p))
    };
    let v_inside = tets
        .iter()
        .filter(|t| !mesh.tet(**t).contains(&v))
        .filter(|t| {
            let (p, vol) = corners(**t);
            crate::mesh::strictly_inside(p, vol, x)
        })
        .count();
    let inside_star: usize = mesh
        .vert_tets(v)
        .iter()
        .map(|s| {
            let sv = mesh.tet(*s);
            let (p, vol) = corners(*s);
            verts
                .iter()
                .filter(|u| {
                    !sv.contains(u) && crate::mesh::strictly_inside(p, vol, mesh.coord(**u))
                })
                .count()
        })
        .sum();
    v_inside + inside_star
}

/// Apply `c` unless the mesh then has more overlapping pairs than before, as `count` sees
/// them; whether it was applied. As in [`try_cavity`], the count before is taken only when
/// there are some after (rarely): `c` is undone, the mesh counted, and `again` (the same
/// change, built on the mesh as it was: by vertex ids and positions, which an undo keeps)
/// is applied once more.
pub(super) fn apply_unless_folding(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    c: Cavity,
    again: impl FnOnce(&Mesh) -> Cavity,
    count: impl Fn(&Mesh) -> usize,
) -> bool {
    let (_, undo) = c.apply_undoable(mesh, field);
    let after = count(mesh);
    if after == 0 {
        return true;
    }
    undo.undo(mesh, field);
    if after > count(mesh) {
        return false;
    }
    again(mesh).apply(mesh, field);
    true
}

/// The vertices whose neighbourhood [`overlaps_near`] looks at for a cavity: those it moves,
/// and `v` (a cavity's new vertices are added after it is applied). The cavity's whole
/// vertex set, tried first, made snapping about 5× slower on `models/cq_part`.
fn cavity_verts(c: &Cavity, v: VertId) -> Vec<VertId> {
    let mut out: Vec<VertId> = c.move_verts.iter().map(|m| m.vert).collect();
    out.push(v);
    out.sort();
    out.dedup();
    out
}

/// Whether the mesh, once a cavity around `near` (alive vertices only, new ones added) is
/// applied, has more overlapping pairs there than `before` ([`overlaps_near`] before it):
/// a modification may not fold the mesh further, but an overlap it found (such as one the
/// unsnapped vertex's chord makes with a cap of the curved wall) does not forbid it.
fn folds_more(mesh: &Mesh, near: &[VertId], new: &[VertId], before: usize) -> bool {
    let mut at: Vec<VertId> = near
        .iter()
        .chain(new)
        .copied()
        .filter(|x| mesh.is_vert_alive(*x))
        .collect();
    at.sort();
    at.dedup();
    overlaps_near(mesh, &at) > before
}

/// Whether a cavity leaves no tet below `flat` and keeps the classification.
fn valid(c: &Cavity, mesh: &Mesh, field: &MeshMetric, flat: f64) -> bool {
    let e = c.evaluate(mesh, field);
    e.classification_ok && e.slit_ok && e.min_volume > 0.0 && e.worst_quality >= flat
}

/// Apply the cavity `build` makes if it is valid, lowers the deficit of `tgt` below `current`
/// and folds the mesh no further ([`folds_more`]); otherwise leave the mesh as it was.
/// Returns the new deficit when kept.
///
/// The overlaps before the change are counted only when there are some after it (rarely):
/// then the change is undone, they are counted, and `build` makes it again on the mesh as it
/// was (by vertex ids, which an undo keeps) and it is applied once more.
fn try_cavity(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    build: impl Fn(&Mesh, &MeshMetric) -> Option<Cavity>,
    tgt: &Target,
    current: &Deficit,
    flat: f64,
) -> Option<Deficit> {
    let mut before: Option<usize> = None;
    loop {
        let c = build(mesh, field).filter(|c| valid(c, mesh, field, flat))?;
        let near = cavity_verts(&c, tgt.v);
        let (applied, undo) = c.apply_undoable(mesh, field);
        let d = deficit(mesh, field, tgt, &[], flat);
        if !mesh.is_vert_alive(tgt.v) || !d.better_than(current) {
            undo.undo(mesh, field);
            return None;
        }
        if !folds_more(mesh, &near, &applied.verts, before.unwrap_or(0)) {
            return Some(d);
        }
        undo.undo(mesh, field);
        if before.is_some() {
            return None;
        }
        before = Some(overlaps_near(mesh, &near));
    }
}

/// The cavity moving several vertices at once (their stars' union, added back as it was).
fn move_many(mesh: &Mesh, moves: &[MovedVertex]) -> Cavity {
    let mut star: Vec<TetId> = moves
        .iter()
        .flat_map(|m| mesh.vert_tets(m.vert).iter().copied())
        .collect();
    star.sort();
    star.dedup();
    Cavity {
        add_tets: star
            .iter()
            .map(|t| (mesh.tet(*t).map(V::Old), mesh.tet_region(*t)))
            .collect(),
        remove_tets: star,
        move_verts: moves.to_vec(),
        ..Default::default()
    }
}

/// What one repair step did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    /// A modification lowered the deficit (the vertex has not moved yet).
    Improved,
    /// A joint relocation moved the vertex onto its target.
    Snapped,
    /// Nothing helped.
    Stuck,
}

/// The best trial position for `w` (a vertex of a blocking tet) against `tgt`'s deficit.
/// Trial points: `w` pushed along `t − x` by 1/4 to 3 times its length, the centroid of its
/// neighbours, then a compass search around the best (4 step sizes); a boundary `w` is put
/// back on its entity at each, with 3 pushes and one step size (each trial costs a CAD
/// projection), and its boundary triangles may not turn by more than
/// [`ops::MAX_NORMAL_TURN_DEG`]. A point is admissible when `w`'s star stays valid with `v` where it is
/// (a move of `w` alone), or when the union of both stars is valid with both moved (a joint
/// move, which snaps `v`).
#[allow(clippy::too_many_arguments)]
fn relocate_for(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    model: &dyn GeometricModel,
    tgt: &Target,
    w: VertId,
    current: &Deficit,
    flat: f64,
    counts: &mut RepairCounts,
) -> Option<Step> {
    let class = mesh.vert_class(w)?;
    if class.dim == 0 || w == tgt.v {
        return None;
    }
    let on_model = class.dim < 3;
    let x = mesh.coord(tgt.v);
    let dir = tgt.pos - x;
    let w0 = mesh.coord(w);
    let p0 = mesh.vert_params(w);
    let nbrs = mesh.vert_neighbours(w);
    let place = |y: DVec3| -> Option<(DVec3, Params)> {
        if on_model {
            model
                .closest_point(class, y, p0[0].is_finite().then_some(p0))
                .ok()
        } else {
            Some((y, p0))
        }
    };
    let star_w: Vec<TetId> = mesh.vert_tets(w).to_vec();
    let mut union: Vec<TetId> = star_w
        .iter()
        .chain(mesh.vert_tets(tgt.v))
        .copied()
        .collect();
    union.sort();
    union.dedup();
    let me = (tgt.v, tgt.pos, tgt.metric, tgt.aspect);
    // Scores a trial point: Some((deficit, joint)) when admissible.
    let score = |y: DVec3| -> Option<(Deficit, bool, DVec3, Params)> {
        let (y, py) = place(y)?;
        let m = field.for_new_vertex(y, &[(w, 1.0)]);
        let o = (w, y, m, m.aspect_ratio());
        if on_model && !surface_kept(mesh, w, &[(w, y), (tgt.v, x)]) {
            return None;
        }
        if all_valid(mesh, field, &star_w, &[o], flat) {
            Some((deficit(mesh, field, tgt, &[o], flat), false, y, py))
        } else if (!on_model || surface_kept(mesh, w, &[(w, y), (tgt.v, tgt.pos)]))
            && all_valid(mesh, field, &union, &[o, me], flat)
        {
            Some((
                Deficit {
                    blocked: 0,
                    shortfall: 0.0,
                },
                true,
                y,
                py,
            ))
        } else {
            None
        }
    };
    // A boundary vertex's every trial costs a CAD projection (a global search on a B-spline
    // face when the trial point is far from it): fewer trials and one compass step.
    let pushes: &[f64] = if on_model {
        &[0.5, 1.0, 2.0]
    } else {
        &[0.25, 0.5, 1.0, 1.5, 2.0, 3.0]
    };
    let mut trials: Vec<DVec3> = pushes.iter().map(|k| w0 + dir * *k).collect();
    if !nbrs.is_empty() {
        let c = nbrs
            .iter()
            .map(|u| if *u == tgt.v { tgt.pos } else { mesh.coord(*u) })
            .fold(DVec3::ZERO, |a, p| a + p)
            / nbrs.len() as f64;
        trials.push(c);
    }
    let mut best: Option<(Deficit, bool, DVec3, Params)> = None;
    let better = |a: &(Deficit, bool, DVec3, Params),
                  b: &Option<(Deficit, bool, DVec3, Params)>| {
        b.as_ref().is_none_or(|b| a.0.better_than(&b.0))
    };
    for y in trials {
        if let Some(s) = score(y) {
            if better(&s, &best) {
                best = Some(s);
            }
        }
    }
    // Compass search from the best point (or from where w is).
    let mut step = dir.length().max(
        nbrs.iter()
            .map(|u| mesh.coord(*u).distance(w0))
            .fold(f64::INFINITY, f64::min)
            * 0.25,
    );
    let dirs = ops::COMPASS;
    for _ in 0..if on_model { 1 } else { 4 } {
        if best.as_ref().is_some_and(|b| b.0.is_zero()) {
            break;
        }
        let from = best.as_ref().map_or(w0, |b| b.2);
        for d in dirs {
            if let Some(s) = score(from + d * step) {
                if better(&s, &best) {
                    best = Some(s);
                }
            }
        }
        step *= 0.5;
    }
    let (d, joint, y, py) = best?;
    if !d.better_than(current) {
        return None;
    }
    let mut moves = vec![MovedVertex {
        vert: w,
        pos: y,
        params: py,
    }];
    if joint {
        moves.push(MovedVertex {
            vert: tgt.v,
            pos: tgt.pos,
            params: tgt.params,
        });
    }
    let c = move_many(mesh, &moves);
    if !valid(&c, mesh, field, flat) {
        return None;
    }
    let near = cavity_verts(&c, tgt.v);
    let applied = apply_unless_folding(
        mesh,
        field,
        c,
        |m| move_many(m, &moves),
        |m| overlaps_near(m, &near),
    );
    if !applied {
        return None;
    }
    counts.relocations += 1;
    Some(if joint { Step::Snapped } else { Step::Improved })
}

/// Whether the boundary triangles of `w` turn by at most [`ops::MAX_NORMAL_TURN_DEG`] with
/// the vertices of `moved` placed there: positive tets alone do not stop a boundary vertex
/// from folding the surface over itself.
fn surface_kept(mesh: &Mesh, w: VertId, moved: &[(VertId, DVec3)]) -> bool {
    let at = |u: VertId| {
        moved
            .iter()
            .find(|m| m.0 == u)
            .map_or_else(|| mesh.coord(u), |m| m.1)
    };
    let cos = ops::MAX_NORMAL_TURN_DEG.to_radians().cos();
    mesh.vert_tris(w).iter().all(|f| {
        let t = mesh.tri(*f);
        let p = t.map(|u| mesh.coord(u));
        let q = t.map(at);
        let n0 = (p[1] - p[0]).cross(p[2] - p[0]);
        let n1 = (q[1] - q[0]).cross(q[2] - q[0]);
        n0.dot(n1) > cos * n0.length() * n1.length()
    })
}

/// The face of tet `t` opposite its vertex `v`, across which step 3's 2 → 3 face swap
/// ([`ops::face_swap_2_3`]) makes `t` and its neighbour there (apex `d`) three tets around
/// the new edge `v d`. None when `v` is not a vertex of `t`.
fn face_opposite(mesh: &Mesh, t: TetId, v: VertId) -> Option<[VertId; 3]> {
    let tv = mesh.tet(t);
    let i = tv.iter().position(|x| *x == v)?;
    let mut face = [v; 3];
    for (slot, k) in (0..4).filter(|k| *k != i).enumerate() {
        face[slot] = tv[k];
    }
    Some(face)
}

/// One repair step on `tgt`'s blocking tets: the first of relocation, edge swap, face swap,
/// collapse, split, boundary swap or cap removal, boundary collapse (in that order; within
/// each, blocking tets and their vertices and edges in id order) that lowers the deficit,
/// else the first joint modification that snaps (module doc, step 8).
pub fn repair_step(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    model: &dyn GeometricModel,
    tgt: &Target,
    flat: f64,
    counts: &mut RepairCounts,
) -> Step {
    let current = deficit(mesh, field, tgt, &[], flat);
    if current.is_zero() {
        return Step::Improved;
    }
    let blocking = blocking_tets(mesh, field, tgt, flat);
    let mut others: Vec<VertId> = blocking
        .iter()
        .flat_map(|t| mesh.tet(*t))
        .filter(|w| *w != tgt.v)
        .collect();
    others.sort();
    others.dedup();
    let mut edges: Vec<[VertId; 2]> = blocking
        .iter()
        .flat_map(|t| {
            let tv = mesh.tet(*t);
            TET_EDGES.map(|[i, j]| {
                let (a, b) = (tv[i], tv[j]);
                if a < b {
                    [a, b]
                } else {
                    [b, a]
                }
            })
        })
        .collect();
    edges.sort();
    edges.dedup();
    let interior_edge =
        |mesh: &Mesh, [a, b]: [VertId; 2]| !mesh.has_edge_tri(a, b) && !mesh.has_edge_seg(a, b);

    // 1. Relocation.
    for &w in &others {
        if let Some(s) = relocate_for(mesh, field, model, tgt, w, &current, flat, counts) {
            return s;
        }
    }
    // 2. Edge swap.
    for &e in &edges {
        if !mesh.is_vert_alive(e[0]) || !mesh.is_vert_alive(e[1]) || !interior_edge(mesh, e) {
            continue;
        }
        let build =
            |m: &Mesh, f: &MeshMetric| ops::best_edge_swap(m, f, e[0], e[1]).ok().map(|s| s.cavity);
        if try_cavity(mesh, field, build, tgt, &current, flat).is_some() {
            counts.edge_swaps += 1;
            return Step::Improved;
        }
    }
    // 3. Face swap 2 → 3.
    for &t in &blocking {
        if !mesh.is_tet_alive(t) {
            continue;
        }
        let Some(face) = face_opposite(mesh, t, tgt.v) else {
            continue;
        };
        let build = |m: &Mesh, _: &MeshMetric| ops::face_swap_2_3(m, face).ok();
        if try_cavity(mesh, field, build, tgt, &current, flat).is_some() {
            counts.face_swaps += 1;
            return Step::Improved;
        }
    }
    // 4. Collapse of an interior vertex in the way.
    if collapse_in_the_way(mesh, field, tgt, &others, &current, flat, |dim| dim == 3) {
        counts.collapses += 1;
        return Step::Improved;
    }
    // 5. Split of an interior edge, the new vertex placed where the deficit is lowest.
    let dir = tgt.pos - mesh.coord(tgt.v);
    for &[a, b] in &edges {
        if !interior_edge(mesh, [a, b]) {
            continue;
        }
        let mid = 0.5 * (mesh.coord(a) + mesh.coord(b));
        for k in [0.0, 0.5, 1.0, 2.0] {
            if !mesh.has_edge(a, b) {
                break;
            }
            let build = |m: &Mesh, _: &MeshMetric| {
                let mut c = ops::split_edge(m, a, b, 0.5)?;
                c.new_verts[0].pos = mid + dir * k;
                Some(c)
            };
            if try_cavity(mesh, field, build, tgt, &current, flat).is_some() {
                counts.splits += 1;
                return Step::Improved;
            }
        }
    }
    // 6. Boundary swap of an edge of a blocking tet inside a model face.
    for &[a, b] in &edges {
        if !mesh.is_vert_alive(a) || !mesh.is_vert_alive(b) || !mesh.has_edge_tri(a, b) {
            continue;
        }
        let swap = |m: &Mesh, f: &MeshMetric| {
            ops::best_boundary_swap(m, f, model, a, b)
                .ok()
                .map(|s| s.cavity)
        };
        if try_cavity(mesh, field, swap, tgt, &current, flat).is_some() {
            counts.boundary_swaps += 1;
            return Step::Improved;
        }
        let cap = |m: &Mesh, _: &MeshMetric| ops::remove_cap(m, model, a, b).ok();
        if try_cavity(mesh, field, cap, tgt, &current, flat).is_some() {
            counts.caps_removed += 1;
            return Step::Improved;
        }
    }
    // 7. Collapse of a vertex on a model edge or face in the way, within its entity's
    //    closure (model vertices stay).
    if collapse_in_the_way(mesh, field, tgt, &others, &current, flat, |dim| {
        dim == 1 || dim == 2
    }) {
        counts.boundary_collapses += 1;
        return Step::Improved;
    }
    // 8. Joint: a swap or collapse chosen with `v` already at its target, made together
    //    with the move.
    if joint_modification(mesh, field, model, tgt, &blocking, &edges, &others, flat) {
        counts.joint += 1;
        return Step::Snapped;
    }
    Step::Stuck
}

/// Steps 4 and 7 of [`repair_step`]: the first collapse of a vertex of `others` whose
/// entity's dimension passes `dims` onto a neighbour (both in id order) that [`try_cavity`]
/// keeps. Returns whether one was made.
fn collapse_in_the_way(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    tgt: &Target,
    others: &[VertId],
    current: &Deficit,
    flat: f64,
    dims: impl Fn(ModelDim) -> bool,
) -> bool {
    for &w in others {
        if !mesh.is_vert_alive(w) || mesh.vert_class(w).is_none_or(|e| !dims(e.dim)) {
            continue;
        }
        let mut keeps = mesh.vert_neighbours(w);
        keeps.sort();
        for k in keeps {
            let build = |m: &Mesh, _: &MeshMetric| ops::collapse_edge(m, w, k).ok();
            if try_cavity(mesh, field, build, tgt, current, flat).is_some() {
                return true;
            }
        }
    }
    false
}

/// The modifications of step 8 of [`repair_step`], each computed with `tgt.v` placed at its
/// target (so that edge and boundary swaps pick the configuration best there, and collapses
/// check their volumes and normals there): edge swaps of the interior edges and boundary
/// swaps of the face edges of the blocking tets, 2 → 3 face swaps across the blocking tets'
/// faces opposite `v`, collapses of their other vertices (not model vertices) onto a
/// neighbour. The first that, made after `v`'s move, leaves every tet at least `flat` and
/// no overlap, is kept with the move; otherwise both are undone. Returns whether `v` is now
/// at its target.
#[allow(clippy::too_many_arguments)]
fn joint_modification(
    mesh: &mut Mesh,
    field: &mut MeshMetric,
    model: &dyn GeometricModel,
    tgt: &Target,
    blocking: &[TetId],
    edges: &[[VertId; 2]],
    others: &[VertId],
    flat: f64,
) -> bool {
    // What to try, by vertex ids (stable under undo, where tet ids are not).
    enum Try {
        Swap(VertId, VertId),
        Cap(VertId, VertId),
        FaceSwap([VertId; 3]),
        Collapse(VertId, VertId),
    }
    let mut tries: Vec<Try> = edges
        .iter()
        .filter(|[a, b]| !mesh.has_edge_seg(*a, *b))
        .flat_map(|[a, b]| {
            let cap = mesh.has_edge_tri(*a, *b).then_some(Try::Cap(*a, *b));
            std::iter::once(Try::Swap(*a, *b)).chain(cap)
        })
        .collect();
    for &t in blocking {
        let f: Vec<VertId> = mesh.tet(t).into_iter().filter(|w| *w != tgt.v).collect();
        if let [a, b, c] = f[..] {
            tries.push(Try::FaceSwap([a, b, c]));
        }
    }
    for &w in others {
        if mesh.vert_class(w).is_none_or(|e| e.dim == 0) {
            continue;
        }
        let mut keeps = mesh.vert_neighbours(w);
        keeps.sort();
        tries.extend(keeps.into_iter().map(|k| Try::Collapse(w, k)));
    }
    // The overlaps are counted over `v`'s 2-ring (which holds every candidate's cavity),
    // by vertex ids; those before the move only when a candidate leaves some (rarely), and
    // then that candidate is made again. Requiring none at all once `v` is on its target
    // (measured on `models/cq_part` under `wall:0.1,0.5,0.5 --hausd auto`) left the loop
    // at `L'_max` 30.4 after 750 s, where this rule converges in about 200 s.
    let mut near: Vec<VertId> = vec![tgt.v];
    for u in mesh.vert_neighbours(tgt.v) {
        near.push(u);
        near.extend(mesh.vert_neighbours(u));
    }
    near.sort();
    near.dedup();
    let mut before: Option<usize> = None;
    let mut i = 0;
    while let Some(t) = tries.get(i) {
        // Chosen with `v` at its target: moved there through a cavity (so that the stored
        // η' stay true), some of its tets perhaps inverted until the modification is made.
        let (_, undo_move) =
            Cavity::move_vertex(mesh, tgt.v, tgt.pos, tgt.params).apply_undoable(mesh, field);
        let c = match *t {
            Try::Swap(a, b) => ops::best_swap(mesh, field, model, a, b).map(|s| s.cavity),
            Try::Cap(a, b) => ops::remove_cap(mesh, model, a, b),
            Try::FaceSwap(f) => ops::face_swap_2_3(mesh, f),
            Try::Collapse(w, k) => ops::collapse_edge(mesh, w, k),
        };
        if let Some(c) = c.ok().filter(|c| valid(c, mesh, field, flat)) {
            let (applied, undo) = c.apply_undoable(mesh, field);
            if mesh.is_vert_alive(tgt.v) && deficit(mesh, field, tgt, &[], flat).is_zero() {
                if !folds_more(mesh, &near, &applied.verts, before.unwrap_or(0)) {
                    return true;
                }
                if before.is_none() {
                    undo.undo(mesh, field);
                    undo_move.undo(mesh, field);
                    before = Some(overlaps_near(mesh, &near));
                    continue;
                }
            }
            undo.undo(mesh, field);
        }
        undo_move.undo(mesh, field);
        i += 1;
    }
    false
}

/// Remove `v` by collapsing it onto the neighbour that leaves the best worst η' (valid, on
/// its entity's closure per [`ops::collapse_edge`]'s rules). Returns whether it was removed.
pub fn remove_vertex(mesh: &mut Mesh, field: &mut MeshMetric, v: VertId, flat: f64) -> bool {
    let mut keeps = mesh.vert_neighbours(v);
    keeps.sort();
    let mut best: Option<(f64, Cavity)> = None;
    for k in keeps {
        let Ok(c) = ops::collapse_edge(mesh, v, k) else {
            continue;
        };
        let e = c.evaluate(mesh, field);
        if e.classification_ok
            && e.slit_ok
            && e.min_volume > 0.0
            && e.worst_quality >= flat
            && best.as_ref().is_none_or(|b| e.worst_quality > b.0)
        {
            best = Some((e.worst_quality, c));
        }
    }
    match best {
        Some((_, c)) => {
            c.apply(mesh, field);
            true
        }
        None => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures::{self, vertex_at as find};
    use crate::metric::Isotropic;
    use cadapt_geometry::analytic::AxisBox;

    /// Two positive tets that share no vertex, the second inside the first: every vertex of
    /// the second is counted inside the first, in both tets' neighbourhood only; moved apart,
    /// nothing is; and [`folds_more`] compares against the count given.
    #[test]
    fn overlaps_are_counted_where_positive_tets_fold_over_each_other() {
        let mut m = Mesh::new();
        let corner = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z];
        let add = |m: &mut Mesh, at: DVec3, s: f64| {
            let v = corner.map(|p| m.add_vertex(at + p * s, None, crate::mesh::NO_PARAMS));
            m.add_tet(v, 1);
            v
        };
        let a = add(&mut m, DVec3::ZERO, 1.0);
        let b = add(&mut m, DVec3::splat(0.1), 0.5);
        assert!(m.tets().all(|t| m.tet_volume(t) > 0.0));
        let all: Vec<VertId> = a.iter().chain(&b).copied().collect();
        assert_eq!(overlaps_near(&m, &all), 4, "b's four vertices inside a");
        assert_eq!(overlaps_near(&m, &a), 0, "b is not in a's neighbourhood");
        assert!(folds_more(&m, &all, &[], 3) && !folds_more(&m, &all, &[], 4));
        for v in b {
            m.set_coord(v, m.coord(v) + DVec3::splat(5.0));
        }
        assert_eq!(overlaps_near(&m, &all), 0);
        assert!(!folds_more(&m, &all, &[], 0));
    }

    /// The Kuhn grid of the unit box (spacing 0.5) with the centre `v` of face x = 0 moved
    /// into the box and sideways, to (0.1, 0.7, 0.2): its target, the foot (0, 0.7, 0.2), is
    /// outside its star, behind a tet whose other three vertices are all on the boundary,
    /// so smoothing interior vertices cannot help.
    fn blocked_by_boundary() -> (Mesh, VertId, DVec3) {
        let mut m = fixtures::kuhn_grid(2);
        let v = find(&m, DVec3::new(0.0, 0.5, 0.5));
        m.set_coord(v, DVec3::new(0.1, 0.7, 0.2));
        (m, v, DVec3::new(0.0, 0.7, 0.2))
    }

    /// Every boundary vertex on its entity of the box, within `tol`.
    fn on_model(m: &Mesh, model: &AxisBox, tol: f64) -> bool {
        m.verts().all(|w| match m.vert_class(w) {
            Some(e) if e.dim < 3 => {
                let x = m.coord(w);
                model.closest_point(e, x, None).unwrap().0.distance(x) <= tol
            }
            _ => true,
        })
    }

    #[test]
    fn a_tet_with_all_other_vertices_on_the_boundary_blocks_and_is_repaired() {
        let model = AxisBox::unit();
        let src = Isotropic::new(0.5).unwrap();
        let (m0, v, t) = blocked_by_boundary();
        assert!(m0.tets().all(|x| m0.tet_volume(x) > 0.0), "a valid start");
        let field0 = MeshMetric::new(&src, &m0).unwrap();
        let tgt = Target::new(&field0, v, t, [0.7, 0.2]);
        let b = blocking_tets(&m0, &field0, &tgt, 1e-10);
        assert!(!b.is_empty());
        assert!(b.iter().all(|x| m0
            .tet(*x)
            .iter()
            .all(|w| *w == v || m0.vert_class(*w).unwrap().dim < 3)));

        // Without repair steps, snapping (smoothing, part-way moves) cannot place it.
        let mut m = m0.clone();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        let no_repair = super::super::SnapOptions {
            repair_steps: 0,
            ..Default::default()
        };
        let (s, _) =
            super::super::snap_vertices(&mut m, &model, &mut field, &[v], &no_repair).unwrap();
        assert_eq!(s.snapped, 0, "{s:?}");

        // With them it is placed exactly, and the mesh is valid, conforming and classified.
        let mut m = m0.clone();
        let mut field = MeshMetric::new(&src, &m).unwrap();
        let (s, failed) =
            super::super::snap_vertices(&mut m, &model, &mut field, &[v], &Default::default())
                .unwrap();
        println!("{s:?}");
        assert!(failed.is_empty(), "{s:?}");
        assert_eq!((s.snapped, s.failed, s.repairs.removed), (1, 0, 0), "{s:?}");
        assert!(
            s.repairs.relocations + s.repairs.edge_swaps + s.repairs.face_swaps > 0,
            "{s:?}"
        );
        assert_eq!(m.coord(v), t);
        assert!(m.tets().all(|x| m.tet_volume(x) > 0.0));
        assert!(m.check().is_empty(), "{:?}", m.check());
        assert!(on_model(&m, &model, 1e-15));
    }

    #[test]
    fn the_face_swap_puts_an_edge_through_the_face_in_the_way() {
        // In the Kuhn grid, the centre vertex's tets each have an interior face opposite it
        // with a tet beyond: swapping 2 → 3 there gives a valid, conforming mesh with a new
        // edge from the centre.
        let src = Isotropic::new(0.5).unwrap();
        // The centre moved off the grid's planes, so that the line from it through a face
        // of its link meets that face inside, not on an edge.
        let mut m0 = fixtures::kuhn_grid(2);
        let c = find(&m0, DVec3::splat(0.5));
        m0.set_coord(c, DVec3::new(0.53, 0.51, 0.46));
        let mut done = 0;
        for t in m0.vert_tets(c).to_vec() {
            let mut m = m0.clone();
            let mut field = MeshMetric::new(&src, &m).unwrap();
            let Some(cav) = face_opposite(&m, t, c).and_then(|f| ops::face_swap_2_3(&m, f).ok())
            else {
                continue;
            };
            if !valid(&cav, &m, &field, 1e-10) {
                continue;
            }
            // The apex beyond the face: the vertex of the removed tets other than t's.
            let tv = m.tet(t);
            let d = cav
                .remove_tets
                .iter()
                .flat_map(|u| m.tet(*u))
                .find(|x| !tv.contains(x))
                .unwrap();
            cav.apply(&mut m, &mut field);
            assert!(!m.edge_tets(c, d).is_empty());
            assert_eq!(m.n_tets(), m0.n_tets() + 1);
            assert!(m.check().is_empty(), "{:?}", m.check());
            done += 1;
        }
        assert!(done > 0, "some face of the centre's star can be swapped");
    }
}
