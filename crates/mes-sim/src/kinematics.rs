//! Forward kinematics of the leg chains: placing every link (pose and
//! velocity) from a base state and joint angles, for resets.

use rapier3d::prelude::*;

use crate::model::QuadrupedModel;
use crate::world::{RobotState, World};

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
    let pw = world.physics();
    let n = world.bodies.len();
    let com = |link: usize| pw.bodies[world.bodies[link]].mass_properties().local_mprops.local_com;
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

pub(crate) fn set_state(world: &mut World, state: &RobotState) {
    let links = link_states(world, state);
    let multibody = world.joints[0].multibody;
    let bodies = world.bodies.clone();
    let joints = world.joints.clone();
    let pw = world.physics_mut();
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
