//! `facl bench`'s figure: agent-steps per second against trials, per task and engine path.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::full_palette::{PURPLE_600, TEAL_700};

use super::{FONT, SCRATCH_COLOUR, TRANSFER_COLOUR, drawing_error, legend, titled, write_figure};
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
    write_figure(path, size, |root| {
        let error = drawing_error(path);
        let body = titled(root, title, 24, path)?;
        let colours = [
            TRANSFER_COLOUR,
            SCRATCH_COLOUR,
            RGBColor(200, 30, 30),
            PURPLE_600,
            TEAL_700,
        ];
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
            let mut chart = ChartBuilder::on(&area)
                .caption(task, (FONT, 16))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(70)
                .build_cartesian_2d((0.5..x_hi).log_scale(), (y_lo..y_hi).log_scale())
                .map_err(&error)?;
            chart
                .configure_mesh()
                .x_desc("trials")
                .y_desc("agent-steps per second")
                .x_labels(8)
                .y_labels(6)
                .x_label_formatter(&|x| format!("{x:.0}"))
                .y_label_formatter(&|y| crate::text::si(*y, 0))
                .label_style((FONT, 14))
                .axis_desc_style((FONT, 15))
                // A log axis's minor lines, packed near each decade, read as grey bands.
                .light_line_style(WHITE.mix(0.0))
                .draw()
                .map_err(&error)?;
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
            legend(&mut chart)
                .position(SeriesLabelPosition::UpperLeft)
                .draw()
                .map_err(&error)?;
        }
        Ok(())
    })
}
