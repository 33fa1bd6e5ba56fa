//! SVG figures in the manner of the paper's: figure 4 (link 0's error against time, one
//! line per law) and figures 5-6 (each law's L2 norm against omega). plotters' SVG backend
//! needs no display and no font files.

use std::path::Path;

use crate::error::FileError;

use plotters::prelude::*;

/// One colour per line: the laws first (pd, nlct, anlct), then Tableau's ten, repeating.
const COLOURS: [RGBColor; 10] = [
    RGBColor(0xd6, 0x27, 0x28),
    RGBColor(0x1f, 0x77, 0xb4),
    RGBColor(0x2c, 0xa0, 0x2c),
    RGBColor(0x94, 0x67, 0xbd),
    RGBColor(0xff, 0x7f, 0x0e),
    RGBColor(0x8c, 0x56, 0x4b),
    RGBColor(0xe3, 0x77, 0xc2),
    RGBColor(0x7f, 0x7f, 0x7f),
    RGBColor(0xbc, 0xbd, 0x22),
    RGBColor(0x17, 0xbe, 0xcf),
];

fn failed(path: &Path, e: impl std::fmt::Display) -> FileError {
    FileError::Figure {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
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

/// How an axis is scaled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    Linear,
    /// Positive values on a logarithmic axis spanning whole decades, each labelled.
    Log,
}

/// Lines against one x axis: (label, points), one colour per label.
pub type Series = Vec<(String, Vec<(f64, f64)>)>;

/// One chart of a figure; the panels of a figure stack and share its x axis and legend.
#[derive(Debug, Clone)]
pub struct Panel {
    pub y_label: String,
    pub scale: Scale,
    /// The same labels in the same order in every panel (the legend is the first's).
    pub series: Series,
}

/// The look of one figure.
struct Figure<'a> {
    size: (u32, u32),
    title: &'a str,
    x_label: &'a str,
    x_scale: Scale,
    /// Draw a marker at every point (few points), or just the line (a trace).
    markers: bool,
    /// Padding of a linear x range on each side.
    x_pad: f64,
    /// Dashed vertical lines at x, in the colour of series i: (i, x).
    marks: &'a [(usize, f64)],
    /// The first panel's share of the height when there are several; the rest share
    /// the remainder evenly.
    first_share: f64,
}

/// Width of the legend beside the data, px.
const LEGEND_WIDTH: u32 = 190;

/// The smallest |error| the log panel shows: below the rapier plant's resolution.
const ABS_FLOOR: f64 = 1e-7;

/// A tick label a reader of the paper reads: integers as integers, plain decimals, and
/// powers of ten on log axes; three significant digits, no trailing zeros.
fn tick(v: f64) -> String {
    tick_to(v, 3)
}

/// A tick of an axis whose ticks are about `step` apart (0 on a log axis): as many
/// significant digits as tell neighbours apart (1.635e-4 beside 1.64e-4), at least three.
fn tick_on(v: f64, step: f64) -> String {
    if step <= 0.0 || v == 0.0 || !step.is_finite() {
        return tick(v);
    }
    let needed = v.abs().log10().floor() - step.log10().floor() + 1.0;
    tick_to(v, (needed.clamp(3.0, 9.0)) as usize)
}

fn tick_to(v: f64, significant: usize) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if v.fract() == 0.0 && a < 1e6 {
        return format!("{v:.0}");
    }
    if !(1e-3..1e6).contains(&a) {
        let precision = significant - 1;
        let text = format!("{v:.precision$e}");
        let (mantissa, exponent) = text.split_once('e').unwrap_or((&text, "0"));
        let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
        return format!("{mantissa}e{exponent}");
    }
    let decimals = (significant as f64 - 1.0 - a.log10().floor()).max(0.0) as usize;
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

/// The drawn range of an axis holding `values`: whole decades a hair wide on a log axis
/// (so that both end decades get their label), padded on a linear one.
fn axis(values: impl Iterator<Item = f64>, scale: Scale, pad: Option<f64>) -> (f64, f64) {
    match scale {
        Scale::Log => {
            let (lo, hi) = range(values.filter(|v| *v > 0.0));
            let (lo, hi) = decades(lo.max(f64::MIN_POSITIVE), hi.max(f64::MIN_POSITIVE));
            (lo * 0.98, hi * 1.02)
        }
        Scale::Linear => {
            let (lo, hi) = range(values);
            let pad = pad.unwrap_or(0.05 * (hi - lo));
            (lo - pad, hi + pad)
        }
    }
}

/// Draw `panels` stacked, with the legend of the first beside them.
fn draw(path: &Path, figure: &Figure<'_>, panels: &[Panel]) -> Result<(), FileError> {
    let root = SVGBackend::new(path, figure.size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| failed(path, e))?;
    let root = root
        .titled(figure.title, ("sans-serif", 20))
        .map_err(|e| failed(path, e))?;
    let (data, legend) = root.split_horizontally(figure.size.0 - LEGEND_WIDTH);
    let xs = panels
        .iter()
        .flat_map(|p| p.series.iter().flat_map(|(_, s)| s.iter().map(|(x, _)| *x)))
        .chain(figure.marks.iter().map(|(_, x)| *x));
    let (x0, x1) = axis(xs, figure.x_scale, Some(figure.x_pad));
    let areas = match panels.len() {
        0 | 1 => vec![data],
        n => {
            let height = data.dim_in_pixel().1;
            let first = (f64::from(height) * figure.first_share) as u32;
            let (top, rest) = data.split_vertically(first);
            let mut areas = vec![top];
            areas.extend(rest.split_evenly((n - 1, 1)));
            areas
        }
    };
    for (area, panel) in areas.iter().zip(panels) {
        let ys = panel
            .series
            .iter()
            .flat_map(|(_, p)| p.iter().map(|(_, y)| *y));
        let (y0, y1) = axis(ys, panel.scale, None);
        // Linear axes get about ten ticks; a log axis labels its decades.
        let step = |scale: Scale, lo: f64, hi: f64| match scale {
            Scale::Linear => (hi - lo) / 10.0,
            Scale::Log => 0.0,
        };
        let (x_step, y_step) = (step(figure.x_scale, x0, x1), step(panel.scale, y0, y1));
        let mut builder = ChartBuilder::on(area);
        builder
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70);
        // Linear and logarithmic charts are different types: one body for all four.
        macro_rules! plot {
            ($chart:expr) => {{
                let mut chart = $chart.map_err(|e| failed(path, e))?;
                chart
                    .configure_mesh()
                    .x_desc(figure.x_label)
                    .y_desc(panel.y_label.as_str())
                    .label_style(("sans-serif", 13))
                    .axis_desc_style(("sans-serif", 14))
                    .x_label_formatter(&|v| tick_on(*v, x_step))
                    .y_label_formatter(&|v| tick_on(*v, y_step))
                    .max_light_lines(1)
                    .draw()
                    .map_err(|e| failed(path, e))?;
                for (i, (_, points)) in panel.series.iter().enumerate() {
                    let colour = COLOURS[i % COLOURS.len()];
                    let width = if figure.markers { 2 } else { 1 };
                    let shown = |&&(x, y): &&(f64, f64)| {
                        (figure.x_scale == Scale::Linear || x > 0.0)
                            && (panel.scale == Scale::Linear || y > 0.0)
                    };
                    let line: Vec<(f64, f64)> = points.iter().filter(shown).copied().collect();
                    chart
                        .draw_series(LineSeries::new(line.clone(), colour.stroke_width(width)))
                        .map_err(|e| failed(path, e))?;
                    if figure.markers {
                        let dots = line
                            .iter()
                            .map(|&(x, y)| Circle::new((x, y), 4, colour.filled()));
                        chart.draw_series(dots).map_err(|e| failed(path, e))?;
                    }
                }
                for &(i, x) in figure.marks {
                    let colour = COLOURS[i % COLOURS.len()];
                    chart
                        .draw_series(DashedLineSeries::new(
                            [(x, y0), (x, y1)],
                            6,
                            4,
                            colour.stroke_width(2),
                        ))
                        .map_err(|e| failed(path, e))?;
                }
            }};
        }
        match (figure.x_scale, panel.scale) {
            (Scale::Linear, Scale::Linear) => {
                plot!(builder.build_cartesian_2d(x0..x1, y0..y1))
            }
            (Scale::Linear, Scale::Log) => {
                plot!(builder.build_cartesian_2d(x0..x1, (y0..y1).log_scale()))
            }
            (Scale::Log, Scale::Linear) => {
                plot!(builder.build_cartesian_2d((x0..x1).log_scale(), y0..y1))
            }
            (Scale::Log, Scale::Log) => {
                plot!(builder.build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale()))
            }
        }
    }
    // The legend in its own column, so it never hides data.
    let labels = panels.first().map_or(&[][..], |p| p.series.as_slice());
    for (i, (label, _)) in labels.iter().enumerate() {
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
    if !figure.marks.is_empty() {
        let y = 40 + 24 * labels.len() as i32;
        legend
            .draw(&plotters::element::DashedPathElement::new(
                vec![(8, y), (32, y)],
                6,
                4,
                BLACK.stroke_width(2),
            ))
            .map_err(|e| failed(path, e))?;
        legend
            .draw(&Text::new(
                "predicted limit",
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
) -> Result<(), FileError> {
    let points = zipped(series);
    let figure = Figure {
        size: (960, if envelope { 520 } else { 720 }),
        title,
        x_label: "time (s)",
        x_scale: Scale::Linear,
        markers: false,
        x_pad: 0.0,
        marks: &[],
        // The trace is the subject; its |y| panel beneath is the detail.
        first_share: 0.6,
    };
    if envelope {
        let panel = Panel {
            y_label: y_label.to_string(),
            scale: Scale::Log,
            series: points,
        };
        return draw(path, &figure, &[panel]);
    }
    // "position error (rad)" becomes "|position error| (rad)" below the trace.
    let abs_label = match y_label.split_once(" (") {
        Some((what, unit)) => format!("|{what}| ({unit}"),
        None => format!("|{y_label}|"),
    };
    let abs: Series = points
        .iter()
        .map(|(label, p)| {
            let p = p
                .iter()
                .map(|&(x, y)| (x, y.abs().max(ABS_FLOOR)))
                .collect();
            (label.clone(), p)
        })
        .collect();
    let panels = [
        Panel {
            y_label: y_label.to_string(),
            scale: Scale::Linear,
            series: points,
        },
        Panel {
            y_label: abs_label,
            scale: Scale::Log,
            series: abs,
        },
    ];
    draw(path, &figure, &panels)
}

/// Curves against time on a linear axis, one line per series (label, t, y): a run's torques
/// or latencies (`xpdcs report --plot`).
pub fn curves(
    path: &Path,
    title: &str,
    y_label: &str,
    series: &[(String, &[f64], &[f64])],
) -> Result<(), FileError> {
    let figure = Figure {
        size: (960, 520),
        title,
        x_label: "time (s)",
        x_scale: Scale::Linear,
        markers: false,
        x_pad: 0.0,
        marks: &[],
        first_share: 1.0,
    };
    let panel = Panel {
        y_label: y_label.to_string(),
        scale: Scale::Linear,
        series: zipped(series),
    };
    draw(path, &figure, &[panel])
}

/// A norm against omega, one line with markers per series (label, [(omega, value)]), on a
/// logarithmic axis (the same for every such figure, so that siblings compare).
pub fn norm_vs_omega(
    path: &Path,
    title: &str,
    y_label: &str,
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<(), FileError> {
    let figure = Figure {
        size: (820, 520),
        title,
        x_label: "omega (rad/s)",
        x_scale: Scale::Linear,
        markers: true,
        x_pad: 0.5,
        marks: &[],
        first_share: 1.0,
    };
    let panel = Panel {
        y_label: y_label.to_string(),
        scale: Scale::Log,
        series: series.to_vec(),
    };
    draw(path, &figure, &[panel])
}

/// Panels of values against a network coordinate (a rate, a link's speed), one line with
/// markers per series, each axis as given; `marks` are dashed verticals (series, x), e.g.
/// where the static model predicts a series breaks.
pub fn network(
    path: &Path,
    title: &str,
    x_label: &str,
    x_scale: Scale,
    panels: &[Panel],
    marks: &[(usize, f64)],
) -> Result<(), FileError> {
    let figure = Figure {
        size: (960, 280 + 240 * panels.len().max(1) as u32),
        title,
        x_label,
        x_scale,
        markers: true,
        x_pad: 0.0,
        marks,
        first_share: 1.0 / panels.len().max(1) as f64,
    };
    draw(path, &figure, panels)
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
        assert_eq!(tick(1.65e-4), "1.65e-4");
        assert_eq!(tick(1.7e-4), "1.7e-4");
        assert_eq!(tick_on(1.635e-4, 2.5e-7), "1.635e-4");
        assert_eq!(tick_on(0.5, 0.1), "0.5");
        assert_eq!(tick(2.5), "2.5");
        assert_eq!(decades(1.5e-5, 2.1e-3), (1e-5, 1e-2));
    }
}
