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
                // The rejections first, then the summary.
                self.collect();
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejections_become_events_and_the_report_says_how_the_format_was_chosen() {
        let asc = "date Sam Sep 30 15:06:13.191 2017\nbase hex  timestamps absolute\n\
                   1.0 1 123 Rx d 1 01\nnot asc at all\n1.5 1 Statistic: D 0\n2.0 1 ErrorFrame\n";
        let mut src = CanLogFile::new(CanLogFormat::Asc, asc.as_bytes(), "drive.txt")
            .chosen("from the content", vec!["blf".into(), "mcap".into()]);
        let mut frames = Vec::new();
        while let NextFrame::Frame(f) = src.next_frame().unwrap() {
            frames.push(f);
        }
        assert_eq!(frames.len(), 2);
        // An ASC error frame has no SocketCAN class: "unspecified".
        assert!(frames[1].error && frames[1].id == 0 && !frames[1].extended);
        assert_eq!(frames[1].error_description(), "unspecified");
        let mut events = Vec::new();
        src.drain_events(&mut events);
        assert_eq!(events.len(), 2, "{events:?}");
        assert_eq!(events[0].kind, EventKind::ParseError);
        assert_eq!(
            events[0].message,
            "drive.txt: line 4: not an ASC line: `not asc at all`"
        );
        assert_eq!(events[1].kind, EventKind::Info);
        assert!(
            events[1].message.contains("1 asc lines"),
            "{}",
            events[1].message
        );
        let r = src.input_report().unwrap();
        assert_eq!(
            (r.format.as_str(), r.format_from.as_str()),
            ("asc", "from the content")
        );
        assert_eq!(r.tried, ["blf", "mcap"]);
        assert_eq!((r.read, r.rejected, src.bad_records()), (3, 1, 1));
        assert_eq!(r.first_rejected.unwrap().location, "line 4");
        assert_eq!(src.next_frame().unwrap(), NextFrame::End);
    }
}
