//! Pipeline checks: loss accounting, backpressure, lossy sinks, the
//! simulated source.

use super::*;
use crate::acquire::{Overflow, Stop};
use crate::recording::{ChannelInfo, SampleBlock};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// A source of `blocks` blocks of `rows` sequence-numbered rows, as fast
/// as it can.
pub(crate) struct Counter {
    pub blocks: u64,
    pub rows: usize,
    pub overflow: Overflow,
}

impl Source for Counter {
    fn name(&self) -> String {
        "counter".into()
    }
    fn groups(&self) -> Vec<ChannelGroup> {
        vec![ChannelGroup {
            name: "counter".into(),
            channels: vec![ChannelInfo::new("seq", "count", "1")],
        }]
    }
    fn overflow(&self) -> Overflow {
        self.overflow
    }
    fn run(self: Box<Self>, mut feed: Feed) -> SourceRun {
        Box::pin(async move {
            let mut seq = 0u64;
            for _ in 0..self.blocks {
                let mut b = SampleBlock::new(feed.group_base, seq, 0);
                for _ in 0..self.rows {
                    b.push_row(seq as i64, &[seq as f64]);
                    seq += 1;
                }
                feed.out
                    .block(b)
                    .await
                    .map_err(|e| PipelineError::source("counter", e))?;
                // Let the router run now and then, as a paced source would.
                tokio::task::yield_now().await;
            }
            feed.out.finish().await.ok();
            Ok(SourceReport {
                dropped_rows: feed.out.dropped_rows,
                ..SourceReport::named("counter")
            })
        })
    }
}

#[derive(Default)]
struct Collected {
    blocks: Vec<SampleBlock>,
    events: Vec<Event>,
}

struct Collect {
    into: Arc<Mutex<Collected>>,
    delay: Duration,
}

impl Sink for Collect {
    type Error = std::convert::Infallible;

    fn write_block(&mut self, block: &SampleBlock) -> Result<(), std::convert::Infallible> {
        std::thread::sleep(self.delay);
        self.into.lock().unwrap().blocks.push(block.clone());
        Ok(())
    }
    fn write_event(&mut self, event: &Event) -> Result<(), std::convert::Infallible> {
        self.into.lock().unwrap().events.push(event.clone());
        Ok(())
    }
    fn finish(self: Box<Self>) -> Result<String, std::convert::Infallible> {
        Ok("collected".into())
    }
}

fn collect(delay_us: u64, policy: SinkPolicy) -> (SinkSpec, Arc<Mutex<Collected>>) {
    let into = Arc::new(Mutex::new(Collected::default()));
    let sink = Collect {
        into: into.clone(),
        delay: Duration::from_micros(delay_us),
    };
    (
        SinkSpec {
            name: format!("collect-{delay_us}"),
            policy,
            sink: Box::new(sink),
        },
        into,
    )
}

fn run_blocking(sources: Vec<Box<dyn Source>>, sinks: Vec<SinkSpec>) -> PipelineReport {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let (tx, stop) = Stop::new();
        run(sources, sinks, tx, stop, Default::default())
            .await
            .unwrap()
    })
}

#[test]
fn drop_events_account_exactly_for_missing_samples() {
    let (total_blocks, rows) = (3000u64, 10usize);
    let (sink, got) = collect(200, SinkPolicy::Lossless);
    let report = run_blocking(
        vec![Box::new(Counter {
            blocks: total_blocks,
            rows,
            overflow: Overflow::DropAndCount,
        })],
        vec![sink],
    );
    let got = got.lock().unwrap();
    let total = total_blocks * rows as u64;
    let delivered: u64 = got.blocks.iter().map(|b| b.rows() as u64).sum();
    let drops: Vec<&Event> = got
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Drop)
        .collect();
    let dropped: u64 = drops.iter().map(|e| e.count).sum();
    assert!(
        dropped > 0,
        "the slow sink must have caused drops (delivered {delivered} of {total})"
    );
    assert_eq!(
        delivered + dropped,
        total,
        "delivered {delivered} + dropped {dropped} != {total}"
    );
    assert_eq!(report.lost_rows(), dropped);
    // Every sequence number appears exactly once: in a block, in order, or
    // inside exactly one drop event's range.
    let mut next = 0u64;
    let mut drop_ranges: Vec<(u64, u64)> = drops
        .iter()
        .map(|e| {
            let r = e.message.trim_start_matches("dropped seq ");
            let (a, b) = r.split_once("..=").unwrap();
            (a.parse().unwrap(), b.parse().unwrap())
        })
        .collect();
    drop_ranges.sort();
    let mut ranges = drop_ranges.iter().peekable();
    for b in got.blocks.iter() {
        while let Some(&&(lo, hi)) = ranges.peek() {
            if lo == next {
                next = hi + 1;
                ranges.next();
            } else {
                break;
            }
        }
        assert_eq!(b.first_seq, next, "block out of order or duplicated");
        for (k, v) in b.values.iter().enumerate() {
            assert_eq!(*v as u64, next + k as u64);
        }
        next += b.rows() as u64;
    }
    for &(lo, hi) in ranges {
        assert_eq!(lo, next);
        next = hi + 1;
    }
    assert_eq!(next, total);
}

#[test]
fn waiting_sources_lose_nothing_into_a_slow_sink() {
    let (sink, got) = collect(100, SinkPolicy::Lossless);
    let report = run_blocking(
        vec![Box::new(Counter {
            blocks: 500,
            rows: 7,
            overflow: Overflow::Wait,
        })],
        vec![sink],
    );
    let got = got.lock().unwrap();
    let delivered: u64 = got.blocks.iter().map(|b| b.rows() as u64).sum();
    assert_eq!(delivered, 3500);
    assert_eq!(report.lost_rows(), 0);
    assert!(got.events.is_empty());
}

#[test]
fn a_stalled_live_sink_does_not_slow_the_recording() {
    let (file, recorded) = collect(0, SinkPolicy::Lossless);
    let (live, shown) = collect(2000, SinkPolicy::Lossy);
    let report = run_blocking(
        vec![Box::new(Counter {
            blocks: 2000,
            rows: 5,
            overflow: Overflow::Wait,
        })],
        vec![file, live],
    );
    let recorded = recorded.lock().unwrap();
    let shown = shown.lock().unwrap();
    let rec_rows: u64 = recorded.blocks.iter().map(|b| b.rows() as u64).sum();
    let shown_rows: u64 = shown.blocks.iter().map(|b| b.rows() as u64).sum();
    assert_eq!(rec_rows, 10_000, "the recording keeps everything");
    let missed: u64 = recorded
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Info)
        .map(|e| e.count)
        .sum();
    assert!(missed > 0, "the live sink must have fallen behind");
    assert_eq!(
        shown_rows + missed,
        10_000,
        "what the view missed is recorded"
    );
    assert_eq!(
        report.lossy_drops.iter().map(|(_, n)| n).sum::<u64>(),
        missed
    );
}

fn bench_rig(noise: bool) -> crate::rig::Rig {
    let text = include_str!("../../rigs/thesis-2dof-bench.toml");
    let text = if noise {
        text.to_string()
    } else {
        text.replace("noise_rms = ", "# noise_rms = ")
            .replace("resolution = ", "# resolution = ")
    };
    crate::rig::Rig::parse(&text, "bench", &[]).unwrap()
}

fn simulate_channels(rig: &crate::rig::Rig) -> (Vec<ChannelGroup>, Vec<SampleBlock>) {
    use crate::model::{Hold, InputPattern, Model};
    let model = Model::from_rig(rig).unwrap();
    let run = crate::simulation::Run {
        excitation: "random:from_hz=1,to_hz=40,rms_m=0.001,seed=7"
            .parse()
            .unwrap(),
        duration_s: 10.0,
        rate_hz: 2000.0,
        hold: Hold::First,
        pattern: InputPattern::Single(0),
    };
    let channels = sim::sim_channels(&model.ss, &rig.channels);
    let source = sim::SimSource {
        name: "sim".into(),
        ss: model.ss,
        run,
        channels,
        pacing: crate::rig::Pacing::Max,
        seed: 7,
        start_ns: 0,
        block_rows: 500,
        oversample: 1,
    };
    let groups = source.groups();
    let (sink, got) = collect(0, SinkPolicy::Lossless);
    run_blocking(vec![Box::new(source)], vec![sink]);
    let blocks = std::mem::take(&mut got.lock().unwrap().blocks);
    (groups, blocks)
}

#[test]
fn simulated_source_has_the_rig_channels_with_their_noise_and_resolution() {
    let (groups, noisy) = simulate_channels(&bench_rig(true));
    let (_, clean) = simulate_channels(&bench_rig(false));
    let names: Vec<&str> = groups[0].channels.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["a_base", "a_top", "a_bottom", "v_load"]);
    let values = |b: &[SampleBlock]| {
        b.iter()
            .flat_map(|b| b.values.clone())
            .collect::<Vec<f64>>()
    };
    let (noisy, clean) = (values(&noisy), values(&clean));
    assert_eq!(noisy.len(), 20001 * 4);
    for (c, (want, resolution)) in [(0.05, 0.0), (0.05, 0.0), (0.05, 0.0), (0.002, 0.0001)]
        .into_iter()
        .enumerate()
    {
        let diff: Vec<f64> = noisy
            .iter()
            .zip(&clean)
            .skip(c)
            .step_by(4)
            .map(|(a, b)| a - b)
            .collect();
        let rms = (diff.iter().map(|d| d * d).sum::<f64>() / diff.len() as f64).sqrt();
        // Quantisation to `resolution` adds resolution^2 / 12 of variance.
        let expect = (want * want + resolution * resolution / 12.0f64).sqrt();
        assert!(
            (rms - expect).abs() < 0.03 * expect,
            "{}: noise {rms}, configured {want}",
            names[c]
        );
        if resolution > 0.0 {
            for v in noisy.iter().skip(c).step_by(4) {
                let steps = v / resolution;
                assert!(
                    (steps - steps.round()).abs() < 1e-6,
                    "{v} is not a multiple of {resolution}"
                );
            }
        }
    }
    // The noiseless channels are the model's outputs: voltage and top
    // acceleration of the same run are not all zero.
    assert!(clean.iter().skip(3).step_by(4).any(|v| v.abs() > 1e-4));
}

/// The thesis rig without channels: the simulated source records every
/// model output, base displacement included.
fn thesis_sim() -> (crate::rig::Rig, Vec<ChannelGroup>, Vec<SampleBlock>) {
    let rig = crate::rig::Rig::parse(
        include_str!("../../rigs/thesis-2dof-halbach.toml"),
        "thesis",
        &[],
    )
    .unwrap();
    let (groups, blocks) = simulate_channels(&rig);
    (rig, groups, blocks)
}

/// `blocks` through `rig`'s model overlay into a memory view thinned to
/// `max_points_per_s`; what the view holds.
fn overlay_view(
    (rig, groups, blocks): &(crate::rig::Rig, Vec<ChannelGroup>, Vec<SampleBlock>),
    max_points_per_s: Option<f64>,
) -> crate::viewer::readback::Readback {
    use crate::viewer::{RerunSink, ViewerOptions, ViewerTarget};
    let groups = groups.as_slice();
    let options = ViewerOptions {
        max_points_per_s,
        spectrum_window_s: 0.0,
        ..ViewerOptions::default()
    };
    let view = RerunSink::new(groups, &ViewerTarget::Memory, &options).unwrap();
    let storage = view.memory().unwrap();
    let mut overlay = overlay::OverlaySink::new(rig, groups, Arc::new(view.handle()))
        .expect("a base displacement is recorded");
    for b in blocks {
        overlay.write_block(b).unwrap();
    }
    Box::new(overlay).finish().unwrap();
    view.finish_view().unwrap();
    crate::viewer::readback::Readback::from_msgs(storage.take())
}

#[test]
fn model_overlay_predicts_the_measured_channels() {
    let r = overlay_view(&thesis_sim(), None);
    let model = &r.series["/model/voltage_v"];
    let residual = &r.series["/residual/voltage_v"];
    // The view is lossy: what its queue cannot take is dropped and
    // counted, so not every sample need arrive; what arrives must be right.
    assert!(
        model.len() > 2000 && model.len() <= 20001,
        "{} model points",
        model.len()
    );
    // Same model, same input, same start at rest: the overlay reproduces
    // the simulated voltage (the tyre-damper velocity is differenced, so
    // accelerations differ slightly; the voltage does not depend on it).
    let peak = model.iter().map(|(_, v)| v.abs()).fold(0.0, f64::max);
    let worst = residual.iter().map(|(_, v)| v.abs()).fold(0.0, f64::max);
    assert!(
        peak > 1e-3 && worst < 1e-9 * peak.max(1.0),
        "peak {peak}, worst residual {worst}"
    );
    assert!(r.series.contains_key("/model/top_acceleration_m_per_s2"));
}

#[test]
fn live_frf_estimate_matches_the_model_frf() {
    let sim = thesis_sim();
    let r = overlay_view(&sim, Some(100.0));
    let (rig, groups, blocks) = &sim;
    assert!(
        r.spectra
            .get("/frf/voltage_v/magnitude")
            .copied()
            .unwrap_or(0)
            >= 1,
        "{:?}",
        r.spectra.keys()
    );
    // What the view shows: H1 from the recorded base displacement to the
    // voltage agrees with the model's FRF where the coherence is high.
    let n = groups[0].channels.len();
    let col = |name: &str| {
        let c = groups[0]
            .channels
            .iter()
            .position(|ch| ch.name == name)
            .unwrap();
        blocks
            .iter()
            .flat_map(|b| b.values.chunks(n).map(move |row| row[c]))
            .collect::<Vec<f64>>()
    };
    let (u, v) = (col("base_displacement_m"), col("voltage_v"));
    let est = crate::identify::welch_h1(&u, &v, 2000.0, 4096);
    let model = crate::model::Model::from_rig(rig).unwrap();
    let row = model.ss.voltage_index(0);
    let mut checked = 0;
    for (i, f) in est.freq_hz.iter().enumerate() {
        if (2.0..30.0).contains(f) && est.coherence[i] > 0.99 {
            let h =
                crate::model::frf::response(&model.ss, &crate::model::InputPattern::Single(0), *f)
                    [row]
                    .norm();
            assert!(
                (est.h[i].norm() - h).abs() < 0.05 * h,
                "{f} Hz: H1 {} vs model {h}",
                est.h[i].norm()
            );
            checked += 1;
        }
    }
    assert!(checked > 30, "only {checked} coherent bins");
}
