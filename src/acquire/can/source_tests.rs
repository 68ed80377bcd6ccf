//! Tests of the run loop: the fixture log through `run_can_source` into a
//! channel, checking blocks, sequence numbers and events.

use super::*;
use crate::acquire::can::decode::tests::{FIXTURE_DBC, all_fixture_channels};
use crate::acquire::{Overflow, SourceMessage};
use tokio::sync::mpsc;

const FIXTURE_LOG: &str = include_str!("../../../tests/data/can/rig.log");

async fn run_fixture(cfg: CanRunConfig) -> (CanRunStats, Vec<SampleBlock>, Vec<Event>, CanDecoder) {
    let mut dec = CanDecoder::new("can", &all_fixture_channels(), Some(FIXTURE_DBC)).unwrap();
    let (tx, mut rx) = mpsc::channel(8);
    let collect = tokio::spawn(async move {
        let (mut blocks, mut events) = (Vec::new(), Vec::new());
        while let Some(m) = rx.recv().await {
            match m {
                SourceMessage::Block(b) => blocks.push(b),
                SourceMessage::Event(e) => events.push(e),
            }
        }
        (blocks, events)
    });
    let mut out = SourceOutput::new(tx, Overflow::Wait);
    let (_stop_tx, stop) = Stop::new();
    let src = CandumpFile::new(FIXTURE_LOG.as_bytes(), "rig.log");
    let stats = run_can_source(src, &mut dec, &mut out, stop, &cfg)
        .await
        .unwrap();
    drop(out);
    let (blocks, events) = collect.await.unwrap();
    (stats, blocks, events, dec)
}

#[tokio::test]
async fn fixture_log_becomes_numbered_blocks_and_events() {
    let cfg = CanRunConfig {
        first_group: 3,
        max_rows: 5,
        // Ages never flush here: the test must not depend on speed.
        max_age: Duration::from_secs(3600),
        realtime: false,
    };
    let (stats, blocks, events, dec) = run_fixture(cfg).await;
    assert_eq!(stats.frames, 108);
    assert_eq!(stats.unknown_id_frames, 8);
    assert_eq!(stats.error_frames, 2);
    assert_eq!(stats.bus_off, 1);
    assert_eq!(stats.bad_records, 2);
    // The too-short Shaker frame decodes Voltage; its other three signals
    // are counted (and written as ParseError events below).
    assert_eq!(stats.too_short, 0);
    assert_eq!(stats.broken_signals.len(), 3);
    assert!(!stats.closed);
    assert_eq!(stats.blocks, blocks.len() as u64);
    assert_eq!(stats.out_of_range, vec![("Shaker.Voltage".to_string(), 2)]);
    assert!(stats.unknown_ids.contains(&(0x7DF, false, 4)));
    assert!(stats.unknown_ids.contains(&(0x0123_4567, true, 4)));

    // Per group: consecutive sequence numbers from 0, blocks of at most 5
    // rows, row counts adding up to the decoder's, source times rising.
    let groups = dec.groups();
    let mut total_rows = 0;
    for (g, info) in groups.iter().enumerate() {
        let mine: Vec<&SampleBlock> = blocks.iter().filter(|b| b.group == 3 + g as u16).collect();
        let mut seq = 0;
        for b in &mine {
            assert_eq!(b.first_seq, seq, "{}", info.name);
            assert!(b.rows() <= 5 && b.rows() > 0);
            assert_eq!(b.channels(), Some(info.channels.len()));
            assert!(b.t_source_ns.windows(2).all(|w| w[0] <= w[1]));
            seq = b.next_seq();
        }
        total_rows += seq;
    }
    assert_eq!(total_rows, stats.rows);
    // Shaker has 25 frames (one too short, still a row): blocks of 5.
    let shaker: Vec<usize> = blocks
        .iter()
        .filter(|b| b.group == 3)
        .map(|b| b.rows())
        .collect();
    assert_eq!(shaker, vec![5, 5, 5, 5, 5]);

    let messages: Vec<(EventKind, &str)> = events
        .iter()
        .map(|e| (e.kind, e.message.as_str()))
        .collect();
    assert!(
        messages.contains(&(EventKind::Info, "bus-off")),
        "{messages:?}"
    );
    assert!(
        messages.contains(&(EventKind::Info, "CAN error frame x1: bus-error")),
        "{messages:?}"
    );
    let parse: Vec<&str> = events
        .iter()
        .filter(|e| e.kind == EventKind::ParseError)
        .map(|e| e.message.as_str())
        .collect();
    assert_eq!(parse.len(), 2 + 3, "{parse:?}");
    assert!(
        parse
            .iter()
            .any(|m| m.starts_with("channel 'Shaker.TopAccel': 1 frames too short")),
        "{parse:?}"
    );
    assert!(parse[0].starts_with("rig.log: line 107:"), "{parse:?}");
    assert!(
        messages
            .iter()
            .any(|(_, m)| m.starts_with("frames with ids no channel maps: 0x7DF x4")),
        "{messages:?}"
    );
    assert!(
        messages
            .iter()
            .any(|(_, m)| m.contains("'Shaker.Voltage'") && m.contains("2 values outside"))
    );
}

/// Error frames of one class in a row become one event with a count.
#[tokio::test]
async fn repeated_error_frames_are_coalesced() {
    use crate::acquire::can::frame::CAN_ERR_FLAG;
    let err = |t, class| CanFrame::from_can_id(t, CAN_ERR_FLAG | class, &[0; 8], None).unwrap();
    let frames = MemoryFrames(
        [
            err(1, 0x80),
            err(2, 0x80),
            err(3, 0x80),
            err(4, 0x20),
            err(5, 0x80),
        ]
        .into(),
    );
    let mut dec = CanDecoder::new("can", &[], None).unwrap();
    let (tx, mut rx) = mpsc::channel(16);
    let mut out = SourceOutput::new(tx, Overflow::Wait);
    let (_stop_tx, stop) = Stop::new();
    let stats = run_can_source(frames, &mut dec, &mut out, stop, &CanRunConfig::default())
        .await
        .unwrap();
    drop(out);
    let mut got = Vec::new();
    while let Some(SourceMessage::Event(e)) = rx.recv().await {
        got.push((e.t_ns, e.count, e.message));
    }
    assert_eq!(stats.error_frames, 5);
    assert_eq!(
        got,
        vec![
            (1, 3, "CAN error frame x3: bus-error".to_string()),
            (4, 1, "CAN error frame x1: no-ack".to_string()),
            (5, 1, "CAN error frame x1: bus-error".to_string()),
        ]
    );
}

/// A stop that is already set ends the run with the rows decoded so far
/// delivered, none lost between decoder and output.
#[tokio::test]
async fn stop_ends_the_run_without_losing_decoded_rows() {
    let frames: VecDeque<CanFrame> = (0..2_000)
        .map(|k| CanFrame::classic(k, 0x100, false, &[0; 8]).unwrap())
        .collect();
    let ch = all_fixture_channels();
    let mut dec = CanDecoder::new("can", &ch[..1], Some(FIXTURE_DBC)).unwrap();
    let (tx, mut rx) = mpsc::channel(64);
    let mut out = SourceOutput::new(tx, Overflow::Wait);
    let (stop_tx, stop) = Stop::new();
    stop_tx.send(true).unwrap();
    let collect = tokio::spawn(async move {
        let mut rows = 0;
        while let Some(m) = rx.recv().await {
            if let SourceMessage::Block(b) = m {
                rows += b.rows() as u64;
            }
        }
        rows
    });
    let stats = run_can_source(
        MemoryFrames(frames),
        &mut dec,
        &mut out,
        stop,
        &CanRunConfig::default(),
    )
    .await
    .unwrap();
    drop(out);
    let rows = collect.await.unwrap();
    assert_eq!(stats.frames, HOUSEKEEPING_EVERY, "stops at the first check");
    assert_eq!(rows, stats.rows);
}
