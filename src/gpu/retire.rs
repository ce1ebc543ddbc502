//! Release on drop, keyed by the frame fence.
//!
//! Every GPU object holds the context's [`Shared`] and hands its handles
//! back when dropped. They are destroyed once every submission made before
//! the drop has finished, which the submissions' fences tell: so dropping
//! can neither free what a frame in flight still reads nor stall on it, and
//! no owner has to know when the GPU is done.

use ash::vk;
use gpu_allocator::vulkan::{Allocation, Allocator};
use std::collections::{BTreeMap, VecDeque};
use std::sync::Mutex;

/// What a dropped object leaves to destroy.
pub(crate) enum Garbage {
    Buffer(vk::Buffer, Allocation),
    BufferView(vk::BufferView),
    Image(vk::Image, vk::ImageView, Allocation),
    Pipeline(vk::Pipeline),
    Layout(vk::PipelineLayout, vk::DescriptorSetLayout),
    DescriptorPool(vk::DescriptorPool),
    QueryPool(vk::QueryPool),
    Stream(vk::CommandBuffer, vk::Fence),
}

/// The part of the context every object shares.
pub(crate) struct Shared {
    pub(crate) device: ash::Device,
    pub(crate) queue: vk::Queue,
    pub(crate) command_pool: vk::CommandPool,
    pub(crate) allocator: Mutex<Option<Allocator>>,
    state: Mutex<State>,
}

#[derive(Default)]
struct State {
    closed: bool,
    /// A submission outlived the context's timeout: nothing is destroyed
    /// from then on (the device may still use it).
    hung: bool,
    /// Serial of the last submission.
    submitted: u64,
    /// Submissions not yet seen finished, by serial.
    pending: BTreeMap<u64, vk::Fence>,
    /// Dropped objects with the last serial that may still use them.
    queue: VecDeque<(u64, Garbage)>,
}

impl Shared {
    pub(crate) fn new(
        device: ash::Device,
        queue: vk::Queue,
        command_pool: vk::CommandPool,
        allocator: Allocator,
    ) -> Shared {
        Shared {
            device,
            queue,
            command_pool,
            allocator: Mutex::new(Some(allocator)),
            state: Mutex::new(State::default()),
        }
    }

    fn state(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A submission signalling `fence` was made; returns its serial.
    pub(crate) fn submitted(&self, fence: vk::Fence) -> u64 {
        let mut s = self.state();
        s.submitted += 1;
        let serial = s.submitted;
        s.pending.insert(serial, fence);
        serial
    }

    /// The submission `serial` has finished (its fence was waited on).
    pub(crate) fn finished(&self, serial: u64) {
        let mut s = self.state();
        s.pending.remove(&serial);
        self.collect(&mut s);
    }

    pub(crate) fn retire(&self, garbage: Garbage) {
        let mut s = self.state();
        if s.hung {
            // Left to the process's exit (see `mark_hung`).
            std::mem::forget(garbage);
            return;
        }
        if s.closed {
            // The device is gone: nothing can be destroyed any more.
            eprintln!("npr-ar: a GPU object outlived its context (leaked)");
            return;
        }
        let serial = s.submitted;
        s.queue.push_back((serial, garbage));
        self.collect(&mut s);
    }

    /// A wait for a submission timed out: the device is given up.
    pub(crate) fn mark_hung(&self) {
        self.state().hung = true;
    }

    pub(crate) fn hung(&self) -> bool {
        self.state().hung
    }

    /// The fence of the last submission not seen finished: it signals once
    /// every earlier submission to the queue has finished too.
    pub(crate) fn last_pending_fence(&self) -> Option<vk::Fence> {
        self.state().pending.last_key_value().map(|(_, f)| *f)
    }

    /// The context has been torn down.
    pub(crate) fn closed(&self) -> bool {
        self.state().closed
    }

    /// Objects waiting for a submission to finish.
    pub(crate) fn waiting(&self) -> usize {
        self.state().queue.len()
    }

    /// Destroys everything dropped; the caller has waited for the device to
    /// go idle. Objects dropped later are reported as leaks.
    pub(crate) fn close(&self) {
        let mut s = self.state();
        s.pending.clear();
        while let Some((_, g)) = s.queue.pop_front() {
            self.destroy(g);
        }
        s.closed = true;
    }

    fn collect(&self, s: &mut State) {
        // Fences an owner has not waited on yet may have signalled.
        while let Some((&serial, &fence)) = s.pending.first_key_value() {
            // SAFETY: a pending fence belongs to a live stream or to one in
            // the queue below, so it is not destroyed yet.
            match unsafe { self.device.get_fence_status(fence) } {
                Ok(true) => {
                    s.pending.remove(&serial);
                }
                _ => break,
            }
        }
        let done = s
            .pending
            .first_key_value()
            .map_or(s.submitted, |(&serial, _)| serial - 1);
        while s.queue.front().is_some_and(|(serial, _)| *serial <= done) {
            let (_, g) = s.queue.pop_front().expect("front checked");
            self.destroy(g);
        }
    }

    fn destroy(&self, g: Garbage) {
        let d = &self.device;
        // SAFETY: every submission that could use the object has finished
        // (or the device is idle), and the object is destroyed once: its
        // owner handed it over by dropping.
        unsafe {
            match g {
                Garbage::Buffer(b, a) => {
                    d.destroy_buffer(b, None);
                    self.free(a);
                }
                Garbage::BufferView(v) => d.destroy_buffer_view(v, None),
                Garbage::Image(i, v, a) => {
                    if v != vk::ImageView::null() {
                        d.destroy_image_view(v, None);
                    }
                    d.destroy_image(i, None);
                    self.free(a);
                }
                Garbage::Pipeline(p) => d.destroy_pipeline(p, None),
                Garbage::Layout(l, s) => {
                    d.destroy_pipeline_layout(l, None);
                    d.destroy_descriptor_set_layout(s, None);
                }
                Garbage::DescriptorPool(p) => d.destroy_descriptor_pool(p, None),
                Garbage::QueryPool(q) => d.destroy_query_pool(q, None),
                Garbage::Stream(cb, f) => {
                    d.destroy_fence(f, None);
                    d.free_command_buffers(self.command_pool, &[cb]);
                }
            }
        }
    }

    pub(crate) fn free(&self, allocation: Allocation) {
        let mut guard = self.allocator.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(a) = guard.as_mut() {
            // A free only fails for an allocation of another allocator.
            let _ = a.free(allocation);
        }
    }
}
