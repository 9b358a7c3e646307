//! `DualArmEnv`: the pregrasp, grasp and cooperative tasks behind mes-env's
//! `Env` trait. An action is end-effector poses (section 3.2.1) as offsets
//! from the task's nominal poses, mapped to joint targets by IK at 25 Hz
//! and tracked by the 400 Hz PD loop ([`ArmControl`]).

use std::sync::Arc;

use mes_env::{BoxSpace, Catalogue, Env, ObsLayout, Step};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rapier3d::prelude::nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::baseline::{BaselineDualArm, Phase, ToolMapper, ToolTarget, iso, tilted_box_pose};
use super::catalogue;
use super::cell::{Cell, Side};
use super::control::ArmControl;
use super::env_config::{DualArmConfig, GraspStart};
use super::model::{ARM_JOINTS, ArmModel};
use super::randomisation::CellRanges;
use super::rollout::ready_cell;
use super::task::{DualArmMeasurement, DualArmReward, DualArmTargets, DualArmTask};
use crate::episode::Episode;
use crate::error::SimError;

/// The fingers' travel when open, m.
const OPEN: f64 = 0.04;
/// The grasp task's scripted tilt gives up after this long, s.
const TILT_TIMEOUT_S: f64 = 6.0;

/// The env; see [`DualArmConfig`] and [`DualArmTask`].
pub struct DualArmEnv {
    config: DualArmConfig,
    models: Arc<[ArmModel; 2]>,
    reward: DualArmReward,
    targets: DualArmTargets,
    layout: ObsLayout,
    obs_space: BoxSpace,
    action_space: BoxSpace,
    /// The episode's world, control loop, IK and scripted partner.
    cell: Cell,
    control: ArmControl,
    mapper: ToolMapper,
    partner: BaselineDualArm,
    /// On the grasp task, the baseline's hand from the approach on: the
    /// scripted grasp (`scripted_action`); its own pusher is not used.
    grasper: BaselineDualArm,
    /// Action centres: the pusher's start and the grasp pose on the nominal
    /// box tilted to `theta_d` (world).
    nominal: [Isometry3<f64>; 2],
    /// Each tool point at the ready pose, world (subtracted in observations).
    ready_tool: [Vector3<f64>; 2],
    prev_tool: [Vector3<f64>; 2],
    /// Both tool poses at the last measurement (`s_t` of the next step).
    tools: [Isometry3<f64>; 2],
    object_start: Vector3<f64>,
    rng: ChaCha8Rng,
    noise_rng: ChaCha8Rng,
    m: DualArmMeasurement,
    episode: Episode,
    action: Vec<f64>,
    joint_targets: Vec<f64>,
    full: Vec<f64>,
    ik_error: f64,
}

impl std::fmt::Debug for DualArmEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DualArmEnv")
            .field("task", &self.config.task)
            .field("steps", &self.episode.steps)
            .finish_non_exhaustive()
    }
}

/// The pose `nominal` moved by `a` (3 position, 3 rotation-vector, in
/// [-1, 1]) of `ranges`.
fn pose_from_action(nominal: &Isometry3<f64>, a: &[f64], config: &DualArmConfig) -> Isometry3<f64> {
    let (dp, dr) = (config.action.position_m, config.action.rotation_rad);
    let p = nominal.translation.vector + Vector3::new(a[0], a[1], a[2]) * dp;
    let r = UnitQuaternion::from_scaled_axis(Vector3::new(a[3], a[4], a[5]) * dr) * nominal.rotation;
    Isometry3::from_parts(Translation3::from(p), r)
}

/// The inverse of [`pose_from_action`], clamped to [-1, 1].
fn action_from_pose(nominal: &Isometry3<f64>, pose: &Isometry3<f64>, config: &DualArmConfig, out: &mut [f32]) {
    let (dp, dr) = (config.action.position_m, config.action.rotation_rad);
    let p = (pose.translation.vector - nominal.translation.vector) / dp;
    let r = (pose.rotation * nominal.rotation.inverse()).scaled_axis() / dr;
    for (o, v) in out.iter_mut().zip(p.iter().chain(r.iter())) {
        *o = v.clamp(-1.0, 1.0) as f32;
    }
}

fn quat(q: &UnitQuaternion<f64>) -> [f64; 4] {
    // q and -q are one rotation: keep w >= 0 so the observation is continuous near identity.
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    [s * q.w, s * q.i, s * q.j, s * q.k]
}

impl DualArmEnv {
    /// Reads the arm URDFs and the reward; fails naming the file and field.
    pub fn new(config: DualArmConfig) -> Result<Self, SimError> {
        config.validate()?;
        let dir = config.assets_dir();
        let models =
            Arc::new([ArmModel::load(dir.join("panda_pregrasp.urdf"))?, ArmModel::load(dir.join("panda_grasp.urdf"))?]);
        let reward = DualArmReward::load(&config.reward)?;
        let targets = DualArmTargets { pitch: config.pitch_target_deg.to_radians(), lift: config.lift_target_m };
        let layout = catalogue::layout(config.task.action_dim());
        let obs_space = catalogue::space(&layout);
        let n = config.task.action_dim();
        let action_space = BoxSpace::uniform(n, -1.0, 1.0)?;
        let [pre, grasp] = &*models;
        let (cell, control) = ready_cell(pre, grasp, &config.cell)?;
        let partner = BaselineDualArm::new(pre, grasp, &config.cell, config.baseline);
        let nominal = [partner.pusher_start(), nominal_grasp(&partner, &config)];
        let grasper = BaselineDualArm::new(pre, grasp, &config.cell, config.baseline);
        let ready_tool = [Side::Pregrasp, Side::Grasp].map(|side| {
            let m = &models[side as usize];
            (iso(&cell.base_pose(side)) * m.forward(&m.ready())).translation.vector
        });
        let n_terms = reward.names().len();
        let dim = layout.dim();
        let max_steps = (config.episode_s * 25.0).round() as usize;
        Ok(Self {
            mapper: ToolMapper::new(pre, grasp),
            partner,
            grasper,
            cell,
            control,
            nominal,
            ready_tool,
            prev_tool: ready_tool,
            tools: [Isometry3::identity(); 2],
            object_start: Vector3::zeros(),
            rng: ChaCha8Rng::seed_from_u64(0),
            noise_rng: ChaCha8Rng::seed_from_u64(1),
            m: DualArmMeasurement::default(),
            episode: Episode::new(max_steps, n_terms, dim),
            action: vec![0.0; config.task.action_dim()],
            joint_targets: Vec::new(),
            full: vec![0.0; dim],
            ik_error: 0.0,
            layout,
            obs_space,
            action_space,
            targets,
            reward,
            models,
            config,
        })
    }

    pub fn config(&self) -> &DualArmConfig {
        &self.config
    }

    pub fn cell(&self) -> &Cell {
        &self.cell
    }

    /// For tests that break the physics on purpose.
    #[cfg(test)]
    pub(crate) fn cell_mut(&mut self) -> &mut Cell {
        &mut self.cell
    }

    pub fn measurement(&self) -> &DualArmMeasurement {
        &self.m
    }

    /// The larger tool-point error IK left at the last step, m.
    pub fn ik_error(&self) -> f64 {
        self.ik_error
    }

    /// The action centres (pusher, grasp), world.
    pub fn nominal_poses(&self) -> &[Isometry3<f64>; 2] {
        &self.nominal
    }

    /// The most a step can earn.
    pub fn max_reward(&self) -> f64 {
        self.reward.max_total()
    }

    pub fn term_names(&self) -> &[Arc<str>] {
        self.reward.names()
    }

    /// Each arm's tool pose in the world, from the true joint positions.
    fn tool_poses(&self) -> [Isometry3<f64>; 2] {
        [Side::Pregrasp, Side::Grasp].map(|side| {
            let model = &self.models[side as usize];
            let (mut q, mut v) = ([0.0; ARM_JOINTS + 2], [0.0; ARM_JOINTS + 2]);
            self.cell.arm_state(side, &mut q, &mut v);
            let arm: [f64; ARM_JOINTS] = q[..ARM_JOINTS].try_into().expect("7 joints");
            iso(&self.cell.base_pose(side)) * model.forward(&arm)
        })
    }

    /// One 25 Hz step of the cell towards tool targets.
    fn drive(&mut self, tools: &[ToolTarget; 2]) -> Result<(), SimError> {
        let [pre, grasp] = &*self.models;
        self.ik_error = self.mapper.joint_targets([pre, grasp], &self.cell, tools, &mut self.joint_targets);
        self.control.step(&mut self.cell, &self.joint_targets)
    }

    fn grasp_rest(&self) -> ToolTarget {
        let m = &self.models[Side::Grasp as usize];
        ToolTarget { pose: iso(&self.cell.base_pose(Side::Grasp)) * m.forward(&m.ready()), fingers: [OPEN; 2] }
    }

    /// The grasp task's start: the scripted pusher tilts the box to the
    /// baseline's hand-over pitch, `tilt_target - hand_over_margin` (or
    /// gives up after [`TILT_TIMEOUT_S`]).
    fn pre_tilt(&mut self) -> Result<(), SimError> {
        let rest = self.grasp_rest();
        for _ in 0..(TILT_TIMEOUT_S * 25.0) as usize {
            let b = &self.config.baseline;
            if self.cell.object_pitch() >= b.tilt_target - b.hand_over_margin {
                break;
            }
            let pusher = ToolTarget { pose: self.partner.pusher_target(&self.cell), fingers: [0.0; 2] };
            self.drive(&[pusher, rest])?;
        }
        Ok(())
    }

    /// The scripted hand's approach to its standoff, the pusher holding.
    fn pre_approach(&mut self) -> Result<(), SimError> {
        let steps = (self.config.baseline.approach_s * 25.0).ceil() as usize + 1;
        for _ in 0..steps {
            if self.grasper.phase() != Phase::Approach {
                break;
            }
            let pusher = ToolTarget { pose: self.partner.pusher_target(&self.cell), fingers: [0.0; 2] };
            let [_, hand] = self.grasper.targets(&self.cell);
            self.drive(&[pusher, hand])?;
        }
        Ok(())
    }

    fn measure(&mut self) {
        self.tools = self.tool_poses();
        let tools = self.tools;
        let box_pose = iso(&self.cell.object_pose());
        let goal = self.partner.grasp_pose(&box_pose).translation.vector;
        let (_, qdot) = self.control.observation();
        self.m = DualArmMeasurement {
            pitch: self.cell.object_pitch(),
            lift: box_pose.translation.z - self.object_start.z,
            pusher_contact: self.cell.touches_object(Side::Pregrasp, "ee"),
            finger_contact: ["finger_left", "finger_right"].map(|f| self.cell.touches_object(Side::Grasp, f)),
            grasp_tool: tools[1].translation.vector.into(),
            grasp_goal: goal.into(),
            qdot: qdot.to_vec(),
        };
        self.write_observation(&tools, &box_pose);
    }

    /// The full catalogue, scaled, noise added, in [`catalogue::VARS`] order.
    fn write_observation(&mut self, tools: &[Isometry3<f64>; 2], box_pose: &Isometry3<f64>) {
        let noise = self.config.noise;
        let rng = &mut self.noise_rng;
        let mut gauss = |sd: f64| if sd > 0.0 { sd * Distribution::<f64>::sample(&StandardNormal, rng) } else { 0.0 };
        let (q, qdot) = self.control.observation();
        let ready = [self.models[0].ready(), self.models[1].ready()];
        // Refilled in place: the observation allocates nothing but the step's `obs`.
        let mut vars = std::mem::take(&mut self.full);
        vars.clear();
        for arm in 0..2 {
            let at = arm * ARM_JOINTS;
            vars.extend((0..ARM_JOINTS).map(|j| q[at + j] - ready[arm][j] + gauss(noise.joint_pos)));
            vars.extend((0..ARM_JOINTS).map(|j| qdot[at + j] + gauss(noise.joint_vel)));
        }
        let f = 2 * ARM_JOINTS;
        vars.extend((0..2).map(|k| q[f + k] + gauss(noise.joint_pos / 50.0)));
        vars.extend((0..2).map(|k| qdot[f + k] + gauss(noise.joint_vel / 50.0)));
        for arm in 0..2 {
            let p = tools[arm].translation.vector;
            vars.extend((p - self.ready_tool[arm]).iter());
            vars.extend(((p - self.prev_tool[arm]) * 25.0).iter());
            vars.extend(quat(&tools[arm].rotation));
            self.prev_tool[arm] = p;
        }
        let tilt = UnitQuaternion::from_scaled_axis(Vector3::from_fn(|_, _| gauss(noise.object_angle)));
        let pitch = (self.m.pitch + gauss(noise.object_angle)).clamp(0.0, std::f64::consts::PI);
        vars.push(pitch);
        vars.extend((box_pose.translation.vector - self.object_start).iter().map(|x| x + gauss(noise.object_pos)));
        vars.extend(quat(&(tilt * box_pose.rotation)));
        vars.push(f64::from(u8::from(self.m.pusher_contact)));
        vars.extend(self.m.finger_contact.map(|c| f64::from(u8::from(c))));
        let mut col = 0;
        for ((_, width), scale) in catalogue::VARS.iter().zip(catalogue::SCALES) {
            for v in &mut vars[col..col + width] {
                *v *= scale;
            }
            col += width;
        }
        vars.extend(&self.action);
        self.full = vars;
    }

    fn observation(&mut self) -> Vec<f32> {
        let obs: Vec<f32> = self.full.iter().map(|&x| x as f32).collect();
        self.episode.observed(obs)
    }

    fn unstable_step(&mut self) -> Step {
        self.episode.unstable(self.reward.names())
    }

    /// The scripted controller's next action for this task, in action units
    /// (for demonstrations): on the pregrasp task the baseline's tilt
    /// (`BaselineDualArm::pusher_target`), on the grasp task its hand
    /// (approach, insert, close, as `BaselineDualArm::targets` after the
    /// tilt). The cooperative task has none: `None`.
    pub fn scripted_action(&mut self) -> Option<Vec<f32>> {
        let mut out = vec![0.0f32; self.config.task.action_dim()];
        match self.config.task {
            DualArmTask::Pregrasp => {
                let pose = self.partner.pusher_target(&self.cell);
                action_from_pose(&self.nominal[0], &pose, &self.config, &mut out);
            }
            DualArmTask::Grasp => {
                let [_, hand] = self.grasper.targets(&self.cell);
                action_from_pose(&self.nominal[1], &hand.pose, &self.config, &mut out[..6]);
                for k in 0..2 {
                    out[6 + k] = finger_in_action_units(hand.fingers[k]);
                }
            }
            DualArmTask::Cooperative => return None,
        }
        for a in &mut out {
            *a = a.clamp(-1.0, 1.0);
        }
        Some(out)
    }

    /// The measured tool poses in action units (`q_t` of eq. 5).
    fn pose_in_action_units(&self) -> Vec<f32> {
        let tools = &self.tools;
        let mut out = vec![0.0f32; self.config.task.action_dim()];
        let mut at = 0;
        if self.config.task.moves_pregrasp_arm() {
            action_from_pose(&self.nominal[0], &tools[0], &self.config, &mut out[..6]);
            at = 6;
        }
        if self.config.task.moves_grasp_arm() {
            action_from_pose(&self.nominal[1], &tools[1], &self.config, &mut out[at..at + 6]);
            let (q, _) = self.control.observation();
            for k in 0..2 {
                out[at + 6 + k] = finger_in_action_units(q[2 * ARM_JOINTS + k]);
            }
        }
        out
    }

    /// Early termination (section 3.2.4): the arms colliding with each
    /// other or themselves, the box off the table or tipped past
    /// `topple_deg`, and for the grasp arm any link but the hand and
    /// fingers touching the box.
    fn terminated(&self) -> bool {
        if self.m.pitch > self.config.topple_deg.to_radians() {
            return true;
        }
        let c = self.cell.arm_collisions();
        let p = self.cell.object_pose().translation;
        let off = p.z < -0.05 || ((p.x as f64 - self.object_start.x).hypot(p.y as f64 - self.object_start.y)) > 0.5;
        let wrong_link = self.config.task.moves_grasp_arm()
            && self.cell.object_touched_by(Side::Grasp, |n| {
                !["hand", "finger_left", "finger_right"].iter().any(|l| n.ends_with(l))
            });
        c.between_arms || c.self_collision.iter().any(|&b| b) || off || wrong_link
    }
}

/// A finger's travel (0 closed to `OPEN`, m) in action units, clamped to [-1, 1].
fn finger_in_action_units(travel: f64) -> f32 {
    (travel / OPEN * 2.0 - 1.0).clamp(-1.0, 1.0) as f32
}

/// The grasp pose on the nominal box tilted to `theta_d` the way the
/// pusher tilts it (its free end up).
fn nominal_grasp(partner: &BaselineDualArm, config: &DualArmConfig) -> Isometry3<f64> {
    partner.grasp_pose(&tilted_box_pose(&config.cell, config.pitch_target_deg.to_radians()))
}

impl Catalogue for DualArmEnv {
    fn layout(&self) -> &ObsLayout {
        &self.layout
    }
}

impl Env for DualArmEnv {
    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f32> {
        if let Some(seed) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(seed);
            self.rng.set_stream(1);
            self.noise_rng = ChaCha8Rng::seed_from_u64(seed);
            self.noise_rng.set_stream(2);
        }
        // A fresh cell per episode, as the quadruped gets a fresh world.
        let ranges = CellRanges::default().scaled(self.config.randomisation_scale);
        let cell_seed: u64 = self.rng.random();
        let cell_config = self.config.cell.randomise(cell_seed, &ranges);
        let [pre, grasp] = &*self.models;
        // `DualArmConfig::validate` bounds the draws, so this builds; if it
        // did not, the episode ends at its first step rather than panicking.
        let built = ready_cell(pre, grasp, &cell_config);
        self.episode.dead = built.is_err();
        if let Ok((cell, control)) = built {
            (self.cell, self.control) = (cell, control);
        }
        self.mapper = ToolMapper::new(pre, grasp);
        self.partner = BaselineDualArm::new(pre, grasp, &cell_config, self.config.baseline);
        self.grasper = BaselineDualArm::new(pre, grasp, &cell_config, self.config.baseline);
        self.grasper.start_grasp();
        self.object_start = iso(&self.cell.object_pose()).translation.vector;
        self.episode.steps = 0;
        if !self.episode.dead && self.config.task == DualArmTask::Grasp && self.pre_tilt().is_err() {
            self.episode.dead = true;
        }
        if !self.episode.dead
            && self.config.task == DualArmTask::Grasp
            && self.config.grasp_start == GraspStart::Standoff
            && self.pre_approach().is_err()
        {
            self.episode.dead = true;
        }
        self.tools = self.tool_poses();
        self.prev_tool = self.tools.map(|t| t.translation.vector);
        self.action = self.pose_in_action_units().iter().map(|&a| a as f64).collect();
        self.episode.terms.fill(0.0);
        self.measure();
        self.observation()
    }

    fn step(&mut self, action: &[f32]) -> Step {
        assert_eq!(action.len(), self.action.len(), "action length");
        if self.episode.refuses(action) {
            return self.unstable_step();
        }
        let q_t = self.pose_in_action_units();
        for (a, &x) in self.action.iter_mut().zip(action) {
            *a = (x as f64).clamp(-1.0, 1.0);
        }
        let a = &self.action;
        let task = self.config.task;
        let pusher = if task.moves_pregrasp_arm() {
            ToolTarget { pose: pose_from_action(&self.nominal[0], &a[..6], &self.config), fingers: [0.0; 2] }
        } else {
            ToolTarget { pose: self.partner.pusher_target(&self.cell), fingers: [0.0; 2] }
        };
        let grasp = if task.moves_grasp_arm() {
            let g = &a[a.len() - 8..];
            let fingers = [g[6], g[7]].map(|f| (f + 1.0) / 2.0 * OPEN);
            ToolTarget { pose: pose_from_action(&self.nominal[1], &g[..6], &self.config), fingers }
        } else {
            self.grasp_rest()
        };
        if self.drive(&[pusher, grasp]).is_err() || self.cell.exploded() {
            return self.unstable_step();
        }
        self.episode.steps += 1;
        self.measure();
        if self.full.iter().any(|x| !x.is_finite()) {
            return self.unstable_step();
        }
        let reward = self.reward.evaluate(&self.m, &self.targets, &mut self.episode.terms);
        let terminated = self.terminated();
        let obs = self.observation();
        self.episode.step(obs, reward, terminated, self.reward.names(), q_t)
    }
}
