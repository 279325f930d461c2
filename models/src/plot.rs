//! The paper's figures as SVG, drawn with plotters' SVG backend: a figure is a stack of panels
//! sharing the x axis, each with axes, ticks, labels with units, a light grid and a legend.
//!
//! plotters is used without any font feature: its SVG backend writes text as `<text>` elements in
//! the generic `sans-serif` family and lays it out with a built-in size estimate, so neither
//! building nor running needs font files.
//!
//! The data lines are not drawn by plotters (whose backend coordinates are integers, which turns
//! slowly varying curves into staircases) but written as SVG polylines with coordinates to 1/100
//! px, mapped exactly like plotters' axes. Long series go through a [`Decimator`] that keeps, per
//! pixel column, the first, lowest, highest and last point, so a figure of a million points has
//! the size of one of a few thousand and still shows every extreme. A series that coincides with
//! an earlier one of its panel is dashed and says so in the legend.

use std::fmt::Write as _;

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
    /// The points (x, y), in x order.
    pub points: Vec<(f64, f64)>,
    /// Drawn dashed (on top of a series it coincides with).
    pub dashed: bool,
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
    /// The x range shown.
    pub x_range: (f64, f64),
    /// The panels, top to bottom.
    pub panels: Vec<Panel>,
}

/// Pixel columns a [`Decimator`] keeps extremes for: twice the plotting width.
pub const DECIMATION_COLUMNS: usize = 1400;

/// A column of a [`Decimator`]: its index, its kept points `(order, x, y)` — first, min, max,
/// last — and how many points it has seen.
type Column = (usize, [(usize, f64, f64); 4], usize);

/// Streaming min/max decimation of one series: points arrive in x order; per column of
/// `(x1 − x0)/columns` it keeps the first, the lowest, the highest and the last point, in their
/// order, so at most 4 points per column survive and no extreme is lost.
#[derive(Debug, Clone, PartialEq)]
pub struct Decimator {
    x0: f64,
    width: f64,
    columns: usize,
    /// The column being filled.
    current: Option<Column>,
    out: Vec<(f64, f64)>,
}

impl Decimator {
    /// A decimator for x in `[x0, x1]` with `columns` columns.
    pub fn new(x0: f64, x1: f64, columns: usize) -> Self {
        Self {
            x0,
            width: (x1 - x0).max(f64::MIN_POSITIVE),
            columns: columns.max(1),
            current: None,
            out: Vec::new(),
        }
    }

    /// Adds the next point (non-finite values are skipped).
    pub fn push(&mut self, x: f64, y: f64) {
        if !(x.is_finite() && y.is_finite()) {
            return;
        }
        let col = (((x - self.x0) / self.width) * self.columns as f64).floor();
        let col = col.clamp(0.0, (self.columns - 1) as f64) as usize;
        match &mut self.current {
            Some((c, kept, n)) if *c == col => {
                let p = (*n, x, y);
                *n += 1;
                if y < kept[1].2 {
                    kept[1] = p;
                }
                if y > kept[2].2 {
                    kept[2] = p;
                }
                kept[3] = p;
            }
            _ => {
                self.flush();
                self.current = Some((col, [(0, x, y); 4], 1));
            }
        }
    }

    fn flush(&mut self) {
        if let Some((_, mut kept, _)) = self.current.take() {
            kept.sort_by_key(|k| k.0);
            let mut last = None;
            for (order, x, y) in kept {
                if last != Some(order) {
                    self.out.push((x, y));
                    last = Some(order);
                }
            }
        }
    }

    /// The kept points.
    pub fn finish(mut self) -> Vec<(f64, f64)> {
        self.flush();
        self.out
    }
}

pub(crate) const WIDTH: u32 = 900;
const PANEL_H: u32 = 230;
const TITLE_H: u32 = 40;
/// Room right of each panel for its legend.
const LEGEND_W: u32 = 110;
pub(crate) const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// The data range of a panel, padded by 5 % (a constant series gets a non-empty range).
pub(crate) fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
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
pub(crate) fn exponent_for(lo: f64, hi: f64) -> i32 {
    let m = lo.abs().max(hi.abs());
    if m == 0.0 || (1e-2..1e4).contains(&m) {
        0
    } else {
        m.log10().floor() as i32
    }
}

/// A tick label: up to 4 significant decimals, no trailing zeros, no "-0".
pub(crate) fn tick_label(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" || s.is_empty() {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// The SVG colour of a palette entry.
pub(crate) fn hex(c: RGBColor) -> String {
    format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
}

/// Dash patterns of dashed series, by their index in the panel.
const DASHES: [&str; 3] = ["7,5", "2,4", "12,4"];

/// Maps data coordinates to SVG coordinates as plotters maps its axes: the data range's corners
/// land on the pixels plotters gives them, and everything between is linear, in floating point.
struct PixelMap {
    x: (f64, f64, f64, f64),
    y: (f64, f64, f64, f64),
}

impl PixelMap {
    fn px(&self, v: (f64, f64)) -> (f64, f64) {
        let lin = |(a, b, pa, pb): (f64, f64, f64, f64), v: f64| pa + (v - a) / (b - a) * (pb - pa);
        (lin(self.x, v.0), lin(self.y, v.1))
    }
}

/// A polyline with coordinates to 1/100 px.
fn polyline(
    points: impl Iterator<Item = (f64, f64)>,
    color: RGBColor,
    width: f64,
    dash: Option<&str>,
) -> String {
    let mut s = format!(
        r#"<polyline fill="none" stroke="{}" stroke-width="{width}" stroke-linejoin="round""#,
        hex(color)
    );
    if let Some(d) = dash {
        let _ = write!(s, r#" stroke-dasharray="{d}""#);
    }
    s.push_str(r#" points=""#);
    for (i, (x, y)) in points.enumerate() {
        let _ = write!(s, "{}{x:.2},{y:.2}", if i == 0 { "" } else { " " });
    }
    s.push_str("\"/>\n");
    s
}

impl Figure {
    /// Renders the figure as a standalone SVG document.
    pub fn to_svg(&self) -> Result<String, PlotError> {
        let n = self.panels.len().max(1);
        let height = TITLE_H + n as u32 * PANEL_H + 30;
        let mut buf = String::new();
        let mut lines = String::new();
        {
            let root = SVGBackend::with_string(&mut buf, (WIDTH, height)).into_drawing_area();
            root.fill(&WHITE).map_err(plot_err)?;
            let root = root
                .titled(
                    &self.title,
                    ("sans-serif", 20).into_font().style(FontStyle::Bold),
                )
                .map_err(plot_err)?;
            let (lo, hi) = self.x_range;
            let (x0, x1) = if lo.is_finite() && hi > lo {
                (lo, hi)
            } else {
                (0.0, 1.0)
            };
            let areas = root.split_evenly((n, 1));
            for (k, (panel, area)) in self.panels.iter().zip(&areas).enumerate() {
                let (y0, y1) = range(
                    panel
                        .series
                        .iter()
                        .flat_map(|se| se.points.iter().map(|p| p.1)),
                );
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
                let (a, b) = (
                    chart.backend_coord(&(x0, y0 * scale)),
                    chart.backend_coord(&(x1, y1 * scale)),
                );
                let map = PixelMap {
                    x: (x0, x1, a.0 as f64, b.0 as f64),
                    y: (y0 * scale, y1 * scale, a.1 as f64, b.1 as f64),
                };
                self.panel_lines(panel, &map, scale, area, &mut lines)?;
            }
            root.present().map_err(plot_err)?;
        }
        match buf.rfind("</svg>") {
            Some(end) => buf.insert_str(end, &lines),
            None => return Err(PlotError("plotters wrote no </svg>".into())),
        }
        Ok(buf)
    }

    /// The data lines of one panel (as SVG text appended to `lines`) and its legend, right of
    /// the plotting area.
    fn panel_lines(
        &self,
        panel: &Panel,
        map: &PixelMap,
        scale: f64,
        area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
        lines: &mut String,
    ) -> Result<(), PlotError> {
        let (origin, _) = area.get_pixel_range();
        let (ox, oy) = (origin.start as f64, area.get_pixel_range().1.start as f64);
        let lx = ox + (WIDTH - LEGEND_W) as f64 + 8.0;
        for (j, se) in panel.series.iter().enumerate() {
            let color = PALETTE[j % PALETTE.len()];
            let dash = se.dashed.then(|| DASHES[j % DASHES.len()]);
            let pts = se
                .points
                .iter()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .map(|&(x, y)| map.px((x, y * scale)));
            lines.push_str(&polyline(pts, color, 2.0, dash));
            let ly = oy + 16.0 + 20.0 * j as f64;
            lines.push_str(&polyline(
                [(lx, ly), (lx + 22.0, ly)].into_iter(),
                color,
                3.0,
                dash,
            ));
            area.draw(&Text::new(
                se.label.clone(),
                ((lx - ox) as i32 + 28, (ly - oy) as i32 - 7),
                ("sans-serif", 14),
            ))
            .map_err(plot_err)?;
        }
        Ok(())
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

    fn series(label: &str, points: Vec<(f64, f64)>, dashed: bool) -> Series {
        Series {
            label: label.into(),
            points,
            dashed,
        }
    }

    /// The points of every data or legend polyline (`<polyline … stroke-linejoin="round" …
    /// points="x,y x,y"/>`, as [`polyline`] writes them) of an SVG.
    fn polylines(svg: &str) -> Vec<Vec<(f64, f64)>> {
        svg.split("<polyline")
            .skip(1)
            .filter(|el| el.split("/>").next().unwrap().contains("stroke-linejoin"))
            .filter_map(|el| {
                let pts = el.split(" points=\"").nth(1)?.split('"').next()?;
                Some(
                    pts.split(' ')
                        .map(|p| {
                            let (x, y) = p.split_once(',').unwrap();
                            (x.parse().unwrap(), y.parse().unwrap())
                        })
                        .collect(),
                )
            })
            .collect()
    }

    #[test]
    fn svg_has_text_and_one_line_per_series() {
        let fig = Figure {
            title: "t & <x>".into(),
            x_label: "time (s)".into(),
            x_range: (0.0, 2.0),
            panels: vec![Panel {
                y_label: "y (m)".into(),
                series: vec![
                    series("a", vec![(0.0, 0.0), (1.0, 1.0), (2.0, 4.0)], false),
                    series("b", vec![(0.0, 1.0), (1.0, 1.0), (2.0, 1.0)], true),
                ],
            }],
        };
        let svg = fig.to_svg().unwrap();
        assert!(svg.contains("<svg") && svg.contains("<text"));
        assert!(svg.contains("time (s)") && svg.contains("y (m)"));
        // two data lines plus two legend swatches, the dashed series' both dashed
        assert_eq!(polylines(&svg).len(), 4, "{svg}");
        assert_eq!(svg.matches("stroke-dasharray").count(), 2);
        assert!(!svg.contains("t & <x>"), "text must be escaped");
    }

    #[test]
    fn slow_curves_have_no_staircase() {
        // 2000 points of a line rising by about 160 px: with integer coordinates most
        // neighbours would share a pixel row (a staircase); here every point has its own y.
        let pts: Vec<(f64, f64)> = (0..2000).map(|i| (i as f64, i as f64)).collect();
        let fig = Figure {
            title: "t".into(),
            x_label: "x".into(),
            x_range: (0.0, 1999.0),
            panels: vec![Panel {
                y_label: "y".into(),
                series: vec![series("a", pts, false)],
            }],
        };
        let line = &polylines(&fig.to_svg().unwrap())[0];
        assert_eq!(line.len(), 2000);
        let span = line[0].1 - line[1999].1;
        assert!(span > 100.0, "{span}");
        for w in line.windows(2) {
            assert!(
                w[1].1 < w[0].1,
                "y must fall strictly (SVG y is down): {w:?}"
            );
            let (dx, dy) = (w[1].0 - w[0].0, w[0].1 - w[1].1);
            // Each step is 1/1999 of the span, to the 1/100 px rounding.
            assert!((dy - span / 1999.0).abs() <= 0.011, "{dy}");
            assert!(dx > 0.0);
        }
    }

    #[test]
    fn decimation_keeps_extremes_and_bounds_the_size() {
        // A million points of a slow sine with one-sample spikes: the spikes must survive.
        let n = 1_000_000;
        let y = |i: usize| {
            let base = (i as f64 * 1e-5).sin();
            match i {
                123_457 => 5.0,
                876_543 => -7.0,
                _ => base,
            }
        };
        let mut d = Decimator::new(0.0, (n - 1) as f64, DECIMATION_COLUMNS);
        for i in 0..n {
            d.push(i as f64, y(i));
        }
        let kept = d.finish();
        assert!(kept.len() <= 4 * DECIMATION_COLUMNS, "{}", kept.len());
        assert!(kept.contains(&(123_457.0, 5.0)) && kept.contains(&(876_543.0, -7.0)));
        assert!(kept.windows(2).all(|w| w[1].0 > w[0].0), "x order kept");
        assert_eq!(kept.first(), Some(&(0.0, 0.0)));
        assert_eq!(kept.last(), Some(&((n - 1) as f64, y(n - 1))));
        // Per column, the kept extremes are the true ones (checked on the raw data).
        let width = (n - 1) as f64 / DECIMATION_COLUMNS as f64;
        for c in [0, 137, 1399] {
            let (lo, hi) = (0..n)
                .filter(|&i| ((i as f64 / width).floor() as usize).min(1399) == c)
                .map(y)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(v), b.max(v))
                });
            let col: Vec<f64> = kept
                .iter()
                .filter(|p| ((p.0 / width).floor() as usize).min(1399) == c)
                .map(|p| p.1)
                .collect();
            assert!(col.contains(&lo) && col.contains(&hi), "column {c}");
        }
        // Fewer points than columns: every point is kept as it is.
        let mut d = Decimator::new(0.0, 10.0, DECIMATION_COLUMNS);
        let few: Vec<(f64, f64)> = (0..=10).map(|i| (i as f64, (i * i) as f64)).collect();
        few.iter().for_each(|&(x, y)| d.push(x, y));
        assert_eq!(d.finish(), few);
    }
}
