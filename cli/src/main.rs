//! `gauntlet`: the command line of the Gauntlet flight-test service. It
//! parses arguments and calls the libraries: the engine (flights), the
//! campaign library (specs, runs, Parquet), the service (HTTP) and reports
//! (statistics).

mod commands;

use clap::{Parser, Subcommand};
use commands::{bench, campaign, fly, plant, serve};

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
    /// Fly one scenario and print its FlightReport.
    Fly(fly::FlyArgs),
    /// The HTTP service: submit campaigns, watch them, query their statistics.
    Serve(serve::ServeArgs),
    /// Fly every experiment of the paper and print Tables 2–4 and the safety experiment beside the paper's numbers.
    Paper(fly::PaperArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Plant(cmd) => plant::run(cmd),
        Command::Bench(cmd) => bench::run(cmd),
        Command::Campaign(cmd) => campaign::run(cmd),
        Command::Fly(a) => fly::fly(a),
        Command::Paper(a) => fly::paper(a),
        Command::Serve(a) => serve::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // One line of causes, outermost first; no backtrace for input errors.
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}
