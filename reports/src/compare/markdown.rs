//! A comparison as a short Markdown report a CI system can post on a pull
//! request: the verdict, every regression in words, the notes, and one
//! table row per test.

use std::fmt::Write;

use super::words::{num, p, percent, signed, unit};
use super::{Comparison, TestResult, RATES};

/// The Markdown report of `c`.
pub fn markdown(c: &Comparison) -> String {
    if let Some(f) = &c.failure_probability {
        return super::rare::markdown::markdown(c, f);
    }
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(
        w,
        "## Gauntlet compare: **{}**\n\nBaseline `{}` ({} runs) against candidate `{}` ({} runs), {}.\n",
        c.verdict.as_str(),
        c.baseline,
        c.n_baseline,
        c.candidate,
        c.n_candidate,
        if c.paired { "paired" } else { "unpaired" },
    );
    let _ = writeln!(w, "- {}", c.pairing);
    let _ = writeln!(
        w,
        "- Family-wise α = {} (Holm over {} tests); tail bootstrap: {} resamples, seed {}.",
        c.alpha,
        c.tests.iter().filter(|t| t.note.is_none()).count(),
        c.bootstrap.resamples,
        c.bootstrap.seed,
    );
    if let Some(d) = c.min_detectable_failure_rate_worsening {
        let _ = writeln!(
            w,
            "- Smallest worsening of the failure rate this comparison could detect ({} % power, one-sided level {}): {} pp.",
            num(100.0 * c.power),
            p(c.detection_level),
            num(100.0 * d),
        );
    }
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
        "\n| metric | test | baseline | candidate | effect | 95 % CI | margin | p | Holm p | regression |\n|---|---|---:|---:|---:|---|---:|---:|---:|---|"
    );
    for t in &c.tests {
        let _ = writeln!(w, "{}", row(t));
    }
    s
}

fn row(t: &TestResult) -> String {
    let rate = RATES.contains(&t.metric.as_str());
    let value = |x: Option<f64>| match x {
        Some(x) if rate => percent(x),
        Some(x) => format!("{}{}", num(x), unit(&t.metric)),
        None => "—".into(),
    };
    let scaled = |x: f64| if rate { 100.0 * x } else { x };
    let suffix = if rate { " pp" } else { "" };
    format!(
        "| {} | {} | {} | {} | {}{suffix} | [{}, {}]{suffix} | {}{suffix} | {} | {} | {} |",
        t.metric,
        t.test,
        value(t.baseline),
        value(t.candidate),
        signed(scaled(t.effect)),
        num(scaled(t.ci_low)),
        num(scaled(t.ci_high)),
        num(scaled(t.margin)),
        p(t.p_value),
        p(t.p_holm),
        if t.regression {
            "**yes**"
        } else if t.note.is_some() {
            "not tested"
        } else {
            "no"
        },
    )
}
