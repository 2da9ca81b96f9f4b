//! Writing a flight's time series as Parquet (one Float64 column per signal).

use std::path::Path;
use std::sync::Arc;

use anyhow::Context;
use arrow_array::{ArrayRef, Float64Array, RecordBatch};
use arrow_schema::{DataType, Field, Schema};
use gauntlet_engine::control::timeseries::Timeseries;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;

/// Writes `ts` to `path` atomically ([`crate::atomic`]).
pub fn write_timeseries(ts: &Timeseries, path: &Path) -> anyhow::Result<()> {
    let fields: Vec<Field> = ts
        .names
        .iter()
        .map(|n| Field::new(n, DataType::Float64, false))
        .collect();
    let schema = Arc::new(Schema::new(fields));
    let arrays: Vec<ArrayRef> = ts
        .columns
        .iter()
        .map(|c| Arc::new(Float64Array::from(c.clone())) as ArrayRef)
        .collect();
    let batch = RecordBatch::try_new(schema.clone(), arrays)?;
    crate::atomic::write_with(path, |file| {
        let props = WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .build();
        let mut writer = ArrowWriter::try_new(file, schema, Some(props))?;
        writer.write(&batch)?;
        Ok(((), writer.into_inner()?))
    })
    .with_context(|| format!("writing {}", path.display()))
}
