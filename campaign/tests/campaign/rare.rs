//! `[rare_event]` campaigns through the campaign driver (issue #18, item 6):
//! analytic limit states with exact answers, flown as campaign runs by a
//! stand-in flight that evaluates a formula of the run's sampled
//! parameters. Everything but the flight itself is the real path: the
//! spec, the strata, Φ and the dispersions' inverse CDFs, the estimators,
//! the part files, resume and replay.
//!
//! Each estimate must hold the exact value in its interval widened to 99 %
//! (the same log-normal interval with z = 2.576): a fixed-seed test of a
//! 95 % interval fails for one seed in twenty by design. How often the 95 %
//! interval covers, over hundreds of repetitions, is what `gauntlet-rare`'s
//! `cov_check` measures (rare/README.md).

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use gauntlet_campaign::flight::stored_plan;
use gauntlet_campaign::parquet_io::read_part;
use gauntlet_campaign::pool::sim_pool;
use gauntlet_campaign::rare_run::{report_from_dir, Recorded};
use gauntlet_campaign::row::RunRow;
use gauntlet_campaign::runner::{run_missing_on, FlushPolicy, FlyFn, Progress};
use gauntlet_campaign::spec_file::{parse_spec, resolve, SpecFormat};
use gauntlet_campaign::store::{CampaignDir, CampaignMeta, CampaignStatus};
use gauntlet_engine::campaign::spec::{Campaign, RunPlan};
use gauntlet_engine::control::report::FlightReport;

use super::support::scenarios;

struct Quiet;
impl Progress for Quiet {
    fn tick(&self, _: u64, _: u64) {}
}

/// Two standard-normal inputs x1, x2 (dispersions whose range allows any
/// value, truncated at ±12, which moves nothing at these probabilities);
/// the margin is −max_cross_track_m, which the stand-in flight sets to g.
fn spec(runs: u64, rare: &str, extra: &str) -> String {
    format!(
        "name = \"formula\"\nseed = 11\nruns = {runs}\nscenario = \"paper/s3\"\n\
         [dispersions]\n\
         gust_north_amplitude_m_s = {{ dist = \"truncated_normal\", mean = 0.0, std = 1.0, low = -12.0, high = 12.0 }}\n\
         gust_east_amplitude_m_s = {{ dist = \"truncated_normal\", mean = 0.0, std = 1.0, low = -12.0, high = 12.0 }}\n\
         [margin]\nmetric = \"max_cross_track_m\"\nbelow = 0.0\n\
         [rare_event]\nturbulence_block_s = 0.0\n{rare}\n{extra}"
    )
}

const SS: &str = "method = \"subset_simulation\"\nn_per_level = 1000\np0 = 0.1";
const IS: &str = "method = \"importance_sampling\"\nn_per_stage = 1000";

/// The run's inputs (x1, x2), the fault count and the stream seed.
fn inputs(plan: &RunPlan) -> (f64, f64, usize, u64) {
    let get = |name: &str| {
        plan.parameters
            .iter()
            .find(|p| p.0 == name)
            .map(|p| p.1)
            .expect("dispersed")
    };
    (
        get("gust_north_amplitude_m_s"),
        get("gust_east_amplitude_m_s"),
        plan.faults.count(),
        plan.seed,
    )
}

/// The linear limit state g = β − (x1 + x2)/√2, p = Φ(−β).
fn linear(beta: f64) -> impl Fn(&RunPlan) -> f64 + Sync {
    move |p| {
        let (x1, x2, _, _) = inputs(p);
        beta - (x1 + x2) / 2f64.sqrt()
    }
}

/// A stand-in flight whose margin is `g(plan)`.
fn formula(
    g: impl Fn(&RunPlan) -> f64 + Sync,
) -> impl Fn(&RunPlan) -> Result<FlightReport, String> + Sync {
    move |plan| {
        let mut r = FlightReport::example();
        r.max_cross_track_m = -g(plan);
        Ok(r)
    }
}

fn resolved(text: &str) -> Campaign {
    resolve(parse_spec(text, SpecFormat::Toml).unwrap(), &scenarios())
        .unwrap()
        .campaign
}

/// Flies `text` into `<dir>/<name>` on `threads` threads; cancels once
/// `cancel_after` runs have started (if given).
fn fly_into(
    text: &str,
    dir: &Path,
    name: &str,
    threads: usize,
    fly: &FlyFn,
    cancel: &AtomicBool,
) -> (CampaignDir, CampaignMeta) {
    let campaign = resolved(text);
    let root = dir.join(name);
    let (d, meta) = match CampaignDir::open(&root) {
        Ok(x) => x,
        Err(_) => {
            let meta = CampaignMeta::fresh(
                name.into(),
                &campaign,
                "paper/s3".into(),
                CampaignStatus::Running,
            );
            (CampaignDir::create(&root, &meta).unwrap(), meta)
        }
    };
    let pool = sim_pool(threads, 0).unwrap();
    let meta = run_missing_on(
        &pool,
        &d,
        meta,
        &campaign,
        cancel,
        &Quiet,
        fly,
        FlushPolicy::default(),
    )
    .unwrap();
    (d, meta)
}

fn rows_of(d: &CampaignDir) -> Vec<RunRow> {
    let mut rows: Vec<RunRow> = d
        .parts()
        .unwrap()
        .iter()
        .flat_map(|p| read_part(p).unwrap())
        .collect();
    rows.sort_by_key(|r| r.run_index);
    rows
}

/// p̂, its CoV and its log-normal interval at 99 %: [p̂/k, p̂·k] with
/// k = exp(2.576·√ln(1 + δ²)). Checked to agree with the report's 95 %
/// interval (z = 1.96) first.
fn estimate(meta: &CampaignMeta) -> (f64, f64, f64, f64) {
    let r = meta.rare.as_ref().expect("a rare-event record");
    assert!(r.finished, "{r:?}");
    let (p, cov) = (r.p_fail.unwrap(), r.cov.unwrap());
    let sigma = (1.0 + cov * cov).ln().sqrt();
    let upper95 = p * (1.959_964 * sigma).exp();
    if r.uninformative_probability == Some(0.0) && r.omitted_probability == 0.0 {
        assert!((r.upper95.unwrap() / upper95 - 1.0).abs() < 1e-5, "{r:?}");
        assert!(
            (r.lower95.unwrap() * upper95 / (p * p) - 1.0).abs() < 1e-5,
            "{r:?}"
        );
    }
    let k = (2.575_829 * sigma).exp();
    (p, cov, p / k, p * k)
}

/// Φ(−β) by the complementary error function (statrs), independent of
/// the estimators' code.
fn tail(beta: f64) -> f64 {
    0.5 * statrs::function::erf::erfc(beta / std::f64::consts::SQRT_2)
}

#[test]
fn subset_simulation_finds_a_linear_1e_minus_5_within_its_interval() {
    let tmp = tempfile::tempdir().unwrap();
    let beta = 4.2649;
    let g = formula(linear(beta));
    let (d, meta) = fly_into(
        &spec(20_000, SS, ""),
        tmp.path(),
        "lin",
        2,
        &g,
        &AtomicBool::new(false),
    );
    assert_eq!(meta.status, CampaignStatus::Completed);
    let (p, cov, lo, hi) = estimate(&meta);
    let exact = tail(beta);
    assert!((exact / 1.0e-5 - 1.0).abs() < 1e-4);
    assert!(
        lo <= exact && exact <= hi,
        "p̂ {p:.3e} [{lo:.3e}, {hi:.3e}] misses {exact:.3e}"
    );
    assert!(cov > 0.05 && cov < 0.6, "CoV {cov}");
    // The parts hold exactly the runs the estimator recorded, each once,
    // and recomputing from them gives campaign.json's numbers.
    let rows = rows_of(&d);
    assert_eq!(rows.len() as u64, meta.rare.as_ref().unwrap().runs);
    assert!(rows.iter().zip(0..).all(|(r, i)| r.run_index == i));
    assert_eq!(
        &report_from_dir(&resolved(&spec(20_000, SS, "")), &d).unwrap(),
        meta.rare.as_ref().unwrap()
    );
    // Levels: 0 then chains conditioned on decreasing thresholds.
    let levels: Vec<u32> = rows
        .iter()
        .map(|r| r.rare.as_ref().unwrap().level)
        .collect();
    assert_eq!(levels[..1000], [0; 1000]);
    assert!(levels.windows(2).all(|w| w[0] <= w[1]));
    assert!(
        *levels.last().unwrap() >= 3,
        "{p} needs ≥ 4 levels at p0 = 0.1"
    );
}

#[test]
fn importance_sampling_finds_the_same_1e_minus_5_within_its_interval() {
    let tmp = tempfile::tempdir().unwrap();
    let beta = 4.2649;
    let g = formula(linear(beta));
    let (d, meta) = fly_into(
        &spec(10_000, IS, ""),
        tmp.path(),
        "is",
        2,
        &g,
        &AtomicBool::new(false),
    );
    let (p, _, lo, hi) = estimate(&meta);
    let exact = tail(beta);
    assert!(
        lo <= exact && exact <= hi,
        "p̂ {p:.3e} [{lo:.3e}, {hi:.3e}] misses {exact:.3e}"
    );
    // An outside script's recomputation: the mean over the final stage of
    // 1(margin < 0)·exp(rare_log_weight).
    let fin: Vec<RunRow> = rows_of(&d)
        .into_iter()
        .filter(|r| r.rare.as_ref().unwrap().is_final == Some(true))
        .collect();
    let sum: f64 = fin
        .iter()
        .filter(|r| r.margin < 0.0)
        .map(|r| r.rare.as_ref().unwrap().log_weight.unwrap().exp())
        .sum();
    let recomputed = sum / fin.len() as f64;
    assert!((recomputed / p - 1.0).abs() < 1e-12, "{recomputed} vs {p}");
}

#[test]
fn a_series_system_and_a_union_of_two_regions_are_found_whole() {
    // The four-branch series system (Au & Beck 2001; Schueremans & Van
    // Gemert 2005): p = 2.222795e-3 (k = 7).
    let tmp = tempfile::tempdir().unwrap();
    let four = formula(|p| {
        let (a, b, _, _) = inputs(p);
        let s = 2f64.sqrt();
        let d = (a - b) * (a - b) / 10.0;
        (3.0 + d - (a + b) / s)
            .min(3.0 + d + (a + b) / s)
            .min(a - b + 7.0 / s)
            .min(b - a + 7.0 / s)
    });
    let (_, meta) = fly_into(
        &spec(20_000, SS, ""),
        tmp.path(),
        "four",
        2,
        &four,
        &AtomicBool::new(false),
    );
    let (p, _, lo, hi) = estimate(&meta);
    assert!(
        lo <= 2.222_795e-3 && 2.222_795e-3 <= hi,
        "{p:.4e} [{lo:.4e}, {hi:.4e}]"
    );
    // Two disjoint regions |x1| > 3.5: p = 2Φ(−3.5). An estimator that
    // only followed one mode would find half of it.
    let union = formula(|p| {
        let (a, _, _, _) = inputs(p);
        3.5 - a.abs()
    });
    let (d, meta) = fly_into(
        &spec(20_000, SS, ""),
        tmp.path(),
        "union",
        2,
        &union,
        &AtomicBool::new(false),
    );
    let (p, _, lo, hi) = estimate(&meta);
    let exact = 2.0 * tail(3.5);
    assert!(
        lo <= exact && exact <= hi,
        "{p:.4e} [{lo:.4e}, {hi:.4e}] vs {exact:.4e}"
    );
    // Both regions hold failing runs.
    let rows = rows_of(&d);
    let failing = |sign: f64| {
        rows.iter()
            .filter(|r| r.margin < 0.0 && r.parameters[0].1 * sign > 0.0)
            .count()
    };
    assert!(
        failing(1.0) > 20 && failing(-1.0) > 20,
        "{} / {}",
        failing(1.0),
        failing(-1.0)
    );
}

#[test]
fn fault_strata_combine_by_their_probabilities_and_streams_count() {
    // One rotor fails with probability 0.01. Without a fault the flight
    // fails when x1 > 4; with one, when (x1 + z)/√2 > 3, z being a
    // standard normal drawn from the run's stream seed (what turbulence
    // is to a real flight). Exact: 0.99 Φ(−4) + 0.01 Φ(−3).
    let tmp = tempfile::tempdir().unwrap();
    let g = formula(|p| {
        let (x1, _, faults, seed) = inputs(p);
        if faults == 0 {
            4.0 - x1
        } else {
            let unit = ((seed >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
            let z = -statrs::function::erf::erfc_inv(2.0 * unit) * std::f64::consts::SQRT_2;
            3.0 - (x1 + z) / 2f64.sqrt()
        }
    });
    let faults =
        "[faults]\ncount = { dist = \"choice\", values = [0, 1], weights = [0.99, 0.01] }\n\
                  onset_s = { dist = \"fixed\", value = 10.0 }\n";
    let text = spec(20_000, SS, faults);
    let (_, meta) = fly_into(&text, tmp.path(), "strata", 2, &g, &AtomicBool::new(false));
    let r = meta.rare.as_ref().unwrap();
    assert_eq!(r.strata.len(), 2);
    assert_eq!(
        (r.strata[0].probability, r.strata[1].probability),
        (0.99, 0.01)
    );
    let exact = 0.99 * tail(4.0) + 0.01 * tail(3.0);
    let (p, _, lo, hi) = estimate(&meta);
    assert!(
        lo <= exact && exact <= hi,
        "{p:.4e} [{lo:.4e}, {hi:.4e}] vs {exact:.4e}"
    );
    // Each stratum on its own, too.
    let s1 = &r.strata[1];
    let (l1, h1) = (s1.lower95.unwrap(), s1.upper95.unwrap());
    assert!(l1 <= tail(3.0) && tail(3.0) <= h1, "{s1:?}");
}

#[test]
fn a_killed_campaign_resumes_to_the_same_bits_at_any_thread_count() {
    let tmp = tempfile::tempdir().unwrap();
    let text = spec(20_000, SS, "");
    let whole = formula(linear(3.7));
    let (one, meta_one) = fly_into(&text, tmp.path(), "one", 1, &whole, &AtomicBool::new(false));
    // Two threads, cancelled after 1700 runs (inside level 1's rounds),
    // then resumed: a stop between two windows, as kill -9 leaves it
    // (whatever a window had not written is flown again).
    static CANCEL: AtomicBool = AtomicBool::new(false);
    static STARTED: AtomicU64 = AtomicU64::new(0);
    let flight = formula(linear(3.7));
    let stopping = move |p: &RunPlan| {
        if STARTED.fetch_add(1, Ordering::SeqCst) >= 1700 {
            CANCEL.store(true, Ordering::SeqCst);
        }
        flight(p)
    };
    let (_, cut) = fly_into(&text, tmp.path(), "two", 2, &stopping, &CANCEL);
    assert_eq!(cut.status, CampaignStatus::Cancelled);
    assert!(cut.counts.done < meta_one.counts.done);
    let (two, meta_two) = fly_into(&text, tmp.path(), "two", 2, &whole, &AtomicBool::new(false));
    assert_eq!(meta_two.status, CampaignStatus::Completed);
    assert_eq!(meta_one.rare, meta_two.rare);
    let strip = |mut r: RunRow| {
        r.wall_time_ms = 0.0;
        r.campaign_id.clear();
        r
    };
    let a: Vec<RunRow> = rows_of(&one).into_iter().map(strip).collect();
    let b: Vec<RunRow> = rows_of(&two).into_iter().map(strip).collect();
    assert_eq!(a.len(), b.len());
    assert!(
        a == b,
        "rows differ between 1 thread and 2 threads + resume"
    );
    // A row replays alone: its plan from the row is the plan it flew.
    let campaign = resolved(&text);
    let row = &b[1500];
    let plan = stored_plan(&campaign, &two, row.run_index).unwrap();
    assert_eq!(plan.seed, row.seed);
    assert_eq!(
        plan.parameters
            .iter()
            .map(|p| p.1.to_bits())
            .collect::<Vec<_>>(),
        row.parameters
            .iter()
            .map(|p| p.1.to_bits())
            .collect::<Vec<_>>()
    );
    // And the parts of another spec are refused, not mixed in.
    let other = resolved(&spec(
        20_000,
        "method = \"subset_simulation\"\nn_per_level = 500\np0 = 0.1",
        "",
    ));
    let stored: BTreeMap<u64, Recorded> =
        b.iter().map(|r| (r.run_index, Recorded::of(r))).collect();
    let err = gauntlet_campaign::rare_run::replay(&other, &stored).unwrap_err();
    assert!(err.to_string().contains("another spec"), "{err}");
}
