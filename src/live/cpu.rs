//! CPU time per thread of this process, from /proc (Linux): on lavapipe
//! the renderer's "GPU" is the same cores as the capture and tracking
//! threads, so a frame's time is partly theirs. Names group the threads:
//! the main (render) thread, `capture`, `tracking`, and the rest (the
//! Vulkan driver's threads and any others).
#![forbid(unsafe_code)]

use std::collections::BTreeMap;

/// CPU seconds per thread group at one moment.
#[derive(Clone, Debug, Default)]
pub struct CpuSample(BTreeMap<String, f64>);

/// The group a thread counts in.
fn group(tid: &str, pid: &str, name: &str) -> String {
    if tid == pid {
        "render thread".into()
    } else if name == "capture" || name == "tracking" {
        name.into()
    } else {
        "driver and other threads".into()
    }
}

/// Seconds on a CPU: schedstat's first field (ns), else stat's utime +
/// stime at the usual 100 ticks per second.
fn cpu_seconds(task: &std::path::Path) -> Option<f64> {
    if let Ok(s) = std::fs::read_to_string(task.join("schedstat")) {
        if let Some(ns) = s
            .split_whitespace()
            .next()
            .and_then(|v| v.parse::<u64>().ok())
        {
            return Some(ns as f64 * 1e-9);
        }
    }
    let stat = std::fs::read_to_string(task.join("stat")).ok()?;
    // Fields after the parenthesised name; utime and stime are 14 and 15.
    let rest = &stat[stat.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: u64 = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
    Some(ticks as f64 / 100.0)
}

impl CpuSample {
    /// Now; empty where /proc is not there.
    pub fn now() -> CpuSample {
        let mut m = BTreeMap::new();
        let pid = std::process::id().to_string();
        let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
            return CpuSample(m);
        };
        for t in tasks.flatten() {
            let tid = t.file_name().to_string_lossy().into_owned();
            let name = std::fs::read_to_string(t.path().join("comm")).unwrap_or_default();
            if let Some(s) = cpu_seconds(&t.path()) {
                *m.entry(group(&tid, &pid, name.trim())).or_default() += s;
            }
        }
        CpuSample(m)
    }

    /// Milliseconds per frame in each group since `start` (threads that
    /// ended between the two are not counted), largest first.
    pub fn per_frame_since(&self, start: &CpuSample, frames: u64) -> Vec<(String, f64)> {
        let n = frames.max(1) as f64;
        let mut v: Vec<(String, f64)> = self
            .0
            .iter()
            .map(|(k, s)| {
                let before = start.0.get(k).copied().unwrap_or(0.0);
                (k.clone(), (s - before).max(0.0) * 1e3 / n)
            })
            .collect();
        v.sort_by(|a, b| b.1.total_cmp(&a.1));
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_busy_thread_shows_in_its_group() {
        let start = CpuSample::now();
        let h = std::thread::Builder::new()
            .name("capture".into())
            .spawn(|| {
                let t = std::time::Instant::now();
                let mut x = 1u64;
                while t.elapsed() < std::time::Duration::from_millis(150) {
                    x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                }
                // Sampled while the thread is alive.
                let end = CpuSample::now();
                std::hint::black_box(x);
                end
            })
            .unwrap();
        let end = h.join().unwrap();
        let v = end.per_frame_since(&start, 1);
        let capture = v.iter().find(|(k, _)| k == "capture").map(|x| x.1);
        // 150 ms of spinning; a loaded machine may give it less of a core.
        assert!(capture.is_some_and(|ms| ms > 20.0), "{v:?}");
        assert!(v.iter().any(|(k, _)| k == "render thread"), "{v:?}");
    }
}
