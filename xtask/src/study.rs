//! `cargo xtask study`: several configs times several seeds, then the
//! learning curves and a summary table: one command per result in
//! docs/RESULTS.md.
//!
//! Runs go to `<out>/<config name>-s<seed>`; a run that already has a
//! checkpoint is resumed (a finished one returns at once), so an
//! interrupted study continues where it stopped.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::plot::{self, PlotArgs};
use crate::train;
use mes_pipeline::RunConfig;

#[derive(clap::Args)]
pub struct StudyArgs {
    /// Run configs (repeat the flag for several).
    #[arg(long = "config", required = true)]
    configs: Vec<PathBuf>,
    /// Seeds 0..N-1.
    #[arg(long, default_value_t = 5)]
    seeds: u64,
    #[arg(long)]
    out: PathBuf,
    /// Env steps at which the summary reports the evaluation return (besides the last).
    #[arg(long, default_value_t = 10_000)]
    checkpoint_steps: u64,
}

pub fn run(args: &StudyArgs) -> Result<()> {
    // Every config is read and validated before the first run starts.
    let configs = args
        .configs
        .iter()
        .map(|p| {
            let name = p.file_stem().map_or("run".into(), |s| s.to_string_lossy().into_owned());
            Ok((name, RunConfig::load(p)?))
        })
        .collect::<Result<Vec<_>>>()?;
    // Runs are named by the config's file name: two configs of one name
    // (configs/experts/trot.toml, configs/locomotion/trot.toml) would share
    // their run directories, one trained and reported twice.
    for (i, (name, _)) in configs.iter().enumerate() {
        if let Some(j) = configs[..i].iter().position(|(n, _)| n == name) {
            anyhow::bail!(
                "--config {} and --config {} share the name {name:?}, which names their runs ({name}-s<seed>): copy one under another name",
                args.configs[j].display(),
                args.configs[i].display()
            );
        }
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    for seed in 0..args.seeds {
        for (name, config) in &configs {
            let out = args.out.join(format!("{name}-s{seed}"));
            let resume = out.join("checkpoints/latest").exists();
            let mut config = config.clone();
            config.train.seed = seed;
            config.train.progress = false;
            if !resume {
                mes_sac::run_dir::claim(&out, "run", false)?;
                std::fs::write(out.join("config.toml"), config.to_toml())?;
            } else {
                config = RunConfig::load(&out.join("config.toml"))?;
            }
            // One line per run; the summary table comes at the end.
            train::run(config, &out, resume, crate::report::Output { json: true })
                .with_context(|| format!("run {}", out.display()))?;
        }
    }
    plot::run(&PlotArgs {
        runs: args.out.clone(),
        out: args.out.join("curves"),
        filter: None,
        title: "deterministic evaluation return (10 episodes)".into(),
        column: "eval_return_mean".into(),
    })?;
    let names: Vec<&str> = configs.iter().map(|(n, _)| n.as_str()).collect();
    let summary = summarise(&args.out, &names, args.seeds, args.checkpoint_steps)?;
    std::fs::write(args.out.join("summary.md"), &summary)?;
    print!("{summary}");
    Ok(())
}

/// One row per config: the evaluation return of every seed at
/// `at_steps` and at the end, and their means.
fn summarise(dir: &Path, names: &[&str], seeds: u64, at_steps: u64) -> Result<String> {
    let mut md =
        format!("| config | seed | eval return at {at_steps} steps | final eval return | final steps | wall s |\n");
    md.push_str("|---|---|---|---|---|---|\n");
    for name in names {
        let (mut at, mut last) = (Vec::new(), Vec::new());
        for seed in 0..seeds {
            let log = dir.join(format!("{name}-s{seed}/log.csv"));
            let text = std::fs::read_to_string(&log).with_context(|| format!("reading {}", log.display()))?;
            let rows: Vec<Vec<String>> =
                text.lines().skip(1).map(|l| l.split(',').map(String::from).collect()).collect();
            let num = |row: &[String], i: usize| row.get(i).and_then(|c| c.parse::<f64>().ok());
            let at_row = rows.iter().find(|r| num(r, 1) == Some(at_steps as f64));
            let end = rows.last().with_context(|| format!("{}: no epochs", log.display()))?;
            let a = at_row.and_then(|r| num(r, 3));
            let l = num(end, 3);
            at.extend(a);
            last.extend(l);
            let fmt = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.1}"));
            writeln!(
                md,
                "| {name} | {seed} | {} | {} | {} | {} |",
                fmt(a),
                fmt(l),
                fmt(num(end, 1)),
                fmt(num(end, 2))
            )?;
        }
        let mean = |v: &[f64]| {
            if v.is_empty() { "-".to_string() } else { format!("{:.1}", v.iter().sum::<f64>() / v.len() as f64) }
        };
        let worst = last.iter().copied().fold(f64::INFINITY, f64::min);
        writeln!(md, "| **{name}** | mean | **{}** | **{}** (worst seed {worst:.1}) | | |", mean(&at), mean(&last))?;
    }
    Ok(md)
}
