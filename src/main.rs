//! The `rigscope` binary: command-line parsing and dispatch. The work is
//! in the library (`rigscope::*`); `cli` holds the edges (files, terminal).

mod cli;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Exit codes, documented in `--help`.
const EXIT_ERROR: u8 = 1;

#[derive(Parser, Debug)]
#[command(
    name = "rigscope",
    version,
    about = "Log, replay and identify shaker rigs and vehicle suspensions with electromagnetic energy harvesters",
    after_help = "\
Examples:
  rigscope demo
  rigscope frf --rig rigs/thesis-2dof-halbach.toml --amplitude-m 0.002
  rigscope simulate --rig rigs/quarter-car-direct.toml --excitation road:class=C,speed_kmh=20,seed=7 \\
      --duration-s 60 --rate-hz 1000 --out road.csv

Exit codes: 0 success, 1 error (the message names the file, line, key or flag), 2 bad usage."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Simulate the built-in thesis rig on a swept sine and record it.
    Demo(cli::demo::DemoArgs),
    /// Frequency response of a rig to a sine base displacement.
    Frf(cli::frf::FrfArgs),
    /// Time response of a rig to an excitation, written to a file.
    Simulate(cli::simulate::SimulateArgs),
    /// Throughput benchmarks (simulation rate).
    Bench(cli::bench::BenchArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Demo(a) => cli::demo::run(a),
        Command::Frf(a) => cli::frf::run(a),
        Command::Simulate(a) => cli::simulate::run(a),
        Command::Bench(a) => cli::bench::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(EXIT_ERROR)
        }
    }
}
