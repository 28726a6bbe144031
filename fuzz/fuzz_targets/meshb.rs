//! Binary Medit `.meshb`: any bytes give a mesh or an error; a mesh that reads then goes
//! through `cadapt_fuzz::exercise`.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(file) = cadapt::io::meshb::parse(std::path::Path::new("fuzz.meshb"), data) {
        cadapt_fuzz::exercise(&file);
    }
});
