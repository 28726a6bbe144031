//! Loading a geometric model for the command line and the pipeline.

use cadapt_geometry::occt::OccModel;
use cadapt_geometry::{GeomError, GeometricModel};
use std::path::Path;

/// Load the CAD model at `path` (`.step`/`.stp`, `.brep`, `.igs`/`.iges`) through the OCCT
/// backend. The error names the file and the fault.
pub fn load_model(path: &Path) -> Result<Box<dyn GeometricModel>, GeomError> {
    Ok(Box::new(OccModel::load(path)?))
}

/// The diagonal of the bounding box of every entity of `model`, model units (0 if it has
/// none): the size tolerances are measured against.
pub fn model_size(model: &dyn GeometricModel) -> Result<f64, GeomError> {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for dim in 0..4 {
        for e in model.entities(dim) {
            let b = model.bbox(e)?;
            for k in 0..3 {
                lo[k] = lo[k].min(b[k]);
                hi[k] = hi[k].max(b[k + 3]);
            }
        }
    }
    let d2: f64 = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum();
    Ok(if d2.is_finite() { d2.sqrt() } else { 0.0 })
}
