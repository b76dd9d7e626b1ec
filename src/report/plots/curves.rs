//! Mean learning curves with their confidence bands, one panel per condition or side by side.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::full_palette::GREY_500;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{
    Axis, CONTROL_COLOURS, FONT, Frame, SCRATCH_COLOUR, TRANSFER_COLOUR, chart_in, draw_legend,
    drawing_error, tick_formatter, whole, write_figure,
};
use crate::error::{Error, Result};
use crate::metrics::{self, CurveBand};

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
    /// The time-to-threshold level, drawn dashed across the panel.
    pub threshold: Option<f64>,
    /// A dashed vertical at the episode the report gives for the panel's shaded series (its
    /// Kaplan–Meier median time to threshold), labelled as the report says it, so the figure
    /// shows the table's number rather than a third one read off the mean curve.
    pub marker: Option<TimeMarker>,
}

/// A transfer figure's threshold: its level, and where each condition reaches it (FRT, scratch).
pub struct ThresholdMarks {
    pub level: f64,
    pub reached: [Option<TimeMarker>; 2],
}

pub struct TimeMarker {
    pub episode: f64,
    pub label: String,
    pub colour: RGBColor,
}

/// Panels side by side under one title, sharing their x and y ranges.
pub fn learning_curves(
    path: &Path,
    title: &str,
    y_label: &str,
    panels: &[CurvePanel],
    size: (u32, u32),
) -> Result<()> {
    write_figure(path, size, (title, 24), |body| {
        let error = drawing_error(path);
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
        for t in panels
            .iter()
            .filter_map(|p| p.threshold)
            .filter(|t| t.is_finite())
        {
            (y_lo, y_hi) = (y_lo.min(t), y_hi.max(t));
        }
        let pad = ((y_hi - y_lo) * 0.05).max(1e-6);
        // Room above the data for the legend, so that it covers no curve.
        (y_lo, y_hi) = (y_lo - pad, y_hi + 5.0 * pad);
        let x_hi = bands()
            .filter_map(|b| b.episode.last().copied())
            .fold(1.0, f64::max);

        let y_ticks = tick_formatter(y_hi - y_lo);
        for (panel, area) in panels.iter().zip(body.split_evenly((1, panels.len()))) {
            let frame = Frame {
                caption: Some((&panel.title, 18)),
                x: Axis::described("episode").format(&whole),
                y: Axis::described(y_label).format(&y_ticks),
                ..Frame::default()
            };
            let mut chart = chart_in(&area, &frame, 0.0..x_hi, y_lo..y_hi, path)?;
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
            if let Some(level) = panel.threshold.filter(|t| t.is_finite()) {
                let grey = GREY_500;
                chart
                    .draw_series(DashedLineSeries::new(
                        [(0.0, level), (x_hi, level)],
                        6,
                        4,
                        grey.stroke_width(1),
                    ))
                    .map_err(&error)?
                    .label(format!("threshold {}", crate::text::number(level)))
                    // Dashed in the legend too, as on the chart.
                    .legend(move |(x, y)| {
                        EmptyElement::at((x, y))
                            + PathElement::new(vec![(0, 0), (9, 0)], grey)
                            + PathElement::new(vec![(15, 0), (24, 0)], grey)
                    });
                if let Some(marker) = &panel.marker {
                    let (x, colour) = (marker.episode, marker.colour);
                    chart
                        .draw_series(DashedLineSeries::new(
                            [(x, y_lo), (x, level)],
                            4,
                            3,
                            colour.stroke_width(1),
                        ))
                        .map_err(&error)?;
                    // Beside the marker, on the side with room for the words.
                    let side = if x > 0.6 * x_hi {
                        HPos::Right
                    } else {
                        HPos::Left
                    };
                    let style = (FONT, 13)
                        .into_font()
                        .color(&colour)
                        .pos(Pos::new(side, VPos::Bottom));
                    let at = (x, y_lo + 0.03 * (y_hi - y_lo));
                    chart
                        .draw_series(std::iter::once(Text::new(
                            format!(" {} ", marker.label),
                            at,
                            style,
                        )))
                        .map_err(&error)?;
                }
            }
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight, path)?;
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
    threshold: Option<ThresholdMarks>,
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
    let level = threshold.as_ref().map(|t| t.level);
    let [transfer_marker, scratch_marker] = threshold.map_or([None, None], |t| t.reached);
    let panels = [
        CurvePanel {
            title: "with FRT".into(),
            series: vec![
                band("with FRT", transfer, TRANSFER_COLOUR),
                other("without FRT", scratch),
            ],
            threshold: level,
            marker: transfer_marker,
        },
        CurvePanel {
            title: "without FRT (from scratch)".into(),
            series: vec![
                band("without FRT", scratch, SCRATCH_COLOUR),
                other("with FRT", transfer),
            ],
            threshold: level,
            marker: scratch_marker,
        },
    ];
    learning_curves(path, title, y_label, &panels, size)
}

/// One panel per outcome of the game, each with every condition's rate per block and its band
/// (`metrics::outcome_rates`, in the order given; FRT and scratch in their colours, the
/// controls in others); `threshold` draws an outcome threshold's rate on its outcome's panel.
pub fn outcome_rates(
    path: &Path,
    title: &str,
    rates: &[metrics::OutcomeRates],
    threshold: Option<(crate::games::Outcome, f64)>,
    size: (u32, u32),
) -> Result<()> {
    let mut outcomes: Vec<crate::games::Outcome> = Vec::new();
    let mut conditions: Vec<&str> = Vec::new();
    for r in rates {
        if !outcomes.contains(&r.outcome) {
            outcomes.push(r.outcome);
        }
        if !conditions.contains(&r.condition.as_str()) {
            conditions.push(&r.condition);
        }
    }
    let controls: Vec<&str> = conditions
        .iter()
        .copied()
        .filter(|&c| c != "frt" && c != "scratch")
        .collect();
    let colour = |condition: &str| match condition {
        "frt" => TRANSFER_COLOUR,
        "scratch" => SCRATCH_COLOUR,
        _ => {
            let k = controls.iter().position(|&c| c == condition).unwrap_or(0);
            CONTROL_COLOURS[k % CONTROL_COLOURS.len()]
        }
    };
    let panels: Vec<CurvePanel> = outcomes
        .iter()
        .map(|&outcome| CurvePanel {
            title: format!("{} rate", outcome.name()),
            series: rates
                .iter()
                .filter(|r| r.outcome == outcome)
                .map(|r| CurveSeries {
                    label: r.condition.clone(),
                    band: &r.band,
                    colour: colour(&r.condition),
                    shaded: true,
                })
                .collect(),
            threshold: threshold
                .filter(|(o, _)| *o == outcome)
                .map(|(_, level)| level),
            marker: None,
        })
        .collect();
    learning_curves(path, title, "share of episodes", &panels, size)
}
