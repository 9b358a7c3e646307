//! `BaselineDualArm`: a model-based controller of the cell, through the
//! same interface the policies use (tool-point poses, mapped to joint
//! targets by IK at 25 Hz). It proves the task solvable and gives each
//! expert a reference:
//!
//! 1. Tilt (the pregrasp arm): the ball pushes the box's free end face
//!    towards the wall, just below its top edge, and moves on an arc about
//!    the box's top edge at the wall. Box and ball pinch the box against the
//!    wall, and the free end swings up. The arc's angle leads the measured
//!    pitch, so the push follows the box, until the pitch passes
//!    `tilt_target`; then it holds.
//! 2. Grasp (the grasp arm): the hand comes in along the box's long axis
//!    from its +x end, fingers open and across the 4 cm thickness, closes,
//!    then lifts; the pregrasp arm backs off once the fingers hold.

use rapier3d::prelude::nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

use super::arm::{ARM_JOINTS, ArmModel, IkConfig};
use super::cell::{Cell, CellConfig, Side};

/// What the controller does, with its timing (s), lengths (m) and angles
/// (rad); from TOML (`xtask play --robot dual-arm --baseline FILE`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct BaselineConfig {
    /// Stop tilting when the box's pitch passes this, rad (47 deg).
    pub tilt_target: f64,
    /// How far the ball's centre sits inside the end face: the press, m (0.02).
    pub push_depth: f64,
    /// Contact height below the box's top edge, m (0.015).
    pub contact_below_top: f64,
    /// Where along the box the ball pushes, from its centre, m (0; negative
    /// keeps it in front of a wall that ends before the box's +x end).
    pub push_x: f64,
    /// Arc speed, rad/s (0.3), and how far it may lead the measured pitch (0.1 rad).
    pub tilt_rate: f64,
    pub tilt_lead: f64,
    /// Where the fingers close along the box's long axis, from its +x end
    /// (0.035), and across its width towards the raised end (0.03).
    pub grasp_inset: f64,
    pub grasp_towards_top: f64,
    /// The approach's tilt from the box's long axis towards its plane's
    /// downhill direction, rad (1.0): from above, where the arm reaches.
    pub approach_tilt: f64,
    /// Lift height, m (0.10), and how long each grasp phase lasts, s.
    pub lift: f64,
    /// Closing force per finger while lifting and holding, N (0: position
    /// control only; 20 and 40 N made the box move more in the hand).
    pub grip_force: f64,
    pub approach_s: f64,
    pub insert_s: f64,
    pub close_s: f64,
    pub lift_s: f64,
}

impl Default for BaselineConfig {
    fn default() -> Self {
        Self {
            tilt_target: 47f64.to_radians(),
            push_depth: 0.02,
            contact_below_top: 0.015,
            push_x: 0.0,
            tilt_rate: 0.3,
            tilt_lead: 0.1,
            grasp_inset: 0.035,
            grasp_towards_top: 0.03,
            approach_tilt: 0.0,
            lift: 0.10,
            grip_force: 0.0,
            approach_s: 2.5,
            insert_s: 1.5,
            close_s: 0.8,
            lift_s: 1.5,
        }
    }
}

impl BaselineConfig {
    pub fn validate(&self) -> Result<(), crate::SimError> {
        let check = |field: &str, v, lo, hi| crate::SimError::check_range(format!("baseline.{field}"), v, lo, hi);
        check("tilt_target", self.tilt_target, 0.1, 1.4)?;
        check("push_depth", self.push_depth, 0.0, 0.05)?;
        check("contact_below_top", self.contact_below_top, 0.0, 0.05)?;
        check("push_x", self.push_x, -0.2, 0.2)?;
        check("tilt_rate", self.tilt_rate, 0.01, 3.0)?;
        check("tilt_lead", self.tilt_lead, 0.0, 1.0)?;
        check("grasp_inset", self.grasp_inset, 0.0, 0.1)?;
        check("grasp_towards_top", self.grasp_towards_top, -0.1, 0.1)?;
        check("approach_tilt", self.approach_tilt, -1.6, 1.6)?;
        check("lift", self.lift, 0.0, 0.5)?;
        check("grip_force", self.grip_force, 0.0, 70.0)?;
        for (f, v) in [
            ("approach_s", self.approach_s),
            ("insert_s", self.insert_s),
            ("close_s", self.close_s),
            ("lift_s", self.lift_s),
        ] {
            check(f, v, 0.05, 20.0)?;
        }
        check("approach_s", self.approach_s, 0.6, 20.0)
    }
}

/// Where the controller is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Reach,
    Tilt,
    Approach,
    Insert,
    Close,
    Lift,
    Hold,
}

/// A tool-point target of one arm in the world, and the finger opening
/// (each finger's travel, m: left, right) for the grasp arm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToolTarget {
    pub pose: Isometry3<f64>,
    pub fingers: [f64; 2],
}

#[derive(Debug)]
pub struct BaselineDualArm {
    config: BaselineConfig,
    cell: CellConfig,
    phase: Phase,
    /// Time in the current phase, s.
    t: f64,
    theta: f64,
    /// The grasp pose, fixed when the approach starts.
    grasp: Option<Isometry3<f64>>,
    down: UnitQuaternion<f64>,
    /// The grasp arm's ready tool pose in its base frame (where it waits).
    grasp_ready: Isometry3<f64>,
    /// The box's x, read each step (the arc lies in its y-z plane).
    x: f64,
}

pub(crate) fn iso(p: &Pose) -> Isometry3<f64> {
    let (t, r) = (p.translation, p.rotation);
    let q = rapier3d::prelude::nalgebra::Quaternion::new(r.w as f64, r.x as f64, r.y as f64, r.z as f64);
    Isometry3::from_parts(Translation3::new(t.x as f64, t.y as f64, t.z as f64), UnitQuaternion::new_normalize(q))
}

impl BaselineDualArm {
    pub fn new(pregrasp: &ArmModel, grasp: &ArmModel, cell: &CellConfig, config: BaselineConfig) -> Self {
        let down = pregrasp.forward(&pregrasp.ready()).rotation;
        let grasp_ready = grasp.forward(&grasp.ready());
        Self {
            config,
            cell: cell.clone(),
            phase: Phase::Reach,
            t: 0.0,
            theta: 0.0,
            grasp: None,
            down,
            grasp_ready,
            x: cell.box_x,
        }
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The pregrasp ball's target: on the arc about the box's top edge at
    /// the wall, `theta` up from flat, `back` m away from the face.
    fn push_point(&self, theta: f64, back: f64) -> Isometry3<f64> {
        let c = &self.cell;
        let extent = c.object_extent();
        let (qy, qz) = (c.wall_y, extent[2]);
        let (ly, lz) = (-(extent[1] + 0.025 - self.config.push_depth + back), -self.config.contact_below_top);
        let y = qy + ly * theta.cos() + lz * theta.sin();
        let z = qz - ly * theta.sin() + lz * theta.cos();
        let x = self.x + self.config.push_x;
        Isometry3::from_parts(Translation3::new(x, y, z), self.down)
    }

    /// The next targets of both arms, from the cell's state (25 Hz).
    pub fn targets(&mut self, cell: &Cell) -> [ToolTarget; 2] {
        let dt = 1.0 / 25.0;
        self.t += dt;
        let box_pose = iso(&cell.object_pose());
        self.x = box_pose.translation.x;
        let pitch = cell.object_pitch();
        let open = 0.04;
        let grasp_rest = self.grasp_rest(cell);
        let next = |p: Phase, me: &mut Self| {
            me.phase = p;
            me.t = 0.0;
        };
        let pregrasp = self.pusher(pitch, &box_pose, true);
        let c = self.config;
        // Until the fingers close, the grasp follows the box.
        if matches!(self.phase, Phase::Approach | Phase::Insert | Phase::Close) {
            self.grasp = Some(self.grasp_pose(&box_pose));
        }
        let grasp = match (self.phase, self.grasp) {
            (Phase::Approach, Some(g)) => {
                // In a straight line (and a slerp) from the waiting pose to
                // 10 cm out along the approach, smoothly.
                // (The last 0.5 s holds still, so the arm settles before going in.)
                let s = smooth(self.t / (c.approach_s - 0.5));
                let out = g * Isometry3::translation(0.0, 0.0, -0.10);
                let from = self.grasp_rest(cell);
                if self.t >= c.approach_s {
                    next(Phase::Insert, self);
                }
                let p = from.translation.vector.lerp(&out.translation.vector, s);
                let r = from.rotation.slerp(&out.rotation, s);
                ToolTarget { pose: Isometry3::from_parts(Translation3::from(p), r), fingers: [open; 2] }
            }
            (Phase::Insert, Some(g)) => {
                let s = smooth(self.t / c.insert_s);
                if s >= 1.0 {
                    next(Phase::Close, self);
                }
                ToolTarget { pose: g * Isometry3::translation(0.0, 0.0, -0.10 * (1.0 - s)), fingers: [open; 2] }
            }
            (Phase::Close, Some(g)) => {
                let s = (self.t / c.close_s).min(1.0);
                if s >= 1.0 {
                    next(Phase::Lift, self);
                }
                ToolTarget { pose: g, fingers: [open * (1.0 - s); 2] }
            }
            (Phase::Lift, Some(g)) => {
                let s = (self.t / c.lift_s).min(1.0);
                if s >= 1.0 {
                    next(Phase::Hold, self);
                }
                let up = Translation3::from(g.translation.vector + Vector3::new(0.0, 0.0, c.lift * s));
                ToolTarget { pose: Isometry3::from_parts(up, g.rotation), fingers: [0.0; 2] }
            }
            (Phase::Hold, Some(g)) => {
                let up = Translation3::from(g.translation.vector + Vector3::new(0.0, 0.0, c.lift));
                ToolTarget { pose: Isometry3::from_parts(up, g.rotation), fingers: [0.0; 2] }
            }
            _ => ToolTarget { pose: grasp_rest, fingers: [open; 2] },
        };
        [ToolTarget { pose: pregrasp, fingers: [0.0; 2] }, grasp]
    }

    /// The pregrasp arm's target when it only tilts the box and then holds
    /// it there, never handing over (the grasp env's scripted partner).
    pub fn pusher_target(&mut self, cell: &Cell) -> Isometry3<f64> {
        self.t += 1.0 / 25.0;
        let box_pose = iso(&cell.object_pose());
        self.x = box_pose.translation.x;
        self.pusher(cell.object_pitch(), &box_pose, false)
    }

    /// The pusher's phases; with `hand_over`, the tilt's end starts the grasp.
    fn pusher(&mut self, pitch: f64, box_pose: &Isometry3<f64>, hand_over: bool) -> Isometry3<f64> {
        let dt = 1.0 / 25.0;
        match self.phase {
            Phase::Reach => {
                let s = (self.t / 1.0).min(1.0);
                if s >= 1.0 {
                    self.phase = Phase::Tilt;
                    self.t = 0.0;
                }
                self.push_point(0.0, 0.05 * (1.0 - s))
            }
            Phase::Tilt | Phase::Approach | Phase::Insert | Phase::Close => {
                // The arc leads the box by at most `tilt_lead` and stops just past the target.
                let c = self.config;
                let rate = if pitch > c.tilt_target - 0.2 { c.tilt_rate / 3.0 } else { c.tilt_rate };
                self.theta = (self.theta + rate * dt).min(pitch + c.tilt_lead).min(c.tilt_target + 0.03);
                if hand_over && self.phase == Phase::Tilt && pitch >= c.tilt_target {
                    self.grasp = Some(self.grasp_pose(box_pose));
                    self.phase = Phase::Approach;
                    self.t = 0.0;
                }
                self.push_point(self.theta, 0.0)
            }
            Phase::Lift | Phase::Hold => self.push_point(self.theta, 0.06),
        }
    }

    /// Where the pusher starts: 3 cm off the middle of the box's free face
    /// on the nominal cell, the centre of the pregrasp policy's actions.
    pub fn pusher_start(&self) -> Isometry3<f64> {
        let mut at = self.push_point(0.0, 0.03);
        at.translation.x = 0.0;
        at
    }

    /// The grasp arm's waiting pose: its ready pose, in the world.
    fn grasp_rest(&self, cell: &Cell) -> Isometry3<f64> {
        iso(&cell.base_pose(Side::Grasp)) * self.grasp_ready
    }

    /// Fingertips between the box's faces near its +x end, approaching
    /// in the box's plane (its -x axis tilted by `approach_tilt` towards
    /// +y, downhill), the fingers closing along its thickness.
    pub fn grasp_pose(&self, box_pose: &Isometry3<f64>) -> Isometry3<f64> {
        let c = &self.cell;
        let local =
            Vector3::new(c.object_extent()[0] / 2.0 - self.config.grasp_inset, -self.config.grasp_towards_top, 0.0);
        let p = box_pose * rapier3d::prelude::nalgebra::Point3::from(local);
        let r = box_pose.rotation;
        let b = self.config.approach_tilt;
        let z = r * Vector3::new(-b.cos(), b.sin(), 0.0);
        // Fingers along the box's -z: of the two rolls this one lies inside
        // the wrist's range from the grasp arm's side.
        let y = r * -Vector3::z();
        let x = y.cross(&z);
        let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
        Isometry3::from_parts(Translation3::from(p.coords), UnitQuaternion::from_rotation_matrix(&rot))
    }
}

/// 0 to 1 with zero slope at both ends (a smoothstep), clamped.
fn smooth(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

/// Joint targets for tool targets: IK from the arm's current positions,
/// in the arm's base frame, warm-started by the last solution.
#[derive(Debug)]
pub struct ToolMapper {
    q: [[f64; ARM_JOINTS]; 2],
    ik: [IkConfig; 2],
}

impl ToolMapper {
    pub fn new(pregrasp: &ArmModel, grasp: &ArmModel) -> Self {
        // For the grasp arm, a null-space pull keeps its elbow where it
        // started, so successive solutions on its long approach do not drift
        // apart faster than the joints follow. The pusher's short arc needs none.
        let pusher = IkConfig { max_iterations: 50, ..IkConfig::default() };
        let ik = [pusher, IkConfig { rest_gain: 0.2, ..pusher }];
        Self { q: [pregrasp.ready(), grasp.ready()], ik }
    }

    /// Both arms' joint targets (7, then 7 + 2 fingers) for `targets`;
    /// returns the worst tool-point position error IK left, m.
    pub fn joint_targets(
        &mut self,
        models: [&ArmModel; 2],
        cell: &Cell,
        targets: &[ToolTarget; 2],
        out: &mut Vec<f64>,
    ) -> f64 {
        out.clear();
        let mut worst = 0.0f64;
        for (i, (side, model)) in [(Side::Pregrasp, models[0]), (Side::Grasp, models[1])].into_iter().enumerate() {
            let base = iso(&cell.base_pose(side));
            let r = model.inverse(&(base.inverse() * targets[i].pose), &self.q[i], &self.ik[i]);
            worst = worst.max(r.position_error);
            self.q[i] = r.q;
            out.extend_from_slice(&r.q);
            if model.fingers().is_some() {
                out.extend(targets[i].fingers);
            }
        }
        worst
    }
}
