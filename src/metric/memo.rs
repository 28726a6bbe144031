//! A memo of a pure, costly metric function of a point and a metric: [`PointMemo`].
//!
//! The chordal bound ([`super::Chordal`]) at a new vertex's position costs a branch and bound
//! over the model's curved faces, each step a Newton foot and a trim classification in OCCT.
//! Snapping's repair and coarsening's relocation ask for it again and again at the same
//! points (a target is measured before each repair step, then moved to; a trial undone and
//! made again): on wing_fuselage under `--hausd auto`, 37 % of 180K calls repeated a position
//! already asked. The memo answers those from a table, exactly: an entry is used only when
//! its whole key (the point's and the metric's bits) matches, so what the function returns
//! does not depend on the memo, on the thread count, or on what was asked before.

use super::Metric;
use glam::DVec3;
use std::sync::Mutex;

/// Shards (each its own lock), so threads asking at once rarely wait on each other.
const SHARDS: usize = 16;
/// Entries per shard (a power of two); the table is direct-mapped, a new entry replacing
/// the one in its slot. 16 × 1024 entries of 120 bytes: about 2 MB.
const SLOTS: usize = 1024;

/// The bits of a point and a metric: a memo key.
type Key = [u64; 9];
/// One shard's slots: each empty or a key with its answer.
type Table = Vec<Option<(Key, Metric)>>;

/// A direct-mapped, sharded, thread-safe memo of `f(x, m)` for a pure `f` (the same
/// `(x, m)`, bit for bit, always gives the same value). Holds at most
/// `SHARDS × SLOTS` (16,384) answers.
pub struct PointMemo {
    shards: Vec<Mutex<Table>>,
}

impl Default for PointMemo {
    fn default() -> Self {
        PointMemo::new()
    }
}

impl std::fmt::Debug for PointMemo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("PointMemo")
    }
}

impl PointMemo {
    /// An empty memo.
    pub fn new() -> PointMemo {
        PointMemo {
            shards: (0..SHARDS).map(|_| Mutex::new(vec![None; SLOTS])).collect(),
        }
    }

    /// `f(x, m)`, from the memo when this `(x, m)` is in it, else computed (outside any
    /// lock) and remembered.
    pub fn get_or(&self, x: DVec3, m: Metric, f: impl FnOnce(DVec3, Metric) -> Metric) -> Metric {
        let key = key_of(x, &m);
        let h = hash(&key);
        let shard = &self.shards[(h as usize) % SHARDS];
        let slot = ((h >> 32) as usize) % SLOTS;
        // A poisoned lock (a panic elsewhere while it was held) only loses the memo.
        if let Ok(table) = shard.lock() {
            if let Some((k, v)) = &table[slot] {
                if *k == key {
                    return *v;
                }
            }
        }
        let value = f(x, m);
        if let Ok(mut table) = shard.lock() {
            table[slot] = Some((key, value));
        }
        value
    }
}

fn key_of(x: DVec3, m: &Metric) -> Key {
    let mut k = [0u64; 9];
    k[0] = x.x.to_bits();
    k[1] = x.y.to_bits();
    k[2] = x.z.to_bits();
    for (i, c) in m.0.iter().enumerate() {
        k[3 + i] = c.to_bits();
    }
    k
}

/// A 64-bit mix of the key's words (splitmix64's finalizer over a running sum).
fn hash(k: &Key) -> u64 {
    let mut h = 0x9e37_79b9_7f4a_7c15u64;
    for w in k {
        h = (h ^ w).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        h ^= h >> 31;
    }
    h ^= h >> 30;
    h = h.wrapping_mul(0x94d0_49bb_1331_11eb);
    h ^ (h >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    fn f(x: DVec3, m: Metric) -> Metric {
        let mut out = m;
        out.0[0] += x.x + 2.0 * x.y + 3.0 * x.z;
        out
    }

    #[test]
    fn answers_as_the_function_and_computes_a_repeated_point_once() {
        let memo = PointMemo::new();
        let calls = AtomicUsize::new(0);
        let counted = |x: DVec3, m: Metric| {
            calls.fetch_add(1, Ordering::Relaxed);
            f(x, m)
        };
        let m = Metric::IDENTITY;
        let pts: Vec<DVec3> = (0..100).map(|i| DVec3::new(i as f64, 0.5, -1.0)).collect();
        for p in &pts {
            assert_eq!(memo.get_or(*p, m, counted), f(*p, m));
        }
        assert_eq!(calls.load(Ordering::Relaxed), 100);
        for p in &pts {
            assert_eq!(memo.get_or(*p, m, counted), f(*p, m));
        }
        // Direct-mapped: two of 100 keys may share a slot, but most are answered.
        assert!(calls.load(Ordering::Relaxed) < 110);
    }

    #[test]
    fn a_key_differing_in_one_bit_is_not_taken_for_another() {
        let memo = PointMemo::new();
        let x = DVec3::new(1.0, 2.0, 3.0);
        let m = Metric::IDENTITY;
        memo.get_or(x, m, f);
        let y = DVec3::new(f64::from_bits(1.0f64.to_bits() + 1), 2.0, 3.0);
        assert_eq!(memo.get_or(y, m, f), f(y, m));
        let mut m2 = m;
        m2.0[5] = f64::from_bits(m2.0[5].to_bits() + 1);
        assert_eq!(memo.get_or(x, m2, f), f(x, m2));
        // A value the memo could not hold must still be the function's.
        assert_eq!(memo.get_or(x, m, |_, _| Metric::IDENTITY), f(x, m));
    }
}
