//! Analytic geometric models in pure Rust, with exact closest points, so that everything
//! above the geometry layer can be tested without a CAD kernel.

mod axis_box;
mod box_with_hole;

pub use axis_box::AxisBox;
pub use box_with_hole::BoxWithHole;
