//! Drives a rig model with an excitation, block by block, and names the
//! columns users see (the same names in `frf` and `simulate` output).
//!
//! This module joins `excitation` and `model`: it turns a SPEC into the
//! sampled base motion under each wheel (rear wheels delayed by wheelbase /
//! speed), runs the discretised model and adds the derived power columns.
//! It also owns the accepted ranges of a run's rate and duration
//! ([`check_rate_hz`], [`check_duration_s`]), which the rig parser and the
//! commands share. It stays pure: blocks in memory go to a caller-supplied
//! closure; files and progress bars belong to the binary.

use crate::excitation::{ExcitationSpec, MotionStream};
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

/// The lowest sample rate a simulated run accepts (Hz): the suspension's
/// modes (about 1 to 20 Hz) need at least this, and a real-time run at a
/// lower rate would wait minutes between blocks.
pub const MIN_RATE_HZ: f64 = 1.0;
/// The highest sample rate a simulated run accepts (Hz): faster than any
/// bench acquisition, while a second of samples still fits in memory.
pub const MAX_RATE_HZ: f64 = 1e6;
/// The longest run (s), about 116 days: longer than any endurance test,
/// and at [`MAX_RATE_HZ`] its sample count (1e13) and nanosecond times
/// stay exact in f64 and i64.
pub const MAX_DURATION_S: f64 = 1e7;

/// A run's rate or duration outside what is accepted; `key` names where
/// the value came from (`--rate-hz`, a rig key).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(
        "{key} = {} Hz is outside the accepted {MIN_RATE_HZ} to {MAX_RATE_HZ} Hz \
         (below 1 Hz the suspension's modes are not sampled and a real-time run would wait \
         minutes between blocks; above 1 MHz is faster than any bench acquisition)",
        short(.value)
    )]
    RateOutOfRange { key: String, value: f64 },
    #[error(
        "{key} = {} s is outside the accepted range: more than 0 and at most \
         {MAX_DURATION_S} s (about 116 days, longer than any endurance run)",
        short(.value)
    )]
    DurationOutOfRange { key: String, value: f64 },
}

/// A number as a user would type it: plain for everyday magnitudes,
/// scientific otherwise (`1e-300`, not 300 zeros).
fn short(value: &f64) -> String {
    let value = *value;
    if value == 0.0 || !value.is_finite() || (1e-3..1e7).contains(&value.abs()) {
        format!("{value}")
    } else {
        format!("{value:e}")
    }
}

/// `rate_hz` if it is within [`MIN_RATE_HZ`] ..= [`MAX_RATE_HZ`] (so not
/// NaN nor infinite).
pub fn check_rate_hz(key: &str, rate_hz: f64) -> Result<f64, RunError> {
    if (MIN_RATE_HZ..=MAX_RATE_HZ).contains(&rate_hz) {
        Ok(rate_hz)
    } else {
        Err(RunError::RateOutOfRange {
            key: key.to_string(),
            value: rate_hz,
        })
    }
}

/// `duration_s` if it is above 0 and at most [`MAX_DURATION_S`] (so not
/// NaN nor infinite).
pub fn check_duration_s(key: &str, duration_s: f64) -> Result<f64, RunError> {
    if duration_s > 0.0 && duration_s <= MAX_DURATION_S {
        Ok(duration_s)
    } else {
        Err(RunError::DurationOutOfRange {
            key: key.to_string(),
            value: duration_s,
        })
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
    /// (plus, for random and road excitations, one synthesis segment a
    /// wheel), whatever the run's length.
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
    /// The same values as the stepper feeds the model, whatever `count`.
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

/// The base motion of each wheel: sampled per block, by the analytic
/// formulas for sine, chirp and step, or from each wheel's
/// [`MotionStream`] for random and road (bounded memory, the same samples
/// whatever the block size).
struct Inputs<'a> {
    run: &'a Run,
    /// Per input: None when not driven, else its delay in seconds.
    delays: Vec<Option<f64>>,
    /// Per driven input of a random or road run: its stream, on the grid
    /// `n / rate - delay - 1 / rate` (one sample early, for the
    /// central-difference acceleration).
    streams: Vec<Option<MotionStream>>,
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
        let rate = run.rate_hz;
        let streams = (delays.iter().enumerate())
            .map(|(i, d)| d.and_then(|d| run.excitation.for_wheel(i).stream(rate, -d - 1.0 / rate)))
            .collect();
        Inputs {
            run,
            delays,
            streams,
        }
    }

    /// Samples `first-1 ..= first+count` of input `i` (one either side for
    /// the central-difference acceleration).
    fn sample(&mut self, i: usize, first: usize, count: usize) -> (Vec<f64>, Vec<f64>) {
        if let Some(stream) = self.streams[i].as_mut() {
            return stream.samples(first as i64, count + 2);
        }
        let rate = self.run.rate_hz;
        let start = first as f64 / rate - self.delays[i].unwrap_or(0.0) - 1.0 / rate;
        let motion = self
            .run
            .excitation
            .sample(start, rate, count + 2, self.run.duration_s);
        (motion.displacement_m, motion.velocity_m_per_s)
    }

    fn block(&mut self, first: usize, count: usize) -> InputBlock {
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
            let (d, v) = self.sample(i, first, count);
            for k in 0..count {
                let j = k + 1;
                block.displacement[(i, k)] = d[j];
                block.velocity[(i, k)] = v[j];
                block.acceleration[(i, k)] = (v[j + 1] - v[j - 1]) * half_rate;
            }
        }
        block
    }
}
