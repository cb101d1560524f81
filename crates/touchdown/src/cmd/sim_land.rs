//! `touchdown sim land`.

use std::process::ExitCode;

/// Arguments of `touchdown sim land`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output directory.
    #[arg(long)]
    pub out: std::path::PathBuf,
}

/// Runs `touchdown sim land`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    super::not_implemented("sim land", 6)
}
