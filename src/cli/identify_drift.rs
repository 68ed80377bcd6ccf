//! `identify --batch ... --plot drift.png`: the fleet's Bl drift drawn
//! from the whole batch table once it is written (rows of earlier runs of
//! a resumed table too). The figure is `study::drift`'s; this file checks
//! the flag before the batch runs, reads the table back and writes the
//! file.

use super::identify::IdentifyArgs;
use super::output::OutputFile;
use anyhow::{Context, Result, bail};
use rigscope::identify::batch::{self, Cell, TableFormat};
use rigscope::study::drift::{self, Drift};
use rigscope::study::plot::{self, Figure as _};
use std::path::{Path, PathBuf};

/// `--plot`'s file and format, checked before any fit: an existing file
/// is refused unless `--force`, as `study --plot` does.
pub(super) fn check(args: &IdentifyArgs) -> Result<Option<(PathBuf, plot::Format)>> {
    let Some(path) = &args.plot else {
        return Ok(None);
    };
    if path.exists() && !args.force {
        bail!(
            "--plot {} already exists; pass --force to overwrite it",
            path.display()
        );
    }
    Ok(Some((path.clone(), super::study::plot_format(path)?)))
}

/// Draw the drift of the table at `out` into `plot`'s file.
pub(super) fn draw(
    (path, format): &(PathBuf, plot::Format),
    out: &Path,
    table: TableFormat,
    columns: &[String],
    force: bool,
) -> Result<()> {
    let rows = read_rows(out, table, columns)?;
    if !columns.iter().any(|c| c == "bl_tm") {
        bail!("--plot draws bl_tm, which this batch does not fit (--fit)");
    }
    let (points, left_out) = drift::points(columns, &rows);
    if points.is_empty() {
        bail!(
            "--plot {}: no row of {} has a fitted bl_tm ({left_out} rows, each with an error)",
            path.display(),
            out.display()
        );
    }
    let bytes = Drift { points: &points }
        .render(*format)
        .with_context(|| format!("drawing {}", path.display()))?;
    let mut file = OutputFile::create(path, force)?;
    file.write_all(&bytes)?;
    file.finish()?;
    let series: std::collections::BTreeSet<&str> =
        points.iter().map(|p| p.series.as_str()).collect();
    eprintln!(
        "wrote {}: Bl of {} row(s) of {}, {} series (rig and corner){}",
        path.display(),
        points.len(),
        out.display(),
        series.len(),
        match left_out {
            0 => String::new(),
            n => format!("; {n} row(s) without a fitted bl_tm left out"),
        }
    );
    Ok(())
}

/// The typed rows of the finished table.
fn read_rows(out: &Path, format: TableFormat, columns: &[String]) -> Result<Vec<Vec<Cell>>> {
    let origin = out.display().to_string();
    if format == TableFormat::Parquet {
        return parquet_rows(out, columns, &origin);
    }
    let text = std::fs::read_to_string(out).with_context(|| format!("reading {origin}"))?;
    if format == TableFormat::Csv {
        return Ok(batch::csv_cells(&text, columns, &origin)?);
    }
    let mut rows = Vec::new();
    for (i, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let object: serde_json::Map<String, serde_json::Value> = serde_json::from_str(line)
            .with_context(|| format!("{origin} line {}: not a JSON object", i + 1))?;
        rows.push(columns.iter().map(|c| json_cell(object.get(c))).collect());
    }
    Ok(rows)
}

fn json_cell(v: Option<&serde_json::Value>) -> Cell {
    use serde_json::Value;
    match v {
        None | Some(Value::Null) => Cell::Null,
        Some(Value::String(s)) => Cell::Text(s.clone()),
        Some(Value::Bool(b)) => Cell::Flag(*b),
        Some(Value::Number(n)) => n.as_f64().map_or(Cell::Null, Cell::Float),
        Some(v) => Cell::Text(v.to_string()),
    }
}

#[cfg(feature = "parquet")]
fn parquet_rows(out: &Path, columns: &[String], origin: &str) -> Result<Vec<Vec<Cell>>> {
    let bytes = std::fs::read(out).with_context(|| format!("reading {origin}"))?;
    Ok(batch::parquet::read(bytes.into(), columns, origin)?)
}

#[cfg(not(feature = "parquet"))]
fn parquet_rows(out: &Path, _: &[String], _: &str) -> Result<Vec<Vec<Cell>>> {
    bail!("{}: this build has no Parquet reader", out.display())
}
