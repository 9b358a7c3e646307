//! The PD loop's configuration file: loop rates, filters and joints.

use std::path::Path;

use serde::Deserialize;

use crate::{JointConfig, LoopConfig, MultiRateLoop, PdError};

/// A whole joint-control setup, as written in TOML:
///
/// ```toml
/// [loop]
/// policy_hz = 25.0
/// pd_hz = 400.0
/// position_filter = { order = 1, cutoff_hz = 10.0 }
/// velocity_filter = { order = 1, cutoff_hz = 10.0 }
/// action_filter = { order = 2, cutoff_hz = 8.0 }
///
/// [[joints]]
/// name = "FL_hip"
/// gains = { kp = 80.0, kd = 2.0 }
/// limits = { q_min = -0.8, q_max = 0.8, tau_max = 40.0, rate_max = 10.0 }
/// ```
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PdConfig {
    #[serde(rename = "loop")]
    pub rates: LoopConfig,
    pub joints: Vec<JointConfig>,
}

impl PdConfig {
    /// Reads, parses and validates the TOML file `path`.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, PdError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| PdError::Io { file: path.to_path_buf(), source })?;
        Self::from_toml_str(&text, path)
    }

    /// Parses and validates; `file` names the text in errors.
    pub fn from_toml_str(text: &str, file: &Path) -> Result<Self, PdError> {
        let config: Self =
            toml::from_str(text).map_err(|e| PdError::Parse { file: file.to_path_buf(), source: Box::new(e) })?;
        config.validate().map_err(|e| PdError::InFile { file: file.to_path_buf(), source: Box::new(e) })?;
        Ok(config)
    }

    pub fn validate(&self) -> Result<(), PdError> {
        self.rates.validate()?;
        if self.joints.is_empty() {
            return Err(PdError::Length { what: "joints", expected: 1, found: 0 });
        }
        self.joints.iter().enumerate().try_for_each(|(i, j)| j.validate(i))
    }

    /// The loop this config describes.
    pub fn build(&self) -> Result<MultiRateLoop, PdError> {
        MultiRateLoop::new(&self.rates, &self.joints)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = r#"
        [loop]
        policy_hz = 25.0
        pd_hz = 400.0
        position_filter = { order = 1, cutoff_hz = 10.0 }
        velocity_filter = { order = 1, cutoff_hz = 10.0 }
        action_filter = { order = 2, cutoff_hz = 8.0 }

        [[joints]]
        name = "FL_hip"
        gains = { kp = 80.0, kd = 2.0 }
        limits = { q_min = -0.8, q_max = 0.8, tau_max = 40.0, rate_max = 10.0 }

        [[joints]]
        name = "FL_knee"
        gains = { kp = 80.0, kd = 2.0 }
        limits = { q_min = -2.6, q_max = -0.5, tau_max = 40.0, rate_max = 10.0 }
    "#;

    #[test]
    fn a_config_file_builds_the_paper_loop() {
        let config = PdConfig::from_toml_str(TEXT, Path::new("pd.toml")).unwrap();
        assert_eq!(config.rates, LoopConfig::paper());
        let l = config.build().unwrap();
        assert_eq!((l.dof(), l.ticks_per_policy_step()), (2, 16));
    }

    #[test]
    fn errors_name_the_file_field_and_value() {
        let err = PdConfig::from_toml_str(
            &TEXT
                .replace("kd = 2.0 }\n        limits = { q_min = -2.6", "kd = -7.5 }\n        limits = { q_min = -2.6"),
            Path::new("cfg/pd.toml"),
        )
        .unwrap_err()
        .to_string();
        for part in ["cfg/pd.toml", "joints[1] (FL_knee).gains.kd", "-7.5"] {
            assert!(err.contains(part), "{part:?} not in {err:?}");
        }
        let err = PdConfig::from_toml_str(&TEXT.replace("policy_hz = 25.0", "policy_hz = 30.0"), Path::new("pd.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("pd.toml") && err.contains("pd_hz"), "{err}");
        let err =
            PdConfig::from_toml_str(&TEXT.replace("pd_hz = 400.0", "pd_hz = 400.0\nkp = 3.0"), Path::new("pd.toml"))
                .unwrap_err()
                .to_string();
        assert!(err.contains("pd.toml") && err.contains("kp"), "unknown field: {err}");
    }
}
