//! Recording commands' shared arguments (`--chunk-ms`, `--viewer`), their
//! thin calls into [`rigscope::session`] (which owns the runtime, signals,
//! status line and the MCAP and counting sinks), the report a run prints,
//! and `replay` (`info` and `recover` are in `inspect`).

use super::inputs::InputNote;
use super::live::{IdentifyLiveArgs, LivePlan};
use anyhow::{Context, Result, bail};
use clap::Args;
use rigscope::pipeline::live_fit::LiveFitShared;
use rigscope::pipeline::overlay::OverlaySink;
use rigscope::pipeline::replay::{ReplayOptions, ReplaySource};
use rigscope::pipeline::{PipelineReport, SinkSpec, Source};
use rigscope::recording::{self, ChannelGroup, RecordingError, RecordingMeta, RecordingOptions};
use rigscope::rig::Rig;
use rigscope::session::{self, Session};
use rigscope::viewer::{ViewerOptions, ViewerTarget, live_view};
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

/// How a command asks for its live view.
pub struct ViewRequest<'a> {
    /// `--viewer` (`None`: no view).
    pub target: Option<&'a str>,
    /// What the view is called, e.g. "rigscope demo".
    pub title: String,
    /// `--force`: an existing `.rrd` is overwritten.
    pub force: bool,
    pub decimate: Option<f64>,
}

impl<'a> ViewRequest<'a> {
    pub fn new(target: &'a str, title: impl Into<String>, force: bool) -> ViewRequest<'a> {
        ViewRequest {
            target: Some(target),
            title: title.into(),
            force,
            decimate: None,
        }
    }

    pub fn decimate(mut self, args: &ViewerDecimateArgs) -> Result<ViewRequest<'a>> {
        if let Some(n) = args.viewer_decimate
            && !(n >= 2.0 && n.is_finite())
        {
            bail!("--viewer-decimate must be at least 2 points per second, got {n}");
        }
        self.decimate = args.viewer_decimate;
        Ok(self)
    }
}

/// What goes into every recording's metadata. The rig stored is the
/// effective one: the file with the `--set` overrides written in
/// (`Rig::effective_toml`), so a replay or an identification of the
/// recording uses the parameters it was made with. The overrides are also
/// listed: `extra.overrides` (space-joined, as before) and
/// `extra.overrides_json` (a JSON array of `key=value` strings, which
/// survives spaces in values). Should the overrides not write back, the
/// file as read is stored, `extra.rig_overrides_applied` says `false` with
/// the reason, and a warning says so.
pub fn meta(rig: &Rig, extra: BTreeMap<String, String>) -> RecordingMeta {
    let mut extra = extra;
    let mut rig_toml = rig.text.clone();
    if !rig.overrides.is_empty() {
        let sets: Vec<String> = rig.overrides.iter().map(|o| o.argument()).collect();
        extra.insert("overrides".into(), sets.join(" "));
        extra.insert(
            "overrides_json".into(),
            serde_json::Value::from(sets).to_string(),
        );
        match rig.effective_toml() {
            Ok(text) => {
                rig_toml = text;
                extra.insert("rig_overrides_applied".into(), "true".into());
            }
            Err(e) => {
                eprintln!(
                    "warning: the recording stores the rig file as read, without the --set \
                     overrides: {e}"
                );
                extra.insert("rig_overrides_applied".into(), format!("false: {e}"));
            }
        }
    }
    extra.insert("rig_origin".into(), rig.origin.clone());
    RecordingMeta {
        rig_toml,
        rig_name: rig.name.clone(),
        rigscope_version: env!("CARGO_PKG_VERSION").to_string(),
        command_line: std::env::args().collect(),
        start_time_ns: rigscope::pipeline::sim::now_ns(),
        extra,
    }
}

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
    conclude_noted(report, &[])
}

/// As [`conclude`], with what the command knows of its file sources (which
/// file, how its format was chosen) for the messages.
pub fn conclude_inputs(report: &mut PipelineReport, notes: &[InputNote]) -> Result<bool> {
    super::inputs::annotate(report, notes);
    conclude_noted(report, notes)
}

fn conclude_noted(report: &PipelineReport, notes: &[InputNote]) -> Result<bool> {
    for s in &report.sources {
        let dropped = if s.dropped_rows > 0 {
            format!(", DROPPED {} rows", s.dropped_rows)
        } else {
            String::new()
        };
        eprintln!(
            "source {}: {} rows in {} blocks{dropped}{}",
            s.name, s.rows, s.blocks, s.detail
        );
    }
    for e in &report.source_errors {
        eprintln!("source error: {}", super::inputs::name_file(e, notes));
    }
    for s in &report.sources {
        if let Some(summary) = super::inputs::rejected_summary(s) {
            eprintln!("{summary}");
        }
    }
    for (name, n) in &report.lossy_drops {
        if *n > 0 {
            eprintln!("{name}: fell behind, {n} rows not shown (recorded as events)");
        }
    }
    let mut failed = Vec::new();
    for (name, r) in &report.sinks {
        match r {
            // Each sink says what it did ("wrote recording X: ...",
            // "played X: ...", "live view ..."); one that only feeds the
            // command (a tap for its own summary) says nothing.
            Ok(summary) if summary.is_empty() => {}
            Ok(summary) => eprintln!("{summary}"),
            Err(e) => failed.push(format!("{name}: {e}")),
        }
    }
    if !failed.is_empty() {
        bail!("{}", failed.join("; "));
    }
    super::inputs::check(report, notes).map_err(anyhow::Error::msg)?;
    Ok(report.lost_rows() > 0 || !report.source_errors.is_empty())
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
    /// Live view: spawn | connect | connect=URL | save=FILE.rrd | none.
    #[arg(long, value_name = "TARGET", default_value = "none")]
    pub viewer: String,
    /// Rig for the view's model overlay and the live fit's starting values
    /// (default: the rig stored in the recording).
    #[arg(long, value_name = "FILE")]
    pub rig: Option<PathBuf>,
    /// Override one key of that rig; repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    #[command(flatten)]
    pub decimate: ViewerDecimateArgs,
    #[command(flatten)]
    pub mcap: McapArgs,
    #[command(flatten)]
    pub live: IdentifyLiveArgs,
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
        Err(e) if args.live.identify || !args.set.is_empty() => {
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
        Some(rig) => args.live.plan(rig)?,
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
        let options = args.mcap.options()?.for_file_input();
        sinks.push(mcap_sink_with_options(
            out, &args.mcap, options, &groups, &m, fit,
        )?);
    }
    if let Some(rig) = &view_rig {
        let title = format!("rigscope replay {}", args.file.display());
        let request =
            ViewRequest::new(&args.viewer, title, args.mcap.force).decimate(&args.decimate)?;
        sinks.extend(viewer_and_fit_sinks(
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
        l.print_summary(None);
    }
    Ok(lost)
}

/// `--viewer` parsed (`none`: `None`). A viewer needs a display: without
/// one (a CI runner, ssh without X), `spawn` saves to `fallback_rrd`
/// instead, as it does without a viewer, and says so.
pub fn resolve_viewer(text: &str, fallback_rrd: &Path) -> Result<Option<ViewerTarget>> {
    let Some(target) =
        ViewerTarget::parse(text).map_err(|e| anyhow::anyhow!("--viewer {text}: {e}"))?
    else {
        return Ok(None);
    };
    let headless = cfg!(target_os = "linux")
        && std::env::var_os("DISPLAY").is_none()
        && std::env::var_os("WAYLAND_DISPLAY").is_none();
    if target == ViewerTarget::Spawn && headless {
        eprintln!(
            "no display to open a viewer on: saving the live view to {} (open it with `rerun {}`)",
            fallback_rrd.display(),
            fallback_rrd.display()
        );
        return Ok(Some(ViewerTarget::Save(fallback_rrd.to_path_buf())));
    }
    Ok(Some(target))
}

/// The view's options for `rig`: power across the rig's load for every
/// voltage channel, a panel per parameter in `params`, an FRF tab per
/// channel the model overlay estimates one for; named, decimated and
/// allowed to overwrite as `request` says.
pub fn viewer_options(
    groups: &[ChannelGroup],
    rig: &Rig,
    fallback_rrd: PathBuf,
    params: Vec<String>,
    request: &ViewRequest,
) -> ViewerOptions {
    let defaults = ViewerOptions::default();
    let mut options = ViewerOptions {
        title: request.title.clone(),
        force: request.force,
        fallback_rrd,
        batch_s: 0.25,
        params,
        frf_channels: rigscope::pipeline::overlay::frf_channels(rig, groups),
        max_points_per_s: request.decimate.or(defaults.max_points_per_s),
        saved_max_points_per_s: request.decimate,
        ..defaults
    };
    // A rig without a model has no load: no power is derived.
    let Some(load_ohm) = rig.load_resistance_ohm() else {
        return options;
    };
    for g in groups {
        for c in &g.channels {
            if c.quantity == "voltage" {
                options.loads_ohm.insert(c.name.clone(), load_ohm);
            }
        }
    }
    options
}

/// The Rerun live view, from `--viewer` (`none` or absent: no view).
/// Power is derived for voltage channels across the rig's load.
/// With a view, the rig's model overlay runs beside it (`model/`,
/// `residual/`) when a base displacement is recorded.
pub fn viewer_sink(
    request: &ViewRequest,
    groups: &[ChannelGroup],
    rig: &Rig,
    fallback_rrd: PathBuf,
) -> Result<Vec<SinkSpec>> {
    viewer_and_fit_sinks(request, groups, rig, fallback_rrd, None)
}

/// The live view (as [`viewer_sink`]) and, with `live`, the live fit: its
/// estimates go to the view and the overlay runs them. A saved view and
/// its overlay are lossless sinks (every sample reaches the file); a
/// viewer's are lossy.
pub fn viewer_and_fit_sinks(
    request: &ViewRequest,
    groups: &[ChannelGroup],
    rig: &Rig,
    fallback_rrd: PathBuf,
    live: Option<&LivePlan>,
) -> Result<Vec<SinkSpec>> {
    let text = request.target.unwrap_or("none");
    let Some(target) = resolve_viewer(text, &fallback_rrd)? else {
        // No view: the live fit (if any) still runs, for the summary and
        // the recording.
        return live.map(|l| l.sink(groups, None)).into_iter().collect();
    };
    if rig.model.is_none() {
        eprintln!(
            "info: rig {} has no [model] table: the view shows the traces, without a model \
             overlay, model FRF lines or derived power",
            rig.origin
        );
    }
    let params = live.map(|l| l.names()).unwrap_or_default();
    let options = viewer_options(groups, rig, fallback_rrd, params, request);
    let view = live_view(groups, &target, &options).with_context(|| format!("--viewer {text}"))?;
    if let Some(notice) = &view.notice {
        eprintln!("{notice}");
    }
    let overlay_policy = view.spec.policy;
    let mut sinks = vec![view.spec];
    if let Some(l) = live {
        sinks.push(l.sink(groups, Some(view.handle.clone()))?);
    }
    if let Some(overlay) = OverlaySink::new(rig, groups, std::sync::Arc::new(view.handle)) {
        let overlay = match live {
            Some(l) => overlay.follow(l.shared.clone()),
            None => overlay,
        };
        sinks.push(SinkSpec {
            name: "model overlay".into(),
            policy: overlay_policy,
            sink: Box::new(overlay),
        });
    }
    Ok(sinks)
}
