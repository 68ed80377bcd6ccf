//! CAN log files of other tools, read into [`CanFrame`]s: Vector ASC
//! ([`asc`]) and BLF ([`blf`]), PCAN-View TRC ([`trc`]) and python-can's
//! CSV log ([`pycsv`]), next to candump's own ([`super::candump`], which
//! also reads candump's console output).
//!
//! Owns what the readers share: the frame as a log stores it
//! ([`LogFrame`]: the frame plus its channel and DLC), a bounded line
//! reader, the rejection bookkeeping that fills an [`InputReport`] and
//! keeps the first rejections as event messages, and [`CanLogReader`], one
//! reader over every format. Each reader is pure: bytes in through a
//! generic `BufRead`, frames out; no files, clocks or threads. A line or
//! object that cannot be read is counted and kept for an event, never
//! fatal and never a panic; loops over lengths read from a file are
//! bounded. It must not decode signals.

pub mod asc;
pub mod blf;
pub mod console;
pub mod pycsv;
pub mod trc;

#[cfg(test)]
mod fuzz_tests;

use std::io::{self, BufRead};

use super::candump::CandumpReader;
use super::frame::CanFrame;
use crate::acquire::report::{InputReport, excerpt};

/// Rejections kept as event messages; the rest are only counted.
pub const MAX_KEPT_REJECTIONS: usize = 100;

/// A frame as a log file stores it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LogFrame {
    pub frame: CanFrame,
    /// The log's channel, 0-based as python-can numbers it (ASC and BLF
    /// store 1-based channels); `None` where the format has none.
    pub channel: Option<i32>,
    /// The DLC as python-can reports it: the data length for most frames,
    /// the requested length for remote frames, and for a classic ASC
    /// frame with a DLC above 8 the length that DLC stands for.
    pub dlc: u8,
}

impl LogFrame {
    fn new(frame: CanFrame, channel: Option<i32>) -> Self {
        LogFrame {
            dlc: frame.len,
            frame,
            channel,
        }
    }
}

/// The CAN log formats of this module (candump included).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CanLogFormat {
    Candump,
    Asc,
    Blf,
    Trc,
    PythonCanCsv,
}

impl CanLogFormat {
    /// The rig file's `format` value.
    pub fn name(self) -> &'static str {
        match self {
            CanLogFormat::Candump => "candump",
            CanLogFormat::Asc => "asc",
            CanLogFormat::Blf => "blf",
            CanLogFormat::Trc => "trc",
            CanLogFormat::PythonCanCsv => "python-can-csv",
        }
    }
}

/// Bytes of a CAN FD DLC (ISO 11898-1).
pub fn dlc_to_len(dlc: u8) -> u8 {
    const LEN: [u8; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];
    LEN[usize::from(dlc & 0x0F)]
}

/// The DLC of a CAN FD data length (the next one that fits).
pub fn len_to_dlc(len: u8) -> u8 {
    (0u8..16).find(|&d| dlc_to_len(d) >= len).unwrap_or(15)
}

/// Counts rejected lines or objects into an [`InputReport`] and keeps the
/// first [`MAX_KEPT_REJECTIONS`] as messages for events.
#[derive(Clone, Debug, Default)]
pub(crate) struct Rejections {
    pub report: InputReport,
    pending: Vec<String>,
    kept: usize,
    /// Lines or objects that are not frames but not errors either
    /// (statistics, status, other object types), skipped and counted.
    pub skipped: u64,
}

impl Rejections {
    pub fn new(format: CanLogFormat) -> Self {
        Rejections {
            report: InputReport {
                format: format.name().to_string(),
                ..Default::default()
            },
            ..Default::default()
        }
    }

    pub fn reject(&mut self, location: String, text: &[u8], reason: &str) {
        if self.kept < MAX_KEPT_REJECTIONS {
            self.kept += 1;
            self.pending
                .push(format!("{location}: {reason}: `{}`", excerpt(text)));
        }
        self.report.reject(location, text, reason);
    }

    /// One more frame read.
    pub fn frame_read(&mut self) {
        self.report.read += 1;
    }

    /// The current line of `lines` was read and could not be a frame.
    pub fn reject_line<R>(&mut self, lines: &Lines<R>, reason: &str) {
        self.report.read += 1;
        self.reject(format!("line {}", lines.number), &lines.line, reason);
    }

    pub fn take(&mut self) -> Vec<String> {
        std::mem::take(&mut self.pending)
    }
}

/// Reads lines (without the newline and a trailing `\r`) of at most `max`
/// bytes; longer lines are cut and flagged, so a binary file fed by
/// mistake cannot grow the buffer without bound.
#[derive(Debug)]
pub(crate) struct Lines<R> {
    input: R,
    pub line: Vec<u8>,
    /// 1-based number of the line in `line`.
    pub number: u64,
    max: usize,
}

impl<R: BufRead> Lines<R> {
    pub fn new(input: R, max: usize) -> Self {
        Lines {
            input,
            line: Vec::with_capacity(max.min(4096)),
            number: 0,
            max,
        }
    }

    /// The next line: `None` at the end, `Some(true)` when it was cut.
    pub fn next_line(&mut self) -> io::Result<Option<bool>> {
        self.line.clear();
        let mut too_long = false;
        let mut any = false;
        loop {
            let buf = match self.input.fill_buf() {
                Ok(buf) => buf,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            };
            if buf.is_empty() {
                break;
            }
            any = true;
            let (chunk, used, done) = match buf.iter().position(|&b| b == b'\n') {
                Some(nl) => (&buf[..nl], nl + 1, true),
                None => (buf, buf.len(), false),
            };
            let room = self.max - self.line.len();
            if chunk.len() > room {
                too_long = true;
            }
            self.line.extend_from_slice(&chunk[..chunk.len().min(room)]);
            self.input.consume(used);
            if done {
                break;
            }
        }
        if !any {
            return Ok(None);
        }
        if self.line.last() == Some(&b'\r') {
            self.line.pop();
        }
        self.number += 1;
        Ok(Some(too_long))
    }
}

/// Whitespace-separated fields of a line.
pub(crate) fn fields(line: &[u8]) -> impl Iterator<Item = &[u8]> {
    line.split(|b| b.is_ascii_whitespace())
        .filter(|f| !f.is_empty())
}

/// The line without leading and trailing whitespace.
pub(crate) fn trim(line: &[u8]) -> &[u8] {
    line.trim_ascii()
}

pub(crate) fn hex_nibble(b: u8) -> Option<u8> {
    match b {
        b'0'..=b'9' => Some(b - b'0'),
        b'a'..=b'f' => Some(b - b'a' + 10),
        b'A'..=b'F' => Some(b - b'A' + 10),
        _ => None,
    }
}

/// An unsigned number in base 16 or 10, at most `u32`.
pub(crate) fn parse_u32(text: &[u8], base: u32) -> Option<u32> {
    if text.is_empty() || text.len() > 10 {
        return None;
    }
    let mut v: u64 = 0;
    for &b in text {
        let d = if base == 16 {
            hex_nibble(b)?
        } else if b.is_ascii_digit() {
            b - b'0'
        } else {
            return None;
        };
        v = v * u64::from(base) + u64::from(d);
    }
    u32::try_from(v).ok()
}

/// A decimal number `[-]digits[.digits]` scaled by `10^scale` to an
/// integer, exactly (no float rounding): `("1.5", 9)` is 1_500_000_000.
/// Extra fraction digits beyond `scale` are truncated.
pub(crate) fn parse_fixed(text: &[u8], scale: u32) -> Option<i64> {
    let (neg, text) = match text.split_first() {
        Some((b'-', rest)) => (true, rest),
        Some((b'+', rest)) => (false, rest),
        _ => (false, text),
    };
    let (int, frac) = match text.iter().position(|&b| b == b'.') {
        Some(dot) => (&text[..dot], &text[dot + 1..]),
        None => (text, &b""[..]),
    };
    if (int.is_empty() && frac.is_empty()) || int.len() > 15 {
        return None;
    }
    let mut v: i64 = 0;
    for &d in int {
        if !d.is_ascii_digit() {
            return None;
        }
        v = v * 10 + i64::from(d - b'0');
    }
    let mut f: i64 = 0;
    for (k, &d) in frac.iter().enumerate() {
        if !d.is_ascii_digit() {
            return None;
        }
        if (k as u32) < scale {
            f = f * 10 + i64::from(d - b'0');
        }
    }
    let used = (frac.len() as u32).min(scale);
    f *= 10i64.pow(scale - used);
    let v = v.checked_mul(10i64.pow(scale))?.checked_add(f)?;
    Some(if neg { -v } else { v })
}

/// One reader over every CAN log format.
pub struct CanLogReader<R> {
    inner: Inner<R>,
}

enum Inner<R> {
    Candump(Box<CandumpReader<R>>),
    Asc(Box<asc::AscReader<R>>),
    Blf(Box<blf::BlfReader<R>>),
    Trc(Box<trc::TrcReader<R>>),
    PythonCanCsv(Box<pycsv::PyCsvReader<R>>),
}

impl<R: BufRead> CanLogReader<R> {
    pub fn new(format: CanLogFormat, input: R) -> Self {
        let inner = match format {
            CanLogFormat::Candump => Inner::Candump(Box::new(CandumpReader::new(input))),
            CanLogFormat::Asc => Inner::Asc(Box::new(asc::AscReader::new(input))),
            CanLogFormat::Blf => Inner::Blf(Box::new(blf::BlfReader::new(input))),
            CanLogFormat::Trc => Inner::Trc(Box::new(trc::TrcReader::new(input))),
            CanLogFormat::PythonCanCsv => {
                Inner::PythonCanCsv(Box::new(pycsv::PyCsvReader::new(input)))
            }
        };
        CanLogReader { inner }
    }

    /// The next frame, skipping (and counting) what is not one; `Ok(None)`
    /// at the end. Only I/O errors are returned.
    pub fn next_frame(&mut self) -> io::Result<Option<LogFrame>> {
        let mut next = self.next_raw()?;
        if let Some(f) = &mut next {
            // A remote frame's length is its DLC, which a file may give as
            // anything up to 255: never more than a frame holds.
            f.frame.len = f.frame.len.min(64);
        }
        Ok(next)
    }

    fn next_raw(&mut self) -> io::Result<Option<LogFrame>> {
        match &mut self.inner {
            Inner::Candump(r) => Ok(r.next_frame()?.map(|f| LogFrame::new(f, None))),
            Inner::Asc(r) => r.next_frame(),
            Inner::Blf(r) => r.next_frame(),
            Inner::Trc(r) => r.next_frame(),
            Inner::PythonCanCsv(r) => r.next_frame(),
        }
    }

    /// What was read and rejected so far.
    pub fn report(&self) -> InputReport {
        match &self.inner {
            Inner::Candump(r) => r.report().clone(),
            Inner::Asc(r) => r.rejections().report.clone(),
            Inner::Blf(r) => r.rejections().report.clone(),
            Inner::Trc(r) => r.rejections().report.clone(),
            Inner::PythonCanCsv(r) => r.rejections().report.clone(),
        }
    }

    /// Rejected lines or objects, counted in [`Self::report`].
    pub fn rejected(&self) -> u64 {
        match &self.inner {
            Inner::Candump(r) => r.bad_lines(),
            Inner::Asc(r) => r.rejections().report.rejected,
            Inner::Blf(r) => r.rejections().report.rejected,
            Inner::Trc(r) => r.rejections().report.rejected,
            Inner::PythonCanCsv(r) => r.rejections().report.rejected,
        }
    }

    /// Lines or objects skipped as not frames (status, statistics, other
    /// object types): not errors, but counted.
    pub fn skipped(&self) -> u64 {
        match &self.inner {
            Inner::Candump(_) => 0,
            Inner::Asc(r) => r.rejections().skipped,
            Inner::Blf(r) => r.rejections().skipped,
            Inner::Trc(r) => r.rejections().skipped,
            Inner::PythonCanCsv(r) => r.rejections().skipped,
        }
    }

    /// Messages of the rejections since the last call ("line 12: reason:
    /// `excerpt`"), oldest first; at most [`MAX_KEPT_REJECTIONS`] in all.
    pub fn take_messages(&mut self) -> Vec<String> {
        match &mut self.inner {
            Inner::Candump(r) => r.take_errors().into_iter().map(|e| e.to_string()).collect(),
            Inner::Asc(r) => r.rejections_mut().take(),
            Inner::Blf(r) => r.rejections_mut().take(),
            Inner::Trc(r) => r.rejections_mut().take(),
            Inner::PythonCanCsv(r) => r.rejections_mut().take(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_point_numbers_are_exact() {
        assert_eq!(parse_fixed(b"1.5", 9), Some(1_500_000_000));
        assert_eq!(
            parse_fixed(b"1436509052.249713", 9),
            Some(1_436_509_052_249_713_000)
        );
        assert_eq!(parse_fixed(b"-0.001", 6), Some(-1000));
        assert_eq!(parse_fixed(b"17535.400", 6), Some(17_535_400_000));
        assert_eq!(parse_fixed(b"2", 3), Some(2000));
        assert_eq!(parse_fixed(b"1.23456789012", 9), Some(1_234_567_890));
        for bad in [&b""[..], b".", b"1.x", b"a", b"1e5", b"9999999999999999"] {
            assert_eq!(parse_fixed(bad, 9), None, "{bad:?}");
        }
    }

    #[test]
    fn dlc_lengths() {
        assert_eq!(dlc_to_len(13), 32);
        assert_eq!(dlc_to_len(8), 8);
        assert_eq!(len_to_dlc(12), 9);
        assert_eq!(len_to_dlc(13), 10);
        assert_eq!(len_to_dlc(64), 15);
        assert_eq!(len_to_dlc(3), 3);
    }

    #[test]
    fn lines_are_bounded_and_numbered() {
        let text = format!("a\r\n{}\nb", "x".repeat(100));
        let mut l = Lines::new(std::io::BufReader::with_capacity(8, text.as_bytes()), 16);
        assert_eq!(l.next_line().unwrap(), Some(false));
        assert_eq!(l.line, b"a");
        assert_eq!(l.next_line().unwrap(), Some(true));
        assert_eq!(l.line.len(), 16);
        assert_eq!(l.next_line().unwrap(), Some(false));
        assert_eq!((l.line.as_slice(), l.number), (&b"b"[..], 3));
        assert_eq!(l.next_line().unwrap(), None);
    }
}
