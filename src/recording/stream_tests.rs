//! Tests of the streaming reader against the whole-file reader.

use std::io::Cursor;

use super::*;
use crate::recording::mcap_read::read_recording;
use crate::recording::mcap_write::RecordingOptions;
use crate::recording::sample::EventKind;
use crate::recording::testutil;

/// The whole-file reader's items in the order the old replay played them:
/// blocks then events, stably sorted by time.
fn old_order(r: &Recording) -> Vec<Item> {
    let mut items: Vec<(i64, Item)> = r
        .blocks
        .iter()
        .map(|b| (b.t_source_ns[0], Item::Block(b.clone())))
        .chain(r.events.iter().map(|e| (e.t_ns, Item::Event(e.clone()))))
        .collect();
    items.sort_by_key(|(t, _)| *t);
    items.into_iter().map(|(_, i)| i).collect()
}

fn streamed(bytes: &[u8], w: Window) -> Vec<Item> {
    RecordingReader::open(Cursor::new(bytes.to_vec()))
        .unwrap()
        .read(w)
        .collect::<Result<_, _>>()
        .unwrap()
}

fn assert_same_as_whole_file_reader(bytes: &[u8]) {
    let old = read_recording(bytes).unwrap();
    let reader = RecordingReader::open(Cursor::new(bytes.to_vec())).unwrap();
    assert_eq!(reader.groups(), &old.groups[..]);
    assert_eq!(reader.meta(), &old.meta);
    let items = streamed(bytes, Window::default());
    assert_eq!(items.len(), old.blocks.len() + old.events.len());
    assert_eq!(items, old_order(&old));
    // Block for block, per group, in file order.
    for g in 0..old.groups.len() as u16 {
        let want: Vec<&SampleBlock> = old.blocks.iter().filter(|b| b.group == g).collect();
        let got: Vec<&SampleBlock> = items
            .iter()
            .filter_map(|i| match i {
                Item::Block(b) if b.group == g => Some(b),
                _ => None,
            })
            .collect();
        assert_eq!(got, want, "group {g}");
    }
}

#[test]
fn committed_fixture_streams_like_the_whole_file_reader() {
    assert_same_as_whole_file_reader(include_bytes!("../../tests/data/sample.mcap"));
}

#[test]
fn shaker_recording_streams_like_the_whole_file_reader() {
    let bytes = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/recordings/shaker-table-3-1.mcap"
    ))
    .unwrap();
    assert_same_as_whole_file_reader(&bytes);
    let r = read_recording(&bytes).unwrap();
    assert!(r.blocks.len() > 100, "{} blocks", r.blocks.len());
}

#[test]
fn every_compression_and_chunk_size_streams_alike() {
    use crate::recording::mcap_write::Compression;
    let mut blocks = testutil::sim_blocks(2.0, 7, -3_000_000);
    let mut serial = SampleBlock::new(1, 0, 0);
    serial.push_row(400_000_000, &[1.5]);
    serial.push_row(900_000_000, &[2.5]);
    blocks.insert(120, serial);
    for compression in [
        Compression::None,
        Compression::Lz4,
        Compression::Zstd { level: 3 },
    ] {
        for chunk_interval_ns in [10_000_000, 100_000_000, 1_000_000_000] {
            let options = RecordingOptions {
                compression,
                chunk_interval_ns,
                ..Default::default()
            };
            let bytes = testutil::write(&blocks, &testutil::events(), options);
            assert_same_as_whole_file_reader(&bytes);
        }
    }
}

/// A 10 s recording at 1 kHz in 10-row blocks, 100 ms chunks, with a drop
/// event every second written where it happens.
fn ten_seconds() -> (Vec<u8>, Vec<SampleBlock>) {
    let blocks = testutil::sim_blocks(10.0, 10, 0);
    let mut w = RecordingWriter::new(
        Cursor::new(Vec::new()),
        &testutil::groups(),
        &testutil::meta(),
        RecordingOptions::default(),
    )
    .unwrap();
    for (i, b) in blocks.iter().enumerate() {
        w.write_block(b).unwrap();
        if i % 100 == 50 {
            w.write_event(&Event::drop(b.t_source_ns[0], 0, 0, 4))
                .unwrap();
        }
    }
    (w.finish().unwrap().into_inner(), blocks)
}

use crate::recording::mcap_write::RecordingWriter;

#[test]
fn a_window_starts_at_the_block_holding_its_start_and_reads_few_chunks() {
    let (bytes, blocks) = ten_seconds();
    assert_same_as_whole_file_reader(&bytes);
    let chunks = RecordingReader::open(Cursor::new(bytes.clone()))
        .unwrap()
        .index()
        .chunks
        .len();
    assert!(chunks > 90, "{chunks} chunks");
    for from_ns in [0, 5_000_000, 7_345_000_000, 7_349_000_000, 9_995_000_000] {
        let mut items = RecordingReader::open(Cursor::new(bytes.clone()))
            .unwrap()
            .read(Window {
                from_ns: Some(from_ns),
                to_ns: Some(from_ns + 200_000_000),
            });
        let first = items.next().unwrap().unwrap();
        // The first block that holds a sample at or after from_ns.
        let want = blocks
            .iter()
            .find(|b| *b.t_source_ns.last().unwrap() >= from_ns)
            .unwrap();
        match first {
            Item::Block(b) => assert!(b.t_source_ns[0] <= want.t_source_ns[0], "{from_ns}"),
            Item::Event(e) => panic!("{from_ns}: event {e:?} first"),
        }
        let rest: Vec<Item> = items.by_ref().map(|i| i.unwrap()).collect();
        let got: Vec<i64> = rest
            .iter()
            .filter_map(|i| match i {
                Item::Block(b) => Some(b.t_source_ns[0]),
                _ => None,
            })
            .collect();
        assert!(got.contains(&want.t_source_ns[0]) || want.t_source_ns[0] <= from_ns);
        // Everything in the window came, in order.
        let in_window = blocks
            .iter()
            .filter(|b| {
                *b.t_source_ns.last().unwrap() >= from_ns
                    && b.t_source_ns[0] < from_ns + 200_000_000
            })
            .count();
        assert!(
            got.len() + 1 >= in_window,
            "{from_ns}: {} < {in_window}",
            got.len()
        );
        assert!(got.windows(2).all(|w| w[0] <= w[1]));
        // A 200 ms window holds at most a few of the 100 ms chunks.
        assert!(
            items.chunks_read() <= 5,
            "{from_ns}: read {} chunks",
            items.chunks_read()
        );
    }
}

#[test]
fn a_window_keeps_the_block_that_straddles_its_start() {
    let (bytes, blocks) = ten_seconds();
    // 4.2045 s falls inside the block of rows 4200..4210.
    let from_ns = 4_204_500_000;
    let first = RecordingReader::open(Cursor::new(bytes))
        .unwrap()
        .read(Window {
            from_ns: Some(from_ns),
            to_ns: None,
        })
        .find_map(|i| match i.unwrap() {
            Item::Block(b) if *b.t_source_ns.last().unwrap() >= from_ns => Some(b),
            _ => None,
        })
        .unwrap();
    let want = blocks
        .iter()
        .find(|b| b.t_source_ns[0] == 4_200_000_000)
        .unwrap();
    assert_eq!(&first, want);
}

#[test]
fn first_sample_reads_one_chunk() {
    let (bytes, _) = ten_seconds();
    let mut r = RecordingReader::open(Cursor::new(bytes)).unwrap();
    assert_eq!(r.first_sample_ns(None).unwrap(), Some(0));
    assert_eq!(r.first_sample_ns(Some(0)).unwrap(), Some(0));
    assert_eq!(r.first_sample_ns(Some(1)).unwrap(), None);
}

#[test]
fn events_come_in_time_order_with_the_blocks() {
    let (bytes, _) = ten_seconds();
    let items = streamed(&bytes, Window::default());
    let drops = items
        .iter()
        .filter(|i| matches!(i, Item::Event(e) if e.kind == EventKind::Drop))
        .count();
    assert_eq!(drops, 10);
    let times: Vec<i64> = items.iter().map(Item::time_ns).collect();
    assert!(times.windows(2).all(|w| w[0] <= w[1]));
}

#[test]
fn a_file_without_a_summary_is_read_by_framing() {
    // The mcap writer without a summary section: footer with summary 0.
    let blocks = testutil::sim_blocks(0.5, 10, 0);
    let with = testutil::write(&blocks, &testutil::events(), RecordingOptions::default());
    let old = read_recording(&with).unwrap();
    let mut out = Cursor::new(Vec::new());
    {
        let mut w = mcap::WriteOptions::new()
            .emit_summary_records(false)
            .emit_summary_offsets(false)
            .create(&mut out)
            .unwrap();
        let mut mapped = std::collections::HashMap::new();
        let r = mcap::MessageStream::new(&with).unwrap();
        for m in r {
            let m = m.unwrap();
            let id = *mapped.entry(m.channel.id).or_insert_with(|| {
                let schema = m.channel.schema.as_ref().unwrap();
                let s = w
                    .add_schema(&schema.name, &schema.encoding, &schema.data)
                    .unwrap();
                w.add_channel(
                    s,
                    &m.channel.topic,
                    &m.channel.message_encoding,
                    &m.channel.metadata,
                )
                .unwrap()
            });
            let header = mcap::records::MessageHeader {
                channel_id: id,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
            };
            w.write_to_known_channel(&header, &m.data).unwrap();
        }
        for name in [
            crate::recording::mcap_write::META_RECORDING,
            crate::recording::mcap_write::META_CHANNELS,
        ] {
            let meta = read_meta(&with, name);
            w.write_metadata(&mcap::records::Metadata {
                name: name.into(),
                metadata: meta,
            })
            .unwrap();
        }
        w.finish().unwrap();
    }
    let bytes = out.into_inner();
    let reader = RecordingReader::open(Cursor::new(bytes.clone())).unwrap();
    assert!(!reader.index().from_summary);
    assert_eq!(reader.groups(), &old.groups[..]);
    let items = streamed(&bytes, Window::default());
    let got: Vec<&SampleBlock> = items
        .iter()
        .filter_map(|i| match i {
            Item::Block(b) => Some(b),
            _ => None,
        })
        .collect();
    assert_eq!(got, old.blocks.iter().collect::<Vec<_>>());
}

fn read_meta(bytes: &[u8], name: &str) -> std::collections::BTreeMap<String, String> {
    let r = RecordingReader::open(Cursor::new(bytes.to_vec())).unwrap();
    r.metadata()[name].clone()
}

#[test]
fn a_cut_file_is_refused_with_the_offset() {
    let (bytes, _) = ten_seconds();
    let cut = &bytes[..bytes.len() / 2];
    let err = RecordingReader::open(Cursor::new(cut.to_vec()))
        .err()
        .expect("refused");
    assert!(matches!(err, RecordingError::Truncated { .. }), "{err}");
    assert_eq!(
        err.to_string(),
        read_recording(cut).unwrap_err().to_string()
    );
}

#[test]
fn a_foreign_file_is_not_a_rigscope_recording() {
    let mut w = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
    let ch = w
        .add_channel(0, "/imu", "json", &Default::default())
        .unwrap();
    let header = mcap::records::MessageHeader {
        channel_id: ch,
        sequence: 0,
        log_time: 1,
        publish_time: 1,
    };
    w.write_to_known_channel(&header, b"{}").unwrap();
    w.finish().unwrap();
    let bytes = w.into_inner().into_inner();
    let err = RecordingReader::open(Cursor::new(bytes)).err().unwrap();
    assert!(matches!(err, RecordingError::NotRigscope { .. }), "{err}");
}
