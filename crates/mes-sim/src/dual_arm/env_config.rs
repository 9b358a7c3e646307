//! What a dual-arm env is, from TOML (`[env.dual_arm]` of a run config):
//! the task and its reward, the cell and its randomisation, the action
//! ranges and the sensor noise.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::baseline::BaselineConfig;
use super::cell_config::CellConfig;
use super::task::DualArmTask;
use crate::error::SimError;

/// A dual-arm env (section 5.3.2).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct DualArmConfig {
    pub task: DualArmTask,
    /// The reward spec, e.g. `configs/rewards/pregrasp.toml`.
    pub reward: PathBuf,
    /// Folder of `panda_pregrasp.urdf` and `panda_grasp.urdf`
    /// (`assets/dual_arm` when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub assets: Option<PathBuf>,
    /// Episode length, s (6; the cooperative task 10).
    #[serde(default = "default_episode_s")]
    pub episode_s: f64,
    /// The nominal cell.
    #[serde(default)]
    pub cell: CellConfig,
    /// How much of `CellRanges::default()` each episode draws from, in
    /// [0, 1] (0: always the nominal cell).
    #[serde(default = "one")]
    pub randomisation_scale: f64,
    #[serde(default)]
    pub noise: SensorNoise,
    #[serde(default)]
    pub action: ActionRanges,
    /// `theta_d` of the pitch terms, deg (45).
    #[serde(default = "default_pitch_target_deg")]
    pub pitch_target_deg: f64,
    /// The rise the lift term aims at, m (0.05).
    #[serde(default = "default_lift_target_m")]
    pub lift_target_m: f64,
    /// The episode ends when the box tips past this pitch, deg (75): the
    /// one-sided pitch term of section 5.3.2 pays as much for a box knocked
    /// upright or over as for one held at 45 deg, and a first pregrasp run
    /// learned exactly that (docs/RESULTS.md). 180 never ends it.
    #[serde(default = "default_topple_deg")]
    pub topple_deg: f64,
    /// The scripted pregrasp arm of the grasp task, and the grasp position
    /// `p_d` on the box (`grasp_x`, `grasp_depth`).
    #[serde(default)]
    pub baseline: BaselineConfig,
    /// Where the grasp task's hand starts (`Rest`).
    #[serde(default)]
    pub grasp_start: GraspStart,
}

/// Where the grasp task's episode starts the hand, once the box is tilted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspStart {
    /// At the grasp arm's ready pose, 0.3-0.6 m from the box.
    #[default]
    Rest,
    /// Where the scripted hand's approach ends (`BaselineDualArm`, phase
    /// `Insert`): 10 cm out along the approach from the grasp pose. Beyond
    /// the paper. From rest, the straight path to the grasp pose crosses the
    /// pusher's elbow (the action centre ends every episode tried, 0.55 s
    /// in, with the arms overlapping). The baseline's approach goes round it.
    Standoff,
}

fn default_episode_s() -> f64 {
    6.0
}

fn one() -> f64 {
    1.0
}

fn default_pitch_target_deg() -> f64 {
    45.0
}

fn default_lift_target_m() -> f64 {
    0.05
}

fn default_topple_deg() -> f64 {
    75.0
}

/// Gaussian noise on what the policy observes (standard deviations; the
/// rewards see the true state).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct SensorNoise {
    /// Joint positions, rad (0.002), and velocities, rad/s (0.02); the
    /// fingers take a fiftieth of these in m and m/s.
    pub joint_pos: f64,
    pub joint_vel: f64,
    /// The box's position, m (0.003), and its pitch and orientation, rad
    /// (0.01): a camera's object pose.
    pub object_pos: f64,
    pub object_angle: f64,
}

impl Default for SensorNoise {
    fn default() -> Self {
        Self { joint_pos: 0.002, joint_vel: 0.02, object_pos: 0.003, object_angle: 0.01 }
    }
}

impl SensorNoise {
    pub fn none() -> Self {
        Self { joint_pos: 0.0, joint_vel: 0.0, object_pos: 0.0, object_angle: 0.0 }
    }
}

/// What an action of 1 means: the pose offset from the task's nominal pose.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct ActionRanges {
    /// Per position axis, m (0.15).
    pub position_m: f64,
    /// Per rotation-vector axis, rad (0.6).
    pub rotation_rad: f64,
}

impl Default for ActionRanges {
    fn default() -> Self {
        Self { position_m: 0.15, rotation_rad: 0.6 }
    }
}

impl DualArmConfig {
    /// A config of `task` with its reward from `configs/rewards/<task>.toml`
    /// under `root`, everything else default.
    pub fn new(task: DualArmTask, root: &std::path::Path) -> Self {
        Self {
            task,
            reward: root.join(format!("configs/rewards/{}.toml", task.name())),
            assets: None,
            episode_s: if task == DualArmTask::Cooperative { 10.0 } else { default_episode_s() },
            cell: CellConfig::default(),
            randomisation_scale: 1.0,
            noise: SensorNoise::default(),
            action: ActionRanges::default(),
            pitch_target_deg: default_pitch_target_deg(),
            lift_target_m: default_lift_target_m(),
            topple_deg: default_topple_deg(),
            baseline: BaselineConfig::default(),
            grasp_start: GraspStart::Rest,
        }
    }

    /// The URDF folder.
    pub fn assets_dir(&self) -> PathBuf {
        self.assets
            .clone()
            .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/dual_arm")))
    }

    pub fn validate(&self) -> Result<(), SimError> {
        let range = |field: &str, v, lo, hi| SimError::check_range(format!("dual_arm.{field}"), v, lo, hi);
        range("episode_s", self.episode_s, 0.2, 120.0)?;
        range("randomisation_scale", self.randomisation_scale, 0.0, 1.0)?;
        range("noise.joint_pos", self.noise.joint_pos, 0.0, 0.1)?;
        range("noise.joint_vel", self.noise.joint_vel, 0.0, 1.0)?;
        range("noise.object_pos", self.noise.object_pos, 0.0, 0.1)?;
        range("noise.object_angle", self.noise.object_angle, 0.0, 0.5)?;
        range("action.position_m", self.action.position_m, 0.001, 0.5)?;
        range("action.rotation_rad", self.action.rotation_rad, 0.001, 1.5)?;
        range("pitch_target_deg", self.pitch_target_deg, 1.0, 89.0)?;
        range("lift_target_m", self.lift_target_m, 0.0, 0.5)?;
        range("topple_deg", self.topple_deg, self.pitch_target_deg, 180.0)?;
        self.cell.validate()?;
        // Every cell an episode can draw must be valid too.
        let r = super::randomisation::CellRanges::default().scaled(self.randomisation_scale);
        let c = &self.cell;
        if c.box_x.abs() + r.box_x > 0.3 {
            return Err(SimError::config(
                "dual_arm.cell.box_x",
                c.box_x,
                format!("plus the {} m drawn must stay within 0.3 m", r.box_x),
            ));
        }
        if let Some(v) = c.base_offset.iter().flatten().find(|v| v.abs() + r.base_offset > 0.1) {
            return Err(SimError::config(
                "dual_arm.cell.base_offset",
                v,
                format!("plus the {} m drawn must stay within 0.1 m", r.base_offset),
            ));
        }
        for (i, &e) in c.box_size.iter().enumerate() {
            let (lo, hi) = (e * (1.0 - r.box_size), e * (1.0 + r.box_size));
            if lo <= 0.005 || hi > 0.5 || (i == 2 && hi / 2.0 >= c.torus_radius) {
                return Err(SimError::config(
                    format!("dual_arm.cell.box_size[{i}]"),
                    e,
                    format!("drawn within +-{}: {lo:.4} to {hi:.4} m leaves the valid range", r.box_size),
                ));
            }
        }
        self.baseline.validate()
    }
}
