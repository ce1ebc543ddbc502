//! Which back faces can draw a visible piece of the outline. The thesis'
//! silhouette (Raskar and Cohen) draws every back face as wide lines behind
//! the front faces; only lines at the outline get past the depth test, yet
//! lavapipe rasterizes them all: on the 6400-triangle teapot at 640x480 the
//! lines took 11 of the object's 14 ms. A back face's lines can only show
//! where it meets the outline or where it is seen through an opening of the
//! surface, so each frame draws the back faces next to a contour edge
//! (between a front and a back face, or on the mesh's border), their
//! neighbours, those seen nearly edge-on (they crowd the outline in thin
//! slivers), and those whose picture overlaps the picture of a border loop
//! (what an opening such as the teapot's lid gap shows), and no others, as
//! a list of their edges with each edge once (polygon mode LINE draws an
//! edge of two back faces twice), or of the faces themselves for the
//! fallback that draws them filled at offsets of up to half the width.
//!
//! A filled face shows all of its area, not only its edges: where the
//! surface folds away at the outline, faces several rings behind the
//! contour project within a pixel of it (the ring rule lost 31 of the
//! teapot's 938 outline pixels at width 1, four rings still 2). Filled
//! faces go by the picture instead: the boundary of a mesh's picture lies
//! on its contour edges' pictures, so a face whose copies reach past it
//! lies within half the width of one of them. A grid of 4-pixel cells
//! marks where the contour edges' pictures lie, widened by that much.
#![forbid(unsafe_code)]

use super::mesh::Mesh;
use glam::{Mat4, Vec3, Vec4Swizzles};

/// No triangle across this edge (a border, or an edge of three or more).
const NONE: u32 = u32::MAX;

/// The outline grid's cells, pixels a side.
const CELL: f32 = 4.0;

/// A back face this close to edge-on (the cosine between its normal and the
/// ray to it) is drawn wherever it is. 0.35 drew 3.6x the icosphere's faces
/// for no pixel more.
const EDGE_ON: f32 = 0.1;

/// What [`Contour::outline_faces`] lists.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Primitives {
    /// Pairs of corner indices, each edge once (wide lines).
    Edges,
    /// The faces' three corner indices (the offset fallback).
    Triangles,
}

pub struct Contour {
    /// Per triangle: its corners' indices, its normal by winding (not
    /// normalized) and its first corner, in object space.
    corners: Vec<[u32; 3]>,
    normals: Vec<Vec3>,
    points: Vec<Vec3>,
    /// Per triangle, the triangles across its three edges.
    neighbours: Vec<[u32; 3]>,
    /// Per triangle, its edges' numbers; per edge, its corner indices (as
    /// the first triangle to use it winds them) and the last frame that
    /// drew it.
    edge_of: Vec<[u32; 3]>,
    edge_corners: Vec<[u32; 2]>,
    drawn: Vec<u32>,
    frame: u32,
    /// Per triangle, its corners' welded ids; the welded positions.
    welded: Vec<[u32; 3]>,
    positions: Vec<Vec3>,
    /// The welded ids of each loop of border edges (an opening).
    loops: Vec<Vec<u32>>,
    /// Per welded position, this frame: its pixel position (None behind the eye).
    screen: Vec<Option<[f32; 2]>>,
    back: Vec<bool>,
    near: Vec<bool>,
    /// This frame's back faces on the contour itself (before the ring),
    /// and the openings' pixel boxes: kept so a frame allocates nothing.
    contour: Vec<bool>,
    openings: Vec<[f32; 4]>,
    /// For filled faces, per CELL-pixel cell of the picture (`cols` a
    /// row): whether a contour edge's picture, widened, touches it; or
    /// everywhere (a contour edge reaching behind the eye).
    cells: Vec<bool>,
    cols: usize,
    rows: usize,
    everywhere: bool,
}

impl Contour {
    pub fn new(mesh: &Mesh) -> Contour {
        let n = mesh.indices.len() / 3;
        // Corners welded by position: split normals or colours must not
        // cut the surface into pieces.
        let mut ids = std::collections::HashMap::new();
        let mut positions = Vec::new();
        // On a grid of 1e-5 of the model's size: a seam generated from both
        // ends of a parameter range (cos 0 against cos 2 pi) welds too.
        let b = mesh.bounds();
        let cell = ((b.max - b.min).max_element() * 1e-5).max(f32::MIN_POSITIVE);
        let welded: Vec<u32> = mesh
            .vertices
            .iter()
            .map(|v| {
                let key = v.position.map(|x| (x / cell).round() as i64);
                let next = ids.len() as u32;
                *ids.entry(key).or_insert_with(|| {
                    positions.push(Vec3::from(v.position));
                    next
                })
            })
            .collect();
        let mut corners = Vec::with_capacity(n);
        let mut normals = Vec::with_capacity(n);
        let mut points = Vec::with_capacity(n);
        for t in mesh.indices.chunks_exact(3) {
            let p = |i: usize| Vec3::from(mesh.vertices[t[i] as usize].position);
            corners.push([t[0], t[1], t[2]]);
            normals.push((p(1) - p(0)).cross(p(2) - p(0)));
            points.push(p(0));
        }
        // Edge (welded, low id first) -> the triangles and their edge slot.
        let mut edges: std::collections::HashMap<(u32, u32), Vec<(u32, u8)>> =
            std::collections::HashMap::with_capacity(n * 2);
        let mut numbers = std::collections::HashMap::with_capacity(n * 2);
        let mut edge_of = vec![[NONE; 3]; n];
        let mut edge_corners = Vec::with_capacity(n * 2);
        for (t, c) in corners.iter().enumerate() {
            for e in 0..3 {
                let (i, j) = (c[e], c[(e + 1) % 3]);
                let a = welded[i as usize];
                let b = welded[j as usize];
                if a != b {
                    let key = (a.min(b), a.max(b));
                    edges.entry(key).or_default().push((t as u32, e as u8));
                    edge_of[t][e] = *numbers.entry(key).or_insert_with(|| {
                        edge_corners.push([i, j]);
                        edge_corners.len() as u32 - 1
                    });
                }
            }
        }
        let drawn = vec![0; edge_corners.len()];
        let mut neighbours = vec![[NONE; 3]; n];
        // Border edges joined into loops (union-find over welded ids).
        let mut parent: Vec<u32> = (0..positions.len() as u32).collect();
        fn root(parent: &mut [u32], mut a: u32) -> u32 {
            while parent[a as usize] != a {
                parent[a as usize] = parent[parent[a as usize] as usize];
                a = parent[a as usize];
            }
            a
        }
        let mut border = Vec::new();
        for (&(a, b), tris) in &edges {
            if let [(t0, e0), (t1, e1)] = tris[..] {
                neighbours[t0 as usize][e0 as usize] = t1;
                neighbours[t1 as usize][e1 as usize] = t0;
            } else {
                let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
                parent[ra as usize] = rb;
                border.push(a);
                border.push(b);
            }
        }
        let mut by_root: std::collections::BTreeMap<u32, Vec<u32>> = Default::default();
        for a in border {
            let r = root(&mut parent, a);
            by_root.entry(r).or_default().push(a);
        }
        let loops = by_root
            .into_values()
            .map(|mut v| {
                v.sort_unstable();
                v.dedup();
                v
            })
            .collect();
        let welded_corners = corners
            .iter()
            .map(|c| c.map(|i| welded[i as usize]))
            .collect();
        let screen = vec![None; positions.len()];
        Contour {
            corners,
            normals,
            points,
            neighbours,
            edge_of,
            edge_corners,
            drawn,
            frame: 0,
            welded: welded_corners,
            positions,
            loops,
            screen,
            back: vec![false; n],
            near: vec![false; n],
            contour: vec![false; n],
            openings: Vec::new(),
            cells: Vec::new(),
            cols: 0,
            rows: 0,
            everywhere: false,
        }
    }

    /// The most indices [`Contour::outline_faces`] writes: two per edge (a
    /// triangle soup has three edges a triangle, twice its index count) or
    /// three per face.
    pub fn max_indices(&self) -> usize {
        (self.edge_corners.len() * 2).max(self.corners.len() * 3)
    }

    /// The back faces whose outline of `width` pixels may show in a `size`
    /// picture drawn with `mvp` (object to clip space), seen from `eye`
    /// (object space), into `out` as `what` lists them.
    pub fn outline_faces(
        &mut self,
        eye: Vec3,
        mvp: Mat4,
        size: (u32, u32),
        width: f32,
        what: Primitives,
        out: &mut Vec<u32>,
    ) {
        out.clear();
        self.frame = self.frame.wrapping_add(1);
        if self.frame == 0 {
            self.drawn.fill(0);
            self.frame = 1;
        }
        let n = self.corners.len();
        for t in 0..n {
            self.back[t] = self.normals[t].dot(self.points[t] - eye) >= 0.0;
        }
        // Back faces on the contour, then a ring of back faces around them.
        for t in 0..n {
            self.near[t] = self.back[t]
                && self.neighbours[t]
                    .iter()
                    .any(|&u| u == NONE || !self.back[u as usize]);
        }
        self.contour.copy_from_slice(&self.near);
        // (Filled faces go by the picture, not by the ring.)
        let filled = what == Primitives::Triangles;
        if !filled {
            for t in 0..n {
                if self.back[t] && !self.contour[t] {
                    self.near[t] = self.neighbours[t]
                        .iter()
                        .any(|&u| u != NONE && self.contour[u as usize]);
                }
            }
        }
        // Pixel positions: for the openings' boxes, and the filled faces'
        // distance to the outline.
        if filled || !self.loops.is_empty() {
            self.project(mvp, size);
        }
        // The pictures of the openings, widened by the line (the list is
        // kept between frames, not allocated anew).
        let mut openings = std::mem::take(&mut self.openings);
        self.opening_boxes(width, &mut openings);
        if filled {
            self.mark_outline(size, width);
        }
        for t in 0..n {
            if !self.back[t] {
                continue;
            }
            // Its picture (None: a corner behind the eye, keep it).
            let face = || self.pixel_box(&self.welded[t]);
            let keep = if filled {
                self.contour[t]
                    || face().is_none_or(|b| overlaps(b, &openings) || self.near_outline(b))
            } else {
                let ray = self.points[t] - eye;
                let edge_on =
                    self.normals[t].dot(ray) <= EDGE_ON * self.normals[t].length() * ray.length();
                self.near[t]
                    || edge_on
                    || (!openings.is_empty() && face().is_none_or(|b| overlaps(b, &openings)))
            };
            if !keep {
                continue;
            }
            if filled {
                out.extend_from_slice(&self.corners[t]);
            } else {
                // Each edge once (two back faces share most of them).
                for &e in &self.edge_of[t] {
                    if e != NONE && self.drawn[e as usize] != self.frame {
                        self.drawn[e as usize] = self.frame;
                        out.extend_from_slice(&self.edge_corners[e as usize]);
                    }
                }
            }
        }
        self.openings = openings;
    }

    /// Each welded position's pixel position this frame: None behind the
    /// eye, or where it overflows (treated alike: drawn, never skipped).
    fn project(&mut self, mvp: Mat4, size: (u32, u32)) {
        let (w, h) = (size.0 as f32, size.1 as f32);
        for (s, p) in self.screen.iter_mut().zip(&self.positions) {
            let c = mvp * p.extend(1.0);
            *s = (c.w > 1e-6)
                .then(|| {
                    let ndc = c.xy() / c.w;
                    [(ndc.x * 0.5 + 0.5) * w, (ndc.y * 0.5 + 0.5) * h]
                })
                .filter(|q| q[0].is_finite() && q[1].is_finite());
        }
    }

    /// Pixel boxes [x0, y0, x1, y1] of the border loops this frame (a loop
    /// reaching behind the eye covers everything), from [`Contour::project`].
    fn opening_boxes(&self, width: f32, boxes: &mut Vec<[f32; 4]>) {
        boxes.clear();
        if self.loops.is_empty() {
            return;
        }
        let pad = width + 1.0;
        boxes.extend(self.loops.iter().map(|l| match self.pixel_box(l) {
            Some(b) => [b[0] - pad, b[1] - pad, b[2] + pad, b[3] + pad],
            None => [
                f32::NEG_INFINITY,
                f32::NEG_INFINITY,
                f32::INFINITY,
                f32::INFINITY,
            ],
        }));
    }

    /// The pixel box [x0, y0, x1, y1] of welded positions, from
    /// [`Contour::project`]; None where one lies behind the eye.
    fn pixel_box(&self, ids: &[u32]) -> Option<[f32; 4]> {
        let mut b = [
            f32::INFINITY,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NEG_INFINITY,
        ];
        for &v in ids {
            let [x, y] = self.screen[v as usize]?;
            b = [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)];
        }
        Some(b)
    }

    /// Marks the cells that the contour edges' pictures, widened by half
    /// the line and a pixel, touch (the cells are kept between frames).
    fn mark_outline(&mut self, size: (u32, u32), width: f32) {
        self.cols = (size.0 as f32 / CELL).ceil().max(1.0) as usize;
        self.rows = (size.1 as f32 / CELL).ceil().max(1.0) as usize;
        self.cells.clear();
        self.cells.resize(self.cols * self.rows, false);
        self.everywhere = false;
        let pad = width * 0.5 + 1.0;
        for t in 0..self.corners.len() {
            if !self.contour[t] {
                continue;
            }
            for e in 0..3 {
                let u = self.neighbours[t][e];
                if u != NONE && self.back[u as usize] {
                    continue;
                }
                let w = self.welded[t];
                match self.pixel_box(&[w[e], w[(e + 1) % 3]]) {
                    Some(b) => {
                        let (c0, c1) =
                            self.cell_range([b[0] - pad, b[1] - pad], [b[2] + pad, b[3] + pad]);
                        for y in c0[1]..=c1[1] {
                            self.cells[y * self.cols + c0[0]..=y * self.cols + c1[0]].fill(true);
                        }
                    }
                    None => {
                        self.everywhere = true;
                        return;
                    }
                }
            }
        }
    }

    /// The cells a pixel box touches, clamped to the grid: clamping keeps
    /// boxes that meet meeting, and what lies off the picture is not seen.
    fn cell_range(&self, lo: [f32; 2], hi: [f32; 2]) -> ([usize; 2], [usize; 2]) {
        let cell = |v: f32, n: usize| ((v / CELL).floor().max(0.0) as usize).min(n - 1);
        (
            [cell(lo[0], self.cols), cell(lo[1], self.rows)],
            [cell(hi[0], self.cols), cell(hi[1], self.rows)],
        )
    }

    /// Whether a face's pixel box touches a marked cell.
    fn near_outline(&self, b: [f32; 4]) -> bool {
        if self.everywhere {
            return true;
        }
        let (c0, c1) = self.cell_range([b[0], b[1]], [b[2], b[3]]);
        (c0[1]..=c1[1])
            .any(|y| self.cells[y * self.cols + c0[0]..=y * self.cols + c1[0]].contains(&true))
    }
}

/// Whether a pixel box meets one of `boxes`.
fn overlaps(b: [f32; 4], boxes: &[[f32; 4]]) -> bool {
    boxes
        .iter()
        .any(|o| b[0] <= o[2] && o[0] <= b[2] && b[1] <= o[3] && o[1] <= b[3])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{camera, models};

    /// Views no frame should give, but a hostile model or pose might: the
    /// eye inside the mesh, on it, a projection that overflows or is NaN. The
    /// selection must not panic, and lists only the mesh's own corners.
    #[test]
    fn extreme_views_select_without_panicking() {
        let mesh = models::icosphere(2);
        let mut c = Contour::new(&mesh);
        let proj = camera::perspective(30.0, 4.0 / 3.0, 0.1, 100.0);
        let mut out = Vec::new();
        for eye in [
            Vec3::ZERO,
            Vec3::new(0.0, -1.0, 0.0),
            Vec3::new(0.0, -6.0, 0.0),
        ] {
            let view = camera::look_at(eye, Vec3::new(0.0, 1.0, 0.0), Vec3::Z);
            for scale in [1.0f32, 1e38, 0.0, f32::NAN] {
                let mvp = Mat4::from_scale(Vec3::splat(scale)) * proj * view;
                for what in [Primitives::Edges, Primitives::Triangles] {
                    for width in [1.0, 8.0] {
                        c.outline_faces(eye, mvp, (640, 480), width, what, &mut out);
                        assert!(out.len() <= c.max_indices());
                        assert!(out.iter().all(|&i| (i as usize) < mesh.vertices.len()));
                    }
                }
            }
        }
    }
}
