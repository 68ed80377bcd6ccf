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

use std::collections::{BTreeMap, HashMap, HashSet};
use std::io::{Read, Seek, Write};

use mcap::records::{Record, op};
use serde::Serialize;

use super::error::RecordingError;
use super::mcap_write::{META_CHANNELS, META_RECORDING};
use super::proto;
use super::sample::{ChannelGroup, ChannelInfo, Event, EventKind};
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
    /// The `rigscope.channels` record was lost and rebuilt from the
    /// channel records.
    pub channels_rebuilt: bool,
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
    /// The channel groups, by group index, as the sample-block channel
    /// records describe them: the `rigscope.channels` record is rebuilt
    /// from them when damage or a cut lost it.
    groups: BTreeMap<usize, ChannelGroup>,
    /// The `rigscope.channels` record, held back until the end (see
    /// [`Rewriter::write_channels_record`]).
    channels_record: Option<mcap::records::Metadata>,
    recording_record_kept: bool,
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
                    if let Some((index, group)) = group_of_channel(&c.metadata) {
                        self.groups.insert(index, group);
                    }
                }
            }
            Record::Message { header, data } => self.message(offset, header, &data)?,
            // The writer's totals describe the file as written, not what is
            // kept: `info` recounts a recovered file.
            Record::Metadata(m) if m.name == super::stats::META_STATS => {}
            Record::Metadata(m) => {
                if m.name == META_CHANNELS {
                    self.writer(offset, op::METADATA)?;
                    self.channels_record = Some(m);
                    return Ok(());
                }
                if m.name == META_RECORDING {
                    self.recording_record_kept = true;
                }
                self.writer(offset, op::METADATA)?.write_metadata(&m)?
            }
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

/// A channel group as its sample-block channel record's metadata spells it
/// (see `RecordingWriter::new`), with its group index.
fn group_of_channel(m: &BTreeMap<String, String>) -> Option<(usize, ChannelGroup)> {
    let index = m.get("group_index")?.parse().ok()?;
    let n: usize = m.get("n_channels")?.parse().ok()?;
    let mut channels = Vec::with_capacity(n.min(1 << 12));
    for i in 0..n {
        let key = |k: &str| m.get(&format!("channel.{i}.{k}"));
        let text = |k: &str| key(k).cloned();
        let labels = match key("labels") {
            Some(json) => Some(serde_json::from_str(json).ok()?),
            None => None,
        };
        channels.push(ChannelInfo {
            name: text("name")?,
            quantity: text("quantity")?,
            unit: text("unit")?,
            scale: key("scale")?.parse().ok()?,
            offset: key("offset")?.parse().ok()?,
            description: text("description")?,
            labels,
        });
    }
    let name = m.get("group")?.clone();
    Some((index, ChannelGroup { name, channels }))
}

impl<W: Write + Seek> Rewriter<W> {
    /// Writes the `rigscope.channels` record, at the end. Metadata records
    /// carry no CRC, but the channel records sit in CRC-checked chunks and
    /// describe the same groups: when they describe every group (indexes
    /// 0..n), a kept record that does not parse to those groups (damaged)
    /// or a lost one (in a rigscope recording) is rebuilt from them, so
    /// that the samples stay readable.
    fn write_channels_record(&mut self) -> Result<(), RecordingError> {
        let whole = !self.groups.is_empty() && self.groups.keys().copied().eq(0..self.groups.len());
        let groups: Vec<ChannelGroup> = self.groups.values().cloned().collect();
        let kept = self.channels_record.take();
        let matches = |m: &mcap::records::Metadata| {
            m.metadata
                .get("groups")
                .and_then(|j| serde_json::from_str::<Vec<ChannelGroup>>(j).ok())
                .is_some_and(|g| g == groups)
        };
        let record = match kept {
            Some(m) if !whole || matches(&m) => m,
            Some(_) => self.rebuilt_channels_record(&groups)?,
            None if whole && self.recording_record_kept => self.rebuilt_channels_record(&groups)?,
            None => return Ok(()),
        };
        match self.writer.as_mut() {
            Some(w) => Ok(w.write_metadata(&record)?),
            None => Ok(()),
        }
    }

    fn rebuilt_channels_record(
        &mut self,
        groups: &[ChannelGroup],
    ) -> Result<mcap::records::Metadata, RecordingError> {
        let json = serde_json::to_string(groups).map_err(|e| RecordingError::InvalidChannel {
            group: String::new(),
            channel: String::new(),
            reason: format!("cannot serialise channel groups: {e}"),
        })?;
        self.report.channels_rebuilt = true;
        Ok(mcap::records::Metadata {
            name: META_CHANNELS.into(),
            metadata: BTreeMap::from([("groups".to_string(), json)]),
        })
    }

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
        groups: BTreeMap::new(),
        channels_record: None,
        recording_record_kept: false,
        report: RecoverReport::default(),
    };
    let walk = scan::walk(broken, scan::Mode::SkipDamage, &mut rw)?;
    if let Some(i) = rw.open_loss.take() {
        rw.write_loss_event(walk.good_end, i)?;
    }
    rw.write_channels_record()?;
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
#[path = "recover_tests.rs"]
mod tests;
