//! The training loop: epochs of env steps, a warm-up (uniform or the
//! policy's own actions), updates,
//! deterministic evaluation, logs and checkpoints.
//!
//! An episode runs on across epoch boundaries (`EpochEnd::Continue`, as
//! stable-baselines3's do): a checkpoint keeps the episode in progress as its
//! seed and actions ([`crate::open_episode`]), and a run resumed from it
//! replays them and continues bit-identically. `EpochEnd::Truncate` cuts it
//! at each epoch's end instead, as every run before that option did.

use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use mes_env::Env;
use mes_nn::{Rng, seeded_rng};
use rand::RngExt;

use crate::eval::{evaluate_policy, scale_action};
use crate::log::{EpochLog, EpochRow};
use crate::open_episode::OpenEpisode;
use crate::{EpochEnd, PolicyNet, ReplayBuffer, Sac, SacConfig, SacError, TrainConfig, UpdateStats, WarmupActions};

/// An extra reward term computed from a transition and the acting policy
/// (e.g. the diversity discriminator, [`crate::DiversityHook`]), added to
/// the env's reward and logged as the column `hook.<name>` (its mean per
/// step). Its own learned state goes into every checkpoint.
pub trait RewardHook: Send {
    fn name(&self) -> &str;
    fn reward(&mut self, obs: &[f32], action: &[f32], next_obs: &[f32], actor: &PolicyNet) -> Result<f64, SacError>;
    /// Writes the hook's state into a checkpoint directory being written.
    fn save(&self, _dir: &Path) -> Result<(), SacError> {
        Ok(())
    }
    /// Reads what [`RewardHook::save`] wrote.
    fn restore(&mut self, _dir: &Path) -> Result<(), SacError> {
        Ok(())
    }
}

/// Counters a checkpoint restores.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct Progress {
    pub epoch: usize,
    pub env_steps: u64,
    pub episodes: u64,
    pub wall_s: f64,
    pub term_names: Vec<String>,
}

/// Trains one SAC agent on one env, writing into an output directory.
pub struct Trainer {
    pub(crate) sac: Sac,
    pub(crate) train: TrainConfig,
    pub(crate) replay: ReplayBuffer,
    pub(crate) rng: Rng,
    pub(crate) progress: Progress,
    pub(crate) config_toml: String,
    env: Box<dyn Env>,
    eval_env: Box<dyn Env>,
    pub(crate) hook: Option<Box<dyn RewardHook>>,
    out: PathBuf,
    log: EpochLog,
    /// Demonstrations kept apart from online replay ([`Trainer::keep_demos`]).
    demos: Option<ReplayBuffer>,
    /// The training episode an epoch ended in the middle of (`EpochEnd::Continue`).
    pub(crate) open: Option<OpenEpisode>,
    /// Held while the trainer lives: one writer per run directory.
    _lock: crate::run_dir::RunLock,
}

impl std::fmt::Debug for Trainer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Trainer").field("out", &self.out).field("progress", &self.progress).finish_non_exhaustive()
    }
}

/// What the environment offers, checked against the agent.
fn dims(env: &dyn Env) -> (usize, usize) {
    (env.observation_space().dim(), env.action_space().dim())
}

impl Trainer {
    /// A fresh run into `out` (created). `config_toml` is the resolved run
    /// config, stored in checkpoints.
    pub fn new(
        sac: SacConfig,
        train: TrainConfig,
        env: Box<dyn Env>,
        eval_env: Box<dyn Env>,
        out: &Path,
        config_toml: String,
    ) -> Result<Self, SacError> {
        train.validate()?;
        mes_nn::set_threads(train.threads);
        let (obs_dim, act_dim) = dims(env.as_ref());
        if dims(eval_env.as_ref()) != (obs_dim, act_dim) {
            return Err(SacError::Env("the evaluation env's spaces differ from the training env's".into()));
        }
        let mut rng = seeded_rng(train.seed);
        let agent = Sac::new(sac, obs_dim, act_dim, &mut rng)?;
        let lock = crate::run_dir::RunLock::acquire(out)?;
        // The smoothness loss needs the measured joint positions of every transition.
        let q_dim = if agent.config.smoothness > 0.0 { act_dim } else { 0 };
        let replay = ReplayBuffer::new(agent.config.buffer_size, obs_dim, act_dim, q_dim);
        Ok(Self {
            sac: agent,
            train,
            replay,
            rng,
            progress: Progress::default(),
            config_toml,
            env,
            eval_env,
            hook: None,
            log: EpochLog::new(out),
            out: out.to_path_buf(),
            demos: None,
            open: None,
            _lock: lock,
        })
    }

    /// Continues the run in `out` from its latest checkpoint.
    pub fn resume(
        sac: SacConfig,
        train: TrainConfig,
        env: Box<dyn Env>,
        eval_env: Box<dyn Env>,
        out: &Path,
        config_toml: String,
    ) -> Result<Self, SacError> {
        let mut t = Self::new(sac, train, env, eval_env, out, config_toml)?;
        t.restore()?;
        Ok(t)
    }

    /// Loads the latest checkpoint of the run directory into this trainer,
    /// whose networks must have the checkpoint's shapes.
    pub fn restore(&mut self) -> Result<(), SacError> {
        let dir = self.out.join("checkpoints");
        crate::checkpoint::restore(self, &dir)
    }

    /// Replaces the seeded actor before the first epoch: MES stage 2 starts
    /// from pre-trained experts under a behaviour network ([`crate::synthesise`]).
    /// To resume such a run, set the same actor, then [`Trainer::restore`].
    pub fn set_actor(&mut self, actor: PolicyNet) -> Result<(), SacError> {
        if self.epoch() > 0 {
            return Err(SacError::Config {
                field: "sac.actor".into(),
                value: format!("{:?}", self.sac.config().actor),
                reason: format!("the actor can only be replaced before the first epoch (at epoch {})", self.epoch()),
            });
        }
        self.sac.set_actor(actor)
    }

    pub fn set_reward_hook(&mut self, hook: Box<dyn RewardHook>) {
        self.hook = Some(hook);
    }

    pub fn sac(&self) -> &Sac {
        &self.sac
    }

    /// The agent, mutably: warm starts ([`Sac::behaviour_clone`]) before the first epoch.
    pub fn sac_mut(&mut self) -> &mut Sac {
        &mut self.sac
    }

    /// Transitions in the replay buffer.
    pub fn replay_len(&self) -> usize {
        self.replay.len()
    }

    /// From now on [`Trainer::push_transition`] keeps demonstrations in a
    /// buffer of their own, and each batch draws half from it and half from
    /// online replay (RLPD's symmetric sampling), beyond the paper. Not
    /// saved in checkpoints: a resumed run refills it.
    pub fn keep_demos(&mut self) {
        if self.demos.is_none() {
            let q_dim = self.replay.joint_pos_dim();
            let (od, ad) = (self.sac.obs_dim, self.sac.act_dim);
            self.demos = Some(ReplayBuffer::new(self.sac.config.buffer_size, od, ad, q_dim));
        }
    }

    /// Transitions in the demonstration buffer (0 without [`Trainer::keep_demos`]).
    pub fn demo_len(&self) -> usize {
        self.demos.as_ref().map_or(0, ReplayBuffer::len)
    }

    /// Stores a transition that did not come from this trainer's env (a
    /// demonstration; after a resume without a stored buffer, a refill).
    /// `joint_pos` is `q_t` in action units when `sac.smoothness > 0`
    /// (ignored otherwise). Checks widths and finiteness.
    pub fn push_transition(
        &mut self,
        obs: &[f32],
        action: &[f32],
        reward: f64,
        next_obs: &[f32],
        terminated: bool,
        joint_pos: &[f32],
    ) -> Result<(), SacError> {
        let (od, ad) = (self.sac.obs_dim, self.sac.act_dim);
        check_obs(obs, od)?;
        check_obs(next_obs, od)?;
        if action.len() != ad || action.iter().any(|a| !(a.abs() <= 1.0)) {
            return Err(SacError::Env(format!("a pushed action must be {ad} values in [-1, 1], got {action:?}")));
        }
        if !reward.is_finite() {
            return Err(SacError::Env(format!("a pushed reward must be finite, got {reward}")));
        }
        let q_dim = self.replay.joint_pos_dim();
        if q_dim > 0 && joint_pos.len() != q_dim {
            return Err(SacError::Env(format!(
                "sac.smoothness > 0 needs {q_dim} joint positions, got {}",
                joint_pos.len()
            )));
        }
        let buffer = self.demos.as_mut().unwrap_or(&mut self.replay);
        buffer.push(obs, action, reward as f32, next_obs, terminated, &joint_pos[..q_dim]);
        Ok(())
    }

    pub fn epoch(&self) -> usize {
        self.progress.epoch
    }

    pub fn out_dir(&self) -> &Path {
        &self.out
    }

    /// Runs epochs until `train.epochs` are done; returns the last epoch's row.
    pub fn run(&mut self) -> Result<Option<EpochRow>, SacError> {
        // The logs hold exactly the epochs the checkpoint (or a fresh start) has.
        let dropped = self.log.truncate_after(self.progress.epoch)?;
        let starts = self.sac.config.learning_starts;
        if self.progress.epoch > 0 && self.replay.len() < starts {
            eprintln!(
                "{}: the checkpoint holds no replay buffer: refilling {} warm-up transitions with the policy before any update",
                self.out.display(),
                starts - self.replay.len()
            );
        }
        // Said whatever the progress setting: the logs on disk change.
        if dropped > 0 && self.progress.epoch == 0 {
            eprintln!(
                "{}: the log holds {dropped} rows but there is no checkpoint: starting clean (rows dropped)",
                self.out.display()
            );
        } else if dropped > 0 {
            eprintln!("{}: dropped {dropped} log rows past epoch {}", self.out.display(), self.progress.epoch);
        }
        let total = self.train.epochs;
        let bar = if self.train.progress { ProgressBar::new(total as u64) } else { ProgressBar::hidden() };
        bar.set_style(
            ProgressStyle::with_template("{prefix} {bar:30} epoch {pos}/{len} {msg} [{elapsed_precise}, {eta} left]")
                .expect("template"),
        );
        // Which run this is: the last two parts of its directory
        // (`experts/trot`, `pipeline-quick/stage2`, `runs/pendulum-s0`).
        let parts: Vec<_> = self.out.components().rev().take(2).collect();
        let label: std::path::PathBuf = parts.into_iter().rev().collect();
        bar.set_prefix(label.display().to_string());
        bar.set_position(self.progress.epoch as u64);
        let mut last = None;
        while self.progress.epoch < total {
            let row = self.run_epoch()?;
            if let Some(r) = row.eval_return_mean {
                bar.set_message(format!("eval return {r:.1}"));
            }
            bar.inc(1);
            stall_if_asked(&self.out, self.progress.epoch);
            let every = self.train.checkpoint_every;
            if (every > 0 && self.progress.epoch.is_multiple_of(every)) || self.progress.epoch == total {
                crate::checkpoint::save(self, &self.out.join("checkpoints"))?;
            }
            if let (true, Some(r)) = (self.train.keep_best, row.eval_return_mean) {
                let dir = self.out.join("checkpoints");
                if crate::checkpoint::best_score(&dir).is_none_or(|b| r > b) {
                    crate::checkpoint::save_best(self, &dir, r)?;
                }
            }
            last = Some(row);
        }
        bar.finish_and_clear();
        Ok(last)
    }

    fn episode_seed(&self) -> u64 {
        self.train.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(self.progress.episodes)
    }

    /// Resets the training env for the next episode; under
    /// `EpochEnd::Continue` it is recorded as open until it ends.
    fn reset_episode(&mut self) -> Result<Vec<f32>, SacError> {
        let seed = self.episode_seed();
        let obs = self.env.reset(Some(seed));
        check_obs(&obs, self.sac.obs_dim)?;
        if self.train.epoch_end == EpochEnd::Continue {
            self.open = Some(OpenEpisode::new(seed, self.progress.epoch));
        }
        Ok(obs)
    }

    /// Rebuilds the open episode of a restored checkpoint in the training
    /// env; one that does not replay exactly ends there (said), and the run
    /// goes on from a fresh episode.
    pub(crate) fn reopen(&mut self, open: OpenEpisode) {
        if self.train.epoch_end != EpochEnd::Continue {
            return;
        }
        match open.replay_into(self.env.as_mut()) {
            Ok(()) => self.open = Some(open),
            Err(why) => {
                eprintln!(
                    "{}: the episode in progress at the checkpoint did not replay ({why}): it ends there, \
                     and the run goes on from a fresh episode (no longer bit-identical to an uninterrupted run)",
                    self.out.display()
                );
                self.progress.episodes += 1;
            }
        }
    }

    /// One epoch: `steps_per_epoch` env steps with their updates, then evaluation.
    pub fn run_epoch(&mut self) -> Result<EpochRow, SacError> {
        let started = Instant::now();
        let (obs_dim, act_dim) = (self.sac.obs_dim, self.sac.act_dim);
        let space = self.env.action_space().clone();
        // Curricula key on the epoch, which a resumed run restores.
        self.env.begin_epoch(self.progress.epoch);
        self.eval_env.begin_epoch(self.progress.epoch);
        let continuing = self.train.epoch_end == EpochEnd::Continue;
        let (mut obs, mut ep_return) = match self.open.as_mut() {
            Some(open) => {
                open.epochs.push((open.steps(act_dim), self.progress.epoch));
                (std::mem::take(&mut open.obs), open.ep_return)
            }
            None => (self.reset_episode()?, 0.0),
        };
        let (mut action, mut env_action) = (vec![0.0f32; act_dim], vec![0.0f32; act_dim]);
        let mut returns = Vec::new();
        let mut term_sums: Vec<f64> = Vec::new();
        let mut stats_sum = (UpdateStats::default(), 0u64);
        let update_start = self.sac.updates;
        let mut update_time = 0.0;
        for step in 0..self.train.steps_per_epoch {
            let warming_up = self.progress.env_steps < self.sac.config.learning_starts as u64;
            if warming_up && self.sac.config.warmup_actions == WarmupActions::Uniform {
                action.iter_mut().for_each(|a| *a = self.rng.random_range(-1.0..=1.0));
            } else {
                self.sac.act(&obs, false, &mut self.rng, &mut action);
            }
            scale_action(&action, space.low(), space.high(), &mut env_action);
            let st = self.env.step(&env_action);
            if let Some(open) = &mut self.open {
                open.actions.extend_from_slice(&env_action);
            }
            let mut reward = st.reward;
            self.record_terms(&st.info.reward_terms, &mut term_sums);
            if let Some(h) = &mut self.hook
                && check_obs(&st.obs, obs_dim).is_ok()
            {
                let r = match h.reward(&obs, &action, &st.obs, &self.sac.actor) {
                    Ok(r) => r,
                    Err(e) => return Err(with_epoch(e, self.progress.epoch, self.sac.updates)),
                };
                reward += r;
                // The column `hook.<name>`, added on the first step (no allocation after).
                let names = &mut self.progress.term_names;
                let i = names.iter().position(|n| n.strip_prefix("hook.") == Some(h.name())).unwrap_or_else(|| {
                    names.push(format!("hook.{}", h.name()));
                    names.len() - 1
                });
                if term_sums.len() <= i {
                    term_sums.resize(i + 1, 0.0);
                }
                term_sums[i] += r;
            }
            let next_ok = check_obs(&st.obs, obs_dim).is_ok() && reward.is_finite();
            let terminated = st.terminated || st.info.unstable || !next_ok;
            if next_ok {
                let q_dim = self.replay.joint_pos_dim();
                let q = &st.info.joint_pos_action_units;
                if q_dim > 0 && q.len() != q_dim {
                    return Err(SacError::Env(format!(
                        "sac.smoothness > 0 needs {q_dim} joint positions in info.joint_pos_action_units, got {}",
                        q.len()
                    )));
                }
                self.replay.push(&obs, &action, reward as f32, &st.obs, terminated, &q[..q_dim]);
                ep_return += reward;
            }
            self.progress.env_steps += 1;
            // A run resumed without its buffer refills the warm-up first (with
            // the policy's actions, as env_steps is past learning_starts).
            let filled = self.replay.len() + self.demo_len() >= self.sac.config.learning_starts;
            if self.progress.env_steps > self.sac.config.learning_starts as u64 && filled {
                let t = Instant::now();
                for _ in 0..self.sac.config.updates_per_step {
                    let size = self.sac.config.batch_size;
                    let batch = match &self.demos {
                        Some(d) if !d.is_empty() => {
                            ReplayBuffer::sample_symmetric(&self.replay, d, size, &mut self.rng)
                        }
                        _ => self.replay.sample(size, &mut self.rng),
                    };
                    let s = self.sac.update(&batch, &mut self.rng).map_err(|e| self.with_epoch(e))?;
                    accumulate(&mut stats_sum, &s);
                }
                update_time += t.elapsed().as_secs_f64();
            }
            let last_step = step + 1 == self.train.steps_per_epoch;
            if terminated || st.truncated || (last_step && !continuing) {
                returns.push(ep_return);
                ep_return = 0.0;
                self.progress.episodes += 1;
                self.open = None;
                // One that ends on the epoch's last step restarts after the
                // next begin_epoch, as with Truncate.
                if !last_step {
                    obs = self.reset_episode()?;
                }
            } else {
                obs = st.obs;
            }
        }
        if let Some(open) = &mut self.open {
            open.obs = obs;
            open.ep_return = ep_return;
        }
        self.progress.epoch += 1;
        let eval = self.should_eval().then(|| self.evaluate_with_bias(self.train.eval_episodes));
        self.progress.wall_s += started.elapsed().as_secs_f64();
        let n_updates = self.sac.updates - update_start;
        let (s, n) = stats_sum;
        let mean = |x: f64| (n > 0).then(|| x / n as f64);
        let steps = self.train.steps_per_epoch as f64;
        let row = EpochRow {
            epoch: self.progress.epoch,
            env_steps: self.progress.env_steps,
            wall_s: self.progress.wall_s,
            eval_return_mean: eval.map(|e| e.0),
            eval_return_std: eval.map(|e| e.1),
            q_bias: eval.and_then(|e| e.2).map(|b| b.bias),
            q_bias_rel: eval.and_then(|e| e.2).map(|b| b.relative),
            train_return_mean: (!returns.is_empty()).then(|| returns.iter().sum::<f64>() / returns.len() as f64),
            q_loss: mean(s.q_loss),
            v_loss: mean(s.v_loss).filter(|_| self.sac.v.is_some()),
            pi_loss: mean(s.pi_loss),
            alpha: self.sac.alpha(),
            entropy: mean(s.entropy),
            updates_per_s: if update_time > 0.0 { n_updates as f64 / update_time } else { 0.0 },
            terms: self.progress.term_names.iter().cloned().zip(term_sums.iter().map(|t| t / steps)).collect(),
        };
        self.log.append(&row)?;
        Ok(row)
    }

    fn record_terms(&mut self, terms: &[(std::sync::Arc<str>, f64)], sums: &mut Vec<f64>) {
        if self.progress.term_names.is_empty() && !terms.is_empty() {
            self.progress.term_names = terms.iter().map(|(n, _)| n.to_string()).collect();
        }
        if sums.len() < self.progress.term_names.len() {
            sums.resize(self.progress.term_names.len(), 0.0);
        }
        for ((_, v), s) in terms.iter().zip(sums.iter_mut()) {
            *s += v;
        }
    }

    fn should_eval(&self) -> bool {
        let every = self.train.eval_every;
        every > 0 && (self.progress.epoch.is_multiple_of(every) || self.progress.epoch == self.train.epochs)
    }

    /// Mean and standard deviation of the deterministic policy's return
    /// over `episodes` episodes with fixed seeds.
    pub fn evaluate(&mut self, episodes: usize) -> (f64, f64) {
        let seeds: Vec<u64> = (0..episodes as u64).map(|i| eval_seed(self.train.seed, i)).collect();
        mean_std(&evaluate_policy(&self.sac.actor, self.eval_env.as_mut(), &seeds, 100_000))
    }

    /// [`Trainer::evaluate`] and the critics' bias on the same episodes.
    fn evaluate_with_bias(&mut self, episodes: usize) -> (f64, f64, Option<crate::q_bias::QBias>) {
        let seeds: Vec<u64> = (0..episodes as u64).map(|i| eval_seed(self.train.seed, i)).collect();
        let (returns, traces) =
            crate::eval::evaluate_policy_traced(&self.sac.actor, self.eval_env.as_mut(), &seeds, 100_000);
        let (mean, std) = mean_std(&returns);
        (mean, std, crate::q_bias::q_bias(&self.sac, &traces, self.sac.config.gamma))
    }

    fn with_epoch(&self, e: SacError) -> SacError {
        with_epoch(e, self.progress.epoch, self.sac.updates)
    }
}

/// Fault injection for the kill -9 test (`xtask`'s `train_tests.rs`): with
/// `MES_FAULT_STALL_AFTER_LOG=N`, the process stops after epoch `N`'s log
/// row is written and before its checkpoint, writes `OUT/stalled`, and
/// waits there to be killed. Unset (always, outside that test) it costs one
/// environment lookup an epoch.
fn stall_if_asked(out: &Path, epoch: usize) {
    let Ok(at) = std::env::var("MES_FAULT_STALL_AFTER_LOG") else { return };
    if at.trim().parse::<usize>() == Ok(epoch) {
        let _ = std::fs::write(out.join("stalled"), epoch.to_string());
        loop {
            std::thread::sleep(std::time::Duration::from_secs(1));
        }
    }
}

/// `e` located in the epoch after `epoch` (the one running) and at update
/// `updates` where it does not say so itself.
fn with_epoch(e: SacError, epoch: usize, updates: u64) -> SacError {
    match e {
        SacError::NonFinite { what, update, value, .. } => {
            SacError::NonFinite { what, epoch: epoch + 1, update, value }
        }
        SacError::Nn(mes_nn::NnError::NonFinite { name }) => SacError::NonFinite {
            what: format!("gradient ({name})"),
            epoch: epoch + 1,
            update: updates,
            value: "NaN or inf".into(),
        },
        other => other,
    }
}

/// The reset seed of evaluation episode `i` of a run seeded `seed`: the
/// same episodes at every evaluation of a run, and different episodes for
/// different run seeds (so averaging over seeds averages over more starts).
pub fn eval_seed(seed: u64, i: u64) -> u64 {
    (seed + 1).wrapping_mul(0xD1B5_4A32_D192_ED03).wrapping_add(i)
}

fn check_obs(obs: &[f32], dim: usize) -> Result<(), SacError> {
    if obs.len() != dim {
        return Err(SacError::Env(format!("observation of width {} instead of {dim}", obs.len())));
    }
    if let Some(i) = obs.iter().position(|v| !v.is_finite()) {
        return Err(SacError::Env(format!("non-finite observation column {i}: {}", obs[i])));
    }
    Ok(())
}

fn accumulate((sum, n): &mut (UpdateStats, u64), s: &UpdateStats) {
    sum.q_loss += s.q_loss;
    sum.v_loss += s.v_loss;
    sum.pi_loss += s.pi_loss;
    sum.entropy += s.entropy;
    sum.smooth_loss += s.smooth_loss;
    *n += 1;
}

/// Mean and population standard deviation (as numpy's default).
pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len().max(1) as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
    (mean, var.sqrt())
}
