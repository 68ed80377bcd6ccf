//! What the Loops panels show: each stepped-sine step's damper loop (its
//! last whole cycle, as the report draws it) as force against relative
//! displacement and against relative velocity, on axes that hold every
//! loop shown, each step in its own colour with a legend of the steps.
//! The axes are a [`Drawing`]; each loop is a strip of its own (the view
//! logs one entity per step), in the axes' coordinates.
//!
//! Pure: loops in, drawings out. It must not compute a loop (that is
//! `analysis::loops`) nor call rerun (the worker does).

use super::layout::{PALETTE, readable};
use super::plot::{self, Drawing, Label, Plot, Strip, WIDTH};

/// The two loop panels: `loops/<part>`.
pub const LOOP_PARTS: [&str; 2] = ["force_displacement", "force_velocity"];
/// Height of a loop panel, in the drawing's units (its width is
/// [`plot::WIDTH`]).
const HEIGHT: f32 = 620.0;
/// Loops shown at most: the oldest go when a new one comes.
pub const MAX_LOOPS: usize = 16;

/// One step's loop as the view keeps it.
#[derive(Clone, Debug, PartialEq)]
pub struct ShownLoop {
    pub step: usize,
    pub freq_hz: f64,
    pub amplitude_m: f64,
    /// (relative displacement m, relative velocity m/s, force N).
    pub points: Vec<[f64; 3]>,
    /// Force, displacement and velocity channel names.
    pub channels: [String; 3],
}

impl ShownLoop {
    pub fn color(&self) -> [u8; 3] {
        readable(PALETTE[(self.step.max(1) - 1) % PALETTE.len()])
    }

    /// "step 3: 9.00 Hz, 2.00 mm" (the base's amplitude).
    pub fn label(&self) -> String {
        format!(
            "step {}: {:.2} Hz, {} mm",
            self.step,
            self.freq_hz,
            crate::format::sig(self.amplitude_m * 1e3, 3)
        )
    }
}

/// Part `part` of [`LOOP_PARTS`]: (x of a loop point, axis title).
fn abscissa(part: &str, l: &ShownLoop) -> (fn(&[f64; 3]) -> f64, String) {
    if part == "force_velocity" {
        (
            |p| p[1],
            format!("relative velocity {}, m/s", l.channels[2]),
        )
    } else {
        (
            |p| p[0] * 1e3,
            format!("relative displacement {}, mm", l.channels[1]),
        )
    }
}

/// The axes of `part` holding every loop of `loops` (a frame, value
/// lines, the axis titles and a legend of the steps), and each loop's
/// points in them.
pub fn loop_drawing(part: &str, loops: &[ShownLoop]) -> (Drawing, Vec<Vec<[f32; 2]>>) {
    let Some(first) = loops.first() else {
        return (Drawing::default(), Vec::new());
    };
    let (x_of, x_title) = abscissa(part, first);
    let reach = |f: &dyn Fn(&[f64; 3]) -> f64| {
        let m = loops
            .iter()
            .flat_map(|l| l.points.iter().map(f))
            .filter(|v| v.is_finite())
            .fold(0.0f64, |m, v| m.max(v.abs()));
        plot::round_up(1.05 * m)
    };
    let (x_max, f_max) = (reach(&x_of), reach(&|p| p[2]));
    let mut p = Plot::new(-x_max, x_max);
    let panel = p.panel(
        &format!("force {}, N", first.channels[0]),
        -f_max,
        f_max,
        HEIGHT,
        plot::fmt_number,
    );
    let strips: Vec<Vec<[f32; 2]>> = loops
        .iter()
        .map(|l| {
            let xs: Vec<f64> = l.points.iter().map(x_of).collect();
            let fs: Vec<f64> = l.points.iter().map(|p| p[2]).collect();
            p.points(panel, &xs, &fs)
        })
        .collect();
    let mut drawing = p.finish(&x_title);
    // The legend, right of the panel: one line per step in its colour.
    // Texts are drawn at a fixed size, and a loop view is about a third of
    // the drawing's width on screen: rows 60 apart, centred well clear.
    for (k, l) in loops.iter().enumerate() {
        let y = 60.0 + 60.0 * k as f32;
        drawing.strips.push(Strip {
            points: vec![[WIDTH + 30.0, y], [WIDTH + 70.0, y]],
            color: l.color(),
            width: 2.5,
        });
        drawing.labels.push(Label {
            at: [WIDTH + 300.0, y],
            text: l.label(),
            color: l.color(),
        });
    }
    (drawing, strips)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn ellipse(step: usize, x_m: f64, f_n: f64) -> ShownLoop {
        let points = (0..=40)
            .map(|k| {
                let a = 2.0 * PI * k as f64 / 40.0;
                [x_m * a.sin(), x_m * 40.0 * a.cos(), f_n * a.cos()]
            })
            .collect();
        ShownLoop {
            step,
            freq_hz: 6.5,
            amplitude_m: 0.002,
            points,
            channels: ["f".into(), "x".into(), "v".into()],
        }
    }

    #[test]
    fn every_loop_fits_the_axes_and_the_largest_reaches_their_edge() {
        let loops = [ellipse(1, 0.001, 5.0), ellipse(2, 0.004, 20.0)];
        for part in LOOP_PARTS {
            let (d, strips) = loop_drawing(part, &loops);
            assert_eq!(strips.len(), 2);
            let span = |s: &Vec<[f32; 2]>, i: usize| {
                let v = s.iter().map(|p| p[i]);
                v.clone().fold(f32::MIN, f32::max) - v.fold(f32::MAX, f32::min)
            };
            // Inside the plotting width; the larger loop spans most of it
            // (the axis is rounded up: 20 N in 1.05 x 20 rounded to 25).
            for s in &strips {
                assert!(s.iter().all(|p| (0.0..=WIDTH).contains(&p[0])), "{part}");
            }
            let (x1, x0, y1) = (
                span(&strips[1], 0),
                span(&strips[0], 0),
                span(&strips[1], 1),
            );
            assert!(x1 > 0.75 * WIDTH, "{part}: {x1}");
            assert!((x1 / x0 - 4.0).abs() < 0.05, "{part}: {x1} {x0}");
            assert!(y1 > 0.75 * HEIGHT, "{part}: {y1}");
            let texts: Vec<&str> = d.labels.iter().map(|l| l.text.as_str()).collect();
            assert!(texts.contains(&"force f, N"), "{texts:?}");
            assert!(texts.contains(&"step 2: 6.50 Hz, 2.00 mm"), "{texts:?}");
            let title = if part == "force_velocity" {
                "relative velocity v, m/s"
            } else {
                "relative displacement x, mm"
            };
            assert!(texts.contains(&title), "{texts:?}");
        }
        assert_ne!(loops[0].color(), loops[1].color());
    }
}
