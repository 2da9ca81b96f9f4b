//! Which columns a query reads, checked against the parts' schema before
//! anything is read.

use polars::prelude::{DataType, Schema};

use super::CampaignStatsError;

// The column lists come from the run schema, the one definition of the
// campaign Parquet's columns.
pub use gauntlet_engine::campaign::schema::{BARRIERS, DEFAULT_METRICS};
pub(crate) use gauntlet_engine::campaign::schema::{OUTCOME, SUCCESS};

/// A validated query: the group column and the metrics, all present in the
/// schema with usable types.
#[derive(Debug, Clone)]
pub(crate) struct Plan {
    pub by: Option<String>,
    pub metrics: Vec<String>,
}

impl Plan {
    /// Checks `by` and `metrics` against `schema`, and that the columns every
    /// statistic needs are there with the types a campaign part gives them.
    pub fn new(
        schema: &Schema,
        by: Option<&str>,
        metrics: &[String],
    ) -> Result<Self, CampaignStatsError> {
        require(schema, SUCCESS, "Boolean", |t| t.is_bool())?;
        require(schema, OUTCOME, "String (Utf8)", |t| {
            matches!(t, DataType::String)
        })?;
        for (_, column) in BARRIERS {
            require(schema, column, "Float64", is_numeric)?;
        }
        if let Some(by) = by {
            let allowed = || columns_where(schema, is_groupable);
            match schema.get(by) {
                None => {
                    return Err(CampaignStatsError::UnknownGroupColumn {
                        column: by.to_string(),
                        allowed: allowed(),
                    })
                }
                Some(t) if !is_groupable(t) => {
                    return Err(CampaignStatsError::UngroupableColumn {
                        column: by.to_string(),
                        dtype: t.to_string(),
                        allowed: allowed(),
                    })
                }
                Some(_) => {}
            }
        }
        for m in metrics {
            let allowed = || columns_where(schema, is_numeric);
            match schema.get(m) {
                None => {
                    return Err(CampaignStatsError::UnknownMetric {
                        metric: m.clone(),
                        allowed: allowed(),
                    })
                }
                Some(t) if !is_numeric(t) => {
                    return Err(CampaignStatsError::NonNumericMetric {
                        metric: m.clone(),
                        dtype: t.to_string(),
                        allowed: allowed(),
                    })
                }
                Some(_) => {}
            }
        }
        Ok(Self {
            by: by.map(str::to_string),
            metrics: metrics.to_vec(),
        })
    }

    /// The columns to read, each once: success, outcome, the barrier
    /// columns, the group column and the metrics.
    pub fn projection(&self) -> Vec<String> {
        let mut columns: Vec<String> = [SUCCESS, OUTCOME]
            .into_iter()
            .chain(BARRIERS.iter().map(|(_, c)| *c))
            .map(str::to_string)
            .collect();
        for c in self.by.iter().chain(&self.metrics) {
            if !columns.contains(c) {
                columns.push(c.clone());
            }
        }
        columns
    }
}

fn require(
    schema: &Schema,
    column: &str,
    expected: &'static str,
    ok: fn(&DataType) -> bool,
) -> Result<(), CampaignStatsError> {
    let problem = match schema.get(column) {
        Some(t) if ok(t) => return Ok(()),
        Some(t) => format!("has type {t}"),
        None => "missing".to_string(),
    };
    Err(CampaignStatsError::BadRequiredColumn {
        column: column.to_string(),
        problem,
        expected,
    })
}

fn columns_where(schema: &Schema, keep: fn(&DataType) -> bool) -> Vec<String> {
    schema
        .iter()
        .filter(|(_, t)| keep(t))
        .map(|(name, _)| name.to_string())
        .collect()
}

/// Integer and float columns: these can be summarised (as Float64).
fn is_numeric(t: &DataType) -> bool {
    t.is_integer() || t.is_float()
}

/// Types whose values become JSON group keys: booleans, integers, floats,
/// strings, and lists of those (e.g. `failed_rotors`).
fn is_groupable(t: &DataType) -> bool {
    match t {
        DataType::List(inner) => is_scalar_key(inner),
        t => is_scalar_key(t),
    }
}

fn is_scalar_key(t: &DataType) -> bool {
    t.is_bool() || is_numeric(t) || matches!(t, DataType::String)
}
