use mes_pipeline::{RunConfig, workspace_root};
use mes_sac::PolicyNet;
use mes_sim::{BaselineTrot, QuadrupedEnv, TrotConfig};

use super::robust::*;
use super::trot::*;
use super::*;

fn config(name: &str) -> RunConfig {
    RunConfig::load(&workspace_root().join(format!("configs/locomotion/{name}.toml"))).unwrap()
}

#[test]
fn upright_hold_needs_one_unbroken_second() {
    let run = |upright: &dyn Fn(usize) -> bool| {
        let mut hold = UprightHold::new(25);
        for step in 1..=125 {
            hold.update(step, upright(step));
        }
        hold.held_from()
    };
    // Upright from step 30 for 25 steps at 25 Hz: held from 1.2 s.
    let from = run(&|k| (30..55).contains(&k)).expect("25 upright steps hold");
    assert_eq!(from, 30);
    assert!((from as f64 / 25.0 - 1.2).abs() < 1e-12);
    assert_eq!(run(&|k| (30..50).contains(&k)), None, "20 steps are too short");
    // A break restarts the count; the first complete stretch counts.
    assert_eq!(run(&|k| (10..30).contains(&k) || (31..56).contains(&k) || k >= 80), Some(31));
    assert_eq!(run(&|_| false), None);
}

#[test]
fn tilt_is_the_angle_to_gravity_down() {
    assert!(tilt_deg(&[0.0, 0.0, -1.0]).abs() < 1e-9);
    assert!((tilt_deg(&[0.0, 0.0, 1.0]) - 180.0).abs() < 1e-9);
    assert!((tilt_deg(&[1.0, 0.0, 0.0]) - 90.0).abs() < 1e-9);
    let a = 20f64.to_radians();
    assert!((tilt_deg(&[a.sin(), 0.0, -a.cos()]) - 20.0).abs() < 1e-9);
}

#[test]
fn start_poses_from_gravity() {
    assert_eq!(StartPose::of(&[0.0, 0.0, -1.0]), StartPose::Prone);
    assert_eq!(StartPose::of(&[0.1, 0.0, 0.99]), StartPose::Supine);
    assert_eq!(StartPose::of(&[0.0, 0.98, 0.2]), StartPose::Side);
    assert_eq!(StartPose::of(&[0.0, -0.98, -0.2]), StartPose::Side);
}

#[test]
fn held_out_seeds_are_not_training_seeds() {
    for seed in 0..4 {
        for i in 0..1000 {
            let s = held_out_seed(seed, i);
            assert!(s >= 1_000_000, "training episode seeds start at train.seed * K from 0");
            for k in 0..1000 {
                assert_ne!(s, mes_sac::eval_seed(seed, k));
            }
        }
    }
    assert_ne!(held_out_seed(0, 0), held_out_seed(1, 0));
}

#[test]
fn the_baseline_trot_passes_the_trot_suite() {
    let (mut env, reference) = eval_env(&config("trot").env, Suite::Trot, Ranges::Training, 8.0).unwrap();
    let reference = reference.unwrap();
    let mut trot = BaselineTrot::new(env.model(), TrotConfig::default()).unwrap();
    let mut policy = |e: &QuadrupedEnv, _: &[f32]| {
        if (e.measurement().time_s - e.task().start_time_s()).abs() < 1e-9 {
            trot.reset();
        }
        trot.act(e)
    };
    let seeds: Vec<u64> = (0..3).map(|i| held_out_seed(0, i)).collect();
    let r = evaluate_trot(&mut env, &mut policy, &seeds, &reference);
    assert_eq!(r.success_rate, 1.0, "{r:?}");
    assert_eq!(r.fall_rate, 0.0);
    assert!((r.forward_velocity_mean - 0.47).abs() < 0.15, "{r:?}");
    assert!(r.joint_deviation_deg > 0.0 && r.joint_deviation_deg < 10.0, "{r:?}");
    assert!(r.return_mean > 0.0 && r.return_std.is_finite(), "{r:?}");
    assert_eq!(r.steps, 3 * 200);
}

#[test]
fn gait_recovery_metrics_are_well_formed_for_a_limp_policy() {
    let (mut env, reference) = eval_env(&config("gait_recovery").env, Suite::GaitRecovery, Ranges::Test, 2.0).unwrap();
    assert!(reference.is_none());
    let mut zero = |_: &QuadrupedEnv, _: &[f32]| vec![0.0f32; 12];
    let seeds: Vec<u64> = (0..8).map(|i| held_out_seed(7, i)).collect();
    let r = evaluate_gait_recovery(&mut env, &mut zero, &seeds);
    assert!((0.0..=1.0).contains(&r.success_rate), "{r:?}");
    assert_eq!(r.episodes_prone + r.episodes_supine + r.episodes_side, 8);
    for (rate, n) in [
        (r.success_rate_prone, r.episodes_prone),
        (r.success_rate_supine, r.episodes_supine),
        (r.success_rate_side, r.episodes_side),
    ] {
        assert_eq!(rate.is_some(), n > 0);
        assert!(rate.is_none_or(|x| (0.0..=1.0).contains(&x)));
    }
    assert_eq!(r.time_to_upright_s_median.is_some(), r.success_rate > 0.0);
    assert!(r.time_to_upright_s_median.is_none_or(|t| (0.0..=1.0).contains(&t)), "held 1 s within 2 s");
    assert!(r.return_mean.is_finite() && r.return_std >= 0.0);
    assert!(r.steps > 0 && r.steps <= 8 * 50);
}

#[test]
fn evaluate_reads_a_shipped_expert_and_ignores_the_thread_count() {
    let config = config("gait_recovery");
    let dir = std::env::temp_dir().join(format!("mes-evaluate-shipped-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let env = config.make_env().unwrap();
    let actor = PolicyNet::new(&config.sac, env.observation_space().dim(), 12, &mut mes_nn::seeded_rng(3)).unwrap();
    actor.save(&dir.join("actor.safetensors")).unwrap();
    std::fs::write(dir.join("config.toml"), config.to_toml()).unwrap();
    let args = |threads, episodes| EvaluateArgs {
        checkpoint: dir.clone(),
        suite: Suite::GaitRecovery,
        episodes: Some(episodes),
        seed: 5,
        ranges: Ranges::Test,
        pushes: false,
        fault: None,
        scene: crate::evaluate::SceneArg::Flat,
        controller: Controller::Network,
        threads,
        output: Default::default(),
    };
    let bar = ProgressBar::hidden();
    let one = evaluate(&args(1, 2), &bar).unwrap();
    let two = evaluate(&args(2, 2), &bar).unwrap();
    assert_eq!(one, two);
    let v: serde_json::Value = serde_json::from_str(&one).unwrap();
    assert_eq!(v["suite"], "gait_recovery");
    assert_eq!(v["episodes"], 2);
    assert_eq!(v["seed"], 5);
    assert_eq!(v["ranges"], "test");
    for field in ["success_rate", "return_mean", "return_std"] {
        assert!(v[field].as_f64().is_some_and(f64::is_finite), "{field}: {one}");
    }
    assert!(v.get("time_to_upright_s_median").is_some(), "{one}");
    let err = evaluate(&args(1, 0), &bar).unwrap_err().to_string();
    assert!(err.contains("--episodes 0"), "{err}");
    std::fs::remove_file(dir.join("actor.safetensors")).unwrap();
    let err = evaluate(&args(1, 1), &bar).unwrap_err().to_string();
    assert!(err.contains("shipped expert"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The baseline trot cannot get up: it succeeds from standing starts and
/// fails from supine ones, and the report counts each start kind.
#[test]
fn the_robust_suite_asks_for_getting_up_and_then_trotting() {
    let conditions = Conditions::plain(Ranges::Training);
    let (mut env, reference) = eval_env_in(&config("robust").env, Suite::Robust, &conditions, 6.0).unwrap();
    let reference = reference.unwrap();
    let mut trot = BaselineTrot::new(env.model(), TrotConfig::default()).unwrap();
    let mut policy = |e: &QuadrupedEnv, _: &[f32]| {
        if e.measurement().time_s < 1e-9 {
            trot.reset();
        }
        trot.act(e)
    };
    let seeds: Vec<u64> = (0..10).map(|i| held_out_seed(3, i)).collect();
    let eps: Vec<RobustEpisode> = seeds.iter().map(|&s| robust_episode(&mut env, &mut policy, s, &reference)).collect();
    let r = RobustReport::from_episodes(&eps, reference_speed(&reference));
    assert!((reference_speed(&reference) - 0.49).abs() < 0.05, "{r:?}");
    assert_eq!(r.success_rate_standing, Some(1.0), "{r:?}");
    assert_eq!(r.success_rate_supine, Some(0.0), "{r:?}");
    assert!(r.success_rate_prone.is_some() && r.success_rate_side.is_some(), "every start drawn: {r:?}");
    for e in eps.iter().filter(|e| e.start == RobustStart::Standing) {
        assert_eq!(e.time_to_upright_s, Some(1.0 / 25.0), "upright from the first step: {e:?}");
        assert!(e.forward_velocity.is_some_and(|v| (v - 0.49).abs() < 0.15), "{e:?}");
        assert_eq!(e.steps, 150, "6 s at 25 Hz: {e:?}");
    }
    assert!(r.success_rate > 0.0 && r.success_rate < 1.0, "{r:?}");
}

/// Pushes, a fault and a scene reach the env the suite builds.
#[test]
fn suite_conditions_reach_the_env() {
    let conditions =
        Conditions { ranges: Ranges::Test, pushes: true, fault: Some(FaultArg::Zero), scene: SceneArg::Planks };
    let (env, _) = eval_env_in(&config("robust").env, Suite::Robust, &conditions, 4.0).unwrap();
    let c = env.config();
    assert_eq!(c.pushes.magnitude, SUITE_PUSHES_NS);
    assert_eq!(c.faults.sensor.len(), 2);
    assert_eq!(c.faults.actuator[0].joints, vec![FAULT_JOINT]);
    assert!(matches!(c.scene, mes_sim::Scene::Planks { .. }));
    assert_eq!(c.randomisation.preset, "testing");
}

/// `--controller switch`: the shipped MES policy's two experts under the
/// fallen/upright rule, named in the JSON line; it gets up from a fall
/// and trots on held-out starts. A checkpoint that is no MES policy (an
/// expert) is refused by name.
#[test]
fn the_switch_acts_with_the_experts_of_a_mes_policy() {
    let root = workspace_root();
    let args = |checkpoint: &str| EvaluateArgs {
        checkpoint: root.join(checkpoint),
        suite: Suite::Robust,
        episodes: Some(3),
        seed: 0,
        ranges: Ranges::Training,
        pushes: false,
        fault: None,
        scene: SceneArg::Flat,
        controller: Controller::Switch,
        threads: 1,
        output: Default::default(),
    };
    let bar = ProgressBar::hidden();
    let line = evaluate(&args("assets/policies/robust_mela"), &bar).unwrap();
    let v: serde_json::Value = serde_json::from_str(&line).unwrap();
    assert_eq!(v["controller"], "switch gait_recovery|trot", "{line}");
    assert!(v["success_rate"].as_f64().unwrap() >= 2.0 / 3.0, "{line}");
    let network = EvaluateArgs { controller: Controller::Network, ..args("assets/policies/robust_mela") };
    let v: serde_json::Value = serde_json::from_str(&evaluate(&network, &bar).unwrap()).unwrap();
    assert!(v.get("controller").is_none());
    let err = format!("{:#}", evaluate(&args("assets/experts/trot"), &bar).unwrap_err());
    assert!(err.contains("synthesis.json"), "{err}");
}

/// A run trained on more side starts is scored on the suite's own start mix.
#[test]
fn the_gait_recovery_suite_keeps_its_start_mix_whatever_the_run_trained_on() {
    use mes_sim::tasks::TaskConfig;
    let trained =
        TaskConfig::GaitRecovery { reward: "configs/rewards/gait_recovery.toml".into(), side_share: Some(0.5) };
    let suite = super::env::suite_task(Suite::GaitRecovery, Some(&trained)).unwrap();
    assert_eq!(
        suite,
        TaskConfig::GaitRecovery { reward: "configs/rewards/gait_recovery.toml".into(), side_share: None }
    );
}
