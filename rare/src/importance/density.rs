//! The importance densities q, their log densities, draws and
//! cross-entropy updates.

use super::config::Family;
use crate::normal::{self, HALF_LN_2PI};
use rand::Rng;

/// A fitted importance density.
#[derive(Debug, Clone, PartialEq)]
pub enum Density {
    /// N(mean, diag std²).
    Gaussian {
        /// The mean μ.
        mean: Vec<f64>,
        /// Per-coordinate standard deviations.
        std: Vec<f64>,
    },
    /// Σ_k weights_k · N(means_k, diag stds_k²): [`Family::GaussianMixture`].
    GaussianMixture {
        /// Component weights π_k (sum 1).
        weights: Vec<f64>,
        /// Component means.
        means: Vec<Vec<f64>>,
        /// Component standard deviations, per coordinate.
        stds: Vec<Vec<f64>>,
    },
    /// Σ_k weights_k · N(centres_k, std² I).
    Mixture {
        /// Component weights π_k (sum 1).
        weights: Vec<f64>,
        /// Component means.
        centres: Vec<Vec<f64>>,
        /// Common standard deviation.
        std: f64,
    },
}

/// Smallest standard deviation a diagonal update may produce: keeps q from
/// collapsing onto a few elite points.
pub(crate) const MIN_STD: f64 = 0.05;

impl Density {
    /// The starting density of a family: N(0, I), or the mixture at its
    /// centres with equal weights.
    pub(crate) fn initial(family: &Family, dim: usize) -> Self {
        match family {
            Family::MeanShift | Family::Diagonal => Density::Gaussian {
                mean: vec![0.0; dim],
                std: vec![1.0; dim],
            },
            Family::Mixture { centres, std } => Density::Mixture {
                weights: vec![1.0 / centres.len() as f64; centres.len()],
                centres: centres.clone(),
                std: *std,
            },
            // One component, the prior: the first update splits it.
            Family::GaussianMixture { .. } => Density::GaussianMixture {
                weights: vec![1.0],
                means: vec![vec![0.0; dim]],
                stds: vec![vec![1.0; dim]],
            },
        }
    }

    /// ln q(u).
    pub fn log_pdf(&self, u: &[f64]) -> f64 {
        match self {
            Density::Gaussian { mean, std } => diagonal_log_pdf(u, mean, std),
            Density::Mixture { .. } | Density::GaussianMixture { .. } => {
                let logs = self.component_logs(u);
                log_sum_exp(&logs)
            }
        }
    }

    /// ln(π_k N_k(u)) for every component (−∞ for a zero weight).
    fn component_logs(&self, u: &[f64]) -> Vec<f64> {
        if let Density::GaussianMixture {
            weights,
            means,
            stds,
        } = self
        {
            return weights
                .iter()
                .zip(means.iter().zip(stds))
                .map(|(&w, (m, s))| {
                    if w <= 0.0 {
                        f64::NEG_INFINITY
                    } else {
                        w.ln() + diagonal_log_pdf(u, m, s)
                    }
                })
                .collect();
        }
        let Density::Mixture {
            weights,
            centres,
            std,
        } = self
        else {
            return vec![self.log_pdf(u)];
        };
        let norm = u.len() as f64 * (std.ln() + HALF_LN_2PI);
        weights
            .iter()
            .zip(centres)
            .map(|(&w, c)| {
                if w <= 0.0 {
                    return f64::NEG_INFINITY;
                }
                let sq: f64 = u.iter().zip(c).map(|(x, m)| (x - m).powi(2)).sum();
                w.ln() - 0.5 * sq / (std * std) - norm
            })
            .collect()
    }

    /// One draw from q.
    pub(crate) fn sample<R: Rng>(&self, rng: &mut R, dim: usize) -> Vec<f64> {
        match self {
            Density::Gaussian { mean, std } => diagonal_draw(rng, mean, std),
            Density::Mixture {
                weights,
                centres,
                std,
            } => {
                let k = pick(weights, rng.gen());
                normal::draw(rng, dim)
                    .into_iter()
                    .zip(&centres[k])
                    .map(|(x, m)| m + std * x)
                    .collect()
            }
            Density::GaussianMixture {
                weights,
                means,
                stds,
            } => {
                let k = pick(weights, rng.gen());
                diagonal_draw(rng, &means[k], &stds[k])
            }
        }
    }

    /// The cross-entropy update (Rubinstein & Kroese 2004, "The
    /// Cross-Entropy Method"; Geyer, Papaioannou & Straub 2019, "Cross
    /// entropy-based importance sampling using Gaussian densities revisited",
    /// Struct. Saf. 76, for the single Gaussian and the Gaussian
    /// mixture): the parameters maximising Σ W_i ln q(u_i) with
    /// W_i = 1(g_i ≤ γ_t)·φ(u_i)/q_t(u_i) — weighted moments for the
    /// Gaussian, one weighted EM step for the mixture (responsibilities under
    /// the current q_t). `log_w` are ln W_i of the elite points; they are
    /// shifted by their maximum, which the update is invariant to.
    ///
    /// **Screening** (`screen`, Gaussian families). The weighted elite
    /// moments estimate the mean and variance of u_i under φ restricted to
    /// {g ≤ γ_t}, which are exactly (0, 1) for an input the failure does
    /// not depend on. Fitted anyway, such a coordinate's mean and variance
    /// take the noise of the n_e elites (Kish's effective number of the
    /// weights), which compounds from stage to stage and across the
    /// coordinates into degenerate weights (measured on the 64 inputs of
    /// campaigns/rare/hover-gust: 3 effective samples of 876 failures).
    /// So a coordinate moves only when its elite mean stands more than
    /// [`super::config::SCREEN_Z`] standard errors (√(v/n_e)) from 0 or
    /// (diagonal) its variance more than that many (v √(2/n_e)) from 1;
    /// otherwise it keeps the prior N(0, 1) and adds nothing to the
    /// weights' variance. Once moved, a coordinate follows the fit at
    /// every later stage: the last stage's elites are the failures, often
    /// few in effective number, and testing them again would send inputs
    /// the failure does depend on back to the prior (measured on
    /// hover-gust: 7 inputs moved at the stage that first failed, 2 left
    /// by the final fit, the final stage's failure rate 2 % against 15 %). The estimate is unbiased for any q; screening
    /// only chooses q (in the spirit of the failure-informed dimension
    /// reduction of Uribe, Papaioannou, Marzouk & Straub 2021, SIAM/ASA
    /// J. Uncertainty Quantif. 9, coordinate by coordinate).
    pub(crate) fn update<R: Rng>(
        &self,
        family: &Family,
        screen: bool,
        elite: &[&[f64]],
        log_w: &[f64],
        rng: &mut R,
    ) -> Self {
        let top = log_w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let w: Vec<f64> = log_w.iter().map(|l| (l - top).exp()).collect();
        let total: f64 = w.iter().sum();
        let dim = elite[0].len();
        match self {
            Density::Gaussian {
                mean: old_mean,
                std: old_std,
            } => {
                let (mut mean, var) = weighted_moments(elite, &w);
                let mut std: Vec<f64> = match family {
                    Family::Diagonal => var.iter().map(|v| v.sqrt().max(MIN_STD)).collect(),
                    _ => old_std.clone(),
                };
                if screen {
                    let n_e = kish(&w);
                    for i in 0..dim {
                        if old_mean[i] != 0.0 || old_std[i] != 1.0 {
                            continue; // moved at an earlier stage: it follows the fit
                        }
                        if !stands_out(mean[i], var[i], n_e, *family == Family::Diagonal) {
                            mean[i] = 0.0;
                            std[i] = 1.0;
                        }
                    }
                }
                Density::Gaussian { mean, std }
            }
            Density::GaussianMixture { .. } => {
                let Family::GaussianMixture { components } = family else {
                    unreachable!("a Gaussian mixture density comes from its family")
                };
                super::mixture_fit::fit(self, *components, screen, elite, &w, rng)
            }
            Density::Mixture {
                weights,
                centres,
                std,
            } => {
                let k = weights.len();
                let mut mass = vec![0.0; k];
                let mut sums = vec![vec![0.0; dim]; k];
                for (u, wi) in elite.iter().zip(&w) {
                    let logs = self.component_logs(u);
                    let norm = log_sum_exp(&logs);
                    for (j, l) in logs.iter().enumerate() {
                        let r = wi * (l - norm).exp();
                        mass[j] += r;
                        for (s, x) in sums[j].iter_mut().zip(u.iter()) {
                            *s += r * x;
                        }
                    }
                }
                let new_centres = (0..k)
                    .map(|j| {
                        if mass[j] > 0.0 {
                            sums[j].iter().map(|s| s / mass[j]).collect()
                        } else {
                            centres[j].clone()
                        }
                    })
                    .collect();
                Density::Mixture {
                    weights: mass.iter().map(|m| m / total).collect(),
                    centres: new_centres,
                    std: *std,
                }
            }
        }
    }
}

impl Density {
    /// The density the final stage samples from a diagonal fit: each
    /// coordinate the fit narrowed has its standard deviation multiplied
    /// by [`FINAL_WIDENING`], no wider than the prior's 1. A moment fit to
    /// a flat band of failures (a wind sector: u_i between two quantiles)
    /// is narrower than the band's edges need — there φ/q grows like
    /// e^{x²/2σ²} and a handful of edge failures carries the estimate
    /// (measured on campaigns/rare/hover-gust: 8 effective samples of 49
    /// failures, the top one 7× the next). Doubling σ makes the weight at
    /// a uniform band's edge (√3 σ from its centre) e^{3/8} ≈ 1.5 times the
    /// centre's instead of e^{3/2} ≈ 4.5, for ≈ 20 % of q's mass outside
    /// the band. Coordinates at the prior, and any other family, are left.
    pub(crate) fn widened_for_final(&self, family: &Family) -> Self {
        match (self, family) {
            (Density::Gaussian { mean, std }, Family::Diagonal) => Density::Gaussian {
                mean: mean.clone(),
                std: widened(std),
            },
            _ => self.clone(),
        }
    }
}

/// How much [`Density::widened_for_final`] widens a narrowed coordinate.
pub const FINAL_WIDENING: f64 = 2.0;

/// The screening test: whether a coordinate's weighted elite `mean` (and,
/// with `variance_too`, its variance `var`) stands more than
/// [`SCREEN_Z`](super::config::SCREEN_Z) standard errors from the prior's
/// (0, 1), with `n_e` effective elites: √(v/n_e) for the mean,
/// max(v, 1)·√(2/n_e) for the variance.
pub(crate) fn stands_out(mean: f64, var: f64, n_e: f64, variance_too: bool) -> bool {
    let z = super::config::SCREEN_Z;
    mean.abs() > z * (var / n_e).sqrt()
        || (variance_too && (var - 1.0).abs() > z * var.max(1.0) * (2.0 / n_e).sqrt())
}

/// Each standard deviation below 1 times [`FINAL_WIDENING`], at most 1.
pub(crate) fn widened(std: &[f64]) -> Vec<f64> {
    std.iter()
        .map(|&s| {
            if s < 1.0 {
                (FINAL_WIDENING * s).min(1.0)
            } else {
                s
            }
        })
        .collect()
}

/// One draw from N(mean, diag std²).
fn diagonal_draw<R: Rng>(rng: &mut R, mean: &[f64], std: &[f64]) -> Vec<f64> {
    normal::draw(rng, mean.len())
        .into_iter()
        .zip(mean.iter().zip(std))
        .map(|(x, (m, s))| m + s * x)
        .collect()
}

/// The weighted mean and (population) variance of each coordinate of
/// `points` under the weights `w` (Σ w > 0): the moments a Gaussian
/// cross-entropy fit takes, of all elites or of one mixture component's.
pub(crate) fn weighted_moments<P: AsRef<[f64]>>(points: &[P], w: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let total: f64 = w.iter().sum();
    let dim = points[0].as_ref().len();
    let mean: Vec<f64> = (0..dim)
        .map(|i| {
            points
                .iter()
                .zip(w)
                .map(|(u, w)| w * u.as_ref()[i])
                .sum::<f64>()
                / total
        })
        .collect();
    let var = (0..dim)
        .map(|i| {
            points
                .iter()
                .zip(w)
                .map(|(u, w)| w * (u.as_ref()[i] - mean[i]).powi(2))
                .sum::<f64>()
                / total
        })
        .collect();
    (mean, var)
}

/// Kish's effective number of the weights `w`, (Σ w)²/Σ w².
pub(crate) fn kish(w: &[f64]) -> f64 {
    let total: f64 = w.iter().sum();
    total * total / w.iter().map(|w| w * w).sum::<f64>()
}

/// ln N(u; mean, diag std²).
pub(crate) fn diagonal_log_pdf(u: &[f64], mean: &[f64], std: &[f64]) -> f64 {
    u.iter()
        .zip(mean)
        .zip(std)
        .map(|((x, m), s)| -0.5 * ((x - m) / s).powi(2) - s.ln() - HALF_LN_2PI)
        .sum()
}

/// The index k with Σ_{j<k} w_j ≤ r < Σ_{j≤k} w_j (the last one when
/// rounding leaves r beyond the total).
pub(crate) fn pick(weights: &[f64], r: f64) -> usize {
    let mut acc = 0.0;
    for (i, w) in weights.iter().enumerate() {
        acc += w;
        if r < acc {
            return i;
        }
    }
    weights.len() - 1
}

/// ln Σ e^{x_i}, stable; −∞ for an empty or all −∞ input.
pub(crate) fn log_sum_exp(xs: &[f64]) -> f64 {
    let top = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if top == f64::NEG_INFINITY {
        return top;
    }
    top + xs.iter().map(|x| (x - top).exp()).sum::<f64>().ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rng() -> rand_chacha::ChaCha20Rng {
        rand::SeedableRng::seed_from_u64(1)
    }

    #[test]
    fn standard_gaussian_log_pdf_is_the_nominal_density() {
        let q = Density::initial(&Family::MeanShift, 3);
        let u = [0.3, -1.0, 2.0];
        assert!((q.log_pdf(&u) - normal::log_density(&u)).abs() < 1e-13);
    }

    #[test]
    fn mixture_of_two_equal_components_halves_each() {
        let q = Density::Mixture {
            weights: vec![0.5, 0.5],
            centres: vec![vec![0.0], vec![0.0]],
            std: 1.0,
        };
        assert!((q.log_pdf(&[0.7]) - normal::log_density(&[0.7])).abs() < 1e-13);
    }

    #[test]
    fn screening_keeps_the_prior_where_the_elites_look_like_it() {
        // 400 equally weighted elites: coordinate 0 shifted by 1 (40
        // standard errors), coordinate 1 the prior's quantiles (mean 0,
        // variance ≈ 1), coordinate 2 squeezed to variance 0.25.
        let n = 400;
        let pts: Vec<Vec<f64>> = (0..n)
            .map(|k| {
                let x = normal::quantile((k as f64 + 0.5) / n as f64);
                vec![1.0 + x, x, 0.5 * x]
            })
            .collect();
        let elite: Vec<&[f64]> = pts.iter().map(|p| p.as_slice()).collect();
        let q = Density::initial(&Family::Diagonal, 3);
        let Density::Gaussian { mean, std } =
            q.update(&Family::Diagonal, true, &elite, &vec![0.0; n], &mut rng())
        else {
            panic!("a Gaussian stays Gaussian")
        };
        assert!((mean[0] - 1.0).abs() < 1e-9, "{mean:?}");
        assert_eq!((mean[1], std[1]), (0.0, 1.0), "the prior, not the fit");
        assert!(
            mean[2].abs() < 1e-9 && (std[2] - 0.5).abs() < 0.01,
            "{std:?}"
        );
        // Mean shift: coordinate 2's variance is not a reason to move it.
        let q = Density::initial(&Family::MeanShift, 3);
        let Density::Gaussian { mean, std } =
            q.update(&Family::MeanShift, true, &elite, &vec![0.0; n], &mut rng())
        else {
            panic!("a Gaussian stays Gaussian")
        };
        assert_eq!((mean[1..].to_vec(), std), (vec![0.0, 0.0], vec![1.0; 3]));
    }

    #[test]
    fn a_coordinate_once_moved_follows_the_fit() {
        // Two elites, too few to tell anything from the prior: coordinate 0
        // (moved before) takes their mean, coordinate 1 (at the prior)
        // stays there.
        let q = Density::Gaussian {
            mean: vec![1.0, 0.0],
            std: vec![0.5, 1.0],
        };
        let (a, b) = ([0.4, 1.0], [0.6, -1.0]);
        let Density::Gaussian { mean, std } =
            q.update(&Family::Diagonal, true, &[&a, &b], &[0.0, 0.0], &mut rng())
        else {
            panic!("a Gaussian stays Gaussian")
        };
        assert!((mean[0] - 0.5).abs() < 1e-12 && (std[0] - 0.1).abs() < 1e-12);
        assert_eq!((mean[1], std[1]), (0.0, 1.0));
    }

    #[test]
    fn the_final_density_doubles_narrowed_coordinates_up_to_the_prior() {
        let q = Density::Gaussian {
            mean: vec![1.0, 0.0, -0.7],
            std: vec![0.3, 1.0, 0.6],
        };
        let Density::Gaussian { mean, std } = q.widened_for_final(&Family::Diagonal) else {
            panic!("a Gaussian stays Gaussian")
        };
        assert_eq!((mean, std), (vec![1.0, 0.0, -0.7], vec![0.6, 1.0, 1.0]));
        assert_eq!(q.widened_for_final(&Family::MeanShift), q);
    }

    #[test]
    fn gaussian_update_is_the_weighted_mean() {
        let q = Density::initial(&Family::Diagonal, 1);
        let (a, b) = ([1.0], [3.0]);
        let next = q.update(
            &Family::Diagonal,
            false,
            &[&a, &b],
            &[0.0, 3f64.ln()],
            &mut rng(),
        );
        let Density::Gaussian { mean, std } = next else {
            panic!("a Gaussian stays Gaussian")
        };
        assert!((mean[0] - 2.5).abs() < 1e-12);
        // Weighted variance (1·1.5² + 3·0.5²)/4 = 0.75.
        assert!((std[0] - 0.75f64.sqrt()).abs() < 1e-12);
    }
}
