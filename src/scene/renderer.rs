//! Draws a model over a background frame the thesis' way: the object with
//! toon, Gooch or Phong shading, then its silhouette as back faces in
//! polygon mode LINE with wide lines (Raskar and Cohen), depth-tested
//! against the front faces so that only the outline shows.
//!
//! Without wide lines (or fill-mode LINE) the fallback draws the back faces
//! filled, once per offset on a disc of the line's radius in screen space:
//! the shifted copies stick out past the outline by the same amount.

use super::mesh::Mesh;
use crate::frame::Frame;
use crate::gpu::{
    self, vk, Access, Barrier, Binding, Buffer, CommandStream, Context, DepthTest, DescriptorPool,
    GraphicsPipelineDesc, Image, MemoryLocation, Pipeline, PipelineLayout, TimestampPool,
};
use crate::shaders;
use glam::{Mat4, Vec3};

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

struct Targets {
    width: u32,
    height: u32,
    color: Image,
    depth: Image,
    staging: Buffer,
    readback: Buffer,
    stream: CommandStream,
    timestamps: TimestampPool,
}

pub struct ObjectRenderer {
    layout: PipelineLayout,
    /// Toon, Gooch, Phong.
    fill: Vec<Pipeline>,
    outline_lines: Option<Pipeline>,
    outline_offset: Pipeline,
    pool: DescriptorPool,
    set: vk::DescriptorSet,
    ubo: Buffer,
    vertices: Buffer,
    indices: Buffer,
    index_count: u32,
    targets: Option<Targets>,
    max_line_width: f32,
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

impl ObjectRenderer {
    pub fn new(ctx: &Context, mesh: &Mesh) -> gpu::Result<ObjectRenderer> {
        if mesh.indices.is_empty() {
            return Err(gpu::GpuError::Unsupported(
                "the model has no triangles".into(),
            ));
        }
        let stages = vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT;
        let layout = ctx.create_pipeline_layout(
            "object layout",
            &[vk::DescriptorType::UNIFORM_BUFFER],
            stages,
            8,
        )?;
        // Built in order; `parts` owns what exists so far for error paths.
        let mut parts = Parts {
            layout: Some(layout),
            ..Default::default()
        };
        match Self::build(ctx, mesh, &mut parts) {
            Ok(r) => Ok(r),
            Err(e) => {
                parts.destroy(ctx);
                Err(e)
            }
        }
    }

    fn build(ctx: &Context, mesh: &Mesh, parts: &mut Parts) -> gpu::Result<ObjectRenderer> {
        let layout = parts.layout.as_ref().unwrap();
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
                    depth: Some(DepthTest {
                        format: DEPTH_FORMAT,
                        compare: depth_compare,
                        write: depth_write,
                    }),
                    dynamic_line_width,
                    color_format: COLOR_FORMAT,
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
        }
        let made = ctx.build_pipelines(&descs, |d| ctx.create_graphics_pipeline(layout, d))?;
        let mut made = made.into_iter();
        parts.pipelines.extend(made.by_ref().take(3));
        parts.outline_offset = made.next();
        parts.outline_lines = made.next();
        parts.ubo = Some(ctx.create_buffer(
            "object uniforms",
            UBO_BYTES,
            vk::BufferUsageFlags::UNIFORM_BUFFER,
            MemoryLocation::CpuToGpu,
        )?);
        parts.pool = Some(ctx.create_descriptor_pool(
            "object sets",
            1,
            &[(vk::DescriptorType::UNIFORM_BUFFER, 1)],
        )?);
        let set = ctx.create_descriptor_set(
            "object set",
            parts.pool.as_ref().unwrap(),
            layout,
            &[Binding::Uniform(parts.ubo.as_ref().unwrap())],
        )?;
        let index_bytes: Vec<u8> = mesh.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        parts.vertices = Some(ctx.create_buffer_with_data(
            "model vertices",
            &vertex_bytes(mesh),
            vk::BufferUsageFlags::VERTEX_BUFFER,
        )?);
        parts.indices = Some(ctx.create_buffer_with_data(
            "model indices",
            &index_bytes,
            vk::BufferUsageFlags::INDEX_BUFFER,
        )?);
        Ok(ObjectRenderer {
            layout: parts.layout.take().unwrap(),
            fill: std::mem::take(&mut parts.pipelines),
            outline_lines: parts.outline_lines.take(),
            outline_offset: parts.outline_offset.take().unwrap(),
            pool: parts.pool.take().unwrap(),
            set,
            ubo: parts.ubo.take().unwrap(),
            vertices: parts.vertices.take().unwrap(),
            indices: parts.indices.take().unwrap(),
            index_count: mesh.indices.len() as u32,
            targets: None,
            max_line_width: info.line_width_range[1],
        })
    }

    /// Draws another model from now on; the pipelines stay (they do not
    /// depend on the mesh), so switching objects compiles nothing.
    pub fn replace_mesh(&mut self, ctx: &Context, mesh: &Mesh) -> gpu::Result<()> {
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
        let indices = match ctx.create_buffer_with_data(
            "model indices",
            &index_bytes,
            vk::BufferUsageFlags::INDEX_BUFFER,
        ) {
            Ok(b) => b,
            Err(e) => {
                ctx.destroy_buffer(vertices);
                return Err(e);
            }
        };
        // The old buffers may be in a submitted frame.
        ctx.wait_idle()?;
        ctx.destroy_buffer(std::mem::replace(&mut self.vertices, vertices));
        ctx.destroy_buffer(std::mem::replace(&mut self.indices, indices));
        self.index_count = mesh.indices.len() as u32;
        Ok(())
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

    /// Draws the model over `background` and returns the composite.
    pub fn render(
        &mut self,
        ctx: &Context,
        background: &Frame,
        params: &DrawParams,
    ) -> gpu::Result<Frame> {
        self.prepare(ctx, background.width, background.height)?;
        self.write_uniforms(params);
        let method = self.outline_method(params);
        let t = self.targets.as_mut().unwrap();
        let bytes = background.rgba.len();
        t.staging.mapped_mut().expect("host-visible")[..bytes].copy_from_slice(&background.rgba);
        let (w, h) = (t.width, t.height);
        let offsets = match method {
            OutlineMethod::OffsetBackFaces => disc_offsets(params.silhouette * 0.5, w, h),
            OutlineMethod::WideLines => Vec::new(),
        };
        let this = &*self;
        let t = this.targets.as_ref().unwrap();
        ctx.record(&t.stream, |rec| {
            rec.reset_timestamps(&t.timestamps);
            rec.timestamp(&t.timestamps, 0);
            rec.barrier(&[
                Barrier::Image {
                    image: &t.color,
                    from: &[Access::AnyPrevious],
                    to: &[Access::TransferWrite],
                },
                Barrier::Image {
                    image: &t.depth,
                    from: &[Access::AnyPrevious],
                    to: &[Access::DepthAttachment],
                },
                // Uniforms written by the host before this submission.
                Barrier::Memory {
                    from: &[Access::HostWrite],
                    to: &[Access::AnyShaderRead],
                },
            ]);
            rec.copy_buffer_to_image(&t.staging, &t.color, w);
            rec.barrier(&[Barrier::Image {
                image: &t.color,
                from: &[Access::TransferWrite],
                to: &[Access::ColorAttachmentLoad],
            }]);
            rec.timestamp(&t.timestamps, 1);
            rec.begin_rendering(&t.color, Some(&t.depth), vk::AttachmentLoadOp::LOAD);
            let fill = match params.shading {
                Shading::Toon => &this.fill[0],
                Shading::Gooch => &this.fill[1],
                Shading::Phong => &this.fill[2],
            };
            rec.bind(fill, this.set);
            rec.bind_geometry(&this.vertices, &this.indices);
            rec.push_constants(&this.layout, &[0u8; 8]);
            rec.draw_indexed(this.index_count);
            if params.silhouette > 0.0 {
                match method {
                    OutlineMethod::WideLines => {
                        rec.bind(this.outline_lines.as_ref().unwrap(), this.set);
                        rec.set_line_width(params.silhouette);
                        rec.push_constants(&this.layout, &[0u8; 8]);
                        rec.draw_indexed(this.index_count);
                    }
                    OutlineMethod::OffsetBackFaces => {
                        rec.bind(&this.outline_offset, this.set);
                        for o in &offsets {
                            let mut b = [0u8; 8];
                            b[..4].copy_from_slice(&o[0].to_le_bytes());
                            b[4..].copy_from_slice(&o[1].to_le_bytes());
                            rec.push_constants(&this.layout, &b);
                            rec.draw_indexed(this.index_count);
                        }
                    }
                }
            }
            rec.end_rendering();
            rec.timestamp(&t.timestamps, 2);
            rec.barrier(&[Barrier::Image {
                image: &t.color,
                from: &[Access::ColorAttachmentLoad],
                to: &[Access::TransferRead],
            }]);
            rec.copy_image_to_buffer(&t.color, &t.readback, w);
            rec.barrier(&[Barrier::Memory {
                from: &[Access::TransferWrite],
                to: &[Access::HostRead],
            }]);
            rec.timestamp(&t.timestamps, 3);
            Ok(())
        })?;
        ctx.submit(&t.stream)?;
        ctx.wait(&t.stream)?;
        let mut out = Frame::new(w, h);
        out.rgba
            .copy_from_slice(&t.readback.mapped().expect("host-visible")[..bytes]);
        Ok(out)
    }

    /// GPU time of the object passes (fill + silhouette) of the last frame, ms.
    pub fn last_object_ms(&self, ctx: &Context) -> gpu::Result<Option<f64>> {
        let Some(t) = &self.targets else {
            return Ok(None);
        };
        if !ctx.info().timestamps {
            return Ok(None);
        }
        let ts = ctx.read_timestamps_ms(&t.timestamps, 4)?;
        Ok(Some(ts[2] - ts[1]))
    }

    fn write_uniforms(&mut self, p: &DrawParams) {
        let mut b = Vec::with_capacity(UBO_BYTES as usize);
        let mvp = p.proj * p.view;
        for m in [mvp, p.view] {
            for f in m.to_cols_array() {
                b.extend_from_slice(&f.to_le_bytes());
            }
        }
        let vec4s = [
            [p.light_eye.x, p.light_eye.y, p.light_eye.z, 1.0],
            [p.color1[0], p.color1[1], p.color1[2], 1.0],
            [p.color2[0], p.color2[1], p.color2[2], 1.0],
            [p.warm[0], p.warm[1], p.warm[2], p.diffuse_warm],
            [p.cool[0], p.cool[1], p.cool[2], p.diffuse_cool],
            [0.0, 0.0, 0.0, 1.0],
        ];
        for v in vec4s {
            for f in v {
                b.extend_from_slice(&f.to_le_bytes());
            }
        }
        self.ubo.mapped_mut().expect("host-visible")[..b.len()].copy_from_slice(&b);
    }

    fn prepare(&mut self, ctx: &Context, width: u32, height: u32) -> gpu::Result<()> {
        if let Some(t) = &self.targets {
            if (t.width, t.height) == (width, height) {
                return Ok(());
            }
        }
        if let Some(t) = self.targets.take() {
            destroy_targets(ctx, t);
        }
        let bytes = width as u64 * height as u64 * 4;
        let color = ctx.create_image(
            "object colour target",
            width,
            height,
            COLOR_FORMAT,
            vk::ImageUsageFlags::COLOR_ATTACHMENT
                | vk::ImageUsageFlags::TRANSFER_SRC
                | vk::ImageUsageFlags::TRANSFER_DST,
        )?;
        let rest = (|| -> gpu::Result<_> {
            let depth = ctx.create_image(
                "object depth",
                width,
                height,
                DEPTH_FORMAT,
                vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
            )?;
            let staging = ctx.create_buffer(
                "object background",
                bytes,
                vk::BufferUsageFlags::TRANSFER_SRC,
                MemoryLocation::CpuToGpu,
            );
            let staging = match staging {
                Ok(s) => s,
                Err(e) => {
                    ctx.destroy_image(depth);
                    return Err(e);
                }
            };
            let readback = match ctx.create_buffer(
                "object readback",
                bytes,
                vk::BufferUsageFlags::TRANSFER_DST,
                MemoryLocation::GpuToCpu,
            ) {
                Ok(r) => r,
                Err(e) => {
                    ctx.destroy_buffer(staging);
                    ctx.destroy_image(depth);
                    return Err(e);
                }
            };
            let stream = ctx.create_stream("object frame");
            let timestamps = ctx.create_timestamps("object timestamps", 4);
            match (stream, timestamps) {
                (Ok(s), Ok(t)) => Ok((depth, staging, readback, s, t)),
                (s, t) => {
                    if let Ok(s) = s {
                        ctx.destroy_stream(s);
                    }
                    if let Ok(t) = t {
                        ctx.destroy_timestamps(t);
                    }
                    ctx.destroy_buffer(readback);
                    ctx.destroy_buffer(staging);
                    ctx.destroy_image(depth);
                    Err(gpu::GpuError::Unsupported(
                        "cannot create the object frame's command stream".into(),
                    ))
                }
            }
        })();
        match rest {
            Ok((depth, staging, readback, stream, timestamps)) => {
                self.targets = Some(Targets {
                    width,
                    height,
                    color,
                    depth,
                    staging,
                    readback,
                    stream,
                    timestamps,
                });
                Ok(())
            }
            Err(e) => {
                ctx.destroy_image(color);
                Err(e)
            }
        }
    }

    pub fn destroy(mut self, ctx: &Context) {
        if let Some(t) = self.targets.take() {
            destroy_targets(ctx, t);
        }
        for p in self.fill.drain(..) {
            ctx.destroy_pipeline(p);
        }
        if let Some(p) = self.outline_lines.take() {
            ctx.destroy_pipeline(p);
        }
        ctx.destroy_pipeline(self.outline_offset);
        ctx.destroy_descriptor_pool(self.pool);
        ctx.destroy_buffer(self.ubo);
        ctx.destroy_buffer(self.vertices);
        ctx.destroy_buffer(self.indices);
        ctx.destroy_pipeline_layout(self.layout);
    }
}

/// Clip-space offsets covering a disc of `radius` pixels (1-pixel steps).
fn disc_offsets(radius: f32, width: u32, height: u32) -> Vec<[f32; 2]> {
    let mut out = Vec::new();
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
    out
}

fn destroy_targets(ctx: &Context, t: Targets) {
    ctx.destroy_stream(t.stream);
    ctx.destroy_timestamps(t.timestamps);
    ctx.destroy_buffer(t.readback);
    ctx.destroy_buffer(t.staging);
    ctx.destroy_image(t.depth);
    ctx.destroy_image(t.color);
}

/// What `build` has made so far.
#[derive(Default)]
struct Parts {
    layout: Option<PipelineLayout>,
    pipelines: Vec<Pipeline>,
    outline_lines: Option<Pipeline>,
    outline_offset: Option<Pipeline>,
    ubo: Option<Buffer>,
    pool: Option<DescriptorPool>,
    vertices: Option<Buffer>,
    indices: Option<Buffer>,
}

impl Parts {
    fn destroy(mut self, ctx: &Context) {
        for p in self
            .pipelines
            .drain(..)
            .chain(self.outline_lines.take())
            .chain(self.outline_offset.take())
        {
            ctx.destroy_pipeline(p);
        }
        if let Some(p) = self.pool.take() {
            ctx.destroy_descriptor_pool(p);
        }
        for b in [self.ubo.take(), self.vertices.take(), self.indices.take()]
            .into_iter()
            .flatten()
        {
            ctx.destroy_buffer(b);
        }
        if let Some(l) = self.layout.take() {
            ctx.destroy_pipeline_layout(l);
        }
    }
}
