//! Builds the C++ side of the OCCT bridge (`cpp/`) against Debian's OCCT 7.6 and links it.

use std::path::Path;

const OCCT_PACKAGES: &str = "libocct-foundation-dev libocct-modeling-data-dev \
                             libocct-modeling-algorithms-dev libocct-data-exchange-dev";

/// Every OCCT toolkit the facade calls into; each must be linked explicitly.
const TOOLKITS: &[&str] = &[
    "TKSTEP",
    "TKIGES",
    "TKXSBase",
    "TKShHealing",
    "TKTopAlgo",
    "TKGeomAlgo",
    "TKBRep",
    "TKGeomBase",
    "TKG3d",
    "TKG2d",
    "TKMath",
    "TKernel",
];

fn main() {
    let include = std::env::var("OCCT_INCLUDE_DIR")
        .unwrap_or_else(|_| "/usr/include/opencascade".to_string());
    let lib =
        std::env::var("OCCT_LIB_DIR").unwrap_or_else(|_| "/usr/lib/x86_64-linux-gnu".to_string());
    if !Path::new(&include).join("Standard_Failure.hxx").exists() {
        panic!(
            "\n\nOpenCASCADE (OCCT) headers not found in {include}.\n\
             Install them with:\n\n    sudo apt-get install {OCCT_PACKAGES}\n\n\
             (or run `bash .ci/setup`), or set OCCT_INCLUDE_DIR and OCCT_LIB_DIR.\n"
        );
    }
    for tk in TOOLKITS {
        if !Path::new(&lib).join(format!("lib{tk}.so")).exists() {
            panic!(
                "\n\nOCCT library lib{tk}.so not found in {lib}.\n\
                 Install it with:\n\n    sudo apt-get install {OCCT_PACKAGES}\n\n\
                 (or run `bash .ci/setup`), or set OCCT_LIB_DIR.\n"
            );
        }
    }
    cxx_build::bridge("src/occt/ffi.rs")
        .file("../cpp/occt_facade.cpp")
        .file("../cpp/process_memory.cpp")
        .include("../cpp")
        .include(&include)
        .std("c++17")
        .flag_if_supported("-Wno-deprecated-declarations")
        .flag_if_supported("-Wno-unused-parameter")
        .compile("cadapt_occt");
    println!("cargo:rustc-link-search=native={lib}");
    for tk in TOOLKITS {
        println!("cargo:rustc-link-lib=dylib={tk}");
    }
    for f in [
        "src/occt/ffi.rs",
        "../cpp/occt_facade.cpp",
        "../cpp/occt_facade.h",
        "../cpp/process_memory.cpp",
        "../cpp/process_memory.h",
    ] {
        println!("cargo:rerun-if-changed={f}");
    }
    println!("cargo:rerun-if-env-changed=OCCT_INCLUDE_DIR");
    println!("cargo:rerun-if-env-changed=OCCT_LIB_DIR");
}
