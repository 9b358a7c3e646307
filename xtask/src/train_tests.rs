//! `kill -9` of a real training process between an epoch's log row and its
//! checkpoint (issue 16, item 1): the resumed run's logs equal an
//! uninterrupted run's, every column but the timings.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use mes_pipeline::train_run;
use mes_pipeline::{RunConfig, workspace_root};

fn config() -> RunConfig {
    let mut c = RunConfig::load(&workspace_root().join("configs/pendulum.toml")).unwrap();
    c.train.epochs = 4;
    c.train.steps_per_epoch = 150;
    c.train.eval_episodes = 1;
    c.train.checkpoint_every = 1;
    c.train.checkpoint_replay = true;
    c.train.threads = 1;
    c.train.progress = false;
    c.sac.hidden = vec![16, 16];
    c.sac.batch_size = 32;
    c.sac.learning_starts = 100;
    c
}

/// The child: trains `config()` into `MES_CHILD_RUN` (fresh or resumed).
#[test]
#[ignore = "the child process of a_run_killed_between_log_and_checkpoint_resumes_to_the_same_logs"]
fn child_training_process() {
    let Ok(dir) = std::env::var("MES_CHILD_RUN") else { return };
    let dir = Path::new(&dir);
    train_run(&config(), dir, dir.join("checkpoints/latest").exists()).unwrap();
}

/// The log without its timing columns (`wall_s`, `updates_per_s`).
fn log_without_timings(dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("log.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len()).filter(|&i| !["wall_s", "updates_per_s"].contains(&header[i])).collect();
    let mut rows = vec![keep.iter().map(|&i| header[i].to_string()).collect()];
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        rows.push(keep.iter().map(|&i| cells[i].to_string()).collect());
    }
    rows
}

#[test]
fn a_run_killed_between_log_and_checkpoint_resumes_to_the_same_logs() {
    let base = std::env::temp_dir().join(format!("mes-kill9-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let (killed, clean) = (base.join("killed"), base.join("clean"));
    std::fs::create_dir_all(&killed).unwrap();
    train_run(&config(), &clean, false).unwrap();
    let child = |stall: Option<&str>| {
        let mut cmd = Command::new(std::env::current_exe().unwrap());
        cmd.args(["--exact", "train_tests::child_training_process", "--ignored", "--nocapture"])
            .env("MES_CHILD_RUN", &killed);
        match stall {
            Some(epoch) => cmd.env("MES_FAULT_STALL_AFTER_LOG", epoch),
            None => cmd.env_remove("MES_FAULT_STALL_AFTER_LOG"),
        };
        cmd.stdout(std::process::Stdio::null()).stderr(std::process::Stdio::null()).spawn().unwrap()
    };
    let mut proc = child(Some("2"));
    let started = Instant::now();
    while !killed.join("stalled").exists() {
        assert!(started.elapsed() < Duration::from_secs(300), "the child never reached the stall point");
        assert!(proc.try_wait().unwrap().is_none(), "the child exited before the stall point");
        std::thread::sleep(Duration::from_millis(20));
    }
    // kill -9 by process id, in the gap between epoch 2's log row and its checkpoint.
    let status = Command::new("kill").args(["-9", &proc.id().to_string()]).status().unwrap();
    assert!(status.success());
    let exit = proc.wait().unwrap();
    assert!(!exit.success(), "killed, not finished");
    let log = std::fs::read_to_string(killed.join("log.csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + 2, "rows of epochs 1 and 2 were written: {log}");
    assert_eq!(std::fs::read_to_string(killed.join("checkpoints/latest")).unwrap().trim(), "epoch-000001");
    std::fs::remove_file(killed.join("stalled")).unwrap();
    // Resume in a fresh process, as a user would.
    let resumed = child(None).wait().unwrap();
    assert!(resumed.success());
    assert_eq!(log_without_timings(&killed), log_without_timings(&clean));
    let jsonl = std::fs::read_to_string(killed.join("log.jsonl")).unwrap();
    assert_eq!(jsonl.lines().count(), 4, "each epoch once in log.jsonl: {jsonl}");
    let _ = std::fs::remove_dir_all(&base);
}

/// Issue 16, item 6: a network too large for memory is refused by
/// validation, naming the field, before anything is allocated.
#[test]
fn a_network_that_cannot_fit_is_refused_up_front() {
    let mut c = config();
    c.sac.hidden = vec![1_000_000, 1_000_000];
    let err = format!("{:#}", c.validate().unwrap_err());
    assert!(err.contains("sac.hidden") && err.contains("1000000"), "{err}");
    let mut c = config();
    c.sac.buffer_size = 60_000_000;
    assert!(format!("{:#}", c.validate().unwrap_err()).contains("sac.buffer_size"));
}

/// Item 8: a run whose checkpoints cannot be written fails before its
/// first epoch (a file where `checkpoints/` should be; as root, a
/// read-only directory restricts nothing), and writes no log row.
#[test]
fn unwritable_checkpoints_fail_before_any_epoch() {
    let dir = std::env::temp_dir().join(format!("mes-unwritable-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // A run directory of ours (marked), broken.
    mes_sac::run_dir::mark(&dir, "run").unwrap();
    std::fs::write(dir.join("checkpoints"), "not a directory").unwrap();
    let err = format!("{:#}", train_run(&config(), &dir, false).unwrap_err());
    assert!(err.contains("checkpoints cannot be written"), "{err}");
    assert!(!dir.join("log.csv").exists(), "no epoch ran");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Item 9: `--threads 100000` and `play --seconds nan` are refused with the
/// field or flag and the value; `learning_starts` beyond the run trains
/// (a warm-up-only run is legitimate) but makes no update.
#[test]
fn out_of_range_counts_are_refused_and_a_warm_up_only_run_makes_no_update() {
    let mut c = config();
    c.train.threads = 100_000;
    let err = format!("{:#}", c.validate().unwrap_err());
    assert!(err.contains("train.threads") && err.contains("100000"), "{err}");
    use clap::Parser;
    let crate::Command::Play(args) =
        crate::Cli::try_parse_from(["xtask", "play", "--controller", "baseline-trot", "--seconds", "nan"])
            .unwrap()
            .command
    else {
        panic!("play")
    };
    let err = crate::play::run(&args).unwrap_err().to_string();
    assert!(err.contains("--seconds NaN"), "{err}");
    let crate::Command::Eval(args) =
        crate::Cli::try_parse_from(["xtask", "eval", "--checkpoint", "x", "--episodes", "0"]).unwrap().command
    else {
        panic!("eval")
    };
    let err = crate::train::eval(&args).unwrap_err().to_string();
    assert!(err.contains("--episodes 0"), "{err}");
    let dir = std::env::temp_dir().join(format!("mes-warmup-only-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut c = config();
    c.train.epochs = 1;
    c.sac.learning_starts = 100_000;
    let trainer = train_run(&c, &dir, false).unwrap();
    assert_eq!(trainer.sac().updates(), 0);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Item 5 of the reliability issue: while a training process writes a
/// run directory, a second writer is refused, told the holder's pid, and
/// the first one's files are untouched; after it is killed (SIGKILL
/// leaves no stale lock) the run resumes.
#[test]
fn a_second_writer_is_refused_while_a_run_is_training() {
    let dir = std::env::temp_dir().join(format!("mes-two-writers-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut proc = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "train_tests::child_training_process", "--ignored", "--nocapture"])
        .env("MES_CHILD_RUN", &dir)
        .env("MES_FAULT_STALL_AFTER_LOG", "1")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !dir.join("stalled").exists() {
        assert!(started.elapsed() < Duration::from_secs(300), "the child never reached the stall point");
        assert!(proc.try_wait().unwrap().is_none(), "the child exited before the stall point");
        std::thread::sleep(Duration::from_millis(20));
    }
    let log = std::fs::read_to_string(dir.join("log.csv")).unwrap();
    for resume in [false, true] {
        let err = format!("{:#}", train_run(&config(), &dir, resume).unwrap_err());
        assert!(err.contains(&format!("process {}", proc.id())), "{err}");
    }
    assert_eq!(std::fs::read_to_string(dir.join("log.csv")).unwrap(), log, "the refused writer wrote");
    Command::new("kill").args(["-9", &proc.id().to_string()]).status().unwrap();
    proc.wait().unwrap();
    std::fs::remove_file(dir.join("stalled")).unwrap();
    let mut c = config();
    c.train.epochs = 1;
    train_run(&c, &dir, false).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}

/// `epoch_end = "continue"` on the quadruped: episodes run across epochs
/// of 4 steps while the curriculum changes the pushes (one every 1-2 steps)
/// under them; a run resumed after epoch 4 (its episode rebuilt by replaying
/// the checkpoint's actions and epoch boundaries) logs what an uninterrupted
/// run logs.
#[test]
fn a_quadruped_episode_across_epochs_resumes_to_the_same_logs() {
    let root = workspace_root();
    let text = std::fs::read_to_string(root.join("configs/locomotion/trot.toml")).unwrap();
    let head = &text[..text.find("[env.sim.pushes]").unwrap()];
    let stages: String = [(0, 2.0, 4.0), (1, 20.0, 30.0), (2, 5.0, 10.0), (3, 30.0, 40.0), (4, 10.0, 15.0), (5, 25.0, 30.0)]
        .iter()
        .map(|(e, lo, hi)| {
            format!("[[env.sim.curriculum]]\nfrom_epoch = {e}\npush_magnitude = [{lo:.1}, {hi:.1}]\nregularisation_scale = 0.{}\n", e + 3)
        })
        .collect();
    let toml = format!(
        "{head}
[env.sim.pushes]
magnitude = [2.0, 4.0]
interval_s = [0.04, 0.08]
{stages}
[sac]
precision = \"f32\"
hidden = [16, 16]
batch_size = 8
learning_starts = 10
[train]
seed = 5
epochs = 8
steps_per_epoch = 4
eval_episodes = 1
checkpoint_replay = true
threads = 1
progress = false
"
    );
    let mut config = RunConfig::parse(&toml, Path::new("inline.toml")).unwrap();
    assert_eq!(config.train.epoch_end, mes_sac::EpochEnd::Continue, "the default");
    let base = std::env::temp_dir().join(format!("mes-epoch-end-quadruped-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let (straight, split) = (base.join("straight"), base.join("split"));
    // Take the first seed whose checkpoint after epoch 4 holds an episode
    // that began in an earlier epoch (the case under test).
    let crossing = (5..25).find(|&seed| {
        config.train.seed = seed;
        let mut first = config.clone();
        first.train.epochs = 4;
        let _ = std::fs::remove_dir_all(&split);
        train_run(&first, &split, false).unwrap();
        let state = std::fs::read_to_string(split.join("checkpoints/epoch-000004/state.json")).unwrap();
        let state: serde_json::Value = serde_json::from_str(&state).unwrap();
        state["open_episode"]["epochs"].as_array().is_some_and(|e| !e.is_empty())
    });
    assert!(crossing.is_some(), "no seed's epoch 4 ended inside an episode begun before it");
    train_run(&config, &straight, false).unwrap();
    train_run(&config, &split, true).unwrap();
    assert_eq!(log_without_timings(&straight), log_without_timings(&split));
    let _ = std::fs::remove_dir_all(&base);
}
