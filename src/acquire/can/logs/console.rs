//! candump's console output (`candump can0`, can-utils `lib.c`
//! `snprintf_long_canframe`), one frame a line:
//! ` (1436509052.249713)  vcan0  123   [8]  11 22 33 44 55 66 77 88`.
//!
//! Owns that grammar: an optional timestamp in parentheses (`-ta` epoch
//! seconds, `-td` / `-tz` relative seconds, kept as written, and `-tA`
//! `(YYYY-MM-DD HH:MM:SS.ffffff)`, read as UTC), the interface name, the
//! optional `-x` direction and flags (`TX B E`, `RX - -`), a 3-digit
//! standard or 8-digit extended (or error-frame) id, the length in
//! brackets (`[8]` classic, `[08]` two digits for CAN FD), and the data
//! bytes or `remote request`; anything after (the `-a` ASCII column, an
//! error frame's description) is ignored. A line without a timestamp gets
//! time 0. It must not open files or decode signals.

use super::{fields, hex_nibble, parse_fixed};
use crate::acquire::can::frame::{
    CAN_EFF_FLAG, CAN_ERR_FLAG, CAN_RTR_FLAG, CANFD_BRS, CANFD_ESI, CanFrame,
};

/// Days from 1970-01-01 to a proleptic Gregorian date (H. Hinnant).
pub(crate) fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

fn number(t: &[u8]) -> Option<i64> {
    if t.is_empty() || t.len() > 4 || !t.iter().all(u8::is_ascii_digit) {
        return None;
    }
    Some(t.iter().fold(0, |a, &d| a * 10 + i64::from(d - b'0')))
}

/// `YYYY-MM-DD` and `HH:MM:SS.ffffff` as UTC ns.
fn date_time_ns(date: &[u8], time: &[u8]) -> Option<i64> {
    let mut d = date.split(|&b| b == b'-').map(number);
    let (y, mo, day) = (d.next()??, d.next()??, d.next()??);
    let (hms, frac) = match time.iter().position(|&b| b == b'.') {
        Some(p) => (&time[..p], &time[p..]),
        None => (time, &b""[..]),
    };
    let mut t = hms.split(|&b| b == b':').map(number);
    let (h, mi, s) = (t.next()??, t.next()??, t.next()??);
    if !(1..=12).contains(&mo) || !(1..=31).contains(&day) || h > 23 || mi > 59 || s > 60 {
        return None;
    }
    let frac_ns = if frac.is_empty() {
        0
    } else {
        let mut f = b"0".to_vec();
        f.extend_from_slice(frac);
        parse_fixed(&f, 9)?
    };
    let secs = days_from_civil(y, mo, day) * 86_400 + h * 3600 + mi * 60 + s;
    Some(secs * 1_000_000_000 + frac_ns)
}

/// Reads one console line; `Ok(None)` for a blank line.
pub fn parse_line(line: &[u8]) -> Result<Option<CanFrame>, &'static str> {
    let mut f = fields(line).peekable();
    let Some(first) = f.peek().copied() else {
        return Ok(None);
    };
    let mut t_ns = 0;
    if let Some(inner) = first.strip_prefix(b"(") {
        f.next();
        t_ns = match inner.strip_suffix(b")") {
            Some(secs) => parse_fixed(secs, 9).ok_or("timestamp is not a number")?,
            None => {
                let time = f.next().and_then(|t| t.strip_suffix(b")"));
                let time = time.ok_or("timestamp not closed")?;
                date_time_ns(inner, time).ok_or("timestamp is not a date and time")?
            }
        };
    }
    let _interface = f.next().ok_or("no interface name")?;
    let mut id_text = f.next().ok_or("no id")?;
    let mut fd_flags = 0u8;
    if id_text == b"TX" || id_text == b"RX" {
        let (b, e) = (f.next().ok_or("no flags")?, f.next().ok_or("no flags")?);
        if b == b"B" {
            fd_flags |= CANFD_BRS;
        }
        if e == b"E" {
            fd_flags |= CANFD_ESI;
        }
        id_text = f.next().ok_or("no id")?;
    }
    let raw = id_text
        .iter()
        .try_fold(0u32, |a, &b| Some(a << 4 | u32::from(hex_nibble(b)?)))
        .ok_or("id is not hex")?;
    let can_id = match id_text.len() {
        3 if raw <= 0x7FF => raw,
        8 if raw & CAN_ERR_FLAG != 0 => raw & (CAN_ERR_FLAG | 0x1FFF_FFFF),
        8 if raw <= 0x1FFF_FFFF => raw | CAN_EFF_FLAG,
        3 | 8 => return Err("id too large for its format"),
        _ => return Err("id is neither 3 nor 8 hex digits"),
    };
    let len_text = f.next().ok_or("no length")?;
    let digits = len_text
        .strip_prefix(b"[")
        .and_then(|l| l.strip_suffix(b"]"))
        .ok_or("length is not in brackets")?;
    let fd = digits.len() == 2;
    let len = number(digits).filter(|&n| n <= if fd { 64 } else { 8 });
    let len = len.ok_or("length out of range")? as usize;
    let mut data = [0u8; 64];
    let mut rest = f.peekable();
    if rest.peek() == Some(&&b"remote"[..]) {
        if fd {
            return Err("remote request in an FD frame");
        }
        let mut frame = CanFrame::from_can_id(t_ns, can_id | CAN_RTR_FLAG, &[], None)
            .ok_or("bad remote frame")?;
        frame.len = len as u8;
        return Ok(Some(frame));
    }
    for slot in data.iter_mut().take(len) {
        let b = rest.next().ok_or("fewer data bytes than the length")?;
        *slot = match b {
            [h, l] => hex_nibble(*h)
                .zip(hex_nibble(*l))
                .map(|(h, l)| h << 4 | l)
                .ok_or("data is not hex")?,
            _ => return Err("data byte is not two hex digits"),
        };
    }
    let flags = fd.then_some(fd_flags);
    CanFrame::from_can_id(t_ns, can_id, &data[..len], flags)
        .map(Some)
        .ok_or("bad frame")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(line: &str) -> CanFrame {
        parse_line(line.as_bytes()).unwrap().unwrap()
    }

    #[test]
    fn console_lines_with_timestamps() {
        let f = frame(" (1436509052.249713)  vcan0  123   [8]  11 22 33 44 55 66 77 88");
        assert_eq!(
            (f.t_ns, f.id, f.extended),
            (1_436_509_052_249_713_000, 0x123, false)
        );
        assert_eq!(
            f.payload(),
            &[0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88]
        );
        let g = frame("  can0  1F334455   [4]  01 02 03 04   '....'");
        assert_eq!((g.t_ns, g.id, g.extended, g.len), (0, 0x1F33_4455, true, 4));
        let d = frame(" (000.012345)  can0  7FF   [0] ");
        assert_eq!((d.t_ns, d.len), (12_345_000, 0));
        let a = frame(" (2015-07-10 06:17:32.249713)  can0  100   [1]  FF");
        assert_eq!(a.t_ns, 1_436_509_052_249_713_000);
    }

    #[test]
    fn remote_fd_error_and_extra_flags() {
        let r = frame("  vcan0  123   [4]  remote request");
        assert!(r.remote && r.len == 4);
        let fd = frame("  can1  TX B -  123  [12]  00 01 02 03 04 05 06 07 08 09 0A 0B");
        assert!(fd.fd && fd.brs && !fd.esi && fd.len == 12);
        let e = frame("  can0  20000080   [8]  00 00 00 00 00 00 00 00   ERRORFRAME");
        assert!(e.error && e.error_description() == "bus-error");
    }

    #[test]
    fn bad_console_lines() {
        for bad in [
            "  can0",
            "  can0  12   [1]  00",
            "  can0  800   [1]  00",
            "  can0  123   [9]  00",
            "  can0  123   8  00",
            "  can0  123   [2]  00",
            "  can0  123   [1]  0G",
            " (2015-13-10 06:17:32.249713)  can0  100   [1]  FF",
            " (12  can0  100   [1]  FF",
        ] {
            assert!(parse_line(bad.as_bytes()).is_err(), "{bad}");
        }
    }
}
