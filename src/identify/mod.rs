//! Parameter identification: fit a rig's physical parameters to measured
//! base-excitation data.
//!
//! Three stages, each its own file: the non-parametric estimate (`nonparam`:
//! Welch H1 frequency responses with coherence, resonances and half-power
//! loss factors, thesis eq 3.8-3.9, and from them starting values), the
//! grey-box fit (`freqfit` on the H1 estimate for a cheap start, then
//! `fit`: Levenberg-Marquardt, `lm`, of the exactly discretised model to
//! the time series, with the unknown initial state estimated by variable
//! projection, `timefit`, its per-sample loops in `kernel`), and the
//! uncertainty of the result (`uncertainty`). The parameters are rig keys
//! (`params`); the result is a serialisable [`Identification`]
//! (`result`); bad records are caught first (`validate`). `windows` fits
//! a long recording window by window in bounded memory; `modal` is the
//! impact-hammer analysis policy of `identify --modal`; `live` refits a
//! sliding window while data comes in, and `publish` says which of its
//! fits may be shown as estimates.
//!
//! Pure: datasets and rigs in, numbers out. This module must not read
//! files, parse command lines or print; the CLI does that.

pub mod batch;
mod bench;
mod fit;
mod freqfit;
mod hac;
pub mod joint;
mod kernel;
pub mod live;
mod lm;
pub mod modal;
pub mod nonparam;
mod params;
pub mod plan;
pub mod publish;
mod result;
pub mod stage;
mod start;
pub(crate) mod synth;
mod timefit;
mod uncertainty;
mod validate;
pub mod windows;

#[cfg(test)]
mod coverage_tests;
#[cfg(test)]
mod joint_tests;
#[cfg(test)]
mod stage_tests;
#[cfg(test)]
mod tests;

pub use bench::{BenchFigures, bench};
pub use live::{LiveFit, LiveFitStats, LiveFitter, LiveOptions, LiveWindow, WhenBusy};
pub use nonparam::{FrfEstimate, ModalPeak, modal_from_frf, resolved_modes, welch_h1};
pub use params::{DEFAULT_KEYS, display_name};
pub use plan::{FitChannels, FitOutput, OUTPUT_QUANTITIES};
pub use publish::{HeldBack, HoldBack, PublishLimits};
pub use result::{
    FitSummary, Identification, ModalSummary, ParameterEstimate, PredictedChannel,
    SegmentPrediction, WarmStart,
};
pub use windows::{LeftOut, TemperatureChannel, WindowError, WindowFit, WindowSpan, Windows};

use crate::rig::Rig;

/// What the dataset's input signal is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BaseInput {
    /// Base (shaker or road) displacement, m.
    Displacement,
    /// Base acceleration, m/s^2 (integrated inside the model).
    Acceleration,
}

/// One measured output channel, sampled with the dataset's input.
#[derive(Clone, Debug, PartialEq)]
pub struct MeasuredChannel {
    /// A model quantity: `voltage`, `top_acceleration`,
    /// `relative_displacement`, ... (as `OutputDef::quantity`).
    pub quantity: String,
    /// Which harvester / corner (0 for a quarter car).
    pub harvester: usize,
    pub values: Vec<f64>,
}

/// One uniformly sampled segment without gaps.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    pub rate_hz: f64,
    /// Time of the first sample (for messages), ns.
    pub t0_ns: i64,
    pub input: Vec<f64>,
    pub input_kind: BaseInput,
    pub outputs: Vec<MeasuredChannel>,
}

impl Dataset {
    pub fn samples(&self) -> usize {
        self.input.len()
    }

    /// Time of sample `k` in seconds (from `t0_ns`).
    pub fn time_s(&self, k: usize) -> f64 {
        self.t0_ns as f64 * 1e-9 + k as f64 / self.rate_hz
    }

    /// Time of sample `k` in ns, on the uniform grid from `t0_ns`.
    pub fn time_ns(&self, k: usize) -> i64 {
        self.t0_ns + (k as f64 / self.rate_hz * 1e9).round() as i64
    }
}

/// How to identify.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// Rig keys to fit (dotted, as `Rig::value`); default [`DEFAULT_KEYS`].
    pub keys: Vec<String>,
    /// Random restarts of the frequency-domain pre-fit around the start.
    pub restarts: usize,
    /// Seed of the restarts.
    pub seed: u64,
    /// Maximum Levenberg-Marquardt iterations of the time-domain fit.
    pub max_iterations: usize,
    /// Skip the frequency-domain pre-fit (start the time-domain fit from
    /// the non-parametric values or the rig).
    pub time_domain_only: bool,
    /// Fit the suspension stage of this corner (harvester) alone, driven
    /// by its measured wheel motion (`stage`), instead of the whole rig
    /// driven by the base: a road test, where the road is not measured.
    pub stage: Option<usize>,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            keys: DEFAULT_KEYS.iter().map(|k| k.to_string()).collect(),
            restarts: 6,
            seed: 0,
            max_iterations: 40,
            time_domain_only: false,
            stage: None,
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum IdentifyError {
    #[error("no segments to identify from")]
    NoSegments,
    #[error(
        "no base motion channel (quantity base_displacement or base_acceleration) and no wheel motion (bottom_acceleration or bottom_displacement): the input of the fit is missing"
    )]
    NoBaseMotion,
    #[error("group {group} has no channel the model predicts (quantities {quantities})")]
    NoOutputChannel { group: String, quantities: String },
    #[error("segment {segment}: the input (base motion) channel is missing or empty")]
    MissingInput { segment: usize },
    #[error(
        "segment {segment}: no measured channel the model predicts (given: {given}; the model predicts: {predicted})"
    )]
    MissingOutputs {
        segment: usize,
        given: String,
        predicted: String,
    },
    #[error("segment {segment}: channel `{channel}` has {len} samples, the input {input_len}")]
    LengthMismatch {
        segment: usize,
        channel: String,
        len: usize,
        input_len: usize,
    },
    #[error("segment {segment}: sample rate {rate_hz} Hz is not positive and finite")]
    BadRate { segment: usize, rate_hz: f64 },
    #[error(
        "segment {segment}: channel `{channel}` has {count} NaN or infinite samples between {from_s:.4} s and {to_s:.4} s"
    )]
    NonFinite {
        segment: usize,
        channel: String,
        count: usize,
        from_s: f64,
        to_s: f64,
    },
    #[error(
        "segment {segment}: channel `{channel}` looks clipped: {count} samples sit at exactly {level} between {from_s:.4} s and {to_s:.4} s; trim the record or fix the range"
    )]
    Clipped {
        segment: usize,
        channel: String,
        level: f64,
        count: usize,
        from_s: f64,
        to_s: f64,
    },
    #[error("segment {segment}: channel `{channel}` is constant ({value}): no signal")]
    Flat {
        segment: usize,
        channel: String,
        value: f64,
    },
    #[error(
        "segment {segment}: record of {duration_s:.3} s is shorter than {needed_s:.3} s, {periods} periods of the lowest resonance ({lowest_hz:.3} Hz)"
    )]
    TooShort {
        segment: usize,
        duration_s: f64,
        needed_s: f64,
        periods: f64,
        lowest_hz: f64,
    },
    #[error("unknown rig key `{key}` to fit (numeric keys of this rig: {known})")]
    UnknownKey { key: String, known: String },
    #[error("rig key `{key}` starts at {value}: fitted parameters must be positive")]
    NonPositive { key: String, value: f64 },
    #[error(
        "the rig has {inputs} base inputs; identification supports one (a quarter car), every wheel's base displacement fitted jointly (a four-poster: channels of quantity base_displacement with `harvester = N` for each wheel), or each corner's suspension stage from its wheel motion (channels of quantity bottom_acceleration or bottom_displacement with `harvester = N`)"
    )]
    MultipleInputs { inputs: usize },
    #[error("no corner (harvester) {harvester}: the rig has {corners}")]
    NoCorner { harvester: usize, corners: usize },
    #[error("rig rejected parameter values: {0}")]
    Rig(String),
    #[error("the model cannot be built: {0}")]
    Model(String),
    #[error("the fit failed: the simulation is not finite at the start values")]
    NotFinite,
    /// A four-poster's joint plan refused (`FitChannels::find_joint`: a
    /// wheel without its base, bases in several groups, accelerations).
    #[error("{0}")]
    JointPlan(String),
}

/// Identify `options.keys` of `rig` from `segments` (sharing the
/// parameters, each with its own initial state). See the module docs for
/// the stages.
pub fn identify(
    rig: &Rig,
    segments: &[Dataset],
    options: &Options,
) -> Result<Identification, IdentifyError> {
    fit::identify(rig, segments, options)
}

/// The response of the model with `fitted`'s values to each segment, from
/// its best initial state (for drawing the fit over the data).
pub fn predict(
    rig: &Rig,
    segments: &[Dataset],
    fitted: &WarmStart,
) -> Result<Vec<SegmentPrediction>, IdentifyError> {
    fit::predict(rig, segments, fitted)
}

/// The name fitted key `key` has in results (`bl_tm`, `model.m2_kg`): a
/// stage's corner keys are named as the quarter car's.
pub fn parameter_name(key: &str, stage: Option<usize>) -> String {
    match stage {
        Some(_) => stage::display_name(key),
        None => display_name(key),
    }
}

/// Check that `keys` are numeric, positive keys of `rig` (what `--fit`
/// names), before any data arrives.
pub fn check_keys(rig: &Rig, keys: &[String]) -> Result<(), IdentifyError> {
    params::ParamSpace::new(rig, keys, None).map(|_| ())
}

/// Refit from a previous result (e.g. the last window of a live sliding
/// refit): time domain only, starting at `previous`'s values and reusing
/// its noise levels, so a few iterations suffice.
pub fn refit(
    rig: &Rig,
    segments: &[Dataset],
    previous: &WarmStart,
    max_iterations: usize,
) -> Result<Identification, IdentifyError> {
    fit::refit(rig, segments, previous, max_iterations)
}
