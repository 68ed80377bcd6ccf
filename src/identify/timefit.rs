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
//! are fourth-order central differences of the data.
//!
//! Owns the residual; the iteration is `lm`'s.

use super::BaseInput;
use super::params::ParamSpace;
use super::validate::{Channel, Prepared};
use crate::model::{Discrete, Hold, InputBlock, Simulator, StateSpace};
use nalgebra::{DMatrix, DVector};

pub struct TimeProblem<'a> {
    pub space: &'a ParamSpace,
    pub channels: &'a [Channel],
    pub segments: &'a [Prepared],
    /// Per channel: 1 / noise level.
    pub weights: Vec<f64>,
    derivatives: Vec<(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>)>,
}

/// The model's prediction of one segment.
pub struct SegmentFit {
    /// Per channel of the segment (same order).
    pub predicted: Vec<Vec<f64>>,
}

impl<'a> TimeProblem<'a> {
    pub fn new(
        space: &'a ParamSpace,
        channels: &'a [Channel],
        segments: &'a [Prepared],
        weights: Vec<f64>,
    ) -> TimeProblem<'a> {
        let derivatives = segments
            .iter()
            .map(|p| {
                let d = &p.source;
                let u = DMatrix::from_row_slice(1, d.input.len(), &d.input);
                match d.input_kind {
                    BaseInput::Displacement => {
                        let v = derivative(&d.input, d.rate_hz);
                        let a = derivative(&v, d.rate_hz);
                        let row = |x: Vec<f64>| DMatrix::from_row_slice(1, x.len(), &x);
                        (u, row(v), row(a))
                    }
                    BaseInput::Acceleration => (u, DMatrix::zeros(1, 0), DMatrix::zeros(1, 0)),
                }
            })
            .collect();
        TimeProblem {
            space,
            channels,
            segments,
            weights,
            derivatives,
        }
    }

    pub fn residual_len(&self) -> usize {
        self.segments
            .iter()
            .map(|p| p.channels.len() * p.source.samples())
            .sum()
    }

    /// Weighted residuals `w_c (y - y_model)`, segment by segment, channel
    /// by channel; `None` when the model cannot be built or diverges.
    pub fn residual(&self, theta: &DVector<f64>) -> Option<DVector<f64>> {
        let fits = self.predict(theta)?;
        let mut r = Vec::with_capacity(self.residual_len());
        for (p, fit) in self.segments.iter().zip(&fits) {
            for ((c, y), yhat) in p.channels.iter().zip(&fit.predicted) {
                let w = self.weights[*c];
                r.extend(y.iter().zip(yhat).map(|(a, b)| w * (a - b)));
            }
        }
        let r = DVector::from_vec(r);
        r.iter().all(|v| v.is_finite()).then_some(r)
    }

    /// Simulate every segment with its best initial state.
    pub fn predict(&self, theta: &DVector<f64>) -> Option<Vec<SegmentFit>> {
        let values: Vec<f64> = theta.iter().map(|t| t.exp()).collect();
        let model = self.space.model(&values).ok()?;
        self.segments
            .iter()
            .zip(&self.derivatives)
            .map(|(p, derivs)| self.predict_segment(&model.ss, p, derivs))
            .collect()
    }

    fn predict_segment(
        &self,
        ss: &StateSpace,
        p: &Prepared,
        (u, v, a): &(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>),
    ) -> Option<SegmentFit> {
        let rows: Vec<usize> = p
            .channels
            .iter()
            .map(|(c, _)| self.channels[*c].output)
            .collect();
        let sel = select_outputs(ss, &rows);
        let kind = p.source.input_kind;
        let eff = match kind {
            BaseInput::Displacement => sel.clone(),
            BaseInput::Acceleration => augment(&sel),
        };
        let disc = Discrete::new(&eff, p.source.rate_hz, Hold::First);
        let compensated = interpolation_compensated(u);
        let block = InputBlock {
            displacement: compensated.clone(),
            velocity: v.clone(),
            acceleration: a.clone(),
        };
        let mut forced = Simulator::new(disc.clone()).run(&block);
        // The feedthrough sees the sample itself, not the compensated one.
        forced.gemm(1.0, &eff.d, &(u - &compensated), 1.0);
        let weights: Vec<f64> = p.channels.iter().map(|(c, _)| self.weights[*c]).collect();
        let measured: Vec<&[f64]> = p.channels.iter().map(|(_, y)| y.as_slice()).collect();
        let x0 = initial_state(&disc, &forced, &measured, &weights)?;
        add_free_response(&disc, &x0, &mut forced);
        let predicted = (0..rows.len())
            .map(|c| forced.row(c).iter().copied().collect())
            .collect();
        Some(SegmentFit { predicted })
    }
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

/// Weighted least-squares initial state `x0` of the realisation `disc`
/// for the residual `measured - forced`: the normal equations
/// `G x0 = h` with `G = sum_k (Phi^T)^k C^T W^2 C Phi^k` (summed by
/// doubling, O(n^3 log N)) and `h = sum_k (Phi^T)^k C^T W^2 r_k` (Horner,
/// backwards from the last sample, O(n^2 N)).
fn initial_state(
    disc: &Discrete,
    forced: &DMatrix<f64>,
    measured: &[&[f64]],
    weights: &[f64],
) -> Option<DVector<f64>> {
    let (p, n, samples) = (disc.c.nrows(), disc.states(), forced.ncols());
    let cw = DMatrix::from_fn(p, n, |i, j| disc.c[(i, j)] * weights[i]);
    let g = gramian(&disc.phi, &cw.tr_mul(&cw), samples);
    // ct[j p + c] = C[c, j] w_c^2, so g_k = C^T W^2 r_k is a dot per j.
    let ct: Vec<f64> = (0..n * p)
        .map(|idx| {
            let (j, c) = (idx / p, idx % p);
            disc.c[(c, j)] * weights[c] * weights[c]
        })
        .collect();
    let mut h = vec![0.0; n];
    macro_rules! fixed {
        ($($n:literal)*) => {
            match n {
                $($n if p <= 8 => horner::<$n>(&disc.phi, &ct, forced, measured, &mut h),)*
                _ => horner_dyn(&disc.phi, &ct, forced, measured, &mut h),
            }
        };
    }
    fixed!(2 3 4 5 6 7 8 9 10);
    solve_scaled(g, DVector::from_vec(h))
}

/// `h = sum_k (Phi^T)^k g_k`, `g_k = ct r_k`, backwards (Horner), for
/// `N` states and at most 8 outputs.
fn horner<const N: usize>(
    phi: &DMatrix<f64>,
    ct: &[f64],
    forced: &DMatrix<f64>,
    measured: &[&[f64]],
    h: &mut [f64],
) {
    let p = measured.len();
    // pt[j][i] = Phi[i, j].
    let mut pt = [[0.0; N]; N];
    for (j, row) in pt.iter_mut().enumerate() {
        for (i, v) in row.iter_mut().enumerate() {
            *v = phi[(i, j)];
        }
    }
    let mut s = [0.0; N];
    let mut r = [0.0; 8];
    for k in (0..forced.ncols()).rev() {
        for c in 0..p {
            r[c] = measured[c][k] - forced[(c, k)];
        }
        let mut next = [0.0; N];
        for j in 0..N {
            let mut v = 0.0;
            for i in 0..N {
                v += pt[j][i] * s[i];
            }
            for c in 0..p {
                v += ct[j * p + c] * r[c];
            }
            next[j] = v;
        }
        s = next;
    }
    h.copy_from_slice(&s);
}

/// [`horner`] for any state count (and more than 8 outputs).
fn horner_dyn(
    phi: &DMatrix<f64>,
    ct: &[f64],
    forced: &DMatrix<f64>,
    measured: &[&[f64]],
    h: &mut [f64],
) {
    let (n, p) = (phi.nrows(), measured.len());
    let phi = phi.as_slice();
    let (mut s, mut next) = (vec![0.0; n], vec![0.0; n]);
    let mut r = vec![0.0; p];
    for k in (0..forced.ncols()).rev() {
        for c in 0..p {
            r[c] = measured[c][k] - forced[(c, k)];
        }
        for j in 0..n {
            // (Phi^T s)_j = sum_i Phi[i, j] s_i; Phi is column-major.
            let col = &phi[j * n..(j + 1) * n];
            let mut v: f64 = col.iter().zip(&s).map(|(a, b)| a * b).sum();
            let crow = &ct[j * p..(j + 1) * p];
            v += crow.iter().zip(&r).map(|(a, b)| a * b).sum::<f64>();
            next[j] = v;
        }
        std::mem::swap(&mut s, &mut next);
    }
    h.copy_from_slice(&s);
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

/// `y_k += C Phi^k x0` for every output row of `y`.
fn add_free_response(disc: &Discrete, x0: &DVector<f64>, y: &mut DMatrix<f64>) {
    macro_rules! fixed {
        ($($n:literal)*) => {
            match disc.states() {
                $($n => free_fixed::<$n>(disc, x0, y),)*
                _ => free_dyn(disc, x0, y),
            }
        };
    }
    fixed!(2 3 4 5 6 7 8 9 10);
}

fn free_fixed<const N: usize>(disc: &Discrete, x0: &DVector<f64>, y: &mut DMatrix<f64>) {
    let p = disc.c.nrows();
    let mut phi = [[0.0; N]; N];
    for (i, row) in phi.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = disc.phi[(i, j)];
        }
    }
    let mut z = [0.0; N];
    z.copy_from_slice(x0.as_slice());
    let rows: Vec<[f64; N]> = (0..p)
        .map(|r| std::array::from_fn(|j| disc.c[(r, j)]))
        .collect();
    for k in 0..y.ncols() {
        for (r, c) in rows.iter().enumerate() {
            let mut v = 0.0;
            for j in 0..N {
                v += c[j] * z[j];
            }
            y[(r, k)] += v;
        }
        let mut next = [0.0; N];
        for i in 0..N {
            for j in 0..N {
                next[i] += phi[i][j] * z[j];
            }
        }
        z = next;
    }
}

fn free_dyn(disc: &Discrete, x0: &DVector<f64>, y: &mut DMatrix<f64>) {
    let (p, n) = (disc.c.nrows(), disc.states());
    let phi = disc.phi.as_slice();
    let c = disc.c.as_slice();
    let (mut z, mut next) = (x0.as_slice().to_vec(), vec![0.0; n]);
    for k in 0..y.ncols() {
        for (row, v) in y.column_mut(k).iter_mut().enumerate() {
            *v += (0..n).map(|j| c[j * p + row] * z[j]).sum::<f64>();
        }
        next.fill(0.0);
        for (j, zj) in z.iter().enumerate() {
            for (i, nv) in next.iter_mut().enumerate() {
                *nv += phi[j * n + i] * zj;
            }
        }
        std::mem::swap(&mut z, &mut next);
    }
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
pub fn interpolation_compensated(u: &DMatrix<f64>) -> DMatrix<f64> {
    let n = u.ncols();
    let mut out = u.clone();
    for k in 1..n.saturating_sub(1) {
        out[(0, k)] -= (u[(0, k + 1)] - 2.0 * u[(0, k)] + u[(0, k - 1)]) / 12.0;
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
