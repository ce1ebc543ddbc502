//! Triangle meshes as the renderer draws them: one vertex buffer and one
//! index buffer in marker space (x right, y away, z up; units of the marker
//! side), node transforms already applied.
#![forbid(unsafe_code)]

use glam::Vec3;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    /// Surface (base) colour, linear as stored in the file.
    pub color: [f32; 3],
}

#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub vertices: Vec<Vertex>,
    pub indices: Vec<u32>,
}

/// Axis-aligned bounds.
#[derive(Clone, Copy, Debug)]
pub struct Bounds {
    pub min: Vec3,
    pub max: Vec3,
}

impl Mesh {
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }

    pub fn bounds(&self) -> Bounds {
        let mut min = Vec3::splat(f32::INFINITY);
        let mut max = Vec3::splat(f32::NEG_INFINITY);
        for v in &self.vertices {
            let p = Vec3::from(v.position);
            min = min.min(p);
            max = max.max(p);
        }
        Bounds { min, max }
    }

    /// Merges bit-identical vertices (generated meshes start with one vertex
    /// per triangle corner).
    pub fn weld(&mut self) {
        let mut seen = std::collections::HashMap::new();
        let mut vertices = Vec::new();
        let bits = |v: &Vertex| -> [u32; 9] {
            let f = [v.position, v.normal, v.color].concat();
            std::array::from_fn(|i| f[i].to_bits())
        };
        for i in self.indices.iter_mut() {
            let v = self.vertices[*i as usize];
            *i = *seen.entry(bits(&v)).or_insert_with(|| {
                vertices.push(v);
                vertices.len() as u32 - 1
            });
        }
        self.vertices = vertices;
    }

    /// Appends `other` (indices shifted).
    pub fn append(&mut self, other: &Mesh) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.indices.extend(other.indices.iter().map(|i| i + base));
    }

    /// Scales the mesh so its largest side is `size`, centres it in x and y
    /// and rests it on z = 0 (the marker plane).
    pub fn place_on_marker(&mut self, size: f32) {
        let b = self.bounds();
        let extent = (b.max - b.min).max_element();
        if extent.is_nan() || extent <= 0.0 {
            return;
        }
        let s = size / extent;
        let centre = Vec3::new(
            (b.min.x + b.max.x) * 0.5,
            (b.min.y + b.max.y) * 0.5,
            b.min.z,
        );
        for v in &mut self.vertices {
            v.position = ((Vec3::from(v.position) - centre) * s).to_array();
        }
    }
}

/// Builds per-corner normals for triangles given as positions: faces whose
/// normals differ by more than `crease_deg` do not share a normal (hard
/// edges stay hard), others are averaged (area-weighted) into smooth ones.
/// Vertices are welded by exact position for the averaging.
pub fn generate_normals(
    positions: &[[f32; 3]],
    indices: &[u32],
    colors: &[[f32; 3]],
    crease_deg: f32,
) -> Mesh {
    use std::collections::HashMap;
    let cos_crease = crease_deg.to_radians().cos();
    let key = |p: [f32; 3]| [p[0].to_bits(), p[1].to_bits(), p[2].to_bits()];
    // Face normals (unnormalised = area weighted) and unit ones.
    let faces: Vec<(Vec3, Vec3)> = indices
        .chunks_exact(3)
        .map(|t| {
            let [a, b, c] = [0, 1, 2].map(|k| Vec3::from(positions[t[k] as usize]));
            let n = (b - a).cross(c - a);
            (n, n.normalize_or_zero())
        })
        .collect();
    let mut by_position: HashMap<[u32; 3], Vec<usize>> = HashMap::new();
    for (f, t) in indices.chunks_exact(3).enumerate() {
        for &i in t {
            by_position
                .entry(key(positions[i as usize]))
                .or_default()
                .push(f);
        }
    }
    // A corner's normal depends only on its position and its face's unit
    // normal: computed once per such pair (in face order, so the sums are
    // the same as corner by corner). A position with more distinct face
    // normals than MAX_DISTINCT (no real mesh has them; a hostile fan of
    // a million faces would cost a million squared) is shaded flat.
    const MAX_DISTINCT: usize = 256;
    let mut smooth: HashMap<([u32; 3], [u32; 3]), Vec3> = HashMap::new();
    let mut distinct: HashMap<[u32; 3], usize> = HashMap::new();
    let mut mesh = Mesh::default();
    for (f, t) in indices.chunks_exact(3).enumerate() {
        let (_, unit) = faces[f];
        for &i in t {
            let p = positions[i as usize];
            let n = *smooth
                .entry((key(p), key(unit.to_array())))
                .or_insert_with(|| {
                    let seen = distinct.entry(key(p)).or_default();
                    *seen += 1;
                    if *seen > MAX_DISTINCT {
                        return unit;
                    }
                    let mut sum = Vec3::ZERO;
                    for &g in &by_position[&key(p)] {
                        if faces[g].1.dot(unit) >= cos_crease {
                            sum += faces[g].0;
                        }
                    }
                    sum.try_normalize().unwrap_or(unit)
                });
            mesh.vertices.push(Vertex {
                position: p,
                normal: n.to_array(),
                color: colors[i as usize],
            });
            mesh.indices.push(mesh.vertices.len() as u32 - 1);
        }
    }
    mesh
}
