//! Empty on purpose: this crate exists for its build script, which tells the
//! linker where the static glslang and SPIRV-Tools archives are.
