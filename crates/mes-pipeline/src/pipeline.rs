//! `cargo xtask pipeline`: the two-stage MES pipeline (section 4.1).
//!
//! Stage 1 trains each expert with SAC on its own task and observation
//! (or reuses a finished run); stage 2 embeds the experts' actors, grown
//! to one shape (eq. 16), in a MELA (eq. 15) or MoE (eq. 17) actor under
//! a fresh behaviour network and trains it with SAC on the stage-2 task.
//! Every stage is a normal run directory: an interrupted pipeline resumes
//! each stage from its last checkpoint. Finally every expert alone and the
//! synthesised policy are evaluated on the stage-2 task.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::{Context, Result, bail, err};
use mes_env::Catalogue;
use mes_nn::{MoeBlend, seeded_rng};
use mes_sac::{
    ActorKind, Discriminator, DiscriminatorConfig, DiversityHook, ExpertPolicy, PolicyNet, SynthesisConfig, Trainer,
    load_actor, resolve_checkpoint, synthesise,
};
use serde::{Deserialize, Serialize};

use crate::gate_warm_start::{GateWarmStart, gate_warm_start};
use crate::run_config::{RunConfig, workspace_root};
use crate::train::train_run;

/// A pipeline file (`configs/pipeline/*.toml`).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineConfig {
    /// The stage-1 experts, in the order the behaviour network weighs them.
    pub expert: Vec<ExpertSpec>,
    pub stage2: Stage2Spec,
    /// Named run lengths; `quick` is the default.
    pub profile: BTreeMap<String, Profile>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExpertSpec {
    pub name: String,
    /// The expert's run config, relative to the workspace root.
    pub config: PathBuf,
    /// With `--experts DIR`: the shipped expert `DIR/<from>` (default: the
    /// name). Two experts of one skill (section 5.4.1's four experts) name
    /// the same shipped expert under two names.
    #[serde(default)]
    pub from: Option<String>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stage2Spec {
    /// The stage-2 run config (its task and observation; `sac.actor` is set here).
    pub config: PathBuf,
    /// `mela` (blend parameters, eq. 15), `moe` (blend actions, eq. 17) or
    /// `moe_outputs` (blend pre-squash means, the earlier MoE variant).
    pub blend: String,
    /// The behaviour state `s^B`, as observation variable names; all when absent.
    #[serde(default)]
    pub gate_vars: Option<Vec<String>>,
    /// Beyond the paper: fit the gate to a fallen/upright switch and fill
    /// the replay buffer with that switch's transitions before stage 2.
    #[serde(default)]
    pub gate_warm_start: Option<GateWarmStart>,
    /// The diversity term of section 4.3 (eqs. 19-20); off when absent.
    #[serde(default)]
    pub diversity: Option<DiversitySpec>,
    /// Start stage 2's critics from this expert's (by name), grown to the
    /// stage-2 input with zero weights (eq. 16), instead of fresh ones.
    #[serde(default)]
    pub critics_from: Option<String>,
}

/// `[stage2.diversity]`: the discriminator state `s^D` and `q_phi`'s settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiversitySpec {
    /// `s^D` as observation variable names (paper: orientation and
    /// velocity, 6 values: `["gravity", "base_lin_vel"]`).
    pub vars: Vec<String>,
    #[serde(default)]
    pub discriminator: DiscriminatorConfig,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    pub expert_epochs: usize,
    pub stage2_epochs: usize,
    /// Overrides `train.steps_per_epoch` of every stage.
    #[serde(default)]
    pub steps_per_epoch: Option<usize>,
    /// Overrides `train.eval_episodes` of every stage.
    #[serde(default)]
    pub eval_episodes: Option<usize>,
}

impl PipelineConfig {
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let config: Self = toml::from_str(&text).map_err(|e| err!("{}: {e}", path.display()))?;
        config.validate().map_err(|e| err!("{}: {e}", path.display()))?;
        Ok(config)
    }

    fn validate(&self) -> Result<()> {
        if self.expert.is_empty() {
            bail!("field `expert`: the pipeline needs at least one expert");
        }
        let mut names: Vec<&str> = self.expert.iter().map(|e| e.name.as_str()).collect();
        names.sort_unstable();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            bail!("field `expert.name` = {:?}: two experts share the name", w[0]);
        }
        if let Some(e) = self.expert.iter().find(|e| e.name.is_empty() || e.name.contains(['/', '\\', '='])) {
            bail!("field `expert.name` = {:?}: must be non-empty without `/`, `\\` or `=`", e.name);
        }
        if let Some(g) = &self.stage2.gate_warm_start {
            g.validate(&self.expert.iter().map(|e| e.name.as_str()).collect::<Vec<_>>())?;
        }
        if let Some(name) = &self.stage2.critics_from
            && !self.expert.iter().any(|e| &e.name == name)
        {
            bail!("field `stage2.critics_from` = {name:?}: no such expert");
        }
        if let Some(d) = &self.stage2.diversity {
            d.discriminator.validate().map_err(|e| err!("field `stage2.{e}`"))?;
            if d.vars.is_empty() {
                bail!("field `stage2.diversity.vars`: name at least one observation variable");
            }
            if self.expert.len() < 2 {
                bail!("field `stage2.diversity`: the discriminator tells at least 2 experts apart");
            }
        }
        if !["mela", "moe", "moe_outputs"].contains(&self.stage2.blend.as_str()) {
            bail!("field `stage2.blend` = {:?}: must be `mela`, `moe` or `moe_outputs`", self.stage2.blend);
        }
        for (name, p) in &self.profile {
            if p.expert_epochs == 0 || p.stage2_epochs == 0 {
                bail!("field `profile.{name}`: epochs must be positive");
            }
            if p.steps_per_epoch == Some(0) || p.eval_episodes == Some(0) {
                bail!("field `profile.{name}`: steps_per_epoch and eval_episodes must be positive");
            }
        }
        Ok(())
    }

    fn profile(&self, name: &str) -> Result<&Profile> {
        self.profile.get(name).ok_or_else(|| {
            let known: Vec<&str> = self.profile.keys().map(String::as_str).collect();
            err!("field `profile.{name}`: no such profile; known: {}", known.join(", "))
        })
    }

    /// The stage-2 actor kind for this pipeline's blend and expert count.
    fn actor_kind(&self) -> ActorKind {
        let experts = self.expert.len();
        match self.stage2.blend.as_str() {
            "moe" => ActorKind::Moe { experts, blend: MoeBlend::SquashedGaussian },
            "moe_outputs" => ActorKind::Moe { experts, blend: MoeBlend::Outputs },
            _ => ActorKind::Mela { experts },
        }
    }
}

/// A last change to every stage's run config.
pub type Tweak = Box<dyn Fn(&mut RunConfig)>;

/// How one pipeline run is made.
#[non_exhaustive]
pub struct Options {
    pub profile: String,
    pub seed: Option<u64>,
    pub reuse: Vec<(String, PathBuf)>,
    /// Applied to every stage's run config last (tests shrink the networks).
    pub tweak: Option<Tweak>,
}

impl Default for Options {
    /// The `quick` profile, the files' own seeds, every stage trained.
    fn default() -> Self {
        Self { profile: "quick".into(), seed: None, reuse: Vec::new(), tweak: None }
    }
}

impl std::fmt::Debug for Options {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Options")
            .field("profile", &self.profile)
            .field("seed", &self.seed)
            .field("reuse", &self.reuse)
            .field("tweak", &self.tweak.is_some())
            .finish()
    }
}

/// Runs (or resumes) both stages into `out`; returns the summary also
/// written to `out/pipeline.json`.
pub fn run_pipeline(config: &PipelineConfig, out: &Path, options: Options) -> Result<serde_json::Value> {
    Pipeline::from_config(config.clone(), out, options)?.run()
}

/// One pipeline run into a directory, its configs checked: `run_stage1`
/// (train or reuse the experts), `run_stage2` (synthesise and train the
/// MES policy), `evaluate` (every policy on the stage-2 task), or `run` for
/// all three. Every stage resumes from its last checkpoint.
pub struct Pipeline {
    config: PipelineConfig,
    out: PathBuf,
    options: Options,
    expert_configs: Vec<RunConfig>,
    stage2: RunConfig,
    layout: mes_env::ObsLayout,
    gate_inputs: Vec<usize>,
    expert_inputs: Vec<Vec<usize>>,
}

impl std::fmt::Debug for Pipeline {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pipeline")
            .field("out", &self.out)
            .field("profile", &self.options.profile)
            .finish_non_exhaustive()
    }
}

impl Pipeline {
    /// Reads and checks every stage's config, every reused run and every
    /// expert's observation against stage 2's, before anything trains.
    pub fn from_config(config: PipelineConfig, out: &Path, options: Options) -> Result<Self> {
        let (expert_configs, stage2, layout, gate_inputs, expert_inputs) = check(&config, &options)?;
        Ok(Self { config, out: out.to_path_buf(), options, expert_configs, stage2, layout, gate_inputs, expert_inputs })
    }

    /// All three steps; the summary is also written to `OUT/pipeline.json`.
    pub fn run(&self) -> Result<serde_json::Value> {
        // One pipeline per directory for the whole run (each stage's
        // trainer also locks its own run directory).
        let _lock = mes_sac::run_dir::RunLock::acquire(&self.out)?;
        let experts = self.run_stage1()?;
        let stage2 = self.run_stage2(&experts)?;
        self.evaluate(&experts, &stage2)
    }

    /// The stage-1 run directory of each expert (trained into
    /// `OUT/experts/<name>/`, or the reused run).
    pub fn run_stage1(&self) -> Result<Vec<PathBuf>> {
        claim::claim_pipeline_dir(&self.out)?;
        stage1(&self.config, &self.out, &self.options, &self.expert_configs)
    }

    /// Synthesises the MES actor from the experts in `expert_dirs` and
    /// trains it into `OUT/stage2/`; returns that directory.
    pub fn run_stage2(&self, expert_dirs: &[PathBuf]) -> Result<PathBuf> {
        stage2(self, expert_dirs)
    }

    /// Every expert alone and the MES policy of `stage2_dir` on the stage-2
    /// task, and the gate's use of the experts; writes `OUT/pipeline.json`.
    pub fn evaluate(&self, expert_dirs: &[PathBuf], stage2_dir: &Path) -> Result<serde_json::Value> {
        let loaded = load_experts(&self.config, self.expert_inputs.clone(), expert_dirs)?;
        let experts: Vec<ExpertPolicy> = loaded.into_iter().map(|(e, _)| e).collect();
        let summary = summarise(&self.config, &self.stage2, &experts, expert_dirs, stage2_dir)?;
        std::fs::write(self.out.join("pipeline.json"), serde_json::to_string_pretty(&summary)? + "\n")?;
        Ok(summary)
    }
}

type Checked = (Vec<RunConfig>, RunConfig, mes_env::ObsLayout, Vec<usize>, Vec<Vec<usize>>);

/// Every config read and checked before anything trains.
fn check(config: &PipelineConfig, options: &Options) -> Result<Checked> {
    let profile = config.profile(&options.profile)?.clone();
    for (name, _) in &options.reuse {
        if !config.expert.iter().any(|e| &e.name == name) {
            bail!("--expert-run {name}=...: the pipeline has no expert {name:?}");
        }
    }
    let stage_config = |path: &Path, epochs: usize| -> Result<RunConfig> {
        let mut c = RunConfig::load(&workspace_root().join(path))?;
        c.train.epochs = epochs;
        if let Some(s) = profile.steps_per_epoch {
            c.train.steps_per_epoch = s;
        }
        if let Some(e) = profile.eval_episodes {
            c.train.eval_episodes = e;
        }
        if let Some(s) = options.seed {
            c.train.seed = s;
        }
        if let Some(tweak) = &options.tweak {
            tweak(&mut c);
        }
        c.validate().with_context(|| format!("{} in the pipeline", path.display()))?;
        Ok(c)
    };
    // Every config is read and checked before anything trains.
    let expert_configs =
        config.expert.iter().map(|e| stage_config(&e.config, profile.expert_epochs)).collect::<Result<Vec<_>>>()?;
    let mut stage2 = stage_config(&config.stage2.config, profile.stage2_epochs)?;
    stage2.sac.actor = config.actor_kind();
    stage2.validate().with_context(|| format!("{} as stage 2", config.stage2.config.display()))?;
    let stage2_env = stage2.make_env()?;
    let layout = stage2_env.layout().clone();
    let gate_inputs = match &config.stage2.gate_vars {
        Some(names) => layout.columns(names).map_err(|e| err!("field `stage2.gate_vars`: {e}"))?,
        None => (0..layout.dim()).collect(),
    };
    let mut expert_inputs = Vec::new();
    for (spec, run) in config.expert.iter().zip(&expert_configs) {
        // A reused run is checked against the config it was made with.
        let reused = match options.reuse.iter().find(|(n, _)| n == &spec.name) {
            Some((_, dir)) => {
                resolve_checkpoint(dir).with_context(|| format!("--expert-run {}={}", spec.name, dir.display()))?;
                Some(RunConfig::load(&dir.join("config.toml"))?)
            }
            None => None,
        };
        if let Some(r) = &reused {
            // A reused run must be of the expert's task (a trot run is no gait-recovery expert).
            let kind = |c: &RunConfig| c.env.task.as_ref().map(std::mem::discriminant);
            if kind(r) != kind(run) || r.env.name != run.env.name {
                let describe = |c: &RunConfig| match &c.env.task {
                    Some(t) => format!("task `{}` (env `{}`)", task_name(t), c.env.name),
                    None => format!("env `{}` (no task)", c.env.name),
                };
                bail!(
                    "expert {}: the reused run is of {}, the expert's config ({}) of {}",
                    spec.name,
                    describe(r),
                    spec.config.display(),
                    describe(run)
                );
            }
        }
        let run = reused.as_ref().unwrap_or(run);
        // MES blends actions or weights: every expert must map actions to joints as stage 2 does.
        if run.env.sim_config().control != stage2.env.sim_config().control {
            bail!(
                "expert {}: its `env.sim.control` (action mapping, PD loop) differs from stage 2's ({})",
                spec.name,
                config.stage2.config.display()
            );
        }
        expert_inputs.push(check_expert(&spec.name, run, stage2_env.as_ref(), &expert_configs[0], config)?);
    }
    Ok((expert_configs, stage2, layout, gate_inputs, expert_inputs))
}

fn stage1(
    config: &PipelineConfig,
    out: &Path,
    options: &Options,
    expert_configs: &[RunConfig],
) -> Result<Vec<PathBuf>> {
    let mut expert_dirs = Vec::new();
    for (spec, run) in config.expert.iter().zip(expert_configs) {
        let dir = match options.reuse.iter().find(|(n, _)| n == &spec.name) {
            Some((_, dir)) => dir.clone(),
            None => {
                let dir = out.join("experts").join(&spec.name);
                std::fs::create_dir_all(&dir)?;
                let resume = dir.join("checkpoints/latest").exists();
                eprintln!(
                    "stage 1, expert {} -> {}{}",
                    spec.name,
                    dir.display(),
                    if resume { " (resuming)" } else { "" }
                );
                train_run(run, &dir, resume).with_context(|| format!("stage 1, expert {}", spec.name))?;
                dir
            }
        };
        expert_dirs.push(dir);
    }
    Ok(expert_dirs)
}

fn stage2(p: &Pipeline, expert_dirs: &[PathBuf]) -> Result<PathBuf> {
    let (config, out, stage2, layout) = (&p.config, &p.out, &p.stage2, &p.layout);
    let gate_inputs = p.gate_inputs.clone();
    let loaded = load_experts(config, p.expert_inputs.clone(), expert_dirs)?;
    let record = SynthesisRecord {
        blend: config.stage2.blend.clone(),
        experts: loaded
            .iter()
            .map(|(e, ck)| ExpertRecord {
                name: e.name.clone(),
                checkpoint: ck.display().to_string(),
                inputs: e.inputs.clone(),
            })
            .collect(),
        gate_inputs: gate_inputs.clone(),
        gate_warm_start: config.stage2.gate_warm_start.clone(),
        diversity: config.stage2.diversity.clone(),
    };
    let experts: Vec<ExpertPolicy> = loaded.into_iter().map(|(e, _)| e).collect();
    let synthesis = SynthesisConfig {
        kind: stage2.sac.actor,
        obs_dim: layout.dim(),
        gate_inputs,
        gate_hidden: stage2.sac.hidden.clone(),
    };
    // The gate's own stream, so resuming rebuilds the same starting actor.
    let actor = synthesise(experts.clone(), &synthesis, &mut seeded_rng(stage2.train.seed ^ 0x6761_7465))?;
    let stage2_dir = out.join("stage2");
    let toml = stage2.to_toml();
    let resume = stage2_dir.join("checkpoints/latest").exists();
    if resume {
        mes_sac::run_dir::mark(&stage2_dir, "run")?;
    } else {
        mes_sac::run_dir::claim(&stage2_dir, "run", false)?;
    }
    let (env, eval_env) = (stage2.make_env()?, stage2.make_env()?);
    let (sac, train) = (stage2.sac.clone(), stage2.train.clone());
    let record_path = stage2_dir.join("synthesis.json");
    if resume {
        // Restoring would keep the checkpoint's actor whatever the experts
        // are now: refuse to mix a stage 2 with experts it was not built on.
        let text =
            std::fs::read_to_string(&record_path).with_context(|| format!("reading {}", record_path.display()))?;
        let was: SynthesisRecord =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", record_path.display()))?;
        if was != record {
            bail!(
                "{} was built from other experts or gate inputs than this pipeline's ({}: {}; now: {}); \
                 choose another --out or remove that stage",
                stage2_dir.display(),
                record_path.display(),
                text.trim(),
                serde_json::to_string(&record)?
            );
        }
    } else {
        std::fs::write(stage2_dir.join("config.toml"), &toml)?;
        std::fs::write(&record_path, serde_json::to_string_pretty(&record)? + "\n")?;
    }
    eprintln!(
        "stage 2, {} of {} experts -> {}{}",
        config.stage2.blend,
        experts.len(),
        stage2_dir.display(),
        if resume { " (resuming)" } else { "" }
    );
    let mut trainer = Trainer::new(sac, train, env, eval_env, &stage2_dir, toml)?;
    if let Some(d) = &config.stage2.diversity {
        let columns = layout.columns(&d.vars).map_err(|e| err!("field `stage2.diversity.vars`: {e}"))?;
        let disc =
            Discriminator::new(d.discriminator.clone(), columns.len(), experts.len(), stage2.train.seed ^ 0x4449_5645)?;
        trainer.set_reward_hook(Box::new(DiversityHook::new(disc, columns)?));
    }
    if let (Some(name), false) = (&config.stage2.critics_from, resume) {
        let i = config.expert.iter().position(|e| &e.name == name).context("critics_from: no such expert")?;
        let (q1, q2, v) = expert_critics(&expert_dirs[i], &experts[i].inputs, stage2, layout.dim())
            .with_context(|| format!("field `stage2.critics_from` = {name:?}"))?;
        trainer.sac_mut().init_critics(q1, q2, v)?;
    }
    let mut actor = actor;
    if resume {
        trainer.set_actor(actor)?;
        trainer.restore().with_context(|| format!("resuming {}", stage2_dir.display()))?;
    } else {
        let mut start = serde_json::Map::new();
        if let Some(g) = &config.stage2.gate_warm_start {
            let names: Vec<&str> = config.expert.iter().map(|e| e.name.as_str()).collect();
            let indices = g.validate(&names)?;
            let report = gate_warm_start(stage2, g, indices, &experts, &mut actor, &mut trainer)
                .context("stage 2, gate warm start")?;
            eprintln!(
                "stage 2, gate warm start: {} switch transitions (return {:.1}), gate accuracy {:.3}",
                report.transitions, report.switch_return_mean, report.fit_accuracy
            );
            start.insert("gate_warm_start".into(), serde_json::to_value(&report)?);
        }
        trainer.set_actor(actor)?;
        // The starting policy on the run's own evaluation episodes, before any update.
        let (mean, std) = trainer.evaluate(stage2.train.eval_episodes);
        start.insert("eval_return_mean".into(), mean.into());
        start.insert("eval_return_std".into(), std.into());
        std::fs::write(stage2_dir.join("start.json"), serde_json::to_string_pretty(&start)? + "\n")?;
    }
    trainer.run().context("stage 2")?;
    Ok(stage2_dir)
}

/// What stage 2 needs of an expert, checked before anything trains: a
/// plain MLP actor (and, for MELA, the depth of the first expert's), the
/// stage-2 action space, and every observation variable present in the
/// stage-2 observation at the same width. Returns its stage-2 columns.
fn check_expert(
    name: &str,
    run: &RunConfig,
    stage2_env: &dyn crate::run_config::LayoutEnv,
    first: &RunConfig,
    config: &PipelineConfig,
) -> Result<Vec<usize>> {
    if run.sac.actor != ActorKind::Mlp {
        bail!("expert {name}: field `sac.actor` = {:?}: stage-1 experts are plain MLPs", run.sac.actor);
    }
    if config.stage2.blend == "mela" && run.sac.hidden.len() != first.sac.hidden.len() {
        bail!(
            "expert {name}: field `sac.hidden` = {:?}: MELA blends experts of one depth, and expert {} has {:?}",
            run.sac.hidden,
            config.expert[0].name,
            first.sac.hidden
        );
    }
    let env = run.make_env()?;
    let (a, b) = (env.action_space(), stage2_env.action_space());
    if a.low() != b.low() || a.high() != b.high() {
        bail!("expert {name}: its action space ({} wide) is not the stage-2 one ({} wide)", a.dim(), b.dim());
    }
    let stage2_layout = stage2_env.layout();
    for var in env.layout().vars() {
        match stage2_layout.range(&var.name) {
            Some(r) if r.len() == var.width => {}
            Some(r) => bail!(
                "expert {name}: observation variable `{}` is {} wide, {} in the stage-2 observation",
                var.name,
                var.width,
                r.len()
            ),
            None => bail!(
                "expert {name}: observation variable `{}` is not in the stage-2 observation (add it to its `vars`)",
                var.name
            ),
        }
    }
    let names: Vec<&str> = env.layout().names().collect();
    Ok(stage2_layout.columns(&names)?)
}

/// An expert's critics grown to the stage-2 input (eq. 16): Q reads the
/// stage-2 observation and the action (columns `obs_dim..obs_dim + act`),
/// V the observation; the new input weights are zero, so each computes what
/// it did on the expert's own columns. V only for the V-network variant.
fn expert_critics(
    dir: &Path,
    inputs: &[usize],
    stage2: &RunConfig,
    obs_dim: usize,
) -> Result<(mes_nn::Mlp, mes_nn::Mlp, Option<mes_nn::Mlp>)> {
    use mes_nn::{AugmentSpec, Mlp};
    let ck = resolve_checkpoint(dir)?;
    let load = |name: &str| -> Result<Mlp> {
        let path = ck.join(name);
        mes_nn::load::<Mlp>(&path).with_context(|| format!("reading {}", path.display()))
    };
    let grow = |net: &Mlp, old: Vec<usize>, width: usize| -> Result<Mlp> {
        let mut sizes = vec![width];
        sizes.extend(&stage2.sac.hidden);
        sizes.push(1);
        Ok(net.augment(&AugmentSpec { sizes, old_inputs: old, new_inputs: (0..width).collect() })?)
    };
    let (q1, q2) = (load("q1.safetensors")?, load("q2.safetensors")?);
    let act = q1.config().sizes[0]
        .checked_sub(inputs.len())
        .context("the expert's Q reads fewer values than its observation")?;
    let q_inputs: Vec<usize> = inputs.iter().copied().chain(obs_dim..obs_dim + act).collect();
    let (q1, q2) = (grow(&q1, q_inputs.clone(), obs_dim + act)?, grow(&q2, q_inputs, obs_dim + act)?);
    let v = match (stage2.sac.variant, ck.join("v.safetensors").exists()) {
        (mes_sac::Variant::ValueNet, true) => Some(grow(&load("v.safetensors")?, inputs.to_vec(), obs_dim)?),
        _ => None,
    };
    Ok((q1, q2, v))
}

/// What a stage-2 run was synthesised from (`stage2/synthesis.json`).
#[derive(Debug, PartialEq, Serialize, Deserialize)]
struct SynthesisRecord {
    blend: String,
    experts: Vec<ExpertRecord>,
    gate_inputs: Vec<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    gate_warm_start: Option<GateWarmStart>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    diversity: Option<DiversitySpec>,
}

#[derive(Debug, PartialEq, Serialize, Deserialize)]
struct ExpertRecord {
    name: String,
    /// The stage-1 checkpoint whose actor was embedded.
    checkpoint: String,
    /// Its stage-2 observation columns.
    inputs: Vec<usize>,
}

/// Each expert's stage-1 actor, reading the stage-2 columns `inputs`, and
/// the checkpoint it came from.
fn load_experts(
    config: &PipelineConfig,
    inputs: Vec<Vec<usize>>,
    dirs: &[PathBuf],
) -> Result<Vec<(ExpertPolicy, PathBuf)>> {
    config
        .expert
        .iter()
        .zip(inputs)
        .zip(dirs)
        .map(|((spec, inputs), dir)| {
            let (actor, ck) = load_actor(dir).with_context(|| format!("expert {}: {}", spec.name, dir.display()))?;
            let PolicyNet::Mlp(net) = actor else {
                bail!(
                    "expert {}: {} holds a `{}` actor; stage 1 trains plain MLPs",
                    spec.name,
                    ck.display(),
                    actor.kind()
                );
            };
            if inputs.len() != net.config().sizes[0] {
                bail!(
                    "expert {}: {} reads {} inputs, its observation's variables are {} wide",
                    spec.name,
                    ck.display(),
                    net.config().sizes[0],
                    inputs.len()
                );
            }
            Ok((ExpertPolicy { name: spec.name.clone(), net, inputs }, ck))
        })
        .collect()
}

fn task_name(t: &mes_sim::tasks::TaskConfig) -> &'static str {
    use mes_sim::tasks::TaskConfig as T;
    match t {
        T::Stand { .. } => "stand",
        T::GaitRecovery { .. } => "gait_recovery",
        T::Trot { .. } => "trot",
        T::RobustLocomotion { .. } => "robust_locomotion",
    }
}

mod claim;
mod summary;
#[cfg(test)]
mod tests;

use summary::summarise;
