//! `touchdown land`.

use std::process::ExitCode;

/// Arguments of `touchdown land`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// MAVLink URL of the vehicle (e.g. udpin:0.0.0.0:14540).
    #[arg(long)]
    pub mavlink: String,
}

/// Runs `touchdown land`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    super::not_implemented(
        "land",
        "it will fly a real PX4 over MAVLink with the same landing code as `sim land` (the next milestone, the link crate)",
    )
}
