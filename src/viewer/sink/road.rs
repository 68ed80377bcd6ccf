//! What [`ViewerHandle`] draws for the live road panel
//! (`pipeline::road`): the speed, each corner's class per segment, the
//! power per corner and for the car (`road/...`, see `layout`), and the
//! segment log; and their series' names and colours, sent once at the
//! start. Through the view's queue like every other drawing (dropped and
//! counted for a viewer, waited for by a saved view).

use super::*;

impl ViewerHandle {
    /// The road panel's series styles: the speed, and per corner (and the
    /// car) its class and power, in the palette's order.
    pub(super) fn send_road_styles(&self) {
        let corners = &self.layout.road_corners;
        if corners.is_empty() {
            return;
        }
        let style = |path, name: String, color, width| {
            self.push(Command::Style {
                path,
                name,
                color,
                width,
            });
        };
        let hue = |i: usize| layout::readable(layout::PALETTE[i % layout::PALETTE.len()]);
        style(
            layout::road_path("speed", None),
            "speed [km/h]".into(),
            hue(0),
            2.0,
        );
        let with_car = corners.iter().map(String::as_str).chain(["car"]);
        for (i, c) in with_car.enumerate() {
            if c != "car" {
                style(
                    layout::road_path("class", Some(c)),
                    format!("{c} class (A = 1 .. H = 8)"),
                    hue(i + 1),
                    2.5,
                );
            }
            if c != "car" || corners.len() > 1 {
                style(
                    layout::road_path("power", Some(c)),
                    format!("{c} power [W]"),
                    hue(i + 1),
                    if c == "car" { 2.5 } else { 1.5 },
                );
            }
        }
    }

    fn send_road(&self, path: rerun::EntityPath, t_ns: Vec<i64>, values: Vec<f64>) {
        let n = values.len() as u64;
        if !self.push(Command::Columns { path, t_ns, values }) {
            self.dropped.fetch_add(n, Ordering::Relaxed);
        }
    }

    /// The vehicle speed (km/h) at source time `t_ns`: `road/speed`.
    pub fn log_road_speed(&self, t_ns: i64, speed_kmh: f64) {
        self.send_road(
            layout::road_path("speed", None),
            vec![t_ns],
            vec![speed_kmh],
        );
    }

    /// A corner's class index over one segment, drawn at its first and
    /// last sample (a step per segment): `road/class/<corner>`.
    pub fn log_road_class(&self, corner: &str, t_from_ns: i64, t_to_ns: i64, class_index: f64) {
        self.send_road(
            layout::road_path("class", Some(corner)),
            vec![t_from_ns, t_to_ns],
            vec![class_index; 2],
        );
    }

    /// A corner's (or the car's) mean power over the last second:
    /// `road/power/<corner>`.
    pub fn log_road_power(&self, corner: &str, t_ns: i64, power_w: f64) {
        self.send_road(
            layout::road_path("power", Some(corner)),
            vec![t_ns],
            vec![power_w],
        );
    }

    /// A line of the segment log, `road/segments`.
    pub fn log_road_note(&self, t_ns: i64, text: String) {
        let path = layout::road_path("segments", None);
        if !self.push(Command::Label { path, t_ns, text }) {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}
