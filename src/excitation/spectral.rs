//! Random signals synthesised by inverse FFT: band-limited random, ISO 8608
//! roads (thesis eq 2.3, Table 2.6) and the first-order shaping filter
//! (eq 5.11-5.12, Table 5.8).
//!
//! This file owns the PSDs, the synthesis grid and the seeded phases. It
//! must not parse SPECs (that is `spec.rs`) nor know what the samples drive.
//!
//! The signal is one realisation of a periodic signal with period
//! `N / rate_hz`: `x(t) = sum_k c_k cos(w_k (t - origin) + phi_k)`, with
//! deterministic amplitudes `c_k = sqrt(2 P_k)` (`P_k` the PSD integrated
//! over bin k's width, so that the mean square over a period equals the
//! integral of the PSD over the band exactly) and phases drawn uniformly from
//! a ChaCha8 stream seeded by the SPEC's seed. The DC bin (only reached by
//! bands that start below half a bin) gets amplitude `sqrt(P_0)` and a
//! random sign. The Nyquist bin is always left empty so that the signal can
//! be evaluated between grid points exactly, by a phase shift.

use super::{ExcitationSpec, RoadClass, RoadModel};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use realfft::RealFftPlanner;
use realfft::num_complex::Complex;
use std::f64::consts::PI;

/// ISO 8608 reference spatial frequency n0 (cycles/m), thesis eq 2.3.
const ISO_N0_CYCLES_PER_M: f64 = 0.1;
/// ISO 8608 spatial band (cycles/m) synthesised by default.
const ISO_BAND_CYCLES_PER_M: (f64, f64) = (0.011, 2.83);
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
pub(super) fn road_psd(class: RoadClass, model: RoadModel, speed_m_per_s: f64) -> (Psd, (f64, f64)) {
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

/// Where a request sits on the synthesis grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Grid {
    /// Absolute time of grid sample 0 (s).
    pub origin_s: f64,
    /// Grid length N (even): the period is N / rate.
    pub len: usize,
    /// Grid index of the first requested sample (rounded down).
    pub first: usize,
    /// Fraction of a sample between grid index `first` and the request.
    pub frac: f64,
}

impl Grid {
    /// The grid origin is `-duration_s` (or `start_s` if earlier), and the
    /// period covers `[-duration_s, duration_s]` plus the request: see
    /// [`ExcitationSpec::sample`] for why.
    pub(super) fn new(start_s: f64, rate_hz: f64, count: usize, duration_s: f64) -> Grid {
        let d = if duration_s > 0.0 { duration_s } else { 0.0 };
        let origin_s = if start_s >= -d { -d } else { start_s };
        let pos = (start_s - origin_s) * rate_hz;
        // Snap a position that is a whole sample up to rounding, so that
        // aligned requests take the plain (unshifted) grid values.
        let nearest = pos.round();
        let (first, frac) = if (pos - nearest).abs() < 1e-9 * nearest.max(1.0) {
            (nearest, 0.0)
        } else {
            (pos.floor(), pos - pos.floor())
        };
        let first = first as usize;
        let base = (2.0 * d * rate_hz).ceil() as usize + 2;
        let need = first + count + usize::from(frac > 0.0);
        Grid {
            origin_s,
            len: fast_even_len(base.max(need).max(16)),
            first,
            frac,
        }
    }
}

/// The smallest even `m >= n` of the form 2^a 3^b 5^c (fast for the FFT).
fn fast_even_len(n: usize) -> usize {
    let smooth = |mut m: usize| {
        for p in [2, 3, 5] {
            while m % p == 0 {
                m /= p;
            }
        }
        m == 1
    };
    (n..).find(|&m| m % 2 == 0 && smooth(m)).expect("smooth numbers are unbounded")
}

/// One-sided spectrum of the periodic signal: `x(tau) = sum_k c_k cos(2 pi
/// k df tau + phi_k)` for k in 0..N/2 (Nyquist excluded), tau = t - origin.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Spectrum {
    pub df_hz: f64,
    pub amplitude_m: Vec<f64>,
    pub phase_rad: Vec<f64>,
}

impl Plan {
    /// Displacement and velocity at `start_s + k / rate_hz`, k < count.
    pub(super) fn sample(&self, start_s: f64, rate_hz: f64, count: usize, duration_s: f64) -> (Vec<f64>, Vec<f64>) {
        if count == 0 {
            return (Vec::new(), Vec::new());
        }
        let grid = Grid::new(start_s, rate_hz, count, duration_s);
        let spectrum = self.spectrum(grid.len, rate_hz);
        render(&spectrum, &grid, count)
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

    /// Deterministic amplitudes and seeded phases on a grid of `len`.
    pub(super) fn spectrum(&self, len: usize, rate_hz: f64) -> Spectrum {
        let powers = self.bin_powers(len, rate_hz);
        // One phase per bin in bin order, whatever the band, so that the
        // same seed on the same grid always pairs a bin with the same phase.
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let mut phase_rad: Vec<f64> = (0..powers.len()).map(|_| 2.0 * PI * rng.random::<f64>()).collect();
        // DC is real: a random sign instead of a phase.
        phase_rad[0] = if phase_rad[0] < PI { 0.0 } else { PI };
        let amplitude_m = powers
            .iter()
            .enumerate()
            .map(|(k, p)| if k == 0 { p.sqrt() } else { (2.0 * p).sqrt() })
            .collect();
        Spectrum {
            df_hz: rate_hz / len as f64,
            amplitude_m,
            phase_rad,
        }
    }
}

/// Inverse FFT of the spectrum on `grid`, returning `count` samples of
/// displacement and velocity from the request's first sample. Between grid
/// points, the request's sub-sample offset is a phase shift of every bin;
/// the velocity is the spectral derivative (times j w), exact for the
/// synthesised signal.
pub(super) fn render(spectrum: &Spectrum, grid: &Grid, count: usize) -> (Vec<f64>, Vec<f64>) {
    let n = grid.len;
    let mut planner = RealFftPlanner::<f64>::new();
    let c2r = planner.plan_fft_inverse(n);
    let mut disp_bins = c2r.make_input_vec();
    let mut vel_bins = c2r.make_input_vec();
    for (k, (&c, &phi)) in spectrum.amplitude_m.iter().zip(&spectrum.phase_rad).enumerate() {
        let shift = 2.0 * PI * k as f64 * grid.frac / n as f64;
        // The unnormalised c2r sums X_0 + 2 Re(sum X_k e^{j 2 pi k j / N}):
        // half amplitude for k >= 1, full real value at DC.
        let x = if k == 0 {
            Complex::new(c * phi.cos(), 0.0)
        } else {
            Complex::from_polar(c / 2.0, phi + shift)
        };
        let w = 2.0 * PI * k as f64 * spectrum.df_hz;
        disp_bins[k] = x;
        vel_bins[k] = if k == 0 { Complex::new(0.0, 0.0) } else { x * Complex::new(0.0, w) };
    }
    let mut disp = c2r.make_output_vec();
    let mut vel = c2r.make_output_vec();
    c2r.process(&mut disp_bins, &mut disp).expect("DC and Nyquist bins are real");
    c2r.process(&mut vel_bins, &mut vel).expect("DC and Nyquist bins are real");
    let window = grid.first..grid.first + count;
    (disp[window.clone()].to_vec(), vel[window].to_vec())
}
