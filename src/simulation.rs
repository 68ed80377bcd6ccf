//! Drives a rig model with an excitation, block by block, and names the
//! columns users see (the same names in `frf` and `simulate` output).
//!
//! This module joins `excitation` and `model`: it turns a SPEC into the
//! sampled base motion under each wheel (rear wheels delayed by wheelbase /
//! speed), runs the discretised model and adds the derived power columns.
//! It stays pure: blocks in memory go to a caller-supplied closure; files
//! and progress bars belong to the binary.

use crate::excitation::{ExcitationSpec, SampledMotion};
use crate::model::{Discrete, Hold, InputBlock, InputPattern, Simulator, StateSpace};
use nalgebra::DMatrix;

/// One column of `frf` or `simulate` output.
#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    pub name: String,
    pub unit: &'static str,
    pub kind: ColumnKind,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ColumnKind {
    /// A linear model output (index into `StateSpace::outputs`).
    Output(usize),
    /// Harvested power of one harvester, voltage^2 / load.
    Power(usize),
    /// Sum of every harvester's power.
    TotalPower,
}

/// The columns in order: `voltage_v`, `power_w` (the first harvester's),
/// then, where there are several harvesters, `power_total_w`; then every
/// model output, with each harvester's power right after its voltage.
pub fn columns(ss: &StateSpace) -> Vec<Column> {
    let several = ss.harvesters() > 1;
    let v0 = ss.voltage_index(0);
    let mut cols = vec![
        Column {
            name: "voltage_v".into(),
            unit: "V",
            kind: ColumnKind::Output(v0),
        },
        Column {
            name: "power_w".into(),
            unit: "W",
            kind: ColumnKind::Power(0),
        },
    ];
    if several {
        cols.push(Column {
            name: "power_total_w".into(),
            unit: "W",
            kind: ColumnKind::TotalPower,
        });
    }
    for (i, o) in ss.outputs.iter().enumerate() {
        if !several && i == v0 {
            continue;
        }
        cols.push(Column {
            name: o.name.clone(),
            unit: o.unit,
            kind: ColumnKind::Output(i),
        });
        if let (true, "voltage", Some(h)) = (several, o.quantity, o.harvester) {
            let corner = ss.corner_names[h];
            cols.push(Column {
                name: format!("power_w_{corner}"),
                unit: "W",
                kind: ColumnKind::Power(h),
            });
        }
    }
    cols
}

/// Evaluate the columns for one sample given the model outputs `y`.
pub fn column_values(ss: &StateSpace, cols: &[Column], y: &[f64], out: &mut Vec<f64>) {
    out.clear();
    let power = |h: usize| {
        let v = y[ss.voltage_index(h)];
        v * v / ss.load_resistance_ohm[h]
    };
    for c in cols {
        out.push(match c.kind {
            ColumnKind::Output(i) => y[i],
            ColumnKind::Power(h) => power(h),
            ColumnKind::TotalPower => (0..ss.harvesters()).map(power).sum(),
        });
    }
}

/// A time-domain run: what to simulate and how.
#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    pub excitation: ExcitationSpec,
    pub duration_s: f64,
    pub rate_hz: f64,
    pub hold: Hold,
    pub pattern: InputPattern,
}

impl Run {
    pub fn samples(&self) -> usize {
        (self.duration_s * self.rate_hz).round() as usize + 1
    }

    /// Simulate the whole run in blocks of `block` samples, handing each
    /// block's first sample index and outputs (one row per model output,
    /// one column per sample) to `sink`. Memory stays bounded by `block`
    /// for analytic excitations; random and road excitations are
    /// synthesised once for the whole run (16 bytes a sample a wheel).
    pub fn simulate<E>(
        &self,
        ss: &StateSpace,
        block: usize,
        mut sink: impl FnMut(usize, &DMatrix<f64>) -> Result<(), E>,
    ) -> Result<(), E> {
        let mut stepper = self.stepper(ss);
        while let Some((first, y)) = stepper.next_block(block) {
            sink(first, &y)?;
        }
        Ok(())
    }

    /// Step through the run block by block (for callers that pace it).
    pub fn stepper<'a>(&'a self, ss: &StateSpace) -> Stepper<'a> {
        Stepper {
            sim: Simulator::new(Discrete::new(ss, self.rate_hz, self.hold)),
            inputs: Inputs::new(self, ss),
            next: 0,
            total: self.samples(),
        }
    }

    /// Sampled base motion under every wheel for samples `first..first+count`.
    pub fn input_block(&self, ss: &StateSpace, first: usize, count: usize) -> InputBlock {
        Inputs::new(self, ss).block(first, count)
    }
}

/// A run in progress: the simulator and where it is.
pub struct Stepper<'a> {
    sim: Simulator,
    inputs: Inputs<'a>,
    next: usize,
    total: usize,
}

impl Stepper<'_> {
    /// The next up to `block` samples: their first index and the outputs;
    /// None at the end of the run.
    pub fn next_block(&mut self, block: usize) -> Option<(usize, DMatrix<f64>)> {
        if self.next >= self.total {
            return None;
        }
        let first = self.next;
        let count = block.max(1).min(self.total - first);
        let y = self.sim.run(&self.inputs.block(first, count));
        self.next += count;
        Some((first, y))
    }

    pub fn total(&self) -> usize {
        self.total
    }
}

/// The base motion of each wheel: sampled per block for analytic
/// excitations, or once for the whole run for synthesised (random, road)
/// ones, whose every `sample` call is an inverse FFT over the whole run.
struct Inputs<'a> {
    run: &'a Run,
    /// Per input: None when not driven, else its delay in seconds.
    delays: Vec<Option<f64>>,
    /// Per input, the whole run's motion when synthesised up front.
    whole: Vec<Option<SampledMotion>>,
    /// `duration_s` passed to the excitation: long enough that the
    /// delayed rear wheels see the same random road as the front ones.
    duration_s: f64,
}

impl<'a> Inputs<'a> {
    fn new(run: &'a Run, ss: &StateSpace) -> Inputs<'a> {
        let all = run.pattern.delays_s(ss);
        let delays: Vec<Option<f64>> = all
            .iter()
            .enumerate()
            .map(|(i, d)| match run.pattern {
                InputPattern::Single(k) if i != k => None,
                _ => Some(*d),
            })
            .collect();
        let synthesised = matches!(
            run.excitation,
            ExcitationSpec::Random { .. } | ExcitationSpec::Road { .. }
        );
        let longest = delays.iter().flatten().fold(0.0, |a: f64, d| a.max(*d));
        let duration_s = if synthesised {
            run.duration_s.max(longest + 2.0 / run.rate_hz)
        } else {
            run.duration_s
        };
        let mut inputs = Inputs {
            run,
            delays,
            whole: Vec::new(),
            duration_s,
        };
        let total = run.samples();
        inputs.whole = (0..ss.inputs())
            .map(|i| match (synthesised, inputs.delays[i]) {
                (true, Some(_)) => Some(inputs.sample(i, 0, total)),
                _ => None,
            })
            .collect();
        inputs
    }

    /// Samples `first-1 ..= first+count` of input `i` (one either side for
    /// the central-difference acceleration).
    fn sample(&self, i: usize, first: usize, count: usize) -> SampledMotion {
        let rate = self.run.rate_hz;
        let start = first as f64 / rate - self.delays[i].unwrap_or(0.0) - 1.0 / rate;
        self.run
            .excitation
            .sample(start, rate, count + 2, self.duration_s)
    }

    fn block(&self, first: usize, count: usize) -> InputBlock {
        let m = self.delays.len();
        let mut block = InputBlock {
            displacement: DMatrix::zeros(m, count),
            velocity: DMatrix::zeros(m, count),
            acceleration: DMatrix::zeros(m, count),
        };
        let half_rate = 0.5 * self.run.rate_hz;
        for i in 0..m {
            if self.delays[i].is_none() {
                continue;
            }
            let local;
            let (s, offset) = match &self.whole[i] {
                Some(w) => (w, first),
                None => {
                    local = self.sample(i, first, count);
                    (&local, 0)
                }
            };
            let (d, v) = (&s.displacement_m, &s.velocity_m_per_s);
            for k in 0..count {
                let j = offset + k + 1;
                block.displacement[(i, k)] = d[j];
                block.velocity[(i, k)] = v[j];
                block.acceleration[(i, k)] = (v[j + 1] - v[j - 1]) * half_rate;
            }
        }
        block
    }
}
