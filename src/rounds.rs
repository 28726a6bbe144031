//! The work queue shared by the passes that work in rounds (coarsening, shape correction,
//! optimization): a round takes candidates from the front of a deque and puts back, at the
//! front and in their order, those it looked at but did not take, so a round costs what it
//! looks at and never the length of the queue.

use crate::mesh::{Mesh, VertId};
use std::collections::VecDeque;

/// Mark `v` and its neighbours (every vertex of its star) with `round` in `marks` (indexed
/// by vertex slot), as a round records the closed neighbourhoods it has taken. A neighbour
/// is written once per tet it shares with `v`, which costs less than collecting and sorting
/// them.
pub fn mark_closed_neighbourhood(mesh: &Mesh, v: VertId, marks: &mut [u32], round: u32) {
    for t in mesh.vert_tets(v) {
        for u in mesh.tet(*t) {
            marks[u.idx()] = round;
        }
    }
}

/// Put `items` back at the front of `queue`, in their order (the first of `items` becomes
/// the queue's first). O(items).
pub fn push_front<H>(queue: &mut VecDeque<H>, items: Vec<H>) {
    for h in items.into_iter().rev() {
        queue.push_front(h);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn items_go_back_ahead_of_the_queue_in_their_order() {
        let mut q: VecDeque<u32> = VecDeque::from(vec![5, 6]);
        push_front(&mut q, vec![1, 2, 3]);
        push_front(&mut q, vec![0]);
        assert_eq!(q, VecDeque::from(vec![0, 1, 2, 3, 5, 6]));
    }
}
