//! PNG figures, one file per family: mean learning curves with confidence bands (`curves`: the
//! paper's Figs. 7/8 and 13/14), game trajectories of single episodes (`trajectory`: Figs. 5, 6,
//! 9–12, 15, 16), the benchmark's throughput (`throughput`), a sweep's panels and heat maps
//! (`sweep`) and learned controllers' control surfaces (`surface`). This file holds what they
//! share, so that each figure is its own data and styling: the font, the figure writer (canvas,
//! title, PNG), the chart frame (caption, margins, axes, grid), ticks, the legend and the
//! conditions' colours.
//!
//! Text is drawn with the DejaVu Sans font compiled into the binary (`assets/fonts/`) through
//! plotters' `ab_glyph` backend, so figures render identically on machines without system fonts.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::coord::cartesian::Cartesian2d;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::full_palette::{
    BROWN_500, GREEN_700, ORANGE_800, PINK_500, PURPLE_500, RED_700, TEAL_700,
};

use crate::error::{Error, Result};

mod curves;
mod surface;
mod sweep;
mod throughput;
mod trajectory;

pub use curves::{
    CurvePanel, CurveSeries, ThresholdMarks, TimeMarker, learning_curves, outcome_rates,
    transfer_curves,
};
pub use surface::{SurfacePanel, surfaces};
pub use sweep::{HeatCell, IntervalPanel, IntervalSeries, heatmap, metric_vs_parameter};
pub use throughput::{ThroughputSeries, throughput};
pub use trajectory::{BodyStyle, Side, TrajectoryFigure, trajectory};

const FONT: &str = "sans-serif";
static REGISTER_FONT: Once = Once::new();

/// Registers the embedded font under plotters' default family name, once per process.
fn register_font() {
    REGISTER_FONT.call_once(|| {
        // The font is a file of this repository; failing to parse it is a build defect.
        plotters::style::register_font(
            FONT,
            FontStyle::Normal,
            include_bytes!("../../../assets/fonts/DejaVuSans.ttf"),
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

/// The area a figure draws in, a panel or the whole figure below its title.
type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// A chart drawn on `DB` over `X` × `Y`.
type Chart<'a, DB, X, Y> = ChartContext<'a, DB, Cartesian2d<X, Y>>;

/// Draws a white figure of `size` pixels under `title` (lines split at `\n`, the first in the
/// font size given, the rest smaller) with `draw`, which gets the area below the title, and
/// writes it to `path` as a PNG through `output::write_atomic`, so a killed run leaves each
/// figure complete or absent.
fn write_figure(
    path: &Path,
    size: (u32, u32),
    (title, title_size): (&str, u32),
    draw: impl FnOnce(&Area<'_>) -> Result<()>,
) -> Result<()> {
    register_font();
    let (width, height) = size;
    let mut pixels = vec![0u8; 3 * width as usize * height as usize];
    {
        let error = drawing_error(path);
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        root.fill(&WHITE).map_err(&error)?;
        let mut lines = title.lines();
        let mut body = root
            .titled(lines.next().unwrap_or(""), (FONT, title_size))
            .map_err(&error)?;
        for line in lines {
            body = body
                .titled(line, (FONT, title_size * 3 / 4))
                .map_err(&error)?;
        }
        draw(&body)?;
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

/// Pixels around a chart's frame in its area.
#[derive(Clone, Copy, Debug)]
struct Margin {
    top: u32,
    bottom: u32,
    left: u32,
    right: u32,
}

impl Margin {
    const fn all(pixels: u32) -> Self {
        Self {
            top: pixels,
            bottom: pixels,
            left: pixels,
            right: pixels,
        }
    }
}

/// One axis of a [`Frame`]: its description, how many tick labels and how they read.
#[derive(Clone, Copy, Default)]
struct Axis<'a> {
    desc: Option<&'a str>,
    /// Tick labels wanted (plotters' default when `None`).
    labels: Option<usize>,
    format: Option<&'a dyn Fn(&f64) -> String>,
    /// No ticks or labels at all (a colour bar's width).
    hidden: bool,
}

impl<'a> Axis<'a> {
    fn described(desc: &'a str) -> Self {
        Self {
            desc: Some(desc),
            ..Self::default()
        }
    }

    fn labels(self, labels: usize) -> Self {
        Self {
            labels: Some(labels),
            ..self
        }
    }

    fn format(self, format: &'a dyn Fn(&f64) -> String) -> Self {
        Self {
            format: Some(format),
            ..self
        }
    }
}

/// A chart's frame: where it sits in its area, its caption, axes and grid. What every figure
/// shares is the default (12 px margin, 45 px under the x axis, 70 px left of the y axis, tick
/// labels at 14 px, axis descriptions at 15, the major grid lines); each sets what differs.
#[derive(Clone, Copy)]
struct Frame<'a> {
    /// The caption above the chart and its font size.
    caption: Option<(&'a str, u32)>,
    margin: Margin,
    /// Pixels for the labels under the x axis and left of the y axis.
    label_areas: (u32, u32),
    x: Axis<'a>,
    y: Axis<'a>,
    /// Font sizes of the tick labels and of the axis descriptions.
    font_sizes: (u32, u32),
    /// The major grid lines; never the minor ones, which read as grey bands on a log axis.
    grid: bool,
}

impl Default for Frame<'_> {
    fn default() -> Self {
        Self {
            caption: None,
            margin: Margin::all(12),
            label_areas: (45, 70),
            x: Axis::default(),
            y: Axis::default(),
            font_sizes: (14, 15),
            grid: true,
        }
    }
}

/// A chart over `x` × `y` (ranges, or log-scaled ranges) in `area`, framed as `frame` says,
/// its axes and grid drawn.
fn chart_in<'a, DB, X, Y>(
    area: &DrawingArea<DB, Shift>,
    frame: &Frame,
    x: X,
    y: Y,
    path: &Path,
) -> Result<Chart<'a, DB, X::CoordDescType, Y::CoordDescType>>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    X: AsRangedCoord<Value = f64>,
    Y: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let error = drawing_error(path);
    let mut builder = ChartBuilder::on(area);
    if let Some((caption, size)) = frame.caption {
        builder.caption(caption, (FONT, size));
    }
    let Margin {
        top,
        bottom,
        left,
        right,
    } = frame.margin;
    let mut chart = builder
        .margin_top(top)
        .margin_bottom(bottom)
        .margin_left(left)
        .margin_right(right)
        .x_label_area_size(frame.label_areas.0)
        .y_label_area_size(frame.label_areas.1)
        .build_cartesian_2d(x, y)
        .map_err(&error)?;
    let mut mesh = chart.configure_mesh();
    mesh.label_style((FONT, frame.font_sizes.0))
        .axis_desc_style((FONT, frame.font_sizes.1));
    if frame.grid {
        // Invisible minor lines: only the major ones are drawn.
        mesh.light_line_style(WHITE.mix(0.0));
    } else {
        mesh.disable_mesh();
    }
    let (x, y) = (&frame.x, &frame.y);
    if let Some(desc) = x.desc {
        mesh.x_desc(desc);
    }
    if let Some(desc) = y.desc {
        mesh.y_desc(desc);
    }
    if let Some(labels) = x.labels {
        mesh.x_labels(labels);
    }
    if let Some(labels) = y.labels {
        mesh.y_labels(labels);
    }
    if let Some(format) = x.format {
        mesh.x_label_formatter(format);
    }
    if let Some(format) = y.format {
        mesh.y_label_formatter(format);
    }
    if x.hidden {
        mesh.disable_x_axis();
    }
    if y.hidden {
        mesh.disable_y_axis();
    }
    mesh.draw().map_err(&error)?;
    Ok(chart)
}

/// A colour bar: `range` from bottom to top in `slices` bands, each coloured by `colour` at
/// its middle, in a chart framed by `frame` without grid or x axis; returned for marks on it.
fn colour_bar<'a, DB>(
    area: &DrawingArea<DB, Shift>,
    frame: &Frame,
    (lo, hi): (f64, f64),
    slices: u32,
    colour: impl Fn(f64) -> RGBColor,
    path: &Path,
) -> Result<Chart<'a, DB, RangedCoordf64, RangedCoordf64>>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
{
    let frame = Frame {
        x: Axis {
            hidden: true,
            ..Axis::default()
        },
        grid: false,
        ..*frame
    };
    let mut chart = chart_in(area, &frame, 0.0..1.0, lo..hi, path)?;
    let step = (hi - lo) / f64::from(slices);
    chart
        .draw_series((0..slices).map(|k| {
            let v = lo + f64::from(k) * step;
            Rectangle::new([(0.0, v), (1.0, v + step)], colour(v + 0.5 * step).filled())
        }))
        .map_err(drawing_error(path))?;
    Ok(chart)
}

/// Draws the legend box every figure uses at `position`, listing the chart's labelled series.
fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    path: &Path,
) -> Result<()> {
    chart
        .configure_series_labels()
        .label_font((FONT, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(position)
        .draw()
        .map_err(drawing_error(path))
}

/// A tick label without decimals.
fn whole(v: &f64) -> String {
    format!("{v:.0}")
}

/// Tick labels naming positions 0, 1, … of an axis by `names`; none between them.
fn position_names(names: &[String]) -> impl Fn(&f64) -> String + '_ {
    move |v| {
        if (v - v.round()).abs() < 1e-9 && *v >= 0.0 {
            names.get(v.round() as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    }
}

/// The blue of the transfer condition and the orange of the scratch condition.
pub const TRANSFER_COLOUR: RGBColor = RGBColor(31, 96, 180);
pub const SCRATCH_COLOUR: RGBColor = ORANGE_800;
/// The colours of the control conditions, in their order.
pub const CONTROL_COLOURS: [RGBColor; 6] = [
    GREEN_700, PURPLE_500, RED_700, BROWN_500, TEAL_700, PINK_500,
];
