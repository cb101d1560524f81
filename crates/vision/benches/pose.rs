//! Criterion benches of the pose and dictionary hot paths, on the committed OpenCV parity cases
//! (`tests/data/pose/ippe_cases.json`, 260 markers, four cameras). `bench/pose_bench.py` runs
//! this bench and times OpenCV on the same cases in the same run, writing `bench/RESULTS.md`.
//!
//! Each `pose/*` iteration processes all cases; divide by the case count (printed) for a
//! per-marker time.

#![allow(clippy::unwrap_used, clippy::expect_used)] // bench setup on committed fixtures

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use serde_json::Value;
use touchdown_vision::camera::CameraModel;
use touchdown_vision::dictionary::Dictionary;
use touchdown_vision::marker::render_marker;
use touchdown_vision::pose::{refine, solve_square};

struct Case {
    camera: CameraModel,
    side_m: f64,
    corners: [[f64; 2]; 4],
}

fn cases() -> Vec<Case> {
    let root: Value = serde_json::from_str(include_str!("../tests/data/pose/ippe_cases.json")).expect("fixture");
    let cams = &root["cameras"];
    let num = |v: &Value| v.as_f64().expect("number");
    root["cases"]
        .as_array()
        .expect("cases")
        .iter()
        .map(|c| {
            let cam = &cams[c["camera"].as_str().expect("camera name")];
            let d: Vec<f64> = cam["dist"].as_array().expect("dist").iter().map(num).collect();
            let camera = CameraModel::new(
                num(&cam["fx"]),
                num(&cam["fy"]),
                num(&cam["cx"]),
                num(&cam["cy"]),
                [d[0], d[1], d[2], d[3], d[4]],
                cam["width"].as_u64().expect("width") as u32,
                cam["height"].as_u64().expect("height") as u32,
            )
            .expect("valid camera");
            let mut corners = [[0.0; 2]; 4];
            for (dst, src) in corners.iter_mut().zip(c["corners"].as_array().expect("corners")) {
                *dst = [num(&src[0]), num(&src[1])];
            }
            Case { camera, side_m: num(&c["side_m"]), corners }
        })
        .collect()
}

fn bench_pose(c: &mut Criterion) {
    let cases = cases();
    eprintln!("pose benches: {} cases per iteration", cases.len());
    c.bench_function("pose/solve_square", |b| {
        b.iter(|| {
            for case in &cases {
                black_box(solve_square(black_box(&case.corners), case.side_m, &case.camera).ok());
            }
        })
    });
    let starts: Vec<_> = cases
        .iter()
        .map(|case| solve_square(&case.corners, case.side_m, &case.camera).expect("fixture cases solve").best)
        .collect();
    c.bench_function("pose/refine_20", |b| {
        b.iter(|| {
            for (case, start) in cases.iter().zip(&starts) {
                black_box(refine(start, black_box(&case.corners), case.side_m, &case.camera, 20).ok());
            }
        })
    });
}

fn bench_dictionary(c: &mut Criterion) {
    let dict = Dictionary::predefined("5x5_1000").expect("compiled-in dictionary");
    // 1000 observed codes: each id in a rotation with one flipped bit (the corrected case), and
    // 1000 codes that are no marker (random 25-bit words), the common case in a cluttered frame.
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let markers: Vec<u64> =
        (0..1000u32).map(|id| dict.rotated_code(id, (id % 4) as u8).unwrap_or(0) ^ (1 << (next() % 25))).collect();
    let noise: Vec<u64> = (0..1000).map(|_| next() & ((1 << 25) - 1)).collect();
    c.bench_function("dictionary/identify_5x5_1000_marker_1bit", |b| {
        b.iter(|| markers.iter().map(|&m| dict.identify(black_box(m), 1).map_or(0, |m| m.id)).sum::<u32>())
    });
    c.bench_function("dictionary/identify_5x5_1000_not_a_marker", |b| {
        b.iter(|| noise.iter().filter(|&&m| dict.identify(black_box(m), 1).is_some()).count())
    });
    c.bench_function("marker/render_5x5_1000_600px", |b| b.iter(|| render_marker(dict, black_box(68), 600, 1)));
}

criterion_group!(benches, bench_pose, bench_dictionary);
criterion_main!(benches);
