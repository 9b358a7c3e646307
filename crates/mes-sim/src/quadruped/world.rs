//! One rapier world holding one quadruped and its scene: build, read joint
//! states, apply joint torques, step, contacts, and the per-episode
//! dynamics changes (mass, inertia, friction).

use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use super::model::{NUM_JOINTS, QuadrupedModel};
use super::scene::{ROBOT, SCENE, Scene, SceneBuilt};
use crate::error::SimError;
use crate::physics::physics_world;

/// How the legs' joints are simulated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JointModel {
    /// Maximal coordinates held together by impulse constraints: about 3x
    /// faster per step on this robot; the joint anchors drift by ~1e-4 m
    /// (see `docs/PERFORMANCE.md`).
    #[default]
    Impulse,
    /// Reduced coordinates (Featherstone-style): exact joints, a dense mass
    /// matrix rebuilt every substep.
    Multibody,
}

/// The physics settings of a world.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct PhysicsConfig {
    pub joint_model: JointModel,
    /// Solver substeps per physics step (`num_solver_iterations`), 1 to 8;
    /// each re-integrates, so cost grows about linearly (2: +43%).
    pub substeps: usize,
    /// Constraint-solver (PGS) iterations per substep
    /// (`num_internal_pgs_iterations`), 1 to 16. With impulse joints at one
    /// substep, 1 leaves the joints jittering (14.7 rad/s of joint-velocity
    /// noise, 3 mm anchor drift while trotting); 3 costs 12% more and cuts
    /// that to 5.3 rad/s and 1 mm (docs/PERFORMANCE.md).
    pub pgs_iterations: usize,
    /// Nominal contact friction coefficient (Table 1: 0.7).
    pub friction: f64,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self { joint_model: JointModel::Impulse, substeps: 1, pgs_iterations: 3, friction: 0.7 }
    }
}

impl PhysicsConfig {
    pub fn validate(&self) -> Result<(), SimError> {
        if !(1..=8).contains(&self.substeps) {
            return Err(SimError::config("physics.substeps", self.substeps, "must be in 1..=8"));
        }
        if !(1..=16).contains(&self.pgs_iterations) {
            return Err(SimError::config("physics.pgs_iterations", self.pgs_iterations, "must be in 1..=16"));
        }
        if !(self.friction.is_finite() && (0.0..=5.0).contains(&self.friction)) {
            return Err(SimError::config("physics.friction", self.friction, "must be in [0, 5]"));
        }
        Ok(())
    }
}

/// The robot's whole state in world coordinates (Z up): what a reset sets.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotState {
    /// Base link frame in the world.
    pub base_pose: Pose,
    /// Base centre-of-mass velocity, m/s, world frame.
    pub base_linvel: Vector,
    /// Base angular velocity, rad/s, world frame.
    pub base_angvel: Vector,
    /// Joint positions, rad, canonical order.
    pub q: [f64; NUM_JOINTS],
    /// Joint velocities, rad/s.
    pub qdot: [f64; NUM_JOINTS],
}

#[derive(Clone, Debug)]
pub(crate) struct JointRt {
    pub parent_link: usize,
    pub child_link: usize,
    pub parent: RigidBodyHandle,
    pub child: RigidBodyHandle,
    pub origin: Pose,
    pub axis: Vector,
    pub multibody: Option<MultibodyJointHandle>,
}

/// Which robot links touch what, at the current step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ContactSummary {
    /// Bit `i` set: link `i` (see [`QuadrupedModel::link_names`]) touches the
    /// scene with a collider other than a foot.
    pub non_foot_links_on_scene: u64,
    /// Two robot links not sharing a joint overlap.
    pub self_collision: bool,
    /// Links of two different legs overlap: legs tangled in each other, the
    /// part of `self_collision` that gait recovery ends on (a fully folded
    /// knee touching its own hip, or a thigh the base box, does not count:
    /// the joint limits allow both with these coarse shapes).
    pub legs_collide: bool,
}

/// One world: the robot, its scene, and the per-step buffers.
pub struct World {
    pw: PhysicsWorld,
    joint_model: JointModel,
    pub(crate) bodies: Vec<RigidBodyHandle>,
    pub(crate) colliders: Vec<Vec<ColliderHandle>>,
    pub(crate) joints: Vec<JointRt>,
    pub(crate) base_link: usize,
    /// The leg (by the link name's `LF_`/`RF_`/`LH_`/`RH_` prefix) of each
    /// link; `None` for the base.
    leg_of: Vec<Option<usize>>,
    feet: [ColliderHandle; 4],
    foot_link: [usize; 4],
    /// Nominal mass properties per link, which randomisation scales.
    pub(crate) nominal_mass: Vec<MassProperties>,
    /// A base impulse (N s) to apply as a force over the next step.
    pending_push: Option<Vector>,
    scene: SceneBuilt,
    friction: f64,
    dt: f64,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("joint_model", &self.joint_model)
            .field("links", &self.bodies.len())
            .field("dt", &self.dt)
            .finish_non_exhaustive()
    }
}

impl World {
    /// Builds the robot of `model` above the scene, in its URDF zero pose;
    /// `dt` is the physics step, s (1/400 for the paper's PD rate).
    pub fn new(model: &QuadrupedModel, physics: &PhysicsConfig, scene: &Scene, dt: f64) -> Result<Self, SimError> {
        physics.validate()?;
        if !(dt.is_finite() && dt > 0.0 && dt <= 0.05) {
            return Err(SimError::config("dt", dt, "must be in (0, 0.05] s"));
        }
        let mut pw = physics_world(dt, physics.substeps);
        pw.integration_parameters.num_internal_pgs_iterations = physics.pgs_iterations;

        let mut urdf = model.urdf_robot().clone();
        for (i, link) in urdf.links.iter_mut().enumerate() {
            for c in &mut link.colliders {
                c.collider.user_data = i as u128 + 1;
                c.collider.set_friction(physics.friction as Real);
                // Robot-robot pairs are detected (self-collision ends an episode)
                // but not solved: only the scene pushes back.
                c.collider.set_collision_groups(InteractionGroups::new(ROBOT, ROBOT | SCENE, InteractionTestMode::And));
                c.collider.set_solver_groups(InteractionGroups::new(ROBOT, SCENE, InteractionTestMode::And));
            }
        }
        let (links, multibody_handles) = match physics.joint_model {
            JointModel::Impulse => {
                let h = urdf.insert_using_impulse_joints(&mut pw.bodies, &mut pw.colliders, &mut pw.impulse_joints);
                (h.links, None)
            }
            JointModel::Multibody => {
                let h = urdf.insert_using_multibody_joints(
                    &mut pw.bodies,
                    &mut pw.colliders,
                    &mut pw.multibody_joints,
                    rapier3d_urdf::UrdfMultibodyOptions::empty(),
                );
                let handles: Vec<_> = h.joints.iter().map(|j| j.joint).collect();
                (h.links, Some(handles))
            }
        };
        let bodies: Vec<RigidBodyHandle> = links.iter().map(|l| l.body).collect();
        let nominal_mass: Vec<MassProperties> = model
            .link_inertials()
            .iter()
            .map(|&(com, mass, inertia)| MassProperties::new(com, mass, inertia))
            .collect();
        let colliders: Vec<Vec<ColliderHandle>> =
            links.iter().map(|l| l.colliders.iter().map(|c| c.handle).collect()).collect();
        let joints: Vec<JointRt> = model
            .joints()
            .iter()
            .map(|j| JointRt {
                parent_link: j.parent_link,
                child_link: j.child_link,
                parent: bodies[j.parent_link],
                child: bodies[j.child_link],
                origin: j.origin,
                axis: j.axis,
                multibody: multibody_handles.as_ref().and_then(|mb| mb[j.rapier_joint]),
            })
            .collect();
        if let Some(h) = joints[0].multibody {
            // rapier damps every multibody DoF by default; the impulse model has
            // no such damping, and the two must simulate the same robot.
            let (mb, _) = pw.multibody_joints.get_mut(h).expect("joint just inserted");
            mb.damping_mut().fill(0.0);
        }
        let feet = model.feet().map(|(link, k)| colliders[link][k]);
        let foot_link = model.feet().map(|(link, _)| link);
        let scene = scene.build(&mut pw, physics.friction)?;
        Ok(Self {
            pw,
            joint_model: physics.joint_model,
            bodies,
            colliders,
            joints,
            base_link: model.base_link(),
            leg_of: model
                .link_names()
                .iter()
                .map(|n| ["LF_", "RF_", "LH_", "RH_"].iter().position(|p| n.starts_with(p)))
                .collect(),
            feet,
            foot_link,
            nominal_mass,
            pending_push: None,
            scene,
            friction: physics.friction,
            dt,
        })
    }
}

impl World {
    pub fn joint_model(&self) -> JointModel {
        self.joint_model
    }

    /// Physics step, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Joint positions (rad) and velocities (rad/s), canonical order.
    pub fn joint_state(&self, q: &mut [f64], qdot: &mut [f64]) {
        for (i, j) in self.joints.iter().enumerate() {
            if let Some((mb, link_id)) = j.multibody.and_then(|h| self.pw.multibody_joints.get(h)) {
                let link = mb.link(link_id).expect("link of a live joint");
                q[i] = link.joint().coords()[3] as f64;
                qdot[i] = mb.generalized_velocity()[link.assembly_id()] as f64;
            } else {
                let (p, c) = (&self.pw.bodies[j.parent], &self.pw.bodies[j.child]);
                // Relative rotation, minus the joint's rest rotation: a twist about the axis.
                let rel = j.origin.rotation.inverse() * p.position().rotation.inverse() * c.position().rotation;
                let s = Vector::new(rel.x, rel.y, rel.z).dot(j.axis);
                q[i] = 2.0 * (s as f64).atan2(rel.w as f64);
                if q[i] > std::f64::consts::PI {
                    q[i] -= std::f64::consts::TAU;
                } else if q[i] < -std::f64::consts::PI {
                    q[i] += std::f64::consts::TAU;
                }
                let axis_world = c.position().rotation * j.axis;
                qdot[i] = (c.angvel() - p.angvel()).dot(axis_world) as f64;
            }
        }
    }

    /// Sets the joint torques (N m) for the next step, as equal and opposite
    /// body torques about the joint axis (a generalized force on multibodies).
    pub fn apply_joint_torques(&mut self, tau: &[f64]) {
        for &b in &self.bodies {
            self.pw.bodies[b].reset_torques(true);
        }
        let base = &mut self.pw.bodies[self.bodies[self.base_link]];
        base.reset_forces(true);
        if let Some(p) = self.pending_push.take() {
            base.add_force(p / self.dt as Real, true);
        }
        for (j, &t) in self.joints.iter().zip(tau) {
            let axis_world = self.pw.bodies[j.child].position().rotation * j.axis;
            let torque = axis_world * t as Real;
            self.pw.bodies[j.child].add_torque(torque, true);
            self.pw.bodies[j.parent].add_torque(-torque, true);
        }
    }

    /// Advances by one physics step.
    pub fn step(&mut self) {
        self.pw.step();
    }

    /// Base link frame in the world.
    pub fn base_pose(&self) -> Pose {
        *self.pw.bodies[self.bodies[self.base_link]].position()
    }

    /// Base centre-of-mass linear (m/s) and angular (rad/s) velocity, world frame.
    pub fn base_velocity(&self) -> (Vector, Vector) {
        if let Some((mb, _)) = self.joints[0].multibody.and_then(|h| self.pw.multibody_joints.get(h)) {
            // The bodies' velocities lag the reduced coordinates by a substep.
            let v = mb.generalized_velocity();
            return (Vector::new(v[0], v[1], v[2]), Vector::new(v[3], v[4], v[5]));
        }
        let b = &self.pw.bodies[self.bodies[self.base_link]];
        (b.linvel(), b.angvel())
    }

    /// Link frame of link `i` in the world.
    pub fn link_pose(&self, i: usize) -> Pose {
        *self.pw.bodies[self.bodies[i]].position()
    }

    /// Foot sphere centres in the world, canonical leg order.
    pub fn foot_positions(&self) -> [Vector; 4] {
        // From the carrying link's pose: collider poses only update in a step,
        // so right after `set_state` they are stale.
        std::array::from_fn(|i| {
            let local = self.pw.colliders[self.feet[i]].position_wrt_parent().expect("feet belong to links");
            *self.pw.bodies[self.bodies[self.foot_link[i]]].position() * local.translation
        })
    }

    /// Normal contact force on each foot, N (the magnitude of the summed
    /// normal contact impulses of the last step over dt).
    pub fn foot_forces(&self, out: &mut [f64; 4]) {
        for (f, &foot) in out.iter_mut().zip(&self.feet) {
            let impulse: Vector = self.pw.narrow_phase.contact_pairs_with(foot).map(|p| p.total_impulse()).sum();
            *f = impulse.length() as f64 / self.dt;
        }
    }

    /// Which links touch the scene (feet excluded) and whether the robot
    /// collides with itself, from the contacts of the last step.
    pub fn contacts(&self) -> ContactSummary {
        let mut out = ContactSummary::default();
        for (link, colliders) in self.colliders.iter().enumerate() {
            for &c in colliders {
                let is_foot = self.feet.contains(&c);
                for pair in self.pw.narrow_phase.contact_pairs_with(c) {
                    let other = if pair.collider1 == c { pair.collider2 } else { pair.collider1 };
                    let penetrating = pair.manifolds().iter().any(|m| m.points.iter().any(|p| p.dist <= 0.0));
                    if !penetrating {
                        continue;
                    }
                    match self.pw.colliders.get(other).map(|o| o.user_data) {
                        Some(0) | None if is_foot => {}
                        Some(0) | None => out.non_foot_links_on_scene |= 1 << link,
                        // Links sharing a joint overlap by design; the physics
                        // step skips them, `refresh_contacts` does not.
                        Some(u) if self.adjacent(link, u as usize - 1) => {}
                        Some(u) => {
                            out.self_collision = true;
                            let other = u as usize - 1;
                            if let (Some(a), Some(b)) = (self.leg_of[link], self.leg_of[other])
                                && a != b
                            {
                                out.legs_collide = true;
                            }
                        }
                    }
                }
            }
        }
        out
    }

    fn adjacent(&self, a: usize, b: usize) -> bool {
        self.joints.iter().any(|j| (j.parent_link, j.child_link) == (a, b) || (j.parent_link, j.child_link) == (b, a))
    }

    /// A non-finite or runaway state: any body beyond 1 km, faster than
    /// 100 m/s or spinning faster than 500 rad/s, or a joint faster than
    /// 100 rad/s (8x the actuators' 12 rad/s).
    pub fn exploded(&self) -> bool {
        let mut q = [0.0; NUM_JOINTS];
        let mut qdot = [0.0; NUM_JOINTS];
        self.joint_state(&mut q, &mut qdot);
        if qdot.iter().chain(&q).any(|x| !x.is_finite()) || qdot.iter().any(|v| v.abs() > 100.0) {
            return true;
        }
        self.bodies.iter().any(|&h| {
            let b = &self.pw.bodies[h];
            let p = b.position().translation;
            !(p.is_finite() && p.length() < 1e3 && b.linvel().length() < 100.0 && b.angvel().length() < 500.0)
        })
    }

    /// Pushes the base's centre of mass with `impulse` (N s, world frame),
    /// applied as a force over the next physics step: a velocity change set
    /// on the body directly would be overwritten by a multibody's reduced
    /// coordinates.
    pub fn push_base(&mut self, impulse: Vector) {
        self.pending_push = Some(self.pending_push.unwrap_or(Vector::ZERO) + impulse);
    }

    /// Scales each link's nominal mass and inertia (per-link factors, e.g.
    /// 0.8..1.2 in training, Table 1).
    pub fn set_mass_scales(&mut self, mass: &[f64], inertia: &[f64]) {
        for (i, &h) in self.bodies.iter().enumerate() {
            let n = self.nominal_mass[i];
            let principal = n.principal_inertia() * inertia[i] as Real;
            let mut scaled = MassProperties::new(n.local_com, n.mass() * mass[i] as Real, principal);
            scaled.principal_inertia_local_frame = n.principal_inertia_local_frame;
            self.pw.bodies[h].set_additional_mass_properties(scaled, true);
        }
    }

    /// Mass (kg) and principal moments of inertia (kg m^2, in rapier's
    /// sorted order, not the URDF's x, y, z) of link `i` as simulated.
    pub fn link_mass(&self, i: usize) -> (f64, [f64; 3]) {
        let m = &self.pw.bodies[self.bodies[i]].mass_properties().local_mprops;
        let p = m.principal_inertia();
        (m.mass() as f64, [p.x as f64, p.y as f64, p.z as f64])
    }

    /// Nominal mass (kg) of link `i`, before randomisation.
    pub fn nominal_link_mass(&self, i: usize) -> f64 {
        self.nominal_mass[i].mass() as f64
    }

    /// Friction coefficient of the robot's colliders.
    pub fn robot_friction(&self) -> f64 {
        self.pw.colliders[self.feet[0]].friction() as f64
    }

    /// Sets the robot-scene friction coefficient; the scene's own patches keep
    /// their ratio to the nominal value.
    pub fn set_friction(&mut self, friction: f64) {
        for colliders in &self.colliders {
            for &c in colliders {
                self.pw.colliders[c].set_friction(friction as Real);
            }
        }
        self.scene.set_friction(&mut self.pw, friction / self.friction);
    }

    /// The physics world, read-only (for inspection and plotting).
    pub fn physics(&self) -> &PhysicsWorld {
        &self.pw
    }

    pub(crate) fn physics_mut(&mut self) -> &mut PhysicsWorld {
        &mut self.pw
    }

    /// Updates contacts for the current poses without stepping (after
    /// [`World::set_state`], for [`World::contacts`]).
    pub fn refresh_contacts(&mut self) {
        self.pw.detect_collisions(&(), &());
    }
}
