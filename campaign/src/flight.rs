//! The one way to fly one flight: a scenario with a seed, or run k of a
//! campaign, with its time series when asked. `gauntlet fly`, `campaign
//! replay`, the runner and the service's `/timeseries` all fly through here,
//! so they cannot disagree.

use std::time::Instant;

use gauntlet_engine::campaign::spec::{Campaign, RunPlan};
use gauntlet_engine::control::closed_loop::FlightSetup;
use gauntlet_engine::control::report::FlightReport;
use gauntlet_engine::control::scenario::Scenario;
use gauntlet_engine::control::timeseries::Timeseries;
use gauntlet_engine::ConfigError;

use crate::store::CampaignDir;

/// Whether to record the time series.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Record {
    /// The report only (campaign runs).
    ReportOnly,
    /// The report and every signal at the inner loop's rate.
    Timeseries,
}

/// A flown flight.
#[derive(Debug, Clone)]
pub struct Flight {
    /// Its metrics and outcome.
    pub report: FlightReport,
    /// Its time series, when recorded.
    pub timeseries: Option<Timeseries>,
    /// Wall time of the flight alone (set-up excluded) \[s\].
    pub wall_time_s: f64,
}

/// Flies `scenario` with `seed`. The error is the scenario's set-up error
/// (a vehicle that cannot trim, say): the flight itself never fails, it ends
/// with an outcome.
pub fn fly_scenario(scenario: &Scenario, seed: u64, record: Record) -> Result<Flight, ConfigError> {
    let setup = FlightSetup::new(scenario)?;
    let mut ts = (record == Record::Timeseries)
        .then(|| Timeseries::new(setup.plant().vehicle.rotor_count()));
    let start = Instant::now();
    let report = setup.fly(seed, ts.as_mut());
    Ok(Flight {
        report,
        timeseries: ts,
        wall_time_s: start.elapsed().as_secs_f64(),
    })
}

/// Flies a run's plan (its scenario with its seed).
pub fn fly_plan(plan: &RunPlan, record: Record) -> Result<Flight, ConfigError> {
    fly_scenario(&plan.scenario, plan.seed, record)
}

/// Flies run `index` of `campaign`: the same flight its row records, bit for bit.
/// For a `[rare_event]` campaign use [`fly_stored_run`]: its runs follow
/// from their rows, not from the index.
pub fn fly_run(campaign: &Campaign, index: u64, record: Record) -> Result<Flight, ConfigError> {
    fly_plan(&campaign.run(index), record)
}

/// Run `index`'s plan: from (seed, index) for a plain campaign; from its
/// stored row (`rare_stratum`, `rare_u`, `seed`) for a `[rare_event]` one,
/// whose runs were drawn by its estimators. Errors when a rare-event run is
/// not stored or its row does not fit the campaign.
pub fn stored_plan(campaign: &Campaign, dir: &CampaignDir, index: u64) -> anyhow::Result<RunPlan> {
    let Some(plan) = campaign.rare_plan() else {
        return Ok(campaign.run(index));
    };
    let row = dir.row(index)?.ok_or_else(|| {
        anyhow::anyhow!(
            "run {index} is not recorded: a [rare_event] campaign's runs are drawn by its              estimators, so only recorded runs can be replayed"
        )
    })?;
    let tag = row
        .rare
        .as_ref()
        .ok_or_else(|| anyhow::anyhow!("run {index}'s row has no rare_* columns"))?;
    let stratum = plan
        .strata
        .iter()
        .find(|s| s.index == tag.stratum)
        .ok_or_else(|| {
            anyhow::anyhow!(
                "run {index} names stratum {}, which the campaign does not have",
                tag.stratum
            )
        })?;
    if tag.u.len() != stratum.dim() {
        anyhow::bail!(
            "run {index}'s rare_u has {} coordinates; stratum {} has {}",
            tag.u.len(),
            stratum.index,
            stratum.dim()
        );
    }
    Ok(campaign.run_rare(index, &stratum.faults, &stratum.dims, &tag.u, row.seed))
}

/// Flies run `index` as its row records it ([`stored_plan`]).
pub fn fly_stored_run(
    campaign: &Campaign,
    dir: &CampaignDir,
    index: u64,
    record: Record,
) -> anyhow::Result<Flight> {
    Ok(fly_plan(&stored_plan(campaign, dir, index)?, record)?)
}
