//! Sensor and actuator faults (section 5.5.2): noisy, zero or uniformly
//! random signals on chosen channels.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::error::SimError;

/// What happens to a faulty channel.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FaultKind {
    /// Adds N(0, std^2) every step (a noisy sensor, a noisy actuator).
    Noise { std: f64 },
    /// Replaces the signal by 0 (a dead sensor, an actuator jammed at its
    /// zero command, i.e. the nominal stance).
    Zero,
    /// Replaces the signal by U(low, high) every step (an erroneous sensor,
    /// jerky commands).
    Uniform { low: f64, high: f64 },
}

impl FaultKind {
    fn validate(&self, field: &str) -> Result<(), SimError> {
        match *self {
            FaultKind::Noise { std } if !(std.is_finite() && std >= 0.0) => {
                Err(SimError::config(format!("{field}.std"), std, "must be finite and >= 0"))
            }
            FaultKind::Uniform { low, high } if !(low.is_finite() && high.is_finite() && low <= high) => {
                Err(SimError::config(format!("{field}.high"), high, format!("must be finite and >= low ({low})")))
            }
            _ => Ok(()),
        }
    }

    fn apply(&self, x: f64, rng: &mut ChaCha8Rng) -> f64 {
        match *self {
            FaultKind::Noise { std } => x + std * Normal::new(0.0, 1.0).expect("unit normal").sample(rng),
            FaultKind::Zero => 0.0,
            FaultKind::Uniform { low, high } => {
                if low == high {
                    low
                } else {
                    rng.random_range(low..=high)
                }
            }
        }
    }
}

/// A fault on the observation: `var` names a state variable of the
/// catalogue (`joint_vel`), `channels` picks columns within it (all when
/// empty).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SensorFault {
    pub var: String,
    #[serde(default)]
    pub channels: Vec<usize>,
    #[serde(flatten)]
    pub kind: FaultKind,
}

/// A fault on the action: `joints` are indices 0..12 in the canonical order
/// (`LF_HAA` = 0, ..., `RH_KFE` = 11), all when empty; the signal is the
/// action in [-1, 1] units.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorFault {
    #[serde(default)]
    pub joints: Vec<usize>,
    #[serde(flatten)]
    pub kind: FaultKind,
}

/// All faults of a config.
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct FaultConfig {
    #[serde(default)]
    pub sensor: Vec<SensorFault>,
    #[serde(default)]
    pub actuator: Vec<ActuatorFault>,
}

/// Faults resolved to columns.
#[derive(Clone, Debug, Default)]
pub(crate) struct Faults {
    /// (catalogue column, fault)
    sensor: Vec<(usize, FaultKind)>,
    /// (joint, fault)
    actuator: Vec<(usize, FaultKind)>,
}

impl Faults {
    /// Resolves names against the catalogue layout.
    pub(crate) fn new(config: &FaultConfig, catalogue: &mes_env::ObsLayout) -> Result<Self, SimError> {
        let mut out = Faults::default();
        for (i, f) in config.sensor.iter().enumerate() {
            let field = format!("faults.sensor[{i}]");
            f.kind.validate(&field)?;
            let range = catalogue.range(&f.var).ok_or_else(|| {
                let known: Vec<&str> = catalogue.names().collect();
                SimError::config(
                    format!("{field}.var"),
                    format!("{:?}", f.var),
                    format!("unknown; known: {}", known.join(", ")),
                )
            })?;
            let width = range.len();
            if let Some(&c) = f.channels.iter().find(|&&c| c >= width) {
                return Err(SimError::config(
                    format!("{field}.channels"),
                    c,
                    format!("`{}` has {width} channels", f.var),
                ));
            }
            let channels: Vec<usize> = if f.channels.is_empty() { (0..width).collect() } else { f.channels.clone() };
            out.sensor.extend(channels.into_iter().map(|c| (range.start + c, f.kind)));
        }
        for (i, f) in config.actuator.iter().enumerate() {
            let field = format!("faults.actuator[{i}]");
            f.kind.validate(&field)?;
            if let Some(&j) = f.joints.iter().find(|&&j| j >= 12) {
                return Err(SimError::config(format!("{field}.joints"), j, "joints are 0..=11"));
            }
            let joints: Vec<usize> = if f.joints.is_empty() { (0..12).collect() } else { f.joints.clone() };
            out.actuator.extend(joints.into_iter().map(|j| (j, f.kind)));
        }
        Ok(out)
    }

    pub(crate) fn apply_sensor(&self, obs: &mut [f64], rng: &mut ChaCha8Rng) {
        for &(c, kind) in &self.sensor {
            obs[c] = kind.apply(obs[c], rng);
        }
    }

    pub(crate) fn apply_actuator(&self, action: &mut [f64], rng: &mut ChaCha8Rng) {
        for &(j, kind) in &self.actuator {
            action[j] = kind.apply(action[j], rng);
        }
    }
}
