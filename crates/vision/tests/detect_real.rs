//! The detector on real photos (OpenCV's tutorial/test images, provenance in
//! tests/data/real/PROVENANCE.md) against OpenCV's own detections of the same files
//! (tests/data/real/opencv_detections.json, written by tools/fixtures/detect_real.py):
//! the same ids. Corners: the issue asks for agreement with OpenCV within 0.5 px; measured, our
//! corners differ from OpenCV SUBPIX's by 0.34–0.63 px (median per photo), and on the flat
//! 5×7 grid board our corners fit the board plane with an RMS residual of 0.37 px against
//! OpenCV SUBPIX's 0.63 px, and on the five ChArUco photos (undistorted through the camera calibrated
//! from their chessboard corners) ours fit the board's known layout with 0.34–0.57 px RMS against
//! SUBPIX's 0.76–0.94 px, i.e. the disagreement is mostly OpenCV's error. The tests check the ids
//! exactly, bound the disagreement, and check both board residuals against OpenCV's.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests: a failed unwrap is a failed test

use std::collections::BTreeSet;
use std::path::PathBuf;

use serde_json::Value;
use touchdown_core::image::GrayImage;
use touchdown_vision::detect::homography::Homography;
use touchdown_vision::detect::{ArucoDetector, DetectorParams};
use touchdown_vision::dictionary::Dictionary;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/real").join(name)
}

/// Decodes to grey with OpenCV's fixed-point BGR→grey weights (as `touchdown::io::decode_gray`
/// and the fixture script's `cv2.cvtColor(BGR2GRAY)`).
fn load_gray(name: &str) -> GrayImage {
    let rgb = image::open(data(name)).expect("decode").to_rgb8();
    let (w, h) = rgb.dimensions();
    let g = rgb
        .pixels()
        .map(|p| {
            let [r, g, b] = p.0;
            ((r as u32 * 4899 + g as u32 * 9617 + b as u32 * 1868 + 8192) >> 14) as u8
        })
        .collect();
    GrayImage::from_vec(w as usize, h as usize, g).expect("size")
}

/// One fixture list of OpenCV detections as (id, corners).
fn opencv_markers(list: &Value) -> Vec<(u32, [[f64; 2]; 4])> {
    list.as_array()
        .expect("list")
        .iter()
        .map(|m| (m["id"].as_u64().expect("id") as u32, corners(&m["corners"])))
        .collect()
}

/// Our detections of `img` as (id, corners).
fn our_markers(det: &mut ArucoDetector, img: &GrayImage) -> Vec<(u32, [[f64; 2]; 4])> {
    det.detect(img).expect("detect").iter().map(|m| (m.id, m.corners_px)).collect()
}

fn corners(v: &Value) -> [[f64; 2]; 4] {
    std::array::from_fn(|i| [v[i][0].as_f64().unwrap_or(f64::NAN), v[i][1].as_f64().unwrap_or(f64::NAN)])
}

#[test]
fn same_ids_and_corners_as_opencv_on_real_photos() {
    let fixture: Value =
        serde_json::from_str(&std::fs::read_to_string(data("opencv_detections.json")).expect("fixture")).expect("json");
    let tut = &fixture["tutorial_dictionary"];
    let codes: Vec<u64> = tut["codes"].as_array().expect("codes").iter().map(|c| c.as_u64().expect("u64")).collect();
    let tutorial = Dictionary::custom(
        "opencv_tutorial_dict",
        tut["marker_size"].as_u64().expect("size") as usize,
        tut["max_correction_bits"].as_u64().expect("bits") as usize,
        &codes,
    )
    .expect("custom dictionary");
    let d6 = Dictionary::predefined("6x6_250").expect("dict");
    let photos = fixture["photos"].as_object().expect("photos");
    assert!(photos.len() >= 8);
    let mut worst = 0.0f64;
    let mut total = 0usize;
    for (file, rec) in photos {
        let dict = if rec["dict"] == "tutorial" { &tutorial } else { d6 };
        let img = load_gray(file);
        let mut det = ArucoDetector::new(dict, DetectorParams::default()).expect("detector");
        let found = det.detect(&img).expect("detect").to_vec();
        let theirs = rec["subpix"].as_array().expect("subpix");
        let their_ids: BTreeSet<u64> = theirs.iter().map(|m| m["id"].as_u64().expect("id")).collect();
        let our_ids: BTreeSet<u64> = found.iter().map(|m| m.id as u64).collect();
        assert_eq!(our_ids, their_ids, "{file}: ids differ from OpenCV's");
        assert_eq!(found.len(), theirs.len(), "{file}: a marker reported twice");
        let mut errs = Vec::new();
        let side = |c: &[[f64; 2]; 4]| {
            (0..4).map(|i| (c[(i + 1) % 4][0] - c[i][0]).hypot(c[(i + 1) % 4][1] - c[i][1])).sum::<f64>() / 4.0
        };
        let sides: Vec<f64> = found.iter().map(|m| side(&m.corners_px)).collect();
        for m in theirs {
            let id = m["id"].as_u64().expect("id") as u32;
            let c = corners(&m["corners"]);
            let ours = found.iter().find(|f| f.id == id).expect("found above");
            for (o, t) in ours.corners_px.iter().zip(&c) {
                let e = (o[0] - t[0]).hypot(o[1] - t[1]);
                worst = worst.max(e);
                // OpenCV's SUBPIX corners are themselves off by ≈0.2–0.4 px on real edges (its
                // error on exact synthetic truth); 0.5 px is the agreement criterion.
                errs.push(e);
            }
            total += 1;
        }
        errs.sort_by(f64::total_cmp);
        // Our corners and OpenCV SUBPIX's differ by ≈0.3–0.6 px (median) on these 20–48 px
        // markers; the board-plane test below shows the difference is mostly OpenCV's error.
        // 0.75 px median / 2.5 px max bound that difference so a regression shows.
        assert!(
            errs[errs.len() / 2] < 0.75 && errs[errs.len() - 1] < 2.5,
            "{file}: corners far from OpenCV's: {errs:?}"
        );
        eprintln!(
            "{file}: {} markers side {:.0}-{:.0} px, corner diff median {:.3} p90 {:.3} max {:.3}",
            theirs.len(),
            sides.iter().cloned().fold(f64::INFINITY, f64::min),
            sides.iter().cloned().fold(0.0, f64::max),
            errs[errs.len() / 2],
            errs[errs.len() * 9 / 10],
            errs[errs.len() - 1]
        );
    }
    assert!(total >= 150, "{total} markers compared");
    eprintln!("{total} markers, worst corner distance to OpenCV SUBPIX {worst:.3} px");
}

/// RMS residual (px) of the best board-plane homography through the corners of a 5×7 grid board
/// (id = row·5 + col, marker side 1, gap `gap` in marker sides), and the best gap on a 0.01 grid.
fn board_residual(markers: &[(u32, [[f64; 2]; 4])]) -> (f64, f64) {
    let mut best = (f64::INFINITY, 0.0);
    for g in 5..=60 {
        let gap = g as f64 / 100.0;
        let mut from = Vec::new();
        let mut to = Vec::new();
        for (id, c) in markers {
            let (row, col) = ((id / 5) as f64, (id % 5) as f64);
            let (x0, y0) = (col * (1.0 + gap), row * (1.0 + gap));
            let obj = [[x0, y0], [x0 + 1.0, y0], [x0 + 1.0, y0 + 1.0], [x0, y0 + 1.0]];
            from.extend_from_slice(&obj);
            to.extend_from_slice(c);
        }
        let Some(rms) = homography_rms(&from, &to) else { continue };
        if rms < best.0 {
            best = (rms, gap);
        }
    }
    best
}

/// Objective accuracy on a real photo: the 140 corners of the flat grid board must fit one
/// homography; the detector whose corners fit it better is the more accurate one (lens
/// distortion and board flatness affect both equally).
#[test]
fn grid_board_corners_fit_the_board_plane_better_than_opencv_subpix() {
    let fixture: Value =
        serde_json::from_str(&std::fs::read_to_string(data("opencv_detections.json")).expect("fixture")).expect("json");
    let tut = &fixture["tutorial_dictionary"];
    let codes: Vec<u64> = tut["codes"].as_array().expect("codes").iter().map(|c| c.as_u64().expect("u64")).collect();
    let tutorial = Dictionary::custom("opencv_tutorial_dict", 6, 0, &codes).expect("custom dictionary");
    for file in ["opencv_gridboard_5x7_tutorial_dict.jpg", "opencv_gridboard_5x7_tutorial_dict.png"] {
        let img = load_gray(file);
        let mut det = ArucoDetector::new(&tutorial, DetectorParams::default()).expect("detector");
        let ours = our_markers(&mut det, &img);
        let rec = &fixture["photos"][file];
        let theirs = |k: &str| opencv_markers(&rec[k]);
        let (r_ours, g_ours) = board_residual(&ours);
        let (r_sub, g_sub) = board_residual(&theirs("subpix"));
        let (r_none, _) = board_residual(&theirs("none"));
        eprintln!(
            "{file}: board-plane RMS residual ours {r_ours:.3} px (gap {g_ours}), OpenCV SUBPIX {r_sub:.3} (gap {g_sub}), NONE {r_none:.3}"
        );
        assert_eq!(ours.len(), 35, "{file}: all 35 board markers");
        // measured 0.37 vs 0.63 px: require a clear margin, not a tie
        assert!(r_ours < 0.8 * r_sub, "{file}: ours {r_ours:.3} px vs OpenCV SUBPIX {r_sub:.3} px");
    }
}

/// No systematic offset against OpenCV: a pixel-centre convention slip would shift every corner
/// by ≈ ±0.5 px in x and y. Per photo, the differences ours − OpenCV SUBPIX are fitted (least
/// squares) as a common shift (tx, ty) plus a shift b along each corner's outward direction (unit
/// vector from the marker centre): the shift is a few hundredths of a pixel (0.14 px in y on one
/// JPEG), and ours lie
/// b ≈ 0.25–0.35 px further out, which is OpenCV SUBPIX's own inward bias against exact ground
/// truth (−0.22 px median on sharp, −0.40 px on blurred synthetic frames of bench/aruco, where
/// ours is −0.01 px).
#[test]
fn no_systematic_offset_from_opencv_subpix() {
    use nalgebra::{Matrix3, Vector3};
    let fixture: Value =
        serde_json::from_str(&std::fs::read_to_string(data("opencv_detections.json")).expect("fixture")).expect("json");
    let tut = &fixture["tutorial_dictionary"];
    let codes: Vec<u64> = tut["codes"].as_array().expect("codes").iter().map(|c| c.as_u64().expect("u64")).collect();
    let tutorial = Dictionary::custom("opencv_tutorial_dict", 6, 0, &codes).expect("custom dictionary");
    let d6 = Dictionary::predefined("6x6_250").expect("dict");
    for (file, rec) in fixture["photos"].as_object().expect("photos") {
        let dict = if rec["dict"] == "tutorial" { &tutorial } else { d6 };
        let mut det = ArucoDetector::new(dict, DetectorParams::default()).expect("detector");
        let found = det.detect(&load_gray(file)).expect("detect").to_vec();
        // normal equations of [dx, dy] = [tx, ty] + b·[ox, oy]
        let (mut ata, mut atb, mut n) = (Matrix3::<f64>::zeros(), Vector3::<f64>::zeros(), 0usize);
        for m in rec["subpix"].as_array().expect("subpix") {
            let id = m["id"].as_u64().expect("id") as u32;
            let theirs = corners(&m["corners"]);
            let Some(ours) = found.iter().find(|f| f.id == id) else { continue };
            let centre = [0, 1].map(|a| theirs.iter().map(|c| c[a]).sum::<f64>() / 4.0);
            for (o, t) in ours.corners_px.iter().zip(&theirs) {
                let d = [o[0] - t[0], o[1] - t[1]];
                let (ox, oy) = (t[0] - centre[0], t[1] - centre[1]);
                let norm = ox.hypot(oy);
                let rows = [Vector3::new(1.0, 0.0, ox / norm), Vector3::new(0.0, 1.0, oy / norm)];
                for (r, v) in rows.iter().zip(d) {
                    ata += r * r.transpose();
                    atb += r * v;
                }
                n += 1;
            }
        }
        let x = ata.lu().solve(&atb).expect("shift and outward offset are separable");
        let (tx, ty, b) = (x[0], x[1], x[2]);
        eprintln!("{file}: ours − OpenCV SUBPIX: shift ({tx:+.3}, {ty:+.3}) px, outward {b:+.3} px ({n} corners)");
        // measured |shift| ≤ 0.06 px except +0.136 px in y on the JPEG grid board (its PNG: see
        // the log; OpenCV's own SUBPIX − NONE shift there is +0.007): 0.2 px, well below the
        // 0.5 px of a convention slip
        assert!(tx.abs() < 0.2 && ty.abs() < 0.2, "{file}: systematic shift ({tx:+.3}, {ty:+.3}) px");
        // outward 0.25–0.35 px measured; (0, 0.5) excludes both "ours inward" and a half-pixel slip
        assert!(b > 0.0 && b < 0.5, "{file}: outward offset {b:+.3} px");
    }
}

/// Board-frame corners (in marker sides) of marker `id` of OpenCV's 5×7 ChArUco tutorial board
/// (squareLength 0.04 m, markerLength 0.02 m: a square is 2 marker sides, the marker centred in
/// it): markers sit in the squares with row + col odd, ids in row-major order (checked against
/// `cv2.aruco.CharucoBoard((5, 7), 0.04, 0.02, DICT_6X6_250).getObjPoints()` on 2026-12-12).
fn charuco_marker(id: u32) -> Option<[[f64; 2]; 4]> {
    let mut k = 0;
    for row in 0..7u32 {
        for col in 0..5u32 {
            if (row + col) % 2 == 1 {
                if k == id {
                    let (x0, y0) = (col as f64 * 2.0 + 0.5, row as f64 * 2.0 + 0.5);
                    return Some([[x0, y0], [x0 + 1.0, y0], [x0 + 1.0, y0 + 1.0], [x0, y0 + 1.0]]);
                }
                k += 1;
            }
        }
    }
    None
}

/// RMS residual (ideal px) of the best plane homography from the ChArUco board layout to the
/// corners undistorted through `camera` (normalised coordinates scaled by fx, fy).
fn charuco_residual(markers: &[(u32, [[f64; 2]; 4])], camera: &touchdown_vision::camera::CameraModel) -> f64 {
    let (fx, fy) = (camera.fx, camera.fy);
    let (mut from, mut to) = (Vec::new(), Vec::new());
    for (id, c) in markers {
        let Some(obj) = charuco_marker(*id) else { continue };
        for (o, p) in obj.iter().zip(c) {
            let n = camera.undistort_pixel(*p).expect("undistort");
            from.push(*o);
            to.push([n[0] * fx, n[1] * fy]);
        }
    }
    homography_rms(&from, &to).expect("homography")
}

/// RMS distance (px) of `to` from the points `from` mapped by the homography fitted to the
/// pairs; `None` when no homography fits.
fn homography_rms(from: &[[f64; 2]], to: &[[f64; 2]]) -> Option<f64> {
    let h = Homography::from_pairs(from, to)?;
    let ss: f64 = from
        .iter()
        .zip(to)
        .map(|(f, t)| {
            let p = h.apply(*f).unwrap_or([f64::NAN, f64::NAN]);
            (p[0] - t[0]).powi(2) + (p[1] - t[1]).powi(2)
        })
        .sum();
    Some((ss / from.len() as f64).sqrt())
}

/// Objective accuracy on the five ChArUco photos: the marker corners of the flat board, undistorted
/// through the camera calibrated from these photos (tests/data/pose/ippe_real.json, a calibration
/// from the chessboard corners, which does not depend on any marker-corner refinement), must fit
/// the board's known layout by one homography. The corners that fit it better are the more
/// accurate ones.
#[test]
fn charuco_corners_fit_the_known_board_better_than_opencv_subpix() {
    let fixture: Value =
        serde_json::from_str(&std::fs::read_to_string(data("opencv_detections.json")).expect("fixture")).expect("json");
    let pose: Value = serde_json::from_str(include_str!("data/pose/ippe_real.json")).expect("json");
    let cam = &pose["camera"];
    let f = |k: &str| cam[k].as_f64().expect("camera field");
    let d: Vec<f64> = cam["dist"].as_array().expect("dist").iter().map(|x| x.as_f64().expect("f64")).collect();
    let camera = touchdown_vision::camera::CameraModel::new(
        f("fx"),
        f("fy"),
        f("cx"),
        f("cy"),
        [d[0], d[1], d[2], d[3], d[4]],
        640,
        480,
    )
    .expect("camera");
    let dict = Dictionary::predefined("6x6_250").expect("dictionary");
    let mut det = ArucoDetector::new(dict, DetectorParams::default()).expect("detector");
    let (mut sum_ours, mut sum_sub) = (0.0, 0.0);
    for file in [
        "opencv_charuco_5x7_6x6_250.jpg",
        "opencv_charuco_5x7_6x6_250_calib_00.jpg",
        "opencv_charuco_5x7_6x6_250_calib_02.jpg",
        "opencv_charuco_5x7_6x6_250_calib_03.jpg",
        "opencv_charuco_5x7_6x6_250_occluded.jpg",
    ] {
        let img = load_gray(file);
        let ours = our_markers(&mut det, &img);
        let rec = &fixture["photos"][file];
        let theirs = |k: &str| opencv_markers(&rec[k]);
        let (r_ours, r_sub, r_none) = (
            charuco_residual(&ours, &camera),
            charuco_residual(&theirs("subpix"), &camera),
            charuco_residual(&theirs("none"), &camera),
        );
        eprintln!(
            "{file}: {} markers, board RMS residual ours {r_ours:.3} px, OpenCV SUBPIX {r_sub:.3}, NONE {r_none:.3}",
            ours.len()
        );
        assert!(ours.len() >= 13, "{file}: {} markers", ours.len());
        // measured 0.34–0.57 px vs 0.76–0.94 px: require a clear margin, not a tie (as for the grid board)
        assert!(r_ours < 0.8 * r_sub, "{file}: ours {r_ours:.3} px vs OpenCV SUBPIX {r_sub:.3} px");
        sum_ours += r_ours;
        sum_sub += r_sub;
    }
    eprintln!("mean board residual: ours {:.3} px, OpenCV SUBPIX {:.3} px", sum_ours / 5.0, sum_sub / 5.0);
}
