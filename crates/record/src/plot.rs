//! [`rate_plot`]: collision rate per map and method with 95 % interval bars, as SVG and PNG;
//! [`rate_plot_with`]: any rate per group and series, with its own title and axis names.

use crate::{RecordError, write_png_rgb};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::OnceLock;

/// One bar: a method's collision rate on a map with its 95 % interval `[lo, hi]` (fractions, 0..1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RateRow {
    pub map: String,
    pub method: String,
    pub rate: f64,
    pub lo: f64,
    pub hi: f64,
}

/// Register the embedded DejaVu Sans as plotters' `sans-serif` (no system fonts needed). Idempotent.
pub(crate) fn ensure_font() {
    static DONE: OnceLock<()> = OnceLock::new();
    DONE.get_or_init(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            let bytes = match style {
                FontStyle::Bold => dejavu::sans::bold(),
                _ => dejavu::sans::regular(),
            };
            // The embedded font is known good; a failure would only lose text, never panic.
            let _ = plotters::style::register_font("sans-serif", style, bytes);
        }
    });
}

/// One colour per method, distinguishable and colour-blind friendly (Okabe-Ito, then Tableau).
pub(crate) const PALETTE: [RGBColor; 10] = [
    RGBColor(0, 114, 178),
    RGBColor(230, 159, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(213, 94, 0),
    RGBColor(240, 228, 66),
    RGBColor(80, 80, 80),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

const SIZE: (u32, u32) = (1000, 560);

/// A plot's title and axis names.
#[derive(Clone, Copy, Debug)]
pub struct PlotText<'a> {
    pub title: &'a str,
    pub x: &'a str,
    pub y: &'a str,
}

const COLLISIONS: PlotText<'static> = PlotText {
    title: "Collision rate per map and method (95 % interval)",
    x: "map",
    y: "collision rate (%)",
};

/// Draw a grouped bar chart (x: map, one bar per method in the method's colour, 95 % interval whiskers,
/// y: collision rate in %) and write it to `svg` and `png`. Maps and methods keep their first-seen
/// order.
pub fn rate_plot(svg: &Path, png: &Path, rows: &[RateRow]) -> Result<(), RecordError> {
    rate_plot_with(svg, png, rows, &COLLISIONS)
}

/// [`rate_plot`] with another title and axis names: the rows' `map` is the group on the x axis,
/// `method` the series. Many groups widen the plot and turn their labels upright.
pub fn rate_plot_with(
    svg: &Path,
    png: &Path,
    rows: &[RateRow],
    text: &PlotText,
) -> Result<(), RecordError> {
    if rows.is_empty() {
        return Err(RecordError::invalid(svg, "no rows to plot"));
    }
    for r in rows {
        if ![r.rate, r.lo, r.hi].iter().all(|v| v.is_finite()) {
            return Err(RecordError::invalid(
                svg,
                format!("{} / {}: rate or interval is not finite", r.map, r.method),
            ));
        }
    }
    let groups = first_seen(rows.iter().map(|r| r.map.as_str())).len() as u32;
    let series = first_seen(rows.iter().map(|r| r.method.as_str())).len() as u32;
    let upright = groups > 6;
    let size = if upright {
        (SIZE.0.max(groups * series * 14 + 240), SIZE.1 + 120)
    } else {
        SIZE
    };
    let rates = Rates {
        rows,
        text,
        upright,
    };
    write_svg_and_png(svg, png, size, &rates)
}

/// A figure that draws itself on any plotters backend, so that it is written as SVG and as PNG
/// by one [`write_svg_and_png`].
pub(crate) trait Figure {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), Box<dyn std::error::Error + 'static>>
    where
        DB::ErrorType: 'static;
}

/// Draw `figure` at `size` (pixels) once to `svg` and once, on white, to `png`, with the embedded
/// font. A drawing error names the file it was drawing.
pub(crate) fn write_svg_and_png(
    svg: &Path,
    png: &Path,
    size: (u32, u32),
    figure: &impl Figure,
) -> Result<(), RecordError> {
    ensure_font();
    {
        let root = SVGBackend::new(svg, size).into_drawing_area();
        figure.draw(&root).map_err(|e| RecordError::draw(svg, e))?;
        root.present().map_err(|e| RecordError::draw(svg, e))?;
    }
    let mut buf = vec![255u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        figure.draw(&root).map_err(|e| RecordError::draw(png, e))?;
        root.present().map_err(|e| RecordError::draw(png, e))?;
    }
    write_png_rgb(png, size.0 as usize, size.1 as usize, &buf)
}

/// Draw `chart`'s series legend at `position` in the figures' one style (a white, slightly
/// see-through box with a black border, labels at `font_px`), so that every figure's legend looks
/// alike.
pub(crate) fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    font_px: u32,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", font_px))
        .draw()
}

/// The grouped bar chart's inputs, as [`rate_plot_with`] got them.
struct Rates<'a> {
    rows: &'a [RateRow],
    text: &'a PlotText<'a>,
    upright: bool,
}

fn first_seen<'a>(it: impl Iterator<Item = &'a str>) -> Vec<&'a str> {
    let mut out: Vec<&str> = Vec::new();
    for s in it {
        if !out.contains(&s) {
            out.push(s);
        }
    }
    out
}

impl Figure for Rates<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), Box<dyn std::error::Error + 'static>>
    where
        DB::ErrorType: 'static,
    {
        let (rows, text, upright) = (self.rows, self.text, self.upright);
        root.fill(&WHITE)?;
        let maps = first_seen(rows.iter().map(|r| r.map.as_str()));
        let methods = first_seen(rows.iter().map(|r| r.method.as_str()));
        let ymax = rows
            .iter()
            .map(|r| r.hi.max(r.rate))
            .fold(0.0f64, f64::max)
            .clamp(0.0, 1.0);
        let ymax = (ymax * 100.0 * 1.15).clamp(5.0, 105.0);
        let n = maps.len() as f64;
        let mut chart = ChartBuilder::on(root)
            .caption(text.title, ("sans-serif", 22))
            .margin(14)
            .x_label_area_size(if upright { 164 } else { 44 })
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..n, 0.0..ymax)?;
        let map_names = maps.clone();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(maps.len().max(1) * 2 + 1)
            .x_label_formatter(&move |x: &f64| {
                // Label only at group centres.
                let i = x.floor();
                if (x - i - 0.5).abs() < 1e-6 && i >= 0.0 && (i as usize) < map_names.len() {
                    map_names[i as usize].to_string()
                } else {
                    String::new()
                }
            })
            .x_desc(text.x)
            .y_desc(text.y)
            .y_label_formatter(&|y| format!("{y:.0}"))
            .label_style(("sans-serif", 15))
            .x_label_style(if upright {
                ("sans-serif", 14)
                    .into_font()
                    .transform(FontTransform::Rotate90)
            } else {
                ("sans-serif", 15).into_font()
            })
            .axis_desc_style(("sans-serif", 17))
            .draw()?;
        let m = methods.len() as f64;
        let group = 0.8;
        let bar = group / m;
        for (j, method) in methods.iter().enumerate() {
            let colour = PALETTE[j % PALETTE.len()];
            let bars: Vec<_> = rows
                .iter()
                .filter(|r| r.method == *method)
                .filter_map(|r| {
                    let i = maps.iter().position(|m| *m == r.map)? as f64;
                    let x0 = i + 0.5 - group / 2.0 + j as f64 * bar;
                    Some((x0, r))
                })
                .collect();
            chart
                .draw_series(bars.iter().map(|(x0, r)| {
                    Rectangle::new(
                        [
                            (x0 + bar * 0.08, 0.0),
                            (x0 + bar * 0.92, r.rate.clamp(0.0, 1.0) * 100.0),
                        ],
                        colour.filled(),
                    )
                }))?
                .label(*method)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 14, y + 6)], colour.filled())
                });
            chart.draw_series(bars.iter().map(|(x0, r)| {
                let xc = x0 + bar / 2.0;
                let lo = r.lo.clamp(0.0, 1.0) * 100.0;
                let hi = r.hi.clamp(0.0, 1.0) * 100.0;
                ErrorBar::new_vertical(
                    xc,
                    lo,
                    r.rate.clamp(0.0, 1.0) * 100.0,
                    hi,
                    BLACK.stroke_width(2),
                    8,
                )
            }))?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight, 15)?;
        Ok(())
    }
}
