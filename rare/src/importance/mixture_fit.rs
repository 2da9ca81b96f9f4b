//! The cross-entropy update of [`Family::GaussianMixture`]: K diagonal
//! Gaussians fitted by weighted EM to a stage's elite points (Kurtz & Song
//! 2013, "Cross-entropy-based adaptive importance sampling using Gaussian
//! mixture", Struct. Saf. 42; Geyer, Papaioannou & Straub 2019, Struct.
//! Saf. 76, §3.2), which maximises Σ W_i ln q(u_i) over the mixtures as the
//! moment fit does over single Gaussians.
//!
//! **Screening first.** EM in all d coordinates would cluster the noise of
//! the inputs the failure does not depend on (in 64 dimensions, distances
//! between elites are mostly that noise) and fit each component's mean and
//! variance there from a fraction of the elites — the degeneracy screening
//! exists to avoid. So the coordinates are screened exactly as for
//! [`Family::Diagonal`], on the moments of all the elites together (a
//! coordinate whose elites split between two regions has a pooled variance
//! far from 1, so a bimodal coordinate is kept); the rest stay N(0, 1) in
//! every component and EM sees only the kept ones. A coordinate once moved
//! (in any component) is kept at every later stage.
//!
//! **Start.** The first fit (from the prior's single component) starts EM
//! from weighted k-means++ seeding (Arthur & Vassilvitskii 2007) followed
//! by Lloyd's iterations, drawn from the estimator's own stream for the
//! stage, so a rebuilt estimator repeats it exactly. Later fits start from
//! the current components.
//!
//! **Widened at every stage.** Each fitted standard deviation below 1 is
//! doubled (no wider than 1, [`super::density::FINAL_WIDENING`]) before the
//! next stage samples from it. The elites of one region beyond γ_t are
//! narrower than the region beyond γ_{t+1} needs, and with several
//! components the narrower one loses the competition for the next
//! ρ-quantile: measured on two regions u₁ > 4, u₁ < −4 (cov_check, 50
//! repetitions), the unwidened fit starved one component and gave a mean
//! p̂ of 3.8e-5 for 6.3e-5, 37 of the 50 runs trusted and 11 of the 50
//! intervals holding p; widened, both components reach their regions
//! (200 repetitions: mean 6.341e-5, 190 intervals hold p, empirical over
//! stated CoV 1.00). The final stage samples the last fit as it
//! is (its components already widened).
//!
//! **Degenerate components.** A component whose elites number fewer than
//! [`MIN_COMPONENT_ESS`] in Kish's effective count cannot estimate a
//! variance. At the first fit it is dropped (its weight shared out by
//! renormalising; at least one component always stays). Later it is
//! *held*: it keeps the mean and spread it had, with at least
//! [`HELD_WEIGHT`] of the mixture, because losing it loses a region —
//! measured on the two regions in 100 dimensions (200 repetitions), one run
//! in which a component was dropped mid-way estimated half of p with a
//! stated CoV of 0.014 and 2 700 effective samples: confidently wrong, the
//! worst outcome an estimator can have.
//!
//! [`Family::GaussianMixture`]: super::Family::GaussianMixture
//! [`Family::Diagonal`]: super::Family::Diagonal

use rand::Rng;

use super::density::{
    diagonal_log_pdf, kish, log_sum_exp, pick, stands_out, weighted_moments, widened, Density,
    MIN_STD,
};

/// The smallest effective number of elites a component may rest on.
pub(crate) const MIN_COMPONENT_ESS: f64 = 2.0;

/// The least weight of a component held at its last fit (see `m_step`).
pub(crate) const HELD_WEIGHT: f64 = 0.05;

/// EM iterations at most, and the change of the weighted mean
/// log-likelihood below which it stops.
const EM_ITERATIONS: usize = 500;
const EM_TOLERANCE: f64 = 1e-10;

/// Lloyd iterations after the k-means++ seeding.
const LLOYD_ITERATIONS: usize = 20;

/// The mixture fitted to `elite` with weights `w` (W_i up to a common
/// factor), from `current` (a [`Density::GaussianMixture`], its
/// coordinates at (0, 1) where not moved) and with at most `components`.
pub(crate) fn fit<R: Rng>(
    current: &Density,
    components: usize,
    screen: bool,
    elite: &[&[f64]],
    w: &[f64],
    rng: &mut R,
) -> Density {
    let Density::GaussianMixture {
        weights,
        means,
        stds,
    } = current
    else {
        unreachable!("a Gaussian mixture is fitted from a Gaussian mixture")
    };
    let dim = elite[0].len();
    let active = kept_coordinates(means, stds, screen, elite, w);
    let prior = || Density::GaussianMixture {
        weights: vec![1.0],
        means: vec![vec![0.0; dim]],
        stds: vec![vec![1.0; dim]],
    };
    if active.is_empty() {
        return prior();
    }
    let x: Vec<Vec<f64>> = elite
        .iter()
        .map(|u| active.iter().map(|&i| u[i]).collect())
        .collect();
    let first_fit =
        means.len() == 1 && means[0].iter().all(|&m| m == 0.0) && stds[0].iter().all(|&s| s == 1.0);
    let start: Option<Vec<Component>> = (!first_fit).then(|| {
        weights
            .iter()
            .zip(means.iter().zip(stds))
            .map(|(&weight, (m, s))| Component {
                weight,
                mean: active.iter().map(|&i| m[i]).collect(),
                std: active.iter().map(|&i| s[i]).collect(),
            })
            .collect()
    });
    let mut resp = match &start {
        None => kmeans_start(&x, w, components.min(x.len()).max(1), rng),
        Some(start) => e_step(start, &x).0,
    };
    let mut fitted = m_step(&resp, &x, w, start.as_deref());
    let mut last = f64::NEG_INFINITY;
    for _ in 0..EM_ITERATIONS {
        let (r, loglik) = e_step(&fitted, &x);
        let mean_loglik = weighted_mean(&loglik, w);
        resp = r;
        fitted = m_step(&resp, &x, w, start.as_deref());
        if (mean_loglik - last).abs() <= EM_TOLERANCE * mean_loglik.abs().max(1.0) {
            break;
        }
        last = mean_loglik;
    }
    for c in &mut fitted {
        c.std = widened(&c.std);
    }
    fitted.sort_by(|a, b| b.weight.total_cmp(&a.weight));
    Density::GaussianMixture {
        weights: fitted.iter().map(|c| c.weight).collect(),
        means: fitted
            .iter()
            .map(|c| scatter(&active, &c.mean, 0.0, dim))
            .collect(),
        stds: fitted
            .iter()
            .map(|c| scatter(&active, &c.std, 1.0, dim))
            .collect(),
    }
}

/// One component over the kept coordinates.
#[derive(Debug, Clone)]
struct Component {
    weight: f64,
    mean: Vec<f64>,
    std: Vec<f64>,
}

/// The coordinates EM fits: moved before in some component, or (with
/// `screen` off: all) standing out from the prior in the pooled, weighted
/// elite moments ([`stands_out`], mean or variance).
fn kept_coordinates(
    means: &[Vec<f64>],
    stds: &[Vec<f64>],
    screen: bool,
    elite: &[&[f64]],
    w: &[f64],
) -> Vec<usize> {
    let dim = elite[0].len();
    if !screen {
        return (0..dim).collect();
    }
    let n_e = kish(w);
    let (mean, var) = weighted_moments(elite, w);
    (0..dim)
        .filter(|&i| {
            let moved = means.iter().any(|m| m[i] != 0.0) || stds.iter().any(|s| s[i] != 1.0);
            moved || stands_out(mean[i], var[i], n_e, true)
        })
        .collect()
}

/// Hard responsibilities from weighted k-means++ seeding and Lloyd's
/// iterations: `k` columns, one 1 per row.
fn kmeans_start<R: Rng>(x: &[Vec<f64>], w: &[f64], k: usize, rng: &mut R) -> Vec<Vec<f64>> {
    let sq = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| (p - q).powi(2)).sum::<f64>();
    let total: f64 = w.iter().sum();
    let mut centres =
        vec![x[pick(&w.iter().map(|v| v / total).collect::<Vec<_>>(), rng.gen())].clone()];
    while centres.len() < k {
        let d2: Vec<f64> = x
            .iter()
            .zip(w)
            .map(|(p, wi)| {
                wi * centres
                    .iter()
                    .map(|c| sq(p, c))
                    .fold(f64::INFINITY, f64::min)
            })
            .collect();
        let sum: f64 = d2.iter().sum();
        if sum <= 0.0 {
            break; // every elite sits on a centre already
        }
        let probs: Vec<f64> = d2.iter().map(|d| d / sum).collect();
        centres.push(x[pick(&probs, rng.gen())].clone());
    }
    let nearest = |p: &[f64], centres: &[Vec<f64>]| {
        (0..centres.len())
            .min_by(|&a, &b| sq(p, &centres[a]).total_cmp(&sq(p, &centres[b])))
            .unwrap_or(0)
    };
    let mut assign: Vec<usize> = x.iter().map(|p| nearest(p, &centres)).collect();
    for _ in 0..LLOYD_ITERATIONS {
        for (c, centre) in centres.iter_mut().enumerate() {
            let mass: f64 = (0..x.len()).filter(|&j| assign[j] == c).map(|j| w[j]).sum();
            if mass > 0.0 {
                for (a, v) in centre.iter_mut().enumerate() {
                    *v = (0..x.len())
                        .filter(|&j| assign[j] == c)
                        .map(|j| w[j] * x[j][a])
                        .sum::<f64>()
                        / mass;
                }
            }
        }
        let next: Vec<usize> = x.iter().map(|p| nearest(p, &centres)).collect();
        if next == assign {
            break;
        }
        assign = next;
    }
    x.iter()
        .enumerate()
        .map(|(j, _)| {
            (0..centres.len())
                .map(|c| f64::from(u8::from(assign[j] == c)))
                .collect()
        })
        .collect()
}

/// Responsibilities r_jk ∝ π_k N_k(x_j), and each x_j's ln q(x_j).
fn e_step(components: &[Component], x: &[Vec<f64>]) -> (Vec<Vec<f64>>, Vec<f64>) {
    let mut loglik = Vec::with_capacity(x.len());
    let resp = x
        .iter()
        .map(|p| {
            let logs: Vec<f64> = components
                .iter()
                .map(|c| c.weight.ln() + diagonal_log_pdf(p, &c.mean, &c.std))
                .collect();
            let norm = log_sum_exp(&logs);
            loglik.push(norm);
            logs.iter().map(|l| (l - norm).exp()).collect()
        })
        .collect();
    (resp, loglik)
}

/// Weighted maximum-likelihood components from responsibilities. One
/// resting on fewer than [`MIN_COMPONENT_ESS`] effective elites cannot be
/// fitted: at the first fit it is dropped (the heaviest one always stays);
/// later, when `held` holds the stage's starting components, it keeps its
/// starting mean and spread with at least [`HELD_WEIGHT`] of the mass, so
/// that a region found before is still sampled when another component
/// has won this stage's elites (see the module docs).
fn m_step(
    resp: &[Vec<f64>],
    x: &[Vec<f64>],
    w: &[f64],
    held: Option<&[Component]>,
) -> Vec<Component> {
    let k = resp[0].len();
    let d = x[0].len();
    let total: f64 = w.iter().sum();
    let out: Vec<(f64, Component)> = (0..k)
        .map(|c| {
            let rw: Vec<f64> = resp.iter().zip(w).map(|(r, wi)| r[c] * wi).collect();
            let mass: f64 = rw.iter().sum();
            if mass <= 0.0 {
                // No elite at all: an ESS of 0, held or dropped below.
                return (
                    0.0,
                    Component {
                        weight: 0.0,
                        mean: vec![0.0; d],
                        std: vec![1.0; d],
                    },
                );
            }
            let ess = kish(&rw);
            let (mean, var) = weighted_moments(x, &rw);
            let std = var.iter().map(|v| v.sqrt().max(MIN_STD)).collect();
            (
                ess,
                Component {
                    weight: mass / total,
                    mean,
                    std,
                },
            )
        })
        .collect();
    let mut kept: Vec<Component> = match held {
        Some(held) => out
            .into_iter()
            .zip(held)
            .map(|((ess, c), h)| {
                if ess >= MIN_COMPONENT_ESS {
                    c
                } else {
                    Component {
                        weight: c.weight.max(HELD_WEIGHT),
                        ..h.clone()
                    }
                }
            })
            .collect(),
        None => {
            let heaviest = out
                .iter()
                .enumerate()
                .max_by(|a, b| a.1 .1.weight.total_cmp(&b.1 .1.weight))
                .map(|(i, _)| i);
            out.into_iter()
                .enumerate()
                .filter(|(i, (ess, _))| *ess >= MIN_COMPONENT_ESS || Some(*i) == heaviest)
                .map(|(_, (_, c))| c)
                .collect()
        }
    };
    let sum: f64 = kept.iter().map(|c| c.weight).sum();
    for c in &mut kept {
        c.weight /= sum;
    }
    kept
}

fn weighted_mean(v: &[f64], w: &[f64]) -> f64 {
    v.iter().zip(w).map(|(a, b)| a * b).sum::<f64>() / w.iter().sum::<f64>()
}

/// A full-dimension vector: `values` at `at`, `fill` elsewhere.
fn scatter(at: &[usize], values: &[f64], fill: f64, dim: usize) -> Vec<f64> {
    let mut out = vec![fill; dim];
    for (&i, &v) in at.iter().zip(values) {
        out[i] = v;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::normal;
    use rand::SeedableRng;
    use rand_chacha::ChaCha20Rng;

    /// Two well separated clusters in coordinate 0 (at ±3, std 0.3, 300 and
    /// 100 points), coordinate 1 the prior's quantiles (nothing to learn),
    /// equal weights.
    fn two_clusters() -> Vec<Vec<f64>> {
        let q = |k: usize, n: usize| normal::quantile((k as f64 + 0.5) / n as f64);
        let mut pts = Vec::new();
        for k in 0..300 {
            pts.push(vec![3.0 + 0.3 * q(k, 300), q((k * 7) % 300, 300)]);
        }
        for k in 0..100 {
            pts.push(vec![-3.0 + 0.3 * q(k, 100), q((k * 3) % 100, 100)]);
        }
        pts
    }

    /// The first fit (from the prior's one component) of `pts` weighted by
    /// `w` with at most `k` components: (weights, means, stds).
    fn first_fit(pts: &[Vec<f64>], w: &[f64], k: usize, seed: u64) -> Fitted {
        let d = pts[0].len();
        refit(&[1.0], &[vec![0.0; d]], &[vec![1.0; d]], pts, w, k, seed)
    }

    type Fitted = (Vec<f64>, Vec<Vec<f64>>, Vec<Vec<f64>>);

    /// A fit of `pts` from the given components.
    fn refit(
        weights: &[f64],
        means: &[Vec<f64>],
        stds: &[Vec<f64>],
        pts: &[Vec<f64>],
        w: &[f64],
        k: usize,
        seed: u64,
    ) -> Fitted {
        let elite: Vec<&[f64]> = pts.iter().map(|p| p.as_slice()).collect();
        let mut rng = ChaCha20Rng::seed_from_u64(seed);
        let current = Density::GaussianMixture {
            weights: weights.to_vec(),
            means: means.to_vec(),
            stds: stds.to_vec(),
        };
        match fit(&current, k, true, &elite, w, &mut rng) {
            Density::GaussianMixture {
                weights,
                means,
                stds,
            } => (weights, means, stds),
            other => panic!("a mixture, not {other:?}"),
        }
    }

    #[test]
    fn em_finds_both_clusters_and_leaves_the_flat_coordinate_at_the_prior() {
        let pts = two_clusters();
        let (weights, means, stds) = first_fit(&pts, &vec![1.0; pts.len()], 2, 3);
        // The weighted ML fit of two separated clusters is each cluster's
        // share, mean and (population) standard deviation: 0.75 at +3,
        // 0.25 at −3, std ≈ 0.3 (the quantile grid's is slightly below),
        // doubled for the next stage to ≈ 0.6.
        assert_eq!(weights.len(), 2);
        assert!((weights[0] - 0.75).abs() < 1e-6, "{weights:?}");
        assert!((means[0][0] - 3.0).abs() < 1e-6 && (means[1][0] + 3.0).abs() < 1e-6);
        assert!((stds[0][0] - 0.6).abs() < 0.02 && (stds[1][0] - 0.6).abs() < 0.03);
        assert_eq!((means[0][1], stds[0][1]), (0.0, 1.0));
        assert_eq!((means[1][1], stds[1][1]), (0.0, 1.0));
    }

    #[test]
    fn weights_move_the_mixing_proportions() {
        // The same points, the smaller cluster's weights 3 times as large:
        // the weighted proportions are 300 : 300, so ½ each.
        let pts = two_clusters();
        let w: Vec<f64> = (0..pts.len())
            .map(|j| if j < 300 { 1.0 } else { 3.0 })
            .collect();
        let (weights, _, _) = first_fit(&pts, &w, 2, 5);
        assert!((weights[0] - 0.5).abs() < 1e-6 && (weights[1] - 0.5).abs() < 1e-6);
    }

    #[test]
    fn a_component_on_one_point_is_dropped() {
        // 200 points in one cluster and a single outlier: with K = 2 the
        // outlier's component rests on one effective elite and goes.
        let mut pts: Vec<Vec<f64>> = (0..200)
            .map(|k| vec![2.0 + 0.3 * normal::quantile((k as f64 + 0.5) / 200.0)])
            .collect();
        pts.push(vec![-6.0]);
        let (weights, _, _) = first_fit(&pts, &vec![1.0; pts.len()], 2, 11);
        assert_eq!(weights, vec![1.0]);
    }

    #[test]
    fn a_region_without_elites_this_stage_is_held_not_dropped() {
        // Components at +3 and −3 from an earlier stage; this stage's
        // elites all sit near +3. The −3 component keeps its mean, gets
        // HELD_WEIGHT of the mass (the +3 one the rest, refitted) and is
        // widened like every component.
        let pts: Vec<Vec<f64>> = (0..200)
            .map(|k| vec![3.2 + 0.2 * normal::quantile((k as f64 + 0.5) / 200.0)])
            .collect();
        let (weights, means, stds) = refit(
            &[0.5, 0.5],
            &[vec![3.0], vec![-3.0]],
            &[vec![0.4], vec![0.3]],
            &pts,
            &[1.0; 200],
            2,
            2,
        );
        let held = HELD_WEIGHT / (1.0 + HELD_WEIGHT);
        assert!((weights[1] - held).abs() < 1e-9, "{weights:?}");
        assert_eq!(means[1], vec![-3.0]);
        assert!((stds[1][0] - 0.6).abs() < 1e-12, "{stds:?}");
        assert!((means[0][0] - 3.2).abs() < 1e-3, "{means:?}");
    }

    #[test]
    fn nothing_to_learn_keeps_the_prior() {
        let pts: Vec<Vec<f64>> = (0..500)
            .map(|k| vec![normal::quantile((k as f64 + 0.5) / 500.0)])
            .collect();
        let fitted = first_fit(&pts, &[1.0; 500], 3, 1);
        assert_eq!(fitted, (vec![1.0], vec![vec![0.0]], vec![vec![1.0]]));
    }
}
