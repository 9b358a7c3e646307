//! The replay page of `cargo xtask play --html FILE`: one self-contained,
//! offline HTML file (its own WebGL renderer and plots, `replay/page.html`)
//! with the rollout's [`Recording`] embedded as JSON.

use std::path::Path;

use anyhow::{Context, Result, bail};
use mes_env::Step;
use mes_nn::GateWorkspace;
use mes_sac::PolicyNet;
use mes_sim::{QuadrupedEnv, Recorder, Recording};

const PAGE: &str = include_str!("replay/page.html");

/// The page for `rec`, as HTML text.
pub fn page(rec: &Recording) -> Result<String> {
    // `</` would end the script element the JSON sits in.
    let json = serde_json::to_string(rec)?.replace("</", "<\\/");
    let title = rec.title.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;");
    Ok(PAGE.replacen("__TITLE__", &title, 1).replacen("__RECORDING__", &json, 1))
}

/// Writes the page (and nothing else) to `path`, atomically.
pub fn write_page(rec: &Recording, path: &Path) -> Result<()> {
    let html = page(rec)?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let tmp = path.with_extension("html.tmp");
    std::fs::write(&tmp, html).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Records a rollout through `mes_sim::play_observed`'s hook: the shapes at
/// the reset, then every step's poses with the reward terms and, for an MES
/// policy, the gate weights of each expert (paper Figure 11 top).
#[derive(Debug)]
pub struct RolloutRecorder<'a> {
    title: String,
    gate: Option<(&'a mes_nn::BehaviourNet, GateWorkspace, Vec<f32>)>,
    experts: Vec<String>,
    recorder: Option<Recorder>,
    values: Vec<f64>,
    error: Option<anyhow::Error>,
}

impl<'a> RolloutRecorder<'a> {
    /// `experts` names the gate's experts in its order (the policy's
    /// `synthesis.json`); unnamed ones are `expert_i`.
    pub fn new(title: String, actor: Option<&'a PolicyNet>, experts: Vec<String>) -> Self {
        let gate = actor.and_then(|a| match a {
            PolicyNet::Mela(n) => Some(n.gate()),
            PolicyNet::Moe(n) => Some(n.gate()),
            PolicyNet::Mlp(_) => None,
        });
        let gate = gate.map(|g| (g, GateWorkspace::new(g), vec![0.0f32; g.num_experts()]));
        Self { title, gate, experts, recorder: None, values: Vec::new(), error: None }
    }

    /// The hook: call with the env, its observation and the step just taken
    /// (`None` after the reset).
    pub fn observe(&mut self, env: &QuadrupedEnv, obs: &[f32], step: Option<&Step>) {
        if self.error.is_some() {
            return;
        }
        if self.recorder.is_none() {
            let k = self.gate.as_ref().map_or(0, |g| g.2.len());
            let names: Vec<String> = (0..k)
                .map(|i| self.experts.get(i).cloned().unwrap_or_else(|| format!("expert_{i}")))
                .chain(env.task().term_names().iter().map(|n| n.to_string()))
                .collect();
            let series: Vec<(&str, &str, &str)> = names
                .iter()
                .enumerate()
                .map(|(i, n)| if i < k { (n.as_str(), "gate", "weight") } else { (n.as_str(), "reward", "per step") })
                .collect();
            match Recorder::new(env, &self.title, &series) {
                Ok(r) => self.recorder = Some(r),
                Err(e) => {
                    self.error = Some(e.into());
                    return;
                }
            }
        }
        self.values.clear();
        if let Some((gate, ws, alpha)) = &mut self.gate {
            gate.forward_into(obs, ws, alpha);
            self.values.extend(alpha.iter().map(|&a| f64::from(a)));
        }
        let terms = env.task().term_names().len();
        match step {
            Some(s) => {
                self.values.extend(s.info.reward_terms.iter().map(|t| t.1).chain(std::iter::repeat(0.0)).take(terms))
            }
            None => self.values.extend(std::iter::repeat_n(0.0, terms)),
        }
        self.recorder.as_mut().expect("made above").frame(env, &self.values);
    }

    pub fn finish(self) -> Result<Recording> {
        if let Some(e) = self.error {
            return Err(e);
        }
        match self.recorder {
            Some(r) => Ok(r.finish()),
            None => bail!("the rollout recorded no frame"),
        }
    }
}

/// The experts' names in a policy directory's `synthesis.json`, if it has one.
pub fn expert_names(dir: &Path) -> Vec<String> {
    let Ok(text) = std::fs::read_to_string(dir.join("synthesis.json")) else { return Vec::new() };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else { return Vec::new() };
    v["experts"]
        .as_array()
        .map(|a| a.iter().filter_map(|e| e["name"].as_str().map(str::to_owned)).collect())
        .unwrap_or_default()
}
