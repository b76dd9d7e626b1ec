//! PNG figures: mean learning curves with confidence bands (the paper's Figs. 7/8 and 13/14) and
//! game trajectories of single episodes (Figs. 5, 6, 9–12, 15, 16).
//!
//! Text is drawn with the DejaVu Sans font compiled into the binary (`assets/fonts/`) through
//! plotters' `ab_glyph` backend, so figures render identically on machines without system fonts.

use std::path::Path;
use std::sync::Once;

use plotters::chart::SeriesLabelStyle;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::full_palette::{GREEN_800, GREY_500, ORANGE_800, PURPLE_600, TEAL_700};

use crate::config::Task;
use crate::engine::Trajectory;
use crate::error::{Error, Result};
use crate::games::Zone;
use crate::metrics::{self, CurveBand};

const FONT: &str = "sans-serif";
static REGISTER_FONT: Once = Once::new();

/// Registers the embedded font under plotters' default family name, once per process.
fn register_font() {
    REGISTER_FONT.call_once(|| {
        // The font is a file of this repository; failing to parse it is a build defect.
        plotters::style::register_font(
            FONT,
            FontStyle::Normal,
            include_bytes!("../../assets/fonts/DejaVuSans.ttf"),
        )
        .unwrap_or_else(|_| panic!("assets/fonts/DejaVuSans.ttf is not a valid font"));
    });
}

/// Turns a plotters error into a run error naming the file being drawn.
fn drawing_error<E: std::error::Error + Send + Sync>(
    path: &Path,
) -> impl Fn(DrawingAreaErrorKind<E>) -> Error + '_ {
    move |e| Error::Run(format!("{}: cannot draw the figure: {e}", path.display()))
}

/// Tick labels with as many decimals as an axis spanning `span` needs (none from 10 up).
fn tick_formatter(span: f64) -> impl Fn(&f64) -> String {
    let decimals = (1.0 - span.abs().max(1e-9).log10().floor()).clamp(0.0, 4.0) as usize;
    move |v| format!("{v:.decimals$}")
}

/// The legend box every figure uses; the caller places and draws it.
fn legend<'a, 'b, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &'b mut ChartContext<'a, DB, CT>,
) -> SeriesLabelStyle<'a, 'b, DB, CT> {
    let mut labels = chart.configure_series_labels();
    labels
        .label_font((FONT, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK);
    labels
}

/// Draws a white figure of `size` pixels with `draw` into memory and writes it to `path` as a
/// PNG through `output::write_atomic`, so a killed run leaves each figure complete or absent.
fn write_figure(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<()>,
) -> Result<()> {
    register_font();
    let (width, height) = size;
    let mut pixels = vec![0u8; 3 * width as usize * height as usize];
    {
        let error = drawing_error(path);
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        root.fill(&WHITE).map_err(&error)?;
        draw(&root)?;
        root.present().map_err(&error)?;
    }
    crate::output::write_atomic(path, |out| {
        let mut encoder = png::Encoder::new(out, width, height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(std::io::Error::other)?;
        writer
            .write_image_data(&pixels)
            .map_err(std::io::Error::other)?;
        writer.finish().map_err(std::io::Error::other)
    })
}

/// The blue of the transfer condition and the orange of the scratch condition.
pub const TRANSFER_COLOUR: RGBColor = RGBColor(31, 96, 180);
pub const SCRATCH_COLOUR: RGBColor = ORANGE_800;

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
    write_figure(path, size, |root| {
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

        let body = root.titled(&figure.title, (FONT, 20)).map_err(&error)?;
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
        let mut chart = ChartBuilder::on(&body)
            .margin(MARGIN)
            .x_label_area_size(X_LABELS)
            .y_label_area_size(Y_LABELS)
            .build_cartesian_2d(cx - half_w..cx + half_w, cy - half_h..cy + half_h)
            .map_err(&error)?;
        chart
            .configure_mesh()
            .x_desc("x")
            .y_desc("y")
            .x_label_formatter(&ticks)
            .y_label_formatter(&ticks)
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 15))
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(&error)?;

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
        for (i, style) in figure.bodies.iter().enumerate() {
            let colour = match style.side {
                Side::Runner => TRANSFER_COLOUR,
                Side::Chaser => {
                    chasers += 1;
                    CHASER_COLOURS[(chasers - 1) % CHASER_COLOURS.len()]
                }
            };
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
        legend(&mut chart)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(&error)?;
        Ok(())
    })
}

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
        let body = root.titled(title, (FONT, 24)).map_err(&error)?;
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
            let y_hi = all().map(|p| p.3).fold(1.0, f64::max) * 2.0;
            if !y_lo.is_finite() {
                continue;
            }
            let mut chart = ChartBuilder::on(&area)
                .caption(task, (FONT, 18))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(70)
                .build_cartesian_2d((0.5..x_hi).log_scale(), (y_lo..y_hi).log_scale())
                .map_err(&error)?;
            chart
                .configure_mesh()
                .x_desc("trials")
                .y_desc("agent-steps per second")
                .x_label_formatter(&|x| format!("{x:.0}"))
                .y_label_formatter(&|y| format!("{y:.0e}"))
                .label_style((FONT, 14))
                .axis_desc_style((FONT, 15))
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
                .position(SeriesLabelPosition::LowerRight)
                .draw()
                .map_err(&error)?;
        }
        Ok(())
    })
}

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
    pub y_label: String,
    pub series: Vec<IntervalSeries>,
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
        |root| {
            let error = drawing_error(path);
            let body = root.titled(title, (FONT, 22)).map_err(&error)?;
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
                let mut chart = ChartBuilder::on(&area)
                    .margin(12)
                    .x_label_area_size(45)
                    .y_label_area_size(70)
                    .build_cartesian_2d(x_lo - x_pad..x_hi + x_pad, y_lo - y_pad..y_hi + y_pad)
                    .map_err(&error)?;
                let x_format = tick_formatter(x_hi - x_lo);
                let x_labels = |x: &f64| match x_ticks {
                    Some(ticks) if (x - x.round()).abs() < 1e-9 && *x >= 0.0 => {
                        ticks.get(x.round() as usize).cloned().unwrap_or_default()
                    }
                    Some(_) => String::new(),
                    None => x_format(x),
                };
                chart
                    .configure_mesh()
                    .x_desc(x_label)
                    .y_desc(&panel.y_label)
                    .x_labels(x_ticks.map_or(10, |t| t.len()))
                    .x_label_formatter(&x_labels)
                    .y_label_formatter(&tick_formatter(y_hi - y_lo + 2.0 * y_pad))
                    .label_style((FONT, 14))
                    .axis_desc_style((FONT, 15))
                    .light_line_style(WHITE.mix(0.0))
                    .draw()
                    .map_err(&error)?;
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
                    if let Some((x, e)) =
                        marked.and_then(|m| points.iter().find(|(x, _)| *x == m + offset))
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
                if panel.series.iter().any(|s| !s.label.is_empty()) {
                    legend(&mut chart)
                        .position(SeriesLabelPosition::UpperRight)
                        .draw()
                        .map_err(&error)?;
                }
            }
            Ok(())
        },
    )
}

/// A grid of cells coloured by value (light for low, dark for high), each labelled with its
/// value; `values[row][column]`, rows along y. Missing values are left grey.
pub fn heatmap(
    path: &Path,
    title: &str,
    x: (&str, &[String]),
    y: (&str, &[String]),
    values: &[Vec<Option<f64>>],
) -> Result<()> {
    let (x_label, x_ticks) = x;
    let (y_label, y_ticks) = y;
    register_font();
    // A small grid must not clip its title: the figure is at least as wide as the title.
    let title_width = (FONT, 20).into_font().box_size(title).map_or(0, |(w, _)| w);
    let size = (
        (160 + 90 * x_ticks.len() as u32)
            .max(500)
            .max(title_width + 40),
        (140 + 60 * y_ticks.len() as u32).max(400),
    );
    write_figure(path, size, |root| {
        let error = drawing_error(path);
        let body = root.titled(title, (FONT, 20)).map_err(&error)?;
        let (lo, hi) = values
            .iter()
            .flatten()
            .flatten()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
        let (nx, ny) = (x_ticks.len() as f64, y_ticks.len() as f64);
        let mut chart = ChartBuilder::on(&body)
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(-0.5..nx - 0.5, -0.5..ny - 0.5)
            .map_err(&error)?;
        let label = |ticks: &[String]| {
            let ticks = ticks.to_vec();
            move |v: &f64| {
                if (v - v.round()).abs() < 1e-9 && *v >= 0.0 {
                    ticks.get(v.round() as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            }
        };
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_labels(x_ticks.len())
            .y_labels(y_ticks.len())
            .x_label_formatter(&label(x_ticks))
            .y_label_formatter(&label(y_ticks))
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 15))
            .draw()
            .map_err(&error)?;
        let span = (hi - lo).max(1e-12);
        let shade = |v: f64| {
            let t = ((v - lo) / span).clamp(0.0, 1.0);
            let mix =
                |a: u8, b: u8| (f64::from(a) + t * (f64::from(b) - f64::from(a))).round() as u8;
            RGBColor(mix(235, 8), mix(244, 48), mix(252, 107))
        };
        let decimals = tick_formatter(span);
        for (r, row) in values.iter().enumerate() {
            for (c, value) in row.iter().enumerate() {
                let (x, y) = (c as f64, r as f64);
                let fill = value.map_or(GREY_500, shade);
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)],
                        fill.filled(),
                    )))
                    .map_err(&error)?;
                if let Some(v) = value {
                    let dark = (v - lo) / span > 0.5;
                    let text = decimals(v);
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
