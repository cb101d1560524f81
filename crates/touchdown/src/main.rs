//! The `touchdown` command-line tool.

use clap::{Parser, Subcommand};
use touchdown::cmd;

const EXAMPLES: &str = "\
Examples:
  touchdown sim land --out out/land            # one simulated landing from (10, 10, -20) NED
  touchdown experiment paper --out out/paper   # the paper's three experiments, one report
  touchdown marker --dict 5x5_1000 --id 68 --pixels 600 -o helipad.png
  touchdown detect --camera cam.yaml --marker-size 1.0 --json frame.png
  touchdown calibrate --cols 9 --rows 6 --square 0.2 left*.jpg -o cam.yaml
  touchdown sim snapshot --pose 0,0,-10,0,0,0 -o frame.png --truth truth.json
  touchdown sim fly --plan plan.toml --out out/fly";

/// Vision-based precision landing for PX4 multirotors (after Llerena Caña et al., Sensors 2022).
#[derive(Parser)]
#[command(name = "touchdown", version, about, long_about = None, after_help = EXAMPLES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Write a printable ArUco marker (PNG identical to OpenCV's, or an SVG helipad).
    Marker(cmd::marker::Args),
    /// Detect ArUco markers in images (and their pose, given a camera and marker size).
    Detect(cmd::detect::Args),
    /// Calibrate a camera from chessboard images.
    Calibrate(cmd::calibrate::Args),
    /// The built-in simulator.
    #[command(subcommand)]
    Sim(SimCommand),
    /// The paper's experiments.
    Experiment(cmd::experiment::Args),
    /// Land a real vehicle over MAVLink.
    Land(cmd::land::Args),
}

#[derive(Subcommand)]
enum SimCommand {
    /// One simulated landing with the paper's system (or the GPS-only baseline).
    Land(cmd::sim_land::Args),
    /// Fly a scripted plan (takeoff / goto / hold / land) and log it.
    Fly(cmd::sim_fly::Args),
    /// Render one camera frame at a vehicle pose.
    Snapshot(cmd::sim_snapshot::Args),
    /// Serve a simulated PX4-like vehicle over MAVLink.
    Serve(cmd::sim_serve::Args),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Marker(a) => cmd::marker::run(a),
        Command::Detect(a) => cmd::detect::run(a),
        Command::Calibrate(a) => cmd::calibrate::run(a),
        Command::Experiment(a) => cmd::experiment::run(a),
        Command::Land(a) => cmd::land::run(a),
        Command::Sim(SimCommand::Land(a)) => cmd::sim_land::run(a),
        Command::Sim(SimCommand::Fly(a)) => cmd::sim_fly::run(a),
        Command::Sim(SimCommand::Snapshot(a)) => cmd::sim_snapshot::run(a),
        Command::Sim(SimCommand::Serve(a)) => cmd::sim_serve::run(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
