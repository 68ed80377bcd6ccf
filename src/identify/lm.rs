//! Levenberg-Marquardt least squares with a forward-difference Jacobian.
//!
//! Minimises `sum r(theta)^2` from a closure; the step solves
//! `(J^T J + lambda diag(J^T J)) delta = -J^T r` (Marquardt's scaling, so
//! the damping is invariant to parameter units). A closure returning
//! `None` (a model that cannot be built or is not finite) counts as an
//! infinite cost and makes the step shorter. Owns the iteration only; it
//! must not know what the residuals are.

use nalgebra::{DMatrix, DVector};

pub type Residuals<'a> = dyn Fn(&DVector<f64>) -> Option<DVector<f64>> + 'a;

#[derive(Clone, Copy, Debug)]
pub struct LmOptions {
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this
    /// fraction, or the next Gauss-Newton step promises less.
    pub cost_tolerance: f64,
    /// Stop when the largest step component is below this.
    pub step_tolerance: f64,
    /// Forward-difference step in theta.
    pub fd_step: f64,
    /// Largest step component (log-parameters: a factor e^1).
    pub max_step: f64,
    /// Whether the outcome needs the Jacobian at its `theta`; without,
    /// an iteration limit leaves the last step's (one Jacobian fewer).
    pub final_jacobian: bool,
}

impl Default for LmOptions {
    fn default() -> LmOptions {
        LmOptions {
            max_iterations: 50,
            cost_tolerance: 1e-10,
            step_tolerance: 1e-9,
            fd_step: 1e-6,
            max_step: 1.0,
            final_jacobian: true,
        }
    }
}

#[derive(Clone, Debug)]
pub struct LmOutcome {
    pub theta: DVector<f64>,
    pub residual: DVector<f64>,
    /// Jacobian at `theta` (or at the last step, see `final_jacobian`).
    pub jacobian: DMatrix<f64>,
    /// Sum of squared residuals.
    pub cost: f64,
    pub iterations: usize,
    pub converged: bool,
}

/// Forward-difference Jacobian of `f` at `theta` (r = f(theta)).
pub fn jacobian(
    f: &Residuals,
    theta: &DVector<f64>,
    r: &DVector<f64>,
    h: f64,
) -> Option<DMatrix<f64>> {
    let mut j = DMatrix::zeros(r.len(), theta.len());
    for c in 0..theta.len() {
        let mut t = theta.clone();
        t[c] += h;
        let rc = f(&t)?;
        if rc.len() != r.len() {
            return None;
        }
        j.set_column(c, &((rc - r) / h));
    }
    Some(j)
}

/// Run LM from `theta0`; `None` if `f` fails at the start.
pub fn minimise(f: &Residuals, theta0: DVector<f64>, opts: &LmOptions) -> Option<LmOutcome> {
    let mut theta = theta0;
    let mut r = f(&theta).filter(|r| r.iter().all(|v| v.is_finite()))?;
    let mut cost = r.norm_squared();
    let mut jac = jacobian(f, &theta, &r, opts.fd_step)?;
    let mut normal = Normal::new(&jac, &r);
    let mut lambda = 1e-3;
    let (mut iterations, mut converged) = (0, false);
    while iterations < opts.max_iterations && !converged {
        iterations += 1;
        let mut accepted = false;
        for _ in 0..12 {
            let Some(delta) = damped_step(&normal.jtj, &normal.g, lambda, opts.max_step) else {
                lambda *= 10.0;
                continue;
            };
            let trial = &theta + &delta;
            let candidate = f(&trial).filter(|r| r.iter().all(|v| v.is_finite()));
            match candidate {
                Some(rt) if rt.norm_squared() < cost => {
                    let new_cost = rt.norm_squared();
                    converged = (cost - new_cost) <= opts.cost_tolerance * cost
                        || delta.amax() < opts.step_tolerance;
                    theta = trial;
                    r = rt;
                    cost = new_cost;
                    lambda = (lambda / 3.0).max(1e-12);
                    accepted = true;
                    break;
                }
                _ => lambda *= 4.0,
            }
        }
        if !accepted {
            // No step lowers the cost: a (local) minimum to working
            // precision (theta, and so the Jacobian, did not move).
            converged = true;
            break;
        }
        if iterations == opts.max_iterations && !opts.final_jacobian {
            break;
        }
        match jacobian(f, &theta, &r, opts.fd_step) {
            Some(j) => jac = j,
            None => break,
        }
        normal = Normal::new(&jac, &r);
        // Stop as soon as even the full Gauss-Newton step would gain less
        // than the tolerance: the step that would show it costs a whole
        // Jacobian.
        converged |= normal.gauss_newton_gain() <= opts.cost_tolerance * cost;
    }
    Some(LmOutcome {
        theta,
        residual: r,
        jacobian: jac,
        cost,
        iterations,
        converged,
    })
}

/// The normal equations of the linearised problem, `J^T J` and `g = J^T r`.
struct Normal {
    jtj: DMatrix<f64>,
    g: DVector<f64>,
}

impl Normal {
    fn new(jac: &DMatrix<f64>, r: &DVector<f64>) -> Normal {
        Normal {
            jtj: jac.tr_mul(jac),
            g: jac.tr_mul(r),
        }
    }

    /// The cost decrease the undamped step promises, `g^T (J^T J)^-1 g`
    /// (infinite when `J^T J` is singular).
    fn gauss_newton_gain(&self) -> f64 {
        match self.jtj.clone().cholesky() {
            Some(ch) => self.g.dot(&ch.solve(&self.g)),
            None => f64::INFINITY,
        }
    }
}

fn damped_step(
    jtj: &DMatrix<f64>,
    g: &DVector<f64>,
    lambda: f64,
    max_step: f64,
) -> Option<DVector<f64>> {
    let n = jtj.nrows();
    let scale = jtj.diagonal().amax().max(1e-300);
    let mut a = jtj.clone();
    for i in 0..n {
        a[(i, i)] += lambda * jtj[(i, i)].max(1e-12 * scale);
    }
    let delta = -a.cholesky()?.solve(g);
    let big = delta.amax();
    if !big.is_finite() {
        return None;
    }
    Some(if big > max_step {
        delta * (max_step / big)
    } else {
        delta
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_an_exponential_decay() {
        // y = a exp(-b t) with a = 2, b = 0.7, fitted from (1, 1).
        let t: Vec<f64> = (0..40).map(|k| k as f64 * 0.1).collect();
        let y: Vec<f64> = t.iter().map(|t| 2.0 * (-0.7 * t).exp()).collect();
        let f = |p: &DVector<f64>| {
            Some(DVector::from_iterator(
                t.len(),
                t.iter().zip(&y).map(|(t, y)| p[0] * (-p[1] * t).exp() - y),
            ))
        };
        let out = minimise(&f, DVector::from_vec(vec![1.0, 1.0]), &LmOptions::default()).unwrap();
        assert!(out.converged);
        assert!((out.theta[0] - 2.0).abs() < 1e-6, "{}", out.theta);
        assert!((out.theta[1] - 0.7).abs() < 1e-6, "{}", out.theta);
        assert!(out.cost < 1e-12);
    }
}
