//! `study montecarlo`: the spread of the power-ratio curve and of the peak
//! metrics when parameters vary (thesis 4.3.5, Fig 4.34-4.44: 20 %
//! standard deviation, 8000 samples), and which parameter matters most.
//!
//! Each parameter varies by a normal law (a standard deviation relative to
//! the rig's value, redrawn while the value would not be positive) or a
//! uniform one; or every fitted parameter of an `identify` result varies
//! together, log-normally with the fit's covariance. All samples are drawn
//! first from one seeded generator, so the result does not depend on how
//! many threads evaluate them. This module owns the sampling and the
//! statistics; it must not format or read files.

use super::metrics::{self, Band, Metrics};
use super::params::{Base, Param, Point, describe};
use super::{Runner, StudyError};
use crate::model::Model;
use nalgebra::DMatrix;
use rand::{RngExt, SeedableRng};

/// How one parameter varies.
#[derive(Clone, Debug, PartialEq)]
pub enum Dist {
    /// Normal about the rig's value, standard deviation `relative` times it.
    Normal {
        relative: f64,
    },
    Uniform {
        lo: f64,
        hi: f64,
    },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Vary {
    pub param: Param,
    pub dist: Dist,
}

impl Vary {
    /// `KEY=20%` or `KEY=uniform:LO..HI`.
    pub fn parse(s: &str, base: &Base) -> Result<Vary, StudyError> {
        let bad = || {
            StudyError::Setting(format!(
                "--vary {s}: expected KEY=20% or KEY=uniform:LO..HI"
            ))
        };
        let (key, law) = s.split_once('=').ok_or_else(bad)?;
        let param = Param::parse(key.trim(), &base.rig)?;
        let law = law.trim();
        let dist = if let Some(range) = law.strip_prefix("uniform:") {
            let (lo, hi) = range.split_once("..").ok_or_else(bad)?;
            let (lo, hi): (f64, f64) = (
                lo.trim().parse().map_err(|_| bad())?,
                hi.trim().parse().map_err(|_| bad())?,
            );
            if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                return Err(StudyError::Setting(format!("--vary {s}: need LO < HI")));
            }
            Dist::Uniform { lo, hi }
        } else if let Some(pct) = law.strip_suffix('%') {
            let p: f64 = pct.trim().parse().map_err(|_| bad())?;
            if !(p > 0.0 && p < 100.0) {
                return Err(StudyError::Setting(format!(
                    "--vary {s}: the percentage must be in (0, 100)"
                )));
            }
            Dist::Normal {
                relative: p / 100.0,
            }
        } else {
            return Err(bad());
        };
        Ok(Vary { param, dist })
    }
}

/// A fitted rig's uncertainty, from `rigscope identify --format json`:
/// the values, the standard deviations of their logarithms and the
/// correlation of the log-parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Fit {
    pub keys: Vec<String>,
    pub values: Vec<f64>,
    pub sd_ln: Vec<f64>,
    pub correlation: Vec<Vec<f64>>,
}

impl Fit {
    /// Read the JSON `identify` prints. Result names (`bl_tm`) map to the
    /// rig's keys (`harvester.bl_tm`); a parameter without a standard
    /// error (not identifiable) stays at its value.
    pub fn from_identify_json(text: &str, rig: &crate::rig::Rig) -> Result<Fit, StudyError> {
        let bad = |why: String| StudyError::Setting(format!("--from-fit: {why}"));
        let v: serde_json::Value =
            serde_json::from_str(text).map_err(|e| bad(format!("not JSON: {e}")))?;
        let params = v["parameters"]
            .as_object()
            .ok_or_else(|| bad("no \"parameters\" object".into()))?;
        let keys_of_rig = rig.numeric_keys();
        let mut fit = Fit {
            keys: Vec::new(),
            values: Vec::new(),
            sd_ln: Vec::new(),
            correlation: Vec::new(),
        };
        for (name, p) in params {
            let key = keys_of_rig
                .iter()
                .find(|k| *k == name || k.rsplit('.').next() == Some(name.as_str()))
                .ok_or_else(|| bad(format!("parameter {name} is not a key of the rig")))?;
            let value = p["value"]
                .as_f64()
                .ok_or_else(|| bad(format!("{name} has no value")))?;
            let sd = p["std"].as_f64().unwrap_or(0.0);
            fit.keys.push(key.clone());
            fit.values.push(value);
            fit.sd_ln.push(if value > 0.0 { sd / value } else { 0.0 });
        }
        let n = fit.keys.len();
        let rows = v["correlation"]
            .as_array()
            .ok_or_else(|| bad("no \"correlation\" matrix".into()))?;
        for (i, row) in rows.iter().enumerate() {
            let row: Vec<f64> = row
                .as_array()
                .map(|r| {
                    r.iter()
                        .map(|x| x.as_f64().unwrap_or(if i == 0 { 1.0 } else { 0.0 }))
                        .collect()
                })
                .unwrap_or_default();
            fit.correlation.push(row);
        }
        if fit.correlation.len() != n || fit.correlation.iter().any(|r| r.len() != n) {
            return Err(bad(format!("the correlation matrix is not {n} x {n}")));
        }
        Ok(fit)
    }

    /// Lower Cholesky factor of the log-parameter covariance (a tiny
    /// ridge keeps a rounded, printed correlation positive definite).
    fn factor(&self) -> Result<DMatrix<f64>, StudyError> {
        let n = self.keys.len();
        let cov = DMatrix::from_fn(n, n, |i, j| {
            let r = if i == j { 1.0 } else { self.correlation[i][j] };
            let r = if r.is_finite() { r } else { 0.0 };
            r * self.sd_ln[i] * self.sd_ln[j]
                + if i == j {
                    1e-12 * self.sd_ln[i].powi(2) + 1e-300
                } else {
                    0.0
                }
        });
        cov.cholesky().map(|c| c.l()).ok_or_else(|| {
            StudyError::Setting("--from-fit: the covariance is not positive definite".into())
        })
    }
}

/// What varies.
#[derive(Clone, Debug)]
pub enum Source {
    Vary(Vec<Vary>),
    Fit(Fit),
}

#[derive(Clone, Debug)]
pub struct Spec {
    pub source: Source,
    pub samples: usize,
    pub seed: u64,
    pub fixed: Point,
    pub band: Band,
}

/// Percentiles and moments of one metric over the samples.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Summary {
    pub p5: f64,
    pub p50: f64,
    pub p95: f64,
    pub mean: f64,
    pub std: f64,
    pub min: f64,
    pub max: f64,
}

/// Spearman rank correlation of one varied parameter with the metrics.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Ranking {
    pub param: String,
    pub peak_freq_hz: f64,
    pub peak_power_w: f64,
    pub bandwidth_hz: f64,
}

#[derive(Clone, Debug)]
pub struct MonteCarlo {
    pub params: Vec<String>,
    pub freqs: Vec<f64>,
    /// Power ratio percentiles per frequency, W/m^2.
    pub p5: Vec<f64>,
    pub p50: Vec<f64>,
    pub p95: Vec<f64>,
    /// The unvaried rig's curve.
    pub nominal: Vec<f64>,
    /// Summaries of every metric, in [`metrics::NAMES`] order.
    pub summaries: Vec<(&'static str, Summary)>,
    /// By the largest |rank correlation| with peak power first.
    pub ranking: Vec<Ranking>,
    pub samples: usize,
}

/// Standard normal (Box-Muller).
fn gauss(rng: &mut impl RngExt) -> f64 {
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Every sample's varied values, in `params` order.
fn draw(base: &Base, spec: &Spec) -> Result<(Vec<Param>, Vec<Vec<f64>>), StudyError> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(spec.seed);
    match &spec.source {
        Source::Vary(vary) => {
            let means = vary
                .iter()
                .map(|v| v.param.base_value(base))
                .collect::<Result<Vec<_>, _>>()?;
            let rows = (0..spec.samples)
                .map(|_| {
                    vary.iter()
                        .zip(&means)
                        .map(|(v, &mean)| match v.dist {
                            Dist::Uniform { lo, hi } => rng.random_range(lo..hi),
                            Dist::Normal { relative } => loop {
                                let x = mean * (1.0 + relative * gauss(&mut rng));
                                if x > 0.0 || mean <= 0.0 {
                                    break x;
                                }
                            },
                        })
                        .collect()
                })
                .collect();
            Ok((vary.iter().map(|v| v.param.clone()).collect(), rows))
        }
        Source::Fit(fit) => fit.draw_with(spec.samples, &mut rng),
    }
}

impl Fit {
    /// `samples` rigs' values of the fitted keys, drawn log-normally with
    /// the fit's covariance, seeded.
    pub fn draw(
        &self,
        samples: usize,
        seed: u64,
    ) -> Result<(Vec<Param>, Vec<Vec<f64>>), StudyError> {
        self.draw_with(samples, &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed))
    }

    fn draw_with(
        &self,
        samples: usize,
        rng: &mut impl RngExt,
    ) -> Result<(Vec<Param>, Vec<Vec<f64>>), StudyError> {
        let l = self.factor()?;
        let n = self.keys.len();
        let rows = (0..samples)
            .map(|_| {
                let z = nalgebra::DVector::from_fn(n, |_, _| gauss(rng));
                let d = &l * z;
                (0..n).map(|i| self.values[i] * d[i].exp()).collect()
            })
            .collect();
        Ok((
            self.keys.iter().map(|k| Param::Key(k.clone())).collect(),
            rows,
        ))
    }
}

/// One sample: its metrics and its power-ratio curve.
fn sample(
    base: &Base,
    spec: &Spec,
    point: &Point,
    freqs: &[f64],
) -> Result<(Metrics, Vec<f64>), StudyError> {
    let label = describe(point);
    let rig = base.rig_at(point)?;
    let model = Model::from_rig(&rig).map_err(|source| StudyError::Model {
        point: label.clone(),
        source,
    })?;
    let m = metrics::evaluate_checked(&model, &spec.band, &label)?;
    let a2 = spec.band.amplitude_m * spec.band.amplitude_m;
    let curve = metrics::power_curve(&model.ss, &spec.band, freqs)
        .into_iter()
        .map(|p| p / a2)
        .collect();
    Ok((m, curve))
}

/// Run the Monte Carlo study.
pub fn run(base: &Base, spec: &Spec, runner: &impl Runner) -> Result<MonteCarlo, StudyError> {
    spec.band.check()?;
    if spec.samples < 2 {
        return Err(StudyError::Setting("--samples must be at least 2".into()));
    }
    let (params, rows) = draw(base, spec)?;
    if params.is_empty() {
        return Err(StudyError::Setting(
            "nothing varies: give --vary or --from-fit".into(),
        ));
    }
    let freqs = spec.band.freqs();
    let point = |row: &[f64]| -> Point {
        let mut p = spec.fixed.clone();
        p.extend(params.iter().cloned().zip(row.iter().copied()));
        p
    };
    let results = runner.run(rows.len(), |i| sample(base, spec, &point(&rows[i]), &freqs));
    let results = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    let (_, nominal) = sample(base, spec, &spec.fixed, &freqs)?;
    let mut p5 = Vec::with_capacity(freqs.len());
    let mut p50 = Vec::with_capacity(freqs.len());
    let mut p95 = Vec::with_capacity(freqs.len());
    let mut column = Vec::with_capacity(results.len());
    for k in 0..freqs.len() {
        column.clear();
        column.extend(results.iter().map(|(_, c)| c[k]));
        column.sort_by(f64::total_cmp);
        p5.push(percentile(&column, 5.0));
        p50.push(percentile(&column, 50.0));
        p95.push(percentile(&column, 95.0));
    }
    let metric = |name: &str| -> Vec<f64> {
        results
            .iter()
            .map(|(m, _)| m.get(name).unwrap_or(f64::NAN))
            .collect()
    };
    let summaries = metrics::NAMES
        .iter()
        .map(|&n| (n, summary(&metric(n))))
        .collect();
    let rho = |j: usize, name: &str| {
        spearman(
            &rows.iter().map(|r| r[j]).collect::<Vec<_>>(),
            &metric(name),
        )
    };
    let mut ranking: Vec<Ranking> = params
        .iter()
        .enumerate()
        .map(|(j, p)| Ranking {
            param: p.name().to_string(),
            peak_freq_hz: rho(j, "peak_freq_hz"),
            peak_power_w: rho(j, "peak_power_w"),
            bandwidth_hz: rho(j, "bandwidth_hz"),
        })
        .collect();
    ranking.sort_by(|a, b| b.peak_power_w.abs().total_cmp(&a.peak_power_w.abs()));
    Ok(MonteCarlo {
        params: params.iter().map(|p| p.name().to_string()).collect(),
        freqs,
        p5,
        p50,
        p95,
        nominal,
        summaries,
        ranking,
        samples: rows.len(),
    })
}

/// Linear interpolation between order statistics of `sorted`.
pub fn percentile(sorted: &[f64], pct: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = pct / 100.0 * (sorted.len() - 1) as f64;
    let i = pos.floor() as usize;
    let j = (i + 1).min(sorted.len() - 1);
    sorted[i] + (sorted[j] - sorted[i]) * (pos - i as f64)
}

fn summary(values: &[f64]) -> Summary {
    let mut s = values.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len() as f64;
    let mean = s.iter().sum::<f64>() / n;
    let var = s.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    Summary {
        p5: percentile(&s, 5.0),
        p50: percentile(&s, 50.0),
        p95: percentile(&s, 95.0),
        mean,
        std: var.sqrt(),
        min: s[0],
        max: s[s.len() - 1],
    }
}

/// Ranks from 1, ties averaged.
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        let avg = 0.5 * (i + j) as f64 + 1.0;
        for &k in &idx[i..=j] {
            r[k] = avg;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation (0 where either side is constant).
pub fn spearman(a: &[f64], b: &[f64]) -> f64 {
    let (ra, rb) = (ranks(a), ranks(b));
    let n = ra.len() as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let cov: f64 = ra.iter().zip(&rb).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = ra.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = rb.iter().map(|y| (y - mb).powi(2)).sum();
    if va == 0.0 || vb == 0.0 {
        0.0
    } else {
        cov / (va * vb).sqrt()
    }
}

impl MonteCarlo {
    pub fn summary(&self, name: &str) -> Option<&Summary> {
        self.summaries
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, s)| s)
    }

    pub fn to_json(&self) -> serde_json::Value {
        let summaries: serde_json::Map<String, serde_json::Value> = self
            .summaries
            .iter()
            .map(|(n, s)| {
                (
                    (*n).to_string(),
                    serde_json::to_value(s).unwrap_or_default(),
                )
            })
            .collect();
        serde_json::json!({
            "params": self.params,
            "samples": self.samples,
            "freq_hz": self.freqs,
            "power_ratio_w_per_m2": {"p5": self.p5, "p50": self.p50, "p95": self.p95, "nominal": self.nominal},
            "metrics": summaries,
            "sensitivity": self.ranking,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spearman_of_monotone_and_reversed() {
        let a = [1.0, 2.0, 3.0, 4.0];
        assert!((spearman(&a, &[10.0, 20.0, 25.0, 100.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&a, &[4.0, 3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        assert_eq!(spearman(&a, &[1.0; 4]), 0.0);
    }

    #[test]
    fn percentiles_interpolate() {
        let s = [0.0, 10.0, 20.0, 30.0, 40.0];
        assert_eq!(percentile(&s, 50.0), 20.0);
        assert!((percentile(&s, 5.0) - 2.0).abs() < 1e-12);
    }
}
