//! `touchdown sim serve`.

use std::process::ExitCode;

/// Arguments of `touchdown sim serve`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// MAVLink URL to serve on (e.g. udpout:127.0.0.1:14540).
    #[arg(long)]
    pub mavlink: String,
}

/// Runs `touchdown sim serve`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    super::not_implemented(
        "sim serve",
        "it will serve the simulated PX4-like vehicle over MAVLink (the next milestone, the link crate)",
    )
}
