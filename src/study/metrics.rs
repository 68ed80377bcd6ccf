//! The metrics of one rig: its harvested-power curve over a band, the
//! peak, the half-power bandwidth, the electromagnetic damping C_e (eq
//! 3.18), the relative displacement and the body acceleration there.
//!
//! Power is the first harvester's (or every harvester's together, see
//! [`PowerOf`]), peak voltage squared over the load, as `model::frf` and
//! `rigscope frf` compute it. This module owns the
//! metric definitions; it must not build rigs or run many of them.

use super::StudyError;
use crate::model::frf::{self, C64};
use crate::model::{InputPattern, Model, StateSpace};
use nalgebra::DVector;

/// Where the point metrics are taken.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum At {
    /// The highest power peak in the band.
    Highest,
    /// The k-th power peak from the low end (1 = first mode).
    Resonance(usize),
    /// A fixed frequency in Hz.
    Freq(f64),
}

/// The band and excitation every metric is taken over.
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    pub from_hz: f64,
    pub to_hz: f64,
    /// Frequencies of the power curve (log spaced when `from_hz > 0`).
    pub points: usize,
    /// Peak base displacement, m.
    pub amplitude_m: f64,
    pub at: At,
    pub pattern: InputPattern,
    /// Whose power the metrics are of.
    pub power: PowerOf,
}

/// Whose harvested power the power metrics are of.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PowerOf {
    /// The first harvester's (the front one of a vehicle), as `frf` prints.
    #[default]
    First,
    /// The peak of every harvester's instantaneous power added up: the
    /// thesis's "total power output ... harvested in the same time from
    /// the front and rear" (section 5.2, Fig 5.4, Tables 5.3-5.6). The
    /// struts do not peak together (the rear wheel meets the road later),
    /// so this is at most the sum of their peaks, equal when in phase.
    Total,
}

impl Band {
    pub fn check(&self) -> Result<(), StudyError> {
        let bad = |s: String| Err(StudyError::Setting(s));
        if !(self.amplitude_m > 0.0 && self.amplitude_m.is_finite()) {
            return bad(format!(
                "--amplitude-m must be > 0, got {}",
                self.amplitude_m
            ));
        }
        if !(self.from_hz >= 0.0 && self.to_hz > self.from_hz && self.to_hz.is_finite()) {
            return bad(format!(
                "need 0 <= --from-hz < --to-hz, got {} and {}",
                self.from_hz, self.to_hz
            ));
        }
        if self.points < 3 {
            return bad("--freq-points must be at least 3".into());
        }
        match self.at {
            At::Freq(f) if !(f > 0.0 && f.is_finite()) => {
                bad(format!("--freq-hz must be > 0, got {f}"))
            }
            At::Resonance(0) => bad("--resonance counts from 1".into()),
            _ => Ok(()),
        }
    }

    /// The frequencies of the power curve.
    pub fn freqs(&self) -> Vec<f64> {
        let from = if self.from_hz > 0.0 {
            self.from_hz
        } else {
            1e-3 * self.to_hz
        };
        frf::log_grid(from, self.to_hz, self.points)
    }
}

/// The names of [`Metrics`]' fields, in JSON and CSV order.
pub const NAMES: [&str; 7] = [
    "peak_power_w",
    "peak_freq_hz",
    "power_ratio_w_per_m2",
    "bandwidth_hz",
    "c_e_ns_per_m",
    "relative_displacement_m",
    "top_acceleration_m_per_s2",
];

/// The metrics of one rig. "Peak" is the point [`At`] names.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Metrics {
    /// Harvested power there, W (peak voltage squared over the load).
    pub peak_power_w: f64,
    pub peak_freq_hz: f64,
    /// Power over the squared base amplitude, W/m^2 (Fig 4.34-4.44).
    pub power_ratio_w_per_m2: f64,
    /// Half-power bandwidth of that peak: the width of the band around
    /// it where the power is at least half the peak's (thesis 4.3.5),
    /// cut at the band's ends.
    pub bandwidth_hz: f64,
    /// Electromagnetic damping G^2 / (R_e + R) of the first harvester
    /// (eq 3.18; G = Bl for the direct drive).
    pub c_e_ns_per_m: f64,
    /// Strut (relative) displacement amplitude there, m.
    pub relative_displacement_m: f64,
    /// Top (body) acceleration amplitude there, m/s^2: ride comfort for a
    /// vehicle.
    pub top_acceleration_m_per_s2: f64,
}

impl Metrics {
    pub fn values(&self) -> [f64; 7] {
        [
            self.peak_power_w,
            self.peak_freq_hz,
            self.power_ratio_w_per_m2,
            self.bandwidth_hz,
            self.c_e_ns_per_m,
            self.relative_displacement_m,
            self.top_acceleration_m_per_s2,
        ]
    }

    /// The metric of that name.
    pub fn get(&self, name: &str) -> Option<f64> {
        NAMES
            .iter()
            .position(|n| *n == name)
            .map(|i| self.values()[i])
    }

    /// The first metric that is not finite, by name.
    pub fn first_non_finite(&self) -> Option<(&'static str, f64)> {
        NAMES
            .iter()
            .zip(self.values())
            .find(|(_, v)| !v.is_finite())
            .map(|(n, v)| (*n, v))
    }
}

/// Check that a metric name is one of [`NAMES`].
pub fn check_name(name: &str) -> Result<&'static str, StudyError> {
    NAMES.iter().find(|n| **n == name).copied().ok_or_else(|| {
        StudyError::Setting(format!(
            "unknown metric {name}: one of {}",
            NAMES.join(", ")
        ))
    })
}

/// The power [`Band::power`] names at `f`, W.
pub fn power_at(ss: &StateSpace, band: &Band, f: f64) -> f64 {
    let y = frf::response(ss, &band.pattern, f);
    match band.power {
        PowerOf::First => frf::harvester_peak(ss, 0, &y, band.amplitude_m).1,
        PowerOf::Total => {
            // sum_h v_h(t)^2 / R_h with v_h = Re(V_h e^{jwt}) is
            // (sum |V_h|^2 / R_h + Re(sum V_h^2 / R_h e^{2jwt})) / 2: its peak.
            let (mut mean, mut swing) = (0.0, C64::new(0.0, 0.0));
            for h in 0..ss.harvesters() {
                let v = y[ss.voltage_index(h)] * band.amplitude_m;
                let r = ss.load_resistance_ohm[h];
                mean += v.norm_sqr() / r;
                swing += v * v / r;
            }
            0.5 * (mean + swing.norm())
        }
    }
}

/// The power curve over [`Band::freqs`].
pub fn power_curve(ss: &StateSpace, band: &Band, freqs: &[f64]) -> Vec<f64> {
    freqs.iter().map(|&f| power_at(ss, band, f)).collect()
}

/// Every metric of `model` over `band`.
pub fn evaluate(model: &Model, band: &Band) -> Metrics {
    let ss = &model.ss;
    let freqs = band.freqs();
    let curve = power_curve(ss, band, &freqs);
    let (f_peak, p_peak) = pick(ss, band, &freqs, &curve);
    let bandwidth_hz = half_power_width(ss, band, &freqs, &curve, f_peak, p_peak);
    let y = frf::response(ss, &band.pattern, f_peak);
    let out = |quantity: &str| output_amplitude(ss, &y, quantity) * band.amplitude_m;
    let c_e_ns_per_m = model.mechanics.transducers.first().map_or(0.0, |t| {
        t.gain_v_s_per_m * t.gain_v_s_per_m / t.circuit_resistance_ohm()
    });
    Metrics {
        peak_power_w: p_peak,
        peak_freq_hz: f_peak,
        power_ratio_w_per_m2: p_peak / (band.amplitude_m * band.amplitude_m),
        bandwidth_hz,
        c_e_ns_per_m,
        relative_displacement_m: out("relative_displacement"),
        top_acceleration_m_per_s2: out("top_acceleration"),
    }
}

fn output_amplitude(ss: &StateSpace, y: &DVector<C64>, quantity: &str) -> f64 {
    ss.outputs
        .iter()
        .position(|o| o.measures(quantity, 0))
        .map_or(f64::NAN, |i| y[i].norm())
}

/// The frequency and power the metrics are taken at.
fn pick(ss: &StateSpace, band: &Band, freqs: &[f64], curve: &[f64]) -> (f64, f64) {
    let peaks = peak_indices(curve);
    let index = match band.at {
        At::Freq(f) => return (f, power_at(ss, band, f)),
        At::Highest => peaks
            .iter()
            .copied()
            .max_by(|&a, &b| curve[a].total_cmp(&curve[b])),
        At::Resonance(k) => peaks.get(k - 1).copied(),
    };
    let Some(i) = index else {
        return (f64::NAN, f64::NAN);
    };
    let lo = freqs[i.saturating_sub(1)];
    let hi = freqs[(i + 1).min(freqs.len() - 1)];
    let f = frf::golden_max(&|f| power_at(ss, band, f), lo, hi);
    (f, power_at(ss, band, f))
}

/// Local maxima of the curve (band ends included), leaving out ripples
/// below 1e-4 of the highest as `frf::resonances` does.
fn peak_indices(curve: &[f64]) -> Vec<usize> {
    let n = curve.len();
    let mut peaks: Vec<usize> = (0..n)
        .filter(|&i| {
            let left = i == 0 || curve[i] > curve[i - 1];
            let right = i == n - 1 || curve[i] >= curve[i + 1];
            left && right
        })
        .collect();
    let highest = peaks.iter().map(|&i| curve[i]).fold(0.0, f64::max);
    peaks.retain(|&i| curve[i] >= 1e-4 * highest);
    peaks
}

/// Width of the contiguous band around `f_peak` where the power is at
/// least `p_peak / 2`, each edge found by bisection between grid points.
fn half_power_width(
    ss: &StateSpace,
    band: &Band,
    freqs: &[f64],
    curve: &[f64],
    f_peak: f64,
    p_peak: f64,
) -> f64 {
    if !(f_peak.is_finite() && p_peak.is_finite()) {
        return f64::NAN;
    }
    let half = 0.5 * p_peak;
    let start = freqs.partition_point(|&f| f < f_peak);
    let above = |f: f64| power_at(ss, band, f) >= half;
    let mut left = freqs[0];
    for i in (0..start.min(freqs.len())).rev() {
        if curve[i] < half {
            left = bisect(
                &above,
                freqs[i],
                freqs[(i + 1).min(freqs.len() - 1)].min(f_peak),
            );
            break;
        }
    }
    let mut right = freqs[freqs.len() - 1];
    for i in start..freqs.len() {
        if curve[i] < half {
            right = bisect(&above, freqs[i], freqs[i.saturating_sub(1)].max(f_peak));
            break;
        }
    }
    right - left
}

/// The edge between `outside` (below half power) and `inside`.
fn bisect(above: &dyn Fn(f64) -> bool, mut outside: f64, mut inside: f64) -> f64 {
    for _ in 0..40 {
        let mid = 0.5 * (outside + inside);
        if above(mid) {
            inside = mid;
        } else {
            outside = mid;
        }
    }
    0.5 * (outside + inside)
}

/// Evaluate `model`, failing on a metric that is not finite.
pub fn evaluate_checked(model: &Model, band: &Band, point: &str) -> Result<Metrics, StudyError> {
    let m = evaluate(model, band);
    match m.first_non_finite() {
        Some((metric, value)) => Err(StudyError::NotFinite {
            metric,
            value,
            point: point.to_string(),
        }),
        None => Ok(m),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::Rig;

    fn model(text: &str) -> Model {
        Model::from_rig(&Rig::parse(text, "<test>", &[]).unwrap()).unwrap()
    }

    fn band(at: At) -> Band {
        Band {
            from_hz: 0.5,
            to_hz: 30.0,
            points: 300,
            amplitude_m: 0.002,
            at,
            pattern: InputPattern::Road {
                speed_m_per_s: 20.0 / 3.6,
            },
            power: PowerOf::First,
        }
    }

    #[test]
    fn peak_matches_frf_resonances() {
        let m = model(include_str!("../../rigs/thesis-2dof-halbach.toml"));
        let b = band(At::Resonance(1));
        let got = evaluate(&m, &b);
        let res = frf::resonances(&m.ss, &b.pattern, 0, 0.002, 0.5, 30.0);
        assert!((got.peak_freq_hz - res[0].freq_hz).abs() < 1e-4 * res[0].freq_hz);
        assert!((got.peak_power_w - res[0].power_w).abs() < 1e-6 * res[0].power_w);
        assert!((got.power_ratio_w_per_m2 - res[0].power_w / 4e-6).abs() < 1e-3);
        // eq 3.18 for Table 3.1: 2.8^2 / 20.
        assert!((got.c_e_ns_per_m - 0.392).abs() < 1e-12);
    }

    #[test]
    fn bandwidth_edges_are_at_half_power() {
        let m = model(include_str!("../../rigs/quarter-car-direct.toml"));
        let b = band(At::Highest);
        let got = evaluate(&m, &b);
        assert!(got.bandwidth_hz > 0.0 && got.bandwidth_hz < 29.5, "{got:?}");
        // Walk a fine grid: the points at least half the peak form one band
        // of that width around the peak.
        let fine = frf::log_grid(0.5, 30.0, 20000);
        let inside: Vec<f64> = fine
            .iter()
            .copied()
            .filter(|&f| power_at(&m.ss, &b, f) >= 0.5 * got.peak_power_w)
            .filter(|&f| (f - got.peak_freq_hz).abs() < 15.0)
            .collect();
        let width = inside.last().unwrap() - inside.first().unwrap();
        assert!(
            (width - got.bandwidth_hz).abs() < 0.01,
            "{width} vs {}",
            got.bandwidth_hz
        );
    }

    #[test]
    fn total_power_is_the_peak_of_the_summed_signal() {
        let m = model(include_str!("../../rigs/half-car-indirect.toml"));
        let mut b = band(At::Highest);
        b.power = PowerOf::Total;
        let f = 3.0;
        let y = frf::response(&m.ss, &b.pattern, f);
        let v: Vec<C64> = (0..2)
            .map(|h| y[m.ss.voltage_index(h)] * b.amplitude_m)
            .collect();
        // Walk one period of the summed instantaneous power.
        let peak = (0..2000)
            .map(|k| {
                let wt = 2.0 * std::f64::consts::PI * k as f64 / 2000.0;
                (0..2)
                    .map(|h| {
                        (v[h] * C64::from_polar(1.0, wt)).re.powi(2) / m.ss.load_resistance_ohm[h]
                    })
                    .sum::<f64>()
            })
            .fold(0.0, f64::max);
        let got = power_at(&m.ss, &b, f);
        assert!((got - peak).abs() < 1e-5 * peak, "{got} vs {peak}");
        // Below the sum of the two peaks: the rear is out of phase.
        let sum: f64 = (0..2)
            .map(|h| frf::harvester_peak(&m.ss, h, &y, b.amplitude_m).1)
            .sum();
        assert!(got < sum, "{got} vs {sum}");
    }

    #[test]
    fn fixed_frequency_takes_the_point_there() {
        let m = model(include_str!("../../rigs/thesis-2dof-halbach.toml"));
        let got = evaluate(&m, &band(At::Freq(12.0)));
        assert_eq!(got.peak_freq_hz, 12.0);
        assert!((got.peak_power_w - power_at(&m.ss, &band(At::Highest), 12.0)).abs() < 1e-15);
    }
}
