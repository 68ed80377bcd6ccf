//! Stepped-sine and sine-dwell reduction: per step, the harmonic fit of
//! the base and of every channel at the drive frequency over whole cycles
//! after the transient, and from them the measured FRF point of each
//! channel over the base displacement with its uncertainty. Owns the
//! reduction of one step; finding the steps is `segments`' job.

use super::harmonic::{Harmonic, dominant_frequency, fit_harmonic};
use super::{AnalysisError, check_same_len};
use crate::identify::BaseInput;
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// Harmonics fitted per channel (the fundamental and 2..=5 for THD).
pub const HARMONICS: usize = 5;

/// One channel's response at the drive frequency.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct FrfPoint {
    /// |Y / X_base|, in the channel's unit per metre of base displacement.
    pub magnitude: f64,
    /// Phase of the channel relative to the base displacement, degrees.
    pub phase_deg: f64,
    /// One-sigma uncertainty of the magnitude (first-order propagation of
    /// both fits' residuals).
    pub std: f64,
    pub phase_std_deg: f64,
    /// The channel's fundamental amplitude, in its unit.
    pub amplitude: f64,
    pub thd: f64,
}

/// A reduced step.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct StepReduction {
    pub freq_hz: f64,
    /// Base displacement amplitude, m.
    pub amplitude_m: f64,
    pub base_thd: f64,
    /// Whole cycles used.
    pub cycles: usize,
    pub frf: BTreeMap<String, FrfPoint>,
}

/// Samples of `cycles` whole periods of `freq_hz` that fit in `n` samples.
pub fn whole_cycles(n: usize, rate_hz: f64, freq_hz: f64) -> (usize, usize) {
    let cycles = (n as f64 * freq_hz / rate_hz).floor() as usize;
    let samples = ((cycles as f64 * rate_hz / freq_hz).round() as usize).min(n);
    (cycles, samples)
}

/// Reduce one step. `base` is the base signal (`kind` says displacement
/// or acceleration), `channels` the outputs by name, all sampled together
/// at `rate_hz` over the steady part of the step. The drive frequency is
/// `freq_hz`, or found from the base when None.
pub fn reduce_step(
    base: &[f64],
    kind: BaseInput,
    channels: &[(String, &[f64])],
    rate_hz: f64,
    freq_hz: Option<f64>,
) -> Result<StepReduction, AnalysisError> {
    let freq_hz = match freq_hz {
        Some(f) => f,
        None => dominant_frequency(base, rate_hz)?,
    };
    let (cycles, n) = whole_cycles(base.len(), rate_hz, freq_hz);
    if cycles < 2 {
        return Err(AnalysisError::TooShort {
            what: format!("step at {freq_hz:.3} Hz (whole cycles)"),
            got: cycles,
            needed: 2,
        });
    }
    let base_fit = base_displacement(fit_harmonic(&base[..n], rate_hz, freq_hz, HARMONICS)?, kind);
    if base_fit.amplitude <= 0.0 {
        return Err(AnalysisError::Degenerate {
            what: format!("step at {freq_hz:.3} Hz"),
            why: "the base does not move".into(),
        });
    }
    let mut frf = BTreeMap::new();
    for (name, values) in channels {
        check_same_len(&format!("channel {name} against the base"), base, values)?;
        let y = fit_harmonic(&values[..n], rate_hz, freq_hz, HARMONICS)?;
        frf.insert(name.clone(), point(&y, &base_fit));
    }
    Ok(StepReduction {
        freq_hz,
        amplitude_m: base_fit.amplitude,
        base_thd: base_fit.thd,
        cycles,
        frf,
    })
}

/// A base acceleration fit turned into the displacement's:
/// `X = -A / w^2` (amplitude / w^2, phase + 180 degrees).
fn base_displacement(mut fit: Harmonic, kind: BaseInput) -> Harmonic {
    if kind == BaseInput::Acceleration {
        let w2 = (2.0 * PI * fit.freq_hz).powi(2);
        fit.amplitude /= w2;
        fit.amplitude_std /= w2;
        fit.phase_rad += PI;
    }
    fit
}

fn point(y: &Harmonic, x: &Harmonic) -> FrfPoint {
    let magnitude = y.amplitude / x.amplitude;
    let rel_y = y.amplitude_std / y.amplitude.max(f64::MIN_POSITIVE);
    let rel_x = x.amplitude_std / x.amplitude;
    let phase = (y.phase_rad - x.phase_rad + PI).rem_euclid(2.0 * PI) - PI;
    FrfPoint {
        magnitude,
        phase_deg: phase.to_degrees(),
        std: magnitude * rel_y.hypot(rel_x),
        phase_std_deg: y.phase_std_rad.hypot(x.phase_std_rad).to_degrees(),
        amplitude: y.amplitude,
        thd: y.thd,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::testdata::{halbach, sine_response};
    use crate::model::{InputPattern, Model, frf};

    /// Thesis rig, 2 mm dwells across both resonances, 1 % sensor noise on
    /// every channel: each FRF point within 1 % of the analytic FRF.
    #[test]
    fn stepped_sine_points_match_the_analytic_frf_at_one_percent_noise() {
        let rig = halbach(&[]);
        let ss = Model::from_rig(&rig).unwrap().ss;
        let names = ["top_acceleration", "relative_displacement", "voltage"];
        for (i, f) in [4.0, 6.5, 9.0, 12.0, 18.0].into_iter().enumerate() {
            let run = sine_response(&rig, f, 0.002, 2000.0, 8.0, 4.0, 0.01, 11 + i as u64);
            let chans: Vec<(String, &[f64])> = names
                .iter()
                .map(|q| (q.to_string(), run.channel(q)))
                .collect();
            let step = reduce_step(
                run.channel("base_displacement"),
                BaseInput::Displacement,
                &chans,
                2000.0,
                None,
            )
            .unwrap();
            assert!((step.freq_hz - f).abs() < 1e-3 * f, "{f}: {}", step.freq_hz);
            assert!(
                (step.amplitude_m - 0.002).abs() < 2e-5,
                "{}",
                step.amplitude_m
            );
            let h = frf::response(&ss, &InputPattern::Single(0), f);
            for q in names {
                let o = ss.outputs.iter().position(|o| o.quantity == q).unwrap();
                let p = &step.frf[q];
                let truth = h[o].norm();
                let err = (p.magnitude - truth).abs() / truth;
                assert!(
                    err < 0.01,
                    "{q} at {f} Hz: {} vs {truth} ({err})",
                    p.magnitude
                );
                let dphi =
                    (p.phase_deg - h[o].arg().to_degrees() + 540.0).rem_euclid(360.0) - 180.0;
                assert!(dphi.abs() < 1.0, "{q} at {f} Hz: phase off by {dphi} deg");
                assert!(p.std > 0.0 && p.std < 0.01 * truth, "{q}: std {}", p.std);
            }
        }
    }

    #[test]
    fn an_acceleration_base_gives_the_same_points() {
        let rig = halbach(&[]);
        let run = sine_response(&rig, 9.0, 0.002, 2000.0, 8.0, 3.0, 0.0, 1);
        let chans = vec![("voltage".to_string(), run.channel("voltage"))];
        let d = reduce_step(
            run.channel("base_displacement"),
            BaseInput::Displacement,
            &chans,
            2000.0,
            Some(9.0),
        )
        .unwrap();
        let a = reduce_step(
            run.channel("base_acceleration"),
            BaseInput::Acceleration,
            &chans,
            2000.0,
            Some(9.0),
        )
        .unwrap();
        let (pd, pa) = (&d.frf["voltage"], &a.frf["voltage"]);
        assert!(
            (pd.magnitude - pa.magnitude).abs() < 2e-3 * pd.magnitude,
            "{pd:?} {pa:?}"
        );
        assert!((pd.phase_deg - pa.phase_deg).abs() < 0.5, "{pd:?} {pa:?}");
    }

    #[test]
    fn a_step_shorter_than_two_cycles_is_refused() {
        let x: Vec<f64> = (0..150)
            .map(|i| (2.0 * PI * 10.0 * i as f64 / 1000.0).sin())
            .collect();
        let e = reduce_step(&x, BaseInput::Displacement, &[], 1000.0, Some(10.0)).unwrap_err();
        assert!(matches!(e, AnalysisError::TooShort { got: 1, .. }), "{e}");
    }
}
