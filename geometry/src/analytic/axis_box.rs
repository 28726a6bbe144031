use crate::{GeomEntity, GeomError, GeometricModel, Params, Query};
use glam::DVec3;

/// An axis-aligned box `[lo, hi]` as a model: 8 vertices, 12 edges, 6 faces, 1 region.
///
/// Tags (1-based, Gmsh's order for the faces of `addBox`):
/// - vertex `1 + 4 ix + 2 iy + iz`, where `ix, iy, iz` in {0, 1} pick `lo` or `hi`;
/// - edge along axis `a` (0 x, 1 y, 2 z): `1 + 4 a + 2 sb + sc`, where `sb, sc` pick the bound
///   of the two other axes in increasing order;
/// - face normal to axis `a` at bound `s`: `1 + 2 a + s` (x=lo is 1, x=hi is 2, ...);
/// - region 1.
///
/// Parameters: on an edge, `t` is the physical coordinate along its axis; on a face, `(u, v)`
/// are the physical coordinates of the two other axes in increasing axis order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisBox {
    /// Lower corner, model units.
    pub lo: DVec3,
    /// Upper corner, model units; `hi > lo` componentwise.
    pub hi: DVec3,
}

pub(crate) fn others(a: usize) -> (usize, usize) {
    match a {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    }
}

impl AxisBox {
    /// The box `[lo, hi]`. `hi` must exceed `lo` in every coordinate.
    pub fn new(lo: DVec3, hi: DVec3) -> Result<Self, GeomError> {
        if !(hi.x > lo.x && hi.y > lo.y && hi.z > lo.z && lo.is_finite() && hi.is_finite()) {
            return Err(GeomError::Kernel(format!(
                "box corners {lo} and {hi} do not span a box"
            )));
        }
        Ok(AxisBox { lo, hi })
    }

    /// The unit cube `[0, 1]³`.
    pub fn unit() -> Self {
        AxisBox {
            lo: DVec3::ZERO,
            hi: DVec3::ONE,
        }
    }

    fn bound(&self, axis: usize, s: usize) -> f64 {
        if s == 0 {
            self.lo[axis]
        } else {
            self.hi[axis]
        }
    }

    /// The lowest-dimension entity whose closure holds `x` within `tol` (model units), or
    /// None when `x` is farther than `tol` outside the box.
    pub fn entity_of_point(&self, x: DVec3, tol: f64) -> Option<GeomEntity> {
        let mut side = [None; 3];
        for a in 0..3 {
            if x[a] < self.lo[a] - tol || x[a] > self.hi[a] + tol {
                return None;
            }
            if (x[a] - self.lo[a]).abs() <= tol {
                side[a] = Some(0);
            } else if (x[a] - self.hi[a]).abs() <= tol {
                side[a] = Some(1);
            }
        }
        let fixed: Vec<usize> = (0..3).filter(|&a| side[a].is_some()).collect();
        let s = |a: usize| side[a].unwrap_or(0);
        Some(match fixed.len() {
            3 => GeomEntity::vertex(1 + 4 * s(0) + 2 * s(1) + s(2)),
            2 => {
                let a = (0..3).find(|a| side[*a].is_none()).unwrap_or(0);
                let (b, c) = others(a);
                GeomEntity::edge(1 + 4 * a as i32 + 2 * s(b) + s(c))
            }
            1 => GeomEntity::face(1 + 2 * fixed[0] as i32 + s(fixed[0])),
            _ => GeomEntity::region(1),
        })
    }

    pub(crate) fn check(&self, e: GeomEntity) -> Result<(), GeomError> {
        let n = [8, 12, 6, 1][e.dim as usize];
        if e.tag < 1 || e.tag > n {
            return Err(GeomError::NoSuchEntity(e));
        }
        Ok(())
    }

    /// Decode an edge tag into (axis, bound of first other axis, bound of second).
    pub(crate) fn edge_parts(tag: i32) -> (usize, usize, usize) {
        let k = (tag - 1) as usize;
        (k / 4, (k % 4) / 2, k % 2)
    }

    pub(crate) fn vertex_point(&self, tag: i32) -> DVec3 {
        let k = (tag - 1) as usize;
        DVec3::new(
            self.bound(0, k / 4),
            self.bound(1, (k / 2) % 2),
            self.bound(2, k % 2),
        )
    }
}

impl GeometricModel for AxisBox {
    fn entities(&self, dim: u8) -> Vec<GeomEntity> {
        let n = [8, 12, 6, 1][dim.min(3) as usize];
        (1..=n).map(|t| GeomEntity::new(dim.min(3), t)).collect()
    }

    fn adjacent(&self, e: GeomEntity, dim: u8) -> Result<Vec<GeomEntity>, GeomError> {
        self.check(e)?;
        let all = self.entities(dim);
        // Closure by geometry: an entity bounds another when its sample point lies in the
        // other's closure; exact for a box since every entity is a product of intervals.
        let sample = |g: GeomEntity| -> DVec3 {
            match g.dim {
                0 => self.vertex_point(g.tag),
                1 => {
                    let (a, sb, sc) = Self::edge_parts(g.tag);
                    let (b, c) = others(a);
                    let mut p = DVec3::ZERO;
                    p[a] = 0.5 * (self.lo[a] + self.hi[a]);
                    p[b] = self.bound(b, sb);
                    p[c] = self.bound(c, sc);
                    p
                }
                2 => {
                    let k = (g.tag - 1) as usize;
                    let mut p = 0.5 * (self.lo + self.hi);
                    p[k / 2] = self.bound(k / 2, k % 2);
                    p
                }
                _ => 0.5 * (self.lo + self.hi),
            }
        };
        let tol = 1e-12 * (self.hi - self.lo).max_element();
        let in_closure = |low: GeomEntity, high: GeomEntity| -> bool {
            let p = sample(low);
            match high.dim {
                3 => true,
                _ => {
                    let q = self.closest_point(high, p, None).map(|r| r.0);
                    q.is_ok_and(|q| q.distance(p) <= tol)
                }
            }
        };
        Ok(if dim < e.dim {
            all.into_iter().filter(|&l| in_closure(l, e)).collect()
        } else if dim > e.dim {
            all.into_iter().filter(|&h| in_closure(e, h)).collect()
        } else {
            Vec::new()
        })
    }

    fn supports(&self, _q: Query) -> bool {
        true
    }

    fn first_derivative(&self, e: GeomEntity, _params: Params) -> Result<[DVec3; 2], GeomError> {
        self.check(e)?;
        let unit = |a: usize| {
            let mut d = DVec3::ZERO;
            d[a] = 1.0;
            d
        };
        match e.dim {
            1 => Ok([unit(Self::edge_parts(e.tag).0), DVec3::ZERO]),
            2 => {
                let (b, c) = others(((e.tag - 1) / 2) as usize);
                Ok([unit(b), unit(c)])
            }
            _ => Err(GeomError::WrongDimension {
                query: Query::FirstDerivative,
                entity: e,
            }),
        }
    }

    fn normal(
        &self,
        e: GeomEntity,
        _params: Params,
        _side: Option<GeomEntity>,
    ) -> Result<DVec3, GeomError> {
        self.check(e)?;
        if e.dim != 2 {
            return Err(GeomError::WrongDimension {
                query: Query::Normal,
                entity: e,
            });
        }
        let k = (e.tag - 1) as usize;
        let mut n = DVec3::ZERO;
        n[k / 2] = if k % 2 == 0 { -1.0 } else { 1.0 };
        Ok(n)
    }

    fn reparam(
        &self,
        from: GeomEntity,
        t: f64,
        to: GeomEntity,
        _hint: Option<Params>,
    ) -> Result<Params, GeomError> {
        self.check(from)?;
        self.check(to)?;
        if from.dim != 1 || to.dim != 2 || !self.is_in_closure_of(from, to)? {
            return Err(GeomError::WrongDimension {
                query: Query::Reparam,
                entity: from,
            });
        }
        let p = self.eval(from, [t, f64::NAN])?;
        Ok(self.closest_point(to, p, None)?.1)
    }

    fn range(&self, e: GeomEntity) -> Result<[[f64; 2]; 2], GeomError> {
        self.check(e)?;
        match e.dim {
            1 => {
                let a = Self::edge_parts(e.tag).0;
                Ok([[self.lo[a], self.hi[a]], [0.0, 0.0]])
            }
            2 => {
                let (b, c) = others(((e.tag - 1) / 2) as usize);
                Ok([[self.lo[b], self.hi[b]], [self.lo[c], self.hi[c]]])
            }
            _ => Err(GeomError::WrongDimension {
                query: Query::Range,
                entity: e,
            }),
        }
    }

    fn tolerance(&self, _e: GeomEntity) -> f64 {
        1e-12 * (self.hi - self.lo).max_element()
    }

    fn curvature(&self, e: GeomEntity, _params: Params) -> Result<[f64; 2], GeomError> {
        self.check(e)?;
        Ok([0.0, 0.0])
    }

    fn volume(&self, e: GeomEntity) -> Result<f64, GeomError> {
        self.check(e)?;
        let d = self.hi - self.lo;
        Ok(d.x * d.y * d.z)
    }

    fn bbox(&self, e: GeomEntity) -> Result<[f64; 6], GeomError> {
        self.check(e)?;
        let pts: Vec<DVec3> = if e.dim == 0 {
            vec![self.vertex_point(e.tag)]
        } else {
            self.adjacent(e, 0)?
                .into_iter()
                .map(|v| self.vertex_point(v.tag))
                .collect()
        };
        let lo = pts.iter().fold(DVec3::INFINITY, |a, p| a.min(*p));
        let hi = pts.iter().fold(DVec3::NEG_INFINITY, |a, p| a.max(*p));
        Ok([lo.x, lo.y, lo.z, hi.x, hi.y, hi.z])
    }

    fn eval(&self, e: GeomEntity, params: [f64; 2]) -> Result<DVec3, GeomError> {
        self.check(e)?;
        Ok(match e.dim {
            0 => self.vertex_point(e.tag),
            1 => {
                let (a, sb, sc) = Self::edge_parts(e.tag);
                let (b, c) = others(a);
                let mut p = DVec3::ZERO;
                p[a] = params[0];
                p[b] = self.bound(b, sb);
                p[c] = self.bound(c, sc);
                p
            }
            2 => {
                let k = (e.tag - 1) as usize;
                let (b, c) = others(k / 2);
                let mut p = DVec3::ZERO;
                p[k / 2] = self.bound(k / 2, k % 2);
                p[b] = params[0];
                p[c] = params[1];
                p
            }
            _ => return Err(GeomError::Unsupported(Query::Eval)),
        })
    }

    fn closest_point(
        &self,
        e: GeomEntity,
        x: DVec3,
        _hint: Option<[f64; 2]>,
    ) -> Result<(DVec3, [f64; 2]), GeomError> {
        self.check(e)?;
        let c = x.clamp(self.lo, self.hi);
        match e.dim {
            0 => Ok((self.vertex_point(e.tag), [f64::NAN; 2])),
            1 => {
                let (a, _, _) = Self::edge_parts(e.tag);
                let t = c[a];
                Ok((self.eval(e, [t, f64::NAN])?, [t, f64::NAN]))
            }
            2 => {
                let k = (e.tag - 1) as usize;
                let (b, cc) = others(k / 2);
                let uv = [c[b], c[cc]];
                Ok((self.eval(e, uv)?, uv))
            }
            _ => Ok((c, [f64::NAN; 2])),
        }
    }

    fn is_point_in_region(&self, e: GeomEntity, x: DVec3) -> Result<bool, GeomError> {
        self.check(e)?;
        let tol = 1e-12 * (self.hi - self.lo).max_element();
        Ok(self.entity_of_point(x, tol).is_some())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topology_counts_and_euler() {
        let b = AxisBox::unit();
        let counts: Vec<usize> = (0..4).map(|d| b.entities(d).len()).collect();
        assert_eq!(counts, vec![8, 12, 6, 1]);
        for e in b.entities(1) {
            assert_eq!(b.adjacent(e, 0).unwrap().len(), 2, "{e}");
            assert_eq!(b.adjacent(e, 2).unwrap().len(), 2, "{e}");
        }
        for f in b.entities(2) {
            assert_eq!(b.adjacent(f, 1).unwrap().len(), 4, "{f}");
            assert_eq!(b.adjacent(f, 0).unwrap().len(), 4, "{f}");
        }
        for v in b.entities(0) {
            assert_eq!(b.adjacent(v, 1).unwrap().len(), 3, "{v}");
        }
    }

    #[test]
    fn entity_of_point_finds_lowest_dimension() {
        let b = AxisBox::unit();
        assert_eq!(
            b.entity_of_point(DVec3::new(1.0, 0.0, 1.0), 1e-9),
            Some(GeomEntity::vertex(6))
        );
        assert_eq!(
            b.entity_of_point(DVec3::new(0.5, 0.0, 0.0), 1e-9),
            Some(GeomEntity::edge(1))
        );
        assert_eq!(
            b.entity_of_point(DVec3::new(0.5, 0.5, 1.0), 1e-9),
            Some(GeomEntity::face(6))
        );
        assert_eq!(b.entity_of_point(DVec3::splat(2.0), 1e-9), None);
    }

    #[test]
    fn closest_point_lies_on_entity_and_in_closure() {
        let b = AxisBox::unit();
        let x = DVec3::new(0.3, -0.2, 1.7);
        for e in b.entities(2) {
            let (p, uv) = b.closest_point(e, x, None).unwrap();
            assert!(b.eval(e, uv).unwrap().distance(p) < 1e-15);
        }
        assert!(b
            .is_in_closure_of(GeomEntity::vertex(1), GeomEntity::region(1))
            .unwrap());
        assert!(!b
            .is_in_closure_of(GeomEntity::vertex(8), GeomEntity::face(1))
            .unwrap());
    }
}
