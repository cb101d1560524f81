//! Criterion benches of chessboard detection (a real 640×480 photo, a rendered view through the
//! paper's camera) and of calibration (13 views of 54 corners, OpenCV's left sample set). The
//! side-by-side timing with OpenCV in the same run is bench/calibration/run_bench.py.

#![allow(clippy::expect_used, clippy::unwrap_used)]

#[path = "../tests/chessboard_common/mod.rs"]
mod chessboard_common;

use chessboard_common::*;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use touchdown_vision::calibrate::{CalibrationOptions, calibrate, chessboard_object_points};
use touchdown_vision::chessboard::find_chessboard;

fn detection(c: &mut Criterion) {
    let real = load("real/left/left01.jpg");
    c.bench_function("find_chessboard 9x6 real 640x480 (left01)", |b| {
        b.iter(|| find_chessboard(black_box(&real), 9, 6).expect("valid").expect("found"))
    });
    let synth = load("synthetic/table2/view00.png");
    c.bench_function("find_chessboard 8x5 rendered 640x480 (table2 view00)", |b| {
        b.iter(|| find_chessboard(black_box(&synth), 8, 5).expect("valid").expect("found"))
    });
    let blank = touchdown_core::image::GrayImage::new(640, 480, 128);
    c.bench_function("find_chessboard 9x6 no board 640x480", |b| {
        b.iter(|| find_chessboard(black_box(&blank), 9, 6).expect("valid"))
    });
}

fn calibration(c: &mut Criterion) {
    let fx = json("opencv_real.json");
    let mut names: Vec<&String> =
        fx["images"].as_object().expect("images").keys().filter(|k| k.starts_with("left/")).collect();
    names.sort();
    let views: Vec<Vec<[f64; 2]>> = names.iter().map(|n| points(&fx["images"][n.as_str()]["corners"])).collect();
    let obj = chessboard_object_points(9, 6, 1.0);
    c.bench_function("calibrate 13 views x 54 corners (left set)", |b| {
        b.iter(|| calibrate(black_box(&views), &obj, (640, 480), &CalibrationOptions::default()).expect("ok"))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = detection, calibration
}
criterion_main!(benches);
