//! Benchmark of the stated errors (issue #18 item 6): over R independent
//! repetitions (seeds 0..R) of each estimator on each analytic case, the
//! empirical CoV of p̂ against the mean CoV the estimator reports, and the
//! coverage of its 95 % interval. Besides the analytic cases in u alone,
//! limit states of the flight's stream seed s (z(s) = Φ⁻¹ of its top 52
//! bits, standard normal when s is a uniform u64): g = β − z(s) and
//! g = β − (u₁ + z(s))/√2, both with p = Φ(−β).
//!
//! `cargo run --release -p gauntlet-rare --example cov_check [-- R]`
//! (R = 200 by default; the figures in rare/README.md).

use gauntlet_rare::analytic::Analytic;
use gauntlet_rare::importance::Family;
use gauntlet_rare::{
    BatchEstimator, Estimate, ImportanceConfig, ImportanceSampling, Mcmc, SubsetConfig,
    SubsetSimulation,
};
use rayon::prelude::*;

/// A limit state with a known p: an analytic one in u, or one of the stream.
#[derive(Clone, Copy)]
enum Case {
    U(Analytic),
    /// g = β − z(s) in a 2-D u.
    StreamOnly(f64),
    /// g = β − (u₁ + z(s))/√2 in a 2-D u.
    Mixed(f64),
}

fn z(stream: u64) -> f64 {
    gauntlet_rare::normal::quantile(((stream >> 12) as f64 + 0.5) / (1u64 << 52) as f64)
}

impl Case {
    fn dim(&self) -> usize {
        match self {
            Case::U(a) => a.dim(),
            Case::StreamOnly(_) | Case::Mixed(_) => 2,
        }
    }

    fn name(&self) -> String {
        match self {
            Case::U(a) => a.name(),
            Case::StreamOnly(beta) => format!("stream only β={beta}"),
            Case::Mixed(beta) => format!("mixed u₁+z(s) β={beta}"),
        }
    }

    fn exact(&self) -> f64 {
        match *self {
            Case::U(a) => a.exact(),
            Case::StreamOnly(beta) | Case::Mixed(beta) => gauntlet_rare::normal::cdf(-beta),
        }
    }

    fn g(&self, u: &[f64], s: u64) -> f64 {
        match *self {
            Case::U(a) => a.g(u),
            Case::StreamOnly(beta) => beta - z(s),
            Case::Mixed(beta) => beta - (u[0] + z(s)) / std::f64::consts::SQRT_2,
        }
    }
}

/// One estimator run: its estimate, evaluations and whether it trusts itself.
struct Outcome {
    estimate: Estimate,
    evaluations: usize,
    trusted: bool,
}

enum Method {
    Subset(SubsetConfig),
    Importance(ImportanceConfig),
}

impl Method {
    fn run(&self, case: Case, seed: u64) -> Outcome {
        match self {
            Method::Subset(c) => {
                let r = SubsetSimulation::new(*c, case.dim(), seed)
                    .unwrap()
                    .run_with_stream(|u, s| case.g(u, s))
                    .unwrap();
                Outcome {
                    estimate: r.estimate,
                    evaluations: r.evaluations,
                    trusted: r.converged,
                }
            }
            Method::Importance(c) => {
                let r = ImportanceSampling::new(c.clone(), case.dim(), seed)
                    .unwrap()
                    .run_with_stream(|u, s| case.g(u, s))
                    .unwrap();
                Outcome {
                    estimate: r.estimate,
                    evaluations: r.evaluations,
                    trusted: r.converged && r.reliable,
                }
            }
        }
    }
}

fn main() {
    let reps: u64 = std::env::args()
        .nth(1)
        .map(|a| a.parse().expect("R must be a number"))
        .unwrap_or(200);
    let sus = SubsetConfig::new(1000, 20_000);
    let mut mma = sus;
    mma.mcmc = Mcmc::ComponentwiseMetropolis { proposal_std: 1.0 };
    let with_p0 = |p0| {
        let mut c = SubsetConfig::new(1000, 40_000);
        c.p0 = p0;
        c
    };
    let ce = ImportanceConfig::new(1000, 10_000);
    let centre = |beta: f64, dim: usize| {
        let mut c = ce.clone();
        c.family = Family::Mixture {
            centres: vec![vec![(beta + 0.2) / (dim as f64).sqrt(); dim]],
            std: 1.0,
        };
        c
    };
    let mut two = ce.clone();
    two.family = Family::Mixture {
        centres: vec![vec![4.3, 0.5], vec![-4.2, -0.4]],
        std: 1.0,
    };
    let lin = |beta, dim| Case::U(Analytic::Linear { beta, dim });
    let mut centre2 = ce.clone();
    centre2.family = Family::Mixture {
        centres: vec![vec![2.5 / std::f64::consts::SQRT_2, 0.0]],
        std: 1.0,
    };
    let mut diagonal = ce.clone();
    diagonal.family = Family::Diagonal;
    let mut gm = ce.clone();
    gm.family = Family::GaussianMixture { components: 2 };
    let (b5, b7) = (4.2649, 5.1993);
    let rows: Vec<(&str, Case, Method)> = vec![
        ("SuS pCN", lin(b5, 2), Method::Subset(sus)),
        ("SuS pCN", lin(b7, 2), Method::Subset(sus)),
        ("SuS pCN", lin(b5, 100), Method::Subset(sus)),
        ("SuS pCN", lin(b7, 100), Method::Subset(sus)),
        (
            "SuS pCN",
            Case::U(Analytic::FourBranch),
            Method::Subset(sus),
        ),
        (
            "SuS pCN",
            Case::U(Analytic::TwoRegions { beta: 4.0, dim: 2 }),
            Method::Subset(sus),
        ),
        ("SuS pCN p0=0.15", lin(b5, 2), Method::Subset(with_p0(0.15))),
        ("SuS pCN p0=0.3", lin(b5, 2), Method::Subset(with_p0(0.3))),
        ("SuS pCN p0=0.5", lin(b5, 2), Method::Subset(with_p0(0.5))),
        ("SuS MMA", lin(b5, 2), Method::Subset(mma)),
        ("SuS MMA", lin(b7, 100), Method::Subset(mma)),
        ("IS CE", lin(b5, 2), Method::Importance(ce.clone())),
        ("IS CE", lin(b7, 2), Method::Importance(ce.clone())),
        ("IS CE", lin(b5, 100), Method::Importance(ce.clone())),
        (
            "IS centre",
            lin(b5, 100),
            Method::Importance(centre(b5, 100)),
        ),
        (
            "IS centre",
            lin(b7, 100),
            Method::Importance(centre(b7, 100)),
        ),
        (
            "IS 2 centres",
            Case::U(Analytic::TwoRegions { beta: 4.0, dim: 2 }),
            Method::Importance(two),
        ),
        (
            "IS CE diagonal",
            Case::U(Analytic::TwoRegions { beta: 4.0, dim: 2 }),
            Method::Importance(diagonal.clone()),
        ),
        (
            "IS CE diagonal",
            Case::U(Analytic::TwoRegions {
                beta: 4.0,
                dim: 100,
            }),
            Method::Importance(diagonal.clone()),
        ),
        (
            "IS CE mixture K=2",
            Case::U(Analytic::TwoRegions { beta: 4.0, dim: 2 }),
            Method::Importance(gm.clone()),
        ),
        (
            "IS CE mixture K=2",
            Case::U(Analytic::TwoRegions {
                beta: 4.0,
                dim: 100,
            }),
            Method::Importance(gm.clone()),
        ),
        (
            "IS CE mixture K=2",
            lin(b5, 2),
            Method::Importance(gm.clone()),
        ),
        (
            "IS CE mixture K=2",
            lin(b5, 100),
            Method::Importance(gm.clone()),
        ),
        ("SuS pCN", Case::Mixed(2.5), Method::Subset(sus)),
        ("SuS pCN", Case::Mixed(3.0), Method::Subset(sus)),
        ("SuS pCN", Case::Mixed(b5), Method::Subset(sus)),
        ("SuS MMA", Case::Mixed(3.0), Method::Subset(mma)),
        ("SuS pCN", Case::StreamOnly(2.5), Method::Subset(sus)),
        ("SuS pCN", Case::StreamOnly(3.0), Method::Subset(sus)),
        ("SuS MMA", Case::StreamOnly(2.5), Method::Subset(mma)),
        ("IS CE", Case::Mixed(2.5), Method::Importance(ce.clone())),
        ("IS centre", Case::Mixed(2.5), Method::Importance(centre2)),
        (
            "IS CE mixture K=2",
            Case::Mixed(2.5),
            Method::Importance(gm),
        ),
    ];
    // An optional second argument keeps only the rows whose method
    // contains it (`cov_check 200 mixture`).
    let only = std::env::args().nth(2);
    let rows: Vec<_> = rows
        .into_iter()
        .filter(|(label, _, _)| only.as_deref().is_none_or(|o| label.contains(o)))
        .collect();
    println!(
        "| method | case | exact p | mean p̂ | empirical CoV | mean reported CoV | ratio | 95 % coverage | trusted | mean g evals |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (label, case, method) in rows {
        // Repetitions in parallel; each run itself is sequential (the
        // convenience driver would nest rayon otherwise — same results).
        let outcomes: Vec<Outcome> = (0..reps)
            .into_par_iter()
            .map(|s| method.run(case, s))
            .collect();
        let n = reps as f64;
        let exact = case.exact();
        let mean = outcomes.iter().map(|o| o.estimate.p).sum::<f64>() / n;
        let var = outcomes
            .iter()
            .map(|o| (o.estimate.p - mean).powi(2))
            .sum::<f64>()
            / (n - 1.0);
        let empirical = var.sqrt() / mean;
        let reported = outcomes.iter().map(|o| o.estimate.cov).sum::<f64>() / n;
        let covered = outcomes.iter().filter(|o| o.estimate.covers(exact)).count();
        let trusted = outcomes.iter().filter(|o| o.trusted).count();
        let evals = outcomes.iter().map(|o| o.evaluations).sum::<usize>() as f64 / n;
        println!(
            "| {label} | {} | {exact:.4e} | {mean:.4e} | {empirical:.3} | {reported:.3} | {:.2} | {covered}/{reps} | {trusted}/{reps} | {evals:.0} |",
            case.name(),
            empirical / reported,
        );
    }
}
