//! `gauntlet compare`: the nightly regression gate. Exit status 0 = no
//! regression, 1 = regression (or inconclusive, unless allowed), 2 = error.
//!
//! A `[rare_event]` side is compared by its estimator's failure
//! probability (gauntlet-reports' `compare_estimates`): its estimators are
//! replayed from the parts here, as `campaign summary` replays them.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::Args;
use gauntlet_campaign::rare_run::report_of_campaign;
use gauntlet_campaign::store::{CampaignDir, CampaignMeta};
use gauntlet_reports::compare::{
    compare_estimates, markdown, EstimatedSide, Gate, RareReport, Side, Verdict,
};

#[derive(Debug, Args)]
pub struct CompareArgs {
    /// BASELINE_DIR CANDIDATE_DIR, or one crossed campaign's DIR with --variants (each a directory or s3://bucket/prefix).
    #[arg(num_args = 1..=2, required = true, value_name = "DIR")]
    dirs: Vec<PathBuf>,
    /// Compare two variants of one campaign: BASELINE,CANDIDATE.
    #[arg(long, value_name = "A,B")]
    variants: Option<String>,
    /// The gate file (default: the built-in campaigns/gates/nightly.toml).
    #[arg(long, value_name = "GATE.toml")]
    gate: Option<PathBuf>,
    /// Family-wise error rate, overriding the gate's `alpha`.
    #[arg(long, value_name = "A")]
    alpha: Option<f64>,
    /// Print the comparison as JSON instead of the Markdown report.
    #[arg(long)]
    json: bool,
    /// Also write the Markdown report to this file.
    #[arg(long, value_name = "OUT.md")]
    markdown: Option<PathBuf>,
    /// Exit 0 on an inconclusive verdict (a campaign too small to detect the gate's margins).
    #[arg(long)]
    allow_inconclusive: bool,
}

/// An opened side: its campaign.json, complete parts and, for a
/// `[rare_event]` campaign, its estimator's report.
pub(crate) struct Opened {
    pub meta: CampaignMeta,
    pub parts: Vec<PathBuf>,
    pub rare: Option<RareReport>,
}

impl Opened {
    /// The whole campaign as a side (no variant).
    pub fn side(&self) -> EstimatedSide<'_> {
        EstimatedSide::whole(
            &self.meta.id,
            &self.meta.spec,
            &self.parts,
            self.rare.as_ref(),
        )
    }
}

/// Opens a campaign directory (or bucket prefix) as a comparison side.
pub(crate) fn open_side(dir: &Path) -> anyhow::Result<Opened> {
    let root = gauntlet_remote::readable_dir(dir)?;
    let (d, meta) = CampaignDir::open(&root)
        .with_context(|| format!("{} is not a campaign directory", dir.display()))?;
    let rare = match meta.spec.rare_event {
        Some(_) => Some(report_of_campaign(&root)?),
        None => None,
    };
    Ok(Opened {
        parts: d.parts()?,
        meta,
        rare,
    })
}

/// The gate of `--gate` (or the default) with `--alpha` applied.
pub(crate) fn load_gate(path: Option<&Path>, alpha: Option<f64>) -> anyhow::Result<Gate> {
    let mut gate = match path {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading the gate file {}", path.display()))?;
            Gate::parse(&text).with_context(|| format!("gate file {}", path.display()))?
        }
        None => Gate::default_gate(),
    };
    if let Some(alpha) = alpha {
        if !(0.0 < alpha && alpha < 1.0) {
            bail!("--alpha {alpha}: must be in (0, 1)");
        }
        gate.alpha = alpha;
    }
    Ok(gate)
}

/// Runs the comparison; the exit status is the verdict's.
pub fn run(a: CompareArgs) -> anyhow::Result<u8> {
    let gate = load_gate(a.gate.as_deref(), a.alpha)?;
    let comparison = match (&a.variants, a.dirs.as_slice()) {
        (Some(v), [dir]) => {
            let (base, cand) = v
                .split_once(',')
                .filter(|(b, c)| !b.is_empty() && !c.is_empty() && !c.contains(','))
                .with_context(|| {
                    format!("--variants {v:?}: give two variant names, BASELINE,CANDIDATE")
                })?;
            let o = open_side(dir)?;
            let whole = o.side();
            let side = |v| EstimatedSide {
                side: Side {
                    label: v,
                    variant: Some(v),
                    ..whole.side
                },
                ..whole
            };
            compare_estimates(side(base), side(cand), &gate)?
        }
        (Some(_), _) => bail!("--variants compares two variants of one campaign: give one DIR"),
        (None, [b, c]) => {
            let (ob, oc) = (open_side(b)?, open_side(c)?);
            compare_estimates(ob.side(), oc.side(), &gate)?
        }
        (None, _) => bail!("give BASELINE_DIR CANDIDATE_DIR, or one DIR with --variants A,B"),
    };
    let report = markdown(&comparison);
    if let Some(path) = &a.markdown {
        std::fs::write(path, &report).with_context(|| format!("writing {}", path.display()))?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&comparison)?);
    } else {
        print!("{report}");
    }
    Ok(match comparison.verdict {
        Verdict::Pass => 0,
        Verdict::Inconclusive if a.allow_inconclusive => 0,
        Verdict::Regression | Verdict::Inconclusive => 1,
    })
}
