//! Non-parametric estimates: Welch H1 frequency responses with coherence,
//! resonance peaks and half-power loss factors.
//!
//! `H1 = S_xy / S_xx` averaged over Hann-windowed segments with 50 %
//! overlap (each segment's mean removed); coherence `|S_xy|^2 / (S_xx S_yy)`.
//! A peak's loss factor is the half-power bandwidth over the peak
//! frequency, `eta = (f_hi - f_lo) / f_n` (thesis section 3.3, used with
//! eq 3.9 `eta = c / sqrt(m k)`); the damping ratio is `eta / 2`. This is
//! also the impact-hammer analysis of thesis Fig 3.6-3.7: force in,
//! acceleration out, [`modal_from_frf`] gives each mode's frequency and
//! loss factor. For a sequence of hammer hits, [`find_hits`] and
//! [`impact_h1`] average one rectangular, zero-padded record per hit
//! instead of Hann segments (which would widen the peaks of a transient),
//! and [`resolved_modes`] keeps the peaks that are modes rather than noise
//! ripple. Pure numbers; it must not know about rigs.

use nalgebra::Complex;
use realfft::RealFftPlanner;
use std::f64::consts::PI;

pub type C64 = Complex<f64>;

/// An H1 estimate from one input to one output.
#[derive(Clone, Debug, PartialEq)]
pub struct FrfEstimate {
    pub freq_hz: Vec<f64>,
    pub h: Vec<C64>,
    /// Ordinary coherence, 0..=1.
    pub coherence: Vec<f64>,
    /// Number of averaged segments.
    pub averages: usize,
}

impl FrfEstimate {
    pub fn resolution_hz(&self) -> f64 {
        self.freq_hz.get(1).copied().unwrap_or(0.0)
    }
}

/// A resonance read off an FRF magnitude.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ModalPeak {
    pub freq_hz: f64,
    /// Half-power bandwidth / peak frequency (NaN when a side of the peak
    /// never falls to half power inside the coherent band).
    pub loss_factor: f64,
    pub damping_ratio: f64,
    /// |H| at the peak.
    pub magnitude: f64,
    /// Coherence at the peak bin.
    pub coherence: f64,
    /// How far the phase of H turns between the half-power points,
    /// degrees: 90 for an isolated mode (its Nyquist circle), little for
    /// noise ripple on a flat FRF (NaN without half-power points).
    pub phase_turn_deg: f64,
}

impl ModalPeak {
    /// The time constant of the mode's decay, `1 / (zeta w_n) = 1 / (pi f
    /// eta)`: a record shorter than a few of these cuts the response off
    /// (leakage widens the peak).
    pub fn decay_time_s(&self) -> f64 {
        1.0 / (PI * self.freq_hz * self.loss_factor)
    }
}

/// Welch segment length for `n` samples: the largest power of two giving
/// at least about 7 half-overlapping averages, between 256 and 32768.
pub fn segment_len(n: usize) -> usize {
    let target = (n / 4).max(256);
    let mut len = 256;
    while len * 2 <= target && len < 32768 {
        len *= 2;
    }
    len.min(n.max(1))
}

/// H1 and coherence from `input` to each of `outputs` (all the same
/// length), `segment` samples a segment.
pub fn welch_h1_many(
    input: &[f64],
    outputs: &[&[f64]],
    rate_hz: f64,
    segment: usize,
) -> Vec<FrfEstimate> {
    let n = input.len();
    let seg = segment.min(n).max(2);
    let bins = seg / 2 + 1;
    let window = hann(seg);
    let fft = RealFftPlanner::<f64>::new().plan_fft_forward(seg);
    let mut buf = fft.make_input_vec();
    let mut x_spec = fft.make_output_vec();
    let mut y_spec = fft.make_output_vec();
    let mut transform = |data: &[f64], out: &mut Vec<C64>| {
        let mean = data.iter().sum::<f64>() / data.len() as f64;
        for ((b, &d), &w) in buf.iter_mut().zip(data).zip(&window) {
            *b = (d - mean) * w;
        }
        fft.process(&mut buf, out).expect("FFT lengths match");
    };
    let mut sxx = vec![0.0; bins];
    let mut syy = vec![vec![0.0; bins]; outputs.len()];
    let mut sxy = vec![vec![C64::new(0.0, 0.0); bins]; outputs.len()];
    let step = (seg / 2).max(1);
    let mut averages = 0;
    let mut start = 0;
    while start + seg <= n {
        transform(&input[start..start + seg], &mut x_spec);
        for (k, x) in x_spec.iter().enumerate() {
            sxx[k] += x.norm_sqr();
        }
        for (o, out) in outputs.iter().enumerate() {
            transform(&out[start..start + seg], &mut y_spec);
            for k in 0..bins {
                syy[o][k] += y_spec[k].norm_sqr();
                sxy[o][k] += x_spec[k].conj() * y_spec[k];
            }
        }
        averages += 1;
        start += step;
    }
    let freq_hz: Vec<f64> = (0..bins).map(|k| k as f64 * rate_hz / seg as f64).collect();
    (0..outputs.len())
        .map(|o| {
            let h = (0..bins).map(|k| sxy[o][k] / sxx[k].max(1e-300)).collect();
            let coherence = (0..bins)
                .map(|k| {
                    let d = sxx[k] * syy[o][k];
                    if d > 0.0 {
                        sxy[o][k].norm_sqr() / d
                    } else {
                        0.0
                    }
                })
                .collect();
            FrfEstimate {
                freq_hz: freq_hz.clone(),
                h,
                coherence,
                averages,
            }
        })
        .collect()
}

/// H1 and coherence from `input` to `output` (see [`welch_h1_many`]).
pub fn welch_h1(input: &[f64], output: &[f64], rate_hz: f64, segment: usize) -> FrfEstimate {
    welch_h1_many(input, &[output], rate_hz, segment).remove(0)
}

/// Peaks of |H| between `from_hz` and `to_hz` where the coherence is at
/// least `min_coherence`: bins that are the largest within +-0.5 Hz (at
/// least 3 bins) and at least 5 % of the largest magnitude, with their
/// frequency refined by a parabola through the three bins around them.
pub fn peaks(frf: &FrfEstimate, from_hz: f64, to_hz: f64, min_coherence: f64) -> Vec<ModalPeak> {
    find_peaks(frf, from_hz, to_hz, min_coherence, false)
}

/// [`peaks`]; `isolated`: a side of a peak that rises above it before
/// falling to half power has no half-power point (the loss factor is NaN).
fn find_peaks(
    frf: &FrfEstimate,
    from_hz: f64,
    to_hz: f64,
    min_coherence: f64,
    isolated: bool,
) -> Vec<ModalPeak> {
    let df = frf.resolution_hz();
    if df <= 0.0 {
        return Vec::new();
    }
    let mag: Vec<f64> = frf.h.iter().map(|h| h.norm()).collect();
    let usable = |k: usize| {
        frf.freq_hz[k] >= from_hz && frf.freq_hz[k] <= to_hz && frf.coherence[k] >= min_coherence
    };
    let top = (0..mag.len())
        .filter(|&k| usable(k))
        .map(|k| mag[k])
        .fold(0.0, f64::max);
    let w = ((0.5 / df).round() as usize).max(3);
    let mut found = Vec::new();
    for k in w..mag.len().saturating_sub(w) {
        if !usable(k) || mag[k] < 0.05 * top {
            continue;
        }
        if (k - w..=k + w).any(|j| mag[j] > mag[k] || (j < k && mag[j] == mag[k])) {
            continue;
        }
        let (a, b, c) = (mag[k - 1], mag[k], mag[k + 1]);
        let denom = a - 2.0 * b + c;
        let shift = if denom < 0.0 {
            0.5 * (a - c) / denom
        } else {
            0.0
        };
        let freq_hz = frf.freq_hz[k] + shift.clamp(-0.5, 0.5) * df;
        let (loss_factor, phase_turn_deg) =
            match half_power(&frf.freq_hz, &frf.h, &mag, k, isolated) {
                (Some((f_lo, h_lo)), Some((f_hi, h_hi))) => (
                    (f_hi - f_lo) / freq_hz,
                    (h_hi / h_lo).arg().abs().to_degrees(),
                ),
                _ => (f64::NAN, f64::NAN),
            };
        found.push(ModalPeak {
            freq_hz,
            loss_factor,
            damping_ratio: loss_factor / 2.0,
            magnitude: b,
            coherence: frf.coherence[k],
            phase_turn_deg,
        });
    }
    found
}

/// The half-power points of the peak at bin `k`: where |H| falls to
/// `|H_peak| / sqrt 2` either side (linear interpolation between bins), as
/// (frequency, H) below and above; None where it never does (or,
/// `isolated`, first rises above the peak).
type HalfPower = (Option<(f64, C64)>, Option<(f64, C64)>);

fn half_power(freq: &[f64], h: &[C64], mag: &[f64], k: usize, isolated: bool) -> HalfPower {
    let level = mag[k] / 2f64.sqrt();
    let crossing = |range: &mut dyn Iterator<Item = usize>, dir: isize| {
        for j in range {
            let i = (j as isize + dir) as usize;
            if isolated && mag[i] > mag[k] {
                return None;
            }
            if mag[i] < level {
                let t = (mag[j] - level) / (mag[j] - mag[i]);
                return Some((freq[j] + t * (freq[i] - freq[j]), h[j] + (h[i] - h[j]) * t));
            }
        }
        None
    };
    (
        crossing(&mut (1..=k).rev(), -1),
        crossing(&mut (k..mag.len() - 1), 1),
    )
}

/// Modal parameters from an impact (or any) FRF, e.g. force in and
/// acceleration out: each peak's natural frequency and half-power loss
/// factor between `from_hz` and `to_hz` (bins with coherence >= 0.5). A
/// side of a peak that rises above it again before falling to half power
/// (a bump on a slope, or on the next mode's flank) gives no half-power
/// point: its loss factor is NaN.
pub fn modal_from_frf(frf: &FrfEstimate, from_hz: f64, to_hz: f64) -> Vec<ModalPeak> {
    find_peaks(frf, from_hz, to_hz, 0.5, true)
}

/// Resolved modes have a half-power bandwidth of at least this many times
/// the data's resolution (see [`resolved_modes`]).
pub const MIN_BANDWIDTH_BINS: f64 = 2.0;

/// Resolved modes turn the phase of H by at least this much between their
/// half-power points, degrees (an isolated mode: 90).
pub const MIN_PHASE_TURN_DEG: f64 = 60.0;

/// Resolved modes have a normalised random error of |H| at the peak,
/// `sqrt((1 - coherence) / (2 averages coherence))`, of at most this: the
/// 29 % fall to half power is then at least three of them.
pub const MAX_RANDOM_ERROR: f64 = 0.1;

/// The peaks of [`modal_from_frf`] the data resolve as modes, and the
/// rest. A resolved mode has both half-power points, a bandwidth of at
/// least [`MIN_BANDWIDTH_BINS`] times `resolution_hz`, the resolution the
/// data carry (1 / record length for an impact test, not the zero-padded
/// FFT grid), turns the phase by at least [`MIN_PHASE_TURN_DEG`] between
/// them, and has a random error under [`MAX_RANDOM_ERROR`] (with one
/// average the coherence is 1 and this says nothing). The rest are noise
/// ripple, whose features are about one
/// resolution wide and barely turn the phase (the response to a short
/// pulse competes with a whole record of noise away from resonances), or
/// modes too lightly damped for the records, whose half-power width would
/// be the window's, not the damping's.
pub fn resolved_modes(
    frf: &FrfEstimate,
    from_hz: f64,
    to_hz: f64,
    resolution_hz: f64,
) -> (Vec<ModalPeak>, Vec<ModalPeak>) {
    let averages = frf.averages.max(1) as f64;
    modal_from_frf(frf, from_hz, to_hz)
        .into_iter()
        .partition(|p| {
            let random_error = ((1.0 - p.coherence) / (2.0 * averages * p.coherence)).sqrt();
            p.loss_factor * p.freq_hz >= MIN_BANDWIDTH_BINS * resolution_hz
                && p.phase_turn_deg >= MIN_PHASE_TURN_DEG
                && random_error <= MAX_RANDOM_ERROR
        })
}

/// One hammer hit: samples `start..end` of the force record are above the
/// trigger level.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Hit {
    pub start: usize,
    pub end: usize,
}

impl Hit {
    pub fn len(&self) -> usize {
        self.end - self.start
    }

    pub fn is_empty(&self) -> bool {
        self.end == self.start
    }
}

/// The trigger level of [`find_hits`], a fraction of the largest |force|.
pub const TRIGGER: f64 = 0.1;

/// Zero padding of each hit's record in [`impact_h1`]: the FFT length is the
/// next power of two of at least this many records.
pub const PAD: usize = 4;

/// The median of `v` (0 when empty).
pub fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = v.to_vec();
    let mid = s.len() / 2;
    *s.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// The hits of an impact-hammer force record and its baseline (the median,
/// a transducer offset): runs of samples where |f - baseline| exceeds
/// `trigger` times its largest value. A run starting less than four run
/// lengths after the previous one ends is the same hit (a double hit).
pub fn find_hits(force: &[f64], trigger: f64) -> (Vec<Hit>, f64) {
    let baseline = median(force);
    let top = force
        .iter()
        .map(|f| (f - baseline).abs())
        .fold(0.0, f64::max);
    let mut hits: Vec<Hit> = Vec::new();
    if top <= 0.0 {
        return (hits, baseline);
    }
    let level = trigger * top;
    let mut k = 0;
    while k < force.len() {
        if (force[k] - baseline).abs() <= level {
            k += 1;
            continue;
        }
        let start = k;
        while k < force.len() && (force[k] - baseline).abs() > level {
            k += 1;
        }
        match hits.last_mut() {
            Some(last) if start - last.end < 4 * last.len() => last.end = k,
            _ => hits.push(Hit { start, end: k }),
        }
    }
    (hits, baseline)
}

/// Whether `hits` in `n` samples look like hammer impacts rather than a
/// continuous excitation: short pulses, together at most 2 % of the record.
pub fn impulsive(hits: &[Hit], n: usize) -> bool {
    !hits.is_empty() && hits.iter().map(Hit::len).sum::<usize>() * 50 <= n
}

/// H1 from an impact test, averaged over hits (see [`impact_h1`]).
#[derive(Clone, Debug, PartialEq)]
pub struct ImpactFrf {
    /// One per output; `averages` is the number of hits used.
    pub frfs: Vec<FrfEstimate>,
    /// The hits used.
    pub hits: Vec<Hit>,
    /// A last hit left out: the data end before its response has had
    /// nine tenths of the time the others have (which would shorten every
    /// record).
    pub dropped_last: bool,
    /// Samples in each hit's record before zero padding (1 / (record /
    /// rate) is the resolution the data carries; the FFT grid is [`PAD`]
    /// or more times finer).
    pub record: usize,
    /// The hammer's band: the force auto-spectrum stays within 10 dB of its
    /// largest value below this frequency. Above it the input is too weak
    /// for the FRF (H1 divides by it) and peaks there are noise.
    pub band_hz: f64,
}

/// How far the force auto-spectrum may fall below its largest value inside
/// [`ImpactFrf::band_hz`]: 10 dB.
pub const BAND_DROP: f64 = 0.1;

/// Why [`impact_h1`] has nothing to average.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ImpactError {
    #[error("no hits")]
    NoHits,
    #[error("the hits are {record} samples apart: too close for a frequency response")]
    TooShort { record: usize },
}

/// H1 and coherence from hammer hits: one record per hit, from just before
/// it (one pulse length, at least 2 samples) to the next hit's record, all
/// cut to the shortest (a last hit cut short by the end of the data is
/// left out). A rectangular force window keeps the pulse and as
/// long again after it, zero elsewhere (the noise between hits is not
/// input); the response is rectangular too, so it should have decayed by
/// the next hit (see [`ModalPeak::decay_time_s`]); no exponential window,
/// so no damping is added. Each record is zero padded to [`PAD`] times its length
/// or more, which interpolates the spectrum of the decayed transient and
/// resolves the half-power points, then `S_xy` and `S_xx` are summed over
/// hits; [`ImpactFrf::band_hz`] is where the hammer's force spectrum has
/// fallen by 10 dB. Offsets come off first: `force_baseline` from the force, each
/// output's median from it. With one hit the coherence is 1 by
/// construction.
pub fn impact_h1(
    force: &[f64],
    outputs: &[&[f64]],
    rate_hz: f64,
    hits: &[Hit],
    force_baseline: f64,
) -> Result<ImpactFrf, ImpactError> {
    let n = force.len();
    if hits.is_empty() {
        return Err(ImpactError::NoHits);
    }
    let pre = hits.iter().map(Hit::len).max().unwrap_or(0).max(2);
    let starts: Vec<usize> = hits.iter().map(|h| h.start.saturating_sub(pre)).collect();
    let avail: Vec<usize> = (0..hits.len())
        .map(|i| starts.get(i + 1).copied().unwrap_or(n) - starts[i])
        .collect();
    let mut used = hits.len();
    let mut dropped_last = false;
    if used >= 2 {
        let others = avail[..used - 1].iter().copied().min().unwrap_or(0);
        if (avail[used - 1] as f64) < 0.9 * others as f64 {
            used -= 1;
            dropped_last = true;
        }
    }
    let record = avail[..used].iter().copied().min().unwrap_or(0);
    if record < 4 * pre.max(4) {
        return Err(ImpactError::TooShort { record });
    }
    let nfft = (record * PAD).next_power_of_two();
    let bins = nfft / 2 + 1;
    let fft = RealFftPlanner::<f64>::new().plan_fft_forward(nfft);
    let mut buf = fft.make_input_vec();
    let mut x_spec = fft.make_output_vec();
    let mut y_spec = fft.make_output_vec();
    let out_base: Vec<f64> = outputs.iter().map(|o| median(o)).collect();
    let mut sxx = vec![0.0; bins];
    let mut syy = vec![vec![0.0; bins]; outputs.len()];
    let mut sxy = vec![vec![C64::new(0.0, 0.0); bins]; outputs.len()];
    for (hit, &s) in hits[..used].iter().zip(&starts) {
        let keep = hit.end + hit.len().max(2) - s;
        buf.iter_mut().for_each(|b| *b = 0.0);
        for (k, b) in buf.iter_mut().enumerate().take(record.min(keep)) {
            *b = force[s + k] - force_baseline;
        }
        fft.process(&mut buf, &mut x_spec)
            .expect("FFT lengths match");
        for (k, x) in x_spec.iter().enumerate() {
            sxx[k] += x.norm_sqr();
        }
        for (o, out) in outputs.iter().enumerate() {
            buf.iter_mut().for_each(|b| *b = 0.0);
            for (b, y) in buf.iter_mut().zip(&out[s..s + record]) {
                *b = y - out_base[o];
            }
            fft.process(&mut buf, &mut y_spec)
                .expect("FFT lengths match");
            for k in 0..bins {
                syy[o][k] += y_spec[k].norm_sqr();
                sxy[o][k] += x_spec[k].conj() * y_spec[k];
            }
        }
    }
    let freq_hz: Vec<f64> = (0..bins)
        .map(|k| k as f64 * rate_hz / nfft as f64)
        .collect();
    let top = sxx.iter().copied().fold(0.0, f64::max);
    let band_hz = (1..bins)
        .find(|&k| sxx[k] < BAND_DROP * top)
        .map_or(rate_hz / 2.0, |k| freq_hz[k]);
    let frfs = (0..outputs.len())
        .map(|o| FrfEstimate {
            freq_hz: freq_hz.clone(),
            h: (0..bins).map(|k| sxy[o][k] / sxx[k].max(1e-300)).collect(),
            coherence: (0..bins)
                .map(|k| {
                    let d = sxx[k] * syy[o][k];
                    if d > 0.0 {
                        (sxy[o][k].norm_sqr() / d).min(1.0)
                    } else {
                        0.0
                    }
                })
                .collect(),
            averages: used,
        })
        .collect();
    Ok(ImpactFrf {
        frfs,
        hits: hits[..used].to_vec(),
        dropped_last,
        record,
        band_hz,
    })
}

/// Hann window `w_k = 0.5 - 0.5 cos(2 pi k / n)`, periodic form (the one
/// whose shifted copies sum to a constant): the window of every spectral
/// estimate here, the live view's included.
pub fn hann(n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| 0.5 - 0.5 * (2.0 * PI * k as f64 / n as f64).cos())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// Sum of two modes' accelerances, sampled on a 0.01 Hz grid.
    fn two_mode_frf(modes: &[(f64, f64)]) -> FrfEstimate {
        let freq_hz: Vec<f64> = (0..5000).map(|k| k as f64 * 0.01).collect();
        let h = freq_hz
            .iter()
            .map(|&f| {
                let w = 2.0 * PI * f;
                modes
                    .iter()
                    .map(|&(fn_, zeta)| {
                        let wn = 2.0 * PI * fn_;
                        C64::new(-w * w, 0.0) / C64::new(wn * wn - w * w, 2.0 * zeta * wn * w)
                    })
                    .sum()
            })
            .collect();
        FrfEstimate {
            coherence: vec![1.0; freq_hz.len()],
            freq_hz,
            h,
            averages: 1,
        }
    }

    #[test]
    fn modal_from_frf_reads_frequency_and_loss_factor() {
        let frf = two_mode_frf(&[(6.0, 0.02), (20.0, 0.03)]);
        let found = modal_from_frf(&frf, 1.0, 45.0);
        assert_eq!(found.len(), 2, "{found:?}");
        for (peak, (f, zeta)) in found.iter().zip([(6.0, 0.02), (20.0, 0.03)]) {
            // Accelerance peaks sit just above f_n: sqrt(1 / (1 - 2 zeta^2)).
            assert!((peak.freq_hz / f - 1.0).abs() < 0.005, "{peak:?}");
            assert!(
                (peak.loss_factor / (2.0 * zeta) - 1.0).abs() < 0.05,
                "{peak:?}"
            );
            assert!((peak.phase_turn_deg - 90.0).abs() < 5.0, "{peak:?}");
        }
    }

    #[test]
    fn h1_of_a_known_filter_with_coherence() {
        // y[k] = x[k] + 0.5 x[k-1]: H = 1 + 0.5 e^{-jw/rate}; white input.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let x: Vec<f64> = (0..40000).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut y: Vec<f64> = (0..x.len())
            .map(|k| x[k] + if k > 0 { 0.5 * x[k - 1] } else { 0.0 })
            .collect();
        let clean = welch_h1(&x, &y, 100.0, 1024);
        for (f, h) in clean.freq_hz.iter().zip(&clean.h).skip(1) {
            let want = C64::new(1.0, 0.0) + C64::from_polar(0.5, -2.0 * PI * f / 100.0);
            assert!((h - want).norm() < 0.02, "{f} {h} {want}");
        }
        assert!(clean.coherence[1..].iter().all(|&c| c > 0.99));
        // Output noise as large as the signal lowers the coherence to ~0.5.
        for v in y.iter_mut() {
            *v += rng.random_range(-1.0..1.0) * 1.1;
        }
        let noisy = welch_h1(&x, &y, 100.0, 1024);
        let mean = noisy.coherence[1..].iter().sum::<f64>() / (noisy.coherence.len() - 1) as f64;
        assert!(mean > 0.35 && mean < 0.7, "{mean}");
        assert_eq!(noisy.averages, 40000 / 512 - 1);
    }

    /// A half-sine pulse of `len` samples and height `a` at `at`.
    fn pulse(x: &mut [f64], at: usize, len: usize, a: f64) {
        for k in 0..len {
            x[at + k] += a * (PI * (k as f64 + 0.5) / len as f64).sin();
        }
    }

    #[test]
    fn hits_are_found_over_an_offset_and_double_hits_merge() {
        let mut f = vec![5.0; 3000];
        pulse(&mut f, 100, 10, 80.0);
        pulse(&mut f, 1100, 10, 120.0);
        // A rebound 5 samples after the pulse: the same hit.
        pulse(&mut f, 1115, 6, 30.0);
        pulse(&mut f, 2100, 10, -100.0);
        let (hits, baseline) = find_hits(&f, TRIGGER);
        assert_eq!(baseline, 5.0);
        assert_eq!(hits.len(), 3, "{hits:?}");
        assert!(hits[0].start >= 100 && hits[0].end <= 110, "{hits:?}");
        assert!(hits[1].end > 1115, "{hits:?}");
        assert!(hits[2].start >= 2100, "{hits:?}");
        assert!(impulsive(&hits, f.len()));
        // A continuous signal is not a sequence of impacts.
        let sine: Vec<f64> = (0..3000).map(|k| (k as f64 * 0.1).sin()).collect();
        assert!(!impulsive(&find_hits(&sine, TRIGGER).0, sine.len()));
    }

    #[test]
    fn impact_h1_of_a_delay_is_exact_and_fully_coherent() {
        // y[k] = 2 x[k-3] + 0.5 (an offset): H = 2 e^{-j w 3 / rate}.
        let mut x = vec![0.0; 4200];
        for (i, a) in [100.0, 60.0, 140.0, 90.0].iter().enumerate() {
            pulse(&mut x, 200 + 1000 * i, 8, *a);
        }
        let y: Vec<f64> = (0..x.len())
            .map(|k| 0.5 + if k >= 3 { 2.0 * x[k - 3] } else { 0.0 })
            .collect();
        let (hits, base) = find_hits(&x, TRIGGER);
        let r = impact_h1(&x, &[&y], 100.0, &hits, base).unwrap();
        assert_eq!(r.hits.len(), 4);
        assert!(!r.dropped_last);
        // The weakest hit crosses the trigger a sample later: 999.
        assert_eq!(r.record, 999);
        assert_eq!(r.frfs[0].averages, 4);
        assert_eq!(r.frfs[0].freq_hz.len(), 4096 / 2 + 1);
        // An 8-sample half-sine's spectrum falls by 10 dB at 0.126 of the
        // rate.
        assert!((r.band_hz - 12.6).abs() < 0.1, "{}", r.band_hz);
        let frf = &r.frfs[0];
        // Up to the pulse spectrum's first zero, 1.5 / 8 of the rate.
        for k in 1..700 {
            let f = frf.freq_hz[k];
            let want = C64::from_polar(2.0, -2.0 * PI * f * 3.0 / 100.0);
            assert!((frf.h[k] - want).norm() < 1e-9, "{f} {} {want}", frf.h[k]);
            assert!(frf.coherence[k] > 1.0 - 1e-9, "{f}");
        }
        // The last hit is dropped when the data end right after it.
        let r = impact_h1(&x[..3400], &[&y[..3400]], 100.0, &hits, base).unwrap();
        assert!(r.dropped_last);
        assert_eq!(r.hits.len(), 3);
        assert_eq!(
            impact_h1(&x, &[&y], 100.0, &[], base),
            Err(ImpactError::NoHits)
        );
    }

    #[test]
    fn impact_modes_of_a_resonator_from_noisy_hits() {
        // A discrete resonator with poles r e^{+-j theta}: continuous
        // equivalent s = (ln r + j theta) rate, f_n = |s| / 2 pi, zeta =
        // -ln r / |ln r + j theta|. Hits 10 time constants apart.
        let (rate, f_n, zeta) = (200.0, 10.0, 0.02);
        let wn_t = 2.0 * PI * f_n / rate;
        let (r, theta) = ((-zeta * wn_t).exp(), wn_t * (1.0 - zeta * zeta).sqrt());
        let spacing = (10.0 / (zeta * wn_t)) as usize;
        let mut x = vec![0.0; 5 * spacing];
        for i in 0..5 {
            pulse(&mut x, 50 + i * spacing, 3, 100.0 + 10.0 * i as f64);
        }
        let mut y = vec![0.0; x.len()];
        for k in 0..x.len() {
            let y1 = if k >= 1 { y[k - 1] } else { 0.0 };
            let y2 = if k >= 2 { y[k - 2] } else { 0.0 };
            y[k] = x[k] + 2.0 * r * theta.cos() * y1 - r * r * y2;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (xp, yp) = (100.0, y.iter().fold(0.0, |m: f64, v| m.max(v.abs())));
        let noisy = |v: &[f64], peak: f64, rng: &mut rand_chacha::ChaCha8Rng| -> Vec<f64> {
            v.iter()
                .map(|s| s + 0.01 * peak * rng.random_range(-1.0..1.0))
                .collect()
        };
        let (xn, yn) = (noisy(&x, xp, &mut rng), noisy(&y, yp, &mut rng));
        let (hits, base) = find_hits(&xn, TRIGGER);
        assert_eq!(hits.len(), 5);
        let r = impact_h1(&xn, &[&yn], rate, &hits, base).unwrap();
        // A 3-sample pulse: the force has fallen 10 dB at 62 Hz, and the
        // noise peaks above it (85-90 Hz, near the pulse spectrum's zero)
        // must not be read as modes.
        assert!((r.band_hz - 62.0).abs() < 1.0, "{}", r.band_hz);
        let found = modal_from_frf(&r.frfs[0], 1.0, r.band_hz);
        assert_eq!(found.len(), 1, "{found:?}");
        // Noise ripple is about one resolution (1 / record) wide: above the
        // band its peaks are there but not resolved modes.
        let resolution = rate / r.record as f64;
        let (modes, ripple) = resolved_modes(&r.frfs[0], 1.0, 99.0, resolution);
        assert_eq!(modes, found);
        assert!(!ripple.is_empty());
        let p = found[0];
        assert!((p.freq_hz / f_n - 1.0).abs() < 0.005, "{p:?}");
        assert!((p.loss_factor / (2.0 * zeta) - 1.0).abs() < 0.03, "{p:?}");
        assert!(p.coherence > 0.95, "{p:?}");
        assert!((p.phase_turn_deg - 90.0).abs() < 5.0, "{p:?}");
        let tau = 1.0 / (zeta * 2.0 * PI * f_n);
        assert!((p.decay_time_s() / tau - 1.0).abs() < 0.03, "{p:?}");
    }
}
