//! Where things are in an MCAP file, without reading its data: the summary
//! section (found from the footer at the end of the file: chunk indexes,
//! statistics, schemas, channels, metadata and attachment indexes), or, for
//! a file with a footer but no summary, a framing-only pass over the data
//! section that reads each record's 9-byte head and each chunk header's
//! time range and seeks past the bodies. Reading a metadata record or an
//! attachment by its offset lives here too. Nothing here decompresses a
//! chunk or decodes a message.

use std::collections::{BTreeMap, HashMap};
use std::io::{Read, Seek};

use mcap::records::{Channel, Record, op};

use super::error::RecordingError;
use super::input::Input;
use super::scan::{self, RECORD_HEAD};

/// One chunk: where it is and what it holds. Kept small (32 bytes): an
/// 8-hour file at 100 ms chunks has 288,000 of them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChunkRef {
    pub offset: u64,
    /// Log times of its earliest and latest message.
    pub start: u64,
    pub end: u64,
    /// Bit `i` set: channel id `i` has messages in it. All bits set when
    /// not known, or when it holds a channel id of 64 or more.
    pub channels: u64,
}

impl ChunkRef {
    pub fn may_hold(&self, channel: u16) -> bool {
        channel >= 64 || self.channels & (1 << channel) != 0
    }
}

/// The channel mask of a chunk index's channel ids.
fn mask(ids: impl Iterator<Item = u16>) -> u64 {
    ids.fold(0, |m, id| if id < 64 { m | 1 << id } else { u64::MAX })
}

/// What the summary (or the framing pass) says about a file.
#[derive(Debug, Default)]
pub struct Index {
    /// In file order.
    pub chunks: Vec<ChunkRef>,
    /// From the summary's statistics record.
    pub stats: Option<mcap::records::Statistics>,
    /// Metadata record name and offset, in file order.
    pub metadata: Vec<(String, u64)>,
    /// Attachment name and offset, in file order.
    pub attachments: Vec<(String, u64)>,
    /// Schema id to (name, encoding), from the summary.
    pub schemas: HashMap<u16, (String, String)>,
    pub channels: Vec<Channel>,
    /// The index came from a summary section (not a framing pass).
    pub from_summary: bool,
    /// A data end record sits right before the summary.
    pub data_end: bool,
}

/// Footer record (opcode, length, 20-byte body) and end magic.
const FOOTER_AND_MAGIC: u64 = RECORD_HEAD + 20 + 8;

/// The footer's summary start and summary CRC, if the file ends in a
/// footer and the end magic.
pub fn footer<R: Read + Seek>(
    input: &mut Input<R>,
) -> Result<Option<(u64, u64, u32)>, RecordingError> {
    let Some(at) = input.len().checked_sub(FOOTER_AND_MAGIC) else {
        return Ok(None);
    };
    if at < mcap::MAGIC.len() as u64 {
        return Ok(None);
    }
    let b = input.read_at(at, FOOTER_AND_MAGIC as usize)?;
    let len = u64::from_le_bytes(b[1..9].try_into().unwrap_or([0; 8]));
    if b[0] != op::FOOTER || len != 20 || b[29..] != mcap::MAGIC[..] {
        return Ok(None);
    }
    let u = |i: usize| u64::from_le_bytes(b[i..i + 8].try_into().unwrap_or([0; 8]));
    let crc = u32::from_le_bytes(b[25..29].try_into().unwrap_or([0; 4]));
    Ok(Some((at, u(9), crc)))
}

/// The summary section's index; `None` without a footer or summary, or
/// when the summary does not check out (its CRC, a record that does not
/// parse): the caller then falls back to reading the data section.
pub fn from_summary<R: Read + Seek>(input: &mut Input<R>) -> Result<Option<Index>, RecordingError> {
    let Some((footer_at, summary_start, crc)) = footer(input)? else {
        return Ok(None);
    };
    if summary_start == 0 || summary_start >= footer_at || summary_start < 8 {
        return Ok(None);
    }
    if crc != 0 && input.crc_of(summary_start, footer_at + RECORD_HEAD + 16)? != Some(crc) {
        return Ok(None);
    }
    let mut index = Index {
        from_summary: true,
        ..Index::default()
    };
    let mut pos = summary_start;
    while pos < footer_at {
        let (opcode, body, next) = match input.frame(pos) {
            Ok(f) => f,
            Err(e) if e.is_read() => return Err(e),
            Err(_) => return Ok(None),
        };
        let Ok(record) = scan::parse(pos, opcode, &body) else {
            return Ok(None);
        };
        index.add(record);
        pos = next;
    }
    index.chunks.sort_by_key(|c| c.offset);
    index.chunks.shrink_to_fit();
    index.data_end = summary_start >= RECORD_HEAD + 4 + 8
        && input.head(summary_start - RECORD_HEAD - 4).ok() == Some((op::DATA_END, 4));
    Ok(Some(index))
}

impl Index {
    fn add(&mut self, record: Record<'_>) {
        match record {
            Record::ChunkIndex(c) => self.chunks.push(ChunkRef {
                offset: c.chunk_start_offset,
                start: c.message_start_time,
                end: c.message_end_time,
                channels: mask(c.message_index_offsets.keys().copied()),
            }),
            Record::Statistics(s) => self.stats = Some(s),
            Record::MetadataIndex(m) => self.metadata.push((m.name, m.offset)),
            Record::AttachmentIndex(a) => self.attachments.push((a.name, a.offset)),
            Record::Schema { header, .. } => {
                self.schemas
                    .insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(c) => self.channels.push(c),
            _ => {}
        }
    }
}

/// A framing-only pass over a complete file's data section: chunk
/// positions and time ranges, metadata and attachment offsets. Errors
/// name the first record that does not frame.
pub fn by_framing<R: Read + Seek>(input: &mut Input<R>) -> Result<Index, RecordingError> {
    let mut index = Index::default();
    let mut pos = mcap::MAGIC.len() as u64;
    loop {
        let (opcode, len) = input.head(pos)?;
        let next = pos
            .checked_add(RECORD_HEAD)
            .and_then(|p| p.checked_add(len))
            .filter(|&n| n <= input.len())
            .ok_or_else(|| super::input::short_record(pos, opcode, len, input.len() - pos))?;
        match opcode {
            op::CHUNK => {
                let (start, end) = input.chunk_log_times_at(pos).unwrap_or((0, u64::MAX));
                index.chunks.push(ChunkRef {
                    offset: pos,
                    start,
                    end,
                    channels: u64::MAX,
                });
            }
            op::METADATA | op::ATTACHMENT => {
                let (_, body, _) = input.frame(pos)?;
                match scan::parse(pos, opcode, &body)? {
                    Record::Metadata(m) => index.metadata.push((m.name, pos)),
                    Record::Attachment { header, .. } => {
                        index.attachments.push((header.name, pos));
                    }
                    _ => {}
                }
            }
            op::DATA_END => {
                index.data_end = true;
                return Ok(index);
            }
            _ => {}
        }
        pos = next;
    }
}

/// The metadata record at `offset`.
pub fn metadata_at<R: Read + Seek>(
    input: &mut Input<R>,
    offset: u64,
) -> Result<(String, BTreeMap<String, String>), RecordingError> {
    let (opcode, body, _) = input.frame(offset)?;
    match scan::parse(offset, opcode, &body)? {
        Record::Metadata(m) => Ok((m.name, m.metadata)),
        _ => Err(RecordingError::BadRecord {
            offset,
            opcode,
            reason: "the index points at a record that is not metadata".into(),
        }),
    }
}

/// The data of the attachment at `offset`.
pub fn attachment_at<R: Read + Seek>(
    input: &mut Input<R>,
    offset: u64,
) -> Result<Vec<u8>, RecordingError> {
    let (opcode, body, _) = input.frame(offset)?;
    match scan::parse(offset, opcode, &body)? {
        Record::Attachment { data, .. } => Ok(data.into_owned()),
        _ => Err(RecordingError::BadRecord {
            offset,
            opcode,
            reason: "the index points at a record that is not an attachment".into(),
        }),
    }
}
