//! A global allocator that counts: the system allocator, telling the test of every
//! allocation and reallocation. The allocation tests of this crate and of the Bevy
//! plugin share it; each test binary says what to count.

use std::alloc::{GlobalAlloc, Layout, System};

/// The system allocator, calling its function on every allocation and reallocation
/// (a function that must not allocate).
pub struct Counting(pub fn());

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        (self.0)();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        (self.0)();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}
