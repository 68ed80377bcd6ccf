//! Which live fits are shown as estimates. The optimiser always answers,
//! but a window the sweep has not yet carried near the rig's modes, or
//! one that leaves a parameter free, gives a value that is no estimate:
//! drawn as one, an early wild `bl_tm` set the panel's scale and read as
//! the truth. [`PublishLimits::judge`] holds such a fit back and says why,
//! in words for the events log ("bl_tm std 85 % of value (limit 20 %)").
//!
//! Three checks, each for its own failure:
//! - excitation: the share of the base input's power (as displacement)
//!   within [lowest mode / 1.5, highest mode x 1.5] of the model, out of
//!   all of it above a tenth of that band's lower edge. A slow sine below
//!   the first mode fits with narrow intervals, converges, and is wrong.
//! - uncertainty: each parameter's standard deviation over its value (a
//!   parameter the window cannot identify has none).
//! - fit: each channel's NRMSE.
//!
//! Pure: an identification and its window in, a verdict out; the live
//! fitter (`live`) applies it, the threads (`pipeline::live_fit`) report it.

use super::{BaseInput, Dataset, Identification};
use realfft::RealFftPlanner;
use std::f64::consts::PI;
use std::fmt;

/// What a live fit must meet to be shown as an estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct PublishLimits {
    /// Least share of the base input's power near the modes (0..1).
    pub min_band_share: f64,
    /// The same for a road test's suspension-stage fit, driven by the
    /// wheel's broadband motion (`pipeline::live_fit::STAGE_MIN_BAND_SHARE`
    /// says why it is lower).
    pub stage_min_band_share: f64,
    /// Largest standard deviation of a parameter over its value.
    pub max_relative_std: f64,
    /// Largest NRMSE of any fitted channel (0 perfect, 1 no better than
    /// predicting zero).
    pub max_nrmse: f64,
}

impl Default for PublishLimits {
    /// Measured on the demo (30 s sweep 1-30 Hz from deliberately wrong
    /// values) and a replay of the shaker recording (broadband 1-40 Hz,
    /// from the same wrong values): the fits that land on the truth have
    /// relative std under 0.06 %, NRMSE under 0.02 and 41 % or more of the
    /// input near the modes; the sweep's first two windows (0-2 and 0-4 s)
    /// had 3.4 % and 86 % near the modes, left four parameters
    /// unidentifiable and NRMSE 0.89 and 1.00. The limits sit well between
    /// (README, "Live").
    fn default() -> PublishLimits {
        PublishLimits {
            min_band_share: 0.10,
            stage_min_band_share: crate::pipeline::live_fit::STAGE_MIN_BAND_SHARE,
            max_relative_std: 0.2,
            max_nrmse: 0.5,
        }
    }
}

/// One reason a fit is held back.
#[derive(Clone, Debug, PartialEq)]
pub enum HoldBack {
    /// Too little of the input near the modes.
    Unexcited {
        share: f64,
        limit: f64,
        band_hz: (f64, f64),
    },
    /// Parameters the window does not identify.
    Unidentifiable { parameters: Vec<String> },
    /// A parameter whose standard deviation is too large a part of it.
    Uncertain {
        parameter: String,
        relative_std: f64,
        limit: f64,
    },
    /// A channel the fit explains too little of.
    PoorFit {
        channel: String,
        nrmse: f64,
        limit: f64,
    },
}

impl fmt::Display for HoldBack {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            HoldBack::Unexcited {
                share,
                limit,
                band_hz,
            } => write!(
                f,
                "input excitation {:.1} % of the base motion's power within {:.1}-{:.1} Hz, around the modes (limit {:.0} %)",
                share * 100.0,
                band_hz.0,
                band_hz.1,
                limit * 100.0
            ),
            HoldBack::Unidentifiable { parameters } => {
                write!(
                    f,
                    "{} not identifiable from this window",
                    parameters.join(", ")
                )
            }
            HoldBack::Uncertain {
                parameter,
                relative_std,
                limit,
            } => write!(
                f,
                "{parameter} std {:.0} % of value (limit {:.0} %)",
                relative_std * 100.0,
                limit * 100.0
            ),
            HoldBack::PoorFit {
                channel,
                nrmse,
                limit,
            } => write!(f, "{channel} NRMSE {nrmse:.2} (limit {limit})"),
        }
    }
}

/// Why a fit is not shown: every reason that applies.
#[derive(Clone, Debug, PartialEq)]
pub struct HeldBack {
    pub reasons: Vec<HoldBack>,
}

impl fmt::Display for HeldBack {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let parts: Vec<String> = self.reasons.iter().map(|r| r.to_string()).collect();
        f.write_str(&parts.join("; "))
    }
}

impl PublishLimits {
    /// Whether `r`, fitted on `segments`, may be shown; `modes_hz` are
    /// the natural frequencies the input should reach (the last shown
    /// estimate's, or the start rig's), none to skip that check.
    pub fn judge(
        &self,
        r: &Identification,
        segments: &[Dataset],
        modes_hz: &[f64],
    ) -> Option<HeldBack> {
        let mut reasons = Vec::new();
        if let Some(band_hz) = mode_band(modes_hz) {
            let share = band_share(segments, band_hz);
            if share.is_nan() || share < self.min_band_share {
                reasons.push(HoldBack::Unexcited {
                    share,
                    limit: self.min_band_share,
                    band_hz,
                });
            }
        }
        let free: Vec<String> = r
            .parameters
            .iter()
            .filter(|(_, p)| !p.identifiable || !p.std.is_finite())
            .map(|(k, _)| k.clone())
            .collect();
        // The worst identified parameter, when it is too loose.
        let worst = r
            .parameters
            .iter()
            .filter(|(_, p)| p.identifiable && p.std.is_finite())
            .map(|(k, p)| (k, (p.std / p.value).abs()))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if !free.is_empty() {
            reasons.push(HoldBack::Unidentifiable { parameters: free });
        }
        if let Some((k, rsd)) = worst.filter(|w| w.1.is_nan() || w.1 > self.max_relative_std) {
            reasons.push(HoldBack::Uncertain {
                parameter: k.clone(),
                relative_std: rsd,
                limit: self.max_relative_std,
            });
        }
        let poor = r
            .fit
            .nrmse
            .iter()
            .filter(|(_, e)| e.is_nan() || **e > self.max_nrmse)
            .max_by(|a, b| a.1.total_cmp(b.1));
        if let Some((channel, e)) = poor {
            reasons.push(HoldBack::PoorFit {
                channel: channel.clone(),
                nrmse: *e,
                limit: self.max_nrmse,
            });
        }
        (!reasons.is_empty()).then_some(HeldBack { reasons })
    }
}

/// The band the input should reach: the lowest mode / 1.5 to the highest
/// x 1.5 (none without oscillatory modes).
pub fn mode_band(modes_hz: &[f64]) -> Option<(f64, f64)> {
    let finite = modes_hz
        .iter()
        .copied()
        .filter(|f| f.is_finite() && *f > 0.0);
    let lo = finite.clone().fold(f64::INFINITY, f64::min);
    let hi = finite.fold(0.0, f64::max);
    (lo.is_finite() && hi > 0.0).then_some((lo / 1.5, hi * 1.5))
}

/// The share of the base input's power, as displacement (an acceleration
/// input weighted by 1/w^4), that lies within `band_hz`, out of all of it
/// above a tenth of the band's lower edge (drift and offset below that do
/// not count either way). Each segment's mean is removed and it is Hann
/// windowed; segments add their powers. 0 when there is no power at all.
pub fn band_share(segments: &[Dataset], band_hz: (f64, f64)) -> f64 {
    let floor_hz = band_hz.0 / 10.0;
    let (mut inside, mut total) = (0.0, 0.0);
    let mut planner = RealFftPlanner::<f64>::new();
    for d in segments.iter().filter(|d| d.input.len() >= 2) {
        let n = d.input.len();
        let fft = planner.plan_fft_forward(n);
        let mean = d.input.iter().sum::<f64>() / n as f64;
        let mut buf: Vec<f64> = d
            .input
            .iter()
            .zip(super::nonparam::hann(n))
            .map(|(x, w)| (x - mean) * w)
            .collect();
        let mut spectrum = fft.make_output_vec();
        if fft.process(&mut buf, &mut spectrum).is_err() {
            continue;
        }
        for (k, x) in spectrum.iter().enumerate() {
            let f = k as f64 * d.rate_hz / n as f64;
            if f < floor_hz {
                continue;
            }
            let p = match d.input_kind {
                BaseInput::Displacement => x.norm_sqr(),
                BaseInput::Acceleration => x.norm_sqr() / (2.0 * PI * f).powi(4),
            };
            total += p;
            if (band_hz.0..=band_hz.1).contains(&f) {
                inside += p;
            }
        }
    }
    if total > 0.0 { inside / total } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine(freq_hz: f64, kind: BaseInput) -> Dataset {
        let rate_hz = 1000.0;
        let w = 2.0 * PI * freq_hz;
        let input = (0..10_000)
            .map(|k| {
                let t = k as f64 / rate_hz;
                match kind {
                    BaseInput::Displacement => 0.002 * (w * t).sin(),
                    BaseInput::Acceleration => -0.002 * w * w * (w * t).sin(),
                }
            })
            .collect();
        Dataset {
            rate_hz,
            t0_ns: 0,
            input,
            input_kind: kind,
            outputs: Vec::new(),
        }
    }

    #[test]
    fn a_sine_below_the_modes_has_no_power_near_them_and_one_at_a_mode_has_all() {
        let band = mode_band(&[6.2, 14.2]).expect("band");
        assert!((band.0 - 6.2 / 1.5).abs() < 1e-12 && (band.1 - 21.3).abs() < 1e-9);
        for kind in [BaseInput::Displacement, BaseInput::Acceleration] {
            let below = band_share(&[sine(1.0, kind)], band);
            let at = band_share(&[sine(6.2, kind)], band);
            assert!(below < 1e-4, "{kind:?}: {below}");
            assert!(at > 0.999, "{kind:?}: {at}");
        }
        // A zero input has no power anywhere, so none near the modes.
        let mut flat = sine(1.0, BaseInput::Displacement);
        flat.input.iter_mut().for_each(|x| *x = 0.0);
        assert_eq!(band_share(&[flat], band), 0.0);
        assert_eq!(mode_band(&[]), None);
    }
}
