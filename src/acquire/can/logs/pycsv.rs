//! python-can's CSV log (`can.CSVWriter`, `can/io/csv.py`):
//! `timestamp,arbitration_id,extended,remote,error,dlc,data` with the id in
//! hex (`0x...`) and the data in base64.
//!
//! Owns that row grammar. The first line is the header and is skipped, as
//! python-can skips it (a UTF-8 byte-order mark before it is allowed).
//! python-can writes CAN FD frames without an FD column: a row with more
//! than 8 data bytes is read as an FD frame. Rows that cannot be read are
//! rejected with their line numbers. It must not open files.

use std::io::{self, BufRead};

use super::{CanLogFormat, Lines, LogFrame, Rejections, parse_fixed, parse_u32, trim};
use crate::acquire::can::frame::{CAN_EFF_MASK, CAN_SFF_MASK, CanFrame};

/// The header python-can writes.
pub const HEADER: &str = "timestamp,arbitration_id,extended,remote,error,dlc,data";

const MAX_LINE: usize = 512;

fn b64_value(c: u8) -> Option<u32> {
    Some(match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => return None,
    } as u32)
}

/// Standard base64 (padding optional), as python's `b64decode`.
pub fn base64_decode(text: &[u8], out: &mut [u8; 64]) -> Result<usize, &'static str> {
    let text = trim(text);
    let body = text
        .strip_suffix(b"==")
        .or_else(|| text.strip_suffix(b"="))
        .unwrap_or(text);
    let (mut acc, mut bits, mut n) = (0u32, 0u32, 0usize);
    for &c in body {
        acc = acc << 6 | b64_value(c).ok_or("data is not base64")?;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            *out.get_mut(n).ok_or("more than 64 data bytes")? = (acc >> bits) as u8;
            n += 1;
            acc &= (1 << bits) - 1;
        }
    }
    if bits >= 6 {
        return Err("base64 data of an impossible length");
    }
    Ok(n)
}

/// A decimal time in seconds (`repr(float)`, so perhaps `1.5e-05`) as ns.
fn seconds_ns(text: &[u8]) -> Option<i64> {
    if let Some(ns) = parse_fixed(text, 9) {
        return Some(ns);
    }
    let s: f64 = std::str::from_utf8(text).ok()?.parse().ok()?;
    let ns = (s * 1e9).round();
    (ns.is_finite() && ns.abs() < 9.2e18).then_some(ns as i64)
}

fn flag(text: &[u8]) -> bool {
    text == b"1"
}

/// Reads one data row.
pub fn parse_row(line: &[u8]) -> Result<Option<LogFrame>, &'static str> {
    let line = trim(line);
    if line.is_empty() {
        return Ok(None);
    }
    let mut cols: [&[u8]; 7] = [&[]; 7];
    let mut it = line.split(|&b| b == b',');
    for slot in cols.iter_mut() {
        *slot = it.next().ok_or("fewer than 7 columns")?;
    }
    if it.next().is_some() {
        return Err("more than 7 columns");
    }
    let [time, id, ext, remote, error, dlc, data] = cols;
    let t_ns = seconds_ns(trim(time)).ok_or("timestamp is not a number")?;
    let id = trim(id);
    let digits = id
        .strip_prefix(b"0x")
        .or_else(|| id.strip_prefix(b"0X"))
        .unwrap_or(id);
    let id = parse_u32(digits, 16).ok_or("arbitration_id is not hex")?;
    let extended = flag(ext);
    let mask = if extended { CAN_EFF_MASK } else { CAN_SFF_MASK };
    if id & !mask != 0 {
        return Err("arbitration_id too large for its format");
    }
    let dlc = parse_u32(trim(dlc), 10).ok_or("dlc is not a number")?;
    let dlc = u8::try_from(dlc).map_err(|_| "dlc above 255")?;
    let mut f = CanFrame {
        t_ns,
        id,
        extended,
        remote: flag(remote),
        error: flag(error),
        ..CanFrame::default()
    };
    let n = base64_decode(data, &mut f.data)?;
    f.fd = n > 8;
    f.len = if f.remote { dlc } else { n as u8 };
    Ok(Some(LogFrame {
        frame: f,
        channel: None,
        dlc,
    }))
}

/// Reads frames from a python-can CSV log.
pub struct PyCsvReader<R> {
    lines: Lines<R>,
    rejections: Rejections,
}

impl<R: BufRead> PyCsvReader<R> {
    pub fn new(input: R) -> Self {
        PyCsvReader {
            lines: Lines::new(input, MAX_LINE),
            rejections: Rejections::new(CanLogFormat::PythonCanCsv),
        }
    }

    /// The next frame; `Ok(None)` at the end. Only I/O errors are returned.
    pub fn next_frame(&mut self) -> io::Result<Option<LogFrame>> {
        while let Some(too_long) = self.lines.next_line()? {
            if self.lines.number == 1 {
                let head = self.lines.line.strip_prefix("\u{feff}".as_bytes());
                let head = trim(head.unwrap_or(&self.lines.line));
                if head != HEADER.as_bytes() {
                    self.rejections.report.read += 1;
                    let line = self.lines.line.clone();
                    self.rejections
                        .reject("line 1".into(), &line, "not the python-can CSV header");
                }
                continue;
            }
            let parsed = if too_long {
                Err("line too long")
            } else {
                parse_row(&self.lines.line)
            };
            match parsed {
                Ok(Some(f)) => {
                    self.rejections.frame_read();
                    return Ok(Some(f));
                }
                Ok(None) => {}
                Err(reason) => self.rejections.reject_line(&self.lines, reason),
            }
        }
        Ok(None)
    }

    pub(crate) fn rejections(&self) -> &Rejections {
        &self.rejections
    }

    pub(crate) fn rejections_mut(&mut self) -> &mut Rejections {
        &mut self.rejections
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trips() {
        let mut out = [0u8; 64];
        assert_eq!(base64_decode(b"WzQyLCA5XQ==", &mut out), Ok(7));
        assert_eq!(&out[..7], b"[42, 9]");
        assert_eq!(base64_decode(b"", &mut out), Ok(0));
        assert_eq!(base64_decode(b"AQID", &mut out), Ok(3));
        assert!(base64_decode(b"A", &mut out).is_err());
        assert!(base64_decode(b"A*==", &mut out).is_err());
    }

    #[test]
    fn rows() {
        let f = parse_row(b"1483389946.197,0x00dadada,1,0,0,6,AQIDBAUG")
            .unwrap()
            .unwrap();
        assert_eq!(f.frame.t_ns, 1_483_389_946_197_000_000);
        assert_eq!((f.frame.id, f.frame.extended), (0xDADADA, true));
        assert_eq!(f.frame.payload(), &[1, 2, 3, 4, 5, 6]);
        let r = parse_row(b"1.5e-05,0x123,0,1,0,4,").unwrap().unwrap();
        assert_eq!(
            (r.frame.t_ns, r.frame.remote, r.frame.len),
            (15_000, true, 4)
        );
        for bad in [
            &b"1.0,0x800,0,0,0,0,"[..],
            b"x,0x1,0,0,0,0,",
            b"1.0,0x1,0,0,0,0",
            b"1.0,0x1,0,0,0,0,,",
        ] {
            assert!(parse_row(bad).is_err());
        }
    }

    #[test]
    fn reader_skips_the_header() {
        let text = format!("\u{feff}{HEADER}\n1.0,0x1,0,0,0,1,AQ==\nbad\n");
        let mut r = PyCsvReader::new(text.as_bytes());
        assert_eq!(r.next_frame().unwrap().unwrap().frame.payload(), &[1]);
        assert!(r.next_frame().unwrap().is_none());
        assert_eq!(r.rejections().report.rejected, 1);
    }
}
