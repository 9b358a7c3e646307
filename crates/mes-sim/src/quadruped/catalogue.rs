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

/// Fixed observation scaling, `(x - offset) * scale` per variable (legged_gym
/// style), in [`VARS`] order: every column a network sees is of order 1, the
/// same for every expert, the behaviour network and state selection (whose
/// random inputs are U(-1, 1)). Rewards and [`crate::Measurement`] stay in SI
/// units. Offsets: `joint_pos` subtracts the nominal stance (per joint, given
/// at write time); `base_height` subtracts 0.45 m (about the standing height).
pub const SCALES: [(&str, f64); 11] = [
    // m/s: walking speeds are within +-1.
    ("base_lin_vel", 2.0),
    // rad/s: turning and tumbling reach +-4.
    ("base_ang_vel", 0.25),
    ("gravity", 1.0),
    ("phase", 1.0),
    // rad, after subtracting the nominal stance.
    ("joint_pos", 1.0),
    // rad/s: swing legs reach +-15.
    ("joint_vel", 0.05),
    // N m: 40 N m is the nominal limit (Table 1).
    ("joint_torque", 1.0 / 40.0),
    ("foot_contact", 1.0),
    // N: trotting, a diagonal pair carries the whole weight (~160 N a
    // foot), with impact peaks near 280 N.
    ("foot_force", 1.0 / 160.0),
    // m, after subtracting `HEIGHT_OFFSET`: lying is about -1.3, standing 0.
    ("base_height", 4.0),
    ("prev_action", 1.0),
];

/// Subtracted from the base height before scaling, m.
pub const HEIGHT_OFFSET: f64 = 0.45;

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
    /// Subtracted from `q` (the nominal stance), rad.
    pub q_offset: &'a [f64],
}

impl Catalogue<'_> {
    /// Writes the columns in [`VARS`] order into `out` (68 long), scaled by
    /// [`SCALES`].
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
        let height_offset = [HEIGHT_OFFSET];
        let zero = [0.0; 12];
        let mut at = 0;
        for (k, (part, (name, width))) in parts.iter().zip(VARS).enumerate() {
            debug_assert_eq!(part.len(), width);
            let scale = SCALES[k].1;
            let offset: &[f64] = match name {
                "joint_pos" => self.q_offset,
                "base_height" => &height_offset,
                _ => &zero,
            };
            debug_assert!(offset.len() >= width);
            for ((o, x), off) in out[at..at + width].iter_mut().zip(part.iter()).zip(offset) {
                *o = (x - off) * scale;
            }
            at += width;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_follow_the_catalogue_and_map_typical_values_to_order_one() {
        assert_eq!(SCALES.map(|s| s.0), VARS.map(|v| v.0));
        let nominal = [0.0, 0.6, -1.2].repeat(4);
        let q: Vec<f64> = nominal.iter().map(|q| q + 0.1).collect();
        let (qdot, torque, force) = ([10.0; 12], [40.0; 12], [160.0; 4]);
        let c = Catalogue {
            lin_vel: &[0.5, 0.0, 0.0],
            ang_vel: &[4.0, 0.0, 0.0],
            gravity: &[0.0, 0.0, -1.0],
            phase: &[0.0, 1.0],
            q: &q,
            qdot: &qdot,
            torque: &torque,
            foot_contact: &[1.0; 4],
            foot_force: &force,
            height: 0.45,
            prev_action: &[0.5; 12],
            q_offset: &nominal,
        };
        let mut out = vec![0.0; layout().dim()];
        c.write(&mut out);
        let l = layout();
        let col = |name: &str| out[l.range(name).unwrap()].to_vec();
        assert_eq!(col("base_lin_vel")[0], 1.0);
        assert_eq!(col("base_ang_vel")[0], 1.0);
        assert!(col("joint_pos").iter().all(|v| (v - 0.1).abs() < 1e-12), "q - nominal");
        assert_eq!(col("joint_vel"), [0.5; 12]);
        assert_eq!(col("joint_torque"), [1.0; 12]);
        assert_eq!(col("foot_force"), [1.0; 4]);
        assert_eq!(col("base_height"), [0.0]);
        assert_eq!(col("prev_action"), [0.5; 12]);
    }
}
