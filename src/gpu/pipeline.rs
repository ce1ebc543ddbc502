use super::retire::{Garbage, Shared};
use super::store::{LayoutKey, PipelineId};
use super::{check, Buffer, BufferView, Context, GpuError, Image, Result};
use ash::vk;
use std::sync::Arc;

/// A descriptor set layout plus the pipeline layout built on it (one set,
/// one push-constant range): every filter of a path shares one.
pub struct PipelineLayout {
    shared: Arc<Shared>,
    pub(crate) set_layout: vk::DescriptorSetLayout,
    pub(crate) raw: vk::PipelineLayout,
    pub(crate) push_stages: vk::ShaderStageFlags,
}

pub struct Pipeline {
    shared: Arc<Shared>,
    pub(crate) raw: vk::Pipeline,
    pub(crate) bind_point: vk::PipelineBindPoint,
    pub(crate) layout: vk::PipelineLayout,
}

/// Its sets go with it.
pub struct DescriptorPool {
    shared: Arc<Shared>,
    pub(crate) raw: vk::DescriptorPool,
}

// Released on drop once the GPU is done with them (see `retire`).
impl Drop for PipelineLayout {
    fn drop(&mut self) {
        self.shared
            .retire(Garbage::Layout(self.raw, self.set_layout));
    }
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        self.shared.retire(Garbage::Pipeline(self.raw));
    }
}

impl Drop for DescriptorPool {
    fn drop(&mut self) {
        self.shared.retire(Garbage::DescriptorPool(self.raw));
    }
}

/// One descriptor written into a set.
pub enum Binding<'a> {
    /// Combined image sampler (nearest, clamp) in the given layout.
    Sampled(&'a Image, vk::ImageLayout),
    StorageImage(&'a Image),
    TexelBuffer(&'a BufferView),
    StorageBuffer(&'a Buffer),
    /// Bytes `offset .. offset + range` of a storage buffer (within the
    /// device's maxStorageBufferRange; offset aligned to its minimum).
    StorageBufferRange(&'a Buffer, u64, u64),
    Uniform(&'a Buffer),
}

/// A graphics pipeline: interleaved float vertex attributes (none for a
/// full-screen triangle), one colour attachment and optionally a depth
/// attachment (dynamic rendering); viewport and scissor are dynamic.
pub struct GraphicsPipelineDesc<'a> {
    pub name: &'a str,
    pub vertex_spirv: &'a [u8],
    pub fragment_spirv: &'a [u8],
    /// Bytes per vertex and the float-vector width of each attribute.
    pub stride: u32,
    pub attributes: &'a [u32],
    pub cull: vk::CullModeFlags,
    pub polygon_mode: vk::PolygonMode,
    /// TRIANGLE_LIST, or LINE_LIST for edges given as index pairs.
    pub topology: vk::PrimitiveTopology,
    pub depth: Option<DepthTest>,
    pub dynamic_line_width: bool,
    pub color_format: vk::Format,
    /// Specialization constants of the fragment stage: `constant_id` i = `spec[i]`.
    pub fragment_spec: &'a [u32],
}

impl GraphicsPipelineDesc<'static> {
    /// What sets this pipeline apart in the context's store (all but the name).
    pub fn id(&self) -> PipelineId {
        let depth = self.depth.map_or([u32::MAX; 3], |d| {
            [
                d.format.as_raw() as u32,
                d.compare.as_raw() as u32,
                d.write as u32,
            ]
        });
        let mut words = vec![
            self.stride,
            self.cull.as_raw(),
            self.polygon_mode.as_raw() as u32,
            self.topology.as_raw() as u32,
            self.dynamic_line_width as u32,
            self.color_format.as_raw() as u32,
        ];
        words.extend(depth);
        words.push(self.attributes.len() as u32);
        words.extend(self.attributes);
        words.extend(self.fragment_spec);
        PipelineId::new(&[self.vertex_spirv, self.fragment_spirv], &words)
    }
}

#[derive(Clone, Copy, Debug)]
pub struct DepthTest {
    pub format: vk::Format,
    pub compare: vk::CompareOp,
    pub write: bool,
}

/// Specialization constants 0.. of 32-bit values: the map entries and the
/// data a `vk::SpecializationInfo` points at.
fn spec_parts(spec: &[u32]) -> (Vec<vk::SpecializationMapEntry>, Vec<u8>) {
    let entries = (0..spec.len() as u32)
        .map(|i| vk::SpecializationMapEntry {
            constant_id: i,
            offset: 4 * i,
            size: 4,
        })
        .collect();
    (entries, spec.iter().flat_map(|v| v.to_le_bytes()).collect())
}

impl Context {
    fn shader_module(&self, name: &str, spirv: &[u8]) -> Result<vk::ShaderModule> {
        let words = ash::util::read_spv(&mut std::io::Cursor::new(spirv))
            .map_err(|_| GpuError::MissingShader(format!("{name} (not SPIR-V)")))?;
        let ci = vk::ShaderModuleCreateInfo::default().code(&words);
        // SAFETY: words is SPIR-V produced by build.rs.
        let m = check("vkCreateShaderModule", unsafe {
            self.device.create_shader_module(&ci, None)
        })?;
        self.name(m, name);
        Ok(m)
    }

    fn create_pipeline_layout(
        &self,
        name: &str,
        bindings: &[vk::DescriptorType],
        stages: vk::ShaderStageFlags,
        push_constant_bytes: u32,
    ) -> Result<PipelineLayout> {
        let b: Vec<_> = bindings
            .iter()
            .enumerate()
            .map(|(i, t)| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(i as u32)
                    .descriptor_type(*t)
                    .descriptor_count(1)
                    .stage_flags(stages)
            })
            .collect();
        let ci = vk::DescriptorSetLayoutCreateInfo::default().bindings(&b);
        // SAFETY: valid create info.
        let set_layout = check("vkCreateDescriptorSetLayout", unsafe {
            self.device.create_descriptor_set_layout(&ci, None)
        })?;
        self.name(set_layout, &format!("{name} set layout"));
        let ranges = [vk::PushConstantRange::default()
            .stage_flags(stages)
            .size(push_constant_bytes)];
        let layouts = [set_layout];
        let pci = vk::PipelineLayoutCreateInfo::default()
            .set_layouts(&layouts)
            .push_constant_ranges(&ranges);
        // SAFETY: valid create info.
        let raw = match unsafe { self.device.create_pipeline_layout(&pci, None) } {
            Ok(l) => l,
            Err(e) => {
                // SAFETY: unused.
                unsafe { self.device.destroy_descriptor_set_layout(set_layout, None) };
                return check("vkCreatePipelineLayout", Err(e));
            }
        };
        self.name(raw, name);
        Ok(PipelineLayout {
            shared: self.shared.clone(),
            set_layout,
            raw,
            push_stages: stages,
        })
    }

    /// A compute pipeline; `spec` sets specialization constants 0.. (a
    /// driver folds them, so a branch on one costs nothing).
    pub fn create_compute_pipeline(
        &self,
        name: &str,
        layout: &PipelineLayout,
        spirv: &[u8],
        spec: &[u32],
    ) -> Result<Pipeline> {
        let module = self.shader_module(name, spirv)?;
        let (entries, data) = spec_parts(spec);
        let info = vk::SpecializationInfo::default()
            .map_entries(&entries)
            .data(&data);
        let mut stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(module)
            .name(c"main");
        if !spec.is_empty() {
            stage = stage.specialization_info(&info);
        }
        let ci = [vk::ComputePipelineCreateInfo::default()
            .stage(stage)
            .layout(layout.raw)];
        // SAFETY: module and layout are live.
        let r = unsafe {
            self.device
                .create_compute_pipelines(vk::PipelineCache::null(), &ci, None)
        };
        // SAFETY: the module is not needed once the pipeline exists.
        unsafe { self.device.destroy_shader_module(module, None) };
        let raw = check("vkCreateComputePipelines", r.map_err(|(_, e)| e))?[0];
        self.name(raw, name);
        self.store.count_built(1);
        Ok(Pipeline {
            shared: self.shared.clone(),
            raw,
            bind_point: vk::PipelineBindPoint::COMPUTE,
            layout: layout.raw,
        })
    }

    /// A one-set compute pass: its layout (`bindings`, `push_bytes` of push
    /// constants) and pipeline from the embedded module `module`, both
    /// from the context's store.
    pub fn create_compute_pass(
        &self,
        name: &str,
        bindings: &[vk::DescriptorType],
        push_bytes: u32,
        module: &str,
    ) -> Result<(Arc<PipelineLayout>, Arc<Pipeline>)> {
        let spirv = crate::shaders::spirv(module)
            .ok_or_else(|| super::GpuError::MissingShader(module.into()))?;
        let layout =
            self.shared_layout(name, bindings, vk::ShaderStageFlags::COMPUTE, push_bytes)?;
        let mut p = self.shared_pipelines(
            &layout,
            &[()],
            |_| PipelineId::new(&[spirv], &[]),
            |_| self.create_compute_pipeline(name, &layout, spirv, &[]),
        )?;
        Ok((layout, p.remove(0)))
    }

    /// The context's layout for this description, made on first use: the
    /// chains and passes that bind the same things share it, and so can
    /// share pipelines.
    pub fn shared_layout(
        &self,
        name: &str,
        bindings: &[vk::DescriptorType],
        stages: vk::ShaderStageFlags,
        push_constant_bytes: u32,
    ) -> Result<Arc<PipelineLayout>> {
        let key = LayoutKey {
            bindings: bindings.to_vec(),
            stages,
            push_bytes: push_constant_bytes,
        };
        let mut layouts = self.store.layouts();
        if let Some((_, l)) = layouts.iter().find(|(k, _)| *k == key) {
            return Ok(l.clone());
        }
        let l =
            Arc::new(self.create_pipeline_layout(name, bindings, stages, push_constant_bytes)?);
        layouts.push((key, l.clone()));
        Ok(l)
    }

    /// One pipeline per item: the store's where one was built on `layout`
    /// with the same `id`, the rest built in parallel (`build_pipelines`)
    /// and kept in the store. `layout` should come from
    /// [`Context::shared_layout`]; on any other nothing is shared.
    pub fn shared_pipelines<T: Sync>(
        &self,
        layout: &Arc<PipelineLayout>,
        items: &[T],
        id: impl Fn(&T) -> PipelineId,
        build: impl Fn(&T) -> Result<Pipeline> + Sync,
    ) -> Result<Vec<Arc<Pipeline>>> {
        let stored = self
            .store
            .layouts()
            .iter()
            .any(|(_, l)| Arc::ptr_eq(l, layout));
        let at = Arc::as_ptr(layout) as usize;
        let ids: Vec<_> = items.iter().map(|i| (at, id(i))).collect();
        let mut got: Vec<Option<Arc<Pipeline>>> = if stored {
            let mut shelf = self.store.pipelines();
            ids.iter().map(|k| shelf.get(k)).collect()
        } else {
            vec![None; items.len()]
        };
        let missing: Vec<usize> = (0..items.len()).filter(|i| got[*i].is_none()).collect();
        let built = if missing.is_empty() {
            Vec::new()
        } else {
            self.build_pipelines(&missing, |&i| build(&items[i]))?
        };
        let mut shelf = self.store.pipelines();
        for (i, p) in missing.into_iter().zip(built) {
            got[i] = Some(if stored {
                shelf.insert(ids[i].clone(), p)
            } else {
                Arc::new(p)
            });
        }
        Ok(got.into_iter().map(|p| p.expect("built")).collect())
    }

    /// Pipelines this context has built so far (the store's hits not counted).
    pub fn pipelines_built(&self) -> u64 {
        self.store.built()
    }

    /// A pool sized for exactly one set, and that set with `bindings` written.
    pub fn create_one_set(
        &self,
        name: &str,
        layout: &PipelineLayout,
        bindings: &[Binding<'_>],
    ) -> Result<(DescriptorPool, vk::DescriptorSet)> {
        let mut sizes: Vec<(vk::DescriptorType, u32)> = Vec::new();
        for b in bindings {
            let t = match b {
                Binding::Sampled(..) => vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
                Binding::StorageImage(_) => vk::DescriptorType::STORAGE_IMAGE,
                Binding::TexelBuffer(_) => vk::DescriptorType::UNIFORM_TEXEL_BUFFER,
                Binding::StorageBuffer(_) | Binding::StorageBufferRange(..) => {
                    vk::DescriptorType::STORAGE_BUFFER
                }
                Binding::Uniform(_) => vk::DescriptorType::UNIFORM_BUFFER,
            };
            match sizes.iter_mut().find(|(k, _)| *k == t) {
                Some((_, n)) => *n += 1,
                None => sizes.push((t, 1)),
            }
        }
        let pool = self.create_descriptor_pool(name, 1, &sizes)?;
        let set = self.create_descriptor_set(name, &pool, layout, bindings)?;
        Ok((pool, set))
    }

    /// A full-screen-triangle pipeline (no vertex input, no depth) drawing
    /// into one colour attachment of `format` with dynamic rendering.
    pub fn create_fullscreen_pipeline(
        &self,
        name: &str,
        layout: &PipelineLayout,
        vertex_spirv: &[u8],
        fragment_spirv: &[u8],
        format: vk::Format,
        fragment_spec: &[u32],
    ) -> Result<Pipeline> {
        let desc = GraphicsPipelineDesc {
            name,
            vertex_spirv,
            fragment_spirv,
            stride: 0,
            attributes: &[],
            cull: vk::CullModeFlags::NONE,
            polygon_mode: vk::PolygonMode::FILL,
            topology: vk::PrimitiveTopology::TRIANGLE_LIST,
            depth: None,
            dynamic_line_width: false,
            color_format: format,
            fragment_spec,
        };
        self.create_graphics_pipeline(layout, &desc)
    }

    pub fn create_graphics_pipeline(
        &self,
        layout: &PipelineLayout,
        d: &GraphicsPipelineDesc<'_>,
    ) -> Result<Pipeline> {
        let vs = self.shader_module(&format!("{} vs", d.name), d.vertex_spirv)?;
        let fs = match self.shader_module(&format!("{} fs", d.name), d.fragment_spirv) {
            Ok(m) => m,
            Err(e) => {
                // SAFETY: unused.
                unsafe { self.device.destroy_shader_module(vs, None) };
                return Err(e);
            }
        };
        let mut stages = [
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::VERTEX)
                .module(vs)
                .name(c"main"),
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::FRAGMENT)
                .module(fs)
                .name(c"main"),
        ];
        let (entries, data) = spec_parts(d.fragment_spec);
        let info = vk::SpecializationInfo::default()
            .map_entries(&entries)
            .data(&data);
        if !d.fragment_spec.is_empty() {
            stages[1] = stages[1].specialization_info(&info);
        }
        let bindings = [vk::VertexInputBindingDescription {
            binding: 0,
            stride: d.stride,
            input_rate: vk::VertexInputRate::VERTEX,
        }];
        let mut offset = 0;
        let attributes: Vec<vk::VertexInputAttributeDescription> = d
            .attributes
            .iter()
            .enumerate()
            .map(|(i, n)| {
                let format = match n {
                    1 => vk::Format::R32_SFLOAT,
                    2 => vk::Format::R32G32_SFLOAT,
                    3 => vk::Format::R32G32B32_SFLOAT,
                    _ => vk::Format::R32G32B32A32_SFLOAT,
                };
                let a = vk::VertexInputAttributeDescription {
                    location: i as u32,
                    binding: 0,
                    format,
                    offset,
                };
                offset += 4 * n;
                a
            })
            .collect();
        let bindings: &[_] = if attributes.is_empty() {
            &[]
        } else {
            &bindings
        };
        let vertex_input = vk::PipelineVertexInputStateCreateInfo::default()
            .vertex_binding_descriptions(bindings)
            .vertex_attribute_descriptions(&attributes);
        let assembly = vk::PipelineInputAssemblyStateCreateInfo::default().topology(d.topology);
        let viewport = vk::PipelineViewportStateCreateInfo::default()
            .viewport_count(1)
            .scissor_count(1);
        // Meshes are counter-clockwise outside (glTF); the projection flips
        // y for Vulkan, which keeps counter-clockwise as seen on screen.
        let raster = vk::PipelineRasterizationStateCreateInfo::default()
            .polygon_mode(d.polygon_mode)
            .cull_mode(d.cull)
            .front_face(vk::FrontFace::COUNTER_CLOCKWISE)
            .line_width(1.0);
        let multisample = vk::PipelineMultisampleStateCreateInfo::default()
            .rasterization_samples(vk::SampleCountFlags::TYPE_1);
        let depth = d
            .depth
            .map_or(vk::PipelineDepthStencilStateCreateInfo::default(), |t| {
                vk::PipelineDepthStencilStateCreateInfo::default()
                    .depth_test_enable(true)
                    .depth_write_enable(t.write)
                    .depth_compare_op(t.compare)
            });
        let blend_attachments = [vk::PipelineColorBlendAttachmentState::default()
            .color_write_mask(vk::ColorComponentFlags::RGBA)];
        let blend =
            vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend_attachments);
        let mut dynamic_states = vec![vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
        if d.dynamic_line_width {
            dynamic_states.push(vk::DynamicState::LINE_WIDTH);
        }
        let dynamic = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic_states);
        let formats = [d.color_format];
        let mut rendering = vk::PipelineRenderingCreateInfo::default()
            .color_attachment_formats(&formats)
            .depth_attachment_format(d.depth.map_or(vk::Format::UNDEFINED, |t| t.format));
        let ci = [vk::GraphicsPipelineCreateInfo::default()
            .stages(&stages)
            .vertex_input_state(&vertex_input)
            .input_assembly_state(&assembly)
            .viewport_state(&viewport)
            .rasterization_state(&raster)
            .multisample_state(&multisample)
            .depth_stencil_state(&depth)
            .color_blend_state(&blend)
            .dynamic_state(&dynamic)
            .layout(layout.raw)
            .push_next(&mut rendering)];
        // SAFETY: every referenced state lives until the call returns.
        let r = unsafe {
            self.device
                .create_graphics_pipelines(vk::PipelineCache::null(), &ci, None)
        };
        // SAFETY: modules are no longer needed.
        unsafe {
            self.device.destroy_shader_module(vs, None);
            self.device.destroy_shader_module(fs, None);
        }
        let raw = check("vkCreateGraphicsPipelines", r.map_err(|(_, e)| e))?[0];
        self.name(raw, d.name);
        self.store.count_built(1);
        Ok(Pipeline {
            shared: self.shared.clone(),
            raw,
            bind_point: vk::PipelineBindPoint::GRAPHICS,
            layout: layout.raw,
        })
    }

    /// Builds one pipeline per item on all cores (creation is thread-safe,
    /// and compiling dominates start-up on lavapipe), in item order. On any
    /// failure the ones built are destroyed and the first error returned.
    fn build_pipelines<T: Sync>(
        &self,
        items: &[T],
        build: impl Fn(&T) -> Result<Pipeline> + Sync,
    ) -> Result<Vec<Pipeline>> {
        let threads = std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .min(items.len())
            .max(1);
        let build = &build;
        let mut built: Vec<(usize, Result<Pipeline>)> = std::thread::scope(|sc| {
            let handles: Vec<_> = (0..threads)
                .map(|t| {
                    sc.spawn(move || {
                        (t..items.len())
                            .step_by(threads)
                            .map(|i| (i, build(&items[i])))
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            handles
                .into_iter()
                .flat_map(|h| h.join().expect("pipeline build thread"))
                .collect()
        });
        built.sort_by_key(|(i, _)| *i);
        let (mut ok, mut first_error) = (Vec::with_capacity(items.len()), None);
        for (_, r) in built {
            match r {
                Ok(p) => ok.push(p),
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        // On an error the pipelines built go with `ok`.
        match first_error {
            None => Ok(ok),
            Some(e) => Err(e),
        }
    }

    pub fn create_descriptor_pool(
        &self,
        name: &str,
        max_sets: u32,
        sizes: &[(vk::DescriptorType, u32)],
    ) -> Result<DescriptorPool> {
        let s: Vec<_> = sizes
            .iter()
            .map(|(ty, n)| vk::DescriptorPoolSize {
                ty: *ty,
                descriptor_count: *n,
            })
            .collect();
        let ci = vk::DescriptorPoolCreateInfo::default()
            .max_sets(max_sets)
            .pool_sizes(&s);
        // SAFETY: valid create info.
        let raw = check("vkCreateDescriptorPool", unsafe {
            self.device.create_descriptor_pool(&ci, None)
        })?;
        self.name(raw, name);
        Ok(DescriptorPool {
            shared: self.shared.clone(),
            raw,
        })
    }

    /// Allocates one set of `layout` from `pool` and writes `bindings` into
    /// binding 0, 1, ... in order.
    pub fn create_descriptor_set(
        &self,
        name: &str,
        pool: &DescriptorPool,
        layout: &PipelineLayout,
        bindings: &[Binding<'_>],
    ) -> Result<vk::DescriptorSet> {
        let layouts = [layout.set_layout];
        let ai = vk::DescriptorSetAllocateInfo::default()
            .descriptor_pool(pool.raw)
            .set_layouts(&layouts);
        // SAFETY: pool and layout are live.
        let set = check("vkAllocateDescriptorSets", unsafe {
            self.device.allocate_descriptor_sets(&ai)
        })?[0];
        self.name(set, name);
        // Build the info arrays first so the writes can point into them.
        let images: Vec<[vk::DescriptorImageInfo; 1]> = bindings
            .iter()
            .map(|b| match b {
                Binding::Sampled(img, layout) => [vk::DescriptorImageInfo::default()
                    .sampler(self.nearest_sampler)
                    .image_view(img.view)
                    .image_layout(*layout)],
                Binding::StorageImage(img) => [vk::DescriptorImageInfo::default()
                    .image_view(img.view)
                    .image_layout(vk::ImageLayout::GENERAL)],
                _ => [vk::DescriptorImageInfo::default()],
            })
            .collect();
        let buffers: Vec<[vk::DescriptorBufferInfo; 1]> = bindings
            .iter()
            .map(|b| match b {
                Binding::StorageBuffer(buf) | Binding::Uniform(buf) => {
                    [vk::DescriptorBufferInfo::default()
                        .buffer(buf.raw)
                        .offset(0)
                        .range(vk::WHOLE_SIZE)]
                }
                Binding::StorageBufferRange(buf, offset, range) => {
                    [vk::DescriptorBufferInfo::default()
                        .buffer(buf.raw)
                        .offset(*offset)
                        .range(*range)]
                }
                _ => [vk::DescriptorBufferInfo::default()],
            })
            .collect();
        let views: Vec<[vk::BufferView; 1]> = bindings
            .iter()
            .map(|b| match b {
                Binding::TexelBuffer(v) => [v.raw],
                _ => [vk::BufferView::null()],
            })
            .collect();
        let writes: Vec<vk::WriteDescriptorSet> = bindings
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let w = vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(i as u32);
                match b {
                    Binding::Sampled(..) => w
                        .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                        .image_info(&images[i]),
                    Binding::StorageImage(_) => w
                        .descriptor_type(vk::DescriptorType::STORAGE_IMAGE)
                        .image_info(&images[i]),
                    Binding::TexelBuffer(_) => w
                        .descriptor_type(vk::DescriptorType::UNIFORM_TEXEL_BUFFER)
                        .texel_buffer_view(&views[i]),
                    Binding::StorageBuffer(_) | Binding::StorageBufferRange(..) => w
                        .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                        .buffer_info(&buffers[i]),
                    Binding::Uniform(_) => w
                        .descriptor_type(vk::DescriptorType::UNIFORM_BUFFER)
                        .buffer_info(&buffers[i]),
                }
            })
            .collect();
        // SAFETY: all infos live until the call returns; the set is not in use.
        unsafe { self.device.update_descriptor_sets(&writes, &[]) };
        Ok(set)
    }
}
