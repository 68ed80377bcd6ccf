//! The dwell sink's policy without a viewer: a fake canvas records what
//! is drawn.

use super::*;
use crate::pipeline::view::{Canvas, FrfView, ViewError};
use crate::recording::ChannelInfo;
use std::f64::consts::PI;
use std::sync::{Arc, Mutex};

const RATE: f64 = 500.0;
/// (Hz, gain of x_rel over the base, phase rad), 4 s each.
const STEPS: [(f64, f64, f64); 3] = [(4.0, 1.5, -0.3), (6.5, 3.0, -1.2), (9.0, 0.8, -2.5)];
/// The damper's force on x_rel: a pure viscous damper.
const C_NS_PER_M: f64 = 40.0;

#[derive(Debug, PartialEq)]
enum Call {
    Point(String, i64, StepPoint),
    Loop(i64, usize, usize, [String; 3]),
    Note(i64, bool, String),
}

#[derive(Default)]
struct Fake {
    calls: Mutex<Vec<Call>>,
    lossless: bool,
    /// Hold every call until released (a view that does not keep up).
    gate: Mutex<()>,
}

impl Fake {
    fn take(&self) -> Vec<Call> {
        std::mem::take(&mut *self.calls.lock().unwrap())
    }
    fn record(&self, c: Call) {
        // Only the analysis thread is held (the sink's own notes are not).
        let held = std::thread::current().name() == Some("live dwells");
        let _open = held.then(|| self.gate.lock().unwrap());
        self.calls.lock().unwrap().push(c);
    }
}

impl Canvas for Fake {
    fn log_overlay(&self, _: &str, _: &[i64], _: &[f64], _: &[f64]) -> Result<(), ViewError> {
        Ok(())
    }
    fn log_frf(&self, _: &str, _: i64, _: &FrfView) {}
    fn log_parameter(&self, _: &str, _: i64, _: f64, _: f64, _: f64) {}
    fn log_parameter_marks(&self, _: &str, _: i64, _: f64, _: Option<f64>) {}
    fn is_lossless(&self) -> bool {
        self.lossless
    }
    fn log_note(&self, t_ns: i64, warn: bool, text: String) {
        self.record(Call::Note(t_ns, warn, text));
    }
    fn log_frf_step(&self, channel: &str, t_ns: i64, point: &StepPoint) {
        self.record(Call::Point(channel.into(), t_ns, *point));
    }
    fn log_loop(&self, t_ns: i64, l: &LoopView) {
        let names = l.channels.map(str::to_string);
        self.record(Call::Loop(t_ns, l.step, l.points.len(), names));
    }
}

fn groups() -> Vec<ChannelGroup> {
    vec![
        ChannelGroup {
            name: "other".into(),
            channels: vec![ChannelInfo::new("temp", "temperature", "K")],
        },
        ChannelGroup {
            name: "daq".into(),
            channels: vec![
                ChannelInfo::new("u", "voltage", "V"),
                ChannelInfo::new("zb", "base_displacement", "m"),
                ChannelInfo::new("x", "relative_displacement", "m"),
                ChannelInfo::new("f", "force", "N"),
            ],
        },
    ]
}

fn rig() -> Rig {
    Rig::parse(
        include_str!("../../rigs/thesis-2dof-shaker.toml"),
        "shaker",
        &[],
    )
    .unwrap()
}

/// The three steps then 3 s still, in blocks of 50 rows of group 1.
fn blocks() -> Vec<SampleBlock> {
    let mut rows = Vec::new();
    for (f, g, p) in STEPS {
        let w = 2.0 * PI * f;
        for k in 0..(4.0 * RATE) as usize {
            let t = k as f64 / RATE;
            let x = 0.002 * g * (w * t + p).sin();
            let v = 0.002 * g * w * (w * t + p).cos();
            rows.push([0.1, 0.002 * (w * t).sin(), x, C_NS_PER_M * v]);
        }
    }
    rows.extend(std::iter::repeat_n([0.0; 4], (3.0 * RATE) as usize));
    rows.chunks(50)
        .enumerate()
        .map(|(i, chunk)| {
            let mut b = SampleBlock::new(1, (i * 50) as u64, 0);
            for (k, r) in chunk.iter().enumerate() {
                b.push_row(((i * 50 + k) as f64 * 1e9 / RATE).round() as i64, r);
            }
            b
        })
        .collect()
}

#[test]
fn each_dwell_draws_a_point_per_channel_its_two_loops_and_a_note() {
    let fake = Arc::new(Fake {
        lossless: true,
        ..Fake::default()
    });
    let mut sink = DwellSink::new(&rig(), &groups(), fake.clone()).unwrap();
    for b in blocks() {
        sink.write_block(&b).unwrap();
    }
    let summary = Box::new(sink).finish().unwrap();
    assert!(
        summary.contains("3 dwell(s) reduced, 3 loop(s) drawn"),
        "{summary}"
    );
    let calls = fake.take();
    let points: Vec<_> = calls
        .iter()
        .filter_map(|c| match c {
            Call::Point(ch, t, p) => Some((ch.as_str(), *t, p)),
            _ => None,
        })
        .collect();
    // The outputs the report reduces: u, x, f; never the base.
    assert_eq!(points.len(), 3 * STEPS.len(), "{points:?}");
    for (i, (f, g, phase)) in STEPS.into_iter().enumerate() {
        let (_, t, p) = points
            .iter()
            .find(|(ch, _, p)| *ch == "x" && p.step == i + 1)
            .unwrap();
        assert!((p.freq_hz - f).abs() < 0.01 * f, "{p:?}");
        assert!((p.magnitude - g).abs() < 0.01 * g, "{p:?}");
        assert!((p.phase_deg - phase.to_degrees()).abs() < 1.0, "{p:?}");
        // Drawn at the dwell's end: 4 s steps.
        assert_eq!(*t, ((i + 1) as f64 * 4e9) as i64, "{p:?}");
    }
    let loops: Vec<_> = calls
        .iter()
        .filter_map(|c| match c {
            Call::Loop(_, step, n, names) => Some((*step, *n, names.clone())),
            _ => None,
        })
        .collect();
    assert_eq!(loops.len(), STEPS.len(), "{loops:?}");
    // No velocity recorded: derived from x, as the report derives it.
    assert_eq!(loops[0].2, ["f".to_string(), "x".into(), "d/dt x".into()]);
    // One whole cycle at 500 Hz, closed: 125 + 1 points at 4 Hz.
    assert_eq!(loops[0].1, 126);
    let notes: Vec<&String> = calls
        .iter()
        .filter_map(|c| match c {
            Call::Note(_, false, text) => Some(text),
            _ => None,
        })
        .collect();
    assert_eq!(notes.len(), STEPS.len(), "{calls:?}");
    assert!(
        notes[1].starts_with("step 2 at 6.50 Hz, base 2.00 mm"),
        "{}",
        notes[1]
    );
    // A viscous damper's c_eq is its c.
    assert!(notes[1].contains("c_eq 40.00 N s/m"), "{}", notes[1]);
    assert!(notes[1].contains("|H| x 3.000 m/m"), "{}", notes[1]);
}

#[test]
fn a_dwell_the_data_ends_in_is_drawn_at_the_end() {
    let fake = Arc::new(Fake::default());
    let mut sink = DwellSink::new(&rig(), &groups(), fake.clone()).unwrap();
    // Up to the end of the third step: no still window after it.
    let blocks = blocks();
    for b in &blocks[..(12.0 * RATE) as usize / 50] {
        sink.write_block(b).unwrap();
    }
    let summary = Box::new(sink).finish().unwrap();
    assert!(summary.contains("3 dwell(s) reduced"), "{summary}");
}

#[test]
fn a_gap_starts_over_and_a_full_queue_is_counted_and_noted() {
    let fake = Arc::new(Fake::default());
    let mut sink = DwellSink::with_queue(&rig(), &groups(), fake.clone(), 4).unwrap();
    let blocks = blocks();
    // The view stalls at the first dwell (the analysis thread waits on
    // it 5 s in, if it has not fallen behind before): the queue fills.
    let gate = fake.gate.lock().unwrap();
    for b in &blocks {
        sink.write_block(b).unwrap();
    }
    drop(gate);
    let (full, stretches) = (sink.queue_full_rows, sink.queue_full_stretches);
    assert!(full > 0 && stretches > 0, "{full} {stretches}");
    let summary = Box::new(sink).finish().unwrap();
    assert!(
        summary.contains(&format!("{full} rows not analysed")),
        "{summary}"
    );
    let calls = fake.take();
    let warned = calls
        .iter()
        .filter(|c| matches!(c, Call::Note(_, true, t) if t.contains("fell behind")))
        .count();
    assert_eq!(warned as u64, stretches, "one note per stretch: {calls:?}");
    // A sequence gap in the middle of step 2: it is not reduced whole.
    let fake = Arc::new(Fake::default());
    let mut sink = DwellSink::new(&rig(), &groups(), fake.clone()).unwrap();
    for (i, b) in blocks.iter().enumerate() {
        if i != 60 {
            sink.write_block(b).unwrap();
        }
    }
    let summary = Box::new(sink).finish().unwrap();
    let steps: Vec<f64> = fake
        .take()
        .iter()
        .filter_map(|c| match c {
            Call::Point(ch, _, p) if ch == "x" => Some(p.freq_hz),
            _ => None,
        })
        .collect();
    assert!(steps.len() >= 3, "{steps:?} {summary}");
    assert!(
        steps.iter().any(|f| (f - 4.0).abs() < 0.05),
        "{steps:?} {summary}"
    );
    assert!(
        steps.iter().any(|f| (f - 9.0).abs() < 0.05),
        "{steps:?} {summary}"
    );
}
