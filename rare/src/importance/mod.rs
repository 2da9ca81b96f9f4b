//! Importance sampling with a density fitted by cross-entropy (Rubinstein &
//! Kroese 2004; for reliability, Geyer, Papaioannou & Straub 2019), driven
//! batch by batch.
//!
//! Cross-entropy stages t = 0, 1, …: N points from q_t; γ_t = max(ρ-quantile
//! of g, 0); q_{t+1} fitted to the elite points g ≤ γ_t weighted by
//! φ/q_t (the weighted moments or EM step of `Density::update`). Once γ_t = 0 (or the stages or the budget
//! run out) a final stage draws fresh points from the fitted q and estimates
//!
//! p̂ = (1/n) Σ 1(g_i < 0)·w_i,  w_i = φ(u_i)/q(u_i),
//!
//! with the plain (not self-normalised) weights. Because q is fixed by the
//! earlier stages before the final points are drawn, E[p̂] = p exactly; a
//! self-normalised estimator Σ 1·w/Σ w would be biased (and would hide a q
//! that misses part of the failure set). Its variance is estimated by the
//! sample variance of 1(g < 0)·w over n, δ = sd/p̂.
//!
//! **Stream seeds.** Every point, in every stage, final included, also draws
//! its flight's stream seed fresh from its prior, a uniform u64 independent
//! of u (from a ChaCha stream of its own, `Domain::ImportanceStream`, so the
//! u's are those drawn without streams). The sampling density of (u, s) is
//! q(u)·p(s) and the nominal one φ(u)·p(s), so the stream's density cancels
//! in the weight: w = φ(u)/q(u) is exact for a g(u, s), unchanged.

pub mod config;
mod density;
mod mixture_fit;

pub use config::{Family, ImportanceConfig};
pub use density::Density;

use crate::batch::{check_values, BatchEstimator, BatchPoint};
use crate::rng::{stream, Domain};
use crate::{normal, Estimate, RareError};
use rand::Rng;

/// A point to evaluate, with what the caller stores per run.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportancePoint {
    /// The stage (cross-entropy stages first, then the final one).
    pub stage: u32,
    /// The point's index in its stage.
    pub index: u32,
    /// Whether the point belongs to the final, estimating stage.
    pub is_final: bool,
    /// ln w = ln φ(u) − ln q(u): the run's `weight` column is e^{ln w}.
    pub log_weight: f64,
    /// The point in standard-normal space.
    pub u: Vec<f64>,
    /// The flight's stream seed, a fresh uniform u64 (its prior) at every
    /// stage: q(u, s) = q(u)·p(s), so p(s) cancels and `log_weight` is
    /// that of u alone.
    pub stream: u64,
}

impl ImportancePoint {
    /// The per-run record of this point once g is known.
    pub fn record(&self, g: f64) -> ImportanceRecord {
        ImportanceRecord {
            is_final: self.is_final,
            log_weight: self.log_weight,
            g,
        }
    }
}

impl BatchPoint for ImportancePoint {
    fn u(&self) -> &[f64] {
        &self.u
    }

    fn stream(&self) -> u64 {
        self.stream
    }
}

/// One evaluated run of importance sampling, as an outside script sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImportanceRecord {
    /// Whether the run is in the final stage.
    pub is_final: bool,
    /// ln w.
    pub log_weight: f64,
    /// The run's g (`margin`).
    pub g: f64,
}

/// p̂ = mean over the final stage's runs of 1(g < 0)·w — the recomputation
/// from the per-run columns alone.
pub fn estimate_from_records(records: &[ImportanceRecord]) -> Result<f64, RareError> {
    let fin: Vec<&ImportanceRecord> = records.iter().filter(|r| r.is_final).collect();
    if fin.is_empty() {
        return Err(RareError::Records("no run of the final stage".to_string()));
    }
    let sum: f64 = fin
        .iter()
        .filter(|r| r.g < 0.0)
        .map(|r| r.log_weight.exp())
        .sum();
    Ok(sum / fin.len() as f64)
}

/// What one stage did.
#[derive(Debug, Clone, PartialEq)]
pub struct StageSummary {
    /// The stage.
    pub stage: u32,
    /// Points drawn.
    pub n: usize,
    /// γ_t (cross-entropy stages) — for the final stage 0.
    pub threshold: f64,
    /// Points with g < 0.
    pub failures: usize,
    /// Whether this is the final stage.
    pub is_final: bool,
}

/// The outcome of importance sampling.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportanceResult {
    /// p̂ with δ and the log-normal 95 % interval ([`Estimate`]).
    pub estimate: Estimate,
    /// The stages, first to last.
    pub stages: Vec<StageSummary>,
    /// The density the final stage sampled.
    pub density: Density,
    /// Kish's effective sample size (Σ x)²/Σ x² of the final stage's
    /// x_i = 1(g_i < 0)·w_i: a low value warns of weight degeneracy.
    pub effective_sample_size: f64,
    /// Total evaluations.
    pub evaluations: usize,
    /// Whether the cross-entropy stages reached γ = 0 before the final stage.
    pub converged: bool,
    /// Whether the stated CoV can be trusted: the effective sample size is
    /// at least [`MIN_EFFECTIVE_SAMPLE_SIZE`]. With fewer, the weights are
    /// degenerate and their sample variance understates the error (the
    /// estimate stays unbiased, its interval does not hold). This is what
    /// happens to a cross-entropy Gaussian in high dimension, where the
    /// noise of the fitted mean in the d − 1 irrelevant directions
    /// compounds from stage to stage (Geyer, Papaioannou & Straub 2019 report the same):
    /// measured on g = β − Σu/√n at n = 100 with 10 000 runs, an effective
    /// sample size of 2–90 against ~1 000 at n = 2.
    pub reliable: bool,
}

/// The smallest Kish effective sample size of the final stage at which the
/// sample-variance CoV is taken at its word (see
/// [`ImportanceResult::reliable`]).
pub const MIN_EFFECTIVE_SAMPLE_SIZE: f64 = 100.0;

/// Cross-entropy importance sampling driven by the caller; see the
/// [module docs](self) and [`BatchEstimator`].
#[derive(Debug, Clone)]
pub struct ImportanceSampling {
    config: ImportanceConfig,
    dim: usize,
    seed: u64,
    stage: u32,
    density: Density,
    is_final: bool,
    reached_zero: bool,
    pending: Vec<ImportancePoint>,
    stages: Vec<StageSummary>,
    evaluations: usize,
    result: Option<ImportanceResult>,
}

impl ImportanceSampling {
    /// Validates the configuration and prepares stage 0.
    pub fn new(config: ImportanceConfig, dim: usize, seed: u64) -> Result<Self, RareError> {
        config.validate(dim)?;
        let density = Density::initial(&config.family, dim);
        let mut s = ImportanceSampling {
            config,
            dim,
            seed,
            stage: 0,
            density,
            is_final: false,
            reached_zero: false,
            pending: Vec::new(),
            stages: Vec::new(),
            evaluations: 0,
            result: None,
        };
        s.prepare(s.config.n_per_stage);
        Ok(s)
    }

    /// The density the pending batch is drawn from.
    pub fn density(&self) -> &Density {
        &self.density
    }

    /// Evaluations recorded so far.
    pub fn evaluations(&self) -> usize {
        self.evaluations
    }

    /// The stages completed so far (the final one once done).
    pub fn stages(&self) -> &[StageSummary] {
        &self.stages
    }

    /// Draws the pending batch of `n` points from the current density.
    fn prepare(&mut self, n: usize) {
        self.pending = (0..n as u32)
            .map(|i| {
                let mut rng = stream(self.seed, Domain::Importance, self.stage, u64::from(i), 0);
                let u = self.density.sample(&mut rng, self.dim);
                ImportancePoint {
                    stage: self.stage,
                    index: i,
                    is_final: self.is_final,
                    log_weight: normal::log_density(&u) - self.density.log_pdf(&u),
                    u,
                    stream: stream(
                        self.seed,
                        Domain::ImportanceStream,
                        self.stage,
                        u64::from(i),
                        0,
                    )
                    .gen(),
                }
            })
            .collect();
    }

    /// Closes a cross-entropy stage: γ_t, the update, and what comes next.
    fn cross_entropy_stage(&mut self, points: &[ImportancePoint], values: &[f64]) {
        let n = values.len();
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let elite_count = ((n as f64 * self.config.rho).ceil() as usize).max(1);
        let gamma = sorted[elite_count - 1].max(0.0);
        self.reached_zero = gamma <= 0.0;
        // At γ = 0 the elite set is the failures; g ≤ 0 keeps a margin of
        // exactly 0 (a boundary case of measure zero) in the fit.
        let elite: Vec<usize> = (0..n).filter(|&i| values[i] <= gamma).collect();
        let u: Vec<&[f64]> = elite.iter().map(|&i| points[i].u.as_slice()).collect();
        let log_w: Vec<f64> = elite.iter().map(|&i| points[i].log_weight).collect();
        let mut rng = stream(self.seed, Domain::ImportanceFit, self.stage, 0, 0);
        self.density = self.density.update(
            &self.config.family,
            self.config.screen,
            &u,
            &log_w,
            &mut rng,
        );
        self.stages.push(StageSummary {
            stage: self.stage,
            n,
            threshold: gamma,
            failures: values.iter().filter(|&&g| g < 0.0).count(),
            is_final: false,
        });
        self.stage += 1;
        let room = self.evaluations + 2 * self.config.n_per_stage <= self.config.runs;
        let stages_left = self.stages.len() < self.config.max_stages;
        if self.reached_zero || !room || !stages_left {
            self.is_final = true;
            self.density = self.density.widened_for_final(&self.config.family);
            self.prepare(self.config.runs - self.evaluations);
        } else {
            self.prepare(self.config.n_per_stage);
        }
    }

    /// Closes the final stage: the estimate.
    fn final_stage(&mut self, points: &[ImportancePoint], values: &[f64]) {
        let n = values.len() as f64;
        let x: Vec<f64> = points
            .iter()
            .zip(values)
            .map(|(p, &g)| if g < 0.0 { p.log_weight.exp() } else { 0.0 })
            .collect();
        let p = x.iter().sum::<f64>() / n;
        let var = x.iter().map(|xi| (xi - p).powi(2)).sum::<f64>() / (n - 1.0) / n;
        let sq: f64 = x.iter().map(|xi| xi * xi).sum();
        self.stages.push(StageSummary {
            stage: self.stage,
            n: values.len(),
            threshold: 0.0,
            failures: values.iter().filter(|&&g| g < 0.0).count(),
            is_final: true,
        });
        let ess = if sq > 0.0 { (p * n).powi(2) / sq } else { 0.0 };
        self.result = Some(ImportanceResult {
            estimate: Estimate::lognormal(
                p,
                if p > 0.0 {
                    var.sqrt() / p
                } else {
                    f64::INFINITY
                },
            ),
            stages: self.stages.clone(),
            density: self.density.clone(),
            effective_sample_size: ess,
            evaluations: self.evaluations,
            converged: self.reached_zero,
            reliable: ess >= MIN_EFFECTIVE_SAMPLE_SIZE,
        });
    }
}

impl BatchEstimator for ImportanceSampling {
    type Point = ImportancePoint;
    type Output = ImportanceResult;

    fn next_batch(&self) -> &[ImportancePoint] {
        &self.pending
    }

    fn record(&mut self, values: &[f64]) -> Result<(), RareError> {
        if self.done() {
            return Err(RareError::Finished);
        }
        check_values(self.pending.len(), values)?;
        self.evaluations += values.len();
        let points = std::mem::take(&mut self.pending);
        if self.is_final {
            self.final_stage(&points, values);
        } else {
            self.cross_entropy_stage(&points, values);
        }
        Ok(())
    }

    fn done(&self) -> bool {
        self.result.is_some()
    }

    fn result(&self) -> Result<ImportanceResult, RareError> {
        self.result.clone().ok_or(RareError::NotFinished)
    }
}
