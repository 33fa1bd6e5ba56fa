//! Test support for the xpdcs crates: a seeded generator ([`Rng`]) and an allocation
//! counter.
//!
//! [`CountingAllocator`] proves that a code path does not allocate:
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: xpdcs_testkit::CountingAllocator = xpdcs_testkit::CountingAllocator;
//!
//! let before = xpdcs_testkit::allocations();
//! hot_path();
//! assert_eq!(xpdcs_testkit::allocations() - before, 0);
//! ```
#![allow(unsafe_code)] // a global allocator is unsafe by definition

mod rng;

pub use rng::Rng;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    /// Allocations made by this thread: the test harness's own threads allocate too.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
    /// Of those, the ones of exactly `EXCLUDED_SIZE` bytes.
    static OF_EXCLUDED_SIZE: Cell<usize> = const { Cell::new(0) };
    static EXCLUDED_SIZE: Cell<usize> = const { Cell::new(usize::MAX) };
}

fn count(size: usize) {
    // try_with: the thread-locals may already be gone while a thread exits.
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
    if EXCLUDED_SIZE.try_with(Cell::get) == Ok(size) {
        let _ = OF_EXCLUDED_SIZE.try_with(|n| n.set(n.get() + 1));
    }
}

/// Forwards to the system allocator and counts each thread's allocations.
#[derive(Debug, Clone, Copy, Default)]
pub struct CountingAllocator;

// SAFETY: every call is forwarded unchanged to `System`, which upholds the contract.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count(layout.size());
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count(new_size);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations (and reallocations) made so far by the calling thread.
pub fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

/// Count allocations of exactly `size` bytes apart (see [`allocations_not_of_excluded_size`]):
/// for a dependency whose own per-call allocation is known and cannot be avoided.
pub fn exclude_size(size: usize) {
    EXCLUDED_SIZE.with(|s| s.set(size));
}

/// This thread's allocations other than those of the size given to [`exclude_size`].
pub fn allocations_not_of_excluded_size() -> usize {
    allocations() - OF_EXCLUDED_SIZE.with(Cell::get)
}
