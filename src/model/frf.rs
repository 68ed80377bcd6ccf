//! Frequency response and modal analysis of a state-space rig.
//!
//! `H(jw) = C (jw I - A)^-1 B + D + jw D1 - w^2 D2`, applied to the input
//! pattern of a base excitation: every wheel on the same road, the rear
//! ones delayed by wheelbase / speed (thesis section 5.2), or one wheel
//! alone (Fig 6.2). Power follows the thesis: peak voltage squared over the
//! load resistance. This module owns the analysis; it must not format.

use super::state_space::StateSpace;
use nalgebra::{Complex, DMatrix, DVector};
use std::f64::consts::PI;

pub type C64 = Complex<f64>;

/// Which wheels the base displacement drives, and how.
#[derive(Clone, Debug, PartialEq)]
pub enum InputPattern {
    /// Every input on one road profile; inputs behind the front axle are
    /// delayed by their offset / speed.
    Road { speed_m_per_s: f64 },
    /// One input alone (index into the model's inputs).
    Single(usize),
}

impl InputPattern {
    /// Complex weight of each input at angular frequency `w`.
    pub fn weights(&self, ss: &StateSpace, w: f64) -> DVector<C64> {
        let m = ss.inputs();
        match *self {
            InputPattern::Road { speed_m_per_s } => DVector::from_iterator(
                m,
                ss.input_offset_m
                    .iter()
                    .map(|x| C64::from_polar(1.0, -w * x / speed_m_per_s)),
            ),
            InputPattern::Single(k) => DVector::from_fn(m, |i, _| {
                if i == k {
                    C64::new(1.0, 0.0)
                } else {
                    C64::new(0.0, 0.0)
                }
            }),
        }
    }

    /// Delay of each input in seconds.
    pub fn delays_s(&self, ss: &StateSpace) -> Vec<f64> {
        match *self {
            InputPattern::Road { speed_m_per_s } => ss
                .input_offset_m
                .iter()
                .map(|x| x / speed_m_per_s)
                .collect(),
            InputPattern::Single(_) => vec![0.0; ss.inputs()],
        }
    }
}

/// Steady-state phasors of the state and of the inputs at `freq_hz`.
pub fn state_response(
    ss: &StateSpace,
    pattern: &InputPattern,
    freq_hz: f64,
) -> (DVector<C64>, DVector<C64>) {
    let w = 2.0 * PI * freq_hz;
    let u = pattern.weights(ss, w);
    let nx = ss.states();
    let mut lhs: DMatrix<C64> = ss.a.map(|v| C64::new(-v, 0.0));
    for i in 0..nx {
        lhs[(i, i)] += C64::new(0.0, w);
    }
    let bu: DVector<C64> = ss.b.map(|v| C64::new(v, 0.0)) * &u;
    let x = lhs
        .lu()
        .solve(&bu)
        .unwrap_or_else(|| DVector::from_element(nx, C64::new(f64::NAN, f64::NAN)));
    (x, u)
}

/// Complex response of every output to a unit base displacement at `freq_hz`.
pub fn response(ss: &StateSpace, pattern: &InputPattern, freq_hz: f64) -> DVector<C64> {
    let w = 2.0 * PI * freq_hz;
    let jw = C64::new(0.0, w);
    let (x, u) = state_response(ss, pattern, freq_hz);
    let c = ss.c.map(|v| C64::new(v, 0.0));
    let d = ss.d.map(|v| C64::new(v, 0.0))
        + ss.d1.map(|v| jw * v)
        + ss.d2.map(|v| C64::new(-w * w * v, 0.0));
    c * x + d * u
}

/// Peak voltage and power of harvester `h` for base amplitude `amplitude_m`.
pub fn harvester_peak(
    ss: &StateSpace,
    h: usize,
    resp: &DVector<C64>,
    amplitude_m: f64,
) -> (f64, f64) {
    let v = resp[ss.voltage_index(h)].norm() * amplitude_m;
    (v, v * v / ss.load_resistance_ohm[h])
}

/// A local maximum of the harvested power over frequency.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Resonance {
    pub freq_hz: f64,
    pub power_w: f64,
    pub voltage_v: f64,
}

/// Every peak of harvester `h`'s power curve between `from_hz` and `to_hz`:
/// local maxima on a fine log grid, each refined by golden-section search
/// on the exact response. Peaks below `1e-4` of the highest are left out:
/// they are interference ripples between modes (a full car excited at one
/// wheel has one at 0.35 Hz, 4e-6 of its hop peak), not resonances.
pub fn resonances(
    ss: &StateSpace,
    pattern: &InputPattern,
    h: usize,
    amplitude_m: f64,
    from_hz: f64,
    to_hz: f64,
) -> Vec<Resonance> {
    let power = |f: f64| harvester_peak(ss, h, &response(ss, pattern, f), amplitude_m).1;
    let points = 2000;
    let grid: Vec<f64> = log_grid(from_hz, to_hz, points);
    let values: Vec<f64> = grid.iter().map(|&f| power(f)).collect();
    let mut found = Vec::new();
    for i in 1..points - 1 {
        if values[i] > values[i - 1] && values[i] >= values[i + 1] {
            let f = golden_max(&power, grid[i - 1], grid[i + 1]);
            let (voltage_v, power_w) =
                harvester_peak(ss, h, &response(ss, pattern, f), amplitude_m);
            found.push(Resonance {
                freq_hz: f,
                power_w,
                voltage_v,
            });
        }
    }
    let highest = found.iter().map(|r| r.power_w).fold(0.0, f64::max);
    found.retain(|r| r.power_w >= 1e-4 * highest);
    found
}

/// `points` frequencies from `from_hz` to `to_hz`, logarithmically spaced
/// when `from_hz > 0`, else linearly.
pub fn log_grid(from_hz: f64, to_hz: f64, points: usize) -> Vec<f64> {
    if points < 2 {
        return vec![from_hz];
    }
    let last = (points - 1) as f64;
    if from_hz > 0.0 {
        let ratio = (to_hz / from_hz).ln();
        (0..points)
            .map(|i| from_hz * (ratio * i as f64 / last).exp())
            .collect()
    } else {
        (0..points)
            .map(|i| from_hz + (to_hz - from_hz) * i as f64 / last)
            .collect()
    }
}

/// The maximiser of `f` on `[a, b]` by golden-section search (f unimodal there).
pub fn golden_max(f: &dyn Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut x1, mut x2) = (b - g * (b - a), a + g * (b - a));
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..60 {
        if (b - a).abs() < 1e-9 * b.abs().max(1.0) {
            break;
        }
        if f1 < f2 {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + g * (b - a);
            f2 = f(x2);
        } else {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - g * (b - a);
            f1 = f(x1);
        }
    }
    0.5 * (a + b)
}

/// A vibration mode from the eigenvalues of A.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mode {
    /// Undamped natural frequency |lambda| / 2 pi.
    pub natural_freq_hz: f64,
    /// Damped natural frequency Im(lambda) / 2 pi.
    pub damped_freq_hz: f64,
    pub damping_ratio: f64,
}

/// Oscillatory modes (complex eigenvalue pairs of A), by frequency.
pub fn modes(ss: &StateSpace) -> Vec<Mode> {
    let eig = ss.a.complex_eigenvalues();
    let mut modes: Vec<Mode> = eig
        .iter()
        .filter(|l| l.im > 1e-9 * l.norm().max(1.0))
        .map(|l| Mode {
            natural_freq_hz: l.norm() / (2.0 * PI),
            damped_freq_hz: l.im / (2.0 * PI),
            damping_ratio: -l.re / l.norm(),
        })
        .collect();
    modes.sort_by(|a, b| a.natural_freq_hz.total_cmp(&b.natural_freq_hz));
    modes
}

/// Undamped natural frequencies of the mechanics (M, K), ascending: the
/// eigen-analysis the thesis quotes (6.1 and 14.6 Hz for Table 3.1).
pub fn undamped_frequencies_hz(mass: &DMatrix<f64>, stiffness: &DMatrix<f64>) -> Vec<f64> {
    let Some(chol) = mass.clone().cholesky() else {
        return Vec::new();
    };
    let l_inv = chol
        .l()
        .try_inverse()
        .unwrap_or_else(|| DMatrix::zeros(mass.nrows(), mass.ncols()));
    let sym = &l_inv * stiffness * l_inv.transpose();
    let sym = (&sym + sym.transpose()) * 0.5;
    let mut f: Vec<f64> = sym
        .symmetric_eigen()
        .eigenvalues
        .iter()
        .map(|w2| w2.max(0.0).sqrt() / (2.0 * PI))
        .collect();
    f.sort_by(f64::total_cmp);
    f
}
