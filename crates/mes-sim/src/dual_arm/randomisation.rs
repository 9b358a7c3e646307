//! Per-episode randomisation of the cell: the dual arm's counterpart of
//! the quadruped's dynamics randomisation (Table 1).

use super::cell_config::CellConfig;

/// The training ranges of the cell's randomisation (section 5.3.2: the
/// box's size, mass and friction, its start along the wall, the arms'
/// bases), each drawn uniformly around `CellConfig::default()`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub struct CellRanges {
    /// Relative change of each box edge (0.1: +-10%).
    pub box_size: f64,
    /// Box mass, kg ([0.2, 0.5]).
    pub box_mass: [f64; 2],
    /// Box and wall friction ([0.5, 0.8], [0.2, 0.4]).
    pub friction: [f64; 2],
    pub wall_friction: [f64; 2],
    /// Box start along the wall, m (+-0.05).
    pub box_x: f64,
    /// Each base coordinate, m (+-0.01).
    pub base_offset: f64,
}

impl Default for CellRanges {
    fn default() -> Self {
        Self {
            box_size: 0.1,
            box_mass: [0.2, 0.5],
            friction: [0.5, 0.8],
            wall_friction: [0.2, 0.4],
            box_x: 0.05,
            base_offset: 0.01,
        }
    }
}

impl CellRanges {
    /// The ranges shrunk towards the nominal cell by `scale` in [0, 1]
    /// (0: always the nominal cell), as curricula do (section 3.2.4).
    pub fn scaled(&self, scale: f64) -> Self {
        let s = scale.clamp(0.0, 1.0);
        let nominal = CellConfig::default();
        let around = |[lo, hi]: [f64; 2], at: f64| [at + s * (lo - at), at + s * (hi - at)];
        Self {
            box_size: s * self.box_size,
            box_mass: around(self.box_mass, nominal.box_mass),
            friction: around(self.friction, nominal.friction),
            wall_friction: around(self.wall_friction, nominal.wall_friction),
            box_x: s * self.box_x,
            base_offset: s * self.base_offset,
        }
    }
}

impl CellConfig {
    /// A cell drawn from `ranges` with `seed` (the same seed, the same cell).
    pub fn randomised(seed: u64, ranges: &CellRanges) -> Self {
        Self::default().randomise(seed, ranges)
    }

    /// This cell with its box and bases drawn from `ranges` with `seed`:
    /// mass and frictions from their ranges, sizes, start and base offsets
    /// around this cell's; the rest kept.
    pub fn randomise(&self, seed: u64, ranges: &CellRanges) -> Self {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x6475_616c_5f61_726d);
        let mut between = |[lo, hi]: [f64; 2]| rng.random_range(lo..=hi);
        let box_mass = between(ranges.box_mass);
        let friction = between(ranges.friction);
        let wall_friction = between(ranges.wall_friction);
        let box_size = self.box_size.map(|s| s * (1.0 + rng.random_range(-ranges.box_size..=ranges.box_size)));
        let box_x = self.box_x + rng.random_range(-ranges.box_x..=ranges.box_x);
        let b = ranges.base_offset;
        let base_offset = self.base_offset.map(|o| o.map(|v| v + rng.random_range(-b..=b)));
        Self { box_size, box_mass, friction, wall_friction, box_x, base_offset, ..self.clone() }
    }
}
