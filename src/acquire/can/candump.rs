//! candump log files (`candump -l`, python-can's `CanutilsLogWriter`):
//! one frame a line, `(1436509052.249713) vcan0 123#DEADBEEF`.
//!
//! Owns the line grammar of can-utils' `lib.c` (`parse_canframe`): 3 hex
//! digits for a standard id, 8 for an extended one (or an error frame, whose
//! id carries `CAN_ERR_FLAG`), `#R` for remote frames, `##<flags>` for CAN
//! FD, optional `.` between data bytes, and a trailing direction token
//! (`R`/`T`) or anything else after the frame, which is ignored as
//! canplayer ignores it. The reader also takes candump's console output
//! (`candump can0`, [`super::logs::console`]), line by line: a line whose
//! third field holds a `#` is a log line, any other a console line. Bad
//! lines are counted with their line numbers (and kept in an
//! [`InputReport`] with a short excerpt) and skipped, never fatal and never
//! a panic. It must not decode signals.

use super::logs::Lines;
use std::io::{self, BufRead};

use super::frame::{CAN_ERR_FLAG, CanFrame};
use crate::acquire::report::{InputReport, RejectedItem};

/// Longest line kept; longer ones are skipped as bad (a binary file fed
/// by mistake must not grow the line buffer without bound).
const MAX_LINE_BYTES: usize = 512;
/// Bad lines whose details are kept; the rest are only counted.
pub const MAX_KEPT_ERRORS: usize = 100;

/// A line that is not a frame.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("line {line}: {reason}")]
pub struct CandumpError {
    /// 1-based line number.
    pub line: u64,
    pub reason: String,
}

/// Parses one line of a `candump -l` log or of candump's console output.
pub fn parse_any_line(line: &[u8]) -> Result<Option<CanFrame>, &'static str> {
    let mut f = line
        .split(|b| b.is_ascii_whitespace())
        .filter(|f| !f.is_empty());
    let log = f.next().is_some_and(|t| t.starts_with(b"("))
        && f.next().is_some()
        && f.next().is_some_and(|t| t.contains(&b'#'));
    if log {
        parse_line(line)
    } else {
        super::logs::console::parse_line(line)
    }
}

/// Parses one log line. `Ok(None)` for a blank line; the error is the
/// reason the line is not a frame.
pub fn parse_line(line: &[u8]) -> Result<Option<CanFrame>, &'static str> {
    let line = trim(line);
    if line.is_empty() {
        return Ok(None);
    }
    let mut fields = line
        .split(|b| b.is_ascii_whitespace())
        .filter(|f| !f.is_empty());
    let time = fields.next().ok_or("empty line")?;
    let t_ns = parse_timestamp(time)?;
    let _interface = fields.next().ok_or("no interface name")?;
    let frame = fields.next().ok_or("no frame after the interface name")?;
    parse_frame(t_ns, frame).map(Some)
}

/// `(seconds.fraction)` to integer nanoseconds, digit by digit (an f64
/// would lose the microseconds of a 2015 epoch time).
pub fn parse_timestamp(field: &[u8]) -> Result<i64, &'static str> {
    let inner = field
        .strip_prefix(b"(")
        .and_then(|f| f.strip_suffix(b")"))
        .ok_or("timestamp is not in parentheses")?;
    let (secs, frac) = match inner.iter().position(|&b| b == b'.') {
        Some(dot) => (&inner[..dot], &inner[dot + 1..]),
        None => (inner, &b""[..]),
    };
    if secs.is_empty() || secs.len() > 12 || frac.len() > 9 {
        return Err("timestamp has too many or no digits");
    }
    let mut ns: i64 = 0;
    for &d in secs {
        ns = ns * 10 + digit(d)?;
    }
    let mut frac_ns: i64 = 0;
    for &d in frac {
        frac_ns = frac_ns * 10 + digit(d)?;
    }
    frac_ns *= 10i64.pow(9 - frac.len() as u32);
    ns.checked_mul(1_000_000_000)
        .and_then(|n| n.checked_add(frac_ns))
        .ok_or("timestamp past the year 2262 (i64 nanoseconds)")
}

fn digit(d: u8) -> Result<i64, &'static str> {
    if d.is_ascii_digit() {
        Ok(i64::from(d - b'0'))
    } else {
        Err("timestamp has a non-digit")
    }
}

/// The `<id>#<data>` part (can-utils `parse_canframe`).
pub fn parse_frame(t_ns: i64, text: &[u8]) -> Result<CanFrame, &'static str> {
    let hash = text
        .iter()
        .position(|&b| b == b'#')
        .ok_or("no '#' in the frame")?;
    let (id_text, rest) = (&text[..hash], &text[hash + 1..]);
    let raw_id = hex_u32(id_text).ok_or("id is not hex")?;
    let can_id = match id_text.len() {
        3 if raw_id <= 0x7FF => raw_id,
        3 => return Err("standard id above 0x7FF"),
        8 if raw_id & CAN_ERR_FLAG != 0 => raw_id & (CAN_ERR_FLAG | 0x1FFF_FFFF),
        8 if raw_id <= 0x1FFF_FFFF => raw_id | super::frame::CAN_EFF_FLAG,
        8 => return Err("extended id above 0x1FFFFFFF"),
        _ => return Err("id is neither 3 nor 8 hex digits"),
    };
    let mut buf = [0u8; 64];
    if let Some(fd) = rest.strip_prefix(b"#") {
        let (&flags, data) = fd.split_first().ok_or("FD frame without flags")?;
        let flags = hex_nibble(flags).ok_or("FD flags are not hex")?;
        if can_id & CAN_ERR_FLAG != 0 {
            return Err("error frame in FD form");
        }
        let n = hex_bytes(data, &mut buf)?;
        return CanFrame::from_can_id(t_ns, can_id, &buf[..n], Some(flags)).ok_or("bad FD frame");
    }
    if let Some(dlc) = rest.strip_prefix(b"R").or_else(|| rest.strip_prefix(b"r")) {
        let len = match dlc.first() {
            Some(d @ b'0'..=b'8') => usize::from(d - b'0'),
            _ => 0,
        };
        let mut f = CanFrame::from_can_id(t_ns, can_id | super::frame::CAN_RTR_FLAG, &[], None)
            .ok_or("bad remote frame")?;
        f.len = len as u8;
        return Ok(f);
    }
    // `_<dlc>`: the raw DLC of a classic frame with 8 bytes (len8_dlc);
    // it does not change the payload.
    let data = match rest.iter().position(|&b| b == b'_') {
        Some(u) => &rest[..u],
        None => rest,
    };
    let n = hex_bytes(data, &mut buf[..8]).map_err(|e| {
        if e == "too many data bytes" {
            "more than 8 data bytes in a classic frame"
        } else {
            e
        }
    })?;
    CanFrame::from_can_id(t_ns, can_id, &buf[..n], None).ok_or("bad classic frame")
}

/// Hex digit pairs, optionally separated by `.`, into `out`; the count.
fn hex_bytes(text: &[u8], out: &mut [u8]) -> Result<usize, &'static str> {
    let mut n = 0;
    let mut i = 0;
    while i < text.len() {
        if text[i] == b'.' {
            i += 1;
            continue;
        }
        let hi = hex_nibble(text[i]).ok_or("data is not hex")?;
        let lo = text
            .get(i + 1)
            .and_then(|&b| hex_nibble(b))
            .ok_or("data has an odd number of hex digits")?;
        let slot = out.get_mut(n).ok_or("too many data bytes")?;
        *slot = hi << 4 | lo;
        n += 1;
        i += 2;
    }
    Ok(n)
}

fn hex_nibble(b: u8) -> Option<u8> {
    match b {
        b'0'..=b'9' => Some(b - b'0'),
        b'a'..=b'f' => Some(b - b'a' + 10),
        b'A'..=b'F' => Some(b - b'A' + 10),
        _ => None,
    }
}

fn hex_u32(text: &[u8]) -> Option<u32> {
    if text.is_empty() || text.len() > 8 {
        return None;
    }
    text.iter()
        .try_fold(0u32, |acc, &b| Some(acc << 4 | u32::from(hex_nibble(b)?)))
}

fn trim(mut line: &[u8]) -> &[u8] {
    while let [first, rest @ ..] = line {
        if first.is_ascii_whitespace() {
            line = rest;
        } else {
            break;
        }
    }
    while let [rest @ .., last] = line {
        if last.is_ascii_whitespace() {
            line = rest;
        } else {
            break;
        }
    }
    line
}

/// Reads frames from a candump log, line by line, counting bad lines.
#[derive(Debug)]
pub struct CandumpReader<R> {
    /// Lines of at most `MAX_LINE_BYTES`, numbered from 1.
    lines: Lines<R>,
    errors: Vec<CandumpError>,
    /// Bad lines kept so far, including those already taken.
    kept: usize,
    bad_lines: u64,
    report: InputReport,
}

impl<R: BufRead> CandumpReader<R> {
    pub fn new(input: R) -> Self {
        CandumpReader {
            lines: Lines::new(input, MAX_LINE_BYTES),
            errors: Vec::new(),
            kept: 0,
            bad_lines: 0,
            report: InputReport {
                format: "candump".into(),
                ..Default::default()
            },
        }
    }

    /// The next frame, skipping (and counting) bad lines; `Ok(None)` at the
    /// end of the input. Only I/O errors are returned.
    pub fn next_frame(&mut self) -> io::Result<Option<CanFrame>> {
        loop {
            let Some(too_long) = self.lines.next_line()? else {
                return Ok(None);
            };
            let parsed = if too_long {
                Err("line longer than 512 bytes")
            } else {
                parse_any_line(&self.lines.line)
            };
            match parsed {
                Ok(Some(frame)) => {
                    self.report.read += 1;
                    return Ok(Some(frame));
                }
                Ok(None) => {}
                Err(reason) => self.bad_line(reason),
            }
        }
    }

    /// Bad lines so far (all of them, not only the kept ones).
    pub fn bad_lines(&self) -> u64 {
        self.bad_lines
    }

    /// Lines read so far.
    pub fn lines(&self) -> u64 {
        self.lines.number
    }

    /// The first [`MAX_KEPT_ERRORS`] bad lines, in order (less those
    /// already taken).
    pub fn errors(&self) -> &[CandumpError] {
        &self.errors
    }

    /// Bad lines kept since the last call (for events), oldest first; over
    /// the whole input at most [`MAX_KEPT_ERRORS`] are ever kept.
    pub fn take_errors(&mut self) -> Vec<CandumpError> {
        std::mem::take(&mut self.errors)
    }

    /// Lines read and rejected, the first rejected with an excerpt.
    pub fn report(&self) -> &InputReport {
        &self.report
    }

    /// The first bad line: its number, a short printable excerpt and why.
    pub fn first_bad_line(&self) -> Option<&RejectedItem> {
        self.report.first_rejected.as_ref()
    }

    fn bad_line(&mut self, reason: &str) {
        self.bad_lines += 1;
        self.report.read += 1;
        self.report.reject(
            format!("line {}", self.lines.number),
            &self.lines.line,
            reason,
        );
        if self.kept < MAX_KEPT_ERRORS {
            self.kept += 1;
            self.errors.push(CandumpError {
                line: self.lines.number,
                reason: reason.to_string(),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquire::can::frame::CAN_ERR_BUSOFF;

    fn frame(line: &str) -> CanFrame {
        parse_line(line.as_bytes()).unwrap().unwrap()
    }

    #[test]
    fn classic_standard_frame() {
        let f = frame("(1436509052.249713) vcan0 123#DEADBEEF");
        assert_eq!(f.t_ns, 1_436_509_052_249_713_000);
        assert_eq!(
            (f.id, f.extended, f.fd, f.remote, f.error),
            (0x123, false, false, false, false)
        );
        assert_eq!(f.payload(), &[0xDE, 0xAD, 0xBE, 0xEF]);
    }

    #[test]
    fn extended_id_and_direction_token() {
        let f = frame("(1.000001) can0 18FF1000#0102 R");
        assert_eq!((f.id, f.extended), (0x18FF_1000, true));
        assert_eq!(f.t_ns, 1_000_001_000);
        assert_eq!(f.payload(), &[1, 2]);
        // An 8-digit id below 0x800 is still extended: the digit count decides.
        assert!(frame("(0.0) can0 00000123#").extended);
    }

    #[test]
    fn remote_frames_with_and_without_dlc() {
        let f = frame("(0.5) vcan0 123#R");
        assert!(f.remote && !f.error && f.len == 0);
        assert_eq!(f.t_ns, 500_000_000);
        let g = frame("(0.5) vcan0 123#R4 T");
        assert_eq!((g.remote, g.len), (true, 4));
    }

    #[test]
    fn fd_frames_with_flags() {
        let f = frame("(2.0) can1 123##1DEADBEEF");
        assert!(f.fd && f.brs && !f.esi);
        assert_eq!(f.payload(), &[0xDE, 0xAD, 0xBE, 0xEF]);
        let data = "00".repeat(63) + "7F";
        let g = frame(&format!("(2.0) can1 1ABCDEF0##3{data}"));
        assert!(g.fd && g.extended && g.brs && g.esi);
        assert_eq!((g.len, g.data[63]), (64, 0x7F));
    }

    #[test]
    fn error_frames_keep_their_class_bits() {
        let f = frame("(3.0) can0 20000040#0000000000000000");
        assert!(f.error && !f.extended && f.is_bus_off());
        assert_eq!(f.id, CAN_ERR_BUSOFF);
        let g = frame("(3.0) can0 20000080#0000000000000000");
        assert!(g.error && !g.is_bus_off());
        assert_eq!(g.error_description(), "bus-error");
    }

    #[test]
    fn dots_and_len8_dlc_suffix() {
        assert_eq!(frame("(0) x 7FF#01.02.03").payload(), &[1, 2, 3]);
        let f = frame("(0) x 100#0102030405060708_C");
        assert_eq!(f.len, 8);
    }

    #[test]
    fn timestamps_are_exact_nanoseconds() {
        assert_eq!(parse_timestamp(b"(0.000000001)"), Ok(1));
        assert_eq!(
            parse_timestamp(b"(1699999999.123456789)"),
            Ok(1_699_999_999_123_456_789)
        );
        assert_eq!(parse_timestamp(b"(12)"), Ok(12_000_000_000));
        assert!(parse_timestamp(b"(1.0000000001)").is_err());
        assert!(parse_timestamp(b"1.0").is_err());
        assert!(parse_timestamp(b"(1.-5)").is_err());
        assert!(parse_timestamp(b"(.5)").is_err());
        assert!(parse_timestamp(b"(999999999999.0)").is_err());
    }

    #[test]
    fn bad_lines_are_reasons_not_panics() {
        for bad in [
            "garbage",
            "(1.0) vcan0",
            "(1.0) vcan0 12#00",
            "(1.0) vcan0 123#0",
            "(1.0) vcan0 123#GG",
            "(1.0) vcan0 123#000000000000000000",
            "(1.0) vcan0 800#00",
            "(1.0) vcan0 4FFFFFFF#00",
            "(1.0) vcan0 123##",
            "(1.0) vcan0 123##Z00",
            "(1.0) vcan0 20000040##100",
            "(x) vcan0 123#00",
        ] {
            assert!(parse_line(bad.as_bytes()).is_err(), "{bad}");
        }
        assert_eq!(parse_line(b"   \r"), Ok(None));
    }

    #[test]
    fn reader_counts_bad_lines_with_numbers() {
        let log = "(1.0) vcan0 123#01\n\nnot a frame\n(2.0) vcan0 124#02\r\n(3.0) vcan0 125#0";
        let mut r = CandumpReader::new(log.as_bytes());
        let mut ids = Vec::new();
        while let Some(f) = r.next_frame().unwrap() {
            ids.push(f.id);
        }
        assert_eq!(ids, vec![0x123, 0x124]);
        assert_eq!(r.bad_lines(), 2);
        let lines: Vec<u64> = r.errors().iter().map(|e| e.line).collect();
        assert_eq!(lines, vec![3, 5]);
        assert_eq!(r.lines(), 5);
    }

    #[test]
    fn overlong_lines_are_bounded_and_skipped() {
        let log = format!("{}\n(1.0) vcan0 123#01\n", "A".repeat(10_000));
        let mut r = CandumpReader::new(std::io::BufReader::with_capacity(64, log.as_bytes()));
        assert_eq!(r.next_frame().unwrap().map(|f| f.id), Some(0x123));
        assert_eq!(r.errors()[0].line, 1);
        assert!(r.lines.line.capacity() <= 2 * MAX_LINE_BYTES);
    }
}
