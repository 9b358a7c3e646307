//! `cargo xtask play --robot dual-arm --controller baseline` (the scripted
//! `mes_sim::dual_arm::BaselineDualArm` on the cell) or `--checkpoint RUN`
//! (a policy trained on a `dual_arm` env, in its run's env): a summary, and
//! with `--out` a trace, a plot of tilt and finger contact over time and
//! the recording; with `--html` the replay page.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result, bail};
use mes_env::Env;
use mes_sim::Recording;
use mes_sim::dual_arm::{
    ArmModel, BaselineConfig, Cell, CellConfig, CellRanges, DualArmSample, DualArmSummary, run_baseline, sample,
    summarise,
};
use plotters::prelude::*;

use mes_pipeline::workspace_root;

pub struct DualArmPlay<'a> {
    /// Exactly one of a controller (`baseline`) and a trained policy.
    pub controller: Option<&'a str>,
    pub checkpoint: Option<&'a Path>,
    pub seconds: f64,
    /// 0: the nominal cell; else a cell of the training ranges.
    pub seed: u64,
    pub baseline: Option<&'a Path>,
    pub cell: Option<&'a Path>,
    pub out: Option<&'a Path>,
    pub html: Option<&'a Path>,
    pub output: crate::report::Output,
}

pub fn models() -> Result<(ArmModel, ArmModel)> {
    let dir = workspace_root().join("assets/dual_arm");
    Ok((ArmModel::load(dir.join("panda_pregrasp.urdf"))?, ArmModel::load(dir.join("panda_grasp.urdf"))?))
}

/// What `--controller baseline` plays without `--baseline` and `--cell`
/// (relative to the workspace): the hand-over whose arms stay apart, on the
/// 8 cm wall. The raised-edge grasp on the 20 cm wall, which goes through
/// the pusher's wrist, is `baseline/raised_edge.toml` on `scenes/wall.toml`.
pub const DEFAULT_BASELINE: &str = "configs/dual_arm/baseline/near_end.toml";
pub const DEFAULT_CELL: &str = "configs/dual_arm/scenes/low_wall.toml";

/// A TOML file's value.
fn read_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    toml::from_str(&text).with_context(|| format!("{}", path.display()))
}

/// The series every dual-arm recording plots.
const SERIES: [(&str, &str, &str); 4] = [
    ("tilt", "box", "deg"),
    ("lift", "lift", "m"),
    ("left finger", "fingers", "on"),
    ("right finger", "fingers", "on"),
];

/// Records frames of a cell; keeps the first error.
#[derive(Default)]
struct CellRecorder {
    recorder: Option<mes_sim::Recorder>,
    error: Option<mes_sim::SimError>,
}

impl CellRecorder {
    fn observe(&mut self, title: &str, cell: &Cell, s: &DualArmSample) {
        if self.recorder.is_none() && self.error.is_none() {
            match cell.recorder(title, &SERIES) {
                Ok(r) => self.recorder = Some(r),
                Err(e) => self.error = Some(e),
            }
        }
        if let Some(r) = &mut self.recorder {
            let contacts = s.left_finger_on as u8 | (s.right_finger_on as u8) << 1;
            let values = [s.tilt_deg, s.lift_m, s.left_finger_on as u8 as f64, s.right_finger_on as u8 as f64];
            r.frame_physics(cell.physics(), s.time_s, contacts, None, &values);
        }
    }

    fn finish(self) -> Result<Recording> {
        if let Some(e) = self.error {
            return Err(e.into());
        }
        Ok(self.recorder.context("no frame recorded")?.finish())
    }
}

pub fn run(p: &DualArmPlay<'_>) -> Result<()> {
    let (title, config, baseline, summary, trace, recording) = match (p.controller, p.checkpoint) {
        (Some(controller), None) => play_baseline(p, controller)?,
        (None, Some(ck)) => play_policy(p, ck)?,
        _ => bail!("--robot dual-arm plays exactly one of --controller baseline and --checkpoint"),
    };
    report(p, &title, &config, baseline.as_ref(), &summary, &trace, &recording)
}

type Played = (String, CellConfig, Option<BaselineConfig>, DualArmSummary, Vec<DualArmSample>, Recording);

fn play_baseline(p: &DualArmPlay<'_>, controller: &str) -> Result<Played> {
    if controller != "baseline" {
        bail!("--controller {controller:?}: the dual arm's controller is `baseline`");
    }
    let (pre, grasp) = models()?;
    let or_default =
        |given: Option<&Path>, default: &str| given.map_or_else(|| workspace_root().join(default), Path::to_path_buf);
    let (baseline_file, cell_file) = (or_default(p.baseline, DEFAULT_BASELINE), or_default(p.cell, DEFAULT_CELL));
    let baseline: BaselineConfig = read_toml(&baseline_file)?;
    baseline.validate().map_err(|e| e.in_file(baseline_file.display().to_string()))?;
    let nominal: CellConfig = read_toml(&cell_file)?;
    nominal.validate().map_err(|e| e.in_file(cell_file.display().to_string()))?;
    let config = if p.seed == 0 { nominal } else { nominal.randomise(p.seed, &CellRanges::default()) };
    let title = "dual-arm baseline".to_owned();
    let mut rec = CellRecorder::default();
    let (summary, trace) =
        run_baseline(&pre, &grasp, &config, baseline, p.seconds, &mut |cell, s| rec.observe(&title, cell, s))?;
    Ok((title, config, Some(baseline), summary, trace, rec.finish()?))
}

/// A trained dual-arm policy: its actor, the observation columns it reads
/// (its run's `env.select`) and its run directory.
pub struct DualArmRun {
    pub actor: mes_sac::PolicyNet,
    pub columns: Vec<usize>,
    pub dir: std::path::PathBuf,
}

impl DualArmRun {
    /// The checkpoint's policy and its run's env, episodes at least
    /// `episode_s` long where given.
    pub fn load(ck: &Path, episode_s: Option<f64>) -> Result<(Self, mes_sim::dual_arm::DualArmEnv)> {
        let (actor, config, dir) = crate::policy::load_policy(ck)?;
        if config.env.name != "dual_arm" || config.env.random_inputs > 0 {
            bail!(
                "{}: `env.name` = {:?}: this plays runs on the dual_arm env without random inputs",
                dir.display(),
                config.env.name
            );
        }
        let mut spec = config.env.clone();
        if let (Some(d), Some(s)) = (spec.dual_arm.as_mut(), episode_s) {
            d.episode_s = d.episode_s.max(s);
        }
        let env = spec.dual_arm()?;
        let columns = match &spec.select {
            Some(vars) => mes_env::Catalogue::layout(&env).columns(vars)?,
            None => (0..env.observation_space().dim()).collect(),
        };
        crate::policy::check_actor_fits(&actor, columns.len(), env.action_space().dim(), &dir)?;
        Ok((Self { actor, columns, dir }, env))
    }

    /// Its deterministic action on the env's full observation.
    pub fn policy(&self, env: &mes_sim::dual_arm::DualArmEnv) -> impl FnMut(&[f32]) -> Vec<f32> + use<'_> {
        crate::policy::mean_action(&self.actor, env.action_space(), Some(self.columns.clone()))
    }
}

/// A trained policy, deterministic (the mean action), in its run's env
/// reset with `--seed` (the env draws the cell and the noise from it).
fn play_policy(p: &DualArmPlay<'_>, ck: &Path) -> Result<Played> {
    if p.baseline.is_some() || p.cell.is_some() {
        bail!("--baseline and --cell belong to --controller baseline; a policy plays in its run's env");
    }
    let (run, mut env) = DualArmRun::load(ck, Some(p.seconds + 1.0))?;
    let mut act = run.policy(&env);
    let title = format!("policy {}", run.dir.display());
    let mut rec = CellRecorder::default();
    let mut full = env.reset(Some(p.seed));
    let z0 = env.cell().object_pose().translation.z as f64;
    let mut trace = vec![sample(env.cell(), 0.0, "policy", 0.0, z0)];
    rec.observe(&title, env.cell(), &trace[0]);
    let mut unstable = false;
    for k in 1..=(p.seconds * 25.0).round() as usize {
        let step = env.step(&act(&full));
        let s = sample(env.cell(), k as f64 / 25.0, "policy", env.ik_error(), z0);
        rec.observe(&title, env.cell(), &s);
        trace.push(s);
        full = step.obs;
        if step.terminated || step.truncated {
            unstable = step.info.unstable;
            break;
        }
    }
    let cell = env.config().cell.clone();
    Ok((title, cell, None, summarise(&trace, unstable), trace, rec.finish()?))
}

fn report(
    p: &DualArmPlay<'_>,
    title: &str,
    config: &CellConfig,
    baseline: Option<&BaselineConfig>,
    summary: &DualArmSummary,
    trace: &[DualArmSample],
    recording: &Recording,
) -> Result<()> {
    let mut json = serde_json::to_value(summary)?;
    json["seed"] = p.seed.into();
    json["cell"] = serde_json::to_value(config)?;
    if let Some(b) = baseline {
        json["baseline"] = serde_json::to_value(b)?;
    }
    json["controller"] = title.into();
    if let Some(out) = p.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        std::fs::write(out.join("trace.csv"), trace_csv(trace))
            .with_context(|| format!("writing {}", out.display()))?;
        std::fs::write(out.join("recording.json"), serde_json::to_string(recording)?)?;
        plot(trace, summary, title, &out.join("tilt.svg"))?;
    }
    if let Some(html) = p.html {
        crate::replay::write_page(recording, html)?;
    }
    let mut t = crate::report::Table::new(
        format!("played the {title} (seed {})", p.seed),
        &["tilt max", "grasped", "lifted", "held", "arms touched", "success", "time"],
    );
    t.row(vec![
        format!("{:.1} deg", summary.tilt_deg_max),
        if summary.grasped { "yes" } else { "no" }.into(),
        format!("{:.3} m", summary.lifted_m),
        format!("{:.1} s", summary.held_s),
        if summary.arms_collided { "yes" } else { "no" }.into(),
        if summary.success { "yes" } else { "no" }.into(),
        format!("{:.1} s", summary.duration_s),
    ]);
    if let Some(out) = p.out {
        t.note(format!("trace, tilt plot and recording in {}", out.display()));
    }
    if let Some(html) = p.html {
        t.note(format!("replay page: {}", html.display()));
    }
    crate::report::finish(p.output, &json, &t, p.out)
}

fn trace_csv(trace: &[DualArmSample]) -> String {
    let mut s = String::from("time_s,phase,tilt_deg,lift_m,left_finger_on,right_finger_on,pusher_on,ik_error_m\n");
    for x in trace {
        writeln!(
            s,
            "{:.2},{},{:.2},{:.4},{},{},{},{:.4}",
            x.time_s,
            x.phase,
            x.tilt_deg,
            x.lift_m,
            x.left_finger_on as u8,
            x.right_finger_on as u8,
            x.pusher_on as u8,
            x.ik_error_m
        )
        .expect("writing to a String");
    }
    s
}

/// Tilt (deg) and lift (cm) over time, with bars where each finger and the
/// pusher touch the box.
fn plot(trace: &[DualArmSample], summary: &DualArmSummary, title: &str, path: &Path) -> Result<()> {
    let t1 = trace.last().map_or(1.0, |s| s.time_s).max(0.1);
    let root = SVGBackend::new(path, (900, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut c = ChartBuilder::on(&root)
        .caption(
            format!(
                "{title}: tilt max {:.0} deg, lifted {:.1} cm, success {}",
                summary.tilt_deg_max,
                100.0 * summary.lifted_m,
                summary.success
            ),
            ("sans-serif", 18),
        )
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..t1, -25.0..95.0)?;
    c.configure_mesh().x_desc("time (s)").y_desc("tilt (deg), lift (cm)").draw()?;
    c.draw_series(LineSeries::new(trace.iter().map(|s| (s.time_s, s.tilt_deg)), BLUE.stroke_width(2)))?
        .label("tilt (deg)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    c.draw_series(LineSeries::new(trace.iter().map(|s| (s.time_s, 100.0 * s.lift_m)), GREEN.stroke_width(2)))?
        .label("lift (cm)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], GREEN));
    let dt = 1.0 / 25.0;
    for (row, colour, on) in [
        (-6.0, RED, &(|s: &DualArmSample| s.left_finger_on) as &dyn Fn(&DualArmSample) -> bool),
        (-12.0, MAGENTA, &|s: &DualArmSample| s.right_finger_on),
        (-18.0, BLACK, &|s: &DualArmSample| s.pusher_on),
    ] {
        c.draw_series(
            trace
                .iter()
                .filter(|s| on(s))
                .map(|s| Rectangle::new([(s.time_s, row - 2.0), (s.time_s + dt, row + 2.0)], colour.filled())),
        )?;
    }
    c.configure_series_labels().border_style(BLACK).background_style(WHITE).draw()?;
    root.present()?;
    Ok(())
}
