//! Criterion benches of the detector's hot stages and of whole frames (synthetic 640×480:
//! a clean single-marker frame and a cluttered, noisy one). The side-by-side comparison with
//! OpenCV on a 720-frame dataset is bench/aruco/run_bench.py.

// helpers outside #[test] functions: a failed expectation is the test (or bench) failing
#![allow(clippy::expect_used)]

#[path = "../tests/detect_support/mod.rs"]
mod detect_support;

use criterion::{Criterion, criterion_group, criterion_main};
use detect_support::*;
use std::hint::black_box;
use touchdown_vision::detect::runs::{Components, follow_outer};
use touchdown_vision::detect::threshold::{RowSums, threshold_streaming};
use touchdown_vision::detect::{ArucoDetector, CornerRefinement, DetectorParams, contours};
use touchdown_vision::dictionary::Dictionary;

fn frames() -> (touchdown_core::image::GrayImage, touchdown_core::image::GrayImage) {
    let dict = Dictionary::predefined("5x5_1000").expect("dictionary");
    let clean = render(
        dict,
        68,
        square_corners(320.0, 240.0, 120.0, 0.3, 0.4, 600.0),
        (640, 480),
        1.0,
        Background::Flat(200),
        2,
    );
    let mut cluttered = render(
        dict,
        68,
        square_corners(300.0, 200.0, 60.0, 0.7, 0.8, 600.0),
        (640, 480),
        1.0,
        Background::Texture(9),
        2,
    );
    cluttered = blur(&cluttered, 0.8);
    add_noise(&mut cluttered, 6.0, 1);
    (clean, cluttered)
}

fn stages(c: &mut Criterion) {
    let (clean, cluttered) = frames();
    let mut sums = RowSums::default();
    let mut bin = Vec::new();
    for win in [3usize, 7, 13, 23] {
        c.bench_function(&format!("threshold w{win} 640x480"), |b| {
            b.iter(|| threshold_streaming(black_box(&cluttered), win, 7, &mut sums, &mut bin))
        });
    }
    let mut points = Vec::new();
    let mut comps = Components::default();
    for (name, img) in [("clean", &clean), ("cluttered", &cluttered)] {
        for win in [3usize, 7, 23] {
            threshold_streaming(img, win, 7, &mut sums, &mut bin);
            let template = bin.clone();
            c.bench_function(&format!("trace all borders (Suzuki) w{win} {name}"), |b| {
                b.iter(|| {
                    bin.copy_from_slice(&template);
                    let mut n = 0usize;
                    contours::trace_borders(&mut bin, 642, 482, 2561, &mut points, |p, _| n += p.len());
                    black_box(n)
                })
            });
            c.bench_function(&format!("label components w{win} {name}"), |b| {
                b.iter(|| {
                    comps.label(black_box(&template), 642, 482);
                    black_box(comps.iter(642).count())
                })
            });
            c.bench_function(&format!("label + follow candidate outer borders w{win} {name}"), |b| {
                b.iter(|| {
                    comps.label(black_box(&template), 642, 482);
                    let mut n = 0usize;
                    for (start, st) in comps.iter(642) {
                        if 2 * (st.x_max - st.x_min + st.y_max - st.y_min) >= 19 && st.holes() > 0 {
                            follow_outer(&template, 642, start, 2560, &mut points);
                            n += points.len();
                        }
                    }
                    black_box(n)
                })
            });
        }
    }
    let dict = Dictionary::predefined("5x5_1000").expect("dictionary");
    for refine in [CornerRefinement::Edges, CornerRefinement::None] {
        let params = DetectorParams { corner_refinement: refine, ..DetectorParams::default() };
        let mut det = ArucoDetector::new(dict, params).expect("detector");
        for (name, img) in [("clean", &clean), ("cluttered", &cluttered)] {
            c.bench_function(&format!("detect {name} refine={refine:?}"), |b| {
                b.iter(|| black_box(det.detect(black_box(img)).map(|m| m.len()).unwrap_or(0)))
            });
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = stages
}
criterion_main!(benches);
