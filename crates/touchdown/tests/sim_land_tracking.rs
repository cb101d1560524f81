//! The tracking window in closed loop: a landing flown with the camera exposing only the window
//! around the helipad against the same landing with whole frames.
//!
//! What holds by construction: the simulator's window is the whole frame's render inside it (pixel
//! for pixel) and `ArucoDetector::detect_in` is bit-identical to `detect` for a marker lying
//! `ROI_EXACT_MARGIN_PX` inside the window. So while the pad's motion between two frames keeps it
//! that far inside the window asked for (checked on the whole-frame flight with the front end's
//! own window rule), both flights see the same corners, make the same estimates and commands, and
//! fly the same trajectory, to the bit. The first frame that breaks the precondition may change
//! the flight; the tests find it on the whole-frame flight and assert identity up to it, and of
//! the whole flight when there is none.
#![allow(clippy::unwrap_used)]

use touchdown::cmd::sim_land::{FlightOptions, FlightResult, FlightRow, fly, window_stats};
use touchdown::config::SimLandConfig;
use touchdown_core::image::PixelRect;
use touchdown_landing::front::motion_allowance_px;
use touchdown_vision::detect::ROI_EXACT_MARGIN_PX;

/// The longest side (px) of a marker's image.
fn side_px(c: &[[f64; 2]; 4]) -> f64 {
    (0..4).map(|k| (c[k][0] - c[(k + 1) % 4][0]).hypot(c[k][1] - c[(k + 1) % 4][1])).fold(0.0, f64::max)
}

/// The window the front end asks for after seeing the pad at `c` (its rule, restated).
fn window_after(c: &[[f64; 2]; 4], w: usize, h: usize) -> PixelRect {
    PixelRect::around_points(c, ROI_EXACT_MARGIN_PX as f64 + motion_allowance_px(side_px(c)), w, h)
}

/// Per frame of a whole-frame flight: whether the tracking flight's detection of that frame is
/// exact by construction (no window asked for, or the pad lies `ROI_EXACT_MARGIN_PX` inside it).
fn exact_by_construction(rows: &[FlightRow], w: usize, h: usize) -> Vec<bool> {
    let mut out = Vec::with_capacity(rows.len());
    let mut prev: Option<[[f64; 2]; 4]> = None;
    for r in rows {
        let ok = match (prev, r.target_corners_px) {
            // no window asked (pad not seen on the previous frame): the whole image is searched
            (None, _) => true,
            (Some(p), Some(c)) => {
                let asked = window_after(&p, w, h);
                // a window as large as the image is no window
                asked == PixelRect::full(w, h)
                    || asked.contains_rect(&PixelRect::around_points(&c, ROI_EXACT_MARGIN_PX as f64, w, h))
            }
            // the pad vanished from the whole frame: whether it was inside the window cannot be
            // told; the window holds nothing the whole image did not show only if the pad is gone
            // (a marker found in a window is found in the whole image, the window's pixels being
            // the whole image's), so the tracking flight sees nothing too
            (Some(_), None) => true,
        };
        out.push(ok);
        prev = if r.image_px > 0 { r.target_corners_px } else { None };
    }
    out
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
    let exact = exact_by_construction(&off.rows, w, h);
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

/// The pad's image motion between consecutive frames of `rows` (both with the pad): the largest
/// corner displacement along x or y (the window is a rectangle), px, with the pad's side (px) on
/// the first of the two frames.
fn pad_motion(rows: &[FlightRow]) -> Vec<(f64, f64)> {
    rows.windows(2)
        .filter_map(|p| {
            let (a, b) = (p[0].target_corners_px?, p[1].target_corners_px?);
            let d = (0..4).map(|k| (a[k][0] - b[k][0]).abs().max((a[k][1] - b[k][1]).abs())).fold(0.0, f64::max);
            Some((d, side_px(&a)))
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
        let m: Vec<&(f64, f64)> = motion.iter().filter(|(_, s)| *s >= lo && *s < hi).collect();
        let max = m.iter().map(|(d, _)| *d).fold(0.0, f64::max);
        let excess = m.iter().map(|(d, s)| d - motion_allowance_px(*s)).fold(f64::NEG_INFINITY, f64::max);
        eprintln!(
            "  pad side {lo}..{hi} px: {} frame pairs, largest motion {max:.1} px, largest excess over the allowance {excess:.1} px",
            m.len()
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
