//! `gauntlet bench ...`: real-time factors on one core, and the time a
//! campaign summary takes.

use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, Subcommand};
use gauntlet_engine::open_loop::{fly_trimmed, paper_weather};
use gauntlet_engine::plant::PlantConfig;
use serde_json::json;

use gauntlet_campaign::vehicle_file::load_plant;

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// The plant alone: full 18-rotor model, paper wind (shear, gusts, Dryden), eq. 70 torques.
    Plant(PlantBenchArgs),
    /// Whole closed-loop flights (plant, sensors, FDD, CANCDO, ESO-PD, allocation, safety QP).
    Flight(FlightBenchArgs),
    /// `campaign_stats` over a campaign directory's parts (what `campaign summary` and the HTTP service compute).
    Stats(StatsBenchArgs),
}

#[derive(Debug, Args)]
pub struct StatsBenchArgs {
    /// The campaign directory.
    dir: PathBuf,
    /// Group by this column.
    #[arg(long)]
    by: Option<String>,
    /// Add Clopper–Pearson intervals.
    #[arg(long)]
    clopper_pearson: bool,
    /// Calls; the median and the fastest are reported.
    #[arg(long, default_value_t = 10)]
    repeat: u32,
    /// One JSON object instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
pub struct FlightBenchArgs {
    /// Scenario file.
    #[arg(default_value = "campaigns/paper/s3.toml")]
    scenario: PathBuf,
    /// Flights (seeds 0..N); the median is reported.
    #[arg(long, default_value_t = 5)]
    repeat: u32,
    /// One JSON object instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
pub struct PlantBenchArgs {
    /// Vehicle parameter file (TOML).
    #[arg(long)]
    vehicle: Option<PathBuf>,
    /// RK4 step [s].
    #[arg(long, default_value_t = PlantConfig::default().dt_s)]
    dt: f64,
    /// Simulated seconds per repetition.
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// Repetitions (each a different turbulence seed); the median is reported.
    #[arg(long, default_value_t = 5)]
    repeat: u32,
    /// One JSON object instead of text.
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Plant(a) => plant(a),
        BenchCommand::Flight(a) => flight(a),
        BenchCommand::Stats(a) => stats(a),
    }
}

fn stats(a: StatsBenchArgs) -> anyhow::Result<()> {
    anyhow::ensure!(a.repeat >= 1, "--repeat must be at least 1");
    let (dir, _meta) = gauntlet_campaign::store::CampaignDir::open(&a.dir)?;
    let parts = dir.parts()?;
    let query = gauntlet_reports::StatsQuery {
        by: a.by.clone(),
        metrics: None,
        clopper_pearson: a.clopper_pearson,
    };
    let mut ms = Vec::new();
    let mut result = None;
    for _ in 0..a.repeat {
        // Each call lists nothing and caches nothing: it reads the parts
        // afresh, as the HTTP service does on every request (the OS page
        // cache is warm after the first).
        let start = Instant::now();
        let stats = gauntlet_reports::campaign_stats(&parts, &query)?;
        ms.push(start.elapsed().as_secs_f64() * 1e3);
        result = Some(stats);
    }
    let stats = result.expect("repeat >= 1");
    ms.sort_by(f64::total_cmp);
    let (median, fastest) = (ms[ms.len() / 2], ms[0]);
    if a.json {
        let out = json!({
            "benchmark": "stats", "dir": a.dir, "parts": parts.len(), "runs": stats.runs,
            "by": a.by, "groups": stats.groups.len(), "repeat": a.repeat,
            "median_ms": median, "fastest_ms": fastest,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "campaign_stats over {} parts, {} runs{}: {median:.1} ms per call (median of {}, fastest {fastest:.1} ms)",
            parts.len(),
            stats.runs,
            a.by.as_ref()
                .map(|b| format!(", by {b} ({} groups)", stats.groups.len()))
                .unwrap_or_default(),
            a.repeat
        );
    }
    Ok(())
}

/// Which build of the engine's hot kernels this CPU runs (`gauntlet_engine::isa`):
/// the same results either way, different speed.
fn kernels() -> &'static str {
    if gauntlet_engine::isa::wide_vectors() {
        "avx2"
    } else {
        "portable"
    }
}

fn flight(a: FlightBenchArgs) -> anyhow::Result<()> {
    anyhow::ensure!(a.repeat >= 1, "--repeat must be at least 1");
    let scenario = gauntlet_campaign::scenario_file::load_scenario(&a.scenario)?;
    let setup = gauntlet_engine::control::closed_loop::FlightSetup::new(&scenario)?;
    let mut walls = Vec::new();
    let mut sim = 0.0;
    for seed in 0..a.repeat {
        let start = Instant::now();
        let report = setup.fly(u64::from(seed), None);
        walls.push(start.elapsed().as_secs_f64());
        sim = report.sim_time_s;
    }
    walls.sort_by(f64::total_cmp);
    let wall = walls[walls.len() / 2];
    if a.json {
        let out = json!({
            "benchmark": "flight", "scenario": scenario.name, "repeat": a.repeat, "threads": 1,
            "kernels": kernels(),
            "sim_time_s": sim, "wall_time_s": wall, "real_time_factor_per_core": sim / wall,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "flight {}, 1 thread, {} kernels: {:.3} s wall per {:.0} s flight, {:.0}× real time per core (median of {})",
            scenario.name, kernels(), wall, sim, sim / wall, a.repeat
        );
    }
    Ok(())
}

fn plant(a: PlantBenchArgs) -> anyhow::Result<()> {
    let config = PlantConfig {
        dt_s: a.dt,
        ..PlantConfig::default()
    };
    let plant = load_plant(a.vehicle.as_deref(), config)?;
    let env = paper_weather();
    env.validate(plant.vehicle.rotor_count())?;
    let mut factors = Vec::new();
    let mut step_ns = Vec::new();
    for seed in 0..a.repeat {
        let start = Instant::now();
        let flight = fly_trimmed(&plant, &env, 100.0, a.seconds, u64::from(seed))?;
        let wall = start.elapsed().as_secs_f64();
        factors.push(flight.sim_time_s / wall);
        step_ns.push(wall * 1e9 / flight.steps as f64);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let rtf = median(&mut factors);
    let ns = median(&mut step_ns);
    if a.json {
        let out = json!({
            "benchmark": "plant", "rotors": plant.vehicle.rotor_count(), "dt_s": a.dt,
            "kernels": kernels(),
            "seconds_per_repeat": a.seconds, "repeat": a.repeat, "threads": 1,
            "real_time_factor_per_core": rtf, "ns_per_step": ns,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "plant, {} rotors, RK4 dt = {} s, paper wind + turbulence + gusts, 1 thread, {} kernels: {:.0}× real time per core ({:.0} ns per step, median of {})",
            plant.vehicle.rotor_count(), a.dt, kernels(), rtf, ns, a.repeat
        );
    }
    Ok(())
}
