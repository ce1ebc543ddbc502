//! Pipelines and layouts shared by everything on one context.
//!
//! A chain or pass that asks for a module, specialization and layout that
//! another already built gets that pipeline. On lavapipe a pipeline takes
//! 0.1-1.7 s to build (SPIR-V to NIR and its passes, which Mesa's disk
//! cache does not keep), so a style `live` comes back to, a rebuilt chain
//! or a second chain of a test builds nothing new.
//!
//! Modules are `'static` (the built-ins are embedded, user modules are
//! kept for the process), so a module is known by its address and length;
//! a layout by its description. Layouts stay for the context (a handful);
//! pipelines that nobody else holds are kept up to [`KEEP_UNUSED`], the
//! least recently used going first (released through `retire`, as a
//! dropped pipeline always was), so hot-reloading a user filter many
//! times cannot grow without bound.

use super::pipeline::{Pipeline, PipelineLayout};
use ash::vk;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

/// Pipelines kept although no chain or pass holds them.
pub const KEEP_UNUSED: usize = 96;

/// What a pipeline was built from, besides its layout: its modules (by
/// address) and the words that set it apart (specialization constants,
/// formats, the kind of pipeline).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PipelineId {
    modules: Vec<(usize, usize)>,
    words: Vec<u32>,
}

impl PipelineId {
    pub fn new(modules: &[&'static [u8]], words: &[u32]) -> PipelineId {
        PipelineId {
            modules: modules
                .iter()
                .map(|m| (m.as_ptr() as usize, m.len()))
                .collect(),
            words: words.to_vec(),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct LayoutKey {
    pub(crate) bindings: Vec<vk::DescriptorType>,
    pub(crate) stages: vk::ShaderStageFlags,
    pub(crate) push_bytes: u32,
}

/// Values by key, the unused ones (held only here) trimmed to a bound,
/// least recently used first.
pub(crate) struct Shelf<K, V> {
    entries: Vec<(K, Arc<V>, u64)>,
    tick: u64,
    keep_unused: usize,
}

impl<K: PartialEq, V> Shelf<K, V> {
    pub(crate) fn new(keep_unused: usize) -> Shelf<K, V> {
        Shelf {
            entries: Vec::new(),
            tick: 0,
            keep_unused,
        }
    }

    pub(crate) fn get(&mut self, key: &K) -> Option<Arc<V>> {
        self.tick += 1;
        let tick = self.tick;
        self.entries.iter_mut().find(|e| e.0 == *key).map(|e| {
            e.2 = tick;
            e.1.clone()
        })
    }

    /// Adds `value` under `key` and returns what is kept there (an entry
    /// made meanwhile wins; `value` then goes).
    pub(crate) fn insert(&mut self, key: K, value: V) -> Arc<V> {
        if let Some(v) = self.get(&key) {
            return v;
        }
        let v = Arc::new(value);
        self.entries.push((key, v.clone(), self.tick));
        self.trim();
        v
    }

    fn trim(&mut self) {
        loop {
            let unused = self
                .entries
                .iter()
                .enumerate()
                .filter(|(_, e)| Arc::strong_count(&e.1) == 1);
            let (count, oldest) = unused.fold((0, None::<(usize, u64)>), |(n, o), (i, e)| {
                let older = o.is_none_or(|(_, t)| e.2 < t);
                (n + 1, if older { Some((i, e.2)) } else { o })
            });
            match oldest {
                Some((i, _)) if count > self.keep_unused => {
                    self.entries.swap_remove(i);
                }
                _ => return,
            }
        }
    }

    #[cfg(test)]
    pub(crate) fn len(&self) -> usize {
        self.entries.len()
    }

    pub(crate) fn clear(&mut self) {
        self.entries.clear();
    }
}

/// The context's shared pipelines and layouts, and how many it built.
pub(crate) struct Store {
    layouts: Mutex<Vec<(LayoutKey, Arc<PipelineLayout>)>>,
    pipelines: Mutex<Shelf<(usize, PipelineId), Pipeline>>,
    built: AtomicU64,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Store {
    pub(crate) fn new() -> Store {
        Store {
            layouts: Mutex::new(Vec::new()),
            pipelines: Mutex::new(Shelf::new(KEEP_UNUSED)),
            built: AtomicU64::new(0),
        }
    }

    pub(crate) fn layouts(&self) -> MutexGuard<'_, Vec<(LayoutKey, Arc<PipelineLayout>)>> {
        lock(&self.layouts)
    }

    pub(crate) fn pipelines(&self) -> MutexGuard<'_, Shelf<(usize, PipelineId), Pipeline>> {
        lock(&self.pipelines)
    }

    pub(crate) fn count_built(&self, n: usize) {
        self.built.fetch_add(n as u64, Ordering::Relaxed);
    }

    pub(crate) fn built(&self) -> u64 {
        self.built.load(Ordering::Relaxed)
    }

    /// Drops everything held (before the context destroys what was dropped).
    pub(crate) fn clear(&self) {
        self.pipelines().clear();
        self.layouts().clear();
    }
}

#[cfg(test)]
mod tests {
    use super::Shelf;

    #[test]
    fn a_shelf_keeps_what_is_held_and_trims_the_oldest_unused() {
        let mut s: Shelf<u32, u32> = Shelf::new(2);
        let held = s.insert(1, 10);
        for k in 2..6 {
            s.insert(k, k * 10);
        }
        // 1 is held; of the unused 2..5 the oldest went (an insert keeps
        // two besides the one it returns).
        assert_eq!(s.len(), 4);
        assert!(s.get(&2).is_none());
        assert_eq!(*s.get(&5).unwrap(), 50);
        assert_eq!(*s.get(&1).unwrap(), 10);
        // A use makes an entry recent again: 3 is now the oldest.
        assert!(s.get(&4).is_some());
        s.insert(6, 60);
        assert!(s.get(&3).is_none());
        assert!(s.get(&4).is_some() && s.get(&5).is_some());
        // An entry made meanwhile wins over a second build.
        assert_eq!(*s.insert(1, 99), 10);
        drop(held);
    }
}
