//! The Rerun edge: opens a `RecordingStream` for a [`ViewerTarget`] and
//! runs it on a thread of its own, fed by a bounded queue of [`Command`]s.
//!
//! Why a thread of its own: rerun's `RecordingStream` applies backpressure
//! (its internal channels block when a viewer stops reading), and dropping a
//! gRPC stream flushes it without a timeout. Neither may reach the
//! pipeline's sink thread, so only this worker ever calls rerun. Live
//! targets are fed with `try_send` (what does not fit is counted); a saved
//! view is fed with `send` and holds every sample.
//!
//! Columns are coalesced per entity before they go out: every chunk carries
//! its own schema, so a stream of 10-row chunks (a model overlay at real
//! time) is mostly schema. A file gets one chunk per entity per
//! [`FILE_BATCH_NS`] of source time (or [`MAX_ROWS`] rows; entities with
//! fewer than [`MIN_FILE_ROWS`] rows wait for more); a viewer one per
//! entity every [`LIVE_BATCH_AGE`] of wall-clock time, so it stays live.
//! Rows logged one at a time (texts, plots) go through rerun's own
//! batcher, which for files is told to wait as long.

use super::layout::{self, TIME};
use super::plot::Drawing;
use super::{FlushOutcome, ViewerError, ViewerOptions, ViewerTarget};
use crossbeam_channel::{Receiver, RecvTimeoutError, Sender};
use rerun::archetypes::{LineStrips2D, Points2D, Scalars, SeriesLines, TextDocument, TextLog};
use rerun::components::{Color, MediaType, Radius, TextLogLevel};
use rerun::sink::SinkFlushError;
use rerun::{EntityPath, RecordingStream, RecordingStreamBuilder, TimeCell, TimeColumn};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A file's chunks span this much source time per entity.
pub const FILE_BATCH_NS: i64 = 10_000_000_000;
/// A viewer gets each entity's columns at least this often.
pub const LIVE_BATCH_AGE: Duration = Duration::from_millis(200);
/// Rows a chunk holds at most.
pub const MAX_ROWS: usize = 65_536;
/// A file's entities with fewer rows than this (parameters: one row a
/// fit) wait for more rather than going out every [`FILE_BATCH_NS`]:
/// every chunk carries its schema.
pub const MIN_FILE_ROWS: usize = 4096;

/// What the worker does with the stream.
pub enum Command {
    /// Samples of one entity, sent as columns on the `time` timeline.
    Columns {
        path: EntityPath,
        t_ns: Vec<i64>,
        values: Vec<f64>,
    },
    /// The static style of a series.
    Style {
        path: EntityPath,
        name: String,
        color: [u8; 3],
        width: f32,
    },
    /// A line of the events log.
    Text {
        t_ns: i64,
        level: &'static str,
        text: String,
    },
    /// A value label (DBC `VAL_`) of a channel, logged at `path`
    /// (`labels/<channel>`) when it changes.
    Label {
        path: EntityPath,
        t_ns: i64,
        text: String,
    },
    /// A plot against frequency (`<path>/lines`, `<path>/labels`) at a
    /// point of the `time` timeline.
    Plot {
        path: EntityPath,
        t_ns: i64,
        drawing: Drawing,
    },
    /// One polyline of its own (a step's damper loop), its label shown on
    /// hover.
    Strip {
        path: EntityPath,
        t_ns: i64,
        points: Vec<[f32; 2]>,
        color: [u8; 3],
        label: String,
    },
    /// Clear an entity from `t_ns` on (a loop no longer shown).
    Clear { path: EntityPath, t_ns: i64 },
    /// Flush (until `deadline`), then report; the worker ends after it.
    Finish {
        deadline: Instant,
        done: Sender<FlushOutcome>,
    },
}

/// An opened stream and how it was opened.
pub struct Opened {
    pub rec: RecordingStream,
    /// What the user should be told (e.g. the fallback file to open).
    pub notice: Option<String>,
    /// For `Memory`: the messages, for tests.
    pub memory: Option<rerun::sink::MemorySinkStorage>,
    /// Whether dropping the stream may wait on a viewer (gRPC).
    pub remote: bool,
    /// The `.rrd` written, if any, and the temporary name it is written
    /// under until it is complete.
    pub file: Option<PathBuf>,
    pub partial: Option<PathBuf>,
}

/// `.NAME.partial` beside `path`, as MCAP outputs are written.
pub fn partial_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "view.rrd".into());
    path.with_file_name(format!(".{name}.partial"))
}

/// Open the stream for `target`.
pub fn open(target: &ViewerTarget, options: &ViewerOptions) -> Result<Opened, ViewerError> {
    let app_id = rerun::ApplicationId::try_new(options.app_id.as_str())
        .unwrap_or_else(|_| "rigscope".into());
    let builder =
        || RecordingStreamBuilder::new(app_id.clone()).recording_name(options.title.clone());
    let local = |rec, notice| Opened {
        rec,
        notice,
        memory: None,
        remote: false,
        file: None,
        partial: None,
    };
    let save = |path: &Path, notice| -> Result<Opened, ViewerError> {
        if path.exists() && !options.force {
            return Err(ViewerError::Exists {
                path: path.to_path_buf(),
            });
        }
        let partial = partial_path(path);
        let rec = builder().batcher_config(file_batcher()).save(&partial)?;
        Ok(Opened {
            file: Some(path.to_path_buf()),
            partial: Some(partial),
            ..local(rec, notice)
        })
    };
    match target {
        ViewerTarget::Save(path) => save(path, None),
        ViewerTarget::Memory => {
            let (rec, storage) = builder().batcher_config(file_batcher()).memory()?;
            Ok(Opened {
                memory: Some(storage),
                ..local(rec, None)
            })
        }
        ViewerTarget::Connect(url) => {
            let url = url.as_deref().unwrap_or(super::DEFAULT_CONNECT_URL);
            Ok(Opened {
                remote: true,
                ..local(builder().connect_grpc_opts(url)?, None)
            })
        }
        ViewerTarget::Spawn => match spawn_viewer(options) {
            Ok(port) => {
                let url = format!("rerun+http://127.0.0.1:{port}/proxy");
                Ok(Opened {
                    remote: true,
                    ..local(builder().connect_grpc_opts(url)?, None)
                })
            }
            Err(why) => {
                let p = options.fallback_rrd.display();
                let notice = format!(
                    "{why}. Saving the live view to {p} instead; open it with `rerun {p}` \
                     (without a GPU: `rerun --web-viewer {p}`)"
                );
                save(&options.fallback_rrd, Some(notice))
            }
        },
    }
}

/// Rerun's batcher for files: chunks as large as the file batches.
fn file_batcher() -> rerun::log::ChunkBatcherConfig {
    rerun::log::ChunkBatcherConfig {
        flush_tick: Duration::from_secs(10),
        flush_num_bytes: 8 << 20,
        ..rerun::log::ChunkBatcherConfig::DEFAULT
    }
}

/// Start a viewer and wait until it listens (and still does a moment
/// later: a viewer without a usable GPU binds, then exits). The port, or
/// why there is no viewer.
fn spawn_viewer(options: &ViewerOptions) -> Result<u16, String> {
    let opts = rerun::SpawnOptions {
        executable_path: options.rerun_executable.clone(),
        port: options.spawn_port,
        ..Default::default()
    };
    let exe = opts.executable_path();
    match rerun::spawn(&opts) {
        // Something already listens there: taken to be a viewer.
        Ok(info) if info.child_pid.is_none() => Ok(info.port),
        Ok(info) => {
            let listens = || {
                let addr = std::net::SocketAddr::from(([127, 0, 0, 1], info.port));
                std::net::TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_ok()
            };
            let start = Instant::now();
            while !listens() {
                if start.elapsed() >= options.spawn_wait {
                    return Err(format!(
                        "the Rerun viewer `{exe}` did not start (not listening on port {} \
                         after {:.1} s: no GPU or display, a bad driver, or it exited)",
                        info.port,
                        options.spawn_wait.as_secs_f64()
                    ));
                }
                std::thread::sleep(Duration::from_millis(100));
            }
            std::thread::sleep(options.spawn_wait.min(Duration::from_millis(1500)) / 2);
            if !listens() {
                return Err(format!(
                    "the Rerun viewer `{exe}` started and then exited (no GPU or display, \
                     or a bad driver?)"
                ));
            }
            Ok(info.port)
        }
        Err(
            e @ (rerun::SpawnError::ExecutableNotFound { .. }
            | rerun::SpawnError::ExecutableNotFoundInPath { .. }),
        ) => {
            let first_line = e.to_string().lines().next().unwrap_or_default().to_string();
            Err(format!(
                "no Rerun viewer to start ({first_line}); install one with \
                 `pip install rerun-sdk==0.36.3`"
            ))
        }
        Err(e) => Err(format!(
            "the Rerun viewer `{exe}` could not be started: {e}"
        )),
    }
}

/// Columns of one entity waiting to go out.
struct Buffer {
    t_ns: Vec<i64>,
    values: Vec<f64>,
    since: Instant,
}

/// Coalesces columns per entity (see the module docs).
struct Coalescer {
    buffers: HashMap<EntityPath, Buffer>,
    /// `None`: by source time (files); `Some`: by wall-clock age.
    max_age: Option<Duration>,
}

impl Coalescer {
    fn add(
        &mut self,
        path: EntityPath,
        t_ns: Vec<i64>,
        values: Vec<f64>,
    ) -> Option<(EntityPath, Buffer)> {
        let b = self.buffers.entry(path.clone()).or_insert_with(|| Buffer {
            t_ns: Vec::new(),
            values: Vec::new(),
            since: Instant::now(),
        });
        b.t_ns.extend_from_slice(&t_ns);
        b.values.extend_from_slice(&values);
        let span = match (b.t_ns.first(), b.t_ns.last()) {
            (Some(a), Some(z)) => z - a,
            _ => 0,
        };
        let rows = b.t_ns.len();
        let full = rows >= MAX_ROWS
            || (self.max_age.is_none() && span >= FILE_BATCH_NS && rows >= MIN_FILE_ROWS);
        if full {
            return self.buffers.remove_entry(&path);
        }
        None
    }

    /// Buffers old enough to go (live targets), or all of them.
    fn take(&mut self, all: bool) -> Vec<(EntityPath, Buffer)> {
        let due: Vec<EntityPath> = self
            .buffers
            .iter()
            .filter(|(_, b)| all || self.max_age.is_some_and(|a| b.since.elapsed() >= a))
            .map(|(p, _)| p.clone())
            .collect();
        due.into_iter()
            .filter_map(|p| self.buffers.remove_entry(&p))
            .collect()
    }
}

/// The worker: owns the stream, executes commands until `Finish` or until
/// every sender is gone. The first rerun error is kept in `error`.
/// `partial`: the file being written and its final name.
pub fn run(
    rec: RecordingStream,
    remote: bool,
    partial: Option<(PathBuf, PathBuf)>,
    rx: Receiver<Command>,
    error: Arc<Mutex<Option<String>>>,
) {
    let keep = |r: Result<(), rerun::RecordingStreamError>| {
        if let Err(e) = r {
            let mut slot = error.lock().unwrap_or_else(|e| e.into_inner());
            slot.get_or_insert(e.to_string());
        }
    };
    let mut batches = Coalescer {
        buffers: HashMap::new(),
        max_age: remote.then_some(LIVE_BATCH_AGE),
    };
    let send = |batch: Vec<(EntityPath, Buffer)>| {
        for (path, b) in batch {
            keep(send_columns(&rec, path, b.t_ns, b.values));
        }
    };
    loop {
        let cmd = match batches.max_age {
            Some(age) => match rx.recv_timeout(age) {
                Ok(cmd) => Some(cmd),
                Err(RecvTimeoutError::Timeout) => None,
                Err(RecvTimeoutError::Disconnected) => break,
            },
            None => match rx.recv() {
                Ok(cmd) => Some(cmd),
                Err(_) => break,
            },
        };
        match cmd {
            None => {}
            Some(Command::Finish { deadline, done }) => {
                send(batches.take(true));
                let left = deadline.saturating_duration_since(Instant::now());
                let mut flushed = match rec.flush_with_timeout(left.max(Duration::from_millis(1))) {
                    Ok(()) => FlushOutcome::Flushed,
                    Err(SinkFlushError::Timeout) => FlushOutcome::TimedOut,
                    Err(e) => FlushOutcome::Failed(e.to_string()),
                };
                if remote {
                    // Answer first: dropping a gRPC stream flushes without a
                    // timeout, which would hold up `finish` on a dead viewer.
                    done.send(flushed).ok();
                    drop(rec);
                } else {
                    // Files get their footer when the stream is dropped,
                    // then their own name.
                    drop(rec);
                    if let Some((partial, path)) = &partial
                        && let Err(e) = std::fs::rename(partial, path)
                    {
                        flushed = FlushOutcome::Failed(format!(
                            "renaming {} to {}: {e}",
                            partial.display(),
                            path.display()
                        ));
                    }
                    done.send(flushed).ok();
                }
                return;
            }
            Some(Command::Columns { path, t_ns, values }) => {
                if let Some(full) = batches.add(path, t_ns, values) {
                    send(vec![full]);
                }
            }
            Some(cmd) => keep(execute(&rec, cmd)),
        }
        if batches.max_age.is_some() {
            send(batches.take(false));
        }
    }
    send(batches.take(true));
}

fn send_columns(
    rec: &RecordingStream,
    path: EntityPath,
    t_ns: Vec<i64>,
    values: Vec<f64>,
) -> Result<(), rerun::RecordingStreamError> {
    rec.send_columns(
        path,
        [TimeColumn::new_duration_nanos(TIME, t_ns)],
        Scalars::new(values).columns_of_unit_batches()?,
    )
}

fn rgb(c: [u8; 3]) -> Color {
    Color::from_rgb(c[0], c[1], c[2])
}

fn execute(rec: &RecordingStream, cmd: Command) -> Result<(), rerun::RecordingStreamError> {
    match cmd {
        Command::Columns { path, t_ns, values } => send_columns(rec, path, t_ns, values),
        Command::Style {
            path,
            name,
            color,
            width,
        } => rec.log_static(
            path,
            &SeriesLines::new()
                .with_names([name])
                .with_colors([rgb(color)])
                .with_widths([width]),
        ),
        Command::Text { t_ns, level, text } => {
            rec.set_time(TIME, TimeCell::from_duration_nanos(t_ns));
            rec.log(
                layout::EVENTS_PATH,
                &TextLog::new(text).with_level(TextLogLevel::from(level)),
            )
        }
        Command::Label { path, t_ns, text } => {
            rec.set_time(TIME, TimeCell::from_duration_nanos(t_ns));
            rec.log(path, &TextLog::new(text))
        }
        Command::Plot {
            path,
            t_ns,
            drawing,
        } => {
            rec.set_time(TIME, TimeCell::from_duration_nanos(t_ns));
            let strips = &drawing.strips;
            rec.log(
                path.join(&EntityPath::from_single_string("lines")),
                &LineStrips2D::new(strips.iter().map(|s| s.points.clone()))
                    .with_colors(strips.iter().map(|s| rgb(s.color)))
                    .with_radii(strips.iter().map(|s| Radius::new_ui_points(s.width / 2.0))),
            )?;
            let labels = &drawing.labels;
            rec.log(
                path.join(&EntityPath::from_single_string("labels")),
                &Points2D::new(labels.iter().map(|l| l.at))
                    .with_colors(labels.iter().map(|l| rgb(l.color)))
                    .with_radii([Radius::new_ui_points(0.5)])
                    .with_labels(labels.iter().map(|l| l.text.clone()))
                    .with_show_labels(true),
            )?;
            let markers = &drawing.markers;
            if markers.is_empty() {
                return Ok(());
            }
            rec.log(
                path.join(&EntityPath::from_single_string("steps")),
                &Points2D::new(markers.iter().map(|m| m.at))
                    .with_colors(markers.iter().map(|m| rgb(m.color)))
                    .with_radii([Radius::new_ui_points(4.5)])
                    .with_labels(markers.iter().map(|m| m.text.clone()))
                    .with_show_labels(false),
            )
        }
        Command::Strip {
            path,
            t_ns,
            points,
            color,
            label,
        } => {
            rec.set_time(TIME, TimeCell::from_duration_nanos(t_ns));
            rec.log(
                path,
                &LineStrips2D::new([points])
                    .with_colors([rgb(color)])
                    .with_radii([Radius::new_ui_points(1.25)])
                    .with_labels([label])
                    .with_show_labels(false),
            )
        }
        Command::Clear { path, t_ns } => {
            rec.set_time(TIME, TimeCell::from_duration_nanos(t_ns));
            rec.log(path, &rerun::archetypes::Clear::flat())
        }
        Command::Finish { .. } => Ok(()),
    }
}

/// The static channel table and the blueprint, sent once at start.
pub fn send_preamble(
    rec: &RecordingStream,
    about_markdown: String,
    blueprint: rerun::blueprint::Blueprint,
) -> Result<(), ViewerError> {
    rec.log_static(
        layout::ABOUT_PATH,
        &TextDocument::new(about_markdown).with_media_type(MediaType::markdown()),
    )?;
    blueprint.send(rec, rerun::blueprint::BlueprintActivation::default())?;
    Ok(())
}
