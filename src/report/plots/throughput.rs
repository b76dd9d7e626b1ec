//! `facl bench`'s figure: agent-steps per second against trials, per task and engine path.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::full_palette::{PURPLE_600, TEAL_700};

use super::{
    Axis, Frame, SCRATCH_COLOUR, TRANSFER_COLOUR, chart_in, draw_legend, drawing_error, whole,
    write_figure,
};
use crate::error::Result;

/// One engine path's throughput over trial counts, for `throughput`.
pub struct ThroughputSeries {
    pub label: String,
    /// (trials, agent-steps per second, slowest, fastest)
    pub points: Vec<(f64, f64, f64, f64)>,
}

/// Agent-steps per second against trials, both axes logarithmic, one line per path with the
/// spread of its repetitions as error bars; one panel per task.
pub fn throughput(
    path: &Path,
    title: &str,
    panels: &[(String, Vec<ThroughputSeries>)],
    size: (u32, u32),
) -> Result<()> {
    write_figure(path, size, (title, 24), |body| {
        let colours = [
            TRANSFER_COLOUR,
            SCRATCH_COLOUR,
            RGBColor(200, 30, 30),
            PURPLE_600,
            TEAL_700,
        ];
        let error = drawing_error(path);
        let si = |y: &f64| crate::text::si(*y, 0);
        for ((task, series), area) in panels
            .iter()
            .zip(body.split_evenly((1, panels.len().max(1))))
        {
            let all = || series.iter().flat_map(|s| s.points.iter());
            let x_hi = all().map(|p| p.0).fold(1.0, f64::max) * 2.0;
            let y_lo = all().map(|p| p.2).fold(f64::INFINITY, f64::min).max(1.0) / 2.0;
            let y_top = all().map(|p| p.3).fold(1.0, f64::max) * 2.0;
            if !y_lo.is_finite() {
                continue;
            }
            // Room above the data for the legend (a row of about 5% of the height per line),
            // so that it covers no line: on the log axis the top is raised by that share.
            let legend_share = (0.055 * series.len() as f64).min(0.5);
            let y_hi = y_lo * (y_top / y_lo).powf(1.0 / (1.0 - legend_share));
            let frame = Frame {
                caption: Some((task, 16)),
                x: Axis::described("trials").labels(8).format(&whole),
                y: Axis::described("agent-steps per second")
                    .labels(6)
                    .format(&si),
                ..Frame::default()
            };
            let mut chart = chart_in(
                &area,
                &frame,
                (0.5..x_hi).log_scale(),
                (y_lo..y_hi).log_scale(),
                path,
            )?;
            for (s, colour) in series.iter().zip(colours.iter().cycle()) {
                let style = colour.stroke_width(2);
                chart
                    .draw_series(LineSeries::new(s.points.iter().map(|p| (p.0, p.1)), style))
                    .map_err(&error)?
                    .label(&s.label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
                chart
                    .draw_series(
                        s.points.iter().map(|p| {
                            ErrorBar::new_vertical(p.0, p.2, p.1, p.3, colour.filled(), 6)
                        }),
                    )
                    .map_err(&error)?;
            }
            draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, path)?;
        }
        Ok(())
    })
}
