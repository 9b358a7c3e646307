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
    let options = Options { profile: args.profile.clone(), seed: args.seed, reuse, tweak: None };
    let summary = Pipeline::from_config(config, &out, options)?.run()?;
    println!("{}", serde_json::to_string(&summary)?);
    Ok(())
}
