//! A `[rare_event]` campaign's estimate as its estimator reports it: what
//! `campaign.json`, `campaign summary --json` and `/stats` hold under
//! `rare_event`, and what `compare` and `report` read — never the raw
//! failure fraction of its runs, which the estimator's adaptive sampling
//! biases on purpose.
//!
//! gauntlet-campaign builds it by replaying the estimators from the stored
//! margins (checking every row against the point its estimator asked
//! for); the type lives here so that the readers need not depend on the
//! crate that flies. Unknown fields are ignored when it is read back, so
//! it may grow.

use crate::campaign::rare_event::RareMethod;
use serde::{Deserialize, Deserializer, Serialize};

/// The estimate of p_fail = Σ_s P_s p_s over the fault strata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RareReport {
    /// `subset_simulation` or `importance_sampling`.
    pub method: RareMethod,
    /// Whether every stratum's estimator has finished.
    pub finished: bool,
    /// p̂_fail over the strata with a trusted estimate (null until finished).
    pub p_fail: Option<f64>,
    /// Its coefficient of variation (null: no stratum with p̂_s > 0).
    pub cov: Option<f64>,
    /// Lower end of the 95 % interval: log-normal in p̂ and its CoV.
    pub lower95: Option<f64>,
    /// Upper end: the log-normal one raised by `uninformative_probability`
    /// and `omitted_probability`, capped at 1.
    pub upper95: Option<f64>,
    /// Total probability of the fault strata not flown.
    pub omitted_probability: f64,
    /// Total probability of the strata without a trusted estimate (no
    /// failure seen, out of budget, too few effective samples).
    pub uninformative_probability: Option<f64>,
    /// Runs flown and recorded.
    pub runs: u64,
    /// The strata.
    pub strata: Vec<StratumReport>,
}

/// One fault stratum.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StratumReport {
    /// Its number (`rare_stratum`).
    pub stratum: u32,
    /// Its faults, in words.
    pub faults: String,
    /// P_s, its probability under the fault dispersion.
    pub probability: f64,
    /// Its number of standard-normal inputs.
    pub dim: usize,
    /// Whether its estimator finished.
    pub finished: bool,
    /// Whether it reached margin 0 within its budget and levels (stages).
    pub converged: Option<bool>,
    /// p̂_s within the stratum.
    pub p: Option<f64>,
    /// Its CoV.
    pub cov: Option<f64>,
    /// Lower end of its 95 % interval.
    pub lower95: Option<f64>,
    /// Upper end.
    pub upper95: Option<f64>,
    /// Runs flown in it.
    pub runs: u64,
    /// Subset simulation's levels or importance sampling's stages.
    pub levels: Vec<LevelReport>,
    /// Importance sampling: Kish's effective sample size of the final stage.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub effective_sample_size: Option<f64>,
    /// Importance sampling: whether the stated CoV can be trusted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reliable: Option<bool>,
}

/// A level (subset simulation) or stage (importance sampling).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LevelReport {
    /// Its number (`rare_level`).
    pub level: u32,
    /// Subset simulation: b_j, the threshold its seeds' level is split at
    /// (0 for the last level); importance sampling: γ_t (0 for the final
    /// stage). JSON writes a non-finite number as null, read back as NaN.
    #[serde(deserialize_with = "nan_for_null")]
    pub threshold: f64,
    /// Subset simulation: P_j, the conditional probability of the level;
    /// importance sampling: the fraction of the stage's runs below 0.
    #[serde(deserialize_with = "nan_for_null")]
    pub fraction: f64,
    /// Subset simulation: the chains' acceptance rate (levels ≥ 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub acceptance: Option<f64>,
    /// Subset simulation: the level's CoV, chain correlation included.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cov: Option<f64>,
    /// Runs flown in it.
    pub runs: usize,
}

fn nan_for_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

impl StratumReport {
    /// Whether its estimate enters p̂: finished, converged, with enough
    /// effective samples, and a failure seen — the rule by which the
    /// estimator's report combines the strata.
    pub fn trusted(&self) -> bool {
        self.finished
            && self.converged == Some(true)
            && self.reliable != Some(false)
            && self.p.is_some_and(|p| p > 0.0)
    }

    /// Why not [`trusted`](Self::trusted), in words (`None` when it is).
    pub fn untrusted_because(&self) -> Option<String> {
        if self.trusted() {
            None
        } else if !self.finished {
            Some("its estimator has not finished".into())
        } else if self.converged != Some(true) {
            Some("its estimator ran out of budget or levels before reaching margin 0".into())
        } else if self.reliable == Some(false) {
            Some(format!(
                "too few effective samples ({}) for its stated error to hold",
                self.effective_sample_size
                    .map_or("–".into(), |e| format!("{e:.0}"))
            ))
        } else {
            Some("no failure seen".into())
        }
    }
}

impl RareReport {
    /// The probability its interval adds above the log-normal one: the
    /// strata without a trusted estimate and those not flown.
    pub fn bounded_only(&self) -> f64 {
        self.uninformative_probability.unwrap_or(1.0) + self.omitted_probability
    }

    /// The interval with each end a one-sided bound at `level` (0.975 for
    /// the summary's 95 % interval): p̂·e^(∓zσ), σ² = ln(1 + δ²), z =
    /// Φ⁻¹(level), the upper end raised by [`bounded_only`](Self::bounded_only)
    /// and capped at 1 — the construction of gauntlet-rare's
    /// `strata::combine`, at another level. [0, 1] until finished.
    pub fn bounds(&self, level: f64) -> [f64; 2] {
        let (Some(p), true) = (self.p_fail, self.finished) else {
            return [0.0, 1.0];
        };
        let raise = self.bounded_only();
        match self.cov.filter(|c| c.is_finite() && p > 0.0) {
            Some(cov) => {
                let z = gauntlet_rare::normal::quantile(level);
                let sigma = (1.0 + cov * cov).ln().sqrt();
                [
                    p * (-z * sigma).exp(),
                    (p * (z * sigma).exp() + raise).min(1.0),
                ]
            }
            None => [0.0, raise.min(1.0)],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The `rare_event` object `campaign summary --json` printed for a
    /// two-stratum subset simulation (cli/tests/cli/rare.rs's campaign).
    const SUMMARY: &str = r#"{
      "method": "subset_simulation", "finished": true,
      "p_fail": 0.0125, "cov": 0.2, "lower95": 0.008478835, "upper95": 0.018428239,
      "omitted_probability": 0.0, "uninformative_probability": 0.0, "runs": 560,
      "strata": [
        {"stratum": 0, "faults": "no dispersed fault", "probability": 0.5, "dim": 5,
         "finished": true, "converged": true, "p": 0.005, "cov": 0.3,
         "lower95": 0.0028, "upper95": 0.0089, "runs": 280,
         "levels": [{"level": 0, "threshold": 0.21, "fraction": 0.1, "cov": 0.09, "runs": 100},
                    {"level": 1, "threshold": 0.0, "fraction": 0.05, "acceptance": 0.4, "cov": 0.3, "runs": 90}]},
        {"stratum": 1, "faults": "1 rotor(s) failed, which ones random", "probability": 0.5, "dim": 7,
         "finished": true, "converged": true, "p": 0.02, "cov": 0.25,
         "lower95": 0.012, "upper95": 0.032, "runs": 280, "future_field": 3,
         "levels": [{"level": 0, "threshold": null, "fraction": 0.1, "runs": 100}]}
      ]
    }"#;

    #[test]
    fn the_summary_json_reads_back_with_null_as_nan_and_unknown_fields_ignored() {
        let s: RareReport = serde_json::from_str(SUMMARY).unwrap();
        assert_eq!(s.method, RareMethod::SubsetSimulation);
        assert_eq!(s.strata.len(), 2);
        assert!(s.strata[1].levels[0].threshold.is_nan());
        assert_eq!(s.strata[0].levels[1].acceptance, Some(0.4));
        assert!(s.strata.iter().all(StratumReport::trusted));
    }

    #[test]
    fn bounds_at_97_5_percent_are_the_95_percent_interval() {
        // p̂ = 0.0125, δ = 0.2: σ = √ln 1.04 = 0.19804220, 1.959964σ =
        // 0.38815558, so [0.0125·e^−0.38816, 0.0125·e^0.38816] =
        // [0.00847884, 0.01842824] (Python's math).
        let mut s: RareReport = serde_json::from_str(SUMMARY).unwrap();
        let [lo, hi] = s.bounds(0.975);
        assert!((lo / 0.008_478_84 - 1.0).abs() < 1e-6, "{lo}");
        assert!((hi / 0.018_428_24 - 1.0).abs() < 1e-6, "{hi}");
        // Strata without a trusted estimate raise only the upper end.
        s.uninformative_probability = Some(0.25);
        s.omitted_probability = 0.01;
        let [lo2, hi2] = s.bounds(0.975);
        assert_eq!(lo2, lo);
        assert!((hi2 - (hi + 0.26)).abs() < 1e-15);
        // Not finished: nothing known.
        s.finished = false;
        assert_eq!(s.bounds(0.975), [0.0, 1.0]);
    }

    #[test]
    fn strata_say_why_they_are_not_trusted() {
        let s: RareReport = serde_json::from_str(SUMMARY).unwrap();
        let mut st = s.strata[0].clone();
        st.converged = Some(false);
        assert!(st
            .untrusted_because()
            .unwrap()
            .contains("ran out of budget"));
        st.converged = Some(true);
        st.reliable = Some(false);
        st.effective_sample_size = Some(53.2);
        assert!(st.untrusted_because().unwrap().contains("(53)"));
        st.reliable = None;
        st.p = Some(0.0);
        assert_eq!(st.untrusted_because().unwrap(), "no failure seen");
    }
}
