//! Dwells found as they end, for a live view: samples of the base and of
//! the channels are pushed as they arrive; at each whole window the
//! buffered record is split by `segments::detect` (the report's own
//! detection, on the same window grid, so a step is cut where the report
//! cuts it), and each `sine` segment followed by at least one window of
//! something else is reduced over its second half as the report reduces
//! it (`stepped::reduce_step`) and handed back, its samples dropped from
//! the buffer. The buffer is bounded: past `max_s` the oldest whole
//! windows go, counted in [`DwellTracker::dropped_samples`]. Each whole
//! window is judged once (`segments::window_is_tone`), and the detection
//! runs only while some buffered window holds a tone: on a random or road
//! excitation, which has none, the tracker costs one spectrum a window. Given the
//! loop's channels ([`DwellTracker::with_loop`]), each dwell also gets
//! its damper loop as the report computes it (`loops::step_loop`). A
//! dwell the report would fail on is handed back with its error, and
//! dropped like the others. Pure: no thread, clock or viewer (a pipeline
//! thread feeds it and logs).

use super::loops::{LoopChannels, StepLoop, step_loop};
use super::segments::{SegmentKind, WINDOW_S, detect, window_is_tone};
use super::stepped::{StepReduction, reduce_step};
use super::{AnalysisError, check_rate};
use crate::identify::BaseInput;

/// One dwell that has ended.
#[derive(Debug, PartialEq)]
pub struct FinishedDwell {
    /// Seconds from the first sample pushed.
    pub from_s: f64,
    pub to_s: f64,
    /// The frequency the detection found.
    pub freq_hz: f64,
    /// The step reduced, or why it could not be.
    pub result: Result<ReducedDwell, AnalysisError>,
}

/// What the report gives of one dwell.
#[derive(Clone, Debug, PartialEq)]
pub struct ReducedDwell {
    pub step: StepReduction,
    /// With [`DwellTracker::with_loop`]: the damper loop.
    pub damper_loop: Option<StepLoop>,
}

/// The streaming dwell detector.
pub struct DwellTracker {
    rate_hz: f64,
    kind: BaseInput,
    names: Vec<String>,
    window: usize,
    max_samples: usize,
    /// Samples before `base[0]` (emitted or dropped).
    offset: usize,
    base: Vec<f64>,
    channels: Vec<Vec<f64>>,
    dropped: u64,
    loop_channels: Option<LoopChannels>,
    /// Per whole window buffered: whether it holds a tone.
    tones: std::collections::VecDeque<bool>,
}

impl DwellTracker {
    /// A tracker of `names` channels beside the base, keeping at most
    /// `max_s` seconds (at least two windows).
    pub fn new(
        rate_hz: f64,
        kind: BaseInput,
        names: Vec<String>,
        max_s: f64,
    ) -> Result<DwellTracker, AnalysisError> {
        check_rate(rate_hz)?;
        let window = ((WINDOW_S * rate_hz).round() as usize).max(32);
        let max_samples = ((max_s * rate_hz) as usize).max(2 * window);
        Ok(DwellTracker {
            rate_hz,
            kind,
            channels: vec![Vec::new(); names.len()],
            names,
            window,
            max_samples,
            offset: 0,
            base: Vec::new(),
            dropped: 0,
            loop_channels: None,
            tones: std::collections::VecDeque::new(),
        })
    }

    /// Reduce each dwell's loop too, from these of the channels (indices
    /// into `names`).
    pub fn with_loop(mut self, channels: LoopChannels) -> DwellTracker {
        self.loop_channels = Some(channels);
        self
    }

    /// Seconds from the first sample pushed to the next one.
    pub fn now_s(&self) -> f64 {
        (self.offset + self.base.len()) as f64 / self.rate_hz
    }

    /// Forget what is buffered (counted as dropped) and go on from the
    /// next sample: after a gap in the data, or an error that the
    /// buffered samples would repeat.
    pub fn restart(&mut self) {
        let n = self.base.len();
        self.dropped += n as u64;
        self.drain(n);
    }

    /// The data has ended: the dwells still buffered, the last one ending
    /// with the data (as the report, which sees the whole record, ends it).
    pub fn finish(&mut self) -> Result<Vec<FinishedDwell>, AnalysisError> {
        if self.base.len() < self.window {
            return Ok(Vec::new());
        }
        let done = self.finished(f64::INFINITY)?;
        self.drain(self.base.len());
        Ok(done)
    }

    /// Samples dropped unanalysed because the buffer was full.
    pub fn dropped_samples(&self) -> u64 {
        self.dropped
    }

    /// One sample of the base and of each channel; the dwells that ended
    /// with it (at most a few, at a window boundary).
    pub fn push(&mut self, base: f64, row: &[f64]) -> Result<Vec<FinishedDwell>, AnalysisError> {
        if row.len() != self.channels.len() {
            return Err(AnalysisError::LengthMismatch {
                what: "dwell tracker row".into(),
                a: row.len(),
                b: self.channels.len(),
            });
        }
        self.base.push(base);
        for (c, v) in self.channels.iter_mut().zip(row) {
            c.push(*v);
        }
        if !self.base.len().is_multiple_of(self.window) {
            return Ok(Vec::new());
        }
        let newest = &self.base[self.base.len() - self.window..];
        self.tones.push_back(window_is_tone(newest, self.rate_hz)?);
        // A dwell has ended when a window of something else follows it.
        let end_s = (self.base.len() - self.window) as f64 / self.rate_hz;
        let done = self.finished(end_s)?;
        if self.base.len() > self.max_samples {
            self.drain(self.window);
            self.dropped += self.window as u64;
        }
        Ok(done)
    }

    /// The sine segments of the buffer that end by `end_s`, reduced, and
    /// their samples dropped.
    fn finished(&mut self, end_s: f64) -> Result<Vec<FinishedDwell>, AnalysisError> {
        // Without a tone in any window `detect` would find no dwell.
        if !self.tones.contains(&true) {
            return Ok(Vec::new());
        }
        let found = detect(&self.base, self.rate_hz)?;
        let mut out = Vec::new();
        let mut cut = 0;
        for s in &found {
            let (SegmentKind::Sine, Some(f)) = (s.kind, s.freq_hz) else {
                continue;
            };
            if s.to_s > end_s + 1e-9 {
                break;
            }
            // The second half of the dwell, as the report reduces it.
            let a = ((s.from_s + s.to_s) / 2.0 * self.rate_hz).round() as usize;
            let b = ((s.to_s * self.rate_hz).round() as usize).min(self.base.len());
            let t0 = self.offset as f64 / self.rate_hz;
            out.push(FinishedDwell {
                from_s: t0 + s.from_s,
                to_s: t0 + s.to_s,
                freq_hz: f,
                result: self.reduce(a, b, f),
            });
            cut = b;
        }
        // Whole windows only: the detection grid stays the record's.
        self.drain(cut - cut % self.window);
        Ok(out)
    }

    fn reduce(&self, a: usize, b: usize, f: f64) -> Result<ReducedDwell, AnalysisError> {
        let names: Vec<(String, &[f64])> = self
            .names
            .iter()
            .zip(&self.channels)
            .map(|(n, c)| (n.clone(), &c[a..b]))
            .collect();
        let step = reduce_step(&self.base[a..b], self.kind, &names, self.rate_hz, Some(f))?;
        let damper_loop = match self.loop_channels {
            Some(c) => {
                let ch = |k: usize| &self.channels[k][a..b];
                Some(step_loop(
                    ch(c.force),
                    ch(c.displacement),
                    c.velocity.map(ch),
                    self.rate_hz,
                    f,
                )?)
            }
            None => None,
        };
        Ok(ReducedDwell { step, damper_loop })
    }

    fn drain(&mut self, n: usize) {
        if n == 0 {
            return;
        }
        self.base.drain(..n);
        for c in self.channels.iter_mut() {
            c.drain(..n);
        }
        self.offset += n;
        // Whole windows, or everything (a restart, the end).
        let whole = (n / self.window).min(self.tones.len());
        self.tones.drain(..whole);
        if self.base.is_empty() {
            self.tones.clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const RATE: f64 = 500.0;
    /// (Hz, gain of the channel over the base, phase rad), 4 s each.
    const STEPS: [(f64, f64, f64); 3] = [(4.0, 1.5, -0.3), (6.5, 3.0, -1.2), (9.0, 0.8, -2.5)];

    fn record() -> (Vec<f64>, Vec<f64>) {
        let (mut base, mut y) = (Vec::new(), Vec::new());
        for (f, g, p) in STEPS {
            for k in 0..(4.0 * RATE) as usize {
                let t = k as f64 / RATE;
                base.push(0.002 * (2.0 * PI * f * t).sin());
                y.push(0.002 * g * (2.0 * PI * f * t + p).sin());
            }
        }
        base.extend(std::iter::repeat_n(0.0, (3.0 * RATE) as usize));
        y.extend(std::iter::repeat_n(0.0, (3.0 * RATE) as usize));
        (base, y)
    }

    #[test]
    fn each_step_is_reduced_once_as_it_ends_as_the_report_reduces_it() {
        let (base, y) = record();
        let mut t =
            DwellTracker::new(RATE, BaseInput::Displacement, vec!["y".into()], 60.0).unwrap();
        let mut done = Vec::new();
        for (k, (b, v)) in base.iter().zip(&y).enumerate() {
            for d in t.push(*b, &[*v]).unwrap() {
                // Ended: reported at most two windows after its end.
                assert!(k as f64 / RATE <= d.to_s + 2.0 * WINDOW_S + 1e-9);
                done.push(d);
            }
        }
        assert_eq!(done.len(), STEPS.len(), "{done:?}");
        // The report's path over the whole record.
        let batch: Vec<_> = detect(&base, RATE)
            .unwrap()
            .into_iter()
            .filter(|s| s.kind == SegmentKind::Sine)
            .collect();
        assert_eq!(batch.len(), STEPS.len());
        for ((d, s), (f, g, _)) in done.iter().zip(&batch).zip(STEPS) {
            assert!((d.from_s - s.from_s).abs() < 1e-9 && (d.to_s - s.to_s).abs() < 1e-9);
            let step = &d.result.as_ref().unwrap().step;
            assert!((step.freq_hz - f).abs() < 0.01 * f, "{d:?}");
            let m = step.frf["y"].magnitude;
            assert!((m - g).abs() < 0.01 * g, "{f} Hz: {m} against {g}");
        }
        assert_eq!(t.dropped_samples(), 0);
    }

    /// A record that ends in its last dwell: `finish` hands it back, as
    /// the report (which sees the whole record) reduces it.
    #[test]
    fn the_dwell_the_data_ends_in_is_reduced_at_the_end() {
        let (base, y) = record();
        let n = (12.0 * RATE) as usize;
        let mut t =
            DwellTracker::new(RATE, BaseInput::Displacement, vec!["y".into()], 60.0).unwrap();
        let mut done = Vec::new();
        for (b, v) in base[..n].iter().zip(&y[..n]) {
            done.extend(t.push(*b, &[*v]).unwrap());
        }
        assert_eq!(done.len(), 2, "{done:?}");
        done.extend(t.finish().unwrap());
        assert_eq!(done.len(), 3, "{done:?}");
        let last = &done[2];
        assert!((last.to_s - 12.0).abs() < 1e-9, "{last:?}");
        let m = last.result.as_ref().unwrap().step.frf["y"].magnitude;
        assert!((m - 0.8).abs() < 0.01 * 0.8, "{m}");
        assert!(t.finish().unwrap().is_empty());
        assert_eq!(t.dropped_samples(), 0);
    }

    #[test]
    fn a_full_buffer_drops_and_counts() {
        let mut t = DwellTracker::new(RATE, BaseInput::Displacement, vec![], 2.0).unwrap();
        for k in 0..(5.0 * RATE) as usize {
            let x = (2.0 * PI * 5.0 * k as f64 / RATE).sin();
            assert!(t.push(x, &[]).unwrap().is_empty());
        }
        assert!(
            t.dropped_samples() >= (2.0 * RATE) as u64,
            "{}",
            t.dropped_samples()
        );
    }
}
