//! The geometric-model interface of cadapt.
//!
//! A geometric model is a boundary representation: vertices (dim 0), edges (dim 1), faces
//! (dim 2) and regions (dim 3), each named by a [`GeomEntity`] `(dim, tag)`. The mesh refers to
//! model entities only through these names, so the mesh crate never depends on a CAD kernel.
//! The [`GeometricModel`] trait follows SCOREC's `gmi_model_ops` and refine's `ref_geom`:
//! few required methods, and default methods that return [`GeomError::Unsupported`] where a
//! backend cannot answer, so callers can ask first (see [`GeometricModel::supports`]).
//!
//! Backends: [`analytic`] (pure Rust) and [`occt`] (OCCT 7.6 through a cxx bridge; the only
//! module with `unsafe`).
#![deny(unsafe_code)]

pub mod analytic;
mod entity;
mod model;
pub mod occt;

pub use entity::{GeomEntity, ModelDim};
pub use model::{CurvatureFrame, GeomError, GeometricModel, Params, Query, SurfaceFoot};
