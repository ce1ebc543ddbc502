use super::retire::{Garbage, Shared};
use super::{check, Context, GpuError, Result};
use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;
use std::sync::Arc;

/// A buffer and its memory; released on drop once the GPU is done with it.
pub struct Buffer {
    shared: Arc<Shared>,
    pub(crate) raw: vk::Buffer,
    /// Unique for the process: the frame recorder's key (handles get reused).
    pub(crate) id: u64,
    allocation: Allocation,
    size: u64,
}

impl Buffer {
    pub fn size(&self) -> u64 {
        self.size
    }
    /// The mapped bytes of a host-visible buffer (gpu-allocator only hands out
    /// host-coherent memory for host locations, so no flush is needed).
    pub fn mapped(&self) -> Option<&[u8]> {
        self.allocation
            .mapped_slice()
            .map(|s| &s[..self.size as usize])
    }
    pub fn mapped_mut(&mut self) -> Option<&mut [u8]> {
        let size = self.size as usize;
        self.allocation.mapped_slice_mut().map(|s| &mut s[..size])
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        let allocation = std::mem::take(&mut self.allocation);
        self.shared.retire(Garbage::Buffer(self.raw, allocation));
    }
}

/// A typed view of a buffer, for uniform texel buffers.
pub struct BufferView {
    shared: Arc<Shared>,
    pub(crate) raw: vk::BufferView,
}

impl Drop for BufferView {
    fn drop(&mut self) {
        self.shared.retire(Garbage::BufferView(self.raw));
    }
}

/// A 2D colour image with one view; released on drop once the GPU is done
/// with it.
pub struct Image {
    shared: Arc<Shared>,
    pub(crate) raw: vk::Image,
    pub(crate) id: u64,
    pub(crate) view: vk::ImageView,
    allocation: Allocation,
    pub width: u32,
    pub height: u32,
    pub format: vk::Format,
    pub(crate) aspect: vk::ImageAspectFlags,
}

impl Drop for Image {
    fn drop(&mut self) {
        let allocation = std::mem::take(&mut self.allocation);
        self.shared
            .retire(Garbage::Image(self.raw, self.view, allocation));
    }
}

impl Image {
    /// Unique for the process (raw handles are reused after a destroy).
    pub fn id(&self) -> u64 {
        self.id
    }
    pub(crate) fn range(&self) -> vk::ImageSubresourceRange {
        vk::ImageSubresourceRange {
            aspect_mask: self.aspect,
            ..COLOR_RANGE
        }
    }
}

fn next_id() -> u64 {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
    NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

fn aspect_of(format: vk::Format) -> vk::ImageAspectFlags {
    match format {
        vk::Format::D16_UNORM | vk::Format::D32_SFLOAT | vk::Format::X8_D24_UNORM_PACK32 => {
            vk::ImageAspectFlags::DEPTH
        }
        vk::Format::D24_UNORM_S8_UINT
        | vk::Format::D32_SFLOAT_S8_UINT
        | vk::Format::D16_UNORM_S8_UINT => vk::ImageAspectFlags::DEPTH,
        _ => vk::ImageAspectFlags::COLOR,
    }
}

pub(crate) const COLOR_RANGE: vk::ImageSubresourceRange = vk::ImageSubresourceRange {
    aspect_mask: vk::ImageAspectFlags::COLOR,
    base_mip_level: 0,
    level_count: 1,
    base_array_layer: 0,
    layer_count: 1,
};

impl Context {
    fn allocate(
        &self,
        name: &str,
        requirements: vk::MemoryRequirements,
        location: MemoryLocation,
        linear: bool,
    ) -> Result<Allocation> {
        let mut guard = self
            .shared
            .allocator
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        let allocator = guard.as_mut().expect("allocator used after teardown");
        allocator
            .allocate(&AllocationCreateDesc {
                name,
                requirements,
                location,
                linear,
                allocation_scheme: AllocationScheme::GpuAllocatorManaged,
            })
            .map_err(|source| GpuError::Allocation {
                name: name.into(),
                source,
            })
    }

    fn free(&self, allocation: Allocation) {
        self.shared.free(allocation);
    }

    pub fn create_buffer(
        &self,
        name: &str,
        size: u64,
        usage: vk::BufferUsageFlags,
        location: MemoryLocation,
    ) -> Result<Buffer> {
        let ci = vk::BufferCreateInfo::default()
            .size(size.max(4))
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: valid create info; on a later error the buffer is destroyed.
        let raw = check("vkCreateBuffer", unsafe {
            self.device.create_buffer(&ci, None)
        })?;
        // SAFETY: raw is a live buffer of this device.
        let requirements = unsafe { self.device.get_buffer_memory_requirements(raw) };
        let allocation = match self.allocate(name, requirements, location, true) {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: not bound or used yet.
                unsafe { self.device.destroy_buffer(raw, None) };
                return Err(e);
            }
        };
        // SAFETY: the allocation satisfies the requirements and is not bound elsewhere.
        let bound = unsafe {
            self.device
                .bind_buffer_memory(raw, allocation.memory(), allocation.offset())
        };
        if let Err(e) = check("vkBindBufferMemory", bound) {
            self.free(allocation);
            // SAFETY: never used.
            unsafe { self.device.destroy_buffer(raw, None) };
            return Err(e);
        }
        self.name(raw, name);
        Ok(Buffer {
            shared: self.shared.clone(),
            raw,
            id: next_id(),
            allocation,
            size,
        })
    }

    /// A device-local buffer filled with `data` through a staging copy.
    pub fn create_buffer_with_data(
        &self,
        name: &str,
        data: &[u8],
        usage: vk::BufferUsageFlags,
    ) -> Result<Buffer> {
        let mut staging = self.create_buffer(
            &format!("{name} staging"),
            data.len() as u64,
            vk::BufferUsageFlags::TRANSFER_SRC,
            MemoryLocation::CpuToGpu,
        )?;
        staging.mapped_mut().expect("host-visible")[..data.len()].copy_from_slice(data);
        let buffer = self.create_buffer(
            name,
            data.len() as u64,
            usage | vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuOnly,
        )?;
        let copied = self.one_shot(&format!("upload {name}"), |rec| {
            rec.copy_buffer(&staging, &buffer, data.len() as u64);
            // The one-shot waits on its fence; later users still need the
            // copy made visible to their stages.
            rec.barrier(&[super::Barrier::Memory {
                from: &[super::Access::TransferWrite],
                to: &[super::Access::VertexInput, super::Access::AnyShaderRead],
            }]);
            Ok(())
        });
        copied.map(|()| buffer)
    }

    pub fn create_texel_view(
        &self,
        name: &str,
        buffer: &Buffer,
        format: vk::Format,
    ) -> Result<BufferView> {
        let ci = vk::BufferViewCreateInfo::default()
            .buffer(buffer.raw)
            .format(format)
            .offset(0)
            .range(vk::WHOLE_SIZE);
        // SAFETY: the buffer was created with a texel-buffer usage by the caller.
        let raw = check("vkCreateBufferView", unsafe {
            self.device.create_buffer_view(&ci, None)
        })?;
        self.name(raw, name);
        Ok(BufferView {
            shared: self.shared.clone(),
            raw,
        })
    }

    pub fn create_image(
        &self,
        name: &str,
        width: u32,
        height: u32,
        format: vk::Format,
        usage: vk::ImageUsageFlags,
    ) -> Result<Image> {
        let max = self.info().max_image_dimension_2d;
        if width == 0 || height == 0 || width > max || height > max {
            return Err(GpuError::Unsupported(format!(
                "image size {width}x{height} is outside this device's 1..{max}"
            )));
        }
        let ci = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(format)
            .extent(vk::Extent3D {
                width,
                height,
                depth: 1,
            })
            .mip_levels(1)
            .array_layers(1)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: valid create info.
        let raw = check("vkCreateImage", unsafe {
            self.device.create_image(&ci, None)
        })?;
        // SAFETY: live image.
        let requirements = unsafe { self.device.get_image_memory_requirements(raw) };
        let allocation = match self.allocate(name, requirements, MemoryLocation::GpuOnly, false) {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: never used.
                unsafe { self.device.destroy_image(raw, None) };
                return Err(e);
            }
        };
        // SAFETY: fresh allocation satisfying the requirements.
        let bound = unsafe {
            self.device
                .bind_image_memory(raw, allocation.memory(), allocation.offset())
        };
        // A transfer-only image has no view (a view needs a shader or attachment usage).
        let viewable = usage.intersects(
            vk::ImageUsageFlags::SAMPLED
                | vk::ImageUsageFlags::STORAGE
                | vk::ImageUsageFlags::COLOR_ATTACHMENT
                | vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
        );
        let aspect = aspect_of(format);
        let view = check("vkBindImageMemory", bound).and_then(|_| {
            if !viewable {
                return Ok(vk::ImageView::null());
            }
            let vci = vk::ImageViewCreateInfo::default()
                .image(raw)
                .view_type(vk::ImageViewType::TYPE_2D)
                .format(format)
                .subresource_range(vk::ImageSubresourceRange {
                    aspect_mask: aspect,
                    ..COLOR_RANGE
                });
            // SAFETY: image is bound.
            check("vkCreateImageView", unsafe {
                self.device.create_image_view(&vci, None)
            })
        });
        let view = match view {
            Ok(v) => v,
            Err(e) => {
                self.free(allocation);
                // SAFETY: never used.
                unsafe { self.device.destroy_image(raw, None) };
                return Err(e);
            }
        };
        self.name(raw, name);
        if viewable {
            self.name(view, &format!("{name} view"));
        }
        Ok(Image {
            shared: self.shared.clone(),
            raw,
            id: next_id(),
            view,
            allocation,
            width,
            height,
            format,
            aspect,
        })
    }

    /// Whether `format` supports every feature in `features` with optimal tiling.
    pub fn format_supports(&self, format: vk::Format, features: vk::FormatFeatureFlags) -> bool {
        // SAFETY: plain query.
        let p = unsafe {
            self.instance
                .get_physical_device_format_properties(self.physical, format)
        };
        p.optimal_tiling_features.contains(features)
    }
}
