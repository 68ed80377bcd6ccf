//! `study road`: a rig driven over ISO 8608 road classes (thesis section
//! 5.4, Fig 5.9-5.10): harvested power per harvester and in total, energy
//! per km, ride comfort (RMS body acceleration weighted by ISO 2631-1 W_k,
//! see `comfort`), RMS dynamic tyre load and suspension travel, each over
//! several seeds of the road, and the expectation over every road of the
//! class from the frequency response (the same quantities as integrals of
//! |H(f)|^2 times the road's PSD).
//!
//! Each drive is simulated block by block (`simulation::Run::simulate`):
//! memory holds one block and running sums, whatever the duration. This
//! module owns the drive statistics; it must not format, start threads or
//! read clocks (the drives go through the caller's [`Runner`]).

use super::comfort::{self, WkFilter};
use super::montecarlo::{Fit, percentile};
use super::params::{Base, Param, describe};
use super::{Runner, StudyError};
use crate::excitation::ExcitationSpec;
use crate::model::{Hold, InputPattern, Model, StateSpace, frf};
use crate::simulation::Run;

/// Samples simulated per block.
const BLOCK: usize = 4096;

/// What to drive over.
#[derive(Clone, Debug, PartialEq)]
pub struct Spec {
    /// ISO 8608 classes, `A` to `H`.
    pub classes: Vec<String>,
    pub speed_kmh: f64,
    pub duration_s: f64,
    /// The start of each drive left out of the statistics (the rig starts
    /// at rest), s.
    pub settle_s: f64,
    /// Seeds `first_seed .. first_seed + seeds`.
    pub seeds: usize,
    pub first_seed: u64,
    pub rate_hz: f64,
    /// `iso8608` (eq 2.3) or `shaping` (eq 5.11-5.12).
    pub road_model: String,
}

impl Spec {
    /// The excitation of one drive (parsed as `simulate --excitation`
    /// takes it, so the same checks apply).
    pub fn excitation(&self, class: &str, seed: u64) -> Result<ExcitationSpec, StudyError> {
        let text = format!(
            "road:class={class},speed_kmh={},seed={seed},model={}",
            self.speed_kmh, self.road_model
        );
        text.parse()
            .map_err(|e: crate::excitation::SpecError| StudyError::Setting(e.0))
    }

    fn check(&self) -> Result<(), StudyError> {
        let bad = |s: String| Err(StudyError::Setting(s));
        if self.classes.is_empty() || self.seeds == 0 {
            return bad("study road needs at least one --class and one seed".into());
        }
        if !(self.settle_s >= 0.0 && self.settle_s < self.duration_s) {
            return bad(format!(
                "--settle-s {} must be at least 0 and below --duration-s {}",
                self.settle_s, self.duration_s
            ));
        }
        crate::simulation::check_rate_hz("--rate-hz", self.rate_hz)
            .and_then(|_| crate::simulation::check_duration_s("--duration-s", self.duration_s))
            .map_err(|e| StudyError::Setting(e.to_string()))?;
        for c in &self.classes {
            self.excitation(c, 0)?;
        }
        Ok(())
    }

    fn pattern(&self) -> InputPattern {
        InputPattern::Road {
            speed_m_per_s: self.speed_kmh / 3.6,
        }
    }
}

/// The statistics of one drive, over `settle_s ..= duration_s`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Drive {
    pub class: String,
    pub seed: u64,
    /// Per harvester: mean of voltage^2 / load, W.
    pub mean_power_w: Vec<f64>,
    /// Per harvester: root mean square of the power signal, W.
    pub rms_power_w: Vec<f64>,
    pub total_mean_power_w: f64,
    pub total_rms_power_w: f64,
    /// RMS of the W_k-weighted body acceleration (ISO 2631-1), m/s^2.
    pub comfort_wk_rms_m_per_s2: f64,
    /// RMS of the unweighted body acceleration, m/s^2.
    pub body_acceleration_rms_m_per_s2: f64,
    /// Per wheel: RMS of the dynamic tyre (base) force, N.
    pub tyre_load_rms_n: Vec<f64>,
    /// Per strut: RMS and largest |relative displacement|, m.
    pub travel_rms_m: Vec<f64>,
    pub travel_max_m: Vec<f64>,
    pub samples: usize,
}

/// The outputs a drive reads.
struct Outputs {
    voltage: Vec<usize>,
    load_ohm: Vec<f64>,
    tyre: Vec<usize>,
    travel: Vec<usize>,
    body: usize,
}

impl Outputs {
    fn of(ss: &StateSpace) -> Result<Outputs, StudyError> {
        let h = ss.harvesters();
        let find = |q: &str, k: usize| {
            ss.outputs
                .iter()
                .position(|o| o.quantity == q && o.harvester.is_none_or(|x| x == k))
        };
        let each = |q: &'static str| {
            (0..h)
                .map(|k| {
                    find(q, k).ok_or(StudyError::MissingFact {
                        param: "study road",
                        needs: "a model with a strut and a wheel at every harvester",
                    })
                })
                .collect::<Result<Vec<_>, _>>()
        };
        let body = find("body_acceleration", 0)
            .or_else(|| find("top_acceleration", 0))
            .ok_or(StudyError::MissingFact {
                param: "study road",
                needs: "a model with a body (top) acceleration",
            })?;
        Ok(Outputs {
            voltage: (0..h).map(|k| ss.voltage_index(k)).collect(),
            load_ohm: ss.load_resistance_ohm.clone(),
            tyre: each("base_force")?,
            travel: each("relative_displacement")?,
            body,
        })
    }
}

/// Running sums of one drive.
struct Sums {
    n: usize,
    p: Vec<f64>,
    p2: Vec<f64>,
    total: f64,
    total2: f64,
    wk2: f64,
    acc2: f64,
    tyre2: Vec<f64>,
    travel2: Vec<f64>,
    travel_max: Vec<f64>,
}

impl Sums {
    fn new(h: usize) -> Sums {
        let z = || vec![0.0; h];
        Sums {
            n: 0,
            p: z(),
            p2: z(),
            total: 0.0,
            total2: 0.0,
            wk2: 0.0,
            acc2: 0.0,
            tyre2: z(),
            travel2: z(),
            travel_max: z(),
        }
    }

    fn add(&mut self, o: &Outputs, y: &[f64], weighted: f64) {
        self.n += 1;
        let mut total = 0.0;
        for k in 0..o.voltage.len() {
            let v = y[o.voltage[k]];
            let p = v * v / o.load_ohm[k];
            self.p[k] += p;
            self.p2[k] += p * p;
            total += p;
            self.tyre2[k] += y[o.tyre[k]].powi(2);
            let s = y[o.travel[k]];
            self.travel2[k] += s * s;
            self.travel_max[k] = self.travel_max[k].max(s.abs());
        }
        self.total += total;
        self.total2 += total * total;
        self.wk2 += weighted * weighted;
        self.acc2 += y[o.body].powi(2);
    }

    fn finish(self, class: &str, seed: u64) -> Drive {
        let n = self.n.max(1) as f64;
        let mean = |v: &[f64]| v.iter().map(|x| x / n).collect::<Vec<_>>();
        let rms = |v: &[f64]| v.iter().map(|x| (x / n).sqrt()).collect::<Vec<_>>();
        Drive {
            class: class.to_string(),
            seed,
            mean_power_w: mean(&self.p),
            rms_power_w: rms(&self.p2),
            total_mean_power_w: self.total / n,
            total_rms_power_w: (self.total2 / n).sqrt(),
            comfort_wk_rms_m_per_s2: (self.wk2 / n).sqrt(),
            body_acceleration_rms_m_per_s2: (self.acc2 / n).sqrt(),
            tyre_load_rms_n: rms(&self.tyre2),
            travel_rms_m: rms(&self.travel2),
            travel_max_m: self.travel_max,
            samples: self.n,
        }
    }
}

/// Simulate one drive of `class` with `seed`, block by block.
pub fn drive(ss: &StateSpace, spec: &Spec, class: &str, seed: u64) -> Result<Drive, StudyError> {
    let run = Run {
        excitation: spec.excitation(class, seed)?,
        duration_s: spec.duration_s,
        rate_hz: spec.rate_hz,
        hold: Hold::First,
        pattern: spec.pattern(),
    };
    let outputs = Outputs::of(ss)?;
    let mut sums = Sums::new(ss.harvesters());
    let mut wk = WkFilter::new(spec.rate_hz);
    let first_counted = (spec.settle_s * spec.rate_hz).ceil() as usize;
    let mut row = vec![0.0; ss.outputs.len()];
    run.simulate(ss, BLOCK, |first, y| {
        for k in 0..y.ncols() {
            row.iter_mut()
                .zip(y.column(k).iter())
                .for_each(|(r, v)| *r = *v);
            let weighted = wk.step(row[outputs.body]);
            if first + k >= first_counted {
                sums.add(&outputs, &row, weighted);
            }
        }
        Ok::<(), StudyError>(())
    })?;
    let d = sums.finish(class, seed);
    check_finite(&d)?;
    Ok(d)
}

fn check_finite(d: &Drive) -> Result<(), StudyError> {
    let named = [
        ("total_mean_power_w", d.total_mean_power_w),
        ("comfort_wk_rms_m_per_s2", d.comfort_wk_rms_m_per_s2),
        ("tyre_load_rms_n", d.tyre_load_rms_n.iter().sum()),
        ("travel_rms_m", d.travel_rms_m.iter().sum()),
    ];
    match named.iter().find(|(_, v)| !v.is_finite()) {
        Some(&(metric, value)) => Err(StudyError::NotFinite {
            metric,
            value,
            point: format!("road class {} seed {}", d.class, d.seed),
        }),
        None => Ok(()),
    }
}

/// The expectation over every road of a class: each mean square as the
/// integral of |H(f)|^2 times the road's one-sided PSD over its band.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Expected {
    pub mean_power_w: Vec<f64>,
    pub total_mean_power_w: f64,
    pub comfort_wk_rms_m_per_s2: f64,
    pub body_acceleration_rms_m_per_s2: f64,
    pub tyre_load_rms_n: Vec<f64>,
    pub travel_rms_m: Vec<f64>,
}

/// Points of the frequency integral (log spaced over the road's band).
const EXPECTED_POINTS: usize = 3000;

pub fn expected(ss: &StateSpace, spec: &Spec, class: &str) -> Result<Expected, StudyError> {
    let x = spec.excitation(class, 0)?;
    let o = Outputs::of(ss)?;
    let (lo, hi) = x.band_hz(spec.rate_hz).unwrap_or((0.0, 0.0));
    let pattern = spec.pattern();
    let h = ss.harvesters();
    let mut acc = vec![0.0; 3 * h + 2];
    if hi > lo {
        let freqs = frf::log_grid(lo.max(1e-3 * hi), hi, EXPECTED_POINTS);
        let mut last: Option<(f64, Vec<f64>)> = None;
        for &f in &freqs {
            let s = x.psd_m2_per_hz(f, spec.rate_hz).unwrap_or(0.0);
            let y = frf::response(ss, &pattern, f);
            let g = |i: usize| y[i].norm_sqr() * s;
            let mut v: Vec<f64> = Vec::with_capacity(acc.len());
            v.extend((0..h).map(|k| g(o.voltage[k]) / o.load_ohm[k]));
            v.extend((0..h).map(|k| g(o.tyre[k])));
            v.extend((0..h).map(|k| g(o.travel[k])));
            v.push(g(o.body) * comfort::wk(f).powi(2));
            v.push(g(o.body));
            if let Some((f0, v0)) = &last {
                for (a, (p, q)) in acc.iter_mut().zip(v0.iter().zip(&v)) {
                    *a += 0.5 * (p + q) * (f - f0);
                }
            }
            last = Some((f, v));
        }
    }
    let mean_power_w = acc[..h].to_vec();
    Ok(Expected {
        total_mean_power_w: mean_power_w.iter().sum(),
        mean_power_w,
        tyre_load_rms_n: acc[h..2 * h].iter().map(|v| v.sqrt()).collect(),
        travel_rms_m: acc[2 * h..3 * h].iter().map(|v| v.sqrt()).collect(),
        comfort_wk_rms_m_per_s2: acc[3 * h].sqrt(),
        body_acceleration_rms_m_per_s2: acc[3 * h + 1].sqrt(),
    })
}

/// Mean, standard deviation, smallest and largest of a quantity over the
/// seeds.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Spread {
    pub mean: f64,
    pub std: f64,
    pub min: f64,
    pub max: f64,
}

pub fn spread(values: &[f64]) -> Spread {
    let n = values.len().max(1) as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    Spread {
        mean,
        std: var.sqrt(),
        min: values.iter().copied().fold(f64::INFINITY, f64::min),
        max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    }
}

/// One class: its drives (one per seed) and the expectation.
#[derive(Clone, Debug, PartialEq)]
pub struct Class {
    pub class: String,
    pub drives: Vec<Drive>,
    pub expected: Expected,
}

impl Class {
    /// A quantity of every drive.
    pub fn over_seeds(&self, f: impl Fn(&Drive) -> f64) -> Spread {
        spread(&self.drives.iter().map(f).collect::<Vec<_>>())
    }
}

/// Energy harvested per km at `speed_kmh` from a mean power, J/km.
pub fn energy_per_km_j(mean_power_w: f64, speed_kmh: f64) -> f64 {
    mean_power_w * 3600.0 / speed_kmh
}

/// Every class over every seed, the drives through `runner`.
pub fn run(model: &Model, spec: &Spec, runner: &impl Runner) -> Result<Vec<Class>, StudyError> {
    spec.check()?;
    let ss = &model.ss;
    let n = spec.classes.len() * spec.seeds;
    let drives = runner.run(n, |i| {
        let class = &spec.classes[i / spec.seeds];
        drive(ss, spec, class, spec.first_seed + (i % spec.seeds) as u64)
    });
    let mut drives = drives.into_iter();
    spec.classes
        .iter()
        .map(|c| {
            Ok(Class {
                class: c.clone(),
                drives: drives.by_ref().take(spec.seeds).collect::<Result<_, _>>()?,
                expected: expected(ss, spec, c)?,
            })
        })
        .collect()
}

/// The fit's uncertainty carried into the expected total power of each
/// class: percentiles 2.5, 50 and 97.5 over `samples` rigs drawn from the
/// fit (as `study montecarlo --from-fit` draws them).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct FitInterval {
    pub class: String,
    pub p2_5_w: f64,
    pub p50_w: f64,
    pub p97_5_w: f64,
    pub samples: usize,
}

pub fn fit_intervals(
    base: &Base,
    fit: &Fit,
    samples: usize,
    seed: u64,
    spec: &Spec,
    runner: &impl Runner,
) -> Result<Vec<FitInterval>, StudyError> {
    let (params, rows) = fit.draw(samples, seed)?;
    let powers = runner.run(rows.len(), |i| -> Result<Vec<f64>, StudyError> {
        let point: Vec<(Param, f64)> = params.iter().cloned().zip(rows[i].clone()).collect();
        let model = Model::from_rig(&base.rig_at(&point)?).map_err(|source| StudyError::Model {
            point: describe(&point),
            source,
        })?;
        spec.classes
            .iter()
            .map(|c| Ok(expected(&model.ss, spec, c)?.total_mean_power_w))
            .collect()
    });
    let powers = powers.into_iter().collect::<Result<Vec<_>, _>>()?;
    Ok(spec
        .classes
        .iter()
        .enumerate()
        .map(|(j, c)| {
            let mut v: Vec<f64> = powers.iter().map(|p| p[j]).collect();
            v.sort_by(f64::total_cmp);
            FitInterval {
                class: c.clone(),
                p2_5_w: percentile(&v, 2.5),
                p50_w: percentile(&v, 50.0),
                p97_5_w: percentile(&v, 97.5),
                samples: v.len(),
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::Rig;

    fn model(text: &str) -> Model {
        Model::from_rig(&Rig::parse(text, "<test>", &[]).unwrap()).unwrap()
    }

    fn spec(classes: &[&str], seeds: usize) -> Spec {
        Spec {
            classes: classes.iter().map(|c| c.to_string()).collect(),
            speed_kmh: 20.0,
            duration_s: 60.0,
            settle_s: 5.0,
            seeds,
            first_seed: 0,
            rate_hz: 200.0,
            road_model: "iso8608".into(),
        }
    }

    #[test]
    fn time_domain_drives_agree_with_the_frequency_domain_expectation() {
        let m = model(include_str!("../../rigs/quarter-car-indirect.toml"));
        let s = spec(&["C"], 6);
        let classes = run(&m, &s, &super::super::Serial).unwrap();
        let c = &classes[0];
        let e = &c.expected;
        let check = |what: &str, got: f64, want: f64, tol: f64| {
            assert!(
                (got - want).abs() < tol * want,
                "{what}: drives {got}, expectation {want}"
            );
        };
        check(
            "power",
            c.over_seeds(|d| d.total_mean_power_w).mean,
            e.total_mean_power_w,
            0.15,
        );
        check(
            "comfort",
            c.over_seeds(|d| d.comfort_wk_rms_m_per_s2).mean,
            e.comfort_wk_rms_m_per_s2,
            0.1,
        );
        check(
            "tyre",
            c.over_seeds(|d| d.tyre_load_rms_n[0]).mean,
            e.tyre_load_rms_n[0],
            0.1,
        );
        check(
            "travel",
            c.over_seeds(|d| d.travel_rms_m[0]).mean,
            e.travel_rms_m[0],
            0.1,
        );
        // Weighting leaves out most of the body's motion below 2 Hz.
        assert!(e.comfort_wk_rms_m_per_s2 < e.body_acceleration_rms_m_per_s2);
    }

    #[test]
    fn power_scales_with_the_class_psd() {
        // ISO 8608: each class step is x4 in G_d(n0), so x4 in mean power
        // for a linear rig, the same seed giving the same road shape.
        let m = model(include_str!("../../rigs/quarter-car-indirect.toml"));
        let s = Spec {
            duration_s: 20.0,
            ..spec(&["A", "B", "C"], 1)
        };
        let classes = run(&m, &s, &super::super::Serial).unwrap();
        let p: Vec<f64> = classes
            .iter()
            .map(|c| c.drives[0].total_mean_power_w)
            .collect();
        let e: Vec<f64> = classes
            .iter()
            .map(|c| c.expected.total_mean_power_w)
            .collect();
        for k in 0..2 {
            assert!((p[k + 1] / p[k] - 4.0).abs() < 1e-6, "drives {p:?}");
            assert!((e[k + 1] / e[k] - 4.0).abs() < 1e-6, "expected {e:?}");
        }
    }
}
