//! Test detection: splits a base-motion record into its test segments
//! (sine dwells and stepped-sine steps with their frequency and amplitude
//! found from the data, sweeps, random and road segments, impacts), each
//! with its time range. The record is cut into one-second windows; each
//! window is judged by its Hann spectrum (one tone, or broadband with a
//! flat or a falling spectrum) and its crest factor; runs of alike windows
//! become segments, refined by harmonic least squares for dwells. Windows
//! where the base is still, and single broadband windows between tones (a
//! step change), belong to no segment. Owns the classification; it must
//! not reduce the segments (that is `stepped`, `loops`, `harvest`).

use super::harmonic::{fit_harmonic, power_spectrum, refine_frequency};
use super::{AnalysisError, check_finite, check_rate};
use serde::Serialize;

/// Window length, s.
pub const WINDOW_S: f64 = 1.0;
/// Share of a window's power within +-3 bins of its peak for one tone.
const TONALITY: f64 = 0.7;
/// Peak over RMS above which a window is an impact.
const CREST_IMPACT: f64 = 6.0;
/// Log-log spectral slope below which broadband motion is a road
/// (ISO 8608 displacement PSD falls as n^-2; band-limited random is flat).
const ROAD_SLOPE: f64 = -1.0;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SegmentKind {
    Sine,
    Sweep,
    Random,
    Road,
    Impact,
}

impl SegmentKind {
    pub fn name(self) -> &'static str {
        match self {
            SegmentKind::Sine => "sine",
            SegmentKind::Sweep => "sweep",
            SegmentKind::Random => "random",
            SegmentKind::Road => "road",
            SegmentKind::Impact => "impact",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Segment {
    pub kind: SegmentKind,
    pub from_s: f64,
    pub to_s: f64,
    /// A dwell's frequency, or a sweep's (first, last) window frequencies.
    pub freq_hz: Option<f64>,
    pub sweep_hz: Option<(f64, f64)>,
    /// A dwell's fitted amplitude; else half the peak-to-peak, in the
    /// base signal's unit.
    pub amplitude: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Window {
    Still,
    Tone { freq_hz: f64, amplitude: f64 },
    Broad { road: bool },
    Impact,
}

/// Segments of `base` sampled at `rate_hz`, times from its first sample.
pub fn detect(base: &[f64], rate_hz: f64) -> Result<Vec<Segment>, AnalysisError> {
    check_rate(rate_hz)?;
    check_finite("base", base)?;
    let w = ((WINDOW_S * rate_hz).round() as usize).max(32);
    if base.len() < w {
        return Err(AnalysisError::TooShort {
            what: "test detection (one window)".into(),
            got: base.len(),
            needed: w,
        });
    }
    let windows: Vec<&[f64]> = base.chunks_exact(w).collect();
    let rms: Vec<f64> = windows.iter().map(|x| rms_about_mean(x)).collect();
    let loudest = rms.iter().fold(0.0f64, |a, b| a.max(*b));
    let mut labels = Vec::with_capacity(windows.len());
    for (x, r) in windows.iter().zip(&rms) {
        labels.push(if *r <= 1e-3 * loudest {
            Window::Still
        } else {
            classify(x, *r, rate_hz)?
        });
    }
    let mut segments = group(&labels, w as f64 / rate_hz);
    for s in segments.iter_mut() {
        let (a, b) = (
            (s.from_s * rate_hz).round() as usize,
            ((s.to_s * rate_hz).round() as usize).min(base.len()),
        );
        let x = &base[a..b];
        if let (SegmentKind::Sine, Some(f)) = (s.kind, s.freq_hz) {
            // The second half: past the transient of a step change.
            let steady = &x[x.len() / 2..];
            let f = refine_frequency(steady, rate_hz, f, 0.5 * rate_hz / steady.len() as f64)?;
            s.freq_hz = Some(f);
            s.amplitude = fit_harmonic(steady, rate_hz, f, 1)?.amplitude;
        } else {
            let (lo, hi) = x
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                    (l.min(*v), h.max(*v))
                });
            s.amplitude = 0.5 * (hi - lo);
        }
    }
    Ok(segments)
}

/// Whether one window holds one tone, as [`detect`] judges a window that
/// moves: a record none of whose windows does holds no dwell (the
/// streaming tracker runs `detect` only then).
pub fn window_is_tone(x: &[f64], rate_hz: f64) -> Result<bool, AnalysisError> {
    check_finite("base", x)?;
    let r = rms_about_mean(x);
    if r <= 0.0 {
        return Ok(false);
    }
    Ok(matches!(classify(x, r, rate_hz)?, Window::Tone { .. }))
}

fn rms_about_mean(x: &[f64]) -> f64 {
    let m = super::mean(x);
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
}

fn classify(x: &[f64], rms: f64, rate_hz: f64) -> Result<Window, AnalysisError> {
    let m = super::mean(x);
    let crest = x.iter().fold(0.0f64, |a, v| a.max((v - m).abs())) / rms;
    if crest > CREST_IMPACT {
        return Ok(Window::Impact);
    }
    let (p, bin_hz) = power_spectrum(x, rate_hz)?;
    let total: f64 = p[1..].iter().sum();
    let peak = (1..p.len())
        .max_by(|&a, &b| p[a].total_cmp(&p[b]))
        .unwrap_or(1);
    let near: f64 = p[peak.saturating_sub(3).max(1)..(peak + 4).min(p.len())]
        .iter()
        .sum();
    if near >= TONALITY * total {
        let f = refine_frequency(x, rate_hz, peak as f64 * bin_hz, bin_hz)?;
        let amplitude = fit_harmonic(x, rate_hz, f, 1)?.amplitude;
        return Ok(Window::Tone {
            freq_hz: f,
            amplitude,
        });
    }
    Ok(Window::Broad {
        road: spectral_slope(&p, bin_hz) < ROAD_SLOPE,
    })
}

/// Least-squares slope of log power against log frequency over the bins
/// holding at least 1e-4 of the peak power.
fn spectral_slope(p: &[f64], bin_hz: f64) -> f64 {
    let top = p[1..].iter().fold(0.0f64, |a, b| a.max(*b));
    let pts: Vec<(f64, f64)> = (1..p.len())
        .filter(|&k| p[k] >= 1e-4 * top && p[k] > 0.0)
        .map(|k| ((k as f64 * bin_hz).ln(), p[k].ln()))
        .collect();
    let n = pts.len() as f64;
    if n < 3.0 {
        return 0.0;
    }
    let mx = pts.iter().map(|q| q.0).sum::<f64>() / n;
    let my = pts.iter().map(|q| q.1).sum::<f64>() / n;
    let sxy: f64 = pts.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = pts.iter().map(|(x, _)| (x - mx).powi(2)).sum();
    if sxx > 0.0 { sxy / sxx } else { 0.0 }
}

/// Runs of alike windows: tones within 3 % in frequency and 10 % in
/// amplitude of the run's first make a dwell; consecutive one-window tones
/// that each differ make a sweep; broadband and impact windows run by kind.
fn group(labels: &[Window], w_s: f64) -> Vec<Segment> {
    let mut runs: Vec<(Window, usize, usize)> = Vec::new(); // label, first, count
    for (i, l) in labels.iter().enumerate() {
        if let Some((head, _, count)) = runs.last_mut()
            && alike(head, l)
        {
            *count += 1;
            continue;
        }
        runs.push((*l, i, 1));
    }
    let mut out: Vec<Segment> = Vec::new();
    let mut k = 0;
    while k < runs.len() {
        let (label, first, count) = runs[k];
        let mut end = first + count;
        let seg = |kind, freq_hz, sweep_hz| Segment {
            kind,
            from_s: first as f64 * w_s,
            to_s: 0.0,
            freq_hz,
            sweep_hz,
            amplitude: 0.0,
        };
        let mut s = match label {
            Window::Still => None,
            Window::Impact => Some(seg(SegmentKind::Impact, None, None)),
            Window::Broad { road } => {
                let between_tones = count == 1
                    && k > 0
                    && matches!(runs[k - 1].0, Window::Tone { .. })
                    && matches!(runs.get(k + 1).map(|r| r.0), Some(Window::Tone { .. }));
                (!between_tones).then(|| {
                    seg(
                        if road {
                            SegmentKind::Road
                        } else {
                            SegmentKind::Random
                        },
                        None,
                        None,
                    )
                })
            }
            Window::Tone { freq_hz, .. } => {
                let mut last_f = freq_hz;
                let mut j = k;
                while count == 1 && j + 1 < runs.len() && runs[j + 1].2 == 1 {
                    let Window::Tone { freq_hz: f, .. } = runs[j + 1].0 else {
                        break;
                    };
                    last_f = f;
                    j += 1;
                }
                if j > k {
                    end = runs[j].1 + 1;
                    k = j;
                    Some(seg(SegmentKind::Sweep, None, Some((freq_hz, last_f))))
                } else {
                    Some(seg(SegmentKind::Sine, Some(freq_hz), None))
                }
            }
        };
        if let Some(s) = s.as_mut() {
            s.to_s = end as f64 * w_s;
        }
        out.extend(s);
        k += 1;
    }
    out
}

fn alike(a: &Window, b: &Window) -> bool {
    match (a, b) {
        (
            Window::Tone {
                freq_hz: f0,
                amplitude: a0,
            },
            Window::Tone {
                freq_hz: f1,
                amplitude: a1,
            },
        ) => (f1 - f0).abs() <= 0.03 * f0 && (a1 - a0).abs() <= 0.1 * a0,
        (Window::Broad { road: r0 }, Window::Broad { road: r1 }) => r0 == r1,
        (Window::Still, Window::Still) | (Window::Impact, Window::Impact) => true,
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::testdata::gauss;
    use rand::SeedableRng;
    use std::f64::consts::PI;

    /// 5 Hz and 9 Hz dwells, a 2-20 Hz chirp, white noise, stillness and a
    /// hammer tap: found in order, each within one window of its true range.
    #[test]
    fn finds_dwells_sweep_random_and_impact_with_their_ranges() {
        let rate = 500.0;
        let mut x = Vec::new();
        let t = |i: usize| i as f64 / rate;
        x.extend((0..2000).map(|i| 0.001 * (2.0 * PI * 5.0 * t(i)).sin()));
        x.extend((0..2000).map(|i| 0.002 * (2.0 * PI * 9.0 * t(i)).sin()));
        let sweep_s = 6.0;
        x.extend((0..3000).map(|i| {
            let tt = t(i);
            0.001 * (2.0 * PI * (2.0 * tt + 0.5 * (18.0 / sweep_s) * tt * tt)).sin()
        }));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        x.extend((0..2000).map(|_| 0.001 * gauss(&mut rng)));
        x.extend(std::iter::repeat_n(0.0, 500));
        x.extend((0..1000).map(|i| {
            let tt = t(i);
            1e-7 * gauss(&mut rng)
                + if tt > 0.2 {
                    0.003 * (-(tt - 0.2) * 40.0).exp() * (2.0 * PI * 30.0 * tt).sin()
                } else {
                    0.0
                }
        }));
        let segs = detect(&x, rate).unwrap();
        let kinds: Vec<_> = segs.iter().map(|s| s.kind).collect();
        use SegmentKind::*;
        assert_eq!(kinds, vec![Sine, Sine, Sweep, Random, Impact], "{segs:#?}");
        let truth = [
            (0.0, 4.0),
            (4.0, 8.0),
            (8.0, 14.0),
            (14.0, 18.0),
            (19.0, 21.0),
        ];
        for (s, (a, b)) in segs.iter().zip(truth) {
            assert!(
                (s.from_s - a).abs() <= 1.0 && (s.to_s - b).abs() <= 1.0,
                "{s:?} vs {a}..{b}"
            );
        }
        assert!(
            (segs[0].freq_hz.unwrap() - 5.0).abs() < 0.01
                && (segs[0].amplitude - 0.001).abs() < 1e-5,
            "{:?}",
            segs[0]
        );
        assert!(
            (segs[1].freq_hz.unwrap() - 9.0).abs() < 0.01
                && (segs[1].amplitude - 0.002).abs() < 2e-5,
            "{:?}",
            segs[1]
        );
        let (f0, f1) = segs[2].sweep_hz.unwrap();
        assert!(f0 < 5.0 && f1 > 15.0, "{:?}", segs[2]);
    }

    #[test]
    fn an_amplitude_step_at_one_frequency_is_two_dwells() {
        let rate = 1000.0;
        let x: Vec<f64> = (0..8000)
            .map(|i| {
                (if i < 4000 { 0.001 } else { 0.002 }) * (2.0 * PI * 7.0 * i as f64 / rate).sin()
            })
            .collect();
        let segs = detect(&x, rate).unwrap();
        assert_eq!(segs.len(), 2, "{segs:#?}");
        assert!((segs[1].amplitude - 0.002).abs() < 2e-5, "{segs:#?}");
    }
}
