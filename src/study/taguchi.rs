//! `study taguchi`: a Taguchi orthogonal-array study (thesis section 5.3,
//! Tables 5.1-5.6): each factor at two or three levels, one run per row of
//! the array (L4, L8 or L9), the level averages and effects of each
//! target metric, the best run, and a confirmation run at the best level
//! of every factor.
//!
//! This module owns the arrays, the factors and the arithmetic of Table
//! 5.4; it must not format, draw or run the evaluations itself (they go
//! through the caller's [`Runner`]).

use super::metrics::{self, Band, Metrics};
use super::params::{Base, Param, Point};
use super::{Runner, StudyError, sweep};

/// An orthogonal array.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Design {
    /// 4 runs, 3 two-level columns.
    L4,
    /// 8 runs, 7 two-level columns: the array of Table 5.2 / 5.4.
    L8,
    /// 9 runs, 4 three-level columns.
    L9,
}

/// The standard arrays, levels counted from 1 (Taguchi's tables; L8 as
/// the thesis prints it in Table 5.4, column 1 slowest).
const L4: [&[u8]; 4] = [&[1, 1, 1], &[1, 2, 2], &[2, 1, 2], &[2, 2, 1]];
const L8: [&[u8]; 8] = [
    &[1, 1, 1, 1, 1, 1, 1],
    &[1, 1, 1, 2, 2, 2, 2],
    &[1, 2, 2, 1, 1, 2, 2],
    &[1, 2, 2, 2, 2, 1, 1],
    &[2, 1, 2, 1, 2, 1, 2],
    &[2, 1, 2, 2, 1, 2, 1],
    &[2, 2, 1, 1, 2, 2, 1],
    &[2, 2, 1, 2, 1, 1, 2],
];
const L9: [&[u8]; 9] = [
    &[1, 1, 1, 1],
    &[1, 2, 2, 2],
    &[1, 3, 3, 3],
    &[2, 1, 2, 3],
    &[2, 2, 3, 1],
    &[2, 3, 1, 2],
    &[3, 1, 3, 2],
    &[3, 2, 1, 3],
    &[3, 3, 2, 1],
];

impl Design {
    pub fn parse(s: &str) -> Result<Design, StudyError> {
        match s.to_ascii_uppercase().as_str() {
            "L4" => Ok(Design::L4),
            "L8" => Ok(Design::L8),
            "L9" => Ok(Design::L9),
            _ => Err(StudyError::Setting(format!(
                "unknown design {s}: L4 (3 factors, 2 levels), L8 (7 factors, 2 levels) \
                 or L9 (4 factors, 3 levels)"
            ))),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Design::L4 => "L4",
            Design::L8 => "L8",
            Design::L9 => "L9",
        }
    }

    /// The rows of the array: one run each, one level per column.
    pub fn rows(self) -> &'static [&'static [u8]] {
        match self {
            Design::L4 => &L4,
            Design::L8 => &L8,
            Design::L9 => &L9,
        }
    }

    pub fn levels(self) -> usize {
        if self == Design::L9 { 3 } else { 2 }
    }

    pub fn columns(self) -> usize {
        self.rows()[0].len()
    }
}

/// One factor: a name, the keys it sets (the same value to each, e.g. the
/// front and rear struts), and its level values.
#[derive(Clone, Debug, PartialEq)]
pub struct Factor {
    pub name: String,
    pub params: Vec<Param>,
    pub levels: Vec<f64>,
}

impl Factor {
    /// `[NAME=]KEY[,KEY...]=L1,L2[,L3]`: `c2=model.front.c2_ns_per_m,
    /// model.rear.c2_ns_per_m=500,1500`. Without a NAME the factor is
    /// named after its first key.
    pub fn parse(s: &str, base: &Base) -> Result<Factor, StudyError> {
        let bad = |why: &str| {
            StudyError::Setting(format!(
                "--factor {s}: {why} (expected [NAME=]KEY[,KEY...]=LEVEL1,LEVEL2[,LEVEL3])"
            ))
        };
        let (head, levels) = s.rsplit_once('=').ok_or_else(|| bad("no levels"))?;
        let (name, keys) = match head.split_once('=') {
            Some((name, keys)) => (Some(name.trim()), keys),
            None => (None, head),
        };
        let params = keys
            .split(',')
            .map(|k| Param::parse(k.trim(), &base.rig))
            .collect::<Result<Vec<_>, _>>()?;
        let levels = levels
            .split(',')
            .map(|v| v.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<Vec<f64>>>()
            .ok_or_else(|| bad("a level is not a finite number"))?;
        let name = match name {
            Some("") => return Err(bad("an empty NAME")),
            Some(n) => n.to_string(),
            None => params[0].name().to_string(),
        };
        Ok(Factor {
            name,
            params,
            levels,
        })
    }

    /// This factor's values at `level` (from 1).
    fn point(&self, level: u8) -> Point {
        let v = self.levels[level as usize - 1];
        self.params.iter().map(|p| (p.clone(), v)).collect()
    }
}

/// A Taguchi study.
#[derive(Clone, Debug)]
pub struct Spec {
    pub design: Design,
    /// One per column, from the first; columns left over are unassigned.
    pub factors: Vec<Factor>,
    /// Applied to every run before the factors.
    pub fixed: Point,
    pub band: Band,
    /// The target metrics; the first picks the best run and the best levels.
    pub targets: Vec<&'static str>,
}

/// The level averages and effects of one target metric (Table 5.4).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Effects {
    pub metric: &'static str,
    /// Per factor, the mean of the metric over the runs at each level.
    pub averages: Vec<Vec<f64>>,
    /// Per factor, the average at the last level minus that at the first
    /// (Table 5.4's "Effect": Average (2) - Average (1)).
    pub effects: Vec<f64>,
    /// Per factor, the highest level average minus the lowest (Taguchi's
    /// delta; |effect| for two levels).
    pub deltas: Vec<f64>,
    /// Factor indices by delta, largest first.
    pub ranking: Vec<usize>,
    /// The mean over every run.
    pub grand_mean: f64,
}

/// The run at the best level of every factor.
#[derive(Clone, Debug, PartialEq)]
pub struct Confirmation {
    /// The level (from 1) of each factor.
    pub levels: Vec<u8>,
    pub metrics: Metrics,
    /// The array's run with the same levels, if there is one.
    pub same_as_run: Option<usize>,
}

/// The study's result.
#[derive(Clone, Debug)]
pub struct Taguchi {
    pub design: Design,
    pub factors: Vec<Factor>,
    /// The array's rows, cut to the assigned columns.
    pub array: Vec<Vec<u8>>,
    pub metrics: Vec<Metrics>,
    /// One per target.
    pub effects: Vec<Effects>,
    /// The run with the highest first target (0-based).
    pub best: usize,
    pub confirmation: Confirmation,
}

fn check(spec: &Spec) -> Result<(), StudyError> {
    let d = spec.design;
    if spec.factors.is_empty() || spec.factors.len() > d.columns() {
        return Err(StudyError::Setting(format!(
            "{} takes 1 to {} factors, got {}",
            d.name(),
            d.columns(),
            spec.factors.len()
        )));
    }
    for f in &spec.factors {
        if f.levels.len() != d.levels() {
            return Err(StudyError::Setting(format!(
                "factor {} has {} levels; {} needs {}",
                f.name,
                f.levels.len(),
                d.name(),
                d.levels()
            )));
        }
    }
    if spec.targets.is_empty() {
        return Err(StudyError::Setting("a Taguchi study needs a metric".into()));
    }
    spec.band.check()
}

/// The point of the run at `levels` (one per factor).
fn run_point(spec: &Spec, levels: &[u8]) -> Point {
    let mut p = spec.fixed.clone();
    for (f, &l) in spec.factors.iter().zip(levels) {
        p.extend(f.point(l));
    }
    p
}

/// Run the study: every row of the array, then the confirmation run.
pub fn run(base: &Base, spec: &Spec, runner: &impl Runner) -> Result<Taguchi, StudyError> {
    check(spec)?;
    let n = spec.factors.len();
    let array: Vec<Vec<u8>> = spec.design.rows().iter().map(|r| r[..n].to_vec()).collect();
    let results = runner.run(array.len(), |i| {
        sweep::evaluate_point(base, &spec.band, &run_point(spec, &array[i]))
    });
    let metrics = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    let effects: Vec<Effects> = spec
        .targets
        .iter()
        .map(|&t| effects(t, &array, &metrics, spec.design.levels()))
        .collect();
    let best = sweep::best_index(&metrics, spec.targets[0]);
    let primary = &effects[0];
    let levels: Vec<u8> = primary
        .averages
        .iter()
        .map(|avg| {
            let i = (0..avg.len())
                .max_by(|&a, &b| avg[a].total_cmp(&avg[b]))
                .unwrap_or(0);
            i as u8 + 1
        })
        .collect();
    let confirmed = sweep::evaluate_point(base, &spec.band, &run_point(spec, &levels))?;
    let same_as_run = array.iter().position(|r| *r == levels);
    Ok(Taguchi {
        design: spec.design,
        factors: spec.factors.clone(),
        array,
        metrics,
        effects,
        best,
        confirmation: Confirmation {
            levels,
            metrics: confirmed,
            same_as_run,
        },
    })
}

/// Level averages, effects and deltas of `metric` (Table 5.4).
pub fn effects(
    metric: &'static str,
    array: &[Vec<u8>],
    runs: &[Metrics],
    levels: usize,
) -> Effects {
    let y: Vec<f64> = runs
        .iter()
        .map(|m| m.get(metric).unwrap_or(f64::NAN))
        .collect();
    let factors = array.first().map_or(0, Vec::len);
    let averages: Vec<Vec<f64>> = (0..factors)
        .map(|j| {
            (1..=levels as u8)
                .map(|l| {
                    let at: Vec<f64> = array
                        .iter()
                        .zip(&y)
                        .filter(|(row, _)| row[j] == l)
                        .map(|(_, v)| *v)
                        .collect();
                    at.iter().sum::<f64>() / at.len() as f64
                })
                .collect()
        })
        .collect();
    let effects: Vec<f64> = averages.iter().map(|a| a[a.len() - 1] - a[0]).collect();
    let deltas: Vec<f64> = averages
        .iter()
        .map(|a| {
            let hi = a.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let lo = a.iter().copied().fold(f64::INFINITY, f64::min);
            hi - lo
        })
        .collect();
    let mut ranking: Vec<usize> = (0..factors).collect();
    ranking.sort_by(|&a, &b| deltas[b].total_cmp(&deltas[a]));
    Effects {
        metric,
        averages,
        effects,
        deltas,
        ranking,
        grand_mean: y.iter().sum::<f64>() / y.len() as f64,
    }
}

impl Taguchi {
    /// The JSON of `--format json`.
    pub fn to_json(&self) -> serde_json::Value {
        let names: Vec<&str> = self.factors.iter().map(|f| f.name.as_str()).collect();
        let factors: Vec<serde_json::Value> = self
            .factors
            .iter()
            .map(|f| {
                serde_json::json!({
                    "name": f.name,
                    "keys": f.params.iter().map(Param::name).collect::<Vec<_>>(),
                    "levels": f.levels,
                })
            })
            .collect();
        let values: Vec<Vec<f64>> = self
            .array
            .iter()
            .map(|row| {
                row.iter()
                    .zip(&self.factors)
                    .map(|(&l, f)| f.levels[l as usize - 1])
                    .collect()
            })
            .collect();
        let column = |name: &str| -> Vec<f64> {
            self.metrics
                .iter()
                .map(|m| m.get(name).unwrap_or(f64::NAN))
                .collect()
        };
        let runs: serde_json::Map<String, serde_json::Value> = metrics::NAMES
            .iter()
            .map(|&n| (n.to_string(), serde_json::json!(column(n))))
            .collect();
        let effects: serde_json::Map<String, serde_json::Value> = self
            .effects
            .iter()
            .map(|e| {
                let ranking: Vec<&str> = e.ranking.iter().map(|&i| names[i]).collect();
                let v = serde_json::json!({
                    "averages": e.averages,
                    "effects": e.effects,
                    "deltas": e.deltas,
                    "ranking": ranking,
                    "grand_mean": e.grand_mean,
                });
                (e.metric.to_string(), v)
            })
            .collect();
        let c = &self.confirmation;
        serde_json::json!({
            "design": self.design.name(),
            "factors": factors,
            "array": self.array,
            "values": values,
            "metrics": runs,
            "effects": effects,
            "best": {"run": self.best + 1, "metrics": self.metrics[self.best]},
            "confirmation": {
                "levels": c.levels,
                "metrics": c.metrics,
                "same_as_run": c.same_as_run.map(|i| i + 1),
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arrays_are_orthogonal() {
        // Every pair of columns holds every pair of levels equally often.
        for d in [Design::L4, Design::L8, Design::L9] {
            let rows = d.rows();
            let l = d.levels() as u8;
            let per_pair = rows.len() / (d.levels() * d.levels());
            for a in 0..d.columns() {
                for b in a + 1..d.columns() {
                    for x in 1..=l {
                        for y in 1..=l {
                            let n = rows.iter().filter(|r| r[a] == x && r[b] == y).count();
                            assert_eq!(n, per_pair, "{d:?} columns {a} {b} levels {x} {y}");
                        }
                    }
                }
            }
        }
    }

    fn run_with(values: &[f64]) -> Vec<Metrics> {
        values
            .iter()
            .map(|&v| Metrics {
                peak_power_w: v,
                peak_freq_hz: 1.0,
                power_ratio_w_per_m2: v,
                bandwidth_hz: 1.0,
                c_e_ns_per_m: 1.0,
                relative_displacement_m: 1.0,
                top_acceleration_m_per_s2: 1.0,
            })
            .collect()
    }

    #[test]
    fn effects_reproduce_table_5_4_from_table_5_3() {
        // Table 5.3's power ratios through Table 5.4's arithmetic give its
        // "Average" and "Effect" lines (the thesis's own numbers agree).
        let table_5_3 = [
            12200.0, 296000.0, 3247.0, 527000.0, 244700.0, 241000.0, 67.8, 970000.0,
        ];
        let array: Vec<Vec<u8>> = L8.iter().map(|r| r.to_vec()).collect();
        let e = effects("power_ratio_w_per_m2", &array, &run_with(&table_5_3), 2);
        let avg1 = [
            209611.75, 198475.0, 319566.95, 65053.7, 306611.75, 438475.0, 195066.95,
        ];
        let effect = [
            154330.2, 176603.7, -65580.2, 443446.3, -39669.8, -303396.3, 183419.8,
        ];
        for j in 0..7 {
            assert!(
                (e.averages[j][0] - avg1[j]).abs() < 0.01,
                "factor {j}: {:?}",
                e.averages[j]
            );
            assert!(
                (e.effects[j] - effect[j]).abs() < 0.1,
                "factor {j}: {}",
                e.effects[j]
            );
        }
        // Generator constant (column 4) first, coil resistance second.
        assert_eq!(&e.ranking[..2], &[3, 5]);
    }
}
