//! The OCCT backend: a STEP, BREP or IGES model loaded through Debian's OCCT 7.6 behind the
//! narrow C++ facade in `cpp/`. Tags are OCCT's `TopExp::MapShapes` indices (1-based), equal to
//! Gmsh's entity tags for an imported STEP or BREP.
//!
//! The topology (closures, bounding boxes, degeneracy, tolerances, periods) is read once at
//! load and cached here; geometric queries go to OCCT each time.

#[allow(unsafe_code)]
mod ffi;

use crate::{CurvatureFrame, GeomEntity, GeomError, GeometricModel, Params, Query, SurfaceFoot};
use ffi::bridge::{self, OccPoint};
use glam::DVec3;
use std::path::Path;

/// Make the C runtime's allocator (glibc's malloc) give large freed buffers back to the
/// system rather than keep them in each thread's arena (`cpp/process_memory.h`: a fixed trim
/// threshold). A process-wide setting for a command line to make before its work starts; it
/// changes no result, only the peak resident size (an `iso:0.025` adaptation of the cube,
/// 752,659 tets: 429 MiB without, 371 MiB with, wall-time ratio 1.00 over 4 pairs). Returns
/// whether it was taken.
pub fn release_freed_memory_eagerly() -> bool {
    bridge::release_freed_memory_eagerly()
}

/// Cached topology of one entity.
#[derive(Clone, Debug, Default)]
struct EntityInfo {
    /// Entities in its closure, per lower dimension (sorted tags).
    down: [Vec<i32>; 3],
    /// Entities whose closure holds it, per higher dimension (sorted tags).
    up: [Vec<i32>; 4],
    bbox: [f64; 6],
    tolerance: f64,
    period: [Option<f64>; 2],
    degenerate: bool,
    /// Entities of dimension `dim - 1` embedded (INTERNAL) in it.
    internal: Vec<i32>,
}

/// What [`OccModel::trim_grid_check`] found on one face.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TrimGridCheck {
    /// Points asked (each twice through the grid).
    pub points: usize,
    /// Points whose grid cell knew its state on the second asking (answered without the
    /// classifier).
    pub known: usize,
    /// Answers of the grid that differ from the classifier's (0 is the invariant).
    pub differ: usize,
    /// Whether the face has a grid (a void parameter box, a missing pcurve or a tolerance
    /// band a quarter of the box wide leaves it without one: every query is classified).
    pub gridded: bool,
}

/// A CAD model loaded through OCCT. Immutable after loading; `Send + Sync`.
pub struct OccModel {
    handle: ffi::Handle,
    info: [Vec<EntityInfo>; 4],
    path: String,
}

fn kernel(e: cxx::Exception) -> GeomError {
    GeomError::Kernel(e.what().to_string())
}

fn p3(x: DVec3) -> OccPoint {
    OccPoint {
        x: x.x,
        y: x.y,
        z: x.z,
    }
}

/// A parameter hint as the facade takes it: a flag and the values.
fn split_hint(hint: Option<Params>) -> (bool, Params) {
    match hint {
        Some(h) => (true, h),
        None => (false, [0.0, 0.0]),
    }
}

fn v3(p: OccPoint) -> DVec3 {
    DVec3::new(p.x, p.y, p.z)
}

impl OccModel {
    /// Load `path` (`.step`/`.stp`, `.brep`, `.igs`/`.iges`). STEP is read with
    /// `read.step.nonmanifold = 1`, so faces shared by solids survive. Loading is serialized
    /// process-wide (OCCT's reader settings are global).
    pub fn load(path: &Path) -> Result<Self, GeomError> {
        let shown = path.display().to_string();
        let err = |why: String| GeomError::Load {
            path: shown.clone(),
            why,
        };
        if !path.exists() {
            return Err(err("no such file".into()));
        }
        let s = path
            .to_str()
            .ok_or_else(|| err("the path is not valid UTF-8".into()))?;
        let ptr = bridge::occ_load(s).map_err(|e| err(e.what().to_string()))?;
        if ptr.is_null() {
            return Err(err("the kernel returned no model".into()));
        }
        let handle = ffi::Handle(ptr);
        let m = &*handle.0;
        let mut info: [Vec<EntityInfo>; 4] = Default::default();
        for dim in 0..4i32 {
            let n = bridge::occ_count(m, dim).map_err(kernel)?;
            for tag in 1..=n {
                let mut e = EntityInfo::default();
                for (lower, slot) in e.down.iter_mut().enumerate().take(dim as usize) {
                    *slot = bridge::occ_adjacent(m, dim, tag, lower as i32).map_err(kernel)?;
                }
                if dim == 1 {
                    e.degenerate = bridge::occ_is_degenerate(m, tag).map_err(kernel)?;
                }
                e.bbox = if e.degenerate {
                    let p = bridge::occ_eval(m, 1, tag, 0.0, 0.0).map_err(kernel)?.p;
                    [p.x, p.y, p.z, p.x, p.y, p.z]
                } else {
                    let b = bridge::occ_bbox(m, dim, tag).map_err(kernel)?;
                    [b[0], b[1], b[2], b[3], b[4], b[5]]
                };
                e.tolerance = bridge::occ_tolerance(m, dim, tag).map_err(kernel)?;
                let per = bridge::occ_period(m, dim, tag).map_err(kernel)?;
                e.period = [per[0], per[1]].map(|p| (p > 0.0).then_some(p));
                e.internal = bridge::occ_internal(m, dim, tag).map_err(kernel)?;
                info[dim as usize].push(e);
            }
        }
        for dim in 1..4usize {
            for tag in 0..info[dim].len() {
                for lower in 0..dim {
                    for &t in &info[dim][tag].down[lower].clone() {
                        info[lower][t as usize - 1].up[dim].push(tag as i32 + 1);
                    }
                }
            }
        }
        Ok(OccModel {
            handle,
            info,
            path: shown,
        })
    }

    /// The file the model was loaded from.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// Distance (model units) from `x` to entity `e` as OCCT's `BRepExtrema_DistShapeShape`
    /// measures it: an independent check of [`GeometricModel::closest_point`], for tests.
    /// Much slower than a projection (it builds the whole distance problem per call).
    pub fn reference_distance(&self, e: GeomEntity, x: DVec3) -> Result<f64, GeomError> {
        self.info(e)?;
        bridge::occ_reference_distance(self.raw(), e.dim as i32, e.tag, p3(x)).map_err(kernel)
    }

    /// A self-check of the trim grid that answers most "inside the trim?" queries of face `e`
    /// without OCCT's classifier, for tests: `n × n` points spread over the face's parameter
    /// box, each asked twice through the grid and once of the classifier alone.
    pub fn trim_grid_check(&self, e: GeomEntity, n: i32) -> Result<TrimGridCheck, GeomError> {
        self.need_dim(e, &[2], Query::ClosestPoint)?;
        let r = bridge::occ_trim_grid_check(self.raw(), e.tag, n).map_err(kernel)?;
        Ok(TrimGridCheck {
            points: r[0] as usize,
            known: r[1] as usize,
            differ: r[2] as usize,
            gridded: r[3] != 0,
        })
    }

    /// The kind of face `e`'s surface: `"plane"`, `"cylinder"`, `"cone"`, `"sphere"`,
    /// `"torus"`, `"bezier"`, `"bspline"`, `"periodic bspline"`, `"revolution"`,
    /// `"extrusion"`, `"offset"` or `"other"`.
    pub fn surface_kind(&self, e: GeomEntity) -> Result<String, GeomError> {
        self.need_dim(e, &[2], Query::ClosestPoint)?;
        Ok(bridge::occ_surface_kind(self.raw(), e.tag)
            .map_err(kernel)?
            .to_string())
    }

    fn raw(&self) -> &bridge::OccModel {
        &self.handle.0
    }

    fn info(&self, e: GeomEntity) -> Result<&EntityInfo, GeomError> {
        self.info
            .get(e.dim as usize)
            .and_then(|v| usize::try_from(e.tag - 1).ok().and_then(|i| v.get(i)))
            .ok_or(GeomError::NoSuchEntity(e))
    }

    fn need_dim(&self, e: GeomEntity, dims: &[u8], q: Query) -> Result<(), GeomError> {
        self.info(e)?;
        if dims.contains(&e.dim) {
            Ok(())
        } else {
            Err(GeomError::WrongDimension {
                query: q,
                entity: e,
            })
        }
    }
}

impl GeometricModel for OccModel {
    fn entities(&self, dim: u8) -> Vec<GeomEntity> {
        let d = dim.min(3);
        (1..=self.info[d as usize].len() as i32)
            .map(|t| GeomEntity::new(d, t))
            .collect()
    }

    fn adjacent(&self, e: GeomEntity, dim: u8) -> Result<Vec<GeomEntity>, GeomError> {
        let i = self.info(e)?;
        let tags: &[i32] = if dim < e.dim {
            &i.down[dim as usize]
        } else if dim > e.dim && dim <= 3 {
            &i.up[dim as usize]
        } else {
            &[]
        };
        Ok(tags.iter().map(|&t| GeomEntity::new(dim, t)).collect())
    }

    fn find(&self, e: GeomEntity) -> bool {
        self.info(e).is_ok()
    }

    fn supports(&self, _q: Query) -> bool {
        true
    }

    fn eval(&self, e: GeomEntity, params: Params) -> Result<DVec3, GeomError> {
        self.need_dim(e, &[0, 1, 2], Query::Eval)?;
        let r = bridge::occ_eval(self.raw(), e.dim as i32, e.tag, params[0], params[1])
            .map_err(kernel)?;
        Ok(v3(r.p))
    }

    fn first_derivative(&self, e: GeomEntity, params: Params) -> Result<[DVec3; 2], GeomError> {
        self.need_dim(e, &[1, 2], Query::FirstDerivative)?;
        let r = bridge::occ_eval(self.raw(), e.dim as i32, e.tag, params[0], params[1])
            .map_err(kernel)?;
        Ok([v3(r.d1), v3(r.d2)])
    }

    fn normal(
        &self,
        e: GeomEntity,
        params: Params,
        side: Option<GeomEntity>,
    ) -> Result<DVec3, GeomError> {
        self.need_dim(e, &[2], Query::Normal)?;
        let solid = match side {
            Some(s) => {
                self.need_dim(s, &[3], Query::Normal)?;
                s.tag
            }
            None => 0,
        };
        let n =
            bridge::occ_normal(self.raw(), e.tag, params[0], params[1], solid).map_err(kernel)?;
        Ok(v3(n))
    }

    fn closest_point(
        &self,
        e: GeomEntity,
        x: DVec3,
        hint: Option<Params>,
    ) -> Result<(DVec3, Params), GeomError> {
        self.info(e)?;
        let (has, h) = split_hint(hint);
        let r = bridge::occ_project(self.raw(), e.dim as i32, e.tag, p3(x), has, h[0], h[1])
            .map_err(kernel)?;
        Ok((v3(r.p), [r.u, r.v]))
    }

    fn reparam(
        &self,
        from: GeomEntity,
        t: f64,
        to: GeomEntity,
        hint: Option<Params>,
    ) -> Result<Params, GeomError> {
        self.need_dim(from, &[1], Query::Reparam)?;
        self.need_dim(to, &[2], Query::Reparam)?;
        let (has, h) = split_hint(hint);
        let uv = bridge::occ_reparam(self.raw(), from.tag, t, to.tag, has, h[0], h[1])
            .map_err(kernel)?;
        Ok([uv[0], uv[1]])
    }

    fn range(&self, e: GeomEntity) -> Result<[[f64; 2]; 2], GeomError> {
        self.need_dim(e, &[1, 2], Query::Range)?;
        let r = bridge::occ_range(self.raw(), e.dim as i32, e.tag).map_err(kernel)?;
        Ok([[r[0], r[1]], [r[2], r[3]]])
    }

    fn period(&self, e: GeomEntity) -> Result<[Option<f64>; 2], GeomError> {
        Ok(self.info(e)?.period)
    }

    fn bbox(&self, e: GeomEntity) -> Result<[f64; 6], GeomError> {
        Ok(self.info(e)?.bbox)
    }

    fn is_point_in_region(&self, e: GeomEntity, x: DVec3) -> Result<bool, GeomError> {
        self.need_dim(e, &[3], Query::PointInRegion)?;
        let tol = self.tolerance(e).max(1e-9);
        let s = bridge::occ_classify_point(self.raw(), e.tag, p3(x), tol).map_err(kernel)?;
        Ok(s != 2)
    }

    fn tolerance(&self, e: GeomEntity) -> f64 {
        self.info(e).map(|i| i.tolerance).unwrap_or(1e-7)
    }

    fn curvature(&self, e: GeomEntity, params: Params) -> Result<[f64; 2], GeomError> {
        Ok(self.curvature_frame(e, params)?.k)
    }

    fn surface_foot(
        &self,
        e: GeomEntity,
        x: DVec3,
        hint: Option<Params>,
    ) -> Result<Option<SurfaceFoot>, GeomError> {
        self.need_dim(e, &[2], Query::ClosestPoint)?;
        let (has, h) = split_hint(hint);
        let r =
            bridge::occ_surface_foot(self.raw(), e.tag, p3(x), has, h[0], h[1]).map_err(kernel)?;
        Ok((r.len() == 7).then(|| SurfaceFoot {
            point: DVec3::new(r[0], r[1], r[2]),
            params: [r[3], r[4]],
            inside: r[6] > 0.5,
        }))
    }

    fn curvature_frame(&self, e: GeomEntity, params: Params) -> Result<CurvatureFrame, GeomError> {
        self.need_dim(e, &[2], Query::Curvature)?;
        let k =
            bridge::occ_curvature_frame(self.raw(), e.tag, params[0], params[1]).map_err(kernel)?;
        let dir = |i: usize| DVec3::new(k[i], k[i + 1], k[i + 2]);
        Ok(CurvatureFrame {
            k: [k[0], k[1]],
            directions: (k.len() == 8).then(|| [dir(2), dir(5)]),
        })
    }

    fn is_degenerate(&self, e: GeomEntity) -> bool {
        self.info(e).is_ok_and(|i| i.degenerate)
    }

    fn embedded(&self, e: GeomEntity) -> Vec<GeomEntity> {
        match self.info(e) {
            Ok(i) if e.dim > 0 => i
                .internal
                .iter()
                .map(|&t| GeomEntity::new(e.dim - 1, t))
                .collect(),
            _ => Vec::new(),
        }
    }

    fn volume(&self, e: GeomEntity) -> Result<f64, GeomError> {
        self.need_dim(e, &[3], Query::Volume)?;
        bridge::occ_volume(self.raw(), e.tag).map_err(kernel)
    }

    fn is_in_closure_of(&self, a: GeomEntity, b: GeomEntity) -> Result<bool, GeomError> {
        if a == b {
            return Ok(self.find(a));
        }
        if a.dim >= b.dim {
            return Ok(false);
        }
        Ok(self.info(b)?.down[a.dim as usize]
            .binary_search(&a.tag)
            .is_ok())
    }
}
