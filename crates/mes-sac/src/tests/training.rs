//! The trainer on Pendulum-v1: exact resumption, learning, and failures.

use std::path::{Path, PathBuf};

use mes_env::{Env, Pendulum};
use mes_nn::Module;

use crate::{ActorKind, SacConfig, SacError, TrainConfig, Trainer, Variant};

pub(super) fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mes-sac-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

pub(super) fn env() -> Box<dyn Env> {
    Box::new(Pendulum::v1())
}

pub(super) fn small(variant: Variant, actor: ActorKind) -> (SacConfig, TrainConfig) {
    let sac = SacConfig { variant, actor, hidden: vec![32, 32], batch_size: 64, ..SacConfig::default() };
    let train = TrainConfig {
        seed: 3,
        epochs: 4,
        steps_per_epoch: 200,
        eval_episodes: 2,
        progress: false,
        ..TrainConfig::default()
    };
    (sac, train)
}

pub(super) fn trainer(cfg: &(SacConfig, TrainConfig), out: &Path) -> Trainer {
    Trainer::new(cfg.0.clone(), cfg.1.clone(), env(), env(), out, String::new()).unwrap()
}

/// Every parameter, the temperature and the counters, as raw bits.
pub(super) fn fingerprint(t: &Trainer) -> Vec<u32> {
    let s = t.sac();
    let mut bits: Vec<u32> = s.actor().params().iter().flat_map(|p| p.data().iter().map(|x| x.to_bits())).collect();
    for net in [&s.q1, &s.q2] {
        bits.extend(net.params().iter().flat_map(|p| p.data().iter().map(|x| x.to_bits())));
    }
    if let Some((v, vt)) = &s.v {
        bits.extend(v.params().iter().chain(vt.params().iter()).flat_map(|p| p.data().iter().map(|x| x.to_bits())));
    }
    // CrossQ's running statistics (none for the other variants).
    for net in [&s.q1, &s.q2] {
        bits.extend(net.buffers().iter().flat_map(|p| p.data().iter().map(|x| x.to_bits())));
    }
    bits.push(s.alpha().to_bits() as u32);
    bits.push(s.updates() as u32);
    bits
}

#[test]
fn logs_hold_each_epoch_once_after_a_kill_between_log_and_checkpoint() {
    let cfg = small(Variant::ValueNet, ActorKind::Mlp);
    let straight_dir = tmp("log-straight");
    trainer(&cfg, &straight_dir).run().unwrap();
    let epochs = |d: &Path| -> Vec<String> {
        let text = std::fs::read_to_string(d.join("log.csv")).unwrap();
        text.lines().skip(1).map(|l| l.split(',').next().unwrap().to_owned()).collect()
    };
    let jsonl_rows = |d: &Path| std::fs::read_to_string(d.join("log.jsonl")).unwrap().lines().count();
    // Killed after epoch 3 was logged but before its checkpoint (every 2 epochs).
    let dir = tmp("log-killed");
    let mut first = trainer(&(cfg.0.clone(), TrainConfig { epochs: 2, ..cfg.1.clone() }), &dir);
    first.run().unwrap();
    first.run_epoch().unwrap();
    drop(first);
    assert_eq!(epochs(&dir), ["1", "2", "3"]);
    let mut resumed = Trainer::resume(cfg.0.clone(), cfg.1.clone(), env(), env(), &dir, String::new()).unwrap();
    resumed.run().unwrap();
    assert_eq!(epochs(&dir), ["1", "2", "3", "4"], "epoch 3 logged once");
    assert_eq!(jsonl_rows(&dir), 4);
    assert_eq!(epochs(&straight_dir), epochs(&dir));
    // A fresh run into a directory whose run never checkpointed starts its logs anew.
    let stale = tmp("log-stale");
    trainer(&(cfg.0.clone(), TrainConfig { epochs: 1, checkpoint_every: 0, ..cfg.1.clone() }), &stale)
        .run_epoch()
        .unwrap();
    trainer(&cfg, &stale).run().unwrap();
    assert_eq!(epochs(&stale), ["1", "2", "3", "4"]);
    assert_eq!(jsonl_rows(&stale), 4);
    for d in [straight_dir, dir, stale] {
        std::fs::remove_dir_all(&d).unwrap();
    }
}

#[test]
fn two_epochs_resume_two_epochs_equals_four_straight() {
    for (variant, actor) in [
        (Variant::ValueNet, ActorKind::Mlp),
        (Variant::TwinQ, ActorKind::Mlp),
        (Variant::TwinQ, ActorKind::Mela { experts: 2 }),
        (Variant::CrossQ, ActorKind::Mlp),
    ] {
        let cfg = small(variant, actor);
        let straight_dir = tmp("straight");
        let mut straight = trainer(&cfg, &straight_dir);
        straight.run().unwrap();

        let split_dir = tmp("split");
        let mut first = trainer(&(cfg.0.clone(), TrainConfig { epochs: 2, ..cfg.1.clone() }), &split_dir);
        first.run().unwrap();
        drop(first);
        let mut resumed =
            Trainer::resume(cfg.0.clone(), cfg.1.clone(), env(), env(), &split_dir, String::new()).unwrap();
        assert_eq!(resumed.epoch(), 2);
        resumed.run().unwrap();
        assert_eq!(resumed.epoch(), 4);
        assert!(fingerprint(&straight) == fingerprint(&resumed), "{variant:?}/{actor:?}: resumed run differs");
        let logs = |d: &Path| std::fs::read_to_string(d.join("log.csv")).unwrap();
        let strip_wall = |s: String| -> Vec<String> {
            s.lines()
                .map(|l| {
                    l.split(',')
                        .enumerate()
                        .filter(|(i, _)| *i != 2 && *i != 11)
                        .map(|(_, c)| c)
                        .collect::<Vec<_>>()
                        .join(",")
                })
                .collect()
        };
        assert_eq!(strip_wall(logs(&straight_dir)), strip_wall(logs(&split_dir)), "the logs differ beyond timings");
        std::fs::remove_dir_all(&straight_dir).unwrap();
        std::fs::remove_dir_all(&split_dir).unwrap();
    }
}

#[test]
fn a_short_run_clearly_beats_the_random_policy() {
    let (sac, train) = small(Variant::TwinQ, ActorKind::Mlp);
    let sac = SacConfig { hidden: vec![64, 64], batch_size: 128, ..sac };
    let train = TrainConfig { epochs: 5, steps_per_epoch: 1000, eval_episodes: 5, eval_every: 5, ..train };
    let out = tmp("learn");
    let mut t = Trainer::new(sac, train, env(), env(), &out, String::new()).unwrap();
    let before = t.evaluate(5).0;
    let last = t.run().unwrap().unwrap();
    let after = last.eval_return_mean.unwrap();
    eprintln!("eval return: untrained {before:.1}, after 5k steps {after:.1}");
    assert!(after > -1000.0 && after > before + 400.0, "no clear improvement: {before:.1} -> {after:.1}");
    let csv = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(header.starts_with("epoch,env_steps,wall_s,eval_return_mean,eval_return_std,train_return_mean,q_loss,v_loss,pi_loss,alpha,entropy,updates_per_s"));
    assert!(header.ends_with("reward_angle,reward_velocity,reward_torque"), "{header}");
    assert_eq!(std::fs::read_to_string(out.join("log.jsonl")).unwrap().lines().count(), 5);
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn an_exploding_run_stops_with_the_epoch_update_and_loss() {
    let (sac, train) = small(Variant::ValueNet, ActorKind::Mlp);
    let sac = SacConfig { lr: 1e30, ..sac };
    let out = tmp("explode");
    let mut t = Trainer::new(sac, TrainConfig { epochs: 3, ..train }, env(), env(), &out, String::new()).unwrap();
    let err = t.run().unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, SacError::NonFinite { .. }), "{text}");
    assert!(text.contains("epoch") && text.contains("update"), "{text}");
    assert!(!out.join("checkpoints/latest").exists() || t.epoch() > 0, "a checkpoint was written for a broken epoch");
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn bad_configs_name_the_field_and_value() {
    let err = SacConfig { gamma: 1.0, ..SacConfig::default() }.validate().unwrap_err().to_string();
    assert!(err.contains("sac.gamma") && err.contains('1'), "{err}");
    let err = SacConfig { tau: 0.0, ..SacConfig::default() }.validate().unwrap_err().to_string();
    assert!(err.contains("sac.tau"), "{err}");
    let err = SacConfig { actor: ActorKind::Mela { experts: 0 }, ..SacConfig::default() }.validate().unwrap_err();
    assert!(err.to_string().contains("sac.actor.experts"), "{err}");
    let err = TrainConfig { steps_per_epoch: 0, ..TrainConfig::default() }.validate().unwrap_err().to_string();
    assert!(err.contains("train.steps_per_epoch"), "{err}");
    let parsed: Result<SacConfig, _> = toml::from_str("gama = 0.9");
    assert!(parsed.unwrap_err().to_string().contains("gama"));
    let parsed: SacConfig = toml::from_str("variant = \"twin_q\"\n[actor]\nkind = \"mela\"\nexperts = 2\n").unwrap();
    assert_eq!(parsed.actor, ActorKind::Mela { experts: 2 });
}

/// A run trained with the diversity discriminator is not resumed without
/// it (issue 26, item 4): refused before any work, its checkpoint kept.
#[test]
fn a_run_with_a_discriminator_resumes_only_with_its_hook() {
    use crate::{Discriminator, DiscriminatorConfig, DiversityHook};
    let (sac, train) = small(Variant::TwinQ, ActorKind::Mela { experts: 2 });
    let train = TrainConfig { epochs: 1, steps_per_epoch: 150, ..train };
    let hook = || {
        let disc =
            Discriminator::new(DiscriminatorConfig { hidden: vec![8], ..DiscriminatorConfig::default() }, 2, 2, 7)
                .unwrap();
        Box::new(DiversityHook::new(disc, vec![0, 1]).unwrap())
    };
    let dir = tmp("with-discriminator");
    let mut t = Trainer::new(sac.clone(), train.clone(), env(), env(), &dir, String::new()).unwrap();
    t.set_reward_hook(hook());
    t.run().unwrap();
    drop(t);
    let ck = dir.join("checkpoints/epoch-000001");
    assert!(ck.join("discriminator.safetensors").exists());
    let more = TrainConfig { epochs: 2, ..train };
    let err = Trainer::resume(sac.clone(), more.clone(), env(), env(), &dir, String::new()).unwrap_err().to_string();
    assert!(err.contains("discriminator") && err.contains("pipeline"), "{err}");
    assert!(ck.join("discriminator.safetensors").exists(), "the refused resume swept the checkpoint");
    let mut t = Trainer::new(sac, more, env(), env(), &dir, String::new()).unwrap();
    t.set_reward_hook(hook());
    t.restore().unwrap();
    t.run().unwrap();
    assert_eq!(t.epoch(), 2);
    std::fs::remove_dir_all(&dir).unwrap();
}
