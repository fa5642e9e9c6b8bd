//! Rendering `plot`'s panels with plotters' SVG backend (text as SVG `<text>`: no fonts needed).

use std::path::Path;

use plotters::prelude::*;

use super::PANELS;
use super::trace::{Trace, envelope, value_range};

/// Trace colours within a panel, in column order.
pub(super) const COLORS: [RGBColor; 3] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
];

/// The x axis, as labelled.
const TIME_DESC: &str = "time from the first sample";

/// Draws `panels` (traces per panel of [`PANELS`]) over `0..t_end` seconds into `out`.
pub(super) fn draw(
    panels: &[Vec<Trace>],
    t_end: f64,
    title: &str,
    out: &Path,
) -> std::result::Result<(), String> {
    let root = SVGBackend::new(out, (1000, 1000)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 20))
        .map_err(|e| e.to_string())?;
    let x_end = if t_end > 0.0 { t_end } else { 1e-3 };
    for ((panel, traces), area) in PANELS
        .iter()
        .zip(panels)
        .zip(root.split_evenly((PANELS.len(), 1)))
    {
        let (y0, y1) = value_range(
            traces
                .iter()
                .flat_map(|t| t.runs.iter().flatten().map(|p| p.1)),
        );
        let mut chart = ChartBuilder::on(&area)
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .caption(panel.title, ("sans-serif", 15))
            .build_cartesian_2d(0.0..x_end, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(format!("{} [s]", TIME_DESC))
            .draw()
            .map_err(|e| e.to_string())?;
        for (k, trace) in traces.iter().enumerate() {
            let color = COLORS[k % COLORS.len()];
            for (n, run) in trace.runs.iter().enumerate() {
                let drawn = if run.len() == 1 {
                    chart
                        .draw_series(run.iter().map(|&p| Circle::new(p, 2, color.filled())))
                        .map_err(|e| e.to_string())?
                } else {
                    chart
                        .draw_series(LineSeries::new(envelope(run, x_end), color.stroke_width(1)))
                        .map_err(|e| e.to_string())?
                };
                if n == 0 {
                    drawn
                        .label(trace.name)
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
                }
            }
        }
        if traces.len() > 1 {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|e| e.to_string())?;
        }
    }
    root.present().map_err(|e| e.to_string())
}
