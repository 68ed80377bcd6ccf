//! Test analyses a lab hands on, computed from sampled values: test
//! detection (`segments`), stepped-sine / sine-dwell reduction by harmonic
//! least squares (`harmonic`, `stepped`), damper loops and equivalent
//! damping (`loops`), harvested power, load curves and efficiency
//! (`harvest`), fit diagnostics on top of `identify` (`diagnostics`) and
//! data quality per channel (`quality`), H1 with coherence of the
//! broadband segments (`broadband`, on `identify`'s Welch estimator) and
//! the fitted model's FRF with its 95 % band (`band`), and impact
//! (hammer) tests as report segments (`impact`, on `identify::modal`).
//!
//! `report` assembles them into the numbers of a test report and `html`
//! lays that out as one self-contained page (a string).
//!
//! Pure: slices and rates in, numbers (or the page) out. This module must
//! not read files, open sockets, spawn threads or read clocks; the
//! `report` command does that. Every function refuses a non-finite input
//! or result with an error naming its cause.

pub mod band;
pub mod broadband;
pub mod diagnostics;
pub mod dwell_stream;
pub mod harmonic;
pub mod harvest;
pub mod html;
pub mod impact;
pub mod loops;
pub mod quality;
pub mod report;
pub mod road;
pub mod segments;
pub mod stepped;

#[cfg(test)]
mod testdata;

pub use diagnostics::{ChannelDiagnostics, Correlogram, ljung_box, nrmse};
pub use harmonic::{Harmonic, fit_harmonic, refine_frequency};
pub use harvest::{LoadCurve, LoadPoint, PowerLaw, StepPower};
pub use loops::{DamperLoop, damper_loop};
pub use quality::{ChannelQuality, channel_quality};
pub use segments::{Segment, SegmentKind, detect};
pub use stepped::{FrfPoint, StepReduction, reduce_step};

/// Why an analysis could not give a number.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum AnalysisError {
    #[error("{what}: {got} samples, at least {needed} needed")]
    TooShort {
        what: String,
        got: usize,
        needed: usize,
    },
    #[error("{what}: lengths differ ({a} and {b} samples)")]
    LengthMismatch { what: String, a: usize, b: usize },
    #[error("{what}: sample {index} is {value} (not finite)")]
    NonFinite {
        what: String,
        index: usize,
        value: f64,
    },
    #[error("{what}: {why}")]
    Degenerate { what: String, why: String },
    #[error("the rate {rate_hz} Hz is not a positive finite number")]
    BadRate { rate_hz: f64 },
}

/// Refuse a slice with a NaN or infinite sample, naming it.
pub(crate) fn check_finite(what: &str, x: &[f64]) -> Result<(), AnalysisError> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(AnalysisError::NonFinite {
            what: what.to_string(),
            index,
            value: x[index],
        }),
        None => Ok(()),
    }
}

pub(crate) fn check_rate(rate_hz: f64) -> Result<(), AnalysisError> {
    if rate_hz.is_finite() && rate_hz > 0.0 {
        Ok(())
    } else {
        Err(AnalysisError::BadRate { rate_hz })
    }
}

pub(crate) fn check_same_len(what: &str, a: &[f64], b: &[f64]) -> Result<(), AnalysisError> {
    if a.len() == b.len() {
        Ok(())
    } else {
        Err(AnalysisError::LengthMismatch {
            what: what.to_string(),
            a: a.len(),
            b: b.len(),
        })
    }
}

/// A result that must be finite, or an error naming what it is.
pub(crate) fn finite(what: &str, value: f64) -> Result<f64, AnalysisError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(AnalysisError::Degenerate {
            what: what.to_string(),
            why: format!("the result is {value}"),
        })
    }
}

pub(crate) fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len().max(1) as f64
}
