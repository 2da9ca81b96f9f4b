//! Runs as JSON objects keyed by their Parquet column names (driven by the
//! same column table as the part files, so the two cannot drift apart), and
//! all of a campaign's parts as one Parquet file.

use std::fs::File;
use std::path::{Path, PathBuf};

use anyhow::Context;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use serde_json::{json, Map, Value};

use crate::campaign::parquet_io::{write_part, Access, Column, HEAD_COLUMNS, TAIL_COLUMNS};
use crate::campaign::row::RunRow;

/// A column of a campaign's rows, resolved once by name.
#[derive(Clone, Copy)]
pub enum ColumnRef {
    Fixed(&'static Column),
    /// The k-th sampled parameter.
    Parameter(usize),
}

impl ColumnRef {
    /// Whether the column holds numbers (integers or floats), i.e. can be a metric.
    pub fn is_numeric(&self) -> bool {
        match self {
            ColumnRef::Parameter(_) => true,
            ColumnRef::Fixed(c) => matches!(
                c.access,
                Access::U64(..)
                    | Access::U32(..)
                    | Access::F64(..)
                    | Access::ReportF64(..)
                    | Access::ReportOptF64(..)
                    | Access::ReportU32(..)
                    | Access::ReportU64(..)
            ),
        }
    }
}

/// Every column name in file order, given the campaign's parameter names.
pub fn column_names(parameters: &[String]) -> Vec<String> {
    HEAD_COLUMNS
        .iter()
        .map(|c| c.name.to_string())
        .chain(parameters.iter().cloned())
        .chain(TAIL_COLUMNS.iter().map(|c| c.name.to_string()))
        .collect()
}

/// The column called `name`, or None.
pub fn resolve(name: &str, parameters: &[String]) -> Option<ColumnRef> {
    if let Some(k) = parameters.iter().position(|p| p == name) {
        return Some(ColumnRef::Parameter(k));
    }
    HEAD_COLUMNS
        .iter()
        .chain(TAIL_COLUMNS.iter())
        .find(|c| c.name == name)
        .map(ColumnRef::Fixed)
}

/// A row's value in `col` as JSON: null where the Parquet cell is null
/// (report columns of a panicked run) and for NaN, which JSON cannot hold.
pub fn cell(row: &RunRow, col: ColumnRef) -> Value {
    let Column { access, .. } = match col {
        ColumnRef::Parameter(k) => return json!(row.parameters[k].1),
        ColumnRef::Fixed(c) => c,
    };
    let rep = row.report.as_ref();
    match *access {
        Access::Str(get, _) => json!(get(row)),
        Access::OptStr(get, _) => json!(get(row)),
        Access::U64(get, _) => json!(get(row)),
        Access::U32(get, _) => json!(get(row)),
        Access::Bool(get, _) => json!(get(row)),
        Access::F64(get, _) => json!(get(row)),
        Access::ListU32(get, _) => json!(get(row)),
        Access::ListF64(get, _) => json!(get(row)),
        Access::ReportF64(get, _) => json!(rep.map(get)),
        Access::ReportOptF64(get, _) => json!(rep.and_then(get)),
        Access::ReportU32(get, _) => json!(rep.map(get)),
        Access::ReportU64(get, _) => json!(rep.map(get)),
        Access::ReportStr(get, _) => json!(rep.map(get)),
    }
}

/// The row's numeric value in `col` as f64 (NaN for null).
pub fn number(row: &RunRow, col: ColumnRef) -> f64 {
    cell(row, col).as_f64().unwrap_or(f64::NAN)
}

/// The whole row as one JSON object, keys in Parquet column order.
pub fn row_json(row: &RunRow) -> Value {
    let mut m = Map::new();
    for c in HEAD_COLUMNS {
        m.insert(c.name.to_string(), cell(row, ColumnRef::Fixed(c)));
    }
    for (name, v) in &row.parameters {
        m.insert(name.clone(), json!(v));
    }
    for c in TAIL_COLUMNS {
        m.insert(c.name.to_string(), cell(row, ColumnRef::Fixed(c)));
    }
    Value::Object(m)
}

/// Concatenates `parts` (all of one campaign, so of one schema) into one
/// Parquet file at `out`, batch by batch (never all rows in memory). With
/// no parts, writes a file with no rows.
pub fn concat_parts(parts: &[PathBuf], out: &Path) -> anyhow::Result<()> {
    let Some(first) = parts.first() else {
        return write_part(out, &[]);
    };
    let schema = ParquetRecordBatchReaderBuilder::try_new(
        File::open(first).with_context(|| format!("opening {}", first.display()))?,
    )?
    .schema()
    .clone();
    let file = File::create(out).with_context(|| format!("creating {}", out.display()))?;
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .build();
    let mut writer = ArrowWriter::try_new(file, schema, Some(props))?;
    for part in parts {
        let reader = ParquetRecordBatchReaderBuilder::try_new(
            File::open(part).with_context(|| format!("opening {}", part.display()))?,
        )?
        .build()?;
        for batch in reader {
            writer
                .write(&batch.with_context(|| format!("reading {}", part.display()))?)
                .with_context(|| format!("appending {}", part.display()))?;
        }
    }
    writer.close()?;
    Ok(())
}
