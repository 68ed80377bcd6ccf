//! The live view as the pipeline sees it: a small trait the overlay and
//! the live fit draw into, so `pipeline/` does not depend on the concrete
//! viewer (the viewer implements [`Canvas`] for its handle, as it
//! implements the pipeline's `Sink`). It owns the interface only; it must
//! not draw, decimate or talk to rerun.

use std::sync::Arc;

/// One FRF estimate, from the base input to a channel.
pub struct FrfView<'a> {
    pub freqs_hz: &'a [f64],
    /// |H1| and its phase, degrees.
    pub magnitude: &'a [f64],
    pub phase_deg: &'a [f64],
    /// The model's at the same frequencies.
    pub model_magnitude: &'a [f64],
    pub model_phase_deg: &'a [f64],
    pub coherence: &'a [f64],
    /// The input's auto power per bin (any scale).
    pub input_power: &'a [f64],
}

/// One stepped-sine / sine-dwell step's FRF point of a channel, as the
/// report reduces it (`analysis::stepped`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepPoint {
    /// The step's number, from 1.
    pub step: usize,
    pub freq_hz: f64,
    /// |Y / X_base| in the channel's unit per metre, with its one-sigma
    /// uncertainty.
    pub magnitude: f64,
    pub magnitude_std: f64,
    /// Phase relative to the base displacement, degrees, and its std.
    pub phase_deg: f64,
    pub phase_std_deg: f64,
}

/// One step's damper loop: the last whole cycle as the report draws it.
pub struct LoopView<'a> {
    /// The step's number, from 1.
    pub step: usize,
    pub freq_hz: f64,
    /// The base displacement amplitude, m.
    pub amplitude_m: f64,
    /// (relative displacement m, relative velocity m/s, force N).
    pub points: &'a [[f64; 3]],
    /// The recorded channels the loop is of: force, displacement, and
    /// velocity (or "d/dt <displacement>" when derived).
    pub channels: [&'a str; 3],
}

/// The view's own error, boxed so each view keeps its type.
pub type ViewError = Box<dyn std::error::Error + Send + Sync>;

/// What the overlay and the live fit draw.
pub trait Canvas: Send + Sync {
    /// A model's prediction of measured channel `channel` (its leaf name)
    /// beside the measurement.
    fn log_overlay(
        &self,
        channel: &str,
        t_ns: &[i64],
        model: &[f64],
        measured: &[f64],
    ) -> Result<(), ViewError>;
    /// An FRF estimate from the base input to `channel` at source time `t_ns`.
    fn log_frf(&self, channel: &str, t_ns: i64, estimate: &FrfView);
    /// A parameter estimate with its band at source time `t_ns`.
    fn log_parameter(&self, key: &str, t_ns: i64, value: f64, lo: f64, hi: f64);
    /// Where a parameter's fit started and, when known, its truth.
    fn log_parameter_marks(&self, key: &str, t_ns: i64, start: f64, truth: Option<f64>);
    /// Whether this view holds every sample (a saved view).
    fn is_lossless(&self) -> bool;
    /// A line in the events log (a warning when `warn`).
    fn log_note(&self, t_ns: i64, warn: bool, text: String);

    // The live road panel (issue 15, `pipeline::road`): speed, road class
    // and power per corner. A view without a Road tab draws none of it.
    /// The vehicle speed, km/h, at source time `t_ns`.
    fn log_road_speed(&self, _t_ns: i64, _speed_kmh: f64) {}
    /// Corner `corner`'s ISO 8608 class over a segment from `t_from_ns`
    /// to `t_to_ns`, as its index (A = 1 .. H = 8).
    fn log_road_class(&self, _corner: &str, _t_from_ns: i64, _t_to_ns: i64, _class_index: f64) {}
    /// Corner `corner`'s mean electrical power over the last second, W
    /// (`car`: the corners' sum).
    fn log_road_power(&self, _corner: &str, _t_ns: i64, _power_w: f64) {}
    /// A line of the road panel's segment log.
    fn log_road_note(&self, _t_ns: i64, _text: String) {}

    // Stepped-sine steps and damper loops (`pipeline::dwells`). A view
    // without FRF or loop panels has nothing to draw them in.
    /// A step's measured FRF point of `channel` at source time `t_ns`,
    /// over the channel's FRF panel.
    fn log_frf_step(&self, _channel: &str, _t_ns: i64, _point: &StepPoint) {}
    /// A step's force-displacement and force-velocity loops at `t_ns`.
    fn log_loop(&self, _t_ns: i64, _step: &LoopView) {}
}

/// A shared live view.
pub type SharedCanvas = Arc<dyn Canvas>;
