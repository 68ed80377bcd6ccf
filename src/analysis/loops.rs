//! Damper loops (ISO 4968 / SAE J1023 practice): over whole cycles of one
//! step, the work of the force on the displacement, the equivalent
//! viscous damping `c_eq = W_cycle / (pi * omega * X^2)`, peak force
//! against peak velocity and the rebound/jounce asymmetry. Force and
//! displacement are given (measured, or derived by the caller); the
//! velocity is given or differentiated here. Owns the loop numbers; it
//! must not plot them.

use super::harmonic::fit_harmonic;
use super::stepped::whole_cycles;
use super::{AnalysisError, check_finite, check_same_len, finite};
use std::f64::consts::PI;

#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct DamperLoop {
    pub cycles: usize,
    /// Work of the force over one cycle, `W = (1/cycles) * oint F dx`, J.
    pub work_per_cycle_j: f64,
    /// Fundamental displacement amplitude X, m.
    pub displacement_amplitude_m: f64,
    pub c_eq_ns_per_m: f64,
    pub peak_force_n: f64,
    pub peak_velocity_m_per_s: f64,
    /// Largest force while extending (velocity > 0), N.
    pub rebound_peak_n: f64,
    /// Largest force magnitude while compressing (velocity < 0), N.
    pub jounce_peak_n: f64,
    /// (rebound - jounce) / (rebound + jounce): 0 for a symmetric damper.
    pub asymmetry: f64,
}

/// The loop of `force` (N) on `displacement` (m) at `freq_hz`; `velocity`
/// (m/s) when measured, else the central difference of the displacement.
/// The force is taken as the damper's resisting force, positive when it
/// opposes extension, so W and c_eq are positive for a dissipating damper.
pub fn damper_loop(
    force: &[f64],
    displacement: &[f64],
    velocity: Option<&[f64]>,
    rate_hz: f64,
    freq_hz: f64,
) -> Result<DamperLoop, AnalysisError> {
    check_same_len("damper loop force and displacement", force, displacement)?;
    check_finite("damper loop force", force)?;
    let (cycles, n) = whole_cycles(force.len(), rate_hz, freq_hz);
    if cycles < 1 {
        return Err(AnalysisError::TooShort {
            what: format!("damper loop at {freq_hz:.3} Hz (whole cycles)"),
            got: cycles,
            needed: 1,
        });
    }
    let (f, x) = (&force[..n], &displacement[..n]);
    let derived;
    let v = match velocity {
        Some(v) => {
            check_same_len("damper loop velocity and displacement", v, displacement)?;
            &v[..n]
        }
        None => {
            derived = differentiate(x, rate_hz);
            &derived[..]
        }
    };
    check_finite("damper loop velocity", v)?;
    // oint F dx = int F v dt over whole cycles. A sum of F dx over the
    // samples (trapezoids) underestimates it by about (w T)^2 / 6 (3 % at
    // 14 samples a cycle), so: the plain sum of F v with a measured
    // velocity (exact for sampled sinusoids over whole periods), else the
    // fundamentals, W = pi F1 X sin(phi_F - phi_x).
    let x_fit = fit_harmonic(x, rate_hz, freq_hz, 1)?;
    let amplitude = x_fit.amplitude;
    let work = match velocity {
        Some(_) => f.iter().zip(v).map(|(f, v)| f * v).sum::<f64>() / rate_hz / cycles as f64,
        None => {
            let f_fit = fit_harmonic(f, rate_hz, freq_hz, 1)?;
            PI * f_fit.amplitude * amplitude * (f_fit.phase_rad - x_fit.phase_rad).sin()
        }
    };
    let omega = 2.0 * PI * freq_hz;
    let c_eq = finite("c_eq", work / (PI * omega * amplitude * amplitude))?;
    let rebound = f
        .iter()
        .zip(v)
        .filter(|(_, v)| **v > 0.0)
        .fold(0.0f64, |m, (f, _)| m.max(*f));
    let jounce = f
        .iter()
        .zip(v)
        .filter(|(_, v)| **v < 0.0)
        .fold(0.0f64, |m, (f, _)| m.max(-*f));
    let asymmetry = if rebound + jounce > 0.0 {
        (rebound - jounce) / (rebound + jounce)
    } else {
        0.0
    };
    Ok(DamperLoop {
        cycles,
        work_per_cycle_j: work,
        displacement_amplitude_m: amplitude,
        c_eq_ns_per_m: c_eq,
        peak_force_n: f.iter().fold(0.0f64, |m, v| m.max(v.abs())),
        peak_velocity_m_per_s: v.iter().fold(0.0f64, |m, v| m.max(v.abs())),
        rebound_peak_n: rebound,
        jounce_peak_n: jounce,
        asymmetry,
    })
}

/// Where a step's loop comes from among a record's outputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoopChannels {
    pub force: usize,
    pub displacement: usize,
    pub velocity: Option<usize>,
}

/// The outputs, given as (quantity, harvester), a loop takes: the force
/// and the relative displacement of harvester 0, and its relative
/// velocity when recorded; None without either of the first two.
pub fn loop_channels(outputs: &[(&str, usize)]) -> Option<LoopChannels> {
    let find = |q: &str| outputs.iter().position(|o| *o == (q, 0));
    Some(LoopChannels {
        force: find("force")?,
        displacement: find("relative_displacement")?,
        velocity: find("relative_velocity"),
    })
}

/// Points drawn per loop.
pub const LOOP_POINTS: usize = 200;

/// One step's loop as the report gives it: its numbers and the points of
/// its last whole cycle.
#[derive(Clone, Debug, PartialEq)]
pub struct StepLoop {
    pub numbers: DamperLoop,
    /// The last whole cycle, at most `LOOP_POINTS` points of (relative
    /// displacement m, relative velocity m/s, force N), closed.
    pub points: Vec<[f64; 3]>,
}

/// The loop of one step's steady part, as the report and the live view
/// both draw it: [`damper_loop`] and the last whole cycle of (x, v, F),
/// `v` measured or differentiated as `damper_loop` does.
pub fn step_loop(
    force: &[f64],
    displacement: &[f64],
    velocity: Option<&[f64]>,
    rate_hz: f64,
    freq_hz: f64,
) -> Result<StepLoop, AnalysisError> {
    let numbers = damper_loop(force, displacement, velocity, rate_hz, freq_hz)?;
    let v = velocity.map_or_else(|| differentiate(displacement, rate_hz), <[f64]>::to_vec);
    let points = last_cycle(displacement, &v, force, rate_hz, freq_hz);
    Ok(StepLoop { numbers, points })
}

/// The last whole cycle of (x, v, F), decimated to at most `LOOP_POINTS`
/// points and closed.
fn last_cycle(x: &[f64], v: &[f64], f: &[f64], rate_hz: f64, freq_hz: f64) -> Vec<[f64; 3]> {
    let n = ((rate_hz / freq_hz).round() as usize).min(x.len());
    let start = x.len() - n;
    let step = n.div_ceil(LOOP_POINTS).max(1);
    let mut out: Vec<[f64; 3]> = (start..x.len())
        .step_by(step)
        .map(|i| [x[i], v[i], f[i]])
        .collect();
    if let Some(first) = out.first().copied() {
        out.push(first);
    }
    out
}

/// Central differences inside, one-sided at the ends.
pub fn differentiate(x: &[f64], rate_hz: f64) -> Vec<f64> {
    let n = x.len();
    (0..n)
        .map(|i| match i {
            _ if n < 2 => 0.0,
            0 => (x[1] - x[0]) * rate_hz,
            _ if i == n - 1 => (x[n - 1] - x[n - 2]) * rate_hz,
            _ => 0.5 * (x[i + 1] - x[i - 1]) * rate_hz,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn viscous(c_ext: f64, c_comp: f64, f_hz: f64, x_m: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let rate = 2000.0;
        let w = 2.0 * PI * f_hz;
        let n = (3.0 * rate) as usize;
        let x: Vec<f64> = (0..n).map(|i| x_m * (w * i as f64 / rate).sin()).collect();
        let v: Vec<f64> = (0..n)
            .map(|i| x_m * w * (w * i as f64 / rate).cos())
            .collect();
        let f = v
            .iter()
            .map(|v| if *v > 0.0 { c_ext * v } else { c_comp * v })
            .collect();
        (f, x, v)
    }

    #[test]
    fn c_eq_of_a_pure_viscous_damper_is_c() {
        for (c, f_hz, x_m) in [(50.0, 7.0, 0.002), (1200.0, 1.5, 0.03), (8.0, 23.0, 0.0005)] {
            let (f, x, v) = viscous(c, c, f_hz, x_m);
            for given in [Some(&v[..]), None] {
                let l = damper_loop(&f, &x, given, 2000.0, f_hz).unwrap();
                let err = (l.c_eq_ns_per_m - c).abs() / c;
                assert!(
                    err < 0.01,
                    "c={c} f={f_hz}: c_eq {} ({err})",
                    l.c_eq_ns_per_m
                );
                assert!((l.peak_force_n - c * x_m * 2.0 * PI * f_hz).abs() < 0.01 * l.peak_force_n);
                assert!(l.asymmetry.abs() < 0.01, "{l:?}");
            }
        }
    }

    #[test]
    fn a_stiffer_rebound_shows_as_asymmetry_and_the_mean_damping() {
        let (f, x, v) = viscous(90.0, 30.0, 5.0, 0.01);
        let l = damper_loop(&f, &x, Some(&v), 2000.0, 5.0).unwrap();
        assert!((l.asymmetry - 0.5).abs() < 0.01, "{l:?}");
        // Half a cycle at each coefficient dissipates the mean of the two.
        assert!((l.c_eq_ns_per_m - 60.0).abs() < 0.6, "{l:?}");
    }

    /// 250 Hz at 18 Hz is 14 samples a cycle: summing F dx over the
    /// samples gave c_eq 3 % low (0.379 for 0.392 on the example stepped
    /// sine); both ways of getting W are now within 0.5 %.
    #[test]
    fn c_eq_is_unbiased_at_few_samples_a_cycle() {
        let (rate, f_hz, c, x_m) = (250.0, 18.0, 0.392, 0.001);
        let w = 2.0 * PI * f_hz;
        let n = 1500;
        let x: Vec<f64> = (0..n)
            .map(|i| x_m * (w * i as f64 / rate + 0.3).sin())
            .collect();
        let v: Vec<f64> = (0..n)
            .map(|i| x_m * w * (w * i as f64 / rate + 0.3).cos())
            .collect();
        let f: Vec<f64> = v.iter().map(|v| c * v).collect();
        for given in [Some(&v[..]), None] {
            let l = damper_loop(&f, &x, given, rate, f_hz).unwrap();
            assert!((l.c_eq_ns_per_m - c).abs() < 0.005 * c, "{given:?}: {l:?}");
        }
    }

    #[test]
    fn a_spring_does_no_work() {
        let (_, x, _) = viscous(0.0, 0.0, 4.0, 0.01);
        let f: Vec<f64> = x.iter().map(|x| 9000.0 * x).collect();
        let l = damper_loop(&f, &x, None, 2000.0, 4.0).unwrap();
        assert!(l.c_eq_ns_per_m.abs() < 0.05, "{l:?}");
    }
}
