//! Vector BLF (binary logging format) files, read as python-can's
//! `can/io/blf.py` reads them.
//!
//! Owns the binary layout: the `LOGG` file header (its start time, a UTC
//! SYSTEMTIME), top-level `LOBJ` objects of which only LOG_CONTAINERs
//! (stored or zlib-compressed) are opened, and inside them CAN_MESSAGE,
//! CAN_MESSAGE2, CAN_FD_MESSAGE, CAN_FD_MESSAGE_64 and CAN_ERROR_EXT
//! objects; every other object type is skipped and counted. A frame's time
//! is the header's start time plus the object's time stamp, in 10 us steps
//! when the object header's flags are 1, else in ns. An object may
//! continue in the next container (python-can's tail). Streaming with
//! bounded memory: one container (at most [`MAX_OBJECT`] bytes, inflated
//! to at most [`MAX_INFLATED`]) at a time, never the whole file. Where
//! python-can would raise (a missing `LOBJ`, a broken zlib stream, an
//! impossible length), the object is rejected with its byte offset and the
//! reader resynchronises on the next `LOBJ`. It must not open files.

use std::io::{self, BufRead, Read};

use super::console::days_from_civil;
use super::{CanLogFormat, LogFrame, Rejections, dlc_to_len};
use crate::acquire::can::frame::{CAN_EFF_MASK, CAN_SFF_MASK, CanFrame};

/// The largest top-level object read (python-can writes 128 KiB
/// containers, CANoe similar).
pub const MAX_OBJECT: usize = 16 << 20;
/// The most a container may inflate to.
pub const MAX_INFLATED: usize = 64 << 20;

const FILE_HEADER_LEN: usize = 72;
const OBJ_BASE_LEN: usize = 16;
const LOBJ: &[u8; 4] = b"LOBJ";

const CAN_MESSAGE: u32 = 1;
const LOG_CONTAINER: u32 = 10;
const CAN_ERROR_EXT: u32 = 73;
const CAN_MESSAGE2: u32 = 86;
const CAN_FD_MESSAGE: u32 = 100;
const CAN_FD_MESSAGE_64: u32 = 101;

const CAN_MSG_EXT: u32 = 0x8000_0000;
const REMOTE_FLAG: u8 = 0x80;

fn u16_at(d: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_le_bytes(d.get(at..at + 2)?.try_into().ok()?))
}

fn u32_at(d: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(d.get(at..at + 4)?.try_into().ok()?))
}

fn u64_at(d: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(d.get(at..at + 8)?.try_into().ok()?))
}

/// A SYSTEMTIME (year, month, weekday, day, hour, minute, second, ms) as
/// UTC ns since the epoch; 0 when it is not a valid date (python-can's
/// `systemtime_to_timestamp`).
pub fn systemtime_ns(st: [u16; 8]) -> i64 {
    let [y, mo, _, d, h, mi, s, ms] = st.map(i64::from);
    let days_in = |m: i64| match m {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        _ if (y % 4 == 0 && y % 100 != 0) || y % 400 == 0 => 29,
        _ => 28,
    };
    let valid = (1..=9999).contains(&y)
        && (1..=12).contains(&mo)
        && d >= 1
        && d <= days_in(mo)
        && h < 24
        && mi < 60
        && s < 60
        && ms < 1000;
    if !valid {
        return 0;
    }
    let secs = days_from_civil(y, mo, d) * 86_400 + h * 3600 + mi * 60 + s;
    secs * 1_000_000_000 + ms * 1_000_000
}

/// One object inside a container, as read.
#[derive(Debug, PartialEq)]
enum Object {
    Frame(LogFrame),
    Skipped,
    Bad(&'static str),
}

/// Reads one inner object of `obj_type` whose body starts at `pos` of
/// `data` (python-can reads past the object's end when it is short: so
/// does this). `None` when `data` ends first.
fn inner_object(
    data: &[u8],
    pos: usize,
    obj_type: u32,
    header_size: u16,
    obj_size: u32,
    t_ns: i64,
) -> Option<Object> {
    let frame = |id: u32, channel: i32, f: CanFrame, dlc: u8| {
        let ext = id & CAN_MSG_EXT != 0;
        let id = id & CAN_EFF_MASK;
        if !ext && id > CAN_SFF_MASK && !f.error {
            return Object::Bad("standard id above 0x7FF");
        }
        let frame = CanFrame {
            t_ns,
            id,
            extended: ext,
            ..f
        };
        Object::Frame(LogFrame {
            frame,
            channel: Some(channel),
            dlc,
        })
    };
    match obj_type {
        CAN_MESSAGE | CAN_MESSAGE2 => {
            let d = data.get(pos..pos + 16)?;
            let (channel, flags, dlc) = (u16_at(d, 0)?, d[2], d[3]);
            let id = u32_at(d, 4)?;
            let mut f = CanFrame {
                remote: flags & REMOTE_FLAG != 0,
                ..CanFrame::default()
            };
            let n = usize::from(dlc.min(8));
            f.data[..n].copy_from_slice(&d[8..8 + n]);
            f.len = if f.remote { dlc } else { n as u8 };
            Some(frame(id, i32::from(channel) - 1, f, dlc))
        }
        CAN_ERROR_EXT => {
            let d = data.get(pos..pos + 32)?;
            let (channel, dlc, id) = (u16_at(d, 0)?, d[10], u32_at(d, 16)?);
            let mut f = CanFrame {
                error: true,
                ..CanFrame::default()
            };
            let n = usize::from(dlc.min(8));
            f.data[..n].copy_from_slice(&d[24..24 + n]);
            f.len = n as u8;
            Some(frame(id, i32::from(channel) - 1, f, dlc))
        }
        CAN_FD_MESSAGE => {
            let d = data.get(pos..pos + 84)?;
            let (channel, flags, dlc, id) = (u16_at(d, 0)?, d[2], d[3], u32_at(d, 4)?);
            let (fd_flags, valid) = (d[14], d[15]);
            if valid > 64 {
                return Some(Object::Bad("more than 64 valid data bytes"));
            }
            let fd = fd_flags & 0x1 != 0;
            if !fd && valid > 8 {
                return Some(Object::Bad("more than 8 data bytes in a classic frame"));
            }
            let mut f = CanFrame {
                fd,
                brs: fd_flags & 0x2 != 0,
                esi: fd_flags & 0x4 != 0,
                remote: flags & REMOTE_FLAG != 0,
                ..CanFrame::default()
            };
            let n = usize::from(valid);
            f.data[..n].copy_from_slice(&d[20..20 + n]);
            f.len = n as u8;
            Some(frame(id, i32::from(channel) - 1, f, dlc_to_len(dlc)))
        }
        CAN_FD_MESSAGE_64 => {
            let d = data.get(pos..pos + 40)?;
            let (channel, dlc, valid) = (d[0], d[1], d[2]);
            let id = u32_at(d, 4)?;
            let fd_flags = u32_at(d, 12)?;
            let ext_data_offset = d[35];
            if valid > 64 {
                return Some(Object::Bad("more than 64 valid data bytes"));
            }
            let fd = fd_flags & 0x1000 != 0;
            if !fd && valid > 8 {
                return Some(Object::Bad("more than 8 data bytes in a classic frame"));
            }
            // python-can (issue 1905): the data field may be shorter than
            // the valid length; the rest reads as zeros.
            let end = if ext_data_offset != 0 {
                i64::from(ext_data_offset)
            } else {
                i64::from(obj_size)
            };
            let field = (end - i64::from(header_size) - 40).clamp(0, i64::from(valid)) as usize;
            let start = pos + 40;
            let avail = data.len().saturating_sub(start).min(field);
            let mut f = CanFrame {
                fd,
                brs: fd_flags & 0x2000 != 0,
                esi: fd_flags & 0x4000 != 0,
                remote: fd_flags & 0x0010 != 0,
                ..CanFrame::default()
            };
            if avail > 0 {
                f.data[..avail].copy_from_slice(&data[start..start + avail]);
            }
            f.len = valid;
            Some(frame(id, i32::from(channel) - 1, f, dlc_to_len(dlc)))
        }
        _ => Some(Object::Skipped),
    }
}

/// What the inner parser found at the front of the buffer.
enum Step {
    /// An object ending at the given position.
    Object(Object, usize),
    /// The buffer ends inside the next object: read the next container.
    NeedMore,
    /// No `LOBJ` where one must be; resynchronise at the given position.
    Lost(usize),
}

/// python-can's `_parse_data` for one object at `pos`.
fn next_inner(data: &[u8], pos: usize, start_ns: i64) -> Step {
    let window = &data[pos..data.len().min(pos + 8)];
    let Some(k) = window.windows(4).position(|w| w == LOBJ) else {
        if pos + 8 > data.len() {
            return Step::NeedMore;
        }
        let skip = data[pos..].windows(4).position(|w| w == LOBJ);
        return Step::Lost(skip.map_or(data.len().saturating_sub(3), |s| pos + s));
    };
    let at = pos + k;
    let (Some(header_size), Some(version), Some(obj_size), Some(obj_type)) = (
        u16_at(data, at + 4),
        u16_at(data, at + 6),
        u32_at(data, at + 8),
        u32_at(data, at + 12),
    ) else {
        return Step::NeedMore;
    };
    if (obj_size as usize) < OBJ_BASE_LEN || obj_size as usize > MAX_OBJECT {
        return Step::Object(Object::Bad("impossible object size"), at + 4);
    }
    let next = at + obj_size as usize;
    if next > data.len() {
        return Step::NeedMore;
    }
    let body = at + OBJ_BASE_LEN;
    let (flags, stamp, body) = match version {
        1 => match (u32_at(data, body), u64_at(data, body + 8)) {
            (Some(f), Some(t)) => (f, t, body + 16),
            _ => return Step::NeedMore,
        },
        2 => match (u32_at(data, body), u64_at(data, body + 8)) {
            (Some(f), Some(t)) if data.len() >= body + 24 => (f, t, body + 24),
            _ => return Step::NeedMore,
        },
        _ => return Step::Object(Object::Bad("unknown object header version"), next),
    };
    let offset = if flags == 1 {
        i64::try_from(stamp)
            .ok()
            .and_then(|t| t.checked_mul(10_000))
    } else {
        i64::try_from(stamp).ok()
    };
    let Some(t_ns) = offset.and_then(|o| o.checked_add(start_ns)) else {
        return Step::Object(Object::Bad("time stamp out of range"), next);
    };
    match inner_object(data, body, obj_type, header_size, obj_size, t_ns) {
        Some(obj) => Step::Object(obj, next),
        None => Step::NeedMore,
    }
}

/// Reads frames from a BLF file, one container at a time.
pub struct BlfReader<R> {
    input: R,
    started: bool,
    done: bool,
    start_ns: i64,
    /// Bytes of the file consumed so far.
    offset: u64,
    /// File offset of the container whose data is in `data`.
    container_at: u64,
    /// Inflated container data not yet parsed (python-can's tail first).
    data: Vec<u8>,
    pos: usize,
    object: Vec<u8>,
    rejections: Rejections,
}

impl<R: BufRead> BlfReader<R> {
    pub fn new(input: R) -> Self {
        BlfReader {
            input,
            started: false,
            done: false,
            start_ns: 0,
            offset: 0,
            container_at: 0,
            data: Vec::new(),
            pos: 0,
            object: Vec::new(),
            rejections: Rejections::new(CanLogFormat::Blf),
        }
    }

    /// The file header's start time, ns since the epoch (0 before the
    /// first frame is read or when the header has none).
    pub fn start_ns(&self) -> i64 {
        self.start_ns
    }

    pub(crate) fn rejections(&self) -> &Rejections {
        &self.rejections
    }

    pub(crate) fn rejections_mut(&mut self) -> &mut Rejections {
        &mut self.rejections
    }

    /// The next frame; `Ok(None)` at the end. Only I/O errors are returned.
    pub fn next_frame(&mut self) -> io::Result<Option<LogFrame>> {
        if !self.started {
            self.started = true;
            if !self.header()? {
                self.done = true;
            }
        }
        loop {
            match next_inner(&self.data, self.pos, self.start_ns) {
                Step::Object(obj, next) => {
                    let at = self.pos;
                    self.pos = next;
                    match obj {
                        Object::Frame(f) => {
                            self.rejections.report.read += 1;
                            return Ok(Some(f));
                        }
                        Object::Skipped => self.rejections.skipped += 1,
                        Object::Bad(reason) => {
                            self.rejections.report.read += 1;
                            self.reject_inner(at, reason);
                        }
                    }
                }
                Step::Lost(resume) => {
                    let at = self.pos;
                    self.rejections.report.read += 1;
                    self.reject_inner(at, "no LOBJ signature where an object must start");
                    self.pos = resume;
                }
                Step::NeedMore => {
                    if self.done || !self.next_container()? {
                        self.done = true;
                        self.finish_tail();
                        return Ok(None);
                    }
                }
            }
        }
    }

    fn reject_inner(&mut self, at: usize, reason: &str) {
        let end = self.data.len().min(at + 16);
        let text = self.data.get(at..end).unwrap_or(&[]).to_vec();
        let location = format!("container at byte {}, offset {at}", self.container_at);
        self.rejections.reject(location, &text, reason);
    }

    /// At the end: a tail that is more than padding is a cut object.
    fn finish_tail(&mut self) {
        let tail = &self.data[self.pos.min(self.data.len())..];
        if tail.windows(4).any(|w| w == LOBJ) {
            self.rejections.report.read += 1;
            let at = self.pos;
            self.reject_inner(at, "object cut short at the end of the file");
        }
        self.data.clear();
        self.pos = 0;
    }

    /// Reads `n` bytes into `self.object`; false when the input ends first.
    fn read_exact_into(&mut self, n: usize) -> io::Result<bool> {
        self.object.clear();
        let got = (&mut self.input)
            .take(n as u64)
            .read_to_end(&mut self.object)?;
        self.offset += got as u64;
        Ok(got == n)
    }

    fn header(&mut self) -> io::Result<bool> {
        if !self.read_exact_into(FILE_HEADER_LEN)? || &self.object[..4] != b"LOGG" {
            let text = self.object.clone();
            self.rejections.report.read += 1;
            self.rejections
                .reject("byte 0".into(), &text, "not a BLF file (no LOGG header)");
            return Ok(false);
        }
        let header_size = u32_at(&self.object, 4).unwrap_or(0) as usize;
        let mut st = [0u16; 8];
        for (k, v) in st.iter_mut().enumerate() {
            *v = u16_at(&self.object, 40 + 2 * k).unwrap_or(0);
        }
        self.start_ns = systemtime_ns(st);
        if header_size > MAX_OBJECT {
            let text = self.object[..8].to_vec();
            self.rejections.report.read += 1;
            self.rejections
                .reject("byte 4".into(), &text, "impossible file header size");
            return Ok(false);
        }
        let rest = header_size.saturating_sub(FILE_HEADER_LEN);
        self.read_exact_into(rest)
    }

    /// Reads top-level objects up to the next LOG_CONTAINER and appends
    /// its data to the unparsed tail; false at the end of the input.
    fn next_container(&mut self) -> io::Result<bool> {
        loop {
            let at = self.offset;
            let Some((obj_size, obj_type)) = self.object_header()? else {
                return Ok(false);
            };
            let body = obj_size - OBJ_BASE_LEN;
            if !self.read_exact_into(body)? {
                self.rejections.report.read += 1;
                let text = self.object[..self.object.len().min(16)].to_vec();
                self.rejections.reject(
                    format!("byte {at}"),
                    &text,
                    "object cut short at the end of the file",
                );
                return Ok(false);
            }
            // python-can reads `obj_size % 4` padding bytes after each.
            let pad = obj_size % 4;
            let padded = io::copy(&mut (&mut self.input).take(pad as u64), &mut io::sink())?;
            self.offset += padded;
            if obj_type != LOG_CONTAINER {
                self.rejections.skipped += 1;
                continue;
            }
            if self.open_container(at) {
                return Ok(true);
            }
        }
    }

    /// The base header of the next top-level object, resynchronising on
    /// `LOBJ` after garbage; `None` at the end.
    fn object_header(&mut self) -> io::Result<Option<(usize, u32)>> {
        loop {
            let at = self.offset;
            if !self.read_exact_into(4)? {
                if !self.object.is_empty() && !self.object.iter().all(|&b| b == 0) {
                    let text = self.object.clone();
                    self.rejections.report.read += 1;
                    self.rejections
                        .reject(format!("byte {at}"), &text, "trailing bytes");
                }
                return Ok(None);
            }
            if self.object != LOBJ {
                let text = self.object.clone();
                self.rejections.report.read += 1;
                self.rejections
                    .reject(format!("byte {at}"), &text, "no LOBJ signature");
                let mut window: [u8; 4] = text.try_into().unwrap_or([0; 4]);
                if !self.scan_to_lobj(&mut window)? {
                    return Ok(None);
                }
            }
            let at = self.offset - 4;
            if !self.read_exact_into(OBJ_BASE_LEN - 4)? {
                return Ok(None);
            }
            let obj_size = u32_at(&self.object, 4).unwrap_or(0) as usize;
            let obj_type = u32_at(&self.object, 8).unwrap_or(0);
            if !(OBJ_BASE_LEN..=MAX_OBJECT).contains(&obj_size) {
                let text = self.object.clone();
                self.rejections.report.read += 1;
                self.rejections
                    .reject(format!("byte {at}"), &text, "impossible object size");
                continue;
            }
            return Ok(Some((obj_size, obj_type)));
        }
    }

    /// Slides `window` over the input until it reads `LOBJ`; false at the
    /// end of the input.
    fn scan_to_lobj(&mut self, window: &mut [u8; 4]) -> io::Result<bool> {
        loop {
            let buf = match self.input.fill_buf() {
                Ok(b) => b,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            };
            if buf.is_empty() {
                return Ok(false);
            }
            let mut used = 0;
            let mut found = false;
            for &b in buf {
                used += 1;
                window.copy_within(1.., 0);
                window[3] = b;
                if window == LOBJ {
                    found = true;
                    break;
                }
            }
            self.input.consume(used);
            self.offset += used as u64;
            if found {
                return Ok(true);
            }
        }
    }

    /// Appends a container's data (in `self.object`) to the tail; false
    /// when it cannot be opened (rejected).
    fn open_container(&mut self, at: u64) -> bool {
        self.data.drain(..self.pos.min(self.data.len()));
        self.pos = 0;
        self.container_at = at;
        let method = u16_at(&self.object, 0);
        let body = self.object.get(16..).unwrap_or(&[]);
        let fail = match method {
            Some(0) => {
                self.data.extend_from_slice(body);
                None
            }
            Some(2) => inflate(body, &mut self.data).err(),
            Some(_) => Some("unknown compression method"),
            None => Some("container too short"),
        };
        if let Some(reason) = fail {
            let text = self.object[..self.object.len().min(16)].to_vec();
            self.rejections.report.read += 1;
            self.rejections
                .reject(format!("byte {at} (container)"), &text, reason);
        }
        fail.is_none() || !self.data.is_empty()
    }
}

/// Inflates a zlib stream onto `out`, at most [`MAX_INFLATED`] bytes; what
/// inflated before an error is kept (python-can's `decompressobj` keeps it
/// too).
fn inflate(input: &[u8], out: &mut Vec<u8>) -> Result<(), &'static str> {
    let before = out.len();
    let mut z = flate2::read::ZlibDecoder::new(input).take((MAX_INFLATED + 1) as u64);
    let result = z.read_to_end(out);
    if out.len() - before > MAX_INFLATED {
        out.truncate(before + MAX_INFLATED);
        return Err("container inflates to more than 64 MiB");
    }
    result.map(|_| ()).map_err(|_| "broken zlib stream")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn systemtime_is_utc() {
        // 2020-02-29 12:34:56.789
        let ns = systemtime_ns([2020, 2, 6, 29, 12, 34, 56, 789]);
        assert_eq!(ns, 1_582_979_696_789_000_000);
        assert_eq!(systemtime_ns([0; 8]), 0);
        assert_eq!(systemtime_ns([2021, 2, 0, 29, 0, 0, 0, 0]), 0);
    }

    fn object(obj_type: u32, flags: u32, stamp: u64, body: &[u8]) -> Vec<u8> {
        let size = (32 + body.len()) as u32;
        let mut o = Vec::new();
        o.extend_from_slice(LOBJ);
        o.extend_from_slice(&32u16.to_le_bytes());
        o.extend_from_slice(&1u16.to_le_bytes());
        o.extend_from_slice(&size.to_le_bytes());
        o.extend_from_slice(&obj_type.to_le_bytes());
        o.extend_from_slice(&flags.to_le_bytes());
        o.extend_from_slice(&[0; 4]);
        o.extend_from_slice(&stamp.to_le_bytes());
        o.extend_from_slice(body);
        while o.len() % 4 != 0 {
            o.push(0);
        }
        o
    }

    fn can_message(channel: u16, flags: u8, dlc: u8, id: u32, data: [u8; 8]) -> Vec<u8> {
        let mut b = Vec::new();
        b.extend_from_slice(&channel.to_le_bytes());
        b.extend_from_slice(&[flags, dlc]);
        b.extend_from_slice(&id.to_le_bytes());
        b.extend_from_slice(&data);
        b
    }

    pub(crate) fn file(inner: &[u8], compress: bool) -> Vec<u8> {
        let mut f = vec![0u8; 144];
        f[..4].copy_from_slice(b"LOGG");
        f[4..8].copy_from_slice(&144u32.to_le_bytes());
        for (k, v) in [2020u16, 1, 3, 1, 0, 0, 0, 0].iter().enumerate() {
            f[40 + 2 * k..42 + 2 * k].copy_from_slice(&v.to_le_bytes());
        }
        let payload = if compress {
            use std::io::Write;
            let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
            e.write_all(inner).unwrap();
            e.finish().unwrap()
        } else {
            inner.to_vec()
        };
        let mut c = Vec::new();
        c.extend_from_slice(&(if compress { 2u16 } else { 0 }).to_le_bytes());
        c.extend_from_slice(&[0; 6]);
        c.extend_from_slice(&(inner.len() as u32).to_le_bytes());
        c.extend_from_slice(&[0; 4]);
        c.extend_from_slice(&payload);
        let size = (16 + c.len()) as u32;
        f.extend_from_slice(LOBJ);
        f.extend_from_slice(&16u16.to_le_bytes());
        f.extend_from_slice(&1u16.to_le_bytes());
        f.extend_from_slice(&size.to_le_bytes());
        f.extend_from_slice(&LOG_CONTAINER.to_le_bytes());
        f.extend_from_slice(&c);
        f.extend(std::iter::repeat_n(0, size as usize % 4));
        f
    }

    pub(crate) fn sample_inner() -> Vec<u8> {
        let mut inner = object(
            1,
            1,
            100,
            &can_message(1, 0, 2, 0x123, [1, 2, 0, 0, 0, 0, 0, 0]),
        );
        inner.extend(object(
            1,
            2,
            5,
            &can_message(2, 0x80, 4, 0x8000_1234, [0; 8]),
        ));
        inner.extend(object(65, 2, 5, &[0; 8]));
        inner
    }

    #[test]
    fn messages_from_stored_and_compressed_containers() {
        for compress in [false, true] {
            let bytes = file(&sample_inner(), compress);
            let mut r = BlfReader::new(bytes.as_slice());
            let a = r.next_frame().unwrap().unwrap();
            let start = systemtime_ns([2020, 1, 3, 1, 0, 0, 0, 0]);
            assert_eq!(a.frame.t_ns, start + 1_000_000);
            assert_eq!(
                (a.frame.id, a.frame.payload(), a.channel),
                (0x123, &[1u8, 2][..], Some(0))
            );
            let b = r.next_frame().unwrap().unwrap();
            assert_eq!(b.frame.t_ns, start + 5);
            assert!(b.frame.remote && b.frame.extended && b.frame.id == 0x1234);
            assert_eq!((b.frame.len, b.channel), (4, Some(1)));
            assert!(r.next_frame().unwrap().is_none());
            assert_eq!(r.rejections().skipped, 1);
            assert_eq!(r.rejections().report.rejected, 0);
        }
    }

    #[test]
    fn garbage_is_rejected_with_offsets() {
        let mut bytes = file(&sample_inner(), true);
        bytes.splice(144..144, *b"junk");
        let mut r = BlfReader::new(bytes.as_slice());
        let mut n = 0;
        while r.next_frame().unwrap().is_some() {
            n += 1;
        }
        assert_eq!(n, 2);
        let rep = &r.rejections().report;
        assert_eq!(rep.rejected, 1);
        assert_eq!(rep.first_rejected.as_ref().unwrap().location, "byte 144");
        let mut r = BlfReader::new(
            &b"not a blf file at all, sorry........................................."[..],
        );
        assert!(r.next_frame().unwrap().is_none());
        assert_eq!(r.rejections().report.rejected, 1);
    }
}
