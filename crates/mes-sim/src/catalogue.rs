//! The quadruped's state catalogue (Figure 3): every state variable a task
//! may observe, by name, in a fixed column order.

use mes_env::{BoxSpace, ObsLayout};

/// Names and widths, in column order.
pub const VARS: [(&str, usize); 11] = [
    ("base_lin_vel", 3),
    ("base_ang_vel", 3),
    ("gravity", 3),
    ("phase", 2),
    ("joint_pos", 12),
    ("joint_vel", 12),
    ("joint_torque", 12),
    ("foot_contact", 4),
    ("foot_force", 4),
    ("base_height", 1),
    ("prev_action", 12),
];

/// The full catalogue: 68 columns.
pub fn layout() -> ObsLayout {
    ObsLayout::from_pairs(&VARS).expect("static catalogue is valid")
}

/// Bounds per column: the bounded quantities (unit vectors, phase, contact
/// flags, actions) get their range, the others are unbounded.
pub(crate) fn space(layout: &ObsLayout) -> BoxSpace {
    let mut low = vec![f32::NEG_INFINITY; layout.dim()];
    let mut high = vec![f32::INFINITY; layout.dim()];
    for (name, lo, hi) in
        [("gravity", -1.0, 1.0), ("phase", -1.0, 1.0), ("foot_contact", 0.0, 1.0), ("prev_action", -1.0, 1.0)]
    {
        for c in layout.range(name).expect("catalogue name") {
            // Filtering keeps unit vectors within 1; the margin covers f32 rounding.
            (low[c], high[c]) = (lo - 1e-3, hi + 1e-3);
        }
    }
    BoxSpace::new(low, high).expect("bounds are ordered")
}

/// The values of one observation, before selection.
pub(crate) struct Catalogue<'a> {
    pub lin_vel: &'a [f64],
    pub ang_vel: &'a [f64],
    pub gravity: &'a [f64],
    pub phase: &'a [f64],
    pub q: &'a [f64],
    pub qdot: &'a [f64],
    pub torque: &'a [f64],
    pub foot_contact: &'a [f64],
    pub foot_force: &'a [f64],
    pub height: f64,
    pub prev_action: &'a [f64],
}

impl Catalogue<'_> {
    /// Writes the columns in [`VARS`] order into `out` (68 long).
    pub(crate) fn write(&self, out: &mut [f64]) {
        let parts: [&[f64]; 11] = [
            self.lin_vel,
            self.ang_vel,
            self.gravity,
            self.phase,
            self.q,
            self.qdot,
            self.torque,
            self.foot_contact,
            self.foot_force,
            std::slice::from_ref(&self.height),
            self.prev_action,
        ];
        let mut at = 0;
        for (part, (_, width)) in parts.iter().zip(VARS) {
            debug_assert_eq!(part.len(), width);
            out[at..at + width].copy_from_slice(part);
            at += width;
        }
    }
}
