//! glTF 2.0 in (`.gltf` with external or base64 buffers, `.glb`) and out
//! (`.glb`, for the bundled models). Loading bakes the node hierarchy into
//! one mesh in marker space (glTF's y-up becomes z-up), checks every
//! accessor against its buffer before reading, and reports what it skipped.
#![forbid(unsafe_code)]

use super::mesh::{generate_normals, Mesh};
use glam::{Mat3, Mat4, Vec3};
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{0}: {1}")]
    Invalid(String, String),
    #[error("cannot read {0}: {1}")]
    Read(String, std::io::Error),
}

/// A loaded model and what was skipped on the way.
pub struct Loaded {
    pub mesh: Mesh,
    pub warnings: Vec<String>,
}

/// Crease angle for generated normals: sharper edges stay hard.
pub const CREASE_DEG: f32 = 40.0;

/// glTF (y up) to marker space (z up): a +90 degree turn about x.
pub fn y_up_to_z_up() -> Mat4 {
    Mat4::from_cols_array(&[
        1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
    ])
}

pub fn load(path: &Path) -> Result<Loaded, ModelError> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| ModelError::Read(name.clone(), e))?;
    load_bytes(&bytes, path.parent(), &name)
}

pub fn load_bytes(bytes: &[u8], base: Option<&Path>, name: &str) -> Result<Loaded, ModelError> {
    let bad = |m: String| ModelError::Invalid(name.to_string(), m);
    let gltf = gltf::Gltf::from_slice(bytes)
        .map_err(|e| bad(format!("not a valid glTF/GLB file ({e})")))?;
    if let Some(ext) = gltf.document.extensions_required().next() {
        return Err(bad(format!(
            "requires the glTF extension {ext}, which npr-ar does not support"
        )));
    }
    let buffers = gltf::import_buffers(&gltf.document, base, gltf.blob.clone())
        .map_err(|e| bad(format!("cannot load its buffers ({e})")))?;
    let doc = &gltf.document;
    let scene = doc
        .default_scene()
        .or_else(|| doc.scenes().next())
        .ok_or_else(|| bad("has no scene".into()))?;
    let mut out = Loaded {
        mesh: Mesh::default(),
        warnings: Vec::new(),
    };
    let mut stack: Vec<(gltf::Node, Mat4, usize)> =
        scene.nodes().map(|n| (n, y_up_to_z_up(), 0)).collect();
    while let Some((node, parent, depth)) = stack.pop() {
        if depth > 64 {
            return Err(bad("node hierarchy deeper than 64 (a cycle?)".into()));
        }
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let world = parent * local;
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives() {
                add_primitive(&prim, &buffers, world, &mut out, name)?;
            }
        }
        for child in node.children() {
            stack.push((child, world, depth + 1));
        }
    }
    if out.mesh.indices.is_empty() {
        return Err(bad("contains no triangles to draw".into()));
    }
    Ok(out)
}

/// Checks that an accessor lies inside its buffer view and buffer.
fn check_accessor(
    a: &gltf::Accessor,
    buffers: &[gltf::buffer::Data],
    what: &str,
    name: &str,
) -> Result<(), ModelError> {
    let bad = |m: String| {
        ModelError::Invalid(
            name.to_string(),
            format!("accessor {} ({what}): {m}", a.index()),
        )
    };
    if a.sparse().is_some() {
        return Err(bad("sparse accessors are not supported".into()));
    }
    let Some(view) = a.view() else {
        return Err(bad("has no buffer view".into()));
    };
    let buffer = buffers
        .get(view.buffer().index())
        .ok_or_else(|| bad("buffer missing".into()))?;
    let view_end = view.offset() as u64 + view.length() as u64;
    if view_end > buffer.len() as u64 {
        return Err(bad(format!(
            "buffer view {} ends at byte {view_end}, past its buffer's {} bytes",
            view.index(),
            buffer.len()
        )));
    }
    let elem = a.size() as u64;
    let stride = view.stride().map_or(elem, |s| s as u64);
    if a.count() > 0 {
        let end = a.offset() as u64 + stride * (a.count() as u64 - 1) + elem;
        if end > view.length() as u64 {
            return Err(bad(format!(
                "reads {end} bytes from a {}-byte buffer view",
                view.length()
            )));
        }
    }
    Ok(())
}

fn add_primitive(
    prim: &gltf::Primitive,
    buffers: &[gltf::buffer::Data],
    world: Mat4,
    out: &mut Loaded,
    name: &str,
) -> Result<(), ModelError> {
    use gltf::mesh::Mode;
    let bad = |m: String| ModelError::Invalid(name.to_string(), m);
    let mode = prim.mode();
    if !matches!(
        mode,
        Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
    ) {
        out.warnings.push(format!(
            "skipped a {mode:?} primitive (only triangles are drawn)"
        ));
        return Ok(());
    }
    let pos_acc = prim
        .get(&gltf::Semantic::Positions)
        .ok_or_else(|| bad("a primitive has no POSITION".into()))?;
    check_accessor(&pos_acc, buffers, "POSITION", name)?;
    let normal_acc = prim.get(&gltf::Semantic::Normals);
    if let Some(a) = &normal_acc {
        check_accessor(a, buffers, "NORMAL", name)?;
    }
    if let Some(a) = prim.indices() {
        check_accessor(&a, buffers, "indices", name)?;
    }
    let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d[..]));
    let positions: Vec<[f32; 3]> = reader
        .read_positions()
        .ok_or_else(|| bad("unreadable POSITION".into()))?
        .collect();
    if positions.iter().flatten().any(|v| !v.is_finite()) {
        return Err(bad("POSITION holds NaN or infinite values".into()));
    }
    let raw_indices: Vec<u32> = match reader.read_indices() {
        Some(i) => i.into_u32().collect(),
        None => (0..positions.len() as u32).collect(),
    };
    if let Some(&i) = raw_indices.iter().find(|&&i| i as usize >= positions.len()) {
        return Err(bad(format!(
            "index {i} is past the {} vertices",
            positions.len()
        )));
    }
    let indices: Vec<u32> = match mode {
        Mode::Triangles => raw_indices.chunks_exact(3).flatten().copied().collect(),
        Mode::TriangleStrip => (2..raw_indices.len())
            .flat_map(|k| {
                let (a, b, c) = (raw_indices[k - 2], raw_indices[k - 1], raw_indices[k]);
                if k % 2 == 0 {
                    [a, b, c]
                } else {
                    [b, a, c]
                }
            })
            .collect(),
        _ => (2..raw_indices.len())
            .flat_map(|k| [raw_indices[0], raw_indices[k - 1], raw_indices[k]])
            .collect(),
    };
    let base = prim.material().pbr_metallic_roughness().base_color_factor();
    let color = [base[0], base[1], base[2]];
    let normal_matrix = Mat3::from_mat4(world).inverse().transpose();
    let world_pos: Vec<[f32; 3]> = positions
        .iter()
        .map(|p| world.transform_point3(Vec3::from(*p)).to_array())
        .collect();
    let mesh = match normal_acc.and_then(|_| reader.read_normals()) {
        Some(normals) => {
            let normals: Vec<[f32; 3]> = normals.collect();
            if normals.len() != positions.len() {
                return Err(bad("NORMAL and POSITION counts differ".into()));
            }
            let mut m = Mesh::default();
            for &i in &indices {
                let n = (normal_matrix * Vec3::from(normals[i as usize])).normalize_or_zero();
                m.vertices.push(super::mesh::Vertex {
                    position: world_pos[i as usize],
                    normal: n.to_array(),
                    color,
                });
                m.indices.push(m.vertices.len() as u32 - 1);
            }
            m
        }
        None => {
            // A mirroring transform flips the winding; generate_normals follows it.
            let colors = vec![color; world_pos.len()];
            generate_normals(&world_pos, &indices, &colors, CREASE_DEG)
        }
    };
    if world.determinant() < 0.0 {
        out.warnings
            .push("a mirrored node: its winding is reversed".into());
    }
    out.mesh.append(&mesh);
    Ok(())
}

/// Writes `mesh` as a binary glTF (`.glb`) with one node, positions,
/// normals, u32 indices and one material. Marker space (z up) is turned
/// back into glTF's y up.
pub fn write_glb(mesh: &Mesh, name: &str) -> Vec<u8> {
    let to_y_up = y_up_to_z_up().inverse();
    let mut bin = Vec::new();
    let (mut min, mut max) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for v in &mesh.vertices {
        let p = to_y_up.transform_point3(Vec3::from(v.position)).to_array();
        for k in 0..3 {
            min[k] = min[k].min(p[k]);
            max[k] = max[k].max(p[k]);
            bin.extend_from_slice(&p[k].to_le_bytes());
        }
    }
    let normals_offset = bin.len();
    for v in &mesh.vertices {
        let n = to_y_up.transform_vector3(Vec3::from(v.normal)).to_array();
        for x in n {
            bin.extend_from_slice(&x.to_le_bytes());
        }
    }
    let indices_offset = bin.len();
    for i in &mesh.indices {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    let total = bin.len();
    let color = mesh.vertices.first().map_or([0.75; 3], |v| v.color);
    let json = serde_json::json!({
        "asset": { "version": "2.0", "generator": "npr-ar make-models" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0, "name": name }],
        "meshes": [{ "name": name, "primitives": [{
            "attributes": { "POSITION": 0, "NORMAL": 1 }, "indices": 2, "material": 0 }] }],
        "materials": [{ "pbrMetallicRoughness": {
            "baseColorFactor": [color[0], color[1], color[2], 1.0], "metallicFactor": 0.0 } }],
        "buffers": [{ "byteLength": total }],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": normals_offset, "target": 34962 },
            { "buffer": 0, "byteOffset": normals_offset, "byteLength": indices_offset - normals_offset, "target": 34962 },
            { "buffer": 0, "byteOffset": indices_offset, "byteLength": total - indices_offset, "target": 34963 }
        ],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": mesh.vertices.len(), "type": "VEC3", "min": min, "max": max },
            { "bufferView": 1, "componentType": 5126, "count": mesh.vertices.len(), "type": "VEC3" },
            { "bufferView": 2, "componentType": 5125, "count": mesh.indices.len(), "type": "SCALAR" }
        ]
    });
    glb(&json.to_string(), &bin)
}

/// Packs a JSON chunk and a binary chunk into a GLB container.
pub fn glb(json: &str, bin: &[u8]) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + if b.is_empty() { 0 } else { 8 + b.len() };
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    if !b.is_empty() {
        out.extend_from_slice(&(b.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&b);
    }
    out
}
