//! The dual-arm cell (section 5.3.2): two arms of Panda proportions facing
//! each other across a table, a wall on the table, and a box lying flat
//! against the wall with its graspable faces (top and bottom, 4 cm apart)
//! out of the gripper's reach. One rapier world; the arms are multibody
//! chains on fixed bases, driven by joint torques.
//!
//! The arms carry no gravity: the Panda's controller compensates its own
//! weight and the torque interface commands what comes on top of that (the
//! box's weight still loads the arm holding it).

use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};

use super::cell_config::{CellConfig, CellSupport};
use super::model::{ARM_JOINTS, ArmModel};
use super::scene::{insert_object, insert_support};
use crate::error::SimError;
use crate::physics::physics_world;

/// Collision groups: arms, the fixed scene (table, wall), the object.
const ARM: Group = Group::GROUP_1;
const FIXED: Group = Group::GROUP_2;
const OBJECT: Group = Group::GROUP_3;

/// The wall's -x end is at x = -`WALL_START_X`, m.
const WALL_START_X: f64 = 0.25;

/// One arm in the world: its bodies and the multibody links of its joints.
#[derive(Debug)]
struct ArmRt {
    /// Each movable joint (7 arm joints, then fingers): multibody joint
    /// handle, parent and child body, axis in the child frame, prismatic.
    joints: Vec<(MultibodyJointHandle, RigidBodyHandle, RigidBodyHandle, Vector, bool)>,
    /// The flange body (link 7) and the arm's base pose in the world.
    flange: RigidBodyHandle,
    base: Pose,
    /// Every collider of the arm with its link's name.
    colliders: Vec<(String, ColliderHandle)>,
}

/// What [`Cell::arm_collisions`] found.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ArmCollisions {
    pub between_arms: bool,
    /// Per arm (pregrasp, grasp).
    pub self_collision: [bool; 2],
}

/// A link's place along its arm: `link0`..`link7` are 0..7, the end
/// effector or hand 8, the fingers 9.
fn link_rank(name: &str) -> usize {
    match name.rsplit('_').next().unwrap_or_default() {
        "ee" | "hand" => 8,
        "left" | "right" => 9,
        other => other.strip_prefix("link").and_then(|k| k.parse().ok()).unwrap_or(0),
    }
}

/// The world of the cell.
pub struct Cell {
    pw: PhysicsWorld,
    arms: [ArmRt; 2],
    object: RigidBodyHandle,
    object_colliders: Vec<ColliderHandle>,
    dt: f64,
}

impl std::fmt::Debug for Cell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Cell").field("dt", &self.dt).finish_non_exhaustive()
    }
}

/// Which arm: the one that tilts the box, or the one with the gripper.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    Pregrasp = 0,
    Grasp = 1,
}

impl Cell {
    /// Builds the cell with both arms at `q = 0` (call [`Cell::set_arm`]).
    /// `dt` is the physics step, s (1/400).
    pub fn new(pregrasp: &ArmModel, grasp: &ArmModel, config: &CellConfig, dt: f64) -> Result<Self, SimError> {
        config.validate()?;
        let mut pw = physics_world(dt, config.substeps);
        let fixed = |b: ColliderBuilder, x: f64, y: f64, z: f64, mu: f64| {
            b.translation(Vector::new(x as Real, y as Real, z as Real))
                .friction(mu as Real)
                .collision_groups(InteractionGroups::new(FIXED, ARM | OBJECT, InteractionTestMode::And))
        };
        pw.colliders.insert(fixed(ColliderBuilder::cuboid(0.9, 0.6, 0.025), 0.0, 0.0, -0.025, config.friction));
        insert_support(&mut pw, config, WALL_START_X, fixed);
        let groups = InteractionGroups::new(OBJECT, ARM | FIXED, InteractionTestMode::And);
        let (object, object_colliders) = insert_object(&mut pw, config, groups);
        let half = config.arm_spacing / 2.0;
        let at = |x: f64, [dx, dy, dz]: [f64; 3]| Vector::new((x + dx) as Real, dy as Real, dz as Real);
        let grasp_base = match config.support {
            // On the block, behind the object, facing the table (-y).
            CellSupport::GraspBase => {
                let [dx, dy, dz] = config.base_offset[1];
                let at = Vector::new(
                    dx as Real,
                    (config.wall_y + config.grasp_base_depth / 2.0 + dy) as Real,
                    (config.wall_height + dz) as Real,
                );
                Pose::from_parts(at, Rotation::from_rotation_z(-std::f32::consts::FRAC_PI_2))
            }
            _ => Pose::from_parts(at(half, config.base_offset[1]), Rotation::from_rotation_z(std::f32::consts::PI)),
        };
        let bases = [Pose::from_parts(at(-half, config.base_offset[0]), Rotation::IDENTITY), grasp_base];
        let arms = [(pregrasp, bases[0]), (grasp, bases[1])].map(|(m, base)| insert_arm(&mut pw, m, base, config));
        let [a, b] = arms;
        Ok(Self { pw, arms: [a?, b?], object, object_colliders, dt })
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    pub fn step(&mut self) {
        self.pw.step();
    }

    /// Joint positions and velocities of one arm's movable joints (arm
    /// joints rad, rad/s; fingers m, m/s).
    pub fn arm_state(&self, side: Side, q: &mut [f64], qdot: &mut [f64]) {
        for (i, &(h, ..)) in self.arms[side as usize].joints.iter().enumerate() {
            let (mb, link_id) = self.pw.multibody_joints.get(h).expect("live joint");
            let link = mb.link(link_id).expect("link of a live joint");
            let prismatic = self.arms[side as usize].joints[i].4;
            q[i] = link.joint().coords()[if prismatic { 0 } else { 3 }] as f64;
            qdot[i] = mb.generalized_velocity()[link.assembly_id()] as f64;
        }
    }

    /// Sets joint torques (N m) and finger forces (N) for the next step, as
    /// equal and opposite body torques or forces along the joint axis.
    pub fn apply(&mut self, side: Side, tau: &[f64]) {
        let arm = &self.arms[side as usize];
        // User forces persist across steps: clear this arm's first.
        for &(_, parent, child, ..) in &arm.joints {
            for b in [parent, child] {
                self.pw.bodies[b].reset_torques(true);
                self.pw.bodies[b].reset_forces(true);
            }
        }
        for (&(_, parent, child, axis, prismatic), &t) in arm.joints.iter().zip(tau) {
            let w = self.pw.bodies[child].position().rotation * axis * t as Real;
            if prismatic {
                self.pw.bodies[child].add_force(w, true);
                self.pw.bodies[parent].add_force(-w, true);
            } else {
                self.pw.bodies[child].add_torque(w, true);
                self.pw.bodies[parent].add_torque(-w, true);
            }
        }
    }

    /// Puts one arm at joint positions `q` (arm joints, then fingers) at rest.
    pub fn set_arm(&mut self, side: Side, q: &[f64]) {
        let arm = &self.arms[side as usize];
        let (first, _) = self.pw.multibody_joints.get(arm.joints[0].0).expect("live joint");
        let ndofs = first.ndofs();
        let mut disp = vec![0.0; ndofs];
        for (&(h, _, _, _, prismatic), &x) in arm.joints.iter().zip(q) {
            let (mb, link_id) = self.pw.multibody_joints.get(h).expect("live joint");
            let link = mb.link(link_id).expect("link");
            disp[link.assembly_id()] = x as Real - link.joint().coords()[if prismatic { 0 } else { 3 }];
        }
        let h = arm.joints[0].0;
        let (mb, _) = self.pw.multibody_joints.get_mut(h).expect("live joint");
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        // The root is the fixed base body: keep its pose.
        mb.forward_kinematics(&self.pw.bodies, true);
        mb.update_rigid_bodies(&mut self.pw.bodies, true);
    }

    /// The flange (link 7) pose of an arm in the world.
    pub fn flange_pose(&self, side: Side) -> Pose {
        *self.pw.bodies[self.arms[side as usize].flange].position()
    }

    /// The arm's base pose in the world.
    pub fn base_pose(&self, side: Side) -> Pose {
        self.arms[side as usize].base
    }

    /// The box's pose in the world.
    pub fn object_pose(&self) -> Pose {
        *self.pw.bodies[self.object].position()
    }

    /// The box's pitch: the angle between its z axis and the world's, rad.
    pub fn object_pitch(&self) -> f64 {
        let z = self.object_pose().rotation * Vector::Z;
        (z.z as f64).clamp(-1.0, 1.0).acos()
    }

    /// Any non-finite or runaway body state.
    pub fn exploded(&self) -> bool {
        self.pw.bodies.iter().any(|(_, b)| {
            let t = b.position().translation;
            !(t.is_finite() && t.length() < 10.0 && b.linvel().is_finite() && b.linvel().length() < 50.0)
        })
    }

    /// The colliders of one arm with their links' names.
    pub fn arm_colliders(&self, side: Side) -> &[(String, ColliderHandle)] {
        &self.arms[side as usize].colliders
    }

    /// Whether the box touches a collider of `side`'s arm whose link name
    /// ends with `link` (`finger_left`, `ee`, `hand`, ...): any contact
    /// point at zero or negative distance.
    pub fn touches_object(&self, side: Side, link: &str) -> bool {
        self.object_touched_by(side, |name| name.ends_with(link))
    }

    /// Whether the box touches any collider of `side`'s arm whose link name
    /// `link` accepts.
    pub fn object_touched_by(&self, side: Side, mut link: impl FnMut(&str) -> bool) -> bool {
        let arm = self.arms[side as usize].colliders.iter().filter(|(n, _)| link(n));
        arm.flat_map(|&(_, c)| self.object_colliders.iter().map(move |&o| (c, o))).any(|(c, object)| {
            self.pw.narrow_phase.contact_pair(c, object).is_some_and(|pair| {
                // A contact point's `dist` can lag a deep press (seen: 1.5 cm
                // reported with the shapes overlapping); an impulse cannot.
                pair.total_impulse_magnitude() > 0.0
                    || pair.manifolds().iter().any(|m| m.points.iter().any(|p| p.dist <= 0.0))
            })
        })
    }

    /// Collisions the physics does not resolve: the two arms' links
    /// overlapping each other, or an arm's links overlapping its own links
    /// three or more joints away (rapier ignores contacts inside one
    /// multibody, and the two arms are in one collision group). Exact shape
    /// intersection tests of the current poses.
    pub fn arm_collisions(&self) -> ArmCollisions {
        let [p, g] = &self.arms;
        let between_arms = p.colliders.iter().any(|&(_, a)| g.colliders.iter().any(|&(_, b)| self.overlap(a, b)));
        let self_collision = self.arms.each_ref().map(|arm| {
            arm.colliders.iter().enumerate().any(|(i, (na, a))| {
                arm.colliders[i + 1..]
                    .iter()
                    .any(|(nb, b)| link_rank(na).abs_diff(link_rank(nb)) >= 3 && self.overlap(*a, *b))
            })
        });
        ArmCollisions { between_arms, self_collision }
    }

    /// The links of the two arms that overlap now (pregrasp link, grasp
    /// link): what `ArmCollisions::between_arms` saw.
    pub fn links_between_arms(&self) -> Vec<(&str, &str)> {
        let [p, g] = &self.arms;
        let mut out = Vec::new();
        for (na, a) in &p.colliders {
            for (nb, b) in &g.colliders {
                if self.overlap(*a, *b) {
                    out.push((na.as_str(), nb.as_str()));
                }
            }
        }
        out
    }

    /// Whether two colliders' shapes intersect at their bodies' poses now.
    fn overlap(&self, a: ColliderHandle, b: ColliderHandle) -> bool {
        let ((pa, sa), (pb, sb)) = (self.collider_now(a), self.collider_now(b));
        rapier3d::parry::query::intersection_test(&pa, sa, &pb, sb).is_ok_and(|r| r.intersecting)
    }

    /// A collider's pose from its body's (colliders follow their bodies only
    /// at the next step, so after [`Cell::set_arm`] theirs are stale).
    fn collider_now(&self, h: ColliderHandle) -> (Pose, &dyn rapier3d::parry::shape::Shape) {
        let c = &self.pw.colliders[h];
        let body = c.parent().map(|b| *self.pw.bodies[b].position());
        let pose = match (body, c.position_wrt_parent()) {
            (Some(b), Some(rel)) => b * *rel,
            _ => *c.position(),
        };
        (pose, c.shape())
    }

    /// For tests that break the physics on purpose.
    #[cfg(test)]
    pub(crate) fn physics_mut(&mut self) -> &mut PhysicsWorld {
        &mut self.pw
    }

    /// A recorder of this cell (call after placing the arms): both arms'
    /// links, the box as the object, table and wall once.
    pub fn recorder(&self, title: &str, series: &[(&str, &str, &str)]) -> Result<crate::recording::Recorder, SimError> {
        let mut moving: Vec<(String, crate::recording::ShapeRole, ColliderHandle)> = Vec::new();
        for arm in &self.arms {
            moving.extend(arm.colliders.iter().map(|(n, h)| (n.clone(), crate::recording::ShapeRole::Link, *h)));
        }
        moving.extend(
            self.object_colliders.iter().map(|&c| ("object".to_owned(), crate::recording::ShapeRole::Object, c)),
        );
        let mut r = crate::recording::Recorder::from_physics(&self.pw, &moving, title, 25.0, series)?;
        let p = self.object_pose().translation;
        r.set_camera(crate::recording::Camera { target: [p.x as f64, p.y as f64, 0.1], distance: 1.1 });
        Ok(r)
    }

    pub fn physics(&self) -> &PhysicsWorld {
        &self.pw
    }

    pub fn object(&self) -> RigidBodyHandle {
        self.object
    }
}

fn insert_arm(pw: &mut PhysicsWorld, model: &ArmModel, base: Pose, config: &CellConfig) -> Result<ArmRt, SimError> {
    let options = UrdfLoaderOptions {
        make_roots_fixed: true,
        shift: base,
        rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false).gravity_scale(0.0),
        collider_blueprint: ColliderBuilder::default()
            .density(0.0)
            .friction(config.friction as Real)
            .collision_groups(InteractionGroups::new(ARM, FIXED | OBJECT, InteractionTestMode::And)),
        ..UrdfLoaderOptions::default()
    };
    let robot = UrdfRobot::from_robot(model.urdf(), options, std::path::Path::new("."));
    let names: Vec<String> = robot.links.iter().map(|l| model.urdf().links[l.urdf_link_index].name.clone()).collect();
    let handles = robot.insert_using_multibody_joints(
        &mut pw.bodies,
        &mut pw.colliders,
        &mut pw.multibody_joints,
        UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
    );
    let urdf = model.urdf();
    let movable: Vec<&super::model::ArmJoint> =
        model.joints().iter().chain(model.fingers().into_iter().flatten()).collect();
    let mut joints = Vec::new();
    for j in movable {
        let k = urdf.joints.iter().position(|u| u.name == j.name).expect("the model read this joint");
        let h = handles.joints[k].joint.ok_or_else(|| SimError::Model {
            path: model.path().into(),
            message: format!("joint `{}` was not inserted as a multibody joint", j.name),
        })?;
        let axis = Vector::new(j.axis.x as Real, j.axis.y as Real, j.axis.z as Real);
        joints.push((h, handles.joints[k].link1, handles.joints[k].link2, axis, j.prismatic));
    }
    let flange = joints[ARM_JOINTS - 1].2;
    let colliders = handles
        .links
        .iter()
        .zip(names)
        .flat_map(|(l, name)| l.colliders.iter().map(move |c| (name.clone(), c.handle)))
        .collect::<Vec<_>>();
    for (name, h) in &colliders {
        if name.ends_with("_ee") || name.contains("_finger_") {
            let c = &mut pw.colliders[*h];
            c.set_friction(config.pad_friction as Real);
            c.set_friction_combine_rule(CoefficientCombineRule::Max);
        }
    }
    Ok(ArmRt { joints, flange, base, colliders })
}
