//! Channels the live view derives from the measured ones, per channel
//! group (the samples of a group share timestamps): the instantaneous
//! harvested power `p = u^2 / R` of each voltage channel whose load
//! resistance `R` the caller gave, its cumulative energy `E = int p dt`
//! (trapezoidal rule), and the relative velocity of the harvester where it
//! can be measured (the time derivative of a `relative_displacement`
//! channel, or of `top_displacement - base_displacement`, by backward
//! differences). Pure: column slices in, columns out; state carries across
//! blocks so that the derived traces are continuous.

use crate::recording::ChannelGroup;
use std::collections::HashMap;

/// What a derived channel is computed from.
#[derive(Clone, Debug, PartialEq)]
pub enum DerivedKind {
    /// `u^2 / R` of the voltage channel at index `voltage`.
    Power { voltage: usize, load_ohm: f64 },
    /// The running integral of that power.
    Energy { voltage: usize, load_ohm: f64 },
    /// `d/dt` of the channel at `displacement`.
    Velocity { displacement: usize },
    /// `d/dt (top - base)`.
    VelocityOfDifference { top: usize, base: usize },
}

/// One derived channel: its entity leaf name (under `derived/`), quantity
/// and unit, and how it is computed.
#[derive(Clone, Debug, PartialEq)]
pub struct DerivedChannel {
    pub name: String,
    pub quantity: &'static str,
    pub unit: &'static str,
    pub kind: DerivedKind,
}

/// Pick the derived channels of a group. `loads_ohm` maps a voltage
/// channel's name to its load resistance; voltage channels without one get
/// no power (the power of an unknown load is unknown).
pub fn plan(group: &ChannelGroup, loads_ohm: &HashMap<String, f64>) -> Vec<DerivedChannel> {
    let mut out = Vec::new();
    for (i, c) in group.channels.iter().enumerate() {
        if c.quantity != "voltage" {
            continue;
        }
        let Some(&load_ohm) = loads_ohm.get(&c.name) else {
            continue;
        };
        if !(load_ohm.is_finite() && load_ohm > 0.0) {
            continue;
        }
        out.push(DerivedChannel {
            name: format!("{}_power", c.name),
            quantity: "power",
            unit: "W",
            kind: DerivedKind::Power {
                voltage: i,
                load_ohm,
            },
        });
        out.push(DerivedChannel {
            name: format!("{}_energy", c.name),
            quantity: "energy",
            unit: "J",
            kind: DerivedKind::Energy {
                voltage: i,
                load_ohm,
            },
        });
    }
    let find = |q: &str| group.channels.iter().position(|c| c.quantity == q);
    if find("relative_velocity").is_none() {
        if let Some(d) = find("relative_displacement") {
            out.push(DerivedChannel {
                name: format!("{}_velocity", group.channels[d].name),
                quantity: "relative_velocity",
                unit: "m/s",
                kind: DerivedKind::Velocity { displacement: d },
            });
        } else if let (Some(top), Some(base)) =
            (find("top_displacement"), find("base_displacement"))
        {
            out.push(DerivedChannel {
                name: format!("{}_relative_velocity", group.name),
                quantity: "relative_velocity",
                unit: "m/s",
                kind: DerivedKind::VelocityOfDifference { top, base },
            });
        }
    }
    out
}

/// The running state of one group's derived channels.
#[derive(Debug)]
pub struct DerivedState {
    pub channels: Vec<DerivedChannel>,
    /// Per derived channel: the previous sample (t, input) and the running
    /// energy.
    prev: Vec<Option<(i64, f64)>>,
    energy_j: Vec<f64>,
}

impl DerivedState {
    pub fn new(channels: Vec<DerivedChannel>) -> Self {
        let n = channels.len();
        DerivedState {
            channels,
            prev: vec![None; n],
            energy_j: vec![0.0; n],
        }
    }

    /// The derived columns of one block: `t` the block's timestamps,
    /// `column(i)` the values of measured channel `i`. One output column per
    /// derived channel, `t.len()` values each (NaN where undefined, e.g. the
    /// very first velocity sample).
    pub fn compute(&mut self, t: &[i64], column: impl Fn(usize) -> Vec<f64>) -> Vec<Vec<f64>> {
        let mut out = Vec::with_capacity(self.channels.len());
        for (k, ch) in self.channels.iter().enumerate() {
            let col = match ch.kind {
                DerivedKind::Power { voltage, load_ohm } => {
                    column(voltage).iter().map(|u| u * u / load_ohm).collect()
                }
                DerivedKind::Energy { voltage, load_ohm } => {
                    let p: Vec<f64> = column(voltage).iter().map(|u| u * u / load_ohm).collect();
                    integrate(t, &p, &mut self.prev[k], &mut self.energy_j[k])
                }
                DerivedKind::Velocity { displacement } => {
                    differentiate(t, &column(displacement), &mut self.prev[k])
                }
                DerivedKind::VelocityOfDifference { top, base } => {
                    let d: Vec<f64> = column(top)
                        .iter()
                        .zip(column(base))
                        .map(|(a, b)| a - b)
                        .collect();
                    differentiate(t, &d, &mut self.prev[k])
                }
            };
            out.push(col);
        }
        out
    }
}

/// Backward differences, continuing from `prev`.
fn differentiate(t: &[i64], x: &[f64], prev: &mut Option<(i64, f64)>) -> Vec<f64> {
    let mut out = Vec::with_capacity(x.len());
    for (&t, &x) in t.iter().zip(x) {
        out.push(match *prev {
            Some((t0, x0)) if t > t0 => (x - x0) / ((t - t0) as f64 / 1e9),
            _ => f64::NAN,
        });
        *prev = Some((t, x));
    }
    out
}

/// Trapezoidal running integral, continuing from `prev` and `total`; NaN
/// power contributes nothing.
fn integrate(t: &[i64], p: &[f64], prev: &mut Option<(i64, f64)>, total: &mut f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(p.len());
    for (&t, &p) in t.iter().zip(p) {
        if let Some((t0, p0)) = *prev {
            let step = 0.5 * (p + p0) * ((t - t0) as f64 / 1e9);
            if step.is_finite() && t > t0 {
                *total += step;
            }
        }
        *prev = Some((t, p));
        out.push(*total);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::ChannelInfo;

    fn group(quantities: &[(&str, &str)]) -> ChannelGroup {
        ChannelGroup {
            name: "rig".into(),
            channels: quantities
                .iter()
                .map(|(n, q)| ChannelInfo::new(n, q, "x"))
                .collect(),
        }
    }

    #[test]
    fn power_and_energy_only_for_voltages_with_a_load() {
        let g = group(&[
            ("u0", "voltage"),
            ("u1", "voltage"),
            ("a", "top_acceleration"),
        ]);
        let loads = HashMap::from([("u1".to_string(), 100.0)]);
        let names: Vec<_> = plan(&g, &loads).into_iter().map(|c| c.name).collect();
        assert_eq!(names, vec!["u1_power", "u1_energy"]);
    }

    #[test]
    fn energy_of_a_constant_voltage_is_power_times_time() {
        let g = group(&[("u", "voltage")]);
        let mut s = DerivedState::new(plan(&g, &HashMap::from([("u".to_string(), 4.0)])));
        // 2 V on 4 ohm: 1 W. Two blocks, 1 ms steps, 0..=1999 ms.
        let mut last = Vec::new();
        for b in 0..2 {
            let t: Vec<i64> = (0..1000).map(|k| (b * 1000 + k) * 1_000_000).collect();
            last = s.compute(&t, |_| vec![2.0; 1000]);
            assert!(last[0].iter().all(|&p| p == 1.0));
        }
        let e = *last[1].last().unwrap();
        assert!((e - 1.999).abs() < 1e-9, "energy {e}");
    }

    #[test]
    fn velocity_of_a_ramp_across_blocks() {
        let g = group(&[("x", "relative_displacement")]);
        let mut s = DerivedState::new(plan(&g, &HashMap::new()));
        assert_eq!(s.channels[0].name, "x_velocity");
        // x = 0.5 m/s * t, 10 ms steps.
        let t1 = [0, 10_000_000, 20_000_000];
        let t2 = [30_000_000, 40_000_000];
        let x = |t: &[i64]| t.iter().map(|&t| 0.5 * t as f64 / 1e9).collect::<Vec<_>>();
        let v1 = s.compute(&t1, |_| x(&t1)).remove(0);
        let v2 = s.compute(&t2, |_| x(&t2)).remove(0);
        assert!(v1[0].is_nan());
        for v in v1[1..].iter().chain(&v2) {
            assert!((v - 0.5).abs() < 1e-9, "{v}");
        }
    }

    #[test]
    fn relative_velocity_from_top_and_base_unless_measured() {
        let g = group(&[("zt", "top_displacement"), ("zb", "base_displacement")]);
        let mut s = DerivedState::new(plan(&g, &HashMap::new()));
        assert_eq!(
            s.channels[0].kind,
            DerivedKind::VelocityOfDifference { top: 0, base: 1 }
        );
        let t = [0, 1_000_000_000];
        let v = s.compute(&t, |i| {
            if i == 0 {
                vec![0.0, 3.0]
            } else {
                vec![0.0, 1.0]
            }
        });
        assert_eq!(v[0][1], 2.0);
        let measured = group(&[("x", "relative_displacement"), ("v", "relative_velocity")]);
        assert!(plan(&measured, &HashMap::new()).is_empty());
    }
}
