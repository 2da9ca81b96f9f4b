//! Comparing failure probabilities when a side is a `[rare_event]`
//! campaign (issue #18 item 4). Its runs are drawn adaptively towards
//! failure by its estimator, so they are not i.i.d.: their failure fraction
//! is not a probability, no run pairs with another, and the rate, rank and
//! bootstrap tests of [`compare`](super::compare) (and Holm over them) do
//! not apply. What does is each side's estimate of p_fail with its
//! coefficient of variation ([`estimate`]):
//!
//! - a rare-event side: its estimator's p̂_fail, δ and interval
//!   ([`RareReport`], what `campaign summary` prints);
//! - a plain Monte Carlo side: p̂ = k/n (k runs with margin < 0, or
//!   `success` false where a part predates the margin), δ = √((1 − p̂)/(n p̂)),
//!   the exact Clopper–Pearson interval; no point estimate when k = 0.
//!
//! **The test** ([`ratio`]): R = p_c / p_b, one-sided "the candidate is
//! worse" by the log-normal model the estimators' intervals use. A
//! **regression** when its p-value is at most the gate's `alpha` and R̂ is
//! beyond the margin R₀ — the gate's rule (significant, and an effect
//! beyond the margin). R₀ is the gate's `[rare_event] failure_ratio`, or
//! else its `rates.success` absolute margin m as the ratio it allows at the
//! baseline's rate, R₀ = 1 + m / p̂_b. A **pass** when nothing regressed and
//! the test could detect R₀ (the smallest ratio it detects at the gate's
//! power is at most R₀) or the bounds below rule R₀ out; else
//! **inconclusive**. The comparison's `min_detectable_failure_rate_worsening`
//! is then that ratio as a difference at the baseline's rate, (R_min − 1)·p̂_b.
//!
//! **Without a trusted estimate** on a side (a stratum that saw no failure,
//! ran out of budget or has too few effective samples; strata not flown;
//! no Monte Carlo failure) there is no δ to test with, only bounds. Each
//! side's bounds are then taken one-sided at 1 − α/2, so both hold together
//! with probability ≥ 1 − α (Bonferroni): a **regression** when the
//! candidate's lower bound is beyond the margin from the baseline's upper
//! bound (L_c > R₀·U_b, or L_c > U_b + m for an absolute margin), a
//! **pass** when its upper bound is within it from the baseline's lower
//! bound (U_c ≤ R₀·L_b, or U_c ≤ L_b + m), else **inconclusive**.

pub mod estimate;
pub(crate) mod markdown;
mod monte_carlo;
pub mod ratio;

use serde::{Deserialize, Serialize};

pub use estimate::FailureEstimate;
pub use gauntlet_engine::campaign::rare_report::{LevelReport, RareReport, StratumReport};
pub use ratio::{ratio_test, RatioTest};

use super::{comparable, compare, Bootstrap, CompareError, Comparison, Gate, Side, Verdict};

/// A comparison side with, for a `[rare_event]` campaign, its estimator's
/// report.
#[derive(Debug, Clone, Copy)]
pub struct EstimatedSide<'a> {
    /// The side.
    pub side: Side<'a>,
    /// Its estimator's report: required for a `[rare_event]` campaign,
    /// refused for any other.
    pub rare: Option<&'a RareReport>,
}

impl<'a> EstimatedSide<'a> {
    /// A whole campaign (no variant) as a side, labelled by its id.
    pub fn whole(
        id: &'a str,
        spec: &'a gauntlet_engine::campaign::spec::CampaignSpec,
        parts: &'a [std::path::PathBuf],
        rare: Option<&'a RareReport>,
    ) -> Self {
        EstimatedSide {
            side: Side {
                label: id,
                spec,
                parts,
                variant: None,
            },
            rare,
        }
    }
}

/// The comparison by failure probability, in [`Comparison::failure_probability`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FailureProbabilityComparison {
    /// `lognormal_ratio`.
    pub test: String,
    /// The baseline's estimate.
    pub baseline: FailureEstimate,
    /// The candidate's.
    pub candidate: FailureEstimate,
    /// The ratio test, when both sides have a trusted estimate.
    pub ratio_test: Option<RatioTest>,
    /// R₀: how far p_c / p_b may go before a significant worsening counts
    /// (null: not gated, or an absolute margin without a baseline estimate
    /// to turn it into a ratio; then `margin` says what the bounds used).
    pub margin_ratio: Option<f64>,
    /// Where the margin comes from, in words.
    pub margin: String,
    /// What decided the verdict: `ratio_test`, `bounds`, `not_gated` or
    /// `undecided`.
    pub decided_by: String,
    /// The one-sided level of each side's bound in the bounds rule, 1 − α/2.
    pub bounds_level: f64,
    /// The baseline's bounds at that level.
    pub baseline_bounds: [f64; 2],
    /// The candidate's.
    pub candidate_bounds: [f64; 2],
    /// Significant and beyond the margin.
    pub regression: bool,
    /// Both sides rare-event campaigns with the same fault strata: each
    /// stratum's estimate side by side.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub strata: Option<Vec<StratumPair>>,
    /// The tests of [`compare`] that were not run.
    pub not_run: Vec<String>,
    /// Why.
    pub not_run_because: String,
}

/// One fault stratum on both sides.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StratumPair {
    /// Its number.
    pub stratum: u32,
    /// Its faults, in words.
    pub faults: String,
    /// P_s.
    pub probability: f64,
    /// The baseline's p̂_s, CoV, interval and whether it is trusted.
    pub baseline: StratumSide,
    /// The candidate's.
    pub candidate: StratumSide,
    /// p̂_c,s / p̂_b,s when both are trusted.
    pub ratio: Option<f64>,
}

/// A stratum's estimate on one side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StratumSide {
    /// p̂_s.
    pub p: Option<f64>,
    /// Its CoV.
    pub cov: Option<f64>,
    /// Lower end of its 95 % interval.
    pub lower95: Option<f64>,
    /// Upper end.
    pub upper95: Option<f64>,
    /// Runs flown in it.
    pub runs: u64,
    /// Whether it enters p̂.
    pub trusted: bool,
    /// Why not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub untrusted_because: Option<String>,
}

/// The tests of [`compare`] that assume i.i.d. runs.
pub const IID_TESTS: [&str; 8] = [
    "mcnemar_exact",
    "boschloo",
    "fisher_exact",
    "wilcoxon_signed_rank",
    "mann_whitney_u",
    "bootstrap_p99",
    "bootstrap_p01",
    "holm",
];

/// The failure-probability margin of a gate.
#[derive(Debug, Clone, Copy, PartialEq)]
enum FailureMargin {
    /// `[rare_event] failure_ratio`.
    Ratio(f64),
    /// `rates.success`: a difference of probabilities.
    Absolute(f64),
    /// Neither: the failure probability is shown, not gated.
    NotGated,
}

impl FailureMargin {
    fn of(gate: &Gate) -> Self {
        match (gate.failure_ratio, gate.rates.get("success")) {
            (Some(r), _) => Self::Ratio(r),
            (None, Some(&m)) => Self::Absolute(m),
            (None, None) => Self::NotGated,
        }
    }

    /// R₀ at the baseline's p̂.
    fn ratio_at(self, pb: Option<f64>) -> Option<f64> {
        match self {
            Self::Ratio(r) => Some(r),
            Self::Absolute(m) => pb.filter(|p| *p > 0.0).map(|p| 1.0 + m / p),
            Self::NotGated => None,
        }
    }

    /// Whether p_c = `c` is beyond the margin from p_b = `b`.
    fn beyond(self, b: f64, c: f64) -> bool {
        match self {
            Self::Ratio(r) => c > r * b,
            Self::Absolute(m) => c > b + m,
            Self::NotGated => false,
        }
    }

    fn words(self, r0: Option<f64>, pb: Option<f64>) -> String {
        match (self, r0) {
            (Self::Ratio(r), _) => format!("the gate's rare_event.failure_ratio = {r}"),
            (Self::Absolute(m), Some(r0)) => format!(
                "the gate's rates.success = {m} (an absolute worsening), as the ratio it allows at the baseline's p̂ = {:.3e}: R₀ = 1 + {m} / p̂ = {}; set [rare_event] failure_ratio in the gate to gate the ratio itself",
                pb.unwrap_or(f64::NAN),
                super::words::num(r0)
            ),
            (Self::Absolute(m), None) => format!(
                "the gate's rates.success = {m} (an absolute worsening): p_c − p_b > {m}, judged on the bounds (the baseline has no estimate to turn it into a ratio)"
            ),
            (Self::NotGated, _) => "none: the gate has neither rates.success nor rare_event.failure_ratio, so the failure probability is shown, not gated".into(),
        }
    }
}

/// Compares two sides by their failure probabilities when either is a
/// `[rare_event]` campaign (see the [module docs](self)); otherwise it is
/// [`compare`] itself, so callers can use it for every comparison.
///
/// # Errors
///
/// [`CompareError::RareEvent`] when a rare-event side has no report, a
/// report is given for a plain campaign, a rare-event side is asked for a
/// variant, or a plain side mixes several variants;
/// [`CompareError::Incomparable`] as [`comparable`] (and `margin`, which
/// defines failure, must agree too); a side's runs that cannot be read.
pub fn compare_estimates(
    baseline: EstimatedSide<'_>,
    candidate: EstimatedSide<'_>,
    gate: &Gate,
) -> Result<Comparison, CompareError> {
    for (name, s) in [("baseline", &baseline), ("candidate", &candidate)] {
        let rare_spec = s.side.spec.rare_event.is_some();
        let bad = |message: &str| CompareError::RareEvent {
            side: name.to_string(),
            label: s.side.label.to_string(),
            message: message.to_string(),
        };
        match (rare_spec, s.rare.is_some(), s.side.variant.is_some()) {
            (true, false, _) => return Err(bad("is a [rare_event] campaign, and its estimator's report (`campaign summary --json`'s rare_event) is needed to compare it")),
            (false, true, _) => return Err(bad("has no [rare_event] table, yet a rare-event report was given for it")),
            (true, true, true) => return Err(bad("is a [rare_event] campaign, which has no variants: fly one campaign per controller and compare the two directories")),
            _ => {}
        }
    }
    if baseline.rare.is_none() && candidate.rare.is_none() {
        return compare(baseline.side, candidate.side, gate);
    }
    comparable(baseline.side.spec, candidate.side.spec)?;
    let margin_json = |s: &Side<'_>| serde_json::to_string(&s.spec.margin).unwrap_or_default();
    if baseline.side.spec.margin != candidate.side.spec.margin {
        return Err(CompareError::Incomparable {
            field: "margin".into(),
            baseline: margin_json(&baseline.side),
            candidate: margin_json(&candidate.side),
        });
    }
    let eb = side_estimate("baseline", &baseline)?;
    let ec = side_estimate("candidate", &candidate)?;
    let strata = strata(baseline.rare, candidate.rare);
    let both = baseline.rare.is_some() && candidate.rare.is_some();
    let mut c = decide(
        eb,
        ec,
        strata,
        gate,
        (baseline.rare.is_some(), candidate.rare.is_some()),
    );
    if both
        && c.failure_probability
            .as_ref()
            .is_some_and(|f| f.strata.is_none())
    {
        c.notes.push("the two campaigns have different fault strata (another min_stratum_probability): their strata are not shown side by side".into());
    }
    Ok(c)
}

/// A side's estimate: its report's, or its runs' k/n.
fn side_estimate(name: &str, s: &EstimatedSide<'_>) -> Result<FailureEstimate, CompareError> {
    if let Some(r) = s.rare {
        if r.runs == 0 {
            return Err(CompareError::Empty {
                side: name.to_string(),
            });
        }
        return Ok(FailureEstimate::rare(s.side.label, r));
    }
    if s.side.variant.is_none() && s.side.spec.variants.len() > 1 {
        return Err(CompareError::RareEvent {
            side: name.to_string(),
            label: s.side.label.to_string(),
            message: format!(
                "flew {} variants, and a failure probability is one controller's: compare a campaign of one variant with a [rare_event] campaign",
                s.side.spec.variants.len()
            ),
        });
    }
    let (failures, runs) = monte_carlo::failures(name, s.side.parts, s.side.variant)?;
    FailureEstimate::monte_carlo(s.side.label, failures, runs)
}

/// Each stratum side by side, when both are rare-event campaigns with the
/// same strata (faults and probabilities).
fn strata(b: Option<&RareReport>, c: Option<&RareReport>) -> Option<Vec<StratumPair>> {
    let (b, c) = (b?, c?);
    let same = b.strata.len() == c.strata.len()
        && b.strata
            .iter()
            .zip(&c.strata)
            .all(|(x, y)| x.faults == y.faults && (x.probability - y.probability).abs() <= 1e-12);
    if !same {
        return None;
    }
    let side = |s: &StratumReport| StratumSide {
        p: s.p,
        cov: s.cov,
        lower95: s.lower95,
        upper95: s.upper95,
        runs: s.runs,
        trusted: s.trusted(),
        untrusted_because: s.untrusted_because(),
    };
    Some(
        b.strata
            .iter()
            .zip(&c.strata)
            .map(|(x, y)| StratumPair {
                stratum: x.stratum,
                faults: x.faults.clone(),
                probability: x.probability,
                baseline: side(x),
                candidate: side(y),
                ratio: (x.trusted() && y.trusted())
                    .then(|| y.p.unwrap_or(0.0) / x.p.unwrap_or(1.0)),
            })
            .collect(),
    )
}

/// The verdict from the two estimates; `rare` says which side is a
/// rare-event campaign.
fn decide(
    eb: FailureEstimate,
    ec: FailureEstimate,
    strata: Option<Vec<StratumPair>>,
    gate: &Gate,
    rare: (bool, bool),
) -> Comparison {
    let alpha = gate.alpha;
    let margin = FailureMargin::of(gate);
    let bounds_level = 1.0 - alpha / 2.0;
    let (bb, cb) = (eb.bounds(bounds_level), ec.bounds(bounds_level));
    let mut notes = Vec::new();
    let mut regressions = Vec::new();
    for e in [&eb, &ec] {
        if let Some(why) = &e.untrusted_because {
            notes.push(format!("{} has no trusted estimate: {why}", e.label));
        }
    }
    let test = match (eb.trusted, ec.trusted, eb.p, eb.cov, ec.p, ec.cov) {
        (true, true, Some(pb), Some(db), Some(pc), Some(dc)) => {
            Some(ratio_test(pb, db, pc, dc, alpha, gate.power))
        }
        _ => None,
    };
    let r0 = margin.ratio_at(eb.p.filter(|_| eb.trusted));
    let within_by_bounds = match margin {
        FailureMargin::NotGated => false,
        m => !m.beyond(bb[0], cb[1]),
    };
    let (verdict, decided_by, regression) = match (test, margin) {
        (_, FailureMargin::NotGated) => (Verdict::Pass, "not_gated", false),
        (Some(t), _) => {
            let r0 = r0.unwrap_or(f64::INFINITY);
            if t.p_value <= alpha && t.ratio > r0 {
                regressions.push(words::regression_by_test(&eb, &ec, &t, r0));
                (Verdict::Regression, "ratio_test", true)
            } else if t.min_detectable_ratio <= r0 {
                (Verdict::Pass, "ratio_test", false)
            } else if within_by_bounds {
                (Verdict::Pass, "bounds", false)
            } else {
                notes.push(words::undetectable(&t, r0, gate.power));
                (Verdict::Inconclusive, "undecided", false)
            }
        }
        (None, m) => {
            if m.beyond(bb[1], cb[0]) {
                regressions.push(words::regression_by_bounds(
                    &eb,
                    &ec,
                    bb,
                    cb,
                    bounds_level,
                    m,
                ));
                (Verdict::Regression, "bounds", true)
            } else if within_by_bounds {
                (Verdict::Pass, "bounds", false)
            } else {
                notes.push(words::overlap(bb, cb, bounds_level));
                (Verdict::Inconclusive, "undecided", false)
            }
        }
    };
    let rare_side = match rare {
        (true, true) => "both sides' runs are",
        (true, false) => "the baseline's runs are",
        _ => "the candidate's runs are",
    };
    let not_run_because = format!(
        "{rare_side} drawn adaptively towards failure by a rare-event estimator: not i.i.d., so no run pairs with another and the rate, rank and bootstrap tests (and Holm over them) do not apply; the barrier-violation rates and the gated metrics are not compared"
    );
    notes.push(format!(
        "not run: {} — {not_run_because}",
        IID_TESTS.join(", ")
    ));
    let margin_words = margin.words(r0, eb.p);
    let min_detectable = test.map(|t| (t.min_detectable_ratio - 1.0) * eb.p.unwrap_or(f64::NAN));
    Comparison {
        baseline: eb.label.clone(),
        candidate: ec.label.clone(),
        paired: false,
        pairing: "unpaired: compared by failure-probability estimates, because a [rare_event] campaign's runs are drawn adaptively by its estimator and pair with no other run".into(),
        n_baseline: eb.runs,
        n_candidate: ec.runs,
        verdict,
        alpha,
        power: gate.power,
        detection_level: alpha,
        min_detectable_failure_rate_worsening: min_detectable,
        regressions,
        notes,
        bootstrap: Bootstrap {
            resamples: super::tail::RESAMPLES,
            seed: super::tail::SEED,
        },
        tests: Vec::new(),
        failure_probability: Some(FailureProbabilityComparison {
            test: "lognormal_ratio".into(),
            baseline: eb,
            candidate: ec,
            ratio_test: test,
            margin_ratio: r0,
            margin: margin_words,
            decided_by: decided_by.into(),
            bounds_level,
            baseline_bounds: bb,
            candidate_bounds: cb,
            regression,
            strata,
            not_run: IID_TESTS.iter().map(|s| s.to_string()).collect(),
            not_run_because,
        }),
    }
}

mod words {
    //! The verdict's sentences.

    use super::super::words::{num, p};
    use super::{FailureEstimate, FailureMargin, RatioTest};

    fn sci(x: f64) -> String {
        format!("{x:.3e}")
    }

    pub(super) fn regression_by_test(
        b: &FailureEstimate,
        c: &FailureEstimate,
        t: &RatioTest,
        r0: f64,
    ) -> String {
        format!(
            "failure probability rose from {} ({}) to {} ({}): ratio {} (95 % CI [{}, {}]), beyond the margin {}, one-sided p = {} (log-normal ratio test)",
            sci(b.p.unwrap_or(f64::NAN)),
            b.estimator_words(),
            sci(c.p.unwrap_or(f64::NAN)),
            c.estimator_words(),
            num(t.ratio),
            num(t.ci_low),
            num(t.ci_high),
            num(r0),
            p(t.p_value)
        )
    }

    pub(super) fn regression_by_bounds(
        b: &FailureEstimate,
        c: &FailureEstimate,
        bb: [f64; 2],
        cb: [f64; 2],
        level: f64,
        m: FailureMargin,
    ) -> String {
        let beyond = match m {
            FailureMargin::Ratio(r) => {
                format!("above {r} times the baseline's upper bound {}", sci(bb[1]))
            }
            FailureMargin::Absolute(a) => format!(
                "more than {a} above the baseline's upper bound {}",
                sci(bb[1])
            ),
            FailureMargin::NotGated => String::new(),
        };
        format!(
            "failure probability: the candidate {}'s lower bound {} ({}) is {beyond} ({}), each bound one-sided at {} % so that both hold together with probability ≥ {} %",
            c.label,
            sci(cb[0]),
            c.estimator_words(),
            b.estimator_words(),
            num(100.0 * level),
            num(100.0 * (2.0 * level - 1.0)),
        )
    }

    pub(super) fn undetectable(t: &RatioTest, r0: f64, power: f64) -> String {
        format!(
            "inconclusive for the failure probability: the smallest ratio p_c / p_b this comparison could detect with {} % power is {}, above the margin {}; fly more runs (a smaller CoV on either side)",
            num(100.0 * power),
            num(t.min_detectable_ratio),
            num(r0)
        )
    }

    pub(super) fn overlap(bb: [f64; 2], cb: [f64; 2], level: f64) -> String {
        format!(
            "inconclusive for the failure probability: without a trusted estimate on both sides only the bounds can decide, and they do not (baseline [{}, {}], candidate [{}, {}], each end one-sided at {} %)",
            sci(bb[0]),
            sci(bb[1]),
            sci(cb[0]),
            sci(cb[1]),
            num(100.0 * level)
        )
    }
}

#[cfg(test)]
mod tests;
