//! Acceptance tests of the locomotion tasks (issue 6).

use std::path::PathBuf;
use std::sync::Arc;

use mes_env::Env;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::quadruped::reference::Reference;
use crate::quadruped::{
    BaselineTrot, Measurement, QuadrupedConfig, QuadrupedEnv, QuadrupedModel, ResetContext, RobotState, Task,
    TrotConfig, play,
};

pub(super) fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

pub(super) fn reward(name: &str) -> PathBuf {
    root().join("configs/rewards").join(name)
}

pub(super) fn reference() -> Arc<Reference> {
    Arc::new(Reference::load(&root().join("assets/quadruped/trot_reference.csv")).unwrap())
}

fn tasks() -> Vec<Box<dyn Task>> {
    vec![
        Box::new(Stand::new(&reward("stand.toml"), 0.2).unwrap()),
        Box::new(GaitRecovery::new(&reward("gait_recovery.toml")).unwrap()),
        Box::new(Trot::new(&reward("locomotion.toml"), reference()).unwrap()),
        Box::new(
            RobustLocomotion::new(&reward("gait_recovery.toml"), &reward("locomotion.toml"), reference(), 0.5).unwrap(),
        ),
    ]
}

fn env(task: Box<dyn Task>) -> QuadrupedEnv {
    QuadrupedEnv::new(QuadrupedConfig { episode_s: 4.0, ..QuadrupedConfig::default() }, task).unwrap()
}

#[test]
fn every_task_passes_check_env_and_keeps_rewards_in_bounds() {
    for task in tasks() {
        let name = task.name().to_owned();
        let max = task.max_reward();
        let mut e = env(task);
        mes_env::check_env(&mut e, 3).unwrap_or_else(|err| panic!("{name}: {err}"));
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for episode in 0..3 {
            e.reset(Some(episode));
            for _ in 0..100 {
                let a: Vec<f32> = (0..12).map(|_| rng.random_range(-1.0..=1.0)).collect();
                let s = e.step(&a);
                assert!((0.0..=max + 1e-9).contains(&s.reward), "{name}: reward {} outside [0, {max}]", s.reward);
                let sum: f64 = s.info.reward_terms.iter().map(|(_, v)| v).sum();
                assert!((sum - s.reward).abs() < 1e-9, "{name}: terms sum to {sum}, reward {}", s.reward);
                assert_eq!(s.info.reward_terms.len(), e.task().term_names().len());
                if s.terminated || s.truncated {
                    break;
                }
            }
        }
    }
}

/// The mean imitation reward over its maximum, from `settle` steps after a
/// reference start to 8 s (or the fall).
fn imitation_score(seed: u64, settle: usize, act: &mut dyn FnMut(&QuadrupedEnv) -> Vec<f32>) -> f64 {
    let trot = Trot::new(&reward("locomotion.toml"), reference()).unwrap();
    let probe = trot.clone();
    let mut e =
        QuadrupedEnv::new(QuadrupedConfig { episode_s: 6.0, ..QuadrupedConfig::default() }, Box::new(trot)).unwrap();
    let mut total = 0.0;
    let mut n = 0;
    for episode in 0..3 {
        e.reset(Some(seed + episode));
        for k in 0..200 {
            let s = e.step(&act(&e));
            let terms: Vec<f64> = s.info.reward_terms.iter().map(|(_, v)| *v).collect();
            if k >= settle {
                total += probe.imitation_fraction(&terms);
                n += 1;
            }
            if s.terminated {
                break;
            }
        }
    }
    total / n.max(1) as f64
}

#[test]
fn replaying_the_reference_trot_scores_high_and_random_actions_low() {
    let model = QuadrupedModel::load(QuadrupedModel::default_path()).unwrap();
    let mut trot = BaselineTrot::new(&model, TrotConfig::default()).unwrap();
    // 3 s to settle the controller's velocity integral after a reference start.
    let replay = imitation_score(10, 75, &mut |e| {
        if e.measurement().time_s == e.task().start_time_s() {
            trot.reset();
        }
        trot.act(e)
    });
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let random = imitation_score(10, 0, &mut |_| (0..12).map(|_| rng.random_range(-1.0..=1.0)).collect());
    eprintln!("imitation score: reference replay {replay:.3}, random actions {random:.3}");
    assert!(replay >= 0.9, "replaying the reference scores {replay} of the imitation maximum");
    assert!(random < 0.6 * replay, "random actions score {random}, the reference {replay}");
}

#[test]
fn gait_recovery_starts_prone_supine_and_on_a_side() {
    let mut e = env(Box::new(GaitRecovery::new(&reward("gait_recovery.toml")).unwrap()));
    let (mut prone, mut supine, mut side) = (0, 0, 0);
    for seed in 0..40 {
        e.reset(Some(seed));
        // The gravity vector in the body frame: (0, 0, -1) upright, (0, 0, 1) on the back.
        let g = e.measurement().gravity[2];
        if g < -0.99 {
            prone += 1;
        } else if g > 0.99 {
            supine += 1;
        } else if g.abs() < 0.01 && e.measurement().gravity[1].abs() > 0.99 {
            side += 1;
        } else {
            panic!("seed {seed}: gravity {:?} is neither prone, supine nor on a side", e.measurement().gravity);
        }
        let h = e.measurement().base_pos[2];
        assert!(h > 0.1 && h < 0.7, "seed {seed}: dropped from {h} m");
    }
    assert!(prone >= 8 && supine >= 8 && side >= 3, "{prone} prone, {supine} supine, {side} on a side");
}

#[test]
fn scripted_falls_end_locomotion_episodes() {
    let mut e = env(Box::new(Trot::new(&reward("locomotion.toml"), reference()).unwrap()));
    e.reset(Some(0));
    // Fold every leg: the base drops onto the ground.
    let collapse: Vec<f32> = (0..12)
        .map(|j| {
            if j % 3 == 0 {
                0.0
            } else if j % 3 == 1 {
                1.0
            } else {
                -1.0
            }
        })
        .collect();
    let mut ended = None;
    for k in 0..100 {
        if e.step(&collapse).terminated {
            ended = Some(k);
            break;
        }
    }
    let k = ended.expect("a collapse must terminate the trot episode");
    let m = e.measurement();
    assert!(locomotion_terminated(m), "terminated at step {k} with {m:?}");
    // The same fall does not end a gait-recovery episode: getting up is its job.
    let mut e = env(Box::new(GaitRecovery::new(&reward("gait_recovery.toml")).unwrap()));
    e.reset(Some(1));
    for _ in 0..50 {
        let s = e.step(&collapse);
        assert!(!s.terminated || e.measurement().contacts.self_collision);
    }
}

#[test]
fn robust_locomotion_switches_reward_at_the_thresholds() {
    let mut task =
        RobustLocomotion::new(&reward("gait_recovery.toml"), &reward("locomotion.toml"), reference(), 0.5).unwrap();
    let split = task.term_names().iter().position(|n| n.starts_with("locomotion.")).unwrap();
    let mut terms = vec![0.0; task.term_names().len()];
    let model = QuadrupedModel::load(QuadrupedModel::default_path()).unwrap();
    let ctx = ResetContext {
        model: &model,
        nominal_q: &[0.0, 0.6, -1.2].repeat(4).try_into().unwrap(),
        nominal_height: 0.44,
    };
    // Even a reference-frame start sets the recovery reward's targets.
    let reference_start =
        (0..100).find(|&seed| task.initial_state(&mut ChaCha8Rng::seed_from_u64(seed), &ctx).q[1] != 0.0);
    assert!(reference_start.is_some());
    let mut m = Measurement { gravity: [0.0, 0.0, -1.0], ..Default::default() };
    let mut active = |m: &Measurement| {
        let out = task.evaluate(m, &mut terms);
        let (gr, loco) = terms.split_at(split);
        assert!((gr.iter().sum::<f64>() + loco.iter().sum::<f64>() - out.reward).abs() < 1e-9);
        match (gr.iter().any(|&t| t != 0.0), loco.iter().any(|&t| t != 0.0)) {
            (true, false) => "recovery",
            (false, true) => "locomotion",
            other => panic!("both or neither reward active: {other:?}"),
        }
    };
    m.base_pos[2] = 0.41;
    assert_eq!(active(&m), "locomotion");
    m.base_pos[2] = 0.39;
    assert_eq!(active(&m), "recovery");
    m.base_pos[2] = 0.45;
    m.roll_pitch = [19f64.to_radians(), 0.0];
    assert_eq!(active(&m), "locomotion");
    m.roll_pitch = [21f64.to_radians(), 0.0];
    assert_eq!(active(&m), "recovery");
    m.roll_pitch = [0.0, -21f64.to_radians()];
    assert_eq!(active(&m), "recovery");
}

#[test]
fn the_baseline_plays_through_the_trot_task_from_reference_starts() {
    let model = QuadrupedModel::load(QuadrupedModel::default_path()).unwrap();
    let mut trot = BaselineTrot::new(&model, TrotConfig::default()).unwrap();
    let mut e = env(Box::new(Trot::new(&reward("locomotion.toml"), reference()).unwrap()));
    let (summary, _) = play(&mut e, 5, 3.5, &mut |e, _| trot.act(e));
    assert!(!summary.fell && summary.forward_velocity_mean > 0.2, "{summary:?}");
}

#[test]
fn task_configs_resolve_paths_and_reject_unknown_fields() {
    let c: TaskConfig = toml::from_str(
        "kind = \"trot\"\nreward = \"configs/rewards/locomotion.toml\"\nreference = \"assets/quadruped/trot_reference.csv\"",
    )
    .unwrap();
    assert_eq!(c.build(&root()).unwrap().name(), "trot");
    let err = toml::from_str::<TaskConfig>("kind = \"stand\"\nreward = \"x\"\nrewrd = \"y\"").unwrap_err().to_string();
    assert!(err.contains("rewrd"), "{err}");
    let c = TaskConfig::Trot {
        reward: "configs/rewards/stand.toml".into(),
        reference: "assets/quadruped/trot_reference.csv".into(),
    };
    let err = c.build(&root()).unwrap_err().to_string();
    assert!(err.contains("imitation"), "{err}");
    let c = TaskConfig::GaitRecovery { reward: "configs/rewards/missing.toml".into(), side_share: None };
    assert!(c.build(&root()).unwrap_err().to_string().contains("missing.toml"));
    let c = TaskConfig::GaitRecovery { reward: "configs/rewards/gait_recovery.toml".into(), side_share: Some(1.5) };
    let err = c.build(&root()).unwrap_err().to_string();
    assert!(err.contains("side_share") && err.contains("1.5"), "{err}");
}

/// The default side share draws the poses `Fallen::draw` always drew; a
/// larger one puts that share of the starts on a side.
#[test]
fn the_side_share_sets_how_many_starts_lie_on_a_side() {
    use super::rsi::{DEFAULT_SIDE_SHARE, Fallen};
    use rand::SeedableRng;
    let (mut a, mut b) = (ChaCha8Rng::seed_from_u64(4), ChaCha8Rng::seed_from_u64(4));
    for _ in 0..200 {
        assert_eq!(Fallen::draw(&mut a), Fallen::draw_with_sides(&mut b, DEFAULT_SIDE_SHARE));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let draws: Vec<Fallen> = (0..4000).map(|_| Fallen::draw_with_sides(&mut rng, 0.5)).collect();
    let share = |f: &dyn Fn(&Fallen) -> bool| draws.iter().filter(|d| f(d)).count() as f64 / draws.len() as f64;
    let side = share(&|d| matches!(d, Fallen::Side { .. }));
    let left = share(&|d| matches!(d, Fallen::Side { left: true }));
    let prone = share(&|d| matches!(d, Fallen::Prone));
    assert!(
        (side - 0.5).abs() < 0.03 && (left - 0.25).abs() < 0.03 && (prone - 0.25).abs() < 0.03,
        "{side} {left} {prone}"
    );
}

#[test]
fn fallen_starts_lie_on_the_ground_free_of_self_collision() {
    let mut e = env(Box::new(GaitRecovery::new(&reward("gait_recovery.toml")).unwrap()));
    let mut ended_at_once = 0;
    for seed in 0..30 {
        e.reset(Some(seed));
        let m = e.measurement();
        assert!(!m.contacts.self_collision, "seed {seed}: starts in self-collision");
        assert!(m.base_pos[2] < 0.3, "seed {seed}: base at {} m, standing on its legs", m.base_pos[2]);
        // Holding the start pose, the robot settles; a leg folding under the
        // weight into another within the first 40 ms is rare.
        let hold = e.action_for_targets(&m.q).map(|a| a.clamp(-1.0, 1.0) as f32);
        ended_at_once += e.step(&hold).terminated as usize;
    }
    assert!(ended_at_once <= 2, "{ended_at_once} of 30 fallen starts end at the first step");
}

#[test]
fn perturbed_stand_starts_keep_the_feet_above_the_ground() {
    let mut e = env(Box::new(Stand::new(&reward("stand.toml"), 0.2).unwrap()));
    for seed in 0..20 {
        e.reset(Some(seed));
        let m = e.measurement();
        let lowest = m.foot_pos.iter().map(|p| m.base_pos[2] + p[2]).fold(f64::INFINITY, f64::min);
        assert!(lowest > e.model().foot_radius() - 1e-3, "seed {seed}: a foot centre at {lowest} m");
    }
}

#[test]
fn a_reference_start_is_in_phase_with_its_frame() {
    let trot = Trot::new(&reward("locomotion.toml"), reference()).unwrap();
    let probe = trot.clone();
    let mut e = env(Box::new(trot));
    for seed in 0..5 {
        e.reset(Some(seed));
        let m = e.measurement();
        let period = probe.reference().period_s();
        let f = probe.reference().at(m.time_s / period);
        let angle = std::f64::consts::TAU * f.phase;
        assert!((m.phase[0] - angle.sin()).abs() < 1e-9 && (m.phase[1] - angle.cos()).abs() < 1e-9);
        for j in 0..12 {
            assert!((m.q[j] - f.q[j]).abs() < 1e-4, "seed {seed}, joint {j}");
        }
        for j in 0..12 {
            assert!((m.qdot[j] - f.qdot[j]).abs() < 1e-3, "seed {seed}, joint {j} velocity");
        }
    }
}

#[test]
fn reference_and_fallen_starts_are_deterministic() {
    let run = || {
        let task =
            RobustLocomotion::new(&reward("gait_recovery.toml"), &reward("locomotion.toml"), reference(), 0.5).unwrap();
        let mut e = env(Box::new(task));
        let mut out = Vec::new();
        for seed in 0..4 {
            out.push(e.reset(Some(seed)));
            for k in 0..20 {
                out.push(e.step(&[(k as f32 * 0.1).sin(); 12]).obs);
            }
        }
        out
    };
    assert_eq!(run(), run());
}

#[test]
fn the_robust_reward_never_pays_more_fallen_than_a_perfect_trot() {
    let task =
        RobustLocomotion::new(&reward("gait_recovery.toml"), &reward("locomotion.toml"), reference(), 0.5).unwrap();
    assert_eq!(task.max_reward(), 1.0);
    let mut e = env(Box::new(task));
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for seed in 0..6 {
        e.reset(Some(seed));
        for _ in 0..40 {
            let a: Vec<f32> = (0..12).map(|_| rng.random_range(-1.0..=1.0)).collect();
            let s = e.step(&a);
            if is_fallen(e.measurement()) {
                assert!(s.reward <= 0.5 + 1e-9, "fallen step earns {}", s.reward);
            }
            assert!((0.0..=1.0).contains(&s.reward));
            if s.terminated {
                break;
            }
        }
    }
}

/// Training starts half from reference frames and half fallen in every
/// pose; the evaluation starts are a quarter each prone, supine, side and
/// standing, never a reference frame.
#[test]
fn robust_starts_cover_every_fallen_pose_and_standing() {
    use super::RobustStarts;
    let model = QuadrupedModel::load(QuadrupedModel::default_path()).unwrap();
    let nominal_q: [f64; 12] = [0.0, 0.6, -1.2].repeat(4).try_into().unwrap();
    let ctx = ResetContext { model: &model, nominal_q: &nominal_q, nominal_height: 0.44 };
    let kind = |s: &RobotState| {
        let up = s.base_pose.rotation * rapier3d::prelude::Vector::new(0.0, 0.0, 1.0);
        if s.q == nominal_q {
            "standing"
        } else if s.base_linvel.x > 0.05 {
            "reference"
        } else if up.z > 0.7 {
            "prone"
        } else if up.z < -0.7 {
            "supine"
        } else {
            "side"
        }
    };
    for (starts, want) in [
        (RobustStarts::Training, vec!["prone", "reference", "side", "supine"]),
        (RobustStarts::Evaluation, vec!["prone", "side", "standing", "supine"]),
    ] {
        let mut task =
            RobustLocomotion::new(&reward("gait_recovery.toml"), &reward("locomotion.toml"), reference(), 0.5)
                .unwrap()
                .with_starts(starts);
        let mut seen: Vec<&str> =
            (0..80).map(|seed| kind(&task.initial_state(&mut ChaCha8Rng::seed_from_u64(seed), &ctx))).collect();
        seen.sort_unstable();
        seen.dedup();
        assert_eq!(seen, want, "{starts:?}");
    }
}
