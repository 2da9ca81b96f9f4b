//! The one error type of the crate.

use thiserror::Error;

/// What is wrong with the arguments of a statistic, and what is allowed.
///
/// Every message names the offending value and the accepted range, so that it
/// can be shown to a user as it is (e.g. by `gauntlet campaign summary`).
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum StatsError {
    /// A proportion was asked for with `trials == 0`.
    #[error("trials is 0: a proportion needs at least 1 trial (successes ≤ trials, trials ≥ 1)")]
    ZeroTrials,

    /// A proportion was asked for with more trials than an `f64` counts
    /// exactly.
    #[error("trials ({trials}) exceed 2^53 = 9007199254740992, the largest count exact in f64: trials must be in 1..=2^53")]
    TooManyTrials {
        /// The number of trials given.
        trials: u64,
    },

    /// A proportion was asked for with more successes than trials.
    #[error("successes ({successes}) exceed trials ({trials}): successes must be in 0..=trials")]
    SuccessesExceedTrials {
        /// The number of successes given.
        successes: u64,
        /// The number of trials given.
        trials: u64,
    },

    /// The confidence level is not strictly between 0 and 1 (or is NaN).
    #[error(
        "confidence {confidence} is outside (0, 1): give a level strictly between 0 and 1, e.g. 0.95 for 95 %"
    )]
    ConfidenceOutOfRange {
        /// The confidence level given.
        confidence: f64,
    },

    /// A quantile probability is outside `[0, 1]` (or is NaN).
    #[error(
        "probability #{index} is {probability}, outside [0, 1]: quantile probabilities must be in [0, 1], e.g. 0.5 for the median, 0.99 for p99"
    )]
    ProbabilityOutOfRange {
        /// Position of the offending probability in the slice given.
        index: usize,
        /// The probability given.
        probability: f64,
    },

    /// Quantiles were asked of a sample with no non-NaN value.
    #[error(
        "the sample is empty ({nan_count} NaN value(s) excluded): quantiles need at least one non-NaN value"
    )]
    EmptySample {
        /// How many NaN values were excluded (0 when the slice itself was empty).
        nan_count: usize,
    },
}
