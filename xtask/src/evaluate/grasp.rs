//! `cargo xtask evaluate --suite grasp`: a dual-arm grasp policy (a run on
//! the `dual_arm` env's grasp task, e.g. `assets/experts/grasp_standoff`)
//! on held-out cells. Episode i plays the run's env reset with seed
//! `GRASP_FIRST_SEED + seed + i` (the cells `xtask play --robot dual-arm
//! --seed S` draws), the mean action; it succeeds when the episode runs its
//! full length (no early termination: no arm overlap, no wrong link on the
//! box, no topple) and ends with both fingers on the box.

use anyhow::{Result, bail};
use mes_env::Env;
use mes_sim::dual_arm::DualArmTask;

use super::args::{EvaluateArgs, Ranges, SceneArg};
use crate::play_dual_arm::DualArmRun;

/// The first held-out cell: training and its evaluations draw cells from
/// other streams; seeds 1-100 tuned the scripted baselines.
pub const GRASP_FIRST_SEED: u64 = 101;

pub fn evaluate(args: &EvaluateArgs, episodes: usize) -> Result<String> {
    let quadruped_only = args.pushes
        || args.fault.is_some()
        || args.scene != SceneArg::Flat
        || args.ranges != Ranges::Training
        || args.controller != crate::evaluate::Controller::Network
        || args.threads != 1;
    if quadruped_only {
        bail!("--suite grasp takes --checkpoint, --episodes and --seed only (its cells are the run's env's)");
    }
    let (run, mut env) = DualArmRun::load(&args.checkpoint, None)?;
    if env.config().task != DualArmTask::Grasp {
        bail!(
            "{}: `env.dual_arm.task` = {:?}: the grasp suite plays grasp-task runs",
            run.dir.display(),
            env.config().task.name()
        );
    }
    let mut act = run.policy(&env);
    let first = GRASP_FIRST_SEED + args.seed;
    let (mut grasped, mut full_length, mut successes) = (0usize, 0usize, 0usize);
    for i in 0..episodes as u64 {
        let mut obs = env.reset(Some(first + i));
        let ran_out = loop {
            let step = env.step(&act(&obs));
            obs = step.obs;
            if step.terminated {
                break false;
            }
            if step.truncated {
                break true;
            }
        };
        let both = env.measurement().finger_contact == [true, true];
        grasped += both as usize;
        full_length += ran_out as usize;
        successes += (both && ran_out) as usize;
    }
    let json = serde_json::json!({
        "suite": "grasp",
        "checkpoint": args.checkpoint.display().to_string(),
        "episodes": episodes,
        "seed": args.seed,
        "ranges": "training",
        "scene": "the run's cell",
        "cells": format!("{first}-{}", first + episodes as u64 - 1),
        "success_rate": successes as f64 / episodes as f64,
        "grasped_at_end": grasped,
        "full_length": full_length,
    });
    Ok(serde_json::to_string(&json)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mes_pipeline::workspace_root;

    fn args(checkpoint: std::path::PathBuf, seed: u64) -> EvaluateArgs {
        EvaluateArgs {
            checkpoint,
            suite: super::super::args::Suite::Grasp,
            episodes: Some(3),
            seed,
            ranges: Ranges::Training,
            pushes: false,
            fault: None,
            scene: SceneArg::Flat,
            controller: crate::evaluate::Controller::Network,
            threads: 1,
            output: Default::default(),
        }
    }

    #[test]
    fn the_shipped_grasp_expert_succeeds_on_held_out_cells_and_quadruped_runs_are_refused() {
        // Cells 101-103: RESULTS has 58 of cells 101-160 for this expert.
        let expert = workspace_root().join("assets/experts/grasp_standoff");
        let line = evaluate(&args(expert.clone(), 0), 3).unwrap();
        let v: serde_json::Value = serde_json::from_str(&line).unwrap();
        assert_eq!((v["success_rate"].as_f64(), v["cells"].as_str()), (Some(1.0), Some("101-103")), "{line}");
        let trot = workspace_root().join("assets/experts/trot");
        let err = evaluate(&args(trot, 0), 1).unwrap_err().to_string();
        assert!(err.contains("dual_arm"), "{err}");
        let mut bad = args(expert, 0);
        bad.pushes = true;
        assert!(evaluate(&bad, 1).unwrap_err().to_string().contains("--suite grasp takes"));
    }
}
