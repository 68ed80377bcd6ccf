//! Never silent: the end-of-run check that a conversion or recording that
//! decoded no samples, or whose input was mostly rejected, fails (exit 1)
//! with a message saying which format was assumed and how, which were
//! tried, how many lines, rows or frames were read and rejected, and the
//! first rejected one with its location and a short excerpt.
//!
//! Owns the policy and its wording; the counts come from each source's
//! `SourceReport.input` (`acquire::report::InputReport`), filled in by the
//! readers. The command adds what only it knows (which file, how the
//! format was chosen) as [`InputNote`]s. It must not read files.

use crate::acquire::report::InputReport;
use crate::pipeline::{PipelineReport, SourceReport};
use crate::rig::{FileFormat, SourceKind, SourceSpec};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What the command knows about a file source before it runs.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct InputNote {
    /// The source's name (as in its `SourceReport`).
    pub source: String,
    pub path: PathBuf,
    /// The format it is read as ("csv", "candump", "wav", ...).
    pub format: String,
    /// How that format was chosen, e.g. "from the extension .log".
    pub format_from: String,
}

/// The format's name as a rig file spells it.
pub fn format_name(format: FileFormat) -> &'static str {
    format.name()
}

/// The file format an extension names, as the rig file reads it.
fn format_of_extension(ext: &str) -> Option<FileFormat> {
    match ext.to_ascii_lowercase().as_str() {
        "txt" => Some(FileFormat::Csv),
        "candump" => Some(FileFormat::Candump),
        other => FileFormat::from_extension(other),
    }
}

fn extension(path: &Path) -> &str {
    path.extension().and_then(|e| e.to_str()).unwrap_or("")
}

impl InputNote {
    /// A file source of `convert`: its format came from the input's
    /// extension.
    pub fn converted(source: &str, path: &Path, format: FileFormat) -> InputNote {
        InputNote {
            source: source.to_string(),
            path: path.to_path_buf(),
            format: format_name(format).to_string(),
            format_from: format!("from the extension .{}", extension(path)),
        }
    }

    /// A rig's `[[source]]` of kind `file`: its `format`, or the format
    /// its path's extension names. `None` for other kinds.
    pub fn of_spec(spec: &SourceSpec) -> Option<InputNote> {
        let SourceKind::File { path, format, .. } = &spec.kind else {
            return None;
        };
        let ext = extension(path);
        let format_from = if format_of_extension(ext) == Some(*format) {
            format!("from the extension .{ext} (source `{}`)", spec.name)
        } else {
            format!("from the rig's `format` ({})", spec.origin)
        };
        Some(InputNote {
            source: spec.name.clone(),
            path: path.clone(),
            format: format_name(*format).to_string(),
            format_from,
        })
    }
}

/// Lays the notes on the reports whose readers left format or format_from
/// empty.
pub fn annotate(report: &mut PipelineReport, notes: &[InputNote]) {
    for s in &mut report.sources {
        let Some(note) = notes.iter().find(|n| n.source == s.name) else {
            continue;
        };
        if s.input.format.is_empty() {
            s.input.format = note.format.clone();
        }
        if s.input.format_from.is_empty() {
            s.input.format_from = note.format_from.clone();
        }
    }
}

/// What one record of a format is called in messages.
fn unit(format: &str) -> &'static str {
    match format {
        "wav" => "frames",
        "blf" => "objects",
        "mcap" => "messages",
        "" => "records",
        _ => "lines",
    }
}

/// The counts of a run that read some bad input but succeeded, or `None`
/// when nothing was rejected.
pub fn rejected_summary(s: &SourceReport) -> Option<String> {
    let input = &s.input;
    if input.rejected == 0 {
        return None;
    }
    let mut text = format!(
        "source {}: {} of {} {} rejected",
        s.name,
        input.rejected,
        input.read,
        unit(&input.format)
    );
    if let Some(first) = &input.first_rejected {
        let _ = write!(
            text,
            "; the first: {}: \"{}\" ({})",
            first.location, first.excerpt, first.reason
        );
    }
    Some(text)
}

/// Err with the whole explanation when the run decoded no samples, or a
/// source rejected most of what it read.
pub fn check(report: &PipelineReport, notes: &[InputNote]) -> Result<(), String> {
    let total: u64 = report.sources.iter().map(|s| s.rows).sum();
    let mut failures = Vec::new();
    for s in &report.sources {
        let is_file = !s.input.format.is_empty();
        let why = if s.input.mostly_rejected() {
            format!(
                "most {} could not be read ({} of {})",
                unit(&s.input.format),
                s.input.rejected,
                s.input.read
            )
        } else if s.rows == 0 && (is_file || total == 0) {
            "no samples decoded".to_string()
        } else {
            continue;
        };
        let note = notes.iter().find(|n| n.source == s.name);
        failures.push(explain(s, note, &why));
    }
    if total == 0 {
        for e in &report.source_errors {
            failures.push(format!("no samples decoded: {}", name_file(e, notes)));
        }
        if failures.is_empty() {
            failures.push("no samples decoded: the run had no source".to_string());
        }
    }
    if failures.is_empty() {
        Ok(())
    } else {
        Err(failures.join("\n"))
    }
}

/// A source error (`source NAME: ...`) with the file that source read in
/// front, when a note names it.
pub fn name_file(error: &str, notes: &[InputNote]) -> String {
    notes
        .iter()
        .find(|n| error.starts_with(&format!("source {}: ", n.source)))
        .map_or_else(
            || error.to_string(),
            |n| format!("{}: {error}", n.path.display()),
        )
}

fn explain(s: &SourceReport, note: Option<&InputNote>, why: &str) -> String {
    let input: &InputReport = &s.input;
    let mut text = match note {
        Some(n) => format!("{}: {why} (source `{}`)", n.path.display(), s.name),
        None => format!("source `{}`: {why}", s.name),
    };
    if !input.format.is_empty() {
        let mut tried = input.tried.clone();
        if !tried.contains(&input.format) {
            tried.push(input.format.clone());
        }
        let from = if input.format_from.is_empty() {
            String::new()
        } else {
            format!(" {}", input.format_from)
        };
        let _ = write!(
            text,
            "\n  read as {}{from}; formats tried: {}",
            input.format,
            tried.join(", ")
        );
    }
    let unit = unit(&input.format);
    let _ = write!(
        text,
        "\n  {} {unit} read, {} rejected",
        input.read, input.rejected
    );
    match &input.first_rejected {
        Some(first) => {
            let _ = write!(
                text,
                "\n  first rejected: {}: \"{}\" ({})",
                first.location, first.excerpt, first.reason
            );
        }
        None if input.read == 0 => text.push_str(" (the input is empty)"),
        None => {}
    }
    let detail = s.detail.trim_start_matches("; ").trim();
    if !detail.is_empty() {
        let _ = write!(text, "\n  {}: {detail}", s.name);
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    fn source(rows: u64, read: u64, rejected: u64) -> SourceReport {
        let mut input = InputReport {
            format: "csv".into(),
            format_from: "from the extension .csv".into(),
            read,
            ..Default::default()
        };
        for k in 0..rejected {
            input.reject(
                format!("line {}", k + 2),
                b"x,\x01y",
                "the time field is not a number",
            );
        }
        SourceReport {
            name: "csv".into(),
            rows,
            input,
            ..Default::default()
        }
    }

    fn report(sources: Vec<SourceReport>) -> PipelineReport {
        PipelineReport {
            sources,
            ..Default::default()
        }
    }

    #[test]
    fn nothing_decoded_is_an_error_naming_format_counts_and_first_line() {
        let note = InputNote::converted("csv", Path::new("d/daq.csv"), FileFormat::Csv);
        let e = check(&report(vec![source(0, 3, 3)]), &[note]).unwrap_err();
        assert!(
            e.starts_with("d/daq.csv: most lines could not be read (3 of 3)"),
            "{e}"
        );
        assert!(
            e.contains("read as csv from the extension .csv; formats tried: csv"),
            "{e}"
        );
        assert!(e.contains("3 lines read, 3 rejected"), "{e}");
        assert!(
            e.contains("first rejected: line 2: \"x,\\x01y\" (the time field is not a number)"),
            "{e}"
        );
        let empty = check(&report(vec![source(0, 0, 0)]), &[]).unwrap_err();
        assert!(
            empty.starts_with("source `csv`: no samples decoded"),
            "{empty}"
        );
        assert!(
            empty.contains("0 lines read, 0 rejected (the input is empty)"),
            "{empty}"
        );
    }

    #[test]
    fn some_rejected_lines_pass_and_are_summarised() {
        let r = report(vec![source(9, 10, 1)]);
        assert_eq!(check(&r, &[]), Ok(()));
        let s = rejected_summary(&r.sources[0]).unwrap();
        assert!(
            s.contains("1 of 10 lines rejected") && s.contains("line 2"),
            "{s}"
        );
        assert_eq!(rejected_summary(&source(10, 10, 0)), None);
    }

    #[test]
    fn a_silent_live_source_fails_only_when_the_whole_run_is_empty() {
        let mut live = source(0, 0, 0);
        live.input = InputReport::default();
        live.name = "daq".into();
        assert!(check(&report(vec![live.clone(), source(5, 5, 0)]), &[]).is_ok());
        assert!(check(&report(vec![live]), &[]).is_err());
        let mut errored = report(vec![]);
        errored.source_errors.push("source wav: bad chunk".into());
        let e = check(&errored, &[]).unwrap_err();
        assert!(
            e.contains("no samples decoded: source wav: bad chunk"),
            "{e}"
        );
        let note = InputNote::converted("wav", Path::new("x.wav"), FileFormat::Wav);
        let e = check(&errored, &[note]).unwrap_err();
        assert!(
            e.contains("no samples decoded: x.wav: source wav: bad chunk"),
            "{e}"
        );
    }

    #[test]
    fn notes_fill_only_what_readers_left_empty() {
        let mut r = report(vec![source(1, 1, 0)]);
        r.sources[0].input.format_from.clear();
        let note = InputNote::converted("csv", Path::new("a.txt"), FileFormat::Csv);
        annotate(&mut r, &[note]);
        assert_eq!(r.sources[0].input.format, "csv");
        assert_eq!(r.sources[0].input.format_from, "from the extension .txt");
    }
}
