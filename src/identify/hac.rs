//! The covariance of the least-squares score under coloured residuals:
//! the Newey-West estimate (Newey & West 1987, Econometrica 55(3), eq 2;
//! the Bartlett kernel), for the sandwich covariance of `uncertainty`.
//!
//! The classical `s^2 (J^T J)^-1` assumes white residuals. A fit driven
//! by a measured, noisy input (a suspension stage driven by the wheel
//! accelerometer) has residuals `e_y - G e_u`: the input's noise filtered
//! by the model, correlated over the model's slowest time constant, and
//! the classical intervals are then too narrow. The score of sample `t`
//! is `g_t = sum_c J_(c,t)^T r_(c,t)` (over the channels at that time);
//! `Omega = sum_t sum_s w(|t - s|) g_t g_s^T` with `w(l) = 1 - l / (L + 1)`
//! for `l <= L`. That weighting is exactly the sum of the outer products
//! of the scores' running sums over windows of `L + 1` samples, divided
//! by `L + 1` (each pair `l` apart shares `L + 1 - l` windows), so it
//! costs `O(T p^2)` whatever `L`.
//!
//! The bandwidth `L` is measured, not assumed: eight times the shortest
//! power-of-two lag at which the autocorrelation of every parameter's
//! score series is below `max(0.05, 3 / sqrt(T))` (at that lag and at
//! 1.25, 1.5 and 1.75 times it),
//! at most a quarter of the segment. White residuals give `L = 8`, the
//! classical covariance up to its sampling noise. The Bartlett weights
//! bias `Omega` down by about `2 sum_l l rho_l / (L + 1)` of the
//! long-run variance: 4 % for the AR(1) residual of `a = 0.9` in the
//! tests (`L = 256`).
//!
//! Owns this estimate; it must not fit. Segments are independent.

use nalgebra::{DMatrix, DVector};

/// `Omega` of the residual `r` with Jacobian `jac`; `segments` is the
/// layout of both, per segment `(channels, samples)`, channel-major
/// within the segment (`timefit`'s order).
pub fn score_covariance(
    jac: &DMatrix<f64>,
    r: &DVector<f64>,
    segments: &[(usize, usize)],
) -> DMatrix<f64> {
    let p = jac.ncols();
    let mut omega = DMatrix::zeros(p, p);
    let mut at = 0;
    for &(channels, samples) in segments {
        let rows = channels * samples;
        if samples == 0 || at + rows > r.len() {
            break;
        }
        let g = scores(jac, r, at, channels, samples);
        let lag = bandwidth(&g);
        omega += windowed(&g, lag);
        at += rows;
    }
    omega
}

/// Per sample of one segment, its score (a `samples x p` matrix).
fn scores(
    jac: &DMatrix<f64>,
    r: &DVector<f64>,
    at: usize,
    channels: usize,
    samples: usize,
) -> DMatrix<f64> {
    let p = jac.ncols();
    let mut g = DMatrix::zeros(samples, p);
    for j in 0..p {
        let col = jac.column(j);
        for c in 0..channels {
            let base = at + c * samples;
            for k in 0..samples {
                g[(k, j)] += col[base + k] * r[base + k];
            }
        }
    }
    g
}

/// `sum_t S_t S_t^T / (L + 1)` over the running sums `S_t` of `L + 1`
/// scores, scaled by `T / (T - L)` for the windows the ends lack.
fn windowed(g: &DMatrix<f64>, lag: usize) -> DMatrix<f64> {
    let (t, p) = g.shape();
    let width = (lag + 1).min(t);
    let mut sum = DVector::<f64>::zeros(p);
    let mut out = DMatrix::zeros(p, p);
    for k in 0..t {
        sum += g.row(k).transpose();
        if k >= width {
            sum -= g.row(k - width).transpose();
        }
        if k + 1 >= width {
            out.ger(1.0, &sum, &sum, 1.0);
        }
    }
    let windows = (t + 1 - width) as f64;
    out * (t as f64 / (windows * width as f64))
}

/// The bandwidth of one segment's scores `g` (module docs).
fn bandwidth(g: &DMatrix<f64>) -> usize {
    let samples = g.nrows();
    let threshold = (3.0 / (samples as f64).sqrt()).max(0.05);
    let cap = (samples / 4).max(1);
    let columns: Vec<Vec<f64>> = g
        .column_iter()
        .map(|c| c.iter().copied().collect())
        .collect();
    let mut lag = 1;
    while lag < cap {
        // Four lags of the octave: an oscillating correlation (a lightly
        // damped mode) passes zero between them.
        let octave = [lag, lag + lag / 4, lag + lag / 2, lag + 3 * lag / 4];
        let correlated = columns.iter().any(|x| {
            octave
                .iter()
                .any(|&l| autocorrelation(x, l).abs() >= threshold)
        });
        if !correlated {
            break;
        }
        lag *= 2;
    }
    (8 * lag).min(cap)
}

/// Normalised autocorrelation of `x` at `lag` (0 for a zero series).
fn autocorrelation(x: &[f64], lag: usize) -> f64 {
    if lag >= x.len() {
        return 0.0;
    }
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let var: f64 = x.iter().map(|v| (v - mean).powi(2)).sum();
    if var <= 0.0 {
        return 0.0;
    }
    let cov: f64 = (0..x.len() - lag)
        .map(|k| (x[k] - mean) * (x[k + lag] - mean))
        .sum();
    cov / var
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn gauss(rng: &mut impl RngExt) -> f64 {
        let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
        let u2: f64 = rng.random_range(0.0..1.0);
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// The mean of AR(1) noise, `x_k = a x_(k-1) + e_k`: one column of
    /// ones as the Jacobian. Its variance is `T sigma^2 / (1 - a)^2`
    /// asymptotically (the long-run variance); the classical estimate
    /// (`T` times the marginal variance `sigma^2 / (1 - a^2)`) is too small
    /// by the factor `(1 + a) / (1 - a)`, 19 at `a = 0.9`.
    #[test]
    fn the_long_run_variance_of_ar1_noise_is_recovered() {
        let (t, a) = (1_000_000, 0.9);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut x = 0.0;
        let r = DVector::from_iterator(
            t,
            (0..t).map(|_| {
                x = a * x + gauss(&mut rng);
                x
            }),
        );
        let jac = DMatrix::from_element(t, 1, 1.0);
        let omega = score_covariance(&jac, &r, &[(1, t)]);
        let want = t as f64 / ((1.0 - a) * (1.0 - a));
        let ratio = omega[(0, 0)] / want;
        assert!(
            (ratio - 1.0).abs() < 0.1,
            "Omega / long-run variance {ratio}"
        );
        // White noise: Omega is the classical T sigma^2.
        let w = DVector::from_iterator(t, (0..t).map(|_| gauss(&mut rng)));
        let omega = score_covariance(&jac, &w, &[(1, t)]);
        let ratio = omega[(0, 0)] / t as f64;
        assert!((ratio - 1.0).abs() < 0.05, "white: {ratio}");
        let g = DMatrix::from_column_slice(t, 1, w.as_slice());
        assert_eq!(bandwidth(&g), 8);
    }
}
