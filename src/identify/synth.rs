//! Synthetic records for simulate-then-identify tests and the benchmark,
//! made independently of the fitter's own discretisation: simulated at
//! 10 times the data rate (exact first-order hold there), decimated by
//! taking every 10th sample (the 1-40 Hz excitations need no anti-alias
//! filter), with seeded Gaussian sensor noise on the outputs. The input is
//! kept clean (a controller's reference or a much better sensor); input
//! noise would make an errors-in-variables problem. Owns the recipe; it
//! must not fit.

use super::{BaseInput, Dataset, MeasuredChannel};
use crate::excitation::ExcitationSpec;
use crate::model::{Hold, InputPattern, Model};
use crate::rig::Rig;
use crate::simulation::Run;
use rand::{RngExt, SeedableRng};

/// `d` as a source would deliver it: blocks of `rows` rows in group 0,
/// the input first and then the outputs, at the dataset's sample times.
#[cfg(test)]
pub fn blocks(d: &Dataset, rows: usize) -> Vec<crate::recording::SampleBlock> {
    (0..d.samples())
        .step_by(rows.max(1))
        .map(|start| {
            let mut b = crate::recording::SampleBlock::new(0, start as u64, 0);
            for k in start..(start + rows).min(d.samples()) {
                let row: Vec<f64> = std::iter::once(d.input[k])
                    .chain(d.outputs.iter().map(|o| o.values[k]))
                    .collect();
                b.push_row(d.time_ns(k), &row);
            }
            b
        })
        .collect()
}

/// What to synthesise.
#[derive(Clone, Debug)]
pub struct Recipe<'a> {
    pub excitation: &'a str,
    pub duration_s: f64,
    /// Simulated but dropped at the start (e.g. a sine's transient).
    pub skip_s: f64,
    pub rate_hz: f64,
    pub input_kind: BaseInput,
    pub quantities: &'a [&'a str],
    /// Noise RMS relative to each output channel's RMS.
    pub noise: f64,
    pub seed: u64,
}

pub fn dataset(rig: &Rig, recipe: &Recipe) -> Dataset {
    let input = match recipe.input_kind {
        BaseInput::Displacement => "base_displacement",
        BaseInput::Acceleration => "base_acceleration",
    };
    let outputs: Vec<(&str, usize)> = recipe.quantities.iter().map(|q| (*q, 0)).collect();
    let channels = Channels {
        input: (input, 0),
        outputs: &outputs,
        pattern: InputPattern::Single(0),
        input_noise: 0.0,
    };
    record(rig, recipe, &channels)
}

/// Which of the model's outputs a record carries, each (quantity,
/// harvester): the input (a base or a wheel motion) and the measured
/// channels, the road pattern over the rig's inputs, and the input's
/// noise relative to its RMS (0: clean, as `dataset`'s).
#[derive(Clone, Debug)]
pub struct Channels<'a> {
    pub input: (&'a str, usize),
    pub outputs: &'a [(&'a str, usize)],
    pub pattern: InputPattern,
    pub input_noise: f64,
}

/// A record of `channels` (`recipe.quantities` and `input_kind` are not
/// used: `channels` says what is recorded; an input whose quantity ends
/// in `acceleration` is an acceleration).
pub fn record(rig: &Rig, recipe: &Recipe, channels: &Channels) -> Dataset {
    let model = Model::from_rig(rig).expect("rig builds");
    let ss = &model.ss;
    let factor = 10;
    let spec: ExcitationSpec = recipe.excitation.parse().expect("excitation SPEC");
    let run = Run {
        excitation: spec,
        duration_s: recipe.duration_s + recipe.skip_s,
        rate_hz: recipe.rate_hz * factor as f64,
        hold: Hold::First,
        pattern: channels.pattern.clone(),
    };
    let skip = (recipe.skip_s * run.rate_hz).round() as usize;
    let keep = (recipe.duration_s * recipe.rate_hz).round() as usize;
    let mut columns: Vec<Vec<f64>> = vec![Vec::with_capacity(keep); ss.outputs.len()];
    run.simulate(ss, 1 << 16, |first, y| -> Result<(), ()> {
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
    let find = |(q, h): (&str, usize)| {
        ss.outputs
            .iter()
            .position(|o| o.quantity == q && o.harvester == Some(h))
            .expect("an output of the rig")
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(recipe.seed);
    let mut noisy = |clean: &[f64], noise: f64| -> Vec<f64> {
        if noise == 0.0 {
            return clean.to_vec();
        }
        let rms = (clean.iter().map(|v| v * v).sum::<f64>() / clean.len() as f64).sqrt();
        clean
            .iter()
            .map(|v| v + noise * rms * gauss(&mut rng))
            .collect()
    };
    let input = noisy(&columns[find(channels.input)], channels.input_noise);
    let outputs = channels
        .outputs
        .iter()
        .map(|&(q, h)| MeasuredChannel {
            quantity: q.to_string(),
            harvester: h,
            values: noisy(&columns[find((q, h))], recipe.noise),
        })
        .collect();
    let input_kind = if channels.input.0.ends_with("acceleration") {
        BaseInput::Acceleration
    } else {
        BaseInput::Displacement
    };
    Dataset {
        rate_hz: recipe.rate_hz,
        t0_ns: 0,
        input,
        input_kind,
        outputs,
    }
}

/// Standard normal sample (Box-Muller).
fn gauss(rng: &mut impl RngExt) -> f64 {
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// `rig` with each of `keys` multiplied by its factor.
pub fn perturbed(rig: &Rig, keys: &[&str], factors: &[f64]) -> Rig {
    let mut out = rig.clone();
    for (k, f) in keys.iter().zip(factors) {
        let v = out.value(k).expect("key");
        out = out.with_value(k, v * f).expect("override");
    }
    out
}

/// The four-poster tests' record of `rig`: [`four_poster`] of 40 s at
/// 500 Hz (2 s dropped), `random:from_hz=0.5,to_hz=20,rms_m=0.005` under
/// each wheel, 1 % noise on every corner's body acceleration, travel and
/// voltage (in that order per corner).
#[cfg(test)]
pub fn four_poster_random(rig: &Rig, seed: u64) -> Dataset {
    let quantities = ["top_acceleration", "relative_displacement", "voltage"];
    let outputs: Vec<(&str, usize)> = (0..super::joint::wheels(rig))
        .flat_map(|h| quantities.iter().map(move |q| (*q, h)))
        .collect();
    let recipe = Recipe {
        excitation: "",
        duration_s: 40.0,
        skip_s: 2.0,
        rate_hz: 500.0,
        input_kind: BaseInput::Displacement,
        quantities: &[],
        noise: 0.01,
        seed,
    };
    four_poster(
        rig,
        &recipe,
        "random:from_hz=0.5,to_hz=20,rms_m=0.005",
        &outputs,
    )
}

/// A four-poster record of `rig` (a half or full car): each wheel driven
/// by its own band-limited random displacement (`random:from_hz=..,
/// to_hz=..,rms_m=..` with seed `recipe.seed * 16 + wheel`, so the wheels
/// are independent), simulated one wheel at a time with the others at
/// rest and summed (the model is linear), then `recipe.noise` times each
/// output's RMS added as Gaussian noise. Wheel 0's base is the `input`,
/// the others' ride in `outputs` as `base_displacement` of their harvester
/// (`joint`), clean as `dataset`'s input is. `random` is the SPEC without
/// its seed.
#[cfg(test)]
pub fn four_poster(rig: &Rig, recipe: &Recipe, random: &str, outputs: &[(&str, usize)]) -> Dataset {
    let wheels = super::joint::wheels(rig);
    let bases: Vec<(&str, usize)> = (0..wheels).map(|h| ("base_displacement", h)).collect();
    let all: Vec<(&str, usize)> = bases.iter().chain(outputs).copied().collect();
    let mut sum: Option<Dataset> = None;
    for h in 0..wheels {
        let excitation = format!("{random},seed={}", recipe.seed * 16 + h as u64);
        let clean = Recipe {
            excitation: &excitation,
            noise: 0.0,
            ..recipe.clone()
        };
        let channels = Channels {
            input: ("base_displacement", 0),
            outputs: &all,
            pattern: InputPattern::Single(h),
            input_noise: 0.0,
        };
        let d = record(rig, &clean, &channels);
        match sum.as_mut() {
            None => sum = Some(d),
            Some(s) => {
                for (a, b) in s.outputs.iter_mut().zip(&d.outputs) {
                    a.values
                        .iter_mut()
                        .zip(&b.values)
                        .for_each(|(x, y)| *x += y);
                }
            }
        }
    }
    let mut d = sum.expect("a vehicle has wheels");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(recipe.seed);
    let mut channels = d.outputs.split_off(wheels);
    for c in &mut channels {
        let rms = (c.values.iter().map(|v| v * v).sum::<f64>() / c.values.len() as f64).sqrt();
        for v in &mut c.values {
            *v += recipe.noise * rms * gauss(&mut rng);
        }
    }
    let mut bases = d.outputs;
    d.input = bases.remove(0).values;
    d.outputs = bases.into_iter().chain(channels).collect();
    d
}
