//! Campaigns end to end through the real binary: determinism across thread
//! counts, replay, kill -9 and resume, bad specs.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn gauntlet(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_gauntlet"))
        .args(args)
        .output()
        .expect("the gauntlet binary runs")
}

fn tmp(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("gauntlet-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

/// A spec of `runs` short hover flights with dispersed mass and wind, inline scenario.
fn short_spec(dir: &Path, runs: u64) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join("spec.toml");
    std::fs::write(
        &path,
        format!(
            r#"name = "short"
seed = 99
runs = {runs}
sampling = "latin_hypercube"

[scenario]
name = "hover"
duration_s = 4.0
trajectory = {{ kind = "hover", north_m = 0.0, east_m = 0.0, altitude_m = 30.0, yaw_deg = 0.0 }}
[scenario.environment.wind.turbulence]
w20_m_s = 8.0
from_deg = 30.0

[dispersions]
mass_scale = {{ dist = "uniform", low = 0.8, high = 1.2 }}
wind_speed_m_s = {{ dist = "uniform", low = 0.0, high = 6.0 }}

[faults]
count = {{ dist = "int_range", low = 0, high = 2 }}
onset_s = {{ dist = "uniform", low = 1.0, high = 3.0 }}
"#
        ),
    )
    .unwrap();
    path
}

/// Every row of a campaign as JSON (f64 as bits), without the wall time (which is not reproducible).
fn rows(dir: &Path) -> Vec<serde_json::Value> {
    let mut out = Vec::new();
    let mut parts: Vec<_> = std::fs::read_dir(dir.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    parts.sort();
    for p in parts {
        let file = std::fs::File::open(&p).unwrap();
        let reader = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file)
            .unwrap()
            .build()
            .unwrap();
        for batch in reader {
            let batch = batch.unwrap();
            let schema = batch.schema();
            for row in 0..batch.num_rows() {
                let mut obj = serde_json::Map::new();
                for (c, field) in schema.fields().iter().enumerate() {
                    obj.insert(field.name().clone(), cell(batch.column(c).as_ref(), row));
                }
                obj.remove("wall_time_ms");
                out.push(serde_json::Value::Object(obj));
            }
        }
    }
    out.sort_by_key(|v| v["run_index"].as_u64().unwrap());
    out
}

fn cell(col: &dyn arrow_array::Array, row: usize) -> serde_json::Value {
    use arrow_array::cast::AsArray;
    use arrow_array::types::{Float64Type, UInt32Type, UInt64Type};
    use arrow_schema::DataType;
    if col.is_null(row) {
        return serde_json::Value::Null;
    }
    match col.data_type() {
        DataType::Utf8 => serde_json::json!(col.as_string::<i32>().value(row)),
        DataType::UInt64 => serde_json::json!(col.as_primitive::<UInt64Type>().value(row)),
        DataType::UInt32 => serde_json::json!(col.as_primitive::<UInt32Type>().value(row)),
        // Bits, so NaN compares equal and nothing is rounded.
        DataType::Float64 => {
            serde_json::json!(col.as_primitive::<Float64Type>().value(row).to_bits())
        }
        DataType::Boolean => serde_json::json!(col.as_boolean().value(row)),
        DataType::List(_) => {
            let list = col.as_list::<i32>().value(row);
            serde_json::Value::Array((0..list.len()).map(|i| cell(list.as_ref(), i)).collect())
        }
        other => panic!("unexpected column type {other}"),
    }
}

#[test]
fn same_parquet_content_at_one_and_two_threads_and_replay_matches() {
    let base = tmp("threads");
    let spec = short_spec(&base, 20);
    let (one, two) = (base.join("one"), base.join("two"));
    for (dir, threads) in [(&one, "1"), (&two, "2")] {
        let out = gauntlet(&[
            "campaign",
            "run",
            spec.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
            "--threads",
            threads,
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let (a, b) = (rows(&one), rows(&two));
    assert_eq!(a.len(), 20);
    // The campaign id is the directory name; everything else is identical.
    let strip = |v: &[serde_json::Value]| -> Vec<serde_json::Value> {
        v.iter()
            .cloned()
            .map(|mut r| {
                r.as_object_mut().unwrap().remove("campaign_id");
                r
            })
            .collect()
    };
    assert_eq!(strip(&a), strip(&b));
    let indices: Vec<u64> = a.iter().map(|r| r["run_index"].as_u64().unwrap()).collect();
    assert_eq!(indices, (0..20).collect::<Vec<_>>());
    // Re-flying any run alone gives its stored report bit for bit.
    for k in ["0", "7", "19"] {
        let out = gauntlet(&[
            "campaign",
            "replay",
            one.to_str().unwrap(),
            "--run",
            k,
            "--json",
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["identical_to_stored"], true, "run {k}");
    }
    std::fs::remove_dir_all(&base).ok();
}

/// Starts `campaign run` on 2 threads and returns once its first complete part exists.
fn run_until_first_part(spec: &Path, dir: &Path) -> std::process::Child {
    let child = Command::new(env!("CARGO_BIN_EXE_gauntlet"))
        .args([
            "campaign",
            "run",
            spec.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
            "--threads",
            "2",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    let complete_parts = || {
        std::fs::read_dir(dir.join("runs")).map_or(0, |d| {
            d.filter(|e| {
                e.as_ref()
                    .is_ok_and(|e| e.path().extension().is_some_and(|x| x == "parquet"))
            })
            .count()
        })
    };
    while complete_parts() == 0 && std::time::Instant::now() < deadline {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child
}

#[test]
fn kill_9_mid_campaign_then_resume_records_every_run_once() {
    let base = tmp("kill");
    let spec = short_spec(&base, 600);
    let dir = base.join("c");
    let mut child = run_until_first_part(&spec, &dir);
    child.kill().unwrap(); // SIGKILL, without warning
    child.wait().unwrap();
    let before = rows(&dir).len();
    assert!(
        before > 0 && before < 600,
        "killed with {before} runs recorded"
    );
    let out = gauntlet(&[
        "campaign",
        "resume",
        dir.to_str().unwrap(),
        "--threads",
        "2",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let all = rows(&dir);
    let mut indices: Vec<u64> = all
        .iter()
        .map(|r| r["run_index"].as_u64().unwrap())
        .collect();
    indices.dedup();
    assert_eq!(all.len(), 600, "nothing duplicated");
    assert_eq!(indices, (0..600).collect::<Vec<_>>(), "nothing missing");
    // Resuming a finished campaign changes nothing.
    let listing = |d: &Path| {
        let mut v: Vec<_> = std::fs::read_dir(d.join("runs"))
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        v.sort();
        v
    };
    let parts_before = listing(&dir);
    let meta_before = std::fs::read_to_string(dir.join("campaign.json")).unwrap();
    assert!(gauntlet(&["campaign", "resume", dir.to_str().unwrap()])
        .status
        .success());
    assert_eq!(listing(&dir), parts_before);
    assert_eq!(
        std::fs::read_to_string(dir.join("campaign.json")).unwrap(),
        meta_before
    );
    std::fs::remove_dir_all(&base).ok();
}

#[test]
fn ctrl_c_stops_cleanly_keeping_finished_runs() {
    let base = tmp("sigint");
    let spec = short_spec(&base, 600);
    let dir = base.join("c");
    let child = run_until_first_part(&spec, &dir);
    // SIGINT, as Ctrl-C sends it.
    assert!(Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap()
        .success());
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "the run exits normally after Ctrl-C");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("campaign.json")).unwrap()).unwrap();
    let kept = rows(&dir).len() as u64;
    assert_eq!(meta["status"], "cancelled");
    assert_eq!(
        meta["counts"]["done"].as_u64().unwrap(),
        kept,
        "campaign.json counts what the parts hold"
    );
    assert!(kept > 0 && kept < 600, "{kept}");
    // Every finished run was kept: resume flies only the rest.
    assert!(gauntlet(&["campaign", "resume", dir.to_str().unwrap()])
        .status
        .success());
    assert_eq!(rows(&dir).len(), 600);
    std::fs::remove_dir_all(&base).ok();
}

#[test]
fn summary_reports_success_with_intervals_grouped() {
    let base = tmp("summary");
    let spec = short_spec(&base, 12);
    let dir = base.join("c");
    assert!(gauntlet(&[
        "campaign",
        "run",
        spec.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap()
    ])
    .status
    .success());
    let out = gauntlet(&[
        "campaign",
        "summary",
        dir.to_str().unwrap(),
        "--by",
        "fault_count",
        "--clopper-pearson",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["runs_recorded"], 12);
    // Recount from the rows: the success rate equals successes / runs.
    let successes = rows(&dir).iter().filter(|r| r["success"] == true).count();
    let rate = v["all"]["success"]["rate"].as_f64().unwrap();
    assert!((rate - successes as f64 / 12.0).abs() < 1e-12);
    let w = &v["all"]["success"]["wilson_95"];
    assert!(w[0].as_f64().unwrap() <= rate && rate <= w[1].as_f64().unwrap());
    let groups = v["groups"].as_array().unwrap();
    let grouped: u64 = groups.iter().map(|g| g["runs"].as_u64().unwrap()).sum();
    assert_eq!(grouped, 12);
    let bad = gauntlet(&[
        "campaign",
        "summary",
        dir.to_str().unwrap(),
        "--by",
        "colour",
    ]);
    assert!(!bad.status.success());
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("allowed"),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
    std::fs::remove_dir_all(&base).ok();
}

#[test]
fn bad_specs_say_what_is_wrong() {
    let base = tmp("bad");
    std::fs::create_dir_all(&base).unwrap();
    let cases = [
        ("name = \"x\"\nseed = 1\nruns = 4\nscenario = \"paper/s3\"\ncolour = 1\n", "colour"),
        ("name = \"x\"\nseed = 1\nruns = 0\nscenario = \"paper/s3\"\n", "runs"),
        ("name = \"x\"\nseed = 1\nruns = 4\nscenario = \"paper/s3\"\n[faults]\ncount = { dist = \"int_range\", low = 0, high = 19 }\nonset_s = { dist = \"fixed\", value = 1.0 }\n", "faults.count"),
        ("name = \"x\"\nseed = 1\nruns = 4\nscenario = \"paper/s3\"\n[dispersions]\nmass_scale = { dist = \"uniform\", low = 1.2, high = 0.8 }\n", "inverted"),
        ("name = \"x\"\nseed = 1\nruns = 4\nscenario = \"paper/s3\"\n[dispersions]\nixx_scale = { dist = \"fixed\", value = -1.0 }\n", "dispersions.ixx_scale"),
        ("name = \"x\"\nseed = 1\nruns = 4\nscenario = \"paper/nope\"\n", "paper/nope"),
    ];
    let campaigns = format!("{}/../campaigns", env!("CARGO_MANIFEST_DIR"));
    for (k, (text, expect)) in cases.iter().enumerate() {
        let spec = base.join(format!("bad{k}.toml"));
        std::fs::write(&spec, text).unwrap();
        let out = gauntlet(&[
            "campaign",
            "run",
            spec.to_str().unwrap(),
            "--out",
            base.join(format!("o{k}")).to_str().unwrap(),
            "--campaigns",
            &campaigns,
        ]);
        assert!(!out.status.success(), "case {k} should fail");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(expect) && !err.contains("panicked"),
            "case {k}: {err}"
        );
    }
    std::fs::remove_dir_all(&base).ok();
}
