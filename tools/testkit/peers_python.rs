//! Shared by the integration tests that run the Python peers (OpenCV, pymap3d, ...) at test time;
//! included with `#[path = "../../../tools/testkit/peers_python.rs"] mod peers_python;`.
//!
//! The interpreter is `$TOUCHDOWN_PEERS_PYTHON`, else `<workspace>/.peers-venv/bin/python` (what
//! `.ci/run` builds with `bash ../shared/peers/setup.sh .peers-venv`). When neither exists the test
//! prints why it skipped and passes, so a machine without the venv still runs everything else.

use std::path::PathBuf;

/// The peers' Python interpreter, or `None` after printing a "SKIPPED: ..." line on stderr.
pub fn peers_python() -> Option<PathBuf> {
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
