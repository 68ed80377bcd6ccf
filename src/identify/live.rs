//! Live identification: a sliding window over the incoming samples and the
//! refit policy that runs on it while a test goes on.
//!
//! [`LiveWindow`] keeps the last `window_s` of the fit's columns (input and
//! outputs of one group) and says when a refit is due, every `every_s` of
//! data. Samples a lossy consumer missed leave a gap in the times, and
//! gaps split the window into segments (each with its own initial state),
//! as they do offline.
//!
//! [`LiveFitter`] decides how to fit a window: the first time, and while a
//! parameter is not identifiable or the last fit did not converge, the full
//! identification (non-parametric start, frequency-domain restarts, time
//! domain); otherwise a warm-started time-domain refit from the last
//! values, a few iterations. A warm refit that fails, does not converge or
//! fits clearly worse than the last window (summed NRMSE up by half) is
//! redone in full and the better of the two kept, so a wrong local minimum
//! cannot persist. Segments too short to fit (a few periods of the lowest
//! mode, between gaps) are left out of a window rather than failing it.
//! [`WhenBusy`] says whether a window due while a fit runs is skipped (a
//! live view) or waited for (a saved view). Each fit is then judged
//! (`publish`): one the window could not support (input not near the
//! modes, a parameter left free or loose, a poor fit) is held back,
//! counted and not shown as an estimate; the excitation check uses the
//! modes of the last shown estimate, or of the start rig before there is
//! one. Pure: blocks in, estimates out; the threads that run it live in
//! `pipeline::live_fit`.

use super::publish::{HeldBack, PublishLimits};
use super::{Dataset, FitChannels, Identification, IdentifyError, Options, WarmStart};
use crate::recording::SampleBlock;
use crate::rig::Rig;
use std::collections::VecDeque;

/// How the live refit runs.
#[derive(Clone, Debug, PartialEq)]
pub struct LiveOptions {
    /// Length of the sliding window, s of data.
    pub window_s: f64,
    /// A refit every this many s of data.
    pub every_s: f64,
    /// Levenberg-Marquardt iterations of a warm refit.
    pub max_iterations: usize,
    /// The full identification's options (keys to fit, restarts).
    pub fit: Options,
    /// What happens to a window that comes due (by source time, every
    /// `every_s` of data) while the last fit is still running.
    pub when_busy: WhenBusy,
    /// What a fit must meet to be shown as an estimate.
    pub publish: PublishLimits,
}

/// What to do with a due window while a fit is still running.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum WhenBusy {
    /// Skip it (counted): a live view must keep up with its source, and a
    /// slow fit only delays the estimates.
    #[default]
    Skip,
    /// Wait for the fit: a saved view holds every fit a real-time run
    /// would make, however fast the source (`--max-speed`).
    Wait,
}

impl Default for LiveOptions {
    fn default() -> LiveOptions {
        LiveOptions {
            window_s: 10.0,
            every_s: 2.0,
            max_iterations: 10,
            fit: Options::default(),
            when_busy: WhenBusy::Skip,
            publish: PublishLimits::default(),
        }
    }
}

/// The last `window_s` of one group's fit columns.
#[derive(Clone, Debug)]
pub struct LiveWindow {
    pub plan: FitChannels,
    /// Columns of the group (row stride of its blocks).
    stride: usize,
    columns: Vec<usize>,
    t: VecDeque<i64>,
    values: Vec<VecDeque<f64>>,
    window_ns: i64,
    every_ns: i64,
    last_due_ns: Option<i64>,
}

impl LiveWindow {
    pub fn new(plan: FitChannels, stride: usize, options: &LiveOptions) -> LiveWindow {
        let columns = plan.columns();
        LiveWindow {
            values: vec![VecDeque::new(); columns.len()],
            columns,
            plan,
            stride,
            t: VecDeque::new(),
            window_ns: (options.window_s * 1e9) as i64,
            every_ns: (options.every_s * 1e9) as i64,
            last_due_ns: None,
        }
    }

    /// Take a block's rows if it is the fit's group; forget what fell out
    /// of the window.
    pub fn push(&mut self, block: &SampleBlock) {
        if usize::from(block.group) != self.plan.group || self.stride == 0 {
            return;
        }
        for (k, row) in block.values.chunks_exact(self.stride).enumerate() {
            self.t.push_back(block.t_source_ns[k]);
            for (v, c) in self.values.iter_mut().zip(&self.columns) {
                v.push_back(row[*c]);
            }
        }
        let Some(&last) = self.t.back() else { return };
        while self.t.front().is_some_and(|t0| last - t0 >= self.window_ns) {
            self.t.pop_front();
            self.values.iter_mut().for_each(|v| {
                v.pop_front();
            });
        }
    }

    /// Source time of the newest sample.
    pub fn end_ns(&self) -> Option<i64> {
        self.t.back().copied()
    }

    /// Seconds of data in the window.
    pub fn span_s(&self) -> f64 {
        match (self.t.front(), self.t.back()) {
            (Some(a), Some(b)) => (b - a) as f64 * 1e-9,
            _ => 0.0,
        }
    }

    /// Whether `every_s` of data arrived since the last due window (the
    /// first is due once the window holds `every_s`); marks it taken.
    pub fn take_due(&mut self) -> bool {
        let Some(end) = self.end_ns() else {
            return false;
        };
        let due = match self.last_due_ns {
            None => self.span_s() * 1e9 >= self.every_ns as f64,
            Some(last) => end - last >= self.every_ns,
        };
        if due {
            self.last_due_ns = Some(end);
        }
        due
    }

    /// Whether data arrived since the last due window.
    pub fn has_new_data(&self) -> bool {
        self.end_ns().is_some() && self.last_due_ns != self.end_ns()
    }

    /// The window's segments (split at gaps).
    pub fn segments(&self) -> Vec<Dataset> {
        let t: Vec<i64> = self.t.iter().copied().collect();
        let cols: Vec<Vec<f64>> = self
            .values
            .iter()
            .map(|v| v.iter().copied().collect())
            .collect();
        self.plan.segments(&t, &cols, i64::MIN, i64::MAX)
    }
}

/// Counts of what the live fitter did. Each window fitted counts once as
/// `full_fits` (from the rig's start values) or `warm_fits` (from the
/// previous estimate), and once as `fits` (an estimate) or `failures`, so
/// `full_fits + warm_fits == fits + failures`; `held_back` of the `fits`
/// were not shown (`publish`).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct LiveFitStats {
    /// Windows that gave an estimate.
    pub fits: usize,
    pub full_fits: usize,
    pub warm_fits: usize,
    /// Warm-started windows whose refit was poor and was redone in full
    /// (counted in `warm_fits` only).
    pub redone: usize,
    pub failures: usize,
    /// Estimates held back as unreliable (counted in `fits`).
    pub held_back: usize,
}

impl LiveFitStats {
    /// Windows fitted, whether or not they gave an estimate.
    pub fn tried(&self) -> usize {
        self.full_fits + self.warm_fits
    }

    /// Estimates shown.
    pub fn shown(&self) -> usize {
        self.fits - self.held_back
    }

    /// The counts in words, adding up: "3 windows fitted (1 from the start
    /// values, 2 warm-started from the previous estimate, 1 of them redone
    /// in full): 3 estimates, 0 failed; 1 estimate held back as unreliable
    /// (not drawn)".
    pub fn describe(&self) -> String {
        let redone = if self.redone > 0 {
            format!(", {} of them redone in full", self.redone)
        } else {
            String::new()
        };
        format!(
            "{} windows fitted ({} from the start values, {} warm-started from the previous estimate{redone}): {} estimates, {} failed; {} held back as unreliable (not drawn)",
            self.tried(),
            self.full_fits,
            self.warm_fits,
            self.fits,
            self.failures,
            match self.held_back {
                1 => "1 estimate".to_string(),
                n => format!("{n} estimates"),
            }
        )
    }
}

/// The refit policy (module docs).
#[derive(Clone, Debug)]
pub struct LiveFitter {
    rig: Rig,
    /// Shorter segments (between gaps) are left out of a window's fit.
    min_segment_s: f64,
    options: LiveOptions,
    /// Natural frequencies of the start rig (the excitation check's band
    /// before there is a shown estimate).
    start_modes_hz: Vec<f64>,
    last: Option<Identification>,
    /// The last estimate shown.
    shown: Option<Identification>,
    pub stats: LiveFitStats,
}

/// One window's fit and whether it may be shown.
#[derive(Clone, Debug)]
pub struct LiveFit {
    pub result: Identification,
    /// Why it is not shown as an estimate (none: it is).
    pub held_back: Option<HeldBack>,
}

impl LiveFitter {
    /// `rig` holds the starting values (the rig file's, however wrong).
    pub fn new(rig: Rig, options: LiveOptions) -> LiveFitter {
        let model = match options.fit.stage {
            Some(h) => super::stage::stage_model(&rig, h).ok(),
            None => crate::model::Model::from_rig(&rig).ok(),
        };
        LiveFitter {
            min_segment_s: min_segment_s(model.as_ref()),
            start_modes_hz: model.as_ref().map(modes_hz).unwrap_or_default(),
            rig,
            options,
            last: None,
            shown: None,
            stats: LiveFitStats::default(),
        }
    }

    /// The rig the fits start from.
    pub fn rig(&self) -> &Rig {
        &self.rig
    }

    pub fn last(&self) -> Option<&Identification> {
        self.last.as_ref()
    }

    /// The last estimate shown (not held back).
    pub fn shown(&self) -> Option<&Identification> {
        self.shown.as_ref()
    }

    /// Fit one window's segments (those long enough: see `min_segment`)
    /// and judge the result (`publish`). A held-back fit still seeds the
    /// next warm start: it fits the newest data best, and a poor warm
    /// refit is redone in full.
    pub fn fit(&mut self, segments: &[Dataset]) -> Result<LiveFit, IdentifyError> {
        // Counted once here, whatever happens next (`LiveFitStats`).
        if self.settled().is_some() {
            self.stats.warm_fits += 1;
        } else {
            self.stats.full_fits += 1;
        }
        let long: Vec<Dataset> = segments
            .iter()
            .filter(|d| d.samples() as f64 / d.rate_hz >= self.min_segment_s)
            .cloned()
            .collect();
        let result = if long.is_empty() {
            Err(IdentifyError::NoSegments)
        } else {
            self.fit_inner(&long)
        };
        let result = match result {
            Ok(r) => r,
            Err(e) => {
                self.stats.failures += 1;
                return Err(e);
            }
        };
        self.stats.fits += 1;
        let modes = self
            .shown
            .as_ref()
            .map_or(&self.start_modes_hz, |s| &s.modal.natural_frequencies_hz);
        let held_back = self.options.publish.judge(&result, &long, modes);
        if held_back.is_some() {
            self.stats.held_back += 1;
        } else {
            self.shown = Some(result.clone());
        }
        self.last = Some(result.clone());
        Ok(LiveFit { result, held_back })
    }

    /// The last estimate, when a refit can start from it.
    fn settled(&self) -> Option<&Identification> {
        self.last
            .as_ref()
            .filter(|l| l.fit.converged && l.parameters.iter().all(|(_, p)| p.identifiable))
    }

    fn fit_inner(&mut self, segments: &[Dataset]) -> Result<Identification, IdentifyError> {
        let Some(last) = self.settled() else {
            return super::identify(&self.rig, segments, &self.options.fit);
        };
        let previous = nrmse_sum(last);
        let warm: WarmStart = last.warm.clone();
        let refit = super::refit(&self.rig, segments, &warm, self.options.max_iterations);
        let good = refit
            .as_ref()
            .is_ok_and(|r| r.fit.converged && nrmse_sum(r) <= 1.5 * previous);
        if good {
            return refit;
        }
        self.stats.redone += 1;
        let full = super::identify(&self.rig, segments, &self.options.fit);
        match (refit, full) {
            (Ok(a), Ok(b)) => Ok(if nrmse_sum(&a) < nrmse_sum(&b) { a } else { b }),
            (Ok(a), Err(_)) => Ok(a),
            (Err(_), full) => full,
        }
    }
}

/// 1 s, or three periods of the fitted model's lowest mode if longer
/// (what `validate` asks of every segment), with a margin for the start
/// values' error. The model is the whole rig's, or a stage's (its modes
/// are not the whole car's).
fn min_segment_s(model: Option<&crate::model::Model>) -> f64 {
    let lowest = model
        .and_then(|m| modes_hz(m).first().copied())
        .filter(|f| *f > 0.0);
    lowest.map_or(1.0, |f| (1.5 * super::validate::PERIODS / f).max(1.0))
}

/// Natural frequencies of the model's modes.
fn modes_hz(model: &crate::model::Model) -> Vec<f64> {
    crate::model::frf::modes(&model.ss)
        .iter()
        .map(|m| m.natural_freq_hz)
        .collect()
}

fn nrmse_sum(r: &Identification) -> f64 {
    r.fit.nrmse.values().sum()
}

#[cfg(test)]
mod tests {
    use super::super::publish::HoldBack;
    use super::super::synth::{self, Recipe};
    use super::super::{BaseInput, DEFAULT_KEYS};
    use super::*;
    use crate::recording::{ChannelGroup, ChannelInfo};

    fn truth() -> Rig {
        Rig::parse(
            include_str!("../../rigs/thesis-2dof-halbach.toml"),
            "halbach",
            &[],
        )
        .expect("rig")
    }

    /// A synthesised 24 s record at 1 kHz as blocks of 100 rows.
    fn blocks(rig: &Rig) -> (Vec<ChannelGroup>, Vec<SampleBlock>) {
        let quantities = ["voltage", "top_acceleration"];
        let d = synth::dataset(
            rig,
            &Recipe {
                excitation: "random:from_hz=1,to_hz=40,rms_m=0.001,seed=3",
                duration_s: 24.0,
                skip_s: 0.0,
                rate_hz: 1000.0,
                input_kind: BaseInput::Displacement,
                quantities: &quantities,
                noise: 0.01,
                seed: 3,
            },
        );
        let groups = vec![ChannelGroup {
            name: "daq".into(),
            channels: vec![
                ChannelInfo::new("zb", "base_displacement", "m"),
                ChannelInfo::new("u", "voltage", "V"),
                ChannelInfo::new("a", "top_acceleration", "m/s^2"),
            ],
        }];
        (groups, synth::blocks(&d, 100))
    }

    #[test]
    fn the_window_slides_and_refits_are_due_every_few_seconds() {
        let rig = truth();
        let (groups, blocks) = blocks(&rig);
        let plan = FitChannels::find(&rig, &groups).expect("plan");
        let options = LiveOptions::default();
        let mut w = LiveWindow::new(plan, 3, &options);
        let mut due_at = Vec::new();
        for b in &blocks {
            w.push(b);
            if w.take_due() {
                due_at.push(w.end_ns().unwrap_or(0) / 1_000_000);
            }
        }
        assert_eq!(due_at.first(), Some(&2099));
        assert!(due_at.windows(2).all(|p| p[1] - p[0] == 2000), "{due_at:?}");
        assert!((w.span_s() - 9.999).abs() < 1e-9, "{}", w.span_s());
        let s = w.segments();
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].samples(), 10_000);
        assert_eq!(s[0].t0_ns, 14_000_000_000);
    }

    #[test]
    fn a_short_segment_between_gaps_is_left_out_rather_than_failing_the_fit() {
        let rig = truth();
        let (groups, mut blocks) = blocks(&rig);
        // 100 ms blocks: lose 15.0-15.2 s and 15.4-15.6 s, which leaves a
        // 0.2 s segment between the gaps (less than 3 periods at 6 Hz).
        for k in [155, 154, 151, 150] {
            blocks.remove(k);
        }
        let plan = FitChannels::find(&rig, &groups).expect("plan");
        let options = LiveOptions::default();
        let mut w = LiveWindow::new(plan, 3, &options);
        blocks.iter().for_each(|b| w.push(b));
        let segments = w.segments();
        let lengths: Vec<usize> = segments.iter().map(|d| d.samples()).collect();
        assert_eq!(lengths, vec![1000, 200, 8400], "{lengths:?}");
        let direct = super::super::identify(&rig, &segments, &options.fit);
        assert!(
            matches!(direct, Err(IdentifyError::TooShort { segment: 1, .. })),
            "{direct:?}"
        );
        let mut fitter = LiveFitter::new(rig.clone(), options);
        let r = fitter
            .fit(&segments)
            .expect("the short segment is left out")
            .result;
        let bl = r.parameter("bl_tm").expect("bl").value;
        assert!((bl / 2.8 - 1.0).abs() < 0.01, "{bl}");
    }

    #[test]
    fn the_fitter_converges_from_wrong_values_and_then_refits_warm() {
        let truth = truth();
        let wrong = synth::perturbed(&truth, &DEFAULT_KEYS, &[2.0, 0.5, 3.0, 1.0 / 3.0, 1.5]);
        let (groups, blocks) = blocks(&truth);
        let plan = FitChannels::find(&wrong, &groups).expect("plan");
        let options = LiveOptions::default();
        let mut w = LiveWindow::new(plan, 3, &options);
        let mut fitter = LiveFitter::new(wrong, options);
        let (mut last, mut fitted) = (None, Vec::new());
        for b in &blocks {
            w.push(b);
            if w.take_due() {
                fitted = w.segments();
                last = Some(fitter.fit(&fitted).expect("fit").result);
            }
        }
        let last = last.expect("fitted");
        for (key, v) in DEFAULT_KEYS.iter().zip(&last.warm.values) {
            let t = truth.value(key).expect("key");
            assert!((v / t - 1.0).abs() < 0.01, "{key}: {v} vs {t}");
        }
        // The prediction of the fitted model leaves exactly the fit's
        // residual (NRMSE per channel).
        let segments = fitted;
        let predicted =
            super::super::predict(fitter.rig(), &segments, &last.warm).expect("predict");
        for (ch, measured) in predicted[0].channels.iter().zip(&segments[0].outputs) {
            let e2: f64 = ch
                .values
                .iter()
                .zip(&measured.values)
                .map(|(p, y)| (y - p).powi(2))
                .sum();
            let y2: f64 = measured.values.iter().map(|y| y * y).sum();
            let nrmse = (e2 / y2).sqrt();
            let reported = last
                .fit
                .nrmse
                .iter()
                .find(|(k, _)| k.starts_with(&ch.quantity))
                .map(|(_, v)| *v)
                .expect("reported");
            assert!(
                (nrmse - reported).abs() < 1e-6 * reported,
                "{}: {nrmse} vs {reported}",
                ch.quantity
            );
        }
        let s = &fitter.stats;
        assert_eq!(s.fits, 11, "{s:?}");
        assert!(s.warm_fits >= 8, "later windows refit warm: {s:?}");
        assert_eq!(s.failures, 0);
        // Each window counts once as full or warm, once as fit or failed.
        assert_eq!(s.full_fits + s.warm_fits, s.fits + s.failures, "{s:?}");
    }

    /// 10 s of `excitation` on the Table 3.1 rig, voltage and top
    /// acceleration, 1 % noise.
    fn window(excitation: &str) -> Dataset {
        let rig = truth();
        synth::dataset(
            &rig,
            &Recipe {
                excitation,
                duration_s: 10.0,
                skip_s: 0.0,
                rate_hz: 1000.0,
                input_kind: BaseInput::Displacement,
                quantities: &["voltage", "top_acceleration"],
                noise: 0.01,
                seed: 5,
            },
        )
    }

    #[test]
    fn a_fit_of_a_window_without_excitation_near_the_modes_is_held_back() {
        let truth = truth();
        let wrong = synth::perturbed(&truth, &DEFAULT_KEYS, &[2.0, 0.5, 3.0, 1.0 / 3.0, 1.5]);
        let mut fitter = LiveFitter::new(wrong, LiveOptions::default());
        // A 1 Hz sine: the whole rig moves with the table, far below its
        // modes (about 6 and 14 Hz), and the fit has nothing to go on.
        let quiet = fitter
            .fit(&[window("sine:freq_hz=1,amplitude_m=0.002")])
            .expect("the optimiser answers");
        let bl = quiet.result.parameter("bl_tm").expect("bl").value;
        let why = quiet.held_back.expect("held back");
        // Nothing else gives it away: it converges, every parameter is
        // identified within the limits and the fit explains the data; only
        // the excitation limit holds it back (and before there was one, it
        // was drawn).
        let without = PublishLimits {
            min_band_share: 0.0,
            ..PublishLimits::default()
        };
        let quiet_window = window("sine:freq_hz=1,amplitude_m=0.002");
        let modes = modes_hz(
            &crate::model::Model::from_rig(&synth::perturbed(
                &truth,
                &DEFAULT_KEYS,
                &[2.0, 0.5, 3.0, 1.0 / 3.0, 1.5],
            ))
            .expect("model"),
        );
        // Since the intervals allow for coloured residuals (`hac`), the
        // wrong model's deterministic residual also leaves bl_tm, c2 and
        // k2 unidentified: no reason but those two.
        let other = without.judge(&quiet.result, &[quiet_window], &modes);
        assert!(
            other.as_ref().is_none_or(|h| h
                .reasons
                .iter()
                .all(|r| matches!(r, HoldBack::Unidentifiable { .. }))),
            "{other:?}"
        );
        assert!((bl / 2.8 - 1.0).abs() > 0.5, "bl_tm {bl}");
        assert!(
            why.reasons.iter().any(|r| matches!(
                r,
                HoldBack::Unexcited { share, .. } if *share < 0.01
            )),
            "{why} (bl_tm {bl})"
        );
        assert!(why.to_string().contains("input excitation"), "{why}");
        assert!(fitter.shown().is_none());
        assert_eq!((fitter.stats.fits, fitter.stats.held_back), (1, 1));
        // Broadband shaking over the modes is shown, and lands on the truth.
        let shaken = fitter
            .fit(&[window("random:from_hz=1,to_hz=40,rms_m=0.001,seed=5")])
            .expect("fit");
        assert_eq!(shaken.held_back, None);
        let bl = shaken.result.parameter("bl_tm").expect("bl").value;
        assert!((bl / 2.8 - 1.0).abs() < 0.01, "{bl}");
        assert_eq!(fitter.shown(), Some(&shaken.result));
        assert_eq!(fitter.stats.shown(), 1);
    }

    #[test]
    fn a_loose_parameter_or_a_poor_fit_is_held_back_in_words() {
        let mut fitter = LiveFitter::new(truth(), LiveOptions::default());
        let d = window("random:from_hz=1,to_hz=40,rms_m=0.001,seed=5");
        let mut r = fitter.fit(std::slice::from_ref(&d)).expect("fit").result;
        let limits = PublishLimits::default();
        let modes = modes_hz(&crate::model::Model::from_rig(&truth()).expect("model"));
        assert_eq!(limits.judge(&r, std::slice::from_ref(&d), &modes), None);
        let bl = r
            .parameters
            .iter_mut()
            .find(|(k, _)| k == "bl_tm")
            .expect("bl");
        bl.1.std = 0.85 * bl.1.value;
        let channel = r.fit.nrmse.keys().next().cloned().expect("a channel");
        r.fit.nrmse.insert(channel.clone(), 0.9);
        let why = limits
            .judge(&r, std::slice::from_ref(&d), &modes)
            .expect("held back");
        assert_eq!(
            why.to_string(),
            format!("bl_tm std 85 % of value (limit 20 %); {channel} NRMSE 0.90 (limit 0.5)")
        );
        let c1 = r
            .parameters
            .iter_mut()
            .find(|(k, _)| k == "c1_ns_per_m")
            .expect("c1");
        c1.1.identifiable = false;
        let why = limits.judge(&r, &[d], &modes).expect("held back");
        assert!(
            why.to_string()
                .starts_with("c1_ns_per_m not identifiable from this window; bl_tm std 85 %"),
            "{why}"
        );
    }

    #[test]
    fn counts_add_up_in_words() {
        let s = LiveFitStats {
            fits: 2,
            full_fits: 1,
            warm_fits: 2,
            redone: 1,
            failures: 1,
            held_back: 1,
        };
        assert_eq!(
            s.describe(),
            "3 windows fitted (1 from the start values, 2 warm-started from the previous estimate, 1 of them redone in full): 2 estimates, 1 failed; 1 estimate held back as unreliable (not drawn)"
        );
        assert_eq!(s.shown(), 1);
    }
}
