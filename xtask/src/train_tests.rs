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
