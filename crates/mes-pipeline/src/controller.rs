//! A trained quadruped policy as the whole on-robot stack of section 3.1:
//! raw measurements of one 400 Hz tick in, joint torques out, the 25 Hz
//! policy (MLP, MELA or MoE) acting deterministically every 16th tick on
//! the filtered state. The stack is mes-sim's [`ControlStack`], the env's
//! own filters, PD loop and observation, so torques match a rapier episode.

use std::path::{Path, PathBuf};

use mes_env::{Catalogue, Env};
use mes_sac::{PolicyNet, PolicyWorkspace, forward_one, scale_action};
use mes_sim::{ControlStack, TickInput, TickRecord};

use crate::RunConfig;
use crate::error::{Context, Result, bail};
use crate::policy::{check_actor_fits, load_policy};

const JOINTS: usize = 12;

/// A policy and its control stack. [`Controller::tick`] does not allocate.
#[derive(Debug)]
pub struct Controller {
    stack: ControlStack,
    actor: PolicyNet,
    ws: PolicyWorkspace,
    /// The actor's raw outputs (means, then log-stds).
    raw: Vec<f32>,
    squashed: [f32; JOINTS],
    scaled: [f32; JOINTS],
    config: RunConfig,
    dir: PathBuf,
    obs_names: Vec<String>,
    joint_names: Vec<String>,
    start_time_s: f64,
}

impl Controller {
    /// A shipped expert, MES policy, run or checkpoint directory (as
    /// `cargo xtask evaluate --checkpoint` takes) of a quadruped policy.
    pub fn load(dir: &Path) -> Result<Self> {
        let (actor, config, ck) = load_policy(dir)?;
        if config.env.name != "quadruped" {
            bail!("{}: field `env.name` = {:?}: the controller runs quadruped policies", ck.display(), config.env.name);
        }
        if config.env.random_inputs > 0 || config.env.select.is_some() {
            bail!(
                "{}: fields `env.random_inputs` / `env.select`: a state-selection run's policy reads inputs a robot does not measure",
                ck.display()
            );
        }
        let env = config.env.quadruped().with_context(|| format!("{}: building its env", ck.display()))?;
        check_actor_fits(&actor, env.columns().len(), JOINTS, &ck)?;
        let stack = ControlStack::of(&env)?;
        let obs_names = env.layout().column_names();
        let joint_names = env.model().joints().iter().map(|j| j.name.clone()).collect();
        // The task's phase clock at a reset: the trot's RSI draws it; a
        // controller starts the gait cycle at 0 unless told otherwise.
        Ok(Self {
            stack,
            ws: PolicyWorkspace::new(&actor),
            raw: vec![0.0; 2 * JOINTS],
            actor,
            squashed: [0.0; JOINTS],
            scaled: [0.0; JOINTS],
            config,
            dir: ck,
            obs_names,
            joint_names,
            start_time_s: 0.0,
        })
    }

    /// The run config the policy was trained with.
    pub fn config(&self) -> &RunConfig {
        &self.config
    }

    /// The checkpoint or expert directory it was loaded from.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The observation's column names, in order (`base_lin_vel[0]`, ...).
    pub fn observation_names(&self) -> &[String] {
        &self.obs_names
    }

    /// The joints, in the order of [`TickInput::q`] and the torques.
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// Ticks per policy step.
    pub fn ticks_per_step(&self) -> usize {
        self.stack.ticks_per_step()
    }

    /// Where the phase clock starts at the next reset, s (section 3.2.4's
    /// gait phase; 0 unless set).
    pub fn set_start_time(&mut self, start_time_s: f64) {
        self.start_time_s = start_time_s;
    }

    /// Clamps torques at `limits`, N m per joint, from the next reset on (the
    /// URDF's efforts until set): a robot's actuators, or a sim episode's
    /// randomised limits. A non-positive or non-finite limit is an error.
    pub fn set_torque_limits(&mut self, limits: &[f64; JOINTS]) -> Result<()> {
        Ok(self.stack.set_torque_limits(limits)?)
    }

    /// Starts an episode from `input` (the filters settle on it).
    pub fn reset(&mut self, input: &TickInput) {
        self.stack.reset(input, self.start_time_s);
    }

    /// [`Controller::reset`] with the previous-action column given, in
    /// [-1, 1] units (a replay of a sim episode passes the env's).
    pub fn reset_to(&mut self, input: &TickInput, action: [f64; JOINTS]) {
        self.stack.reset_to(input, self.start_time_s, action);
    }

    /// One 400 Hz tick: the torques to apply, N m.
    pub fn tick(&mut self, input: &TickInput) -> &[f64; JOINTS] {
        let Self { stack, actor, ws, raw, squashed, scaled, .. } = self;
        stack.tick(input, |obs, a| {
            forward_one(actor, obs, ws, raw);
            for j in 0..JOINTS {
                squashed[j] = raw[j].tanh();
            }
            // As evaluation maps [-1, 1] into the env's action box.
            scale_action(squashed, &[-1.0; JOINTS], &[1.0; JOINTS], scaled);
            for j in 0..JOINTS {
                a[j] = scaled[j] as f64;
            }
        })
    }

    /// The observation of the last policy step.
    pub fn observation(&self) -> &[f32] {
        self.stack.observation()
    }

    /// The last action, [-1, 1] units.
    pub fn action(&self) -> &[f64; JOINTS] {
        self.stack.action()
    }
}

/// A rapier episode of a policy, tick by tick: what a [`Controller`]
/// replays (`reset_to` the start, then `tick` each input) to the same
/// torques.
#[derive(Clone, Debug)]
pub struct Recording {
    pub ticks: Vec<TickRecord>,
    /// The phase clock at the reset, s.
    pub start_time_s: f64,
    /// The observation's previous action at the reset, [-1, 1] units.
    pub start_action: [f64; JOINTS],
    /// The episode's randomised torque limits, N m.
    pub torque_limit: [f64; JOINTS],
}

/// Runs `dir`'s policy deterministically in its own env (as evaluation
/// does) for up to `steps` policy steps from `seed`, recording every tick.
pub fn record_episode(dir: &Path, seed: u64, steps: usize) -> Result<Recording> {
    let (actor, config, ck) = load_policy(dir)?;
    let mut env = config.env.quadruped().with_context(|| format!("{}: building its env", ck.display()))?;
    check_actor_fits(&actor, env.columns().len(), JOINTS, &ck)?;
    env.record_ticks(true);
    let mut obs = env.reset(Some(seed));
    let (start_time_s, start_action) = (env.measurement().time_s, env.measurement().action);
    let space = env.action_space().clone();
    let mut ws = PolicyWorkspace::new(&actor);
    let (mut raw, mut a, mut env_a) = (vec![0.0f32; 2 * JOINTS], [0.0f32; JOINTS], [0.0f32; JOINTS]);
    for _ in 0..steps {
        forward_one(&actor, &obs, &mut ws, &mut raw);
        for j in 0..JOINTS {
            a[j] = raw[j].tanh();
        }
        scale_action(&a, space.low(), space.high(), &mut env_a);
        let st = env.step(&env_a);
        if st.terminated || st.truncated || st.info.unstable {
            break;
        }
        obs = st.obs;
    }
    let torque_limit = env.dynamics().torque_limit;
    Ok(Recording { ticks: env.recorded_ticks().to_vec(), start_time_s, start_action, torque_limit })
}

#[cfg(test)]
#[path = "controller_tests.rs"]
mod tests;
