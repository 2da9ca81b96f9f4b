//! The regression gate: which rates and metrics a comparison tests, the
//! direction in which each is worse, and the margin beyond which a
//! significant worsening is a regression (`campaigns/gates/nightly.toml` is
//! the default and documents the format).

use std::collections::BTreeMap;

use gauntlet_engine::campaign::schema::{self, ColumnType, Group, BARRIERS};
use serde::{Deserialize, Serialize};

use super::CompareError;

/// The default gate, `campaigns/gates/nightly.toml`, compiled in so that
/// `gauntlet compare` without `--gate` gates on exactly the documented file.
pub const DEFAULT_GATE_TOML: &str = include_str!("../../../campaigns/gates/nightly.toml");

/// The rate tests' names: the failure rate and the four barrier-violation
/// rates, in report order.
pub const RATES: [&str; 5] = [
    "success",
    "h1_violation",
    "h2_violation",
    "h3_violation",
    "h4_violation",
];

/// Which way a metric gets worse.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Worse {
    /// Larger values are worse (errors, effort, detection time).
    Higher,
    /// Smaller values are worse (barrier margins).
    Lower,
}

impl Worse {
    /// +1 when higher is worse, −1 when lower is worse: `sign · effect > 0`
    /// is a worsening.
    pub fn sign(self) -> f64 {
        match self {
            Self::Higher => 1.0,
            Self::Lower => -1.0,
        }
    }
}

/// A metric's margin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Margin {
    /// In the column's unit.
    Absolute(f64),
    /// A fraction of the baseline's value of the statistic tested.
    Relative(f64),
}

impl Margin {
    /// The margin in the column's unit, given the baseline's value of the
    /// statistic tested (`None` when the baseline has no value, which makes
    /// a relative margin unusable: then no effect is beyond it).
    pub fn absolute(self, baseline: Option<f64>) -> Option<f64> {
        match self {
            Self::Absolute(m) => Some(m),
            Self::Relative(r) => baseline.map(|b| r * b.abs()),
        }
    }
}

/// A gated metric.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MetricGate {
    /// Which way it gets worse.
    pub worse: Worse,
    /// How far it may worsen.
    pub margin: Margin,
}

/// A validated gate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Gate {
    /// Family-wise error rate (Holm), in (0, 1).
    pub alpha: f64,
    /// Power for the smallest detectable worsening, in (0, 1).
    pub power: f64,
    /// Rate name (see [`RATES`]) → largest allowed worsening of the rate
    /// (a difference of rates).
    pub rates: BTreeMap<String, f64>,
    /// Metric column → its direction and margin, in the run schema's column
    /// order (a TOML table has no order the parser keeps).
    pub metrics: Vec<(String, MetricGate)>,
    /// `[rare_event] failure_ratio`: the largest allowed p_candidate /
    /// p_baseline when a side is a `[rare_event]` campaign, ≥ 1. Without
    /// it, `rates.success` is used as the ratio it allows at the baseline's
    /// estimate ([`rare`](super::rare)).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure_ratio: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GateFile {
    alpha: Option<f64>,
    power: Option<f64>,
    #[serde(default)]
    rates: toml::Table,
    #[serde(default)]
    metrics: toml::Table,
    rare_event: Option<RareEventFile>,
}

/// `[rare_event]` of a gate file: the margin of a comparison by failure
/// probability, as a ratio (rare failures change by factors, and an
/// absolute margin fit for a 1 % rate allows any change at 1e-5).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RareEventFile {
    failure_ratio: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MetricFile {
    worse: Worse,
    absolute: Option<f64>,
    relative: Option<f64>,
}

impl Gate {
    /// The default gate ([`DEFAULT_GATE_TOML`]).
    pub fn default_gate() -> Self {
        Self::parse(DEFAULT_GATE_TOML).expect("the default gate is valid (tested)")
    }

    /// Parses and validates a gate file. Every error names the field and
    /// what is allowed.
    pub fn parse(text: &str) -> Result<Self, CompareError> {
        let bad = |field: &str, message: String| CompareError::Gate {
            field: field.to_string(),
            message,
        };
        let file: GateFile = toml::from_str(text).map_err(|e| bad("(file)", e.to_string()))?;
        let unit = |field: &str, v: Option<f64>, default: f64| match v {
            None => Ok(default),
            Some(v) if 0.0 < v && v < 1.0 => Ok(v),
            Some(v) => Err(bad(field, format!("{v} is not in (0, 1)"))),
        };
        let alpha = unit("alpha", file.alpha, 0.05)?;
        let power = unit("power", file.power, 0.8)?;
        let mut rates = BTreeMap::new();
        for (name, value) in &file.rates {
            let field = format!("rates.{name}");
            if !RATES.contains(&name.as_str()) {
                return Err(bad(
                    &field,
                    format!("no such rate; allowed: {}", RATES.join(", ")),
                ));
            }
            let margin = value
                .as_float()
                .or_else(|| value.as_integer().map(|i| i as f64))
                .ok_or_else(|| bad(&field, format!("must be a number in [0, 1], got {value}")))?;
            if !(0.0..=1.0).contains(&margin) {
                return Err(bad(&field, format!("{margin} is not in [0, 1]")));
            }
            rates.insert(name.clone(), margin);
        }
        let mut metrics = Vec::new();
        for (name, value) in &file.metrics {
            let field = format!("metrics.{name}");
            check_metric(name).map_err(|m| bad(&field, m))?;
            let m: MetricFile = value
                .clone()
                .try_into()
                .map_err(|e: toml::de::Error| bad(&field, e.message().to_string()))?;
            let margin = match (m.absolute, m.relative) {
                (Some(a), None) if a.is_finite() && a >= 0.0 => Margin::Absolute(a),
                (None, Some(r)) if r.is_finite() && r >= 0.0 => Margin::Relative(r),
                (Some(_), Some(_)) | (None, None) => {
                    return Err(bad(
                        &field,
                        "give exactly one of `absolute` (in the column's unit) or `relative` (a fraction of the baseline's value)".into(),
                    ))
                }
                (a, r) => {
                    let (key, v) = a.map_or(("relative", r), |a| ("absolute", Some(a)));
                    return Err(bad(
                        &format!("{field}.{key}"),
                        format!("{} is not a finite number ≥ 0", v.unwrap_or(f64::NAN)),
                    ));
                }
            };
            metrics.push((
                name.clone(),
                MetricGate {
                    worse: m.worse,
                    margin,
                },
            ));
        }
        metrics
            .sort_by_key(|(name, _)| schema::fixed_columns().position(|c| c.name == name.as_str()));
        let failure_ratio = match file.rare_event.and_then(|r| r.failure_ratio) {
            Some(r) if r.is_finite() && r >= 1.0 => Some(r),
            Some(r) => {
                return Err(bad(
                    "rare_event.failure_ratio",
                    format!("{r} is not a finite ratio ≥ 1 (p_candidate / p_baseline allowed before a worsening counts)"),
                ))
            }
            None => None,
        };
        Ok(Self {
            alpha,
            power,
            rates,
            metrics,
            failure_ratio,
        })
    }
}

/// A metric must be a numeric flight-report column of the run schema.
fn check_metric(name: &str) -> Result<(), String> {
    let numeric = |c: &schema::Column| {
        c.group == Group::Metric
            && matches!(
                c.ty,
                ColumnType::Float64 | ColumnType::UInt32 | ColumnType::UInt64
            )
    };
    match schema::column(name) {
        Some(c) if numeric(c) => Ok(()),
        found => {
            let allowed: Vec<&str> = schema::fixed_columns()
                .filter(|c| numeric(c))
                .map(|c| c.name)
                .collect();
            let what = if found.is_some() {
                "not a numeric flight-report metric"
            } else {
                "no such column"
            };
            Err(format!("{what}; allowed: {}", allowed.join(", ")))
        }
    }
}

/// The column whose positive value marks a violation of barrier `rate`
/// (`h1_violation` → `h1_violation_s`), or `None` for `success`.
pub fn violation_column(rate: &str) -> Option<&'static str> {
    BARRIERS
        .iter()
        .find(|(h, _)| rate.strip_prefix(h) == Some("_violation"))
        .map(|(_, c)| *c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_gate_is_the_issues_list() {
        let g = Gate::default_gate();
        assert_eq!((g.alpha, g.power), (0.05, 0.8));
        assert_eq!(g.rates.len(), 5);
        assert_eq!(g.rates["success"], 0.005);
        let names: Vec<&str> = g.metrics.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names,
            [
                "mae_z_m",
                "rrmse_att_pct",
                "rrmse_pos_pct",
                "control_effort_n",
                "fdd_detect_s",
                "h1_min",
                "h2_min",
                "h3_min",
                "h4_min",
                "max_cross_track_m",
            ]
        );
        let h1 = g.metrics.iter().find(|(n, _)| n == "h1_min").unwrap().1;
        assert_eq!(h1.worse, Worse::Lower);
        assert_eq!(h1.margin, Margin::Absolute(0.5));
    }

    #[test]
    fn bad_gates_name_the_field() {
        let err = |t: &str| Gate::parse(t).unwrap_err().to_string();
        assert!(err("[metrics.speed]\nworse = \"higher\"\nabsolute = 1")
            .contains("metrics.speed: no such column"));
        assert!(
            err("[metrics.outcome]\nworse = \"higher\"\nabsolute = 1").contains("not a numeric")
        );
        assert!(err("[metrics.mae_z_m]\nworse = \"up\"\nabsolute = 1").contains("metrics.mae_z_m"));
        assert!(err("[metrics.mae_z_m]\nworse = \"higher\"").contains("exactly one of"));
        assert!(err("[metrics.mae_z_m]\nworse = \"higher\"\nabsolute = -1")
            .contains("metrics.mae_z_m.absolute"));
        assert!(
            err("[rates]\nfailure = 0.1").contains("rates.failure: no such rate; allowed: success")
        );
        assert!(err("[rates]\nsuccess = 2.0").contains("rates.success: 2 is not in [0, 1]"));
        assert!(err("alpha = 1.5").contains("alpha: 1.5 is not in (0, 1)"));
        assert!(err("margins = 3").contains("unknown field `margins`"));
    }

    #[test]
    fn violation_columns() {
        assert_eq!(violation_column("h3_violation"), Some("h3_violation_s"));
        assert_eq!(violation_column("success"), None);
    }
}
