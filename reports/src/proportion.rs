//! Proportions (success rates, barrier-violation rates) with confidence
//! intervals.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, Normal};

use crate::binomial;
use crate::StatsError;

/// The largest trial count accepted: 2^53, below which every count is exact
/// in an `f64`.
pub const MAX_TRIALS: u64 = 1 << 53;

/// How a confidence interval for a proportion is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IntervalMethod {
    /// Wilson score interval (Wilson 1927): inverts the normal score test.
    /// Close to nominal coverage on average; the default for summaries.
    #[default]
    Wilson,
    /// Clopper–Pearson "exact" interval (Clopper & Pearson 1934): inverts
    /// the two one-sided binomial tests, so its coverage is never below the
    /// nominal level. Wider than Wilson, most of all for small counts.
    ClopperPearson,
}

/// A proportion with its confidence interval.
///
/// `lower ≤ estimate ≤ upper`, all in `[0, 1]`. Serialises as a flat record,
/// `method` as `"wilson"` or `"clopper_pearson"`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Proportion {
    /// Number of successes (or of violations, for a barrier).
    pub successes: u64,
    /// Number of trials.
    pub trials: u64,
    /// Point estimate `successes / trials`.
    pub estimate: f64,
    /// Lower end of the interval.
    pub lower: f64,
    /// Upper end of the interval.
    pub upper: f64,
    /// Two-sided confidence level, e.g. 0.95.
    pub confidence: f64,
    /// How the interval was computed.
    pub method: IntervalMethod,
}

impl Proportion {
    /// `upper − lower`.
    pub fn width(&self) -> f64 {
        self.upper - self.lower
    }

    /// Whether `p` lies in the closed interval `[lower, upper]`.
    pub fn contains(&self, p: f64) -> bool {
        self.lower <= p && p <= self.upper
    }
}

/// Checks the arguments common to every interval; returns `α / 2`.
fn check(successes: u64, trials: u64, confidence: f64) -> Result<f64, StatsError> {
    if trials == 0 {
        return Err(StatsError::ZeroTrials);
    }
    if trials > MAX_TRIALS {
        return Err(StatsError::TooManyTrials { trials });
    }
    if successes > trials {
        return Err(StatsError::SuccessesExceedTrials { successes, trials });
    }
    // `!(a < x && x < b)` also rejects NaN.
    if !(0.0 < confidence && confidence < 1.0) {
        return Err(StatsError::ConfidenceOutOfRange { confidence });
    }
    Ok((1.0 - confidence) / 2.0)
}

/// The two-sided normal critical value `z = Φ⁻¹(1 − α/2)`, taken from the
/// lower tail (`−Φ⁻¹(α/2)`) so that small `α` keeps its precision.
fn z_value(half_alpha: f64) -> f64 {
    -Normal::standard().inverse_cdf(half_alpha)
}

/// Wilson score interval for `successes` out of `trials` at the two-sided
/// level `confidence` (e.g. 0.95).
///
/// The bounds are the two roots of `(p̂ − p)² = z² p (1 − p) / n` with
/// `z = Φ⁻¹(1 − α/2)`, `α = 1 − confidence`. Each is computed without
/// cancellation (the smaller root of the quadratic from the product of the
/// roots, and the side with fewer counts first), so the relative precision
/// holds for any `n ≤ 2^53`. For 0 successes the interval is
/// `[0, z² / (n + z²)]`, for `n` successes `[n / (n + z²), 1]`.
///
/// # Errors
///
/// [`StatsError::ZeroTrials`], [`StatsError::TooManyTrials`],
/// [`StatsError::SuccessesExceedTrials`], [`StatsError::ConfidenceOutOfRange`].
pub fn wilson(successes: u64, trials: u64, confidence: f64) -> Result<Proportion, StatsError> {
    let half_alpha = check(successes, trials, confidence)?;
    let z = z_value(half_alpha);
    let z2 = z * z;
    let n = trials as f64;
    let k = successes as f64;
    let f = (trials - successes) as f64;

    // Larger and smaller root for `j` counts on the small side.
    let root_plus = |j: f64| -> f64 {
        let other = n - j;
        (2.0 * j + z2 + z * (z2 + 4.0 * j * (other / n)).sqrt()) / (2.0 * (n + z2))
    };
    let root_minus = |j: f64| -> f64 {
        if j == 0.0 {
            0.0
        } else {
            // p₋ · p₊ = j² / (n (n + z²))
            (j / n) * (j / (n + z2)) / root_plus(j)
        }
    };

    let (lower, upper) = if k <= f {
        (root_minus(k), root_plus(k))
    } else {
        (1.0 - root_plus(f), 1.0 - root_minus(f))
    };
    Ok(finish(
        successes,
        trials,
        confidence,
        IntervalMethod::Wilson,
        lower,
        upper,
    ))
}

/// Clopper–Pearson ("exact") interval for `successes` out of `trials` at
/// the two-sided level `confidence`.
///
/// With `α = 1 − confidence`, `k` successes and `n` trials, the lower bound
/// is the `p` with `P(X ≥ k) = α/2` and the upper the `p` with
/// `P(X ≤ k) = α/2`, `X ~ Binomial(n, p)` — equivalently the beta quantiles
/// `B(α/2; k, n − k + 1)` and `B(1 − α/2; k + 1, n − k)`. The lower bound is
/// exactly 0 when `k = 0` and the upper exactly 1 when `k = n`; for `k = 0`
/// the upper bound is `1 − (α/2)^(1/n)` and for `k = n` the lower
/// `(α/2)^(1/n)`.
///
/// The bounds are found by bisection on the binomial tail itself (Loader's
/// saddle-point point masses), not by a general incomplete-beta inverse, to
/// keep ~12 significant digits up to `n = 2^53`; ties are broken outward, so
/// the interval is never narrower than the exact one by more than that.
/// Cost: about 62 tail evaluations of O(√(n p (1 − p))) terms each
/// (milliseconds at `n = 10^7`).
///
/// # Errors
///
/// [`StatsError::ZeroTrials`], [`StatsError::TooManyTrials`],
/// [`StatsError::SuccessesExceedTrials`], [`StatsError::ConfidenceOutOfRange`].
pub fn clopper_pearson(
    successes: u64,
    trials: u64,
    confidence: f64,
) -> Result<Proportion, StatsError> {
    let half_alpha = check(successes, trials, confidence)?;
    let n = trials as f64;
    let k = successes as f64;
    let lower = if successes == 0 {
        0.0
    } else {
        binomial::exact_lower(k, n, half_alpha)
    };
    let upper = if successes == trials {
        1.0
    } else {
        binomial::exact_upper(k, n, half_alpha)
    };
    Ok(finish(
        successes,
        trials,
        confidence,
        IntervalMethod::ClopperPearson,
        lower,
        upper,
    ))
}

/// The interval of the given `method`: [`wilson`] or [`clopper_pearson`].
///
/// # Errors
///
/// As the method's function.
pub fn proportion(
    successes: u64,
    trials: u64,
    confidence: f64,
    method: IntervalMethod,
) -> Result<Proportion, StatsError> {
    match method {
        IntervalMethod::Wilson => wilson(successes, trials, confidence),
        IntervalMethod::ClopperPearson => clopper_pearson(successes, trials, confidence),
    }
}

fn finish(
    successes: u64,
    trials: u64,
    confidence: f64,
    method: IntervalMethod,
    lower: f64,
    upper: f64,
) -> Proportion {
    let estimate = successes as f64 / trials as f64;
    // Both methods contain p̂ mathematically; the clamps only absorb a last-
    // place rounding and pin the ends to [0, 1].
    let lower = lower.clamp(0.0, estimate);
    let upper = upper.clamp(estimate, 1.0);
    Proportion {
        successes,
        trials,
        estimate,
        lower,
        upper,
        confidence,
        method,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn z_at_95_percent() {
        // Φ⁻¹(0.975) = 1.959963984540054 (standard tables; Python
        // statistics.NormalDist().inv_cdf(0.975) gives the same digits).
        assert!((z_value(0.025) - 1.959_963_984_540_054).abs() < 1e-14);
    }

    #[test]
    fn errors_name_the_problem() {
        assert_eq!(wilson(0, 0, 0.95), Err(StatsError::ZeroTrials));
        assert_eq!(
            clopper_pearson(5, 4, 0.95),
            Err(StatsError::SuccessesExceedTrials {
                successes: 5,
                trials: 4
            })
        );
        for c in [0.0, 1.0, -0.5, 1.5, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                wilson(1, 2, c),
                Err(StatsError::ConfidenceOutOfRange { .. })
            ));
            assert!(matches!(
                clopper_pearson(1, 2, c),
                Err(StatsError::ConfidenceOutOfRange { .. })
            ));
        }
        assert_eq!(
            wilson(0, MAX_TRIALS + 1, 0.95),
            Err(StatsError::TooManyTrials {
                trials: MAX_TRIALS + 1
            })
        );
        let msg = StatsError::SuccessesExceedTrials {
            successes: 5,
            trials: 4,
        }
        .to_string();
        assert!(
            msg.contains('5') && msg.contains('4') && msg.contains("0..=trials"),
            "{msg}"
        );
        let msg = StatsError::ConfidenceOutOfRange { confidence: 95.0 }.to_string();
        assert!(msg.contains("95") && msg.contains("(0, 1)"), "{msg}");
    }

    #[test]
    fn method_serialises_snake_case() {
        assert_eq!(
            serde_json::to_string(&IntervalMethod::ClopperPearson).unwrap(),
            "\"clopper_pearson\""
        );
        assert_eq!(
            serde_json::to_string(&IntervalMethod::Wilson).unwrap(),
            "\"wilson\""
        );
        let p = proportion(3, 1000, 0.95, IntervalMethod::ClopperPearson).unwrap();
        let json = serde_json::to_string(&p).unwrap();
        let back: Proportion = serde_json::from_str(&json).unwrap();
        assert_eq!(back, p);
    }
}
