//! `rigscope recover`: rebuilds a readable, indexed MCAP file from one that
//! was cut short (killed process, full disk) or damaged. It keeps every
//! whole, CRC-valid chunk and every whole record outside chunks; a damaged
//! chunk (bad CRC, bad length, failed decompression) is skipped and reading
//! goes on at the next record that checks out (`scan`'s skipping walk), so
//! one flipped bit loses one chunk, not the rest of the file. Each lost
//! stretch is reported with its time range and recorded in the rebuilt
//! file as a `Gap` event. It writes a new file with a fresh summary; chunk
//! boundaries are kept as they were. It reads any `Read + Seek` (a chunk at
//! a time) and writes a `Write + Seek`; choosing file names is the
//! caller's job.

use std::collections::{HashMap, HashSet};
use std::io::{Read, Seek, Write};

use mcap::records::{Record, op};
use serde::Serialize;

use super::error::RecordingError;
use super::proto;
use super::sample::{Event, EventKind};
use super::scan::{self, Visitor};

/// What `recover` kept and dropped.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct RecoverReport {
    pub chunks_kept: u64,
    pub messages_kept: u64,
    /// Values (rows times channels) in the kept sample blocks.
    pub samples_kept: u64,
    pub bytes_dropped: u64,
    /// Offset just past the last record kept.
    pub last_good_offset: u64,
    /// The latest source timestamp kept (or message log time, for messages
    /// that are not sample blocks).
    pub last_time_ns: Option<i64>,
    /// The input was already a complete file.
    pub input_complete: bool,
    /// Why reading stopped before the end, if it did.
    pub stop_reason: Option<String>,
    /// Damaged stretches skipped, in file order.
    pub lost: Vec<LostRange>,
}

/// A damaged stretch `recover` skipped, and the data time it held.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct LostRange {
    /// Byte offsets: from the end of the last good record to where reading
    /// went on (`None`: nothing good followed).
    pub from_offset: u64,
    pub to_offset: Option<u64>,
    /// Data time lost: after the last sample kept before the damage, up to
    /// the first one kept after it (`None`: not known, or the end).
    pub from_ns: Option<i64>,
    pub to_ns: Option<i64>,
    pub reason: String,
}

impl LostRange {
    /// `12.300 s to 12.400 s`, in seconds of source time.
    pub fn times(&self) -> String {
        let s = |t: Option<i64>, none: &str| {
            t.map_or(none.to_string(), |t| format!("{:.3} s", t as f64 * 1e-9))
        };
        format!(
            "{} to {}",
            s(self.from_ns, "the start"),
            s(self.to_ns, "the end")
        )
    }
}

struct Rewriter<W: Write + Seek> {
    out: Option<W>,
    writer: Option<mcap::Writer<W>>,
    schemas: HashMap<u16, u16>,
    channels: HashMap<u16, u16>,
    block_channels: HashSet<u16>,
    block_schemas: HashSet<u16>,
    /// The rebuilt file's events channel, once known.
    events_channel: Option<u16>,
    events_sequence: u32,
    /// A skipped stretch whose end time is the next kept message's.
    open_loss: Option<usize>,
    report: RecoverReport,
}

impl<W: Write + Seek> Rewriter<W> {
    fn writer(&mut self, offset: u64, opcode: u8) -> Result<&mut mcap::Writer<W>, RecordingError> {
        self.writer.as_mut().ok_or(RecordingError::BadRecord {
            offset,
            opcode,
            reason: "record before the header".into(),
        })
    }

    fn start(&mut self, header: mcap::records::Header) -> Result<(), RecordingError> {
        let out = self.out.take().ok_or(RecordingError::BadRecord {
            offset: 8,
            opcode: op::HEADER,
            reason: "second header record".into(),
        })?;
        let options = mcap::WriteOptions::new()
            .profile(header.profile)
            .library(format!("{} (recovered by rigscope)", header.library))
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(1)
            .compression_threads(0)
            .chunk_size(Some(8 << 20));
        self.writer = Some(options.create(out)?);
        Ok(())
    }

    fn message(
        &mut self,
        offset: u64,
        mut header: mcap::records::MessageHeader,
        data: &[u8],
    ) -> Result<(), RecordingError> {
        let old = header.channel_id;
        // A message whose channel record was lost cannot be linked; skip it.
        let Some(&id) = self.channels.get(&old) else {
            return Ok(());
        };
        header.channel_id = id;
        let first = if self.block_channels.contains(&old) {
            proto::decode_block(data)
                .ok()
                .and_then(|b| b.t_ns.first().copied())
        } else {
            i64::try_from(header.log_time).ok()
        };
        if let Some(i) = self.open_loss.take() {
            self.report.lost[i].to_ns = first;
            self.write_loss_event(offset, i)?;
        }
        self.writer(offset, op::MESSAGE)?
            .write_to_known_channel(&header, data)?;
        let r = &mut self.report;
        r.messages_kept += 1;
        let mut last = i64::try_from(header.log_time).ok();
        if self.block_channels.contains(&old)
            && let Ok(b) = proto::decode_block(data)
        {
            r.samples_kept += b.values.len() as u64;
            last = b.t_ns.last().copied().or(last);
        }
        r.last_time_ns = r.last_time_ns.max(last);
        Ok(())
    }
}

impl<W: Write + Seek> Visitor for Rewriter<W> {
    fn record(&mut self, offset: u64, record: Record<'_>) -> Result<(), RecordingError> {
        match record {
            Record::Header(h) => self.start(h)?,
            Record::Schema { header, data } => {
                let id = self.writer(offset, op::SCHEMA)?.add_schema(
                    &header.name,
                    &header.encoding,
                    &data,
                )?;
                self.schemas.insert(header.id, id);
                if header.name == proto::SAMPLE_BLOCK_SCHEMA {
                    self.block_schemas.insert(header.id);
                }
            }
            Record::Channel(c) => {
                let schema = self.schemas.get(&c.schema_id).copied().unwrap_or(0);
                let id = self.writer(offset, op::CHANNEL)?.add_channel(
                    schema,
                    &c.topic,
                    &c.message_encoding,
                    &c.metadata,
                )?;
                self.channels.insert(c.id, id);
                if c.topic == super::mcap_write::EVENTS_TOPIC {
                    self.events_channel = Some(id);
                }
                if self.block_schemas.contains(&c.schema_id) {
                    self.block_channels.insert(c.id);
                }
            }
            Record::Message { header, data } => self.message(offset, header, &data)?,
            // The writer's totals describe the file as written, not what is
            // kept: `info` recounts a recovered file.
            Record::Metadata(m) if m.name == super::stats::META_STATS => {}
            Record::Metadata(m) => self.writer(offset, op::METADATA)?.write_metadata(&m)?,
            Record::Attachment { header, data, .. } => self
                .writer(offset, op::ATTACHMENT)?
                .attach(&mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data,
                })?,
            _ => {}
        }
        Ok(())
    }

    fn chunk_end(&mut self, offset: u64) -> Result<(), RecordingError> {
        // Close the rebuilt chunk where the original one ended.
        self.writer(offset, op::CHUNK)?.flush()?;
        self.report.chunks_kept += 1;
        Ok(())
    }

    fn skipped(&mut self, skip: &scan::Skip) -> Result<(), RecordingError> {
        if let Some(i) = self.open_loss.take() {
            // Two damaged stretches with nothing kept between them.
            self.write_loss_event(skip.from, i)?;
        }
        let header_end = skip.log_times.and_then(|(_, end)| i64::try_from(end).ok());
        self.report.lost.push(LostRange {
            from_offset: skip.from,
            to_offset: skip.to,
            from_ns: self.report.last_time_ns,
            to_ns: header_end,
            reason: skip.error.to_string(),
        });
        self.open_loss = Some(self.report.lost.len() - 1);
        Ok(())
    }
}

impl<W: Write + Seek> Rewriter<W> {
    /// Records lost range `i` as a `Gap` event in the rebuilt file (when it
    /// has an events channel and a writer).
    fn write_loss_event(&mut self, offset: u64, i: usize) -> Result<(), RecordingError> {
        let (Some(channel), Some(_)) = (self.events_channel, self.writer.as_ref()) else {
            return Ok(());
        };
        let lost = &self.report.lost[i];
        let t = lost.from_ns.or(lost.to_ns).unwrap_or(0);
        let event = Event {
            t_ns: t,
            kind: EventKind::Gap,
            group: None,
            count: 0,
            message: format!(
                "recover: data from {} lost (damaged bytes {}..{}: {})",
                lost.times(),
                lost.from_offset,
                lost.to_offset.map_or("end".into(), |o| o.to_string()),
                lost.reason
            ),
        };
        let mut buf = Vec::new();
        proto::encode_event(&mut buf, &event);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.events_sequence,
            log_time: u64::try_from(t).unwrap_or(0),
            publish_time: u64::try_from(t).unwrap_or(0),
        };
        self.events_sequence = self.events_sequence.wrapping_add(1);
        self.writer(offset, op::MESSAGE)?
            .write_to_known_channel(&header, &buf)?;
        Ok(())
    }
}

/// Rebuilds `broken` into `out`. Fails only when nothing can be kept (no
/// MCAP magic or header) or `out` cannot be written.
pub fn recover<W: Write + Seek>(broken: &[u8], out: W) -> Result<RecoverReport, RecordingError> {
    recover_from(std::io::Cursor::new(broken), out)
}

/// [`recover`] from any `Read + Seek`, a chunk at a time.
pub fn recover_from<R: Read + Seek, W: Write + Seek>(
    mut broken: R,
    out: W,
) -> Result<RecoverReport, RecordingError> {
    let len = broken
        .seek(std::io::SeekFrom::End(0))
        .map_err(|e| RecordingError::Read {
            offset: 0,
            source: e,
        })?;
    let mut rw = Rewriter {
        out: Some(out),
        writer: None,
        schemas: HashMap::new(),
        channels: HashMap::new(),
        block_channels: HashSet::new(),
        block_schemas: HashSet::new(),
        events_channel: None,
        events_sequence: 0,
        open_loss: None,
        report: RecoverReport::default(),
    };
    let walk = scan::walk(broken, scan::Mode::SkipDamage, &mut rw)?;
    if let Some(i) = rw.open_loss.take() {
        rw.write_loss_event(walk.good_end, i)?;
    }
    let Some(mut writer) = rw.writer.take() else {
        return Err(walk.stop.unwrap_or(RecordingError::BadRecord {
            offset: 8,
            opcode: op::HEADER,
            reason: "no header record".into(),
        }));
    };
    writer.finish()?;
    let mut out = writer.into_inner();
    out.flush().map_err(RecordingError::Write)?;
    let mut report = rw.report;
    report.input_complete = walk.complete;
    report.last_good_offset = walk.good_end;
    let skipped: u64 = walk
        .skipped
        .iter()
        .map(|s| s.to.unwrap_or(len).saturating_sub(s.from))
        .sum();
    let tail = match walk.skipped.last() {
        Some(s) if s.to.is_none() => 0,
        _ if walk.data_end_seen && walk.stop.is_none() => 0,
        _ => len.saturating_sub(walk.good_end),
    };
    report.bytes_dropped = skipped + tail;
    report.stop_reason = walk.stop.map(|e| e.to_string());
    Ok(report)
}

#[cfg(test)]
mod tests {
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

    #[test]
    fn ten_ms_chunks_and_truncation_keep_everything_before_the_cut() {
        // 1 s of 1 kHz data in 5-row blocks, chunks of 10 ms of data time.
        let blocks = testutil::sim_blocks(1.0, 5, 0);
        let bytes = testutil::write(&blocks, &[], ten_ms());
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
        let mut pos = 8;
        let mut chunks = 0;
        loop {
            let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
            if bytes[pos] == op::CHUNK {
                chunks += 1;
                if chunks == 3 {
                    bytes.truncate(pos + 9 + len / 2);
                    bytes[pos + 1..pos + 9].copy_from_slice(&u64::MAX.to_le_bytes());
                    break;
                }
            }
            pos += 9 + len;
        }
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
        // 2 s at 1 kHz in 5-row blocks, 10 ms chunks: 200 data chunks.
        let blocks = testutil::sim_blocks(2.0, 5, 0);
        let bytes = testutil::write(&blocks, &[], ten_ms());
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
        let blocks = testutil::sim_blocks(10.0, 10, 0);
        let bytes = testutil::write(&blocks, &testutil::events(), RecordingOptions::default());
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
}
