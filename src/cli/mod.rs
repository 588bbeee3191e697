//! The `seadock` command line: a thin layer over the library that parses
//! flags, loads files, runs a command and turns every error into one line on
//! stderr with exit status 2.

mod args;
mod dock;
mod errors;
mod estimate;
mod experiment;
mod output;
mod progress;
mod render;
mod sim_vehicle;
mod track;
mod video;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Dual-eye pose estimation of a docking marker with the real-time
/// multi-step GA (RM-GA).
#[derive(Debug, Parser)]
#[command(name = "seadock", version, about, long_about = None, max_term_width = 100, arg_required_else_help = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Render synthetic stereo pairs with ground truth
    Render(render::RenderArgs),
    /// Estimate the marker pose in one stereo pair (one JSON object)
    Estimate(estimate::EstimateArgs),
    /// Track the marker through a stereo sequence (one JSON line per frame)
    Track(track::TrackArgs),
    /// Generations per 33 ms control period against population (Fig. 8)
    Generations(experiment::GenerationsArgs),
    /// The parameter sweep of section 5.3 (Tables 1-2, Figs. 9-14)
    Sweep(experiment::SweepArgs),
    /// Detection and error per water, scene and method (RM-GA, blob)
    Robustness(experiment::RobustnessArgs),
    /// Simulate a sea docking (section 6), or a campaign with --runs, or
    /// dock a vehicle over MAVLink with --mavlink
    Dock(dock::DockArgs),
    /// A simulated ArduSub vehicle in real time: MAVLink and a live stereo
    /// stream, for dock --mavlink without hardware
    SimVehicle(sim_vehicle::SimVehicleArgs),
}

/// Runs the command line; the process's exit status.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // No arguments at all: the usage, on stderr, and a usage error.
        Err(e) if e.kind() == clap::error::ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            eprint!("{}", e.render());
            return ExitCode::from(2);
        }
        Err(e) if !e.use_stderr() => {
            // --help and --version.
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("seadock: {}", one_line(&e.render().to_string()));
            return ExitCode::from(2);
        }
    };
    let result = match &cli.command {
        Command::Render(a) => render::run(a),
        Command::Estimate(a) => estimate::run(a),
        Command::Track(a) => track::run(a),
        Command::Generations(a) => experiment::generations(a),
        Command::Sweep(a) => experiment::sweep(a),
        Command::Robustness(a) => experiment::robustness(a),
        Command::Dock(a) => dock::run_dock(a),
        Command::SimVehicle(a) => sim_vehicle::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.is_broken_pipe() => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("seadock: {e}");
            ExitCode::from(2)
        }
    }
}

/// clap's message up to its first blank line, on one line: the error and
/// the arguments it names, without the usage block.
fn one_line(message: &str) -> String {
    let text: Vec<&str> = message
        .lines()
        .take_while(|l| !l.trim().is_empty())
        .map(str::trim)
        .collect();
    text.join(" ").trim_start_matches("error: ").to_string()
}
