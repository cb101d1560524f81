//! `touchdown calibrate`.

use std::process::ExitCode;

/// Arguments of `touchdown calibrate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Chessboard images.
    pub images: Vec<std::path::PathBuf>,
}

/// Runs `touchdown calibrate`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    super::not_implemented("calibrate", 4)
}
