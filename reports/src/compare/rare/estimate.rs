//! Each side's failure probability as an estimate with a coefficient of
//! variation and bounds, whichever way it was flown: a `[rare_event]`
//! campaign by its estimator's report, a plain Monte Carlo campaign by
//! p̂ = k/n with δ = √((1 − p̂)/(n p̂)) and the exact Clopper–Pearson
//! interval. Both then enter the same log-normal ratio test.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, Normal};

use super::RareReport;
use crate::clopper_pearson;
use crate::compare::CompareError;

/// How a side's failure probability was estimated, and what it is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FailureEstimate {
    /// The side's label.
    pub label: String,
    /// `subset_simulation`, `importance_sampling` or `monte_carlo`.
    pub estimator: String,
    /// Runs flown.
    pub runs: u64,
    /// Monte Carlo: the failed runs (margin < 0). Absent for a rare-event
    /// side, whose failing runs are not a count of anything i.i.d.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failures: Option<u64>,
    /// p̂ (null: no point estimate, e.g. no failure seen).
    pub p: Option<f64>,
    /// Its coefficient of variation δ (null without a point estimate).
    pub cov: Option<f64>,
    /// Lower end of its 95 % interval.
    pub lower95: f64,
    /// Upper end of its 95 % interval.
    pub upper95: f64,
    /// `lognormal` (a rare-event estimator's, its upper end raised by the
    /// strata it only bounds) or `clopper_pearson`.
    pub interval: String,
    /// Rare-event: total probability of the strata without a trusted
    /// estimate, and of those not flown, both only bounded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bounded_only_probability: Option<f64>,
    /// Whether p̂ and δ can enter the ratio test: a rare-event estimate
    /// whose every stratum is trusted and flown, or at least one Monte
    /// Carlo failure.
    pub trusted: bool,
    /// Why not, when not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub untrusted_because: Option<String>,
    /// What the bounds at another level need: the estimate's parts.
    #[serde(skip)]
    source: Source,
}

#[derive(Debug, Clone, PartialEq, Default)]
enum Source {
    #[default]
    None,
    Rare(Box<RareReport>),
    MonteCarlo {
        failures: u64,
        runs: u64,
    },
}

impl FailureEstimate {
    /// A rare-event side: its estimator's p̂_fail, CoV and interval.
    pub fn rare(label: &str, s: &RareReport) -> Self {
        let bounded = s.bounded_only();
        let why = if !s.finished || s.p_fail.is_none() {
            Some("its estimators have not finished".to_string())
        } else if s.p_fail == Some(0.0) || s.cov.is_none() {
            Some("no stratum has a trusted estimate (no failure seen, out of budget, or too few effective samples)".to_string())
        } else {
            let mut parts = Vec::new();
            let untrusted: Vec<String> = s
                .strata
                .iter()
                .filter_map(|st| {
                    st.untrusted_because()
                        .map(|w| format!("stratum {} ({}): {w}", st.stratum, st.faults))
                })
                .collect();
            let uninformative = s.uninformative_probability.unwrap_or(0.0);
            if uninformative > 0.0 || !untrusted.is_empty() {
                parts.push(format!(
                    "strata of total probability {uninformative:.3e} have no trusted estimate and only bound p_fail{}",
                    if untrusted.is_empty() {
                        String::new()
                    } else {
                        format!(" ({})", untrusted.join("; "))
                    }
                ));
            }
            if s.omitted_probability > 0.0 {
                parts.push(format!(
                    "strata of total probability {:.3e} were not flown (min_stratum_probability) and only bound p_fail",
                    s.omitted_probability
                ));
            }
            (!parts.is_empty()).then(|| parts.join("; "))
        };
        let [lower95, upper95] = s.bounds(0.975);
        FailureEstimate {
            label: label.to_string(),
            estimator: s.method.as_str().to_string(),
            runs: s.runs,
            failures: None,
            // p̂ = 0: every stratum only bounds p_fail, no point estimate.
            p: s.p_fail.filter(|p| s.finished && *p > 0.0),
            cov: s.cov.filter(|c| c.is_finite()),
            lower95,
            upper95,
            interval: "lognormal".into(),
            bounded_only_probability: Some(bounded.min(1.0)),
            trusted: why.is_none(),
            untrusted_because: why,
            source: Source::Rare(Box::new(s.clone())),
        }
    }

    /// A plain Monte Carlo side of `runs` i.i.d. runs, `failures` failed.
    ///
    /// # Errors
    ///
    /// [`CompareError::Statistics`] for no runs or more failures than runs.
    pub fn monte_carlo(label: &str, failures: u64, runs: u64) -> Result<Self, CompareError> {
        let cp = clopper_pearson(failures, runs, 0.95).map_err(|e| CompareError::Statistics {
            metric: "success".into(),
            message: e.to_string(),
        })?;
        let (p, cov) = if failures > 0 {
            let p = failures as f64 / runs as f64;
            (Some(p), Some(((1.0 - p) / (runs as f64 * p)).sqrt()))
        } else {
            (None, None)
        };
        Ok(FailureEstimate {
            label: label.to_string(),
            estimator: "monte_carlo".into(),
            runs,
            failures: Some(failures),
            p,
            cov,
            lower95: cp.lower,
            upper95: cp.upper,
            interval: "clopper_pearson".into(),
            bounded_only_probability: None,
            trusted: failures > 0,
            untrusted_because: (failures == 0)
                .then(|| format!("no failure in its {runs} runs: only an upper bound")),
            source: Source::MonteCarlo { failures, runs },
        })
    }

    /// The estimator in words.
    pub fn estimator_words(&self) -> &'static str {
        match &self.source {
            Source::Rare(s) => s.method.in_words(),
            _ => "plain Monte Carlo",
        }
    }

    /// Both ends as one-sided bounds at `level` each (two of them hold
    /// together with probability ≥ 2·level − 1, by Bonferroni): the
    /// estimator's log-normal construction, or Clopper–Pearson's exact
    /// tails (its two-sided interval at 2·level − 1 has each tail ≤
    /// 1 − level).
    pub fn bounds(&self, level: f64) -> [f64; 2] {
        match &self.source {
            Source::Rare(s) => s.bounds(level),
            Source::MonteCarlo { failures, runs } => {
                clopper_pearson(*failures, *runs, 2.0 * level - 1.0)
                    .map_or([0.0, 1.0], |cp| [cp.lower, cp.upper])
            }
            Source::None => [0.0, 1.0],
        }
    }

    /// σ² = ln(1 + δ²), the variance of ln p̂ under the log-normal model.
    pub fn log_variance(&self) -> Option<f64> {
        self.cov.map(|d| (1.0 + d * d).ln())
    }
}

/// Φ⁻¹(q).
pub(crate) fn z(q: f64) -> f64 {
    Normal::standard().inverse_cdf(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monte_carlo_by_hand() {
        // 12 failures in 4000 runs: p̂ = 0.003, δ = √(0.997/12) = 0.2882418;
        // Clopper–Pearson 95 %: the p with P(X ≥ 12) = 0.025 and with
        // P(X ≤ 12) = 0.025 for X ~ Binomial(4000, p), by bisection on
        // exact binomial sums (Python, math.lgamma) = [0.00155107, 0.00523453].
        let e = FailureEstimate::monte_carlo("b", 12, 4000).unwrap();
        assert_eq!(e.p, Some(0.003));
        assert!((e.cov.unwrap() - 0.288_241_8).abs() < 1e-7, "{:?}", e.cov);
        assert!(
            (e.lower95 / 0.001_551_07 - 1.0).abs() < 1e-5,
            "{}",
            e.lower95
        );
        assert!(
            (e.upper95 / 0.005_234_53 - 1.0).abs() < 1e-5,
            "{}",
            e.upper95
        );
        assert!(e.trusted);
        // No failure: only the upper bound 1 − 0.025^(1/n).
        let z = FailureEstimate::monte_carlo("b", 0, 1000).unwrap();
        assert_eq!((z.p, z.cov, z.lower95, z.trusted), (None, None, 0.0, false));
        assert!((z.upper95 - (1.0 - 0.025f64.powf(1e-3))).abs() < 1e-9);
        // One-sided 97.5 % bounds are the 95 % interval.
        assert_eq!(e.bounds(0.975), [e.lower95, e.upper95]);
        assert!(FailureEstimate::monte_carlo("b", 3, 2).is_err());
    }
}
