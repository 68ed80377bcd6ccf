//! The model FRF of a fitted rig with its 95 % band from the parameter
//! covariance, for drawing the measured FRF points against: linearised
//! propagation (first-order, delta method) with central finite-difference
//! sensitivities of `ln|H|` to the log-parameters, the space `identify`
//! fits in and reports its correlations in. With `theta = ln p`,
//! `Cov(theta)_ij = sd_i sd_j rho_ij` (`sd_i = std_i / p_i`),
//! `var(ln|H|) = s^T Cov(theta) s`, `s_j = d ln|H| / d theta_j`; the band is
//! `|H| exp(+-1.96 sqrt(var))`, positive on a log axis. Owns the
//! propagation; it takes a rig and returns numbers, and must not run the
//! fit nor read files.

use crate::model::{InputPattern, Model, ModelError, StateSpace, frf};
use crate::rig::{Rig, RigError};
use serde::Serialize;
use std::collections::BTreeMap;

/// Two-sided 95 % normal quantile.
const Z95: f64 = 1.959_963_984_540_054;
/// Central-difference step in log-parameter space (a 0.01 % change).
const STEP_LOG: f64 = 1e-4;

/// The fitted model's magnitude at one frequency with its 95 % band.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BandPoint {
    pub freq_hz: f64,
    pub magnitude: f64,
    pub lo_95: f64,
    pub hi_95: f64,
}

/// Why the band could not be computed.
#[derive(Debug, thiserror::Error)]
pub enum BandError {
    #[error("rig key {key} = {value}")]
    Rig {
        key: String,
        value: f64,
        /// Boxed: a rig error is large, and this is the rare path.
        #[source]
        source: Box<RigError>,
    },
    #[error("the model of the rig with {key} = {value}")]
    Model {
        key: String,
        value: f64,
        #[source]
        source: ModelError,
    },
    #[error("{keys} keys but a {rows}-row correlation matrix")]
    Shape { keys: usize, rows: usize },
    #[error("{what} is {value} (not finite)")]
    NonFinite { what: String, value: f64 },
}

/// A fitted parameter set: dotted rig keys, values and the log-space
/// standard deviations and correlations `identify` reports.
pub struct Fitted<'a> {
    pub keys: &'a [String],
    pub values: &'a [f64],
    /// `std / value` of each parameter.
    pub sd_log: &'a [f64],
    pub correlation: &'a [Vec<f64>],
}

/// The fitted rig's FRF magnitude of each `(name, quantity, harvester)`
/// channel on `freqs_hz` (single input 0) with its 95 % band.
pub fn fitted_frf_band(
    rig: &Rig,
    fitted: &Fitted,
    channels: &[(String, String, usize)],
    freqs_hz: &[f64],
) -> Result<BTreeMap<String, Vec<BandPoint>>, BandError> {
    let n = fitted.keys.len();
    if fitted.correlation.len() != n || fitted.correlation.iter().any(|r| r.len() != n) {
        return Err(BandError::Shape {
            keys: n,
            rows: fitted.correlation.len(),
        });
    }
    let centre = with_values(rig, fitted.keys, fitted.values)?;
    let base = log_magnitudes(&centre, channels, freqs_hz);
    // sens[j][c][f] = d ln|H_c(f)| / d theta_j
    let mut sens = Vec::with_capacity(n);
    for j in 0..n {
        let shifted = |sign: f64| {
            let mut v = fitted.values.to_vec();
            v[j] *= (sign * STEP_LOG).exp();
            with_values(rig, fitted.keys, &v).map(|ss| log_magnitudes(&ss, channels, freqs_hz))
        };
        let (up, down) = (shifted(1.0)?, shifted(-1.0)?);
        let d: Vec<Option<Vec<f64>>> = up
            .iter()
            .zip(&down)
            .map(|(u, d)| {
                let (u, d) = (u.as_ref()?, d.as_ref()?);
                let diff = u.iter().zip(d).map(|(a, b)| (a - b) / (2.0 * STEP_LOG));
                Some(diff.collect())
            })
            .collect();
        sens.push(d);
    }
    let mut out = BTreeMap::new();
    for (c, (name, ..)) in channels.iter().enumerate() {
        let Some(row) = &base[c] else { continue };
        let mut pts = Vec::with_capacity(freqs_hz.len());
        for (f, (&freq_hz, &ln_h)) in freqs_hz.iter().zip(row).enumerate() {
            let s = |j: usize| sens[j][c].as_ref().map_or(0.0, |v| v[f]);
            let mut var = 0.0f64;
            for i in 0..n {
                for j in 0..n {
                    var += s(i)
                        * s(j)
                        * fitted.sd_log[i]
                        * fitted.sd_log[j]
                        * fitted.correlation[i][j];
                }
            }
            let half = Z95 * var.max(0.0).sqrt();
            if !(ln_h.is_finite() && half.is_finite()) {
                return Err(BandError::NonFinite {
                    what: format!("the 95 % band of {name} at {freq_hz} Hz"),
                    value: half,
                });
            }
            pts.push(BandPoint {
                freq_hz,
                magnitude: ln_h.exp(),
                lo_95: (ln_h - half).exp(),
                hi_95: (ln_h + half).exp(),
            });
        }
        out.insert(name.clone(), pts);
    }
    Ok(out)
}

fn with_values(rig: &Rig, keys: &[String], values: &[f64]) -> Result<StateSpace, BandError> {
    let mut r = rig.clone();
    for (k, v) in keys.iter().zip(values) {
        r = r.with_value(k, *v).map_err(|source| BandError::Rig {
            key: k.clone(),
            value: *v,
            source: Box::new(source),
        })?;
    }
    let last = keys.last().cloned().unwrap_or_default();
    let value = values.last().copied().unwrap_or(f64::NAN);
    Model::from_rig_finite(&r)
        .map(|m| m.ss)
        .map_err(|source| BandError::Model {
            key: last,
            value,
            source,
        })
}

/// `ln|H|` of each channel on the grid; None for a channel the model does
/// not output.
fn log_magnitudes(
    ss: &StateSpace,
    channels: &[(String, String, usize)],
    freqs_hz: &[f64],
) -> Vec<Option<Vec<f64>>> {
    let resp: Vec<_> = freqs_hz
        .iter()
        .map(|f| frf::response(ss, &InputPattern::Single(0), *f))
        .collect();
    channels
        .iter()
        .map(|(_, quantity, harvester)| {
            let o = ss
                .outputs
                .iter()
                .position(|o| o.quantity == *quantity && o.harvester == Some(*harvester))?;
            Some(resp.iter().map(|h| h[o].norm().ln()).collect())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::testdata::halbach;

    fn channels() -> Vec<(String, String, usize)> {
        vec![("v".into(), "voltage".into(), 0)]
    }

    #[test]
    fn band_is_the_delta_method_of_one_parameter() {
        // One parameter: the band's half-width in ln|H| is 1.96 sd |s|, and
        // voltage is proportional to Bl at low frequency well below the
        // modes (|H| ~ Bl, so s ~ 1) only approximately; check against a
        // direct evaluation at p exp(+-1.96 sd) instead.
        let rig = halbach(&[]);
        let keys = vec!["harvester.bl_tm".to_string()];
        let p = rig.value("harvester.bl_tm").unwrap();
        let sd = 0.01;
        let fitted = Fitted {
            keys: &keys,
            values: &[p],
            sd_log: &[sd],
            correlation: &[vec![1.0]],
        };
        let freqs = [3.0, 7.0, 12.0, 20.0];
        let band = fitted_frf_band(&rig, &fitted, &channels(), &freqs).unwrap();
        let v = &band["v"];
        for (k, f) in freqs.iter().enumerate() {
            let at = |q: f64| {
                let ss = with_values(&rig, &keys, &[q]).unwrap();
                log_magnitudes(&ss, &channels(), &[*f])[0].as_ref().unwrap()[0]
            };
            let (up, down) = (at(p * (Z95 * sd).exp()), at(p * (-Z95 * sd).exp()));
            let want = 0.5 * (up - down).abs();
            let got = 0.5 * (v[k].hi_95.ln() - v[k].lo_95.ln());
            assert!((got - want).abs() < 1e-3 * want, "{f} Hz: {got} vs {want}");
            assert!(v[k].lo_95 < v[k].magnitude && v[k].magnitude < v[k].hi_95);
        }
    }

    #[test]
    fn correlation_changes_the_band() {
        // Two parameters whose effects on |H| add: a negative correlation
        // narrows the band, a positive one widens it.
        let rig = halbach(&[]);
        let keys = vec![
            "harvester.bl_tm".to_string(),
            "model.k2_n_per_m".to_string(),
        ];
        let values = [rig.value(&keys[0]).unwrap(), rig.value(&keys[1]).unwrap()];
        let width = |rho: f64| {
            let corr = [vec![1.0, rho], vec![rho, 1.0]];
            let fitted = Fitted {
                keys: &keys,
                values: &values,
                sd_log: &[0.02, 0.02],
                correlation: &corr,
            };
            let b = fitted_frf_band(&rig, &fitted, &channels(), &[3.0]).unwrap();
            b["v"][0].hi_95 / b["v"][0].lo_95
        };
        let (neg, none, pos) = (width(-0.9), width(0.0), width(0.9));
        assert!(neg != pos, "{neg} {none} {pos}");
        assert!(
            neg.min(pos) < none && none < neg.max(pos),
            "{neg} {none} {pos}"
        );
    }

    #[test]
    fn a_wrong_shape_is_an_error() {
        let rig = halbach(&[]);
        let keys = vec!["harvester.bl_tm".to_string()];
        let fitted = Fitted {
            keys: &keys,
            values: &[2.8],
            sd_log: &[0.01],
            correlation: &[],
        };
        let e = fitted_frf_band(&rig, &fitted, &channels(), &[3.0]).unwrap_err();
        assert!(matches!(e, BandError::Shape { keys: 1, rows: 0 }), "{e}");
    }
}
