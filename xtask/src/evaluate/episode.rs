//! What the quadruped suites share: the held-out seeds, episodes run on
//! several threads in seed order, the step bound, and the JSON line's head.

use std::ops::ControlFlow;

use anyhow::Result;
use indicatif::ProgressBar;
use mes_env::{Env, Step};
use mes_pipeline::EnvSpec;
use mes_sac::PolicyNet;
use mes_sim::{QuadrupedEnv, Reference};
use serde::Serialize;

use super::args::Suite;
use super::env::{Conditions, eval_env_in};
use crate::policy::mean_action;

/// A policy: the action for the env's state and the observation it emitted.
pub type Policy<'a> = dyn FnMut(&QuadrupedEnv, &[f32]) -> Vec<f32> + 'a;

/// The seed of held-out evaluation episode `i`: another mixing constant
/// than training's episodes (`train.seed * 0x9E3779B97F4A7C15 + k`) and
/// evaluations (`mes_sac::eval_seed`), and `seed` salted so that seed 0
/// does not start at 0.
pub fn held_out_seed(seed: u64, i: u64) -> u64 {
    (seed ^ 0x6A09_E667_F3BC_C909).wrapping_mul(0x94D0_49BB_1331_11EB).wrapping_add(i)
}

/// The most policy steps an episode of `env` takes (it truncates at its
/// `episode_s`; this bounds the loop should a task never end one).
pub(super) fn step_limit(env: &QuadrupedEnv) -> usize {
    let c = env.config();
    (c.episode_s * c.control.policy_hz).round().max(1.0) as usize + 1
}

/// Lets `policy` act on `env` from the reset's observation `obs` until the
/// episode ends (unstable, terminated or truncated), `limit` steps pass or
/// `after` breaks; `after` sees the env and every step, counted from 1.
/// The return and the steps taken: the one episode loop of every suite.
pub fn act_until_done(
    env: &mut QuadrupedEnv,
    policy: &mut Policy<'_>,
    mut obs: Vec<f32>,
    limit: usize,
    mut after: impl FnMut(&QuadrupedEnv, &Step, usize) -> ControlFlow<()>,
) -> (f64, usize) {
    let (mut ret, mut steps) = (0.0, 0);
    for _ in 0..limit {
        let action = policy(&*env, &obs);
        let s = env.step(&action);
        steps += 1;
        ret += s.reward;
        if after(env, &s, steps).is_break() || s.info.unstable || s.terminated || s.truncated {
            break;
        }
        obs = s.obs;
    }
    (ret, steps)
}

/// [`mean_action`] in the quadruped's episode loops.
fn network_policy<'a>(
    actor: &'a PolicyNet,
    env: &QuadrupedEnv,
    columns: Option<Vec<usize>>,
) -> impl FnMut(&QuadrupedEnv, &[f32]) -> Vec<f32> + use<'a> {
    let mut act = mean_action(actor, env.action_space(), columns);
    move |_, obs| act(obs)
}

/// A quadruped suite's episodes: the checkpoint's actor and the columns it
/// reads, the env it runs in, the seeds and threads.
pub(super) struct SuiteRun<'a> {
    pub suite: Suite,
    /// `--controller switch`: the experts under the rule act, not `actor`.
    pub switch: Option<&'a super::switch::Switch>,
    pub actor: &'a PolicyNet,
    pub spec: &'a EnvSpec,
    pub columns: &'a Option<Vec<usize>>,
    pub conditions: &'a Conditions,
    pub seeds: &'a [u64],
    pub threads: usize,
    pub bar: &'a ProgressBar,
}

impl SuiteRun<'_> {
    /// `episode` once per seed, each thread with its own evaluation env
    /// (and the suite's reference, where it has one) and deterministic
    /// policy; results in seed order.
    pub(super) fn episodes<T: Send>(
        &self,
        episode: impl Fn(&mut QuadrupedEnv, &mut Policy<'_>, u64, Option<&Reference>) -> T + Sync,
    ) -> Result<Vec<T>> {
        let episode = &episode;
        run_episodes(self.seeds, self.threads, self.bar, &|| {
            let (mut env, reference) = eval_env_in(self.spec, self.suite, self.conditions, self.suite.episode_s())?;
            let mut policy: Box<Policy<'_>> = match self.switch {
                Some(switch) => Box::new(switch.policy(&env)),
                None => Box::new(network_policy(self.actor, &env, self.columns.clone())),
            };
            Ok(move |seed| episode(&mut env, &mut *policy, seed, reference.as_ref()))
        })
    }
}

/// Runs `episode` once per seed on `threads` threads, each with its own
/// worker from `make`, one progress tick per episode; results in seed order.
fn run_episodes<T: Send, W: FnMut(u64) -> T>(
    seeds: &[u64],
    threads: usize,
    bar: &ProgressBar,
    make: &(dyn Fn() -> Result<W> + Sync),
) -> Result<Vec<T>> {
    let threads = threads.clamp(1, seeds.len().max(1));
    let mut out: Vec<Option<T>> = std::iter::repeat_with(|| None).take(seeds.len()).collect();
    let parts: Vec<Result<Vec<(usize, T)>>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                s.spawn(move || -> Result<Vec<(usize, T)>> {
                    let mut worker = make()?;
                    let mut done = Vec::new();
                    for (i, &seed) in seeds.iter().enumerate().skip(t).step_by(threads) {
                        done.push((i, worker(seed)));
                        bar.inc(1);
                    }
                    Ok(done)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("an evaluation thread panicked")).collect()
    });
    for part in parts {
        for (i, r) in part? {
            out[i] = Some(r);
        }
    }
    Ok(out.into_iter().map(|r| r.expect("every episode ran")).collect())
}

/// The median of sorted `xs`; `None` when empty.
pub fn median(xs: &[f64]) -> Option<f64> {
    match xs.len() {
        0 => None,
        n if n % 2 == 1 => Some(xs[n / 2]),
        n => Some(0.5 * (xs[n / 2 - 1] + xs[n / 2])),
    }
}

/// The head of the JSON line: what was evaluated and under what; the
/// suite's report is flattened in after it.
#[derive(Serialize)]
pub(super) struct Output<'a, R: Serialize> {
    pub suite: &'a str,
    pub checkpoint: String,
    pub episodes: usize,
    pub seed: u64,
    pub ranges: &'a str,
    pub pushes: bool,
    pub fault: Option<&'a str>,
    pub scene: &'a str,
    /// `switch NAMES` for `--controller switch` (absent for the network).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller: Option<String>,
    #[serde(flatten)]
    pub report: R,
}

impl Output<'_, ()> {
    /// The JSON line with `report`.
    pub(super) fn line<R: Serialize>(self, report: R) -> Result<String> {
        let Output { suite, checkpoint, episodes, seed, ranges, pushes, fault, scene, controller, .. } = self;
        let line = Output { suite, checkpoint, episodes, seed, ranges, pushes, fault, scene, controller, report };
        Ok(serde_json::to_string(&line)?)
    }
}
