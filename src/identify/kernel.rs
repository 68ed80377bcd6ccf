//! The per-sample loops of the time-domain residual, for a state count
//! fixed at compile time.
//!
//! One residual is three passes over the samples: the forced response
//! from rest (forwards), the right-hand side of the initial-state normal
//! equations (Horner, backwards over the forced residual), and the
//! weighted residual with the free response of the solved initial state
//! (forwards, written straight into the result). Nothing per sample is
//! allocated or stored besides the forced outputs: the states live in
//! registers, which is where the time goes (each step depends on the
//! last, so the loops are latency-bound and small fixed arrays let the
//! compiler keep the whole recurrence unrolled).
//!
//! Owns the loops only; the realisation and the initial-state solve are
//! `timefit`'s.

use crate::model::Discrete;
use nalgebra::DMatrix;

/// The sampled inputs of one segment, prepared once per fit.
pub struct Inputs {
    /// Samples as measured (they feed the feedthrough `D`).
    pub u: Vec<f64>,
    /// Pre-compensated for the hold's interpolation (they drive the state).
    pub uc: Vec<f64>,
    /// Input velocity and acceleration (feedthrough only); zeros when the
    /// realisation integrates them (base-acceleration input).
    pub v: Vec<f64>,
    pub a: Vec<f64>,
}

/// A discretised realisation in fixed-size arrays, for one of its base
/// inputs ([`Small::for_input`]).
pub struct Small<const N: usize> {
    phi: [[f64; N]; N],
    bd: [f64; N],
    g1: [f64; N],
    /// Per output: its row of `C`.
    c: Vec<[f64; N]>,
    /// Per output: feedthrough of the compensated input (`D + C G1`), of
    /// the remainder `u - uc` (`D`), of velocity and acceleration.
    feed: Vec<[f64; 4]>,
}

impl<const N: usize> Small<N> {
    /// `d` is the continuous-time `D` (the feedthrough sees the sample
    /// itself, not the compensated one).
    pub fn new(disc: &Discrete, d: &DMatrix<f64>) -> Small<N> {
        Small::for_input(disc, d, 0)
    }

    /// As [`Small::new`] for the model's input `input` alone (the columns
    /// of `Bd`, `G1` and the feedthroughs of that input): a realisation
    /// with several inputs is their superposition.
    pub fn for_input(disc: &Discrete, d: &DMatrix<f64>, input: usize) -> Small<N> {
        // States beyond the realisation's are padding: zero rows and
        // columns, so they stay at rest.
        let get = |m: &DMatrix<f64>, i: usize, j: usize| {
            if i < m.nrows() && j < m.ncols() {
                m[(i, j)]
            } else {
                0.0
            }
        };
        let p = disc.c.nrows();
        Small {
            phi: std::array::from_fn(|i| std::array::from_fn(|j| get(&disc.phi, i, j))),
            bd: std::array::from_fn(|i| get(&disc.bd, i, input)),
            g1: std::array::from_fn(|i| get(&disc.g1, i, input)),
            c: (0..p)
                .map(|r| std::array::from_fn(|j| get(&disc.c, r, j)))
                .collect(),
            feed: (0..p)
                .map(|r| {
                    [
                        get(&disc.d, r, input),
                        get(d, r, input),
                        get(&disc.d1, r, input),
                        get(&disc.d2, r, input),
                    ]
                })
                .collect(),
        }
    }

    pub fn outputs(&self) -> usize {
        self.c.len()
    }

    /// `Phi x`.
    fn evolve(&self, x: &[f64; N]) -> [f64; N] {
        std::array::from_fn(|i| {
            let row = &self.phi[i];
            let mut s = 0.0;
            for j in 0..N {
                s += row[j] * x[j];
            }
            s
        })
    }

    /// `Phi x + Bd drive`.
    fn step(&self, x: &[f64; N], drive: f64) -> [f64; N] {
        let mut next = self.evolve(x);
        for (n, b) in next.iter_mut().zip(&self.bd) {
            *n += b * drive;
        }
        next
    }

    /// Forced outputs from rest, channel-major (`out[c * len + k]`).
    pub fn forced(&self, inp: &Inputs, out: &mut [f64]) {
        let len = inp.u.len();
        if len == 0 {
            return;
        }
        // The shifted state of x = 0 (`model::discrete`): xi = -G1 uc[0].
        let mut x: [f64; N] = std::array::from_fn(|i| -self.g1[i] * inp.uc[0]);
        for k in 0..len {
            let (uc, du) = (inp.uc[k], inp.u[k] - inp.uc[k]);
            for (c, (row, f)) in self.c.iter().zip(&self.feed).enumerate() {
                let mut y = f[0] * uc + f[1] * du + f[2] * inp.v[k] + f[3] * inp.a[k];
                for j in 0..N {
                    y += row[j] * x[j];
                }
                out[c * len + k] = y;
            }
            x = self.step(&x, uc);
        }
    }

    /// `h = sum_{k < horizon} (Phi^T)^k C^T W^2 (y_k - forced_k)`,
    /// backwards (Horner).
    pub fn horner(&self, fit: &Fit, horizon: usize) -> [f64; N] {
        let len = fit.forced.len() / self.outputs().max(1);
        // ct[c][j] = C[c, j] w_c^2: the residual's pull on state j.
        let ct: Vec<[f64; N]> = self
            .c
            .iter()
            .zip(fit.weights)
            .map(|(row, w)| row.map(|v| v * w * w))
            .collect();
        let mut s = [0.0; N];
        for k in (0..horizon.min(len)).rev() {
            let mut next = [0.0; N];
            // (Phi^T s)_j = sum_i Phi[i, j] s_i.
            for (j, nj) in next.iter_mut().enumerate() {
                let mut v = 0.0;
                for (row, si) in self.phi.iter().zip(&s) {
                    v += row[j] * si;
                }
                *nj = v;
            }
            for (c, row) in ct.iter().enumerate() {
                let r = fit.measured[c][k] - fit.forced[c * len + k];
                for j in 0..N {
                    next[j] += row[j] * r;
                }
            }
            s = next;
        }
        s
    }

    /// `out[c * len + k] = w_c (y_k - forced_k - C Phi^k x0)`, the free
    /// response taken as zero from `horizon` on.
    pub fn residual(&self, fit: &Fit, x0: &[f64], horizon: usize, out: &mut [f64]) {
        let len = fit.forced.len() / self.outputs().max(1);
        let mut z = [0.0; N];
        z[..x0.len()].copy_from_slice(x0);
        for k in 0..horizon.min(len) {
            for (c, row) in self.c.iter().enumerate() {
                let mut free = 0.0;
                for j in 0..N {
                    free += row[j] * z[j];
                }
                let at = c * len + k;
                out[at] = fit.weights[c] * (fit.measured[c][k] - fit.forced[at] - free);
            }
            z = self.evolve(&z);
        }
        for (c, y) in fit.measured.iter().enumerate() {
            for k in horizon.min(len)..len {
                let at = c * len + k;
                out[at] = fit.weights[c] * (y[k] - fit.forced[at]);
            }
        }
    }
}

/// The data of one segment's residual besides the model.
pub struct Fit<'f> {
    /// Per channel of the segment.
    pub measured: &'f [&'f [f64]],
    pub weights: &'f [f64],
    /// Forced outputs, channel-major ([`Small::forced`]).
    pub forced: &'f [f64],
}
