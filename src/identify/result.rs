//! What identification returns: the serialisable result the CLI prints
//! (`--format json`) and the warm start of a sliding refit. Owns the
//! shapes; it must not compute.

use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};
use std::collections::BTreeMap;

/// One fitted parameter. `std` and `ci95` are NaN (JSON `null`) when it is
/// not identifiable.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParameterEstimate {
    pub value: f64,
    /// Linearised standard error, `value * sd(ln value)`.
    pub std: f64,
    /// `[value exp(-1.96 sd), value exp(1.96 sd)]` with sd of ln value.
    pub ci95: [f64; 2],
    /// Where the fit started (the rig's value).
    pub initial: f64,
    pub identifiable: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FitSummary {
    /// RMS of the residual over RMS of the measured signal, per channel.
    pub nrmse: BTreeMap<String, f64>,
    /// Estimated noise level per channel (its unit), the residual RMS.
    pub noise: BTreeMap<String, f64>,
    /// Time-domain Levenberg-Marquardt iterations.
    pub iterations: usize,
    pub converged: bool,
    /// Sum of squared noise-weighted residuals.
    pub cost: f64,
    /// Residual variance per unit weight (near 1 when consistent).
    pub residual_variance: f64,
}

/// Modes of the fitted model (eigenvalues of A).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModalSummary {
    pub natural_frequencies_hz: Vec<f64>,
    pub damping_ratios: Vec<f64>,
}

/// What a warm-started refit needs from a previous one.
#[derive(Clone, Debug, PartialEq)]
pub struct WarmStart {
    /// Dotted rig keys.
    pub keys: Vec<String>,
    pub values: Vec<f64>,
    /// Noise level per channel name.
    pub noise: BTreeMap<String, f64>,
    /// The corner whose suspension stage was fitted (`Options::stage`).
    pub stage: Option<usize>,
}

/// The fitted model's response to one segment.
#[derive(Clone, Debug, PartialEq)]
pub struct SegmentPrediction {
    pub t0_ns: i64,
    pub rate_hz: f64,
    /// The segment's fitted channels, in its order.
    pub channels: Vec<PredictedChannel>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct PredictedChannel {
    pub quantity: String,
    pub harvester: usize,
    pub values: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Identification {
    /// In fit order; keys named by `display_name`.
    #[serde(serialize_with = "ordered_map")]
    pub parameters: Vec<(String, ParameterEstimate)>,
    pub fit: FitSummary,
    pub modal: ModalSummary,
    /// Correlations of the log-parameters, in `parameters` order.
    pub correlation: Vec<Vec<f64>>,
    pub warnings: Vec<String>,
    #[serde(skip)]
    pub warm: WarmStart,
}

impl Identification {
    /// A parameter by its result name (`bl_tm`, `model.m1_kg`).
    pub fn parameter(&self, name: &str) -> Option<&ParameterEstimate> {
        self.parameters
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, p)| p)
    }

    /// The fitted values as `--set`-style overrides (dotted key, value),
    /// for `--write-rig`.
    pub fn overrides(&self) -> Vec<(String, f64)> {
        self.warm
            .keys
            .iter()
            .cloned()
            .zip(self.warm.values.iter().copied())
            .collect()
    }
}

pub(crate) fn ordered_map<S: Serializer>(
    v: &[(String, ParameterEstimate)],
    s: S,
) -> Result<S::Ok, S::Error> {
    let mut map = s.serialize_map(Some(v.len()))?;
    for (k, p) in v {
        map.serialize_entry(k, p)?;
    }
    map.end()
}
