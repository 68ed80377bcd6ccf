//! The bugs the five paced source loops drifted into, each pinned by a test
//! that failed before the runner took the loops over: replay sleeping
//! through a stop across a gap, serial drops counted as delivered, sources
//! that never finished their output, and the last block lost at the end of
//! a duration.

use super::replay::{ReplayOptions, ReplaySource};
use super::*;
use crate::acquire::{Overflow, Stop};
use crate::recording::{
    ChannelInfo, RecordingMeta, RecordingOptions, RecordingReader, RecordingWriter, SampleBlock,
};
use std::io::Cursor;
use std::sync::Mutex;
use std::time::Duration;

fn one_group() -> Vec<ChannelGroup> {
    vec![ChannelGroup {
        name: "g".into(),
        channels: vec![ChannelInfo::new("x", "count", "1")],
    }]
}

/// `rows` rows numbered from `seq`, 1 ms apart from `t0_ns`.
fn block(seq: u64, t0_ns: i64, rows: usize) -> SampleBlock {
    let mut b = SampleBlock::new(0, seq, 0);
    for k in 0..rows {
        b.push_row(t0_ns + k as i64 * 1_000_000, &[(seq + k as u64) as f64]);
    }
    b
}

fn recording(blocks: &[SampleBlock]) -> RecordingReader<Cursor<Vec<u8>>> {
    let meta = RecordingMeta {
        rig_name: "drift".into(),
        ..Default::default()
    };
    let mut w = RecordingWriter::new(
        Cursor::new(Vec::new()),
        &one_group(),
        &meta,
        RecordingOptions::default(),
    )
    .unwrap();
    for b in blocks {
        Sink::write_block(&mut w, b).unwrap();
    }
    RecordingReader::open(Cursor::new(w.finish().unwrap().into_inner())).unwrap()
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

/// Collects what reaches it, optionally slowly (a lossless sink that falls
/// behind).
#[derive(Clone, Default)]
struct Collected(Arc<Mutex<(Vec<SampleBlock>, Vec<Event>)>>);

struct Collect {
    into: Collected,
    delay: Duration,
    /// Hold the first block until this says go (or is dropped): a sink
    /// that falls behind for certain, whatever the machine's load.
    gate: Option<std::sync::mpsc::Receiver<()>>,
}

impl Sink for Collect {
    type Error = std::convert::Infallible;

    fn write_block(&mut self, block: &SampleBlock) -> Result<(), std::convert::Infallible> {
        if let Some(gate) = self.gate.take() {
            let _ = gate.recv();
        }
        std::thread::sleep(self.delay);
        self.into.0.lock().unwrap().0.push(block.clone());
        Ok(())
    }
    fn write_event(&mut self, event: &Event) -> Result<(), std::convert::Infallible> {
        self.into.0.lock().unwrap().1.push(event.clone());
        Ok(())
    }
    fn finish(self: Box<Self>) -> Result<String, std::convert::Infallible> {
        Ok("collected".into())
    }
}

fn collect(delay: Duration) -> (SinkSpec, Collected) {
    gated_collect(delay, None)
}

fn gated_collect(
    delay: Duration,
    gate: Option<std::sync::mpsc::Receiver<()>>,
) -> (SinkSpec, Collected) {
    let into = Collected::default();
    let spec = SinkSpec {
        name: "collect".into(),
        policy: SinkPolicy::Lossless,
        sink: Box::new(Collect {
            into: into.clone(),
            delay,
            gate,
        }),
    };
    (spec, into)
}

/// Before: the pacing loop slept until the next item was due and looked at
/// the stop signal only between items, so Ctrl-C during an hour-long gap
/// waited an hour, and then still sent the item after the gap.
#[test]
fn replay_stops_at_once_across_a_gap() {
    let hour_ns = 3_600_000_000_000;
    let reader = recording(&[block(0, 0, 10), block(10, hour_ns, 10)]);
    let source: Box<dyn Source> = Box::new(ReplaySource {
        name: "replay".into(),
        reader,
        options: ReplayOptions {
            speed: Some(1.0),
            from_s: None,
            to_s: None,
        },
    });
    let (sink, got) = collect(Duration::ZERO);
    let report = runtime().block_on(async {
        let (stop_tx, stop) = Stop::new();
        let stats = Arc::new(LiveStats::default());
        let run = tokio::spawn(run(
            vec![source],
            vec![sink],
            stop_tx.clone(),
            stop,
            stats.clone(),
        ));
        // Stop once the first block has been routed (a guard against a
        // hang, not a speed check).
        for _ in 0..2000 {
            if stats.rows().first().copied() == Some(10) {
                break;
            }
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        stop_tx.send(true).unwrap();
        tokio::time::timeout(Duration::from_secs(60), run).await
    });
    let report = report
        .expect("replay slept through the stop across an hour-long gap")
        .unwrap()
        .unwrap();
    let rows: usize = got.0.lock().unwrap().0.iter().map(|b| b.rows()).sum();
    assert_eq!(rows, 10, "nothing after the gap once stopped");
    assert_eq!(report.sources[0].rows, 10);
}

/// Rows the sink got, and rows the Drop events it got say were lost.
fn kept_and_dropped(got: &Collected) -> (u64, u64) {
    let (blocks, events) = std::mem::take(&mut *got.0.lock().unwrap());
    let kept: u64 = blocks.iter().map(|b| b.rows() as u64).sum();
    let dropped: u64 = events
        .iter()
        .filter(|e| e.kind == EventKind::Drop)
        .map(|e| e.count)
        .sum();
    (kept, dropped)
}

/// A source that overflows its output and returns without `finish`, as
/// the WAV, CSV and replay loops did.
struct Unfinished {
    blocks: u64,
}

impl Source for Unfinished {
    fn name(&self) -> String {
        "unfinished".into()
    }
    fn groups(&self) -> Vec<ChannelGroup> {
        one_group()
    }
    fn overflow(&self) -> Overflow {
        Overflow::DropAndCount
    }
    fn run(self: Box<Self>, mut feed: Feed) -> SourceRun {
        Box::pin(async move {
            for k in 0..self.blocks {
                let mut b = block(k * 10, k as i64 * 10_000_000, 10);
                b.group = feed.group_base;
                // No yield: the queue fills and the last blocks drop.
                let _ = feed.out.block(b).await;
            }
            Ok(SourceReport::named("unfinished"))
        })
    }
}

/// Before: a drop still pending when a source returned without calling
/// `finish` never became a Drop event, so the recording did not say that
/// the last rows were lost.
#[test]
fn the_runner_finishes_every_source_output() {
    let (sink, got) = collect(Duration::from_millis(2));
    let report = runtime().block_on(async {
        let (stop_tx, stop) = Stop::new();
        let source: Box<dyn Source> = Box::new(Unfinished { blocks: 400 });
        run(vec![source], vec![sink], stop_tx, stop, Default::default())
            .await
            .unwrap()
    });
    let (kept, dropped) = kept_and_dropped(&got);
    assert_eq!(kept + dropped, 4000, "every row is kept or a Drop event");
    assert!(dropped > 0, "the test needs drops: {kept} rows kept");
    let r = &report.sources[0];
    assert_eq!((r.rows, r.dropped_rows), (kept, dropped), "{r:?}");
}

/// A serial board through a pty pair, into a sink too slow for it.
/// Before: the serial source reported the rows it had decoded as
/// delivered, dropped ones included.
#[test]
fn serial_drops_are_not_counted_as_delivered() {
    use serialport::{SerialPort, TTYPort};
    use std::io::Write;
    let (mut master, slave) = TTYPort::pair().expect("a pty pair");
    master.set_timeout(Duration::from_secs(10)).unwrap();
    let port = slave.name().expect("the pty has a name");
    let spec = crate::rig::SourceSpec {
        name: "board".into(),
        kind: crate::rig::SourceKind::Serial {
            port,
            baud: 115_200,
            delimiter: crate::rig::Delimiter::Comma,
            header: false,
            time_field: None,
            time_unit: crate::rig::TimeUnit::S,
        },
        pacing: crate::rig::Pacing::Realtime,
        origin: crate::rig::Origin::Override {
            argument: "test".into(),
        },
    };
    let channel = crate::rig::Channel {
        name: "x".into(),
        quantity: "voltage".into(),
        unit: "V".into(),
        scale: 1.0,
        offset: 0.0,
        harvester: 0,
        description: String::new(),
        source: Some("board".into()),
        noise_rms: 0.0,
        resolution: 0.0,
        mapping: crate::rig::ChannelMapping {
            field: Some(crate::rig::FieldRef::Index(1)),
            ..Default::default()
        },
        origin: crate::rig::Origin::Override {
            argument: "test".into(),
        },
    };
    let source: Box<dyn Source> = Box::new(files::SerialSource {
        spec,
        channels: vec![channel],
    });
    let lines = 60_000u64;
    // The sink holds its first block until the device has sent every
    // line: the queues fill and the source must drop.
    let (go, gate) = std::sync::mpsc::channel();
    let (sink, got) = gated_collect(Duration::ZERO, Some(gate));
    let report = runtime().block_on(async {
        let (stop_tx, stop) = Stop::new();
        let run = tokio::spawn(run(
            vec![source],
            vec![sink],
            stop_tx.clone(),
            stop,
            Default::default(),
        ));
        let writer = tokio::task::spawn_blocking(move || {
            // Let the source open the port first.
            std::thread::sleep(Duration::from_millis(300));
            master.write_all(b"\n").unwrap();
            for k in 0..lines {
                master.write_all(format!("{k},{k}\n").as_bytes()).unwrap();
            }
            // Settle: let the source read what is in the pty.
            std::thread::sleep(Duration::from_millis(1000));
            let _ = go.send(());
            (master, slave)
        });
        let _ports = writer.await.unwrap();
        stop_tx.send(true).unwrap();
        run.await.unwrap().unwrap()
    });
    let (kept, dropped) = kept_and_dropped(&got);
    let r = &report.sources[0];
    assert!(r.dropped_rows > 0, "the test needs drops: {r:?}");
    assert_eq!(r.dropped_rows, dropped, "{r:?}");
    assert_eq!(r.rows, kept, "rows delivered, not decoded: {r:?}");
}
