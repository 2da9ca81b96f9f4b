//! The campaign spec (issue #4): a base scenario, dispersions, a sampling
//! plan, success criteria and a number of runs — and how run i's scenario
//! follows from (campaign seed, i) alone.

use serde::{Deserialize, Serialize};

pub use crate::campaign::dispersion::Dispersions;
use crate::campaign::dispersion::{sampling_dim, DISPERSIONS, FIRST_ENTRIES};
use crate::campaign::distribution::{Distribution, Range};
pub use crate::campaign::rare_event::RareEventSpec;
use crate::campaign::rare_event::{
    count_pmf, InputStratum, RarePlan, StratumFaults, TurbulenceLayout,
};
use crate::campaign::sampling::saltelli::SaltelliPlan;
use crate::campaign::sampling::{run_seed, SamplingMethod, SamplingPlan};
pub use crate::campaign::stopping::{StopRule, StopSpec};
pub use crate::campaign::verdict::{Failed, Metric, Verdict};
use crate::config_error::{non_negative, ConfigError};
use crate::control::allocation::AllocationMode;
use crate::control::outer::OuterLaw;
use crate::control::report::{FlightOutcome, FlightReport};
use crate::control::scenario::Scenario;
use crate::faults::{FaultEvent, FlownFaults};
use crate::wind::turbulence_inputs::TurbulenceInputs;

/// A campaign, as read from TOML or JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignSpec {
    /// Name, shown in reports.
    pub name: String,
    /// The campaign seed: with the run index, all a run's randomness.
    pub seed: u64,
    /// Number of runs (≥ 1).
    pub runs: u64,
    /// The base scenario: a name resolved against the campaigns directory
    /// (`paper/s3` → `<dir>/paper/s3.toml`) or a scenario given inline.
    pub scenario: ScenarioSource,
    /// How the unit-cube points are drawn.
    #[serde(default = "default_sampling")]
    pub sampling: SamplingMethod,
    /// Dispersed parameters (keys: `campaign::dispersion::NAMES`).
    #[serde(default)]
    pub dispersions: Dispersions,
    /// Dispersed actuator faults: replacing the base scenario's faults when
    /// given, or added to them with `scenario_faults = "keep"`.
    #[serde(default)]
    pub faults: Option<FaultDispersion>,
    /// Controller variants as a factor (see [`Design`] for how they share
    /// the sample points).
    #[serde(default)]
    pub variants: Vec<Variant>,
    /// How the variants share the sample points. Absent in a spec: crossed
    /// when there are variants ([`Campaign::new`] writes it in, so
    /// `campaign.json` always says which design it flew).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design: Option<Design>,
    /// What makes a run a success.
    #[serde(default)]
    pub success: SuccessCriteria,
    /// A claim on the failure rate to decide while flying: the campaign
    /// stops once it is decided, `runs` being the cap ([`StopSpec`]).
    /// [`Campaign::new`] writes the rule's defaults in.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop: Option<StopSpec>,
    /// What the `margin` column measures (absent: the success criteria's
    /// margin; [`crate::campaign::margin`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub margin: Option<crate::campaign::margin::MarginSpec>,
    /// Estimate a small failure probability by subset simulation or
    /// importance sampling instead of i.i.d. runs, `runs` being the budget
    /// ([`crate::campaign::rare_event`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rare_event: Option<RareEventSpec>,
}

/// How `[[variants]]` share the sample points.
///
/// Run-index layout, with V variants: **crossed**, run i flies sample point
/// i / V (its parameters, faults and flight seed) with variant i mod V, so
/// runs V·s … V·s + V − 1 are sample s flown by every variant, in
/// `[[variants]]` order, and `runs` must be a multiple of V; the sampling
/// plan (Sobol, Latin hypercube) stratifies the runs / V sample points.
/// **Cycled**, run i flies sample point i with variant i mod V: no two
/// variants see the same point. Without variants both are the same: run i
/// flies sample i.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Design {
    /// Every sample point flown by every variant with the same flight seed:
    /// comparisons of variants within the campaign are paired.
    Crossed,
    /// Run i flies sample i with variant i mod V (the layout before designs
    /// existed; a `campaign.json` without `design` means this).
    Cycled,
}

fn default_sampling() -> SamplingMethod {
    SamplingMethod::MonteCarlo
}

/// Where the base scenario comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ScenarioSource {
    /// A scenario file's name relative to the campaigns directory, without `.toml`.
    Named(String),
    /// A scenario written into the spec.
    Inline(Box<Scenario>),
}

/// How many rotors fail, which, how badly, when and how.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultDispersion {
    /// How many rotors fail (an integer distribution, e.g. `int_range` 0..=2).
    /// Ignored by `every_combination`, where the combination decides.
    #[serde(default = "no_faults")]
    pub count: Distribution,
    /// Which rotors.
    #[serde(default)]
    pub which: RotorSelection,
    /// Effectiveness after the fault, α ∈ [0, 1] (0 = total loss).
    #[serde(default = "total_loss")]
    pub severity: Distribution,
    /// Onset \[s\].
    pub onset_s: Distribution,
    /// Step, or a linear ramp from 1 to the severity.
    #[serde(default)]
    pub shape: FaultShape,
    /// What happens to the base scenario's own fault events: `replace` (the
    /// default) flies only the dispersed faults; `keep` flies the base events
    /// followed by the dispersed ones. Merging is concatenating the two event
    /// lists, so a rotor faulted by both follows `FaultSchedule`'s rule: the
    /// event that started last at or before t decides α_j(t), and of events
    /// starting at the same instant the dispersed one (listed later) decides.
    #[serde(default, skip_serializing_if = "ScenarioFaults::is_replace")]
    pub scenario_faults: ScenarioFaults,
}

/// `faults.scenario_faults`: whether the base scenario's fault events are flown too.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScenarioFaults {
    /// Only the dispersed faults are flown (the base scenario's are dropped).
    #[default]
    Replace,
    /// The base scenario's events are flown, then the dispersed ones.
    Keep,
}

impl ScenarioFaults {
    /// True for the default, `replace` (left out when a spec is written).
    pub fn is_replace(&self) -> bool {
        *self == Self::Replace
    }
}

fn no_faults() -> Distribution {
    Distribution::Fixed { value: 0.0 }
}

fn total_loss() -> Distribution {
    Distribution::Fixed { value: 0.0 }
}

/// Which rotors a run's faults hit.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum RotorSelection {
    /// Drawn uniformly without replacement.
    #[default]
    Uniform,
    /// One of these sets (1-based rotor numbers), equally likely; `count` is ignored.
    Sets(Vec<Vec<usize>>),
    /// Every combination of k rotors for each k listed, enumerated in order by
    /// run index (cycling if there are more runs); `count` is ignored.
    EveryCombination(Vec<usize>),
}

/// Time profile of a fault.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FaultShape {
    /// α jumps at the onset.
    #[default]
    Step,
    /// α falls linearly from 1 to the severity over `duration_s`.
    Ramp {
        /// Ramp length \[s\] (> 0).
        duration_s: f64,
    },
}

/// One controller variant of the factor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    /// Its name in the `variant` column.
    pub name: String,
    /// Outer-loop law, if it differs from the base scenario's.
    #[serde(default)]
    pub outer_law: Option<OuterLaw>,
    /// Allocation, if it differs.
    #[serde(default)]
    pub allocation: Option<AllocationMode>,
    /// `[controller] allocation_saturation`, if it differs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub allocation_saturation: Option<crate::control::allocation::Saturation>,
    /// Safety filter(s), if they differ from the base scenario's: "paper",
    /// "outer", "both" or "off"; `true` and `false` (the older spelling)
    /// mean "paper" and "off". Sets both `[safety] filter` and `enabled`.
    #[serde(default, deserialize_with = "filter_selection_or_bool")]
    pub safety_filter: Option<crate::control::outer_safety::FilterSelection>,
    /// `[safety] rate_priority` for this variant, if it differs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_priority: Option<f64>,
    /// `[safety] altitude_rate_governor` for this variant (a fraction of
    /// the rate limits), if it differs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub altitude_rate_governor: Option<f64>,
    /// `[safety] vertical_eso_bandwidth_rad_s` for this variant, if it differs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vertical_eso_bandwidth_rad_s: Option<f64>,
    /// `[safety] vertical_command` for this variant, if it differs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vertical_command: Option<crate::control::safety::VerticalCommand>,
    /// `[safety] vertical_uncertainty_bound_m_s2` (δ₂, the vertical rows'
    /// margin for the disturbance estimate's error) for this variant, if
    /// it differs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vertical_uncertainty_bound_m_s2: Option<f64>,
    /// `[safety] horizontal_eso_bandwidth_rad_s` (the outer filter's own
    /// horizontal ESO) for this variant, if it differs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub horizontal_eso_bandwidth_rad_s: Option<f64>,
    /// `[safety] corridor_projection` ("held" or "moving") for this
    /// variant, if it differs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corridor_projection: Option<crate::control::safety::CorridorProjection>,
    /// `[safety] release_dwell_s` for this variant, if it differs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub release_dwell_s: Option<f64>,
    /// `[safety] updraft_escape_m_s2` for this variant, if it differs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub updraft_escape_m_s2: Option<f64>,
    /// `[safety] updraft_escape_max_s` for this variant, if it differs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub updraft_escape_max_s: Option<f64>,
}

impl Variant {
    /// Sets what the variant changes of `[safety]`.
    fn apply_safety(&self, safety: &mut crate::control::safety::SafetyConfig) {
        if let Some(selection) = self.safety_filter {
            safety.select_filter(selection);
        }
        if let Some(w) = self.rate_priority {
            safety.rate_priority = w;
        }
        if let Some(f) = self.altitude_rate_governor {
            safety.altitude_rate_governor = Some(f);
        }
        if let Some(w) = self.vertical_eso_bandwidth_rad_s {
            safety.vertical_eso_bandwidth_rad_s = Some(w);
        }
        if let Some(v) = self.vertical_command {
            safety.vertical_command = v;
        }
        if let Some(d) = self.vertical_uncertainty_bound_m_s2 {
            safety.vertical_uncertainty_bound_m_s2 = d;
        }
        if let Some(w) = self.horizontal_eso_bandwidth_rad_s {
            safety.horizontal_eso_bandwidth_rad_s = Some(w);
        }
        if let Some(p) = self.corridor_projection {
            safety.corridor_projection = p;
        }
        if let Some(t) = self.release_dwell_s {
            safety.release_dwell_s = Some(t);
        }
        if let Some(a) = self.updraft_escape_m_s2 {
            safety.updraft_escape_m_s2 = Some(a);
        }
        if let Some(t) = self.updraft_escape_max_s {
            safety.updraft_escape_max_s = t;
        }
    }
}

/// A variant's `safety_filter`: a selection's name, or a bool (true ≡
/// "paper", false ≡ "off"), or null.
fn filter_selection_or_bool<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<Option<crate::control::outer_safety::FilterSelection>, D::Error> {
    use crate::control::outer_safety::FilterSelection;
    struct V;
    impl<'de> serde::de::Visitor<'de> for V {
        type Value = Option<FilterSelection>;
        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("\"paper\", \"outer\", \"both\", \"off\", true or false")
        }
        fn visit_bool<E: serde::de::Error>(self, v: bool) -> Result<Self::Value, E> {
            Ok(Some(if v {
                FilterSelection::Paper
            } else {
                FilterSelection::Off
            }))
        }
        fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Self::Value, E> {
            FilterSelection::ALL
                .into_iter()
                .find(|f| f.as_str() == v)
                .map(Some)
                .ok_or_else(|| E::invalid_value(serde::de::Unexpected::Str(v), &self))
        }
        fn visit_none<E: serde::de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }
        fn visit_unit<E: serde::de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }
        fn visit_some<D2: serde::Deserializer<'de>>(self, d: D2) -> Result<Self::Value, D2::Error> {
            d.deserialize_any(V)
        }
    }
    d.deserialize_any(V)
}

/// What a successful run must satisfy. Each unset limit is not checked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SuccessCriteria {
    /// The flight must complete (no divergence, crash or envelope exit).
    pub completed: bool,
    /// Every barrier must stay above −tolerance (m², m, m/s, m/s for h1…h4).
    pub barrier_tolerance: Option<f64>,
    /// Largest RRMSE(p) \[%\].
    pub max_rrmse_pos_pct: Option<f64>,
    /// Largest cross-track error \[m\].
    pub max_cross_track_m: Option<f64>,
    /// Largest MAE(z) \[m\].
    pub max_mae_z_m: Option<f64>,
}

impl Default for SuccessCriteria {
    fn default() -> Self {
        Self {
            completed: true,
            barrier_tolerance: None,
            max_rrmse_pos_pct: None,
            max_cross_track_m: None,
            max_mae_z_m: None,
        }
    }
}

impl SuccessCriteria {
    /// The run's verdict: success, or the first criterion missed, in the
    /// order completed, barriers h1…h4, RRMSE(p), cross-track, MAE(z).
    /// A NaN metric misses its limit; a NaN barrier minimum does not.
    pub fn judge(&self, r: &FlightReport) -> Verdict {
        if self.completed && r.outcome != FlightOutcome::Completed {
            return Verdict::Failure(Failed::NotCompleted {
                outcome: r.outcome,
                detail: r.outcome_detail.clone(),
            });
        }
        if let Some(tol) = self.barrier_tolerance {
            for (barrier, h) in [(1, r.h1_min), (2, r.h2_min), (3, r.h3_min), (4, r.h4_min)] {
                if h < -tol {
                    return Verdict::Failure(Failed::Barrier {
                        barrier,
                        min: h,
                        tolerance: tol,
                    });
                }
            }
        }
        let limits = [
            (Metric::RrmsePosPct, r.rrmse_pos_pct, self.max_rrmse_pos_pct),
            (
                Metric::MaxCrossTrackM,
                r.max_cross_track_m,
                self.max_cross_track_m,
            ),
            (Metric::MaeZM, r.mae_z_m, self.max_mae_z_m),
        ];
        for (metric, value, limit) in limits {
            if let Some(limit) = limit {
                if !(value <= limit) {
                    return Verdict::Failure(Failed::Limit {
                        metric,
                        value,
                        limit,
                    });
                }
            }
        }
        Verdict::Success
    }
}

/// Everything sampled for one run: its scenario and the values to log as columns.
#[derive(Debug, Clone, PartialEq)]
pub struct RunPlan {
    /// Run index (0-based).
    pub index: u64,
    /// The sample point it flies ([`Design`]): the run index without variants.
    pub sample: u64,
    /// The run's flight seed (a function of the campaign seed and the sample).
    pub seed: u64,
    /// The scenario it flies.
    pub scenario: Scenario,
    /// Sampled scalar parameters, by column name, in a fixed order.
    pub parameters: Vec<(&'static str, f64)>,
    /// The faults the scenario flies, whatever their source (base scenario,
    /// `[faults]`, or both): `scenario.environment.faults.flown(scenario.duration_s)`.
    pub faults: FlownFaults,
    /// Controller variant name ("base" without a factor).
    pub variant: String,
}

/// All k-subsets of 1..=n in lexicographic order, for each k in `sizes`.
fn combinations(n: usize, sizes: &[usize]) -> Vec<Vec<usize>> {
    fn rec(start: usize, n: usize, k: usize, cur: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if cur.len() == k {
            out.push(cur.clone());
            return;
        }
        for r in start..=n {
            cur.push(r);
            rec(r + 1, n, k, cur, out);
            cur.pop();
        }
    }
    let mut out = Vec::new();
    for &k in sizes {
        rec(1, n, k, &mut Vec::new(), &mut out);
    }
    out
}

/// A spec checked against its base scenario, ready to plan runs.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// The spec.
    pub spec: CampaignSpec,
    /// The resolved base scenario.
    pub base: Scenario,
    points: Points,
    rotor_count: usize,
    max_faults: usize,
    enumerated: Vec<Vec<usize>>,
    stop: Option<StopRule>,
    rare: Option<RarePlan>,
    /// How a rare-event run's inputs hold the turbulence.
    turbulence: Option<TurbulenceLayout>,
}

impl Campaign {
    /// Validates `spec` against `base` (its resolved scenario).
    pub fn new(mut spec: CampaignSpec, base: Scenario) -> Result<Self, ConfigError> {
        if spec.variants.is_empty() {
            spec.design = None;
        } else if spec.design.is_none() {
            spec.design = Some(Design::Crossed);
        }
        if spec.name.trim().is_empty() {
            return Err(ConfigError::new("name", "must not be empty"));
        }
        if spec.runs == 0 {
            return Err(ConfigError::new("runs", "must be at least 1"));
        }
        base.validate().map_err(|e| e.within("scenario"))?;
        spec.dispersions.validate()?;
        let variants = spec.variants.len().max(1) as u64;
        let samples = if spec.design == Some(Design::Crossed) {
            if spec.runs % variants != 0 {
                return Err(ConfigError::new(
                    "runs",
                    format!(
                        "the crossed design flies every sample point with each of the {variants} variants, \
                         so runs must be a multiple of {variants}, got {} (or set design = \"cycled\")",
                        spec.runs
                    ),
                ));
            }
            spec.runs / variants
        } else {
            spec.runs
        };
        let rotor_count = base.vehicle.rotor_count();
        if spec.rare_event.is_some() {
            refuse_with_rare_event(&spec)?;
        }
        // A rare-event campaign flies each combination as its own stratum,
        // not one per run index: `runs` need not cover them.
        let enumerating_runs = if spec.rare_event.is_some() {
            u64::MAX
        } else {
            samples
        };
        let (max_faults, enumerated) = match &spec.faults {
            None => (0, Vec::new()),
            Some(f) => validate_faults(f, rotor_count, enumerating_runs)?,
        };
        for (k, v) in spec.variants.iter().enumerate() {
            if v.name.trim().is_empty() {
                return Err(ConfigError::new(
                    format!("variants[{k}].name"),
                    "must not be empty",
                ));
            }
            // The safety settings a variant sets, checked as `[safety]` checks them.
            let mut safety = crate::control::safety::SafetyConfig::default();
            v.apply_safety(&mut safety);
            safety
                .validate()
                .map_err(|e| e.within(&format!("variants[{k}]")))?;
        }
        if let Some(t) = spec.success.barrier_tolerance {
            non_negative("success.barrier_tolerance", t)?;
        }
        if let Some(m) = &spec.margin {
            m.validate()?;
        }
        let stop = match spec.stop.clone() {
            None => None,
            Some(s) => {
                let rule = validate_stop(&spec, &s)?;
                spec.stop = Some(rule.spec.clone());
                Some(rule)
            }
        };
        // One dimension per table entry (dispersed or not) and the faults':
        // the first FIRST_ENTRIES entries, the faults', then the later
        // entries (`dispersion::sampling_dim`).
        let dims = DISPERSIONS.len() + fault_dims(max_faults);
        let points = if spec.sampling == SamplingMethod::Saltelli {
            saltelli_points(&spec, samples, dims)?
        } else {
            Points::Plan(
                SamplingPlan::new(spec.sampling, spec.seed, samples, dims)
                    .map_err(|e| e.within("sampling"))?,
            )
        };
        let mut campaign = Self {
            spec,
            base,
            points,
            rotor_count,
            max_faults,
            enumerated,
            stop,
            rare: None,
            turbulence: None,
        };
        if let Some(r) = &campaign.spec.rare_event {
            let b = &campaign.base;
            let turbulent = b.environment.wind.turbulence.is_enabled()
                || campaign
                    .spec
                    .dispersions
                    .slots()
                    .any(|(e, d)| e.name == "turbulence_w20_m_s" && d.is_some());
            campaign.turbulence =
                r.turbulence_layout(b.duration_s, b.plant.turbulence_dt_s, turbulent)?;
            let plan = r.plan(campaign.spec.runs, campaign.input_strata())?;
            campaign.rare = Some(plan);
        }
        Ok(campaign)
    }

    /// The `[rare_event]` plan (strata and estimators), if the campaign has one.
    pub fn rare_plan(&self) -> Option<&RarePlan> {
        self.rare.as_ref()
    }

    /// The campaign's input space for rare-event estimation and search:
    /// its fault strata with their probabilities under `[faults]` (zero
    /// ones included) and random inputs ([`crate::campaign::rare_event`]).
    pub fn input_strata(&self) -> Vec<InputStratum> {
        let with_dims = |probability, faults: StratumFaults| InputStratum {
            probability,
            dims: self.stratum_dims(&faults),
            turbulence_inputs: self.turbulence.map_or(0, |t| t.dimension()),
            faults,
        };
        let Some(f) = &self.spec.faults else {
            return vec![with_dims(1.0, StratumFaults::Base)];
        };
        let equally = |sets: Vec<Vec<usize>>| {
            // Identical sets (in any order) are one stratum, as likely as
            // the times it is listed.
            let n = sets.len() as f64;
            let mut merged: Vec<(Vec<usize>, f64)> = Vec::new();
            for mut set in sets {
                set.sort_unstable();
                match merged.iter_mut().find(|(s, _)| *s == set) {
                    Some((_, p)) => *p += 1.0 / n,
                    None => merged.push((set, 1.0 / n)),
                }
            }
            merged
                .into_iter()
                .map(|(set, probability)| with_dims(probability, StratumFaults::Rotors(set)))
                .collect()
        };
        match &f.which {
            RotorSelection::Uniform => count_pmf(&f.count, self.max_faults)
                .into_iter()
                .enumerate()
                .map(|(k, probability)| with_dims(probability, StratumFaults::Count(k)))
                .collect(),
            RotorSelection::Sets(sets) => equally(sets.clone()),
            RotorSelection::EveryCombination(_) => equally(self.enumerated.clone()),
        }
    }

    /// The unit-cube dimensions a stratum's standard-normal coordinates map
    /// to: every random dispersion's, then per faulted rotor its pick (a
    /// count stratum), severity and onset when random.
    fn stratum_dims(&self, faults: &StratumFaults) -> Vec<usize> {
        let fd = fault_dims(self.max_faults);
        let mut dims: Vec<usize> = self
            .spec
            .dispersions
            .slots()
            .enumerate()
            .filter(|(_, (_, dist))| dist.is_some_and(Distribution::is_random))
            .map(|(k, _)| sampling_dim(k, fd))
            .collect();
        let Some(f) = &self.spec.faults else {
            return dims;
        };
        let (rotors, picks) = match faults {
            StratumFaults::Base => (0, false),
            StratumFaults::Count(k) => (*k, true),
            StratumFaults::Rotors(set) => (set.len(), false),
        };
        for m in 0..rotors {
            let slot = FIRST_ENTRIES + 1 + 3 * m.min(self.max_faults.saturating_sub(1));
            if picks {
                dims.push(slot);
            }
            if f.severity.is_random() {
                dims.push(slot + 1);
            }
            if f.onset_s.is_random() {
                dims.push(slot + 2);
            }
        }
        dims.sort_unstable();
        dims
    }

    /// Run `index` of a rare-event campaign or search: a stratum's faults
    /// and random inputs (`dims`, from [`Campaign::input_strata`]), its
    /// standard-normal coordinates `u` (one per dimension, mapped by Φ to
    /// the unit coordinate a plain run would use, then the turbulence's
    /// inputs, [`crate::wind::turbulence_inputs`]) and flight seed `stream`.
    /// A pure function of its arguments: what a `rare_u` row and its
    /// `seed` and `rare_stratum` replay.
    ///
    /// # Panics
    ///
    /// If `u.len()` is not the stratum's dimension (a caller bug).
    pub fn run_rare(
        &self,
        index: u64,
        faults: &StratumFaults,
        dims: &[usize],
        u: &[f64],
        stream: u64,
    ) -> RunPlan {
        let turbulence_inputs = self.turbulence.map_or(0, |t| t.dimension());
        assert_eq!(
            u.len(),
            dims.len() + turbulence_inputs,
            "the stratum has {} + {turbulence_inputs} inputs",
            dims.len()
        );
        let mut x = vec![0.5; DISPERSIONS.len() + fault_dims(self.max_faults)];
        for (&d, &ui) in dims.iter().zip(u) {
            x[d] = crate::campaign::rare_event::unit_of(ui);
        }
        let mut plan = self.build(index, index, None, &x, stream, Some(faults));
        if let Some(layout) = self.turbulence {
            let turbulence = &mut plan.scenario.environment.wind.turbulence;
            if turbulence.is_enabled() {
                turbulence.inputs = Some(TurbulenceInputs::from_normals(
                    &u[dims.len()..],
                    layout.block_steps,
                ));
            }
        }
        plan
    }

    /// The `[stop]` rule, validated, if the campaign has one.
    pub fn stop_rule(&self) -> Option<&StopRule> {
        self.stop.as_ref()
    }

    /// The sample point and the variant (its position in `[[variants]]`)
    /// run `index` flies, by the campaign's [`Design`].
    pub fn layout(&self, index: u64) -> (u64, Option<usize>) {
        let v = self.spec.variants.len() as u64;
        match (v, self.spec.design) {
            (0, _) => (index, None),
            (_, Some(Design::Crossed)) => (index / v, Some((index % v) as usize)),
            _ => (index, Some((index % v) as usize)),
        }
    }

    /// Run `index`'s scenario and sampled values: a pure function of (seed,
    /// index), through the sample point it flies.
    pub fn run(&self, index: u64) -> RunPlan {
        let (sample, variant_slot) = self.layout(index);
        let (u, seed_sample) = self.points.point(sample);
        let seed = run_seed(self.spec.seed, seed_sample);
        self.build(index, sample, variant_slot, &u, seed, None)
    }

    /// The run flying unit point `u` with flight seed `seed`; `stratum`
    /// fixes the discrete fault combination (a rare-event stratum) instead
    /// of drawing it from `u`.
    fn build(
        &self,
        index: u64,
        sample: u64,
        variant_slot: Option<usize>,
        u: &[f64],
        seed: u64,
        stratum: Option<&StratumFaults>,
    ) -> RunPlan {
        let mut scenario = self.base.clone();
        let mut parameters = Vec::new();
        let fault_dims = fault_dims(self.max_faults);
        for (k, (entry, dist)) in self.spec.dispersions.slots().enumerate() {
            if let Some(d) = dist {
                let value = d.sample(u[sampling_dim(k, fault_dims)]);
                (entry.set)(&mut scenario, value);
                parameters.push((entry.name, value));
            }
        }
        if let Some(f) = &self.spec.faults {
            let base_dim = FIRST_ENTRIES;
            let uniform_count = |k: usize| {
                // Without replacement: the m-th pick indexes the rotors not yet taken.
                let mut pool: Vec<usize> = (1..=self.rotor_count).collect();
                let mut picked = Vec::with_capacity(k);
                for m in 0..k {
                    let x = u[base_dim + 1 + 3 * m];
                    picked
                        .push(pool.remove(((x * pool.len() as f64) as usize).min(pool.len() - 1)));
                }
                picked
            };
            let rotors: Vec<usize> = match (stratum, &f.which) {
                (Some(StratumFaults::Count(k)), _) => uniform_count(*k),
                (Some(StratumFaults::Rotors(set)), _) => set.clone(),
                (Some(StratumFaults::Base), _) => Vec::new(),
                (None, RotorSelection::EveryCombination(_)) => {
                    self.enumerated[(sample % self.enumerated.len() as u64) as usize].clone()
                }
                (None, RotorSelection::Sets(sets)) => {
                    sets[((u[base_dim] * sets.len() as f64) as usize).min(sets.len() - 1)].clone()
                }
                (None, RotorSelection::Uniform) => uniform_count(
                    (f.count.sample(u[base_dim]).round().max(0.0) as usize).min(self.max_faults),
                ),
            };
            let mut faults: Vec<(usize, f64, f64)> = rotors
                .iter()
                .enumerate()
                .map(|(m, &r)| {
                    let slot = base_dim + 1 + 3 * m.min(self.max_faults.saturating_sub(1));
                    (
                        r,
                        f.severity.sample(u[slot + 1]),
                        f.onset_s.sample(u[slot + 2]),
                    )
                })
                .collect();
            faults.sort_by_key(|x| x.0);
            let dispersed = faults.iter().map(|&(rotor, alpha, onset)| match f.shape {
                FaultShape::Step => FaultEvent::Step {
                    rotor,
                    start_s: onset,
                    alpha,
                },
                FaultShape::Ramp { duration_s } => FaultEvent::Ramp {
                    rotor,
                    start_s: onset,
                    end_s: onset + duration_s,
                    from: 1.0,
                    to: alpha,
                },
            });
            let events = &mut scenario.environment.faults.events;
            if f.scenario_faults == ScenarioFaults::Replace {
                events.clear();
            }
            events.extend(dispersed);
        }
        let variant = match variant_slot {
            None => "base".to_string(),
            Some(slot) => {
                let v = &self.spec.variants[slot];
                if let Some(law) = v.outer_law {
                    scenario.controller.outer_law = law;
                }
                if let Some(a) = v.allocation {
                    scenario.controller.allocation = a;
                }
                if let Some(s) = v.allocation_saturation {
                    scenario.controller.allocation_saturation = s;
                }
                v.apply_safety(&mut scenario.safety);
                v.name.clone()
            }
        };
        RunPlan {
            index,
            sample,
            seed,
            parameters,
            faults: scenario.environment.faults.flown(scenario.duration_s),
            scenario,
            variant,
        }
    }
}

/// Where a campaign's unit points come from: its sampling plan, or a
/// Saltelli design whose compact points are spread onto the table's
/// dimensions.
#[derive(Debug, Clone)]
enum Points {
    /// Monte Carlo, Latin hypercube or Sobol over every table dimension.
    Plan(SamplingPlan),
    /// `sampling = "saltelli"`: coordinate c of the design's point is table
    /// dimension `dims_of[c]`; the other dimensions (`fixed` entries, which
    /// ignore theirs, and entries not dispersed) are left at 0.5.
    Saltelli {
        plan: SaltelliPlan,
        dims_of: Vec<usize>,
        dims: usize,
    },
}

impl Points {
    /// Sample `sample`'s point over the table's dimensions, and the index
    /// whose `run_seed` its flight takes: the sample itself, or in a Saltelli
    /// design its [`seed_sample`](crate::campaign::sampling::saltelli::SaltelliRun::seed_sample)
    /// (A and every A_B^(i) of a group fly one seed).
    fn point(&self, sample: u64) -> (Vec<f64>, u64) {
        match self {
            Points::Plan(plan) => (plan.point_vec(sample), sample),
            Points::Saltelli {
                plan,
                dims_of,
                dims,
            } => {
                let mut x = vec![0.0; plan.coords()];
                let place = plan.point(sample, &mut x);
                let mut u = vec![0.5; *dims];
                for (&d, &v) in dims_of.iter().zip(&x) {
                    u[d] = v;
                }
                (u, place.seed_sample())
            }
        }
    }
}

impl CampaignSpec {
    /// The parameters a `sampling = "saltelli"` design takes as factors, in
    /// design (and column) order: every dispersion that is not `fixed`.
    /// With `[faults]` the design has one more factor after them, the group
    /// of every fault coordinate (count, rotors, severities and onsets swap
    /// together), named `faults`.
    pub fn saltelli_parameters(&self) -> Vec<&'static str> {
        self.dispersions
            .iter()
            .filter(|(_, dist)| dist.is_random())
            .map(|(entry, _)| entry.name)
            .collect()
    }
}

/// Sampling dimensions the faults take: which rotors (or how many), then
/// three per rotor.
fn fault_dims(max_faults: usize) -> usize {
    1 + 3 * max_faults
}

/// The Saltelli design of a spec (`samples` sample points, `dims` table
/// dimensions). Factor i < P is the i-th random dispersion, one coordinate
/// (its table dimension); with `[faults]` the last factor is the group of
/// the 1 + 3·max_faults fault dimensions. Refused where its statistics would
/// not hold: `runs` (per variant) not a multiple of d + 2, `design =
/// "cycled"` (each group's runs must be flown by one variant; crossed
/// variants each fly the whole design), and `every_combination` faults
/// (enumerated by sample index, so A_B^(i) would not keep A's faults).
/// `[stop]` is refused by [`validate_stop`].
fn saltelli_points(spec: &CampaignSpec, samples: u64, dims: usize) -> Result<Points, ConfigError> {
    if let Some(FaultDispersion {
        which: RotorSelection::EveryCombination(_),
        ..
    }) = &spec.faults
    {
        return Err(ConfigError::new(
            "faults.which.every_combination",
            "enumerates the faults by sample index, so a Saltelli group's A_B^i runs would not keep \
             A's faults and its indices would not hold: use which = \"uniform\" or { sets = ... } \
             with sampling = \"saltelli\"",
        ));
    }
    if spec.design == Some(Design::Cycled) {
        return Err(ConfigError::new(
            "design",
            "with design = \"cycled\" the variants would take turns within each Saltelli group of \
             d + 2 runs, and no variant would fly a whole group: use design = \"crossed\" (every \
             variant flies the whole design) with sampling = \"saltelli\"",
        ));
    }
    let parameters = spec.saltelli_parameters();
    let mut dims_of: Vec<usize> = spec
        .dispersions
        .slots()
        .enumerate()
        .filter(|(_, (_, dist))| dist.is_some_and(Distribution::is_random))
        .map(|(k, _)| sampling_dim(k, dims - DISPERSIONS.len()))
        .collect();
    let mut names: Vec<&str> = parameters.clone();
    if spec.faults.is_some() {
        dims_of.extend(FIRST_ENTRIES..FIRST_ENTRIES + (dims - DISPERSIONS.len()));
        names.push("faults");
    }
    let d = names.len();
    if d == 0 {
        return Err(ConfigError::new(
            "sampling",
            "sampling = \"saltelli\" needs at least one factor: a dispersion that is not \
             `fixed`, or [faults]",
        ));
    }
    let width = d as u64 + 2;
    if !samples.is_multiple_of(width) {
        let v = spec.variants.len().max(1) as u64;
        let step = v * width;
        let below = spec.runs / step * step;
        let above = below + step;
        let hint = if below == 0 {
            format!("{step}")
        } else {
            format!("{below} or {above}")
        };
        let per = if v > 1 {
            format!(" for each of the {v} crossed variants")
        } else {
            String::new()
        };
        return Err(ConfigError::new(
            "runs",
            format!(
                "sampling = \"saltelli\" flies N groups of d + 2 runs (A, B and one A_B^i per factor){per}; \
                 with d = {d} factors ({}) runs must be a multiple of {step}, got {} (e.g. {hint})",
                names.join(", "),
                spec.runs
            ),
        ));
    }
    let plan = SaltelliPlan::new(spec.seed, samples, d, dims_of.len()).map_err(|e| {
        if e.field == "runs" {
            e
        } else {
            e.within("sampling")
        }
    })?;
    Ok(Points::Saltelli {
        plan,
        dims_of,
        dims,
    })
}

/// What a `[rare_event]` campaign cannot be combined with: its runs are
/// drawn by the estimator (not by a sampling plan), adaptively (so not
/// i.i.d. for a `[stop]` rule), for one system (one estimate per variant:
/// fly one campaign per variant).
fn refuse_with_rare_event(spec: &CampaignSpec) -> Result<(), ConfigError> {
    let method = spec.rare_event.as_ref().map_or("", |r| r.method.as_str());
    if spec.sampling != SamplingMethod::MonteCarlo {
        let name = match spec.sampling {
            SamplingMethod::LatinHypercube => "latin_hypercube",
            SamplingMethod::Sobol => "sobol",
            SamplingMethod::Saltelli => "saltelli",
            SamplingMethod::MonteCarlo => unreachable!(),
        };
        return Err(ConfigError::new(
            "sampling",
            format!(
                "a [rare_event] campaign ({method}) draws its own points in standard-normal space,                  so it cannot also follow sampling = \"{name}\": leave sampling out (or \"monte_carlo\")"
            ),
        ));
    }
    if spec.stop.is_some() {
        return Err(ConfigError::new(
            "stop",
            format!(
                "a [stop] rule decides on i.i.d. runs, and a [rare_event] campaign's ({method}) runs                  are adaptive: drop one of [stop] and [rare_event]"
            ),
        ));
    }
    if !spec.variants.is_empty() {
        return Err(ConfigError::new(
            "variants",
            format!(
                "a [rare_event] campaign ({method}) estimates one system's failure probability:                  fly one campaign per variant (same seed) and compare their estimates"
            ),
        ));
    }
    Ok(())
}

/// The `[stop]` rule, and what it needs of the rest of the spec: the SPRT's
/// and the confidence sequence's error rates hold for independent,
/// identically distributed runs, which Monte Carlo sampling gives (run i is
/// drawn from (seed, i) alone; a crossed variant's runs are its own such
/// stream). Latin hypercube and Sobol points are stratified over all `runs`
/// (not independent, and a stopped prefix is not stratified anyway), and
/// `every_combination` enumerates its faults by run index.
fn validate_stop(spec: &CampaignSpec, stop: &StopSpec) -> Result<StopRule, ConfigError> {
    let rule = StopRule::new(stop).map_err(|e| e.within("stop"))?;
    if spec.sampling == SamplingMethod::Saltelli {
        return Err(ConfigError::new(
            "sampling",
            "a [stop] rule's error rates hold for independent, identically distributed runs, and a \
             Saltelli design's runs come in groups of d + 2 that share coordinates and a flight seed \
             (its indices need whole groups of the planned N, too): drop [stop], or use \
             sampling = \"monte_carlo\" with [stop]",
        ));
    }
    if spec.sampling != SamplingMethod::MonteCarlo {
        let name = match spec.sampling {
            SamplingMethod::LatinHypercube => "latin_hypercube",
            _ => "sobol",
        };
        return Err(ConfigError::new(
            "sampling",
            format!(
                "a [stop] rule's error rates hold for independent runs, and {name} points are not independent: use sampling = \"monte_carlo\" with [stop]"
            ),
        ));
    }
    if let Some(FaultDispersion {
        which: RotorSelection::EveryCombination(_),
        ..
    }) = &spec.faults
    {
        return Err(ConfigError::new(
            "faults.which.every_combination",
            "enumerates the faults by run index, so the runs are not identically distributed and a [stop] rule's error rates do not hold: use which = \"uniform\" or { sets = ... } with [stop]",
        ));
    }
    Ok(rule)
}

fn validate_faults(
    f: &FaultDispersion,
    rotor_count: usize,
    runs: u64,
) -> Result<(usize, Vec<Vec<usize>>), ConfigError> {
    f.severity.validate("faults.severity", Range::UNIT)?;
    f.onset_s.validate("faults.onset_s", Range::NON_NEGATIVE)?;
    if let FaultShape::Ramp { duration_s } = f.shape {
        crate::config_error::positive("faults.shape.duration_s", duration_s)?;
    }
    match &f.which {
        RotorSelection::Uniform => {
            f.count.validate("faults.count", Range::NON_NEGATIVE)?;
            let max = largest_value(&f.count).round() as usize;
            if max > rotor_count {
                return Err(ConfigError::new(
                    "faults.count",
                    format!("may ask for {max} failed rotors; the vehicle has {rotor_count}"),
                ));
            }
            Ok((max, Vec::new()))
        }
        RotorSelection::Sets(sets) => {
            if sets.is_empty() {
                return Err(ConfigError::new(
                    "faults.which.sets",
                    "needs at least one set",
                ));
            }
            let mut max = 0;
            for (k, set) in sets.iter().enumerate() {
                for &r in set {
                    if r < 1 || r > rotor_count {
                        return Err(ConfigError::new(
                            format!("faults.which.sets[{k}]"),
                            format!("rotor {r} is not in 1..={rotor_count}"),
                        ));
                    }
                }
                let mut sorted = set.clone();
                sorted.sort_unstable();
                sorted.dedup();
                if sorted.len() != set.len() {
                    return Err(ConfigError::new(
                        format!("faults.which.sets[{k}]"),
                        "lists a rotor twice",
                    ));
                }
                max = max.max(set.len());
            }
            Ok((max, Vec::new()))
        }
        RotorSelection::EveryCombination(sizes) => {
            if sizes.is_empty() {
                return Err(ConfigError::new(
                    "faults.which.every_combination",
                    "needs at least one size k",
                ));
            }
            if let Some(&k) = sizes.iter().find(|&&k| k == 0 || k > rotor_count) {
                return Err(ConfigError::new(
                    "faults.which.every_combination",
                    format!("k = {k} is not in 1..={rotor_count} (the vehicle's rotors)"),
                ));
            }
            let all = combinations(rotor_count, sizes);
            if runs < all.len() as u64 {
                return Err(ConfigError::new(
                    "runs",
                    format!(
                        "every_combination enumerates {} fault sets; runs must be at least that",
                        all.len()
                    ),
                ));
            }
            Ok((*sizes.iter().max().expect("not empty"), all))
        }
    }
}

/// The largest value a (validated) distribution can produce.
fn largest_value(d: &Distribution) -> f64 {
    match d {
        Distribution::Fixed { value } => *value,
        Distribution::Uniform { high, .. } | Distribution::TruncatedNormal { high, .. } => *high,
        Distribution::Choice { values, .. } => {
            values.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        }
        Distribution::IntRange { high, .. } => *high as f64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(text: &str) -> Result<Campaign, ConfigError> {
        let spec: CampaignSpec =
            toml::from_str(text).map_err(|e| ConfigError::new("spec", e.to_string()))?;
        Campaign::new(spec, Scenario::default())
    }

    const BASE: &str = "name = \"t\"\nseed = 7\nruns = 200\nscenario = \"paper/s3\"\n";

    #[test]
    fn dispersions_land_in_the_scenario_and_the_columns() {
        let c = spec(&format!(
            "{BASE}sampling = \"latin_hypercube\"\n[dispersions]\nmass_scale = {{ dist = \"uniform\", low = 0.8, high = 1.2 }}\nturbulence_w20_m_s = {{ dist = \"fixed\", value = 7.5 }}\n"
        ))
        .unwrap();
        assert_eq!(c.spec.scenario, ScenarioSource::Named("paper/s3".into()));
        let r = c.run(17);
        let mass = r.parameters.iter().find(|p| p.0 == "mass_scale").unwrap().1;
        assert!((0.8..=1.2).contains(&mass));
        assert_eq!(r.scenario.uncertainty.mass_scale, mass);
        assert_eq!(r.scenario.environment.wind.turbulence.w20_m_s, 7.5);
        // A pure function of (seed, index).
        assert_eq!(c.run(17), r);
        assert_ne!(c.run(18).parameters, r.parameters);
        // Latin hypercube: one mass value per 1/200 stratum of [0.8, 1.2].
        let mut strata: Vec<usize> = (0..200)
            .map(|i| ((c.run(i).parameters[0].1 - 0.8) / 0.4 * 200.0) as usize)
            .collect();
        strata.sort_unstable();
        assert_eq!(strata, (0..200).collect::<Vec<_>>());
    }

    #[test]
    fn every_single_and_double_failure_is_enumerated_once() {
        let c = spec(&format!(
            "name = \"sweep\"\nseed = 1\nruns = 171\nscenario = \"paper/s3\"\n[faults]\nwhich = {{ every_combination = [1, 2] }}\nonset_s = {{ dist = \"fixed\", value = 60.0 }}\n"
        ))
        .unwrap();
        // C(18, 1) + C(18, 2) = 18 + 153 = 171 distinct sets.
        let mut sets: Vec<Vec<usize>> = (0..171).map(|i| c.run(i).faults.failed_rotors()).collect();
        assert_eq!(sets[0], vec![1]);
        assert_eq!(sets[18], vec![1, 2]);
        sets.sort();
        sets.dedup();
        assert_eq!(sets.len(), 171);
        let r = c.run(20);
        assert_eq!(r.scenario.environment.faults.events.len(), 2);
        assert_eq!(r.faults.first_onsets_s(), vec![60.0, 60.0]);
        assert_eq!(r.faults.final_alphas(), vec![0.0, 0.0]);
    }

    #[test]
    fn uniform_faults_draw_distinct_rotors() {
        let c = spec(&format!(
            "{BASE}[faults]\ncount = {{ dist = \"int_range\", low = 0, high = 3 }}\nseverity = {{ dist = \"uniform\", low = 0.0, high = 0.5 }}\nonset_s = {{ dist = \"uniform\", low = 30.0, high = 150.0 }}\nshape = {{ kind = \"ramp\", duration_s = 5.0 }}\n"
        ))
        .unwrap();
        let mut counts = [0; 4];
        for i in 0..200 {
            let r = c.run(i);
            let rotors = r.faults.failed_rotors();
            let mut d = rotors.clone();
            d.dedup();
            assert_eq!(d.len(), rotors.len(), "run {i}: {rotors:?}");
            assert!(rotors.iter().all(|&x| (1..=18).contains(&x)));
            assert!(r
                .faults
                .final_alphas()
                .iter()
                .all(|a| (0.0..=0.5).contains(a)));
            counts[rotors.len()] += 1;
            for e in &r.scenario.environment.faults.events {
                assert!(matches!(e, FaultEvent::Ramp { .. }));
            }
        }
        assert!(counts.iter().all(|&n| n > 20), "{counts:?}");
    }

    const TWO_VARIANTS: &str =
        "[[variants]]\nname = \"eso-pd\"\n[[variants]]\nname = \"pd\"\nouter_law = \"pd\"\n";

    #[test]
    fn a_variant_sets_the_outer_filter_settings_and_bad_values_name_them() {
        let c = spec(&format!(
            "{BASE}[[variants]]\nname = \"outer\"\nsafety_filter = \"outer\"\n[[variants]]\nname = \"governed\"\nsafety_filter = \"outer\"\nrate_priority = 100.0\naltitude_rate_governor = 0.9\nvertical_eso_bandwidth_rad_s = 5.0\nvertical_command = \"held\"\nallocation_saturation = \"airmode\"\nvertical_uncertainty_bound_m_s2 = 2.0\nhorizontal_eso_bandwidth_rad_s = 10.0\ncorridor_projection = \"moving\"\nrelease_dwell_s = 0.5\nupdraft_escape_m_s2 = 1.8\nupdraft_escape_max_s = 5.0\n"
        ))
        .unwrap();
        assert_eq!(
            (
                c.run(0).scenario.controller.allocation_saturation,
                c.run(1).scenario.controller.allocation_saturation
            ),
            (
                crate::control::allocation::Saturation::LeastSquares,
                crate::control::allocation::Saturation::Airmode
            )
        );
        let (plain, governed) = (c.run(0).scenario.safety, c.run(1).scenario.safety);
        assert_eq!(
            (
                plain.rate_priority,
                plain.altitude_rate_governor,
                plain.vertical_eso_bandwidth_rad_s
            ),
            (1.0, None, None)
        );
        assert_eq!(
            (
                governed.rate_priority,
                governed.altitude_rate_governor,
                governed.vertical_eso_bandwidth_rad_s
            ),
            (100.0, Some(0.9), Some(5.0))
        );
        assert_eq!(
            (plain.vertical_command, governed.vertical_command),
            (
                crate::control::safety::VerticalCommand::Increment,
                crate::control::safety::VerticalCommand::Held
            )
        );
        assert_eq!(
            (
                plain.vertical_uncertainty_bound_m_s2,
                governed.vertical_uncertainty_bound_m_s2
            ),
            (
                crate::control::safety::SafetyConfig::default().vertical_uncertainty_bound_m_s2,
                2.0
            )
        );
        assert_eq!(
            (
                plain.horizontal_eso_bandwidth_rad_s,
                governed.horizontal_eso_bandwidth_rad_s,
                plain.corridor_projection,
                governed.corridor_projection
            ),
            (
                None,
                Some(10.0),
                crate::control::safety::CorridorProjection::Held,
                crate::control::safety::CorridorProjection::Moving
            )
        );
        assert_eq!(
            (plain.release_dwell_s, governed.release_dwell_s),
            (None, Some(0.5))
        );
        assert_eq!(
            (
                plain.updraft_escape_m_s2,
                plain.updraft_escape_max_s,
                governed.updraft_escape_m_s2,
                governed.updraft_escape_max_s
            ),
            (None, 4.0, Some(1.8), 5.0)
        );
        assert_eq!(governed.selected_filter(), plain.selected_filter());
        for (line, field) in [
            (
                "altitude_rate_governor = 1.5",
                "variants[0].altitude_rate_governor",
            ),
            ("rate_priority = 0.0", "variants[0].rate_priority"),
            (
                "vertical_eso_bandwidth_rad_s = -1.0",
                "variants[0].vertical_eso_bandwidth_rad_s",
            ),
            (
                "vertical_uncertainty_bound_m_s2 = -0.5",
                "variants[0].vertical_uncertainty_bound_m_s2",
            ),
            (
                "horizontal_eso_bandwidth_rad_s = 0.0",
                "variants[0].horizontal_eso_bandwidth_rad_s",
            ),
            ("release_dwell_s = 10.0", "variants[0].release_dwell_s"),
            (
                "updraft_escape_m_s2 = 9.0",
                "variants[0].updraft_escape_m_s2",
            ),
            (
                "updraft_escape_max_s = 0.0",
                "variants[0].updraft_escape_max_s",
            ),
        ] {
            let e = spec(&format!("{BASE}[[variants]]\nname = \"v\"\n{line}\n")).unwrap_err();
            assert_eq!(e.field, field, "{e}");
        }
    }

    #[test]
    fn cycled_variants_take_turns_by_run_index() {
        let c = spec(&format!("{BASE}design = \"cycled\"\n{TWO_VARIANTS}")).unwrap();
        assert_eq!(c.run(4).variant, "eso-pd");
        assert_eq!(c.run(5).variant, "pd");
        assert_eq!(c.run(5).scenario.controller.outer_law, OuterLaw::Pd);
        // Each run its own sample point and seed.
        assert_eq!((c.run(5).sample, c.run(5).seed), (5, run_seed(7, 5)));
    }

    #[test]
    fn crossed_variants_fly_every_sample_point_with_the_same_seed() {
        // Crossed is the default with variants: runs 2s and 2s + 1 are
        // sample s, flown by eso-pd then pd.
        let c = spec(&format!(
            "{BASE}sampling = \"latin_hypercube\"\n\
             [dispersions]\nmass_scale = {{ dist = \"uniform\", low = 0.8, high = 1.2 }}\n\
             [faults]\ncount = {{ dist = \"int_range\", low = 0, high = 2 }}\n\
             onset_s = {{ dist = \"uniform\", low = 10.0, high = 100.0 }}\n{TWO_VARIANTS}"
        ))
        .unwrap();
        assert_eq!(c.spec.design, Some(Design::Crossed));
        for s in 0..100 {
            let (a, b) = (c.run(2 * s), c.run(2 * s + 1));
            assert_eq!((a.sample, b.sample), (s, s));
            assert_eq!((a.variant.as_str(), b.variant.as_str()), ("eso-pd", "pd"));
            assert_eq!(a.seed, run_seed(7, s));
            assert_eq!(a.seed, b.seed);
            assert_eq!(a.parameters, b.parameters);
            assert_eq!(a.faults, b.faults);
            assert_eq!(b.scenario.controller.outer_law, OuterLaw::Pd);
            assert_ne!(a.scenario.controller.outer_law, OuterLaw::Pd);
        }
        // Latin hypercube over the 100 sample points: one mass per 1/100 stratum.
        let mut strata: Vec<usize> = (0..100)
            .map(|s| ((c.run(2 * s).parameters[0].1 - 0.8) / 0.4 * 100.0) as usize)
            .collect();
        strata.sort_unstable();
        assert_eq!(strata, (0..100).collect::<Vec<_>>());
        // Runs must pair up.
        let e = spec(&format!(
            "name = \"t\"\nseed = 7\nruns = 201\nscenario = \"paper/s3\"\n{TWO_VARIANTS}"
        ))
        .unwrap_err();
        assert_eq!(e.field, "runs");
        assert!(e.message.contains("multiple of 2"), "{e}");
        // Without variants there is no design: run i is sample i.
        let c = spec(BASE).unwrap();
        assert_eq!((c.spec.design, c.run(9).sample), (None, 9));
    }

    #[test]
    fn bad_specs_name_the_field() {
        let e = spec("name = \"t\"\nseed = 1\nruns = 0\nscenario = \"x\"\n").unwrap_err();
        assert_eq!(e.field, "runs");
        let e = spec(&format!("{BASE}colour = \"red\"\n")).unwrap_err();
        assert!(e.message.contains("colour"), "{e}");
        let e = spec(&format!(
            "{BASE}[dispersions]\nmass_scale = {{ dist = \"uniform\", low = 1.2, high = 0.8 }}\n"
        ))
        .unwrap_err();
        assert_eq!(e.field, "dispersions.mass_scale");
        let e = spec(&format!(
            "{BASE}[dispersions]\nixx_scale = {{ dist = \"fixed\", value = -0.5 }}\n"
        ))
        .unwrap_err();
        assert_eq!(e.field, "dispersions.ixx_scale");
        let e = spec(&format!(
            "{BASE}[faults]\ncount = {{ dist = \"int_range\", low = 0, high = 19 }}\nonset_s = {{ dist = \"fixed\", value = 1.0 }}\n"
        ))
        .unwrap_err();
        assert_eq!(e.field, "faults.count");
        let e = spec(&format!(
            "{BASE}[faults]\nwhich = {{ every_combination = [19] }}\nonset_s = {{ dist = \"fixed\", value = 1.0 }}\n"
        ))
        .unwrap_err();
        assert_eq!(e.field, "faults.which.every_combination");
    }

    #[test]
    fn success_criteria_name_what_failed() {
        let mut r = FlightReport::example();
        let c = SuccessCriteria {
            barrier_tolerance: Some(0.05),
            max_cross_track_m: Some(5.0),
            ..SuccessCriteria::default()
        };
        let v = c.judge(&r);
        assert!(!v.is_success());
        assert_eq!(
            v,
            Verdict::Failure(Failed::Barrier {
                barrier: 4,
                min: -0.2,
                tolerance: 0.05
            })
        );
        assert_eq!(v.reason().as_deref(), Some("h4_min -0.2000 < -0.05"));
        r.h4_min = 0.1;
        assert_eq!(c.judge(&r), Verdict::Success);
        assert_eq!(c.judge(&r).reason(), None);
        r.max_cross_track_m = 5.5;
        assert_eq!(
            c.judge(&r).reason().as_deref(),
            Some("max_cross_track_m 5.5000 > 5")
        );
        r.outcome = FlightOutcome::Crashed;
        r.outcome_detail = "skids at 0.0 m".into();
        assert_eq!(
            c.judge(&r).reason().as_deref(),
            Some("crashed (skids at 0.0 m)")
        );
    }

    const LHS: &str = "name = \"lhs\"\nseed = 20261213\nruns = 50\nscenario = \"paper/s3\"\nsampling = \"latin_hypercube\"\n[dispersions]\nmass_scale = { dist = \"uniform\", low = 0.8, high = 1.2 }\nizz_scale = { dist = \"truncated_normal\", mean = 1.0, std = 0.1, low = 0.8, high = 1.2 }\ncog_offset_y_m = { dist = \"uniform\", low = -0.05, high = 0.05 }\nwind_from_deg = { dist = \"choice\", values = [0.0, 90.0, 180.0], weights = [1.0, 2.0, 1.0] }\nshear_ref_speed_m_s = { dist = \"fixed\", value = 3.0 }\ngust_east_onset_s = { dist = \"int_range\", low = 10, high = 60 }\nnoise_scale = { dist = \"uniform\", low = 0.5, high = 2.0 }\n";
    const SOBOL: &str = "name = \"sobol\"\nseed = 99\nruns = 64\nscenario = \"paper/s3\"\nsampling = \"sobol\"\n[dispersions]\nixx_scale = { dist = \"uniform\", low = 0.9, high = 1.1 }\nwind_speed_m_s = { dist = \"uniform\", low = 0.0, high = 5.0 }\nturbulence_w20_m_s = { dist = \"uniform\", low = 0.0, high = 8.0 }\ngust_down_amplitude_m_s = { dist = \"uniform\", low = -3.0, high = 3.0 }\ngust_down_duration_s = { dist = \"uniform\", low = 1.0, high = 4.0 }\ndisturbance_scale = { dist = \"uniform\", low = 0.0, high = 2.0 }\n[faults]\ncount = { dist = \"int_range\", low = 0, high = 3 }\nseverity = { dist = \"uniform\", low = 0.0, high = 0.5 }\nonset_s = { dist = \"uniform\", low = 30.0, high = 150.0 }\nshape = { kind = \"ramp\", duration_s = 5.0 }\n";

    fn fnv(h: &mut u64, bytes: &[u8]) {
        for b in bytes {
            *h ^= *b as u64;
            *h = h.wrapping_mul(0x100_0000_01b3);
        }
    }

    /// FNV-1a digests of runs 0..50's (name, value bits) parameters and of
    /// their scenarios' `Debug` text (every f64 printed round-trip exactly).
    fn digests(c: &Campaign) -> (u64, u64) {
        let (mut hp, mut hs) = (0xcbf2_9ce4_8422_2325u64, 0xcbf2_9ce4_8422_2325u64);
        for i in 0..50 {
            let r = c.run(i);
            for (n, v) in &r.parameters {
                fnv(&mut hp, n.as_bytes());
                fnv(&mut hp, &v.to_bits().to_le_bytes());
            }
            // Fields added after the recording, at their defaults, are the
            // only differences in the scenario's Debug text: drop them.
            let mut text = format!("{:?}", r.scenario);
            for added in [
                ", horizontal: HorizontalGust { amplitude_m_s: 0.0, from_deg: 0.0, onset_s: 0.0, duration_s: 0.0 }",
                ", filter: None",
                ", infeasible: Nominal",
                ", rate_priority: 1.0",
                ", altitude_rate_governor: None",
                ", vertical_eso_bandwidth_rad_s: None",
                ", horizontal_eso_bandwidth_rad_s: None",
                ", corridor_projection: Held",
                ", vertical_command: Increment",
                ", release_dwell_s: None",
                ", updraft_escape_m_s2: None, updraft_escape_max_s: 4.0",
                ", allocation_saturation: LeastSquares",
                ", inputs: None",
            ] {
                text = text.replace(added, "");
            }
            fnv(&mut hs, text.as_bytes());
        }
        (hp, hs)
    }

    #[test]
    fn runs_are_bit_identical_to_the_struct_era() {
        // Recorded from the code before the dispersion table (commit e5a2999).
        let c = spec(LHS).unwrap();
        assert_eq!(
            digests(&c),
            (0xf98b_45ee_e276_abe8, 0xa259_d0a4_6ca9_8602),
            "latin hypercube"
        );
        let bits = |r: &RunPlan| -> Vec<(&str, u64)> {
            r.parameters.iter().map(|p| (p.0, p.1.to_bits())).collect()
        };
        assert_eq!(
            bits(&c.run(0)),
            [
                ("mass_scale", 0x3ff27cba452b8197),
                ("izz_scale", 0x3fee6e90783952f2),
                ("cog_offset_y_m", 0x3f93d2e2c34b44e8),
                ("wind_from_deg", 0x4056800000000000),
                ("shear_ref_speed_m_s", 0x4008000000000000),
                ("gust_east_onset_s", 0x402c000000000000),
                ("noise_scale", 0x3ff6d6ffb430c537)
            ]
        );
        let c = spec(SOBOL).unwrap();
        assert_eq!(
            digests(&c),
            (0x13e8_91e1_cc66_a4fb, 0x4d16_18d0_8979_0c5a),
            "sobol"
        );
        let r = c.run(0);
        assert_eq!(
            bits(&r)[..2],
            [
                ("ixx_scale", 0x3fef64518e333334),
                ("wind_speed_m_s", 0x4011a84e190c0000)
            ]
        );
        // The dispersed faults of run 0 as the old columns held them.
        assert_eq!(r.faults.failed_rotors(), vec![15, 16, 17]);
        let b = |v: Vec<f64>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            b(r.faults.final_alphas()),
            [0x3fdddcf5c0e00000, 0x3fd5ebdb0c200000, 0x3fb8077810000000]
        );
        assert_eq!(
            b(r.faults.first_onsets_s()),
            [0x405de44ae3c00000, 0x4041d03d377c0000, 0x40564505de660000]
        );
        assert_eq!(c.run(1).faults.failed_rotors(), vec![4]);
    }

    fn eq71_base() -> Scenario {
        let mut s = Scenario::default();
        s.environment.faults = crate::faults::FaultSchedule::paper_eq71();
        s
    }

    fn on(base: Scenario, text: &str) -> Campaign {
        let spec: CampaignSpec = toml::from_str(text).unwrap();
        Campaign::new(spec, base).unwrap()
    }

    #[test]
    fn rows_describe_the_base_scenarios_faults() {
        // Eq. 71 over the 220 s loop, no [faults]: every run has the 8 rotors.
        let c = on(eq71_base(), LHS);
        for i in 0..50 {
            let f = c.run(i).faults;
            assert_eq!(f.failed_rotors(), vec![1, 3, 6, 7, 11, 14, 16, 18]);
            assert_eq!(
                f.final_alphas(),
                vec![0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.6, 0.0]
            );
            assert_eq!(
                f.first_onsets_s(),
                vec![40.0, 90.0, 90.0, 180.0, 180.0, 140.0, 180.0, 140.0]
            );
            assert_eq!(f.events.len(), 9);
        }
    }

    const STEP_FAULTS: &str = "name = \"f\"\nseed = 3\nruns = 40\nscenario = \"paper/s3\"\n[faults]\ncount = { dist = \"int_range\", low = 1, high = 2 }\nseverity = { dist = \"uniform\", low = 0.1, high = 0.4 }\nonset_s = { dist = \"uniform\", low = 20.0, high = 200.0 }\n";

    /// The dispersed faults computed independently of `flown`: from the
    /// sampled events themselves (one step per rotor, ascending).
    fn dispersed(r: &RunPlan) -> Vec<(usize, f64, f64)> {
        r.scenario
            .environment
            .faults
            .events
            .iter()
            .filter_map(|e| match *e {
                FaultEvent::Step {
                    rotor,
                    start_s,
                    alpha,
                } if alpha < 0.45 && alpha > 0.05 => Some((rotor, alpha, start_s)),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn replace_describes_only_the_dispersed_faults() {
        let c = on(eq71_base(), STEP_FAULTS);
        let plain = spec(STEP_FAULTS).unwrap(); // default base: no faults of its own
        for i in 0..40 {
            let r = c.run(i);
            // The eq. 71 events are gone; what is left is the default base's run.
            assert_eq!(
                r.scenario.environment.faults,
                plain.run(i).scenario.environment.faults
            );
            let want = dispersed(&r);
            assert!(!want.is_empty() && want.len() <= 2);
            assert_eq!(r.scenario.environment.faults.events.len(), want.len());
            let got: Vec<(usize, f64, f64)> = r
                .faults
                .rotors
                .iter()
                .map(|x| (x.rotor, x.final_alpha, x.first_onset_s))
                .collect();
            assert_eq!(got, want, "run {i}");
        }
    }

    #[test]
    fn keep_flies_the_union_and_the_later_event_decides() {
        let keep = format!("{STEP_FAULTS}scenario_faults = \"keep\"\n");
        let c = on(eq71_base(), &keep);
        let eq71 = [1, 3, 6, 7, 11, 14, 16, 18];
        let mut both = 0;
        for i in 0..40 {
            let r = c.run(i);
            let events = &r.scenario.environment.faults.events;
            // Base events first, then the dispersed ones.
            assert_eq!(
                events[..9],
                crate::faults::FaultSchedule::paper_eq71().events[..]
            );
            let extra = dispersed(&r);
            assert_eq!(events.len(), 9 + extra.len());
            let mut rotors: Vec<usize> = eq71.to_vec();
            rotors.extend(extra.iter().map(|x| x.0));
            rotors.sort_unstable();
            rotors.dedup();
            assert_eq!(r.faults.failed_rotors(), rotors, "run {i}");
            assert_eq!(r.faults.events.len(), events.len());
            for &(rotor, alpha, onset) in &extra {
                let d = r.faults.rotors.iter().find(|x| x.rotor == rotor).unwrap();
                let base = crate::faults::FaultSchedule::paper_eq71().flown(220.0);
                match base.rotors.iter().find(|x| x.rotor == rotor) {
                    None => assert_eq!((d.final_alpha, d.first_onset_s), (alpha, onset)),
                    Some(b) => {
                        both += 1;
                        // Faulted by both: the first onset is the earlier one, and
                        // α at 220 s is set by whichever event started last.
                        assert_eq!(d.first_onset_s, b.first_onset_s.min(onset));
                        let last_base_start = events[..9]
                            .iter()
                            .filter(|e| e.rotor() == rotor)
                            .map(FaultEvent::start_s)
                            .fold(f64::NEG_INFINITY, f64::max);
                        let want = if onset >= last_base_start {
                            alpha
                        } else {
                            b.final_alpha
                        };
                        assert_eq!(d.final_alpha, want, "run {i} rotor {rotor}");
                    }
                }
            }
        }
        assert!(both > 0, "no run faulted an eq. 71 rotor twice");
        // The default is written out as before: no scenario_faults key.
        let text = toml::to_string(&spec(STEP_FAULTS).unwrap().spec).unwrap();
        assert!(!text.contains("scenario_faults"), "{text}");
        let text = toml::to_string(&c.spec).unwrap();
        assert!(text.contains("scenario_faults = \"keep\""), "{text}");
    }

    #[test]
    fn keep_by_hand_on_rotor_6() {
        // Eq. 71's rotor 6 (ramp 90–140 s to 0.5, step 0.5 at 140 s) plus a
        // dispersed total loss at 100 s, then at 160 s.
        for (onset, alpha) in [(100.0, 0.5), (160.0, 0.0)] {
            let text = format!("name = \"k\"\nseed = 1\nruns = 1\nscenario = \"paper/s3\"\n[faults]\nwhich = {{ sets = [[6]] }}\nonset_s = {{ dist = \"fixed\", value = {onset} }}\nscenario_faults = \"keep\"\n");
            let r = on(eq71_base(), &text).run(0);
            let six = &r.faults.rotors[2];
            assert_eq!(six.rotor, 6);
            // At 100 s the dispersed loss is overtaken by eq. 71's 140 s step
            // (α = 0.5 at the end); at 160 s it is the last and α ends at 0.
            assert_eq!((six.first_onset_s, six.final_alpha), (90.0, alpha));
            let six_events: Vec<f64> = r
                .faults
                .events
                .iter()
                .filter(|e| e.rotor() == 6)
                .map(FaultEvent::start_s)
                .collect();
            let mut want = vec![90.0, 140.0, onset];
            want.sort_by(f64::total_cmp);
            assert_eq!(six_events, want);
        }
    }

    /// Saltelli: mass and wind uniform, turbulence fixed (not a factor),
    /// uniform faults: d = 3 factors (mass_scale, wind_speed_m_s, faults),
    /// groups of 5 runs.
    const SALTELLI: &str = "name = \"s\"\nseed = 5\nruns = 40\nscenario = \"paper/s3\"\nsampling = \"saltelli\"\n[dispersions]\nmass_scale = { dist = \"uniform\", low = 0.8, high = 1.2 }\nwind_speed_m_s = { dist = \"uniform\", low = 0.0, high = 5.0 }\nturbulence_w20_m_s = { dist = \"fixed\", value = 2.0 }\n[faults]\ncount = { dist = \"int_range\", low = 0, high = 2 }\nseverity = { dist = \"uniform\", low = 0.0, high = 0.5 }\nonset_s = { dist = \"uniform\", low = 30.0, high = 150.0 }\n";

    #[test]
    fn saltelli_groups_swap_one_factor_each() {
        let c = spec(SALTELLI).unwrap();
        assert_eq!(
            c.spec.saltelli_parameters(),
            ["mass_scale", "wind_speed_m_s"]
        );
        let value = |r: &RunPlan, name: &str| r.parameters.iter().find(|p| p.0 == name).unwrap().1;
        let mut fault_sets_differ = 0;
        for k in 0..8u64 {
            let g: Vec<RunPlan> = (5 * k..5 * k + 5).map(|i| c.run(i)).collect();
            let (a, b) = (&g[0], &g[1]);
            assert!(g.iter().all(|r| value(r, "turbulence_w20_m_s") == 2.0));
            assert_ne!(value(a, "mass_scale"), value(b, "mass_scale"));
            // A_B^(mass): B's mass, A's wind and faults; A's flight seed.
            assert_eq!(value(&g[2], "mass_scale"), value(b, "mass_scale"));
            assert_eq!(value(&g[2], "wind_speed_m_s"), value(a, "wind_speed_m_s"));
            assert_eq!(g[2].faults, a.faults);
            // A_B^(wind).
            assert_eq!(value(&g[3], "mass_scale"), value(a, "mass_scale"));
            assert_eq!(value(&g[3], "wind_speed_m_s"), value(b, "wind_speed_m_s"));
            assert_eq!(g[3].faults, a.faults);
            // A_B^(faults): B's faults, A's parameters.
            assert_eq!(g[4].parameters, a.parameters);
            assert_eq!(g[4].faults, b.faults);
            fault_sets_differ += usize::from(a.faults != b.faults);
            // A and its swaps fly one seed, B another; sample = run index.
            assert!(g
                .iter()
                .enumerate()
                .all(|(j, r)| r.sample == 5 * k + j as u64));
            assert!(g
                .iter()
                .all(|r| (r.seed == a.seed) == (r.index != 5 * k + 1)));
            assert_eq!(a.seed, run_seed(5, 2 * k));
            assert_eq!(b.seed, run_seed(5, 2 * k + 1));
            assert_eq!(c.run(5 * k + 2), g[2], "a pure function of the index");
        }
        assert!(
            fault_sets_differ >= 6,
            "A's and B's faults are drawn independently"
        );
        // Crossed variants each fly the whole design: run 2i and 2i + 1 are sample i.
        let c = spec(&format!(
            "{}{TWO_VARIANTS}",
            SALTELLI.replace("runs = 40", "runs = 80")
        ))
        .unwrap();
        let (a, b) = (c.run(14), c.run(15));
        assert_eq!((a.sample, b.sample), (7, 7));
        assert_eq!(
            (a.parameters.clone(), a.faults.clone(), a.seed),
            (b.parameters, b.faults, b.seed)
        );
        assert_eq!(a.seed, run_seed(5, 2));
    }

    #[test]
    fn saltelli_specs_that_would_break_the_statistics_are_refused() {
        let with = |from: &str, to: &str| spec(&SALTELLI.replace(from, to)).unwrap_err();
        let e = with("runs = 40", "runs = 42");
        assert_eq!(e.field, "runs");
        assert!(
            e.message
                .contains("d = 3 factors (mass_scale, wind_speed_m_s, faults)")
                && e.message.contains("multiple of 5, got 42 (e.g. 40 or 45)"),
            "{e}"
        );
        let e = spec(&format!(
            "{}{TWO_VARIANTS}",
            SALTELLI.replace("runs = 40", "runs = 52")
        ))
        .unwrap_err();
        assert_eq!(e.field, "runs");
        assert!(
            e.message.contains("each of the 2 crossed variants")
                && e.message.contains("multiple of 10"),
            "{e}"
        );
        let cycled = SALTELLI.replace("[dispersions]", "design = \"cycled\"\n[dispersions]");
        let e = spec(&format!("{cycled}{TWO_VARIANTS}")).unwrap_err();
        assert_eq!(e.field, "design", "{e}");
        let e = spec(&format!(
            "{SALTELLI}[stop]\nclaim = {{ max_failure_rate = 0.05, confidence = 0.95 }}\n"
        ))
        .unwrap_err();
        assert_eq!(e.field, "sampling");
        assert!(e.message.contains("Saltelli design"), "{e}");
        let e = with(
            "count = { dist = \"int_range\", low = 0, high = 2 }",
            "which = { every_combination = [1] }",
        );
        assert_eq!(e.field, "faults.which.every_combination");
        let e = spec(&format!("{BASE}sampling = \"saltelli\"\n[dispersions]\nmass_scale = {{ dist = \"fixed\", value = 1.0 }}\n")).unwrap_err();
        assert_eq!(e.field, "sampling");
        assert!(e.message.contains("at least one factor"), "{e}");
        // Without [faults] the parameters alone: d = 2, groups of 4.
        let no_faults = SALTELLI
            .split("[faults]")
            .next()
            .unwrap()
            .replace("runs = 40", "runs = 44");
        let c = spec(&no_faults).unwrap();
        // Run 7 is A_B^(wind) of group 1 (runs 4 … 7): A's mass, B's wind.
        let (a, b, ab) = (c.run(4), c.run(5), c.run(7));
        assert_eq!(ab.parameters[0], a.parameters[0]);
        assert_eq!(ab.parameters[1], b.parameters[1]);
        assert_eq!(ab.parameters[1].0, "wind_speed_m_s");
    }
}
