//! The episodes of `cargo xtask evaluate` and their metrics, independent of
//! checkpoints: a policy is any closure from the env (its true state) and
//! its last observation to an action in the env's units (`[-1, 1]^12`).

use mes_env::Env;
use mes_sac::mean_std;
use mes_sim::{Measurement, QuadrupedEnv, Reference};
use serde::Serialize;

/// A policy: the action for the env's state and the observation it emitted.
pub type Policy<'a> = dyn FnMut(&QuadrupedEnv, &[f32]) -> Vec<f32> + 'a;

/// Trot: the base below this is a fall, m.
pub const FALL_HEIGHT_M: f64 = 0.25;
/// Gait recovery: upright is a tilt of at most this, deg ...
pub const UPRIGHT_TILT_DEG: f64 = 20.0;
/// ... with the base at least this high, m ...
pub const UPRIGHT_HEIGHT_M: f64 = 0.35;
/// ... held for this long, s.
pub const UPRIGHT_HOLD_S: f64 = 1.0;

/// The most policy steps an episode of `env` takes (it truncates at its
/// `episode_s`; this bounds the loop should a task never end one).
fn step_limit(env: &QuadrupedEnv) -> usize {
    let c = env.config();
    (c.episode_s * c.control.policy_hz).round().max(1.0) as usize + 1
}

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
    let mut obs = env.reset(Some(seed));
    let (x0, t0) = (env.measurement().base_pos[0], env.measurement().time_s);
    let (mut ret, mut steps, mut fell, mut deviation) = (0.0, 0, false, 0.0);
    for _ in 0..step_limit(env) {
        let action = policy(&*env, &obs);
        let s = env.step(&action);
        steps += 1;
        ret += s.reward;
        if s.info.unstable {
            // The measurement is the last finite one; this step adds nothing.
            fell = true;
            break;
        }
        let m = env.measurement();
        let f = reference.at(m.time_s / reference.period_s());
        deviation += m.q.iter().zip(&f.q).map(|(q, r)| (q - r).abs()).sum::<f64>() / m.q.len() as f64;
        fell = s.terminated || m.base_pos[2] < FALL_HEIGHT_M;
        if fell || s.truncated {
            break;
        }
        obs = s.obs;
    }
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
    let mut obs = env.reset(Some(seed));
    let start = StartPose::of(&env.measurement().gravity);
    let hz = env.config().control.policy_hz;
    let mut hold = UprightHold::new((UPRIGHT_HOLD_S * hz).round() as usize);
    let (mut ret, mut steps) = (0.0, 0);
    for _ in 0..step_limit(env) {
        let action = policy(&*env, &obs);
        let s = env.step(&action);
        steps += 1;
        ret += s.reward;
        if s.info.unstable {
            break;
        }
        hold.update(steps, is_upright(env.measurement()));
        if s.terminated || s.truncated {
            break;
        }
        obs = s.obs;
    }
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

/// The median of sorted `xs`; `None` when empty.
pub fn median(xs: &[f64]) -> Option<f64> {
    match xs.len() {
        0 => None,
        n if n % 2 == 1 => Some(xs[n / 2]),
        n => Some(0.5 * (xs[n / 2 - 1] + xs[n / 2])),
    }
}
