//! Locality renumbering of a whole mesh: vertices along a 3D Hilbert curve through the mesh's
//! bounding box, then tets, triangles and segments by their lowest vertex. Neighbours in
//! space get nearby ids, so a solver reading the output walks memory in order, and the
//! connectivity arrays of binary outputs repeat byte patterns a compressor finds (zlib VTU:
//! the connectivity of a 1.1M-tet adapted cube shrinks from 9.5 to 5.1 MB, measured at
//! 4418df7).
//!
//! Only ids change: positions, classification, parameters, vertex order within each tet
//! (hence orientation), regions and faces are kept. The result depends on the mesh alone
//! (ties by old id), not on the thread count.

use super::compact::Compaction;
use super::{Mesh, SegId, TetId, TriId, VertId};
use rayon::prelude::*;

/// Bits per axis of the Hilbert index (3 × 21 = 63 bits of a `u64`).
const HILBERT_BITS: u32 = 21;

/// The index along the 3D Hilbert curve of the cell `x` of a 2^`bits`-per-axis grid
/// (Skilling, "Programming the Hilbert curve", 2004: axes to transpose, then interleaved).
/// Cells with consecutive indices share a face.
pub fn hilbert_index(x: [u32; 3], bits: u32) -> u64 {
    debug_assert!((1..=HILBERT_BITS).contains(&bits));
    let mut x = x;
    let m = 1u32 << (bits - 1);
    // Inverse undo.
    let mut q = m;
    while q > 1 {
        let p = q - 1;
        for i in 0..3 {
            if x[i] & q != 0 {
                x[0] ^= p;
            } else {
                let t = (x[0] ^ x[i]) & p;
                x[0] ^= t;
                x[i] ^= t;
            }
        }
        q >>= 1;
    }
    // Gray encode.
    x[1] ^= x[0];
    x[2] ^= x[1];
    let mut t = 0;
    let mut q = m;
    while q > 1 {
        if x[2] & q != 0 {
            t ^= q - 1;
        }
        q >>= 1;
    }
    for xi in &mut x {
        *xi ^= t;
    }
    let mut key = 0u64;
    for b in (0..bits).rev() {
        for xi in &x {
            key = (key << 1) | u64::from((xi >> b) & 1);
        }
    }
    key
}

/// `v` reordered: entry `k` becomes the old entry `order[k]`.
fn gather<T: Clone + Send + Sync>(v: &mut Vec<T>, order: &[usize]) {
    *v = order.par_iter().map(|&i| v[i].clone()).collect();
}

/// [`gather`] for lists, moved rather than cloned.
fn gather_lists<T>(v: &mut Vec<Vec<T>>, order: &[usize]) {
    let mut old = std::mem::take(v);
    *v = order.iter().map(|&i| std::mem::take(&mut old[i])).collect();
}

/// The old-to-new map of `order` (new id `k` holds old id `order[k]`).
fn inverse(order: &[usize]) -> Vec<usize> {
    let mut inv = vec![0; order.len()];
    for (k, &i) in order.iter().enumerate() {
        inv[i] = k;
    }
    inv
}

/// The order of `items` (each given by its vertices' new ids) by lowest vertex, then the
/// others in increasing order, then old id.
fn by_lowest_vertex<const N: usize>(items: &[[VertId; N]], new_vert: &[usize]) -> Vec<usize> {
    let mut keys: Vec<([u32; N], u32)> = items
        .par_iter()
        .enumerate()
        .map(|(i, vs)| {
            let mut k = vs.map(|v| new_vert[v.idx()] as u32);
            k.sort_unstable();
            (k, i as u32)
        })
        .collect();
    keys.par_sort_unstable();
    keys.into_iter().map(|(_, i)| i as usize).collect()
}

impl Mesh {
    /// Compact ([`Mesh::compact`]) and renumber for locality (module doc). Returns the map
    /// from the ids before the call to those after it; every id held before is invalid.
    pub fn reorder_for_locality(&mut self) -> Compaction {
        let dense = self.compact();
        let b = crate::fit::mesh_bbox(self);
        let (lo, hi) = (
            glam::DVec3::new(b[0], b[1], b[2]),
            glam::DVec3::new(b[3], b[4], b[5]),
        );
        let cells = f64::from((1u32 << HILBERT_BITS) - 1);
        let scale = (hi - lo).max_element();
        let cell = |p: glam::DVec3| -> [u32; 3] {
            if scale > 0.0 {
                ((p - lo) / scale * cells)
                    .to_array()
                    .map(|c| c.clamp(0.0, cells) as u32)
            } else {
                [0; 3]
            }
        };
        let mut vkeys: Vec<(u64, usize)> = self
            .coords
            .par_iter()
            .enumerate()
            .map(|(i, p)| (hilbert_index(cell(*p), HILBERT_BITS), i))
            .collect();
        vkeys.par_sort_unstable();
        let vorder: Vec<usize> = vkeys.into_iter().map(|(_, i)| i).collect();
        let new_vert = inverse(&vorder);
        let torder = by_lowest_vertex(&self.tet_verts, &new_vert);
        let forder = by_lowest_vertex(&self.tri_verts, &new_vert);
        let sorder = by_lowest_vertex(&self.seg_verts, &new_vert);
        let [new_vert, new_tet, new_tri, new_seg] =
            self.permute(&vorder, &torder, &forder, &sorder);
        // Old ids map through compaction, then through the permutation.
        fn chain<I: Copy>(
            dense: &[Option<I>],
            idx: impl Fn(I) -> usize,
            new: &[usize],
            from_idx: impl Fn(usize) -> I,
        ) -> Vec<Option<I>> {
            dense
                .iter()
                .map(|d| d.map(|i| from_idx(new[idx(i)])))
                .collect()
        }
        Compaction {
            verts: chain(&dense.verts, VertId::idx, &new_vert, VertId::from_idx),
            tets: chain(&dense.tets, TetId::idx, &new_tet, TetId::from_idx),
            tris: chain(&dense.tris, TriId::idx, &new_tri, TriId::from_idx),
            segs: chain(&dense.segs, SegId::idx, &new_seg, SegId::from_idx),
        }
    }

    /// Renumber a compact mesh: new vertex `k` is old vertex `vorder[k]`, and likewise for
    /// tets, triangles and segments. Every per-entity array and every id in the connectivity
    /// and adjacency follows; returns the old-to-new index maps (vertices, tets, triangles,
    /// segments).
    fn permute(
        &mut self,
        vorder: &[usize],
        torder: &[usize],
        forder: &[usize],
        sorder: &[usize],
    ) -> [Vec<usize>; 4] {
        let [new_vert, new_tet, new_tri, new_seg] = [vorder, torder, forder, sorder].map(inverse);
        gather(&mut self.coords, vorder);
        gather(&mut self.vert_class, vorder);
        gather(&mut self.vert_params, vorder);
        gather(&mut self.vert_alive, vorder);
        gather_lists(&mut self.vert_tets, vorder);
        gather_lists(&mut self.vert_tris, vorder);
        gather_lists(&mut self.vert_segs, vorder);
        gather(&mut self.vert_birth, vorder);
        gather(&mut self.vert_stamp, vorder);
        gather(&mut self.tet_verts, torder);
        gather(&mut self.tet_region, torder);
        gather(&mut self.tet_birth, torder);
        gather(&mut self.tri_verts, forder);
        gather(&mut self.tri_face, forder);
        gather(&mut self.seg_verts, sorder);
        gather(&mut self.seg_edge, sorder);
        let mv = |v: VertId| VertId::from_idx(new_vert[v.idx()]);
        self.tet_verts.par_iter_mut().for_each(|t| *t = t.map(mv));
        self.tri_verts.par_iter_mut().for_each(|t| *t = t.map(mv));
        self.seg_verts.par_iter_mut().for_each(|s| *s = s.map(mv));
        self.vert_tets.par_iter_mut().for_each(|list| {
            for t in list.iter_mut() {
                *t = TetId::from_idx(new_tet[t.idx()]);
            }
        });
        self.vert_tris.par_iter_mut().for_each(|list| {
            for f in list.iter_mut() {
                *f = TriId::from_idx(new_tri[f.idx()]);
            }
        });
        self.vert_segs.par_iter_mut().for_each(|list| {
            for s in list.iter_mut() {
                *s = SegId::from_idx(new_seg[s.idx()]);
            }
        });
        [new_vert, new_tet, new_tri, new_seg]
    }
}

/// Mean over tets of the spread of their vertex ids (largest minus smallest): a locality
/// measure, lower is better.
pub fn mean_tet_id_spread(mesh: &Mesh) -> f64 {
    let n = mesh.n_tets().max(1) as f64;
    mesh.tets()
        .map(|t| {
            let ids = mesh.tet(t).map(|v| v.idx());
            (ids.iter().max().unwrap() - ids.iter().min().unwrap()) as f64
        })
        .sum::<f64>()
        / n
}

#[cfg(test)]
mod tests {
    use super::super::fixtures;
    use super::*;

    #[test]
    fn consecutive_hilbert_cells_share_a_face() {
        for bits in 1..=3u32 {
            let n = 1u32 << bits;
            let mut cells: Vec<(u64, [u32; 3])> = Vec::new();
            for x in 0..n {
                for y in 0..n {
                    for z in 0..n {
                        cells.push((hilbert_index([x, y, z], bits), [x, y, z]));
                    }
                }
            }
            cells.sort_unstable();
            for (k, (key, _)) in cells.iter().enumerate() {
                assert_eq!(*key, k as u64, "a bijection onto 0..n³ ({bits} bits)");
            }
            for w in cells.windows(2) {
                let d: u32 = (0..3).map(|i| w[0].1[i].abs_diff(w[1].1[i])).sum();
                assert_eq!(d, 1, "{:?} then {:?} ({bits} bits)", w[0], w[1]);
            }
        }
    }

    #[test]
    fn reordering_keeps_the_mesh_and_improves_locality() {
        let mut m = fixtures::kuhn_grid(6);
        // Scramble the vertex ids first (a stride through them), so the fixture's own good
        // order is lost.
        let n = m.coords.len();
        let scramble: Vec<usize> = (0..n).map(|k| (k * 7919) % n).collect();
        assert_eq!(
            {
                let mut s = scramble.clone();
                s.sort_unstable();
                s
            },
            (0..n).collect::<Vec<_>>(),
            "the stride is a permutation"
        );
        let mut shuffled = m.clone();
        let same = |n: usize| (0..n).collect::<Vec<_>>();
        let (nt, nf, ns) = (m.tet_verts.len(), m.tri_verts.len(), m.seg_verts.len());
        shuffled.permute(&scramble, &same(nt), &same(nf), &same(ns));
        assert!(shuffled.check().is_empty());
        let before = mean_tet_id_spread(&shuffled);

        m = shuffled.clone();
        let volume = |m: &Mesh| -> f64 { m.tets().map(|t| m.tet_volume(t)).sum() };
        let v0 = volume(&m);
        let mut positions: Vec<[u64; 3]> = m
            .verts()
            .map(|v| m.coord(v).to_array().map(f64::to_bits))
            .collect();
        positions.sort_unstable();
        let c = m.reorder_for_locality();
        assert!(m.check().is_empty(), "{:?}", m.check().first());
        assert_eq!(m.n_tets(), shuffled.n_tets());
        assert_eq!(m.n_tris(), shuffled.n_tris());
        assert!((volume(&m) - v0).abs() < 1e-12, "orientation and tets kept");
        let mut after_pos: Vec<[u64; 3]> = m
            .verts()
            .map(|v| m.coord(v).to_array().map(f64::to_bits))
            .collect();
        after_pos.sort_unstable();
        assert_eq!(positions, after_pos);
        for t in shuffled.tets() {
            let nt = c.tets[t.idx()].expect("every tet kept");
            let want = shuffled.tet(t).map(|v| c.verts[v.idx()].unwrap());
            assert_eq!(m.tet(nt), want, "same vertices in the same order");
            assert_eq!(m.tet_region(nt), shuffled.tet_region(t));
        }
        for v in shuffled.verts() {
            let nv = c.verts[v.idx()].unwrap();
            assert_eq!(m.coord(nv), shuffled.coord(v));
            assert_eq!(m.vert_class(nv), shuffled.vert_class(v));
        }
        let after = mean_tet_id_spread(&m);
        assert!(
            after < 0.5 * before,
            "id spread per tet {before:.1} -> {after:.1}"
        );
        // Tets come in order of their lowest vertex.
        let lows: Vec<usize> = m
            .tets()
            .map(|t| m.tet(t).iter().map(|v| v.idx()).min().unwrap())
            .collect();
        assert!(lows.windows(2).all(|w| w[0] <= w[1]));
        // Deterministic: reordering again changes nothing.
        let again = m.clone();
        m.reorder_for_locality();
        assert_eq!(
            m.tets().map(|t| m.tet(t)).collect::<Vec<_>>(),
            again.tets().map(|t| again.tet(t)).collect::<Vec<_>>()
        );
    }
}
