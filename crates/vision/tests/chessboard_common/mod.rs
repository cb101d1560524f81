//! Helpers shared by the chessboard and calibration tests: fixture paths and image loading.
#![allow(clippy::expect_used, clippy::unwrap_used)]
#![allow(dead_code)]

use std::path::PathBuf;

use touchdown_core::image::GrayImage;

/// `crates/vision/tests/data/chessboard/`.
pub fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests").join("data").join("chessboard")
}

/// Loads a fixture image as 8-bit grey (the photos are grey JPEGs; colour ones are converted with
/// OpenCV's weights, as `cv2.imread(..., IMREAD_GRAYSCALE)`).
pub fn load(rel: &str) -> GrayImage {
    let img = image::open(data_dir().join(rel)).unwrap_or_else(|e| panic!("cannot open fixture {rel}: {e}"));
    let (w, h) = (img.width() as usize, img.height() as usize);
    let data: Vec<u8> = match img {
        image::DynamicImage::ImageLuma8(g) => g.into_raw(),
        other => other
            .to_rgb8()
            .pixels()
            .map(|p| {
                let [r, g, b] = p.0;
                ((r as u32 * 4899 + g as u32 * 9617 + b as u32 * 1868 + 8192) >> 14) as u8
            })
            .collect(),
    };
    GrayImage::from_vec(w, h, data).expect("decoded size")
}

/// Reads a JSON fixture.
pub fn json(rel: &str) -> serde_json::Value {
    let text =
        std::fs::read_to_string(data_dir().join(rel)).unwrap_or_else(|e| panic!("cannot read fixture {rel}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("bad JSON in {rel}: {e}"))
}

/// A `[[x, y], ...]` JSON array as points.
pub fn points(v: &serde_json::Value) -> Vec<[f64; 2]> {
    v.as_array()
        .expect("array of points")
        .iter()
        .map(|p| [p[0].as_f64().expect("x"), p[1].as_f64().expect("y")])
        .collect()
}
