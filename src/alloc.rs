//! Heap allocations counted per thread, so `live` can say what its render
//! thread allocates per frame: nothing once it has warmed up (a frame's
//! vectors are kept from the last frame, timestamp labels are made once,
//! push constants are built on the stack). The `npr-ar` binary installs
//! [`Counting`]; where it is not installed the counts are unknown (None).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};

/// The system allocator, counting each thread's allocations and reallocations.
pub struct Counting;

thread_local! {
    // Const-initialized without a destructor: usable at any point of a
    // thread's life, and touching it never allocates.
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

static INSTALLED: AtomicBool = AtomicBool::new(false);

fn count() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
    // Read first: a store per allocation would bounce the line between cores.
    if !INSTALLED.load(Ordering::Relaxed) {
        INSTALLED.store(true, Ordering::Relaxed);
    }
}

// SAFETY: every call is passed straight to the system allocator with the
// caller's arguments; counting only touches a thread-local Cell and an atomic.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: the caller upholds GlobalAlloc::alloc's contract.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: as for alloc.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from System with this layout (every method above).
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: as for dealloc; the caller upholds realloc's contract.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations this thread has made so far, where [`Counting`] is installed.
pub fn this_thread() -> Option<u64> {
    INSTALLED
        .load(Ordering::Relaxed)
        .then(|| ALLOCATIONS.try_with(|c| c.get()).unwrap_or(0))
}
