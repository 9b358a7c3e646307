//! SAC and training-loop settings, as read from a run's TOML file.
//!
//! Defaults are stable-baselines3's SAC defaults (256x256 ReLU networks,
//! batch 256, lr 3e-4, buffer 1e6, gamma 0.99, tau 0.005, automatic
//! temperature from 1.0 with target entropy -dim(A)), with the paper's
//! V-network variant; the learning-start default is SB3's 100 steps.

use mes_nn::{MoeBlend, Norm, Precision};
use serde::{Deserialize, Serialize};

use crate::SacError;
use crate::error::config_error;

/// Which critic SAC bootstraps from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    /// The paper's (eqs. 7-9): twin Q trained towards `r + gamma V_target(s')`,
    /// a V network trained towards `min Q - alpha log pi`, Polyak-averaged target V.
    ValueNet,
    /// stable-baselines3 / CleanRL: no V; twin target Q networks, Polyak-averaged.
    TwinQ,
    /// CrossQ (Bhatt et al., ICLR 2024), beyond the paper: twin critics with
    /// batch renormalisation before every linear map, no target networks,
    /// `(s, a)` and `(s', a')` in one joint batch (`agent/crossq.rs`).
    #[serde(rename = "crossq")]
    CrossQ,
}

/// The actor's network kind; critics are always plain MLPs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ActorKind {
    Mlp,
    /// MELA (eq. 15): `experts` experts and a gate, all reading the full observation.
    Mela {
        experts: usize,
    },
    /// MoE (eq. 17), same gating interface; `blend` is `squashed_gaussian`
    /// (default: the action is `sum_i alpha_i tanh(mu_i)`) or `outputs`
    /// (the earlier variant: `tanh(sum_i alpha_i mu_i)`), see `MoeBlend`.
    Moe {
        experts: usize,
        #[serde(default = "eq17_blend")]
        blend: MoeBlend,
    },
}

fn eq17_blend() -> MoeBlend {
    MoeBlend::SquashedGaussian
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct SacConfig {
    pub variant: Variant,
    /// Discount factor, in [0, 1). Typical 0.99.
    pub gamma: f64,
    /// Polyak coefficient of the target networks, in (0, 1]. Typical 0.005.
    pub tau: f64,
    pub batch_size: usize,
    /// Replay capacity in transitions.
    pub buffer_size: usize,
    /// Uniformly random actions for this many env steps before learning.
    pub learning_starts: usize,
    /// Gradient updates per env step.
    pub updates_per_step: usize,
    /// Adam learning rate of actor, critics and temperature.
    pub lr: f64,
    /// Hidden layer sizes of every network (paper: [256, 256]).
    pub hidden: Vec<usize>,
    pub actor: ActorKind,
    /// Initial temperature alpha (> 0).
    pub init_alpha: f64,
    /// Entropy target; `None` means `-dim(A)`.
    pub target_entropy: Option<f64>,
    /// Weight lambda of the smoothness loss `||mu(s) - q||_2` (eq. 5); 0 turns it off.
    pub smoothness: f64,
    /// Clamp of the policy's log standard deviation (SB3: -20, 2).
    pub log_std_min: f64,
    pub log_std_max: f64,
    /// Optional global gradient-norm clip for every optimiser.
    pub max_grad_norm: Option<f64>,
    /// The first this many updates train the critics only (actor and
    /// temperature frozen): after a warm start (behaviour cloning, stage-2
    /// synthesis) the actor is worth more than what untrained critics would
    /// teach it. 0 (default) is plain SAC.
    pub critic_warmup_updates: usize,
    /// The actor's Adam learning rate; `None` (default) is `lr`. Stage 2
    /// uses a smaller one so SAC refines the synthesised actor rather than
    /// overwriting it.
    pub actor_lr: Option<f64>,
    /// What acts in the first `learning_starts` env steps.
    pub warmup_actions: WarmupActions,
    /// Beyond the paper (TD3+BC's term): the actor loss also pulls the
    /// deterministic action towards the replay buffer's actions:
    /// `bc_weight mean (tanh(mu) - a)^2`. Keeps a warm-started actor (a
    /// clone, a synthesised MES policy) near the behaviour its critics were
    /// fitted on, where their values are trustworthy. 0 (default) is plain
    /// SAC; TD3+BC's default is about 0.4 x the critics' mean |Q|.
    pub bc_weight: f64,
    /// MES stage 2 beyond the paper (which trains experts and gate
    /// together): only the behaviour network learns; the experts keep
    /// their stage-1 weights. No effect on an MLP actor.
    pub freeze_experts: bool,
    /// MES stage 2 beyond the paper: the first this many actor updates (after
    /// `critic_warmup_updates`) move the behaviour network only, then the
    /// experts learn with it as the paper trains them. An untrained gate
    /// blends the experts evenly, and the experts, with far more weights,
    /// otherwise learn to act as that even blend before the gate learns to
    /// choose. 0 (default) off; no effect on an MLP actor.
    #[serde(skip_serializing_if = "is_zero")]
    pub gate_first_updates: u64,
    /// MES stage 2 beyond the paper: a pull of the experts' weights back
    /// to their stage-1 values, `expert_anchor ||theta_e - theta_e0||^2` in
    /// the actor loss (a trust region in weight space); 0 (default) off.
    pub expert_anchor: f64,
    /// The matrix products of the update (`Sac::update`): `"f32"` or
    /// `"bf16"` (inputs rounded to bfloat16, sums in f32, on AMX tiles, see
    /// `mes_nn::bf16_path`; weights, Adam and all element-wise work stay
    /// f32). Unset, `mes_nn::Precision::native()`: bf16 where the CPU has
    /// AMX, else f32; a run records what it used, so it resumes in the same.
    /// Acting stays f32. Results differ between the two, and between bf16
    /// paths; the shipped configs say `"f32"`, which their recorded results used.
    pub precision: Precision,
    /// Beyond the paper: `"layer"` puts a LayerNorm after each hidden
    /// layer of every critic (Q and V networks, targets alike), as RLPD and
    /// DroQ do, so values of actions the buffer does not hold cannot grow
    /// without bound. `"none"` (default) is the paper's critics. The
    /// actors stay plain MLPs (MELA and MoE blend them).
    #[serde(skip_serializing_if = "Norm::is_none")]
    pub critic_norm: Norm,
    /// `variant = "crossq"`: critic updates in plain batch-norm mode before
    /// the renorm correction towards the running statistics starts
    /// (sb3-contrib's 100 000).
    #[serde(skip_serializing_if = "is_default_renorm_warmup")]
    pub renorm_warmup_updates: u64,
    /// `variant = "crossq"`: `running += momentum (batch - running)` per
    /// update (sb3-contrib's 0.01, PyTorch's convention).
    #[serde(skip_serializing_if = "is_default_renorm_momentum")]
    pub renorm_momentum: f64,
}

// Left out of files at their defaults, so configs written before them read alike.
fn is_zero(v: &u64) -> bool {
    *v == 0
}

fn is_default_renorm_warmup(v: &u64) -> bool {
    *v == 100_000
}

fn is_default_renorm_momentum(v: &f64) -> bool {
    *v == 0.01
}

/// The actions that fill the replay buffer before learning starts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WarmupActions {
    /// Uniform in `[-1, 1]` (SB3, the paper).
    #[default]
    Uniform,
    /// The actor's own stochastic actions: MES stage 2 starts from competent
    /// experts, and uniform actions would only show the critics falls.
    Policy,
}

impl Default for SacConfig {
    fn default() -> Self {
        Self {
            variant: Variant::ValueNet,
            gamma: 0.99,
            tau: 0.005,
            batch_size: 256,
            buffer_size: 1_000_000,
            learning_starts: 100,
            updates_per_step: 1,
            lr: 3e-4,
            hidden: vec![256, 256],
            actor: ActorKind::Mlp,
            init_alpha: 1.0,
            target_entropy: None,
            smoothness: 0.0,
            log_std_min: -20.0,
            log_std_max: 2.0,
            max_grad_norm: None,
            critic_warmup_updates: 0,
            actor_lr: None,
            warmup_actions: WarmupActions::Uniform,
            bc_weight: 0.0,
            freeze_experts: false,
            gate_first_updates: 0,
            expert_anchor: 0.0,
            precision: Precision::native(),
            critic_norm: Norm::None,
            renorm_warmup_updates: 100_000,
            renorm_momentum: 0.01,
        }
    }
}

impl SacConfig {
    /// Checks every range; the error names the field as `sac.<name>`.
    pub fn validate(&self) -> Result<(), SacError> {
        if !(0.0..1.0).contains(&self.gamma) {
            return Err(config_error("sac.gamma", self.gamma, "must be in [0, 1)"));
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return Err(config_error("sac.tau", self.tau, "must be in (0, 1]"));
        }
        if self.batch_size == 0 {
            return Err(config_error("sac.batch_size", 0, "must be positive"));
        }
        if self.variant == Variant::CrossQ && !self.critic_norm.is_none() {
            return Err(config_error(
                "sac.critic_norm",
                format!("{:?}", self.critic_norm).to_lowercase(),
                "variant = \"crossq\" batch-renorms its critics itself; leave critic_norm unset",
            ));
        }
        if !(self.renorm_momentum > 0.0 && self.renorm_momentum <= 1.0) {
            return Err(config_error("sac.renorm_momentum", self.renorm_momentum, "must be in (0, 1]"));
        }
        if self.buffer_size < self.batch_size {
            return Err(config_error("sac.buffer_size", self.buffer_size, "must hold at least one batch"));
        }
        if self.updates_per_step == 0 {
            return Err(config_error("sac.updates_per_step", 0, "must be positive"));
        }
        if !(self.lr > 0.0 && self.lr.is_finite()) {
            return Err(config_error("sac.lr", self.lr, "must be positive and finite"));
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return Err(config_error("sac.hidden", format!("{:?}", self.hidden), "needs at least one positive size"));
        }
        // Five networks of this shape and their Adam moments must fit in memory:
        // 8192 units a layer is 67M weights (~4 GB with all copies), far above the paper's 256.
        if self.hidden.iter().any(|&h| h > 8192) || self.hidden.len() > 16 {
            return Err(config_error(
                "sac.hidden",
                format!("{:?}", self.hidden),
                "at most 16 layers of at most 8192 units (larger networks do not fit in memory)",
            ));
        }
        if self.buffer_size > 50_000_000 {
            return Err(config_error("sac.buffer_size", self.buffer_size, "at most 50 000 000 transitions"));
        }
        if let ActorKind::Mela { experts } | ActorKind::Moe { experts, .. } = self.actor
            && experts == 0
        {
            return Err(config_error("sac.actor.experts", 0, "needs at least one expert"));
        }
        if !(self.init_alpha > 0.0 && self.init_alpha.is_finite()) {
            return Err(config_error("sac.init_alpha", self.init_alpha, "must be positive and finite"));
        }
        if !(self.smoothness >= 0.0 && self.smoothness.is_finite()) {
            return Err(config_error("sac.smoothness", self.smoothness, "must be non-negative"));
        }
        if !(self.log_std_min < self.log_std_max) {
            return Err(config_error("sac.log_std_min", self.log_std_min, "must be below log_std_max"));
        }
        if let Some(c) = self.max_grad_norm
            && !(c > 0.0)
        {
            return Err(config_error("sac.max_grad_norm", c, "must be positive"));
        }
        if !(self.bc_weight.is_finite() && self.bc_weight >= 0.0) {
            return Err(config_error("sac.bc_weight", self.bc_weight, "must be finite and >= 0"));
        }
        if !(self.expert_anchor.is_finite() && self.expert_anchor >= 0.0) {
            return Err(config_error("sac.expert_anchor", self.expert_anchor, "must be finite and >= 0"));
        }
        if let Some(lr) = self.actor_lr
            && !(lr > 0.0 && lr.is_finite())
        {
            return Err(config_error("sac.actor_lr", lr, "must be positive and finite"));
        }
        Ok(())
    }
}

/// The training loop's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct TrainConfig {
    pub seed: u64,
    pub epochs: usize,
    /// Env steps per epoch (the paper: 1000).
    pub steps_per_epoch: usize,
    /// Deterministic evaluation every this many epochs (0: never).
    pub eval_every: usize,
    pub eval_episodes: usize,
    /// Checkpoint every this many epochs (0: only at the end).
    pub checkpoint_every: usize,
    /// Store the replay buffer in checkpoints, for bit-identical resumption.
    pub checkpoint_replay: bool,
    /// Also keep `OUT/checkpoints/best/`, the checkpoint of the epoch with
    /// the highest evaluation return so far (on the run's own evaluation
    /// seeds: select on it, then test on held-out ones).
    pub keep_best: bool,
    /// Draw a progress bar on the terminal.
    pub progress: bool,
    /// Threads of the update (`mes_nn::set_threads`, `Sac::set_threads`):
    /// 1, or 2 and more for two lanes. Results are bit-identical either
    /// way; use 1 when several runs share the cores.
    pub threads: usize,
    /// What the end of an epoch does to the training episode in progress.
    pub epoch_end: EpochEnd,
}

/// What the end of an epoch does to the training episode in progress.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EpochEnd {
    /// The episode runs on into the next epoch, as stable-baselines3's do
    /// (the default): an epoch is only a unit of logging. A checkpoint keeps
    /// the episode's reset seed and actions, and a resume replays them to
    /// rebuild the simulator's state, so resuming stays exact.
    #[default]
    Continue,
    /// The episode is cut at the epoch's last step (a time-limit truncation:
    /// values still bootstrap) and the next epoch starts a fresh one: how
    /// every run before `epoch_end` existed was trained (their configs say so).
    Truncate,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            epochs: 20,
            steps_per_epoch: 1000,
            eval_every: 1,
            eval_episodes: 10,
            checkpoint_every: 1,
            checkpoint_replay: true,
            keep_best: false,
            progress: true,
            threads: 2,
            epoch_end: EpochEnd::Continue,
        }
    }
}

impl TrainConfig {
    pub fn validate(&self) -> Result<(), SacError> {
        if self.epochs == 0 {
            return Err(config_error("train.epochs", 0, "must be positive"));
        }
        if self.steps_per_epoch == 0 {
            return Err(config_error("train.steps_per_epoch", 0, "must be positive"));
        }
        if self.threads == 0 || self.threads > 256 {
            return Err(config_error("train.threads", self.threads, "must be in [1, 256]"));
        }
        if self.eval_every > 0 && self.eval_episodes == 0 {
            return Err(config_error("train.eval_episodes", 0, "must be positive when evaluating"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn precision_is_native_unless_set_and_only_f32_or_bf16() {
        let native = if mes_nn::bf16_path() == mes_nn::Bf16Path::Amx { Precision::Bf16 } else { Precision::F32 };
        assert_eq!(SacConfig::default().precision, native);
        let unset: SacConfig = toml::from_str("").unwrap();
        assert_eq!(unset.precision, native);
        let f32: SacConfig = toml::from_str("precision = \"f32\"").unwrap();
        assert_eq!(f32.precision, Precision::F32);
        let bf16: SacConfig = toml::from_str("precision = \"bf16\"").unwrap();
        assert_eq!(bf16.precision, Precision::Bf16);
        assert!(bf16.validate().is_ok());
        let err = toml::from_str::<SacConfig>("precision = \"fp16\"").unwrap_err().to_string();
        assert!(err.contains("fp16") && err.contains("bf16"), "{err}");
        let back: SacConfig = toml::from_str(&toml::to_string(&bf16).unwrap()).unwrap();
        assert_eq!(back, bf16);
    }
}
