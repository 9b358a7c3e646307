//! A run's TOML file: which env, the SAC settings and the training loop.
//!
//! Unknown fields are errors, and so are values out of range; every error
//! names the file, the field and the value, and comes before anything is
//! written.

use std::path::Path;

use anyhow::{Context, Result, anyhow};
use mes_env::{Env, Pendulum, RandomInputs};
use mes_sac::{SacConfig, TrainConfig};
use serde::{Deserialize, Serialize};

/// The environment of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvSpec {
    /// A registered env: `pendulum` (gymnasium's Pendulum-v1, 200 steps).
    pub name: String,
    /// Irrelevant inputs appended to the observation (section 5.2).
    #[serde(default)]
    pub random_inputs: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    pub env: EnvSpec,
    #[serde(default)]
    pub sac: SacConfig,
    #[serde(default)]
    pub train: TrainConfig,
}

pub const ENVS: [&str; 1] = ["pendulum"];

impl RunConfig {
    /// Reads and validates a run config.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        Self::parse(&text, path)
    }

    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let config: RunConfig = toml::from_str(text).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        config.validate().map_err(|e| anyhow!("{}: {e}", path.display()))?;
        Ok(config)
    }

    pub fn validate(&self) -> Result<()> {
        if !ENVS.contains(&self.env.name.as_str()) {
            return Err(anyhow!("field `env.name` = {:?}: unknown env; known: {}", self.env.name, ENVS.join(", ")));
        }
        self.sac.validate()?;
        self.train.validate()?;
        Ok(())
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a run config serialises")
    }

    /// A fresh instance of the configured env.
    pub fn make_env(&self) -> Result<Box<dyn Env>> {
        let base = match self.env.name.as_str() {
            "pendulum" => Pendulum::v1(),
            other => return Err(anyhow!("unknown env {other:?}")),
        };
        Ok(if self.env.random_inputs > 0 {
            Box::new(RandomInputs::new(base, self.env.random_inputs)?)
        } else {
            Box::new(base)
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
    }

    #[test]
    fn shipped_configs_parse() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
        for name in ["pendulum.toml", "pendulum-twinq.toml", "pendulum-mela.toml", "pendulum-moe.toml"] {
            RunConfig::load(&dir.join(name)).unwrap();
        }
    }
}
