//! A bounded frame ring: the producer never blocks (a full ring drops its
//! oldest frame and counts it), the consumer takes the newest frame and
//! everything older is dropped and counted too.
#![forbid(unsafe_code)]

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex};
use std::time::Duration;

#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct RingStats {
    pub pushed: u64,
    pub taken: u64,
    /// Frames that were never taken (overwritten or skipped for a newer one).
    pub dropped: u64,
    /// When a frame was last taken.
    pub last_taken: Option<std::time::Instant>,
}

pub struct FrameRing<T> {
    inner: Mutex<(VecDeque<T>, RingStats, bool)>,
    ready: Condvar,
    /// Signalled when the consumer empties the ring (on-demand producers).
    taken: Condvar,
    capacity: usize,
}

impl<T> FrameRing<T> {
    pub fn new(capacity: usize) -> FrameRing<T> {
        FrameRing {
            inner: Mutex::new((
                VecDeque::with_capacity(capacity),
                RingStats::default(),
                false,
            )),
            ready: Condvar::new(),
            taken: Condvar::new(),
            capacity: capacity.max(1),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, (VecDeque<T>, RingStats, bool)> {
        // A panicking holder cannot leave the queue inconsistent: keep going.
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Adds a frame; never blocks. Returns the number of frames dropped to make room.
    pub fn push(&self, frame: T) -> u64 {
        let mut g = self.lock();
        let mut dropped = 0;
        while g.0.len() >= self.capacity {
            g.0.pop_front();
            dropped += 1;
        }
        g.0.push_back(frame);
        g.1.pushed += 1;
        g.1.dropped += dropped;
        drop(g);
        self.ready.notify_one();
        dropped
    }

    /// The newest frame, if any, dropping the older ones.
    pub fn take_newest(&self) -> Option<T> {
        let mut g = self.lock();
        let newest = g.0.pop_back()?;
        let older = g.0.len() as u64;
        g.0.clear();
        g.1.dropped += older;
        g.1.taken += 1;
        g.1.last_taken = Some(std::time::Instant::now());
        drop(g);
        self.taken.notify_all();
        Some(newest)
    }

    /// Waits up to `timeout` until the ring is empty (or closed); whether it is.
    pub fn wait_taken(&self, timeout: Duration) -> bool {
        let g = self.lock();
        let (g, _) = self
            .taken
            .wait_timeout_while(g, timeout, |s| !s.0.is_empty() && !s.2)
            .unwrap_or_else(|e| e.into_inner());
        g.0.is_empty()
    }

    /// Counts `n` frames a producer's clock passed without making them:
    /// captured and dropped, as if overwritten unseen.
    pub fn skip(&self, n: u64) {
        if n > 0 {
            let mut g = self.lock();
            g.1.pushed += n;
            g.1.dropped += n;
        }
    }

    /// Waits up to `timeout` for a frame, then takes the newest.
    pub fn wait_newest(&self, timeout: Duration) -> Option<T> {
        let g = self.lock();
        let (g, _) = self
            .ready
            .wait_timeout_while(g, timeout, |s| s.0.is_empty() && !s.2)
            .unwrap_or_else(|e| e.into_inner());
        drop(g);
        self.take_newest()
    }

    /// Wakes waiters for good (the producer is gone).
    pub fn close(&self) {
        self.lock().2 = true;
        self.ready.notify_all();
        self.taken.notify_all();
    }

    pub fn stats(&self) -> RingStats {
        self.lock().1
    }
}
