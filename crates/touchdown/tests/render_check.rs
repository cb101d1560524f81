//! The simulated camera checked by something independent: `tools/render_check/check.py` renders
//! 44 frames through `touchdown sim snapshot` and compares them with OpenCV (cv2.projectPoints for
//! the truth corners, ArucoDetector with SUBPIX on our frames against an independent OpenCV-made
//! reference rendering). Skips with a message when the peers venv is absent (CI installs it).

use std::path::PathBuf;
use std::process::Command;

fn peers_python() -> Option<PathBuf> {
    let p = std::env::var_os("TOUCHDOWN_PEERS_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../.peers-venv/bin/python"));
    if p.exists() {
        Some(p)
    } else {
        eprintln!("SKIPPED: peers venv not found at {}, run bash ../shared/peers/setup.sh .peers-venv", p.display());
        None
    }
}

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
