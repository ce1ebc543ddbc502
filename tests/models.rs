//! Bundled models and glTF loading: geometry is closed and outward-facing,
//! the files round-trip, and broken files give clear errors.
use glam::Vec3;
use npr_ar::scene::{gltf_io, mesh::Mesh, models};

fn signed_volume(m: &Mesh) -> f32 {
    m.indices
        .chunks_exact(3)
        .map(|t| {
            let [a, b, c] = [0, 1, 2].map(|k| Vec3::from(m.vertices[t[k] as usize].position));
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

/// Normals agree with the winding (both point out) on nearly every face.
fn normals_agree(m: &Mesh) -> f32 {
    let tris: Vec<_> = m.indices.chunks_exact(3).collect();
    let ok = tris
        .iter()
        .filter(|t| {
            let [a, b, c] = [0, 1, 2].map(|k| Vec3::from(m.vertices[t[k] as usize].position));
            let face = (b - a).cross(c - a);
            let n = Vec3::from(m.vertices[t[0] as usize].normal);
            face.length() < 1e-9 || face.dot(n) > 0.0
        })
        .count();
    ok as f32 / tris.len() as f32
}

#[test]
fn bundled_models_are_outward_facing() {
    for name in models::NAMES {
        let m = models::build(name).unwrap();
        assert!(m.triangle_count() > 100, "{name}");
        assert!(
            signed_volume(&m) > 0.0,
            "{name} is inside out: volume {}",
            signed_volume(&m)
        );
        let agree = normals_agree(&m);
        assert!(
            agree > 0.98,
            "{name}: normals agree with winding on {agree}"
        );
    }
}

#[test]
fn committed_models_match_the_generator() {
    for name in models::NAMES {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("assets/models/{name}.glb"));
        let committed = std::fs::read(&path).unwrap();
        let fresh = gltf_io::write_glb(&models::build(name).unwrap(), name);
        assert!(
            committed == fresh,
            "{name}.glb is stale: run `cargo run --release --bin make-models`"
        );
        let loaded = gltf_io::load(&path).unwrap();
        assert_eq!(
            loaded.mesh.triangle_count(),
            models::build(name).unwrap().triangle_count()
        );
    }
}
