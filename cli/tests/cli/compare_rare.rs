//! `gauntlet compare` and `gauntlet report` on `[rare_event]` campaigns
//! (issue #18 item 4), end to end on real flights: small subset
//! simulations (about 1000 runs, 5 s each campaign) of a 4 s hover whose
//! margin is the altitude error, one with the paper's dynamic allocation,
//! one with static allocation, which leaves a faulted rotor to the inner
//! loop and fails about ten times as often. The comparison presents
//! each side's estimator's p̂ (recomputed here from `campaign summary
//! --json`), tests the ratio by the log-normal model (recomputed here),
//! runs none of the i.i.d. tests and says so; the report presents the
//! estimate and never the runs' failure fraction.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use serde_json::Value;

use super::support::{gauntlet, gauntlet_ok, rows, stdout_json, temp_dir};

/// 4 s hovers, mass and wind dispersed, no fault or one rotor losing part
/// of its effectiveness; failure = an altitude MAE above [`LIMIT`] m.
fn spec(name: &str, seed: u64, controller: &str, rare: &str) -> String {
    format!(
        r#"name = "{name}"
seed = {seed}
runs = 1600

[scenario]
name = "short-hover"
duration_s = 4.0
trajectory = {{ kind = "hover", north_m = 0.0, east_m = 0.0, altitude_m = 30.0, yaw_deg = 0.0 }}
{controller}

[dispersions]
mass_scale = {{ dist = "uniform", low = 0.85, high = 1.2 }}
wind_speed_m_s = {{ dist = "uniform", low = 0.0, high = 8.0 }}
wind_from_deg = {{ dist = "uniform", low = 0.0, high = 360.0 }}

[faults]
count = {{ dist = "choice", values = [0, 1], weights = [0.5, 0.5] }}
severity = {{ dist = "uniform", low = 0.0, high = 0.3 }}
onset_s = {{ dist = "uniform", low = 0.5, high = 2.0 }}

[margin]
metric = "mae_z_m"
below = LIMIT

{rare}
"#
    )
}

/// p_fail ≈ 4e-3 with the paper's controller: three levels per stratum.
const LIMIT: &str = "0.04";
const SS: &str = "[rare_event]\nmethod = \"subset_simulation\"\nn_per_level = 200\np0 = 0.1";
const WORSE: &str = "[scenario.controller]\nallocation = \"static\"";

struct Flown {
    _tmp: tempfile::TempDir,
    root: PathBuf,
}

fn fly(root: &Path, name: &str, text: &str) -> String {
    let path = root.join(format!("{name}.toml"));
    std::fs::write(&path, text.replace("LIMIT", LIMIT)).unwrap();
    let out = root.join(name);
    gauntlet_ok(&[
        "campaign",
        "run",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--threads",
        "2",
        "--json",
    ]);
    out.to_str().unwrap().to_string()
}

/// Flown once for every test: the baseline (seed 1), the same spec again
/// under another seed, the worse controller, and a plain Monte Carlo
/// campaign of 400 runs of the baseline's distribution.
fn flown() -> &'static Flown {
    static FLOWN: OnceLock<Flown> = OnceLock::new();
    FLOWN.get_or_init(|| {
        let tmp = temp_dir("compare-rare");
        let root = tmp.path().to_path_buf();
        fly(&root, "base", &spec("base", 1, "", SS));
        fly(&root, "again", &spec("again", 2, "", SS));
        fly(&root, "worse", &spec("worse", 1, WORSE, SS));
        let plain = spec("plain", 3, "", "").replace("runs = 1600", "runs = 400");
        fly(&root, "plain", &plain);
        Flown { _tmp: tmp, root }
    })
}

fn dir(name: &str) -> String {
    flown().root.join(name).to_str().unwrap().to_string()
}

fn summary(name: &str) -> Value {
    stdout_json(&gauntlet_ok(&["campaign", "summary", &dir(name), "--json"]))["rare_event"].clone()
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Φ(−z) = erfc(z/√2)/2, independent of the comparison's code.
fn upper_tail(z: f64) -> f64 {
    0.5 * erfc(z / std::f64::consts::SQRT_2)
}

/// erfc by Numerical Recipes' Chebyshev fit (relative error < 1.2e-7), so
/// the test needs no statistics crate.
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// The raw failing fraction of a campaign's runs (what must not be shown).
fn raw_fraction(name: &str) -> f64 {
    let all = rows(Path::new(&dir(name)));
    let failing = all
        .iter()
        .filter(|r| f64::from_bits(r["margin"].as_u64().unwrap()) < 0.0)
        .count();
    failing as f64 / all.len() as f64
}

#[test]
fn a_worse_controller_is_a_regression_by_its_estimated_failure_probability() {
    let (b, w) = (summary("base"), summary("worse"));
    let (pb, db) = (b["p_fail"].as_f64().unwrap(), b["cov"].as_f64().unwrap());
    let (pc, dc) = (w["p_fail"].as_f64().unwrap(), w["cov"].as_f64().unwrap());
    assert_eq!(b["uninformative_probability"], 0.0, "{b}");
    assert_eq!(w["uninformative_probability"], 0.0, "{w}");
    let out = gauntlet(&["compare", &dir("base"), &dir("worse"), "--json"]);
    let c = stdout_json(&out);
    assert_eq!(out.status.code(), Some(1), "{c:#}");
    assert_eq!(c["verdict"], "regression");
    let f = &c["failure_probability"];
    // Each side is its estimator's p̂, the very number the summary prints.
    assert_eq!(f["baseline"]["p"].as_f64(), Some(pb));
    assert_eq!(f["candidate"]["p"].as_f64(), Some(pc));
    assert_eq!(f["baseline"]["estimator"], "subset_simulation");
    // The ratio test, recomputed from the two summaries.
    let lr = (pc / pb).ln();
    let se = ((1.0 + dc * dc).ln() + (1.0 + db * db).ln()).sqrt();
    let t = &f["ratio_test"];
    assert!(
        (t["ratio"].as_f64().unwrap() / (pc / pb) - 1.0).abs() < 1e-12,
        "{t}"
    );
    assert!(
        (t["log_se"].as_f64().unwrap() / se - 1.0).abs() < 1e-12,
        "{t}"
    );
    let p = upper_tail(lr / se);
    assert!(
        (t["p_value"].as_f64().unwrap() - p).abs() < 1e-6 + 1e-4 * p,
        "{t} vs {p}"
    );
    assert!(p <= 0.05 && pc / pb > f["margin_ratio"].as_f64().unwrap());
    // R₀ from the default gate's 0.005 at the baseline's p̂.
    assert!((f["margin_ratio"].as_f64().unwrap() - (1.0 + 0.005 / pb)).abs() < 1e-9);
    // No i.i.d. test ran, and the output says which and why.
    assert_eq!(c["tests"], serde_json::json!([]));
    assert_eq!(c["paired"], false);
    for t in [
        "mcnemar_exact",
        "boschloo",
        "mann_whitney_u",
        "bootstrap_p99",
    ] {
        assert!(
            f["not_run"].as_array().unwrap().iter().any(|x| x == t),
            "{t}"
        );
    }
    assert!(f["not_run_because"]
        .as_str()
        .unwrap()
        .contains("not i.i.d."));
    // Two strata (no fault, one fault), side by side.
    let strata = f["strata"].as_array().unwrap();
    assert_eq!(strata.len(), 2);
    assert_eq!(strata[1]["baseline"]["p"], b["strata"][1]["p"]);
    assert_eq!(strata[1]["candidate"]["p"], w["strata"][1]["p"]);
    // The Markdown (stdout and --markdown) says the same in words.
    let md_path = flown().root.join("cmp.md");
    let out = gauntlet(&[
        "compare",
        &dir("base"),
        &dir("worse"),
        "--markdown",
        md_path.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let md = String::from_utf8(out.stdout).unwrap();
    assert_eq!(md, std::fs::read_to_string(&md_path).unwrap());
    assert!(
        md.starts_with("## Gauntlet compare: **regression**"),
        "{md}"
    );
    assert!(
        md.contains(&format!("{pb:.3e}")) && md.contains(&format!("{pc:.3e}")),
        "{md}"
    );
    assert!(md.contains("not run: mcnemar_exact"), "{md}");
    assert!(md.contains("### By fault stratum"), "{md}");
}

#[test]
fn the_same_spec_under_another_seed_is_no_regression() {
    let (b, a) = (summary("base"), summary("again"));
    let out = gauntlet(&["compare", &dir("base"), &dir("again"), "--json"]);
    let c = stdout_json(&out);
    let f = &c["failure_probability"];
    // The statistics decide between pass and inconclusive; never a
    // regression of the same distribution at these CoVs (R̂ within its
    // interval of 1 by construction of the test).
    assert_ne!(c["verdict"], "regression", "{c:#}");
    let (pb, pa) = (b["p_fail"].as_f64().unwrap(), a["p_fail"].as_f64().unwrap());
    let t = &f["ratio_test"];
    let detectable = t["min_detectable_ratio"].as_f64().unwrap();
    let r0 = f["margin_ratio"].as_f64().unwrap();
    let want = if detectable <= r0 {
        "pass"
    } else {
        "inconclusive"
    };
    assert_eq!(c["verdict"], want, "{c:#}");
    assert_eq!(out.status.code(), Some(if want == "pass" { 0 } else { 1 }));
    assert!((t["ratio"].as_f64().unwrap() / (pa / pb) - 1.0).abs() < 1e-12);
    // --allow-inconclusive makes it exit 0 either way.
    let out = gauntlet(&[
        "compare",
        &dir("base"),
        &dir("again"),
        "--allow-inconclusive",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
}

#[test]
fn a_plain_campaign_against_a_rare_event_one_uses_k_over_n() {
    let plain = rows(Path::new(&dir("plain")));
    let k = plain
        .iter()
        .filter(|r| f64::from_bits(r["margin"].as_u64().unwrap()) < 0.0)
        .count() as u64;
    let out = gauntlet(&["compare", &dir("plain"), &dir("base"), "--json"]);
    let c = stdout_json(&out);
    let e = &c["failure_probability"]["baseline"];
    assert_eq!(e["estimator"], "monte_carlo");
    assert_eq!(e["failures"].as_u64(), Some(k));
    assert_eq!(e["runs"], 400);
    if k > 0 {
        let p = k as f64 / 400.0;
        assert_eq!(e["p"].as_f64(), Some(p));
        assert!((e["cov"].as_f64().unwrap() - ((1.0 - p) / (400.0 * p)).sqrt()).abs() < 1e-12);
    } else {
        assert!(e["p"].is_null() && e["trusted"] == false);
    }
    assert_eq!(e["interval"], "clopper_pearson");
}

#[test]
fn rare_event_comparisons_refuse_what_they_cannot_mean() {
    // --variants: a rare-event campaign has none.
    let out = gauntlet(&["compare", &dir("base"), "--variants", "a,b"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("has no variants"), "{}", stderr(&out));
    // Another margin is another failure event: incomparable. (A copy of
    // the baseline with its campaign.json's margin changed: refused before
    // any run is read.)
    let copy = flown().root.join("other-margin");
    copy_dir(Path::new(&dir("base")), &copy);
    let meta = copy.join("campaign.json");
    let text = std::fs::read_to_string(&meta).unwrap();
    let mut v: Value = serde_json::from_str(&text).unwrap();
    v["spec"]["margin"]["below"] = serde_json::json!(0.05);
    std::fs::write(&meta, serde_json::to_string(&v).unwrap()).unwrap();
    let out = gauntlet(&["compare", &dir("base"), copy.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("`margin` differs"),
        "{}",
        stderr(&out)
    );
}

/// The page parses as XML (every element closed in order), as the plain
/// report's test requires of it.
fn well_formed(html: &str) {
    let mut reader = quick_xml::Reader::from_str(html);
    reader.config_mut().check_end_names = true;
    let mut depth = 0i64;
    loop {
        match reader.read_event() {
            Ok(quick_xml::events::Event::Eof) => break,
            Ok(quick_xml::events::Event::Start(_)) => depth += 1,
            Ok(quick_xml::events::Event::End(_)) => depth -= 1,
            Ok(_) => {}
            Err(e) => panic!("not well-formed at byte {}: {e}", reader.buffer_position()),
        }
    }
    assert_eq!(depth, 0, "unclosed elements");
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

#[test]
fn the_report_of_a_rare_event_campaign_presents_its_estimate_never_the_raw_fraction() {
    let s = summary("base");
    let out_html = flown().root.join("report.html");
    gauntlet_ok(&[
        "report",
        &dir("base"),
        "--out",
        out_html.to_str().unwrap(),
        "--worst",
        "1",
    ]);
    let html = std::fs::read_to_string(&out_html).unwrap();
    let p = s["p_fail"].as_f64().unwrap();
    assert!(
        html.contains(&format!("data-value=\"rare_event.p_fail\">{p:.3e}<")),
        "p̂ {p:.3e} not in the report"
    );
    let raw = raw_fraction("base");
    assert!(raw > 0.0);
    for text in [
        format!("{raw:.3e}"),
        format!("{raw:.4}"),
        format!("{:.2} %", 100.0 * raw),
    ] {
        assert!(
            !html.contains(&text),
            "the raw failing fraction {text} is in the report"
        );
    }
    assert!(!html.contains("95 % Wilson"), "no binomial interval");
    assert!(
        !html.contains("data-value=\"success.rate\""),
        "no success rate"
    );
    well_formed(&html);
    assert!(html.contains("Left out: the success rate"));
    // The strata and the levels, a margin plot per stratum, the failing
    // runs with their replay command, one re-flown.
    assert_eq!(html.matches("data-plot=\"rare-margins\"").count(), 2);
    assert!(html.contains(&format!("gauntlet campaign replay {} --run ", dir("base"))));
    assert!(html.contains("Re-flown from its row"));
    assert!(html.contains("bit for bit"));
    // The embedded summary is `campaign summary --json`'s estimate.
    let start = html.find("id=\"gauntlet-summary\">").unwrap() + "id=\"gauntlet-summary\">".len();
    let end = start + html[start..].find("</script>").unwrap();
    let embedded: Value = serde_json::from_str(&html[start..end]).unwrap();
    assert_eq!(embedded["rare_event"], s);
    // With a baseline: the comparison by estimator, as compare prints it.
    gauntlet_ok(&[
        "report",
        &dir("worse"),
        "--baseline",
        &dir("base"),
        "--out",
        out_html.to_str().unwrap(),
        "--no-replay",
    ]);
    let html = std::fs::read_to_string(&out_html).unwrap();
    well_formed(&html);
    assert!(
        html.contains("verdict-regression"),
        "the comparison's verdict"
    );
    assert!(!html.contains(&format!("{:.3e}", raw_fraction("worse"))));
    // A plain campaign's report against a rare-event baseline: its own
    // i.i.d. sections, the comparison by estimate, no ECDF of the
    // baseline's runs (drawn towards failure, not its distribution).
    gauntlet_ok(&[
        "report",
        &dir("plain"),
        "--baseline",
        &dir("base"),
        "--out",
        out_html.to_str().unwrap(),
        "--no-replay",
    ]);
    let html = std::fs::read_to_string(&out_html).unwrap();
    well_formed(&html);
    assert!(html.contains("data-value=\"success.rate\""));
    assert!(html.contains("by their failure-probability estimates"));
    assert!(
        !html.contains("data-series=\"baseline "),
        "no overlay of the baseline's runs"
    );
}
