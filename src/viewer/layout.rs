//! Where things go in the viewer: entity paths, series names with units,
//! colours, and the default blueprint (one time-series panel per quantity
//! family, the spectra, the parameters, the events log and a channel
//! table). The plan is a plain value computed from the channel groups; only
//! [`blueprint`] touches the rerun API, and only to describe views.
//!
//! Entity tree:
//! - `signals/<channel>`: measured traces (`Scalars`, named `<channel> [unit]`)
//! - `model/<channel>`, `residual/<channel>`: overlays, in the panel of the
//!   trace they overlay
//! - `derived/<name>`: power, energy, relative velocity
//! - `spectra/<channel>/{lines,labels}`: rolling amplitude spectra, drawn
//!   as plots against frequency (see `plot`)
//! - `frf/<channel>/{lines,labels}`: H1 estimates from the base input,
//!   with the model's FRF and the coherence (see `frfplot`)
//!   and the stepped-sine points measured so far (`.../<part>/steps`)
//! - `loops/<part>/axes/{lines,labels}`, `loops/<part>/steps/<n>`: damper
//!   loops (force against relative displacement and velocity) per step
//! - `params/<key>/{value,lo,hi,start,truth}`: parameter estimates with
//!   their band, where the fit started and (the demo) the truth
//! - `events`: drops, gaps, parse errors, reconnects, notes, and the value
//!   labels of DBC channels (`labels/<channel>`) as they change (`TextLog`)
//! - `about`: the channel table (static `TextDocument`)
//! - `road/{speed,class/<corner>,power/<corner>,segments}`: the live road
//!   panel of a road test (`pipeline::road`): speed in km/h, the ISO 8608
//!   class per segment (A = 1 .. H = 8), the power per corner and `car`,
//!   and a line per segment

use super::derived::DerivedChannel;
use crate::recording::{ChannelGroup, ChannelInfo};
use rerun::blueprint::{
    Blueprint, ContainerLike, Grid, Horizontal, Spatial2DView, Tabs, TextDocumentView, TextLogView,
    TimeSeriesView, Vertical,
};
use rerun::{EntityPath, EntityPathPart};

/// Hues of the measured traces (matplotlib's tab10), each drawn at
/// [`MEASURED_LUMINANCE`] so it reads on both of Rerun's backgrounds
/// ([`readable`]).
pub const PALETTE: [[u8; 3]; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];
/// Where a live fit started: grey.
pub const START_COLOR: [u8; 3] = [118, 118, 118];
/// The truth (the demo knows it): teal, apart from the parameters' hues.
pub const TRUTH_COLOR: [u8; 3] = [0, 140, 140];

/// The backgrounds a line and its legend entry must stand out from: the
/// web viewer's light theme (white, as measured on its screenshots) and
/// the lightest grey of the dark theme's panels (re_ui gray 200,
/// #1c2123). Against both, a contrast of 3:1 (WCAG's for graphics and
/// large text) needs a relative luminance from about 0.14 to 0.30.
pub const BACKGROUNDS: [[u8; 3]; 2] = [[255, 255, 255], [0x1c, 0x21, 0x23]];
/// Relative luminance of a measured trace, its model (lighter) and its
/// residual (darker): distinct from each other, and each at 3:1 or more
/// against both [`BACKGROUNDS`]. (The model was the trace mixed half with
/// white, which on the light theme left "model" a faint orange.)
pub const MEASURED_LUMINANCE: f64 = 0.21;
pub const MODEL_LUMINANCE: f64 = 0.29;
pub const RESIDUAL_LUMINANCE: f64 = 0.15;

/// WCAG 2 relative luminance of an sRGB colour (0 black, 1 white).
pub fn luminance(c: [u8; 3]) -> f64 {
    let lin = |v: u8| {
        let v = f64::from(v) / 255.0;
        if v <= 0.04045 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    };
    0.2126 * lin(c[0]) + 0.7152 * lin(c[1]) + 0.0722 * lin(c[2])
}

/// WCAG 2 contrast ratio of two colours (1 to 21).
pub fn contrast(a: [u8; 3], b: [u8; 3]) -> f64 {
    let (la, lb) = (luminance(a), luminance(b));
    (la.max(lb) + 0.05) / (la.min(lb) + 0.05)
}

/// `color` mixed with white (to lighten) or black (to darken) until its
/// relative luminance is `target`: the same hue at another lightness.
pub fn at_luminance(color: [u8; 3], target: f64) -> [u8; 3] {
    let lighten = luminance(color) < target;
    let mix = |amount: f64| {
        if lighten {
            lighter(color, amount)
        } else {
            darker(color, amount)
        }
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        let too_far = if lighten {
            luminance(mix(mid)) > target
        } else {
            luminance(mix(mid)) < target
        };
        if too_far {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    mix(lo)
}

/// A palette hue as a measured trace (or a parameter's estimate) draws it.
pub fn readable(color: [u8; 3]) -> [u8; 3] {
    at_luminance(color, MEASURED_LUMINANCE)
}

/// `color` mixed with white by `amount` (0: itself, 1: white).
pub fn lighter(color: [u8; 3], amount: f64) -> [u8; 3] {
    color.map(|c| (f64::from(c) + (255.0 - f64::from(c)) * amount).round() as u8)
}

/// `color` mixed with black by `amount`.
pub fn darker(color: [u8; 3], amount: f64) -> [u8; 3] {
    color.map(|c| (f64::from(c) * (1.0 - amount)).round() as u8)
}

/// A channel's model overlay: its own hue, lighter (each channel keeps
/// its colour family: measured, model, residual).
pub fn model_color(measured: [u8; 3]) -> [u8; 3] {
    at_luminance(measured, MODEL_LUMINANCE)
}

/// A channel's residual: its own hue, darker.
pub fn residual_color(measured: [u8; 3]) -> [u8; 3] {
    at_luminance(measured, RESIDUAL_LUMINANCE)
}

/// How far a parameter's band is drawn from its value: at most the
/// value's own size (see `ViewerHandle::log_parameter`); the view's
/// title says so.
pub const BAND_REACH: f64 = 1.0;

/// A parameter's band `lo..hi` as drawn: within [`BAND_REACH`] times
/// `|value|` of `value` (a non-finite value leaves it as it is).
pub fn drawn_band(value: f64, lo: f64, hi: f64) -> (f64, f64) {
    if !value.is_finite() {
        return (lo, hi);
    }
    let reach = BAND_REACH * value.abs();
    (lo.max(value - reach), hi.min(value + reach))
}

/// The quantity family a quantity is plotted with.
pub fn family(quantity: &str) -> String {
    for f in ["displacement", "velocity", "acceleration"] {
        if quantity.contains(f) {
            return f.to_string();
        }
    }
    quantity.to_string()
}

/// Panel order: mechanics first, then electrics; other quantities after.
const FAMILY_ORDER: [&str; 8] = [
    "displacement",
    "velocity",
    "acceleration",
    "force",
    "voltage",
    "current",
    "power",
    "energy",
];

/// One plotted channel (measured or derived).
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// Leaf name, unique over the recording.
    pub leaf: String,
    pub path: EntityPath,
    pub family: String,
    pub unit: String,
    pub color: [u8; 3],
    pub description: String,
}

impl Trace {
    /// The series name shown in the legend: `<leaf> [unit]`.
    pub fn label(&self) -> String {
        format!("{} [{}]", self.leaf, self.unit)
    }
}

/// A path under `root` with one leaf, escaped as rerun needs.
pub fn path(root: &str, leaf: &str) -> EntityPath {
    EntityPath::new(vec![EntityPathPart::new(root), EntityPathPart::new(leaf)])
}

pub fn model_path(leaf: &str) -> EntityPath {
    path("model", leaf)
}

pub fn residual_path(leaf: &str) -> EntityPath {
    path("residual", leaf)
}

pub fn spectrum_path(leaf: &str) -> EntityPath {
    path("spectra", leaf)
}

/// `frf/<channel>/<part>`: the H1 estimate from the base input to that
/// channel, drawn as plots (`.../lines`, `.../labels`) of its magnitude,
/// phase and coherence.
pub fn frf_path(leaf: &str, part: &str) -> EntityPath {
    EntityPath::new(vec![
        EntityPathPart::new("frf"),
        EntityPathPart::new(leaf),
        EntityPathPart::new(part),
    ])
}

/// `loops/<part>/<what>`: a Loops panel's axes (`what` "axes").
pub fn loops_path(part: &str, what: &str) -> EntityPath {
    EntityPath::new(vec![
        EntityPathPart::new("loops"),
        EntityPathPart::new(part),
        EntityPathPart::new(what),
    ])
}

/// `loops/<part>/steps/<n>`: step `n`'s loop (zero-padded, so the
/// entities sort by step).
pub fn loop_step_path(part: &str, step: usize) -> EntityPath {
    EntityPath::new(vec![
        EntityPathPart::new("loops"),
        EntityPathPart::new(part),
        EntityPathPart::new("steps"),
        EntityPathPart::new(format!("{step:03}")),
    ])
}

/// `params/<key>/<part>`; a corner's key `front/bl_tm` is a path of its
/// own (`params/front/bl_tm/<part>`).
pub fn param_path(key: &str, part: &str) -> EntityPath {
    let parts = std::iter::once("params")
        .chain(key.split('/'))
        .chain(std::iter::once(part));
    EntityPath::new(parts.map(EntityPathPart::new).collect())
}

/// `road/<part>` or `road/<part>/<corner>`: the live road panel.
pub fn road_path(part: &str, corner: Option<&str>) -> EntityPath {
    let parts = ["road", part].into_iter().chain(corner);
    EntityPath::new(parts.map(EntityPathPart::new).collect())
}

pub const EVENTS_PATH: &str = "events";
pub const ABOUT_PATH: &str = "about";
/// The timeline every sample is on: source time, as a duration.
pub const TIME: &str = "time";

/// Every trace of the recording, in group order.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    /// Per group, per channel.
    pub signals: Vec<Vec<Trace>>,
    /// Per group, per derived channel.
    pub derived: Vec<Vec<Trace>>,
    /// Parameters a live fit will estimate (one panel each), if any.
    pub params: Vec<String>,
    /// The view's name, e.g. "rigscope demo".
    pub title: String,
    /// Measured channels with an FRF estimate (one tab each).
    pub frf_channels: Vec<String>,
    pub show_events: bool,
    pub show_spectra: bool,
    /// Whether damper loops will be drawn (a Loops tab).
    pub show_loops: bool,
    /// Length of the spectra's window, s (for their titles).
    pub spectrum_window_s: f64,
    /// The corners of the live road panel (none: no Road tab).
    pub road_corners: Vec<String>,
}

impl Layout {
    pub fn new(groups: &[ChannelGroup], derived: &[Vec<DerivedChannel>]) -> Self {
        let mut seen = std::collections::HashMap::<&str, usize>::new();
        for g in groups {
            for c in &g.channels {
                *seen.entry(c.name.as_str()).or_default() += 1;
            }
        }
        let mut color = 0usize;
        let mut next_color = || {
            color += 1;
            readable(PALETTE[(color - 1) % PALETTE.len()])
        };
        let signals = groups
            .iter()
            .map(|g| {
                g.channels
                    .iter()
                    .map(|c| {
                        // A name used by several groups gets its group's name.
                        let leaf = if seen[c.name.as_str()] > 1 {
                            format!("{}.{}", g.name, c.name)
                        } else {
                            c.name.clone()
                        };
                        signal_trace(leaf, c, next_color())
                    })
                    .collect()
            })
            .collect();
        let derived = derived
            .iter()
            .map(|d| {
                d.iter()
                    .map(|d| Trace {
                        leaf: d.name.clone(),
                        path: path("derived", &d.name),
                        family: family(d.quantity),
                        unit: d.unit.to_string(),
                        color: next_color(),
                        description: describe(&d.kind),
                    })
                    .collect()
            })
            .collect();
        Layout {
            signals,
            derived,
            params: Vec::new(),
            title: "rigscope live view".to_string(),
            frf_channels: Vec::new(),
            show_events: true,
            show_spectra: true,
            show_loops: false,
            spectrum_window_s: 4.0,
            road_corners: Vec::new(),
        }
    }

    /// Quantity families present, in panel order.
    pub fn families(&self) -> Vec<String> {
        let mut present: Vec<String> = Vec::new();
        for t in self.signals.iter().chain(&self.derived).flatten() {
            if !present.contains(&t.family) {
                present.push(t.family.clone());
            }
        }
        let rank = |f: &String| {
            FAMILY_ORDER
                .iter()
                .position(|o| o == f)
                .unwrap_or(FAMILY_ORDER.len())
        };
        present.sort_by_key(|f| rank(f));
        present
    }

    /// The trace of measured channel `leaf`, if any.
    pub fn signal(&self, leaf: &str) -> Option<&Trace> {
        self.signals.iter().flatten().find(|t| t.leaf == leaf)
    }

    /// The entity paths of one family's panel: its traces, and the model
    /// and residual of each measured one.
    pub fn panel_contents(&self, family: &str) -> Vec<String> {
        let mut out = Vec::new();
        for t in self.signals.iter().flatten().filter(|t| t.family == family) {
            out.push(t.path.to_string());
            out.push(model_path(&t.leaf).to_string());
            out.push(residual_path(&t.leaf).to_string());
        }
        for t in self.derived.iter().flatten().filter(|t| t.family == family) {
            out.push(t.path.to_string());
        }
        out
    }

    /// The time-series panels, (title, contents) in panel order: each
    /// channel the model overlays gets a panel of its own (measured, model,
    /// residual: three legend entries that fit), the other traces one
    /// panel per quantity family.
    pub fn panels(&self) -> Vec<(String, Vec<String>)> {
        let mut out = Vec::new();
        for f in self.families() {
            let (own, shared): (Vec<&Trace>, Vec<&Trace>) = self
                .signals
                .iter()
                .flatten()
                .filter(|t| t.family == f)
                .partition(|t| self.frf_channels.contains(&t.leaf));
            for t in own {
                let contents = vec![
                    t.path.to_string(),
                    model_path(&t.leaf).to_string(),
                    residual_path(&t.leaf).to_string(),
                ];
                out.push((
                    format!("{}: measured, model, residual", t.label()),
                    contents,
                ));
            }
            let mut contents: Vec<String> = shared.iter().map(|t| t.path.to_string()).collect();
            for t in self.derived.iter().flatten().filter(|t| t.family == f) {
                contents.push(t.path.to_string());
            }
            if !contents.is_empty() {
                out.push((f, contents));
            }
        }
        out
    }

    /// The static channel table, as markdown.
    pub fn about_markdown(&self, groups: &[ChannelGroup]) -> String {
        let mut s = format!(
            "# {}\n\nTime axis `time`: the source's own timestamps (duration since its zero).\n\n\
             | entity | unit | quantity | description |\n|---|---|---|---|\n",
            self.title
        );
        for (g, traces) in groups.iter().zip(&self.signals) {
            for (c, t) in g.channels.iter().zip(traces) {
                s += &format!(
                    "| `{}` | {} | {} | {} |\n",
                    t.path, t.unit, c.quantity, t.description
                );
            }
        }
        for t in self.derived.iter().flatten() {
            s += &format!(
                "| `{}` | {} | {} | {} |\n",
                t.path, t.unit, t.family, t.description
            );
        }
        s
    }
}

fn signal_trace(leaf: String, c: &ChannelInfo, color: [u8; 3]) -> Trace {
    let description = if c.description.is_empty() {
        format!("group channel `{}`", c.name)
    } else {
        c.description.clone()
    };
    Trace {
        path: path("signals", &leaf),
        leaf,
        family: family(&c.quantity),
        unit: c.unit.clone(),
        color,
        description,
    }
}

fn describe(kind: &super::derived::DerivedKind) -> String {
    use super::derived::DerivedKind::*;
    match kind {
        Power { load_ohm, .. } => format!("u^2/R with R = {load_ohm} ohm"),
        Energy { load_ohm, .. } => format!("running integral of u^2/R, R = {load_ohm} ohm"),
        Velocity { .. } => "backward difference of the displacement".to_string(),
        VelocityOfDifference { .. } => "backward difference of top - base displacement".to_string(),
    }
}

/// The tabs under the plots against frequency: one per fitted parameter
/// (their scales differ by orders of magnitude), then the events log and
/// the channel table. As tabs they take no room until asked for: stacked
/// as panels of their own, an events log with nothing in it and a
/// channel table too short to show a row took a fifth of the column.
fn side_tabs(layout: &Layout) -> Vec<ContainerLike> {
    let mut tabs: Vec<ContainerLike> = layout
        .params
        .iter()
        .map(|k| {
            let path = param_path(k, "value");
            let parent = path.parent().map_or(path.to_string(), |p| p.to_string());
            TimeSeriesView::new(format!(
                "{k}: estimate, 95 % band (drawn within ±{:.0} %), start",
                BAND_REACH * 100.0
            ))
            .with_contents([format!("{parent}/**")])
            .into()
        })
        .collect();
    if layout.show_events {
        tabs.push(
            TextLogView::new("events")
                .with_contents([EVENTS_PATH, "labels/**"])
                .into(),
        );
    }
    tabs.push(
        TextDocumentView::new("channels")
            .with_contents([ABOUT_PATH])
            .into(),
    );
    tabs
}

/// The Road tab of a road test with a `vehicle_speed` channel (see
/// `pipeline::road`): the speed, the class per corner and segment, the
/// power per corner and for the car, and the segment log.
fn road_tab(layout: &Layout) -> Option<ContainerLike> {
    if layout.road_corners.is_empty() {
        return None;
    }
    let view = |title: &str, part: &str| -> ContainerLike {
        TimeSeriesView::new(title)
            .with_contents([format!("{}/**", road_path(part, None))])
            .into()
    };
    Some(
        Vertical::new([
            view("speed, km/h", "speed"),
            view(
                "ISO 8608 road class per corner and segment (A = 1 ... H = 8)",
                "class",
            ),
            view(
                "power per corner and car, W (mean of the last second)",
                "power",
            ),
            TextLogView::new("road segments")
                .with_contents([road_path("segments", None).to_string()])
                .into(),
        ])
        .with_row_shares([1.0, 1.3, 1.3, 1.6])
        .with_name("Road")
        .into(),
    )
}

/// The plots against frequency: a spectrum per measured channel, an FRF
/// per channel the overlay estimates one for (none for the input itself);
/// first, on a road test, the Road tab.
fn frequency_tabs(layout: &Layout) -> Vec<ContainerLike> {
    let mut tabs: Vec<ContainerLike> = road_tab(layout).into_iter().collect();
    for leaf in &layout.frf_channels {
        let Some(t) = layout.signal(leaf) else {
            continue;
        };
        let name = |what: &str| {
            format!(
                "FRF {}: {what} (H1 drawn where coherence >= {} and input within 20 dB of its peak)",
                t.label(),
                super::frfplot::MIN_COHERENCE
            )
        };
        let view = |part: &str, title: String| -> ContainerLike {
            Spatial2DView::new(title)
                .with_contents([format!("{}/**", frf_path(&t.leaf, part))])
                .into()
        };
        tabs.push(
            Vertical::new([
                view("magnitude", name("|H1| and model, dB")),
                view("phase", format!("FRF {}: phase, degrees", t.label())),
                view(
                    "coherence",
                    format!("FRF {}: coherence (threshold in red)", t.label()),
                ),
            ])
            .with_row_shares([2.0, 1.4, 1.4])
            .with_name(format!("FRF {}", t.label()))
            .into(),
        );
    }
    if layout.show_spectra {
        for t in layout.signals.iter().flatten() {
            tabs.push(
                Spatial2DView::new(format!(
                    "spectrum {}: amplitude, dB, last {} s",
                    t.label(),
                    layout.spectrum_window_s
                ))
                .with_contents([format!("{}/**", spectrum_path(&t.leaf))])
                .into(),
            );
        }
    }
    tabs
}

/// The Loops tab when damper loops will be drawn: force against relative
/// displacement beside force against relative velocity, one loop per
/// stepped-sine step (the axes are drawn with the loops, with their
/// units; see `loopplot`).
fn loops_tab(layout: &Layout) -> Option<ContainerLike> {
    if !layout.show_loops {
        return None;
    }
    let view = |part: &str, title: &str| -> ContainerLike {
        Spatial2DView::new(title)
            .with_contents([format!("loops/{part}/**")])
            .into()
    };
    Some(
        Horizontal::new([
            view(
                "force_displacement",
                "damper loops: force, N, against relative displacement, mm",
            ),
            view(
                "force_velocity",
                "damper loops: force, N, against relative velocity, m/s",
            ),
        ])
        .with_name("Loops")
        .into(),
    )
}

/// The default blueprint: time series on the left (see [`Layout::panels`]),
/// FRFs and spectra / parameters / events / channel table on the right,
/// each only when it will have something to show.
pub fn blueprint(layout: &Layout) -> Blueprint {
    let series: Vec<ContainerLike> = layout
        .panels()
        .into_iter()
        .map(|(title, contents)| TimeSeriesView::new(title).with_contents(contents).into())
        .collect();
    let mut right: Vec<ContainerLike> = Vec::new();
    let mut shares = Vec::new();
    let mut tabs = frequency_tabs(layout);
    if let Some(loops) = loops_tab(layout) {
        // After the FRF tabs, before the spectra.
        let frf = layout
            .frf_channels
            .iter()
            .filter(|c| layout.signal(c).is_some());
        tabs.insert(frf.count(), loops);
    }
    if !tabs.is_empty() {
        // The plots against frequency need the height: each FRF tab
        // stacks three of them, and their labels are drawn at a fixed
        // size, so a short view makes them overlap.
        right.push(Tabs::new(tabs).into());
        shares.push(6.5);
    }
    right.push(Tabs::new(side_tabs(layout)).into());
    shares.push(4.0);
    let right = Vertical::new(right).with_row_shares(shares);
    // Many panels stacked would each be too short for its legend: two
    // columns then.
    let left: ContainerLike = if series.len() > 4 {
        Grid::new(series).with_grid_columns(2).into()
    } else {
        Vertical::new(series).into()
    };
    // The plots matter more than the side panels: start those collapsed.
    let collapsed = rerun::blueprint::components::PanelState::Collapsed;
    Blueprint::new(Horizontal::new([left, right.into()]).with_column_shares([3.0, 2.0]))
        .with_auto_views(false)
        .with_time_panel(rerun::blueprint::TimePanel::new().with_timeline(TIME))
        .with_blueprint_panel(rerun::blueprint::BlueprintPanel::from_state(collapsed))
        .with_selection_panel(rerun::blueprint::SelectionPanel::from_state(collapsed))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::viewer::derived;

    fn groups() -> Vec<ChannelGroup> {
        vec![
            ChannelGroup {
                name: "daq".into(),
                channels: vec![
                    ChannelInfo::new("zb", "base_displacement", "m"),
                    ChannelInfo::new("u", "voltage", "V"),
                ],
            },
            ChannelGroup {
                name: "imu".into(),
                channels: vec![
                    ChannelInfo::new("a", "top_acceleration", "m/s^2"),
                    ChannelInfo::new("u", "voltage", "V"),
                ],
            },
        ]
    }

    #[test]
    fn duplicate_names_get_their_group_and_families_are_ordered() {
        let g = groups();
        let loads = std::collections::HashMap::from([("u".to_string(), 10.0)]);
        let d: Vec<_> = g.iter().map(|g| derived::plan(g, &loads)).collect();
        let l = Layout::new(&g, &d);
        assert_eq!(l.signals[0][1].leaf, "daq.u");
        assert_eq!(l.signals[1][0].path.to_string(), "/signals/a");
        assert_eq!(l.signals[1][0].label(), "a [m/s^2]");
        assert_eq!(
            l.families(),
            vec!["displacement", "acceleration", "voltage", "power", "energy"]
        );
        let voltage = l.panel_contents("voltage");
        assert!(voltage.contains(&"/model/daq.u".to_string()), "{voltage:?}");
        assert!(voltage.contains(&"/residual/imu.u".to_string()));
        assert!(!voltage.iter().any(|p| p.contains("/signals/a")));
    }

    #[test]
    fn overlaid_channels_get_a_panel_each_and_colours_stay_in_their_family() {
        let g = groups();
        let loads = std::collections::HashMap::from([("u".to_string(), 10.0)]);
        let d: Vec<_> = g.iter().map(|g| derived::plan(g, &loads)).collect();
        let mut l = Layout::new(&g, &d);
        l.frf_channels = vec!["a".into()];
        let panels = l.panels();
        let titles: Vec<&str> = panels.iter().map(|p| p.0.as_str()).collect();
        assert_eq!(
            titles,
            vec![
                "displacement",
                "a [m/s^2]: measured, model, residual",
                "voltage",
                "power",
                "energy"
            ]
        );
        assert_eq!(panels[1].1, vec!["/signals/a", "/model/a", "/residual/a"]);
        // Each channel's measured, model and residual share its hue and
        // differ from each other; no two channels share a model colour.
        let models: Vec<[u8; 3]> = l
            .signals
            .iter()
            .flatten()
            .map(|t| model_color(t.color))
            .collect();
        for (i, a) in models.iter().enumerate() {
            assert!(!models[i + 1..].contains(a), "{models:?}");
        }
        let c = l.signals[1][0].color;
        assert_ne!(model_color(c), c);
        assert_ne!(residual_color(c), c);
        assert_eq!(lighter([0, 100, 200], 0.5), [128, 178, 228]);
    }

    #[test]
    fn every_trace_colour_reads_on_both_backgrounds_and_the_three_stay_apart() {
        // WCAG's own examples: black on white is 21:1, a colour on itself 1:1.
        assert!((contrast([0, 0, 0], [255, 255, 255]) - 21.0).abs() < 1e-9);
        assert_eq!(contrast([9, 99, 199], [9, 99, 199]), 1.0);
        for hue in PALETTE {
            let measured = readable(hue);
            let trio = [
                ("measured", measured),
                ("model", model_color(measured)),
                ("residual", residual_color(measured)),
            ];
            for (what, c) in trio {
                for bg in BACKGROUNDS {
                    let r = contrast(c, bg);
                    assert!(r >= 3.0, "{hue:?} {what} {c:?} on {bg:?}: {r:.2}");
                }
            }
            // Lighter model, darker residual: told apart by lightness.
            assert!(contrast(trio[1].1, measured) >= 1.25, "{hue:?}");
            assert!(contrast(measured, trio[2].1) >= 1.25, "{hue:?}");
        }
        for c in [START_COLOR, TRUTH_COLOR] {
            for bg in BACKGROUNDS {
                assert!(contrast(c, bg) >= 3.0, "{c:?} on {bg:?}");
            }
        }
    }

    #[test]
    fn bands_are_drawn_within_the_value_and_tight_ones_untouched() {
        assert_eq!(drawn_band(2.0, -100.0, 50.0), (0.0, 4.0));
        assert_eq!(drawn_band(-2.0, -100.0, 50.0), (-4.0, 0.0));
        assert_eq!(drawn_band(2.0, 1.9, 2.1), (1.9, 2.1));
        let (lo, hi) = drawn_band(f64::NAN, 1.0, 3.0);
        assert_eq!((lo, hi), (1.0, 3.0));
    }

    #[test]
    fn side_panels_are_tabs_after_the_parameters() {
        let g = groups();
        let mut l = Layout::new(&g, &[vec![], vec![]]);
        l.params = vec!["k1_n_per_m".into()];
        let tabs = side_tabs(&l);
        assert_eq!(tabs.len(), 3, "k1, events, channels");
        l.show_events = false;
        assert_eq!(side_tabs(&l).len(), 2, "k1, channels");
    }

    #[test]
    fn a_loops_tab_only_where_loops_will_be_drawn() {
        let g = groups();
        let mut l = Layout::new(&g, &[vec![], vec![]]);
        assert!(loops_tab(&l).is_none());
        l.show_loops = true;
        assert!(loops_tab(&l).is_some());
        assert_eq!(
            loop_step_path("force_velocity", 7).to_string(),
            "/loops/force_velocity/steps/007"
        );
    }

    #[test]
    fn odd_channel_names_are_escaped_in_paths() {
        let p = path("signals", "top accel/x");
        assert_eq!(p.len(), 2);
        assert_eq!(
            p.last().map(|l| l.unescaped_str().to_string()),
            Some("top accel/x".to_string())
        );
    }
}
