//! A comparison by failure probability as Markdown: the verdict, each
//! side's estimate, the ratio test (or the bounds), the strata side by
//! side, and which tests were not run and why.

use std::fmt::Write;

use super::super::words::{num, p};
use super::{FailureEstimate, FailureProbabilityComparison, StratumSide};
use crate::compare::Comparison;

fn sci(x: Option<f64>) -> String {
    x.filter(|x| x.is_finite())
        .map_or("—".into(), |x| format!("{x:.3e}"))
}

fn cov(x: Option<f64>) -> String {
    x.map_or("—".into(), |c| format!("{c:.3}"))
}

fn side_row(role: &str, e: &FailureEstimate) -> String {
    format!(
        "| {role} `{}` | {} | {} | {}{} | {} | [{}, {}] ({}) | {} |",
        e.label,
        e.estimator,
        e.runs,
        sci(e.p),
        e.failures.map_or(String::new(), |k| format!(
            " ({k} of {} runs failed)",
            e.runs
        )),
        cov(e.cov),
        sci(Some(e.lower95)),
        sci(Some(e.upper95)),
        e.interval.replace('_', " "),
        if e.trusted { "yes" } else { "**no**" },
    )
}

fn stratum_cell(s: &StratumSide) -> String {
    format!(
        "{} (CoV {}), [{}, {}]{}",
        sci(s.p),
        cov(s.cov),
        sci(s.lower95),
        sci(s.upper95),
        if s.trusted { "" } else { ", not trusted" }
    )
}

/// The Markdown of a comparison `c` made by failure probability `f`.
pub(crate) fn markdown(c: &Comparison, f: &FailureProbabilityComparison) -> String {
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(
        w,
        "## Gauntlet compare: **{}**\n\nBaseline `{}` ({}, {} runs) against candidate `{}` ({}, {} runs), by their failure-probability estimates.\n",
        c.verdict.as_str(),
        c.baseline,
        f.baseline.estimator_words(),
        c.n_baseline,
        c.candidate,
        f.candidate.estimator_words(),
        c.n_candidate,
    );
    let _ = writeln!(w, "- {}", c.pairing);
    match &f.ratio_test {
        Some(t) => {
            let _ = writeln!(
                w,
                "- One-sided log-normal ratio test of \"the candidate is worse\" at α = {}: R = p_c / p_b, ln R̂ = ln p̂_c − ln p̂_b, se² = ln(1 + δ_c²) + ln(1 + δ_b²); R̂ = {}, 95 % CI [{}, {}], z = {}, p = {}.",
                c.alpha,
                num(t.ratio),
                num(t.ci_low),
                num(t.ci_high),
                num(t.z),
                p(t.p_value),
            );
            let _ = writeln!(
                w,
                "- Smallest ratio this comparison could detect ({} % power, one-sided level {}): {}.",
                num(100.0 * c.power),
                p(c.alpha),
                num(t.min_detectable_ratio),
            );
        }
        None => {
            let _ = writeln!(
                w,
                "- No ratio test: a side has no trusted estimate. Bounds one-sided at {} % each (jointly ≥ {} %): baseline [{}, {}], candidate [{}, {}].",
                num(100.0 * f.bounds_level),
                num(100.0 * (2.0 * f.bounds_level - 1.0)),
                sci(Some(f.baseline_bounds[0])),
                sci(Some(f.baseline_bounds[1])),
                sci(Some(f.candidate_bounds[0])),
                sci(Some(f.candidate_bounds[1])),
            );
        }
    }
    let _ = writeln!(
        w,
        "- Margin: {}; decided by: {}.",
        f.margin,
        f.decided_by.replace('_', " "),
    );
    if !c.regressions.is_empty() {
        let _ = writeln!(w, "\n### Regressions\n");
        for r in &c.regressions {
            let _ = writeln!(w, "- {r}");
        }
    }
    if !c.notes.is_empty() {
        let _ = writeln!(w, "\n### Notes\n");
        for n in &c.notes {
            let _ = writeln!(w, "- {n}");
        }
    }
    let _ = writeln!(
        w,
        "\n| side | estimator | runs | p_fail | CoV | 95 % interval | trusted |\n|---|---|---:|---:|---:|---|---|"
    );
    let _ = writeln!(w, "{}", side_row("baseline", &f.baseline));
    let _ = writeln!(w, "{}", side_row("candidate", &f.candidate));
    if let Some(strata) = &f.strata {
        let _ = writeln!(
            w,
            "\n### By fault stratum\n\n| stratum | faults | probability | baseline p̂ | candidate p̂ | ratio |\n|---|---|---:|---|---|---:|"
        );
        for st in strata {
            let _ = writeln!(
                w,
                "| {} | {} | {} | {} | {} | {} |",
                st.stratum,
                st.faults,
                sci(Some(st.probability)),
                stratum_cell(&st.baseline),
                stratum_cell(&st.candidate),
                st.ratio.map_or("—".into(), num),
            );
        }
    }
    s
}
