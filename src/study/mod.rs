//! Design studies of a rig (thesis sections 3.8, 4.2.6, 4.3.5, 5.3, 5.4):
//! sweeps of one or two parameters, constrained optimisation, Monte Carlo
//! sensitivity and Taguchi arrays, all built on the frequency response of
//! `model`; and drives over ISO 8608 roads (`road`, simulated block by
//! block, comfort weighted by ISO 2631-1 in `comfort`).
//!
//! This module owns the studies: which rig each point is (`params`), the
//! metrics of one rig (`metrics`), and the studies over many rigs
//! (`sweep`, `optimize`, `montecarlo`, `taguchi`), plus their SVG figures (`plot`,
//! drawn into a string). It is pure: rigs and numbers in, numbers and text
//! out. It must not read or write files, start threads or read clocks:
//! the many evaluations of a study go through a [`Runner`] that the edge
//! supplies (the command line's runs on every core), and every result is
//! the same whichever runner computes it.

pub mod comfort;
pub mod drift;
pub mod metrics;
pub mod montecarlo;
pub mod optimize;
pub mod params;
pub mod plot;
pub mod road;
pub mod sweep;
pub mod taguchi;

pub use metrics::{At, Band, Metrics, PowerOf};
pub use params::{Param, Point};

/// Why a study could not run.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A parameter key that is neither a numeric key of the rig nor a
    /// derived parameter.
    #[error(
        "unknown study parameter {key}: use a numeric rig key ({known}) or a derived one (windings, field_t, coil_length_m)"
    )]
    UnknownParam { key: String, known: String },
    /// A derived parameter that needs a fact the rig file does not hold.
    #[error("{param} needs {needs}")]
    MissingFact {
        param: &'static str,
        needs: &'static str,
    },
    /// A rig point that does not parse (a value out of range, say).
    #[error("the rig with {point}")]
    Rig {
        point: String,
        #[source]
        source: Box<crate::rig::RigError>,
    },
    #[error("the rig with {point} has no model")]
    Model {
        point: String,
        #[source]
        source: crate::model::ModelError,
    },
    /// A metric that came out NaN or infinite.
    #[error(
        "{metric} is not finite ({value}) for the rig with {point}: the response is singular or the band holds no peak"
    )]
    NotFinite {
        metric: &'static str,
        value: f64,
        point: String,
    },
    /// A bad study setting: a band, a range, a distribution.
    #[error("{0}")]
    Setting(String),
    /// No point of an optimisation met its constraints.
    #[error("no point within the bounds meets the constraints ({constraints})")]
    Infeasible { constraints: String },
}

/// Runs `n` independent evaluations, `f(0) .. f(n - 1)`, and returns them
/// in index order. The edge implements it over threads; [`Serial`] is the
/// in-process one tests use. A runner may report progress; it must not
/// change the results.
pub trait Runner {
    fn run<T, F>(&self, n: usize, f: F) -> Vec<T>
    where
        T: Send,
        F: Fn(usize) -> T + Sync;
}

/// One evaluation after another, on the calling thread.
#[derive(Clone, Copy, Debug, Default)]
pub struct Serial;

impl Runner for Serial {
    fn run<T, F>(&self, n: usize, f: F) -> Vec<T>
    where
        T: Send,
        F: Fn(usize) -> T + Sync,
    {
        (0..n).map(f).collect()
    }
}
