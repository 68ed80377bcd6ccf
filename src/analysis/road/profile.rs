//! The road profile's PSD under one wheel over one stretch of road, from
//! the wheel and body accelerations (module docs of `road`), and its ISO
//! 8608 level G_d(n0) fitted with waviness 2.
//!
//! Owns the spectral estimate and the fit; it must not segment, read
//! channels or know about corners.

use super::Tyre;
use crate::excitation::{ISO_BAND_CYCLES_PER_M, ISO_N0_CYCLES_PER_M, RoadClass};
use crate::identify::nonparam::hann;
use nalgebra::Complex;
use realfft::RealFftPlanner;
use std::f64::consts::PI;

/// Welch windows per stretch: each a quarter of it, half overlapping
/// (seven windows).
const WINDOWS_PER_STRETCH: usize = 4;
/// The fewest samples a Welch window takes.
pub const MIN_WINDOW_SAMPLES: usize = 64;
/// The lowest bins are left out of the fit: a Hann window's leakage from
/// the bins above, divided by w^2 into a displacement, dominates them.
const FIRST_BIN: usize = 3;
/// The highest frequency used, as a fraction of the rate (the anti-alias
/// filter of a real logger starts below Nyquist).
const TOP_FRACTION_OF_RATE: f64 = 0.4;

/// One octave band of the estimated spatial PSD.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BandLevel {
    /// The band's centre, n0 x 2^j (cycles/m).
    pub n_cycles_per_m: f64,
    /// The mean of the estimated G_d(n) over the band's bins (m^3).
    pub gd_m3: f64,
    /// The same, normalised to n0 by waviness 2: G_d(n) (n / n0)^2 (m^3).
    pub gd_n0_m3: f64,
}

/// The estimate over one stretch.
#[derive(Clone, Debug, PartialEq)]
pub struct Stretch {
    /// The fitted G_d(n0) (m^3).
    pub gd_n0_m3: f64,
    /// The spatial band the fit used (cycles/m).
    pub band_cycles_per_m: [f64; 2],
    pub bands: Vec<BandLevel>,
}

/// The displacement PSD of the road under the wheel over `wheel`/`body`
/// (accelerations, m/s^2, at `rate_hz`, the car at `speed_m_per_s`),
/// fitted to G_d(n0) (n / n0)^-2 over the octave bands of the band the
/// speed and rate allow within ISO 8608's 0.011..2.83 cycles/m. None when
/// the stretch is too short or too slow for any band.
pub fn estimate(
    wheel: &[f64],
    body: &[f64],
    rate_hz: f64,
    speed_m_per_s: f64,
    tyre: &Tyre,
) -> Option<Stretch> {
    let n = wheel.len().min(body.len());
    let win = (n / WINDOWS_PER_STRETCH) & !1;
    if win < MIN_WINDOW_SAMPLES || speed_m_per_s.is_nan() || speed_m_per_s <= 0.0 {
        return None;
    }
    let gt = welch_road_psd(&wheel[..n], &body[..n], rate_hz, win, tyre);
    let df = rate_hz / win as f64;
    let v = speed_m_per_s;
    let lo = ISO_BAND_CYCLES_PER_M.0.max(FIRST_BIN as f64 * df / v);
    let hi = ISO_BAND_CYCLES_PER_M
        .1
        .min(TOP_FRACTION_OF_RATE * rate_hz / v);
    if lo >= hi {
        return None;
    }
    // Spatial PSD: G_d(n) = G_t(f) v at n = f / v.
    let bins: Vec<(f64, f64)> = gt
        .iter()
        .enumerate()
        .map(|(k, g)| (k as f64 * df / v, g * v))
        .filter(|(nk, _)| (lo..=hi).contains(nk))
        .collect();
    let bands = octave_bands(&bins);
    if bands.is_empty() {
        return None;
    }
    // Waviness 2 fixed: a straight line of slope -2 through the octave
    // bands on log-log axes, so each octave weighs the same.
    let mean_log = bands.iter().map(|b| b.gd_n0_m3.ln()).sum::<f64>() / bands.len() as f64;
    Some(Stretch {
        gd_n0_m3: mean_log.exp(),
        band_cycles_per_m: [lo, hi],
        bands,
    })
}

/// One-sided temporal PSD (m^2/Hz) of the road estimate per bin 0..=win/2:
/// Welch, Hann windows of `win` samples half overlapping, each window's
/// means removed.
fn welch_road_psd(wheel: &[f64], body: &[f64], rate_hz: f64, win: usize, tyre: &Tyre) -> Vec<f64> {
    let fft = RealFftPlanner::<f64>::new().plan_fft_forward(win);
    let w = hann(win);
    let power: f64 = w.iter().map(|x| x * x).sum();
    let bins = win / 2 + 1;
    let mut acc = vec![0.0; bins];
    let (mut buf_w, mut buf_b) = (vec![0.0; win], vec![0.0; win]);
    let (mut spec_w, mut spec_b) = (fft.make_output_vec(), fft.make_output_vec());
    let mut count = 0usize;
    let mut start = 0;
    while start + win <= wheel.len() {
        fill(&mut buf_w, &wheel[start..start + win], &w);
        fill(&mut buf_b, &body[start..start + win], &w);
        // Buffers have the planned length: the transform cannot fail.
        let _ = fft.process(&mut buf_w, &mut spec_w);
        let _ = fft.process(&mut buf_b, &mut spec_b);
        for k in 1..bins {
            let omega = 2.0 * PI * k as f64 * rate_hz / win as f64;
            let z0 = road_from(spec_w[k], spec_b[k], omega, tyre);
            acc[k] += z0.norm_sqr();
        }
        count += 1;
        start += win / 2;
    }
    let scale = 2.0 / (count.max(1) as f64 * rate_hz * power);
    acc.iter().map(|a| a * scale).collect()
}

/// `out = (x - mean x) w`.
fn fill(out: &mut [f64], x: &[f64], w: &[f64]) {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    for ((o, v), wk) in out.iter_mut().zip(x).zip(w) {
        *o = (v - mean) * wk;
    }
}

/// The road displacement's phasor from the wheel's and body's
/// acceleration phasors at `omega` (module docs of `road`):
/// Z0 = Z1 + F / (k1 + j w c1), Z1 = -A1 / w^2,
/// F = M_ww A1 + M_wz (A2 - A1).
fn road_from(a1: Complex<f64>, a2: Complex<f64>, omega: f64, tyre: &Tyre) -> Complex<f64> {
    let z1 = -a1 / (omega * omega);
    let force = a1 * (tyre.total_mass_kg - tyre.body_mass_kg) + a2 * tyre.body_mass_kg;
    z1 + force / Complex::new(tyre.k_n_per_m, omega * tyre.c_ns_per_m)
}

/// The octave bands (centres n0 x 2^j) the bins fall in, each the mean of
/// its bins' G_d(n) and of G_d(n) (n / n0)^2.
fn octave_bands(bins: &[(f64, f64)]) -> Vec<BandLevel> {
    let n0 = ISO_N0_CYCLES_PER_M;
    let index = |n: f64| (n / n0).log2().round() as i32;
    let mut out: Vec<(i32, f64, f64, usize)> = Vec::new();
    for &(n, g) in bins {
        let j = index(n);
        let norm = g * (n / n0).powi(2);
        match out.last_mut() {
            Some(last) if last.0 == j => {
                last.1 += g;
                last.2 += norm;
                last.3 += 1;
            }
            _ => out.push((j, g, norm, 1)),
        }
    }
    out.into_iter()
        .filter(|(_, _, norm, _)| *norm > 0.0)
        .map(|(j, g, norm, c)| BandLevel {
            n_cycles_per_m: n0 * 2f64.powi(j),
            gd_m3: g / c as f64,
            gd_n0_m3: norm / c as f64,
        })
        .collect()
}

/// The ISO 8608 class of a G_d(n0) (m^3): class boundaries at the
/// geometric means between neighbouring classes' G_d(n0) (A below 32e-6,
/// B to 128e-6, ...; H above G's upper bound).
pub fn class_of(gd_n0_m3: f64) -> RoadClass {
    RoadClass::ALL
        .into_iter()
        .find(|c| gd_n0_m3 < upper_bound_m3(*c))
        .unwrap_or(RoadClass::H)
}

/// The upper bound of a class's G_d(n0) (m^3; infinite for H).
pub fn upper_bound_m3(class: RoadClass) -> f64 {
    let all = RoadClass::ALL;
    let k = all.iter().position(|c| *c == class).unwrap_or(0);
    match all.get(k + 1) {
        Some(next) => (class.gd_n0_m3() * next.gd_n0_m3()).sqrt(),
        None => f64::INFINITY,
    }
}

/// The lower bound of a class's G_d(n0) (m^3; 0 for A).
pub fn lower_bound_m3(class: RoadClass) -> f64 {
    let all = RoadClass::ALL;
    let k = all.iter().position(|c| *c == class).unwrap_or(0);
    if k == 0 {
        0.0
    } else {
        upper_bound_m3(all[k - 1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_boundaries_are_the_geometric_means() {
        assert_eq!(class_of(16e-6), RoadClass::A);
        assert_eq!(class_of(31.9e-6), RoadClass::A);
        assert_eq!(class_of(32.1e-6), RoadClass::B);
        assert_eq!(class_of(256e-6), RoadClass::C);
        assert_eq!(class_of(511e-6), RoadClass::C);
        assert_eq!(class_of(513e-6), RoadClass::D);
        assert_eq!(class_of(1.0), RoadClass::H);
        assert!((upper_bound_m3(RoadClass::B) - 128e-6).abs() < 1e-12);
        assert!((lower_bound_m3(RoadClass::B) - 32e-6).abs() < 1e-12);
        assert_eq!(lower_bound_m3(RoadClass::A), 0.0);
    }

    #[test]
    fn a_wheel_on_a_rigid_tyre_follows_the_road() {
        // A tyre of (near) infinite stiffness: the road is the wheel's motion, and
        // a sine of wheel displacement comes back at its level.
        let tyre = Tyre {
            k_n_per_m: 1e15,
            c_ns_per_m: 0.0,
            total_mass_kg: 300.0,
            body_mass_kg: 260.0,
        };
        let (rate, f, amp) = (1000.0, 5.0, 0.001);
        let w = 2.0 * PI * f;
        let n = 40_000;
        let wheel: Vec<f64> = (0..n)
            .map(|k| -amp * w * w * (w * k as f64 / rate).sin())
            .collect();
        let body = vec![0.0; n];
        let win = n / WINDOWS_PER_STRETCH;
        let gt = welch_road_psd(&wheel, &body, rate, win, &tyre);
        let df = rate / win as f64;
        let mean_square: f64 = gt.iter().sum::<f64>() * df;
        let expected = amp * amp / 2.0;
        assert!(
            (mean_square - expected).abs() < 0.02 * expected,
            "{mean_square} against {expected}"
        );
    }
}
