//! Positioned reads from an MCAP file on any `Read + Seek`: framing one
//! record at a time (opcode, length, body) with the bounds checks that turn
//! a cut or damaged file into an error naming the offset, and the running
//! CRC of the data section. It owns no policy about what a record means
//! (that is `scan`, `index` and `stream`).

use std::io::{BufReader, Read, Seek, SeekFrom};

use super::error::RecordingError;
use super::scan::{CHUNK_LIMIT, RECORD_HEAD};

/// The largest record body accepted: a chunk at the limit, plus its header.
pub const RECORD_LIMIT: u64 = CHUNK_LIMIT + (1 << 20);

pub struct Input<R> {
    r: BufReader<R>,
    /// Where `r` is.
    at: u64,
    len: u64,
    /// CRC of the bytes `[0, hashed_to)`, while they are read in order.
    hasher: Option<crc32fast::Hasher>,
    hashed_to: u64,
}

impl<R: Read + Seek> Input<R> {
    pub fn new(mut r: R) -> Result<Self, RecordingError> {
        let len = r.seek(SeekFrom::End(0)).map_err(|e| read_error(0, e))?;
        r.seek(SeekFrom::Start(0)).map_err(|e| read_error(0, e))?;
        Ok(Input {
            r: BufReader::with_capacity(256 << 10, r),
            at: 0,
            len,
            hasher: Some(crc32fast::Hasher::new()),
            hashed_to: 0,
        })
    }

    #[allow(clippy::len_without_is_empty)] // a file length, not a collection
    pub fn len(&self) -> u64 {
        self.len
    }

    pub fn into_inner(self) -> R {
        self.r.into_inner()
    }

    fn seek(&mut self, pos: u64) -> Result<(), RecordingError> {
        if pos != self.at {
            let delta = pos as i128 - self.at as i128;
            match i64::try_from(delta) {
                Ok(d) => self.r.seek_relative(d),
                Err(_) => self.r.seek(SeekFrom::Start(pos)).map(|_| ()),
            }
            .map_err(|e| read_error(pos, e))?;
            self.at = pos;
        }
        Ok(())
    }

    fn fill(&mut self, buf: &mut [u8]) -> Result<(), RecordingError> {
        let at = self.at;
        self.r.read_exact(buf).map_err(|e| read_error(at, e))?;
        self.at += buf.len() as u64;
        Ok(())
    }

    /// Up to `n` bytes at `pos` (fewer at the end of the file).
    pub fn read_at(&mut self, pos: u64, n: usize) -> Result<Vec<u8>, RecordingError> {
        let n = (n as u64).min(self.len.saturating_sub(pos)) as usize;
        let mut buf = vec![0u8; n];
        self.seek(pos)?;
        self.fill(&mut buf)?;
        Ok(buf)
    }

    /// Adds bytes read at `pos` to the data-section CRC, if they are next.
    pub fn hash(&mut self, pos: u64, bytes: &[u8]) {
        if let Some(h) = &mut self.hasher
            && pos == self.hashed_to
        {
            h.update(bytes);
            self.hashed_to += bytes.len() as u64;
        }
    }

    /// The 9-byte head of the record at `pos`: opcode and body length.
    pub fn head(&mut self, pos: u64) -> Result<(u8, u64), RecordingError> {
        let available = self.len.saturating_sub(pos);
        if available < RECORD_HEAD {
            return Err(RecordingError::Truncated {
                offset: pos,
                needed: RECORD_HEAD,
                available,
            });
        }
        let mut head = [0u8; RECORD_HEAD as usize];
        self.seek(pos)?;
        self.fill(&mut head)?;
        let mut l = [0u8; 8];
        l.copy_from_slice(&head[1..9]);
        Ok((head[0], u64::from_le_bytes(l)))
    }

    /// One framed record at `pos`: opcode, body, offset of the next record.
    /// Bytes read in order are added to the data-section CRC, except a
    /// data end record's (the CRC stops before it).
    pub fn frame(&mut self, pos: u64) -> Result<(u8, Vec<u8>, u64), RecordingError> {
        let (opcode, body_len) = self.head(pos)?;
        let available = self.len.saturating_sub(pos);
        let needed = RECORD_HEAD.saturating_add(body_len);
        if needed > available {
            return Err(short_record(pos, opcode, body_len, available));
        }
        if body_len > RECORD_LIMIT {
            return Err(RecordingError::BadRecord {
                offset: pos,
                opcode,
                reason: format!(
                    "record length {body_len} exceeds the {RECORD_LIMIT} bytes this reader accepts"
                ),
            });
        }
        let mut body = vec![0u8; body_len as usize];
        self.fill(&mut body)?;
        if opcode != mcap::records::op::DATA_END {
            let mut head = [0u8; RECORD_HEAD as usize];
            head[0] = opcode;
            head[1..].copy_from_slice(&body_len.to_le_bytes());
            self.hash(pos, &head);
            self.hash(pos + RECORD_HEAD, &body);
        }
        Ok((opcode, body, pos + needed))
    }

    /// The data-section CRC, if every byte before `offset` was read in order.
    pub fn data_crc(&self, offset: u64) -> Option<u32> {
        let h = self.hasher.as_ref()?;
        (self.hashed_to == offset).then(|| h.clone().finalize())
    }

    /// The data section ended at `pos`: stop hashing.
    pub fn start_summary(&mut self, _pos: u64) {
        self.hasher = None;
    }

    /// CRC of `[start, end)`, `None` when the range is outside the file.
    pub fn crc_of(&mut self, start: u64, end: u64) -> Result<Option<u32>, RecordingError> {
        if start > end || end > self.len {
            return Ok(None);
        }
        let mut h = crc32fast::Hasher::new();
        let mut pos = start;
        let mut buf = vec![0u8; (end - start).min(1 << 20) as usize];
        self.seek(pos)?;
        while pos < end {
            let n = ((end - pos) as usize).min(buf.len());
            self.fill(&mut buf[..n])?;
            h.update(&buf[..n]);
            pos += n as u64;
        }
        Ok(Some(h.finalize()))
    }

    /// The log-time range in the header of the chunk record at `pos`, if
    /// one starts there and its times are ordered.
    pub fn chunk_log_times_at(&mut self, pos: u64) -> Option<(u64, u64)> {
        let bytes = self.read_at(pos, RECORD_HEAD as usize + 16).ok()?;
        if bytes.len() < RECORD_HEAD as usize + 16 || bytes[0] != mcap::records::op::CHUNK {
            return None;
        }
        let u = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap_or([0; 8]));
        let (start, end) = (u(9), u(17));
        (start <= end).then_some((start, end))
    }
}

fn read_error(offset: u64, source: std::io::Error) -> RecordingError {
    RecordingError::Read { offset, source }
}

/// The error for a record at `offset` whose `body_len` runs past the
/// `available` bytes: an unfinished recording's last record, or, when no
/// record this reader accepts could be that long, a length field that was
/// never written or is damaged (the count is then not worth printing).
pub fn short_record(offset: u64, opcode: u8, body_len: u64, available: u64) -> RecordingError {
    if body_len > RECORD_LIMIT {
        RecordingError::UnwrittenLength {
            offset,
            opcode,
            length: body_len,
            available,
        }
    } else {
        RecordingError::Truncated {
            offset,
            needed: RECORD_HEAD.saturating_add(body_len),
            available,
        }
    }
}
