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
  rigscope identify recordings/shaker-table-3-1.mcap \\
      --rig rigs/thesis-2dof-halbach.toml
  rigscope ports
  rigscope record --rig rigs/thesis-2dof-bench.toml --out run.mcap \\
      --viewer spawn   # needs the board

Exit codes: 0 success, 1 error (the message names the file, line, key or
flag; also a run that decoded no samples or mostly garbage), 2 bad usage,
3 finished but data was lost (drops are counted in the recording and on
screen), 130 aborted."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// The built-in thesis rig on a swept sine: recorded, shown live, summarised.
    Demo(cli::demo::DemoArgs),
    /// Frequency response of a rig to a sine base displacement.
    Frf(cli::frf::FrfArgs),
    /// Time response of a rig to an excitation, written to a file.
    Simulate(cli::simulate::SimulateArgs),
    /// Fit Bl, damping and stiffness to a recording, with 95 % intervals.
    Identify(cli::identify::IdentifyArgs),
    /// Log the rig's sources (or the simulated rig) to MCAP.
    Record(cli::record::RecordArgs),
    /// Convert recorded files: CSV, WAV, candump logs into MCAP; MCAP into CSV.
    Convert(cli::convert::ConvertArgs),
    /// Play a recording through the pipeline (and re-record a slice).
    Replay(cli::recordings::ReplayArgs),
    /// Summarise a recording: channels, rates, gaps, drops, the rig.
    Info(cli::inspect::InfoArgs),
    /// Rebuild a readable, indexed recording from a truncated one.
    Recover(cli::inspect::RecoverArgs),
    /// Test report of recordings: segments, FRF points, damper loops, power, quality, fit.
    Report(cli::report::ReportArgs),
    /// Throughput benchmarks: simulation, recording, decoding, identification.
    Bench(cli::bench::BenchArgs),
    /// Design studies: parameter sweeps, constrained optima, Monte Carlo sensitivity.
    Study(cli::study::StudyArgs),
    /// List serial ports (with USB vendor and product) and CAN interfaces.
    Ports(cli::ports::PortsArgs),
}

fn main() -> ExitCode {
    // Die quietly on a closed pipe (`rigscope info x.mcap | head`), as Unix
    // tools do, instead of panicking on the failed write.
    #[cfg(unix)]
    // SAFETY: resetting a signal disposition to its default at start-up,
    // before any thread exists, has no memory-safety preconditions.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    fn done(r: anyhow::Result<()>) -> anyhow::Result<bool> {
        r.map(|()| false)
    }
    let result = match &cli.command {
        Command::Demo(a) => done(cli::demo::run(a)),
        Command::Frf(a) => done(cli::frf::run(a)),
        Command::Simulate(a) => cli::simulate::run(a),
        Command::Identify(a) => done(cli::identify::run(a)),
        Command::Record(a) => cli::record::run(a),
        Command::Convert(a) => cli::convert::run(a),
        Command::Replay(a) => cli::recordings::replay(a),
        Command::Info(a) => done(cli::inspect::info(a)),
        Command::Recover(a) => done(cli::inspect::recover(a)),
        Command::Report(a) => done(cli::report::run(a)),
        Command::Bench(a) => done(cli::bench::run(a)),
        Command::Study(a) => done(cli::study::run(a)),
        Command::Ports(a) => done(cli::ports::run(a)),
    };
    match result {
        Ok(false) => ExitCode::SUCCESS,
        Ok(true) => {
            eprintln!("finished, but data was lost or a source failed (see above)");
            ExitCode::from(cli::recordings::EXIT_DATA_LOST)
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(EXIT_ERROR)
        }
    }
}
