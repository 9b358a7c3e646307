//! The bar plot of Figure 6: the fraction of measured states where each
//! state variable was relevant, against the `delta_required` threshold.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::{RelevanceReport, StateSelError};

/// Required variables in blue, removed ones in grey, the threshold in red.
pub(crate) fn draw_bars(report: &RelevanceReport, path: &Path) -> Result<(), StateSelError> {
    let fail = |message: String| StateSelError::Plot { path: path.to_path_buf(), message };
    let n = report.vars.len();
    if n == 0 {
        return Err(fail("the report has no state variable".into()));
    }
    let width = (120 + 36 * n as u32).max(480);
    let root = SVGBackend::new(path, (width, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
    let names: Vec<&str> = report.vars.iter().map(|v| v.name.as_str()).collect();
    let mut chart = ChartBuilder::on(&root)
        .caption("state variable relevance (Algorithm 2)", ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(110)
        .y_label_area_size(56)
        .build_cartesian_2d((0..n).into_segmented(), 0.0..1.0)
        .map_err(|e| fail(e.to_string()))?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&|_| String::new())
        .y_desc("fraction of states where relevant")
        .draw()
        .map_err(|e| fail(e.to_string()))?;
    // The mesh would centre rotated labels on their tick, over the bars;
    // these start below the axis and run downwards.
    let label = ("sans-serif", 13).into_font().transform(FontTransform::Rotate90).color(&BLACK);
    let label = label.pos(Pos::new(HPos::Left, VPos::Center));
    for (i, name) in names.iter().enumerate() {
        let (x, y) = chart.backend_coord(&(SegmentValue::CenterOf(i), 0.0));
        root.draw(&Text::new(name.to_string(), (x, y + 8), label.clone())).map_err(|e| fail(e.to_string()))?;
    }
    let kept = RGBColor(31, 119, 180);
    let bars = report.vars.iter().enumerate().map(|(i, v)| {
        let colour = if v.required { kept } else { RGBColor(160, 160, 160) };
        let mut bar = Rectangle::new(
            [(SegmentValue::Exact(i), 0.0), (SegmentValue::Exact(i + 1), v.fraction_relevant)],
            colour.filled(),
        );
        bar.set_margin(0, 0, 4, 4);
        bar
    });
    chart.draw_series(bars).map_err(|e| fail(e.to_string()))?;
    let threshold = [(SegmentValue::Exact(0), report.delta_required), (SegmentValue::Exact(n), report.delta_required)];
    chart
        .draw_series(LineSeries::new(threshold, RED.stroke_width(2)))
        .map_err(|e| fail(e.to_string()))?
        .label(format!("delta_required = {}", report.delta_required))
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED.stroke_width(2)));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| fail(e.to_string()))?;
    root.present().map_err(|e| fail(e.to_string()))
}
