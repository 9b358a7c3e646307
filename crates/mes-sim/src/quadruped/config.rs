//! The quadruped env's configuration, from TOML (`[env]` tables of the
//! configs under `configs/`). Every field has a default; unknown fields and
//! out-of-range values are errors naming the field.

use std::path::PathBuf;

use mes_pd::{FilterConfig, JointConfig, JointLimits, LoopConfig, PdGains};
use serde::{Deserialize, Serialize};

use super::faults::FaultConfig;
use super::model::{LEG_JOINTS, NUM_JOINTS, QuadrupedModel};
use super::push::PushConfig;
use super::randomisation::Randomisation;
use super::scene::Scene;
use super::world::PhysicsConfig;
use crate::error::SimError;

/// The whole env.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct QuadrupedConfig {
    /// The robot; the shipped `assets/quadruped/quadruped.urdf` when unset.
    pub urdf: Option<PathBuf>,
    pub physics: PhysicsConfig,
    pub control: ControlConfig,
    pub observation: ObservationConfig,
    pub randomisation: RandomisationConfig,
    pub pushes: PushConfig,
    pub faults: FaultConfig,
    pub scene: Scene,
    /// Episode length, s; the env truncates (not terminates) after it.
    pub episode_s: f64,
    /// Difficulty by training epoch (section 3.2.4): `[[curriculum]]` stages.
    pub curriculum: Vec<CurriculumStage>,
}

/// From epoch `from_epoch` on (until the next stage), the env uses these
/// settings; unset ones keep the config's value.
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct CurriculumStage {
    pub from_epoch: usize,
    /// Push magnitude range, N s.
    pub push_magnitude: Option<[f64; 2]>,
    /// 0 = nominal dynamics, 1 = the configured randomisation ranges.
    pub randomisation_scale: Option<f64>,
    /// Factor on the reward's regularisation weights, in [0, 1].
    pub regularisation_scale: Option<f64>,
}

impl Default for QuadrupedConfig {
    fn default() -> Self {
        Self {
            urdf: None,
            physics: PhysicsConfig::default(),
            control: ControlConfig::default(),
            observation: ObservationConfig::default(),
            randomisation: RandomisationConfig::default(),
            pushes: PushConfig::default(),
            faults: FaultConfig::default(),
            scene: Scene::Flat,
            episode_s: 10.0,
            curriculum: Vec::new(),
        }
    }
}

/// The PD loop and the action mapping (section 3.1).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct ControlConfig {
    /// Policy rate, Hz (25 in the paper).
    pub policy_hz: f64,
    /// PD and physics rate, Hz (400 in the paper).
    pub pd_hz: f64,
    /// PD gains for every joint: `kp` N m/rad, `kd` N m s/rad. 200 / 4 hold
    /// the 30 kg robot within 0.02 rad of its stance; explicit PD at 400 Hz
    /// stays stable while kd * dt / I_joint < ~2 (kd < ~10 for the shank).
    pub gains: PdGains,
    /// Joint positions, rad, that action 0 commands, per leg joint
    /// (HAA, HFE, KFE), the same for all legs.
    pub nominal_stance: [f64; 3],
    /// Action 1 moves a target this far from the stance, rad, per leg joint;
    /// targets are then clamped to the joint limits. One mapping serves every
    /// locomotion expert (MELA and MoE blend their actions or weights): the
    /// default (0.72, 2.0, 1.5) reaches the whole HAA range, HFE -1.4..2.6 and
    /// KFE -2.7..0, enough to plant a foot while lying on the back, while the
    /// reference trot stays within |a| < 0.5.
    pub action_scale: [f64; 3],
    /// How far action -1 (left legs) or +1 (right legs) turns HAA inwards,
    /// rad (typical 0.25): further in, the feet meet under the base. See
    /// `ActionMap`.
    pub haa_inward_scale: f64,
    /// Fastest target change, rad/s.
    pub rate_max: f64,
    /// Low-pass on measured joint positions and velocities and on the
    /// targets (section 3.1).
    pub position_filter: FilterConfig,
    pub velocity_filter: FilterConfig,
    pub action_filter: FilterConfig,
}

impl Default for ControlConfig {
    fn default() -> Self {
        let rates = LoopConfig::paper();
        Self {
            policy_hz: rates.policy_hz,
            pd_hz: rates.pd_hz,
            gains: PdGains { kp: 200.0, kd: 4.0 },
            nominal_stance: [0.0, 0.6, -1.2],
            action_scale: [0.72, 2.0, 1.5],
            haa_inward_scale: 0.25,
            rate_max: 15.0,
            position_filter: rates.position_filter,
            velocity_filter: rates.velocity_filter,
            action_filter: rates.action_filter,
        }
    }
}

impl ControlConfig {
    pub fn loop_config(&self) -> LoopConfig {
        LoopConfig {
            policy_hz: self.policy_hz,
            pd_hz: self.pd_hz,
            position_filter: self.position_filter,
            velocity_filter: self.velocity_filter,
            action_filter: self.action_filter,
        }
    }

    /// Nominal joint positions, canonical order.
    pub fn nominal_q(&self) -> [f64; NUM_JOINTS] {
        std::array::from_fn(|i| self.nominal_stance[i % 3])
    }

    /// Action scale per joint, canonical order.
    pub fn scale(&self) -> [f64; NUM_JOINTS] {
        std::array::from_fn(|i| self.action_scale[i % 3])
    }

    /// The mes-pd joint table for `model` with torque limits `tau_max`.
    pub fn joints(&self, model: &QuadrupedModel, tau_max: &[f64; NUM_JOINTS]) -> Vec<JointConfig> {
        model
            .joints()
            .iter()
            .zip(tau_max)
            .map(|(j, &tau_max)| JointConfig {
                name: j.name.clone(),
                gains: self.gains,
                limits: JointLimits { q_min: j.lower, q_max: j.upper, tau_max, rate_max: self.rate_max },
            })
            .collect()
    }

    pub fn validate(&self, model: &QuadrupedModel) -> Result<(), SimError> {
        self.loop_config().validate()?;
        let h = self.haa_inward_scale;
        if !(h.is_finite() && h > 0.0 && h <= self.action_scale[0]) {
            return Err(SimError::config("control.haa_inward_scale", h, "must be in (0, action_scale[0]] rad"));
        }
        for (k, name) in LEG_JOINTS.iter().enumerate() {
            let s = self.action_scale[k];
            if !(s.is_finite() && s > 0.0 && s <= 3.2) {
                return Err(SimError::config(
                    format!("control.action_scale[{k}] ({name})"),
                    s,
                    "must be in (0, 3.2] rad",
                ));
            }
            let q = self.nominal_stance[k];
            let j = &model.joints()[k];
            if !(q.is_finite() && j.lower <= q && q <= j.upper) {
                return Err(SimError::config(
                    format!("control.nominal_stance[{k}] ({name})"),
                    q,
                    format!("must lie in the joint limits [{}, {}]", j.lower, j.upper),
                ));
            }
        }
        for (i, j) in self.joints(model, &[40.0; NUM_JOINTS]).iter().enumerate() {
            j.validate(i)?;
        }
        Ok(())
    }
}

/// What the policy observes.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct ObservationConfig {
    /// State variables to emit, by catalogue name, in order; all when empty.
    pub vars: Vec<String>,
    /// Low-pass on the base, torque and contact-force signals (first order,
    /// section 3.2.1).
    pub filter: FilterConfig,
    /// Period of the phase vector, s, for tasks that set none.
    pub phase_period_s: f64,
}

impl Default for ObservationConfig {
    fn default() -> Self {
        Self { vars: Vec::new(), filter: FilterConfig { order: 1, cutoff_hz: 10.0 }, phase_period_s: 0.6 }
    }
}

/// `preset = "none" | "training" | "testing"` (Table 1), each range
/// overridable.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct RandomisationConfig {
    pub preset: String,
    pub friction: Option<[f64; 2]>,
    pub torque_limit: Option<[f64; 2]>,
    pub inertia: Option<[f64; 2]>,
    pub mass: Option<[f64; 2]>,
}

impl Default for RandomisationConfig {
    fn default() -> Self {
        Self { preset: "none".into(), friction: None, torque_limit: None, inertia: None, mass: None }
    }
}

impl RandomisationConfig {
    pub fn resolve(&self) -> Result<Randomisation, SimError> {
        let mut r = Randomisation::preset(&self.preset)?;
        r.friction = self.friction.unwrap_or(r.friction);
        r.torque_limit = self.torque_limit.unwrap_or(r.torque_limit);
        r.inertia = self.inertia.unwrap_or(r.inertia);
        r.mass = self.mass.unwrap_or(r.mass);
        r.validate()?;
        Ok(r)
    }
}

impl QuadrupedConfig {
    /// Parses `text`; `file` names the source in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, SimError> {
        toml::from_str(text).map_err(|e| SimError::Parse { file: file.into(), message: e.to_string() })
    }

    /// The URDF this config loads.
    pub fn urdf_path(&self) -> PathBuf {
        self.urdf.clone().unwrap_or_else(QuadrupedModel::default_path)
    }

    /// Checks every range that does not need the model.
    pub fn validate(&self) -> Result<(), SimError> {
        self.physics.validate()?;
        self.pushes.validate()?;
        self.scene.validate()?;
        self.randomisation.resolve()?;
        if !(self.episode_s.is_finite() && self.episode_s > 0.0 && self.episode_s <= 3600.0) {
            return Err(SimError::config("episode_s", self.episode_s, "must be in (0, 3600] s"));
        }
        for (i, stage) in self.curriculum.iter().enumerate() {
            let field = |f: &str| format!("curriculum[{i}].{f}");
            if i > 0 && stage.from_epoch <= self.curriculum[i - 1].from_epoch {
                return Err(SimError::config(
                    field("from_epoch"),
                    stage.from_epoch,
                    "stages must start at increasing epochs",
                ));
            }
            if let Some(m) = stage.push_magnitude {
                PushConfig { magnitude: m, ..self.pushes }.validate().map_err(|_| {
                    SimError::config(
                        field("push_magnitude"),
                        format!("{m:?}"),
                        "must satisfy 0 <= min <= max <= 500 N s",
                    )
                })?;
            }
            for (name, v) in [
                ("randomisation_scale", stage.randomisation_scale),
                ("regularisation_scale", stage.regularisation_scale),
            ] {
                if let Some(v) = v
                    && !(0.0..=1.0).contains(&v)
                {
                    return Err(SimError::config(field(name), v, "must be in [0, 1]"));
                }
            }
        }
        let p = self.observation.phase_period_s;
        if !(p.is_finite() && p > 0.0) {
            return Err(SimError::config("observation.phase_period_s", p, "must be > 0 s"));
        }
        self.observation.filter.validate(self.control.pd_hz, "observation.filter")?;
        Ok(())
    }
}
