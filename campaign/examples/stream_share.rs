//! Which of a flight's random streams decides whether it fails? For each
//! given run (stratum, u, seed) of a `[rare_event]` campaign, flies it again
//! `K` times with one stream (or all) redrawn and the rest kept, and prints
//! the failure fraction of each. A stream that decides failure gives a low
//! fraction when it alone is redrawn (docs/design-choices.md, "Rare-event
//! campaigns": why the importance-sampling state holds the turbulence).
//!
//! ```sh
//! cargo run --release --example stream_share -- SPEC CAMPAIGNS_DIR POINTS.json K
//! ```
//! POINTS.json: `[{"stratum": 0, "u": [...], "seed": 123}, ...]`. Failure is
//! the campaign's own margin < 0.

use std::path::Path;

use anyhow::Context;
use gauntlet_campaign::spec_file::SpecText;
use gauntlet_engine::campaign::margin::{margin, scenario_scales};
use gauntlet_engine::control::closed_loop::{FlightSetup, StreamSeeds};
use rayon::prelude::*;
use serde::Deserialize;

#[derive(Deserialize)]
struct Point {
    stratum: usize,
    u: Vec<f64>,
    seed: u64,
}

/// A seed independent of `seed` for repetition `k` (SplitMix64's finaliser).
fn fresh(seed: u64, k: u64) -> u64 {
    let mut z = seed ^ (k.wrapping_add(1)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(
        args.len() == 5,
        "usage: stream_share SPEC CAMPAIGNS_DIR POINTS.json K"
    );
    let resolved = SpecText::read(Path::new(&args[1]))?.campaign(Path::new(&args[2]))?;
    let campaign = resolved.campaign;
    let plan = campaign
        .rare_plan()
        .context("the spec has no [rare_event]")?;
    let points: Vec<Point> = serde_json::from_str(&std::fs::read_to_string(&args[3])?)?;
    let k: u64 = args[4].parse().context("K")?;
    let spec = &campaign.spec;
    // What each repetition redraws: one stream seed, the turbulence's
    // inputs in u (the coordinates after the stratum's dispersions), or
    // every stream seed (u kept).
    let names = [
        "controller",
        "turbulence",
        "sensors",
        "turb_inputs",
        "all_seeds",
    ];
    println!("run  kept  redrawn: {}", names.join("  "));
    let mut totals = vec![0usize; names.len()];
    let mut kept_total = 0;
    for (i, p) in points.iter().enumerate() {
        let stratum = &plan.strata[p.stratum];
        let fly = |u: &[f64], seeds: StreamSeeds| -> anyhow::Result<bool> {
            let run = campaign.run_rare(i as u64, &stratum.faults, &stratum.dims, u, p.seed);
            let setup = FlightSetup::new(&run.scenario)?;
            let report = setup.fly_seeds(seeds, None);
            Ok(margin(
                Some(&report),
                &spec.success,
                spec.margin.as_ref(),
                scenario_scales(&run.scenario),
                &gauntlet_campaign::parquet_io::report_metric,
            ) < 0.0)
        };
        let base = StreamSeeds::of(p.seed);
        let kept = usize::from(fly(&p.u, base)?);
        kept_total += kept;
        let mut row = Vec::new();
        for (v, total) in totals.iter_mut().enumerate() {
            let count = (0..k)
                .into_par_iter()
                .map(|j| {
                    let f = fresh(p.seed, j);
                    let mut u = p.u.clone();
                    let seeds = match v {
                        0 => StreamSeeds {
                            controller: f,
                            ..base
                        },
                        1 => StreamSeeds {
                            turbulence: f,
                            ..base
                        },
                        2 => StreamSeeds { sensors: f, ..base },
                        3 => {
                            for (c, x) in u[stratum.dims.len()..].iter_mut().enumerate() {
                                // A uniform in (0, 1) from the hash, then Φ⁻¹.
                                let bits = fresh(f, c as u64) >> 11;
                                let unit = (bits as f64 + 0.5) / (1u64 << 53) as f64;
                                *x = gauntlet_rare::normal::quantile(unit);
                            }
                            base
                        }
                        _ => StreamSeeds::of(f),
                    };
                    fly(&u, seeds).map(usize::from)
                })
                .sum::<anyhow::Result<usize>>()?;
            *total += count;
            row.push(format!("{:.2}", count as f64 / k as f64));
        }
        println!("{i:>3}  {kept}  {}", row.join("  "));
    }
    let n = points.len() as f64;
    let means: Vec<String> = totals
        .iter()
        .map(|t| format!("{:.3}", *t as f64 / (n * k as f64)))
        .collect();
    println!("mean {:.2}  {}", kept_total as f64 / n, means.join("  "));
    Ok(())
}
