use super::{Mesh, SegId, TetId, TriId, VertId, DEAD};

/// Old-to-new id maps returned by [`Mesh::compact`]: entry `i` is the new id of old id `i`,
/// or None where slot `i` was dead. Every id held before the call is invalid after it and
/// must be mapped through these.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Compaction {
    /// Vertex map.
    pub verts: Vec<Option<VertId>>,
    /// Tet map.
    pub tets: Vec<Option<TetId>>,
    /// Triangle map.
    pub tris: Vec<Option<TriId>>,
    /// Segment map.
    pub segs: Vec<Option<SegId>>,
}

/// Keep the live entries of `v` (those with `alive[i]`), in order; returns the map.
fn squeeze<T, I>(v: &mut Vec<T>, alive: &[bool], mk: impl Fn(usize) -> I) -> Vec<Option<I>> {
    let mut map = Vec::with_capacity(alive.len());
    let mut next = 0;
    let mut i = 0;
    v.retain(|_| {
        let keep = alive[i];
        map.push(keep.then(|| mk(next)));
        next += keep as usize;
        i += 1;
        keep
    });
    map
}

impl Mesh {
    /// Renumber all entities densely, dropping dead slots and emptying the free lists. Live
    /// entities keep their relative order, so a mesh without dead slots is unchanged.
    /// O(V + T + adjacency). Invalidates every id held by the caller: map them through the
    /// returned [`Compaction`].
    pub fn compact(&mut self) -> Compaction {
        let va = self.vert_alive.clone();
        let ta: Vec<bool> = self.tet_verts.iter().map(|t| t[0] != DEAD).collect();
        let fa: Vec<bool> = self.tri_verts.iter().map(|t| t[0] != DEAD).collect();
        let sa: Vec<bool> = self.seg_verts.iter().map(|t| t[0] != DEAD).collect();

        let verts = squeeze(&mut self.coords, &va, VertId::from_idx);
        squeeze(&mut self.vert_class, &va, VertId::from_idx);
        squeeze(&mut self.vert_params, &va, VertId::from_idx);
        squeeze(&mut self.vert_tets, &va, VertId::from_idx);
        squeeze(&mut self.vert_tris, &va, VertId::from_idx);
        squeeze(&mut self.vert_segs, &va, VertId::from_idx);
        squeeze(&mut self.vert_birth, &va, VertId::from_idx);
        squeeze(&mut self.vert_stamp, &va, VertId::from_idx);
        squeeze(&mut self.vert_alive, &va, VertId::from_idx);
        let tets = squeeze(&mut self.tet_verts, &ta, TetId::from_idx);
        squeeze(&mut self.tet_region, &ta, TetId::from_idx);
        squeeze(&mut self.tet_birth, &ta, TetId::from_idx);
        let tris = squeeze(&mut self.tri_verts, &fa, TriId::from_idx);
        squeeze(&mut self.tri_face, &fa, TriId::from_idx);
        let segs = squeeze(&mut self.seg_verts, &sa, SegId::from_idx);
        squeeze(&mut self.seg_edge, &sa, SegId::from_idx);
        self.free_verts.clear();
        self.free_tets.clear();
        self.free_tris.clear();
        self.free_segs.clear();

        let mv = |v: VertId| verts[v.idx()].unwrap_or(DEAD);
        for t in &mut self.tet_verts {
            *t = t.map(mv);
        }
        for t in &mut self.tri_verts {
            *t = t.map(mv);
        }
        for s in &mut self.seg_verts {
            *s = s.map(mv);
        }
        for list in &mut self.vert_tets {
            for t in list.iter_mut() {
                *t = tets[t.idx()].unwrap_or(TetId(u32::MAX));
            }
        }
        for list in &mut self.vert_tris {
            for f in list.iter_mut() {
                *f = tris[f.idx()].unwrap_or(TriId(u32::MAX));
            }
        }
        for list in &mut self.vert_segs {
            for s in list.iter_mut() {
                *s = segs[s.idx()].unwrap_or(SegId(u32::MAX));
            }
        }
        Compaction {
            verts,
            tets,
            tris,
            segs,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures;
    use super::*;

    #[test]
    fn compaction_keeps_a_valid_mesh_and_maps_ids() {
        let mut m = fixtures::kuhn_grid(2);
        let n = m.n_tets();
        // Removing one tet leaves open faces without triangles, so only the structure
        // (maps, order, adjacency) is checked here, not the full invariants.
        let victim = TetId(5);
        let kept = m.tet(TetId(6));
        m.remove_tet(victim);
        let c = m.compact();
        assert_eq!(m.n_tets(), n - 1);
        assert_eq!(m.tet_capacity(), n - 1);
        assert_eq!(c.tets[victim.idx()], None);
        let t6 = c.tets[6].expect("tet 6 survives");
        assert_eq!(t6, TetId(5));
        assert_eq!(m.tet(t6), kept.map(|v| c.verts[v.idx()].unwrap()));
        for v in m.verts() {
            for t in m.vert_tets(v) {
                assert!(m.tet(*t).contains(&v));
            }
        }
    }
}
