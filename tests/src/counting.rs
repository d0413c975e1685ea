//! A counting global allocator for the zero-allocation tests: every call is
//! forwarded to the system allocator, and allocations (and reallocations)
//! are counted per thread, so the test harness's other threads do not
//! disturb a count. A test binary installs it with
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: rtarm_tests::counting::Counting = rtarm_tests::counting::Counting;
//! ```
//!
//! and reads [`allocations`] before and after the code under test.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The allocator (see the module docs).
pub struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count() {
    // try_with: the slot may be gone while a thread shuts down.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

/// Allocations made by this thread so far (0 unless [`Counting`] is the
/// global allocator).
pub fn allocations() -> u64 {
    ALLOCATIONS.with(|c| c.get())
}

/// Runs `f` with its allocations left out of this thread's count: the
/// parts of a test around the code under test (a simulated drive, the
/// supervisor's side of a ring) that run on the same thread.
pub fn uncounted<R>(f: impl FnOnce() -> R) -> R {
    let before = allocations();
    let r = f();
    ALLOCATIONS.with(|c| c.set(before));
    r
}

// SAFETY: every call is forwarded unchanged to the system allocator; the
// counter is a const-initialised thread-local Cell, which never allocates.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as ours.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as ours.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as ours.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(ptr, layout) }
    }
}
