//! Analysis of sliver tetrahedra (seed §3.3.1, Figs. 22-23, Table 1).
//!
//! A sliver is a tet of small volume with no short edge, both in metric space. Its cause is
//! one of two: two opposite edges almost intersect (type I, key entities: the two edges), or
//! a vertex lies close to its opposite face (type II, key entities: the vertex and the face).
//! The type follows from projecting one vertex onto the plane of its opposite face (the base
//! triangle) in metric space and reading which of the seven sub-areas R1-R7 of Fig. 23(b) the
//! foot falls in: inside the base (R1), beyond a base vertex (R2-R4), or beyond a base edge
//! (R5-R7).
//!
//! Everything is measured in the metric of the tet (the vertex metric of highest aspect
//! ratio, Remark 3, the one η' uses), so the analysis is that of the tet in transformed
//! space. The projection is computed from the metric inner product directly (a 2×2 Gram
//! system), without a square root of the metric.

use crate::mesh::{Mesh, VertId, TET_EDGES};
use crate::metric::{MeshMetric, Metric};
use crate::quality::measuring_vertex;
use glam::DVec3;

/// Width of the band, in barycentric coordinates of the base triangle, within which the foot
/// of the projection counts as lying on the line of a base edge. A foot within the band of
/// an edge line and not beyond another one is "on the edge": the apex nearly meets that edge,
/// so the tet is of type I with that edge as a key edge.
pub const ON_LINE_BAND: f64 = 0.05;

/// The sub-area of the base triangle's plane (Fig. 23(b)) in which the apex projects.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Region {
    /// R1: inside the base triangle.
    Inside,
    /// R2-R4: beyond base vertex `k` (0..3, index into the base), between the extensions of
    /// its two edges.
    BeyondVertex(usize),
    /// R5-R7: beyond the base edge opposite base vertex `k` (0..3), or on its line.
    BeyondEdge(usize),
}

/// The type and key entities of a sliver (Table 1), as mesh vertices.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SliverType {
    /// Two opposite edges almost intersect; both are key.
    EdgeEdge {
        /// The first key edge (the base edge of the analysis).
        a: [VertId; 2],
        /// The edge opposite `a`.
        b: [VertId; 2],
    },
    /// A vertex is close to its opposite face; both are key.
    VertexFace {
        /// The key vertex.
        vertex: VertId,
        /// The face opposite `vertex`.
        face: [VertId; 3],
    },
}

/// The result of analysing one tet.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Analysis {
    /// Where the apex projected, relative to the base triangle.
    pub region: Region,
    /// The sliver's type and key entities.
    pub kind: SliverType,
    /// Barycentric coordinates of the foot with respect to the base triangle.
    pub barycentric: [f64; 3],
}

/// Classify the foot of a projection by its barycentric coordinates `l` on the base
/// triangle (Fig. 23(b)), with [`ON_LINE_BAND`] as the band of an edge line.
pub fn region_of(l: [f64; 3]) -> Region {
    let neg: Vec<usize> = (0..3).filter(|&k| l[k] < -ON_LINE_BAND).collect();
    match neg.len() {
        0 => {
            // Inside, or within the band of an edge line: the nearest edge line decides.
            let (k, lk) = (0..3)
                .map(|k| (k, l[k]))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .expect("three coordinates");
            if lk < ON_LINE_BAND {
                Region::BeyondEdge(k)
            } else {
                Region::Inside
            }
        }
        1 => Region::BeyondEdge(neg[0]),
        _ => {
            // Two coordinates negative: beyond the vertex whose coordinate is positive (the
            // three cannot all be negative, they sum to 1).
            let k = (0..3).find(|k| !neg.contains(k)).expect("sum is one");
            Region::BeyondVertex(k)
        }
    }
}

/// Barycentric coordinates, on the plane of `base`, of the metric-orthogonal projection of
/// `apex`, under the constant metric `m`. None if the base is degenerate in `m`.
pub fn project_on_base(base: [DVec3; 3], apex: DVec3, m: &Metric) -> Option<[f64; 3]> {
    let e1 = base[1] - base[0];
    let e2 = base[2] - base[0];
    let d = apex - base[0];
    let dot = |u: DVec3, v: DVec3| {
        let mm = &m.0; // m11 m12 m22 m13 m23 m33
        let mu = DVec3::new(
            mm[0] * u.x + mm[1] * u.y + mm[3] * u.z,
            mm[1] * u.x + mm[2] * u.y + mm[4] * u.z,
            mm[3] * u.x + mm[4] * u.y + mm[5] * u.z,
        );
        mu.dot(v)
    };
    let (g11, g12, g22) = (dot(e1, e1), dot(e1, e2), dot(e2, e2));
    let det = g11 * g22 - g12 * g12;
    if det <= 1e-30 * g11 * g22 || !det.is_finite() {
        return None;
    }
    let (r1, r2) = (dot(d, e1), dot(d, e2));
    let s = (r1 * g22 - r2 * g12) / det;
    let t = (r2 * g11 - r1 * g12) / det;
    Some([1.0 - s - t, s, t])
}

/// Analyse tet `tv` of `mesh` (Table 1). The base triangle is the face of largest area in
/// metric space (the projection is best conditioned there; for a flat tet the choice does
/// not change the result, as the seed notes). None for a tet with a degenerate face.
pub fn analyse(mesh: &Mesh, field: &MeshMetric, tv: [VertId; 4]) -> Option<Analysis> {
    let m = tet_metric(mesh, field, tv);
    let p = tv.map(|v| mesh.coord(v));
    analyse_positions(p, m).map(|(apex, region, l)| {
        let face: [usize; 3] = face_opposite(apex);
        let kind = match region {
            Region::Inside => SliverType::VertexFace {
                vertex: tv[apex],
                face: face.map(|i| tv[i]),
            },
            Region::BeyondVertex(b) => {
                let vertex = face[b];
                SliverType::VertexFace {
                    vertex: tv[vertex],
                    face: face_opposite(vertex).map(|i| tv[i]),
                }
            }
            Region::BeyondEdge(b) => {
                let e = [face[(b + 1) % 3], face[(b + 2) % 3]];
                SliverType::EdgeEdge {
                    a: e.map(|i| tv[i]),
                    b: [tv[face[b]], tv[apex]],
                }
            }
        };
        Analysis {
            region,
            kind,
            barycentric: l,
        }
    })
}

/// The metric tet `tv` is measured in: that of its vertex of highest aspect ratio (Remark 3),
/// the one η' uses.
pub fn tet_metric<'f>(mesh: &Mesh, field: &'f MeshMetric, tv: [VertId; 4]) -> &'f Metric {
    let k = measuring_vertex(
        tv.map(|v| mesh.coord(v)),
        tv.map(|v| field.at(v)),
        tv.map(|v| field.aspect(v)),
    );
    field.at(tv[k])
}

/// The local indices of the face opposite local vertex `i`, in the order of [`FACES`].
fn face_opposite(i: usize) -> [usize; 3] {
    FACES[i]
}

/// Faces of a tet by the vertex they omit (orientation irrelevant here).
const FACES: [[usize; 3]; 4] = [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]];

/// The analysis on positions under one metric: the apex index (its opposite face is the
/// base), the region and the barycentric coordinates.
pub fn analyse_positions(p: [DVec3; 4], m: &Metric) -> Option<(usize, Region, [f64; 3])> {
    let area2 = |f: [usize; 3]| {
        let e1 = p[f[1]] - p[f[0]];
        let e2 = p[f[2]] - p[f[0]];
        // |e1 × e2|² in metric space = Gram determinant.
        let g11 = m.quad(e1);
        let g22 = m.quad(e2);
        let g12 = 0.5 * (m.quad(e1 + e2) - g11 - g22);
        g11 * g22 - g12 * g12
    };
    let apex = (0..4)
        .max_by(|&a, &b| area2(FACES[a]).total_cmp(&area2(FACES[b])).then(b.cmp(&a)))
        .expect("four faces");
    let f = FACES[apex];
    let l = project_on_base([p[f[0]], p[f[1]], p[f[2]]], p[apex], m)?;
    Some((apex, region_of(l), l))
}

/// The shortest and longest edge of a tet in metric space (eq. 6).
pub fn edge_extremes(mesh: &Mesh, field: &MeshMetric, tv: [VertId; 4]) -> (f64, f64) {
    TET_EDGES
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), [a, b]| {
            let l = field.length(mesh, tv[*a], tv[*b]);
            (lo.min(l), hi.max(l))
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    const I: Metric = Metric::IDENTITY;

    /// A flat tet on the unit base triangle whose apex sits at height `h` over `foot`
    /// (given in the base's own coordinates).
    fn sliver(foot: [f64; 2], h: f64) -> [DVec3; 4] {
        [
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(foot[0], foot[1], h),
        ]
    }

    #[test]
    fn every_region_of_fig_23_is_found() {
        // Base (0,0),(1,0),(0,1); barycentric (1-s-t, s, t) of foot (s, t).
        let cases: [([f64; 2], Region); 7] = [
            ([0.3, 0.3], Region::Inside),            // R1
            ([-0.3, -0.3], Region::BeyondVertex(0)), // beyond (0,0)
            ([1.4, -0.2], Region::BeyondVertex(1)),  // beyond (1,0)
            ([-0.2, 1.4], Region::BeyondVertex(2)),  // beyond (0,1)
            ([0.7, 0.7], Region::BeyondEdge(0)),     // beyond the hypotenuse
            ([-0.3, 0.5], Region::BeyondEdge(1)),    // beyond x = 0
            ([0.5, -0.3], Region::BeyondEdge(2)),    // beyond y = 0
        ];
        for (foot, want) in cases {
            let p = sliver(foot, 1e-3);
            // Base is the largest face only for some feet; project on it directly.
            let l = project_on_base([p[0], p[1], p[2]], p[3], &I).unwrap();
            assert_eq!(region_of(l), want, "foot {foot:?}: {l:?}");
        }
    }

    #[test]
    fn the_band_puts_a_foot_near_an_edge_line_on_that_edge() {
        for (foot, want) in [
            ([0.5, 0.02], Region::BeyondEdge(2)),
            ([0.5, -0.02], Region::BeyondEdge(2)),
            ([0.5, 0.08], Region::Inside),
            ([0.49, 0.49], Region::BeyondEdge(0)),
        ] {
            let p = sliver(foot, 1e-3);
            let l = project_on_base([p[0], p[1], p[2]], p[3], &I).unwrap();
            assert_eq!(region_of(l), want, "foot {foot:?}");
        }
    }

    #[test]
    fn projection_is_taken_in_metric_space() {
        // Stretch y by 10: the plane z = 0 stays, but a foot's position in the base's
        // barycentrics does not depend on the metric when the apex is straight above...
        // so tilt the apex: in the metric x-z is sheared by M's off-diagonal term.
        let m = Metric::from_components([1.0, 0.0, 1.0, 0.9, 0.0, 1.0]).unwrap();
        let p = sliver([0.3, 0.3], 0.5);
        let plain = project_on_base([p[0], p[1], p[2]], p[3], &I).unwrap();
        let skew = project_on_base([p[0], p[1], p[2]], p[3], &m).unwrap();
        assert!((plain[1] - 0.3).abs() < 1e-12);
        // In m, <d - proj, e1> = 0 gives s = 0.3 + 0.9·0.5 = 0.75.
        assert!((skew[1] - 0.75).abs() < 1e-12, "{skew:?}");
    }

    #[test]
    fn analysis_names_the_key_entities_of_table_1() {
        use crate::metric::Isotropic;
        let src = Isotropic::new(1.0).unwrap();
        let tet_mesh = |p: [DVec3; 4]| {
            let mut m = Mesh::new();
            let v = p.map(|x| m.add_vertex(x, None, crate::mesh::NO_PARAMS));
            m.add_tet(v, 1);
            m
        };
        // A type II sliver: apex over the base's centroid.
        let mesh = tet_mesh(sliver([1.0 / 3.0, 1.0 / 3.0], 1e-3));
        let field = MeshMetric::new(&src, &mesh).unwrap();
        let tv = mesh.tet(mesh.tets().next().unwrap());
        let a = analyse(&mesh, &field, tv).unwrap();
        assert_eq!(a.region, Region::Inside);
        let SliverType::VertexFace { vertex, face } = a.kind else {
            panic!("{a:?}")
        };
        assert_eq!(mesh.coord(vertex).z, 1e-3);
        assert!(face.iter().all(|v| mesh.coord(*v).z == 0.0));

        // A type I sliver: the apex over the middle of the hypotenuse's far side, so edge
        // (1,0)-(0,1) and the edge from (0,0) to the apex almost cross.
        let mesh = tet_mesh(sliver([0.55, 0.55], 1e-3));
        let field = MeshMetric::new(&src, &mesh).unwrap();
        let tv = mesh.tet(mesh.tets().next().unwrap());
        let a = analyse(&mesh, &field, tv).unwrap();
        let SliverType::EdgeEdge { a: e, b: f } = a.kind else {
            panic!("{a:?}")
        };
        let pos = |e: [VertId; 2]| {
            let mut v = e.map(|v| mesh.coord(v));
            v.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
            v
        };
        let mut keys = [pos(e), pos(f)];
        keys.sort_by(|a, b| a[0].y.total_cmp(&b[0].y));
        assert_eq!(keys[0][0], DVec3::ZERO);
        assert_eq!(keys[0][1], DVec3::new(0.55, 0.55, 1e-3));
        assert_eq!(
            keys[1],
            [DVec3::new(0.0, 1.0, 0.0), DVec3::new(1.0, 0.0, 0.0)]
        );
    }
}
