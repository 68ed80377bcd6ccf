//! The one error type of the `recording` module. Variants carry the facts a
//! person needs to act: the byte offset of a damaged record, the saved and
//! calculated CRC, the path and how much was written before a disk filled.

use std::path::PathBuf;

use thiserror::Error;

#[derive(Debug, Error)]
pub enum RecordingError {
    #[error("not an MCAP file: bad magic at byte offset {offset}")]
    BadMagic { offset: u64 },

    // No advice on what to run: `recover` shows this too, and the command
    // that reads the file adds its own hint.
    #[error(
        "file is truncated at byte offset {offset}: the record there needs {needed} bytes, \
         {available} are left (an unfinished recording)"
    )]
    Truncated {
        offset: u64,
        needed: u64,
        available: u64,
    },

    /// A record length no file could hold: the writer had not filled it in
    /// yet (it writes a placeholder and fills it in when the chunk closes),
    /// or the bytes are damaged. Not a byte count to show as one.
    #[error(
        "the record at byte offset {offset} (opcode {opcode:#04x}) has an impossible length \
         field ({length:#x}; {available} bytes are left in the file): the length was never \
         written (a recording still being written, or one stopped mid-chunk) or is damaged"
    )]
    UnwrittenLength {
        offset: u64,
        opcode: u8,
        length: u64,
        available: u64,
    },

    #[error(
        "bad chunk CRC in the chunk at byte offset {offset}: saved {saved:08x}, calculated {calculated:08x}"
    )]
    BadChunkCrc {
        offset: u64,
        saved: u32,
        calculated: u32,
    },

    #[error(
        "bad data section CRC (data end record at byte offset {offset}): saved {saved:08x}, calculated {calculated:08x}"
    )]
    BadDataCrc {
        offset: u64,
        saved: u32,
        calculated: u32,
    },

    #[error("bad record (opcode {opcode:#04x}) at byte offset {offset}: {reason}")]
    BadRecord {
        offset: u64,
        opcode: u8,
        reason: String,
    },

    #[error(
        "chunk at byte offset {offset} claims {uncompressed_size} uncompressed bytes, more than the {limit} this reader accepts"
    )]
    ChunkTooLarge {
        offset: u64,
        uncompressed_size: u64,
        limit: u64,
    },

    #[error("bytes after the end magic at byte offset {offset}")]
    TrailingBytes { offset: u64 },

    #[error("not a rigscope recording: {reason}")]
    NotRigscope { reason: String },

    #[error("bad message on topic {topic} (sequence {sequence}): {reason}")]
    BadMessage {
        topic: String,
        sequence: u32,
        reason: String,
    },

    #[error("bad metadata record {name:?}, key {key:?}: {reason}")]
    BadMetadata {
        name: String,
        key: String,
        reason: String,
    },

    #[error("sample block for group {group}, but the recording has {groups} group(s)")]
    UnknownGroup { group: u16, groups: usize },

    #[error(
        "sample block for group {group} has {rows} rows and {values} values, not a multiple of its {channels} channel(s)"
    )]
    BlockShape {
        group: u16,
        rows: usize,
        channels: usize,
        values: usize,
    },

    #[error("channel group {group:?}, channel {channel:?}: {reason}")]
    InvalidChannel {
        group: String,
        channel: String,
        reason: String,
    },

    #[error("memory sink is full: it holds at most {limit_rows} sample rows")]
    SinkFull { limit_rows: u64 },

    #[error("MCAP: {0}")]
    Mcap(#[source] mcap::McapError),

    /// Writing failed (e.g. `ENOSPC`: no space left on device).
    #[error("write failed: {0}")]
    Write(#[source] std::io::Error),

    #[error("{path} already exists; pass --force to overwrite it")]
    Exists { path: PathBuf },

    #[error("{path} is a directory: --out takes a file name, e.g. {path}/run.mcap")]
    IsDirectory { path: PathBuf },

    #[error(
        "cannot rename {partial} to {path}: {source}; the finished recording is kept in \
         {partial} (it is complete: rename it yourself)"
    )]
    Rename {
        partial: PathBuf,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    #[error(
        "{path}: {source} ({bytes_written} bytes and {samples_written} samples written; \
         the partial file is kept, `rigscope recover` can rebuild it)"
    )]
    File {
        path: PathBuf,
        bytes_written: u64,
        samples_written: u64,
        #[source]
        source: Box<RecordingError>,
    },

    /// Reading the recording failed (not damage in it: the I/O itself).
    #[error("read failed at byte offset {offset}: {source}")]
    Read {
        offset: u64,
        #[source]
        source: std::io::Error,
    },

    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl RecordingError {
    /// A failing read of the input, as opposed to damage found in it.
    pub fn is_read(&self) -> bool {
        matches!(self, RecordingError::Read { .. })
    }
}

impl From<mcap::McapError> for RecordingError {
    /// I/O errors keep their OS message (the `mcap` crate's own text for
    /// them does not include it).
    fn from(e: mcap::McapError) -> Self {
        match e {
            mcap::McapError::Io(io) => RecordingError::Write(io),
            e => RecordingError::Mcap(e),
        }
    }
}
