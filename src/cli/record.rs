//! `rigscope record`: log the sources a rig file names to MCAP until
//! Ctrl-C or `--duration-s`, with a live status line.

use super::RigArgs;
use super::recordings::{
    ViewFitArgs, conclude_inputs, mcap_sink_with_fit, meta, run_pipeline_with_status,
};
use super::sources::{self, SimOptions};
use anyhow::{Result, bail};
use clap::Args;
use rigscope::pipeline::{Source, all_groups};
use rigscope::rig::{Pacing, Rig, SourceKind, SourceSpec};
use rigscope::session::InputNote;
use std::collections::BTreeMap;
use std::path::PathBuf;

#[derive(Args, Debug)]
#[command(after_help = "\
Examples:
  rigscope record --rig rigs/thesis-2dof-halbach.toml --source sim \\
      --out sim.mcap --duration-s 60
  rigscope record --rig thesis-2dof-shaker --out shaker.mcap --duration-s 30 \\
      --identify --viewer spawn
  rigscope record --rig rigs/can-logger.toml --out bus.mcap
  rigscope record --rig rigs/can-logger.toml --dry-run
  rigscope record --rig rigs/thesis-2dof-bench.toml --port /dev/ttyACM0 \\
      --dry-run --duration-s 5   # needs the board
  rigscope record --rig rigs/thesis-2dof-bench.toml --out run.mcap \\
      --viewer spawn   # needs the board
  rigscope record --rig rigs/thesis-2dof-bench.toml --source daq \\
      --set source.daq.port=/dev/ttyACM0 --out run.mcap   # needs the board

Sources come from the rig file's [source] / [[source]] tables; --source NAME
picks some of them, and --source sim is the simulated rig (the rig's model
driven by --excitation, at real time, with the channels' noise_rms and
resolution). A source's keys can be overridden with --set
source.NAME.KEY=VALUE (or source.INDEX.KEY, from 0; a lone [source] table
also as source.KEY). Ctrl-C or SIGTERM stops the sources, drains the
queues and finishes the file; a second Ctrl-C aborts. The file is written
as .NAME.partial and renamed on finish; `rigscope recover` rebuilds a
killed recording from the partial file. Exit code 3: finished, but samples
were dropped. Exit code 1 when nothing was decoded, or a file source
rejected most of its lines or frames (the message names the format, the
counts and the first bad line).")]
pub struct RecordArgs {
    #[command(flatten)]
    pub rig: RigArgs,
    #[command(flatten)]
    pub ports: super::PortArgs,
    /// The recording (.mcap); not with --dry-run.
    #[arg(long, value_name = "FILE", required_unless_present = "dry_run")]
    pub out: Option<PathBuf>,
    /// Print the decoded rows (channel names and units) and the events
    /// instead of recording them: check a board's link. No file is written.
    #[arg(long, conflicts_with = "out")]
    pub dry_run: bool,
    /// Stop after this long (default: until Ctrl-C).
    #[arg(long, value_name = "T")]
    pub duration_s: Option<f64>,
    /// Record only these of the rig's sources, by name (repeatable);
    /// `sim` is the simulated rig even when the rig file names none.
    #[arg(long, value_name = "NAME")]
    pub source: Vec<String>,
    /// Excitation SPEC of the simulated source (default: the rig's
    /// `[source] excitation`, else a 1-30 Hz, 2 mm chirp over 60 s).
    #[arg(long, value_name = "SPEC")]
    pub excitation: Option<String>,
    /// Sample rate of the simulated source (default: the rig's, else 1000).
    #[arg(long, value_name = "FS")]
    pub rate_hz: Option<f64>,
    #[command(flatten)]
    pub view: ViewFitArgs,
}

pub fn run(args: &RecordArgs) -> Result<bool> {
    let rig = args.ports.load(&args.rig, &args.source)?;
    if let Some(d) = args.duration_s {
        rigscope::simulation::check_duration_s("--duration-s", d)?;
    }
    let specs = source_specs(&rig, args)?;
    let mut sources: Vec<Box<dyn Source>> = Vec::new();
    for spec in &specs {
        sources.push(build_source(&rig, spec, args)?);
    }
    let Some(out) = args.out.as_ref().filter(|_| !args.dry_run) else {
        return super::dry_run::run(sources, &specs, args.duration_s);
    };
    let mut extra = BTreeMap::new();
    let kinds: Vec<&str> = specs.iter().map(|s| s.name.as_str()).collect();
    extra.insert("sources".into(), kinds.join(","));
    let groups = all_groups(&sources);
    let live = args.view.live.plan(&rig)?;
    let mut sinks = vec![mcap_sink_with_fit(
        out,
        &args.view.mcap,
        &groups,
        &meta(&rig, extra),
        live.as_ref().map(|l| l.shared.clone()),
    )?];
    let title = format!("rigscope record {}", out.display());
    let request = args.view.request(title)?;
    sinks.extend(rigscope::session::view_sinks(
        &request,
        &groups,
        &rig,
        out.with_extension("rrd"),
        live.as_ref(),
    )?);
    eprintln!(
        "recording {} from {} to {} (Ctrl-C to stop)",
        rig.name,
        kinds.join(", "),
        out.display()
    );
    let mut report = run_pipeline_with_status(sources, sinks, args.duration_s, true)?;
    let notes: Vec<InputNote> = specs.iter().filter_map(InputNote::of_spec).collect();
    let lost = match conclude_inputs(&mut report, &notes) {
        // Never silent: nothing (or mostly garbage) decoded. The file is
        // complete, so it stays, with its parse-error events.
        Err(e) if !report.failed() => {
            return Err(e.context(format!(
                "recording {} decoded nothing usable (the file is kept)",
                out.display()
            )));
        }
        result => result?,
    };
    if let Some(l) = &live {
        super::live::print_summary(l, None);
    }
    Ok(lost)
}

fn source_specs(rig: &Rig, args: &RecordArgs) -> Result<Vec<SourceSpec>> {
    if args.source.is_empty() {
        if rig.sources.is_empty() {
            bail!(
                "{} has no [source] table; add one (kind = \"serial\", \"can\", \"file\" or \"sim\") or pass --source sim",
                rig.origin
            );
        }
        return Ok(rig.sources.clone());
    }
    let names: Vec<&str> = rig.sources.iter().map(|s| s.name.as_str()).collect();
    args.source
        .iter()
        .map(|want| match rig.sources.iter().find(|s| s.name == *want) {
            Some(s) => Ok(s.clone()),
            // `sim` works on any rig: its model driven by --excitation.
            None if want == "sim" => Ok(SourceSpec {
                name: "sim".into(),
                kind: SourceKind::Sim {
                    excitation: default_excitation(),
                    rate_hz: 1000.0,
                    seed: 0,
                },
                pacing: Pacing::Realtime,
                origin: rigscope::rig::Origin::Override {
                    argument: "--source sim".into(),
                },
            }),
            None => bail!(
                "--source {want}: {} has the sources {}; `sim` records the simulated rig",
                rig.origin,
                names.join(", ")
            ),
        })
        .collect()
}

fn default_excitation() -> String {
    "chirp:from_hz=1,to_hz=30,amplitude_m=0.002,sweep_s=60".into()
}

fn build_source(rig: &Rig, spec: &SourceSpec, args: &RecordArgs) -> Result<Box<dyn Source>> {
    let sim = SimOptions {
        excitation: args.excitation.clone(),
        rate_hz: args.rate_hz,
        length_s: args.duration_s,
    };
    Ok(sources::build(rig, spec, &sim)?)
}
