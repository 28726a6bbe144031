//! The metric field (seed section 2; DESIGN section 6): SPD tensors, edge length in metric
//! space (eqs. 5-6), the metric mid-point (eq. 16), interpolation and intersection, and the
//! sources a field comes from, bounded (`Bounded`) or graded (`VertexField::graded`) on request.

mod along_face;
mod bounded;
mod chordal;
mod curved_edges;
mod length;
mod load;
mod memo;
mod source;
mod spots;
mod state;
mod tensor;
mod wall;

pub use bounded::{check_gradation, check_size_bounds, Bounded};
pub use chordal::{
    check_hausd, Chordal, ChordalBound, DEFAULT_RELATIVE as DEFAULT_RELATIVE_CHORDAL,
    GROWTH as CHORDAL_GROWTH, RELATIVE_FLOOR as RELATIVE_CHORDAL_FLOOR,
};
pub use length::{edge_length, edge_length_quadrature, metric_midpoint, midpoint_parameter};
pub use load::{load_metric, load_metric_with_model, LoadError};
pub use source::{
    check_vertex_metrics, parse_preset, AnalyticMetric, Isotropic, MetricSource, Planar, Shock,
    SourceError, VertexField, SIZE_RANGE,
};
pub use spots::{SizeSpot, SizeSpots};
pub use state::{FieldJournal, MeshMetric};
pub use tensor::{Metric, MetricEigen, MetricError};
pub use wall::{curved_face_tags, parse_wall, CurvedFaces, FacePoint, WallFoot, WallMetric};
