//! `BaselineDualArm`: a model-based controller of the cell, through the
//! same interface the policies use (tool-point poses, mapped to joint
//! targets by IK at 25 Hz). It proves the task solvable and gives each
//! expert a reference:
//!
//! 1. Tilt (the pregrasp arm): the rubber ball presses the box's free end
//!    face towards the wall, just below its top edge, and follows the face
//!    as the box would turn with its wall-side bottom edge on the table
//!    (sliding out from the wall) and its top edge on the wall (sliding
//!    down it). The commanded pitch leads the measured one, so friction
//!    lifts the free end, until `tilt_target`; then it holds.
//! 2. Grasp (the grasp arm): with the box held up, the hand comes in at the
//!    raised edge, fingers straddling the 4 cm thickness near the box's
//!    middle (so the box's weight gives little torque about the pinch),
//!    closes, and lifts; the pregrasp arm backs off once the fingers hold.
//!    That path goes through the pusher's wrist; `GraspAt::NearEnd` takes
//!    the box at its +x end instead, beside the pusher
//!    (`configs/dual_arm/baseline/near_end.toml`).

use rapier3d::prelude::nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

use super::cell::{Cell, Side};
use super::cell_config::CellConfig;
use super::model::{ARM_JOINTS, ArmModel, IkConfig};

/// The pusher's ball radius, m (`pregrasp_ee_tip` in the URDF).
const BALL_RADIUS: f64 = 0.025;

/// What the controller does, with its timing (s), lengths (m) and angles
/// (rad); from TOML (`xtask play --robot dual-arm --baseline FILE`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct BaselineConfig {
    /// The pitch the pusher holds the box at, rad (50 deg); the grasp
    /// starts once the box is within `hand_over_margin` of it (0.05 rad).
    pub tilt_target: f64,
    pub hand_over_margin: f64,
    /// How far the ball's centre sits inside the end face: the press, m (0.02).
    pub push_depth: f64,
    /// Contact height below the box's top edge, m (0.015).
    pub contact_below_top: f64,
    /// Where along the box the ball pushes, from its centre, m (0: an
    /// off-centre push of 2 or 4 cm turns the box along the wall and tilts
    /// 5 of 21 cells, against 11 from the centre).
    pub push_x: f64,
    /// The pusher's rod leans from vertical about the world's y axis, rad
    /// (positive towards its own base; -0.3 tilts 21 of 21 cells past 45 deg
    /// where a vertical rod tilts 11).
    pub pusher_lean: f64,
    /// How long the pusher's first reach moves from its ready pose to 5 cm
    /// off the box, s (0: the target jumps there at once, and the arm swings
    /// out on its way; 0.6 keeps its wrist clear of the waiting hand above
    /// the torus). The pusher's posture in the tilt depends on this path
    /// (IK starts from the current joints), so the box's tuned hand-over
    /// keeps 0.
    pub first_reach_s: f64,
    /// How many times the pusher may start the tilt (3): the box falling
    /// back off the ball starts it again.
    pub tries: usize,
    /// Arc speed, rad/s (0.3), and how far the commanded pitch may lead
    /// the measured one (0.1 rad).
    pub tilt_rate: f64,
    pub tilt_lead: f64,
    /// Where the hand takes the box (`RaisedEdge`).
    pub grasp_at: GraspAt,
    /// Where the fingers close: with `RaisedEdge` along the box's length
    /// from its centre (0.01), with `NearEnd` across the box from its
    /// raised edge (0.035); and how deep the fingertips reach past the edge
    /// they come over (0.03; `NearEnd` 0.07, where the palm, 4.5 cm behind
    /// the fingertips, bears on the box's end).
    pub grasp_x: f64,
    pub grasp_depth: f64,
    /// Once the fingers are closed, how long the hand holds the box still
    /// while the pusher backs off, before the lift, s (0).
    pub hand_off_s: f64,
    /// Lift height, m (0.10), and how long each grasp phase lasts, s.
    pub lift: f64,
    /// Closing force per finger while lifting and holding, N (0: position
    /// control only).
    pub grip_force: f64,
    pub approach_s: f64,
    pub insert_s: f64,
    pub close_s: f64,
    pub lift_s: f64,
}

impl Default for BaselineConfig {
    fn default() -> Self {
        Self {
            tilt_target: 50f64.to_radians(),
            hand_over_margin: 0.05,
            push_depth: 0.02,
            contact_below_top: 0.015,
            push_x: 0.0,
            pusher_lean: -0.3,
            first_reach_s: 0.0,
            tries: 3,
            tilt_rate: 0.3,
            tilt_lead: 0.1,
            grasp_at: GraspAt::RaisedEdge,
            grasp_x: 0.01,
            grasp_depth: 0.03,
            hand_off_s: 0.0,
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
    pub fn validate(&self) -> Result<(), crate::error::SimError> {
        let check =
            |field: &str, v, lo, hi| crate::error::SimError::check_range(format!("baseline.{field}"), v, lo, hi);
        check("tilt_target", self.tilt_target, 0.1, 1.4)?;
        check("hand_over_margin", self.hand_over_margin, 0.0, 0.5)?;
        check("push_depth", self.push_depth, 0.0, 0.05)?;
        check("contact_below_top", self.contact_below_top, 0.0, 0.05)?;
        check("push_x", self.push_x, -0.2, 0.2)?;
        check("pusher_lean", self.pusher_lean, -1.2, 1.2)?;
        check("first_reach_s", self.first_reach_s, 0.0, 5.0)?;
        check("tilt_rate", self.tilt_rate, 0.01, 3.0)?;
        check("tilt_lead", self.tilt_lead, 0.0, 1.0)?;
        check("grasp_x", self.grasp_x, -0.1, 0.1)?;
        check("grasp_depth", self.grasp_depth, -0.02, 0.10)?;
        check("lift", self.lift, 0.0, 0.5)?;
        check("hand_off_s", self.hand_off_s, 0.0, 5.0)?;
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

/// Which edge of the tilted box the hand comes over.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspAt {
    /// The raised (free) edge, near the box's middle, coming down across
    /// the box towards the wall: where the pusher's ball is.
    RaisedEdge,
    /// The box's +x end (the grasp arm's side), coming in along the box,
    /// fingers near the raised edge: beside the pusher.
    NearEnd,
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
    /// The commanded pitch, rad.
    theta: f64,
    /// The highest pitch of this try, rad, and the tries so far.
    best_pitch: f64,
    tries: usize,
    /// The grasp pose, followed until the fingers close, then fixed.
    grasp: Option<Isometry3<f64>>,
    /// Where the pusher backs off to once the hand holds the box.
    retreat: Option<Isometry3<f64>>,
    down: UnitQuaternion<f64>,
    /// The grasp arm's ready tool pose in its base frame (where it waits).
    grasp_ready: Isometry3<f64>,
    /// The pusher's ready tool pose in its base frame, and in the world
    /// while its first reach runs (`first_reach_s`).
    pusher_ready: Isometry3<f64>,
    reach_from: Option<Isometry3<f64>>,
}

pub(crate) fn iso(p: &Pose) -> Isometry3<f64> {
    let (t, r) = (p.translation, p.rotation);
    let q = rapier3d::prelude::nalgebra::Quaternion::new(r.w as f64, r.x as f64, r.y as f64, r.z as f64);
    Isometry3::from_parts(Translation3::new(t.x as f64, t.y as f64, t.z as f64), UnitQuaternion::new_normalize(q))
}

/// The box of `cell` at rest against the wall (its start), or tilted by
/// `pitch` rad the way the pusher tilts it: free end up, the wall-side
/// bottom edge on the table and the top edge against the wall.
pub fn tilted_box_pose(cell: &CellConfig, pitch: f64) -> Isometry3<f64> {
    let [_, by, bz] = cell.object_extent().map(|s| s / 2.0);
    let (s, c) = pitch.sin_cos();
    // The bottom edge at the wall slides out by 2 bz sin(pitch); the centre
    // sits at (-by, bz) from that edge in the box's turned frame.
    let edge_y = cell.wall_y - 2.0 * bz * s;
    let y = edge_y - by * c + bz * s;
    let z = by * s + bz * c;
    let turn = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -pitch);
    Isometry3::from_parts(Translation3::new(cell.box_x, y, z), turn)
}

impl BaselineDualArm {
    pub fn new(pregrasp: &ArmModel, grasp: &ArmModel, cell: &CellConfig, config: BaselineConfig) -> Self {
        let lean = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -config.pusher_lean);
        let down = lean * pregrasp.forward(&pregrasp.ready()).rotation;
        let grasp_ready = grasp.forward(&grasp.ready());
        let pusher_ready = pregrasp.forward(&pregrasp.ready());
        Self {
            config,
            cell: cell.clone(),
            phase: Phase::Reach,
            t: 0.0,
            theta: 0.0,
            best_pitch: 0.0,
            tries: 1,
            grasp: None,
            retreat: None,
            down,
            grasp_ready,
            pusher_ready,
            reach_from: None,
        }
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Skips the tilt: the hand starts its approach now (the grasp task's
    /// scripted hand, with the box already held up by another pusher).
    pub fn start_grasp(&mut self) {
        (self.phase, self.t) = (Phase::Approach, 0.0);
    }

    /// The ball's target on the free end face of the box at `box_pose`,
    /// `back` m off the press.
    fn push_point(&self, box_pose: &Isometry3<f64>, back: f64) -> Isometry3<f64> {
        let c = &self.config;
        let [_, by, bz] = self.cell.object_extent().map(|s| s / 2.0);
        let local = Point3::new(c.push_x, -(by + BALL_RADIUS - c.push_depth + back), bz - c.contact_below_top);
        let p = box_pose * local;
        Isometry3::from_parts(Translation3::from(p.coords), self.down)
    }

    /// The box as the tilt should have it at the commanded pitch: on the
    /// wall and the table, at the measured box's x. The press is planned on
    /// this rather than on the measured box, so that it pushes the box back
    /// against the wall when it slides off.
    fn planned_box(&self, measured: &Isometry3<f64>) -> Isometry3<f64> {
        let mut planned = tilted_box_pose(&self.cell, self.theta);
        planned.translation.x = measured.translation.x;
        planned
    }

    /// The next targets of both arms, from the cell's state (25 Hz).
    pub fn targets(&mut self, cell: &Cell) -> [ToolTarget; 2] {
        let dt = 1.0 / 25.0;
        let c = self.config;
        self.t += dt;
        let box_pose = iso(&cell.object_pose());
        let pitch = cell.object_pitch();
        self.start_reach(cell);
        let open = 0.04;
        let grasp_rest = self.grasp_rest(cell);
        let next = |p: Phase, me: &mut Self| {
            me.phase = p;
            me.t = 0.0;
        };
        let pregrasp = self.pusher(pitch, &box_pose, true);
        // The grasp pose follows the box until the fingers have closed; coming
        // in along the box (`NearEnd`), only until they start to close: the
        // palm bears on the box's end, and a pose that followed the box then
        // would push it on along the wall (12 cm in some cells).
        let follow = match self.phase {
            Phase::Approach | Phase::Insert => true,
            Phase::Close => c.grasp_at == GraspAt::RaisedEdge,
            _ => false,
        };
        if follow {
            self.grasp = Some(self.grasp_pose(&box_pose));
        }
        let grasp = match (self.phase, self.grasp) {
            (Phase::Approach, Some(g)) => {
                // In a straight line (and a slerp) from the waiting pose to
                // 10 cm out along the approach, smoothly; the last 0.5 s
                // holds still, so the arm settles before going in.
                let s = smooth(self.t / (c.approach_s - 0.5));
                let out = g * Isometry3::translation(0.0, 0.0, -0.10);
                if self.t >= c.approach_s {
                    next(Phase::Insert, self);
                }
                let (p, r) = if c.grasp_at == GraspAt::NearEnd {
                    // Turned 10 cm further out (+x) and 5 cm up first, then
                    // onto the line: the fingertips never sweep over the box's
                    // end or the pusher's wrist.
                    let above = out.translation.vector + Vector3::new(0.10, 0.0, 0.05);
                    let (s1, s2) = ((s / 0.7).min(1.0), ((s - 0.7) / 0.3).max(0.0));
                    let p = grasp_rest.translation.vector.lerp(&above, smooth(s1));
                    (p.lerp(&out.translation.vector, smooth(s2)), grasp_rest.rotation.slerp(&out.rotation, smooth(s1)))
                } else {
                    let p = grasp_rest.translation.vector.lerp(&out.translation.vector, s);
                    (p, grasp_rest.rotation.slerp(&out.rotation, s))
                };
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
                let s = smooth((self.t - c.hand_off_s) / c.lift_s);
                if self.t >= c.hand_off_s + c.lift_s {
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
        self.start_reach(cell);
        self.pusher(cell.object_pitch(), &box_pose, false)
    }

    /// At the first step, with `first_reach_s`, where the pusher's first
    /// reach starts from.
    fn start_reach(&mut self, cell: &Cell) {
        if self.config.first_reach_s > 0.0 && self.phase == Phase::Reach && self.tries == 1 && self.reach_from.is_none()
        {
            self.reach_from = Some(iso(&cell.base_pose(Side::Pregrasp)) * self.pusher_ready);
        }
    }

    /// The pusher's phases; with `hand_over`, the tilt's end starts the grasp.
    fn pusher(&mut self, pitch: f64, box_pose: &Isometry3<f64>, hand_over: bool) -> Isometry3<f64> {
        let c = self.config;
        match self.phase {
            Phase::Reach => {
                // The first reach may first move from the ready pose to 5 cm
                // off the face in `first_reach_s`; every reach then closes in
                // over 1 s, along the face's normal.
                let lead = if self.tries == 1 && self.reach_from.is_some() { c.first_reach_s } else { 0.0 };
                let s = smooth((self.t - lead) / 1.0);
                if self.t >= lead + 1.0 {
                    self.phase = Phase::Tilt;
                    self.t = 0.0;
                }
                let to = self.push_point(&self.planned_box(box_pose), 0.05 * (1.0 - s));
                match self.reach_from.filter(|_| self.t < lead) {
                    Some(from) => {
                        let s = smooth(self.t / lead);
                        Isometry3::from_parts(
                            Translation3::from(from.translation.vector.lerp(&to.translation.vector, s)),
                            from.rotation.slerp(&to.rotation, s),
                        )
                    }
                    _ => to,
                }
            }
            Phase::Tilt | Phase::Approach | Phase::Insert | Phase::Close => {
                // The arc leads the box by at most `tilt_lead`, slows near
                // the target and stops there.
                self.best_pitch = self.best_pitch.max(pitch);
                if self.phase == Phase::Tilt
                    && self.best_pitch > 0.15
                    && pitch < self.best_pitch - 0.15
                    && self.tries < c.tries
                {
                    // The box slipped off the ball and fell back: again, from 5 cm off.
                    self.tries += 1;
                    (self.phase, self.t, self.theta, self.best_pitch) = (Phase::Reach, 0.0, 0.0, 0.0);
                    return self.push_point(&self.planned_box(box_pose), 0.05);
                }
                let rate = if pitch > c.tilt_target - 0.2 { c.tilt_rate / 3.0 } else { c.tilt_rate };
                self.theta = (self.theta + rate / 25.0).min(pitch + c.tilt_lead).min(c.tilt_target);
                if hand_over && self.phase == Phase::Tilt && pitch >= c.tilt_target - c.hand_over_margin {
                    self.grasp = Some(self.grasp_pose(box_pose));
                    self.phase = Phase::Approach;
                    self.t = 0.0;
                }
                self.push_point(&self.planned_box(box_pose), 0.0)
            }
            Phase::Lift | Phase::Hold => {
                // Back off from where it held: away from the wall and down,
                // out of the way of the box going up in the hand (`NearEnd`:
                // towards its own base too, and not down, clear of the hand
                // beside it).
                if self.retreat.is_none() {
                    let held = self.push_point(&self.planned_box(box_pose), 0.0);
                    let away = if c.grasp_at == GraspAt::NearEnd {
                        Vector3::new(-0.15, -0.10, 0.03)
                    } else {
                        Vector3::new(0.0, -0.10, 0.0)
                    };
                    let mut p = held.translation.vector + away;
                    p.z = (p.z - 0.03).max(0.05);
                    self.retreat = Some(Isometry3::from_parts(Translation3::from(p), held.rotation));
                }
                self.retreat.expect("set above")
            }
        }
    }

    /// Where the pusher starts: 3 cm off the box's free face, in the
    /// middle, on the nominal cell: the centre of the pregrasp policy's actions.
    pub fn pusher_start(&self) -> Isometry3<f64> {
        let mut at = self.push_point(&tilted_box_pose(&self.cell, 0.0), 0.03);
        at.translation.x = 0.0;
        at
    }

    /// The grasp arm's waiting pose: its ready pose, in the world.
    fn grasp_rest(&self, cell: &Cell) -> Isometry3<f64> {
        iso(&cell.base_pose(Side::Grasp)) * self.grasp_ready
    }

    /// The fingers closing along the box's thickness, fingertips
    /// `grasp_depth` past the edge they come over: with `RaisedEdge`
    /// `grasp_x` from the box's middle, approaching across it towards the
    /// wall (its +y axis); with `NearEnd` `grasp_x` from the raised edge,
    /// approaching along it from its +x end (its -x axis).
    pub fn grasp_pose(&self, box_pose: &Isometry3<f64>) -> Isometry3<f64> {
        let c = &self.config;
        let [bx, by, _] = self.cell.object_extent().map(|s| s / 2.0);
        // The tool point sits 5 mm inside the fingertips.
        let (at, approach) = match c.grasp_at {
            GraspAt::RaisedEdge => (Point3::new(c.grasp_x, -by + c.grasp_depth - 0.005, 0.0), Vector3::y()),
            GraspAt::NearEnd => (Point3::new(bx - c.grasp_depth + 0.005, -by + c.grasp_x, 0.0), -Vector3::x()),
        };
        let p = box_pose * at;
        let r = box_pose.rotation;
        let z = r * approach;
        // Of the two rolls this one keeps IK inside the wrist's range from
        // the grasp arm's side, for either approach.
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
