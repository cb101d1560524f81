//! `render_marker` equals `cv2.aruco.generateImageMarker` pixel for pixel. The reference is
//! `tests/data/markers/` written by `tools/fixtures/markers.py` (OpenCV 5.1): a CRC-32 of every
//! OpenCV image (every id of DICT_5X5_1000 at five sizes, id 68 at every size 7..400, borders 1–3,
//! samples of every other dictionary) and a few full PNGs compared byte by byte.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests: a failed unwrap is a failed test

use touchdown_vision::dictionary::Dictionary;
use touchdown_vision::marker::render_marker;

/// zlib's CRC-32 (reflected polynomial 0xEDB88320), bitwise.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 == 1 { (crc >> 1) ^ 0xEDB8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

#[test]
fn crc32_is_zlibs() {
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
}

#[test]
fn every_fixture_image_has_opencvs_checksum() {
    let text = include_str!("data/markers/generate_image_marker.txt");
    let mut checked = 0usize;
    let mut failures = Vec::new();
    for line in text.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()) {
        let mut f = line.split_whitespace();
        let (name, side, border) = (f.next().unwrap(), f.next().unwrap(), f.next().unwrap());
        let d = Dictionary::predefined(name).unwrap();
        let side: usize = side.parse().unwrap();
        let border: usize = border.parse().unwrap();
        for entry in f {
            let (id, crc) = entry.split_once(':').unwrap();
            let id: u32 = id.parse().unwrap();
            let want = u32::from_str_radix(crc, 16).unwrap();
            let img = render_marker(d, id, side, border).unwrap();
            assert_eq!((img.width(), img.height()), (side, side));
            if crc32(img.data()) != want {
                failures.push(format!("{name} id {id} side {side} border {border}"));
            }
            checked += 1;
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {checked} differ from OpenCV, e.g. {:?}",
        failures.len(),
        &failures[..failures.len().min(5)]
    );
    assert!(checked > 6000, "fixture unexpectedly small: {checked}");
}

#[test]
fn full_reference_images_are_identical() {
    let dir = format!("{}/tests/data/markers", env!("CARGO_MANIFEST_DIR"));
    for (name, id, side, border) in [
        ("DICT_5X5_1000", 68, 600, 1),
        ("DICT_APRILTAG_36h11", 586, 97, 2),
        ("DICT_7X7_1000", 999, 10, 1),
        ("DICT_4X4_50", 0, 13, 3),
    ] {
        let short = name.to_ascii_lowercase().replace("dict_", "");
        let path = format!("{dir}/{short}_{id}_{side}_b{border}.png");
        let reference = image::open(&path).unwrap_or_else(|e| panic!("{path}: {e}")).to_luma8();
        let ours = render_marker(Dictionary::predefined(name).unwrap(), id, side, border).unwrap();
        assert_eq!((reference.width() as usize, reference.height() as usize), (side, side));
        let diff = reference.as_raw().iter().zip(ours.data()).filter(|(a, b)| a != b).count();
        assert_eq!(diff, 0, "{path}: {diff} pixels differ");
    }
}

#[test]
fn cells_follow_the_bits_when_the_side_is_a_multiple() {
    // 70 px / 7 cells: every cell is a 10×10 block; its value is the dictionary bit (white = 255).
    let d = Dictionary::predefined("5x5_1000").unwrap();
    let img = render_marker(d, 68, 70, 1).unwrap();
    for row in 0..7 {
        for col in 0..7 {
            let inner = (1..6).contains(&row) && (1..6).contains(&col);
            let white = inner && d.bit(68, row - 1, col - 1).unwrap();
            for y in row * 10..row * 10 + 10 {
                for x in col * 10..col * 10 + 10 {
                    assert_eq!(img.get(x, y), Some(if white { 255 } else { 0 }), "cell ({row}, {col})");
                }
            }
        }
    }
}
