//! The crate's numbers against reference values computed independently of
//! its code. Each test says where its values come from:
//!
//! * closed forms (Wilson and Clopper–Pearson at 0 and n successes, CP at 1
//!   success);
//! * the issue's own figures (#4: 3 failures in 1000 runs);
//! * more digits of those by an independent calculation: the Wilson formula
//!   in 50-digit decimal arithmetic, and the CP bounds by bisection on the
//!   binomial CDF summed term by term in 50-digit decimal arithmetic (Python
//!   `decimal`, z from `statistics.NormalDist().inv_cdf(0.975)`), plus the
//!   same bisection written out here in f64, plus statrs' beta quantiles;
//! * numpy 2.4.6 `np.quantile(x, q)` (default `method="linear"`, type 7),
//!   with the hand derivation beside each value.

// Reference digits are kept as computed, beyond what an f64 holds.
#![allow(clippy::excessive_precision)]

use gauntlet_reports::{
    clopper_pearson, proportion, quantiles, summarize, wilson, IntervalMethod, Proportion,
    StatsError,
};
use statrs::distribution::{Beta, ContinuousCDF};

/// z = Φ⁻¹(0.975), standard tables / Python `NormalDist().inv_cdf(0.975)`.
const Z95: f64 = 1.959_963_984_540_054;
/// α/2 for confidence 0.95, as an f64 computes it: (1 − 0.95) / 2.
const HALF_ALPHA: f64 = (1.0 - 0.95) / 2.0;

fn assert_rel(got: f64, want: f64, rel: f64, what: &str) {
    let err = ((got - want) / want).abs();
    assert!(
        err <= rel,
        "{what}: got {got:e}, want {want:e}, relative error {err:e} > {rel:e}"
    );
}

// ---------------------------------------------------------------------------
// Independent binomial CDF (for the bisections below): the pmf of k from a
// sum of logarithms, neighbouring terms by the ratio recurrence, all terms
// 0..=k summed. Nothing shared with the crate's Loader-based code.

fn binom_cdf(k: u64, n: u64, p: f64) -> f64 {
    // ln C(n, i) built up from i = 0; P(X ≤ k) = Σ_{i ≤ k} C(n,i) p^i q^(n−i).
    let (ln_p, ln_q) = (p.ln(), (-p).ln_1p());
    let mut ln_c = 0.0;
    let mut sum = 0.0;
    for i in 0..=k {
        if i > 0 {
            ln_c += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        sum += (ln_c + i as f64 * ln_p + (n - i) as f64 * ln_q).exp();
    }
    sum
}

/// Bisection for the p with f(p) = target, f decreasing on (0, 1).
fn bisect_decreasing(f: impl Fn(f64) -> f64, target: f64) -> f64 {
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid == lo || mid == hi {
            break;
        }
        if f(mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// CP bounds by bisection on `binom_cdf`: lower solves P(X ≥ k) = α/2,
/// i.e. P(X ≤ k − 1) = 1 − α/2; upper solves P(X ≤ k) = α/2.
fn cp_by_bisection(k: u64, n: u64, half_alpha: f64) -> (f64, f64) {
    let lower = if k == 0 {
        0.0
    } else {
        bisect_decreasing(|p| binom_cdf(k - 1, n, p), 1.0 - half_alpha)
    };
    let upper = if k == n {
        1.0
    } else {
        bisect_decreasing(|p| binom_cdf(k, n, p), half_alpha)
    };
    (lower, upper)
}

// ---------------------------------------------------------------------------
// The issue's example: 3 failures in 1000 trials.

#[test]
fn issue_example_wilson_3_in_1000() {
    let w = wilson(3, 1000, 0.95).unwrap();
    assert_eq!((w.successes, w.trials, w.estimate), (3, 1000, 0.003));
    assert_eq!((w.confidence, w.method), (0.95, IntervalMethod::Wilson));
    // Issue #4: [1.0e-3, 8.8e-3].
    assert_eq!(format!("{:.1e} {:.1e}", w.lower, w.upper), "1.0e-3 8.8e-3");
    // 50-digit decimal evaluation of (p̂ + z²/2n ± z √(p̂q̂/n + z²/4n²)) / (1 + z²/n):
    //   lower = 0.0010207838811386192308…, upper = 0.0087830140535031716987…
    assert_rel(w.lower, 1.020_783_881_138_619_2e-3, 1e-14, "Wilson lower");
    assert_rel(w.upper, 8.783_014_053_503_171_7e-3, 1e-14, "Wilson upper");
    // And the defining equation n (p̂ − p)² = z² p (1 − p) at both ends.
    for p in [w.lower, w.upper] {
        let lhs = 1000.0 * (0.003 - p).powi(2);
        assert_rel(
            lhs,
            Z95 * Z95 * p * (1.0 - p),
            1e-12,
            "Wilson score equation",
        );
    }
}

#[test]
fn issue_example_clopper_pearson_3_in_1000() {
    let cp = clopper_pearson(3, 1000, 0.95).unwrap();
    assert_eq!(cp.method, IntervalMethod::ClopperPearson);
    // Issue #4: [6.2e-4, 8.7e-3].
    assert_eq!(
        format!("{:.1e} {:.1e}", cp.lower, cp.upper),
        "6.2e-4 8.7e-3"
    );
    // Bisection on the binomial CDF in 50-digit decimals (120 halvings):
    //   lower = 0.00061909993164957147…, upper = 0.0087420232384783023…
    assert_rel(cp.lower, 6.190_999_316_495_714_8e-4, 1e-12, "CP lower");
    assert_rel(cp.upper, 8.742_023_238_478_302_3e-3, 1e-12, "CP upper");
    // The same bisection written out here in f64.
    let (lo, hi) = cp_by_bisection(3, 1000, HALF_ALPHA);
    assert_rel(cp.lower, lo, 1e-11, "CP lower vs f64 bisection");
    assert_rel(cp.upper, hi, 1e-11, "CP upper vs f64 bisection");
    // The beta quantiles: B(α/2; k, n−k+1) and B(1−α/2; k+1, n−k) (statrs).
    let beta_lo = Beta::new(3.0, 998.0).unwrap().inverse_cdf(HALF_ALPHA);
    let beta_hi = Beta::new(4.0, 997.0).unwrap().inverse_cdf(1.0 - HALF_ALPHA);
    assert_rel(cp.lower, beta_lo, 1e-9, "CP lower vs beta quantile");
    assert_rel(cp.upper, beta_hi, 1e-9, "CP upper vs beta quantile");
}

// ---------------------------------------------------------------------------
// Closed forms at the edges.

#[test]
fn wilson_zero_and_all_successes() {
    // 0/n: [0, z²/(n + z²)]; 0/10 at 95 %: 3.8414588/13.8414588 = 0.27753279986288912…
    // (50-digit decimal: 0.27753279986288912268…).
    let w = wilson(0, 10, 0.95).unwrap();
    assert_eq!(w.lower, 0.0);
    assert_rel(
        w.upper,
        0.277_532_799_862_889_12,
        1e-14,
        "Wilson 0/10 upper",
    );
    assert_eq!(format!("{:.4}", w.upper), "0.2775");
    // n/n mirrors it: [n/(n + z²), 1].
    let w = wilson(10, 10, 0.95).unwrap();
    assert_eq!(w.upper, 1.0);
    assert_rel(
        w.lower,
        10.0 / (10.0 + Z95 * Z95),
        1e-14,
        "Wilson 10/10 lower",
    );
    assert_rel(
        1.0 - w.lower,
        0.277_532_799_862_889_12,
        1e-13,
        "Wilson 10/10 mirror",
    );
    // One trial.
    let w = wilson(1, 1, 0.95).unwrap();
    assert_eq!((w.estimate, w.upper), (1.0, 1.0));
    assert_rel(w.lower, 1.0 / (1.0 + Z95 * Z95), 1e-14, "Wilson 1/1");
}

#[test]
fn clopper_pearson_zero_and_all_successes() {
    for n in [1u64, 2, 10, 1000, 10_000_000] {
        let nf = n as f64;
        // 0/n: P(X = 0) = (1 − p)^n = α/2  ⇒  upper = 1 − (α/2)^(1/n); lower exactly 0.
        let cp = clopper_pearson(0, n, 0.95).unwrap();
        assert_eq!(cp.lower, 0.0, "n = {n}");
        assert_rel(
            cp.upper,
            -(HALF_ALPHA.ln() / nf).exp_m1(),
            1e-13,
            "CP 0/n upper",
        );
        // n/n: p^n = α/2  ⇒  lower = (α/2)^(1/n); upper exactly 1.
        let cp = clopper_pearson(n, n, 0.95).unwrap();
        assert_eq!(cp.upper, 1.0, "n = {n}");
        assert_rel(
            cp.lower,
            (HALF_ALPHA.ln() / nf).exp(),
            1e-13,
            "CP n/n lower",
        );
    }
    // 0/10: 1 − 0.025^(1/10) = 0.30849710781876083 (Python float).
    assert_rel(
        clopper_pearson(0, 10, 0.95).unwrap().upper,
        0.308_497_107_818_760_83,
        1e-14,
        "CP 0/10",
    );
    // The familiar "rule of three": 0/n upper at 95 % one-sided ≈ 3/n; two-sided
    // (α/2 = 0.025) it is −ln(0.025)/n ≈ 3.689/n for large n.
    let u = clopper_pearson(0, 1_000_000, 0.95).unwrap().upper;
    assert_rel(
        u * 1e6,
        -(0.025_f64.ln()),
        1e-5,
        "rule of three (two-sided)",
    );
}

// ---------------------------------------------------------------------------
// Large n: no overflow, no loss of relative precision.

#[test]
fn large_n_ten_million() {
    let n = 10_000_000u64;
    let nf = n as f64;

    // Wilson 1/10^7, 50-digit decimal: [1.7652455711617436065e-8, 5.6649320196064598712e-7].
    // The textbook centre ± half-width form loses ~1.5 digits to cancellation here.
    let w = wilson(1, n, 0.95).unwrap();
    assert_rel(
        w.lower,
        1.765_245_571_161_743_6e-8,
        1e-13,
        "Wilson 1/1e7 lower",
    );
    assert_rel(
        w.upper,
        5.664_932_019_606_459_9e-7,
        1e-13,
        "Wilson 1/1e7 upper",
    );

    // CP 1/n lower: P(X ≥ 1) = 1 − (1 − p)^n = α/2  ⇒  p = 1 − (1 − α/2)^(1/n).
    let cp = clopper_pearson(1, n, 0.95).unwrap();
    let want = -((-HALF_ALPHA).ln_1p() / nf).exp_m1();
    assert_rel(cp.lower, want, 1e-11, "CP 1/1e7 lower");
    // CP 1/n upper: P(X ≤ 1) = (1 − p)^(n−1) (1 − p + n p) = α/2, checked in log space.
    let p = cp.upper;
    let ln_cdf = (nf - 1.0) * (-p).ln_1p() + (nf * p - p).ln_1p();
    assert_rel(ln_cdf, HALF_ALPHA.ln(), 1e-11, "CP 1/1e7 upper equation");

    // Half successes: symmetric, and CP ≈ Wilson ≈ 0.5 ± 1.96 √(0.25/n).
    let k = n / 2;
    let cp = clopper_pearson(k, n, 0.95).unwrap();
    let w = wilson(k, n, 0.95).unwrap();
    assert!((cp.lower - (1.0 - cp.upper)).abs() < 1e-14, "{cp:?}");
    assert!((w.lower - (1.0 - w.upper)).abs() < 1e-15, "{w:?}");
    let half = Z95 * (0.25 / nf).sqrt();
    assert!((w.upper - 0.5 - half).abs() < 1e-9 && (cp.upper - 0.5 - half).abs() < 1e-6);
    assert!(cp.width() >= w.width());

    // 99.9999 % confidence, a rare event, still finite and ordered.
    let cp = clopper_pearson(7, n, 0.999_999).unwrap();
    assert!(0.0 < cp.lower && cp.lower < cp.estimate && cp.estimate < cp.upper && cp.upper < 1e-5);

    // The largest n accepted.
    let big = gauntlet_reports::MAX_TRIALS;
    let w = wilson(big / 3, big, 0.95).unwrap();
    assert!(w.lower < w.estimate && w.estimate < w.upper && w.width() < 1e-7);
}

#[test]
fn clopper_pearson_against_bisection_moderate_n() {
    // The crate's Loader-based tails against the term-by-term CDF above.
    for &(k, n) in &[
        (1u64, 7u64),
        (4, 7),
        (17, 100),
        (50, 100),
        (99, 100),
        (17, 100_000),
        (50_000, 100_000),
    ] {
        let cp = clopper_pearson(k, n, 0.95).unwrap();
        let (lo, hi) = cp_by_bisection(k, n, HALF_ALPHA);
        assert_rel(cp.lower, lo, 1e-8, &format!("CP lower {k}/{n}"));
        assert_rel(cp.upper, hi, 1e-8, &format!("CP upper {k}/{n}"));
        // And against statrs' beta quantiles where its continued fraction converges.
        if n <= 100 {
            let (kf, nf) = (k as f64, n as f64);
            let blo = Beta::new(kf, nf - kf + 1.0)
                .unwrap()
                .inverse_cdf(HALF_ALPHA);
            let bhi = Beta::new(kf + 1.0, nf - kf)
                .unwrap()
                .inverse_cdf(1.0 - HALF_ALPHA);
            assert_rel(cp.lower, blo, 1e-9, &format!("CP lower {k}/{n} vs beta"));
            assert_rel(cp.upper, bhi, 1e-9, &format!("CP upper {k}/{n} vs beta"));
        }
    }
}

// ---------------------------------------------------------------------------
// How the two intervals relate.

#[test]
fn intervals_disagree_sensibly() {
    let mut cases = Vec::new();
    for n in [1u64, 2, 3, 5, 10, 20, 50, 100, 1000] {
        let ks: Vec<u64> = if n <= 100 {
            (0..=n).collect()
        } else {
            vec![0, 1, 2, 3, 5, 10, 500, 995, 999, 1000]
        };
        for k in ks {
            cases.push((k, n));
        }
    }
    for (k, n) in cases {
        for conf in [0.8, 0.95, 0.99] {
            let w = wilson(k, n, conf).unwrap();
            let cp = clopper_pearson(k, n, conf).unwrap();
            let ctx = format!("{k}/{n} at {conf}: wilson {w:?} cp {cp:?}");
            let p_hat = k as f64 / n as f64;
            for iv in [&w, &cp] {
                assert!(0.0 <= iv.lower && iv.upper <= 1.0, "{ctx}");
                assert!(iv.contains(p_hat), "{ctx}");
                assert_eq!(iv.estimate, p_hat);
            }
            // CP contains Wilson's point estimate p̂ (above) and its centre
            // (p̂ + z²/2n) / (1 + z²/n), the midpoint of the Wilson interval.
            assert!(cp.contains(0.5 * (w.lower + w.upper)), "{ctx}");
            // Only p̂ is shared at the edges: 0 successes both start at 0, n end at 1.
            if k == 0 {
                assert_eq!((w.lower, cp.lower), (0.0, 0.0));
            }
            if k == n {
                assert_eq!((w.upper, cp.upper), (1.0, 1.0));
            }
            // For small counts (1 to 10 on the rarer side) CP is the wider, at
            // confidence up to 95 %. Not at 0 (or n) successes once n ≳ 50, and
            // not at 99 % — see `wilson_is_the_wider_at_zero_successes`.
            if conf <= 0.95 && (1..=10).contains(&k.min(n - k)) {
                assert!(cp.width() >= w.width(), "{ctx}");
            }
            // Higher confidence, wider interval.
            let wider = proportion(k, n, 0.999, IntervalMethod::Wilson).unwrap();
            assert!(wider.lower <= w.lower && wider.upper >= w.upper, "{ctx}");
        }
    }
}

#[test]
fn wilson_is_the_wider_at_zero_successes() {
    // Closed forms: Wilson 0/n upper = z²/(n + z²) → 3.8415/n, CP 0/n upper =
    // 1 − (α/2)^(1/n) → −ln(0.025)/n = 3.6889/n. So at 95 % and 0 failures in
    // a large campaign Wilson's bound is the higher (more conservative) one;
    // for small n the CP bound is: 0/10 gives 0.3085 (CP) vs 0.2775 (Wilson).
    let (w, cp) = (
        wilson(0, 1000, 0.95).unwrap(),
        clopper_pearson(0, 1000, 0.95).unwrap(),
    );
    assert_rel(
        w.upper,
        Z95 * Z95 / (1000.0 + Z95 * Z95),
        1e-14,
        "Wilson 0/1000",
    );
    assert_rel(cp.upper, 1.0 - 0.025_f64.powf(1e-3), 1e-12, "CP 0/1000");
    assert!(w.upper > cp.upper, "{w:?} {cp:?}");
    let (w, cp) = (
        wilson(0, 10, 0.95).unwrap(),
        clopper_pearson(0, 10, 0.95).unwrap(),
    );
    assert!(cp.upper > w.upper);
    // At 99 % Wilson is wider for a few successes too: 1/1000 gives width
    // 8.34e-3 (Wilson, [1.17e-4, 8.46e-3]) vs 7.40e-3 (CP, [5.01e-6, 7.41e-3];
    // large-n limits χ²₀.₉₉₅(4)/2n = 7.43/n and −ln(0.995)/n = 5.01e-3/n).
    let (w, cp) = (
        wilson(1, 1000, 0.99).unwrap(),
        clopper_pearson(1, 1000, 0.99).unwrap(),
    );
    assert!(w.width() > cp.width(), "{w:?} {cp:?}");
}

// ---------------------------------------------------------------------------
// Quantiles: numpy's default, Hyndman–Fan type 7.

#[test]
fn quantiles_of_1_to_100() {
    let x: Vec<f64> = (1..=100).map(f64::from).collect();
    let q = quantiles(&x, &[0.0, 0.25, 0.5, 0.9, 0.99, 1.0]).unwrap();
    // h = 99 q: 0 → x₀ = 1; 24.75 → 25 + 0.75 = 25.75; 49.5 → 50.5;
    // 89.1 → 90.1; 98.01 → 99.01; 99 → 100. numpy 2.4.6 np.quantile prints
    // 1.0, 25.75, 50.5, 90.10000000000001, 99.01, 100.0 — matched bit for bit.
    assert_eq!(
        q,
        vec![1.0, 25.75, 50.5, 90.100_000_000_000_01, 99.01, 100.0]
    );
}

#[test]
fn quantiles_hand_example() {
    // [3, 1, 4, 1, 5, 9, 2, 6] sorted: [1, 1, 2, 3, 4, 5, 6, 9], h = 7 q.
    //   q = 0    → 1
    //   q = 0.1  → h = 0.7:  1 + 0.7 (1 − 1) = 1
    //   q = 0.25 → h = 1.75: 1 + 0.75 (2 − 1) = 1.75
    //   q = 0.5  → h = 3.5:  3 + 0.5 (4 − 3) = 3.5
    //   q = 0.9  → h = 6.3:  6 + 0.3 (9 − 6) = 6.9 (f64: 6.8999999999999995)
    //   q = 0.99 → h = 6.93: 6 + 0.93 (9 − 6) = 8.79
    //   q = 1    → 9
    // numpy 2.4.6 gives exactly these f64s.
    let x = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0];
    let q = quantiles(&x, &[0.0, 0.1, 0.25, 0.5, 0.9, 0.99, 1.0]).unwrap();
    assert_eq!(
        q,
        vec![1.0, 1.0, 1.75, 3.5, 6.899_999_999_999_999_5, 8.79, 9.0]
    );
    assert!((q[4] - 6.9).abs() < 1e-15);
}

#[test]
fn quantiles_bit_exact_with_numpy_on_random_data() {
    // numpy 2.4.6: r = np.random.default_rng(4).normal(size=13) * 10;
    // np.quantile(r, [0, 0.01, 0.1, 0.33, 0.5, 0.9, 0.99, 1]).
    let r = [
        -6.517_911_526_116_896_5,
        -1.747_172_923_257_771_5,
        16.637_239_913_911_97,
        6.591_477_498_322_55,
        -16.413_972_945_846_467,
        -0.052_032_641_719_319_775,
        -6.234_637_409_883_934,
        1.486_315_232_520_263_3,
        -16.081_877_841_863_89,
        2.417_718_768_768_513,
        2.353_809_187_374_547_5,
        15.756_260_314_314_627,
        3.166_450_164_719_021,
    ];
    let want = [
        -16.413_972_945_846_467,
        -16.374_121_533_368_56,
        -14.169_084_578_714_49,
        -1.926_671_502_722_818_3,
        1.486_315_232_520_263_3,
        13.923_303_751_116_219,
        16.531_522_361_960_29,
        16.637_239_913_911_97,
    ];
    let got = quantiles(&r, &[0.0, 0.01, 0.1, 0.33, 0.5, 0.9, 0.99, 1.0]).unwrap();
    assert_eq!(got, want);
}

#[test]
fn quantile_errors() {
    assert_eq!(
        quantiles(&[1.0, 2.0], &[0.5, -0.1]),
        Err(StatsError::ProbabilityOutOfRange {
            index: 1,
            probability: -0.1
        })
    );
    assert_eq!(
        quantiles(&[f64::NAN], &[0.5]),
        Err(StatsError::EmptySample { nan_count: 1 })
    );
}

// ---------------------------------------------------------------------------
// Summaries.

#[test]
fn summarize_with_nans() {
    // Non-NaN values [2.5, −1, 7, 3.5], sorted [−1, 2.5, 3.5, 7], h = 3 q:
    //   p50: h = 1.5  → 2.5 + 0.5 · 1 = 3.0
    //   p90: h = 2.7  → 3.5 + 0.7 · 3.5 = 5.95 (f64 5.950000000000001)
    //   p99: h = 2.97 → 3.5 + 0.97 · 3.5 = 6.895
    //   mean = 12 / 4 = 3.
    // numpy 2.4.6 np.nanquantile gives 3.0, 5.950000000000001, 6.895.
    let v = [2.5, f64::NAN, -1.0, 7.0, f64::NAN, 3.5];
    let s = summarize(&v);
    assert_eq!((s.count, s.nan_count), (4, 2));
    assert_eq!((s.min, s.max, s.mean), (Some(-1.0), Some(7.0), Some(3.0)));
    assert_eq!(s.p50, Some(3.0));
    assert_eq!(s.p90, Some(5.950_000_000_000_001));
    assert_eq!(s.p99, Some(6.895));

    let json: serde_json::Value = serde_json::to_value(s).unwrap();
    assert_eq!(json["nan_count"], 2);
    assert_eq!(json["p99"], 6.895);

    let all_nan = summarize(&[f64::NAN; 3]);
    assert_eq!(
        (all_nan.count, all_nan.nan_count, all_nan.max, all_nan.mean),
        (0, 3, None, None)
    );
}

#[test]
fn proportion_record_is_stable_json() {
    let p: Proportion = clopper_pearson(0, 10, 0.95).unwrap();
    let v: serde_json::Value = serde_json::to_value(p).unwrap();
    assert_eq!(v["method"], "clopper_pearson");
    assert_eq!(v["lower"], 0.0);
    assert_eq!(v["successes"], 0);
    assert_eq!(v["trials"], 10);
}
