//! Flies a `[rare_event]` campaign (issue #18): each fault stratum's
//! estimator (subset simulation or importance sampling, `gauntlet_rare`)
//! asks for a batch of points, the batch is flown as campaign runs, and
//! the runs' margins go back to the estimator.
//!
//! **Run indices.** The estimators advance in rounds: a round is the
//! pending batch of every stratum not yet finished, in stratum order, and
//! its runs take the next indices in that order. A batch depends only on
//! the margins recorded before it, so (campaign, recorded margins) fixes
//! every index: the layout is the same at any thread count.
//!
//! **Resume.** The parts are the truth. [`replay`] rebuilds every
//! estimator from nothing and records the stored margins round by round,
//! checking that each stored row is the point the estimator asks for (same
//! stratum, level, chain, u and seed, bit for bit); the first round with a
//! missing run is the pending one, and only its missing runs are flown.
//! After kill -9 a campaign therefore resumes inside the round it was in.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{bail, Context};
use gauntlet_engine::campaign::rare_event::{EstimatorConfig, RarePlan, Stratum};
use gauntlet_engine::campaign::spec::Campaign;
use gauntlet_rare::strata::{combine, StratumEstimate};
use gauntlet_rare::{
    BatchEstimator, Estimate, ImportancePoint, ImportanceResult, ImportanceSampling, SubsetPoint,
    SubsetResult, SubsetSimulation,
};
use rayon::prelude::*;

pub use gauntlet_engine::campaign::rare_report::{LevelReport, RareReport, StratumReport};

use crate::parquet_io::{read_part, write_part};
use crate::row::{RareTag, RunRow};
use crate::runner::{row_of_plan, FlyFn, Progress, WINDOW};
use crate::store::{now_unix_s, CampaignDir, CampaignMeta, CampaignStatus};

/// One stratum's estimator.
#[derive(Debug, Clone)]
enum Estimator {
    Subset(SubsetSimulation),
    Importance(ImportanceSampling),
}

/// A point of a pending batch: its tag (without the row's margin) and stream.
#[derive(Debug, Clone, PartialEq)]
pub struct PendingPoint {
    /// Where it sits in its estimator, u included.
    pub tag: RareTag,
    /// The flight seed.
    pub stream: u64,
}

impl Estimator {
    fn new(stratum: &Stratum, campaign_seed: u64) -> anyhow::Result<Self> {
        let seed = RarePlan::estimator_seed(campaign_seed, stratum.index);
        let dim = stratum.dim();
        Ok(match &stratum.estimator {
            EstimatorConfig::Subset(c) => {
                Estimator::Subset(SubsetSimulation::new(c.clone(), dim, seed)?)
            }
            EstimatorConfig::Importance(c) => {
                Estimator::Importance(ImportanceSampling::new(c.clone(), dim, seed)?)
            }
        })
    }

    fn done(&self) -> bool {
        match self {
            Estimator::Subset(e) => e.done(),
            Estimator::Importance(e) => e.done(),
        }
    }

    fn pending(&self, stratum: &Stratum) -> Vec<PendingPoint> {
        let base = |level, chain, u: &[f64]| RareTag {
            stratum: stratum.index,
            stratum_probability: stratum.probability,
            level,
            chain,
            u: u.to_vec(),
            ..RareTag::default()
        };
        match self {
            Estimator::Subset(e) => e
                .next_batch()
                .iter()
                .map(|p: &SubsetPoint| PendingPoint {
                    tag: RareTag {
                        step: Some(p.step),
                        threshold: Some(p.threshold),
                        ..base(p.level, p.chain, &p.u)
                    },
                    stream: p.stream,
                })
                .collect(),
            Estimator::Importance(e) => e
                .next_batch()
                .iter()
                .map(|p: &ImportancePoint| PendingPoint {
                    tag: RareTag {
                        log_weight: Some(p.log_weight),
                        is_final: Some(p.is_final),
                        ..base(p.stage, p.index, &p.u)
                    },
                    stream: p.stream,
                })
                .collect(),
        }
    }

    fn record(&mut self, values: &[f64]) -> anyhow::Result<()> {
        match self {
            Estimator::Subset(e) => e.record(values)?,
            Estimator::Importance(e) => e.record(values)?,
        }
        Ok(())
    }
}

/// What a stored run contributes to the replay.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    /// Its margin (the limit-state value).
    pub margin: f64,
    /// Its flight seed.
    pub seed: u64,
    /// Its tag (None: the row is not a rare-event run).
    pub tag: Option<RareTag>,
}

impl Recorded {
    /// What the replay needs of a row.
    pub fn of(row: &RunRow) -> Self {
        Recorded {
            margin: row.margin,
            seed: row.seed,
            tag: row.rare.clone(),
        }
    }
}

/// The estimators after replaying the stored runs.
#[derive(Debug, Clone)]
pub struct RareState {
    estimators: Vec<Estimator>,
    /// The pending round: (run index, stratum slot, point), empty when every
    /// stratum has finished.
    pub pending: Vec<(u64, usize, PendingPoint)>,
    /// Runs recorded into the estimators.
    pub recorded: u64,
}

impl RareState {
    /// Whether every stratum's estimator has finished.
    pub fn finished(&self) -> bool {
        self.pending.is_empty()
    }

    /// Fresh estimators, their first round pending.
    fn new(campaign: &Campaign) -> anyhow::Result<Self> {
        let plan = rare_plan(campaign)?;
        let estimators = plan
            .strata
            .iter()
            .map(|s| Estimator::new(s, campaign.spec.seed))
            .collect::<anyhow::Result<_>>()?;
        let mut state = RareState {
            estimators,
            pending: Vec::new(),
            recorded: 0,
        };
        state.next_round(plan);
        Ok(state)
    }

    /// The round after the recorded runs: every unfinished stratum's
    /// pending batch, in stratum order, on the next indices.
    fn next_round(&mut self, plan: &RarePlan) {
        let mut next = self.recorded;
        self.pending.clear();
        for (slot, (e, s)) in self.estimators.iter().zip(&plan.strata).enumerate() {
            if !e.done() {
                for p in e.pending(s) {
                    self.pending.push((next, slot, p));
                    next += 1;
                }
            }
        }
    }

    /// Records every complete round of `stored` from the pending one on,
    /// checking each row against its point; stops at the first round with
    /// a missing run (or when every stratum has finished).
    fn catch_up(
        &mut self,
        plan: &RarePlan,
        stored: &BTreeMap<u64, Recorded>,
    ) -> anyhow::Result<()> {
        while !self.finished() && self.pending.iter().all(|(i, _, _)| stored.contains_key(i)) {
            let mut values: Vec<Vec<f64>> = vec![Vec::new(); self.estimators.len()];
            for (index, slot, point) in &self.pending {
                let r = &stored[index];
                check_stored(*index, r, point)?;
                values[*slot].push(r.margin);
            }
            for (slot, v) in values.iter().enumerate() {
                if !v.is_empty() {
                    self.estimators[slot]
                        .record(v)
                        .with_context(|| format!("recording stratum {slot}'s runs"))?;
                }
            }
            self.recorded += self.pending.len() as u64;
            self.next_round(plan);
        }
        Ok(())
    }
}

/// Rebuilds every stratum's estimator from the stored runs (see the module
/// docs). Errors when a stored row is not the point its index must hold
/// (the parts come from another spec or engine), or when a row holds a
/// run index the estimators never reach.
pub fn replay(campaign: &Campaign, stored: &BTreeMap<u64, Recorded>) -> anyhow::Result<RareState> {
    let plan = rare_plan(campaign)?;
    let mut state = RareState::new(campaign)?;
    state.catch_up(plan, stored)?;
    if let Some((&last, _)) = stored.iter().next_back() {
        let end = state
            .pending
            .last()
            .map_or(state.recorded, |(i, _, _)| *i + 1);
        if last >= end {
            bail!(
                "run {last} is stored, but the estimators' runs end at {} before it: the parts do not belong to this spec",
                end.saturating_sub(1)
            );
        }
    }
    Ok(state)
}

/// Whether the stored row of `index` is `point`, bit for bit.
fn check_stored(index: u64, r: &Recorded, point: &PendingPoint) -> anyhow::Result<()> {
    let same_bits = |a: &[f64], b: &[f64]| {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
    };
    let Some(tag) = &r.tag else {
        bail!("run {index} has no rare_* columns: it was not flown by this [rare_event] campaign");
    };
    let want = &point.tag;
    let same = tag.stratum == want.stratum
        && tag.level == want.level
        && tag.chain == want.chain
        && tag.step == want.step
        && r.seed == point.stream
        && same_bits(&tag.u, &want.u);
    if !same {
        bail!(
            "run {index} is stored as stratum {} level {} chain {} but the estimator's run {index} is stratum {} level {} chain {} (or its point or seed differ): the parts were written by another spec or engine version",
            tag.stratum,
            tag.level,
            tag.chain,
            want.stratum,
            want.level,
            want.chain
        );
    }
    if r.margin.is_nan() {
        bail!("run {index} has no margin (NaN): it cannot be recorded into the estimator");
    }
    Ok(())
}

fn rare_plan(campaign: &Campaign) -> anyhow::Result<&RarePlan> {
    campaign
        .rare_plan()
        .context("the campaign has no [rare_event] table")
}

/// Reads what the replay needs from every part of `dir`.
pub fn stored_runs(dir: &CampaignDir) -> anyhow::Result<BTreeMap<u64, Recorded>> {
    let mut out = BTreeMap::new();
    for part in dir.parts()? {
        for row in read_part(&part)? {
            if out.insert(row.run_index, Recorded::of(&row)).is_some() {
                bail!(
                    "run {} is stored twice ({}): a campaign directory holds each run once",
                    row.run_index,
                    part.display()
                );
            }
        }
    }
    Ok(out)
}

/// Flies the campaign's estimators to the end (or until `cancel`), writing
/// each window of finished runs as a part and the estimate so far into
/// `campaign.json` after each round.
pub fn run_rare_on(
    pool: &rayon::ThreadPool,
    dir: &CampaignDir,
    mut meta: CampaignMeta,
    campaign: &Campaign,
    cancel: &AtomicBool,
    progress: &dyn Progress,
    fly: &FlyFn,
) -> anyhow::Result<CampaignMeta> {
    dir.remove_partials()?;
    let plan = rare_plan(campaign)?;
    let mut stored = stored_runs(dir)?;
    meta.counts.done = stored.len() as u64;
    meta.counts.failed = stored.values().filter(|r| r.margin < 0.0).count() as u64;
    meta.status = CampaignStatus::Running;
    dir.write_meta(&meta)?;
    let mut state = replay(campaign, &stored)?;
    loop {
        // Only the new runs are recorded: the estimators advance round by
        // round instead of replaying everything after each window.
        state.catch_up(plan, &stored)?;
        meta.rare = Some(report_of(plan, &state)?);
        if state.finished() {
            meta.status = CampaignStatus::Completed;
            meta.finished_at_unix_s.get_or_insert_with(now_unix_s);
            dir.write_meta(&meta)?;
            return Ok(meta);
        }
        dir.write_meta(&meta)?;
        let missing: Vec<&(u64, usize, PendingPoint)> = state
            .pending
            .iter()
            .filter(|(i, _, _)| !stored.contains_key(i))
            .collect();
        for window in missing.chunks(WINDOW) {
            if cancel.load(Ordering::SeqCst) {
                meta.status = CampaignStatus::Cancelled;
                dir.write_meta(&meta)?;
                return Ok(meta);
            }
            let rows: Vec<RunRow> = pool.install(|| {
                window
                    .par_iter()
                    .map(|(index, slot, point)| {
                        let stratum = &plan.strata[*slot];
                        let run = campaign.run_rare(
                            *index,
                            &stratum.faults,
                            &stratum.dims,
                            &point.tag.u,
                            point.stream,
                        );
                        let mut row = row_of_plan(campaign, &meta.id, &run, fly);
                        row.rare = Some(point.tag.clone());
                        row
                    })
                    .collect()
            });
            write_part(&dir.next_part_path()?, &rows)?;
            for row in &rows {
                meta.counts.done += 1;
                meta.counts.failed += u64::from(row.margin < 0.0);
                progress.row(row);
                progress.tick(meta.counts.done, meta.counts.failed);
                stored.insert(row.run_index, Recorded::of(row));
            }
            dir.write_meta(&meta)?;
        }
    }
}

fn subset_levels(levels: &[gauntlet_rare::LevelSummary]) -> Vec<LevelReport> {
    levels
        .iter()
        .map(|l| LevelReport {
            level: l.level,
            threshold: l.threshold,
            fraction: l.conditional_probability,
            acceptance: l.acceptance,
            cov: Some(l.cov),
            runs: l.evaluations,
        })
        .collect()
}

fn importance_levels(stages: &[gauntlet_rare::importance::StageSummary]) -> Vec<LevelReport> {
    stages
        .iter()
        .map(|s| LevelReport {
            level: s.stage,
            threshold: s.threshold,
            fraction: s.failures as f64 / s.n.max(1) as f64,
            acceptance: None,
            cov: None,
            runs: s.n,
        })
        .collect()
}

/// The report of the replayed estimators.
pub fn report_of(plan: &RarePlan, state: &RareState) -> anyhow::Result<RareReport> {
    let mut strata = Vec::with_capacity(plan.strata.len());
    let mut estimates = Vec::new();
    for (s, e) in plan.strata.iter().zip(&state.estimators) {
        let mut r = StratumReport {
            stratum: s.index,
            faults: s.faults.to_string(),
            probability: s.probability,
            dim: s.dim(),
            finished: e.done(),
            converged: None,
            p: None,
            cov: None,
            lower95: None,
            upper95: None,
            runs: 0,
            levels: Vec::new(),
            effective_sample_size: None,
            reliable: None,
        };
        // `trusted`: the stated error holds (importance sampling: enough
        // effective samples). A stratum whose error is unknown is not
        // averaged in: it only raises the upper end, by its probability.
        let mut set_estimate =
            |r: &mut StratumReport, est: &Estimate, converged: bool, trusted: bool| {
                r.converged = Some(converged);
                r.p = Some(est.p);
                r.cov = est.cov.is_finite().then_some(est.cov);
                r.lower95 = Some(est.lower95);
                r.upper95 = Some(est.upper95);
                estimates.push(StratumEstimate {
                    probability: s.probability,
                    estimate: *est,
                    informative: converged && trusted && est.p > 0.0,
                });
            };
        match e {
            Estimator::Subset(ss) => {
                r.runs = ss.evaluations() as u64;
                if ss.done() {
                    let res: SubsetResult = ss.result()?;
                    r.levels = subset_levels(&res.levels);
                    set_estimate(&mut r, &res.estimate, res.converged, true);
                } else {
                    r.levels = subset_levels(ss.levels());
                }
            }
            Estimator::Importance(is) => {
                r.runs = is.evaluations() as u64;
                if is.done() {
                    let res: ImportanceResult = is.result()?;
                    r.levels = importance_levels(&res.stages);
                    r.effective_sample_size = Some(res.effective_sample_size);
                    r.reliable = Some(res.reliable);
                    set_estimate(&mut r, &res.estimate, res.converged, res.reliable);
                } else {
                    r.levels = importance_levels(is.stages());
                }
            }
        }
        strata.push(r);
    }
    let finished = state.finished();
    let combined = if finished {
        Some(combine(&estimates, plan.omitted_probability)?)
    } else {
        None
    };
    Ok(RareReport {
        method: plan.method,
        finished,
        p_fail: combined.as_ref().map(|c| c.estimate.p),
        cov: combined
            .as_ref()
            .and_then(|c| c.estimate.cov.is_finite().then_some(c.estimate.cov)),
        lower95: combined.as_ref().map(|c| c.estimate.lower95),
        upper95: combined.as_ref().map(|c| c.estimate.upper95),
        omitted_probability: plan.omitted_probability,
        uninformative_probability: combined.as_ref().map(|c| c.uninformative_probability),
        runs: state.recorded,
        strata,
    })
}

/// The report of the runs stored in `dir` (what `summary`, `compare` and
/// `report` show: it reads the parts, never trusting `campaign.json`'s
/// copy).
pub fn report_from_dir(campaign: &Campaign, dir: &CampaignDir) -> anyhow::Result<RareReport> {
    let stored = stored_runs(dir)?;
    let state = replay(campaign, &stored)?;
    report_of(rare_plan(campaign)?, &state)
}

/// The report of the campaign directory at `root` (spec and scenario read
/// from its campaign.json), as `compare` and `report` open a side.
pub fn report_of_campaign(root: &std::path::Path) -> anyhow::Result<RareReport> {
    let (d, _, campaign) = crate::spec_file::open_campaign(root)?;
    report_from_dir(&campaign, &d)
        .with_context(|| format!("replaying the estimators of {}", root.display()))
}

/// Refuses `what` (a statistic that assumes i.i.d. runs) on a
/// `[rare_event]` campaign, whose runs its estimator draws adaptively.
pub fn refuse_iid(
    spec: &gauntlet_engine::campaign::spec::CampaignSpec,
    id: &str,
    what: &str,
) -> anyhow::Result<()> {
    if let Some(r) = &spec.rare_event {
        bail!(
            "{what} assumes independent, identically distributed runs, and campaign {id} is a \
             [rare_event] campaign ({}): its runs are drawn adaptively towards failure, so their \
             failure fraction is not a failure probability. Its estimate is in `gauntlet campaign \
             summary` (p_fail with its CoV and 95 % interval)",
            r.method.as_str()
        );
    }
    Ok(())
}
