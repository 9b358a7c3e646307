//! `cargo xtask`: the project's commands. The alias in `.cargo/config.toml`
//! always builds this in release mode.

mod bench;
mod evaluate;
mod gate_warm_start;
mod pipeline;
mod play;
mod plot;
mod run_config;
mod select_states;
mod ship;
mod study;
mod train;
mod warm_start;

#[cfg(test)]
mod experts_tests;

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "cargo xtask", about = "mes project tasks")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the criterion benches of every crate and print a table of medians.
    Bench(bench::BenchArgs),
    /// The two-stage MES pipeline: train the experts, then the behaviour network with them; resumes.
    Pipeline(pipeline::PipelineArgs),
    /// Train a SAC agent from a run config, or resume a run.
    Train(train::TrainArgs),
    /// Evaluate a trained policy deterministically; prints one JSON line.
    Eval(train::EvalArgs),
    /// Evaluate a quadruped policy on a fixed suite (trot or gait_recovery) on held-out seeds; one JSON line.
    Evaluate(evaluate::EvaluateArgs),
    /// Plot learning curves of runs named `<name>-s<seed>` (SVG and CSV).
    Plot(plot::PlotArgs),
    /// Train configs x seeds (resuming unfinished runs), then plot and summarise.
    Study(study::StudyArgs),
    /// Run the baseline trot controller or a trained policy in the simulator; prints one JSON line.
    Play(play::PlayArgs),
    /// Record the baseline trot's gait cycle as the trot task's imitation reference.
    RecordReference(play::RecordArgs),
    /// Automatic state selection (Algorithms 1 and 2) with SAC in the loop.
    SelectStates(select_states::SelectArgs),
    /// Copy a run's latest checkpoint into a shipped-expert directory (assets/experts/<name>).
    Ship(ship::ShipArgs),
}

fn main() -> Result<()> {
    match Cli::parse().command {
        Command::Bench(args) => bench::run(&args),
        Command::Pipeline(args) => pipeline::run(&args),
        Command::Train(args) => train::train(&args),
        Command::Eval(args) => train::eval(&args),
        Command::Evaluate(args) => evaluate::run(&args),
        Command::Plot(args) => plot::run(&args),
        Command::Study(args) => study::run(&args),
        Command::SelectStates(args) => select_states::run(&args),
        Command::Play(args) => play::run(&args),
        Command::RecordReference(args) => play::record(&args),
        Command::Ship(args) => ship::run(&args),
    }
}
