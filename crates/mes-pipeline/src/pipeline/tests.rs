//! The pipeline end to end on small runs: both stages, resuming, reuse,
//! the diversity term, and bad configs refused before anything trains.

use super::*;

fn pendulum_pipeline(blend: &str) -> PipelineConfig {
    let text = format!(
        r#"
        [[expert]]
        name = "v"
        config = "configs/pendulum.toml"
        [[expert]]
        name = "twinq"
        config = "configs/pendulum-twinq.toml"
        [stage2]
        config = "configs/pendulum.toml"
        blend = "{blend}"
        gate_vars = ["theta_dot"]
        [profile.test]
        expert_epochs = 1
        stage2_epochs = 1
        steps_per_epoch = 300
        eval_episodes = 1
        "#
    );
    let config: PipelineConfig = toml::from_str(&text).unwrap();
    config.validate().unwrap();
    config
}

fn small() -> Options {
    Options {
        profile: "test".into(),
        seed: None,
        reuse: Vec::new(),
        tweak: Some(Box::new(|c: &mut RunConfig| {
            c.sac.hidden = vec![32, 32];
            c.sac.batch_size = 64;
            c.sac.learning_starts = 100;
            c.train.threads = 1;
            c.train.progress = false;
        })),
    }
}

#[test]
fn both_stages_run_resume_and_evaluate_every_policy_on_the_stage_two_task() {
    for blend in ["mela", "moe"] {
        let out = std::env::temp_dir().join(format!("mes-pipeline-{blend}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let config = pendulum_pipeline(blend);
        let summary = run_pipeline(&config, &out, small()).unwrap();
        for dir in ["experts/v", "experts/twinq", "stage2"] {
            assert!(out.join(dir).join("checkpoints/latest").exists(), "{blend}: {dir}");
        }
        let stage2 = std::fs::read_to_string(out.join("stage2/config.toml")).unwrap();
        assert!(stage2.contains(&format!("kind = \"{blend}\"")) && stage2.contains("experts = 2"), "{stage2}");
        let rows = summary["stage2_task_returns"].as_array().unwrap();
        assert_eq!(rows.len(), 3, "{summary}");
        assert!(rows.iter().all(|r| r["return_mean"].as_f64().is_some_and(f64::is_finite)), "{summary}");
        let usage = summary["gate_usage"]["experts"].as_array().unwrap();
        let alpha: f64 = usage.iter().map(|u| u["alpha_mean"].as_f64().unwrap()).sum();
        let share: f64 = usage.iter().map(|u| u["largest_weight_share"].as_f64().unwrap()).sum();
        assert!((alpha - 1.0).abs() < 1e-4 && (share - 1.0).abs() < 1e-9, "{summary}");
        assert!(summary["gate_usage"]["steps"].as_u64().unwrap() >= 200, "one 200-step episode: {summary}");
        // A second call finds every stage finished and resumes to the same result.
        let again = run_pipeline(&config, &out, small()).unwrap();
        assert_eq!(summary, again);
        // The stage-2 directory also resumes as a plain run (`cargo xtask train --resume`).
        let stage2 = RunConfig::load(&out.join("stage2/config.toml")).unwrap();
        crate::train::train_run(&stage2, &out.join("stage2"), true).unwrap();
        // Other experts under a finished stage 2 are refused, not mixed in.
        let options = Options { reuse: vec![("twinq".into(), out.join("experts/v"))], ..small() };
        let err = format!("{:#}", run_pipeline(&config, &out, options).unwrap_err());
        assert!(err.contains("synthesis.json") && err.contains("other experts"), "{err}");
        std::fs::remove_dir_all(&out).unwrap();
    }
}

#[test]
fn the_diversity_term_is_logged_and_checkpointed() {
    let out = std::env::temp_dir().join(format!("mes-pipeline-diversity-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let mut config = pendulum_pipeline("moe");
    let mut disc = DiscriminatorConfig::default();
    (disc.hidden, disc.batch_size, disc.capacity) = (vec![16], 32, 1000);
    config.stage2.diversity = Some(DiversitySpec { vars: vec!["theta_dot".into()], discriminator: disc });
    config.validate().unwrap();
    run_pipeline(&config, &out, small()).unwrap();
    let log = std::fs::read_to_string(out.join("stage2/log.csv")).unwrap();
    let header: Vec<&str> = log.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| h.contains("hook.diversity")).unwrap_or_else(|| panic!("{header:?}"));
    let value: f64 = log.lines().nth(1).unwrap().split(',').nth(col).unwrap().parse().unwrap();
    assert!(value.is_finite() && value != 0.0, "{log}");
    let latest = std::fs::read_to_string(out.join("stage2/checkpoints/latest")).unwrap();
    assert!(out.join("stage2/checkpoints").join(latest.trim()).join("discriminator.safetensors").exists());
    // A plain `train --resume` has no discriminator: refused before any
    // work (it trained on without one and swept the only checkpoint
    // holding it); the pipeline's own resume reads it back.
    let plain = RunConfig::load(&out.join("stage2/config.toml")).unwrap();
    let err = format!("{:#}", crate::train::train_run(&plain, &out.join("stage2"), true).unwrap_err());
    assert!(err.contains("discriminator") && err.contains("pipeline"), "{err}");
    assert!(out.join("stage2/checkpoints").join(latest.trim()).join("discriminator.safetensors").exists());
    run_pipeline(&config, &out, small()).unwrap();
    let mut bad = config.clone();
    bad.stage2.diversity.as_mut().unwrap().discriminator.weight = -1.0;
    let err = bad.validate().unwrap_err().to_string();
    assert!(err.contains("diversity.weight"), "{err}");
    std::fs::remove_dir_all(&out).unwrap();
}

/// Two copies of each shipped expert: four experts of one shape under
/// the gate, each copy reading the same checkpoint.
#[test]
fn a_shipped_expert_can_stand_in_twice() {
    let mut config = PipelineConfig::load(&workspace_root().join("configs/pipeline/robust_mela4.toml")).unwrap();
    config.stage2.gate_warm_start.as_mut().unwrap().episodes = 1;
    config.profile.insert(
        "test".into(),
        Profile { expert_epochs: 1, stage2_epochs: 1, steps_per_epoch: Some(50), eval_episodes: Some(1) },
    );
    let out = std::env::temp_dir().join(format!("mes-pipeline-four-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let root = workspace_root().join("assets/experts");
    let reuse =
        config.expert.iter().map(|e| (e.name.clone(), root.join(e.from.as_deref().unwrap_or(&e.name)))).collect();
    let options = Options {
        profile: "test".into(),
        seed: None,
        reuse,
        tweak: Some(Box::new(|c: &mut RunConfig| {
            c.sac.batch_size = 16;
            c.sac.learning_starts = 10;
            c.train.progress = false;
        })),
    };
    let summary = run_pipeline(&config, &out, options).unwrap();
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("stage2/synthesis.json")).unwrap()).unwrap();
    let cks: Vec<&str> =
        record["experts"].as_array().unwrap().iter().map(|e| e["checkpoint"].as_str().unwrap()).collect();
    assert_eq!(cks.len(), 4);
    assert!(cks[0] == cks[1] && cks[2] == cks[3] && cks[0] != cks[2], "{cks:?}");
    assert_eq!(summary["stage2_task_returns"].as_array().unwrap().len(), 5, "{summary}");
    let (actor, _) = load_actor(&out.join("stage2")).unwrap();
    let PolicyNet::Mela(mela) = actor else { panic!("MELA") };
    assert_eq!(mela.experts().len(), 4);
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn a_finished_run_can_stand_in_for_an_expert() {
    let out = std::env::temp_dir().join(format!("mes-pipeline-reuse-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let config = pendulum_pipeline("mela");
    run_pipeline(&config, &out, small()).unwrap();
    let reused = out.join("reused");
    let options = Options { reuse: vec![("twinq".into(), out.join("experts/twinq"))], ..small() };
    let summary = run_pipeline(&config, &reused, options).unwrap();
    assert!(!reused.join("experts/twinq").exists(), "the reused expert was not trained again");
    assert!(summary["stage2_task_returns"][1]["run"].as_str().unwrap().ends_with("experts/twinq"));
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn a_reused_run_of_another_task_is_refused_before_stage_one() {
    let config = PipelineConfig::load(&workspace_root().join("configs/pipeline/robust_locomotion.toml")).unwrap();
    let out = std::env::temp_dir().join(format!("mes-pipeline-wrong-task-{}", std::process::id()));
    let trot = workspace_root().join("assets/experts/trot");
    let options = Options { profile: "quick".into(), reuse: vec![("gait_recovery".into(), trot)], ..small() };
    let err = format!("{:#}", run_pipeline(&config, &out, options).unwrap_err());
    assert!(err.contains("expert gait_recovery") && err.contains("task `trot`"), "{err}");
    assert!(!out.join("experts").exists(), "nothing trained");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_pipelines_fail_before_anything_trains_and_say_where() {
    let out = std::env::temp_dir().join(format!("mes-pipeline-bad-{}", std::process::id()));
    let config = pendulum_pipeline("mela");
    let err = run_pipeline(&config, &out, Options { profile: "nope".into(), ..small() }).unwrap_err();
    assert!(format!("{err:#}").contains("profile.nope") && format!("{err:#}").contains("test"), "{err:#}");
    let options = Options { reuse: vec![("ghost".into(), out.clone())], ..small() };
    let err = run_pipeline(&config, &out, options).unwrap_err();
    assert!(format!("{err:#}").contains("ghost"), "{err:#}");
    let mut gate = config.clone();
    gate.stage2.gate_vars = Some(vec!["no_such_var".into()]);
    let err = run_pipeline(&gate, &out, small()).unwrap_err();
    assert!(format!("{err:#}").contains("no_such_var"), "{err:#}");
    assert!(!out.join("experts").exists(), "nothing trained before the error");
    // An expert of another depth cannot be blended by MELA: refused before stage 1.
    let deep = out.join("deep.toml");
    std::fs::create_dir_all(&out).unwrap();
    let text = std::fs::read_to_string(workspace_root().join("configs/pendulum.toml")).unwrap();
    std::fs::write(&deep, text.replace("hidden = [256, 256]", "hidden = [256, 256, 256]")).unwrap();
    let mut mixed = config.clone();
    mixed.expert[1].config = deep.clone();
    let options = Options { tweak: None, ..small() };
    let err = format!("{:#}", run_pipeline(&mixed, &out, options).unwrap_err());
    assert!(err.contains("sac.hidden") && err.contains("twinq"), "{err}");
    assert!(!out.join("experts").exists(), "nothing trained before the error");
    let mut blend = config.clone();
    blend.stage2.blend = "average".into();
    let err = blend.validate().unwrap_err();
    assert!(err.to_string().contains("stage2.blend") && err.to_string().contains("average"), "{err}");
    let _ = std::fs::remove_dir_all(&out);
}

/// `stage2.critics_from`: before any update stage 2's critics are the
/// expert's (here on the same columns, so the same weights), and an unknown
/// expert is refused up front.
#[test]
fn stage_two_critics_can_start_from_an_experts() {
    let out = std::env::temp_dir().join(format!("mes-pipeline-critics-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let mut config = pendulum_pipeline("mela");
    config.stage2.critics_from = Some("v".into());
    // Experts train 2 epochs (updates from step 100); stage 2 one epoch
    // with no update, so its critics are exactly what it started from.
    config.profile.get_mut("test").unwrap().expert_epochs = 2;
    config.validate().unwrap();
    let mut options = small();
    options.tweak = Some(Box::new(|c: &mut RunConfig| {
        c.sac.hidden = vec![32, 32];
        c.sac.batch_size = 64;
        c.sac.learning_starts = if c.train.epochs == 1 { 1000 } else { 100 };
        c.train.threads = 1;
        c.train.progress = false;
    }));
    run_pipeline(&config, &out, options).unwrap();
    let ck = |dir: &str| mes_sac::resolve_checkpoint(&out.join(dir)).unwrap();
    let expert: mes_nn::Mlp = mes_nn::load(&ck("experts/v").join("q1.safetensors")).unwrap();
    let stage2: mes_nn::Mlp = mes_nn::load(&ck("stage2").join("q1.safetensors")).unwrap();
    assert!(stage2 == expert, "stage 2's first Q is the trained expert's");
    let fresh: mes_nn::Mlp = mes_nn::load(&ck("experts/twinq").join("q1.safetensors")).unwrap();
    assert!(stage2 != fresh, "and not another run's");
    let mut bad = pendulum_pipeline("mela");
    bad.stage2.critics_from = Some("ghost".into());
    let err = bad.validate().unwrap_err().to_string();
    assert!(err.contains("critics_from") && err.contains("ghost"), "{err}");
    std::fs::remove_dir_all(&out).unwrap();
}
