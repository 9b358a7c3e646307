//! `cargo xtask play`: run the baseline trot controller or a trained policy
//! in the simulator; `cargo xtask record-reference`: record the baseline's
//! gait cycle as the trot task's imitation reference.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use mes_sac::{PolicyWorkspace, forward_one, scale_action};
use mes_sim::tasks::TaskConfig;
use mes_sim::{BaselineTrot, Measurement, PlaySummary, QuadrupedConfig, QuadrupedEnv, TrotConfig, play_observed};
use plotters::prelude::*;

use mes_pipeline::RunConfig;

use crate::policy::{check_actor_fits, load_policy};
use crate::replay::RolloutRecorder;

#[derive(clap::Args)]
pub struct PlayArgs {
    /// The robot: `quadruped` or `dual-arm` (whose controller is `baseline`).
    #[arg(long, default_value = "quadruped")]
    robot: String,
    /// A model-based controller: `baseline-trot` (`baseline` for the dual arm).
    #[arg(long, required_unless_present = "checkpoint", conflicts_with = "checkpoint")]
    controller: Option<String>,
    /// A trained policy (run or checkpoint directory); plays in its run's env.
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// For a controller: a run config whose `[env]` it plays in (default:
    /// the default simulator, standing task for the reward column).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Gait parameters for `baseline-trot` (a TOML `TrotConfig`).
    #[arg(long)]
    trot: Option<PathBuf>,
    /// Parameters of the dual arm's `baseline` (a TOML `BaselineConfig`;
    /// default `configs/dual_arm/baseline/near_end.toml`).
    #[arg(long)]
    baseline: Option<PathBuf>,
    /// The dual arm's cell (a TOML `CellConfig`, e.g.
    /// `configs/dual_arm/scenes/torus_low_wall.toml`; default
    /// `configs/dual_arm/scenes/low_wall.toml`); `--seed` > 0 randomises around it.
    #[arg(long)]
    cell: Option<PathBuf>,
    #[arg(long, default_value_t = 20.0, allow_hyphen_values = true)]
    seconds: f64,
    #[arg(long, default_value_t = 0, value_parser = crate::cli::parse_seed, allow_hyphen_values = true)]
    seed: u64,
    /// Also write `trace.csv`, `summary.json`, `gait.svg` and
    /// `recording.json` (the replay's data) here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write the rollout as one self-contained replay page (HTML, works
    /// offline): the robot in 3D, play/pause/scrub, and time plots.
    #[arg(long)]
    html: Option<PathBuf>,
    #[command(flatten)]
    output: crate::report::Output,
}

fn trot_config(path: Option<&Path>) -> Result<TrotConfig> {
    let Some(path) = path else { return Ok(TrotConfig::default()) };
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let c: TrotConfig = toml::from_str(&text).with_context(|| format!("{}", path.display()))?;
    c.validate().with_context(|| format!("{}", path.display()))?;
    Ok(c)
}

/// The env a controller plays in: the config's quadruped env, or the
/// default simulator with the standing task.
fn controller_env(config: Option<&Path>, seconds: f64) -> Result<QuadrupedEnv> {
    let mut spec = match config {
        Some(path) => {
            let c = RunConfig::load(path)?;
            if c.env.name != "quadruped" {
                bail!("{}: `env.name` = {:?}: a controller plays the quadruped env", path.display(), c.env.name);
            }
            c.env
        }
        None => {
            let mut spec = mes_pipeline::EnvSpec::new("quadruped");
            spec.sim = Some(QuadrupedConfig::default());
            spec.task = Some(TaskConfig::Stand { reward: "configs/rewards/stand.toml".into(), joint_noise: 0.0 });
            spec
        }
    };
    let mut sim = spec.sim_config();
    sim.episode_s = sim.episode_s.max(seconds + 1.0);
    spec.sim = Some(sim);
    Ok(spec.quadruped()?)
}

pub fn run(args: &PlayArgs) -> Result<()> {
    if !(args.seconds.is_finite() && args.seconds > 0.0 && args.seconds <= 3600.0) {
        bail!("--seconds {}: must be in (0, 3600]", args.seconds);
    }
    if let Some(out) = &args.out {
        refuse_run_dir(out)?;
    }
    match args.robot.as_str() {
        "quadruped" => {}
        "dual-arm" => {
            return crate::play_dual_arm::run(&crate::play_dual_arm::DualArmPlay {
                controller: args.controller.as_deref(),
                checkpoint: args.checkpoint.as_deref(),
                seconds: args.seconds,
                seed: args.seed,
                baseline: args.baseline.as_deref(),
                cell: args.cell.as_deref(),
                out: args.out.as_deref(),
                html: args.html.as_deref(),
                output: args.output,
            });
        }
        other => bail!("--robot {other:?}: known robots: quadruped, dual-arm"),
    }
    let record = args.html.is_some() || args.out.is_some();
    let (name, summary, trace, recording) = match (&args.controller, &args.checkpoint) {
        (Some(controller), None) => {
            if controller != "baseline-trot" {
                bail!("--controller {controller:?}: known controllers: baseline-trot");
            }
            let mut env = controller_env(args.config.as_deref(), args.seconds)?;
            let mut trot = BaselineTrot::new(env.model(), trot_config(args.trot.as_deref())?)?;
            let mut rec = RolloutRecorder::new(controller.clone(), None, Vec::new());
            let (summary, trace) =
                play_observed(&mut env, args.seed, args.seconds, &mut |e, _| trot.act(e), &mut |e, obs, s| {
                    if record {
                        rec.observe(e, obs, s)
                    }
                });
            (controller.clone(), summary, trace, if record { Some(rec.finish()?) } else { None })
        }
        (None, Some(ck)) => {
            let (actor, config, dir) = load_policy(ck)?;
            if config.env.name != "quadruped" || config.env.random_inputs > 0 || config.env.select.is_some() {
                bail!("{}: play needs a run on the quadruped env without random inputs or env.select", dir.display());
            }
            let mut spec = config.env.clone();
            let mut sim = spec.sim_config();
            sim.episode_s = sim.episode_s.max(args.seconds + 1.0);
            spec.sim = Some(sim);
            let mut env = spec.quadruped()?;
            let space = mes_env::Env::action_space(&env).clone();
            check_actor_fits(&actor, mes_env::Env::observation_space(&env).dim(), space.dim(), &dir)?;
            let mut ws = PolicyWorkspace::new(&actor);
            let d = space.dim();
            let (mut raw, mut a) = (vec![0.0f32; 2 * d], vec![0.0f32; d]);
            let title = format!("policy {}", dir.display());
            let mut rec = RolloutRecorder::new(title.clone(), Some(&actor), crate::replay::expert_names(&dir));
            let (summary, trace) = play_observed(
                &mut env,
                args.seed,
                args.seconds,
                &mut |_, obs| {
                    forward_one(&actor, obs, &mut ws, &mut raw);
                    let squashed: Vec<f32> = raw[..d].iter().map(|x| x.tanh()).collect();
                    scale_action(&squashed, space.low(), space.high(), &mut a);
                    a.clone()
                },
                &mut |e, obs, s| {
                    if record {
                        rec.observe(e, obs, s)
                    }
                },
            );
            (title, summary, trace, if record { Some(rec.finish()?) } else { None })
        }
        _ => bail!("give exactly one of --controller and --checkpoint"),
    };
    let json = serde_json::json!({
        "controller": name,
        "seed": args.seed,
        "duration_s": summary.duration_s,
        "forward_velocity_mean": summary.forward_velocity_mean,
        "fell": summary.fell,
        "distance_m": summary.distance_m,
        "steps": summary.steps,
        "reward_mean": summary.reward_mean,
    });
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        std::fs::write(out.join("trace.csv"), trace_csv(&trace))
            .with_context(|| format!("writing {}", out.display()))?;
        gait_plot(&trace, &summary, &out.join("gait.svg"))?;
        if let Some(rec) = &recording {
            std::fs::write(out.join("recording.json"), serde_json::to_string(rec)?)
                .with_context(|| format!("writing {}", out.join("recording.json").display()))?;
        }
    }
    if let (Some(path), Some(rec)) = (&args.html, &recording) {
        crate::replay::write_page(rec, path)?;
    }
    let mut t = crate::report::Table::new(
        format!("played {name} (seed {})", args.seed),
        &["time", "distance", "forward speed", "fell", "reward/step"],
    );
    t.row(vec![
        format!("{:.2} s", summary.duration_s),
        format!("{:.2} m", summary.distance_m),
        format!("{:.2} m/s", summary.forward_velocity_mean),
        if summary.fell { "yes".into() } else { "no".into() },
        format!("{:.3}", summary.reward_mean),
    ]);
    if let Some(out) = &args.out {
        t.note(format!("trace, gait plot and recording in {}", out.display()));
    }
    if let Some(path) = &args.html {
        t.note(format!("replay page: {} (open it in a browser)", path.display()));
    }
    crate::report::finish(args.output, &json, &t, args.out.as_deref())
}

fn trace_csv(trace: &[Measurement]) -> String {
    let mut s = String::from("time_s,x,y,z,vx,vy,vz,roll,pitch,yaw,contact_LF,contact_RF,contact_LH,contact_RH\n");
    for m in trace {
        let c = m.foot_contact.map(|c| c as u8);
        writeln!(
            s,
            "{:.3},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{},{},{},{}",
            m.time_s,
            m.base_pos[0],
            m.base_pos[1],
            m.base_pos[2],
            m.lin_vel[0],
            m.lin_vel[1],
            m.lin_vel[2],
            m.roll_pitch[0],
            m.roll_pitch[1],
            m.yaw,
            c[0],
            c[1],
            c[2],
            c[3]
        )
        .expect("writing to a String");
    }
    s
}

/// Two panels over the first 4 s after the first second: foot contacts (a
/// bar per foot where it is on the ground) and forward base velocity.
fn gait_plot(trace: &[Measurement], summary: &PlaySummary, path: &Path) -> Result<()> {
    let t0 = trace.first().map_or(0.0, |m| m.time_s) + 1.0;
    let window: Vec<&Measurement> = trace.iter().filter(|m| m.time_s >= t0 && m.time_s <= t0 + 4.0).collect();
    let root = SVGBackend::new(path, (900, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(240);
    let t1 = t0 + 4.0;
    let mut c = ChartBuilder::on(&top)
        .caption("foot contacts (baseline trot)", ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(t0..t1, -0.5..3.5)?;
    let legs = ["LF", "RF", "LH", "RH"];
    c.configure_mesh()
        .disable_mesh()
        .y_labels(5)
        .y_label_formatter(&|y: &f64| {
            if (y - y.round()).abs() < 1e-6 && *y >= 0.0 {
                legs.get(y.round() as usize).map_or(String::new(), |s| s.to_string())
            } else {
                String::new()
            }
        })
        .x_desc("time (s)")
        .draw()?;
    let dt = 1.0 / 25.0;
    for (leg, colour) in legs.iter().enumerate().map(|(i, _)| (i, Palette99::pick(i).to_rgba())) {
        c.draw_series(window.iter().filter(|m| m.foot_contact[leg]).map(|m| {
            let y = leg as f64;
            Rectangle::new([(m.time_s - dt / 2.0, y - 0.35), (m.time_s + dt / 2.0, y + 0.35)], colour.filled())
        }))?;
    }
    let vmax = window.iter().map(|m| m.lin_vel[0].abs()).fold(0.5, f64::max) * 1.2;
    let mut c = ChartBuilder::on(&bottom)
        .caption(
            format!(
                "forward base velocity (mean {:.2} m/s over {:.0} s)",
                summary.forward_velocity_mean, summary.duration_s
            ),
            ("sans-serif", 18),
        )
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(t0..t1, -vmax..vmax)?;
    c.configure_mesh().x_desc("time (s)").y_desc("m/s").draw()?;
    c.draw_series(LineSeries::new(window.iter().map(|m| (m.time_s, m.lin_vel[0])), &BLUE))?;
    root.present()?;
    Ok(())
}

#[derive(clap::Args)]
pub struct RecordArgs {
    /// Gait parameters (a TOML `TrotConfig`); defaults otherwise.
    #[arg(long)]
    trot: Option<PathBuf>,
    #[arg(long, default_value_t = 30.0, allow_hyphen_values = true)]
    seconds: f64,
    /// Seconds discarded at the start while the gait settles.
    #[arg(long, default_value_t = 5.0, allow_hyphen_values = true)]
    settle: f64,
    #[arg(long, default_value_t = 0, value_parser = crate::cli::parse_seed, allow_hyphen_values = true)]
    seed: u64,
    /// Where the reference CSV goes (relative to the current directory).
    /// The shipped one is `assets/quadruped/trot_reference.csv`.
    #[arg(long)]
    out: PathBuf,
    /// Replace `--out` if it exists (the shipped reference, say).
    #[arg(long)]
    force: bool,
}

/// `play --out` writes `summary.json`, `trace.csv` and more: never into
/// a run, pipeline or expert directory (whose `summary.json` is the run's).
pub fn refuse_run_dir(out: &Path) -> Result<()> {
    let ours = mes_sac::run_dir::is_marked(out) || out.join("checkpoints").is_dir() || out.join("state.json").is_file();
    if ours {
        bail!("--out {}: that is a run or expert directory; play writes its trace elsewhere", out.display());
    }
    Ok(())
}

pub fn record(args: &RecordArgs) -> Result<()> {
    if !(args.seconds.is_finite() && args.seconds > 0.0 && args.seconds <= 3600.0) {
        bail!("--seconds {}: must be in (0, 3600]", args.seconds);
    }
    if !(args.settle.is_finite() && args.settle >= 0.0 && args.settle < args.seconds) {
        bail!(
            "--settle {} with --seconds {}: the reference is recorded after the settling time, so --settle must be \
             in [0, --seconds)",
            args.settle,
            args.seconds
        );
    }
    // Checked before any work: a reference already there (the shipped one
    // the trot task imitates) is replaced only when asked.
    if args.out.exists() && !args.force {
        bail!("--out {} exists: pass --force to replace it (or write elsewhere)", args.out.display());
    }
    let mut env = controller_env(None, args.seconds)?;
    let mut trot = BaselineTrot::new(env.model(), trot_config(args.trot.as_deref())?)?;
    let (reference, summary) = trot.record_reference(&mut env, args.seed, args.seconds, args.settle)?;
    reference.save(&args.out)?;
    println!(
        "{}",
        serde_json::json!({
            "out": args.out.display().to_string(),
            "frames": reference.frames().len(),
            "period_s": reference.period_s(),
            "forward_velocity_mean": summary.forward_velocity_mean,
            "seconds": args.seconds,
            "settle_s": args.settle,
            "seed": args.seed,
        })
    );
    Ok(())
}
