//! The simulated camera checked by something independent: `tools/render_check/check.py` renders
//! 44 frames through `touchdown sim snapshot` and compares them with OpenCV (cv2.projectPoints for
//! the truth corners, ArucoDetector with SUBPIX on our frames against an independent OpenCV-made
//! reference rendering). Skips with a message when the peers venv is absent (CI installs it).
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../../../tools/testkit/peers_python.rs"]
mod peers_python;
use peers_python::peers_python;
use std::path::PathBuf;
use std::process::Command;

#[test]
fn opencv_agrees_with_the_renderer() {
    let Some(python) = peers_python() else { return };
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("render_check");
    let run = Command::new(&python)
        .arg(root.join("tools/render_check/check.py"))
        .arg("--touchdown")
        .arg(env!("CARGO_BIN_EXE_touchdown"))
        .arg("--out")
        .arg(&out)
        .output()
        .expect("cannot run the peers python");
    let stdout = String::from_utf8_lossy(&run.stdout);
    let stderr = String::from_utf8_lossy(&run.stderr);
    eprintln!("{stderr}");
    println!("{stdout}");
    assert!(run.status.success(), "render check failed (frames and summary.json in {}):\n{stdout}", out.display());
}

/// Bad input to `sim snapshot` is refused with a message naming the problem, and no file is written.
#[test]
fn snapshot_refuses_bad_input() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("snapshot_bad_input");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("never.png");
    let _ = std::fs::remove_file(&out);
    let fov = dir.join("fov.toml");
    std::fs::write(&fov, "[camera]\nhfov_deg = 180.0\n").unwrap();
    let unknown = dir.join("unknown.toml");
    std::fs::write(&unknown, "[camera]\nfocal = 3.0\n").unwrap();
    let missing = dir.join("missing.yaml");
    let cases: [(&[&str], &str); 5] = [
        (&["--pose", "0,0,-5,0,0"], "6 comma-separated"),
        (&["--pose", "0,0,nan,0,0,0"], "not finite"),
        (&["--pose", "0,0,-5,0,0,0", "--config", fov.to_str().unwrap()], "field of view"),
        (&["--pose", "0,0,-5,0,0,0", "--config", unknown.to_str().unwrap()], "focal"),
        (&["--pose", "0,0,-5,0,0,0", "--camera", missing.to_str().unwrap()], "missing.yaml"),
    ];
    for (args, needle) in cases {
        let run = Command::new(env!("CARGO_BIN_EXE_touchdown"))
            .args(["sim", "snapshot", "-o", out.to_str().unwrap()])
            .args(args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{args:?} should fail");
        assert!(stderr.contains(needle), "{args:?}: message {stderr:?} should mention {needle:?}");
        assert!(!out.exists(), "{args:?} wrote an image");
    }
}
