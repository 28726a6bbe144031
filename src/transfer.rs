//! Solution transfer: vertex fields of the mesh before adaptation carried onto the mesh
//! after it (issue 11's item 2).
//!
//! Every output vertex is located in the *input* mesh and given the linear interpolation of
//! the field in the input tet that contains it. A vertex at exactly the position of an input
//! vertex (one that did not move, or a collapse's survivor) keeps that vertex's values
//! bit for bit. Linear fields are therefore transferred exactly (to round-off), and a vertex
//! that moved is interpolated from the mesh before any move — the input mesh. This works
//! after the adaptation, without the cavities: the adaptation changes the mesh many times,
//! but interpolating through each intermediate mesh would only add the intermediate
//! interpolations' error.
//!
//! A boundary vertex snapped onto a curved wall may lie slightly outside the input mesh
//! (by up to the input's chord error). It gets the interpolation at the closest point of
//! the nearest input tet, and is counted in [`TransferReport::outside`] with its distance.
//!
//! Across a slit face (seed §4.3; see `mesh::slit`) the field may be discontinuous: an
//! output vertex inside a slit face takes its values from its own side only — the input
//! copy on that side, or an input tet on that side (one whose vertices inside the face have
//! away normals turned as the output vertex's). Every other vertex is off the face, inside
//! tets of one side, and needs no such care.
//!
//! Location uses a uniform grid over the input tets' bounding boxes (about one tet per
//! cell): O(1) expected per query inside the mesh; outside, rings of cells are searched
//! until no nearer tet can exist.

use crate::mesh::{Mesh, TetId, VertId};
use crate::solution::Field;
use glam::DVec3;
use rayon::prelude::*;
use std::collections::HashMap;

/// How the output vertices were found in the input mesh.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct TransferReport {
    /// Output vertices at exactly an input vertex's position: values copied.
    pub on_input_vertex: usize,
    /// Output vertices inside an input tet (barycentrics ≥ −1e-10): interpolated.
    pub inside: usize,
    /// Output vertices outside every input tet: interpolated at the nearest tet's closest
    /// point.
    pub outside: usize,
    /// The largest distance of an outside vertex from the input mesh, model units.
    pub max_outside_distance: f64,
}

/// Where a point was found in the input mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Location {
    /// At an input vertex's exact position.
    Vertex(VertId),
    /// In (or, `distance > 0`, nearest to) a tet, with barycentric weights summing to 1,
    /// each ≥ 0 up to round-off. `distance` in model units.
    Tet {
        /// The tet.
        tet: TetId,
        /// Weights of its four vertices, in [`Mesh::tet`] order.
        weights: [f64; 4],
        /// 0 inside; else the distance to the tet's closest point.
        distance: f64,
    },
}

/// Barycentrics below this count as inside (round-off on shared faces).
const INSIDE_TOL: f64 = 1e-10;

/// A point-location structure over a mesh's tets. Borrows the mesh; valid while it is
/// unchanged.
pub struct Locator<'a> {
    mesh: &'a Mesh,
    origin: DVec3,
    cell: f64,
    dims: [usize; 3],
    /// Tets per cell in compressed rows: `tets[start[c]..start[c + 1]]`.
    start: Vec<usize>,
    tets: Vec<TetId>,
    /// Input vertices at each exact position: one, or a slit's copies.
    vertex_at: HashMap<[u64; 3], Vec<VertId>>,
    /// Per tet touching a slit face: that face and the away normal of its vertex there.
    tet_sides: HashMap<TetId, Vec<(i32, DVec3)>>,
}

/// The side of a slit face a query point belongs to: the face's tag and the away normal
/// (unit, see `Mesh::slit_away_normal`) of the vertex being located.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlitSide {
    /// The slit face.
    pub face: i32,
    /// Unit away normal of the vertex on it.
    pub away: DVec3,
}

impl SlitSide {
    /// The side of vertex `v` of `mesh`, if it lies inside a slit face.
    pub fn of(mesh: &Mesh, v: VertId) -> Option<SlitSide> {
        let face = mesh.slit_face_of(v)?;
        let away = mesh.slit_away_normal(v)?;
        Some(SlitSide { face, away })
    }
}

fn key(x: DVec3) -> [u64; 3] {
    [x.x.to_bits(), x.y.to_bits(), x.z.to_bits()]
}

impl<'a> Locator<'a> {
    /// Build the grid over `mesh` (which must have tets): O(T) time and memory.
    pub fn new(mesh: &'a Mesh) -> Self {
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for v in mesh.verts() {
            lo = lo.min(mesh.coord(v));
            hi = hi.max(mesh.coord(v));
        }
        let ext = (hi - lo).max(DVec3::splat(1e-300));
        let n = mesh.n_tets().max(1) as f64;
        let cell = (ext.x * ext.y * ext.z / n)
            .cbrt()
            .max(ext.max_element() / 1024.0);
        let dims = [ext.x, ext.y, ext.z].map(|e| ((e / cell).ceil() as usize).clamp(1, 1024));
        let mut loc = Locator {
            mesh,
            origin: lo,
            cell,
            dims,
            start: Vec::new(),
            tets: Vec::new(),
            vertex_at: HashMap::new(),
            tet_sides: HashMap::new(),
        };
        for v in mesh.verts() {
            loc.vertex_at.entry(key(mesh.coord(v))).or_default().push(v);
            if let Some(side) = SlitSide::of(mesh, v) {
                for t in mesh.vert_tets(v) {
                    loc.tet_sides
                        .entry(*t)
                        .or_default()
                        .push((side.face, side.away));
                }
            }
        }
        let ncells = dims[0] * dims[1] * dims[2];
        let ranges: Vec<(TetId, [usize; 3], [usize; 3])> = mesh
            .tets()
            .map(|t| {
                let p = mesh.tet_points(t);
                let (a, b) = p
                    .iter()
                    .fold((p[0], p[0]), |(a, b), x| (a.min(*x), b.max(*x)));
                (t, loc.cell_of(a), loc.cell_of(b))
            })
            .collect();
        let mut count = vec![0usize; ncells + 1];
        for (_, a, b) in &ranges {
            loc.for_cells(*a, *b, |c| count[c + 1] += 1);
        }
        for i in 0..ncells {
            count[i + 1] += count[i];
        }
        let mut fill = count.clone();
        let mut tets = vec![TetId(0); count[ncells]];
        for (t, a, b) in &ranges {
            loc.for_cells(*a, *b, |c| {
                tets[fill[c]] = *t;
                fill[c] += 1;
            });
        }
        loc.start = count;
        loc.tets = tets;
        loc
    }

    fn cell_of(&self, x: DVec3) -> [usize; 3] {
        let r = (x - self.origin) / self.cell;
        [r.x, r.y, r.z]
            .iter()
            .zip(self.dims)
            .map(|(c, d)| (c.floor().max(0.0) as usize).min(d - 1))
            .collect::<Vec<_>>()
            .try_into()
            .unwrap_or([0; 3])
    }

    fn for_cells(&self, a: [usize; 3], b: [usize; 3], mut f: impl FnMut(usize)) {
        for k in a[2]..=b[2] {
            for j in a[1]..=b[1] {
                for i in a[0]..=b[0] {
                    f(i + self.dims[0] * (j + self.dims[1] * k));
                }
            }
        }
    }

    fn cell_tets(&self, c: usize) -> &[TetId] {
        &self.tets[self.start[c]..self.start[c + 1]]
    }

    /// Where `x` (physical) is in the mesh: an input vertex at exactly `x`, else a tet
    /// holding it, else the nearest tet.
    pub fn locate(&self, x: DVec3) -> Location {
        self.locate_on_side(x, None)
    }

    /// Whether tet `t` may hold a point on `side`: it touches that slit face only from the
    /// same side (away normals turned alike), or not at all.
    fn tet_allowed(&self, t: TetId, side: Option<SlitSide>) -> bool {
        let Some(s) = side else { return true };
        self.tet_sides.get(&t).is_none_or(|list| {
            list.iter()
                .filter(|(f, _)| *f == s.face)
                .all(|(_, n)| n.dot(s.away) > 0.0)
        })
    }

    /// [`Locator::locate`] for a point on one side of a slit face: only the input copy and
    /// the input tets of that side are candidates (`None`: every one).
    pub fn locate_on_side(&self, x: DVec3, side: Option<SlitSide>) -> Location {
        if let Some(vs) = self.vertex_at.get(&key(x)) {
            let same = vs
                .iter()
                .find(|v| match (side, SlitSide::of(self.mesh, **v)) {
                    (Some(s), Some(o)) => s.face == o.face && s.away.dot(o.away) > 0.0,
                    (Some(_), None) => false,
                    (None, _) => true,
                });
            if let Some(v) = same {
                return Location::Vertex(*v);
            }
        }
        let home = self.cell_of(x);
        let c = home[0] + self.dims[0] * (home[1] + self.dims[1] * home[2]);
        for t in self.cell_tets(c) {
            if !self.tet_allowed(*t, side) {
                continue;
            }
            let w = barycentric(self.mesh.tet_points(*t), x);
            if w.iter().all(|l| *l >= -INSIDE_TOL) {
                return Location::Tet {
                    tet: *t,
                    weights: w,
                    distance: 0.0,
                };
            }
        }
        self.nearest(x, home, side)
    }

    /// The nearest tet to `x` by rings of cells around `home`, among those allowed on
    /// `side`.
    fn nearest(&self, x: DVec3, home: [usize; 3], side: Option<SlitSide>) -> Location {
        let mut best: Option<(f64, TetId, DVec3)> = None;
        let max_ring = self.dims.iter().copied().max().unwrap_or(1);
        for ring in 0..=max_ring {
            // A tet in ring r is at least (r - 1) cells away from x.
            if let Some((d, _, _)) = best {
                if (ring as f64 - 1.0) * self.cell > d {
                    break;
                }
            }
            let lo = home.map(|h| h.saturating_sub(ring));
            let hi = [0, 1, 2].map(|k| (home[k] + ring).min(self.dims[k] - 1));
            self.for_cells(lo, hi, |c| {
                let on_shell = {
                    let i = c % self.dims[0];
                    let j = (c / self.dims[0]) % self.dims[1];
                    let k = c / (self.dims[0] * self.dims[1]);
                    [i, j, k]
                        .iter()
                        .zip(home)
                        .any(|(a, h)| a.abs_diff(h) == ring)
                };
                if !on_shell {
                    return;
                }
                for t in self.cell_tets(c) {
                    if !self.tet_allowed(*t, side) {
                        continue;
                    }
                    let p = closest_point_tet(self.mesh.tet_points(*t), x);
                    let d = (p - x).length();
                    if best.is_none_or(|(bd, bt, _)| d < bd || (d == bd && t.0 < bt.0)) {
                        best = Some((d, *t, p));
                    }
                }
            });
        }
        match best {
            Some((d, t, p)) => {
                let w = barycentric(self.mesh.tet_points(t), p).map(|l| l.max(0.0));
                let s: f64 = w.iter().sum();
                Location::Tet {
                    tet: t,
                    weights: w.map(|l| l / s),
                    distance: d,
                }
            }
            None => Location::Vertex(self.mesh.verts().next().unwrap_or(VertId(0))),
        }
    }
}

/// Barycentric coordinates of `x` in tet `p` (sum 1; negative outside).
pub fn barycentric(p: [DVec3; 4], x: DVec3) -> [f64; 4] {
    let (a, b, c) = (p[1] - p[0], p[2] - p[0], p[3] - p[0]);
    let det = a.dot(b.cross(c));
    let r = x - p[0];
    let l1 = r.dot(b.cross(c)) / det;
    let l2 = a.dot(r.cross(c)) / det;
    let l3 = a.dot(b.cross(r)) / det;
    [1.0 - l1 - l2 - l3, l1, l2, l3]
}

/// The closest point to `x` of the solid tet `p`.
fn closest_point_tet(p: [DVec3; 4], x: DVec3) -> DVec3 {
    if barycentric(p, x).iter().all(|l| *l >= 0.0) {
        return x;
    }
    [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]
        .iter()
        .map(|f| closest_point_triangle(x, p[f[0]], p[f[1]], p[f[2]]))
        .min_by(|a, b| {
            (*a - x)
                .length_squared()
                .total_cmp(&(*b - x).length_squared())
        })
        .unwrap_or(x)
}

/// The closest point to `x` of triangle `abc` (by its Voronoi regions).
fn closest_point_triangle(x: DVec3, a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    let (ab, ac, ax) = (b - a, c - a, x - a);
    let (d1, d2) = (ab.dot(ax), ac.dot(ax));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bx = x - b;
    let (d3, d4) = (ab.dot(bx), ac.dot(bx));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cx = x - c;
    let (d5, d6) = (ab.dot(cx), ac.dot(cx));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

/// `fields` (over `before`) carried onto `after`: each output field has the same name and
/// components, indexed by `after`'s vertex ids. A vertex of `after` inside a slit face is
/// located among `before`'s copy and tets of its own side only ([`Locator::locate_on_side`]).
pub fn transfer(before: &Mesh, fields: &[Field], after: &Mesh) -> (Vec<Field>, TransferReport) {
    let loc = Locator::new(before);
    let verts: Vec<VertId> = after.verts().collect();
    let places: Vec<Location> = verts
        .par_iter()
        .map(|v| loc.locate_on_side(after.coord(*v), SlitSide::of(after, *v)))
        .collect();
    let mut report = TransferReport::default();
    for p in &places {
        match p {
            Location::Vertex(_) => report.on_input_vertex += 1,
            Location::Tet { distance, .. } if *distance == 0.0 => report.inside += 1,
            Location::Tet { distance, .. } => {
                report.outside += 1;
                report.max_outside_distance = report.max_outside_distance.max(*distance);
            }
        }
    }
    let out = fields
        .iter()
        .map(|f| {
            let k = f.components;
            let mut values = vec![0.0; k * after.vert_capacity()];
            for (v, p) in verts.iter().zip(&places) {
                let dst = &mut values[k * v.idx()..k * (v.idx() + 1)];
                match p {
                    Location::Vertex(w) => dst.copy_from_slice(f.at(*w)),
                    Location::Tet { tet, weights, .. } => {
                        for (w, u) in weights.iter().zip(before.tet(*tet)) {
                            for (d, s) in dst.iter_mut().zip(f.at(u)) {
                                *d += w * s;
                            }
                        }
                    }
                }
            }
            Field {
                name: f.name.clone(),
                components: k,
                values,
            }
        })
        .collect();
    (out, report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures;

    #[test]
    fn points_inside_and_outside_are_found() {
        let m = fixtures::kuhn_grid(3);
        let loc = Locator::new(&m);
        let x = DVec3::new(0.31, 0.52, 0.77);
        match loc.locate(x) {
            Location::Tet {
                tet,
                weights,
                distance,
            } => {
                assert_eq!(distance, 0.0);
                let p = m.tet_points(tet);
                let back = (0..4).fold(DVec3::ZERO, |a, i| a + p[i] * weights[i]);
                assert!((back - x).length() < 1e-14);
            }
            other => panic!("{other:?}"),
        }
        match loc.locate(DVec3::new(1.25, 0.5, 0.5)) {
            Location::Tet { distance, .. } => assert!((distance - 0.25).abs() < 1e-12),
            other => panic!("{other:?}"),
        }
        let v = m.verts().nth(5).unwrap();
        assert_eq!(loc.locate(m.coord(v)), Location::Vertex(v));
    }

    #[test]
    fn a_linear_field_is_carried_exactly_onto_another_mesh() {
        let before = fixtures::kuhn_grid(3);
        let mut after = fixtures::kuhn_grid(5);
        // Move the second mesh's interior vertices off the first's, and push one boundary
        // vertex outside, as snapping onto a curved wall would.
        let verts: Vec<_> = after.verts().collect();
        for v in &verts {
            let x = after.coord(*v);
            if x.min_element() > 0.0 && x.max_element() < 1.0 {
                after.set_coord(*v, x + DVec3::new(0.013, -0.007, 0.011));
            }
        }
        let out_v = *verts
            .iter()
            .find(|v| {
                let x = after.coord(**v);
                x.z == 0.0 && x.x > 0.1 && x.x < 0.9 && x.y > 0.1 && x.y < 0.9
            })
            .unwrap();
        after.set_coord(out_v, after.coord(out_v) - DVec3::new(0.0, 0.0, 1e-3));
        let lin = |x: DVec3| 2.0 - 3.0 * x.x + 0.5 * x.y + 7.0 * x.z;
        let f = Field::sample("u", 2, &before, |x, out| {
            out[0] = lin(x);
            out[1] = -lin(x);
        });
        let (g, r) = transfer(&before, &[f], &after);
        assert_eq!(r.outside, 1, "{r:?}");
        assert!((r.max_outside_distance - 1e-3).abs() < 1e-12);
        assert!(r.on_input_vertex > 0 && r.inside > 0, "{r:?}");
        for v in after.verts() {
            if v == out_v {
                continue;
            }
            let want = lin(after.coord(v));
            assert!((g[0].at(v)[0] - want).abs() < 1e-12, "{v:?}");
            assert!((g[0].at(v)[1] + want).abs() < 1e-12, "{v:?}");
        }
        // The outside vertex gets the value at its closest point on the input mesh.
        let back = lin(after.coord(out_v) + DVec3::new(0.0, 0.0, 1e-3));
        assert!((g[0].at(out_v)[0] - back).abs() < 1e-12);
    }

    #[test]
    fn a_new_vertex_on_a_slit_takes_its_values_from_its_own_side() {
        use crate::metric::{Isotropic, MeshMetric};
        let mut before = fixtures::kuhn_grid_with_plate(4);
        crate::slit::split_embedded(&mut before, None).unwrap();
        // +1 on the copies whose tets are at x > 0.5, −1 on the others, 0 off the plate.
        let side = |m: &Mesh, v: VertId| SlitSide::of(m, v).map_or(0.0, |s| -s.away.x.signum());
        let values = (0..before.vert_capacity())
            .map(|i| {
                let v = VertId(i as u32);
                if before.is_vert_alive(v) {
                    side(&before, v)
                } else {
                    0.0
                }
            })
            .collect();
        let f = Field {
            name: "jump".into(),
            components: 1,
            values,
        };
        // Split, on each side, the plate edge from the centre's copy to a rim vertex.
        let mut after = before.clone();
        let src = Isotropic::new(0.3).unwrap();
        let mut field = MeshMetric::new(&src, &after).unwrap();
        let rim = fixtures::vertex_at(&after, DVec3::new(0.5, 0.25, 0.5));
        let centres: Vec<VertId> = after
            .verts()
            .filter(|v| after.coord(*v) == DVec3::new(0.5, 0.5, 0.5))
            .collect();
        assert_eq!(centres.len(), 2, "the centre and its copy");
        let mut new = Vec::new();
        for c in centres {
            let cav = crate::ops::split_edge(&after, c, rim, 0.5).unwrap();
            assert!(cav.evaluate(&after, &field).is_valid());
            new.push((cav.apply(&mut after, &mut field).verts[0], side(&before, c)));
        }
        assert!(after.check().is_empty(), "{:?}", after.check());
        let (g, _) = transfer(&before, &[f], &after);
        for (v, s) in new {
            assert_eq!(g[0].at(v)[0], 0.5 * s, "vertex {v} on side {s}");
        }
    }

    #[test]
    fn unmoved_vertices_keep_their_values_bit_for_bit() {
        let before = fixtures::kuhn_grid(2);
        let f = Field::sample("u", 1, &before, |x, out| out[0] = (x.x * 9.1).sin());
        let (g, r) = transfer(&before, std::slice::from_ref(&f), &before);
        assert_eq!(r.on_input_vertex, before.n_verts());
        assert_eq!(g[0], f);
    }
}
