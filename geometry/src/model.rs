use crate::GeomEntity;
use glam::DVec3;
use thiserror::Error;

/// A failure of a geometric query.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum GeomError {
    /// The backend does not implement this query; callers may ask [`GeometricModel::supports`].
    #[error("the geometric model does not support `{0:?}`")]
    Unsupported(Query),
    /// The entity is not part of the model.
    #[error("{0} is not in the model")]
    NoSuchEntity(GeomEntity),
    /// The backend (for instance the CAD kernel) reported a failure.
    #[error("geometry kernel: {0}")]
    Kernel(String),
}

/// The optional queries of [`GeometricModel`], for [`GeometricModel::supports`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Query {
    /// [`GeometricModel::eval`].
    Eval,
    /// [`GeometricModel::closest_point`].
    ClosestPoint,
    /// [`GeometricModel::is_point_in_region`].
    PointInRegion,
    /// [`GeometricModel::bbox`].
    BoundingBox,
}

/// A boundary-representation model that mesh entities are classified on.
///
/// All positions are physical coordinates in model units. Implementations are immutable after
/// construction and must be `Send + Sync` so that read-only queries can run from rayon
/// threads; a backend whose kernel is not thread-safe serializes internally.
pub trait GeometricModel: Send + Sync {
    /// The entities of dimension `dim`, in increasing tag order.
    fn entities(&self, dim: u8) -> Vec<GeomEntity>;

    /// The entities of dimension `dim` adjacent to `e`: its boundary when `dim < e.dim`,
    /// the entities it bounds when `dim > e.dim`.
    fn adjacent(&self, e: GeomEntity, dim: u8) -> Result<Vec<GeomEntity>, GeomError>;

    /// Whether this backend answers `q`; when false the query returns
    /// [`GeomError::Unsupported`].
    fn supports(&self, q: Query) -> bool {
        let _ = q;
        false
    }

    /// The point of entity `e` at parameters `params` (t for an edge, (u, v) for a face).
    fn eval(&self, e: GeomEntity, params: [f64; 2]) -> Result<DVec3, GeomError> {
        let _ = (e, params);
        Err(GeomError::Unsupported(Query::Eval))
    }

    /// The point of `e` closest to `x`, with its parameters; `hint` seeds the search.
    fn closest_point(
        &self,
        e: GeomEntity,
        x: DVec3,
        hint: Option<[f64; 2]>,
    ) -> Result<(DVec3, [f64; 2]), GeomError> {
        let _ = (e, x, hint);
        Err(GeomError::Unsupported(Query::ClosestPoint))
    }

    /// Whether `x` lies inside region `e` (boundary included within tolerance).
    fn is_point_in_region(&self, e: GeomEntity, x: DVec3) -> Result<bool, GeomError> {
        let _ = (e, x);
        Err(GeomError::Unsupported(Query::PointInRegion))
    }

    /// Axis-aligned bounding box of `e`: `[xmin, ymin, zmin, xmax, ymax, zmax]`, model units.
    fn bbox(&self, e: GeomEntity) -> Result<[f64; 6], GeomError> {
        let _ = e;
        Err(GeomError::Unsupported(Query::BoundingBox))
    }

    /// Whether `a` is `b` or lies in the closure of `b` (on its boundary, recursively).
    fn is_in_closure_of(&self, a: GeomEntity, b: GeomEntity) -> Result<bool, GeomError> {
        if a == b {
            return Ok(true);
        }
        if a.dim >= b.dim {
            return Ok(false);
        }
        for d in self.adjacent(b, b.dim - 1)? {
            if self.is_in_closure_of(a, d)? {
                return Ok(true);
            }
        }
        Ok(false)
    }
}
