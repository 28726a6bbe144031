//! How far a boundary triangle leaves its model face (its chord error), sampled where a flat
//! triangle is farthest from a curved face through its vertices: its centroid and its edges'
//! mid-points. `check` holds meshes to the chordal bound with it
//! ([`crate::geometry_check`]); the driver finds the triangles past the bound with it
//! ([`crate::adapt`], the chord feedback). Model units throughout.

use crate::mesh::{GeomEntity, Mesh, TriId};
use crate::metric::{ChordalBound, SizeSpot};
use cadapt_geometry::{GeomError, GeometricModel};
use glam::DVec3;
use rayon::prelude::*;

/// A spot asks the size that brings its triangle's chord to this fraction of the allowed
/// deviation, so that one round is enough where the chord grows as the square of the
/// triangle's size.
pub const CHORD_TARGET: f64 = 0.8;

/// Where on a triangle a sample lies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sample {
    /// The centroid.
    Centroid,
    /// The mid-point of the edge between the triangle's vertices `i` and `j` (indices into
    /// [`Mesh::tri`]).
    Edge(usize, usize),
}

/// One boundary triangle's sampled distance from its model face.
#[derive(Clone, Copy, Debug)]
pub struct TriangleSag {
    /// The largest sampled distance from the face, model units.
    pub worst: f64,
    /// The largest |principal curvature| of the face at the foot of that sample, 1 / model
    /// units (0 where undefined).
    pub curvature: f64,
    /// The triangle's longest edge, model units.
    pub longest: f64,
    /// The largest ratio over the samples of the distance from the face to the distance
    /// from the nearest vertex plus `tol` ([`triangle_sag`]): above 1 when the projection
    /// missed the face's closest point (the vertices lie on the face).
    pub over_nearest: f64,
}

/// The samples of [`triangle_sag`] for a triangle at `p`, in order: the centroid, then the
/// mid-points of edges 01, 12 and 02.
pub const SAMPLES: [Sample; 4] = [
    Sample::Centroid,
    Sample::Edge(0, 1),
    Sample::Edge(1, 2),
    Sample::Edge(0, 2),
];

/// The point of sample `s` on a triangle with vertices `p`, model units.
pub fn sample_point(p: &[DVec3; 3], s: Sample) -> DVec3 {
    match s {
        Sample::Centroid => (p[0] + p[1] + p[2]) / 3.0,
        Sample::Edge(i, j) => 0.5 * (p[i] + p[j]),
    }
}

/// The chord error of boundary triangle `f` of `mesh` against its model face (the one its
/// tag names), sampled at [`SAMPLES`]; `tol` (model units) is the slack of
/// [`TriangleSag::over_nearest`]. Each sample's foot is the closest point of the trimmed
/// face, found from a vertex's parameters on that face where one has them (a local Newton
/// first, a global search where it leaves the trim).
pub fn triangle_sag(
    mesh: &Mesh,
    model: &dyn GeometricModel,
    f: TriId,
    tol: f64,
) -> Result<TriangleSag, GeomError> {
    let verts = mesh.tri(f);
    let p = verts.map(|v| mesh.coord(v));
    let face = GeomEntity::face(mesh.tri_face(f));
    let longest = [(0, 1), (1, 2), (0, 2)]
        .iter()
        .map(|&(a, b)| p[a].distance(p[b]))
        .fold(0.0, f64::max);
    let hint = verts.iter().find_map(|v| {
        let uv = mesh.vert_params(*v);
        (mesh.vert_class(*v) == Some(face) && uv.iter().all(|x| x.is_finite())).then_some(uv)
    });
    let mut out = TriangleSag {
        worst: 0.0,
        curvature: 0.0,
        longest,
        over_nearest: 0.0,
    };
    let mut worst_uv = None;
    for s in SAMPLES {
        let x = sample_point(&p, s);
        let (q, uv) = model.closest_point(face, x, hint)?;
        let d = q.distance(x);
        let nearest = p
            .iter()
            .map(|q| q.distance(x))
            .fold(f64::INFINITY, f64::min);
        if d >= out.worst {
            out.worst = d;
            worst_uv = Some(uv);
        }
        out.over_nearest = out.over_nearest.max(d / (nearest + tol));
    }
    if let Some(uv) = worst_uv {
        let k = model
            .curvature(face, uv)
            .map(|c| c[0].abs().max(c[1].abs()))
            .unwrap_or(0.0);
        out.curvature = if k.is_finite() { k } else { 0.0 };
    }
    Ok(out)
}

/// What [`spots_over_bound`] found.
#[derive(Clone, Debug, Default)]
pub struct OverBound {
    /// One spot per boundary triangle past the bound: around its vertices, the size whose
    /// edges sag by [`CHORD_TARGET`] of the allowed deviation.
    pub spots: Vec<SizeSpot>,
    /// The largest ratio of a triangle's sampled chord to the deviation allowed there (0 with
    /// no curved face).
    pub worst: f64,
}

/// The boundary triangles of `mesh` on the faces `curved` (tags, sorted) that leave their face
/// by more than `bound` allows there (sampled as [`triangle_sag`], the deviation at the
/// curvature of the worst sample's foot, as `check` measures), each with the spot that
/// would bring it within: the triangle's longest edge `a` with chord `c` against deviation
/// `D` becomes `a √(CHORD_TARGET D / c)` (a chord grows as the square of its length), which
/// edges up to `l_up` (metric space) times the spot's size keep. Triangles on required faces
/// are left out (their mesh is kept as it is). In triangle id order; computed in parallel;
/// deterministic.
pub fn spots_over_bound(
    mesh: &Mesh,
    model: &dyn GeometricModel,
    bound: ChordalBound,
    l_up: f64,
    curved: &[i32],
) -> Result<OverBound, GeomError> {
    let tris: Vec<TriId> = mesh
        .tris()
        .filter(|f| {
            let face = mesh.tri_face(*f);
            curved.binary_search(&face).is_ok() && !mesh.is_required(GeomEntity::face(face))
        })
        .collect();
    let found: Vec<Result<(f64, Option<SizeSpot>), GeomError>> = tris
        .par_iter()
        .map(|f| {
            let s = triangle_sag(mesh, model, *f, 0.0)?;
            let dev = bound.deviation(s.curvature);
            let over = if s.worst.is_nan() {
                f64::INFINITY
            } else {
                s.worst / dev
            };
            if over <= 1.0 {
                return Ok((over, None));
            }
            let p = mesh.tri(*f).map(|v| mesh.coord(v));
            let centre = sample_point(&p, Sample::Centroid);
            let radius = p.iter().map(|q| q.distance(centre)).fold(0.0, f64::max);
            let a = s.longest * (CHORD_TARGET / over).sqrt();
            Ok((
                over,
                Some(SizeSpot {
                    centre,
                    radius,
                    size: a / l_up,
                }),
            ))
        })
        .collect();
    let mut out = OverBound::default();
    for r in found {
        let (over, spot) = r?;
        out.worst = out.worst.max(over);
        out.spots.extend(spot);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures;
    use cadapt_geometry::analytic::AxisBox;

    #[test]
    fn a_triangle_on_a_plane_has_no_chord_error() {
        let model = AxisBox::unit();
        let mesh = fixtures::kuhn_grid(2);
        let f = mesh.tris().next().expect("a boundary triangle");
        let s = triangle_sag(&mesh, &model, f, 0.0).unwrap();
        assert!(s.worst < 1e-14, "{s:?}");
        assert!(s.longest > 0.4 && s.over_nearest < 1e-12, "{s:?}");
    }
}
