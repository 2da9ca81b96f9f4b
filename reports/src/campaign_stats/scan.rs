//! Reading the part files: one lazy polars scan over all of them, and, when
//! that fails, finding the file at fault.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use polars::prelude::*;

use super::CampaignStatsError;

/// A lazy scan of `parts` as one table. Globbing is off: the paths are file
/// names as listed by the caller (a `[` in a name is not a pattern).
fn scan(parts: &[PathBuf]) -> Result<LazyFrame, CampaignStatsError> {
    let paths = parts
        .iter()
        .map(|p| {
            PlRefPath::try_from_path(p).map_err(|e| CampaignStatsError::UnreadablePart {
                path: p.clone(),
                message: e.to_string(),
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let args = ScanArgsParquet {
        glob: false,
        // Nothing is scanned twice, and a running campaign's parts are read
        // afresh on every call.
        cache: false,
        ..Default::default()
    };
    LazyFrame::scan_parquet_files(paths.into(), args).map_err(|e| polars_error(parts, &e))
}

/// The parts' common schema (as polars reads it from the first part's footer).
pub(crate) fn schema(parts: &[PathBuf]) -> Result<SchemaRef, CampaignStatsError> {
    guarded(parts, || {
        scan(parts)?
            .collect_schema()
            .map_err(|e| polars_error(parts, &e))
    })
    .map_err(|e| locate(parts, e))
}

/// The columns `columns` of every row of every part, in one frame.
pub(crate) fn read(parts: &[PathBuf], columns: &[String]) -> Result<DataFrame, CampaignStatsError> {
    guarded(parts, || read_unguarded(parts, columns)).map_err(|e| locate(parts, e))
}

fn read_unguarded(parts: &[PathBuf], columns: &[String]) -> Result<DataFrame, CampaignStatsError> {
    let lf = scan(parts)?;
    // Rows in run-index order, whatever the parts: sums (means) then come
    // out bit for bit the same however the runs were split into parts
    // (one local writer, or K shards of a batch scheduler).
    let has_run_index = lf
        .clone()
        .collect_schema()
        .map_err(|e| polars_error(parts, &e))?
        .contains(RUN_INDEX);
    let mut exprs: Vec<Expr> = columns.iter().map(|c| col(c.as_str())).collect();
    let lf = if has_run_index {
        if !columns.iter().any(|c| c == RUN_INDEX) {
            exprs.push(col(RUN_INDEX));
        }
        lf.select(exprs)
            .sort([RUN_INDEX], SortMultipleOptions::default())
            .select(columns.iter().map(|c| col(c.as_str())).collect::<Vec<_>>())
    } else {
        lf.select(exprs)
    };
    lf.collect().map_err(|e| polars_error(parts, &e))
}

/// The run index column of a campaign's parts.
const RUN_INDEX: &str = "run_index";

/// Runs `f`, turning a panic into an error. Polars' Parquet decoders are not
/// promised panic-free on corrupt input, and the HTTP server calls this on
/// files a crashed campaign may have left: a bad file must be an error for
/// that request, not the end of the process.
fn guarded<T>(
    parts: &[PathBuf],
    f: impl FnOnce() -> Result<T, CampaignStatsError>,
) -> Result<T, CampaignStatsError> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|panic| {
        let message = panic
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| panic.downcast_ref::<&str>().copied())
            .unwrap_or("(no message)");
        Err(polars_error(
            parts,
            &format!("polars panicked while reading: {message}"),
        ))
    })
}

fn polars_error(parts: &[PathBuf], e: &dyn std::fmt::Display) -> CampaignStatsError {
    CampaignStatsError::Polars {
        parts: parts.len(),
        first: parts.first().cloned().unwrap_or_default(),
        message: e.to_string(),
    }
}

/// Polars' error for a multi-file scan need not say which file is bad, so
/// when reading all parts failed, read each alone (every column) and name
/// the first that fails. Only on this error path: the cost is one more read
/// of the parts before the failing one. If each part reads alone, the parts
/// disagree with each other (e.g. different schemas) and polars' own error
/// is kept.
fn locate(parts: &[PathBuf], error: CampaignStatsError) -> CampaignStatsError {
    if !matches!(error, CampaignStatsError::Polars { .. }) || parts.is_empty() {
        return error;
    }
    for part in parts {
        if let Err(message) = read_alone(part) {
            return CampaignStatsError::UnreadablePart {
                path: part.clone(),
                message,
            };
        }
    }
    error
}

fn read_alone(part: &Path) -> Result<(), String> {
    if let Err(e) = std::fs::metadata(part) {
        return Err(e.to_string());
    }
    let parts = [part.to_path_buf()];
    guarded(&parts, || {
        scan(&parts)?
            .collect()
            .map(drop)
            .map_err(|e| polars_error(&parts, &e))
    })
    .map_err(|e| match e {
        CampaignStatsError::Polars { message, .. } => message,
        other => other.to_string(),
    })
}
