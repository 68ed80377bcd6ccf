//! Fit diagnostics on top of `identify`, as system-identification practice
//! checks a model: NRMSE per channel (RMS residual over RMS measured, as
//! `identify`'s fit summary), the residual autocorrelation and the
//! residual-input cross-correlation with their 99 % bands, the Ljung-Box
//! whiteness test, and warnings for wide parameter intervals or strongly
//! correlated parameters. Owns the statistics; it must not fit or simulate.

use super::{AnalysisError, check_finite, check_same_len, finite, mean};

/// Two-sided 99 % normal quantile: the band of a white residual's
/// correlation coefficients is +-2.576 / sqrt(N).
pub const Z99: f64 = 2.575_829_3;

/// Correlation coefficients at lags, with the 99 % band of a white signal.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Correlogram {
    pub lags: Vec<i64>,
    pub values: Vec<f64>,
    pub band_99: f64,
}

impl Correlogram {
    /// Lags other than 0 whose coefficient is outside the band.
    pub fn outside(&self) -> usize {
        self.lags
            .iter()
            .zip(&self.values)
            .filter(|(l, v)| **l != 0 && v.abs() > self.band_99)
            .count()
    }
}

/// One output channel's diagnostics.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ChannelDiagnostics {
    pub nrmse: f64,
    pub ljung_box_q: f64,
    pub ljung_box_p: f64,
    pub autocorrelation: Correlogram,
    pub cross_correlation: Correlogram,
}

/// RMS of `measured - model` over RMS of `measured`.
pub fn nrmse(measured: &[f64], model: &[f64]) -> Result<f64, AnalysisError> {
    check_same_len("measured and model", measured, model)?;
    check_finite("measured", measured)?;
    check_finite("model", model)?;
    let e: f64 = measured
        .iter()
        .zip(model)
        .map(|(y, m)| (y - m).powi(2))
        .sum();
    let s: f64 = measured.iter().map(|y| y * y).sum();
    finite("NRMSE (measured channel all zero?)", (e / s).sqrt())
}

/// Normalised autocorrelation of the mean-removed `e`, lags 0..=max_lag.
pub fn autocorrelation(e: &[f64], max_lag: usize) -> Result<Correlogram, AnalysisError> {
    cross(e, e, 0, max_lag)
}

/// Normalised cross-correlation `r(tau) = E[e(t + tau) u(t)]`, lags
/// -max_lag..=max_lag.
pub fn cross_correlation(
    e: &[f64],
    u: &[f64],
    max_lag: usize,
) -> Result<Correlogram, AnalysisError> {
    check_same_len("residual and input", e, u)?;
    cross(e, u, max_lag, max_lag)
}

fn cross(e: &[f64], u: &[f64], below: usize, above: usize) -> Result<Correlogram, AnalysisError> {
    check_finite("residual", e)?;
    check_finite("input", u)?;
    let n = e.len();
    if n <= above.max(below) + 2 {
        return Err(AnalysisError::TooShort {
            what: "correlation".into(),
            got: n,
            needed: above.max(below) + 3,
        });
    }
    let (me, mu) = (mean(e), mean(u));
    let ec: Vec<f64> = e.iter().map(|v| v - me).collect();
    let uc: Vec<f64> = u.iter().map(|v| v - mu).collect();
    let norm =
        (ec.iter().map(|v| v * v).sum::<f64>() * uc.iter().map(|v| v * v).sum::<f64>()).sqrt();
    if norm.is_nan() || norm <= 0.0 {
        return Err(AnalysisError::Degenerate {
            what: "correlation".into(),
            why: "a signal is constant".into(),
        });
    }
    let mut lags = Vec::new();
    let mut values = Vec::new();
    for lag in -(below as i64)..=(above as i64) {
        let s: f64 = if lag >= 0 {
            let l = lag as usize;
            (0..n - l).map(|t| ec[t + l] * uc[t]).sum()
        } else {
            let l = (-lag) as usize;
            (0..n - l).map(|t| ec[t] * uc[t + l]).sum()
        };
        lags.push(lag);
        values.push(s / norm);
    }
    Ok(Correlogram {
        lags,
        values,
        band_99: Z99 / (n as f64).sqrt(),
    })
}

/// Ljung-Box statistic `Q = N (N + 2) sum_k r_k^2 / (N - k)` over lags
/// 1..=lags and its p-value against chi-squared with `lags` degrees of
/// freedom. A small p (below 0.01) says the residual is not white.
pub fn ljung_box(e: &[f64], lags: usize) -> Result<(f64, f64), AnalysisError> {
    let r = autocorrelation(e, lags)?;
    let n = e.len() as f64;
    let q = n
        * (n + 2.0)
        * (1..=lags)
            .map(|k| r.values[k].powi(2) / (n - k as f64))
            .sum::<f64>();
    Ok((q, chi2_survival(q, lags as f64)))
}

/// The diagnostics of one channel: measured, model prediction and the
/// base input on the same samples.
pub fn diagnose(
    measured: &[f64],
    model: &[f64],
    input: &[f64],
    max_lag: usize,
) -> Result<ChannelDiagnostics, AnalysisError> {
    let fit = nrmse(measured, model)?;
    let e: Vec<f64> = measured.iter().zip(model).map(|(y, m)| y - m).collect();
    let (q, p) = ljung_box(&e, max_lag)?;
    Ok(ChannelDiagnostics {
        nrmse: fit,
        ljung_box_q: q,
        ljung_box_p: p,
        autocorrelation: autocorrelation(&e, max_lag)?,
        cross_correlation: cross_correlation(&e, input, max_lag)?,
    })
}

/// Warnings for a fitted parameter set: a 95 % interval wider than half
/// the value, or two parameters correlated beyond +-0.95.
pub fn parameter_warnings(
    names: &[String],
    values: &[f64],
    stds: &[f64],
    correlation: &[Vec<f64>],
) -> Vec<String> {
    let mut out = Vec::new();
    for ((name, v), s) in names.iter().zip(values).zip(stds) {
        if 1.96 * s > 0.5 * v.abs() {
            out.push(format!(
                "{name}: the 95 % interval (+-{:.3}) is wider than half the value {v:.4}",
                1.96 * s
            ));
        }
    }
    for (i, row) in correlation.iter().enumerate() {
        for (j, r) in row.iter().enumerate().skip(i + 1) {
            if r.abs() > 0.95 {
                let (a, b) = (names.get(i), names.get(j));
                if let (Some(a), Some(b)) = (a, b) {
                    out.push(format!("{a} and {b} are strongly correlated (r = {r:.3}): the data hardly tells them apart"));
                }
            }
        }
    }
    out
}

/// P(X > x) for X chi-squared with `k` degrees of freedom: the regularised
/// upper incomplete gamma Q(k/2, x/2) (series below a + 1, continued
/// fraction above; Numerical Recipes 6.2).
pub fn chi2_survival(x: f64, k: f64) -> f64 {
    let (a, x) = (0.5 * k, 0.5 * x);
    if x <= 0.0 {
        return 1.0;
    }
    let lg = ln_gamma(a);
    if x < a + 1.0 {
        let (mut sum, mut term, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..500 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        1.0 - sum * (-x + a * x.ln() - lg).exp()
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..500 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            d = if d.abs() < tiny { tiny } else { d };
            c = b + an / c;
            c = if c.abs() < tiny { tiny } else { c };
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        (-x + a * x.ln() - lg).exp() * h
    }
}

/// ln Gamma(x) for x > 0 (Lanczos, g = 7, 9 terms).
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let s = G[0] + (1..9).map(|i| G[i] / (x + i as f64)).sum::<f64>();
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + s.ln()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::testdata::{halbach, response};

    #[test]
    fn chi2_survival_matches_tables() {
        // chi2(0.99; 20) = 37.566, chi2(0.5; 20) = 19.337, chi2(0.95; 1) = 3.841
        assert!((chi2_survival(37.566, 20.0) - 0.01).abs() < 1e-4);
        assert!((chi2_survival(19.337, 20.0) - 0.5).abs() < 1e-4);
        assert!((chi2_survival(3.841, 1.0) - 0.05).abs() < 1e-4);
    }

    /// Random base motion through the thesis rig, 1 % noise on the
    /// measured outputs; the model is the same rig (its residual is the
    /// noise: white) or one with k2 10 % off (its residual follows the
    /// input: not white).
    #[test]
    fn the_whiteness_test_accepts_the_right_model_and_rejects_a_wrong_stiffness() {
        let spec = "random:from_hz=1,to_hz=30,rms_m=0.002,seed=4";
        let truth = halbach(&[]);
        let measured = response(&truth, spec, 200.0, 0.0, 30.0, 0.01, 9);
        let right = response(&truth, spec, 200.0, 0.0, 30.0, 0.0, 0);
        let wrong = response(
            &halbach(&[("model.k2_n_per_m", 8666.0 * 1.1)]),
            spec,
            200.0,
            0.0,
            30.0,
            0.0,
            0,
        );
        let input = right.channel("base_displacement");
        for q in ["top_acceleration", "voltage"] {
            let good = diagnose(measured.channel(q), right.channel(q), input, 20).unwrap();
            let bad = diagnose(measured.channel(q), wrong.channel(q), input, 20).unwrap();
            assert!(
                good.ljung_box_p > 0.01,
                "{q}: right model p = {}",
                good.ljung_box_p
            );
            assert!(
                bad.ljung_box_p < 1e-6,
                "{q}: wrong model p = {}",
                bad.ljung_box_p
            );
            assert!(
                good.nrmse < 0.02 && bad.nrmse > good.nrmse,
                "{q}: {} {}",
                good.nrmse,
                bad.nrmse
            );
            assert!(bad.cross_correlation.outside() > good.cross_correlation.outside());
        }
    }

    #[test]
    fn warnings_name_wide_intervals_and_strong_correlations() {
        let names = vec!["bl".to_string(), "c2".to_string()];
        let w = parameter_warnings(
            &names,
            &[2.0, 50.0],
            &[0.1, 20.0],
            &[vec![1.0, 0.97], vec![0.97, 1.0]],
        );
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(
            w[0].starts_with("c2") && w[1].contains("bl and c2"),
            "{w:?}"
        );
    }
}
