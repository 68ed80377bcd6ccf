//! Vector ASC logs (CANoe / CANalyzer `.asc`), read as python-can's
//! `can/io/asc.py` reads them.
//!
//! Owns the ASC line grammar: the header (`date ...`, `base hex|dec
//! timestamps absolute|relative`, `internal events logged`, `//` comments,
//! `Begin/End TriggerBlock`), classic CAN lines (`<t> <ch> <id>[x] Rx|Tx d
//! <dlc> <bytes>`), remote frames (`... r [<dlc>]`), error frames (`<t>
//! <ch> ErrorFrame ...`), and `CANFD` lines (`<t> CANFD <ch> Rx|Tx <id>
//! [<name>] <brs> <esi> <dlc> <len> <bytes> ...`, a length of 0 is a remote
//! frame). Times are the file's seconds since the start of measurement
//! (python-can's default `relative_timestamp=True`); where the header says
//! `timestamps relative` each time is the step from the one before and
//! they are summed (python-can's `relative_timestamp=False` reading, up to
//! its start time). Other timed events (statistics, chip status, J1939
//! transport, system variables) are skipped and counted; a line that
//! matches a frame but cannot be read, or that is not ASC at all, is
//! rejected. It must not open files or decode signals.

use std::io::{self, BufRead};

use super::{CanLogFormat, Lines, LogFrame, Rejections, dlc_to_len, parse_fixed, parse_u32, trim};
use crate::acquire::can::frame::{CAN_EFF_MASK, CAN_SFF_MASK, CanFrame};

/// Longest ASC line kept: a 64-byte CAN FD line with its bit timing
/// fields is about 400 bytes; J1939 transport lines can be longer, but
/// they are skipped anyway.
const MAX_LINE: usize = 8192;

/// How a line was read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AscLine {
    Frame(LogFrame),
    /// Header, comment, trigger block or blank line.
    Meta,
    /// A timed event that is not a CAN frame (statistics, status, ...).
    Skipped,
}

/// The header state a line is read with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AscState {
    /// 16 or 10 (`base hex|dec`), for ids, DLCs and data bytes.
    pub base: u32,
    /// `timestamps relative`: each time is the step from the previous one.
    pub relative: bool,
    /// The sum of relative steps so far, in ns.
    pub last_ns: i64,
}

impl Default for AscState {
    fn default() -> Self {
        AscState {
            base: 16,
            relative: false,
            last_ns: 0,
        }
    }
}

fn eq_ignore_case_prefix(text: &[u8], prefix: &[u8]) -> bool {
    text.len() >= prefix.len() && text[..prefix.len()].eq_ignore_ascii_case(prefix)
}

/// `n` whitespace-separated fields and the rest of the line (python's
/// `str.split(None, n)`); `None` when there are fewer than `n + 1` parts.
fn split_n<const N: usize>(text: &[u8]) -> Option<([&[u8]; N], &[u8])> {
    let mut out: [&[u8]; N] = [&[]; N];
    let mut rest = text.trim_ascii_start();
    for slot in out.iter_mut() {
        if rest.is_empty() {
            return None;
        }
        let end = rest
            .iter()
            .position(|b| b.is_ascii_whitespace())
            .unwrap_or(rest.len());
        *slot = &rest[..end];
        rest = rest[end..].trim_ascii_start();
    }
    if rest.is_empty() {
        return None;
    }
    Some((out, rest))
}

fn is_digits(t: &[u8]) -> bool {
    !t.is_empty() && t.iter().all(u8::is_ascii_digit)
}

/// `\d+\.\d+`, the time of an event line.
fn is_time(t: &[u8]) -> bool {
    match t.iter().position(|&b| b == b'.') {
        Some(dot) => is_digits(&t[..dot]) && is_digits(&t[dot + 1..]),
        None => false,
    }
}

/// python-can's `ASC_MESSAGE_REGEX`: `<t> (<digits> (<word> Tx|Rx |
/// ErrorFrame) | CANFD)`, case-insensitive, as a prefix.
fn is_message(second: &[u8], rest: &[u8]) -> bool {
    if eq_ignore_case_prefix(second, b"CANFD") {
        return true;
    }
    if !is_digits(second) {
        return false;
    }
    if eq_ignore_case_prefix(rest, b"ErrorFrame") {
        return true;
    }
    let mut f = super::fields(rest);
    let word = f.next().unwrap_or(&[]);
    let dir = f.next().unwrap_or(&[]);
    !word.is_empty()
        && word.iter().all(|b| b.is_ascii_alphanumeric() || *b == b'_')
        && (eq_ignore_case_prefix(dir, b"Tx") || eq_ignore_case_prefix(dir, b"Rx"))
}

/// Reads one line (already trimmed or not) with the header state `st`,
/// updating it from header lines.
pub fn parse_line(line: &[u8], st: &mut AscState) -> Result<AscLine, &'static str> {
    let line = trim(line);
    if line.is_empty() || line.starts_with(b"//") {
        return Ok(AscLine::Meta);
    }
    let mut f = super::fields(line);
    let first = f.next().unwrap_or(&[]);
    if !is_time(first) {
        return header_line(line, first, st);
    }
    let Some(([_, second], rest)) = split_n::<2>(line) else {
        // `<t> <word>` alone: some event without arguments.
        return Ok(AscLine::Skipped);
    };
    if !is_message(second, rest) {
        return Ok(AscLine::Skipped);
    }
    let step = parse_fixed(first, 9).ok_or("time out of range")?;
    let t_ns = if st.relative {
        st.last_ns = st.last_ns.checked_add(step).ok_or("time out of range")?;
        st.last_ns
    } else {
        step
    };
    if eq_ignore_case_prefix(second, b"CANFD") {
        fd_frame(t_ns, rest, st.base).map(AscLine::Frame)
    } else {
        let channel = parse_u32(second, 10).ok_or("channel out of range")?;
        classic_frame(t_ns, channel as i32 - 1, rest, st.base).map(AscLine::Frame)
    }
}

fn header_line(line: &[u8], first: &[u8], st: &mut AscState) -> Result<AscLine, &'static str> {
    if first.eq_ignore_ascii_case(b"date")
        || first.eq_ignore_ascii_case(b"begin")
        || first.eq_ignore_ascii_case(b"end")
        || eq_ignore_case_prefix(line, b"internal events logged")
        || eq_ignore_case_prefix(line, b"no internal events logged")
    {
        if first.eq_ignore_ascii_case(b"begin") {
            st.last_ns = 0;
        }
        return Ok(AscLine::Meta);
    }
    if first.eq_ignore_ascii_case(b"base") {
        let mut f = super::fields(line).skip(1);
        st.base = match f.next() {
            Some(b) if b.eq_ignore_ascii_case(b"hex") => 16,
            Some(b) if b.eq_ignore_ascii_case(b"dec") => 10,
            _ => return Err("base is neither hex nor dec"),
        };
        if let (Some(k), Some(v)) = (f.next(), f.next())
            && k.eq_ignore_ascii_case(b"timestamps")
        {
            st.relative = v.eq_ignore_ascii_case(b"relative");
        }
        return Ok(AscLine::Meta);
    }
    Err("not an ASC line")
}

/// `<id>[x]`: the id and whether it is extended.
fn can_id(text: &[u8], base: u32) -> Result<(u32, bool), &'static str> {
    let (digits, extended) = match text.last() {
        Some(b'x' | b'X') => (&text[..text.len() - 1], true),
        _ => (text, false),
    };
    let id = parse_u32(digits, base).ok_or("id is not a number")?;
    let mask = if extended { CAN_EFF_MASK } else { CAN_SFF_MASK };
    if id & !mask != 0 {
        return Err(if extended {
            "extended id above 0x1FFFFFFF"
        } else {
            "standard id above 0x7FF"
        });
    }
    Ok((id, extended))
}

/// Up to `n` data bytes from the front of `text` (python-can's
/// `_process_data_string`: fewer when the line has fewer).
fn data_bytes(text: &[u8], n: usize, base: u32, out: &mut [u8; 64]) -> Result<usize, &'static str> {
    let (mut k, mut i) = (0, 0);
    let n = n.min(64);
    while k < n {
        while i < text.len() && text[i].is_ascii_whitespace() {
            i += 1;
        }
        let start = i;
        while i < text.len() && !text[i].is_ascii_whitespace() {
            i += 1;
        }
        let tok = &text[start..i];
        if tok.is_empty() {
            break;
        }
        // The common case, two hex digits, without the general parser.
        let v = match (base, tok) {
            (16, [h, l]) => super::hex_nibble(*h)
                .zip(super::hex_nibble(*l))
                .map(|(h, l)| u32::from(h << 4 | l)),
            _ => parse_u32(tok, base),
        };
        let v = v.ok_or("data byte is not a number")?;
        out[k] = u8::try_from(v).map_err(|_| "data byte above 255")?;
        k += 1;
    }
    Ok(k)
}

fn error_frame(t_ns: i64, channel: i32, fd: bool) -> LogFrame {
    // python-can's `Message(is_error_frame=True)` keeps its default
    // `is_extended_id=True`: so does this, for frame-for-frame agreement.
    let frame = CanFrame {
        t_ns,
        error: true,
        extended: true,
        fd,
        ..CanFrame::default()
    };
    LogFrame {
        frame,
        channel: Some(channel),
        dlc: 0,
    }
}

fn classic_frame(
    t_ns: i64,
    channel: i32,
    rest: &[u8],
    base: u32,
) -> Result<LogFrame, &'static str> {
    if eq_ignore_case_prefix(rest, b"ErrorFrame") {
        return Ok(error_frame(t_ns, channel, false));
    }
    let ([id, _dir], rest) = split_n::<2>(rest).ok_or("no frame type after the id")?;
    let (id, extended) = can_id(id, base)?;
    let mut frame = CanFrame {
        t_ns,
        id,
        extended,
        ..CanFrame::default()
    };
    if matches!(rest.first(), Some(b'r' | b'R')) {
        frame.remote = true;
        let mut f = super::fields(rest).skip(1);
        if let Some(d) = f.next().filter(|d| is_digits(d)) {
            let dlc = parse_u32(d, base).ok_or("remote DLC is not a number")?;
            frame.len = u8::try_from(dlc).map_err(|_| "remote DLC above 255")?;
        }
        return Ok(LogFrame {
            dlc: frame.len,
            frame,
            channel: Some(channel),
        });
    }
    let (dlc_text, data) = match split_n::<2>(rest) {
        Some(([_, dlc], data)) => (dlc, data),
        None => {
            let mut f = super::fields(rest).skip(1);
            (f.next().ok_or("no DLC")?, &b""[..])
        }
    };
    let dlc = parse_u32(dlc_text, base).ok_or("DLC is not a number")?;
    let len = if dlc <= 15 { dlc_to_len(dlc as u8) } else { 64 };
    let n = data_bytes(data, usize::from(len.min(8)), base, &mut frame.data)?;
    frame.len = n as u8;
    Ok(LogFrame {
        frame,
        channel: Some(channel),
        dlc: len,
    })
}

fn fd_frame(t_ns: i64, rest: &[u8], base: u32) -> Result<LogFrame, &'static str> {
    let ([channel, _dir], rest) = split_n::<2>(rest).ok_or("CANFD line too short")?;
    let channel = parse_u32(channel, 10).ok_or("channel is not a number")? as i32 - 1;
    if eq_ignore_case_prefix(rest, b"ErrorFrame") {
        return Ok(error_frame(t_ns, channel, true));
    }
    let ([id, name_or_brs], rest) = split_n::<2>(rest).ok_or("CANFD line too short")?;
    let (brs, esi, dlc, length, data) = if is_digits(name_or_brs) {
        let ([esi, dlc, length], data) = split_n::<3>(rest).ok_or("CANFD line too short")?;
        (name_or_brs, esi, dlc, length, data)
    } else {
        let ([brs, esi, dlc, length], data) = split_n::<4>(rest).ok_or("CANFD line too short")?;
        (brs, esi, dlc, length, data)
    };
    let (id, extended) = can_id(id, base)?;
    let dlc = parse_u32(dlc, base).ok_or("DLC is not a number")?;
    let length = parse_u32(length, 10).ok_or("data length is not a number")?;
    if length > 64 {
        return Err("data length above 64");
    }
    let mut frame = CanFrame {
        t_ns,
        id,
        extended,
        fd: true,
        brs: brs == b"1",
        esi: esi == b"1",
        ..CanFrame::default()
    };
    if length == 0 {
        frame.remote = true;
        frame.len = u8::try_from(dlc).map_err(|_| "DLC above 255")?;
        return Ok(LogFrame {
            dlc: frame.len,
            frame,
            channel: Some(channel),
        });
    }
    let n = data_bytes(data, length as usize, base, &mut frame.data)?;
    frame.len = n as u8;
    Ok(LogFrame {
        frame,
        channel: Some(channel),
        dlc: length as u8,
    })
}

/// Reads frames from an ASC log, line by line.
pub struct AscReader<R> {
    lines: Lines<R>,
    state: AscState,
    rejections: Rejections,
}

impl<R: BufRead> AscReader<R> {
    pub fn new(input: R) -> Self {
        AscReader {
            lines: Lines::new(input, MAX_LINE),
            state: AscState::default(),
            rejections: Rejections::new(CanLogFormat::Asc),
        }
    }

    /// The next frame; `Ok(None)` at the end. Only I/O errors are returned.
    pub fn next_frame(&mut self) -> io::Result<Option<LogFrame>> {
        while let Some(too_long) = self.lines.next_line()? {
            let parsed = if too_long {
                // An over-long event line is not a frame either way.
                match parse_line(&self.lines.line, &mut self.state.clone()) {
                    Ok(AscLine::Frame(_)) | Err(_) => Err("line too long"),
                    ok => ok,
                }
            } else {
                parse_line(&self.lines.line, &mut self.state)
            };
            match parsed {
                Ok(AscLine::Frame(f)) => {
                    self.rejections.frame_read();
                    return Ok(Some(f));
                }
                Ok(AscLine::Meta) => {}
                Ok(AscLine::Skipped) => self.rejections.skipped += 1,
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

    fn frame(line: &str) -> LogFrame {
        match parse_line(line.as_bytes(), &mut AscState::default()) {
            Ok(AscLine::Frame(f)) => f,
            other => panic!("{line}: {other:?}"),
        }
    }

    #[test]
    fn classic_lines() {
        let f = frame(
            "   3.098426 1  18EBFF00x       Rx d 8 01 A0 0F A6 60 3B D1 40    Length = 273910 BitCount = 141 ID = 418119424x",
        );
        assert_eq!(
            (f.frame.id, f.frame.extended, f.channel),
            (0x18EB_FF00, true, Some(0))
        );
        assert_eq!(f.frame.t_ns, 3_098_426_000);
        assert_eq!(
            f.frame.payload(),
            &[1, 0xA0, 0x0F, 0xA6, 0x60, 0x3B, 0xD1, 0x40]
        );
        // A DLC above 8 on a classic line: 8 bytes, python-can's dlc 32.
        let g =
            frame("13.258671 1  3FF             Tx   d D 55 AA 01 02 03 04 05 06  Length = 232016");
        assert_eq!((g.frame.len, g.dlc), (8, 32));
    }

    #[test]
    fn remote_and_error_frames() {
        let r = frame("2.584921 4 300 Tx r 8 Length = 1704000 BitCount = 145 ID = 88888888x");
        assert!(r.frame.remote);
        assert_eq!((r.frame.len, r.channel), (8, Some(3)));
        let r0 = frame("2.520002 3 200 Tx r Length = 1704000");
        assert_eq!((r0.frame.remote, r0.frame.len), (true, 0));
        let e = frame("2.501020 2 ErrorFrame Flags = 0xe CodeExt = 0x20a2");
        assert!(e.frame.error && !e.frame.fd);
        let fe = frame("30.806898 CANFD   5 Tx ErrorFrame Not Acknowledge error");
        assert!(fe.frame.error && fe.frame.fd && fe.channel == Some(4));
    }

    #[test]
    fn fd_lines_with_and_without_names() {
        let f = frame(
            "30.005071 CANFD   3 Rx        30a  Generic_Name_12                  1 1 8  8 01 02 03 04 05 06 07 08   102203  133",
        );
        assert!(f.frame.fd && f.frame.brs && f.frame.esi);
        assert_eq!((f.frame.id, f.channel, f.frame.len), (0x30A, Some(2), 8));
        let g = frame(
            "30.005041 CANFD   2 Tx        1C4D80A7x                                   0 1 8  8 12 c2 03 04 05 06 07 08   102203",
        );
        assert!(g.frame.extended && !g.frame.brs && g.frame.esi);
        let r = frame(
            "30.300981 CANFD   3 Tx     50005x                                0 1 5 0 140000 73",
        );
        assert!(r.frame.remote && r.frame.fd);
        assert_eq!(r.dlc, 5);
    }

    #[test]
    fn header_sets_base_and_relative_times() {
        let mut st = AscState::default();
        assert_eq!(
            parse_line(b"base dec  timestamps relative", &mut st),
            Ok(AscLine::Meta)
        );
        assert_eq!((st.base, st.relative), (10, true));
        let AscLine::Frame(a) = parse_line(b"0.5 1 100 Rx d 2 10 255", &mut st).unwrap() else {
            panic!()
        };
        assert_eq!((a.frame.id, a.frame.payload()), (100, &[10u8, 255][..]));
        let AscLine::Frame(b) = parse_line(b"0.25 1 100 Rx d 0", &mut st).unwrap() else {
            panic!()
        };
        assert_eq!((a.frame.t_ns, b.frame.t_ns), (500_000_000, 750_000_000));
    }

    #[test]
    fn other_events_are_skipped_and_garbage_rejected() {
        let mut st = AscState::default();
        for skipped in [
            "1.015991 1  Statistic: D 0 R 0 XD 0 XR 0 E 0 O 0 B 0.00%",
            "0.015991 CAN 1 Status:chip status error passive - TxErr: 132 RxErr: 0",
            "3.297743 1  J1939TP FEE3p        6    0  0   -   Rx   d 23 A0",
            "0.000000 Start of measurement",
        ] {
            assert_eq!(
                parse_line(skipped.as_bytes(), &mut st),
                Ok(AscLine::Skipped),
                "{skipped}"
            );
        }
        for bad in [
            "garbage",
            "1.0 1 800 Rx d 1 00",
            "1.0 1 123 Rx d 2 00 GG",
            "1.0 1 123 Rx d 1 100",
            "1.0 CANFD 1 Rx 123 1 0 8 99 00",
            "1.0 CANFD 1 Rx",
            "99999999999999999.0 1 123 Rx d 0",
        ] {
            assert!(parse_line(bad.as_bytes(), &mut st).is_err(), "{bad}");
        }
    }

    #[test]
    fn reader_counts() {
        let log = "date Sam Sep 30 15:06:13.191 2017\nbase hex  timestamps absolute\n\
                   1.0 1 123 Rx d 1 01\nnot asc\n1.5 1 Statistic: x\n2.0 1 124 Rx d 1 02\n";
        let mut r = AscReader::new(log.as_bytes());
        let mut ids = Vec::new();
        while let Some(f) = r.next_frame().unwrap() {
            ids.push(f.frame.id);
        }
        assert_eq!(ids, vec![0x123, 0x124]);
        let rep = &r.rejections().report;
        assert_eq!((rep.read, rep.rejected, r.rejections().skipped), (3, 1, 1));
        assert_eq!(rep.first_rejected.as_ref().unwrap().location, "line 4");
    }
}
