//! `cargo xtask tsne`: the t-SNE analysis of the experts' activations
//! (section 6, Figure 15). For each MES policy, one robust-suite episode of
//! 250 steps (10 s; a supine start where the seed gives one, see
//! `gate-trace`); at every state each expert's activations (every hidden
//! layer and the output, 256 + 256 + 24 for the shipped experts) are one
//! point labelled by the expert. The points of a policy are embedded in 2-D
//! with t-SNE (the `bhtsne` crate, exact gradient, seeded initial
//! embedding, so the result is deterministic) and scored by the silhouette
//! of the expert labels, in the embedding and in the original space:
//! near 1 the experts' activations form separate clusters, near 0 or below
//! they overlap (the paper's "MoE without diversity collapses to one
//! cluster"). Writes `tsne.csv`, `tsne.svg` and prints one JSON line.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use mes_env::Env;
use mes_nn::{Mlp, seeded_rng};
use mes_sac::{PolicyNet, PolicyWorkspace, forward_one, scale_action};
use plotters::prelude::*;
use rand::RngExt;

use crate::evaluate::{Conditions, Ranges, Suite, eval_env_in, held_out_seed};
use crate::policy::load_policy;

#[derive(clap::Args)]
pub struct TsneArgs {
    /// MES policies (stage-2 runs, checkpoints or shipped-policy directories), one panel each.
    #[arg(long, required = true)]
    checkpoint: Vec<PathBuf>,
    /// A label for each checkpoint (default: the directory).
    #[arg(long)]
    label: Vec<String>,
    #[arg(long, default_value_t = 0, value_parser = crate::cli::parse_seed, allow_hyphen_values = true)]
    seed: u64,
    #[arg(long, default_value_t = 250)]
    steps: usize,
    #[arg(long, default_value_t = 30.0, value_parser = crate::cli::parse_positive, allow_hyphen_values = true)]
    perplexity: f32,
    #[arg(long)]
    out: PathBuf,
}

/// Each expert with the stage-2 columns it reads.
fn experts_of(actor: &PolicyNet) -> Option<Vec<(&Mlp, &[usize])>> {
    match actor {
        PolicyNet::Mela(n) => Some(n.experts().iter().zip(n.expert_inputs()).map(|(e, i)| (e, &i[..])).collect()),
        PolicyNet::Moe(n) => Some(n.experts().iter().zip(n.expert_inputs()).map(|(e, i)| (e, &i[..])).collect()),
        PolicyNet::Mlp(_) => None,
    }
}

/// The silhouette score of `points` (`n x d`, row-major) under `labels`
/// (Rousseeuw 1987): the mean over points of `(b - a) / max(a, b)`, `a` the
/// mean distance to the point's own cluster, `b` to the nearest other one;
/// in [-1, 1]. Points alone in their cluster count 0.
pub fn silhouette(points: &[f32], d: usize, labels: &[usize]) -> f64 {
    let n = labels.len();
    let k = labels.iter().max().map_or(0, |m| m + 1);
    if k < 2 || n == 0 {
        return 0.0;
    }
    let dist = |i: usize, j: usize| {
        points[i * d..(i + 1) * d]
            .iter()
            .zip(&points[j * d..(j + 1) * d])
            .map(|(a, b)| f64::from(a - b).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let mut total = 0.0;
    for i in 0..n {
        let (mut sums, mut counts) = (vec![0.0f64; k], vec![0usize; k]);
        for j in (0..n).filter(|&j| j != i) {
            sums[labels[j]] += dist(i, j);
            counts[labels[j]] += 1;
        }
        let own = labels[i];
        if counts[own] == 0 {
            continue;
        }
        let a = sums[own] / counts[own] as f64;
        let b = (0..k)
            .filter(|&c| c != own && counts[c] > 0)
            .map(|c| sums[c] / counts[c] as f64)
            .fold(f64::INFINITY, f64::min);
        if b.is_finite() && a.max(b) > 0.0 {
            total += (b - a) / a.max(b);
        }
    }
    total / n as f64
}

struct Panel {
    label: String,
    embedding: Vec<f32>,
    labels: Vec<usize>,
    silhouette_2d: f64,
    silhouette_activations: f64,
    experts: usize,
}

pub fn run(args: &TsneArgs) -> Result<()> {
    if !args.label.is_empty() && args.label.len() != args.checkpoint.len() {
        bail!(
            "--label: give one per --checkpoint ({} labels, {} checkpoints)",
            args.label.len(),
            args.checkpoint.len()
        );
    }
    if args.steps < 10 || args.steps > 2000 {
        bail!("--steps {}: must be in [10, 2000]", args.steps);
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let mut panels = Vec::new();
    let mut csv = String::from("policy,expert,step,x,y\n");
    for (p, ck) in args.checkpoint.iter().enumerate() {
        let (actor, config, dir) = load_policy(ck)?;
        let Some(experts) = experts_of(&actor) else { bail!("{}: a plain MLP actor has no experts", dir.display()) };
        let label = args.label.get(p).cloned().unwrap_or_else(|| dir.display().to_string());
        let seconds = args.steps as f64 / 25.0 + 1.0;
        let (mut env, _) = eval_env_in(&config.env, Suite::Robust, &Conditions::plain(Ranges::Training), seconds)?;
        let space = env.action_space().clone();
        let dim = space.dim();
        let mut ws = PolicyWorkspace::new(&actor);
        let (mut raw, mut sq, mut a) = (vec![0.0f32; 2 * dim], vec![0.0f32; dim], vec![0.0f32; dim]);
        let mut obs = env.reset(Some(held_out_seed(args.seed, 0)));
        let (mut points, mut labels, mut width) = (Vec::new(), Vec::new(), 0);
        let mut states = Vec::new();
        for _ in 0..args.steps {
            states.push(obs.clone());
            forward_one(&actor, &obs, &mut ws, &mut raw);
            for j in 0..dim {
                sq[j] = raw[j].tanh();
            }
            scale_action(&sq, space.low(), space.high(), &mut a);
            let s = env.step(&a);
            if s.terminated || s.truncated || s.info.unstable {
                break;
            }
            obs = s.obs;
        }
        for (e, (net, inputs)) in experts.iter().enumerate() {
            for state in &states {
                let x: Vec<f32> = inputs.iter().map(|&c| state[c]).collect();
                let acts = net.activations(&x);
                width = acts.len();
                points.extend(acts);
                labels.push(e);
            }
        }
        let widths: Vec<usize> =
            experts.iter().map(|(n, _)| n.activations(&vec![0.0; n.config().sizes[0]]).len()).collect();
        if widths.iter().any(|&w| w != width) {
            bail!("{}: the experts' activations differ in width ({widths:?}); t-SNE needs one space", dir.display());
        }
        let n = labels.len();
        let mut rng = seeded_rng(args.seed ^ 0x7453_4E45);
        let init: Vec<f32> = (0..2 * n).map(|_| rng.random_range(-1e-4..1e-4)).collect();
        let rows: Vec<&[f32]> = points.chunks(width).collect();
        let perplexity = args.perplexity.min((n as f32 - 1.0) / 3.0);
        let embedding = bhtsne::tSNE::new(&rows)
            .embedding_dim(2)
            .perplexity(perplexity)
            .epochs(1000)
            .initial_embedding(init)
            .exact(|a, b| a.iter().zip(b.iter()).map(|(x, y)| (x - y) * (x - y)).sum::<f32>().sqrt())
            .embedding();
        for (i, (xy, e)) in embedding.chunks(2).zip(&labels).enumerate() {
            writeln!(csv, "{label},{e},{},{},{}", i % states.len(), xy[0], xy[1])?;
        }
        panels.push(Panel {
            silhouette_2d: silhouette(&embedding, 2, &labels),
            silhouette_activations: silhouette(&points, width, &labels),
            label,
            embedding,
            labels,
            experts: experts.len(),
        });
    }
    std::fs::write(args.out.join("tsne.csv"), csv)?;
    plot(&panels, &args.out.join("tsne.svg"))?;
    let rows: Vec<_> = panels
        .iter()
        .map(|p| serde_json::json!({"policy": p.label, "experts": p.experts, "points": p.labels.len(), "silhouette_2d": p.silhouette_2d, "silhouette_activations": p.silhouette_activations}))
        .collect();
    println!("{}", serde_json::json!({"out": args.out.display().to_string(), "policies": rows}));
    Ok(())
}

fn plot(panels: &[Panel], path: &std::path::Path) -> Result<()> {
    let cols = panels.len().clamp(1, 2);
    let rows = panels.len().div_ceil(cols).max(1);
    let root = SVGBackend::new(path, (460 * cols as u32, 420 * rows as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    for (area, p) in root.split_evenly((rows, cols)).iter().zip(panels) {
        let xs = p.embedding.chunks(2).map(|v| f64::from(v[0]));
        let ys = p.embedding.chunks(2).map(|v| f64::from(v[1]));
        let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
        let (y0, y1) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| (a.min(y), b.max(y)));
        let mut c = ChartBuilder::on(area)
            .caption(format!("{} (silhouette {:.2})", p.label, p.silhouette_2d), ("sans-serif", 15))
            .margin(10)
            .build_cartesian_2d(x0 - 1.0..x1 + 1.0, y0 - 1.0..y1 + 1.0)?;
        c.configure_mesh().disable_mesh().draw()?;
        for e in 0..p.experts {
            let colour = Palette99::pick(e).to_rgba();
            c.draw_series(
                p.embedding
                    .chunks(2)
                    .zip(&p.labels)
                    .filter(|(_, l)| **l == e)
                    .map(|(v, _)| Circle::new((f64::from(v[0]), f64::from(v[1])), 2, colour.filled())),
            )?
            .label(format!("expert {e}"))
            .legend(move |(x, y)| Circle::new((x + 5, y), 3, colour.filled()));
        }
        c.configure_series_labels().border_style(BLACK).background_style(WHITE).draw()?;
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn silhouette_is_near_one_for_separate_clusters_and_near_zero_for_mixed_ones() {
        let mut rng = seeded_rng(1);
        let mut points = Vec::new();
        let mut labels = Vec::new();
        for i in 0..60 {
            let c = (i % 2) as f32 * 10.0;
            points.extend([c + rng.random_range(-0.5..0.5f32), rng.random_range(-0.5..0.5f32)]);
            labels.push(i % 2);
        }
        assert!(silhouette(&points, 2, &labels) > 0.9);
        let shuffled: Vec<usize> = (0..60).map(|i| (i / 2) % 2).collect();
        assert!(silhouette(&points, 2, &shuffled).abs() < 0.1, "labels unrelated to the clusters");
        assert_eq!(silhouette(&points, 2, &[0; 60]), 0.0, "one cluster");
    }
}
