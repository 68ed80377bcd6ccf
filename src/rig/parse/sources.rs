//! `[source]` / `[[source]]` tables: where samples come from (a serial
//! port, a CAN interface, a file, the simulator), as typed
//! [`SourceSpec`]s. Part of the schema; reads through `Reader`.
//!
//! Paths (`path`, `dbc`) are resolved here against the rig file's
//! directory by joining, without normalising `..` (so that symlinked rig
//! directories keep meaning what they say) and without checking that the
//! file exists: opening it is the source's start-up job. A built-in rig
//! (origin `<built-in ...>`) resolves against the current directory. Keys
//! of another kind are errors that name the kind which takes them.

use super::RigError;
use super::reader::{MAX_EXACT_INTEGER, Reader, Rule};
use crate::rig::doc::Origin;
use crate::rig::{
    DbcSelect, Delimiter, FieldRef, FileFormat, Pacing, SourceKind, SourceSpec, TimeUnit,
};
use crate::simulation;
use std::path::{Path, PathBuf};

const SERIAL: &[&str] = &[
    "kind",
    "name",
    "port",
    "baud",
    "delimiter",
    "header",
    "time_field",
    "time_unit",
];
const CAN: &[&str] = &[
    "kind",
    "name",
    "interface",
    "dbc",
    "fd",
    "signals",
    "messages",
];
const FILE: &[&str] = &[
    "kind",
    "name",
    "path",
    "format",
    "pacing",
    "delimiter",
    "time_field",
    "time_unit",
    "dbc",
    "fields",
    "signals",
    "messages",
];
const SIM: &[&str] = &["kind", "name", "excitation", "rate_hz", "seed", "pacing"];
/// Every key a source accepts for some kind (see `union_is_complete`).
pub(super) const ANY_SOURCE: &[&str] = &[
    "kind",
    "name",
    "port",
    "baud",
    "delimiter",
    "header",
    "time_field",
    "time_unit",
    "interface",
    "dbc",
    "fd",
    "path",
    "format",
    "pacing",
    "excitation",
    "rate_hz",
    "seed",
    "fields",
    "signals",
    "messages",
];

/// The file keys per format: CSV reads fields and times, candump decodes
/// with a DBC, WAV and MCAP carry their own layout.
const FILE_CSV: &[&str] = &[
    "kind",
    "name",
    "path",
    "format",
    "pacing",
    "delimiter",
    "time_field",
    "time_unit",
    "fields",
];
const FILE_CANDUMP: &[&str] = &[
    "kind", "name", "path", "format", "pacing", "dbc", "signals", "messages",
];
const FILE_OTHER: &[&str] = &["kind", "name", "path", "format", "pacing"];

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Serial,
    Can,
    File,
    Sim,
}

const KIND_NAMES: &[&str] = &["serial", "can", "file", "sim"];
const KINDS: &[Kind] = &[Kind::Serial, Kind::Can, Kind::File, Kind::Sim];

const FORMAT_NAMES: &[&str] = &[
    "csv",
    "wav",
    "candump",
    "mcap",
    "asc",
    "blf",
    "trc",
    "python-can-csv",
];
const FORMATS: &[FileFormat] = &[
    FileFormat::Csv,
    FileFormat::Wav,
    FileFormat::Candump,
    FileFormat::Mcap,
    FileFormat::Asc,
    FileFormat::Blf,
    FileFormat::Trc,
    FileFormat::PythonCanCsv,
];
const PACING_NAMES: &[&str] = &["realtime", "max"];
const PACINGS: &[Pacing] = &[Pacing::Realtime, Pacing::Max];
const DELIMITER_NAMES: &[&str] = &["comma", "tab", "whitespace", "auto"];
const DELIMITERS: &[Delimiter] = &[
    Delimiter::Comma,
    Delimiter::Tab,
    Delimiter::Whitespace,
    Delimiter::Auto,
];
const TIME_UNIT_NAMES: &[&str] = &["s", "ms", "us", "ns"];
const TIME_UNITS: &[TimeUnit] = &[TimeUnit::S, TimeUnit::Ms, TimeUnit::Us, TimeUnit::Ns];
const FIELDS_NAMES: &[&str] = &["all"];
const FIELDS: &[bool] = &[true];

const RATE: Rule = Rule::within(
    "a sample rate",
    (simulation::MIN_RATE_HZ, simulation::MAX_RATE_HZ),
    "Hz",
    "below 1 Hz the suspension's modes are not sampled; above 1 MHz is faster than any bench acquisition",
);
const DEFAULT_BAUD: u64 = 115_200;
/// A sanity bound: no UART a rig uses runs faster.
const MAX_BAUD: u64 = 4_000_000;

/// Every source table in file order; `file` is the rig's origin, whose
/// directory relative paths are resolved against.
pub(super) fn read(tables: Vec<Reader<'_>>, file: &str) -> Result<Vec<SourceSpec>, RigError> {
    let base = base_dir(file);
    let mut sources: Vec<SourceSpec> = Vec::with_capacity(tables.len());
    // (dotted key of the name, where it came from) per source, for duplicates.
    let mut named: Vec<(String, Origin)> = Vec::with_capacity(tables.len());
    for mut table in tables {
        let position = table
            .origin()
            .cloned()
            .expect("a source table has a header");
        let kind = table.choice("kind", KIND_NAMES, KINDS)?;
        let choices = [
            ("serial", SERIAL),
            ("can", CAN),
            ("file", FILE),
            ("sim", SIM),
        ];
        table.only(keys(kind), "kind", &choices)?;
        let name = match table.word("name")? {
            Some((name, origin)) => (name.to_string(), origin.clone()),
            None => (default_name(kind, &sources), position.clone()),
        };
        let (kind, pacing) = read_kind(&mut table, kind, &base)?;
        let key = table.dotted("name");
        table.finish()?;
        check_unique(&key, &name, &sources, &named)?;
        named.push((key, name.1));
        sources.push(SourceSpec {
            name: name.0,
            kind,
            pacing,
            origin: position,
        });
    }
    Ok(sources)
}

fn keys(kind: Kind) -> &'static [&'static str] {
    match kind {
        Kind::Serial => SERIAL,
        Kind::Can => CAN,
        Kind::File => FILE,
        Kind::Sim => SIM,
    }
}

/// The kind's word for the first source of a kind, then `serial2`,
/// `serial3`, ...
fn default_name(kind: Kind, earlier: &[SourceSpec]) -> String {
    let word = kind_name(kind);
    let same = earlier.iter().filter(|s| kind_of(&s.kind) == kind).count();
    match same {
        0 => word.to_string(),
        n => format!("{word}{}", n + 1),
    }
}

fn kind_name(kind: Kind) -> &'static str {
    KIND_NAMES[KINDS.iter().position(|k| *k == kind).expect("listed")]
}

fn kind_of(kind: &SourceKind) -> Kind {
    match kind {
        SourceKind::Serial { .. } => Kind::Serial,
        SourceKind::Can { .. } => Kind::Can,
        SourceKind::File { .. } => Kind::File,
        SourceKind::Sim { .. } => Kind::Sim,
    }
}

fn check_unique(
    key: &str,
    (name, origin): &(String, Origin),
    earlier: &[SourceSpec],
    named: &[(String, Origin)],
) -> Result<(), RigError> {
    let Some(index) = earlier.iter().position(|s| s.name == *name) else {
        return Ok(());
    };
    let (first_key, first_origin) = &named[index];
    Err(RigError::Duplicate {
        origin: origin.clone(),
        key: key.to_string(),
        name: name.clone(),
        first: Box::new((first_key.clone(), first_origin.clone())),
        what: "source",
    })
}

/// The directory relative paths start from: the rig file's, or the current
/// directory (empty) for a built-in rig.
fn base_dir(file: &str) -> PathBuf {
    if file.starts_with('<') {
        return PathBuf::new();
    }
    Path::new(file)
        .parent()
        .map_or_else(PathBuf::new, Path::to_path_buf)
}

fn read_kind(
    table: &mut Reader<'_>,
    kind: Kind,
    base: &Path,
) -> Result<(SourceKind, Pacing), RigError> {
    match kind {
        Kind::Serial => Ok((read_serial(table)?, Pacing::Realtime)),
        Kind::Can => {
            let can = SourceKind::Can {
                interface: table.required_word("interface")?.0.to_string(),
                dbc: path(table, "dbc", base)?,
                fd: table.boolean("fd")?.unwrap_or(false),
                dbc_select: dbc_select(table)?,
            };
            Ok((can, Pacing::Realtime))
        }
        Kind::File => {
            let file = read_file(table, base)?;
            Ok((file, pacing(table, Pacing::Max)?))
        }
        Kind::Sim => {
            let sim = SourceKind::Sim {
                excitation: table.required_word("excitation")?.0.to_string(),
                rate_hz: table.optional("rate_hz", RATE, 1000.0)?,
                seed: table
                    .integer("seed", "a seed", 0..=MAX_EXACT_INTEGER)?
                    .map_or(0, |(seed, _)| seed),
            };
            Ok((sim, pacing(table, Pacing::Realtime)?))
        }
    }
}

fn pacing(table: &mut Reader<'_>, default: Pacing) -> Result<Pacing, RigError> {
    Ok(table
        .choice_or("pacing", PACING_NAMES, PACINGS)?
        .unwrap_or(default))
}

fn read_serial(table: &mut Reader<'_>) -> Result<SourceKind, RigError> {
    let port = table.required_word("port")?.0.to_string();
    let baud = table.integer("baud", "a baud rate", 1..=MAX_BAUD)?;
    Ok(SourceKind::Serial {
        port,
        baud: baud.map_or(DEFAULT_BAUD, |(b, _)| b) as u32,
        delimiter: delimiter(table)?,
        header: table.boolean("header")?.unwrap_or(false),
        time_field: table.field("time_field")?,
        time_unit: time_unit(table)?,
    })
}

fn delimiter(table: &mut Reader<'_>) -> Result<Delimiter, RigError> {
    Ok(table
        .choice_or("delimiter", DELIMITER_NAMES, DELIMITERS)?
        .unwrap_or(Delimiter::Auto))
}

fn time_unit(table: &mut Reader<'_>) -> Result<TimeUnit, RigError> {
    Ok(table
        .choice_or("time_unit", TIME_UNIT_NAMES, TIME_UNITS)?
        .unwrap_or(TimeUnit::S))
}

fn read_file(table: &mut Reader<'_>, base: &Path) -> Result<SourceKind, RigError> {
    let (written, origin) = table.required_word("path")?;
    let _ = origin;
    let format = match table.choice_or("format", FORMAT_NAMES, FORMATS)? {
        Some(format) => format,
        // Neither a `format` nor an extension that names one: the file's
        // content decides when it is opened.
        None => format_of(written).unwrap_or(FileFormat::Auto),
    };
    let choices = [("csv", FILE_CSV), ("candump", FILE_CANDUMP)];
    let valid = match format {
        FileFormat::Csv => FILE_CSV,
        f if f.is_can_log() => FILE_CANDUMP,
        FileFormat::Auto => FILE,
        _ => FILE_OTHER,
    };
    table.only(valid, "format", &choices)?;
    let csv = matches!(format, FileFormat::Csv | FileFormat::Auto);
    let time_field = match csv {
        true => table.field("time_field")?,
        false => None,
    };
    Ok(SourceKind::File {
        path: base.join(written),
        format,
        delimiter: if csv {
            delimiter(table)?
        } else {
            Delimiter::Auto
        },
        time_field: time_field.unwrap_or(FieldRef::Index(0)),
        time_unit: if csv { time_unit(table)? } else { TimeUnit::S },
        dbc: match format {
            f if f.is_can_log() || f == FileFormat::Auto => path(table, "dbc", base)?,
            _ => None,
        },
        all_fields: match csv {
            true => table
                .choice_or("fields", FIELDS_NAMES, FIELDS)?
                .unwrap_or(false),
            false => false,
        },
        dbc_select: match format {
            f if f.is_can_log() || f == FileFormat::Auto => dbc_select(table)?,
            _ => DbcSelect::None,
        },
    })
}

const SIGNALS_NAMES: &[&str] = &["all"];

/// `signals = "all"` or `messages = ["ABS_1", "0x1A0"]` (not both); whether
/// the names are in the DBC is checked where the DBC is read.
fn dbc_select(table: &mut Reader<'_>) -> Result<DbcSelect, RigError> {
    let all = match table.string("signals")? {
        Some(("all", origin)) => Some(origin.clone()),
        Some((text, origin)) => {
            return Err(RigError::UnknownChoice {
                origin: origin.clone(),
                key: table.dotted("signals"),
                value: text.to_string(),
                suggestion: super::reader::nearest(text, SIGNALS_NAMES),
                accepted: SIGNALS_NAMES,
            });
        }
        None => None,
    };
    let messages = table.strings("messages")?;
    match (all, messages) {
        (Some(origin), Some((_, other))) => Err(RigError::Conflict {
            origin: other.clone(),
            key: table.dotted("messages"),
            other: table.dotted("signals"),
            other_origin: Box::new(origin),
            rule: "`signals = \"all\"` takes every message already; give one of them",
        }),
        (Some(origin), None) => Ok(DbcSelect::All { origin }),
        (None, Some((names, origin))) => Ok(DbcSelect::Messages {
            names,
            origin: origin.clone(),
        }),
        (None, None) => Ok(DbcSelect::None),
    }
}

/// The format an extension names (case-insensitive), if any.
fn format_of(path: &str) -> Option<FileFormat> {
    FileFormat::from_extension(Path::new(path).extension()?.to_str()?)
}

/// An optional path key, joined to `base` (an absolute path stays as is).
fn path(table: &mut Reader<'_>, key: &str, base: &Path) -> Result<Option<PathBuf>, RigError> {
    Ok(table.word(key)?.map(|(written, _)| base.join(written)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn union_is_complete() {
        for key in [SERIAL, CAN, FILE, SIM].iter().flat_map(|l| l.iter()) {
            assert!(ANY_SOURCE.contains(key), "{key} missing from ANY_SOURCE");
        }
        for key in ANY_SOURCE {
            let listed = [SERIAL, CAN, FILE, SIM].iter().any(|l| l.contains(key));
            assert!(listed, "{key} is in no kind");
        }
        for key in FILE_CSV.iter().chain(FILE_CANDUMP).chain(FILE_OTHER) {
            assert!(FILE.contains(key), "{key} not accepted by kind = file");
        }
        let mut sorted = ANY_SOURCE.to_vec();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), ANY_SOURCE.len());
    }

    #[test]
    fn base_dir_is_the_rig_files_directory() {
        assert_eq!(base_dir("/tmp/x/rigs/bench.toml"), Path::new("/tmp/x/rigs"));
        assert_eq!(base_dir("rigs/t.toml"), Path::new("rigs"));
        assert_eq!(base_dir("bench.toml"), Path::new(""));
        assert_eq!(base_dir("<built-in thesis-2dof-halbach>"), Path::new(""));
        let joined = base_dir("/tmp/x/rigs/bench.toml").join("../dbc/a.dbc");
        assert_eq!(joined, Path::new("/tmp/x/rigs/../dbc/a.dbc"));
    }

    #[test]
    fn formats_from_extensions() {
        assert_eq!(format_of("run.csv"), Some(FileFormat::Csv));
        assert_eq!(format_of("data/RUN.WAV"), Some(FileFormat::Wav));
        assert_eq!(format_of("can.log"), Some(FileFormat::Candump));
        assert_eq!(format_of("x.mcap"), Some(FileFormat::Mcap));
        assert_eq!(format_of("drive.ASC"), Some(FileFormat::Asc));
        assert_eq!(format_of("drive.blf"), Some(FileFormat::Blf));
        assert_eq!(format_of("drive.trc"), Some(FileFormat::Trc));
        assert_eq!(format_of("run.txt"), None);
        assert_eq!(format_of("csv"), None);
    }
}
