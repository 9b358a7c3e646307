//! The gait-recovery suite: from the task's fallen starts (prone, supine,
//! a side), upright for a second within a 5 s episode; the time it took,
//! by start pose.

use std::ops::ControlFlow;

use anyhow::Result;
use mes_env::Env;
use mes_sac::mean_std;
use mes_sim::{Measurement, QuadrupedEnv};
use serde::Serialize;

use super::episode::{Policy, SuiteRun, act_until_done, median, step_limit};

/// Upright is a tilt of at most this, deg ...
pub const UPRIGHT_TILT_DEG: f64 = 20.0;
/// ... with the base at least this high, m ...
pub const UPRIGHT_HEIGHT_M: f64 = 0.35;
/// ... held for this long, s.
pub const UPRIGHT_HOLD_S: f64 = 1.0;

/// Base tilt from the body-frame gravity vector: the angle to `(0, 0, -1)`, deg.
pub fn tilt_deg(gravity: &[f64; 3]) -> f64 {
    let norm = gravity.iter().map(|g| g * g).sum::<f64>().sqrt();
    if !(norm > 0.0) {
        return 180.0;
    }
    (-gravity[2] / norm).clamp(-1.0, 1.0).acos().to_degrees()
}

/// Tilt at most [`UPRIGHT_TILT_DEG`] and base at least [`UPRIGHT_HEIGHT_M`] high.
pub fn is_upright(m: &Measurement) -> bool {
    tilt_deg(&m.gravity) <= UPRIGHT_TILT_DEG && m.base_pos[2] >= UPRIGHT_HEIGHT_M
}

/// Finds the first stretch of `hold` consecutive upright policy steps.
#[derive(Clone, Debug)]
pub struct UprightHold {
    hold: usize,
    run_start: Option<usize>,
    held_from: Option<usize>,
}

impl UprightHold {
    pub fn new(hold: usize) -> Self {
        Self { hold: hold.max(1), run_start: None, held_from: None }
    }

    /// Feeds whether the robot is upright after policy step `step` (1, 2,
    /// ..., consecutive); returns the step the first stretch of `hold`
    /// upright steps began at, once one is complete.
    pub fn update(&mut self, step: usize, upright: bool) -> Option<usize> {
        if self.held_from.is_none() {
            if upright {
                let start = *self.run_start.get_or_insert(step);
                if step + 1 - start >= self.hold {
                    self.held_from = Some(start);
                }
            } else {
                self.run_start = None;
            }
        }
        self.held_from
    }

    pub fn held_from(&self) -> Option<usize> {
        self.held_from
    }
}

/// How a gait-recovery episode started, from the body-frame gravity vector
/// at reset: along the body z axis for prone and supine, along y on a side.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StartPose {
    /// On the belly: gravity points down the body z axis (`g_z < 0`).
    Prone,
    /// On the back (`g_z > 0`).
    Supine,
    /// On the left or right side (`|g_y| > |g_z|`).
    Side,
}

impl StartPose {
    pub fn of(gravity: &[f64; 3]) -> Self {
        match gravity {
            [_, y, z] if y.abs() > z.abs() => StartPose::Side,
            [_, _, z] if *z < 0.0 => StartPose::Prone,
            _ => StartPose::Supine,
        }
    }
}

/// One gait-recovery episode.
#[derive(Clone, Debug, PartialEq)]
pub struct RecoveryEpisode {
    pub start: StartPose,
    /// When the first upright stretch of [`UPRIGHT_HOLD_S`] began, s since
    /// reset; `None` when there was none.
    pub time_to_upright_s: Option<f64>,
    pub ret: f64,
    pub steps: usize,
}

/// Resets `env` with `seed` (the gait-recovery task's fallen start) and
/// runs `policy` for the whole episode (the return covers all of it).
pub fn recovery_episode(env: &mut QuadrupedEnv, policy: &mut Policy<'_>, seed: u64) -> RecoveryEpisode {
    let obs = env.reset(Some(seed));
    let start = StartPose::of(&env.measurement().gravity);
    let hz = env.config().control.policy_hz;
    let mut hold = UprightHold::new((UPRIGHT_HOLD_S * hz).round() as usize);
    let limit = step_limit(env);
    let (ret, steps) = act_until_done(env, policy, obs, limit, |env, s, step| {
        if !s.info.unstable {
            hold.update(step, is_upright(env.measurement()));
        }
        ControlFlow::Continue(())
    });
    RecoveryEpisode { start, time_to_upright_s: hold.held_from().map(|k| k as f64 / hz), ret, steps }
}

/// The gait-recovery suite's metrics over episodes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RecoveryReport {
    /// Fraction of episodes upright for [`UPRIGHT_HOLD_S`] without a break.
    pub success_rate: f64,
    /// Median over the successful episodes, s; `null` when none succeeded.
    pub time_to_upright_s_median: Option<f64>,
    pub return_mean: f64,
    pub return_std: f64,
    /// By start pose; `null` when no episode started so.
    pub success_rate_prone: Option<f64>,
    pub success_rate_supine: Option<f64>,
    pub success_rate_side: Option<f64>,
    pub episodes_prone: usize,
    pub episodes_supine: usize,
    pub episodes_side: usize,
    pub steps: usize,
}

impl RecoveryReport {
    pub fn from_episodes(eps: &[RecoveryEpisode]) -> Self {
        let rate = |pose: Option<StartPose>| {
            let of: Vec<&RecoveryEpisode> = eps.iter().filter(|e| pose.is_none_or(|p| e.start == p)).collect();
            let ok = of.iter().filter(|e| e.time_to_upright_s.is_some()).count();
            (!of.is_empty()).then(|| ok as f64 / of.len() as f64)
        };
        let mut times: Vec<f64> = eps.iter().filter_map(|e| e.time_to_upright_s).collect();
        times.sort_by(f64::total_cmp);
        let median = median(&times);
        let (return_mean, return_std) = mean_std(&eps.iter().map(|e| e.ret).collect::<Vec<_>>());
        let count = |p| eps.iter().filter(|e| e.start == p).count();
        Self {
            success_rate: rate(None).unwrap_or(0.0),
            time_to_upright_s_median: median,
            return_mean,
            return_std,
            success_rate_prone: rate(Some(StartPose::Prone)),
            success_rate_supine: rate(Some(StartPose::Supine)),
            success_rate_side: rate(Some(StartPose::Side)),
            episodes_prone: count(StartPose::Prone),
            episodes_supine: count(StartPose::Supine),
            episodes_side: count(StartPose::Side),
            steps: eps.iter().map(|e| e.steps).sum(),
        }
    }
}

/// One gait-recovery episode per seed, in order (the command runs
/// [`recovery_episode`] on its threads itself).
#[cfg_attr(not(test), allow(dead_code))]
pub fn evaluate_gait_recovery(env: &mut QuadrupedEnv, policy: &mut Policy<'_>, seeds: &[u64]) -> RecoveryReport {
    let eps: Vec<RecoveryEpisode> = seeds.iter().map(|&s| recovery_episode(env, policy, s)).collect();
    RecoveryReport::from_episodes(&eps)
}

/// The gait-recovery suite on `run`'s seeds.
pub(super) fn report(run: &SuiteRun<'_>) -> Result<RecoveryReport> {
    let eps = run.episodes(|env, policy, seed, _| recovery_episode(env, policy, seed))?;
    Ok(RecoveryReport::from_episodes(&eps))
}
