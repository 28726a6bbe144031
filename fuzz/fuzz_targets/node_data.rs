//! MSH `$NodeData` read apart from its mesh (a metric file): any bytes give fields or an
//! error, never a panic, abort or hang.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = cadapt::io::msh::parse_node_data(std::path::Path::new("fuzz.msh"), data);
});
