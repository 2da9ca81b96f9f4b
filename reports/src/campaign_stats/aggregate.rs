//! The statistics as polars expressions, evaluated once over all rows and
//! once per group, and the resulting frame read back into [`GroupStats`].

use std::collections::BTreeMap;

use polars::prelude::*;
use serde_json::Value;

use super::plan::{Plan, BARRIERS, OUTCOME, SUCCESS};
use super::{key, CampaignStatsError, GroupStats, RateStats};
use crate::{clopper_pearson, wilson, Summary};

/// Prefix of the aggregate columns, so they cannot clash with the group
/// column's name.
const P: &str = "__gauntlet_stats";

/// The quantiles of a metric summary, with their field names.
const QUANTILES: [(&str, f64); 3] = [("p50", 0.5), ("p90", 0.9), ("p99", 0.99)];

/// The aggregations, named `{P}_…`. In a `select` they see every row; in a
/// `group_by(..).agg` each group's rows. `outcomes` are the distinct values
/// of the outcome column (one count each).
fn expressions(plan: &Plan, outcomes: &[String]) -> Vec<Expr> {
    let count = |e: Expr, name: String| e.cast(DataType::UInt64).alias(name);
    let mut exprs = vec![
        count(len(), format!("{P}_runs")),
        // A boolean's sum is its number of `true`s.
        count(col(SUCCESS).sum(), format!("{P}_success")),
    ];
    for (h, column) in BARRIERS {
        // A null (a run without a report) or NaN is not a violation, but the
        // run counts in the group. Polars orders NaN above every number, so
        // `NaN > 0` is true there: NaN is excluded explicitly. (A null
        // compares as null, which `sum` skips.)
        let v = col(column).cast(DataType::Float64);
        exprs.push(count(
            v.clone().gt(lit(0.0)).and(v.is_not_nan()).sum(),
            format!("{P}_{h}"),
        ));
    }
    for (j, o) in outcomes.iter().enumerate() {
        exprs.push(count(
            col(OUTCOME).eq(lit(o.as_str())).sum(),
            format!("{P}_outcome_{j}"),
        ));
    }
    for (k, m) in plan.metrics.iter().enumerate() {
        let v = col(m.as_str()).cast(DataType::Float64);
        // Polars skips nulls but treats NaN as a value (larger than +inf) in
        // min, max, mean and quantiles; dropping NaN leaves only the values
        // that count. (`is_not_nan` of a null is null, so nulls go too.)
        let valid = v.clone().filter(v.is_not_nan());
        exprs.push(count(valid.clone().count(), format!("{P}_m{k}_count")));
        exprs.push(valid.clone().min().alias(format!("{P}_m{k}_min")));
        exprs.push(valid.clone().max().alias(format!("{P}_m{k}_max")));
        exprs.push(valid.clone().mean().alias(format!("{P}_m{k}_mean")));
        for (name, q) in QUANTILES {
            exprs.push(
                valid
                    .clone()
                    .quantile(lit(q), QuantileMethod::Linear)
                    .alias(format!("{P}_m{k}_{name}")),
            );
        }
    }
    exprs
}

/// The statistics of all rows of `df` (which holds at least one row).
pub(crate) fn overall(
    df: &DataFrame,
    plan: &Plan,
    outcomes: &[String],
    cp: bool,
) -> Result<GroupStats, CampaignStatsError> {
    let out = df
        .clone()
        .lazy()
        .select(expressions(plan, outcomes))
        .collect()
        .map_err(internal)?;
    read_row(&out, 0, Value::Null, plan, outcomes, cp)
}

/// The statistics of each group of `df` by `by`, in the keys' natural order.
pub(crate) fn grouped(
    df: &DataFrame,
    by: &str,
    plan: &Plan,
    outcomes: &[String],
    cp: bool,
) -> Result<Vec<GroupStats>, CampaignStatsError> {
    let out = df
        .clone()
        .lazy()
        .group_by([col(by)])
        .agg(expressions(plan, outcomes))
        .collect()
        .map_err(internal)?;
    let keys = out.column(by).map_err(internal)?;
    let mut groups = (0..out.height())
        .map(|i| {
            let key = key::to_json(&keys.get(i).map_err(internal)?);
            read_row(&out, i, key, plan, outcomes, cp)
        })
        .collect::<Result<Vec<_>, _>>()?;
    groups.sort_by(|a, b| key::natural_cmp(&a.key, &b.key));
    Ok(groups)
}

/// The distinct values of the outcome column, in ascending order.
pub(crate) fn outcomes(df: &DataFrame) -> Result<Vec<String>, CampaignStatsError> {
    let unique = df
        .column(OUTCOME)
        .and_then(|c| c.unique())
        .map_err(internal)?;
    let unique = unique.str().map_err(internal)?;
    let mut values: Vec<String> = (0..unique.len())
        .filter_map(|i| unique.get(i).map(str::to_string))
        .collect();
    values.sort();
    Ok(values)
}

fn read_row(
    out: &DataFrame,
    i: usize,
    key: Value,
    plan: &Plan,
    outcomes: &[String],
    cp: bool,
) -> Result<GroupStats, CampaignStatsError> {
    let u = |name: String| -> Result<u64, CampaignStatsError> {
        Ok(out
            .column(&name)
            .and_then(|c| c.u64().map(|c| c.get(i)))
            .map_err(internal)?
            .unwrap_or(0))
    };
    let f = |name: String| -> Result<Option<f64>, CampaignStatsError> {
        out.column(&name)
            .and_then(|c| c.f64().map(|c| c.get(i)))
            .map_err(internal)
    };
    let runs = u(format!("{P}_runs"))?;
    let rate = |k: u64| rate_stats(k, runs, cp);
    let mut barrier_violation = BTreeMap::new();
    for (h, _) in BARRIERS {
        barrier_violation.insert(h.to_string(), rate(u(format!("{P}_{h}"))?)?);
    }
    let mut outcome_counts = BTreeMap::new();
    for (j, o) in outcomes.iter().enumerate() {
        let n = u(format!("{P}_outcome_{j}"))?;
        if n > 0 {
            outcome_counts.insert(o.clone(), n);
        }
    }
    let mut metrics = BTreeMap::new();
    for (k, m) in plan.metrics.iter().enumerate() {
        let count = u(format!("{P}_m{k}_count"))?;
        let stat = |s: &str| f(format!("{P}_m{k}_{s}"));
        metrics.insert(
            m.clone(),
            Summary {
                count: count as usize,
                nan_count: (runs - count) as usize,
                min: stat("min")?,
                p50: stat("p50")?,
                p90: stat("p90")?,
                p99: stat("p99")?,
                max: stat("max")?,
                mean: stat("mean")?,
            },
        );
    }
    Ok(GroupStats {
        key,
        runs,
        success: rate(u(format!("{P}_success"))?)?,
        barrier_violation,
        outcomes: outcome_counts,
        metrics,
    })
}

/// `count` of `runs` with its 95 % intervals; rate and intervals are `None`
/// when `runs` is 0.
pub(crate) fn rate_stats(count: u64, runs: u64, cp: bool) -> Result<RateStats, CampaignStatsError> {
    if runs == 0 {
        return Ok(RateStats {
            count,
            rate: None,
            wilson_95: None,
            clopper_pearson_95: None,
        });
    }
    let w = wilson(count, runs, 0.95)?;
    let clopper_pearson_95 = if cp {
        let c = clopper_pearson(count, runs, 0.95)?;
        Some([c.lower, c.upper])
    } else {
        None
    };
    Ok(RateStats {
        count,
        rate: Some(w.estimate),
        wilson_95: Some([w.lower, w.upper]),
        clopper_pearson_95,
    })
}

/// A polars failure on the in-memory frame: the columns were validated
/// before, so this is not the input's fault.
fn internal(e: PolarsError) -> CampaignStatsError {
    CampaignStatsError::Aggregation {
        message: e.to_string(),
    }
}
