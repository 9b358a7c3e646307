//! Fuzzes resuming a run (`mes_sac::Trainer::resume`) from a checkpoint one
//! of whose files is mutated: the optimiser file (Adam moments, step counts,
//! the temperature), the replay-buffer file and `state.json` (counters,
//! generator state). The files come from a real two-epoch Pendulum run with
//! small networks. No panic, no hang, every failure an error naming the
//! file; a checkpoint that is accepted trains on.
//!
//! `tests/it/fuzz/nn.rs` fuzzes the safetensors container these files use;
//! this reaches what is read out of it (names, shapes, counts, metadata).

use std::path::{Path, PathBuf};

use mes_pipeline::{RunConfig, train_run};
use mes_sac::{Trainer, resolve_checkpoint};

use super::mutate;

struct Run {
    config: RunConfig,
    out: PathBuf,
    checkpoint: PathBuf,
}

fn run(tag: &str) -> Run {
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let mut config = RunConfig::load(&root.join("configs/pendulum.toml")).unwrap();
    config.sac.hidden = vec![8, 8];
    config.sac.buffer_size = 500;
    config.sac.batch_size = 16;
    config.sac.learning_starts = 50;
    config.train.epochs = 2;
    config.train.steps_per_epoch = 100;
    config.train.eval_episodes = 1;
    config.train.checkpoint_replay = true;
    config.train.progress = false;
    config.train.threads = 1;
    let out = std::env::temp_dir().join(format!("mes-fuzz-ck-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    train_run(&config, &out, false).unwrap();
    let checkpoint = resolve_checkpoint(&out).unwrap();
    Run { config, out, checkpoint }
}

fn resume(r: &Run) -> Result<Trainer, String> {
    let c = &r.config;
    let (env, eval_env) = (c.make_env().unwrap(), c.make_env().unwrap());
    Trainer::resume(c.sac.clone(), c.train.clone(), env, eval_env, &r.out, c.to_toml()).map_err(|e| e.to_string())
}

/// Mutates `file` of the checkpoint for each case (the original restored
/// after), resumes, and trains one more epoch from what is accepted.
fn fuzz(file: &str, focus_header: bool, default_cases: usize) {
    let r = run(file.split('.').next().unwrap());
    let path = r.checkpoint.join(file);
    let original = std::fs::read(&path).unwrap();
    // A safetensors file is an 8-byte length, the JSON header, then data.
    let header =
        if focus_header { 8 + u64::from_le_bytes(original[..8].try_into().unwrap()) as usize } else { original.len() };
    assert!(resume(&r).is_ok(), "the unmutated checkpoint resumes");
    mutate::run(
        &format!("checkpoint-{file}"),
        mutate::cases(default_cases),
        file,
        |rng| mutate::mutate(rng, &original, 0..header),
        |bytes| {
            std::fs::write(&path, bytes).unwrap();
            let result = resume(&r).and_then(|mut t| {
                // Accepted: it must train on (one more epoch, no checkpoint written).
                // (These messages do not name the file: the harness flags them.)
                let row = t.run_epoch().map_err(|e| format!("accepted, then training failed: {e}"))?;
                match row.eval_return_mean {
                    Some(x) if x.is_finite() => Ok(()),
                    other => Err(format!("accepted, but the next epoch evaluates to {other:?}")),
                }
            });
            std::fs::write(&path, &original).unwrap();
            result
        },
    );
    std::fs::remove_dir_all(&r.out).unwrap();
}

#[test]
fn fuzz_checkpoint_optimiser_file() {
    fuzz("optim.safetensors", true, 300);
}

#[test]
fn fuzz_checkpoint_replay_file() {
    fuzz("replay.safetensors", true, 300);
}

#[test]
fn fuzz_checkpoint_state_file() {
    fuzz("state.json", false, 300);
}
