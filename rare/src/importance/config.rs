//! Configuration of cross-entropy importance sampling and its validation.

use crate::error::invalid;
use crate::RareError;

/// The parametric family of the importance density q.
#[derive(Debug, Clone, PartialEq)]
pub enum Family {
    /// q = N(μ, I): only the mean moves. Its weights stay well behaved in
    /// high dimension (ln w = −μ·u + |μ|²/2), the safe default.
    MeanShift,
    /// q = N(μ, diag σ²): mean and per-coordinate variance. In high
    /// dimension the N·ρ elite samples estimate d variances poorly and the
    /// weights degenerate (Geyer, Papaioannou & Straub 2019), so prefer it
    /// for few dimensions.
    Diagonal,
    /// q = Σ_k π_k N(c_k, s²I), started at the given centres with equal
    /// weights (e.g. the failure points of a falsification search); the
    /// cross-entropy stages move the centres and weights, s stays fixed.
    Mixture {
        /// The starting centres, each of the space's dimension.
        centres: Vec<Vec<f64>>,
        /// The components' standard deviation s.
        std: f64,
    },
    /// q = Σ_k π_k N(μ_k, diag σ_k²), K components fitted to each stage's
    /// elites by weighted EM from N(0, I) (Kurtz & Song 2013; Geyer,
    /// Papaioannou & Straub 2019): one component per failure region where
    /// a single Gaussian settles on one region and starves the others.
    /// Screened as [`Family::Diagonal`] is, coordinate by coordinate over
    /// all the elites: a coordinate the failure does not depend on stays
    /// N(0, 1) in every component, and EM sees only the others.
    GaussianMixture {
        /// K, the most components (fewer when the elites are fewer).
        components: usize,
    },
}

/// The most components [`Family::GaussianMixture`] accepts.
pub const MAX_COMPONENTS: usize = 16;

/// Importance-sampling settings (`[rare_event]` with
/// `method = "importance_sampling"`).
#[derive(Debug, Clone, PartialEq)]
pub struct ImportanceConfig {
    /// Samples per cross-entropy stage (`rare_event.n_per_stage`).
    pub n_per_stage: usize,
    /// Elite fraction ρ of a stage: γ_t is the ρ-quantile of g
    /// (`rare_event.rho`).
    pub rho: f64,
    /// Most cross-entropy stages before estimating (`rare_event.max_stages`).
    pub max_stages: usize,
    /// The budget: total evaluations (`rare_event.runs`); what the stages
    /// leave is the final estimation stage, at least `n_per_stage`.
    pub runs: usize,
    /// The density family (`rare_event.density`).
    pub family: Family,
    /// Screening of a Gaussian family's update (`rare_event.screen`): a
    /// coordinate whose elite mean and variance cannot be told from the
    /// prior's (0, 1) at [`SCREEN_Z`] standard errors keeps the prior
    /// (see [`super::density::Density`]'s update). Default true.
    pub screen: bool,
}

/// How many standard errors a coordinate's elite mean or variance must
/// stand from the prior's for the screened update to move it: at 3, an
/// input the failure does not depend on moves in 0.5 % of the updates
/// (two tests at 0.27 % each).
pub const SCREEN_Z: f64 = 3.0;

impl ImportanceConfig {
    /// Mean shift, ρ = 0.1, at most 20 stages.
    pub fn new(n_per_stage: usize, runs: usize) -> Self {
        ImportanceConfig {
            n_per_stage,
            rho: 0.1,
            max_stages: 20,
            runs,
            family: Family::MeanShift,
            screen: true,
        }
    }

    /// Checks every field, naming the first bad one.
    pub fn validate(&self, dim: usize) -> Result<(), RareError> {
        if dim == 0 {
            return Err(invalid(
                "dim",
                "the input space needs at least one dimension, got 0",
            ));
        }
        if !(self.rho > 0.0 && self.rho <= 0.5) {
            return Err(invalid(
                "rare_event.rho",
                format!("must be in (0, 0.5], got {}", self.rho),
            ));
        }
        if self.n_per_stage < 2 || (self.n_per_stage as f64 * self.rho) < 1.0 {
            return Err(invalid(
                "rare_event.n_per_stage",
                format!(
                    "needs at least 2 samples and N·rho ≥ 1 elite samples, got N = {} with rho = {}",
                    self.n_per_stage, self.rho
                ),
            ));
        }
        if self.runs < 2 * self.n_per_stage {
            return Err(invalid(
                "rare_event.runs",
                format!(
                    "a budget of {} evaluations is smaller than one stage plus the final stage (2 × n_per_stage = {})",
                    self.runs,
                    2 * self.n_per_stage
                ),
            ));
        }
        if self.max_stages < 1 {
            return Err(invalid(
                "rare_event.max_stages",
                "must be at least 1, got 0",
            ));
        }
        if let Family::GaussianMixture { components } = self.family {
            if !(1..=MAX_COMPONENTS).contains(&components) {
                return Err(invalid(
                    "rare_event.components",
                    format!("must be between 1 and {MAX_COMPONENTS}, got {components}"),
                ));
            }
        }
        if let Family::Mixture { centres, std } = &self.family {
            if centres.is_empty() {
                return Err(invalid(
                    "rare_event.centres",
                    "a mixture needs at least one centre",
                ));
            }
            if let Some(k) = centres.iter().position(|c| c.len() != dim) {
                return Err(invalid(
                    "rare_event.centres",
                    format!(
                        "centre {k} has {} coordinates, the input space {dim}",
                        centres[k].len()
                    ),
                ));
            }
            if centres.iter().flatten().any(|x| !x.is_finite()) {
                return Err(invalid("rare_event.centres", "coordinates must be finite"));
            }
            if !(*std > 0.0 && std.is_finite()) {
                return Err(invalid(
                    "rare_event.std",
                    format!("must be positive and finite, got {std}"),
                ));
            }
        }
        Ok(())
    }
}
