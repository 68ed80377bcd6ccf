//! PEAK PCAN-View TRC files, versions 1.0 to 2.1, read as python-can's
//! `can/io/trc.py` reads them.
//!
//! Owns the TRC line grammar: the `;`-comment header with `;$FILEVERSION`,
//! `;$STARTTIME` (days since 1899-12-30, UTC) and, from 2.0, `;$COLUMNS`;
//! the fixed columns of 1.0 (`N) time id dlc data`, no start time), 1.1
//! (`N) time Rx|Tx id dlc data`), 1.2 (with a bus column after the time;
//! python-can reads 1.2 as 1.0, this reader by PEAK's spec) and 1.3 (bus
//! and a reserved column), and the named columns of 2.x (types DT, FD, FB,
//! FE, BI, RR). Times are the start time plus the offset in ms. Bus and
//! status lines (id FFFFFFFF in 1.0, types other than Rx/Tx or the data
//! types) are skipped and counted; a line that cannot be read is rejected.
//! It must not open files.

use std::io::{self, BufRead};

use super::{
    CanLogFormat, Lines, LogFrame, Rejections, fields, hex_nibble, len_to_dlc, parse_fixed,
    parse_u32, trim,
};
use crate::acquire::can::frame::{CAN_EFF_MASK, CAN_SFF_MASK, CanFrame};

const MAX_LINE: usize = 1024;
/// Days from 1899-12-30 (the OLE date epoch) to 1970-01-01.
const OLE_EPOCH_DAYS: i128 = 25_569;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrcVersion {
    V1_0,
    V1_1,
    V1_2,
    V1_3,
    V2_0,
    V2_1,
}

/// Column positions of a 2.x file (`;$COLUMNS=N,O,T,B,I,d,R,L,D`).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
struct Columns {
    count: usize,
    time: Option<usize>,
    kind: Option<usize>,
    bus: Option<usize>,
    id: Option<usize>,
    dir: Option<usize>,
    len: Option<usize>,
    dlc: Option<usize>,
    data: Option<usize>,
}

impl Columns {
    fn parse(spec: &[u8]) -> Columns {
        let mut c = Columns::default();
        for (k, name) in spec.split(|&b| b == b',').enumerate() {
            c.count = k + 1;
            let slot = match trim(name) {
                b"O" => &mut c.time,
                b"T" => &mut c.kind,
                b"B" => &mut c.bus,
                b"I" => &mut c.id,
                b"d" => &mut c.dir,
                b"l" => &mut c.len,
                b"L" => &mut c.dlc,
                b"D" => &mut c.data,
                _ => continue,
            };
            slot.get_or_insert(k);
        }
        c
    }
}

/// `;$STARTTIME=<days>` as ns since the Unix epoch, computed as python's
/// `timedelta(days=float)` does (whole days, then the fraction's whole
/// seconds, then its microseconds rounded half to even), so that times
/// agree with python-can to the microsecond.
fn start_time_ns(days: &[u8]) -> Option<i64> {
    let d: f64 = std::str::from_utf8(trim(days)).ok()?.parse().ok()?;
    if !d.is_finite() || d.abs() > 3.0e6 {
        return None;
    }
    let x = d.fract() * 86_400.0;
    let us = (x.fract() * 1e6).round_ties_even();
    let total_us = (d.trunc() as i128 - OLE_EPOCH_DAYS) * 86_400_000_000
        + x.trunc() as i128 * 1_000_000
        + us as i128;
    i64::try_from(total_us.checked_mul(1000)?).ok()
}

/// What a line is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrcLine {
    Frame(LogFrame),
    Meta,
    Skipped,
}

/// The header state lines are read with.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TrcState {
    pub version: TrcVersion,
    pub start_ns: i64,
    columns: Columns,
}

impl Default for TrcState {
    fn default() -> Self {
        TrcState {
            version: TrcVersion::V1_0,
            start_ns: 0,
            columns: Columns::default(),
        }
    }
}

fn header(line: &[u8], st: &mut TrcState) {
    let value = |key: &[u8]| {
        line.strip_prefix(key)
            .and_then(|r| r.iter().position(|&b| b == b'=').map(|p| &r[p + 1..]))
    };
    if let Some(v) = value(b";$FILEVERSION") {
        st.version = match trim(v) {
            b"1.1" => TrcVersion::V1_1,
            b"1.2" => TrcVersion::V1_2,
            b"1.3" => TrcVersion::V1_3,
            b"2.0" => TrcVersion::V2_0,
            b"2.1" => TrcVersion::V2_1,
            _ => TrcVersion::V1_0,
        };
    } else if let Some(v) = value(b";$STARTTIME") {
        st.start_ns = start_time_ns(v).unwrap_or(0);
    } else if let Some(v) = value(b";$COLUMNS") {
        st.columns = Columns::parse(trim(v));
    }
}

/// `id` in hex; extended when written with more than 4 digits (python-can).
fn can_id(text: &[u8]) -> Result<(u32, bool), &'static str> {
    let id = parse_u32(text, 16).ok_or("id is not hex")?;
    let extended = text.len() > 4;
    let mask = if extended { CAN_EFF_MASK } else { CAN_SFF_MASK };
    if id & !mask != 0 {
        return Err("id too large for its format");
    }
    Ok((id, extended))
}

fn time_ns(ms: &[u8], start_ns: i64) -> Result<i64, &'static str> {
    parse_fixed(ms, 6)
        .and_then(|t| t.checked_add(start_ns))
        .ok_or("time offset is not a number")
}

/// 1.x: `time`, `id`, `dlc` and the data fields from `first_data` on.
fn fixed_frame(
    cols: &[&[u8]],
    t: usize,
    id: usize,
    dlc: usize,
    start_ns: i64,
    channel: i32,
) -> Result<TrcLine, &'static str> {
    let get = |k: usize| cols.get(k).copied().ok_or("too few columns");
    let (idt, dlct) = (get(id)?, get(dlc)?);
    let t_ns = time_ns(get(t)?, start_ns)?;
    let (id, extended) = can_id(idt)?;
    let n = parse_u32(dlct, 10).ok_or("DLC is not a number")?;
    if n > 8 {
        return Err("DLC above 8");
    }
    let mut f = CanFrame {
        t_ns,
        id,
        extended,
        len: n as u8,
        ..CanFrame::default()
    };
    if cols.get(dlc + 1) == Some(&&b"RTR"[..]) {
        f.remote = true;
    } else {
        for k in 0..n as usize {
            let b = get(dlc + 1 + k)?;
            f.data[k] = parse_u32(b, 16)
                .and_then(|v| u8::try_from(v).ok())
                .ok_or("data byte is not hex")?;
        }
    }
    Ok(TrcLine::Frame(LogFrame {
        frame: f,
        channel: Some(channel),
        dlc: n as u8,
    }))
}

fn v2_frame(line: &[u8], st: &TrcState) -> Result<TrcLine, &'static str> {
    let c = &st.columns;
    let mut cols: [&[u8]; 16] = [&[]; 16];
    let count = c.count.clamp(1, 16);
    let mut rest = line;
    for (k, slot) in cols.iter_mut().enumerate().take(count) {
        rest = rest.trim_ascii_start();
        if k + 1 == count {
            *slot = rest;
            break;
        }
        let end = rest
            .iter()
            .position(|b| b.is_ascii_whitespace())
            .unwrap_or(rest.len());
        *slot = &rest[..end];
        rest = &rest[end..];
    }
    let col = |k: Option<usize>| -> Result<&[u8], &'static str> {
        let v = cols[k.ok_or("column missing from $COLUMNS")?.min(15)];
        if v.is_empty() {
            Err("too few columns")
        } else {
            Ok(v)
        }
    };
    let kind = col(c.kind)?;
    if !matches!(kind, b"DT" | b"FD" | b"FB" | b"FE" | b"BI" | b"RR") {
        return Ok(TrcLine::Skipped);
    }
    let dlc = if c.len.is_some() {
        let len = parse_u32(col(c.len)?, 10).ok_or("length is not a number")?;
        len_to_dlc(u8::try_from(len.min(64)).unwrap_or(64))
    } else {
        let d = parse_u32(col(c.dlc)?, 10).ok_or("DLC is not a number")?;
        u8::try_from(d).map_err(|_| "DLC above 255")?
    };
    let t_ns = time_ns(col(c.time)?, st.start_ns)?;
    let (id, extended) = can_id(col(c.id)?)?;
    let channel = match c.bus {
        Some(_) => parse_u32(col(c.bus)?, 10).ok_or("bus is not a number")? as i32,
        None => 1,
    };
    col(c.dir)?;
    let remote = kind == b"RR";
    let mut f = CanFrame {
        t_ns,
        id,
        extended,
        remote,
        fd: matches!(kind, b"FD" | b"FB" | b"FE" | b"BI"),
        brs: matches!(kind, b"FB" | b"FE"),
        esi: matches!(kind, b"FE" | b"BI"),
        ..CanFrame::default()
    };
    if remote {
        f.len = dlc;
    } else if dlc > 0 {
        let n = from_hex(col(c.data)?, &mut f.data)?;
        if !f.fd && n > 8 {
            return Err("more than 8 data bytes in a classic frame");
        }
        f.len = n as u8;
    }
    Ok(TrcLine::Frame(LogFrame {
        frame: f,
        channel: Some(channel),
        dlc,
    }))
}

/// `bytes.fromhex`: hex pairs, whitespace between pairs allowed.
fn from_hex(text: &[u8], out: &mut [u8; 64]) -> Result<usize, &'static str> {
    let mut n = 0;
    let mut it = text.iter().copied().filter(|b| !b.is_ascii_whitespace());
    while let Some(hi) = it.next() {
        let lo = it.next().ok_or("odd number of hex digits")?;
        let v = hex_nibble(hi)
            .zip(hex_nibble(lo))
            .ok_or("data is not hex")?;
        *out.get_mut(n).ok_or("more than 64 data bytes")? = v.0 << 4 | v.1;
        n += 1;
    }
    Ok(n)
}

/// Reads one line with the header state `st`.
pub fn parse_line(line: &[u8], st: &mut TrcState) -> Result<TrcLine, &'static str> {
    let line = trim(line);
    if line.is_empty() {
        return Ok(TrcLine::Meta);
    }
    if line.starts_with(b";") {
        header(line, st);
        return Ok(TrcLine::Meta);
    }
    if matches!(st.version, TrcVersion::V2_0 | TrcVersion::V2_1) {
        return v2_frame(line, st);
    }
    let mut cols: [&[u8]; 80] = [&[]; 80];
    let mut n = 0;
    for (slot, f) in cols.iter_mut().zip(fields(line)) {
        *slot = f;
        n += 1;
    }
    let cols = &cols[..n];
    let kind_ok = |k: usize| matches!(cols.get(k).copied(), Some(b"Rx" | b"Tx"));
    let start = st.start_ns;
    let bus = |k: usize| -> Result<i32, &'static str> {
        let b = cols.get(k).copied().ok_or("too few columns")?;
        Ok(parse_u32(b, 10).ok_or("bus is not a number")? as i32)
    };
    match st.version {
        // A 1.0 bus information line.
        TrcVersion::V1_0 if cols.get(2) == Some(&&b"FFFFFFFF"[..]) => Ok(TrcLine::Skipped),
        TrcVersion::V1_0 => fixed_frame(cols, 1, 2, 3, 0, 1),
        TrcVersion::V1_1 if kind_ok(2) => fixed_frame(cols, 1, 3, 4, start, 1),
        TrcVersion::V1_2 if kind_ok(3) => fixed_frame(cols, 1, 4, 5, start, bus(2)?),
        TrcVersion::V1_3 if kind_ok(3) => fixed_frame(cols, 1, 4, 6, start, bus(2)?),
        _ if cols.len() < 3 => Err("too few columns"),
        _ => Ok(TrcLine::Skipped),
    }
}

/// Reads frames from a TRC file, line by line.
pub struct TrcReader<R> {
    lines: Lines<R>,
    state: TrcState,
    rejections: Rejections,
}

impl<R: BufRead> TrcReader<R> {
    pub fn new(input: R) -> Self {
        TrcReader {
            lines: Lines::new(input, MAX_LINE),
            state: TrcState::default(),
            rejections: Rejections::new(CanLogFormat::Trc),
        }
    }

    pub fn state(&self) -> &TrcState {
        &self.state
    }

    /// The next frame; `Ok(None)` at the end. Only I/O errors are returned.
    pub fn next_frame(&mut self) -> io::Result<Option<LogFrame>> {
        while let Some(too_long) = self.lines.next_line()? {
            let parsed = if too_long {
                Err("line too long")
            } else {
                parse_line(&self.lines.line, &mut self.state)
            };
            match parsed {
                Ok(TrcLine::Frame(f)) => {
                    self.rejections.frame_read();
                    return Ok(Some(f));
                }
                Ok(TrcLine::Meta) => {}
                Ok(TrcLine::Skipped) => self.rejections.skipped += 1,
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

    fn read(text: &str) -> (Vec<LogFrame>, u64, u64) {
        let mut r = TrcReader::new(text.as_bytes());
        let mut v = Vec::new();
        while let Some(f) = r.next_frame().unwrap() {
            v.push(f);
        }
        (v, r.rejections().report.rejected, r.rejections().skipped)
    }

    #[test]
    fn start_time_is_ole_days_utc() {
        // 44548.6028595139 days: 2021-12-18 14:28:07.062 UTC.
        let ns = start_time_ns(b"44548.6028595139").unwrap();
        assert_eq!(ns / 1000, 1_639_837_687_062_001);
    }

    #[test]
    fn version_1_2_has_a_bus_column() {
        let text = ";$FILEVERSION=1.2\n;$STARTTIME=25569.5\n     1)      1841.5 2  Rx        0100  2  01 02\n     2)      1842.0 1  Warng  FFFFFFFF  4  00 00 00 08 BUSHEAVY\n";
        let (f, rejected, skipped) = read(text);
        assert_eq!((rejected, skipped), (0, 1));
        assert_eq!(f[0].frame.t_ns, 43_200_000_000_000 + 1_841_500_000);
        assert_eq!(
            (f[0].channel, f[0].frame.id, f[0].frame.payload()),
            (Some(2), 0x100, &[1u8, 2][..])
        );
    }

    #[test]
    fn version_2_fd_and_remote() {
        let text = ";$FILEVERSION=2.1\n;$STARTTIME=25569\n;$COLUMNS=N,O,T,B,I,d,R,L,D\n\
                    1 1.000 FB 1 00000100 Rx - 9 00 11 22 33 44 55 66 77 88 99 AA BB\n\
                    2 2.000 RR 2 0704 Rx - 1\n3 3.000 ST 1 - Rx - 4 00 00 00 08\n4 x DT 1 100 Rx - 1 00\n";
        let (f, rejected, skipped) = read(text);
        assert_eq!((f.len(), rejected, skipped), (2, 1, 1));
        assert!(f[0].frame.fd && f[0].frame.brs && !f[0].frame.esi && f[0].frame.extended);
        assert_eq!(
            (f[0].frame.len, f[0].dlc, f[0].frame.t_ns),
            (12, 9, 1_000_000)
        );
        assert!(f[1].frame.remote && !f[1].frame.extended);
        assert_eq!((f[1].frame.len, f[1].channel), (1, Some(2)));
    }

    #[test]
    fn bad_lines_are_rejected() {
        let text = ";$FILEVERSION=1.1\n;$STARTTIME=0\n 1) 1.0 Rx 0100 8 00 00\n 2) 1.0 Rx 0100 2 0G 00\n 3) 1.0 Rx 0900 1 00\n";
        let (f, rejected, _) = read(text);
        assert_eq!((f.len(), rejected), (0, 3));
    }
}
