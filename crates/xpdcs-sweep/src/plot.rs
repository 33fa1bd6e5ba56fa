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

/// How the y axis is scaled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scale {
    Linear,
    /// Positive values on a logarithmic axis spanning whole decades, each labelled.
    Log,
}

/// The look of one figure.
struct Figure<'a> {
    size: (u32, u32),
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    /// Draw a marker at every point (few points), or just the line (a trace).
    markers: bool,
    scale: Scale,
    /// Padding of the x range on each side.
    x_pad: f64,
    /// Below the main panel, a second one of |y| on a logarithmic axis (figure 4).
    abs_panel: bool,
}

/// Width of the legend beside the data, px.
const LEGEND_WIDTH: u32 = 190;

/// The smallest |error| the log panel shows: below the rapier plant's resolution.
const ABS_FLOOR: f64 = 1e-7;

/// A tick label a reader of the paper reads: integers as integers, plain decimals, and
/// powers of ten on log axes.
fn tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if v.fract() == 0.0 && a < 1e6 {
        return format!("{v:.0}");
    }
    if !(1e-3..1e6).contains(&a) {
        return format!("{v:.0e}");
    }
    // Enough decimals for two significant digits, then trailing zeros trimmed.
    let decimals = (1.0 - a.log10().floor()).max(0.0) as usize;
    let text = format!("{v:.decimals$}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    text.to_string()
}

/// The whole decades that hold (lo, hi), lo > 0.
fn decades(lo: f64, hi: f64) -> (f64, f64) {
    // Parsed, not powf: 1e-4 must be the double the axis labels as a decade.
    let power = |e: f64| format!("1e{e}").parse::<f64>().unwrap_or(1.0);
    let (lo_e, hi_e) = (lo.log10().floor(), hi.log10().ceil());
    let hi_e = if hi_e > lo_e { hi_e } else { lo_e + 1.0 };
    (power(lo_e), power(hi_e))
}

/// Draw `series` (label, points) as lines, one colour each, with the legend beside them.
fn draw(
    path: &Path,
    figure: &Figure<'_>,
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<(), String> {
    let root = SVGBackend::new(path, figure.size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| failed(path, e))?;
    let root = root
        .titled(figure.title, ("sans-serif", 20))
        .map_err(|e| failed(path, e))?;
    let (data, legend) = root.split_horizontally(figure.size.0 - LEGEND_WIDTH);
    let (x0, x1) = range(series.iter().flat_map(|(_, p)| p.iter().map(|(x, _)| *x)));
    let x = (x0 - figure.x_pad)..(x1 + figure.x_pad);
    let panels: Vec<(DrawingArea<SVGBackend, plotters::coord::Shift>, Scale, bool)> =
        if figure.abs_panel {
            let height = data.dim_in_pixel().1;
            let (top, bottom) = data.split_vertically(height * 3 / 5);
            vec![(top, figure.scale, false), (bottom, Scale::Log, true)]
        } else {
            vec![(data, figure.scale, false)]
        };
    for (area, scale, abs) in panels {
        let shown = |y: f64| if abs { y.abs().max(ABS_FLOOR) } else { y };
        let ys = series
            .iter()
            .flat_map(|(_, p)| p.iter().map(|(_, y)| shown(*y)))
            .filter(|y| scale == Scale::Linear || *y > 0.0);
        let (y0, y1) = range(ys);
        // "position error (rad)" becomes "|position error| (rad)".
        let y_label = match (abs, figure.y_label.split_once(" (")) {
            (true, Some((what, unit))) => format!("|{what}| ({unit}"),
            (true, None) => format!("|{}|", figure.y_label),
            (false, _) => figure.y_label.to_string(),
        };
        let mut builder = ChartBuilder::on(&area);
        builder
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70);
        // Linear and logarithmic charts are different types: one body for both.
        macro_rules! plot {
            ($chart:expr) => {{
                let mut chart = $chart.map_err(|e| failed(path, e))?;
                chart
                    .configure_mesh()
                    .x_desc(figure.x_label)
                    .y_desc(y_label.as_str())
                    .x_label_formatter(&|v| tick(*v))
                    .y_label_formatter(&|v| tick(*v))
                    .max_light_lines(1)
                    .draw()
                    .map_err(|e| failed(path, e))?;
                for (i, (_, points)) in series.iter().enumerate() {
                    let colour = COLOURS[i % COLOURS.len()];
                    let width = if figure.markers { 2 } else { 1 };
                    let line = points.iter().map(|&(x, y)| (x, shown(y)));
                    chart
                        .draw_series(LineSeries::new(line, colour.stroke_width(width)))
                        .map_err(|e| failed(path, e))?;
                    if figure.markers {
                        let dots = points
                            .iter()
                            .map(|&(x, y)| Circle::new((x, shown(y)), 4, colour.filled()));
                        chart.draw_series(dots).map_err(|e| failed(path, e))?;
                    }
                }
            }};
        }
        match scale {
            Scale::Log => {
                let (lo, hi) = decades(y0.max(f64::MIN_POSITIVE), y1.max(f64::MIN_POSITIVE));
                // A hair beyond the decades, so that both end decades get their label.
                let (lo, hi) = (lo * 0.98, hi * 1.02);
                plot!(builder.build_cartesian_2d(x.clone(), (lo..hi).log_scale()));
            }
            Scale::Linear => {
                let pad = 0.05 * (y1 - y0);
                plot!(builder.build_cartesian_2d(x.clone(), (y0 - pad)..(y1 + pad)));
            }
        }
    }
    // The legend in its own column, so it never hides data.
    for (i, (label, _)) in series.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let y = 40 + 24 * i as i32;
        legend
            .draw(&PathElement::new(
                vec![(8, y), (32, y)],
                colour.stroke_width(3),
            ))
            .map_err(|e| failed(path, e))?;
        legend
            .draw(&Text::new(
                label.as_str(),
                (40, y - 7),
                ("sans-serif", 15).into_font(),
            ))
            .map_err(|e| failed(path, e))?;
    }
    root.present().map_err(|e| failed(path, e))
}

/// Series given as (label, t, y) as (label, points).
fn zipped(series: &[(String, &[f64], &[f64])]) -> Vec<(String, Vec<(f64, f64)>)> {
    series
        .iter()
        .map(|(label, t, y)| {
            (
                label.clone(),
                t.iter().copied().zip(y.iter().copied()).collect(),
            )
        })
        .collect()
}

/// Values against time, one line per series (label, t, y). `envelope` draws positive
/// values (largest |e| per window) on a logarithmic axis; a raw trace gets a second panel
/// of |y| on one.
pub fn time_series(
    path: &Path,
    title: &str,
    y_label: &str,
    series: &[(String, &[f64], &[f64])],
    envelope: bool,
) -> Result<(), String> {
    let points = zipped(series);
    let figure = Figure {
        size: (960, if envelope { 520 } else { 720 }),
        title,
        x_label: "time (s)",
        y_label,
        markers: false,
        scale: if envelope { Scale::Log } else { Scale::Linear },
        x_pad: 0.0,
        abs_panel: !envelope,
    };
    draw(path, &figure, &points)
}

/// Curves against time on a linear axis, one line per series (label, t, y): a run's torques
/// or latencies (`xpdcs report --plot`).
pub fn curves(
    path: &Path,
    title: &str,
    y_label: &str,
    series: &[(String, &[f64], &[f64])],
) -> Result<(), String> {
    let points = zipped(series);
    let figure = Figure {
        size: (960, 520),
        title,
        x_label: "time (s)",
        y_label,
        markers: false,
        scale: Scale::Linear,
        x_pad: 0.0,
        abs_panel: false,
    };
    draw(path, &figure, &points)
}

/// A norm against omega, one line with markers per series (label, [(omega, value)]), on a
/// logarithmic axis (the same for every such figure, so that siblings compare).
pub fn norm_vs_omega(
    path: &Path,
    title: &str,
    y_label: &str,
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<(), String> {
    let figure = Figure {
        size: (820, 520),
        title,
        x_label: "omega (rad/s)",
        y_label,
        markers: true,
        scale: Scale::Log,
        x_pad: 0.5,
        abs_panel: false,
    };
    draw(path, &figure, series)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_read_as_numbers() {
        assert_eq!(tick(2.0), "2");
        assert_eq!(tick(0.0), "0");
        assert_eq!(tick(-0.08), "-0.08");
        assert_eq!(tick(0.025), "0.025");
        assert_eq!(tick(1e-4), "1e-4");
        assert_eq!(tick(2.5), "2.5");
        assert_eq!(decades(1.5e-5, 2.1e-3), (1e-5, 1e-2));
    }
}
