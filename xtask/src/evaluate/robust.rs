//! The robustness suite (section 5.5, Table 1): get up if fallen, then
//! trot at the reference speed without falling again.

use std::ops::ControlFlow;

use anyhow::Result;
use mes_env::Env;
use mes_sim::{QuadrupedEnv, Reference};
use serde::Serialize;

use super::env::eval_env_in;
use super::episode::{Policy, SuiteRun, act_until_done, median};
use super::gait_recovery::{StartPose, UPRIGHT_HOLD_S, UprightHold, is_upright, tilt_deg};
use super::trot::{FALL_HEIGHT_M, joint_deviation};

/// Upright (held for [`UPRIGHT_HOLD_S`]) must begin within this, s.
pub const RECOVERY_DEADLINE_S: f64 = 5.0;
/// After upright, the trot is measured from this much later, s (it starts from rest).
pub const TROT_SETTLE_S: f64 = 2.0;
/// Trotting: mean forward velocity within this of the reference's, m/s.
pub const SPEED_TOLERANCE: f64 = 0.15;
/// After upright, a tilt beyond this is a fall, deg (as is the base below
/// [`FALL_HEIGHT_M`], a termination or unstable physics).
pub const FALL_TILT_DEG: f64 = 45.0;

/// How a robust episode started.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RobustStart {
    Fallen(StartPose),
    Standing,
}

/// One robust episode.
#[derive(Clone, Debug, PartialEq)]
pub struct RobustEpisode {
    pub start: RobustStart,
    /// When the first upright stretch began, s since reset.
    pub time_to_upright_s: Option<f64>,
    /// Fell after being upright.
    pub fell: bool,
    /// Mean body-frame forward velocity from upright + [`TROT_SETTLE_S`]
    /// to the end, m/s; `None` when that window is empty.
    pub forward_velocity: Option<f64>,
    /// Mean over that window's steps and joints of `|q - q_ref(phase)|`, deg.
    pub joint_deviation_deg: Option<f64>,
    pub ret: f64,
    pub steps: usize,
    pub success: bool,
}

/// The reference's mean forward velocity, m/s.
pub fn reference_speed(reference: &Reference) -> f64 {
    let f = reference.frames();
    f.iter().map(|f| f.base_vel[0]).sum::<f64>() / f.len().max(1) as f64
}

/// Resets `env` with `seed` (a robust-task evaluation start) and runs
/// `policy` for [`ROBUST_EPISODE_S`] or until a fall after getting up.
pub fn robust_episode(
    env: &mut QuadrupedEnv,
    policy: &mut Policy<'_>,
    seed: u64,
    reference: &Reference,
) -> RobustEpisode {
    let obs = env.reset(Some(seed));
    let m0 = env.measurement();
    let start = if is_upright(m0) { RobustStart::Standing } else { RobustStart::Fallen(StartPose::of(&m0.gravity)) };
    let hz = env.config().control.policy_hz;
    let mut hold = UprightHold::new((UPRIGHT_HOLD_S * hz).round() as usize);
    let v_ref = reference_speed(reference);
    let mut fell = false;
    let (mut v_sum, mut dev_sum, mut window) = (0.0, 0.0, 0usize);
    let limit = (env.config().episode_s * hz).round() as usize + 1;
    let (ret, steps) = act_until_done(env, policy, obs, limit, |env, s, steps| {
        let m = env.measurement();
        if let Some(k) = hold.update(steps, !s.info.unstable && is_upright(m)) {
            let fallen = s.info.unstable
                || s.terminated
                || m.base_pos[2] < FALL_HEIGHT_M
                || tilt_deg(&m.gravity) > FALL_TILT_DEG;
            if fallen {
                fell = true;
                return ControlFlow::Break(());
            }
            if steps as f64 >= k as f64 + TROT_SETTLE_S * hz {
                v_sum += m.lin_vel[0];
                dev_sum += joint_deviation(m, reference);
                window += 1;
            }
        }
        ControlFlow::Continue(())
    });
    let time_to_upright_s = hold.held_from().map(|k| k as f64 / hz);
    let forward_velocity = (window > 0).then(|| v_sum / window as f64);
    let joint_deviation_deg = (window > 0).then(|| (dev_sum / window as f64).to_degrees());
    // The whole 20 s must pass: an episode cut short by a termination
    // before getting up is no success either.
    let ran_out = steps as f64 >= env.config().episode_s * hz - 0.5;
    let success = !fell
        && ran_out
        && time_to_upright_s.is_some_and(|t| t <= RECOVERY_DEADLINE_S)
        && forward_velocity.is_some_and(|v| (v - v_ref).abs() <= SPEED_TOLERANCE);
    RobustEpisode { start, time_to_upright_s, fell, forward_velocity, joint_deviation_deg, ret, steps, success }
}

/// The robust suite's metrics over episodes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RobustReport {
    pub success_rate: f64,
    /// Episodes that fell after getting up.
    pub fall_rate: f64,
    /// Over the fallen starts that got up, s; `null` when none did.
    pub recovery_time_s_median: Option<f64>,
    /// Fallen starts upright within [`RECOVERY_DEADLINE_S`].
    pub recovery_rate: Option<f64>,
    /// Mean over episodes with a trot window, m/s.
    pub forward_velocity_mean: Option<f64>,
    pub reference_velocity: f64,
    pub joint_deviation_deg: Option<f64>,
    pub return_mean: f64,
    pub return_std: f64,
    pub success_rate_prone: Option<f64>,
    pub success_rate_supine: Option<f64>,
    pub success_rate_side: Option<f64>,
    pub success_rate_standing: Option<f64>,
    pub steps: usize,
}

impl RobustReport {
    pub fn from_episodes(eps: &[RobustEpisode], reference_velocity: f64) -> Self {
        let n = eps.len().max(1) as f64;
        let rate = |start: RobustStart| {
            let of: Vec<&RobustEpisode> = eps.iter().filter(|e| e.start == start).collect();
            (!of.is_empty()).then(|| of.iter().filter(|e| e.success).count() as f64 / of.len() as f64)
        };
        let fallen: Vec<&RobustEpisode> = eps.iter().filter(|e| e.start != RobustStart::Standing).collect();
        let mut times: Vec<f64> = fallen.iter().filter_map(|e| e.time_to_upright_s).collect();
        times.sort_by(f64::total_cmp);
        let median = median(&times);
        let recovered = fallen.iter().filter(|e| e.time_to_upright_s.is_some_and(|t| t <= RECOVERY_DEADLINE_S));
        let mean_of = |xs: Vec<f64>| (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64);
        let (return_mean, return_std) = mes_sac::mean_std(&eps.iter().map(|e| e.ret).collect::<Vec<_>>());
        Self {
            success_rate: eps.iter().filter(|e| e.success).count() as f64 / n,
            fall_rate: eps.iter().filter(|e| e.fell).count() as f64 / n,
            recovery_time_s_median: median,
            recovery_rate: (!fallen.is_empty()).then(|| recovered.count() as f64 / fallen.len() as f64),
            forward_velocity_mean: mean_of(eps.iter().filter_map(|e| e.forward_velocity).collect()),
            reference_velocity,
            joint_deviation_deg: mean_of(eps.iter().filter_map(|e| e.joint_deviation_deg).collect()),
            return_mean,
            return_std,
            success_rate_prone: rate(RobustStart::Fallen(StartPose::Prone)),
            success_rate_supine: rate(RobustStart::Fallen(StartPose::Supine)),
            success_rate_side: rate(RobustStart::Fallen(StartPose::Side)),
            success_rate_standing: rate(RobustStart::Standing),
            steps: eps.iter().map(|e| e.steps).sum(),
        }
    }
}

/// The robust suite on `run`'s seeds.
pub(super) fn report(run: &SuiteRun<'_>) -> Result<RobustReport> {
    let eps = run.episodes(|env, policy, seed, reference| {
        robust_episode(env, policy, seed, reference.expect("the robust suite has a reference"))
    })?;
    let (probe, reference) = eval_env_in(run.spec, run.suite, run.conditions, run.suite.episode_s())?;
    drop(probe);
    let v_ref = reference_speed(&reference.expect("the robust suite has a reference"));
    Ok(RobustReport::from_episodes(&eps, v_ref))
}
