//! Forward kinematics of the leg chains: placing every link (pose and
//! velocity) from a base state and joint angles, for resets
//! ([`World::set_state`] is defined here, beside the kinematics it runs);
//! the feet in the base frame; the analytic leg IK.

use rapier3d::prelude::*;

use super::model::{NUM_JOINTS, QuadrupedModel};
use super::world::{RobotState, World};

/// The pose and velocity of every link for `state`, indexed by link.
#[derive(Clone, Debug)]
pub(crate) struct LinkStates {
    pub pose: Vec<Pose>,
    pub linvel: Vec<Vector>,
    pub angvel: Vec<Vector>,
}

/// Forward kinematics with velocities: each child link's frame is its
/// parent's frame times the joint origin times a rotation of `q` about the
/// axis; its angular velocity adds `qdot` about the axis; its centre of mass
/// moves with the parent at the joint anchor plus its own rotation about it.
pub(crate) fn link_states(world: &World, state: &RobotState) -> LinkStates {
    let n = world.bodies.len();
    // From the URDF: rapier computes a body's mass properties only in its first step.
    let com = |link: usize| world.nominal_mass[link].local_com;
    let mut out =
        LinkStates { pose: vec![Pose::IDENTITY; n], linvel: vec![Vector::ZERO; n], angvel: vec![Vector::ZERO; n] };
    let b = world.base_link;
    out.pose[b] = state.base_pose;
    out.linvel[b] = state.base_linvel;
    out.angvel[b] = state.base_angvel;
    // Canonical order lists each leg from the base outwards: parents come first.
    for (i, j) in world.joints.iter().enumerate() {
        let (p, c) = (j.parent_link, j.child_link);
        let frame = out.pose[p] * j.origin;
        let pose = frame * Pose::from_rotation(Rotation::from_axis_angle(j.axis, state.q[i] as Real));
        let anchor = frame.translation;
        let parent_com = out.pose[p] * com(p);
        let child_com = pose * com(c);
        let w = out.angvel[p] + pose.rotation * j.axis * state.qdot[i] as Real;
        out.linvel[c] = out.linvel[p] + out.angvel[p].cross(anchor - parent_com) + w.cross(child_com - anchor);
        out.angvel[c] = w;
        out.pose[c] = pose;
    }
    out
}

impl World {
    /// Places the robot in `state` (forward kinematics from the base).
    pub fn set_state(&mut self, state: &RobotState) {
        let links = link_states(self, state);
        let multibody = self.joints[0].multibody;
        let bodies = self.bodies.clone();
        let joints = self.joints.clone();
        let pw = self.physics_mut();
        for (i, &h) in bodies.iter().enumerate() {
            let body = &mut pw.bodies[h];
            body.set_position(links.pose[i], true);
            body.set_linvel(links.linvel[i], true);
            body.set_angvel(links.angvel[i], true);
            body.reset_forces(true);
            body.reset_torques(true);
        }
        match multibody {
            None => {
                for (_, joint) in pw.impulse_joints.iter_mut() {
                    joint.impulses = Default::default();
                }
            }
            Some(handle) => {
                let (mb, _) = pw.multibody_joints.get_mut(handle).expect("live multibody");
                let mut disp = vec![0.0; mb.ndofs()];
                let root = mb.root().joint();
                let (t, r) = (Vector::new(root.coords()[0], root.coords()[1], root.coords()[2]), root.joint_rot());
                let target = state.base_pose;
                disp[0..3].copy_from_slice(&(target.translation - t).to_array());
                disp[3..6].copy_from_slice(&(target.rotation * r.inverse()).to_scaled_axis().to_array());
                let mut vel = vec![0.0; mb.ndofs()];
                vel[0..3].copy_from_slice(&state.base_linvel.to_array());
                vel[3..6].copy_from_slice(&state.base_angvel.to_array());
                for (i, j) in joints.iter().enumerate() {
                    let (_, link_id) = pw.multibody_joints.get(j.multibody.expect("all joints are multibody")).unwrap();
                    let (mb, _) = pw.multibody_joints.get_mut(handle).unwrap();
                    let link = mb.link(link_id).unwrap();
                    let a = link.assembly_id();
                    disp[a] = state.q[i] as Real - link.joint().coords()[3];
                    vel[a] = state.qdot[i] as Real;
                }
                let (mb, _) = pw.multibody_joints.get_mut(handle).unwrap();
                mb.apply_displacements(&disp);
                mb.generalized_velocity_mut().copy_from_slice(&vel);
                mb.forward_kinematics(&pw.bodies, false);
                mb.update_rigid_bodies(&mut pw.bodies, true);
            }
        }
    }
}

/// Foot sphere centres in the base frame for joint angles `q`, m.
pub fn foot_positions_in_base(model: &QuadrupedModel, q: &[f64; 12]) -> [[f64; 3]; 4] {
    let mut out = [[0.0; 3]; 4];
    for (leg, foot) in out.iter_mut().enumerate() {
        let mut frame = Pose::IDENTITY;
        for k in 0..3 {
            let j = &model.joints()[3 * leg + k];
            frame = frame * j.origin * Pose::from_rotation(Rotation::from_axis_angle(j.axis, q[3 * leg + k] as Real));
        }
        let p = frame * model.foot_offsets()[leg];
        *foot = [p.x as f64, p.y as f64, p.z as f64];
    }
    out
}

/// Base height with the legs at `q`, feet on z = 0 (the lowest foot sphere
/// touching), base level.
pub(crate) fn nominal_height(model: &QuadrupedModel, q: &[f64; NUM_JOINTS]) -> f64 {
    let feet = foot_positions_in_base(model, q);
    let lowest = feet.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min);
    -lowest + model.foot_radius()
}

/// The analytic inverse kinematics of one leg: HAA about x at the hip,
/// HFE and KFE about y, a lateral offset between HAA and HFE, thigh and
/// shank straight down at q = 0 (the shipped robot's geometry, checked by
/// [`LegGeometry::new`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegGeometry {
    /// HAA joint in the base frame, m.
    pub hip: [f64; 3],
    /// Lateral HAA-to-HFE offset, m (signed: + on the left legs).
    pub offset: f64,
    /// Thigh (HFE to KFE) and shank (KFE to foot centre) lengths, m.
    pub thigh: f64,
    pub shank: f64,
}

impl LegGeometry {
    /// Reads leg `leg` (0..4, canonical order) of `model`; `None` when its
    /// axes or offsets are not of the supported form.
    pub fn new(model: &QuadrupedModel, leg: usize) -> Option<Self> {
        let j = &model.joints()[3 * leg..3 * leg + 3];
        let near = |a: Vector, b: Vector| (a - b).length() < 1e-6;
        let axes_ok = near(j[0].axis, Vector::X) && near(j[1].axis, Vector::Y) && near(j[2].axis, Vector::Y);
        let rest_ok = j.iter().all(|s| s.origin.rotation.angle_between(Rotation::IDENTITY) < 1e-6);
        let (o1, o2, foot) = (j[1].origin.translation, j[2].origin.translation, model.foot_offsets()[leg]);
        let shape_ok = o1.x.abs() < 1e-6 && o1.z.abs() < 1e-6 && o2.x.abs() < 1e-6 && o2.y.abs() < 1e-6;
        let foot_ok = foot.x.abs() < 1e-6 && foot.y.abs() < 1e-6 && foot.z < 0.0 && o2.z < 0.0;
        if !(axes_ok && rest_ok && shape_ok && foot_ok) {
            return None;
        }
        let h = j[0].origin.translation;
        Some(Self {
            hip: [h.x as f64, h.y as f64, h.z as f64],
            offset: o1.y as f64,
            thigh: -o2.z as f64,
            shank: -foot.z as f64,
        })
    }

    /// Foot centre in the base frame for joint angles `q` (HAA, HFE, KFE).
    pub fn forward(&self, q: [f64; 3]) -> [f64; 3] {
        let (s2, c2) = q[1].sin_cos();
        let (s23, c23) = (q[1] + q[2]).sin_cos();
        let x = -self.thigh * s2 - self.shank * s23;
        let z = -self.thigh * c2 - self.shank * c23;
        let (s1, c1) = q[0].sin_cos();
        let y = self.offset;
        [self.hip[0] + x, self.hip[1] + y * c1 - z * s1, self.hip[2] + y * s1 + z * c1]
    }

    /// Knee (KFE joint) position in the base frame for joint angles `q`.
    pub fn knee(&self, q: [f64; 3]) -> [f64; 3] {
        let (s2, c2) = q[1].sin_cos();
        let (x, z) = (-self.thigh * s2, -self.thigh * c2);
        let (s1, c1) = q[0].sin_cos();
        let y = self.offset;
        [self.hip[0] + x, self.hip[1] + y * c1 - z * s1, self.hip[2] + y * s1 + z * c1]
    }

    /// Joint angles (HAA, HFE, KFE) that put the foot centre at `p` (base
    /// frame) with the knee bent backwards (KFE <= 0); targets out of reach
    /// are pulled in to 99.9% of the full leg length.
    pub fn inverse(&self, p: [f64; 3]) -> [f64; 3] {
        let (px, py, pz) = (p[0] - self.hip[0], p[1] - self.hip[1], p[2] - self.hip[2]);
        let d = self.offset;
        let r2 = (py * py + pz * pz - d * d).max(1e-9);
        let z = -r2.sqrt();
        let q1 = pz.atan2(py) - z.atan2(d);
        let (l1, l2) = (self.thigh, self.shank);
        let mut len = (px * px + z * z).sqrt();
        let reach = 0.999 * (l1 + l2);
        let (mut x, mut z) = (px, z);
        if len > reach {
            (x, z) = (x * reach / len, z * reach / len);
            len = reach;
        }
        let c3 = ((len * len - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
        let q3 = -c3.acos();
        let beta = (l2 * q3.sin()).atan2(l1 + l2 * q3.cos());
        let q2 = (-x).atan2(-z) - beta;
        let wrap = |a: f64| (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        [wrap(q1), wrap(q2), q3]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leg_inverse_kinematics_inverts_the_forward_kinematics_and_the_model() {
        let model = QuadrupedModel::load(QuadrupedModel::default_path()).unwrap();
        for leg in 0..4 {
            let g = LegGeometry::new(&model, leg).unwrap();
            for q in [[0.0, 0.6, -1.2], [0.3, -0.4, -0.5], [-0.5, 1.2, -2.0], [0.1, 0.0, -0.3]] {
                let p = g.forward(q);
                let mut full = [0.0; 12];
                full[3 * leg..3 * leg + 3].copy_from_slice(&q);
                let from_model = foot_positions_in_base(&model, &full)[leg];
                for k in 0..3 {
                    assert!((p[k] - from_model[k]).abs() < 1e-5, "leg {leg} q {q:?}: {p:?} vs {from_model:?}");
                }
                let back = g.inverse(p);
                for k in 0..3 {
                    assert!((back[k] - q[k]).abs() < 1e-6, "leg {leg}: {q:?} -> {p:?} -> {back:?}");
                }
            }
        }
    }
}
