//! A sweep's figures: each metric against a swept parameter, and heat maps over two.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::full_palette::GREY_500;

use super::{
    Axis, FONT, Frame, Margin, chart_in, colour_bar, draw_legend, drawing_error, position_names,
    register_font, tick_formatter, write_figure,
};
use crate::error::Result;
use crate::metrics::{self};

/// One line of an [`IntervalPanel`]: a metric's mean and interval at each parameter value.
pub struct IntervalSeries {
    /// The legend entry; empty for a panel's only line.
    pub label: String,
    pub colour: RGBColor,
    /// (parameter value, estimate), in parameter order.
    pub points: Vec<(f64, metrics::Estimate)>,
}

/// One panel of [`metric_vs_parameter`]: one line per series (e.g. per condition).
pub struct IntervalPanel {
    pub title: String,
    pub y_label: String,
    pub series: Vec<IntervalSeries>,
    /// The panel of the metric the best point is chosen by: it alone rings that point.
    pub rings_best: bool,
    /// A level drawn dashed across the panel: no effect (0 for a difference, 1 for a ratio).
    pub reference: Option<f64>,
}

/// Panels in a grid of `columns`, each a metric against one swept parameter: per series the
/// means joined by a line, each with its interval as a vertical bar (series side by side, a
/// little apart, so their bars do not hide each other). `x_ticks` names the positions 0, 1, … of
/// a parameter that is not a number; `marked` is the x of the chosen point, drawn as a ring.
pub fn metric_vs_parameter(
    path: &Path,
    title: &str,
    x_label: &str,
    x_ticks: Option<&[String]>,
    panels: &[IntervalPanel],
    marked: Option<f64>,
    columns: usize,
) -> Result<()> {
    let columns = columns.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(columns).max(1);
    write_figure(
        path,
        (560 * columns as u32, 420 * rows as u32 + 40),
        (title, 22),
        |body| {
            let error = drawing_error(path);
            for (panel, area) in panels.iter().zip(body.split_evenly((rows, columns))) {
                let all = || panel.series.iter().flat_map(|s| &s.points);
                let (x_lo, x_hi) = all()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (x, _)| {
                        (lo.min(*x), hi.max(*x))
                    });
                let (y_lo, y_hi) = all()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, e)| {
                        (lo.min(e.lo), hi.max(e.hi))
                    });
                // The reference level is always in view: where the intervals stand from it.
                let (y_lo, y_hi) = match panel.reference {
                    Some(r) if y_lo.is_finite() => (y_lo.min(r), y_hi.max(r)),
                    _ => (y_lo, y_hi),
                };
                if !(x_lo.is_finite() && y_lo.is_finite() && y_hi.is_finite()) {
                    continue;
                }
                let x_pad = ((x_hi - x_lo) * 0.05)
                    .max(0.5 * f64::from(x_ticks.is_some() as u8))
                    .max(1e-6);
                // A metric equal at every point (e.g. a rate of 1) still gets a readable axis around it.
                let y_pad = if y_hi - y_lo > 1e-9 {
                    (y_hi - y_lo) * 0.08
                } else {
                    (y_hi.abs() * 0.05).max(0.05)
                };
                // A legend gets room above the data, so that it covers no point.
                let labelled = panel.series.iter().any(|s| !s.label.is_empty());
                let legend_room = if labelled {
                    0.12 * (y_hi - y_lo + 2.0 * y_pad) * panel.series.len() as f64
                } else {
                    0.0
                };
                let x_format = tick_formatter(x_hi - x_lo);
                let named = x_ticks.map(position_names);
                let x_labels = |x: &f64| match &named {
                    Some(names) => names(x),
                    None => x_format(x),
                };
                let y_format = tick_formatter(y_hi - y_lo + 2.0 * y_pad);
                let frame = Frame {
                    caption: Some((&panel.title, 16)),
                    x: Axis::described(x_label)
                        .labels(x_ticks.map_or(10, |t| t.len()))
                        .format(&x_labels),
                    y: Axis::described(&panel.y_label).format(&y_format),
                    ..Frame::default()
                };
                let mut chart = chart_in(
                    &area,
                    &frame,
                    x_lo - x_pad..x_hi + x_pad,
                    y_lo - y_pad..y_hi + y_pad + legend_room,
                    path,
                )?;
                if let Some(r) = panel.reference {
                    let dashes = DashedLineSeries::new(
                        [(x_lo - x_pad, r), (x_hi + x_pad, r)],
                        6,
                        4,
                        GREY_500.stroke_width(1),
                    );
                    chart.draw_series(dashes).map_err(&error)?;
                }
                let span = (x_hi - x_lo).max(if x_ticks.is_some() { 1.0 } else { 1e-9 });
                let cap = span * 0.01;
                let count = panel.series.len();
                for (i, series) in panel.series.iter().enumerate() {
                    let offset = span * 0.012 * (i as f64 - (count as f64 - 1.0) / 2.0);
                    let points: Vec<(f64, metrics::Estimate)> = series
                        .points
                        .iter()
                        .map(|(x, e)| (x + offset, *e))
                        .collect();
                    let line = series.colour.stroke_width(2);
                    let drawn = chart
                        .draw_series(LineSeries::new(
                            points.iter().map(|(x, e)| (*x, e.mean)),
                            line,
                        ))
                        .map_err(&error)?;
                    if !series.label.is_empty() {
                        let colour = series.colour;
                        drawn.label(&series.label).legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
                        });
                    }
                    for (x, e) in &points {
                        let bar = [
                            vec![(*x, e.lo), (*x, e.hi)],
                            vec![(x - cap, e.lo), (x + cap, e.lo)],
                            vec![(x - cap, e.hi), (x + cap, e.hi)],
                        ];
                        chart
                            .draw_series(bar.into_iter().map(|p| PathElement::new(p, line)))
                            .map_err(&error)?;
                    }
                    chart
                        .draw_series(
                            points
                                .iter()
                                .map(|(x, e)| Circle::new((*x, e.mean), 3, series.colour.filled())),
                        )
                        .map_err(&error)?;
                    if let Some((x, e)) = marked
                        .filter(|_| panel.rings_best)
                        .and_then(|m| points.iter().find(|(x, _)| *x == m + offset))
                    {
                        chart
                            .draw_series(std::iter::once(Circle::new(
                                (*x, e.mean),
                                8,
                                BLACK.stroke_width(2),
                            )))
                            .map_err(&error)?;
                    }
                }
                if labelled {
                    draw_legend(&mut chart, SeriesLabelPosition::UpperRight, path)?;
                }
            }
            Ok(())
        },
    )
}

/// One cell of a [`heatmap`].
#[derive(Clone, Copy, Debug, Default)]
pub struct HeatCell {
    pub value: Option<f64>,
    /// The value leaves out trials that never got there (a time to threshold some trials never
    /// reached): drawn with an asterisk, as a bound rather than a mean of every trial.
    pub censored: bool,
}

/// A grid of cells coloured by value (light for low, dark for high), each labelled with its
/// value, with a colour bar in `unit` beside it; `cells[row][column]`, rows along y. Missing
/// values are grey and say so; `marked` (row, column) is framed: the best point.
pub fn heatmap(
    path: &Path,
    title: &str,
    x: (&str, &[String]),
    y: (&str, &[String]),
    cells: &[Vec<HeatCell>],
    unit: &str,
    marked: Option<(usize, usize)>,
) -> Result<()> {
    const BAR_WIDTH: u32 = 120;
    let (x_label, x_ticks) = x;
    let (y_label, y_ticks) = y;
    register_font();
    // A small grid must not clip its title: the figure is at least as wide as the title.
    let title_width = title
        .lines()
        .map(|line| (FONT, 20).into_font().box_size(line).map_or(0, |(w, _)| w))
        .max()
        .unwrap_or(0);
    let size = (
        (160 + BAR_WIDTH + 90 * x_ticks.len() as u32)
            .max(500)
            .max(title_width + 40),
        (140 + 60 * y_ticks.len() as u32).max(400),
    );
    write_figure(path, size, (title, 20), |body| {
        let error = drawing_error(path);
        let (body, bar) = body.split_horizontally(body.dim_in_pixel().0 - BAR_WIDTH);
        let (lo, hi) = cells
            .iter()
            .flatten()
            .filter_map(|c| c.value)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
        let (nx, ny) = (x_ticks.len() as f64, y_ticks.len() as f64);
        let (x_names, y_names) = (position_names(x_ticks), position_names(y_ticks));
        let frame = Frame {
            margin: Margin::all(15),
            label_areas: (45, 80),
            x: Axis::described(x_label)
                .labels(x_ticks.len())
                .format(&x_names),
            y: Axis::described(y_label)
                .labels(y_ticks.len())
                .format(&y_names),
            grid: false,
            ..Frame::default()
        };
        let mut chart = chart_in(&body, &frame, -0.5..nx - 0.5, -0.5..ny - 0.5, path)?;
        let span = (hi - lo).max(1e-12);
        let shade = |v: f64| {
            let t = ((v - lo) / span).clamp(0.0, 1.0);
            let mix =
                |a: u8, b: u8| (f64::from(a) + t * (f64::from(b) - f64::from(a))).round() as u8;
            RGBColor(mix(235, 8), mix(244, 48), mix(252, 107))
        };
        let decimals = tick_formatter(span);
        if lo.is_finite() {
            // The colour bar: what a shade means, in the metric's unit.
            let (bar_lo, bar_hi) = if hi > lo {
                (lo, hi)
            } else {
                (lo - 0.5, lo + 0.5)
            };
            let bar_format = tick_formatter(bar_hi - bar_lo);
            let frame = Frame {
                margin: Margin {
                    top: 15,
                    bottom: 60,
                    left: 0,
                    right: 10,
                },
                label_areas: (0, 70),
                y: Axis::described(unit).labels(6).format(&bar_format),
                font_sizes: (13, 14),
                ..Frame::default()
            };
            colour_bar(&bar, &frame, (bar_lo, bar_hi), 100, shade, path)?;
        }
        for (r, row) in cells.iter().enumerate() {
            for (c, cell) in row.iter().enumerate() {
                let value = &cell.value;
                let (x, y) = (c as f64, r as f64);
                let fill = value.map_or(GREY_500, shade);
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)],
                        fill.filled(),
                    )))
                    .map_err(&error)?;
                if marked == Some((r, c)) {
                    let frame = [(x - 0.46, y - 0.46), (x + 0.46, y + 0.46)];
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            frame,
                            BLACK.stroke_width(3),
                        )))
                        .map_err(&error)?;
                }
                if value.is_none() {
                    chart
                        .draw_series(std::iter::once(Text::new(
                            "no value",
                            (x, y),
                            TextStyle::from((FONT, 14).into_font()).color(&WHITE).pos(
                                plotters::style::text_anchor::Pos::new(
                                    plotters::style::text_anchor::HPos::Center,
                                    plotters::style::text_anchor::VPos::Center,
                                ),
                            ),
                        )))
                        .map_err(&error)?;
                }
                if let Some(v) = value {
                    let dark = (v - lo) / span > 0.5;
                    let text = format!("{}{}", decimals(v), if cell.censored { "*" } else { "" });
                    let style = TextStyle::from((FONT, 14).into_font())
                        .color(if dark { &WHITE } else { &BLACK })
                        .pos(plotters::style::text_anchor::Pos::new(
                            plotters::style::text_anchor::HPos::Center,
                            plotters::style::text_anchor::VPos::Center,
                        ));
                    chart
                        .draw_series(std::iter::once(Text::new(text, (x, y), style)))
                        .map_err(&error)?;
                }
            }
        }
        Ok(())
    })
}
