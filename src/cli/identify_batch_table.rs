//! The table `identify --batch` writes, on disk: which rows an existing
//! `--out` holds (so a rerun resumes) and appending the new ones. CSV and
//! JSON lines are appended line by line, each flushed. A Parquet file
//! cannot be appended to, so its new rows go line by line to a hidden CSV
//! journal beside it (`.fits.parquet.partial.csv`), and `finish` writes the
//! old rows and the journal's as a new Parquet file, renamed into place;
//! a stopped batch leaves the journal, and the next run resumes from both.
//! The rows and their types are `identify::batch`'s.

use anyhow::{Context, Result};
use rigscope::identify::batch::{self, Row, TableFormat};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The (file, content hash) pairs a table holds: whether one failed.
pub(super) type Done = BTreeMap<(String, String), bool>;

/// An open `--out` table.
pub(super) struct Table {
    lines: LineFile,
    format: TableFormat,
    /// A Parquet table: its path and the rows it held when opened.
    #[cfg(feature = "parquet")]
    parquet: Option<(PathBuf, Vec<Vec<batch::Cell>>)>,
}

/// A text file appended to line by line.
struct LineFile {
    file: std::io::BufWriter<std::fs::File>,
    path: PathBuf,
}

impl LineFile {
    fn open(path: &Path, header: Option<&str>) -> Result<LineFile> {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .with_context(|| format!("opening {}", path.display()))?;
        let mut f = LineFile {
            file: std::io::BufWriter::new(file),
            path: path.to_path_buf(),
        };
        if let Some(h) = header {
            f.line(h)?;
        }
        Ok(f)
    }

    fn line(&mut self, line: &str) -> Result<()> {
        writeln!(self.file, "{line}")
            .and_then(|()| self.file.flush())
            .with_context(|| format!("writing {}", self.path.display()))
    }

    fn finish(mut self) -> Result<()> {
        self.file
            .flush()
            .with_context(|| format!("writing {}", self.path.display()))?;
        let file = self.file.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

/// A text file's contents, or "" when there is none.
fn read_text(path: &Path) -> Result<String> {
    match std::fs::read_to_string(path) {
        Ok(text) => Ok(text),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(String::new()),
        Err(e) => Err(e).with_context(|| format!("reading {}", path.display())),
    }
}

/// A CSV table (or journal) written before the road columns, rewritten in
/// place with them (null), so it resumes; its text either way.
fn upgraded(path: &Path, text: String, columns: &[String]) -> Result<String> {
    let Some(new) = batch::upgrade_csv(&text, columns) else {
        return Ok(text);
    };
    let tmp = path.with_extension("upgrade-tmp");
    std::fs::write(&tmp, &new).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    eprintln!(
        "{}: written before the road columns ({}): added them, empty",
        path.display(),
        batch::ROAD_COLUMNS.join(", ")
    );
    Ok(new)
}

/// The hidden CSV beside a Parquet table that holds its rows until the
/// batch finishes.
#[cfg(feature = "parquet")]
fn journal_path(out: &Path) -> PathBuf {
    let name = out.file_name().map_or_else(
        || "fits.parquet".into(),
        |n| n.to_string_lossy().into_owned(),
    );
    out.with_file_name(format!(".{name}.partial.csv"))
}

#[cfg(feature = "parquet")]
fn merge(into: &mut Done, more: Done) {
    for (k, failed) in more {
        *into.entry(k).or_default() |= failed;
    }
}

impl Table {
    /// Open `out` for appending rows over `columns`, with what it holds.
    pub(super) fn open(
        out: &Path,
        format: TableFormat,
        columns: &[String],
    ) -> Result<(Table, Done)> {
        let header = columns.join(",");
        let origin = out.display().to_string();
        if format == TableFormat::Parquet {
            return Self::open_parquet(out, columns, &header);
        }
        let mut existing = read_text(out)?;
        if format == TableFormat::Csv {
            existing = upgraded(out, existing, columns)?;
        }
        let done = batch::done(&existing, format, columns, &origin)?;
        let fresh = existing.trim().is_empty() && format == TableFormat::Csv;
        let table = Table {
            lines: LineFile::open(out, fresh.then_some(header.as_str()))?,
            format,
            #[cfg(feature = "parquet")]
            parquet: None,
        };
        Ok((table, done))
    }

    #[cfg(not(feature = "parquet"))]
    fn open_parquet(out: &Path, _: &[String], _: &str) -> Result<(Table, Done)> {
        anyhow::bail!(
            "--out {}: this build has no Parquet writer (built without the `parquet` feature): \
             give a .csv or .jsonl file",
            out.display()
        )
    }

    #[cfg(feature = "parquet")]
    fn open_parquet(out: &Path, columns: &[String], header: &str) -> Result<(Table, Done)> {
        let origin = out.display().to_string();
        let old = match std::fs::read(out) {
            Ok(b) => batch::parquet::read(b.into(), columns, &origin)
                .context("write to a new --out, or delete it to refit every file")?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(e).with_context(|| format!("reading {origin}")),
        };
        let mut done = batch::done_cells(&old, columns, &origin)?;
        let journal = journal_path(out);
        let text = upgraded(&journal, read_text(&journal)?, columns)?;
        let journal_origin = journal.display().to_string();
        let rows = batch::csv_cells(&text, columns, &journal_origin)?;
        merge(
            &mut done,
            batch::done_cells(&rows, columns, &journal_origin)?,
        );
        if !rows.is_empty() {
            eprintln!(
                "{}: {} row(s) of a stopped batch, kept",
                journal.display(),
                rows.len()
            );
        }
        let fresh = text.trim().is_empty();
        let table = Table {
            lines: LineFile::open(&journal, fresh.then_some(header))?,
            format: TableFormat::Parquet,
            parquet: Some((out.to_path_buf(), old)),
        };
        Ok((table, done))
    }

    /// Append rows, each flushed (a Parquet table's to its journal).
    pub(super) fn write(&mut self, rows: &[Row], params: &[String]) -> Result<()> {
        for row in rows {
            let line = match self.format {
                TableFormat::Csv | TableFormat::Parquet => row.to_csv(params),
                TableFormat::Jsonl => serde_json::to_string(&row.to_json(params))?,
            };
            self.lines.line(&line)?;
        }
        Ok(())
    }

    /// Sync the table; a Parquet table is written now, from its old rows
    /// and the journal's, and the journal removed.
    pub(super) fn finish(self, columns: &[String]) -> Result<()> {
        let journal = self.lines.path.clone();
        self.lines.finish()?;
        #[cfg(feature = "parquet")]
        if let Some((out, old)) = self.parquet {
            write_parquet(&out, &journal, old, columns)?;
        }
        let _ = (journal, columns);
        Ok(())
    }
}

/// `out` as a new Parquet file of `old` and the journal's rows, written
/// beside it and renamed into place; then the journal is removed.
#[cfg(feature = "parquet")]
fn write_parquet(
    out: &Path,
    journal: &Path,
    old: Vec<Vec<batch::Cell>>,
    columns: &[String],
) -> Result<()> {
    let origin = out.display().to_string();
    let text = read_text(journal)?;
    let new = batch::csv_cells(&text, columns, &journal.display().to_string())?;
    let tmp = journal.with_extension("parquet-tmp");
    let file =
        std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    let mut w = batch::parquet::TableWriter::new(std::io::BufWriter::new(file), columns, &origin)?;
    w.write(&old)?;
    w.write(&new)?;
    let file = w
        .finish()?
        .into_inner()
        .map_err(|e| e.into_error())
        .with_context(|| format!("writing {}", tmp.display()))?;
    file.sync_all()
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, out)
        .with_context(|| format!("renaming {} to {}", tmp.display(), out.display()))?;
    std::fs::remove_file(journal).with_context(|| format!("removing {}", journal.display()))
}
