//! The time-domain residual: the exactly discretised model (first-order
//! hold at the data rate, `model::discrete`) against the measured series.
//!
//! Each segment has its own unknown initial state `x0`. Its response
//! `C Phi^k x0` is linear in `x0`, so for given parameters `x0` is the
//! weighted least-squares solution (variable projection: the residual is
//! that of the best `x0`, and its finite-difference Jacobian is the
//! projected one). The free response decays, so `C Phi^k` is computed
//! only until every column has fallen below 1e-12 of its peak.
//!
//! A base-acceleration input is integrated inside the model: the state is
//! augmented with base position and velocity, `z = [x; u; u']`,
//! `z' = [A x + B u; u'; a]`, `y = C x + D u + D1 u' + D2 a`. Their
//! initial values are two more linear unknowns whose free responses do not
//! decay; starting the augmented system on its particular solution gives
//! them in closed form (a constant base offset: `x = -A^-1 B`; a constant
//! base velocity: `x = alpha + beta t` with `beta = -A^-1 B`,
//! `alpha = A^-1 beta`), which spans the same space. For a displacement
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
        let rows: Vec<usize> = p.channels.iter().map(|(c, _)| self.channels[*c].output).collect();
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
        let basis = FreeBasis::new(&disc, &sel, kind, p.source.samples(), p.source.rate_hz)?;
        let weights: Vec<f64> = p.channels.iter().map(|(c, _)| self.weights[*c]).collect();
        let measured: Vec<&[f64]> = p.channels.iter().map(|(_, y)| y.as_slice()).collect();
        let x0 = basis.solve(&forced, &measured, &weights)?;
        let predicted = (0..rows.len())
            .map(|c| {
                let mut y: Vec<f64> = forced.row(c).iter().copied().collect();
                basis.add(c, &x0, &mut y);
                y
            })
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

/// Free responses of the initial state at the outputs: `C Phi^k` for the
/// first `steps` samples (decaying), and for an acceleration input two
/// affine columns over the whole record.
struct FreeBasis {
    p: usize,
    nx: usize,
    steps: usize,
    /// Block k (columns k nx .. (k+1) nx) is `C Phi^k` restricted to x.
    decaying: DMatrix<f64>,
    /// Per output: (offset column, velocity column) as `a + b t`:
    /// [(a_p0, a_v0, b_v0)].
    affine: Option<Vec<(f64, f64, f64)>>,
    dt_s: f64,
}

impl FreeBasis {
    fn new(
        disc: &Discrete,
        sel: &StateSpace,
        kind: BaseInput,
        samples: usize,
        rate_hz: f64,
    ) -> Option<FreeBasis> {
        let nx = sel.states();
        let p = sel.c.nrows();
        let phi = disc.phi.view((0, 0), (nx, nx)).into_owned();
        let cx = disc.c.columns(0, nx).into_owned();
        let mut blocks: Vec<f64> = Vec::new();
        let mut pk = cx;
        let mut peak = vec![0.0f64; nx];
        let mut steps = 0;
        while steps < samples {
            let mut alive = false;
            for j in 0..nx {
                let norm = pk.column(j).amax();
                peak[j] = peak[j].max(norm);
                alive |= norm > 1e-12 * peak[j];
            }
            blocks.extend_from_slice(pk.as_slice());
            steps += 1;
            if !alive {
                break;
            }
            pk = &pk * &phi;
        }
        let decaying = DMatrix::from_vec(p, nx * steps, blocks);
        let affine = match kind {
            BaseInput::Displacement => None,
            BaseInput::Acceleration => Some(affine_columns(sel)?),
        };
        Some(FreeBasis {
            p,
            nx,
            steps,
            decaying,
            affine,
            dt_s: 1.0 / rate_hz,
        })
    }

    fn columns(&self) -> usize {
        self.nx + if self.affine.is_some() { 2 } else { 0 }
    }

    /// Row of output `c` at sample `k` over the unknowns.
    fn row(&self, c: usize, k: usize, out: &mut [f64]) {
        for (j, o) in out.iter_mut().enumerate().take(self.nx) {
            *o = if k < self.steps {
                self.decaying[(c, k * self.nx + j)]
            } else {
                0.0
            };
        }
        if let Some(aff) = &self.affine {
            let (a_p0, a_v0, b_v0) = aff[c];
            out[self.nx] = a_p0;
            out[self.nx + 1] = a_v0 + b_v0 * k as f64 * self.dt_s;
        }
    }

    /// Weighted least-squares initial state for `measured - forced`.
    fn solve(
        &self,
        forced: &DMatrix<f64>,
        measured: &[&[f64]],
        weights: &[f64],
    ) -> Option<DVector<f64>> {
        let n = self.columns();
        let mut g = DMatrix::zeros(n, n);
        let mut h = DVector::zeros(n);
        let mut row = vec![0.0; n];
        let samples = forced.ncols();
        let last = if self.affine.is_some() { samples } else { self.steps.min(samples) };
        for c in 0..self.p {
            let w2 = weights[c] * weights[c];
            for k in 0..last {
                self.row(c, k, &mut row);
                let r = measured[c][k] - forced[(c, k)];
                for i in 0..n {
                    h[i] += w2 * row[i] * r;
                    for j in 0..=i {
                        g[(i, j)] += w2 * row[i] * row[j];
                    }
                }
            }
        }
        for i in 0..n {
            for j in 0..i {
                g[(j, i)] = g[(i, j)];
            }
        }
        solve_scaled(g, h)
    }

    /// `y += (free response of x0)` for output `c`.
    fn add(&self, c: usize, x0: &DVector<f64>, y: &mut [f64]) {
        let n = self.columns();
        let mut row = vec![0.0; n];
        let last = if self.affine.is_some() { y.len() } else { self.steps.min(y.len()) };
        for (k, v) in y.iter_mut().enumerate().take(last) {
            self.row(c, k, &mut row);
            *v += row.iter().zip(x0.iter()).map(|(a, b)| a * b).sum::<f64>();
        }
    }
}

/// Outputs of the particular solutions for a unit base offset and a unit
/// base velocity: (offset response, velocity response at t=0, its slope).
fn affine_columns(sel: &StateSpace) -> Option<Vec<(f64, f64, f64)>> {
    let lu = sel.a.clone().lu();
    let beta = -lu.solve(&sel.b.column(0).into_owned())?;
    let alpha = lu.solve(&beta)?;
    Some(
        (0..sel.c.nrows())
            .map(|c| {
                let row = sel.c.row(c);
                let d = sel.d[(c, 0)];
                let d1 = sel.d1[(c, 0)];
                let offset = (row * &beta)[0] + d;
                let at_zero = (row * &alpha)[0] + d1;
                let slope = (row * &beta)[0] + d;
                (offset, at_zero, slope)
            })
            .collect(),
    )
}

/// Solve the normal equations `g x = h` with Jacobi scaling and a
/// pseudo-inverse (states the outputs cannot see get 0).
fn solve_scaled(g: DMatrix<f64>, h: DVector<f64>) -> Option<DVector<f64>> {
    let n = g.nrows();
    let s: Vec<f64> = (0..n)
        .map(|i| if g[(i, i)] > 0.0 { 1.0 / g[(i, i)].sqrt() } else { 0.0 })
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
