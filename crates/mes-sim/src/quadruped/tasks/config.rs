//! Which task an env runs, from TOML (`[env.task]` of a run config).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::gait_recovery::GaitRecovery;
use super::robust::{RobustLocomotion, RobustStarts};
use super::stand::Stand;
use super::trot::Trot;
use crate::error::SimError;
use crate::quadruped::reference::Reference;
use crate::quadruped::task::Task;

/// A task and its files. Relative paths are resolved against a root
/// directory given to [`TaskConfig::build`] (the workspace root for xtask).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TaskConfig {
    /// Hold the nominal stance (r_stand); joints start perturbed by up to
    /// `joint_noise` rad.
    Stand {
        reward: PathBuf,
        #[serde(default)]
        joint_noise: f64,
    },
    /// Stand up from prone, supine or side poses (r_gr); `side_share` of
    /// the starts on a side (default 0.2, beyond the paper).
    GaitRecovery {
        reward: PathBuf,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        side_share: Option<f64>,
    },
    /// Trot by imitating `reference` (r_loco, eqs. 12-13).
    Trot { reward: PathBuf, reference: PathBuf },
    /// r_gr while fallen, r_loco otherwise (section 5.4.1), each over its
    /// maximum, r_gr times `recovery_scale` (default 0.5).
    RobustLocomotion {
        recovery_reward: PathBuf,
        locomotion_reward: PathBuf,
        reference: PathBuf,
        #[serde(default = "default_recovery_scale")]
        recovery_scale: f64,
        /// `training` (default) or `evaluation` ([`RobustStarts`]).
        #[serde(default)]
        starts: RobustStarts,
    },
}

impl TaskConfig {
    pub fn build(&self, root: &Path) -> Result<Box<dyn Task>, SimError> {
        let at = |p: &Path| if p.is_absolute() { p.to_path_buf() } else { root.join(p) };
        let reference = |p: &Path| Reference::load(&at(p)).map(Arc::new);
        Ok(match self {
            TaskConfig::Stand { reward, joint_noise } => Box::new(Stand::new(&at(reward), *joint_noise)?),
            TaskConfig::GaitRecovery { reward, side_share } => {
                let task = GaitRecovery::new(&at(reward))?;
                Box::new(match side_share {
                    Some(s) => task.with_side_share(*s)?,
                    None => task,
                })
            }
            TaskConfig::Trot { reward, reference: r } => Box::new(Trot::new(&at(reward), reference(r)?)?),
            TaskConfig::RobustLocomotion {
                recovery_reward,
                locomotion_reward,
                reference: r,
                recovery_scale,
                starts,
            } => Box::new(
                RobustLocomotion::new(&at(recovery_reward), &at(locomotion_reward), reference(r)?, *recovery_scale)?
                    .with_starts(*starts),
            ),
        })
    }
}

fn default_recovery_scale() -> f64 {
    0.5
}
