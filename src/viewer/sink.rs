//! [`RerunSink`]: sample blocks and events in, Rerun commands out. It
//! turns each block into per-channel columns (decimated when asked to or,
//! for a viewer, when behind), derived channels and, every few seconds,
//! spectra; batches them over about `batch_s` of source time; and hands
//! them to the worker (see `worker`, which coalesces them into large
//! chunks) through a bounded queue. For a viewer (spawn, connect) it drops
//! and counts when the queue is full, never blocks, and `finish` waits at
//! most `flush_timeout`. A saved view (an `.rrd` file, memory) is lossless:
//! it waits for the queue, and the pipeline treats it as a lossless sink.

use super::decimate::{Decimation, StreamingEnvelope, decimate_min_max};
use super::derived::{self, DerivedState};
use super::frfplot::{self, FrfView};
use super::layout::{self, Layout, Trace};
use super::spectrum::{AmplitudeSpectrum, RollingSpectrum};
use super::worker::{self, Command};
use super::{ViewerError, ViewerTarget};
use crate::pipeline::Sink;
use crate::recording::{ChannelGroup, Event, EventKind, SampleBlock};
use crossbeam_channel::{Sender, TrySendError};
use realfft::RealFftPlanner;
use rerun::components::TextLogLevel;
use std::collections::{HashMap, HashSet};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

mod handle;
mod pipeline_sink;
mod road;
mod steps;
pub use pipeline_sink::RerunSinkError;
pub use steps::step_color;

/// How the live view behaves. `Default` is what `--viewer` uses.
#[derive(Clone, Debug)]
pub struct ViewerOptions {
    pub app_id: String,
    /// What the view is, e.g. "rigscope demo": the recording's name and
    /// the heading of its channel table.
    pub title: String,
    /// Overwrite an existing `.rrd` (otherwise refused, as every output).
    pub force: bool,
    /// Load resistance per voltage channel name, for `derived/<ch>_power`.
    pub loads_ohm: HashMap<String, f64>,
    /// Ceiling on points per second per channel (`None`: all, unless a
    /// viewer falls behind; a saved view never decimates on its own).
    pub max_points_per_s: Option<f64>,
    /// The same for a saved view (`.rrd`): `None`, every sample, unless
    /// asked (`--viewer-decimate`).
    pub saved_max_points_per_s: Option<f64>,
    /// A saved view's computed series at most this many points per second,
    /// as min/max envelopes: model overlays this many, residuals and power
    /// half, energy (smooth) a tenth. They are not samples, and at full
    /// rate they would make the file several times its recording (`None`:
    /// full rate).
    pub saved_computed_points_per_s: Option<f64>,
    /// Whether to decimate harder when the view falls behind (off for the
    /// benchmark, which measures the full-rate path).
    pub adapt_when_behind: bool,
    /// Length of the rolling spectrum and how often it is recomputed
    /// (`spectrum_window_s` 0: no spectra).
    pub spectrum_window_s: f64,
    pub spectrum_every_s: f64,
    /// A saved view's spectra at most this often, s: each is a whole
    /// drawing (line, grid, labels), about 6 kB in the file, and one every
    /// 2 s of four channels was a tenth of the demo's `.rrd`.
    pub saved_spectrum_every_s: f64,
    /// Highest frequency the spectra may show (`None`: Nyquist). Within
    /// it, each spectrum's axis spans its content (see
    /// [`frfplot::spectrum_top_hz`]): rig and vehicle dynamics live well
    /// below the sample rate's Nyquist frequency.
    pub spectrum_max_hz: Option<f64>,
    /// Source time collected per channel before it is sent.
    pub batch_s: f64,
    /// Commands queued for the worker at most.
    pub queue: usize,
    /// How long `finish` waits for a viewer (gRPC targets; files and
    /// memory are always finished).
    pub flush_timeout: Duration,
    /// Where `Spawn` saves when no viewer can be started.
    pub fallback_rrd: PathBuf,
    /// The `rerun` executable for `Spawn` (`None`: from `PATH`).
    pub rerun_executable: Option<String>,
    /// The port a spawned viewer listens on, and how long to wait for it
    /// before saving to `fallback_rrd` instead.
    pub spawn_port: u16,
    pub spawn_wait: Duration,
    /// Channels the model overlay estimates an FRF for (one tab each).
    pub frf_channels: Vec<String>,
    /// Whether to show the events log (left out where nothing is logged).
    pub show_events: bool,
    /// Parameters a live fit will stream (`params/<key>`), one panel each.
    pub params: Vec<String>,
    /// The corners of the live road panel (`pipeline::road::road_corners`;
    /// none: no Road tab).
    pub road_corners: Vec<String>,
    /// Whether damper loops will be drawn (a "Loops" tab).
    pub loops: bool,
}

impl Default for ViewerOptions {
    fn default() -> Self {
        ViewerOptions {
            app_id: "rigscope".to_string(),
            title: "rigscope live view".to_string(),
            force: false,
            loads_ohm: HashMap::new(),
            max_points_per_s: Some(5_000.0),
            saved_max_points_per_s: None,
            saved_computed_points_per_s: Some(SAVED_COMPUTED_POINTS_PER_S),
            adapt_when_behind: true,
            spectrum_window_s: 4.0,
            spectrum_every_s: 2.0,
            saved_spectrum_every_s: SAVED_SPECTRUM_EVERY_S,
            spectrum_max_hz: None,
            batch_s: 0.1,
            queue: 256,
            flush_timeout: Duration::from_secs(1),
            fallback_rrd: std::env::temp_dir()
                .join(format!("rigscope-live-{}.rrd", std::process::id())),
            rerun_executable: None,
            spawn_port: 9876,
            spawn_wait: Duration::from_secs(5),
            frf_channels: Vec::new(),
            show_events: true,
            params: Vec::new(),
            road_corners: Vec::new(),
            loops: false,
        }
    }
}

/// See [`ViewerOptions::saved_computed_points_per_s`]: 60 min/max pairs
/// a second draw the envelope of rig dynamics up to a few tens of Hz
/// (the demo's sweep ends at 30 Hz: a bucket spans half its period).
/// Every computed point costs about 18 bytes in the file, as much as a
/// sample: at 150 the demo's `.rrd` was 3.05 times its MCAP, over the
/// 3x target.
pub const SAVED_COMPUTED_POINTS_PER_S: f64 = 120.0;

/// Shares of [`ViewerOptions::saved_computed_points_per_s`] per kind of
/// computed series: the model overlay at the full rate (it is what one
/// compares the trace with), residuals at 0.15 (noise around zero),
/// power at a quarter (a positive envelope), the energy (smooth, rising)
/// at a twentieth.
pub const MODEL_SHARE: f64 = 1.0;
pub const RESIDUAL_SHARE: f64 = 0.15;
pub const POWER_SHARE: f64 = 0.25;
pub const ENERGY_SHARE: f64 = 0.05;

/// See [`ViewerOptions::saved_spectrum_every_s`].
pub const SAVED_SPECTRUM_EVERY_S: f64 = 4.0;

/// How long a saved view's `finish` waits for the overlay and the live
/// fit to send their last data (the handles they hold to be dropped).
pub const PRODUCERS_WAIT: Duration = Duration::from_secs(120);

/// Thinning of a saved view's computed series: `max` points per second
/// times a share per kind (`None`: none).
#[derive(Clone, Copy, Debug)]
struct Thinning(Option<f64>);

impl Thinning {
    fn bucket(&self, share: f64, rate_hz: f64) -> usize {
        Decimation::new(self.0.map(|m| m * share)).bucket(rate_hz)
    }
}

/// How the final flush went.
#[derive(Clone, Debug, PartialEq)]
pub enum FlushOutcome {
    Flushed,
    /// The viewer did not take the data within the flush timeout; the
    /// worker was left behind (it ends with the process).
    TimedOut,
    /// Rerun reported an error (e.g. the connection failed).
    Failed(String),
}

/// Counts of what the view got and missed.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ViewStats {
    pub blocks: u64,
    pub samples_in: u64,
    /// Points sent (after decimation), measured and derived.
    pub points_sent: u64,
    /// Points the worker queue had no room for.
    pub points_dropped: u64,
    /// Rows the router dropped before they reached this sink (seen as gaps
    /// in the blocks' sequence numbers).
    pub rows_missed: u64,
    pub events: u64,
    pub spectra: u64,
    /// The decimation factor for falling behind, at the end.
    pub behind_factor: usize,
}

/// What `finish` found.
#[derive(Clone, Debug)]
pub struct Finished {
    pub outcome: FlushOutcome,
    pub stats: ViewStats,
    pub file: Option<PathBuf>,
    pub first_error: Option<String>,
}

impl Finished {
    pub fn summary(&self) -> String {
        let s = &self.stats;
        let flush = match &self.outcome {
            FlushOutcome::Flushed => "flushed".to_string(),
            FlushOutcome::TimedOut => "viewer did not answer; gave up waiting".to_string(),
            FlushOutcome::Failed(e) => format!("flush failed: {e}"),
        };
        let file = self
            .file
            .as_ref()
            .map(|f| format!(" to {}", f.display()))
            .unwrap_or_default();
        format!(
            "live view{file}: {} samples in, {} points sent, {} dropped, {} rows missed; {flush}",
            s.samples_in, s.points_sent, s.points_dropped, s.rows_missed
        )
    }
}

/// A clonable handle for the parts of the program that add to the view
/// while the sink itself belongs to the pipeline: model overlays and
/// parameter estimates. Lossy or lossless like the sink: for a viewer,
/// what the queue has no room for is dropped and counted; a saved view
/// waits.
#[derive(Clone)]
pub struct ViewerHandle {
    tx: Sender<Command>,
    lossless: bool,
    /// Thinning of computed series (saved views).
    computed: Thinning,
    /// One per clone: a saved view's `finish` waits for the others to go.
    users: Arc<()>,
    layout: Arc<Layout>,
    dropped: Arc<AtomicU64>,
    styled_params: Arc<Mutex<HashSet<String>>>,
    /// Per thinned overlay entity: the samples of its last, partial bucket.
    envelopes: Arc<Mutex<HashMap<rerun::EntityPath, StreamingEnvelope>>>,
    /// Stepped-sine points and damper loops so far (see `steps`).
    steps: Arc<Mutex<steps::StepBook>>,
}

/// The sample rate of timestamps `t` (NaN for fewer than two).
fn rate_of(t: &[i64]) -> f64 {
    match (t.first(), t.last()) {
        (Some(a), Some(z)) if z > a => (t.len() - 1) as f64 * 1e9 / (z - a) as f64,
        _ => f64::NAN,
    }
}

/// Points collected for one trace since the last send.
#[derive(Default)]
struct Pending {
    t_ns: Vec<i64>,
    values: Vec<f64>,
    /// A thinned (computed) trace's last, partial bucket.
    envelope: StreamingEnvelope,
}

/// Per channel group: where its blocks stand.
struct GroupState {
    next_seq: Option<u64>,
    rate_hz: f64,
    derived: DerivedState,
    spectra: Vec<RollingSpectrum>,
    /// Per channel: the spectrum axis so far (it only grows, so the
    /// panel does not jump).
    spectrum_top_hz: Vec<f64>,
}

/// The live-view sink.
pub struct RerunSink {
    groups: Vec<ChannelGroup>,
    layout: Arc<Layout>,
    state: Vec<GroupState>,
    /// Per group: measured traces then derived ones.
    pending: Vec<Vec<Pending>>,
    batch_start_ns: Option<i64>,
    batch_ns: i64,
    decimation: Decimation,
    /// For derived channels (saved views thin them; see the handle's).
    computed: Thinning,
    spectrum_max_hz: Option<f64>,
    adapt: bool,
    calm_blocks: u32,
    planner: RealFftPlanner<f64>,
    handle: ViewerHandle,
    queue: usize,
    flush_timeout: Duration,
    worker: Option<std::thread::JoinHandle<()>>,
    error: Arc<Mutex<Option<String>>>,
    memory: Option<rerun::sink::MemorySinkStorage>,
    file: Option<PathBuf>,
    notice: Option<String>,
    /// Whether the stream goes to a viewer over gRPC.
    remote: bool,
    /// A saved view: waits for the worker instead of dropping.
    lossless: bool,
    stats: ViewStats,
    /// The label last shown per (group, channel) with value labels.
    last_label: HashMap<(usize, usize), String>,
}

impl RerunSink {
    /// Open the view of `groups` (in the pipeline's group order) on `target`.
    pub fn new(
        groups: &[ChannelGroup],
        target: &ViewerTarget,
        options: &ViewerOptions,
    ) -> Result<Self, ViewerError> {
        let plans: Vec<_> = groups
            .iter()
            .map(|g| derived::plan(g, &options.loads_ohm))
            .collect();
        let mut layout = Layout::new(groups, &plans);
        layout.params = options.params.clone();
        layout.title = options.title.clone();
        layout.frf_channels = options.frf_channels.clone();
        layout.show_events = options.show_events;
        layout.show_loops = options.loops;
        layout.show_spectra = options.spectrum_window_s > 0.0;
        layout.spectrum_window_s = options.spectrum_window_s;
        layout.road_corners = options.road_corners.clone();
        let layout = Arc::new(layout);
        let opened = worker::open(target, options)?;
        worker::send_preamble(
            &opened.rec,
            layout.about_markdown(groups),
            layout::blueprint(&layout),
        )?;
        // A file holds every sample; a viewer (and the tests' memory
        // target) keeps up or drops.
        let lossless = opened.file.is_some();
        let (tx, rx) = crossbeam_channel::bounded(options.queue.max(8));
        let error = Arc::new(Mutex::new(None));
        let worker = {
            let (rec, remote, error) = (opened.rec, opened.remote, error.clone());
            let partial = opened.partial.clone().zip(opened.file.clone());
            std::thread::Builder::new()
                .name("rerun view".to_string())
                .spawn(move || worker::run(rec, remote, partial, rx, error))
                .map_err(|e| ViewerError::Send(format!("cannot start the Rerun worker: {e}")))?
        };
        let spectrum_every_s = if lossless {
            options.spectrum_every_s.max(options.saved_spectrum_every_s)
        } else {
            options.spectrum_every_s
        };
        let state = groups
            .iter()
            .zip(plans)
            .map(|(g, plan)| GroupState {
                next_seq: None,
                rate_hz: f64::NAN,
                derived: DerivedState::new(plan),
                spectra: (0..g.channels.len())
                    .map(|_| RollingSpectrum::new(options.spectrum_window_s, spectrum_every_s))
                    .collect(),
                spectrum_top_hz: vec![0.0; g.channels.len()],
            })
            .collect();
        let pending = layout
            .signals
            .iter()
            .zip(&layout.derived)
            .map(|(s, d)| (0..s.len() + d.len()).map(|_| Pending::default()).collect())
            .collect();
        let computed = Thinning(if lossless {
            options.saved_computed_points_per_s
        } else {
            None
        });
        let handle = ViewerHandle {
            tx,
            lossless,
            computed,
            users: Arc::new(()),
            layout: layout.clone(),
            dropped: Arc::new(AtomicU64::new(0)),
            styled_params: Arc::new(Mutex::new(HashSet::new())),
            envelopes: Arc::new(Mutex::new(HashMap::new())),
            steps: Arc::new(Mutex::new(steps::StepBook::default())),
        };
        let sink = RerunSink {
            groups: groups.to_vec(),
            layout,
            state,
            pending,
            batch_start_ns: None,
            batch_ns: (options.batch_s.max(0.0) * 1e9) as i64,
            decimation: Decimation::new(if opened.file.is_some() {
                options.saved_max_points_per_s
            } else {
                options.max_points_per_s
            }),
            computed,
            spectrum_max_hz: options.spectrum_max_hz,
            adapt: options.adapt_when_behind && !lossless,
            calm_blocks: 0,
            planner: RealFftPlanner::new(),
            handle,
            queue: options.queue.max(8),
            flush_timeout: options.flush_timeout,
            worker: Some(worker),
            error,
            memory: opened.memory,
            file: opened.file,
            notice: opened.notice,
            remote: opened.remote,
            lossless,
            stats: ViewStats::default(),
            last_label: HashMap::new(),
        };
        sink.send_styles();
        Ok(sink)
    }

    /// Something to tell the user (e.g. "no viewer; saved to ... instead").
    pub fn notice(&self) -> Option<&str> {
        self.notice.as_deref()
    }

    /// A handle for overlays and parameters that outlives the move of the
    /// sink into the pipeline.
    pub fn handle(&self) -> ViewerHandle {
        self.handle.clone()
    }

    /// See [`ViewerHandle::log_overlay`].
    pub fn log_overlay(
        &self,
        channel: &str,
        t_ns: &[i64],
        model: &[f64],
        measured: &[f64],
    ) -> Result<(), ViewerError> {
        self.handle.log_overlay(channel, t_ns, model, measured)
    }

    /// See [`ViewerHandle::log_parameter`].
    pub fn log_parameter(&self, key: &str, t_ns: i64, value: f64, lo: f64, hi: f64) {
        self.handle.log_parameter(key, t_ns, value, lo, hi)
    }

    /// The in-memory messages of a `Memory` target.
    pub fn memory(&self) -> Option<rerun::sink::MemorySinkStorage> {
        self.memory.clone()
    }

    pub fn stats(&self) -> &ViewStats {
        &self.stats
    }

    /// Whether this view holds every sample (saved to a file or memory):
    /// the pipeline must then treat it as a lossless sink.
    pub fn is_lossless(&self) -> bool {
        self.lossless
    }

    fn send_styles(&self) {
        let style = |path, name, color, width| {
            self.handle.push(Command::Style {
                path,
                name,
                color,
                width,
            });
        };
        let overlaid = |t: &Trace| {
            self.layout.frf_channels.is_empty() || self.layout.frf_channels.contains(&t.leaf)
        };
        for t in self.layout.signals.iter().flatten() {
            style(t.path.clone(), t.label(), t.color, 1.5);
            if !overlaid(t) {
                continue;
            }
            style(
                layout::model_path(&t.leaf),
                format!("{} model [{}]", t.leaf, t.unit),
                layout::model_color(t.color),
                1.5,
            );
            style(
                layout::residual_path(&t.leaf),
                format!("{} residual [{}]", t.leaf, t.unit),
                layout::residual_color(t.color),
                1.0,
            );
        }
        for t in self.layout.derived.iter().flatten() {
            style(t.path.clone(), t.label(), t.color, 1.5);
        }
        self.handle.send_road_styles();
    }

    /// A `labels/<channel>` text line whenever a labelled channel's label
    /// changes (a value without a label shows as the number).
    fn log_labels(&mut self, block: &SampleBlock) {
        let g = usize::from(block.group);
        let group = &self.groups[g];
        let n = group.channels.len();
        for (c, ch) in group.channels.iter().enumerate() {
            let Some(labels) = &ch.labels else { continue };
            for (k, t) in block.t_source_ns.iter().enumerate() {
                let v = block.values[k * n + c];
                if v.is_nan() {
                    continue;
                }
                let key = v.to_string();
                let text = labels.get(&key).cloned().unwrap_or(key);
                if self.last_label.get(&(g, c)) == Some(&text) {
                    continue;
                }
                self.last_label.insert((g, c), text.clone());
                let path = rerun::EntityPath::from(format!("labels/{}", ch.name));
                if !self.handle.push(Command::Label {
                    path,
                    t_ns: *t,
                    text,
                }) {
                    self.stats.points_dropped += 1;
                }
            }
        }
    }

    fn text(&mut self, t_ns: i64, level: &'static str, text: String) {
        if !self.handle.push(Command::Text { t_ns, level, text }) {
            self.stats.points_dropped += 1;
        }
    }

    /// Rows missing between blocks mean the router dropped for us.
    fn check_sequence(&mut self, block: &SampleBlock) {
        let g = usize::from(block.group);
        let expected = self.state[g].next_seq.replace(block.next_seq());
        let Some(expected) = expected else { return };
        if block.first_seq <= expected {
            return;
        }
        let missed = block.first_seq - expected;
        self.stats.rows_missed += missed;
        self.calm_blocks = 0;
        let more = self.adapt && self.decimation.fell_behind();
        let t = block
            .t_source_ns
            .first()
            .copied()
            .unwrap_or(block.t_host_ns);
        let bucket = self.decimation.bucket(self.state[g].rate_hz);
        let note = if more {
            format!("; decimating 1:{bucket}")
        } else {
            String::new()
        };
        let text = format!(
            "[{}] live view fell behind: {missed} rows not shown (seq {expected}..={}){note}",
            self.groups[g].name,
            block.first_seq - 1
        );
        self.text(t, TextLogLevel::WARN, text);
    }

    /// Raise decimation while the worker queue is over half full, lower it
    /// after a calm stretch.
    fn adapt_to_queue(&mut self) {
        if !self.adapt {
            return;
        }
        if self.handle.tx.len() > self.queue / 2 {
            self.calm_blocks = 0;
            self.decimation.fell_behind();
        } else {
            self.calm_blocks += 1;
            if self.calm_blocks >= 64 {
                self.calm_blocks = 0;
                self.decimation.caught_up();
            }
        }
    }

    fn add_block(&mut self, block: &SampleBlock, channels: usize) {
        let g = usize::from(block.group);
        let t = &block.t_source_ns;
        if t.len() > 1 {
            let span_s = (t[t.len() - 1] - t[0]) as f64 / 1e9;
            if span_s > 0.0 {
                self.state[g].rate_hz = (t.len() - 1) as f64 / span_s;
            }
        }
        let bucket = self.decimation.bucket(self.state[g].rate_hz);
        let columns: Vec<Vec<f64>> = (0..channels)
            .map(|c| block.column(c, channels).collect())
            .collect();
        let derived = self.state[g].derived.compute(t, |i| columns[i].clone());
        let rate = self.state[g].rate_hz;
        for (k, col) in columns.iter().chain(&derived).enumerate() {
            let thin = match k.checked_sub(channels) {
                None => 1,
                Some(d) if self.layout.derived[g][d].family == "energy" => {
                    self.computed.bucket(ENERGY_SHARE, rate)
                }
                Some(_) => self.computed.bucket(POWER_SHARE, rate),
            };
            let p = &mut self.pending[g][k];
            // Computed series are thinned across blocks (a block may be
            // 10 rows), measured ones decimated only when asked or behind.
            let (td, vd) = if thin > bucket {
                p.envelope.set_bucket(thin);
                p.envelope.push(t, col)
            } else {
                decimate_min_max(t, col, bucket)
            };
            p.t_ns.extend_from_slice(&td);
            p.values.extend_from_slice(&vd);
        }
        for (c, col) in columns.iter().enumerate() {
            if let Some(s) = self.state[g].spectra[c].push(&mut self.planner, t, col) {
                let trace = self.layout.signals[g][c].clone();
                let freqs = s.frequencies_hz();
                let top = frfplot::spectrum_top_hz(&freqs, &s.amplitude);
                let top = match self.spectrum_max_hz {
                    Some(f) if f > 0.0 => top.min(f),
                    _ => top,
                };
                let shown = &mut self.state[g].spectrum_top_hz[c];
                *shown = shown.max(top);
                let top = *shown;
                self.send_spectrum(&trace, s, &freqs, top);
            }
        }
    }

    fn send_spectrum(&mut self, trace: &Trace, s: AmplitudeSpectrum, freqs: &[f64], top: f64) {
        let unit = if trace.unit.is_empty() {
            "unit"
        } else {
            &trace.unit
        };
        let drawing =
            frfplot::spectrum_drawing(&trace.leaf, unit, trace.color, freqs, &s.amplitude, top);
        self.stats.spectra += 1;
        let cmd = Command::Plot {
            path: layout::spectrum_path(&trace.leaf),
            t_ns: s.t_ns,
            drawing,
        };
        if !self.handle.push(cmd) {
            self.stats.points_dropped += 1;
        }
    }

    /// Send what has been collected.
    fn flush_pending(&mut self) {
        self.batch_start_ns = None;
        let mut behind = false;
        for (g, group) in self.pending.iter_mut().enumerate() {
            let traces = self.layout.signals[g].iter().chain(&self.layout.derived[g]);
            for (p, trace) in group.iter_mut().zip(traces) {
                if p.t_ns.is_empty() {
                    continue;
                }
                let n = p.t_ns.len() as u64;
                let cmd = Command::Columns {
                    path: trace.path.clone(),
                    t_ns: std::mem::take(&mut p.t_ns),
                    values: std::mem::take(&mut p.values),
                };
                let sent = if self.lossless {
                    self.handle.tx.send(cmd).is_ok()
                } else {
                    !matches!(
                        self.handle.tx.try_send(cmd),
                        Err(TrySendError::Full(_) | TrySendError::Disconnected(_))
                    )
                };
                if sent {
                    self.stats.points_sent += n;
                } else {
                    self.stats.points_dropped += n;
                    behind = true;
                }
            }
        }
        if behind && self.adapt {
            self.decimation.fell_behind();
        }
    }

    /// Send what is pending, then wait (at most the flush timeout) for the
    /// viewer to take it, and close.
    pub fn finish_view(mut self) -> Result<Finished, ViewerError> {
        for p in self.pending.iter_mut().flatten() {
            let (t, v) = p.envelope.finish();
            p.t_ns.extend(t);
            p.values.extend(v);
        }
        self.flush_pending();
        // A saved view holds everything: the overlay and the live fit
        // finish beside this sink and may still be sending.
        if self.lossless {
            let start = Instant::now();
            while Arc::strong_count(&self.handle.users) > 1 && start.elapsed() < PRODUCERS_WAIT {
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        self.handle.finish_thinned();
        // The timeout is for viewers that stopped answering. A local file
        // is waited for: giving up would leave it without its footer.
        let wait = if self.remote {
            self.flush_timeout
        } else {
            Duration::from_secs(24 * 3600)
        };
        let deadline = Instant::now() + wait;
        let (done_tx, done_rx) = crossbeam_channel::bounded(1);
        let cmd = Command::Finish {
            deadline,
            done: done_tx,
        };
        let outcome = match self.handle.tx.send_deadline(cmd, deadline) {
            Err(crossbeam_channel::SendTimeoutError::Timeout(_)) => FlushOutcome::TimedOut,
            Err(crossbeam_channel::SendTimeoutError::Disconnected(_)) => {
                return Err(ViewerError::WorkerGone);
            }
            Ok(()) => match done_rx.recv_deadline(deadline + Duration::from_millis(100)) {
                Ok(outcome) => outcome,
                Err(crossbeam_channel::RecvTimeoutError::Timeout) => FlushOutcome::TimedOut,
                Err(crossbeam_channel::RecvTimeoutError::Disconnected) => {
                    return Err(ViewerError::WorkerGone);
                }
            },
        };
        // Join only local streams that answered: their drop (which writes
        // a file's footer) is done by then. A gRPC worker drops its stream
        // after answering, and rerun flushes that without a timeout, so it
        // is left to end on its own (or with the process).
        if outcome != FlushOutcome::TimedOut
            && !self.remote
            && let Some(w) = self.worker.take()
        {
            w.join().map_err(|_| ViewerError::WorkerGone)?;
        }
        self.stats.behind_factor = self.decimation.behind_factor;
        self.stats.points_dropped += self.handle.dropped_points();
        let first_error = self.error.lock().unwrap_or_else(|e| e.into_inner()).clone();
        Ok(Finished {
            outcome,
            stats: self.stats.clone(),
            file: self.file.clone(),
            first_error,
        })
    }
}
