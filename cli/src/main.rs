//! `gauntlet`: the command line of the Gauntlet flight-test service. It
//! parses arguments and calls the libraries: the engine (flights), the
//! campaign library (specs, runs, Parquet), the service (HTTP) and reports
//! (statistics).

mod commands;

use clap::{Parser, Subcommand};
use commands::{bench, campaign, compare, fly, k8s, plant, report, search, serve, slurm};

/// Puts a fault-tolerant air-taxi flight control system through randomized flights.
#[derive(Debug, Parser)]
#[command(name = "gauntlet", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The flight physics alone: trim, step convergence.
    #[command(subcommand)]
    Plant(plant::PlantCommand),
    /// Speed measurements (real-time factors per core).
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// Monte Carlo campaigns: run, resume, replay, summary, schema.
    #[command(subcommand)]
    Campaign(campaign::CampaignCommand),
    /// Is the candidate worse than the baseline? Paired or unpaired tests, Holm, margins; exit 0 pass, 1 regression or inconclusive, 2 error.
    Compare(compare::CompareArgs),
    /// Fly one scenario and print its FlightReport.
    Fly(fly::FlyArgs),
    /// One self-contained HTML report of a campaign (plots as inline SVG), optionally against a baseline or between two variants.
    Report(report::ReportArgs),
    /// Falsification search (CMA-ES) over a [rare_event] spec's inputs: the worst case and the most likely failures, clustered into failure modes, every flight a replayable row.
    Search(search::SearchArgs),
    /// The HTTP service: submit campaigns, watch them, query their statistics.
    Serve(serve::ServeArgs),
    /// Fly every experiment of the paper and print Tables 2–4 and the safety experiment beside the paper's numbers.
    Paper(fly::PaperArgs),
    /// A campaign as a Slurm job array: submit, resubmit the missing shards.
    #[command(subcommand)]
    Slurm(slurm::SlurmCommand),
    /// A campaign as a Kubernetes Indexed Job: print the manifest for `kubectl apply -f -`.
    #[command(subcommand)]
    K8s(k8s::K8sCommand),
}

fn main() -> std::process::ExitCode {
    default_sigpipe();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Compare(a) => compare::run(a).map(std::process::ExitCode::from),
        Command::Plant(cmd) => plant::run(cmd).map(|()| std::process::ExitCode::SUCCESS),
        Command::Bench(cmd) => bench::run(cmd).map(|()| std::process::ExitCode::SUCCESS),
        Command::Campaign(cmd) => campaign::run(cmd).map(|()| std::process::ExitCode::SUCCESS),
        Command::Fly(a) => fly::fly(a).map(|()| std::process::ExitCode::SUCCESS),
        Command::Report(a) => report::run(a).map(|()| std::process::ExitCode::SUCCESS),
        Command::Paper(a) => fly::paper(a).map(|()| std::process::ExitCode::SUCCESS),
        Command::Search(a) => search::run(a).map(|()| std::process::ExitCode::SUCCESS),
        Command::Serve(a) => serve::run(a).map(|()| std::process::ExitCode::SUCCESS),
        Command::Slurm(cmd) => slurm::run(cmd).map(|()| std::process::ExitCode::SUCCESS),
        Command::K8s(cmd) => k8s::run(cmd).map(|()| std::process::ExitCode::SUCCESS),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            // One line of causes, outermost first; no backtrace for input errors.
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}

/// A closed pipe ends the process quietly, as it ends `cat` or `grep`
/// (`gauntlet campaign schema | head -3`). Rust starts with SIGPIPE
/// ignored, so a write to a closed pipe fails and `println!` panics
/// instead. Sockets are not affected: on Linux the standard library sends
/// with MSG_NOSIGNAL, so the HTTP service and the object-store client still
/// see a broken connection as an error, not a signal.
fn default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first in main, before any thread exists; SIG_DFL is a
    // valid disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
