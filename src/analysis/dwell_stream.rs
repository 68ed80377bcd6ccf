//! Dwells found as they end, for a live view: samples of the base and of
//! the channels are pushed as they arrive; at each whole window the
//! buffered record is split by `segments::detect` (the report's own
//! detection, on the same window grid, so a step is cut where the report
//! cuts it), and each `sine` segment followed by at least one window of
//! something else is reduced over its second half as the report reduces
//! it (`stepped::reduce_step`) and handed back, its samples dropped from
//! the buffer. The buffer is bounded: past `max_s` the oldest whole
//! windows go, counted in [`DwellTracker::dropped_samples`]. Pure: no
//! thread, clock or viewer (a pipeline thread feeds it and logs).

use super::segments::{SegmentKind, WINDOW_S, detect};
use super::stepped::{StepReduction, reduce_step};
use super::{AnalysisError, check_rate};
use crate::identify::BaseInput;

/// One dwell that has ended.
#[derive(Clone, Debug, PartialEq)]
pub struct FinishedDwell {
    /// Seconds from the first sample pushed.
    pub from_s: f64,
    pub to_s: f64,
    pub step: StepReduction,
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
        })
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
        let done = self.finished()?;
        if self.base.len() > self.max_samples {
            self.drain(self.window);
            self.dropped += self.window as u64;
        }
        Ok(done)
    }

    fn finished(&mut self) -> Result<Vec<FinishedDwell>, AnalysisError> {
        let found = detect(&self.base, self.rate_hz)?;
        let end_s = (self.base.len() - self.window) as f64 / self.rate_hz;
        let mut out = Vec::new();
        let mut cut = 0;
        for s in &found {
            let (SegmentKind::Sine, Some(f)) = (s.kind, s.freq_hz) else {
                continue;
            };
            if s.to_s > end_s + 1e-9 {
                break;
            }
            let a = ((s.from_s + s.to_s) / 2.0 * self.rate_hz).round() as usize;
            let b = ((s.to_s * self.rate_hz).round() as usize).min(self.base.len());
            let names: Vec<(String, &[f64])> = self
                .names
                .iter()
                .zip(&self.channels)
                .map(|(n, c)| (n.clone(), &c[a..b]))
                .collect();
            let step = reduce_step(&self.base[a..b], self.kind, &names, self.rate_hz, Some(f))?;
            let t0 = self.offset as f64 / self.rate_hz;
            out.push(FinishedDwell {
                from_s: t0 + s.from_s,
                to_s: t0 + s.to_s,
                step,
            });
            cut = b;
        }
        // Whole windows only: the detection grid stays the record's.
        self.drain(cut - cut % self.window);
        Ok(out)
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
            assert!((d.step.freq_hz - f).abs() < 0.01 * f, "{d:?}");
            let m = d.step.frf["y"].magnitude;
            assert!((m - g).abs() < 0.01 * g, "{f} Hz: {m} against {g}");
        }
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
