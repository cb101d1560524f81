//! `touchdown detect`.

use std::process::ExitCode;

/// Arguments of `touchdown detect`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Images to process.
    pub images: Vec<std::path::PathBuf>,
}

/// Runs `touchdown detect`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    super::not_implemented("detect", 3)
}
