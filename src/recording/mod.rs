//! Recordings: the sample model and the MCAP files rigscope writes and reads.
//!
//! This module owns the in-memory shape of logged data ([`SampleBlock`],
//! [`Event`], [`ChannelGroup`]), the sink boundary that blocks leave through
//! ([`Sink`], with [`MemorySink`] for tests), the MCAP encoding of a
//! recording (writer; the streaming [`RecordingReader`], which reads a chunk
//! at a time and seeks by the summary's chunk index; the whole-file
//! [`read_recording`]; the summary for `rigscope info`, from the summary
//! section alone on a complete file; and `recover` for cut or damaged
//! files) and the one path-level helper that creates a file safely.
//! Everything except `file` works on `Read + Seek` / `Write + Seek` values
//! and byte slices; only `file` touches paths. It must not talk to devices, own a
//! clock or know about rig physics: sources hand it timestamps and values.

mod bench;
mod error;
mod file;
mod index;
mod info;
mod input;
mod mcap_read;
mod mcap_write;
mod proto;
mod recover;
mod resync;
mod sample;
mod scan;
mod sink;
mod slice;
mod stats;
mod stream;
#[cfg(test)]
pub(crate) mod testutil;

pub use bench::{BenchFigures, bench_write, bench_write_with};
pub use error::RecordingError;
pub use file::{FinishedFile, RecordingFile, create_recording, partial_path};
pub use info::{
    ChannelSummary, GroupSummary, RecordingInfo, recording_info, recording_info_from, utc,
};
pub use mcap_read::{Recording, read_recording};
pub use mcap_write::{
    Compression, EVENTS_TOPIC, META_IDENTIFICATION, RecordingMeta, RecordingOptions,
    RecordingWriter, WriteStats, group_topic,
};
pub use recover::{LostRange, RecoverReport, recover, recover_from};
pub use sample::{ChannelGroup, ChannelInfo, Event, EventKind, SampleBlock};
pub use sink::{AnySink, Held, MemorySink, MemoryStorage, Sink, SinkError};
pub use slice::{GroupSlice, Slice};
pub use stats::{GroupTotals, META_STATS, Totals};
pub use stream::{Item, Items, RecordingReader, Window};
