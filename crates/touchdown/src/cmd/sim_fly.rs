//! `touchdown sim fly`.

use std::process::ExitCode;

/// Arguments of `touchdown sim fly`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Plan file (TOML).
    #[arg(long)]
    pub plan: std::path::PathBuf,
    /// Output directory.
    #[arg(long)]
    pub out: std::path::PathBuf,
}

/// Runs `touchdown sim fly`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    super::not_implemented("sim fly", 5)
}
