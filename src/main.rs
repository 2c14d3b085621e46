//! The `geoflat` command line: a thin shell around the library (one module per command in `cli/`).

mod cli;

use clap::{Parser, Subcommand};
use geoflat::error::{Error, ShellError};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "geoflat",
    version,
    about = "Find a robot's geometric flat output from its URDF (Welde & Kumar), verify it, evaluate it, lift flat-output plans to motions and inputs, serve it over ROS 2, and replay recorded bags"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Solve for a geometric flat output and write the flat-output map.
    Solve(cli::solve::Args),
    /// Evaluate a map: JSON configurations on stdin, one per line; flat-output poses on stdout.
    Eval(cli::eval::Args),
    /// Lift a flat-output trajectory (JSON `{"samples": [...]}` on stdin) to configurations, rates and
    /// feed-forward inputs (JSON `{"samples": [...]}` on stdout).
    Lift(cli::lift::Args),
    /// The flat output along a recorded rosbag2 bag (MCAP or sqlite3; the directory or the file),
    /// written to a new MCAP bag (`--out`) or CSV (`--csv`); a summary either way.
    Replay(cli::replay::Args),
    /// Run the ROS 2 node (also `geoflat --ros-args ...`): robot_description in, the flat-output map
    /// and the services out. ROS arguments after `--ros-args` (`-r`, `-p`, `--params-file`).
    Node {
        /// Publish this URDF on /robot_description (latched) and solve it, for use without
        /// robot_state_publisher.
        #[arg(long)]
        urdf: Option<String>,
        /// Problem file (the `problem_file` / `problem` parameters take precedence).
        #[arg(long)]
        problem: Option<String>,
    },
    /// Draw the section and the flat-output frame over S as SVG.
    Plot(cli::plot::Args),
    /// Print the model's mass matrix (composite rigid body algorithm) for configurations on stdin
    /// (JSON lines `{"q": [...]}` in the order of `coordinates`), for cross-checks. With `"qd"` and
    /// `"qdd"` also the inverse dynamics `"tau"` (recursive Newton–Euler, gravity −9.81 m/s² along z).
    MassMatrix(cli::mass_matrix::Args),
}

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let (mut app, ros) = geoflat::ros::args::split_args(&argv);
    if app.is_empty() && argv.iter().any(|a| a == "--ros-args") {
        app.push("node".into());
    }
    let cli = Cli::parse_from(std::iter::once("geoflat".to_string()).chain(app));
    let result = match cli.command {
        Command::Node { urdf, problem } => geoflat::ros::args::parse_ros_args(&ros)
            .map_err(|e| ShellError::from(Error::Input(format!("--ros-args: {e}"))))
            .and_then(|ros| geoflat::ros::node::run(geoflat::ros::node::NodeSettings { urdf_file: urdf, problem_file: problem, ros })),
        command if !ros.is_empty() => {
            Err(Error::Input(format!("--ros-args are only for `geoflat node`, not for this command ({})", command_name(&command))).into())
        }
        command => run(Cli { command }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("geoflat: error: {e}");
            ExitCode::from(2)
        }
    }
}

fn command_name(c: &Command) -> &'static str {
    match c {
        Command::Solve(_) => "solve",
        Command::Eval(_) => "eval",
        Command::Lift(_) => "lift",
        Command::Node { .. } => "node",
        Command::Replay(_) => "replay",
        Command::Plot(_) => "plot",
        Command::MassMatrix(_) => "mass-matrix",
    }
}

fn run(cli: Cli) -> Result<(), ShellError> {
    match cli.command {
        Command::Solve(a) => cli::solve::run(a),
        Command::Eval(a) => cli::eval::run(a),
        Command::Lift(a) => cli::lift::run(a),
        Command::Node { .. } => Err(Error::Input("internal: the node is started from main".into()).into()),
        Command::Replay(a) => cli::replay::run(a),
        Command::Plot(a) => cli::plot::run(a),
        Command::MassMatrix(a) => cli::mass_matrix::run(a),
    }
}
