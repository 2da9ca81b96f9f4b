//! `gauntlet search` end to end on real flights of the paper's S3: every
//! flight a row, the worst run replayed bit for bit from the directory,
//! the centres a TOML table, `campaign summary` giving the search's report,
//! and bad flags refused with exit code 2 naming the flag.

use std::path::{Path, PathBuf};

use gauntlet_campaign::spec_file::{parse_spec, resolve, SpecFormat};
use gauntlet_engine::campaign::rare_event::RareMethod;

use crate::support::{gauntlet, gauntlet_ok, repo, rows, stdout_json, temp_dir};

/// S3 (its own eq. 71 faults, one stratum) with the smoke campaign's
/// criteria and a cross-track limit of 2.5 m (S3 flies within 2.2 m in
/// calm air; without the limit every flight of the box succeeds), and a
/// dispersed mass and steady wind: 3 inputs, so a CMA-ES generation is 7
/// flights. Its `runs` (the importance-sampling budget) is
/// below the search's 42 flights, which replay must accept all the same.
fn spec(dir: &Path, rare_event: bool) -> PathBuf {
    let path = dir.join(if rare_event {
        "search.toml"
    } else {
        "plain.toml"
    });
    let rare = if rare_event {
        // Three inputs, no turbulence coordinates: a CMA-ES generation of 7.
        "[rare_event]\nmethod = \"importance_sampling\"\nn_per_stage = 10\nturbulence_block_s = 0.0\n"
    } else {
        ""
    };
    std::fs::write(
        &path,
        format!(
            r#"name = "s3-search"
seed = 41
runs = 30
scenario = "paper/s3"

[dispersions]
mass_scale = {{ dist = "uniform", low = 0.8, high = 1.2 }}
wind_speed_m_s = {{ dist = "uniform", low = 0.0, high = 8.0 }}
wind_from_deg = {{ dist = "uniform", low = 0.0, high = 360.0 }}

[success]
completed = true
barrier_tolerance = 0.05
max_rrmse_pos_pct = 1.0
max_cross_track_m = 2.5

{rare}"#
        ),
    )
    .unwrap();
    path
}

fn campaigns() -> String {
    repo().join("campaigns").to_string_lossy().into_owned()
}

#[test]
fn a_search_of_s3_writes_replayable_rows_modes_and_centres() {
    let base = temp_dir("search");
    let with = spec(base.path(), true);
    let out = base.path().join("found");
    let centres = base.path().join("centres.toml");
    let o = gauntlet_ok(&[
        "search",
        with.to_str().unwrap(),
        "--budget",
        "42",
        "--out",
        out.to_str().unwrap(),
        "--centres-out",
        centres.to_str().unwrap(),
        "--campaigns",
        &campaigns(),
        "--threads",
        "2",
        "--json",
    ]);
    let report = &stdout_json(&o)["search"];
    let evaluations = report["evaluations"].as_u64().unwrap();
    // 21 flights per goal, three generations of 7 each.
    assert_eq!(evaluations, 42, "{report:#}");
    let all = rows(&out);
    assert_eq!(all.len() as u64, evaluations);
    let failed = all
        .iter()
        .filter(|r| f64::from_bits(r["margin"].as_u64().unwrap()) < 0.0)
        .count() as u64;
    assert_eq!(failed, report["failures"].as_u64().unwrap());
    assert!(failed > 0, "the search found no failure: {report:#}");
    // The worst run and the last, flown again from the directory alone.
    let worst = report["worst"]["run_index"].as_u64().unwrap().to_string();
    for run in [worst.as_str(), "41"] {
        let replay = gauntlet_ok(&["campaign", "replay", out.to_str().unwrap(), "--run", run]);
        let said = String::from_utf8_lossy(&replay.stdout);
        assert!(
            said.contains("identical to the stored row"),
            "run {run}: {said}"
        );
    }
    // The centres: one per failure mode, a [rare_event] table that pasted
    // into the spec (without its own) makes a valid importance-sampling
    // campaign over the same inputs.
    let fragment = std::fs::read_to_string(&centres).unwrap();
    let plain = std::fs::read_to_string(spec(base.path(), false)).unwrap();
    let pasted = parse_spec(&format!("{plain}\n{fragment}"), SpecFormat::Toml)
        .unwrap_or_else(|e| panic!("{e}: {fragment}"));
    let rare = pasted.rare_event.clone().unwrap();
    assert_eq!(rare.method, RareMethod::ImportanceSampling);
    assert_eq!(rare.n_per_stage, Some(10));
    let c = rare.centres.unwrap();
    assert_eq!(c.len(), report["modes"].as_array().unwrap().len());
    assert!(c.iter().all(|p| p.len() == 3));
    resolve(pasted, &repo().join("campaigns")).expect("the IS spec is valid");
    // `campaign summary` gives the search's report, not an estimate.
    let s = gauntlet_ok(&["campaign", "summary", out.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&s.stdout);
    assert!(text.contains("worst case: run"), "{text}");
    assert!(text.contains("failure mode"), "{text}");
    let j = stdout_json(&gauntlet_ok(&[
        "campaign",
        "summary",
        out.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(&j["search"], report);
    assert_eq!(j["status"], "completed");
}

#[test]
fn bad_search_flags_exit_2_naming_the_flag() {
    let base = temp_dir("search-bad");
    let with = spec(base.path(), true);
    let without = spec(base.path(), false);
    let c = campaigns();
    let run = |spec: &Path, extra: &[&str]| {
        let out = base.path().join(format!("out-{}", extra.join("_")));
        let mut args = vec![
            "search",
            spec.to_str().unwrap(),
            "--campaigns",
            &c,
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = gauntlet(&args.iter().map(|s| &**s).collect::<Vec<_>>());
        assert!(!out.exists(), "{out:?} was created by a refused search");
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    for (spec, extra, named) in [
        (&with, &["--objective", "speed"][..], "--objective"),
        (&with, &["--mode", "median"][..], "--mode"),
        (&with, &["--budget", "0"][..], "--budget"),
        (&with, &["--budget", "13"][..], "--budget 13"),
        (&with, &["--budget=-4"][..], "--budget"),
        (&without, &["--budget", "40"][..], "[rare_event]"),
    ] {
        let (code, stderr) = run(spec, extra);
        assert_eq!(code, Some(2), "{extra:?}: {stderr}");
        assert!(stderr.contains(named), "{extra:?}: {stderr}");
    }
}
