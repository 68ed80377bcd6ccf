//! The frequency-domain pre-fit: the model's frequency response against
//! the H1 estimates, cheap enough to run from several starts.
//!
//! Residuals are the real and imaginary parts of `(H_model - H1) w` at up
//! to 120 bins per channel with coherence >= 0.6. The weight is the
//! inverse of the H1 standard error, `|H1| sqrt((1 - g^2) / g^2)` up to a
//! constant (Bendat & Piersol, Random Data, eq 9.90), with the coherence
//! `g^2` capped at 0.999 so noise-free bins do not dominate. The estimates
//! are per metre of base displacement (an acceleration input's H1 is
//! multiplied by `-w^2` first). Owns this residual; it must not estimate
//! spectra.

use super::nonparam::{C64, FrfEstimate};
use super::params::ParamSpace;
use super::timefit::select_outputs;
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

pub struct FreqProblem<'a> {
    space: &'a ParamSpace,
    /// Model outputs fitted, one per channel.
    outputs: Vec<usize>,
    freq_hz: Vec<f64>,
    /// Per channel: (bin index into `freq_hz`, H1, weight).
    points: Vec<Vec<(usize, C64, f64)>>,
}

impl<'a> FreqProblem<'a> {
    /// `channels`: (model output, displacement-based H1) per channel.
    pub fn new(space: &'a ParamSpace, channels: &[(usize, FrfEstimate)]) -> FreqProblem<'a> {
        let mut freq_hz: Vec<f64> = Vec::new();
        let mut points = Vec::new();
        for (_, frf) in channels {
            let good: Vec<usize> = (1..frf.freq_hz.len())
                .filter(|&k| frf.coherence[k] >= 0.6 && frf.h[k].norm() > 0.0)
                .collect();
            let stride = good.len().div_ceil(120).max(1);
            let mut list = Vec::new();
            for &k in good.iter().step_by(stride) {
                let g2 = frf.coherence[k].min(0.999);
                let w = 1.0 / (frf.h[k].norm() * ((1.0 - g2) / g2).sqrt());
                let f = frf.freq_hz[k];
                let bin = match freq_hz.iter().position(|&x| x == f) {
                    Some(b) => b,
                    None => {
                        freq_hz.push(f);
                        freq_hz.len() - 1
                    }
                };
                list.push((bin, frf.h[k], w));
            }
            points.push(list);
        }
        FreqProblem {
            space,
            outputs: channels.iter().map(|(o, _)| *o).collect(),
            freq_hz,
            points,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.points.iter().all(|p| p.is_empty())
    }

    pub fn residual(&self, theta: &DVector<f64>) -> Option<DVector<f64>> {
        let values: Vec<f64> = theta.iter().map(|t| t.exp()).collect();
        let model = self.space.model(&values).ok()?;
        let ss = select_outputs(&model.ss, &self.outputs);
        let h = responses(&ss, &self.freq_hz)?;
        let mut r = Vec::new();
        for (c, list) in self.points.iter().enumerate() {
            for &(bin, measured, w) in list {
                let e = (h[(c, bin)] - measured) * w;
                r.push(e.re);
                r.push(e.im);
            }
        }
        let r = DVector::from_vec(r);
        r.iter().all(|v| v.is_finite()).then_some(r)
    }
}

/// Response of every output of `ss` (one base input) at each frequency:
/// `C (jw I - A)^-1 B + D + jw D1 - w^2 D2`.
fn responses(ss: &crate::model::StateSpace, freq_hz: &[f64]) -> Option<DMatrix<C64>> {
    let n = ss.states();
    let p = ss.c.nrows();
    let mut out = DMatrix::zeros(p, freq_hz.len());
    let a = ss.a.map(|v| C64::new(-v, 0.0));
    let b = ss.b.column(0).map(|v| C64::new(v, 0.0));
    for (k, &f) in freq_hz.iter().enumerate() {
        let w = 2.0 * PI * f;
        let mut lhs = a.clone();
        for i in 0..n {
            lhs[(i, i)] += C64::new(0.0, w);
        }
        let x = lhs.lu().solve(&b)?;
        for c in 0..p {
            let mut y = C64::new(ss.d[(c, 0)] - w * w * ss.d2[(c, 0)], w * ss.d1[(c, 0)]);
            for i in 0..n {
                y += x[i] * ss.c[(c, i)];
            }
            out[(c, k)] = y;
        }
    }
    Some(out)
}
