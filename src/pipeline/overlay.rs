//! The model overlay: the rig file's model driven by the measured base
//! displacement, run alongside the recording, its predictions of the
//! measured channels sent to the live view as `model/<channel>` (and the
//! residual as `residual/<channel>`), and every few seconds the H1
//! estimate from the base input to each of those channels beside the
//! model's FRF. As lossy as its view: beside a viewer it never slows the
//! recording (the router drops for it when it falls behind); beside a
//! saved view it is lossless like the view.

use super::Sink;
use super::live_fit::LiveFitShared;
use super::view::{FrfView, SharedCanvas};
use crate::model::{Discrete, Hold, InputBlock, Model, Simulator};
use crate::recording::{ChannelGroup, Event, SampleBlock};
use crate::rig::Rig;
use nalgebra::DMatrix;
use std::convert::Infallible;
use std::sync::Arc;

/// The quantities a rig usually measures, overlaid (every model output
/// would multiply the view's data for little gain).
const OVERLAID: &[&str] = &[
    "voltage",
    "current",
    "force",
    "relative_displacement",
    "top_acceleration",
    "bottom_acceleration",
];

/// Which channel of the group drives the model and which it predicts.
struct Plan {
    group: u16,
    channels: usize,
    input: usize,
    /// (column in the group, model output row, channel name)
    outputs: Vec<(usize, usize, String)>,
}

pub struct OverlaySink {
    model: Model,
    /// The rig the model came from; a live fit's values replace its keys.
    rig: Rig,
    /// A live fit to follow, and the estimate version last applied.
    follow: Option<(Arc<LiveFitShared>, u64)>,
    plan: Plan,
    view: SharedCanvas,
    sim: Option<Simulator>,
    last_input: Option<f64>,
    /// Sequence number the next block should start at.
    next_seq: Option<u64>,
    /// The last `FRF_WINDOW_S` of input and outputs, for the H1 estimate.
    history: Vec<std::collections::VecDeque<f64>>,
    /// Source time of the last FRF update.
    last_frf_ns: Option<i64>,
}

/// H1 estimates use the last this many seconds, updated every
/// `FRF_EVERY_S` seconds of data, up to `FRF_MAX_HZ`.
const FRF_WINDOW_S: f64 = 20.0;
const FRF_EVERY_S: f64 = 4.0;
const FRF_MAX_HZ: f64 = 50.0;
/// A new estimate's simulator starts from rest this long before now.
const WARM_UP_S: f64 = 5.0;

impl OverlaySink {
    /// An overlay for the first group that records a base displacement and
    /// a channel the model predicts; None when there is none (or the rig
    /// has several base inputs).
    pub fn new(rig: &Rig, groups: &[ChannelGroup], view: SharedCanvas) -> Option<OverlaySink> {
        let model = Model::from_rig(rig).ok()?;
        if model.ss.inputs() != 1 {
            return None;
        }
        groups.iter().enumerate().find_map(|(g, grp)| {
            let plan = plan(rig, &model, grp, g)?;
            let history = vec![Default::default(); plan.outputs.len() + 1];
            Some(OverlaySink {
                model: model.clone(),
                rig: rig.clone(),
                follow: None,
                history,
                plan,
                view: view.clone(),
                sim: None,
                last_input: None,
                next_seq: None,
                last_frf_ns: None,
            })
        })
    }
}

impl OverlaySink {
    /// Run the newest estimate of a live fit instead of the rig file's
    /// values, from the moment it is published (the state carries over).
    pub fn follow(mut self, fit: Arc<LiveFitShared>) -> OverlaySink {
        self.follow = Some((fit, 0));
        self
    }

    fn apply_estimate(&mut self) {
        let Some((fit, seen)) = &mut self.follow else {
            return;
        };
        let (version, values) = {
            let s = fit.state();
            (s.version, s.fitted.clone())
        };
        if version == *seen {
            return;
        }
        *seen = version;
        let mut rig = self.rig.clone();
        for (key, v) in values {
            match rig.with_value(&key, v) {
                Ok(r) => rig = r,
                Err(_) => return,
            }
        }
        let Ok(model) = Model::from_rig(&rig) else {
            return;
        };
        if let Some(sim) = &self.sim {
            self.sim = Some(self.warmed_up(&model, 1.0 / sim.disc.dt_s));
        }
        self.model = model;
    }

    /// A simulator of `model` in the state the recent input leaves it:
    /// run from rest over the last `WARM_UP_S` of input (the old model's
    /// state would ring on as a transient that is neither's response).
    fn warmed_up(&self, model: &Model, rate: f64) -> Simulator {
        let mut sim = Simulator::new(Discrete::new(&model.ss, rate, Hold::First));
        let recent = &self.history[0];
        let n = recent.len().min((WARM_UP_S * rate) as usize);
        if n < 2 {
            return sim;
        }
        let u: Vec<f64> = recent.iter().skip(recent.len() - n).copied().collect();
        let _ = sim.run(&base_input(&u, u[0], rate));
        sim
    }

    /// Keep the window's samples; every few seconds of data, estimate H1
    /// (Welch, with coherence) from the base input to each channel and send
    /// it with the model's analytic FRF at the same frequencies.
    fn remember(&mut self, block: &SampleBlock, rate: f64) {
        let keep = (FRF_WINDOW_S * rate) as usize;
        let cols: Vec<usize> = std::iter::once(self.plan.input)
            .chain(self.plan.outputs.iter().map(|o| o.0))
            .collect();
        for (h, &c) in self.history.iter_mut().zip(&cols) {
            h.extend((0..block.rows()).map(|k| block.values[k * self.plan.channels + c]));
            while h.len() > keep {
                h.pop_front();
            }
        }
        let Some(&t) = block.t_source_ns.last() else {
            return;
        };
        let due = self
            .last_frf_ns
            .is_none_or(|last| (t - last) as f64 >= FRF_EVERY_S * 1e9);
        let n = self.history[0].len();
        if !due || (n as f64) < FRF_EVERY_S * rate {
            return;
        }
        self.last_frf_ns = Some(t);
        let input: Vec<f64> = self.history[0].iter().copied().collect();
        let segment = crate::identify::nonparam::segment_len(n);
        let power = input_power(&input, segment);
        let pattern = crate::model::InputPattern::Single(0);
        for ((_, row, name), hist) in self.plan.outputs.iter().zip(&self.history[1..]) {
            let output: Vec<f64> = hist.iter().copied().collect();
            let est = crate::identify::welch_h1(&input, &output, rate, segment);
            let band: Vec<usize> = (1..est.freq_hz.len())
                .filter(|&i| est.freq_hz[i] <= FRF_MAX_HZ)
                .collect();
            let pick = |v: &dyn Fn(usize) -> f64| band.iter().map(|&i| v(i)).collect::<Vec<f64>>();
            let freqs = pick(&|i| est.freq_hz[i]);
            let model: Vec<_> = freqs
                .iter()
                .map(|&f| crate::model::frf::response(&self.model.ss, &pattern, f)[*row])
                .collect();
            let estimate = FrfView {
                freqs_hz: &freqs,
                magnitude: &pick(&|i| est.h[i].norm()),
                phase_deg: &pick(&|i| est.h[i].arg().to_degrees()),
                model_magnitude: &model.iter().map(|h| h.norm()).collect::<Vec<_>>(),
                model_phase_deg: &model
                    .iter()
                    .map(|h| h.arg().to_degrees())
                    .collect::<Vec<_>>(),
                coherence: &pick(&|i| est.coherence[i]),
                input_power: &pick(&|i| power.get(i).copied().unwrap_or(0.0)),
            };
            self.view.log_frf(name, t, &estimate);
        }
    }
}

/// The auto power of `x` per bin of `segment`-sample Welch segments
/// (Hann, half-overlapping, each segment's mean removed), as `welch_h1`
/// averages them; relative scale (the FRF panel masks bins by it).
fn input_power(x: &[f64], segment: usize) -> Vec<f64> {
    let seg = segment.min(x.len()).max(2);
    let fft = realfft::RealFftPlanner::<f64>::new().plan_fft_forward(seg);
    let window = crate::identify::nonparam::hann(seg);
    let (mut buf, mut spec) = (fft.make_input_vec(), fft.make_output_vec());
    let mut power = vec![0.0; seg / 2 + 1];
    let mut start = 0;
    while start + seg <= x.len() {
        let part = &x[start..start + seg];
        let mean = part.iter().sum::<f64>() / seg as f64;
        for ((b, &v), &w) in buf.iter_mut().zip(part).zip(&window) {
            *b = (v - mean) * w;
        }
        if fft.process(&mut buf, &mut spec).is_ok() {
            for (p, c) in power.iter_mut().zip(&spec) {
                *p += c.norm_sqr();
            }
        }
        start += (seg / 2).max(1);
    }
    power
}

/// The measured channels [`OverlaySink::new`] would overlay (and estimate
/// an FRF for) on `groups` with `rig`: the live view's FRF tabs.
pub fn frf_channels(rig: &Rig, groups: &[ChannelGroup]) -> Vec<String> {
    let Ok(model) = Model::from_rig(rig) else {
        return Vec::new();
    };
    if model.ss.inputs() != 1 {
        return Vec::new();
    }
    groups
        .iter()
        .find_map(|g| plan(rig, &model, g, 0))
        .map(|p| p.outputs.into_iter().map(|o| o.2).collect())
        .unwrap_or_default()
}

/// The overlay of group `grp` (number `g`): its base displacement and the
/// channels the model predicts; None without either.
fn plan(rig: &Rig, model: &Model, grp: &ChannelGroup, g: usize) -> Option<Plan> {
    let input = grp
        .channels
        .iter()
        .position(|c| c.quantity == "base_displacement")?;
    let outputs: Vec<(usize, usize, String)> = grp
        .channels
        .iter()
        .enumerate()
        .filter(|(i, c)| *i != input && OVERLAID.contains(&c.quantity.as_str()))
        .filter_map(|(i, c)| {
            let harvester = rig.harvester_of(&c.name);
            let row = model
                .ss
                .outputs
                .iter()
                .position(|o| o.measures(&c.quantity, harvester))?;
            Some((i, row, c.name.clone()))
        })
        .collect();
    if outputs.is_empty() {
        return None;
    }
    Some(Plan {
        group: g as u16,
        channels: grp.channels.len(),
        input,
        outputs,
    })
}

/// The model's input for displacements `u` following `previous`: the
/// base velocity by differences (the damper's feedthrough); the base
/// acceleration output is not overlaid.
fn base_input(u: &[f64], previous: f64, rate: f64) -> InputBlock {
    let n = u.len();
    let mut prev = previous;
    let v: Vec<f64> = u
        .iter()
        .map(|x| {
            let d = (x - prev) * rate;
            prev = *x;
            d
        })
        .collect();
    InputBlock {
        displacement: DMatrix::from_row_slice(1, n, u),
        velocity: DMatrix::from_row_slice(1, n, &v),
        acceleration: DMatrix::zeros(1, n),
    }
}

impl Sink for OverlaySink {
    type Error = Infallible;

    fn write_block(&mut self, block: &SampleBlock) -> Result<(), Infallible> {
        if block.group != self.plan.group || block.rows() < 2 && self.sim.is_none() {
            return Ok(());
        }
        self.apply_estimate();
        // Blocks dropped for this lossy sink break the input: start over
        // from rest (the transient shows in the residual).
        if self.next_seq.is_some_and(|s| s != block.first_seq) {
            self.sim = None;
            self.last_input = None;
        }
        self.next_seq = Some(block.first_seq + block.rows() as u64);
        let n = block.rows();
        let t = &block.t_source_ns;
        if self.sim.is_none() {
            let step = (t[1] - t[0]).max(1) as f64;
            self.sim = Some(Simulator::new(Discrete::new(
                &self.model.ss,
                1e9 / step,
                Hold::First,
            )));
        }
        let sim = self.sim.as_mut().expect("made above");
        let rate = 1.0 / sim.disc.dt_s;
        let u: Vec<f64> = (0..n)
            .map(|k| block.values[k * self.plan.channels + self.plan.input])
            .collect();
        let input = base_input(&u, self.last_input.unwrap_or(u[0]), rate);
        self.last_input = u.last().copied();
        let y = sim.run(&input);
        for (col, row, name) in &self.plan.outputs {
            let model: Vec<f64> = (0..n).map(|k| y[(*row, k)]).collect();
            let measured: Vec<f64> = (0..n)
                .map(|k| block.values[k * self.plan.channels + col])
                .collect();
            // The view may be gone; the overlay is best effort.
            let _ = self.view.log_overlay(name, t, &model, &measured);
        }
        self.remember(block, rate);
        Ok(())
    }

    fn write_event(&mut self, _event: &Event) -> Result<(), Infallible> {
        // Events are drawn by the view itself; the overlay only runs the model.
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<String, Infallible> {
        Ok(format!(
            "live view: model overlay of {} channel(s)",
            self.plan.outputs.len()
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::Source;

    /// The FRF tabs are the overlaid channels: never the base input.
    #[test]
    fn frf_channels_are_the_overlaid_outputs_not_the_input() {
        let rig = Rig::parse(
            include_str!("../../rigs/thesis-2dof-shaker.toml"),
            "shaker",
            &[],
        )
        .unwrap();
        let model = Model::from_rig(&rig).unwrap();
        let source = super::super::sim::SimSource {
            name: "sim".into(),
            channels: super::super::sim::sim_channels(&model.ss, &rig.channels),
            ss: model.ss,
            run: crate::simulation::Run {
                excitation: "sine:freq_hz=5,amplitude_m=0.001".parse().unwrap(),
                duration_s: 1.0,
                rate_hz: 1000.0,
                hold: crate::model::Hold::First,
                pattern: crate::model::InputPattern::Single(0),
            },
            pacing: crate::rig::Pacing::Max,
            seed: 1,
            start_ns: 0,
            block_rows: 100,
            oversample: 1,
        };
        let groups = source.groups();
        let frf = frf_channels(&rig, &groups);
        assert!(!frf.is_empty(), "{:?}", groups[0].channels);
        let input = groups[0]
            .channels
            .iter()
            .find(|c| c.quantity == "base_displacement")
            .map(|c| c.name.clone())
            .unwrap();
        assert!(!frf.contains(&input), "{frf:?}");
        let view = crate::viewer::RerunSink::new(
            &groups,
            &crate::viewer::ViewerTarget::Memory,
            &crate::viewer::ViewerOptions::default(),
        )
        .unwrap();
        let overlay = OverlaySink::new(&rig, &groups, Arc::new(view.handle())).unwrap();
        let names: Vec<String> = overlay.plan.outputs.iter().map(|o| o.2.clone()).collect();
        assert_eq!(names, frf, "the overlay and the tabs agree");
    }
}
