//! The command line of `cargo xtask evaluate`: the suite, the
//! randomisation ranges, the fault and the scene it runs under.

use std::path::PathBuf;

use mes_sim::{ActuatorFault, FaultConfig, FaultKind, Scene, SensorFault};

/// The robust suite's episode length, s.
pub const ROBUST_EPISODE_S: f64 = 20.0;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Suite {
    /// Trot from the trot task's reference starts, 10 s episodes.
    Trot,
    /// Stand up from the gait-recovery task's fallen starts (prone, supine, on a side where it draws those), 5 s episodes.
    #[value(name = "gait_recovery", alias = "gait-recovery")]
    GaitRecovery,
    /// Robust locomotion (section 5.5): 20 s from prone, supine, a side or
    /// standing; success is upright within 5 s, then trotting at the
    /// reference speed (within 0.15 m/s) without falling again.
    Robust,
    /// A dual-arm grasp-task run on held-out cells: both fingers on the box
    /// at the end of a full-length episode (`evaluate/grasp.rs`).
    Grasp,
}

impl Suite {
    pub fn name(self) -> &'static str {
        match self {
            Suite::Trot => "trot",
            Suite::GaitRecovery => "gait_recovery",
            Suite::Robust => "robust",
            Suite::Grasp => "grasp",
        }
    }

    pub fn episode_s(self) -> f64 {
        match self {
            Suite::Trot => 10.0,
            Suite::GaitRecovery => 5.0,
            Suite::Robust => ROBUST_EPISODE_S,
            // The run's own episode length; not used to build an env here.
            Suite::Grasp => 6.0,
        }
    }

    pub(super) fn default_episodes(self) -> usize {
        match self {
            Suite::Trot => 20,
            Suite::GaitRecovery => 50,
            Suite::Robust => 40,
            Suite::Grasp => 60,
        }
    }
}

/// Table 1's randomisation sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Ranges {
    Training,
    Test,
}

impl Ranges {
    pub fn name(self) -> &'static str {
        match self {
            Ranges::Training => "training",
            Ranges::Test => "test",
        }
    }

    /// The `Randomisation` preset name.
    pub(super) fn preset(self) -> &'static str {
        match self {
            Ranges::Training => "training",
            Ranges::Test => "testing",
        }
    }
}

/// A sensor and actuator fault of section 5.5.2, on one joint (`LF_KFE`):
/// its position and velocity sensors and its actuator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum FaultArg {
    /// Gaussian noise: 0.1 rad, 1 rad/s, 0.2 action units.
    Noise,
    /// Dead sensors (0) and the actuator jammed at its zero command.
    Zero,
    /// Erroneous readings and jerky commands, uniform over the joint's
    /// range (-2.7..0 rad), +-10 rad/s and [-1, 1].
    Uniform,
}

/// The faulty joint, canonical index (`LF_KFE`).
pub const FAULT_JOINT: usize = 2;

impl FaultArg {
    pub fn name(self) -> &'static str {
        match self {
            FaultArg::Noise => "noise",
            FaultArg::Zero => "zero",
            FaultArg::Uniform => "uniform",
        }
    }

    pub(super) fn config(self) -> FaultConfig {
        let (q, qd, a) = match self {
            FaultArg::Noise => {
                (FaultKind::Noise { std: 0.1 }, FaultKind::Noise { std: 1.0 }, FaultKind::Noise { std: 0.2 })
            }
            FaultArg::Zero => (FaultKind::Zero, FaultKind::Zero, FaultKind::Zero),
            FaultArg::Uniform => (
                FaultKind::Uniform { low: -2.7, high: 0.0 },
                FaultKind::Uniform { low: -10.0, high: 10.0 },
                FaultKind::Uniform { low: -1.0, high: 1.0 },
            ),
        };
        let sensor = |var: &str, kind| SensorFault { var: var.into(), channels: vec![FAULT_JOINT], kind };
        let mut faults = FaultConfig::default();
        faults.sensor = vec![sensor("joint_pos", q), sensor("joint_vel", qd)];
        faults.actuator = vec![ActuatorFault { joints: vec![FAULT_JOINT], kind: a }];
        faults
    }
}

/// The unseen test scenes of section 5.5.1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SceneArg {
    Flat,
    /// 60 planks up to 4 cm high ahead of the start (x 0.3..3 m).
    Planks,
    /// Friction at 20% of nominal from x = 0.3 m for 3 m, 2 m wide.
    Slippery,
}

impl SceneArg {
    pub fn name(self) -> &'static str {
        match self {
            SceneArg::Flat => "flat",
            SceneArg::Planks => "planks",
            SceneArg::Slippery => "slippery",
        }
    }

    pub(super) fn scene(self) -> Scene {
        match self {
            SceneArg::Flat => Scene::Flat,
            SceneArg::Planks => Scene::Planks { count: 60, max_height: 0.04, seed: 0 },
            SceneArg::Slippery => Scene::Slippery { start: 0.3, length: 3.0, friction_ratio: 0.2 },
        }
    }
}

#[derive(clap::Args)]
pub struct EvaluateArgs {
    /// A run directory, one of its checkpoint directories, or a shipped-expert
    /// directory holding `config.toml` and `actor.safetensors` (plus
    /// `actor_kind`: mlp, mela or moe; mlp when absent).
    #[arg(long)]
    pub checkpoint: PathBuf,
    #[arg(long, value_enum)]
    pub suite: Suite,
    /// Episodes, at least 1 (default: 20 for trot, 50 for gait_recovery,
    /// 40 for robust, 60 for grasp).
    #[arg(long, value_parser = crate::cli::parse_count, allow_hyphen_values = true)]
    pub episodes: Option<usize>,
    /// Picks the held-out episode seeds: episode i resets with
    /// (seed ^ 0x6A09E667F3BCC909) * 0x94D049BB133111EB + i (wrapping).
    #[arg(long, default_value_t = 0, value_parser = crate::cli::parse_seed, allow_hyphen_values = true)]
    pub seed: u64,
    /// Dynamics randomisation of Table 1 at full scale: training or test.
    #[arg(long, value_enum, default_value_t = Ranges::Training)]
    pub ranges: Ranges,
    /// Random pushes on the base: up to 15 N s every 2 to 5 s.
    #[arg(long)]
    pub pushes: bool,
    /// A sensor and actuator fault on joint LF_KFE (section 5.5.2).
    #[arg(long, value_enum)]
    pub fault: Option<FaultArg>,
    /// The ground (section 5.5.1).
    #[arg(long, value_enum, default_value_t = SceneArg::Flat)]
    pub scene: SceneArg,
    /// Who acts: the checkpoint's `network`, or `switch`, a MES policy's
    /// two experts under its fallen/upright rule without the gate.
    #[arg(long, value_enum, default_value_t = super::Controller::Network)]
    pub controller: super::Controller,
    /// Episodes run on this many threads, 1 to 256 (the numbers do not depend on it).
    #[arg(long, default_value_t = 1, value_parser = crate::cli::parse_threads, allow_hyphen_values = true)]
    pub threads: usize,
    #[command(flatten)]
    pub output: crate::report::Output,
}
