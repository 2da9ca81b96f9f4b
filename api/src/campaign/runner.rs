//! Flies a campaign's missing runs on a dedicated rayon pool, a bounded window
//! at a time, each window written as one part. A run that panics or cannot be
//! set up becomes a row saying so; the campaign goes on.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use gauntlet_engine::campaign::spec::{Campaign, RunPlan};
use gauntlet_engine::control::closed_loop::FlightSetup;
use gauntlet_engine::control::report::FlightReport;
use rayon::prelude::*;

use crate::campaign::parquet_io::write_part;
use crate::campaign::row::RunRow;
use crate::campaign::store::{now_unix_s, CampaignDir, CampaignMeta};

/// How one run is flown: the real closed loop, or (in tests) a stand-in.
pub type FlyFn = dyn Fn(&RunPlan) -> Result<FlightReport, String> + Sync;

/// The real flight: set up the run's scenario and fly it with its seed.
pub fn fly_plan(plan: &RunPlan) -> Result<FlightReport, String> {
    let setup = FlightSetup::new(&plan.scenario).map_err(|e| format!("setup failed: {e}"))?;
    Ok(setup.fly(plan.seed, None))
}

/// Runs per part: the bounded in-flight window.
pub const WINDOW: usize = 128;

/// Progress callbacks (runs done so far, failures so far).
pub trait Progress: Sync {
    /// One more run finished.
    fn tick(&self, done: u64, failed: u64);
}

/// Flies one run into its row, isolating panics.
pub fn run_one(campaign: &Campaign, id: &str, index: u64, fly: &FlyFn) -> RunRow {
    let plan = campaign.run(index);
    let start = Instant::now();
    let result = catch_unwind(AssertUnwindSafe(|| fly(&plan)));
    let wall_time_ms = start.elapsed().as_secs_f64() * 1e3;
    let (outcome, report, success, failure_reason) = match result {
        Ok(Ok(report)) => {
            let (ok, why) = campaign.spec.success.judge(&report);
            (report.outcome.as_str().to_string(), Some(report), ok, why)
        }
        Ok(Err(message)) => ("setup_failed".to_string(), None, false, Some(message)),
        Err(panic) => {
            let message = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "panic without a message".into());
            (
                "panicked".to_string(),
                None,
                false,
                Some(format!("panicked: {message}")),
            )
        }
    };
    RunRow {
        campaign_id: id.to_string(),
        run_index: index,
        seed: plan.seed,
        parameters: plan
            .parameters
            .iter()
            .map(|(n, v)| (n.to_string(), *v))
            .collect(),
        fault_count: plan.failed_rotors.len() as u32,
        failed_rotors: plan.failed_rotors.iter().map(|&r| r as u32).collect(),
        fault_severities: plan.fault_severities.clone(),
        fault_onsets_s: plan.fault_onsets_s.clone(),
        variant: plan.variant.clone(),
        outcome,
        success,
        failure_reason,
        report,
        wall_time_ms,
    }
}

/// Flies every run not yet recorded in `dir`, `threads` at a time, stopping
/// (after writing what has finished) when `cancel` is set. Updates and
/// returns the metadata.
pub fn run_missing(
    dir: &CampaignDir,
    mut meta: CampaignMeta,
    campaign: &Campaign,
    threads: usize,
    cancel: &AtomicBool,
    progress: &dyn Progress,
    fly: &FlyFn,
) -> anyhow::Result<CampaignMeta> {
    dir.remove_partials()?;
    let recorded = dir.recorded()?;
    let missing: Vec<u64> = (0..campaign.spec.runs)
        .filter(|i| !recorded.contains(i))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .thread_name(|i| format!("gauntlet-sim-{i}"))
        .build()?;
    let done = AtomicU64::new(meta.counts.done);
    let failed = AtomicU64::new(meta.counts.failed);
    meta.status = "running".into();
    dir.write_meta(&meta)?;
    for window in missing.chunks(WINDOW) {
        if cancel.load(Ordering::SeqCst) {
            break;
        }
        let mut rows: Vec<RunRow> = pool.install(|| {
            window
                .par_iter()
                .filter_map(|&i| {
                    if cancel.load(Ordering::SeqCst) {
                        return None; // not started: left for `resume`
                    }
                    let row = run_one(campaign, &meta.id, i, fly);
                    let f = if row.success {
                        failed.load(Ordering::SeqCst)
                    } else {
                        failed.fetch_add(1, Ordering::SeqCst) + 1
                    };
                    let d = done.fetch_add(1, Ordering::SeqCst) + 1;
                    progress.tick(d, f);
                    Some(row)
                })
                .collect()
        });
        if rows.is_empty() {
            continue;
        }
        rows.sort_by_key(|r| r.run_index);
        write_part(&dir.next_part_path()?, &rows)?;
        meta.counts.done = done.load(Ordering::SeqCst);
        meta.counts.failed = failed.load(Ordering::SeqCst);
        dir.write_meta(&meta)?;
    }
    let complete = dir.recorded()?.len() as u64 == campaign.spec.runs;
    meta.status = if complete {
        "completed".into()
    } else {
        "cancelled".into()
    };
    if complete {
        meta.finished_at_unix_s = Some(now_unix_s());
    }
    dir.write_meta(&meta)?;
    Ok(meta)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::store::Counts;
    use gauntlet_engine::campaign::spec::CampaignSpec;
    use gauntlet_engine::control::scenario::Scenario;

    struct Quiet;
    impl Progress for Quiet {
        fn tick(&self, _: u64, _: u64) {}
    }

    #[test]
    fn a_panicking_run_becomes_a_row_and_the_campaign_goes_on() {
        let mut base = Scenario::default();
        base.duration_s = 1.0;
        let spec: CampaignSpec =
            toml::from_str("name = \"p\"\nseed = 3\nruns = 6\nscenario = \"inline-test\"\n")
                .unwrap();
        let campaign = Campaign::new(spec.clone(), base).unwrap();
        let root = std::env::temp_dir().join(format!("gauntlet-panic-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let meta = CampaignMeta {
            id: "p".into(),
            spec,
            scenario_source: "inline".into(),
            status: "running".into(),
            engine_version: "test".into(),
            git_revision: None,
            started_at_unix_s: 0,
            finished_at_unix_s: None,
            counts: Counts {
                total: 6,
                done: 0,
                failed: 0,
            },
        };
        let dir = CampaignDir::create(&root, &meta).unwrap();
        let fly = |plan: &RunPlan| -> Result<FlightReport, String> {
            if plan.index == 4 {
                panic!("injected failure in run 4");
            }
            fly_plan(plan)
        };
        let meta = run_missing(
            &dir,
            meta,
            &campaign,
            2,
            &AtomicBool::new(false),
            &Quiet,
            &fly,
        )
        .unwrap();
        assert_eq!(meta.status, "completed");
        let rows = crate::campaign::parquet_io::read_part(&dir.parts().unwrap()[0]).unwrap();
        assert_eq!(rows.len(), 6);
        let bad = &rows[4];
        assert_eq!(
            (bad.outcome.as_str(), bad.success, bad.report.is_none()),
            ("panicked", false, true)
        );
        assert!(bad
            .failure_reason
            .as_deref()
            .unwrap()
            .contains("injected failure in run 4"));
        assert!(rows
            .iter()
            .filter(|r| r.run_index != 4)
            .all(|r| r.report.is_some()));
        std::fs::remove_dir_all(&root).ok();
    }
}
