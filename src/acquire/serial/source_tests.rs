//! The source over an in-memory [`PortOpener`]: each open hands out the
//! next byte stream; its end is an unplug, and when none is left the device
//! stays unplugged.

use super::*;
use crate::acquire::serial::lines::tests::channel;
use crate::acquire::{Overflow, SourceMessage};
use crate::recording::Event;
use crate::rig::{Delimiter, FieldRef, Origin, TimeUnit};
use std::collections::VecDeque;
use std::io::Cursor;

struct Streams(VecDeque<Vec<u8>>);

impl PortOpener for Streams {
    type Port = Cursor<Vec<u8>>;
    fn name(&self) -> &str {
        "memory"
    }
    fn open(&mut self) -> io::Result<Self::Port> {
        self.0
            .pop_front()
            .map(Cursor::new)
            .ok_or_else(|| io::Error::from(io::ErrorKind::NotFound))
    }
}

fn config() -> DecoderConfig {
    DecoderConfig {
        stream: "memory".into(),
        origin: Origin::Override {
            argument: "test".into(),
        },
        delimiter: Delimiter::Comma,
        header: HeaderMode::Absent,
        time_field: Some(FieldRef::Index(0)),
        time_unit: TimeUnit::Ms,
        resync_at_start: true,
    }
}

fn lines(range: std::ops::Range<u32>) -> Vec<u8> {
    let mut text = b"partial\n".to_vec();
    for i in range {
        text.extend_from_slice(format!("{i},{}\n", i * 2).as_bytes());
    }
    text
}

#[tokio::test]
async fn rows_survive_an_unplug_in_order_with_gap_and_reconnect_events() {
    let mut first = lines(0..300);
    first.extend_from_slice(b"7,x\n1,2,3\n300,6"); // bad value, bad count, cut off
    let opener = Streams(VecDeque::from([first, lines(400..700)]));
    let (tx, mut rx) = mpsc::channel(16);
    let (stop_tx, stop) = Stop::new();
    let options = SourceOptions {
        backoff_initial: Duration::from_millis(1),
        ..SourceOptions::default()
    };
    let channels = vec![channel("v", FieldRef::Index(1), 0.5, 0.0)];
    let source = tokio::spawn(async move {
        let mut out = SourceOutput::new(tx, Overflow::Wait);
        run_line_source(opener, config(), &channels, 3, &mut out, stop, options).await
    });
    let (mut values, mut events, mut next_seq) = (Vec::new(), Vec::<Event>::new(), 0);
    while values.len() < 600 {
        match rx.recv().await.expect("source ended early") {
            SourceMessage::Block(b) => {
                assert_eq!((b.group, b.first_seq), (3, next_seq));
                next_seq = b.next_seq();
                values.extend(b.values);
            }
            SourceMessage::Event(e) => events.push(e),
        }
    }
    stop_tx.send(true).unwrap();
    while let Some(m) = rx.recv().await {
        if let SourceMessage::Event(e) = m {
            events.push(e);
        }
    }
    let stats = source.await.unwrap().unwrap();
    let want: Vec<f64> = (0..300).chain(400..700).map(f64::from).collect();
    assert_eq!(values, want);
    let kinds: Vec<EventKind> = events.iter().map(|e| e.kind).collect();
    let gap = kinds
        .iter()
        .position(|k| *k == EventKind::Gap)
        .expect("gap");
    let back = kinds
        .iter()
        .position(|k| *k == EventKind::Reconnect)
        .expect("reconnect");
    assert!(gap < back, "{kinds:?}");
    let parse_errors: u64 = events
        .iter()
        .filter(|e| e.kind == EventKind::ParseError)
        .map(|e| e.count)
        .sum();
    assert_eq!(parse_errors, 2);
    assert_eq!(stats.lines.value_errors, vec![1]);
    assert_eq!(stats.lines.bad_field_count, 1);
    assert_eq!(stats.lines.partial_discarded, 1);
    assert_eq!((stats.reconnects, stats.rows_sent), (1, 600));
}

#[tokio::test]
async fn a_missing_port_is_a_start_up_error() {
    let (tx, _rx) = mpsc::channel(1);
    let mut out = SourceOutput::new(tx, Overflow::Wait);
    let (_stop_tx, stop) = Stop::new();
    let e = run_line_source(
        Streams(VecDeque::new()),
        config(),
        &[channel("v", FieldRef::Index(1), 1.0, 0.0)],
        0,
        &mut out,
        stop,
        SourceOptions::default(),
    )
    .await
    .unwrap_err();
    assert!(
        e.to_string().contains("cannot open serial port memory"),
        "{e}"
    );
}

/// Before: after a reconnect the decoder skipped to the first line end, so
/// a device that came back at the start of a line lost that whole line,
/// counted nowhere. Now a whole first line is decoded, and a fragment (the
/// tail of a line cut by the unplug) is skipped into `resync_bytes`.
#[tokio::test]
async fn the_first_line_after_a_reconnect_is_kept() {
    let mut back = Vec::new();
    for i in 400..450u32 {
        back.extend_from_slice(format!("{i},{}\n", i * 2).as_bytes());
    }
    // The third connection starts mid-line: ",902" is the tail of "451,902".
    let mut cut = b",902\n".to_vec();
    cut.extend_from_slice(b"452,904\n");
    let opener = Streams(VecDeque::from([lines(0..10), back, cut]));
    let (tx, mut rx) = mpsc::channel(16);
    let (stop_tx, stop) = Stop::new();
    let options = SourceOptions {
        backoff_initial: Duration::from_millis(1),
        ..SourceOptions::default()
    };
    let channels = vec![channel("v", FieldRef::Index(1), 0.5, 0.0)];
    let source = tokio::spawn(async move {
        let mut out = SourceOutput::new(tx, Overflow::Wait);
        run_line_source(opener, config(), &channels, 0, &mut out, stop, options).await
    });
    let mut values = Vec::new();
    let mut reconnects = 0;
    // A guard against a hang: the device stays unplugged after its third
    // stream, so stop once it has reconnected twice and gone quiet.
    while reconnects < 2 || values.len() < 61 {
        match tokio::time::timeout(Duration::from_secs(20), rx.recv()).await {
            Ok(Some(SourceMessage::Block(b))) => values.extend(b.values),
            Ok(Some(SourceMessage::Event(e))) => {
                reconnects += u32::from(e.kind == EventKind::Reconnect);
            }
            Ok(None) | Err(_) => break,
        }
    }
    stop_tx.send(true).unwrap();
    while let Some(m) = rx.recv().await {
        if let SourceMessage::Block(b) = m {
            values.extend(b.values);
        }
    }
    let stats = source.await.unwrap().unwrap();
    let want: Vec<f64> = (0..10)
        .chain(400..450)
        .chain([452])
        .map(f64::from)
        .collect();
    assert_eq!(values, want);
    assert_eq!(stats.lines.lines_ok, 61);
    // "partial\n" at the start, ",902\n" after the second reconnect.
    assert_eq!(stats.lines.resync_bytes, 8 + 5);
}
