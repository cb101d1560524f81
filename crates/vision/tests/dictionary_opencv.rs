//! Parity of every predefined dictionary with OpenCV: every code in every rotation equals OpenCV's
//! `bytesList`, and `markerSize` / `maxCorrectionBits` / count equal OpenCV's. The reference data
//! was written by `tools/fixtures/dictionaries.py` straight from `cv2.aruco` (OpenCV 5.1), as raw
//! bytes, independently of the hex tables the library compiles in.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests: a failed unwrap is a failed test

use touchdown_vision::dictionary::{Dictionary, Match, PREDEFINED_NAMES};

fn fixture(name: &str) -> Vec<u8> {
    let short = name.to_ascii_lowercase().replace("dict_", "");
    let path = format!("{}/tests/data/dictionaries/{short}.bytes", env!("CARGO_MANIFEST_DIR"));
    std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// OpenCV's packing of one rotation: bits row-major, MSB first, the last byte holding the
/// remaining `n² mod 8` bits in its low bits.
fn code_from_opencv_bytes(bytes: &[u8], nbits: usize) -> u64 {
    let mut left = nbits;
    let mut code = 0u64;
    for &b in bytes {
        let take = left.min(8);
        code = (code << take) | b as u64;
        left -= take;
    }
    code
}

#[test]
fn metadata_equals_opencv() {
    let meta = include_str!("data/dictionaries/opencv_meta.txt");
    let mut seen = 0;
    for line in meta.lines().filter(|l| !l.starts_with('#')) {
        let f: Vec<&str> = line.split_whitespace().collect();
        let d = Dictionary::predefined(f[0]).unwrap();
        assert_eq!(d.name(), f[0]);
        assert_eq!(d.marker_size().to_string(), f[1], "{} markerSize", f[0]);
        assert_eq!(d.max_correction_bits().to_string(), f[2], "{} maxCorrectionBits", f[0]);
        assert_eq!(d.len().to_string(), f[3], "{} count", f[0]);
        seen += 1;
    }
    assert_eq!(seen, PREDEFINED_NAMES.len());
}

#[test]
fn every_code_and_rotation_equals_opencv_bytes_list() {
    for name in PREDEFINED_NAMES {
        let d = Dictionary::predefined(name).unwrap();
        let n = d.marker_size();
        let nbytes = (n * n).div_ceil(8);
        let raw = fixture(name);
        assert_eq!(raw.len(), d.len() * 4 * nbytes, "{name}: fixture size");
        for id in 0..d.len() {
            for r in 0..4u8 {
                let at = (id * 4 + r as usize) * nbytes;
                let want = code_from_opencv_bytes(&raw[at..at + nbytes], n * n);
                assert_eq!(d.rotated_code(id as u32, r), Some(want), "{name} id {id} rotation {r}");
            }
            // bit() agrees with code()
            let code = d.code(id as u32).unwrap();
            for row in 0..n {
                for col in 0..n {
                    let b = (code >> (n * n - 1 - (row * n + col))) & 1 == 1;
                    assert_eq!(d.bit(id as u32, row, col), Some(b));
                }
            }
        }
        assert_eq!(d.code(d.len() as u32), None);
        assert_eq!(d.bit(0, n, 0), None);
    }
}

#[test]
fn known_marker_bits() {
    // DICT_5X5_1000 id 0 is bytes {162, 217, 94, 0} in OpenCV's predefined_dictionaries.hpp.
    let d = Dictionary::predefined("5x5_1000").unwrap();
    let rows: Vec<String> =
        (0..5).map(|r| (0..5).map(|c| if d.bit(0, r, c).unwrap() { '1' } else { '0' }).collect()).collect();
    assert_eq!(rows, ["10100", "01011", "01100", "10101", "11100"]);
}

/// Deterministic xorshift for picking bits to flip.
fn next(state: &mut u64) -> u64 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    *state
}

/// Smallest Hamming distance between a code and any other (id, rotation) of the dictionary,
/// including the code's own three other rotations.
fn min_distance(d: &Dictionary) -> u32 {
    let mut d_min = u32::MAX;
    for a in 0..d.len() as u32 {
        let ca = d.code(a).unwrap();
        for b in a..d.len() as u32 {
            for r in 0..4u8 {
                if a == b && r == 0 {
                    continue;
                }
                d_min = d_min.min((ca ^ d.rotated_code(b, r).unwrap()).count_ones());
            }
        }
    }
    d_min
}

#[test]
fn identify_finds_each_id_in_each_rotation_with_correctable_errors() {
    let mut rng = 0x9e37_79b9_7f4a_7c15u64;
    for name in PREDEFINED_NAMES {
        let d = Dictionary::predefined(name).unwrap();
        let nbits = (d.marker_size() * d.marker_size()) as u32;
        let capacity = d.max_correction_bits() as u32;
        // DICT_ARUCO_ORIGINAL is the one dictionary whose minimum distance (0: some markers are
        // rotationally symmetric; 1 between some pairs) does not back its maxCorrectionBits (1);
        // there the closest match need not be the marker that was flipped.
        let unique = 2 * capacity < min_distance(d);
        assert_eq!(unique, name != "DICT_ARUCO_ORIGINAL", "{name}");
        for id in 0..d.len() as u32 {
            for r in 0..4u8 {
                let code = d.rotated_code(id, r).unwrap();
                let exact = d.identify(code, 0).unwrap();
                if unique {
                    assert_eq!(exact, Match { id, rotation: r, hamming: 0 }, "{name} {id} {r}");
                } else {
                    // lowest id and rotation with this exact code, as OpenCV's first-match search
                    assert!(exact.id <= id && exact.hamming == 0, "{name} {id} {r}: {exact:?}");
                    assert_eq!(d.rotated_code(exact.id, exact.rotation), Some(code));
                }
                // flip `capacity` distinct bits: still this id and rotation, at that distance
                let mut noisy = code;
                let mut flipped = 0;
                while flipped < capacity {
                    let b = 1u64 << (next(&mut rng) % nbits as u64);
                    if (noisy ^ code) & b == 0 {
                        noisy ^= b;
                        flipped += 1;
                    }
                }
                let m = d.identify(noisy, capacity);
                if unique {
                    assert_eq!(
                        m,
                        Some(Match { id, rotation: r, hamming: capacity }),
                        "{name} id {id} rotation {r} with {capacity} flipped bits"
                    );
                } else {
                    let m = m.unwrap();
                    assert!(m.hamming <= capacity);
                    assert_eq!((d.rotated_code(m.id, m.rotation).unwrap() ^ noisy).count_ones(), m.hamming);
                }
            }
        }
    }
}

#[test]
fn far_codes_are_not_identified() {
    let d = Dictionary::predefined("5x5_1000").unwrap();
    let code = d.code(68).unwrap();
    // all-black and all-white are not markers of this dictionary at the default correction
    assert_eq!(d.identify(0, 1), None);
    assert_eq!(d.identify((1 << 25) - 1, 1), None);
    // three flipped bits: beyond a threshold of 2 it is not id 68 any more; at 3 it is found
    // again, exactly at distance 3 (nothing is closer: the dictionary's minimum distance is ≥ 5)
    let noisy = code ^ 0b111;
    assert!(d.identify(noisy, 2).is_none_or(|m| m.id != 68));
    assert_eq!(d.identify(noisy, 3), Some(Match { id: 68, rotation: 0, hamming: 3 }));
}
