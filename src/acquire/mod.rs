//! Acquisition: sources that turn device bytes, CAN frames and file records
//! into timestamped [`SampleBlock`]s, and the bounded output every source
//! writes through.
//!
//! This module owns the source side of the pipeline boundary. Decoders are
//! pure (bytes in, rows out); the thin live adapters (serial port, CAN
//! socket) sit at the edge. It must not write files or know about sinks.

pub mod can;
pub mod detect;
pub mod ports;
pub mod report;
pub mod serial;
pub mod wav;

use crate::recording::{Event, EventKind, SampleBlock};
use std::sync::{Arc, Mutex};
use tokio::sync::{mpsc, watch};

/// What a source hands the pipeline.
#[derive(Clone, Debug, PartialEq)]
pub enum SourceMessage {
    Block(SampleBlock),
    Event(Event),
}

/// How a source behaves when the pipeline is full.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Overflow {
    /// Wait for room (file replay, `pacing = "max"`): nothing is lost.
    Wait,
    /// Drop the block and count it (live devices and real-time pacing,
    /// which cannot be paused); a Drop event with the exact sequence range
    /// reaches the pipeline before the next block that gets through.
    DropAndCount,
}

/// The pipeline has shut down; the source should stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the pipeline has closed")]
pub struct Closed;

/// A source's bounded output: sends blocks and events, applies the
/// overflow policy and keeps the loss accounting.
#[derive(Debug)]
pub struct SourceOutput {
    tx: mpsc::Sender<SourceMessage>,
    overflow: Overflow,
    /// Per group: dropped sequence range not yet reported
    /// (first_seq, last_seq inclusive, time of the first drop).
    pending: Vec<Option<(u64, u64, i64)>>,
    /// Samples (rows) dropped so far, all groups.
    pub dropped_rows: u64,
    /// Blocks delivered so far.
    pub sent_blocks: u64,
    /// Rows delivered so far, all groups.
    pub sent_rows: u64,
    /// Where the counts and undelivered drops go when the output is
    /// dropped (the runner's copy; see [`SourceOutput::with_ledger`]).
    ledger: Option<Arc<Mutex<OutputLedger>>>,
    end: Option<SourceEnd>,
}

/// What an output leaves behind when its source is done with it: the
/// counts, and the Drop events it had not delivered yet (a source that
/// returns without [`SourceOutput::finish`] loses none of them).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OutputLedger {
    pub sent_blocks: u64,
    pub sent_rows: u64,
    pub dropped_rows: u64,
    pub undelivered: Vec<Event>,
}

/// A run's end in source time: rows at or after the first row's time plus
/// `duration_ns` are not sent, and `stop` fires when one is offered.
#[derive(Debug)]
struct SourceEnd {
    duration_ns: i64,
    origin_ns: Option<i64>,
    reached: bool,
    stop: watch::Sender<bool>,
}

impl SourceOutput {
    pub fn new(tx: mpsc::Sender<SourceMessage>, overflow: Overflow) -> SourceOutput {
        SourceOutput {
            tx,
            overflow,
            pending: Vec::new(),
            dropped_rows: 0,
            sent_blocks: 0,
            sent_rows: 0,
            ledger: None,
            end: None,
        }
    }

    /// An output that leaves its counts and undelivered drops in the
    /// returned ledger when it is dropped.
    pub fn with_ledger(
        tx: mpsc::Sender<SourceMessage>,
        overflow: Overflow,
    ) -> (SourceOutput, Arc<Mutex<OutputLedger>>) {
        let ledger = Arc::new(Mutex::new(OutputLedger::default()));
        let mut out = SourceOutput::new(tx, overflow);
        out.ledger = Some(Arc::clone(&ledger));
        (out, ledger)
    }

    /// End the run after `duration_ns` of source time from the first row:
    /// later rows are cut (not counted as lost: they are past the end) and
    /// `stop` fires, so the source stops as it would at Ctrl-C.
    pub fn ending_after(mut self, duration_ns: i64, stop: watch::Sender<bool>) -> SourceOutput {
        self.end = Some(SourceEnd {
            duration_ns,
            origin_ns: None,
            reached: false,
            stop,
        });
        self
    }

    /// Cut `block` at the run's end in source time; false when nothing of
    /// it is left to send.
    fn cut_at_end(&mut self, block: &mut SampleBlock) -> bool {
        let Some(end) = &mut self.end else {
            return true;
        };
        let Some(&first) = block.t_source_ns.first() else {
            return !end.reached;
        };
        if end.reached {
            return false;
        }
        let stop_at = end
            .origin_ns
            .get_or_insert(first)
            .saturating_add(end.duration_ns);
        let Some(keep) = block.t_source_ns.iter().position(|&t| t >= stop_at) else {
            return true;
        };
        end.reached = true;
        let _ = end.stop.send(true);
        let channels = block.values.len() / block.rows().max(1);
        block.t_source_ns.truncate(keep);
        block.values.truncate(keep * channels);
        keep > 0
    }

    /// Send one block (its `group`, `first_seq` and rows set by the
    /// source; sequence numbers count rows per group, so a drop is a gap).
    pub async fn block(&mut self, mut block: SampleBlock) -> Result<(), Closed> {
        if !self.cut_at_end(&mut block) {
            return Ok(());
        }
        let rows = block.rows() as u64;
        let g = usize::from(block.group);
        if self.pending.len() <= g {
            self.pending.resize(g + 1, None);
        }
        match self.overflow {
            Overflow::Wait => {
                self.flush_pending_wait(g).await?;
                self.tx
                    .send(SourceMessage::Block(block))
                    .await
                    .map_err(|_| Closed)?;
                self.sent_blocks += 1;
                self.sent_rows += rows;
                Ok(())
            }
            Overflow::DropAndCount => {
                if self.pending[g].is_some() && !self.try_flush_pending(g)? {
                    self.drop_block(&block);
                    return Ok(());
                }
                match self.tx.try_send(SourceMessage::Block(block)) {
                    Ok(()) => {
                        self.sent_blocks += 1;
                        self.sent_rows += rows;
                        Ok(())
                    }
                    Err(mpsc::error::TrySendError::Full(SourceMessage::Block(b))) => {
                        self.drop_block(&b);
                        Ok(())
                    }
                    Err(mpsc::error::TrySendError::Full(_)) => unreachable!("sent a block"),
                    Err(mpsc::error::TrySendError::Closed(_)) => Err(Closed),
                }
            }
        }
    }

    /// Send an event (parse errors, reconnects, gaps). Events wait for room
    /// under either policy: they are rare and must not be lost.
    pub async fn event(&mut self, event: Event) -> Result<(), Closed> {
        self.tx
            .send(SourceMessage::Event(event))
            .await
            .map_err(|_| Closed)
    }

    /// Report any drops still pending (call before the source returns).
    pub async fn finish(&mut self) -> Result<(), Closed> {
        for g in 0..self.pending.len() {
            self.flush_pending_wait(g).await?;
        }
        Ok(())
    }

    fn drop_block(&mut self, b: &SampleBlock) {
        let rows = b.rows() as u64;
        if rows == 0 {
            return;
        }
        self.dropped_rows += rows;
        let last = b.first_seq + rows - 1;
        let t = b.t_source_ns.first().copied().unwrap_or(b.t_host_ns);
        let g = usize::from(b.group);
        self.pending[g] = Some(match self.pending[g] {
            Some((first, _, t0)) => (first, last, t0),
            None => (b.first_seq, last, t),
        });
    }

    fn drop_event(&self, g: usize) -> Option<Event> {
        self.pending[g].map(|(first, last, t)| Event::drop(t, g as u16, first, last))
    }

    /// Try to deliver the pending drop event of group `g`; false when full.
    fn try_flush_pending(&mut self, g: usize) -> Result<bool, Closed> {
        let Some(e) = self.drop_event(g) else {
            return Ok(true);
        };
        match self.tx.try_send(SourceMessage::Event(e)) {
            Ok(()) => {
                self.pending[g] = None;
                Ok(true)
            }
            Err(mpsc::error::TrySendError::Full(_)) => Ok(false),
            Err(mpsc::error::TrySendError::Closed(_)) => Err(Closed),
        }
    }

    async fn flush_pending_wait(&mut self, g: usize) -> Result<(), Closed> {
        if let Some(e) = self.pending.get(g).and_then(|_| self.drop_event(g)) {
            self.tx
                .send(SourceMessage::Event(e))
                .await
                .map_err(|_| Closed)?;
            self.pending[g] = None;
        }
        Ok(())
    }
}

impl Drop for SourceOutput {
    fn drop(&mut self) {
        let Some(ledger) = self.ledger.take() else {
            return;
        };
        let undelivered: Vec<Event> = (0..self.pending.len())
            .filter_map(|g| self.drop_event(g))
            .collect();
        let mut l = ledger.lock().unwrap_or_else(|e| e.into_inner());
        *l = OutputLedger {
            sent_blocks: self.sent_blocks,
            sent_rows: self.sent_rows,
            dropped_rows: self.dropped_rows,
            undelivered,
        };
    }
}

/// The stop signal every source watches (Ctrl-C, `--duration-s`).
#[derive(Clone, Debug)]
pub struct Stop(pub watch::Receiver<bool>);

impl Stop {
    /// A stop signal and its trigger.
    pub fn new() -> (watch::Sender<bool>, Stop) {
        let (tx, rx) = watch::channel(false);
        (tx, Stop(rx))
    }

    pub fn is_stopped(&self) -> bool {
        *self.0.borrow()
    }

    /// Resolves when stop is requested (or the trigger is gone).
    pub async fn stopped(&mut self) {
        while !*self.0.borrow_and_update() {
            if self.0.changed().await.is_err() {
                return;
            }
        }
    }
}

/// An informational event from a source.
pub fn info_event(
    t_ns: i64,
    group: Option<u16>,
    kind: EventKind,
    count: u64,
    message: String,
) -> Event {
    Event {
        t_ns,
        kind,
        group,
        count,
        message,
    }
}
