//! A bounds-checked walk over the records of an MCAP file held in memory,
//! shared by the reader, `info` and `recover`. It frames every record
//! itself (opcode u8, length u64 LE, body), decompresses each chunk and
//! checks its CRC before handing any of its records on, so a visitor sees
//! whole chunks or nothing; it checks the data-section and summary CRCs and
//! both magics. It stops at the first damaged record and says where, so
//! lenient callers keep everything before it. Record bodies are parsed by
//! the `mcap` crate, after checks that keep its parser away from lengths
//! that would make it slice out of bounds.

use std::io::Read;

use mcap::records::{Record, op};

use super::error::RecordingError;

/// The largest uncompressed chunk accepted. rigscope writes chunks of at
/// most a few MiB; the bound stops a damaged size field from asking for an
/// absurd allocation.
pub const CHUNK_LIMIT: u64 = 512 << 20;

const RECORD_HEAD: u64 = 9;

/// Receives records in file order.
pub trait Visitor {
    /// A data-section record, or one from inside the chunk at `offset`.
    /// Chunks, message indexes and the summary section are not delivered.
    fn record(&mut self, offset: u64, record: Record<'_>) -> Result<(), RecordingError>;

    /// Every record of the chunk at `offset` has been delivered.
    fn chunk_end(&mut self, _offset: u64) -> Result<(), RecordingError> {
        Ok(())
    }
}

/// How far a walk got.
#[derive(Debug, Default)]
pub struct Walk {
    /// Header, data end, summary, footer and end magic all present and valid.
    pub complete: bool,
    /// The damage that stopped the walk, if it stopped early.
    pub stop: Option<RecordingError>,
    /// Offset just past the last record that was read whole (and, for a
    /// chunk, delivered).
    pub good_end: u64,
    pub chunks: u64,
    pub data_end_seen: bool,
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

/// Walks `bytes`. Damage ends the walk and is reported in [`Walk::stop`];
/// an error returned by the visitor is returned as `Err`.
pub fn walk(bytes: &[u8], v: &mut impl Visitor) -> Result<Walk, RecordingError> {
    let mut w = Walk::default();
    match walk_inner(bytes, v, &mut w) {
        Ok(()) => Ok(w),
        Err(Stop::Data(e)) => {
            w.stop = Some(e);
            Ok(w)
        }
        Err(Stop::Visitor(e)) => Err(e),
    }
}

pub fn check_magic(bytes: &[u8], offset: u64) -> Result<(), RecordingError> {
    let start = usize::try_from(offset).unwrap_or(usize::MAX);
    let have = bytes.get(start..).unwrap_or(&[]);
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

/// One framed record: opcode, body, offset of the next record.
fn frame(bytes: &[u8], pos: u64) -> Result<(u8, &[u8], u64), RecordingError> {
    let len = bytes.len() as u64;
    let available = len.saturating_sub(pos);
    let truncated = |needed| RecordingError::Truncated {
        offset: pos,
        needed,
        available,
    };
    if available < RECORD_HEAD {
        return Err(truncated(RECORD_HEAD));
    }
    let p = pos as usize; // pos < len <= usize::MAX
    let opcode = bytes[p];
    let mut l = [0u8; 8];
    l.copy_from_slice(&bytes[p + 1..p + 9]);
    let body_len = u64::from_le_bytes(l);
    let needed = RECORD_HEAD.saturating_add(body_len);
    if needed > available {
        return Err(truncated(needed));
    }
    let body = &bytes[p + 9..p + needed as usize];
    Ok((opcode, body, pos + needed))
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
        "zstd" => {
            zstd::bulk::decompress(data, size as usize).map_err(|e| bad(format!("zstd: {e}")))?
        }
        "lz4" => {
            let mut out = Vec::new();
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

/// The records inside the chunk at `offset`, all parsed and owned.
fn chunk_records(offset: u64, body: &[u8]) -> Result<Vec<Record<'static>>, RecordingError> {
    let Record::Chunk { header, data } = parse(offset, op::CHUNK, body)? else {
        unreachable!("parse_record maps the chunk opcode to a chunk")
    };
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
    let mut records = Vec::new();
    let mut pos = 0u64;
    while pos < inner.len() as u64 {
        // Offsets inside a chunk are reported as the chunk's own offset.
        let (opcode, body, next) = frame(&inner, pos).map_err(|_| RecordingError::BadRecord {
            offset,
            opcode: op::CHUNK,
            reason: format!("record at byte {pos} of the decompressed chunk runs past its end"),
        })?;
        records.push(parse(offset, opcode, body)?.into_owned());
        pos = next;
    }
    Ok(records)
}

fn walk_inner(bytes: &[u8], v: &mut impl Visitor, w: &mut Walk) -> Result<(), Stop> {
    check_magic(bytes, 0)?;
    let mut pos = mcap::MAGIC.len() as u64;
    w.good_end = pos;
    loop {
        let (opcode, body, next) = frame(bytes, pos)?;
        match opcode {
            op::CHUNK => {
                for r in chunk_records(pos, body)? {
                    v.record(pos, r).map_err(Stop::Visitor)?;
                }
                v.chunk_end(pos).map_err(Stop::Visitor)?;
                w.chunks += 1;
            }
            op::MESSAGE_INDEX => {}
            op::DATA_END => {
                check_data_crc(bytes, pos, body)?;
                w.data_end_seen = true;
                w.good_end = next;
                pos = next;
                break;
            }
            op::FOOTER => {
                return Err(Stop::Data(RecordingError::BadRecord {
                    offset: pos,
                    opcode,
                    reason: "footer before the data end record".into(),
                }));
            }
            _ => {
                let r = parse(pos, opcode, body)?;
                v.record(pos, r).map_err(Stop::Visitor)?;
            }
        }
        w.good_end = next;
        pos = next;
    }
    // Summary section: framed and skipped (the data section held it all),
    // up to the footer, whose CRC covers it.
    loop {
        let (opcode, body, next) = frame(bytes, pos)?;
        if opcode == op::FOOTER {
            check_footer(bytes, pos, body)?;
            check_magic(bytes, next)?;
            let end = next + mcap::MAGIC.len() as u64;
            if end != bytes.len() as u64 {
                return Err(Stop::Data(RecordingError::TrailingBytes { offset: end }));
            }
            w.complete = true;
            return Ok(());
        }
        pos = next;
    }
}

fn check_data_crc(bytes: &[u8], offset: u64, body: &[u8]) -> Result<(), RecordingError> {
    let Record::DataEnd(end) = parse(offset, op::DATA_END, body)? else {
        unreachable!("parse_record maps the data end opcode to data end")
    };
    let saved = end.data_section_crc;
    if saved != 0 {
        let calculated = crc32fast::hash(&bytes[..offset as usize]);
        if calculated != saved {
            return Err(RecordingError::BadDataCrc {
                offset,
                saved,
                calculated,
            });
        }
    }
    Ok(())
}

fn check_footer(bytes: &[u8], offset: u64, body: &[u8]) -> Result<(), RecordingError> {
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
    let covered = usize::try_from(start)
        .ok()
        .and_then(|s| bytes.get(s..end as usize));
    let calculated = covered.map(crc32fast::hash);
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
