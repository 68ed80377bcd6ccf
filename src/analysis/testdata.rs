//! Simulated test records for the analyses' tests: the thesis rig (or a
//! variant) driven by one excitation, simulated at 10 times the data rate
//! and decimated (as `identify::synth`), the transient dropped, seeded
//! Gaussian noise added to every column. Owns the recipe only.

use crate::excitation::ExcitationSpec;
use crate::model::{Hold, InputPattern, Model};
use crate::rig::Rig;
use crate::simulation::Run;
use rand::{RngExt, SeedableRng};

/// The Table 3.1 rig with `(key, value)` changes.
pub fn halbach(changes: &[(&str, f64)]) -> Rig {
    let mut rig = Rig::parse(
        include_str!("../../rigs/thesis-2dof-halbach.toml"),
        "thesis-2dof-halbach",
        &[],
    )
    .expect("rig");
    for (k, v) in changes {
        rig = rig.with_value(k, *v).expect("rig key");
    }
    rig
}

/// Every model output of a run, by quantity (harvester 0).
pub struct Record {
    pub quantities: Vec<&'static str>,
    pub columns: Vec<Vec<f64>>,
}

impl Record {
    pub fn channel(&self, quantity: &str) -> &[f64] {
        let i = self
            .quantities
            .iter()
            .position(|q| *q == quantity)
            .unwrap_or_else(|| panic!("no output {quantity}"));
        &self.columns[i]
    }
}

/// `excitation` for `skip_s + keep_s`, the last `keep_s` at `rate_hz`,
/// with noise of RMS `noise` times each column's RMS.
pub fn response(
    rig: &Rig,
    excitation: &str,
    rate_hz: f64,
    skip_s: f64,
    keep_s: f64,
    noise: f64,
    seed: u64,
) -> Record {
    let ss = Model::from_rig(rig).expect("model").ss;
    let factor = 10;
    let spec: ExcitationSpec = excitation.parse().expect("SPEC");
    let run = Run {
        excitation: spec,
        duration_s: skip_s + keep_s,
        rate_hz: rate_hz * factor as f64,
        hold: Hold::First,
        pattern: InputPattern::Single(0),
    };
    let skip = (skip_s * run.rate_hz).round() as usize;
    let keep = (keep_s * rate_hz).round() as usize;
    let mut columns: Vec<Vec<f64>> = vec![Vec::with_capacity(keep); ss.outputs.len()];
    run.simulate(&ss, 1 << 15, |first, y| -> Result<(), ()> {
        for k in 0..y.ncols() {
            let i = first + k;
            if i >= skip && (i - skip).is_multiple_of(factor) && (i - skip) / factor < keep {
                for (o, col) in columns.iter_mut().enumerate() {
                    col.push(y[(o, k)]);
                }
            }
        }
        Ok(())
    })
    .expect("simulation");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    for col in columns.iter_mut() {
        let rms = (col.iter().map(|v| v * v).sum::<f64>() / col.len() as f64).sqrt();
        for v in col.iter_mut() {
            *v += noise * rms * gauss(&mut rng);
        }
    }
    Record {
        quantities: ss.outputs.iter().map(|o| o.quantity).collect(),
        columns,
    }
}

/// A sine dwell: `keep_s` seconds after `skip_s` of transient.
#[allow(clippy::too_many_arguments)]
pub fn sine_response(
    rig: &Rig,
    freq_hz: f64,
    amplitude_m: f64,
    rate_hz: f64,
    skip_s: f64,
    keep_s: f64,
    noise: f64,
    seed: u64,
) -> Record {
    let spec = format!("sine:freq_hz={freq_hz},amplitude_m={amplitude_m}");
    response(rig, &spec, rate_hz, skip_s, keep_s, noise, seed)
}

/// Standard normal sample (Box-Muller).
pub fn gauss(rng: &mut impl RngExt) -> f64 {
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}
