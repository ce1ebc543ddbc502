//! Draws a model over a background frame the thesis' way: the object with
//! toon, Gooch or Phong shading, then its silhouette as back faces in
//! polygon mode LINE with wide lines (Raskar and Cohen), depth-tested
//! against the front faces so that only the outline shows.
//!
//! Without wide lines (or fill-mode LINE) the fallback draws the back faces
//! filled, once per offset on a disc of the line's radius in screen space:
//! the shifted copies stick out past the outline by the same amount. Both
//! draw only the back faces near the outline (contour.rs).

use super::contour::{Contour, Primitives};
use super::mesh::Mesh;
use crate::frame::Frame;
use crate::gpu::{
    self, vk, Access, Binding, Buffer, Context, DepthTest, DescriptorPool, FrameRecorder,
    GraphicsPipelineDesc, Image, MemoryLocation, Pipeline, PipelineLayout, RoundTrip,
};
use crate::shaders;
use glam::{Mat4, Vec3};
use std::sync::Arc;

pub use crate::style::Shading;

/// How the silhouette is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutlineMethod {
    /// Back faces as wide lines (needs wideLines and fillModeNonSolid).
    WideLines,
    /// Back faces filled at screen-space offsets (works everywhere).
    OffsetBackFaces,
}

/// Everything one frame of object rendering depends on.
#[derive(Clone, Debug)]
pub struct DrawParams {
    pub shading: Shading,
    /// Silhouette width in pixels; 0 = none.
    pub silhouette: f32,
    pub force_fallback: bool,
    pub view: Mat4,
    pub proj: Mat4,
    pub light_eye: Vec3,
    pub color1: [f32; 3],
    pub color2: [f32; 3],
    pub warm: [f32; 3],
    pub cool: [f32; 3],
    pub diffuse_warm: f32,
    pub diffuse_cool: f32,
}

impl DrawParams {
    /// The default view of an object of size 1 on the marker (camera orbit
    /// 30/25 degrees at 2.6, looking at height `target_z`; light from the
    /// upper left; the thesis' colours), as `render` uses without flags.
    pub fn standard(
        shading: Shading,
        silhouette: f32,
        width: u32,
        height: u32,
        target_z: f32,
    ) -> DrawParams {
        use super::camera;
        DrawParams {
            shading,
            silhouette,
            force_fallback: false,
            view: camera::orbit(30.0, 25.0, 2.6, Vec3::new(0.0, 0.0, target_z)),
            proj: camera::perspective(40.0, width as f32 / height as f32, 0.05, 100.0),
            light_eye: camera::light_in_eye_space(-35.0, 35.0, 10.0),
            color1: [0.9, 0.6, 0.2],
            color2: [0.5, 0.3, 0.1],
            warm: [0.6, 0.6, 0.0],
            cool: [0.0, 0.0, 0.6],
            diffuse_warm: 0.45,
            diffuse_cool: 0.45,
        }
    }
}

const COLOR_FORMAT: vk::Format = vk::Format::R8G8B8A8_UNORM;
const DEPTH_FORMAT: vk::Format = vk::Format::D32_SFLOAT;
const UBO_BYTES: u64 = 2 * 64 + 6 * 16;
/// Uniform buffers and descriptor sets: one per frame slot.
const SLOTS: usize = 3;

/// Silhouettes up to this width draw only the back faces near the outline
/// (see contour.rs); wider ones reach further in: all of them.
const CONTOUR_MAX_WIDTH: f32 = 8.0;
/// Models up to this size get the contour selection (about 0.12 ms of CPU
/// a frame for the 6400-triangle teapot, so some 4 ms here); bigger ones
/// draw every back face rather than spend the render thread's time.
const CONTOUR_MAX_TRIANGLES: usize = 200_000;

/// The model's vertex and index buffers.
struct Geometry {
    vertices: Buffer,
    indices: Buffer,
    count: u32,
    contour: Option<Contour>,
    /// Per frame slot (none without a contour): the back faces the outline
    /// draws this frame, as index pairs of their edges (wide lines) or
    /// triangles (offsets), written by the host like the uniforms.
    outline_indices: Vec<Buffer>,
    scratch: Vec<u32>,
}

/// Built field by field; a half-built renderer is dropped like a whole one.
pub struct ObjectRenderer {
    layout: Arc<PipelineLayout>,
    /// Toon, Gooch, Phong.
    fill: Vec<Arc<Pipeline>>,
    outline_lines: Option<Arc<Pipeline>>,
    /// Wide lines from a LINE_LIST of edges (with `outline_lines`).
    outline_edges: Option<Arc<Pipeline>>,
    outline_offset: Option<Arc<Pipeline>>,
    pool: Option<DescriptorPool>,
    /// Per frame slot: the uniforms the host writes while recording.
    ubos: Vec<Buffer>,
    sets: Vec<vk::DescriptorSet>,
    geometry: Option<Geometry>,
    /// Per frame slot.
    depth: Vec<Option<Image>>,
    round_trip: Option<RoundTrip>,
    max_line_width: f32,
    /// Wide-line silhouettes from every back face, as the thesis drew them
    /// (tests and `bench --objects` compare the two).
    all_back_faces: bool,
    /// What the last recorded frame's outline submitted.
    last_outline: OutlineCount,
    /// The offset fallback's clip-space offsets (rewritten each frame).
    offsets: Vec<[f32; 2]>,
}

/// An outline's work in counts that do not swing with the machine.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OutlineCount {
    /// Lines (an edge list) or triangles (polygon mode LINE draws a back
    /// face's three edges; the offsets fill it) per draw.
    pub primitives: u32,
    pub lines: bool,
    /// Draws: 1, or one per offset (0: no outline).
    pub draws: u32,
}

fn spirv(name: &str) -> gpu::Result<&'static [u8]> {
    shaders::spirv(name).ok_or_else(|| gpu::GpuError::MissingShader(name.into()))
}

fn vertex_bytes(mesh: &Mesh) -> Vec<u8> {
    let mut v = Vec::with_capacity(mesh.vertices.len() * 36);
    for x in &mesh.vertices {
        for f in x.position.iter().chain(&x.normal).chain(&x.color) {
            v.extend_from_slice(&f.to_le_bytes());
        }
    }
    v
}

fn upload_geometry(ctx: &Context, mesh: &Mesh) -> gpu::Result<Geometry> {
    if mesh.indices.is_empty() {
        return Err(gpu::GpuError::Unsupported(
            "the model has no triangles".into(),
        ));
    }
    let index_bytes: Vec<u8> = mesh.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
    let vertices = ctx.create_buffer_with_data(
        "model vertices",
        &vertex_bytes(mesh),
        vk::BufferUsageFlags::VERTEX_BUFFER,
    )?;
    let indices = ctx.create_buffer_with_data(
        "model indices",
        &index_bytes,
        vk::BufferUsageFlags::INDEX_BUFFER,
    )?;
    // Above CONTOUR_MAX_TRIANGLES every back face is drawn instead.
    let contour = (mesh.triangle_count() <= CONTOUR_MAX_TRIANGLES).then(|| Contour::new(mesh));
    // Never empty (a buffer of size 0 is invalid), even if every edge is
    // degenerate.
    let most = contour.as_ref().map_or(0, Contour::max_indices);
    let outline_bytes = 4 * most.max(2) as u64;
    let mut outline_indices = Vec::with_capacity(SLOTS);
    for i in (0..SLOTS).filter(|_| contour.is_some()) {
        outline_indices.push(ctx.create_buffer(
            &format!("outline indices {i}"),
            outline_bytes,
            vk::BufferUsageFlags::INDEX_BUFFER,
            MemoryLocation::CpuToGpu,
        )?);
    }
    Ok(Geometry {
        vertices,
        indices,
        count: mesh.indices.len() as u32,
        scratch: Vec::with_capacity(most),
        contour,
        outline_indices,
    })
}

impl ObjectRenderer {
    pub fn new(ctx: &Context, mesh: &Mesh) -> gpu::Result<ObjectRenderer> {
        if mesh.indices.is_empty() {
            return Err(gpu::GpuError::Unsupported(
                "the model has no triangles".into(),
            ));
        }
        let stages = vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT;
        let layout = ctx.shared_layout(
            "object layout",
            &[vk::DescriptorType::UNIFORM_BUFFER],
            stages,
            8,
        )?;
        let mut r = ObjectRenderer {
            layout,
            fill: Vec::new(),
            outline_lines: None,
            outline_edges: None,
            outline_offset: None,
            pool: None,
            ubos: Vec::new(),
            sets: Vec::new(),
            geometry: None,
            depth: Vec::new(),
            round_trip: None,
            max_line_width: ctx.info().line_width_range[1],
            all_back_faces: false,
            last_outline: OutlineCount::default(),
            offsets: Vec::new(),
        };
        // On an error what was built goes with `r`.
        r.build(ctx, mesh)?;
        Ok(r)
    }

    fn build(&mut self, ctx: &Context, mesh: &Mesh) -> gpu::Result<()> {
        let layout = &self.layout;
        let vs = spirv("object.vert")?;
        let desc =
            |name, fs, cull, polygon_mode, depth_compare, depth_write, dynamic_line_width| {
                GraphicsPipelineDesc {
                    name,
                    vertex_spirv: vs,
                    fragment_spirv: fs,
                    stride: 36,
                    attributes: &[3, 3, 3],
                    cull,
                    polygon_mode,
                    topology: vk::PrimitiveTopology::TRIANGLE_LIST,
                    depth: Some(DepthTest {
                        format: DEPTH_FORMAT,
                        compare: depth_compare,
                        write: depth_write,
                    }),
                    dynamic_line_width,
                    color_format: COLOR_FORMAT,
                    fragment_spec: &[],
                }
            };
        let outline = spirv("outline.frag")?;
        let info = ctx.info();
        let mut descs = Vec::new();
        for (name, fs) in [
            ("toon object", "toon.frag"),
            ("gooch object", "gooch.frag"),
            ("phong object", "phong.frag"),
        ] {
            descs.push(desc(
                name,
                spirv(fs)?,
                vk::CullModeFlags::BACK,
                vk::PolygonMode::FILL,
                vk::CompareOp::LESS,
                true,
                false,
            ));
        }
        // The thesis' LESS_OR_EQUAL variant: lines on back faces show only
        // outside the front faces, i.e. as the outline.
        descs.push(desc(
            "outline (offset back faces)",
            outline,
            vk::CullModeFlags::FRONT,
            vk::PolygonMode::FILL,
            vk::CompareOp::LESS_OR_EQUAL,
            false,
            false,
        ));
        if info.wide_lines && info.fill_mode_non_solid {
            descs.push(desc(
                "outline (wide lines)",
                outline,
                vk::CullModeFlags::FRONT,
                vk::PolygonMode::LINE,
                vk::CompareOp::LESS_OR_EQUAL,
                false,
                true,
            ));
            // The same lines from the contour's edge list: each edge once.
            descs.push(GraphicsPipelineDesc {
                topology: vk::PrimitiveTopology::LINE_LIST,
                ..desc(
                    "outline (edges)",
                    outline,
                    vk::CullModeFlags::NONE,
                    vk::PolygonMode::FILL,
                    vk::CompareOp::LESS_OR_EQUAL,
                    false,
                    true,
                )
            });
        }
        let made = ctx.shared_pipelines(
            layout,
            &descs,
            |d| d.id(),
            |d| ctx.create_graphics_pipeline(layout, d),
        )?;
        let mut made = made.into_iter();
        self.fill.extend(made.by_ref().take(3));
        self.outline_offset = made.next();
        self.outline_lines = made.next();
        self.outline_edges = made.next();
        let pool = self.pool.insert(ctx.create_descriptor_pool(
            "object sets",
            SLOTS as u32,
            &[(vk::DescriptorType::UNIFORM_BUFFER, SLOTS as u32)],
        )?);
        for i in 0..SLOTS {
            self.ubos.push(ctx.create_buffer(
                &format!("object uniforms {i}"),
                UBO_BYTES,
                vk::BufferUsageFlags::UNIFORM_BUFFER,
                MemoryLocation::CpuToGpu,
            )?);
            self.sets.push(ctx.create_descriptor_set(
                &format!("object set {i}"),
                pool,
                &self.layout,
                &[Binding::Uniform(&self.ubos[i])],
            )?);
        }
        self.geometry = Some(upload_geometry(ctx, mesh)?);
        Ok(())
    }

    /// Draws another model from now on; the pipelines stay (they do not
    /// depend on the mesh), so switching objects compiles nothing.
    pub fn replace_mesh(&mut self, ctx: &Context, mesh: &Mesh) -> gpu::Result<()> {
        // The old buffers are released once the frames drawing them finish.
        self.geometry = Some(upload_geometry(ctx, mesh)?);
        Ok(())
    }

    /// Silhouettes from every back face (true), or from those near the
    /// outline only (false, the default: the same picture), either method.
    pub fn set_all_back_faces(&mut self, all: bool) {
        self.all_back_faces = all;
    }

    /// What the last recorded frame's outline submitted (`bench --objects`).
    pub fn last_outline(&self) -> OutlineCount {
        self.last_outline
    }

    /// Which outline method `params` gets on this device.
    pub fn outline_method(&self, params: &DrawParams) -> OutlineMethod {
        if params.force_fallback
            || self.outline_lines.is_none()
            || params.silhouette > self.max_line_width
        {
            OutlineMethod::OffsetBackFaces
        } else {
            OutlineMethod::WideLines
        }
    }

    /// Draws the model over `background` and returns the composite (a
    /// one-frame round trip; a frame loop uses [`ObjectRenderer::record`]).
    pub fn render(
        &mut self,
        ctx: &Context,
        background: &Frame,
        params: &DrawParams,
    ) -> gpu::Result<Frame> {
        let mut rt = match self.round_trip.take() {
            Some(r) => r,
            None => ctx.create_round_trip("object")?,
        };
        let mut out = Frame::new(1, 1);
        let r = rt.run(ctx, background, &mut out, |fr, picture| {
            self.record(ctx, fr, picture, params)
        });
        self.round_trip = Some(rt);
        r.map(|_| out)
    }

    /// Records the object drawn into `picture` (RGBA8, kept: the object
    /// lands on what is there), with the slot's depth buffer; marked "objects".
    pub fn record(
        &mut self,
        ctx: &Context,
        fr: &mut FrameRecorder<'_, '_>,
        picture: &Image,
        params: &DrawParams,
    ) -> gpu::Result<()> {
        let slot = fr.slot();
        if slot >= SLOTS {
            return Err(gpu::GpuError::Unsupported(format!(
                "frame slot {slot} (at most {SLOTS})"
            )));
        }
        let (w, h) = (picture.width, picture.height);
        self.prepare_depth(ctx, slot, w, h)?;
        self.write_uniforms(slot, params);
        let method = self.outline_method(params);
        if method == OutlineMethod::OffsetBackFaces {
            disc_offsets(params.silhouette * 0.5, w, h, &mut self.offsets);
        }
        let offsets = match method {
            OutlineMethod::OffsetBackFaces => &self.offsets[..],
            OutlineMethod::WideLines => &[],
        };
        let g = self.geometry.as_mut().expect("built");
        // The back faces near the outline, where that is all it needs
        // (either method: the offset copies reach as far as the lines).
        let selection = match &mut g.contour {
            Some(c)
                if params.silhouette > 0.0
                    && params.silhouette <= CONTOUR_MAX_WIDTH
                    && !self.all_back_faces =>
            {
                Some(c)
            }
            _ => None,
        };
        let contour = selection.is_some();
        let mut outline_count = g.count;
        if let Some(c) = selection {
            let eye = params.view.inverse().transform_point3(Vec3::ZERO);
            let mvp = params.proj * params.view;
            let what = match method {
                OutlineMethod::WideLines => Primitives::Edges,
                OutlineMethod::OffsetBackFaces => Primitives::Triangles,
            };
            c.outline_faces(eye, mvp, (w, h), params.silhouette, what, &mut g.scratch);
            outline_count = g.scratch.len() as u32;
            // The slot's previous frame has finished (its fence).
            let dst = g.outline_indices[slot].mapped_mut().expect("host-visible");
            for (d, i) in dst.chunks_exact_mut(4).zip(&g.scratch) {
                d.copy_from_slice(&i.to_le_bytes());
            }
            fr.buffer(&g.outline_indices[slot], Access::HostWrite);
        }
        let g = self.geometry.as_ref().expect("built");
        self.last_outline = match (params.silhouette > 0.0 && outline_count > 0, method) {
            (false, _) => OutlineCount::default(),
            (true, OutlineMethod::WideLines) => OutlineCount {
                primitives: outline_count / if contour { 2 } else { 3 },
                lines: contour,
                draws: 1,
            },
            (true, OutlineMethod::OffsetBackFaces) => OutlineCount {
                primitives: outline_count / 3,
                lines: false,
                draws: offsets.len() as u32,
            },
        };
        let depth = self.depth[slot].as_ref().expect("prepared");
        let set = self.sets[slot];
        fr.buffer(&self.ubos[slot], Access::HostWrite);
        fr.image(picture, Access::ColorAttachmentLoad);
        fr.image_discard(depth, Access::DepthAttachment);
        let rec = fr.rec();
        rec.begin_rendering(picture, Some(depth), vk::AttachmentLoadOp::LOAD);
        let fill = match params.shading {
            Shading::Toon => &self.fill[0],
            Shading::Gooch => &self.fill[1],
            Shading::Phong => &self.fill[2],
        };
        rec.bind(fill, set);
        rec.bind_geometry(&g.vertices, &g.indices);
        rec.push_constants(&self.layout, &[0u8; 8]);
        rec.draw_indexed(g.count);
        if params.silhouette > 0.0 {
            match method {
                OutlineMethod::WideLines => {
                    let lines = if contour {
                        &self.outline_edges
                    } else {
                        &self.outline_lines
                    };
                    rec.bind(lines.as_ref().expect("wide lines"), set);
                    rec.set_line_width(params.silhouette);
                    rec.push_constants(&self.layout, &[0u8; 8]);
                    if contour {
                        rec.bind_geometry(&g.vertices, &g.outline_indices[slot]);
                    }
                    if outline_count > 0 {
                        rec.draw_indexed(outline_count);
                    }
                }
                OutlineMethod::OffsetBackFaces => {
                    rec.bind(self.outline_offset.as_ref().expect("built"), set);
                    if contour {
                        rec.bind_geometry(&g.vertices, &g.outline_indices[slot]);
                    }
                    for o in offsets.iter().filter(|_| outline_count > 0) {
                        let mut b = [0u8; 8];
                        b[..4].copy_from_slice(&o[0].to_le_bytes());
                        b[4..].copy_from_slice(&o[1].to_le_bytes());
                        rec.push_constants(&self.layout, &b);
                        rec.draw_indexed(outline_count);
                    }
                }
            }
        }
        rec.end_rendering();
        fr.mark("objects", 1);
        Ok(())
    }

    /// GPU time of the object passes (fill + silhouette) of the last
    /// [`ObjectRenderer::render`], ms.
    pub fn last_object_ms(&mut self, ctx: &Context) -> gpu::Result<Option<f64>> {
        let Some(rt) = &mut self.round_trip else {
            return Ok(None);
        };
        Ok(rt
            .times(ctx)?
            .into_iter()
            .find(|m| &*m.0 == "objects")
            .map(|m| m.2))
    }

    fn write_uniforms(&mut self, slot: usize, p: &DrawParams) {
        let mvp = p.proj * p.view;
        let vec4s = [
            [p.light_eye.x, p.light_eye.y, p.light_eye.z, 1.0],
            [p.color1[0], p.color1[1], p.color1[2], 1.0],
            [p.color2[0], p.color2[1], p.color2[2], 1.0],
            [p.warm[0], p.warm[1], p.warm[2], p.diffuse_warm],
            [p.cool[0], p.cool[1], p.cool[2], p.diffuse_cool],
            [0.0, 0.0, 0.0, 1.0],
        ];
        let floats = [mvp, p.view]
            .into_iter()
            .flat_map(|m| m.to_cols_array())
            .chain(vec4s.into_iter().flatten());
        // The slot's previous frame has finished (its fence): safe to
        // overwrite, straight into the mapped buffer.
        let dst = self.ubos[slot].mapped_mut().expect("host-visible");
        for (d, f) in dst[..UBO_BYTES as usize].chunks_exact_mut(4).zip(floats) {
            d.copy_from_slice(&f.to_le_bytes());
        }
    }

    fn prepare_depth(&mut self, ctx: &Context, slot: usize, w: u32, h: u32) -> gpu::Result<()> {
        if self.depth.len() <= slot {
            self.depth.resize_with(slot + 1, || None);
        }
        if let Some(d) = &self.depth[slot] {
            if (d.width, d.height) == (w, h) {
                return Ok(());
            }
        }
        self.depth[slot] = None;
        self.depth[slot] = Some(ctx.create_image(
            "object depth",
            w,
            h,
            DEPTH_FORMAT,
            vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
        )?);
        Ok(())
    }
}

/// Clip-space offsets covering a disc of `radius` pixels (1-pixel steps),
/// into `out` (kept by the renderer: a frame allocates nothing).
fn disc_offsets(radius: f32, width: u32, height: u32, out: &mut Vec<[f32; 2]>) {
    out.clear();
    let steps = radius.ceil() as i32;
    for ring in 1..=steps {
        let r = (ring as f32).min(radius);
        let n = (std::f32::consts::TAU * r).ceil().max(4.0) as i32;
        for k in 0..n {
            let a = k as f32 / n as f32 * std::f32::consts::TAU;
            out.push([
                2.0 * r * a.cos() / width as f32,
                2.0 * r * a.sin() / height as f32,
            ]);
        }
    }
}
