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
/// the identity of their content). At most [`StatsCache::CAPACITY`] entries:
/// every distinct query is a new entry, and an entry of a 100 000-run
/// campaign holds ~800 part paths, so an unbounded cache would grow with
/// whatever queries clients send. The least recently used entry goes first.
#[derive(Default)]
pub struct StatsCache {
    entries: Mutex<Entries>,
}

#[derive(Default)]
struct Entries {
    map: HashMap<CacheKey, Entry>,
    /// Incremented on every get and put: the recency order.
    clock: u64,
}

struct Entry {
    parts: Vec<PathBuf>,
    stats: Arc<CampaignStats>,
    last_used: u64,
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
    /// Entries kept (campaigns × queries).
    pub const CAPACITY: usize = 64;

    /// The cached statistics of `id` for `q`, if computed over exactly `parts`.
    pub fn get(&self, id: &str, q: &StatsQuery, parts: &[PathBuf]) -> Option<Arc<CampaignStats>> {
        let mut guard = self.entries.lock().unwrap_or_else(|p| p.into_inner());
        let entries = &mut *guard;
        entries.clock += 1;
        let e = entries.map.get_mut(&key(id, q))?;
        if e.parts.as_slice() != parts {
            return None;
        }
        e.last_used = entries.clock;
        Some(e.stats.clone())
    }

    /// Records the statistics of `id` for `q` over `parts`, evicting the
    /// least recently used entry when full.
    pub fn put(&self, id: &str, q: &StatsQuery, parts: Vec<PathBuf>, s: Arc<CampaignStats>) {
        let mut guard = self.entries.lock().unwrap_or_else(|p| p.into_inner());
        let entries = &mut *guard;
        entries.clock += 1;
        let k = key(id, q);
        if !entries.map.contains_key(&k) && entries.map.len() >= Self::CAPACITY {
            let oldest = entries
                .map
                .iter()
                .min_by_key(|(_, e)| e.last_used)
                .map(|(k, _)| k.clone());
            if let Some(oldest) = oldest {
                entries.map.remove(&oldest);
            }
        }
        entries.map.insert(
            k,
            Entry {
                parts,
                stats: s,
                last_used: entries.clock,
            },
        );
    }

    #[cfg(test)]
    fn len(&self) -> usize {
        self.entries
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .map
            .len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn query(metric: usize) -> StatsQuery {
        StatsQuery {
            metrics: Some(vec![format!("m{metric}")]),
            ..StatsQuery::default()
        }
    }

    #[test]
    fn the_cache_keeps_the_most_recently_used_entries() {
        let cache = StatsCache::default();
        let stats = Arc::new(campaign_stats(&[], &StatsQuery::default()).unwrap());
        let parts = vec![PathBuf::from("runs/part-00000.parquet")];
        for i in 0..StatsCache::CAPACITY {
            cache.put("c", &query(i), parts.clone(), stats.clone());
        }
        // Query 0 is used again, so query 1 is now the least recently used.
        assert!(cache.get("c", &query(0), &parts).is_some());
        cache.put(
            "c",
            &query(StatsCache::CAPACITY),
            parts.clone(),
            stats.clone(),
        );
        assert_eq!(cache.len(), StatsCache::CAPACITY);
        assert!(cache.get("c", &query(1), &parts).is_none(), "evicted");
        assert!(cache.get("c", &query(0), &parts).is_some());
        assert!(cache
            .get("c", &query(StatsCache::CAPACITY), &parts)
            .is_some());
        // Replacing an entry does not evict another.
        cache.put("c", &query(0), parts.clone(), stats.clone());
        assert_eq!(cache.len(), StatsCache::CAPACITY);
        assert!(cache.get("c", &query(2), &parts).is_some());
        // A new part invalidates an entry.
        let more = vec![parts[0].clone(), PathBuf::from("runs/part-00001.parquet")];
        assert!(cache.get("c", &query(0), &more).is_none());
    }
}
