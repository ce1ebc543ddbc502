//! Writes the bundled models to assets/models/ (`cargo run --bin make-models`).
#![forbid(unsafe_code)]

use npr_ar::scene::{gltf_io, models};

fn main() -> std::io::Result<()> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/models");
    std::fs::create_dir_all(&dir)?;
    for name in models::NAMES {
        let mesh = models::build(name).expect("bundled model");
        let path = dir.join(format!("{name}.glb"));
        std::fs::write(&path, gltf_io::write_glb(&mesh, name))?;
        println!("{}: {} triangles", path.display(), mesh.triangle_count());
    }
    Ok(())
}
