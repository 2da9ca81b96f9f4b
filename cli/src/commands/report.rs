//! `gauntlet report DIR [--baseline DIR | --variants A,B] [--out report.html]`:
//! one self-contained HTML report of a campaign (issue #16) — headline
//! numbers, success by factor, metric ECDFs (and a comparison), failures in
//! dispersion space, rotor heat maps and the worst runs re-flown. The
//! numbers and plots are `gauntlet_reports::report`'s; this module opens
//! the directories, re-flies the worst runs (the reports crate does not
//! fly) and writes the file, with a progress line on stderr.
//!
//! A `[rare_event]` campaign gets its estimator's report instead (replayed
//! from the parts here, as `campaign summary` does): the estimate, strata,
//! levels, margins by level and its failing runs, the lowest-margin ones
//! re-flown from their rows.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Args;
use gauntlet_campaign::flight::{fly_stored_run, Record};
use gauntlet_campaign::spec_file::open_campaign;
use gauntlet_reports::report::{self, format::bytes_text, Against, Replay, ReportRequest};

use gauntlet_campaign::rare_run::report_from_dir;

use super::compare::{load_gate, open_side};

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The campaign directory (the candidate, with --baseline).
    dir: PathBuf,
    /// Compare with this campaign directory, the baseline (as `gauntlet compare BASELINE DIR`).
    #[arg(long, value_name = "DIR", conflicts_with = "variants")]
    baseline: Option<PathBuf>,
    /// Compare two variants of the campaign: BASELINE,CANDIDATE (as `gauntlet compare DIR --variants`).
    #[arg(long, value_name = "A,B")]
    variants: Option<String>,
    /// The comparison's gate file (default: the built-in campaigns/gates/nightly.toml).
    #[arg(long, value_name = "GATE.toml")]
    gate: Option<PathBuf>,
    /// Where to write the report.
    #[arg(long, default_value = "report.html")]
    out: PathBuf,
    /// How many of the worst runs to show.
    #[arg(long, default_value_t = 3)]
    worst: usize,
    /// The metric the worst runs are ranked by, after the failed runs (highest first; lowest for h{i}_min).
    #[arg(long, value_name = "COLUMN", default_value = "rrmse_pos_pct")]
    worst_by: String,
    /// Show the worst runs' parameters without re-flying them (no time series).
    #[arg(long)]
    no_replay: bool,
}

/// The progress line: on a terminal one line rewritten in place, otherwise
/// one line per step; each with the time since the start.
struct Progress {
    started: Instant,
    tty: bool,
}

impl Progress {
    fn say(&self, what: &str) {
        let t = self.started.elapsed().as_secs_f64();
        if self.tty {
            eprint!("\r\x1b[2Kreport [{t:6.2} s] {what}");
        } else {
            eprintln!("report [{t:6.2} s] {what}");
        }
    }

    fn done(&self) {
        if self.tty {
            eprintln!();
        }
    }
}

pub fn run(a: ReportArgs) -> anyhow::Result<()> {
    let progress = Progress {
        started: Instant::now(),
        tty: std::io::stderr().is_terminal(),
    };
    let say = |s: &str| progress.say(s);
    let root = gauntlet_remote::readable_dir(&a.dir)?;
    let (dir, meta, campaign) = open_campaign(&root)
        .with_context(|| format!("{} is not a campaign directory", a.dir.display()))?;
    let parts = dir.parts()?;
    let rare = match meta.spec.rare_event {
        Some(_) => {
            say("replaying the estimators");
            Some(
                report_from_dir(&campaign, &dir)
                    .with_context(|| format!("replaying the estimators of {}", a.dir.display()))?,
            )
        }
        None => None,
    };
    let gate = load_gate(a.gate.as_deref(), None)?;
    let baseline = a.baseline.as_deref().map(open_side).transpose()?;
    let variants = match &a.variants {
        None => None,
        Some(v) => Some(
            v.split_once(',')
                .filter(|(b, c)| !b.is_empty() && !c.is_empty() && !c.contains(','))
                .with_context(|| {
                    format!("--variants {v:?}: give two variant names, BASELINE,CANDIDATE")
                })?,
        ),
    };
    let against = match (&baseline, variants) {
        (Some(b), None) => Against::Baseline {
            label: &b.meta.id,
            spec: &b.meta.spec,
            parts: &b.parts,
            rare: b.rare.as_ref(),
        },
        (None, Some((baseline, candidate))) => Against::Variants {
            baseline,
            candidate,
        },
        (None, None) => Against::Nothing,
        (Some(_), Some(_)) => bail!("give --baseline or --variants, not both"),
    };
    let replay_dir = a.dir.display().to_string();
    let request = ReportRequest {
        id: &meta.id,
        status: meta.status.as_str(),
        finished: meta.status.is_final(),
        runs_total: meta.counts.total,
        spec: &meta.spec,
        parts: &parts,
        stop: meta.stop.as_ref(),
        geometry: &campaign.base.vehicle.geometry,
        against,
        gate: &gate,
        worst: a.worst,
        worst_by: &a.worst_by,
        progress: &say,
        rare: rare.as_ref(),
        replay_dir: Some(&replay_dir),
    };
    let prepared =
        report::prepare(&request).with_context(|| format!("reporting on {}", a.dir.display()))?;
    let mut replays = Vec::new();
    let mut flight_s = 0.0;
    if !a.no_replay {
        let worst = prepared.worst();
        for (k, w) in worst.iter().enumerate() {
            say(&format!(
                "re-flying run {} ({} of {})",
                w.run_index,
                k + 1,
                worst.len()
            ));
            let start = Instant::now();
            // From the stored row for a rare-event run (its point and
            // stream), from the index for a plain one.
            let replay = match fly_stored_run(&campaign, &dir, w.run_index, Record::Timeseries) {
                Ok(flight) => {
                    let stored = dir.row(w.run_index).ok().flatten();
                    let identical = stored
                        .as_ref()
                        .and_then(|r| r.report.as_ref())
                        .map(|s| super::campaign::same_bits(s, &flight.report));
                    Replay {
                        run_index: w.run_index,
                        flight: flight
                            .timeseries
                            .ok_or_else(|| "no time series recorded".to_string()),
                        wall_time_s: flight.wall_time_s,
                        identical_to_stored: identical,
                    }
                }
                Err(e) => Replay {
                    run_index: w.run_index,
                    flight: Err(e.to_string()),
                    wall_time_s: 0.0,
                    identical_to_stored: None,
                },
            };
            flight_s += start.elapsed().as_secs_f64();
            replays.push(replay);
        }
    }
    say("drawing");
    let html = report::render(&prepared, &replays)?;
    say(&format!("writing {}", a.out.display()));
    let tmp = a.out.with_extension("html.partial");
    std::fs::write(&tmp, &html).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &a.out).with_context(|| format!("writing {}", a.out.display()))?;
    let plots = html.matches("<svg").count();
    say(&format!(
        "done: {} runs, {plots} plots, {}{}",
        prepared.runs(),
        bytes_text(html.len()),
        if replays.is_empty() {
            String::new()
        } else {
            format!(
                "; {} re-flights {flight_s:.2} s (flying {:.2} s)",
                replays.len(),
                replays.iter().map(|r| r.wall_time_s).sum::<f64>()
            )
        }
    ));
    progress.done();
    println!(
        "report of {} ({}, {} of {} runs): {} ({}, {plots} plots) in {:.2} s",
        meta.id,
        meta.status,
        prepared.runs(),
        meta.counts.total,
        a.out.display(),
        bytes_text(html.len()),
        progress.started.elapsed().as_secs_f64()
    );
    Ok(())
}
