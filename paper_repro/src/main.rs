//! `paper_repro`: the one binary of the DAML reproduction.
//!
//! Subcommands: `bench` (meta-training speed against the JAX reference), `sim` (render
//! frames, measure the scripted experts), `data` (generate, inspect and view demo
//! datasets), `train` / `eval` / `export` (meta-training runs and their held-out
//! evaluation), `table1`, `table2`, `sawyer` and `table3` (Tables 1 and 2, the Sawyer
//! experiment and Table 3 of the paper, from data generation to the table), and `all`
//! (every table with one preset).

mod all_cmd;
mod bench_cmd;
mod data_cmd;
mod run_cmd;
mod sim_cmd;

use clap::{Parser, Subcommand};
use paper_repro::error_message;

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
    /// Meta-train a learner on a dataset (checkpoints, resume, metrics, learning curve).
    Train(run_cmd::TrainArgs),
    /// Evaluate a run on held-out objects with one human demo each, in closed loop.
    Eval(run_cmd::EvalArgs),
    /// Export a run's policy and loss parameters to safetensors.
    Export(run_cmd::ExportArgs),
    /// Redraw a run's learning curve (also while it trains).
    Plot(run_cmd::PlotArgs),
    /// Table 1: placing, pushing, pick-and-place from human demos (data, training, evaluation).
    Table1(run_cmd::TableArgs),
    /// Table 2: pushing from human demos filmed in another room, on a seen and two novel
    /// backgrounds (data, training, evaluation).
    Table2(run_cmd::TableArgs),
    /// The Sawyer experiment: placing from human demos, meta-trained on kinesthetic robot
    /// demos, pose actions under the appendix's test protocol (data, training, evaluation).
    Sawyer(run_cmd::TableArgs),
    /// Table 3: simulated 7-DoF pushing conditioned on a robot video, no domain shift (data,
    /// training, evaluation).
    Table3(run_cmd::TableArgs),
    /// Every table of the paper with one preset, one after another (OUT/<table>, OUT/all.md).
    All(all_cmd::AllArgs),
}

/// mimalloc keeps freed tensor buffers for the next meta-training step; glibc's malloc gives
/// large ones back to the kernel and faults fresh zeroed pages in again (docs/PERFORMANCE.md,
/// "Allocator"). Results are the same bits either way.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Bench(args) => bench_cmd::run(args),
        Command::Data(args) => data_cmd::run(args),
        Command::Sim(args) => sim_cmd::run(args),
        Command::Train(args) => run_cmd::run_train(args),
        Command::Eval(args) => run_cmd::run_eval(args),
        Command::Export(args) => run_cmd::run_export(args),
        Command::Plot(args) => run_cmd::run_plot(args),
        Command::Table1(args) => run_cmd::run_table::<table1::Table1Experiment>(args),
        Command::Table2(args) => run_cmd::run_table::<table2::Table2Experiment>(args),
        Command::Sawyer(args) => run_cmd::run_table::<sawyer::SawyerExperiment>(args),
        Command::Table3(args) => run_cmd::run_table::<table3::Table3Experiment>(args),
        Command::All(args) => all_cmd::run_all(args),
    };
    if let Err(e) = result {
        eprintln!("error: {}", error_message(&e));
        std::process::exit(1);
    }
}
