//! The verdicts of a comparison by failure probability, on estimates built
//! by hand (the parts and replays are the CLI tests'), each number checked
//! against an independent computation.

use super::*;
use crate::compare::markdown;

fn gate(toml: &str) -> Gate {
    Gate::parse(toml).unwrap()
}

/// A one-stratum rare-event report with p̂, δ and (for untrusted parts)
/// the probability only bounded.
fn rare(p: f64, cov: f64, uninformative: f64) -> RareReport {
    let sigma = (1.0f64 + cov * cov).ln().sqrt();
    let z = 1.959_963_984_540_054;
    RareReport {
        method: gauntlet_engine::campaign::rare_event::RareMethod::SubsetSimulation,
        finished: true,
        p_fail: Some(p),
        cov: Some(cov),
        lower95: Some(p * (-z * sigma).exp()),
        upper95: Some((p * (z * sigma).exp() + uninformative).min(1.0)),
        omitted_probability: 0.0,
        uninformative_probability: Some(uninformative),
        runs: 1000,
        strata: vec![StratumReport {
            stratum: 0,
            faults: "no dispersed fault".into(),
            probability: 1.0 - uninformative,
            dim: 3,
            finished: true,
            converged: Some(true),
            p: Some(p / (1.0 - uninformative)),
            cov: Some(cov),
            lower95: None,
            upper95: None,
            runs: 1000,
            levels: Vec::new(),
            effective_sample_size: None,
            reliable: None,
        }],
    }
}

fn fp(c: &Comparison) -> &FailureProbabilityComparison {
    c.failure_probability.as_ref().unwrap()
}

#[test]
fn a_clearly_worse_candidate_regresses_by_the_ratio_test() {
    // Baseline: 20 of 10 000 plain runs, p̂ = 2e-3, δ² = 0.998/20 = 0.0499.
    // Candidate: subset simulation p̂ = 1e-2, δ = 0.2.
    // ln R̂ = ln 5 = 1.6094379; se² = ln 1.0499 + ln 1.04 = 0.0486950 +
    // 0.0392207 = 0.0879156, se = 0.2965057; z = 5.4280166, p = 2.849e-8
    // (Python's NormalDist); R₀ = 1 + 0.005 / 0.002 = 3.5 < 5: regression.
    let b = FailureEstimate::monte_carlo("base", 20, 10_000).unwrap();
    let c = FailureEstimate::rare("cand", &rare(1e-2, 0.2, 0.0));
    let g = Gate::default_gate();
    let r = decide(b, c, None, &g, (false, true));
    assert_eq!(r.verdict, Verdict::Regression, "{:#?}", r);
    let f = fp(&r);
    let t = f.ratio_test.unwrap();
    assert!((t.ratio - 5.0).abs() < 1e-12);
    assert!((t.log_se - 0.296_505_7).abs() < 1e-6, "{}", t.log_se);
    assert!((t.z - 5.428_017).abs() < 1e-5, "{}", t.z);
    assert!(
        (t.p_value / 2.849_19e-8 - 1.0).abs() < 1e-4,
        "{}",
        t.p_value
    );
    assert!((f.margin_ratio.unwrap() - 3.5).abs() < 1e-12);
    assert_eq!((f.decided_by.as_str(), f.regression), ("ratio_test", true));
    assert!(
        r.regressions[0].contains("ratio 5.00"),
        "{}",
        r.regressions[0]
    );
    assert!(r.tests.is_empty(), "no i.i.d. test ran");
    assert!(f.not_run.iter().any(|t| t == "mcnemar_exact"));
    assert!(f.not_run_because.contains("not i.i.d."));
    assert!(r.notes.iter().any(|n| n.contains("not run: mcnemar_exact")));
    // The Markdown says the same.
    let md = markdown(&r);
    assert!(
        md.starts_with("## Gauntlet compare: **regression**"),
        "{md}"
    );
    assert!(
        md.contains("| candidate `cand` | subset_simulation | 1000 | 1.000e-2 |"),
        "{md}"
    );
    assert!(md.contains("(20 of 10000 runs failed)"), "{md}");
}

#[test]
fn equal_estimates_pass_when_the_margin_is_detectable_and_are_inconclusive_otherwise() {
    // p̂ = 1e-3 on both sides, δ = 0.1: se = √(2 ln 1.01) = 0.1410697; the
    // detectable ratio exp((1.6448536 + 0.8416212)·0.1410697) = 1.420155
    // is below a ratio margin of 1.5: pass.
    let g = gate("[rare_event]\nfailure_ratio = 1.5\n[rates]\nsuccess = 0.005");
    let e = |l: &str, cov| FailureEstimate::rare(l, &rare(1e-3, cov, 0.0));
    let r = decide(e("b", 0.1), e("c", 0.1), None, &g, (true, true));
    assert_eq!(r.verdict, Verdict::Pass, "{:#?}", r.notes);
    let t = fp(&r).ratio_test.unwrap();
    assert!(
        (t.min_detectable_ratio - 1.420_155).abs() < 1e-5,
        "{}",
        t.min_detectable_ratio
    );
    assert_eq!(t.p_value, 0.5);
    assert_eq!(fp(&r).margin_ratio, Some(1.5));
    // δ = 0.3: se = √(2 ln 1.09) = 0.4151572, detectable 2.807 > 1.5, and
    // the 97.5 % bounds overlap: inconclusive, saying why.
    let r = decide(e("b", 0.3), e("c", 0.3), None, &g, (true, true));
    assert_eq!(r.verdict, Verdict::Inconclusive);
    assert!(
        r.notes
            .iter()
            .any(|n| n.contains("could detect") && n.contains("above the margin 1.50")),
        "{:#?}",
        r.notes
    );
}

#[test]
fn the_absolute_margin_becomes_a_ratio_at_the_baselines_estimate() {
    // rates.success = 0.005 at p̂_b = 1e-3: R₀ = 1 + 0.005/0.001 = 6.
    let g = Gate::default_gate();
    let b = FailureEstimate::rare("b", &rare(1e-3, 0.2, 0.0));
    let c = FailureEstimate::rare("c", &rare(4e-3, 0.2, 0.0));
    let r = decide(b, c, None, &g, (true, true));
    let f = fp(&r);
    assert!((f.margin_ratio.unwrap() - 6.0).abs() < 1e-12);
    assert!(
        f.margin.contains("R₀ = 1 + 0.005 / p̂ = 6.00"),
        "{}",
        f.margin
    );
    // R̂ = 4 is significant (z = ln 4 / √(2 ln 1.04) = 4.9497) but inside
    // the margin: no regression; the detectable ratio 2.01 < 6: pass.
    assert!(f.ratio_test.unwrap().p_value < 1e-6);
    assert_eq!(r.verdict, Verdict::Pass);
}

#[test]
fn without_a_trusted_estimate_only_the_bounds_decide() {
    let g = Gate::default_gate();
    // A candidate without failure in 5000 plain runs: its 97.5 % upper
    // bound 1 − 0.025^(1/5000) = 7.3751e-4 is below the baseline's lower
    // bound 1e-2·e^(−1.959964·0.0997513) = 8.2242e-3 (+0.005): pass.
    let b = FailureEstimate::rare("b", &rare(1e-2, 0.1, 0.0));
    let c = FailureEstimate::monte_carlo("c", 0, 5000).unwrap();
    assert!((c.bounds(0.975)[1] - (1.0 - 0.025f64.powf(1.0 / 5000.0))).abs() < 1e-10);
    assert!(
        (b.bounds(0.975)[0] / 8.2242e-3 - 1.0).abs() < 1e-4,
        "{:?}",
        b.bounds(0.975)
    );
    let r = decide(b, c, None, &g, (true, false));
    assert_eq!(r.verdict, Verdict::Pass);
    assert_eq!(fp(&r).decided_by, "bounds");
    assert!(fp(&r).ratio_test.is_none());
    assert!(r
        .notes
        .iter()
        .any(|n| n.contains("c has no trusted estimate: no failure in its 5000 runs")));
    // The other way round: a baseline without failure in 20 000 runs
    // (upper bound 1 − 0.025^(1/20000) = 1.8443e-4) against a candidate
    // whose flown strata give 1e-2 (δ 0.2, lower 6.7831e-3) with 0.1 of
    // probability untrusted: 6.7831e-3 > 1.8443e-4 + 0.005: regression.
    let b = FailureEstimate::monte_carlo("b", 0, 20_000).unwrap();
    let c = FailureEstimate::rare("c", &rare(1e-2, 0.2, 0.1));
    assert!(!c.trusted);
    assert!((c.bounds(0.975)[0] / 6.7831e-3 - 1.0).abs() < 1e-4);
    let r = decide(b, c, None, &g, (false, true));
    assert_eq!(r.verdict, Verdict::Regression, "{:#?}", r);
    assert!(
        r.regressions[0].contains("lower bound 6.783e-3"),
        "{}",
        r.regressions[0]
    );
    // Overlapping bounds: inconclusive.
    let b = FailureEstimate::monte_carlo("b", 0, 2000).unwrap();
    let c = FailureEstimate::rare("c", &rare(1e-3, 0.2, 0.1));
    let r = decide(b, c, None, &g, (false, true));
    assert_eq!(r.verdict, Verdict::Inconclusive);
    assert!(r
        .notes
        .iter()
        .any(|n| n.contains("only the bounds can decide")));
    // At α = 0.01 the bounds are one-sided 99.5 %.
    let mut g1 = g.clone();
    g1.alpha = 0.01;
    let b = FailureEstimate::monte_carlo("b", 0, 20_000).unwrap();
    let c = FailureEstimate::rare("c", &rare(1e-2, 0.2, 0.1));
    let r = decide(b, c, None, &g1, (false, true));
    assert_eq!(fp(&r).bounds_level, 0.995);
    // 1 − 0.005^(1/20000) = 2.6488e-4; 1e-2·e^(−2.5758293·0.1980422) = 6.0042e-3.
    assert!((fp(&r).baseline_bounds[1] / 2.6488e-4 - 1.0).abs() < 1e-4);
    assert!((fp(&r).candidate_bounds[0] / 6.0042e-3 - 1.0).abs() < 1e-4);
}

#[test]
fn a_gate_without_a_failure_margin_shows_but_does_not_gate() {
    let g = gate("[metrics.mae_z_m]\nworse = \"higher\"\nrelative = 0.05");
    let b = FailureEstimate::rare("b", &rare(1e-3, 0.2, 0.0));
    let c = FailureEstimate::rare("c", &rare(1e-1, 0.2, 0.0));
    let r = decide(b, c, None, &g, (true, true));
    assert_eq!(r.verdict, Verdict::Pass);
    assert_eq!(fp(&r).decided_by, "not_gated");
    assert!(fp(&r).margin.contains("shown, not gated"));
}

#[test]
fn failure_ratio_in_a_gate_is_checked() {
    let err = |t: &str| Gate::parse(t).unwrap_err().to_string();
    assert!(err("[rare_event]\nfailure_ratio = 0.5").contains("rare_event.failure_ratio"));
    assert!(err("[rare_event]\nratio = 2").contains("unknown field"));
    assert_eq!(
        gate("[rare_event]\nfailure_ratio = 2").failure_ratio,
        Some(2.0)
    );
    assert_eq!(Gate::default_gate().failure_ratio, None);
}

#[test]
fn strata_are_shown_side_by_side_only_when_they_are_the_same() {
    let (mut b, c) = (rare(1e-3, 0.2, 0.0), rare(2e-3, 0.2, 0.0));
    let pairs = strata(Some(&b), Some(&c)).unwrap();
    assert_eq!(pairs.len(), 1);
    assert!((pairs[0].ratio.unwrap() - 2.0).abs() < 1e-12);
    b.strata[0].faults = "rotors 1 failed".into();
    assert!(strata(Some(&b), Some(&c)).is_none());
    assert!(strata(None, Some(&c)).is_none());
}
