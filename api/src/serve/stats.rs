//! `/stats`: a campaign's statistics over the parts written so far, computed
//! by `gauntlet-reports`' [`campaign_stats`] (polars over the Parquet, the
//! same code as `gauntlet campaign summary`), and cached per (campaign,
//! query, set of part files) so that repeated queries on a large campaign
//! cost a lookup until a new part appears.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

pub use gauntlet_reports::{campaign_stats, CampaignStats, CampaignStatsError, StatsQuery};

/// Whether an error is the query's fault (a column the campaign does not
/// have, or cannot use): 400. Anything else is the server's: 500.
pub fn is_bad_column(err: &CampaignStatsError) -> bool {
    matches!(
        err,
        CampaignStatsError::UnknownGroupColumn { .. }
            | CampaignStatsError::UngroupableColumn { .. }
            | CampaignStatsError::UnknownMetric { .. }
            | CampaignStatsError::NonNumericMetric { .. }
    )
}

/// Results by (campaign, query), valid while the campaign's part files are
/// the same (parts are written once and never changed, so their names are
/// the identity of their content).
#[derive(Default)]
pub struct StatsCache {
    entries: Mutex<HashMap<CacheKey, (Vec<PathBuf>, Arc<CampaignStats>)>>,
}

/// (campaign id, the query as JSON: `StatsQuery` is not `Hash`).
type CacheKey = (String, String);

fn key(id: &str, q: &StatsQuery) -> CacheKey {
    (
        id.to_string(),
        serde_json::to_string(q).unwrap_or_else(|_| format!("{q:?}")),
    )
}

impl StatsCache {
    /// The cached statistics of `id` for `q`, if computed over exactly `parts`.
    pub fn get(&self, id: &str, q: &StatsQuery, parts: &[PathBuf]) -> Option<Arc<CampaignStats>> {
        let entries = self.entries.lock().unwrap_or_else(|p| p.into_inner());
        entries
            .get(&key(id, q))
            .filter(|(p, _)| p.as_slice() == parts)
            .map(|(_, s)| s.clone())
    }

    /// Records the statistics of `id` for `q` over `parts`.
    pub fn put(&self, id: &str, q: &StatsQuery, parts: Vec<PathBuf>, s: Arc<CampaignStats>) {
        let mut entries = self.entries.lock().unwrap_or_else(|p| p.into_inner());
        entries.insert(key(id, q), (parts, s));
    }
}
