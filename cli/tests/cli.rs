//! The `gauntlet` binary end to end: what a user types and what they get.

use std::process::Command;

fn gauntlet(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_gauntlet"))
        .args(args)
        .output()
        .expect("the gauntlet binary runs")
}

#[test]
fn plant_trim_json_has_the_documented_keys_and_balances_weight() {
    let out = gauntlet(&["plant", "trim", "--json", "--no-rod-drag"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "omega_rad_s",
        "thrust_n",
        "torque_nm",
        "current_a",
        "throttle",
    ] {
        assert_eq!(v[key].as_array().map(Vec::len), Some(18), "{key}");
    }
    // Without rods, Σf = m g = 450 · 9.80665 N, and each rotor ω ≈ 202.9 rad/s (DESIGN.md §2).
    assert!((v["total_thrust_n"].as_f64().unwrap() - 4412.9925).abs() < 1e-3);
    let w = v["omega_rad_s"][0].as_f64().unwrap();
    assert!((w / 202.9 - 1.0).abs() < 0.005, "{w}");
    // Power = Σ σ V_b I.
    let p: f64 = (0..18)
        .map(|j| v["throttle"][j].as_f64().unwrap() * 88.8 * v["current_a"][j].as_f64().unwrap())
        .sum();
    assert!((v["power_w"].as_f64().unwrap() / p - 1.0).abs() < 1e-9);
}

#[test]
fn plant_trim_reads_a_vehicle_file() {
    let path = std::env::temp_dir().join(format!("gauntlet-heavy-{}.toml", std::process::id()));
    std::fs::write(&path, "mass_kg = 540.0\n").unwrap();
    let out = gauntlet(&[
        "plant",
        "trim",
        "--json",
        "--no-rod-drag",
        "--vehicle",
        path.to_str().unwrap(),
    ]);
    std::fs::remove_file(&path).ok();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // 20 % heavier: ω scales by √1.2 at hover (f = b ω², b fixed in static hover).
    let w = v["omega_rad_s"][0].as_f64().unwrap();
    assert!((w / (202.864 * 1.2f64.sqrt()) - 1.0).abs() < 1e-3, "{w}");
}

#[test]
fn bad_vehicle_file_fails_with_the_field_named() {
    let path = std::env::temp_dir().join(format!("gauntlet-bad-{}.toml", std::process::id()));
    std::fs::write(&path, "mass_kg = -1.0\n").unwrap();
    let out = gauntlet(&["plant", "trim", "--vehicle", path.to_str().unwrap()]);
    std::fs::remove_file(&path).ok();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("mass_kg") && err.contains("> 0"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn missing_vehicle_file_is_an_error_not_a_panic() {
    let out = gauntlet(&["plant", "trim", "--vehicle", "/nonexistent/vehicle.toml"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("/nonexistent/vehicle.toml") && !err.contains("panicked"),
        "{err}"
    );
}

#[test]
fn bench_plant_reports_a_real_time_factor() {
    let out = gauntlet(&[
        "bench",
        "plant",
        "--seconds",
        "2",
        "--repeat",
        "1",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["rotors"], 18);
    assert!(v["real_time_factor_per_core"].as_f64().unwrap() > 0.0);
    let expected = if gauntlet_engine::isa::wide_vectors() {
        "avx2"
    } else {
        "portable"
    };
    assert_eq!(v["kernels"], expected);
}

fn paper_file(name: &str) -> String {
    format!("{}/../campaigns/paper/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn fly_json_has_every_flight_report_key_and_writes_the_timeseries() {
    let ts = std::env::temp_dir().join(format!("gauntlet-ts-{}.parquet", std::process::id()));
    let out = gauntlet(&[
        "fly",
        &paper_file("s3.toml"),
        "--seed",
        "3",
        "--json",
        "--timeseries",
        ts.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "mae_x_m",
        "mae_y_m",
        "mae_z_m",
        "rmse_pos_m",
        "rrmse_att_pct",
        "rrmse_pos_pct",
        "nmauee_inner_pct",
        "nmauee_outer_pct",
        "control_effort_n",
        "fdd_mae",
        "fdd_detect_s",
        "h1_min",
        "h2_min",
        "h3_min",
        "h4_min",
        "h1_violation_s",
        "h2_violation_s",
        "h3_violation_s",
        "h4_violation_s",
        "max_cross_track_m",
        "qp_solves",
        "qp_infeasible",
        "outcome",
        "sim_time_s",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["outcome"], "completed");
    // The Parquet file holds one row per 10 ms control period.
    use parquet::file::reader::{FileReader, SerializedFileReader};
    let reader = SerializedFileReader::new(std::fs::File::open(&ts).unwrap()).unwrap();
    assert_eq!(reader.metadata().file_metadata().num_rows(), 22_000);
    std::fs::remove_file(&ts).ok();
}

#[test]
fn paper_json_lists_every_experiment_and_variant() {
    let out = gauntlet(&["paper", "--dir", &paper_file(""), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let names: Vec<(String, String)> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (
                r["experiment"].as_str().unwrap().to_string(),
                r["variant"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let expected = [
        ("table2", "s1"),
        ("table2", "s2"),
        ("table2", "s3"),
        ("table3", "pd"),
        ("table3", "eso-pd"),
        ("table4", "sca"),
        ("table4", "dca"),
        ("safety", "filter-off"),
        ("safety", "filter-on"),
    ];
    assert_eq!(names, expected.map(|(a, b)| (a.to_string(), b.to_string())));
    // The paper's Table 2 S3 numbers ride along under `paper`.
    assert_eq!(v[2]["paper"]["rrmse_pos_pct"], 0.34);
}

#[test]
fn bad_scenario_names_the_field() {
    let path =
        std::env::temp_dir().join(format!("gauntlet-bad-scenario-{}.toml", std::process::id()));
    std::fs::write(&path, "[controller]\nallocation = \"magic\"\n").unwrap();
    let out = gauntlet(&["fly", path.to_str().unwrap()]);
    std::fs::remove_file(&path).ok();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("magic") && err.contains("line 2") && !err.contains("panicked"),
        "{err}"
    );
}
