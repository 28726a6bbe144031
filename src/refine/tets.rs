//! Tet subdivision (seed §3.4, Fig. 28b): fill one tet whose faces are already subdivided
//! ([`super::faces`]) with new tets, adding an interior vertex only where no fill exists.
//!
//! Points are numbered locally: corners 0-3, the mid-point of `TET_EDGES[e]` as `4 + e`, the
//! interior vertex as [`INTERIOR`]. The fill works on the convex piece left after cutting off
//! every corner whose three edges are marked (a corner tet each; the cuts never overlap):
//! - if some point of the piece is a *fan centre*, every face of the piece through it being
//!   subdivided into triangles that all use it, the cone from it over the other faces' triangles
//!   fills the piece (positive volumes by convexity). Where several points qualify, the cone
//!   with the best worst η' is taken; the octahedron of a fully marked tet is coned from an end
//!   of its shortest diagonal in metric space (Fig. 28b), ties by worst η', then by number;
//! - otherwise the fill on the piece's own points with the best worst η' is searched for
//!   exhaustively (a handful of patterns, at most 10 points);
//! - if there is none, the piece is twisted: a prism under three marked edges at a corner whose
//!   quadrilaterals' diagonals all turn the same way (Schönhardt's polyhedron), or a tet with
//!   a marked 4-cycle whose four faces' diagonals turn the same way (where its four mid-points
//!   are nearly coplanar). It is coned from an interior vertex, which from anywhere inside the
//!   convex piece sees every face: placed by a compass search for the best worst η' from its
//!   points' centroid.

use super::faces::{clearly_shorter, split_triangle};
use crate::mesh::{signed_volume, TET_FACES};
use crate::metric::{edge_length, MeshMetric, Metric};
use crate::ops::COMPASS;
use glam::DVec3;
use std::collections::BTreeSet;

/// Local number of the interior vertex, when a piece needs one.
pub(super) const INTERIOR: u8 = 10;

/// `EDGE[i][j]`: index in `TET_EDGES` of the edge of corners `i` and `j`.
const EDGE: [[u8; 4]; 4] = [[9, 0, 1, 2], [0, 9, 3, 4], [1, 3, 9, 5], [2, 4, 5, 9]];

/// Local number of the mid-point of the edge of corners `i` and `j`.
pub(super) const fn mid(i: usize, j: usize) -> u8 {
    4 + EDGE[i][j]
}

/// The corners, mid-points and metrics of one tet's subdivision, physical positions in model
/// units. Entries of unmarked edges' mid-points are unused; entry [`INTERIOR`] is the fill's
/// own while it places an interior vertex, with aspect ratio 0 so that η' never takes its
/// metric (not known before the cavity is applied) but that of the tet's other vertices.
#[derive(Clone)]
pub(super) struct Local {
    /// Positions, by local number.
    pub pos: [DVec3; 11],
    /// Metrics, by local number.
    pub metric: [Metric; 11],
    /// Aspect ratios of `metric`, for Remark 3's choice of metric in η'.
    pub aspect: [f64; 11],
}

impl Local {
    /// The worst η' (metric space) of `tets`, less 2 if one has no positive volume: any valid
    /// fill ranks above any invalid one (η' ≤ 1).
    fn score(&self, tets: &[[u8; 4]]) -> f64 {
        let mut positive = true;
        let mut worst = f64::INFINITY;
        for t in tets {
            let i = t.map(usize::from);
            let p = i.map(|k| self.pos[k]);
            positive &= signed_volume(p) > 0.0;
            let m = i.map(|k| &self.metric[k]);
            worst = worst.min(MeshMetric::quality_of(p, m, i.map(|k| self.aspect[k])));
        }
        if positive {
            worst
        } else {
            worst - 2.0
        }
    }

    fn length(&self, a: u8, b: u8) -> f64 {
        let (a, b) = (usize::from(a), usize::from(b));
        edge_length(self.pos[a], self.pos[b], &self.metric[a], &self.metric[b])
    }
}

/// How one tet is filled: new tets over local numbers, positively oriented, and the position
/// of the interior vertex if one is used.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Fill {
    /// New tets, local numbers.
    pub tets: Vec<[u8; 4]>,
    /// Physical position of [`INTERIOR`], if used.
    pub interior: Option<DVec3>,
}

/// The subdivided faces of the tet: for each of `TET_FACES`, its triangles, outward.
/// `mask` bit `e` marks `TET_EDGES[e]`; `diagonal[f]` is the corner the diagonal of face `f`
/// ends at when that face has two marked edges.
fn faces(mask: u8, diagonal: [Option<u8>; 4]) -> Vec<Vec<[u8; 3]>> {
    (0..4)
        .map(|f| {
            let c = TET_FACES[f];
            let mids = [0, 1, 2].map(|e| {
                let (i, j) = (c[e], c[(e + 1) % 3]);
                (mask & (1 << EDGE[i][j]) != 0).then_some(mid(i, j))
            });
            split_triangle(c.map(|x| x as u8), mids, diagonal[f])
        })
        .collect()
}

/// Whether `p` is a fan centre of the piece bounded by `facets` (each a list of coplanar
/// outward triangles): every facet through `p` is split into triangles that all use it.
fn is_fan_centre(facets: &[Vec<[u8; 3]>], p: u8) -> bool {
    facets.iter().all(|f| {
        let touching = f.iter().filter(|t| t.contains(&p)).count();
        touching == 0 || touching == f.len()
    })
}

/// The cone from `p` over the triangles of `facets` that do not use it.
fn cone(facets: &[Vec<[u8; 3]>], p: u8) -> Vec<[u8; 4]> {
    facets
        .iter()
        .filter(|f| !f.iter().any(|t| t.contains(&p)))
        .flatten()
        .map(|&[x, y, z]| [x, z, y, p])
        .collect()
}

/// A fill as a set: each tet as the bit set of its local numbers, sorted (a piece has at most
/// 20 triangles, so a cone at most 20 tets).
fn fill_key(tets: &[[u8; 4]]) -> [u16; 20] {
    let mut key = [u16::MAX; 20];
    for (k, t) in key.iter_mut().zip(tets) {
        *k = t.iter().fold(0, |m, p| m | 1 << p);
    }
    key.sort_unstable();
    key
}

/// A cyclic rotation of `t` starting at its smallest number: the same oriented triangle.
fn canonical(t: [u8; 3]) -> [u8; 3] {
    let r = (0..3).min_by_key(|&i| t[i]).unwrap_or(0);
    [t[r], t[(r + 1) % 3], t[(r + 2) % 3]]
}

/// Every fill of the polyhedron bounded by the outward triangles `bound` by positive tets on
/// its own points, searched exhaustively (each step puts a tet on the smallest face still open:
/// complete, since that face needs one); the best by [`Local::score`], if any exists. Used only
/// where no fan centre exists, on at most 10 points.
fn search_fill(geo: &Local, bound: &[[u8; 3]]) -> Option<Vec<[u8; 4]>> {
    let mut pts: Vec<u8> = bound.concat();
    pts.sort_unstable();
    pts.dedup();
    let open: BTreeSet<[u8; 3]> = bound.iter().map(|t| canonical(*t)).collect();
    let min_vol = 1e-12 * signed_volume([0, 1, 2, 3].map(|i| geo.pos[i]));
    let mut best: Option<(f64, Vec<[u8; 4]>)> = None;
    let mut tets = Vec::new();
    search(geo, &pts, open, min_vol, &mut tets, &mut best);
    best.map(|(_, t)| t)
}

fn search(
    geo: &Local,
    pts: &[u8],
    open: BTreeSet<[u8; 3]>,
    min_vol: f64,
    tets: &mut Vec<[u8; 4]>,
    best: &mut Option<(f64, Vec<[u8; 4]>)>,
) {
    let Some(&[x, y, z]) = open.iter().next() else {
        let q = geo.score(tets);
        if best.as_ref().is_none_or(|(b, _)| q > *b) {
            *best = Some((q, tets.clone()));
        }
        return;
    };
    for &p in pts {
        let t = [x, z, y, p];
        if signed_volume(t.map(|i| geo.pos[usize::from(i)])) <= min_vol {
            continue;
        }
        let mut next = open.clone();
        // Each face of the tet closes an open face or opens its reverse; opening a face
        // already open would fill the same place twice.
        let fits = TET_FACES.into_iter().all(|f| {
            let g = canonical(f.map(|i| t[i]));
            next.remove(&g) || next.insert(canonical([g[0], g[2], g[1]]))
        });
        if fits {
            tets.push(t);
            search(geo, pts, next, min_vol, tets, best);
            tets.pop();
        }
    }
}

/// Fill the tet (corners 0-3 positively oriented in `geo`) whose marked edges are `mask` and
/// whose two-marked faces end their diagonals at `diagonal` ([`faces`]).
pub(super) fn fill_tet(mask: u8, diagonal: [Option<u8>; 4], geo: &Local) -> Fill {
    let mut facets = faces(mask, diagonal);
    let mut tets = Vec::new();
    for v in 0..4 {
        let others = (0..4).filter(|&u| u != v);
        if !others.clone().all(|u| mask & (1 << EDGE[u][v]) != 0) {
            continue;
        }
        let mut corner = [0u8, 1, 2, 3];
        for u in others {
            corner[u] = mid(u, v);
        }
        tets.push(corner);
        for f in &mut facets {
            f.retain(|t| !t.contains(&(v as u8)));
        }
        let [x, y, z] = TET_FACES[v].map(|i| corner[i]);
        facets.push(vec![[x, z, y]]);
    }
    let mut present = [false; 10];
    for t in facets.iter().flatten() {
        for p in t {
            present[usize::from(*p)] = true;
        }
    }
    let candidates: Vec<u8> = if mask == 0b11_1111 {
        // The octahedron's three diagonals join opposite edges' mid-points: `4+e`, `9-e`.
        let len: Vec<f64> = (0..3).map(|e| geo.length(4 + e, 9 - e)).collect();
        let best = len.iter().copied().fold(f64::INFINITY, f64::min);
        (0..3)
            .filter(|&e| !clearly_shorter(best, len[usize::from(e)]))
            .map(|e| 4 + e)
            .collect()
    } else {
        (0..10).filter(|&p| present[usize::from(p)]).collect()
    };
    // Different fan centres often give the same tets (a tet's four corners are all its
    // apexes): each distinct fill once.
    let mut cones: Vec<Vec<[u8; 4]>> = Vec::new();
    let mut seen: Vec<[u16; 20]> = Vec::new();
    for p in candidates {
        if !is_fan_centre(&facets, p) {
            continue;
        }
        let c = cone(&facets, p);
        let key = fill_key(&c);
        if !seen.contains(&key) {
            seen.push(key);
            cones.push(c);
        }
    }
    // Scored only when there is a choice.
    let mut best: Option<(f64, Vec<[u8; 4]>)> = None;
    if cones.len() == 1 {
        best = cones.pop().map(|c| (0.0, c));
    }
    for c in cones {
        let s = geo.score(&c);
        if best.as_ref().is_none_or(|(b, _)| s > *b) {
            best = Some((s, c));
        }
    }
    let best = best
        .map(|(_, c)| c)
        .or_else(|| search_fill(geo, &facets.concat()));
    if let Some(c) = best {
        tets.extend(c);
        return Fill {
            tets,
            interior: None,
        };
    }
    let pts: Vec<DVec3> = (0..10)
        .filter(|&p| present[p])
        .map(|p| geo.pos[p])
        .collect();
    let centroid = pts.iter().sum::<DVec3>() / pts.len() as f64;
    let scale = pts.iter().map(|p| p.distance(centroid)).sum::<f64>() / pts.len() as f64;
    let c = cone(&facets, INTERIOR);
    let x = place_interior(geo.clone(), &c, centroid, scale);
    tets.extend(c);
    Fill {
        tets,
        interior: Some(x),
    }
}

/// Where to put the interior vertex of the cone `tets`: from `start` (the piece's centroid,
/// inside the convex piece), a compass search over the axes with steps from `scale / 4`
/// (model units) that keeps the best worst η', which keeps every volume positive.
fn place_interior(mut geo: Local, tets: &[[u8; 4]], start: DVec3, scale: f64) -> DVec3 {
    let i = usize::from(INTERIOR);
    let mut score = |x: DVec3| {
        geo.pos[i] = x;
        geo.score(tets)
    };
    let mut best = (start, score(start));
    let mut step = 0.25 * scale;
    for _ in 0..24 {
        let from = best.0;
        for d in COMPASS {
            let x = from + d * step;
            let s = score(x);
            if s > best.1 {
                best = (x, s);
            }
        }
        if best.0 == from {
            step *= 0.5;
        }
    }
    best.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::TET_EDGES;
    use std::collections::HashMap;

    /// The tet `p` with the mid-point of edge `e` at parameter `s[e]` along it.
    fn local(p: [DVec3; 4], s: [f64; 6]) -> Local {
        let mut pos = [DVec3::ZERO; 11];
        pos[..4].copy_from_slice(&p);
        for (e, [i, j]) in TET_EDGES.into_iter().enumerate() {
            pos[4 + e] = p[i] + (p[j] - p[i]) * s[e];
        }
        Local {
            pos,
            metric: [Metric::IDENTITY; 11],
            aspect: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0],
        }
    }

    /// Every combination of diagonal corners for the two-marked faces of `mask`.
    fn diagonal_choices(mask: u8) -> Vec<[Option<u8>; 4]> {
        let mut out = vec![[None; 4]];
        for f in 0..4 {
            let c = TET_FACES[f];
            let marked: Vec<bool> = (0..3)
                .map(|e| mask & (1 << EDGE[c[e]][c[(e + 1) % 3]]) != 0)
                .collect();
            if marked.iter().filter(|m| **m).count() != 2 {
                continue;
            }
            let r = (0..3).find(|&e| !marked[(e + 1) % 3]).unwrap();
            let options = [c[(r + 1) % 3] as u8, c[(r + 2) % 3] as u8];
            out = out
                .into_iter()
                .flat_map(|d| {
                    options.map(|o| {
                        let mut d = d;
                        d[f] = Some(o);
                        d
                    })
                })
                .collect();
        }
        out
    }

    /// Assert `fill` tiles the tet with the given subdivided faces; returns the tet count.
    fn assert_tiles(mask: u8, diag: [Option<u8>; 4], geo: &Local, fill: &Fill, what: &str) {
        let pos = |p: u8| match p {
            INTERIOR => fill.interior.unwrap(),
            _ => geo.pos[usize::from(p)],
        };
        let vol: f64 = signed_volume([0, 1, 2, 3].map(|i| geo.pos[i]));
        let mut sum = 0.0;
        let mut open: HashMap<[u8; 3], i32> = HashMap::new();
        let mut orient = |t: [u8; 3], k: i32| {
            let mut key = t;
            // Canonical rotation keeps orientation; the reverse is the opposite key.
            let r = (0..3).min_by_key(|&i| t[i]).unwrap();
            key = [key[r], key[(r + 1) % 3], key[(r + 2) % 3]];
            *open.entry(key).or_insert(0) += k;
        };
        for t in &fill.tets {
            let v = signed_volume(t.map(pos));
            assert!(v > 1e-6 * vol, "{what}: tet {t:?} volume {v}");
            sum += v;
            for f in TET_FACES {
                orient(f.map(|i| t[i]), 1);
            }
        }
        for t in faces(mask, diag).into_iter().flatten() {
            orient(t, -1);
        }
        assert!(
            (sum - vol).abs() < 1e-12 * vol,
            "{what}: volume {sum} vs {vol}"
        );
        // Each inner face cancels with its reverse; the boundary is exactly the faces'.
        let mut left: Vec<([u8; 3], i32)> = open.into_iter().filter(|(_, k)| *k != 0).collect();
        left.sort_unstable();
        let unmatched: Vec<_> = left
            .iter()
            .filter(|(t, k)| {
                let rev = [t[0], t[2], t[1]];
                let r = (0..3).min_by_key(|&i| rev[i]).unwrap();
                let rev = [rev[r], rev[(r + 1) % 3], rev[(r + 2) % 3]];
                !(*k == 1 && left.contains(&(rev, 1)))
            })
            .collect();
        assert!(
            unmatched.is_empty(),
            "{what}: not conforming: {unmatched:?}"
        );
    }

    fn geometries() -> Vec<Local> {
        let reg = [
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(1.0, -1.0, -1.0),
            DVec3::new(-1.0, 1.0, -1.0),
            DVec3::new(-1.0, -1.0, 1.0),
        ];
        let flatish = [
            DVec3::ZERO,
            DVec3::new(3.0, 0.0, 0.0),
            DVec3::new(0.4, 1.0, 0.0),
            DVec3::new(0.9, 0.3, 0.2),
        ];
        let mut out = Vec::new();
        for p in [reg, flatish] {
            let p = if signed_volume(p) > 0.0 {
                p
            } else {
                [p[0], p[2], p[1], p[3]]
            };
            out.push(local(p, [0.5; 6]));
            out.push(local(p, [0.2, 0.7, 0.45, 0.9, 0.33, 0.6]));
        }
        out
    }

    #[test]
    fn every_pattern_with_every_diagonal_choice_tiles_the_tet() {
        let (mut combos, mut interior) = (0, 0);
        let mut classes: HashMap<u32, usize> = HashMap::new();
        let mut per_geometry = vec![0; geometries().len()];
        for (gi, geo) in geometries().into_iter().enumerate() {
            for mask in 0..64u8 {
                for diag in diagonal_choices(mask) {
                    let f = fill_tet(mask, diag, &geo);
                    assert_tiles(mask, diag, &geo, &f, &format!("{mask:06b} {diag:?}"));
                    combos += 1;
                    if f.interior.is_some() {
                        interior += 1;
                        // No fill on the tet's own points exists: the interior vertex is needed.
                        *classes.entry(mask.count_ones()).or_insert(0) += 1;
                        per_geometry[gi] += usize::from(mask.count_ones() == 4);
                    }
                }
            }
        }
        // Every pattern with every diagonal choice of its two-marked faces: 239 per geometry.
        let n = geometries().len();
        assert_eq!(combos, 239 * n);
        // An interior vertex only in twisted configurations, exhaustively shown unfillable:
        // the 3-edge star (4 corners × 2 senses of turn, in every geometry) and the 4-edge
        // cycle (3 cycles × 2 senses; with mid-points at 1/2 the cycle's four mid-points are
        // coplanar and both senses need one, with uneven mid-points one sense can be filled).
        assert_eq!(classes.get(&3), Some(&(8 * n)), "{classes:?}");
        assert_eq!(classes.len(), 2, "{classes:?}");
        assert!(
            per_geometry.iter().all(|k| (3..=6).contains(k)),
            "{per_geometry:?}"
        );
        assert_eq!(interior, classes.values().sum::<usize>());
    }
}
