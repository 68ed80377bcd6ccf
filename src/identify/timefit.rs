//! The time-domain residual: the exactly discretised model (first-order
//! hold at the data rate, `model::discrete`) against the measured series.
//!
//! Each segment has its own unknown initial state `x0`. Its response
//! `C Phi^k x0` is linear in `x0`, so for given parameters `x0` is the
//! weighted least-squares solution (variable projection: the residual is
//! that of the best `x0`, and its finite-difference Jacobian is the
//! projected one).
//!
//! A base-acceleration input is integrated inside the model: the state is
//! augmented with base position and velocity, `z = [x; u; u']`,
//! `z' = [A x + B u; u'; a]`, `y = C x + D u + D1 u' + D2 a`. Their
//! initial values are two more linear unknowns of the same least-squares
//! problem (their free responses do not decay). For a displacement
//! input, `u'` and `u''` (tyre damper and base acceleration feedthrough)
//! are fourth-order central differences of the data. A suspension stage's
//! realisation takes the wheel acceleration itself (`stage`); a measured
//! wheel displacement is differentiated twice (the same differences).
//!
//! A realisation with several base inputs (a four-poster's joint fit,
//! `joint`) takes one displacement per wheel: its forced response is the
//! sum of each input's, the free response and the initial state shared.
//!
//! Owns the residual; the per-sample loops are `kernel`'s, the iteration
//! `lm`'s.

use super::kernel::{Fit, Inputs, Small};
use super::params::ParamSpace;
use super::validate::{Channel, Prepared};
use super::{BaseInput, Dataset};
use crate::model::{Discrete, Hold, StateSpace};
use nalgebra::{DMatrix, DVector};

pub struct TimeProblem<'a> {
    pub space: &'a ParamSpace,
    pub channels: &'a [Channel],
    pub segments: &'a [Prepared],
    /// Per channel: 1 / noise level.
    pub weights: Vec<f64>,
    /// Per segment, per model input: its inputs, compensated and
    /// differentiated once (several for a joint fit, `joint`).
    inputs: Vec<Vec<Inputs>>,
}

impl<'a> TimeProblem<'a> {
    pub fn new(
        space: &'a ParamSpace,
        channels: &'a [Channel],
        segments: &'a [Prepared],
        weights: Vec<f64>,
    ) -> TimeProblem<'a> {
        let kind = space.input_kind();
        let count = space.inputs();
        let inputs = (segments.iter())
            .map(|p| {
                super::joint::input_series(&p.source, count)
                    .into_iter()
                    .map(|u| segment_inputs(&p.source, u, kind))
                    .collect()
            })
            .collect();
        TimeProblem {
            space,
            channels,
            segments,
            weights,
            inputs,
        }
    }

    pub fn residual_len(&self) -> usize {
        self.segments
            .iter()
            .map(|p| p.channels.len() * p.source.samples())
            .sum()
    }

    /// Weighted residuals `w_c (y - y_model)`, segment by segment, channel
    /// by channel, each segment with its best initial state; `None` when
    /// the model cannot be built or diverges.
    pub fn residual(&self, theta: &DVector<f64>) -> Option<DVector<f64>> {
        let values: Vec<f64> = theta.iter().map(|t| t.exp()).collect();
        let model = self.space.model(&values).ok()?;
        let mut r = DVector::zeros(self.residual_len());
        let mut at = 0;
        for (p, inp) in self.segments.iter().zip(&self.inputs) {
            let len = p.channels.len() * p.source.samples();
            self.segment_residual(&model.ss, p, inp, &mut r.as_mut_slice()[at..at + len])?;
            at += len;
        }
        r.iter().all(|v| v.is_finite()).then_some(r)
    }

    fn segment_residual(
        &self,
        ss: &StateSpace,
        p: &Prepared,
        inp: &[Inputs],
        out: &mut [f64],
    ) -> Option<()> {
        let rows: Vec<usize> = p
            .channels
            .iter()
            .map(|(c, _)| self.channels[*c].output)
            .collect();
        let sel = select_outputs(ss, &rows);
        let eff = match (p.source.input_kind, self.space.input_kind()) {
            (BaseInput::Acceleration, BaseInput::Displacement) => augment(&sel),
            // A displacement into an acceleration realisation is
            // differentiated in `segment_inputs`.
            _ => sel,
        };
        let disc = Discrete::new(&eff, p.source.rate_hz, Hold::First);
        let weights: Vec<f64> = p.channels.iter().map(|(c, _)| self.weights[*c]).collect();
        let measured: Vec<&[f64]> = p.channels.iter().map(|(_, y)| y.as_slice()).collect();
        let fit = SegmentFit {
            disc: &disc,
            d: &eff.d,
            inputs: inp,
            measured: &measured,
            weights: &weights,
        };
        // Exact sizes for the shipped layouts; larger ones padded. A
        // quarter car has far fewer than 16 states; a full car with coil
        // inductance has 18 (7 coordinates, their velocities, 4 currents).
        macro_rules! fixed {
            ($($n:literal)*; $($m:literal => $pad:literal)*) => {
                match disc.states() {
                    $($n => fit.run::<$n>(out),)*
                    $($m => fit.run::<$pad>(out),)*
                    _ => None,
                }
            };
        }
        fixed!(1 2 3 4 5 6 7 8 9 10; 11 => 12 12 => 12 13 => 16 14 => 16 15 => 16 16 => 16 17 => 18 18 => 18)
    }
}

/// One segment's residual at one parameter vector.
struct SegmentFit<'s> {
    disc: &'s Discrete,
    /// Continuous-time feedthrough of the realisation.
    d: &'s DMatrix<f64>,
    /// One per model input (the forced response is their superposition).
    inputs: &'s [Inputs],
    measured: &'s [&'s [f64]],
    weights: &'s [f64],
}

impl SegmentFit<'_> {
    fn run<const N: usize>(&self, out: &mut [f64]) -> Option<()> {
        let len = self.inputs[0].u.len();
        if self.inputs.iter().any(|i| i.u.len() != len) {
            return None;
        }
        let small = Small::<N>::new(self.disc, self.d);
        let mut forced = vec![0.0; out.len()];
        small.forced(&self.inputs[0], &mut forced);
        if self.inputs.len() > 1 {
            let mut more = vec![0.0; out.len()];
            for (j, inp) in self.inputs.iter().enumerate().skip(1) {
                Small::<N>::for_input(self.disc, self.d, j).forced(inp, &mut more);
                forced.iter_mut().zip(&more).for_each(|(f, m)| *f += m);
            }
        }
        let fit = Fit {
            measured: self.measured,
            weights: self.weights,
            forced: &forced,
        };
        let samples = self.inputs[0].u.len();
        let horizon = decay_horizon(&self.disc.phi, samples);
        let h = small.horner(&fit, horizon);
        let n = self.disc.states();
        let x0 = initial_state(self.disc, self.weights, samples, &h[..n])?;
        small.residual(&fit, x0.as_slice(), horizon, out);
        Some(())
    }
}

/// Samples after which the free response is below rounding: the first
/// power of two `K` with `|Phi^K| <= 1e-24` (infinity norm), else
/// `samples` (an unstable or slowly decaying `Phi`, e.g. the undamped
/// base states of an acceleration input). Past it, every free response
/// `C Phi^k x0` and every term of the initial-state right-hand side is at
/// most `1e-24` of its bound at `k = 0` times the transient growth of a
/// stable `Phi`: far below a double's resolution of the data. On a long
/// record this skips the tail of two of the three passes.
fn decay_horizon(phi: &DMatrix<f64>, samples: usize) -> usize {
    let mut pow = phi.clone();
    let mut k = 1;
    while k < samples {
        let norm = pow.row_iter().map(|r| r.abs().sum()).fold(0.0, f64::max);
        if !norm.is_finite() {
            return samples;
        }
        if norm <= 1e-24 {
            return k;
        }
        pow = &pow * &pow;
        k *= 2;
    }
    samples
}

/// The inputs as the realisation sees them (module docs): `input` is one
/// of `d`'s base motions (`d.input`, or another wheel's in a joint fit).
fn segment_inputs(d: &Dataset, input: &[f64], kind: BaseInput) -> Inputs {
    if (d.input_kind, kind) == (BaseInput::Displacement, BaseInput::Acceleration) {
        // A stage driven by a measured wheel displacement: its realisation
        // takes the acceleration, the second difference of the data. (A
        // realisation driven by the piecewise-linear displacement itself
        // would see the wheel velocity jump at every sample, and the fast
        // coil circuit follow the jumps.)
        let u = derivative(&derivative(input, d.rate_hz), d.rate_hz);
        let uc = interpolation_compensated(&u);
        let zeros = vec![0.0; u.len()];
        return Inputs {
            u,
            uc,
            v: zeros.clone(),
            a: zeros,
        };
    }
    let u = input.to_vec();
    let uc = interpolation_compensated(&u);
    let (v, a) = match d.input_kind {
        BaseInput::Displacement => {
            let v = derivative(&u, d.rate_hz);
            let a = derivative(&v, d.rate_hz);
            (v, a)
        }
        BaseInput::Acceleration => (vec![0.0; u.len()], vec![0.0; u.len()]),
    };
    Inputs { u, uc, v, a }
}

/// The realisation with only `rows` of the outputs.
pub fn select_outputs(ss: &StateSpace, rows: &[usize]) -> StateSpace {
    let pick = |m: &DMatrix<f64>| m.select_rows(rows.iter());
    StateSpace {
        c: pick(&ss.c),
        d: pick(&ss.d),
        d1: pick(&ss.d1),
        d2: pick(&ss.d2),
        outputs: rows.iter().map(|&r| ss.outputs[r].clone()).collect(),
        ..ss.clone()
    }
}

/// Base acceleration in, base position and velocity as two more states
/// (module docs). One base input.
pub fn augment(ss: &StateSpace) -> StateSpace {
    let (n, p) = (ss.states(), ss.c.nrows());
    let mut a = DMatrix::zeros(n + 2, n + 2);
    a.view_mut((0, 0), (n, n)).copy_from(&ss.a);
    a.view_mut((0, n), (n, 1)).copy_from(&ss.b.column(0));
    a[(n, n + 1)] = 1.0;
    let mut b = DMatrix::zeros(n + 2, 1);
    b[(n + 1, 0)] = 1.0;
    let mut c = DMatrix::zeros(p, n + 2);
    c.view_mut((0, 0), (p, n)).copy_from(&ss.c);
    c.view_mut((0, n), (p, 1)).copy_from(&ss.d.column(0));
    c.view_mut((0, n + 1), (p, 1)).copy_from(&ss.d1.column(0));
    StateSpace {
        a,
        b,
        c,
        d: ss.d2.columns(0, 1).into_owned(),
        d1: DMatrix::zeros(p, 1),
        d2: DMatrix::zeros(p, 1),
        ..ss.clone()
    }
}

/// Weighted least-squares initial state `x0` of the realisation `disc`:
/// the normal equations `G x0 = h` with `G = sum_k (Phi^T)^k C^T W^2 C
/// Phi^k` (summed by doubling, O(n^3 log N)) and `h = sum_k (Phi^T)^k C^T
/// W^2 r_k` of the forced residual `r` (`Small::horner`, O(n^2 N)).
fn initial_state(
    disc: &Discrete,
    weights: &[f64],
    samples: usize,
    h: &[f64],
) -> Option<DVector<f64>> {
    let (p, n) = (disc.c.nrows(), disc.states());
    let cw = DMatrix::from_fn(p, n, |i, j| disc.c[(i, j)] * weights[i]);
    let g = gramian(&disc.phi, &cw.tr_mul(&cw), samples);
    solve_scaled(g, DVector::from_column_slice(h))
}

/// `sum_{k < count} (Phi^T)^k Q Phi^k` by binary doubling.
fn gramian(phi: &DMatrix<f64>, q: &DMatrix<f64>, count: usize) -> DMatrix<f64> {
    let n = phi.nrows();
    // A block of 2^j terms: its sum S_j and Phi^(2^j).
    let (mut block_sum, mut block_pow) = (q.clone(), phi.clone());
    // The terms done so far: their sum and Phi^done.
    let (mut total, mut total_pow) = (DMatrix::zeros(n, n), DMatrix::identity(n, n));
    let mut rest = count;
    while rest > 0 {
        if rest & 1 == 1 {
            // Terms done .. done + 2^j: (Phi^done)^T S_j Phi^done.
            total += total_pow.tr_mul(&block_sum) * &total_pow;
            total_pow = &block_pow * &total_pow;
        }
        rest >>= 1;
        if rest > 0 {
            block_sum = &block_sum + block_pow.tr_mul(&block_sum) * &block_pow;
            block_pow = &block_pow * &block_pow;
        }
    }
    total
}

/// Solve the normal equations `g x = h` with Jacobi scaling and a
/// pseudo-inverse (states the outputs cannot see get 0).
fn solve_scaled(g: DMatrix<f64>, h: DVector<f64>) -> Option<DVector<f64>> {
    let n = g.nrows();
    let s: Vec<f64> = (0..n)
        .map(|i| {
            if g[(i, i)] > 0.0 {
                1.0 / g[(i, i)].sqrt()
            } else {
                0.0
            }
        })
        .collect();
    let gs = DMatrix::from_fn(n, n, |i, j| g[(i, j)] * s[i] * s[j]);
    let hs = DVector::from_fn(n, |i, _| h[i] * s[i]);
    let y = gs.svd(true, true).solve(&hs, 1e-12).ok()?;
    Some(DVector::from_fn(n, |i, _| y[i] * s[i]))
}

/// Input samples pre-compensated for the linear interpolation of the
/// first-order hold: the interpolant of samples of a band-limited signal
/// has the signal's spectrum times `sinc^2(w h / 2) = 1 - (w h)^2 / 12 +
/// ...` (at 14 Hz and 2 kHz, 1.6e-4: a bias the fit sees at 1 % noise).
/// Subtracting a twelfth of the second difference multiplies by
/// `1 + (w h)^2 / 12 + ...`, leaving an error of order `(w h)^4`.
pub fn interpolation_compensated(u: &[f64]) -> Vec<f64> {
    let mut out = u.to_vec();
    for k in 1..u.len().saturating_sub(1) {
        out[k] -= (u[k + 1] - 2.0 * u[k] + u[k - 1]) / 12.0;
    }
    out
}

/// Fourth-order central difference (second order at the ends).
pub fn derivative(x: &[f64], rate_hz: f64) -> Vec<f64> {
    let n = x.len();
    let mut d = vec![0.0; n];
    if n < 2 {
        return d;
    }
    for k in 0..n {
        d[k] = if k >= 2 && k + 2 < n {
            (x[k - 2] - 8.0 * x[k - 1] + 8.0 * x[k + 1] - x[k + 2]) / 12.0
        } else if k >= 1 && k + 1 < n {
            (x[k + 1] - x[k - 1]) / 2.0
        } else if k == 0 {
            x[1] - x[0]
        } else {
            x[n - 1] - x[n - 2]
        } * rate_hz;
    }
    d
}
