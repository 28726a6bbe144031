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
    /// The query does not apply to an entity of this dimension (a normal of an edge, say).
    #[error("`{query:?}` does not apply to {entity}")]
    WrongDimension { query: Query, entity: GeomEntity },
    /// The model could not be loaded.
    #[error("cannot load the model {path}: {why}")]
    Load { path: String, why: String },
    /// The backend (for instance the CAD kernel) reported a failure.
    #[error("geometry kernel: {0}")]
    Kernel(String),
}

/// A local foot on a face's untrimmed surface ([`GeometricModel::surface_foot`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceFoot {
    /// The foot, model units.
    pub point: DVec3,
    /// Its parameters.
    pub params: Params,
    /// Whether it lies inside the face's trim (or on its boundary).
    pub inside: bool,
}

/// The principal curvatures of a face at a point and their directions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurvatureFrame {
    /// `[k_min, k_max]`, model units⁻¹ (signed as the kernel gives them).
    pub k: [f64; 2],
    /// Unit tangent directions of `k[0]` and `k[1]`, model coordinates; None at an umbilic
    /// point (every direction principal) or where the backend does not give them.
    pub directions: Option<[DVec3; 2]>,
}

/// The optional queries of [`GeometricModel`], for [`GeometricModel::supports`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Query {
    /// [`GeometricModel::eval`].
    Eval,
    /// [`GeometricModel::first_derivative`].
    FirstDerivative,
    /// [`GeometricModel::normal`].
    Normal,
    /// [`GeometricModel::closest_point`].
    ClosestPoint,
    /// [`GeometricModel::reparam`].
    Reparam,
    /// [`GeometricModel::range`].
    Range,
    /// [`GeometricModel::is_point_in_region`].
    PointInRegion,
    /// [`GeometricModel::bbox`].
    BoundingBox,
    /// [`GeometricModel::curvature`].
    Curvature,
    /// [`GeometricModel::volume`].
    Volume,
}

/// Parameters on an entity: `[t, unused]` on an edge, `[u, v]` on a face.
pub type Params = [f64; 2];

/// A boundary-representation model that mesh entities are classified on (DESIGN section 5),
/// on the pattern of SCOREC's `gmi_model_ops` and refine's `ref_geom`.
///
/// Positions are physical coordinates in model units. Implementations are immutable after
/// construction and `Send + Sync`: read-only queries may run from several threads at once; a
/// backend whose kernel is not thread-safe for a query serializes it internally. Queries a
/// backend cannot answer return [`GeomError::Unsupported`] from their default bodies; callers
/// that can do without ask [`GeometricModel::supports`] first.
pub trait GeometricModel: Send + Sync {
    /// The entities of dimension `dim`, in increasing tag order.
    fn entities(&self, dim: u8) -> Vec<GeomEntity>;

    /// The entities of dimension `dim` adjacent to `e`: its boundary (and entities embedded
    /// in it) when `dim < e.dim`, the entities it bounds or is embedded in when
    /// `dim > e.dim`. Transitive: a region's adjacent vertices are all vertices in its
    /// closure.
    fn adjacent(&self, e: GeomEntity, dim: u8) -> Result<Vec<GeomEntity>, GeomError>;

    /// Whether `e` is an entity of this model.
    fn find(&self, e: GeomEntity) -> bool {
        e.dim <= 3 && self.entities(e.dim).contains(&e)
    }

    /// Whether this backend answers `q`.
    fn supports(&self, q: Query) -> bool {
        let _ = q;
        false
    }

    /// The point of entity `e` at `params` (t on an edge, (u, v) on a face; ignored on a
    /// vertex).
    fn eval(&self, e: GeomEntity, params: Params) -> Result<DVec3, GeomError> {
        let _ = (e, params);
        Err(GeomError::Unsupported(Query::Eval))
    }

    /// First derivatives at `params`: `[dX/dt, 0]` on an edge, `[dX/du, dX/dv]` on a face
    /// (model units per parameter unit).
    fn first_derivative(&self, e: GeomEntity, params: Params) -> Result<[DVec3; 2], GeomError> {
        let _ = (e, params);
        Err(GeomError::Unsupported(Query::FirstDerivative))
    }

    /// Unit normal of face `e` at `params`. With `side = Some(region)` it points out of that
    /// region (a face shared by two solids has one orientation in the CAD; this gives the
    /// normal per side); with None it follows the face's own orientation.
    fn normal(
        &self,
        e: GeomEntity,
        params: Params,
        side: Option<GeomEntity>,
    ) -> Result<DVec3, GeomError> {
        let _ = (e, params, side);
        Err(GeomError::Unsupported(Query::Normal))
    }

    /// The point of `e` closest to `x` and its parameters, within the entity's bounds (a
    /// trimmed face's trim, an edge's range). `hint` seeds the search and, on a periodic face,
    /// picks the parameter branch nearest to it (across a seam).
    fn closest_point(
        &self,
        e: GeomEntity,
        x: DVec3,
        hint: Option<Params>,
    ) -> Result<(DVec3, Params), GeomError> {
        let _ = (e, x, hint);
        Err(GeomError::Unsupported(Query::ClosestPoint))
    }

    /// The parameters on face `to` of the point at parameter `t` of edge `from`, which must
    /// bound `to`. On a seam edge (which bounds its face twice) `hint` picks the side.
    fn reparam(
        &self,
        from: GeomEntity,
        t: f64,
        to: GeomEntity,
        hint: Option<Params>,
    ) -> Result<Params, GeomError> {
        let _ = (from, t, to, hint);
        Err(GeomError::Unsupported(Query::Reparam))
    }

    /// Parameter ranges: `[[t0, t1], [0, 0]]` on an edge, `[[u0, u1], [v0, v1]]` on a face.
    fn range(&self, e: GeomEntity) -> Result<[[f64; 2]; 2], GeomError> {
        let _ = e;
        Err(GeomError::Unsupported(Query::Range))
    }

    /// Period of each parameter (None where not periodic).
    fn period(&self, e: GeomEntity) -> Result<[Option<f64>; 2], GeomError> {
        let _ = e;
        Ok([None, None])
    }

    /// Axis-aligned bounding box `[xmin, ymin, zmin, xmax, ymax, zmax]`, model units.
    fn bbox(&self, e: GeomEntity) -> Result<[f64; 6], GeomError> {
        let _ = e;
        Err(GeomError::Unsupported(Query::BoundingBox))
    }

    /// Whether `x` lies inside region `e`, its boundary included within tolerance.
    fn is_point_in_region(&self, e: GeomEntity, x: DVec3) -> Result<bool, GeomError> {
        let _ = (e, x);
        Err(GeomError::Unsupported(Query::PointInRegion))
    }

    /// Geometric tolerance of `e`, model units: points closer than this are on it.
    fn tolerance(&self, e: GeomEntity) -> f64 {
        let _ = e;
        1e-7
    }

    /// Principal curvatures `[k_min, k_max]` of face `e` at `params` (model units⁻¹).
    fn curvature(&self, e: GeomEntity, params: Params) -> Result<[f64; 2], GeomError> {
        let _ = (e, params);
        Err(GeomError::Unsupported(Query::Curvature))
    }

    /// The local foot of `x` on face `e`'s untrimmed surface, by Newton from `hint` (or a
    /// closed form), and whether it lies inside the face's trim: a cheap, local answer where
    /// [`GeometricModel::closest_point`] is global and trimmed. None when no foot was found
    /// (no start, no convergence). By default the trimmed closest point, inside.
    fn surface_foot(
        &self,
        e: GeomEntity,
        x: DVec3,
        hint: Option<Params>,
    ) -> Result<Option<SurfaceFoot>, GeomError> {
        let (point, params) = self.closest_point(e, x, hint)?;
        Ok(Some(SurfaceFoot {
            point,
            params,
            inside: true,
        }))
    }

    /// Principal curvatures of face `e` at `params` with their directions
    /// ([`CurvatureFrame`]). By default [`GeometricModel::curvature`] without directions.
    fn curvature_frame(&self, e: GeomEntity, params: Params) -> Result<CurvatureFrame, GeomError> {
        Ok(CurvatureFrame {
            k: self.curvature(e, params)?,
            directions: None,
        })
    }

    /// Whether `e` is degenerate (an edge collapsed to a point, such as a sphere's pole); a
    /// degenerate entity carries no mesh entity.
    fn is_degenerate(&self, e: GeomEntity) -> bool {
        let _ = e;
        false
    }

    /// The entities of dimension `e.dim - 1` embedded in `e` without bounding it (a baffle
    /// face inside a solid, with material on both sides). They are also among
    /// [`GeometricModel::adjacent`]'s answer, since they are in `e`'s closure.
    fn embedded(&self, e: GeomEntity) -> Vec<GeomEntity> {
        let _ = e;
        Vec::new()
    }

    /// Volume of region `e`, model units³.
    fn volume(&self, e: GeomEntity) -> Result<f64, GeomError> {
        let _ = e;
        Err(GeomError::Unsupported(Query::Volume))
    }

    /// Whether `a` is `b` or lies in the closure of `b` (on its boundary, or embedded in it,
    /// recursively).
    fn is_in_closure_of(&self, a: GeomEntity, b: GeomEntity) -> Result<bool, GeomError> {
        if a == b {
            return Ok(true);
        }
        if a.dim >= b.dim {
            return Ok(false);
        }
        Ok(self.adjacent(b, a.dim)?.contains(&a))
    }
}
