//! `fields = "all"` on a CSV file source: the channels a header names.
//! Given the first bytes of the file, every column with a number in one of
//! its first data lines becomes a channel (name from the header, quantity `signal`,
//! unit from a `name [unit]` or `name (unit)` header, else empty), except
//! the time column and the columns explicit `[[channel]]` tables read.
//! Pure: text in, channels out; the caller reads the bytes.

use super::lines::{choose_separator, for_each_field};
use crate::rig::{Channel, ChannelMapping, Delimiter, FieldRef, Origin};

/// How much of the file to hand [`header_channels`]: the header and the
/// first data line fit in it (lines are at most
/// [`MAX_LINE_BYTES`](super::lines::MAX_LINE_BYTES)).
pub const HEAD_BYTES: usize = 3 * super::lines::MAX_LINE_BYTES;

/// Data lines looked at to tell numeric columns from text ones.
const MAX_HEAD_LINES: usize = 100;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FieldsError {
    #[error(
        "{stream}: `fields = \"all\"` needs a header line naming the columns; the file is empty"
    )]
    Empty { stream: String },
    #[error(
        "{stream}: `fields = \"all\"` needs a header line naming the columns, but line {line} \
         is all numbers (\"{excerpt}\")"
    )]
    NoHeader {
        stream: String,
        line: usize,
        excerpt: String,
    },
    #[error("{stream}: line {line} (the header) is not UTF-8")]
    NotUtf8 { stream: String, line: usize },
}

/// A header field split into its name and unit: `accel_z [m/s^2]`,
/// `p (bar)` or a plain `temp`.
pub fn name_and_unit(field: &str) -> (String, String) {
    let f = field.trim();
    for (open, close) in [('[', ']'), ('(', ')')] {
        if let Some(body) = f.strip_suffix(close)
            && let Some(at) = body.rfind(open)
        {
            let name = body[..at].trim();
            if !name.is_empty() {
                return (name.to_string(), body[at + 1..].trim().to_string());
            }
        }
    }
    (f.to_string(), String::new())
}

/// The non-empty lines of `head` (BOM and `\r` removed), with their
/// 1-based numbers; a last line without its end is dropped when `head`
/// may have been cut (`cut`).
fn lines(head: &[u8], cut: bool) -> impl Iterator<Item = (usize, &[u8])> {
    let head = head.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(head);
    let ends_cleanly = head.ends_with(b"\n") || !cut;
    let n = head.split(|&b| b == b'\n').count();
    head.split(|&b| b == b'\n')
        .enumerate()
        .filter(move |(i, _)| ends_cleanly || i + 1 < n)
        .map(|(i, l)| (i + 1, l.strip_suffix(b"\r").unwrap_or(l)))
        .filter(|(_, l)| !l.iter().all(u8::is_ascii_whitespace))
}

/// The channels `fields = "all"` adds for a CSV whose first bytes are
/// `head` (`cut`: the file goes on past them). `explicit` are the rig's
/// channels of this source (they keep their fields); `taken` are every
/// channel name of the rig (a generated name that clashes becomes
/// `<source>.<name>`).
#[allow(clippy::too_many_arguments)]
pub fn header_channels(
    head: &[u8],
    cut: bool,
    stream: &str,
    delimiter: Delimiter,
    time_field: &FieldRef,
    explicit: &[Channel],
    taken: &[String],
    source: &str,
    origin: &Origin,
) -> Result<Vec<Channel>, FieldsError> {
    let mut it = lines(head, cut).take(MAX_HEAD_LINES);
    let Some((line, header)) = it.next() else {
        return Err(FieldsError::Empty {
            stream: stream.into(),
        });
    };
    let header = std::str::from_utf8(header).map_err(|_| FieldsError::NotUtf8 {
        stream: stream.into(),
        line,
    })?;
    let separator = choose_separator(delimiter, header);
    let mut names = Vec::new();
    for_each_field(header, separator, |_, f| names.push(f.trim().to_string()));
    if names.iter().all(|f| f.parse::<f64>().is_ok()) {
        return Err(FieldsError::NoHeader {
            stream: stream.into(),
            line,
            excerpt: crate::acquire::report::excerpt(header.as_bytes()),
        });
    }
    // Numeric: a number in any data line of the head (a first row may
    // have a gap, `***` or `NaN`); with no data line, every column.
    let mut data_lines = 0;
    let mut numeric = vec![false; names.len()];
    for (_, data) in it {
        let Ok(data) = std::str::from_utf8(data) else {
            continue;
        };
        data_lines += 1;
        for_each_field(data, separator, |i, f| {
            if let Some(n) = numeric.get_mut(i) {
                *n |= f.trim().parse::<f64>().is_ok();
            }
        });
    }
    if data_lines == 0 {
        numeric.fill(true);
    }
    let index_of = |f: &FieldRef| match f {
        FieldRef::Index(i) => Some(*i),
        FieldRef::Name(n) => names.iter().position(|h| h == n),
    };
    let time = index_of(time_field);
    let claimed: Vec<usize> = explicit
        .iter()
        .filter_map(|c| c.mapping.field.as_ref().and_then(index_of))
        .collect();
    let mut used: Vec<String> = taken.to_vec();
    let mut out = Vec::new();
    for (i, field) in names.iter().enumerate() {
        if !numeric[i] || time == Some(i) || claimed.contains(&i) {
            continue;
        }
        let (mut name, unit) = name_and_unit(field);
        if name.is_empty() {
            name = format!("field{i}");
        }
        if used.contains(&name) {
            name = format!("{source}.{name}");
        }
        if used.contains(&name) {
            name = format!("{name}#{i}");
        }
        used.push(name.clone());
        out.push(channel(name, unit, i, field, source, origin));
    }
    Ok(out)
}

fn channel(
    name: String,
    unit: String,
    index: usize,
    field: &str,
    source: &str,
    origin: &Origin,
) -> Channel {
    Channel {
        name,
        quantity: "signal".into(),
        unit,
        scale: 1.0,
        offset: 0.0,
        harvester: 0,
        description: format!("column {index} (\"{field}\"), from `fields = \"all\"`"),
        source: Some(source.to_string()),
        noise_rms: 0.0,
        resolution: 0.0,
        mapping: ChannelMapping {
            field: Some(FieldRef::Index(index)),
            ..Default::default()
        },
        origin: origin.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn origin() -> Origin {
        Origin::Override {
            argument: "t".into(),
        }
    }

    fn explicit(name: &str, field: FieldRef) -> Channel {
        let mut c = channel(name.into(), "V".into(), 0, "", "csv", &origin());
        c.mapping.field = Some(field);
        c.quantity = "voltage".into();
        c
    }

    #[test]
    fn units_come_from_brackets_or_parentheses() {
        assert_eq!(name_and_unit(" a [m/s^2] "), ("a".into(), "m/s^2".into()));
        assert_eq!(name_and_unit("p (bar)"), ("p".into(), "bar".into()));
        assert_eq!(name_and_unit("temp"), ("temp".into(), String::new()));
        assert_eq!(name_and_unit("[V]"), ("[V]".into(), String::new()));
    }

    #[test]
    fn every_numeric_column_but_time_and_explicit_ones() {
        let head = b"\xEF\xBB\xBFtime,a [V],label,b (m),c\r\n0.0,1,x,2,3\r\n0.1,1,";
        let chans = header_channels(
            head,
            true,
            "d.csv",
            Delimiter::Auto,
            &FieldRef::Index(0),
            &[explicit("mine", FieldRef::Name("c".into()))],
            &["a".to_string()],
            "csv",
            &origin(),
        )
        .unwrap();
        let got: Vec<_> = chans
            .iter()
            .map(|c| (c.name.as_str(), c.unit.as_str(), c.mapping.field.clone()))
            .collect();
        assert_eq!(
            got,
            [
                ("csv.a", "V", Some(FieldRef::Index(1))),
                ("b", "m", Some(FieldRef::Index(3)))
            ]
        );
        assert!(chans.iter().all(|c| c.quantity == "signal"));
    }

    #[test]
    fn a_file_without_header_is_an_error_naming_it() {
        let e = header_channels(
            b"0.0,1,2\n",
            false,
            "d.csv",
            Delimiter::Auto,
            &FieldRef::Index(0),
            &[],
            &[],
            "csv",
            &origin(),
        )
        .unwrap_err();
        assert!(e.to_string().starts_with("d.csv: "), "{e}");
        assert!(e.to_string().contains("line 1"), "{e}");
    }
}
