//! Acceptance tests of the simulated quadruped (issue 5).

use std::path::PathBuf;
use std::sync::Arc;

use mes_env::Env;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;

use super::faults::FaultKind;
use super::tasks::Stand;
use super::*;

pub(crate) fn reward_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/rewards").join(name)
}

fn stand_env(config: QuadrupedConfig) -> QuadrupedEnv {
    QuadrupedEnv::new(config, Box::new(Stand::new(&reward_path("stand.toml"), 0.0).unwrap())).unwrap()
}

fn tilt(m: &Measurement) -> f64 {
    (-m.gravity[2]).clamp(-1.0, 1.0).acos()
}

#[test]
fn it_stands_ten_seconds_at_a_steady_height_without_tilt() {
    for joint_model in [JointModel::Impulse, JointModel::Multibody] {
        let config = QuadrupedConfig {
            physics: PhysicsConfig { joint_model, ..PhysicsConfig::default() },
            episode_s: 10.0,
            ..QuadrupedConfig::default()
        };
        let mut env = stand_env(config);
        env.reset(Some(1));
        let (mut lo, mut hi, mut max_tilt) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
        for k in 0..250 {
            let s = env.step(&[0.0; 12]);
            assert!(!s.terminated && !s.info.unstable, "{joint_model:?} step {k}");
            assert_eq!(s.truncated, k == 249);
            // The first second settles the 1 cm drop.
            if k >= 25 {
                let m = env.measurement();
                lo = lo.min(m.base_pos[2]);
                hi = hi.max(m.base_pos[2]);
                max_tilt = max_tilt.max(tilt(m));
            }
        }
        assert!(hi - lo < 0.02 && (lo - env.nominal_height()).abs() < 0.03, "{joint_model:?}: height {lo}..{hi}");
        assert!(max_tilt < 1f64.to_radians(), "{joint_model:?}: tilt {max_tilt} rad");
    }
}

#[test]
fn standing_foot_forces_carry_the_weight() {
    let mut env = stand_env(QuadrupedConfig::default());
    env.reset(Some(2));
    let mut sum = 0.0;
    for k in 0..75 {
        env.step(&[0.0; 12]);
        if k >= 50 {
            sum += env.measurement().foot_force.iter().sum::<f64>();
        }
    }
    let mg = env.model().total_mass() * 9.81;
    let mean = sum / 25.0;
    assert!((mean - mg).abs() < 0.05 * mg, "feet carry {mean} N, m g = {mg} N");
    assert!(env.measurement().foot_contact.iter().all(|&c| c));
    assert_eq!(env.measurement().contacts, ContactSummary::default());
}

/// A task that starts wherever it is told.
#[derive(Debug)]
struct StartAt {
    states: Vec<RobotState>,
    names: Vec<Arc<str>>,
}

impl Task for StartAt {
    fn name(&self) -> &str {
        "start_at"
    }
    fn term_names(&self) -> &[Arc<str>] {
        &self.names
    }
    fn max_reward(&self) -> f64 {
        0.0
    }
    fn initial_state(&mut self, _: &mut ChaCha8Rng, ctx: &ResetContext<'_>) -> RobotState {
        let mut s = if self.states.len() > 1 { self.states.remove(0) } else { self.states[0].clone() };
        if s.q == [0.0; 12] {
            s.q = *ctx.nominal_q;
        }
        s
    }
    fn evaluate(&mut self, _: &Measurement, _: &mut [f64]) -> Outcome {
        Outcome::default()
    }
}

fn state(pose: Pose, linvel: Vector) -> RobotState {
    RobotState { base_pose: pose, base_linvel: linvel, base_angvel: Vector::ZERO, q: [0.0; 12], qdot: [0.0; 12] }
}

fn start_at(config: QuadrupedConfig, states: Vec<RobotState>) -> QuadrupedEnv {
    QuadrupedEnv::new(config, Box::new(StartAt { states, names: Vec::new() })).unwrap()
}

#[test]
fn dropped_on_its_side_it_comes_to_rest() {
    let side =
        Pose::from_parts(Vector::new(0.0, 0.0, 0.3 + 0.2), Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2));
    let mut env = start_at(QuadrupedConfig::default(), vec![state(side, Vector::ZERO)]);
    env.reset(Some(3));
    for k in 0..100 {
        let s = env.step(&[0.0; 12]);
        assert!(!s.info.unstable, "exploded at step {k}");
    }
    let m = env.measurement();
    let speed = m.lin_vel.iter().map(|v| v * v).sum::<f64>().sqrt();
    let spin = m.ang_vel.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!(speed < 0.05 && spin < 0.1, "still moving: {speed} m/s, {spin} rad/s");
    assert!(m.base_pos[2] > 0.05 && m.base_pos[2] < 0.5, "height {}", m.base_pos[2]);
    assert_ne!(m.contacts.non_foot_links_on_scene, 0, "lying on its side, links touch the ground");
}

#[test]
fn an_exploding_episode_ends_flagged_and_does_not_poison_the_next() {
    let stand = state(Pose::translation(0.0, 0.0, 0.45), Vector::ZERO);
    let blast = state(Pose::translation(0.0, 0.0, 0.45), Vector::new(0.0, 0.0, 1e6));
    let mut env = start_at(QuadrupedConfig::default(), vec![blast, stand.clone()]);
    env.reset(Some(4));
    let s = env.step(&[0.0; 12]);
    assert!(s.terminated && s.info.unstable && s.obs.iter().all(|x| x.is_finite()));
    assert!(env.step(&[0.0; 12]).info.unstable, "stepping a dead episode stays terminal");
    let nan = env.step(&[f32::NAN; 12]);
    assert!(nan.terminated && nan.info.unstable);

    let mut fresh = start_at(QuadrupedConfig::default(), vec![stand]);
    assert_eq!(env.reset(Some(5)), fresh.reset(Some(5)));
    for _ in 0..10 {
        assert_eq!(env.step(&[0.1; 12]), fresh.step(&[0.1; 12]));
    }
}

#[test]
fn absurd_gains_end_the_episode_instead_of_panicking() {
    let mut config = QuadrupedConfig::default();
    config.control.gains = mes_pd::PdGains { kp: 1e5, kd: 1e3 };
    config.randomisation.torque_limit = Some([10.0, 10.0]);
    config.control.action_filter = mes_pd::FilterConfig { order: 1, cutoff_hz: 150.0 };
    let mut env = stand_env(config);
    env.reset(Some(0));
    let mut ended = false;
    for k in 0..50 {
        let a = if k % 2 == 0 { [1.0; 12] } else { [-1.0; 12] };
        let s = env.step(&a);
        assert!(s.obs.iter().all(|x| x.is_finite()));
        if s.info.unstable {
            ended = s.terminated;
            break;
        }
    }
    assert!(ended, "1e5 N m/rad with 1e3 N m s/rad at 400 Hz must blow up and be caught");
}

#[test]
fn same_seed_same_actions_same_trajectory() {
    let config = QuadrupedConfig {
        randomisation: RandomisationConfig { preset: "training".into(), ..RandomisationConfig::default() },
        pushes: PushConfig { magnitude: [10.0, 30.0], interval_s: [0.5, 1.0] },
        ..QuadrupedConfig::default()
    };
    let run = || {
        let mut env = stand_env(config.clone());
        let mut out = vec![env.reset(Some(9))];
        for k in 0..60 {
            let a: Vec<f32> = (0..12).map(|j| ((k * 7 + j * 3) as f32 * 0.37).sin() * 0.5).collect();
            out.push(env.step(&a).obs);
        }
        out
    };
    assert_eq!(run(), run());
}

#[test]
fn randomised_masses_and_friction_lie_in_the_chosen_ranges() {
    let config = QuadrupedConfig {
        randomisation: RandomisationConfig { preset: "testing".into(), ..RandomisationConfig::default() },
        ..QuadrupedConfig::default()
    };
    let r = Randomisation::testing();
    let mut env = stand_env(config);
    let mut frictions = Vec::new();
    for episode in 0..5 {
        env.reset(Some(episode));
        env.step(&[0.0; 12]);
        let w = env.world();
        let d = env.dynamics().clone();
        for i in 0..env.model().link_names().len() {
            let (mass, _) = w.link_mass(i);
            let scale = mass / w.nominal_link_mass(i);
            assert!((r.mass[0] - 1e-4..=r.mass[1] + 1e-4).contains(&scale), "link {i}: mass scale {scale}");
            assert!((scale - d.mass_scale[i]).abs() < 1e-4);
        }
        let mu = w.robot_friction() / 0.7;
        assert!((r.friction[0] - 1e-4..=r.friction[1] + 1e-4).contains(&mu), "friction scale {mu}");
        assert!(
            d.torque_limit
                .iter()
                .all(|t| (r.torque_limit[0] * 40.0 - 1e-9..=r.torque_limit[1] * 40.0 + 1e-9).contains(t))
        );
        frictions.push(mu);
    }
    assert!(frictions.windows(2).any(|w| w[0] != w[1]), "each episode draws anew");
}

#[test]
fn each_sensor_fault_changes_exactly_its_channels() {
    let kinds = [FaultKind::Noise { std: 0.5 }, FaultKind::Zero, FaultKind::Uniform { low: -3.0, high: 3.0 }];
    for kind in kinds {
        let faulty = QuadrupedConfig {
            faults: FaultConfig {
                sensor: vec![SensorFault { var: "joint_vel".into(), channels: vec![1, 7], kind }],
                actuator: Vec::new(),
            },
            ..QuadrupedConfig::default()
        };
        let (mut a, mut b) = (stand_env(QuadrupedConfig::default()), stand_env(faulty));
        a.reset(Some(1));
        b.reset(Some(1));
        let cols = a.catalogue().range("joint_vel").unwrap();
        let faulted = [cols.start + 1, cols.start + 7];
        for _ in 0..5 {
            let (x, y) = (a.step(&[0.2; 12]).obs, b.step(&[0.2; 12]).obs);
            for c in 0..x.len() {
                if faulted.contains(&c) {
                    assert_ne!(x[c], y[c], "{kind:?}: column {c} should change");
                } else {
                    assert_eq!(x[c], y[c], "{kind:?}: column {c} should not change");
                }
            }
        }
    }
}

#[test]
fn each_actuator_fault_changes_exactly_its_joints() {
    let kinds = [FaultKind::Noise { std: 0.3 }, FaultKind::Zero, FaultKind::Uniform { low: -1.0, high: 1.0 }];
    for kind in kinds {
        let config = QuadrupedConfig {
            faults: FaultConfig { sensor: Vec::new(), actuator: vec![ActuatorFault { joints: vec![2, 9], kind }] },
            ..QuadrupedConfig::default()
        };
        let mut env = stand_env(config);
        env.reset(Some(1));
        for _ in 0..3 {
            env.step(&[0.5; 12]);
            let applied = env.applied_action();
            for (j, &a) in applied.iter().enumerate() {
                if j == 2 || j == 9 {
                    assert_ne!(a, 0.5, "{kind:?}: joint {j}");
                } else {
                    assert_eq!(a, 0.5, "{kind:?}: joint {j}");
                }
            }
            if kind == FaultKind::Zero {
                assert_eq!((applied[2], applied[9]), (0.0, 0.0));
            }
        }
    }
}

#[test]
fn pushes_move_the_base() {
    let config = QuadrupedConfig {
        pushes: PushConfig { magnitude: [60.0, 60.0], interval_s: [0.2, 0.2] },
        ..QuadrupedConfig::default()
    };
    let mut env = stand_env(config);
    let mut calm = stand_env(QuadrupedConfig::default());
    env.reset(Some(1));
    calm.reset(Some(1));
    let mut max_speed = [0.0f64; 2];
    for _ in 0..10 {
        env.step(&[0.0; 12]);
        calm.step(&[0.0; 12]);
        for (s, e) in max_speed.iter_mut().zip([&env, &calm]) {
            let v = e.measurement().lin_vel;
            *s = s.max((v[0] * v[0] + v[1] * v[1]).sqrt());
        }
    }
    // 60 N s on 30 kg: up to 2 m/s at the instant of the push.
    assert!(max_speed[0] > max_speed[1] + 1.0, "{max_speed:?}");
}

#[test]
fn the_env_passes_check_env_and_selects_by_name() {
    let mut env = stand_env(QuadrupedConfig::default());
    mes_env::check_env(&mut env, 7).unwrap();
    mes_env::check_catalogue(&env).unwrap();
    assert_eq!(env.catalogue().dim(), 68);
    let config = QuadrupedConfig {
        observation: ObservationConfig {
            vars: vec!["gravity".into(), "joint_pos".into()],
            ..ObservationConfig::default()
        },
        ..QuadrupedConfig::default()
    };
    let mut env = stand_env(config);
    assert_eq!(env.reset(Some(0)).len(), 15);
    assert_eq!(mes_env::Catalogue::layout(&env).names().collect::<Vec<_>>(), ["gravity", "joint_pos"]);
}

#[test]
fn bad_configs_name_the_field_and_value() {
    let err = QuadrupedConfig::from_toml_str(
        "[physics]\nsubsteps = 2\njoint_model = \"impulse\"\nfriction = 0.7\nfoo = 1",
        "q.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("q.toml") && err.contains("foo"), "{err}");
    let mut c = QuadrupedConfig::default();
    c.physics.substeps = 0;
    assert!(c.validate().unwrap_err().to_string().contains("physics.substeps"));
    let mut c = QuadrupedConfig::default();
    c.randomisation.preset = "wild".into();
    let err = c.validate().unwrap_err().to_string();
    assert!(err.contains("randomisation.preset") && err.contains("wild"), "{err}");
    let mut c = QuadrupedConfig::default();
    c.observation.vars = vec!["joint_pos".into(), "joint_accel".into()];
    let err =
        QuadrupedEnv::new(c, Box::new(Stand::new(&reward_path("stand.toml"), 0.0).unwrap())).unwrap_err().to_string();
    assert!(err.contains("joint_accel"), "{err}");
    let mut c = QuadrupedConfig::default();
    c.faults.sensor.push(SensorFault { var: "joint_vel".into(), channels: vec![12], kind: FaultKind::Zero });
    let err =
        QuadrupedEnv::new(c, Box::new(Stand::new(&reward_path("stand.toml"), 0.0).unwrap())).unwrap_err().to_string();
    assert!(err.contains("faults.sensor[0].channels") && err.contains("12"), "{err}");
}

#[test]
fn slippery_and_plank_scenes_build() {
    for scene in [
        Scene::Planks { count: 20, max_height: 0.05, seed: 1 },
        Scene::Slippery { start: 0.5, length: 2.0, friction_ratio: 0.2 },
    ] {
        let mut env = stand_env(QuadrupedConfig { scene, ..QuadrupedConfig::default() });
        env.reset(Some(0));
        for _ in 0..10 {
            assert!(!env.step(&[0.0; 12]).info.unstable);
        }
    }
}

#[test]
fn the_baseline_controller_trots_forward_for_twenty_seconds() {
    let mut env = stand_env(QuadrupedConfig { episode_s: 20.0, ..QuadrupedConfig::default() });
    let mut trot = BaselineTrot::new(env.model(), TrotConfig::default()).unwrap();
    env.reset(Some(0));
    trot.reset();
    for k in 0..500 {
        let q = trot.targets(env.measurement());
        let a: Vec<f32> = env.action_for_targets(&q).iter().map(|&a| a.clamp(-1.0, 1.0) as f32).collect();
        let s = env.step(&a);
        let m = env.measurement();
        let fell = m.base_pos[2] < 0.25 || m.contacts.non_foot_links_on_scene != 0 || m.contacts.self_collision;
        assert!(!fell && !s.terminated, "fell at step {k}: {m:?}");
    }
    let m = env.measurement();
    let v = m.base_pos[0] / m.time_s;
    assert!(v >= 0.3, "forward velocity {v} m/s");
    assert!(m.roll_pitch.iter().all(|a| a.abs() < 0.2), "{:?}", m.roll_pitch);
}

fn world(joint_model: JointModel) -> World {
    let model = QuadrupedModel::load(QuadrupedModel::default_path()).unwrap();
    World::new(&model, &PhysicsConfig { joint_model, ..PhysicsConfig::default() }, &Scene::Flat, 1.0 / 400.0).unwrap()
}

#[test]
fn impulse_and_multibody_joints_agree_on_a_moving_reset() {
    let mut s = state(Pose::translation(0.0, 0.0, 0.8), Vector::new(0.3, 0.0, 0.0));
    s.base_angvel = Vector::new(0.2, 0.1, 0.0);
    s.q = [0.1, 0.6, -1.2, -0.1, 0.8, -1.0, 0.0, 0.5, -1.4, 0.2, 0.7, -1.1];
    s.qdot = [0.5, 4.0, -4.0, -0.5, 2.0, 1.0, 0.0, -3.0, 3.0, 1.0, 0.0, -2.0];
    let mut qdot = [[0.0; 12]; 2];
    for (k, model) in [JointModel::Impulse, JointModel::Multibody].into_iter().enumerate() {
        let mut w = world(model);
        w.set_state(&s);
        let mut q = [0.0; 12];
        w.joint_state(&mut q, &mut qdot[k]);
        for i in 0..12 {
            assert!((q[i] - s.q[i]).abs() < 1e-5 && (qdot[k][i] - s.qdot[i]).abs() < 1e-3, "{model:?} joint {i}");
        }
        w.step();
        w.joint_state(&mut q, &mut qdot[k]);
    }
    for i in 0..12 {
        assert!((qdot[0][i] - qdot[1][i]).abs() < 0.3, "joint {i}: impulse {} vs multibody {}", qdot[0][i], qdot[1][i]);
    }
}

#[test]
fn pushes_act_on_both_joint_models() {
    for model in [JointModel::Impulse, JointModel::Multibody] {
        let mut w = world(model);
        w.set_state(&state(Pose::translation(0.0, 0.0, 2.0), Vector::ZERO));
        w.push_base(Vector::new(30.0, 0.0, 0.0));
        for _ in 0..5 {
            w.apply_joint_torques(&[0.0; 12]);
            w.step();
        }
        let (v, _) = w.base_velocity();
        assert!(v.x > 0.5, "{model:?}: {v:?}");
    }
}

#[test]
fn feet_are_where_the_kinematics_put_them_right_after_a_reset() {
    let mut env = stand_env(QuadrupedConfig::default());
    env.reset(Some(0));
    let model = env.model().clone();
    let fk = kinematics::foot_positions_in_base(&model, env.nominal_q());
    for (leg, p) in env.measurement().foot_pos.iter().enumerate() {
        for k in 0..3 {
            assert!((p[k] - fk[leg][k]).abs() < 1e-4, "leg {leg}: {p:?} vs {:?}", fk[leg]);
        }
    }
}

#[test]
fn self_collision_is_flagged_for_overlapping_legs_only() {
    let mut w = world(JointModel::Impulse);
    // HAA 0.25 rad inwards on every leg (left legs inward is negative) stays clear;
    // at 0.4 rad the left and right feet meet under the base.
    let mut s = state(Pose::translation(0.0, 0.0, 1.0), Vector::ZERO);
    s.q = [-0.25, 0.6, -1.2, 0.25, 0.6, -1.2, -0.25, 0.6, -1.2, 0.25, 0.6, -1.2];
    w.set_state(&s);
    w.step();
    assert!(!w.contacts().self_collision, "the stance range must not self-collide");
    // The left front and left hind feet meeting under the base (4 cm apart,
    // 3 cm radius each).
    let model = QuadrupedModel::load(QuadrupedModel::default_path()).unwrap();
    let (lf, lh) = (kinematics::LegGeometry::new(&model, 0).unwrap(), kinematics::LegGeometry::new(&model, 2).unwrap());
    s.q[..3].copy_from_slice(&lf.inverse([0.02, 0.19, -0.35]));
    s.q[6..9].copy_from_slice(&lh.inverse([-0.02, 0.19, -0.35]));
    w.set_state(&s);
    w.step();
    assert!(w.contacts().self_collision, "crossed legs must be flagged");
}

#[test]
fn curriculum_stages_apply_by_epoch() {
    let config = QuadrupedConfig {
        randomisation: RandomisationConfig { preset: "testing".into(), ..RandomisationConfig::default() },
        curriculum: vec![
            CurriculumStage {
                from_epoch: 0,
                push_magnitude: None,
                randomisation_scale: Some(0.0),
                regularisation_scale: Some(0.0),
            },
            CurriculumStage {
                from_epoch: 3,
                push_magnitude: Some([5.0, 5.0]),
                randomisation_scale: Some(1.0),
                regularisation_scale: Some(1.0),
            },
        ],
        ..QuadrupedConfig::default()
    };
    let mut env = stand_env(config);
    let reg = |env: &mut QuadrupedEnv| {
        env.reset(Some(0));
        let s = env.step(&[0.3; 12]);
        s.info.reward_terms.iter().filter(|(n, _)| n.contains("reg_")).map(|(_, v)| *v).sum::<f64>()
    };
    env.begin_epoch(1);
    env.reset(Some(4));
    assert_eq!(env.dynamics().friction, 0.7, "stage 0: nominal dynamics");
    assert_eq!(reg(&mut env), 0.0, "stage 0: no regularisation reward");
    env.begin_epoch(3);
    env.reset(Some(4));
    assert_ne!(env.dynamics().friction, 0.7, "stage 1: randomised");
    assert_eq!(env.config().pushes.magnitude, [5.0, 5.0]);
    assert!(reg(&mut env) > 0.0);
    let stage = |from_epoch| CurriculumStage {
        from_epoch,
        push_magnitude: None,
        randomisation_scale: None,
        regularisation_scale: None,
    };
    let bad = QuadrupedConfig { curriculum: vec![stage(2), stage(1)], ..QuadrupedConfig::default() };
    assert!(bad.validate().unwrap_err().to_string().contains("curriculum[1].from_epoch"));
}

#[test]
fn a_resumed_curriculum_lands_where_an_uninterrupted_one_is() {
    let stage = |from_epoch, push: Option<[f64; 2]>, reg| CurriculumStage {
        from_epoch,
        push_magnitude: push,
        randomisation_scale: None,
        regularisation_scale: reg,
    };
    let config = QuadrupedConfig {
        pushes: PushConfig { magnitude: [1.0, 2.0], interval_s: [1.0, 2.0] },
        curriculum: vec![
            stage(0, Some([3.0, 4.0]), Some(0.5)),
            stage(2, None, Some(1.0)),
            stage(4, Some([7.0, 8.0]), None),
        ],
        ..QuadrupedConfig::default()
    };
    let mut straight = stand_env(config.clone());
    for epoch in 0..4 {
        straight.begin_epoch(epoch);
    }
    let mut resumed = stand_env(config);
    resumed.begin_epoch(3);
    assert_eq!(straight.config().pushes, resumed.config().pushes);
    assert_eq!(resumed.config().pushes.magnitude, [3.0, 4.0], "stage 1 leaves the pushes of stage 0");
    assert_eq!(straight.reset(Some(1)), resumed.reset(Some(1)));
    assert_eq!(straight.step(&[0.2; 12]), resumed.step(&[0.2; 12]));
}
