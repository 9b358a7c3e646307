//! Reference state initialisation (section 3.2.4): fallen poses and
//! reference frames.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;

use crate::kinematics::LegGeometry;
use crate::reference::ReferenceFrame;
use crate::task::ResetContext;
use crate::world::RobotState;

/// Lying on the belly (prone) or on the back (supine).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fallen {
    Prone,
    Supine,
}

/// A fallen pose: random yaw, the base upright or upside down, joints drawn
/// uniformly (HAA +-0.5, HFE -1.5..2.0, KFE -2.6..-0.3 rad), dropped from 2
/// cm above the ground so nothing starts inside it (the base's collision
/// box, knees and feet are checked).
pub fn fallen_state(rng: &mut ChaCha8Rng, ctx: &ResetContext<'_>, pose: Fallen) -> RobotState {
    let q: [f64; 12] = std::array::from_fn(|i| match i % 3 {
        0 => rng.random_range(-0.5..=0.5),
        1 => rng.random_range(-1.5..=2.0),
        _ => rng.random_range(-2.6..=-0.3),
    });
    let yaw = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
    let roll = if pose == Fallen::Supine { std::f32::consts::PI } else { 0.0 };
    let rotation = Rotation::from_rotation_z(yaw) * Rotation::from_rotation_x(roll);
    let mut points = Vec::with_capacity(20);
    let [lo, hi] = ctx.model.base_aabb();
    for corner in 0..8 {
        let pick = |bit: usize, a: f32, b: f32| if corner & (1 << bit) == 0 { a } else { b };
        points.push(Vector::new(pick(0, lo.x, hi.x), pick(1, lo.y, hi.y), pick(2, lo.z, hi.z)));
    }
    let r = ctx.model.foot_radius() as f32;
    for leg in 0..4 {
        if let Some(g) = LegGeometry::new(ctx.model, leg) {
            let lq = [q[3 * leg], q[3 * leg + 1], q[3 * leg + 2]];
            let [x, y, z] = g.knee(lq);
            points.push(Vector::new(x as f32, y as f32, z as f32));
            let [x, y, z] = g.forward(lq);
            points.push(Vector::new(x as f32, y as f32, z as f32 - r));
            points.push(Vector::new(x as f32, y as f32, z as f32 + r));
        }
    }
    let lowest = points.iter().map(|p| (rotation * *p).z).fold(f32::INFINITY, f32::min);
    RobotState {
        base_pose: Pose::from_parts(Vector::new(0.0, 0.0, -lowest + 0.02), rotation),
        base_linvel: Vector::ZERO,
        base_angvel: Vector::ZERO,
        q,
        qdot: [0.0; 12],
    }
}

/// The robot in reference frame `f`: its joints, its base height (+5 mm)
/// and velocity, level, heading along +x.
pub fn reference_state(f: &ReferenceFrame) -> RobotState {
    let v = f.base_vel.map(|x| x as f32);
    RobotState {
        base_pose: Pose::translation(0.0, 0.0, f.base_height as f32 + 0.005),
        base_linvel: Vector::new(v[0], v[1], v[2]),
        base_angvel: Vector::ZERO,
        q: f.q,
        qdot: f.qdot,
    }
}
