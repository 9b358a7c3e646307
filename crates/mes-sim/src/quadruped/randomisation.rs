//! Per-episode dynamics randomisation (section 3.2.4, Table 1).

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::SimError;

/// Scale ranges `[min, max]` relative to the nominal value, sampled
/// uniformly at every reset. Table 1's sets are [`Randomisation::training`]
/// and [`Randomisation::testing`].
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct Randomisation {
    /// Contact friction (nominal 0.7): training 0.5-1.5, testing 0.3-1.7.
    pub friction: [f64; 2],
    /// Joint torque limit (nominal 40 N m), one draw per joint.
    pub torque_limit: [f64; 2],
    /// Link inertia, one draw per link.
    pub inertia: [f64; 2],
    /// Link mass, one draw per link.
    pub mass: [f64; 2],
}

impl Default for Randomisation {
    fn default() -> Self {
        Self::none()
    }
}

/// What one reset drew.
#[derive(Clone, Debug, PartialEq)]
pub struct DynamicsSample {
    /// Friction coefficient of robot-ground contacts.
    pub friction: f64,
    /// Torque limit per joint, N m.
    pub torque_limit: [f64; 12],
    /// Scale of each link's nominal mass and inertia, by link index.
    pub mass_scale: Vec<f64>,
    pub inertia_scale: Vec<f64>,
}

impl Randomisation {
    /// Nominal dynamics every episode.
    pub fn none() -> Self {
        Self { friction: [1.0, 1.0], torque_limit: [1.0, 1.0], inertia: [1.0, 1.0], mass: [1.0, 1.0] }
    }

    /// Table 1, training columns.
    pub fn training() -> Self {
        Self { friction: [0.5, 1.5], torque_limit: [0.8, 1.2], inertia: [0.8, 1.2], mass: [0.8, 1.2] }
    }

    /// Table 1, testing columns.
    pub fn testing() -> Self {
        Self { friction: [0.3, 1.7], torque_limit: [0.8, 2.0], inertia: [0.5, 1.5], mass: [0.5, 1.5] }
    }

    /// A preset by name: `none`, `training` or `testing`.
    pub fn preset(name: &str) -> Result<Self, SimError> {
        match name {
            "none" => Ok(Self::none()),
            "training" => Ok(Self::training()),
            "testing" => Ok(Self::testing()),
            other => {
                Err(SimError::config("randomisation.preset", format!("{other:?}"), "must be none, training or testing"))
            }
        }
    }

    pub fn validate(&self) -> Result<(), SimError> {
        for (field, [lo, hi]) in [
            ("friction", self.friction),
            ("torque_limit", self.torque_limit),
            ("inertia", self.inertia),
            ("mass", self.mass),
        ] {
            if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi && hi <= 10.0) {
                return Err(SimError::config(
                    format!("randomisation.{field}"),
                    format!("[{lo}, {hi}]"),
                    "must be scales with 0 < min <= max <= 10",
                ));
            }
        }
        Ok(())
    }

    /// `s` of the way from nominal (0) to these ranges (1), for curricula.
    pub fn scaled(&self, s: f64) -> Self {
        let lerp = |[lo, hi]: [f64; 2]| [1.0 + s * (lo - 1.0), 1.0 + s * (hi - 1.0)];
        Self {
            friction: lerp(self.friction),
            torque_limit: lerp(self.torque_limit),
            inertia: lerp(self.inertia),
            mass: lerp(self.mass),
        }
    }

    /// Draws one episode's dynamics for `links` links around the nominal
    /// friction and torque limits.
    pub fn sample(
        &self,
        rng: &mut ChaCha8Rng,
        friction: f64,
        torque_limit: &[f64; 12],
        links: usize,
    ) -> DynamicsSample {
        let mut draw = |[lo, hi]: [f64; 2]| if lo == hi { lo } else { rng.random_range(lo..=hi) };
        DynamicsSample {
            friction: friction * draw(self.friction),
            torque_limit: torque_limit.map(|t| t * draw(self.torque_limit)),
            mass_scale: (0..links).map(|_| draw(self.mass)).collect(),
            inertia_scale: (0..links).map(|_| draw(self.inertia)).collect(),
        }
    }
}
