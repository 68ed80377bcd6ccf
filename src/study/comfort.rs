//! Ride comfort: the ISO 2631-1 frequency weighting W_k of vertical
//! whole-body acceleration, as an analog response and as a streaming
//! digital filter.
//!
//! W_k is defined in ISO 2631-1:1997, Annex A (Table A.1 and eq A.1-A.6)
//! as the product of four sections, p = j 2 pi f:
//! - band limit, high pass: p^2 / (p^2 + w1 p / Q1 + w1^2), f1 = 0.4 Hz,
//!   Q1 = 1/sqrt 2;
//! - band limit, low pass: w2^2 / (p^2 + w2 p / Q2 + w2^2), f2 = 100 Hz,
//!   Q2 = 1/sqrt 2;
//! - acceleration-velocity transition: (1 + p / w3) / (1 + p / (Q4 w4) +
//!   p^2 / w4^2), f3 = f4 = 12.5 Hz, Q4 = 0.63;
//! - upward step: (p^2 + w5 p / Q5 + w5^2) / (p^2 + w6 p / Q6 + w6^2),
//!   f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91 (gain (f5/f6)^2 =
//!   0.5 below 2 Hz rising to 1 above 4 Hz).
//!
//! The standard's Table 3 tabulates the result (0.418 at 0.5 Hz, 0.482 at
//! 1 Hz, 1.054 at 6.3 Hz ...), which the tests check. The digital filter
//! is each section through the bilinear transform, prewarped at its own
//! corner frequency. This module owns the weighting; it must not know
//! what is filtered.

use std::f64::consts::{FRAC_1_SQRT_2, PI};

type C = nalgebra::Complex<f64>;

/// One second-order section in s: (b0 + b1 s + b2 s^2) / (a0 + a1 s + a2
/// s^2), and the frequency (Hz) it is prewarped at.
#[derive(Clone, Copy, Debug)]
struct Analog {
    b: [f64; 3],
    a: [f64; 3],
    warp_hz: f64,
}

const F2_HZ: f64 = 100.0;

fn sections() -> [Analog; 4] {
    let w = |f: f64| 2.0 * PI * f;
    let (w1, w2, w3, w4, w5, w6) = (w(0.4), w(F2_HZ), w(12.5), w(12.5), w(2.37), w(3.35));
    let (q1, q2, q4, q5, q6) = (FRAC_1_SQRT_2, FRAC_1_SQRT_2, 0.63, 0.91, 0.91);
    [
        Analog {
            b: [0.0, 0.0, 1.0],
            a: [w1 * w1, w1 / q1, 1.0],
            warp_hz: 0.4,
        },
        Analog {
            b: [w2 * w2, 0.0, 0.0],
            a: [w2 * w2, w2 / q2, 1.0],
            warp_hz: F2_HZ,
        },
        Analog {
            b: [1.0, 1.0 / w3, 0.0],
            a: [1.0, 1.0 / (q4 * w4), 1.0 / (w4 * w4)],
            warp_hz: 12.5,
        },
        Analog {
            b: [w5 * w5, w5 / q5, 1.0],
            a: [w6 * w6, w6 / q6, 1.0],
            warp_hz: 2.37,
        },
    ]
}

fn eval(s: &Analog, p: C) -> C {
    let poly = |c: &[f64; 3]| C::new(c[0], 0.0) + p * c[1] + p * p * c[2];
    poly(&s.b) / poly(&s.a)
}

/// |W_k(f)|, the analog weighting of ISO 2631-1 Annex A.
pub fn wk(f_hz: f64) -> f64 {
    let p = C::new(0.0, 2.0 * PI * f_hz);
    sections().iter().map(|s| eval(s, p)).product::<C>().norm()
}

/// The low-pass band limit (100 Hz) is applied only below this fraction
/// of the sample rate: closer to Nyquist its bilinear image is wrong, and
/// the sampled signal holds nothing above Nyquist to limit anyway.
const LOW_PASS_LIMIT: f64 = 0.4;

/// W_k as a cascade of digital biquads at one sample rate; feed it one
/// sample at a time.
#[derive(Clone, Debug)]
pub struct WkFilter {
    /// Per section: b0, b1, b2, a1, a2 (a0 = 1), and its two states.
    stages: Vec<([f64; 5], [f64; 2])>,
}

impl WkFilter {
    pub fn new(rate_hz: f64) -> WkFilter {
        let stages = sections()
            .iter()
            .filter(|s| s.warp_hz != F2_HZ || F2_HZ < LOW_PASS_LIMIT * rate_hz)
            .map(|s| (bilinear(s, rate_hz), [0.0; 2]))
            .collect();
        WkFilter { stages }
    }

    /// The weighted value of the next sample (transposed direct form II).
    pub fn step(&mut self, x: f64) -> f64 {
        let mut v = x;
        for (c, z) in &mut self.stages {
            let y = c[0] * v + z[0];
            z[0] = c[1] * v - c[3] * y + z[1];
            z[1] = c[2] * v - c[4] * y;
            v = y;
        }
        v
    }

    /// |H(e^{j 2 pi f / rate})| of the digital cascade.
    pub fn gain(&self, f_hz: f64, rate_hz: f64) -> f64 {
        let z1 = C::from_polar(1.0, -2.0 * PI * f_hz / rate_hz);
        self.stages
            .iter()
            .map(|(c, _)| {
                (C::new(c[0], 0.0) + z1 * c[1] + z1 * z1 * c[2])
                    / (C::new(1.0, 0.0) + z1 * c[3] + z1 * z1 * c[4])
            })
            .product::<C>()
            .norm()
    }
}

/// The bilinear transform s = K (1 - z^-1) / (1 + z^-1), K prewarped so
/// the section's corner frequency maps exactly.
fn bilinear(s: &Analog, rate_hz: f64) -> [f64; 5] {
    let wp = 2.0 * PI * s.warp_hz;
    let k = wp / (wp / (2.0 * rate_hz)).tan();
    let d = |c: &[f64; 3]| {
        [
            c[0] + c[1] * k + c[2] * k * k,
            2.0 * c[0] - 2.0 * c[2] * k * k,
            c[0] - c[1] * k + c[2] * k * k,
        ]
    };
    let (b, a) = (d(&s.b), d(&s.a));
    [
        b[0] / a[0],
        b[1] / a[0],
        b[2] / a[0],
        a[1] / a[0],
        a[2] / a[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn analog_weighting_matches_the_standards_table() {
        // ISO 2631-1:1997 Table 3, W_k x 1000 at the one-third-octave
        // band centres (the table rounds to three digits).
        let table = [
            (0.5, 418.0),
            (1.0, 482.0),
            (2.0, 531.0),
            (4.0, 967.0),
            (6.3, 1054.0),
            (8.0, 1036.0),
            (16.0, 768.0),
            (31.5, 405.0),
        ];
        for (f, w) in table {
            let got = 1000.0 * wk(f);
            assert!((got - w).abs() < 0.01 * w, "W_k({f} Hz) = {got}, table {w}");
        }
    }

    #[test]
    fn digital_filter_follows_the_analog_weighting() {
        let rate = 1000.0;
        let filter = WkFilter::new(rate);
        for f in [0.2, 0.5, 1.0, 3.0, 6.3, 12.5, 30.0, 60.0] {
            let (d, a) = (filter.gain(f, rate), wk(f));
            assert!((d - a).abs() < 0.01 * a, "{f} Hz: digital {d}, analog {a}");
        }
        // A sine through the filter comes out at the gain (steady state).
        let mut filter = WkFilter::new(rate);
        let f = 6.3;
        let mut peak: f64 = 0.0;
        for n in 0..20_000 {
            let y = filter.step((2.0 * PI * f * n as f64 / rate).sin());
            if n > 10_000 {
                peak = peak.max(y.abs());
            }
        }
        assert!((peak - wk(f)).abs() < 0.01 * wk(f), "peak {peak}");
    }
}
