//! The cxx bridge to `cpp/occt_facade.{h,cpp}` (and `cpp/process_memory.{h,cpp}`). The only
//! module of the crate with `unsafe`.

#[cxx::bridge]
pub(crate) mod bridge {
    /// A point or vector, model units.
    #[derive(Clone, Copy, Debug)]
    struct OccPoint {
        x: f64,
        y: f64,
        z: f64,
    }

    /// A point with its first derivatives (edge: `d1` = dX/dt; face: `d1` = dX/du, `d2` =
    /// dX/dv).
    #[derive(Clone, Copy, Debug)]
    struct OccEval {
        p: OccPoint,
        d1: OccPoint,
        d2: OccPoint,
    }

    /// A closest point with its parameters and distance.
    #[derive(Clone, Copy, Debug)]
    struct OccProjection {
        p: OccPoint,
        u: f64,
        v: f64,
        dist: f64,
    }

    unsafe extern "C++" {
        include!("occt_facade.h");

        type OccModel;

        fn occ_load(path: &str) -> Result<UniquePtr<OccModel>>;
        fn occ_count(m: &OccModel, dim: i32) -> Result<i32>;
        fn occ_adjacent(m: &OccModel, dim: i32, tag: i32, to_dim: i32) -> Result<Vec<i32>>;
        fn occ_bbox(m: &OccModel, dim: i32, tag: i32) -> Result<Vec<f64>>;
        fn occ_is_degenerate(m: &OccModel, edge: i32) -> Result<bool>;
        fn occ_range(m: &OccModel, dim: i32, tag: i32) -> Result<Vec<f64>>;
        fn occ_period(m: &OccModel, dim: i32, tag: i32) -> Result<Vec<f64>>;
        fn occ_eval(m: &OccModel, dim: i32, tag: i32, u: f64, v: f64) -> Result<OccEval>;
        fn occ_normal(m: &OccModel, face: i32, u: f64, v: f64, solid: i32) -> Result<OccPoint>;
        fn occ_project(
            m: &OccModel,
            dim: i32,
            tag: i32,
            x: OccPoint,
            has_hint: bool,
            hu: f64,
            hv: f64,
        ) -> Result<OccProjection>;
        fn occ_reparam(
            m: &OccModel,
            edge: i32,
            t: f64,
            face: i32,
            has_hint: bool,
            hu: f64,
            hv: f64,
        ) -> Result<Vec<f64>>;
        fn occ_classify_point(m: &OccModel, solid: i32, x: OccPoint, tol: f64) -> Result<i32>;
        fn occ_tolerance(m: &OccModel, dim: i32, tag: i32) -> Result<f64>;
        fn occ_surface_foot(
            m: &OccModel,
            face: i32,
            x: OccPoint,
            has_hint: bool,
            hu: f64,
            hv: f64,
        ) -> Result<Vec<f64>>;
        fn occ_curvature_frame(m: &OccModel, face: i32, u: f64, v: f64) -> Result<Vec<f64>>;
        fn occ_volume(m: &OccModel, solid: i32) -> Result<f64>;
        fn occ_internal(m: &OccModel, dim: i32, tag: i32) -> Result<Vec<i32>>;
        fn occ_reference_distance(m: &OccModel, dim: i32, tag: i32, x: OccPoint) -> Result<f64>;
        fn occ_surface_kind(m: &OccModel, face: i32) -> Result<String>;
        fn occ_trim_grid_check(m: &OccModel, face: i32, n: i32) -> Result<Vec<i64>>;
    }

    unsafe extern "C++" {
        include!("process_memory.h");

        fn release_freed_memory_eagerly() -> bool;
    }
}

/// Owner of the loaded C++ model.
pub(crate) struct Handle(pub(crate) cxx::UniquePtr<bridge::OccModel>);

// SAFETY: the C++ `OccModel` is never mutated after `occ_load` returns; every facade function
// takes it by const reference and builds its own OCCT algorithm objects (adaptors,
// projectors, classifiers) per call. OCCT's handles use atomic reference counts, so sharing
// the shape's geometry between threads for reading is sound. Loading, the one operation with
// process-global state, is serialized by a mutex on the C++ side. Concurrent queries are
// checked against serial ones by the test `threaded_projections_equal_serial_ones`.
unsafe impl Send for Handle {}
// SAFETY: as for Send: shared references only reach const, per-call-state functions.
unsafe impl Sync for Handle {}
