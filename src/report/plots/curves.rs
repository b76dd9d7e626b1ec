//! Mean learning curves with their confidence bands, one panel per condition or side by side.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::full_palette::GREY_500;

use super::{
    FONT, SCRATCH_COLOUR, TRANSFER_COLOUR, drawing_error, legend, tick_formatter, write_figure,
};
use crate::error::{Error, Result};
use crate::metrics::CurveBand;

/// One line of a learning-curve panel, with its band drawn when `shaded`.
pub struct CurveSeries<'a> {
    pub label: String,
    pub band: &'a CurveBand,
    pub colour: RGBColor,
    pub shaded: bool,
}

pub struct CurvePanel<'a> {
    pub title: String,
    pub series: Vec<CurveSeries<'a>>,
}

/// Panels side by side under one title, sharing their x and y ranges.
pub fn learning_curves(
    path: &Path,
    title: &str,
    y_label: &str,
    panels: &[CurvePanel],
    size: (u32, u32),
) -> Result<()> {
    write_figure(path, size, |root| {
        let error = drawing_error(path);
        let body = root.titled(title, (FONT, 24)).map_err(&error)?;
        let bands = || panels.iter().flat_map(|p| p.series.iter().map(|s| s.band));
        let (mut y_lo, mut y_hi) = bands()
            .flat_map(|b| b.lo.iter().chain(&b.hi))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
        if !(y_lo.is_finite() && y_hi.is_finite()) {
            return Err(Error::Run(format!(
                "{}: no learning curve to draw",
                path.display()
            )));
        }
        let pad = ((y_hi - y_lo) * 0.05).max(1e-6);
        (y_lo, y_hi) = (y_lo - pad, y_hi + pad);
        let x_hi = bands()
            .filter_map(|b| b.episode.last().copied())
            .fold(1.0, f64::max);
        // The legend goes where the curves are not: below a rising curve, above a falling one.
        let rising = panels
            .first()
            .and_then(|p| p.series.first())
            .is_some_and(|s| s.band.mean.last() > s.band.mean.first());

        let y_ticks = tick_formatter(y_hi - y_lo);
        for (panel, area) in panels.iter().zip(body.split_evenly((1, panels.len()))) {
            let mut chart = ChartBuilder::on(&area)
                .caption(&panel.title, (FONT, 18))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(70)
                .build_cartesian_2d(0.0..x_hi, y_lo..y_hi)
                .map_err(&error)?;
            chart
                .configure_mesh()
                .x_desc("episode")
                .x_label_formatter(&|x| format!("{x:.0}"))
                .y_label_formatter(&y_ticks)
                .y_desc(y_label)
                .label_style((FONT, 14))
                .axis_desc_style((FONT, 15))
                .light_line_style(WHITE.mix(0.0))
                .draw()
                .map_err(&error)?;
            for series in &panel.series {
                let band = series.band;
                if series.shaded {
                    let outline: Vec<(f64, f64)> = band
                        .episode
                        .iter()
                        .zip(&band.lo)
                        .map(|(&x, &y)| (x, y))
                        .chain(
                            band.episode
                                .iter()
                                .zip(&band.hi)
                                .rev()
                                .map(|(&x, &y)| (x, y)),
                        )
                        .collect();
                    chart
                        .draw_series(std::iter::once(Polygon::new(
                            outline,
                            series.colour.mix(0.25).filled(),
                        )))
                        .map_err(&error)?;
                }
                let width = if series.shaded { 2 } else { 1 };
                let style = series.colour.stroke_width(width);
                chart
                    .draw_series(LineSeries::new(
                        band.episode.iter().copied().zip(band.mean.iter().copied()),
                        style,
                    ))
                    .map_err(&error)?
                    .label(&series.label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
            }
            legend(&mut chart)
                .position(if rising {
                    SeriesLabelPosition::LowerRight
                } else {
                    SeriesLabelPosition::UpperRight
                })
                .draw()
                .map_err(&error)?;
        }
        Ok(())
    })
}

/// The paper's pair of figures in one: with FRT on the left, without on the right, each with its
/// band, and the other condition's mean as a thin grey line for comparison.
pub fn transfer_curves(
    path: &Path,
    title: &str,
    y_label: &str,
    transfer: &CurveBand,
    scratch: &CurveBand,
    size: (u32, u32),
) -> Result<()> {
    let band = |label: &str, band, colour| CurveSeries {
        label: format!("{label}: mean, 95% CI band"),
        band,
        colour,
        shaded: true,
    };
    let other = |label: &str, band| CurveSeries {
        label: format!("{label}: mean (for comparison)"),
        band,
        colour: GREY_500,
        shaded: false,
    };
    let panels = [
        CurvePanel {
            title: "with FRT".into(),
            series: vec![
                band("with FRT", transfer, TRANSFER_COLOUR),
                other("without FRT", scratch),
            ],
        },
        CurvePanel {
            title: "without FRT (from scratch)".into(),
            series: vec![
                band("without FRT", scratch, SCRATCH_COLOUR),
                other("with FRT", transfer),
            ],
        },
    ];
    learning_curves(path, title, y_label, &panels, size)
}
