//! Debian ships `libshaderc_combined.a` without glslang and SPIRV-Tools, and
//! its `libshaderc.so` leaves their symbols undefined. The shaderc crate
//! (with `prefer-static-linking`) links the combined archive; this script adds
//! the archives it needs so that `build.rs` of npr-ar links without a
//! from-source shaderc build.
use std::path::Path;

const ARCHIVES: &[&str] = &[
    "glslang",
    "MachineIndependent",
    "OSDependent",
    "GenericCodeGen",
    "OGLCompiler",
    "SPIRV",
    "glslang-default-resource-limits",
    "SPIRV-Tools-opt",
    "SPIRV-Tools",
];

fn main() {
    println!("cargo:rerun-if-env-changed=GLSLANG_LIB_DIR");
    let dirs = [
        std::env::var("GLSLANG_LIB_DIR").unwrap_or_default(),
        "/usr/lib/x86_64-linux-gnu".into(),
        "/usr/lib/aarch64-linux-gnu".into(),
        "/usr/lib".into(),
        "/usr/local/lib".into(),
    ];
    let Some(dir) = dirs
        .iter()
        .filter(|d| !d.is_empty())
        .find(|d| Path::new(d).join("libglslang.a").exists())
    else {
        // Leave linking to shaderc-sys (e.g. a full libshaderc_combined.a
        // from the Vulkan SDK); the build fails with a clear link error
        // otherwise, and the README says which packages to install.
        println!("cargo:warning=libglslang.a not found; install glslang-dev and spirv-tools");
        return;
    };
    println!("cargo:rustc-link-search=native={dir}");
    for a in ARCHIVES {
        if Path::new(dir).join(format!("lib{a}.a")).exists() {
            println!("cargo:rustc-link-lib=static={a}");
        }
    }
    println!("cargo:rustc-link-lib=dylib=stdc++");
}
