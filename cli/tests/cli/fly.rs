//! `gauntlet fly` and `gauntlet paper`: single flights and the paper's experiments.

use crate::support::{gauntlet, gauntlet_ok, paper_file, stdout_json, temp_dir};

#[test]
fn fly_json_has_every_flight_report_key_and_writes_the_timeseries() {
    let dir = temp_dir("ts");
    let ts = dir.path().join("ts.parquet");
    let out = gauntlet_ok(&[
        "fly",
        &paper_file("s3.toml"),
        "--seed",
        "3",
        "--json",
        "--timeseries",
        ts.to_str().unwrap(),
    ]);
    let v = stdout_json(&out);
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
}

#[test]
fn paper_json_lists_every_experiment_and_variant() {
    let out = gauntlet_ok(&["paper", "--dir", &paper_file(""), "--json"]);
    let v = stdout_json(&out);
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
    let dir = temp_dir("bad-scenario");
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, "[controller]\nallocation = \"magic\"\n").unwrap();
    let out = gauntlet(&["fly", path.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("magic") && err.contains("line 2") && !err.contains("panicked"),
        "{err}"
    );
}
