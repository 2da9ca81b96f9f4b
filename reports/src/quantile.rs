//! Sample quantiles and metric summaries.

use serde::{Deserialize, Serialize};

use crate::StatsError;

/// Quantiles of `values` at the probabilities `probs`, by the **linear**
/// definition: Hyndman & Fan (1996) type 7, which is numpy's default
/// (`np.quantile(x, q)`, `method="linear"`), polars'
/// `quantile(q, interpolation="linear")`, R's default `quantile(x, q)` and
/// Excel's `PERCENTILE.INC`.
///
/// With the `m` non-NaN values sorted, `x₀ ≤ … ≤ x_{m−1}`, and
/// `h = (m − 1) q`, `j = ⌊h⌋`, `g = h − j`:
///
/// ```text
/// Q(q) = x_j + g (x_{j+1} − x_j)        (x_m := x_{m−1})
/// ```
///
/// so `Q(0)` is the minimum, `Q(1)` the maximum and `Q(0.5)` the usual
/// median. The interpolation is evaluated as numpy evaluates it
/// (`x_{j+1} − (1 − g)(x_{j+1} − x_j)` when `g ≥ ½`), so results agree with
/// numpy to the last bit for finite values. With infinities the limit is
/// taken where numpy's arithmetic gives NaN: equal neighbours return their
/// value, a finite and an infinite neighbour (with `g > 0` towards the
/// infinite one) give the infinity, and only interpolating between −∞ and
/// +∞ gives NaN.
///
/// NaN values are excluded (their number is reported by [`summarize`]);
/// ±∞ are ordinary values. The result has one entry per probability, in the
/// order given.
///
/// # Errors
///
/// [`StatsError::ProbabilityOutOfRange`] if a probability is outside
/// `[0, 1]` or NaN; [`StatsError::EmptySample`] if `values` has no non-NaN
/// value.
pub fn quantiles(values: &[f64], probs: &[f64]) -> Result<Vec<f64>, StatsError> {
    check_probs(probs)?;
    let (sorted, nan_count) = sorted_non_nan(values);
    if sorted.is_empty() {
        return Err(StatsError::EmptySample { nan_count });
    }
    Ok(probs.iter().map(|&q| quantile_sorted(&sorted, q)).collect())
}

fn check_probs(probs: &[f64]) -> Result<(), StatsError> {
    match probs.iter().position(|q| !(0.0..=1.0).contains(q)) {
        Some(index) => Err(StatsError::ProbabilityOutOfRange {
            index,
            probability: probs[index],
        }),
        None => Ok(()),
    }
}

/// The non-NaN values in ascending order, and how many NaNs were dropped.
fn sorted_non_nan(values: &[f64]) -> (Vec<f64>, usize) {
    let mut sorted: Vec<f64> = values.iter().copied().filter(|v| !v.is_nan()).collect();
    let nan_count = values.len() - sorted.len();
    sorted.sort_unstable_by(f64::total_cmp);
    (sorted, nan_count)
}

/// Type 7 quantile of a non-empty ascending slice; `q` in `[0, 1]`.
fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    let last = sorted.len() - 1;
    let h = last as f64 * q;
    let j = (h.floor() as usize).min(last);
    let g = h - j as f64;
    let a = sorted[j];
    let b = sorted[(j + 1).min(last)];
    if g == 0.0 || a == b {
        return a;
    }
    if a.is_infinite() || b.is_infinite() {
        // −∞ … +∞ has no interpolant; otherwise the infinite end wins.
        return if a == f64::NEG_INFINITY && b == f64::INFINITY {
            f64::NAN
        } else if b.is_infinite() {
            b
        } else {
            a
        };
    }
    let diff = b - a;
    if diff.is_infinite() {
        // Finite ends more than f64::MAX apart.
        return a * (1.0 - g) + b * g;
    }
    if g >= 0.5 {
        b - diff * (1.0 - g)
    } else {
        a + diff * g
    }
}

/// Distribution summary of one metric over a campaign: count, NaN count,
/// min, p50, p90, p99, max and mean.
///
/// Quantiles are type 7 (see [`quantiles`]); NaN values are excluded from
/// every statistic and counted in `nan_count`. The statistics are `None`
/// exactly when `count` is 0 (serialised as `null`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Number of non-NaN values.
    pub count: usize,
    /// Number of NaN values excluded.
    pub nan_count: usize,
    /// Smallest value.
    pub min: Option<f64>,
    /// Median (type 7 quantile at 0.5).
    pub p50: Option<f64>,
    /// 90th percentile (type 7 quantile at 0.9).
    pub p90: Option<f64>,
    /// 99th percentile (type 7 quantile at 0.99).
    pub p99: Option<f64>,
    /// Largest value.
    pub max: Option<f64>,
    /// Arithmetic mean: by compensated (Neumaier) summation in
    /// [`summarize`]; polars' float sum divided by `count` in
    /// [`campaign_stats`](crate::campaign_stats).
    pub mean: Option<f64>,
}

/// Summarises `values`: see [`Summary`]. Never fails: an empty or all-NaN
/// sample gives `count = 0` and `None` statistics.
pub fn summarize(values: &[f64]) -> Summary {
    let (sorted, nan_count) = sorted_non_nan(values);
    let count = sorted.len();
    if count == 0 {
        return Summary {
            count,
            nan_count,
            min: None,
            p50: None,
            p90: None,
            p99: None,
            max: None,
            mean: None,
        };
    }
    let q = |p| Some(quantile_sorted(&sorted, p));
    Summary {
        count,
        nan_count,
        min: Some(sorted[0]),
        p50: q(0.5),
        p90: q(0.9),
        p99: q(0.99),
        max: Some(sorted[count - 1]),
        mean: Some(mean(&sorted)),
    }
}

/// Mean by Neumaier summation; divides first if the plain sum overflows.
fn mean(values: &[f64]) -> f64 {
    let n = values.len() as f64;
    let m = neumaier(values.iter().copied()) / n;
    if m.is_finite() || values.iter().any(|v| v.is_infinite()) {
        m
    } else {
        neumaier(values.iter().map(|v| v / n))
    }
}

fn neumaier(values: impl Iterator<Item = f64>) -> f64 {
    let mut sum = 0.0_f64;
    let mut c = 0.0_f64;
    for v in values {
        let t = sum + v;
        if sum.abs() >= v.abs() {
            c += (sum - t) + v;
        } else {
            c += (v - t) + sum;
        }
        sum = t;
    }
    sum + c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_probabilities_and_empty_samples() {
        assert_eq!(
            quantiles(&[1.0], &[0.5, 1.5]),
            Err(StatsError::ProbabilityOutOfRange {
                index: 1,
                probability: 1.5
            })
        );
        assert!(matches!(
            quantiles(&[1.0], &[f64::NAN]),
            Err(StatsError::ProbabilityOutOfRange { index: 0, .. })
        ));
        assert!(quantiles(&[1.0], &[-0.0]).is_ok());
        assert_eq!(
            quantiles(&[], &[0.5]),
            Err(StatsError::EmptySample { nan_count: 0 })
        );
        assert_eq!(
            quantiles(&[f64::NAN, f64::NAN], &[0.5]),
            Err(StatsError::EmptySample { nan_count: 2 })
        );
        let msg = StatsError::ProbabilityOutOfRange {
            index: 1,
            probability: 99.0,
        }
        .to_string();
        assert!(msg.contains("99") && msg.contains("[0, 1]"), "{msg}");
        assert_eq!(quantiles(&[1.0, 2.0], &[]), Ok(vec![]));
    }

    #[test]
    fn single_value_and_infinities() {
        assert_eq!(quantiles(&[7.0], &[0.0, 0.3, 1.0]).unwrap(), vec![7.0; 3]);
        let v = [f64::NEG_INFINITY, 0.0, 1.0, f64::INFINITY];
        let q = quantiles(&v, &[0.0, 0.5, 1.0]).unwrap();
        assert_eq!(q, vec![f64::NEG_INFINITY, 0.5, f64::INFINITY]);
        // Between 1 and +∞ at g = 0.5.
        assert_eq!(quantiles(&v, &[5.0 / 6.0]).unwrap()[0], f64::INFINITY);
        assert_eq!(
            quantiles(&[f64::INFINITY; 3], &[0.5]).unwrap()[0],
            f64::INFINITY
        );
        assert!(quantiles(&[f64::NEG_INFINITY, f64::INFINITY], &[0.5]).unwrap()[0].is_nan());
        assert_eq!(
            quantiles(&[f64::NEG_INFINITY, 0.0], &[0.9]).unwrap()[0],
            f64::NEG_INFINITY
        );
        assert_eq!(quantiles(&[-f64::MAX, f64::MAX], &[0.5]).unwrap()[0], 0.0);
    }

    #[test]
    fn mean_survives_overflow_and_cancellation() {
        assert_eq!(mean(&[f64::MAX, f64::MAX]), f64::MAX);
        // Naive summation gives 0 here; Neumaier keeps the 1.
        assert_eq!(mean(&[1e100, 1.0, -1e100, 1.0]), 0.5);
        let empty = summarize(&[]);
        assert_eq!((empty.count, empty.nan_count, empty.p50), (0, 0, None));
        let json = serde_json::to_string(&summarize(&[f64::NAN])).unwrap();
        assert!(
            json.contains("\"nan_count\":1") && json.contains("\"p50\":null"),
            "{json}"
        );
    }
}
