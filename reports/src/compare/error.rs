//! Why a comparison could not be made. Every one is the user's to fix (bad
//! input, unreadable data, incomparable campaigns): `gauntlet compare`
//! exits 2 and the service answers 4xx.

use thiserror::Error;

use crate::CampaignStatsError;

/// Why [`compare`](super::compare) could not answer.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum CompareError {
    /// A side has no recorded run.
    #[error("the {side} has no recorded runs: nothing to compare")]
    Empty {
        /// `baseline` or `candidate`.
        side: String,
    },
    /// A side's parts could not be read.
    #[error("the {side}'s runs could not be read: {source}")]
    Unreadable {
        /// `baseline` or `candidate`.
        side: String,
        /// What went wrong.
        source: CampaignStatsError,
    },
    /// A side's parts lack a column the comparison needs.
    #[error("the {side}'s parts have no column `{column}`: are these campaign part files (gauntlet campaign schema lists the columns)?")]
    MissingColumn {
        /// `baseline` or `candidate`.
        side: String,
        /// The column.
        column: String,
    },
    /// Polars failed on a side's data.
    #[error("the {side}'s runs: {message}")]
    Polars {
        /// `baseline` or `candidate`.
        side: String,
        /// Polars' message.
        message: String,
    },
    /// `--variants` names a variant the campaign did not fly.
    #[error("variant `{variant}`: no run flew it; the campaign's variants: {}", .present.join(", "))]
    UnknownVariant {
        /// The variant asked for.
        variant: String,
        /// The variants present.
        present: Vec<String>,
    },
    /// The campaigns flew different input distributions or judged success
    /// differently, so no test of one against the other means anything.
    #[error("incomparable campaigns: `{field}` differs (baseline {baseline}, candidate {candidate}); compare campaigns that differ only in the controller (its scenario settings, the variants), the seed or the number of runs")]
    Incomparable {
        /// The spec field that differs.
        field: String,
        /// Its value in the baseline.
        baseline: String,
        /// Its value in the candidate.
        candidate: String,
    },
    /// A gate file, or an option overriding it, is invalid.
    #[error("gate: {field}: {message}")]
    Gate {
        /// The field, e.g. `metrics.h1_min.absolute`.
        field: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// A side cannot be compared as asked because of what it is: a
    /// `[rare_event]` campaign without its estimator's report, or asked for
    /// a variant, or given to the i.i.d. tests; a plain side given a
    /// rare-event report, or mixing variants against a rare-event side.
    #[error("the {side} `{label}` {message}")]
    RareEvent {
        /// `baseline` or `candidate`.
        side: String,
        /// Its label.
        label: String,
        /// What it is and what to do instead.
        message: String,
    },
    /// A test could not be computed (e.g. a sample too large for it).
    #[error("{metric}: {message}")]
    Statistics {
        /// The metric or rate.
        metric: String,
        /// The statistics library's message.
        message: String,
    },
}

impl CompareError {
    pub(crate) fn stats(side: &str, source: CampaignStatsError) -> Self {
        Self::Unreadable {
            side: side.to_string(),
            source,
        }
    }
}
