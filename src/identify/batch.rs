//! The policy of `identify --batch`, as pure code: which paths a glob
//! pattern (`runs/**/*.mcap`) takes, the content hash that lets a batch
//! resume, the table's columns and rows (one per recording, corner and
//! window), and which recordings an existing table already holds. The CLI
//! walks directories, reads files, runs the fits on its threads and writes
//! the rows; this module must not touch files, threads or clocks.

#[cfg(feature = "parquet")]
pub mod parquet;

use super::{Identification, OUTPUT_QUANTITIES};
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BatchError {
    #[error("glob pattern `{pattern}`: {reason}")]
    Pattern { pattern: String, reason: String },
    #[error(
        "{origin}: its header is not this batch's (first differing column {column}: `{found}`, expected `{expected}`); write to a new --out"
    )]
    Header {
        origin: String,
        column: usize,
        found: String,
        expected: String,
    },
    #[error("{origin}: {reason}")]
    Parquet { origin: String, reason: String },
    #[error("{origin} line {line}: {reason}")]
    Row {
        origin: String,
        line: usize,
        reason: String,
    },
}

/// A glob over `/`-separated paths: `*` and `?` within a component, `**`
/// as a whole component for any number of directories.
#[derive(Clone, Debug, PartialEq)]
pub struct Glob {
    pattern: String,
    parts: Vec<String>,
}

impl Glob {
    pub fn parse(pattern: &str) -> Result<Glob, BatchError> {
        let bad = |reason: &str| BatchError::Pattern {
            pattern: pattern.to_string(),
            reason: reason.to_string(),
        };
        if pattern.is_empty() {
            return Err(bad("empty"));
        }
        let parts: Vec<String> = pattern.split('/').map(String::from).collect();
        if parts.iter().any(|p| p.contains("**") && p != "**") {
            return Err(bad("`**` must be a whole path component (`a/**/b`)"));
        }
        if parts.iter().any(|p| p.contains('[') || p.contains('{')) {
            return Err(bad(
                "`[...]` and `{...}` are not supported: use `*` and `?`",
            ));
        }
        Ok(Glob {
            pattern: pattern.to_string(),
            parts,
        })
    }

    /// The directory to walk: the components before the first wildcard
    /// (`.` when the pattern starts with one).
    pub fn root(&self) -> String {
        let fixed: Vec<&str> = self
            .parts
            .iter()
            .take_while(|p| !is_wild(p))
            .map(String::as_str)
            .collect();
        // The last component names a file unless a wildcard follows.
        let dirs = if fixed.len() == self.parts.len() {
            &fixed[..fixed.len() - 1]
        } else {
            &fixed[..]
        };
        match dirs.join("/") {
            s if s.is_empty() && self.pattern.starts_with('/') => "/".into(),
            s if s.is_empty() => ".".into(),
            s => s,
        }
    }

    /// Whether the whole of `path` (as the walk spells it from `root`,
    /// `/`-separated) matches.
    pub fn matches(&self, path: &str) -> bool {
        let path = path.strip_prefix("./").unwrap_or(path);
        let pattern: Vec<&str> = self
            .parts
            .iter()
            .map(String::as_str)
            .skip_while(|p| *p == ".")
            .collect();
        let comps: Vec<&str> = path.split('/').collect();
        match_parts(&pattern, &comps)
    }
}

fn is_wild(p: &str) -> bool {
    p.contains('*') || p.contains('?')
}

fn match_parts(pattern: &[&str], path: &[&str]) -> bool {
    match (pattern.first(), path.first()) {
        (None, None) => true,
        (Some(&"**"), _) => {
            match_parts(&pattern[1..], path)
                || (!path.is_empty() && match_parts(pattern, &path[1..]))
        }
        (Some(p), Some(c)) => {
            match_component(p.as_bytes(), c.as_bytes()) && match_parts(&pattern[1..], &path[1..])
        }
        _ => false,
    }
}

/// `*` any run of bytes, `?` one byte, else literal. Hidden files (a
/// leading `.`) match only a pattern that spells the dot.
fn match_component(p: &[u8], c: &[u8]) -> bool {
    if c.first() == Some(&b'.') && p.first() != Some(&b'.') {
        return false;
    }
    fn go(p: &[u8], c: &[u8]) -> bool {
        match (p.first(), c.first()) {
            (None, None) => true,
            (Some(b'*'), _) => go(&p[1..], c) || (!c.is_empty() && go(p, &c[1..])),
            (Some(b'?'), Some(_)) => go(&p[1..], &c[1..]),
            (Some(a), Some(b)) if a == b => go(&p[1..], &c[1..]),
            _ => false,
        }
    }
    go(p, c)
}

/// 64-bit FNV-1a over a file's bytes, fed in any pieces: stable across
/// builds and platforms (unlike `std`'s hasher), so a table written today
/// resumes tomorrow. Not a cryptographic hash: it tells changed files
/// from unchanged ones.
#[derive(Clone, Copy, Debug)]
pub struct ContentHash(u64);

impl Default for ContentHash {
    fn default() -> ContentHash {
        ContentHash(0xcbf2_9ce4_8422_2325)
    }
}

impl ContentHash {
    pub fn update(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    /// The hash as 16 hex digits, with the byte count: `fnv1a64:HEX:LEN`.
    pub fn finish(&self, len: u64) -> String {
        format!("fnv1a64:{:016x}:{len}", self.0)
    }
}

/// What one row says besides the fit.
#[derive(Clone, Debug, PartialEq)]
pub struct RowKey {
    pub file: String,
    pub content_hash: String,
    pub rig: String,
    /// The recording's start (UTC, ISO 8601), when it has one.
    pub start_time: String,
    /// The corner's name ("" for a quarter car) and harvester.
    pub corner: String,
    pub harvester: Option<usize>,
    /// The window, seconds from the recording's first sample.
    pub from_s: f64,
    pub to_s: f64,
    pub samples: usize,
}

/// One row: a fit, or why there is none.
#[derive(Clone, Debug)]
pub struct Row<'a> {
    pub key: RowKey,
    pub fit: Result<&'a Identification, String>,
    /// Per fitted channel: its quantity (the NRMSE column it fills).
    pub quantities: Vec<(String, String)>,
    pub temperature_mean: Option<f64>,
    /// A road test's corner with a `vehicle_speed` channel: its road.
    pub road: RoadCells,
}

/// The road columns of a row (all null where the recording has no
/// `vehicle_speed` channel, the row is not a road-test corner, or the
/// road estimate failed).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RoadCells {
    /// The corner's overall ISO 8608 class, A-H.
    pub class: Option<String>,
    /// Its length-weighted G_d(n0) at n0 = 0.1 cycles/m, m^3.
    pub gd_n0_m3: Option<f64>,
    /// The mean vehicle speed over the row's slice, km/h.
    pub speed_mean_kmh: Option<f64>,
}

/// The columns added after `error` (tables written before them lack
/// them, and still resume: [`upgrade_csv`], `parquet::read`).
pub const ROAD_COLUMNS: [&str; 3] = ["road_class", "road_gd_n0_m3", "speed_mean_kmh"];

/// `columns` as a table written before [`ROAD_COLUMNS`] had them, when
/// they end with them.
pub fn legacy_columns(columns: &[String]) -> Option<&[String]> {
    let n = columns.len().checked_sub(ROAD_COLUMNS.len())?;
    (columns[n..].iter().map(String::as_str).eq(ROAD_COLUMNS)).then(|| &columns[..n])
}

/// A CSV table (or journal) written before the road columns, rewritten
/// with them (empty: null) under the header `columns`; None when its
/// header is not that older one (then [`done`] checks it as it is).
pub fn upgrade_csv(text: &str, columns: &[String]) -> Option<String> {
    let legacy = legacy_columns(columns)?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    if csv_split(lines.next()?) != legacy {
        return None;
    }
    let pad = ",".repeat(ROAD_COLUMNS.len());
    let mut out = columns.join(",");
    out.push('\n');
    for line in lines {
        out.push_str(line);
        out.push_str(&pad);
        out.push('\n');
    }
    Some(out)
}

/// The table's columns for `parameters` (result names).
pub fn columns(parameters: &[String]) -> Vec<String> {
    let mut c: Vec<String> = [
        "file",
        "content_hash",
        "rig",
        "start_time",
        "corner",
        "harvester",
        "from_s",
        "to_s",
        "samples",
    ]
    .map(String::from)
    .to_vec();
    for p in parameters {
        for suffix in ["", "_std", "_ci95_low", "_ci95_high"] {
            c.push(format!("{p}{suffix}"));
        }
    }
    c.extend(OUTPUT_QUANTITIES.iter().map(|q| format!("nrmse_{q}")));
    c.extend(["temperature_mean", "converged", "error"].map(String::from));
    c.extend(ROAD_COLUMNS.map(String::from));
    c
}

impl Row<'_> {
    /// The row as a JSON object over [`columns`] (null where it has no
    /// value).
    pub fn to_json(&self, parameters: &[String]) -> Map<String, Value> {
        let num = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
        let k = &self.key;
        let mut m = Map::new();
        m.insert("file".into(), json!(k.file));
        m.insert("content_hash".into(), json!(k.content_hash));
        m.insert("rig".into(), json!(k.rig));
        m.insert("start_time".into(), json!(k.start_time));
        m.insert("corner".into(), json!(k.corner));
        m.insert("harvester".into(), json!(k.harvester));
        m.insert("from_s".into(), num(k.from_s));
        m.insert("to_s".into(), num(k.to_s));
        m.insert("samples".into(), json!(k.samples));
        let fit = self.fit.as_ref().ok();
        for name in parameters {
            let p = fit
                .and_then(|r| r.parameter(name))
                .filter(|p| p.identifiable);
            let v = |f: fn(&super::ParameterEstimate) -> f64| p.map_or(Value::Null, |p| num(f(p)));
            m.insert(name.clone(), v(|p| p.value));
            m.insert(format!("{name}_std"), v(|p| p.std));
            m.insert(format!("{name}_ci95_low"), v(|p| p.ci95[0]));
            m.insert(format!("{name}_ci95_high"), v(|p| p.ci95[1]));
        }
        for q in OUTPUT_QUANTITIES {
            let e = fit.and_then(|r| {
                let channel = self.quantities.iter().find(|(_, cq)| cq == q)?;
                r.fit.nrmse.get(&channel.0).copied()
            });
            m.insert(format!("nrmse_{q}"), e.map_or(Value::Null, num));
        }
        m.insert(
            "temperature_mean".into(),
            self.temperature_mean.map_or(Value::Null, num),
        );
        m.insert(
            "converged".into(),
            fit.map_or(Value::Null, |r| json!(r.fit.converged)),
        );
        m.insert(
            "error".into(),
            self.fit.as_ref().err().map_or(Value::Null, |e| json!(e)),
        );
        let road = &self.road;
        m.insert("road_class".into(), json!(road.class));
        m.insert(
            "road_gd_n0_m3".into(),
            road.gd_n0_m3.map_or(Value::Null, num),
        );
        m.insert(
            "speed_mean_kmh".into(),
            road.speed_mean_kmh.map_or(Value::Null, num),
        );
        m
    }

    /// The row as a CSV line over [`columns`] (empty fields for nulls,
    /// text quoted where it needs it).
    pub fn to_csv(&self, parameters: &[String]) -> String {
        let m = self.to_json(parameters);
        columns(parameters)
            .iter()
            .map(|c| match m.get(c) {
                None | Some(Value::Null) => String::new(),
                Some(Value::String(s)) => csv_field(s).into_owned(),
                Some(v) => v.to_string(),
            })
            .collect::<Vec<_>>()
            .join(",")
    }
}

use crate::format::csv_field;

/// Split one CSV line into fields (quotes as [`csv_field`] writes them).
pub fn csv_split(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted) = (Vec::new(), String::new(), false);
    let mut chars = line.chars().peekable();
    while let Some(ch) = chars.next() {
        match (ch, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(ch),
        }
    }
    out.push(cur);
    out
}

/// The type of a column in a typed table (Parquet, Spark): the CSV's
/// text columns are strings, its counts integers, `converged` a bool,
/// every other column (times, parameters, NRMSE, temperature) an f64.
/// Every column may be null.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColumnType {
    Text,
    Integer,
    Float,
    Flag,
}

impl ColumnType {
    /// The type of the column `name` of [`columns`].
    pub fn of(name: &str) -> ColumnType {
        match name {
            "file" | "content_hash" | "rig" | "start_time" | "corner" | "error" | "road_class" => {
                ColumnType::Text
            }
            "harvester" | "samples" => ColumnType::Integer,
            "converged" => ColumnType::Flag,
            _ => ColumnType::Float,
        }
    }

    /// The name the PySpark example and the cross-check use for it.
    pub fn name(self) -> &'static str {
        match self {
            ColumnType::Text => "string",
            ColumnType::Integer => "long",
            ColumnType::Float => "double",
            ColumnType::Flag => "boolean",
        }
    }
}

/// One value of a typed row.
#[derive(Clone, Debug, PartialEq)]
pub enum Cell {
    Null,
    Text(String),
    Integer(i64),
    Float(f64),
    Flag(bool),
}

impl Row<'_> {
    /// The row as typed cells over [`columns`], the same values as
    /// [`Row::to_json`] (and so as the CSV).
    pub fn to_cells(&self, parameters: &[String]) -> Vec<Cell> {
        let m = self.to_json(parameters);
        columns(parameters)
            .iter()
            .map(|c| match (m.get(c), ColumnType::of(c)) {
                (None | Some(Value::Null), _) => Cell::Null,
                (Some(Value::String(s)), _) => Cell::Text(s.clone()),
                (Some(Value::Bool(b)), _) => Cell::Flag(*b),
                (Some(Value::Number(n)), ColumnType::Integer) => {
                    n.as_i64().map_or(Cell::Null, Cell::Integer)
                }
                (Some(Value::Number(n)), _) => n.as_f64().map_or(Cell::Null, Cell::Float),
                (Some(v), _) => Cell::Text(v.to_string()),
            })
            .collect()
    }
}

/// The typed rows of a CSV table that [`Row::to_csv`] wrote under the
/// header `columns` (checked first, as [`done`] does): empty fields are
/// nulls, except in the text columns a row always fills, where they are
/// empty strings (the CSV cannot tell the two apart; rows write `""` for a
/// quarter car's corner and a start time a file does not have). Numbers parse back exactly:
/// the CSV prints the shortest text that round-trips.
pub fn csv_cells(
    text: &str,
    columns: &[String],
    origin: &str,
) -> Result<Vec<Vec<Cell>>, BatchError> {
    done(text, TableFormat::Csv, columns, origin)?;
    let types: Vec<ColumnType> = columns.iter().map(|c| ColumnType::of(c)).collect();
    let mut out = Vec::new();
    let lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    for (i, line) in lines.skip(1) {
        let fields = csv_split(line);
        if fields.len() != columns.len() {
            return Err(BatchError::Row {
                origin: origin.to_string(),
                line: i + 1,
                reason: format!("{} fields, the header has {}", fields.len(), columns.len()),
            });
        }
        let row = fields
            .iter()
            .zip(&types)
            .zip(columns)
            .map(|((f, t), c)| {
                parse_cell(f, *t, c).ok_or_else(|| BatchError::Row {
                    origin: origin.to_string(),
                    line: i + 1,
                    reason: format!("column {c}: `{f}` is not a {}", t.name()),
                })
            })
            .collect::<Result<Vec<Cell>, BatchError>>()?;
        out.push(row);
    }
    Ok(out)
}

fn parse_cell(field: &str, t: ColumnType, column: &str) -> Option<Cell> {
    // `error` and `road_class` are the text columns a row leaves null
    // (when it fitted; when its road is unknown).
    if field.is_empty() && (t != ColumnType::Text || column == "error" || column == "road_class") {
        return Some(Cell::Null);
    }
    match t {
        ColumnType::Text => Some(Cell::Text(field.to_string())),
        ColumnType::Integer => field.parse().ok().map(Cell::Integer),
        ColumnType::Float => field
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .map(Cell::Float),
        ColumnType::Flag => field.parse().ok().map(Cell::Flag),
    }
}

/// What [`done`] takes from typed rows (a Parquet table's): the (file,
/// content hash) pairs, each with whether one of its rows is an error.
pub fn done_cells(
    rows: &[Vec<Cell>],
    columns: &[String],
    origin: &str,
) -> Result<BTreeMap<(String, String), bool>, BatchError> {
    let at = |name: &str| columns.iter().position(|c| c == name);
    let (file, hash, error) = (at("file"), at("content_hash"), at("error"));
    let mut out: BTreeMap<(String, String), bool> = BTreeMap::new();
    for (i, row) in rows.iter().enumerate() {
        let text = |k: Option<usize>| match k.and_then(|k| row.get(k)) {
            Some(Cell::Text(s)) if !s.is_empty() => Some(s.clone()),
            _ => None,
        };
        let (Some(f), Some(h)) = (text(file), text(hash)) else {
            return Err(BatchError::Row {
                origin: origin.to_string(),
                line: i + 1,
                reason: "no file or content_hash".into(),
            });
        };
        *out.entry((f, h)).or_default() |= text(error).is_some();
    }
    Ok(out)
}

/// The format of a batch table, from its extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TableFormat {
    Csv,
    Jsonl,
    /// Apache Parquet (`identify::batch::parquet`), typed by [`ColumnType`].
    Parquet,
}

/// The (file, content hash) pairs an existing table holds (any row of
/// theirs, fitted or failed: a resumed batch does not refit them), each
/// with whether one of its rows is an error (so the resumed batch still
/// fails), after checking a CSV's header is `columns`. `origin` names the
/// table in errors.
pub fn done(
    text: &str,
    format: TableFormat,
    columns: &[String],
    origin: &str,
) -> Result<BTreeMap<(String, String), bool>, BatchError> {
    let mut out: BTreeMap<(String, String), bool> = BTreeMap::new();
    let error_at = columns.iter().position(|c| c == "error");
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    if format == TableFormat::Csv
        && let Some((_, header)) = lines.next()
    {
        let found = csv_split(header);
        if let Some(column) =
            (0..columns.len().max(found.len())).find(|&i| found.get(i) != columns.get(i))
        {
            return Err(BatchError::Header {
                origin: origin.to_string(),
                column: column + 1,
                found: found.get(column).cloned().unwrap_or_default(),
                expected: columns.get(column).cloned().unwrap_or_default(),
            });
        }
    }
    for (i, line) in lines {
        let row_error = |reason: String| BatchError::Row {
            origin: origin.to_string(),
            line: i + 1,
            reason,
        };
        let (file, hash, failed) = match format {
            TableFormat::Csv => {
                let f = csv_split(line);
                let failed = error_at
                    .and_then(|i| f.get(i))
                    .is_some_and(|e| !e.is_empty());
                (f.first().cloned(), f.get(1).cloned(), failed)
            }
            TableFormat::Parquet => {
                return Err(row_error(
                    "a Parquet table is not text: read it with batch::parquet".into(),
                ));
            }
            TableFormat::Jsonl => {
                let v: Value = serde_json::from_str(line).map_err(|e| row_error(e.to_string()))?;
                let s = |k: &str| v.get(k).and_then(Value::as_str).map(String::from);
                (s("file"), s("content_hash"), s("error").is_some())
            }
        };
        match (file, hash) {
            (Some(f), Some(h)) if !f.is_empty() && !h.is_empty() => {
                *out.entry((f, h)).or_default() |= failed;
            }
            _ => return Err(row_error("no file or content_hash".into())),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn globs_match_whole_paths_with_any_depth_for_double_stars() {
        let g = Glob::parse("runs/**/*.mcap").unwrap();
        assert_eq!(g.root(), "runs");
        for yes in ["runs/a.mcap", "runs/x/y/b.mcap", "./runs/c.mcap"] {
            assert!(g.matches(yes), "{yes}");
        }
        for no in [
            "runs/a.csv",
            "other/a.mcap",
            "runs/.hidden.mcap",
            "runs/a.mcap.bak",
        ] {
            assert!(!g.matches(no), "{no}");
        }
        let g = Glob::parse("day?/car-*.mcap").unwrap();
        assert_eq!(g.root(), ".");
        assert!(g.matches("day1/car-7.mcap") && !g.matches("day12/car-7.mcap"));
        assert_eq!(Glob::parse("a/b.mcap").unwrap().root(), "a");
        assert!(Glob::parse("a**/b").is_err());
        assert!(Glob::parse("a/[ab].mcap").is_err());
    }

    #[test]
    fn the_content_hash_is_fnv1a_and_independent_of_the_pieces() {
        // FNV-1a 64 of "a" is af63dc4c8601ec8c (the reference value).
        let mut h = ContentHash::default();
        h.update(b"a");
        assert_eq!(h.finish(1), "fnv1a64:af63dc4c8601ec8c:1");
        let (mut one, mut two) = (ContentHash::default(), ContentHash::default());
        one.update(b"hello world");
        two.update(b"hello");
        two.update(b" world");
        assert_eq!(one.finish(11), two.finish(11));
    }

    fn failed_row(file: &str) -> Row<'static> {
        Row {
            key: RowKey {
                file: file.into(),
                content_hash: "fnv1a64:00:1".into(),
                rig: "r".into(),
                start_time: String::new(),
                corner: "front".into(),
                harvester: Some(0),
                from_s: 0.0,
                to_s: 1.5,
                samples: 0,
            },
            fit: Err("not an mcap, \"truncated\"".into()),
            quantities: Vec::new(),
            temperature_mean: None,
            road: RoadCells::default(),
        }
    }

    #[test]
    fn a_csv_table_reads_back_as_the_rows_typed_cells() {
        let params = vec!["bl_tm".to_string()];
        let cols = columns(&params);
        let rows = [failed_row("runs/a, \"b\".mcap"), failed_row("c.mcap")];
        let mut csv = cols.join(",");
        for r in &rows {
            csv += &format!("\n{}", r.to_csv(&params));
        }
        let back = csv_cells(&csv, &cols, "fits.csv").unwrap();
        let cells: Vec<Vec<Cell>> = rows.iter().map(|r| r.to_cells(&params)).collect();
        assert_eq!(back, cells);
        let at = |c: &str| cols.iter().position(|k| k == c).unwrap();
        // Typed as the Parquet table is: the key's strings (a quarter
        // car's "" corner), counts, the failed row's nulls and its error.
        assert_eq!(cells[0][at("corner")], Cell::Text("front".into()));
        assert_eq!(cells[0][at("start_time")], Cell::Text(String::new()));
        assert_eq!(cells[0][at("harvester")], Cell::Integer(0));
        assert_eq!(cells[0][at("to_s")], Cell::Float(1.5));
        assert_eq!(cells[0][at("bl_tm")], Cell::Null);
        assert_eq!(cells[0][at("converged")], Cell::Null);
        assert!(matches!(&cells[0][at("error")], Cell::Text(e) if e.contains("truncated")));
        let bad = csv.replacen(",0,", ",zero,", 1);
        let err = csv_cells(&bad, &cols, "fits.csv").unwrap_err();
        assert!(matches!(err, BatchError::Row { line: 2, .. }), "{err}");
        let done = done_cells(&cells, &cols, "fits.parquet").unwrap();
        assert_eq!(done.values().collect::<Vec<_>>(), vec![&true, &true]);
    }

    #[test]
    fn tables_resume_from_their_own_rows_and_refuse_another_header() {
        let params = vec!["bl_tm".to_string()];
        let cols = columns(&params);
        let csv = format!(
            "{}\n{}\n",
            cols.join(","),
            failed_row("runs/a, b.mcap").to_csv(&params)
        );
        let set = done(&csv, TableFormat::Csv, &cols, "fits.csv").unwrap();
        let key = ("runs/a, b.mcap".to_string(), "fnv1a64:00:1".to_string());
        assert_eq!(set.get(&key), Some(&true));
        let jsonl = serde_json::to_string(&failed_row("x.mcap").to_json(&params)).unwrap();
        let set = done(&jsonl, TableFormat::Jsonl, &cols, "fits.jsonl").unwrap();
        assert_eq!(set.values().collect::<Vec<_>>(), vec![&true]);
        let other = columns(&["k2_n_per_m".to_string()]);
        let err = done(&csv, TableFormat::Csv, &other, "fits.csv").unwrap_err();
        assert!(
            matches!(err, BatchError::Header { column: 10, .. }),
            "{err}"
        );
        let err = done("{\"file\":1}", TableFormat::Jsonl, &cols, "f.jsonl").unwrap_err();
        assert!(matches!(err, BatchError::Row { line: 1, .. }), "{err}");
    }
}
