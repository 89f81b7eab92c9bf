//! After the first call at a size, `Farneback::calc` allocates nothing.
//! Counts allocations with a wrapping global allocator (the only `unsafe`
//! in the crate's code base, and it is test-only).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use simrun_flow::{Farneback, FarnebackParams, FlowField, GrayImage};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged, only counting.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn no_allocation_per_frame_after_the_first() {
    let (w, h) = (160, 120);
    let img = |s: f32| {
        let d = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32 - s, (i / w) as f32);
                128.0 + 50.0 * (0.2 * x).sin() * (0.15 * y).cos()
            })
            .collect();
        GrayImage::from_f32(w, h, d).unwrap()
    };
    let (a, b, c) = (img(0.0), img(1.0), img(2.0));
    for gaussian in [false, true] {
        let mut fb = Farneback::new(FarnebackParams {
            gaussian,
            ..FarnebackParams::default()
        })
        .unwrap();
        let mut out = FlowField::default();
        fb.calc(&a, &b, &mut out).unwrap();
        let before = ALLOCS.load(Ordering::SeqCst);
        fb.calc(&b, &c, &mut out).unwrap();
        fb.calc(&a, &c, &mut out).unwrap();
        let after = ALLOCS.load(Ordering::SeqCst);
        assert_eq!(
            after - before,
            0,
            "gaussian={gaussian}: allocations per frame"
        );
    }
}
