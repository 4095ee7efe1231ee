//! `paper_repro`: the one binary of the DAML reproduction.
//!
//! Subcommands: `bench` (meta-training speed against the JAX reference), `sim` (render
//! frames, measure the scripted experts), `data` (generate, inspect and view demo
//! datasets). Table subcommands arrive with their experiment crates.

mod bench_cmd;
mod data_cmd;
mod sim_cmd;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "paper_repro",
    version,
    about = "Reproduce the DAML paper (Yu, Finn et al., RSS 2018)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Benchmarks.
    Bench(bench_cmd::BenchArgs),
    /// Demonstration datasets: generate, inspect, view.
    Data(data_cmd::DataArgs),
    /// The simulated world: render frames, measure the scripted experts.
    Sim(sim_cmd::SimArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Bench(args) => bench_cmd::run(args),
        Command::Data(args) => data_cmd::run(args),
        Command::Sim(args) => sim_cmd::run(args),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
