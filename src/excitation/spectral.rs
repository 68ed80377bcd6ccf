//! The spectra of the random signals: band-limited random, ISO 8608 roads
//! (thesis eq 2.3, Table 2.6) and the first-order shaping filter
//! (eq 5.11-5.12, Table 5.8).
//!
//! This file owns the PSDs, the synthesis band and the per-bin amplitudes
//! of one synthesis segment: deterministic `c_k = sqrt(2 P_k)`, with `P_k`
//! the PSD integrated over bin k's width, so that a segment's mean square
//! over its period equals the integral of the PSD over the band exactly.
//! The DC bin (only reached by bands that start below half a bin) gets
//! amplitude `sqrt(P_0)`. How segments are phased, windowed and joined into
//! an endless signal is `stream.rs`. It must not parse SPECs (that is
//! `spec.rs`) nor know what the samples drive.

use super::{ExcitationSpec, RoadClass, RoadModel};
use std::f64::consts::PI;

/// ISO 8608 reference spatial frequency n0 (cycles/m), thesis eq 2.3.
pub const ISO_N0_CYCLES_PER_M: f64 = 0.1;
/// ISO 8608 spatial band (cycles/m) synthesised by default.
pub const ISO_BAND_CYCLES_PER_M: (f64, f64) = (0.011, 2.83);
/// Shaping filter's road-roughness constant alpha (1/m), thesis Table 5.8.
const SHAPING_ALPHA_PER_M: f64 = 0.127;

/// A one-sided displacement PSD G(f) (m^2/Hz) of a temporal signal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Psd {
    /// G(f) = level.
    Flat { level_m2_per_hz: f64 },
    /// G(f) = coeff / f^2: ISO 8608 with waviness 2 seen at a speed.
    InverseSquare { coeff_m2_hz: f64 },
    /// G(f) = 2 psi / (beta^2 + (2 pi f)^2): output of the shaping filter
    /// dz/dt = -beta z + w driven by white noise of two-sided intensity psi.
    FirstOrder { psi_m2_per_s: f64, beta_per_s: f64 },
}

impl Psd {
    /// G(f) in m^2/Hz.
    pub(super) fn value(&self, f_hz: f64) -> f64 {
        match *self {
            Psd::Flat { level_m2_per_hz } => level_m2_per_hz,
            Psd::InverseSquare { coeff_m2_hz } => coeff_m2_hz / (f_hz * f_hz),
            Psd::FirstOrder {
                psi_m2_per_s,
                beta_per_s,
            } => {
                let w = 2.0 * PI * f_hz;
                2.0 * psi_m2_per_s / (beta_per_s * beta_per_s + w * w)
            }
        }
    }

    /// The integral of G over [a, b] (m^2), closed form; 0 <= a <= b
    /// (a > 0 for the inverse square).
    pub(super) fn integral(&self, a_hz: f64, b_hz: f64) -> f64 {
        match *self {
            Psd::Flat { level_m2_per_hz } => level_m2_per_hz * (b_hz - a_hz),
            Psd::InverseSquare { coeff_m2_hz } => coeff_m2_hz * (1.0 / a_hz - 1.0 / b_hz),
            Psd::FirstOrder {
                psi_m2_per_s,
                beta_per_s,
            } => {
                // int 2 psi / (beta^2 + 4 pi^2 f^2) df
                //   = psi / (pi beta) * atan(2 pi f / beta)
                let atan = |f: f64| (2.0 * PI * f / beta_per_s).atan();
                psi_m2_per_s / (PI * beta_per_s) * (atan(b_hz) - atan(a_hz))
            }
        }
    }
}

/// Everything needed to synthesise one random or road SPEC at a rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Plan {
    pub psd: Psd,
    /// The synthesised band (Hz), top already clipped at Nyquist.
    pub band_hz: (f64, f64),
    /// Random: the mean square (m^2) the signal is scaled to over a period;
    /// roads: `None`, the PSD's own level is kept.
    pub mean_square_m2: Option<f64>,
    pub seed: u64,
}

impl ExcitationSpec {
    /// The spectral synthesis plan of a random or road SPEC at `rate_hz`.
    pub(super) fn spectral_plan(&self, rate_hz: f64) -> Option<Plan> {
        let nyquist_hz = rate_hz / 2.0;
        let plan = match *self {
            ExcitationSpec::Random {
                from_hz,
                to_hz,
                rms_m,
                seed,
                ..
            } => Plan {
                psd: Psd::Flat {
                    level_m2_per_hz: rms_m * rms_m / (to_hz - from_hz),
                },
                band_hz: (from_hz, to_hz.min(nyquist_hz)),
                mean_square_m2: Some(rms_m * rms_m),
                seed,
            },
            ExcitationSpec::Road {
                class,
                speed_kmh,
                seed,
                model,
                from_hz,
                to_hz,
                ..
            } => {
                let (psd, default_band) = road_psd(class, model, speed_kmh / 3.6);
                let from = from_hz.unwrap_or(default_band.0);
                let to = to_hz.unwrap_or(default_band.1).min(nyquist_hz);
                Plan {
                    psd,
                    band_hz: (from, to),
                    mean_square_m2: None,
                    seed,
                }
            }
            _ => return None,
        };
        Some(plan)
    }
}

/// The class's G_d(n0) (m^3): the geometric mean of its bounds in thesis
/// Table 2.6, 16e-6 for A and 4 times more per class.
pub(super) fn iso_gd_n0_m3(class: RoadClass) -> f64 {
    16e-6 * 4f64.powi(class_index(class))
}

/// The shaping filter's stationary RMS sigma (m), thesis Table 5.8: 2 mm
/// for A doubling per class to 32 mm for E. F, G and H are not in the
/// table; they are extrapolated by the table's doubling (64, 128, 256 mm).
pub(super) fn shaping_sigma_m(class: RoadClass) -> f64 {
    2e-3 * 2f64.powi(class_index(class))
}

fn class_index(class: RoadClass) -> i32 {
    match class {
        RoadClass::A => 0,
        RoadClass::B => 1,
        RoadClass::C => 2,
        RoadClass::D => 3,
        RoadClass::E => 4,
        RoadClass::F => 5,
        RoadClass::G => 6,
        RoadClass::H => 7,
    }
}

/// The temporal PSD of a road at `speed_m_per_s` and its default band (Hz,
/// top unbounded before the Nyquist clip).
pub(super) fn road_psd(
    class: RoadClass,
    model: RoadModel,
    speed_m_per_s: f64,
) -> (Psd, (f64, f64)) {
    let v = speed_m_per_s;
    match model {
        RoadModel::Iso8608 => {
            // Eq 2.3: G_d(n) = G_d(n0) (n / n0)^-2. At speed V, f = n V and
            // G(f) = G_d(f / V) / V = G_d(n0) n0^2 V / f^2.
            let coeff = iso_gd_n0_m3(class) * ISO_N0_CYCLES_PER_M * ISO_N0_CYCLES_PER_M * v;
            let band = (ISO_BAND_CYCLES_PER_M.0 * v, ISO_BAND_CYCLES_PER_M.1 * v);
            (Psd::InverseSquare { coeff_m2_hz: coeff }, band)
        }
        RoadModel::Shaping => {
            // Eq 5.11-5.12: dz/dt = -alpha V z + w, white w of intensity
            // psi = 2 alpha V sigma^2, whose stationary variance is
            // psi / (2 alpha V) = sigma^2. The ideal filter has no top
            // frequency; the Nyquist clip band-limits it.
            let beta = SHAPING_ALPHA_PER_M * v;
            let sigma = shaping_sigma_m(class);
            let psd = Psd::FirstOrder {
                psi_m2_per_s: 2.0 * beta * sigma * sigma,
                beta_per_s: beta,
            };
            (psd, (0.0, f64::INFINITY))
        }
    }
}

/// Segments last this many periods of the lowest frequency in the band
/// (or, for the shaping filter's band from 0, of `beta / 2 pi`): the
/// window's spectral smear, about `2 / segment duration`, is then a
/// quarter of that frequency.
const SEGMENT_PERIODS: f64 = 8.0;
/// Shortest segment (samples).
const MIN_SEGMENT_LEN: usize = 1024;
/// Longest segment (samples): 2^20, so a generator holds at most about
/// 40 MB whatever the run's length (two rendered segments of displacement
/// and velocity plus the FFT buffers). Bands reaching below
/// `SEGMENT_PERIODS * rate / 2^20` (0.015 Hz at 2 kHz) are smeared by the
/// window at their bottom.
pub(super) const MAX_SEGMENT_LEN: usize = 1 << 20;

impl Plan {
    /// The segment length N (even, FFT-friendly) the signal is synthesised
    /// in at `rate_hz`; the hop between segments is N / 2.
    pub(super) fn segment_len(&self, rate_hz: f64) -> usize {
        let (lo, _) = self.band_hz;
        let lowest_hz = match self.psd {
            _ if lo > 0.0 => lo,
            Psd::FirstOrder { beta_per_s, .. } => beta_per_s / (2.0 * PI),
            _ => 1.0,
        };
        let wanted = (SEGMENT_PERIODS * rate_hz / lowest_hz).ceil();
        let wanted = if wanted.is_finite() {
            wanted.min(MAX_SEGMENT_LEN as f64) as usize
        } else {
            MAX_SEGMENT_LEN
        };
        fast_even_len(wanted.max(MIN_SEGMENT_LEN))
    }

    /// Mean square (m^2) of each bin: the PSD integrated over the bin's
    /// width [f - df/2, f + df/2] clipped to the band (and below Nyquist).
    fn bin_powers(&self, len: usize, rate_hz: f64) -> Vec<f64> {
        let df = rate_hz / len as f64;
        let half = len / 2;
        let (lo, hi) = self.band_hz;
        let hi = hi.min((half as f64 - 0.5) * df);
        let mut powers: Vec<f64> = (0..half)
            .map(|k| {
                let f = k as f64 * df;
                let a = (f - df / 2.0).max(0.0).max(lo);
                let b = (f + df / 2.0).min(hi);
                if b > a { self.psd.integral(a, b) } else { 0.0 }
            })
            .collect();
        if let Some(target) = self.mean_square_m2 {
            // Random SPECs promise their RMS: scale to it exactly (this
            // also restores power lost to a Nyquist clip).
            let total: f64 = powers.iter().sum();
            if total > 0.0 {
                powers.iter_mut().for_each(|p| *p *= target / total);
            }
        }
        powers
    }

    /// Deterministic amplitudes `c_k` of bins `0..len / 2` on a segment of
    /// `len` samples: `sqrt(2 P_k)`, and `sqrt(P_0)` at DC, so that a
    /// segment's mean square over its period is the band's integral.
    pub(super) fn amplitudes(&self, len: usize, rate_hz: f64) -> Vec<f64> {
        self.bin_powers(len, rate_hz)
            .iter()
            .enumerate()
            .map(|(k, p)| if k == 0 { p.sqrt() } else { (2.0 * p).sqrt() })
            .collect()
    }
}

/// The smallest even `m >= n` of the form 2^a 3^b 5^c (fast for the FFT).
pub(super) fn fast_even_len(n: usize) -> usize {
    let smooth = |mut m: usize| {
        for p in [2, 3, 5] {
            while m.is_multiple_of(p) {
                m /= p;
            }
        }
        m == 1
    };
    (n..)
        .find(|&m| m.is_multiple_of(2) && smooth(m))
        .expect("smooth numbers are unbounded")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(text: &str) -> ExcitationSpec {
        text.parse().unwrap()
    }

    #[test]
    fn fast_lengths_are_even_and_smooth() {
        assert_eq!(fast_even_len(16), 16);
        assert_eq!(fast_even_len(17), 18);
        assert_eq!(fast_even_len(2003), 2048);
        assert_eq!(fast_even_len(20_002), 20_250);
    }

    #[test]
    fn segments_span_eight_periods_of_the_band_bottom_within_bounds() {
        let plan = |text: &str, rate: f64| spec(text).spectral_plan(rate).unwrap();
        // 8 / 1 Hz at 200 Hz: 1600 samples.
        let random = plan("random:from_hz=1,to_hz=30,rms_m=0.002", 200.0);
        assert_eq!(random.segment_len(200.0), 1600);
        // Fast bands still get a segment of 1024.
        let fast = plan("random:from_hz=40,to_hz=45,rms_m=0.002", 100.0);
        assert_eq!(fast.segment_len(100.0), MIN_SEGMENT_LEN);
        // Shaping from 0: periods of beta / 2 pi (36 km/h: beta = 1.27 /s).
        let shaping = plan("road:class=C,speed_kmh=36,model=shaping", 100.0);
        let wanted = (8.0 * 100.0 * 2.0 * PI / 1.27f64).ceil() as usize;
        assert_eq!(shaping.segment_len(100.0), fast_even_len(wanted));
        // A slow ISO road at 2 kHz is capped: bounded memory.
        let slow = plan("road:class=C,speed_kmh=1", 2000.0);
        assert_eq!(slow.segment_len(2000.0), MAX_SEGMENT_LEN);
    }

    #[test]
    fn amplitudes_carry_the_band_power() {
        let plan = spec("random:from_hz=5,to_hz=20,rms_m=0.002")
            .spectral_plan(100.0)
            .unwrap();
        let c = plan.amplitudes(1000, 100.0);
        // sum c_k^2 / 2 is the mean square over a period (no DC here).
        let ms: f64 = c.iter().map(|a| a * a / 2.0).sum();
        assert!((ms / 4e-6 - 1.0).abs() < 1e-12);
        // Flat inside, empty outside (df = 0.1 Hz).
        assert_eq!(c[40], 0.0);
        assert_eq!(c[210], 0.0);
        assert!((c[100] / c[150] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn road_band_defaults_and_overrides() {
        let x = spec("road:class=C,speed_kmh=36,seed=7");
        let (lo, hi) = x.band_hz(1000.0).unwrap();
        assert!((lo - 0.11).abs() < 1e-9 && (hi - 28.3).abs() < 1e-9);
        assert_eq!(x.band_hz(40.0).unwrap().1, 20.0);
        let y = spec("road:class=C,speed_kmh=36,from_hz=1,to_hz=10");
        assert_eq!(y.band_hz(1000.0), Some((1.0, 10.0)));
        let s = spec("road:class=C,speed_kmh=36,model=shaping");
        assert_eq!(s.band_hz(1000.0), Some((0.0, 500.0)));
        assert_eq!(y.psd_m2_per_hz(20.0, 1000.0), Some(0.0));
    }

    #[test]
    fn shaping_sigma_per_class() {
        // Table 5.8 sigma per class, F-H extrapolated.
        let sigmas = [2e-3, 4e-3, 8e-3, 16e-3, 32e-3, 64e-3, 128e-3, 256e-3];
        let classes = [RoadClass::A, RoadClass::B, RoadClass::C, RoadClass::D];
        for (class, sigma) in classes.iter().zip(sigmas) {
            assert_eq!(shaping_sigma_m(*class), sigma);
        }
        assert_eq!(shaping_sigma_m(RoadClass::H), sigmas[7]);
    }
}
