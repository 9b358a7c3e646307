//! A run's TOML file: which env, the SAC settings and the training loop.
//!
//! Unknown fields are errors, and so are values out of range; every error
//! names the file, the field and the value, and comes before anything is
//! written.

use std::path::{Path, PathBuf};

use crate::error::{Context, Result, err};
use mes_env::{Catalogue, Env, Pendulum, RandomInputs, SelectObs};
use mes_sac::{SacConfig, TrainConfig};
use mes_sim::dual_arm::{DualArmConfig, DualArmEnv};
use mes_sim::tasks::TaskConfig;
use mes_sim::{QuadrupedConfig, QuadrupedEnv};
use serde::{Deserialize, Serialize};

/// The environment of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct EnvSpec {
    /// A registered env: `pendulum` (gymnasium's Pendulum-v1, 200 steps),
    /// `quadruped` (mes-sim, with `[env.sim]` and `[env.task]`) or
    /// `dual_arm` (mes-sim's dual-arm cell, with `[env.dual_arm]`).
    pub name: String,
    /// Irrelevant inputs appended to the observation (section 5.2).
    #[serde(default)]
    pub random_inputs: usize,
    /// Emit only these state variables, in this order (names from the env's
    /// layout, e.g. `theta_dot`, `random_3`); all of them when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub select: Option<Vec<String>>,
    /// `quadruped` only: the simulator, PD loop, observation, randomisation,
    /// pushes, faults, scene and curriculum (defaults when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sim: Option<QuadrupedConfig>,
    /// `quadruped` only: the task; its paths are relative to the workspace root.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task: Option<TaskConfig>,
    /// `dual_arm` only: the task, its reward, the cell, its randomisation
    /// and sensor noise; paths relative to the workspace root.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dual_arm: Option<DualArmConfig>,
}

/// The workspace root, against which configs' relative paths resolve.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

impl EnvSpec {
    /// The registered env `name` with no random inputs, every variable
    /// observed and no env-specific section: set the fields that apply.
    pub fn new(name: impl Into<String>) -> Self {
        Self { name: name.into(), random_inputs: 0, select: None, sim: None, task: None, dual_arm: None }
    }

    /// The simulator config with its URDF path resolved against the workspace root.
    pub fn sim_config(&self) -> QuadrupedConfig {
        let mut sim = self.sim.clone().unwrap_or_default();
        if let Some(urdf) = &sim.urdf
            && urdf.is_relative()
        {
            sim.urdf = Some(workspace_root().join(urdf));
        }
        sim
    }

    /// The quadruped env of this spec, before random inputs and selection.
    pub fn quadruped(&self) -> Result<QuadrupedEnv> {
        let task = self.task.as_ref().ok_or_else(|| err!("field `env.task`: the quadruped env needs a task"))?;
        let task = task.build(&workspace_root()).map_err(|e| err!("field `env.task`: {e}"))?;
        QuadrupedEnv::new(self.sim_config(), task).map_err(|e| err!("field `env.sim`: {e}"))
    }
}

impl EnvSpec {
    /// The dual-arm env of this spec, its paths resolved against the workspace root.
    pub fn dual_arm(&self) -> Result<DualArmEnv> {
        let mut config =
            self.dual_arm.clone().ok_or_else(|| err!("field `env.dual_arm`: the dual_arm env needs its section"))?;
        let root = workspace_root();
        if config.reward.is_relative() {
            config.reward = root.join(&config.reward);
        }
        if let Some(dir) = config.assets.as_mut().filter(|d| d.is_relative()) {
            *dir = root.join(&*dir);
        }
        DualArmEnv::new(config).map_err(|e| err!("field `env.dual_arm`: {e}"))
    }
}

/// An env that also publishes the names of its observation columns.
pub trait LayoutEnv: Env + Catalogue {}

impl<E: Env + Catalogue> LayoutEnv for E {}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct RunConfig {
    pub env: EnvSpec,
    #[serde(default)]
    pub sac: SacConfig,
    #[serde(default)]
    pub train: TrainConfig,
    /// Demonstrations and behaviour cloning before the first update.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warm_start: Option<crate::warm_start::WarmStart>,
}

pub const ENVS: [&str; 3] = ["pendulum", "quadruped", "dual_arm"];

impl RunConfig {
    /// A run on `env` with the default `[sac]` and `[train]` and no warm start.
    pub fn new(env: EnvSpec) -> Self {
        Self { env, sac: SacConfig::default(), train: TrainConfig::default(), warm_start: None }
    }

    /// Reads and validates a run config.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        Self::parse(&text, path)
    }

    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let config: RunConfig = toml::from_str(text).map_err(|e| err!("{}: {e}", path.display()))?;
        config.validate().map_err(|e| err!("{}: {e}", path.display()))?;
        Ok(config)
    }

    pub fn validate(&self) -> Result<()> {
        if !ENVS.contains(&self.env.name.as_str()) {
            return Err(err!("field `env.name` = {:?}: unknown env; known: {}", self.env.name, ENVS.join(", ")));
        }
        if self.env.name != "quadruped" && (self.env.sim.is_some() || self.env.task.is_some()) {
            return Err(err!("fields `env.sim` and `env.task` belong to the quadruped env, not {:?}", self.env.name));
        }
        if self.env.name != "dual_arm" && self.env.dual_arm.is_some() {
            return Err(err!("field `env.dual_arm` belongs to the dual_arm env, not {:?}", self.env.name));
        }
        self.sac.validate()?;
        self.train.validate()?;
        if let Some(ws) = &self.warm_start {
            ws.validate(self)?;
        }
        // Building the env checks the selected names against its layout.
        self.make_env().map_err(|e| if self.env.name == "pendulum" { err!("field `env.select`: {e}") } else { e })?;
        Ok(())
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a run config serialises")
    }

    /// A fresh instance of the configured env: the base env, then the
    /// random inputs, then the selection of variables.
    pub fn make_env(&self) -> Result<Box<dyn LayoutEnv>> {
        let base: Box<dyn LayoutEnv> = match self.env.name.as_str() {
            "pendulum" => Box::new(Pendulum::v1()),
            "quadruped" => Box::new(self.env.quadruped()?),
            "dual_arm" => Box::new(self.env.dual_arm()?),
            other => return Err(err!("unknown env {other:?}")),
        };
        let env: Box<dyn LayoutEnv> =
            if self.env.random_inputs > 0 { Box::new(RandomInputs::new(base, self.env.random_inputs)?) } else { base };
        Ok(match &self.env.select {
            Some(vars) => Box::new(SelectObs::new(env, vars).map_err(|e| err!("field `env.select`: {e}"))?),
            None => env,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_the_file_field_and_value() {
        let p = Path::new("configs/x.toml");
        let err = RunConfig::parse("[env]\nname = \"pendulum\"\n[sac]\ngamma = 1.5\n", p).unwrap_err().to_string();
        assert!(err.contains("configs/x.toml") && err.contains("sac.gamma") && err.contains("1.5"), "{err}");
        let err = RunConfig::parse("[env]\nname = \"pendulum\"\n[sac]\ngama = 0.9\n", p).unwrap_err().to_string();
        assert!(err.contains("gama"), "{err}");
        let err = RunConfig::parse("[env]\nname = \"cartpole\"\n", p).unwrap_err().to_string();
        assert!(err.contains("env.name") && err.contains("cartpole"), "{err}");
        let err = RunConfig::parse("[env]\nname = \"pendulum\"\nselect = [\"theta\"]\n", p).unwrap_err().to_string();
        assert!(err.contains("env.select") && err.contains("theta") && err.contains("theta_dot"), "{err}");
    }

    #[test]
    fn selection_and_random_inputs_shape_the_observation() {
        let text = "[env]\nname = \"pendulum\"\nrandom_inputs = 3\nselect = [\"random_2\", \"theta_dot\"]\n";
        let config = RunConfig::parse(text, Path::new("x.toml")).unwrap();
        let mut env = config.make_env().unwrap();
        assert_eq!(env.observation_space().dim(), 2);
        assert_eq!(env.layout().names().collect::<Vec<_>>(), ["random_2", "theta_dot"]);
        let obs = env.reset(Some(1));
        assert!(obs[0].abs() <= 1.0 && obs[1].abs() <= 8.0);
        let back = RunConfig::parse(&config.to_toml(), Path::new("x.toml")).unwrap();
        assert_eq!(back, config);
    }

    #[test]
    fn shipped_configs_parse() {
        let dir = workspace_root().join("configs");
        for name in [
            "pendulum.toml",
            "pendulum-twinq.toml",
            "pendulum-mela.toml",
            "pendulum-moe.toml",
            "locomotion/stand.toml",
            "locomotion/gait_recovery.toml",
            "locomotion/trot.toml",
            "locomotion/robust.toml",
            "experts/trot.toml",
            "experts/gait_recovery.toml",
            "locomotion/robust_mes.toml",
            "locomotion/robust_mes_compare.toml",
            "dual_arm/pregrasp.toml",
            "dual_arm/grasp.toml",
            "dual_arm/cooperative.toml",
            "dual_arm/grasp_near_end.toml",
        ] {
            let config = RunConfig::load(&dir.join(name)).unwrap();
            let back = RunConfig::parse(&config.to_toml(), Path::new(name)).unwrap();
            assert_eq!(back, config, "{name} survives its resolved form");
        }
    }
}
