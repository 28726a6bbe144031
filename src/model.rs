//! Loading a geometric model for the command line and the pipeline.

use cadapt_geometry::occt::OccModel;
use cadapt_geometry::{GeomError, GeometricModel};
use std::path::Path;

/// Load the CAD model at `path` (`.step`/`.stp`, `.brep`, `.igs`/`.iges`) through the OCCT
/// backend. The error names the file and the fault.
pub fn load_model(path: &Path) -> Result<Box<dyn GeometricModel>, GeomError> {
    Ok(Box::new(OccModel::load(path)?))
}
