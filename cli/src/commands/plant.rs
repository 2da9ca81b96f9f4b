//! `gauntlet plant ...`: the physics on its own.

use std::path::PathBuf;

use clap::{Args, Subcommand};
use gauntlet_engine::open_loop::{fly_trimmed, paper_weather};
use gauntlet_engine::plant::PlantConfig;
use gauntlet_engine::trim::hover_trim;
use serde_json::json;

use gauntlet_campaign::vehicle_file::load_plant;

#[derive(Debug, Subcommand)]
pub enum PlantCommand {
    /// Hover trim: per-rotor speed, thrust, torque, current, throttle, induced velocity; totals; power.
    Trim(TrimArgs),
    /// Step convergence: the same open-loop flight in turbulence at dt and dt/2.
    Convergence(ConvergenceArgs),
}

#[derive(Debug, Args)]
pub struct TrimArgs {
    /// Vehicle parameter file (TOML); the default vehicle (docs/design-choices.md §2) without it.
    #[arg(long)]
    vehicle: Option<PathBuf>,
    /// CoG altitude of the trim [m].
    #[arg(long, default_value_t = 100.0)]
    altitude: f64,
    /// Leave out the rods' download (eq. 9), as the check values of docs/design-choices.md §2 do.
    #[arg(long)]
    no_rod_drag: bool,
    /// One JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
pub struct ConvergenceArgs {
    /// Vehicle parameter file (TOML).
    #[arg(long)]
    vehicle: Option<PathBuf>,
    /// The coarser step [s].
    #[arg(long, default_value_t = PlantConfig::default().dt_s)]
    dt: f64,
    /// Flight length [s].
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// Turbulence seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// One JSON object instead of text.
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: PlantCommand) -> anyhow::Result<()> {
    match cmd {
        PlantCommand::Trim(a) => trim(a),
        PlantCommand::Convergence(a) => convergence(a),
    }
}

fn trim(a: TrimArgs) -> anyhow::Result<()> {
    let mut config = PlantConfig::default();
    config.options.rod_drag = !a.no_rod_drag;
    let plant = load_plant(a.vehicle.as_deref(), config)?;
    let t = hover_trim(&plant, a.altitude)?;
    if a.json {
        let out = json!({
            "vehicle": plant.vehicle.params.name,
            "altitude_m": t.altitude_m,
            "omega_rad_s": t.omega_rad_s,
            "thrust_n": t.thrust_n,
            "torque_nm": t.torque_nm,
            "current_a": t.current_a,
            "throttle": t.throttle,
            "induced_velocity_m_s": t.induced_velocity_m_s,
            "total_thrust_n": t.total_thrust_n,
            "total_rod_download_n": t.total_rod_download_n,
            "weight_n": plant.vehicle.weight_n(),
            "power_w": t.power_w,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "hover trim of {} at {} m, rod drag {}",
        plant.vehicle.params.name,
        t.altitude_m,
        if a.no_rod_drag { "off" } else { "on" }
    );
    println!("rotor   ω [rad/s]   thrust [N]   torque [N m]   current [A]   throttle   v_i [m/s]");
    for j in 0..t.omega_rad_s.len() {
        println!(
            "{:>5}   {:>9.3}   {:>10.3}   {:>12.4}   {:>11.3}   {:>8.4}   {:>9.3}",
            j + 1,
            t.omega_rad_s[j],
            t.thrust_n[j],
            t.torque_nm[j],
            t.current_a[j],
            t.throttle[j],
            t.induced_velocity_m_s[j]
        );
    }
    println!(
        "total thrust      {:.2} N (weight {:.2} N, rods' download {:.2} N)",
        t.total_thrust_n,
        plant.vehicle.weight_n(),
        t.total_rod_download_n
    );
    println!("electrical power  {:.1} kW", t.power_w / 1000.0);
    Ok(())
}

fn convergence(a: ConvergenceArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        a.seconds > 0.0 && a.seconds.is_finite(),
        "--seconds must be a positive number, got {}",
        a.seconds
    );
    let env = paper_weather();
    let coarse = PlantConfig {
        dt_s: a.dt,
        ..PlantConfig::default()
    };
    let fine = PlantConfig {
        dt_s: a.dt / 2.0,
        ..coarse.clone()
    };
    let fly = |config: PlantConfig| -> anyhow::Result<_> {
        let plant = load_plant(a.vehicle.as_deref(), config)?;
        env.validate(plant.vehicle.rotor_count())?;
        Ok(fly_trimmed(&plant, &env, 100.0, a.seconds, a.seed)?)
    };
    let c = fly(coarse.clone())?;
    let f = fly(fine)?;
    let dp = (c.state.body.position_ned - f.state.body.position_ned).norm();
    let travelled = c.state.body.position_ned - nalgebra::Vector3::new(0.0, 0.0, -100.0);
    if a.json {
        let out = json!({
            "dt_s": a.dt, "seconds": a.seconds, "seed": a.seed,
            "outcome_dt": format!("{:?}", c.outcome), "outcome_half_dt": format!("{:?}", f.outcome),
            "displacement_m": travelled.norm(),
            "position_difference_m": dp,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!("open-loop flight at hover-trim throttle, paper wind (shear, gusts, Dryden W20 = 10 m/s), {} s", a.seconds);
        println!(
            "outcome at dt = {} s: {:?}; at dt/2: {:?}",
            a.dt, c.outcome, f.outcome
        );
        println!("displacement from start: {:.2} m", travelled.norm());
        println!("final position difference dt vs dt/2: {:.3e} m", dp);
    }
    Ok(())
}
