//! The live road panel (issue 15: "in the live view: current speed, road
//! class and power per corner"): a sink beside the live view of a road
//! test with a `vehicle_speed` channel. It finds each corner's wheel and
//! body accelerations and its voltage or current as `identify` does
//! (`FitChannels::find_corners`), takes the tyre and the load from the
//! rig, feeds `analysis::road::stream` and draws through the view's
//! [`Canvas`]: the speed (km/h), each corner's class per segment (A = 1 ..
//! H = 8) with a line per segment in the segment log, and the power per
//! corner and for the car.
//!
//! It runs on its own thread behind the router's bounded queue, with the
//! view's policy (`session::view`): beside a viewer it is lossy (a full
//! queue is counted and noted by the router, and the stream counts the
//! rows it did not get), beside a saved view lossless. It owns that
//! wiring; the estimate is `analysis::road`'s, the drawing the view's.

use super::Sink;
use super::view::SharedCanvas;
use crate::analysis::road::stream::{
    Closed, CornerBlock, CornerSetup, Electrical, LiveSegment, RoadStream, Update,
};
use crate::analysis::road::{self, RoadError, Settings, Tyre};
use crate::excitation::RoadClass;
use crate::format::sig;
use crate::identify::FitChannels;
use crate::recording::{ChannelGroup, Event, SampleBlock};
use crate::rig::Rig;
use std::convert::Infallible;

/// The quantity of a vehicle speed channel (from CAN: m/s or km/h).
pub const VEHICLE_SPEED: &str = "vehicle_speed";

/// The group and column of the recording's (first) `vehicle_speed`
/// channel, the one the road report and the panel read.
pub fn find_speed(groups: &[ChannelGroup]) -> Option<(usize, usize)> {
    groups.iter().enumerate().find_map(|(g, grp)| {
        (grp.channels.iter())
            .position(|c| c.quantity == VEHICLE_SPEED)
            .map(|c| (g, c))
    })
}

/// A corner's name as the panel says it: "front left" for `fl`, "corner"
/// for a quarter car's.
pub fn corner_label(name: &str) -> String {
    let axle = |c| match c {
        'f' => Some("front"),
        'r' => Some("rear"),
        _ => None,
    };
    let side = |c| match c {
        'l' => Some("left"),
        'r' => Some("right"),
        _ => None,
    };
    let mut chars = name.chars();
    let pair = (chars.next().and_then(axle), chars.next().and_then(side));
    match (name, pair, chars.next()) {
        ("", _, _) => "corner".into(),
        (_, (Some(a), Some(s)), None) => format!("{a} {s}"),
        (n, _, _) => n.into(),
    }
}

/// The corners the panel shows on `groups` with `rig` (their entity
/// names: `fl`, ..., `corner` for a quarter car), none without a
/// `vehicle_speed` channel: the live view's Road tab.
pub fn road_corners(rig: &Rig, groups: &[ChannelGroup]) -> Vec<String> {
    match plans(rig, groups) {
        Ok(Some((_, corners))) => corners.into_iter().map(|(_, s)| leaf(&s.name)).collect(),
        _ => Vec::new(),
    }
}

/// A corner's entity name.
fn leaf(name: &str) -> String {
    if name.is_empty() {
        "corner".into()
    } else {
        name.into()
    }
}

/// Where a corner's columns are in its group.
struct Columns {
    group: u16,
    channels: usize,
    wheel: usize,
    body: usize,
    electrical: Option<usize>,
}

/// The speed channel: its group, column, width, name and factor to m/s.
struct SpeedColumn {
    group: u16,
    column: usize,
    channels: usize,
    name: String,
    to_m_per_s: f64,
}

type Plans = (SpeedColumn, Vec<(Columns, CornerSetup)>);

/// The speed and every corner with wheel and body accelerations; None
/// without a speed or such a corner.
fn plans(rig: &Rig, groups: &[ChannelGroup]) -> Result<Option<Plans>, RoadError> {
    let Some((g, c)) = find_speed(groups) else {
        return Ok(None);
    };
    let info = &groups[g].channels[c];
    let speed = SpeedColumn {
        group: g as u16,
        column: c,
        channels: groups[g].channels.len(),
        name: info.name.clone(),
        to_m_per_s: road::speed_to_m_per_s(&info.name, &info.unit)?,
    };
    let Ok(model) = crate::model::Model::from_rig(rig) else {
        return Ok(None);
    };
    let corners = FitChannels::find_corners(rig, groups).unwrap_or_default();
    let mut out = Vec::new();
    for plan in corners {
        if plan.input_quantity != "bottom_acceleration" {
            continue;
        }
        let h = plan.stage.unwrap_or(0);
        let find = |q: &str| plan.outputs.iter().find(|o| o.quantity == q);
        let Some(body) = find("top_acceleration") else {
            continue;
        };
        let Ok(mech) = crate::identify::stage::corner_mechanics(rig, h) else {
            continue;
        };
        let load_ohm = model.ss.load_resistance_ohm.get(h).copied();
        let electrical = (find("voltage").map(|o| (o, Electrical::Voltage)))
            .or_else(|| find("current").map(|o| (o, Electrical::Current)))
            .zip(load_ohm);
        out.push((
            Columns {
                group: plan.group as u16,
                channels: groups[plan.group].channels.len(),
                wheel: plan.input,
                body: body.column,
                electrical: electrical.map(|((o, _), _)| o.column),
            },
            CornerSetup {
                name: model.ss.corner_names.get(h).copied().unwrap_or("").into(),
                rate_hz: None,
                tyre: Tyre::of_quarter_car(&mech),
                wheel_channel: plan.input_name.clone(),
                body_channel: body.name.clone(),
                electrical: electrical.map(|((o, kind), r)| (kind, o.name.clone(), r)),
            },
        ));
    }
    Ok((!out.is_empty()).then_some((speed, out)))
}

/// The panel's sink.
pub struct RoadSink {
    stream: RoadStream,
    speed: SpeedColumn,
    corners: Vec<Columns>,
    /// Entity names and labels per corner.
    leaves: Vec<String>,
    labels: Vec<String>,
    /// Each corner's newest power, for the car's.
    power: Vec<Option<f64>>,
    view: SharedCanvas,
    segments: u64,
    last_t_ns: i64,
}

impl RoadSink {
    /// The panel for `groups` with `rig`, drawing into `view`; None
    /// without a `vehicle_speed` channel or a corner with wheel and body
    /// accelerations.
    pub fn new(
        rig: &Rig,
        groups: &[ChannelGroup],
        view: SharedCanvas,
    ) -> Result<Option<RoadSink>, RoadError> {
        let Some((speed, corners)) = plans(rig, groups)? else {
            return Ok(None);
        };
        let (columns, setups): (Vec<Columns>, Vec<CornerSetup>) = corners.into_iter().unzip();
        Ok(Some(RoadSink {
            leaves: setups.iter().map(|s| leaf(&s.name)).collect(),
            labels: setups.iter().map(|s| corner_label(&s.name)).collect(),
            power: vec![None; setups.len()],
            stream: RoadStream::new(setups, Settings::default()),
            speed,
            corners: columns,
            view,
            segments: 0,
            last_t_ns: 0,
        }))
    }

    fn show(&mut self, updates: Vec<Update>) {
        let mut latest = None;
        for u in updates {
            match u {
                Update::Segment(s) => self.show_segment(&s),
                Update::Power(p) => {
                    self.view
                        .log_road_power(&self.leaves[p.corner], p.t_ns, p.mean_power_w);
                    self.power[p.corner] = Some(p.mean_power_w);
                    latest = Some(latest.map_or(p.t_ns, |t: i64| t.max(p.t_ns)));
                }
            }
        }
        // The car's: once every corner with a power channel has one.
        let with_power: Vec<bool> = (self.stream.corners().iter())
            .map(|c| c.electrical.is_some())
            .collect();
        let known: Vec<f64> = (self.power.iter().zip(&with_power))
            .filter(|(_, w)| **w)
            .filter_map(|(p, _)| *p)
            .collect();
        let wanted = with_power.iter().filter(|w| **w).count();
        if let Some(t) = latest
            && wanted > 1
            && known.len() == wanted
        {
            self.view
                .log_road_power("car", t, known.iter().sum::<f64>());
        }
    }

    fn show_segment(&mut self, s: &LiveSegment) {
        self.segments += 1;
        let seg = &s.segment;
        let label = &self.labels[s.corner];
        let span = format!("{:.0}-{:.0} m", seg.from_m, seg.to_m);
        let how = match s.closed {
            Closed::Distance | Closed::End => String::new(),
            Closed::TimeWindow => format!(
                " (a time window of {} s: slower than the segment's length allows)",
                sig((s.t_to_ns - s.t_from_ns) as f64 * 1e-9, 3)
            ),
            Closed::JoinedTail => " (the last stretch joined, as the report joins it)".into(),
        };
        let text = match (&seg.class, seg.gd_n0_m3, &s.flaw) {
            (Some(class), Some(gd), _) => {
                let index = RoadClass::ALL
                    .iter()
                    .position(|c| c.letter() == class)
                    .map_or(0.0, |i| (i + 1) as f64);
                self.view
                    .log_road_class(&self.leaves[s.corner], s.t_from_ns, s.t_to_ns, index);
                format!(
                    "{label} {span}: class {class}, G_d(n0) {} m^3 at {} km/h{how}",
                    sig(gd, 2),
                    sig(seg.speed_kmh, 3)
                )
            }
            (_, _, Some(flaw)) => {
                let text = format!("{label} {span}: no class: {flaw}{how}");
                self.view.log_note(s.t_to_ns, true, text.clone());
                text
            }
            _ => format!(
                "{label} {span}: no class at {} km/h (too short or too slow for an octave \
                 band within 0.011-2.83 cycles/m){how}",
                sig(seg.speed_kmh, 3)
            ),
        };
        self.view.log_road_note(s.t_to_ns, text);
    }
}

impl Sink for RoadSink {
    type Error = Infallible;

    fn write_block(&mut self, block: &SampleBlock) -> Result<(), Infallible> {
        let rows = block.rows();
        if rows == 0 {
            return Ok(());
        }
        self.last_t_ns = self.last_t_ns.max(block.t_source_ns[rows - 1]);
        if block.group == self.speed.group {
            let s = &self.speed;
            let v: Vec<f64> = (block.column(s.column, s.channels))
                .map(|x| x * s.to_m_per_s)
                .collect();
            self.stream.push_speed(&s.name, &block.t_source_ns, &v);
            let finite: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
            if !finite.is_empty() {
                let mean = finite.iter().sum::<f64>() / finite.len() as f64;
                self.view
                    .log_road_speed(block.t_source_ns[rows - 1], mean * 3.6);
            }
        }
        let mut updates = Vec::new();
        for i in 0..self.corners.len() {
            let c = &self.corners[i];
            if c.group != block.group {
                continue;
            }
            let wheel: Vec<f64> = block.column(c.wheel, c.channels).collect();
            let body: Vec<f64> = block.column(c.body, c.channels).collect();
            let electrical: Option<Vec<f64>> =
                c.electrical.map(|e| block.column(e, c.channels).collect());
            updates.extend(self.stream.push_corner(
                i,
                &CornerBlock {
                    first_seq: block.first_seq,
                    t_ns: &block.t_source_ns,
                    wheel: &wheel,
                    body: &body,
                    electrical: electrical.as_deref(),
                },
            ));
        }
        // One car's power per block, once every corner's is in.
        self.show(updates);
        Ok(())
    }

    fn write_event(&mut self, _event: &Event) -> Result<(), Infallible> {
        Ok(())
    }

    /// The last segments, and per corner a line of its whole drive and of
    /// what the panel missed.
    fn finish(mut self: Box<Self>) -> Result<String, Infallible> {
        let updates = self.stream.finish();
        self.show(updates);
        let mut lines = Vec::new();
        for i in 0..self.leaves.len() {
            let Some(t) = self.stream.totals(i) else {
                continue;
            };
            let mut line = format!(
                "{}: {:.0} m, {} samples",
                self.labels[i], t.distance_m, t.samples
            );
            if let Some(p) = t.mean_power_w {
                line += &format!(", mean power {} W", sig(p, 3));
            }
            if let Some(e) = t.energy_j_per_km {
                line += &format!(", {} J/km", sig(e, 3));
            }
            let lost = [
                (t.rows_missed, "rows not shown"),
                (t.non_finite, "non-finite samples"),
                (t.speed_held, "samples past the last speed (held)"),
                (t.without_speed, "samples without any speed (dropped)"),
            ];
            for (n, what) in lost.into_iter().filter(|(n, _)| *n > 0) {
                line += &format!(", {n} {what}");
            }
            self.view.log_road_note(self.last_t_ns, line.clone());
            lines.push(line);
        }
        if self.stream.speed_rejected > 0 {
            let why = self
                .stream
                .first_speed_rejection
                .clone()
                .unwrap_or_default();
            let line = format!(
                "{} speed samples left out (not a finite, non-negative number; first: {why})",
                self.stream.speed_rejected
            );
            self.view.log_note(self.last_t_ns, true, line.clone());
            lines.push(line);
        }
        Ok(format!(
            "road panel: {} segments; {}",
            self.segments,
            lines.join("; ")
        ))
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn corners_are_named_as_people_say_them() {
        let names = ["fl", "fr", "rl", "rr", "front", "rear", "", "x1"].map(super::corner_label);
        assert_eq!(
            names,
            [
                "front left",
                "front right",
                "rear left",
                "rear right",
                "front",
                "rear",
                "corner",
                "x1"
            ]
        );
    }
}
