//! The MCAP writer: turns channel groups, recording metadata, sample blocks
//! and events into a chunked, compressed, indexed MCAP stream on any
//! `Write + Seek`. It owns the file layout (topics, schemas, metadata names;
//! see [`RecordingWriter::new`]) and the chunking policy; it must not open
//! files (that is `file`) or read clocks (times come in with the data).

use std::collections::BTreeMap;
use std::io::{self, Seek, SeekFrom, Write};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use mcap::records::{MessageHeader, Metadata};

use super::error::RecordingError;
use super::proto;
use super::sample::{ChannelGroup, Event, SampleBlock};
use super::sink::Sink;
use super::stats::{META_STATS, Tally};

/// The topic of the events channel.
pub const EVENTS_TOPIC: &str = "/rigscope/events";
/// Name of the metadata record describing the recording.
pub const META_RECORDING: &str = "rigscope.recording";
/// Name of the metadata record describing every group and channel (JSON).
pub const META_CHANNELS: &str = "rigscope.channels";
/// Name of the metadata record a live identification leaves at the end of
/// a run (keys `final`: the estimate as `identify --format json` prints it,
/// `final_window_s`, `stats`, `history`, `errors`; JSON values).
pub const META_IDENTIFICATION: &str = "rigscope.identification";
/// Name of the rig description attachment.
pub const RIG_ATTACHMENT: &str = "rig.toml";
/// Value of the `format` key of [`META_RECORDING`].
pub const FORMAT: &str = "rigscope-recording";
pub const FORMAT_VERSION: &str = "1";

/// The topic of a channel group's sample blocks.
pub fn group_topic(group_name: &str) -> String {
    format!("/rigscope/{group_name}")
}

/// What a recording is of and how it was made.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecordingMeta {
    /// The rig file as read; stored as the `rig.toml` attachment.
    pub rig_toml: String,
    pub rig_name: String,
    pub rigscope_version: String,
    pub command_line: Vec<String>,
    /// Wall-clock start time (ns since the Unix epoch), from the caller.
    pub start_time_ns: i64,
    /// Free-form extra keys, stored as `extra.<key>`.
    pub extra: BTreeMap<String, String>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compression {
    /// zstd at the given level (1 is fast and still shrinks sensor data).
    Zstd {
        level: u32,
    },
    Lz4,
    None,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RecordingOptions {
    /// Close a chunk once it holds this much data time (per group). A crash
    /// loses at most about this much data. At least [`Self::MIN_CHUNK_INTERVAL_NS`].
    pub chunk_interval_ns: i64,
    /// Close a chunk once its uncompressed messages exceed this many bytes,
    /// whatever the data time (a bound on memory and on loss).
    pub max_chunk_bytes: u64,
    /// Close a chunk by data time only once its uncompressed messages hold
    /// at least this many bytes (0: always at the interval). For inputs a
    /// crash cannot lose (a file, the simulator) [`Self::for_file_input`]
    /// sets 1 MiB: fewer, larger chunks, so an hours-long recording has a
    /// short chunk index, and the writer, which keeps one index entry per
    /// chunk until the summary, stays small.
    pub min_chunk_bytes: u64,
    pub compression: Compression,
}

impl RecordingOptions {
    pub const MIN_CHUNK_INTERVAL_NS: i64 = 10_000_000;
    /// [`Self::min_chunk_bytes`] for [`Self::for_file_input`]: the python
    /// `mcap` writer's chunk size.
    pub const FILE_INPUT_CHUNK_BYTES: u64 = 1 << 20;

    /// The same options for a writer whose input is a file or the
    /// simulator (`simulate`, `convert`, `replay --out`): chunks of at
    /// least [`Self::FILE_INPUT_CHUNK_BYTES`].
    ///
    /// Their chunks are uncompressed: on the simulated 13-channel rig zstd
    /// level 1 saved 5 % of the file for over half of `simulate --out`'s
    /// CPU time, and lz4 1 % for a third of `replay --out`'s (its frame
    /// checksum repeats the chunk CRC). Every MCAP reader reads
    /// uncompressed chunks and the chunk CRC still guards them.
    pub fn for_file_input(self) -> Self {
        RecordingOptions {
            min_chunk_bytes: Self::FILE_INPUT_CHUNK_BYTES,
            compression: Compression::None,
            ..self
        }
    }
}

impl Default for RecordingOptions {
    /// zstd level 1 chunks, 100 ms of data time each: what `record` writes,
    /// where a crash may cut the file and quantised sensor data shrinks.
    fn default() -> Self {
        RecordingOptions {
            chunk_interval_ns: 100_000_000,
            max_chunk_bytes: 8 << 20,
            min_chunk_bytes: 0,
            compression: Compression::Zstd { level: 1 },
        }
    }
}

/// Running totals of a writer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WriteStats {
    /// Values written: rows times channels, summed over blocks.
    pub samples_written: u64,
    pub rows_written: u64,
    pub blocks: u64,
    pub events: u64,
    /// Chunks closed so far.
    pub chunks: u64,
    /// Bytes handed to the underlying writer (the file size so far).
    pub bytes: u64,
}

/// Counts the bytes that reach the underlying writer.
/// The end position is shared so that `stats()` can read it while the MCAP
/// writer owns the stream.
///
/// It also keeps the first I/O error the stream returned, and hands the
/// `mcap` writer a copy: the `mcap` crate wraps an error from writing a
/// message header in `io::Error::other` (through `binrw`), which loses
/// `raw_os_error()` (ENOSPC). With compressed chunks message headers go to
/// memory and the error surfaces unwrapped at the chunk's flush; with
/// uncompressed chunks they go straight to the file. [`take_io_error`]
/// puts the original back.
pub(crate) struct Counting<W> {
    inner: W,
    pos: u64,
    end: Arc<AtomicU64>,
    failure: Arc<Mutex<Option<io::Error>>>,
}

impl<W> Counting<W> {
    /// Keeps `e` and returns a copy of it (same kind and OS code).
    fn keep(&self, e: io::Error) -> io::Error {
        let copy = match e.raw_os_error() {
            Some(code) => io::Error::from_raw_os_error(code),
            None => io::Error::new(e.kind(), e.to_string()),
        };
        let mut slot = self.failure.lock().unwrap_or_else(|p| p.into_inner());
        slot.get_or_insert(e);
        copy
    }
}

impl<W: Write> Write for Counting<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf).map_err(|e| self.keep(e))?;
        self.pos += n as u64;
        self.end.fetch_max(self.pos, Ordering::Relaxed);
        Ok(n)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush().map_err(|e| self.keep(e))
    }
}

impl<W: Seek> Seek for Counting<W> {
    /// `stream_position()` (a seek by 0) is answered from the count: the
    /// `mcap` writer asks for it about eight times a chunk, and a
    /// `BufWriter` answers each by flushing its buffer and an `lseek`
    /// (`record`: 6 writes and 12 seeks a chunk, before).
    fn seek(&mut self, to: SeekFrom) -> io::Result<u64> {
        if to == SeekFrom::Current(0) {
            return Ok(self.pos);
        }
        self.pos = self.inner.seek(to).map_err(|e| self.keep(e))?;
        Ok(self.pos)
    }
}

/// `e` as a [`RecordingError`], with an I/O error replaced by the original
/// one the stream returned (see [`Counting`]).
fn take_io_error(failure: &Mutex<Option<io::Error>>, e: mcap::McapError) -> RecordingError {
    match e {
        mcap::McapError::Io(copy) => {
            let mut slot = failure.lock().unwrap_or_else(|p| p.into_inner());
            RecordingError::Write(slot.take().unwrap_or(copy))
        }
        e => e.into(),
    }
}

struct GroupChannel {
    id: u16,
    name: String,
    n_channels: usize,
    sequence: u32,
}

/// Writes one recording. Call [`finish`](Self::finish): dropping an
/// unfinished writer still tries to write the summary, but can only report
/// a failure on stderr.
pub struct RecordingWriter<W: Write + Seek> {
    mcap: Option<mcap::Writer<Counting<W>>>,
    groups: Vec<GroupChannel>,
    events_channel: u16,
    events_sequence: u32,
    options: RecordingOptions,
    /// Data time at which the open chunk started, per group.
    chunk_start_ns: Vec<Option<i64>>,
    chunk_bytes: u64,
    buf: Vec<u8>,
    stats: WriteStats,
    bytes: Arc<AtomicU64>,
    /// The stream's first I/O error, as it returned it (see [`Counting`]).
    failure: Arc<Mutex<Option<io::Error>>>,
    /// What `rigscope info` shows, kept as the blocks go by.
    tally: Tally,
}

fn write_options(options: &RecordingOptions, meta: &RecordingMeta) -> mcap::WriteOptions {
    let (compression, level) = match options.compression {
        Compression::Zstd { level } => (Some(mcap::Compression::Zstd), level),
        Compression::Lz4 => (Some(mcap::Compression::Lz4), 0),
        Compression::None => (None, 0),
    };
    mcap::WriteOptions::new()
        .profile("")
        .library(format!(
            "rigscope {} (mcap-rust {})",
            meta.rigscope_version,
            mcap::VERSION
        ))
        .compression(compression)
        .compression_level(level)
        // One core for compression: predictable, and the other core is the
        // acquisition's.
        .compression_threads(0)
        // We close chunks ourselves, by data time (see `after_block`).
        .chunk_size(None)
}

fn validate_groups(groups: &[ChannelGroup]) -> Result<(), RecordingError> {
    let invalid = |g: &ChannelGroup, c: &str, reason: &str| RecordingError::InvalidChannel {
        group: g.name.clone(),
        channel: c.to_string(),
        reason: reason.to_string(),
    };
    if groups.len() > usize::from(u16::MAX) {
        return Err(RecordingError::UnknownGroup {
            group: u16::MAX,
            groups: groups.len(),
        });
    }
    for (i, g) in groups.iter().enumerate() {
        if g.name.is_empty() || groups[..i].iter().any(|o| o.name == g.name) {
            return Err(invalid(g, "", "group names must be non-empty and unique"));
        }
        if g.channels.is_empty() {
            return Err(invalid(g, "", "a group needs at least one channel"));
        }
        for c in &g.channels {
            if !c.scale.is_finite() || !c.offset.is_finite() {
                return Err(invalid(g, &c.name, "scale and offset must be finite"));
            }
        }
    }
    Ok(())
}

/// The channel metadata map of a group's MCAP channel.
fn channel_metadata(index: usize, g: &ChannelGroup) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert("group_index".to_string(), index.to_string());
    m.insert("group".to_string(), g.name.clone());
    m.insert("n_channels".to_string(), g.channels.len().to_string());
    for (i, c) in g.channels.iter().enumerate() {
        let key = |k: &str| format!("channel.{i}.{k}");
        m.insert(key("name"), c.name.clone());
        m.insert(key("quantity"), c.quantity.clone());
        m.insert(key("unit"), c.unit.clone());
        // Rust's float Display is the shortest string that parses back exactly.
        m.insert(key("scale"), c.scale.to_string());
        m.insert(key("offset"), c.offset.to_string());
        m.insert(key("description"), c.description.clone());
        if let Some(labels) = &c.labels {
            let json = serde_json::to_string(labels).expect("a string map serialises");
            m.insert(key("labels"), json);
        }
    }
    m
}

fn recording_metadata(meta: &RecordingMeta) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert("format".into(), FORMAT.into());
    m.insert("format_version".into(), FORMAT_VERSION.into());
    m.insert("rig_name".into(), meta.rig_name.clone());
    m.insert("rigscope_version".into(), meta.rigscope_version.clone());
    m.insert(
        "command_line".into(),
        serde_json::Value::from(meta.command_line.clone()).to_string(),
    );
    m.insert("start_time_ns".into(), meta.start_time_ns.to_string());
    for (k, v) in &meta.extra {
        m.insert(format!("extra.{k}"), v.clone());
    }
    m
}

/// MCAP times are unsigned; negative source times index as 0 (the message
/// itself keeps the exact signed value).
fn log_time(t_ns: i64) -> u64 {
    u64::try_from(t_ns).unwrap_or(0)
}

impl<W: Write + Seek> RecordingWriter<W> {
    /// Starts a recording on `w`. Layout:
    /// - schemas `rigscope.SampleBlock` and `rigscope.Event` (encoding
    ///   `protobuf`, data a `FileDescriptorSet`; see `proto`);
    /// - one channel per group, topic `/rigscope/<group>`, message encoding
    ///   `protobuf`, metadata `group_index`, `group`, `n_channels` and
    ///   `channel.<i>.{name,quantity,unit,scale,offset,description}` (and
    ///   `channel.<i>.labels`, a JSON object, for channels with value labels);
    /// - channel [`EVENTS_TOPIC`] for events;
    /// - metadata records `rigscope.recording` (format, rig name, version,
    ///   command line as JSON, start time, `extra.*`) and
    ///   `rigscope.channels` (key `groups`: the groups as JSON);
    /// - attachment `rig.toml` (`application/toml`).
    pub fn new(
        w: W,
        groups: &[ChannelGroup],
        meta: &RecordingMeta,
        options: RecordingOptions,
    ) -> Result<Self, RecordingError> {
        validate_groups(groups)?;
        let mut options = options;
        options.chunk_interval_ns = options
            .chunk_interval_ns
            .max(RecordingOptions::MIN_CHUNK_INTERVAL_NS);
        let bytes = Arc::new(AtomicU64::new(0));
        let failure = Arc::new(Mutex::new(None));
        let mut w = w;
        // Where the stream starts: the count follows it from there.
        let pos = w.stream_position().map_err(RecordingError::Write)?;
        let counting = Counting {
            inner: w,
            pos,
            end: Arc::clone(&bytes),
            failure: Arc::clone(&failure),
        };
        let fail = |e| take_io_error(&failure, e);
        let mut mcap = write_options(&options, meta)
            .create(counting)
            .map_err(fail)?;
        let descriptor = proto::descriptor_set();
        let block_schema = mcap
            .add_schema(
                proto::SAMPLE_BLOCK_SCHEMA,
                proto::SCHEMA_ENCODING,
                &descriptor,
            )
            .map_err(fail)?;
        let event_schema = mcap
            .add_schema(proto::EVENT_SCHEMA, proto::SCHEMA_ENCODING, &descriptor)
            .map_err(fail)?;
        let mut channels = Vec::with_capacity(groups.len());
        for (i, g) in groups.iter().enumerate() {
            let id = mcap
                .add_channel(
                    block_schema,
                    &group_topic(&g.name),
                    proto::MESSAGE_ENCODING,
                    &channel_metadata(i, g),
                )
                .map_err(fail)?;
            channels.push(GroupChannel {
                id,
                name: g.name.clone(),
                n_channels: g.channels.len(),
                sequence: 0,
            });
        }
        let events_channel = mcap
            .add_channel(
                event_schema,
                EVENTS_TOPIC,
                proto::MESSAGE_ENCODING,
                &BTreeMap::new(),
            )
            .map_err(fail)?;
        write_header_records(&mut mcap, groups, meta).map_err(|e| restore(&failure, e))?;
        Ok(RecordingWriter {
            mcap: Some(mcap),
            chunk_start_ns: vec![None; channels.len()],
            groups: channels,
            events_channel,
            events_sequence: 0,
            options,
            chunk_bytes: 0,
            buf: Vec::new(),
            stats: WriteStats::default(),
            bytes,
            failure,
            tally: Tally::default(),
        })
    }

    fn mcap(&mut self) -> &mut mcap::Writer<Counting<W>> {
        // Only `finish_with_stats` and `drop` take the writer, and both
        // consume self, so it is always there.
        self.mcap
            .as_mut()
            .expect("RecordingWriter used after finish")
    }

    pub fn stats(&self) -> WriteStats {
        WriteStats {
            bytes: self.bytes.load(Ordering::Relaxed),
            ..self.stats
        }
    }

    /// Writes one block as one message on its group's topic: log time = the
    /// first source timestamp, publish time = host time.
    pub fn write_block(&mut self, b: &SampleBlock) -> Result<(), RecordingError> {
        let groups = self.groups.len();
        let g = self
            .groups
            .get_mut(usize::from(b.group))
            .ok_or(RecordingError::UnknownGroup {
                group: b.group,
                groups,
            })?;
        let rows = b.rows();
        if rows.checked_mul(g.n_channels) != Some(b.values.len()) {
            return Err(RecordingError::BlockShape {
                group: b.group,
                rows,
                channels: g.n_channels,
                values: b.values.len(),
            });
        }
        let first = b.t_source_ns.first().copied().unwrap_or(b.t_host_ns);
        let last = b.t_source_ns.last().copied().unwrap_or(b.t_host_ns);
        // Close the open chunk before a block that starts past its interval,
        // so chunks hold whole blocks and at most one interval of data.
        if let Some(start) = self.chunk_start_ns[usize::from(b.group)]
            && self.interval_full(first.saturating_sub(start))
        {
            self.close_chunk()?;
        }
        let g = &mut self.groups[usize::from(b.group)];
        proto::encode_block(
            &mut self.buf,
            &g.name,
            b.first_seq,
            b.t_host_ns,
            &b.t_source_ns,
            g.n_channels as u32,
            &b.values,
        );
        let header = MessageHeader {
            channel_id: g.id,
            sequence: g.sequence,
            log_time: log_time(first),
            publish_time: log_time(b.t_host_ns),
        };
        g.sequence = g.sequence.wrapping_add(1);
        let mcap = self
            .mcap
            .as_mut()
            .expect("RecordingWriter used after finish");
        mcap.write_to_known_channel(&header, &self.buf)
            .map_err(|e| take_io_error(&self.failure, e))?;
        self.chunk_bytes += self.buf.len() as u64;
        self.tally.block(b);
        self.stats.blocks += 1;
        self.stats.rows_written += rows as u64;
        self.stats.samples_written += b.values.len() as u64;
        let start = *self.chunk_start_ns[usize::from(b.group)].get_or_insert(first);
        // The chunk covers its samples' periods too: with a sample step of
        // dt, samples start..=last span last - start + dt. Counting it
        // closes a chunk as soon as it holds a full interval, not one block
        // later, so a crash loses at most one interval of data.
        let step = match b.t_source_ns.as_slice() {
            [a, b, ..] => b.saturating_sub(*a).max(0),
            _ => 0,
        };
        if self.interval_full(last.saturating_sub(start).saturating_add(step))
            || self.chunk_bytes >= self.options.max_chunk_bytes
        {
            self.close_chunk()?;
        }
        Ok(())
    }

    /// Whether the open chunk, spanning `span_ns` of data time, is due to
    /// close by time: a full interval, and at least `min_chunk_bytes`.
    fn interval_full(&self, span_ns: i64) -> bool {
        span_ns >= self.options.chunk_interval_ns
            && self.chunk_bytes >= self.options.min_chunk_bytes
    }

    /// Writes one event on [`EVENTS_TOPIC`] (log time = event time).
    pub fn write_event(&mut self, e: &Event) -> Result<(), RecordingError> {
        proto::encode_event(&mut self.buf, e);
        let header = MessageHeader {
            channel_id: self.events_channel,
            sequence: self.events_sequence,
            log_time: log_time(e.t_ns),
            publish_time: log_time(e.t_ns),
        };
        self.events_sequence = self.events_sequence.wrapping_add(1);
        let mcap = self
            .mcap
            .as_mut()
            .expect("RecordingWriter used after finish");
        mcap.write_to_known_channel(&header, &self.buf)
            .map_err(|e| take_io_error(&self.failure, e))?;
        self.chunk_bytes += self.buf.len() as u64;
        self.tally.event(e);
        self.stats.events += 1;
        Ok(())
    }

    /// Closes the open chunk (if any) and flushes the underlying writer, so
    /// everything written so far survives a crash. Call it when a source
    /// goes quiet; blocks close chunks by data time on their own.
    pub fn close_chunk(&mut self) -> Result<(), RecordingError> {
        if self.chunk_bytes > 0 {
            self.stats.chunks += 1;
        }
        let failure = Arc::clone(&self.failure);
        self.mcap()
            .flush()
            .map_err(|e| take_io_error(&failure, e))?;
        self.chunk_bytes = 0;
        self.chunk_start_ns.iter_mut().for_each(|s| *s = None);
        Ok(())
    }

    /// Writes a metadata record (e.g. a live fit's result at the end of a
    /// run); names starting `rigscope.` are rigscope's.
    pub fn write_metadata(
        &mut self,
        name: &str,
        metadata: BTreeMap<String, String>,
    ) -> Result<(), RecordingError> {
        let failure = Arc::clone(&self.failure);
        self.mcap()
            .write_metadata(&Metadata {
                name: name.to_string(),
                metadata,
            })
            .map_err(|e| take_io_error(&failure, e))
    }

    /// Closes the last chunk, writes the summary (indexes, statistics) and
    /// footer, and hands back the underlying writer.
    pub fn finish(self) -> Result<W, RecordingError> {
        self.finish_with_stats().map(|(w, _)| w)
    }

    /// Like [`finish`](Self::finish), also returning the final totals.
    pub fn finish_with_stats(mut self) -> Result<(W, WriteStats), RecordingError> {
        if self.chunk_bytes > 0 {
            self.stats.chunks += 1;
        }
        let mut mcap = self.mcap.take().expect("finish consumes the writer");
        write_totals(&mut mcap, &self.tally, self.groups.len())
            .map_err(|e| restore(&self.failure, e))?;
        mcap.finish().map_err(|e| take_io_error(&self.failure, e))?;
        let mut counting = mcap.into_inner();
        counting.flush().map_err(RecordingError::Write)?;
        let stats = self.stats();
        Ok((counting.inner, stats))
    }
}

/// `e`, with a write error replaced by the stream's original one.
fn restore(failure: &Mutex<Option<io::Error>>, e: RecordingError) -> RecordingError {
    match e {
        RecordingError::Write(copy) => take_io_error(failure, mcap::McapError::Io(copy)),
        e => e,
    }
}

/// The totals `rigscope info` shows (`rigscope.stats`), at the end.
fn write_totals<W: Write + Seek>(
    mcap: &mut mcap::Writer<W>,
    tally: &Tally,
    groups: usize,
) -> Result<(), RecordingError> {
    mcap.write_metadata(&Metadata {
        name: META_STATS.into(),
        metadata: tally.totals(groups).to_metadata(),
    })?;
    Ok(())
}

fn write_header_records<W: Write + Seek>(
    mcap: &mut mcap::Writer<W>,
    groups: &[ChannelGroup],
    meta: &RecordingMeta,
) -> Result<(), RecordingError> {
    mcap.write_metadata(&Metadata {
        name: META_RECORDING.into(),
        metadata: recording_metadata(meta),
    })?;
    let groups_json =
        serde_json::to_string(groups).map_err(|e| RecordingError::InvalidChannel {
            group: String::new(),
            channel: String::new(),
            reason: format!("cannot serialise channel groups: {e}"),
        })?;
    mcap.write_metadata(&Metadata {
        name: META_CHANNELS.into(),
        metadata: BTreeMap::from([("groups".to_string(), groups_json)]),
    })?;
    let t = log_time(meta.start_time_ns);
    mcap.attach(&mcap::Attachment {
        log_time: t,
        create_time: t,
        name: RIG_ATTACHMENT.into(),
        media_type: "application/toml".into(),
        data: std::borrow::Cow::Borrowed(meta.rig_toml.as_bytes()),
    })?;
    Ok(())
}

impl<W: Write + Seek> Sink for RecordingWriter<W> {
    type Error = RecordingError;
    fn write_block(&mut self, block: &SampleBlock) -> Result<(), RecordingError> {
        RecordingWriter::write_block(self, block)
    }
    fn write_event(&mut self, event: &Event) -> Result<(), RecordingError> {
        RecordingWriter::write_event(self, event)
    }
    fn finish(self: Box<Self>) -> Result<String, RecordingError> {
        let (_, s) = self.finish_with_stats()?;
        Ok(format!(
            "wrote {} rows, {} samples, {} events, {} bytes",
            s.rows_written, s.samples_written, s.events, s.bytes
        ))
    }
}

impl<W: Write + Seek> Drop for RecordingWriter<W> {
    fn drop(&mut self) {
        // Last resort: an unfinished writer (early return, panic) still gets
        // a summary so the file is complete, and a failure is at least said.
        if let Some(mut mcap) = self.mcap.take()
            && let Err(e) = write_totals(&mut mcap, &self.tally, self.groups.len())
                .map_err(|e| e.to_string())
                .and_then(|()| mcap.finish().map_err(|e| e.to_string()))
        {
            eprintln!("rigscope: recording dropped without finish(), and finishing it failed: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use std::io::Cursor;

    use super::*;
    use crate::recording::testutil;

    /// A disk that fills up after `room` bytes.
    struct FullDisk {
        inner: Cursor<Vec<u8>>,
        room: u64,
    }

    impl Write for FullDisk {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            if self.inner.position() + buf.len() as u64 > self.room {
                return Err(io::Error::from_raw_os_error(28)); // ENOSPC
            }
            self.inner.write(buf)
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    impl Seek for FullDisk {
        fn seek(&mut self, to: SeekFrom) -> io::Result<u64> {
            self.inner.seek(to)
        }
    }

    #[test]
    fn ten_ms_interval_closes_a_chunk_per_ten_ms_of_data() {
        let options = RecordingOptions {
            chunk_interval_ns: 10_000_000,
            ..Default::default()
        };
        let mut w = RecordingWriter::new(
            Cursor::new(Vec::new()),
            &testutil::groups(),
            &testutil::meta(),
            options,
        )
        .unwrap();
        for b in testutil::sim_blocks(1.0, 5, 0) {
            w.write_block(&b).unwrap();
        }
        let (_, stats) = w.finish_with_stats().unwrap();
        assert_eq!(stats.chunks, 100);
        assert_eq!(stats.rows_written, 1000);
        assert_eq!(stats.samples_written, 3000);

        // Below the minimum, the interval is raised to 10 ms.
        let options = RecordingOptions {
            chunk_interval_ns: 1,
            ..options
        };
        let mut w = RecordingWriter::new(
            Cursor::new(Vec::new()),
            &testutil::groups(),
            &testutil::meta(),
            options,
        )
        .unwrap();
        for b in testutil::sim_blocks(0.1, 5, 0) {
            w.write_block(&b).unwrap();
        }
        assert_eq!(w.finish_with_stats().unwrap().1.chunks, 10);
    }

    #[test]
    fn file_input_chunks_fill_to_the_minimum_and_read_back_whole() {
        let options = RecordingOptions {
            chunk_interval_ns: 10_000_000,
            ..Default::default()
        };
        let blocks = testutil::sim_blocks(2.0, 5, 0);
        let write = |options: RecordingOptions| {
            let mut w = RecordingWriter::new(
                Cursor::new(Vec::new()),
                &testutil::groups(),
                &testutil::meta(),
                options,
            )
            .unwrap();
            for b in &blocks {
                w.write_block(b).unwrap();
            }
            w.finish_with_stats().unwrap()
        };
        let (_, by_time) = write(options);
        let options = RecordingOptions {
            min_chunk_bytes: 20_000,
            ..options
        };
        let (file, filled) = write(options);
        assert_eq!(by_time.chunks, 200);
        // Each chunk holds at least 20 kB of messages, the last one less.
        let mut buf = Vec::new();
        let message_bytes: u64 = blocks
            .iter()
            .map(|b| {
                proto::encode_block(&mut buf, "sim", 0, 0, &b.t_source_ns, 3, &b.values);
                buf.len() as u64
            })
            .sum();
        assert!(filled.chunks > 1, "{filled:?}");
        assert!(
            filled.chunks <= message_bytes / 20_000 + 1,
            "{filled:?} for {message_bytes} bytes"
        );
        let read = crate::recording::RecordingReader::open(Cursor::new(file.into_inner()))
            .unwrap()
            .read_all()
            .unwrap();
        assert_eq!(read.blocks, blocks);
        assert_eq!(
            RecordingOptions::default().for_file_input().min_chunk_bytes,
            1 << 20
        );
    }

    #[test]
    fn full_disk_is_reported_with_the_os_error() {
        full_disk_reports_the_os_error(RecordingOptions {
            chunk_interval_ns: 10_000_000,
            ..Default::default()
        });
    }

    /// Uncompressed chunks lost the OS error code.
    #[test]
    fn full_disk_is_reported_with_the_os_error_on_uncompressed_chunks() {
        full_disk_reports_the_os_error(RecordingOptions {
            chunk_interval_ns: 10_000_000,
            compression: Compression::None,
            ..Default::default()
        });
        full_disk_reports_the_os_error(RecordingOptions::default().for_file_input());
    }

    fn full_disk_reports_the_os_error(options: RecordingOptions) {
        let disk = FullDisk {
            inner: Cursor::new(Vec::new()),
            room: 20_000,
        };
        let mut w =
            RecordingWriter::new(disk, &testutil::groups(), &testutil::meta(), options).unwrap();
        let err = testutil::sim_blocks(5.0, 10, 0)
            .iter()
            .find_map(|b| w.write_block(b).err())
            .expect("the disk fills up");
        match &err {
            RecordingError::Write(e) => assert_eq!(e.raw_os_error(), Some(28)),
            other => panic!("expected a write error, got {other:?}"),
        }
        let stats = w.stats();
        assert!(stats.bytes > 0 && stats.bytes <= 20_000, "{stats:?}");
        assert!(w.finish().is_err(), "finishing on a full disk fails too");
    }

    #[test]
    fn invalid_groups_are_refused() {
        let mut groups = testutil::groups();
        groups[0].channels[0].scale = f64::NAN;
        let err = RecordingWriter::new(
            Cursor::new(Vec::new()),
            &groups,
            &testutil::meta(),
            RecordingOptions::default(),
        )
        .err()
        .unwrap();
        assert!(
            matches!(err, RecordingError::InvalidChannel { .. }),
            "{err}"
        );
        let mut groups = testutil::groups();
        groups[1].name = "sim".into();
        assert!(
            RecordingWriter::new(
                Cursor::new(Vec::new()),
                &groups,
                &testutil::meta(),
                RecordingOptions::default()
            )
            .is_err()
        );
    }
}

#[cfg(test)]
#[path = "mcap_write_seeks.rs"]
mod seeks;
