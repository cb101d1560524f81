//! `touchdown marker` end to end: the PNG it writes is OpenCV's marker (checked against the
//! library's `render_marker`, itself tested pixel for pixel against OpenCV in
//! `crates/vision/tests/marker_opencv.rs`), the SVG is written to scale, bad input is a clear
//! error that leaves an existing output file untouched.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests: a failed unwrap is a failed test

use std::path::PathBuf;
use std::process::Command;

use touchdown_vision::dictionary::Dictionary;
use touchdown_vision::marker::render_marker;

fn touchdown() -> Command {
    Command::new(env!("CARGO_BIN_EXE_touchdown"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("touchdown-cli-marker-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn png_is_the_opencv_marker() {
    let out = scratch("m68.png");
    let st = touchdown()
        .args(["marker", "--dict", "DICT_5X5_1000", "--id", "68", "--pixels", "123", "-o"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let png = image::open(&out).unwrap().to_luma8();
    let want = render_marker(Dictionary::predefined("5x5_1000").unwrap(), 68, 123, 1).unwrap();
    assert_eq!((png.width(), png.height()), (123, 123));
    assert_eq!(png.as_raw().as_slice(), want.data());
}

#[test]
fn svg_has_the_physical_size() {
    let out = scratch("pad.svg");
    let st = touchdown()
        .args(["marker", "--id", "68", "--size-mm", "500", "--quiet-zone-mm", "50", "--svg", "-o"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let svg = std::fs::read_to_string(&out).unwrap();
    assert!(svg.starts_with("<?xml"));
    assert!(svg.contains("width=\"500\" height=\"500\" fill=\"#000000\""), "marker square 500 mm");
    assert!(svg.contains("DICT_5X5_1000 id 68"));
}

#[test]
fn bad_input_is_a_clear_error_and_keeps_the_old_file() {
    let out = scratch("keep.png");
    std::fs::write(&out, b"previous").unwrap();
    for (args, message) in [
        (vec!["--dict", "6x6_9999"], "unknown dictionary"),
        (vec!["--id", "1000"], "is not in DICT_5X5_1000"),
        (vec!["--pixels", "6"], "too small"),
        (vec!["--pixels", "100", "--border-bits", "0"], "at least 1"),
    ] {
        let o = touchdown().arg("marker").args(&args).arg("-o").arg(&out).output().unwrap();
        assert!(!o.status.success(), "{args:?} should fail");
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(stderr.contains(message), "{args:?}: {stderr}");
        assert_eq!(std::fs::read(&out).unwrap(), b"previous", "{args:?} touched the output");
    }
}
