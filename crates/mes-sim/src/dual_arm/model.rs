//! One arm of the dual-arm cell: a 7-DoF chain of Panda proportions read
//! from URDF (`assets/dual_arm/panda_{pregrasp,grasp}.urdf`, written by
//! `scripts/dual_arm/make_urdf.py`), its forward kinematics, geometric
//! Jacobian and damped-least-squares inverse kinematics (section 3.2.1: the
//! policy acts in end-effector poses, mapped to joint targets at 25 Hz).

use std::path::{Path, PathBuf};

use rapier3d::prelude::nalgebra::{self as na, Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};
use rapier3d_urdf::urdf_rs;

use crate::error::SimError;
use crate::urdf::parse_checked;

/// Arm joints (revolute) from base to flange.
pub const ARM_JOINTS: usize = 7;

/// A movable joint of the arm model, in chain order.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmJoint {
    pub name: String,
    /// Revolute (rad) or prismatic (m, the fingers).
    pub prismatic: bool,
    /// The joint frame in its parent link's frame.
    pub origin: Isometry3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    pub lower: f64,
    pub upper: f64,
    /// Torque (N m) or force (N) limit.
    pub effort: f64,
    /// Speed limit, rad/s or m/s.
    pub velocity: f64,
}

/// A Panda-proportioned arm: 7 revolute joints, then either a plain end
/// effector (the pregrasp arm) or a hand with two prismatic fingers.
#[derive(Clone, Debug)]
pub struct ArmModel {
    path: PathBuf,
    urdf: urdf_rs::Robot,
    /// The 7 arm joints, base to flange.
    joints: Vec<ArmJoint>,
    /// The two finger joints (left, right), if the arm has a hand.
    fingers: Option<[ArmJoint; 2]>,
    /// Link 7 to the tool link (the end effector or the hand).
    flange: Isometry3<f64>,
    /// Tool link to tool centre point: the ball's centre of the plain end
    /// effector, or between the fingertips of the hand.
    tcp: Isometry3<f64>,
}

/// Damped least squares: step sizes and stopping rules of [`ArmModel::inverse`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub struct IkConfig {
    /// lambda of `J^T (J J^T + lambda^2 I)^-1 e` (m); 0.02 to 0.1 trades
    /// accuracy near singularities for smoothness.
    pub damping: f64,
    pub max_iterations: usize,
    /// Converged below this position error, m (1e-4).
    pub position_tolerance: f64,
    /// and this orientation error, rad (1e-3).
    pub rotation_tolerance: f64,
    /// A pull towards [`ArmModel::ready`] in the Jacobian's null space per
    /// iteration (0 to 0.5; 0 off): picks, of the 7-DoF arm's many
    /// solutions, the one nearest the ready pose without moving the tool.
    pub rest_gain: f64,
}

impl Default for IkConfig {
    fn default() -> Self {
        Self { damping: 0.03, max_iterations: 200, position_tolerance: 1e-4, rotation_tolerance: 1e-3, rest_gain: 0.0 }
    }
}

/// Joint positions reaching a pose, or how far the best attempt stayed.
#[derive(Clone, Debug, PartialEq)]
pub struct IkResult {
    pub q: [f64; ARM_JOINTS],
    /// Remaining tool-point position error, m.
    pub position_error: f64,
    /// Remaining orientation error, rad.
    pub rotation_error: f64,
    pub iterations: usize,
    /// Both errors below the config's tolerances.
    pub reached: bool,
}

fn iso(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(r, pi, ya))
}

impl ArmModel {
    pub fn load(path: impl AsRef<Path>) -> Result<Self, SimError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io { path: path.into(), source })?;
        Self::from_urdf_str(&text, path)
    }

    /// Parses `text` (`path` names it in errors) and checks it is such an arm:
    /// one chain of 7 revolute joints from the root, a fixed flange link, and
    /// for a hand two prismatic fingers.
    pub fn from_urdf_str(text: &str, path: &Path) -> Result<Self, SimError> {
        let urdf = parse_checked(text, path)?;
        let err = |message: String| SimError::Model { path: path.into(), message };
        let joint = |j: &urdf_rs::Joint| ArmJoint {
            name: j.name.clone(),
            prismatic: matches!(j.joint_type, urdf_rs::JointType::Prismatic),
            origin: iso(&j.origin),
            axis: Vector3::from(j.axis.xyz.0).normalize(),
            lower: j.limit.lower,
            upper: j.limit.upper,
            effort: j.limit.effort,
            velocity: j.limit.velocity,
        };
        let children = |link: &str| urdf.joints.iter().filter(move |j| j.parent.link == link).collect::<Vec<_>>();
        let root = urdf
            .links
            .iter()
            .find(|l| urdf.joints.iter().all(|j| j.child.link != l.name))
            .ok_or_else(|| err("no root link (every link is some joint's child)".into()))?;
        let mut joints = Vec::new();
        let mut link = root.name.clone();
        while joints.len() < ARM_JOINTS {
            let next = children(&link);
            let [j] = next.as_slice() else {
                return Err(err(format!(
                    "link `{link}` after {} arm joints has {} child joints; an arm is a chain of {ARM_JOINTS} revolute joints",
                    joints.len(),
                    next.len()
                )));
            };
            if !matches!(j.joint_type, urdf_rs::JointType::Revolute) {
                return Err(err(format!("joint `{}`: arm joint {} must be revolute", j.name, joints.len() + 1)));
            }
            if !(j.limit.lower < j.limit.upper && j.limit.effort > 0.0 && j.limit.velocity > 0.0) {
                return Err(err(format!("joint `{}`: needs lower < upper and effort, velocity > 0", j.name)));
            }
            joints.push(joint(j));
            link = j.child.link.clone();
        }
        let flange = children(&link);
        let [f] = flange.as_slice() else {
            return Err(err(format!("link `{link}` (the flange) needs exactly one fixed child joint")));
        };
        if !matches!(f.joint_type, urdf_rs::JointType::Fixed) {
            return Err(err(format!("joint `{}`: the flange joint must be fixed", f.name)));
        }
        let tool = children(&f.child.link);
        let (fingers, tcp_offset) = match tool.as_slice() {
            [] => (None, 0.10),
            [a, b] if tool.iter().all(|j| matches!(j.joint_type, urdf_rs::JointType::Prismatic)) => {
                let offset = a.origin.xyz.0[2];
                // Fingertips: the finger boxes are 0.05 m long from the joint.
                (Some([joint(a), joint(b)]), offset + 0.045)
            }
            _ => return Err(err(format!("link `{}`: a tool has no joints or two prismatic fingers", f.child.link))),
        };
        let (flange, tcp) = (iso(&f.origin), Isometry3::translation(0.0, 0.0, tcp_offset));
        Ok(Self { path: path.into(), urdf, joints, fingers, flange, tcp })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn urdf(&self) -> &urdf_rs::Robot {
        &self.urdf
    }

    pub fn joints(&self) -> &[ArmJoint] {
        &self.joints
    }

    pub fn fingers(&self) -> Option<&[ArmJoint; 2]> {
        self.fingers.as_ref()
    }

    /// Frames of joints 1..=7 (each after its rotation) and the tool point,
    /// in the arm's base frame.
    fn frames(&self, q: &[f64; ARM_JOINTS]) -> ([Isometry3<f64>; ARM_JOINTS], Isometry3<f64>) {
        let mut t = Isometry3::identity();
        let mut out = [Isometry3::identity(); ARM_JOINTS];
        for (i, j) in self.joints.iter().enumerate() {
            let axis = na::Unit::new_normalize(j.axis);
            t = t * j.origin * UnitQuaternion::from_axis_angle(&axis, q[i]);
            out[i] = t;
        }
        (out, t * self.flange * self.tcp)
    }

    /// Link 7's frame in the arm's base frame.
    pub fn link7(&self, q: &[f64; ARM_JOINTS]) -> Isometry3<f64> {
        self.frames(q).0[ARM_JOINTS - 1]
    }

    /// The Panda's "ready" pose: elbow up, tool pointing down.
    pub fn ready(&self) -> [f64; ARM_JOINTS] {
        [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    }

    /// The tool point's pose in the arm's base frame for joint positions `q`.
    pub fn forward(&self, q: &[f64; ARM_JOINTS]) -> Isometry3<f64> {
        self.frames(q).1
    }

    /// The geometric Jacobian of the tool point (rows: linear velocity,
    /// angular velocity, base frame) at `q`.
    pub fn jacobian(&self, q: &[f64; ARM_JOINTS]) -> na::Matrix6xX<f64> {
        let (frames, tool) = self.frames(q);
        let p = tool.translation.vector;
        let mut jac = na::Matrix6xX::zeros(ARM_JOINTS);
        for (i, (f, j)) in frames.iter().zip(&self.joints).enumerate() {
            let z = f.rotation * j.axis;
            let v = z.cross(&(p - f.translation.vector));
            jac.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            jac.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
        }
        jac
    }

    /// Joint positions that put the tool point at `target` (base frame),
    /// by damped least squares from `q0`, kept inside the joint limits. An
    /// unreachable pose is reported by `reached = false` with the residual.
    pub fn inverse(&self, target: &Isometry3<f64>, q0: &[f64; ARM_JOINTS], config: &IkConfig) -> IkResult {
        let mut q = *q0;
        let clamp = |q: &mut [f64; ARM_JOINTS]| {
            for (x, j) in q.iter_mut().zip(&self.joints) {
                *x = x.clamp(j.lower, j.upper);
            }
        };
        clamp(&mut q);
        let lambda2 = config.damping * config.damping;
        let mut best = (f64::INFINITY, q, 0.0, 0.0);
        for it in 0..=config.max_iterations {
            let tool = self.forward(&q);
            let dp = target.translation.vector - tool.translation.vector;
            let dr = (target.rotation * tool.rotation.inverse()).scaled_axis();
            let (pe, re) = (dp.norm(), dr.norm());
            // Metres and radians weighed alike: 1 mm counts as 1 mrad.
            let score = pe + re;
            if score < best.0 {
                best = (score, q, pe, re);
            }
            if (pe < config.position_tolerance && re < config.rotation_tolerance) || it == config.max_iterations {
                let (_, q, pe, re) = best;
                let reached = pe < config.position_tolerance && re < config.rotation_tolerance;
                return IkResult { q, position_error: pe, rotation_error: re, iterations: it, reached };
            }
            let e = Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z);
            let jac = self.jacobian(&q);
            let jjt: Matrix6<f64> = &jac * jac.transpose() + Matrix6::identity() * lambda2;
            let Some(inv) = jjt.try_inverse() else { break };
            let pinv = jac.transpose() * inv;
            let mut dq = &pinv * e;
            if config.rest_gain > 0.0 {
                let rest = self.ready();
                let pull = na::DVector::from_iterator(ARM_JOINTS, (0..ARM_JOINTS).map(|i| rest[i] - q[i]));
                let null = na::DMatrix::<f64>::identity(ARM_JOINTS, ARM_JOINTS) - &pinv * &jac;
                dq += null * pull * config.rest_gain;
            }
            for (x, d) in q.iter_mut().zip(dq.iter()) {
                *x += d.clamp(-0.3, 0.3);
            }
            clamp(&mut q);
        }
        let (_, q, pe, re) = best;
        IkResult { q, position_error: pe, rotation_error: re, iterations: config.max_iterations, reached: false }
    }
}
