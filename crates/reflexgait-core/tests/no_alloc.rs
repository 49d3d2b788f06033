//! Stepping allocates nothing: a counting global allocator watches 2 s of walking.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn stepping_allocates_nothing() {
    let m = reflexgait_core::load(None, "gh2010", None, &[]).unwrap();
    let mut d = reflexgait_core::Data::new(&m);
    d.reserve_events(2.0);
    let before = ALLOCS.load(Ordering::SeqCst);
    for _ in 0..4000 {
        reflexgait_core::step(&m, &mut d);
    }
    let after = ALLOCS.load(Ordering::SeqCst);
    assert_eq!(d.status, reflexgait_core::sim::Status::Running);
    assert_eq!(after - before, 0, "allocations during 4000 steps");
}
