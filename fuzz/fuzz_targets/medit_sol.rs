//! Medit `.sol`: any bytes give a solution or an error; a solution that reads is then
//! validated as a metric field, which must not panic either.
#![no_main]

use cadapt::io::medit::{parse_sol, Sol};
use cadapt::metric::VertexField;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    match parse_sol(std::path::Path::new("fuzz.sol"), data) {
        Ok(Sol::Scalar(h)) => {
            let _ = VertexField::from_sizes("fuzz.sol", &h);
        }
        Ok(Sol::Tensor(t)) => {
            let _ = VertexField::new("fuzz.sol", t);
        }
        Err(_) => {}
    }
});
