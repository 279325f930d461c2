//! The paper's figures as SVG, drawn with plotters' SVG backend: a figure is a stack of panels
//! sharing the x axis, each with axes, ticks, labels with units, a light grid and a legend.
//!
//! plotters is used without any font feature: its SVG backend writes text as `<text>` elements in
//! the generic `sans-serif` family and lays it out with a built-in size estimate, so neither
//! building nor running needs font files.

use plotters::prelude::*;
use thiserror::Error;

/// The SVG could not be drawn.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("cannot draw the figure: {0}")]
pub struct PlotError(pub String);

fn plot_err<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError(e.to_string())
}

/// One line of a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub label: String,
    /// y values (same length as the figure's x).
    pub y: Vec<f64>,
}

/// One panel: several series over the shared x axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// The y-axis label, with units.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
}

/// A figure: panels stacked vertically over one x axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Title at the top.
    pub title: String,
    /// The x-axis label, with units.
    pub x_label: String,
    /// The shared x values.
    pub x: Vec<f64>,
    /// The panels, top to bottom.
    pub panels: Vec<Panel>,
}

const WIDTH: u32 = 900;
const PANEL_H: u32 = 230;
const TITLE_H: u32 = 40;
/// Room right of each panel for its legend.
const LEGEND_W: u32 = 110;
const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// The data range of a panel, padded by 5 % (a constant series gets a non-empty range).
fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    if hi - lo <= 1e-12 * lo.abs().max(hi.abs()) {
        let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - d, hi + d);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// A power of ten to factor out of the tick labels (0 when the values read well as they are).
fn exponent_for(lo: f64, hi: f64) -> i32 {
    let m = lo.abs().max(hi.abs());
    if m == 0.0 || (1e-2..1e4).contains(&m) {
        0
    } else {
        m.log10().floor() as i32
    }
}

/// A tick label: up to 4 significant decimals, no trailing zeros, no "-0".
fn tick_label(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" || s.is_empty() {
        "0".to_string()
    } else {
        s.to_string()
    }
}

impl Figure {
    /// Renders the figure as a standalone SVG document.
    pub fn to_svg(&self) -> Result<String, PlotError> {
        let n = self.panels.len().max(1);
        let height = TITLE_H + n as u32 * PANEL_H + 30;
        let mut buf = String::new();
        {
            let root = SVGBackend::with_string(&mut buf, (WIDTH, height)).into_drawing_area();
            root.fill(&WHITE).map_err(plot_err)?;
            let root = root
                .titled(
                    &self.title,
                    ("sans-serif", 20).into_font().style(FontStyle::Bold),
                )
                .map_err(plot_err)?;
            let lo = self.x.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = self.x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let (x0, x1) = if lo.is_finite() && hi > lo {
                (lo, hi)
            } else {
                (0.0, 1.0)
            };
            let areas = root.split_evenly((n, 1));
            for (k, (panel, area)) in self.panels.iter().zip(&areas).enumerate() {
                let (y0, y1) = range(panel.series.iter().flat_map(|se| se.y.iter().copied()));
                let e = exponent_for(y0, y1);
                let scale = 10f64.powi(-e);
                let last = k + 1 == n;
                let mut chart = ChartBuilder::on(area)
                    .margin_left(10)
                    .margin_right(LEGEND_W)
                    .margin_top(6)
                    .x_label_area_size(if last { 48 } else { 24 })
                    .y_label_area_size(84)
                    .build_cartesian_2d(x0..x1, y0 * scale..y1 * scale)
                    .map_err(plot_err)?;
                let y_desc = if e == 0 {
                    panel.y_label.clone()
                } else {
                    format!("{}  ×1e{e}", panel.y_label)
                };
                let mut mesh = chart.configure_mesh();
                mesh.y_desc(y_desc)
                    .light_line_style(TRANSPARENT)
                    .bold_line_style(RGBColor(225, 225, 225))
                    .x_label_formatter(&|v| tick_label(*v))
                    .y_label_formatter(&|v| tick_label(*v))
                    .label_style(("sans-serif", 13))
                    .axis_desc_style(("sans-serif", 15));
                if last {
                    mesh.x_desc(self.x_label.as_str());
                }
                mesh.draw().map_err(plot_err)?;
                for (j, se) in panel.series.iter().enumerate() {
                    let color = PALETTE[j % PALETTE.len()];
                    let points = self
                        .x
                        .iter()
                        .zip(&se.y)
                        .filter(|(x, y)| x.is_finite() && y.is_finite())
                        .map(|(x, y)| (*x, y * scale));
                    chart
                        .draw_series(LineSeries::new(points, color.stroke_width(2)))
                        .map_err(plot_err)?;
                }
                // The legend, right of the plotting area (drawn on the panel itself, so that the
                // plotting area's clipping does not cut the swatches).
                let lx = (WIDTH - LEGEND_W) as i32 + 8;
                for (j, se) in panel.series.iter().enumerate() {
                    let color = PALETTE[j % PALETTE.len()];
                    let ly = 16 + 20 * j as i32;
                    area.draw(&PathElement::new(
                        vec![(lx, ly), (lx + 22, ly)],
                        color.stroke_width(3),
                    ))
                    .map_err(plot_err)?;
                    area.draw(&Text::new(
                        se.label.clone(),
                        (lx + 28, ly - 7),
                        ("sans-serif", 14),
                    ))
                    .map_err(plot_err)?;
                }
            }
            root.present().map_err(plot_err)?;
        }
        Ok(buf)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_values_get_a_factored_exponent() {
        assert_eq!(exponent_for(-2e-3, 1e-3), -3);
        assert_eq!(exponent_for(-0.2, 0.1), 0);
        assert_eq!(range([1.0, 1.0].into_iter()), (0.9, 1.1));
        assert_eq!(tick_label(-0.00001), "0");
        assert_eq!(tick_label(20.0), "20");
        assert_eq!(tick_label(-0.125), "-0.125");
    }

    #[test]
    fn svg_has_text_and_one_line_per_series() {
        let fig = Figure {
            title: "t & <x>".into(),
            x_label: "time (s)".into(),
            x: vec![0.0, 1.0, 2.0],
            panels: vec![Panel {
                y_label: "y (m)".into(),
                series: vec![
                    Series {
                        label: "a".into(),
                        y: vec![0.0, 1.0, 4.0],
                    },
                    Series {
                        label: "b".into(),
                        y: vec![1.0, 1.0, 1.0],
                    },
                ],
            }],
        };
        let svg = fig.to_svg().unwrap();
        assert!(svg.contains("<svg") && svg.contains("<text"));
        assert!(svg.contains("time (s)") && svg.contains("y (m)"));
        // two data lines plus two legend swatches
        assert!(svg.matches("<polyline").count() >= 4, "{svg}");
        assert!(!svg.contains("t & <x>"), "text must be escaped");
    }
}
