//! A plain Monte Carlo side's failures, read with polars: the runs whose
//! `margin` is below 0 — the event a rare-event estimator estimates, which
//! is `success` false under the default margin and the chosen metric's
//! limit under `[margin]`. A part written before the margin column existed
//! (NaN there) counts its run by `success`.

use std::path::PathBuf;

use gauntlet_engine::campaign::schema::SUCCESS;
use polars::prelude::*;

use crate::campaign_stats::scan;
use crate::compare::CompareError;

/// (failed runs, runs) of the side's parts (of `variant` only, if given).
pub(crate) fn failures(
    side: &str,
    parts: &[PathBuf],
    variant: Option<&str>,
) -> Result<(u64, u64), CompareError> {
    if parts.is_empty() {
        return Err(CompareError::Empty {
            side: side.to_string(),
        });
    }
    let schema = scan::schema(parts).map_err(|e| CompareError::stats(side, e))?;
    let has = |c: &str| schema.get(c).is_some();
    for c in [SUCCESS, "variant"] {
        if !has(c) {
            return Err(CompareError::MissingColumn {
                side: side.to_string(),
                column: c.to_string(),
            });
        }
    }
    let mut columns = vec![SUCCESS.to_string(), "variant".to_string()];
    if has("margin") {
        columns.push("margin".into());
    }
    let df = scan::read(parts, &columns).map_err(|e| CompareError::stats(side, e))?;
    let polars = |e: PolarsError| CompareError::Polars {
        side: side.to_string(),
        message: e.to_string(),
    };
    let keep: Vec<bool> = match variant {
        None => vec![true; df.height()],
        Some(v) => df
            .column("variant")
            .and_then(|c| c.str().cloned())
            .map_err(polars)?
            .iter()
            .map(|x| x == Some(v))
            .collect(),
    };
    let success: Vec<bool> = df
        .column(SUCCESS)
        .and_then(|c| c.bool().cloned())
        .map_err(polars)?
        .iter()
        .map(|s| s == Some(true))
        .collect();
    let margin: Vec<Option<f64>> = if has("margin") {
        df.column("margin")
            .and_then(|c| c.cast(&DataType::Float64))
            .map_err(polars)?
            .f64()
            .map_err(polars)?
            .iter()
            .map(|m| m.filter(|x| !x.is_nan()))
            .collect()
    } else {
        vec![None; df.height()]
    };
    let (mut failed, mut runs) = (0u64, 0u64);
    for ((k, s), m) in keep.iter().zip(&success).zip(&margin) {
        if *k {
            runs += 1;
            failed += u64::from(m.map_or(!s, |m| m < 0.0));
        }
    }
    if runs == 0 {
        return Err(CompareError::Empty {
            side: side.to_string(),
        });
    }
    Ok((failed, runs))
}
