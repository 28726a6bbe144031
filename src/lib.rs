//! cadapt: anisotropic adaptation of tetrahedral meshes of CAD models by local mesh
//! modification, after Li, Shephard & Beall, "3D anisotropic mesh adaptation by mesh
//! modification", CMAME 194 (2005) — "the seed" in these docs.
//!
//! Spaces: *physical* coordinates are model units; *metric* (transformed) quantities are
//! measured after the map `Q` of the metric tensor (seed eqs. 3-4), where the desired edge
//! length is 1. Every public item says which it takes and returns.

pub mod mesh;

pub use cadapt_geometry as geometry;
pub mod adapt;
pub mod budget;
pub mod cavity;
pub mod chord;
pub mod classify;
pub mod coarsen;
pub mod fit;
pub mod geometry_check;
pub mod io;
pub mod metric;
pub mod model;
pub mod ops;
pub mod optimize;
pub mod progress;
pub mod quality;
pub mod refine;
pub mod required;
pub mod rounds;
pub mod shape;
pub mod slit;
pub mod sliver;
pub mod snap;
pub mod solution;
pub mod stats;
pub mod transfer;
