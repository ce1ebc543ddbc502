//! glTF loading: the node hierarchy, index types, generated normals, every
//! container form, and clear errors for broken files.
use npr_ar::scene::gltf_io::{self, glb};
use serde_json::json;

/// A unit quad in the glTF x-y plane (two triangles), as bytes + accessors.
struct Quad {
    json: serde_json::Value,
    bin: Vec<u8>,
}

fn quad(index_type: Option<u32>, with_normals: bool) -> Quad {
    let positions: [[f32; 3]; 4] = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    let mut bin = Vec::new();
    for p in positions {
        for f in p {
            bin.extend_from_slice(&f.to_le_bytes());
        }
    }
    let mut views = vec![json!({"buffer": 0, "byteOffset": 0, "byteLength": 48})];
    let mut accessors = vec![
        json!({"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
        "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]}),
    ];
    let mut attributes = json!({"POSITION": 0});
    if with_normals {
        let off = bin.len();
        for _ in 0..4 {
            for f in [0.0f32, 0.0, 1.0] {
                bin.extend_from_slice(&f.to_le_bytes());
            }
        }
        views.push(json!({"buffer": 0, "byteOffset": off, "byteLength": 48}));
        accessors.push(json!({"bufferView": views.len() - 1, "componentType": 5126, "count": 4, "type": "VEC3"}));
        attributes["NORMAL"] = json!(accessors.len() - 1);
    }
    let mut primitive = json!({"attributes": attributes});
    let idx: [u32; 6] = [0, 1, 2, 0, 2, 3];
    if let Some(ct) = index_type {
        let off = bin.len();
        for i in idx {
            match ct {
                5121 => bin.push(i as u8),
                5123 => bin.extend_from_slice(&(i as u16).to_le_bytes()),
                _ => bin.extend_from_slice(&i.to_le_bytes()),
            }
        }
        let len = bin.len() - off;
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        views.push(json!({"buffer": 0, "byteOffset": off, "byteLength": len}));
        accessors.push(json!({"bufferView": views.len() - 1, "componentType": ct, "count": 6, "type": "SCALAR"}));
        primitive["indices"] = json!(accessors.len() - 1);
    } else {
        // Without indices the six corners are listed as vertices.
        let mut b2 = Vec::new();
        for i in idx {
            for f in positions[i as usize] {
                b2.extend_from_slice(&f.to_le_bytes());
            }
        }
        bin = b2;
        views = vec![json!({"buffer": 0, "byteOffset": 0, "byteLength": 72})];
        accessors = vec![
            json!({"bufferView": 0, "componentType": 5126, "count": 6, "type": "VEC3",
            "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]}),
        ];
        primitive = json!({"attributes": {"POSITION": 0}});
    }
    let json = json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [primitive]}],
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": views,
        "accessors": accessors,
    });
    Quad { json, bin }
}

fn load_glb(q: &Quad) -> Result<gltf_io::Loaded, gltf_io::ModelError> {
    gltf_io::load_bytes(&glb(&q.json.to_string(), &q.bin), None, "test.glb")
}

fn dir(name: &str) -> std::path::PathBuf {
    let d = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("gltf")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn every_index_type_and_none() {
    for ct in [Some(5121), Some(5123), Some(5125), None] {
        let m = load_glb(&quad(ct, true)).unwrap().mesh;
        assert_eq!(m.triangle_count(), 2, "{ct:?}");
    }
}

#[test]
fn y_up_becomes_z_up_and_normals_are_generated() {
    let m = load_glb(&quad(Some(5125), false)).unwrap().mesh;
    for v in &m.vertices {
        // glTF +z (the quad's normal) is marker -y; glTF y is marker z.
        assert!(
            (v.normal[1] + 1.0).abs() < 1e-5 && v.normal[0].abs() < 1e-5,
            "{:?}",
            v.normal
        );
        assert!(v.position[1].abs() < 1e-6);
    }
    let top = m
        .vertices
        .iter()
        .map(|v| v.position[2])
        .fold(f32::MIN, f32::max);
    assert!((top - 1.0).abs() < 1e-6);
}

#[test]
fn node_transforms_place_every_instance() {
    let mut q = quad(Some(5123), true);
    q.json["nodes"] = json!([
        {"children": [1, 2], "translation": [0.0, 0.0, 0.0]},
        {"mesh": 0, "translation": [-3.0, 0.0, 0.0]},
        {"mesh": 0, "translation": [3.0, 0.0, 0.0], "scale": [2.0, 2.0, 2.0]}
    ]);
    let m = load_glb(&q).unwrap().mesh;
    assert_eq!(m.triangle_count(), 4);
    let xs: Vec<f32> = m.vertices.iter().map(|v| v.position[0]).collect();
    let (min, max) = (
        xs.iter().cloned().fold(f32::MAX, f32::min),
        xs.iter().cloned().fold(f32::MIN, f32::max),
    );
    assert_eq!((min, max), (-3.0, 5.0));
}

#[test]
fn gltf_with_bin_file_and_with_base64() {
    let d = dir("forms");
    let mut q = quad(Some(5125), true);
    std::fs::write(d.join("quad.bin"), &q.bin).unwrap();
    q.json["buffers"][0]["uri"] = json!("quad.bin");
    std::fs::write(d.join("quad.gltf"), q.json.to_string()).unwrap();
    assert_eq!(
        gltf_io::load(&d.join("quad.gltf"))
            .unwrap()
            .mesh
            .triangle_count(),
        2
    );

    let b64 = base64_encode(&q.bin);
    q.json["buffers"][0]["uri"] = json!(format!("data:application/octet-stream;base64,{b64}"));
    std::fs::write(d.join("embedded.gltf"), q.json.to_string()).unwrap();
    assert_eq!(
        gltf_io::load(&d.join("embedded.gltf"))
            .unwrap()
            .mesh
            .triangle_count(),
        2
    );

    // A missing .bin is a clear error.
    q.json["buffers"][0]["uri"] = json!("missing.bin");
    std::fs::write(d.join("missing.gltf"), q.json.to_string()).unwrap();
    let e = gltf_io::load(&d.join("missing.gltf"))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("buffer 0") && e.contains("missing.bin"), "{e}");
}

fn base64_encode(data: &[u8]) -> String {
    const T: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in data.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(T[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

#[test]
fn broken_files_give_clear_errors() {
    let err = |q: &Quad| load_glb(q).err().expect("should fail").to_string();
    // Accessor offset past its view.
    let mut q = quad(Some(5125), true);
    q.json["accessors"][0]["byteOffset"] = json!(40);
    let e = err(&q);
    assert!(e.contains("accessor 0") && e.contains("POSITION"), "{e}");
    // View past the buffer.
    let mut q = quad(Some(5125), true);
    q.json["bufferViews"][0]["byteLength"] = json!(4000);
    assert!(err(&q).contains("buffer view"), "{}", err(&q));
    // Index past the vertices: its place is named, not its value (a
    // message never echoes the file's bytes).
    let mut q = quad(Some(5125), true);
    let off = 96;
    q.bin[off..off + 4].copy_from_slice(&77u32.to_le_bytes());
    assert!(
        err(&q).contains("index number 0 points past the 4 vertices"),
        "{}",
        err(&q)
    );
    // NaN positions.
    let mut q = quad(Some(5125), true);
    q.bin[0..4].copy_from_slice(&f32::NAN.to_le_bytes());
    assert!(err(&q).contains("NaN"), "{}", err(&q));
    // A required extension (Draco).
    let mut q = quad(Some(5125), true);
    q.json["extensionsRequired"] = json!(["KHR_draco_mesh_compression"]);
    q.json["extensionsUsed"] = json!(["KHR_draco_mesh_compression"]);
    assert!(
        err(&q).contains("KHR_draco_mesh_compression"),
        "{}",
        err(&q)
    );
    // Truncated and garbage .glb.
    let bytes = glb(
        &quad(Some(5125), true).json.to_string(),
        &quad(Some(5125), true).bin,
    );
    for cut in [bytes.len() / 2, 10, 0] {
        let e = gltf_io::load_bytes(&bytes[..cut], None, "cut.glb")
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("cut.glb"), "{e}");
    }
    // Only points: nothing to draw, with the skip reported.
    let mut q = quad(None, false);
    q.json["meshes"][0]["primitives"][0]["mode"] = json!(0);
    assert!(err(&q).contains("no triangles"), "{}", err(&q));
}

#[test]
fn points_beside_triangles_are_a_warning() {
    let mut q = quad(Some(5125), true);
    let tri = q.json["meshes"][0]["primitives"][0].clone();
    let mut points = tri.clone();
    points["mode"] = json!(0);
    q.json["meshes"][0]["primitives"] = json!([tri, points]);
    let l = load_glb(&q).unwrap();
    assert_eq!(l.mesh.triangle_count(), 2);
    assert!(
        l.warnings.iter().any(|w| w.contains("Points")),
        "{:?}",
        l.warnings
    );
}
