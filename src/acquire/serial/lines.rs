//! The delimited-line decoder: a pure state machine fed arbitrary byte
//! chunks that yields one [`Row`] per good line, for serial ports and CSV
//! files alike.
//!
//! It owns line framing (`\n` or `\r\n`, lines split across chunks, lines
//! over [`MAX_LINE_BYTES`]), the field layout (delimiter, header, which
//! field feeds which channel, the device time field), number parsing and the
//! per-line and per-channel error counts. It must not touch ports, files,
//! clocks or tokio: callers hand it bytes and a host receive time and take
//! rows from a [`RowSink`]. Bad input is counted and skipped, never an
//! error; only a layout that cannot work (a field past the end of the line,
//! a header name that is not there) is, at the first line that shows it.

use super::number::parse_f64;
use crate::acquire::report::{InputReport, RejectedItem, excerpt};
use crate::rig::{Channel, Delimiter, FieldRef, Origin, TimeUnit};
use std::io::Read;

/// Longer lines are counted as `too_long` and skipped (a device that lost
/// its line ends, or binary noise).
pub const MAX_LINE_BYTES: usize = 4096;

/// Rejected lines kept (with number, excerpt and reason) until taken by
/// [`LineDecoder::take_rejected`]; the rest are only counted.
pub const MAX_PENDING_REJECTS: usize = 100;

/// The UTF-8 byte-order mark some tools write before a CSV header.
const BOM: &[u8] = b"\xEF\xBB\xBF";

/// Whether the first line names the fields.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HeaderMode {
    /// Every line is data.
    Absent,
    /// The first line is the header.
    Present,
    /// The first line is a header when any of its fields is not a number
    /// (CSV files of unknown origin).
    Auto,
}

/// How to read the lines of one stream.
#[derive(Clone, Debug, PartialEq)]
pub struct DecoderConfig {
    /// The port or file the lines come from, for error messages.
    pub stream: String,
    /// Where the rig file declares the source (names `time_field` errors).
    pub origin: Origin,
    pub delimiter: Delimiter,
    pub header: HeaderMode,
    /// The device timestamp field; `None`: rows carry the host time.
    pub time_field: Option<FieldRef>,
    pub time_unit: TimeUnit,
    /// Discard bytes up to the first line end: a port opened mid-stream
    /// starts with a partial line. Files and headed streams start clean.
    pub resync_at_start: bool,
}

impl DecoderConfig {
    /// A CSV file: header detected, time from `time_field` (the rig's
    /// default is the first column in seconds).
    pub fn csv_file(
        stream: &str,
        origin: Origin,
        delimiter: Delimiter,
        time_field: FieldRef,
        time_unit: TimeUnit,
    ) -> Self {
        DecoderConfig {
            stream: stream.to_string(),
            origin,
            delimiter,
            header: HeaderMode::Auto,
            time_field: Some(time_field),
            time_unit,
            resync_at_start: false,
        }
    }
}

/// A layout that cannot decode this stream (boxed: it is rare and large).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(transparent)]
pub struct LineError(Box<LineErrorKind>);

impl LineError {
    pub fn kind(&self) -> &LineErrorKind {
        &self.0
    }
}

impl From<LineErrorKind> for LineError {
    fn from(kind: LineErrorKind) -> Self {
        LineError(Box::new(kind))
    }
}

fn fail<T>(kind: LineErrorKind) -> Result<T, LineError> {
    Err(kind.into())
}

/// What is wrong with a layout. Each names the channel (and where the rig
/// file declares it) or the stream line that shows it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LineErrorKind {
    #[error("channel `{channel}` ({origin}) has no `field` to read from {stream}")]
    NoField {
        channel: String,
        origin: Origin,
        stream: String,
    },
    #[error(
        "channel `{channel}` ({origin}) names field \"{name}\", but {stream} has no header \
         (set `header = true`, or give a 0-based field index)"
    )]
    NameWithoutHeader {
        channel: String,
        origin: Origin,
        name: String,
        stream: String,
    },
    #[error(
        "channel `{channel}` ({origin}) reads field {index} (0-based), but line {line} of \
         {stream} has only {fields} fields"
    )]
    FieldOutOfRange {
        channel: String,
        origin: Origin,
        index: usize,
        fields: usize,
        stream: String,
        line: u64,
    },
    #[error(
        "channel `{channel}` ({origin}) reads field \"{name}\", which the header (line {line} \
         of {stream}) does not have; it has: {header}"
    )]
    UnknownFieldName {
        channel: String,
        origin: Origin,
        name: String,
        header: String,
        stream: String,
        line: u64,
    },
}

/// Counts of everything the decoder saw. Lines are counted once each, in
/// exactly one of `lines_ok`, the bad-line counters, `bad_time`,
/// `lines_with_value_errors`, `empty_lines` or `header_lines`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LineStats {
    pub bytes: u64,
    /// Lines decoded into rows.
    pub lines_ok: u64,
    /// Bad lines: a field count other than the layout's.
    pub bad_field_count: u64,
    /// Bad lines: not UTF-8.
    pub bad_utf8: u64,
    /// Bad lines: longer than [`MAX_LINE_BYTES`].
    pub too_long: u64,
    /// Lines whose time field is not a number.
    pub bad_time: u64,
    /// Lines skipped because a channel's field is not a number.
    pub lines_with_value_errors: u64,
    /// Per channel (in the decoder's channel order): lines whose field for
    /// that channel is not a number.
    pub value_errors: Vec<u64>,
    pub empty_lines: u64,
    /// The header line, and repeats of it (a device that reset).
    pub header_lines: u64,
    /// Bytes discarded while finding the first line end after a (re)open.
    pub resync_bytes: u64,
    /// Unterminated lines dropped by [`LineDecoder::discard_partial`].
    pub partial_discarded: u64,
}

impl LineStats {
    /// Structurally bad lines (field count, UTF-8, length).
    pub fn bad_lines(&self) -> u64 {
        self.bad_field_count + self.bad_utf8 + self.too_long
    }

    /// Every line that was skipped for an error.
    pub fn error_lines(&self) -> u64 {
        self.bad_lines() + self.bad_time + self.lines_with_value_errors
    }
}

/// One decoded line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row<'a> {
    /// 1-based line number in the stream (header and bad lines count).
    pub line: u64,
    /// The device timestamp, when a time field is configured.
    pub t_device_ns: Option<i64>,
    /// The host receive time of the chunk that completed the line.
    pub t_host_ns: i64,
    /// Engineering values (`raw * scale + offset`), one per channel.
    pub values: &'a [f64],
}

/// Where decoded rows go.
pub trait RowSink {
    fn row(&mut self, row: Row<'_>);
}

/// Collects rows in memory (tests, small files).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RowBuffer {
    pub t_device_ns: Vec<Option<i64>>,
    pub t_host_ns: Vec<i64>,
    /// Row-major values.
    pub values: Vec<f64>,
}

impl RowSink for RowBuffer {
    fn row(&mut self, row: Row<'_>) {
        self.t_device_ns.push(row.t_device_ns);
        self.t_host_ns.push(row.t_host_ns);
        self.values.extend_from_slice(row.values);
    }
}

/// A channel as the decoder needs it.
#[derive(Clone, Debug, PartialEq)]
struct ChannelField {
    name: String,
    field: FieldRef,
    scale: f64,
    offset: f64,
    origin: Origin,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Separator {
    Byte(u8),
    Whitespace,
}

/// What the first line fixed.
#[derive(Clone, Debug, PartialEq)]
struct Layout {
    separator: Separator,
    fields: usize,
    /// Per field: the channels it feeds.
    field_channels: Vec<Vec<usize>>,
    time_field: Option<usize>,
    /// The header text, to skip repeats of it.
    header: Option<String>,
}

/// How the decoder finds the start of a line after a (re)open.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Resync {
    /// Decode every line.
    Off,
    /// Skip to the first line end (a port opened mid-line).
    Skip,
    /// Keep the first line if it is whole (after a reconnect).
    Tentative,
}

/// The decoder. Feed it chunks with [`feed`](Self::feed); it reuses its
/// buffers, so after the first lines it does not allocate.
#[derive(Clone, Debug)]
pub struct LineDecoder {
    config: DecoderConfig,
    channels: Vec<ChannelField>,
    layout: Option<Layout>,
    /// Bytes of a line not yet ended.
    partial: Vec<u8>,
    /// The current line passed [`MAX_LINE_BYTES`]; skip to its end.
    overlong: bool,
    resync: Resync,
    line_no: u64,
    values: Vec<f64>,
    bad_channels: Vec<usize>,
    stats: LineStats,
    /// The first bytes of the current overlong line, for its excerpt.
    overlong_head: Vec<u8>,
    first_rejected: Option<RejectedItem>,
    pending: Vec<RejectedItem>,
}

impl LineDecoder {
    /// A decoder for `channels`, each read from its `mapping.field`.
    pub fn new(config: DecoderConfig, channels: &[Channel]) -> Result<Self, LineError> {
        let mut fields = Vec::with_capacity(channels.len());
        for c in channels {
            let Some(field) = c.mapping.field.clone() else {
                return fail(LineErrorKind::NoField {
                    channel: c.name.clone(),
                    origin: c.origin.clone(),
                    stream: config.stream.clone(),
                });
            };
            if let (FieldRef::Name(name), HeaderMode::Absent) = (&field, config.header) {
                return fail(LineErrorKind::NameWithoutHeader {
                    channel: c.name.clone(),
                    origin: c.origin.clone(),
                    name: name.clone(),
                    stream: config.stream.clone(),
                });
            }
            fields.push(ChannelField {
                name: c.name.clone(),
                field,
                scale: c.scale,
                offset: c.offset,
                origin: c.origin.clone(),
            });
        }
        if let (Some(FieldRef::Name(name)), HeaderMode::Absent) =
            (&config.time_field, config.header)
        {
            return fail(LineErrorKind::NameWithoutHeader {
                channel: "time_field".into(),
                origin: config.origin.clone(),
                name: name.clone(),
                stream: config.stream.clone(),
            });
        }
        let n = fields.len();
        Ok(LineDecoder {
            resync: if config.resync_at_start {
                Resync::Skip
            } else {
                Resync::Off
            },
            config,
            channels: fields,
            layout: None,
            partial: Vec::with_capacity(256),
            overlong: false,
            line_no: 0,
            values: vec![0.0; n],
            bad_channels: Vec::with_capacity(n),
            stats: LineStats {
                value_errors: vec![0; n],
                ..LineStats::default()
            },
            overlong_head: Vec::new(),
            first_rejected: None,
            pending: Vec::new(),
        })
    }

    /// The port or file the lines come from.
    pub fn stream(&self) -> &str {
        &self.config.stream
    }

    pub fn stats(&self) -> &LineStats {
        &self.stats
    }

    /// The stream's accounting: lines read (data lines, good and bad) and
    /// rejected, with the first rejected one. `format` is left empty.
    pub fn input_report(&self) -> InputReport {
        let s = &self.stats;
        InputReport {
            read: s.lines_ok + s.error_lines(),
            rejected: s.error_lines(),
            first_rejected: self.first_rejected.clone(),
            ..Default::default()
        }
    }

    /// The first line skipped for an error: "line N", a short printable
    /// excerpt, and why.
    pub fn first_rejected(&self) -> Option<&RejectedItem> {
        self.first_rejected.as_ref()
    }

    /// Rejected lines since the last call (location `line N`, excerpt,
    /// reason), at most [`MAX_PENDING_REJECTS`] kept between calls; the
    /// counts in [`stats`](Self::stats) are complete.
    pub fn take_rejected(&mut self) -> Vec<RejectedItem> {
        std::mem::take(&mut self.pending)
    }

    /// Keep one rejected line (the current one) for the report and events.
    fn reject(&mut self, text: &[u8], reason: String) {
        let item = RejectedItem {
            location: format!("line {}", self.line_no),
            excerpt: excerpt(text),
            reason,
        };
        if self.first_rejected.is_none() {
            self.first_rejected = Some(item.clone());
        }
        if self.pending.len() < MAX_PENDING_REJECTS {
            self.pending.push(item);
        }
    }

    /// Channel names, in row order.
    pub fn channel_names(&self) -> impl Iterator<Item = &str> {
        self.channels.iter().map(|c| c.name.as_str())
    }

    /// Decode a chunk received at `t_host_ns`. Errors only for a layout
    /// that cannot work (see [`LineError`]); bad lines are counted.
    pub fn feed<S: RowSink>(
        &mut self,
        mut bytes: &[u8],
        t_host_ns: i64,
        sink: &mut S,
    ) -> Result<(), LineError> {
        self.stats.bytes += bytes.len() as u64;
        while let Some(end) = memchr::memchr(b'\n', bytes) {
            let (line, rest) = (&bytes[..end], &bytes[end + 1..]);
            bytes = rest;
            let skip = match self.resync {
                Resync::Off => false,
                Resync::Skip => true,
                Resync::Tentative => !self.is_whole_line(line),
            };
            if self.resync == Resync::Tentative {
                self.resync = Resync::Off;
            }
            if skip {
                self.stats.resync_bytes += (self.partial.len() + end + 1) as u64;
                self.partial.clear();
                self.overlong = false;
                self.resync = Resync::Off;
            } else if self.overlong || self.partial.len() + line.len() > MAX_LINE_BYTES {
                self.line_no += 1;
                self.stats.too_long += 1;
                let mut head = std::mem::take(&mut self.overlong_head);
                if head.is_empty() {
                    head.extend_from_slice(&self.partial);
                    head.extend_from_slice(line);
                }
                head.truncate(2 * crate::acquire::report::EXCERPT_CHARS);
                self.reject(&head, format!("longer than {MAX_LINE_BYTES} bytes"));
                self.partial.clear();
                self.overlong = false;
            } else if self.partial.is_empty() {
                self.line(line, t_host_ns, sink)?;
            } else {
                let mut joined = std::mem::take(&mut self.partial);
                joined.extend_from_slice(line);
                let result = self.line(&joined, t_host_ns, sink);
                joined.clear();
                self.partial = joined;
                result?;
            }
        }
        self.buffer_partial(bytes);
        Ok(())
    }

    /// End of input (a file): decode a last line that has no line end.
    pub fn finish<S: RowSink>(&mut self, t_host_ns: i64, sink: &mut S) -> Result<(), LineError> {
        if self.resync == Resync::Skip || (self.partial.is_empty() && !self.overlong) {
            return Ok(());
        }
        self.feed(b"\n", t_host_ns, sink)?;
        self.stats.bytes -= 1;
        Ok(())
    }

    /// The stream broke (port lost, stop): drop an unterminated line. When
    /// `resync` (the port comes back), the first line after it is decoded
    /// if it is a whole one, and skipped into `resync_bytes` if it is the
    /// tail of a line the break cut (see [`Self::is_whole_line`]).
    pub fn discard_partial(&mut self, resync: bool) {
        if !self.partial.is_empty() || self.overlong {
            self.stats.partial_discarded += 1;
        }
        self.partial.clear();
        self.overlong = false;
        self.resync = if resync {
            Resync::Tentative
        } else {
            Resync::Off
        };
    }

    /// After a reconnect: is `line` (with what is buffered before it) a
    /// whole line rather than the tail of one? It must decode cleanly with
    /// the layout the stream already has: UTF-8, its field count, a time
    /// and values that parse (an empty line or the header count as whole).
    /// Before any layout, nothing is known, and the line is skipped.
    fn is_whole_line(&self, line: &[u8]) -> bool {
        let Some(layout) = &self.layout else {
            return false;
        };
        if self.overlong || self.partial.len() + line.len() > MAX_LINE_BYTES {
            return false;
        }
        let mut raw = self.partial.clone();
        raw.extend_from_slice(line);
        let raw = raw.strip_suffix(b"\r").unwrap_or(&raw[..]);
        let Ok(text) = std::str::from_utf8(raw) else {
            return false;
        };
        if text.trim().is_empty() || layout.header.as_deref() == Some(text) {
            return true;
        }
        let unit = self.config.time_unit;
        let mut clean = true;
        let count = for_each_field(text, layout.separator, |i, f| {
            if i >= layout.fields {
                return;
            }
            let bad_time = layout.time_field == Some(i) && parse_time_ns(f.trim(), unit).is_none();
            let bad_value = !layout.field_channels[i].is_empty() && parse_f64(f.trim()).is_none();
            clean &= !(bad_time || bad_value);
        });
        clean && count == layout.fields
    }

    /// Decode everything `reader` yields (a CSV file), then [`finish`].
    /// Rows carry `t_host_ns`; use a time field for real timestamps.
    ///
    /// [`finish`]: Self::finish
    pub fn decode_reader<R: Read, S: RowSink>(
        &mut self,
        mut reader: R,
        t_host_ns: i64,
        sink: &mut S,
    ) -> Result<(), DecodeReadError> {
        let mut buf = vec![0u8; 64 * 1024];
        loop {
            let n = match reader.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(DecodeReadError::Io(e)),
            };
            self.feed(&buf[..n], t_host_ns, sink)?;
        }
        self.finish(t_host_ns, sink)?;
        Ok(())
    }

    fn buffer_partial(&mut self, bytes: &[u8]) {
        if self.resync == Resync::Skip {
            self.stats.resync_bytes += bytes.len() as u64;
        } else if !self.overlong {
            if self.partial.len() + bytes.len() > MAX_LINE_BYTES {
                self.overlong_head.clear();
                self.overlong_head.extend_from_slice(&self.partial);
                self.overlong_head.extend_from_slice(bytes);
                self.overlong_head
                    .truncate(2 * crate::acquire::report::EXCERPT_CHARS);
                self.partial.clear();
                self.overlong = true;
            } else {
                self.partial.extend_from_slice(bytes);
            }
        }
    }

    fn line<S: RowSink>(
        &mut self,
        raw: &[u8],
        t_host_ns: i64,
        sink: &mut S,
    ) -> Result<(), LineError> {
        self.line_no += 1;
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        let raw = match self.line_no {
            1 => raw.strip_prefix(BOM).unwrap_or(raw),
            _ => raw,
        };
        let Ok(text) = std::str::from_utf8(raw) else {
            self.stats.bad_utf8 += 1;
            self.reject(raw, "not UTF-8".into());
            return Ok(());
        };
        if text.trim().is_empty() {
            self.stats.empty_lines += 1;
            return Ok(());
        }
        let Some(layout) = &self.layout else {
            return self.first_line(text, t_host_ns, sink);
        };
        if layout.header.as_deref() == Some(text) {
            self.stats.header_lines += 1;
            return Ok(());
        }
        self.data_line(text, t_host_ns, sink);
        Ok(())
    }

    /// Fix the layout from the first line; decode it if it is data.
    fn first_line<S: RowSink>(
        &mut self,
        text: &str,
        t_host_ns: i64,
        sink: &mut S,
    ) -> Result<(), LineError> {
        let separator = choose_separator(self.config.delimiter, text);
        let mut names = Vec::new();
        for_each_field(text, separator, |_, f| names.push(f.trim().to_string()));
        let is_header = match self.config.header {
            HeaderMode::Absent => false,
            HeaderMode::Present => true,
            HeaderMode::Auto => names.iter().any(|f| f.parse::<f64>().is_err()),
        };
        let header = is_header.then_some(names.as_slice());
        let mut field_channels = vec![Vec::new(); names.len()];
        for (i, c) in self.channels.iter().enumerate() {
            let index = self.resolve(&c.field, &c.name, &c.origin, header, names.len())?;
            field_channels[index].push(i);
        }
        let time_field = match &self.config.time_field {
            None => None,
            Some(f) => {
                let origin = &self.config.origin;
                Some(self.resolve(f, "time_field", origin, header, names.len())?)
            }
        };
        self.layout = Some(Layout {
            separator,
            fields: names.len(),
            field_channels,
            time_field,
            header: is_header.then(|| text.to_string()),
        });
        if is_header {
            self.stats.header_lines += 1;
        } else {
            self.data_line(text, t_host_ns, sink);
        }
        Ok(())
    }

    fn resolve(
        &self,
        field: &FieldRef,
        channel: &str,
        origin: &Origin,
        header: Option<&[String]>,
        fields: usize,
    ) -> Result<usize, LineError> {
        match (field, header) {
            (FieldRef::Index(i), _) if *i < fields => Ok(*i),
            (FieldRef::Index(i), _) => fail(LineErrorKind::FieldOutOfRange {
                channel: channel.to_string(),
                origin: origin.clone(),
                index: *i,
                fields,
                stream: self.config.stream.clone(),
                line: self.line_no,
            }),
            (FieldRef::Name(name), Some(h)) => h.iter().position(|f| f == name).ok_or_else(|| {
                LineError::from(LineErrorKind::UnknownFieldName {
                    channel: channel.to_string(),
                    origin: origin.clone(),
                    name: name.clone(),
                    // Quoted input: short and printable.
                    header: excerpt(h.join(", ").as_bytes()),
                    stream: self.config.stream.clone(),
                    line: self.line_no,
                })
            }),
            (FieldRef::Name(name), None) => fail(LineErrorKind::NameWithoutHeader {
                channel: channel.to_string(),
                origin: origin.clone(),
                name: name.clone(),
                stream: self.config.stream.clone(),
            }),
        }
    }

    /// The hot path: split, parse the mapped fields, emit or count.
    fn data_line<S: RowSink>(&mut self, text: &str, t_host_ns: i64, sink: &mut S) {
        let Some(layout) = &self.layout else { return };
        let channels = &self.channels;
        let values = &mut self.values;
        let bad = &mut self.bad_channels;
        bad.clear();
        let mut t_device_ns = None;
        let mut bad_time = false;
        let unit = self.config.time_unit;
        let count = for_each_field(text, layout.separator, |i, f| {
            if i >= layout.fields {
                return;
            }
            let f = trim(f);
            if layout.time_field == Some(i) {
                t_device_ns = parse_time_ns(f, unit);
                bad_time = t_device_ns.is_none();
            }
            let feeds = &layout.field_channels[i];
            if feeds.is_empty() {
                return;
            }
            match parse_f64(f) {
                Some(raw) => {
                    for &c in feeds {
                        values[c] = raw * channels[c].scale + channels[c].offset;
                    }
                }
                None => bad.extend_from_slice(feeds),
            }
        });
        if count != layout.fields {
            self.stats.bad_field_count += 1;
            let reason = format!("{count} fields where the first line has {}", layout.fields);
            self.reject(text.as_bytes(), reason);
        } else if bad_time {
            self.stats.bad_time += 1;
            let field = layout.time_field.unwrap_or_default();
            let reason = format!("the time (field {field}) is not a number");
            self.reject(text.as_bytes(), reason);
        } else if !bad.is_empty() {
            self.stats.lines_with_value_errors += 1;
            for &c in bad.iter() {
                self.stats.value_errors[c] += 1;
            }
            let mut names: Vec<&str> = bad.iter().map(|&c| channels[c].name.as_str()).collect();
            names.dedup();
            let reason = format!("not a number for channel(s) {}", names.join(", "));
            self.reject(text.as_bytes(), reason);
        } else {
            self.stats.lines_ok += 1;
            sink.row(Row {
                line: self.line_no,
                t_device_ns,
                t_host_ns,
                values,
            });
        }
    }
}

/// [`LineDecoder::decode_reader`] failed.
#[derive(Debug, thiserror::Error)]
pub enum DecodeReadError {
    #[error("reading failed")]
    Io(#[source] std::io::Error),
    #[error(transparent)]
    Layout(#[from] LineError),
}

/// `Auto`: the first of comma, tab, whitespace that the line contains.
pub(super) fn choose_separator(delimiter: Delimiter, text: &str) -> Separator {
    match delimiter {
        Delimiter::Comma => Separator::Byte(b','),
        Delimiter::Tab => Separator::Byte(b'\t'),
        Delimiter::Whitespace => Separator::Whitespace,
        Delimiter::Auto if text.contains(',') => Separator::Byte(b','),
        Delimiter::Auto if text.contains('\t') => Separator::Byte(b'\t'),
        Delimiter::Auto if text.trim().contains(' ') => Separator::Whitespace,
        Delimiter::Auto => Separator::Byte(b','),
    }
}

/// `text.trim()`, without its char walk for a field that starts and ends
/// in a printable ASCII byte (every number).
fn trim(text: &str) -> &str {
    let printable = |b: &u8| (b'!'..=b'~').contains(b);
    match text.as_bytes() {
        [a, .., z] if printable(a) && printable(z) => text,
        [a] if printable(a) => text,
        _ => text.trim(),
    }
}

/// Calls `f(index, field)` for each field; returns the field count.
pub(super) fn for_each_field(
    text: &str,
    separator: Separator,
    mut f: impl FnMut(usize, &str),
) -> usize {
    let mut n = 0;
    match separator {
        // An ASCII separator byte is a char boundary, so the fields are
        // str slices; one memchr pass over the line instead of a char
        // search per field (a sixth of `convert`'s CSV time).
        Separator::Byte(b) if b.is_ascii() => {
            let mut start = 0;
            for end in memchr::memchr_iter(b, text.as_bytes()) {
                f(n, &text[start..end]);
                n += 1;
                start = end + 1;
            }
            f(n, &text[start..]);
            n += 1;
        }
        Separator::Byte(b) => {
            for field in text.split(char::from(b)) {
                f(n, field);
                n += 1;
            }
        }
        Separator::Whitespace => {
            for field in text.split_ascii_whitespace() {
                f(n, field);
                n += 1;
            }
        }
    }
    n
}

/// A decimal timestamp (`12.345678`, `-3`, `1.5e-3`) in `unit`, to integer
/// nanoseconds, exactly from the digits (no f64 round trip), rounded half
/// away from zero below 1 ns. `None` for anything else or out of range.
pub fn parse_time_ns(text: &str, unit: TimeUnit) -> Option<i64> {
    let b = text.as_bytes();
    let (negative, mut i) = match b.first()? {
        b'-' => (true, 1),
        b'+' => (false, 1),
        _ => (false, 0),
    };
    // 10^30 leaves room in i128 for the unit's 10^9 and a few digits more.
    const MANTISSA_LIMIT: i128 = 1_000_000_000_000_000_000_000_000_000_000;
    let (mut mantissa, mut fraction_digits, mut digits) = (0i128, 0i32, 0usize);
    let mut seen_dot = false;
    while let Some(&c) = b.get(i) {
        match c {
            b'0'..=b'9' => {
                digits += 1;
                if mantissa < MANTISSA_LIMIT {
                    mantissa = mantissa * 10 + i128::from(c - b'0');
                    fraction_digits += i32::from(seen_dot);
                } else if !seen_dot {
                    return None;
                }
            }
            b'.' if !seen_dot => seen_dot = true,
            b'e' | b'E' => break,
            _ => return None,
        }
        i += 1;
    }
    if digits == 0 {
        return None;
    }
    let exponent = match b.get(i) {
        None => 0,
        Some(_) => super::number::exponent(&b[i + 1..], 3)?,
    };
    let unit_exponent = match unit {
        TimeUnit::S => 9,
        TimeUnit::Ms => 6,
        TimeUnit::Us => 3,
        TimeUnit::Ns => 0,
    };
    let power = unit_exponent + exponent - fraction_digits;
    let magnitude = if power >= 0 {
        mantissa.checked_mul(10i128.checked_pow(power as u32)?)?
    } else if power < -38 {
        0
    } else {
        let divisor = 10i128.pow((-power) as u32);
        (mantissa + divisor / 2) / divisor
    };
    i64::try_from(if negative { -magnitude } else { magnitude }).ok()
}

#[cfg(test)]
#[path = "lines_tests.rs"]
pub(crate) mod tests;
