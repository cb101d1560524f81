//! `touchdown experiment`.

use std::process::ExitCode;

/// Arguments of `touchdown experiment`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Which experiment: calibration, error-model, landing or paper.
    pub which: String,
    /// Output directory.
    #[arg(long)]
    pub out: std::path::PathBuf,
}

/// Runs `touchdown experiment`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    super::not_implemented("experiment", 7)
}
