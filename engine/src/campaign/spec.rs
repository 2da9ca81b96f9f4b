//! The campaign spec (issue #4): a base scenario, dispersions, a sampling
//! plan, success criteria and a number of runs — and how run i's scenario
//! follows from (campaign seed, i) alone.

use serde::{Deserialize, Serialize};

use crate::campaign::distribution::{Distribution, Range};
use crate::campaign::sampling::{run_seed, SamplingMethod, SamplingPlan};
use crate::config_error::{non_negative, ConfigError};
use crate::control::allocation::AllocationMode;
use crate::control::outer::OuterLaw;
use crate::control::report::{FlightOutcome, FlightReport};
use crate::control::scenario::Scenario;
use crate::faults::FaultEvent;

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
    /// Dispersed parameters.
    #[serde(default)]
    pub dispersions: Dispersions,
    /// Dispersed actuator faults (replacing the base scenario's faults when given).
    #[serde(default)]
    pub faults: Option<FaultDispersion>,
    /// Controller variants as a factor: run i flies variant i mod len.
    #[serde(default)]
    pub variants: Vec<Variant>,
    /// What makes a run a success.
    #[serde(default)]
    pub success: SuccessCriteria,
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

/// Parameters that vary from run to run; each absent one keeps the base scenario's value.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dispersions {
    /// Flown mass / nominal.
    pub mass_scale: Option<Distribution>,
    /// Flown I_xx / nominal.
    pub ixx_scale: Option<Distribution>,
    /// Flown I_yy / nominal.
    pub iyy_scale: Option<Distribution>,
    /// Flown I_zz / nominal.
    pub izz_scale: Option<Distribution>,
    /// CoG offset, body x \[m\].
    pub cog_offset_x_m: Option<Distribution>,
    /// CoG offset, body y \[m\].
    pub cog_offset_y_m: Option<Distribution>,
    /// CoG offset, body z \[m\].
    pub cog_offset_z_m: Option<Distribution>,
    /// Steady wind speed \[m/s\].
    pub wind_speed_m_s: Option<Distribution>,
    /// Steady wind direction it comes from \[deg\].
    pub wind_from_deg: Option<Distribution>,
    /// Shear reference speed at 20 ft \[m/s\].
    pub shear_ref_speed_m_s: Option<Distribution>,
    /// Dryden W20 \[m/s\].
    pub turbulence_w20_m_s: Option<Distribution>,
    /// Turbulence direction \[deg\].
    pub turbulence_from_deg: Option<Distribution>,
    /// North gust amplitude \[m/s\].
    pub gust_north_amplitude_m_s: Option<Distribution>,
    /// North gust onset \[s\].
    pub gust_north_onset_s: Option<Distribution>,
    /// North gust duration \[s\].
    pub gust_north_duration_s: Option<Distribution>,
    /// East gust amplitude \[m/s\].
    pub gust_east_amplitude_m_s: Option<Distribution>,
    /// East gust onset \[s\].
    pub gust_east_onset_s: Option<Distribution>,
    /// East gust duration \[s\].
    pub gust_east_duration_s: Option<Distribution>,
    /// Down gust amplitude (negative = updraft) \[m/s\].
    pub gust_down_amplitude_m_s: Option<Distribution>,
    /// Down gust onset \[s\].
    pub gust_down_onset_s: Option<Distribution>,
    /// Down gust duration \[s\].
    pub gust_down_duration_s: Option<Distribution>,
    /// Multiplier on eq. 70's torques.
    pub disturbance_scale: Option<Distribution>,
    /// Multiplier on the sensor noise.
    pub noise_scale: Option<Distribution>,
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
    /// Safety filter on or off, if it differs.
    #[serde(default)]
    pub safety_filter: Option<bool>,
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
    /// `(success, failure_reason)`; the reason names the first criterion missed.
    pub fn judge(&self, r: &FlightReport) -> (bool, Option<String>) {
        if self.completed && r.outcome != FlightOutcome::Completed {
            return (
                false,
                Some(format!("{} ({})", r.outcome.as_str(), r.outcome_detail)),
            );
        }
        if let Some(tol) = self.barrier_tolerance {
            for (name, h) in [
                ("h1", r.h1_min),
                ("h2", r.h2_min),
                ("h3", r.h3_min),
                ("h4", r.h4_min),
            ] {
                if h < -tol {
                    return (false, Some(format!("{name}_min {h:.4} < -{tol}")));
                }
            }
        }
        let limits = [
            ("rrmse_pos_pct", r.rrmse_pos_pct, self.max_rrmse_pos_pct),
            (
                "max_cross_track_m",
                r.max_cross_track_m,
                self.max_cross_track_m,
            ),
            ("mae_z_m", r.mae_z_m, self.max_mae_z_m),
        ];
        for (name, value, limit) in limits {
            if let Some(limit) = limit {
                if !(value <= limit) {
                    return (false, Some(format!("{name} {value:.4} > {limit}")));
                }
            }
        }
        (true, None)
    }
}

/// Everything sampled for one run: its scenario and the values to log as columns.
#[derive(Debug, Clone, PartialEq)]
pub struct RunPlan {
    /// Run index (0-based).
    pub index: u64,
    /// The run's flight seed.
    pub seed: u64,
    /// The scenario it flies.
    pub scenario: Scenario,
    /// Sampled scalar parameters, by column name, in a fixed order.
    pub parameters: Vec<(&'static str, f64)>,
    /// Failed rotors (1-based), ascending.
    pub failed_rotors: Vec<usize>,
    /// Their severities (α after the fault) and onsets \[s\], rotor order.
    pub fault_severities: Vec<f64>,
    /// Onsets \[s\], rotor order.
    pub fault_onsets_s: Vec<f64>,
    /// Controller variant name ("base" without a factor).
    pub variant: String,
}

/// Names and allowed ranges of the dispersions, in dimension order.
fn dispersion_fields(d: &Dispersions) -> [(&'static str, &Option<Distribution>, Range); 23] {
    [
        ("mass_scale", &d.mass_scale, Range::POSITIVE),
        ("ixx_scale", &d.ixx_scale, Range::POSITIVE),
        ("iyy_scale", &d.iyy_scale, Range::POSITIVE),
        ("izz_scale", &d.izz_scale, Range::POSITIVE),
        ("cog_offset_x_m", &d.cog_offset_x_m, Range::ANY),
        ("cog_offset_y_m", &d.cog_offset_y_m, Range::ANY),
        ("cog_offset_z_m", &d.cog_offset_z_m, Range::ANY),
        ("wind_speed_m_s", &d.wind_speed_m_s, Range::NON_NEGATIVE),
        ("wind_from_deg", &d.wind_from_deg, Range::ANY),
        (
            "shear_ref_speed_m_s",
            &d.shear_ref_speed_m_s,
            Range::NON_NEGATIVE,
        ),
        (
            "turbulence_w20_m_s",
            &d.turbulence_w20_m_s,
            Range::NON_NEGATIVE,
        ),
        ("turbulence_from_deg", &d.turbulence_from_deg, Range::ANY),
        (
            "gust_north_amplitude_m_s",
            &d.gust_north_amplitude_m_s,
            Range::ANY,
        ),
        (
            "gust_north_onset_s",
            &d.gust_north_onset_s,
            Range::NON_NEGATIVE,
        ),
        (
            "gust_north_duration_s",
            &d.gust_north_duration_s,
            Range::POSITIVE,
        ),
        (
            "gust_east_amplitude_m_s",
            &d.gust_east_amplitude_m_s,
            Range::ANY,
        ),
        (
            "gust_east_onset_s",
            &d.gust_east_onset_s,
            Range::NON_NEGATIVE,
        ),
        (
            "gust_east_duration_s",
            &d.gust_east_duration_s,
            Range::POSITIVE,
        ),
        (
            "gust_down_amplitude_m_s",
            &d.gust_down_amplitude_m_s,
            Range::ANY,
        ),
        (
            "gust_down_onset_s",
            &d.gust_down_onset_s,
            Range::NON_NEGATIVE,
        ),
        (
            "gust_down_duration_s",
            &d.gust_down_duration_s,
            Range::POSITIVE,
        ),
        (
            "disturbance_scale",
            &d.disturbance_scale,
            Range::NON_NEGATIVE,
        ),
        ("noise_scale", &d.noise_scale, Range::NON_NEGATIVE),
    ]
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
    plan: SamplingPlan,
    rotor_count: usize,
    max_faults: usize,
    enumerated: Vec<Vec<usize>>,
}

impl Campaign {
    /// Validates `spec` against `base` (its resolved scenario).
    pub fn new(spec: CampaignSpec, base: Scenario) -> Result<Self, ConfigError> {
        if spec.name.trim().is_empty() {
            return Err(ConfigError::new("name", "must not be empty"));
        }
        if spec.runs == 0 {
            return Err(ConfigError::new("runs", "must be at least 1"));
        }
        base.validate().map_err(|e| e.within("scenario"))?;
        for (name, dist, range) in dispersion_fields(&spec.dispersions) {
            if let Some(d) = dist {
                d.validate(&format!("dispersions.{name}"), range)?;
            }
        }
        let rotor_count = base.vehicle.rotor_count();
        let (max_faults, enumerated) = match &spec.faults {
            None => (0, Vec::new()),
            Some(f) => validate_faults(f, rotor_count, spec.runs)?,
        };
        for (k, v) in spec.variants.iter().enumerate() {
            if v.name.trim().is_empty() {
                return Err(ConfigError::new(
                    format!("variants[{k}].name"),
                    "must not be empty",
                ));
            }
        }
        if let Some(t) = spec.success.barrier_tolerance {
            non_negative("success.barrier_tolerance", t)?;
        }
        let dims = dispersion_fields(&spec.dispersions).len() + 1 + 3 * max_faults;
        let plan = SamplingPlan::new(spec.sampling, spec.seed, spec.runs, dims)
            .map_err(|e| e.within("sampling"))?;
        Ok(Self {
            spec,
            base,
            plan,
            rotor_count,
            max_faults,
            enumerated,
        })
    }

    /// Run `index`'s scenario and sampled values: a pure function of (seed, index).
    pub fn run(&self, index: u64) -> RunPlan {
        let mut u = vec![0.0; self.plan.dims()];
        self.plan.point(index, &mut u);
        let mut scenario = self.base.clone();
        let mut parameters = Vec::new();
        let fields = dispersion_fields(&self.spec.dispersions);
        for (dim, (name, dist, _)) in fields.iter().enumerate() {
            if let Some(d) = dist {
                let value = d.sample(u[dim]);
                apply(&mut scenario, name, value);
                parameters.push((*name, value));
            }
        }
        let mut failed_rotors = Vec::new();
        let mut fault_severities = Vec::new();
        let mut fault_onsets_s = Vec::new();
        if let Some(f) = &self.spec.faults {
            let base_dim = fields.len();
            let rotors: Vec<usize> = match &f.which {
                RotorSelection::EveryCombination(_) => {
                    self.enumerated[(index % self.enumerated.len() as u64) as usize].clone()
                }
                RotorSelection::Sets(sets) => {
                    sets[((u[base_dim] * sets.len() as f64) as usize).min(sets.len() - 1)].clone()
                }
                RotorSelection::Uniform => {
                    let k = (f.count.sample(u[base_dim]).round().max(0.0) as usize)
                        .min(self.max_faults);
                    // Without replacement: the m-th pick indexes the rotors not yet taken.
                    let mut pool: Vec<usize> = (1..=self.rotor_count).collect();
                    let mut picked = Vec::with_capacity(k);
                    for m in 0..k {
                        let x = u[base_dim + 1 + 3 * m];
                        picked.push(
                            pool.remove(((x * pool.len() as f64) as usize).min(pool.len() - 1)),
                        );
                    }
                    picked
                }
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
            scenario.environment.faults.events = faults
                .iter()
                .map(|&(rotor, alpha, onset)| match f.shape {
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
                })
                .collect();
            for (r, a, o) in faults {
                failed_rotors.push(r);
                fault_severities.push(a);
                fault_onsets_s.push(o);
            }
        }
        let variant = if self.spec.variants.is_empty() {
            "base".to_string()
        } else {
            let v = &self.spec.variants[(index % self.spec.variants.len() as u64) as usize];
            if let Some(law) = v.outer_law {
                scenario.controller.outer_law = law;
            }
            if let Some(a) = v.allocation {
                scenario.controller.allocation = a;
            }
            if let Some(on) = v.safety_filter {
                scenario.safety.enabled = on;
            }
            v.name.clone()
        };
        RunPlan {
            index,
            seed: run_seed(self.spec.seed, index),
            scenario,
            parameters,
            failed_rotors,
            fault_severities,
            fault_onsets_s,
            variant,
        }
    }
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

/// Writes one sampled value into the scenario.
fn apply(s: &mut Scenario, name: &str, v: f64) {
    let w = &mut s.environment.wind;
    match name {
        "mass_scale" => s.uncertainty.mass_scale = v,
        "ixx_scale" => s.uncertainty.ixx_scale = v,
        "iyy_scale" => s.uncertainty.iyy_scale = v,
        "izz_scale" => s.uncertainty.izz_scale = v,
        "cog_offset_x_m" => s.uncertainty.cog_offset_m[0] = v,
        "cog_offset_y_m" => s.uncertainty.cog_offset_m[1] = v,
        "cog_offset_z_m" => s.uncertainty.cog_offset_m[2] = v,
        "wind_speed_m_s" => w.steady.speed_m_s = v,
        "wind_from_deg" => w.steady.from_deg = v,
        "shear_ref_speed_m_s" => w.shear.ref_speed_m_s = v,
        "turbulence_w20_m_s" => w.turbulence.w20_m_s = v,
        "turbulence_from_deg" => w.turbulence.from_deg = v,
        "gust_north_amplitude_m_s" => w.gusts.north.amplitude_m_s = v,
        "gust_north_onset_s" => w.gusts.north.onset_s = v,
        "gust_north_duration_s" => w.gusts.north.duration_s = v,
        "gust_east_amplitude_m_s" => w.gusts.east.amplitude_m_s = v,
        "gust_east_onset_s" => w.gusts.east.onset_s = v,
        "gust_east_duration_s" => w.gusts.east.duration_s = v,
        "gust_down_amplitude_m_s" => w.gusts.down.amplitude_m_s = v,
        "gust_down_onset_s" => w.gusts.down.onset_s = v,
        "gust_down_duration_s" => w.gusts.down.duration_s = v,
        "disturbance_scale" => s.environment.disturbance.scale = v,
        "noise_scale" => s.sensors.noise_scale = v,
        other => unreachable!("dispersion_fields lists every name apply knows: {other}"),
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
        let mut sets: Vec<Vec<usize>> = (0..171).map(|i| c.run(i).failed_rotors).collect();
        assert_eq!(sets[0], vec![1]);
        assert_eq!(sets[18], vec![1, 2]);
        sets.sort();
        sets.dedup();
        assert_eq!(sets.len(), 171);
        let r = c.run(20);
        assert_eq!(r.scenario.environment.faults.events.len(), 2);
        assert_eq!(r.fault_onsets_s, vec![60.0, 60.0]);
        assert_eq!(r.fault_severities, vec![0.0, 0.0]);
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
            let mut d = r.failed_rotors.clone();
            d.dedup();
            assert_eq!(
                d.len(),
                r.failed_rotors.len(),
                "run {i}: {:?}",
                r.failed_rotors
            );
            assert!(r.failed_rotors.iter().all(|&x| (1..=18).contains(&x)));
            assert!(r.fault_severities.iter().all(|a| (0.0..=0.5).contains(a)));
            counts[r.failed_rotors.len()] += 1;
            for e in &r.scenario.environment.faults.events {
                assert!(matches!(e, FaultEvent::Ramp { .. }));
            }
        }
        assert!(counts.iter().all(|&n| n > 20), "{counts:?}");
    }

    #[test]
    fn variants_cycle_by_run_index() {
        let c = spec(&format!(
            "{BASE}[[variants]]\nname = \"eso-pd\"\n[[variants]]\nname = \"pd\"\nouter_law = \"pd\"\n"
        ))
        .unwrap();
        assert_eq!(c.run(4).variant, "eso-pd");
        assert_eq!(c.run(5).variant, "pd");
        assert_eq!(c.run(5).scenario.controller.outer_law, OuterLaw::Pd);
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
        let mut r = FlightReport {
            mae_x_m: 0.5,
            mae_y_m: 0.5,
            mae_z_m: 0.2,
            rmse_pos_m: 1.0,
            rrmse_att_pct: 2.0,
            rrmse_pos_pct: 0.3,
            nmauee_inner_pct: 30.0,
            nmauee_outer_pct: 15.0,
            control_effort_n: 900.0,
            fdd_mae: 0.01,
            fdd_detect_s: None,
            fdd_undetected: 0,
            fdd_false_alarm_s: 0.0,
            h1_min: 50.0,
            h2_min: 5.0,
            h3_min: 1.0,
            h4_min: -0.2,
            h1_violation_s: 0.0,
            h2_violation_s: 0.0,
            h3_violation_s: 0.0,
            h4_violation_s: 0.5,
            max_cross_track_m: 3.0,
            qp_solves: 0,
            qp_infeasible: 0,
            outcome: FlightOutcome::Completed,
            outcome_detail: String::new(),
            sim_time_s: 220.0,
        };
        let c = SuccessCriteria {
            barrier_tolerance: Some(0.05),
            max_cross_track_m: Some(5.0),
            ..SuccessCriteria::default()
        };
        let (ok, why) = c.judge(&r);
        assert!(!ok);
        assert!(why.unwrap().starts_with("h4_min"));
        r.h4_min = 0.1;
        assert_eq!(c.judge(&r), (true, None));
        r.outcome = FlightOutcome::Crashed;
        assert!(c.judge(&r).1.unwrap().starts_with("crashed"));
    }
}
