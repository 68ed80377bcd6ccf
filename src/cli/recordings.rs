//! Recording commands' shared arguments (`--chunk-ms`, `--viewer`), their
//! thin calls into [`rigscope::session`] (which owns the runtime, signals,
//! status line, the MCAP, counting and view sinks and the run's
//! conclusion), the printing of that conclusion, and `replay` (`info` and
//! `recover` are in `inspect`).

use super::live::{IdentifyLiveArgs, print_summary};
use anyhow::{Context, Result, bail};
use clap::Args;
use rigscope::pipeline::live_fit::LiveFitShared;
use rigscope::pipeline::replay::{ReplayOptions, ReplaySource};
use rigscope::pipeline::{PipelineReport, SinkSpec, Source};
use rigscope::recording::{self, ChannelGroup, RecordingError, RecordingMeta, RecordingOptions};
use rigscope::rig::Rig;
use rigscope::session::InputNote;
use rigscope::session::{self, Session};
pub use rigscope::session::{ViewRequest, resolve_viewer, viewer_options};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Exit code for "finished, but data was lost" (drops recorded).
pub use rigscope::session::EXIT_DATA_LOST;

/// `--chunk-ms`, shared by every command that writes MCAP.
#[derive(Args, Debug, Clone)]
pub struct McapArgs {
    /// Close an MCAP chunk (and flush it to disk) at least this often, in
    /// ms of data: a crash loses at most this much. 10 to 1000. Commands
    /// whose input is a file or the simulator (simulate, convert, replay
    /// --out) also fill each chunk to 1 MiB first.
    #[arg(long, default_value_t = 100, value_name = "MS")]
    pub chunk_ms: u64,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
}

impl McapArgs {
    pub fn options(&self) -> Result<RecordingOptions> {
        if !(10..=1000).contains(&self.chunk_ms) {
            bail!(
                "--chunk-ms must be between 10 and 1000, got {}",
                self.chunk_ms
            );
        }
        Ok(RecordingOptions {
            chunk_interval_ns: self.chunk_ms as i64 * 1_000_000,
            ..RecordingOptions::default()
        })
    }
}

/// The live view, the MCAP options and the live fit: the flags `record`
/// and `replay` share.
#[derive(Args, Debug)]
pub struct ViewFitArgs {
    /// Live view: spawn | connect | connect=URL | save=FILE.rrd | none.
    #[arg(long, value_name = "TARGET", default_value = "none")]
    pub viewer: String,
    #[command(flatten)]
    pub decimate: ViewerDecimateArgs,
    #[command(flatten)]
    pub mcap: McapArgs,
    #[command(flatten)]
    pub live: IdentifyLiveArgs,
}

impl ViewFitArgs {
    /// The view these flags ask for, called `title`.
    pub fn request(&self, title: String) -> Result<ViewRequest<'_>> {
        Ok(ViewRequest::new(&self.viewer, title, self.mcap.force)
            .decimate(self.decimate.viewer_decimate)?)
    }
}

/// `--viewer-decimate`, shared by every command with a live view.
#[derive(Args, Debug, Clone, Default)]
pub struct ViewerDecimateArgs {
    /// Thin the live view to at most N points per second per channel (a
    /// min/max envelope that keeps every peak). Without it a saved view
    /// (save=FILE.rrd, or spawn's fallback file) holds every sample, and a
    /// viewer (spawn, connect) gets at most 5000 and is thinned further
    /// when it falls behind.
    #[arg(long, value_name = "N")]
    pub viewer_decimate: Option<f64>,
}

pub use rigscope::session::recording_meta as meta;

/// The MCAP file sink of a command whose input is a file or the simulator
/// (`simulate`, `convert`): chunks of at least 1 MiB
/// (`RecordingOptions::for_file_input`), since a crash loses nothing the
/// input does not still hold.
pub fn mcap_sink(
    path: &Path,
    args: &McapArgs,
    groups: &[ChannelGroup],
    meta: &RecordingMeta,
) -> Result<SinkSpec> {
    let options = args.options()?.for_file_input();
    mcap_sink_with_options(path, args, options, groups, meta, None)
}

/// The MCAP file sink; with `fit`, the live identification's result is
/// written into it (metadata `rigscope.identification`) when it finishes.
pub fn mcap_sink_with_fit(
    path: &Path,
    args: &McapArgs,
    groups: &[ChannelGroup],
    meta: &RecordingMeta,
    fit: Option<Arc<LiveFitShared>>,
) -> Result<SinkSpec> {
    mcap_sink_with_options(path, args, args.options()?, groups, meta, fit)
}

fn mcap_sink_with_options(
    path: &Path,
    args: &McapArgs,
    options: RecordingOptions,
    groups: &[ChannelGroup],
    meta: &RecordingMeta,
    fit: Option<Arc<LiveFitShared>>,
) -> Result<SinkSpec> {
    session::mcap_sink(path, args.force, groups, meta, options, fit)
        .map_err(|e| match e {
            RecordingError::Exists { path } => anyhow::anyhow!(
                "{} already exists; pass --force to overwrite it",
                path.display()
            ),
            e => anyhow::Error::new(e),
        })
        .with_context(|| format!("cannot start recording {}", path.display()))
}

/// Run the pipeline as a [`Session`]: Ctrl-C / SIGTERM finish every file,
/// a second one aborts; `duration_s` stops it too.
pub fn run_pipeline(
    sources: Vec<Box<dyn Source>>,
    sinks: Vec<SinkSpec>,
    duration_s: Option<f64>,
) -> Result<PipelineReport> {
    run_pipeline_with_status(sources, sinks, duration_s, false)
}

/// As [`run_pipeline`], with a live status line on stderr when `status`
/// and stderr is a terminal.
pub fn run_pipeline_with_status(
    sources: Vec<Box<dyn Source>>,
    sinks: Vec<SinkSpec>,
    duration_s: Option<f64>,
    status: bool,
) -> Result<PipelineReport> {
    let outcome = Session::new(sources)
        .sinks(sinks)
        .duration_s(duration_s)
        .status(status)
        .run()?;
    Ok(outcome.report)
}

/// Print the report; error when a sink failed, or (never silent) when the
/// run decoded no samples or a source rejected most of its input; `Ok(true)`
/// when data was lost.
pub fn conclude(report: &PipelineReport) -> Result<bool> {
    print_conclusion(session::conclude(report, &[]))
}

/// As [`conclude`], with what the command knows of its file sources (which
/// file, how its format was chosen) for the messages.
pub fn conclude_inputs(report: &mut PipelineReport, notes: &[InputNote]) -> Result<bool> {
    print_conclusion(session::conclude_inputs(report, notes))
}

fn print_conclusion(c: session::Conclusion) -> Result<bool> {
    for line in &c.lines {
        eprintln!("{line}");
    }
    match c.failure {
        Some(why) => bail!("{why}"),
        None => Ok(c.lost),
    }
}

#[derive(Args, Debug)]
#[command(after_help = "\
Examples:
  rigscope replay recordings/shaker-table-3-1.mcap --max-speed
  rigscope replay recordings/shaker-table-3-1.mcap --speed 4 --from-s 10 \\
      --to-s 20 --out slice.mcap
  rigscope replay recordings/shaker-table-3-1.mcap --speed 10 --viewer spawn
  rigscope replay recordings/shaker-table-3-1.mcap --max-speed --identify \\
      --rig rigs/thesis-2dof-halbach.toml")]
pub struct ReplayArgs {
    /// The recording to play.
    pub file: PathBuf,
    /// Play at this many times real time (default 1).
    #[arg(long, value_name = "X", conflicts_with = "max_speed")]
    pub speed: Option<f64>,
    /// Play as fast as possible.
    #[arg(long)]
    pub max_speed: bool,
    /// Start of the slice, seconds from the first sample.
    #[arg(long, value_name = "T0")]
    pub from_s: Option<f64>,
    /// End of the slice, seconds from the first sample.
    #[arg(long, value_name = "T1")]
    pub to_s: Option<f64>,
    /// Re-record what is played into this MCAP file.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Rig for the view's model overlay and the live fit's starting values
    /// (default: the rig stored in the recording).
    #[arg(long, value_name = "FILE")]
    pub rig: Option<PathBuf>,
    /// Override one key of that rig; repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    #[command(flatten)]
    pub view: ViewFitArgs,
}

/// The rig a replay's view and live fit use: `--rig`, else the recording's
/// own (with `--set` applied to either).
fn replay_rig(args: &ReplayArgs, rig_toml: &str) -> Result<Option<Rig>> {
    if let Some(path) = &args.rig {
        return super::load_rig(path, &args.set).map(Some);
    }
    let origin = format!("<rig stored in {}>", args.file.display());
    let overrides = super::parse_overrides(&args.set)?;
    match Rig::parse(rig_toml, &origin, &overrides) {
        Ok(rig) => Ok(Some(rig)),
        Err(e) if args.view.live.identify || !args.set.is_empty() => {
            Err(anyhow::Error::new(e)
                .context("the recording's rig cannot be used; pass --rig FILE"))
        }
        Err(_) => Ok(None),
    }
}

/// Opens a recording for streaming, with the error a user can act on.
pub fn open_recording(path: &Path) -> Result<recording::RecordingReader<std::fs::File>> {
    let file =
        std::fs::File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    recording::RecordingReader::open(file).with_context(|| {
        format!(
            "{} is not a readable recording (try `rigscope info` or `rigscope recover`)",
            path.display()
        )
    })
}

pub fn replay(args: &ReplayArgs) -> Result<bool> {
    let rec = open_recording(&args.file)?;
    let speed = match (args.max_speed, args.speed) {
        (true, _) => None,
        (false, Some(x)) if x > 0.0 && x.is_finite() => Some(x),
        (false, Some(x)) => bail!("--speed must be > 0, got {x}"),
        (false, None) => Some(1.0),
    };
    if let (Some(a), Some(b)) = (args.from_s, args.to_s)
        && b <= a
    {
        bail!("--to-s ({b}) must be after --from-s ({a})");
    }
    let rig_toml = rec.meta().rig_toml.clone();
    let source = ReplaySource {
        name: "replay".into(),
        reader: rec,
        options: ReplayOptions {
            speed,
            from_s: args.from_s,
            to_s: args.to_s,
        },
    };
    let groups = source.groups();
    let view_rig = replay_rig(args, &rig_toml)?;
    let live = match &view_rig {
        Some(rig) => args.view.live.plan(rig)?,
        None => None,
    };
    let mut sinks = vec![session::counting_sink(&args.file)];
    if let Some(out) = &args.out {
        let mut extra = BTreeMap::new();
        extra.insert("replayed_from".into(), args.file.display().to_string());
        let m = match &view_rig {
            Some(r) => meta(r, extra),
            None => RecordingMeta {
                rig_toml: rig_toml.clone(),
                rig_name: "unknown".into(),
                rigscope_version: env!("CARGO_PKG_VERSION").into(),
                command_line: std::env::args().collect(),
                start_time_ns: rigscope::pipeline::sim::now_ns(),
                extra,
            },
        };
        // The re-recorded file gets the live fit's result.
        let fit = live.as_ref().map(|l| l.shared.clone());
        // A replay's input is a file: chunks fill to 1 MiB, as `mcap_sink`'s.
        let options = args.view.mcap.options()?.for_file_input();
        sinks.push(mcap_sink_with_options(
            out,
            &args.view.mcap,
            options,
            &groups,
            &m,
            fit,
        )?);
    }
    if let Some(rig) = &view_rig {
        let title = format!("rigscope replay {}", args.file.display());
        let request = args.view.request(title)?;
        sinks.extend(session::view_sinks(
            &request,
            &groups,
            rig,
            args.file.with_extension("rrd"),
            live.as_ref(),
        )?);
    }
    let report = run_pipeline(vec![Box::new(source)], sinks, None)?;
    let lost = conclude(&report)?;
    if let Some(l) = &live {
        print_summary(l, None);
    }
    Ok(lost)
}
