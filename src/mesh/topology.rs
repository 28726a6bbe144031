//! Derived edges and faces. The mesh stores only vertices and cells; edges and faces are
//! computed on demand by sorting keys, in O(T log T) time and O(T) memory for T tets.

use super::{Mesh, TetId, VertId};
use rayon::prelude::*;

/// Local vertex indices of the six edges of a tet.
pub const TET_EDGES: [[usize; 2]; 6] = [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]];

/// Local vertex indices of the four faces of a tet, face `i` opposite vertex `i`, each
/// ordered so that its right-hand normal points out of a positively oriented tet.
pub const TET_FACES: [[usize; 3]; 4] = [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]];

/// A mesh face (triangle) with the tets on its sides.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Face {
    /// Vertices in increasing id order.
    pub verts: [VertId; 3],
    /// Tets using the face: `tets[0]` always present; `tets[1]` for an interior face.
    pub tets: [Option<TetId>; 2],
    /// How many tets use the face; more than 2 is a non-conforming mesh ([`Mesh::check`]).
    pub uses: u32,
    /// Whether two users see the face with the same orientation (overlapping tets).
    pub same_side: bool,
}

/// Sort three vertex ids; returns them and whether the permutation was odd.
pub(crate) fn sort3(mut v: [VertId; 3]) -> ([VertId; 3], bool) {
    let mut odd = false;
    if v[0] > v[1] {
        v.swap(0, 1);
        odd = !odd;
    }
    if v[1] > v[2] {
        v.swap(1, 2);
        odd = !odd;
    }
    if v[0] > v[1] {
        v.swap(0, 1);
        odd = !odd;
    }
    (v, odd)
}

/// Key of an unordered vertex pair.
#[inline]
pub(crate) fn edge_key(a: VertId, b: VertId) -> u64 {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    ((lo.0 as u64) << 32) | hi.0 as u64
}

impl Mesh {
    /// All edges of live tets, each once as `[lo, hi]` with `lo < hi`, sorted: each found
    /// from its lower end ([`Mesh::upper_neighbours`]), vertices in parallel. Cost: O(T)
    /// time and no transient memory but the output (a sort of six keys per tet took 48 bytes
    /// a tet and O(T log T); [`Mesh::vert_neighbours`] filtered, which sorts both ends'
    /// sides, took 1.08 × this one's time on an `iso:0.025` adaptation).
    pub fn edges(&self) -> Vec<[VertId; 2]> {
        (0..self.vert_capacity())
            .into_par_iter()
            .map(VertId::from_idx)
            .filter(|v| self.is_vert_alive(*v))
            .flat_map_iter(|v| self.upper_neighbours(v).into_iter().map(move |w| [v, w]))
            .collect()
    }

    /// The vertices `w > v` sharing an edge with `v`, sorted: the edges whose lower end is
    /// `v`. O(local).
    pub fn upper_neighbours(&self, v: VertId) -> Vec<VertId> {
        // Sized at once, as `vert_neighbours` is (about half of a star's others are above).
        let star = self.vert_tets(v);
        let mut out: Vec<VertId> = Vec::with_capacity(2 * star.len());
        out.extend(star.iter().flat_map(|t| self.tet(*t)).filter(|w| *w > v));
        out.sort_unstable();
        out.dedup();
        out
    }

    /// The number of faces of live tets that only one tet holds (the boundary faces, and
    /// the two sides of a slit face each once): what `faces()` counts with one use, found
    /// from each tet's stars without building the face list (no transient memory). O(T).
    pub fn boundary_face_count(&self) -> usize {
        (0..self.tet_capacity())
            .into_par_iter()
            .map(TetId::from_idx)
            .filter(|t| self.is_tet_alive(*t))
            .map(|t| {
                let tv = self.tet(t);
                TET_FACES
                    .iter()
                    .filter(|f| {
                        let [a, b, c] = f.map(|i| tv[i]);
                        !self.vert_tets(a).iter().any(|u| {
                            *u != t && {
                                let uv = self.tet(*u);
                                uv.contains(&b) && uv.contains(&c)
                            }
                        })
                    })
                    .count()
            })
            .sum()
    }

    /// All faces of live tets, each once, sorted by vertex ids, with the tets on each side.
    /// Cost: O(T log T) time, about 80 bytes per tet transient memory.
    pub fn faces(&self) -> Vec<Face> {
        let mut uses: Vec<([VertId; 3], bool, TetId)> = self
            .tet_slots()
            .par_iter()
            .enumerate()
            .filter(|(_, t)| t[0].0 != u32::MAX)
            .flat_map_iter(|(i, t)| {
                TET_FACES.iter().map(move |f| {
                    let (key, odd) = sort3([t[f[0]], t[f[1]], t[f[2]]]);
                    (key, odd, TetId::from_idx(i))
                })
            })
            .collect();
        uses.par_sort_unstable_by_key(|u| (u.0, u.2));
        let mut out = Vec::with_capacity(uses.len() / 2 + 1);
        let mut i = 0;
        while i < uses.len() {
            let mut j = i + 1;
            while j < uses.len() && uses[j].0 == uses[i].0 {
                j += 1;
            }
            let same_side = (i + 1..j).any(|k| uses[k].1 == uses[i].1);
            out.push(Face {
                verts: uses[i].0,
                tets: [Some(uses[i].2), (j > i + 1).then(|| uses[i + 1].2)],
                uses: (j - i) as u32,
                same_side,
            });
            i = j;
        }
        out
    }

    /// The face of tet `t` whose sorted vertices are `key`, ordered outward from `t`;
    /// None if `t` has no such face.
    pub fn oriented_face(&self, t: TetId, key: [VertId; 3]) -> Option<[VertId; 3]> {
        let tv = self.tet(t);
        TET_FACES.iter().find_map(|lf| {
            let fv = [tv[lf[0]], tv[lf[1]], tv[lf[2]]];
            (sort3(fv).0 == key).then_some(fv)
        })
    }

    /// Faces used by exactly one tet (the boundary of the tet complex), oriented outward
    /// from their tet, with that tet. Cost as [`Mesh::faces`].
    pub fn open_faces(&self) -> Vec<([VertId; 3], TetId)> {
        self.open_faces_of(&self.faces())
    }

    /// [`Mesh::open_faces`] from a face list already computed by [`Mesh::faces`]. O(F).
    pub fn open_faces_of(&self, faces: &[Face]) -> Vec<([VertId; 3], TetId)> {
        faces
            .iter()
            .filter(|f| f.uses == 1)
            .filter_map(|f| {
                let t = f.tets[0]?;
                Some((self.oriented_face(t, f.verts)?, t))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures;
    use super::*;

    /// The edges by sorting six keys per live tet slot: an independent reference.
    fn edges_by_sort(m: &Mesh) -> Vec<[VertId; 2]> {
        let mut keys: Vec<u64> = m
            .tet_slots()
            .iter()
            .filter(|t| t[0].0 != u32::MAX)
            .flat_map(|t| TET_EDGES.iter().map(move |e| edge_key(t[e[0]], t[e[1]])))
            .collect();
        keys.sort_unstable();
        keys.dedup();
        keys.into_iter()
            .map(|k| [VertId((k >> 32) as u32), VertId(k as u32)])
            .collect()
    }

    #[test]
    fn kuhn_grid_counts_match_closed_form() {
        for n in 1..4usize {
            let m = fixtures::kuhn_grid(n);
            let e = 3 * n * (n + 1) * (n + 1) + 3 * n * n * (n + 1) + n * n * n;
            assert_eq!(m.edges().len(), e, "edges for n={n}");
            let faces = m.faces();
            let boundary = faces.iter().filter(|f| f.uses == 1).count();
            assert_eq!(boundary, 12 * n * n, "boundary faces for n={n}");
            assert!(faces.iter().all(|f| f.uses <= 2 && !f.same_side));
        }
    }

    #[test]
    fn edges_from_lower_ends_and_boundary_count_agree_with_the_lists() {
        // With dead slots (a tet removed and the mesh's free list holding it) and an open
        // face inside, where counting from the stars could go wrong.
        for n in 1..4usize {
            let mut m = fixtures::kuhn_grid(n);
            assert!(m.remove_tet(TetId::from_idx(0)));
            let mut from_lower: Vec<[VertId; 2]> = Vec::new();
            for i in 0..m.vert_capacity() {
                let v = VertId::from_idx(i);
                if m.is_vert_alive(v) {
                    let upper = m.upper_neighbours(v);
                    assert!(upper.windows(2).all(|w| w[0] < w[1]));
                    from_lower.extend(upper.iter().map(|w| [v, *w]));
                }
            }
            assert_eq!(from_lower, m.edges(), "n={n}");
            assert_eq!(from_lower, edges_by_sort(&m), "n={n}");
            let listed = m.faces().iter().filter(|f| f.uses == 1).count();
            assert_eq!(m.boundary_face_count(), listed, "n={n}");
            // The removed tet opened inner faces: some now count that did not.
            assert!(listed >= 12 * n * n - 2, "n={n}");
            assert_eq!(m.n_tets(), 6 * n * n * n - 1);
        }
    }

    #[test]
    fn open_faces_point_outward() {
        let m = fixtures::kuhn_cube();
        let centre = glam::DVec3::splat(0.5);
        for (f, _) in m.open_faces() {
            let p = f.map(|v| m.coord(v));
            let n = (p[1] - p[0]).cross(p[2] - p[0]);
            assert!(n.dot(p[0] - centre) > 0.0);
        }
    }
}
