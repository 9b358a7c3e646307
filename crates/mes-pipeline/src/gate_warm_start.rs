//! `[stage2.gate_warm_start]` of a pipeline: stage 2 starts from a policy
//! that already switches between its experts (beyond the paper; see
//! `mes_sac::fit_gate` for why).
//!
//! The switch acts in the stage-2 env: the `fallen` expert while the robot
//! is fallen by the robust task's own test (`mes_sim::tasks::is_fallen`:
//! base below 0.4 m or roll/pitch beyond 20 degrees), the `upright` expert
//! otherwise, each expert's deterministic action plus Gaussian noise. Its
//! transitions fill the replay buffer (so the critics learn from competent
//! behaviour first), and the gate is fitted to the switch's choices in the
//! states it visited.

use crate::error::{Context, Result, bail};
use mes_env::Env;
use mes_nn::{MlpWorkspace, seeded_rng};
use mes_sac::{ExpertPolicy, GateFitConfig, PolicyNet, Trainer, fit_gate};
use mes_sim::tasks::is_fallen;
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::run_config::RunConfig;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GateWarmStart {
    /// The expert that acts while the robot is fallen (by name).
    pub fallen: String,
    /// The expert that acts otherwise.
    pub upright: String,
    /// Switch episodes (each as long as the stage-2 env's episodes).
    pub episodes: usize,
    /// Standard deviation of the noise on the executed actions, action
    /// units; each episode draws its own level in [0, action_noise].
    pub action_noise: f64,
    #[serde(default)]
    pub fit: GateFitConfig,
}

impl GateWarmStart {
    /// Checks ranges and that both experts exist; returns their indices.
    pub fn validate(&self, experts: &[&str]) -> Result<(usize, usize)> {
        let find = |field: &str, name: &str| {
            experts.iter().position(|e| *e == name).with_context(|| {
                format!(
                    "field `stage2.gate_warm_start.{field}` = {name:?}: no such expert; the pipeline has {}",
                    experts.join(", ")
                )
            })
        };
        let (f, u) = (find("fallen", &self.fallen)?, find("upright", &self.upright)?);
        if f == u {
            bail!("field `stage2.gate_warm_start`: `fallen` and `upright` name the same expert {:?}", self.fallen);
        }
        if self.episodes == 0 || self.episodes > 10_000 {
            bail!("field `stage2.gate_warm_start.episodes` = {}: must be in [1, 10000]", self.episodes);
        }
        if !(self.action_noise.is_finite() && (0.0..=1.0).contains(&self.action_noise)) {
            bail!("field `stage2.gate_warm_start.action_noise` = {}: must be in [0, 1]", self.action_noise);
        }
        self.fit.validate().context("field `stage2.gate_warm_start.fit`")?;
        Ok((f, u))
    }
}

/// What the gate warm start did (`stage2/gate_warm_start.json`).
#[derive(Debug, Serialize)]
pub struct GateWarmStartReport {
    pub transitions: usize,
    pub episodes: usize,
    /// Mean return of the (noisy) switch episodes on the stage-2 task.
    pub switch_return_mean: f64,
    /// Share of the visited states labelled fallen.
    pub fallen_share: f64,
    pub fit_cross_entropy: f64,
    pub fit_accuracy: f64,
}

/// Runs the switch in the stage-2 env into `trainer`'s replay buffer and
/// fits `actor`'s gate to it; `indices` are the (fallen, upright) experts.
pub fn gate_warm_start(
    stage2: &RunConfig,
    gws: &GateWarmStart,
    indices: (usize, usize),
    experts: &[ExpertPolicy],
    actor: &mut PolicyNet,
    trainer: &mut Trainer,
) -> Result<GateWarmStartReport> {
    if stage2.env.select.is_some() || stage2.env.random_inputs > 0 {
        bail!(
            "field `stage2.gate_warm_start`: the stage-2 env must emit its whole observation (no `select`, no random inputs)"
        );
    }
    let mut env = stage2.env.quadruped()?;
    env.begin_epoch(0);
    let d = env.action_space().dim();
    let mut workspaces: Vec<MlpWorkspace> = experts.iter().map(|e| MlpWorkspace::new(e.net.config())).collect();
    let (mut raw, mut input) = (vec![0.0f32; 2 * d], Vec::new());
    // Apart from training's and evaluation's episode seeds.
    let mut rng = seeded_rng(stage2.train.seed ^ 0x4741_5445_5741_524D);
    let (mut obs_rows, mut labels, mut ret) = (Vec::new(), Vec::new(), 0.0);
    for episode in 0..gws.episodes {
        let noise = gws.action_noise * rng.random_range(0.0..=1.0);
        let mut obs = env.reset(Some(rng.random()));
        loop {
            let pick = if is_fallen(env.measurement()) { indices.0 } else { indices.1 };
            let e = &experts[pick];
            input.clear();
            input.extend(e.inputs.iter().map(|&c| obs[c]));
            e.net.forward_into(&input, &mut workspaces[pick], &mut raw);
            let executed: Vec<f32> = raw[..d]
                .iter()
                .map(|mu| {
                    let n: f64 = StandardNormal.sample(&mut rng);
                    (f64::from(mu.tanh()) + noise * n).clamp(-1.0, 1.0) as f32
                })
                .collect();
            let st = env.step(&executed);
            let terminated = st.terminated || st.info.unstable;
            trainer
                .push_transition(&obs, &executed, st.reward, &st.obs, terminated, &st.info.joint_pos_action_units)
                .with_context(|| format!("gate warm start, episode {episode}"))?;
            obs_rows.extend_from_slice(&obs);
            labels.push(pick);
            ret += st.reward;
            if terminated || st.truncated {
                break;
            }
            obs = st.obs;
        }
    }
    let (ce, accuracy) = fit_gate(actor, &obs_rows, &labels, &gws.fit, &mut rng)?;
    let n = labels.len();
    Ok(GateWarmStartReport {
        transitions: n,
        episodes: gws.episodes,
        switch_return_mean: ret / gws.episodes as f64,
        fallen_share: labels.iter().filter(|&&l| l == indices.0).count() as f64 / n.max(1) as f64,
        fit_cross_entropy: ce,
        fit_accuracy: accuracy,
    })
}
