//! `GET /v1/campaigns/{candidate}/compare?baseline={id}[&gate=NAME][&alpha=A]`,
//! or `?variants=A,B` for two variants of one crossed campaign: the same
//! comparison as `gauntlet compare --json` (gauntlet-reports'
//! `compare_estimates`), over the parts written so far. A `[rare_event]`
//! side is compared by its estimator's failure probability, its
//! estimators replayed from the parts as `/stats` replays them.

use std::path::Path;
use std::sync::Arc;

use axum::extract::State;
use axum::Json;
use gauntlet_campaign::rare_run::report_of_campaign;
use gauntlet_campaign::store::{CampaignDir, CampaignMeta};
use gauntlet_reports::compare::{
    compare_estimates, CompareError, EstimatedSide, Gate, RareReport, Side,
};
use serde::Deserialize;
use serde_json::{json, Value};

use crate::errors::{ApiError, ApiPath, ApiQuery};
use crate::routes::AppState;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct CompareParams {
    /// The baseline campaign's id.
    baseline: Option<String>,
    /// Two variants of the candidate campaign, `BASELINE,CANDIDATE`.
    variants: Option<String>,
    /// A gate file's name under `<campaigns>/gates/` (without `.toml`).
    gate: Option<String>,
    /// Family-wise error rate, overriding the gate's.
    alpha: Option<f64>,
}

/// The gate named `name` under the service's campaigns directory.
fn gate(app: &AppState, name: Option<&str>) -> Result<Gate, ApiError> {
    let Some(name) = name else {
        return Ok(Gate::default_gate());
    };
    let dir = app.scenarios.join("gates");
    let valid = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    let available = || {
        let mut names: Vec<String> = std::fs::read_dir(&dir)
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| {
                e.file_name()
                    .to_str()
                    .and_then(|f| f.strip_suffix(".toml"))
                    .map(str::to_string)
            })
            .collect();
        names.sort();
        names.join(", ")
    };
    let path = dir.join(format!("{name}.toml"));
    if !valid || !path.is_file() {
        return Err(ApiError::bad_request(
            "bad_query",
            format!("gate: no gate named `{name}`; available: {}", available()),
        ));
    }
    let text = std::fs::read_to_string(&path).map_err(ApiError::internal)?;
    Gate::parse(&text)
        .map_err(|e| ApiError::unprocessable("invalid_gate", format!("gates/{name}.toml: {e}")))
}

/// A campaign as a comparison side: its campaign.json, its complete parts
/// and, for a `[rare_event]` campaign, its estimator's report replayed from
/// them. Blocking (reads every part of a rare-event campaign).
pub(crate) struct Opened {
    pub(crate) meta: CampaignMeta,
    pub(crate) parts: Vec<std::path::PathBuf>,
    pub(crate) rare: Option<RareReport>,
}

impl Opened {
    pub(crate) fn open(dir: &Path) -> Result<Self, ApiError> {
        let (d, meta) = CampaignDir::open(dir)?;
        let rare = match meta.spec.rare_event {
            Some(_) => Some(report_of_campaign(dir).map_err(ApiError::internal)?),
            None => None,
        };
        Ok(Opened {
            parts: d.parts()?,
            meta,
            rare,
        })
    }

    /// This campaign as a whole (no variant).
    pub(crate) fn side(&self) -> EstimatedSide<'_> {
        EstimatedSide::whole(
            &self.meta.id,
            &self.meta.spec,
            &self.parts,
            self.rare.as_ref(),
        )
    }
}

/// A comparison that could not be made as its HTTP error (also the
/// report's, with a baseline).
pub(crate) fn compare_error(e: CompareError) -> ApiError {
    match e {
        CompareError::Unreadable { .. } | CompareError::Polars { .. } => ApiError::internal(e),
        CompareError::Empty { .. } => ApiError::conflict(e.to_string()),
        CompareError::Incomparable { .. } => ApiError::unprocessable("incomparable", e.to_string()),
        CompareError::RareEvent { .. } => {
            ApiError::bad_request("rare_event_campaign", e.to_string())
        }
        _ => ApiError::bad_request("bad_query", e.to_string()),
    }
}

pub(crate) async fn compare(
    State(app): State<Arc<AppState>>,
    ApiPath(id): ApiPath<String>,
    ApiQuery(q): ApiQuery<CompareParams>,
) -> Result<Json<Value>, ApiError> {
    let mut gate = gate(&app, q.gate.as_deref())?;
    if let Some(alpha) = q.alpha {
        if !(0.0 < alpha && alpha < 1.0) {
            return Err(ApiError::bad_request(
                "bad_query",
                format!("alpha: {alpha} is not in (0, 1)"),
            ));
        }
        gate.alpha = alpha;
    }
    let candidate = app.fresh_entry(&id).await?.dir;
    let result = match (&q.baseline, &q.variants) {
        (Some(b), None) => {
            let baseline = app.fresh_entry(b).await?.dir;
            tokio::task::spawn_blocking(move || {
                let (b, c) = (Opened::open(&baseline)?, Opened::open(&candidate)?);
                compare_estimates(b.side(), c.side(), &gate).map_err(compare_error)
            })
            .await
        }
        (None, Some(v)) => {
            let (base, cand) = v
                .split_once(',')
                .filter(|(b, c)| !b.is_empty() && !c.is_empty() && !c.contains(','))
                .map(|(b, c)| (b.to_string(), c.to_string()))
                .ok_or_else(|| {
                    ApiError::bad_request("bad_query", format!("variants: `{v}`: give two variant names, BASELINE,CANDIDATE"))
                })?;
            tokio::task::spawn_blocking(move || {
                let c = Opened::open(&candidate)?;
                let (whole, base, cand) = (c.side(), base.as_str(), cand.as_str());
                let side = |v| EstimatedSide {
                    side: Side { label: v, variant: Some(v), ..whole.side },
                    ..whole
                };
                compare_estimates(side(base), side(cand), &gate).map_err(compare_error)
            })
            .await
        }
        _ => {
            return Err(ApiError::bad_request(
                "bad_query",
                "give baseline={id} (another campaign) or variants=A,B (two variants of this one), not both",
            ))
        }
    }
    .map_err(ApiError::internal)?;
    let mut v = serde_json::to_value(&result?).map_err(ApiError::internal)?;
    v["campaign"] = json!(id);
    Ok(Json(v))
}
