//! Heap accounting for every program that links the simulator: a counting
//! global allocator (the `cap` crate over the system allocator, no limit).
//!
//! `report.json`'s `memory.peak_heap_bytes` is [`peak_bytes`], the highest
//! heap use of the process so far; tests use [`total_allocated_bytes`] around
//! a loop to prove the loop does not allocate.

use std::alloc::System;

use cap::Cap;

#[global_allocator]
static HEAP: Cap<System> = Cap::new(System, usize::MAX);

/// Bytes on the heap right now.
pub fn current_bytes() -> u64 {
    HEAP.allocated() as u64
}

/// Highest heap use of the process so far, in bytes.
pub fn peak_bytes() -> u64 {
    HEAP.max_allocated() as u64
}

/// Bytes ever allocated by the process (never decreases).
pub fn total_allocated_bytes() -> u64 {
    HEAP.total_allocated() as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_allocations() {
        let before = total_allocated_bytes();
        let v = std::hint::black_box(vec![0u8; 1 << 16]);
        assert!(total_allocated_bytes() >= before + (1 << 16));
        assert!(peak_bytes() >= current_bytes());
        drop(v);
    }
}
