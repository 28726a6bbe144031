//! An exact undo log of the mesh's primitive changes (cavity trials).
//!
//! While a journal is open ([`Mesh::open_journal`]), every primitive change (a vertex, tet,
//! triangle or segment added or removed, a tet renewed, a vertex moved or reclassified)
//! records what it overwrote. [`Mesh::roll_back`] replays those records backwards and gives
//! back the mesh exactly as it was: the same cells in the same slots, with the same births,
//! the same free lists, the same order of every vertex's adjacency lists and the same star
//! stamps. Only the clock is not wound back, so births stay unique and every comparison of
//! births and stamps orders them as before. A trial that is applied and rolled back leaves
//! no trace, so whatever follows it does not depend on whether it was tried (a compound
//! tried for nothing does not reshuffle slots, and memories keyed by star stamps survive it).
//!
//! Journals are taken back last-in first-out: a journal is rolled back only on the mesh as
//! its changes left it, after every later journal was rolled back or dropped. Dropping a
//! journal keeps its changes.
//!
//! Journals nest: a journal opened while another is open records into it too, so that a
//! trial made of trials (a split whose new vertex snapping then places, repairing around it
//! by cavities each tried undoably) can be taken back whole. Closing an inner journal
//! leaves its changes in the outer one; rolling the inner back takes them out of it again.

use super::{Mesh, Params, SegId, TetId, TriId, VertId, DEAD};
use cadapt_geometry::GeomEntity;
use glam::DVec3;

/// One primitive change, with what it overwrote.
#[derive(Clone, Debug)]
pub(super) enum Change {
    /// A vertex was added in slot `i`: a new slot when `fresh`, else a free slot whose dead
    /// values were these.
    VertAdded {
        i: u32,
        fresh: bool,
        old: (DVec3, Params, u64, u64),
    },
    /// Vertex `i` was removed; it was classified on `class`.
    VertRemoved { i: u32, class: Option<GeomEntity> },
    /// Vertex `i` was moved from `old`.
    Moved { i: u32, old: DVec3 },
    /// Vertex `i` was reclassified from `class`, `params`.
    Reclassified {
        i: u32,
        class: Option<GeomEntity>,
        params: Params,
    },
    /// A tet was added in slot `i` (fresh or reused, whose dead region and birth were
    /// `region`, `birth`); its vertices' star stamps were `stamps`.
    TetAdded {
        i: u32,
        fresh: bool,
        region: i32,
        birth: u64,
        stamps: [u64; 4],
    },
    /// Tet `i` over `verts` was removed; it sat at `positions` in its vertices' tet lists,
    /// whose star stamps were `stamps`.
    TetRemoved {
        i: u32,
        verts: [VertId; 4],
        positions: [u32; 4],
        stamps: [u64; 4],
    },
    /// Tet `i` was renewed in place from birth `birth`, its vertices' stamps from `stamps`.
    TetRenewed {
        i: u32,
        birth: u64,
        stamps: [u64; 4],
    },
    /// A triangle was added in slot `i`.
    TriAdded { i: u32, fresh: bool, face: i32 },
    /// Triangle `i` over `verts` was removed from `positions` of its vertices' lists.
    TriRemoved {
        i: u32,
        verts: [VertId; 3],
        positions: [u32; 3],
    },
    /// A segment was added in slot `i`.
    SegAdded { i: u32, fresh: bool, edge: i32 },
    /// Segment `i` over `verts` was removed from `positions` of its vertices' lists.
    SegRemoved {
        i: u32,
        verts: [VertId; 2],
        positions: [u32; 2],
    },
}

/// The changes made while a journal was open, to take back with [`Mesh::roll_back`].
#[derive(Clone, Debug, Default)]
pub struct Journal {
    pub(super) changes: Vec<Change>,
    /// How many journals were open around it when it was closed: it may be rolled back only
    /// while exactly those are open.
    pub(super) depth: usize,
}

/// The records of the open journals, nested: one log of changes, outermost journal first,
/// with where each open journal starts in it. The mesh's and the metric field's journals
/// are both kept so (`T` their kind of change).
#[derive(Clone, Debug)]
pub(crate) struct NestedLog<T> {
    log: Option<Vec<T>>,
    marks: Vec<usize>,
}

impl<T> Default for NestedLog<T> {
    fn default() -> Self {
        NestedLog {
            log: None,
            marks: Vec::new(),
        }
    }
}

impl<T: Clone> NestedLog<T> {
    /// Whether a journal is open (changes are to be recorded).
    #[inline]
    pub(crate) fn is_open(&self) -> bool {
        self.log.is_some()
    }

    /// Record `c` in the open journals, if any.
    #[inline]
    pub(crate) fn push(&mut self, c: T) {
        if let Some(j) = self.log.as_mut() {
            j.push(c);
        }
    }

    /// Open a journal inside those already open.
    pub(crate) fn open(&mut self) {
        let at = self.log.get_or_insert_with(Vec::new).len();
        self.marks.push(at);
    }

    /// Close the innermost journal: its changes, and how many journals are still open
    /// around it (which keep them). Panics with `what` if none is open.
    pub(crate) fn close(&mut self, what: &str) -> (Vec<T>, usize) {
        let at = self
            .marks
            .pop()
            .unwrap_or_else(|| panic!("no {what} journal is open"));
        let depth = self.marks.len();
        let changes = if depth == 0 {
            self.log.take().unwrap_or_default()
        } else {
            self.log
                .as_ref()
                .map_or_else(Vec::new, |j| j[at..].to_vec())
        };
        (changes, depth)
    }

    /// Before a journal of `n` changes closed at `depth` is rolled back: it must be taken
    /// back inside the same open journals, whose last `n` changes are its own and go.
    pub(crate) fn take_back(&mut self, n: usize, depth: usize, what: &str) {
        assert_eq!(
            depth,
            self.marks.len(),
            "a {what} journal rolled back inside other journals than it was closed in"
        );
        if let Some(outer) = self.log.as_mut() {
            let keep = outer.len() - n;
            debug_assert!(keep >= *self.marks.last().unwrap_or(&0));
            outer.truncate(keep);
        }
    }
}

/// Undo [`super::detach`] of cell `x` from its vertices' lists: in reverse order, push it
/// back on each list and swap it into the position it had (skipped where it was missing).
fn reattach<I: Copy, const N: usize>(
    lists: &mut [Vec<I>],
    verts: [VertId; N],
    positions: [u32; N],
    x: I,
) {
    for k in (0..N).rev() {
        if positions[k] == u32::MAX {
            continue;
        }
        let list = &mut lists[verts[k].idx()];
        list.push(x);
        let last = list.len() - 1;
        list.swap(positions[k] as usize, last);
    }
}

/// Undo the push of cell `x` onto each of its vertices' lists, in reverse order.
fn unpush_all<I: Copy + PartialEq + std::fmt::Debug, const N: usize>(
    lists: &mut [Vec<I>],
    verts: [VertId; N],
    x: I,
) {
    for v in verts.iter().rev() {
        unpush(&mut lists[v.idx()], x);
    }
}

/// Undo a `list.push(x)`.
fn unpush<I: Copy + PartialEq + std::fmt::Debug>(list: &mut Vec<I>, x: I) {
    let popped = list.pop();
    debug_assert_eq!(popped, Some(x), "journal rolled back out of order");
}

impl Mesh {
    /// Start recording every primitive change (see the module documentation), inside the
    /// journals already open, if any.
    pub fn open_journal(&mut self) {
        self.journal.open();
    }

    /// Stop recording into the innermost open journal and return what was recorded since
    /// its [`Mesh::open_journal`]. The journals around it keep those changes. Panics if no
    /// journal is open.
    pub fn close_journal(&mut self) -> Journal {
        let (changes, depth) = self.journal.close("mesh");
        Journal { changes, depth }
    }

    /// Record `c` if a journal is open.
    #[inline]
    pub(super) fn record(&mut self, c: impl FnOnce(&Mesh) -> Change) {
        if self.journal.is_open() {
            let change = c(self);
            self.journal.push(change);
        }
    }

    /// The current star stamps of `verts`.
    pub(super) fn stamps<const N: usize>(&self, verts: [VertId; N]) -> [u64; N] {
        verts.map(|v| self.vert_stamp[v.idx()])
    }

    /// Give `verts` back the star stamps [`Mesh::stamps`] read.
    fn restore_stamps<const N: usize>(&mut self, verts: [VertId; N], stamps: [u64; N]) {
        for (v, s) in verts.iter().zip(stamps) {
            self.vert_stamp[v.idx()] = s;
        }
    }

    /// Everything the mesh stores (slots, births, free lists, adjacency order, stamps) as
    /// text, all but the clock, which a roll-back does not wind back: for tests that a
    /// roll-back is exact.
    #[cfg(test)]
    pub(crate) fn exact_state(&self) -> String {
        let text = format!("{self:?}");
        let at = text
            .find(", clock: ")
            .expect("the mesh's Debug shows its clock");
        let end = at + 2 + text[at + 2..].find(',').expect("a field after the clock");
        format!("{}{}", &text[..at], &text[end..])
    }

    /// Take back every change of `journal`, newest first: the mesh is then exactly as it was
    /// when the journal was opened (slots, births, free lists, adjacency order, stamps),
    /// the clock excepted. Valid only on the mesh as the journal's changes left it (later
    /// journals rolled back first).
    pub fn roll_back(&mut self, journal: Journal) {
        self.journal
            .take_back(journal.changes.len(), journal.depth, "mesh");
        for c in journal.changes.into_iter().rev() {
            self.undo_change(c);
        }
    }

    fn undo_change(&mut self, c: Change) {
        match c {
            Change::VertAdded { i, fresh, old } => {
                let i = i as usize;
                self.n_verts -= 1;
                if fresh {
                    debug_assert_eq!(i + 1, self.coords.len(), "journal out of order");
                    self.coords.truncate(i);
                    self.vert_class.truncate(i);
                    self.vert_params.truncate(i);
                    self.vert_alive.truncate(i);
                    self.vert_tets.truncate(i);
                    self.vert_tris.truncate(i);
                    self.vert_segs.truncate(i);
                    self.vert_birth.truncate(i);
                    self.vert_stamp.truncate(i);
                } else {
                    let (x, params, birth, stamp) = old;
                    self.coords[i] = x;
                    self.vert_class[i] = None;
                    self.vert_params[i] = params;
                    self.vert_alive[i] = false;
                    self.vert_birth[i] = birth;
                    self.vert_stamp[i] = stamp;
                    self.free_verts.push(VertId::from_idx(i));
                }
            }
            Change::VertRemoved { i, class } => {
                unpush(&mut self.free_verts, VertId(i));
                self.vert_alive[i as usize] = true;
                self.vert_class[i as usize] = class;
                self.n_verts += 1;
            }
            Change::Moved { i, old } => self.coords[i as usize] = old,
            Change::Reclassified { i, class, params } => {
                self.vert_class[i as usize] = class;
                self.vert_params[i as usize] = params;
            }
            Change::TetAdded {
                i,
                fresh,
                region,
                birth,
                stamps,
            } => {
                let t = TetId(i);
                let verts = self.tet_verts[i as usize];
                unpush_all(&mut self.vert_tets, verts, t);
                self.restore_stamps(verts, stamps);
                self.n_tets -= 1;
                if fresh {
                    debug_assert_eq!(i as usize + 1, self.tet_verts.len(), "journal out of order");
                    self.tet_verts.truncate(i as usize);
                    self.tet_region.truncate(i as usize);
                    self.tet_birth.truncate(i as usize);
                } else {
                    self.tet_verts[i as usize] = [DEAD; 4];
                    self.tet_region[i as usize] = region;
                    self.tet_birth[i as usize] = birth;
                    self.free_tets.push(t);
                }
            }
            Change::TetRemoved {
                i,
                verts,
                positions,
                stamps,
            } => {
                let t = TetId(i);
                unpush(&mut self.free_tets, t);
                self.tet_verts[i as usize] = verts;
                reattach(&mut self.vert_tets, verts, positions, t);
                self.restore_stamps(verts, stamps);
                self.n_tets += 1;
            }
            Change::TetRenewed { i, birth, stamps } => {
                self.tet_birth[i as usize] = birth;
                self.restore_stamps(self.tet_verts[i as usize], stamps);
            }
            Change::TriAdded { i, fresh, face } => {
                let f = TriId(i);
                unpush_all(&mut self.vert_tris, self.tri_verts[i as usize], f);
                self.face_tris.remove(self.tri_face[i as usize]);
                self.n_tris -= 1;
                if fresh {
                    self.tri_verts.truncate(i as usize);
                    self.tri_face.truncate(i as usize);
                } else {
                    self.tri_verts[i as usize] = [DEAD; 3];
                    self.tri_face[i as usize] = face;
                    self.free_tris.push(f);
                }
            }
            Change::TriRemoved {
                i,
                verts,
                positions,
            } => {
                let f = TriId(i);
                unpush(&mut self.free_tris, f);
                self.tri_verts[i as usize] = verts;
                self.face_tris.add(self.tri_face[i as usize]);
                reattach(&mut self.vert_tris, verts, positions, f);
                self.n_tris += 1;
            }
            Change::SegAdded { i, fresh, edge } => {
                let s = SegId(i);
                unpush_all(&mut self.vert_segs, self.seg_verts[i as usize], s);
                self.edge_segs.remove(self.seg_edge[i as usize]);
                self.n_segs -= 1;
                if fresh {
                    self.seg_verts.truncate(i as usize);
                    self.seg_edge.truncate(i as usize);
                } else {
                    self.seg_verts[i as usize] = [DEAD; 2];
                    self.seg_edge[i as usize] = edge;
                    self.free_segs.push(s);
                }
            }
            Change::SegRemoved {
                i,
                verts,
                positions,
            } => {
                let s = SegId(i);
                unpush(&mut self.free_segs, s);
                self.seg_verts[i as usize] = verts;
                self.edge_segs.add(self.seg_edge[i as usize]);
                reattach(&mut self.vert_segs, verts, positions, s);
                self.n_segs += 1;
            }
        }
    }
}
