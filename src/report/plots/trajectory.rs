//! A single episode's trajectories: every body's path, its start and end, the game's zones.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::full_palette::{GREEN_800, ORANGE_800, PURPLE_600, TEAL_700};

use super::{
    Axis, Frame, Margin, TRANSFER_COLOUR, chart_in, draw_legend, drawing_error, tick_formatter,
    write_figure,
};
use crate::config::Task;
use crate::engine::Trajectory;
use crate::error::{Error, Result};
use crate::games::Zone;

/// Which side of the game a body plays, for its colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// An evader or invader.
    Runner,
    /// A pursuer or guard.
    Chaser,
}

pub struct BodyStyle {
    pub name: String,
    pub side: Side,
}

/// One episode's paths, with the arena's landmarks.
pub struct TrajectoryFigure<'a> {
    pub title: String,
    pub bodies: Vec<BodyStyle>,
    pub trajectory: &'a Trajectory,
    /// The game's zones (e.g. the territory), drawn as filled discs.
    pub zones: Vec<Zone>,
    /// The capture point of rational play, drawn as a marker.
    pub capture_point: Option<[f64; 2]>,
}

impl<'a> TrajectoryFigure<'a> {
    /// Bodies, zones and rational capture point as the task's game declares them.
    pub fn for_task(task: &Task, trajectory: &'a Trajectory, title: impl Into<String>) -> Self {
        let game = task.game.as_game();
        let bodies = game
            .bodies()
            .iter()
            .enumerate()
            .map(|(i, b)| BodyStyle {
                name: b.name.clone(),
                side: if i == game.runner() {
                    Side::Runner
                } else {
                    Side::Chaser
                },
            })
            .collect();
        Self {
            title: title.into(),
            bodies,
            trajectory,
            zones: game.zones(),
            capture_point: game.capture_point(),
        }
    }
}

const CHASER_COLOURS: [RGBColor; 4] = [RGBColor(200, 30, 30), PURPLE_600, TEAL_700, ORANGE_800];

/// The paths of every body, start (○) and end (×) marked, with equal scales on both axes.
pub fn trajectory(path: &Path, figure: &TrajectoryFigure, size: (u32, u32)) -> Result<()> {
    write_figure(path, size, (&figure.title, 20), |body| {
        let error = drawing_error(path);
        let steps = &figure.trajectory.steps;
        if steps.is_empty() {
            return Err(Error::Run(format!(
                "{}: the trajectory has no steps",
                path.display()
            )));
        }
        let outlines: Vec<(&str, Vec<(f64, f64)>)> = figure
            .zones
            .iter()
            .map(|zone| {
                let [cx, cy] = zone.centre;
                let outline = (0..96)
                    .map(|k| {
                        let a = k as f64 / 96.0 * std::f64::consts::TAU;
                        (cx + zone.radius * a.cos(), cy + zone.radius * a.sin())
                    })
                    .collect();
                (zone.name.as_str(), outline)
            })
            .collect();
        let points = steps
            .iter()
            .flatten()
            .map(|b| (f64::from(b.x), f64::from(b.y)))
            .chain(outlines.iter().flat_map(|(_, o)| o.iter().copied()))
            .chain(figure.capture_point.map(|p| (p[0], p[1])));
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for (x, y) in points {
            (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
        }

        const MARGIN: u32 = 15;
        const X_LABELS: u32 = 45;
        const Y_LABELS: u32 = 55;
        let (w, h) = body.dim_in_pixel();
        let (plot_w, plot_h) = (
            f64::from(w.saturating_sub(2 * MARGIN + Y_LABELS).max(1)),
            f64::from(h.saturating_sub(2 * MARGIN + X_LABELS).max(1)),
        );
        // Equal aspect: one data unit per the same number of pixels on both axes, centred.
        let per_pixel = ((x1 - x0) / plot_w).max((y1 - y0) / plot_h).max(1e-6) * 1.08;
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let (half_w, half_h) = (per_pixel * plot_w / 2.0, per_pixel * plot_h / 2.0);

        let ticks = tick_formatter(2.0 * half_w.min(half_h));
        let frame = Frame {
            margin: Margin::all(MARGIN),
            label_areas: (X_LABELS, Y_LABELS),
            x: Axis::described("x (m)").format(&ticks),
            y: Axis::described("y (m)").format(&ticks),
            ..Frame::default()
        };
        let mut chart = chart_in(
            body,
            &frame,
            cx - half_w..cx + half_w,
            cy - half_h..cy + half_h,
            path,
        )?;

        for (name, outline) in &outlines {
            chart
                .draw_series(std::iter::once(Polygon::new(
                    outline.clone(),
                    GREEN_800.mix(0.3).filled(),
                )))
                .map_err(&error)?
                .label(*name)
                .legend(|(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 24, y + 6)], GREEN_800.mix(0.3).filled())
                });
            let closed: Vec<(f64, f64)> = outline.iter().chain(outline.first()).copied().collect();
            chart
                .draw_series(std::iter::once(PathElement::new(
                    closed,
                    GREEN_800.stroke_width(1),
                )))
                .map_err(&error)?;
        }

        let mut chasers = 0;
        let colours: Vec<RGBColor> = figure
            .bodies
            .iter()
            .map(|style| match style.side {
                Side::Runner => TRANSFER_COLOUR,
                Side::Chaser => {
                    chasers += 1;
                    CHASER_COLOURS[(chasers - 1) % CHASER_COLOURS.len()]
                }
            })
            .collect();
        // The runner (evader, invader) is drawn last, over the chasers that close in on it.
        let mut order: Vec<usize> = (0..figure.bodies.len()).collect();
        order.sort_by_key(|&i| figure.bodies[i].side == Side::Runner);
        for i in order {
            let (style, colour) = (&figure.bodies[i], colours[i]);
            let path_points: Vec<(f64, f64)> = steps
                .iter()
                .map(|s| (f64::from(s[i].x), f64::from(s[i].y)))
                .collect();
            let line = colour.stroke_width(2);
            chart
                .draw_series(LineSeries::new(path_points.iter().copied(), line))
                .map_err(&error)?
                .label(&style.name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], line));
            let (start, end) = (path_points[0], path_points[path_points.len() - 1]);
            chart
                .draw_series([
                    Circle::new(start, 6, colour.stroke_width(2)).into_dyn(),
                    Cross::new(end, 7, colour.stroke_width(3)).into_dyn(),
                ])
                .map_err(&error)?;
        }
        // Legend entries for the markers: empty series, so only the legend shows them.
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(&error)?
            .label("start")
            .legend(|(x, y)| Circle::new((x + 12, y), 6, BLACK.stroke_width(2)));
        chart
            .draw_series(std::iter::empty::<Cross<(f64, f64), i32>>())
            .map_err(&error)?
            .label(format!(
                "end (episode {}, {} steps)",
                figure.trajectory.episode,
                steps.len() - 1
            ))
            .legend(|(x, y)| Cross::new((x + 12, y), 7, BLACK.stroke_width(3)));
        if let Some(p) = figure.capture_point {
            chart
                .draw_series(std::iter::once(TriangleMarker::new(
                    (p[0], p[1]),
                    8,
                    BLACK.filled(),
                )))
                .map_err(&error)?
                .label("capture point of rational play")
                .legend(|(x, y)| TriangleMarker::new((x + 12, y), 8, BLACK.filled()));
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight, path)
    })
}
