//! A search's failure points handed to importance sampling: a
//! `[rare_event]` table with `family = "mixture"` whose centres are the most
//! probable member of each failure mode of one stratum.
//!
//! Why this keeps the estimate unbiased: the centres only *choose* the
//! sampling density q (a Gaussian mixture, refined by the cross-entropy
//! stages); the probability comes from the final stage's fresh draws from
//! q, weighted by φ/q, whose mean is p exactly whatever q is — a poor
//! choice costs variance, never bias. The search's own samples were chosen
//! by an optimiser, so no interval over them estimates p.

use anyhow::bail;
use gauntlet_engine::campaign::rare_event::RareMethod;
use gauntlet_engine::campaign::spec::CampaignSpec;

use super::report::SearchReport;

/// Runs per stage when the spec's `[rare_event]` does not say (it is subset
/// simulation, which has levels instead).
pub const DEFAULT_N_PER_STAGE: usize = 1000;

/// The TOML fragment (module docs): the centres of the stratum the
/// campaign has, or with several strata of the one with the most failing
/// runs (the first of equals), with a comment line saying so. Errors when
/// no run failed.
pub fn centres_toml(report: &SearchReport, spec: &CampaignSpec) -> anyhow::Result<String> {
    let Some(chosen) = report.strata.iter().filter(|s| s.failures > 0).fold(
        None,
        |best: Option<&super::report::StratumSearch>, s| match best {
            Some(b) if b.failures >= s.failures => Some(b),
            _ => Some(s),
        },
    ) else {
        bail!(
            "--centres-out: no flight of the search failed, so there is no failure point to centre importance sampling on (raise --budget, or widen --box)"
        );
    };
    let centres: Vec<&[f64]> = report
        .modes
        .iter()
        .filter(|m| m.stratum == chosen.stratum)
        .map(|m| m.most_likely.u.as_slice())
        .collect();
    let n_per_stage = spec
        .rare_event
        .as_ref()
        .filter(|r| r.method == RareMethod::ImportanceSampling)
        .and_then(|r| r.n_per_stage)
        .unwrap_or(DEFAULT_N_PER_STAGE);
    let mut out = String::new();
    out.push_str(&format!(
        "# gauntlet search (seed {}, {} flights): the most probable failing point of each of the {} failure mode(s) of stratum {} ({}, probability {:e}, {} inputs).\n",
        report.seed,
        report.evaluations,
        centres.len(),
        chosen.stratum,
        chosen.faults,
        chosen.probability,
        chosen.dim
    ));
    if report.strata.len() > 1 {
        out.push_str(&format!(
            "# The search's campaign has {} fault strata; mixture centres fit one stratum's inputs, so these are stratum {}'s (the most failures, {} of {}): fly a campaign whose only stratum is that one.\n",
            report.strata.len(),
            chosen.stratum,
            chosen.failures,
            report.failures
        ));
    }
    out.push_str("# Replace the spec's [rare_event] table with this one.\n");
    out.push_str("[rare_event]\nmethod = \"importance_sampling\"\n");
    out.push_str(&format!("n_per_stage = {n_per_stage}\n"));
    // The centres' coordinates after the dispersions are the turbulence's
    // inputs of the search's layout: keep it.
    if let Some(block) = spec.rare_event.as_ref().and_then(|r| r.turbulence_block_s) {
        out.push_str(&format!("turbulence_block_s = {block:?}\n"));
    }
    out.push_str("family = \"mixture\"\ncentres = [\n");
    for c in &centres {
        // Debug prints the shortest text that reads back to the same f64.
        let coords: Vec<String> = c.iter().map(|x| format!("{x:?}")).collect();
        out.push_str(&format!("    [{}],\n", coords.join(", ")));
    }
    out.push_str("]\n");
    Ok(out)
}
