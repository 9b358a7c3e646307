//! Fuzzes the reward config parser (`Reward::from_toml_str`, `Reward::load`)
//! with mutations of the shipped `configs/rewards/*.toml`: no panic, every
//! failure an error naming the file, and every accepted config a reward that
//! is finite where it is best (zero residual, all conditions met).
//! `MES_FUZZ_CASES` sets the case count (see `support/mutate.rs`).

use super::mutate;

use std::path::{Path, PathBuf};

use mes_reward::{ImitationInputs, Kernel, Reward, TermInput};

fn configs() -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/rewards");
    ["locomotion.toml", "gait_recovery.toml", "stand.toml"]
        .iter()
        .map(|f| std::fs::read(dir.join(f)).unwrap())
        .collect()
}

/// What must hold of every reward a config is accepted as.
fn check_accepted(r: &Reward) {
    for t in r.task().terms() {
        if let Kernel::Rbf { kappa } | Kernel::OneSidedRbf { kappa } = t.kernel() {
            assert!(kappa.is_finite() && kappa > 0.0, "term `{}`: kappa {kappa} accepted", t.name());
        }
    }
    let scales = [r.task_scale(), r.imitation_scale(), r.max_total()];
    assert!(scales.iter().all(|s| s.is_finite()), "scales {scales:?} accepted");
    let zero = [0.0; 3];
    let task: Vec<TermInput<'_>> = r
        .task()
        .terms()
        .iter()
        .map(|t| match t.kernel() {
            Kernel::Indicator => TermInput::Indicator(true),
            _ => TermInput::Residual { desired: &zero, current: &zero },
        })
        .collect();
    let contact = [true; 4];
    let imitation = ImitationInputs {
        q_ref: &zero,
        q: &zero,
        qdot_ref: &zero,
        qdot: &zero,
        eef_ref: &zero,
        eef: &zero,
        contact_ref: &contact,
        contact: &contact,
    };
    let mut out = r.breakdown();
    let best = r.evaluate(&task, r.imitation().map(|_| &imitation), &mut out).expect("inputs fit");
    assert!(best.is_finite(), "best reward {best} of an accepted config");
}

#[test]
fn fuzz_reward_config() {
    let seeds = configs();
    let dir = std::env::temp_dir().join(format!("mes-fuzz-reward-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file: PathBuf = dir.join("fuzz.toml");
    mutate::run(
        "reward-toml",
        mutate::cases(3000),
        "fuzz.toml",
        |rng| {
            let seed = &seeds[rand::RngExt::random_range(rng, 0..seeds.len())];
            mutate::mutate_all(rng, seed)
        },
        |bytes| {
            // Text goes through the parser; bytes that are not UTF-8 through `load`, as a user's file would.
            let reward = match std::str::from_utf8(bytes) {
                Ok(text) => Reward::from_toml_str(text, Path::new("fuzz.toml")),
                Err(_) => {
                    std::fs::write(&file, bytes).unwrap();
                    Reward::load(&file)
                }
            };
            let reward = reward.map_err(|e| e.to_string())?;
            check_accepted(&reward);
            Ok(())
        },
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
