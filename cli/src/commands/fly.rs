//! `gauntlet fly` and `gauntlet paper`: one scenario, or every experiment of the paper.

use std::path::{Path, PathBuf};

use clap::Args;
use gauntlet_campaign::flight::{fly_scenario, Record};
use gauntlet_campaign::scenario_file::load_scenario;
use gauntlet_campaign::timeseries_file::write_timeseries;
use gauntlet_engine::control::report::FlightReport;
use serde_json::{json, Value};

#[derive(Debug, Args)]
pub struct FlyArgs {
    /// Scenario file (TOML), e.g. campaigns/paper/s3.toml.
    scenario: PathBuf,
    /// Flight seed: draws the network's centres, turbulence and sensor noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write the time series (states, references, commands, α and α̂, Û, h1…h4) here as Parquet.
    #[arg(long)]
    timeseries: Option<PathBuf>,
    /// One JSON object with the FlightReport's keys.
    #[arg(long)]
    json: bool,
}

pub fn fly(a: FlyArgs) -> anyhow::Result<()> {
    let scenario = load_scenario(&a.scenario)?;
    let record = if a.timeseries.is_some() {
        Record::Timeseries
    } else {
        Record::ReportOnly
    };
    let flight = fly_scenario(&scenario, a.seed, record)?;
    if let (Some(ts), Some(path)) = (flight.timeseries.as_ref(), a.timeseries.as_ref()) {
        write_timeseries(ts, path)?;
    }
    let (report, wall) = (flight.report, flight.wall_time_s);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "{} (seed {}): {}",
            scenario.name, a.seed, scenario.description
        );
        print_report(&report);
        println!(
            "wall time {:.3} s, {:.0}× real time on one core",
            wall,
            report.sim_time_s / wall
        );
    }
    Ok(())
}

fn print_report(r: &FlightReport) {
    let v = serde_json::to_value(r).expect("reports serialise");
    for (k, val) in v.as_object().expect("an object") {
        println!("  {k:<20} {val}");
    }
}

/// One experiment of the paper: (table, variant, scenario file, the paper's numbers).
struct Experiment {
    experiment: &'static str,
    variant: &'static str,
    file: &'static str,
    paper: Value,
}

/// What the paper reports (docs/validation.md, "What the paper reports").
fn experiments() -> Vec<Experiment> {
    let t2 = |x: f64, y: f64, z: f64, att: f64, pos: f64| json!({"mae_x_m": x, "mae_y_m": y, "mae_z_m": z, "rrmse_att_pct": att, "rrmse_pos_pct": pos});
    let mut s3 = t2(1.28, 1.46, 0.15, 2.37, 0.34);
    s3["nmauee_inner_pct"] = json!(10.85);
    s3["nmauee_outer_pct"] = json!(12.19);
    let mut dca = t2(1.28, 1.46, 0.15, 2.37, 0.34);
    dca["control_effort_n"] = json!(881.0);
    let mut sca = t2(1.35, 1.59, 0.12, 8.64, 0.35);
    sca["control_effort_n"] = json!(1022.0);
    vec![
        Experiment {
            experiment: "table2",
            variant: "s1",
            file: "s1.toml",
            paper: t2(0.95, 0.64, 0.07, 0.9, 0.27),
        },
        Experiment {
            experiment: "table2",
            variant: "s2",
            file: "s2.toml",
            paper: t2(1.26, 1.45, 0.16, 1.48, 0.33),
        },
        Experiment {
            experiment: "table2",
            variant: "s3",
            file: "s3.toml",
            paper: s3,
        },
        Experiment {
            experiment: "table3",
            variant: "pd",
            file: "s3-pd.toml",
            paper: json!({"mae_x_m": 1.87, "mae_y_m": 2.90, "mae_z_m": 0.12, "rrmse_pos_pct": 0.41}),
        },
        Experiment {
            experiment: "table3",
            variant: "eso-pd",
            file: "s3.toml",
            paper: json!({"mae_x_m": 1.28, "mae_y_m": 1.46, "mae_z_m": 0.15, "rrmse_pos_pct": 0.34}),
        },
        Experiment {
            experiment: "table4",
            variant: "sca",
            file: "s3-sca.toml",
            paper: sca,
        },
        Experiment {
            experiment: "table4",
            variant: "dca",
            file: "s3.toml",
            paper: dca,
        },
        Experiment {
            experiment: "safety",
            variant: "filter-off",
            file: "safety-no-filter.toml",
            paper: Value::Null,
        },
        Experiment {
            experiment: "safety",
            variant: "filter-on",
            file: "safety.toml",
            paper: json!({"h1_violation_s": 0.0, "h2_violation_s": 0.0, "h3_violation_s": 0.0, "h4_violation_s": 0.0}),
        },
    ]
}

#[derive(Debug, Args)]
pub struct PaperArgs {
    /// Folder holding the paper's scenario files.
    #[arg(long, default_value = "campaigns/paper")]
    dir: PathBuf,
    /// Flight seed for every experiment.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// A JSON list of objects: experiment, variant, the FlightReport keys, and the paper's values under `paper`.
    #[arg(long)]
    json: bool,
}

pub fn paper(a: PaperArgs) -> anyhow::Result<()> {
    let mut rows = Vec::new();
    for e in experiments() {
        let scenario = load_scenario(&Path::new(&a.dir).join(e.file))?;
        let report = fly_scenario(&scenario, a.seed, Record::ReportOnly)?.report;
        let mut row = serde_json::to_value(&report)?;
        row["experiment"] = json!(e.experiment);
        row["variant"] = json!(e.variant);
        row["scenario"] = json!(scenario.name);
        row["paper"] = e.paper;
        rows.push(row);
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    let cols: [(&str, &str); 9] = [
        ("mae_x_m", "MAE x [m]"),
        ("mae_y_m", "MAE y [m]"),
        ("mae_z_m", "MAE z [m]"),
        ("rrmse_att_pct", "RRMSE Φ [%]"),
        ("rrmse_pos_pct", "RRMSE p [%]"),
        ("nmauee_inner_pct", "NMAUEE U [%]"),
        ("nmauee_outer_pct", "NMAUEE Uh [%]"),
        ("control_effort_n", "CE [N]"),
        ("fdd_mae", "FDD MAE"),
    ];
    let mut last = "";
    for row in &rows {
        let exp = row["experiment"].as_str().unwrap_or("");
        if exp != last {
            println!("\n{exp}");
            print!("  {:<11} {:<6}", "variant", "");
            for (_, title) in &cols {
                print!(" {title:>14}");
            }
            println!(" outcome");
            last = exp;
        }
        print!(
            "  {:<11} {:<6}",
            row["variant"].as_str().unwrap_or(""),
            "ours"
        );
        for (key, _) in &cols {
            print!(" {:>14}", fmt(&row[*key]));
        }
        println!(" {}", row["outcome"].as_str().unwrap_or(""));
        if !row["paper"].is_null() {
            print!("  {:<11} {:<6}", "", "paper");
            for (key, _) in &cols {
                print!(" {:>14}", fmt(&row["paper"][*key]));
            }
            println!();
        }
        if exp == "safety" {
            println!(
                "  {:<18} h_min = [{}, {}, {}, {}], violation s = [{}, {}, {}, {}], max cross-track {} m, QP solves {}, infeasible {}",
                "",
                fmt(&row["h1_min"]),
                fmt(&row["h2_min"]),
                fmt(&row["h3_min"]),
                fmt(&row["h4_min"]),
                fmt(&row["h1_violation_s"]),
                fmt(&row["h2_violation_s"]),
                fmt(&row["h3_violation_s"]),
                fmt(&row["h4_violation_s"]),
                fmt(&row["max_cross_track_m"]),
                row["qp_solves"],
                row["qp_infeasible"]
            );
        }
    }
    Ok(())
}

fn fmt(v: &Value) -> String {
    match v.as_f64() {
        Some(x) if x.abs() >= 100.0 => format!("{x:.0}"),
        Some(x) => format!("{x:.3}"),
        None => "–".into(),
    }
}
