//! The sample pipeline: sources -> one bounded queue -> router -> one
//! bounded queue per sink -> sink threads.
//!
//! Sources are tokio tasks writing through [`SourceOutput`] (which waits or
//! drops and counts, by the source's nature). The router forwards each
//! message to every sink: sinks that must not lose data (files) get
//! backpressure, live ones (viewers) get what fits and the rest is counted
//! and recorded as an event in the lossless sinks. Sinks run on their own
//! threads, since file and socket writes block. Memory is bounded by the
//! queue capacities, whatever the run's length. This module owns the
//! plumbing; it must not decode devices or know file formats.

pub mod can;
#[cfg(test)]
mod drift_tests;
pub mod dwells;
pub mod feed;
pub mod files;
pub mod live_fit;
pub mod overlay;
pub mod pace;
pub mod replay;
pub mod road;
pub mod sim;
#[cfg(test)]
pub(crate) mod tests;
pub mod view;

use crate::acquire::{OutputLedger, Overflow, SourceMessage, SourceOutput, Stop};
use crate::recording::{ChannelGroup, Event, EventKind, SinkError};
pub use crate::recording::{MemorySink, MemoryStorage, Sink};
use std::future::Future;
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use tokio::sync::mpsc;

/// Queue capacity between sources and the router, in messages (blocks).
pub const SOURCE_QUEUE: usize = 64;
/// Queue capacity in front of each sink, in messages.
pub const SINK_QUEUE: usize = 64;

pub type BoxFuture<T> = Pin<Box<dyn Future<Output = T> + Send>>;
/// A source's run: what it did, or why it could not go on.
pub type SourceRun = BoxFuture<Result<SourceReport, PipelineError>>;
pub use feed::Feed;

/// A producer of sample blocks (a device, a file, the simulated rig).
pub trait Source: Send + 'static {
    /// Its name, for status lines and errors.
    fn name(&self) -> String;
    /// The channel groups it fills; the pipeline numbers them from
    /// `group_base` in `run`.
    fn groups(&self) -> Vec<ChannelGroup>;
    /// How it behaves when the pipeline is full: by default it waits for
    /// room (files, `pacing = "max"`); live devices drop and count.
    fn overflow(&self) -> Overflow {
        Overflow::Wait
    }
    /// Produce into `feed` until the data ends or its stop fires.
    fn run(self: Box<Self>, feed: Feed) -> SourceRun;
}

/// What a source did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SourceReport {
    pub name: String,
    pub blocks: u64,
    pub rows: u64,
    pub dropped_rows: u64,
    /// Free text: parse errors, reconnects, ...
    pub detail: String,
    /// What the source read and could not read (files and line-based
    /// sources fill it in).
    pub input: crate::acquire::report::InputReport,
}

/// Whether a sink may lose data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SinkPolicy {
    /// Never lose: the pipeline waits for it (files).
    Lossless,
    /// Keep up or drop and count (live views).
    Lossy,
}

/// A sink and how to treat it. Any [`Sink`] that can move to its thread
/// goes in `sink` as it is (`Box::new(sink)`): its errors reach the report
/// whole, as a [`SinkError`].
pub struct SinkSpec {
    pub name: String,
    pub policy: SinkPolicy,
    pub sink: Box<dyn crate::recording::AnySink + Send>,
}

impl SinkSpec {
    /// A sink the run waits for: it never loses data (files, taps).
    pub fn lossless(name: impl Into<String>, sink: impl Sink + Send + 'static) -> SinkSpec {
        SinkSpec {
            name: name.into(),
            policy: SinkPolicy::Lossless,
            sink: Box::new(sink),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("source {name}: {message}")]
    Source { name: String, message: String },
    #[error("sink {name}: {source}")]
    Sink {
        name: String,
        #[source]
        source: SinkError,
    },
    #[error("sink {name} stopped unexpectedly")]
    SinkGone { name: String },
    #[error("too many channel groups (more than 65535)")]
    TooManyGroups,
}

/// Why a sink did not finish: its own error, kept whole (with its
/// sources), or a panic of its thread.
#[derive(Debug, thiserror::Error)]
pub enum SinkFailure {
    #[error(transparent)]
    Sink(#[from] SinkError),
    #[error("sink thread panicked")]
    Panicked,
}

/// What a whole run did.
#[derive(Debug, Default)]
pub struct PipelineReport {
    pub sources: Vec<SourceReport>,
    /// Per sink: its summary or its error.
    pub sinks: Vec<(String, Result<String, SinkFailure>)>,
    /// Rows a lossy sink could not take, per sink name.
    pub lossy_drops: Vec<(String, u64)>,
    /// Source errors (the run went on without them).
    pub source_errors: Vec<String>,
}

impl PipelineReport {
    /// Rows lost anywhere a lossless sink would have recorded them.
    pub fn lost_rows(&self) -> u64 {
        self.sources.iter().map(|s| s.dropped_rows).sum()
    }

    pub fn failed(&self) -> bool {
        self.sinks.iter().any(|(_, r)| r.is_err())
    }
}

/// Counters the router keeps while a run goes on, for status lines.
#[derive(Debug, Default)]
pub struct LiveStats {
    /// Rows routed, per group (grown as groups appear).
    pub rows: std::sync::Mutex<Vec<u64>>,
    pub dropped_rows: AtomicU64,
    pub parse_errors: AtomicU64,
    pub reconnects: AtomicU64,
    pub gaps: AtomicU64,
}

impl LiveStats {
    fn count(&self, msg: &SourceMessage) {
        match msg {
            SourceMessage::Block(b) => {
                let mut rows = self.rows.lock().unwrap_or_else(|e| e.into_inner());
                let g = usize::from(b.group);
                if rows.len() <= g {
                    rows.resize(g + 1, 0);
                }
                rows[g] += b.rows() as u64;
            }
            SourceMessage::Event(e) => {
                let counter = match e.kind {
                    EventKind::Drop => &self.dropped_rows,
                    EventKind::ParseError => &self.parse_errors,
                    EventKind::Reconnect => &self.reconnects,
                    EventKind::Gap => &self.gaps,
                    EventKind::Info => return,
                };
                counter.fetch_add(e.count.max(1), Ordering::Relaxed);
            }
        }
    }

    /// Rows so far per group.
    pub fn rows(&self) -> Vec<u64> {
        self.rows.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}

/// Collect the groups of every source, numbered in order.
pub fn all_groups(sources: &[Box<dyn Source>]) -> Vec<ChannelGroup> {
    sources.iter().flat_map(|s| s.groups()).collect()
}

/// A message on its way to the sinks: one block shared by all of them,
/// never copied per sink.
#[derive(Clone)]
enum Shared {
    Block(Arc<crate::recording::SampleBlock>),
    Event(Event),
}

struct SinkThread {
    name: String,
    policy: SinkPolicy,
    tx: Option<mpsc::Sender<Shared>>,
    join: std::thread::JoinHandle<Result<String, SinkError>>,
    dropped_rows: u64,
}

fn spawn_sink(spec: SinkSpec) -> SinkThread {
    let (tx, mut rx) = mpsc::channel::<Shared>(SINK_QUEUE);
    let mut sink = spec.sink;
    let join = std::thread::Builder::new()
        .name(format!("sink {}", spec.name))
        .spawn(move || {
            while let Some(msg) = rx.blocking_recv() {
                let r = match &msg {
                    Shared::Block(b) => sink.write_block(b),
                    Shared::Event(e) => sink.write_event(e),
                };
                if let Err(e) = r {
                    // Finish what can be finished, then report the error.
                    drop(rx);
                    let _ = sink.finish();
                    return Err(e);
                }
            }
            sink.finish()
        })
        .expect("spawn sink thread");
    SinkThread {
        name: spec.name,
        policy: spec.policy,
        tx: Some(tx),
        join,
        dropped_rows: 0,
    }
}

/// How a run ends besides its sources ending and `stop`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RunOptions {
    /// Each source ends after this much source time from its first row
    /// (`--duration-s`): later rows are cut, and the source is stopped.
    pub duration_ns: Option<i64>,
}

/// How a run is stopped and watched.
pub struct Control {
    /// Fires the stop (a failing lossless sink does, to end the run).
    pub stop_tx: tokio::sync::watch::Sender<bool>,
    /// What every source watches (Ctrl-C, the end of `--duration-s`).
    pub stop: Stop,
    /// The counters status lines read while the run goes on.
    pub stats: Arc<LiveStats>,
    pub options: RunOptions,
}

/// Run sources into sinks until every source ends or `stop` fires; then
/// drain the queues and finish every sink. Must be called inside a tokio
/// runtime.
pub async fn run(
    sources: Vec<Box<dyn Source>>,
    sinks: Vec<SinkSpec>,
    stop_tx: tokio::sync::watch::Sender<bool>,
    stop: Stop,
    stats: Arc<LiveStats>,
) -> Result<PipelineReport, PipelineError> {
    let options = RunOptions::default();
    let control = Control {
        stop_tx,
        stop,
        stats,
        options,
    };
    run_with(sources, sinks, control).await
}

/// A source running on its own thread, and what its output leaves.
struct SourceTask {
    name: String,
    join: tokio::task::JoinHandle<Result<SourceReport, PipelineError>>,
    ledger: Arc<Mutex<OutputLedger>>,
}

/// Start `source` on a blocking thread of its own, so a device read that
/// blocks (a CAN socket, a file) never holds up the runtime's workers:
/// the router and the other sources go on meanwhile.
fn start_source(
    source: Box<dyn Source>,
    group_base: u16,
    tx: &mpsc::Sender<SourceMessage>,
    stop: &Stop,
    options: RunOptions,
) -> SourceTask {
    let name = source.name();
    let (out, ledger) = SourceOutput::with_ledger(tx.clone(), source.overflow());
    let (own_tx, own_stop) = Stop::new();
    let out = match options.duration_ns {
        Some(d) => out.ending_after(d, own_tx.clone()),
        None => out,
    };
    // The run's stop stops this source too.
    let mut all = stop.clone();
    tokio::spawn(async move {
        all.stopped().await;
        let _ = own_tx.send(true);
    });
    let handle = tokio::runtime::Handle::current();
    let feed = Feed::new(group_base, out, own_stop);
    let join = tokio::task::spawn_blocking(move || handle.block_on(source.run(feed)));
    SourceTask { name, join, ledger }
}

/// Run as [`run`], stopped and watched by `control`.
pub async fn run_with(
    sources: Vec<Box<dyn Source>>,
    sinks: Vec<SinkSpec>,
    control: Control,
) -> Result<PipelineReport, PipelineError> {
    let Control {
        stop_tx,
        stop,
        stats,
        options,
    } = control;
    let (tx, mut rx) = mpsc::channel::<SourceMessage>(SOURCE_QUEUE);
    let mut base: usize = 0;
    let mut tasks = Vec::new();
    for source in sources {
        let n = source.groups().len();
        let group_base = u16::try_from(base).map_err(|_| PipelineError::TooManyGroups)?;
        base += n;
        if base > usize::from(u16::MAX) {
            return Err(PipelineError::TooManyGroups);
        }
        tasks.push(start_source(source, group_base, &tx, &stop, options));
    }
    drop(tx);
    let mut threads: Vec<SinkThread> = sinks.into_iter().map(spawn_sink).collect();
    let mut report = PipelineReport::default();
    while let Some(msg) = rx.recv().await {
        stats.count(&msg);
        if !route(&mut threads, msg).await {
            // A lossless sink failed: stop the sources, keep draining.
            let _ = stop_tx.send(true);
        }
    }
    for task in tasks {
        let result = task.join.await;
        // The output is gone with its source: its counts are final, and
        // drops it had not reported yet are reported here.
        let ledger = std::mem::take(&mut *task.ledger.lock().unwrap_or_else(|e| e.into_inner()));
        for event in ledger.undelivered {
            let msg = SourceMessage::Event(event);
            stats.count(&msg);
            route(&mut threads, msg).await;
        }
        match result {
            Ok(Ok(mut r)) => {
                r.blocks = ledger.sent_blocks;
                r.rows = ledger.sent_rows;
                r.dropped_rows = ledger.dropped_rows;
                report.sources.push(r);
            }
            Ok(Err(e)) => report.source_errors.push(e.to_string()),
            Err(e) => report
                .source_errors
                .push(format!("source {} panicked: {e}", task.name)),
        }
    }
    for t in threads.iter_mut() {
        report.lossy_drops.push((t.name.clone(), t.dropped_rows));
        t.tx = None;
    }
    for t in threads {
        let result = match t.join.join() {
            Ok(Ok(summary)) => Ok(summary),
            Ok(Err(e)) => Err(SinkFailure::Sink(e)),
            Err(_) => Err(SinkFailure::Panicked),
        };
        report.sinks.push((t.name, result));
    }
    Ok(report)
}

/// Forward one message to every sink. Returns false when a lossless sink
/// has gone (failed).
async fn route(threads: &mut [SinkThread], msg: SourceMessage) -> bool {
    let mut healthy = true;
    let (rows, t_ns, group) = match &msg {
        SourceMessage::Block(b) => (
            b.rows() as u64,
            b.t_source_ns.first().copied().unwrap_or(b.t_host_ns),
            Some(b.group),
        ),
        SourceMessage::Event(e) => (0, e.t_ns, e.group),
    };
    // Every sink gets the same block (a shared pointer, not a copy).
    let msg = match msg {
        SourceMessage::Block(b) => Shared::Block(Arc::new(b)),
        SourceMessage::Event(e) => Shared::Event(e),
    };
    let mut lossy_drop = Vec::new();
    for t in threads.iter_mut() {
        let Some(tx) = &t.tx else { continue };
        let m = msg.clone();
        match t.policy {
            SinkPolicy::Lossless => {
                if tx.send(m).await.is_err() {
                    t.tx = None;
                    healthy = false;
                }
            }
            SinkPolicy::Lossy => match tx.try_send(m) {
                Ok(()) => {}
                Err(mpsc::error::TrySendError::Full(_)) => {
                    t.dropped_rows += rows;
                    lossy_drop.push(t.name.clone());
                }
                Err(mpsc::error::TrySendError::Closed(_)) => t.tx = None,
            },
        }
    }
    // Record what live views missed, in the lossless sinks (not as a Drop:
    // those samples are in the recording).
    if rows == 0 {
        return healthy;
    }
    for name in lossy_drop {
        let e = Event {
            t_ns,
            kind: EventKind::Info,
            group,
            count: rows,
            message: format!("{name} fell behind: {rows} rows not shown"),
        };
        for t in threads
            .iter_mut()
            .filter(|t| t.policy == SinkPolicy::Lossless)
        {
            if let Some(tx) = &t.tx
                && tx.send(Shared::Event(e.clone())).await.is_err()
            {
                t.tx = None;
                healthy = false;
            }
        }
    }
    healthy
}
