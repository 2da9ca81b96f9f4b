//! `[rare_event]` (issue #18): a campaign that estimates a small failure
//! probability with subset simulation or importance sampling instead of
//! counting failures among i.i.d. runs.
//!
//! **The input space.** Everything random in a flight:
//! - every dispersion that is not `fixed`, and every random fault
//!   coordinate (which rotor, severity, onset), one standard-normal
//!   coordinate each, mapped to the unit coordinate the plain campaign would
//!   use by Φ and then through the dispersion's own inverse CDF
//!   ([`crate::campaign::distribution::Distribution::sample`]), so each has
//!   exactly its spec distribution;
//! - the discrete fault combination, **stratified** ([`Stratum`]): with
//!   `which = "uniform"` one stratum per fault count k (its probability from
//!   `faults.count`; which k rotors stays random inside the stratum), with
//!   `sets` or `every_combination` one per rotor set (equally likely). Each
//!   stratum is estimated on its own and p = Σ P_s p_s; strata with
//!   P_s < `min_stratum_probability` are not flown and their total
//!   probability is added to the interval's upper end;
//! - the flight's stream seed (turbulence, sensor noise, the network's
//!   centres: everything a plain run draws from its `seed`), carried by the
//!   estimator beside u: drawn from its prior at level 0 and in every
//!   importance-sampling stage, kept or refreshed by the Markov chains
//!   (`stream_refresh`), see `gauntlet_rare`.
//!
//! Every run stores u (`rare_u`), its stream (`seed`) and its stratum, so it
//! replays alone from its row.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, Normal};

use crate::campaign::distribution::Distribution;
use crate::config_error::ConfigError;
use gauntlet_rare::importance::Family;
use gauntlet_rare::{ImportanceConfig, Mcmc, RareError, SubsetConfig};

/// `[rare_event]` as written in a spec. Which fields apply depends on the
/// method; a field of the other method is an error naming it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RareEventSpec {
    /// `subset_simulation` or `importance_sampling`.
    pub method: RareMethod,
    /// Subset simulation: the conditional probability of each level (0, 0.5].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p0: Option<f64>,
    /// Subset simulation: runs per level N (N·p0 an integer ≥ 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n_per_level: Option<usize>,
    /// Subset simulation: most levels (default 30).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_levels: Option<usize>,
    /// Subset simulation: `pcn` (default) or `componentwise`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mcmc: Option<McmcKind>,
    /// pCN: the initial scale λ (0, 1] (default 0.6).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_scale: Option<f64>,
    /// pCN: adapt λ towards `target_acceptance` (default true).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adapt: Option<bool>,
    /// pCN: the acceptance rate λ is adapted to (default 0.44).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_acceptance: Option<f64>,
    /// Componentwise Metropolis: the proposal's standard deviation (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub proposal_std: Option<f64>,
    /// Subset simulation: the probability that a chain step draws a new
    /// stream seed, in (0, 1]; absent: adaptive (`gauntlet_rare`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stream_refresh: Option<f64>,
    /// Importance sampling: runs per cross-entropy stage and in the final stage.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n_per_stage: Option<usize>,
    /// Importance sampling: the elite fraction ρ (0, 0.5] (default 0.1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rho: Option<f64>,
    /// Importance sampling: most cross-entropy stages (default 20).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_stages: Option<usize>,
    /// Importance sampling: `mean_shift` (default), `diagonal`,
    /// `gaussian_mixture` or `mixture`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub family: Option<FamilyKind>,
    /// Importance sampling with `family = "mixture"`: the centres in
    /// standard-normal space (e.g. a search's failure points, `rare_u`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub centres: Option<Vec<Vec<f64>>>,
    /// The mixture components' standard deviation (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub std: Option<f64>,
    /// Importance sampling with `family = "gaussian_mixture"`: the most
    /// components K (default [`DEFAULT_COMPONENTS`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub components: Option<usize>,
    /// Importance sampling with a Gaussian family: keep the prior on the
    /// inputs the failure does not visibly depend on (default true;
    /// `gauntlet_rare::ImportanceConfig::screen`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub screen: Option<bool>,
    /// Fault strata less probable than this are not flown; their total
    /// probability is added to the interval's upper end (default 0: every
    /// stratum of positive probability is flown).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_stratum_probability: Option<f64>,
    /// The turbulence's slow part as inputs: the initial state and one
    /// standard normal per channel and block of this many seconds
    /// ([`crate::wind::turbulence_inputs`]); 0 leaves all of the turbulence
    /// in the stream seed. Default [`default_turbulence_block_s`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub turbulence_block_s: Option<f64>,
}

/// `rare_event.turbulence_block_s` when absent, for a flight `duration_s`
/// long: the flight in 10 blocks, none shorter than 2 s. 2 s is below the
/// Dryden correlation times a hovering or slow vehicle sees (L_w/V ≈ 2–50 s
/// at 50 m), so short flights keep what they feel of the turbulence (on
/// campaigns/rare/hover-gust, measured in docs/design-choices.md); 10
/// blocks keep a long flight's input space at 55 turbulence coordinates,
/// where importance sampling still works.
pub fn default_turbulence_block_s(duration_s: f64) -> f64 {
    (duration_s / 10.0).max(2.0)
}

/// How a rare-event run's inputs hold the turbulence: blocks of
/// `block_steps` turbulence steps, `blocks` of them over the flight.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TurbulenceLayout {
    /// Turbulence steps per block.
    pub block_steps: u32,
    /// Blocks covering the flight.
    pub blocks: usize,
}

impl TurbulenceLayout {
    /// Its standard-normal inputs: the initial state's and the blocks'.
    pub fn dimension(&self) -> usize {
        crate::wind::turbulence_inputs::TurbulenceInputs::dimension(self.blocks)
    }
}

/// `rare_event.method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RareMethod {
    /// Au & Beck (2001).
    SubsetSimulation,
    /// Cross-entropy importance sampling (Rubinstein & Kroese 2004).
    ImportanceSampling,
}

impl RareMethod {
    /// The name a spec uses.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::SubsetSimulation => "subset_simulation",
            Self::ImportanceSampling => "importance_sampling",
        }
    }

    /// The method in words: "subset simulation", "importance sampling".
    pub fn in_words(self) -> &'static str {
        match self {
            Self::SubsetSimulation => "subset simulation",
            Self::ImportanceSampling => "importance sampling",
        }
    }
}

/// `rare_event.mcmc`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum McmcKind {
    /// Preconditioned Crank–Nicolson with adaptive scaling.
    Pcn,
    /// Au & Beck's componentwise ("modified") Metropolis.
    Componentwise,
}

/// `rare_event.family`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FamilyKind {
    /// A Gaussian with unit variances, mean fitted.
    MeanShift,
    /// A Gaussian with a fitted mean and diagonal covariance.
    Diagonal,
    /// A mixture of diagonal Gaussians fitted by EM from N(0, I).
    GaussianMixture,
    /// A Gaussian mixture started at `centres`.
    Mixture,
}

/// `rare_event.components` when not given.
pub const DEFAULT_COMPONENTS: usize = 3;

/// The estimator a stratum runs, configured for its dimension.
#[derive(Debug, Clone, PartialEq)]
pub enum EstimatorConfig {
    /// Subset simulation.
    Subset(SubsetConfig),
    /// Importance sampling.
    Importance(ImportanceConfig),
}

/// The discrete part of a stratum's faults.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StratumFaults {
    /// No `[faults]`: the base scenario's faults, one stratum.
    Base,
    /// `which = "uniform"`: exactly this many rotors fail, which ones
    /// random (uniform without replacement, from the stratum's coordinates).
    Count(usize),
    /// `sets` or `every_combination`: exactly these rotors (1-based).
    Rotors(Vec<usize>),
}

/// The stratum's faults in words, as `summary` and `search` print them.
impl std::fmt::Display for StratumFaults {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Base => f.write_str("the base scenario's faults"),
            Self::Count(0) => f.write_str("no dispersed fault"),
            Self::Count(k) => write!(f, "{k} rotor(s) failed, which ones random"),
            Self::Rotors(set) => {
                let rotors: Vec<String> = set.iter().map(|r| r.to_string()).collect();
                write!(f, "rotors {} failed", rotors.join(", "))
            }
        }
    }
}

/// One stratum of the fault combinations.
#[derive(Debug, Clone, PartialEq)]
pub struct Stratum {
    /// Its number, the `rare_stratum` column.
    pub index: u32,
    /// Its probability under the fault dispersion.
    pub probability: f64,
    /// Its faults.
    pub faults: StratumFaults,
    /// The unit-cube dimensions its first standard-normal coordinates map
    /// to, in order: coordinate i of u is dimension `dims[i]`.
    pub dims: Vec<usize>,
    /// How many coordinates follow them for the turbulence
    /// ([`TurbulenceLayout::dimension`], 0 without).
    pub turbulence_inputs: usize,
    /// Its estimator, with its share of the budget.
    pub estimator: EstimatorConfig,
}

impl Stratum {
    /// The dimension of its input space u.
    pub fn dim(&self) -> usize {
        self.dims.len() + self.turbulence_inputs
    }
}

/// A validated `[rare_event]`: the strata to fly and what was left out.
#[derive(Debug, Clone, PartialEq)]
pub struct RarePlan {
    /// The method.
    pub method: RareMethod,
    /// The strata flown, in `rare_stratum` order.
    pub strata: Vec<Stratum>,
    /// Total probability of the strata not flown (below
    /// `min_stratum_probability`).
    pub omitted_probability: f64,
    /// How many strata were left out.
    pub omitted_strata: usize,
}

impl RarePlan {
    /// The seed of stratum `s`'s estimator: its own stream of the campaign
    /// seed, so strata never share numbers.
    pub fn estimator_seed(campaign_seed: u64, stratum: u32) -> u64 {
        // SplitMix64's finaliser of (seed, "rareevnt", stratum).
        let mut z = campaign_seed
            ^ 0x7261_7265_6576_6e74
            ^ u64::from(stratum).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

/// One stratum of a campaign's input space, before any estimator: what
/// [`crate::campaign::spec::Campaign::input_strata`] lists (also for a
/// falsification search over the same space).
#[derive(Debug, Clone, PartialEq)]
pub struct InputStratum {
    /// Its probability under the fault dispersion.
    pub probability: f64,
    /// Its faults.
    pub faults: StratumFaults,
    /// The unit-cube dimensions its first standard-normal coordinates map to.
    pub dims: Vec<usize>,
    /// How many coordinates follow them for the turbulence (0 without).
    pub turbulence_inputs: usize,
}

impl InputStratum {
    /// The dimension of its input space u.
    pub fn dim(&self) -> usize {
        self.dims.len() + self.turbulence_inputs
    }
}

fn rare_error(e: RareError) -> ConfigError {
    match e {
        RareError::InvalidConfig { field, message } => ConfigError::new(field, message),
        other => ConfigError::new("rare_event", other.to_string()),
    }
}

fn only_for(field: &str, method: RareMethod) -> ConfigError {
    let other = match method {
        RareMethod::SubsetSimulation => "importance_sampling",
        RareMethod::ImportanceSampling => "subset_simulation",
    };
    ConfigError::new(
        format!("rare_event.{field}"),
        format!(
            "applies to method = \"{other}\" only; this campaign's method is \"{}\"",
            method.as_str()
        ),
    )
}

impl RareEventSpec {
    /// Fields given that the method does not use: the first one, as an error.
    fn check_fields(&self) -> Result<(), ConfigError> {
        let ss = [
            ("p0", self.p0.is_some()),
            ("n_per_level", self.n_per_level.is_some()),
            ("max_levels", self.max_levels.is_some()),
            ("mcmc", self.mcmc.is_some()),
            ("initial_scale", self.initial_scale.is_some()),
            ("adapt", self.adapt.is_some()),
            ("target_acceptance", self.target_acceptance.is_some()),
            ("proposal_std", self.proposal_std.is_some()),
            ("stream_refresh", self.stream_refresh.is_some()),
        ];
        let is = [
            ("n_per_stage", self.n_per_stage.is_some()),
            ("rho", self.rho.is_some()),
            ("max_stages", self.max_stages.is_some()),
            ("family", self.family.is_some()),
            ("centres", self.centres.is_some()),
            ("std", self.std.is_some()),
            ("components", self.components.is_some()),
            ("screen", self.screen.is_some()),
        ];
        let foreign: &[(&str, bool)] = match self.method {
            RareMethod::SubsetSimulation => &is,
            RareMethod::ImportanceSampling => &ss,
        };
        if let Some((name, _)) = foreign.iter().find(|(_, given)| *given) {
            return Err(only_for(name, self.method));
        }
        let pcn_only = [
            ("initial_scale", self.initial_scale.is_some()),
            ("adapt", self.adapt.is_some()),
            ("target_acceptance", self.target_acceptance.is_some()),
        ];
        match self.mcmc.unwrap_or(McmcKind::Pcn) {
            McmcKind::Pcn => {
                if self.proposal_std.is_some() {
                    return Err(ConfigError::new(
                        "rare_event.proposal_std",
                        "applies to mcmc = \"componentwise\" only; this campaign's mcmc is \"pcn\"",
                    ));
                }
            }
            McmcKind::Componentwise => {
                if let Some((name, _)) = pcn_only.iter().find(|(_, given)| *given) {
                    return Err(ConfigError::new(
                        format!("rare_event.{name}"),
                        "applies to mcmc = \"pcn\" only; this campaign's mcmc is \"componentwise\"",
                    ));
                }
            }
        }
        let mixture = self.family == Some(FamilyKind::Mixture);
        if !mixture && (self.centres.is_some() || self.std.is_some()) {
            let name = if self.centres.is_some() {
                "centres"
            } else {
                "std"
            };
            return Err(ConfigError::new(
                format!("rare_event.{name}"),
                "applies to family = \"mixture\" only",
            ));
        }
        if self.components.is_some() && self.family != Some(FamilyKind::GaussianMixture) {
            return Err(ConfigError::new(
                "rare_event.components",
                "applies to family = \"gaussian_mixture\" only",
            ));
        }
        if mixture && self.centres.is_none() {
            return Err(ConfigError::new(
                "rare_event.centres",
                "family = \"mixture\" needs centres: a list of points in standard-normal space, one coordinate per random input (e.g. the `rare_u` of failing runs)",
            ));
        }
        Ok(())
    }

    /// The estimator of one stratum of dimension `dim` with `budget` runs.
    pub(crate) fn estimator(
        &self,
        dim: usize,
        budget: usize,
    ) -> Result<EstimatorConfig, ConfigError> {
        match self.method {
            RareMethod::SubsetSimulation => {
                let n = self.n_per_level.ok_or_else(|| {
                    ConfigError::new(
                        "rare_event.n_per_level",
                        "subset simulation needs the runs per level N, e.g. n_per_level = 1000",
                    )
                })?;
                let mut c = SubsetConfig::new(n, budget);
                if let Some(p0) = self.p0 {
                    c.p0 = p0;
                }
                if let Some(m) = self.max_levels {
                    c.max_levels = m;
                }
                c.mcmc = match self.mcmc.unwrap_or(McmcKind::Pcn) {
                    McmcKind::Pcn => {
                        let Mcmc::Pcn {
                            initial_scale,
                            adapt,
                            target_acceptance,
                        } = Mcmc::default()
                        else {
                            unreachable!("the default kernel is pCN")
                        };
                        Mcmc::Pcn {
                            initial_scale: self.initial_scale.unwrap_or(initial_scale),
                            adapt: self.adapt.unwrap_or(adapt),
                            target_acceptance: self.target_acceptance.unwrap_or(target_acceptance),
                        }
                    }
                    McmcKind::Componentwise => Mcmc::ComponentwiseMetropolis {
                        proposal_std: self.proposal_std.unwrap_or(1.0),
                    },
                };
                if let Some(r) = self.stream_refresh {
                    c.stream_refresh = gauntlet_rare::StreamRefresh::Fixed(r);
                }
                c.validate(dim).map_err(rare_error)?;
                Ok(EstimatorConfig::Subset(c))
            }
            RareMethod::ImportanceSampling => {
                let n = self.n_per_stage.ok_or_else(|| {
                    ConfigError::new(
                        "rare_event.n_per_stage",
                        "importance sampling needs the runs per stage, e.g. n_per_stage = 1000",
                    )
                })?;
                let mut c = ImportanceConfig::new(n, budget);
                if let Some(rho) = self.rho {
                    c.rho = rho;
                }
                if let Some(m) = self.max_stages {
                    c.max_stages = m;
                }
                if let Some(screen) = self.screen {
                    c.screen = screen;
                }
                c.family = match self.family.unwrap_or(FamilyKind::MeanShift) {
                    FamilyKind::MeanShift => Family::MeanShift,
                    FamilyKind::Diagonal => Family::Diagonal,
                    FamilyKind::GaussianMixture => Family::GaussianMixture {
                        components: self.components.unwrap_or(DEFAULT_COMPONENTS),
                    },
                    FamilyKind::Mixture => Family::Mixture {
                        centres: self.centres.clone().unwrap_or_default(),
                        std: self.std.unwrap_or(1.0),
                    },
                };
                c.validate(dim).map_err(rare_error)?;
                Ok(EstimatorConfig::Importance(c))
            }
        }
    }

    /// The turbulence inputs of runs `duration_s` long whose turbulence
    /// steps every `turbulence_dt_s`; None when `turbulent` is false (no
    /// run has turbulence) or `turbulence_block_s = 0`.
    pub fn turbulence_layout(
        &self,
        duration_s: f64,
        turbulence_dt_s: f64,
        turbulent: bool,
    ) -> Result<Option<TurbulenceLayout>, ConfigError> {
        let block_s = self
            .turbulence_block_s
            .unwrap_or_else(|| default_turbulence_block_s(duration_s));
        if !(block_s.is_finite() && (block_s == 0.0 || block_s >= turbulence_dt_s)) {
            return Err(ConfigError::new(
                "rare_event.turbulence_block_s",
                format!(
                    "must be 0 (the turbulence stays in the stream seed) or at least the turbulence step, {turbulence_dt_s} s; got {block_s}"
                ),
            ));
        }
        if !turbulent || block_s == 0.0 {
            return Ok(None);
        }
        let block_steps = (block_s / turbulence_dt_s)
            .round()
            .clamp(1.0, u32::MAX as f64) as u32;
        let steps = (duration_s / turbulence_dt_s).ceil().max(1.0);
        Ok(Some(TurbulenceLayout {
            block_steps,
            blocks: (steps / f64::from(block_steps)).ceil() as usize,
        }))
    }

    /// Checks the spec and builds the plan from the fault strata (their
    /// probabilities and random dimensions worked out by the campaign).
    pub(crate) fn plan(
        &self,
        runs: u64,
        drafts: Vec<InputStratum>,
    ) -> Result<RarePlan, ConfigError> {
        self.check_fields()?;
        let floor = self.min_stratum_probability.unwrap_or(0.0);
        if !(0.0..1.0).contains(&floor) {
            return Err(ConfigError::new(
                "rare_event.min_stratum_probability",
                format!("must be in [0, 1), got {floor}"),
            ));
        }
        let (kept, left): (Vec<InputStratum>, Vec<InputStratum>) = drafts
            .into_iter()
            .filter(|d| d.probability > 0.0)
            .partition(|d| d.probability >= floor);
        if kept.is_empty() {
            return Err(ConfigError::new(
                "rare_event.min_stratum_probability",
                format!(
                    "{floor} leaves no fault stratum to fly (the most probable has probability {})",
                    left.iter().map(|d| d.probability).fold(0.0, f64::max)
                ),
            ));
        }
        if self.centres.is_some() && kept.len() > 1 {
            return Err(ConfigError::new(
                "rare_event.centres",
                format!(
                    "mixture centres are points of one stratum's input space, and this campaign has {} fault strata: fly one stratum (e.g. faults.which = {{ sets = [[...]] }} with one set, or raise min_stratum_probability)",
                    kept.len()
                ),
            ));
        }
        let budget = runs / kept.len() as u64;
        let budget = usize::try_from(budget).unwrap_or(usize::MAX);
        let mut strata = Vec::with_capacity(kept.len());
        for (s, d) in kept.into_iter().enumerate() {
            let estimator = self.estimator(d.dim(), budget).map_err(|e| {
                if e.field == "rare_event.runs" {
                    ConfigError::new(
                        "runs",
                        format!(
                            "the budget is split evenly over the {} fault strata flown, {budget} runs each: {}",
                            strata.len().max(s + 1),
                            e.message
                        ),
                    )
                } else if e.field == "dim" {
                    ConfigError::new(
                        "rare_event",
                        "the campaign has no random input: disperse a parameter or the faults",
                    )
                } else {
                    e
                }
            })?;
            strata.push(Stratum {
                index: s as u32,
                probability: d.probability,
                faults: d.faults,
                dims: d.dims,
                turbulence_inputs: d.turbulence_inputs,
                estimator,
            });
        }
        Ok(RarePlan {
            method: self.method,
            strata,
            // fold, not sum: an empty f64 sum is −0.0.
            omitted_probability: left.iter().fold(0.0, |a, d| a + d.probability),
            omitted_strata: left.len(),
        })
    }
}

/// P(count = k) for k = 0..=max under `dist`, counts being
/// `dist.sample(x).round().max(0)` capped at `max` as a plain campaign
/// draws them.
pub(crate) fn count_pmf(dist: &Distribution, max: usize) -> Vec<f64> {
    let mut pmf = vec![0.0; max + 1];
    let slot = |v: f64| (v.round().max(0.0) as usize).min(max);
    match dist {
        Distribution::Fixed { value } => pmf[slot(*value)] = 1.0,
        Distribution::IntRange { low, high } => {
            let n = (high - low + 1) as f64;
            for v in *low..=*high {
                pmf[slot(v as f64)] += 1.0 / n;
            }
        }
        Distribution::Choice { values, weights } => {
            let total: f64 = if weights.is_empty() {
                values.len() as f64
            } else {
                weights.iter().sum()
            };
            for (i, v) in values.iter().enumerate() {
                let w = if weights.is_empty() { 1.0 } else { weights[i] };
                pmf[slot(*v)] += w / total;
            }
        }
        Distribution::Uniform { low, high } => {
            if high <= low {
                pmf[slot(*low)] = 1.0;
            } else {
                for (k, p) in pmf.iter_mut().enumerate() {
                    let (a, b) = rounding_interval(k, max);
                    let len = (b.min(*high) - a.max(*low)).max(0.0);
                    *p = len / (high - low);
                }
            }
        }
        Distribution::TruncatedNormal {
            mean,
            std,
            low,
            high,
        } => {
            let n = Normal::new(*mean, *std).expect("validated: std > 0");
            let mass = n.cdf(*high) - n.cdf(*low);
            for (k, p) in pmf.iter_mut().enumerate() {
                let (a, b) = rounding_interval(k, max);
                let (a, b) = (a.max(*low), b.min(*high));
                *p = if b > a {
                    (n.cdf(b) - n.cdf(a)) / mass
                } else {
                    0.0
                };
            }
        }
    }
    pmf
}

/// The values that round (half away from zero) to count k, with everything
/// below 0.5 counting as 0 and everything from max − 0.5 on as `max`.
fn rounding_interval(k: usize, max: usize) -> (f64, f64) {
    let a = if k == 0 {
        f64::NEG_INFINITY
    } else {
        k as f64 - 0.5
    };
    let b = if k == max {
        f64::INFINITY
    } else {
        k as f64 + 0.5
    };
    (a, b)
}

/// Φ(u): the unit coordinate of standard-normal coordinate u.
pub fn unit_of(u: f64) -> f64 {
    gauntlet_rare::normal::cdf(u)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_turbulence_layout_covers_the_flight_in_blocks() {
        let spec = |block: Option<f64>| RareEventSpec {
            turbulence_block_s: block,
            ..toml::from_str::<RareEventSpec>("method = \"subset_simulation\"").unwrap()
        };
        // 20 s at 0.01 s: 2000 steps, blocks of 200, 10 of them; 5 + 50 inputs.
        let l = spec(None)
            .turbulence_layout(20.0, 0.01, true)
            .unwrap()
            .unwrap();
        assert_eq!((l.block_steps, l.blocks, l.dimension()), (200, 10, 55));
        // A long flight: 10 blocks by default.
        let l = spec(None)
            .turbulence_layout(300.0, 0.01, true)
            .unwrap()
            .unwrap();
        assert_eq!((l.block_steps, l.blocks), (3000, 10));
        // A last block cut short still counts: 2000 steps in blocks of 300.
        let l = spec(Some(3.0))
            .turbulence_layout(20.0, 0.01, true)
            .unwrap()
            .unwrap();
        assert_eq!((l.block_steps, l.blocks), (300, 7));
        assert_eq!(
            spec(Some(0.0)).turbulence_layout(20.0, 0.01, true).unwrap(),
            None
        );
        assert_eq!(
            spec(None).turbulence_layout(20.0, 0.01, false).unwrap(),
            None
        );
        for bad in [0.001, -1.0, f64::NAN] {
            let e = spec(Some(bad))
                .turbulence_layout(20.0, 0.01, true)
                .unwrap_err();
            assert_eq!(e.field, "rare_event.turbulence_block_s", "{bad}");
        }
    }

    #[test]
    fn count_pmf_of_each_distribution_matches_a_hand_count() {
        let ir = Distribution::IntRange { low: 0, high: 2 };
        assert_eq!(count_pmf(&ir, 2), vec![1.0 / 3.0; 3]);
        let ch = Distribution::Choice {
            values: vec![0.0, 1.0, 1.0, 2.0],
            weights: vec![0.5, 0.2, 0.2, 0.1],
        };
        let p = count_pmf(&ch, 2);
        assert!((p[0] - 0.5).abs() < 1e-15 && (p[1] - 0.4).abs() < 1e-15);
        assert!((p[2] - 0.1).abs() < 1e-15);
        // Uniform on [0, 2]: [0, 0.5) → 0, [0.5, 1.5) → 1, [1.5, 2] → 2.
        let un = Distribution::Uniform {
            low: 0.0,
            high: 2.0,
        };
        assert_eq!(count_pmf(&un, 2), vec![0.25, 0.5, 0.25]);
        // A standard normal truncated to [0, 3] has P(count 0) = (Φ(0.5) −
        // 1/2)/(Φ(3) − 1/2) = 0.191462/0.498650 = 0.383962.
        let tn = Distribution::TruncatedNormal {
            mean: 0.0,
            std: 1.0,
            low: 0.0,
            high: 3.0,
        };
        let p = count_pmf(&tn, 3);
        assert!((p[0] - 0.383_962).abs() < 1e-6, "{p:?}");
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert_eq!(
            count_pmf(&Distribution::Fixed { value: 1.0 }, 2),
            [0.0, 1.0, 0.0]
        );
    }

    use crate::campaign::spec::{Campaign, CampaignSpec};
    use crate::control::scenario::Scenario;

    fn campaign(extra: &str) -> Result<Campaign, ConfigError> {
        campaign_of(3000, extra)
    }

    fn campaign_of(runs: u64, extra: &str) -> Result<Campaign, ConfigError> {
        let text =
            format!("name = \"r\"\nseed = 3\nruns = {runs}\nscenario = \"paper/s3\"\n{extra}");
        let spec: CampaignSpec =
            toml::from_str(&text).map_err(|e| ConfigError::new("spec", e.to_string()))?;
        Campaign::new(spec, Scenario::default())
    }

    const MASS: &str =
        "[dispersions]\nmass_scale = { dist = \"uniform\", low = 0.8, high = 1.2 }\n";
    const SS: &str = "[rare_event]\nmethod = \"subset_simulation\"\nn_per_level = 500\n";

    fn field_of(extra: &str) -> String {
        campaign(extra).expect_err("must be refused").field
    }

    #[test]
    fn bad_rare_event_input_names_the_field() {
        // Item 8 of issue #18: p0 outside (0, 0.5], N too small for p0, a
        // method with sobol, and the margin of a metric that does not exist.
        assert_eq!(field_of(&format!("{MASS}{SS}p0 = 0.7\n")), "rare_event.p0");
        assert_eq!(field_of(&format!("{MASS}{SS}p0 = 0.0\n")), "rare_event.p0");
        let e = campaign(&format!(
            "{MASS}[rare_event]\nmethod = \"subset_simulation\"\nn_per_level = 5\np0 = 0.1\n"
        ))
        .unwrap_err();
        assert_eq!(e.field, "rare_event.n_per_level");
        assert!(e.message.contains("N·p0"), "{e}");
        let e = campaign(&format!("sampling = \"sobol\"\n{MASS}{SS}")).unwrap_err();
        assert_eq!(e.field, "sampling");
        assert!(e.message.contains("sobol"), "{e}");
        assert_eq!(
            field_of(&format!(
                "{MASS}{SS}[margin]\nmetric = \"no_such_column\"\nbelow = 1.0\n"
            )),
            "margin.metric"
        );
        // A field of the other method, of the other kernel, of a mixture.
        assert_eq!(
            field_of(&format!("{MASS}{SS}rho = 0.1\n")),
            "rare_event.rho"
        );
        assert_eq!(
            field_of(&format!(
                "{MASS}{SS}mcmc = \"componentwise\"\ninitial_scale = 0.5\n"
            )),
            "rare_event.initial_scale"
        );
        assert_eq!(
            field_of(&format!(
                "{MASS}[rare_event]\nmethod = \"importance_sampling\"\nn_per_stage = 200\nfamily = \"mixture\"\n"
            )),
            "rare_event.centres"
        );
        assert_eq!(
            field_of(&format!(
                "{MASS}[rare_event]\nmethod = \"importance_sampling\"\nn_per_stage = 200\nfamily = \"mixture\"\ncentres = [[1.0, 2.0]]\n"
            )),
            "rare_event.centres"
        );
        assert_eq!(
            field_of(&format!(
                "{MASS}[rare_event]\nmethod = \"importance_sampling\"\n"
            )),
            "rare_event.n_per_stage"
        );
        // `components` belongs to the EM mixture, and K is 1–16.
        let is = "[rare_event]\nmethod = \"importance_sampling\"\nn_per_stage = 200\n";
        assert_eq!(
            field_of(&format!(
                "{MASS}{is}family = \"diagonal\"\ncomponents = 2\n"
            )),
            "rare_event.components"
        );
        for k in [0, 17] {
            assert_eq!(
                field_of(&format!(
                    "{MASS}{is}family = \"gaussian_mixture\"\ncomponents = {k}\n"
                )),
                "rare_event.components"
            );
        }
        let c = campaign(&format!(
            "{MASS}{is}family = \"gaussian_mixture\"\ncomponents = 2\n"
        ))
        .unwrap();
        let plan = c.rare_plan().unwrap();
        let EstimatorConfig::Importance(c) = &plan.strata[0].estimator else {
            panic!("importance sampling")
        };
        assert_eq!(c.family, Family::GaussianMixture { components: 2 });
        assert_eq!(
            field_of(&format!("{MASS}{SS}stream_refresh = 1.5\n")),
            "rare_event.stream_refresh"
        );
        // What a rare-event campaign cannot be combined with.
        assert_eq!(
            field_of(&format!(
                "{MASS}{SS}[stop]\nclaim = {{ max_failure_rate = 0.01 }}\n"
            )),
            "stop"
        );
        assert_eq!(
            field_of(&format!("{MASS}{SS}[[variants]]\nname = \"a\"\n")),
            "variants"
        );
        // The budget is split over the strata: 1000 runs over 3 fault
        // counts is 333 each, less than one level of 500.
        let e = campaign_of(1000, &format!(
            "{MASS}{SS}[faults]\ncount = {{ dist = \"int_range\", low = 0, high = 2 }}\nonset_s = {{ dist = \"fixed\", value = 10.0 }}\n"
        ))
        .unwrap_err();
        assert_eq!(e.field, "runs");
        assert!(e.message.contains("333"), "{e}");
        assert_eq!(field_of(SS), "rare_event");
        assert_eq!(
            field_of(&format!("{MASS}{SS}min_stratum_probability = 1.0\n")),
            "rare_event.min_stratum_probability"
        );
    }

    #[test]
    fn fault_counts_become_strata_with_their_probabilities_and_inputs() {
        let c = campaign(&format!(
            "{MASS}{SS}min_stratum_probability = 0.05\n[faults]\ncount = {{ dist = \"choice\", values = [0, 1, 2], weights = [0.9, 0.09, 0.01] }}\nseverity = {{ dist = \"uniform\", low = 0.0, high = 0.5 }}\nonset_s = {{ dist = \"fixed\", value = 10.0 }}\n"
        ))
        .unwrap();
        let plan = c.rare_plan().unwrap();
        // Counts 0 and 1 are flown; count 2 (0.01 < 0.05) is bounded.
        assert_eq!(plan.strata.len(), 2);
        assert_eq!(plan.omitted_strata, 1);
        assert!((plan.omitted_probability - 0.01).abs() < 1e-15);
        assert_eq!(plan.strata[0].faults, StratumFaults::Count(0));
        assert!((plan.strata[1].probability - 0.09).abs() < 1e-15);
        // Stratum 0: the mass only. Stratum 1: mass, which rotor, severity
        // (the onset is fixed).
        assert_eq!(plan.strata[0].dims.len(), 1);
        assert_eq!(plan.strata[1].dims.len(), 3);
        // Each stratum gets half the budget.
        let EstimatorConfig::Subset(cfg) = &plan.strata[1].estimator else {
            panic!("subset simulation")
        };
        assert_eq!(cfg.runs, 1500);
        // u = 0 is every input's median: mass 1.0, rotor 10 of 18 (the
        // pool's middle), severity 0.25; u = −8 the low end.
        let r = c.run_rare(
            7,
            &plan.strata[1].faults,
            &plan.strata[1].dims,
            &[0.0, 0.0, 0.0],
            99,
        );
        assert_eq!((r.index, r.seed), (7, 99));
        assert_eq!(r.parameters, vec![("mass_scale", 1.0)]);
        assert_eq!(r.faults.failed_rotors(), vec![10]);
        assert_eq!(r.faults.final_alphas(), vec![0.25]);
        let low = c.run_rare(
            8,
            &plan.strata[1].faults,
            &plan.strata[1].dims,
            &[-8.0, -8.0, -8.0],
            99,
        );
        assert!((low.parameters[0].1 - 0.8).abs() < 1e-12);
        assert_eq!(low.faults.failed_rotors(), vec![1]);
        let none = c.run_rare(9, &plan.strata[0].faults, &plan.strata[0].dims, &[0.0], 5);
        assert_eq!(none.faults.count(), 0);
    }

    #[test]
    fn listed_sets_are_equally_likely_strata_merged_when_repeated() {
        let c = campaign(&format!(
            "{MASS}{SS}[faults]\nwhich = {{ sets = [[3, 1], [2], [1, 3]] }}\nonset_s = {{ dist = \"uniform\", low = 5.0, high = 15.0 }}\n"
        ))
        .unwrap();
        let plan = c.rare_plan().unwrap();
        assert_eq!(plan.strata.len(), 2);
        assert_eq!(plan.strata[0].faults, StratumFaults::Rotors(vec![1, 3]));
        assert!((plan.strata[0].probability - 2.0 / 3.0).abs() < 1e-15);
        // Mass plus one onset per rotor.
        assert_eq!(plan.strata[0].dims.len(), 3);
        assert_eq!(plan.strata[1].dims.len(), 2);
        let r = c.run_rare(
            0,
            &plan.strata[0].faults,
            &plan.strata[0].dims,
            &[0.0, 0.0, 0.0],
            1,
        );
        assert_eq!(r.faults.failed_rotors(), vec![1, 3]);
        assert_eq!(r.faults.first_onsets_s(), vec![10.0, 10.0]);
    }

    #[test]
    fn estimator_seeds_differ_by_stratum_and_campaign() {
        let a = RarePlan::estimator_seed(1, 0);
        assert_ne!(a, RarePlan::estimator_seed(1, 1));
        assert_ne!(a, RarePlan::estimator_seed(2, 0));
        assert_eq!(a, RarePlan::estimator_seed(1, 0));
    }
}
