//! The road as the samples arrive, for the live view's road panel (issue
//! 15: "in the live view: current speed, road class and power per
//! corner"). Samples of the vehicle speed and of each corner's wheel and
//! body accelerations (and its voltage or current) go in, in blocks, in
//! any interleaving of the groups; out come, per corner, each distance
//! segment's class and G_d(n0) as it ends, and after each block the mean
//! electrical power over the last second.
//!
//! The segments are the report's (`analyse`): the same distance
//! (`Odometer`), the same cuts (`Cutter`, every `segment_m` along the
//! path), the same estimate (`segment_of`), and at the end the same rule
//! for a short last stretch (it joins the segment before, which is then
//! sent again, `Closed::JoinedTail`). So for the same samples a live
//! segment's class and G_d(n0) are the report's. The speed is the
//! report's too: interpolated linearly onto each corner's clock, held
//! before its first and after its last sample, so a corner's samples wait
//! (at most `SPEED_WAIT_S`) until the speed past their time has arrived.
//!
//! Unlike the report, a segment also ends after `TIME_WINDOW_S` of
//! samples (a car crawling or standing still covers no 100 m; the buffers
//! stay bounded): a time window, whose class is shown where its speed and
//! length allow an estimate (none for a car standing still). Rows the
//! panel did not get (gaps in a block's sequence), non-finite samples and
//! negative speeds are counted; a segment they touch is sent without a
//! class and says why.
//!
//! Pure: values in, updates out. It must not read files, name channels
//! in recordings, start threads or read clocks.

use super::{Cutter, Odometer, Segment, Settings, Stretch, Tyre, joins_previous};
use std::collections::VecDeque;

/// A segment ends after at most this much of its corner's clock.
pub const TIME_WINDOW_S: f64 = 60.0;
/// The power shown is the mean over this much of the corner's clock.
pub const POWER_WINDOW_S: f64 = 1.0;
/// Corner samples wait at most this long for the speed at their time;
/// after it the last speed is held for them (as the report holds the
/// speed after its last sample) and they are counted (`speed_held`).
pub const SPEED_WAIT_S: f64 = 2.0;
/// Speed samples kept at most for the corners still waiting.
const SPEED_KEEP: usize = 1 << 16;

/// The channel a corner's harvested power comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Electrical {
    Voltage,
    Current,
}

impl Electrical {
    /// The power of one sample across a load of `load_ohm`: u^2 / R for a
    /// voltage, i^2 R for a current (the report's).
    pub fn power_w(self, x: f64, load_ohm: f64) -> f64 {
        match self {
            Electrical::Voltage => x * x / load_ohm,
            Electrical::Current => x * x * load_ohm,
        }
    }
}

/// One corner as the stream needs it.
#[derive(Clone, Debug, PartialEq)]
pub struct CornerSetup {
    /// The corner's name ("" for a quarter car, "fl", ...).
    pub name: String,
    /// Its clock's rate; `None`: from its first block of two rows or more.
    pub rate_hz: Option<f64>,
    pub tyre: Tyre,
    /// The wheel's and the body's channel names, for what is said.
    pub wheel_channel: String,
    pub body_channel: String,
    /// The channel the power comes from, its name and the load, if any.
    pub electrical: Option<(Electrical, String, f64)>,
}

/// One corner's samples of one block, on its clock.
#[derive(Clone, Copy, Debug)]
pub struct CornerBlock<'a> {
    /// The block's first row's sequence number (a jump: rows not shown).
    pub first_seq: u64,
    pub t_ns: &'a [i64],
    pub wheel: &'a [f64],
    pub body: &'a [f64],
    /// The voltage or current (`CornerSetup::electrical`), if any.
    pub electrical: Option<&'a [f64]>,
}

/// Why a segment ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Closed {
    /// At the next multiple of the segment length.
    Distance,
    /// After `TIME_WINDOW_S` (a car crawling or standing still).
    TimeWindow,
    /// The data ended.
    End,
    /// The data ended less than half a segment after the last cut: the
    /// segment before, sent again with that stretch joined (the report's
    /// rule).
    JoinedTail,
}

/// A segment that ended, as the panel shows it.
#[derive(Clone, Debug, PartialEq)]
pub struct LiveSegment {
    pub corner: usize,
    pub segment: Segment,
    /// The source times of its first and last sample.
    pub t_from_ns: i64,
    pub t_to_ns: i64,
    pub closed: Closed,
    /// Why it has no class although its data may have allowed one.
    pub flaw: Option<String>,
}

/// A corner's mean power over the last `POWER_WINDOW_S`, at `t_ns`.
#[derive(Clone, Debug, PartialEq)]
pub struct LivePower {
    pub corner: usize,
    pub t_ns: i64,
    pub mean_power_w: f64,
}

/// What the stream hands back.
#[derive(Clone, Debug, PartialEq)]
pub enum Update {
    Segment(LiveSegment),
    Power(LivePower),
}

/// A corner's whole drive so far, and what was lost.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CornerTotals {
    pub samples: u64,
    pub distance_m: f64,
    /// Over every sample with a finite power; None without a channel.
    pub mean_power_w: Option<f64>,
    pub energy_j_per_km: Option<f64>,
    /// Rows missing from the blocks' sequence.
    pub rows_missed: u64,
    /// Non-finite wheel, body or electrical samples.
    pub non_finite: u64,
    /// Samples that waited too long for the speed and took the last one.
    pub speed_held: u64,
    /// Samples dropped because no speed had arrived at all.
    pub without_speed: u64,
}

/// One corner sample waiting for its speed.
#[derive(Clone, Copy, Debug)]
struct Row {
    t_ns: i64,
    wheel: f64,
    body: f64,
    electrical: Option<f64>,
    /// Rows missing just before this one.
    missed_before: u64,
}

/// The samples of the segment being filled.
#[derive(Clone, Debug, Default)]
struct Buffer {
    t_from_ns: i64,
    t_to_ns: i64,
    from_m: f64,
    to_m: f64,
    speed: Vec<f64>,
    wheel: Vec<f64>,
    body: Vec<f64>,
    flaw: Option<String>,
}

impl Buffer {
    fn len(&self) -> usize {
        self.speed.len()
    }

    fn flaw(&mut self, why: impl FnOnce() -> String) {
        if self.flaw.is_none() {
            self.flaw = Some(why());
        }
    }

    /// `self` followed by `next`.
    fn joined(mut self, next: Buffer) -> Buffer {
        self.t_to_ns = next.t_to_ns;
        self.to_m = next.to_m;
        self.speed.extend(next.speed);
        self.wheel.extend(next.wheel);
        self.body.extend(next.body);
        self.flaw = self.flaw.or(next.flaw);
        self
    }
}

struct CornerState {
    setup: CornerSetup,
    rate_hz: Option<f64>,
    pending: VecDeque<Row>,
    next_seq: Option<u64>,
    odometer: Odometer,
    cutter: Cutter,
    /// Samples taken so far, and the last one's time.
    taken: usize,
    last_t_ns: Option<i64>,
    current: Buffer,
    /// The segment before, while it may still take a short last stretch.
    previous: Option<Buffer>,
    power: VecDeque<f64>,
    power_sum_w: f64,
    power_samples: u64,
    totals: CornerTotals,
}

/// The speed samples (m/s) the waiting corner samples need.
#[derive(Default)]
struct SpeedTrack {
    first: Option<(i64, f64)>,
    samples: VecDeque<(i64, f64)>,
}

impl SpeedTrack {
    /// The speed at `x` as the report's `speed_at` gives it, once known:
    /// None while no speed at or after `x` has arrived.
    fn at(&self, x: i64) -> Option<f64> {
        let (t0, v0) = self.first?;
        if x <= t0 {
            return Some(v0);
        }
        let &(t_last, v_last) = self.samples.back()?;
        if x > t_last {
            return None;
        }
        let j = self.samples.partition_point(|s| s.0 <= x).max(1) - 1;
        match self.samples.get(j + 1) {
            None => Some(v_last),
            Some(&(t1, v1)) => {
                let (ta, va) = self.samples[j];
                let (ta, tb) = (ta as f64, t1 as f64);
                Some(va + (v1 - va) * (x as f64 - ta) / (tb - ta))
            }
        }
    }

    fn last(&self) -> Option<f64> {
        self.samples.back().map(|s| s.1)
    }

    /// Forget what no sample at or after `x` needs.
    fn trim(&mut self, x: i64) {
        while self.samples.len() >= 2 && self.samples[1].0 <= x {
            self.samples.pop_front();
        }
        while self.samples.len() > SPEED_KEEP {
            self.samples.pop_front();
        }
    }
}

/// The live road of every corner.
pub struct RoadStream {
    settings: Settings,
    corners: Vec<CornerState>,
    speed: SpeedTrack,
    /// Speed samples left out (not finite or negative), and the first.
    pub speed_rejected: u64,
    pub first_speed_rejection: Option<String>,
}

impl RoadStream {
    pub fn new(corners: Vec<CornerSetup>, settings: Settings) -> RoadStream {
        let corners = corners
            .into_iter()
            .map(|setup| CornerState {
                rate_hz: setup.rate_hz,
                setup,
                pending: VecDeque::new(),
                next_seq: None,
                odometer: Odometer::default(),
                cutter: Cutter::new(settings.segment_m),
                taken: 0,
                last_t_ns: None,
                current: Buffer::default(),
                previous: None,
                power: VecDeque::new(),
                power_sum_w: 0.0,
                power_samples: 0,
                totals: CornerTotals::default(),
            })
            .collect();
        RoadStream {
            settings,
            corners,
            speed: SpeedTrack::default(),
            speed_rejected: 0,
            first_speed_rejection: None,
        }
    }

    pub fn corners(&self) -> Vec<&CornerSetup> {
        self.corners.iter().map(|c| &c.setup).collect()
    }

    /// Speed samples (m/s) of `channel` at `t_ns`; a sample that is not a
    /// finite, non-negative number is left out and counted.
    pub fn push_speed(&mut self, channel: &str, t_ns: &[i64], speed_m_per_s: &[f64]) {
        for (&t, &v) in t_ns.iter().zip(speed_m_per_s) {
            if !(v.is_finite() && v >= 0.0) {
                self.speed_rejected += 1;
                self.first_speed_rejection
                    .get_or_insert_with(|| format!("channel {channel}: speed {v} at t = {t} ns"));
                continue;
            }
            if self.speed.samples.back().is_some_and(|s| t <= s.0) {
                continue;
            }
            self.speed.first.get_or_insert((t, v));
            self.speed.samples.push_back((t, v));
        }
    }

    /// One block of corner `corner`'s samples; returns what it completed
    /// (with those of any corner whose samples the speed released).
    pub fn push_corner(&mut self, corner: usize, block: &CornerBlock<'_>) -> Vec<Update> {
        let Some(c) = self.corners.get_mut(corner) else {
            return Vec::new();
        };
        let n = block.t_ns.len();
        if c.rate_hz.is_none() && n >= 2 {
            let span_s = (block.t_ns[n - 1] - block.t_ns[0]) as f64 * 1e-9;
            c.rate_hz = (span_s > 0.0).then(|| (n - 1) as f64 / span_s);
        }
        let missed = c.next_seq.map_or(0, |s| block.first_seq.saturating_sub(s));
        c.totals.rows_missed += missed;
        c.next_seq = Some(block.first_seq + n as u64);
        for k in 0..n {
            c.pending.push_back(Row {
                t_ns: block.t_ns[k],
                wheel: block.wheel[k],
                body: block.body[k],
                electrical: block.electrical.map(|e| e[k]),
                missed_before: if k == 0 { missed } else { 0 },
            });
        }
        self.poll(false)
    }

    /// Take every corner sample whose speed is known; with `end`, all of
    /// them (the speed held after its last sample).
    fn poll(&mut self, end: bool) -> Vec<Update> {
        let mut out = Vec::new();
        for (i, c) in self.corners.iter_mut().enumerate() {
            let Some(rate) = c.rate_hz else { continue };
            let wait = (SPEED_WAIT_S * rate) as usize;
            let mut took = false;
            while let Some(row) = c.pending.front().copied() {
                let v = match self.speed.at(row.t_ns) {
                    Some(v) => v,
                    None if end || c.pending.len() > wait => match self.speed.last() {
                        Some(v) => {
                            c.totals.speed_held += 1;
                            v
                        }
                        None => {
                            c.totals.without_speed += 1;
                            c.pending.pop_front();
                            continue;
                        }
                    },
                    None => break,
                };
                c.pending.pop_front();
                c.take(i, row, v, rate, &mut out);
                took = true;
            }
            if took && let Some(p) = c.power_now(i) {
                out.push(Update::Power(p));
            }
        }
        let oldest = self
            .corners
            .iter()
            .filter_map(|c| c.pending.front().map(|r| r.t_ns).or(c.last_t_ns))
            .min();
        if let Some(x) = oldest {
            self.speed.trim(x);
        }
        out
    }

    /// The end of the data: every waiting sample taken, every corner's
    /// last segment sent (joined to the one before when short, as the
    /// report joins it).
    pub fn finish(&mut self) -> Vec<Update> {
        let mut out = self.poll(true);
        let segment_m = self.settings.segment_m;
        for (i, c) in self.corners.iter_mut().enumerate() {
            if c.current.len() == 0 {
                continue;
            }
            let Some(rate) = c.rate_hz else { continue };
            let tail = std::mem::take(&mut c.current);
            let (buffer, closed) = match c.previous.take() {
                Some(prev) if joins_previous(tail.from_m, tail.to_m, segment_m) => {
                    (prev.joined(tail), Closed::JoinedTail)
                }
                _ => (tail, Closed::End),
            };
            out.push(Update::Segment(close(
                i,
                buffer,
                closed,
                rate,
                &c.setup.tyre,
            )));
        }
        out
    }

    /// Corner `corner`'s drive so far.
    pub fn totals(&self, corner: usize) -> Option<CornerTotals> {
        self.corners.get(corner).map(|c| c.totals.clone())
    }
}

impl CornerState {
    /// Sample `row` at speed `v` into its segment, closing the segment
    /// before when the sample starts a new one.
    fn take(&mut self, corner: usize, row: Row, v: f64, rate: f64, out: &mut Vec<Update>) {
        let dt = 1.0 / rate;
        // Across rows not shown, the distance of the time they spanned.
        let step = match (row.missed_before, self.last_t_ns) {
            (m, Some(last)) if m > 0 => (row.t_ns - last) as f64 * 1e-9,
            _ => dt,
        };
        let x = self.odometer.step(v, step);
        let missed = row.missed_before;
        let gap = || format!("{missed} rows not shown (the panel fell behind)");
        if missed > 0 {
            self.current.flaw(gap);
        }
        let window = (TIME_WINDOW_S * rate) as usize;
        let closed = if self.cutter.cuts(self.taken, x) {
            Some(Closed::Distance)
        } else if self.current.len() >= window.max(1) {
            Some(Closed::TimeWindow)
        } else {
            None
        };
        if let Some(kind) = closed {
            let done = std::mem::take(&mut self.current);
            out.push(Update::Segment(close(
                corner,
                done.clone(),
                kind,
                rate,
                &self.setup.tyre,
            )));
            self.previous = (kind == Closed::Distance).then_some(done);
            if missed > 0 {
                self.current.flaw(gap);
            }
        }
        if self.current.len() == 0 {
            self.current.t_from_ns = row.t_ns;
            self.current.from_m = x;
        }
        self.current.t_to_ns = row.t_ns;
        self.current.to_m = x;
        self.taken += 1;
        self.last_t_ns = Some(row.t_ns);
        self.totals.samples += 1;
        self.totals.distance_m = x;
        let bad = [
            (&self.setup.wheel_channel, row.wheel),
            (&self.setup.body_channel, row.body),
        ]
        .into_iter()
        .find(|(_, value)| !value.is_finite());
        if let Some((channel, value)) = bad {
            self.totals.non_finite += 1;
            let index = self.taken - 1;
            self.current
                .flaw(|| format!("channel {channel}: sample {index} is {value} (not finite)"));
        }
        self.current.speed.push(v);
        self.current.wheel.push(row.wheel);
        self.current.body.push(row.body);
        self.add_power(row, rate, dt);
    }

    fn add_power(&mut self, row: Row, rate: f64, dt: f64) {
        let (Some((kind, _, load_ohm)), Some(x)) = (&self.setup.electrical, row.electrical) else {
            return;
        };
        if !x.is_finite() {
            self.totals.non_finite += 1;
            return;
        }
        let p = kind.power_w(x, *load_ohm);
        self.power.push_back(p);
        while self.power.len() > ((POWER_WINDOW_S * rate) as usize).max(1) {
            self.power.pop_front();
        }
        self.power_sum_w += p;
        self.power_samples += 1;
        let n = self.power_samples as f64;
        self.totals.mean_power_w = Some(self.power_sum_w / n);
        let km = self.totals.distance_m / 1000.0;
        self.totals.energy_j_per_km =
            (self.totals.distance_m >= 1.0).then(|| self.power_sum_w * dt / km);
    }

    fn power_now(&self, corner: usize) -> Option<LivePower> {
        if self.power.is_empty() {
            return None;
        }
        Some(LivePower {
            corner,
            t_ns: self.last_t_ns?,
            mean_power_w: self.power.iter().sum::<f64>() / self.power.len() as f64,
        })
    }
}

/// A finished segment's road (`segment_of`: the report's), or none where
/// a flaw spoils its samples.
fn close(corner: usize, b: Buffer, closed: Closed, rate: f64, tyre: &Tyre) -> LiveSegment {
    let stretch = Stretch {
        from_m: b.from_m,
        to_m: b.to_m,
        speed: &b.speed,
        wheel: &b.wheel,
        body: &b.body,
    };
    let (mut segment, _) = super::segment_of(&stretch, rate, tyre);
    if b.flaw.is_some() {
        segment.gd_n0_m3 = None;
        segment.class = None;
        segment.band_cycles_per_m = None;
    }
    LiveSegment {
        corner,
        segment,
        t_from_ns: b.t_from_ns,
        t_to_ns: b.t_to_ns,
        closed,
        flaw: b.flaw,
    }
}

#[cfg(test)]
#[path = "stream_tests.rs"]
mod tests;
