//! CAN acquisition: candump logs and SocketCAN interfaces in, sample rows
//! of the rig's CAN channels out.
//!
//! This module owns the CAN side of the source boundary: the frame value
//! ([`frame`]), the candump line grammar ([`candump`]), signal bit fields
//! ([`bits`]), the DBC- or rig-driven decoder ([`decode`]), the
//! [`FrameSource`] trait with its file and socket adapters and the loop that
//! batches rows into blocks ([`source`]), and a decode benchmark
//! ([`bench`]). Parsing and decoding are pure; only `source` touches files,
//! sockets and clocks. It must not write recordings or know about sinks.

pub mod bench;
pub mod bench_logs;
pub mod bits;
pub mod candump;
pub mod dbc;
pub mod decode;
pub mod frame;
pub mod logs;
pub(crate) mod plan;
pub mod source;

pub use bench::{DecodeBench, bench_decode};
pub use candump::{CandumpError, CandumpReader};
pub use decode::{CanDecoder, DecodeStats, DecoderError, FrameOutcome};
pub use frame::CanFrame;
pub use logs::{CanLogFormat, CanLogReader, LogFrame};
pub use source::logfile::CanLogFile;
#[cfg(feature = "socketcan")]
pub use source::socket::SocketCanSource;
pub use source::{
    CanRunConfig, CanRunStats, CandumpFile, FrameSource, MemoryFrames, NextFrame, SourceError,
    run_can_source,
};
