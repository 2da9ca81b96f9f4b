//! Is the candidate worse than the baseline? The nightly regression gate
//! (issue #14): one family of one-sided tests of a candidate campaign (or
//! variant) against a baseline, each with its effect and 95 % interval,
//! Holm's correction over the family, practical margins from a gate file,
//! and a verdict — `pass`, `regression` or `inconclusive`.
//!
//! # The tests
//!
//! Paired when the two sides flew the same sample points, which is decided
//! from the data ([`pairing`]): the same keys (`run_index`, or
//! `sample_index` for two variants of one crossed campaign), flight seeds,
//! parameter values and fault columns, row by row. Otherwise unpaired, and
//! the comparison says why.
//!
//! | what | paired | unpaired | effect (candidate − baseline) |
//! |---|---|---|---|
//! | each gated rate: failure (`success`), `h{i}_violation` (`h{i}_violation_s > 0`) | `mcnemar_exact` | `boschloo` (`fisher_exact` above 4000 runs in all) | difference of rates; Newcombe's hybrid score interval (paired: his method 10, with φ) |
//! | each gated metric's location | `wilcoxon_signed_rank` | `mann_whitney_u` | Hodges–Lehmann shift and its distribution-free interval |
//! | each gated metric's tail: p99 (p01 where lower is worse) | `bootstrap_p99` (`bootstrap_p01`) | same, resampling each side | difference of the quantiles; percentile bootstrap, [`tail`] |
//!
//! A metric's tests use the runs where it has a value (paired: on both
//! sides); a null or NaN value (a run without a flight report,
//! `fdd_detect_s` without a fault) leaves the run out of that metric only.
//! A test without any value on a side is reported with a note and no
//! p-value, and stays out of the family. Holm's step-down adjustment runs
//! over every test with a p-value. A test is a **regression** when its
//! Holm p-value is at most `alpha` and its effect is beyond its margin in
//! the worse direction.
//!
//! **Is a pass meaningful?** Each rate test reports the smallest worsening
//! it could have detected with the gate's `power`, at the Bonferroni level
//! `alpha / m` (m tests in the family: the level of Holm's first step, so
//! the figure holds whatever the other tests do). When a gated rate's
//! figure exceeds its margin and nothing regressed, the verdict is
//! `inconclusive`: the campaign was too small to tell.
//!
//! Numbers that cannot be computed (a p-value of a skipped test, an
//! interval end where no finite interval reaches 95 %) are NaN or ±∞ here
//! and `null` in JSON.
//!
//! **A `[rare_event]` side** has runs its estimator drew adaptively
//! towards failure: none of these tests applies, and [`compare`] refuses
//! it. [`compare_estimates`] compares such a side by its estimator's
//! failure probability instead ([`rare`]), and is [`compare`] otherwise.

mod data;
mod error;
pub mod gate;
mod markdown;
mod pairing;
pub mod rare;
mod rates;
mod shift;
pub mod tail;
mod words;

use std::path::PathBuf;

use gauntlet_engine::campaign::schema;
use gauntlet_engine::campaign::spec::{CampaignSpec, ScenarioSource};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::Value;

pub use error::CompareError;
pub use gate::{Gate, Margin, MetricGate, Worse, DEFAULT_GATE_TOML, RATES};
pub use markdown::markdown;
pub use rare::{
    compare_estimates, EstimatedSide, FailureEstimate, FailureProbabilityComparison, RareReport,
};

use crate::binary_tests::holm;
use crate::rank_tests::RankMethod;

/// One side of a comparison.
#[derive(Debug, Clone, Copy)]
pub struct Side<'a> {
    /// How reports name it: the campaign's id, or the variant.
    pub label: &'a str,
    /// The campaign's resolved spec (its `campaign.json`).
    pub spec: &'a CampaignSpec,
    /// Its complete part files.
    pub parts: &'a [PathBuf],
    /// Only this variant's rows (two variants of one campaign).
    pub variant: Option<&'a str>,
}

/// The verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    /// No regression, and the comparison could detect every gated rate's margin.
    Pass,
    /// At least one test is significant after Holm and beyond its margin.
    Regression,
    /// No regression, but some gated rate's margin was beyond what the
    /// comparison could detect.
    Inconclusive,
}

impl Verdict {
    /// `pass`, `regression`, `inconclusive`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Pass => "pass",
            Self::Regression => "regression",
            Self::Inconclusive => "inconclusive",
        }
    }
}

/// One test of the family.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TestResult {
    /// A column name, `success` (the failure rate) or `h{i}_violation`.
    pub metric: String,
    /// `mcnemar_exact`, `boschloo`, `fisher_exact`, `wilcoxon_signed_rank`,
    /// `mann_whitney_u`, `bootstrap_p99` or `bootstrap_p01`.
    pub test: String,
    /// McNemar: the candidate-only failures `c`; Boschloo/Fisher: the
    /// candidate's failures; Wilcoxon: `T⁺`; Mann–Whitney: the candidate's
    /// `U`; bootstrap: the candidate's quantile.
    pub statistic: f64,
    /// One-sided p-value for "the candidate is worse".
    pub p_value: f64,
    /// Holm-adjusted over the family.
    pub p_holm: f64,
    /// Candidate − baseline: a difference of failure rates, a Hodges–Lehmann
    /// shift, or a difference of quantiles.
    pub effect: f64,
    /// Lower end of the effect's 95 % interval.
    pub ci_low: f64,
    /// Upper end of the effect's 95 % interval.
    pub ci_high: f64,
    /// How far the effect may go in the worse direction before it counts
    /// (absolute, in the effect's unit); NaN when the gate gives none.
    pub margin: f64,
    /// Significant after Holm and beyond the margin.
    pub regression: bool,
    /// Which way is worse.
    pub worse: Worse,
    /// Values used on the baseline side.
    pub n_baseline: u64,
    /// Values used on the candidate side.
    pub n_candidate: u64,
    /// The baseline's statistic: its rate, median, or tail quantile.
    pub baseline: Option<f64>,
    /// The candidate's statistic.
    pub candidate: Option<f64>,
    /// The interval's method.
    pub interval: String,
    /// Rank tests: `exact` or `normal`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    /// McNemar: the discordant pairs `[b, c]` (baseline-only and
    /// candidate-only failures).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub discordant: Option<[u64; 2]>,
    /// Rate tests: the smallest worsening detectable at the gate's power
    /// (`None`: not even a worsening to 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_detectable_effect: Option<f64>,
    /// Why the test could not run, when it could not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

impl TestResult {
    fn new(metric: &str) -> Self {
        Self {
            metric: metric.to_string(),
            test: String::new(),
            statistic: f64::NAN,
            p_value: f64::NAN,
            p_holm: f64::NAN,
            effect: f64::NAN,
            ci_low: f64::NAN,
            ci_high: f64::NAN,
            margin: f64::NAN,
            regression: false,
            worse: Worse::Higher,
            n_baseline: 0,
            n_candidate: 0,
            baseline: None,
            candidate: None,
            interval: String::new(),
            method: None,
            discordant: None,
            min_detectable_effect: None,
            note: None,
        }
    }
}

/// The bootstrap's settings, stated in every comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Bootstrap {
    /// Resamples per tail test.
    pub resamples: usize,
    /// The seed.
    pub seed: u64,
}

/// A comparison's result (the JSON of `gauntlet compare --json` and of
/// `GET /v1/campaigns/{candidate}/compare`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// The baseline's label.
    pub baseline: String,
    /// The candidate's label.
    pub candidate: String,
    /// Whether the paired tests were used.
    pub paired: bool,
    /// How that was decided.
    pub pairing: String,
    /// Baseline runs.
    pub n_baseline: u64,
    /// Candidate runs.
    pub n_candidate: u64,
    /// `pass`, `regression` or `inconclusive`.
    pub verdict: Verdict,
    /// Family-wise error rate (Holm).
    pub alpha: f64,
    /// Power of the smallest-detectable-worsening figures.
    pub power: f64,
    /// The one-sided level those figures are computed at: `alpha / m`.
    pub detection_level: f64,
    /// The success test's smallest detectable worsening of the failure rate
    /// (by failure probability: the smallest detectable ratio R_min as a
    /// difference at the baseline's estimate, (R_min − 1)·p̂_b).
    pub min_detectable_failure_rate_worsening: Option<f64>,
    /// Every regression, in plain words.
    pub regressions: Vec<String>,
    /// Why the verdict is inconclusive, and tests that could not run.
    pub notes: Vec<String>,
    /// The tail tests' bootstrap.
    pub bootstrap: Bootstrap,
    /// The family, rates first, then per metric its shift and tail tests
    /// (empty in a comparison by failure probability).
    pub tests: Vec<TestResult>,
    /// When a side is a `[rare_event]` campaign: the comparison of the
    /// failure probabilities by their estimates, in place of the tests.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure_probability: Option<FailureProbabilityComparison>,
}

/// Compares `candidate` with `baseline` under `gate`.
///
/// # Errors
///
/// A [`CompareError`] when a side is empty or unreadable, a variant is not
/// in the campaign, the campaigns flew different input distributions (see
/// [`comparable`]), a side is a `[rare_event]` campaign (see
/// [`compare_estimates`]), or a test cannot be computed. Never panics on
/// bad files.
pub fn compare(
    baseline: Side<'_>,
    candidate: Side<'_>,
    gate: &Gate,
) -> Result<Comparison, CompareError> {
    for (name, s) in [("baseline", &baseline), ("candidate", &candidate)] {
        if s.spec.rare_event.is_some() {
            return Err(CompareError::RareEvent {
                side: name.into(),
                label: s.label.into(),
                message: "is a [rare_event] campaign: its runs are drawn adaptively towards failure, not i.i.d., so the rate, rank and bootstrap tests do not apply; compare it by its estimator's failure probability (compare_estimates, as `gauntlet compare` does)".into(),
            });
        }
    }
    comparable(baseline.spec, candidate.spec)?;
    let metrics: Vec<String> = gate.metrics.iter().map(|(m, _)| m.clone()).collect();
    let by_sample = baseline.variant.is_some() || candidate.variant.is_some();
    let fb = data::read_frame("baseline", baseline.parts, by_sample, &metrics)?;
    // Two variants of one campaign: its parts are read once.
    let fc = if candidate.parts == baseline.parts {
        None
    } else {
        Some(data::read_frame(
            "candidate",
            candidate.parts,
            by_sample,
            &metrics,
        )?)
    };
    let b = data::side("baseline", &fb, baseline.variant, &metrics)?;
    let c = data::side(
        "candidate",
        fc.as_ref().unwrap_or(&fb),
        candidate.variant,
        &metrics,
    )?;
    let pairing = pairing::decide(&b, &c);
    let paired = pairing.paired;

    // The family size, for the detection level: every gated rate, and two
    // tests per gated metric (those that cannot run are left out below).
    let mut tests = Vec::new();
    let mut notes = Vec::new();
    // The metrics' tests are independent (each bootstrap has its own RNG
    // streams), so they run in parallel with the same results at any
    // thread count.
    let per_metric: Vec<Result<[TestResult; 2], CompareError>> = gate
        .metrics
        .par_iter()
        .enumerate()
        .map(|(k, (metric, g))| {
            let (bv, cv) = values(&b.metrics[k], &c.metrics[k], paired);
            if bv.is_empty() || cv.is_empty() {
                let side = if bv.is_empty() {
                    "baseline"
                } else {
                    "candidate"
                };
                let note = format!(
                    "{metric}: not tested, the {side} has no run with a value{}",
                    if paired { " (on both sides)" } else { "" }
                );
                return Ok(["shift", "tail"].map(|test| {
                    let mut t = TestResult::new(metric);
                    t.test = skipped_name(test, paired, g.worse);
                    t.worse = g.worse;
                    t.note = Some(note.clone());
                    t
                }));
            }
            Ok([
                shift_test(metric, *g, &bv, &cv, paired)?,
                tail_test(metric, *g, &bv, &cv, paired, k as u64),
            ])
        })
        .collect();
    let mut metric_tests = Vec::new();
    for pair in per_metric {
        let pair = pair?;
        if let Some(note) = &pair[0].note {
            notes.push(note.clone());
        }
        metric_tests.extend(pair);
    }
    let family = gate.rates.len() + metric_tests.iter().filter(|t| t.note.is_none()).count();
    let level = gate.alpha / family.max(1) as f64;
    for rate in RATES {
        let Some(&margin) = gate.rates.get(rate) else {
            continue;
        };
        let (fb, fc) = match gate::violation_column(rate) {
            None => (&b.failed, &c.failed),
            Some(column) => {
                let i = schema::BARRIERS
                    .iter()
                    .position(|(_, c)| *c == column)
                    .expect("a barrier");
                (&b.violated[i], &c.violated[i])
            }
        };
        let mut t = rates::test_rate(rate, fb, fc, paired, level, gate.power)?;
        t.margin = margin;
        tests.push(t);
    }
    tests.extend(metric_tests);

    let p: Vec<f64> = tests
        .iter()
        .filter(|t| t.note.is_none())
        .map(|t| t.p_value)
        .collect();
    let adjusted = holm(&p).map_err(|e| CompareError::Statistics {
        metric: "Holm".into(),
        message: e.to_string(),
    })?;
    for (t, p_holm) in tests.iter_mut().filter(|t| t.note.is_none()).zip(adjusted) {
        t.p_holm = p_holm;
        t.regression = p_holm <= gate.alpha && t.worse.sign() * t.effect > t.margin;
    }
    let regressions: Vec<String> = tests
        .iter()
        .filter(|t| t.regression)
        .map(words::regression)
        .collect();
    // A rate whose margin is below what this comparison could detect.
    let undetectable: Vec<&TestResult> = tests
        .iter()
        .filter(|t| RATES.contains(&t.metric.as_str()))
        .filter(|t| t.min_detectable_effect.is_none_or(|d| d > t.margin))
        .collect();
    notes.extend(
        undetectable
            .iter()
            .map(|t| words::undetectable(t, gate.power)),
    );
    let verdict = if !regressions.is_empty() {
        Verdict::Regression
    } else if !undetectable.is_empty() {
        Verdict::Inconclusive
    } else {
        Verdict::Pass
    };
    let min_detectable = tests
        .iter()
        .find(|t| t.metric == "success")
        .and_then(|t| t.min_detectable_effect);
    Ok(Comparison {
        baseline: baseline.label.to_string(),
        candidate: candidate.label.to_string(),
        paired,
        pairing: pairing.reason,
        n_baseline: b.len() as u64,
        n_candidate: c.len() as u64,
        verdict,
        alpha: gate.alpha,
        power: gate.power,
        detection_level: level,
        min_detectable_failure_rate_worsening: min_detectable,
        regressions,
        notes,
        bootstrap: Bootstrap {
            resamples: tail::RESAMPLES,
            seed: tail::SEED,
        },
        tests,
        failure_probability: None,
    })
}

fn skipped_name(test: &str, paired: bool, worse: Worse) -> String {
    match (test, paired) {
        ("shift", true) => "wilcoxon_signed_rank".into(),
        ("shift", false) => "mann_whitney_u".into(),
        _ => tail_name(worse).into(),
    }
}

fn tail_name(worse: Worse) -> &'static str {
    match worse {
        Worse::Higher => "bootstrap_p99",
        Worse::Lower => "bootstrap_p01",
    }
}

/// A metric's values: paired, the pairs where both sides have one (in the
/// same order on both sides); unpaired, each side's values.
fn values(b: &[Option<f64>], c: &[Option<f64>], paired: bool) -> (Vec<f64>, Vec<f64>) {
    if paired {
        b.iter()
            .zip(c)
            .filter_map(|(x, y)| Some(((*x)?, (*y)?)))
            .unzip()
    } else {
        (
            b.iter().flatten().copied().collect(),
            c.iter().flatten().copied().collect(),
        )
    }
}

fn median(v: &[f64]) -> f64 {
    crate::quantiles(v, &[0.5]).expect("a non-empty finite sample")[0]
}

fn shift_test(
    metric: &str,
    g: MetricGate,
    b: &[f64],
    c: &[f64],
    paired: bool,
) -> Result<TestResult, CompareError> {
    let s = shift::test(metric, b, c, paired, g.worse, rates::CONFIDENCE)?;
    let (mb, mc) = (median(b), median(c));
    let mut t = TestResult::new(metric);
    t.test = s.test.into();
    t.method = Some(
        match s.method {
            RankMethod::Exact => "exact",
            RankMethod::Normal => "normal",
        }
        .into(),
    );
    t.interval = if paired {
        "hodges_lehmann_walsh".into()
    } else {
        "hodges_lehmann_moses".into()
    };
    (t.statistic, t.p_value, t.effect, t.ci_low, t.ci_high) =
        (s.statistic, s.p_value, s.effect, s.ci_low, s.ci_high);
    t.worse = g.worse;
    t.n_baseline = b.len() as u64;
    t.n_candidate = c.len() as u64;
    t.baseline = Some(mb);
    t.candidate = Some(mc);
    t.margin = g.margin.absolute(Some(mb)).unwrap_or(f64::NAN);
    Ok(t)
}

fn tail_test(
    metric: &str,
    g: MetricGate,
    b: &[f64],
    c: &[f64],
    paired: bool,
    stream: u64,
) -> TestResult {
    let r = tail::test(b, c, paired, g.worse, stream);
    let mut t = TestResult::new(metric);
    t.test = tail_name(g.worse).into();
    t.interval = "percentile_bootstrap".into();
    (t.statistic, t.p_value, t.effect, t.ci_low, t.ci_high) =
        (r.candidate, r.p_value, r.effect, r.ci_low, r.ci_high);
    t.worse = g.worse;
    t.n_baseline = b.len() as u64;
    t.n_candidate = c.len() as u64;
    t.baseline = Some(r.baseline);
    t.candidate = Some(r.candidate);
    t.margin = g.margin.absolute(Some(r.baseline)).unwrap_or(f64::NAN);
    t
}

/// Checks that the two specs flew the same input distribution and judged
/// success the same way: the same sampling method, dispersions, fault
/// dispersion, success criteria, and the same base scenario apart from its
/// name, description, controller and safety filter (which are what a
/// candidate changes). Seeds, run counts and variants may differ.
///
/// # Errors
///
/// [`CompareError::Incomparable`] naming the first field that differs.
pub fn comparable(b: &CampaignSpec, c: &CampaignSpec) -> Result<(), CompareError> {
    let json = |v: Value| serde_json::to_string(&v).unwrap_or_default();
    let differ = |field: &str, x: Value, y: Value| -> Result<(), CompareError> {
        if x == y {
            Ok(())
        } else {
            let (fx, fy) = first_difference(field, &x, &y);
            Err(CompareError::Incomparable {
                field: fx,
                baseline: json(fy.0),
                candidate: json(fy.1),
            })
        }
    };
    differ("sampling", to_value(&b.sampling), to_value(&c.sampling))?;
    differ(
        "dispersions",
        to_value(&b.dispersions),
        to_value(&c.dispersions),
    )?;
    differ("faults", to_value(&b.faults), to_value(&c.faults))?;
    differ("success", to_value(&b.success), to_value(&c.success))?;
    differ(
        "scenario",
        flight_conditions(&b.scenario),
        flight_conditions(&c.scenario),
    )
}

/// A scenario without what a candidate may change.
fn flight_conditions(s: &ScenarioSource) -> Value {
    let mut v = serde_json::to_value(s).unwrap_or(Value::Null);
    if let Value::Object(map) = &mut v {
        for key in ["name", "description", "controller", "safety"] {
            map.remove(key);
        }
    }
    v
}

/// The path of the first difference between two JSON values, and the two
/// values there.
fn first_difference(path: &str, x: &Value, y: &Value) -> (String, (Value, Value)) {
    match (x, y) {
        (Value::Object(a), Value::Object(b)) => {
            let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let (va, vb) = (
                    a.get(k).unwrap_or(&Value::Null),
                    b.get(k).unwrap_or(&Value::Null),
                );
                if va != vb {
                    return first_difference(&format!("{path}.{k}"), va, vb);
                }
            }
            (path.to_string(), (x.clone(), y.clone()))
        }
        _ => (path.to_string(), (x.clone(), y.clone())),
    }
}

fn to_value<T: Serialize>(x: &T) -> Value {
    serde_json::to_value(x).unwrap_or(Value::Null)
}
