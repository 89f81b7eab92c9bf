//! [`line_plot`]: named series of (x, y) points, each drawn as a line with a marker at every point,
//! on linear axes from 0, as SVG and PNG (the learning curves); [`line_plot_with_reference`]: the
//! same with one more series drawn as the reference, black and dashed (the safe-speed envelope).

use crate::RecordError;
use crate::plot::{Figure, PALETTE, legend, write_svg_and_png};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use std::path::Path;

/// One series: its legend label and its points, in drawing order.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

/// A line chart: its title, its axes' names, the least extent of each axis (the axes reach at
/// least this far from 0, further when a point lies beyond), and its series.
#[derive(Clone, Debug)]
pub struct LineChart {
    pub title: String,
    pub x: String,
    pub y: String,
    pub min_extent: (f64, f64),
    pub series: Vec<Series>,
}

const SIZE: (u32, u32) = (900, 560);

/// Draw `chart` and write it to `svg` and `png`. Series are coloured in order from the figures'
/// palette; a point that is not finite, or below 0, is an error naming `svg`.
pub fn line_plot(svg: &Path, png: &Path, chart: &LineChart) -> Result<(), RecordError> {
    check(svg, chart.series.iter())?;
    write_svg_and_png(svg, png, SIZE, chart)
}

/// [`line_plot`] with `reference` drawn first, in black, dashed, with square markers, and named
/// first in the legend; the chart's series are coloured from the palette as in [`line_plot`].
pub fn line_plot_with_reference(
    svg: &Path,
    png: &Path,
    chart: &LineChart,
    reference: &Series,
) -> Result<(), RecordError> {
    check(svg, chart.series.iter().chain([reference]))?;
    write_svg_and_png(svg, png, SIZE, &WithReference { chart, reference })
}

/// Points to plot, all finite and >= 0.
fn check<'a>(
    svg: &Path,
    series: impl Iterator<Item = &'a Series> + Clone,
) -> Result<(), RecordError> {
    if series.clone().all(|s| s.points.is_empty()) {
        return Err(RecordError::invalid(svg, "no points to plot"));
    }
    for s in series {
        if let Some((x, y)) = s
            .points
            .iter()
            .find(|(x, y)| !x.is_finite() || !y.is_finite() || *x < 0.0 || *y < 0.0)
        {
            return Err(RecordError::invalid(
                svg,
                format!("{}: point ({x}, {y}) is not finite or is below 0", s.label),
            ));
        }
    }
    Ok(())
}

/// A line chart with a reference series.
struct WithReference<'a> {
    chart: &'a LineChart,
    reference: &'a Series,
}

/// The axes' extents: the least extent or, past it, the largest coordinate and a 5 % margin.
#[cfg(test)]
fn extents(chart: &LineChart) -> (f64, f64) {
    extents_of(chart, None)
}

fn extents_of(chart: &LineChart, reference: Option<&Series>) -> (f64, f64) {
    let pts = || chart.series.iter().chain(reference).flat_map(|s| &s.points);
    let xmax = pts().map(|p| p.0).fold(chart.min_extent.0, f64::max);
    let ymax = pts().map(|p| p.1 * 1.05).fold(chart.min_extent.1, f64::max);
    (xmax.max(1.0), ymax.max(1e-9))
}

impl Figure for LineChart {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), Box<dyn std::error::Error + 'static>>
    where
        DB::ErrorType: 'static,
    {
        draw_lines(self, None, root)
    }
}

impl Figure for WithReference<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), Box<dyn std::error::Error + 'static>>
    where
        DB::ErrorType: 'static,
    {
        draw_lines(self.chart, Some(self.reference), root)
    }
}

fn draw_lines<DB: DrawingBackend>(
    this: &LineChart,
    reference: Option<&Series>,
    root: &DrawingArea<DB, Shift>,
) -> Result<(), Box<dyn std::error::Error + 'static>>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(&this.title, ("sans-serif", 22))?;
    let (xmax, ymax) = extents_of(this, reference);
    let mut chart = ChartBuilder::on(&root)
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..xmax, 0.0..ymax)?;
    chart
        .configure_mesh()
        .x_desc(this.x.as_str())
        .y_desc(this.y.as_str())
        .x_label_formatter(&|x| format!("{x}"))
        .y_label_formatter(&|y| format!("{y}"))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()?;
    if let Some(r) = reference {
        let style = BLACK.stroke_width(2);
        chart
            .draw_series(std::iter::once(DashedPathElement::new(
                r.points.clone(),
                8,
                5,
                style,
            )))?
            .label(r.label.as_str())
            .legend(move |(x, y)| DashedPathElement::new([(x, y), (x + 18, y)], 5, 3, style));
        chart.draw_series(r.points.iter().map(|&(x, y)| {
            EmptyElement::at((x, y)) + Rectangle::new([(-4, -4), (4, 4)], BLACK.filled())
        }))?;
    }
    for (i, s) in this.series.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        chart
            .draw_series(std::iter::once(PathElement::new(
                s.points.clone(),
                colour.stroke_width(2),
            )))?
            .label(s.label.as_str())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(2)));
        chart.draw_series(s.points.iter().map(|p| Circle::new(*p, 4, colour.filled())))?;
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight, 15)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chart(points: Vec<(f64, f64)>) -> LineChart {
        LineChart {
            title: "t".into(),
            x: "epoch".into(),
            y: "RMSE".into(),
            min_extent: (24.0, 16.0),
            series: vec![Series {
                label: "ours".into(),
                points,
            }],
        }
    }

    /// The axes reach the least extent, and past it the data with a margin.
    #[test]
    fn the_axes_reach_the_least_extent_or_the_data() {
        assert_eq!(extents(&chart(vec![(2.0, 10.0)])), (24.0, 16.0));
        let (x, y) = extents(&chart(vec![(30.0, 20.0)]));
        assert_eq!(x, 30.0);
        assert!((y - 21.0).abs() < 1e-9);
    }

    /// A chart is written as SVG and PNG; a NaN point is an error naming the file.
    #[test]
    fn a_chart_is_written_and_a_nan_point_is_refused() {
        let dir = std::env::temp_dir().join(format!("simrun-lines-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (svg, png) = (dir.join("c.svg"), dir.join("c.png"));
        line_plot(&svg, &png, &chart(vec![(1.0, 12.0), (2.0, 11.0)])).unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.contains("<svg") && text.contains("ours"), "{text}");
        assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
        let e = line_plot(&svg, &png, &chart(vec![(1.0, f64::NAN)])).unwrap_err();
        assert!(e.to_string().contains("c.svg"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
