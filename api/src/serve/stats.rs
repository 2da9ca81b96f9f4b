//! `/stats`: a campaign's statistics over the parts written so far, cached
//! per (campaign, query, set of part files) so that repeated queries on a
//! large campaign cost a lookup until a new part appears.
//!
//! The statistics follow the definitions of `gauntlet-reports`'
//! `campaign_stats` (branch `stats`, polars over the Parquet), with the same
//! JSON shape; until that function is merged they are computed here from the
//! decoded rows with the crate's `wilson`/`clopper_pearson`/`summarize`.

use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use gauntlet_reports::{proportion, summarize, IntervalMethod, Summary};
use serde::Serialize;
use serde_json::Value;

use super::rows::{cell, column_names, number, resolve, ColumnRef};
use crate::campaign::parquet_io::read_part;
use crate::campaign::row::RunRow;

/// The metrics summarised when a query names none.
pub const DEFAULT_METRICS: [&str; 8] = [
    "rrmse_pos_pct",
    "rrmse_att_pct",
    "mae_z_m",
    "max_cross_track_m",
    "control_effort_n",
    "nmauee_inner_pct",
    "fdd_detect_s",
    "wall_time_ms",
];

/// What to compute.
#[derive(Debug, Clone, Default, PartialEq, Eq, Hash)]
pub struct StatsQuery {
    pub by: Option<String>,
    pub metrics: Option<Vec<String>>,
    pub clopper_pearson: bool,
}

/// Why a query cannot be answered.
#[derive(Debug, thiserror::Error)]
pub enum StatsError {
    /// The query names a column the campaign does not have (or cannot use).
    #[error("{0}")]
    BadColumn(String),
    /// A part could not be read.
    #[error("{0:#}")]
    Io(anyhow::Error),
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RateStats {
    pub count: u64,
    pub rate: Option<f64>,
    pub wilson_95: Option<[f64; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub clopper_pearson_95: Option<[f64; 2]>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupStats {
    pub key: Value,
    pub runs: u64,
    pub success: RateStats,
    pub barrier_violation: BTreeMap<String, RateStats>,
    pub outcomes: BTreeMap<String, u64>,
    pub metrics: BTreeMap<String, Summary>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CampaignStats {
    pub runs: u64,
    pub all: GroupStats,
    pub by: Option<String>,
    pub groups: Vec<GroupStats>,
}

/// The statistics of the rows in `parts`.
pub fn campaign_stats(parts: &[PathBuf], query: &StatsQuery) -> Result<CampaignStats, StatsError> {
    let mut rows: Vec<RunRow> = Vec::new();
    for p in parts {
        rows.extend(read_part(p).map_err(StatsError::Io)?);
    }
    let metrics: Vec<String> = query
        .metrics
        .clone()
        .unwrap_or_else(|| DEFAULT_METRICS.iter().map(|m| m.to_string()).collect());
    let params: Vec<String> = rows
        .first()
        .map(|r| r.parameters.iter().map(|(n, _)| n.clone()).collect())
        .unwrap_or_default();
    let names = column_names(&params);
    // Without rows there is no schema to check names against (as in
    // gauntlet-reports): an empty answer, not an error.
    let check = !rows.is_empty();
    let by = match &query.by {
        Some(b) => match resolve(b, &params) {
            Some(c) => Some(c),
            None if !check => None,
            None => {
                return Err(StatsError::BadColumn(format!(
                    "group column `{b}`: no such column in the campaign's parts; allowed: {}",
                    names.join(", ")
                )))
            }
        },
        None => None,
    };
    let numeric: Vec<String> = names
        .iter()
        .filter(|n| resolve(n, &params).is_some_and(|c| c.is_numeric()))
        .cloned()
        .collect();
    let mut metric_cols = Vec::new();
    for m in &metrics {
        match resolve(m, &params) {
            Some(c) if c.is_numeric() => metric_cols.push((m.clone(), Some(c))),
            Some(_) if check => {
                return Err(StatsError::BadColumn(format!(
                    "metric `{m}` is not a number: metrics must be integer or float columns; allowed: {}",
                    numeric.join(", ")
                )))
            }
            None if check => {
                return Err(StatsError::BadColumn(format!(
                    "metric `{m}`: no such column in the campaign's parts; allowed (numeric columns): {}",
                    numeric.join(", ")
                )))
            }
            _ => metric_cols.push((m.clone(), None)),
        }
    }
    let cp = query.clopper_pearson;
    let all_refs: Vec<&RunRow> = rows.iter().collect();
    let all = group(Value::Null, &all_refs, &metric_cols, cp).map_err(StatsError::Io)?;
    let mut groups = Vec::new();
    if let Some(col) = by {
        let mut keyed: Vec<(Value, Vec<&RunRow>)> = Vec::new();
        let mut index: HashMap<String, usize> = HashMap::new();
        for r in &rows {
            let k = cell(r, col);
            let ks = k.to_string();
            let i = *index.entry(ks).or_insert_with(|| {
                keyed.push((k, Vec::new()));
                keyed.len() - 1
            });
            keyed[i].1.push(r);
        }
        keyed.sort_by(|a, b| key_order(&a.0, &b.0));
        for (k, rs) in keyed {
            groups.push(group(k, &rs, &metric_cols, cp).map_err(StatsError::Io)?);
        }
    }
    Ok(CampaignStats {
        runs: rows.len() as u64,
        all,
        by: query.by.clone(),
        groups,
    })
}

/// Natural order of group keys: numbers by value, strings by bytes, false
/// before true, lists element by element (a prefix first), null last.
fn key_order(a: &Value, b: &Value) -> std::cmp::Ordering {
    use std::cmp::Ordering::*;
    match (a, b) {
        (Value::Null, Value::Null) => Equal,
        (Value::Null, _) => Greater,
        (_, Value::Null) => Less,
        (Value::Number(x), Value::Number(y)) => {
            x.as_f64().partial_cmp(&y.as_f64()).unwrap_or(Equal)
        }
        (Value::String(x), Value::String(y)) => x.as_bytes().cmp(y.as_bytes()),
        (Value::Bool(x), Value::Bool(y)) => x.cmp(y),
        (Value::Array(x), Value::Array(y)) => {
            for (p, q) in x.iter().zip(y) {
                let o = key_order(p, q);
                if o != Equal {
                    return o;
                }
            }
            x.len().cmp(&y.len())
        }
        _ => a.to_string().cmp(&b.to_string()),
    }
}

fn rate(k: u64, n: u64, cp: bool) -> anyhow::Result<RateStats> {
    if n == 0 {
        return Ok(RateStats {
            count: k,
            rate: None,
            wilson_95: None,
            clopper_pearson_95: None,
        });
    }
    let w = proportion(k, n, 0.95, IntervalMethod::Wilson)?;
    let c = if cp {
        let c = proportion(k, n, 0.95, IntervalMethod::ClopperPearson)?;
        Some([c.lower, c.upper])
    } else {
        None
    };
    Ok(RateStats {
        count: k,
        rate: Some(w.estimate),
        wilson_95: Some([w.lower, w.upper]),
        clopper_pearson_95: c,
    })
}

fn group(
    key: Value,
    rows: &[&RunRow],
    metrics: &[(String, Option<ColumnRef>)],
    cp: bool,
) -> anyhow::Result<GroupStats> {
    let n = rows.len() as u64;
    let successes = rows.iter().filter(|r| r.success).count() as u64;
    let mut barrier_violation = BTreeMap::new();
    for h in ["h1", "h2", "h3", "h4"] {
        let col = resolve(&format!("{h}_violation_s"), &[]).expect("a fixed column");
        // Null (no report) and NaN are not violations (NaN > 0 is false).
        let k = rows.iter().filter(|r| number(r, col) > 0.0).count() as u64;
        barrier_violation.insert(h.to_string(), rate(k, n, cp)?);
    }
    let mut outcomes = BTreeMap::new();
    for r in rows {
        *outcomes.entry(r.outcome.clone()).or_insert(0u64) += 1;
    }
    let mut out_metrics = BTreeMap::new();
    for (name, col) in metrics {
        let values: Vec<f64> = match col {
            Some(c) => rows.iter().map(|r| number(r, *c)).collect(),
            None => Vec::new(),
        };
        out_metrics.insert(name.clone(), summarize(&values));
    }
    Ok(GroupStats {
        key,
        runs: n,
        success: rate(successes, n, cp)?,
        barrier_violation,
        outcomes,
        metrics: out_metrics,
    })
}

/// Results by (campaign, query), valid while the campaign's part files are
/// the same (parts are written once and never changed, so their names are
/// the identity of their content).
#[derive(Default)]
pub struct StatsCache {
    entries: Mutex<HashMap<CacheKey, (Vec<PathBuf>, Arc<CampaignStats>)>>,
}

/// (campaign id, query).
type CacheKey = (String, StatsQuery);

impl StatsCache {
    pub fn get(&self, id: &str, q: &StatsQuery, parts: &[PathBuf]) -> Option<Arc<CampaignStats>> {
        let entries = self.entries.lock().unwrap_or_else(|p| p.into_inner());
        entries
            .get(&(id.to_string(), q.clone()))
            .filter(|(p, _)| p.as_slice() == parts)
            .map(|(_, s)| s.clone())
    }

    pub fn put(&self, id: &str, q: &StatsQuery, parts: Vec<PathBuf>, s: Arc<CampaignStats>) {
        let mut entries = self.entries.lock().unwrap_or_else(|p| p.into_inner());
        entries.insert((id.to_string(), q.clone()), (parts, s));
    }
}
