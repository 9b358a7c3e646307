//! The cell's sizes, masses and frictions, and which object leans on which
//! support, from TOML (`[env.dual_arm.cell]`, `configs/dual_arm/scenes/`).

use serde::{Deserialize, Serialize};

use crate::error::SimError;

/// Sizes, masses and frictions of the cell, from TOML. Lengths in m, the
/// table top at z = 0, the arms' bases on it at x = -`arm_spacing` / 2
/// (pregrasp arm, facing +x) and +`arm_spacing` / 2 (grasp arm, facing -x).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct CellConfig {
    /// Distance between the two arms' bases, m (typically 0.9).
    pub arm_spacing: f64,
    /// The wall: along x, its face towards the arms at y = `wall_y`, m
    /// (0.30); `wall_height` m tall (0.2); from x = -0.25 to `wall_end_x`
    /// (0.25; below about 0.04 the box's +x end overhangs the wall's end,
    /// which leaves the hand, 20 cm across its fingers, room beside it).
    pub wall_y: f64,
    pub wall_height: f64,
    pub wall_end_x: f64,
    /// Box edge lengths along x, y (towards the wall) and z, m (0.20,
    /// 0.12, 0.04: the 4 cm thickness is the only width the 8 cm gripper
    /// stroke spans).
    pub box_size: [f64; 3],
    /// Box mass, kg (0.3; randomised 0.2 to 0.5).
    pub box_mass: f64,
    /// Box start along the wall, x of its centre, m (0).
    pub box_x: f64,
    /// Coulomb friction of the box with the table, the fingers and the end
    /// effector (0.6); of the wall (0.3, so the box slides along it).
    pub friction: f64,
    pub wall_friction: f64,
    /// Coulomb friction of the pusher's rubber tip and the fingers' rubber
    /// pads (1.0). rapier averages two colliders' coefficients unless one
    /// asks for another rule; the pads ask for the larger, so against the
    /// box they grip with this whatever the box's own friction.
    pub pad_friction: f64,
    /// Offsets of the two arms' bases from their nominal places (pregrasp,
    /// grasp), m: calibration error (randomised +-1 cm).
    pub base_offset: [[f64; 3]; 2],
    /// Physics substeps per 400 Hz step (rapier's `num_solver_iterations`).
    pub substeps: usize,
    /// The object (the box, or a torus: section 5.5) and what it leans on
    /// (the flat wall, or a round one).
    pub object: CellObject,
    pub support: CellSupport,
    /// The torus's centre-line radius, m (0.07: 18 cm across, like the box's
    /// 20 cm length; its tube is `box_size[2]` thick).
    pub torus_radius: f64,
    /// The round wall's radius, m (0.3).
    pub round_wall_radius: f64,
    /// With `CellSupport::GraspBase`, the block's depth behind its face, m
    /// (0.30; the grasp arm stands at its middle).
    pub grasp_base_depth: f64,
}

impl Default for CellConfig {
    fn default() -> Self {
        Self {
            arm_spacing: 0.9,
            wall_y: 0.30,
            wall_height: 0.20,
            wall_end_x: 0.25,
            box_size: [0.20, 0.12, 0.04],
            box_mass: 0.3,
            box_x: 0.0,
            friction: 0.6,
            wall_friction: 0.3,
            pad_friction: 1.0,
            base_offset: [[0.0; 3]; 2],
            substeps: 4,
            object: CellObject::Box,
            support: CellSupport::Wall,
            torus_radius: 0.07,
            round_wall_radius: 0.3,
            grasp_base_depth: 0.30,
        }
    }
}

/// What lies against the support.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CellObject {
    /// `box_size` edges, `box_mass`.
    #[default]
    Box,
    /// A ring lying flat: its tube `box_size[2]` thick, its centre line of
    /// radius `torus_radius`, `box_mass`; built of capsules.
    Torus,
}

/// What the object leans on while it is tilted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CellSupport {
    /// A flat wall along x, its face at y = `wall_y`.
    #[default]
    Wall,
    /// A vertical cylinder of radius `round_wall_radius` touching the plane
    /// y = `wall_y` at x = 0, `wall_height` tall.
    RoundWall,
    /// The grasp arm's base (section 5.5, Figure 12 right): a block the
    /// wall's length and height, `grasp_base_depth` deep behind the plane
    /// y = `wall_y`, with the grasp arm standing on it behind the object
    /// instead of across the table.
    GraspBase,
}

impl CellConfig {
    /// The object's bounding box at rest (x, y, z edges, m): what the
    /// scripted baseline plans its push and grasp on.
    pub fn object_extent(&self) -> [f64; 3] {
        match self.object {
            CellObject::Box => self.box_size,
            CellObject::Torus => {
                let d = 2.0 * self.torus_radius + self.box_size[2];
                [d, d, self.box_size[2]]
            }
        }
    }
}

impl CellConfig {
    pub fn validate(&self) -> Result<(), SimError> {
        let pos = |f: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v > lo && v <= hi {
                Ok(())
            } else {
                Err(SimError::config(f, v, format!("must be in ({lo}, {hi}]")))
            }
        };
        pos("cell.arm_spacing", self.arm_spacing, 0.3, 2.0)?;
        pos("cell.wall_y", self.wall_y, 0.05, 0.8)?;
        pos("cell.wall_height", self.wall_height, 0.01, 1.0)?;
        SimError::check_range("cell.wall_end_x", self.wall_end_x, -0.3, 0.5)?;
        for (i, &s) in self.box_size.iter().enumerate() {
            pos(&format!("cell.box_size[{i}]"), s, 0.005, 0.5)?;
        }
        pos("cell.box_mass", self.box_mass, 0.0, 10.0)?;
        pos("cell.friction", self.friction, 0.0, 2.0)?;
        pos("cell.wall_friction", self.wall_friction, -1e-12, 2.0)?;
        pos("cell.pad_friction", self.pad_friction, -1e-12, 2.0)?;
        SimError::check_range("cell.box_x", self.box_x, -0.3, 0.3)?;
        if let Some(v) = self.base_offset.iter().flatten().find(|v| !(v.is_finite() && v.abs() <= 0.1)) {
            return Err(SimError::config("cell.base_offset", v, "each must be in [-0.1, 0.1] m"));
        }
        pos("cell.torus_radius", self.torus_radius, self.box_size[2] / 2.0, 0.3)?;
        pos("cell.round_wall_radius", self.round_wall_radius, 0.05, 5.0)?;
        // The arm's base (a 6 cm radius) must fit on the block.
        pos("cell.grasp_base_depth", self.grasp_base_depth, 0.12, 1.0)?;
        if !(1..=20).contains(&self.substeps) {
            return Err(SimError::config("cell.substeps", self.substeps, "must be in [1, 20]"));
        }
        Ok(())
    }
}
