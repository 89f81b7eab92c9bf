//! [`scatter_plot`]: labelled points (a rate with its 95 % interval against any positive quantity),
//! side by side in panels that share the y axis, one named series of each drawn as a connected
//! curve, as SVG and PNG.

use crate::RecordError;
use crate::plot::{Figure, PALETTE, legend, write_svg_and_png};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// One point: its label, x (any value >= 0; the x axis is logarithmic, so 0 is drawn at the
/// axis's left end and labelled 0), and a rate with its 95 % interval (fractions, 0..1).
#[derive(Clone, Debug, PartialEq)]
pub struct ScatterPoint {
    pub label: String,
    pub x: f64,
    pub rate: f64,
    pub lo: f64,
    pub hi: f64,
    /// Drawn as the curve: the points with this set are joined in their order.
    pub curve: bool,
}

/// One panel: its x axis's name and its points.
#[derive(Clone, Debug)]
pub struct Panel {
    pub x: String,
    pub points: Vec<ScatterPoint>,
}

const PANEL: (u32, u32) = (820, 640);

/// Draw `panels` side by side under `title` (y: `y`, in %; x: each panel's own, logarithmic),
/// every point labelled and the `curve` points joined (named `curve` in the legend), and write the
/// figure to `svg` and `png`.
pub fn scatter_plot(
    svg: &Path,
    png: &Path,
    title: &str,
    y: &str,
    curve: &str,
    panels: &[Panel],
) -> Result<(), RecordError> {
    if panels.is_empty() || panels.iter().any(|p| p.points.is_empty()) {
        return Err(RecordError::invalid(svg, "no points to plot"));
    }
    for p in panels.iter().flat_map(|p| &p.points) {
        if ![p.x, p.rate, p.lo, p.hi].iter().all(|v| v.is_finite()) || p.x < 0.0 {
            return Err(RecordError::invalid(
                svg,
                format!("{}: x, rate or interval is not finite (or x < 0)", p.label),
            ));
        }
    }
    let size = (PANEL.0 * panels.len() as u32, PANEL.1 + 40);
    let figure = Scatter {
        title,
        y,
        curve,
        panels,
    };
    write_svg_and_png(svg, png, size, &figure)
}

/// The figure's inputs, as [`scatter_plot`] got them.
struct Scatter<'a> {
    title: &'a str,
    y: &'a str,
    curve: &'a str,
    panels: &'a [Panel],
}

/// The x axis's range: from half the smallest positive x (where zeros are drawn) to a little past
/// the largest.
fn x_range(points: &[ScatterPoint]) -> (f64, f64) {
    let pos = points.iter().map(|p| p.x).filter(|x| *x > 0.0);
    let min = pos.clone().fold(f64::INFINITY, f64::min);
    let max = pos.fold(0.0f64, f64::max);
    if !min.is_finite() {
        return (0.5, 2.0);
    }
    let floor = min / 2.0;
    (floor, (max * 1.6).max(floor * 4.0))
}

impl Figure for Scatter<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), Box<dyn std::error::Error + 'static>>
    where
        DB::ErrorType: 'static,
    {
        let (title, y, curve, panels) = (self.title, self.y, self.curve, self.panels);
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 22))?;
        let areas = root.split_evenly((1, panels.len()));
        let ymax = panels
            .iter()
            .flat_map(|p| &p.points)
            .map(|p| p.hi.max(p.rate))
            .fold(0.0f64, f64::max)
            .clamp(0.0, 1.0);
        let ymax = (ymax * 100.0 * 1.1).clamp(5.0, 105.0);
        for (area, panel) in areas.iter().zip(panels) {
            let (floor, top) = x_range(&panel.points);
            let mut chart = ChartBuilder::on(area)
                .margin(14)
                .x_label_area_size(48)
                .y_label_area_size(60)
                .build_cartesian_2d((floor..top).log_scale(), 0.0..ymax)?;
            chart
                .configure_mesh()
                .x_desc(panel.x.as_str())
                .y_desc(y)
                .x_label_formatter(&move |x: &f64| {
                    if *x <= floor * 1.0001 {
                        "0".into()
                    } else {
                        format!("{x}")
                    }
                })
                .y_label_formatter(&|y| format!("{y:.0}"))
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 16))
                .draw()?;
            let at = |p: &ScatterPoint| (p.x.max(floor), p.rate.clamp(0.0, 1.0) * 100.0);
            let line: Vec<(f64, f64)> = panel.points.iter().filter(|p| p.curve).map(at).collect();
            let (c_curve, c_point) = (PALETTE[0], PALETTE[5]);
            if !line.is_empty() {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        line,
                        c_curve.stroke_width(2),
                    )))?
                    .label(curve)
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 18, y)], c_curve.stroke_width(2))
                    });
            }
            chart.draw_series(panel.points.iter().map(|p| {
                let (x, r) = at(p);
                ErrorBar::new_vertical(
                    x,
                    p.lo.clamp(0.0, 1.0) * 100.0,
                    r,
                    p.hi.clamp(0.0, 1.0) * 100.0,
                    BLACK.mix(0.5).stroke_width(1),
                    6,
                )
            }))?;
            // Labels of points that nearly coincide are stacked upwards, one line each.
            let (lf, lt) = (floor.ln(), top.ln());
            let norm = |p: &ScatterPoint| {
                let (x, r) = at(p);
                ((x.ln() - lf) / (lt - lf), r / ymax)
            };
            let mut placed: Vec<(f64, f64)> = Vec::new();
            let lines: Vec<i32> = panel
                .points
                .iter()
                .map(|p| {
                    let (u, v) = norm(p);
                    let k = placed
                        .iter()
                        .filter(|(a, b)| (u - a).abs() < 0.06 && (v - b).abs() < 0.03)
                        .count();
                    placed.push((u, v));
                    k as i32
                })
                .collect();
            chart.draw_series(panel.points.iter().zip(&lines).map(|(p, k)| {
                let colour = if p.curve { c_curve } else { c_point };
                EmptyElement::at(at(p))
                    + Circle::new((0, 0), 4, colour.filled())
                    + Text::new(p.label.clone(), (6, -14 - 13 * k), ("sans-serif", 12))
            }))?;
            legend(&mut chart, SeriesLabelPosition::UpperLeft, 14)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(label: &str, x: f64, rate: f64, curve: bool) -> ScatterPoint {
        ScatterPoint {
            label: label.into(),
            x,
            rate,
            lo: (rate - 0.05).max(0.0),
            hi: (rate + 0.05).min(1.0),
            curve,
        }
    }

    #[test]
    fn a_scatter_is_written_as_svg_and_png_with_every_label_and_a_bad_point_is_refused() {
        let dir = std::env::temp_dir().join(format!("simrun-scatter-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (svg, png) = (dir.join("s.svg"), dir.join("s.png"));
        let panels = vec![
            Panel {
                x: "RMSE (m)".into(),
                points: vec![
                    point("ideal", 0.0, 0.04, true),
                    point("sigma 1", 40.0, 0.2, true),
                    point("learned-a", 9.8, 0.3, false),
                ],
            },
            Panel {
                x: "1 - delta3".into(),
                points: vec![
                    point("ideal", 0.0, 0.04, true),
                    point("learned-a", 0.03, 0.3, false),
                ],
            },
        ];
        scatter_plot(&svg, &png, "t", "failure rate (%)", "noise ladder", &panels).unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        for l in [
            "ideal",
            "sigma 1",
            "learned-a",
            "noise ladder",
            "RMSE (m)",
            "1 - delta3",
        ] {
            assert!(text.contains(l), "{l} missing from the SVG");
        }
        let img = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
        let r = img.read_info().unwrap();
        assert_eq!(
            (r.info().width, r.info().height),
            (2 * PANEL.0, PANEL.1 + 40)
        );
        let mut bad = panels.clone();
        bad[0].points[1].x = f64::NAN;
        let e = scatter_plot(&svg, &png, "t", "y", "c", &bad)
            .unwrap_err()
            .to_string();
        assert!(e.contains("sigma 1") && e.contains("s.svg"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
