//! `touchdown marker`.

use std::process::ExitCode;

/// Arguments of `touchdown marker`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Dictionary (`5x5_1000` or `DICT_5X5_1000`).
    #[arg(long, default_value = "5x5_1000")]
    pub dict: String,
    /// Marker id.
    #[arg(long, default_value_t = 68)]
    pub id: u32,
    /// Output file.
    #[arg(short, long)]
    pub output: std::path::PathBuf,
}

/// Runs `touchdown marker`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    super::not_implemented("marker", 3)
}
