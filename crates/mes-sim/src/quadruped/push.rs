//! Random pushes on the base (section 3.2.4): impulses at random times.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::SimError;

/// Horizontal impulses on the base centre of mass, in a uniformly random
/// direction, every `interval_s` (drawn uniformly) seconds.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct PushConfig {
    /// Impulse magnitude range, N s; `[0, 0]` disables pushes. 30 N s moves
    /// the 30 kg robot at 1 m/s.
    pub magnitude: [f64; 2],
    /// Time between pushes, s, e.g. `[2, 5]`.
    pub interval_s: [f64; 2],
}

impl Default for PushConfig {
    fn default() -> Self {
        Self { magnitude: [0.0, 0.0], interval_s: [2.0, 5.0] }
    }
}

impl PushConfig {
    pub fn validate(&self) -> Result<(), SimError> {
        let [lo, hi] = self.magnitude;
        if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi && hi <= 500.0) {
            return Err(SimError::config(
                "pushes.magnitude",
                format!("[{lo}, {hi}]"),
                "must satisfy 0 <= min <= max <= 500 N s",
            ));
        }
        let [lo, hi] = self.interval_s;
        if !(lo.is_finite() && hi.is_finite() && 0.04 <= lo && lo <= hi) {
            return Err(SimError::config(
                "pushes.interval_s",
                format!("[{lo}, {hi}]"),
                "must satisfy 0.04 <= min <= max s",
            ));
        }
        Ok(())
    }

    pub fn enabled(&self) -> bool {
        self.magnitude[1] > 0.0
    }

    /// Seconds until the next push.
    pub(crate) fn next_interval(&self, rng: &mut ChaCha8Rng) -> f64 {
        let [lo, hi] = self.interval_s;
        if lo == hi { lo } else { rng.random_range(lo..=hi) }
    }

    /// A horizontal impulse, N s.
    pub(crate) fn draw(&self, rng: &mut ChaCha8Rng) -> [f64; 2] {
        let [lo, hi] = self.magnitude;
        let m = if lo == hi { lo } else { rng.random_range(lo..=hi) };
        let a = rng.random_range(0.0..std::f64::consts::TAU);
        [m * a.cos(), m * a.sin()]
    }
}
