//! One campaign run as one record: what was sampled, how it flew, and whether
//! it met the campaign's success criteria. One Parquet row per `RunRow`.

use gauntlet_engine::control::report::FlightReport;
use serde::{Deserialize, Serialize};

/// A run's record. `parameters` holds every sampled scalar under its column
/// name (the same names, in the same order, for every run of a campaign).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRow {
    /// The campaign's id (its directory name).
    pub campaign_id: String,
    /// Run index, 0-based, unique within the campaign.
    pub run_index: u64,
    /// The run's flight seed (from the campaign seed and the index).
    pub seed: u64,
    /// Sampled scalar parameters, `(column, value)`, in campaign order.
    pub parameters: Vec<(String, f64)>,
    /// How many rotors were failed.
    pub fault_count: u32,
    /// Which (1-based, ascending).
    pub failed_rotors: Vec<u32>,
    /// Their effectiveness after the fault.
    pub fault_severities: Vec<f64>,
    /// Their onsets \[s\].
    pub fault_onsets_s: Vec<f64>,
    /// Controller variant.
    pub variant: String,
    /// `completed`, `diverged`, `crashed`, `left_envelope`, or `panicked`.
    pub outcome: String,
    /// Met every success criterion.
    pub success: bool,
    /// The first criterion missed (or the panic message).
    pub failure_reason: Option<String>,
    /// The flight's metrics; None when the run panicked.
    pub report: Option<FlightReport>,
    /// Wall time of the flight \[ms\].
    pub wall_time_ms: f64,
}
