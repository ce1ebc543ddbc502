//! Thread priority: the demo camera's rendering yields to the renderer.
//!
//! On lavapipe the "GPU" is two worker threads on the same cores, and each
//! holds a fixed half of every dispatch: a thread that takes a worker's
//! core stalls the whole dispatch for as long as it runs. A webcam's frames
//! cost the host nothing; the demo scene's cost a core 8-12 ms each. At a
//! lower priority the scheduler runs it in the workers' idle moments
//! (between dispatches and submissions) instead of preempting them.

/// The nice value the demo camera's thread runs at.
pub const BACKGROUND_NICE: i32 = 10;

/// Lowers the calling thread's priority to nice `nice` (Linux: nice is per
/// thread), never raising it: a process started at a higher nice keeps it.
#[cfg(target_os = "linux")]
pub fn lower_this_thread_priority(nice: i32) -> std::io::Result<()> {
    let nice = this_thread_nice().map_or(nice, |now| now.max(nice));
    // SAFETY: gettid and setpriority take and return plain integers; on
    // Linux PRIO_PROCESS with a thread id names that one thread.
    let r = unsafe { libc::setpriority(libc::PRIO_PROCESS, libc::gettid() as libc::id_t, nice) };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

#[cfg(not(target_os = "linux"))]
pub fn lower_this_thread_priority(_nice: i32) -> std::io::Result<()> {
    Ok(())
}

/// The calling thread's nice value, from /proc (Linux; None elsewhere).
pub fn this_thread_nice() -> Option<i32> {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    nice_of_stat(&stat)
}

/// Field 19 of a /proc/.../stat line (after the parenthesised name, which
/// may hold spaces).
pub fn nice_of_stat(stat: &str) -> Option<i32> {
    let rest = &stat[stat.rfind(')')? + 1..];
    rest.split_whitespace().nth(16)?.parse().ok()
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_thread_lowers_its_own_priority_only() {
        let before = super::this_thread_nice().unwrap();
        let inner = std::thread::spawn(|| {
            super::lower_this_thread_priority(super::BACKGROUND_NICE).unwrap();
            super::this_thread_nice().unwrap()
        })
        .join()
        .unwrap();
        assert_eq!(inner, super::BACKGROUND_NICE.max(before));
        assert_eq!(super::this_thread_nice().unwrap(), before);
    }

    #[test]
    fn the_nice_field_is_read_after_the_name() {
        let line = "123 (a (b) c) S 1 123 123 0 -1 4194560 10 0 0 0 5 3 0 0 20 7 1 0 99";
        assert_eq!(super::nice_of_stat(line), Some(7));
    }
}
