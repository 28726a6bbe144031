//! Hash maps keyed by mesh ids: [`IdMap`], with a multiplicative hasher ([`IdHasher`]).
//!
//! The passes look up and remember candidates by vertex ids (refinement every edge and face
//! of every tet it touches, optimization and shape correction their refusals) from the
//! serial part of their rounds, where the std hasher's DoS resistance costs time and buys
//! nothing for keys the mesh makes. No pass iterates such a map where the order would show
//! in its result, so which hasher it uses changes no output.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// A multiplicative hasher (Fx's mixing step) for keys of a few integers.
#[derive(Clone, Copy, Debug, Default)]
pub struct IdHasher(u64);

impl Hasher for IdHasher {
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.write_u64(u64::from(*b));
        }
    }
    fn write_u32(&mut self, x: u32) {
        self.write_u64(u64::from(x));
    }
    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
    fn write_usize(&mut self, x: usize) {
        self.write_u64(x as u64);
    }
    fn finish(&self) -> u64 {
        self.0
    }
}

/// A hash map keyed by mesh ids (or small arrays of them), hashed by [`IdHasher`].
pub type IdMap<K, V> = HashMap<K, V, BuildHasherDefault<IdHasher>>;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::VertId;

    #[test]
    fn edge_keys_hash_apart_and_are_found() {
        let mut m: IdMap<[VertId; 2], usize> = IdMap::default();
        for i in 0..1000u32 {
            m.insert([VertId(i), VertId(i + 1)], i as usize);
        }
        for i in 0..1000u32 {
            assert_eq!(m.get(&[VertId(i), VertId(i + 1)]), Some(&(i as usize)));
        }
        assert_eq!(m.get(&[VertId(1), VertId(0)]), None);
        let h = |k: [u32; 2]| {
            let mut s = IdHasher::default();
            s.write_u32(k[0]);
            s.write_u32(k[1]);
            s.finish()
        };
        assert_ne!(h([1, 2]), h([2, 1]));
    }
}
