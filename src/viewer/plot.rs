//! Line plots against frequency, drawn as 2D line strips with their own
//! axes, for the FRF and spectrum panels. Rerun 0.36 has no plot of `y`
//! against anything but a timeline (its time-series view) and draws bar
//! charts only on a linear scale, so a frequency plot is drawn here: each
//! panel a frame with grid lines and tick labels, series as polylines,
//! masked points left out (the line breaks there), values outside the
//! panel's range clamped to its edge. The worker logs a [`Drawing`] at a
//! point of the `time` timeline, so the view shows the latest estimate at
//! the time cursor.
//!
//! Pure geometry: numbers in, strips and labels out; it must not call rerun.
//! Coordinates are Rerun's 2D ones (y grows downwards): a panel's top edge
//! is its highest value.

/// Width of the plotting area, in the drawing's units.
pub const WIDTH: f32 = 1000.0;
/// Room left of the plots for the value labels.
const LEFT_MARGIN: f32 = 110.0;
/// Gap between panels (room for the next panel's title).
const GAP: f32 = 40.0;
/// Height of a legend row (see [`Plot::legend_row`]).
const LEGEND_BAND: f32 = 60.0;
const GRID: [u8; 3] = [70, 70, 70];
const FRAME: [u8; 3] = [150, 150, 150];
const TEXT: [u8; 3] = [210, 210, 210];

/// A polyline.
#[derive(Clone, Debug, PartialEq)]
pub struct Strip {
    pub points: Vec<[f32; 2]>,
    pub color: [u8; 3],
    /// Line width, UI points.
    pub width: f32,
}

/// A text at a point.
#[derive(Clone, Debug, PartialEq)]
pub struct Label {
    pub at: [f32; 2],
    pub text: String,
    pub color: [u8; 3],
}

/// A measured point drawn as a dot (its label shows on hover), e.g. a
/// stepped-sine step over an FRF.
#[derive(Clone, Debug, PartialEq)]
pub struct Marker {
    pub at: [f32; 2],
    pub text: String,
    pub color: [u8; 3],
}

/// What one plot draws.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Drawing {
    pub strips: Vec<Strip>,
    pub labels: Vec<Label>,
    /// Drawn as their own entity (`<plot>/steps`) when there are any.
    pub markers: Vec<Marker>,
}

struct Panel {
    top: f32,
    height: f32,
    lo: f64,
    hi: f64,
}

/// Stacked panels sharing one frequency axis.
pub struct Plot {
    x_lo: f64,
    x_hi: f64,
    panels: Vec<Panel>,
    next_top: f32,
    drawing: Drawing,
}

impl Plot {
    /// A plot of `x_lo..x_hi` (empty or reversed ranges are widened).
    pub fn new(x_lo: f64, x_hi: f64) -> Plot {
        let x_hi = if x_hi > x_lo { x_hi } else { x_lo + 1.0 };
        Plot {
            x_lo,
            x_hi,
            panels: Vec::new(),
            next_top: GAP,
            drawing: Drawing::default(),
        }
    }

    fn x(&self, v: f64) -> f32 {
        ((v - self.x_lo) / (self.x_hi - self.x_lo)) as f32 * WIDTH
    }

    fn y(&self, panel: usize, v: f64) -> f32 {
        let p = &self.panels[panel];
        let f = ((p.hi - v) / (p.hi - p.lo)).clamp(0.0, 1.0);
        p.top + f as f32 * p.height
    }

    fn label(&mut self, at: [f32; 2], text: String, color: [u8; 3]) {
        self.drawing.labels.push(Label { at, text, color });
    }

    fn segment(&mut self, a: [f32; 2], b: [f32; 2], color: [u8; 3], width: f32) {
        self.drawing.strips.push(Strip {
            points: vec![a, b],
            color,
            width,
        });
    }

    /// A panel of `lo..hi` below the previous ones, `height` units tall,
    /// titled `title` (none when empty: the view's name says it), with
    /// grid lines and value labels (`fmt`). Returns its index for
    /// [`Plot::line`].
    pub fn panel(
        &mut self,
        title: &str,
        lo: f64,
        hi: f64,
        height: f32,
        fmt: fn(f64) -> String,
    ) -> usize {
        let hi = if hi > lo { hi } else { lo + 1.0 };
        // Value labels are drawn at a fixed size: fewer on short panels,
        // so they do not overlap when the view is small.
        let ticks = nice_ticks(lo, hi, (height / 45.0).round().clamp(2.0, 5.0) as usize);
        self.panel_with_ticks(title, lo, hi, height, &ticks, fmt)
    }

    /// As [`Plot::panel`], with value lines at `ticks` (e.g. the phase's
    /// -180, -90, 0, 90, 180 degrees).
    pub fn panel_with_ticks(
        &mut self,
        title: &str,
        lo: f64,
        hi: f64,
        height: f32,
        ticks: &[f64],
        fmt: fn(f64) -> String,
    ) -> usize {
        let hi = if hi > lo { hi } else { lo + 1.0 };
        let top = self.next_top;
        self.next_top += height + GAP;
        self.panels.push(Panel {
            top,
            height,
            lo,
            hi,
        });
        let i = self.panels.len() - 1;
        for &v in ticks.iter().filter(|v| (lo..=hi).contains(*v)) {
            let y = self.y(i, v);
            self.segment([0.0, y], [WIDTH, y], GRID, 0.5);
            self.label([-LEFT_MARGIN / 2.0, y], fmt(v), TEXT);
        }
        let bottom = top + height;
        self.drawing.strips.push(Strip {
            points: vec![
                [0.0, top],
                [WIDTH, top],
                [WIDTH, bottom],
                [0.0, bottom],
                [0.0, top],
            ],
            color: FRAME,
            width: 1.0,
        });
        if !title.is_empty() {
            self.label([WIDTH / 2.0, top - GAP / 2.0], title.to_string(), TEXT);
        }
        i
    }

    /// Draw `ys` against `xs` in `panel`, leaving out points where `keep`
    /// is false or the value is not finite (the line breaks there).
    pub fn line(
        &mut self,
        panel: usize,
        xs: &[f64],
        ys: &[f64],
        keep: Option<&[bool]>,
        color: [u8; 3],
        width: f32,
    ) {
        let mut run: Vec<[f32; 2]> = Vec::new();
        let mut runs = Vec::new();
        for (k, (&x, &y)) in xs.iter().zip(ys).enumerate() {
            let kept = keep.is_none_or(|m| m.get(k).copied().unwrap_or(false));
            if kept && y.is_finite() && x >= self.x_lo && x <= self.x_hi {
                run.push([self.x(x), self.y(panel, y)]);
            } else if !run.is_empty() {
                runs.push(std::mem::take(&mut run));
            }
        }
        if !run.is_empty() {
            runs.push(run);
        }
        for points in runs {
            // A lone point would not show as a line: give it a short dash.
            let points = if points.len() == 1 {
                let [x, y] = points[0];
                vec![[x - 2.0, y], [x + 2.0, y]]
            } else {
                points
            };
            self.drawing.strips.push(Strip {
                points,
                color,
                width,
            });
        }
    }

    /// `(xs, ys)` in `panel`'s coordinates, clamped to it as [`Plot::line`]
    /// clamps (points with a non-finite value are left out).
    pub fn points(&self, panel: usize, xs: &[f64], ys: &[f64]) -> Vec<[f32; 2]> {
        xs.iter()
            .zip(ys)
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .map(|(&x, &y)| [self.x(x.clamp(self.x_lo, self.x_hi)), self.y(panel, y)])
            .collect()
    }

    /// A marker at `(x, y)` in `panel` with a vertical error bar from `lo`
    /// to `hi` (left out when it would not show).
    pub fn marker(
        &mut self,
        panel: usize,
        (x, y): (f64, f64),
        (lo, hi): (f64, f64),
        color: [u8; 3],
        text: String,
    ) {
        if !(x.is_finite() && y.is_finite()) || x < self.x_lo || x > self.x_hi {
            return;
        }
        let at = [self.x(x), self.y(panel, y)];
        if lo.is_finite() && hi.is_finite() {
            let (a, b) = (self.y(panel, lo), self.y(panel, hi));
            if (a - b).abs() > 1.0 {
                self.segment([at[0], a], [at[0], b], color, 1.5);
            }
        }
        self.drawing.markers.push(Marker { at, text, color });
    }

    /// A horizontal reference line at `v` in `panel` (e.g. a threshold).
    pub fn hline(&mut self, panel: usize, v: f64, color: [u8; 3]) {
        let y = self.y(panel, v);
        self.segment([0.0, y], [WIDTH, y], color, 1.0);
    }

    /// A legend row above the next panel: the series names in their
    /// colours, each over a short line of its colour, in a band of their
    /// own (drawn inside the panel, the names covered the curves).
    pub fn legend_row(&mut self, entries: &[(&str, [u8; 3])]) {
        let top = self.next_top;
        self.next_top += LEGEND_BAND;
        let n = entries.len().max(1) as f32;
        for (k, (text, color)) in entries.iter().enumerate() {
            let x = WIDTH * (k as f32 + 0.5) / n;
            let y = top + LEGEND_BAND * 0.3;
            let line = top + LEGEND_BAND * 0.75;
            self.segment([x - 60.0, line], [x + 60.0, line], *color, 2.5);
            self.label([x, y], text.to_string(), *color);
        }
    }

    /// The frequency axis under the last panel, and the drawing.
    pub fn finish(mut self, x_title: &str) -> Drawing {
        let bottom = self.next_top - GAP;
        for v in nice_ticks(self.x_lo, self.x_hi, 6) {
            let x = self.x(v);
            for i in 0..self.panels.len() {
                let (top, height) = (self.panels[i].top, self.panels[i].height);
                self.segment([x, top], [x, top + height], GRID, 0.5);
            }
            self.label([x, bottom + 18.0], fmt_number(v), TEXT);
        }
        if !x_title.is_empty() {
            self.label([WIDTH / 2.0, bottom + 45.0], x_title.to_string(), TEXT);
        }
        self.drawing
    }
}

/// Round numbers between `lo` and `hi`, about `target` of them (steps
/// of 1, 2 or 5 times a power of ten).
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return Vec::new();
    }
    let mut step = nice_step((hi - lo) / target.max(1) as f64);
    loop {
        let first = (lo / step).ceil() as i64;
        let last = (hi / step).floor() as i64;
        // A rounded-up step can leave one tick (-180..180 in steps of 200:
        // only 0, and the axis reads "0" alone): take finer steps then.
        if last > first || step <= (hi - lo) * 1e-6 {
            return (first..=last).map(|k| k as f64 * step).collect();
        }
        // The next smaller of 1, 2, 5 x 10^n (5 -> 2, 2 -> 1, 1 -> 0.5).
        step = nice_step(step / 2.5 * 0.999);
    }
}

fn nice_step(raw: f64) -> f64 {
    let p = 10f64.powf(raw.log10().floor());
    let m = raw / p;
    let m = if m <= 1.0 {
        1.0
    } else if m <= 2.0 {
        2.0
    } else if m <= 5.0 {
        5.0
    } else {
        10.0
    };
    m * p
}

/// The smallest of 1, 2, 5 times a power of ten that is at least `x`.
pub fn nice_ceiling(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(x.log10().floor());
    for m in [1.0, 2.0, 5.0, 10.0] {
        if m * p >= x * (1.0 - 1e-12) {
            return m * p;
        }
    }
    10.0 * p
}

/// `x` rounded up to a multiple of a round step about a tenth of it
/// (45 stays 45, 59.5 becomes 60).
pub fn round_up(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    let step = nice_step(x / 10.0);
    (x / step - 1e-9).ceil() * step
}

/// A tick value as text: as few digits as it needs.
pub fn fmt_number(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// `20 log10 |x|`, dB (`-inf` for 0).
pub fn db(x: f64) -> f64 {
    20.0 * x.abs().log10()
}

/// A dB range for values `vals` (dB): from the largest down `span` dB,
/// on 10 dB lines.
pub fn db_range(vals: impl IntoIterator<Item = f64>, span: f64) -> (f64, f64) {
    let max = vals
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return (-60.0, 0.0);
    }
    let hi = (max / 10.0).ceil() * 10.0 + 10.0;
    (hi - span, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_inside() {
        assert_eq!(
            nice_ticks(0.0, 50.0, 5),
            vec![0.0, 10.0, 20.0, 30.0, 40.0, 50.0]
        );
        assert_eq!(nice_ticks(-180.0, 180.0, 4), vec![-100.0, 0.0, 100.0]);
        // Three wanted, a step of 200 rounded up from 120: one tick. At
        // least two, so the axis has a scale.
        assert_eq!(nice_ticks(-180.0, 180.0, 3), vec![-100.0, 0.0, 100.0]);
        assert_eq!(nice_ticks(0.0, 1.0, 2), vec![0.0, 0.5, 1.0]);
        assert!(nice_ticks(0.1, 0.9, 1).len() >= 2);
        assert!(nice_ticks(1.0, 1.0, 5).is_empty());
        assert_eq!(nice_ceiling(31.0), 50.0);
        assert_eq!(nice_ceiling(60.0), 100.0);
        assert_eq!(nice_ceiling(2.0), 2.0);
        assert_eq!(round_up(45.0), 45.0);
        assert_eq!(round_up(59.5), 60.0);
        assert_eq!(fmt_number(0.5), "0.5");
        assert_eq!(fmt_number(20.0), "20");
    }

    #[test]
    fn masked_points_break_the_line_and_values_are_clamped_to_the_panel() {
        let mut p = Plot::new(0.0, 10.0);
        let panel = p.panel("t", 0.0, 1.0, 100.0, fmt_number);
        let before = p.drawing.strips.len();
        let xs = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let ys = [0.5, 0.6, 0.7, f64::NAN, 2.0, -1.0];
        let keep = [true, true, false, true, true, true];
        p.line(panel, &xs, &ys, Some(&keep), [1, 2, 3], 2.0);
        let lines: Vec<_> = p.drawing.strips[before..].to_vec();
        // [1, 2] | 3 masked | 4 NaN | [5, 6]
        assert_eq!(lines.len(), 2);
        assert_eq!(lines[0].points.len(), 2);
        let top = p.panels[0].top;
        // 2.0 is above the range: clamped to the top edge; -1 to the bottom.
        assert_eq!(lines[1].points[0][1], top);
        assert_eq!(lines[1].points[1][1], top + 100.0);
        assert!(
            lines[0].points[0][1] > lines[0].points[1][1],
            "y grows down"
        );
    }

    #[test]
    fn db_range_spans_down_from_the_largest_value() {
        let (lo, hi) = db_range([-3.0, 12.0, f64::NEG_INFINITY], 80.0);
        assert_eq!(hi, 30.0);
        assert_eq!(lo, -50.0);
        assert!((db(10.0) - 20.0).abs() < 1e-12);
    }
}
