//! Recognising a file's format from its first bytes, for file sources
//! whose rig names no `format` (a candump log called `.txt` is common) and
//! for `rigscope convert`.
//!
//! Owns the signatures, tried in this order: BLF (`LOGG`), MCAP (its
//! magic), WAV (`RIFF....WAVE`), TRC (`;$FILEVERSION`, or `;` comments
//! before `N)` message lines), ASC (`date ...`, `base hex|dec`, `Begin
//! TriggerBlock` or ASC frame lines), python-can's CSV header, candump
//! (`-l` log lines `(t) if id#data` or console lines), and last plain CSV
//! (printable delimited text). Pure: it reads the bytes it is given
//! ([`HEAD_BYTES`] are enough) and never opens a file. It must not read
//! whole files or decide how a format is decoded.

use crate::acquire::can::candump;
use crate::acquire::can::logs::{asc, pycsv, trc};
use crate::rig::FileFormat;

/// Bytes of the file's start [`detect`] wants.
pub const HEAD_BYTES: usize = 8192;
/// Text lines sampled.
const SAMPLE_LINES: usize = 24;

/// The format recognised and the ones tried before it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Detection {
    pub format: FileFormat,
    /// Names of the formats tried first ("blf", "mcap", ...).
    pub tried: Vec<String>,
}

/// Nothing matched: every format tried.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("the content is none of the formats tried ({})", tried.join(", "))]
pub struct Unrecognised {
    pub tried: Vec<String>,
}

/// The first complete lines of `head` (the last one only when `head` is
/// the whole file, i.e. shorter than [`HEAD_BYTES`]), without blank ones.
fn sample_lines(head: &[u8]) -> Vec<&[u8]> {
    let mut lines: Vec<&[u8]> = head.split(|&b| b == b'\n').collect();
    if head.len() >= HEAD_BYTES && lines.len() > 1 {
        lines.pop();
    }
    lines
        .into_iter()
        .map(|l| l.trim_ascii())
        .filter(|l| !l.is_empty())
        .take(SAMPLE_LINES)
        .collect()
}

fn strip_bom(b: &[u8]) -> &[u8] {
    b.strip_prefix("\u{feff}".as_bytes()).unwrap_or(b)
}

fn starts_ci(line: &[u8], prefix: &[u8]) -> bool {
    line.len() >= prefix.len() && line[..prefix.len()].eq_ignore_ascii_case(prefix)
}

fn is_trc(lines: &[&[u8]]) -> bool {
    if lines
        .first()
        .is_some_and(|l| l.starts_with(b";$FILEVERSION"))
    {
        return true;
    }
    // 1.0 files: `;` comments, then `N)` message lines.
    let comments = lines.iter().take_while(|l| l.starts_with(b";")).count();
    comments > 0
        && lines.get(comments).is_some_and(|l| {
            let first = l.split(|b| b.is_ascii_whitespace()).next().unwrap_or(&[]);
            first.len() > 1
                && first.ends_with(b")")
                && first[..first.len() - 1].iter().all(u8::is_ascii_digit)
        })
        && {
            let mut st = trc::TrcState::default();
            lines.iter().all(|l| trc::parse_line(l, &mut st).is_ok())
        }
}

fn is_asc(lines: &[&[u8]]) -> bool {
    let header = lines.iter().any(|l| {
        starts_ci(l, b"date ")
            || starts_ci(l, b"base hex")
            || starts_ci(l, b"base dec")
            || starts_ci(l, b"begin triggerblock")
    });
    if header {
        return true;
    }
    // Header-less: every sampled line reads as ASC and at least one frame.
    let mut st = asc::AscState::default();
    let mut frames = 0;
    for l in lines {
        match asc::parse_line(l, &mut st) {
            Ok(asc::AscLine::Frame(_)) => frames += 1,
            Ok(_) => {}
            Err(_) => return false,
        }
    }
    frames > 0
}

fn is_candump(lines: &[&[u8]]) -> bool {
    let mut frames = 0;
    for l in lines {
        match candump::parse_any_line(l) {
            Ok(Some(_)) => frames += 1,
            Ok(None) => {}
            Err(_) => return false,
        }
    }
    frames > 0
}

/// Printable text whose first lines share a delimiter.
fn is_csv(lines: &[&[u8]]) -> bool {
    let printable = lines.iter().all(|l| {
        std::str::from_utf8(l).is_ok_and(|s| s.chars().all(|c| !c.is_control() || c == '\t'))
    });
    printable
        && !lines.is_empty()
        && [b',', b'\t', b';', b' ']
            .iter()
            .any(|d| lines.iter().all(|l| l.contains(d)))
}

/// Recognises the format of a file from its first bytes.
pub fn detect(head: &[u8]) -> Result<Detection, Unrecognised> {
    let head = strip_bom(head);
    let lines = sample_lines(head);
    type Check<'a> = Box<dyn Fn() -> bool + 'a>;
    let checks: [(FileFormat, Check<'_>); 8] = [
        (FileFormat::Blf, Box::new(|| head.starts_with(b"LOGG"))),
        (
            FileFormat::Mcap,
            Box::new(|| head.starts_with(b"\x89MCAP0\r\n")),
        ),
        (
            FileFormat::Wav,
            Box::new(|| head.len() >= 12 && &head[..4] == b"RIFF" && &head[8..12] == b"WAVE"),
        ),
        (FileFormat::Trc, Box::new(|| is_trc(&lines))),
        (FileFormat::Asc, Box::new(|| is_asc(&lines))),
        (
            FileFormat::PythonCanCsv,
            Box::new(|| lines.first() == Some(&pycsv::HEADER.as_bytes())),
        ),
        (FileFormat::Candump, Box::new(|| is_candump(&lines))),
        (FileFormat::Csv, Box::new(|| is_csv(&lines))),
    ];
    let mut tried = Vec::new();
    for (format, check) in checks {
        if check() {
            return Ok(Detection { format, tried });
        }
        tried.push(format.name().to_string());
    }
    Err(Unrecognised { tried })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn format(text: &[u8]) -> FileFormat {
        detect(text).unwrap().format
    }

    #[test]
    fn signatures() {
        assert_eq!(format(b"LOGG\x90\x00\x00\x00"), FileFormat::Blf);
        assert_eq!(format(b"\x89MCAP0\r\n\x01"), FileFormat::Mcap);
        assert_eq!(format(b"RIFF\x24\x00\x00\x00WAVEfmt "), FileFormat::Wav);
        assert_eq!(
            format(b";$FILEVERSION=1.1\n;$STARTTIME=0\n 1) 1.0 Rx 0100 1 00\n"),
            FileFormat::Trc
        );
        assert_eq!(
            format(b";###\n;  comment\n     1)     17535  00000100  8  00 00 00 00 00 00 00 00\n"),
            FileFormat::Trc
        );
        assert_eq!(
            format(b"date Sam Sep 30 15:06:13.191 2017\nbase hex  timestamps absolute\n"),
            FileFormat::Asc
        );
        assert_eq!(
            format(b"   0.019968 1  64  Rx   d 4 64 00 00 00\n"),
            FileFormat::Asc
        );
        let csv = format!("\u{feff}{}\n1.0,0x1,0,0,0,1,AQ==\n", pycsv::HEADER);
        assert_eq!(format(csv.as_bytes()), FileFormat::PythonCanCsv);
        assert_eq!(
            format(b"(1.0) vcan0 123#DEAD\n(2.0) vcan0 124#\n"),
            FileFormat::Candump
        );
        assert_eq!(
            format(b" (1436509052.249713)  vcan0  123   [2]  11 22\n"),
            FileFormat::Candump
        );
        assert_eq!(format(b"  can0  1F334455   [1]  01\n"), FileFormat::Candump);
        assert_eq!(format(b"time,a,b\n0.0,1,2\n"), FileFormat::Csv);
    }

    #[test]
    fn tried_lists_what_came_first() {
        let d = detect(b"(1.0) vcan0 123#DEAD\n").unwrap();
        assert_eq!(
            d.tried,
            ["blf", "mcap", "wav", "trc", "asc", "python-can-csv"]
        );
        let e = detect(b"\x00\x01\x02binary\x00").unwrap_err();
        assert_eq!(e.tried.len(), 8);
        assert!(e.to_string().contains("blf, mcap"));
        assert!(detect(b"").is_err());
    }

    #[test]
    fn a_cut_last_line_is_not_sampled() {
        let mut log = "(1.0) vcan0 123#DEAD\n"
            .repeat(HEAD_BYTES / 21 + 1)
            .into_bytes();
        log.truncate(HEAD_BYTES);
        assert_eq!(format(&log), FileFormat::Candump);
    }
}
