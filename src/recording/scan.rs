//! A bounds-checked, streaming walk over the records of an MCAP file on any
//! `Read + Seek`, shared by the reader, `info` and `recover`. It frames
//! every record itself (opcode u8, length u64 LE, body), reading one record
//! at a time, so memory is bounded by the largest record (a chunk), not by
//! the file. It decompresses each chunk and checks its CRC before handing
//! any of its records on, so a visitor sees whole chunks or nothing; it
//! checks the data-section and summary CRCs and both magics. A strict walk
//! stops at the first damaged record and says where, so lenient callers
//! keep everything before it; a [`Mode::SkipDamage`] walk (for `recover`)
//! steps over a damaged stretch to the next record that checks out (see
//! `resync`) and reports what it skipped. Record bodies are parsed by the
//! `mcap` crate, after checks that keep its parser away from lengths that
//! would make it slice out of bounds.

use std::io::{Read, Seek};

use mcap::records::{Record, op};

use super::error::RecordingError;
use super::input::Input;
use super::resync;

/// The largest uncompressed chunk accepted. rigscope writes chunks of at
/// most a few MiB; the bound stops a damaged size field from asking for an
/// absurd allocation.
pub const CHUNK_LIMIT: u64 = 512 << 20;

pub const RECORD_HEAD: u64 = 9;

/// Receives records in file order.
pub trait Visitor {
    /// A data-section record, or one from inside the chunk at `offset`.
    /// Chunks, message indexes and the summary section are not delivered.
    fn record(&mut self, offset: u64, record: Record<'_>) -> Result<(), RecordingError>;

    /// Every record of the chunk at `offset` has been delivered.
    fn chunk_end(&mut self, _offset: u64) -> Result<(), RecordingError> {
        Ok(())
    }

    /// A [`Mode::SkipDamage`] walk stepped over damaged bytes.
    fn skipped(&mut self, _skip: &Skip) -> Result<(), RecordingError> {
        Ok(())
    }
}

/// Whether damage ends the walk.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Stop at the first damaged record.
    Strict,
    /// Skip a damaged stretch and go on at the next chunk (or metadata,
    /// attachment or data end record) that checks out.
    SkipDamage,
}

/// A damaged stretch a [`Mode::SkipDamage`] walk stepped over.
#[derive(Debug)]
pub struct Skip {
    /// Where the damaged stretch starts (the end of the last good record).
    pub from: u64,
    /// Where reading went on (`None`: nothing good followed).
    pub to: Option<u64>,
    /// What was wrong at the first damaged record.
    pub error: RecordingError,
    /// The log-time range of the damaged chunk, from its header, when the
    /// header itself could still be parsed.
    pub log_times: Option<(u64, u64)>,
}

/// How far a walk got.
#[derive(Debug, Default)]
pub struct Walk {
    /// Header, data end, summary, footer and end magic all present and valid
    /// (and, for a skipping walk, nothing was skipped).
    pub complete: bool,
    /// The damage that stopped the walk, if it stopped early.
    pub stop: Option<RecordingError>,
    /// Offset just past the last record that was read whole (and, for a
    /// chunk, delivered).
    pub good_end: u64,
    pub chunks: u64,
    pub data_end_seen: bool,
    /// Damaged stretches stepped over ([`Mode::SkipDamage`] only).
    pub skipped: Vec<Skip>,
    /// The length of the file walked.
    pub file_len: u64,
}

enum Stop {
    Data(RecordingError),
    Visitor(RecordingError),
}

impl From<RecordingError> for Stop {
    fn from(e: RecordingError) -> Self {
        Stop::Data(e)
    }
}

/// Walks the file in `r` from its start. Damage ends the walk (or, with
/// [`Mode::SkipDamage`], is stepped over) and is reported in the [`Walk`];
/// an error returned by the visitor, or a failing read, is returned as `Err`.
pub fn walk<R: Read + Seek>(
    r: R,
    mode: Mode,
    v: &mut impl Visitor,
) -> Result<Walk, RecordingError> {
    let mut input = Input::new(r)?;
    let mut w = Walk {
        file_len: input.len(),
        ..Walk::default()
    };
    match walk_inner(&mut input, mode, v, &mut w) {
        Ok(()) => Ok(w),
        Err(Stop::Data(RecordingError::Read { offset, source })) => {
            Err(RecordingError::Read { offset, source })
        }
        Err(Stop::Data(e)) => {
            w.stop = Some(e);
            Ok(w)
        }
        Err(Stop::Visitor(e)) => Err(e),
    }
}

/// Walks a file held in memory.
pub fn walk_bytes(bytes: &[u8], v: &mut impl Visitor) -> Result<Walk, RecordingError> {
    walk(std::io::Cursor::new(bytes), Mode::Strict, v)
}

pub fn check_magic(have: &[u8], offset: u64) -> Result<(), RecordingError> {
    let n = have.len().min(mcap::MAGIC.len());
    if have[..n] != mcap::MAGIC[..n] {
        return Err(RecordingError::BadMagic { offset });
    }
    if n < mcap::MAGIC.len() {
        return Err(RecordingError::Truncated {
            offset,
            needed: mcap::MAGIC.len() as u64,
            available: n as u64,
        });
    }
    Ok(())
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    let s = b.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
}

/// Whether an attachment body is long enough for its own length fields
/// (the `mcap` parser slices by them without checking).
fn attachment_fits(body: &[u8]) -> bool {
    let Some(name) = u32_at(body, 16) else {
        return false;
    };
    let media_at = 20usize.saturating_add(name as usize);
    let Some(media) = u32_at(body, media_at) else {
        return false;
    };
    let header = media_at.saturating_add(4).saturating_add(media as usize);
    header.saturating_add(8 + 4) <= body.len()
}

/// Parses a record body with the `mcap` crate, guarded.
pub fn parse(offset: u64, opcode: u8, body: &[u8]) -> Result<Record<'_>, RecordingError> {
    let bad = |reason: String| RecordingError::BadRecord {
        offset,
        opcode,
        reason,
    };
    if opcode == op::ATTACHMENT && !attachment_fits(body) {
        return Err(bad("attachment lengths exceed the record".into()));
    }
    mcap::parse_record(opcode, body).map_err(|e| match e {
        mcap::McapError::BadAttachmentCrc { saved, calculated } => bad(format!(
            "attachment CRC: saved {saved:08x}, calculated {calculated:08x}"
        )),
        e => bad(e.to_string()),
    })
}

fn decompress(
    offset: u64,
    compression: &str,
    data: &[u8],
    size: u64,
) -> Result<Vec<u8>, RecordingError> {
    let bad = |reason: String| RecordingError::BadRecord {
        offset,
        opcode: op::CHUNK,
        reason,
    };
    if size > CHUNK_LIMIT {
        return Err(RecordingError::ChunkTooLarge {
            offset,
            uncompressed_size: size,
            limit: CHUNK_LIMIT,
        });
    }
    let out = match compression {
        "" => data.to_vec(),
        "zstd" => zstd_decompress(data, size as usize).map_err(|e| bad(format!("zstd: {e}")))?,
        "lz4" => {
            let mut out = Vec::with_capacity(size as usize);
            lz4::Decoder::new(data)
                .and_then(|d| d.take(size + 1).read_to_end(&mut out))
                .map_err(|e| bad(format!("lz4: {e}")))?;
            out
        }
        other => return Err(bad(format!("unsupported chunk compression {other:?}"))),
    };
    if out.len() as u64 != size {
        return Err(bad(format!(
            "chunk decompresses to {} bytes, its header says {size}",
            out.len()
        )));
    }
    Ok(out)
}

thread_local! {
    /// One zstd decompression context per thread, reused for every chunk:
    /// creating one costs as much as decompressing a 20 KB chunk (a third
    /// of a replay's time before it was reused). Reuse keeps no data
    /// between chunks; each chunk is still its own frame.
    static ZSTD: std::cell::RefCell<Option<zstd::bulk::Decompressor<'static>>> =
        const { std::cell::RefCell::new(None) };
}

fn zstd_decompress(data: &[u8], size: usize) -> std::io::Result<Vec<u8>> {
    ZSTD.with(|cell| {
        let mut cell = cell.borrow_mut();
        let d = match cell.as_mut() {
            Some(d) => d,
            None => cell.insert(zstd::bulk::Decompressor::new()?),
        };
        d.decompress(data, size)
    })
}

/// The decompressed, CRC-checked contents of the chunk record at `offset`.
pub fn chunk_data(offset: u64, body: &[u8]) -> Result<Vec<u8>, RecordingError> {
    let Record::Chunk { header, data } = parse(offset, op::CHUNK, body)? else {
        unreachable!("parse_record maps the chunk opcode to a chunk")
    };
    // The compressed data must end the record: a damaged record length
    // that still holds the data would otherwise pass, and the walk would
    // go on in the middle of later records.
    let header_len = 8 + 8 + 8 + 4 + 4 + header.compression.len() + 8;
    if (header_len as u64).checked_add(header.compressed_size) != Some(body.len() as u64) {
        return Err(RecordingError::BadRecord {
            offset,
            opcode: op::CHUNK,
            reason: format!(
                "chunk record of {} bytes holds {} compressed bytes after a {header_len}-byte header",
                body.len(),
                header.compressed_size
            ),
        });
    }
    let inner = decompress(offset, &header.compression, &data, header.uncompressed_size)?;
    if header.uncompressed_crc != 0 {
        let calculated = crc32fast::hash(&inner);
        if calculated != header.uncompressed_crc {
            return Err(RecordingError::BadChunkCrc {
                offset,
                saved: header.uncompressed_crc,
                calculated,
            });
        }
    }
    Ok(inner)
}

/// The records inside a decompressed chunk (from [`chunk_data`] of the
/// chunk at `offset`), all parsed, borrowing from `inner`.
pub fn chunk_records(offset: u64, inner: &[u8]) -> Result<Vec<Record<'_>>, RecordingError> {
    let mut records = Vec::new();
    let mut pos = 0usize;
    while pos < inner.len() {
        // Offsets inside a chunk are reported as the chunk's own offset.
        let overrun = || RecordingError::BadRecord {
            offset,
            opcode: op::CHUNK,
            reason: format!("record at byte {pos} of the decompressed chunk runs past its end"),
        };
        let head = inner
            .get(pos..pos + RECORD_HEAD as usize)
            .ok_or_else(overrun)?;
        let mut l = [0u8; 8];
        l.copy_from_slice(&head[1..9]);
        let len = usize::try_from(u64::from_le_bytes(l)).map_err(|_| overrun())?;
        let start = pos + RECORD_HEAD as usize;
        let end = start.checked_add(len).ok_or_else(overrun)?;
        let body = inner.get(start..end).ok_or_else(overrun)?;
        records.push(parse(offset, head[0], body)?);
        pos = end;
    }
    Ok(records)
}

/// Decompresses, checks and delivers the chunk whose body is `body`.
fn deliver_chunk(offset: u64, body: &[u8], v: &mut impl Visitor) -> Result<(), Stop> {
    let inner = chunk_data(offset, body)?;
    for r in chunk_records(offset, &inner)? {
        v.record(offset, r).map_err(Stop::Visitor)?;
    }
    v.chunk_end(offset).map_err(Stop::Visitor)
}

/// The data section, from the start magic through the data end record.
/// Returns false when a skipping walk found nothing good after damage.
fn data_section<R: Read + Seek>(
    input: &mut Input<R>,
    mode: Mode,
    v: &mut impl Visitor,
    w: &mut Walk,
) -> Result<bool, Stop> {
    let mut pos = mcap::MAGIC.len() as u64;
    w.good_end = pos;
    loop {
        let record = input.frame(pos);
        let outcome = match record {
            Ok((opcode, body, next)) => {
                let done = match opcode {
                    op::CHUNK => deliver_chunk(pos, &body, v).map(|()| {
                        w.chunks += 1;
                        false
                    }),
                    // A skipping walk checks them: a chunk whose opcode
                    // byte was damaged into this one must not pass silently.
                    op::MESSAGE_INDEX if mode == Mode::SkipDamage => {
                        parse(pos, opcode, &body).map(|_| false).map_err(Stop::Data)
                    }
                    op::MESSAGE_INDEX => Ok(false),
                    op::DATA_END => {
                        let skipped = !w.skipped.is_empty();
                        check_data_crc(input, pos, &body, skipped).map(|()| true)
                    }
                    op::FOOTER => Err(Stop::Data(RecordingError::BadRecord {
                        offset: pos,
                        opcode,
                        reason: "footer before the data end record".into(),
                    })),
                    _ if mode == Mode::SkipDamage && !resync::known_opcode(opcode) => {
                        Err(Stop::Data(RecordingError::BadRecord {
                            offset: pos,
                            opcode,
                            reason: "unknown opcode".into(),
                        }))
                    }
                    _ => parse(pos, opcode, &body)
                        .map_err(Stop::Data)
                        .and_then(|r| v.record(pos, r).map_err(Stop::Visitor))
                        .map(|()| false),
                };
                done.map(|d| (d, next))
            }
            Err(e) => Err(Stop::Data(e)),
        };
        match outcome {
            Ok((data_end, next)) => {
                w.good_end = next;
                pos = next;
                if data_end {
                    w.data_end_seen = true;
                    input.start_summary(pos);
                    return Ok(true);
                }
            }
            Err(Stop::Data(e)) if mode == Mode::SkipDamage && !e.is_read() => {
                let log_times = input.chunk_log_times_at(pos);
                let to = resync::next_good(input, w.good_end, pos)?;
                let skip = Skip {
                    from: w.good_end,
                    to,
                    error: e,
                    log_times,
                };
                v.skipped(&skip).map_err(Stop::Visitor)?;
                w.skipped.push(skip);
                match to {
                    Some(to) => pos = to,
                    None => return Ok(false),
                }
            }
            Err(e) => return Err(e),
        }
    }
}

fn walk_inner<R: Read + Seek>(
    input: &mut Input<R>,
    mode: Mode,
    v: &mut impl Visitor,
    w: &mut Walk,
) -> Result<(), Stop> {
    let magic = input.read_at(0, mcap::MAGIC.len())?;
    check_magic(&magic, 0)?;
    input.hash(0, &magic);
    if !data_section(input, mode, v, w)? {
        return Ok(());
    }
    // Summary section: framed and skipped (the data section held it all),
    // up to the footer, whose CRC covers it.
    let mut pos = w.good_end;
    loop {
        let (opcode, body, next) = input.frame(pos)?;
        if opcode == op::FOOTER {
            check_footer(input, pos, &body)?;
            let magic = input.read_at(next, mcap::MAGIC.len())?;
            check_magic(&magic, next)?;
            let end = next + mcap::MAGIC.len() as u64;
            if end != input.len() {
                return Err(Stop::Data(RecordingError::TrailingBytes { offset: end }));
            }
            w.complete = w.skipped.is_empty();
            return Ok(());
        }
        pos = next;
    }
}

fn check_data_crc<R: Read + Seek>(
    input: &mut Input<R>,
    offset: u64,
    body: &[u8],
    skipped: bool,
) -> Result<(), Stop> {
    let Record::DataEnd(end) = parse(offset, op::DATA_END, body)? else {
        unreachable!("parse_record maps the data end opcode to data end")
    };
    let saved = end.data_section_crc;
    // After a skip the CRC cannot match; the skip is already reported.
    if saved != 0 && !skipped {
        let calculated = input.data_crc(offset);
        if calculated != Some(saved) {
            return Err(Stop::Data(RecordingError::BadDataCrc {
                offset,
                saved,
                calculated: calculated.unwrap_or(0),
            }));
        }
    }
    Ok(())
}

fn check_footer<R: Read + Seek>(
    input: &mut Input<R>,
    offset: u64,
    body: &[u8],
) -> Result<(), RecordingError> {
    let Record::Footer(f) = parse(offset, op::FOOTER, body)? else {
        unreachable!("parse_record maps the footer opcode to a footer")
    };
    if f.summary_crc == 0 {
        return Ok(());
    }
    // The CRC runs from the summary start through the footer's
    // summary_offset_start field.
    let start = if f.summary_start == 0 {
        offset
    } else {
        f.summary_start
    };
    let end = offset + RECORD_HEAD + 16;
    let calculated = input.crc_of(start, end)?;
    if calculated != Some(f.summary_crc) {
        return Err(RecordingError::BadRecord {
            offset,
            opcode: op::FOOTER,
            reason: format!(
                "summary CRC: saved {:08x}, calculated {}",
                f.summary_crc,
                calculated.map_or("nothing (summary start out of range)".into(), |c| format!(
                    "{c:08x}"
                ))
            ),
        });
    }
    Ok(())
}
