//! `touchdown sim snapshot`.

use std::process::ExitCode;

/// Arguments of `touchdown sim snapshot`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Vehicle pose N,E,D,ROLL,PITCH,YAW (metres about the helipad, degrees).
    #[arg(long, allow_hyphen_values = true)]
    pub pose: String,
    /// Output PNG.
    #[arg(short, long)]
    pub output: std::path::PathBuf,
}

/// Runs `touchdown sim snapshot`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    super::not_implemented("sim snapshot", 8)
}
