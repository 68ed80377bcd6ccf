//! The sink end to end: blocks in, rerun's own messages (memory sink or
//! `.rrd` file) back out, compared with what went in.

use super::readback::Readback;
use super::*;
use crate::pipeline::Sink;
use crate::recording::{ChannelGroup, ChannelInfo, Event, SampleBlock};
use rand::{RngExt, SeedableRng};
use std::time::Duration;

const FS: f64 = 2000.0;

fn groups() -> Vec<ChannelGroup> {
    vec![ChannelGroup {
        name: "daq".into(),
        channels: vec![
            ChannelInfo::new("zb", "base_displacement", "m"),
            ChannelInfo::new("u", "voltage", "V"),
        ],
    }]
}

fn options() -> ViewerOptions {
    ViewerOptions {
        max_points_per_s: None,
        // Every computed point too, to compare them one by one.
        saved_computed_points_per_s: None,
        loads_ohm: [("u".to_string(), 50.0)].into(),
        spectrum_window_s: 2.0,
        spectrum_every_s: 1.0,
        flush_timeout: Duration::from_secs(30),
        ..ViewerOptions::default()
    }
}

/// `seconds` of a 7 Hz sine plus noise at 2 kHz, in blocks of 200 rows.
fn blocks(seconds: f64) -> Vec<SampleBlock> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let n = (seconds * FS) as usize;
    let mut out = Vec::new();
    for start in (0..n).step_by(200) {
        let mut b = SampleBlock::new(0, start as u64, 0);
        for k in start..(start + 200).min(n) {
            let t = k as f64 / FS;
            let s = (2.0 * std::f64::consts::PI * 7.0 * t).sin();
            let noise = rng.random_range(-0.05..0.05);
            b.push_row(
                (t * 1e9).round() as i64,
                &[1e-3 * s + 1e-5 * noise, 2.0 * s + noise],
            );
        }
        out.push(b);
    }
    out
}

fn run(sink: &mut RerunSink, blocks: &[SampleBlock]) {
    for b in blocks {
        sink.write_block(b).unwrap();
    }
}

fn column(blocks: &[SampleBlock], c: usize) -> Vec<(i64, f64)> {
    blocks
        .iter()
        .flat_map(|b| b.t_source_ns.iter().copied().zip(b.column(c, 2)))
        .collect()
}

#[test]
fn memory_view_holds_every_sample_on_the_time_timeline() {
    let mut sink = RerunSink::new(&groups(), &ViewerTarget::Memory, &options()).unwrap();
    let storage = sink.memory().unwrap();
    let input = blocks(5.0);
    run(&mut sink, &input);
    let ev = Event::drop(1_000_000_000, 0, 10, 19);
    sink.write_event(&ev).unwrap();
    let done = sink.finish_view().unwrap();
    assert_eq!(done.outcome, FlushOutcome::Flushed);
    assert_eq!(done.stats.points_dropped, 0);
    let r = Readback::from_msgs(storage.take());

    assert!(
        r.timelines.contains(&"time".to_string()),
        "{:?}",
        r.timelines
    );
    assert_eq!(r.series["/signals/zb"], column(&input, 0));
    assert_eq!(r.series["/signals/u"], column(&input, 1));
    assert_eq!(r.names["/signals/u"], "u [V]");
    assert_eq!(r.names["/model/u"], "u model [V]");
    // Derived: power u^2/R, energy rising, one point per sample.
    let p = &r.series["/derived/u_power"];
    assert_eq!(p.len(), input.len() * 200);
    for ((t, p), (tu, u)) in p.iter().zip(column(&input, 1)) {
        assert_eq!(*t, tu);
        assert!((p - u * u / 50.0).abs() < 1e-12);
    }
    let e = &r.series["/derived/u_energy"];
    assert!(e.windows(2).all(|w| w[1].1 >= w[0].1));
    // Mean power of 2 V amplitude on 50 ohm: 0.04 W, over 5 s: 0.2 J.
    let e_end = e.last().unwrap().1;
    assert!((e_end - 0.2).abs() < 0.01, "energy {e_end}");
    assert_eq!(r.names["/derived/u_power"], "u_power [W]");
    // Events log and spectra.
    assert!(
        r.texts
            .iter()
            .any(|(t, s)| *t == 1_000_000_000 && s.contains("DROP") && s.contains("10 samples")),
        "{:?}",
        r.texts
    );
    let spectra = r.spectra.get("/spectra/u").copied().unwrap_or(0);
    assert!((3..=5).contains(&spectra), "{spectra} spectra");
    assert!(r.blueprint_chunks > 0, "a blueprint was sent");
}

#[test]
fn rrd_file_reads_back_with_overlays_residuals_and_parameters() {
    let dir = std::env::temp_dir().join(format!("rigscope-view-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("overlay.rrd");
    let mut sink =
        RerunSink::new(&groups(), &ViewerTarget::Save(path.clone()), &options()).unwrap();
    let input = blocks(1.0);
    run(&mut sink, &input);
    let measured: Vec<(i64, f64)> = column(&input, 1);
    let t: Vec<i64> = measured.iter().map(|p| p.0).collect();
    let y: Vec<f64> = measured.iter().map(|p| p.1).collect();
    let model: Vec<f64> = t
        .iter()
        .map(|&t| 2.0 * (2.0 * std::f64::consts::PI * 7.0 * t as f64 / 1e9).sin())
        .collect();
    sink.log_overlay("u", &t, &model, &y).unwrap();
    let e = sink
        .log_overlay("nope", &t, &model, &y)
        .unwrap_err()
        .to_string();
    assert!(e.contains("zb, u"), "{e}");
    assert!(sink.log_overlay("u", &t, &model[1..], &y).is_err());
    let handle = sink.handle();
    handle.log_parameter("k_n_per_m", 500_000_000, 1200.0, 1100.0, 1300.0);
    handle.log_parameter("k_n_per_m", 1_000_000_000, 1210.0, 1150.0, 1270.0);
    // A saved view's finish waits for every handle to go.
    drop(handle);
    let done = Box::new(sink).finish().unwrap();
    assert!(done.contains("flushed"), "{done}");

    let r = Readback::from_rrd(&path);
    assert_eq!(r.series["/signals/u"], measured);
    let m = &r.series["/model/u"];
    let res = &r.series["/residual/u"];
    assert_eq!(m.len(), t.len());
    for ((k, (tm, mv)), (tr, rv)) in m.iter().enumerate().zip(res) {
        assert_eq!((*tm, *tr), (t[k], t[k]));
        assert_eq!(*mv, model[k]);
        assert!((rv - (y[k] - model[k])).abs() < 1e-15);
    }
    assert_eq!(r.names["/residual/u"], "u residual [V]");
    assert_eq!(
        r.series["/params/k_n_per_m/value"],
        vec![(500_000_000, 1200.0), (1_000_000_000, 1210.0)]
    );
    assert_eq!(r.series["/params/k_n_per_m/hi"][1], (1_000_000_000, 1270.0));
    assert_eq!(r.names["/params/k_n_per_m/lo"], "k_n_per_m 95 % lo");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_loose_first_band_is_drawn_within_the_value_so_later_estimates_stay_readable() {
    // Before: a first fit's band of 2.8 +- 1000 stretched the parameter's
    // axis to 1000 and every later estimate lay flat on its floor.
    let sink = RerunSink::new(&groups(), &ViewerTarget::Memory, &options()).unwrap();
    let storage = sink.memory().unwrap();
    let handle = sink.handle();
    handle.log_parameter("bl_tm", 0, 2.8, -997.2, 1002.8);
    handle.log_parameter("bl_tm", 1_000_000_000, 2.79, 2.7, 2.9);
    drop(handle);
    sink.finish_view().unwrap();
    let r = Readback::from_msgs(storage.take());
    assert_eq!(
        r.series["/params/bl_tm/hi"],
        vec![(0, 5.6), (1_000_000_000, 2.9)]
    );
    assert_eq!(
        r.series["/params/bl_tm/lo"],
        vec![(0, 0.0), (1_000_000_000, 2.7)]
    );
    assert_eq!(r.series["/params/bl_tm/value"][0], (0, 2.8));
}

#[test]
fn decimated_view_keeps_the_extremes_of_every_bucket() {
    let opts = ViewerOptions {
        max_points_per_s: Some(200.0), // 2 kHz -> buckets of 20
        ..options()
    };
    let mut sink = RerunSink::new(&groups(), &ViewerTarget::Memory, &opts).unwrap();
    let storage = sink.memory().unwrap();
    let input = blocks(2.0);
    run(&mut sink, &input);
    sink.finish_view().unwrap();
    let r = Readback::from_msgs(storage.take());
    let got = &r.series["/signals/u"];
    let all = column(&input, 1);
    assert!(got.len() <= all.len() / 10 + 2, "{} points", got.len());
    for bucket in all.chunks(20) {
        let lo = bucket.iter().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
        let hi = bucket.iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
        assert!(
            got.contains(lo) && got.contains(hi),
            "bucket at {}",
            bucket[0].0
        );
    }
}

#[test]
fn rows_the_router_dropped_are_counted_and_logged() {
    let mut sink = RerunSink::new(&groups(), &ViewerTarget::Memory, &options()).unwrap();
    let storage = sink.memory().unwrap();
    let input = blocks(1.0);
    // Skip the third block: 200 rows never reach the view.
    for (k, b) in input.iter().enumerate() {
        if k != 2 {
            sink.write_block(b).unwrap();
        }
    }
    let done = sink.finish_view().unwrap();
    assert_eq!(done.stats.rows_missed, 200);
    assert_eq!(done.stats.behind_factor, 2);
    let r = Readback::from_msgs(storage.take());
    assert!(
        r.texts
            .iter()
            .any(|(_, s)| s.contains("200 rows not shown") && s.contains("seq 400..=599")),
        "{:?}",
        r.texts
    );
}

#[test]
fn spawn_without_a_viewer_falls_back_to_a_file_and_says_how_to_open_it() {
    let path =
        std::env::temp_dir().join(format!("rigscope-view-fallback-{}.rrd", std::process::id()));
    let opts = ViewerOptions {
        rerun_executable: Some("/nonexistent/rerun".into()),
        fallback_rrd: path.clone(),
        ..options()
    };
    let mut sink = RerunSink::new(&groups(), &ViewerTarget::Spawn, &opts).unwrap();
    let notice = sink.notice().unwrap().to_string();
    assert!(notice.contains("pip install rerun-sdk==0.36.3"), "{notice}");
    assert!(
        notice.contains(&format!("rerun {}", path.display())),
        "{notice}"
    );
    run(&mut sink, &blocks(0.5));
    let done = sink.finish_view().unwrap();
    assert_eq!(done.file.as_deref(), Some(path.as_path()));
    let r = Readback::from_rrd(&path);
    assert_eq!(r.series["/signals/zb"].len(), 1000);
    std::fs::remove_file(&path).ok();
}

/// A viewer that accepts the connection and then never reads, or nothing
/// listening at all: `finish` takes the timeout path instead of waiting.
#[test]
fn a_stalled_or_missing_viewer_does_not_hold_up_finish() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let stalled = listener.local_addr().unwrap().port();
    let accepted = std::thread::spawn(move || {
        // Keep the connection open and unread until the test ends.
        let conn = listener.accept().map(|(c, _)| c);
        std::thread::sleep(Duration::from_secs(5));
        drop(conn);
    });
    let missing = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap().port()
    };
    for port in [stalled, missing] {
        let opts = ViewerOptions {
            flush_timeout: Duration::from_millis(300),
            ..options()
        };
        let url = format!("rerun+http://127.0.0.1:{port}/proxy");
        let mut sink = RerunSink::new(&groups(), &ViewerTarget::Connect(Some(url)), &opts).unwrap();
        run(&mut sink, &blocks(3.0));
        // The timeout path taken is what shows it did not wait (no
        // assertion on the clock: see STYLE.md).
        let done = sink.finish_view().unwrap();
        assert_eq!(done.outcome, FlushOutcome::TimedOut, "port {port}");
        assert!(done.summary().contains("did not answer"));
    }
    drop(accepted);
}

/// Writes a 10 s demo stream (7 Hz sine + noise at 2 kHz, two channels,
/// events, an overlay and a parameter) to `$RIGSCOPE_VIEW_DEMO` (default
/// `/tmp/x.rrd`), to look at with `rerun /tmp/x.rrd`.
#[test]
#[ignore = "writes a demo .rrd for looking at in the viewer"]
fn write_demo_rrd() {
    let path = std::env::var("RIGSCOPE_VIEW_DEMO").unwrap_or_else(|_| "/tmp/x.rrd".into());
    let opts = ViewerOptions {
        force: true,
        ..options()
    };
    let mut sink =
        RerunSink::new(&groups(), &ViewerTarget::Save(path.clone().into()), &opts).unwrap();
    let input = blocks(10.0);
    for (k, b) in input.iter().enumerate() {
        sink.write_block(b).unwrap();
        let t = b.t_source_ns[0];
        if k == 20 {
            sink.write_event(&Event::drop(t, 0, b.first_seq, b.first_seq + 49))
                .unwrap();
        }
        if k == 50 {
            let e = Event {
                t_ns: t,
                kind: crate::recording::EventKind::Reconnect,
                group: Some(0),
                count: 1,
                message: "serial0 reconnected after 0.2 s".into(),
            };
            sink.write_event(&e).unwrap();
        }
        if k % 10 == 9 {
            let s = k as f64 / 100.0;
            sink.log_parameter(
                "f_n_hz",
                t,
                7.0 + 0.3 / (1.0 + s),
                6.5 + s / 20.0,
                7.6 - s / 20.0,
            );
        }
    }
    let u = column(&input, 1);
    let t: Vec<i64> = u.iter().map(|p| p.0).collect();
    let y: Vec<f64> = u.iter().map(|p| p.1).collect();
    let model: Vec<f64> = t
        .iter()
        .map(|&t| 1.9 * (2.0 * std::f64::consts::PI * 7.0 * t as f64 / 1e9).sin())
        .collect();
    sink.log_overlay("u", &t, &model, &y).unwrap();
    let done = Box::new(sink).finish().unwrap();
    println!("{done}");
}

/// Through the real pipeline: a source of blocks, a saved view as a
/// lossless sink; everything the source sent reaches the `.rrd`.
#[test]
fn saved_view_runs_as_a_lossless_pipeline_sink() {
    use crate::acquire::Stop;
    use crate::pipeline::{self, Feed, Source, SourceReport, SourceRun};
    struct Blocks(Vec<SampleBlock>);
    impl Source for Blocks {
        fn name(&self) -> String {
            "daq".into()
        }
        fn groups(&self) -> Vec<ChannelGroup> {
            groups()
        }
        fn run(self: Box<Self>, mut feed: Feed) -> SourceRun {
            Box::pin(async move {
                for b in self.0 {
                    assert!(feed.block(b, None).await, "the pipeline took the block");
                }
                Ok(SourceReport::default())
            })
        }
    }
    let path =
        std::env::temp_dir().join(format!("rigscope-view-pipeline-{}.rrd", std::process::id()));
    let view = live_view(&groups(), &ViewerTarget::Save(path.clone()), &options()).unwrap();
    assert_eq!(view.spec.policy, crate::pipeline::SinkPolicy::Lossless);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let report = rt.block_on(async {
        let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
        let stop = Stop(stop_rx);
        let stats = std::sync::Arc::new(pipeline::LiveStats::default());
        pipeline::run(
            vec![Box::new(Blocks(blocks(1.0)))],
            vec![view.spec],
            stop_tx,
            stop,
            stats,
        )
        .await
    });
    let report = report.unwrap();
    let (name, summary) = &report.sinks[0];
    assert_eq!(name, "rerun");
    let summary = summary.as_ref().unwrap();
    assert!(summary.contains("flushed"), "{summary}");
    assert_eq!(report.lossy_drops[0].1, 0);
    let r = Readback::from_rrd(&path);
    assert_eq!(r.series["/signals/u"].len(), 2000);
    std::fs::remove_file(&path).ok();
}

#[test]
fn an_existing_rrd_needs_force_and_is_written_under_a_partial_name() {
    let dir = std::env::temp_dir().join(format!("rigscope-view-force-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("v.rrd");
    std::fs::write(&path, b"keep me").unwrap();
    let target = ViewerTarget::Save(path.clone());
    let e = RerunSink::new(&groups(), &target, &options())
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("already exists; pass --force"), "{e}");
    assert_eq!(std::fs::read(&path).unwrap(), b"keep me");
    let opts = ViewerOptions {
        force: true,
        ..options()
    };
    let mut sink = RerunSink::new(&groups(), &target, &opts).unwrap();
    run(&mut sink, &blocks(0.5));
    let partial = dir.join(".v.rrd.partial");
    assert!(partial.exists(), "written as .v.rrd.partial until finished");
    sink.finish_view().unwrap();
    assert!(!partial.exists());
    assert_eq!(Readback::from_rrd(&path).series["/signals/u"].len(), 1000);
    std::fs::remove_dir_all(&dir).ok();
}

/// A `rerun` that starts and exits at once (no GPU, a bad driver): the
/// view goes to the fallback file, and the notice says why and where.
#[test]
#[cfg(unix)]
fn spawn_of_a_viewer_that_exits_at_once_falls_back_to_a_file() {
    use std::os::unix::fs::PermissionsExt;
    let dir = std::env::temp_dir().join(format!("rigscope-view-dead-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let exe = dir.join("rerun");
    std::fs::write(&exe, "#!/bin/sh\necho 'no GPU' >&2\nexit 1\n").unwrap();
    std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
    let path = dir.join("fallback.rrd");
    let port = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap().port()
    };
    let opts = ViewerOptions {
        rerun_executable: Some(exe.display().to_string()),
        fallback_rrd: path.clone(),
        spawn_port: port,
        spawn_wait: Duration::from_millis(800),
        ..options()
    };
    let mut sink = RerunSink::new(&groups(), &ViewerTarget::Spawn, &opts).unwrap();
    let notice = sink.notice().expect("a notice").to_string();
    assert!(notice.contains("did not start"), "{notice}");
    assert!(
        notice.contains(&format!("rerun {}", path.display())),
        "{notice}"
    );
    assert!(sink.is_lossless(), "the fallback file holds every sample");
    run(&mut sink, &blocks(0.5));
    let done = sink.finish_view().unwrap();
    assert_eq!(done.outcome, FlushOutcome::Flushed);
    assert_eq!(Readback::from_rrd(&path).series["/signals/zb"].len(), 1000);
    std::fs::remove_dir_all(&dir).ok();
}

/// A model overlay sent 10 rows at a time (a real-time source) reaches
/// the file in a few large chunks, not one per call.
#[test]
fn overlays_sent_in_small_pieces_are_written_in_large_chunks() {
    let dir = std::env::temp_dir().join(format!("rigscope-view-chunks-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("c.rrd");
    let mut sink =
        RerunSink::new(&groups(), &ViewerTarget::Save(path.clone()), &options()).unwrap();
    let input = blocks(12.0);
    run(&mut sink, &input);
    let u = column(&input, 1);
    let handle = sink.handle();
    for piece in u.chunks(10) {
        let t: Vec<i64> = piece.iter().map(|p| p.0).collect();
        let y: Vec<f64> = piece.iter().map(|p| p.1).collect();
        handle.log_overlay("u", &t, &y, &y).unwrap();
    }
    drop(handle);
    sink.finish_view().unwrap();
    let file = std::fs::File::open(&path).unwrap();
    let decoder =
        rerun::external::re_log_encoding::DecoderApp::decode_lazy(std::io::BufReader::new(file));
    let mut model_chunks = 0;
    let mut rows = 0;
    for msg in decoder {
        if let rerun::log::LogMsg::ArrowMsg(_, arrow) = msg.unwrap() {
            let chunk = rerun::log::Chunk::from_arrow_msg(&arrow).unwrap();
            // (the static style chunk has no time)
            if chunk.entity_path().to_string() == "/model/u" && !chunk.is_static() {
                model_chunks += 1;
                rows += chunk.num_rows();
            }
        }
    }
    assert_eq!(rows, u.len());
    // 24,000 rows over 12 s: one chunk per 10 s of data (2400 calls).
    assert!(model_chunks <= 3, "{model_chunks} chunks");
    std::fs::remove_dir_all(&dir).ok();
}

/// A saved view holds every sample; its computed series (derived,
/// model, residual) are thinned to a min/max envelope that keeps every
/// bucket's extremes.
#[test]
fn saved_view_keeps_every_sample_and_thins_computed_series() {
    let dir = std::env::temp_dir().join(format!("rigscope-view-thin-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("t.rrd");
    let opts = ViewerOptions {
        saved_computed_points_per_s: Some(200.0), // 2 kHz: buckets of 20
        ..options()
    };
    let mut sink = RerunSink::new(&groups(), &ViewerTarget::Save(path.clone()), &opts).unwrap();
    let input = blocks(2.0);
    run(&mut sink, &input);
    let u = column(&input, 1);
    let t: Vec<i64> = u.iter().map(|p| p.0).collect();
    let y: Vec<f64> = u.iter().map(|p| p.1).collect();
    sink.log_overlay("u", &t, &y, &y).unwrap();
    sink.finish_view().unwrap();
    let r = Readback::from_rrd(&path);
    assert_eq!(r.series["/signals/u"], u);
    assert_eq!(r.series["/signals/zb"], column(&input, 0));
    let model = &r.series["/model/u"];
    assert!(model.len() <= u.len() / 10, "{} model points", model.len());
    let residual = &r.series["/residual/u"];
    assert!(
        residual.len() <= u.len() / 20,
        "{} residual points",
        residual.len()
    );
    for bucket in u.chunks(20) {
        let hi = bucket.iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
        assert!(model.contains(hi), "bucket at {}", bucket[0].0);
    }
    let power = &r.series["/derived/u_power"];
    assert!(power.len() <= u.len() / 20, "{} power points", power.len());
    let energy = &r.series["/derived/u_energy"];
    assert!(
        energy.len() <= u.len() / 100,
        "{} energy points",
        energy.len()
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The same from a real-time source: blocks and overlay pieces of 10
/// rows. Before, each piece was thinned on its own, which left two points
/// of every 10 rows whatever the share (the demo's energy had as many
/// points as its model overlay).
#[test]
fn computed_series_in_small_pieces_are_thinned_as_in_large_ones() {
    let dir = std::env::temp_dir().join(format!("rigscope-view-thin10-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("t.rrd");
    let opts = ViewerOptions {
        saved_computed_points_per_s: Some(200.0), // 2 kHz: buckets of 20
        ..options()
    };
    let mut sink = RerunSink::new(&groups(), &ViewerTarget::Save(path.clone()), &opts).unwrap();
    let input = blocks(2.0);
    let mut small = Vec::new();
    for b in &input {
        for k in (0..b.rows()).step_by(10) {
            let mut s = SampleBlock::new(0, b.first_seq + k as u64, 0);
            for r in k..(k + 10).min(b.rows()) {
                s.push_row(b.t_source_ns[r], &b.values[2 * r..2 * r + 2]);
            }
            small.push(s);
        }
    }
    run(&mut sink, &small);
    let u = column(&input, 1);
    let handle = sink.handle();
    for piece in u.chunks(10) {
        let t: Vec<i64> = piece.iter().map(|p| p.0).collect();
        let y: Vec<f64> = piece.iter().map(|p| p.1).collect();
        let model: Vec<f64> = y.iter().map(|v| 0.9 * v).collect();
        handle.log_overlay("u", &t, &model, &y).unwrap();
    }
    drop(handle);
    sink.finish_view().unwrap();
    let r = Readback::from_rrd(&path);
    assert_eq!(r.series["/signals/u"], u, "every sample");
    let n = u.len();
    let counts = [
        ("/model/u", r.series["/model/u"].len(), n / 10),
        ("/residual/u", r.series["/residual/u"].len(), n / 40),
        (
            "/derived/u_power",
            r.series["/derived/u_power"].len(),
            n / 40,
        ),
        (
            "/derived/u_energy",
            r.series["/derived/u_energy"].len(),
            n / 200,
        ),
    ];
    for (name, got, most) in counts {
        assert!(got <= most + 2, "{name}: {got} points, at most {most}");
        assert!(
            got >= most / 2,
            "{name}: {got} points, expected about {most}"
        );
    }
    // Every bucket's extremes are still there.
    let model = &r.series["/model/u"];
    for bucket in u.chunks(20) {
        let hi = bucket.iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
        assert!(
            model.contains(&(hi.0, 0.9 * hi.1)),
            "bucket at {}",
            bucket[0].0
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A saved view at max speed (blocks as fast as they come) gets a fit for
/// every 2 s of data, as a real-time run would: the live fit waits for a
/// running fit instead of skipping the window. Before, `demo --max-speed
/// --viewer save=...` got 3 fits of 15.
#[test]
fn a_saved_view_gets_every_fit_however_fast_the_source() {
    use crate::identify::synth::{self, Recipe};
    use crate::identify::{BaseInput, LiveOptions};
    use crate::pipeline::live_fit::{LiveFitShared, LiveFitSink};
    let rig = crate::rig::Rig::parse(
        include_str!("../../rigs/thesis-2dof-halbach.toml"),
        "halbach",
        &[],
    )
    .expect("rig");
    let groups = vec![ChannelGroup {
        name: "daq".into(),
        channels: vec![
            ChannelInfo::new("zb", "base_displacement", "m"),
            ChannelInfo::new("u", "voltage", "V"),
            ChannelInfo::new("a", "top_acceleration", "m/s^2"),
        ],
    }];
    let quantities = ["voltage", "top_acceleration"];
    let d = synth::dataset(
        &rig,
        &Recipe {
            excitation: "random:from_hz=1,to_hz=40,rms_m=0.001,seed=5",
            duration_s: 12.0,
            skip_s: 0.0,
            rate_hz: 1000.0,
            input_kind: BaseInput::Displacement,
            quantities: &quantities,
            noise: 0.01,
            seed: 5,
        },
    );
    let dir = std::env::temp_dir().join(format!("rigscope-view-fits-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("f.rrd");
    let opts = ViewerOptions {
        params: vec!["bl_tm".into()],
        ..options()
    };
    let mut view = RerunSink::new(&groups, &ViewerTarget::Save(path.clone()), &opts).unwrap();
    let shared = std::sync::Arc::new(LiveFitShared::default());
    let mut fit = LiveFitSink::new(
        &rig,
        &groups,
        LiveOptions::default(),
        Some(std::sync::Arc::new(view.handle()) as crate::pipeline::view::SharedCanvas),
        shared.clone(),
    )
    .expect("fit sink");
    for b in synth::blocks(&d, 10) {
        fit.write_block(&b).unwrap();
        view.write_block(&b).unwrap();
    }
    Box::new(fit).finish().unwrap();
    view.finish_view().unwrap();
    let s = shared.state();
    // Due at 2, 4, ..., 12 s of data: 6 windows (the last one also ends
    // the data, so no extra final fit).
    assert_eq!(s.skipped, 0, "no window skipped");
    assert_eq!(s.submitted, 6, "{:?}", s.stats);
    assert_eq!(s.stats.fits + s.stats.failures, 6, "{:?}", s.stats);
    let r = Readback::from_rrd(&path);
    let values = r.series.get("/params/bl_tm/value").map_or(0, Vec::len);
    assert_eq!(values, s.stats.fits, "every fit in the saved view");
    std::fs::remove_dir_all(&dir).ok();
}

/// The view's errors are its own (`RerunSinkError`), not a recording's,
/// and reach the pipeline's report whole: a block of a group the view
/// does not have says it is the view's, and the report's `SinkError`
/// gives back the view's error. Before, the view returned
/// `RecordingError::UnknownGroup` ("the recording has 1 group(s)").
#[test]
fn the_views_errors_are_its_own_and_stay_whole() {
    let mut sink = RerunSink::new(&groups(), &ViewerTarget::Memory, &options()).unwrap();
    let mut b = blocks(0.1).remove(0);
    b.group = 3;
    let e = sink.write_block(&b).unwrap_err();
    assert!(
        matches!(
            e,
            RerunSinkError::UnknownGroup {
                group: 3,
                groups: 1
            }
        ),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "sample block for group 3, but the view has 1 group(s)"
    );
    let erased = crate::recording::SinkError::new(e);
    assert!(matches!(
        erased.downcast_ref::<RerunSinkError>(),
        Some(RerunSinkError::UnknownGroup { .. })
    ));
    Box::new(sink).finish().unwrap();
}
