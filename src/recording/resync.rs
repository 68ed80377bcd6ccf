//! Finding the way back into a damaged MCAP data section: from the end of
//! the last good record, scan forward byte by byte for the start of a
//! record that checks out, so `recover` loses the damaged chunk and not
//! everything after it. A candidate is an opcode byte followed by a length
//! that fits the file and the record kind; a chunk must then decompress,
//! match its CRC and frame into whole records (the strong check: a random
//! byte pattern does not pass it); a metadata or attachment record must
//! parse (attachments carry a CRC too) and be followed by a plausible
//! record head; a data end record must have its fixed length and be
//! followed by a plausible record head. It reads through `Input`, a window
//! at a time, so memory stays bounded.

use std::io::{Read, Seek};

use mcap::records::op;

use super::error::RecordingError;
use super::input::{Input, RECORD_LIMIT};
use super::scan::{self, RECORD_HEAD};

const WINDOW: usize = 1 << 20;
/// Bytes of a candidate's head the quick check looks at.
const PEEK: usize = RECORD_HEAD as usize;

/// An MCAP opcode of the current specification.
pub fn known_opcode(opcode: u8) -> bool {
    (op::HEADER..=op::DATA_END).contains(&opcode)
}

/// Whether a record with this opcode and body length may start here.
fn plausible(opcode: u8, body_len: u64, room: u64) -> bool {
    let fits = RECORD_HEAD.saturating_add(body_len) <= room && body_len <= RECORD_LIMIT;
    fits && match opcode {
        // start, end, size, crc, compression length, compressed size
        op::CHUNK => body_len >= 8 + 8 + 8 + 4 + 4 + 8,
        op::DATA_END => body_len == 4,
        op::METADATA => (8..=1 << 20).contains(&body_len),
        op::ATTACHMENT => body_len >= 8 + 8 + 4 + 4 + 8 + 4,
        _ => false,
    }
}

/// Whether the record head at `pos` (or the end of the file) could follow
/// a good record.
fn plausible_next<R: Read + Seek>(input: &mut Input<R>, pos: u64) -> bool {
    if pos == input.len() {
        return true;
    }
    match input.head(pos) {
        Ok((opcode, len)) => {
            known_opcode(opcode) && RECORD_HEAD.saturating_add(len) <= input.len() - pos
        }
        Err(_) => false,
    }
}

/// The full check of a candidate record at `pos`.
fn checks_out<R: Read + Seek>(input: &mut Input<R>, pos: u64) -> Result<bool, RecordingError> {
    let (opcode, body, next) = match input.frame(pos) {
        Ok(f) => f,
        Err(e) if e.is_read() => return Err(e),
        Err(_) => return Ok(false),
    };
    Ok(match opcode {
        op::CHUNK => scan::chunk_data(pos, &body)
            .and_then(|inner| scan::chunk_records(pos, &inner).map(|_| ()))
            .is_ok(),
        op::METADATA | op::ATTACHMENT | op::DATA_END => {
            scan::parse(pos, opcode, &body).is_ok() && plausible_next(input, next)
        }
        _ => false,
    })
}

/// The offset of the first record at or after `from` (other than the one
/// at `failed_at`, known bad) that checks out; `None` if there is none.
pub fn next_good<R: Read + Seek>(
    input: &mut Input<R>,
    from: u64,
    failed_at: u64,
) -> Result<Option<u64>, RecordingError> {
    let mut start = from;
    while start < input.len() {
        // Overlap windows by a head, so no candidate straddles two.
        let window = input.read_at(start, WINDOW + PEEK)?;
        let scan_to = window.len().min(WINDOW);
        for i in 0..scan_to {
            let opcode = window[i];
            if !matches!(
                opcode,
                op::CHUNK | op::DATA_END | op::METADATA | op::ATTACHMENT
            ) {
                continue;
            }
            let pos = start + i as u64;
            let Some(len) = window.get(i + 1..i + PEEK) else {
                continue;
            };
            let body_len = u64::from_le_bytes(len.try_into().unwrap_or([0xff; 8]));
            if pos == failed_at || !plausible(opcode, body_len, input.len() - pos) {
                continue;
            }
            if checks_out(input, pos)? {
                return Ok(Some(pos));
            }
        }
        if window.len() <= WINDOW {
            break;
        }
        start += WINDOW as u64;
    }
    Ok(None)
}
