//! The batch table as Apache Parquet: typed columns ([`ColumnType`]: UTF-8
//! strings, i64, f64, bool, every one nullable) written through the
//! `parquet` crate's Arrow writer into any `Write`, and read back from
//! bytes, so a resumed batch knows what a `.parquet` table holds. Values
//! are the CSV's: [`Cell`]s made by `Row::to_cells` or `csv_cells`. This
//! module encodes and decodes; it must not open files.

use super::{BatchError, Cell, ColumnType};
use arrow_array::{
    Array, ArrayRef, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray,
};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use std::io::Write;
use std::sync::Arc;

/// The Arrow type of a column.
fn data_type(t: ColumnType) -> DataType {
    match t {
        ColumnType::Text => DataType::Utf8,
        ColumnType::Integer => DataType::Int64,
        ColumnType::Float => DataType::Float64,
        ColumnType::Flag => DataType::Boolean,
    }
}

/// The table's schema: `columns`, typed by [`ColumnType::of`], nullable.
pub fn schema(columns: &[String]) -> SchemaRef {
    let fields: Vec<Field> = columns
        .iter()
        .map(|c| Field::new(c, data_type(ColumnType::of(c)), true))
        .collect();
    Arc::new(Schema::new(fields))
}

fn failed(origin: &str, e: impl std::fmt::Display) -> BatchError {
    BatchError::Parquet {
        origin: origin.to_string(),
        reason: e.to_string(),
    }
}

/// Writes rows into a Parquet file, Snappy-compressed, as row groups of
/// what each [`TableWriter::write`] is given (at most the crate's default
/// row-group size); [`TableWriter::finish`] writes the footer.
pub struct TableWriter<W: Write + Send> {
    inner: ArrowWriter<W>,
    schema: SchemaRef,
    columns: Vec<String>,
    origin: String,
}

impl<W: Write + Send> TableWriter<W> {
    pub fn new(out: W, columns: &[String], origin: &str) -> Result<TableWriter<W>, BatchError> {
        let schema = schema(columns);
        let props = WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .set_created_by(format!("rigscope {}", env!("CARGO_PKG_VERSION")))
            .build();
        let inner = ArrowWriter::try_new(out, schema.clone(), Some(props))
            .map_err(|e| failed(origin, e))?;
        Ok(TableWriter {
            inner,
            schema,
            columns: columns.to_vec(),
            origin: origin.to_string(),
        })
    }

    /// Append `rows` (each over the writer's columns).
    pub fn write(&mut self, rows: &[Vec<Cell>]) -> Result<(), BatchError> {
        if rows.is_empty() {
            return Ok(());
        }
        let arrays = (0..self.columns.len())
            .map(|i| self.array(rows, i))
            .collect::<Result<Vec<ArrayRef>, BatchError>>()?;
        let batch = RecordBatch::try_new(self.schema.clone(), arrays)
            .map_err(|e| failed(&self.origin, e))?;
        self.inner
            .write(&batch)
            .map_err(|e| failed(&self.origin, e))
    }

    /// Column `i` of `rows` as an Arrow array of its type.
    fn array(&self, rows: &[Vec<Cell>], i: usize) -> Result<ArrayRef, BatchError> {
        let name = &self.columns[i];
        let t = ColumnType::of(name);
        let cells = || rows.iter().map(|r| r.get(i).unwrap_or(&Cell::Null));
        let array: ArrayRef = match t {
            ColumnType::Text => Arc::new(self.typed::<&str, StringArray>(cells(), i, |c| {
                if let Cell::Text(s) = c {
                    Some(s.as_str())
                } else {
                    None
                }
            })?),
            ColumnType::Integer => Arc::new(self.typed::<i64, Int64Array>(cells(), i, |c| {
                if let Cell::Integer(v) = c {
                    Some(*v)
                } else {
                    None
                }
            })?),
            ColumnType::Float => Arc::new(self.typed::<f64, Float64Array>(cells(), i, |c| {
                if let Cell::Float(v) = c {
                    Some(*v)
                } else {
                    None
                }
            })?),
            ColumnType::Flag => Arc::new(self.typed::<bool, BooleanArray>(cells(), i, |c| {
                if let Cell::Flag(v) = c {
                    Some(*v)
                } else {
                    None
                }
            })?),
        };
        Ok(array)
    }

    /// Column `i`'s cells through `pick` (None for a cell of another
    /// type, an error naming the row and column), nulls kept.
    fn typed<'c, T, A: FromIterator<Option<T>>>(
        &self,
        cells: impl Iterator<Item = &'c Cell>,
        i: usize,
        pick: impl Fn(&'c Cell) -> Option<T>,
    ) -> Result<A, BatchError> {
        let name = &self.columns[i];
        cells
            .enumerate()
            .map(|(k, c)| match (c, pick(c)) {
                (Cell::Null, _) => Ok(None),
                (_, Some(v)) => Ok(Some(v)),
                (other, None) => Err(BatchError::Row {
                    origin: self.origin.clone(),
                    line: k + 1,
                    reason: format!(
                        "column {name}: {other:?} is not a {}",
                        ColumnType::of(name).name()
                    ),
                }),
            })
            .collect()
    }

    /// Write the footer and hand back the output.
    pub fn finish(self) -> Result<W, BatchError> {
        self.inner.into_inner().map_err(|e| failed(&self.origin, e))
    }
}

/// The rows of a Parquet table, after checking that its columns are
/// `columns` with their types (a table of another batch, `--fit` keys or
/// rigscope is refused, as a CSV with another header is).
pub fn read(
    bytes: bytes::Bytes,
    columns: &[String],
    origin: &str,
) -> Result<Vec<Vec<Cell>>, BatchError> {
    let builder = ParquetRecordBatchReaderBuilder::try_new(bytes).map_err(|e| failed(origin, e))?;
    // A table written before the road columns: its rows get them, null.
    let legacy = super::legacy_columns(columns).filter(|old| {
        let names = builder.schema().fields().iter().map(|f| f.name());
        names.eq(old.iter())
    });
    check_schema(builder.schema(), legacy.unwrap_or(columns), origin)?;
    let reader = builder.build().map_err(|e| failed(origin, e))?;
    let mut rows = Vec::new();
    for batch in reader {
        let batch = batch.map_err(|e| failed(origin, e))?;
        let start = rows.len();
        rows.extend((0..batch.num_rows()).map(|_| Vec::with_capacity(columns.len())));
        for array in batch.columns() {
            for (k, row) in rows[start..].iter_mut().enumerate() {
                row.push(cell(array.as_ref(), k));
            }
        }
    }
    if legacy.is_some() {
        for row in &mut rows {
            row.resize(columns.len(), Cell::Null);
        }
    }
    Ok(rows)
}

fn check_schema(found: &Schema, columns: &[String], origin: &str) -> Result<(), BatchError> {
    let names: Vec<&str> = found.fields().iter().map(|f| f.name().as_str()).collect();
    let n = columns.len().max(names.len());
    if let Some(i) = (0..n).find(|&i| names.get(i).copied() != columns.get(i).map(String::as_str)) {
        return Err(BatchError::Header {
            origin: origin.to_string(),
            column: i + 1,
            found: names.get(i).map(|s| s.to_string()).unwrap_or_default(),
            expected: columns.get(i).cloned().unwrap_or_default(),
        });
    }
    for f in found.fields() {
        let want = data_type(ColumnType::of(f.name()));
        if *f.data_type() != want {
            return Err(failed(
                origin,
                format!("column {} is {}, not {want}", f.name(), f.data_type()),
            ));
        }
    }
    Ok(())
}

/// Row `k` of a column the schema check has typed.
fn cell(array: &dyn Array, k: usize) -> Cell {
    if array.is_null(k) {
        return Cell::Null;
    }
    let any = array.as_any();
    if let Some(a) = any.downcast_ref::<StringArray>() {
        Cell::Text(a.value(k).to_string())
    } else if let Some(a) = any.downcast_ref::<Int64Array>() {
        Cell::Integer(a.value(k))
    } else if let Some(a) = any.downcast_ref::<Float64Array>() {
        Cell::Float(a.value(k))
    } else if let Some(a) = any.downcast_ref::<BooleanArray>() {
        Cell::Flag(a.value(k))
    } else {
        Cell::Null
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn columns() -> Vec<String> {
        super::super::columns(&["bl_tm".to_string()])
    }

    fn sample_rows(cols: &[String]) -> Vec<Vec<Cell>> {
        let fill = |k: usize| -> Vec<Cell> {
            cols.iter()
                .enumerate()
                .map(|(i, c)| match (ColumnType::of(c), (i + k) % 3) {
                    (_, 0) if c != "file" && c != "content_hash" => Cell::Null,
                    (ColumnType::Text, _) => Cell::Text(format!("{c} \"{k}\", é")),
                    (ColumnType::Integer, _) => Cell::Integer(-(k as i64) * 7 + i as i64),
                    (ColumnType::Float, _) => Cell::Float(0.1 * k as f64 + 1e-300 * i as f64),
                    (ColumnType::Flag, _) => Cell::Flag(k.is_multiple_of(2)),
                })
                .collect()
        };
        (0..5).map(fill).collect()
    }

    #[test]
    fn a_table_reads_back_as_written_types_nulls_and_all() {
        let cols = columns();
        let rows = sample_rows(&cols);
        let mut w = TableWriter::new(Vec::new(), &cols, "t.parquet").unwrap();
        w.write(&rows[..2]).unwrap();
        w.write(&rows[2..]).unwrap();
        let bytes = w.finish().unwrap();
        assert_eq!(&bytes[..4], b"PAR1");
        let back = read(bytes.into(), &cols, "t.parquet").unwrap();
        assert_eq!(back, rows);
    }

    #[test]
    fn a_table_written_before_the_road_columns_reads_back_with_them_null() {
        let cols = columns();
        let old = super::super::legacy_columns(&cols).unwrap().to_vec();
        let rows = sample_rows(&old);
        let mut w = TableWriter::new(Vec::new(), &old, "t.parquet").unwrap();
        w.write(&rows).unwrap();
        let back = read(w.finish().unwrap().into(), &cols, "t.parquet").unwrap();
        assert_eq!(back.len(), rows.len());
        for (b, r) in back.iter().zip(&rows) {
            assert_eq!(&b[..old.len()], &r[..]);
            assert!(b[old.len()..].iter().all(|c| *c == Cell::Null) && b.len() == cols.len());
        }
        assert_eq!(ColumnType::of("road_class"), ColumnType::Text);
        assert_eq!(ColumnType::of("speed_mean_kmh"), ColumnType::Float);
    }

    #[test]
    fn another_batch_s_table_and_a_wrong_cell_are_refused() {
        let cols = columns();
        let mut w = TableWriter::new(Vec::new(), &cols, "t.parquet").unwrap();
        w.write(&sample_rows(&cols)).unwrap();
        let bytes = bytes::Bytes::from(w.finish().unwrap());
        let other = super::super::columns(&["k2_n_per_m".to_string()]);
        let err = read(bytes.clone(), &other, "t.parquet").unwrap_err();
        assert!(
            matches!(err, BatchError::Header { column: 10, .. }),
            "{err}"
        );
        let err = read(bytes.slice(..bytes.len() - 9), &cols, "t.parquet").unwrap_err();
        assert!(err.to_string().starts_with("t.parquet: "), "{err}");
        let mut bad = sample_rows(&cols);
        bad[1][cols.iter().position(|c| c == "samples").unwrap()] = Cell::Float(1.5);
        let mut w = TableWriter::new(Vec::new(), &cols, "t.parquet").unwrap();
        let err = w.write(&bad).unwrap_err();
        assert!(matches!(err, BatchError::Row { line: 2, .. }), "{err}");
    }
}
