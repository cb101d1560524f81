//! Chessboard detection: OpenCV's sample photos, synthetic boards with known truth, the
//! Udacity photos (partly visible boards), image degradations, rotations and bad input.
//! Fixtures: tools/fixtures/calibration.py → tests/data/chessboard/.
#![allow(clippy::expect_used, clippy::unwrap_used)]

mod chessboard_common;
use chessboard_common::*;
use touchdown_core::image::GrayImage;
use touchdown_vision::chessboard::{ChessboardError, find_chessboard};

fn max_dist(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1])).fold(0.0, f64::max)
}

/// Every corner of every left/right photo within 0.1 px of OpenCV's
/// `findChessboardCorners` + `cornerSubPix(winSize (5, 5))`, in OpenCV's order.
/// Why 0.1 px: both refine with the same criterion (gradient orthogonality, 11×11 window,
/// Gaussian weights) and converge to the same saddle; what is left is JPEG decoder rounding
/// (libjpeg vs the `image` crate) and the stopping rule, far below 0.1 px. A wrong order or a
/// wrong corner is off by a whole square (≈ 20–50 px).
#[test]
fn real_photos_match_opencv_within_a_tenth_of_a_pixel() {
    let fx = json("opencv_real.json");
    let images = fx["images"].as_object().expect("images");
    let mut worst = 0.0f64;
    let mut missing = Vec::new();
    let mut n = 0;
    for (name, v) in images {
        if !(name.starts_with("left/") || name.starts_with("right/")) {
            continue;
        }
        let img = load(&format!("real/{name}"));
        let Some(ours) = find_chessboard(&img, 9, 6).expect("valid call") else {
            missing.push(name.clone());
            continue;
        };
        let w = max_dist(&ours, &points(&v["corners"]));
        eprintln!("{name}: max |ours − OpenCV| = {w:.4} px");
        worst = worst.max(w);
        n += 1;
    }
    assert!(missing.is_empty(), "boards not found in {missing:?}");
    assert_eq!(n, 26, "13 left + 13 right photos");
    assert!(worst < 0.1, "worst corner differs from OpenCV by {worst} px");
}

/// Udacity's phone photos (1280×720, strong barrel distortion): where OpenCV finds the board we
/// find it and agree within 0.15 px (these are colour JPEGs: chroma upsampling differs between
/// libjpeg and the `image` crate, which moves grey levels by a few units near edges); where the
/// board is cut by the image border (calibration1, 4, 5) both reject it.
#[test]
fn partly_visible_boards_are_rejected_full_ones_match_opencv() {
    let fx = json("opencv_real.json");
    for (name, v) in fx["images"].as_object().expect("images") {
        if !name.starts_with("udacity/") {
            continue;
        }
        let ours = find_chessboard(&load(&format!("real/{name}")), 9, 6).expect("valid call");
        let found = v["found"].as_bool().expect("found");
        assert_eq!(ours.is_some(), found, "{name}: ours found {} OpenCV found {found}", ours.is_some());
        if let Some(ours) = ours {
            let w = max_dist(&ours, &points(&v["corners"]));
            eprintln!("{name}: max |ours − OpenCV| = {w:.4} px");
            assert!(w < 0.15, "{name}: {w} px from OpenCV");
        }
    }
}

/// One synthetic view: the image, its true corners, and OpenCV's detection (`None`: OpenCV found no board).
type SyntheticView = (GrayImage, Vec<[f64; 2]>, Option<Vec<[f64; 2]>>);

struct Synthetic {
    cols: usize,
    rows: usize,
    views: Vec<SyntheticView>,
}

fn synthetic(set: &str) -> Synthetic {
    let fx = json(&format!("synthetic_{set}.json"));
    let cols = fx["pattern"][0].as_u64().expect("cols") as usize;
    let rows = fx["pattern"][1].as_u64().expect("rows") as usize;
    let views = fx["views"]
        .as_array()
        .expect("views")
        .iter()
        .map(|v| {
            let cv = if v["opencv_corners"].is_null() { None } else { Some(points(&v["opencv_corners"])) };
            (load(v["image"].as_str().expect("image")), points(&v["truth_corners"]), cv)
        })
        .collect();
    Synthetic { cols, rows, views }
}

/// Rendered views (4×4 supersampled, blurred, unevenly lit) through the paper's Table 2 camera
/// (8×5 board) and a strongly distorted one (9×6): every board found, in truth's order, every
/// corner within 0.3 px of the exact projection, and within 0.02 px of OpenCV's on the same image
/// unless our refinement window was shrunk (squares under 10 px, where OpenCV's fixed 11×11 window
/// reaches the neighbouring corners) — then ours must be the nearer to the truth.
/// Why 0.3 px: the refined saddle of an area-sampled, blurred image is pulled by the curvature of
/// the projected edges (perspective and distortion) inside the 11×11 window; OpenCV's corners show
/// the same bias (≤ 0.26 px on these views). Why 0.02 px: same criterion on the same lossless
/// image; only the stopping rule differs.
#[test]
fn synthetic_boards_found_in_order_near_truth_and_opencv() {
    for set in ["table2", "barrel"] {
        let s = synthetic(set);
        for (k, (img, truth, cv)) in s.views.iter().enumerate() {
            let ours = find_chessboard(img, s.cols, s.rows)
                .expect("valid call")
                .unwrap_or_else(|| panic!("{set} view {k}: not found"));
            let e = max_dist(&ours, truth);
            assert!(e < 0.3, "{set} view {k}: {e} px from truth");
            if let Some(cv) = cv {
                let d = max_dist(&ours, cv);
                eprintln!(
                    "{set} view {k}: {e:.3} px from truth (OpenCV {:.3}), {d:.3} px from OpenCV",
                    max_dist(cv, truth)
                );
                let e_cv = max_dist(cv, truth);
                assert!(d < 0.02 || e < e_cv, "{set} view {k}: {d} px from OpenCV and not nearer the truth");
            }
        }
    }
}

fn rotate180(img: &GrayImage) -> GrayImage {
    let mut d = img.data().to_vec();
    d.reverse();
    GrayImage::from_vec(img.width(), img.height(), d).expect("same size")
}

fn rotate90_cw(img: &GrayImage) -> GrayImage {
    let (w, h) = (img.width(), img.height());
    let mut out = GrayImage::new(h, w, 0);
    for y in 0..h {
        for x in 0..w {
            // (x, y) → (h − 1 − y, x)
            out.set(h - 1 - y, x, img.get(x, y).unwrap_or(0));
        }
    }
    out
}

/// OpenCV's order for boards with one odd and one even count (9×6, the paper's 8×5) is fixed by
/// the board's colours: rotating the image by 90° or 180° must give the same physical corners in
/// the same order (the fixture script checked OpenCV does this at every 10° step).
#[test]
fn order_follows_the_board_not_the_image_axes() {
    let img = load("real/left/left01.jpg");
    let base = find_chessboard(&img, 9, 6).expect("valid").expect("found");
    let (w, h) = (img.width() as f64, img.height() as f64);
    let r180 = find_chessboard(&rotate180(&img), 9, 6).expect("valid").expect("found");
    let back: Vec<[f64; 2]> = r180.iter().map(|p| [w - 1.0 - p[0], h - 1.0 - p[1]]).collect();
    assert!(max_dist(&base, &back) < 0.01, "180°: {}", max_dist(&base, &back));
    let r90 = find_chessboard(&rotate90_cw(&img), 9, 6).expect("valid").expect("found");
    // inverse of (x, y) → (h − 1 − y, x) is (x', y') → (y', h − 1 − x')
    let back: Vec<[f64; 2]> = r90.iter().map(|p| [p[1], h - 1.0 - p[0]]).collect();
    // 0.01 px: a rotation by 90° permutes the pixel grid exactly, only summation order differs
    assert!(max_dist(&base, &back) < 0.01, "90°: {}", max_dist(&base, &back));
    // rows always advance clockwise on screen
    for c in [&base, &r90, &r180] {
        let (u, v) = ([c[1][0] - c[0][0], c[1][1] - c[0][1]], [c[9][0] - c[0][0], c[9][1] - c[0][1]]);
        assert!(u[0] * v[1] - u[1] * v[0] > 0.0);
    }
}

/// Deterministic pseudo-random noise (a 64-bit LCG; the test needs no RNG crate).
fn add_noise(img: &GrayImage, sigma: f64, seed: u64) -> GrayImage {
    let mut s = seed;
    let mut next = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((s >> 11) as f64) / ((1u64 << 53) as f64)
    };
    let data = img
        .data()
        .iter()
        .map(|&p| {
            // sum of 12 uniforms − 6 ≈ N(0, 1)
            let n: f64 = (0..12).map(|_| next()).sum::<f64>() - 6.0;
            (p as f64 + sigma * n).round().clamp(0.0, 255.0) as u8
        })
        .collect();
    GrayImage::from_vec(img.width(), img.height(), data).expect("same size")
}

fn box_blur(img: &GrayImage, r: usize, passes: usize) -> GrayImage {
    let (w, h) = (img.width(), img.height());
    let mut cur: Vec<f64> = img.data().iter().map(|&p| p as f64).collect();
    for _ in 0..passes {
        let mut tmp = vec![0.0; w * h];
        for y in 0..h {
            for x in 0..w {
                let (a, b) = (x.saturating_sub(r), (x + r).min(w - 1));
                tmp[y * w + x] = (a..=b).map(|xx| cur[y * w + xx]).sum::<f64>() / (b - a + 1) as f64;
            }
        }
        for y in 0..h {
            for x in 0..w {
                let (a, b) = (y.saturating_sub(r), (y + r).min(h - 1));
                cur[y * w + x] = (a..=b).map(|yy| tmp[yy * w + x]).sum::<f64>() / (b - a + 1) as f64;
            }
        }
    }
    GrayImage::from_vec(w, h, cur.iter().map(|v| v.round().clamp(0.0, 255.0) as u8).collect()).expect("size")
}

/// Noise (σ 6 grey levels), strong blur (three 5×5 box passes ≈ Gaussian σ 2.4 px) and a
/// light gradient that makes the dark squares on one side brighter than the white ones on the other:
/// the board is still found in order. Tolerances against truth: noise 0.5 px (σ 6 on edges of
/// contrast 200 over an 11×11 window gives ≈ 0.05 px rms; 0.5 px allows the worst of 40 corners
/// and the rendering bias of 0.3 px); blur 0.5 px (blur widens the edges; the saddle is unmoved
/// to first order, the curvature bias grows); light 0.3 px (as clean: the criterion is invariant
/// to a smooth gain).
#[test]
fn survives_noise_blur_and_uneven_light() {
    let s = synthetic("table2");
    let (img, truth, _) = &s.views[3];
    let noisy = add_noise(img, 6.0, 7);
    let c = find_chessboard(&noisy, s.cols, s.rows).expect("valid").expect("found with noise");
    assert!(max_dist(&c, truth) < 0.5, "noise: {}", max_dist(&c, truth));
    let blurred = box_blur(img, 2, 3);
    let c = find_chessboard(&blurred, s.cols, s.rows).expect("valid").expect("found with blur");
    assert!(max_dist(&c, truth) < 0.5, "blur: {}", max_dist(&c, truth));
    let (w, h) = (img.width(), img.height());
    let mut lit = img.clone();
    for y in 0..h {
        for x in 0..w {
            let gain = 0.15 + 1.2 * x as f64 / w as f64;
            let v = img.get(x, y).unwrap_or(0) as f64 * gain;
            lit.set(x, y, v.round().clamp(0.0, 255.0) as u8);
        }
    }
    let c = find_chessboard(&lit, s.cols, s.rows).expect("valid").expect("found with uneven light");
    assert!(max_dist(&c, truth) < 0.3, "light: {}", max_dist(&c, truth));
}

/// A pattern size that does not match the board is not found (a 9×6 board is neither an 8×5
/// board, which would be a guess at a sub-grid, nor a 10×6 one), and nothing is found in a
/// board-free image.
#[test]
fn wrong_pattern_or_no_board_is_not_found() {
    let img = load("real/left/left01.jpg");
    assert!(find_chessboard(&img, 8, 5).expect("valid").is_none());
    assert!(find_chessboard(&img, 10, 6).expect("valid").is_none());
    assert!(find_chessboard(&img, 6, 9).expect("valid").is_some(), "6×9 is the same board, other order");
    assert!(find_chessboard(&GrayImage::new(640, 480, 128), 9, 6).expect("valid").is_none());
    // tiny patterns are sub-grids of this board: rejected (and no panic on 2-wide grids)
    for (c, r) in [(2, 2), (3, 2), (2, 3)] {
        assert!(find_chessboard(&img, c, r).expect("valid").is_none(), "{c}×{r}");
    }
    let noise = add_noise(&GrayImage::new(320, 240, 128), 40.0, 3);
    assert!(find_chessboard(&noise, 9, 6).expect("valid").is_none());
}

#[test]
fn bad_arguments_are_errors() {
    let img = GrayImage::new(640, 480, 0);
    assert!(matches!(find_chessboard(&img, 1, 6), Err(ChessboardError::PatternTooSmall { .. })));
    assert!(matches!(find_chessboard(&GrayImage::new(8, 8, 0), 9, 6), Err(ChessboardError::ImageTooSmall { .. })));
}

/// Same image → bit-identical corners.
#[test]
fn deterministic() {
    let img = load("real/right/right07.jpg");
    let a = find_chessboard(&img, 9, 6).expect("valid");
    let b = find_chessboard(&img, 9, 6).expect("valid");
    assert_eq!(a, b);
}

/// OpenCV's corner order on boards of every parity (odd×odd 7×5 with black corner squares, even×even
/// 8×6, odd×even 9×6 / 6×9 / 5×4 with black or white corner squares), rotated in the image plane:
/// the same corners in the same order (0.05 px: flat synthetic boards, same refinement criterion).
/// Not covered: odd×odd boards with white corner squares, where OpenCV's start depends on its quad
/// order (documented in the module).
#[test]
fn order_matches_opencv_on_boards_of_every_parity() {
    let fx = json("opencv_order.json");
    for case in fx.as_array().expect("cases") {
        let name = case["image"].as_str().expect("image");
        let cols = case["cols"].as_u64().expect("cols") as usize;
        let rows = case["rows"].as_u64().expect("rows") as usize;
        let cv = points(&case["corners"]);
        let ours =
            find_chessboard(&load(name), cols, rows).expect("valid").unwrap_or_else(|| panic!("{name}: not found"));
        let d = max_dist(&ours, &cv);
        assert!(d < 0.05, "{name}: {d} px from OpenCV (first corner ours {:?}, OpenCV {:?})", ours[0], cv[0]);
    }
}
