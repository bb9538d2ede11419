//! Memory freed by a heavy frame goes back to the system (its own binary: no other test allocates
//! while it measures the resident set).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use heritage_lod::render::memory::{resident_bytes, return_freed_memory};

#[test]
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn freed_memory_is_returned_to_the_system() {
    // 256 MiB in 64 KiB pieces (below glibc's mmap threshold, so they live in the heap as a
    // driver's binned triangles do), touched, then freed: the allocator keeps them until trimmed.
    let mut pieces: Vec<Vec<u8>> = (0..4096)
        .map(|i| vec![(i % 251) as u8 + 1; 64 << 10])
        .collect();
    let held = resident_bytes().unwrap();
    // Free all but the last, which keeps the heap's top from shrinking by itself.
    let last = pieces.pop().unwrap();
    drop(pieces);
    let (before, after) = return_freed_memory().unwrap();
    assert!(
        before + (64 << 20) > held,
        "freeing alone should not have returned most of it"
    );
    assert!(
        before - after > 128 << 20,
        "trimming returned only {} MiB (held {} MiB, before {} MiB, after {} MiB)",
        (before - after) >> 20,
        held >> 20,
        before >> 20,
        after >> 20
    );
    std::hint::black_box(&last);
}
