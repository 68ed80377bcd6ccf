//! The serial source end to end through pseudo-terminals.
//!
//! A writer thread plays the device: ~3 s of sequence-numbered CSV lines at
//! 1 kHz into the master side of a pty, with injected garbage. The source
//! is given a *path*, a symlink to the pty's slave side, as it would be
//! given `/dev/serial/by-id/...`. The unplug is simulated as the kernel
//! does it: the symlink vanishes and the device side (master) closes, so
//! the source's read fails with a hang-up; 300 ms later a new pty appears
//! and the symlink points at it, as a re-enumerated USB device would. The
//! device sends nothing while unplugged, so every good line it sends must
//! arrive, exactly once and in order.

use rigscope::acquire::serial::run_serial_source;
use rigscope::acquire::{Overflow, SourceMessage, SourceOutput, Stop};
use rigscope::recording::{Event, EventKind};
use rigscope::rig::{
    Channel, ChannelMapping, Delimiter, FieldRef, Origin, Pacing, SourceKind, SourceSpec, TimeUnit,
};
use serialport::{SerialPort, TTYPort};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

const PHASE_LINES: u64 = 1500;
/// Lines replaced by injected bad ones (see `device_line`).
const REPLACED: [u64; 3] = [200, 300, 400];

fn origin(line: usize) -> Origin {
    Origin::File {
        origin: "rigs/pty.toml".into(),
        line,
        column: 1,
    }
}

fn channel(name: &str, field: usize, scale: f64, offset: f64) -> Channel {
    Channel {
        name: name.into(),
        quantity: "voltage".into(),
        unit: "V".into(),
        scale,
        offset,
        harvester: 0,
        description: String::new(),
        source: Some("serial0".into()),
        noise_rms: 0.0,
        resolution: 0.0,
        mapping: ChannelMapping {
            field: Some(FieldRef::Index(field)),
            ..ChannelMapping::default()
        },
        origin: origin(10 + field),
    }
}

/// What the device sends for line `seq`: `seq,t_s,a,b,c`, with injections.
fn device_line(seq: u64, rng: &mut u64) -> Vec<u8> {
    let good = format!(
        "{seq},{:.3},{:.1},1,-9.81",
        seq as f64 * 1e-3,
        seq as f64 * 0.5
    );
    let mut out = Vec::new();
    match seq {
        // Random bytes (no line end, invalid UTF-8), then the good line.
        100 => {
            out.push(0xff);
            for _ in 0..40 {
                *rng ^= *rng << 13;
                *rng ^= *rng >> 7;
                *rng ^= *rng << 17;
                let b = (*rng >> 24) as u8;
                out.push(if b == b'\n' || b == b'\r' { b'?' } else { b });
            }
            out.push(b'\n');
        }
        200 => return b"200,0.200,100.0\n".to_vec(), // too few fields
        300 => return b"300,0.300,1e5x,1,-9.81\n".to_vec(), // channel `a` unparsable
        // A line cut short runs into the next one: one bad line, 400 lost.
        400 => out.extend_from_slice(b"400,0.4"),
        700 => {
            out.extend_from_slice(&[b'7'; 5000]); // an over-long line
            out.push(b'\n');
        }
        _ => {}
    }
    out.extend_from_slice(good.as_bytes());
    // Some lines end in CR LF.
    out.extend_from_slice(if (500..600).contains(&seq) {
        b"\r\n"
    } else {
        b"\n"
    });
    out
}

fn write_all(port: &mut TTYPort, mut bytes: &[u8]) {
    while !bytes.is_empty() {
        match port.write(bytes) {
            Ok(n) => bytes = &bytes[n..],
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
            Err(e) => panic!("pty write: {e}"),
        }
    }
}

/// Send lines `range` at 1 kHz, 10 per 10 ms.
fn send_phase(master: &mut TTYPort, range: std::ops::Range<u64>, rng: &mut u64) {
    write_all(master, b"\n"); // the source resyncs to the first line end
    let start = Instant::now();
    for (k, seq) in range.enumerate() {
        write_all(master, &device_line(seq, rng));
        if k % 10 == 9 {
            let due = start + Duration::from_millis(k as u64 + 1);
            std::thread::sleep(due.saturating_duration_since(Instant::now()));
        }
    }
}

/// Wait until `counter >= want`; a guard against hangs, not an assertion.
fn wait_for(counter: &AtomicU64, want: u64) {
    let deadline = Instant::now() + Duration::from_secs(15);
    while counter.load(Ordering::SeqCst) < want && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn plug(link: &Path) -> (TTYPort, TTYPort) {
    let (mut master, slave) = TTYPort::pair().expect("open a pty pair");
    master.set_timeout(Duration::from_secs(5)).unwrap();
    let slave_path = slave.name().expect("pty slave has a name");
    std::os::unix::fs::symlink(slave_path, link).expect("symlink to the pty");
    (master, slave)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pty_lines_arrive_once_in_order_across_an_unplug() {
    let dir = std::env::temp_dir().join(format!("rigscope-serial-pty-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let link: PathBuf = dir.join("ttyRIG");
    let first = plug(&link);

    let spec = SourceSpec {
        name: "serial0".into(),
        kind: SourceKind::Serial {
            port: link.display().to_string(),
            baud: 115_200,
            delimiter: Delimiter::Auto,
            header: false,
            time_field: Some(FieldRef::Index(1)),
            time_unit: TimeUnit::S,
        },
        pacing: Pacing::Realtime,
        origin: origin(3),
    };
    let channels = vec![
        channel("seq", 0, 1.0, 0.0),
        channel("a", 2, 2.0, 0.0),
        channel("b", 3, 2.0, 1.0),
        channel("c", 4, 1.0, 0.0),
    ];
    let (tx, mut rx) = tokio::sync::mpsc::channel(64);
    let (stop_tx, stop) = Stop::new();
    let source = tokio::spawn(async move {
        let mut out = SourceOutput::new(tx, Overflow::DropAndCount);
        let stats = run_serial_source(&spec, &channels, 1, &mut out, stop).await;
        (stats, out.dropped_rows)
    });

    let rows_seen = Arc::new(AtomicU64::new(0));
    let connections = Arc::new(AtomicU64::new(0));
    let device = std::thread::spawn({
        let (rows_seen, connections, link) = (rows_seen.clone(), connections.clone(), link.clone());
        move || {
            let mut rng = 0x9e37_79b9_7f4a_7c15u64;
            let (mut master, slave) = first;
            wait_for(&connections, 1);
            send_phase(&mut master, 0..PHASE_LINES, &mut rng);
            let phase_good = PHASE_LINES - REPLACED.len() as u64;
            wait_for(&rows_seen, phase_good);
            // Unplug: the path vanishes and the device side closes.
            std::fs::remove_file(&link).unwrap();
            drop((master, slave));
            std::thread::sleep(Duration::from_millis(300));
            let (mut master, slave) = plug(&link);
            wait_for(&connections, 2);
            send_phase(&mut master, PHASE_LINES..2 * PHASE_LINES, &mut rng);
            wait_for(&rows_seen, phase_good + PHASE_LINES);
            stop_tx.send(true).unwrap();
            (master, slave)
        }
    });

    let (mut seqs, mut t_source, mut events) = (Vec::new(), Vec::new(), Vec::<Event>::new());
    let mut next_seq = 0;
    while let Some(message) = rx.recv().await {
        match message {
            SourceMessage::Block(b) => {
                assert_eq!((b.group, b.first_seq), (1, next_seq), "blocks number rows");
                next_seq = b.next_seq();
                for r in 0..b.rows() {
                    let row = b.row(r, 4).unwrap();
                    let seq = row[0] as u64;
                    assert_eq!(row[1..], [seq as f64, 3.0, -9.81], "line {seq}");
                    seqs.push(seq);
                }
                t_source.extend_from_slice(&b.t_source_ns);
                rows_seen.store(seqs.len() as u64, Ordering::SeqCst);
            }
            SourceMessage::Event(e) => {
                if e.kind == EventKind::Reconnect || e.message.ends_with("opened") {
                    connections.fetch_add(1, Ordering::SeqCst);
                }
                events.push(e);
            }
        }
    }
    let (stats, dropped_rows) = source.await.unwrap();
    let stats = stats.expect("source runs");
    let _ports = device.join().unwrap();
    let _ = std::fs::remove_dir_all(&dir);

    let want: Vec<u64> = (0..2 * PHASE_LINES)
        .filter(|s| !REPLACED.contains(s))
        .collect();
    assert_eq!(dropped_rows, 0);
    let missing: Vec<u64> = want.iter().filter(|s| !seqs.contains(s)).copied().collect();
    let unexpected: Vec<u64> = seqs.iter().filter(|s| !want.contains(s)).copied().collect();
    assert!(
        missing.is_empty() && unexpected.is_empty(),
        "missing {missing:?}, unexpected {unexpected:?}, stats {stats:?}, events {events:#?}"
    );
    assert_eq!(seqs, want, "every good line once, in order");
    let want_t: Vec<i64> = want.iter().map(|&s| s as i64 * 1_000_000).collect();
    assert_eq!(t_source, want_t, "device timestamps, exact to the ns");

    let l = &stats.lines;
    assert_eq!(l.bad_utf8, 1);
    assert_eq!(l.bad_field_count, 2);
    assert_eq!(l.too_long, 1);
    assert_eq!(l.value_errors, vec![0, 1, 0, 0]);
    assert_eq!((l.lines_with_value_errors, l.bad_time), (1, 0));
    assert_eq!(l.lines_ok, want.len() as u64);
    let reported: u64 = events
        .iter()
        .filter(|e| e.kind == EventKind::ParseError)
        .map(|e| e.count)
        .sum();
    assert_eq!(reported, 5, "parse errors reach the recording");

    let of =
        |kind: EventKind| -> Vec<&Event> { events.iter().filter(|e| e.kind == kind).collect() };
    let (gaps, backs) = (of(EventKind::Gap), of(EventKind::Reconnect));
    assert_eq!(
        (gaps.len(), backs.len(), stats.reconnects),
        (1, 1, 1),
        "{events:#?}"
    );
    assert!(gaps[0].t_ns < backs[0].t_ns, "the gap spans the unplug");
    assert!(backs[0].count >= 1, "reconnect attempts counted");
    let offset = of(EventKind::Info)
        .into_iter()
        .find(|e| e.message.starts_with("clock_offset_ns="))
        .expect("a clock offset event");
    assert!(stats.clock_offset_ns.is_some_and(|o| o > 0), "{offset:?}");
}
