//! Warm starts: the cloning loss's gradient, cloning a known controller,
//! critic-only warm-up updates, demonstrations pushed into the buffer.

use mes_env::{Env, Pendulum};
use mes_nn::{Activation, Graph, Mlp, MlpConfig, Module, Tensor, seeded_rng, uniform};

use crate::{ActorKind, CloneConfig, SacConfig, TrainConfig, Trainer, Variant, clone_loss};

#[test]
fn clone_loss_gradient() {
    let cfg = MlpConfig {
        sizes: vec![3, 6, 4],
        hidden: Activation::Tanh,
        output: Activation::Identity,
        norm: Default::default(),
    };
    let mut net: Mlp<f64> = Mlp::<f32>::new(cfg, &mut seeded_rng(1)).unwrap().cast();
    let obs: Tensor<f64> = uniform(5, 3, -1.0, 1.0, &mut seeded_rng(2));
    let target: Tensor<f64> = uniform(5, 2, -0.9, 0.9, &mut seeded_rng(3));
    let eval = |net: &Mlp<f64>, grads: bool| {
        let mut g = Graph::new();
        let p = g.params(net.params());
        let (x, y) = (g.constant(&obs), g.constant(&target));
        let loss = clone_loss(&mut g, net, &p, x, y, -1.5, 0.3);
        let value = g.value(loss.total).item();
        if grads {
            g.backward(loss.total).unwrap();
            (value, g.take_grads(&p))
        } else {
            (value, Vec::new())
        }
    };
    let (_, grads) = eval(&net, true);
    let h = 1e-6;
    for p in 0..net.params().len() {
        for j in 0..net.params()[p].len() {
            net.params_mut()[p].data_mut()[j] += h;
            let plus = eval(&net, false).0;
            net.params_mut()[p].data_mut()[j] -= 2.0 * h;
            let minus = eval(&net, false).0;
            net.params_mut()[p].data_mut()[j] += h;
            let numeric = (plus - minus) / (2.0 * h);
            let analytic = grads[p].data()[j];
            let err = (numeric - analytic).abs() / numeric.abs().max(analytic.abs()).max(1.0);
            assert!(err < 1e-6, "param {p}[{j}]: analytic {analytic}, numeric {numeric}");
        }
    }
}

fn pendulum_trainer(sac: SacConfig, name: &str) -> Trainer {
    let out = std::env::temp_dir().join(format!("mes-sac-ws-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let train = TrainConfig { seed: 5, epochs: 1, steps_per_epoch: 200, progress: false, ..TrainConfig::default() };
    let env = || -> Box<dyn Env> { Box::new(Pendulum::v1()) };
    Trainer::new(sac, train, env(), env(), &out, String::new()).unwrap()
}

fn small() -> SacConfig {
    SacConfig { hidden: vec![32, 32], batch_size: 32, actor: ActorKind::Mlp, ..SacConfig::default() }
}

#[test]
fn behaviour_cloning_reproduces_a_controller() {
    // A known controller on Pendulum's observation (cos, sin, theta_dot):
    // a = tanh-range function of the state.
    let controller = |o: &[f32]| 0.8 * (o[1] - 0.3 * o[2]).clamp(-1.0, 1.0);
    let mut rng = seeded_rng(7);
    let obs: Vec<f32> = uniform::<f32>(2000, 3, -1.0, 1.0, &mut rng).into_vec();
    let act: Vec<f32> = obs.chunks(3).map(controller).collect();
    let mut t = pendulum_trainer(small(), "clone");
    let config = CloneConfig { epochs: 60, batch_size: 64, ..CloneConfig::default() };
    let losses = t.sac_mut().behaviour_clone(&obs, &act, &config, &mut rng).unwrap();
    assert_eq!(losses.len(), 60);
    assert!(losses[59] < 0.1 * losses[0], "cloning must fit: {} -> {}", losses[0], losses[59]);
    assert!(losses[59] < 2e-3, "final mean squared error {}", losses[59]);
    let mut out = [0.0f32];
    let probe = [0.2f32, -0.5, 0.4];
    t.sac_mut().act(&probe, true, &mut rng, &mut out);
    assert!((out[0] - controller(&probe)).abs() < 0.08, "{} vs {}", out[0], controller(&probe));
    // Bad demonstrations are errors, not a silently wrong fit.
    let err = t.sac_mut().behaviour_clone(&obs, &act[..10], &config, &mut rng).unwrap_err();
    assert!(err.to_string().contains("behaviour cloning"), "{err}");
    let mut wide = act.clone();
    wide[3] = 1.5;
    assert!(t.sac_mut().behaviour_clone(&obs, &wide, &config, &mut rng).is_err());
}

#[test]
fn critic_warmup_updates_leave_the_actor_and_temperature_alone() {
    for variant in [Variant::ValueNet, Variant::TwinQ] {
        let sac = SacConfig { variant, critic_warmup_updates: 150, learning_starts: 50, ..small() };
        let mut t = pendulum_trainer(sac, "warmup");
        let actor0: Vec<f32> = t.sac().actor().params().iter().flat_map(|p| p.data().to_vec()).collect();
        let (q0, alpha0) = (t.sac().critics().0.params()[0].data().to_vec(), t.sac().alpha());
        t.run_epoch().unwrap(); // 150 updates after 50 warm-up steps
        assert_eq!(t.sac().updates(), 150);
        let actor1: Vec<f32> = t.sac().actor().params().iter().flat_map(|p| p.data().to_vec()).collect();
        assert_eq!(actor0, actor1, "{variant:?}: the actor moved during critic warm-up");
        assert_eq!(alpha0, t.sac().alpha(), "{variant:?}: the temperature moved");
        assert_ne!(q0, t.sac().critics().0.params()[0].data(), "{variant:?}: the critics must learn");
        t.run_epoch().unwrap();
        let actor2: Vec<f32> = t.sac().actor().params().iter().flat_map(|p| p.data().to_vec()).collect();
        assert_ne!(actor1, actor2, "{variant:?}: after warm-up the actor learns");
    }
}

#[test]
fn pushed_transitions_are_checked_and_stored() {
    let mut t = pendulum_trainer(small(), "push");
    t.push_transition(&[1.0, 0.0, 0.5], &[0.2], -1.0, &[1.0, 0.1, 0.4], false, &[]).unwrap();
    assert_eq!(t.replay_len(), 1);
    assert!(t.push_transition(&[1.0, 0.0], &[0.2], -1.0, &[1.0, 0.1, 0.4], false, &[]).is_err(), "width");
    assert!(t.push_transition(&[1.0, 0.0, 0.5], &[1.2], -1.0, &[1.0, 0.1, 0.4], false, &[]).is_err(), "range");
    assert!(t.push_transition(&[1.0, 0.0, 0.5], &[0.2], f64::NAN, &[1.0, 0.1, 0.4], false, &[]).is_err(), "reward");
    assert!(t.push_transition(&[f32::NAN, 0.0, 0.5], &[0.2], -1.0, &[1.0, 0.1, 0.4], false, &[]).is_err(), "obs");
    assert_eq!(t.replay_len(), 1);
}

#[test]
fn a_resume_without_its_buffer_refills_the_warm_up_before_updating() {
    let out = std::env::temp_dir().join(format!("mes-sac-refill-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let sac = SacConfig { learning_starts: 150, ..small() };
    let train = |epochs| TrainConfig {
        seed: 2,
        epochs,
        steps_per_epoch: 200,
        eval_every: 0,
        checkpoint_replay: false,
        progress: false,
        ..TrainConfig::default()
    };
    let env = || -> Box<dyn Env> { Box::new(Pendulum::v1()) };
    let mut t = Trainer::new(sac.clone(), train(1), env(), env(), &out, String::new()).unwrap();
    t.run().unwrap();
    assert_eq!(t.sac().updates(), 50, "updates after the 150 warm-up steps");
    drop(t); // one writer per run directory: the first trainer lets go
    let mut t = Trainer::resume(sac, train(2), env(), env(), &out, String::new()).unwrap();
    assert_eq!(t.replay_len(), 0, "the checkpoint holds no buffer");
    t.run().unwrap();
    // The first 149 steps of the resumed epoch only refill; then it updates.
    let resumed = t.sac().updates() - 50;
    assert!((50..=52).contains(&resumed), "{resumed} updates in the resumed epoch");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn keep_best_keeps_the_checkpoint_of_the_best_evaluation() {
    let out = std::env::temp_dir().join(format!("mes-sac-best-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let train = TrainConfig {
        seed: 4,
        epochs: 4,
        steps_per_epoch: 200,
        eval_episodes: 2,
        keep_best: true,
        progress: false,
        ..TrainConfig::default()
    };
    let env = || -> Box<dyn Env> { Box::new(Pendulum::v1()) };
    Trainer::new(small(), train, env(), env(), &out, String::new()).unwrap().run().unwrap();
    // The best row of the log is the one `checkpoints/best` holds, beside the latest.
    let log = std::fs::read_to_string(out.join("log.jsonl")).unwrap();
    let rows: Vec<serde_json::Value> = log.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let r = |v: &serde_json::Value| v["eval_return_mean"].as_f64().unwrap();
    let best = rows.iter().fold(&rows[0], |b, v| if r(v) > r(b) { v } else { b });
    let score: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("checkpoints/best/score.json")).unwrap()).unwrap();
    assert_eq!(score["epoch"].as_f64(), best["epoch"].as_f64());
    assert_eq!(score["eval_return_mean"].as_f64().unwrap(), r(best));
    assert_eq!(crate::load_actor(&out.join("checkpoints/best")).unwrap().0.kind(), "mlp");
    assert!(out.join("checkpoints/latest").exists());
    let _ = std::fs::remove_dir_all(&out);
}

/// `keep_demos`: pushed demonstrations go to their own buffer, never into
/// online replay; with no online data yet every batch is demonstrations,
/// and the epoch trains (the buffer fill that gates updates counts both).
#[test]
fn kept_demonstrations_stay_apart_from_online_replay() {
    let sac = SacConfig { learning_starts: 20, ..small() };
    let mut t = pendulum_trainer(sac, "keep-demos");
    t.keep_demos();
    for i in 0..40 {
        let x = i as f32 / 40.0;
        t.push_transition(&[1.0, x, 0.0], &[0.5], -0.5, &[1.0, x, 0.1], false, &[]).unwrap();
    }
    assert_eq!((t.replay_len(), t.demo_len()), (0, 40));
    t.run_epoch().unwrap();
    assert_eq!(t.demo_len(), 40, "online steps went into the demonstrations");
    assert_eq!(t.replay_len(), 200);
    // learning_starts counts env steps (SB3); the buffers are full enough from the first.
    assert_eq!(t.sac().updates(), 180, "every step after the learning start updates");
}
