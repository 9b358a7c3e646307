//! Reference state initialisation (section 3.2.4): fallen poses and
//! reference frames.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;

use crate::quadruped::kinematics::LegGeometry;
use crate::quadruped::reference::ReferenceFrame;
use crate::quadruped::task::ResetContext;
use crate::quadruped::world::RobotState;

/// The share of gait-recovery starts on a side (the rest prone and supine).
pub const DEFAULT_SIDE_SHARE: f64 = 0.2;

/// Lying on the belly (prone), on the back (supine) or on one side.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fallen {
    Prone,
    Supine,
    /// Rolled 90 degrees, left (`true`) or right side down.
    Side {
        left: bool,
    },
}

impl Fallen {
    /// The gait-recovery mix: prone 40%, supine 40%, each side 10%.
    pub fn draw(rng: &mut ChaCha8Rng) -> Self {
        Self::draw_with_sides(rng, DEFAULT_SIDE_SHARE)
    }

    /// `side_share` of the starts on a side (half each way), the rest
    /// prone and supine alike; one uniform draw, so the default share gives
    /// [`Fallen::draw`]'s poses exactly.
    pub fn draw_with_sides(rng: &mut ChaCha8Rng, side_share: f64) -> Self {
        let u: f64 = rng.random_range(0.0..1.0);
        let lying = 1.0 - side_share;
        if u < 0.5 * lying {
            Fallen::Prone
        } else if u < lying {
            Fallen::Supine
        } else {
            Fallen::Side { left: u < lying + 0.5 * side_share }
        }
    }
}

/// Standing at rest in the nominal stance, level, heading along +x, the
/// feet 1 cm above the ground.
pub fn standing_state(ctx: &ResetContext<'_>) -> RobotState {
    RobotState {
        base_pose: Pose::translation(0.0, 0.0, (ctx.nominal_height + 0.01) as Real),
        base_linvel: Vector::ZERO,
        base_angvel: Vector::ZERO,
        q: *ctx.nominal_q,
        qdot: [0.0; 12],
    }
}

/// A fallen pose: random yaw, the base upright (prone), upside down
/// (supine) or on a side, lying on the ground, joints drawn uniformly (HAA up to 0.5
/// rad outwards and 0.25 rad inwards, where the thigh would enter the base;
/// HFE -1.5..2.0, KFE -2.6..-0.3 rad). Of up to 50 draws it keeps the one
/// whose legs reach least below the base (the first with none), so the
/// robot lies on its belly or back; it is dropped from 3 cm above the ground.
pub fn fallen_state(rng: &mut ChaCha8Rng, ctx: &ResetContext<'_>, pose: Fallen) -> RobotState {
    let yaw = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
    let roll = match pose {
        Fallen::Prone => 0.0,
        Fallen::Supine => std::f32::consts::PI,
        // Rolling about +x by -90 degrees puts the left side (+y) down.
        Fallen::Side { left } => {
            if left {
                -std::f32::consts::FRAC_PI_2
            } else {
                std::f32::consts::FRAC_PI_2
            }
        }
    };
    let rotation = Rotation::from_rotation_z(yaw) * Rotation::from_rotation_x(roll);
    let [lo, hi] = ctx.model.base_aabb();
    let corners: Vec<Vector> = (0..8)
        .map(|corner| {
            let pick = |bit: usize, a: f32, b: f32| if corner & (1 << bit) == 0 { a } else { b };
            Vector::new(pick(0, lo.x, hi.x), pick(1, lo.y, hi.y), pick(2, lo.z, hi.z))
        })
        .collect();
    let base_lowest = corners.iter().map(|p| (rotation * *p).z).fold(f32::INFINITY, f32::min);
    let r = ctx.model.foot_radius() as f32;
    // The draw whose legs reach least below the base (ideally none), among
    // those whose legs keep apart if there is one.
    let (mut q, mut lowest, mut below, mut best_near) = ([0.0; 12], f32::INFINITY, f32::INFINITY, true);
    for _ in 0..50 {
        let draw: [f64; 12] = std::array::from_fn(|i| {
            let left = ctx.model.joints()[i - i % 3].origin.translation.y > 0.0;
            match i % 3 {
                // HAA: positive turns a left leg outwards, a right leg inwards.
                0 if left => rng.random_range(-0.25..=0.5),
                0 => rng.random_range(-0.5..=0.25),
                1 => rng.random_range(-1.5..=2.0),
                _ => rng.random_range(-2.6..=-0.3),
            }
        });
        // Legs within a few centimetres of each other meet as soon as the
        // robot settles (the legs-collide termination on the first steps).
        let near = legs_near_each_other(ctx, &draw, 0.08);
        if near && !best_near {
            continue;
        }
        let mut legs_lowest = f32::INFINITY;
        for leg in 0..4 {
            if let Some(g) = LegGeometry::new(ctx.model, leg) {
                let lq = [draw[3 * leg], draw[3 * leg + 1], draw[3 * leg + 2]];
                let [x, y, z] = g.knee(lq);
                legs_lowest = legs_lowest.min((rotation * Vector::new(x as f32, y as f32, z as f32)).z);
                let [x, y, z] = g.forward(lq);
                legs_lowest = legs_lowest.min((rotation * Vector::new(x as f32, y as f32, z as f32)).z - r);
            }
        }
        let reach = (base_lowest - legs_lowest).max(0.0);
        if reach < below || (best_near && !near) {
            (q, lowest, below, best_near) = (draw, base_lowest.min(legs_lowest), reach, near);
        }
        if reach == 0.0 && !near {
            break;
        }
    }
    RobotState {
        base_pose: Pose::from_parts(Vector::new(0.0, 0.0, -lowest + 0.03), rotation),
        base_linvel: Vector::ZERO,
        base_angvel: Vector::ZERO,
        q,
        qdot: [0.0; 12],
    }
}

/// Whether points along two different legs (hip to knee to foot, in the
/// base frame) come closer than `margin`, m.
fn legs_near_each_other(ctx: &ResetContext<'_>, q: &[f64; 12], margin: f64) -> bool {
    let mut points: Vec<(usize, [f64; 3])> = Vec::new();
    for leg in 0..4 {
        let Some(g) = LegGeometry::new(ctx.model, leg) else { continue };
        let lq = [q[3 * leg], q[3 * leg + 1], q[3 * leg + 2]];
        let (hip, knee, foot) = (g.hip, g.knee(lq), g.forward(lq));
        for k in 0..=4 {
            let t = k as f64 / 4.0;
            points.push((leg, std::array::from_fn(|i| hip[i] + t * (knee[i] - hip[i]))));
            points.push((leg, std::array::from_fn(|i| knee[i] + t * (foot[i] - knee[i]))));
        }
    }
    points.iter().enumerate().any(|(a, (la, pa))| {
        points[a + 1..].iter().any(|(lb, pb)| {
            la != lb && (0..3).map(|i| (pa[i] - pb[i]) * (pa[i] - pb[i])).sum::<f64>() < margin * margin
        })
    })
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
