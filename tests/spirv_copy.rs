//! `spirv/` is a committed copy of what build.rs compiles from `glsl/`, for
//! readers and diff review; this keeps it in step.
#[test]
fn spirv_copy_in_step() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("spirv");
    let mut stale = Vec::new();
    for (name, bytes) in npr_ar::shaders::SHADERS {
        match std::fs::read(dir.join(format!("{name}.spv"))) {
            Ok(copy) if copy == *bytes => {}
            _ => stale.push(*name),
        }
    }
    let committed = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "spv"))
        .count();
    assert!(
        stale.is_empty() && committed == npr_ar::shaders::SHADERS.len(),
        "spirv/ is out of step with glsl/ ({stale:?}); run `NPR_WRITE_SPIRV=1 cargo build` and commit spirv/"
    );
}
