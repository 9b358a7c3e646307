//! The shared action mapping, the observation scaling and the joint
//! positions handed to the smoothness loss (issue "Locomotion experts").

use std::path::PathBuf;
use std::sync::Arc;

use mes_env::{Catalogue as _, Env};

use super::kinematics::foot_positions_in_base;
use super::tasks::{GaitRecovery, Trot};
use super::*;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn reference() -> Arc<Reference> {
    Arc::new(Reference::load(&root().join("assets/quadruped/trot_reference.csv")).unwrap())
}

/// The joint targets action `a` commands, clamped to the joint limits as the PD loop does.
fn targets(model: &QuadrupedModel, c: &ControlConfig, a: &[f64; 12]) -> [f64; 12] {
    let q = ActionMap::new(c, model).targets(a);
    std::array::from_fn(|i| q[i].clamp(model.joints()[i].lower, model.joints()[i].upper))
}

#[test]
fn one_action_box_covers_the_reference_trot_and_feet_above_the_hips() {
    let model = QuadrupedModel::load(QuadrupedModel::default_path()).unwrap();
    let c = ControlConfig::default();
    // Lying on its back the robot needs a foot above the hip plane (body +z)
    // to touch the ground; the old box (0.4, 0.8, 0.8) kept every foot at
    // least 0.129 m below it.
    let grid = [-1.0, -0.5, 0.0, 0.5, 1.0];
    let mut highest = [f64::NEG_INFINITY; 4];
    for &hfe in &grid {
        for &kfe in &grid {
            let a: [f64; 12] = std::array::from_fn(|i| [0.0, hfe, kfe][i % 3]);
            let feet = foot_positions_in_base(&model, &targets(&model, &c, &a));
            for leg in 0..4 {
                let hip_z = model.joints()[3 * leg].origin.translation.z as f64;
                highest[leg] = highest[leg].max(feet[leg][2] - hip_z);
            }
        }
    }
    for (leg, h) in highest.iter().enumerate() {
        assert!(*h > 0.15, "leg {leg}: a foot reaches only {h:.3} m above the hip plane");
    }
    let old = ControlConfig { action_scale: [0.4, 0.8, 0.8], haa_inward_scale: 0.4, ..c.clone() };
    let old_highest = (0..25)
        .map(|k| {
            let a: [f64; 12] = std::array::from_fn(|i| [0.0, grid[k / 5], grid[k % 5]][i % 3]);
            foot_positions_in_base(&model, &targets(&model, &old, &a))[0][2]
                - model.joints()[0].origin.translation.z as f64
        })
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(old_highest < 0.0, "the old box should not reach: {old_highest}");
    // The reference trot needs only a small part of the box, so trotting keeps resolution.
    let map = ActionMap::new(&c, &model);
    for f in reference().frames() {
        let a = map.action(&f.q);
        for (i, a) in a.iter().enumerate() {
            assert!(a.abs() < 0.5, "reference phase {}: joint {i} needs action {a}", f.phase);
        }
    }
}

fn trot_env(vars: &[&str]) -> QuadrupedEnv {
    let mut config = QuadrupedConfig { episode_s: 4.0, ..QuadrupedConfig::default() };
    config.observation.vars = vars.iter().map(|v| v.to_string()).collect();
    let task = Trot::new(&super::tests::reward_path("locomotion.toml"), reference()).unwrap();
    QuadrupedEnv::new(config, Box::new(task)).unwrap()
}

#[test]
fn observations_are_scaled_to_order_one() {
    let mut env = trot_env(&[]);
    let model = env.model().clone();
    let mut trot = BaselineTrot::new(&model, TrotConfig::default()).unwrap();
    let layout = env.layout().clone();
    let mut obs = env.reset(Some(3));
    let mut peak = vec![0.0f32; obs.len()];
    for _ in 0..100 {
        let s = env.step(&trot.act(&env));
        assert!(!s.terminated, "the baseline trots");
        obs = s.obs;
        for (p, o) in peak.iter_mut().zip(&obs) {
            *p = p.max(o.abs());
        }
    }
    // Raw, joint velocities reach ~10 rad/s, torques ~40 N m, foot forces ~150 N.
    for name in layout.names() {
        let max = layout.range(name).unwrap().map(|c| peak[c]).fold(0.0, f32::max);
        assert!(max < 3.0, "{name}: |column| reaches {max}");
    }
    // Joint positions are offsets from the nominal stance (the observation is
    // the PD loop's filtered measurement, so within a filter lag of the true q;
    // the stance's HFE 0.6 and KFE -1.2 rad would show far outside).
    let q = env.measurement().q;
    let nominal = *env.nominal_q();
    for (k, c) in layout.range("joint_pos").unwrap().enumerate() {
        assert!((obs[c] as f64 - (q[k] - nominal[k])).abs() < 0.2, "joint {k}: {} vs {}", obs[c], q[k]);
    }
}

#[test]
fn the_smoothness_joint_positions_are_those_the_action_was_chosen_on() {
    // Eq. 5 pulls mu(s_t) towards q_t; the step's info must carry q_t, not q_{t+1}.
    let mut env = trot_env(&["joint_pos"]);
    let map = *env.action_map();
    let mut obs = env.reset(Some(1));
    let mut moved = 0;
    for k in 0..20 {
        let a: Vec<f32> = (0..12).map(|i| if (k / 5 + i) % 2 == 0 { 0.3 } else { -0.3 }).collect();
        let s = env.step(&a);
        // Observed joint positions are offsets from the stance: back to rad, then to action units.
        let units = |o: &[f32]| map.action(&std::array::from_fn(|i| o[i] as f64 + map.nominal()[i]));
        let (before_all, after_all) = (units(&obs), units(&s.obs));
        for i in 0..12 {
            let (before, after) = (before_all[i], after_all[i]);
            let q = s.info.joint_pos_action_units[i] as f64;
            assert!((q - before).abs() < 1e-5, "step {k} joint {i}: info {q}, q_t {before}, q_t+1 {after}");
            if (after - before).abs() > 1e-3 {
                moved += 1;
            }
        }
        obs = s.obs;
    }
    assert!(moved > 100, "the joints must move for the test to tell q_t from q_t+1 ({moved})");
}

#[test]
fn gait_recovery_uses_the_same_action_mapping_as_the_trot() {
    let trot = trot_env(&[]);
    let task = GaitRecovery::new(&super::tests::reward_path("gait_recovery.toml")).unwrap();
    let rec = QuadrupedEnv::new(QuadrupedConfig::default(), Box::new(task)).unwrap();
    let q = [0.3; 12];
    assert_eq!(trot.action_for_targets(&q), rec.action_for_targets(&q));
    assert_eq!(trot.action_space(), rec.action_space());
}
