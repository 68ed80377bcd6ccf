//! What [`ViewerHandle`] draws of stepped-sine steps and damper loops:
//! each step's FRF point over its channel's FRF panel (the panel is
//! redrawn with every point so far whenever a point or a new H1 estimate
//! comes, so both share the axes), and the Loops panels (`loops/<part>`:
//! the axes, and each step's loop as an entity of its own,
//! `loops/<part>/steps/<n>`). It keeps the steps and the newest estimate
//! of each channel, bounded; the drawing is `frfplot`'s and `loopplot`'s.

use super::*;
use crate::pipeline::view::{LoopView, StepPoint};
use crate::viewer::loopplot::{self, LOOP_PARTS, MAX_LOOPS, ShownLoop};

/// Step points kept per channel at most (the oldest go first).
pub const MAX_STEP_POINTS: usize = 400;

/// One FRF estimate, owned (the newest of a channel, redrawn under each
/// new step point).
#[derive(Clone, Debug, Default)]
struct OwnedFrf {
    freqs_hz: Vec<f64>,
    magnitude: Vec<f64>,
    phase_deg: Vec<f64>,
    model_magnitude: Vec<f64>,
    model_phase_deg: Vec<f64>,
    coherence: Vec<f64>,
    input_power: Vec<f64>,
}

impl OwnedFrf {
    fn of(e: &FrfView) -> OwnedFrf {
        OwnedFrf {
            freqs_hz: e.freqs_hz.to_vec(),
            magnitude: e.magnitude.to_vec(),
            phase_deg: e.phase_deg.to_vec(),
            model_magnitude: e.model_magnitude.to_vec(),
            model_phase_deg: e.model_phase_deg.to_vec(),
            coherence: e.coherence.to_vec(),
            input_power: e.input_power.to_vec(),
        }
    }

    fn view(&self) -> FrfView<'_> {
        FrfView {
            freqs_hz: &self.freqs_hz,
            magnitude: &self.magnitude,
            phase_deg: &self.phase_deg,
            model_magnitude: &self.model_magnitude,
            model_phase_deg: &self.model_phase_deg,
            coherence: &self.coherence,
            input_power: &self.input_power,
        }
    }
}

/// Per channel: its step points and newest estimate; the loops shown.
#[derive(Default)]
pub(super) struct StepBook {
    frf: HashMap<String, (Vec<StepPoint>, Option<OwnedFrf>)>,
    loops: std::collections::VecDeque<ShownLoop>,
}

/// The markers' colour: apart from every trace's hue (a magenta no
/// palette entry has), at the traces' luminance.
pub fn step_color() -> [u8; 3] {
    layout::readable([200, 0, 200])
}

impl ViewerHandle {
    /// Draw `channel`'s FRF panel: `estimate` (or the newest kept) with
    /// every step point so far. Called with the book locked, so that the
    /// drawings reach the worker in the order they were made.
    fn draw_frf(&self, book: &mut StepBook, channel: &str, t_ns: i64, estimate: Option<&FrfView>) {
        let Some(trace) = self.layout.signal(channel) else {
            return;
        };
        let entry = book.frf.entry(channel.to_string()).or_default();
        if let Some(e) = estimate {
            entry.1 = Some(OwnedFrf::of(e));
        }
        let kept = entry.1.clone().unwrap_or_default();
        let colors = (trace.color, layout::model_color(trace.color));
        let parts = frfplot::frf_drawing_with_steps(colors, &kept.view(), &entry.0, step_color());
        for (part, drawing) in parts {
            let path = layout::frf_path(&trace.leaf, part);
            if !self.push(Command::Plot {
                path,
                t_ns,
                drawing,
            }) {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// An H1 estimate of `channel` (see [`ViewerHandle::log_frf`]), drawn
    /// with the step points so far.
    pub(super) fn log_frf_with_steps(&self, channel: &str, t_ns: i64, estimate: &FrfView) {
        let mut book = self.steps.lock().unwrap_or_else(|e| e.into_inner());
        self.draw_frf(&mut book, channel, t_ns, Some(estimate));
    }

    /// A stepped-sine step's FRF point of `channel` at source time `t_ns`,
    /// over the channel's FRF panel (`frf/<channel>/{magnitude,phase}/steps`,
    /// its text shown on hover). Channels without an FRF panel have
    /// nowhere to draw it (their numbers are in the step's note).
    pub fn log_frf_step(&self, channel: &str, t_ns: i64, point: &StepPoint) {
        if !self.layout.frf_channels.iter().any(|c| c == channel) {
            return;
        }
        let mut book = self.steps.lock().unwrap_or_else(|e| e.into_inner());
        let entry = book.frf.entry(channel.to_string()).or_default();
        if entry.0.len() >= MAX_STEP_POINTS {
            entry.0.remove(0);
        }
        entry.0.push(*point);
        self.draw_frf(&mut book, channel, t_ns, None);
    }

    /// A step's damper loops at `t_ns`: both Loops panels redrawn on axes
    /// that hold every loop shown (at most [`MAX_LOOPS`]; the oldest is
    /// cleared), each step's loop at `loops/<part>/steps/<n>`.
    pub fn log_loop(&self, t_ns: i64, l: &LoopView) {
        let mut book = self.steps.lock().unwrap_or_else(|e| e.into_inner());
        book.loops.push_back(ShownLoop {
            step: l.step,
            freq_hz: l.freq_hz,
            amplitude_m: l.amplitude_m,
            points: l.points.to_vec(),
            channels: l.channels.map(str::to_string),
        });
        let gone = (book.loops.len() > MAX_LOOPS)
            .then(|| book.loops.pop_front())
            .flatten();
        let loops: Vec<ShownLoop> = book.loops.iter().cloned().collect();
        for part in LOOP_PARTS {
            if let Some(g) = &gone {
                self.push(Command::Clear {
                    path: layout::loop_step_path(part, g.step),
                    t_ns,
                });
            }
            let (axes, strips) = loopplot::loop_drawing(part, &loops);
            let mut sent = self.push(Command::Plot {
                path: layout::loops_path(part, "axes"),
                t_ns,
                drawing: axes,
            });
            for (shown, points) in loops.iter().zip(strips) {
                sent &= self.push(Command::Strip {
                    path: layout::loop_step_path(part, shown.step),
                    t_ns,
                    points,
                    color: shown.color(),
                    label: shown.label(),
                });
            }
            if !sent {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}
