//! The road, from the car (issue 15): the road profile under each wheel of
//! a test car, estimated from the wheel's and the body's accelerations and
//! the tyre, classified by ISO 8608 per distance segment; the harvested
//! energy per km and the mean power per speed band; and ride comfort, the
//! ISO 2631-1 W_k-weighted RMS body acceleration (`study::comfort`'s
//! filter).
//!
//! The estimate. With the wheel prescribed, the corner's quarter car
//! (`identify::stage`'s, the body's static share on the corner) has
//! `q = x1 T_w + z T_z` (`T_w = [1, 1]`, `T_z = [0, 1]`, `z = x2 - x1`);
//! the `T_w` row of `M q'' + C q' + K q = K_u u + C_u u'` holds only the
//! tyre (the strut's spring, damper, inerter and harvester act inside the
//! corner and cancel), so the tyre force is
//!
//! ```text
//! F = M_ww a1 + M_wz (a2 - a1) = (k1 + j w c1) (Z0 - Z1),   Z1 = -A1 / w^2
//! ```
//!
//! (`M_ww = T_w' M T_w`, the corner's whole moving mass, `M_wz = T_w' M
//! T_z`, its body side with the drive parts that ride on it; `m1 a1 + m2
//! a2` for the quarter car), and so `Z0 = Z1 + F / (k1 + j w c1)` per
//! frequency, from the recorded wheel (`a1`) and body (`a2`) accelerations.
//! Assumed: the model is linear; the tyre stays on the road; the body
//! point above the strut carries the body's static share on the corner
//! (exact when the pitch and roll inertias make the corners independent,
//! an approximation otherwise, as for the stage fit); the speed is steady
//! within a segment (its mean converts time to distance, `n = f / v`,
//! `G_d(n) = G_t(f) v`); segments are counted along the car's path, so a
//! rear wheel's segment lies a wheelbase behind the front's.
//!
//! Classification: per segment (default 100 m) the Welch PSD of `Z0`
//! (`profile`), G_d(n0) at n0 = 0.1 cycles/m fitted with waviness 2 over
//! the octave bands that the speed, the rate and the segment's length
//! allow within 0.011..2.83 cycles/m, and the class whose range holds it
//! (boundaries at the geometric means between neighbouring classes'
//! G_d(n0): 32e-6, 128e-6, ... m^3).
//!
//! Pure: slices in, numbers out. It must not read files or channels by
//! name from recordings (the command does), start threads or read clocks.
//! Non-finite inputs are errors naming the channel.

pub mod profile;
pub mod stream;

use crate::model::mechanics::Mechanics;
use crate::study::comfort::WkFilter;
pub use profile::{BandLevel, class_of, lower_bound_m3, upper_bound_m3};

/// Why the road analysis could not run.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RoadError {
    #[error("channel {channel}: sample {index} is {value} (not finite)")]
    NonFinite {
        channel: String,
        index: usize,
        value: f64,
    },
    #[error("channel {channel}: {got} samples where its corner's clock has {expected}")]
    Length {
        channel: String,
        got: usize,
        expected: usize,
    },
    #[error(
        "channel {channel}: unit \"{unit}\" is not a speed unit rigscope knows (m/s, km/h, \
         kph, mph)"
    )]
    SpeedUnit { channel: String, unit: String },
    #[error("channel {channel}: {value} is a negative speed at sample {index}")]
    NegativeSpeed {
        channel: String,
        index: usize,
        value: f64,
    },
    #[error("{what}: {why}")]
    Settings { what: String, why: String },
}

/// The factor from a speed channel's `unit` to m/s.
pub fn speed_to_m_per_s(channel: &str, unit: &str) -> Result<f64, RoadError> {
    match unit.trim() {
        "m/s" | "m s^-1" | "m/sec" => Ok(1.0),
        "km/h" | "kph" | "km/hr" | "kmh" => Ok(1.0 / 3.6),
        "mph" => Ok(0.44704),
        other => Err(RoadError::SpeedUnit {
            channel: channel.to_string(),
            unit: other.to_string(),
        }),
    }
}

/// A corner's tyre and the masses its tyre carries (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tyre {
    pub k_n_per_m: f64,
    pub c_ns_per_m: f64,
    /// `M_ww`: everything the tyre carries.
    pub total_mass_kg: f64,
    /// `M_wz`: its body side (with the drive parts that ride on it).
    pub body_mass_kg: f64,
}

impl Tyre {
    /// From a corner's quarter car (coordinates `[x1, x2]`, wheel and
    /// body, as `identify::stage::corner_mechanics` assembles it).
    pub fn of_quarter_car(mech: &Mechanics) -> Tyre {
        let m = &mech.mass;
        let corner = &mech.corners[0];
        Tyre {
            k_n_per_m: corner.tyre_k_n_per_m,
            c_ns_per_m: corner.tyre_c_ns_per_m,
            total_mass_kg: m.iter().sum(),
            body_mass_kg: m[(0, 1)] + m[(1, 1)],
        }
    }
}

/// A named channel's samples.
#[derive(Clone, Copy, Debug)]
pub struct Signal<'a> {
    pub channel: &'a str,
    pub values: &'a [f64],
}

/// One corner's data, every signal on the corner's clock.
#[derive(Clone, Debug)]
pub struct CornerData<'a> {
    /// The corner's name ("" for a quarter car, "front", "fl", ...).
    pub corner: String,
    pub rate_hz: f64,
    /// The vehicle speed at each sample, m/s.
    pub speed: Signal<'a>,
    pub wheel_acceleration: Signal<'a>,
    pub body_acceleration: Signal<'a>,
    /// The harvested power at each sample, W, where a voltage or current
    /// was recorded.
    pub power_w: Option<Signal<'a>>,
    pub tyre: Tyre,
}

/// How the drive is cut up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    pub segment_m: f64,
    /// Width of the speed bands for the mean power, km/h.
    pub speed_band_kmh: f64,
}

impl Default for Settings {
    fn default() -> Settings {
        Settings {
            segment_m: 100.0,
            speed_band_kmh: 10.0,
        }
    }
}

/// One distance segment's road.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Segment {
    pub from_m: f64,
    pub to_m: f64,
    pub speed_kmh: f64,
    /// G_d(n0) (m^3) and its class; null where the segment was too short
    /// or too slow for any band.
    pub gd_n0_m3: Option<f64>,
    pub class: Option<String>,
    /// The spatial band the fit used (cycles/m).
    pub band_cycles_per_m: Option<[f64; 2]>,
}

/// The mean harvested power while the car drove within one speed band.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SpeedBand {
    pub from_kmh: f64,
    pub to_kmh: f64,
    pub seconds: f64,
    pub mean_power_w: f64,
}

/// The road and the harvest at one corner, or for the car.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RoadSummary {
    /// The corner ("car" for the whole car).
    pub corner: String,
    pub distance_m: f64,
    pub duration_s: f64,
    pub mean_speed_kmh: f64,
    pub segments: Vec<Segment>,
    /// The length-weighted mean of the segments' G_d(n0) (m^3), its class.
    pub gd_n0_m3: Option<f64>,
    pub class: Option<String>,
    /// The estimated profile's PSD over the whole drive, per octave band.
    pub profile_psd: Vec<BandLevel>,
    /// Null where no voltage or current was recorded.
    pub energy_j_per_km: Option<f64>,
    pub mean_power_w: Option<f64>,
    pub power_by_speed: Vec<SpeedBand>,
    pub comfort_wk_rms_m_per_s2: f64,
}

/// The road report: every corner and the car.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RoadReport {
    pub segment_m: f64,
    pub speed_band_kmh: f64,
    pub corners: Vec<RoadSummary>,
    pub car: RoadSummary,
}

/// Every corner's road, harvest and comfort, and the car's.
pub fn analyse(corners: &[CornerData<'_>], settings: &Settings) -> Result<RoadReport, RoadError> {
    check_settings(settings)?;
    let mut out = Vec::new();
    for c in corners {
        out.push(corner(c, settings)?);
    }
    let car = car(&out);
    Ok(RoadReport {
        segment_m: settings.segment_m,
        speed_band_kmh: settings.speed_band_kmh,
        corners: out,
        car,
    })
}

fn check_settings(s: &Settings) -> Result<(), RoadError> {
    for (what, v) in [
        ("--road-segment-m", s.segment_m),
        ("the speed band", s.speed_band_kmh),
    ] {
        if !(v > 0.0 && v.is_finite()) {
            return Err(RoadError::Settings {
                what: what.into(),
                why: format!("{v} must be a positive number"),
            });
        }
    }
    Ok(())
}

fn check(signal: &Signal<'_>, expected: usize) -> Result<(), RoadError> {
    if signal.values.len() != expected {
        return Err(RoadError::Length {
            channel: signal.channel.into(),
            got: signal.values.len(),
            expected,
        });
    }
    match signal.values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(RoadError::NonFinite {
            channel: signal.channel.into(),
            index,
            value: signal.values[index],
        }),
        None => Ok(()),
    }
}

fn corner(c: &CornerData<'_>, s: &Settings) -> Result<RoadSummary, RoadError> {
    let n = c.wheel_acceleration.values.len();
    for signal in [&c.speed, &c.wheel_acceleration, &c.body_acceleration]
        .into_iter()
        .chain(c.power_w.as_ref())
    {
        check(signal, n)?;
    }
    if let Some(index) = c.speed.values.iter().position(|v| *v < 0.0) {
        return Err(RoadError::NegativeSpeed {
            channel: c.speed.channel.into(),
            index,
            value: c.speed.values[index],
        });
    }
    let dt = 1.0 / c.rate_hz;
    let distance = distance_m(c.speed.values, dt);
    let total_m = distance.last().copied().unwrap_or(0.0);
    let duration_s = n as f64 * dt;
    let cuts = segment_cuts(&distance, s.segment_m);
    let (wheel, body, v) = (
        c.wheel_acceleration.values,
        c.body_acceleration.values,
        c.speed.values,
    );
    let mut segments = Vec::new();
    let mut psd: Vec<(f64, Vec<BandLevel>)> = Vec::new();
    for w in cuts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let stretch = Stretch {
            from_m: distance[a],
            to_m: distance[b - 1],
            speed: &v[a..b],
            wheel: &wheel[a..b],
            body: &body[a..b],
        };
        let (segment, estimate) = segment_of(&stretch, c.rate_hz, &c.tyre);
        if let Some(st) = estimate {
            psd.push((distance[b - 1] - distance[a], st.bands));
        }
        segments.push(segment);
    }
    let gd = weighted_gd(&segments);
    let power = c.power_w.map(|p| p.values);
    Ok(RoadSummary {
        corner: c.corner.clone(),
        distance_m: total_m,
        duration_s,
        mean_speed_kmh: if duration_s > 0.0 {
            total_m / duration_s * 3.6
        } else {
            0.0
        },
        class: gd.map(|g| class_of(g).letter().to_string()),
        gd_n0_m3: gd,
        segments,
        profile_psd: mean_bands(&psd),
        energy_j_per_km: power.and_then(|p| per_km(p.iter().sum::<f64>() * dt, total_m)),
        mean_power_w: power.map(|p| p.iter().sum::<f64>() / n.max(1) as f64),
        power_by_speed: power.map_or(Vec::new(), |p| speed_bands(v, p, dt, s.speed_band_kmh)),
        comfort_wk_rms_m_per_s2: comfort_rms(body, c.rate_hz),
    })
}

/// One segment's samples, on its corner's clock.
pub(crate) struct Stretch<'a> {
    /// The distance at its first and its last sample, m.
    pub from_m: f64,
    pub to_m: f64,
    /// Speed (m/s), wheel and body accelerations (m/s^2) per sample.
    pub speed: &'a [f64],
    pub wheel: &'a [f64],
    pub body: &'a [f64],
}

/// A segment's road: its mean speed, and its G_d(n0) and class where the
/// segment allows an estimate (`profile::estimate`). The report's and
/// the live panel's (`stream`) segments are both made here.
pub(crate) fn segment_of(
    s: &Stretch<'_>,
    rate_hz: f64,
    tyre: &Tyre,
) -> (Segment, Option<profile::Stretch>) {
    let speed = s.speed.iter().sum::<f64>() / s.speed.len().max(1) as f64;
    let estimate = profile::estimate(s.wheel, s.body, rate_hz, speed, tyre);
    let segment = Segment {
        from_m: s.from_m,
        to_m: s.to_m,
        speed_kmh: speed * 3.6,
        gd_n0_m3: estimate.as_ref().map(|st| st.gd_n0_m3),
        class: estimate
            .as_ref()
            .map(|st| class_of(st.gd_n0_m3).letter().to_string()),
        band_cycles_per_m: estimate.as_ref().map(|st| st.band_cycles_per_m),
    };
    (segment, estimate)
}

/// The distance travelled, sample by sample (trapezoids), m.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Odometer {
    x_m: f64,
    last_m_per_s: Option<f64>,
}

impl Odometer {
    /// The distance at a sample of speed `v` (m/s), `dt_s` after the last.
    pub fn step(&mut self, v: f64, dt_s: f64) -> f64 {
        if let Some(last) = self.last_m_per_s {
            self.x_m += 0.5 * (last + v) * dt_s;
        }
        self.last_m_per_s = Some(v);
        self.x_m
    }
}

/// Where segments of `segment_m` start: at the first sample at or past
/// each multiple of the length.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Cutter {
    next_m: f64,
    segment_m: f64,
}

impl Cutter {
    pub fn new(segment_m: f64) -> Cutter {
        Cutter {
            next_m: segment_m,
            segment_m,
        }
    }

    /// Whether sample `k` at distance `x_m` starts a new segment.
    pub fn cuts(&mut self, k: usize, x_m: f64) -> bool {
        if x_m >= self.next_m && k > 0 {
            self.next_m += self.segment_m;
            return true;
        }
        false
    }
}

/// Whether a last stretch from `from_m` to `to_m` is short enough to join
/// the segment before it (under half a segment).
pub(crate) fn joins_previous(from_m: f64, to_m: f64, segment_m: f64) -> bool {
    to_m - from_m < 0.5 * segment_m
}

/// Distance travelled at each sample (trapezoids), m.
fn distance_m(speed: &[f64], dt: f64) -> Vec<f64> {
    let mut odometer = Odometer::default();
    speed.iter().map(|v| odometer.step(*v, dt)).collect()
}

/// Sample indices where each segment of `segment_m` starts, and the end:
/// a last stretch shorter than half a segment joins the one before; a
/// drive shorter than a segment is one segment.
fn segment_cuts(distance: &[f64], segment_m: f64) -> Vec<usize> {
    let n = distance.len();
    let mut cuts = vec![0];
    let mut cutter = Cutter::new(segment_m);
    for (k, x) in distance.iter().enumerate() {
        if cutter.cuts(k, *x) {
            cuts.push(k);
        }
    }
    let total = distance.last().copied().unwrap_or(0.0);
    if cuts.len() > 1 {
        let last = *cuts.last().unwrap_or(&0);
        if joins_previous(distance[last], total, segment_m) {
            cuts.pop();
        }
    }
    cuts.push(n);
    cuts
}

/// The segments' G_d(n0), weighted by their length (None if none has one).
fn weighted_gd(segments: &[Segment]) -> Option<f64> {
    let (mut sum, mut len) = (0.0, 0.0);
    for s in segments {
        if let Some(g) = s.gd_n0_m3 {
            let l = (s.to_m - s.from_m).max(0.0);
            sum += g * l;
            len += l;
        }
    }
    (len > 0.0).then(|| sum / len)
}

/// The length-weighted mean of the segments' octave bands, band by band.
fn mean_bands(psd: &[(f64, Vec<BandLevel>)]) -> Vec<BandLevel> {
    let mut acc: Vec<(f64, f64, f64, f64)> = Vec::new();
    for (len, bands) in psd {
        for b in bands {
            match acc
                .iter_mut()
                .find(|a| (a.0 / b.n_cycles_per_m - 1.0).abs() < 1e-9)
            {
                Some(a) => {
                    a.1 += len * b.gd_m3;
                    a.2 += len * b.gd_n0_m3;
                    a.3 += len;
                }
                None => acc.push((b.n_cycles_per_m, len * b.gd_m3, len * b.gd_n0_m3, *len)),
            }
        }
    }
    acc.sort_by(|a, b| a.0.total_cmp(&b.0));
    acc.into_iter()
        .filter(|a| a.3 > 0.0)
        .map(|(n, g, g0, l)| BandLevel {
            n_cycles_per_m: n,
            gd_m3: g / l,
            gd_n0_m3: g0 / l,
        })
        .collect()
}

fn per_km(energy_j: f64, distance_m: f64) -> Option<f64> {
    (distance_m >= 1.0).then(|| energy_j / (distance_m / 1000.0))
}

/// The mean power in each speed band of `width_kmh` the car drove in,
/// the bands centred on multiples of the width (35-45 km/h for 10 km/h
/// bands: a steady 40 km/h with a noisy speed stays in one band).
fn speed_bands(speed: &[f64], power: &[f64], dt: f64, width_kmh: f64) -> Vec<SpeedBand> {
    let mut acc: Vec<(i64, f64, f64)> = Vec::new();
    for (v, p) in speed.iter().zip(power) {
        let band = (v * 3.6 / width_kmh).round() as i64;
        match acc.iter_mut().find(|a| a.0 == band) {
            Some(a) => {
                a.1 += dt;
                a.2 += p * dt;
            }
            None => acc.push((band, dt, p * dt)),
        }
    }
    acc.sort_by_key(|a| a.0);
    acc.into_iter()
        .map(|(b, t, e)| SpeedBand {
            from_kmh: ((b as f64 - 0.5) * width_kmh).max(0.0),
            to_kmh: (b as f64 + 0.5) * width_kmh,
            seconds: t,
            mean_power_w: e / t,
        })
        .collect()
}

/// RMS of the body acceleration weighted by ISO 2631-1 W_k, its mean
/// (a sensor offset, gravity) removed first so the filter starts settled.
fn comfort_rms(body: &[f64], rate_hz: f64) -> f64 {
    if body.is_empty() {
        return 0.0;
    }
    let mean = body.iter().sum::<f64>() / body.len() as f64;
    let mut filter = WkFilter::new(rate_hz);
    let sum: f64 = body
        .iter()
        .map(|a| filter.step(a - mean).powi(2))
        .sum::<f64>();
    (sum / body.len() as f64).sqrt()
}

/// The car: per segment the corners' mean G_d(n0); the corners' energy
/// and power summed; comfort the RMS over the corners.
fn car(corners: &[RoadSummary]) -> RoadSummary {
    let first = corners.first();
    let segments = first.map_or(Vec::new(), |f| {
        (0..f.segments.len())
            .map(|i| {
                let values: Vec<f64> = corners
                    .iter()
                    .filter_map(|c| c.segments.get(i).and_then(|s| s.gd_n0_m3))
                    .collect();
                let gd =
                    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64);
                Segment {
                    class: gd.map(|g| class_of(g).letter().to_string()),
                    gd_n0_m3: gd,
                    band_cycles_per_m: None,
                    ..f.segments[i].clone()
                }
            })
            .collect()
    });
    let gd = weighted_gd(&segments);
    let sum_opt = |f: fn(&RoadSummary) -> Option<f64>| {
        let v: Vec<f64> = corners.iter().filter_map(f).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>())
    };
    let psd: Vec<(f64, Vec<BandLevel>)> = corners
        .iter()
        .map(|c| (1.0, c.profile_psd.clone()))
        .collect();
    let mut bands: Vec<SpeedBand> = Vec::new();
    for c in corners {
        for b in &c.power_by_speed {
            match bands.iter_mut().find(|x| x.from_kmh == b.from_kmh) {
                Some(x) => x.mean_power_w += b.mean_power_w,
                None => bands.push(b.clone()),
            }
        }
    }
    bands.sort_by(|a, b| a.from_kmh.total_cmp(&b.from_kmh));
    let comfort = if corners.is_empty() {
        0.0
    } else {
        (corners
            .iter()
            .map(|c| c.comfort_wk_rms_m_per_s2.powi(2))
            .sum::<f64>()
            / corners.len() as f64)
            .sqrt()
    };
    RoadSummary {
        corner: "car".into(),
        distance_m: first.map_or(0.0, |f| f.distance_m),
        duration_s: first.map_or(0.0, |f| f.duration_s),
        mean_speed_kmh: first.map_or(0.0, |f| f.mean_speed_kmh),
        segments,
        class: gd.map(|g| class_of(g).letter().to_string()),
        gd_n0_m3: gd,
        profile_psd: mean_bands(&psd),
        energy_j_per_km: sum_opt(|c| c.energy_j_per_km),
        mean_power_w: sum_opt(|c| c.mean_power_w),
        power_by_speed: bands,
        comfort_wk_rms_m_per_s2: comfort,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_follow_the_distance_and_a_short_tail_joins_the_last() {
        // 10 m/s at 10 Hz for 25.3 s: 253 m, cut at 100 and 200 m; the
        // 53 m tail is over half a segment and stays.
        let d = distance_m(&[10.0; 254], 0.1);
        let cuts = segment_cuts(&d, 100.0);
        assert_eq!(cuts, vec![0, 100, 200, 254]);
        // 240 m: the 40 m tail joins the second segment.
        let d = distance_m(&[10.0; 241], 0.1);
        assert_eq!(segment_cuts(&d, 100.0), vec![0, 100, 241]);
    }

    #[test]
    fn speed_units_and_refusals() {
        assert_eq!(speed_to_m_per_s("v", "km/h"), Ok(1.0 / 3.6));
        assert_eq!(speed_to_m_per_s("v", "m/s"), Ok(1.0));
        assert!(matches!(
            speed_to_m_per_s("v", "rpm"),
            Err(RoadError::SpeedUnit { .. })
        ));
        let values = [1.0, f64::NAN];
        let data = CornerData {
            corner: String::new(),
            rate_hz: 10.0,
            speed: Signal {
                channel: "speed",
                values: &values,
            },
            wheel_acceleration: Signal {
                channel: "a_wheel",
                values: &[0.0, 0.0],
            },
            body_acceleration: Signal {
                channel: "a_body",
                values: &[0.0, 0.0],
            },
            power_w: None,
            tyre: Tyre {
                k_n_per_m: 1e5,
                c_ns_per_m: 0.0,
                total_mass_kg: 300.0,
                body_mass_kg: 260.0,
            },
        };
        let e = analyse(&[data], &Settings::default()).unwrap_err();
        assert_eq!(e.to_string(), "channel speed: sample 1 is NaN (not finite)");
    }

    #[test]
    fn power_by_speed_band_and_energy_per_km() {
        // 5 s at 36 km/h with 2 W, 5 s at 54 km/h with 4 W.
        let dt = 0.01;
        let speed: Vec<f64> = (0..1000)
            .map(|k| if k < 500 { 10.0 } else { 15.0 })
            .collect();
        let power: Vec<f64> = (0..1000).map(|k| if k < 500 { 2.0 } else { 4.0 }).collect();
        let bands = speed_bands(&speed, &power, dt, 10.0);
        assert_eq!(bands.len(), 2);
        assert_eq!((bands[0].from_kmh, bands[0].to_kmh), (35.0, 45.0));
        assert!((bands[0].mean_power_w - 2.0).abs() < 1e-12);
        assert!((bands[1].mean_power_w - 4.0).abs() < 1e-12);
        assert!((bands[1].seconds - 5.0).abs() < 1e-9);
        // 30 J over 125 m: 240 J/km.
        let e = per_km(30.0, 125.0).unwrap();
        assert!((e - 240.0).abs() < 1e-9);
    }
}
