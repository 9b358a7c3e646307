//! `--controller switch`: the hand-written switch as a baseline of its own
//! (the stage-2 issue's item 1). A MES policy's two experts, as its
//! `synthesis.json` names them with the observation columns each reads,
//! act under the rule its gate was warm-started from: the `fallen` expert
//! while `mes_sim::tasks::is_fallen` (base below 0.4 m, or roll or pitch
//! beyond 20 degrees), the `upright` one otherwise. No network gate, so
//! what stage 2 adds over the rule is visible beside it.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use mes_env::Env;
use mes_sac::PolicyNet;
use mes_sim::QuadrupedEnv;
use mes_sim::tasks::is_fallen;

use crate::policy::{load_policy, mean_action};

/// Which policy acts in an evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Controller {
    /// The checkpoint's own actor (MLP, MELA or MoE).
    #[default]
    Network,
    /// The MES policy's experts under the fallen/upright rule (no gate).
    Switch,
}

/// The two experts of the switch, each with the stage-2 columns it reads.
pub struct Switch {
    fallen: (PolicyNet, Vec<usize>),
    upright: (PolicyNet, Vec<usize>),
    /// `fallen|upright` by name, for the JSON line.
    pub names: String,
}

impl Switch {
    /// The switch of the MES policy in `dir` (a shipped policy or a stage-2
    /// run): its `synthesis.json` names the experts (their checkpoints,
    /// relative to the workspace root where not found from here), their
    /// inputs, and in `gate_warm_start` which is `fallen` and `upright`.
    pub fn load(dir: &Path) -> Result<Self> {
        let path = [dir.join("synthesis.json"), dir.join("../../synthesis.json")]
            .into_iter()
            .find(|p| p.is_file())
            .with_context(|| {
                format!("--controller switch: {} holds no synthesis.json (not a MES policy)", dir.display())
            })?;
        let record: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path)?)
            .with_context(|| format!("parsing {}", path.display()))?;
        let Some(rule) = record.get("gate_warm_start").filter(|r| !r.is_null()) else {
            bail!("{}: no gate_warm_start, so no fallen/upright rule names its experts", path.display());
        };
        let pick = |role: &str| -> Result<(PolicyNet, Vec<usize>, String)> {
            let name = rule[role].as_str().with_context(|| format!("{}: gate_warm_start.{role}", path.display()))?;
            let experts = record["experts"].as_array().with_context(|| format!("{}: experts", path.display()))?;
            let e = experts
                .iter()
                .find(|e| e["name"] == name)
                .with_context(|| format!("{}: no expert named {name:?}", path.display()))?;
            let ck = PathBuf::from(e["checkpoint"].as_str().unwrap_or_default());
            let ck = if ck.exists() { ck } else { mes_pipeline::workspace_root().join(ck) };
            let (actor, _, _) = load_policy(&ck).with_context(|| format!("the {role} expert {name}"))?;
            let inputs: Vec<usize> = serde_json::from_value(e["inputs"].clone())
                .with_context(|| format!("{}: inputs of {name}", path.display()))?;
            Ok((actor, inputs, name.to_string()))
        };
        let (f, fi, fname) = pick("fallen")?;
        let (u, ui, uname) = pick("upright")?;
        Ok(Self { fallen: (f, fi), upright: (u, ui), names: format!("{fname}|{uname}") })
    }

    /// The switch acting in `env`: each expert's deterministic action.
    pub fn policy<'a>(&'a self, env: &QuadrupedEnv) -> impl FnMut(&QuadrupedEnv, &[f32]) -> Vec<f32> + use<'a> {
        let mut fallen = mean_action(&self.fallen.0, env.action_space(), Some(self.fallen.1.clone()));
        let mut upright = mean_action(&self.upright.0, env.action_space(), Some(self.upright.1.clone()));
        move |env, obs| if is_fallen(env.measurement()) { fallen(obs) } else { upright(obs) }
    }
}
