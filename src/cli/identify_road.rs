//! `rigscope identify` of a road test with a `vehicle_speed` channel: the
//! road under each fitted corner, its ISO 8608 class per distance segment,
//! the energy per km, the power per speed band and the comfort
//! (`analysis::road`). This file only finds the channels, takes the tyre
//! from the fitted rig and prints; without a speed channel it says so in
//! one line and the road is left out.

use super::frf::sig;
use anyhow::{Context, Result, bail};
use rigscope::analysis::road::stream::Electrical;
use rigscope::analysis::road::{self, CornerData, RoadReport, Settings, Signal, Tyre};
use rigscope::identify::{FitChannels, Identification};
use rigscope::model::Model;
use rigscope::recording::{ChannelGroup, SampleBlock};
use rigscope::rig::Rig;
use std::fmt::Write as _;

pub use rigscope::pipeline::road::{VEHICLE_SPEED, find_speed};

/// One channel's times and values.
type Column = (Vec<i64>, Vec<f64>);

/// The columns of `group` at `cols`, with their times.
fn columns(
    blocks: &[SampleBlock],
    groups: &[ChannelGroup],
    group: usize,
    cols: &[usize],
) -> (Vec<i64>, Vec<Vec<f64>>) {
    let n = groups[group].channels.len().max(1);
    let (mut t, mut out) = (Vec::new(), vec![Vec::new(); cols.len()]);
    for b in blocks.iter().filter(|b| usize::from(b.group) == group) {
        t.extend_from_slice(&b.t_source_ns);
        for row in b.values.chunks_exact(n) {
            for (o, c) in out.iter_mut().zip(cols) {
                o.push(row[*c]);
            }
        }
    }
    (t, out)
}

/// Whether the recording has a `vehicle_speed` channel (its road can be
/// estimated).
pub fn has_speed(groups: &[ChannelGroup]) -> bool {
    find_speed(groups).is_some()
}

/// The speed channel (m/s) with its name, or None when the recording has
/// none.
fn speed_channel(
    groups: &[ChannelGroup],
    blocks: &[SampleBlock],
) -> Result<Option<(String, Column)>> {
    let Some((g, c)) = find_speed(groups) else {
        return Ok(None);
    };
    let info = &groups[g].channels[c];
    let scale = road::speed_to_m_per_s(&info.name, &info.unit)?;
    let (t, mut v) = columns(blocks, groups, g, &[c]);
    let v: Vec<f64> = v.remove(0).into_iter().map(|x| x * scale).collect();
    if t.is_empty() {
        bail!("channel {}: no samples of the vehicle speed", info.name);
    }
    Ok(Some((info.name.clone(), (t, v))))
}

/// `speed` (times, values) at the times `t`: linear between its samples,
/// held before the first and after the last.
fn speed_at(speed: &Column, t: &[i64]) -> Vec<f64> {
    let (ts, vs) = speed;
    let mut j = 0;
    t.iter()
        .map(|&x| {
            while j + 1 < ts.len() && ts[j + 1] <= x {
                j += 1;
            }
            if x <= ts[0] || j + 1 >= ts.len() {
                return if x <= ts[0] { vs[0] } else { vs[ts.len() - 1] };
            }
            let (t0, t1) = (ts[j] as f64, ts[j + 1] as f64);
            vs[j] + (vs[j + 1] - vs[j]) * (x as f64 - t0) / (t1 - t0)
        })
        .collect()
}

/// What one corner gives the road analysis, owned.
struct Owned {
    corner: String,
    rate_hz: f64,
    speed: Vec<f64>,
    wheel: (String, Vec<f64>),
    body: (String, Vec<f64>),
    power: Option<(String, Vec<f64>)>,
    tyre: Tyre,
}

/// The road report of the fitted corners, or None (said on stderr) when
/// the recording has no `vehicle_speed` channel. `slice` and each group's start in `starts` cut the
/// data as the fit's were.
pub fn report(
    rig: &Rig,
    fits: &[(&FitChannels, &Identification)],
    (groups, blocks): (&[ChannelGroup], &[SampleBlock]),
    slice: (Option<f64>, Option<f64>),
    starts: &[Option<i64>],
    segment_m: f64,
) -> Result<Option<RoadReport>> {
    let Some((speed_name, speed)) = speed_channel(groups, blocks)? else {
        eprintln!(
            "no {VEHICLE_SPEED} channel: the road (ISO 8608 class, energy per km, comfort) is \
             left out"
        );
        return Ok(None);
    };
    let ss = Model::from_rig(rig)?.ss;
    let mut owned = Vec::new();
    for (plan, result) in fits {
        let h = plan.stage.unwrap_or(0);
        let corner = ss.corner_names.get(h).copied().unwrap_or("").to_string();
        let data = corner_data(rig, plan, result, (groups, blocks), slice, starts, &speed)
            .with_context(|| format!("the road under corner {corner} (harvester {h})"))?;
        owned.push(Owned { corner, ..data });
    }
    let corners: Vec<CornerData<'_>> = owned
        .iter()
        .map(|o| CornerData {
            corner: o.corner.clone(),
            rate_hz: o.rate_hz,
            speed: Signal {
                channel: &speed_name,
                values: &o.speed,
            },
            wheel_acceleration: Signal {
                channel: &o.wheel.0,
                values: &o.wheel.1,
            },
            body_acceleration: Signal {
                channel: &o.body.0,
                values: &o.body.1,
            },
            power_w: o.power.as_ref().map(|(n, p)| Signal {
                channel: n,
                values: p,
            }),
            tyre: o.tyre,
        })
        .collect();
    let settings = Settings {
        segment_m,
        ..Settings::default()
    };
    Ok(Some(road::analyse(&corners, &settings)?))
}

/// One corner's channels, sliced, the speed on its clock and its tyre
/// from the fitted rig.
fn corner_data(
    rig: &Rig,
    plan: &FitChannels,
    result: &Identification,
    (groups, blocks): (&[ChannelGroup], &[SampleBlock]),
    (from_s, to_s): (Option<f64>, Option<f64>),
    starts: &[Option<i64>],
    speed: &Column,
) -> Result<Owned> {
    let h = plan.stage.unwrap_or(0);
    let grp = &groups[plan.group];
    if plan.input_quantity != "bottom_acceleration" {
        bail!(
            "the road estimate takes the wheel's acceleration (quantity bottom_acceleration); \
             this corner has {} ({})",
            plan.input_quantity,
            plan.input_name
        );
    }
    let find = |q: &str| plan.outputs.iter().find(|o| o.quantity == q);
    let Some(body) = find("top_acceleration") else {
        bail!(
            "the road estimate needs the body's acceleration above the strut: no channel of \
             quantity top_acceleration with harvester = {h} in group {}",
            grp.name
        );
    };
    let power_ch = find("voltage").or_else(|| find("current"));
    let mut cols = vec![plan.input, body.column];
    cols.extend(power_ch.map(|o| o.column));
    let (t, mut v) = columns(blocks, groups, plan.group, &cols);
    let start = (starts.get(plan.group).copied().flatten())
        .or(t.first().copied())
        .unwrap_or(0);
    let lo = from_s.map_or(i64::MIN, |s| start + (s * 1e9) as i64);
    let hi = to_s.map_or(i64::MAX, |s| start + (s * 1e9) as i64);
    let keep: Vec<usize> = (0..t.len()).filter(|&k| (lo..hi).contains(&t[k])).collect();
    if keep.len() < 2 {
        bail!("group {}: fewer than two samples for the road", grp.name);
    }
    let pick = |x: &[f64]| keep.iter().map(|&k| x[k]).collect::<Vec<f64>>();
    let t: Vec<i64> = keep.iter().map(|&k| t[k]).collect();
    let span_s = (t[t.len() - 1] - t[0]) as f64 * 1e-9;
    let rate_hz = (t.len() - 1) as f64 / span_s;
    let mut fitted = rig.clone();
    for (k, value) in result.overrides() {
        fitted = fitted.with_value(&k, value)?;
    }
    let load_ohm = Model::from_rig(&fitted)?.ss.load_resistance_ohm[h];
    let power = power_ch.map(|o| {
        let kind = if o.quantity == "voltage" {
            Electrical::Voltage
        } else {
            Electrical::Current
        };
        let p = pick(&v[2])
            .iter()
            .map(|x| kind.power_w(*x, load_ohm))
            .collect();
        (o.name.clone(), p)
    });
    let body_values = pick(&v.swap_remove(1));
    Ok(Owned {
        corner: String::new(),
        rate_hz,
        speed: speed_at(speed, &t),
        wheel: (plan.input_name.clone(), pick(&v[0])),
        body: (body.name.clone(), body_values),
        power,
        tyre: Tyre::of_quarter_car(&rigscope::identify::stage::corner_mechanics(&fitted, h)?),
    })
}

/// The road as text: a line per corner and the car, then the segments'
/// classes and the power per speed band.
pub fn table(r: &RoadReport) -> String {
    let mut s = String::new();
    let all: Vec<&road::RoadSummary> = r.corners.iter().chain([&r.car]).collect();
    let name = |c: &road::RoadSummary| match c.corner.as_str() {
        "" => "corner".to_string(),
        n => n.to_string(),
    };
    let opt = |v: Option<f64>| v.map_or("-".to_string(), sig);
    let _ = writeln!(
        s,
        "\nroad (ISO 8608, G_d(n0) at n0 = 0.1 cycles/m, waviness 2; segments of {} m):",
        sig(r.segment_m)
    );
    let _ = writeln!(
        s,
        "{:<8} {:>10} {:>9} {:>6} {:>12} {:>14} {:>12} {:>16}",
        "",
        "distance_m",
        "speed_kmh",
        "class",
        "gd_n0_m3",
        "energy_j_per_km",
        "mean_power_w",
        "comfort_wk_m/s^2"
    );
    for c in &all {
        let _ = writeln!(
            s,
            "{:<8} {:>10} {:>9} {:>6} {:>12} {:>14} {:>12} {:>16}",
            name(c),
            sig(c.distance_m),
            sig(c.mean_speed_kmh),
            c.class.as_deref().unwrap_or("-"),
            opt(c.gd_n0_m3),
            opt(c.energy_j_per_km),
            opt(c.mean_power_w),
            sig(c.comfort_wk_rms_m_per_s2)
        );
    }
    let _ = write!(s, "\n{:>8} {:>8} {:>9}", "from_m", "to_m", "speed_kmh");
    for c in &all {
        let _ = write!(s, " {:>12}", name(c));
    }
    s.push('\n');
    for (i, seg) in r.car.segments.iter().enumerate() {
        let _ = write!(
            s,
            "{:>8} {:>8} {:>9}",
            format!("{:.0}", seg.from_m),
            format!("{:.0}", seg.to_m),
            sig(seg.speed_kmh)
        );
        for c in &all {
            let cell =
                c.segments
                    .get(i)
                    .map_or("-".to_string(), |x| match (&x.class, x.gd_n0_m3) {
                        (Some(k), Some(g)) => format!("{k} {}", sig(g)),
                        _ => "-".to_string(),
                    });
            let _ = write!(s, " {cell:>12}");
        }
        s.push('\n');
    }
    if !r.car.power_by_speed.is_empty() {
        let _ = writeln!(s, "\nmean power per speed band (car):");
        for b in &r.car.power_by_speed {
            let _ = writeln!(
                s,
                "  {:>4}-{:<4} km/h {:>10} s {:>12} W",
                sig(b.from_kmh),
                sig(b.to_kmh),
                sig(b.seconds),
                sig(b.mean_power_w)
            );
        }
    }
    s
}
