//! Drives a rig model with an excitation, block by block, and names the
//! columns users see (the same names in `frf` and `simulate` output).
//!
//! This module joins `excitation` and `model`: it turns a SPEC into the
//! sampled base motion under each wheel (rear wheels delayed by wheelbase /
//! speed), runs the discretised model and adds the derived power columns.
//! It stays pure: blocks in memory go to a caller-supplied closure; files
//! and progress bars belong to the binary.

use crate::excitation::ExcitationSpec;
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
        Column { name: "voltage_v".into(), unit: "V", kind: ColumnKind::Output(v0) },
        Column { name: "power_w".into(), unit: "W", kind: ColumnKind::Power(0) },
    ];
    if several {
        cols.push(Column { name: "power_total_w".into(), unit: "W", kind: ColumnKind::TotalPower });
    }
    for (i, o) in ss.outputs.iter().enumerate() {
        if !several && i == v0 {
            continue;
        }
        cols.push(Column { name: o.name.clone(), unit: o.unit, kind: ColumnKind::Output(i) });
        if let (true, "voltage", Some(h)) = (several, o.quantity, o.harvester) {
            let corner = ss.corner_names[h];
            cols.push(Column { name: format!("power_w_{corner}"), unit: "W", kind: ColumnKind::Power(h) });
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

    /// Sampled base motion under every wheel for samples `first..first+count`.
    pub fn input_block(&self, ss: &StateSpace, first: usize, count: usize) -> InputBlock {
        let m = ss.inputs();
        let delays = self.pattern.delays_s(ss);
        let mut block = InputBlock {
            displacement: DMatrix::zeros(m, count),
            velocity: DMatrix::zeros(m, count),
            acceleration: DMatrix::zeros(m, count),
        };
        let t0 = first as f64 / self.rate_hz;
        for i in 0..m {
            let active = match self.pattern {
                InputPattern::Single(k) => i == k,
                InputPattern::Road { .. } => true,
            };
            if !active {
                continue;
            }
            // One sample either side for the central-difference acceleration.
            let start = t0 - delays[i] - 1.0 / self.rate_hz;
            let s = self.excitation.sample(start, self.rate_hz, count + 2, self.duration_s);
            for k in 0..count {
                block.displacement[(i, k)] = s.displacement_m[k + 1];
                block.velocity[(i, k)] = s.velocity_m_per_s[k + 1];
                block.acceleration[(i, k)] = (s.velocity_m_per_s[k + 2] - s.velocity_m_per_s[k]) * 0.5 * self.rate_hz;
            }
        }
        block
    }

    /// Simulate the whole run in blocks of `block` samples, handing each
    /// block's first sample index and outputs (one row per model output,
    /// one column per sample) to `sink`. Memory stays bounded by `block`.
    pub fn simulate<E>(&self, ss: &StateSpace, block: usize, mut sink: impl FnMut(usize, &DMatrix<f64>) -> Result<(), E>) -> Result<(), E> {
        let mut sim = Simulator::new(Discrete::new(ss, self.rate_hz, self.hold));
        let total = self.samples();
        let mut first = 0;
        while first < total {
            let count = block.min(total - first);
            let input = self.input_block(ss, first, count);
            let y = sim.run(&input);
            sink(first, &y)?;
            first += count;
        }
        Ok(())
    }
}
