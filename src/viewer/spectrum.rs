//! Rolling amplitude spectra for the live view: the last `window_s` seconds
//! of one channel, Hann-windowed, as a single-sided amplitude spectrum,
//! recomputed every `every_s` seconds of source time. Pure: samples in,
//! spectra out; no clock (time is the samples' own), bounded memory.
//!
//! Scaling: with the Hann window `w`, a sine of amplitude `A` on a bin
//! gives `|X_k| = A * sum(w) / 2`, so the amplitude spectrum is
//! `2 |X_k| / sum(w)` (DC and Nyquist not doubled). Off-bin tones read up to
//! 1.42 dB low (Hann scalloping loss); this is a view, not a measurement.

use realfft::RealFftPlanner;
use std::collections::VecDeque;

/// One spectrum, at the source time of its newest sample.
#[derive(Clone, Debug, PartialEq)]
pub struct AmplitudeSpectrum {
    pub t_ns: i64,
    /// Bin spacing.
    pub df_hz: f64,
    /// Amplitude per bin `k` (frequency `k * df_hz`), in the channel's unit.
    pub amplitude: Vec<f64>,
}

impl AmplitudeSpectrum {
    pub fn frequencies_hz(&self) -> Vec<f64> {
        (0..self.amplitude.len())
            .map(|k| k as f64 * self.df_hz)
            .collect()
    }

    /// The bin with the largest amplitude above DC: (frequency, amplitude).
    pub fn peak(&self) -> Option<(f64, f64)> {
        self.amplitude
            .iter()
            .enumerate()
            .skip(1)
            .filter(|(_, a)| a.is_finite())
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(k, &a)| (k as f64 * self.df_hz, a))
    }
}

pub use crate::identify::nonparam::hann;

/// The single-sided amplitude spectrum of `x` sampled at `fs_hz`, with a
/// Hann window (see the module docs for the scaling). The mean is removed
/// first so that an offset does not leak into the low bins.
pub fn amplitude_spectrum(
    planner: &mut RealFftPlanner<f64>,
    x: &[f64],
    fs_hz: f64,
) -> Option<(f64, Vec<f64>)> {
    let n = x.len();
    if n < 4 || !(fs_hz.is_finite() && fs_hz > 0.0) {
        return None;
    }
    let finite: Vec<f64> = x
        .iter()
        .map(|v| if v.is_finite() { *v } else { 0.0 })
        .collect();
    let mean = finite.iter().sum::<f64>() / n as f64;
    let w = hann(n);
    let gain: f64 = w.iter().sum();
    let mut input: Vec<f64> = finite.iter().zip(&w).map(|(v, w)| (v - mean) * w).collect();
    let fft = planner.plan_fft_forward(n);
    let mut out = fft.make_output_vec();
    fft.process(&mut input, &mut out).ok()?;
    let last = out.len() - 1;
    let amplitude = out
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let single_sided = if k == 0 || (k == last && n.is_multiple_of(2)) {
                1.0
            } else {
                2.0
            };
            single_sided * c.norm() / gain
        })
        .collect();
    Some((fs_hz / n as f64, amplitude))
}

/// The rolling spectrum of one channel.
#[derive(Debug)]
pub struct RollingSpectrum {
    window_s: f64,
    every_ns: i64,
    /// At most this many samples are kept (bounds memory whatever the rate).
    max_samples: usize,
    t: VecDeque<i64>,
    x: VecDeque<f64>,
    last_emit_ns: Option<i64>,
}

impl RollingSpectrum {
    /// Samples kept at most, whatever `window_s` and the rate say.
    pub const MAX_SAMPLES: usize = 1 << 17;

    pub fn new(window_s: f64, every_s: f64) -> Self {
        RollingSpectrum {
            window_s: window_s.max(0.0),
            every_ns: (every_s.max(0.0) * 1e9) as i64,
            max_samples: Self::MAX_SAMPLES,
            t: VecDeque::new(),
            x: VecDeque::new(),
            last_emit_ns: None,
        }
    }

    /// Take samples (in time order); returns a spectrum when one is due: at
    /// least `every_s` after the previous one and a full window collected.
    pub fn push(
        &mut self,
        planner: &mut RealFftPlanner<f64>,
        t: &[i64],
        x: &[f64],
    ) -> Option<AmplitudeSpectrum> {
        for (&t, &x) in t.iter().zip(x) {
            if self.t.len() == self.max_samples {
                self.t.pop_front();
                self.x.pop_front();
            }
            self.t.push_back(t);
            self.x.push_back(x);
        }
        let (&first, &newest) = (self.t.front()?, self.t.back()?);
        let window_ns = (self.window_s * 1e9) as i64;
        while self.t.len() > 2 && self.t.get(1).is_some_and(|&t1| newest - t1 >= window_ns) {
            self.t.pop_front();
            self.x.pop_front();
        }
        let start = self.t.front().copied().unwrap_or(first);
        let full = newest - start >= window_ns.saturating_sub(window_ns / 50)
            || self.t.len() == self.max_samples;
        let due = self
            .last_emit_ns
            .is_none_or(|last| newest - last >= self.every_ns);
        if !(full && due) {
            return None;
        }
        let n = self.t.len();
        let span_s = (newest - start) as f64 / 1e9;
        let fs_hz = (n - 1) as f64 / span_s;
        let (df_hz, amplitude) = amplitude_spectrum(planner, self.x.make_contiguous(), fs_hz)?;
        self.last_emit_ns = Some(newest);
        Some(AmplitudeSpectrum {
            t_ns: newest,
            df_hz,
            amplitude,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn sine(fs: f64, n: usize, f: f64, a: f64) -> (Vec<i64>, Vec<f64>) {
        let t: Vec<i64> = (0..n)
            .map(|k| (k as f64 / fs * 1e9).round() as i64)
            .collect();
        let x = t
            .iter()
            .map(|&t| 0.3 + a * (2.0 * std::f64::consts::PI * f * t as f64 / 1e9).sin())
            .collect();
        (t, x)
    }

    #[test]
    fn on_bin_sine_reads_its_amplitude_at_its_frequency() {
        let mut p = RealFftPlanner::new();
        // 2 kHz for 1 s: 1 Hz bins, 7 Hz is on a bin.
        let (_, x) = sine(2000.0, 2000, 7.0, 2.5);
        let (df, a) = amplitude_spectrum(&mut p, &x, 2000.0).unwrap();
        assert!((df - 1.0).abs() < 1e-12);
        let s = AmplitudeSpectrum {
            t_ns: 0,
            df_hz: df,
            amplitude: a,
        };
        let (f, amp) = s.peak().unwrap();
        assert_eq!(f, 7.0);
        assert!((amp - 2.5).abs() < 1e-9, "amplitude {amp}");
        // The offset was removed; far bins are small.
        assert!(s.amplitude[0] < 1e-9);
        assert!(s.amplitude[100] < 1e-6);
    }

    #[test]
    fn noise_does_not_move_the_peak() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut p = RealFftPlanner::new();
        let (_, mut x) = sine(2000.0, 4000, 7.0, 1.0);
        for v in &mut x {
            *v += rng.random_range(-0.3..0.3);
        }
        let (df, a) = amplitude_spectrum(&mut p, &x, 2000.0).unwrap();
        let s = AmplitudeSpectrum {
            t_ns: 0,
            df_hz: df,
            amplitude: a,
        };
        let (f, amp) = s.peak().unwrap();
        assert!((f - 7.0).abs() <= df, "peak at {f}");
        assert!((amp - 1.0).abs() < 0.1, "amplitude {amp}");
    }

    #[test]
    fn rolling_emits_after_a_full_window_then_every_period() {
        let mut p = RealFftPlanner::new();
        let mut r = RollingSpectrum::new(2.0, 1.0);
        let (t, x) = sine(1000.0, 10_000, 50.0, 1.0);
        let mut emitted = Vec::new();
        for (tb, xb) in t.chunks(100).zip(x.chunks(100)) {
            if let Some(s) = r.push(&mut p, tb, xb) {
                emitted.push(s);
            }
        }
        // Window full near t = 2 s, then one a second until 10 s.
        assert!(
            (7..=9).contains(&emitted.len()),
            "{} spectra",
            emitted.len()
        );
        assert!(emitted[0].t_ns >= 1_900_000_000);
        for w in emitted.windows(2) {
            assert!(w[1].t_ns - w[0].t_ns >= 1_000_000_000);
        }
        for s in &emitted {
            let (f, _) = s.peak().unwrap();
            assert!((f - 50.0).abs() <= s.df_hz);
            // About 2 s of 1 kHz: about 0.5 Hz bins.
            assert!((s.df_hz - 0.5).abs() < 0.01, "df {}", s.df_hz);
        }
    }

    #[test]
    fn memory_is_bounded_by_max_samples() {
        let mut p = RealFftPlanner::new();
        let mut r = RollingSpectrum::new(1e6, 1e6);
        r.max_samples = 1000;
        let (t, x) = sine(1000.0, 5000, 5.0, 1.0);
        let first = r.push(&mut p, &t, &x);
        assert_eq!(r.t.len(), 1000);
        // A full buffer counts as a full window.
        assert!(first.is_some());
    }
}
