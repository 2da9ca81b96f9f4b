//! The served pages in a real browser: `gauntlet serve` (with a token) on
//! a free loopback port flies the README's smoke campaign, then
//! `scripts/browser-check.py` loads `/` and the campaign's report in
//! headless Chromium (Debian's `chromium`, driven by Playwright for Python,
//! `GAUNTLET_PYTHON` as `scripts/test` sets it). It fails on any console
//! error, uncaught exception or failed load, on a plot's SVG of zero size,
//! and on a plot whose drawn series are not those this test expects from
//! the campaign's data: its spec (the dispersions), its Parquet (runs,
//! successes, fault counts) and `/stats` (the metrics). It saves a
//! screenshot of each page under the test's output directory and prints
//! where. A missing Chromium or Playwright fails the test; it never skips.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

use serde_json::{json, Value};

use crate::support::server::Server;
use crate::support::{batches, python_importing, repo, temp_dir, trues};

const TOKEN: &str = "browser-test-token";

/// The CI's Python, which must import Playwright.
fn python() -> String {
    python_importing(
        "playwright.sync_api",
        "run the tests with scripts/test (its venv has playwright), or `pip install \
         playwright` into the Python GAUNTLET_PYTHON names (no `playwright install`: the \
         test drives Debian's chromium)",
    )
}

/// Chromium: `GAUNTLET_CHROMIUM`, else `chromium` on the PATH; otherwise
/// the test fails saying how to install it.
fn chromium() -> PathBuf {
    if let Some(p) = std::env::var_os("GAUNTLET_CHROMIUM") {
        let p = PathBuf::from(p);
        assert!(
            p.is_file(),
            "GAUNTLET_CHROMIUM is {}, which is not a file",
            p.display()
        );
        return p;
    }
    std::env::var_os("PATH")
        .iter()
        .flat_map(std::env::split_paths)
        .map(|d| d.join("chromium"))
        .find(|p| p.is_file())
        .unwrap_or_else(|| {
            panic!(
                "no chromium on the PATH: `apt-get install chromium` (Debian's package; scripts/test \
                 installs it when missing, as root), or set GAUNTLET_CHROMIUM to a Chromium binary"
            )
        })
}

/// The drawn-series count of every plot the report should have, by plot
/// kind in page order, as the campaign's data decides them (the report's
/// rules in the README's "Reports" section):
/// - by fault count: one plot, its one series;
/// - by variant: only with more than one variant;
/// - by dispersion: one plot per dispersed parameter of the spec;
/// - ECDFs: one per main metric with a value (the summary's metrics less
///   the wall time), one series (all runs);
/// - the scatter, with two or more dispersions: successes and failures,
///   each drawn only if there is such a run;
/// - rotor maps: one rotor faulted (a run with `fault_count` 1: one series,
///   the rotors), two (`fault_count` 2: chords and rotors);
/// - no time series (the served report re-flies nothing).
fn expected_series(
    dispersions: usize,
    variants: usize,
    metrics: &[String],
    runs: usize,
    successes: usize,
    fault_counts: &BTreeSet<u32>,
) -> Value {
    let mut e = BTreeMap::new();
    e.insert("by-fault-count", vec![1]);
    if variants > 1 {
        e.insert("by-variant", vec![1]);
    }
    if dispersions > 0 {
        e.insert("by-dispersion", vec![1; dispersions]);
    }
    if !metrics.is_empty() {
        e.insert("ecdf", vec![1; metrics.len()]);
    }
    if dispersions >= 2 {
        let drawn = usize::from(successes > 0) + usize::from(runs > successes);
        e.insert("dispersion-scatter", vec![drawn]);
    }
    if fault_counts.contains(&1) {
        e.insert("rotor-single", vec![1]);
    }
    if fault_counts.contains(&2) {
        e.insert("rotor-pairs", vec![2]);
    }
    json!(e)
}

/// The plots of one kind in a page's summary.
fn plots<'a>(page: &'a Value, kind: &'a str) -> impl Iterator<Item = &'a Value> {
    page["figures"]
        .as_array()
        .unwrap()
        .iter()
        .filter(move |f| f["kind"] == kind)
}

/// How many `tag` elements a plot's series `k` draws.
fn marks(plot: &Value, k: usize, tag: &str) -> u64 {
    plot["series"][k]["marks"][tag].as_u64().unwrap_or(0)
}

#[test]
fn the_campaign_list_and_the_report_render_in_headless_chromium() {
    // Checked first, so a machine without them fails in a second, not
    // after the campaign.
    let python = python();
    let chromium = chromium();
    let script = repo().join("scripts/browser-check.py");

    let data = temp_dir("browser");
    let server = Server::start_with(data.path(), Some(TOKEN));
    let smoke = std::fs::read_to_string(repo().join("campaigns/smoke.toml")).unwrap();
    let id = server.submit(&smoke);
    let status = server.wait(&id, "completed", Duration::from_secs(600));

    // What the report should draw, from the campaign's own data.
    let spec = &status["spec"];
    let dispersions = spec["dispersions"]
        .as_object()
        .unwrap()
        .values()
        .filter(|d| !d.is_null())
        .count();
    let variants = spec["variants"].as_array().map_or(0, Vec::len);
    let (code, pq) = server.get(&format!("/v1/campaigns/{id}/results.parquet"));
    assert_eq!(code, 200);
    let b = batches(pq);
    let runs: usize = b.iter().map(|b| b.num_rows()).sum();
    let successes = trues(&b, "success");
    let fault_counts: BTreeSet<u32> = b
        .iter()
        .flat_map(|b| {
            use arrow_array::cast::AsArray;
            b.column_by_name("fault_count")
                .unwrap()
                .as_primitive::<arrow_array::types::UInt32Type>()
                .values()
                .to_vec()
        })
        .collect();
    let stats = server.json(&format!("/v1/campaigns/{id}/stats"));
    let metrics: Vec<String> = stats["all"]["metrics"]
        .as_object()
        .unwrap()
        .iter()
        .filter(|(m, v)| *m != "wall_time_ms" && v["count"].as_u64() > Some(0))
        .map(|(m, _)| m.clone())
        .collect();
    assert_eq!(runs, 24);
    assert_eq!(dispersions, 6, "smoke.toml disperses six parameters");
    let expect = expected_series(
        dispersions,
        variants,
        &metrics,
        runs,
        successes,
        &fault_counts,
    );

    // The screenshots stay after the test, in cargo's directory for
    // integration tests' files (target/<profile>/../tmp), emptied first.
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("browser-check");
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).unwrap();
    let index_url = format!("{}/", server.base);
    let report_url = format!("{}/v1/campaigns/{id}/report", server.base);
    let run = Command::new(&python)
        .arg(&script)
        .args([&index_url, &report_url])
        .arg("--out")
        .arg(&out)
        .args(["--token", TOKEN])
        .args(["--expect-series", &expect.to_string()])
        .arg("--chromium")
        .arg(&chromium)
        .output()
        .expect("the browser check runs");
    let stdout = String::from_utf8_lossy(&run.stdout);
    let stderr = String::from_utf8_lossy(&run.stderr);
    println!(
        "browser check output (screenshots, summary.json): {}",
        out.display()
    );
    assert!(
        run.status.success(),
        "{} {} failed ({}); screenshots in {}:\n{stderr}\n{stdout}",
        python,
        script.display(),
        run.status,
        out.display()
    );
    let summary: Value = serde_json::from_str(&stdout)
        .unwrap_or_else(|e| panic!("the check's stdout is not JSON ({e}): {stdout}"));
    assert_eq!(summary["ok"], true, "{summary}");
    let pages = summary["pages"].as_array().unwrap();
    assert_eq!(pages.len(), 2, "{summary}");
    for page in pages {
        assert_eq!(page["status"], 200, "{page}");
        assert_eq!(page["console_errors"], json!([]), "{page}");
        let shot = PathBuf::from(page["screenshot"].as_str().unwrap());
        let png = std::fs::read(&shot).unwrap();
        assert!(
            png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 1000,
            "{} is not a PNG screenshot",
            shot.display()
        );
        println!("screenshot of {}: {}", page["url"], shot.display());
    }

    // `/`: the campaign's row links its report; no plot.
    let index = &pages[0];
    assert_eq!(index["title"], "Gauntlet campaigns");
    let report_link = format!("/v1/campaigns/{id}/report");
    assert!(
        index["links"]
            .as_array()
            .unwrap()
            .iter()
            .any(|l| l == report_link.as_str()),
        "{index}"
    );
    assert_eq!(index["figures"], json!([]));

    // The report: every plot the data calls for (the script held the
    // drawn series to `expect`), and the marks of those whose number
    // follows from the data.
    let report = &pages[1];
    assert_eq!(
        report["title"],
        format!("Gauntlet report: campaign {id}").as_str()
    );
    let figures = report["figures"].as_array().unwrap();
    let planned: usize = expect
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_array().unwrap().len())
        .sum();
    assert_eq!(figures.len(), planned, "{report}");
    for f in figures {
        assert!(f["svg"]["width"].as_f64() > Some(0.0), "{f}");
        assert!(f["svg"]["height"].as_f64() > Some(0.0), "{f}");
    }
    // By fault count: one dot (and its interval bar) per fault count flown.
    let by_faults: Vec<&Value> = plots(report, "by-fault-count").collect();
    assert_eq!(
        marks(by_faults[0], 0, "circle"),
        fault_counts.len() as u64,
        "{:?}",
        by_faults[0]
    );
    // By dispersion: one dot per quantile bin, B = clamp(⌊n/30⌋, 2, 10)
    // (the smoke campaign's values are continuous: no tied edges merge).
    let bins = (runs / 30).clamp(2, 10) as u64;
    for f in plots(report, "by-dispersion") {
        assert_eq!(marks(f, 0, "circle"), bins, "{f}");
    }
    // ECDFs: one line each, of exactly the metrics /stats has values of.
    let mut titles = BTreeSet::new();
    for f in plots(report, "ecdf") {
        assert_eq!(marks(f, 0, "polyline"), 1, "{f}");
        titles.insert(f["title"].as_str().unwrap().to_string());
    }
    let want: BTreeSet<String> = metrics.iter().map(|m| format!("ECDF of {m}")).collect();
    assert_eq!(titles, want);
    // The scatter: one circle per run, successes then failures.
    let scatter: Vec<&Value> = plots(report, "dispersion-scatter").collect();
    assert_eq!(marks(scatter[0], 0, "circle"), successes as u64);
    assert_eq!(marks(scatter[0], 1, "circle"), (runs - successes) as u64);
}
