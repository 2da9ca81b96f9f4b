//! `/metrics` in the Prometheus text format, through prometheus-client:
//! campaigns by status (read from the registry at scrape time), runs
//! completed and failed, and a histogram of run wall times.

use prometheus_client::encoding::text::encode;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{exponential_buckets, Histogram};
use prometheus_client::registry::Registry as PromRegistry;

use crate::registry::{Registry, Status};

type Labels = Vec<(String, String)>;

/// The service's metrics.
pub struct Metrics {
    registry: PromRegistry,
    campaigns: Family<Labels, Gauge>,
    /// Runs finished (successful or not) since the server started.
    pub runs_completed: Counter,
    /// Runs finished that failed a success criterion (or panicked).
    pub runs_failed: Counter,
    /// Wall time of each run, seconds.
    pub run_duration: Histogram,
}

impl Default for Metrics {
    fn default() -> Self {
        let mut registry = PromRegistry::with_prefix("gauntlet");
        let campaigns = Family::<Labels, Gauge>::default();
        let runs_completed = Counter::default();
        let runs_failed = Counter::default();
        // 1 ms to ~9 min: very short test flights to a long paper scenario.
        let run_duration = Histogram::new(exponential_buckets(0.001, 2.0, 20));
        registry.register(
            "campaigns",
            "Campaigns in the registry by status",
            campaigns.clone(),
        );
        registry.register(
            "runs_completed",
            "Runs finished since the server started (successful or not)",
            runs_completed.clone(),
        );
        registry.register(
            "runs_failed",
            "Runs finished since the server started that failed a success criterion or panicked",
            runs_failed.clone(),
        );
        registry.register(
            "run_duration_seconds",
            "Wall time of one run",
            run_duration.clone(),
        );
        Self {
            registry,
            campaigns,
            runs_completed,
            runs_failed,
            run_duration,
        }
    }
}

impl Metrics {
    /// The text exposition, with the campaign gauges refreshed from `registry`.
    pub fn render(&self, registry: &Registry) -> anyhow::Result<String> {
        let counts = registry.count_by_status()?;
        for status in Status::ALL {
            let n = counts
                .iter()
                .find(|(s, _)| *s == status)
                .map_or(0, |(_, n)| *n);
            self.campaigns
                .get_or_create(&vec![("status".to_string(), status.as_str().to_string())])
                .set(n as i64);
        }
        let mut out = String::new();
        encode(&mut out, &self.registry)?;
        Ok(out)
    }
}
