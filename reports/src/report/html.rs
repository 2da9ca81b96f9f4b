//! The page: head, styles, table of contents, the sections, the rules.

use std::fmt::Write;

use serde_json::json;

use super::format::{esc, proportion_text};
use super::thin::{ECDF_POINTS, ECDF_STEPS, GRID, SCATTER_POINTS, SERIES_BUCKETS};
use super::{rare, sections, Iid, Kind, Prepared, Replay, ReportError};

const STYLE: &str = r#"
body { font-family: sans-serif; color: #222; margin: 1.5em auto; max-width: 1320px; padding: 0 1em; line-height: 1.35; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { border-bottom: 2px solid #ccc; padding-bottom: 0.15em; margin-top: 1.6em; }
nav a { margin-right: 1em; }
.banner { background: #fff3cd; border: 1px solid #e0c060; padding: 0.6em 0.9em; font-weight: bold; }
.headline .big { font-size: 1.6em; font-weight: bold; }
table.numbers { border-collapse: collapse; margin: 0.6em 1.2em 0.6em 0; display: inline-table; vertical-align: top; font-size: 0.9em; }
table.numbers th, table.numbers td { border: 1px solid #ccc; padding: 0.2em 0.5em; text-align: right; }
table.numbers th { background: #f3f3f3; }
table.numbers caption { text-align: left; font-weight: bold; padding: 0.2em 0; }
table.params th { text-align: left; }
table.params td code { white-space: pre-wrap; word-break: break-word; text-align: left; display: block; max-width: 60em; }
figure.plot { display: inline-block; vertical-align: top; margin: 0.5em 1em 1em 0; max-width: 100%; break-inside: avoid; page-break-inside: avoid; }
figure.plot figcaption { max-width: 620px; font-size: 0.9em; margin-bottom: 0.3em; }
figure.plot .caption { color: #444; }
svg.plot { max-width: 100%; height: auto; display: block; }
ul.legend { list-style: none; padding: 0; margin: 0.2em 0; font-size: 0.85em; max-width: 620px; }
ul.legend li { display: inline-block; margin-right: 1em; }
.swatch { display: inline-block; width: 0.9em; height: 0.9em; margin-right: 0.3em; vertical-align: middle; border: 1px solid #888; }
.grid { display: flex; flex-wrap: wrap; }
.pair { display: flex; flex-wrap: wrap; align-items: flex-start; }
.verdict { border: 1px solid #ccc; padding: 0 1em; margin: 0.8em 0; font-size: 0.9em; overflow-x: auto; }
.verdict table { border-collapse: collapse; }
.verdict th, .verdict td { border: 1px solid #ccc; padding: 0.15em 0.4em; }
.verdict-pass h3 { color: #1a7f37; } .verdict-regression h3 { color: #b42318; } .verdict-inconclusive h3 { color: #9a6700; }
article.run { border-top: 1px dashed #bbb; margin-top: 1em; }
.rules { font-size: 0.85em; color: #444; }
code { background: #f3f3f3; padding: 0 0.2em; }
@media print {
  body { max-width: none; margin: 0; }
  nav { display: none; }
  .grid, .pair { display: block; }
  h2 { break-after: avoid; page-break-after: avoid; }
  article.run { break-before: page; page-break-before: always; }
  details { display: block; }
}
"#;

/// Inline Markdown: `code` and **bold**, on escaped text.
fn inline(text: &str) -> String {
    let mut out = String::new();
    let escaped = esc(text);
    let mut code = false;
    for (k, piece) in escaped.split('`').enumerate() {
        if k > 0 {
            out.push_str(if code { "</code>" } else { "<code>" });
            code = !code;
        }
        if code {
            out.push_str(piece);
        } else {
            let mut bold = false;
            for (j, p) in piece.split("**").enumerate() {
                if j > 0 {
                    out.push_str(if bold { "</strong>" } else { "<strong>" });
                    bold = !bold;
                }
                out.push_str(p);
            }
            if bold {
                out.push_str("</strong>");
            }
        }
    }
    if code {
        out.push_str("</code>");
    }
    out
}

/// The Markdown `gauntlet compare` prints (headings, lists, one table), as
/// HTML: the same words and numbers, nothing recomputed.
pub fn markdown_to_html(md: &str) -> String {
    let mut out = String::new();
    let mut in_list = false;
    let mut table_row = 0usize;
    let close = |out: &mut String, in_list: &mut bool, table_row: &mut usize| {
        if *in_list {
            out.push_str("</ul>\n");
            *in_list = false;
        }
        if *table_row > 0 {
            out.push_str("</table>\n");
            *table_row = 0;
        }
    };
    for line in md.lines() {
        let line = line.trim_end();
        if let Some(rest) = line.strip_prefix("- ") {
            if table_row > 0 {
                close(&mut out, &mut in_list, &mut table_row);
            }
            if !in_list {
                out.push_str("<ul>\n");
                in_list = true;
            }
            let _ = writeln!(out, "<li>{}</li>", inline(rest));
            continue;
        }
        if line.starts_with('|') {
            if in_list {
                close(&mut out, &mut in_list, &mut table_row);
            }
            let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
            if cells
                .iter()
                .all(|c| c.chars().all(|ch| matches!(ch, '-' | ':')) && !c.is_empty())
            {
                continue; // the alignment row
            }
            if table_row == 0 {
                out.push_str("<table class=\"verdict-table\">\n");
            }
            let tag = if table_row == 0 { "th" } else { "td" };
            out.push_str("<tr>");
            for c in cells {
                let _ = write!(out, "<{tag}>{}</{tag}>", inline(c));
            }
            out.push_str("</tr>\n");
            table_row += 1;
            continue;
        }
        close(&mut out, &mut in_list, &mut table_row);
        if let Some(h) = line.strip_prefix("### ") {
            let _ = writeln!(out, "<h4>{}</h4>", inline(h));
        } else if let Some(h) = line.strip_prefix("## ") {
            let _ = writeln!(out, "<h3>{}</h3>", inline(h));
        } else if !line.is_empty() {
            let _ = writeln!(out, "<p>{}</p>", inline(line));
        }
    }
    close(&mut out, &mut in_list, &mut table_row);
    out
}

/// The JSON `gauntlet campaign summary --json` prints for these runs.
fn summary_json(p: &Iid) -> String {
    let mut out = serde_json::to_value(&p.stats).unwrap_or_default();
    let mut extra = json!({
        "campaign": p.id, "status": p.status,
        "runs_total": p.runs_total, "runs_recorded": p.stats.runs,
    });
    if let Some(stop) = &p.stop {
        extra["stop"] = serde_json::to_value(stop).unwrap_or_default();
    }
    if let (Some(out), serde_json::Value::Object(extra)) = (out.as_object_mut(), extra) {
        out.extend(extra);
    }
    // Inside a <script> element no markup may appear (and the page stays
    // well-formed XML): <, > and & as JSON escapes.
    serde_json::to_string(&out)
        .unwrap_or_default()
        .replace('<', "\\u003c")
        .replace('>', "\\u003e")
        .replace('&', "\\u0026")
}

/// The whole page. It is HTML5 and also well-formed XML (every element
/// closed, void elements self-closed), so any XML parser can check it.
pub fn page(p: &Prepared, replays: &[Replay]) -> Result<String, ReportError> {
    match &p.kind {
        Kind::Iid(p) => iid_page(p, replays),
        Kind::Rare(p) => {
            let mut s = String::with_capacity(1 << 19);
            let title = match &p.comparison {
                Some(c) => format!("Gauntlet report: {} against {}", c.candidate, c.baseline),
                None => format!("Gauntlet report: rare-event campaign {}", p.id),
            };
            head(&mut s, &title);
            let _ = writeln!(
                s,
                "<p>{} runs drawn by its estimator, of a budget of {}; made by gauntlet {}.</p>",
                p.summary.runs,
                p.runs_total,
                env!("CARGO_PKG_VERSION")
            );
            s.push_str(&rare::body(p, replays)?);
            s.push_str("</body>\n</html>\n");
            Ok(s)
        }
    }
}

/// The document's start, up to the page's title heading.
fn head(s: &mut String, title: &str) {
    let _ = writeln!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\"/>\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"/>\n<link rel=\"icon\" href=\"data:,\"/>\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>",
        esc(title)
    );
    let _ = writeln!(s, "<h1>{}</h1>", esc(title));
}

fn iid_page(p: &Iid, replays: &[Replay]) -> Result<String, ReportError> {
    let mut s = String::with_capacity(1 << 20);
    let title = match &p.comparison {
        Some(c) => format!("Gauntlet report: {} against {}", c.candidate, c.baseline),
        None => format!("Gauntlet report: campaign {}", p.id),
    };
    head(&mut s, &title);
    let rate = p.stats.all.success.rate.map_or("–".into(), proportion_text);
    let _ = writeln!(
        s,
        "<p>{} runs recorded of {}; success rate {rate}; made by gauntlet {}.</p>",
        p.stats.runs,
        p.runs_total,
        env!("CARGO_PKG_VERSION")
    );
    s.push_str("<nav><a href=\"#headline\">Headline</a><a href=\"#factors\">By factor</a><a href=\"#ecdfs\">Distributions</a><a href=\"#dispersion-space\">Dispersion space</a><a href=\"#rotors\">Rotors</a><a href=\"#worst\">Worst runs</a><a href=\"#rules\">How to read</a></nav>\n");
    s.push_str(&sections::headline(p));
    s.push_str(&sections::factors(p)?);
    s.push_str(&sections::ecdfs(p)?);
    s.push_str(&sections::dispersion_space(p)?);
    s.push_str(&sections::rotor_maps(p)?);
    s.push_str(&sections::worst(p, replays)?);
    let _ = writeln!(
        s,
        "<section id=\"rules\" class=\"rules\"><h2>How this report is made</h2><ul>\
<li>Every rate, interval and quantile is computed by the code behind <code>gauntlet campaign summary</code> (success: <code>success</code> true; a barrier violated: <code>h<sub>i</sub>_violation_s</code> &gt; 0; 95 % Wilson intervals; numpy's linear quantiles) and printed as it prints them; the comparison is <code>gauntlet compare</code>'s. The summary's JSON is embedded in this file (<code>script#gauntlet-summary</code>).</li>\
<li>Quantile bins: B = clamp(⌊n/30⌋, 2, 10) bins, edges at the type 7 quantiles k/B, equal edges merged, the last bin closed.</li>\
<li>ECDFs: exact steps up to {ECDF_STEPS} values; beyond, the curve through {ECDF_POINTS} order statistics evenly spaced in rank (within 1/{ECDF_POINTS} of the ECDF).</li>\
<li>Scatters: one circle per run up to {SCATTER_POINTS} runs; beyond, a {GRID} × {GRID} grid, cells of successes only in grey (darker: more runs), cells holding a failure in the colour of their failure rate.</li>\
<li>Time series: each signal in {SERIES_BUCKETS} buckets of consecutive samples, each drawn by its smallest and largest sample, so no dip or spike is lost; lines keep one vertex per pixel they change.</li>\
<li>Rotor maps: rotor positions from the vehicle's ring geometry (<code>geometry.rings</code>: rotor k of a ring at azimuth first + k·spacing from the nose toward the right, at the ring's arm), numbered as the engine numbers them.</li>\
</ul></section>"
    );
    let _ = writeln!(
        s,
        "<script type=\"application/json\" id=\"gauntlet-summary\">{}</script>\n</body>\n</html>",
        summary_json(p)
    );
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compare_markdown_becomes_html() {
        let md = "## Gauntlet compare: **pass**\n\nBaseline `a` (3 runs).\n\n- one\n- two <x>\n\n| metric | p |\n|---|---:|\n| success | 0.5 |\n";
        let html = markdown_to_html(md);
        assert_eq!(
            html,
            "<h3>Gauntlet compare: <strong>pass</strong></h3>\n<p>Baseline <code>a</code> (3 runs).</p>\n<ul>\n<li>one</li>\n<li>two &lt;x&gt;</li>\n</ul>\n<table class=\"verdict-table\">\n<tr><th>metric</th><th>p</th></tr>\n<tr><td>success</td><td>0.5</td></tr>\n</table>\n"
        );
    }
}
