//! Slit faces: embedded model faces whose mesh is cut in two (seed §4.3, the parachute
//! canopy), so that a field may be discontinuous across them.
//!
//! An embedded face is held in one of two ways (ARCHITECTURE, "Embedded faces"):
//! - *shared*: interface triangles, each a face of two tets, one on each side (DESIGN §3);
//! - *slit*: every vertex strictly inside the face (classified on the face itself) has two
//!   copies at the same position, one used only by the tets on each side, and each
//!   triangle on the face is a face of exactly one tet. The face's rim (vertices on its
//!   bounding model edges and vertices) stays shared, as the canopy's rim.
//!
//! A triangle's side is not stored: it is the side of its one tet. Within the mesh, two
//! sides are compared through the *away normal* of a vertex on a slit face
//! ([`Mesh::slit_away_normal`]): the area-weighted normal of its triangles on the face, each
//! oriented away from its tet, into the slit. A tet lies on a vertex's side when its centroid
//! is on the other side of the vertex's tangent plane from the away normal. Which copy is
//! which side relative to the CAD face's normal needs the model
//! ([`crate::slit::side_of_vertex`]).
//!
//! The mesh keeps the set of its slit faces ([`Mesh::slit_faces`]) so that every cavity can
//! refuse to join the sides in O(1) per vertex; [`Mesh::update_slit_faces`] derives it from
//! the topology and the triangles, and [`Mesh::check`] verifies it.

use super::{Mesh, TetId, TriId, VertId};
use glam::DVec3;

impl Mesh {
    /// Tags of the model faces whose mesh is slit, in increasing order.
    pub fn slit_faces(&self) -> &[i32] {
        &self.slit_faces
    }

    /// Whether model face `tag` is slit. O(log of the number of slit faces).
    #[inline]
    pub fn is_slit_face(&self, tag: i32) -> bool {
        !self.slit_faces.is_empty() && self.slit_faces.binary_search(&tag).is_ok()
    }

    /// Faces that the topology records as embedded in a region (bounding none of it), in
    /// increasing tag order.
    pub fn embedded_faces(&self) -> Vec<i32> {
        let mut out: Vec<i32> = self
            .topology
            .of_dim(3)
            .iter()
            .flat_map(|r| r.embedded.iter())
            .filter(|e| e.dim == 2)
            .map(|e| e.tag)
            .collect();
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Recompute [`Mesh::slit_faces`]: the embedded faces ([`Mesh::embedded_faces`]) with a
    /// triangle that is a face of exactly one tet. Call after the topology or the triangles
    /// were replaced wholesale (reading, classification, splitting). O(triangles × local).
    pub fn update_slit_faces(&mut self) {
        let embedded = self.embedded_faces();
        let mut slit: Vec<i32> = Vec::new();
        if !embedded.is_empty() {
            for f in self.tris() {
                let tag = self.tri_face(f);
                if embedded.binary_search(&tag).is_ok()
                    && !slit.contains(&tag)
                    && self.tri_tets(f).len() == 1
                {
                    slit.push(tag);
                }
            }
        }
        slit.sort_unstable();
        self.slit_faces = slit;
    }

    /// Set the slit faces directly (sorted and deduplicated here). For builders that know
    /// them; [`Mesh::check`] reports a set that disagrees with the triangles.
    pub fn set_slit_faces(&mut self, mut tags: Vec<i32>) {
        tags.sort_unstable();
        tags.dedup();
        self.slit_faces = tags;
    }

    /// The tets having triangle `f` as a face (one on a boundary or slit face, two on an
    /// interface), in increasing id order. O(adjacency of its first vertex).
    pub fn tri_tets(&self, f: TriId) -> Vec<TetId> {
        let [a, b, c] = self.tri(f);
        let mut out: Vec<TetId> = self
            .vert_tets(a)
            .iter()
            .copied()
            .filter(|t| {
                let tv = self.tet(*t);
                tv.contains(&b) && tv.contains(&c)
            })
            .collect();
        out.sort_unstable();
        out
    }

    /// The slit face `v` lies strictly inside (is classified on), if any.
    #[inline]
    pub fn slit_face_of(&self, v: VertId) -> Option<i32> {
        if self.slit_faces.is_empty() {
            return None;
        }
        self.vert_class(v)
            .filter(|e| e.dim == 2 && self.is_slit_face(e.tag))
            .map(|e| e.tag)
    }

    /// The normal of triangle `f` oriented away from tet `t` (which has it as a face), of
    /// length twice its area, model units²; zero if `t` does not hold it.
    pub fn tri_normal_away_from(&self, f: TriId, t: TetId) -> DVec3 {
        let fv = self.tri(f);
        let Some(apex) = self.tet(t).into_iter().find(|v| !fv.contains(v)) else {
            return DVec3::ZERO;
        };
        let p = fv.map(|v| self.coord(v));
        let n = (p[1] - p[0]).cross(p[2] - p[0]);
        if n.dot(self.coord(apex) - p[0]) > 0.0 {
            -n
        } else {
            n
        }
    }

    /// The away normal of `v` on its slit face (see the module documentation): the unit sum
    /// of the normals of its triangles on that face, each oriented away from its tet. None
    /// when `v` is not inside a slit face or the normals cancel (a vertex whose triangles
    /// lie on both sides, which [`Mesh::check`] reports). O(local).
    pub fn slit_away_normal(&self, v: VertId) -> Option<DVec3> {
        let face = self.slit_face_of(v)?;
        let mut n = DVec3::ZERO;
        for f in self.vert_tris(v) {
            if self.tri_face(*f) != face {
                continue;
            }
            if let Some(t) = self.tri_tets(*f).first() {
                n += self.tri_normal_away_from(*f, *t);
            }
        }
        let len = n.length();
        (len > 0.0 && len.is_finite()).then(|| n / len)
    }

    /// Whether tet `t` lies on the side of `v` (a vertex of it inside a slit face with away
    /// normal `away`): its centroid is strictly behind `v`'s tangent plane. Physical
    /// positions `p` of the tet's vertices are given so that a cavity can ask before it moves
    /// anything.
    pub fn on_side_of(x: DVec3, away: DVec3, p: [DVec3; 4]) -> bool {
        let c = (p[0] + p[1] + p[2] + p[3]) / 4.0;
        (c - x).dot(away) < 0.0
    }

    /// Whether `a` and `b` are the two copies of one vertex across a slit: at the same
    /// position, sharing no tet, both inside the same slit face, on opposite sides (their
    /// away normals opposed). O(local).
    pub fn are_slit_copies(&self, a: VertId, b: VertId) -> bool {
        if a == b || self.coord(a) != self.coord(b) {
            return false;
        }
        let (Some(fa), Some(fb)) = (self.slit_face_of(a), self.slit_face_of(b)) else {
            return false;
        };
        if fa != fb || self.has_edge(a, b) {
            return false;
        }
        match (self.slit_away_normal(a), self.slit_away_normal(b)) {
            (Some(na), Some(nb)) => na.dot(nb) < 0.0,
            _ => false,
        }
    }
}
