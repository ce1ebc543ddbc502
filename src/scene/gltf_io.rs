//! glTF 2.0 in (`.gltf` with external or base64 buffers, `.glb`) and out
//! (`.glb`, for the bundled models). Loading bakes the node hierarchy into
//! one mesh in marker space (glTF's y-up becomes z-up), checks every
//! accessor against its buffer before reading, and reports what it skipped.
#![forbid(unsafe_code)]

use super::mesh::{generate_normals, Mesh};
use crate::limits;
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
    if std::fs::metadata(path).is_ok_and(|m| !m.is_file()) {
        return Err(ModelError::Invalid(
            name,
            "is not a regular file (a model is a .gltf or .glb file)".into(),
        ));
    }
    let bytes = limits::read_capped(path, limits::MAX_MODEL_BYTES, "a model")
        .map_err(|e| ModelError::Invalid(format!("cannot read {name}"), e.to_string()))?;
    let gltf = parse(&bytes, &name)?;
    // The file's bytes are not needed past parsing (the GLB blob is copied).
    drop(bytes);
    load_gltf(gltf, path.parent(), &name)
}

/// Loads a model from memory; external files resolve inside `base` only
/// (none at all without one).
pub fn load_bytes(bytes: &[u8], base: Option<&Path>, name: &str) -> Result<Loaded, ModelError> {
    load_gltf(parse(bytes, name)?, base, name)
}

fn parse(bytes: &[u8], name: &str) -> Result<gltf::Gltf, ModelError> {
    let bad = |m: String| ModelError::Invalid(name.to_string(), m);
    // The JSON's size comes from the GLB header where there is one, so a huge
    // JSON chunk is refused before serde builds it.
    let json_len = match bytes {
        [b'g', b'l', b'T', b'F', _, _, _, _, _, _, _, _, a, b, c, d, ..] => {
            u32::from_le_bytes([*a, *b, *c, *d]) as u64
        }
        _ => bytes.len() as u64,
    };
    if json_len > limits::MAX_MODEL_JSON_BYTES {
        return Err(bad(format!(
            "its JSON is {json_len} bytes, over the {} limit",
            limits::bytes(limits::MAX_MODEL_JSON_BYTES)
        )));
    }
    let invalid = |e: gltf::Error| bad(format!("not a valid glTF/GLB file ({e})"));
    let gltf::Gltf { document, blob } =
        gltf::Gltf::from_slice_without_validation(bytes).map_err(invalid)?;
    let root = document.into_json();
    // gltf-json 1.4's validation reads a primitive's POSITION accessor
    // before checking its index (a panic on a bad index): check first.
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            if let Some(i) = prim
                .attributes
                .values()
                .map(|i| i.value())
                .find(|&i| i >= root.accessors.len())
            {
                return Err(bad(format!(
                    "mesh {m} primitive {p} names accessor {i}, past the {} accessors",
                    root.accessors.len()
                )));
            }
        }
    }
    let document = gltf::Document::from_json(root).map_err(invalid)?;
    Ok(gltf::Gltf { document, blob })
}

fn load_gltf(gltf: gltf::Gltf, base: Option<&Path>, name: &str) -> Result<Loaded, ModelError> {
    let bad = |m: String| ModelError::Invalid(name.to_string(), m);
    let gltf::Gltf {
        document: doc,
        blob,
    } = gltf;
    if let Some(ext) = doc.extensions_required().next() {
        return Err(bad(format!(
            "requires the glTF extension {}, which npr-ar does not support",
            limits::excerpt(ext)
        )));
    }
    let scene = doc
        .default_scene()
        .or_else(|| doc.scenes().next())
        .ok_or_else(|| bad("has no scene".into()))?;
    let roots = check_hierarchy(&doc, &scene).map_err(bad)?;
    let buffers = load_buffers(&doc, base, blob).map_err(bad)?;
    let mut out = Loaded {
        mesh: Mesh::default(),
        warnings: Vec::new(),
    };
    // A tree (checked above): every node is visited once, so both walks are
    // linear in the file's size. The first adds up the triangles from the
    // accessors' counts (instances included) before anything is built.
    let mut triangles = 0usize;
    let mut stack = roots.clone();
    while let Some(node) = stack.pop() {
        for prim in node.mesh().iter().flat_map(|m| m.primitives()) {
            triangles = triangles.saturating_add(triangle_count(&prim));
        }
        stack.extend(node.children());
    }
    if triangles > limits::MAX_TRIANGLES {
        return Err(bad(format!(
            "draws {triangles} triangles (all instances together), more than npr-ar's limit of {} for one model",
            limits::MAX_TRIANGLES
        )));
    }
    let mut stack: Vec<(gltf::Node, Mat4)> =
        roots.into_iter().map(|n| (n, y_up_to_z_up())).collect();
    while let Some((node, parent)) = stack.pop() {
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let world = parent * local;
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives() {
                add_primitive(&prim, &buffers, world, &mut out, name)?;
            }
        }
        for child in node.children() {
            stack.push((child, world));
        }
    }
    if out.mesh.indices.is_empty() {
        return Err(bad("contains no triangles to draw".into()));
    }
    Ok(out)
}

/// Triangles a primitive draws, from its accessors' counts (0 for points
/// and lines, which are skipped).
fn triangle_count(prim: &gltf::Primitive) -> usize {
    use gltf::mesh::Mode;
    let corners = match (prim.indices(), prim.get(&gltf::Semantic::Positions)) {
        (Some(a), _) | (None, Some(a)) => a.count(),
        (None, None) => 0,
    };
    match prim.mode() {
        Mode::Triangles => corners / 3,
        Mode::TriangleStrip | Mode::TriangleFan => corners.saturating_sub(2),
        _ => 0,
    }
}

/// glTF requires the nodes to form disjoint trees (at most one parent each,
/// scene roots without one). Checking that up front stops a node graph with
/// shared children from being walked once per path (exponential in depth)
/// and a cycle from being walked forever. Returns the scene's roots.
fn check_hierarchy<'a>(
    doc: &'a gltf::Document,
    scene: &gltf::Scene<'a>,
) -> Result<Vec<gltf::Node<'a>>, String> {
    let mut parent: Vec<Option<usize>> = vec![None; doc.nodes().len()];
    for node in doc.nodes() {
        for child in node.children() {
            let c = child.index();
            if let Some(p) = parent[c].replace(node.index()) {
                let n = node.index();
                return Err(if p == n {
                    format!("node {n} lists node {c} twice as a child (glTF nodes form trees)")
                } else {
                    format!(
                        "node {c} is a child of both node {p} and node {n} (glTF nodes form trees)"
                    )
                });
            }
        }
    }
    let mut listed = vec![false; parent.len()];
    let mut roots = Vec::new();
    for root in scene.nodes() {
        let r = root.index();
        if let Some(p) = parent[r] {
            return Err(format!(
                "the scene lists node {r}, which is a child of node {p}"
            ));
        }
        if std::mem::replace(&mut listed[r], true) {
            return Err(format!("the scene lists node {r} twice"));
        }
        roots.push(root);
    }
    Ok(roots)
}

/// Loads every buffer: the GLB's binary chunk, base64 `data:` URIs, or a
/// file inside the model's folder. Sizes come from `byteLength` and are
/// checked (total against the model limit, each file's length against its
/// declaration) before anything is read; nothing outside the folder, no
/// absolute path, `file:` URL, device or link out of the folder is opened.
fn load_buffers(
    doc: &gltf::Document,
    base: Option<&Path>,
    mut blob: Option<Vec<u8>>,
) -> Result<Vec<Vec<u8>>, String> {
    let mut total = 0u64;
    let mut out = Vec::new();
    for buffer in doc.buffers() {
        let i = buffer.index();
        let len = buffer.length() as u64;
        total += len;
        if total > limits::MAX_MODEL_BYTES {
            return Err(format!(
                "its buffers declare {total} bytes, over the {} limit",
                limits::bytes(limits::MAX_MODEL_BYTES)
            ));
        }
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => blob
                .take()
                .ok_or_else(|| format!("buffer {i} refers to a GLB binary chunk the file lacks"))?,
            gltf::buffer::Source::Uri(uri) => {
                read_uri(uri, base, len).map_err(|m| format!("buffer {i}: {m}"))?
            }
        };
        if (data.len() as u64) < len {
            return Err(format!(
                "buffer {i} holds {} bytes but declares a byteLength of {len}",
                data.len()
            ));
        }
        out.push(data);
    }
    Ok(out)
}

/// The bytes of a buffer URI, at most `len` of them.
fn read_uri(uri: &str, base: Option<&Path>, len: u64) -> Result<Vec<u8>, String> {
    let shown = limits::excerpt(uri);
    if let Some(rest) = uri.strip_prefix("data:") {
        let Some((_, data)) = rest.split_once(";base64,") else {
            return Err(format!("data URI {shown} is not base64"));
        };
        // Decoded size from the encoded length, checked before decoding.
        if data.len() as u64 / 4 * 3 > len + 3 {
            return Err(format!(
                "data URI holds more than its byteLength of {len} bytes"
            ));
        }
        return base64::decode(data).map_err(|e| format!("data URI is not valid base64 ({e})"));
    }
    let scheme = uri.split_once(':').map(|(s, _)| s).filter(|s| {
        s.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
            && s.chars()
                .all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))
    });
    if let Some(s) = scheme {
        return Err(format!(
            "URI {shown} has a scheme ({}:); only files beside the model are loaded",
            limits::excerpt(s)
        ));
    }
    let decoded = percent_encoding::percent_decode_str(uri)
        .decode_utf8()
        .map_err(|_| format!("URI {shown} is not UTF-8 once percent-decoded"))?;
    let rel = Path::new(decoded.as_ref());
    if rel.has_root() || decoded.contains('\0') {
        return Err(format!(
            "URI {shown} is an absolute path; only files beside the model are loaded"
        ));
    }
    let Some(base) = base else {
        return Err(format!(
            "URI {shown} names a file, but this model has no folder to look in"
        ));
    };
    let not_found = |e: std::io::Error| format!("cannot open {shown} beside the model ({e})");
    let folder = base
        .join(".")
        .canonicalize()
        .map_err(|e| format!("cannot resolve the model's folder ({e})"))?;
    // Canonical paths resolve `..` and links, so a link that leads out of
    // the folder is refused like a `../` path.
    let path = folder.join(rel).canonicalize().map_err(not_found)?;
    if !path.starts_with(&folder) {
        return Err(format!(
            "URI {shown} points outside the model's folder; only files beside the model are loaded"
        ));
    }
    let file = std::fs::File::open(&path).map_err(not_found)?;
    let meta = file.metadata().map_err(not_found)?;
    if !meta.is_file() {
        return Err(format!("URI {shown} is not a regular file"));
    }
    if meta.len() < len {
        return Err(format!(
            "{shown} holds {} bytes but the buffer declares a byteLength of {len}",
            meta.len()
        ));
    }
    let mut data = Vec::with_capacity(len as usize);
    std::io::Read::read_to_end(&mut std::io::Read::take(file, len), &mut data)
        .map_err(not_found)?;
    Ok(data)
}

/// What an accessor must be for its role (the glTF spec's allowed types);
/// checked so the gltf crate's readers never meet a type they assert on.
struct Expect {
    what: &'static str,
    dims: gltf::accessor::Dimensions,
    types: &'static [gltf::accessor::DataType],
}

const POSITION: Expect = Expect {
    what: "POSITION",
    dims: gltf::accessor::Dimensions::Vec3,
    types: &[gltf::accessor::DataType::F32],
};
const NORMAL: Expect = Expect {
    what: "NORMAL",
    dims: gltf::accessor::Dimensions::Vec3,
    types: &[gltf::accessor::DataType::F32],
};
const INDICES: Expect = Expect {
    what: "indices",
    dims: gltf::accessor::Dimensions::Scalar,
    types: &[
        gltf::accessor::DataType::U8,
        gltf::accessor::DataType::U16,
        gltf::accessor::DataType::U32,
    ],
};

/// glTF's own names: `componentType` with its number, `type`.
fn component_name(t: gltf::accessor::DataType) -> String {
    use gltf::accessor::DataType::*;
    let (name, code) = match t {
        I8 => ("BYTE", 5120),
        U8 => ("UNSIGNED_BYTE", 5121),
        I16 => ("SHORT", 5122),
        U16 => ("UNSIGNED_SHORT", 5123),
        U32 => ("UNSIGNED_INT", 5125),
        F32 => ("FLOAT", 5126),
    };
    format!("{name} ({code})")
}

fn type_name(d: gltf::accessor::Dimensions) -> &'static str {
    use gltf::accessor::Dimensions::*;
    match d {
        Scalar => "SCALAR",
        Vec2 => "VEC2",
        Vec3 => "VEC3",
        Vec4 => "VEC4",
        Mat2 => "MAT2",
        Mat3 => "MAT3",
        Mat4 => "MAT4",
    }
}

/// Checks an accessor's type, stride and extent against its buffer view
/// and buffer.
fn check_accessor(
    a: &gltf::Accessor,
    buffers: &[Vec<u8>],
    expect: &Expect,
    name: &str,
) -> Result<(), ModelError> {
    let what = expect.what;
    let bad = |m: String| {
        ModelError::Invalid(
            name.to_string(),
            format!("accessor {} ({what}): {m}", a.index()),
        )
    };
    if a.dimensions() != expect.dims || !expect.types.contains(&a.data_type()) {
        let allowed: Vec<String> = expect.types.iter().map(|t| component_name(*t)).collect();
        return Err(bad(format!(
            "is {} of {}; {what} must be {} of {}",
            type_name(a.dimensions()),
            component_name(a.data_type()),
            type_name(expect.dims),
            allowed.join(" or ")
        )));
    }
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
    if stride < elem {
        return Err(bad(format!(
            "buffer view {} has a byteStride of {stride}, less than the {elem}-byte element",
            view.index()
        )));
    }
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
    buffers: &[Vec<u8>],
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
    check_accessor(&pos_acc, buffers, &POSITION, name)?;
    let normal_acc = prim.get(&gltf::Semantic::Normals);
    if let Some(a) = &normal_acc {
        check_accessor(a, buffers, &NORMAL, name)?;
    }
    if let Some(a) = prim.indices() {
        check_accessor(&a, buffers, &INDICES, name)?;
    }
    // Counted for the whole model before building; per primitive here for
    // positions that no index uses.
    if pos_acc.count() > 3 * limits::MAX_TRIANGLES {
        return Err(bad(format!(
            "a primitive has {} vertices, more than npr-ar's limit of {}",
            pos_acc.count(),
            3 * limits::MAX_TRIANGLES
        )));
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
    // The position, not the value: messages never echo the file's bytes.
    if let Some(k) = raw_indices
        .iter()
        .position(|&i| i as usize >= positions.len())
    {
        return Err(bad(format!(
            "index number {k} points past the {} vertices",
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
