//! ASCII VTU: any bytes give a mesh or an error; a mesh that reads is then checked.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(file) = cadapt::io::vtu::parse(std::path::Path::new("fuzz.vtu"), data) {
        let _ = file.mesh.check();
    }
});
