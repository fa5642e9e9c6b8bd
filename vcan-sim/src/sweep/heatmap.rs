//! SVG heatmaps of the stability fraction and the p-p over the sweep's two chosen axes, each
//! cell labelled with its value (so the picture does not depend on reading a colour scale).

use std::path::Path;

use plotters::coord::ranged1d::SegmentValue;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::summary::HeatmapData;

/// What a heatmap shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Fraction of stable runs.
    StableFraction,
    /// A quantile of the stable runs' p-p, µm.
    PeakToPeak,
}

/// Error while drawing.
#[derive(Debug, thiserror::Error)]
#[error("heatmap {path}: {message}")]
pub struct HeatmapError {
    path: String,
    message: String,
}

fn lerp(a: RGBColor, b: RGBColor, t: f64) -> RGBColor {
    let c = |x: u8, y: u8| (f64::from(x) + (f64::from(y) - f64::from(x)) * t).round() as u8;
    RGBColor(c(a.0, b.0), c(a.1, b.1), c(a.2, b.2))
}

/// Red (0) through yellow to green (1).
fn stability_colour(f: f64) -> RGBColor {
    let (red, yellow, green) = (
        RGBColor(215, 48, 39),
        RGBColor(254, 224, 139),
        RGBColor(26, 152, 80),
    );
    if f < 0.5 {
        lerp(red, yellow, f / 0.5)
    } else {
        lerp(yellow, green, (f - 0.5) / 0.5)
    }
}

/// Light (small p-p) to dark red (large), linear between the map's extremes.
fn pp_colour(t: f64) -> RGBColor {
    let (light, mid, dark) = (
        RGBColor(255, 255, 204),
        RGBColor(253, 141, 60),
        RGBColor(128, 0, 38),
    );
    if t < 0.5 {
        lerp(light, mid, t / 0.5)
    } else {
        lerp(mid, dark, (t - 0.5) / 0.5)
    }
}

fn text_colour(c: RGBColor) -> RGBColor {
    let luma = 0.299 * f64::from(c.0) + 0.587 * f64::from(c.1) + 0.114 * f64::from(c.2);
    if luma < 110.0 { WHITE } else { BLACK }
}

/// Draw `what` of `data` as an SVG at `path`, titled with the sweep's `name`.
pub fn write(
    path: &Path,
    name: &str,
    data: &HeatmapData,
    what: Quantity,
) -> Result<(), HeatmapError> {
    let err = |e: &dyn std::fmt::Display| HeatmapError {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let (nx, ny) = (data.x_labels.len(), data.y_labels.len());
    let grid = match what {
        Quantity::StableFraction => &data.stable_fraction,
        Quantity::PeakToPeak => &data.pp_um,
    };
    let present: Vec<f64> = grid.iter().flatten().flatten().copied().collect();
    let (lo, hi) = present
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let name = match &data.facet {
        Some((axis, value)) => format!("{name}, {axis} = {value}"),
        None => name.to_owned(),
    };
    let caption = match what {
        Quantity::StableFraction => format!("{name}: fraction of runs stable"),
        Quantity::PeakToPeak => {
            let q = if data.pp_quantile >= 1.0 {
                "worst".to_owned()
            } else {
                format!("{:.0} % quantile of", data.pp_quantile * 100.0)
            };
            format!("{name}: {q} p-p of the stable runs, µm")
        }
    };
    let width = (160 + 64 * nx as u32).clamp(480, 1600);
    let height = (140 + 40 * ny as u32).clamp(320, 1200);
    let root = SVGBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&caption, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(72)
        // a segmented 0..n-1 has the n segments 0..=n-1
        .build_cartesian_2d(
            (0..nx.saturating_sub(1)).into_segmented(),
            (0..ny.saturating_sub(1)).into_segmented(),
        )
        .map_err(|e| err(&e))?;
    let label = |labels: &[String], v: &SegmentValue<usize>| match v {
        SegmentValue::CenterOf(k) => labels.get(*k).cloned().unwrap_or_default(),
        _ => String::new(),
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(data.x)
        .y_desc(data.y)
        .x_labels(nx)
        .y_labels(ny)
        .x_label_formatter(&|v| label(&data.x_labels, v))
        .y_label_formatter(&|v| label(&data.y_labels, v))
        .draw()
        .map_err(|e| err(&e))?;
    let centred = Pos::new(HPos::Center, VPos::Center);
    for (y, row) in grid.iter().enumerate() {
        for (x, v) in row.iter().enumerate() {
            let (fill, text) = match (what, v) {
                (_, None) => (RGBColor(200, 200, 200), "–".to_owned()),
                (Quantity::StableFraction, Some(f)) => (stability_colour(*f), format!("{f:.2}")),
                (Quantity::PeakToPeak, Some(pp)) => {
                    let t = if hi > lo { (pp - lo) / (hi - lo) } else { 0.0 };
                    (pp_colour(t), format!("{pp:.0}"))
                }
            };
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [
                        (SegmentValue::Exact(x), SegmentValue::Exact(y)),
                        (SegmentValue::Exact(x + 1), SegmentValue::Exact(y + 1)),
                    ],
                    fill.filled(),
                )))
                .map_err(|e| err(&e))?;
            chart
                .draw_series(std::iter::once(Text::new(
                    text,
                    (SegmentValue::CenterOf(x), SegmentValue::CenterOf(y)),
                    ("sans-serif", 12)
                        .into_font()
                        .color(&text_colour(fill))
                        .pos(centred),
                )))
                .map_err(|e| err(&e))?;
        }
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
