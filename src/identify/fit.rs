//! The identification driver: checks, non-parametric start, frequency-domain
//! pre-fit from several starts, time-domain fit with noise weighting, and
//! the result with its uncertainty.
//!
//! Robustness: a local search from rig values off by a factor of 3 can
//! land in a wrong minimum (two (k1, k2) pairs give the same two
//! resonances, for one). So the start is chosen in the frequency domain,
//! where an evaluation costs well under a millisecond: LM from each
//! non-parametric candidate, from the rig's values and from `restarts`
//! seeded random points within a factor of 3 of the first candidate; the
//! lowest cost wins. The time-domain fit then starts close.
//!
//! Noise weighting: a first time-domain pass weights each channel by
//! 1 / its RMS; the residual RMS of that fit is the channel's noise level
//! (model error included), and the final pass weights by its inverse, so
//! the channels enter as the maximum-likelihood fit under white Gaussian
//! noise would weight them. Owns the sequence; the pieces live in the
//! sibling modules.

use super::freqfit::FreqProblem;
use super::lm::{self, LmOptions, LmOutcome};
use super::nonparam::{self, FrfEstimate};
use super::params::ParamSpace;
use super::result::{
    FitSummary, Identification, ModalSummary, ParameterEstimate, PredictedChannel,
    SegmentPrediction, WarmStart,
};
use super::start::{self, ChannelFrf};
use super::timefit::TimeProblem;
use super::uncertainty::{self, Z95};
use super::validate::{self, Channel, Prepared};
use super::{BaseInput, Dataset, IdentifyError, Options};
use crate::model::frf;
use crate::rig::Rig;
use nalgebra::DVector;
use rand::{RngExt, SeedableRng};
use std::collections::BTreeMap;
use std::f64::consts::PI;

struct Checked {
    space: ParamSpace,
    channels: Vec<Channel>,
    prepared: Vec<Prepared>,
    warnings: Vec<String>,
}

fn check(
    rig: &Rig,
    segments: &[Dataset],
    keys: &[String],
    stage: Option<usize>,
) -> Result<Checked, IdentifyError> {
    let space = ParamSpace::new(rig, keys, stage)?;
    let model = space.model(&space.initial())?;
    if model.ss.inputs() != 1 {
        // A four-poster: every wheel's base displacement, fitted jointly.
        super::joint::check_inputs(segments, model.ss.inputs())?;
    }
    let lowest = frf::modes(&model.ss)
        .first()
        .map_or(0.0, |m| m.natural_freq_hz);
    let (channels, prepared, mut warnings) = validate::prepare(&model.ss, segments, lowest)?;
    if let Some(h) = stage {
        warnings.push(format!(
            "{} (the tyre) not identifiable from these channels: the road under the wheel is \
             not measured, so the suspension stage alone was fitted, driven by the wheel motion",
            super::stage::tyre_keys(rig, h).join(", ")
        ));
    }
    Ok(Checked {
        space,
        channels,
        prepared,
        warnings,
    })
}

pub fn identify(
    rig: &Rig,
    segments: &[Dataset],
    options: &Options,
) -> Result<Identification, IdentifyError> {
    let mut c = check(rig, segments, &options.keys, options.stage)?;
    let frfs = channel_frfs(&c.channels, &c.prepared, c.space.input_kind());
    let theta0 = if c.space.inputs() > 1 {
        // A joint fit: the H1 of one input is not the model's response
        // to it alone, so no frequency-domain start; the rig's values.
        let v = c.space.initial();
        DVector::from_iterator(v.len(), v.iter().map(|x| x.ln()))
    } else if options.time_domain_only {
        start_theta(&c, &frfs, &mut Vec::new())
    } else {
        let mut notes = Vec::new();
        let t = prefit(&c, &frfs, options, &mut notes);
        c.warnings.extend(notes);
        t
    };
    let rms: Vec<f64> = channel_rms(&c.channels, &c.prepared);
    let first = TimeProblem::new(&c.space, &c.channels, &c.prepared, inverse(&rms));
    // One step, for the noise levels: its end Jacobian would go unused.
    let opts = LmOptions {
        max_iterations: 1,
        cost_tolerance: 1e-6,
        final_jacobian: false,
        ..LmOptions::default()
    };
    let pass1 =
        lm::minimise(&first.residual_fn(), theta0, &opts).ok_or(IdentifyError::NotFinite)?;
    let noise = noise_levels(&first, &pass1.residual, &rms);
    let problem = TimeProblem::new(&c.space, &c.channels, &c.prepared, inverse(&noise));
    let opts = LmOptions {
        max_iterations: options.max_iterations,
        ..LmOptions::default()
    };
    let out = lm::minimise(&problem.residual_fn(), pass1.theta.clone(), &opts)
        .ok_or(IdentifyError::NotFinite)?;
    let iterations = pass1.iterations + out.iterations;
    Ok(finish(&c, &problem, out, iterations, noise))
}

pub fn refit(
    rig: &Rig,
    segments: &[Dataset],
    previous: &WarmStart,
    max_iterations: usize,
) -> Result<Identification, IdentifyError> {
    let c = check(rig, segments, &previous.keys, previous.stage)?;
    let (noise, theta) = warm_start(&c, previous);
    let problem = TimeProblem::new(&c.space, &c.channels, &c.prepared, inverse(&noise));
    let opts = LmOptions {
        max_iterations,
        cost_tolerance: 1e-8,
        ..LmOptions::default()
    };
    let out = lm::minimise(&problem.residual_fn(), theta, &opts).ok_or(IdentifyError::NotFinite)?;
    let iterations = out.iterations;
    Ok(finish(&c, &problem, out, iterations, noise))
}

/// A previous result's noise level per channel (a channel it did not see:
/// its RMS) and its values as log-parameters.
fn warm_start(c: &Checked, previous: &WarmStart) -> (Vec<f64>, DVector<f64>) {
    let rms = channel_rms(&c.channels, &c.prepared);
    let noise = c
        .channels
        .iter()
        .zip(&rms)
        .map(|(ch, r)| previous.noise.get(&ch.name).copied().unwrap_or(*r))
        .collect();
    let theta = DVector::from_iterator(
        previous.values.len(),
        previous.values.iter().map(|v| v.ln()),
    );
    (noise, theta)
}

/// The response of the model with `fitted`'s values to each segment,
/// from its best initial state (what the fit matched to the data).
pub fn predict(
    rig: &Rig,
    segments: &[Dataset],
    fitted: &WarmStart,
) -> Result<Vec<SegmentPrediction>, IdentifyError> {
    let c = check(rig, segments, &fitted.keys, fitted.stage)?;
    let (noise, theta) = warm_start(&c, fitted);
    let problem = TimeProblem::new(&c.space, &c.channels, &c.prepared, inverse(&noise));
    // The residual is w (y - y_model), segment by segment, channel by
    // channel: the prediction is y - r / w.
    let r = problem.residual(&theta).ok_or(IdentifyError::NotFinite)?;
    let mut at = 0;
    let mut out = Vec::with_capacity(c.prepared.len());
    for p in &c.prepared {
        let mut channels = Vec::with_capacity(p.channels.len());
        for (ch, y) in &p.channels {
            let w = problem.weights[*ch];
            let values = y
                .iter()
                .zip(r.rows(at, y.len()).iter())
                .map(|(y, r)| y - r / w)
                .collect();
            at += y.len();
            channels.push(PredictedChannel {
                quantity: c.channels[*ch].quantity.clone(),
                harvester: c.channels[*ch].harvester,
                values,
            });
        }
        out.push(SegmentPrediction {
            t0_ns: p.source.t0_ns,
            rate_hz: p.source.rate_hz,
            channels,
        });
    }
    Ok(out)
}

impl TimeProblem<'_> {
    fn residual_fn(&self) -> impl Fn(&DVector<f64>) -> Option<DVector<f64>> + '_ {
        move |t| self.residual(t)
    }
}

fn inverse(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| 1.0 / x).collect()
}

/// RMS of each channel over every segment.
fn channel_rms(channels: &[Channel], prepared: &[Prepared]) -> Vec<f64> {
    let mut sum = vec![0.0; channels.len()];
    let mut n = vec![0usize; channels.len()];
    for p in prepared {
        for (c, y) in &p.channels {
            sum[*c] += y.iter().map(|v| v * v).sum::<f64>();
            n[*c] += y.len();
        }
    }
    sum.iter()
        .zip(&n)
        .map(|(s, n)| (s / (*n).max(1) as f64).sqrt().max(1e-300))
        .collect()
}

/// Unweighted residual RMS per channel (floored at 1e-9 of the signal).
fn noise_levels(problem: &TimeProblem, residual: &DVector<f64>, rms: &[f64]) -> Vec<f64> {
    let per = per_channel_sums(problem, residual);
    per.iter()
        .zip(rms)
        .map(|((s, n), r)| ((s / (*n).max(1) as f64).sqrt()).max(1e-9 * r))
        .collect()
}

/// Sum of squared unweighted residuals and sample count per channel.
fn per_channel_sums(problem: &TimeProblem, residual: &DVector<f64>) -> Vec<(f64, usize)> {
    let mut out = vec![(0.0, 0usize); problem.channels.len()];
    let mut at = 0;
    for p in problem.segments {
        for (c, y) in &p.channels {
            let w = problem.weights[*c];
            let part = residual.rows(at, y.len());
            out[*c].0 += part.norm_squared() / (w * w);
            out[*c].1 += y.len();
            at += y.len();
        }
    }
    out
}

/// H1 of every channel from the longest segment, per unit of the
/// realisation's input (`kind`): an acceleration H1 times `-w^2` for a
/// displacement realisation, a displacement H1 over `-w^2` for the stage.
fn channel_frfs(
    channels: &[Channel],
    prepared: &[Prepared],
    kind: BaseInput,
) -> Vec<(usize, FrfEstimate)> {
    let Some(p) = prepared.iter().max_by_key(|p| p.source.samples()) else {
        return Vec::new();
    };
    let d = &p.source;
    let outputs: Vec<&[f64]> = p.channels.iter().map(|(_, y)| y.as_slice()).collect();
    let seg = nonparam::segment_len(d.samples());
    let mut frfs = nonparam::welch_h1_many(&d.input, &outputs, d.rate_hz, seg);
    let power = match (d.input_kind, kind) {
        (BaseInput::Acceleration, BaseInput::Displacement) => 1,
        (BaseInput::Displacement, BaseInput::Acceleration) => -1,
        _ => 0,
    };
    if power != 0 {
        for frf in &mut frfs {
            for (h, f) in frf.h.iter_mut().zip(&frf.freq_hz) {
                // The DC bin of a displacement H1 has no acceleration one.
                let w2 = (2.0 * PI * f).powi(2).max(1e-300);
                *h *= -w2.powi(power);
            }
        }
    }
    p.channels
        .iter()
        .map(|(c, _)| channels[*c].output)
        .zip(frfs)
        .collect()
}

fn start_candidates(
    c: &Checked,
    frfs: &[(usize, FrfEstimate)],
    notes: &mut Vec<String>,
) -> Vec<DVector<f64>> {
    let views: Vec<ChannelFrf> = frfs
        .iter()
        .map(|(o, f)| ChannelFrf {
            quantity: c
                .channels
                .iter()
                .find(|ch| ch.output == *o)
                .map_or("", |ch| ch.quantity.as_str()),
            output: *o,
            frf: f,
        })
        .collect();
    let s = start::start_values(&c.space, &views);
    notes.extend(s.notes);
    let ln = |v: &[f64]| DVector::from_iterator(v.len(), v.iter().map(|x| x.ln()));
    let mut out: Vec<DVector<f64>> = s.candidates.iter().map(|v| ln(v)).collect();
    out.push(ln(&c.space.initial()));
    out
}

/// The first non-parametric candidate (or the rig) without a pre-fit.
fn start_theta(
    c: &Checked,
    frfs: &[(usize, FrfEstimate)],
    notes: &mut Vec<String>,
) -> DVector<f64> {
    start_candidates(c, frfs, notes).remove(0)
}

/// Frequency-domain LM from every candidate and `restarts` random points;
/// the lowest cost's parameters.
fn prefit(
    c: &Checked,
    frfs: &[(usize, FrfEstimate)],
    options: &Options,
    notes: &mut Vec<String>,
) -> DVector<f64> {
    let mut starts = start_candidates(c, frfs, notes);
    let centre = starts[0].clone();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(options.seed);
    for _ in 0..options.restarts {
        let spread = 3f64.ln();
        starts.push(centre.map(|t| t + rng.random_range(-spread..spread)));
    }
    let problem = FreqProblem::new(&c.space, frfs);
    if problem.is_empty() {
        notes.push("no coherent frequency band: the pre-fit was skipped".into());
        return centre;
    }
    let f = |t: &DVector<f64>| problem.residual(t);
    let opts = LmOptions {
        max_iterations: 30,
        cost_tolerance: 1e-8,
        ..LmOptions::default()
    };
    starts
        .into_iter()
        .filter_map(|t| lm::minimise(&f, t, &opts))
        .min_by(|a, b| a.cost.total_cmp(&b.cost))
        .map_or(centre, |o| o.theta)
}

fn finish(
    c: &Checked,
    problem: &TimeProblem,
    out: LmOutcome,
    iterations: usize,
    noise: Vec<f64>,
) -> Identification {
    let values: Vec<f64> = out.theta.iter().map(|t| t.exp()).collect();
    let names: Vec<String> = (c.space.keys.iter())
        .map(|k| super::parameter_name(k, c.space.stage()))
        .collect();
    let unknowns: usize = c
        .prepared
        .iter()
        .map(|p| {
            let augmented = p.source.input_kind == BaseInput::Acceleration
                && c.space.input_kind() == BaseInput::Displacement;
            let extra = if augmented { 2 } else { 0 };
            c.space.base_states() + extra
        })
        .sum();
    let dof = out.residual.len().saturating_sub(values.len() + unknowns);
    let layout: Vec<(usize, usize)> = (c.prepared.iter())
        .map(|p| (p.channels.len(), p.source.samples()))
        .collect();
    let u = uncertainty::analyse_hac(&out.jacobian, &out.residual, &layout, dof, &names);
    let initial = c.space.initial();
    let parameters = names
        .iter()
        .enumerate()
        .map(|(j, n)| {
            let (v, sd) = (values[j], u.sd_log[j]);
            let p = ParameterEstimate {
                value: v,
                std: v * sd,
                ci95: [v * (-Z95 * sd).exp(), v * (Z95 * sd).exp()],
                initial: initial[j],
                identifiable: u.identifiable[j],
            };
            (n.clone(), p)
        })
        .collect();
    let mut warnings = c.warnings.clone();
    warnings.extend(u.warnings.iter().cloned());
    if !out.converged {
        warnings.push(format!(
            "the fit did not converge in {iterations} iterations"
        ));
    }
    let rms = channel_rms(&c.channels, &c.prepared);
    let sums = per_channel_sums(problem, &out.residual);
    let nrmse = c
        .channels
        .iter()
        .zip(&sums)
        .zip(&rms)
        .map(|((ch, (s, n)), r)| (ch.name.clone(), (s / (*n).max(1) as f64).sqrt() / r))
        .collect();
    let noise_map: BTreeMap<String, f64> = c
        .channels
        .iter()
        .map(|ch| ch.name.clone())
        .zip(noise)
        .collect();
    let modes = c
        .space
        .model(&values)
        .map(|m| frf::modes(&m.ss))
        .unwrap_or_default();
    Identification {
        parameters,
        fit: FitSummary {
            nrmse,
            noise: noise_map.clone(),
            iterations,
            converged: out.converged,
            cost: out.cost,
            residual_variance: u.s2,
        },
        modal: ModalSummary {
            natural_frequencies_hz: modes.iter().map(|m| m.natural_freq_hz).collect(),
            damping_ratios: modes.iter().map(|m| m.damping_ratio).collect(),
        },
        correlation: u.correlation,
        warnings,
        warm: WarmStart {
            keys: c.space.keys.clone(),
            values,
            noise: noise_map,
            stage: c.space.stage(),
        },
    }
}
