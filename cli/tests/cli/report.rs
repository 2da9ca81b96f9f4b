//! `gauntlet report` end to end on a real campaign (issue #16, items 1–3):
//! the file is one self-contained document that parses (as XML: every
//! element closed, every `<svg>` well-formed), references nothing on the
//! network, has the plots and series it should, and prints the numbers
//! `gauntlet campaign summary` and `gauntlet compare` print.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use quick_xml::events::Event;
use quick_xml::Reader;
use serde_json::Value;

use crate::support::{gauntlet, gauntlet_ok, stdout_json, temp_dir};

/// 60 sample points of a 4 s hover, each flown by two crossed variants
/// (ESO-PD and PD): 0–2 rotors lose 70–100 % of their effectiveness at
/// 0.5–2 s, mass and wind dispersed; a run fails when its altitude MAE
/// exceeds 3 cm, which a few do.
const SPEC: &str = r#"name = "report-test"
seed = 11
runs = 120
sampling = "latin_hypercube"

[scenario]
name = "short-hover"
duration_s = 4.0
trajectory = { kind = "hover", north_m = 0.0, east_m = 0.0, altitude_m = 30.0, yaw_deg = 0.0 }

[dispersions]
mass_scale = { dist = "uniform", low = 0.85, high = 1.2 }
wind_speed_m_s = { dist = "uniform", low = 0.0, high = 8.0 }
wind_from_deg = { dist = "uniform", low = 0.0, high = 360.0 }

[faults]
count = { dist = "int_range", low = 0, high = 2 }
severity = { dist = "uniform", low = 0.0, high = 0.3 }
onset_s = { dist = "uniform", low = 0.5, high = 2.0 }

[[variants]]
name = "base"

[[variants]]
name = "pd"
outer_law = "pd"

[success]
completed = true
max_mae_z_m = 0.03
"#;

struct Flown {
    _tmp: tempfile::TempDir,
    root: PathBuf,
}

fn flown() -> &'static Flown {
    static FLOWN: OnceLock<Flown> = OnceLock::new();
    FLOWN.get_or_init(|| {
        let tmp = temp_dir("report");
        let root = tmp.path().to_path_buf();
        let spec = root.join("spec.toml");
        std::fs::write(&spec, SPEC).unwrap();
        gauntlet_ok(&[
            "campaign",
            "run",
            spec.to_str().unwrap(),
            "--out",
            root.join("c").to_str().unwrap(),
            "--json",
        ]);
        Flown { _tmp: tmp, root }
    })
}

fn campaign() -> String {
    flown().root.join("c").to_str().unwrap().to_string()
}

/// Runs `gauntlet report DIR ARGS --out OUT` and returns the HTML and stderr.
fn report(dir: &str, out: &Path, args: &[&str]) -> (String, String) {
    let mut all = vec!["report", dir, "--out", out.to_str().unwrap()];
    all.extend_from_slice(args);
    let o = gauntlet_ok(&all);
    let html = std::fs::read_to_string(out).unwrap();
    (html, String::from_utf8_lossy(&o.stderr).into_owned())
}

/// The summary's rule for a proportion (README, `campaign summary`): at
/// least four decimals, and two significant digits of the distance to the
/// nearer of 0 and 1.
fn proportion_text(x: f64) -> String {
    let d = x.min(1.0 - x);
    let decimals = if d > 0.0 {
        ((-d.log10()).ceil() as usize + 1).clamp(4, 12)
    } else {
        4
    };
    format!("{x:.decimals$}")
}

fn interval_text(v: &Value) -> String {
    format!(
        "[{}, {}]",
        proportion_text(v[0].as_f64().unwrap()),
        proportion_text(v[1].as_f64().unwrap())
    )
}

/// One `<svg>` of the report: its plot kind, declared series count and the
/// series groups' names.
#[derive(Debug)]
struct Plot {
    kind: String,
    declared: usize,
    series: Vec<String>,
}

fn attr(e: &quick_xml::events::BytesStart<'_>, name: &str) -> Option<String> {
    e.attributes()
        .flatten()
        .find(|a| a.key.as_ref() == name.as_bytes())
        .map(|a| String::from_utf8_lossy(&a.value).into_owned())
}

/// Parses the whole document as XML (it is HTML5 written well-formed):
/// every element closed in order, every attribute quoted, every entity
/// known. Returns the plots in document order.
fn parse(html: &str) -> Vec<Plot> {
    let mut reader = Reader::from_str(html);
    reader.config_mut().check_end_names = true;
    let mut plots = Vec::new();
    let mut figure_kind: Option<String> = None;
    let mut depth = 0i64;
    let mut svg_depth: Option<i64> = None;
    loop {
        let event = reader.read_event().unwrap_or_else(|e| {
            panic!("not well-formed at byte {}: {e}", reader.buffer_position())
        });
        match event {
            Event::Eof => break,
            Event::Start(e) => {
                depth += 1;
                let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
                match name.as_str() {
                    "figure" => figure_kind = attr(&e, "data-plot"),
                    "svg" => {
                        assert!(svg_depth.is_none(), "an <svg> inside an <svg>");
                        svg_depth = Some(depth);
                        plots.push(Plot {
                            kind: figure_kind
                                .clone()
                                .expect("every <svg> is in a figure with data-plot"),
                            declared: attr(&e, "data-series").unwrap().parse().unwrap(),
                            series: Vec::new(),
                        });
                    }
                    "g" if attr(&e, "class").as_deref() == Some("series") => {
                        assert!(svg_depth.is_some(), "a series outside an <svg>");
                        plots
                            .last_mut()
                            .unwrap()
                            .series
                            .push(attr(&e, "data-series").unwrap());
                    }
                    _ => {}
                }
            }
            Event::End(e) => {
                if e.name().as_ref() == b"svg" {
                    assert_eq!(svg_depth, Some(depth));
                    svg_depth = None;
                }
                depth -= 1;
            }
            Event::GeneralRef(r) => {
                // Every reference is a character or one of XML's five.
                if r.is_char_ref() {
                    assert!(
                        matches!(r.resolve_char_ref(), Ok(Some(_))),
                        "bad reference {r:?}"
                    );
                } else {
                    let name = r.decode().unwrap();
                    assert!(
                        ["lt", "gt", "amp", "quot", "apos"].contains(&name.as_ref()),
                        "unknown entity &{name};"
                    );
                }
            }
            _ => {}
        }
    }
    assert_eq!(depth, 0, "unclosed elements");
    plots
}

/// The text of the element with `data-value="KEY"`.
fn shown(html: &str, key: &str) -> String {
    let needle = format!("data-value=\"{key}\">");
    let start = html
        .find(&needle)
        .unwrap_or_else(|| panic!("no {needle} in the report"))
        + needle.len();
    html[start..start + html[start..].find('<').unwrap()].to_string()
}

/// The embedded copy of `campaign summary --json`.
fn embedded_summary(html: &str) -> Value {
    let open = "<script type=\"application/json\" id=\"gauntlet-summary\">";
    let start = html.find(open).unwrap() + open.len();
    let end = start + html[start..].find("</script>").unwrap();
    serde_json::from_str(&html[start..end]).unwrap()
}

fn self_contained(html: &str) {
    // The one link allowed is the inline empty icon (a data: URL, so that
    // browsers do not ask the network for /favicon.ico).
    let html = &html.replacen(r#"<link rel="icon" href="data:,"/>"#, "", 1);
    for bad in [
        "http://",
        "https://",
        "<script src",
        "<link",
        "@import",
        "url(",
        "<img",
        "<iframe",
    ] {
        assert!(!html.contains(bad), "the report contains {bad:?}");
    }
    // The only script is the JSON data block.
    assert_eq!(html.matches("<script").count(), 1);
}

/// Counts of plots per kind.
fn kinds(plots: &[Plot]) -> BTreeMap<&str, usize> {
    let mut m = BTreeMap::new();
    for p in plots {
        *m.entry(p.kind.as_str()).or_insert(0) += 1;
    }
    m
}

/// The rows of the campaign (by run index) as JSON, for the worst runs'
/// fault counts.
fn failed_rotor_counts(dir: &str) -> BTreeMap<u64, usize> {
    crate::support::rows(Path::new(dir))
        .into_iter()
        .map(|r| {
            (
                r["run_index"].as_u64().unwrap(),
                r["failed_rotors"].as_array().unwrap().len(),
            )
        })
        .collect()
}

#[test]
fn a_report_is_self_contained_well_formed_and_prints_the_summarys_numbers() {
    let dir = campaign();
    let tmp = temp_dir("report-one");
    let out = tmp.path().join("report.html");
    let (html, stderr) = report(&dir, &out, &[]);
    self_contained(&html);
    let plots = parse(&html);
    assert_eq!(plots.len(), html.matches("<svg").count());
    assert_eq!(plots.len(), html.matches("<figure class=\"plot\"").count());
    for p in &plots {
        assert_eq!(p.declared, p.series.len(), "{p:?}");
    }
    // The progress line on stderr: reading, re-flying, done.
    for step in [
        "reading",
        "statistics of 120 runs",
        "re-flying run",
        "(3 of 3)",
        "done: 120 runs",
    ] {
        assert!(
            stderr.contains(step),
            "no {step:?} in the progress: {stderr}"
        );
    }

    // Plots per kind: fault_count and variant, the three dispersions in
    // bins, the seven plotted metrics' ECDFs, one scatter, the two rotor
    // maps; per re-flown run x, y, z, attitude and h1…h4, and α when a
    // rotor failed.
    let counts = kinds(&plots);
    let faults = failed_rotor_counts(&dir);
    let worst: Vec<u64> = html
        .match_indices("<article class=\"run\" id=\"run-")
        .map(|(i, m)| {
            let rest = &html[i + m.len()..];
            rest[..rest.find('"').unwrap()].parse().unwrap()
        })
        .collect();
    assert_eq!(worst.len(), 3);
    let with_alpha = worst.iter().filter(|r| faults[r] > 0).count();
    let expected: BTreeMap<&str, usize> = [
        ("by-fault-count", 1),
        ("by-variant", 1),
        ("by-dispersion", 3),
        ("ecdf", 7),
        ("dispersion-scatter", 1),
        ("rotor-single", 1),
        ("rotor-pairs", 1),
        ("replay-position", 9),
        ("replay-attitude", 3),
        ("replay-barrier", 12),
        ("replay-alpha", with_alpha),
    ]
    .into_iter()
    .filter(|(_, n)| *n > 0)
    .collect();
    assert_eq!(counts, expected);
    // Series per plot.
    let mut alpha = Vec::new();
    for p in &plots {
        let n = match p.kind.as_str() {
            "dispersion-scatter" | "rotor-pairs" | "replay-position" | "replay-barrier" => 2,
            "replay-attitude" => 6,
            "replay-alpha" => {
                alpha.push(p.series.len());
                continue;
            }
            _ => 1,
        };
        assert_eq!(p.series.len(), n, "{p:?}");
    }
    // α and α̂ per failed rotor of each re-flown run with a fault, in order.
    let want: Vec<usize> = worst
        .iter()
        .map(|r| 2 * faults[r])
        .filter(|&n| n > 0)
        .collect();
    assert_eq!(alpha, want);
    let barrier_series: Vec<&str> = plots
        .iter()
        .filter(|p| p.kind == "replay-barrier")
        .take(4)
        .map(|p| p.series[0].as_str())
        .collect();
    assert_eq!(barrier_series, ["h1", "h2", "h3", "h4"]);
    assert!(plots
        .iter()
        .filter(|p| p.kind == "replay-barrier")
        .all(|p| p.series[1] == "barrier 0"));

    // The numbers: the embedded summary is `campaign summary --json`, and
    // what the page shows is that, printed as the summary prints it.
    let summary = stdout_json(&gauntlet_ok(&["campaign", "summary", &dir, "--json"]));
    assert_eq!(embedded_summary(&html), summary);
    let all = &summary["all"];
    assert_eq!(
        shown(&html, "success.rate"),
        proportion_text(all["success"]["rate"].as_f64().unwrap())
    );
    assert_eq!(
        shown(&html, "success.wilson_95"),
        interval_text(&all["success"]["wilson_95"])
    );
    for h in ["h1", "h2", "h3", "h4"] {
        let b = &all["barrier_violation"][h];
        assert_eq!(
            shown(&html, &format!("barrier_violation.{h}.rate")),
            proportion_text(b["rate"].as_f64().unwrap())
        );
        assert_eq!(
            shown(&html, &format!("barrier_violation.{h}.wilson_95")),
            interval_text(&b["wilson_95"])
        );
    }
    for (o, n) in all["outcomes"].as_object().unwrap() {
        assert_eq!(shown(&html, &format!("outcomes.{o}")), n.to_string());
    }
    for (m, v) in all["metrics"].as_object().unwrap() {
        for q in ["p50", "p90", "p99", "max"] {
            let want = v[q].as_f64().map_or("–".to_string(), |x| format!("{x:.4}"));
            assert_eq!(shown(&html, &format!("metrics.{m}.{q}")), want, "{m} {q}");
        }
    }
    // The fault-count table is `summary --by fault_count`.
    let by = stdout_json(&gauntlet_ok(&[
        "campaign",
        "summary",
        &dir,
        "--by",
        "fault_count",
        "--json",
    ]));
    let table_start = html
        .find("<table class=\"numbers\" data-by=\"fault_count\">")
        .unwrap();
    let table = &html[table_start..table_start + html[table_start..].find("</table>").unwrap()];
    for g in by["groups"].as_array().unwrap() {
        let s = &g["success"];
        let row = format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            g["key"],
            g["runs"],
            s["count"],
            proportion_text(s["rate"].as_f64().unwrap()),
            interval_text(&s["wilson_95"])
        );
        assert!(table.contains(&row), "no {row} in {table}");
    }
    // The scatter's two dispersions are those with the largest first-order
    // indices `campaign sensitivity` prints (the largest over the variants),
    // named with their estimates as it prints them.
    let sens = stdout_json(&gauntlet_ok(&["campaign", "sensitivity", &dir, "--json"]));
    let mut best: Vec<(String, f64)> = Vec::new();
    for v in sens["variants"].as_array().unwrap() {
        for e in v["first_order"].as_array().unwrap() {
            let (Some(x), "parameter") = (e["estimate"].as_f64(), e["kind"].as_str().unwrap())
            else {
                continue;
            };
            let name = e["factor"].as_str().unwrap().to_string();
            match best.iter_mut().find(|(n, _)| *n == name) {
                Some(b) => b.1 = b.1.max(x),
                None => best.push((name, x)),
            }
        }
    }
    best.sort_by(|a, b| b.1.total_cmp(&a.1));
    assert!(
        html.contains(&format!(
            "<strong>Failures over {} and {}</strong>",
            best[0].0, best[1].0
        )),
        "{best:?}"
    );
    assert!(
        html.contains(&format!("S = {:.3} and S = {:.3}", best[0].1, best[1].1)),
        "{best:?}"
    );
    // The replays agree with the stored rows.
    assert_eq!(
        html.matches("its report equals the stored row bit for bit")
            .count(),
        3
    );
}

#[test]
fn a_report_of_two_variants_overlays_them_and_carries_the_verdict_of_compare() {
    let dir = campaign();
    let tmp = temp_dir("report-variants");
    let out = tmp.path().join("report.html");
    let (html, _) = report(&dir, &out, &["--variants", "base,pd", "--no-replay"]);
    self_contained(&html);
    let plots = parse(&html);
    let ecdfs: Vec<&Plot> = plots.iter().filter(|p| p.kind == "ecdf").collect();
    assert_eq!(ecdfs.len(), 7);
    for p in ecdfs {
        assert_eq!(p.series, ["baseline base", "candidate pd"]);
    }
    // Without re-flights: no time series, the worst runs still listed.
    assert!(plots.iter().all(|p| !p.kind.starts_with("replay")));
    assert_eq!(html.matches("Not re-flown").count(), 3);
    // The verdict and its table: `gauntlet compare`'s Markdown, row by row.
    let md_path = tmp.path().join("compare.md");
    let c = gauntlet(&[
        "compare",
        &dir,
        "--variants",
        "base,pd",
        "--json",
        "--markdown",
        md_path.to_str().unwrap(),
    ]);
    let verdict = stdout_json(&c)["verdict"].as_str().unwrap().to_string();
    assert!(html.contains(&format!("<div class=\"verdict verdict-{verdict}\">")));
    assert!(html.contains(&format!("Gauntlet compare: <strong>{verdict}</strong>")));
    let md = std::fs::read_to_string(&md_path).unwrap();
    let rows: Vec<&str> = md
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| metric |"))
        .collect();
    assert!(rows.len() >= 20, "{md}");
    for line in rows {
        let cells: String = line
            .trim_matches('|')
            .split('|')
            .map(|c| {
                format!(
                    "<td>{}</td>",
                    c.trim().replace("**yes**", "<strong>yes</strong>")
                )
            })
            .collect();
        assert!(html.contains(&format!("<tr>{cells}</tr>")), "no row {line}");
    }
}

#[test]
fn a_report_against_a_baseline_directory_compares_the_two_campaigns() {
    // The campaign against a copy of itself: `compare` pairs them run by
    // run and finds nothing; the report says what compare says.
    let dir = campaign();
    let tmp = temp_dir("report-baseline");
    let base = tmp.path().join("base");
    std::fs::create_dir_all(base.join("runs")).unwrap();
    let mut meta: Value = serde_json::from_str(
        &std::fs::read_to_string(Path::new(&dir).join("campaign.json")).unwrap(),
    )
    .unwrap();
    meta["id"] = "base".into();
    std::fs::write(
        base.join("campaign.json"),
        serde_json::to_string(&meta).unwrap(),
    )
    .unwrap();
    for e in std::fs::read_dir(Path::new(&dir).join("runs")).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, base.join("runs").join(p.file_name().unwrap())).unwrap();
    }
    let out = tmp.path().join("report.html");
    let (html, stderr) = report(
        &dir,
        &out,
        &["--baseline", base.to_str().unwrap(), "--worst", "1"],
    );
    assert!(stderr.contains("comparing with base"), "{stderr}");
    self_contained(&html);
    let plots = parse(&html);
    for p in plots.iter().filter(|p| p.kind == "ecdf") {
        assert_eq!(p.series, ["baseline base", "candidate c"]);
    }
    let c = stdout_json(&gauntlet(&[
        "compare",
        base.to_str().unwrap(),
        &dir,
        "--json",
    ]));
    assert_eq!(c["paired"], true);
    let verdict = c["verdict"].as_str().unwrap();
    assert!(html.contains(&format!("Gauntlet compare: <strong>{verdict}</strong>")));
    assert!(html.contains("<title>Gauntlet report: c against base</title>"));
    assert_eq!(html.matches("<article class=\"run\"").count(), 1);
}

#[test]
fn a_report_of_a_running_campaign_says_so() {
    let dir = campaign();
    let tmp = temp_dir("report-running");
    // A copy of the campaign with its first 50 runs and status running: as
    // a report made while it flies would see it.
    let copy = tmp.path().join("c");
    std::fs::create_dir_all(copy.join("runs")).unwrap();
    let mut meta: Value = serde_json::from_str(
        &std::fs::read_to_string(Path::new(&dir).join("campaign.json")).unwrap(),
    )
    .unwrap();
    meta["status"] = "running".into();
    meta["finished_at_unix_s"] = Value::Null;
    std::fs::write(
        copy.join("campaign.json"),
        serde_json::to_string(&meta).unwrap(),
    )
    .unwrap();
    let mut parts: Vec<PathBuf> = std::fs::read_dir(Path::new(&dir).join("runs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    parts.sort();
    let batch = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(
        std::fs::File::open(&parts[0]).unwrap(),
    )
    .unwrap()
    .build()
    .unwrap()
    .next()
    .unwrap()
    .unwrap()
    .slice(0, 50);
    let file = std::fs::File::create(copy.join("runs").join("part-00000.parquet")).unwrap();
    let mut writer = parquet::arrow::ArrowWriter::try_new(file, batch.schema(), None).unwrap();
    writer.write(&batch).unwrap();
    writer.close().unwrap();
    let out = tmp.path().join("running.html");
    let (html, _) = report(copy.to_str().unwrap(), &out, &["--no-replay"]);
    let summary = stdout_json(&gauntlet_ok(&[
        "campaign",
        "summary",
        copy.to_str().unwrap(),
        "--json",
    ]));
    let recorded = summary["runs"].as_u64().unwrap();
    assert_eq!(recorded, 50);
    assert!(html.contains(&format!(
        "This campaign is still running (status running): {recorded} of 120 runs recorded"
    )));
    assert_eq!(embedded_summary(&html), summary);
    parse(&html);
}

#[test]
fn bad_report_arguments_are_one_line_errors() {
    let dir = campaign();
    let tmp = temp_dir("report-bad");
    let out = tmp.path().join("r.html");
    let o = gauntlet(&[
        "report",
        &dir,
        "--out",
        out.to_str().unwrap(),
        "--worst-by",
        "no_such_metric",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--worst-by no_such_metric: not a numeric column"),
        "{err}"
    );
    let o = gauntlet(&[
        "report",
        &dir,
        "--out",
        out.to_str().unwrap(),
        "--variants",
        "base,nope",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("nope"));
    assert!(!out.exists());
}
