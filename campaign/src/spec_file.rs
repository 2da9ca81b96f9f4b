//! Campaign specs as text (TOML or JSON) → a validated [`Campaign`], with
//! errors a user can act on: the field, what is allowed, and for TOML the
//! line and column (found by the parser's spans, see [`toml_location`]).
//! The command line and the service read specs through here alone.
//!
//! [`toml_location`]: crate::toml_location

use std::path::Path;

use gauntlet_engine::campaign::spec::{Campaign, CampaignSpec, Design, ScenarioSource};
use gauntlet_engine::ConfigError;

use crate::scenario_file::load_scenario;
use crate::store::{CampaignDir, CampaignMeta};
use crate::toml_location::{locate, location_of, Location};

/// How a spec is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpecFormat {
    /// TOML (the usual form).
    Toml,
    /// JSON (as `campaign.json` holds it).
    Json,
}

impl SpecFormat {
    /// `.json` is JSON; anything else TOML.
    pub fn of_path(path: &Path) -> Self {
        if path.extension().is_some_and(|e| e == "json") {
            Self::Json
        } else {
            Self::Toml
        }
    }
}

/// Why a spec was refused.
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    /// The text is not TOML (or JSON) at all.
    #[error("{message}")]
    Syntax {
        /// The format it was read as.
        format: SpecFormat,
        /// The parser's message, with its line and column.
        message: String,
    },
    /// The text parses but is not a valid campaign: an unknown or missing
    /// field, a wrong type, a value out of range, an unknown scenario.
    #[error("{message}{}", at.map(|l| format!(" ({l})")).unwrap_or_default())]
    Invalid {
        /// What is wrong, naming the field and what is allowed.
        message: String,
        /// The field's dotted path, when the error is about one field.
        field: Option<String>,
        /// Where in the text, when known.
        at: Option<Location>,
    },
    /// The spec file cannot be read.
    #[error("reading campaign spec {path}: {source}")]
    Unreadable {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
}

/// Parses a spec's text. Syntax errors and structural errors (unknown key,
/// wrong type) carry the parser's line and column.
pub fn parse_spec(text: &str, format: SpecFormat) -> Result<CampaignSpec, SpecError> {
    match format {
        SpecFormat::Json => serde_json::from_str(text).map_err(|e| {
            let at = Location {
                line: e.line(),
                column: e.column(),
            };
            match e.classify() {
                serde_json::error::Category::Data => SpecError::Invalid {
                    message: format!("invalid campaign spec: {e}"),
                    field: None,
                    at: None,
                },
                _ => SpecError::Syntax {
                    format,
                    message: format!("the spec is not valid JSON ({at}): {e}"),
                },
            }
        }),
        SpecFormat::Toml => {
            if let Err(e) = text.parse::<toml::Table>() {
                return Err(SpecError::Syntax {
                    format,
                    message: format!("the spec is not valid TOML: {}", e.to_string().trim_end()),
                });
            }
            toml::from_str(text).map_err(|e: toml::de::Error| SpecError::Invalid {
                // The message alone; its line and column come from the span.
                message: format!("invalid campaign spec: {}", e.message().trim_end()),
                field: None,
                at: e.span().map(|s| location_of(text, s.start)),
            })
        }
    }
}

/// A spec file read from disk, with its text kept to locate later errors.
#[derive(Debug, Clone)]
pub struct SpecText {
    /// The text.
    pub text: String,
    /// Its format.
    pub format: SpecFormat,
}

impl SpecText {
    /// Reads `path` (`.json` as JSON, anything else as TOML).
    pub fn read(path: &Path) -> Result<Self, SpecError> {
        let text = std::fs::read_to_string(path).map_err(|source| SpecError::Unreadable {
            path: path.display().to_string(),
            source,
        })?;
        Ok(Self {
            text,
            format: SpecFormat::of_path(path),
        })
    }

    /// Parses and resolves the spec against the scenarios under `scenarios`.
    pub fn campaign(&self, scenarios: &Path) -> Result<Resolved, SpecError> {
        let spec = parse_spec(&self.text, self.format)?;
        resolve(spec, scenarios).map_err(|e| self.locate(e))
    }

    /// Adds the line and column of the error's field, for TOML text.
    pub fn locate(&self, e: SpecError) -> SpecError {
        match e {
            SpecError::Invalid {
                message,
                field,
                at: None,
            } if self.format == SpecFormat::Toml => {
                let at = field.as_deref().and_then(|f| locate(&self.text, f));
                SpecError::Invalid { message, field, at }
            }
            other => other,
        }
    }
}

/// A validated campaign and where its base scenario came from.
#[derive(Debug, Clone)]
pub struct Resolved {
    /// The campaign, its spec holding the scenario inline (as `campaign.json` stores it).
    pub campaign: Campaign,
    /// `paper/s3` for a named scenario, `inline` otherwise.
    pub scenario_source: String,
}

/// Resolves the spec's scenario (a name under `scenarios`, or inline) and
/// validates the campaign.
pub fn resolve(mut spec: CampaignSpec, scenarios: &Path) -> Result<Resolved, SpecError> {
    let (scenario, source) = match &spec.scenario {
        ScenarioSource::Named(name) => {
            let path = scenarios.join(format!("{name}.toml"));
            if !path.exists() {
                return Err(SpecError::Invalid {
                    message: format!(
                        "scenario: no scenario named `{name}` (looked for {}); use --campaigns DIR or an inline [scenario] table",
                        path.display()
                    ),
                    field: Some("scenario".into()),
                    at: None,
                });
            }
            let scenario = load_scenario(&path).map_err(|e| SpecError::Invalid {
                message: format!("scenario `{name}`: {e:#}"),
                field: None,
                at: None,
            })?;
            (scenario, name.clone())
        }
        ScenarioSource::Inline(s) => ((**s).clone(), "inline".to_string()),
    };
    spec.scenario = ScenarioSource::Inline(Box::new(scenario.clone()));
    let campaign = Campaign::new(spec, scenario).map_err(invalid)?;
    Ok(Resolved {
        campaign,
        scenario_source: source,
    })
}

fn invalid(e: ConfigError) -> SpecError {
    SpecError::Invalid {
        message: e.to_string(),
        field: Some(e.field),
        at: None,
    }
}

/// Opens a campaign directory with its campaign (the scenario resolved in `campaign.json`).
pub fn open_campaign(dir: &Path) -> anyhow::Result<(CampaignDir, CampaignMeta, Campaign)> {
    let (d, meta) = CampaignDir::open(dir)?;
    let ScenarioSource::Inline(base) = &meta.spec.scenario else {
        anyhow::bail!(
            "{}: campaign.json must hold the resolved scenario",
            dir.display()
        );
    };
    let mut spec = meta.spec.clone();
    if spec.design.is_none() && !spec.variants.is_empty() {
        // Written before designs existed: its variants took turns by run index.
        spec.design = Some(Design::Cycled);
    }
    let campaign = Campaign::new(spec, (**base).clone())?;
    Ok((d, meta, campaign))
}
