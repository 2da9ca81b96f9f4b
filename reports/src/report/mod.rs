//! `gauntlet report`: one self-contained HTML file a safety engineer can
//! attach to a review (issue #16, items 1–3). No network, no scripts, no
//! fonts: the plots are inline SVG drawn by `plotters`, the styles inline,
//! and it prints.
//!
//! What it holds, each plot with a caption saying what it shows and how to
//! read it:
//!
//! 1. **Headline**: the success rate with its 95 % Wilson interval,
//!    per-barrier violation rates, outcome counts, metric quantiles, and a
//!    `[stop]` claim's decision — [`campaign_stats`](crate::campaign_stats)'s
//!    numbers, formatted as `gauntlet campaign summary` prints them.
//! 2. **Success rate by factor**: `fault_count` and `variant` (the groups
//!    of `campaign_stats` with `by`), and every dispersion in quantile bins
//!    ([`bins`]), with interval bars.
//! 3. **ECDFs** of the main metrics; with a baseline (another campaign, or
//!    another variant) both sides overlaid, and the verdict of
//!    [`compare`](crate::compare::compare) as `gauntlet compare` prints it.
//! 4. **Failures in dispersion space**: every run over the two dispersions
//!    most associated with failure ([`association`]), failures highlighted.
//! 5. **Rotor heat maps**: the failure rate of the runs that lost exactly
//!    one rotor, per rotor, and exactly two, per pair, drawn on the
//!    vehicle's ring geometry ([`rotors`]).
//! 6. **The worst runs** by a stated metric: their parameters, and the
//!    re-flown time series (the caller re-flies them: this crate does not
//!    fly) of position against reference, attitude, α against α̂ per failed
//!    rotor, and h1…h4 with the barrier at 0.
//!
//! How many SVG elements a plot may have at 100 000 runs: [`thin`].
//!
//! A `[rare_event]` campaign's runs are drawn adaptively towards failure,
//! so none of the above is a statement about its distribution: its report
//! is its estimator's instead ([`rare`]), and with `--baseline` the
//! comparison by failure probability.
//!
//! Use: [`prepare`] reads and computes; [`Prepared::worst`] names the runs
//! to re-fly; [`render`] writes the page with their time series.

pub mod bins;
mod data;
pub mod format;
mod html;
pub mod plot;
mod rare;
pub mod rotors;
mod sections;
pub mod thin;

use std::path::PathBuf;

use gauntlet_engine::campaign::spec::CampaignSpec;
use gauntlet_engine::campaign::stopping::StopRecord;
use gauntlet_engine::control::timeseries::Timeseries;
use gauntlet_engine::vehicle::Geometry;
use thiserror::Error;

use crate::compare::{
    compare_estimates, CompareError, Comparison, EstimatedSide, Gate, RareReport, Side,
};
use crate::rank_tests::{mann_whitney_u, Alternative};
use crate::sensitivity::{sensitivity, Design, Resampling, SensitivityQuery, Target};
use crate::{campaign_stats, CampaignStats, CampaignStatsError, StatsQuery, DEFAULT_METRICS};

pub use data::Runs;

/// Why a report could not be made.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ReportError {
    /// The campaign's statistics (as `campaign summary` would fail).
    #[error(transparent)]
    Stats(#[from] CampaignStatsError),
    /// The comparison (as `gauntlet compare` would fail).
    #[error("the comparison: {0}")]
    Compare(#[from] CompareError),
    /// Reading the runs' columns.
    #[error("reading the runs: {0}")]
    Read(String),
    /// Drawing a plot.
    #[error("drawing the plot `{plot}`: {message}")]
    Plot {
        /// Which plot.
        plot: String,
        /// Plotters' message.
        message: String,
    },
    /// A bad request (an unknown metric to rank the worst runs by, …).
    #[error("{0}")]
    Request(String),
}

/// What the report compares the campaign with.
#[derive(Debug, Clone, Copy)]
pub enum Against<'a> {
    /// Nothing: one campaign.
    Nothing,
    /// Another campaign (`--baseline DIR`): it is the baseline, this
    /// campaign the candidate.
    Baseline {
        /// Its label (its id).
        label: &'a str,
        /// Its spec.
        spec: &'a CampaignSpec,
        /// Its complete parts.
        parts: &'a [PathBuf],
        /// Its estimator's report, for a `[rare_event]` campaign.
        rare: Option<&'a RareReport>,
    },
    /// Two variants of this campaign (`--variants A,B`): A the baseline.
    Variants {
        /// The baseline variant.
        baseline: &'a str,
        /// The candidate variant.
        candidate: &'a str,
    },
}

/// Everything a report is made from.
pub struct ReportRequest<'a> {
    /// The campaign's id.
    pub id: &'a str,
    /// Its status (`running`, `completed`, …).
    pub status: &'a str,
    /// Whether nothing more will run (completed, cancelled or failed).
    pub finished: bool,
    /// Runs the campaign will have in all.
    pub runs_total: u64,
    /// Its spec (`campaign.json`'s).
    pub spec: &'a CampaignSpec,
    /// Its complete parts.
    pub parts: &'a [PathBuf],
    /// A `[stop]` rule's record, if it has one.
    pub stop: Option<&'a StopRecord>,
    /// The flown vehicle's rotor layout.
    pub geometry: &'a Geometry,
    /// The comparison, if any.
    pub against: Against<'a>,
    /// The gate of the comparison.
    pub gate: &'a Gate,
    /// How many worst runs to show.
    pub worst: usize,
    /// The metric they are worst by (failed runs always first).
    pub worst_by: &'a str,
    /// Told what the report is doing, for a progress line.
    pub progress: &'a dyn Fn(&str),
    /// For a `[rare_event]` campaign (required for one): its estimator's
    /// report, as `campaign summary --json` prints it.
    pub rare: Option<&'a RareReport>,
    /// How the rare-event report's replay commands name the campaign
    /// directory (`DIR` when not given).
    pub replay_dir: Option<&'a str>,
}

/// The metrics whose ECDFs are drawn: the summary's default metrics but the
/// wall time (a property of the machine, not of the flight).
pub fn plotted_metrics() -> Vec<String> {
    DEFAULT_METRICS
        .iter()
        .filter(|m| **m != "wall_time_ms")
        .map(|m| m.to_string())
        .collect()
}

/// Whether a lower value of `metric` is worse: the barrier minima
/// (`h{i}_min`, the smallest value of h_i over the flight).
pub fn lower_is_worse(metric: &str) -> bool {
    metric.ends_with("_min")
}

/// A dispersion's association with failure.
#[derive(Debug, Clone, PartialEq)]
pub struct Associated {
    /// The parameter column.
    pub parameter: String,
    /// Its first-order sensitivity index for the failure indicator, the
    /// largest over the variants (`None`: no index, e.g. no failure).
    pub index: Option<f64>,
    /// Its rank-biserial correlation with failure: the direction (> 0:
    /// failures at larger values).
    pub rank_biserial: f64,
}

/// The dispersions ranked by their association with failure, and by what.
#[derive(Debug, Clone, PartialEq)]
pub struct Association {
    /// The measure, in words (for the caption).
    pub measure: String,
    /// Every parameter, most associated first.
    pub ranked: Vec<Associated>,
}

/// The rank-biserial correlation of each parameter with failure, in file
/// order: r = 2U / (n_f n_s) − 1, U the Mann–Whitney statistic of the
/// failed runs' values against the successful ones' (the crate's
/// [`mann_whitney_u`]); +1 when every failed run has a larger value than
/// every success, −1 when smaller, 0 when failures lean neither way, and 0
/// without a failure or without a success.
pub fn rank_biserial(runs: &Runs) -> Vec<(String, f64)> {
    runs.parameters
        .iter()
        .map(|(name, values)| {
            let (mut failed, mut ok) = (Vec::new(), Vec::new());
            for (v, &s) in values.iter().zip(&runs.success) {
                match v.filter(|x| x.is_finite()) {
                    Some(x) if s => ok.push(x),
                    Some(x) => failed.push(x),
                    None => {}
                }
            }
            let r = mann_whitney_u(&ok, &failed, Alternative::Greater)
                .map(|t| 2.0 * t.statistic / (ok.len() as f64 * failed.len() as f64) - 1.0)
                .unwrap_or(0.0);
            (name.clone(), r)
        })
        .collect()
}

/// Ranks the dispersions by how strongly failure depends on them.
///
/// **The measure** is the first-order sensitivity index of the failure
/// indicator (issue #16 item 4, [`crate::sensitivity`], on the campaign's
/// design as `gauntlet campaign sensitivity` chooses it and with its seed,
/// so the estimates are the ones it prints); with several variants, a
/// parameter's largest index over them. The intervals are not computed
/// here (their half-samples cost 15 s at 100 000 runs): the CLI gives
/// them. Where no index can be had (no failure, or a design the estimator
/// refuses such as Sobol points), the parameters are ranked by
/// |[`rank_biserial`]| instead and the measure says so.
pub fn association(parts: &[PathBuf], spec: &CampaignSpec, runs: &Runs) -> Association {
    let rb = rank_biserial(runs);
    let indices: Result<Vec<(String, f64)>, String> = Design::of_spec(spec)
        .map_err(|e| e.to_string())
        .and_then(|design| {
            let query = SensitivityQuery {
                target: Target::Failure,
                variant: None,
                design,
                resampling: Resampling {
                    resamples: 0,
                    ..Resampling::default()
                },
            };
            sensitivity(parts, &query).map_err(|e| e.to_string())
        })
        .map(|s| {
            let mut best: Vec<(String, f64)> = Vec::new();
            for v in &s.variants {
                for e in v.most_associated(usize::MAX) {
                    let x = e.estimate.unwrap_or(f64::NEG_INFINITY);
                    match best.iter_mut().find(|(n, _)| *n == e.factor) {
                        Some(b) => b.1 = b.1.max(x),
                        None => best.push((e.factor.clone(), x)),
                    }
                }
            }
            best
        });
    let index_of = |name: &str| -> Option<f64> {
        indices
            .as_ref()
            .ok()?
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, x)| *x)
    };
    let mut ranked: Vec<Associated> = rb
        .iter()
        .map(|(name, r)| Associated {
            parameter: name.clone(),
            index: index_of(name),
            rank_biserial: *r,
        })
        .collect();
    let have_indices = ranked.iter().any(|a| a.index.is_some());
    // Stable: ties keep the file order.
    if have_indices {
        ranked.sort_by(|a, b| match (a.index, b.index) {
            (Some(x), Some(y)) => y.total_cmp(&x),
            (Some(_), None) => std::cmp::Ordering::Less,
            (None, Some(_)) => std::cmp::Ordering::Greater,
            (None, None) => b.rank_biserial.abs().total_cmp(&a.rank_biserial.abs()),
        });
    } else {
        ranked.sort_by(|a, b| b.rank_biserial.abs().total_cmp(&a.rank_biserial.abs()));
    }
    let measure = if have_indices {
        "the largest first-order sensitivity indices of failure (rank estimator of Gamboa, Gremaud, Klein & Lagnoux 2022, as `gauntlet campaign sensitivity` prints them, with their intervals)".to_string()
    } else {
        let why = match &indices {
            Err(e) => format!("no sensitivity index ({e})"),
            Ok(_) => "no sensitivity index (the failure indicator or the parameters are constant)"
                .to_string(),
        };
        format!("the largest |rank-biserial correlation| with failure (2U/(n_f n_s) − 1, Mann–Whitney U of the failed runs' values against the successes'), as there is {why}")
    };
    Association { measure, ranked }
}

/// A worst run: its row in the report's runs and its index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WorstRun {
    /// Row in the runs.
    pub row: usize,
    /// `run_index`.
    pub run_index: u64,
}

/// A re-flown run's time series, as the caller flew it.
#[derive(Debug, Clone)]
pub struct Replay {
    /// Which run.
    pub run_index: u64,
    /// The time series, or why the run could not be flown again.
    pub flight: Result<Timeseries, String>,
    /// Wall time of the re-flight \[s\].
    pub wall_time_s: f64,
    /// Whether the re-flown report equals the stored row bit for bit
    /// (`None`: not checked).
    pub identical_to_stored: Option<bool>,
}

/// A report's numbers, read and computed; [`render`] draws them.
pub struct Prepared {
    kind: Kind,
}

enum Kind {
    Iid(Box<Iid>),
    Rare(Box<rare::RarePrepared>),
}

/// The numbers of a plain campaign's report (i.i.d. runs).
pub(crate) struct Iid {
    pub(crate) id: String,
    pub(crate) status: String,
    pub(crate) finished: bool,
    pub(crate) runs_total: u64,
    pub(crate) stop: Option<StopRecord>,
    /// What was flown, as JSON: name, seed, sampling, the base scenario's
    /// name, dispersions, faults, variants, design, success criteria.
    pub(crate) flown: Vec<(String, serde_json::Value)>,
    pub(crate) geometry: Geometry,
    /// `campaign_stats` of every run (the summary's numbers).
    pub(crate) stats: CampaignStats,
    /// `campaign_stats` by `fault_count` and by `variant`.
    pub(crate) by_fault: CampaignStats,
    pub(crate) by_variant: CampaignStats,
    /// The campaign's runs.
    pub(crate) runs: Runs,
    /// The two sides of a comparison (baseline, candidate), with labels.
    pub(crate) sides: Option<[(String, Runs); 2]>,
    pub(crate) comparison: Option<Comparison>,
    pub(crate) association: Association,
    pub(crate) worst: Vec<WorstRun>,
    pub(crate) worst_by: String,
    pub(crate) metrics: Vec<String>,
}

impl Prepared {
    /// The worst runs, worst first: the ones to re-fly (a rare-event
    /// campaign's: its failing runs of lowest margin).
    pub fn worst(&self) -> &[WorstRun] {
        match &self.kind {
            Kind::Iid(p) => &p.worst,
            Kind::Rare(p) => &p.worst,
        }
    }

    /// Runs recorded.
    pub fn runs(&self) -> u64 {
        match &self.kind {
            Kind::Iid(p) => p.stats.runs,
            Kind::Rare(p) => p.runs.len() as u64,
        }
    }

    /// The statistics of every run, as `campaign summary` computes them
    /// (none for a rare-event campaign: its runs are not i.i.d.).
    pub fn stats(&self) -> Option<&CampaignStats> {
        match &self.kind {
            Kind::Iid(p) => Some(&p.stats),
            Kind::Rare(_) => None,
        }
    }

    /// The estimator's report of a rare-event campaign.
    pub fn rare(&self) -> Option<&RareReport> {
        match &self.kind {
            Kind::Iid(_) => None,
            Kind::Rare(p) => Some(&p.summary),
        }
    }

    /// The comparison, when there is one.
    pub fn comparison(&self) -> Option<&Comparison> {
        match &self.kind {
            Kind::Iid(p) => p.comparison.as_ref(),
            Kind::Rare(p) => p.comparison.as_ref(),
        }
    }
}

/// Reads the campaign (and the baseline) and computes every number of the
/// report.
///
/// # Errors
///
/// An unreadable part, a comparison `gauntlet compare` would refuse, a
/// `worst_by` that is not a numeric column of the parts, a `[rare_event]`
/// campaign without its estimator's report, or one asked for variants.
pub fn prepare(req: &ReportRequest<'_>) -> Result<Prepared, ReportError> {
    let kind = match (req.spec.rare_event.is_some(), req.rare) {
        (true, Some(summary)) => Kind::Rare(Box::new(prepare_rare(req, summary)?)),
        (true, None) => {
            return Err(ReportError::Request(format!(
                "campaign {} is a [rare_event] campaign: its report needs its estimator's report (`campaign summary --json`'s rare_event)",
                req.id
            )))
        }
        (false, Some(_)) => {
            return Err(ReportError::Request(format!(
                "campaign {} has no [rare_event] table, yet a rare-event report was given for it",
                req.id
            )))
        }
        (false, None) => Kind::Iid(Box::new(prepare_iid(req)?)),
    };
    Ok(Prepared { kind })
}

/// The rare-event report, with a comparison by failure probability when
/// there is a baseline.
fn prepare_rare(
    req: &ReportRequest<'_>,
    summary: &RareReport,
) -> Result<rare::RarePrepared, ReportError> {
    let comparison = match req.against {
        Against::Nothing => None,
        Against::Variants { .. } => {
            return Err(ReportError::Request(format!(
                "--variants: campaign {} is a [rare_event] campaign, which has no variants (fly one campaign per controller and give the other with --baseline)",
                req.id
            )))
        }
        Against::Baseline {
            label,
            spec,
            parts,
            rare,
        } => {
            (req.progress)(&format!("comparing with {label}"));
            Some(compare_estimates(
                EstimatedSide::whole(label, spec, parts, rare),
                EstimatedSide::whole(req.id, req.spec, req.parts, Some(summary)),
                req.gate,
            )?)
        }
    };
    rare::prepare(req, summary, comparison)
}

fn prepare_iid(req: &ReportRequest<'_>) -> Result<Iid, ReportError> {
    let progress = req.progress;
    progress(&format!("reading {} part files", req.parts.len()));
    let mut metrics = plotted_metrics();
    if !metrics.iter().any(|m| m == req.worst_by) {
        metrics.push(req.worst_by.to_string());
    }
    let runs = data::read(req.parts, &metrics)?;
    if !runs.is_empty() && runs.metric(req.worst_by).is_none() {
        return Err(ReportError::Request(format!(
            "--worst-by {}: not a numeric column of the campaign's runs",
            req.worst_by
        )));
    }
    progress(&format!("statistics of {} runs", runs.len()));
    let query = |by: Option<&str>| StatsQuery {
        by: by.map(str::to_string),
        metrics: None,
        clopper_pearson: false,
    };
    let stats = campaign_stats(req.parts, &query(None))?;
    let by_fault = campaign_stats(req.parts, &query(Some("fault_count")))?;
    let by_variant = campaign_stats(req.parts, &query(Some("variant")))?;
    let (sides, comparison) = match req.against {
        Against::Nothing => (None, None),
        Against::Baseline {
            label,
            spec,
            parts,
            rare,
        } => {
            progress(&format!("comparing with {label}"));
            let c = compare_estimates(
                EstimatedSide::whole(label, spec, parts, rare),
                EstimatedSide::whole(req.id, req.spec, req.parts, None),
                req.gate,
            )?;
            // A rare-event baseline's runs are drawn towards failure: their
            // metric distributions are not its campaign's, so no overlay.
            let sides = match rare {
                Some(_) => None,
                None => Some([
                    (label.to_string(), data::read(parts, &metrics)?),
                    (req.id.to_string(), runs.clone()),
                ]),
            };
            (sides, Some(c))
        }
        Against::Variants {
            baseline,
            candidate,
        } => {
            progress(&format!("comparing variant {candidate} with {baseline}"));
            let side = |v| Side {
                label: v,
                spec: req.spec,
                parts: req.parts,
                variant: Some(v),
            };
            let c = crate::compare::compare(side(baseline), side(candidate), req.gate)?;
            (
                Some([
                    (baseline.to_string(), runs.only_variant(baseline)),
                    (candidate.to_string(), runs.only_variant(candidate)),
                ]),
                Some(c),
            )
        }
    };
    progress("ranking the dispersions");
    let association = association(req.parts, req.spec, &runs);
    let worst = worst_runs(&runs, req.worst_by, req.worst);
    Ok(Iid {
        id: req.id.to_string(),
        status: req.status.to_string(),
        finished: req.finished,
        runs_total: req.runs_total,
        stop: req.stop.cloned(),
        flown: flown(req.spec),
        geometry: req.geometry.clone(),
        stats,
        by_fault,
        by_variant,
        runs,
        sides,
        comparison,
        association,
        worst,
        worst_by: req.worst_by.to_string(),
        metrics: plotted_metrics(),
    })
}

/// The spec's fields a reader needs to know what was flown.
pub(crate) fn flown(spec: &CampaignSpec) -> Vec<(String, serde_json::Value)> {
    let v = serde_json::to_value(spec).unwrap_or_default();
    let mut out = Vec::new();
    for key in [
        "name",
        "seed",
        "runs",
        "sampling",
        "design",
        "dispersions",
        "faults",
        "variants",
        "success",
        "margin",
        "rare_event",
    ] {
        if let Some(x) = v.get(key).filter(|x| !x.is_null()) {
            if x.as_array().is_some_and(|a| a.is_empty()) {
                continue;
            }
            out.push((key.to_string(), x.clone()));
        }
    }
    let scenario = match &spec.scenario {
        gauntlet_engine::campaign::spec::ScenarioSource::Named(n) => n.clone(),
        gauntlet_engine::campaign::spec::ScenarioSource::Inline(s) => s.name.clone(),
    };
    out.insert(3, ("scenario".into(), serde_json::Value::String(scenario)));
    out
}

/// The `k` worst runs: failed runs (not `success`) first, then by `metric`
/// (highest first, lowest for [`lower_is_worse`] metrics), runs without a
/// value last, ties by run index.
pub fn worst_runs(runs: &Runs, metric: &str, k: usize) -> Vec<WorstRun> {
    let empty = vec![None; runs.len()];
    let values = runs.metric(metric).unwrap_or(&empty);
    let sign = if lower_is_worse(metric) { -1.0 } else { 1.0 };
    let mut rows: Vec<usize> = (0..runs.len()).collect();
    rows.sort_by(|&a, &b| {
        let key = |r: usize| (runs.success[r], values[r].is_none());
        key(a)
            .cmp(&key(b))
            .then_with(|| match (values[a], values[b]) {
                (Some(x), Some(y)) => (sign * y).total_cmp(&(sign * x)),
                _ => std::cmp::Ordering::Equal,
            })
            .then_with(|| runs.run_index[a].cmp(&runs.run_index[b]))
    });
    rows.into_iter()
        .take(k)
        .map(|row| WorstRun {
            row,
            run_index: runs.run_index[row],
        })
        .collect()
}

/// The report as one HTML document, with the re-flown runs' time series.
///
/// # Errors
///
/// [`ReportError::Plot`] if plotters fails to draw (it does not on valid
/// input).
pub fn render(p: &Prepared, replays: &[Replay]) -> Result<String, ReportError> {
    html::page(p, replays)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn runs(success: &[bool], metric: &[Option<f64>]) -> Runs {
        let n = success.len();
        Runs {
            run_index: (0..n as u64).collect(),
            seed: vec![None; n],
            variant: vec!["base".into(); n],
            success: success.to_vec(),
            outcome: vec!["completed".into(); n],
            failure_reason: vec![None; n],
            failed_rotors: vec![Vec::new(); n],
            fault_severities: vec![Vec::new(); n],
            fault_onsets_s: vec![Vec::new(); n],
            violated: Default::default(),
            parameters: vec![
                ("a".into(), (0..n).map(|i| Some(i as f64)).collect()),
                (
                    "b".into(),
                    (0..n).map(|i| Some(((i * 7) % n) as f64)).collect(),
                ),
            ],
            metrics: vec![
                ("m".into(), metric.to_vec()),
                ("h1_min".into(), metric.to_vec()),
            ],
        }
    }

    #[test]
    fn worst_runs_are_failures_first_then_by_the_metric() {
        let r = runs(
            &[true, false, true, false, true],
            &[Some(5.0), Some(1.0), None, Some(2.0), Some(9.0)],
        );
        let idx = |w: Vec<WorstRun>| w.into_iter().map(|w| w.run_index).collect::<Vec<_>>();
        // Failures 3 (m = 2) and 1 (m = 1), then successes by m: 4, 0, then 2 (no value).
        assert_eq!(idx(worst_runs(&r, "m", 5)), vec![3, 1, 4, 0, 2]);
        // A barrier minimum: lower is worse.
        assert_eq!(idx(worst_runs(&r, "h1_min", 5)), vec![1, 3, 0, 4, 2]);
        assert_eq!(idx(worst_runs(&r, "m", 2)), vec![3, 1]);
    }

    #[test]
    fn rank_biserial_correlations_by_hand() {
        // Runs 7, 8, 9 of 10 fail. `a` = i: every failed value is above all
        // 7 successes, U = 21, r = 42/21 − 1 = +1.
        let success: Vec<bool> = (0..10).map(|i| i < 7).collect();
        let r = rank_biserial(&runs(&success, &[None; 10]));
        assert_eq!(r[0], ("a".to_string(), 1.0));
        // `b` = 7i mod 10: failed values 9, 6, 3 against the successes'
        // 0, 7, 4, 1, 8, 5, 2 beat 7, 5 and 3 of them: U = 15, r = 30/21 − 1.
        assert_eq!(r[1].0, "b");
        assert!((r[1].1 - (30.0 / 21.0 - 1.0)).abs() < 1e-12);
        // No failure: 0.
        let r = rank_biserial(&runs(&[true; 10], &[None; 10]));
        assert_eq!(r, vec![("a".to_string(), 0.0), ("b".to_string(), 0.0)]);
    }
}
