//! Campaigns end to end through the real binary: determinism across thread
//! counts, replay, kill -9 and resume, Ctrl-C, bad specs.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::support::{gauntlet, gauntlet_ok, repo, rows, spawn_until_parts, stdout_json, temp_dir};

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

#[test]
fn same_parquet_content_at_one_and_two_threads_and_replay_matches() {
    let base = temp_dir("threads");
    let spec = short_spec(base.path(), 20);
    let (one, two) = (base.path().join("one"), base.path().join("two"));
    for (dir, threads) in [(&one, "1"), (&two, "2")] {
        gauntlet_ok(&[
            "campaign",
            "run",
            spec.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
            "--threads",
            threads,
        ]);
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
        let out = gauntlet_ok(&[
            "campaign",
            "replay",
            one.to_str().unwrap(),
            "--run",
            k,
            "--json",
        ]);
        assert_eq!(stdout_json(&out)["identical_to_stored"], true, "run {k}");
    }
}

/// Starts `campaign run` on 2 threads and returns once its first complete
/// part exists (panics if none appears within 120 s).
fn run_until_first_part(spec: &Path, dir: &Path) -> std::process::Child {
    let args = [
        "campaign",
        "run",
        spec.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ];
    spawn_until_parts(&[&args[..], &["--threads", "2"]].concat(), dir, 1)
}

#[test]
fn kill_9_mid_campaign_then_resume_records_every_run_once() {
    let base = temp_dir("kill");
    let spec = short_spec(base.path(), 600);
    let dir = base.path().join("c");
    let mut child = run_until_first_part(&spec, &dir);
    child.kill().unwrap(); // SIGKILL, without warning
    child.wait().unwrap();
    let before = rows(&dir).len();
    assert!(
        before > 0 && before < 600,
        "killed with {before} runs recorded"
    );
    gauntlet_ok(&[
        "campaign",
        "resume",
        dir.to_str().unwrap(),
        "--threads",
        "2",
    ]);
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
    gauntlet_ok(&["campaign", "resume", dir.to_str().unwrap()]);
    assert_eq!(listing(&dir), parts_before);
    assert_eq!(
        std::fs::read_to_string(dir.join("campaign.json")).unwrap(),
        meta_before
    );
}

#[test]
fn ctrl_c_stops_cleanly_keeping_finished_runs() {
    let base = temp_dir("sigint");
    let spec = short_spec(base.path(), 600);
    let dir = base.path().join("c");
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
    gauntlet_ok(&["campaign", "resume", dir.to_str().unwrap()]);
    assert_eq!(rows(&dir).len(), 600);
}

#[test]
fn summary_reports_success_with_intervals_grouped() {
    let base = temp_dir("summary");
    let spec = short_spec(base.path(), 12);
    let dir = base.path().join("c");
    gauntlet_ok(&[
        "campaign",
        "run",
        spec.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    let out = gauntlet_ok(&[
        "campaign",
        "summary",
        dir.to_str().unwrap(),
        "--by",
        "fault_count",
        "--clopper-pearson",
        "--json",
    ]);
    let v = stdout_json(&out);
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
}

#[test]
fn bad_specs_say_what_is_wrong() {
    let base = temp_dir("bad");
    let base = base.path();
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
}

/// A Float64 cell of [`rows`] (which keeps their bits, for exact comparisons).
fn f64_of(v: &serde_json::Value) -> f64 {
    f64::from_bits(v.as_u64().expect("a Float64 cell"))
}

/// The `margin` column (issue #18): on the smoke campaign with a
/// cross-track limit of 2.2 m added to its criteria (completed, barriers
/// within 0.05, RRMSE(p) ≤ 1 %; every one of its 24 flights meets those,
/// and they stray 1.7–3.0 m), negative exactly on the failed runs, and
/// with a chosen `[margin]` the metric's normalised distance to its limit,
/// recomputed here from the row's own column.
#[test]
fn the_margin_is_negative_exactly_on_failures_and_can_be_chosen() {
    let base = temp_dir("margin");
    let dir = base.path().join("smoke");
    let smoke = base.path().join("smoke.toml");
    let text = std::fs::read_to_string(repo().join("campaigns/smoke.toml")).unwrap();
    assert!(
        text.trim_end().ends_with("max_rrmse_pos_pct = 1.0"),
        "[success] comes last"
    );
    std::fs::write(&smoke, format!("{text}max_cross_track_m = 2.2\n")).unwrap();
    crate::support::run_spec(&smoke, &dir);
    let all = rows(&dir);
    let failed = all.iter().filter(|r| r["success"] == false).count();
    assert!(
        failed > 0 && failed < all.len(),
        "{failed} of {} failed",
        all.len()
    );
    for r in &all {
        let m = f64_of(&r["margin"]);
        assert!(
            (-1.0..=1.0).contains(&m),
            "run {}: margin {m}",
            r["run_index"]
        );
        assert_eq!(
            m < 0.0,
            r["success"] == false,
            "run {}: margin {m}, {r}",
            r["run_index"]
        );
        if r["outcome"] != "completed" {
            assert_eq!(m, -1.0);
        }
    }
    // Chosen: the cross-track error below 3 m, scale 3 m.
    let spec = short_spec(base.path(), 8);
    let text = std::fs::read_to_string(&spec).unwrap();
    std::fs::write(
        &spec,
        format!("{text}\n[margin]\nmetric = \"max_cross_track_m\"\nbelow = 3.0\n"),
    )
    .unwrap();
    let chosen = base.path().join("chosen");
    gauntlet_ok(&[
        "campaign",
        "run",
        spec.to_str().unwrap(),
        "--out",
        chosen.to_str().unwrap(),
    ]);
    for r in rows(&chosen) {
        let m = f64_of(&r["margin"]);
        if r["outcome"] == "completed" {
            let x = f64_of(&r["max_cross_track_m"]);
            assert!(
                (m - (3.0 - x) / 3.0).abs() < 1e-12,
                "margin {m}, cross-track {x}"
            );
        } else {
            assert_eq!(m, -1.0);
        }
    }
    // A metric that does not exist names the field.
    std::fs::write(
        &spec,
        format!("{text}\n[margin]\nmetric = \"max_crosstrack\"\nbelow = 3.0\n"),
    )
    .unwrap();
    let out = gauntlet(&[
        "campaign",
        "run",
        spec.to_str().unwrap(),
        "--out",
        base.path().join("bad").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("margin.metric") && err.contains("max_crosstrack"),
        "{err}"
    );
}

/// Output into a pipe whose reader is gone (`gauntlet campaign schema |
/// head -1` once head has exited) ends the process by SIGPIPE, as it ends
/// `cat`, with nothing on stderr — not a `println!` panic. The pipe's read
/// end is closed before the process starts, so its first write meets it.
#[test]
fn a_closed_pipe_ends_the_output_quietly() {
    use std::os::unix::process::ExitStatusExt;
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_gauntlet"))
        .args(["campaign", "schema"])
        .stdout(writer)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    // 13: SIGPIPE on Linux (signal(7)).
    assert_eq!(out.status.signal(), Some(13), "{:?}: {stderr}", out.status);
}
