//! Data quality per channel, scanned sample by sample so a recording of
//! any length is checked in bounded memory: clipping (runs of at least
//! `CLIP_RUN` samples at exactly the channel's extreme value, as
//! `identify`'s check), the offset (mean), gaps and clock problems from the
//! timestamps (steps longer than 1.5 sample periods, steps that go back or
//! stand still, a measured rate off the nominal one). Drops are counted by
//! the recording; the caller adds them. Owns the scan; it must not read.

use serde::Serialize;

/// Samples in a row at the extreme that count as clipping.
pub const CLIP_RUN: usize = 5;

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelQuality {
    pub samples: u64,
    /// Time spent in clipped runs, s.
    pub clipped_s: f64,
    pub gaps: u64,
    /// Time missing in gaps, s.
    pub gap_s: f64,
    pub drops: u64,
    /// Mean value: a sensor offset where the quantity should average zero.
    pub offset: f64,
    /// Timestamps that went back or did not advance.
    pub clock_backwards: u64,
    /// Median-free measured rate: (samples - 1) / span, against the nominal.
    pub measured_rate_hz: f64,
    pub non_finite: u64,
}

/// The scan of one channel, fed sample by sample.
#[derive(Clone, Debug)]
pub struct QualityScan {
    rate_hz: f64,
    n: u64,
    sum: f64,
    non_finite: u64,
    first_ns: Option<i64>,
    last_ns: i64,
    gaps: u64,
    gap_s: f64,
    backwards: u64,
    run_value: f64,
    run_len: usize,
    max: f64,
    min: f64,
    at_max: u64,
    at_min: u64,
}

impl QualityScan {
    pub fn new(rate_hz: f64) -> QualityScan {
        QualityScan {
            rate_hz,
            n: 0,
            sum: 0.0,
            non_finite: 0,
            first_ns: None,
            last_ns: 0,
            gaps: 0,
            gap_s: 0.0,
            backwards: 0,
            run_value: f64::NAN,
            run_len: 0,
            max: f64::NEG_INFINITY,
            min: f64::INFINITY,
            at_max: 0,
            at_min: 0,
        }
    }

    pub fn push(&mut self, t_ns: i64, value: f64) {
        self.n += 1;
        if let Some(_first) = self.first_ns {
            let dt = (t_ns - self.last_ns) as f64 * 1e-9;
            let period = 1.0 / self.rate_hz;
            if dt <= 0.0 {
                self.backwards += 1;
            } else if dt > 1.5 * period {
                self.gaps += 1;
                self.gap_s += dt - period;
            }
        } else {
            self.first_ns = Some(t_ns);
        }
        self.last_ns = t_ns;
        if !value.is_finite() {
            self.non_finite += 1;
            self.end_run();
            return;
        }
        self.sum += value;
        if value == self.run_value {
            self.run_len += 1;
        } else {
            self.end_run();
            self.run_value = value;
            self.run_len = 1;
        }
        if value > self.max {
            self.max = value;
            self.at_max = 0;
        }
        if value < self.min {
            self.min = value;
            self.at_min = 0;
        }
    }

    /// A run ends: its samples count as clipped when it sits at the
    /// extreme seen so far (a later, larger extreme resets that count).
    fn end_run(&mut self) {
        if self.run_len >= CLIP_RUN {
            if self.run_value == self.max {
                self.at_max += self.run_len as u64;
            } else if self.run_value == self.min {
                self.at_min += self.run_len as u64;
            }
        }
        self.run_len = 0;
        self.run_value = f64::NAN;
    }

    pub fn finish(mut self, drops: u64) -> ChannelQuality {
        self.end_run();
        let span_s = (self.last_ns - self.first_ns.unwrap_or(self.last_ns)) as f64 * 1e-9;
        let finite = self.n - self.non_finite;
        ChannelQuality {
            samples: self.n,
            clipped_s: (self.at_max + self.at_min) as f64 / self.rate_hz,
            gaps: self.gaps,
            gap_s: self.gap_s,
            drops,
            offset: if finite > 0 {
                self.sum / finite as f64
            } else {
                0.0
            },
            clock_backwards: self.backwards,
            measured_rate_hz: if span_s > 0.0 {
                (self.n - 1) as f64 / span_s
            } else {
                0.0
            },
            non_finite: self.non_finite,
        }
    }
}

/// [`QualityScan`] over whole slices.
pub fn channel_quality(t_ns: &[i64], values: &[f64], rate_hz: f64, drops: u64) -> ChannelQuality {
    let mut scan = QualityScan::new(rate_hz);
    for (t, v) in t_ns.iter().zip(values) {
        scan.push(*t, *v);
    }
    scan.finish(drops)
}

impl ChannelQuality {
    /// Findings worth a line in a report, empty when the channel is clean.
    pub fn findings(&self, nominal_rate_hz: f64) -> Vec<String> {
        let mut out = Vec::new();
        if self.clipped_s > 0.0 {
            out.push(format!("clipped for {:.3} s", self.clipped_s));
        }
        if self.gaps > 0 {
            out.push(format!("{} gaps ({:.3} s missing)", self.gaps, self.gap_s));
        }
        if self.drops > 0 {
            out.push(format!("{} samples dropped", self.drops));
        }
        if self.clock_backwards > 0 {
            out.push(format!(
                "{} timestamps went back or stood still",
                self.clock_backwards
            ));
        }
        if self.non_finite > 0 {
            out.push(format!("{} samples not finite", self.non_finite));
        }
        let off = self.measured_rate_hz / nominal_rate_hz - 1.0;
        if self.measured_rate_hz > 0.0 && off.abs() > 0.01 && self.gaps == 0 {
            out.push(format!(
                "clock: measured {:.2} Hz against {nominal_rate_hz} Hz",
                self.measured_rate_hz
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn times(n: usize, rate: f64) -> Vec<i64> {
        (0..n).map(|i| (i as f64 * 1e9 / rate) as i64).collect()
    }

    #[test]
    fn clean_sine_has_no_findings() {
        let x: Vec<f64> = (0..2000).map(|i| 0.1 + (i as f64 * 0.05).sin()).collect();
        let q = channel_quality(&times(2000, 1000.0), &x, 1000.0, 0);
        assert_eq!(q.clipped_s, 0.0);
        assert!(q.findings(1000.0).is_empty(), "{q:?}");
        assert!((q.offset - 0.1).abs() < 0.01, "{q:?}");
    }

    #[test]
    fn saturation_gaps_and_backward_clock_are_found() {
        let rate = 1000.0;
        let x: Vec<f64> = (0..2000)
            .map(|i| (1.5 * (i as f64 * 0.01).sin()).clamp(-1.0, 1.0))
            .collect();
        let mut t = times(2000, rate);
        for v in t.iter_mut().skip(1000) {
            *v += 50_000_000; // a 50 ms gap
        }
        t[1500] = t[1499];
        let q = channel_quality(&t, &x, rate, 3);
        let clipped = x.iter().filter(|v| v.abs() == 1.0).count() as f64 / rate;
        assert!(
            (q.clipped_s - clipped).abs() < 1e-9 && clipped > 0.5,
            "{q:?}"
        );
        assert_eq!((q.gaps, q.clock_backwards, q.drops), (2, 1, 3), "{q:?}");
        assert!((q.gap_s - 0.05).abs() < 2e-3, "{q:?}");
        assert_eq!(q.findings(rate).len(), 4, "{:?}", q.findings(rate));
    }
}
