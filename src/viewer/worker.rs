//! The Rerun edge: opens a `RecordingStream` for a [`ViewerTarget`] and
//! runs it on a thread of its own, fed by a bounded queue of [`Command`]s.
//!
//! Why a thread of its own: rerun's `RecordingStream` applies backpressure
//! (its internal channels block when a viewer stops reading), and dropping a
//! gRPC stream flushes it without a timeout. Neither may reach the
//! pipeline's sink thread, so only this worker ever calls rerun; the sink
//! hands it work with `try_send` and counts what did not fit.

use super::layout::{self, TIME};
use super::{FlushOutcome, ViewerError, ViewerTarget};
use crossbeam_channel::{Receiver, Sender};
use rerun::archetypes::{BarChart, Scalars, SeriesLines, TextDocument, TextLog};
use rerun::components::{Color, MediaType, TextLogLevel};
use rerun::sink::SinkFlushError;
use rerun::{EntityPath, RecordingStream, RecordingStreamBuilder, TimeCell, TimeColumn};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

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
    /// A spectrum, as bars at their frequencies.
    Spectrum {
        path: EntityPath,
        t_ns: i64,
        freqs_hz: Vec<f64>,
        widths_hz: Vec<f32>,
        amplitude: Vec<f64>,
        color: [u8; 3],
    },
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
    /// The `.rrd` written, if any.
    pub file: Option<PathBuf>,
}

/// Open the stream for `target`.
pub fn open(
    app_id: &str,
    target: &ViewerTarget,
    executable: Option<&str>,
    fallback_rrd: &Path,
) -> Result<Opened, ViewerError> {
    let app_id = rerun::ApplicationId::try_new(app_id).unwrap_or_else(|_| "rigscope".into());
    let builder = || RecordingStreamBuilder::new(app_id.clone());
    let local = |rec, file: Option<PathBuf>, notice| Opened {
        rec,
        notice,
        memory: None,
        remote: false,
        file,
    };
    match target {
        ViewerTarget::Save(path) => Ok(local(builder().save(path)?, Some(path.clone()), None)),
        ViewerTarget::Memory => {
            let (rec, storage) = builder().memory()?;
            Ok(Opened {
                memory: Some(storage),
                ..local(rec, None, None)
            })
        }
        ViewerTarget::Connect(url) => {
            let url = url.as_deref().unwrap_or(super::DEFAULT_CONNECT_URL);
            Ok(Opened {
                remote: true,
                ..local(builder().connect_grpc_opts(url)?, None, None)
            })
        }
        ViewerTarget::Spawn => {
            let opts = rerun::SpawnOptions {
                executable_path: executable.map(str::to_string),
                ..Default::default()
            };
            match rerun::spawn(&opts) {
                Ok(info) => {
                    let url = format!("rerun+http://127.0.0.1:{}/proxy", info.port);
                    Ok(Opened {
                        remote: true,
                        ..local(builder().connect_grpc_opts(url)?, None, None)
                    })
                }
                Err(
                    e @ (rerun::SpawnError::ExecutableNotFound { .. }
                    | rerun::SpawnError::ExecutableNotFoundInPath { .. }),
                ) => {
                    let first_line = e.to_string().lines().next().unwrap_or_default().to_string();
                    let notice = format!(
                        "no Rerun viewer to start ({first_line}); install one with \
                         `pip install rerun-sdk==0.36.3`. Saving the live view to {p} instead; \
                         open it with `rerun {p}`",
                        p = fallback_rrd.display()
                    );
                    let rec = builder().save(fallback_rrd)?;
                    Ok(local(rec, Some(fallback_rrd.to_path_buf()), Some(notice)))
                }
                Err(e) => Err(e.into()),
            }
        }
    }
}

/// The worker: owns the stream, executes commands until `Finish` or until
/// every sender is gone. The first rerun error is kept in `error`.
pub fn run(
    rec: RecordingStream,
    remote: bool,
    rx: Receiver<Command>,
    error: Arc<Mutex<Option<String>>>,
) {
    let keep = |r: Result<(), rerun::RecordingStreamError>| {
        if let Err(e) = r {
            let mut slot = error.lock().unwrap_or_else(|e| e.into_inner());
            slot.get_or_insert(e.to_string());
        }
    };
    while let Ok(cmd) = rx.recv() {
        match cmd {
            Command::Finish { deadline, done } => {
                let left = deadline.saturating_duration_since(Instant::now());
                let flushed = match rec.flush_with_timeout(left.max(Duration::from_millis(1))) {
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
                    // Files get their footer when the stream is dropped.
                    drop(rec);
                    done.send(flushed).ok();
                }
                return;
            }
            cmd => keep(execute(&rec, cmd)),
        }
    }
}

fn execute(rec: &RecordingStream, cmd: Command) -> Result<(), rerun::RecordingStreamError> {
    match cmd {
        Command::Columns { path, t_ns, values } => rec.send_columns(
            path,
            [TimeColumn::new_duration_nanos(TIME, t_ns)],
            Scalars::new(values).columns_of_unit_batches()?,
        ),
        Command::Style { path, name, color } => rec.log_static(
            path,
            &SeriesLines::new()
                .with_names([name])
                .with_colors([Color::from_rgb(color[0], color[1], color[2])]),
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
        Command::Spectrum {
            path,
            t_ns,
            freqs_hz,
            widths_hz,
            amplitude,
            color,
        } => {
            rec.set_time(TIME, TimeCell::from_duration_nanos(t_ns));
            rec.log(
                path,
                &BarChart::new(amplitude)
                    .with_abscissa(freqs_hz)
                    .with_widths(widths_hz)
                    .with_color(Color::from_rgb(color[0], color[1], color[2])),
            )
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
