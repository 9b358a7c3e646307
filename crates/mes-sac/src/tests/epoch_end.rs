//! `train.epoch_end`: episodes that run on across epochs, resumed exactly.

use std::path::Path;

use super::training::{env, fingerprint, small, tmp, trainer};
use crate::{ActorKind, EpochEnd, TrainConfig, Trainer, Variant};

fn config(epoch_end: EpochEnd, steps_per_epoch: usize, epochs: usize) -> (crate::SacConfig, TrainConfig) {
    let (sac, train) = small(Variant::ValueNet, ActorKind::Mlp);
    (sac, TrainConfig { epoch_end, steps_per_epoch, epochs, ..train })
}

/// The `train_return_mean` column: empty where no episode ended that epoch.
fn train_returns(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("log.csv")).unwrap();
    let mut lines = text.lines();
    let col = lines.next().unwrap().split(',').position(|c| c == "train_return_mean").unwrap();
    lines.map(|l| l.split(',').nth(col).unwrap().to_owned()).collect()
}

#[test]
fn an_episode_runs_on_across_epochs_unless_truncate_is_asked() {
    // Pendulum's 200-step episodes in epochs of 150 steps: 600 steps.
    let continued = tmp("epoch-end-continue");
    let mut t = trainer(&config(EpochEnd::Continue, 150, 4), &continued);
    t.run().unwrap();
    assert_eq!(t.progress.episodes, 3, "episodes end at steps 200, 400 and 600 only");
    let returns = train_returns(&continued);
    assert_eq!(returns[0], "", "no episode ended in the first epoch: {returns:?}");
    assert!(returns[1..].iter().all(|r| !r.is_empty()), "{returns:?}");
    let cut = tmp("epoch-end-truncate");
    let mut t = trainer(&config(EpochEnd::Truncate, 150, 4), &cut);
    t.run().unwrap();
    assert_eq!(t.progress.episodes, 4, "each epoch cuts its episode");
    assert!(train_returns(&cut).iter().all(|r| !r.is_empty()));
    for d in [continued, cut] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn episodes_that_end_with_their_epoch_train_alike_either_way() {
    // 200-step epochs of 200-step episodes: nothing to continue, so the
    // recorded Pendulum runs (which never set epoch_end) are unchanged.
    let (a, b) = (tmp("epoch-end-aligned-c"), tmp("epoch-end-aligned-t"));
    let mut continued = trainer(&config(EpochEnd::Continue, 200, 3), &a);
    continued.run().unwrap();
    let mut cut = trainer(&config(EpochEnd::Truncate, 200, 3), &b);
    cut.run().unwrap();
    assert!(fingerprint(&continued) == fingerprint(&cut));
    for d in [a, b] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn a_resume_replays_the_episode_in_progress_and_continues_bit_identically() {
    for replay in [true, false] {
        let (mut sac, mut train) = config(EpochEnd::Continue, 150, 4);
        train.checkpoint_replay = replay;
        sac.learning_starts = 100;
        let cfg = (sac, train);
        let straight_dir = tmp("epoch-end-straight");
        let mut straight = trainer(&cfg, &straight_dir);
        straight.run().unwrap();
        let split_dir = tmp("epoch-end-split");
        trainer(&(cfg.0.clone(), TrainConfig { epochs: 1, ..cfg.1.clone() }), &split_dir).run().unwrap();
        let state = std::fs::read_to_string(split_dir.join("checkpoints/epoch-000001/state.json")).unwrap();
        assert!(state.contains("\"open_episode\""), "the checkpoint keeps the episode in progress");
        let mut resumed =
            Trainer::resume(cfg.0.clone(), cfg.1.clone(), env(), env(), &split_dir, String::new()).unwrap();
        resumed.run().unwrap();
        if replay {
            assert!(fingerprint(&straight) == fingerprint(&resumed), "the resumed run differs");
        }
        // Without the replay buffer the weights differ, but the env's
        // episodes are the uninterrupted run's: the same count ended.
        assert_eq!(resumed.progress.episodes, straight.progress.episodes);
        for d in [straight_dir, split_dir] {
            std::fs::remove_dir_all(d).unwrap();
        }
    }
}

#[test]
fn an_episode_that_does_not_replay_ends_and_the_run_goes_on() {
    let cfg = config(EpochEnd::Continue, 150, 2);
    let dir = tmp("epoch-end-tampered");
    trainer(&(cfg.0.clone(), TrainConfig { epochs: 1, ..cfg.1.clone() }), &dir).run().unwrap();
    let path = dir.join("checkpoints/epoch-000001/state.json");
    let mut state: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let obs = &mut state["open_episode"]["obs"][0];
    *obs = serde_json::json!(obs.as_f64().unwrap() + 0.5);
    std::fs::write(&path, state.to_string()).unwrap();
    let mut t = Trainer::resume(cfg.0.clone(), cfg.1.clone(), env(), env(), &dir, String::new()).unwrap();
    assert!(t.open.is_none(), "a mismatched replay is not continued");
    assert_eq!(t.progress.episodes, 1, "the unreplayable episode counts as ended");
    t.run().unwrap();
    assert_eq!(t.epoch(), 2);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_checkpoint_from_before_epoch_end_resumes_only_as_truncate() {
    let cfg = config(EpochEnd::Truncate, 150, 2);
    let dir = tmp("epoch-end-old");
    trainer(&(cfg.0.clone(), TrainConfig { epochs: 1, ..cfg.1.clone() }), &dir).run().unwrap();
    let path = dir.join("checkpoints/epoch-000001/state.json");
    let mut state: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    state.as_object_mut().unwrap().remove("epoch_end");
    std::fs::write(&path, state.to_string()).unwrap();
    let continued = TrainConfig { epoch_end: EpochEnd::Continue, ..cfg.1.clone() };
    let err = Trainer::resume(cfg.0.clone(), continued, env(), env(), &dir, String::new()).unwrap_err().to_string();
    assert!(err.contains("state.json") && err.contains("epoch_end = \"truncate\""), "{err}");
    let mut t = Trainer::resume(cfg.0.clone(), cfg.1.clone(), env(), env(), &dir, String::new()).unwrap();
    t.run().unwrap();
    assert_eq!(t.epoch(), 2);
    std::fs::remove_dir_all(dir).unwrap();
}
