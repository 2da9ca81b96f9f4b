//! `gauntlet`: the command line of the Gauntlet flight-test service.

mod bench;
mod campaign;
mod campaign_cmd;
mod fly_cmd;
mod plant_cmd;
mod scenario_file;
mod serve;
mod timeseries_file;
mod vehicle_file;

use clap::{Parser, Subcommand};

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
    Plant(plant_cmd::PlantCommand),
    /// Speed measurements (real-time factors per core).
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// Monte Carlo campaigns: run, resume, replay, summary.
    #[command(subcommand)]
    Campaign(campaign_cmd::CampaignCommand),
    /// Fly one scenario and print its FlightReport.
    Fly(fly_cmd::FlyArgs),
    /// The HTTP service: submit campaigns, watch them, query their statistics.
    Serve(serve::ServeArgs),
    /// Fly every experiment of the paper and print Tables 2–4 and the safety experiment beside the paper's numbers.
    Paper(fly_cmd::PaperArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Plant(cmd) => plant_cmd::run(cmd),
        Command::Bench(cmd) => bench::run(cmd),
        Command::Campaign(cmd) => campaign_cmd::run(cmd),
        Command::Fly(a) => fly_cmd::fly(a),
        Command::Paper(a) => fly_cmd::paper(a),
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
