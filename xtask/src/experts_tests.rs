//! CI checks of issue "Locomotion experts": the shipped experts load and
//! act (not their score: that is docs/RESULTS.md's), and a warm-started
//! expert run trains end to end.

use std::path::PathBuf;

use indicatif::ProgressBar;

use crate::evaluate::{EvaluateArgs, Ranges, Suite, evaluate};
use mes_pipeline::{RunConfig, workspace_root};

fn expert(name: &str) -> PathBuf {
    workspace_root().join("assets/experts").join(name)
}

#[test]
fn shipped_experts_load_and_act_on_their_suites() {
    for (name, suite) in [("trot", Suite::Trot), ("gait_recovery", Suite::GaitRecovery)] {
        let dir = expert(name);
        assert!(dir.join("state.json").exists(), "{} is not shipped", dir.display());
        for file in ["README.md", "observation.json", "config.toml", "actor.safetensors"] {
            assert!(dir.join(file).exists(), "{}: no {file}", dir.display());
        }
        let args = EvaluateArgs {
            checkpoint: dir.clone(),
            suite,
            episodes: Some(2),
            seed: 1,
            ranges: Ranges::Training,
            pushes: false,
            fault: None,
            scene: crate::evaluate::SceneArg::Flat,
            controller: crate::evaluate::Controller::Network,
            threads: 1,
            output: Default::default(),
        };
        let line = evaluate(&args, &ProgressBar::hidden()).unwrap_or_else(|e| panic!("{name}: {e:#}"));
        let v: serde_json::Value = serde_json::from_str(&line).unwrap();
        assert_eq!(v["episodes"], 2, "{line}");
        assert!(v["steps"].as_u64().unwrap() > 2, "{name} acted: {line}");
        for field in ["success_rate", "return_mean"] {
            assert!(v[field].as_f64().is_some_and(f64::is_finite), "{name} {field}: {line}");
        }
    }
}

#[test]
fn a_warm_started_expert_run_trains_end_to_end() {
    let mut config = RunConfig::load(&workspace_root().join("configs/experts/trot.toml")).unwrap();
    config.train.epochs = 1;
    config.train.steps_per_epoch = 60;
    config.train.eval_episodes = 1;
    config.train.progress = false;
    config.sac.hidden = vec![32, 32];
    config.sac.batch_size = 32;
    config.sac.critic_warmup_updates = 20;
    let ws = config.warm_start.as_mut().expect("the trot expert warm-starts");
    ws.episodes = 2;
    ws.clone.as_mut().expect("it clones").epochs = 2;
    config.validate().unwrap();
    let out = std::env::temp_dir().join(format!("mes-expert-e2e-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let trainer = mes_pipeline::train_run(&config, &out, false).unwrap();
    assert_eq!(trainer.epoch(), 1);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("warm_start.json")).unwrap()).unwrap();
    assert!(report["transitions"].as_u64().unwrap() >= 100, "{report}");
    assert_eq!(report["clone_losses"].as_array().unwrap().len(), 2);
    // 60 updates from the prefilled buffer (learning_starts 0).
    assert_eq!(trainer.sac().updates(), 60);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn training_resumes_from_a_shipped_expert_refilling_its_buffer_first() {
    let dir = expert("gait_recovery");
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("state.json")).unwrap()).unwrap();
    let (epoch, updates) = (state["epoch"].as_u64().unwrap() as usize, state["updates"].as_u64().unwrap());
    let out = std::env::temp_dir().join(format!("mes-resume-from-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    crate::ship::adopt(&dir, &out).unwrap();
    let mut config = RunConfig::load(&out.join("config.toml")).unwrap();
    config.train.epochs = epoch + 1;
    config.train.progress = false;
    let trainer = mes_pipeline::train_run(&config, &out, true).unwrap();
    assert_eq!(trainer.epoch(), epoch + 1);
    // learning_starts (5000) exceeds one epoch: the fresh buffer is only refilled.
    assert!(config.sac.learning_starts > config.train.steps_per_epoch);
    assert_eq!(trainer.sac().updates(), updates, "no update before the buffer is refilled");
    assert!(crate::ship::adopt(&dir, &out).is_err(), "an existing run is not overwritten");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn an_actor_of_another_shape_is_an_error_naming_the_checkpoint() {
    let (actor, dir) = mes_sac::load_actor(&expert("trot")).unwrap();
    crate::policy::check_actor_fits(&actor, 48, 12, &dir).unwrap();
    // The gait-recovery env observes 46 values.
    let err = crate::policy::check_actor_fits(&actor, 46, 12, &dir).unwrap_err().to_string();
    assert!(err.contains("assets/experts/trot") && err.contains("48") && err.contains("46"), "{err}");
}

/// Before any stage-2 update, the MELA actor of both shipped experts with
/// its gate forced to one of them acts, on that expert's own suite, exactly
/// as the expert alone: augmentation (eq. 16) and blending (eq. 15) keep
/// what stage 1 learned.
#[test]
fn a_mela_of_the_shipped_experts_forced_to_one_scores_as_that_expert_alone() {
    use mes_nn::Module;
    use mes_sac::{ActorKind, ExpertPolicy, PolicyNet, SynthesisConfig, load_actor, synthesise};
    let stage2 = RunConfig::load(&workspace_root().join("configs/locomotion/robust_mes.toml")).unwrap();
    let env = stage2.make_env().unwrap();
    let layout = env.layout().clone();
    let experts: Vec<ExpertPolicy> = ["gait_recovery", "trot"]
        .iter()
        .map(|name| {
            let (actor, _) = load_actor(&expert(name)).unwrap();
            let PolicyNet::Mlp(net) = actor else { panic!("{name}: an MLP expert") };
            let config = RunConfig::load(&expert(name).join("config.toml")).unwrap();
            let vars = config.env.sim_config().observation.vars;
            let names: Vec<&str> = vars.iter().map(String::as_str).collect();
            ExpertPolicy { name: name.to_string(), net, inputs: layout.columns(&names).unwrap() }
        })
        .collect();
    let synthesis = SynthesisConfig {
        kind: ActorKind::Mela { experts: 2 },
        obs_dim: layout.dim(),
        gate_inputs: (0..layout.dim()).collect(),
        gate_hidden: vec![8],
    };
    for (forced, suite) in [(0usize, Suite::GaitRecovery), (1, Suite::Trot)] {
        let mut actor = synthesise(experts.clone(), &synthesis, &mut mes_nn::seeded_rng(1)).unwrap();
        let PolicyNet::Mela(mela) = &mut actor else { panic!("MELA") };
        // Zero output weights, a bias of +-30: alpha is one-hot to within e^-60.
        let mut params = mela.gate_mut().params_mut();
        let n = params.len();
        let (w, b) = params.split_at_mut(n - 1);
        w[n - 2].data_mut().iter_mut().for_each(|x| *x = 0.0);
        b[0].data_mut().iter_mut().enumerate().for_each(|(i, x)| *x = if i == forced { 30.0 } else { -30.0 });
        let dir = std::env::temp_dir().join(format!("mes-forced-gate-{forced}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        actor.save(&dir.join("actor.safetensors")).unwrap();
        std::fs::write(dir.join("actor_kind"), "mela").unwrap();
        std::fs::write(dir.join("config.toml"), stage2.to_toml()).unwrap();
        let score = |checkpoint: PathBuf| {
            let args = EvaluateArgs {
                checkpoint,
                suite,
                episodes: Some(2),
                seed: 4,
                ranges: Ranges::Training,
                pushes: false,
                fault: None,
                scene: crate::evaluate::SceneArg::Flat,
                controller: crate::evaluate::Controller::Network,
                threads: 2,
                output: Default::default(),
            };
            let line = evaluate(&args, &ProgressBar::hidden()).unwrap();
            let v: serde_json::Value = serde_json::from_str(&line).unwrap();
            (v["return_mean"].as_f64().unwrap(), v["success_rate"].as_f64().unwrap(), v["steps"].as_u64().unwrap())
        };
        let (mes, alone) = (score(dir.clone()), score(expert(&experts[forced].name)));
        assert!((mes.0 - alone.0).abs() < 1e-3 * alone.0.abs().max(1.0), "{suite:?}: MES {mes:?}, alone {alone:?}");
        assert_eq!((mes.1, mes.2), (alone.1, alone.2), "{suite:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// Both shipped MES policies load as MELA actors over two experts, name
/// the shipped experts they were synthesised from, and get up and trot in
/// at least 3 of 4 held-out robust episodes with pushes (their full scores
/// are docs/RESULTS.md's; both pass all 4 today).
#[test]
fn the_shipped_mes_policies_run_the_robust_suite() {
    for (name, trot) in [("robust_mela", "assets/experts/trot"), ("robust_mela_untrained", "assets/experts/trot_rl")] {
        let dir = workspace_root().join("assets/policies").join(name);
        let (actor, _) = mes_sac::load_actor(&dir).unwrap();
        let mes_sac::PolicyNet::Mela(mela) = &actor else { panic!("{name}: a MELA actor") };
        assert_eq!(mela.experts().len(), 2);
        let record: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("synthesis.json")).unwrap()).unwrap();
        let names: Vec<&str> =
            record["experts"].as_array().unwrap().iter().map(|e| e["checkpoint"].as_str().unwrap()).collect();
        assert_eq!(names, ["assets/experts/gait_recovery", trot], "{name}");
        let args = EvaluateArgs {
            checkpoint: dir,
            suite: Suite::Robust,
            episodes: Some(4),
            seed: 1,
            ranges: Ranges::Training,
            pushes: true,
            fault: None,
            scene: crate::evaluate::SceneArg::Flat,
            controller: crate::evaluate::Controller::Network,
            threads: 2,
            output: Default::default(),
        };
        let line = evaluate(&args, &ProgressBar::hidden()).unwrap();
        let v: serde_json::Value = serde_json::from_str(&line).unwrap();
        assert_eq!(v["suite"], "robust");
        assert!(v["steps"].as_u64().unwrap() > 100, "{line}");
        assert!(v["success_rate"].as_f64().is_some_and(|s| s >= 0.75), "{name}: {line}");
    }
}

/// A checkpoint whose actor file is not the one its config describes (issue
/// 16, item 5): an error naming the checkpoint and both sizes, for `eval`,
/// `play` and `evaluate` alike.
#[test]
fn an_actor_unlike_its_own_config_is_refused() {
    let (actor, dir) = mes_sac::load_actor(&expert("trot")).unwrap();
    let mut config = RunConfig::load(&dir.join("config.toml")).unwrap();
    crate::policy::check_actor_matches_config(&actor, &config, &dir).unwrap();
    config.sac.hidden = vec![32, 32];
    let err = crate::policy::check_actor_matches_config(&actor, &config, &dir).unwrap_err().to_string();
    assert!(err.contains("[256, 256]") && err.contains("[32, 32]") && err.contains("trot"), "{err}");
}
