//! `cargo xtask play --robot dual-arm --controller baseline`: the scripted
//! dual-arm baseline (`mes_sim::dual_arm::BaselineDualArm`) on the cell:
//! a summary, and with `--out` a trace, a plot of tilt and finger contact
//! over time and the recording; with `--html` the replay page.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result, bail};
use mes_sim::dual_arm::{
    ArmModel, BaselineConfig, CellConfig, CellRanges, DualArmSample, DualArmSummary, run_baseline,
};
use plotters::prelude::*;

use mes_pipeline::workspace_root;

pub struct DualArmPlay<'a> {
    pub controller: &'a str,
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

/// A TOML file's value, or the default without a file.
fn read_toml<T: serde::de::DeserializeOwned + Default>(path: Option<&Path>) -> Result<T> {
    let Some(path) = path else { return Ok(T::default()) };
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    toml::from_str(&text).with_context(|| format!("{}", path.display()))
}

pub fn run(p: &DualArmPlay<'_>) -> Result<()> {
    if p.controller != "baseline" {
        bail!("--controller {:?}: the dual arm's controller is `baseline`", p.controller);
    }
    let (pre, grasp) = models()?;
    let baseline: BaselineConfig = read_toml(p.baseline)?;
    baseline.validate().map_err(|e| e.in_file(p.baseline.map_or("--baseline".into(), |f| f.display().to_string())))?;
    let nominal: CellConfig = read_toml(p.cell)?;
    nominal.validate().map_err(|e| e.in_file(p.cell.map_or("--cell".into(), |f| f.display().to_string())))?;
    let config = if p.seed == 0 { nominal } else { nominal.randomise(p.seed, &CellRanges::default()) };
    let series = [
        ("tilt", "box", "deg"),
        ("lift", "lift", "m"),
        ("left finger", "fingers", "on"),
        ("right finger", "fingers", "on"),
    ];
    let mut recorder = None;
    let mut error = None;
    let (summary, trace) = run_baseline(&pre, &grasp, &config, baseline, p.seconds, &mut |cell, s: &DualArmSample| {
        if recorder.is_none() && error.is_none() {
            match cell.recorder("dual-arm baseline", &series) {
                Ok(r) => recorder = Some(r),
                Err(e) => error = Some(e),
            }
        }
        if let Some(r) = &mut recorder {
            let contacts = s.left_finger_on as u8 | (s.right_finger_on as u8) << 1;
            let values = [s.tilt_deg, s.lift_m, s.left_finger_on as u8 as f64, s.right_finger_on as u8 as f64];
            r.frame_physics(cell.physics(), s.time_s, contacts, None, &values);
        }
    })?;
    if let Some(e) = error {
        return Err(e.into());
    }
    let recording = recorder.context("no frame recorded")?.finish();
    let mut json = serde_json::to_value(&summary)?;
    json["seed"] = p.seed.into();
    json["cell"] = serde_json::to_value(&config)?;
    if let Some(out) = p.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        std::fs::write(out.join("trace.csv"), trace_csv(&trace))
            .with_context(|| format!("writing {}", out.display()))?;
        std::fs::write(out.join("recording.json"), serde_json::to_string(&recording)?)?;
        plot(&trace, &summary, &out.join("tilt.svg"))?;
    }
    if let Some(html) = p.html {
        crate::replay::write_page(&recording, html)?;
    }
    let mut t = crate::report::Table::new(
        format!("played the dual-arm baseline (seed {})", p.seed),
        &["tilt max", "grasped", "lifted", "held", "success", "time"],
    );
    t.row(vec![
        format!("{:.1} deg", summary.tilt_deg_max),
        if summary.grasped { "yes" } else { "no" }.into(),
        format!("{:.3} m", summary.lifted_m),
        format!("{:.1} s", summary.held_s),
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
fn plot(trace: &[DualArmSample], summary: &DualArmSummary, path: &Path) -> Result<()> {
    let t1 = trace.last().map_or(1.0, |s| s.time_s).max(0.1);
    let root = SVGBackend::new(path, (900, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut c = ChartBuilder::on(&root)
        .caption(
            format!(
                "dual-arm baseline: tilt max {:.0} deg, lifted {:.1} cm, success {}",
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
