//! Binary Medit `.solb`: any bytes give solutions or an error.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = cadapt::io::meshb::parse_sol_solutions(std::path::Path::new("fuzz.solb"), data, |_| {
        Ok(())
    });
});
