//! `cargo xtask`: the project's commands. The alias in `.cargo/config.toml`
//! always builds this in release mode.

mod bench;
mod cli;
mod evaluate;
mod gate_trace;
mod pipeline;
mod play;
mod play_dual_arm;
mod plot;
mod policy;
mod replay;
mod report;
mod select_states;
mod ship;
mod study;
mod train;
mod tsne;

#[cfg(test)]
mod experts_tests;
#[cfg(test)]
mod replay_tests;
#[cfg(test)]
mod safety_tests;
#[cfg(test)]
mod train_tests;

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
    /// The behaviour network's weights over a supine-start episode of a MES policy (Figure 11 top).
    GateTrace(gate_trace::GateTraceArgs),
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
    /// t-SNE of the experts' activations in MES policies, with silhouette scores (Figure 15).
    Tsne(tsne::TsneArgs),
    /// Copy a run's latest checkpoint into a shipped-expert directory (assets/experts/<name>).
    Ship(ship::ShipArgs),
}

fn main() -> Result<()> {
    quiet_on_a_closed_pipe();
    match Cli::parse().command {
        Command::Bench(args) => bench::run(&args),
        Command::Pipeline(args) => pipeline::run(&args),
        Command::Train(args) => train::train(&args),
        Command::Eval(args) => train::eval(&args),
        Command::Evaluate(args) => evaluate::run(&args),
        Command::GateTrace(args) => gate_trace::run(&args),
        Command::Plot(args) => plot::run(&args),
        Command::Study(args) => study::run(&args),
        Command::SelectStates(args) => select_states::run(&args),
        Command::Play(args) => play::run(&args),
        Command::RecordReference(args) => play::record(&args),
        Command::Ship(args) => ship::run(&args),
        Command::Tsne(args) => tsne::run(&args),
    }
}

/// A closed pipe (`cargo xtask gate-trace ... | head`) ends the process
/// quietly, as it ends `ls`: Rust ignores SIGPIPE, so without this every
/// `println!` after the reader left panics with "failed printing to
/// stdout: Broken pipe".
fn quiet_on_a_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: first thing in main, before any other thread exists; it only
    // restores the signal's default disposition.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(test)]
mod cli_tests {
    use clap::Parser;

    use super::*;

    fn parse_error(args: &[&str]) -> String {
        match Cli::try_parse_from(std::iter::once("xtask").chain(args.iter().copied())) {
            Ok(_) => panic!("{args:?} parsed"),
            Err(e) => e.to_string(),
        }
    }

    /// A negative seed names the problem instead of "unexpected argument".
    #[test]
    fn a_negative_seed_is_refused_as_a_seed() {
        for args in [
            &["play", "--controller", "baseline-trot", "--seed", "-1"][..],
            &["train", "--config", "configs/pendulum.toml", "--seed", "-1"],
            &["evaluate", "--checkpoint", "x", "--suite", "trot", "--seed", "-3"],
            &["pipeline", "--seed", "-1"],
        ] {
            let err = parse_error(args);
            assert!(err.contains("is not a seed") && err.contains("18446744073709551615"), "{args:?}: {err}");
        }
        assert!(Cli::try_parse_from(["xtask", "play", "--controller", "baseline-trot", "--seed", "7"]).is_ok());
    }

    /// Negative durations and counts reach the commands' own checks instead
    /// of clap's "unexpected argument".
    #[test]
    fn negative_numbers_are_values_not_flags() {
        let err = parse_error(&["eval", "--checkpoint", "x", "--episodes", "-1"]);
        assert!(err.contains("`-1` is not a count"), "{err}");
        let Command::Play(args) =
            Cli::try_parse_from(["xtask", "play", "--controller", "baseline-trot", "--seconds", "-5"]).unwrap().command
        else {
            panic!("play")
        };
        let err = play::run(&args).unwrap_err().to_string();
        assert!(err.contains("--seconds -5") && err.contains("(0, 3600]"), "{err}");
        let Command::RecordReference(args) =
            Cli::try_parse_from(["xtask", "record-reference", "--settle", "-1", "--out", "r.csv"]).unwrap().command
        else {
            panic!("record-reference")
        };
        let err = play::record(&args).unwrap_err().to_string();
        assert!(err.contains("--settle -1"), "{err}");
    }

    /// `--settle` at or past `--seconds` blames the two flags, before simulating.
    #[test]
    fn record_reference_checks_settle_against_seconds() {
        let Command::RecordReference(args) =
            Cli::try_parse_from(["xtask", "record-reference", "--seconds", "3", "--settle", "5", "--out", "r.csv"])
                .unwrap()
                .command
        else {
            panic!("record-reference")
        };
        let err = play::record(&args).unwrap_err().to_string();
        assert!(err.contains("--settle 5") && err.contains("--seconds 3"), "{err}");
    }
}
