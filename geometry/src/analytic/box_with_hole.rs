use super::axis_box::others;
use super::AxisBox;
use crate::{GeomEntity, GeomError, GeometricModel, Params, Query};
use glam::{DVec2, DVec3};
use std::f64::consts::TAU;

/// An axis-aligned box with a cylindrical through-hole along z, as a model with exact closest
/// points: 10 vertices, 15 edges, 7 faces, 1 region (the counts OCCT gives the same solid).
///
/// Tags: vertices, edges and faces 1..8, 1..12, 1..6 as [`AxisBox`] (faces 5 and 6, the
/// z = lo and z = hi faces, have the hole in them); vertex 9 and 10 are the seam points
/// `(cx + r, cy, lo.z)` and `(cx + r, cy, hi.z)`; edge 13 is the hole's circle at z = lo
/// (closed, on vertex 9), 14 at z = hi (on 10), 15 the cylinder's seam line from 9 to 10;
/// face 7 is the cylinder; region 1.
///
/// Parameters: on the circles `t = θ` in `[0, 2π)` with the point `c + r (cos θ, sin θ)`;
/// on the seam `t = z`; on the cylinder `(u, v) = (θ, z)`, periodic in `u` with the seam at
/// `u = 0 ≡ 2π`; on the other entities as [`AxisBox`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoxWithHole {
    /// The box.
    pub outer: AxisBox,
    /// Axis of the hole in the xy plane, model units.
    pub centre: DVec2,
    /// Radius of the hole, model units.
    pub radius: f64,
}

impl BoxWithHole {
    /// A box with a hole of `radius` around the z-parallel axis through `centre`; the hole must
    /// lie strictly inside the box's xy extent.
    pub fn new(outer: AxisBox, centre: DVec2, radius: f64) -> Result<Self, GeomError> {
        let ok = radius > 0.0
            && centre.x - radius > outer.lo.x
            && centre.x + radius < outer.hi.x
            && centre.y - radius > outer.lo.y
            && centre.y + radius < outer.hi.y;
        if !ok {
            return Err(GeomError::Kernel(format!(
                "hole of radius {radius} at {centre} does not fit inside the box"
            )));
        }
        Ok(BoxWithHole {
            outer,
            centre,
            radius,
        })
    }

    /// The unit cube with a hole of radius 0.25 through its centre, as `models/cube_hole`.
    pub fn unit() -> Self {
        BoxWithHole {
            outer: AxisBox::unit(),
            centre: DVec2::splat(0.5),
            radius: 0.25,
        }
    }

    fn check(&self, e: GeomEntity) -> Result<(), GeomError> {
        let n = [10, 15, 7, 1][e.dim as usize];
        if e.tag < 1 || e.tag > n {
            return Err(GeomError::NoSuchEntity(e));
        }
        Ok(())
    }

    fn is_box_entity(e: GeomEntity) -> bool {
        match e.dim {
            0 => e.tag <= 8,
            1 => e.tag <= 12,
            2 => e.tag <= 6,
            _ => true,
        }
    }

    fn z_of(&self, top: bool) -> f64 {
        if top {
            self.outer.hi.z
        } else {
            self.outer.lo.z
        }
    }

    fn circle_point(&self, theta: f64, z: f64) -> DVec3 {
        DVec3::new(
            self.centre.x + self.radius * theta.cos(),
            self.centre.y + self.radius * theta.sin(),
            z,
        )
    }

    /// Angle of `x` about the hole's axis in `[0, 2π)`, or on the branch nearest `hint`.
    fn angle(&self, x: DVec3, hint: Option<f64>) -> f64 {
        let d = DVec2::new(x.x, x.y) - self.centre;
        let mut th = if d.length() == 0.0 {
            hint.unwrap_or(0.0)
        } else {
            d.y.atan2(d.x).rem_euclid(TAU)
        };
        if let Some(h) = hint.filter(|h| h.is_finite()) {
            th += ((h - th) / TAU).round() * TAU;
        }
        th
    }

    /// Direct boundary: the entities of dimension `e.dim - 1` bounding `e`.
    fn boundary(&self, e: GeomEntity) -> Result<Vec<GeomEntity>, GeomError> {
        self.check(e)?;
        Ok(match (e.dim, e.tag) {
            (0, _) => Vec::new(),
            (1, 13) => vec![GeomEntity::vertex(9)],
            (1, 14) => vec![GeomEntity::vertex(10)],
            (1, 15) => vec![GeomEntity::vertex(9), GeomEntity::vertex(10)],
            (2, 7) => vec![
                GeomEntity::edge(13),
                GeomEntity::edge(14),
                GeomEntity::edge(15),
            ],
            (3, _) => (1..=7).map(GeomEntity::face).collect(),
            (d, t) => {
                let mut b = self.outer.adjacent(e, d - 1)?;
                if d == 2 && t == 5 {
                    b.push(GeomEntity::edge(13));
                } else if d == 2 && t == 6 {
                    b.push(GeomEntity::edge(14));
                }
                b
            }
        })
    }

    fn closure(&self, e: GeomEntity, dim: u8) -> Result<Vec<GeomEntity>, GeomError> {
        let mut level = vec![e];
        while level.first().is_some_and(|x| x.dim > dim) {
            let mut next = Vec::new();
            for x in level {
                next.extend(self.boundary(x)?);
            }
            next.sort();
            next.dedup();
            level = next;
        }
        Ok(level)
    }

    fn annulus_point(&self, top: bool, x: DVec3) -> DVec3 {
        let lo = self.outer.lo;
        let hi = self.outer.hi;
        let mut p = DVec3::new(x.x.clamp(lo.x, hi.x), x.y.clamp(lo.y, hi.y), self.z_of(top));
        let d = DVec2::new(p.x, p.y) - self.centre;
        if d.length() < self.radius {
            let th = self.angle(p, None);
            p = self.circle_point(th, p.z);
        }
        p
    }
}

impl GeometricModel for BoxWithHole {
    fn entities(&self, dim: u8) -> Vec<GeomEntity> {
        let d = dim.min(3);
        (1..=[10, 15, 7, 1][d as usize])
            .map(|t| GeomEntity::new(d, t))
            .collect()
    }

    fn adjacent(&self, e: GeomEntity, dim: u8) -> Result<Vec<GeomEntity>, GeomError> {
        self.check(e)?;
        if dim < e.dim {
            return self.closure(e, dim);
        }
        if dim == e.dim {
            return Ok(Vec::new());
        }
        let mut out = Vec::new();
        for h in self.entities(dim) {
            if self.closure(h, e.dim)?.contains(&e) {
                out.push(h);
            }
        }
        Ok(out)
    }

    fn supports(&self, _q: Query) -> bool {
        true
    }

    fn eval(&self, e: GeomEntity, params: Params) -> Result<DVec3, GeomError> {
        self.check(e)?;
        match (e.dim, e.tag) {
            (0, 9) => Ok(self.circle_point(0.0, self.z_of(false))),
            (0, 10) => Ok(self.circle_point(0.0, self.z_of(true))),
            (1, 13) => Ok(self.circle_point(params[0], self.z_of(false))),
            (1, 14) => Ok(self.circle_point(params[0], self.z_of(true))),
            (1, 15) => Ok(self.circle_point(0.0, params[0])),
            (2, 7) => Ok(self.circle_point(params[0], params[1])),
            (3, _) => Err(GeomError::WrongDimension {
                query: Query::Eval,
                entity: e,
            }),
            _ => self.outer.eval(e, params),
        }
    }

    fn first_derivative(&self, e: GeomEntity, params: Params) -> Result<[DVec3; 2], GeomError> {
        self.check(e)?;
        let r = self.radius;
        let dtheta = |t: f64| DVec3::new(-r * t.sin(), r * t.cos(), 0.0);
        match (e.dim, e.tag) {
            (1, 13) | (1, 14) => Ok([dtheta(params[0]), DVec3::ZERO]),
            (1, 15) => Ok([DVec3::Z, DVec3::ZERO]),
            (2, 7) => Ok([dtheta(params[0]), DVec3::Z]),
            _ => self.outer.first_derivative(e, params),
        }
    }

    fn normal(
        &self,
        e: GeomEntity,
        params: Params,
        side: Option<GeomEntity>,
    ) -> Result<DVec3, GeomError> {
        self.check(e)?;
        if e == GeomEntity::face(7) {
            // Out of the solid is into the hole, towards the axis.
            let t = params[0];
            return Ok(DVec3::new(-t.cos(), -t.sin(), 0.0));
        }
        self.outer.normal(e, params, side)
    }

    fn closest_point(
        &self,
        e: GeomEntity,
        x: DVec3,
        hint: Option<Params>,
    ) -> Result<(DVec3, Params), GeomError> {
        self.check(e)?;
        let h0 = hint.map(|h| h[0]);
        let (lo, hi) = (self.outer.lo, self.outer.hi);
        match (e.dim, e.tag) {
            (0, _) => Ok((self.eval(e, [f64::NAN; 2])?, [f64::NAN; 2])),
            (1, 13) | (1, 14) => {
                let t = self.angle(x, h0);
                Ok((self.eval(e, [t, f64::NAN])?, [t, f64::NAN]))
            }
            (1, 15) => {
                let z = x.z.clamp(lo.z, hi.z);
                Ok((self.circle_point(0.0, z), [z, f64::NAN]))
            }
            (2, 7) => {
                let t = self.angle(x, h0);
                let z = x.z.clamp(lo.z, hi.z);
                Ok((self.circle_point(t, z), [t, z]))
            }
            (2, 5) | (2, 6) => {
                let p = self.annulus_point(e.tag == 6, x);
                let (b, c) = others(2);
                Ok((p, [p[b], p[c]]))
            }
            (3, _) => {
                if self.is_point_in_region(e, x)? {
                    return Ok((x, [f64::NAN; 2]));
                }
                let mut best = (DVec3::ZERO, f64::INFINITY);
                for f in self.entities(2) {
                    let (p, _) = self.closest_point(f, x, None)?;
                    if p.distance(x) < best.1 {
                        best = (p, p.distance(x));
                    }
                }
                Ok((best.0, [f64::NAN; 2]))
            }
            _ => self.outer.closest_point(e, x, hint),
        }
    }

    fn reparam(
        &self,
        from: GeomEntity,
        t: f64,
        to: GeomEntity,
        hint: Option<Params>,
    ) -> Result<Params, GeomError> {
        self.check(from)?;
        self.check(to)?;
        if from.dim != 1 || to.dim != 2 || !self.closure(to, 1)?.contains(&from) {
            return Err(GeomError::WrongDimension {
                query: Query::Reparam,
                entity: from,
            });
        }
        let p = self.eval(from, [t, f64::NAN])?;
        match (from.tag, to.tag) {
            (13, 7) => Ok([t, self.z_of(false)]),
            (14, 7) => Ok([t, self.z_of(true)]),
            (15, 7) => {
                // The seam bounds the cylinder twice: u = 0 or 2π, the one nearer the hint.
                let u = match hint {
                    Some(h) if h[0] > std::f64::consts::PI => TAU,
                    _ => 0.0,
                };
                Ok([u, t])
            }
            _ => Ok(self.closest_point(to, p, hint)?.1),
        }
    }

    fn range(&self, e: GeomEntity) -> Result<[[f64; 2]; 2], GeomError> {
        self.check(e)?;
        let (lo, hi) = (self.outer.lo, self.outer.hi);
        match (e.dim, e.tag) {
            (1, 13) | (1, 14) => Ok([[0.0, TAU], [0.0, 0.0]]),
            (1, 15) => Ok([[lo.z, hi.z], [0.0, 0.0]]),
            (2, 7) => Ok([[0.0, TAU], [lo.z, hi.z]]),
            _ if Self::is_box_entity(e) => self.outer.range(e),
            _ => Err(GeomError::WrongDimension {
                query: Query::Range,
                entity: e,
            }),
        }
    }

    fn period(&self, e: GeomEntity) -> Result<[Option<f64>; 2], GeomError> {
        self.check(e)?;
        Ok(match (e.dim, e.tag) {
            (1, 13) | (1, 14) | (2, 7) => [Some(TAU), None],
            _ => [None, None],
        })
    }

    fn bbox(&self, e: GeomEntity) -> Result<[f64; 6], GeomError> {
        self.check(e)?;
        let (lo, hi) = (self.outer.lo, self.outer.hi);
        let (c, r) = (self.centre, self.radius);
        Ok(match (e.dim, e.tag) {
            (0, 9) | (0, 10) => {
                let p = self.eval(e, [f64::NAN; 2])?;
                [p.x, p.y, p.z, p.x, p.y, p.z]
            }
            (1, 15) => {
                let p = self.circle_point(0.0, lo.z);
                [p.x, p.y, lo.z, p.x, p.y, hi.z]
            }
            (1, 13) | (1, 14) => {
                let z = self.z_of(e.tag == 14);
                [c.x - r, c.y - r, z, c.x + r, c.y + r, z]
            }
            (2, 7) => [c.x - r, c.y - r, lo.z, c.x + r, c.y + r, hi.z],
            _ => self.outer.bbox(e)?,
        })
    }

    fn is_point_in_region(&self, e: GeomEntity, x: DVec3) -> Result<bool, GeomError> {
        self.check(e)?;
        let tol = self.tolerance(e);
        let in_box = self.outer.is_point_in_region(GeomEntity::region(1), x)?;
        Ok(in_box && (DVec2::new(x.x, x.y) - self.centre).length() >= self.radius - tol)
    }

    fn tolerance(&self, e: GeomEntity) -> f64 {
        self.outer.tolerance(e)
    }

    fn curvature(&self, e: GeomEntity, params: Params) -> Result<[f64; 2], GeomError> {
        self.check(e)?;
        if e == GeomEntity::face(7) {
            return Ok([0.0, 1.0 / self.radius]);
        }
        self.outer.curvature(e, params)
    }

    fn volume(&self, e: GeomEntity) -> Result<f64, GeomError> {
        self.check(e)?;
        let d = self.outer.hi - self.outer.lo;
        Ok(d.x * d.y * d.z - std::f64::consts::PI * self.radius * self.radius * d.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topology_matches_occt_counts_and_is_closed() {
        let m = BoxWithHole::unit();
        let n: Vec<usize> = (0..4).map(|d| m.entities(d).len()).collect();
        assert_eq!(n, vec![10, 15, 7, 1]);
        assert_eq!(m.adjacent(GeomEntity::region(1), 0).unwrap().len(), 10);
        assert_eq!(
            m.adjacent(GeomEntity::edge(15), 2).unwrap(),
            vec![GeomEntity::face(7)]
        );
        assert_eq!(m.adjacent(GeomEntity::edge(13), 2).unwrap().len(), 2);
        assert!(m
            .is_in_closure_of(GeomEntity::vertex(9), GeomEntity::face(5))
            .unwrap());
    }

    #[test]
    fn closest_points_are_exact_and_respect_the_seam() {
        let m = BoxWithHole::unit();
        let x = DVec3::new(0.5 + 0.1, 0.5 + 0.1, 0.3);
        let (p, uv) = m.closest_point(GeomEntity::face(7), x, None).unwrap();
        let r = (DVec2::new(p.x, p.y) - m.centre).length();
        assert!((r - 0.25).abs() < 1e-15);
        assert!((uv[0] - std::f64::consts::FRAC_PI_4).abs() < 1e-15 && uv[1] == 0.3);
        // Just below the seam, a hint near 2π keeps u near 2π.
        let y = m.circle_point(-1e-3, 0.5);
        let (_, a) = m.closest_point(GeomEntity::face(7), y, None).unwrap();
        let (_, b) = m
            .closest_point(GeomEntity::face(7), y, Some([0.1, 0.5]))
            .unwrap();
        assert!((a[0] - (TAU - 1e-3)).abs() < 1e-12 && (b[0] + 1e-3).abs() < 1e-12);
        // A point inside the hole projects onto the annulus at the circle.
        let (q, _) = m
            .closest_point(GeomEntity::face(6), DVec3::new(0.55, 0.5, 2.0), None)
            .unwrap();
        assert!((q - DVec3::new(0.75, 0.5, 1.0)).length() < 1e-15);
        assert!(!m
            .is_point_in_region(GeomEntity::region(1), DVec3::splat(0.5))
            .unwrap());
        let v = m.volume(GeomEntity::region(1)).unwrap();
        assert!((v - (1.0 - std::f64::consts::PI / 16.0)).abs() < 1e-15);
    }
}
