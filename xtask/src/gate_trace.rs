//! `cargo xtask gate-trace`: the behaviour network's weights over one
//! robust-suite episode of a MES policy (paper Figure 11 top): a start
//! fallen on the back, getting up, then trotting. Writes `gate_trace.csv`
//! and `gate.svg`; prints one JSON line.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use mes_env::Env;
use mes_nn::GateWorkspace;
use mes_sac::{PolicyNet, PolicyWorkspace, forward_one, scale_action};
use plotters::prelude::*;

use crate::evaluate::{Conditions, Ranges, StartPose, Suite, eval_env_in, held_out_seed, tilt_deg};
use crate::policy::load_policy;

#[derive(clap::Args)]
pub struct GateTraceArgs {
    /// A MES policy: a stage-2 run, checkpoint or shipped-policy directory.
    #[arg(long)]
    checkpoint: PathBuf,
    /// The first held-out robust-suite episode (from this seed on) that starts supine.
    #[arg(long, default_value_t = 0, value_parser = crate::cli::parse_seed, allow_hyphen_values = true)]
    seed: u64,
    #[arg(long, default_value_t = 10.0, allow_hyphen_values = true)]
    seconds: f64,
    /// Where `gate_trace.csv` and `gate.svg` go.
    #[arg(long)]
    out: PathBuf,
    /// Names of the experts in the gate's order, for the legend.
    #[arg(long, value_delimiter = ',', default_value = "gait_recovery,trot")]
    experts: Vec<String>,
}

pub fn run(args: &GateTraceArgs) -> Result<()> {
    if !(args.seconds.is_finite() && args.seconds > 0.0 && args.seconds <= 20.0) {
        bail!("--seconds {}: must be in (0, 20]", args.seconds);
    }
    let (actor, config, dir) = load_policy(&args.checkpoint)?;
    let gate = match &actor {
        PolicyNet::Mela(n) => n.gate(),
        PolicyNet::Moe(n) => n.gate(),
        PolicyNet::Mlp(_) => bail!("{}: a plain MLP actor has no gate", dir.display()),
    };
    let k = gate.num_experts();
    if args.experts.len() != k {
        bail!("--experts names {} experts, the gate weighs {k}", args.experts.len());
    }
    let (mut env, _) = eval_env_in(&config.env, Suite::Robust, &Conditions::plain(Ranges::Training), args.seconds)?;
    // The first held-out start lying on the back.
    let seed = (0..1000)
        .map(|i| held_out_seed(args.seed, i))
        .find(|&s| {
            env.reset(Some(s));
            StartPose::of(&env.measurement().gravity) == StartPose::Supine
                && tilt_deg(&env.measurement().gravity) > 90.0
        })
        .context("no supine start in 1000 held-out seeds")?;
    let space = env.action_space().clone();
    let d = space.dim();
    let (mut ws, mut gws) = (PolicyWorkspace::new(&actor), GateWorkspace::new(gate));
    let (mut raw, mut squashed, mut a, mut alpha) =
        (vec![0.0f32; 2 * d], vec![0.0f32; d], vec![0.0f32; d], vec![0.0f32; k]);
    let mut obs = env.reset(Some(seed));
    let mut csv = String::from("time_s,base_height_m,tilt_deg,forward_velocity");
    for e in &args.experts {
        write!(csv, ",alpha_{e}")?;
    }
    csv.push('\n');
    let mut rows: Vec<(f64, f64, Vec<f32>)> = Vec::new();
    let steps = (args.seconds * env.config().control.policy_hz).round() as usize;
    for _ in 0..steps {
        gate.forward_into(&obs, &mut gws, &mut alpha);
        forward_one(&actor, &obs, &mut ws, &mut raw);
        for j in 0..d {
            squashed[j] = raw[j].tanh();
        }
        scale_action(&squashed, space.low(), space.high(), &mut a);
        let s = env.step(&a);
        let m = env.measurement();
        let t = m.time_s - env.task().start_time_s();
        write!(csv, "{t:.3},{:.4},{:.2},{:.4}", m.base_pos[2], tilt_deg(&m.gravity), m.lin_vel[0])?;
        for x in &alpha {
            write!(csv, ",{x:.5}")?;
        }
        csv.push('\n');
        rows.push((t, m.base_pos[2], alpha.clone()));
        if s.terminated || s.truncated || s.info.unstable {
            break;
        }
        obs = s.obs;
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    std::fs::write(args.out.join("gate_trace.csv"), csv)?;
    plot(&rows, &args.experts, &args.out.join("gate.svg"))?;
    let mean = |i: usize| rows.iter().map(|r| f64::from(r.2[i])).sum::<f64>() / rows.len().max(1) as f64;
    let weights: Vec<_> =
        args.experts.iter().enumerate().map(|(i, e)| serde_json::json!({"expert": e, "alpha_mean": mean(i)})).collect();
    println!(
        "{}",
        serde_json::json!({"checkpoint": dir.display().to_string(), "episode_seed": seed, "steps": rows.len(), "experts": weights, "out": args.out.display().to_string()})
    );
    Ok(())
}

fn plot(rows: &[(f64, f64, Vec<f32>)], experts: &[String], path: &std::path::Path) -> Result<()> {
    let t1 = rows.last().map_or(1.0, |r| r.0);
    let root = SVGBackend::new(path, (900, 460)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(280);
    let mut c = ChartBuilder::on(&top)
        .caption("behaviour network weights (supine start)", ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..t1, 0.0..1.0)?;
    c.configure_mesh().x_desc("time (s)").y_desc("alpha").draw()?;
    for (i, name) in experts.iter().enumerate() {
        let colour = Palette99::pick(i).to_rgba();
        c.draw_series(LineSeries::new(rows.iter().map(|r| (r.0, f64::from(r.2[i]))), colour.stroke_width(2)))?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
    }
    c.configure_series_labels().border_style(BLACK).background_style(WHITE).draw()?;
    let mut c = ChartBuilder::on(&bottom)
        .caption("base height (m)", ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..t1, 0.0..0.7)?;
    c.configure_mesh().x_desc("time (s)").draw()?;
    c.draw_series(LineSeries::new(rows.iter().map(|r| (r.0, r.1)), &BLACK))?;
    root.present()?;
    Ok(())
}
