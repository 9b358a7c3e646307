//! `cargo xtask pipeline`: the two-stage MES pipeline of `mes-pipeline`
//! (`Pipeline`) from the command line.

use std::path::PathBuf;

use anyhow::{Result, bail};
use mes_pipeline::{Options, Pipeline, PipelineConfig};

#[derive(clap::Args)]
pub struct PipelineArgs {
    /// The pipeline file.
    #[arg(long, default_value = "configs/pipeline/robust_locomotion.toml")]
    config: PathBuf,
    /// Which `[profile.*]` of the file sets the run lengths.
    #[arg(long, default_value = "quick")]
    profile: String,
    /// Output directory (default: runs/pipeline-<profile>); an existing one resumes.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Use a finished run as an expert instead of training it: `NAME=RUN_DIR`.
    #[arg(long = "expert-run", value_parser = parse_reuse)]
    reuse: Vec<(String, PathBuf)>,
    /// Use shipped experts: `DIR/<expert name>` for every expert of the
    /// pipeline (e.g. `--experts assets/experts`); `--expert-run` wins.
    #[arg(long)]
    experts: Option<PathBuf>,
    /// Overrides every stage's `train.seed`.
    #[arg(long, value_parser = crate::cli::parse_seed, allow_hyphen_values = true)]
    seed: Option<u64>,
    #[command(flatten)]
    output: crate::report::Output,
}

fn parse_reuse(s: &str) -> Result<(String, PathBuf), String> {
    let (name, dir) = s.split_once('=').ok_or_else(|| format!("{s:?}: expected NAME=RUN_DIR"))?;
    Ok((name.to_string(), PathBuf::from(dir)))
}

pub fn run(args: &PipelineArgs) -> Result<()> {
    let config = PipelineConfig::load(&args.config)?;
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from(format!("runs/pipeline-{}", args.profile)));
    let mut reuse = args.reuse.clone();
    if let Some(dir) = &args.experts {
        for e in &config.expert {
            let d = dir.join(e.from.as_deref().unwrap_or(&e.name));
            if !d.join("state.json").exists() {
                bail!(
                    "--experts {}: no shipped expert {:?} ({} holds no state.json)",
                    dir.display(),
                    e.name,
                    d.display()
                );
            }
            if !reuse.iter().any(|(n, _)| n == &e.name) {
                reuse.push((e.name.clone(), d));
            }
        }
    }
    let mut options = Options::default();
    (options.profile, options.seed, options.reuse) = (args.profile.clone(), args.seed, reuse);
    let summary = Pipeline::from_config(config, &out, options)?.run()?;
    // `Pipeline::run` keeps the JSON as OUT/pipeline.json.
    crate::report::finish(args.output, &summary, &table(&summary, &out), None)
}

/// Each policy's stage-2 return, the gate's use of each expert, and where
/// the files are.
fn table(summary: &serde_json::Value, out: &std::path::Path) -> crate::report::Table {
    let episodes = summary["episodes"].as_u64().unwrap_or(0);
    let mut t = crate::report::Table::new(
        format!("MES pipeline: stage-2 task return over {episodes} held-out episodes"),
        &["policy", "return", "run"],
    );
    for r in summary["stage2_task_returns"].as_array().into_iter().flatten() {
        t.row(vec![
            r["policy"].as_str().unwrap_or("?").to_owned(),
            crate::report::mean_std(&r["return_mean"], &r["return_std"]),
            r["run"].as_str().unwrap_or("").to_owned(),
        ]);
    }
    if let Some(m) = summary["stage2_start"]["eval_return_mean"].as_f64() {
        t.note(format!("the synthesised policy before any stage-2 update: {m:.1}"));
    }
    if let Some(usage) = summary["gate_usage"]["experts"].as_array() {
        let parts: Vec<String> = usage
            .iter()
            .map(|u| {
                format!("{} {:.2}", u["expert"].as_str().unwrap_or("?"), u["alpha_mean"].as_f64().unwrap_or(f64::NAN))
            })
            .collect();
        t.note(format!("mean gate weight: {}", parts.join(", ")));
    }
    t.note(format!("both stages and pipeline.json (this summary as JSON) in {}", out.display()));
    t.note(format!(
        "watch it: cargo xtask play --checkpoint {} --html {}/replay.html",
        summary["stage2"]["out"].as_str().unwrap_or("<stage 2 run>"),
        out.display()
    ));
    t
}
