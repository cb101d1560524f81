//! # touchdown
//!
//! The command-line tool and its library half: subcommands, configuration, experiment
//! campaigns, reports, plots and logs. This is the only crate that uses `anyhow` and `clap`, and
//! the only one that touches files.
#![deny(missing_docs)]

pub mod camera_file;
pub mod cmd;
pub mod config;
pub mod draw;
pub mod experiment;
pub mod flightlog;
pub mod io;
pub mod plot;
