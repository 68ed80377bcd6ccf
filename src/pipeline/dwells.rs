//! Stepped-sine steps and damper loops in the live view: the base motion
//! and the channels a step reduces (the report's, `FitChannels`) go to
//! a thread of their own that runs `analysis::DwellTracker`; each dwell
//! that ends is drawn as the report computes it: one FRF point per
//! channel over its FRF panel, the force-displacement and force-velocity
//! loops where force and relative displacement are recorded, and a line
//! in the events log.
//!
//! A lossless sink that never waits for the analysis beside a viewer:
//! taking a block copies its columns into a bounded queue; when the queue
//! is full the block is not analysed (counted, and noted once per
//! stretch), and the next block starts the tracker over (a dwell across
//! the hole is not reduced). Beside a saved view it waits instead, as the
//! view does. A gap in the data (sequence or timestamps) starts the
//! tracker over too, after reducing what it holds. Owns the thread and
//! the hand-over; the detection and the reduction are `analysis`'s.

use super::Sink;
use super::view::{LoopView, SharedCanvas, StepPoint};
use crate::analysis::dwell_stream::{DwellTracker, FinishedDwell, ReducedDwell};
use crate::analysis::loops::loop_channels;
use crate::identify::{BaseInput, FitChannels};
use crate::recording::{ChannelGroup, Event, SampleBlock};
use crate::rig::Rig;
use std::convert::Infallible;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};

/// Blocks queued for the analysis thread at most.
pub const DWELL_QUEUE: usize = 256;
/// Rows the rate is taken from before the tracker starts.
const RATE_ROWS: usize = 64;
/// The tracker keeps this much data at most: a dwell longer than this is
/// reduced over its last `MAX_DWELL_S` (the oldest windows are dropped,
/// as they are on a random excitation, where no dwell ever ends).
pub const MAX_DWELL_S: f64 = 60.0;

/// What the analysis needs to know of the channels.
#[derive(Clone, Debug)]
struct Plan {
    group: u16,
    stride: usize,
    /// Base column, then the outputs' columns.
    columns: Vec<usize>,
    kind: BaseInput,
    names: Vec<String>,
    units: Vec<String>,
    loop_channels: Option<crate::analysis::loops::LoopChannels>,
}

/// One block's wanted columns, row-major (base first).
struct Chunk {
    /// The tracker must start over before this chunk (samples before it
    /// were not analysed).
    restart: bool,
    t_ns: Vec<i64>,
    rows: Vec<f64>,
}

/// What the analysis thread did, for the summary.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DwellStats {
    pub dwells: u64,
    pub loops: u64,
    /// Dwells the reduction refused (each noted with its reason).
    pub failed: u64,
    /// Samples the tracker dropped: older than `MAX_DWELL_S` with no
    /// dwell ended, or buffered at a restart.
    pub unanalysed_samples: u64,
    /// Tracker errors (e.g. a non-finite sample), each followed by a restart.
    pub errors: u64,
}

pub struct DwellSink {
    plan: Plan,
    view: SharedCanvas,
    tx: Option<SyncSender<Chunk>>,
    worker: Option<std::thread::JoinHandle<DwellStats>>,
    wait: bool,
    next_seq: Option<u64>,
    /// A block was not queued: the next one restarts the tracker.
    broken: bool,
    /// Rows not analysed because the queue was full, in how many stretches.
    queue_full_rows: u64,
    queue_full_stretches: u64,
}

impl DwellSink {
    /// The sink for the group holding the base motion and the channels
    /// the report reduces; None without base motion (a road test) or
    /// outputs.
    pub fn new(rig: &Rig, groups: &[ChannelGroup], view: SharedCanvas) -> Option<DwellSink> {
        DwellSink::with_queue(rig, groups, view, DWELL_QUEUE)
    }

    /// As [`DwellSink::new`], with room for `queue` blocks.
    fn with_queue(
        rig: &Rig,
        groups: &[ChannelGroup],
        view: SharedCanvas,
        queue: usize,
    ) -> Option<DwellSink> {
        let fit = FitChannels::find(rig, groups).ok()?;
        let group = &groups[fit.group];
        let quantities: Vec<(&str, usize)> = fit
            .outputs
            .iter()
            .map(|o| (o.quantity.as_str(), o.harvester))
            .collect();
        let plan = Plan {
            group: u16::try_from(fit.group).ok()?,
            stride: group.channels.len(),
            columns: fit.columns(),
            kind: fit.input_kind,
            names: fit.outputs.iter().map(|o| o.name.clone()).collect(),
            units: fit
                .outputs
                .iter()
                .map(|o| group.channels[o.column].unit.clone())
                .collect(),
            loop_channels: loop_channels(&quantities),
        };
        let wait = view.is_lossless();
        let (tx, rx) = sync_channel::<Chunk>(queue.max(1));
        let worker = Worker::new(plan.clone(), view.clone());
        let worker = std::thread::Builder::new()
            .name("live dwells".into())
            .spawn(move || worker.run(rx))
            .ok()?;
        Some(DwellSink {
            plan,
            view,
            tx: Some(tx),
            worker: Some(worker),
            wait,
            next_seq: None,
            broken: false,
            queue_full_rows: 0,
            queue_full_stretches: 0,
        })
    }

    /// Whether the loops can be drawn (force and relative displacement
    /// recorded beside the base motion): the view's Loops tab.
    pub fn draws_loops(rig: &Rig, groups: &[ChannelGroup]) -> bool {
        FitChannels::find(rig, groups).is_ok_and(|f| {
            let q: Vec<(&str, usize)> = f
                .outputs
                .iter()
                .map(|o| (o.quantity.as_str(), o.harvester))
                .collect();
            loop_channels(&q).is_some()
        })
    }

    fn chunk(&self, block: &SampleBlock, restart: bool) -> Chunk {
        let mut rows = Vec::with_capacity(block.rows() * self.plan.columns.len());
        for row in block.values.chunks_exact(self.plan.stride.max(1)) {
            rows.extend(self.plan.columns.iter().map(|&c| row[c]));
        }
        Chunk {
            restart,
            t_ns: block.t_source_ns.clone(),
            rows,
        }
    }
}

impl Sink for DwellSink {
    type Error = Infallible;

    fn write_block(&mut self, block: &SampleBlock) -> Result<(), Infallible> {
        if block.group != self.plan.group || block.rows() == 0 {
            return Ok(());
        }
        let gap = self.next_seq.is_some_and(|s| s != block.first_seq);
        self.next_seq = Some(block.next_seq());
        let chunk = self.chunk(block, gap || self.broken);
        let Some(tx) = &self.tx else { return Ok(()) };
        let sent = if self.wait {
            tx.send(chunk).map_err(|e| TrySendError::Disconnected(e.0))
        } else {
            tx.try_send(chunk)
        };
        match sent {
            Ok(()) => self.broken = false,
            Err(TrySendError::Full(_)) => {
                self.queue_full_rows += block.rows() as u64;
                if !self.broken {
                    self.queue_full_stretches += 1;
                    let t = block.t_source_ns[0];
                    self.view.log_note(
                        t,
                        true,
                        "step analysis fell behind: blocks from here are not analysed \
                         (a dwell across them is not reduced)"
                            .into(),
                    );
                }
                self.broken = true;
            }
            Err(TrySendError::Disconnected(_)) => self.tx = None,
        }
        Ok(())
    }

    fn write_event(&mut self, _event: &Event) -> Result<(), Infallible> {
        // Gaps show in the blocks' sequence numbers and timestamps.
        Ok(())
    }

    fn finish(mut self: Box<Self>) -> Result<String, Infallible> {
        self.tx = None;
        let stats = self
            .worker
            .take()
            .and_then(|w| w.join().ok())
            .unwrap_or_default();
        Ok(summary(&stats, self.queue_full_rows))
    }
}

/// "live view: 8 dwells reduced, 8 loops drawn" and what was not analysed.
fn summary(s: &DwellStats, queue_full_rows: u64) -> String {
    let mut line = if s.dwells == 0 {
        "live view: no sine dwell seen (no stepped-sine points or loops drawn)".to_string()
    } else {
        format!(
            "live view: {} dwell(s) reduced, {} loop(s) drawn",
            s.dwells - s.failed,
            s.loops
        )
    };
    if s.failed > 0 {
        line += &format!(
            ", {} dwell(s) could not be reduced (see the events log)",
            s.failed
        );
    }
    if queue_full_rows > 0 {
        line += &format!(", {queue_full_rows} rows not analysed (the step analysis fell behind)");
    }
    if s.errors > 0 {
        line += &format!(", {} analysis error(s) (see the events log)", s.errors);
    }
    line
}

/// The analysis thread's state.
struct Worker {
    plan: Plan,
    view: SharedCanvas,
    /// The tracker, the source time of its first sample and the rate.
    tracker: Option<(DwellTracker, i64, f64)>,
    /// Rows held until two timestamps give the rate.
    pending: Vec<(i64, Vec<f64>)>,
    last_t: Option<i64>,
    stats: DwellStats,
}

impl Worker {
    fn new(plan: Plan, view: SharedCanvas) -> Worker {
        Worker {
            plan,
            view,
            tracker: None,
            pending: Vec::new(),
            last_t: None,
            stats: DwellStats::default(),
        }
    }

    fn run(mut self, rx: Receiver<Chunk>) -> DwellStats {
        for chunk in rx {
            if chunk.restart {
                self.end_tracker();
            }
            let width = self.plan.columns.len();
            for (t, row) in chunk.t_ns.iter().zip(chunk.rows.chunks_exact(width)) {
                self.push(*t, row);
            }
        }
        self.end_tracker();
        self.stats
    }

    /// Reduce what the tracker holds and forget it.
    fn end_tracker(&mut self) {
        self.pending.clear();
        self.last_t = None;
        if let Some((mut tracker, t0, _)) = self.tracker.take() {
            match tracker.finish() {
                Ok(done) => self.draw(&done, t0),
                Err(e) => {
                    self.stats.errors += 1;
                    let text = format!("step analysis at the end of the data: {e}");
                    self.view.log_note(at(t0, tracker.now_s()), true, text);
                }
            }
            self.stats.unanalysed_samples += tracker.dropped_samples();
        }
    }

    fn push(&mut self, t: i64, row: &[f64]) {
        // A step in time over 1.5 sample periods is a gap.
        if let (Some(last), Some((_, _, rate))) = (self.last_t, &self.tracker)
            && (t - last) as f64 > 1.5e9 / rate
        {
            self.end_tracker();
        }
        self.last_t = Some(t);
        if self.tracker.is_none() {
            self.pending.push((t, row.to_vec()));
            self.start();
            return;
        }
        let Some((tracker, t0, _)) = &mut self.tracker else {
            return;
        };
        match tracker.push(row[0], &row[1..]) {
            Ok(done) if done.is_empty() => {}
            Ok(done) => {
                let t0 = *t0;
                self.draw(&done, t0);
            }
            Err(e) => {
                let t = at(*t0, tracker.now_s());
                tracker.restart();
                self.stats.errors += 1;
                let text = format!("step analysis: {e}; starting over");
                self.view.log_note(t, true, text);
            }
        }
    }

    /// With `RATE_ROWS` rows, the rate (their median step, as the report
    /// takes it): start the tracker on what is held.
    fn start(&mut self) {
        if self.pending.len() < RATE_ROWS {
            return;
        }
        let mut steps: Vec<i64> = self.pending.windows(2).map(|w| w[1].0 - w[0].0).collect();
        steps.sort_unstable();
        let median = steps[steps.len() / 2];
        if median <= 0 {
            self.pending.clear();
            return;
        }
        let rate = 1e9 / median as f64;
        let names = self.plan.names.clone();
        let Ok(tracker) = DwellTracker::new(rate, self.plan.kind, names, MAX_DWELL_S) else {
            self.pending.clear();
            return;
        };
        let tracker = match self.plan.loop_channels {
            Some(c) => tracker.with_loop(c),
            None => tracker,
        };
        let pending = std::mem::take(&mut self.pending);
        self.tracker = Some((tracker, pending[0].0, rate));
        self.last_t = None;
        for (t, row) in pending {
            self.push(t, &row);
        }
    }

    fn draw(&mut self, done: &[FinishedDwell], t0: i64) {
        for d in done {
            self.stats.dwells += 1;
            let step = self.stats.dwells as usize;
            let t = t0 + (d.to_s * 1e9).round() as i64;
            match &d.result {
                Ok(r) => {
                    if r.damper_loop.is_some() {
                        self.stats.loops += 1;
                    }
                    draw_dwell(self.view.as_ref(), &self.plan, (step, t), d, r);
                }
                Err(e) => {
                    self.stats.failed += 1;
                    let text = format!(
                        "step {step} at {:.2} Hz ({:.1}-{:.1} s): not reduced: {e}",
                        d.freq_hz, d.from_s, d.to_s
                    );
                    self.view.log_note(t, true, text);
                }
            }
        }
    }
}

/// Source time `s` seconds (of the tracker's samples) after `t0`.
fn at(t0: i64, s: f64) -> i64 {
    t0 + (s * 1e9).round() as i64
}

/// One reduced dwell: its FRF points, its loops, its note.
fn draw_dwell(
    view: &dyn super::view::Canvas,
    plan: &Plan,
    (step, t): (usize, i64),
    d: &FinishedDwell,
    r: &ReducedDwell,
) {
    let s = &r.step;
    let mut parts = Vec::new();
    if let Some(l) = &r.damper_loop {
        let c = plan.loop_channels.expect("a loop has its channels");
        let velocity = match c.velocity {
            Some(v) => plan.names[v].clone(),
            None => format!("d/dt {}", plan.names[c.displacement]),
        };
        view.log_loop(
            t,
            &LoopView {
                step,
                freq_hz: s.freq_hz,
                amplitude_m: s.amplitude_m,
                points: &l.points,
                channels: [&plan.names[c.force], &plan.names[c.displacement], &velocity],
            },
        );
        parts.push(format!(
            "c_eq {} N s/m",
            crate::format::sig(l.numbers.c_eq_ns_per_m, 4)
        ));
    }
    for (name, unit) in plan.names.iter().zip(&plan.units) {
        let Some(p) = s.frf.get(name) else { continue };
        view.log_frf_step(
            name,
            t,
            &StepPoint {
                step,
                freq_hz: s.freq_hz,
                magnitude: p.magnitude,
                magnitude_std: p.std,
                phase_deg: p.phase_deg,
                phase_std_deg: p.phase_std_deg,
            },
        );
        parts.push(format!(
            "|H| {name} {} {unit}/m at {:.1} deg",
            crate::format::sig(p.magnitude, 4),
            p.phase_deg
        ));
    }
    let text = format!(
        "step {step} at {:.2} Hz, base {} mm ({:.1}-{:.1} s): {}",
        s.freq_hz,
        crate::format::sig(s.amplitude_m * 1e3, 3),
        d.from_s,
        d.to_s,
        parts.join(", ")
    );
    view.log_note(t, false, text);
}

#[cfg(test)]
#[path = "dwells_tests.rs"]
mod tests;
