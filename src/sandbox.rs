//! Resource limits for the child process that compiles untrusted GLSL
//! (src/filters/user.rs): a style's filter can make glslang's preprocessor
//! expand without end (a 1 KB file of nested macros took 14 GiB in a
//! minute), so the compiler runs apart, where running out only ends it.

/// Caps the calling process's address space at `bytes` and its CPU time at
/// `cpu_s` seconds (SIGXCPU, then SIGKILL). Linux; a no-op elsewhere.
#[cfg(target_os = "linux")]
pub fn limit_this_process(bytes: u64, cpu_s: u64) -> std::io::Result<()> {
    let set = |resource, value: u64| {
        let limit = libc::rlimit {
            rlim_cur: value as libc::rlim_t,
            rlim_max: value as libc::rlim_t,
        };
        // SAFETY: setrlimit reads the struct it is given and only changes
        // this process's limits.
        if unsafe { libc::setrlimit(resource, &limit) } == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    };
    set(libc::RLIMIT_AS, bytes)?;
    set(libc::RLIMIT_CPU, cpu_s)
}

#[cfg(not(target_os = "linux"))]
pub fn limit_this_process(_bytes: u64, _cpu_s: u64) -> std::io::Result<()> {
    Ok(())
}
