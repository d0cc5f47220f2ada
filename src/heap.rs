//! The process's allocator settings.
//!
//! A step allocates and frees tens of megabytes of per-particle arrays. By
//! default glibc serves blocks above its (adaptive, at most 32 MB) mmap
//! threshold with fresh mappings and returns freed heap tops to the system,
//! so every step faulted the same pages in again: at 3 × 160 000, 63 000
//! page faults in 33 steps, ~4% of the CPU time (`perf stat`). Served from
//! the heap and kept there, the freed blocks are reused by the next step;
//! the resident size is the run's peak, as it was at each step anyway.

/// Keeps freed memory in the process for reuse (glibc: no mmap-served
/// blocks, no trimming of the heap's top); elsewhere does nothing.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes the allocator's thresholds; it is called
    // before the worker threads start.
    unsafe {
        libc::mallopt(libc::M_MMAP_MAX, 0);
        libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX);
    }
}
