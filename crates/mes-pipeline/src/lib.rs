//! The two-stage MES pipeline (section 4.1) as a library.
//!
//! - [`RunConfig`]: a run's TOML file (`[env]`, `[sac]`, `[train]`,
//!   `[warm_start]`) and the env registry it builds from (`pendulum`,
//!   `quadruped` with its task).
//! - [`Controller`]: a trained quadruped policy as the on-robot stack
//!   (measurements of a 400 Hz tick in, torques out); [`load_policy`] loads
//!   a run, checkpoint or shipped expert's actor and config.
//! - [`train_run`]: one training run, fresh or resumed, with its warm start.
//! - [`Pipeline`]: a [`PipelineConfig`] (`[[expert]]`, `[stage2]`,
//!   `[profile.*]`) run into a directory: `run_stage1` trains or reuses the
//!   experts, `run_stage2` synthesises them under a behaviour network (MELA
//!   or MoE; optional gate warm start and diversity term) and trains it,
//!   `evaluate` scores every policy on the stage-2 task.
//!
//! ```no_run
//! use std::path::Path;
//! use mes_pipeline::{Options, Pipeline, PipelineConfig, workspace_root};
//!
//! let config = PipelineConfig::load(&workspace_root().join("configs/pipeline/robust_mela.toml"))?;
//! let options = Options::default(); // the quick profile
//! let pipeline = Pipeline::from_config(config, Path::new("runs/mes"), options)?;
//! let experts = pipeline.run_stage1()?;
//! let stage2 = pipeline.run_stage2(&experts)?;
//! println!("{}", pipeline.evaluate(&experts, &stage2)?);
//! # Ok::<(), mes_pipeline::PipelineError>(())
//! ```
//!
//! Relative paths in configs resolve against [`workspace_root`], this
//! repository's root.
//!
//! A run config from TOML text: unknown fields are refused, and building
//! its env checks the selected variables against the env's layout:
//!
//! ```
//! use std::path::Path;
//! use mes_env::Env;
//! use mes_pipeline::RunConfig;
//!
//! let text = r#"
//!     [env]
//!     name = "pendulum"
//!     select = ["theta_dot", "cos_theta"]
//!     [sac]
//!     hidden = [64, 64]
//!     [train]
//!     epochs = 3
//! "#;
//! let config = RunConfig::parse(text, Path::new("pendulum.toml"))?;
//! assert_eq!((config.train.epochs, config.sac.hidden.as_slice()), (3, &[64, 64][..]));
//! assert_eq!(config.make_env()?.observation_space().dim(), 2);
//! let unknown = RunConfig::parse(&text.replace("epochs", "epoch"), Path::new("pendulum.toml"));
//! assert!(unknown.unwrap_err().to_string().contains("unknown field `epoch`"));
//! # Ok::<(), mes_pipeline::PipelineError>(())
//! ```

mod controller;
mod error;
mod gate_warm_start;
mod pipeline;
mod policy;
mod run_config;
mod train;
mod warm_start;

pub use controller::{Controller, Recording, record_episode};
pub use error::{Context, PipelineError, Result};
pub use gate_warm_start::{GateWarmStart, GateWarmStartReport, gate_warm_start};
pub use pipeline::{
    DiversitySpec, ExpertSpec, Options, Pipeline, PipelineConfig, Profile, Stage2Spec, Tweak, run_pipeline,
};
pub use policy::{check_actor_fits, check_actor_matches_config, load_policy};
pub use run_config::{ENVS, EnvSpec, LayoutEnv, RunConfig, workspace_root};
pub use train::{run_summary, train_run};
pub use warm_start::{CONTROLLERS, WarmStart, WarmStartReport, warm_start};
