//! How much memory the process holds: resident set (what the system gives it, which on a CPU
//! driver such as lavapipe includes every "GPU" buffer) and the GPU allocator's own count.

use super::gpu::Gpu;

/// Memory in use, bytes; `None` where it cannot be read (no `/proc`, an allocator that does not
/// report: GL).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MemoryUse {
    pub resident: Option<u64>,
    /// Bytes in live GPU allocations, and reserved in the allocator's blocks.
    pub gpu_allocated: Option<u64>,
    pub gpu_reserved: Option<u64>,
}

impl MemoryUse {
    pub fn now(gpu: &Gpu) -> Self {
        let report = gpu.device.generate_allocator_report();
        Self {
            resident: resident_bytes(),
            gpu_allocated: report.as_ref().map(|r| r.total_allocated_bytes),
            gpu_reserved: report.as_ref().map(|r| r.total_reserved_bytes),
        }
    }

    /// "memory: resident 1.52 GB; GPU allocations 0.84 GB (1.02 GB reserved)".
    pub fn describe(&self) -> String {
        let gb = |b: u64| format!("{:.2} GB", b as f64 / 1e9);
        let resident = self.resident.map_or("n/a".to_string(), gb);
        let gpu = match (self.gpu_allocated, self.gpu_reserved) {
            (Some(a), Some(r)) => format!("{} ({} reserved)", gb(a), gb(r)),
            _ => "n/a (this backend's allocator does not report)".to_string(),
        };
        format!("memory: resident {resident}; GPU allocations {gpu}")
    }
}

/// Hands memory that was freed but kept by the C allocator back to the system (glibc's
/// `malloc_trim`); returns the resident bytes before and after, or `None` where there is no such
/// call. Why: after a heavy setting (LOD off over a forest) lavapipe frees the megabytes it binned
/// triangles into, but glibc keeps them in its per-thread arenas, so the process stays at its peak;
/// our own buffers do not grow (the GPU allocator's count stays flat — see the README).
pub fn return_freed_memory() -> Option<(u64, u64)> {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        extern "C" {
            fn malloc_trim(pad: usize) -> i32;
        }
        let before = resident_bytes()?;
        // SAFETY: malloc_trim takes no pointers and may be called at any time from any thread.
        unsafe {
            malloc_trim(0);
        }
        Some((before, resident_bytes()?))
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    None
}

/// Resident set size from `/proc/self/status`'s `VmRSS` (kB, whatever the page size), Linux only.
pub fn resident_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_memory_line_says_what_it_could_not_read() {
        let m = MemoryUse {
            resident: Some(1_520_000_000),
            gpu_allocated: Some(840_000_000),
            gpu_reserved: Some(1_020_000_000),
        };
        assert_eq!(
            m.describe(),
            "memory: resident 1.52 GB; GPU allocations 0.84 GB (1.02 GB reserved)"
        );
        let gl = MemoryUse {
            gpu_allocated: None,
            gpu_reserved: None,
            ..m
        };
        assert!(gl
            .describe()
            .ends_with("n/a (this backend's allocator does not report)"));
        if cfg!(target_os = "linux") {
            assert!(
                resident_bytes().is_some_and(|b| b > 1_000_000),
                "a test process holds > 1 MB"
            );
        }
    }
}
