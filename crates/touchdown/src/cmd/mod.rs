//! One module per subcommand: its clap `Args` and its `run`.
//! `run` returns the process exit code on success (a landing that did not happen is a success
//! of the program but a non-zero exit), and an error for anything that went wrong.

pub mod calibrate;
pub mod detect;
pub mod experiment;
pub mod land;
pub mod marker;
pub mod sim_fly;
pub mod sim_land;
pub mod sim_serve;
pub mod sim_snapshot;

/// The error of a subcommand that is not built yet: it says so, and what it will be, and exits
/// non-zero.
pub(crate) fn not_implemented(what: &str, planned: &str) -> anyhow::Result<std::process::ExitCode> {
    anyhow::bail!("`touchdown {what}` is not implemented yet: {planned}")
}
