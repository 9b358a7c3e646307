//! `cargo xtask bench`: runs the criterion benches (`cargo bench --benches`)
//! and prints the median of every benchmark this run measured, read from
//! criterion's `target/criterion/<group>/<id>/new/estimates.json`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::SystemTime;

use anyhow::{Context, Result, bail};

#[derive(clap::Args)]
pub struct BenchArgs {
    /// Only benchmarks whose `group/id` contains this (criterion's filter).
    filter: Option<String>,
    /// Shorter warm-up and measurement (1 s + 3 s instead of 3 s + 5 s).
    #[arg(long)]
    quick: bool,
    /// Only this crate's benches (e.g. `mes-nn`).
    #[arg(long, short)]
    package: Option<String>,
    /// Also write the table as Markdown to this file.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(args: &BenchArgs) -> Result<()> {
    let root = workspace_root();
    let started = SystemTime::now();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(&root).arg("bench");
    match &args.package {
        Some(p) => cmd.args(["--package", p]),
        None => cmd.arg("--workspace"),
    };
    // `--benches` would also run the libraries' libtest benches, which reject
    // criterion's flags; `--bench "*"` selects only the criterion targets.
    cmd.args(["--bench", "*", "--"]);
    if let Some(f) = &args.filter {
        cmd.arg(f);
    }
    if args.quick {
        cmd.args(["--warm-up-time", "1", "--measurement-time", "3"]);
    }
    let status = cmd.status().context("running cargo bench")?;
    if !status.success() {
        bail!("cargo bench failed with {status}");
    }
    let mut rows = Vec::new();
    collect(&root.join("target/criterion"), started, &mut rows)?;
    rows.sort_by(|a, b| a.0.cmp(&b.0));
    if rows.is_empty() {
        bail!("no benchmark results were written under target/criterion");
    }
    let width = rows.iter().map(|(n, _)| n.len()).max().unwrap_or(9).max(9);
    let mut table = format!("| {:width$} | median |\n|{}|--------|\n", "benchmark", "-".repeat(width + 2));
    for (name, ns) in &rows {
        table.push_str(&format!("| {name:width$} | {} |\n", human(*ns)));
    }
    print!("{table}");
    if let Some(out) = &args.out {
        std::fs::write(out, &table).with_context(|| format!("writing {}", out.display()))?;
    }
    Ok(())
}

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("xtask lives in the workspace root").to_path_buf()
}

/// Finds `<group>/<id>/new/estimates.json` files written since `since`.
fn collect(dir: &Path, since: SystemTime, rows: &mut Vec<(String, f64)>) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok(()) };
    for entry in entries {
        let path = entry?.path();
        if path.is_dir() {
            collect(&path, since, rows)?;
            continue;
        }
        let is_new_estimate = path.file_name().is_some_and(|n| n == "estimates.json")
            && path.parent().and_then(Path::file_name).is_some_and(|n| n == "new");
        if !is_new_estimate || std::fs::metadata(&path)?.modified()? < since {
            continue;
        }
        let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
        let json: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        let median = json["median"]["point_estimate"]
            .as_f64()
            .with_context(|| format!("{}: no median.point_estimate", path.display()))?;
        let bench_dir = path.parent().and_then(Path::parent).expect("<group>/<id>/new");
        let id = bench_dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let group = bench_dir.parent().and_then(Path::file_name).map(|n| n.to_string_lossy().into_owned());
        rows.push((format!("{}/{id}", group.unwrap_or_default()), median));
    }
    Ok(())
}

fn human(ns: f64) -> String {
    if ns < 1e3 {
        format!("{ns:.1} ns")
    } else if ns < 1e6 {
        format!("{:.2} us", ns / 1e3)
    } else if ns < 1e9 {
        format!("{:.3} ms", ns / 1e6)
    } else {
        format!("{:.2} s", ns / 1e9)
    }
}
