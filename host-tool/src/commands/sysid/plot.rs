//! Bode plots of the measured responses beside the fitted model (plotters, SVG).

use std::path::Path;

use plotters::prelude::*;

use super::Point;

/// Which response to draw.
#[derive(Debug, Clone, Copy)]
pub(super) enum Which {
    /// `i/u`, A/V.
    IU,
    /// `z/u`, m/V.
    ZU,
}

const MEASURED: RGBColor = RGBColor(31, 119, 180);
const FITTED: RGBColor = RGBColor(214, 39, 40);

/// Magnitude (dB) and phase (degrees) over log frequency: measured points, fitted line.
pub(super) fn bode(points: &[Point], which: Which, out: &Path) -> Result<(), String> {
    let (title, unit) = match which {
        Which::IU => ("i/u: coil current per amplifier input", "dB re 1 A/V"),
        Which::ZU => ("z/u: displacement per amplifier input", "dB re 1 m/V"),
    };
    let get = |p: &Point| match which {
        Which::IU => (p.i_u_mag, p.i_u_deg, p.fit_i_u_mag, p.fit_i_u_deg),
        Which::ZU => (p.z_u_mag, p.z_u_deg, p.fit_z_u_mag, p.fit_z_u_deg),
    };
    let db = |m: f64| 20.0 * m.max(1e-300).log10();
    let f0 = points.first().map_or(1.0, |p| p.freq_hz);
    let f1 = points.last().map_or(10.0, |p| p.freq_hz).max(f0 * 1.01);
    let range = |vals: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = vals.fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
        if lo <= hi {
            let pad = 0.05 * (hi - lo).max(1.0);
            (lo - pad, hi + pad)
        } else {
            (-1.0, 1.0)
        }
    };
    let (m0, m1) = range(&mut points.iter().flat_map(|p| {
        let (m, _, fm, _) = get(p);
        [db(m), db(fm)]
    }));
    let (p0, p1) = range(&mut points.iter().flat_map(|p| {
        let (_, d, _, fd) = get(p);
        [d, fd]
    }));
    let root = SVGBackend::new(out, (900, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 20))
        .map_err(|e| e.to_string())?;
    let areas = root.split_evenly((2, 1));
    let panels = [
        ("magnitude", unit, m0, m1, true),
        ("phase", "degrees", p0, p1, false),
    ];
    for ((caption, y_desc, y0, y1, mag), area) in panels.into_iter().zip(areas.iter()) {
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .caption(caption, ("sans-serif", 15))
            .build_cartesian_2d((f0..f1).log_scale(), y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("frequency [Hz]")
            .y_desc(y_desc)
            .draw()
            .map_err(|e| e.to_string())?;
        let measured = points.iter().map(|p| {
            let (m, d, _, _) = get(p);
            (p.freq_hz, if mag { db(m) } else { d })
        });
        let fitted: Vec<(f64, f64)> = points
            .iter()
            .map(|p| {
                let (_, _, fm, fd) = get(p);
                (p.freq_hz, if mag { db(fm) } else { fd })
            })
            .collect();
        chart
            .draw_series(LineSeries::new(fitted, FITTED.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label("fitted")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], FITTED));
        chart
            .draw_series(measured.map(|p| Circle::new(p, 3, MEASURED.filled())))
            .map_err(|e| e.to_string())?
            .label("measured")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, MEASURED.filled()));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}
