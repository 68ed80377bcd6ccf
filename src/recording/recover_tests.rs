//! Tests of `recover`: truncation at every cut, damage in a middle chunk,
//! seeded bit flips, on compressed and uncompressed chunks.

use std::io::Cursor;

use super::*;
use crate::recording::mcap_read::read_recording;
use crate::recording::mcap_write::RecordingOptions;
use crate::recording::sample::EventKind;
use crate::recording::testutil;

fn ten_ms() -> RecordingOptions {
    RecordingOptions {
        chunk_interval_ns: 10_000_000,
        ..Default::default()
    }
}

fn recovered(bytes: &[u8]) -> (RecoverReport, Vec<u8>) {
    let mut out = Cursor::new(Vec::new());
    let report = recover(bytes, &mut out).unwrap();
    (report, out.into_inner())
}

#[test]
fn complete_file_recovers_to_the_same_recording() {
    let blocks = testutil::sim_blocks(0.5, 10, 0);
    let bytes = testutil::write(&blocks, &testutil::events(), ten_ms());
    let (report, out) = recovered(&bytes);
    assert!(report.input_complete);
    assert_eq!(report.bytes_dropped, 0);
    assert_eq!(report.samples_kept, 500 * 3);
    assert_eq!(report.last_time_ns, Some(499_000_000));
    assert_eq!(
        read_recording(&out).unwrap(),
        read_recording(&bytes).unwrap()
    );
}

/// Ten-millisecond chunks without compression, as `simulate`,
/// `convert` and `replay --out` write them (but small).
fn ten_ms_uncompressed() -> RecordingOptions {
    RecordingOptions {
        compression: crate::recording::mcap_write::Compression::None,
        ..ten_ms()
    }
}

#[test]
fn ten_ms_chunks_and_truncation_keep_everything_before_the_cut() {
    truncation_keeps_everything_before_the_cut(ten_ms());
}

/// Uncompressed chunks: one cut failed with a metadata record read
/// without its `groups` key.
#[test]
fn uncompressed_chunks_and_truncation_keep_everything_before_the_cut() {
    truncation_keeps_everything_before_the_cut(ten_ms_uncompressed());
}

fn truncation_keeps_everything_before_the_cut(options: RecordingOptions) {
    // 1 s of 1 kHz data in 5-row blocks, chunks of 10 ms of data time.
    let blocks = testutil::sim_blocks(1.0, 5, 0);
    let bytes = testutil::write(&blocks, &[], options);
    let full = read_recording(&bytes).unwrap();
    let (whole, _) = recovered(&bytes);
    assert!(whole.chunks_kept >= 90, "{} chunks", whole.chunks_kept);
    assert_eq!(whole.messages_kept, blocks.len() as u64);

    let chunk_ends = chunk_ends(&bytes);
    assert_eq!(chunk_ends.len() as u64, whole.chunks_kept);
    for cut in (0..bytes.len()).step_by(997).skip(1) {
        let (report, out) = recovered(&bytes[..cut]);
        let expected_chunks = chunk_ends.iter().filter(|&&e| e <= cut).count() as u64;
        assert_eq!(report.chunks_kept, expected_chunks, "cut at {cut}");
        assert_eq!(report.bytes_dropped, cut as u64 - report.last_good_offset);
        // The mcap writer puts the schema and channel records in a chunk
        // of their own, before the metadata; data chunks follow.
        if report.messages_kept == 0 {
            // Cut inside the header records: the rebuilt file may lack
            // the metadata that makes it a rigscope recording.
            match read_recording(&out) {
                Ok(r) => assert!(r.blocks.is_empty()),
                Err(e) => assert!(matches!(e, RecordingError::NotRigscope { .. }), "{e}"),
            }
            continue;
        }
        let r = read_recording(&out).unwrap_or_else(|e| panic!("cut at {cut}: {e} {report:?}"));
        // Every row kept is the original row, in order.
        let rows: usize = r.blocks.iter().map(|b| b.rows()).sum();
        assert_eq!(r.blocks[..], full.blocks[..r.blocks.len()], "cut at {cut}");
        // Each chunk holds exactly 10 ms of data (two 5-row blocks), so
        // the cut loses only the chunk it falls in: at most one interval.
        assert_eq!(rows as u64, (report.chunks_kept - 1) * 10, "cut at {cut}");
        if cut >= *chunk_ends.last().unwrap() {
            assert_eq!(rows, 1000);
        }
        assert_eq!(r.meta, full.meta);
    }
}

/// Ends of the chunk records of a file.
fn chunk_ends(bytes: &[u8]) -> Vec<usize> {
    let mut ends = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if bytes[pos] == op::CHUNK {
            ends.push(pos + 9 + len);
        }
        if bytes[pos] == op::DATA_END {
            break;
        }
        pos += 9 + len;
    }
    ends
}

/// `recover` on a file still being written: its last chunk's length is
/// the writer's placeholder (all ones). The report says the length was
/// never written, not "needs 18446744073709551615 bytes", and does not
/// suggest running `recover`.
#[test]
fn an_unwritten_chunk_length_is_reported_as_such() {
    let mut bytes = testutil::write(&testutil::sim_blocks(0.2, 10, 0), &[], ten_ms());
    testutil::cut_inside_chunk_being_written(&mut bytes, 3);
    let (report, _) = recovered(&bytes);
    assert_eq!(report.chunks_kept, 2);
    let said: Vec<String> = report
        .stop_reason
        .iter()
        .cloned()
        .chain(report.lost.iter().map(|l| l.reason.clone()))
        .collect();
    assert!(!said.is_empty());
    for text in &said {
        assert!(text.contains("never written"), "{text}");
        assert!(!text.contains("18446744073709551615"), "{text}");
        assert!(!text.contains("rigscope recover"), "{text}");
    }
}

/// Metadata records carry no CRC: one flipped bit in the
/// `rigscope.channels` record's JSON left every sample unreadable. The
/// channel records (in a CRC-checked chunk) describe the same groups,
/// so recover rebuilds the record from them.
#[test]
fn a_damaged_channels_record_is_rebuilt_from_the_channel_records() {
    for options in [ten_ms(), ten_ms_uncompressed()] {
        let blocks = testutil::sim_blocks(0.5, 10, 0);
        let bytes = testutil::write(&blocks, &[], options);
        let full = read_recording(&bytes).unwrap();
        let json = br#"[{"name":"sim""#;
        let at = bytes.windows(json.len()).position(|w| w == json).unwrap();
        let mut damaged = bytes.clone();
        damaged[at] ^= 0x01;
        assert!(read_recording(&damaged).is_err());
        let (report, out) = recovered(&damaged);
        assert!(report.channels_rebuilt, "{report:?}");
        let r = read_recording(&out).unwrap();
        assert_eq!(r.groups, full.groups);
        assert_eq!(r.blocks, full.blocks);
        // An undamaged record is kept as it is, not rebuilt.
        let (report, out) = recovered(&bytes);
        assert!(!report.channels_rebuilt);
        assert_eq!(read_recording(&out).unwrap().groups, full.groups);
    }
}

#[test]
fn nothing_to_keep_is_an_error() {
    let mut out = Cursor::new(Vec::new());
    assert!(matches!(
        recover(b"not an mcap", &mut out),
        Err(RecordingError::BadMagic { offset: 0 })
    ));
    assert!(matches!(
        recover(&mcap::MAGIC[..5], &mut out),
        Err(RecordingError::Truncated { offset: 0, .. })
    ));
}

#[test]
fn damaged_and_truncated_files_never_panic() {
    let blocks = testutil::sim_blocks(0.3, 7, 0);
    let bytes = testutil::write(&blocks, &testutil::events(), ten_ms());
    let mut rng = testutil::XorShift(0x5eed_1234_abcd_0001);
    let mut errors = 0;
    for variant in 0..500 {
        let mut v = bytes.clone();
        if variant % 2 == 0 {
            v.truncate(rng.below(bytes.len() as u64) as usize);
        }
        for _ in 0..=rng.below(4) {
            if v.is_empty() {
                break;
            }
            let i = rng.below(v.len() as u64) as usize;
            v[i] ^= 1 << rng.below(8);
        }
        let outcome = std::panic::catch_unwind(|| {
            let read = read_recording(&v).is_ok();
            let rec = recover(&v, Cursor::new(Vec::new())).is_ok();
            let info = crate::recording::info::recording_info(&v).is_ok();
            (read, rec, info)
        });
        let (read, _, _) = outcome.unwrap_or_else(|_| panic!("variant {variant} panicked"));
        errors += usize::from(!read);
    }
    // The damage must actually have been noticed most of the time.
    assert!(
        errors > 400,
        "only {errors} of 500 damaged files were refused"
    );
}

/// Offsets and lengths of the chunk records of a file.
fn chunks(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        match bytes[pos] {
            op::CHUNK => out.push((pos, len)),
            op::DATA_END => break,
            _ => {}
        }
        pos += 9 + len;
    }
    out
}

fn rows(bytes: &[u8]) -> usize {
    read_recording(bytes)
        .unwrap()
        .blocks
        .iter()
        .map(|b| b.rows())
        .sum()
}

/// One damaged chunk in the middle: the chunks on both sides are kept,
/// the lost range is reported and recorded as a gap event.
fn check_middle_damage(damage: impl Fn(&mut Vec<u8>, usize, usize)) {
    check_middle_damage_with(ten_ms(), &damage);
    check_middle_damage_with(ten_ms_uncompressed(), &damage);
}

fn check_middle_damage_with(
    options: RecordingOptions,
    damage: &impl Fn(&mut Vec<u8>, usize, usize),
) {
    // 2 s at 1 kHz in 5-row blocks, 10 ms chunks: 200 data chunks.
    let blocks = testutil::sim_blocks(2.0, 5, 0);
    let bytes = testutil::write(&blocks, &[], options);
    let all = chunks(&bytes);
    let (at, len) = all[all.len() / 2];
    let mut damaged = bytes.clone();
    damage(&mut damaged, at, len);
    assert!(read_recording(&damaged).is_err());
    let (report, out) = recovered(&damaged);
    assert!(!report.input_complete);
    assert_eq!(report.chunks_kept as usize, all.len() - 1, "{report:?}");
    assert_eq!(report.lost.len(), 1, "{report:?}");
    let lost = &report.lost[0];
    assert_eq!(lost.from_offset, at as u64);
    assert_eq!(
        lost.to_offset,
        Some((at + 9 + len) as u64 + message_index_len(&bytes, at + 9 + len))
    );
    let r = read_recording(&out).unwrap();
    // Exactly one chunk (10 ms, two blocks) lost; order kept.
    assert_eq!(r.blocks.len(), blocks.len() - 2);
    let kept: usize = r.blocks.iter().map(|b| b.rows()).sum();
    assert_eq!(kept, 2000 - 10);
    let gap = r
        .blocks
        .windows(2)
        .find(|w| w[1].t_source_ns[0] - *w[0].t_source_ns.last().unwrap() > 1_000_000)
        .unwrap();
    let before = *gap[0].t_source_ns.last().unwrap();
    let after = gap[1].t_source_ns[0];
    assert_eq!(after - before, 11_000_000);
    assert_eq!((lost.from_ns, lost.to_ns), (Some(before), Some(after)));
    assert_eq!(r.events.len(), 1);
    let e = &r.events[0];
    assert_eq!((e.kind, e.t_ns, e.group), (EventKind::Gap, before, None));
    assert!(e.message.contains(&lost.times()), "{}", e.message);
    assert!(r.blocks.iter().all(|b| blocks.contains(b)));
}

/// Length of the message index records right after a chunk.
fn message_index_len(bytes: &[u8], mut pos: usize) -> u64 {
    let start = pos;
    while bytes[pos] == op::MESSAGE_INDEX {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        pos += 9 + len;
    }
    (pos - start) as u64
}

#[test]
fn a_flipped_bit_in_a_middle_chunk_loses_only_that_chunk() {
    check_middle_damage(|b, at, len| b[at + len - 20] ^= 0x04);
}

#[test]
fn a_damaged_chunk_length_is_stepped_over_to_the_next_chunk() {
    check_middle_damage(|b, at, _| b[at + 3] ^= 0x01);
    check_middle_damage(|b, at, _| b[at + 8] ^= 0x80);
}

#[test]
fn a_damaged_chunk_crc_field_is_stepped_over() {
    // The uncompressed CRC sits after start, end and size.
    check_middle_damage(|b, at, _| b[at + 9 + 24] ^= 0x10);
}

/// Over 30 seeded single-bit flips anywhere in a 10 s, 100-chunk file,
/// recover keeps almost all of it (the whole-file walk that stopped at
/// the first damage kept 52 % on average and 0.3 % at worst on the
/// issue's files). Prints the figures with `--nocapture`.
#[test]
fn thirty_seeded_flips_keep_the_chunks_around_the_damage() {
    thirty_seeded_flips(RecordingOptions::default());
}

/// The same on uncompressed chunks (100 ms each, not the 1 MiB of
/// `for_file_input`, so that the file has 100 of them).
#[test]
fn thirty_seeded_flips_in_uncompressed_chunks_keep_the_rest() {
    thirty_seeded_flips(RecordingOptions {
        compression: crate::recording::mcap_write::Compression::None,
        ..RecordingOptions::default()
    });
}

fn thirty_seeded_flips(options: RecordingOptions) {
    let blocks = testutil::sim_blocks(10.0, 10, 0);
    let bytes = testutil::write(&blocks, &testutil::events(), options);
    let total = rows(&bytes) as f64;
    let mut rng = testutil::XorShift(0x0f1e_2d3c_4b5a_6978);
    let (mut kept, mut worst, mut stopped) = (Vec::new(), 1.0f64, Vec::new());
    for _ in 0..30 {
        let mut v = bytes.clone();
        let i = rng.below(v.len() as u64) as usize;
        v[i] ^= 1 << rng.below(8);
        let (_, out) = recovered(&v);
        let k = match read_recording(&out) {
            Ok(r) => r.blocks.iter().map(|b| b.rows()).sum::<usize>() as f64 / total,
            Err(_) => 0.0,
        };
        // What stopping at the first damage keeps: the strict walk.
        let mut count = Count(0);
        let walk = scan::walk(std::io::Cursor::new(&v), scan::Mode::Strict, &mut count);
        let s = walk.map_or(0.0, |_| count.0 as f64 / total);
        worst = worst.min(k);
        kept.push(k);
        stopped.push(s.min(1.0));
    }
    let mean = kept.iter().sum::<f64>() / 30.0;
    let mean_stopped = stopped.iter().sum::<f64>() / 30.0;
    let worst_stopped = stopped.iter().copied().fold(1.0, f64::min);
    eprintln!(
        "30 seeded flips: recover kept {:.1} % on average, {:.1} % at worst \
         (stopping at the first damage: {:.1} % and {:.1} %)",
        mean * 100.0,
        worst * 100.0,
        mean_stopped * 100.0,
        worst_stopped * 100.0
    );
    assert!(mean > 0.95, "mean {mean}");
    assert!(worst > 0.9, "worst {worst}");
}

/// Counts sample rows delivered by a walk.
struct Count(usize);

impl Visitor for Count {
    fn record(&mut self, _: u64, r: Record<'_>) -> Result<(), RecordingError> {
        if let Record::Message { data, .. } = r
            && let Ok(b) = proto::decode_block(&data)
        {
            self.0 += b.t_ns.len();
        }
        Ok(())
    }
}
