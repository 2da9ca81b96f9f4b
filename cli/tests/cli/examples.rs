//! The analysis examples, `examples/analyse.py` (polars in Python, run by
//! the CI's Python: `GAUNTLET_PYTHON`, set by `scripts/test`) and
//! `examples/analyse.rs` (polars as a Rust library, built by `cargo test`
//! as the `gauntlet-reports` crate's example `analyse`), on a real campaign:
//! their `--json` must give the numbers `gauntlet campaign summary --json`
//! gives for the same directory (`--by fault_count` for the success rates
//! and Wilson intervals, `--by failed_rotors` for the rotor-pair failure
//! table, the metric summary's max and count for the worst runs), and their
//! worst runs must be the stored rows with the largest values. A missing
//! Python or example binary fails the test; it is never skipped.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::Duration;

use serde_json::Value;

use crate::support::textbook::close;
use crate::support::{
    gauntlet_ok, python_with_polars, repo, rows, stdout_json, temp_dir, wait_for,
};

/// The metric the examples rank the worst runs by (their default).
const WORST_BY: &str = "max_cross_track_m";

/// 24 dispersed flights of the paper's S2 (no eq. 71 faults of its own)
/// with 0–2 random partial rotor failures, so `fault_count` takes the
/// values 0, 1 and 2 and some runs fail two rotors. The cross-track limit
/// (1.5 m) sits near the median of the runs' largest cross-track errors
/// (1.0–2.8 m), so about half the runs fail: rates away from 0 and 1.
const SPEC: &str = r#"name = "analyse"
seed = 16
runs = 24
scenario = "paper/s2"
sampling = "latin_hypercube"

[dispersions]
mass_scale = { dist = "uniform", low = 0.8, high = 1.2 }
wind_speed_m_s = { dist = "uniform", low = 0.0, high = 8.0 }
wind_from_deg = { dist = "uniform", low = 0.0, high = 360.0 }

[faults]
count = { dist = "int_range", low = 0, high = 2 }
which = "uniform"
severity = { dist = "uniform", low = 0.0, high = 0.5 }
onset_s = { dist = "uniform", low = 30.0, high = 190.0 }

[success]
completed = true
barrier_tolerance = 0.05
max_rrmse_pos_pct = 1.0
max_cross_track_m = 1.5
"#;

struct Flown {
    _tmp: tempfile::TempDir,
    dir: PathBuf,
    /// `campaign summary --by fault_count --json`.
    by_faults: Value,
    /// `campaign summary --by failed_rotors --json`.
    by_rotors: Value,
}

/// Flies the campaign once; the tests share it.
fn flown() -> &'static Flown {
    static FLOWN: OnceLock<Flown> = OnceLock::new();
    FLOWN.get_or_init(|| {
        let tmp = temp_dir("examples");
        let spec = tmp.path().join("analyse.toml");
        std::fs::write(&spec, SPEC).unwrap();
        let dir = tmp.path().join("c");
        gauntlet_ok(&[
            "campaign",
            "run",
            spec.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
            "--campaigns",
            repo().join("campaigns").to_str().unwrap(),
            "--json",
        ]);
        let summary = |by: &str| {
            stdout_json(&gauntlet_ok(&[
                "campaign",
                "summary",
                dir.to_str().unwrap(),
                "--by",
                by,
                "--json",
            ]))
        };
        let by_faults = summary("fault_count");
        let by_rotors = summary("failed_rotors");
        Flown {
            _tmp: tmp,
            dir,
            by_faults,
            by_rotors,
        }
    })
}

/// The built `analyse` example, copied into `into`. `cargo test` builds
/// the workspace's examples into `<profile dir>/examples/`, beside the
/// `gauntlet` binary's directory. Another cargo sharing the target
/// directory may be relinking it right now (the link replaces the file), so
/// a missing or unrunnable binary is waited for, up to two minutes, before
/// the test fails; the copy keeps the runs below from seeing a relink.
fn rust_example(into: &Path) -> PathBuf {
    let name = format!("analyse{}", std::env::consts::EXE_SUFFIX);
    let built = PathBuf::from(env!("CARGO_BIN_EXE_gauntlet"))
        .parent()
        .expect("the binary's directory")
        .join("examples")
        .join(&name);
    let copy = into.join(&name);
    wait_for(Duration::from_secs(120), "the analyse example", || {
        std::fs::copy(&built, &copy).map_err(|e| {
            format!(
                "{}: {e} (`cargo test --release --workspace` builds it, as does \
                 `cargo build --release --example analyse`)",
                built.display()
            )
        })?;
        match Command::new(&copy).arg("--help").output() {
            Ok(o) if o.status.success() => Ok(()),
            Ok(o) => Err(format!("{} --help: {}", copy.display(), o.status)),
            Err(e) => Err(format!("{}: {e}", copy.display())),
        }
    });
    copy
}

/// Runs `program args… DIR [--json]`, asserting it succeeded; its stdout.
fn run(program: &Path, args: &[&str], dir: &Path, json: bool) -> String {
    let mut cmd = Command::new(program);
    cmd.args(args).arg(dir);
    if json {
        cmd.arg("--json");
    }
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("running {}: {e}", program.display()));
    assert!(
        out.status.success(),
        "{} {args:?} failed:\n{}\n{}",
        program.display(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("UTF-8 output")
}

fn f64_of(v: &Value, what: &str) -> f64 {
    v.as_f64()
        .unwrap_or_else(|| panic!("{what} is not a number: {v}"))
}

fn assert_close(a: &Value, b: &Value, what: &str) {
    let (x, y) = (f64_of(a, what), f64_of(b, what));
    assert!(close(x, y), "{what}: {x} against the summary's {y}");
}

fn assert_interval(a: &Value, lower: f64, upper: f64, what: &str) {
    assert_close(&a[0], &Value::from(lower), &format!("{what} lower"));
    assert_close(&a[1], &Value::from(upper), &format!("{what} upper"));
}

/// A stored row's f64 cell (`support::rows` keeps f64 as bits); `None` for
/// null.
fn cell_f64(row: &Value, column: &str) -> Option<f64> {
    row[column].as_u64().map(f64::from_bits)
}

/// Checks one example's `--json` against the summary and the stored rows.
fn check(who: &str, out: &str) {
    let f = flown();
    let a: Value = serde_json::from_str(out)
        .unwrap_or_else(|e| panic!("{who}: stdout is not JSON ({e}): {out}"));
    let s = &f.by_faults;

    // The whole campaign.
    assert_eq!(a["runs"], s["runs"], "{who}: runs");
    let all = &s["all"]["success"];
    assert_eq!(a["success"]["successes"], all["count"], "{who}: successes");
    assert_eq!(a["success"]["runs"], s["runs"], "{who}: runs");
    assert_close(
        &a["success"]["rate"],
        &all["rate"],
        &format!("{who}: success rate"),
    );
    let w = &all["wilson_95"];
    assert_interval(
        &a["success"]["wilson_95"],
        f64_of(&w[0], "wilson"),
        f64_of(&w[1], "wilson"),
        &format!("{who}: success Wilson"),
    );

    // By fault count: the same groups, in the same order.
    let groups = s["groups"].as_array().unwrap();
    let mine = a["by_fault_count"].as_array().unwrap();
    assert!(
        groups.len() >= 3,
        "the campaign should have 0, 1 and 2 faults: {groups:?}"
    );
    assert!(
        groups.iter().any(|g| g["success"]["count"] != g["runs"])
            && groups.iter().any(|g| g["success"]["count"] != 0),
        "the campaign should have failures and successes: {groups:?}"
    );
    assert_eq!(mine.len(), groups.len(), "{who}: fault_count groups");
    for (m, g) in mine.iter().zip(groups) {
        let what = format!("{who}: fault_count = {}", g["key"]);
        assert_eq!(m["fault_count"], g["key"], "{what}");
        assert_eq!(m["runs"], g["runs"], "{what}: runs");
        assert_eq!(m["successes"], g["success"]["count"], "{what}: successes");
        assert_close(&m["rate"], &g["success"]["rate"], &format!("{what}: rate"));
        let w = &g["success"]["wilson_95"];
        assert_interval(
            &m["wilson_95"],
            f64_of(&w[0], "wilson"),
            f64_of(&w[1], "wilson"),
            &format!("{what}: Wilson"),
        );
    }

    // The worst runs: the summary's max and count of the metric, and the
    // stored rows with the largest values, largest first.
    let worst = &a["worst"];
    let summary_m = &s["all"]["metrics"][WORST_BY];
    assert_eq!(worst["metric"], WORST_BY, "{who}: worst-run metric");
    assert_eq!(worst["ranked"], summary_m["count"], "{who}: runs ranked");
    assert_eq!(
        worst["left_out"], summary_m["nan_count"],
        "{who}: runs left out"
    );
    let listed = worst["runs"].as_array().unwrap();
    assert_eq!(
        f64_of(&listed[0]["value"], "worst value"),
        f64_of(&summary_m["max"], "max"),
        "{who}: the worst run's value is the summary's max"
    );
    let stored = rows(&f.dir);
    let mut values: Vec<f64> = stored
        .iter()
        .filter_map(|r| cell_f64(r, WORST_BY))
        .filter(|v| !v.is_nan())
        .collect();
    values.sort_by(|x, y| y.total_cmp(x));
    assert_eq!(
        listed.len(),
        values.len().min(5),
        "{who}: worst runs listed"
    );
    for (r, expected) in listed.iter().zip(&values) {
        let index = r["run_index"].as_u64().unwrap();
        let row = stored
            .iter()
            .find(|s| s["run_index"] == index)
            .unwrap_or_else(|| panic!("{who}: run {index} is not stored"));
        let what = format!("{who}: worst run {index}");
        assert_eq!(f64_of(&r["value"], &what), *expected, "{what}: rank");
        assert_eq!(cell_f64(row, WORST_BY), Some(*expected), "{what}: value");
        for column in [
            "success",
            "outcome",
            "fault_count",
            "failed_rotors",
            "failure_reason",
        ] {
            assert_eq!(r[column], row[column], "{what}: {column}");
        }
    }

    // The rotor pairs: the summary's groups by `failed_rotors` whose key is
    // a pair, failures = runs − successes.
    let pairs: Vec<&Value> = f.by_rotors["groups"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|g| g["key"].as_array().is_some_and(|k| k.len() == 2))
        .collect();
    let mine = a["rotor_pairs"].as_array().unwrap();
    assert!(
        !pairs.is_empty(),
        "the campaign should fail some rotor pairs"
    );
    assert_eq!(mine.len(), pairs.len(), "{who}: rotor pairs");
    for (m, g) in mine.iter().zip(&pairs) {
        let what = format!("{who}: rotors {}", g["key"]);
        assert_eq!(m["rotors"], g["key"], "{what}");
        let n = g["runs"].as_u64().unwrap();
        let failures = n - g["success"]["count"].as_u64().unwrap();
        assert_eq!(m["runs"], n, "{what}: runs");
        assert_eq!(m["failures"], failures, "{what}: failures");
        assert_close(
            &m["failure_rate"],
            &Value::from(failures as f64 / n as f64),
            &format!("{what}: failure rate"),
        );
        // The failure interval is the success interval turned round.
        let w = &g["success"]["wilson_95"];
        assert_interval(
            &m["failure_wilson_95"],
            1.0 - f64_of(&w[1], "wilson"),
            1.0 - f64_of(&w[0], "wilson"),
            &format!("{what}: failure Wilson"),
        );
    }
}

/// The human-readable output has its three tables.
fn check_tables(who: &str, out: &str) {
    for heading in [
        "success by fault_count",
        "worst 5 runs by max_cross_track_m",
        "failures by rotor pair",
    ] {
        assert!(out.contains(heading), "{who}: no {heading:?} in\n{out}");
    }
}

#[test]
fn analyse_py_gives_the_summarys_numbers() {
    let python = PathBuf::from(python_with_polars());
    let script = repo().join("examples/analyse.py");
    let script = script.to_str().unwrap();
    let dir = &flown().dir;
    check("analyse.py", &run(&python, &[script], dir, true));
    check_tables("analyse.py", &run(&python, &[script], dir, false));
}

#[test]
fn analyse_rs_gives_the_summarys_numbers() {
    let tmp = temp_dir("analyse-rs");
    let example = rust_example(tmp.path());
    let dir = &flown().dir;
    check("analyse.rs", &run(&example, &[], dir, true));
    check_tables("analyse.rs", &run(&example, &[], dir, false));
}
