//! Arbitrary bytes → `touchdown::io::decode_gray` → ArUco detection (5X5_1000, default
//! parameters). Any panic, overflow or out-of-bounds access is a bug; errors are fine.
#![no_main]

use libfuzzer_sys::fuzz_target;
use touchdown_vision::detect::{ArucoDetector, DetectorParams};
use touchdown_vision::dictionary::Dictionary;

fuzz_target!(|data: &[u8]| {
    let Ok(img) = touchdown::io::decode_gray(data) else { return };
    // keep each run short: the decoder's own limit allows 1e8 pixels
    if img.width() * img.height() > 4_000_000 {
        return;
    }
    let Ok(dict) = Dictionary::predefined("5x5_1000") else { return };
    let Ok(mut det) = ArucoDetector::new(dict, DetectorParams::default()) else { return };
    let _ = det.detect(&img);
});
