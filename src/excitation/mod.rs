//! Base excitations: the `SPEC` strings users type (`sine:freq_hz=9.65,...`)
//! and the road or shaker displacement they stand for.
//!
//! This module owns SPEC parsing and signal synthesis (sine, swept sine,
//! step, band-limited random, ISO 8608 roads of thesis Table 2.6 and the
//! shaping filter of eq 5.11-5.12). It is pure: values in, values out; it
//! must not know about rigs, models or files.
//!
//! CONTRACT STUB: implemented by the excitation work.

use std::str::FromStr;

/// A parsed excitation SPEC.
#[derive(Clone, Debug, PartialEq)]
pub enum ExcitationSpec {
    /// `sine:freq_hz=F,amplitude_m=A`: `A sin(2 pi F t)`.
    Sine { freq_hz: f64, amplitude_m: f64 },
    /// `chirp:from_hz=F0,to_hz=F1,amplitude_m=A[,sweep_s=T]`: linear sweep
    /// of constant displacement amplitude over `sweep_s` (default: the whole
    /// simulated duration).
    Chirp {
        from_hz: f64,
        to_hz: f64,
        amplitude_m: f64,
        sweep_s: Option<f64>,
    },
    /// `step:height_m=H[,at_s=T]`: 0 before T (default 0), H after.
    Step { height_m: f64, at_s: f64 },
    /// `random:from_hz=F0,to_hz=F1,rms_m=R,seed=S`: flat displacement PSD
    /// between F0 and F1, RMS R.
    Random {
        from_hz: f64,
        to_hz: f64,
        rms_m: f64,
        seed: u64,
    },
    /// `road:class=C,speed_kmh=V,seed=S[,model=iso8608|shaping]`.
    Road {
        class: RoadClass,
        speed_kmh: f64,
        seed: u64,
        model: RoadModel,
    },
}

/// ISO 8608 road classes A to H (thesis Table 2.6).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RoadClass {
    A,
    B,
    C,
    D,
    E,
    F,
    G,
    H,
}

/// How a road profile is synthesised.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RoadModel {
    /// The PSD of eq 2.3 with the class's geometric-mean G_d(n0).
    Iso8608,
    /// The first-order shaping filter of eq 5.11-5.12 (Table 5.8).
    Shaping,
}

/// A SPEC that does not parse; the message lists what is accepted.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct SpecError(pub String);

impl FromStr for ExcitationSpec {
    type Err = SpecError;
    fn from_str(_s: &str) -> Result<Self, SpecError> {
        Err(SpecError("excitation parsing not written yet".into()))
    }
}

/// Base motion sampled on a uniform grid: `displacement_m[k]` and
/// `velocity_m_per_s[k]` at `t = start_s + k / rate_hz`.
#[derive(Clone, Debug, PartialEq)]
pub struct SampledMotion {
    pub start_s: f64,
    pub rate_hz: f64,
    pub displacement_m: Vec<f64>,
    pub velocity_m_per_s: Vec<f64>,
}

impl ExcitationSpec {
    /// Sample the excitation at `rate_hz` from `start_s` (may be negative,
    /// for the delayed rear wheels of a vehicle) for `count` samples.
    /// `duration_s` is the length of the run the excitation belongs to
    /// (the sweep length of a chirp; the period of random signals is at
    /// least `duration_s - start_s`).
    pub fn sample(
        &self,
        _start_s: f64,
        rate_hz: f64,
        count: usize,
        _duration_s: f64,
    ) -> SampledMotion {
        SampledMotion {
            start_s: 0.0,
            rate_hz,
            displacement_m: vec![0.0; count],
            velocity_m_per_s: vec![0.0; count],
        }
    }
}
