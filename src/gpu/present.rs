//! Window presentation: surface, swapchain and frames in flight.
//!
//! The frame's picture (an RGBA8 image on the GPU) is blitted (scaled to
//! fit, letterboxed, any format conversion done by the blit) onto the
//! swapchain image at the end of the frame's own command buffer: acquire
//! ([`Context::acquire`]), record ([`Context::record_blit`]), submit the
//! frame waiting on [`Presenter::acquired`] and signalling
//! [`Presenter::rendered`], then [`Context::queue_present`]. One acquire
//! semaphore per frame slot; one "rendered" semaphore per swapchain image,
//! since the presentation engine holds it until that image comes back.
use super::retire::Shared;
use super::{check, Access, Context, FrameRecorder, GpuError, Image, Result};
use ash::vk;
use raw_window_handle::{RawDisplayHandle, RawWindowHandle};
use std::sync::Arc;

/// How long to wait for a swapchain image before calling the display lost.
const ACQUIRE_TIMEOUT_NS: u64 = 2_000_000_000;

/// `--present-mode`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PresentMode {
    /// Vertical sync, never tears (always available).
    Fifo,
    /// Newest frame at vertical sync, no waiting; FIFO where not offered.
    Mailbox,
    /// No sync, may tear; FIFO where not offered.
    Immediate,
}

impl PresentMode {
    fn raw(self) -> vk::PresentModeKHR {
        match self {
            PresentMode::Fifo => vk::PresentModeKHR::FIFO,
            PresentMode::Mailbox => vk::PresentModeKHR::MAILBOX,
            PresentMode::Immediate => vk::PresentModeKHR::IMMEDIATE,
        }
    }
}

/// What happened to a frame on its way to the window.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PresentOutcome {
    Presented,
    /// The window has no area (minimized); nothing was drawn.
    Minimized,
    /// The swapchain was out of date; it has been rebuilt and the frame dropped.
    Rebuilt,
}

/// What [`Context::acquire`] got.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Acquired {
    /// The swapchain image to blit into and present.
    Image(u32),
    /// Nothing to draw into this frame.
    Skipped(PresentOutcome),
}

struct Chain {
    raw: vk::SwapchainKHR,
    images: Vec<vk::Image>,
    /// Signalled by the frame's commands, waited on by the present.
    rendered: Vec<vk::Semaphore>,
    extent: vk::Extent2D,
}

/// Destroyed on drop, once the queue is idle; the window must outlive it.
pub struct Presenter {
    shared: Arc<Shared>,
    surface_fn: ash::khr::surface::Instance,
    swapchain_fn: ash::khr::swapchain::Device,
    surface: vk::SurfaceKHR,
    chain: Option<Chain>,
    /// One per frame slot: signalled by the acquire, waited by the frame.
    acquired: Vec<vk::Semaphore>,
    in_flight: usize,
    /// The window's size as last reported; 0 when minimized.
    window_size: (u32, u32),
    wanted_mode: PresentMode,
    mode: vk::PresentModeKHR,
    stale: bool,
    rebuilds: u32,
}

fn wait_queue(shared: &Shared) {
    // Frames and presentation may still use the images; the queue going
    // idle covers both (swapchain maintenance fences are not on lavapipe
    // 22). A failure (device lost) leaves nothing better to do than go on.
    // SAFETY: valid queue, used from this thread.
    unsafe {
        let _ = shared.device.queue_wait_idle(shared.queue);
    }
}

fn destroy_chain(shared: &Shared, swapchain_fn: &ash::khr::swapchain::Device, c: Chain) {
    // SAFETY: no frame uses the chain (the caller waited).
    unsafe {
        for s in c.rendered {
            shared.device.destroy_semaphore(s, None);
        }
        swapchain_fn.destroy_swapchain(c.raw, None);
    }
}

impl Drop for Presenter {
    fn drop(&mut self) {
        if self.shared.hung() {
            // The device still renders into the chain: left to the exit.
            return;
        }
        if self.shared.closed() {
            eprintln!("npr-ar: a window presenter outlived its context (leaked)");
            return;
        }
        wait_queue(&self.shared);
        if let Some(c) = self.chain.take() {
            destroy_chain(&self.shared, &self.swapchain_fn, c);
        }
        for s in self.acquired.drain(..) {
            // SAFETY: no submission waits on it any more (queue idle).
            unsafe { self.shared.device.destroy_semaphore(s, None) };
        }
        // SAFETY: the swapchain using it is gone.
        unsafe { self.surface_fn.destroy_surface(self.surface, None) };
    }
}

/// Where a `src` picture lands inside a `dst` area, aspect kept.
pub fn fit_rect(src: (u32, u32), dst: (u32, u32)) -> (i32, i32, i32, i32) {
    let (sw, sh) = (src.0.max(1) as f64, src.1.max(1) as f64);
    let (dw, dh) = (dst.0 as f64, dst.1 as f64);
    let scale = (dw / sw).min(dh / sh);
    let (w, h) = ((sw * scale).round(), (sh * scale).round());
    let (x, y) = (((dw - w) / 2.0).floor(), ((dh - h) / 2.0).floor());
    (x as i32, y as i32, (x + w) as i32, (y + h) as i32)
}

impl Context {
    /// A presenter for a window; the context must have been created with
    /// `presentation` set for the same display.
    pub fn create_presenter(
        &self,
        display: RawDisplayHandle,
        window: RawWindowHandle,
        size: (u32, u32),
        mode: PresentMode,
        in_flight: usize,
    ) -> Result<Presenter> {
        let surface_fn = ash::khr::surface::Instance::new(&self.entry, &self.instance);
        // SAFETY: the handles come from a live winit window that outlives the
        // presenter (the caller destroys the presenter first).
        let surface = check("vkCreateSurfaceKHR", unsafe {
            ash_window::create_surface(&self.entry, &self.instance, display, window, None)
        })?;
        // SAFETY: valid physical device and surface.
        let supported = unsafe {
            surface_fn.get_physical_device_surface_support(
                self.physical,
                self.queue_family,
                surface,
            )
        };
        if !matches!(supported, Ok(true)) {
            // SAFETY: not used by anything yet.
            unsafe { surface_fn.destroy_surface(surface, None) };
            return Err(GpuError::Unsupported(format!(
                "{} cannot present to this window",
                self.info().name
            )));
        }
        let swapchain_fn = ash::khr::swapchain::Device::new(&self.instance, &self.device);
        let mut p = Presenter {
            shared: self.shared.clone(),
            surface_fn,
            swapchain_fn,
            surface,
            chain: None,
            acquired: Vec::new(),
            in_flight,
            window_size: size,
            wanted_mode: mode,
            mode: vk::PresentModeKHR::FIFO,
            stale: true,
            rebuilds: 0,
        };
        for i in 0..in_flight {
            // SAFETY: valid device.
            match unsafe {
                self.device
                    .create_semaphore(&vk::SemaphoreCreateInfo::default(), None)
            } {
                Ok(sem) => {
                    self.name(sem, &format!("present slot {i} acquired"));
                    p.acquired.push(sem);
                }
                Err(e) => return check("vkCreateSemaphore", Err(e)),
            }
        }
        Ok(p)
    }

    fn wait_queue(&self) {
        wait_queue(&self.shared);
    }

    fn destroy_chain(&self, p: &Presenter, c: Chain) {
        destroy_chain(&self.shared, &p.swapchain_fn, c);
    }

    /// (Re)creates the swapchain for the current window size; `false` when
    /// the window has no area.
    fn rebuild(&self, p: &mut Presenter) -> Result<bool> {
        self.wait_queue();
        // SAFETY: valid physical device and surface.
        let caps = check("vkGetPhysicalDeviceSurfaceCapabilitiesKHR", unsafe {
            p.surface_fn
                .get_physical_device_surface_capabilities(self.physical, p.surface)
        })?;
        let extent = if caps.current_extent.width != u32::MAX {
            caps.current_extent
        } else {
            vk::Extent2D {
                width: p
                    .window_size
                    .0
                    .clamp(caps.min_image_extent.width, caps.max_image_extent.width),
                height: p
                    .window_size
                    .1
                    .clamp(caps.min_image_extent.height, caps.max_image_extent.height),
            }
        };
        if extent.width == 0 || extent.height == 0 || p.window_size.0 == 0 || p.window_size.1 == 0 {
            // Minimized: keep the old chain (if any) until the window returns.
            return Ok(false);
        }
        // SAFETY: as above.
        let formats = check("vkGetPhysicalDeviceSurfaceFormatsKHR", unsafe {
            p.surface_fn
                .get_physical_device_surface_formats(self.physical, p.surface)
        })?;
        // UNORM: our pixels are already display-encoded 8-bit values, as in
        // the thesis; an sRGB target would encode them a second time.
        let preferred = [vk::Format::B8G8R8A8_UNORM, vk::Format::R8G8B8A8_UNORM];
        let format = preferred
            .iter()
            .find_map(|f| formats.iter().find(|s| s.format == *f))
            .or(formats.first())
            .copied()
            .ok_or_else(|| GpuError::Unsupported("the surface lists no formats".into()))?;
        if !self.format_supports(format.format, vk::FormatFeatureFlags::BLIT_DST) {
            return Err(GpuError::Unsupported(format!(
                "the surface format {:?} cannot be a blit target",
                format.format
            )));
        }
        // SAFETY: as above.
        let modes = check("vkGetPhysicalDeviceSurfacePresentModesKHR", unsafe {
            p.surface_fn
                .get_physical_device_surface_present_modes(self.physical, p.surface)
        })?;
        let wanted = p.wanted_mode.raw();
        let mode = if modes.contains(&wanted) {
            wanted
        } else {
            if p.mode != vk::PresentModeKHR::FIFO || p.chain.is_none() {
                eprintln!("npr-ar: present mode {wanted:?} not offered; using FIFO");
            }
            vk::PresentModeKHR::FIFO
        };
        let mut count = caps.min_image_count.max(p.in_flight as u32 + 1);
        if caps.max_image_count > 0 {
            count = count.min(caps.max_image_count);
        }
        let old = p.chain.as_ref().map_or(vk::SwapchainKHR::null(), |c| c.raw);
        let ci = vk::SwapchainCreateInfoKHR::default()
            .surface(p.surface)
            .min_image_count(count)
            .image_format(format.format)
            .image_color_space(format.color_space)
            .image_extent(extent)
            .image_array_layers(1)
            .image_usage(vk::ImageUsageFlags::TRANSFER_DST)
            .image_sharing_mode(vk::SharingMode::EXCLUSIVE)
            .pre_transform(caps.current_transform)
            .composite_alpha(vk::CompositeAlphaFlagsKHR::OPAQUE)
            .present_mode(mode)
            .clipped(true)
            .old_swapchain(old);
        // SAFETY: valid surface; the old chain is retired by this call.
        let raw = check("vkCreateSwapchainKHR", unsafe {
            p.swapchain_fn.create_swapchain(&ci, None)
        })?;
        if let Some(c) = p.chain.take() {
            self.destroy_chain(p, c);
        }
        self.name(raw, "swapchain");
        // SAFETY: just created.
        let images = match unsafe { p.swapchain_fn.get_swapchain_images(raw) } {
            Ok(i) => i,
            Err(e) => {
                unsafe { p.swapchain_fn.destroy_swapchain(raw, None) };
                return check("vkGetSwapchainImagesKHR", Err(e));
            }
        };
        let mut rendered = Vec::with_capacity(images.len());
        for (i, img) in images.iter().enumerate() {
            self.name(*img, &format!("swapchain image {i}"));
            // SAFETY: valid device.
            match unsafe {
                self.device
                    .create_semaphore(&vk::SemaphoreCreateInfo::default(), None)
            } {
                Ok(s) => {
                    self.name(s, &format!("swapchain image {i} rendered"));
                    rendered.push(s)
                }
                Err(e) => {
                    let c = Chain {
                        raw,
                        images,
                        rendered,
                        extent,
                    };
                    self.destroy_chain(p, c);
                    return check("vkCreateSemaphore", Err(e));
                }
            }
        }
        p.chain = Some(Chain {
            raw,
            images,
            rendered,
            extent,
        });
        p.mode = mode;
        p.stale = false;
        p.rebuilds += 1;
        Ok(true)
    }

    /// A swapchain image for the frame in `slot`, rebuilding the swapchain
    /// first where the window changed.
    pub fn acquire(&self, p: &mut Presenter, slot: usize) -> Result<Acquired> {
        if p.window_size.0 == 0 || p.window_size.1 == 0 {
            return Ok(Acquired::Skipped(PresentOutcome::Minimized));
        }
        if (p.stale || p.chain.is_none()) && !self.rebuild(p)? {
            return Ok(Acquired::Skipped(PresentOutcome::Minimized));
        }
        let chain = p.chain.as_ref().expect("built");
        // SAFETY: the slot's acquire semaphore is unsignalled: its last
        // signal was waited on by the slot's previous frame, which the
        // caller's fence wait has seen finish.
        let acquired = unsafe {
            p.swapchain_fn.acquire_next_image(
                chain.raw,
                ACQUIRE_TIMEOUT_NS,
                p.acquired[slot],
                vk::Fence::null(),
            )
        };
        match acquired {
            // Suboptimal still presents; the chain is rebuilt after.
            Ok((index, suboptimal)) => {
                p.stale |= suboptimal;
                Ok(Acquired::Image(index))
            }
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => {
                p.stale = true;
                Ok(Acquired::Skipped(if self.rebuild(p)? {
                    PresentOutcome::Rebuilt
                } else {
                    PresentOutcome::Minimized
                }))
            }
            Err(vk::Result::TIMEOUT) | Err(vk::Result::NOT_READY) => Err(GpuError::Unsupported(
                "the display gave no image to draw into for 2 s (display lost?)".into(),
            )),
            Err(e) => check("vkAcquireNextImageKHR", Err(e)),
        }
    }

    /// Presents swapchain image `index`, rendered by a frame that signals
    /// [`Presenter::rendered`].
    pub fn queue_present(&self, p: &mut Presenter, index: u32) -> Result<PresentOutcome> {
        let chain = p.chain.as_ref().expect("acquired from it");
        let swapchains = [chain.raw];
        let indices = [index];
        let wait = [chain.rendered[index as usize]];
        let info = vk::PresentInfoKHR::default()
            .wait_semaphores(&wait)
            .swapchains(&swapchains)
            .image_indices(&indices);
        if self.info().is_cpu {
            // lavapipe's present returns once the frame is rendered, waiting
            // without a timeout (a hung filter would freeze the window for
            // good): wait for it here first, within the context's.
            self.wait_submitted()?;
        }
        // SAFETY: the image was acquired and its frame submitted.
        let presented = unsafe { p.swapchain_fn.queue_present(self.queue, &info) };
        match presented {
            Ok(false) => Ok(PresentOutcome::Presented),
            Ok(true) | Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => {
                // Rebuilt before the next frame.
                p.stale = true;
                Ok(PresentOutcome::Presented)
            }
            Err(e) => Err(GpuError::Vulkan {
                call: "vkQueuePresentKHR",
                result: e,
            }),
        }
    }

    /// Records the letterboxed blit of `picture` onto swapchain image `index`.
    pub fn record_blit(
        &self,
        p: &Presenter,
        fr: &mut FrameRecorder<'_, '_>,
        picture: &Image,
        index: u32,
    ) {
        let chain = p.chain.as_ref().expect("acquired from it");
        let target = chain.images[index as usize];
        let range = super::resources::COLOR_RANGE;
        let d = &self.device;
        fr.image(picture, Access::TransferRead);
        let rec = fr.rec();
        {
            let to_dst = vk::ImageMemoryBarrier2::default()
                .src_stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)
                .src_access_mask(vk::AccessFlags2::NONE)
                .dst_stage_mask(vk::PipelineStageFlags2::CLEAR | vk::PipelineStageFlags2::BLIT)
                .dst_access_mask(vk::AccessFlags2::TRANSFER_WRITE)
                .old_layout(vk::ImageLayout::UNDEFINED)
                .new_layout(vk::ImageLayout::TRANSFER_DST_OPTIMAL)
                .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .image(target)
                .subresource_range(range);
            let after_clear = vk::MemoryBarrier2::default()
                .src_stage_mask(vk::PipelineStageFlags2::CLEAR)
                .src_access_mask(vk::AccessFlags2::TRANSFER_WRITE)
                .dst_stage_mask(vk::PipelineStageFlags2::BLIT)
                .dst_access_mask(vk::AccessFlags2::TRANSFER_WRITE);
            let to_present = vk::ImageMemoryBarrier2::default()
                .src_stage_mask(vk::PipelineStageFlags2::BLIT)
                .src_access_mask(vk::AccessFlags2::TRANSFER_WRITE)
                // Presentation is ordered by the semaphore; no access to make visible.
                .dst_stage_mask(vk::PipelineStageFlags2::NONE)
                .dst_access_mask(vk::AccessFlags2::NONE)
                .old_layout(vk::ImageLayout::TRANSFER_DST_OPTIMAL)
                .new_layout(vk::ImageLayout::PRESENT_SRC_KHR)
                .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .image(target)
                .subresource_range(range);
            let (x0, y0, x1, y1) = fit_rect(
                (picture.width, picture.height),
                (chain.extent.width, chain.extent.height),
            );
            let layers = vk::ImageSubresourceLayers {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                mip_level: 0,
                base_array_layer: 0,
                layer_count: 1,
            };
            let blit = [vk::ImageBlit::default()
                .src_subresource(layers)
                .src_offsets([
                    vk::Offset3D { x: 0, y: 0, z: 0 },
                    vk::Offset3D {
                        x: picture.width as i32,
                        y: picture.height as i32,
                        z: 1,
                    },
                ])
                .dst_subresource(layers)
                .dst_offsets([
                    vk::Offset3D { x: x0, y: y0, z: 0 },
                    vk::Offset3D { x: x1, y: y1, z: 1 },
                ])];
            let black = vk::ClearColorValue {
                float32: [0.0, 0.0, 0.0, 1.0],
            };
            let cb = rec.cb;
            // SAFETY: recording; layouts as set by the barriers here.
            unsafe {
                d.cmd_pipeline_barrier2(
                    cb,
                    &vk::DependencyInfo::default().image_memory_barriers(&[to_dst]),
                );
                d.cmd_clear_color_image(
                    cb,
                    target,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    &black,
                    &[range],
                );
                d.cmd_pipeline_barrier2(
                    cb,
                    &vk::DependencyInfo::default().memory_barriers(&[after_clear]),
                );
                d.cmd_blit_image(
                    cb,
                    picture.raw,
                    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                    target,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    &blit,
                    vk::Filter::LINEAR,
                );
                d.cmd_pipeline_barrier2(
                    cb,
                    &vk::DependencyInfo::default().image_memory_barriers(&[to_present]),
                );
            }
        }
    }
}

impl Presenter {
    /// The semaphore the frame in `slot` waits on (its image was acquired).
    pub fn acquired(&self, slot: usize) -> vk::Semaphore {
        self.acquired[slot]
    }

    /// The semaphore the frame signals for swapchain image `index`.
    pub fn rendered(&self, index: u32) -> vk::Semaphore {
        self.chain.as_ref().expect("acquired from it").rendered[index as usize]
    }

    /// The window changed size (0 x 0 when minimized).
    pub fn resize(&mut self, width: u32, height: u32) {
        if (width, height) != self.window_size {
            self.window_size = (width, height);
            self.stale = true;
        }
    }

    /// The present mode in use, once a swapchain exists.
    pub fn present_mode(&self) -> vk::PresentModeKHR {
        self.mode
    }

    pub fn extent(&self) -> Option<(u32, u32)> {
        self.chain
            .as_ref()
            .map(|c| (c.extent.width, c.extent.height))
    }

    /// How many times the swapchain was (re)built.
    pub fn rebuilds(&self) -> u32 {
        self.rebuilds
    }
}

#[cfg(test)]
mod tests {
    use super::fit_rect;

    #[test]
    fn fit_keeps_aspect_and_centres() {
        assert_eq!(fit_rect((640, 480), (640, 480)), (0, 0, 640, 480));
        assert_eq!(fit_rect((640, 480), (1280, 480)), (320, 0, 960, 480));
        assert_eq!(fit_rect((640, 480), (640, 960)), (0, 240, 640, 720));
        let (x0, y0, x1, y1) = fit_rect((640, 480), (1, 1));
        assert!(x1 - x0 >= 1 && y1 - y0 >= 0);
    }
}
