//! Nothing a user wrote is destroyed (the reliability issue's items 1-3
//! and 5, and the closed pipe): each test fails on the code before it.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use mes_pipeline::{RunConfig, train_run, workspace_root};

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mes-safety-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// A tiny Pendulum run config: one epoch of 120 steps.
fn tiny() -> RunConfig {
    let mut c = RunConfig::load(&workspace_root().join("configs/pendulum.toml")).unwrap();
    c.train.epochs = 1;
    c.train.steps_per_epoch = 120;
    c.train.eval_episodes = 1;
    c.train.progress = false;
    c.train.threads = 1;
    c.sac.hidden = vec![8, 8];
    c.sac.batch_size = 16;
    c.sac.learning_starts = 100;
    c
}

/// Every file of `dir` with its bytes, sorted by name.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .filter(|e| e.path().is_file())
        .map(|e| (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap()))
        .collect();
    out.sort();
    out
}

fn ship(run: &Path, out: &Path, force: bool) -> anyhow::Result<()> {
    use clap::Parser;
    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        ship: crate::ship::ShipArgs,
    }
    let mut args = vec!["ship".to_string(), "--run".into(), run.display().to_string()];
    args.extend(["--out".into(), out.display().to_string(), "--command".into(), "test".into()]);
    if force {
        args.push("--force".into());
    }
    crate::ship::run(&Cli::try_parse_from(args).unwrap().ship)
}

/// Item 2: shipping onto an existing expert is refused without --force
/// and writes nothing; with --force the new expert replaces the old one
/// whole (no file of the old left beside the new); a ship that fails
/// leaves the old expert as it was.
#[test]
fn ship_refuses_an_existing_expert_and_replaces_it_whole_when_forced() {
    let base = temp("ship");
    let run = base.join("run");
    train_run(&tiny(), &run, false).unwrap();
    let expert = base.join("expert");
    std::fs::create_dir_all(&expert).unwrap();
    std::fs::write(expert.join("v.safetensors"), b"an older expert's V network").unwrap();
    std::fs::write(expert.join("README.md"), b"mine").unwrap();
    let before = files(&expert);
    let err = format!("{:#}", ship(&run, &expert, false).unwrap_err());
    assert!(err.contains("--force"), "{err}");
    assert_eq!(files(&expert), before, "a refused ship wrote into the expert");
    let not_a_run = base.join("empty");
    std::fs::create_dir_all(not_a_run.join("checkpoints")).unwrap();
    assert!(ship(&not_a_run, &expert, true).is_err());
    assert_eq!(files(&expert), before, "a failed ship changed the old expert");
    ship(&run, &expert, true).unwrap();
    let after = files(&expert);
    assert!(after.iter().any(|(n, b)| n == "actor.safetensors" && !b.is_empty()));
    assert!(after.iter().all(|(n, b)| n != "v.safetensors" || b != b"an older expert's V network"), "mixed expert");
    let leftovers: Vec<_> = std::fs::read_dir(&base)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "temporary siblings left: {leftovers:?}");
    std::fs::remove_dir_all(&base).unwrap();
}

/// Item 1: `ship --run E --out E --force` (a README refreshed in place)
/// keeps every file of the expert whole; `train --resume-from E --out E`
/// is refused and leaves E alone.
#[test]
fn an_expert_refreshed_in_place_keeps_its_files() {
    let base = temp("in-place");
    let run = base.join("run");
    train_run(&tiny(), &run, false).unwrap();
    let expert = base.join("expert");
    ship(&run, &expert, false).unwrap();
    let before = files(&expert);
    ship(&expert, &expert, true).unwrap();
    let after = files(&expert);
    assert_eq!(after.len(), before.len());
    for ((n, a), (m, b)) in before.iter().zip(&after) {
        assert_eq!(n, m);
        assert!(!b.is_empty(), "{n} truncated");
        if n != "README.md" {
            assert_eq!(a, b, "{n} changed");
        }
    }
    let err = format!("{:#}", crate::ship::adopt(&expert, &expert).unwrap_err());
    assert!(err.contains("itself"), "{err}");
    assert_eq!(files(&expert), after);
    std::fs::remove_dir_all(&base).unwrap();
}

/// Item 3: a fresh run into a directory of the user's (here a shipped
/// expert's files without mes's marker) is refused, naming the files, and
/// replaces none of them.
#[test]
fn a_fresh_run_into_a_users_directory_is_refused() {
    let dir = temp("foreign");
    std::fs::create_dir_all(dir.join("checkpoints/epoch-000003")).unwrap();
    std::fs::write(dir.join("config.toml"), b"# my config").unwrap();
    std::fs::write(dir.join("log.csv"), b"epoch\n1\n").unwrap();
    let err = format!("{:#}", train_run(&tiny(), &dir, false).unwrap_err());
    assert!(err.contains("config.toml") && err.contains("did not write"), "{err}");
    assert_eq!(std::fs::read(dir.join("config.toml")).unwrap(), b"# my config");
    assert_eq!(std::fs::read(dir.join("log.csv")).unwrap(), b"epoch\n1\n");
    assert!(dir.join("checkpoints/epoch-000003").is_dir(), "the sweep removed a directory it did not make");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The child of the closed-pipe test: prints until its reader is gone.
#[test]
#[ignore = "the child process of a_closed_pipe_ends_the_process_quietly"]
fn child_prints_forever() {
    if std::env::var("MES_CHILD_PRINT").is_err() {
        return;
    }
    crate::quiet_on_a_closed_pipe();
    loop {
        println!("a line for a reader that has gone");
    }
}

/// `cargo xtask ... | head`: the process ends by SIGPIPE, as `ls` does,
/// instead of panicking with "failed printing to stdout".
#[test]
fn a_closed_pipe_ends_the_process_quietly() {
    use std::io::Read;
    use std::os::unix::process::ExitStatusExt;
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "safety_tests::child_prints_forever", "--ignored", "--nocapture", "--test-threads", "1"])
        .env("MES_CHILD_PRINT", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = [0u8; 64];
    child.stdout.take().unwrap().read_exact(&mut first).unwrap();
    // The reader is dropped here: the pipe is closed.
    let status = child.wait().unwrap();
    let mut stderr = String::new();
    child.stderr.take().unwrap().read_to_string(&mut stderr).unwrap();
    assert_eq!(status.signal(), Some(libc::SIGPIPE), "{status:?}: {stderr}");
    assert!(!stderr.contains("Broken pipe"), "{stderr}");
}

/// "Also": `--resume` of a run whose `config.toml` was edited (here its
/// learning rate) is refused, naming the changed line; with
/// `--allow-config-change` it resumes and the change is kept in the run's
/// `config_changes.log`. A changed `--epochs` is what a resume is for.
/// `compute.json` keeps one entry per segment.
#[test]
fn a_resume_with_an_edited_config_is_refused_unless_allowed() {
    use clap::Parser;
    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        train: crate::train::TrainArgs,
    }
    let dir = temp("edited");
    train_run(&tiny(), &dir, false).unwrap();
    let resume = |extra: &[&str]| {
        let mut args = vec!["train", "--resume", dir.to_str().unwrap(), "--epochs", "2", "--quiet", "--json"];
        args.extend(extra);
        crate::train::train(&Cli::try_parse_from(args).unwrap().train)
    };
    let text = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    let lr = text.lines().find(|l| l.starts_with("lr = ")).unwrap().to_string();
    std::fs::write(dir.join("config.toml"), text.replace(&lr, "lr = 0.01")).unwrap();
    let err = format!("{:#}", resume(&[]).unwrap_err());
    assert!(err.contains("+ lr = 0.01") && err.contains(&format!("- {lr}")), "{err}");
    assert_eq!(std::fs::read_to_string(dir.join("checkpoints/latest")).unwrap().trim(), "epoch-000001");
    resume(&["--allow-config-change"]).unwrap();
    let log = std::fs::read_to_string(dir.join("config_changes.log")).unwrap();
    assert!(log.contains("+ lr = 0.01"), "{log}");
    // compute.json says what each segment ran on, not only the last one.
    let compute: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("compute.json")).unwrap()).unwrap();
    let from: Vec<u64> = compute.as_array().unwrap().iter().map(|s| s["from_epoch"].as_u64().unwrap()).collect();
    assert_eq!(from, [0, 1], "{compute}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Item 6: `play --out RUN` would replace the run's `summary.json`, and
/// `record-reference` onto an existing file (its old default was the
/// shipped reference) replaced it unasked: both refused before any work.
#[test]
fn outputs_never_land_on_a_runs_files_or_the_shipped_reference() {
    let dir = temp("play-out");
    train_run(&tiny(), &dir, false).unwrap();
    let err = format!("{:#}", crate::play::refuse_run_dir(&dir).unwrap_err());
    assert!(err.contains("run or expert directory"), "{err}");
    crate::play::refuse_run_dir(&dir.join("played")).unwrap();
    let reference = dir.join("reference.csv");
    std::fs::write(&reference, b"mine").unwrap();
    use clap::Parser;
    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        record: crate::play::RecordArgs,
    }
    let args = Cli::try_parse_from([
        "record-reference",
        "--seconds",
        "2",
        "--settle",
        "1",
        "--out",
        reference.to_str().unwrap(),
    ])
    .unwrap();
    let err = format!("{:#}", crate::play::record(&args.record).unwrap_err());
    assert!(err.contains("--force"), "{err}");
    assert_eq!(std::fs::read(&reference).unwrap(), b"mine");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// "Also": a study of two configs with one file name is refused before
/// any run (they would share `<name>-s<seed>`); a study's fresh runs pass
/// the run-directory claim (it writes their config.toml first).
#[test]
fn a_study_refuses_two_configs_of_one_name_and_trains_the_others() {
    use clap::Parser;
    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        study: crate::study::StudyArgs,
    }
    let base = temp("study");
    std::fs::create_dir_all(base.join("a")).unwrap();
    std::fs::write(base.join("a/tiny.toml"), tiny().to_toml()).unwrap();
    std::fs::create_dir_all(base.join("b")).unwrap();
    std::fs::write(base.join("b/tiny.toml"), tiny().to_toml()).unwrap();
    let parse = |configs: &[&str]| {
        let mut args =
            vec!["study".to_string(), "--seeds".into(), "1".into(), "--checkpoint-steps".into(), "100".into()];
        args.extend(["--out".into(), base.join("out").display().to_string()]);
        for c in configs {
            args.extend(["--config".into(), base.join(c).display().to_string()]);
        }
        Cli::try_parse_from(args).unwrap().study
    };
    let err = format!("{:#}", crate::study::run(&parse(&["a/tiny.toml", "b/tiny.toml"])).unwrap_err());
    assert!(err.contains("share the name"), "{err}");
    assert!(!base.join("out").exists(), "a refused study made its directory");
    crate::study::run(&parse(&["a/tiny.toml"])).unwrap();
    assert!(base.join("out/tiny-s0/checkpoints/latest").exists());
    std::fs::remove_dir_all(&base).unwrap();
}

/// Item 7: an expert shipped from a run that checkpointed its replay
/// buffer trains on with `--resume-from` (ship dropped the buffer but kept
/// its counts, so every resume failed); one shipped before the fix is
/// mended on adoption; a `--resume-from` that fails leaves no directory
/// behind to block the retry.
#[test]
fn an_expert_from_a_run_with_its_buffer_trains_on_and_a_failed_adoption_leaves_nothing() {
    use clap::Parser;
    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        train: crate::train::TrainArgs,
    }
    let (run, expert, out) = (temp("replay-run"), temp("replay-expert"), temp("replay-out"));
    let mut c = tiny();
    c.train.checkpoint_replay = true;
    train_run(&c, &run, false).unwrap();
    ship(&run, &expert, false).unwrap();
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(expert.join("state.json")).unwrap()).unwrap();
    assert!(state["replay"].is_null(), "the shipped state counts a buffer it does not hold: {state}");
    let train_on = || {
        let args = ["train", "--resume-from", expert.to_str().unwrap(), "--out", out.to_str().unwrap()];
        let args = args.into_iter().chain(["--epochs", "2", "--quiet", "--json"]);
        crate::train::train(&Cli::try_parse_from(args).unwrap().train)
    };
    train_on().unwrap();
    std::fs::remove_dir_all(&out).unwrap();
    // As ship wrote it before: the counts of a buffer it left behind.
    let mut old = state.clone();
    old["replay"] = serde_json::json!([120, 120, 1000000]);
    std::fs::write(expert.join("state.json"), old.to_string()).unwrap();
    train_on().unwrap();
    std::fs::remove_dir_all(&out).unwrap();
    // A corrupt expert: refused, and nothing left where --out points.
    let actor = std::fs::read(expert.join("actor.safetensors")).unwrap();
    std::fs::write(expert.join("actor.safetensors"), &actor[..actor.len() / 2]).unwrap();
    assert!(train_on().is_err());
    assert!(!out.exists(), "the failed adoption left {}", out.display());
    std::fs::write(expert.join("actor.safetensors"), &actor).unwrap();
    train_on().unwrap();
    for d in [run, expert, out] {
        std::fs::remove_dir_all(d).unwrap();
    }
}
