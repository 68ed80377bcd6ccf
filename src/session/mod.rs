//! A run of the pipeline as a command makes one: sources, the sinks added
//! to them (MCAP files with the rig in their metadata, the live view with
//! its model overlay and live fit, a counter), the tokio runtime they run
//! on, Ctrl-C and SIGTERM, the wall-clock end of `--duration-s`, the live
//! status line, the run's conclusion (its lines, whether it failed or lost
//! data, never silent about input that decoded nothing) and the exit code
//! of the result. It is the edge between a command's arguments and the
//! pipeline: it owns threads, signals and the terminal, and must not
//! decode devices, know file formats or hold physics (those are
//! `acquire`, `recording` and `model`'s), nor print the run's report (the
//! command prints the conclusion's lines, its way).

mod conclude;
pub mod inputs;
mod sinks;
pub mod sources;
mod status;
mod view;
pub use conclude::{Conclusion, conclude, conclude_inputs};
pub use inputs::InputNote;
pub use status::Note;
pub use view::{LivePlan, ViewRequest, resolve_viewer, view_sinks, viewer_options};

pub use sinks::{McapSink, counting_sink, mcap_sink, recording_meta};

use crate::acquire::Stop;
use crate::pipeline::{self, LiveStats, PipelineError, PipelineReport, SinkSpec, Source};
use crate::recording::ChannelGroup;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Exit code of a run that finished, but lost data (drops recorded) or
/// lost a source.
pub const EXIT_DATA_LOST: u8 = 3;
/// Exit code of a run that failed (a sink could not finish).
pub const EXIT_FAILED: u8 = 1;
/// Exit code of a run aborted by a second Ctrl-C.
pub const EXIT_ABORTED: i32 = 130;

/// How long after `--duration-s` of wall time a source that has not
/// reached the duration in its own time is stopped anyway.
const DURATION_GRACE: std::time::Duration = std::time::Duration::from_secs(1);

#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error("starting the runtime")]
    Runtime(#[source] std::io::Error),
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    #[error("--viewer {text}")]
    Viewer {
        text: String,
        #[source]
        source: crate::viewer::ViewerError,
    },
    #[error("--viewer-decimate must be at least 2 points per second, got {0}")]
    Decimate(f64),
    #[error("--identify")]
    LiveFit(#[source] crate::identify::IdentifyError),
}

/// Sources and sinks to run, and how the run ends besides its sources.
pub struct Session {
    sources: Vec<Box<dyn Source>>,
    sinks: Vec<SinkSpec>,
    duration_s: Option<f64>,
    status: bool,
    note: Option<Note>,
}

impl Session {
    /// A run of `sources`, with no sinks yet.
    pub fn new(sources: Vec<Box<dyn Source>>) -> Session {
        Session {
            sources,
            sinks: Vec::new(),
            duration_s: None,
            status: false,
            note: None,
        }
    }

    /// The channel groups of every source, in the pipeline's numbering
    /// (what each sink is built for).
    pub fn groups(&self) -> Vec<ChannelGroup> {
        pipeline::all_groups(&self.sources)
    }

    pub fn sink(mut self, sink: SinkSpec) -> Session {
        self.sinks.push(sink);
        self
    }

    pub fn sinks(mut self, sinks: impl IntoIterator<Item = SinkSpec>) -> Session {
        self.sinks.extend(sinks);
        self
    }

    /// Each source ends after `duration_s` of its own time (every sample
    /// of it kept); the wall clock ends one that sends nothing, a little
    /// after.
    pub fn duration_s(mut self, duration_s: Option<f64>) -> Session {
        self.duration_s = duration_s;
        self
    }

    /// A live status line on stderr, when stderr is a terminal.
    pub fn status(mut self, status: bool) -> Session {
        self.status = status;
        self
    }

    /// Text appended to the status line each second (the demo's last
    /// fit, for example); `None` from it appends nothing.
    pub fn status_note(mut self, note: Note) -> Session {
        self.note = Some(note);
        self
    }

    /// Run on a fresh runtime with Ctrl-C / SIGTERM handling: the first
    /// signal stops the sources and drains the queues, so every file is
    /// finished; a second one exits at once with [`EXIT_ABORTED`].
    pub fn run(self) -> Result<Outcome, SessionError> {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .map_err(SessionError::Runtime)?;
        let report = rt.block_on(self.run_async())?;
        Ok(Outcome { report })
    }

    async fn run_async(self) -> Result<PipelineReport, SessionError> {
        let groups: Vec<String> = self.groups().into_iter().map(|g| g.name).collect();
        let (stop_tx, stop) = Stop::new();
        let partials: Vec<PathBuf> = self
            .sinks
            .iter()
            .filter_map(|s| s.sink.partial_file().map(Path::to_path_buf))
            .collect();
        tokio::spawn(on_signals(stop_tx.clone(), partials));
        if let Some(d) = self.duration_s {
            let trigger = stop_tx.clone();
            tokio::spawn(async move {
                tokio::time::sleep(std::time::Duration::from_secs_f64(d) + DURATION_GRACE).await;
                let _ = trigger.send(true);
            });
        }
        let options = pipeline::RunOptions {
            duration_ns: self.duration_s.map(|d| (d * 1e9).round() as i64),
        };
        let stats = Arc::new(LiveStats::default());
        let status = self
            .status
            .then(|| status::start(groups, stats.clone(), self.note.clone(), stop.clone()))
            .flatten();
        let control = pipeline::Control {
            stop_tx: stop_tx.clone(),
            stop,
            stats,
            options,
        };
        let report = pipeline::run_with(self.sources, self.sinks, control).await?;
        let _ = stop_tx.send(true);
        if let Some(t) = status {
            let _ = t.await;
            eprintln!();
        }
        Ok(report)
    }
}

/// What a run did, and the exit code that says so.
#[derive(Debug)]
pub struct Outcome {
    pub report: PipelineReport,
}

impl Outcome {
    /// 0, [`EXIT_DATA_LOST`] when rows were dropped or a source failed,
    /// [`EXIT_FAILED`] when a sink did not finish.
    pub fn exit_code(&self) -> u8 {
        exit_code(&self.report)
    }
}

/// The exit code of `report`; see [`Outcome::exit_code`].
pub fn exit_code(report: &PipelineReport) -> u8 {
    if report.failed() {
        EXIT_FAILED
    } else if report.lost_rows() > 0 || !report.source_errors.is_empty() {
        EXIT_DATA_LOST
    } else {
        0
    }
}

/// The first signal stops the run (files finish); a second one exits,
/// naming the `partials` left behind.
async fn on_signals(stop: tokio::sync::watch::Sender<bool>, partials: Vec<PathBuf>) {
    wait_for_signal().await;
    eprintln!("\nstopping: finishing files (press Ctrl-C again to abort at once)");
    let _ = stop.send(true);
    wait_for_signal().await;
    eprintln!("{}", aborted(&partials));
    std::process::exit(EXIT_ABORTED);
}

/// What a hard exit says: which partial files hold the data so far, and
/// how to rebuild each.
fn aborted(partials: &[PathBuf]) -> String {
    let mut text = String::from("aborted");
    for p in partials {
        text.push_str(&format!(
            "\n{} holds what was recorded so far: `rigscope recover {} --out fixed.mcap` \
             can rebuild it",
            p.display(),
            p.display()
        ));
    }
    text
}

async fn wait_for_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        let mut term = signal(SignalKind::terminate()).ok();
        let terminated = async {
            match term.as_mut() {
                Some(t) => {
                    t.recv().await;
                }
                None => std::future::pending::<()>().await,
            }
        };
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {}
            _ = terminated => {}
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::{MemorySink, SourceReport};

    #[test]
    fn a_hard_exit_names_each_partial_file_and_the_way_back() {
        assert_eq!(aborted(&[]), "aborted");
        let text = aborted(&[PathBuf::from("rec/.run.mcap.partial")]);
        assert_eq!(
            text,
            "aborted\nrec/.run.mcap.partial holds what was recorded so far: \
             `rigscope recover rec/.run.mcap.partial --out fixed.mcap` can rebuild it"
        );
    }

    #[test]
    fn exit_codes_follow_the_report() {
        let mut report = PipelineReport::default();
        assert_eq!(exit_code(&report), 0);
        report.sources.push(SourceReport {
            dropped_rows: 1,
            ..Default::default()
        });
        assert_eq!(exit_code(&report), EXIT_DATA_LOST);
        report
            .sinks
            .push(("x".into(), Err(crate::pipeline::SinkFailure::Panicked)));
        assert_eq!(exit_code(&report), EXIT_FAILED);
    }

    #[test]
    fn a_session_runs_a_source_into_a_memory_sink() {
        let memory = MemorySink::new(1_000);
        let held = memory.storage();
        let source = crate::pipeline::tests::Counter {
            blocks: 3,
            rows: 10,
            overflow: crate::acquire::Overflow::Wait,
        };
        let outcome = Session::new(vec![Box::new(source)])
            .sink(SinkSpec::lossless("memory", memory.with_summary("held")))
            .run()
            .unwrap();
        assert_eq!(outcome.exit_code(), 0);
        assert_eq!(held.rows(), 30);
        assert_eq!(outcome.report.sources[0].rows, 30);
        assert_eq!(outcome.report.sinks[0].1.as_deref().unwrap(), "held");
    }

    #[test]
    fn a_full_memory_sink_fails_the_run_with_its_own_error() {
        let source = crate::pipeline::tests::Counter {
            blocks: 3,
            rows: 10,
            overflow: crate::acquire::Overflow::Wait,
        };
        let outcome = Session::new(vec![Box::new(source)])
            .sink(SinkSpec::lossless("memory", MemorySink::new(15)))
            .run()
            .unwrap();
        assert_eq!(outcome.exit_code(), EXIT_FAILED);
        let Err(crate::pipeline::SinkFailure::Sink(e)) = &outcome.report.sinks[0].1 else {
            panic!("the memory sink fails");
        };
        assert!(matches!(
            e.downcast_ref::<crate::recording::RecordingError>(),
            Some(crate::recording::RecordingError::SinkFull { limit_rows: 15 })
        ));
    }
}
