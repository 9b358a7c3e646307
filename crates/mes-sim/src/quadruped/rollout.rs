//! Running a controller or policy on a quadruped env for a while: the
//! summary `xtask play` prints, the trace it plots, and the recording of
//! reference trajectories.

use mes_env::{Env, Step};
use serde::Serialize;

use super::baseline::BaselineTrot;
use super::env::QuadrupedEnv;
use super::reference::Reference;
use super::task::Measurement;
use super::tasks::locomotion_terminated;
use crate::error::SimError;

/// How a run went.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlaySummary {
    /// Simulated time until the end or the fall, s.
    pub duration_s: f64,
    /// Mean forward speed: base displacement along the world x axis over
    /// `duration_s`, m/s.
    pub forward_velocity_mean: f64,
    /// The robot fell: base below 0.25 m, a link other than a foot on the
    /// ground, or self-collision after having stood for a second (a start
    /// on the ground is not a fall), or an unstable simulation.
    pub fell: bool,
    /// Straight-line base displacement in the ground plane, m.
    pub distance_m: f64,
    /// Policy steps taken.
    pub steps: usize,
    /// Mean reward per step of the env's task.
    pub reward_mean: f64,
}

/// Resets `env` with `seed` and steps it for `seconds` (or until a fall),
/// asking `act` for each action given the env and its last observation;
/// returns the summary and the measurement after every step (the reset
/// state first).
pub fn play(
    env: &mut QuadrupedEnv,
    seed: u64,
    seconds: f64,
    act: &mut dyn FnMut(&QuadrupedEnv, &[f32]) -> Vec<f32>,
) -> (PlaySummary, Vec<Measurement>) {
    play_observed(env, seed, seconds, act, &mut |_, _, _| {})
}

/// What [`play_observed`] calls after the reset and every step.
pub type Observer<'a> = dyn FnMut(&QuadrupedEnv, &[f32], Option<&Step>) + 'a;

/// [`play`], calling `observe` with the env, its observation and the step
/// (`None` right after the reset) after the reset and after every step: a
/// [`Recorder`](crate::Recorder) hooks in here.
pub fn play_observed(
    env: &mut QuadrupedEnv,
    seed: u64,
    seconds: f64,
    act: &mut dyn FnMut(&QuadrupedEnv, &[f32]) -> Vec<f32>,
    observe: &mut Observer<'_>,
) -> (PlaySummary, Vec<Measurement>) {
    let mut obs = env.reset(Some(seed));
    observe(env, &obs, None);
    let start = env.measurement().clone();
    let steps = (seconds * env.config().control.policy_hz).round() as usize;
    let mut trace = vec![start.clone()];
    let (mut fell, mut reward) = (false, 0.0);
    // A start on the ground (gait recovery) is not a fall: only coming down
    // after standing for a second is (rolling over passes through poses
    // that look upright for a moment).
    let up_for = (env.config().control.policy_hz).round() as usize;
    let (mut was_up, mut up_steps) = (!locomotion_terminated(&start), 0);
    for _ in 0..steps {
        let action = act(env, &obs);
        let s = env.step(&action);
        reward += s.reward;
        observe(env, &s.obs, Some(&s));
        trace.push(env.measurement().clone());
        let down = locomotion_terminated(env.measurement());
        fell = s.info.unstable || (was_up && down);
        up_steps = if down { 0 } else { up_steps + 1 };
        was_up |= up_steps >= up_for;
        obs = s.obs;
        if fell || s.terminated || s.truncated {
            break;
        }
    }
    let end = trace.last().expect("the reset state").clone();
    let duration_s = end.time_s - start.time_s;
    let (dx, dy) = (end.base_pos[0] - start.base_pos[0], end.base_pos[1] - start.base_pos[1]);
    let summary = PlaySummary {
        duration_s,
        forward_velocity_mean: if duration_s > 0.0 { dx / duration_s } else { 0.0 },
        fell,
        distance_m: (dx * dx + dy * dy).sqrt(),
        steps: trace.len() - 1,
        reward_mean: reward / (trace.len() - 1).max(1) as f64,
    };
    (summary, trace)
}

impl BaselineTrot {
    /// The action for the env's current measurement, clamped to [-1, 1].
    pub fn act(&mut self, env: &QuadrupedEnv) -> Vec<f32> {
        let q = self.targets(env.measurement());
        env.action_for_targets(&q).iter().map(|&a| a.clamp(-1.0, 1.0) as f32).collect()
    }

    /// Trots for `seconds` from a reset with `seed` and averages the states
    /// after the first `settle_s` into a one-cycle [`Reference`] (50 phase
    /// bins; the policy rate fills those its samples fall in).
    pub fn record_reference(
        &mut self,
        env: &mut QuadrupedEnv,
        seed: u64,
        seconds: f64,
        settle_s: f64,
    ) -> Result<(Reference, PlaySummary), SimError> {
        self.reset();
        let (summary, trace) = play(env, seed, seconds, &mut |e, _| self.act(e));
        if summary.fell {
            return Err(SimError::config(
                "trot",
                format!("fell after {:.2} s", summary.duration_s),
                "the controller must trot to record a reference",
            ));
        }
        let samples: Vec<(f64, Measurement)> =
            trace.into_iter().filter(|m| m.time_s >= settle_s).map(|m| (m.time_s, m)).collect();
        Ok((Reference::from_samples(&samples, self.config().period_s, 50)?, summary))
    }
}
