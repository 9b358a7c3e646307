//! What the robot stands on: flat ground, a cluster of planks, a slippery
//! patch (the last two are unseen test scenes, section 5.5.1).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::SimError;

/// Collision groups of the robot's colliders and of the ground and scene
/// objects: the scene collides with the robot only; `World` puts the
/// robot's links in `ROBOT`.
pub(crate) const ROBOT: Group = Group::GROUP_1;
pub(crate) const SCENE: Group = Group::GROUP_2;

/// The scene, from TOML: `kind = "flat"`, `"planks"` or `"slippery"`.
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Scene {
    /// An endless flat floor at z = 0.
    #[default]
    Flat,
    /// Flat floor with `count` boxes scattered ahead of the robot in
    /// x in [0.3, 3] m, y in [-1, 1] m: 0.2-0.6 m long and wide, up to
    /// `max_height` m high (typically 0.02 to 0.08), random yaw.
    Planks { count: usize, max_height: f64, seed: u64 },
    /// Flat floor with a patch from x = `start` to `start + length` m, 2 m
    /// wide, whose friction is `friction_ratio` (typically 0.1 to 0.3) of the
    /// nominal.
    Slippery { start: f64, length: f64, friction_ratio: f64 },
}

/// The scene's colliders in a world, and how their friction scales.
#[derive(Clone, Debug)]
pub(crate) struct SceneBuilt {
    /// Each collider with its friction ratio to the robot's nominal friction.
    colliders: Vec<(ColliderHandle, f64)>,
    nominal: f64,
}

impl Scene {
    pub fn validate(&self) -> Result<(), SimError> {
        match *self {
            Scene::Flat => Ok(()),
            Scene::Planks { count, max_height, .. } => {
                if count > 500 {
                    return Err(SimError::config("scene.count", count, "must be at most 500"));
                }
                if !(max_height.is_finite() && (0.0..=0.3).contains(&max_height)) {
                    return Err(SimError::config("scene.max_height", max_height, "must be in [0, 0.3] m"));
                }
                Ok(())
            }
            Scene::Slippery { start, length, friction_ratio } => {
                if !start.is_finite() {
                    return Err(SimError::config("scene.start", start, "must be finite"));
                }
                if !(length.is_finite() && length > 0.0) {
                    return Err(SimError::config("scene.length", length, "must be > 0 m"));
                }
                if !(friction_ratio.is_finite() && (0.0..=1.0).contains(&friction_ratio)) {
                    return Err(SimError::config("scene.friction_ratio", friction_ratio, "must be in [0, 1]"));
                }
                Ok(())
            }
        }
    }

    pub(crate) fn build(&self, pw: &mut PhysicsWorld, friction: f64) -> Result<SceneBuilt, SimError> {
        self.validate()?;
        let groups = InteractionGroups::new(SCENE, ROBOT, InteractionTestMode::And);
        let fixed = |shape: ColliderBuilder, pose: Pose, mu: f64| {
            shape.position(pose).friction(mu as Real).collision_groups(groups).solver_groups(groups).user_data(0)
        };
        let mut colliders = Vec::new();
        let ground = fixed(ColliderBuilder::cuboid(100.0, 100.0, 0.5), Pose::translation(0.0, 0.0, -0.5), friction);
        colliders.push((pw.colliders.insert(ground), 1.0));
        match *self {
            Scene::Flat => {}
            Scene::Planks { count, max_height, seed } => {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                for _ in 0..count {
                    let (hx, hy) = (rng.random_range(0.1..0.3), rng.random_range(0.1..0.3));
                    let hz = rng.random_range(0.005..=max_height.max(0.006) as Real) / 2.0;
                    let (x, y, yaw) = (
                        rng.random_range(0.3..3.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(0.0..std::f32::consts::PI),
                    );
                    let pose = Pose::from_parts(Vector::new(x, y, hz), Rotation::from_rotation_z(yaw));
                    colliders
                        .push((pw.colliders.insert(fixed(ColliderBuilder::cuboid(hx, hy, hz), pose, friction)), 1.0));
                }
            }
            Scene::Slippery { start, length, friction_ratio } => {
                let (half, thick) = ((length / 2.0) as Real, 0.0025);
                let pose = Pose::translation(start as Real + half, 0.0, thick);
                // `Min` wins over the robot's `Average`, so the patch sets the contact's friction.
                let patch = fixed(ColliderBuilder::cuboid(half, 1.0, thick), pose, friction * friction_ratio)
                    .friction_combine_rule(CoefficientCombineRule::Min);
                colliders.push((pw.colliders.insert(patch), friction_ratio));
            }
        }
        Ok(SceneBuilt { colliders, nominal: friction })
    }
}

impl SceneBuilt {
    /// Scales every scene collider's friction by `scale` of its nominal value.
    pub(crate) fn set_friction(&self, pw: &mut PhysicsWorld, scale: f64) {
        for &(c, ratio) in &self.colliders {
            pw.colliders[c].set_friction((self.nominal * ratio * scale) as Real);
        }
    }
}
