//! Hostile input: every parser on mutated valid inputs (no panic, bounded
//! memory and time), and each finding of the hostile-inputs review as a
//! regression test (a model that reads other files, a node graph that
//! explodes, bombs, unbounded reads, silent wrong results, late failures).
mod common;

use common::bin::{fails_with, npr, tmp_dir};
use npr_ar::io::y4m::Y4mReader;
use npr_ar::scene::gltf_io::{self, glb};
use proptest::prelude::*;
use serde_json::json;
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Counts live heap bytes and their peak, so a test can bound what one
/// parse allocates.
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let p = System.alloc(l);
        if !p.is_null() {
            let now = LIVE.fetch_add(l.size(), Ordering::Relaxed) + l.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l);
        LIVE.fetch_sub(l.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, size: usize) -> *mut u8 {
        let q = System.realloc(p, l, size);
        if !q.is_null() {
            LIVE.fetch_sub(l.size(), Ordering::Relaxed);
            let now = LIVE.fetch_add(size, Ordering::Relaxed) + size;
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        q
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// The tests of this file run one at a time (the counter is global): each
/// plain test holds this for its whole run, each property-test case for
/// its parse.
static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs `f` and returns the most heap it held at once beyond what was live
/// before, and how long it took.
fn measured<T>(f: impl FnOnce() -> T) -> (T, usize, Duration) {
    let before = LIVE.load(Ordering::Relaxed);
    PEAK.store(before, Ordering::Relaxed);
    let t = Instant::now();
    let r = f();
    let peak = PEAK.load(Ordering::Relaxed).saturating_sub(before);
    (r, peak, t.elapsed())
}

/// The message of a result that must be an error.
fn err_text<T, E: std::fmt::Display>(r: Result<T, E>) -> String {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    }
}

/// What one parse of a few-KB input may cost.
const MAX_PARSE_BYTES: usize = 64 << 20;
const MAX_PARSE_TIME: Duration = Duration::from_secs(2);

// --- valid seeds ------------------------------------------------------------

/// A unit quad (two triangles) with u32 indices: positions then indices.
fn quad_bin() -> Vec<u8> {
    let mut b = Vec::new();
    for p in [
        [0.0f32, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ] {
        for f in p {
            b.extend_from_slice(&f.to_le_bytes());
        }
    }
    for i in [0u32, 1, 2, 0, 2, 3] {
        b.extend_from_slice(&i.to_le_bytes());
    }
    b
}

fn quad_json(uri: Option<&str>) -> serde_json::Value {
    let mut buffer = json!({"byteLength": 72});
    if let Some(u) = uri {
        buffer["uri"] = json!(u);
    }
    json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"children": [1], "translation": [0.0, 1.0, 0.0]}, {"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [buffer],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 24}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
             "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]},
            {"bufferView": 1, "componentType": 5125, "count": 6, "type": "SCALAR"}
        ]
    })
}

fn quad_glb() -> Vec<u8> {
    glb(&quad_json(None).to_string(), &quad_bin())
}

fn y4m_seed(chroma: &str) -> Vec<u8> {
    let c = match chroma {
        "444" => npr_ar::io::y4m::Chroma::C444,
        "mono" => npr_ar::io::y4m::Chroma::Mono,
        _ => npr_ar::io::y4m::Chroma::C420,
    };
    let mut v = format!("YUV4MPEG2 W16 H8 F30:1 Ip A1:1 C{chroma}\n").into_bytes();
    for t in 0..2 {
        v.extend_from_slice(b"FRAME\n");
        v.extend(npr_ar::io::y4m::from_rgba(
            &npr_ar::demo::scene(16, 8, t as f32, 1),
            c,
        ));
    }
    v
}

fn patt_seed() -> String {
    let sample: Vec<f32> = (0..16 * 16 * 3).map(|i| (i * 37 % 256) as f32).collect();
    npr_ar::tracking::template::Pattern::from_sample("seed", sample).to_patt()
}

const INTRINSICS_YAML: &str = "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 600., 0., 319.5, 0., 600., 239.5, 0., 0., 1. ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0.1, -0.2, 0., 0., 0. ]\n";
const INTRINSICS_JSON: &str = r#"{"image_width": 640, "image_height": 480, "camera_matrix": [[600, 0, 319.5], [0, 600, 239.5], [0, 0, 1]], "distortion_coefficients": [0.1, -0.2, 0, 0, 0]}"#;

fn image_seed(format: image::ImageFormat) -> Vec<u8> {
    let f = npr_ar::demo::scene(32, 24, 0.0, 1);
    let img = image::RgbaImage::from_raw(32, 24, f.rgba).unwrap();
    let mut out = std::io::Cursor::new(Vec::new());
    if format == image::ImageFormat::Jpeg {
        image::DynamicImage::ImageRgba8(img)
            .to_rgb8()
            .write_to(&mut out, format)
            .unwrap();
    } else {
        img.write_to(&mut out, format).unwrap();
    }
    out.into_inner()
}

// --- mutations --------------------------------------------------------------

/// Tokens a hostile file might carry where a number or a name belongs.
const TOKENS: &[&[u8]] = &[
    b"99999999999",
    b"4294967295",
    b"-1",
    b"0",
    b"1e308",
    b"nan",
    b"inf",
    b"\xff\xfe",
    b"\"",
    b"[",
    b"{",
    b"\r\n",
    b"%2F..%2F",
    b"../",
    b"/dev/zero",
];

#[derive(Clone, Debug)]
enum Mutation {
    Flip(prop::sample::Index, u8),
    Set(prop::sample::Index, u8),
    Delete(prop::sample::Index, usize),
    Insert(prop::sample::Index, prop::sample::Index),
    Duplicate(prop::sample::Index, usize),
    Truncate(prop::sample::Index),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    use prop::sample::Index;
    prop_oneof![
        (any::<Index>(), 1..=255u8).prop_map(|(i, x)| Mutation::Flip(i, x)),
        (
            any::<Index>(),
            prop::sample::select(vec![0u8, 0xff, 0x7f, 0x80, b'9', b' '])
        )
            .prop_map(|(i, x)| Mutation::Set(i, x)),
        (any::<Index>(), 1..64usize).prop_map(|(i, n)| Mutation::Delete(i, n)),
        (any::<Index>(), any::<Index>()).prop_map(|(i, t)| Mutation::Insert(i, t)),
        (any::<Index>(), 1..256usize).prop_map(|(i, n)| Mutation::Duplicate(i, n)),
        any::<Index>().prop_map(Mutation::Truncate),
    ]
}

fn apply(seed: &[u8], ops: &[Mutation]) -> Vec<u8> {
    let mut v = seed.to_vec();
    for op in ops {
        if v.is_empty() {
            break;
        }
        match op {
            Mutation::Flip(i, x) => {
                let k = i.index(v.len());
                v[k] ^= x;
            }
            Mutation::Set(i, x) => {
                let k = i.index(v.len());
                v[k] = *x;
            }
            Mutation::Delete(i, n) => {
                let k = i.index(v.len());
                let end = (k + n).min(v.len());
                v.drain(k..end);
            }
            Mutation::Insert(i, t) => {
                let k = i.index(v.len() + 1);
                let tok = TOKENS[t.index(TOKENS.len())];
                v.splice(k..k, tok.iter().copied());
            }
            Mutation::Duplicate(i, n) => {
                let k = i.index(v.len());
                let end = (k + n).min(v.len());
                let chunk = v[k..end].to_vec();
                v.splice(k..k, chunk);
            }
            Mutation::Truncate(i) => {
                let k = i.index(v.len());
                v.truncate(k);
            }
        }
    }
    v
}

/// `seed` with one to eight mutations.
fn mutated(seed: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    prop::collection::vec(mutation(), 1..8).prop_map(move |ops| apply(&seed, &ops))
}

/// Parses `input` with `parse`, asserting it neither panics (proptest
/// reports a panic as a failure) nor holds much memory or time.
fn bounded<T>(what: &str, input: &[u8], parse: impl FnOnce(&[u8]) -> T) -> T {
    let _serial = serial();
    let (r, peak, time) = measured(|| parse(input));
    assert!(
        peak <= MAX_PARSE_BYTES,
        "{what}: a {}-byte input held {peak} bytes",
        input.len()
    );
    assert!(
        time <= MAX_PARSE_TIME,
        "{what}: a {}-byte input took {time:?}",
        input.len()
    );
    r
}

/// 1000 cases per parser in the suite; `PROPTEST_CASES=100000` for a long hunt.
fn config() -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1000);
    ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

fn read_y4m(bytes: &[u8]) -> usize {
    let Ok(mut r) = Y4mReader::new(std::io::Cursor::new(bytes.to_vec()), "fuzz") else {
        return 0;
    };
    let mut n = 0;
    while let Ok(Some(_)) = r.next_frame() {
        n += 1;
    }
    n
}

const BOARD_TOML: &str = "family = \"tag36h11\"\ncolumns = 6\nrows = 4\nfirst_id = 0\ntag_size_mm = 30\nspacing_mm = 7.5\n";
const SCENE_TOML: &str = "[[object]]\nmarker = 0\nmodel = \"teapot\"\nsize = 1.2\nrotation = [0, 0, 90]\n\n[[object]]\nmarker = 3\nmarker_size = 0.05\nmodel = \"torus-knot\"\noffset = [0.0, 0.0, 0.01]\nshading = \"gooch\"\n";

proptest! {
    #![proptest_config(config())]

    #[test]
    fn y4m_survives_mutation(
        input in prop::sample::select(vec!["420jpeg", "444", "mono"]).prop_flat_map(|c| mutated(y4m_seed(c)))
    ) {
        bounded("Y4M", &input, read_y4m);
    }

    #[test]
    fn style_toml_survives_mutation(
        input in prop::sample::select(npr_ar::style::BUILTIN.iter().map(|(_, t)| t.as_bytes().to_vec()).collect::<Vec<_>>())
            .prop_flat_map(mutated)
    ) {
        bounded("style", &input, |b| {
            let _ = npr_ar::style::Style::parse(&String::from_utf8_lossy(b), "fuzz.toml");
        });
    }

    #[test]
    fn patt_survives_mutation(input in mutated(patt_seed().into_bytes())) {
        bounded(".patt", &input, |b| {
            let _ = npr_ar::tracking::template::Pattern::parse(&String::from_utf8_lossy(b), "fuzz.patt");
        });
    }

    #[test]
    fn intrinsics_survive_mutation(
        input in prop::sample::select(vec![INTRINSICS_YAML.as_bytes().to_vec(), INTRINSICS_JSON.as_bytes().to_vec()])
            .prop_flat_map(mutated)
    ) {
        bounded("intrinsics", &input, |b| {
            if let Ok(k) = npr_ar::tracking::intrinsics::Intrinsics::parse(&String::from_utf8_lossy(b), "fuzz", 640, 480) {
                assert!(k.fx.is_finite() && k.fx > 0.0 && k.fy.is_finite() && k.fy > 0.0, "{k:?}");
            }
        });
    }

    #[test]
    fn board_and_scene_files_survive_mutation(
        input in prop::sample::select(vec![BOARD_TOML.as_bytes().to_vec(), SCENE_TOML.as_bytes().to_vec()])
            .prop_flat_map(mutated)
    ) {
        bounded("board/scene", &input, |b| {
            let text = String::from_utf8_lossy(b);
            if let Ok(board) = npr_ar::tracking::board::Board::parse(&text, "fuzz.toml") {
                // What is accepted is small enough to print and track.
                assert!(board.columns * board.rows <= 32 * 32 && board.tag_size > 0.0, "{board:?}");
            }
            // A scene may only name files inside its own (empty) folder.
            let _ = npr_ar::scene::layout::Scene::parse(&text, "fuzz.toml", std::path::Path::new("/nonexistent-npr-scene"));
        });
    }

    #[test]
    fn gltf_json_survives_mutation(input in mutated(quad_json(None).to_string().into_bytes())) {
        bounded("glTF JSON", &input, |b| {
            let _ = gltf_io::load_bytes(b, None, "fuzz.gltf");
        });
    }

    #[test]
    fn glb_survives_mutation(input in mutated(quad_glb())) {
        bounded("GLB", &input, |b| {
            if let Ok(m) = gltf_io::load_bytes(b, None, "fuzz.glb") {
                assert!(m.mesh.vertices.iter().all(|v| v.position.iter().all(|x| x.is_finite())));
            }
        });
    }

    #[test]
    fn png_and_jpeg_survive_mutation(
        input in prop::sample::select(vec![image_seed(image::ImageFormat::Png), image_seed(image::ImageFormat::Jpeg)])
            .prop_flat_map(mutated)
    ) {
        bounded("image", &input, |b| {
            if let Ok(f) = npr_ar::io::decode_image_bytes(b) {
                assert_eq!(f.rgba.len(), f.width as usize * f.height as usize * 4);
            }
        });
    }
}

// --- regression tests: glTF ---------------------------------------------------

/// A model folder `a/b/` two levels below a secret, as the review built it.
fn model_dir(name: &str) -> (PathBuf, PathBuf) {
    let d = tmp_dir("hostile", name);
    let secret = d.join("secret.bin");
    std::fs::write(
        &secret,
        b"root:x:0:0:SECRET-bytes-of-another-file-of-the-user",
    )
    .unwrap();
    let models = d.join("a").join("b");
    std::fs::create_dir_all(&models).unwrap();
    std::fs::write(models.join("quad.bin"), quad_bin()).unwrap();
    (models, secret)
}

fn load_with_uri(models: &Path, file: &str, uri: &str) -> Result<gltf_io::Loaded, String> {
    let path = models.join(file);
    std::fs::write(&path, quad_json(Some(uri)).to_string()).unwrap();
    gltf_io::load(&path).map_err(|e| e.to_string())
}

#[test]
fn buffer_uris_stay_inside_the_model_folder() {
    let _serial = serial();
    let (models, secret) = model_dir("uris");
    std::os::unix::fs::symlink(&secret, models.join("link.bin")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", models.join("zero.bin")).unwrap();
    let cases = [
        ("/etc/passwd", "absolute path"),
        ("file:///etc/passwd", "scheme (file:)"),
        ("../../secret.bin", "outside the model's folder"),
        ("..%2F..%2Fsecret.bin", "outside the model's folder"),
        ("%2Fetc%2Fpasswd", "absolute path"),
        ("/dev/zero", "absolute path"),
        ("link.bin", "outside the model's folder"),
        ("zero.bin", "outside the model's folder"),
        ("http://example.invalid/x.bin", "scheme (http:)"),
        ("C:/x.bin", "scheme (C:)"),
        ("missing.bin", "cannot open"),
    ];
    for (k, (uri, expected)) in cases.iter().enumerate() {
        let (r, peak, time) = measured(|| load_with_uri(&models, &format!("m{k}.gltf"), uri));
        let e = r.err().unwrap_or_else(|| panic!("{uri} was loaded"));
        assert!(e.contains(expected), "{uri}: {e}");
        assert!(
            !e.contains("root") && !e.contains("SECRET"),
            "{uri} echoed bytes: {e}"
        );
        assert!(
            peak < 1 << 20 && time < Duration::from_secs(1),
            "{uri}: {peak} bytes, {time:?}"
        );
    }
    // Inside the folder, through a subfolder and back, still loads.
    std::fs::create_dir_all(models.join("sub")).unwrap();
    let m = load_with_uri(&models, "ok.gltf", "sub/../quad.bin").unwrap();
    assert_eq!(m.mesh.triangle_count(), 2);
    let m = load_with_uri(&models, "pct.gltf", "qu%61d.bin").unwrap();
    assert_eq!(m.mesh.triangle_count(), 2);
    // A file shorter than its byteLength; a declared length past the limit.
    std::fs::write(models.join("short.bin"), &quad_bin()[..40]).unwrap();
    let e = err_text(load_with_uri(&models, "short.gltf", "short.bin"));
    assert!(e.contains("holds 40 bytes"), "{e}");
    let mut j = quad_json(Some("quad.bin"));
    j["buffers"][0]["byteLength"] = json!(1u64 << 40);
    std::fs::write(models.join("huge.gltf"), j.to_string()).unwrap();
    let e = err_text(gltf_io::load(&models.join("huge.gltf")));
    assert!(e.contains("over the 256 MiB limit"), "{e}");
    // Image URIs are never opened (textures are not drawn).
    let mut j = quad_json(Some("quad.bin"));
    j["images"] = json!([{"uri": "/dev/zero"}, {"uri": "../../secret.bin"}]);
    std::fs::write(models.join("images.gltf"), j.to_string()).unwrap();
    assert_eq!(
        gltf_io::load(&models.join("images.gltf"))
            .unwrap()
            .mesh
            .triangle_count(),
        2
    );
}

#[test]
fn data_uris_are_bounded_by_their_byte_length() {
    let _serial = serial();
    let b64 = base64::encode(quad_bin());
    let mut j = quad_json(Some(&format!("data:application/octet-stream;base64,{b64}")));
    assert!(gltf_io::load_bytes(j.to_string().as_bytes(), None, "d.gltf").is_ok());
    j["buffers"][0]["uri"] = json!(format!(
        "data:application/octet-stream;base64,{b64}{b64}{b64}"
    ));
    let e = err_text(gltf_io::load_bytes(
        j.to_string().as_bytes(),
        None,
        "d.gltf",
    ));
    assert!(e.contains("more than its byteLength"), "{e}");
    // Without a folder, no file is opened at all.
    j["buffers"][0]["uri"] = json!("quad.bin");
    let e = err_text(gltf_io::load_bytes(
        j.to_string().as_bytes(),
        None,
        "d.gltf",
    ));
    assert!(e.contains("no folder"), "{e}");
}

#[test]
fn node_graphs_are_trees_walked_once() {
    let _serial = serial();
    let glb_with_nodes = |nodes: serde_json::Value, roots: serde_json::Value| {
        let mut j = quad_json(None);
        j["nodes"] = nodes;
        j["scenes"] = json!([{"nodes": roots}]);
        glb(&j.to_string(), &quad_bin())
    };
    // The review's DAG: 2^39 paths to one mesh.
    let mut dag: Vec<serde_json::Value> = (0..39)
        .map(|i| json!({"children": [i + 1, i + 1]}))
        .collect();
    dag.push(json!({"mesh": 0}));
    let (r, _, time) =
        measured(|| gltf_io::load_bytes(&glb_with_nodes(json!(dag), json!([0])), None, "dag.glb"));
    let e = err_text(r);
    assert!(e.contains("lists node 1 twice"), "{e}");
    assert!(time < Duration::from_secs(1));
    // Shared child under two parents; a cycle; a root that is a child; a root listed twice.
    for (nodes, roots, expected) in [
        (
            json!([{"children": [2]}, {"children": [2]}, {"mesh": 0}]),
            json!([0, 1]),
            "child of both node 0 and node 1",
        ),
        (
            json!([{"children": [1]}, {"children": [0], "mesh": 0}]),
            json!([0]),
            "lists node 0, which is a child of node 1",
        ),
        (
            json!([{"children": [1]}, {"mesh": 0}]),
            json!([0, 1]),
            "lists node 1, which is a child of node 0",
        ),
        (json!([{"mesh": 0}]), json!([0, 0]), "lists node 0 twice"),
    ] {
        let e = err_text(gltf_io::load_bytes(
            &glb_with_nodes(nodes, roots),
            None,
            "n.glb",
        ));
        assert!(e.contains(expected), "{e}");
    }
    // A deep chain is fine: one path.
    let mut chain: Vec<serde_json::Value> =
        (0..500).map(|i| json!({"children": [i + 1]})).collect();
    chain.push(json!({"mesh": 0}));
    let m =
        gltf_io::load_bytes(&glb_with_nodes(json!(chain), json!([0])), None, "chain.glb").unwrap();
    assert_eq!(m.mesh.triangle_count(), 2);
}

#[test]
fn instances_and_triangles_have_a_limit() {
    let _serial = serial();
    // 1000 nodes instancing one mesh of 2001 triangles: 2,001,000 in all,
    // refused before the mesh is built.
    let tris = 2001u64;
    let mut bin = quad_bin()[..48].to_vec();
    for _ in 0..tris {
        for i in [0u32, 1, 2] {
            bin.extend_from_slice(&i.to_le_bytes());
        }
    }
    let mut j = quad_json(None);
    j["buffers"][0]["byteLength"] = json!(bin.len());
    j["bufferViews"][1]["byteLength"] = json!(tris * 12);
    j["accessors"][1]["count"] = json!(tris * 3);
    let children: Vec<u64> = (1..=1000).collect();
    let mut nodes = vec![json!({"children": children})];
    nodes.extend((0..1000).map(|_| json!({"mesh": 0})));
    j["nodes"] = json!(nodes);
    let bytes = glb(&j.to_string(), &bin);
    let (r, peak, _) = measured(|| gltf_io::load_bytes(&bytes, None, "many.glb"));
    let e = err_text(r);
    assert!(
        e.contains("draws 2001000 triangles") && e.contains("limit of 2000000"),
        "{e}"
    );
    assert!(peak < 16 << 20, "held {peak} bytes");
}

#[test]
fn a_vertex_shared_by_many_faces_costs_no_square() {
    let _serial = serial();
    // A fan of 300,000 triangles around one centre, each with its own
    // normal and no NORMAL attribute: generated normals must not compare
    // every face at the centre with every other (9e10 steps).
    let n = 300_000u32;
    let mut bin = Vec::new();
    let mut push = |p: [f32; 3]| {
        p.iter()
            .for_each(|f| bin.extend_from_slice(&f.to_le_bytes()))
    };
    push([0.0, 0.0, 1.0]);
    for k in 0..=n {
        let a = k as f32 / n as f32 * std::f32::consts::TAU;
        push([a.cos(), a.sin(), (k % 7) as f32 * 0.1]);
    }
    let verts = n + 2;
    let mut j = quad_json(None);
    j["buffers"][0]["byteLength"] = json!(bin.len());
    j["bufferViews"] = json!([{"buffer": 0, "byteOffset": 0, "byteLength": bin.len()}]);
    j["accessors"] = json!([{"bufferView": 0, "componentType": 5126, "count": verts, "type": "VEC3",
        "min": [-1.0, -1.0, 0.0], "max": [1.0, 1.0, 1.0]}]);
    j["meshes"] = json!([{"primitives": [{"attributes": {"POSITION": 0}, "mode": 6}]}]);
    let bytes = glb(&j.to_string(), &bin);
    let t = Instant::now();
    let m = gltf_io::load_bytes(&bytes, None, "fan.glb").unwrap();
    assert_eq!(m.mesh.triangle_count(), n as usize);
    assert!(t.elapsed() < Duration::from_secs(10), "{:?}", t.elapsed());
}

#[test]
fn accessors_the_gltf_crate_would_assert_on_are_refused() {
    let _serial = serial();
    let err = |j: serde_json::Value| {
        err_text(gltf_io::load_bytes(
            &glb(&j.to_string(), &quad_bin()),
            None,
            "a.glb",
        ))
    };
    let mut j = quad_json(None);
    j["bufferViews"][0]["byteStride"] = json!(4);
    assert!(err(j).contains("byteStride of 4, less than the 12-byte element"));
    let mut j = quad_json(None);
    j["accessors"][1]["componentType"] = json!(5126);
    assert!(err(j).contains("FLOAT (5126)"));
    let mut j = quad_json(None);
    j["accessors"][0]["type"] = json!("VEC2");
    assert!(err(j).contains("POSITION must be VEC3"));
    let mut j = quad_json(None);
    j["accessors"][0]["componentType"] = json!(5121);
    assert!(err(j).contains("UNSIGNED_BYTE (5121)"));
    // An index past the vertices names its place, not its (file) value.
    let mut bin = quad_bin();
    bin[48..52].copy_from_slice(&0x746f6f72u32.to_le_bytes()); // "root"
    let e = err_text(gltf_io::load_bytes(
        &glb(&quad_json(None).to_string(), &bin),
        None,
        "i.glb",
    ));
    assert!(
        e.contains("index number 0 points past the 4 vertices") && !e.contains("1953460082"),
        "{e}"
    );
}

// --- regression tests: images, sequences, text files ------------------------

#[test]
fn image_bombs_and_truncation_are_refused_from_headers() {
    let _serial = serial();
    let jpeg = image_seed(image::ImageFormat::Jpeg);
    // SOF0 claiming 12000x12000, and 8000x8000 (inside the pixel limit, but
    // far more than the bytes can hold).
    let sof = jpeg.windows(2).position(|w| w == [0xFF, 0xC0]).unwrap();
    for (side, expected) in [
        (12000u16, "more pixels than the supported"),
        (8000, "cannot hold a 8000x8000"),
    ] {
        let mut bomb = jpeg.clone();
        bomb[sof + 5..sof + 9].copy_from_slice(&[
            (side >> 8) as u8,
            side as u8,
            (side >> 8) as u8,
            side as u8,
        ]);
        let (r, peak, _) = measured(|| npr_ar::io::decode_image_bytes(&bomb));
        let e = err_text(r);
        assert!(e.contains(expected), "{e}");
        assert!(peak < 8 << 20, "{side}: held {peak} bytes");
    }
    // Truncated inside the entropy-coded data: an error, not grey pixels.
    let e = err_text(npr_ar::io::decode_image_bytes(&jpeg[..jpeg.len() - 40]));
    assert!(e.contains("JPEG"), "{e}");
    // A PNG claiming 8192x8192 with a few bytes of data; a truncated PNG.
    let png = image_seed(image::ImageFormat::Png);
    let mut bomb = png.clone();
    bomb[16..24].copy_from_slice(&[0, 0, 0x20, 0, 0, 0, 0x20, 0]);
    let crc = crc32(&bomb[12..29]);
    bomb[29..33].copy_from_slice(&crc.to_be_bytes());
    let (r, peak, _) = measured(|| npr_ar::io::decode_image_bytes(&bomb));
    let e = err_text(r);
    assert!(e.contains("cannot hold a 8192x8192"), "{e}");
    assert!(peak < 8 << 20, "held {peak} bytes");
    let e = err_text(npr_ar::io::decode_image_bytes(&png[..png.len() - 30]));
    assert!(e.contains("PNG"), "{e}");
    assert!(npr_ar::io::decode_image_bytes(&png).is_ok());
    assert!(npr_ar::io::decode_image_bytes(&jpeg).is_ok());
}

/// PNG's chunk checksum (CRC-32, IEEE), to forge a header that passes it.
fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in data {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

#[test]
fn y4m_headers_do_not_allocate_frames() {
    let _serial = serial();
    // A header for the largest frame, then a few bytes: no 200 MB buffer.
    let input = b"YUV4MPEG2 W8192 H8192 F30:1 C444\nFRAME\nabc".to_vec();
    let (n, peak, _) = measured(|| read_y4m(&input));
    assert_eq!(n, 0);
    assert!(peak < 1 << 20, "held {peak} bytes");
    let e = err_text(Y4mReader::new(
        &b"YUV4MPEG2 W64 H48 F30:1 C420jpeg\r\n"[..],
        "crlf.y4m",
    ));
    assert!(e.contains("\\r\\n"), "{e}");
}

#[test]
fn text_inputs_are_read_with_a_cap() {
    let _serial = serial();
    use npr_ar::tracking::{intrinsics::Intrinsics, template::Pattern};
    let d = tmp_dir("hostile", "text");
    let big = d.join("token.patt");
    std::fs::write(&big, vec![b'1'; 3 << 20]).unwrap();
    let (r, peak, _) = measured(|| Pattern::load(&big));
    assert!(r.err().unwrap().to_string().contains("1 MiB limit"));
    assert!(peak < 4 << 20, "held {peak} bytes");
    let zero = Path::new("/dev/zero");
    let (r, peak, _) = measured(|| {
        (
            err_text(Pattern::load(zero)),
            err_text(Intrinsics::load(zero, 640, 480)),
            err_text(npr_ar::style::Style::load("/dev/zero")),
            npr_ar::scene::models::load("/dev/zero", 1.0)
                .err()
                .map(|e| e.to_string()),
        )
    });
    assert!(
        r.0.contains("limit") && r.1.contains("limit") && r.2.contains("limit"),
        "{r:?}"
    );
    assert!(r.3.unwrap().contains("not a regular file"));
    assert!(peak < 8 << 20, "held {peak} bytes");
    // A long bad token is shown as a short excerpt.
    let text = format!("{}x\n", "7".repeat(100_000));
    let e = err_text(Pattern::parse(&text, "long.patt"));
    assert!(e.len() < 200, "{e}");
}

#[test]
fn style_messages_have_real_positions() {
    let _serial = serial();
    use npr_ar::style::Style;
    let d = tmp_dir("hostile", "styles");
    let latin1 = d.join("latin1.toml");
    std::fs::write(&latin1, b"name = \"ok\"\ndescription = \"caf\xe9\"\n").unwrap();
    let e = err_text(Style::load(latin1.to_str().unwrap()));
    assert!(
        e.ends_with("latin1.toml:2:19: not UTF-8 text (style files are UTF-8 TOML)"),
        "{e}"
    );
    let e = err_text(Style::load("thesiss"));
    assert!(
        e.starts_with("thesiss: unknown style") && !e.contains(":0:0"),
        "{e}"
    );
    let e = err_text(Style::parse(
        "[palette]\ncolor1 = [1.0, 0.0, 0.0, 1.0]\n",
        "rgba.toml",
    ));
    assert!(
        e.starts_with("rgba.toml:2:10: palette.color1: a colour is [r, g, b]"),
        "{e}"
    );
    let e = err_text(Style::parse("[object]\nwarm = [1.0, 0.5]\n", "o.toml"));
    assert!(
        e.contains("object.warm: a colour is [r, g, b] (3 numbers), got 2"),
        "{e}"
    );
    let long = format!("[[pre]]\nfilter = \"{}\"\n", "m".repeat(50_000));
    let e = err_text(Style::parse(&long, "long.toml"));
    assert!(e.len() < 400, "{e}");
}

#[test]
fn sequences_with_gaps_and_existing_frames() {
    let _serial = serial();
    use npr_ar::io::{open_input, open_output, DemoSource, Pattern};
    let d = tmp_dir("hostile", "seq");
    let png = image_seed(image::ImageFormat::Png);
    for k in [0, 1, 2, 4] {
        std::fs::write(d.join(format!("{k:04}.png")), &png).unwrap();
    }
    let spec = d.join("%04d.png").display().to_string();
    let e = err_text(open_input(&spec, false));
    assert!(
        e.contains("0003.png is missing") && e.contains("--allow-gaps"),
        "{e}"
    );
    let mut src = open_input(&spec, true).unwrap();
    let mut n = 0;
    while src.next_frame().unwrap().is_some() {
        n += 1;
    }
    assert_eq!(n, 4);
    // Widths past 9 digits are refused (the review's %999999999d).
    assert!(Pattern::parse("seq/%999999999d.png").is_err());
    assert!(Pattern::parse("seq%04d/x.png").is_err());
    // An output sequence that meets an existing frame fails before frame 0.
    let demo = DemoSource::new(3, 16, 8);
    let e = err_text(open_output(&spec, &demo, false));
    assert!(e.contains("0000.png") && e.contains("3 more frames"), "{e}");
    // Unknown output kinds are an error listing the supported ones; no folder is made.
    let one = DemoSource::new(1, 16, 8);
    let bmp = d.join("out.bmp");
    let e = err_text(open_output(bmp.to_str().unwrap(), &one, false));
    assert!(
        e.contains("unsupported output type .bmp") && e.contains(".y4m"),
        "{e}"
    );
    assert!(!bmp.exists());
    // An empty Y4M input is an error when opened.
    let y = d.join("empty.y4m");
    std::fs::write(&y, b"YUV4MPEG2 W64 H48 F30:1 C420jpeg\n").unwrap();
    let e = err_text(open_input(y.to_str().unwrap(), false));
    assert!(e.contains("no frames"), "{e}");
}

#[test]
fn outputs_are_temporaries_until_committed() {
    let _serial = serial();
    use npr_ar::io::OutputFile;
    use std::io::Write;
    let d = tmp_dir("hostile", "out");
    let a = d.join("deeper").join("a.pdf");
    let b = d.join("deeper").join("a.svg");
    let mut fa = OutputFile::create(&a, false).unwrap();
    let mut fb = OutputFile::create(&b, false).unwrap();
    fa.write_all(b"pdf").unwrap();
    fb.write_all(b"svg").unwrap();
    assert!(!a.exists() && !b.exists());
    fa.commit().unwrap();
    fb.commit().unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), b"pdf");
    assert_eq!(std::fs::read(&b).unwrap(), b"svg");
    // Existing: refused without force; dropped uncommitted: nothing left.
    assert!(OutputFile::create(&a, false).is_err());
    drop(OutputFile::create(&a, true).unwrap());
    assert_eq!(std::fs::read(&a).unwrap(), b"pdf");
    let leftovers: Vec<_> = std::fs::read_dir(d.join("deeper"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .collect();
    assert_eq!(leftovers.len(), 2, "{leftovers:?}");
    // A file that appears meanwhile is not replaced without force.
    let c = d.join("c.json");
    let mut fc = OutputFile::create(&c, false).unwrap();
    fc.write_all(b"ours").unwrap();
    std::fs::write(&c, b"theirs").unwrap();
    assert!(fc.commit().is_err());
    assert_eq!(std::fs::read(&c).unwrap(), b"theirs");
    // A folder that cannot be made is an error at once.
    assert!(OutputFile::create("/proc/npr-ar/x.json", false).is_err());
}

// --- regression tests: the command line -------------------------------------

/// `base` plus each case's arguments fails with that case's message.
fn refuses_each(base: &[&str], cases: &[(&[&str], &str)]) {
    for (extra, expected) in cases {
        let mut args = base.to_vec();
        args.extend_from_slice(extra);
        fails_with(&npr(&args, None), expected);
    }
}

#[test]
fn numeric_arguments_are_finite_and_in_range() {
    let _serial = serial();
    let d = tmp_dir("hostile", "args");
    let png = d.join("r.png").display().to_string();
    let render = [
        "render",
        "--background",
        "white",
        "--size",
        "64x48",
        "-o",
        &png,
    ];
    refuses_each(
        &render,
        &[
            (&["--yaw", "nan"], "--yaw NaN: expected a finite number"),
            (
                &["--distance", "1e30"],
                "--distance 1e30: expected 0.1 to 100",
            ),
            (&["--light-azimuth", "nan"], "--light-azimuth NaN"),
            (&["--pitch", "90"], "--pitch 90: expected -89 to 89"),
            (&["--model-size", "inf"], "--model-size inf"),
        ],
    );
    let sheet = d.join("m.png").display().to_string();
    refuses_each(
        &["markers", "generate", "-o", &sheet],
        &[
            (&["--size-mm", "inf"], "--size-mm inf"),
            (
                &["--size-mm", "100000"],
                "--size-mm 100000: expected 1 to 2000",
            ),
            (&["--dpi", "100000"], "--dpi 100000"),
            (&["--dpi", "0"], "--dpi 0"),
            (&["--dpi", "nan"], "--dpi NaN"),
            (
                &["--size-mm", "2000", "--dpi", "2400"],
                "lower --dpi or --size-mm",
            ),
            (&["--ids", "0-5000"], "not a range"),
        ],
    );
    assert!(!d.join("m.png").exists() && !d.join("r.png").exists());
    refuses_each(
        &["track", "demo", "--json", "-"],
        &[
            (&["--marker-size", "inf"], "--marker-size inf"),
            (&["--filter-beta", "inf"], "--filter-beta inf"),
        ],
    );
    refuses_each(
        &["bench"],
        &[(
            &["--iterations", "5000"],
            "--iterations 5000: expected 0 to 1000",
        )],
    );
}

#[test]
fn duplicate_families_report_each_marker_once() {
    let _serial = serial();
    let det = npr_ar::tracking::apriltag::AprilTagDetector::new(&["tag36h11", "tag36h11"]).unwrap();
    let one = npr_ar::tracking::apriltag::AprilTagDetector::new(&["tag36h11"]).unwrap();
    assert_eq!(
        format!("{:?}", det.family_names()),
        format!("{:?}", one.family_names())
    );
}

#[test]
fn outputs_are_checked_before_the_work() {
    let _serial = serial();
    let d = tmp_dir("hostile", "late");
    let shot = d.join("x.png").display().to_string();
    fails_with(
        &npr(
            &[
                "live",
                "--source",
                "demo",
                "--frames",
                "2",
                "--screenshot-at",
                "5",
                &shot,
            ],
            None,
        ),
        "--screenshot-at 5 is after the last frame (--frames 2)",
    );
    for flag in ["--trace", "--summary-json"] {
        fails_with(
            &npr(
                &[
                    "live",
                    "--source",
                    "demo",
                    "--frames",
                    "2",
                    flag,
                    "/proc/npr-ar/t.json",
                ],
                None,
            ),
            "cannot create its folder /proc/npr-ar",
        );
    }
    fails_with(
        &npr(
            &[
                "bench",
                "--sizes",
                "64x48",
                "--frames",
                "1",
                "--json",
                "/proc/npr-ar/b.json",
            ],
            None,
        ),
        "cannot create its folder",
    );
    // An existing frame of the output sequence: refused before frame 0 is written.
    std::fs::create_dir_all(d.join("seq")).unwrap();
    std::fs::write(d.join("seq").join("0002.png"), b"keep").unwrap();
    let pattern = d.join("seq").join("%04d.png").display().to_string();
    fails_with(
        &npr(&["stylize", "demo", "-o", &pattern], None),
        "0002.png already exists",
    );
    assert!(!d.join("seq").join("0000.png").exists());
    assert_eq!(
        std::fs::read(d.join("seq").join("0002.png")).unwrap(),
        b"keep"
    );
}

#[test]
fn png_marker_sheets_record_their_dpi() {
    let _serial = serial();
    let d = tmp_dir("hostile", "phys");
    let out = d.join("sheet.png");
    let o = npr(
        &[
            "markers",
            "generate",
            "--dpi",
            "254",
            "-o",
            out.to_str().unwrap(),
        ],
        None,
    );
    assert_eq!(o.code, 0, "{}", o.stderr);
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&out).unwrap()));
    let reader = decoder.read_info().unwrap();
    let dims = reader.info().pixel_dims.expect("a pHYs chunk");
    assert_eq!(
        (dims.xppu, dims.yppu, dims.unit),
        (10_000, 10_000, png::Unit::Meter)
    );
}
