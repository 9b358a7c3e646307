//! The dual-arm cell's state catalogue (section 5.2): every state variable
//! a dual-arm task may observe, by name, in a fixed column order, with the
//! fixed scaling that puts each column near [-1, 1].

use mes_env::{BoxSpace, ObsLayout, StateVar};

/// Names and widths, in column order; `prev_action` (the task's action
/// width) comes last.
pub const VARS: [(&str, usize); 17] = [
    // rad, minus the ready pose.
    ("pregrasp_joint_pos", 7),
    ("pregrasp_joint_vel", 7),
    ("grasp_joint_pos", 7),
    ("grasp_joint_vel", 7),
    // Each finger's travel, m (0 closed, 0.04 open).
    ("finger_pos", 2),
    ("finger_vel", 2),
    // Tool points in the world, m, minus their ready positions; their
    // velocity over the last policy step, m/s; orientation (w, x, y, z, w >= 0).
    ("pregrasp_ee_pos", 3),
    ("pregrasp_ee_vel", 3),
    ("pregrasp_ee_quat", 4),
    ("grasp_ee_pos", 3),
    ("grasp_ee_vel", 3),
    ("grasp_ee_quat", 4),
    // The box: pitch, rad; centre, m, minus its start; orientation.
    ("object_pitch", 1),
    ("object_pos", 3),
    ("object_quat", 4),
    // The pregrasp end effector on the box; each finger on the box.
    ("pusher_contact", 1),
    ("finger_contact", 2),
];

/// `x * scale` per variable, in [`VARS`] order.
pub const SCALES: [f64; 17] = [
    1.0, // rad
    0.5, // rad/s: the Panda's joints reach 2.6
    1.0, 0.5,  //
    25.0, // m: the 4 cm stroke is 1
    5.0,  // m/s
    5.0,  // m: the task space spans +-20 cm
    2.0,  // m/s
    1.0,  //
    5.0, 2.0, 1.0, //
    1.0, // rad
    5.0, // m
    1.0, //
    1.0, 1.0,
];

/// The full catalogue for a task acting with `action_dim` numbers.
pub fn layout(action_dim: usize) -> ObsLayout {
    let mut l = ObsLayout::from_pairs(&VARS).expect("static catalogue is valid");
    l.push(StateVar::new("prev_action", action_dim)).expect("a new name");
    l
}

/// Bounds per column: unit quaternions, contact flags, the pitch and the
/// previous action get their range, the others are unbounded.
pub(crate) fn space(layout: &ObsLayout) -> BoxSpace {
    let mut low = vec![f32::NEG_INFINITY; layout.dim()];
    let mut high = vec![f32::INFINITY; layout.dim()];
    for (name, lo, hi) in [
        ("pregrasp_ee_quat", -1.0, 1.0),
        ("grasp_ee_quat", -1.0, 1.0),
        ("object_quat", -1.0, 1.0),
        ("object_pitch", 0.0, std::f32::consts::PI),
        ("pusher_contact", 0.0, 1.0),
        ("finger_contact", 0.0, 1.0),
        ("prev_action", -1.0, 1.0),
    ] {
        for c in layout.range(name).expect("catalogue name") {
            // The margin covers f32 rounding.
            (low[c], high[c]) = (lo - 1e-3, hi + 1e-3);
        }
    }
    BoxSpace::new(low, high).expect("bounds are ordered")
}
