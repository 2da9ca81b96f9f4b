//! Distributions of dispersed parameters, sampled by inverse CDF from one
//! coordinate of the run's unit-cube point (so Latin hypercube and Sobol
//! plans stratify them).

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, Normal};

use crate::config_error::{finite, positive, ConfigError};

/// How a parameter varies from run to run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "dist", rename_all = "snake_case", deny_unknown_fields)]
pub enum Distribution {
    /// Always `value`.
    Fixed {
        /// The value.
        value: f64,
    },
    /// Uniform on [low, high].
    Uniform {
        /// Lower end.
        low: f64,
        /// Upper end (≥ low).
        high: f64,
    },
    /// Normal(mean, std) truncated to [low, high].
    TruncatedNormal {
        /// Mean of the untruncated normal.
        mean: f64,
        /// Standard deviation of the untruncated normal (> 0).
        std: f64,
        /// Lower truncation.
        low: f64,
        /// Upper truncation (> low).
        high: f64,
    },
    /// One of `values`, equally likely, or in proportion to `weights`.
    Choice {
        /// The values.
        values: Vec<f64>,
        /// Optional weights, one per value, ≥ 0, not all zero.
        #[serde(default)]
        weights: Vec<f64>,
    },
    /// An integer in low..=high, equally likely.
    IntRange {
        /// Smallest value.
        low: i64,
        /// Largest value (≥ low).
        high: i64,
    },
}

impl Distribution {
    /// True if sampling needs a coordinate of the unit point (anything but `Fixed`).
    pub fn is_random(&self) -> bool {
        !matches!(self, Self::Fixed { .. })
    }

    /// Checks the parameters; `allowed` further restricts the values the
    /// distribution may produce (e.g. scales must be > 0), named in errors.
    pub fn validate(&self, field: &str, allowed: Range) -> Result<(), ConfigError> {
        let (lo, hi) = match self {
            Self::Fixed { value } => {
                finite(field, *value)?;
                (*value, *value)
            }
            Self::Uniform { low, high } => {
                finite(&format!("{field}.low"), *low)?;
                finite(&format!("{field}.high"), *high)?;
                if high < low {
                    return Err(ConfigError::new(
                        field,
                        format!("inverted range: low {low} > high {high}"),
                    ));
                }
                (*low, *high)
            }
            Self::TruncatedNormal {
                mean,
                std,
                low,
                high,
            } => {
                finite(&format!("{field}.mean"), *mean)?;
                positive(&format!("{field}.std"), *std)?;
                finite(&format!("{field}.low"), *low)?;
                finite(&format!("{field}.high"), *high)?;
                if high <= low {
                    return Err(ConfigError::new(
                        field,
                        format!("inverted range: low {low} >= high {high}"),
                    ));
                }
                (*low, *high)
            }
            Self::Choice { values, weights } => {
                if values.is_empty() {
                    return Err(ConfigError::new(
                        format!("{field}.values"),
                        "needs at least one value",
                    ));
                }
                for (k, v) in values.iter().enumerate() {
                    finite(&format!("{field}.values[{k}]"), *v)?;
                }
                if !weights.is_empty() {
                    if weights.len() != values.len() {
                        return Err(ConfigError::new(
                            format!("{field}.weights"),
                            format!(
                                "needs one weight per value ({}), got {}",
                                values.len(),
                                weights.len()
                            ),
                        ));
                    }
                    if weights.iter().any(|w| !(w.is_finite() && *w >= 0.0))
                        || weights.iter().sum::<f64>() <= 0.0
                    {
                        return Err(ConfigError::new(
                            format!("{field}.weights"),
                            "must be finite, >= 0 and not all zero",
                        ));
                    }
                }
                let lo = values.iter().cloned().fold(f64::INFINITY, f64::min);
                let hi = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                (lo, hi)
            }
            Self::IntRange { low, high } => {
                if high < low {
                    return Err(ConfigError::new(
                        field,
                        format!("inverted range: low {low} > high {high}"),
                    ));
                }
                (*low as f64, *high as f64)
            }
        };
        allowed.check(field, lo, hi)
    }

    /// The value at unit coordinate `u` ∈ [0, 1) (ignored by `Fixed`).
    pub fn sample(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0 - f64::EPSILON);
        match self {
            Self::Fixed { value } => *value,
            Self::Uniform { low, high } => low + (high - low) * u,
            Self::TruncatedNormal {
                mean,
                std,
                low,
                high,
            } => {
                // Inverse CDF of the truncation: Φ⁻¹(Φ(a) + u (Φ(b) − Φ(a))).
                let n = Normal::new(*mean, *std).expect("validated: std > 0");
                let (ca, cb) = (n.cdf(*low), n.cdf(*high));
                n.inverse_cdf(ca + u * (cb - ca)).clamp(*low, *high)
            }
            Self::Choice { values, weights } => {
                if weights.is_empty() {
                    values[((u * values.len() as f64) as usize).min(values.len() - 1)]
                } else {
                    let total: f64 = weights.iter().sum();
                    let mut acc = 0.0;
                    for (v, w) in values.iter().zip(weights) {
                        acc += w / total;
                        if u < acc {
                            return *v;
                        }
                    }
                    *values.last().expect("validated: not empty")
                }
            }
            Self::IntRange { low, high } => {
                let n = (high - low + 1) as f64;
                (*low as f64 + (u * n).floor()).min(*high as f64)
            }
        }
    }
}

/// The values a dispersed parameter may take.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Smallest allowed.
    pub min: f64,
    /// Largest allowed.
    pub max: f64,
    /// Whether `min` itself is allowed.
    pub min_inclusive: bool,
}

impl Range {
    /// Any finite value.
    pub const ANY: Self = Self {
        min: f64::NEG_INFINITY,
        max: f64::INFINITY,
        min_inclusive: true,
    };
    /// > 0 (scale factors).
    pub const POSITIVE: Self = Self {
        min: 0.0,
        max: f64::INFINITY,
        min_inclusive: false,
    };
    /// ≥ 0 (speeds, amplitudes of magnitudes, times).
    pub const NON_NEGATIVE: Self = Self {
        min: 0.0,
        max: f64::INFINITY,
        min_inclusive: true,
    };
    /// [0, 1] (effectiveness).
    pub const UNIT: Self = Self {
        min: 0.0,
        max: 1.0,
        min_inclusive: true,
    };

    fn check(&self, field: &str, lo: f64, hi: f64) -> Result<(), ConfigError> {
        let below = if self.min_inclusive {
            lo < self.min
        } else {
            lo <= self.min
        };
        if below || hi > self.max {
            let lower = if self.min_inclusive { "[" } else { "(" };
            return Err(ConfigError::new(
                field,
                format!(
                    "may produce values in [{lo}, {hi}]; allowed is {lower}{}, {}]",
                    self.min, self.max
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_cdfs_by_hand() {
        let u = Distribution::Uniform {
            low: 0.8,
            high: 1.2,
        };
        assert!((u.sample(0.25) - 0.9).abs() < 1e-15);
        let c = Distribution::Choice {
            values: vec![1.0, 2.0, 3.0],
            weights: vec![],
        };
        assert_eq!(
            [c.sample(0.1), c.sample(0.4), c.sample(0.99)],
            [1.0, 2.0, 3.0]
        );
        let w = Distribution::Choice {
            values: vec![1.0, 2.0],
            weights: vec![3.0, 1.0],
        };
        assert_eq!([w.sample(0.74), w.sample(0.76)], [1.0, 2.0]);
        let i = Distribution::IntRange { low: 0, high: 2 };
        assert_eq!(
            [i.sample(0.0), i.sample(0.34), i.sample(0.999)],
            [0.0, 1.0, 2.0]
        );
        // Symmetric truncation: the median of N(1, 0.1) on [0.8, 1.2] is 1; the
        // quartile is Φ⁻¹(Φ(−2) + 0.25(Φ(2) − Φ(−2))) = Φ⁻¹(0.261375) = −0.639112
        // std (Python's statistics.NormalDist), i.e. 0.9360888.
        let t = Distribution::TruncatedNormal {
            mean: 1.0,
            std: 0.1,
            low: 0.8,
            high: 1.2,
        };
        assert!((t.sample(0.5) - 1.0).abs() < 1e-12);
        assert!(
            (t.sample(0.25) - 0.936_088_808_9).abs() < 1e-9,
            "{}",
            t.sample(0.25)
        );
    }

    #[test]
    fn validation_names_the_field_and_the_allowed_range() {
        let e = Distribution::Uniform {
            low: 1.2,
            high: 0.8,
        }
        .validate("mass_scale", Range::POSITIVE)
        .unwrap_err();
        assert_eq!(e.field, "mass_scale");
        assert!(e.message.contains("inverted"), "{e}");
        let e = Distribution::Uniform {
            low: -0.1,
            high: 1.2,
        }
        .validate("mass_scale", Range::POSITIVE)
        .unwrap_err();
        assert!(e.message.contains("allowed is (0"), "{e}");
        let e = Distribution::Fixed { value: -1.0 }
            .validate("noise_scale", Range::NON_NEGATIVE)
            .unwrap_err();
        assert_eq!(e.field, "noise_scale");
        let e = Distribution::Choice {
            values: vec![],
            weights: vec![],
        }
        .validate("x", Range::ANY)
        .unwrap_err();
        assert_eq!(e.field, "x.values");
    }

    #[test]
    fn reads_from_toml() {
        #[derive(Deserialize)]
        struct W {
            d: Distribution,
        }
        let w: W = toml::from_str("d = { dist = \"uniform\", low = 0.8, high = 1.2 }").unwrap();
        assert_eq!(
            w.d,
            Distribution::Uniform {
                low: 0.8,
                high: 1.2
            }
        );
        assert!(toml::from_str::<W>("d = { dist = \"uniform\", low = 0.8, hi = 1.2 }").is_err());
    }
}
