//! Cross-entropy importance sampling on limit states with exact failure
//! probabilities (issue #18 item 6), over consecutive seeds 0..K.

mod common;

use common::min_coverage;
use gauntlet_rare::analytic::Analytic;
use gauntlet_rare::importance::{estimate_from_records, Family};
use gauntlet_rare::{BatchEstimator, ImportanceConfig, ImportanceResult, ImportanceSampling};

const SEEDS: u64 = 20;

fn run(case: Analytic, config: &ImportanceConfig, seed: u64) -> ImportanceResult {
    ImportanceSampling::new(config.clone(), case.dim(), seed)
        .unwrap()
        .run(|u| case.g(u))
        .unwrap()
}

fn check_coverage(case: Analytic, config: ImportanceConfig) {
    let exact = case.exact();
    let results: Vec<ImportanceResult> = (0..SEEDS).map(|s| run(case, &config, s)).collect();
    assert!(
        results.iter().all(|r| r.converged),
        "{}: CE did not reach 0",
        case.name()
    );
    assert!(
        results.iter().all(|r| r.reliable),
        "{}: degenerate weights",
        case.name()
    );
    let covered = results.iter().filter(|r| r.estimate.covers(exact)).count();
    let mean = results.iter().map(|r| r.estimate.p).sum::<f64>() / SEEDS as f64;
    let mean_cov = results.iter().map(|r| r.estimate.cov).sum::<f64>() / SEEDS as f64;
    let tolerance = 4.0 * mean_cov / (SEEDS as f64).sqrt();
    assert!(
        covered >= min_coverage(SEEDS as usize),
        "{}: {covered}/{SEEDS} intervals cover p = {exact:e}",
        case.name()
    );
    assert!(
        (mean / exact - 1.0).abs() < tolerance,
        "{}: mean p̂ {mean:e} vs exact {exact:e} (tolerance {tolerance})",
        case.name()
    );
}

fn config() -> ImportanceConfig {
    ImportanceConfig::new(1000, 10_000)
}

#[test]
fn linear_two_dimensions_1e5() {
    check_coverage(
        Analytic::Linear {
            beta: 4.2649,
            dim: 2,
        },
        config(),
    );
}

#[test]
fn linear_two_dimensions_1e7() {
    check_coverage(
        Analytic::Linear {
            beta: 5.1993,
            dim: 2,
        },
        config(),
    );
}

/// A mixture started at one point a falsification search might hand over:
/// on the failure set's normal, a little beyond the design point β·a.
fn handed_over(beta: f64, dim: usize) -> ImportanceConfig {
    let mut c = config();
    c.family = Family::Mixture {
        centres: vec![vec![(beta + 0.2) / (dim as f64).sqrt(); dim]],
        std: 1.0,
    };
    c
}

#[test]
fn linear_hundred_dimensions_1e5_from_a_handed_over_point() {
    check_coverage(
        Analytic::Linear {
            beta: 4.2649,
            dim: 100,
        },
        handed_over(4.2649, 100),
    );
}

#[test]
fn linear_hundred_dimensions_1e7_from_a_handed_over_point() {
    check_coverage(
        Analytic::Linear {
            beta: 5.1993,
            dim: 100,
        },
        handed_over(5.1993, 100),
    );
}

/// Cross-entropy from N(0, I) in 100 dimensions degenerates (see
/// `ImportanceResult::reliable`): what must hold is that it never gives a
/// confident wrong answer — every run either covers p or is flagged.
#[test]
fn linear_hundred_dimensions_cross_entropy_is_covered_or_flagged() {
    for beta in [4.2649, 5.1993] {
        let case = Analytic::Linear { beta, dim: 100 };
        let results: Vec<ImportanceResult> = (0..SEEDS).map(|s| run(case, &config(), s)).collect();
        let honest = results
            .iter()
            .filter(|r| !r.reliable || r.estimate.covers(case.exact()))
            .count();
        assert!(
            honest >= min_coverage(SEEDS as usize),
            "{}: {honest}/{SEEDS} covered or flagged",
            case.name()
        );
        assert!(
            results.iter().any(|r| !r.reliable),
            "{}: the flag never fired",
            case.name()
        );
    }
}

#[test]
fn linear_with_diagonal_covariance() {
    let mut c = config();
    c.family = Family::Diagonal;
    check_coverage(
        Analytic::Linear {
            beta: 5.1993,
            dim: 2,
        },
        c,
    );
}

#[test]
fn mixture_around_handed_over_failure_points_covers_both_regions() {
    // A falsification search would hand over one failure point per mode.
    let beta = 4.0;
    let mut c = config();
    c.family = Family::Mixture {
        centres: vec![vec![beta + 0.3, 0.5], vec![-beta - 0.2, -0.4]],
        std: 1.0,
    };
    check_coverage(Analytic::TwoRegions { beta, dim: 2 }, c);
}

/// Two regions, u₁ > 4 and u₁ < −4: a mixture fitted by EM from N(0, I)
/// gives each its component (rare/README.md's cov_check rows), in 2 and in
/// 100 dimensions, where the 99 others stay at the prior.
#[test]
fn gaussian_mixture_from_the_prior_covers_both_regions() {
    let mut c = config();
    c.family = Family::GaussianMixture { components: 2 };
    for dim in [2, 100] {
        check_coverage(Analytic::TwoRegions { beta: 4.0, dim }, c.clone());
    }
}

#[test]
fn gaussian_mixture_with_one_region_still_covers_it() {
    // K = 3 components for one region: EM splits it or drops the spare
    // components; either way the estimate holds.
    let mut c = config();
    c.family = Family::GaussianMixture { components: 3 };
    check_coverage(
        Analytic::Linear {
            beta: 4.2649,
            dim: 2,
        },
        c,
    );
}

#[test]
fn final_weights_alone_reproduce_the_estimate() {
    // Two inputs: in 100 the screened cross-entropy finds no failure (an
    // estimate of 0, rare/README.md), which would test nothing.
    let case = Analytic::Linear {
        beta: 4.2649,
        dim: 2,
    };
    let mut s = ImportanceSampling::new(config(), case.dim(), 4).unwrap();
    let mut records = Vec::new();
    while !s.done() {
        let values: Vec<f64> = s.next_batch().iter().map(|p| case.g(&p.u)).collect();
        records.extend(
            s.next_batch()
                .iter()
                .zip(&values)
                .map(|(p, &g)| p.record(g)),
        );
        s.record(&values).unwrap();
    }
    let r = s.result().unwrap();
    let p = estimate_from_records(&records).unwrap();
    assert!((p / r.estimate.p - 1.0).abs() < 1e-12);
    assert_eq!(records.len(), 10_000);
    assert_eq!(r.evaluations, 10_000);
    assert!(r.stages.last().unwrap().is_final);
}

#[test]
fn result_does_not_depend_on_the_thread_count() {
    let case = Analytic::Linear {
        beta: 5.1993,
        dim: 100,
    };
    let on = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run(case, &config(), 6))
    };
    assert_eq!(on(1), on(2));
}
