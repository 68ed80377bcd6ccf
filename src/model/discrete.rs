//! Exact discretisation and time-domain simulation.
//!
//! With the input piecewise linear between samples (first-order hold), the
//! state at the next sample is exactly
//! `x[k+1] = Phi x[k] + (G0 - G1) u[k] + G1 u[k+1]`, where `Phi`, `G0` and
//! `G1` come from one matrix exponential of the block matrix
//! `[[A h, B h, 0], [0, 0, I], [0, 0, 0]]` (Franklin, Powell & Workman,
//! Digital Control, section 6.3). Shifting the state, `xi = x - G1 u`,
//! gives a plain recurrence `xi[k+1] = Phi xi[k] + Bd u[k]` whose outputs
//! are `y = C xi + (D + C G1) u + D1 u' + D2 u''`. Zero-order hold drops
//! `G1`. The simulated samples are then exact for the sampled input, at any
//! rate, with no integration error to tune.
//!
//! Speed: inputs and outputs are whole blocks, so `Bd U` and `C Xi` are
//! matrix products; only the recurrence is a loop, specialised for the
//! state sizes of the shipped layouts. This module must not know about rigs
//! or files.

use super::state_space::StateSpace;
use nalgebra::{DMatrix, DVector};

/// How the input behaves between samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hold {
    /// Linear between samples (exact for sampled smooth signals).
    First,
    /// Constant between samples (delays the input by half a sample).
    Zero,
}

/// A discretised rig at one sample rate.
#[derive(Clone, Debug)]
pub struct Discrete {
    pub dt_s: f64,
    pub hold: Hold,
    pub phi: DMatrix<f64>,
    /// Input matrix of the shifted recurrence.
    pub bd: DMatrix<f64>,
    /// `G1`: state shift, `x = xi + G1 u` (zero for zero-order hold).
    pub g1: DMatrix<f64>,
    pub c: DMatrix<f64>,
    /// `D + C G1`.
    pub d: DMatrix<f64>,
    pub d1: DMatrix<f64>,
    pub d2: DMatrix<f64>,
}

impl Discrete {
    pub fn new(ss: &StateSpace, rate_hz: f64, hold: Hold) -> Discrete {
        let h = 1.0 / rate_hz;
        let (n, m) = (ss.states(), ss.inputs());
        let mut big = DMatrix::zeros(n + 2 * m, n + 2 * m);
        big.view_mut((0, 0), (n, n)).copy_from(&(&ss.a * h));
        big.view_mut((0, n), (n, m)).copy_from(&(&ss.b * h));
        big.view_mut((n, n + m), (m, m)).fill_with_identity();
        let e = big.exp();
        let phi = e.view((0, 0), (n, n)).into_owned();
        let g0 = e.view((0, n), (n, m)).into_owned();
        let g1 = match hold {
            Hold::First => e.view((0, n + m), (n, m)).into_owned(),
            Hold::Zero => DMatrix::zeros(n, m),
        };
        // x[k+1] = Phi x + (G0 - G1) u[k] + G1 u[k+1]; xi = x - G1 u.
        let bd = &phi * &g1 + &g0 - &g1;
        let d = &ss.d + &ss.c * &g1;
        Discrete {
            dt_s: h,
            hold,
            phi,
            bd,
            g1,
            c: ss.c.clone(),
            d,
            d1: ss.d1.clone(),
            d2: ss.d2.clone(),
        }
    }

    pub fn states(&self) -> usize {
        self.phi.nrows()
    }
}

/// Sampled base inputs for a block: one row per model input, one column
/// per sample. `velocity` and `acceleration` feed the output feedthrough
/// (tyre damper, base acceleration); they may be zero-sized when the model
/// has no such terms in use, but are normally given.
#[derive(Clone, Debug, PartialEq)]
pub struct InputBlock {
    pub displacement: DMatrix<f64>,
    pub velocity: DMatrix<f64>,
    pub acceleration: DMatrix<f64>,
}

impl InputBlock {
    pub fn samples(&self) -> usize {
        self.displacement.ncols()
    }
}

/// A running simulation: the discretised rig and its state.
#[derive(Clone, Debug)]
pub struct Simulator {
    pub disc: Discrete,
    /// Shifted state `xi`.
    xi: DVector<f64>,
    /// Whether `xi` still needs the first input to be shifted.
    fresh: Option<DVector<f64>>,
}

impl Simulator {
    /// Start at rest (`x = 0`).
    pub fn new(disc: Discrete) -> Simulator {
        let n = disc.states();
        Simulator::with_state(disc, DVector::zeros(n))
    }

    /// Start from state `x0` (in the realisation of `StateSpace`).
    pub fn with_state(disc: Discrete, x0: DVector<f64>) -> Simulator {
        let n = disc.states();
        Simulator {
            disc,
            xi: DVector::zeros(n),
            fresh: Some(x0),
        }
    }

    /// Simulate one block; returns outputs (one row per output, one column
    /// per sample). Blocks may be any length and continue each other.
    pub fn run(&mut self, input: &InputBlock) -> DMatrix<f64> {
        let t = input.samples();
        if t == 0 {
            return DMatrix::zeros(self.disc.c.nrows(), 0);
        }
        if let Some(x0) = self.fresh.take() {
            self.xi = x0 - &self.disc.g1 * input.displacement.column(0);
        }
        let mut states = &self.disc.bd * &input.displacement;
        recur(&self.disc.phi, &mut self.xi, states.as_mut_slice());
        let mut y = &self.disc.c * &states;
        y.gemm(1.0, &self.disc.d, &input.displacement, 1.0);
        if input.velocity.ncols() == t {
            y.gemm(1.0, &self.disc.d1, &input.velocity, 1.0);
        }
        if input.acceleration.ncols() == t {
            y.gemm(1.0, &self.disc.d2, &input.acceleration, 1.0);
        }
        y
    }

    /// The current (unshifted) state is `xi + G1 u` at the next input; the
    /// shifted state is exposed for checks and warm starts.
    pub fn shifted_state(&self) -> &DVector<f64> {
        &self.xi
    }
}

/// `w` holds `Bd u[k]` for each sample (column-major, `n` per column). On
/// return column k holds `xi[k]` and `xi` is the state after the block.
fn recur(phi: &DMatrix<f64>, xi: &mut DVector<f64>, w: &mut [f64]) {
    macro_rules! fixed {
        ($($n:literal)*) => {
            match phi.nrows() {
                $($n => recur_fixed::<$n>(phi, xi, w),)*
                _ => recur_dyn(phi, xi, w),
            }
        };
    }
    fixed!(2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18);
}

fn recur_fixed<const N: usize>(phi: &DMatrix<f64>, xi: &mut DVector<f64>, w: &mut [f64]) {
    let mut p = [[0.0; N]; N];
    for (i, row) in p.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = phi[(i, j)];
        }
    }
    let mut x = [0.0; N];
    x.copy_from_slice(xi.as_slice());
    for col in w.chunks_exact_mut(N) {
        let mut next = [0.0; N];
        for i in 0..N {
            let mut s = col[i];
            for j in 0..N {
                s += p[i][j] * x[j];
            }
            next[i] = s;
        }
        col.copy_from_slice(&x);
        x = next;
    }
    xi.as_mut_slice().copy_from_slice(&x);
}

fn recur_dyn(phi: &DMatrix<f64>, xi: &mut DVector<f64>, w: &mut [f64]) {
    let n = phi.nrows();
    let mut next = DVector::zeros(n);
    for col in w.chunks_exact_mut(n) {
        next.copy_from_slice(col);
        next.gemv(1.0, phi, xi, 1.0);
        col.copy_from_slice(xi.as_slice());
        std::mem::swap(xi, &mut next);
    }
}
