//! `study sweep`: the metrics over a grid of one or two parameters (thesis
//! Fig 3.12, 3.16, 3.17), and the best point of the grid.
//!
//! This module owns the grid and its result; it must not format or draw.

use super::metrics::{self, Band, Metrics};
use super::params::{Base, Param, Point, describe};
use super::{Runner, StudyError};
use crate::model::Model;

/// One swept parameter: `points` values from `from` to `to`.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub param: Param,
    pub from: f64,
    pub to: f64,
    pub points: usize,
    /// Logarithmic spacing (both ends > 0).
    pub log: bool,
}

impl Axis {
    pub fn values(&self) -> Result<Vec<f64>, StudyError> {
        let name = self.param.name();
        if self.points < 1 || !self.from.is_finite() || !self.to.is_finite() {
            return Err(StudyError::Setting(format!(
                "{name}: need finite --from/--to and at least one point"
            )));
        }
        if self.log && !(self.from > 0.0 && self.to > 0.0) {
            return Err(StudyError::Setting(format!(
                "{name}: --log needs both ends > 0, got {} and {}",
                self.from, self.to
            )));
        }
        if self.points == 1 {
            return Ok(vec![self.from]);
        }
        let last = (self.points - 1) as f64;
        Ok((0..self.points)
            .map(|i| {
                let t = i as f64 / last;
                if self.log {
                    self.from * (self.to / self.from).powf(t)
                } else {
                    self.from + (self.to - self.from) * t
                }
            })
            .collect())
    }
}

/// A sweep: one or two axes, fixed values applied at every point, the band.
#[derive(Clone, Debug)]
pub struct Spec {
    pub axes: Vec<Axis>,
    /// Applied at every point before the axes (e.g. `--scale windings=10`).
    pub fixed: Point,
    pub band: Band,
    /// The metric `best` maximises.
    pub best_by: &'static str,
}

/// The grid and its metrics. Points run over the first axis slowest.
#[derive(Clone, Debug)]
pub struct Sweep {
    pub params: Vec<String>,
    /// Each axis's values.
    pub axes: Vec<Vec<f64>>,
    /// One row per point: the value of each axis.
    pub values: Vec<Vec<f64>>,
    pub metrics: Vec<Metrics>,
    pub best: usize,
    pub best_by: &'static str,
}

/// Evaluate the rig at `point` (fixed values, then the point's).
pub fn evaluate_point(
    base: &Base,
    band: &Band,
    point: &[(Param, f64)],
) -> Result<Metrics, StudyError> {
    let label = describe(point);
    let rig = base.rig_at(point)?;
    let model = Model::from_rig(&rig).map_err(|source| StudyError::Model {
        point: label.clone(),
        source,
    })?;
    metrics::evaluate_checked(&model, band, &label)
}

/// Run the sweep.
pub fn run(base: &Base, spec: &Spec, runner: &impl Runner) -> Result<Sweep, StudyError> {
    spec.band.check()?;
    if spec.axes.is_empty() || spec.axes.len() > 2 {
        return Err(StudyError::Setting(
            "a sweep takes one or two parameters".into(),
        ));
    }
    let axes = spec
        .axes
        .iter()
        .map(Axis::values)
        .collect::<Result<Vec<_>, _>>()?;
    let values: Vec<Vec<f64>> = match axes.as_slice() {
        [a] => a.iter().map(|&v| vec![v]).collect(),
        [a, b] => a
            .iter()
            .flat_map(|&x| b.iter().map(move |&y| vec![x, y]))
            .collect(),
        _ => unreachable!("checked above"),
    };
    let point = |row: &[f64]| -> Point {
        let mut p = spec.fixed.clone();
        p.extend(
            spec.axes
                .iter()
                .map(|a| a.param.clone())
                .zip(row.iter().copied()),
        );
        p
    };
    let results = runner.run(values.len(), |i| {
        evaluate_point(base, &spec.band, &point(&values[i]))
    });
    let metrics = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    let best = best_index(&metrics, spec.best_by);
    Ok(Sweep {
        params: spec
            .axes
            .iter()
            .map(|a| a.param.name().to_string())
            .collect(),
        axes,
        values,
        metrics,
        best,
        best_by: spec.best_by,
    })
}

/// Index of the highest `metric` (the first of equals).
pub fn best_index(metrics: &[Metrics], metric: &str) -> usize {
    let value = |m: &Metrics| m.get(metric).unwrap_or(f64::NEG_INFINITY);
    let mut best = 0;
    for (i, m) in metrics.iter().enumerate() {
        if value(m) > value(&metrics[best]) {
            best = i;
        }
    }
    best
}

impl Sweep {
    /// Where `metric` crosses `value` on a two-parameter grid: for each
    /// value of the first parameter, the second's at every crossing
    /// (linear between grid points), e.g. the damping constraint C_e =
    /// 6250 Ns/m of Fig 3.17. Empty for a one-parameter sweep.
    pub fn level_line(&self, metric: &str, value: f64) -> Vec<(f64, f64)> {
        let [x, y] = self.axes.as_slice() else {
            return Vec::new();
        };
        let z = self.column(metric);
        let mut line = Vec::new();
        for (i, &xi) in x.iter().enumerate() {
            let row = &z[i * y.len()..(i + 1) * y.len()];
            for j in 1..y.len() {
                let (a, b) = (row[j - 1] - value, row[j] - value);
                if a.is_finite() && b.is_finite() && a * b <= 0.0 && a != b {
                    let t = a / (a - b);
                    line.push((xi, y[j - 1] + t * (y[j] - y[j - 1])));
                    break;
                }
            }
        }
        line
    }

    /// The values of one metric over the points.
    pub fn column(&self, metric: &str) -> Vec<f64> {
        self.metrics
            .iter()
            .map(|m| m.get(metric).unwrap_or(f64::NAN))
            .collect()
    }

    /// `{"params":[...],"values":[[...]],"metrics":{...},"best":{...}}`.
    pub fn to_json(&self, laws: &[&str]) -> serde_json::Value {
        let mut metrics = serde_json::Map::new();
        for name in metrics::NAMES {
            metrics.insert(name.into(), self.column(name).into());
        }
        let best = &self.metrics[self.best];
        let best_params: serde_json::Map<String, serde_json::Value> = self
            .params
            .iter()
            .cloned()
            .zip(self.values[self.best].iter().map(|&v| v.into()))
            .collect();
        serde_json::json!({
            "params": self.params,
            "values": self.values,
            "metrics": metrics,
            "best": {
                "by": self.best_by,
                "index": self.best,
                "params": best_params,
                "metrics": best,
            },
            "laws": laws,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::InputPattern;
    use crate::rig::Rig;
    use crate::study::{At, Serial};

    #[test]
    fn two_axes_run_the_first_slowest() {
        let text = include_str!("../../rigs/thesis-2dof-halbach.toml");
        let base = Base::new(Rig::parse(text, "<t>", &[]).unwrap(), None).unwrap();
        let axis = |k: &str, from, to| Axis {
            param: Param::Key(k.into()),
            from,
            to,
            points: 3,
            log: false,
        };
        let spec = Spec {
            axes: vec![
                axis("harvester.bl_tm", 1.0, 5.0),
                axis("harvester.load_resistance_ohm", 5.0, 15.0),
            ],
            fixed: Vec::new(),
            band: Band {
                from_hz: 1.0,
                to_hz: 30.0,
                points: 200,
                amplitude_m: 0.002,
                at: At::Highest,
                pattern: InputPattern::Road { speed_m_per_s: 5.0 },
                power: Default::default(),
            },
            best_by: "peak_power_w",
        };
        let s = run(&base, &spec, &Serial).unwrap();
        assert_eq!(s.values.len(), 9);
        assert_eq!(s.values[1], vec![1.0, 10.0]);
        assert_eq!(s.values[3], vec![3.0, 5.0]);
        let c_e = s.column("c_e_ns_per_m");
        assert!((c_e[3] - 9.0 / 15.0).abs() < 1e-12);
        let p = s.column("peak_power_w");
        assert!(p.iter().all(|&v| v <= p[s.best]));
        // C_e = Bl^2 / (10 + R) = 0.5 only at Bl = 3 within the grid, at R
        // = 8 (8.33 between the grid's 5 and 10 ohm, linearly).
        let line = s.level_line("c_e_ns_per_m", 0.5);
        assert_eq!(line.len(), 1, "{line:?}");
        assert_eq!(line[0].0, 3.0);
        assert!((line[0].1 - 8.0).abs() < 0.5, "{line:?}");
    }
}
