//! mes-sac: Soft Actor-Critic as in section 3.2 of the MES paper.
//!
//! - [`Sac`]: a tanh-squashed Gaussian actor ([`PolicyNet`]: MLP, MELA or
//!   MoE), twin Q with the min (eq. 7), either a V network with a
//!   Polyak-averaged target (eqs. 8-9, [`Variant::ValueNet`]) or twin target Q
//!   ([`Variant::TwinQ`]), automatic temperature (eq. 4) and the smoothness
//!   loss (eq. 5).
//! - [`Sac::update_with_noise`]: one update with its noise given, recording
//!   its gradients in an [`UpdateTrace`] (the update-by-update check against
//!   stable-baselines3, `examples/sb3_crosscheck.rs`).
//! - [`ReplayBuffer`], [`Trainer`] (epochs, warm-up, evaluation, logs,
//!   checkpoints that resume bit-identically).
//! - [`Sac::behaviour_clone`]: a warm start of the actor from
//!   demonstrations ([`CloneConfig`]), beyond the paper.
//! - [`synthesise`]: stage 2 of MES, pre-trained experts and a behaviour
//!   network as one MELA or MoE actor ([`Trainer::set_actor`] trains it).
//!
//! One SAC update from a replay buffer of a 1-D task whose reward is the
//! action itself: the temperature steps down (eq. 4) and every loss is finite.
//!
//! ```
//! use mes_nn::seeded_rng;
//! use mes_sac::{ReplayBuffer, Sac, SacConfig};
//!
//! let mut config = SacConfig::default();
//! config.hidden = vec![16, 16];
//! config.batch_size = 32;
//! let mut rng = seeded_rng(0);
//! let mut sac = Sac::new(config, 2, 1, &mut rng)?;
//! let mut replay = ReplayBuffer::new(256, 2, 1, 0);
//! for i in 0..256 {
//!     let (s, a) = ([i as f32 / 256.0, 1.0], [(i % 7) as f32 / 3.0 - 1.0]);
//!     replay.push(&s, &a, a[0], &s, false, &[]);
//! }
//! let before = sac.alpha();
//! let stats = sac.update(&replay.sample(32, &mut rng), &mut rng)?;
//! assert!(stats.q_loss.is_finite() && stats.pi_loss.is_finite() && stats.v_loss.is_finite());
//! assert!(sac.alpha() < before && sac.updates() == 1);
//! # Ok::<(), mes_sac::SacError>(())
//! ```

mod agent;
mod bc;
mod checkpoint;
mod config;
mod discriminator;
mod error;
mod eval;
mod gate_fit;
mod log;
mod losses;
mod open_episode;
mod policy;
mod q_bias;
mod replay;
pub mod run_dir;
mod synthesis;
mod trainer;

pub use agent::{Sac, UpdateStats, UpdateTrace};
pub use bc::{CloneConfig, CloneLoss, clone_loss};
pub use config::{ActorKind, EpochEnd, SacConfig, TrainConfig, Variant, WarmupActions};
pub use discriminator::{Discriminator, DiscriminatorConfig, DiversityHook, discriminator_loss};
pub use error::SacError;
pub use eval::{
    EvalEpisode, evaluate_policy, evaluate_policy_states, evaluate_policy_traced, load_actor, resolve_checkpoint,
    scale_action,
};
pub use gate_fit::{GateFitConfig, fit_gate};
pub use log::{EpochLog, EpochRow};
pub use losses::{PolicyInputs, PolicyLoss, critic_loss, policy_loss, twin_q, value_loss};
pub use policy::{PolicyNet, PolicyWorkspace, Sample, forward_one, sample};
pub use q_bias::{QBias, min_q, q_bias};
pub use replay::{Batch, ReplayBuffer};
pub use synthesis::{ExpertPolicy, SynthesisConfig, synthesise};
pub use trainer::{RewardHook, Trainer, eval_seed, mean_std};

#[cfg(test)]
mod tests;
