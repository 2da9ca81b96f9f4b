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
    // Exactly the run schema's metric columns, plus the flight's outcome.
    use gauntlet_engine::campaign::schema::{Group, TAIL};
    let mut want: Vec<&str> = TAIL
        .iter()
        .filter(|c| c.group == Group::Metric)
        .map(|c| c.name)
        .chain(["outcome"])
        .collect();
    want.sort_unstable();
    let got: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    assert_eq!(got, want);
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
