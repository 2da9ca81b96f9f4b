//! The report of a `[rare_event]` campaign (issue #18 item 4): its
//! estimator's p̂_fail with CoV and 95 % interval, the strata (trusted or
//! not, and why), the levels or stages, the margin distribution of each
//! level, the failing runs with their replay commands, and the worst of
//! them re-flown.
//!
//! Its runs are drawn adaptively towards failure, so their failure fraction
//! is not a probability and appears nowhere; the sections of the plain
//! report that treat the runs as i.i.d. draws of the campaign's
//! distribution (success rate with Wilson intervals, rates by factor and
//! dispersion bin, failures in dispersion space, rotor heat maps,
//! sensitivity indices, metric ECDFs) are left out, saying so.

use std::fmt::Write;

use gauntlet_engine::campaign::rare_event::RareMethod;
use polars::prelude::*;
use serde_json::json;

use super::data::{self, Runs};
use super::format::esc;
use super::plot::{padded, Frame, Mark, Series, XAxis, FAILURE, PALETTE};
use super::sections::{figure, replay_html};
use super::thin::{ecdf_points, pixel_thin};
use super::{flown, Replay, ReportError, ReportRequest, WorstRun};
use crate::campaign_stats::scan;
use crate::compare::{Comparison, RareReport};

/// At most this many failing runs are listed (lowest margin first).
pub const LISTED_FAILURES: usize = 100;

/// A rare-event report's numbers.
pub(crate) struct RarePrepared {
    pub(crate) id: String,
    pub(crate) status: String,
    pub(crate) finished: bool,
    pub(crate) runs_total: u64,
    pub(crate) flown: Vec<(String, serde_json::Value)>,
    pub(crate) summary: RareReport,
    /// The runs (identity, outcome, faults, margin), in run-index order.
    pub(crate) runs: Runs,
    /// Their `rare_*` position, aligned with `runs`.
    pub(crate) tags: Tags,
    pub(crate) comparison: Option<Comparison>,
    /// The failing runs, lowest margin first (all of them).
    pub(crate) failing: Vec<usize>,
    /// The ones to re-fly.
    pub(crate) worst: Vec<WorstRun>,
    /// What the replay commands name the campaign directory.
    pub(crate) replay_dir: String,
}

/// Each run's place in its estimator.
#[derive(Debug, Clone, Default)]
pub(crate) struct Tags {
    pub(crate) stratum: Vec<Option<u32>>,
    pub(crate) level: Vec<Option<u32>>,
    pub(crate) chain: Vec<Option<u32>>,
}

impl RarePrepared {
    fn margin(&self, row: usize) -> Option<f64> {
        self.runs.metric("margin").and_then(|m| m[row])
    }
}

/// The `rare_*` columns, in run-index order (as [`data::read`] reads).
fn read_tags(parts: &[std::path::PathBuf]) -> Result<(Vec<u64>, Tags), ReportError> {
    if parts.is_empty() {
        return Ok((Vec::new(), Tags::default()));
    }
    let columns: Vec<String> = ["run_index", "rare_stratum", "rare_level", "rare_chain"]
        .map(str::to_string)
        .to_vec();
    let schema = scan::schema(parts).map_err(ReportError::Stats)?;
    for c in &columns {
        if schema.get(c).is_none() {
            return Err(ReportError::Read(format!(
                "the parts have no `{c}` column: they were not written by a [rare_event] campaign"
            )));
        }
    }
    let df = scan::read(parts, &columns).map_err(ReportError::Stats)?;
    let e = |e: PolarsError| ReportError::Read(e.to_string());
    let u32s = |name: &str| -> Result<Vec<Option<u32>>, ReportError> {
        Ok(df
            .column(name)
            .and_then(|c| c.cast(&DataType::UInt32))
            .map_err(e)?
            .u32()
            .map_err(e)?
            .iter()
            .collect())
    };
    let index: Vec<u64> = df
        .column("run_index")
        .and_then(|c| c.cast(&DataType::UInt64))
        .map_err(e)?
        .u64()
        .map_err(e)?
        .iter()
        .map(|v| v.unwrap_or(u64::MAX))
        .collect();
    Ok((
        index,
        Tags {
            stratum: u32s("rare_stratum")?,
            level: u32s("rare_level")?,
            chain: u32s("rare_chain")?,
        },
    ))
}

/// Reads the runs and puts the estimator's report beside them.
pub(crate) fn prepare(
    req: &ReportRequest<'_>,
    summary: &RareReport,
    comparison: Option<Comparison>,
) -> Result<RarePrepared, ReportError> {
    (req.progress)(&format!("reading {} part files", req.parts.len()));
    let runs = data::read(req.parts, &["margin".to_string()])?;
    let (index, tags) = read_tags(req.parts)?;
    if index != runs.run_index {
        return Err(ReportError::Read(
            "the parts' run indices changed while they were read".into(),
        ));
    }
    let margins: Vec<Option<f64>> = runs
        .metric("margin")
        .map_or_else(|| vec![None; runs.len()], <[Option<f64>]>::to_vec);
    let mut failing: Vec<usize> = (0..runs.len())
        .filter(|&i| margins[i].is_some_and(|m| m < 0.0))
        .collect();
    failing.sort_by(|&a, &b| {
        margins[a]
            .unwrap_or(0.0)
            .total_cmp(&margins[b].unwrap_or(0.0))
            .then(runs.run_index[a].cmp(&runs.run_index[b]))
    });
    let worst = failing
        .iter()
        .take(req.worst)
        .map(|&row| WorstRun {
            row,
            run_index: runs.run_index[row],
        })
        .collect();
    Ok(RarePrepared {
        id: req.id.to_string(),
        status: req.status.to_string(),
        finished: req.finished,
        runs_total: req.runs_total,
        flown: flown(req.spec),
        summary: summary.clone(),
        runs,
        tags,
        comparison,
        failing,
        worst,
        replay_dir: req.replay_dir.unwrap_or("DIR").to_string(),
    })
}

fn sci(x: Option<f64>) -> String {
    x.filter(|x| x.is_finite())
        .map_or("–".into(), |x| format!("{x:.3e}"))
}

fn cov_text(x: Option<f64>) -> String {
    x.map_or("–".into(), |c| format!("{c:.3}"))
}

/// The estimate, as `campaign summary` prints it.
fn headline(p: &RarePrepared) -> String {
    let r = &p.summary;
    let mut s = String::from("<section id=\"estimate\"><h2>The estimate</h2>\n");
    if !p.finished || !r.finished {
        let _ = writeln!(
            s,
            "<p class=\"banner\">This campaign has not finished (status {}): its estimators have recorded {} runs and give no estimate until every stratum has finished.</p>",
            esc(&p.status),
            r.runs
        );
    }
    let _ = writeln!(
        s,
        "<p class=\"status\">campaign {} ({}): {}, {} runs flown (budget {})</p>",
        esc(&p.id),
        esc(&p.status),
        r.method.in_words(),
        r.runs,
        p.runs_total
    );
    let untrusted = r.uninformative_probability.unwrap_or(0.0) > 0.0;
    match (r.p_fail, r.lower95, r.upper95) {
        (Some(pf), Some(_), Some(hi)) if pf == 0.0 && untrusted => {
            let _ = writeln!(
                s,
                "<p class=\"headline\">p_fail: <span class=\"big\">no trusted estimate</span>; bounded by [0, <span data-value=\"rare_event.upper95\">{}</span>] (see the strata below)</p>",
                sci(Some(hi))
            );
        }
        (Some(pf), Some(lo), Some(hi)) => {
            let _ = writeln!(
                s,
                "<p class=\"headline\">p_fail = <span class=\"big\" data-value=\"rare_event.p_fail\">{}</span> (CoV <span data-value=\"rare_event.cov\">{}</span>), 95 % interval [<span data-value=\"rare_event.lower95\">{}</span>, <span data-value=\"rare_event.upper95\">{}</span>]</p>",
                sci(Some(pf)),
                cov_text(r.cov),
                sci(Some(lo)),
                sci(Some(hi))
            );
        }
        _ => {
            let _ = writeln!(
                s,
                "<p class=\"headline\">p_fail: not estimated yet (the estimators have not finished)</p>"
            );
        }
    }
    let _ = writeln!(
        s,
        "<p>p̂_fail = Σ<sub>s</sub> P<sub>s</sub> p̂<sub>s</sub> over the fault strata with a trusted estimate; the CoV includes the Markov chains' correlation; the interval is log-normal in p̂ and its CoV, its upper end raised by the probability of the strata that only bound p_fail.</p>"
    );
    if r.omitted_probability > 0.0 {
        let _ = writeln!(
            s,
            "<p>Strata not flown (below min_stratum_probability): total probability {}, added to the upper end.</p>",
            sci(Some(r.omitted_probability))
        );
    }
    if let Some(u) = r.uninformative_probability.filter(|u| *u > 0.0) {
        let _ = writeln!(
            s,
            "<p>Strata without a trusted estimate (no failure seen, out of budget, or too few effective samples): total probability {}, added to the upper end.</p>",
            sci(Some(u))
        );
    }
    let _ = writeln!(
        s,
        "<p class=\"omitted\">Left out: the success rate with its Wilson interval, rates by fault count, variant and dispersion bin, failures in dispersion space, rotor heat maps, sensitivity indices and metric distributions — they treat the runs as i.i.d. draws of the campaign's distribution, and this campaign's estimator draws them adaptively towards failure.</p>"
    );
    let _ = writeln!(
        s,
        "<details><summary>What was flown (campaign.json)</summary><table class=\"numbers params\">{}</table></details>",
        p.flown
            .iter()
            .map(|(k, v)| {
                let text = match v {
                    serde_json::Value::String(s) => s.clone(),
                    other => other.to_string(),
                };
                format!("<tr><th>{}</th><td><code>{}</code></td></tr>", esc(k), esc(&text))
            })
            .collect::<String>()
    );
    s.push_str("</section>\n");
    s
}

/// The strata, trusted or not and why, and their levels.
fn strata(p: &RarePrepared) -> String {
    let r = &p.summary;
    let ss = r.method == RareMethod::SubsetSimulation;
    let mut s = String::from("<section id=\"strata\"><h2>Fault strata and levels</h2>\n");
    let _ = writeln!(
        s,
        "<p>Each discrete fault combination is a stratum with its own estimator, its probability P<sub>s</sub> from the fault dispersion; a stratum enters p̂_fail only when its estimate is trusted (it converged to margin 0, saw failures{}).</p>",
        if ss { "" } else { ", and has at least 100 effective samples" }
    );
    s.push_str("<table class=\"numbers\" data-table=\"strata\"><tr><th>stratum</th><th>faults</th><th>P<sub>s</sub></th><th>inputs</th><th>runs</th><th>p̂<sub>s</sub></th><th>CoV</th><th>95 % interval</th><th>trusted</th></tr>\n");
    for st in &r.strata {
        let _ = writeln!(
            s,
            "<tr data-stratum=\"{}\"><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>[{}, {}]</td><td>{}</td></tr>",
            st.stratum,
            st.stratum,
            esc(&st.faults),
            sci(Some(st.probability)),
            st.dim,
            st.runs,
            sci(st.p),
            cov_text(st.cov),
            sci(st.lower95),
            sci(st.upper95),
            match st.untrusted_because() {
                None => "yes".to_string(),
                Some(why) => format!("no: {}", esc(&why)),
            }
        );
    }
    s.push_str("</table>\n");
    for st in &r.strata {
        let _ = write!(
            s,
            "<table class=\"numbers\" data-table=\"levels\" data-stratum=\"{}\"><caption>Stratum {}: {}</caption>",
            st.stratum,
            st.stratum,
            esc(&st.faults)
        );
        if ss {
            s.push_str("<tr><th>level</th><th>threshold b<sub>j</sub></th><th>conditional fraction P<sub>j</sub></th><th>acceptance</th><th>CoV δ<sub>j</sub></th><th>runs</th></tr>");
        } else {
            s.push_str("<tr><th>stage</th><th>threshold γ<sub>t</sub></th><th>its draws below 0 (unweighted)</th><th>runs</th></tr>");
        }
        for l in &st.levels {
            if ss {
                let _ = write!(
                    s,
                    "<tr><td>{}</td><td>{:.4}</td><td>{:.4}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                    l.level,
                    l.threshold,
                    l.fraction,
                    l.acceptance.map_or("–".into(), |a| format!("{a:.3}")),
                    cov_text(l.cov),
                    l.runs
                );
            } else {
                let _ = write!(
                    s,
                    "<tr><td>{}</td><td>{:.4}</td><td>{:.4}</td><td>{}</td></tr>",
                    l.level, l.threshold, l.fraction, l.runs
                );
            }
        }
        s.push_str("</table>");
        if let Some(ess) = st.effective_sample_size {
            let _ = write!(
                s,
                "<p>Stratum {}: effective sample size of the final stage {ess:.0}{}.</p>",
                st.stratum,
                if st.reliable == Some(false) {
                    " — too few (< 100): the stated CoV understates the error, so the stratum only bounds p_fail"
                } else {
                    ""
                }
            );
        }
        s.push('\n');
    }
    if ss {
        s.push_str("<p>Subset simulation: level 0 is N runs drawn from the campaign's distribution; b<sub>j</sub> splits it so that a fraction p0 lies below, and the next level's Markov chains, started from those, keep only candidates below b<sub>j</sub>. P<sub>j</sub> is the fraction of level j below the next threshold (0 for the last level), and p̂<sub>s</sub> = Π P<sub>j</sub>; δ<sub>j</sub> includes the chains' correlation.</p>\n");
    } else {
        s.push_str("<p>Importance sampling: each cross-entropy stage fits the proposal to its draws below γ<sub>t</sub>; the final stage's draws, weighted by φ/q, give p̂<sub>s</sub>. A stage's unweighted fraction below 0 describes the proposal, not p_fail.</p>\n");
    }
    s.push_str("</section>\n");
    s
}

/// Per stratum, the ECDF of the margin of each level's runs, with its
/// threshold and the failure line at 0.
fn margins(p: &RarePrepared) -> Result<String, ReportError> {
    let mut s =
        String::from("<section id=\"margins\"><h2>Margins by level</h2>\n<div class=\"grid\">");
    let margin = |i: usize| p.margin(i);
    let ss = p.summary.method == RareMethod::SubsetSimulation;
    let mut drawn = 0;
    for st in &p.summary.strata {
        let mut by_level: Vec<(u32, Vec<f64>)> = Vec::new();
        for i in 0..p.runs.len() {
            if p.tags.stratum[i] != Some(st.stratum) {
                continue;
            }
            let (Some(level), Some(m)) = (p.tags.level[i], margin(i)) else {
                continue;
            };
            match by_level.iter_mut().find(|(l, _)| *l == level) {
                Some((_, v)) => v.push(m),
                None => by_level.push((level, vec![m])),
            }
        }
        if by_level.is_empty() {
            continue;
        }
        by_level.sort_by_key(|(l, _)| *l);
        for (_, v) in &mut by_level {
            v.sort_by(f64::total_cmp);
        }
        let all = by_level.iter().flat_map(|(_, v)| v.iter().copied());
        let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        let x = padded(lo.min(0.0), hi.max(0.0));
        let y = (0.0, 1.0);
        let frame = Frame {
            width: 560,
            height: 320,
            x,
            y,
            x_axis: XAxis::Numeric("margin (failure below 0)".into()),
            y_label: "fraction of the level's runs ≤ x".into(),
            color_bar: None,
            notes: vec![],
        };
        let (w, h) = frame.area();
        let mut series: Vec<Series> = by_level
            .iter()
            .enumerate()
            .map(|(k, (level, v))| {
                let color = PALETTE[k % PALETTE.len()];
                let mut marks = vec![Mark::Line {
                    points: pixel_thin(&ecdf_points(v), x, y, w, h),
                    color,
                    width: 2,
                }];
                // The threshold the level was split at (the next level's
                // conditioning), dashed in its colour.
                if let Some(b) = st
                    .levels
                    .iter()
                    .find(|l| l.level == *level)
                    .map(|l| l.threshold)
                    .filter(|b| b.is_finite() && *b != 0.0)
                {
                    marks.push(Mark::Line {
                        points: vec![(b, 0.0), (b, 1.0)],
                        color,
                        width: 1,
                    });
                }
                Series {
                    name: format!(
                        "{} {level} ({} runs)",
                        if ss { "level" } else { "stage" },
                        v.len()
                    ),
                    color,
                    marks,
                }
            })
            .collect();
        series.push(Series {
            name: "margin 0 (failure)".into(),
            color: FAILURE,
            marks: vec![Mark::Line {
                points: vec![(0.0, 0.0), (0.0, 1.0)],
                color: FAILURE,
                width: 1,
            }],
        });
        let caption = if ss {
            "For each level, the fraction of its flown runs (y) whose margin is at most x, and the threshold the level is split at for the next one (thin, in its colour). Level 0 is drawn from the campaign's distribution; a later level's runs are its Markov chains' candidates, accepted only below the previous level's threshold, so the curves move left towards 0 (red), where a run fails. These are the estimator's own draws, not the campaign's distribution: only the estimate above is a probability (and P_j counts the chains' states, which repeat where a candidate was rejected, so it is not read off these curves)."
        } else {
            "For each cross-entropy stage, the fraction of its runs (y) whose margin is at most x, the stage's threshold γ thin in its colour; the proposal moves the draws towards 0 (red), where a run fails. Unweighted draws of the proposal, not the campaign's distribution: only the estimate above is a probability."
        };
        s.push_str(&figure(
            "rare-margins",
            &format!(
                "Stratum {} ({}): margins by {}",
                st.stratum,
                st.faults,
                if ss { "level" } else { "stage" }
            ),
            caption,
            &frame,
            &series,
        )?);
        drawn += 1;
    }
    if drawn == 0 {
        s.push_str("<p>No run with a margin yet.</p>");
    }
    s.push_str("</div></section>\n");
    Ok(s)
}

/// The failing runs, lowest margin first, with their replay commands.
fn failing(p: &RarePrepared) -> String {
    let mut s = String::from("<section id=\"failing\"><h2>Failing runs</h2>\n");
    let n = p.failing.len();
    let _ = writeln!(
        s,
        "<p>{n} run{} with margin &lt; 0, lowest margin first{}. The estimator draws runs towards failure on purpose, so this count says where the failures are, not how likely they are. Each run replays alone from its row (<code>rare_stratum</code>, <code>rare_u</code>, <code>seed</code>).</p>",
        if n == 1 { "" } else { "s" },
        if n > LISTED_FAILURES { format!(" (the first {LISTED_FAILURES} listed)") } else { String::new() }
    );
    if n == 0 {
        s.push_str("</section>\n");
        return s;
    }
    s.push_str("<table class=\"numbers\" data-table=\"failing\"><tr><th>run</th><th>stratum</th><th>level</th><th>chain</th><th>margin</th><th>outcome</th><th>failed rotors</th><th>replay</th></tr>\n");
    let opt = |x: Option<u32>| x.map_or("–".into(), |v| v.to_string());
    for &i in p.failing.iter().take(LISTED_FAILURES) {
        let k = p.runs.run_index[i];
        let _ = writeln!(
            s,
            "<tr data-run=\"{k}\"><td>{k}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td><code>gauntlet campaign replay {} --run {k}</code></td></tr>",
            opt(p.tags.stratum[i]),
            opt(p.tags.level[i]),
            opt(p.tags.chain[i]),
            p.margin(i).map_or("–".into(), |m| format!("{m:.4}")),
            esc(&p.runs.outcome[i]),
            p.runs.failed_rotors[i]
                .iter()
                .map(u32::to_string)
                .collect::<Vec<_>>()
                .join(", "),
            esc(&p.replay_dir),
        );
    }
    s.push_str("</table></section>\n");
    s
}

/// The worst failing runs, re-flown by the caller.
fn reflown(p: &RarePrepared, replays: &[Replay]) -> Result<String, ReportError> {
    let mut s =
        String::from("<section id=\"worst\"><h2>The lowest-margin failing runs, re-flown</h2>\n");
    if p.worst.is_empty() {
        s.push_str("<p>No failing run to show.</p></section>\n");
        return Ok(s);
    }
    for (rank, w) in p.worst.iter().enumerate() {
        let i = w.row;
        let _ = writeln!(
            s,
            "<article class=\"run\" id=\"run-{}\"><h3>{}. Run {} (stratum {}, margin {})</h3>",
            w.run_index,
            rank + 1,
            w.run_index,
            p.tags.stratum[i].map_or("–".into(), |v| v.to_string()),
            p.margin(i).map_or("–".into(), |m| format!("{m:.4}")),
        );
        s.push_str(&replay_html(
            replays,
            w.run_index,
            "Re-flown from its row",
            &p.runs.failed_rotors[i],
        )?);
        s.push_str("</article>\n");
    }
    s.push_str("</section>\n");
    Ok(s)
}

/// The JSON `gauntlet campaign summary --json` prints for the campaign.
fn summary_json(p: &RarePrepared) -> String {
    let out = json!({
        "campaign": p.id, "status": p.status,
        "runs_total": p.runs_total, "runs_recorded": p.summary.runs,
        "rare_event": p.summary,
    });
    // As in the plain report: no markup inside the <script> element.
    serde_json::to_string(&out)
        .unwrap_or_default()
        .replace('<', "\\u003c")
        .replace('>', "\\u003e")
        .replace('&', "\\u0026")
}

/// The page's body sections and its embedded summary, between the head
/// and the end (the caller writes those).
pub(crate) fn body(p: &RarePrepared, replays: &[Replay]) -> Result<String, ReportError> {
    let mut s = String::new();
    s.push_str("<nav><a href=\"#estimate\">Estimate</a><a href=\"#strata\">Strata and levels</a><a href=\"#margins\">Margins</a>");
    if p.comparison.is_some() {
        s.push_str("<a href=\"#comparison\">Comparison</a>");
    }
    s.push_str("<a href=\"#failing\">Failing runs</a><a href=\"#worst\">Re-flown</a><a href=\"#rules\">How to read</a></nav>\n");
    s.push_str(&headline(p));
    s.push_str(&strata(p));
    s.push_str(&margins(p)?);
    if let Some(c) = &p.comparison {
        let _ = writeln!(
            s,
            "<section id=\"comparison\"><h2>Comparison</h2><div class=\"verdict verdict-{}\">{}</div></section>",
            c.verdict.as_str(),
            super::html::markdown_to_html(&crate::compare::markdown(c))
        );
    }
    s.push_str(&failing(p));
    s.push_str(&reflown(p, replays)?);
    s.push_str("<section id=\"rules\" class=\"rules\"><h2>How this report is made</h2><ul>\
<li>The estimate, strata and levels are the estimator's report, rebuilt from the parts as <code>gauntlet campaign summary</code> rebuilds it (its <code>--json</code> is embedded in this file, <code>script#gauntlet-summary</code>), and printed as it prints them; <code>scripts/rare_estimate.py</code> recomputes each stratum's p̂ from the Parquet alone.</li>\
<li>Margin ECDFs: exact steps per level, thinned to one vertex per pixel; the thresholds are the report's b<sub>j</sub> (γ<sub>t</sub>).</li>\
<li>A comparison with another campaign is <code>gauntlet compare</code>'s, by failure probability: the runs' i.i.d. tests are not run.</li>\
</ul></section>\n");
    let _ = writeln!(
        s,
        "<script type=\"application/json\" id=\"gauntlet-summary\">{}</script>",
        summary_json(p)
    );
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An importance-sampling report whose one stratum has 53 effective
    /// samples: no trusted estimate, bounded by [0, 1].
    fn flagged() -> RarePrepared {
        let summary: RareReport = serde_json::from_str(
            r#"{"method": "importance_sampling", "finished": true, "p_fail": 0.0, "cov": null,
                "lower95": 0.0, "upper95": 1.0, "omitted_probability": 0.0,
                "uninformative_probability": 1.0, "runs": 5000,
                "strata": [{"stratum": 0, "faults": "rotors 3 failed", "probability": 1.0, "dim": 9,
                  "finished": true, "converged": true, "p": 5.9e-4, "cov": 0.4,
                  "lower95": 2.8e-4, "upper95": 1.2e-3, "runs": 5000,
                  "levels": [{"level": 0, "threshold": 0.31, "fraction": 0.02, "runs": 1000},
                             {"level": 1, "threshold": 0.0, "fraction": 0.12, "runs": 4000}],
                  "effective_sample_size": 53.4, "reliable": false}]}"#,
        )
        .unwrap();
        RarePrepared {
            id: "is-1".into(),
            status: "completed".into(),
            finished: true,
            runs_total: 5000,
            flown: Vec::new(),
            summary,
            runs: Runs::default(),
            tags: Tags::default(),
            comparison: None,
            failing: Vec::new(),
            worst: Vec::new(),
            replay_dir: "DIR".into(),
        }
    }

    #[test]
    fn an_untrusted_importance_sampling_estimate_is_a_bound_with_its_reason() {
        let html = body(&flagged(), &[]).unwrap();
        assert!(html.contains("no trusted estimate</span>; bounded by [0, <span data-value=\"rare_event.upper95\">1.000e0</span>]"), "{html}");
        assert!(!html.contains("data-value=\"rare_event.p_fail\""));
        // The stratum's own p̂ is shown with why it does not count.
        assert!(html.contains("<td>5.900e-4</td>"));
        assert!(html.contains("no: too few effective samples (53) for its stated error to hold"));
        // Stages, not levels; the effective sample size and its verdict.
        assert!(html.contains("<th>stage</th><th>threshold γ<sub>t</sub></th>"));
        assert!(html.contains("effective sample size of the final stage 53 — too few"));
        assert!(html.contains("<p>0 runs with margin &lt; 0"));
        assert!(html.contains("No failing run to show."));
    }
}
