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
    pub(super) fn sample(
        &self,
        start_s: f64,
        rate_hz: f64,
        count: usize,
        duration_s: f64,
    ) -> (Vec<f64>, Vec<f64>) {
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
        let mut phase_rad: Vec<f64> = (0..powers.len())
            .map(|_| 2.0 * PI * rng.random::<f64>())
            .collect();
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
    for (k, (&c, &phi)) in spectrum
        .amplitude_m
        .iter()
        .zip(&spectrum.phase_rad)
        .enumerate()
    {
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
        vel_bins[k] = if k == 0 {
            Complex::new(0.0, 0.0)
        } else {
            x * Complex::new(0.0, w)
        };
    }
    let mut disp = c2r.make_output_vec();
    let mut vel = c2r.make_output_vec();
    c2r.process(&mut disp_bins, &mut disp)
        .expect("DC and Nyquist bins are real");
    c2r.process(&mut vel_bins, &mut vel)
        .expect("DC and Nyquist bins are real");
    let window = grid.first..grid.first + count;
    (disp[window.clone()].to_vec(), vel[window].to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;
    use realfft::RealFftPlanner;

    fn spec(text: &str) -> ExcitationSpec {
        text.parse().unwrap()
    }

    fn mean_square(x: &[f64]) -> f64 {
        x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64
    }

    /// One whole period of the signal on the grid used for `duration_s`.
    fn full_period(x: &ExcitationSpec, rate_hz: f64, duration_s: f64) -> (Vec<f64>, Vec<f64>) {
        let len = Grid::new(-duration_s, rate_hz, 1, duration_s).len;
        let motion = x.sample(-duration_s, rate_hz, len, duration_s);
        assert_eq!(Grid::new(-duration_s, rate_hz, len, duration_s).len, len);
        (motion.displacement_m, motion.velocity_m_per_s)
    }

    /// (bin index, power) pairs.
    type Bins = Vec<(usize, f64)>;

    /// |X_k|^2 of a real signal, k = 0..=N/2.
    fn power_spectrum(x: &[f64]) -> Vec<f64> {
        let r2c = RealFftPlanner::<f64>::new().plan_fft_forward(x.len());
        let mut input = x.to_vec();
        let mut output = r2c.make_output_vec();
        r2c.process(&mut input, &mut output).unwrap();
        output.iter().map(|c| c.norm_sqr()).collect()
    }

    #[test]
    fn fast_lengths_are_even_and_smooth() {
        assert_eq!(fast_even_len(16), 16);
        assert_eq!(fast_even_len(17), 18);
        assert_eq!(fast_even_len(2003), 2048);
        assert_eq!(fast_even_len(20_002), 20_250);
    }

    #[test]
    fn grid_rule() {
        // Requests inside [-D, D] share the grid of origin -D.
        let a = Grid::new(0.0, 100.0, 1001, 10.0);
        let b = Grid::new(-0.3737, 100.0, 1038, 10.0);
        assert_eq!(a.len, b.len);
        assert_eq!((a.origin_s, a.first, a.frac), (-10.0, 1000, 0.0));
        assert_eq!((b.origin_s, b.first), (-10.0, 962));
        assert!((b.frac - 0.63).abs() < 1e-6);
        // Earlier than -D: the grid starts at the request and grows.
        let c = Grid::new(-12.0, 100.0, 2201, 10.0);
        assert_eq!((c.origin_s, c.first, c.frac), (-12.0, 0, 0.0));
        assert!(c.len >= 2201);
        // Longer than D: the period grows to cover the request.
        let d = Grid::new(0.0, 100.0, 5000, 10.0);
        assert!(d.len >= 6000);
    }

    #[test]
    fn render_matches_the_trigonometric_sum_between_grid_points() {
        let x = spec("random:from_hz=1,to_hz=30,rms_m=0.002,seed=3");
        let plan = x.spectral_plan(100.0).unwrap();
        let (start, rate, duration) = (0.123_456, 100.0, 2.0);
        let grid = Grid::new(start, rate, 50, duration);
        assert!(grid.frac > 0.1);
        let spectrum = plan.spectrum(grid.len, rate);
        let (disp, vel) = render(&spectrum, &grid, 50);
        for k in [0, 17, 49] {
            let tau = start + k as f64 / rate - grid.origin_s;
            let (mut y, mut v) = (0.0, 0.0);
            for (i, (&c, &phi)) in spectrum
                .amplitude_m
                .iter()
                .zip(&spectrum.phase_rad)
                .enumerate()
            {
                let w = 2.0 * PI * i as f64 * spectrum.df_hz;
                y += c * (w * tau + phi).cos();
                v -= c * w * (w * tau + phi).sin();
            }
            assert!((disp[k] - y).abs() < 1e-12, "{} vs {y}", disp[k]);
            assert!((vel[k] - v).abs() < 1e-10, "{} vs {v}", vel[k]);
        }
    }

    #[test]
    fn random_rms_is_exact_over_a_period_and_close_over_the_run() {
        let x = spec("random:from_hz=1,to_hz=30,rms_m=0.002,seed=7");
        let (rate, duration) = (200.0, 100.0);
        let (disp, _) = full_period(&x, rate, duration);
        assert!((mean_square(&disp).sqrt() / 0.002 - 1.0).abs() < 1e-9);
        // The run [0, D] is half a period: its RMS scatters about the
        // target (seeds 0..19: std 0.8 %, worst 1.9 %), hence 3 %.
        let run = x.sample(0.0, rate, 20_000, duration);
        assert!((mean_square(&run.displacement_m).sqrt() / 0.002 - 1.0).abs() < 0.03);
    }

    #[test]
    fn random_spectrum_is_flat_in_band_and_empty_outside() {
        let x = spec("random:from_hz=5,to_hz=20,rms_m=0.002,seed=11");
        let (rate, duration) = (100.0, 10.0);
        let (disp, _) = full_period(&x, rate, duration);
        let power = power_spectrum(&disp);
        let df = rate / disp.len() as f64;
        let total: f64 = power.iter().sum();
        let (inside, outside): (Bins, Bins) = power
            .iter()
            .copied()
            .enumerate()
            .partition(|&(k, _)| (5.0 - df / 2.0..=20.0 + df / 2.0).contains(&(k as f64 * df)));
        // Only bins overlapping the band carry power: at most df/2 outside.
        assert!(outside.iter().map(|(_, p)| p).sum::<f64>() < 1e-20 * total);
        // Deterministic amplitudes: every bin strictly inside has the same power.
        let interior: Vec<f64> = inside
            .iter()
            .skip(1)
            .take(inside.len() - 2)
            .map(|(_, p)| *p)
            .collect();
        let (lo, hi) = interior
            .iter()
            .fold((f64::MAX, 0.0f64), |(a, b), &p| (a.min(p), b.max(p)));
        assert!(hi / lo - 1.0 < 1e-9);
    }

    #[test]
    fn random_band_past_nyquist_keeps_the_rms() {
        let x = spec("random:from_hz=10,to_hz=80,rms_m=0.001,seed=1");
        assert_eq!(x.band_hz(100.0), Some((10.0, 50.0)));
        let (disp, _) = full_period(&x, 100.0, 20.0);
        assert!((mean_square(&disp).sqrt() / 0.001 - 1.0).abs() < 1e-9);
    }

    #[test]
    fn band_above_nyquist_gives_silence() {
        let x = spec("random:from_hz=60,to_hz=80,rms_m=0.001,seed=1");
        let motion = x.sample(0.0, 100.0, 500, 5.0);
        assert!(motion.displacement_m.iter().all(|&y| y == 0.0));
        assert!(motion.velocity_m_per_s.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn velocity_is_the_derivative() {
        // A smooth band so a central difference is accurate to ~(w dt)^2/6.
        let x = spec("random:from_hz=1,to_hz=5,rms_m=0.002,seed=5");
        let rate = 2000.0;
        let motion = x.sample(-0.5, rate, 4000, 3.0);
        let (y, v) = (&motion.displacement_m, &motion.velocity_m_per_s);
        let rms_v = mean_square(v).sqrt();
        let worst = (1..y.len() - 1)
            .map(|k| ((y[k + 1] - y[k - 1]) * rate / 2.0 - v[k]).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-3 * rms_v, "{worst} vs {rms_v}");
    }

    #[test]
    fn same_seed_same_signal_other_seed_other_signal() {
        let a = spec("road:class=C,speed_kmh=20,seed=7");
        let b = spec("road:class=C,speed_kmh=20,seed=8");
        let first = a.sample(0.0, 100.0, 1000, 10.0);
        assert_eq!(first, a.sample(0.0, 100.0, 1000, 10.0));
        let other = b.sample(0.0, 100.0, 1000, 10.0);
        let diff = first
            .displacement_m
            .iter()
            .zip(&other.displacement_m)
            .map(|(p, q)| (p - q).powi(2));
        assert!(diff.sum::<f64>() > 0.1 * mean_square(&first.displacement_m) * 1000.0);
    }

    #[test]
    fn signal_is_a_function_of_absolute_time() {
        let x = spec("road:class=D,speed_kmh=50,seed=2,model=shaping");
        let (rate, duration) = (100.0, 10.0);
        let front = x.sample(0.0, rate, 1001, duration);
        // Aligned: a rear wheel starting 2.5 s earlier, up to t = D.
        let rear = x.sample(-2.5, rate, 1251, duration);
        for k in 0..1001 {
            assert!((front.displacement_m[k] - rear.displacement_m[k + 250]).abs() < 1e-12);
            assert!((front.velocity_m_per_s[k] - rear.velocity_m_per_s[k + 250]).abs() < 1e-9);
        }
        // Not aligned: two requests a whole number of samples apart but off
        // the grid agree where their times coincide.
        let shifted = x.sample(-0.3737, rate, 1000, duration);
        let again = x.sample(-0.3737 + 3.0 / rate, rate, 900, duration);
        for k in 0..900 {
            assert!((shifted.displacement_m[k + 3] - again.displacement_m[k]).abs() < 1e-12);
        }
    }

    #[test]
    fn half_sample_request_interpolates_the_grid_signal() {
        // A slow band (w dt <= 0.31) so that 4-point interpolation of the
        // grid samples is accurate to ~ 3/128 (w dt)^4 ~ 2e-4 of the peak.
        let x = spec("random:from_hz=1,to_hz=5,rms_m=0.002,seed=13");
        let (rate, duration) = (100.0, 10.0);
        let on_grid = x.sample(0.0, rate, 1000, duration).displacement_m;
        let half = x.sample(0.005, rate, 990, duration).displacement_m;
        let worst = (1..990)
            .map(|k| {
                let y = &on_grid[k - 1..k + 3];
                let mid = (-y[0] + 9.0 * y[1] + 9.0 * y[2] - y[3]) / 16.0;
                (half[k] - mid).abs()
            })
            .fold(0.0, f64::max);
        assert!(worst < 2e-3 * 0.002, "{worst}");
        // And it is really between the grid points, not on them.
        let off: f64 = (1..990).map(|k| (half[k] - on_grid[k]).abs()).sum::<f64>() / 989.0;
        assert!(off > 0.05 * 0.002, "{off}");
    }

    /// ISO 8608 variance: G_d(n0) n0^2 (1/n1 - 1/n2), spatial, so it does
    /// not depend on the speed.
    fn iso_variance_m2(gd_n0_m3: f64) -> f64 {
        gd_n0_m3 * 0.01 * (1.0 / 0.011 - 1.0 / 2.83)
    }

    #[test]
    fn iso_road_variance_matches_the_psd_integral() {
        let (rate, duration) = (100.0, 20.0);
        for (class, gd) in [("A", 16e-6), ("C", 256e-6), ("H", 262_144e-6)] {
            let x = spec(&format!("road:class={class},speed_kmh=20,seed=7"));
            let (disp, _) = full_period(&x, rate, duration);
            let expected = iso_variance_m2(gd);
            assert!(
                (mean_square(&disp) / expected - 1.0).abs() < 1e-9,
                "{class}"
            );
        }
        // A long run (half the period): the 1/f^2 PSD puts most variance
        // at the lowest frequencies, so it scatters more (seeds 0..19: std
        // 3 %, worst 7 %), hence 12 %.
        let x = spec("road:class=C,speed_kmh=20,seed=7");
        let run = x.sample(0.0, rate, 200_000, 2000.0);
        let ratio = mean_square(&run.displacement_m) / iso_variance_m2(256e-6);
        assert!((ratio - 1.0).abs() < 0.12, "{ratio}");
    }

    #[test]
    fn iso_road_spectrum_has_the_class_level() {
        // Periodogram of one whole period, averaged over bins near 2 Hz,
        // against G(f) = G_d(n0) n0^2 V / f^2.
        let (rate, duration) = (100.0, 50.0);
        let v = 20.0 / 3.6;
        let x = spec("road:class=B,speed_kmh=20,seed=4");
        let (disp, _) = full_period(&x, rate, duration);
        let n = disp.len() as f64;
        let df = rate / n;
        let power = power_spectrum(&disp);
        let (k0, k1) = ((1.5 / df) as usize, (2.5 / df) as usize);
        // One-sided PSD estimate: 2 |X_k|^2 / (N^2 df); with deterministic
        // amplitudes each bin is exact, so the band average is too.
        let estimate: f64 = (k0..k1)
            .map(|k| 2.0 * power[k] / (n * n * df) / (64e-6 * 0.01 * v / (k as f64 * df).powi(2)))
            .sum::<f64>()
            / (k1 - k0) as f64;
        assert!((estimate - 1.0).abs() < 0.01, "{estimate}");
        assert!(
            (x.psd_m2_per_hz(2.0, rate).unwrap() / (64e-6 * 0.01 * v / 4.0) - 1.0).abs() < 1e-12
        );
    }

    #[test]
    fn one_class_up_is_twice_the_rms_for_the_same_seed() {
        let b = spec("road:class=B,speed_kmh=30,seed=9");
        let c = spec("road:class=C,speed_kmh=30,seed=9");
        let (yb, yc) = (
            b.sample(-1.0, 200.0, 2000, 10.0),
            c.sample(-1.0, 200.0, 2000, 10.0),
        );
        for (p, q) in yb.displacement_m.iter().zip(&yc.displacement_m) {
            assert!((q - 2.0 * p).abs() < 1e-12);
        }
        assert!(
            (c.psd_m2_per_hz(3.0, 200.0).unwrap() / b.psd_m2_per_hz(3.0, 200.0).unwrap() - 4.0)
                .abs()
                < 1e-12
        );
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
    fn shaping_variance_is_sigma_squared() {
        // Table 5.8 sigma per class, F-H extrapolated.
        let sigmas = [2e-3, 4e-3, 8e-3, 16e-3, 32e-3, 64e-3, 128e-3, 256e-3];
        let classes = [RoadClass::A, RoadClass::B, RoadClass::C, RoadClass::D];
        for (class, sigma) in classes.iter().zip(sigmas) {
            assert_eq!(shaping_sigma_m(*class), sigma);
        }
        assert_eq!(shaping_sigma_m(RoadClass::H), sigmas[7]);
        // At 50 km/h, beta = 1.76 /s: the power above Nyquist (100 Hz) is
        // ~ 4 sigma^2 beta / (4 pi^2 * 100) ~ 0.2 %.
        let x = spec("road:class=C,speed_kmh=50,seed=21,model=shaping");
        let (disp, _) = full_period(&x, 200.0, 400.0);
        assert!((mean_square(&disp) / 8e-3f64.powi(2) - 1.0).abs() < 0.01);
        // Half a period (seeds 0..19: std 3 %, worst 5.6 %), hence 12 %.
        let run = x.sample(0.0, 200.0, 80_000, 400.0);
        assert!((mean_square(&run.displacement_m) / 8e-3f64.powi(2) - 1.0).abs() < 0.12);
    }

    #[test]
    fn shaping_autocorrelation_decays_with_alpha_v() {
        // R(tau) = sigma^2 exp(-alpha V tau) (eq 5.11): the circular
        // autocorrelation of one period at lags 1/beta and 2/beta.
        let x = spec("road:class=B,speed_kmh=36,seed=3,model=shaping");
        let beta = 0.127 * 10.0;
        let rate = 100.0;
        let (disp, _) = full_period(&x, rate, 300.0);
        let n = disp.len();
        let r = |lag: usize| (0..n).map(|j| disp[j] * disp[(j + lag) % n]).sum::<f64>() / n as f64;
        let r0 = r(0);
        for multiple in [1.0, 2.0] {
            let lag = (multiple / beta * rate).round() as usize;
            let tau = lag as f64 / rate;
            let expected = (-beta * tau).exp();
            assert!(
                (r(lag) / r0 - expected).abs() < 0.03,
                "{} vs {expected}",
                r(lag) / r0
            );
        }
    }
}
