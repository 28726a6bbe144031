//! What every mesh target does with a mesh that reads: the checks and figures `cadapt check`
//! and `cadapt stats` compute on any mesh, and, for a mesh that passes the check (one that
//! cadapt would write), a round trip through the MSH writer, which must read back.

use cadapt::io::msh::{self, Encoding};
use cadapt::io::MeshFile;
use cadapt::metric::Metric;
use std::path::Path;

/// Run the checks, statistics and round trip on `file`; panics on a bug.
pub fn exercise(file: &MeshFile) {
    let mesh = &file.mesh;
    let violations = mesh.check();
    let metric = Metric::isotropic(0.5).expect("a valid size");
    let metrics = vec![metric; mesh.vert_capacity()];
    let (l_low, l_up) = (0.5f64.sqrt(), 2f64.sqrt());
    if mesh.n_tets() > 0 {
        let _ = cadapt::stats::mesh_stats(mesh, &metrics, l_low, l_up);
        let _ = cadapt::stats::metric_fields(mesh, &metrics);
        let _ = cadapt::budget::estimated_tets(mesh, &metrics, l_low, l_up);
    }
    if violations.is_empty() && mesh.n_tets() > 0 {
        let mut bytes = Vec::new();
        let opts = msh::MshOptions {
            encoding: Encoding::Binary,
            native_parametric: false,
            all_elements: true,
        };
        msh::write_to(&mut bytes, mesh, &opts, &[]).expect("writing to memory cannot fail");
        let back = msh::parse(Path::new("roundtrip.msh"), &bytes)
            .unwrap_or_else(|e| panic!("cadapt cannot read what it wrote: {e}"));
        assert_eq!(
            back.mesh.n_tets(),
            mesh.n_tets(),
            "tets lost in a round trip"
        );
        assert_eq!(
            back.mesh.n_verts(),
            mesh.n_verts(),
            "vertices lost in a round trip"
        );
    }
}
