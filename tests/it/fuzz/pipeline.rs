//! Fuzzes the run-config and pipeline-file parsers of mes-pipeline
//! (`RunConfig::parse`, `PipelineConfig::load`) with mutations of the
//! shipped `configs/experts/trot.toml`, `configs/pendulum.toml` and
//! `configs/pipeline/robust_mela.toml`: no panic, every failure an error
//! naming the file, and every accepted run config builds its env.

use std::path::Path;

use mes_pipeline::{PipelineConfig, RunConfig};

use super::mutate;

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

#[test]
fn fuzz_run_config() {
    let seeds: Vec<Vec<u8>> = ["configs/experts/trot.toml", "configs/pendulum.toml"]
        .iter()
        .map(|f| std::fs::read(root().join(f)).unwrap())
        .collect();
    // Each accepted quadruped config loads the URDF and builds an env: a few ms a case.
    mutate::run(
        "run-config",
        mutate::cases(1000),
        "fuzz.toml",
        |rng| {
            let seed = &seeds[rand::RngExt::random_range(rng, 0..seeds.len())];
            mutate::mutate_all(rng, seed)
        },
        |bytes| {
            let text = std::str::from_utf8(bytes).map_err(|e| format!("fuzz.toml: {e}"))?;
            let config = RunConfig::parse(text, Path::new("fuzz.toml")).map_err(|e| e.to_string())?;
            config.make_env().map_err(|e| format!("fuzz.toml: accepted but no env: {e}"))?;
            Ok(())
        },
    );
}

#[test]
fn fuzz_pipeline_file() {
    let seed = std::fs::read(root().join("configs/pipeline/robust_mela.toml")).unwrap();
    let dir = std::env::temp_dir().join(format!("mes-fuzz-pipeline-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("fuzz.toml");
    mutate::run(
        "pipeline-toml",
        mutate::cases(1000),
        "fuzz.toml",
        |rng| mutate::mutate_all(rng, &seed),
        |bytes| {
            std::fs::write(&file, bytes).unwrap();
            PipelineConfig::load(&file).map(|_| ()).map_err(|e| e.to_string())
        },
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
