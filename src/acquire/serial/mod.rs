//! Serial-port acquisition: delimited text lines from a device (or a CSV
//! file) into timestamped sample blocks.
//!
//! `lines` is the pure decoder (bytes in, rows out), `number` its field
//! parser; `clock` estimates the
//! device-to-host clock offset; `source` is the thin edge that reads a port
//! on its own thread, reconnects after an unplug and sends blocks and events
//! through [`SourceOutput`](crate::acquire::SourceOutput). Nothing here
//! writes files or knows about sinks.

pub mod bench;
pub mod clock;
pub mod fields;
mod lemire;
pub mod lines;
pub mod number;
pub mod source;

pub use clock::ClockOffset;
pub use lines::{
    DecodeReadError, DecoderConfig, HeaderMode, LineDecoder, LineError, LineErrorKind, LineStats,
    MAX_PENDING_REJECTS, Row, RowBuffer, RowSink,
};
pub use source::{
    PortOpener, SerialError, SerialOpener, SerialStats, SourceOptions, channel_group,
    run_line_source, run_serial_source, serial_channels,
};
