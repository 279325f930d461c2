//! The campaign's SVG figures, in the style of [`crate::plot`] (plotters' SVG backend for axes,
//! ticks and labels; data drawn as SVG elements with coordinates to 1/100 px):
//!
//! - the envelope of the angle against time: the median as a line over a light min–max band and
//!   a darker 5–95 % band;
//! - the histogram of the largest angle of each sample.

use std::fmt::Write as _;

use plotters::prelude::*;

use crate::plot::{exponent_for, hex, range, tick_label, PlotError, PALETTE, WIDTH};

const HEIGHT: u32 = 460;

fn plot_err<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError(e.to_string())
}

/// Linear data → pixel map of one chart.
struct Map {
    x: (f64, f64, f64, f64),
    y: (f64, f64, f64, f64),
}

impl Map {
    fn px(&self, (x, y): (f64, f64)) -> (f64, f64) {
        let lin = |(a, b, pa, pb): (f64, f64, f64, f64), v: f64| pa + (v - a) / (b - a) * (pb - pa);
        (lin(self.x, x), lin(self.y, y))
    }
}

/// Draws the frame of a one-panel chart (title, axes, ticks, labels) for the data ranges given,
/// with `legend` entries (label, colour, opacity) right of the plot, and returns the SVG with
/// `data(map)` inserted before its end.
fn chart(
    title: &str,
    x_label: &str,
    y_label: &str,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    legend: &[(&str, RGBColor, f64)],
    data: impl FnOnce(&Map) -> String,
) -> Result<String, PlotError> {
    let mut buf = String::new();
    let e = exponent_for(y0, y1);
    let scale = 10f64.powi(-e);
    let map;
    {
        let root = SVGBackend::with_string(&mut buf, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let root = root
            .titled(title, ("sans-serif", 20).into_font().style(FontStyle::Bold))
            .map_err(plot_err)?;
        let mut ch = ChartBuilder::on(&root)
            .margin_left(10)
            .margin_right(170)
            .margin_top(6)
            .x_label_area_size(48)
            .y_label_area_size(84)
            .build_cartesian_2d(x0..x1, y0 * scale..y1 * scale)
            .map_err(plot_err)?;
        let y_desc = if e == 0 {
            y_label.to_string()
        } else {
            format!("{y_label}  ×1e{e}")
        };
        ch.configure_mesh()
            .y_desc(y_desc)
            .x_desc(x_label)
            .light_line_style(TRANSPARENT)
            .bold_line_style(RGBColor(225, 225, 225))
            .x_label_formatter(&|v| tick_label(*v))
            .y_label_formatter(&|v| tick_label(*v))
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .draw()
            .map_err(plot_err)?;
        let (a, b) = (
            ch.backend_coord(&(x0, y0 * scale)),
            ch.backend_coord(&(x1, y1 * scale)),
        );
        map = Map {
            x: (x0, x1, a.0 as f64, b.0 as f64),
            y: (y0, y1, a.1 as f64, b.1 as f64),
        };
        let lx = (WIDTH - 160) as i32;
        for (j, (label, _, _)) in legend.iter().enumerate() {
            root.draw(&Text::new(
                label.to_string(),
                (lx + 28, 14 + 22 * j as i32),
                ("sans-serif", 14),
            ))
            .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    let mut svg = data(&map);
    let lx = (WIDTH - 160) as f64;
    for (j, (_, c, opacity)) in legend.iter().enumerate() {
        let y = 40.0 + 22.0 * j as f64 + 8.0;
        let _ = writeln!(
            svg,
            r#"<rect x="{lx:.2}" y="{:.2}" width="22" height="12" fill="{}" fill-opacity="{opacity}"/>"#,
            y - 6.0,
            hex(*c)
        );
    }
    let end = buf
        .rfind("</svg>")
        .ok_or_else(|| PlotError("plotters wrote no </svg>".into()))?;
    buf.insert_str(end, &svg);
    Ok(buf)
}

/// A filled polygon between two curves over the same x values.
fn band(map: &Map, xs: &[f64], lo: &[f64], hi: &[f64], color: RGBColor, opacity: f64) -> String {
    let mut s = format!(
        r#"<polygon fill="{}" fill-opacity="{opacity}" stroke="none" points=""#,
        hex(color)
    );
    let pts = xs
        .iter()
        .zip(hi)
        .chain(xs.iter().zip(lo).rev())
        .filter(|(x, y)| x.is_finite() && y.is_finite());
    for (i, (&x, &y)) in pts.enumerate() {
        let (px, py) = map.px((x, y));
        let _ = write!(s, "{}{px:.2},{py:.2}", if i == 0 { "" } else { " " });
    }
    s.push_str("\"/>\n");
    s
}

/// The angle envelope against time: `stats[k]` are the [`super::envelope::LEVELS`] statistics
/// at `times[k]`.
pub fn envelope_svg(
    times: &[f64],
    stats: &[[f64; 7]],
    y_label: &str,
    samples: usize,
) -> Result<String, PlotError> {
    let col = |i: usize| stats.iter().map(|s| s[i]).collect::<Vec<_>>();
    let (min, p5, p50, p95, max) = (col(0), col(2), col(3), col(4), col(6));
    let yr = range(min.iter().chain(&max).copied());
    let xr = (
        times.first().copied().unwrap_or(0.0),
        times.last().copied().unwrap_or(1.0),
    );
    let xr = if xr.1 > xr.0 { xr } else { (xr.0, xr.0 + 1.0) };
    let blue = PALETTE[0];
    let title = format!("Campaign: {y_label} over {samples} samples");
    chart(
        &title,
        "time (s)",
        y_label,
        xr,
        yr,
        &[
            ("median", blue, 1.0),
            ("5–95 %", blue, 0.35),
            ("min–max", blue, 0.15),
        ],
        |map| {
            let mut s = band(map, times, &min, &max, blue, 0.15);
            s.push_str(&band(map, times, &p5, &p95, blue, 0.35));
            let _ = write!(
                s,
                r#"<polyline fill="none" stroke="{}" stroke-width="2" stroke-linejoin="round" points=""#,
                hex(blue)
            );
            let pts = times
                .iter()
                .zip(&p50)
                .filter(|(x, y)| x.is_finite() && y.is_finite());
            for (i, (&x, &y)) in pts.enumerate() {
                let (px, py) = map.px((x, y));
                let _ = write!(s, "{}{px:.2},{py:.2}", if i == 0 { "" } else { " " });
            }
            s.push_str("\"/>\n");
            s
        },
    )
}

/// The bins of a histogram of `values` over [min, max]: `(lo, width, counts)`; about √n bins
/// (5 to 50).
pub fn bins(values: &[f64]) -> (f64, f64, Vec<usize>) {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if v.is_empty() {
        return (0.0, 1.0, vec![0]);
    }
    let n = ((v.len() as f64).sqrt().ceil() as usize).clamp(5, 50);
    let width = if hi > lo { (hi - lo) / n as f64 } else { 1.0 };
    let mut counts = vec![0; n];
    for x in v {
        let b = (((x - lo) / width).floor() as usize).min(n - 1);
        counts[b] += 1;
    }
    (lo, width, counts)
}

/// The histogram of the largest angle of each sample.
pub fn histogram_svg(values: &[f64], x_label: &str) -> Result<String, PlotError> {
    let (lo, width, counts) = bins(values);
    let top = counts.iter().copied().max().unwrap_or(0).max(1) as f64;
    let xr = (lo, lo + width * counts.len() as f64);
    let color = PALETTE[0];
    let title = format!("Campaign: largest {x_label} of {} samples", values.len());
    chart(
        &title,
        &format!("largest {x_label}"),
        "samples",
        xr,
        (0.0, top * 1.05),
        &[("samples per bin", color, 0.7)],
        |map| {
            let mut s = String::new();
            for (b, &c) in counts.iter().enumerate() {
                let x = lo + width * b as f64;
                let (x0, y0) = map.px((x, c as f64));
                let (x1, y1) = map.px((x + width, 0.0));
                let _ = writeln!(
                    s,
                    r#"<rect x="{x0:.2}" y="{y0:.2}" width="{:.2}" height="{:.2}" fill="{}" fill-opacity="0.7" stroke="white"/>"#,
                    (x1 - x0).max(0.0),
                    (y1 - y0).max(0.0),
                    hex(color)
                );
            }
            s
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_counts_every_value_once() {
        let v: Vec<f64> = (0..100).map(|i| (i as f64).sqrt()).collect();
        let (lo, w, counts) = bins(&v);
        assert_eq!(counts.iter().sum::<usize>(), 100);
        assert_eq!(counts.len(), 10);
        assert_eq!(lo, 0.0);
        // Bin b holds the i with b ≤ √i/w < b + 1, i.e. ⌈(bw)²⌉ ≤ i < ⌈((b+1)w)²⌉ (the last bin
        // also holds the maximum).
        for (b, &c) in counts.iter().enumerate().take(9) {
            let edge = |b: f64| (b * w).powi(2).ceil() as usize;
            assert_eq!(c, edge(b as f64 + 1.0) - edge(b as f64), "bin {b}");
        }
        let svg = histogram_svg(&v, "angle (deg)").unwrap();
        assert_eq!(
            svg.matches(r#"fill-opacity="0.7" stroke="white""#).count(),
            10
        );
        let stats: Vec<[f64; 7]> = (0..5).map(|k| [k as f64; 7]).collect();
        let svg = envelope_svg(&[0.0, 1.0, 2.0, 3.0, 4.0], &stats, "angle (deg)", 3).unwrap();
        assert_eq!(svg.matches("<polygon").count(), 2);
        assert!(svg.contains("median") && svg.contains("min–max"));
    }
}
