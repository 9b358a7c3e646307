//! The dual-arm envs against mes-env's invariants and the checks.

use std::path::Path;

use mes_env::{Catalogue, Env, check_catalogue, check_env};

use super::*;

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

fn env(task: DualArmTask) -> DualArmEnv {
    DualArmEnv::new(DualArmConfig { episode_s: 2.0, ..DualArmConfig::new(task, root()) }).unwrap()
}

const TASKS: [DualArmTask; 3] = [DualArmTask::Pregrasp, DualArmTask::Grasp, DualArmTask::Cooperative];

#[test]
fn every_task_passes_check_env_and_its_catalogue_covers_the_observation() {
    for task in TASKS {
        let mut e = env(task);
        check_env(&mut e, 3).unwrap_or_else(|err| panic!("{task:?}: {err}"));
        check_catalogue(&e).unwrap();
        assert_eq!(e.action_space().dim(), task.action_dim());
        assert_eq!(e.layout().range("prev_action").unwrap().len(), task.action_dim());
    }
}

#[test]
fn the_grasp_base_scene_passes_check_env_with_the_grasp_arm_on_the_block() {
    // The grasp arm stands on the support behind the box, facing the table.
    let cell = CellConfig { support: CellSupport::GraspBase, wall_height: 0.08, ..CellConfig::default() };
    let config =
        DualArmConfig { episode_s: 2.0, cell: cell.clone(), ..DualArmConfig::new(DualArmTask::Cooperative, root()) };
    let mut e = DualArmEnv::new(config).unwrap();
    check_env(&mut e, 2).unwrap();
    let (pre, grasp) = (
        ArmModel::load(root().join("assets/dual_arm/panda_pregrasp.urdf")).unwrap(),
        ArmModel::load(root().join("assets/dual_arm/panda_grasp.urdf")).unwrap(),
    );
    let built = Cell::new(&pre, &grasp, &cell, 1.0 / 400.0).unwrap();
    let base = built.base_pose(Side::Grasp);
    let expected = [0.0, cell.wall_y + cell.grasp_base_depth / 2.0, cell.wall_height];
    assert!(base.translation.to_array().iter().zip(expected).all(|(a, b)| (*a as f64 - b).abs() < 1e-6), "{base:?}");
    let forward = base.rotation * rapier3d::prelude::Vector::X;
    assert!((forward.y + 1.0).abs() < 1e-6, "the arm faces {forward:?}");
}

#[test]
fn an_exploding_simulation_ends_the_episode_as_unstable() {
    for task in TASKS {
        let mut e = env(task);
        e.reset(Some(3));
        let object = e.cell().object();
        // The box flung along the wall at 200 m/s (clear of both arms and the
        // pusher's ball): the cell's runaway check ends it, not a panic.
        e.cell_mut().physics_mut().bodies[object].set_linvel(rapier3d::prelude::Vector::new(200.0, 0.0, 0.0), true);
        let s = e.step(&vec![0.0; task.action_dim()]);
        assert!(s.terminated && s.info.unstable && s.reward == 0.0, "{task:?}: {:?}", s.info);
        assert!(s.obs.iter().all(|x| x.is_finite()), "{task:?}");
        e.reset(Some(4));
        assert!(!e.step(&vec![0.0; task.action_dim()]).info.unstable, "{task:?}: the next reset recovers");
    }
}

#[test]
fn a_standoff_start_puts_the_hand_where_the_scripted_approach_ends() {
    let config = |grasp_start| DualArmConfig {
        grasp_start,
        pitch_target_deg: 55.0,
        cell: CellConfig { wall_height: 0.08, ..CellConfig::default() },
        baseline: toml::from_str(
            &std::fs::read_to_string(root().join("configs/dual_arm/baseline/near_end.toml")).unwrap(),
        )
        .unwrap(),
        ..DualArmConfig::new(DualArmTask::Grasp, root())
    };
    let gap = |grasp_start| {
        let mut e = DualArmEnv::new(config(grasp_start)).unwrap();
        e.reset(Some(0));
        let m = e.measurement();
        let d: f64 = (0..3).map(|i| (m.grasp_tool[i] - m.grasp_goal[i]).powi(2)).sum::<f64>().sqrt();
        (d, e)
    };
    let (rest, _) = gap(GraspStart::Rest);
    let (standoff, mut e) = gap(GraspStart::Standoff);
    // 10 cm out along the approach, to within the PD's lag.
    assert!((standoff - 0.10).abs() < 0.02 && rest > 0.25, "rest {rest} m, standoff {standoff} m");
    // The scripted hand goes on from there and takes the box.
    let mut grasped = false;
    for _ in 0..150 {
        let a = e.scripted_action().unwrap();
        let s = e.step(&a);
        grasped |= e.measurement().finger_contact == [true, true];
        if s.terminated || s.truncated {
            break;
        }
    }
    assert!(grasped);
    let parsed: DualArmConfig =
        toml::from_str("task = \"grasp\"\nreward = \"configs/rewards/grasp.toml\"\ngrasp_start = \"standoff\"")
            .unwrap();
    assert_eq!(parsed.grasp_start, GraspStart::Standoff);
    assert!(toml::from_str::<DualArmConfig>("task = \"grasp\"\nreward = \"r\"\ngrasp_start = \"above\"").is_err());
}

#[test]
fn the_paper_state_spaces_are_in_the_catalogue() {
    let e = env(DualArmTask::Grasp);
    // S_grasp: 9 joint positions; S_pregrasp: 7 joint positions and the pitch.
    let (grasp, _) = e.layout().select(&["grasp_joint_pos", "finger_pos"]).unwrap();
    let (pregrasp, _) = e.layout().select(&["pregrasp_joint_pos", "object_pitch"]).unwrap();
    assert_eq!((grasp.dim(), pregrasp.dim()), (9, 8));
}

#[test]
fn terms_sum_to_the_reward_within_their_bounds_and_a_seed_fixes_the_trajectory() {
    for task in TASKS {
        let mut a = env(task);
        let mut b = env(task);
        let (oa, ob) = (a.reset(Some(11)), b.reset(Some(11)));
        assert_eq!(oa, ob, "{task:?}");
        let weights: Vec<f64> = {
            let r = mes_reward::Reward::load(&a.config().reward).unwrap();
            let total = r.task().max_total();
            r.task().terms().iter().map(|t| t.weight() / total).collect()
        };
        for k in 0..30 {
            let action: Vec<f32> = (0..task.action_dim()).map(|i| ((k * 7 + i * 3) % 11) as f32 / 5.0 - 1.0).collect();
            let (sa, sb) = (a.step(&action), b.step(&action));
            assert_eq!(sa, sb, "{task:?} step {k}");
            let sum: f64 = sa.info.reward_terms.iter().map(|(_, v)| v).sum();
            assert!((sum - sa.reward).abs() < 1e-12, "{task:?}: {sum} vs {}", sa.reward);
            for ((name, v), w) in sa.info.reward_terms.iter().zip(&weights) {
                assert!((0.0..=w + 1e-12).contains(v), "{task:?} {name} = {v} outside [0, {w}]");
            }
            assert!(sa.reward <= a.max_reward() + 1e-12);
            assert_eq!(sa.info.joint_pos_action_units.len(), task.action_dim());
            if sa.terminated || sa.truncated {
                break;
            }
        }
    }
}

#[test]
fn a_nan_action_ends_the_episode_as_unstable_and_the_next_reset_recovers() {
    for task in TASKS {
        let mut e = env(task);
        e.reset(Some(1));
        let mut action = vec![0.0; task.action_dim()];
        action[1] = f32::NAN;
        let s = e.step(&action);
        assert!(s.terminated && s.info.unstable && s.reward == 0.0, "{task:?}");
        assert!(e.step(&vec![0.0; task.action_dim()]).info.unstable, "{task:?}: stays over");
        e.reset(Some(1));
        assert!(!e.step(&vec![0.0; task.action_dim()]).info.unstable, "{task:?}");
    }
}

#[test]
fn the_grasp_task_starts_with_the_box_tilted_near_the_nominal_grasp_pose() {
    let nominal = DualArmConfig { randomisation_scale: 0.0, ..DualArmConfig::new(DualArmTask::Grasp, root()) };
    let mut e = DualArmEnv::new(nominal).unwrap();
    e.reset(Some(0));
    let m = e.measurement();
    assert!(m.pitch.to_degrees() > 40.0, "pitch {:.1} deg", m.pitch.to_degrees());
    let nominal = e.nominal_poses()[1].translation.vector;
    let goal = nalgebra_vec(m.grasp_goal);
    assert!((goal - nominal).norm() < 0.05, "p_d {goal:?} vs nominal {nominal:?}");
}

fn nalgebra_vec(v: [f64; 3]) -> rapier3d::prelude::nalgebra::Vector3<f64> {
    rapier3d::prelude::nalgebra::Vector3::from(v)
}

#[test]
fn holding_the_nominal_pusher_pose_earns_contact_and_the_pose_reads_back_as_the_action() {
    // Action 0 is 3 cm off the box's face; 5 cm towards the wall (+y)
    // presses the ball on the box.
    let config = DualArmConfig {
        randomisation_scale: 0.0,
        noise: SensorNoise::none(),
        ..DualArmConfig::new(DualArmTask::Pregrasp, root())
    };
    let mut e = DualArmEnv::new(config).unwrap();
    e.reset(Some(0));
    let push = [0.0, 0.05 / 0.15, 0.0, 0.0, 0.0, 0.0];
    let mut last = None;
    for _ in 0..50 {
        last = Some(e.step(&push));
    }
    let last = last.unwrap();
    assert!(e.measurement().pusher_contact, "{:?}", last.info.reward_terms);
    assert!((last.info.reward_terms[0].1 - 0.25).abs() < 1e-12, "contact pays w 1 of 4");
    // The compliant arm is held off its target by the box: within 4 cm
    // (0.27 action units) on each axis.
    let q_t = &last.info.joint_pos_action_units;
    for (k, (&q, &a)) in q_t.iter().zip(&push).take(3).enumerate() {
        assert!((q - a).abs() < 0.27, "axis {k}: {q_t:?}");
    }
}

#[test]
fn a_bad_reward_term_or_config_value_is_an_error_naming_it() {
    let dir = std::env::temp_dir().join(format!("mes-dual-arm-reward-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad.toml");
    std::fs::write(&file, "name = \"x\"\n[task]\nweight = 1.0\n[[task.terms]]\nname = \"base_height\"\nweight = 1.0\nkernel = \"rbf\"\ntolerance = 0.1\n").unwrap();
    let config = DualArmConfig { reward: file.clone(), ..DualArmConfig::new(DualArmTask::Pregrasp, root()) };
    let err = DualArmEnv::new(config).unwrap_err().to_string();
    assert!(err.contains("bad.toml") && err.contains("task.terms[0].name") && err.contains("base_height"), "{err}");
    let config = DualArmConfig { randomisation_scale: 2.0, ..DualArmConfig::new(DualArmTask::Grasp, root()) };
    let err = DualArmEnv::new(config).unwrap_err().to_string();
    assert!(err.contains("dual_arm.randomisation_scale") && err.contains('2'), "{err}");
}

#[test]
fn the_baseline_collides_nothing_and_randomised_cells_differ() {
    let (pre, grasp) = (
        ArmModel::load(root().join("assets/dual_arm/panda_pregrasp.urdf")).unwrap(),
        ArmModel::load(root().join("assets/dual_arm/panda_grasp.urdf")).unwrap(),
    );
    // Until the hand comes in (it then passes through the pusher's wrist).
    let (mut worst, mut tilt_steps) = (ArmCollisions::default(), 0);
    run_baseline(&pre, &grasp, &CellConfig::default(), BaselineConfig::default(), 8.0, &mut |cell, s| {
        let c = cell.arm_collisions();
        assert_eq!(c.between_arms, !cell.links_between_arms().is_empty());
        if matches!(s.phase, "reach" | "tilt") {
            tilt_steps += 1;
            worst.between_arms |= c.between_arms;
            worst.self_collision[0] |= c.self_collision[0];
            worst.self_collision[1] |= c.self_collision[1];
        }
    })
    .unwrap();
    assert!(tilt_steps > 50, "{tilt_steps}");
    assert_eq!(worst, ArmCollisions::default());
    let mut e = env(DualArmTask::Pregrasp);
    let starts: Vec<Vec<f32>> = (0..3).map(|s| e.reset(Some(s))).collect();
    assert!(starts[0] != starts[1] && starts[1] != starts[2]);
}

#[test]
fn the_test_scenes_build_rest_still_and_record() {
    let (pre, grasp) = (
        ArmModel::load(root().join("assets/dual_arm/panda_pregrasp.urdf")).unwrap(),
        ArmModel::load(root().join("assets/dual_arm/panda_grasp.urdf")).unwrap(),
    );
    for (object, support) in [
        (CellObject::Torus, CellSupport::Wall),
        (CellObject::Box, CellSupport::RoundWall),
        (CellObject::Torus, CellSupport::RoundWall),
        (CellObject::Box, CellSupport::GraspBase),
    ] {
        let config = CellConfig { object, support, ..CellConfig::default() };
        let (mut cell, _) = ready_cell(&pre, &grasp, &config).unwrap();
        let mass = cell.physics().bodies[cell.object()].mass() as f64;
        assert!((mass - config.box_mass).abs() < 1e-3 * config.box_mass, "{object:?}: {mass} kg");
        let start = cell.object_pose().translation;
        // Against the support, on the table: the bounding box's wall side at the wall.
        let extent = config.object_extent();
        assert!(
            (start.y as f64 + extent[1] / 2.0 - config.wall_y).abs() < 1e-6
                && (start.z as f64 - extent[2] / 2.0).abs() < 1e-6
        );
        for _ in 0..800 {
            cell.step();
        }
        let moved = (cell.object_pose().translation - start).length();
        assert!(moved < 1e-3, "{object:?} on {support:?} moved {moved} m in 2 s");
        let shapes = cell.recorder("scene", &[]).unwrap().finish().shapes.len();
        let expected = if object == CellObject::Torus { 12 } else { 1 };
        assert!(shapes >= expected + 2, "{object:?}: {shapes} shapes");
    }
}

#[test]
fn a_box_tipped_past_topple_deg_ends_the_episode() {
    // The grasp task's reset tilts the box past 45 deg: with the limit at
    // 45 the first step ends the episode, with the default (75) it does not.
    for (topple_deg, ends) in [(45.0, true), (75.0, false)] {
        let config =
            DualArmConfig { topple_deg, randomisation_scale: 0.0, ..DualArmConfig::new(DualArmTask::Grasp, root()) };
        let mut e = DualArmEnv::new(config).unwrap();
        e.reset(Some(0));
        let s = e.step(&[0.0; 8]);
        assert_eq!(s.terminated, ends, "topple_deg {topple_deg}: pitch {:.1} deg", e.measurement().pitch.to_degrees());
        assert!(!s.info.unstable);
    }
}

#[test]
fn a_cell_whose_draws_leave_the_valid_ranges_is_an_error_not_a_panic() {
    let cell = CellConfig { box_x: 0.28, ..CellConfig::default() };
    let config = DualArmConfig { cell: cell.clone(), ..DualArmConfig::new(DualArmTask::Pregrasp, root()) };
    let err = DualArmEnv::new(config).unwrap_err().to_string();
    assert!(err.contains("dual_arm.cell.box_x") && err.contains("0.28"), "{err}");
    // Without randomisation the same cell is fine.
    let config = DualArmConfig { cell, randomisation_scale: 0.0, ..DualArmConfig::new(DualArmTask::Pregrasp, root()) };
    let mut e = DualArmEnv::new(config).unwrap();
    e.reset(Some(0));
    assert!(!e.step(&[0.0; 6]).info.unstable);
}

#[test]
fn the_scripted_tilt_demonstrates_the_pregrasp_task() {
    let mut e =
        DualArmEnv::new(DualArmConfig { episode_s: 6.0, ..DualArmConfig::new(DualArmTask::Pregrasp, root()) }).unwrap();
    // (8 of the 9 draws of seeds 0-8 pass 45 deg; seed 3 stops at 39.)
    e.reset(Some(0));
    let first = e.scripted_action().unwrap();
    assert_eq!(first.len(), 6);
    // Stepping with the scripted actions tilts the box past 45 deg in 6 s.
    let mut pitch = 0.0f64;
    for _ in 0..150 {
        let a = e.scripted_action().unwrap();
        assert!(a.iter().all(|v| v.abs() <= 1.0));
        let st = e.step(&a);
        pitch = pitch.max(e.cell().object_pitch().to_degrees());
        if st.terminated || st.truncated {
            break;
        }
    }
    assert!(pitch > 45.0, "{pitch}");
    assert!(env(DualArmTask::Cooperative).scripted_action().is_none());
}

#[test]
fn the_scripted_hand_closes_on_the_box_on_the_near_end_grasp_task() {
    // The shipped config's env, over its 6 s episodes, on the first seeds.
    let text = std::fs::read_to_string(root().join("configs/dual_arm/grasp_near_end.toml")).unwrap();
    let table: toml::Table = toml::from_str(&text).unwrap();
    let mut config: DualArmConfig = table["env"]["dual_arm"].clone().try_into().unwrap();
    config.reward = root().join(&config.reward);
    let mut e = DualArmEnv::new(config).unwrap();
    let mut held = 0;
    for seed in 0..3 {
        e.reset(Some(seed));
        let mut both = false;
        for _ in 0..150 {
            let a = e.scripted_action().unwrap();
            assert!(a.len() == 8 && a.iter().all(|v| v.abs() <= 1.0));
            let st = e.step(&a);
            both = ["finger_left", "finger_right"].iter().all(|f| e.cell().touches_object(Side::Grasp, f));
            if st.terminated || st.truncated {
                break;
            }
        }
        held += both as usize;
    }
    assert!(held >= 2, "both fingers on the box at the end of {held} of 3 episodes");
}
