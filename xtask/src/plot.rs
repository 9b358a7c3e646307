//! `cargo xtask plot`: learning curves from training logs.
//!
//! Reads `<runs>/<name>-s<seed>/log.csv`, groups runs by `<name>`, and
//! writes `<out>.svg` (evaluation return against env steps: the mean over
//! seeds, with the best and worst seed as thin lines) and `<out>.csv` (one
//! row per group and epoch: mean, min, max, seeds).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use plotters::prelude::*;

#[derive(clap::Args)]
pub struct PlotArgs {
    /// Directory holding run directories named `<name>-s<seed>`.
    #[arg(long)]
    pub runs: PathBuf,
    /// Output path without extension (writes .svg and .csv).
    #[arg(long)]
    pub out: PathBuf,
    /// Only groups whose name contains this.
    #[arg(long)]
    pub filter: Option<String>,
    /// Plot title.
    #[arg(long, default_value = "evaluation return")]
    pub title: String,
    /// The `log.csv` column to plot (e.g. `q_bias`, the critics' bias).
    #[arg(long, default_value = "eval_return_mean")]
    pub column: String,
}

/// Per group: env steps -> evaluation returns of each seed.
type Curves = BTreeMap<String, BTreeMap<u64, Vec<f64>>>;

fn read_curves(runs: &Path, filter: Option<&str>, column: &str) -> Result<Curves> {
    let mut curves = Curves::new();
    for entry in std::fs::read_dir(runs).with_context(|| format!("reading {}", runs.display()))? {
        let dir = entry?.path();
        let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let Some((group, _seed)) = name.rsplit_once("-s") else { continue };
        let log = dir.join("log.csv");
        if !log.exists() || filter.is_some_and(|f| !group.contains(f)) {
            continue;
        }
        let text = std::fs::read_to_string(&log).with_context(|| format!("reading {}", log.display()))?;
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
        let col = |name: &str| {
            header.iter().position(|h| *h == name).with_context(|| format!("{}: no column {name}", log.display()))
        };
        let (steps, ret) = (col("env_steps")?, col(column)?);
        for line in lines {
            let cells: Vec<&str> = line.split(',').collect();
            let (Some(s), Some(r)) = (cells.get(steps), cells.get(ret)) else { continue };
            if let (Ok(s), Ok(r)) = (s.parse::<f64>(), r.parse::<f64>()) {
                curves.entry(group.to_string()).or_default().entry(s as u64).or_default().push(r);
            }
        }
    }
    if curves.is_empty() {
        bail!("no <name>-s<seed>/log.csv with a {column} column under {}", runs.display());
    }
    Ok(curves)
}

pub fn run(args: &PlotArgs) -> Result<()> {
    let csv_path = args.out.with_extension("csv");
    // `--out RUN/log` would replace the run's own training log.
    if csv_path.file_name().is_some_and(|n| n == "log.csv")
        || mes_sac::run_dir::is_marked(csv_path.parent().unwrap_or(Path::new(".")))
    {
        bail!(
            "--out {}: that is inside a run directory (or its log.csv); write the plot elsewhere",
            args.out.display()
        );
    }
    let curves = read_curves(&args.runs, args.filter.as_deref(), &args.column)?;
    let c = &args.column;
    let mut csv = format!("group,env_steps,seeds,{c}_mean,{c}_min,{c}_max\n");
    for (group, points) in &curves {
        for (steps, rs) in points {
            let mean = rs.iter().sum::<f64>() / rs.len() as f64;
            let (lo, hi) = rs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &r| (a.min(r), b.max(r)));
            csv.push_str(&format!("{group},{steps},{},{mean:.2},{lo:.2},{hi:.2}\n", rs.len()));
        }
    }
    if let Some(parent) = csv_path.parent() {
        std::fs::create_dir_all(parent)?;
    }
    std::fs::write(&csv_path, &csv).with_context(|| format!("writing {}", csv_path.display()))?;
    let svg_path = args.out.with_extension("svg");
    draw(&curves, &svg_path, &args.title, c)?;
    println!("wrote {} and {}", svg_path.display(), csv_path.display());
    Ok(())
}

fn draw(curves: &Curves, path: &Path, title: &str, column: &str) -> Result<()> {
    let all = curves.values().flat_map(|p| p.iter());
    let max_steps = all.clone().map(|(s, _)| *s).max().unwrap_or(1) as f64;
    let (lo, hi) = all.flat_map(|(_, r)| r.iter()).fold((0.0f64, f64::NEG_INFINITY), |(a, b), &r| (a.min(r), b.max(r)));
    let root = SVGBackend::new(path, (900, 540)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..max_steps, (lo - 0.05 * (hi - lo) - 1.0)..(hi.max(0.0) + 0.05 * (hi - lo) + 1.0))?;
    let y = if column == "eval_return_mean" { "deterministic eval return" } else { column };
    chart.configure_mesh().x_desc("env steps").y_desc(y).draw()?;
    for (i, (group, points)) in curves.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let stat = |f: &dyn Fn(&[f64]) -> f64| points.iter().map(|(s, r)| (*s as f64, f(r))).collect::<Vec<_>>();
        let seeds = points.values().map(Vec::len).max().unwrap_or(0);
        chart
            .draw_series(LineSeries::new(stat(&|r| r.iter().sum::<f64>() / r.len() as f64), color.stroke_width(2)))?
            .label(format!("{group} (mean of {seeds} seeds)"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        if seeds > 1 {
            let thin = color.mix(0.35).stroke_width(1);
            chart.draw_series(LineSeries::new(stat(&|r| r.iter().copied().fold(f64::INFINITY, f64::min)), thin))?;
            chart.draw_series(LineSeries::new(stat(&|r| r.iter().copied().fold(f64::NEG_INFINITY, f64::max)), thin))?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
