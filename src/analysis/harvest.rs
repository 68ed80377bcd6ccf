//! Harvested power: mean electrical power of a step (`v^2 / R_load`
//! averaged), mechanical input power (force x velocity at the shaker,
//! averaged) and the efficiency, cumulative energy, the load-resistance
//! curve from runs at several loads (thesis Fig 3.11) and the power law of
//! power against amplitude (Fig 3.9). Owns these numbers; it must not read
//! the loads from rig files (the caller passes them).

use super::{AnalysisError, check_finite, check_rate, check_same_len, finite, mean};

/// Mean electrical power of a harvester's voltage across its load, W.
pub fn mean_power_w(voltage_v: &[f64], load_ohm: f64) -> Result<f64, AnalysisError> {
    check_finite("voltage", voltage_v)?;
    if voltage_v.is_empty() {
        return Err(AnalysisError::TooShort {
            what: "mean power".into(),
            got: 0,
            needed: 1,
        });
    }
    let p = voltage_v.iter().map(|v| v * v).sum::<f64>() / voltage_v.len() as f64 / load_ohm;
    finite(&format!("mean power across {load_ohm} ohm"), p)
}

/// Mean mechanical input power `F * v`, W.
pub fn mechanical_power_w(force_n: &[f64], velocity_m_per_s: &[f64]) -> Result<f64, AnalysisError> {
    check_same_len("input force and velocity", force_n, velocity_m_per_s)?;
    check_finite("input force", force_n)?;
    check_finite("input velocity", velocity_m_per_s)?;
    let p: Vec<f64> = force_n
        .iter()
        .zip(velocity_m_per_s)
        .map(|(f, v)| f * v)
        .collect();
    finite("mechanical power", mean(&p))
}

/// Electrical over mechanical power; an error when no power goes in.
pub fn efficiency(electrical_w: f64, mechanical_w: f64) -> Result<f64, AnalysisError> {
    if mechanical_w > 0.0 && mechanical_w.is_finite() {
        finite("efficiency", electrical_w / mechanical_w)
    } else {
        Err(AnalysisError::Degenerate {
            what: "efficiency".into(),
            why: format!("the mechanical input power is {mechanical_w} W"),
        })
    }
}

/// Harvested energy up to each sample (trapezoidal), J.
pub fn cumulative_energy_j(power_w: &[f64], rate_hz: f64) -> Result<Vec<f64>, AnalysisError> {
    check_rate(rate_hz)?;
    check_finite("power", power_w)?;
    let dt = 1.0 / rate_hz;
    let mut sum = 0.0;
    let mut out = Vec::with_capacity(power_w.len());
    for (i, p) in power_w.iter().enumerate() {
        if i > 0 {
            sum += 0.5 * (p + power_w[i - 1]) * dt;
        }
        out.push(sum);
    }
    Ok(out)
}

/// Mean power of one step against its excitation.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct StepPower {
    pub freq_hz: f64,
    pub amplitude_m: f64,
    pub mean_power_w: f64,
}

/// One run of a load series.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LoadPoint {
    pub load_ohm: f64,
    pub mean_power_w: f64,
}

/// Power against load resistance, and where it peaks.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LoadCurve {
    /// By increasing load.
    pub points: Vec<LoadPoint>,
    /// The best load: the highest point refined by a parabola through it
    /// and its neighbours in log(R) (the curve is symmetric in log R about
    /// the optimum for a resistive source).
    pub peak_load_ohm: f64,
    pub peak_power_w: f64,
}

impl LoadCurve {
    pub fn new(mut points: Vec<LoadPoint>) -> Result<LoadCurve, AnalysisError> {
        if points.len() < 3 {
            return Err(AnalysisError::TooShort {
                what: "load curve (runs at different loads)".into(),
                got: points.len(),
                needed: 3,
            });
        }
        for p in &points {
            if !(p.load_ohm > 0.0 && p.load_ohm.is_finite() && p.mean_power_w.is_finite()) {
                return Err(AnalysisError::Degenerate {
                    what: "load curve".into(),
                    why: format!("a run at {} ohm gave {} W", p.load_ohm, p.mean_power_w),
                });
            }
        }
        points.sort_by(|a, b| a.load_ohm.total_cmp(&b.load_ohm));
        let best = (0..points.len())
            .max_by(|&a, &b| points[a].mean_power_w.total_cmp(&points[b].mean_power_w))
            .unwrap_or(0);
        let (mut peak_load_ohm, mut peak_power_w) =
            (points[best].load_ohm, points[best].mean_power_w);
        if best > 0 && best + 1 < points.len() {
            let xs = [best - 1, best, best + 1].map(|i| points[i].load_ohm.ln());
            let ys = [best - 1, best, best + 1].map(|i| points[i].mean_power_w);
            if let Some((x, y)) = parabola_vertex(xs, ys) {
                peak_load_ohm = x.exp();
                peak_power_w = y;
            }
        }
        Ok(LoadCurve {
            points,
            peak_load_ohm,
            peak_power_w,
        })
    }
}

/// Vertex of the parabola through three points with distinct x.
fn parabola_vertex(x: [f64; 3], y: [f64; 3]) -> Option<(f64, f64)> {
    let d = (x[0] - x[1]) * (x[0] - x[2]) * (x[1] - x[2]);
    let a = (x[2] * (y[1] - y[0]) + x[1] * (y[0] - y[2]) + x[0] * (y[2] - y[1])) / d;
    let b =
        (x[2] * x[2] * (y[0] - y[1]) + x[1] * x[1] * (y[2] - y[0]) + x[0] * x[0] * (y[1] - y[2]))
            / d;
    let c = y[0] - a * x[0] * x[0] - b * x[0];
    if a >= 0.0 || !a.is_finite() {
        return None;
    }
    let xv = -b / (2.0 * a);
    Some((xv, c - b * b / (4.0 * a)))
}

/// `y = coefficient * x^exponent`, fitted in log-log by least squares.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PowerLaw {
    pub exponent: f64,
    pub coefficient: f64,
}

impl PowerLaw {
    pub fn fit(points: &[(f64, f64)]) -> Result<PowerLaw, AnalysisError> {
        let logs: Vec<(f64, f64)> = points
            .iter()
            .filter(|(x, y)| *x > 0.0 && *y > 0.0)
            .map(|(x, y)| (x.ln(), y.ln()))
            .collect();
        if logs.len() < 2 {
            return Err(AnalysisError::TooShort {
                what: "power law (positive points)".into(),
                got: logs.len(),
                needed: 2,
            });
        }
        let n = logs.len() as f64;
        let mx = logs.iter().map(|p| p.0).sum::<f64>() / n;
        let my = logs.iter().map(|p| p.1).sum::<f64>() / n;
        let sxy: f64 = logs.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
        let sxx: f64 = logs.iter().map(|(x, _)| (x - mx).powi(2)).sum();
        let exponent = finite("power-law exponent (all amplitudes equal?)", sxy / sxx)?;
        Ok(PowerLaw {
            exponent,
            coefficient: (my - exponent * mx).exp(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::testdata::{halbach, sine_response};

    /// Thesis Fig 3.11: at 12 Hz the Table 3.1 rig harvests most into a
    /// load equal to its 10 ohm coil.
    #[test]
    fn the_load_curve_peaks_at_the_coil_resistance() {
        let points: Vec<LoadPoint> = [2.0, 4.0, 7.0, 10.0, 14.0, 25.0, 50.0]
            .into_iter()
            .map(|r| {
                let rig = halbach(&[("harvester.load_resistance_ohm", r)]);
                let run = sine_response(&rig, 12.0, 0.002, 1000.0, 6.0, 2.0, 0.01, 3);
                LoadPoint {
                    load_ohm: r,
                    mean_power_w: mean_power_w(run.channel("voltage"), r).unwrap(),
                }
            })
            .collect();
        let curve = LoadCurve::new(points).unwrap();
        assert!(
            (curve.peak_load_ohm - 10.0).abs() < 0.5,
            "peak at {} ohm: {:?}",
            curve.peak_load_ohm,
            curve.points
        );
    }

    /// Thesis Fig 3.9: at 7 Hz the mean power grows with the square of the
    /// base amplitude.
    #[test]
    fn power_at_seven_hz_grows_with_the_square_of_the_amplitude() {
        let rig = halbach(&[]);
        let points: Vec<(f64, f64)> = [0.0005, 0.001, 0.002, 0.004]
            .into_iter()
            .map(|a| {
                let run = sine_response(&rig, 7.0, a, 1000.0, 6.0, 2.0, 0.01, 5);
                (a, mean_power_w(run.channel("voltage"), 10.0).unwrap())
            })
            .collect();
        let law = PowerLaw::fit(&points).unwrap();
        assert!((law.exponent - 2.0).abs() < 0.01, "{law:?} from {points:?}");
    }

    #[test]
    fn efficiency_and_energy() {
        assert_eq!(efficiency(1.0, 4.0).unwrap(), 0.25);
        assert!(efficiency(1.0, 0.0).is_err());
        let e = cumulative_energy_j(&[2.0; 11], 10.0).unwrap();
        assert!((e[10] - 2.0).abs() < 1e-12, "{e:?}");
        let f = [1.0, -1.0, 2.0];
        let v = [1.0, -1.0, 0.5];
        assert!((mechanical_power_w(&f, &v).unwrap() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn fewer_than_three_loads_is_no_curve() {
        let p = vec![
            LoadPoint {
                load_ohm: 1.0,
                mean_power_w: 1.0
            };
            2
        ];
        assert!(matches!(
            LoadCurve::new(p),
            Err(AnalysisError::TooShort { got: 2, .. })
        ));
    }
}
