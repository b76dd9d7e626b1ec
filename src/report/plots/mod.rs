//! PNG figures, one file per family: mean learning curves with confidence bands (`curves`: the
//! paper's Figs. 7/8 and 13/14), game trajectories of single episodes (`trajectory`: Figs. 5, 6,
//! 9–12, 15, 16), the benchmark's throughput (`throughput`), a sweep's panels and heat maps
//! (`sweep`) and learned controllers' control surfaces (`surface`). This file holds what they share: the font, the figure writer, ticks, the legend
//! and the conditions' colours.
//!
//! Text is drawn with the DejaVu Sans font compiled into the binary (`assets/fonts/`) through
//! plotters' `ab_glyph` backend, so figures render identically on machines without system fonts.

use std::path::Path;
use std::sync::Once;

use plotters::chart::SeriesLabelStyle;
use plotters::coord::Shift;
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

/// Draws a title of one or more lines (`\n` between them; the first in `size`, the rest
/// smaller) above the figure and returns the area below it.
fn titled<'a>(
    root: &DrawingArea<BitMapBackend<'a>, Shift>,
    title: &str,
    size: u32,
    path: &Path,
) -> Result<DrawingArea<BitMapBackend<'a>, Shift>> {
    let error = drawing_error(path);
    let mut lines = title.lines();
    let mut body = root
        .titled(lines.next().unwrap_or(""), (FONT, size))
        .map_err(&error)?;
    for line in lines {
        body = body.titled(line, (FONT, size * 3 / 4)).map_err(&error)?;
    }
    Ok(body)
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
/// The colours of the control conditions, in their order.
pub const CONTROL_COLOURS: [RGBColor; 6] = [
    GREEN_700, PURPLE_500, RED_700, BROWN_500, TEAL_700, PINK_500,
];
