//! What can go wrong when computing a campaign's statistics.

use std::path::PathBuf;

use thiserror::Error;

use crate::StatsError;

/// Why [`campaign_stats`](super::campaign_stats) could not answer.
///
/// Every message names the column or file at fault and, for names, lists
/// what is allowed, so a CLI or an HTTP server can show it as it is.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum CampaignStatsError {
    /// `by` names no column of the parts, or one whose type cannot be a key.
    #[error("group column `{column}`: no such column in the campaign's parts; allowed: {}", .allowed.join(", "))]
    UnknownGroupColumn {
        /// The column asked for.
        column: String,
        /// The columns that can be grouped by (booleans, integers, floats,
        /// strings, and lists of those), in file order.
        allowed: Vec<String>,
    },

    /// `by` names a column whose type cannot be a group key.
    #[error("group column `{column}` has type {dtype}, which cannot be a group key; allowed: {}", .allowed.join(", "))]
    UngroupableColumn {
        /// The column asked for.
        column: String,
        /// Its polars type.
        dtype: String,
        /// The columns that can be grouped by.
        allowed: Vec<String>,
    },

    /// A metric names no column of the parts.
    #[error("metric `{metric}`: no such column in the campaign's parts; allowed (numeric columns): {}", .allowed.join(", "))]
    UnknownMetric {
        /// The metric asked for.
        metric: String,
        /// The numeric columns, in file order.
        allowed: Vec<String>,
    },

    /// A metric names a column that is not numeric.
    #[error("metric `{metric}` has type {dtype}, not a number: metrics must be integer or float columns; allowed: {}", .allowed.join(", "))]
    NonNumericMetric {
        /// The metric asked for.
        metric: String,
        /// Its polars type.
        dtype: String,
        /// The numeric columns, in file order.
        allowed: Vec<String>,
    },

    /// A column every campaign part has (`success`, `outcome`,
    /// `h1_violation_s` … `h4_violation_s`) is missing or has another type.
    #[error("column `{column}`: {problem} (a campaign part has it as {expected}); are these campaign part files?")]
    BadRequiredColumn {
        /// The column.
        column: String,
        /// Missing, or the type found.
        problem: String,
        /// The type a campaign part gives it.
        expected: &'static str,
    },

    /// A part file could not be read: missing, not Parquet, truncated,
    /// corrupt, or with columns that do not match the other parts.
    #[error("part file {}: {message}", .path.display())]
    UnreadablePart {
        /// The file.
        path: PathBuf,
        /// What polars (or the file system) said.
        message: String,
    },

    /// The parts could not be read together although each reads alone
    /// (e.g. their schemas differ), or polars failed for another reason.
    #[error("reading {parts} part file(s) (first {}): {message}", .first.display())]
    Polars {
        /// How many parts were given.
        parts: usize,
        /// The first of them.
        first: PathBuf,
        /// What polars said.
        message: String,
    },

    /// Polars failed while aggregating rows it had already read: not the
    /// input's fault (the columns were checked before).
    #[error("aggregating the campaign's rows: {message}")]
    Aggregation {
        /// What polars said.
        message: String,
    },

    /// An interval could not be computed (only with more than 2^53 runs).
    #[error(transparent)]
    Stats(#[from] StatsError),
}
