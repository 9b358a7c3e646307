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
    /// Names of the experts in the gate's order, for the legend (default:
    /// the order the policy's `synthesis.json` records; given as well, they
    /// must agree with it).
    #[arg(long, value_delimiter = ',')]
    experts: Option<Vec<String>>,
}

/// The experts' names in the gate's order, from the `synthesis.json` of a
/// MES policy (`dir`, or the run holding the checkpoint `dir`).
fn recorded_experts(dir: &std::path::Path) -> Result<Option<(PathBuf, Vec<String>)>> {
    let Some(path) = [dir.join("synthesis.json"), dir.join("../../synthesis.json")].into_iter().find(|p| p.is_file())
    else {
        return Ok(None);
    };
    let record: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path)?)
        .with_context(|| format!("parsing {}", path.display()))?;
    let names = record["experts"]
        .as_array()
        .with_context(|| format!("{}: no `experts` list", path.display()))?
        .iter()
        .map(|e| {
            e["name"]
                .as_str()
                .map(str::to_owned)
                .with_context(|| format!("{}: an expert without a name", path.display()))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(Some((path, names)))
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
    let experts = match (recorded_experts(&dir)?, &args.experts) {
        (Some((path, recorded)), Some(given)) if &recorded != given => bail!(
            "--experts {} disagrees with {}, which records the gate's experts as {}",
            given.join(","),
            path.display(),
            recorded.join(",")
        ),
        (Some((_, recorded)), _) => recorded,
        (None, Some(given)) => given.clone(),
        (None, None) => {
            bail!("{}: no synthesis.json names the gate's experts; name them with --experts", dir.display())
        }
    };
    if experts.len() != k {
        bail!("{} experts named ({}), the gate weighs {k}", experts.len(), experts.join(","));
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
    for e in &experts {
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
    plot(&rows, &experts, &args.out.join("gate.svg"))?;
    let mean = |i: usize| rows.iter().map(|r| f64::from(r.2[i])).sum::<f64>() / rows.len().max(1) as f64;
    let weights: Vec<_> =
        experts.iter().enumerate().map(|(i, e)| serde_json::json!({"expert": e, "alpha_mean": mean(i)})).collect();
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

#[cfg(test)]
mod tests {
    use clap::Parser;

    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        args: super::GateTraceArgs,
    }

    /// The gate's columns are named as the policy's `synthesis.json`
    /// orders its experts (issue 26: a fixed default order labelled them);
    /// names that disagree with the record are refused before any work.
    #[test]
    fn the_gates_columns_are_named_by_the_policys_synthesis_record() {
        let policy = mes_pipeline::workspace_root().join("assets/policies/robust_mela");
        let out = std::env::temp_dir().join(format!("mes-gate-trace-{}", std::process::id()));
        let run = |extra: &[&str]| {
            let mut a = vec!["gate-trace", "--checkpoint", policy.to_str().unwrap(), "--seconds", "0.2"];
            a.extend(["--out", out.to_str().unwrap()]);
            a.extend(extra);
            super::run(&Cli::try_parse_from(a).unwrap().args)
        };
        let err = format!("{:#}", run(&["--experts", "trot,gait_recovery"]).unwrap_err());
        assert!(err.contains("synthesis.json") && err.contains("gait_recovery,trot"), "{err}");
        run(&[]).unwrap();
        let header = std::fs::read_to_string(out.join("gate_trace.csv")).unwrap();
        let header = header.lines().next().unwrap().to_owned();
        assert!(header.ends_with(",alpha_gait_recovery,alpha_trot"), "{header}");
        let _ = std::fs::remove_dir_all(&out);
    }
}
