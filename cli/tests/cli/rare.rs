//! `[rare_event]` campaigns from the command line (issue #18): real flights
//! of a 4 s stretch of campaigns/rare/hover-gust (a rotor fault and a gust
//! in S2's air), flown by subset simulation; summary presents the estimate,
//! the i.i.d. statistics refuse the campaign, any run replays alone, kill -9
//! and resume give the rows of an uninterrupted run, bad input names its
//! field.

use std::path::{Path, PathBuf};
use std::process::Command;

use super::support::{gauntlet, gauntlet_ok, repo, rows, spawn_until_parts, stdout_json, temp_dir};

/// Half the flights lose one rotor: two fault strata.
const NONE_OR_ONE_FAULT: &str =
    "count = { dist = \"choice\", values = [0, 1], weights = [0.5, 0.5] }";

/// Every flight loses one rotor: one fault stratum.
const ONE_FAULT: &str = "count = { dist = \"fixed\", value = 1 }";

/// A campaigns directory holding `short.toml` (hover-gust cut to 4 s) and
/// a spec `spec.toml` with `rare` as its `[rare_event]` table and failure
/// beyond `limit_m` from the hover point, half the flights losing a rotor.
fn setup(base: &Path, runs: u64, limit_m: f64, rare: &str) -> (PathBuf, PathBuf) {
    setup_with_faults(base, runs, limit_m, NONE_OR_ONE_FAULT, rare)
}

/// [`setup`] with `count` as the `[faults]` count.
fn setup_with_faults(
    base: &Path,
    runs: u64,
    limit_m: f64,
    count: &str,
    rare: &str,
) -> (PathBuf, PathBuf) {
    let campaigns = base.join("campaigns");
    std::fs::create_dir_all(&campaigns).unwrap();
    let hover = repo().join("campaigns/rare/hover-gust.toml");
    std::fs::write(
        campaigns.join("short.toml"),
        format!(
            "base = {:?}\nname = \"short\"\nduration_s = 4.0\n",
            hover.to_str().unwrap()
        ),
    )
    .unwrap();
    let spec = base.join("spec.toml");
    std::fs::write(
        &spec,
        format!(
            "name = \"rare-cli\"\nseed = 5\nruns = {runs}\nscenario = \"short\"\n\
             [dispersions]\n\
             mass_scale = {{ dist = \"uniform\", low = 0.8, high = 1.2 }}\n\
             gust_horizontal_amplitude_m_s = {{ dist = \"uniform\", low = 10.0, high = 30.0 }}\n\
             gust_horizontal_from_deg = {{ dist = \"uniform\", low = 0.0, high = 360.0 }}\n\
             gust_horizontal_onset_s = {{ dist = \"uniform\", low = 0.5, high = 2.0 }}\n\
             gust_horizontal_duration_s = {{ dist = \"fixed\", value = 2.0 }}\n\
             [faults]\n{count}\n\
             onset_s = {{ dist = \"uniform\", low = 0.5, high = 2.0 }}\n\
             [margin]\nmetric = \"max_cross_track_m\"\nbelow = {limit_m}\n\
             [rare_event]\n{rare}\n"
        ),
    )
    .unwrap();
    (campaigns, spec)
}

const SS: &str = "method = \"subset_simulation\"\nn_per_level = 100\np0 = 0.1";

fn run(spec: &Path, campaigns: &Path, out: &Path) {
    gauntlet_ok(&[
        "campaign",
        "run",
        spec.to_str().unwrap(),
        "--campaigns",
        campaigns.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--threads",
        "2",
    ]);
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn a_subset_simulation_campaign_reports_its_estimate_and_refuses_iid_statistics() {
    let base = temp_dir("rare-cli");
    // 1.5 m from the hover point: reached by a few per cent of 4 s flights,
    // so the estimator converges within its levels.
    let (campaigns, spec) = setup(base.path(), 1200, 1.5, SS);
    let dir = base.path().join("c");
    run(&spec, &campaigns, &dir);
    let summary = gauntlet_ok(&["campaign", "summary", dir.to_str().unwrap(), "--json"]);
    let s = stdout_json(&summary);
    let r = &s["rare_event"];
    assert_eq!(r["method"], "subset_simulation");
    assert_eq!(r["finished"], true);
    // Two strata (no fault, one fault), each half the probability.
    let strata = r["strata"].as_array().unwrap();
    assert_eq!(strata.len(), 2);
    assert_eq!(strata[1]["probability"], 0.5);
    let runs = r["runs"].as_u64().unwrap();
    assert!(runs <= 1200 && runs >= 200, "{runs}");
    assert_eq!(rows(&dir).len() as u64, runs);
    // The headline is the estimator's p̂ = Σ P_s p̂_s, never the failing
    // fraction of the runs (which the estimator pushes towards failure).
    let p: f64 = strata
        .iter()
        .map(|st| st["probability"].as_f64().unwrap() * st["p"].as_f64().unwrap_or(0.0))
        .sum();
    let informative = r["uninformative_probability"].as_f64().unwrap() == 0.0;
    if informative {
        assert!(
            (r["p_fail"].as_f64().unwrap() / p - 1.0).abs() < 1e-12,
            "{r}"
        );
    }
    let all = rows(&dir);
    let failing = all
        .iter()
        .filter(|row| f64::from_bits(row["margin"].as_u64().unwrap()) < 0.0)
        .count() as f64
        / all.len() as f64;
    assert!(
        !s.to_string().contains("success"),
        "no success rate of the runs: {s}"
    );
    let text =
        String::from_utf8(gauntlet_ok(&["campaign", "summary", dir.to_str().unwrap()]).stdout)
            .unwrap();
    assert!(
        text.contains("subset simulation") && text.contains("p_fail"),
        "{text}"
    );
    assert!(text.contains("stratum 1: 1 rotor(s) failed"), "{text}");
    assert!(failing > 0.0);
    // scripts/rare_estimate.py recomputes each stratum's p from the
    // Parquet alone (polars, no Gauntlet code), as README shows.
    let python = super::support::python_with_polars();
    let script = repo().join("scripts/rare_estimate.py");
    let out = Command::new(&python)
        .arg(&script)
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let outside: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for (ours, theirs) in strata.iter().zip(outside["strata"].as_array().unwrap()) {
        let (a, b) = (ours["p"].as_f64().unwrap(), theirs["p"].as_f64().unwrap());
        assert!(
            (a - b).abs() <= 1e-12 * a.abs().max(1e-300),
            "stratum {}: summary {a} vs script {b}",
            ours["stratum"]
        );
        assert_eq!(ours["runs"], theirs["runs"]);
    }
    // Statistics that assume i.i.d. runs refuse it, exit code 2 (compare
    // and report present its estimate instead: cli/tests/cli/compare_rare.rs).
    for args in [
        vec![
            "campaign",
            "summary",
            dir.to_str().unwrap(),
            "--by",
            "fault_count",
        ],
        vec!["campaign", "sensitivity", dir.to_str().unwrap()],
    ] {
        let out = gauntlet(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        let e = stderr(&out);
        assert!(
            e.contains("rare_event") || e.contains("[rare_event]"),
            "{args:?}: {e}"
        );
    }
    // Any run replays alone from its row, bit for bit.
    for k in ["0", "150", &(runs - 1).to_string()] {
        let out = gauntlet_ok(&[
            "campaign",
            "replay",
            dir.to_str().unwrap(),
            "--run",
            k,
            "--json",
        ]);
        assert_eq!(stdout_json(&out)["identical_to_stored"], true, "run {k}");
    }
    // It cannot be sharded: each round depends on the last.
    let out = gauntlet(&[
        "campaign",
        "shard",
        spec.to_str().unwrap(),
        "--campaigns",
        campaigns.to_str().unwrap(),
        "--out",
        base.path().join("s").to_str().unwrap(),
        "--index",
        "0",
        "--of",
        "2",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("cannot be sharded"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn kill_9_then_resume_gives_the_rows_of_an_uninterrupted_run() {
    let base = temp_dir("rare-kill");
    // A limit no flight reaches: the estimator spends its whole budget
    // (2 000 runs, several seconds), and ends without an estimate.
    let (campaigns, spec) = setup(base.path(), 2000, 500.0, SS);
    let whole = base.path().join("whole");
    run(&spec, &campaigns, &whole);
    let cut = base.path().join("cut");
    let mut child = spawn_until_parts(
        &[
            "campaign",
            "run",
            spec.to_str().unwrap(),
            "--campaigns",
            campaigns.to_str().unwrap(),
            "--out",
            cut.to_str().unwrap(),
            "--threads",
            "2",
        ],
        &cut,
        3,
    );
    child.kill().unwrap();
    child.wait().unwrap();
    let before = rows(&cut).len();
    assert!(before > 0 && before < 2000, "killed with {before} runs");
    gauntlet_ok(&[
        "campaign",
        "resume",
        cut.to_str().unwrap(),
        "--threads",
        "1",
    ]);
    let strip = |v: Vec<serde_json::Value>| -> Vec<serde_json::Value> {
        let mut v: Vec<serde_json::Value> = v
            .into_iter()
            .map(|mut r| {
                r.as_object_mut().unwrap().remove("campaign_id");
                r
            })
            .collect();
        v.sort_by_key(|r| r["run_index"].as_u64());
        v
    };
    let (a, b) = (strip(rows(&whole)), strip(rows(&cut)));
    assert_eq!(a.len(), b.len());
    assert!(
        a == b,
        "the resumed campaign's rows differ from the uninterrupted one's"
    );
    let (sa, sb) = (
        stdout_json(&gauntlet_ok(&[
            "campaign",
            "summary",
            whole.to_str().unwrap(),
            "--json",
        ])),
        stdout_json(&gauntlet_ok(&[
            "campaign",
            "summary",
            cut.to_str().unwrap(),
            "--json",
        ])),
    );
    assert_eq!(sa["rare_event"], sb["rare_event"]);
    // No estimate: the interval is [0, 1] and says so.
    assert_eq!(sa["rare_event"]["upper95"], 1.0);
    assert_eq!(sa["rare_event"]["uninformative_probability"], 1.0);
}

#[test]
fn bad_rare_event_specs_name_their_field_and_exit_2() {
    let base = temp_dir("rare-bad");
    for (rare, field) in [
        (
            "method = \"subset_simulation\"\nn_per_level = 100\np0 = 0.8",
            "rare_event.p0",
        ),
        (
            "method = \"subset_simulation\"\nn_per_level = 15\np0 = 0.1",
            "rare_event.n_per_level",
        ),
        (
            "method = \"importance_sampling\"\nn_per_stage = 100\np0 = 0.1",
            "rare_event.p0",
        ),
        // serde names the value and the allowed ones, the location the key.
        (
            "method = \"bisection\"",
            "expected `subset_simulation` or `importance_sampling` (line 18",
        ),
    ] {
        let (campaigns, spec) = setup(base.path(), 1000, 3.0, rare);
        let out = gauntlet(&[
            "campaign",
            "run",
            spec.to_str().unwrap(),
            "--campaigns",
            campaigns.to_str().unwrap(),
            "--out",
            base.path().join("never").to_str().unwrap(),
        ]);
        assert_eq!(out.status.code(), Some(2), "{rare}: {}", stderr(&out));
        assert!(stderr(&out).contains(field), "{rare}: {}", stderr(&out));
        assert!(
            !base.path().join("never").exists(),
            "nothing written for {rare}"
        );
    }
    // sampling = "sobol" with a method.
    let (campaigns, spec) = setup(base.path(), 1000, 3.0, SS);
    let text = std::fs::read_to_string(&spec).unwrap().replace(
        "scenario = \"short\"\n",
        "scenario = \"short\"\nsampling = \"sobol\"\n",
    );
    std::fs::write(&spec, text).unwrap();
    let out = gauntlet(&[
        "campaign",
        "run",
        spec.to_str().unwrap(),
        "--campaigns",
        campaigns.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("sampling") && stderr(&out).contains("sobol"),
        "{}",
        stderr(&out)
    );
}

/// scripts/rare_repeat.py flies the spec under seeds FIRST.. and prints,
/// per repetition, what that campaign's own summary says (p̂, interval,
/// whether it holds the reference) and their mean; a second call reads the
/// finished repetitions instead of flying them again.
#[test]
fn rare_repeat_reports_each_repetition_as_its_summary_does() {
    let base = temp_dir("rare-repeat");
    let (campaigns, spec) = setup_with_faults(
        base.path(),
        400,
        1.5,
        ONE_FAULT,
        "method = \"importance_sampling\"\nn_per_stage = 100",
    );
    let out = base.path().join("reps");
    let reference = 0.02;
    let repeat = || {
        let o = Command::new(super::support::python_with_polars())
            .arg(repo().join("scripts/rare_repeat.py"))
            .arg(&spec)
            .args(["--reps", "3", "--first-seed", "11", "--reference", "0.02"])
            .args(["--gauntlet", env!("CARGO_BIN_EXE_gauntlet")])
            .arg("--campaigns")
            .arg(&campaigns)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        String::from_utf8(o.stdout).unwrap()
    };
    let text = repeat();
    let cell = |line: &str, i: usize| line.split('|').nth(i + 1).unwrap().trim().to_string();
    let mut ps = Vec::new();
    for seed in 11..14 {
        let dir = out.join(format!("seed-{seed}"));
        let s = stdout_json(&gauntlet_ok(&[
            "campaign",
            "summary",
            dir.to_str().unwrap(),
            "--json",
        ]));
        let st = &s["rare_event"]["strata"][0];
        let (p, lo, hi) = (
            st["p"].as_f64().unwrap(),
            st["lower95"].as_f64().unwrap(),
            st["upper95"].as_f64().unwrap(),
        );
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("| {seed} |")))
            .unwrap_or_else(|| panic!("no row for seed {seed}: {text}"));
        let printed: f64 = cell(line, 1).parse().unwrap();
        assert!((printed / p - 1.0).abs() < 1e-3, "{line} vs p = {p}");
        let holds = if lo <= reference && reference <= hi {
            "yes"
        } else {
            "no"
        };
        assert_eq!(cell(line, 6), holds, "{line}");
        ps.push(p);
    }
    assert!(
        ps[0] != ps[1] && ps[1] != ps[2],
        "three seeds, three estimates: {ps:?}"
    );
    let mean = ps.iter().sum::<f64>() / 3.0;
    let printed: f64 = text
        .split("mean p̂ ")
        .nth(1)
        .and_then(|t| t.split_whitespace().next())
        .unwrap()
        .parse()
        .unwrap();
    assert!((printed / mean - 1.0).abs() < 1e-3, "{text}");
    // Finished repetitions are read, not flown again.
    let parts = |seed: u32| {
        std::fs::read_dir(out.join(format!("seed-{seed}/runs")))
            .unwrap()
            .count()
    };
    let before: Vec<usize> = (11..14).map(parts).collect();
    assert_eq!(repeat(), text);
    assert_eq!((11..14).map(parts).collect::<Vec<_>>(), before);
}
