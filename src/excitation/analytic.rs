//! The analytic excitations: sine, linear swept sine (chirp) and step,
//! with exact displacement and velocity at every sample time.
//!
//! This file owns their formulas; it must not parse SPECs nor synthesise
//! random signals (that is `spectral.rs`).

use std::f64::consts::PI;

/// Sample times `start_s + k / rate_hz`.
fn times(start_s: f64, rate_hz: f64, count: usize) -> impl Iterator<Item = f64> {
    (0..count).map(move |k| start_s + k as f64 / rate_hz)
}

/// `y = A sin(2 pi f t)`, `v = 2 pi f A cos(2 pi f t)`, for every t.
pub(super) fn sine(
    freq_hz: f64,
    amplitude_m: f64,
    start_s: f64,
    rate_hz: f64,
    count: usize,
) -> (Vec<f64>, Vec<f64>) {
    let w = 2.0 * PI * freq_hz;
    times(start_s, rate_hz, count)
        .map(|t| (amplitude_m * (w * t).sin(), amplitude_m * w * (w * t).cos()))
        .unzip()
}

/// `y = H` for `t >= at_s`, else 0. The velocity of a step is a Dirac at
/// `at_s`; it is returned as 0 everywhere: the simulator sees a
/// displacement step (the tyre spring carries it).
pub(super) fn step(
    height_m: f64,
    at_s: f64,
    start_s: f64,
    rate_hz: f64,
    count: usize,
) -> (Vec<f64>, Vec<f64>) {
    times(start_s, rate_hz, count)
        .map(|t| (if t >= at_s { height_m } else { 0.0 }, 0.0))
        .unzip()
}

/// A linear sweep of constant displacement amplitude.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Chirp {
    pub from_hz: f64,
    pub to_hz: f64,
    pub amplitude_m: f64,
    /// Sweep length T (s). If T <= 0 (a zero-length run with no
    /// `sweep_s`), the final frequency holds from t = 0.
    pub sweep_s: f64,
}

impl Chirp {
    /// Phase (rad) and its derivative (rad/s) at `t >= 0`:
    /// phi(t) = 2 pi (f0 t + (f1 - f0) t^2 / (2 T)) up to T; after T the
    /// final frequency f1 is kept, phi(t) = phi(T) + 2 pi f1 (t - T), so the
    /// phase and frequency are continuous.
    fn phase(&self, t: f64) -> (f64, f64) {
        let (f0, f1) = (self.from_hz, self.to_hz);
        let sweep = self.sweep_s;
        if sweep <= 0.0 {
            return (2.0 * PI * f1 * t, 2.0 * PI * f1);
        }
        if t <= sweep {
            let rate = (f1 - f0) / sweep;
            (
                2.0 * PI * (f0 * t + rate * t * t / 2.0),
                2.0 * PI * (f0 + rate * t),
            )
        } else {
            let at_end = 2.0 * PI * (f0 + f1) * sweep / 2.0;
            (at_end + 2.0 * PI * f1 * (t - sweep), 2.0 * PI * f1)
        }
    }

    /// The instantaneous frequency (Hz) at `t >= 0`.
    #[cfg(test)]
    pub(super) fn frequency_hz(&self, t: f64) -> f64 {
        self.phase(t).1 / (2.0 * PI)
    }

    /// `y = A sin(phi(t))`, `v = A phi'(t) cos(phi(t))`; 0 for t < 0.
    pub(super) fn sample(&self, start_s: f64, rate_hz: f64, count: usize) -> (Vec<f64>, Vec<f64>) {
        let a = self.amplitude_m;
        times(start_s, rate_hz, count)
            .map(|t| {
                if t < 0.0 {
                    return (0.0, 0.0);
                }
                let (phi, dphi) = self.phase(t);
                (a * phi.sin(), a * dphi * phi.cos())
            })
            .unzip()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central difference of `y` at interior samples, against `v`.
    fn max_derivative_error(y: &[f64], v: &[f64], rate_hz: f64) -> f64 {
        (1..y.len() - 1)
            .map(|k| ((y[k + 1] - y[k - 1]) * rate_hz / 2.0 - v[k]).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn sine_exact_values() {
        let (y, v) = sine(9.65, 0.035, 0.0, 1000.0, 200);
        // t = 1 / (4 f) is the first crest: find the sample nearest it.
        let f = 9.65;
        let (y0, v0) = sine(f, 0.035, 1.0 / (4.0 * f), 1.0, 1);
        assert!((y0[0] - 0.035).abs() < 1e-15);
        assert!(v0[0].abs() < 1e-12);
        assert_eq!(y[0], 0.0);
        assert!((v[0] - 2.0 * PI * f * 0.035).abs() < 1e-12);
        // Sample 13 is at t = 0.013 s.
        assert!((y[13] - 0.035 * (2.0 * PI * f * 0.013).sin()).abs() < 1e-15);
    }

    #[test]
    fn sine_velocity_is_derivative() {
        let rate = 20_000.0;
        let (y, v) = sine(9.65, 0.035, -0.3, rate, 4000);
        // Central difference error ~ A w^3 dt^2 / 6 ~ 1.6e-7 m/s.
        let peak = 2.0 * PI * 9.65 * 0.035;
        assert!(max_derivative_error(&y, &v, rate) < 1e-5 * peak);
    }

    #[test]
    fn step_switches_at_its_time() {
        let (y, v) = step(0.01, 0.5, 0.0, 10.0, 10);
        assert_eq!(&y[..5], &[0.0; 5]);
        assert_eq!(&y[5..], &[0.01; 5]);
        assert!(v.iter().all(|&x| x == 0.0));
        let (y, _) = step(-0.02, 0.0, -0.2, 10.0, 4);
        assert_eq!(y, vec![0.0, 0.0, -0.02, -0.02]);
    }

    #[test]
    fn chirp_frequency_at_start_and_end() {
        let chirp = Chirp {
            from_hz: 1.0,
            to_hz: 30.0,
            amplitude_m: 0.002,
            sweep_s: 10.0,
        };
        assert!((chirp.frequency_hz(0.0) - 1.0).abs() < 1e-12);
        assert!((chirp.frequency_hz(10.0) - 30.0).abs() < 1e-12);
        assert!((chirp.frequency_hz(5.0) - 15.5).abs() < 1e-12);
        assert!((chirp.frequency_hz(12.0) - 30.0).abs() < 1e-12);
    }

    /// Times of upward zero crossings of y (linear interpolation).
    fn upward_crossings(y: &[f64], start_s: f64, rate_hz: f64) -> Vec<f64> {
        (1..y.len())
            .filter(|&k| y[k - 1] < 0.0 && y[k] >= 0.0)
            .map(|k| start_s + (k as f64 - 1.0 + y[k - 1] / (y[k - 1] - y[k])) / rate_hz)
            .collect()
    }

    #[test]
    fn chirp_signal_has_the_swept_frequency() {
        // Measured from the samples, not from the phase formula: the
        // period between zero crossings near the start and past the end.
        let chirp = Chirp {
            from_hz: 2.0,
            to_hz: 30.0,
            amplitude_m: 0.002,
            sweep_s: 10.0,
        };
        let rate = 10_000.0;
        let (y, _) = chirp.sample(0.0, rate, 120_000);
        let crossings = upward_crossings(&y, 0.0, rate);
        let (t0, t1) = (crossings[0], crossings[1]);
        let expected = chirp.frequency_hz((t0 + t1) / 2.0);
        assert!(((1.0 / (t1 - t0)) / expected - 1.0).abs() < 1e-3);
        assert!(expected < 4.0, "measured near the start: {expected} Hz");
        let late: Vec<f64> = crossings.iter().copied().filter(|&t| t > 10.5).collect();
        assert!((1.0 / (late[1] - late[0]) - 30.0).abs() < 0.03);
        assert!(y.iter().all(|x| x.abs() <= 0.002));
    }

    #[test]
    fn chirp_velocity_is_derivative_and_zero_before_start() {
        let chirp = Chirp {
            from_hz: 1.0,
            to_hz: 30.0,
            amplitude_m: 0.002,
            sweep_s: 4.0,
        };
        let rate = 50_000.0;
        let (y, v) = chirp.sample(0.0, rate, 300_000);
        let peak = 2.0 * PI * 30.0 * 0.002;
        assert!(max_derivative_error(&y, &v, rate) < 1e-4 * peak);
        let (y, v) = chirp.sample(-1.0, 100.0, 100);
        assert!(y.iter().chain(&v).all(|&x| x == 0.0));
    }

    #[test]
    fn zero_length_chirp_holds_final_frequency() {
        let chirp = Chirp {
            from_hz: 1.0,
            to_hz: 30.0,
            amplitude_m: 0.002,
            sweep_s: 0.0,
        };
        assert!((chirp.frequency_hz(0.3) - 30.0).abs() < 1e-12);
        let (y, _) = chirp.sample(0.0, 1000.0, 2);
        assert!((y[1] - 0.002 * (2.0 * PI * 30.0 * 1e-3).sin()).abs() < 1e-15);
    }
}
