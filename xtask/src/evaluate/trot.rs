//! The trot suite: from the trot task's reference starts, 10 s without a
//! fall; forward speed and the joints' deviation from the reference.

use std::ops::ControlFlow;

use anyhow::Result;
use mes_env::Env;
use mes_sac::mean_std;
use mes_sim::{Measurement, QuadrupedEnv, Reference};
use serde::Serialize;

use super::episode::{Policy, SuiteRun, act_until_done, step_limit};

/// Trot: the base below this is a fall, m.
pub const FALL_HEIGHT_M: f64 = 0.25;

/// One trot episode.
#[derive(Clone, Debug, PartialEq)]
pub struct TrotEpisode {
    /// Terminated before the time limit, unstable, or the base below
    /// [`FALL_HEIGHT_M`].
    pub fell: bool,
    /// Base displacement along world x over the time simulated, m/s.
    pub forward_velocity: f64,
    /// Mean over steps and joints of `|q - q_ref(phase)|`, deg.
    pub joint_deviation_deg: f64,
    pub ret: f64,
    pub steps: usize,
}

/// Resets `env` with `seed` (the trot task's reference start) and runs
/// `policy` until the time limit or a fall; `reference` is the trot task's.
pub fn trot_episode(env: &mut QuadrupedEnv, policy: &mut Policy<'_>, seed: u64, reference: &Reference) -> TrotEpisode {
    let obs = env.reset(Some(seed));
    let (x0, t0) = (env.measurement().base_pos[0], env.measurement().time_s);
    let (mut fell, mut deviation) = (false, 0.0);
    let limit = step_limit(env);
    let (ret, steps) = act_until_done(env, policy, obs, limit, |env, s, _| {
        if s.info.unstable {
            // The measurement is the last finite one; this step adds nothing.
            fell = true;
            return ControlFlow::Break(());
        }
        let m = env.measurement();
        deviation += joint_deviation(m, reference);
        fell = s.terminated || m.base_pos[2] < FALL_HEIGHT_M;
        if fell { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
    });
    let m = env.measurement();
    let duration = m.time_s - t0;
    TrotEpisode {
        fell,
        forward_velocity: if duration > 0.0 { (m.base_pos[0] - x0) / duration } else { 0.0 },
        joint_deviation_deg: (deviation / steps.max(1) as f64).to_degrees(),
        ret,
        steps,
    }
}

/// Mean over the joints of `|q - q_ref(phase)|` at `m`'s time, rad.
pub fn joint_deviation(m: &Measurement, reference: &Reference) -> f64 {
    let f = reference.at(m.time_s / reference.period_s());
    m.q.iter().zip(&f.q).map(|(q, r)| (q - r).abs()).sum::<f64>() / m.q.len() as f64
}

/// The trot suite's metrics over episodes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrotReport {
    /// Fraction of episodes without a fall.
    pub success_rate: f64,
    pub fall_rate: f64,
    /// Mean over episodes of [`TrotEpisode::forward_velocity`], m/s.
    pub forward_velocity_mean: f64,
    /// Mean over episodes of [`TrotEpisode::joint_deviation_deg`].
    pub joint_deviation_deg: f64,
    pub return_mean: f64,
    pub return_std: f64,
    /// Policy steps over all episodes.
    pub steps: usize,
}

impl TrotReport {
    pub fn from_episodes(eps: &[TrotEpisode]) -> Self {
        let n = eps.len().max(1) as f64;
        let fall_rate = eps.iter().filter(|e| e.fell).count() as f64 / n;
        let (return_mean, return_std) = mean_std(&eps.iter().map(|e| e.ret).collect::<Vec<_>>());
        Self {
            success_rate: 1.0 - fall_rate,
            fall_rate,
            forward_velocity_mean: eps.iter().map(|e| e.forward_velocity).sum::<f64>() / n,
            joint_deviation_deg: eps.iter().map(|e| e.joint_deviation_deg).sum::<f64>() / n,
            return_mean,
            return_std,
            steps: eps.iter().map(|e| e.steps).sum(),
        }
    }
}

/// One trot episode per seed, in order (the command runs [`trot_episode`]
/// on its threads itself).
#[cfg_attr(not(test), allow(dead_code))]
pub fn evaluate_trot(
    env: &mut QuadrupedEnv,
    policy: &mut Policy<'_>,
    seeds: &[u64],
    reference: &Reference,
) -> TrotReport {
    let eps: Vec<TrotEpisode> = seeds.iter().map(|&s| trot_episode(env, policy, s, reference)).collect();
    TrotReport::from_episodes(&eps)
}

/// The trot suite on `run`'s seeds.
pub(super) fn report(run: &SuiteRun<'_>) -> Result<TrotReport> {
    let eps = run.episodes(|env, policy, seed, reference| {
        trot_episode(env, policy, seed, reference.expect("the trot suite has a reference"))
    })?;
    Ok(TrotReport::from_episodes(&eps))
}
