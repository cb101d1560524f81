//! The tracking window in closed loop: a landing flown with the camera exposing only the window
//! around the helipad against the same landing with whole frames.
//!
//! What holds by construction: the simulator's window is the whole frame's render inside it (pixel
//! for pixel) and `ArucoDetector::detect_in` is bit-identical to `detect` for a marker lying the
//! detector's exactness margin (`DetectorParams::roi_exact_margin_px`) inside the window. So while
//! the whole-frame flight's pad lies that margin inside the window the tracking flight exposed on
//! the same frame (whatever rule made it: around the pad, its constant-velocity prediction, or a
//! lost pad's predicted position), both flights see the same corners, make the same estimates and
//! commands, and fly the same trajectory, to the bit. The first frame that breaks the
//! precondition may change the flight; the tests find it and assert identity up to it, and of
//! the whole flight when there is none.
#![allow(clippy::unwrap_used)]

use touchdown::cmd::sim_land::{FlightOptions, FlightResult, FlightRow, fly, window_stats};
use touchdown::config::SimLandConfig;
use touchdown_core::image::PixelRect;
use touchdown_landing::front::{motion_allowance_px, prediction_allowance_px};
use touchdown_vision::detect::DetectorParams;

/// The exactness margin of the front end's detector (`SimLandConfig::aruco_front` uses the
/// default parameters).
fn exact_margin_px() -> usize {
    DetectorParams::default().roi_exact_margin_px()
}

/// The longest side (px) of a marker's image.
fn side_px(c: &[[f64; 2]; 4]) -> f64 {
    (0..4).map(|k| (c[k][0] - c[(k + 1) % 4][0]).hypot(c[k][1] - c[(k + 1) % 4][1])).fold(0.0, f64::max)
}

/// Per frame: whether the tracking flight's detection of that frame is exact by construction,
/// given that the two flights were identical on the frames before (so the tracking flight's
/// window came from the same history): the tracking frame was whole, or the whole-frame flight's
/// pad lies the exactness margin inside the window the tracking flight exposed. A frame whose
/// whole image shows no pad counts as exact: a marker found in a window is found in the whole
/// image (the window's pixels are the whole image's), so the tracking flight sees nothing too.
/// This holds whatever rule made the window (around the pad, its prediction, or a lost pad's
/// predicted position, empty when it lies out of view).
fn exact_by_construction(on: &[FlightRow], off: &[FlightRow], w: usize, h: usize) -> Vec<bool> {
    let margin = exact_margin_px() as f64;
    on.iter()
        .zip(off)
        .map(|(a, b)| match (a.roi, b.target_corners_px) {
            (None, _) | (_, None) => true,
            (Some(win), Some(c)) => win.contains_rect(&PixelRect::around_points(&c, margin, w, h)),
        })
        .collect()
}

/// A row without its window (the only field the two flights may differ in by design), as text:
/// `Debug` prints each float's shortest round-trip form, so equal text is equal bits (and NaN,
/// the "none" of several fields, equals NaN).
fn unwindowed(r: &FlightRow) -> String {
    format!("{:?}", FlightRow { roi: None, ..r.clone() })
}

struct Comparison {
    frames: usize,
    identical_detections: usize,
    first_precondition_break: Option<usize>,
    first_difference: Option<usize>,
}

fn compare(on: &FlightResult, off: &FlightResult, w: usize, h: usize) -> Comparison {
    let exact = exact_by_construction(&on.rows, &off.rows, w, h);
    let n = on.rows.len().min(off.rows.len());
    let same = |k: usize| on.rows[k].target_corners_px == off.rows[k].target_corners_px;
    Comparison {
        frames: off.rows.len(),
        identical_detections: (0..n).filter(|&k| same(k)).count(),
        first_precondition_break: exact.iter().position(|e| !e),
        first_difference: (0..n).find(|&k| unwindowed(&on.rows[k]) != unwindowed(&off.rows[k])),
    }
}

fn flights(cfg: &SimLandConfig, seed: u64) -> (FlightResult, FlightResult) {
    let opts = FlightOptions { seed, correction: None, gps_baseline: false, annotate_frames: 0 };
    let mut off_cfg = cfg.clone();
    off_cfg.landing.roi_tracking = false;
    let mut on_cfg = cfg.clone();
    on_cfg.landing.roi_tracking = true;
    let off = fly(&off_cfg, &opts, &mut |_, _, _| {}).unwrap();
    let on = fly(&on_cfg, &opts, &mut |_, _, _| {}).unwrap();
    (on, off)
}

/// How far the pad's corners lie outside the box of `points` (px, the largest overshoot of any
/// side; 0 inside).
fn outside_box(c: &[[f64; 2]; 4], points: &[[f64; 2]]) -> f64 {
    let lo = |k: usize| points.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
    let hi = |k: usize| points.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max);
    c.iter().map(|p| (lo(0) - p[0]).max(p[0] - hi(0)).max(lo(1) - p[1]).max(p[1] - hi(1))).fold(0.0, f64::max)
}

/// The pad's image motion between consecutive frames of `rows` (both with the pad): per frame
/// pair, the pad's side (px) on the first frame, how far its corners moved out of their box (px),
/// and, when the pad was also on the frame before, how far they landed outside the box of the
/// corners and their constant-velocity prediction (px; what the prediction allowance covers).
fn pad_motion(rows: &[FlightRow]) -> Vec<(f64, f64, Option<f64>)> {
    let corners: Vec<Option<[[f64; 2]; 4]>> = rows.iter().map(|r| r.target_corners_px).collect();
    (1..corners.len())
        .filter_map(|k| {
            let (a, b) = (corners[k - 1]?, corners[k]?);
            let predicted = k.checked_sub(2).and_then(|j| corners[j]).map(|z| {
                let mut pts: Vec<[f64; 2]> = a.to_vec();
                pts.extend((0..4).map(|i| [2.0 * a[i][0] - z[i][0], 2.0 * a[i][1] - z[i][1]]));
                outside_box(&b, &pts)
            });
            Some((side_px(&a), outside_box(&b, &a), predicted))
        })
        .collect()
}

/// Flies with and without tracking, prints the comparison and the pad's motion, asserts what
/// holds by construction.
fn check(cfg: &SimLandConfig, seed: u64) -> Comparison {
    let (w, h) = (cfg.camera.width_px as usize, cfg.camera.height_px as usize);
    let (on, off) = flights(cfg, seed);
    let c = compare(&on, &off, w, h);
    let ws_on = window_stats(&on.rows);
    let ws_off = window_stats(&off.rows);
    eprintln!(
        "seed {seed}: {} frames, detections identical on {}, first precondition break {:?}, first difference {:?}; \
         tracking: {} of {} imaged frames whole, mean exposed fraction {:.4}; summaries equal: {}",
        c.frames,
        c.identical_detections,
        c.first_precondition_break,
        c.first_difference,
        ws_on.whole_frames,
        ws_on.frames_with_image,
        ws_on.mean_exposed_fraction,
        on.summary == off.summary
    );
    let motion = pad_motion(&off.rows);
    for (lo, hi) in [(0.0, 30.0), (30.0, 100.0), (100.0, f64::INFINITY)] {
        let m: Vec<&(f64, f64, Option<f64>)> = motion.iter().filter(|(s, _, _)| *s >= lo && *s < hi).collect();
        let max = m.iter().map(|(_, d, _)| *d).fold(0.0, f64::max);
        let excess = m.iter().map(|(s, d, _)| d - motion_allowance_px(*s)).fold(f64::NEG_INFINITY, f64::max);
        let pred: Vec<(f64, f64)> = m.iter().filter_map(|(s, _, p)| p.map(|p| (*s, p))).collect();
        let pred_max = pred.iter().map(|(_, p)| *p).fold(0.0, f64::max);
        let pred_excess = pred.iter().map(|(s, p)| p - prediction_allowance_px(*s)).fold(f64::NEG_INFINITY, f64::max);
        eprintln!(
            "  pad side {lo}..{hi} px: {} frame pairs, largest motion {max:.1} px (excess over the motion allowance \
             {excess:.1} px); {} with a prediction, largest miss {pred_max:.1} px (excess over the prediction \
             allowance {pred_excess:.1} px)",
            m.len(),
            pred.len()
        );
    }
    // the whole-frame flight exposes whole frames only
    assert_eq!(ws_off.whole_frames, ws_off.frames_with_image);
    // not vacuous: the tracking flight did window, and saw the pad
    assert!(ws_on.frames_with_image > ws_on.whole_frames && ws_on.mean_exposed_fraction < 0.5, "{ws_on:?}");
    assert!(off.summary.detections > 0);
    // every windowed frame's pad lies in its window (the window was where the pad was)
    for r in &on.rows {
        if let (Some(win), Some(c)) = (r.roi, r.target_corners_px) {
            assert!(c.iter().all(|p| win.contains(p[0].round() as usize, p[1].round() as usize)), "{c:?} {win:?}");
        }
    }
    match c.first_precondition_break {
        None => {
            assert_eq!(c.first_difference, None, "identical by construction");
            assert_eq!(on.summary, off.summary);
        }
        Some(k) => {
            // identical up to the first frame whose precondition breaks
            assert!(c.first_difference.is_none_or(|d| d >= k), "{:?} before {k}", c.first_difference);
        }
    }
    c
}

/// A cheaper world than the default: 320×240 (same 95° field of view), start 8 m up, the default
/// motion blur and sensor.
const HALF: &str = r#"
[camera]
width_px = 320
height_px = 240
[landing]
start_ned_m = [3.0, 3.0, -8.0]
max_duration_s = 120.0
"#;

#[test]
fn tracking_window_changes_the_cost_not_the_flight() {
    let cfg = SimLandConfig::from_toml_str(HALF, "test").unwrap();
    let c = check(&cfg, 3);
    // the precondition held on this flight (measured; if a change of the window rule or the
    // flight breaks it, the test still checks identity up to the break, and says so here)
    assert_eq!(c.first_precondition_break, None, "the pad moved farther than the allowance");
    assert_eq!(c.identical_detections, c.frames);
}

/// The default seed-1 `sim land` (640×480 from 20 m), tracking on vs off; expensive (two full
/// flights): run with `cargo test --release -p touchdown --test sim_land_tracking -- --ignored`.
#[test]
#[ignore]
fn default_seed_1_flight_with_and_without_tracking() {
    check(&SimLandConfig::default(), 1);
}

/// Measurement, not a check: the helipad's corners on every frame of the default flights (seeds
/// 1-5, exponential and linear descent, tracking on: the same flights as with whole frames while
/// the precondition holds, see above), printed to stderr as
/// `corners SEED DESCENT FRAME IMAGED x0 y0 x1 y1 x2 y2 x3 y3` (NaN: no pad) for the analysis of
/// the motion allowance in ARCHITECTURE.md "Tracking window". Expensive: run with
/// `cargo test --release -p touchdown --test sim_land_tracking -- --ignored --nocapture pad_corners`.
#[test]
#[ignore]
fn pad_corners_of_the_default_flights() {
    use rayon::prelude::*;
    use touchdown_landing::strategy::Descent;
    let jobs: Vec<(u64, Descent)> = (1..=5).flat_map(|s| [(s, Descent::Exp), (s, Descent::Linear)]).collect();
    let out: Vec<String> = jobs
        .par_iter()
        .map(|&(seed, descent)| {
            let mut cfg = SimLandConfig::default();
            cfg.landing.strategy.descent = descent;
            cfg.landing.roi_tracking = true;
            let opts = FlightOptions { seed, correction: None, gps_baseline: false, annotate_frames: 0 };
            let r = fly(&cfg, &opts, &mut |_, _, _| {}).unwrap();
            let ws = window_stats(&r.rows);
            let mut s = format!(
                "flight {seed} {} frames {} imaged {} whole {} exposed {:.4} detections {} error {:?}\n",
                descent.name(),
                r.rows.len(),
                ws.frames_with_image,
                ws.whole_frames,
                ws.mean_exposed_fraction,
                r.summary.detections,
                r.summary.touchdown_error_m
            );
            for (k, row) in r.rows.iter().enumerate() {
                let c = row.target_corners_px.unwrap_or([[f64::NAN; 2]; 4]);
                let flat: Vec<String> = c.iter().flatten().map(|v| format!("{v:.3}")).collect();
                s += &format!(
                    "corners {seed} {} {k} {} {}\n",
                    descent.name(),
                    u8::from(row.image_px > 0),
                    flat.join(" ")
                );
            }
            s
        })
        .collect();
    for s in out {
        eprint!("{s}");
    }
}
