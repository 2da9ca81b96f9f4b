//! `gauntlet search` through the campaign library (issue #18, item 5), on
//! analytic limit states with known answers: a stand-in flight sets
//! `max_cross_track_m = −g(x)` and `[margin] metric = "max_cross_track_m",
//! below = 0` makes the margin g. Everything else is the real path: the
//! spec, its strata, Φ and the dispersions' inverse CDFs, CMA-ES, the
//! part files, replay from the rows, and the centres handed to importance
//! sampling.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use gauntlet_campaign::flight::stored_plan;
use gauntlet_campaign::parquet_io::read_part;
use gauntlet_campaign::pool::sim_pool;
use gauntlet_campaign::row::RunRow;
use gauntlet_campaign::runner::{run_missing_on, FlushPolicy, FlyFn, Progress};
use gauntlet_campaign::search::centres::centres_toml;
use gauntlet_campaign::search::report::SearchReport;
use gauntlet_campaign::search::{layout, search_on, SearchMode, SearchOptions};
use gauntlet_campaign::spec_file::{open_campaign, parse_spec, resolve, SpecFormat};
use gauntlet_campaign::store::{CampaignDir, CampaignMeta, CampaignStatus};
use gauntlet_engine::campaign::spec::{Campaign, RunPlan};
use gauntlet_engine::control::report::FlightReport;

use super::support::scenarios;

struct Quiet;
impl Progress for Quiet {
    fn tick(&self, _: u64, _: u64) {}
}

/// x1 = the north gust amplitude (a standard normal, truncated at ±12,
/// which moves nothing inside the search's box of ±5) and a second input:
/// the east gust (another horizontal wind) or the mass (not a wind).
fn spec(second: &str, extra: &str) -> String {
    let second = match second {
        "east" => "gust_east_amplitude_m_s = { dist = \"truncated_normal\", mean = 0.0, std = 1.0, low = -12.0, high = 12.0 }",
        "mass" => "mass_scale = { dist = \"truncated_normal\", mean = 1.0, std = 0.05, low = 0.4, high = 1.6 }",
        other => panic!("{other}"),
    };
    format!(
        "name = \"formula\"\nseed = 5\nruns = 3000\nscenario = \"paper/s3\"\n\
         [dispersions]\n\
         gust_north_amplitude_m_s = {{ dist = \"truncated_normal\", mean = 0.0, std = 1.0, low = -12.0, high = 12.0 }}\n\
         {second}\n\
         [margin]\nmetric = \"max_cross_track_m\"\nbelow = 0.0\n\
         {extra}"
    )
}

// The formulas read two dispersions only: no turbulence inputs.
const IS: &str =
    "[rare_event]\nmethod = \"importance_sampling\"\nn_per_stage = 500\nturbulence_block_s = 0.0\n";

fn resolved(text: &str) -> Campaign {
    resolve(parse_spec(text, SpecFormat::Toml).unwrap(), &scenarios())
        .unwrap()
        .campaign
}

/// The run's two inputs in standard-normal units, its failed rotors.
fn inputs(plan: &RunPlan) -> (f64, f64, Vec<usize>) {
    let get = |name: &str| plan.parameters.iter().find(|p| p.0 == name).map(|p| p.1);
    let x1 = get("gust_north_amplitude_m_s").expect("dispersed");
    let x2 = get("gust_east_amplitude_m_s")
        .or_else(|| get("mass_scale").map(|m| (m - 1.0) / 0.05))
        .expect("dispersed");
    (x1, x2, plan.faults.failed_rotors())
}

/// A stand-in flight whose margin is `g(x1, x2, failed rotors)`.
fn formula(
    g: impl Fn(f64, f64, &[usize]) -> f64 + Sync,
) -> impl Fn(&RunPlan) -> Result<FlightReport, String> + Sync {
    move |plan| {
        let (x1, x2, rotors) = inputs(plan);
        let mut r = FlightReport::example();
        r.max_cross_track_m = -g(x1, x2, &rotors);
        Ok(r)
    }
}

/// Searches `text` into `<dir>/<name>` on `threads` threads.
fn search(
    text: &str,
    dir: &Path,
    name: &str,
    threads: usize,
    budget: u64,
    mode: SearchMode,
    fly: &FlyFn,
) -> (CampaignDir, CampaignMeta, SearchReport) {
    let campaign = resolved(text);
    let meta = CampaignMeta::fresh(
        name.into(),
        &campaign,
        "paper/s3".into(),
        CampaignStatus::Running,
    );
    let d = CampaignDir::create(&dir.join(name), &meta).unwrap();
    let options = SearchOptions::new(&campaign, budget, mode);
    let (meta, report) = search_on(
        &sim_pool(threads, 0).unwrap(),
        &d,
        meta,
        &campaign,
        &options,
        &AtomicBool::new(false),
        &Quiet,
        fly,
    )
    .unwrap();
    (d, meta, report)
}

/// The rows by run index, wall time zeroed (the one column that is not
/// reproducible).
fn rows_of(d: &CampaignDir) -> Vec<RunRow> {
    let mut rows: Vec<RunRow> = d
        .parts()
        .unwrap()
        .iter()
        .flat_map(|p| read_part(p).unwrap())
        .map(|mut r| {
            r.wall_time_ms = 0.0;
            r
        })
        .collect();
    rows.sort_by_key(|r| r.run_index);
    rows
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// Φ(−β) by statrs' erfc, independent of the code under test.
fn tail(beta: f64) -> f64 {
    0.5 * statrs::function::erf::erfc(beta / std::f64::consts::SQRT_2)
}

const BETA: f64 = 4.2649; // Φ(−β) = 1.0e-5

fn linear() -> impl Fn(&RunPlan) -> Result<FlightReport, String> + Sync {
    formula(|x1, x2, _| BETA - (x1 + x2) / std::f64::consts::SQRT_2)
}

#[test]
fn a_linear_limit_state_gives_its_design_point_and_its_worst_corner_at_any_thread_count() {
    let tmp = tempfile::tempdir().unwrap();
    let text = spec("east", IS);
    let g = linear();
    let (d, meta, r) = search(&text, tmp.path(), "two", 2, 1200, SearchMode::Both, &g);
    assert_eq!(meta.status, CampaignStatus::Completed);
    assert!(
        r.finished && r.evaluations <= 1200 && r.evaluations > 1100,
        "{}",
        r.evaluations
    );
    // The most probable failure of g = β − (x1 + x2)/√2 is the point of the
    // hyperplane nearest the origin, u* = (β/√2, β/√2).
    let star = [BETA / 2f64.sqrt(); 2];
    let likely = r.most_likely.as_ref().expect("failures found");
    assert!(likely.margin < 0.0);
    assert!(
        distance(&likely.u, &star) < 0.05,
        "most likely failure at {:?}, design point {star:?}",
        likely.u
    );
    // −ln density: ½β² (one stratum, P = 1).
    assert!((likely.neg_log_density - 0.5 * BETA * BETA).abs() < 0.2);
    // The lowest margin in the box |u| ≤ 5 is at its corner (5, 5).
    let worst = r.worst.as_ref().unwrap();
    let corner = BETA - 10.0 / 2f64.sqrt();
    assert!(
        (worst.margin - corner).abs() < 1e-3,
        "worst margin {} at {:?}, corner's {corner}",
        worst.margin,
        worst.u
    );
    assert!(distance(&worst.u, &[5.0, 5.0]) < 1e-2, "{:?}", worst.u);
    // Every flight is one row, indices 0..n, tagged with its generation
    // and place in it, and the generations table accounts for every run.
    let rows = rows_of(&d);
    assert_eq!(rows.len() as u64, r.evaluations);
    assert!(rows.iter().zip(0..).all(|(row, i)| row.run_index == i));
    assert_eq!(
        r.generations
            .iter()
            .map(|g| g.population as u64)
            .sum::<u64>(),
        r.evaluations
    );
    for g in &r.generations {
        for (k, row) in rows[g.first_run as usize..][..g.population]
            .iter()
            .enumerate()
        {
            let tag = row.rare.as_ref().unwrap();
            assert_eq!((tag.level, tag.chain as usize), (g.generation, k));
            assert_eq!(row.seed, g.stream);
            assert!(tag.u.iter().all(|x| x.abs() <= 5.0));
        }
    }
    let goals: Vec<&str> = r.generations.iter().map(|g| g.goal.as_str()).collect();
    assert!(goals.contains(&"worst") && goals.contains(&"likely"));
    // Both goals restarted (CMA-ES converges long before 600 flights).
    for goal in ["worst", "likely"] {
        assert!(r
            .generations
            .iter()
            .any(|g| g.goal == goal && g.restart > 0));
    }
    // The report is in campaign.json and search.json.
    let (_, stored) = CampaignDir::open(d.root()).unwrap();
    let back: SearchReport = serde_json::from_value(stored.search.unwrap()).unwrap();
    assert_eq!(back, r);
    let file: SearchReport =
        serde_json::from_str(&std::fs::read_to_string(d.root().join("search.json")).unwrap())
            .unwrap();
    assert_eq!(file, r);
    // Replay from the directory alone: the worst run's plan from its row.
    let (dir, _, campaign) = open_campaign(d.root()).unwrap();
    for k in [worst.run_index, likely.run_index, 0] {
        let plan = stored_plan(&campaign, &dir, k).unwrap();
        let row = &rows[k as usize];
        assert_eq!(plan.seed, row.seed);
        let again = g(&plan).unwrap();
        assert_eq!(
            again.max_cross_track_m.to_bits(),
            row.report.as_ref().unwrap().max_cross_track_m.to_bits()
        );
    }
    // The same search on one thread: the same rows, bit for bit.
    let (d1, _, r1) = search(&text, tmp.path(), "one", 1, 1200, SearchMode::Both, &g);
    assert_eq!(r1, r);
    let (a, b) = (rows_of(&d1), rows);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        let mut x = x.clone();
        x.campaign_id = y.campaign_id.clone();
        assert_eq!(&x, y);
    }
}

#[test]
fn two_failure_regions_are_two_modes_each_with_its_most_likely_point() {
    let tmp = tempfile::tempdir().unwrap();
    // g = 3.5 − |x1|: fails for a north gust beyond ±3.5 σ, whatever the
    // mass. The only wind input is the north gust, so the modes are "from
    // S" (x1 > 0: blowing north) and "from N".
    let g = formula(|x1, _, _| 3.5 - x1.abs());
    let (_, _, r) = search(
        &spec("mass", IS),
        tmp.path(),
        "pair",
        2,
        4000,
        SearchMode::Both,
        &g,
    );
    // The north gust's sign decides the sector (S3's own east gust adds
    // to it), and S3's own faults are every run's failed rotors.
    assert_eq!(r.modes.len(), 2, "{:#?}", r.modes);
    assert_ne!(r.modes[0].wind_sector, r.modes[1].wind_sector);
    assert_eq!(r.modes[0].failed_rotors, r.modes[1].failed_rotors);
    let mut modes = r.modes.clone();
    // u = (mass, north gust), in the table's order.
    modes.sort_by(|a, b| a.most_likely.u[1].total_cmp(&b.most_likely.u[1]));
    for (m, sign) in modes.iter().zip([-1.0, 1.0]) {
        // The design points are (0, ±3.5); the mass does not matter to g,
        // only to the density, so CMA-ES finds it the less exactly.
        let u = &m.most_likely.u;
        assert!(
            (u[1] - sign * 3.5).abs() < 0.05 && u[0].abs() < 0.3,
            "mode {}: most likely {u:?}",
            m.wind_sector,
        );
        assert!(m.count > 0 && m.lowest_margin < 0.0);
    }
    // The box's edge in x1 gives the lowest margin, 3.5 − 5.
    let worst = r.worst.as_ref().unwrap();
    assert!((worst.margin + 1.5).abs() < 1e-2, "{worst:?}");
    assert_eq!(r.modes.iter().map(|m| m.count).sum::<u64>(), r.failures);
}

#[test]
fn centres_from_the_search_give_importance_sampling_an_unbiased_estimate() {
    let tmp = tempfile::tempdir().unwrap();
    let g = linear();
    let (_, _, r) = search(
        &spec("east", IS),
        tmp.path(),
        "s",
        2,
        300,
        SearchMode::Likely,
        &g,
    );
    let fragment = centres_toml(&r, &resolved(&spec("east", IS)).spec).unwrap();
    let table: toml::Table = toml::from_str(&fragment).expect("the fragment is TOML");
    let centres = table["rare_event"]["centres"].as_array().unwrap();
    assert_eq!(centres.len(), r.modes.len());
    assert_eq!(table["rare_event"]["n_per_stage"].as_integer(), Some(500));
    // Pasted into the spec in place of its [rare_event] table.
    let budget = 3000;
    let text = spec("east", &fragment);
    let campaign = resolved(&text);
    let meta = CampaignMeta::fresh(
        "is".into(),
        &campaign,
        "paper/s3".into(),
        CampaignStatus::Running,
    );
    let d = CampaignDir::create(&tmp.path().join("is"), &meta).unwrap();
    let meta = run_missing_on(
        &sim_pool(2, 0).unwrap(),
        &d,
        meta,
        &campaign,
        &AtomicBool::new(false),
        &Quiet,
        &g,
        FlushPolicy::default(),
    )
    .unwrap();
    let rare = meta.rare.as_ref().unwrap();
    assert!(rare.finished);
    assert!(rare.runs <= budget, "{} runs", rare.runs);
    // The 99 % log-normal interval from p̂ and its CoV holds the exact p.
    let (p, cov) = (rare.p_fail.unwrap(), rare.cov.unwrap());
    let k = (2.575_829 * (1.0 + cov * cov).ln().sqrt()).exp();
    let exact = tail(BETA);
    assert!(
        p / k <= exact && exact <= p * k,
        "p̂ {p:.3e} (CoV {cov:.3}) misses {exact:.3e}"
    );
    // Centred on the design point, the mixture needs no cross-entropy
    // stage beyond the first, and its estimate is precise.
    assert!(cov < 0.1, "CoV {cov}");
}

#[test]
fn several_strata_split_the_budget_and_the_centres_name_the_stratum() {
    let tmp = tempfile::tempdir().unwrap();
    // Rotor 1 failed: never fails in the box; rotor 2: fails for x1 > 2.5.
    let g = formula(|x1, _, rotors| if rotors == [2] { 2.5 - x1 } else { 10.0 - x1 });
    let text = spec(
        "mass",
        &format!(
            "{IS}[faults]\nwhich = {{ sets = [[1], [2]] }}\nonset_s = {{ dist = \"fixed\", value = 10.0 }}\n"
        ),
    );
    let (d, _, r) = search(&text, tmp.path(), "strata", 2, 400, SearchMode::Both, &g);
    assert_eq!(r.strata.len(), 2);
    assert!(
        r.evaluations <= 400 && r.evaluations > 370,
        "{}",
        r.evaluations
    );
    for s in &r.strata {
        // 100 flights per (goal, stratum); what one leaves goes to the next.
        assert!(s.evaluations > 150 && s.evaluations < 250, "{s:?}");
    }
    let failing = r
        .strata
        .iter()
        .find(|s| s.faults == "rotors 2 failed")
        .expect("a stratum of rotor 2");
    let safe = r
        .strata
        .iter()
        .find(|s| s.faults == "rotors 1 failed")
        .unwrap();
    assert_eq!(safe.failures, 0);
    assert!(failing.failures > 0);
    assert!(r
        .modes
        .iter()
        .all(|m| m.stratum == failing.stratum && m.failed_rotors == [2]));
    // Each row flew its stratum's rotor, numbered as the [rare_event] plan
    // numbers its strata.
    let plan = resolved(&text);
    let plan = plan.rare_plan().unwrap();
    for row in rows_of(&d) {
        let s = row.rare.as_ref().unwrap().stratum as usize;
        let gauntlet_engine::campaign::rare_event::StratumFaults::Rotors(set) =
            &plan.strata[s].faults
        else {
            panic!("sets are rotor strata")
        };
        assert_eq!(
            row.failed_rotors,
            set.iter().map(|&x| x as u32).collect::<Vec<_>>()
        );
    }
    let fragment = centres_toml(&r, &resolved(&text).spec).unwrap();
    assert!(fragment.contains("2 fault strata"), "{fragment}");
    assert!(
        fragment.contains(&format!("stratum {}", failing.stratum)),
        "{fragment}"
    );
    let table: toml::Table = toml::from_str(&fragment).unwrap();
    assert_eq!(table["rare_event"]["family"].as_str(), Some("mixture"));
}

#[test]
fn bad_options_are_refused_naming_their_flag_or_table() {
    let mut no_rare = resolved(&spec("east", ""));
    let e = layout(
        &no_rare,
        &SearchOptions::new(&no_rare, 100, SearchMode::Both),
    )
    .unwrap_err();
    assert!(e.to_string().contains("[rare_event]"), "{e}");
    no_rare = resolved(&spec("east", IS));
    let e = layout(&no_rare, &SearchOptions::new(&no_rare, 0, SearchMode::Both)).unwrap_err();
    assert!(e.to_string().contains("--budget"), "{e}");
    // Two goals of one stratum of 2 inputs: 6 flights per generation each.
    let e = layout(
        &no_rare,
        &SearchOptions::new(&no_rare, 11, SearchMode::Both),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("--budget 11") && e.to_string().contains("give --budget 12"),
        "{e}"
    );
    assert!(layout(
        &no_rare,
        &SearchOptions::new(&no_rare, 12, SearchMode::Both)
    )
    .is_ok());
    assert!(layout(
        &no_rare,
        &SearchOptions::new(&no_rare, 6, SearchMode::Worst)
    )
    .is_ok());
    let mut o = SearchOptions::new(&no_rare, 100, SearchMode::Both);
    o.box_half_width = 0.0;
    assert!(layout(&no_rare, &o)
        .unwrap_err()
        .to_string()
        .contains("--box"));
}
