//! Building the cell's object and its support (section 5.5's test scenes)
//! into its rapier world: the box or a torus of capsules, against the flat
//! wall, a round one or the grasp arm's base.

use rapier3d::prelude::*;

use super::cell_config::{CellConfig, CellObject, CellSupport};

/// Capsules in a torus: enough that the ring's sides are round to the
/// fingers (each spans 30 deg).
const TORUS_SEGMENTS: usize = 12;

/// Inserts the support as fixed colliders built by `fixed(builder, x, y, z, friction)`.
pub(super) fn insert_support(
    pw: &mut PhysicsWorld,
    config: &CellConfig,
    wall_start_x: f64,
    fixed: impl Fn(ColliderBuilder, f64, f64, f64, f64) -> ColliderBuilder,
) {
    let h = config.wall_height / 2.0;
    match config.support {
        CellSupport::Wall | CellSupport::GraspBase => {
            let depth = if config.support == CellSupport::Wall { 0.04 } else { config.grasp_base_depth };
            let half = [(config.wall_end_x + wall_start_x) / 2.0, depth / 2.0, h];
            let b = ColliderBuilder::cuboid(half[0] as Real, half[1] as Real, half[2] as Real);
            pw.colliders.insert(fixed(
                b,
                config.wall_end_x - half[0],
                config.wall_y + half[1],
                h,
                config.wall_friction,
            ));
        }
        CellSupport::RoundWall => {
            let r = config.round_wall_radius;
            // parry's cylinders stand along y: turn this one upright.
            let b = ColliderBuilder::cylinder(h as Real, r as Real).rotation(Vector::new(
                std::f32::consts::FRAC_PI_2,
                0.0,
                0.0,
            ));
            pw.colliders.insert(fixed(b, 0.0, config.wall_y + r, h, config.wall_friction));
        }
    }
}

/// Inserts the object at rest against the support; returns its body and colliders.
pub(super) fn insert_object(
    pw: &mut PhysicsWorld,
    config: &CellConfig,
    groups: InteractionGroups,
) -> (RigidBodyHandle, Vec<ColliderHandle>) {
    // In f32 as rapier computes, so the box starts where it always did.
    let [_, ey, ez] = config.object_extent().map(|e| (e / 2.0) as Real);
    let at = Vector::new(config.box_x as Real, config.wall_y as Real - ey, ez);
    let body = pw.bodies.insert(RigidBodyBuilder::dynamic().translation(at).can_sleep(false));
    let mu = config.friction as Real;
    let mut colliders = Vec::new();
    match config.object {
        CellObject::Box => {
            let [bx, by, bz] = config.box_size.map(|s| (s / 2.0) as Real);
            let volume = (8.0 * bx * by * bz) as f64;
            let c = ColliderBuilder::cuboid(bx, by, bz)
                .density((config.box_mass / volume) as Real)
                .friction(mu)
                .collision_groups(groups);
            colliders.push(pw.colliders.insert_with_parent(c, body, &mut pw.bodies));
        }
        CellObject::Torus => {
            let (big, r) = (config.torus_radius, config.box_size[2] / 2.0);
            let step = std::f64::consts::TAU / TORUS_SEGMENTS as f64;
            // Chords between neighbouring points of the centre line.
            let half_chord = big * (step / 2.0).sin();
            let volume = TORUS_SEGMENTS as f64
                * (std::f64::consts::PI * r * r * 2.0 * half_chord + 4.0 / 3.0 * std::f64::consts::PI * r.powi(3));
            for k in 0..TORUS_SEGMENTS {
                let (a, b) = (k as f64 * step, (k + 1) as f64 * step);
                let p = |t: f64| Vector::new((big * t.cos()) as Real, (big * t.sin()) as Real, 0.0);
                let c = ColliderBuilder::capsule_from_endpoints(p(a), p(b), r as Real)
                    .density((config.box_mass / volume) as Real)
                    .friction(mu)
                    .collision_groups(groups);
                colliders.push(pw.colliders.insert_with_parent(c, body, &mut pw.bodies));
            }
        }
    }
    (body, colliders)
}
