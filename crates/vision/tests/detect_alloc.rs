//! Steady-state detection allocates nothing: a counting global allocator (this test binary
//! only) sees zero allocations while a warmed-up detector processes frames it has seen before.
#![allow(unsafe_code)] // a GlobalAlloc wrapper is unsafe by definition; it only counts and forwards

mod detect_support;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use detect_support::*;
use touchdown_vision::detect::{ArucoDetector, DetectorParams};
use touchdown_vision::dictionary::Dictionary;

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards every call unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn no_allocation_per_frame_in_steady_state() {
    let d = Dictionary::predefined("5x5_1000").expect("dictionary");
    let frames: Vec<_> = (0..3)
        .map(|k| {
            let truth =
                square_corners(160.0 + 10.0 * k as f64, 120.0, 50.0 + 20.0 * k as f64, 0.3 * k as f64, 0.4, 500.0);
            let mut img = render(d, 68 + k, truth, (320, 240), 1.0, Background::Texture(k as u64), 2);
            add_noise(&mut img, 4.0, k as u64);
            img
        })
        .collect();
    let params = DetectorParams { report_rejected: true, ..Default::default() };
    let mut det = ArucoDetector::new(d, params).expect("detector");
    for img in &frames {
        assert_eq!(det.detect(img).expect("detect").len(), 1);
    }
    let cap = det.scratch_capacity_bytes();
    let before = ALLOCS.load(Ordering::Relaxed);
    let mut found = 0;
    for _ in 0..3 {
        for img in &frames {
            found += det.detect(img).expect("detect").len();
        }
    }
    let after = ALLOCS.load(Ordering::Relaxed);
    assert_eq!(found, 9);
    assert_eq!(after - before, 0, "allocations during steady-state detection");
    assert_eq!(det.scratch_capacity_bytes(), cap);
}
