//! Detector on synthetic images: markers rendered with marker.rs (identical to OpenCV's
//! generateImageMarker), warped by known homographies with supersampling, so the true corners
//! are exact. Tolerances are stated with their reason at each assertion.

// helpers outside #[test] functions: a failed expectation is the test (or bench) failing
#![allow(clippy::expect_used)]

mod detect_support;

use detect_support::*;
use touchdown_core::image::GrayImage;
use touchdown_vision::detect::{ArucoDetector, CornerRefinement, DetectError, DetectorParams, Rejection};
use touchdown_vision::dictionary::Dictionary;

fn dict() -> &'static Dictionary {
    Dictionary::predefined("5x5_1000").expect("dictionary")
}

fn detect_one(img: &GrayImage, d: &Dictionary) -> Vec<touchdown_vision::detect::DetectedMarker> {
    let mut det = ArucoDetector::new(d, DetectorParams::default()).expect("detector");
    det.detect(img).expect("detect").to_vec()
}

#[test]
fn exact_corners_across_sizes_and_all_four_orientations() {
    let d = dict();
    // (side px, max corner error px). Unblurred, noise-free renders: ≥ 40 px sides measured
    // ≤ 0.02 px, so 0.05 (the target) leaves margin; below, cells are < 4 px and the
    // plateau levels read ±1 px from the edge include the neighbouring cell: 0.3 px.
    for (side, tol) in [(16.0, 0.3), (24.0, 0.3), (40.0, 0.05), (90.0, 0.05), (200.0, 0.05)] {
        for quarter in 0..4 {
            let angle = 0.21 + quarter as f64 * std::f64::consts::FRAC_PI_2;
            let truth = square_corners(200.3, 160.6, side, angle, 0.0, 500.0);
            let img = render(d, 68, truth, (400, 320), 1.0, Background::Texture(3), 4);
            let found = detect_one(&img, d);
            assert_eq!(found.len(), 1, "side {side} quarter {quarter}: {found:?}");
            assert_eq!(found[0].id, 68);
            assert!(found[0].refined, "side {side}");
            let e = max_corner_error(&found[0].corners_px, &truth);
            assert!(e < tol, "side {side} quarter {quarter}: corner error {e:.4} px ≥ {tol}");
        }
    }
}

#[test]
fn steep_tilt_sixty_degrees() {
    let d = dict();
    let truth = square_corners(160.0, 120.0, 110.0, 0.4, 60f64.to_radians(), 400.0);
    let img = render(d, 7, truth, (320, 240), 1.0, Background::Flat(120), 4);
    let found = detect_one(&img, d);
    assert_eq!(found.iter().map(|m| m.id).collect::<Vec<_>>(), vec![7]);
    // foreshortened to cells of ≈7×4 px; straight edges still fit exactly: 0.05 px
    let e = max_corner_error(&found[0].corners_px, &truth);
    assert!(e < 0.05, "corner error {e:.4}");
}

#[test]
fn blur_noise_and_gradient() {
    let d = dict();
    let truth = square_corners(160.0, 120.0, 70.0, -0.5, 0.5, 500.0);
    let mut img = render(d, 123, truth, (320, 240), 1.0, Background::Texture(8), 3);
    // illumination gradient: ×0.55 on the left to ×1.0 on the right
    for y in 0..240 {
        for x in 0..320 {
            let v = img.get(x, y).unwrap_or(0) as f64 * (0.55 + 0.45 * x as f64 / 319.0);
            img.set(x, y, v.round() as u8);
        }
    }
    let mut img = blur(&img, 1.5);
    add_noise(&mut img, 8.0, 4);
    let found = detect_one(&img, d);
    assert_eq!(found.iter().map(|m| m.id).collect::<Vec<_>>(), vec![123]);
    // σ = 1.5 px blur and σ = 8 noise: ±0.25 px per corner (OpenCV SUBPIX is ≈0.5 px here)
    let e = max_corner_error(&found[0].corners_px, &truth);
    assert!(e < 0.25, "corner error {e:.4}");
}

#[test]
fn smallest_marker_twelve_pixels() {
    let d = dict();
    let truth = square_corners(60.0, 50.0, 12.5, 0.1, 0.0, 500.0);
    let img = render(d, 68, truth, (120, 100), 1.0, Background::Flat(150), 4);
    let found = detect_one(&img, d);
    assert_eq!(found.iter().map(|m| m.id).collect::<Vec<_>>(), vec![68]);
    // 1.8-px cells: 0.4 px
    assert!(max_corner_error(&found[0].corners_px, &truth) < 0.4);
}

#[test]
fn other_dictionaries_do_not_cross_detect() {
    let d4 = Dictionary::predefined("4x4_50").expect("dict");
    let truth = square_corners(80.0, 60.0, 60.0, 0.3, 0.2, 500.0);
    let img = render(d4, 3, truth, (160, 120), 1.0, Background::Flat(140), 3);
    assert_eq!(detect_one(&img, d4).iter().map(|m| m.id).collect::<Vec<_>>(), vec![3]);
    assert!(detect_one(&img, dict()).is_empty(), "a 4x4 marker is not a 5x5 one");
}

#[test]
fn marker_free_clutter_gives_nothing_and_rejections_are_reported() {
    let d = dict();
    let mut det =
        ArucoDetector::new(d, DetectorParams { report_rejected: true, ..Default::default() }).expect("detector");
    for seed in 0..4 {
        let mut img = render(
            d,
            0,
            square_corners(-500.0, -500.0, 10.0, 0.0, 0.0, 500.0),
            (320, 240),
            0.0,
            Background::Texture(100 + seed),
            1,
        );
        // a marker-like black square with a white frame and random cells: not a code
        let mut r = touchdown_core::rng::Rng::new(seed);
        for y in 0..40 {
            for x in 0..40 {
                let (cx, cy) = (x / 8, y / 8);
                let black = cx == 0 || cy == 0 || cx == 4 || cy == 4 || (r.below(2) == 0);
                img.set(100 + x, 100 + y, if black { 20 } else { 235 });
            }
        }
        for k in 0..48 {
            img.set(92 + k, 92, 250);
            img.set(92 + k, 147, 250);
            img.set(92, 92 + k, 250);
            img.set(147, 92 + k, 250);
        }
        add_noise(&mut img, 5.0, seed);
        let found = det.detect(&img).expect("detect");
        assert!(found.is_empty(), "seed {seed}: false positive {found:?}");
    }
    assert!(det.rejected().iter().any(|r| matches!(r.reason, Rejection::UnknownCode | Rejection::Border { .. })));
}

#[test]
fn deterministic_and_refinement_can_be_turned_off() {
    let d = dict();
    let truth = square_corners(160.0, 120.0, 80.0, 1.0, 0.3, 500.0);
    let img = render(d, 500, truth, (320, 240), 1.0, Background::Texture(2), 2);
    let a = detect_one(&img, d);
    let b = detect_one(&img, d);
    assert_eq!(a, b);
    let mut det = ArucoDetector::new(d, DetectorParams::default()).expect("detector");
    let c1 = det.detect(&img).expect("detect").to_vec();
    let c2 = det.detect(&img).expect("detect").to_vec();
    assert_eq!(c1, a);
    assert_eq!(c2, a, "a reused detector gives bit-identical output");
    let mut plain =
        ArucoDetector::new(d, DetectorParams { corner_refinement: CornerRefinement::None, ..Default::default() })
            .expect("detector");
    let p = plain.detect(&img).expect("detect").to_vec();
    assert_eq!(p.len(), 1);
    assert!(!p[0].refined);
    assert!(p[0].corners_px.iter().flatten().all(|v| v.fract() == 0.0), "integer contour corners");
    // unrefined corners sit on the border pixels, ≈0.5–1 px inside: refinement must do better
    assert!(max_corner_error(&a[0].corners_px, &truth) < max_corner_error(&p[0].corners_px, &truth));
}

#[test]
fn degenerate_images_and_parameters() {
    let d = dict();
    let mut det = ArucoDetector::new(d, DetectorParams::default()).expect("detector");
    for (w, h) in [(0, 0), (1, 1), (0, 10), (7, 7), (1, 1000)] {
        assert!(det.detect(&GrayImage::new(w, h, 0)).expect("tiny image is fine").is_empty(), "{w}×{h}");
    }
    assert!(det.detect(&GrayImage::new(64, 64, 255)).expect("uniform").is_empty());
    let mut small = ArucoDetector::new(d, DetectorParams { max_image_pixels: 100, ..Default::default() }).expect("d");
    assert!(matches!(small.detect(&GrayImage::new(11, 10, 0)), Err(DetectError::ImageTooLarge { .. })));
    for bad in [
        DetectorParams { adaptive_thresh_win_size_min: 1, ..Default::default() },
        DetectorParams { adaptive_thresh_win_size_max: 1001, ..Default::default() },
        DetectorParams { adaptive_thresh_win_size_step: 0, ..Default::default() },
        DetectorParams { adaptive_thresh_constant: f64::NAN, ..Default::default() },
        DetectorParams { min_marker_perimeter_rate: -1.0, ..Default::default() },
        DetectorParams { error_correction_rate: 1.5, ..Default::default() },
        DetectorParams { perspective_remove_pixel_per_cell: 0, ..Default::default() },
    ] {
        assert!(matches!(ArucoDetector::new(d, bad), Err(DetectError::InvalidParam { .. })));
    }
}

/// Soft-decision correction: a marker with one inner cell painted clearly in the other colour
/// is another pattern (rejected by default, accepted with OpenCV's hard decision), while the same
/// cell painted an ambiguous grey is corrected as a bit error.
#[test]
fn clear_wrong_cell_is_not_corrected_but_ambiguous_cell_is() {
    let d = dict();
    let id = 68;
    // fronto-parallel, corners on pixel edges: cell (r, c) of the 7×7 grid covers pixels
    // 45 + 10c ..= 54 + 10c, 35 + 10r ..= 44 + 10r
    let truth = square_corners(79.5, 69.5, 70.0, 0.0, 0.0, 500.0);
    let base = render(d, id, truth, (160, 140), 1.0, Background::Flat(150), 4);
    let code = d.code(id).expect("code");
    let white = (code >> 24) & 1 == 1; // inner cell (0, 0) = grid cell (1, 1), the MSB
    let paint = |v: u8| {
        let mut img = base.clone();
        for y in 45..55 {
            for x in 55..65 {
                img.set(x, y, v);
            }
        }
        img
    };
    let clear = paint(if white { 0 } else { 255 });
    let find = |img: &GrayImage, params: DetectorParams| {
        let mut det = ArucoDetector::new(d, params).expect("detector");
        det.detect(img).expect("detect").iter().map(|m| (m.id, m.hamming)).collect::<Vec<_>>()
    };
    assert_eq!(find(&base, DetectorParams::default()), vec![(id, 0)]);
    assert!(find(&clear, DetectorParams::default()).is_empty(), "a clear wrong cell must not be corrected");
    let hard = DetectorParams { max_corrected_cell_margin: 0.5, ..Default::default() };
    assert_eq!(find(&clear, hard), vec![(id, 1)], "OpenCV's hard decision corrects it");
    // a grey 5 % of the contrast from the midpoint: genuinely ambiguous, whichever side it falls
    let ambiguous = paint(if white { 115 } else { 140 });
    let found = find(&ambiguous, DetectorParams::default());
    assert_eq!(found.iter().map(|m| m.0).collect::<Vec<_>>(), vec![id], "{found:?}");
}

/// Detection in a window holding `DetectorParams::roi_exact_margin_px` around the marker equals
/// detection on the whole image to the bit, for the default parameters and two other sets
/// (OpenCV's threshold windows 3..=23, whose threshold term is larger; a refinement bounded to
/// 1 px moves, whose margin is smaller); only the window's pixels are kept (everything else is
/// zero, an unexposed sensor). Also measured: the smallest margin that is exact in every scene,
/// to show what the bound covers.
#[test]
fn detection_in_a_window_equals_the_whole_image_to_the_bit() {
    use touchdown_core::image::PixelRect;
    use touchdown_vision::detect::{ROI_EXACT_MARGIN_PX, RefineParams};
    let d = dict();
    let opencv_windows =
        DetectorParams { adaptive_thresh_win_size_min: 3, adaptive_thresh_win_size_max: 23, ..Default::default() };
    let short_moves =
        DetectorParams { refine: RefineParams { max_move_px: 1.0, ..Default::default() }, ..Default::default() };
    let sets =
        [("default", DetectorParams::default()), ("opencv windows", opencv_windows), ("1 px moves", short_moves)];
    // (threshold term, refinement term) by hand from the doc of roi_exact_margin_px:
    // default: max(7/2 + 3, 5 + (4 + 4) + 0.5 → 14) = 14; OpenCV windows: max(23/2 + 3 = 14, 14);
    // 1 px moves: max(6, 5 + (1 + 1) + 0.5 → 8) = 8
    let expected = [14, 14, 8];
    let cases = [
        (square_corners(200.3, 160.6, 14.0, 0.3, 0.2, 500.0), Background::Texture(3), 0.0, 0.0),
        (square_corners(150.2, 140.7, 40.0, 1.1, 0.5, 500.0), Background::Texture(5), 1.2, 6.0),
        (square_corners(210.9, 150.1, 120.0, -0.4, 0.9, 400.0), Background::Flat(90), 0.7, 3.0),
        // touching the image's edge: the window is clipped to the image
        (square_corners(60.0, 50.0, 60.0, 0.2, 0.0, 500.0), Background::Texture(7), 0.0, 2.0),
        // a light background behind a one-cell quiet zone: the edge pixels' threshold boxes reach
        // it, so a large threshold window needs a wider margin
        (square_corners(180.7, 140.3, 24.0, 0.0, 0.0, 500.0), Background::Flat(200), 0.5, 2.0),
    ];
    // the threshold term follows the window sequence min | 1, + step, … ≤ max
    assert_eq!(DetectorParams::default().largest_threshold_window_px(), Some(7));
    assert_eq!(sets[1].1.largest_threshold_window_px(), Some(23));
    let uneven = DetectorParams { adaptive_thresh_win_size_max: 20, ..sets[1].1.clone() };
    assert_eq!(uneven.largest_threshold_window_px(), Some(13));
    let even =
        DetectorParams { adaptive_thresh_win_size_min: 8, adaptive_thresh_win_size_max: 8, ..Default::default() };
    assert_eq!(even.largest_threshold_window_px(), None, "9 > 8: no window runs");
    let mut smallest_exact = Vec::new();
    for ((name, params), expected) in sets.into_iter().zip(expected) {
        let margin = params.roi_exact_margin_px();
        assert_eq!(margin, expected, "{name}");
        assert!(margin <= ROI_EXACT_MARGIN_PX, "{name}: the constant bounds the margin of these sets");
        let mut det = ArucoDetector::new(d, params).expect("detector");
        // per scene, the smallest margin from which every margin up to the bound is exact
        let mut smallest = 0;
        for (k, (truth, bg, sigma, noise)) in cases.into_iter().enumerate() {
            let mut img = blur(&render(d, 68, truth, (400, 320), 1.0, bg, 3), sigma);
            add_noise(&mut img, noise, k as u64);
            let whole = det.detect(&img).expect("detect").to_vec();
            assert_eq!(whole.len(), 1, "{name} case {k}: {whole:?}");
            let mut exact_from = margin + 1;
            for m in (0..=margin).rev() {
                let roi = PixelRect::around_points(&whole[0].corners_px, m as f64, 400, 320);
                // only the window's pixels may be read: everything outside is wiped
                let mut windowed = GrayImage::new(400, 320, 0);
                for y in roi.y0..roi.y1() {
                    for x in roi.x0..roi.x1() {
                        windowed.set(x, y, img.get(x, y).unwrap_or(0));
                    }
                }
                let inside = det.detect_in(&windowed, roi).expect("detect_in").to_vec();
                if m == margin {
                    // bit-identical at the margin: the same pixels feed every stage (the claim)
                    assert_eq!(inside, whole, "{name} case {k}, window {roi:?}");
                    // a window that cuts the marker finds nothing (never a truncated marker)
                    let cut = PixelRect { width: roi.width / 2, ..roi };
                    assert!(det.detect_in(&windowed, cut).expect("detect_in").is_empty(), "{name} case {k}");
                }
                if inside != whole {
                    break;
                }
                exact_from = m;
            }
            smallest = smallest.max(exact_from);
        }
        eprintln!("{name}: margin {margin} px, smallest margin exact in every scene {smallest} px");
        smallest_exact.push(smallest);
    }
    // Not vacuous: a window of 2 px around the corners breaks identity in some scene with every
    // set (the refinement's plateau samples lie up to 2.5 px outside the edge), and OpenCV's
    // 23-px window needs more margin than the default 7-px one in these scenes (measured 6 vs
    // 3 px): the threshold term is real. The rest of the bound (14 vs 3-6 px measured) is the
    // worst case of the corner moves the refinement accepts (up to 4 px for the final pass plus
    // 4 for the decode retry; a clean marker's corners move < 1 px) and of the edge halo; it is
    // not reached by these scenes, and a margin that relied on measured moves would not be a bound.
    assert!(smallest_exact.iter().all(|&s| s >= 3), "{smallest_exact:?}");
    assert!(smallest_exact[1] > smallest_exact[0], "{smallest_exact:?}");
}

/// Regression for issue 3's unblurred corner error (bench/aruco 0.054 px): an 8-bit sensor clips
/// the marker's white (gain, positive offset) or black (negative offset), the mid-level between
/// a clipped plateau and the other one is not the edge's, and every side moved by the same bias.
/// The border-width correction (refine.rs) measures that bias on the black border's inner edges
/// and removes it; without clipping it changes nothing.
#[test]
fn clipped_white_or_black_does_not_move_the_corners() {
    use touchdown_vision::detect::refine::{MarkerGrid, RefineParams, refine_corners, refine_corners_in_grid};
    let d = dict();
    let grid = MarkerGrid { cells: d.marker_size() + 2, border_cells: 1 };
    // (gain, offset, blur σ px): white clipped ×1.3 and +25, black clipped −25, and a blurred
    // clipped edge (blur before the clip, as in a camera)
    for (gain, offset, sigma) in [(1.3, 0.0, 0.0), (1.0, 25.0, 0.0), (1.0, -25.0, 0.0), (1.3, 0.0, 1.0)] {
        let (mut worst_plain, mut worst_fixed) = (0.0f64, 0.0f64);
        for (k, side) in [60.0, 90.0, 130.0].into_iter().enumerate() {
            let truth = square_corners(160.4, 121.7, side, 0.3 + 0.5 * k as f64, 0.3, 500.0);
            let img = render(d, 68 + k as u32, truth, (320, 240), 1.0, Background::Flat(150), 4);
            let mut img = if sigma > 0.0 { blur(&img, sigma) } else { img };
            for y in 0..240 {
                for x in 0..320 {
                    let v = img.get(x, y).unwrap_or(0) as f64 * gain + offset;
                    img.set(x, y, v.round().clamp(0.0, 255.0) as u8);
                }
            }
            let found = detect_one(&img, d);
            assert_eq!(found.len(), 1, "gain {gain} offset {offset} side {side}");
            let fixed = max_corner_error(&found[0].corners_px, &truth);
            // the same start corners refined without the layout (no correction)
            let start = truth.map(|c| [c[0].round(), c[1].round()]);
            let cell = side / grid.cells as f64;
            let mut pts = Vec::new();
            let p = RefineParams::default();
            let plain = refine_corners(&img, &start, cell, &p, &mut pts).expect("refined");
            let again = refine_corners_in_grid(&img, &start, Some(grid), cell, &p, &mut pts).expect("refined");
            worst_plain = worst_plain.max(max_corner_error(&plain, &truth));
            worst_fixed = worst_fixed.max(fixed).max(max_corner_error(&again, &truth));
        }
        eprintln!(
            "gain {gain} offset {offset} blur {sigma}: uncorrected {worst_plain:.4} corrected {worst_fixed:.4} px"
        );
        // the clipping moves the uncorrected corners by ≥ 0.05 px (the bias is ≈ 0.04–0.15 px per
        // edge here); corrected, the worst corner of the three markers is at most half that. Not
        // tighter: the correction is one bias per marker from a few white cells' inner edges,
        // whose points scatter by ±0.1 px on a tilted, clipped render (measured: ×1.3 gain 0.209
        // -> 0.074 px worst, 0.17/0.16 -> 0.025/0.022 px on the other two markers)
        assert!(
            worst_plain > 0.05,
            "gain {gain} offset {offset}: the test's clipping does not bias ({worst_plain:.4})"
        );
        assert!(
            worst_fixed < 0.5 * worst_plain,
            "gain {gain} offset {offset} blur {sigma}: corrected {worst_fixed:.4} px vs uncorrected {worst_plain:.4}"
        );
    }
}

/// Unclipped markers (levels well inside 0..255, or a noise-free render at exactly 0 and 255) are
/// refined as without the layout: the correction is not applied to a bias it cannot tell from
/// its own noise.
#[test]
fn unclipped_markers_are_not_corrected() {
    use touchdown_vision::detect::refine::{MarkerGrid, RefineParams, refine_corners, refine_corners_in_grid};
    let d = dict();
    let grid = MarkerGrid { cells: d.marker_size() + 2, border_cells: 1 };
    for (k, side) in [50.0, 90.0, 140.0].into_iter().enumerate() {
        let truth = square_corners(160.4, 121.7, side, 0.2 + 0.7 * k as f64, 0.2, 500.0);
        let img = render(d, 5 + k as u32, truth, (320, 240), 1.0, Background::Flat(180), 4);
        let start = truth.map(|c| [c[0].round(), c[1].round()]);
        let cell = side / grid.cells as f64;
        let mut pts = Vec::new();
        let p = RefineParams::default();
        let plain = refine_corners(&img, &start, cell, &p, &mut pts).expect("refined");
        let with = refine_corners_in_grid(&img, &start, Some(grid), cell, &p, &mut pts).expect("refined");
        assert_eq!(plain, with, "side {side}");
    }
}
