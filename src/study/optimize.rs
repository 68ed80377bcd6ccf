//! `study optimize`: maximise a metric over parameters within bounds,
//! under equality and inequality constraints on metrics (thesis Fig
//! 3.17-3.18: the most power at a required damping C_e; Fig 3.11, 4.42:
//! the matched load).
//!
//! An equality constraint is met exactly by solving for the last bounded
//! parameter (bisection on a bracket found by scanning its bounds), so the
//! search runs over the others: a grid, then a compass search from the
//! best grid point. Inequalities reject points. The sensitivity at the
//! optimum is the elasticity of the metric to each free parameter, with
//! the equality kept. This module owns the search; it must not format.

use super::metrics::{self, Band, Metrics};
use super::params::{Base, Param, Point, describe};
use super::sweep::evaluate_point;
use super::{Runner, StudyError};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Relation {
    Eq,
    AtLeast,
    AtMost,
}

/// `metric=value`, `metric>=value` or `metric<=value`.
#[derive(Clone, Debug, PartialEq)]
pub struct Constraint {
    pub metric: &'static str,
    pub relation: Relation,
    pub value: f64,
}

impl std::str::FromStr for Constraint {
    type Err = StudyError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (split, relation, len) = if let Some(i) = s.find(">=") {
            (i, Relation::AtLeast, 2)
        } else if let Some(i) = s.find("<=") {
            (i, Relation::AtMost, 2)
        } else if let Some(i) = s.find('=') {
            (i, Relation::Eq, 1)
        } else {
            return Err(StudyError::Setting(format!(
                "--constraint {s}: expected METRIC=V, METRIC>=V or METRIC<=V"
            )));
        };
        let metric = metrics::check_name(s[..split].trim())?;
        let text = s[split + len..].trim();
        let value: f64 = text.parse().map_err(|_| {
            StudyError::Setting(format!("--constraint {s}: {text} is not a number"))
        })?;
        if !value.is_finite() {
            return Err(StudyError::Setting(format!("--constraint {s}: not finite")));
        }
        Ok(Constraint {
            metric,
            relation,
            value,
        })
    }
}

impl std::fmt::Display for Constraint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let op = match self.relation {
            Relation::Eq => "=",
            Relation::AtLeast => ">=",
            Relation::AtMost => "<=",
        };
        write!(f, "{}{op}{}", self.metric, self.value)
    }
}

/// A parameter and its bounds.
#[derive(Clone, Debug, PartialEq)]
pub struct Bound {
    pub param: Param,
    pub lo: f64,
    pub hi: f64,
}

#[derive(Clone, Debug)]
pub struct Spec {
    pub bounds: Vec<Bound>,
    pub constraints: Vec<Constraint>,
    pub fixed: Point,
    pub band: Band,
    pub metric: &'static str,
    /// Grid points per free parameter before the local search.
    pub grid: usize,
}

/// How much the metric moves with one free parameter at the optimum.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Sensitivity {
    pub param: String,
    /// d ln(metric) / d ln(param), central difference at +-1 %.
    pub elasticity: f64,
    /// The metric with this parameter 10 % lower and higher (the
    /// equality re-solved), over the optimum's.
    pub ratio_minus_10_percent: f64,
    pub ratio_plus_10_percent: f64,
}

#[derive(Clone, Debug)]
pub struct Optimum {
    pub metric: &'static str,
    pub point: Vec<(String, f64)>,
    pub metrics: Metrics,
    pub sensitivity: Vec<Sensitivity>,
    /// Whether a parameter sits on a bound (the optimum may lie beyond).
    pub on_bound: Vec<String>,
    pub evaluations: usize,
}

/// One candidate: the full point and its metrics, or why it is out.
type Candidate = Option<(Vec<f64>, Metrics)>;

struct Problem<'a> {
    base: &'a Base,
    spec: &'a Spec,
    equality: Option<&'a Constraint>,
    evaluations: std::sync::atomic::AtomicUsize,
}

impl Problem<'_> {
    fn free(&self) -> &[Bound] {
        let n = self.spec.bounds.len() - usize::from(self.equality.is_some());
        &self.spec.bounds[..n]
    }

    fn metrics(&self, values: &[f64]) -> Result<Metrics, StudyError> {
        self.evaluations
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let mut point = self.spec.fixed.clone();
        point.extend(
            self.spec
                .bounds
                .iter()
                .map(|b| b.param.clone())
                .zip(values.iter().copied()),
        );
        evaluate_point(self.base, &self.spec.band, &point)
    }

    /// The full point for the free values (the equality solved), if it
    /// meets every constraint.
    fn candidate(&self, free: &[f64]) -> Result<Candidate, StudyError> {
        let mut values = free.to_vec();
        if let Some(eq) = self.equality {
            let last = &self.spec.bounds[self.spec.bounds.len() - 1];
            match self.solve(&values, last, eq)? {
                Some(v) => values.push(v),
                None => return Ok(None),
            }
        }
        let m = self.metrics(&values)?;
        let ok = self.spec.constraints.iter().all(|c| {
            let v = m.get(c.metric).unwrap_or(f64::NAN);
            match c.relation {
                Relation::Eq => true,
                Relation::AtLeast => v >= c.value,
                Relation::AtMost => v <= c.value,
            }
        });
        Ok(ok.then_some((values, m)))
    }

    /// The value of `last` in its bounds where `eq` holds.
    fn solve(
        &self,
        free: &[f64],
        last: &Bound,
        eq: &Constraint,
    ) -> Result<Option<f64>, StudyError> {
        let gap = |v: f64| -> Result<f64, StudyError> {
            let mut values = free.to_vec();
            values.push(v);
            let m = self.metrics(&values)?;
            Ok(m.get(eq.metric).unwrap_or(f64::NAN) - eq.value)
        };
        let scan = 16;
        let at = |k: usize| last.lo + (last.hi - last.lo) * k as f64 / scan as f64;
        let (mut a, mut ga) = (at(0), gap(at(0))?);
        for k in 1..=scan {
            let (b, gb) = (at(k), gap(at(k))?);
            if ga == 0.0 {
                return Ok(Some(a));
            }
            if ga.signum() != gb.signum() {
                let mut b = b;
                for _ in 0..48 {
                    let mid = 0.5 * (a + b);
                    let gm = gap(mid)?;
                    if gm.signum() == ga.signum() {
                        (a, ga) = (mid, gm);
                    } else {
                        b = mid;
                    }
                    if (b - a).abs() <= 1e-10 * b.abs().max(1e-300) {
                        break;
                    }
                }
                return Ok(Some(0.5 * (a + b)));
            }
            (a, ga) = (b, gb);
        }
        Ok(None)
    }

    fn score(&self, c: &Candidate) -> f64 {
        c.as_ref()
            .and_then(|(_, m)| m.get(self.spec.metric))
            .unwrap_or(f64::NEG_INFINITY)
    }
}

/// Check bounds and constraints: at most one equality, and a parameter
/// to solve it for.
fn check(spec: &Spec) -> Result<Option<&Constraint>, StudyError> {
    spec.band.check()?;
    if spec.bounds.is_empty() {
        return Err(StudyError::Setting(
            "optimize needs at least one --param".into(),
        ));
    }
    for b in &spec.bounds {
        if !(b.lo.is_finite() && b.hi.is_finite() && b.hi > b.lo) {
            return Err(StudyError::Setting(format!(
                "{}: need finite bounds with hi > lo, got {}..{}",
                b.param.name(),
                b.lo,
                b.hi
            )));
        }
    }
    let eqs: Vec<&Constraint> = spec
        .constraints
        .iter()
        .filter(|c| c.relation == Relation::Eq)
        .collect();
    match eqs.as_slice() {
        [] => Ok(None),
        [one] => Ok(Some(one)),
        _ => Err(StudyError::Setting(
            "at most one equality --constraint (it is solved for the last --param)".into(),
        )),
    }
}

/// The grid over the free parameters, each `n` values.
fn grid(free: &[Bound], n: usize) -> Vec<Vec<f64>> {
    let mut points = vec![Vec::new()];
    for b in free {
        let values: Vec<f64> = (0..n)
            .map(|k| b.lo + (b.hi - b.lo) * k as f64 / (n - 1).max(1) as f64)
            .collect();
        points = points
            .into_iter()
            .flat_map(|p| {
                values.iter().map(move |&v| {
                    let mut q = p.clone();
                    q.push(v);
                    q
                })
            })
            .collect();
    }
    points
}

/// Maximise `spec.metric`.
pub fn run(base: &Base, spec: &Spec, runner: &impl Runner) -> Result<Optimum, StudyError> {
    let equality = check(spec)?;
    let problem = Problem {
        base,
        spec,
        equality,
        evaluations: 0.into(),
    };
    let free = problem.free();
    let starts = grid(free, spec.grid.max(3));
    let results = runner.run(starts.len(), |i| problem.candidate(&starts[i]));
    let mut best: Candidate = None;
    let mut best_free = Vec::new();
    for (start, c) in starts.iter().zip(results) {
        let c = c?;
        if problem.score(&c) > problem.score(&best) {
            best = c;
            best_free = start.clone();
        }
    }
    if best.is_none() {
        return Err(StudyError::Infeasible {
            constraints: spec
                .constraints
                .iter()
                .map(|c| c.to_string())
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    let (best_free, best) = compass(&problem, best_free, best, spec.grid.max(3))?;
    let (values, metrics) = best.expect("a feasible start stays feasible");
    let sensitivity = sensitivities(
        &problem,
        &best_free,
        problem.score(&Some((values.clone(), metrics))),
    )?;
    let on_bound = spec
        .bounds
        .iter()
        .zip(&values)
        .filter(|(b, v)| {
            (**v - b.lo).abs() <= 1e-6 * (b.hi - b.lo) || (b.hi - **v).abs() <= 1e-6 * (b.hi - b.lo)
        })
        .map(|(b, _)| b.param.name().to_string())
        .collect();
    Ok(Optimum {
        metric: spec.metric,
        point: spec
            .bounds
            .iter()
            .map(|b| b.param.name().to_string())
            .zip(values)
            .collect(),
        metrics,
        sensitivity,
        on_bound,
        evaluations: problem
            .evaluations
            .load(std::sync::atomic::Ordering::Relaxed),
    })
}

/// Compass search from the best grid point: try a step up and down each
/// free parameter, move on improvement, else halve the steps.
fn compass(
    problem: &Problem,
    mut at: Vec<f64>,
    mut best: Candidate,
    grid: usize,
) -> Result<(Vec<f64>, Candidate), StudyError> {
    let free = problem.free();
    let mut steps: Vec<f64> = free
        .iter()
        .map(|b| (b.hi - b.lo) / (grid - 1) as f64)
        .collect();
    for _ in 0..400 {
        if free
            .iter()
            .zip(&steps)
            .all(|(b, s)| *s <= 1e-7 * (b.hi - b.lo))
        {
            break;
        }
        let mut moved = false;
        for k in 0..free.len() {
            for sign in [1.0, -1.0] {
                let mut trial = at.clone();
                trial[k] = (trial[k] + sign * steps[k]).clamp(free[k].lo, free[k].hi);
                if trial[k] == at[k] {
                    continue;
                }
                let c = problem.candidate(&trial)?;
                if problem.score(&c) > problem.score(&best) {
                    (at, best, moved) = (trial, c, true);
                    break;
                }
            }
        }
        if !moved {
            steps.iter_mut().for_each(|s| *s *= 0.5);
        }
    }
    Ok((at, best))
}

fn sensitivities(problem: &Problem, at: &[f64], f0: f64) -> Result<Vec<Sensitivity>, StudyError> {
    let free = problem.free();
    let mut out = Vec::new();
    for (k, b) in free.iter().enumerate() {
        let at_factor = |factor: f64| -> Result<f64, StudyError> {
            let mut p = at.to_vec();
            p[k] *= factor;
            Ok(problem.score(&problem.candidate(&p)?))
        };
        let (down, up) = (at_factor(0.99)?, at_factor(1.01)?);
        out.push(Sensitivity {
            param: b.param.name().to_string(),
            elasticity: (up - down) / (0.02 * f0),
            ratio_minus_10_percent: at_factor(0.9)? / f0,
            ratio_plus_10_percent: at_factor(1.1)? / f0,
        });
    }
    Ok(out)
}

impl Optimum {
    pub fn describe_point(&self) -> String {
        describe(
            &self
                .point
                .iter()
                .map(|(k, v)| (Param::Key(k.clone()), *v))
                .collect::<Vec<_>>(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::InputPattern;
    use crate::rig::Rig;
    use crate::study::{At, Serial};

    fn base() -> Base {
        let text = include_str!("../../rigs/thesis-2dof-halbach.toml");
        Base::new(Rig::parse(text, "<t>", &[]).unwrap(), Some(110.2)).unwrap()
    }

    fn band(at: At) -> Band {
        Band {
            from_hz: 1.0,
            to_hz: 30.0,
            points: 200,
            amplitude_m: 0.002,
            at,
            pattern: InputPattern::Road { speed_m_per_s: 5.0 },
            power: Default::default(),
        }
    }

    #[test]
    fn constraints_parse() {
        let c: Constraint = "c_e_ns_per_m=6250".parse().unwrap();
        assert_eq!(
            (c.metric, c.relation, c.value),
            ("c_e_ns_per_m", Relation::Eq, 6250.0)
        );
        let c: Constraint = "bandwidth_hz>=3".parse().unwrap();
        assert_eq!(c.relation, Relation::AtLeast);
        assert!("power>=3".parse::<Constraint>().is_err());
        assert!("bandwidth_hz>=x".parse::<Constraint>().is_err());
    }

    #[test]
    fn equality_is_met_by_the_last_parameter() {
        // C_e = (B l)^2 / (R + R_e l / l0) held at 10 Ns/m while B moves:
        // the solved l must give exactly that damping.
        let spec = Spec {
            bounds: vec![
                Bound {
                    param: Param::FieldT,
                    lo: 0.2,
                    hi: 1.0,
                },
                Bound {
                    param: Param::CoilLengthM,
                    lo: 20.0,
                    hi: 1000.0,
                },
            ],
            constraints: vec!["c_e_ns_per_m=10".parse().unwrap()],
            fixed: Vec::new(),
            band: band(At::Resonance(1)),
            metric: "peak_power_w",
            grid: 5,
        };
        let opt = run(&base(), &spec, &Serial).unwrap();
        assert!(
            (opt.metrics.c_e_ns_per_m - 10.0).abs() < 1e-6,
            "{:?}",
            opt.metrics
        );
    }

    #[test]
    fn infeasible_constraints_are_an_error() {
        let spec = Spec {
            bounds: vec![Bound {
                param: Param::Key("harvester.bl_tm".into()),
                lo: 1.0,
                hi: 2.0,
            }],
            constraints: vec!["c_e_ns_per_m=1000".parse().unwrap()],
            fixed: Vec::new(),
            band: band(At::Highest),
            metric: "peak_power_w",
            grid: 5,
        };
        assert!(matches!(
            run(&base(), &spec, &Serial),
            Err(StudyError::Infeasible { .. })
        ));
    }
}
