//! SVG figures in the manner of the paper's: figure 4 (link 0's error against time, one
//! line per law) and figures 5-6 (each law's L2 norm against omega). plotters' SVG backend
//! needs no display and no font files.

use std::path::Path;

use plotters::prelude::*;

/// One colour per law, in the order pd, nlct, anlct (then repeating).
const COLOURS: [RGBColor; 6] = [
    RGBColor(0xd6, 0x27, 0x28),
    RGBColor(0x1f, 0x77, 0xb4),
    RGBColor(0x2c, 0xa0, 0x2c),
    RGBColor(0x94, 0x67, 0xbd),
    RGBColor(0xff, 0x7f, 0x0e),
    RGBColor(0x8c, 0x56, 0x4b),
];

fn failed(path: &Path, e: impl std::fmt::Display) -> String {
    format!("{}: cannot draw the plot: {e}", path.display())
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo.is_finite() && hi > lo {
        (lo, hi)
    } else if lo.is_finite() {
        (lo - 1e-3, hi + 1e-3)
    } else {
        (0.0, 1.0)
    }
}

/// The look of one figure.
struct Figure<'a> {
    size: (u32, u32),
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    /// Draw a marker at every point (few points), or just the line (a trace).
    markers: bool,
    /// Only positive values, on a logarithmic axis when they span more than 20x.
    log_if_wide: bool,
    /// Padding of the x range on each side.
    x_pad: f64,
}

/// Draw `series` (label, points) as lines, one colour each, with a legend.
fn draw(
    path: &Path,
    figure: &Figure<'_>,
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<(), String> {
    let root = SVGBackend::new(path, figure.size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| failed(path, e))?;
    let (x0, x1) = range(series.iter().flat_map(|(_, p)| p.iter().map(|(x, _)| *x)));
    let (y0, y1) = range(
        series
            .iter()
            .flat_map(|(_, p)| p.iter().map(|(_, y)| *y))
            .filter(|y| !figure.log_if_wide || *y > 0.0),
    );
    let x = (x0 - figure.x_pad)..(x1 + figure.x_pad);
    let mut builder = ChartBuilder::on(&root);
    builder
        .caption(figure.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(80);
    // Linear and logarithmic charts are different types: one body for both.
    macro_rules! plot {
        ($chart:expr) => {{
            let mut chart = $chart.map_err(|e| failed(path, e))?;
            chart
                .configure_mesh()
                .x_desc(figure.x_label)
                .y_desc(figure.y_label)
                .y_label_formatter(&|v| format!("{v:.1e}"))
                .draw()
                .map_err(|e| failed(path, e))?;
            for (i, (label, points)) in series.iter().enumerate() {
                let colour = COLOURS[i % COLOURS.len()];
                let width = if figure.markers { 2 } else { 1 };
                chart
                    .draw_series(LineSeries::new(
                        points.iter().copied(),
                        colour.stroke_width(width),
                    ))
                    .map_err(|e| failed(path, e))?
                    .label(label.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
                if figure.markers {
                    chart
                        .draw_series(points.iter().map(|&p| Circle::new(p, 4, colour.filled())))
                        .map_err(|e| failed(path, e))?;
                }
            }
            chart
                .configure_series_labels()
                .position(if figure.markers {
                    SeriesLabelPosition::UpperLeft
                } else {
                    SeriesLabelPosition::UpperRight
                })
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|e| failed(path, e))?;
        }};
    }
    if figure.log_if_wide && y0 > 0.0 && y1 / y0 > 20.0 {
        plot!(builder.build_cartesian_2d(x, (y0 / 1.5..y1 * 1.5).log_scale()));
    } else if figure.log_if_wide {
        plot!(builder.build_cartesian_2d(x, 0.0..y1 * 1.1));
    } else {
        let pad = 0.05 * (y1 - y0);
        plot!(builder.build_cartesian_2d(x, (y0 - pad)..(y1 + pad)));
    }
    root.present().map_err(|e| failed(path, e))
}

/// Values against time, one line per series (label, t, y). `envelope` draws positive
/// values (largest |e| per window) on a logarithmic axis when they span more than 20x.
pub fn time_series(
    path: &Path,
    title: &str,
    y_label: &str,
    series: &[(String, &[f64], &[f64])],
    envelope: bool,
) -> Result<(), String> {
    let points: Vec<(String, Vec<(f64, f64)>)> = series
        .iter()
        .map(|(label, t, y)| {
            (
                label.clone(),
                t.iter().copied().zip(y.iter().copied()).collect(),
            )
        })
        .collect();
    let figure = Figure {
        size: (900, 520),
        title,
        x_label: "time (s)",
        y_label,
        markers: false,
        log_if_wide: envelope,
        x_pad: 0.0,
    };
    draw(path, &figure, &points)
}

/// A norm against omega, one line with markers per series (label, [(omega, value)]).
/// The y axis is logarithmic when the values span more than a factor of 20.
pub fn norm_vs_omega(
    path: &Path,
    title: &str,
    y_label: &str,
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<(), String> {
    let figure = Figure {
        size: (760, 520),
        title,
        x_label: "omega (rad/s)",
        y_label,
        markers: true,
        log_if_wide: true,
        x_pad: 0.5,
    };
    draw(path, &figure, series)
}
