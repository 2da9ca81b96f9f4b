//! The report's sections as HTML fragments.

use std::fmt::Write;

use gauntlet_engine::campaign::schema::{self, BARRIERS};
use gauntlet_engine::control::timeseries::Timeseries;
use serde_json::Value;

use super::bins::{bin_count, success_by_bins};
use super::format::{
    claim_text, decision_text, esc, interval_text, metric_text, proportion_text, rate_text,
    stream_texts, value_text,
};
use super::plot::{self, heat, legend, padded, Frame, Mark, Series, XAxis, FAILURE, GREY, PALETTE};
use super::rotors::{rotor_positions, rotor_rates};
use super::thin::{
    ecdf_points, grid_counts, min_max, pixel_thin, GRID, SCATTER_POINTS, SERIES_BUCKETS,
};
use super::{Iid as Prepared, Replay, ReportError, WorstRun};
use crate::{quantiles, wilson, GroupStats};

/// One `<figure>`: title, caption, the SVG and its legend.
pub(crate) fn figure(
    kind: &str,
    title: &str,
    caption: &str,
    frame: &Frame,
    series: &[Series],
) -> Result<String, ReportError> {
    let svg = plot::render(frame, title, series).map_err(|message| ReportError::Plot {
        plot: title.to_string(),
        message,
    })?;
    Ok(format!(
        "<figure class=\"plot\" data-plot=\"{kind}\">\n<figcaption><strong>{}</strong><br/><span class=\"caption\">{}</span></figcaption>\n{svg}\n{}\n</figure>\n",
        esc(title),
        esc(caption),
        legend(series)
    ))
}

/// A column's unit in brackets, or "".
fn unit(column: &str) -> String {
    match schema::column(column).map(|c| c.unit) {
        Some(u) if !u.is_empty() => format!(" [{u}]"),
        _ => String::new(),
    }
}

fn key_text(key: &Value) -> String {
    match key {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The headline: status, success, barriers, outcomes, claim, metrics.
pub fn headline(p: &Prepared) -> String {
    let mut s = String::new();
    let all = &p.stats.all;
    let _ = writeln!(s, "<section id=\"headline\"><h2>Headline</h2>");
    if !p.finished {
        let _ = writeln!(
            s,
            "<p class=\"banner\">This campaign is still running (status {}): {} of {} runs recorded when this report was made. Every number below is of the runs recorded so far and will change.</p>",
            esc(&p.status),
            p.stats.runs,
            p.runs_total
        );
    } else if p.stats.runs < p.runs_total && p.status != "completed" {
        let _ = writeln!(
            s,
            "<p class=\"banner\">This campaign stopped before it finished (status {}): {} of {} runs recorded.</p>",
            esc(&p.status),
            p.stats.runs,
            p.runs_total
        );
    }
    let _ = writeln!(
        s,
        "<p class=\"status\">campaign {} ({}): {} of {} runs recorded</p>",
        esc(&p.id),
        esc(&p.status),
        p.stats.runs,
        p.runs_total
    );
    let sr = &all.success;
    let _ = writeln!(
        s,
        "<p class=\"headline\">Success rate <span class=\"big\" data-value=\"success.rate\">{}</span> ({} of {} runs), 95 % Wilson interval <span data-value=\"success.wilson_95\">{}</span></p>",
        rate_text(sr.rate),
        sr.count,
        all.runs,
        interval_text(sr.wilson_95)
    );
    if let Some(stop) = &p.stop {
        let _ = writeln!(
            s,
            "<div class=\"claim\"><p><strong>Claim</strong> {}</p><p><strong>Decision</strong>: <span data-value=\"stop.decision\">{}</span></p><ul>{}</ul></div>",
            esc(&claim_text(stop)),
            esc(&decision_text(stop, p.status == "completed")),
            stream_texts(stop)
                .iter()
                .map(|t| format!("<li>{}</li>", esc(t)))
                .collect::<String>()
        );
    }
    let _ = writeln!(
        s,
        "<table class=\"numbers\"><caption>Barrier violations: runs with h<sub>i</sub> &lt; 0 at some instant (h<sub>i</sub>_violation_s &gt; 0)</caption><tr><th>barrier</th><th>runs</th><th>rate</th><th>95 % Wilson</th></tr>"
    );
    for (h, b) in &all.barrier_violation {
        let _ = writeln!(
            s,
            "<tr><td>{h}</td><td>{}</td><td data-value=\"barrier_violation.{h}.rate\">{}</td><td data-value=\"barrier_violation.{h}.wilson_95\">{}</td></tr>",
            b.count,
            rate_text(b.rate),
            interval_text(b.wilson_95)
        );
    }
    let _ = writeln!(s, "</table>");
    let _ = writeln!(
        s,
        "<table class=\"numbers\"><caption>Outcomes</caption><tr><th>outcome</th><th>runs</th></tr>"
    );
    for (o, n) in &all.outcomes {
        let _ = writeln!(
            s,
            "<tr><td>{}</td><td data-value=\"outcomes.{}\">{n}</td></tr>",
            esc(o),
            esc(o)
        );
    }
    let _ = writeln!(s, "</table>");
    let _ = writeln!(
        s,
        "<table class=\"numbers\"><caption>Metrics (NaN and null left out; numpy's linear quantiles)</caption><tr><th>metric</th><th>count</th><th>min</th><th>p50</th><th>p90</th><th>p99</th><th>max</th><th>mean</th></tr>"
    );
    for (m, v) in &all.metrics {
        let _ = writeln!(
            s,
            "<tr><td>{}{}</td><td>{}</td><td>{}</td><td data-value=\"metrics.{m}.p50\">{}</td><td data-value=\"metrics.{m}.p90\">{}</td><td data-value=\"metrics.{m}.p99\">{}</td><td data-value=\"metrics.{m}.max\">{}</td><td>{}</td></tr>",
            esc(m),
            esc(&unit(m)),
            v.count,
            metric_text(v.min),
            metric_text(v.p50),
            metric_text(v.p90),
            metric_text(v.p99),
            metric_text(v.max),
            metric_text(v.mean)
        );
    }
    let _ = writeln!(s, "</table>");
    let _ = writeln!(
        s,
        "<details><summary>What was flown (campaign.json)</summary><table class=\"numbers params\">{}</table></details>",
        p.flown
            .iter()
            .map(|(k, v)| {
                let text = match v {
                    Value::String(s) => s.clone(),
                    other => other.to_string(),
                };
                format!("<tr><th>{}</th><td><code>{}</code></td></tr>", esc(k), esc(&text))
            })
            .collect::<String>()
    );
    let _ = writeln!(s, "</section>");
    s
}

/// y range of a success-rate plot: from a little below the lowest interval
/// end to 1.
fn rate_range(lows: impl Iterator<Item = f64>) -> (f64, f64) {
    let lo = lows.fold(1.0f64, f64::min);
    let y0 = (lo - 0.1 * (1.0 - lo).max(0.05)).max(0.0);
    (y0, 1.0 + 0.02 * (1.0 - y0))
}

/// A table of groups: key, runs, successes, rate, interval.
fn group_table(by: &str, groups: &[GroupStats]) -> String {
    let mut s = format!(
        "<table class=\"numbers\" data-by=\"{by}\"><tr><th>{by}</th><th>runs</th><th>successes</th><th>rate</th><th>95 % Wilson</th></tr>"
    );
    for g in groups {
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(&key_text(&g.key)),
            g.runs,
            g.success.count,
            rate_text(g.success.rate),
            interval_text(g.success.wilson_95)
        );
    }
    s.push_str("</table>");
    s
}

/// A success-rate plot over groups (categories).
fn group_plot(
    kind: &str,
    by: &str,
    groups: &[GroupStats],
    caption: &str,
) -> Result<String, ReportError> {
    let names: Vec<String> = groups.iter().map(|g| key_text(&g.key)).collect();
    let items: Vec<(f64, f64, f64, f64, f64)> = groups
        .iter()
        .enumerate()
        .filter_map(|(i, g)| {
            let r = g.success.rate?;
            let [lo, hi] = g.success.wilson_95?;
            Some((i as f64, r, lo, hi, 0.15))
        })
        .collect();
    let frame = Frame {
        width: 460,
        height: 280,
        x: (-0.5, groups.len() as f64 - 0.5),
        y: rate_range(items.iter().map(|i| i.2)),
        x_axis: XAxis::Categories(by.to_string(), names),
        y_label: "success rate".into(),
        color_bar: None,
        notes: vec![],
    };
    let series = [Series {
        name: "success rate".into(),
        color: PALETTE[0],
        marks: vec![Mark::Intervals {
            items,
            color: PALETTE[0],
        }],
    }];
    Ok(format!(
        "<div class=\"pair\">{}{}</div>",
        figure(
            kind,
            &format!("Success rate by {by}"),
            caption,
            &frame,
            &series
        )?,
        group_table(by, groups)
    ))
}

/// Success rate by fault count, variant and every dispersion.
pub fn factors(p: &Prepared) -> Result<String, ReportError> {
    let mut s = String::from("<section id=\"factors\"><h2>Success rate by factor</h2>\n");
    if p.stats.runs == 0 {
        s.push_str("<p>No run recorded yet.</p></section>");
        return Ok(s);
    }
    s.push_str(&group_plot(
        "by-fault-count",
        "fault_count",
        &p.by_fault.groups,
        "Each dot is the success rate of the runs with that many failed rotors, its bar the 95 % Wilson interval (the numbers of `campaign summary --by fault_count`, in the table); bars that do not overlap are a difference these runs can tell.",
    )?);
    if p.by_variant.groups.len() > 1 {
        s.push_str(&group_plot(
            "by-variant",
            "variant",
            &p.by_variant.groups,
            "Each dot is a controller variant's success rate, its bar the 95 % Wilson interval (`campaign summary --by variant`); for a test of one variant against another see the comparison below.",
        )?);
    }
    let n = p.runs.len();
    if p.runs.parameters.is_empty() {
        s.push_str("<p>The campaign disperses no parameter.</p>");
    } else {
        let b = bin_count(n);
        let _ = writeln!(
            s,
            "<p>Each dispersion in quantile bins: {b} bins of about {} runs each (deciles from 300 runs on, fewer bins of about 30 runs below; edges at the type 7 quantiles, ties merged).</p><div class=\"grid\">",
            n / b.max(1)
        );
        for (name, values) in &p.runs.parameters {
            let bins = success_by_bins(values, &p.runs.success);
            let items: Vec<(f64, f64, f64, f64, f64)> = bins
                .iter()
                .filter_map(|b| {
                    let w = b.success()?;
                    Some((
                        (b.lo + b.hi) / 2.0,
                        w.estimate,
                        w.lower,
                        w.upper,
                        (b.hi - b.lo) / 2.0,
                    ))
                })
                .collect();
            let (lo, hi) = bins
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, c), b| {
                    (a.min(b.lo), c.max(b.hi))
                });
            let frame = Frame {
                width: 420,
                height: 260,
                x: padded(lo, hi),
                y: rate_range(items.iter().map(|i| i.2)),
                x_axis: XAxis::Numeric(format!("{name}{}", unit(name))),
                y_label: "success rate".into(),
                color_bar: None,
                notes: vec![],
            };
            let series = [Series {
                name: "success rate".into(),
                color: PALETTE[0],
                marks: vec![Mark::Intervals {
                    items,
                    color: PALETTE[0],
                }],
            }];
            s.push_str(&figure(
                "by-dispersion",
                &format!("Success rate by {name}"),
                &format!("Each horizontal line spans one quantile bin of {name} at its runs' success rate, the vertical bar its 95 % Wilson interval; a trend across the bins means {name} matters."),
                &frame,
                &series,
            )?);
        }
        s.push_str("</div>");
    }
    s.push_str("</section>\n");
    Ok(s)
}

/// The ECDFs of the main metrics, and the comparison's verdict.
pub fn ecdfs(p: &Prepared) -> Result<String, ReportError> {
    let mut s = String::from("<section id=\"ecdfs\"><h2>Distributions of the main metrics</h2>\n");
    let sides: Vec<(String, &super::Runs)> = match &p.sides {
        Some([(a, ra), (b, rb)]) => vec![
            (format!("baseline {a}"), ra),
            (format!("candidate {b}"), rb),
        ],
        None => vec![("all runs".to_string(), &p.runs)],
    };
    if let Some(c) = &p.comparison {
        let _ = writeln!(
            s,
            "<div class=\"verdict verdict-{}\">{}</div>",
            c.verdict.as_str(),
            super::html::markdown_to_html(&crate::compare::markdown(c))
        );
    }
    s.push_str("<div class=\"grid\">");
    let mut drawn = 0;
    for m in &p.metrics {
        let per_side: Vec<Vec<f64>> = sides
            .iter()
            .map(|(_, r)| {
                let mut v: Vec<f64> = r
                    .metric(m)
                    .map(|v| {
                        v.iter()
                            .flatten()
                            .copied()
                            .filter(|x| x.is_finite())
                            .collect()
                    })
                    .unwrap_or_default();
                v.sort_by(f64::total_cmp);
                v
            })
            .collect();
        let pooled: Vec<f64> = per_side.iter().flatten().copied().collect();
        if pooled.is_empty() {
            continue;
        }
        let lo = pooled.iter().copied().fold(f64::INFINITY, f64::min);
        let mut hi = pooled.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let q99 = quantiles(&pooled, &[0.99]).map(|q| q[0]).unwrap_or(hi);
        let mut cut = String::new();
        if q99 > lo && hi - lo > 4.0 * (q99 - lo) {
            let beyond = pooled.iter().filter(|&&x| x > q99).count();
            cut = format!(" The x axis stops at the pooled p99 ({}): {beyond} larger values are off the right edge, where the curves reach 1.", value_text(q99));
            hi = q99;
        }
        let x = padded(lo, hi);
        let (w, h) = (460, 280);
        let area = Frame {
            width: w,
            height: h,
            x,
            y: (0.0, 1.0),
            x_axis: XAxis::Numeric(String::new()),
            y_label: String::new(),
            color_bar: None,
            notes: vec![],
        }
        .area();
        let series: Vec<Series> = sides
            .iter()
            .zip(&per_side)
            .enumerate()
            .map(|(k, ((name, _), v))| {
                let clipped: Vec<(f64, f64)> = ecdf_points(v)
                    .into_iter()
                    .map(|(a, b)| (a.min(x.1), b))
                    .collect();
                Series {
                    name: name.clone(),
                    color: PALETTE[k],
                    marks: vec![Mark::Line {
                        points: pixel_thin(&clipped, x, (0.0, 1.0), area.0, area.1),
                        color: PALETTE[k],
                        width: 2,
                    }],
                }
            })
            .collect();
        let left_out: Vec<String> = sides
            .iter()
            .zip(&per_side)
            .filter_map(|((name, r), v)| {
                let missing = r.len() - v.len();
                (missing > 0).then(|| format!("{missing} of {name} without a value"))
            })
            .collect();
        let frame = Frame {
            width: w,
            height: h,
            x,
            y: (0.0, 1.0),
            x_axis: XAxis::Numeric(format!("{m}{}", unit(m))),
            y_label: "fraction of runs ≤ x".into(),
            color_bar: None,
            notes: vec![],
        };
        let caption = format!(
            "The fraction of runs (y) whose {m} is at most x; a curve further right has larger values{}.{}{}",
            if sides.len() == 2 { ", so the candidate is worse where its curve lies right of the baseline's" } else { "" },
            if left_out.is_empty() { String::new() } else { format!(" Left out (null or NaN): {}.", left_out.join(", ")) },
            cut
        );
        s.push_str(&figure(
            "ecdf",
            &format!("ECDF of {m}"),
            &caption,
            &frame,
            &series,
        )?);
        drawn += 1;
    }
    if drawn == 0 {
        s.push_str("<p>No metric has a value yet.</p>");
    }
    s.push_str("</div></section>\n");
    Ok(s)
}

/// Every run over the two dispersions most associated with failure.
pub fn dispersion_space(p: &Prepared) -> Result<String, ReportError> {
    let mut s =
        String::from("<section id=\"dispersion-space\"><h2>Failures in dispersion space</h2>\n");
    let ranked = &p.association.ranked;
    if ranked.len() < 2 {
        s.push_str("<p>Fewer than two dispersed parameters: no scatter.</p></section>");
        return Ok(s);
    }
    let (a, b) = (&ranked[0].parameter, &ranked[1].parameter);
    let score = |x: &super::Associated| match x.index {
        Some(s) => format!("S = {s:.3}"),
        None => format!("r = {:+.3}", x.rank_biserial),
    };
    let col = |name: &str| {
        p.runs
            .parameters
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
            .unwrap_or(&[])
    };
    let (xa, xb) = (col(a), col(b));
    let mut ok = Vec::new();
    let mut failed = Vec::new();
    for i in 0..p.runs.len() {
        if let (Some(x), Some(y)) = (xa[i], xb[i]) {
            if p.runs.success[i] {
                ok.push((x, y));
            } else {
                failed.push((x, y));
            }
        }
    }
    let all: Vec<(f64, f64)> = ok.iter().chain(&failed).copied().collect();
    if all.is_empty() {
        s.push_str("<p>No run yet.</p></section>");
        return Ok(s);
    }
    let fold = |f: fn(&(f64, f64)) -> f64| {
        all.iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            })
    };
    let (x_lo, x_hi) = fold(|p| p.0);
    let (y_lo, y_hi) = fold(|p| p.1);
    let (xr, yr) = ((x_lo, x_hi), (y_lo, y_hi));
    let density = |pts: &[(f64, f64)], color, scale: f64| -> Mark {
        let counts = grid_counts(pts, xr, yr, GRID);
        let max = counts.iter().copied().max().unwrap_or(1).max(1) as f64;
        let (dx, dy) = ((x_hi - x_lo) / GRID as f64, (y_hi - y_lo) / GRID as f64);
        Mark::Cells(
            counts
                .iter()
                .enumerate()
                .filter(|(_, &c)| c > 0)
                .map(|(k, &c)| {
                    let (i, j) = ((k % GRID) as f64, (k / GRID) as f64);
                    (
                        (x_lo + i * dx, y_lo + j * dy),
                        (x_lo + (i + 1.0) * dx, y_lo + (j + 1.0) * dy),
                        color,
                        scale * (0.15 + 0.85 * (c as f64 / max).sqrt()),
                    )
                })
                .collect(),
        )
    };
    let n = all.len();
    let (runs_mark, rule) = if n <= SCATTER_POINTS {
        (
            Mark::Points {
                points: ok.clone(),
                color: GREY,
                alpha: 0.6,
                radius: 2,
            },
            String::new(),
        )
    } else {
        (
            density(&ok, GREY, 0.9),
            format!(" With more than {SCATTER_POINTS} runs the runs are a {GRID} × {GRID} histogram (darker grey: more successes)."),
        )
    };
    let mut color_bar = None;
    let (fail_mark, fail_rule) = if n <= SCATTER_POINTS {
        (
            Mark::Points {
                points: failed.clone(),
                color: FAILURE,
                alpha: 0.9,
                radius: 3,
            },
            String::new(),
        )
    } else {
        // Each cell with a failure in the colour of its failure rate.
        let runs = grid_counts(&all, xr, yr, GRID);
        let fails = grid_counts(&failed, xr, yr, GRID);
        let rate = |k: usize| fails[k] as f64 / runs[k].max(1) as f64;
        let (top, _) = scale_top((0..runs.len()).filter(|&k| fails[k] > 0).map(rate));
        color_bar = Some(("failure rate".to_string(), top));
        let (dx, dy) = ((x_hi - x_lo) / GRID as f64, (y_hi - y_lo) / GRID as f64);
        (
            Mark::Cells(
                (0..runs.len())
                    .filter(|&k| fails[k] > 0)
                    .map(|k| {
                        let (i, j) = ((k % GRID) as f64, (k / GRID) as f64);
                        (
                            (x_lo + i * dx, y_lo + j * dy),
                            (x_lo + (i + 1.0) * dx, y_lo + (j + 1.0) * dy),
                            heat(Some(rate(k)), top),
                            1.0,
                        )
                    })
                    .collect(),
            ),
            " Each cell holding a failure is coloured by its failure rate (failures / runs in the cell, scale right); grey cells had none.".to_string(),
        )
    };
    let series = [
        Series {
            name: format!("successes ({})", ok.len()),
            color: GREY,
            marks: vec![runs_mark],
        },
        Series {
            name: if n <= SCATTER_POINTS {
                format!("failures ({})", failed.len())
            } else {
                format!("failure rate per cell ({} failures)", failed.len())
            },
            color: FAILURE,
            marks: vec![fail_mark],
        },
    ];
    let frame = Frame {
        width: if color_bar.is_some() { 690 } else { 620 },
        height: 440,
        x: padded(x_lo, x_hi),
        y: padded(y_lo, y_hi),
        x_axis: XAxis::Numeric(format!("{a}{}", unit(a))),
        y_label: format!("{b}{}", unit(b)),
        color_bar,
        notes: vec![],
    };
    let why = if failed.is_empty() || ok.is_empty() {
        format!(
            "no run {} yet, so nothing ranks the dispersions: the first two in the file",
            if failed.is_empty() {
                "failed"
            } else {
                "succeeded"
            }
        )
    } else {
        format!(
            "chosen by {}: {} and {}",
            p.association.measure,
            score(&ranked[0]),
            score(&ranked[1])
        )
    };
    let caption = format!(
        "Every run at its {a} (x) and {b} (y), failures in red over the successes in grey; {why}. A red cluster is a region of the dispersion space where the controller fails.{rule}{fail_rule}"
    );
    s.push_str(&figure(
        "dispersion-scatter",
        &format!("Failures over {a} and {b}"),
        &caption,
        &frame,
        &series,
    )?);
    let _ = write!(
        s,
        "<details><summary>Every dispersion's association with failure</summary><table class=\"numbers\"><tr><th>parameter</th><th>first-order index S</th><th>rank-biserial r (&gt; 0: failures at larger values)</th></tr>{}</table></details>",
        ranked
            .iter()
            .map(|x| {
                format!(
                    "<tr><td>{}</td><td>{}</td><td>{:+.3}</td></tr>",
                    esc(&x.parameter),
                    x.index.map_or("–".into(), |s| format!("{s:.3}")),
                    x.rank_biserial
                )
            })
            .collect::<String>()
    );
    s.push_str("</section>\n");
    Ok(s)
}

/// The top of a heat scale (the highest rate, or 1 when every rate is 0)
/// and how a caption says it.
fn scale_top(rates: impl Iterator<Item = f64>) -> (f64, String) {
    let max = rates.fold(0.0f64, f64::max);
    if max > 0.0 {
        (
            max,
            format!("white none, dark red the highest, {}", proportion_text(max)),
        )
    } else {
        (1.0, "all white: none of them failed".into())
    }
}

/// The rotor heat maps: one and two failed rotors.
pub fn rotor_maps(p: &Prepared) -> Result<String, ReportError> {
    let mut s = String::from("<section id=\"rotors\"><h2>Rotor failures</h2>\n");
    let rates = rotor_rates(&p.runs.failed_rotors, &p.runs.success);
    let positions = rotor_positions(&p.geometry);
    let reach = positions
        .iter()
        .map(|r| r.forward_m.hypot(r.right_m))
        .fold(1.0f64, f64::max)
        + 0.9;
    let frame = |bar_title: &str, max: f64| Frame {
        width: 560,
        height: 490,
        x: (-reach, reach),
        y: (-reach, reach),
        x_axis: XAxis::None,
        y_label: String::new(),
        color_bar: Some((bar_title.to_string(), max)),
        notes: vec![(0.0, reach - 0.35, "▲ nose".into())],
    };
    let at = |j: u32| {
        positions
            .iter()
            .find(|r| r.rotor == j)
            .map(|r| (r.right_m, r.forward_m))
    };
    if rates.single.is_empty() {
        s.push_str("<p>No run had exactly one faulted rotor: no single-rotor map.</p>");
    } else {
        let (max, scale_words) = scale_top(rates.single.values().filter_map(|c| c.rate()));
        let discs: Vec<((f64, f64), plotters::style::RGBColor, String)> = positions
            .iter()
            .map(|r| {
                let cell = rates.single.get(&r.rotor).copied().unwrap_or_default();
                (
                    (r.right_m, r.forward_m),
                    heat(cell.rate(), max),
                    r.rotor.to_string(),
                )
            })
            .collect();
        let texts: Vec<((f64, f64), String)> = positions
            .iter()
            .map(|r| {
                let cell = rates.single.get(&r.rotor).copied().unwrap_or_default();
                let t = match cell.rate() {
                    Some(x) => format!("{} ({}/{})", proportion_text(x), cell.failures, cell.runs),
                    None => "no run".into(),
                };
                ((r.right_m, r.forward_m), t)
            })
            .collect();
        let series = [Series {
            name: "rotors".into(),
            color: FAILURE,
            marks: vec![
                Mark::Discs {
                    items: discs,
                    radius: 15,
                },
                Mark::Texts {
                    items: texts,
                    offset_px: 24,
                    size: 10,
                },
            ],
        }];
        let runs: u64 = rates.single.values().map(|c| c.runs).sum();
        s.push_str(&figure(
            "rotor-single",
            "Failure rate per rotor, one rotor faulted",
            &format!("Each disc is a rotor where it sits, seen from above with the nose up; its colour is the failure rate of the {runs} runs whose only faulted rotor it was (failed_rotors = [j]; {scale_words}; grey: no such run), written under it with failures/runs."),
            &frame("failure rate", max),
            &series,
        )?);
    }
    if rates.pairs.is_empty() {
        s.push_str("<p>No run had exactly two faulted rotors: no pair map.</p>");
    } else {
        let (max, scale_words) = scale_top(rates.pairs.values().filter_map(|c| c.rate()));
        let mut pairs: Vec<(&(u32, u32), &super::rotors::Cell)> = rates.pairs.iter().collect();
        // Lightest first, so the worst pairs are drawn on top.
        pairs.sort_by(|a, b| {
            a.1.rate()
                .unwrap_or(0.0)
                .total_cmp(&b.1.rate().unwrap_or(0.0))
        });
        // Each chord bows a little to the left of its direction from the
        // lower-numbered rotor (a quadratic Bézier through a control point
        // 18 % of its length off the middle), so chords along one line of
        // rotors stay apart.
        let chords = |zero: bool| -> Vec<Mark> {
            pairs
                .iter()
                .filter(|(_, c)| (c.failures == 0) == zero)
                .filter_map(|(&(i, j), c)| {
                    let color = if zero {
                        plotters::style::RGBColor(200, 200, 200)
                    } else {
                        heat(c.rate(), max)
                    };
                    let (a, b) = (at(i)?, at(j)?);
                    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
                    let ctrl = ((a.0 + b.0) / 2.0 - 0.18 * dy, (a.1 + b.1) / 2.0 + 0.18 * dx);
                    let points = (0..=16)
                        .map(|k| {
                            let t = k as f64 / 16.0;
                            let (u, v, w) = ((1.0 - t) * (1.0 - t), 2.0 * t * (1.0 - t), t * t);
                            (
                                u * a.0 + v * ctrl.0 + w * b.0,
                                u * a.1 + v * ctrl.1 + w * b.1,
                            )
                        })
                        .collect();
                    Some(Mark::Line {
                        points,
                        color,
                        width: if zero { 1 } else { 3 },
                    })
                })
                .collect()
        };
        let discs = positions
            .iter()
            .map(|r| {
                (
                    (r.right_m, r.forward_m),
                    plotters::style::RGBColor(255, 255, 255),
                    r.rotor.to_string(),
                )
            })
            .collect();
        let series = [
            Series {
                name: "pairs".into(),
                color: FAILURE,
                marks: chords(true).into_iter().chain(chords(false)).collect(),
            },
            Series {
                name: "rotors".into(),
                color: GREY,
                marks: vec![Mark::Discs {
                    items: discs,
                    radius: 11,
                }],
            },
        ];
        let runs: u64 = rates.pairs.values().map(|c| c.runs).sum();
        s.push_str(&figure(
            "rotor-pairs",
            "Failure rate per rotor pair, two rotors faulted",
            &format!("Each chord joins the two rotors of a pair faulted together; its colour is the failure rate of the {runs} runs whose faulted rotors were exactly that pair ({} pairs flown; {scale_words}); a thin grey chord is a pair flown without a failure, a pair never flown has no chord. The worst pairs are listed below.", rates.pairs.len()),
            &frame("failure rate", max),
            &series,
        )?);
        pairs.reverse();
        let _ = write!(
            s,
            "<table class=\"numbers\"><caption>The worst pairs</caption><tr><th>rotors</th><th>runs</th><th>failures</th><th>rate</th><th>95 % Wilson</th></tr>{}</table>",
            pairs
                .iter()
                .take(10)
                .map(|(&(i, j), c)| {
                    let w = wilson(c.failures, c.runs, 0.95).ok();
                    format!(
                        "<tr><td>{i}, {j}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                        c.runs,
                        c.failures,
                        rate_text(c.rate()),
                        interval_text(w.map(|w| [w.lower, w.upper]))
                    )
                })
                .collect::<String>()
        );
    }
    s.push_str("</section>\n");
    Ok(s)
}

/// A list of numbers as text.
fn list(v: &[f64]) -> String {
    v.iter()
        .map(|x| value_text(*x))
        .collect::<Vec<_>>()
        .join(", ")
}

/// One time-series plot of a re-flown run.
fn series_plot(
    kind: &str,
    title: &str,
    caption: &str,
    y_label: &str,
    t: &[f64],
    lines: Vec<(String, Vec<f64>, plotters::style::RGBColor, u32)>,
    size: (u32, u32),
) -> Result<String, ReportError> {
    let t_hi = t.iter().copied().fold(0.0f64, f64::max);
    let t_lo = t.first().copied().unwrap_or(0.0);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, y, _, _) in &lines {
        for v in y.iter().filter(|v| v.is_finite()) {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    let frame = Frame {
        width: size.0,
        height: size.1,
        x: (t_lo, t_hi.max(t_lo + 1e-9)),
        y: padded(lo, hi),
        x_axis: XAxis::Numeric("t [s]".into()),
        y_label: y_label.into(),
        color_bar: None,
        notes: vec![],
    };
    let (w, h) = frame.area();
    let series: Vec<Series> = lines
        .into_iter()
        .map(|(name, y, color, width)| Series {
            name,
            color,
            marks: vec![Mark::Line {
                points: pixel_thin(&min_max(t, &y, SERIES_BUCKETS), frame.x, frame.y, w, h),
                color,
                width,
            }],
        })
        .collect();
    figure(kind, title, caption, &frame, &series)
}

/// A colour halfway to white (a reference line's).
fn tint(c: plotters::style::RGBColor) -> plotters::style::RGBColor {
    let f = |x: u8| ((x as u16 + 255) / 2) as u8;
    plotters::style::RGBColor(f(c.0), f(c.1), f(c.2))
}

/// The paragraph and plots of one worst run's re-flight, `lead` opening
/// its sentence ("Re-flown", "Re-flown from its row"): what the plain and
/// the rare-event reports show under each run they list.
pub(crate) fn replay_html(
    replays: &[Replay],
    run_index: u64,
    lead: &str,
    failed: &[u32],
) -> Result<String, ReportError> {
    Ok(match replays.iter().find(|r| r.run_index == run_index) {
        None => "<p>Not re-flown (no time series in this report).</p>".into(),
        Some(Replay { flight: Err(e), .. }) => {
            format!("<p>Could not be re-flown: {}</p>", esc(e))
        }
        Some(Replay {
            flight: Ok(ts),
            wall_time_s,
            identical_to_stored,
            ..
        }) => format!(
            "<p>{lead} in {wall_time_s:.2} s ({} samples){}.</p>{}",
            ts.len(),
            match identical_to_stored {
                Some(true) => "; its report equals the stored row bit for bit",
                Some(false) => "; its report DIFFERS from the stored row",
                None => "",
            },
            flight_plots(ts, failed)?
        ),
    })
}

/// The plots of a re-flown run: x, y, z against their references, the
/// attitude, α and α̂ of the failed rotors, and each barrier.
pub(crate) fn flight_plots(ts: &Timeseries, failed: &[u32]) -> Result<String, ReportError> {
    let col = |n: &str| ts.column(n).map(<[f64]>::to_vec).unwrap_or_default();
    let t = col("t_s");
    let small = (410, 220);
    let mut s = String::from("<div class=\"grid\">");
    for (k, (axis, name)) in [("x", "north x"), ("y", "east y"), ("z", "down z")]
        .iter()
        .enumerate()
    {
        s.push_str(&series_plot(
            "replay-position",
            &format!("Position {name} and its reference"),
            &format!("The flown {name} (thin, dark) on the reference trajectory's (wide, light), NED axes{}; where the dark line leaves the light band the vehicle is off its reference.", if *axis == "z" { " (z is down: climbing is z falling)" } else { "" }),
            &format!("{axis} [m]"),
            &t,
            // The reference first and wider, so the flown line lies on it
            // and a tracking error shows as the two parting.
            vec![
                (format!("{axis} reference"), col(&format!("{axis}_ref_m")), tint(PALETTE[k]), 4),
                (format!("{axis} flown"), col(&format!("{axis}_m")), PALETTE[k], 1),
            ],
            small,
        )?);
    }
    let mut lines = Vec::new();
    for (k, (axis, name)) in [("phi", "φ roll"), ("theta", "θ pitch"), ("psi", "ψ yaw")]
        .iter()
        .enumerate()
    {
        let deg = |v: Vec<f64>| v.into_iter().map(f64::to_degrees).collect::<Vec<_>>();
        lines.push((
            name.to_string(),
            deg(col(&format!("{axis}_rad"))),
            PALETTE[k],
            2,
        ));
        lines.push((
            format!("{name} reference"),
            deg(col(&format!("{axis}_ref_rad"))),
            tint(PALETTE[k]),
            1,
        ));
    }
    s.push_str(&series_plot(
        "replay-attitude",
        "Attitude and its reference",
        "Roll, pitch and yaw (dark) against the attitude the outer loop asked for (light, same colour), in degrees; large or growing gaps after a fault are the inner loop struggling.",
        "angle [deg]",
        &t,
        lines,
        small,
    )?);
    if failed.is_empty() {
        s.push_str("<p>No rotor failed in this run: no α plot.</p>");
    } else {
        let mut lines = Vec::new();
        for (k, j) in failed.iter().enumerate() {
            let c = PALETTE[k % PALETTE.len()];
            lines.push((format!("α rotor {j}"), col(&format!("alpha_{j:02}")), c, 2));
            lines.push((
                format!("α̂ rotor {j}"),
                col(&format!("alpha_hat_{j:02}")),
                tint(c),
                2,
            ));
        }
        s.push_str(&series_plot(
            "replay-alpha",
            "Rotor effectiveness α and its estimate α̂, failed rotors",
            "For each failed rotor its true effectiveness α (dark; 1 healthy, 0 dead) and the FDD's estimate α̂ (light, same colour); the time α̂ takes to follow α after the fault is the detection delay.",
            "effectiveness",
            &t,
            lines,
            small,
        )?);
    }
    for (k, (h, _)) in BARRIERS.iter().enumerate() {
        s.push_str(&series_plot(
            "replay-barrier",
            &format!("Barrier function {h}"),
            &format!("{h} over the flight (its own unit) with the barrier at 0 in black: the run is safe while {h} stays above the black line; a dip below it is a violation."),
            h,
            &t,
            vec![
                (h.to_string(), col(h), PALETTE[k], 2),
                ("barrier 0".into(), vec![0.0; t.len()], plotters::style::RGBColor(0, 0, 0), 1),
            ],
            small,
        )?);
    }
    s.push_str("</div>");
    Ok(s)
}

/// The worst runs, their parameters and (when re-flown) their time series.
pub fn worst(p: &Prepared, replays: &[Replay]) -> Result<String, ReportError> {
    let mut s = String::from("<section id=\"worst\"><h2>The worst runs</h2>\n");
    let by = &p.worst_by;
    let _ = writeln!(
        s,
        "<p>Worst first: the failed runs (success false), then the others; within each, by the {} {by}{}. Each re-flown run is flown again from its run index alone, as `gauntlet campaign replay` does.</p>",
        if super::lower_is_worse(by) { "lowest" } else { "highest" },
        unit(by)
    );
    if p.worst.is_empty() {
        s.push_str("<p>No run to show.</p></section>");
        return Ok(s);
    }
    let r = &p.runs;
    for (rank, WorstRun { row, run_index }) in p.worst.iter().enumerate() {
        let i = *row;
        let _ = writeln!(
            s,
            "<article class=\"run\" id=\"run-{run_index}\"><h3>{}. Run {run_index}</h3>",
            rank + 1
        );
        let mut rows = vec![
            ("run_index".to_string(), run_index.to_string()),
            (
                "seed".into(),
                r.seed[i].map_or("–".into(), |v| v.to_string()),
            ),
            ("variant".into(), r.variant[i].clone()),
            ("outcome".into(), r.outcome[i].clone()),
            ("success".into(), r.success[i].to_string()),
            (
                "failure_reason".into(),
                r.failure_reason[i].clone().unwrap_or_else(|| "–".into()),
            ),
            (
                "failed_rotors".into(),
                r.failed_rotors[i]
                    .iter()
                    .map(u32::to_string)
                    .collect::<Vec<_>>()
                    .join(", "),
            ),
            ("fault_severities".into(), list(&r.fault_severities[i])),
            ("fault_onsets_s".into(), list(&r.fault_onsets_s[i])),
            (
                format!("{by}{}", unit(by)),
                r.metric(by)
                    .and_then(|v| v[i])
                    .map_or("–".into(), |x| format!("{x:.4}")),
            ),
        ];
        for (name, v) in &r.parameters {
            rows.push((
                format!("{name}{}", unit(name)),
                v[i].map_or("–".into(), value_text),
            ));
        }
        let _ = write!(
            s,
            "<table class=\"numbers params\">{}</table>",
            rows.iter()
                .map(|(k, v)| format!("<tr><th>{}</th><td>{}</td></tr>", esc(k), esc(v)))
                .collect::<String>()
        );
        s.push_str(&replay_html(
            replays,
            *run_index,
            "Re-flown",
            &r.failed_rotors[i],
        )?);
        s.push_str("</article>\n");
    }
    s.push_str("</section>\n");
    Ok(s)
}
