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
//! loss factor. Pure numbers; it must not know about rigs.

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
    let window: Vec<f64> = (0..seg)
        .map(|k| 0.5 - 0.5 * (2.0 * PI * k as f64 / seg as f64).cos())
        .collect();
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
        let loss_factor = half_power_loss_factor(&frf.freq_hz, &mag, k, freq_hz);
        found.push(ModalPeak {
            freq_hz,
            loss_factor,
            damping_ratio: loss_factor / 2.0,
            magnitude: b,
        });
    }
    found
}

/// `(f_hi - f_lo) / f_n` where |H| falls to `|H_peak| / sqrt 2` either side
/// of bin `k` (linear interpolation between bins); NaN if it never does.
fn half_power_loss_factor(freq: &[f64], mag: &[f64], k: usize, f_n: f64) -> f64 {
    let level = mag[k] / 2f64.sqrt();
    let crossing = |range: &mut dyn Iterator<Item = usize>, dir: isize| -> Option<f64> {
        for j in range {
            let i = (j as isize + dir) as usize;
            if mag[i] < level {
                let t = (mag[j] - level) / (mag[j] - mag[i]);
                return Some(freq[j] + t * (freq[i] - freq[j]));
            }
        }
        None
    };
    let lo = crossing(&mut (1..=k).rev(), -1);
    let hi = crossing(&mut (k..mag.len() - 1), 1);
    match (lo, hi) {
        (Some(lo), Some(hi)) => (hi - lo) / f_n,
        _ => f64::NAN,
    }
}

/// Modal parameters from an impact (or any) FRF, e.g. force in and
/// acceleration out: each peak's natural frequency and half-power loss
/// factor between `from_hz` and `to_hz` (bins with coherence >= 0.5).
pub fn modal_from_frf(frf: &FrfEstimate, from_hz: f64, to_hz: f64) -> Vec<ModalPeak> {
    peaks(frf, from_hz, to_hz, 0.5)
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
}
