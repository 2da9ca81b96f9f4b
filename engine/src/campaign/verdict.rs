//! A run's verdict against the campaign's success criteria (issue 13): which
//! criterion failed, as data; its `Display` is the `failure_reason` column.

use std::fmt;

use crate::control::report::FlightOutcome;

/// Whether a run met the success criteria, and if not, the first one missed.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Every criterion held.
    Success,
    /// This criterion was the first missed (criteria are checked in the
    /// order: completed, barriers h1…h4, RRMSE(p), cross-track, MAE(z)).
    Failure(Failed),
}

/// The criterion a run missed, with the values that missed it.
#[derive(Debug, Clone, PartialEq)]
pub enum Failed {
    /// The flight had to complete and ended otherwise.
    NotCompleted {
        /// How it ended.
        outcome: FlightOutcome,
        /// The flight's own explanation (may be empty).
        detail: String,
    },
    /// A barrier's minimum went below −tolerance.
    Barrier {
        /// Which barrier, 1..=4 (h1…h4).
        barrier: u8,
        /// Its minimum over the flight (m², m, m/s, m/s for h1…h4).
        min: f64,
        /// The tolerance (≥ 0).
        tolerance: f64,
    },
    /// A metric exceeded its limit (or was NaN).
    Limit {
        /// Which metric.
        metric: Metric,
        /// Its value.
        value: f64,
        /// The limit.
        limit: f64,
    },
}

/// A metric with a success limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// RRMSE(p) \[%\] (`success.max_rrmse_pos_pct`).
    RrmsePosPct,
    /// Largest cross-track error \[m\] (`success.max_cross_track_m`).
    MaxCrossTrackM,
    /// MAE(z) \[m\] (`success.max_mae_z_m`).
    MaeZM,
}

impl Metric {
    /// Its column name in the run table.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::RrmsePosPct => "rrmse_pos_pct",
            Self::MaxCrossTrackM => "max_cross_track_m",
            Self::MaeZM => "mae_z_m",
        }
    }
}

impl Verdict {
    /// True for [`Verdict::Success`].
    pub fn is_success(&self) -> bool {
        matches!(self, Self::Success)
    }

    /// The criterion missed, if any.
    pub fn failure(&self) -> Option<&Failed> {
        match self {
            Self::Success => None,
            Self::Failure(f) => Some(f),
        }
    }

    /// The `failure_reason` column: None on success, else the failure's `Display`.
    pub fn reason(&self) -> Option<String> {
        self.failure().map(Failed::to_string)
    }
}

/// The `failure_reason` strings (stored in Parquet: keep them byte-identical):
/// `crashed (detail)`, `h4_min -0.2000 < -0.05`, `rrmse_pos_pct 1.2346 > 1`.
impl fmt::Display for Failed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotCompleted { outcome, detail } => write!(f, "{} ({detail})", outcome.as_str()),
            Self::Barrier {
                barrier,
                min,
                tolerance,
            } => write!(f, "h{barrier}_min {min:.4} < -{tolerance}"),
            Self::Limit {
                metric,
                value,
                limit,
            } => write!(f, "{} {value:.4} > {limit}", metric.as_str()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reasons_read_as_before() {
        let r = |f: Failed| Verdict::Failure(f).reason().unwrap();
        assert_eq!(
            r(Failed::NotCompleted {
                outcome: FlightOutcome::LeftEnvelope,
                detail: "tilt 61 deg".into()
            }),
            "left_envelope (tilt 61 deg)"
        );
        assert_eq!(
            r(Failed::NotCompleted {
                outcome: FlightOutcome::Crashed,
                detail: String::new()
            }),
            "crashed ()"
        );
        assert_eq!(
            r(Failed::Barrier {
                barrier: 4,
                min: -0.2,
                tolerance: 0.05
            }),
            "h4_min -0.2000 < -0.05"
        );
        assert_eq!(
            r(Failed::Barrier {
                barrier: 1,
                min: -2.46913,
                tolerance: 0.0
            }),
            "h1_min -2.4691 < -0"
        );
        assert_eq!(
            r(Failed::Limit {
                metric: Metric::RrmsePosPct,
                value: 1.23456,
                limit: 1.0
            }),
            "rrmse_pos_pct 1.2346 > 1"
        );
        assert_eq!(
            r(Failed::Limit {
                metric: Metric::MaeZM,
                value: f64::NAN,
                limit: 0.5
            }),
            "mae_z_m NaN > 0.5"
        );
        assert_eq!(
            r(Failed::Limit {
                metric: Metric::MaxCrossTrackM,
                value: 12.0,
                limit: 10.0
            }),
            "max_cross_track_m 12.0000 > 10"
        );
        assert!(Verdict::Success.is_success());
        assert_eq!(Verdict::Success.reason(), None);
    }
}
