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
pub fn fly_run(campaign: &Campaign, index: u64, record: Record) -> Result<Flight, ConfigError> {
    fly_plan(&campaign.run(index), record)
}
