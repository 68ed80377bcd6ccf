//! Harmonic least squares at a known frequency: the offset, the amplitude
//! and phase of the fundamental and of its harmonics, their standard
//! deviations from the residual, and the THD. Also finds the frequency of
//! a dwell from the data (the Hann-windowed spectrum's peak, refined by
//! maximising the fitted amplitude). Owns the fit; it must not decide what
//! a segment is or how channels relate (that is `stepped`).

use super::{AnalysisError, check_finite, check_rate, finite};
use nalgebra::{Complex, DMatrix, DVector};
use realfft::RealFftPlanner;
use std::f64::consts::PI;

/// `x(t) ~ offset + sum_k A_k cos(k w t + phi_k)`, t from the first sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Harmonic {
    pub freq_hz: f64,
    pub offset: f64,
    /// Amplitude of the fundamental.
    pub amplitude: f64,
    pub phase_rad: f64,
    /// One-sigma uncertainty of the amplitude and of the phase.
    pub amplitude_std: f64,
    pub phase_std_rad: f64,
    /// Amplitudes of harmonics 2, 3, ...
    pub harmonics: Vec<f64>,
    /// sqrt(sum of harmonic amplitudes^2) / fundamental amplitude.
    pub thd: f64,
    /// RMS of what the fit leaves.
    pub residual_rms: f64,
}

impl Harmonic {
    /// The fundamental as a complex phasor `A e^{j phi}`.
    pub fn phasor(&self) -> Complex<f64> {
        Complex::from_polar(self.amplitude, self.phase_rad)
    }
}

/// Fit the offset, the fundamental at `freq_hz` and `harmonics - 1` more
/// harmonics (`harmonics >= 1`) to `x` sampled at `rate_hz`.
pub fn fit_harmonic(
    x: &[f64],
    rate_hz: f64,
    freq_hz: f64,
    harmonics: usize,
) -> Result<Harmonic, AnalysisError> {
    check_rate(rate_hz)?;
    check_finite("harmonic fit", x)?;
    let h = harmonics.max(1);
    let p = 1 + 2 * h;
    if x.len() < 2 * p {
        return Err(AnalysisError::TooShort {
            what: format!("harmonic fit at {freq_hz} Hz"),
            got: x.len(),
            needed: 2 * p,
        });
    }
    let w = 2.0 * PI * freq_hz / rate_hz;
    let (ata, atb) = normal_equations(x, w, h);
    let inv = ata
        .clone()
        .try_inverse()
        .ok_or_else(|| AnalysisError::Degenerate {
            what: format!("harmonic fit at {freq_hz} Hz"),
            why: "the regressors are singular (frequency 0 or at Nyquist?)".into(),
        })?;
    let coef = &inv * &atb;
    let sum_sq: f64 = x.iter().map(|v| v * v).sum();
    let rss = (sum_sq - coef.dot(&atb)).max(0.0);
    let sigma2 = rss / (x.len() - p) as f64;
    let (a, b) = (coef[1], coef[2]);
    let amplitude = a.hypot(b);
    let (va, vb, cab) = (
        sigma2 * inv[(1, 1)],
        sigma2 * inv[(2, 2)],
        sigma2 * inv[(1, 2)],
    );
    let a2 = amplitude * amplitude;
    let amplitude_std = ((a * a * va + b * b * vb + 2.0 * a * b * cab) / a2)
        .max(0.0)
        .sqrt();
    let phase_std_rad = ((b * b * va + a * a * vb - 2.0 * a * b * cab) / (a2 * a2))
        .max(0.0)
        .sqrt();
    let harmonics: Vec<f64> = (1..h)
        .map(|k| coef[1 + 2 * k].hypot(coef[2 + 2 * k]))
        .collect();
    let thd = harmonics.iter().map(|v| v * v).sum::<f64>().sqrt() / amplitude;
    Ok(Harmonic {
        freq_hz,
        offset: coef[0],
        amplitude: finite("fundamental amplitude", amplitude)?,
        phase_rad: (-b).atan2(a),
        amplitude_std,
        phase_std_rad,
        harmonics,
        thd: if amplitude > 0.0 { thd } else { 0.0 },
        residual_rms: (rss / x.len() as f64).sqrt(),
    })
}

/// `A^T A` and `A^T x` for the columns 1, cos(k w n), sin(k w n).
fn normal_equations(x: &[f64], w: f64, h: usize) -> (DMatrix<f64>, DVector<f64>) {
    let p = 1 + 2 * h;
    let mut ata = DMatrix::<f64>::zeros(p, p);
    let mut atb = DVector::<f64>::zeros(p);
    let mut row = vec![0.0; p];
    for (n, &v) in x.iter().enumerate() {
        row[0] = 1.0;
        for k in 1..=h {
            let (s, c) = (k as f64 * w * n as f64).sin_cos();
            row[2 * k - 1] = c;
            row[2 * k] = s;
        }
        for i in 0..p {
            atb[i] += row[i] * v;
            for j in i..p {
                ata[(i, j)] += row[i] * row[j];
            }
        }
    }
    for i in 0..p {
        for j in 0..i {
            ata[(i, j)] = ata[(j, i)];
        }
    }
    (ata, atb)
}

/// The strongest tone of `x`: the Hann-windowed spectrum's peak bin
/// (interpolated on a parabola of the log power) refined by golden-section
/// search on the fitted amplitude within one bin either side.
pub fn dominant_frequency(x: &[f64], rate_hz: f64) -> Result<f64, AnalysisError> {
    let (spectrum, _) = power_spectrum(x, rate_hz)?;
    let peak = (1..spectrum.len())
        .max_by(|&a, &b| spectrum[a].total_cmp(&spectrum[b]))
        .unwrap_or(1);
    let bin_hz = rate_hz / x.len() as f64;
    let guess = if peak + 1 < spectrum.len() && peak > 1 {
        let (l, c, r) = (
            spectrum[peak - 1].max(1e-300).ln(),
            spectrum[peak].max(1e-300).ln(),
            spectrum[peak + 1].max(1e-300).ln(),
        );
        let d = 0.5 * (l - r) / (l - 2.0 * c + r);
        (peak as f64
            + if d.is_finite() {
                d.clamp(-0.5, 0.5)
            } else {
                0.0
            })
            * bin_hz
    } else {
        peak as f64 * bin_hz
    };
    refine_frequency(x, rate_hz, guess, bin_hz)
}

/// The frequency within `guess_hz +- span_hz` whose fitted fundamental
/// (with the offset) explains most of `x`'s energy, i.e. leaves the least
/// residual (golden-section search, 40 steps). Not the largest fitted
/// amplitude: slightly off the true frequency that can exceed the truth.
pub fn refine_frequency(
    x: &[f64],
    rate_hz: f64,
    guess_hz: f64,
    span_hz: f64,
) -> Result<f64, AnalysisError> {
    check_rate(rate_hz)?;
    check_finite("frequency search", x)?;
    let amp = |f: f64| -> Result<f64, AnalysisError> {
        let (ata, atb) = normal_equations(x, 2.0 * PI * f / rate_hz, 1);
        let coef = ata
            .lu()
            .solve(&atb)
            .ok_or_else(|| AnalysisError::Degenerate {
                what: format!("frequency search at {f} Hz"),
                why: "the regressors are singular".into(),
            })?;
        Ok(coef.dot(&atb))
    };
    let lowest = 0.5 * rate_hz / x.len() as f64;
    let (mut lo, mut hi) = ((guess_hz - span_hz).max(lowest), guess_hz + span_hz);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut fc, mut fd) = (amp(c)?, amp(d)?);
    for _ in 0..40 {
        if fc > fd {
            hi = d;
            (d, fd) = (c, fc);
            c = hi - g * (hi - lo);
            fc = amp(c)?;
        } else {
            lo = c;
            (c, fc) = (d, fd);
            d = lo + g * (hi - lo);
            fd = amp(d)?;
        }
    }
    finite("dwell frequency", 0.5 * (lo + hi))
}

/// One-sided power spectrum of the mean-removed, Hann-windowed `x` and
/// the bin width in Hz.
pub fn power_spectrum(x: &[f64], rate_hz: f64) -> Result<(Vec<f64>, f64), AnalysisError> {
    check_rate(rate_hz)?;
    check_finite("spectrum", x)?;
    let n = x.len();
    if n < 16 {
        return Err(AnalysisError::TooShort {
            what: "spectrum".into(),
            got: n,
            needed: 16,
        });
    }
    let m = super::mean(x);
    let mut fft = RealFftPlanner::<f64>::new();
    let plan = fft.plan_fft_forward(n);
    let mut input: Vec<f64> = x
        .iter()
        .zip(crate::identify::nonparam::hann(n))
        .map(|(v, w)| (v - m) * w)
        .collect();
    let mut out = plan.make_output_vec();
    plan.process(&mut input, &mut out)
        .map_err(|e| AnalysisError::Degenerate {
            what: "spectrum".into(),
            why: e.to_string(),
        })?;
    Ok((
        out.iter().map(|c| c.norm_sqr()).collect(),
        rate_hz / n as f64,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tone(n: usize, rate: f64, f: f64, a: f64, phi: f64) -> Vec<f64> {
        (0..n)
            .map(|i| 0.3 + a * (2.0 * PI * f * i as f64 / rate + phi).cos())
            .collect()
    }

    #[test]
    fn recovers_amplitude_phase_offset_and_thd() {
        let rate = 1000.0;
        let mut x = tone(3000, rate, 7.0, 2.0, 0.4);
        for (i, v) in x.iter_mut().enumerate() {
            *v += 0.2 * (2.0 * PI * 21.0 * i as f64 / rate).cos();
        }
        let h = fit_harmonic(&x, rate, 7.0, 3).unwrap();
        assert!((h.amplitude - 2.0).abs() < 1e-9, "{h:?}");
        assert!((h.phase_rad - 0.4).abs() < 1e-9, "{h:?}");
        assert!((h.offset - 0.3).abs() < 1e-9, "{h:?}");
        assert!((h.thd - 0.1).abs() < 1e-9, "{h:?}");
    }

    #[test]
    fn finds_the_frequency_of_a_dwell() {
        let rate = 2000.0;
        let x = tone(5000, rate, 12.34, 1e-3, 1.0);
        let f = dominant_frequency(&x, rate).unwrap();
        assert!((f - 12.34).abs() < 1e-4, "{f}");
    }

    #[test]
    fn a_nan_sample_is_an_error_naming_it() {
        let mut x = tone(100, 100.0, 5.0, 1.0, 0.0);
        x[17] = f64::NAN;
        let e = fit_harmonic(&x, 100.0, 5.0, 1).unwrap_err();
        assert!(
            matches!(e, AnalysisError::NonFinite { index: 17, .. }),
            "{e}"
        );
    }
}
