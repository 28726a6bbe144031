//! Gmsh MSH 4.1 (ASCII and binary) and 2.2: any bytes give a mesh or an error, never a
//! panic, abort or hang; a mesh that reads then goes through `cadapt_fuzz::exercise`.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(file) = cadapt::io::msh::parse(std::path::Path::new("fuzz.msh"), data) {
        cadapt_fuzz::exercise(&file);
    }
});
