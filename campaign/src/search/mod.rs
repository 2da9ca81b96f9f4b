//! `gauntlet search` (issue #18, item 5): a falsification search over a
//! `[rare_event]` campaign's input space — its fault strata, each with its
//! standard-normal inputs u — for the worst case (lowest margin) and the
//! most likely failures (highest input density among failing points), by
//! CMA-ES (the `cmaes` crate), every flight a Parquet row.
//!
//! **Layout.** The budget is split evenly over the CMA-ES runs, one per
//! goal (`worst`, `likely`; `--mode both` flies both) and stratum of the
//! `[rare_event]` plan, in that order (goal-major), the remainder to the
//! first; what one leaves unused goes to the next. Evenly, not in
//! proportion to P_s: the worst case of a rare fault stratum matters as
//! much as the common one's, and the most-likely objective already weighs
//! the strata by −ln P_s. Each run starts CMA-ES at u = 0 (the nominal
//! inputs) with σ0 = box/3 and its default population 4 + ⌊3 ln d⌋, and
//! restarts it when CMA-ES stops (its own termination criteria, TolX at
//! [`objective::TOL_X`]) until its budget cannot pay for a generation,
//! from a point drawn from N(0, I): the worst-case search with the
//! population doubled (IPOP: Auger & Hansen, CEC 2005), the most-likely
//! search with the same population and its margin bulged around the
//! design points found so far, so that it finds the next one
//! ([`objective`]).
//!
//! **Streams.** The flight's stream seed (turbulence, sensor noise) is an
//! input too, but not one CMA-ES can move: each restart fixes one stream,
//! derived from (seed, goal, stratum, restart), for all its flights, so
//! the objective it sees is a deterministic function of u. A failure found
//! holds for that stream; the importance-sampling estimate the centres seed
//! draws streams afresh.
//!
//! **Determinism.** A generation is flown in parallel on the simulation
//! pool; its runs are then put in a fixed order (by their sampled points)
//! and take the next run indices, `rare_level` = the generation and
//! `rare_chain` = the place in it. A search is therefore a pure function of
//! (spec, seed, budget, mode, box) at any thread count.
//!
//! **Rows.** Each flight is a row of `runs/part-*.parquet`, tagged like a
//! `[rare_event]` run (`rare_stratum`, `rare_u`, `seed` = the stream), so
//! `gauntlet campaign replay DIR --run K` flies any of them again alone.
//! `campaign.json` is the spec's, its `runs` raised to the evaluations when
//! smaller (replay accepts run indices below `runs`), with the report in
//! its `search` field (and in `search.json`).

pub mod centres;
pub mod modes;
pub mod objective;
pub mod report;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use anyhow::{bail, Context};
use cmaes::{CMAESOptions, DVector};
use gauntlet_engine::campaign::rare_event::Stratum;
use gauntlet_engine::campaign::spec::Campaign;

use crate::parquet_io::write_part;
use crate::row::{RareTag, RunRow};
use crate::runner::{row_of_plan, FlyFn, Progress, WINDOW};
use crate::store::{now_unix_s, CampaignDir, CampaignMeta, CampaignStatus};
use modes::{cluster, wind_sector, Evaluated, RunRef};
use objective::Goal;
use report::{GenerationRecord, SearchReport, StratumSearch};

/// `--mode`: which goals the search flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SearchMode {
    /// Lowest margin only.
    Worst,
    /// Most probable failure only.
    Likely,
    /// Both, the budget split between them.
    Both,
}

impl SearchMode {
    /// Its name.
    pub fn as_str(self) -> &'static str {
        match self {
            SearchMode::Worst => "worst",
            SearchMode::Likely => "likely",
            SearchMode::Both => "both",
        }
    }

    fn goals(self) -> &'static [Goal] {
        match self {
            SearchMode::Worst => &[Goal::Worst],
            SearchMode::Likely => &[Goal::Likely],
            SearchMode::Both => &[Goal::Worst, Goal::Likely],
        }
    }
}

/// `--objective`: the quantity searched over.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    /// The `margin` column (negative exactly when a run fails).
    Margin,
}

impl Objective {
    /// Its name.
    pub fn as_str(self) -> &'static str {
        match self {
            Objective::Margin => "margin",
        }
    }
}

/// What to search for, with how many flights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchOptions {
    /// Flights at most.
    pub budget: u64,
    /// The goals.
    pub mode: SearchMode,
    /// The objective's column.
    pub objective: Objective,
    /// Every random number of the search follows from it.
    pub seed: u64,
    /// The box |u_i| ≤ this, in standard-normal units.
    pub box_half_width: f64,
}

impl SearchOptions {
    /// `budget` flights of `mode` with the spec's seed and the default box.
    pub fn new(campaign: &Campaign, budget: u64, mode: SearchMode) -> Self {
        Self {
            budget,
            mode,
            objective: Objective::Margin,
            seed: campaign.spec.seed,
            box_half_width: objective::DEFAULT_BOX,
        }
    }
}

/// One CMA-ES run of the layout: a goal on a stratum with its share.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// What it minimises.
    pub goal: Goal,
    /// The stratum's slot in the plan (= its `rare_stratum`).
    pub slot: usize,
    /// Its share of the budget.
    pub budget: u64,
    /// Its first population.
    pub population: usize,
}

/// The search's layout, or why the options do not fit the spec (each
/// error names its flag or table).
pub fn layout(campaign: &Campaign, options: &SearchOptions) -> anyhow::Result<Vec<Cell>> {
    let Some(plan) = campaign.rare_plan() else {
        bail!(
            "the spec has no [rare_event] table: a search flies its input space (the fault strata and standard-normal inputs that `campaign replay` and importance sampling use), so add one, e.g. [rare_event] method = \"importance_sampling\" n_per_stage = 1000"
        );
    };
    if !(options.box_half_width.is_finite() && options.box_half_width > 0.0) {
        bail!(
            "--box must be a positive number of standard deviations, got {}",
            options.box_half_width
        );
    }
    if options.budget == 0 {
        bail!("--budget must be at least one CMA-ES generation of flights, got 0");
    }
    let goals = options.mode.goals();
    let cells = goals.len() * plan.strata.len();
    let share = options.budget / cells as u64;
    let extra = options.budget % cells as u64;
    let mut out = Vec::with_capacity(cells);
    for (g, goal) in goals.iter().enumerate() {
        for (slot, s) in plan.strata.iter().enumerate() {
            let k = (g * plan.strata.len() + slot) as u64;
            out.push(Cell {
                goal: *goal,
                slot,
                budget: share + u64::from(k < extra),
                population: objective::default_population(s.dim()),
            });
        }
    }
    let need = out.iter().map(|c| c.population).max().unwrap_or(1) as u64;
    if let Some(c) = out.iter().find(|c| c.budget < c.population as u64) {
        let s = &plan.strata[c.slot];
        bail!(
            "--budget {}: the search splits it evenly over {cells} CMA-ES runs ({} goal(s) of --mode {} × {} fault strata), {} flights each, and one CMA-ES generation of stratum {} ({} inputs) is {} flights: give --budget {} or more{}",
            options.budget,
            goals.len(),
            options.mode.as_str(),
            plan.strata.len(),
            c.budget,
            s.index,
            s.dim(),
            c.population,
            need * cells as u64,
            if goals.len() > 1 {
                " (or one goal: --mode worst or --mode likely)"
            } else {
                ""
            }
        );
    }
    Ok(out)
}

/// A flown sample before it has its run index.
struct Flown {
    raw: Vec<f64>,
    u: Vec<f64>,
    row: RunRow,
    wind: String,
}

/// Everything evaluated so far, and the rows not yet in a part.
struct Book<'a> {
    dir: &'a CampaignDir,
    meta: CampaignMeta,
    evaluated: Vec<Evaluated>,
    unwritten: Vec<RunRow>,
    generations: Vec<GenerationRecord>,
    next_run: u64,
}

impl Book<'_> {
    fn flush(&mut self) -> anyhow::Result<()> {
        if !self.unwritten.is_empty() {
            write_part(&self.dir.next_part_path()?, &self.unwritten)?;
            self.unwritten.clear();
            self.dir.write_meta(&self.meta)?;
        }
        Ok(())
    }
}

/// Flies the search into `dir` (created by the caller with
/// [`CampaignMeta::fresh`] of `campaign`), `fly` flying each run (the CLI:
/// [`crate::runner::fly_plan`]), each generation in parallel on `pool`.
/// Stops between generations once `cancel` is set (status `cancelled`, the
/// report of what was flown). Returns the final metadata and the report,
/// also written to `campaign.json` (`search`) and `search.json`.
#[allow(clippy::too_many_arguments)]
pub fn search_on(
    pool: &rayon::ThreadPool,
    dir: &CampaignDir,
    meta: CampaignMeta,
    campaign: &Campaign,
    options: &SearchOptions,
    cancel: &AtomicBool,
    progress: &dyn Progress,
    fly: &FlyFn,
) -> anyhow::Result<(CampaignMeta, SearchReport)> {
    let cells = layout(campaign, options)?;
    let plan = campaign.rare_plan().expect("layout checked it");
    let mut book = Book {
        dir,
        meta,
        evaluated: Vec::new(),
        unwritten: Vec::new(),
        generations: Vec::new(),
        next_run: 0,
    };
    book.meta.status = CampaignStatus::Running;
    book.meta.counts.total = options.budget;
    book.meta.counts.done = 0;
    book.meta.counts.failed = 0;
    dir.write_meta(&book.meta)?;
    let mut carry = 0u64;
    let mut cancelled = false;
    'cells: for cell in &cells {
        let stratum = &plan.strata[cell.slot];
        let mut left = cell.budget + carry;
        let mut restart = 0u32;
        let mut bulges: Vec<objective::Bulge> = Vec::new();
        loop {
            let growth = match cell.goal {
                Goal::Worst => 1usize << restart.min(20),
                Goal::Likely => 1,
            };
            let population = cell
                .population
                .saturating_mul(growth)
                .min(usize::try_from(left).unwrap_or(usize::MAX));
            if population < cell.population {
                break; // the rest goes to the next cell
            }
            let first = book.evaluated.len();
            let spent = fly_restart(
                pool, &mut book, campaign, stratum, cell.goal, restart, population, left, &bulges,
                options, cancel, progress, fly,
            )?;
            left -= spent.flights;
            if cell.goal == Goal::Likely {
                // The restart's most probable failure: the next bulge.
                let found = book.evaluated[first..]
                    .iter()
                    .filter(|e| e.run.margin < 0.0)
                    .min_by(|a, b| a.run.neg_log_density.total_cmp(&b.run.neg_log_density));
                if let Some(e) = found {
                    bulges.push(objective::Bulge::around(&e.run.u));
                }
            }
            if spent.cancelled {
                cancelled = true;
                break 'cells;
            }
            if !spent.converged {
                break; // out of budget inside the restart
            }
            restart += 1;
        }
        carry = left;
    }
    book.flush()?;
    let report = build_report(plan, options, &book, !cancelled);
    let mut meta = book.meta;
    meta.spec.runs = meta.spec.runs.max(book.next_run);
    meta.counts.total = book.next_run;
    meta.search = Some(serde_json::to_value(&report)?);
    meta.status = if cancelled {
        CampaignStatus::Cancelled
    } else {
        CampaignStatus::Completed
    };
    if !cancelled {
        meta.finished_at_unix_s = Some(now_unix_s());
    }
    let json = dir.root().join("search.json");
    crate::atomic::write_bytes(&json, serde_json::to_string_pretty(&report)?.as_bytes())
        .with_context(|| format!("writing {}", json.display()))?;
    dir.write_meta(&meta)?;
    Ok((meta, report))
}

/// What one restart spent.
struct Spent {
    flights: u64,
    /// CMA-ES stopped by its own criteria (a restart may follow).
    converged: bool,
    cancelled: bool,
}

/// One CMA-ES restart: generations of `population` until CMA-ES stops,
/// the budget `left` cannot pay for another, or `cancel`.
#[allow(clippy::too_many_arguments)]
fn fly_restart(
    pool: &rayon::ThreadPool,
    book: &mut Book<'_>,
    campaign: &Campaign,
    stratum: &Stratum,
    goal: Goal,
    restart: u32,
    population: usize,
    left: u64,
    bulges: &[objective::Bulge],
    options: &SearchOptions,
    cancel: &AtomicBool,
    progress: &dyn Progress,
    fly: &FlyFn,
) -> anyhow::Result<Spent> {
    let dim = stratum.dim();
    let b = options.box_half_width;
    let stream = objective::stream_seed(options.seed, goal, stratum.index, restart);
    let id = book.meta.id.clone();
    let flown: Mutex<Vec<Flown>> = Mutex::new(Vec::with_capacity(population));
    let f = |x: &DVector<f64>| -> f64 {
        let raw: Vec<f64> = x.iter().copied().collect();
        let u = objective::clamp(&raw, b);
        // The run index is given once the generation is ordered; the
        // flight does not depend on it (`Campaign::run_rare`).
        let plan = campaign.run_rare(0, &stratum.faults, &stratum.dims, &u, stream);
        let wind = wind_sector(campaign, &plan);
        let row = row_of_plan(campaign, &id, &plan, fly);
        let value = objective::value(goal, row.margin, &raw, &u, stratum.probability, bulges);
        flown
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(Flown { raw, u, row, wind });
        value
    };
    let mut cma = CMAESOptions::new(
        objective::initial_mean(options.seed, goal, stratum.index, restart, dim, b),
        objective::initial_step(b),
    )
    .population_size(population)
    .tol_x(objective::TOL_X)
    .seed(objective::optimiser_seed(
        options.seed,
        goal,
        stratum.index,
        restart,
    ))
    .build(&f)
    .map_err(|e| anyhow::anyhow!("CMA-ES options: {e:?}"))?;
    let mut spent = Spent {
        flights: 0,
        converged: false,
        cancelled: false,
    };
    loop {
        if cancel.load(Ordering::SeqCst) {
            spent.cancelled = true;
            return Ok(spent);
        }
        if left - spent.flights < population as u64 {
            return Ok(spent);
        }
        let stop = pool.install(|| cma.next_parallel());
        let mut batch = std::mem::take(&mut *flown.lock().unwrap_or_else(|e| e.into_inner()));
        // The order CMA-ES sampled them in is not visible from the
        // objective; the order of the points is a function of them alone.
        batch.sort_by(|a, b| {
            a.raw
                .iter()
                .zip(&b.raw)
                .map(|(x, y)| x.total_cmp(y))
                .find(|o| o.is_ne())
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let generation = book.generations.len() as u32;
        book.generations.push(GenerationRecord {
            generation,
            goal: goal.as_str().into(),
            stratum: stratum.index,
            restart,
            population: batch.len(),
            first_run: book.next_run,
            stream,
        });
        for (chain, mut fl) in batch.into_iter().enumerate() {
            let index = book.next_run;
            book.next_run += 1;
            fl.row.run_index = index;
            fl.row.sample_index = index;
            fl.row.rare = Some(RareTag {
                stratum: stratum.index,
                stratum_probability: stratum.probability,
                level: generation,
                chain: chain as u32,
                step: None,
                threshold: None,
                log_weight: None,
                is_final: None,
                u: fl.u.clone(),
            });
            book.meta.counts.done += 1;
            book.meta.counts.failed += u64::from(fl.row.margin < 0.0);
            progress.row(&fl.row);
            progress.tick(book.meta.counts.done, book.meta.counts.failed);
            book.evaluated.push(Evaluated {
                run: RunRef {
                    run_index: index,
                    stratum: stratum.index,
                    margin: fl.row.margin,
                    neg_log_density: objective::neg_log_density(&fl.u, stratum.probability),
                    u: fl.u,
                    seed: fl.row.seed,
                },
                failed_rotors: fl.row.failed_rotors.clone(),
                wind: fl.wind,
            });
            book.unwritten.push(fl.row);
            spent.flights += 1;
        }
        if book.unwritten.len() >= WINDOW {
            book.flush()?;
        }
        if stop.is_some() {
            spent.converged = true;
            return Ok(spent);
        }
    }
}

/// The report of everything evaluated.
fn build_report(
    plan: &gauntlet_engine::campaign::rare_event::RarePlan,
    options: &SearchOptions,
    book: &Book<'_>,
    finished: bool,
) -> SearchReport {
    let lowest = |runs: &mut dyn Iterator<Item = &Evaluated>| {
        runs.fold(None, |best: Option<&RunRef>, e| match best {
            Some(b) if b.margin <= e.run.margin => Some(b),
            _ => Some(&e.run),
        })
        .cloned()
    };
    let likeliest = |runs: &mut dyn Iterator<Item = &Evaluated>| {
        runs.filter(|e| e.run.margin < 0.0)
            .fold(None, |best: Option<&RunRef>, e| match best {
                Some(b) if b.neg_log_density <= e.run.neg_log_density => Some(b),
                _ => Some(&e.run),
            })
            .cloned()
    };
    let strata = plan
        .strata
        .iter()
        .map(|s| {
            let of = || {
                book.evaluated
                    .iter()
                    .filter(move |e| e.run.stratum == s.index)
            };
            StratumSearch {
                stratum: s.index,
                faults: s.faults.to_string(),
                probability: s.probability,
                dim: s.dim(),
                evaluations: of().count() as u64,
                failures: of().filter(|e| e.run.margin < 0.0).count() as u64,
                worst: lowest(&mut of()),
                most_likely: likeliest(&mut of()),
            }
        })
        .collect();
    SearchReport {
        objective: options.objective.as_str().into(),
        mode: options.mode.as_str().into(),
        seed: options.seed,
        budget: options.budget,
        evaluations: book.evaluated.len() as u64,
        failures: book.evaluated.iter().filter(|e| e.run.margin < 0.0).count() as u64,
        finished,
        box_half_width: options.box_half_width,
        penalty: objective::PENALTY,
        worst: lowest(&mut book.evaluated.iter()),
        most_likely: likeliest(&mut book.evaluated.iter()),
        strata,
        modes: cluster(&book.evaluated),
        generations: book.generations.clone(),
    }
}
