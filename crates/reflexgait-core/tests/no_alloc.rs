//! Stepping allocates nothing: a counting global allocator watches 2 s of walking.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // only the stepping thread is counted: the test harness's own threads allocate at times of
    // their choosing (a count over all threads failed about one run in four)
    static WATCHED: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if WATCHED.with(|w| w.get()) {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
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
    WATCHED.with(|w| w.set(true));
    let n = (2.0 / m.sim.dt).round() as usize;
    for _ in 0..n {
        reflexgait_core::step(&m, &mut d);
    }
    let after = ALLOCS.load(Ordering::SeqCst);
    // the counter sees this thread's allocations
    drop(std::hint::black_box(vec![0u8; 16]));
    WATCHED.with(|w| w.set(false));
    assert_eq!(ALLOCS.load(Ordering::SeqCst), after + 1, "the probe allocation was not counted");
    assert_eq!(d.status, reflexgait_core::sim::Status::Running);
    assert_eq!(after - before, 0, "allocations during {} steps", n);
}
