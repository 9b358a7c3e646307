//! Running [`BaselineDualArm`] on the cell: what `xtask play --robot
//! dual-arm --controller baseline` prints, plots and replays.

use serde::Serialize;

use super::baseline::{BaselineConfig, BaselineDualArm, Phase, ToolMapper};
use super::cell::{Cell, Side};
use super::cell_config::CellConfig;
use super::control::ArmControl;
use super::model::ArmModel;
use crate::error::SimError;

/// The baseline succeeds when the box tilted to at least this, deg,
pub const TILT_FLOOR_DEG: f64 = 45.0;
/// then both fingers hold it lifted by at least this, m,
pub const LIFT_FLOOR_M: f64 = 0.05;
/// for at least this long, s.
pub const HOLD_FLOOR_S: f64 = 2.0;

/// One 25 Hz step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DualArmSample {
    pub time_s: f64,
    pub phase: &'static str,
    /// The box's pitch, deg.
    pub tilt_deg: f64,
    /// The box centre's rise above its start, m.
    pub lift_m: f64,
    pub left_finger_on: bool,
    pub right_finger_on: bool,
    /// The pregrasp end effector touches the box.
    pub pusher_on: bool,
    /// The larger of the two arms' tool-point errors IK left, m (an
    /// unreachable target shows here).
    pub ik_error_m: f64,
}

/// How a run went.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DualArmSummary {
    pub tilt_deg_max: f64,
    /// Both fingers on the box at the end.
    pub grasped: bool,
    /// The box's rise at the end, m.
    pub lifted_m: f64,
    /// How long, up to the end, both fingers held the box at least
    /// [`LIFT_FLOOR_M`] up, s.
    pub held_s: f64,
    pub success: bool,
    pub duration_s: f64,
    /// The simulation blew up (the run stopped there).
    pub unstable: bool,
    /// The arms touched each other, or one itself, at some step (what
    /// ends a learning env's episode).
    pub arms_collided: bool,
}

fn phase_name(p: Phase) -> &'static str {
    match p {
        Phase::Reach => "reach",
        Phase::Tilt => "tilt",
        Phase::Approach => "approach",
        Phase::Insert => "insert",
        Phase::Close => "close",
        Phase::Lift => "lift",
        Phase::Hold => "hold",
    }
}

/// Both arms in their ready poses (fingers open), held by the loop.
pub fn ready_cell(pregrasp: &ArmModel, grasp: &ArmModel, config: &CellConfig) -> Result<(Cell, ArmControl), SimError> {
    let mut cell = Cell::new(pregrasp, grasp, config, 1.0 / 400.0)?;
    cell.set_arm(Side::Pregrasp, &pregrasp.ready());
    let mut g = grasp.ready().to_vec();
    g.extend([0.04, 0.04]);
    cell.set_arm(Side::Grasp, &g);
    let mut control = ArmControl::new(pregrasp, grasp, &mes_pd::LoopConfig::paper())?;
    control.reset(&mut cell);
    Ok((cell, control))
}

/// Runs the baseline for `seconds` from the cell `config` describes;
/// `observe` sees the cell and each sample (the start first).
pub fn run_baseline(
    pregrasp: &ArmModel,
    grasp: &ArmModel,
    config: &CellConfig,
    baseline: BaselineConfig,
    seconds: f64,
    observe: &mut dyn FnMut(&Cell, &DualArmSample),
) -> Result<(DualArmSummary, Vec<DualArmSample>), SimError> {
    let (mut cell, mut control) = ready_cell(pregrasp, grasp, config)?;
    let mut controller = BaselineDualArm::new(pregrasp, grasp, config, baseline);
    let mut mapper = ToolMapper::new(pregrasp, grasp);
    let z0 = cell.object_pose().translation.z as f64;
    let sample =
        |cell: &Cell, t: f64, phase: Phase, ik_error_m: f64| sample(cell, t, phase_name(phase), ik_error_m, z0);
    let mut trace = vec![sample(&cell, 0.0, controller.phase(), 0.0)];
    observe(&cell, &trace[0]);
    let mut targets = Vec::new();
    let mut unstable = false;
    let mut collided = false;
    for k in 1..=(seconds * 25.0).round() as usize {
        let tools = controller.targets(&cell);
        // Once closed, the hand holds with a force, not by position alone.
        let holding = matches!(controller.phase(), Phase::Lift | Phase::Hold);
        control.set_grip_force(if holding { baseline.grip_force } else { 0.0 });
        let ik_error = mapper.joint_targets([pregrasp, grasp], &cell, &tools, &mut targets);
        control.step(&mut cell, &targets)?;
        if cell.exploded() {
            unstable = true;
            break;
        }
        let c = cell.arm_collisions();
        collided |= c.between_arms || c.self_collision.iter().any(|&b| b);
        let s = sample(&cell, k as f64 / 25.0, controller.phase(), ik_error);
        observe(&cell, &s);
        trace.push(s);
    }
    let mut summary = summarise(&trace, unstable);
    // Arm links pass through each other in the simulation (only their
    // contacts with the scene and the object are solved), so a run whose
    // arms overlapped did not happen as simulated: no success.
    summary.arms_collided = collided;
    summary.success &= !collided;
    Ok((summary, trace))
}

/// One sample of the cell at time `t`; `z0` is the box centre's start height, m.
pub fn sample(cell: &Cell, t: f64, phase: &'static str, ik_error_m: f64, z0: f64) -> DualArmSample {
    DualArmSample {
        time_s: t,
        phase,
        tilt_deg: cell.object_pitch().to_degrees(),
        lift_m: cell.object_pose().translation.z as f64 - z0,
        left_finger_on: cell.touches_object(Side::Grasp, "finger_left"),
        right_finger_on: cell.touches_object(Side::Grasp, "finger_right"),
        pusher_on: cell.touches_object(Side::Pregrasp, "ee"),
        ik_error_m,
    }
}

/// How a run of `trace` (the start first) went against the success floors.
pub fn summarise(trace: &[DualArmSample], unstable: bool) -> DualArmSummary {
    let last = *trace.last().expect("the start");
    let holding = |s: &DualArmSample| s.left_finger_on && s.right_finger_on && s.lift_m >= LIFT_FLOOR_M;
    let held = trace.iter().rev().take_while(|s| holding(s)).count();
    let held_s = if held > 0 { held.saturating_sub(1) as f64 / 25.0 } else { 0.0 };
    let tilt_deg_max = trace.iter().map(|s| s.tilt_deg).fold(0.0, f64::max);
    let grasped = last.left_finger_on && last.right_finger_on;
    DualArmSummary {
        tilt_deg_max,
        grasped,
        lifted_m: last.lift_m,
        held_s,
        success: !unstable && tilt_deg_max >= TILT_FLOOR_DEG && grasped && held_s >= HOLD_FLOOR_S,
        duration_s: last.time_s,
        unstable,
        arms_collided: false,
    }
}
