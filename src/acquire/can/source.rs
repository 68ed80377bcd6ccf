//! Where frames come from, and the loop that turns them into blocks.
//!
//! Owns the [`FrameSource`] boundary (a candump file, frames in memory, and
//! behind the `socketcan` feature a live interface) and [`run_can_source`],
//! which decodes frames with a [`CanDecoder`], batches rows into
//! [`SampleBlock`]s per group (up to `max_rows` rows or `max_age`), numbers
//! them per group, and sends blocks and events through [`SourceOutput`].
//! This is the edge: it reads the clock (block host times, real-time
//! pacing) and the only place that awaits. It must not decode bits itself.

pub mod logfile;
#[cfg(feature = "socketcan")]
pub mod socket;

use std::collections::VecDeque;
use std::io::{self, BufRead};
use std::time::{Duration, Instant, SystemTime};

use super::candump::CandumpReader;
use super::decode::{CanDecoder, FrameOutcome};
use super::frame::CanFrame;
use crate::acquire::{SourceOutput, Stop};
use crate::recording::{Event, EventKind, SampleBlock};

/// A source failure that ends the run.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    #[error("reading {what}: {source}")]
    Io { what: String, source: io::Error },
    #[error("CAN interface {interface}: {source}")]
    Socket {
        interface: String,
        source: io::Error,
    },
}

/// What a source has next.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NextFrame {
    Frame(CanFrame),
    /// Nothing arrived within the source's short wait (at most ~50 ms):
    /// the loop flushes old blocks and checks the stop signal.
    Idle,
    /// The input is exhausted.
    End,
}

/// The frame boundary. `next_frame` may block, but only briefly (a file
/// read, or a socket read with a ~50 ms timeout), so the loop stays
/// responsive to stop.
pub trait FrameSource {
    fn next_frame(&mut self) -> Result<NextFrame, SourceError>;

    /// Moves the events the source has to report (bad log lines,
    /// reconnects) into `out`.
    fn drain_events(&mut self, _out: &mut Vec<Event>) {}

    /// The bus reported bus-off at `t_ns`; a live source reconnects.
    fn bus_off(&mut self, _t_ns: i64) {}

    /// Records (lines) the source could not read as frames.
    fn bad_records(&self) -> u64 {
        0
    }

    /// Times the source lost and regained its device.
    fn reconnects(&self) -> u64 {
        0
    }

    /// What a file source read and rejected (files fill it in).
    fn input_report(&self) -> Option<crate::acquire::report::InputReport> {
        None
    }
}

/// Frames in memory, for tests and for replaying decoded frames.
#[derive(Clone, Debug, Default)]
pub struct MemoryFrames(pub VecDeque<CanFrame>);

impl FrameSource for MemoryFrames {
    fn next_frame(&mut self) -> Result<NextFrame, SourceError> {
        Ok(self.0.pop_front().map_or(NextFrame::End, NextFrame::Frame))
    }
}

/// A candump log (`candump -l`) from any `BufRead`. Bad lines become
/// `ParseError` events (the first 100 with their line numbers) and are
/// counted; they never end the run.
#[derive(Debug)]
pub struct CandumpFile<R> {
    reader: CandumpReader<R>,
    /// Names the input in errors (usually its path).
    what: String,
    last_t_ns: i64,
}

impl<R: BufRead> CandumpFile<R> {
    pub fn new(input: R, what: &str) -> Self {
        CandumpFile {
            reader: CandumpReader::new(input),
            what: what.to_string(),
            last_t_ns: 0,
        }
    }
}

impl<R: BufRead> FrameSource for CandumpFile<R> {
    fn next_frame(&mut self) -> Result<NextFrame, SourceError> {
        match self.reader.next_frame() {
            Ok(Some(f)) => {
                self.last_t_ns = f.t_ns;
                Ok(NextFrame::Frame(f))
            }
            Ok(None) => Ok(NextFrame::End),
            Err(source) => Err(SourceError::Io {
                what: self.what.clone(),
                source,
            }),
        }
    }

    fn drain_events(&mut self, out: &mut Vec<Event>) {
        for e in self.reader.take_errors() {
            out.push(Event {
                t_ns: self.last_t_ns,
                kind: EventKind::ParseError,
                group: None,
                count: 1,
                message: format!("{}: {e}", self.what),
            });
        }
    }

    fn bad_records(&self) -> u64 {
        self.reader.bad_lines()
    }

    fn input_report(&self) -> Option<crate::acquire::report::InputReport> {
        Some(self.reader.report().clone())
    }
}

/// How [`run_can_source`] batches and paces.
#[derive(Clone, Debug, PartialEq)]
pub struct CanRunConfig {
    /// Recording group index of the decoder's group 0.
    pub first_group: u16,
    /// Rows per block at most.
    pub max_rows: usize,
    /// A block is sent once its first row is this old (host time).
    pub max_age: Duration,
    /// Replay at the log's pace (frame time differences) instead of as
    /// fast as possible. Live sources are real time anyway: leave it off.
    pub realtime: bool,
}

impl Default for CanRunConfig {
    fn default() -> Self {
        CanRunConfig {
            first_group: 0,
            max_rows: 256,
            max_age: Duration::from_millis(50),
            realtime: false,
        }
    }
}

/// What a run saw.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CanRunStats {
    pub frames: u64,
    /// Frames that produced at least one row.
    pub decoded: u64,
    pub rows: u64,
    pub blocks: u64,
    pub unknown_id_frames: u64,
    /// (id, extended, frames) for up to 256 distinct unknown ids.
    pub unknown_ids: Vec<(u32, bool, u64)>,
    pub error_frames: u64,
    pub bus_off: u64,
    pub remote_frames: u64,
    pub too_short: u64,
    pub bad_records: u64,
    pub reconnects: u64,
    /// (channel name, values outside the DBC range; still recorded).
    pub out_of_range: Vec<(String, u64)>,
    /// (channel name, frames too short for its signal: NaN in those rows,
    /// each written as a ParseError event).
    pub broken_signals: Vec<(String, u64)>,
    /// DBC signals `signals`/`messages` selected that cannot be decoded.
    pub skipped_signals: Vec<(String, String)>,
    /// The pipeline closed before the source ended.
    pub closed: bool,
    /// What a file source read and rejected (default for live sources).
    pub input: crate::acquire::report::InputReport,
}

/// Per-group rows not yet sent.
struct Batches {
    blocks: Vec<SampleBlock>,
    next_seq: Vec<u64>,
    opened: Vec<Option<Instant>>,
    first_group: u16,
    max_rows: usize,
    /// Groups that reached `max_rows` during the current frame.
    full: Vec<usize>,
}

impl Batches {
    fn new(groups: usize, cfg: &CanRunConfig) -> Self {
        let g0 = cfg.first_group;
        Batches {
            blocks: (0..groups)
                .map(|g| SampleBlock::new(g0 + g as u16, 0, 0))
                .collect(),
            next_seq: vec![0; groups],
            opened: vec![None; groups],
            first_group: g0,
            max_rows: cfg.max_rows.max(1),
            full: Vec::with_capacity(groups),
        }
    }

    fn push(&mut self, g: usize, t_ns: i64, row: &[f64], now: impl FnOnce() -> Instant) {
        let b = &mut self.blocks[g];
        if b.rows() == 0 {
            self.opened[g] = Some(now());
        }
        b.push_row(t_ns, row);
        if b.rows() >= self.max_rows {
            self.full.push(g);
        }
    }

    /// Takes group `g`'s block, leaving an empty one numbered after it.
    fn take(&mut self, g: usize) -> Option<SampleBlock> {
        if self.blocks[g].rows() == 0 {
            return None;
        }
        let seq = self.blocks[g].next_seq();
        let mut fresh = SampleBlock::new(self.first_group + g as u16, seq, 0);
        fresh.t_source_ns.reserve(self.max_rows);
        let mut b = std::mem::replace(&mut self.blocks[g], fresh);
        self.next_seq[g] = seq;
        self.opened[g] = None;
        b.t_host_ns = host_now_ns();
        Some(b)
    }

    fn aged(&self, max_age: Duration, now: Instant) -> Vec<usize> {
        (0..self.blocks.len())
            .filter(|&g| self.opened[g].is_some_and(|t| now.duration_since(t) >= max_age))
            .collect()
    }
}

fn host_now_ns() -> i64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i64)
}

/// Consecutive error frames of one kind, reported as one event.
struct ErrorRun {
    t_ns: i64,
    description: String,
    count: u64,
}

impl ErrorRun {
    fn event(&self) -> Event {
        Event {
            t_ns: self.t_ns,
            kind: EventKind::Info,
            group: None,
            count: self.count,
            message: format!("CAN error frame x{}: {}", self.count, self.description),
        }
    }
}

/// Frames between clock reads, event drains and stop checks when frames
/// keep coming (a file at full speed).
const HOUSEKEEPING_EVERY: u64 = 256;

/// Runs `frames` through `decoder` until the source ends, `stop` fires or
/// the pipeline closes; sends every row. Returns what it saw; a source
/// error ends the run after the rows so far have been sent.
pub async fn run_can_source<S: FrameSource>(
    mut frames: S,
    decoder: &mut CanDecoder,
    out: &mut SourceOutput,
    stop: Stop,
    cfg: &CanRunConfig,
) -> Result<CanRunStats, SourceError> {
    let mut run = Run {
        batches: Batches::new(decoder.group_count(), cfg),
        events: Vec::new(),
        errors: None,
        pace: None,
        stop,
        cfg: cfg.clone(),
        blocks: 0,
    };
    let result = run.main_loop(&mut frames, decoder, out).await;
    let closed = match result {
        Ok(()) => run.finish(&mut frames, decoder, out).await.is_err(),
        Err(RunEnd::Closed) => true,
        Err(RunEnd::Source(e)) => {
            let _ = run.finish(&mut frames, decoder, out).await;
            return Err(e);
        }
    };
    Ok(stats(decoder, &frames, run.blocks, closed))
}

enum RunEnd {
    Closed,
    Source(SourceError),
}

impl From<crate::acquire::Closed> for RunEnd {
    fn from(_: crate::acquire::Closed) -> Self {
        RunEnd::Closed
    }
}

struct Run {
    batches: Batches,
    events: Vec<Event>,
    errors: Option<ErrorRun>,
    /// Real-time pacing: (first frame time, host instant it was handled).
    pace: Option<(i64, Instant)>,
    stop: Stop,
    cfg: CanRunConfig,
    blocks: u64,
}

impl Run {
    async fn main_loop<S: FrameSource>(
        &mut self,
        frames: &mut S,
        decoder: &mut CanDecoder,
        out: &mut SourceOutput,
    ) -> Result<(), RunEnd> {
        let mut since = 0u64;
        loop {
            let next = frames.next_frame().map_err(RunEnd::Source)?;
            let frame = match next {
                NextFrame::End => return Ok(()),
                NextFrame::Idle => {
                    self.housekeeping(frames, out).await?;
                    if self.stop.is_stopped() {
                        return Ok(());
                    }
                    continue;
                }
                NextFrame::Frame(f) => f,
            };
            if self.cfg.realtime && !self.wait_until_due(frame.t_ns, frames, out).await? {
                return Ok(());
            }
            self.handle(&frame, frames, decoder, out).await?;
            since += 1;
            if since >= HOUSEKEEPING_EVERY {
                since = 0;
                self.housekeeping(frames, out).await?;
                if self.stop.is_stopped() {
                    return Ok(());
                }
                // A file at full speed never waits on I/O; let the
                // runtime's other tasks run.
                tokio::task::yield_now().await;
            }
        }
    }

    async fn handle<S: FrameSource>(
        &mut self,
        frame: &CanFrame,
        frames: &mut S,
        decoder: &mut CanDecoder,
        out: &mut SourceOutput,
    ) -> Result<(), RunEnd> {
        let batches = &mut self.batches;
        let mut now: Option<Instant> = None;
        let outcome = decoder.decode(frame, |g, t, row| {
            batches.push(g, t, row, || *now.get_or_insert_with(Instant::now));
        });
        while let Some(g) = self.batches.full.pop() {
            self.send(g, out).await?;
        }
        if outcome == FrameOutcome::Error {
            self.error_frame(frame, frames, out).await?;
        } else if let Some(run) = self.errors.take() {
            out.event(run.event()).await?;
        }
        Ok(())
    }

    async fn error_frame<S: FrameSource>(
        &mut self,
        frame: &CanFrame,
        frames: &mut S,
        out: &mut SourceOutput,
    ) -> Result<(), RunEnd> {
        if frame.is_bus_off() {
            if let Some(run) = self.errors.take() {
                out.event(run.event()).await?;
            }
            out.event(Event {
                t_ns: frame.t_ns,
                kind: EventKind::Info,
                group: None,
                count: 1,
                message: "bus-off".to_string(),
            })
            .await?;
            frames.bus_off(frame.t_ns);
            return Ok(());
        }
        let description = frame.error_description();
        match &mut self.errors {
            Some(run) if run.description == description => run.count += 1,
            _ => {
                if let Some(run) = self.errors.take() {
                    out.event(run.event()).await?;
                }
                self.errors = Some(ErrorRun {
                    t_ns: frame.t_ns,
                    description,
                    count: 1,
                });
            }
        }
        Ok(())
    }

    async fn send(&mut self, g: usize, out: &mut SourceOutput) -> Result<(), RunEnd> {
        if let Some(block) = self.batches.take(g) {
            out.block(block).await?;
            self.blocks += 1;
        }
        Ok(())
    }

    /// Sends aged blocks and the source's pending events.
    async fn housekeeping<S: FrameSource>(
        &mut self,
        frames: &mut S,
        out: &mut SourceOutput,
    ) -> Result<(), RunEnd> {
        for g in self.batches.aged(self.cfg.max_age, Instant::now()) {
            self.send(g, out).await?;
        }
        frames.drain_events(&mut self.events);
        for e in self.events.drain(..) {
            out.event(e).await?;
        }
        Ok(())
    }

    /// Real-time pacing: sleeps until the frame is due; false when stop
    /// fired while waiting.
    async fn wait_until_due<S: FrameSource>(
        &mut self,
        t_ns: i64,
        frames: &mut S,
        out: &mut SourceOutput,
    ) -> Result<bool, RunEnd> {
        let (t0, start) = *self.pace.get_or_insert((t_ns, Instant::now()));
        let due = start + Duration::from_nanos(t_ns.saturating_sub(t0).max(0) as u64);
        while Instant::now() < due {
            let step = (due - Instant::now()).min(self.cfg.max_age);
            tokio::select! {
                _ = tokio::time::sleep(step) => {}
                _ = self.stop.stopped() => return Ok(false),
            }
            self.housekeeping(frames, out).await?;
        }
        Ok(true)
    }

    /// Sends everything still held, then the end-of-run notes.
    async fn finish<S: FrameSource>(
        &mut self,
        frames: &mut S,
        decoder: &CanDecoder,
        out: &mut SourceOutput,
    ) -> Result<(), RunEnd> {
        if let Some(run) = self.errors.take() {
            out.event(run.event()).await?;
        }
        for g in 0..decoder.group_count() {
            self.send(g, out).await?;
        }
        frames.drain_events(&mut self.events);
        self.events.extend(summary_events(decoder));
        for e in self.events.drain(..) {
            out.event(e).await?;
        }
        out.finish().await?;
        Ok(())
    }
}

/// Info events for frames with unmapped ids and out-of-range values.
fn summary_events(decoder: &CanDecoder) -> Vec<Event> {
    let st = decoder.stats();
    let mut events = Vec::new();
    if st.unknown_id_frames > 0 {
        let ids: Vec<String> = st
            .unknown_ids
            .iter()
            .map(|(k, n)| {
                format!(
                    "0x{:X}{} x{n}",
                    k & 0x1FFF_FFFF,
                    if k & 0x8000_0000 != 0 { "x" } else { "" }
                )
            })
            .collect();
        events.push(Event {
            t_ns: 0,
            kind: EventKind::Info,
            group: None,
            count: st.unknown_id_frames,
            message: format!("frames with ids no channel maps: {}", ids.join(", ")),
        });
    }
    if st.extended_as_standard > 0 {
        events.push(Event {
            t_ns: 0,
            kind: EventKind::Info,
            group: None,
            count: st.extended_as_standard,
            message: format!(
                "{} extended frames with 11-bit ids decoded as the standard messages of those ids (the DBC has no extended message with them)",
                st.extended_as_standard
            ),
        });
    }
    for (name, n) in &st.broken_signals {
        events.push(Event {
            t_ns: 0,
            kind: EventKind::ParseError,
            group: None,
            count: *n,
            message: format!(
                "channel '{name}': {n} frames too short for its signal (NaN in those rows; the frames' other signals decoded)"
            ),
        });
    }
    for (name, why) in decoder.skipped_signals() {
        events.push(Event {
            t_ns: 0,
            kind: EventKind::Info,
            group: None,
            count: 1,
            message: format!("DBC signal {name} is not recorded: {why}"),
        });
    }
    for (g, name, n) in decoder.out_of_range() {
        events.push(Event {
            t_ns: 0,
            kind: EventKind::Info,
            group: None,
            count: n,
            message: format!("channel '{name}' (group {g}): {n} values outside the DBC range"),
        });
    }
    events
}

fn stats<S: FrameSource>(
    decoder: &CanDecoder,
    frames: &S,
    blocks: u64,
    closed: bool,
) -> CanRunStats {
    let st = decoder.stats();
    let mut input = frames.input_report().unwrap_or_default();
    if input.read == 0 {
        input.read = st.frames + frames.bad_records();
        input.rejected = input.rejected.max(frames.bad_records());
    }
    CanRunStats {
        input,
        frames: st.frames,
        decoded: st.decoded,
        rows: st.rows,
        blocks,
        unknown_id_frames: st.unknown_id_frames,
        unknown_ids: st
            .unknown_ids
            .iter()
            .map(|(k, n)| (k & 0x1FFF_FFFF, k & 0x8000_0000 != 0, *n))
            .collect(),
        error_frames: st.error_frames,
        bus_off: st.bus_off,
        remote_frames: st.remote_frames,
        too_short: st.too_short,
        bad_records: frames.bad_records(),
        reconnects: frames.reconnects(),
        out_of_range: decoder
            .out_of_range()
            .into_iter()
            .map(|(_, n, c)| (n, c))
            .collect(),
        broken_signals: st
            .broken_signals
            .iter()
            .map(|(n, c)| (n.clone(), *c))
            .collect(),
        skipped_signals: decoder.skipped_signals().to_vec(),
        closed,
    }
}

#[cfg(test)]
#[path = "source_tests.rs"]
mod tests;
