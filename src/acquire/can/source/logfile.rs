//! Any CAN log file ([`CanLogReader`]: candump, ASC, BLF, TRC,
//! python-can CSV) as a [`FrameSource`].
//!
//! Owns the adapter: rejected lines or objects become `ParseError` events
//! (the first 100, naming the file and the line or byte offset), skipped
//! ones one `Info` event at the end, and the reader's [`InputReport`]
//! gains how its format was chosen. Error frames of formats other than
//! candump carry no SocketCAN error class, so their id is cleared (an
//! "unspecified" error, never a false bus-off). It must not decode.

use std::io::BufRead;

use super::{FrameSource, NextFrame, SourceError};
use crate::acquire::can::logs::{CanLogFormat, CanLogReader};
use crate::acquire::report::InputReport;
use crate::recording::{Event, EventKind};

pub struct CanLogFile<R> {
    reader: CanLogReader<R>,
    format: CanLogFormat,
    what: String,
    format_from: String,
    tried: Vec<String>,
    last_t_ns: i64,
    ended: bool,
    pending: Vec<Event>,
}

impl<R: BufRead> CanLogFile<R> {
    /// `what` names the input in events and errors (usually its path).
    pub fn new(format: CanLogFormat, input: R, what: &str) -> Self {
        CanLogFile {
            reader: CanLogReader::new(format, input),
            format,
            what: what.to_string(),
            format_from: String::new(),
            tried: Vec::new(),
            last_t_ns: 0,
            ended: false,
            pending: Vec::new(),
        }
    }

    /// How the format was chosen, for the report ("from the content", ...)
    /// and the formats tried before it.
    pub fn chosen(mut self, format_from: &str, tried: Vec<String>) -> Self {
        self.format_from = format_from.to_string();
        self.tried = tried;
        self
    }

    fn collect(&mut self) {
        for m in self.reader.take_messages() {
            self.pending.push(Event {
                t_ns: self.last_t_ns,
                kind: EventKind::ParseError,
                group: None,
                count: 1,
                message: format!("{}: {m}", self.what),
            });
        }
    }
}

impl<R: BufRead> FrameSource for CanLogFile<R> {
    fn next_frame(&mut self) -> Result<NextFrame, SourceError> {
        if self.ended {
            return Ok(NextFrame::End);
        }
        match self.reader.next_frame() {
            Ok(Some(f)) => {
                let mut frame = f.frame;
                if frame.error && self.format != CanLogFormat::Candump {
                    frame.id = 0;
                    frame.extended = false;
                }
                self.last_t_ns = frame.t_ns;
                Ok(NextFrame::Frame(frame))
            }
            Ok(None) => {
                self.ended = true;
                let skipped = self.reader.skipped();
                if skipped > 0 {
                    self.pending.push(Event {
                        t_ns: self.last_t_ns,
                        kind: EventKind::Info,
                        group: None,
                        count: skipped,
                        message: format!(
                            "{}: {skipped} {} lines or objects that are not CAN frames skipped",
                            self.what,
                            self.format.name()
                        ),
                    });
                }
                Ok(NextFrame::End)
            }
            Err(source) => Err(SourceError::Io {
                what: self.what.clone(),
                source,
            }),
        }
    }

    fn drain_events(&mut self, out: &mut Vec<Event>) {
        self.collect();
        out.append(&mut self.pending);
    }

    fn bad_records(&self) -> u64 {
        self.reader.rejected()
    }

    fn input_report(&self) -> Option<InputReport> {
        let mut r = self.reader.report();
        r.format_from = self.format_from.clone();
        r.tried = self.tried.clone();
        Some(r)
    }
}
