//! The bundled models, made here from code and public data: the Utah teapot
//! (Newell's Bezier patches), a torus knot, an icosphere and a hex nut with
//! hard edges. `cargo run --bin make-models` writes them to assets/models/.
#![forbid(unsafe_code)]

use super::mesh::{generate_normals, Mesh};
use glam::Vec3;

/// Default surface colour (the thesis' Gooch SurfaceColor).
pub const GREY: [f32; 3] = [0.75, 0.75, 0.75];

struct Builder {
    positions: Vec<[f32; 3]>,
    indices: Vec<u32>,
}

impl Builder {
    fn new() -> Builder {
        Builder {
            positions: Vec::new(),
            indices: Vec::new(),
        }
    }
    fn vertex(&mut self, p: Vec3) -> u32 {
        self.positions.push(p.to_array());
        self.positions.len() as u32 - 1
    }
    /// Counter-clockwise (seen from outside) triangle.
    fn tri(&mut self, a: u32, b: u32, c: u32) {
        self.indices.extend_from_slice(&[a, b, c]);
    }
    /// A grid of (rows+1) x (cols+1) vertices from `f(u, v)`, u along rows;
    /// `flip` reverses the winding.
    fn grid(&mut self, rows: usize, cols: usize, flip: bool, f: impl Fn(f32, f32) -> Vec3) {
        let base = self.positions.len() as u32;
        for i in 0..=rows {
            for j in 0..=cols {
                self.vertex(f(i as f32 / rows as f32, j as f32 / cols as f32));
            }
        }
        let w = cols as u32 + 1;
        for i in 0..rows as u32 {
            for j in 0..cols as u32 {
                let (a, b, c, d) = (
                    base + i * w + j,
                    base + i * w + j + 1,
                    base + (i + 1) * w + j,
                    base + (i + 1) * w + j + 1,
                );
                if flip {
                    self.tri(a, b, d);
                    self.tri(a, d, c);
                } else {
                    self.tri(a, d, b);
                    self.tri(a, c, d);
                }
            }
        }
    }
    fn finish(self, crease_deg: f32) -> Mesh {
        let colors = vec![GREY; self.positions.len()];
        let mut m = generate_normals(&self.positions, &self.indices, &colors, crease_deg);
        m.weld();
        m
    }
}

pub fn icosphere(subdivisions: u32) -> Mesh {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut p: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut cache = std::collections::HashMap::new();
        let mut mid = |a: u32, b: u32, p: &mut Vec<Vec3>| -> u32 {
            *cache.entry((a.min(b), a.max(b))).or_insert_with(|| {
                p.push(((p[a as usize] + p[b as usize]) * 0.5).normalize());
                p.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let (ab, bc, ca) = (mid(a, b, &mut p), mid(b, c, &mut p), mid(c, a, &mut p));
            next.extend_from_slice(&[[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    let positions: Vec<[f32; 3]> = p.iter().map(|v| v.to_array()).collect();
    let indices: Vec<u32> = faces.into_iter().flatten().collect();
    // A sphere is smooth everywhere: exact normals are the positions.
    let mut mesh = Mesh::default();
    for &i in &indices {
        let pos = positions[i as usize];
        mesh.vertices.push(super::mesh::Vertex {
            position: pos,
            normal: pos,
            color: GREY,
        });
    }
    mesh.indices = (0..indices.len() as u32).collect();
    mesh.weld();
    mesh
}

/// A (p, q) torus knot tube.
pub fn torus_knot(p: f32, q: f32, segments: usize, sides: usize) -> Mesh {
    let curve = |t: f32| {
        let (r, phi) = (2.0 + (q * t).cos(), p * t);
        Vec3::new(r * phi.cos(), r * phi.sin(), -(q * t).sin())
    };
    let tube = 0.45;
    let mut b = Builder::new();
    b.grid(segments, sides, true, |u, v| {
        let t = u * std::f32::consts::TAU;
        let c = curve(t);
        let tangent = (curve(t + 1e-3) - curve(t - 1e-3)).normalize();
        let normal = (curve(t + 1e-3) + curve(t - 1e-3) - 2.0 * c).normalize_or(Vec3::Z);
        let binormal = tangent.cross(normal).normalize();
        let normal = binormal.cross(tangent);
        let a = v * std::f32::consts::TAU;
        c + tube * (normal * a.cos() + binormal * a.sin())
    });
    b.finish(60.0)
}

/// A hexagonal nut: flat faces and sharp edges outside, a smooth round hole.
pub fn hex_nut() -> Mesh {
    let n = 24; // samples around; every 4th is a hexagon corner
    let (outer, hole, h) = (1.0f32, 0.5f32, 0.8f32);
    let hex = |a: f32| {
        // Distance to a hexagon (corners at multiples of 60 degrees) along angle a.
        let sector = (a / (std::f32::consts::PI / 3.0)).floor() * std::f32::consts::PI / 3.0;
        let mid = sector + std::f32::consts::PI / 6.0;
        let apothem = outer * (std::f32::consts::PI / 6.0).cos();
        apothem / (a - mid).cos()
    };
    let mut b = Builder::new();
    let ring = |r: &dyn Fn(f32) -> f32, z: f32, b: &mut Builder| -> Vec<u32> {
        (0..n)
            .map(|k| {
                let a = k as f32 / n as f32 * std::f32::consts::TAU;
                let rr = r(a);
                b.vertex(Vec3::new(rr * a.cos(), rr * a.sin(), z))
            })
            .collect()
    };
    let ho = |a: f32| hex(a);
    let hi = |_: f32| hole;
    let (ob, ot) = (ring(&ho, 0.0, &mut b), ring(&ho, h, &mut b));
    let (ib, it) = (ring(&hi, 0.0, &mut b), ring(&hi, h, &mut b));
    for k in 0..n {
        let k1 = (k + 1) % n;
        // Outer walls face outwards, the hole faces inwards.
        b.tri(ob[k], ob[k1], ot[k1]);
        b.tri(ob[k], ot[k1], ot[k]);
        b.tri(ib[k], it[k1], ib[k1]);
        b.tri(ib[k], it[k], it[k1]);
        // Top (faces +z) and bottom (faces -z) annuli.
        b.tri(ot[k], ot[k1], it[k1]);
        b.tri(ot[k], it[k1], it[k]);
        b.tri(ob[k], ib[k1], ob[k1]);
        b.tri(ob[k], ib[k], ib[k1]);
    }
    b.finish(30.0)
}

/// Rows of a surface of revolution, given for one quadrant as (a, b, z):
/// the four control points (a, 0), (a, -b), (b, -a), (0, -a) at height z.
const TEAPOT_PROFILES: &[[[f32; 3]; 4]] = &[
    // rim
    [
        [1.4, 0.784, 2.4],
        [1.3375, 0.749, 2.53125],
        [1.4375, 0.805, 2.53125],
        [1.5, 0.84, 2.4],
    ],
    // upper body
    [
        [1.5, 0.84, 2.4],
        [1.75, 0.98, 1.875],
        [2.0, 1.12, 1.35],
        [2.0, 1.12, 0.9],
    ],
    // lower body
    [
        [2.0, 1.12, 0.9],
        [2.0, 1.12, 0.45],
        [1.5, 0.84, 0.225],
        [1.5, 0.84, 0.15],
    ],
    // lid knob
    [
        [0.0, 0.0, 3.15],
        [0.8, 0.45, 3.15],
        [0.0, 0.0, 2.85],
        [0.2, 0.112, 2.7],
    ],
    // lid
    [
        [0.2, 0.112, 2.7],
        [0.4, 0.224, 2.55],
        [1.3, 0.728, 2.55],
        [1.3, 0.728, 2.4],
    ],
    // bottom (reversed so that it faces down)
    [
        [1.5, 0.84, 0.15],
        [1.5, 0.84, 0.075],
        [1.425, 0.798, 0.0],
        [0.0, 0.0, 0.0],
    ],
];

/// Handle and spout: the y <= 0 half as 4x4 control points; the other half
/// is the mirror image.
const TEAPOT_HALVES: &[[[f32; 3]; 16]] = &[
    [
        [-1.6, 0.0, 2.025],
        [-1.6, -0.3, 2.025],
        [-1.5, -0.3, 2.25],
        [-1.5, 0.0, 2.25],
        [-2.3, 0.0, 2.025],
        [-2.3, -0.3, 2.025],
        [-2.5, -0.3, 2.25],
        [-2.5, 0.0, 2.25],
        [-2.7, 0.0, 2.025],
        [-2.7, -0.3, 2.025],
        [-3.0, -0.3, 2.25],
        [-3.0, 0.0, 2.25],
        [-2.7, 0.0, 1.8],
        [-2.7, -0.3, 1.8],
        [-3.0, -0.3, 1.8],
        [-3.0, 0.0, 1.8],
    ],
    [
        [-2.7, 0.0, 1.8],
        [-2.7, -0.3, 1.8],
        [-3.0, -0.3, 1.8],
        [-3.0, 0.0, 1.8],
        [-2.7, 0.0, 1.575],
        [-2.7, -0.3, 1.575],
        [-3.0, -0.3, 1.35],
        [-3.0, 0.0, 1.35],
        [-2.5, 0.0, 1.125],
        [-2.5, -0.3, 1.125],
        [-2.65, -0.3, 0.9375],
        [-2.65, 0.0, 0.9375],
        [-2.0, 0.0, 0.9],
        [-2.0, -0.3, 0.9],
        [-1.9, -0.3, 0.6],
        [-1.9, 0.0, 0.6],
    ],
    [
        [1.7, 0.0, 1.425],
        [1.7, -0.66, 1.425],
        [1.7, -0.66, 0.6],
        [1.7, 0.0, 0.6],
        [2.6, 0.0, 1.425],
        [2.6, -0.66, 1.425],
        [3.1, -0.66, 0.825],
        [3.1, 0.0, 0.825],
        [2.3, 0.0, 2.1],
        [2.3, -0.25, 2.1],
        [2.4, -0.25, 2.025],
        [2.4, 0.0, 2.025],
        [2.7, 0.0, 2.4],
        [2.7, -0.25, 2.4],
        [3.3, -0.25, 2.4],
        [3.3, 0.0, 2.4],
    ],
    [
        [2.7, 0.0, 2.4],
        [2.7, -0.25, 2.4],
        [3.3, -0.25, 2.4],
        [3.3, 0.0, 2.4],
        [2.8, 0.0, 2.475],
        [2.8, -0.25, 2.475],
        [3.525, -0.25, 2.49375],
        [3.525, 0.0, 2.49375],
        [2.9, 0.0, 2.475],
        [2.9, -0.15, 2.475],
        [3.45, -0.15, 2.5125],
        [3.45, 0.0, 2.5125],
        [2.8, 0.0, 2.4],
        [2.8, -0.15, 2.4],
        [3.2, -0.15, 2.4],
        [3.2, 0.0, 2.4],
    ],
];

fn bezier(p: &[Vec3; 4], t: f32) -> Vec3 {
    let s = 1.0 - t;
    p[0] * (s * s * s) + p[1] * (3.0 * s * s * t) + p[2] * (3.0 * s * t * t) + p[3] * (t * t * t)
}

fn patch_point(cp: &[Vec3; 16], u: f32, v: f32) -> Vec3 {
    let rows: Vec<Vec3> = (0..4)
        .map(|r| bezier(&[cp[r * 4], cp[r * 4 + 1], cp[r * 4 + 2], cp[r * 4 + 3]], v))
        .collect();
    bezier(&[rows[0], rows[1], rows[2], rows[3]], u)
}

/// The Utah teapot, z up, tessellated `n` x `n` per patch.
pub fn teapot(n: usize) -> Mesh {
    let mut patches: Vec<[Vec3; 16]> = Vec::new();
    for profile in TEAPOT_PROFILES {
        for quadrant in 0..4 {
            let mut cp = [Vec3::ZERO; 16];
            for (r, &[a, b, z]) in profile.iter().enumerate() {
                let pts = [(a, 0.0), (a, -b), (b, -a), (0.0, -a)];
                for (c, (x, y)) in pts.into_iter().enumerate() {
                    // Quadrant k is the first rotated by -90 degrees k times.
                    let (mut x, mut y) = (x, y);
                    for _ in 0..quadrant {
                        (x, y) = (y, -x);
                    }
                    cp[r * 4 + c] = Vec3::new(x, y, z);
                }
            }
            patches.push(cp);
        }
    }
    for half in TEAPOT_HALVES {
        let cp: [Vec3; 16] = std::array::from_fn(|i| Vec3::from(half[i]));
        // The mirror half: y negated, columns reversed (keeps the winding).
        let mirror: [Vec3; 16] = std::array::from_fn(|i| {
            let (r, c) = (i / 4, 3 - i % 4);
            let p = cp[r * 4 + c];
            Vec3::new(p.x, -p.y, p.z)
        });
        patches.push(cp);
        patches.push(mirror);
    }
    let mut b = Builder::new();
    for cp in &patches {
        b.grid(n, n, true, |u, v| patch_point(cp, u, v));
    }
    // Degenerate corners (knob top, bottom centre) weld by position; the
    // patch seams are smooth except at the lid rim, so a wide crease angle.
    b.finish(55.0)
}

/// Bundled models by name.
pub const NAMES: &[&str] = &["teapot", "torus-knot", "icosphere", "hex-nut"];

/// The bundled models as written by `make-models`, embedded in the binary.
pub const BUNDLED: &[(&str, &[u8])] = &[
    ("teapot", include_bytes!("../../assets/models/teapot.glb")),
    (
        "torus-knot",
        include_bytes!("../../assets/models/torus-knot.glb"),
    ),
    (
        "icosphere",
        include_bytes!("../../assets/models/icosphere.glb"),
    ),
    ("hex-nut", include_bytes!("../../assets/models/hex-nut.glb")),
];

/// A bundled model by name, or a glTF/GLB file by path, placed on the
/// marker (largest side `size`, centred, resting on z = 0).
pub fn load(
    name_or_path: &str,
    size: f32,
) -> Result<super::gltf_io::Loaded, super::gltf_io::ModelError> {
    let mut loaded = match BUNDLED.iter().find(|(n, _)| *n == name_or_path) {
        Some((n, bytes)) => super::gltf_io::load_bytes(bytes, None, n)?,
        None => {
            let path = std::path::Path::new(name_or_path);
            if !path.exists() {
                return Err(super::gltf_io::ModelError::Invalid(
                    name_or_path.into(),
                    format!(
                        "no such file, and not a bundled model ({})",
                        NAMES.join(", ")
                    ),
                ));
            }
            super::gltf_io::load(path)?
        }
    };
    loaded.mesh.place_on_marker(size);
    Ok(loaded)
}

pub fn build(name: &str) -> Option<Mesh> {
    Some(match name {
        "teapot" => teapot(10),
        "torus-knot" => torus_knot(2.0, 3.0, 160, 16),
        "icosphere" => icosphere(4),
        "hex-nut" => hex_nut(),
        _ => return None,
    })
}
