//! Face subdivision (seed Fig. 8, Fig. 28a): each triangle with marked edges is split by
//! itself, so the two tets on a face, and the boundary triangle on it, always agree.
//!
//! One marked edge: two triangles from its mid-point. Two: the corner triangle at their
//! common vertex and the remaining quadrilateral cut by its shorter diagonal in metric space
//! ([`diagonal_corner`]). Three: the mid-point triangle and the three corner triangles.

/// Relative difference below which two metric lengths count as equal, so that a tie is broken
/// by vertex ids (or quality) rather than by round-off.
pub(super) const TIE: f64 = 1e-9;

/// Whether `a` is shorter than `b` beyond round-off ([`TIE`]).
pub(super) fn clearly_shorter(a: f64, b: f64) -> bool {
    a < b * (1.0 - TIE)
}

/// Of the two diagonals of a face's quadrilateral, the one to keep: the face has corners
/// `i, j, k` with edges `ij` and `ik` marked; `to_k` is the metric length of the diagonal from
/// the mid-point of `ij` to `k`, `to_j` that from the mid-point of `ik` to `j`. Returns the
/// corner the kept diagonal ends at: the shorter one, on a tie the corner with the smaller id.
/// Depends on the face alone, not on the tet asking.
pub(super) fn diagonal_corner<P: Copy + Ord>(j: P, k: P, to_j: f64, to_k: f64) -> P {
    if clearly_shorter(to_j, to_k) {
        j
    } else if clearly_shorter(to_k, to_j) {
        k
    } else {
        j.min(k)
    }
}

/// The sub-triangles of the oriented triangle `c`, keeping its orientation. `mids[e]` is the
/// mid-point of edge `e` (`(c0,c1)`, `(c1,c2)`, `(c2,c0)`) if it is marked; with two marked
/// edges, `diagonal` is the corner the quadrilateral's diagonal ends at ([`diagonal_corner`]),
/// and must be one of the two corners off their common vertex.
pub(super) fn split_triangle<P: Copy + PartialEq>(
    c: [P; 3],
    mids: [Option<P>; 3],
    diagonal: Option<P>,
) -> Vec<[P; 3]> {
    let n = mids.iter().filter(|m| m.is_some()).count();
    // Rotate (an even permutation: orientation kept) to the case's canonical position.
    let rot = |r: usize| (c[r], c[(r + 1) % 3], c[(r + 2) % 3]);
    match n {
        0 => vec![c],
        1 => {
            let r = (0..3).find(|&e| mids[e].is_some()).unwrap_or(0);
            let (i, j, k) = rot(r);
            let Some(m) = mids[r] else { unreachable!() };
            vec![[i, m, k], [m, j, k]]
        }
        2 => {
            // The unmarked edge is (j, k); i is the common corner of the marked ones.
            let r = (0..3).find(|&e| mids[(e + 1) % 3].is_none()).unwrap_or(0);
            let (i, j, k) = rot(r);
            let (Some(mij), Some(mki)) = (mids[r], mids[(r + 2) % 3]) else {
                unreachable!()
            };
            if diagonal == Some(k) {
                vec![[i, mij, mki], [mij, j, k], [mij, k, mki]]
            } else {
                debug_assert!(diagonal == Some(j));
                vec![[i, mij, mki], [mij, j, mki], [j, k, mki]]
            }
        }
        _ => {
            let (Some(m01), Some(m12), Some(m20)) = (mids[0], mids[1], mids[2]) else {
                unreachable!()
            };
            vec![
                [c[0], m01, m20],
                [m01, c[1], m12],
                [m20, m12, c[2]],
                [m01, m12, m20],
            ]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_marking_and_diagonal_keeps_the_area_and_orientation() {
        use glam::DVec2;
        // Points 0-2 corners, 3-5 mid-points of edges 01, 12, 20 at uneven positions.
        let p = [
            DVec2::new(0.0, 0.0),
            DVec2::new(1.0, 0.1),
            DVec2::new(0.3, 0.9),
        ];
        let mut pts = p.to_vec();
        for (e, s) in [0.3, 0.55, 0.7].into_iter().enumerate() {
            pts.push(p[e] + (p[(e + 1) % 3] - p[e]) * s);
        }
        let area = |t: [usize; 3]| (pts[t[1]] - pts[t[0]]).perp_dot(pts[t[2]] - pts[t[0]]) / 2.0;
        let whole = area([0, 1, 2]);
        for mask in 0..8u32 {
            let mids: [Option<usize>; 3] =
                std::array::from_fn(|e| (mask & (1 << e) != 0).then_some(3 + e));
            let choices: Vec<Option<usize>> = if mask.count_ones() == 2 {
                // The corners off the marked edges' common vertex.
                let r = (0..3).find(|&e| mids[(e + 1) % 3].is_none()).unwrap();
                vec![Some((r + 1) % 3), Some((r + 2) % 3)]
            } else {
                vec![None]
            };
            for d in choices {
                let tris = split_triangle([0, 1, 2], mids, d);
                assert_eq!(tris.len(), 1 + mask.count_ones() as usize);
                assert!(tris.iter().all(|t| area(*t) > 0.0), "{mask:03b} {d:?}");
                let sum: f64 = tris.iter().map(|t| area(*t)).sum();
                assert!((sum - whole).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn the_shorter_diagonal_wins_and_ties_go_to_the_smaller_id() {
        assert_eq!(diagonal_corner(5, 3, 1.0, 2.0), 5);
        assert_eq!(diagonal_corner(5, 3, 2.0, 1.0), 3);
        assert_eq!(diagonal_corner(5, 3, 1.0, 1.0 + 1e-13), 3);
        assert_eq!(diagonal_corner(2, 3, 1.0 + 1e-13, 1.0), 2);
    }
}
