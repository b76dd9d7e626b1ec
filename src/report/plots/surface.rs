//! Control surfaces (MATLAB's `gensurf` view): a learned actor's or critic's output over two
//! inputs as a heat map with contour lines, panels side by side on one colour scale with one
//! colour bar; over one input, a line per panel on one value axis.

use std::path::Path;

use plotters::prelude::*;

use super::{
    Axis, Frame, Margin, chart_in, colour_bar, drawing_error, tick_formatter, write_figure,
};
use crate::controller::Surface;
use crate::error::{Error, Result};

/// One panel: a surface and its caption.
pub struct SurfacePanel<'a> {
    pub caption: String,
    pub surface: &'a Surface,
}

/// Contour lines per figure, evenly spaced inside the colour scale. An even count keeps 0 off
/// the levels of a symmetric scale: untrained rules leave plateaus of exactly 0, whose edges
/// would otherwise be traced cell by cell.
const CONTOURS: usize = 8;
const COLOUR_BAR_WIDTH: u32 = 120;

/// The colour scale shared by every panel: a signed output (a turn rate, a heading) on a
/// diverging map symmetric about 0, blue below and red above; one of a single sign on viridis.
struct ColourScale {
    lo: f64,
    hi: f64,
    diverging: bool,
}

impl ColourScale {
    fn over(panels: &[SurfacePanel]) -> Self {
        let (lo, hi) = panels
            .iter()
            .map(|p| p.surface.extent())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (l, h)| {
                (lo.min(l), hi.max(h))
            });
        let (lo, hi) = if lo.is_finite() && hi.is_finite() {
            (lo, hi)
        } else {
            (0.0, 0.0)
        };
        let diverging = lo < 0.0 && hi > 0.0;
        let (lo, hi) = match diverging {
            true => (-lo.abs().max(hi.abs()), lo.abs().max(hi.abs())),
            false => (lo, hi),
        };
        // A flat surface (untrained weights) still gets a scale to draw on.
        let (lo, hi) = if hi > lo {
            (lo, hi)
        } else {
            (lo - 1.0, hi + 1.0)
        };
        Self { lo, hi, diverging }
    }

    fn colour(&self, v: f64) -> RGBColor {
        let t = ((v - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0);
        let c = match self.diverging {
            true => colorous::RED_BLUE.eval_continuous(1.0 - t),
            false => colorous::VIRIDIS.eval_continuous(t),
        };
        RGBColor(c.r, c.g, c.b)
    }

    fn contour_levels(&self) -> Vec<f64> {
        (1..=CONTOURS)
            .map(|k| self.lo + k as f64 * (self.hi - self.lo) / (CONTOURS + 1) as f64)
            .collect()
    }
}

/// Draws `panels` side by side into `path`, `panel_size` pixels each, titled `title`;
/// `value_label` names the output on the colour bar (or the value axis over one input).
pub fn surfaces(
    path: &Path,
    title: &str,
    panels: &[SurfacePanel],
    value_label: &str,
    panel_size: (u32, u32),
) -> Result<()> {
    let two_inputs = panels.first().is_some_and(|p| p.surface.y.is_some());
    let bar = if two_inputs { COLOUR_BAR_WIDTH } else { 0 };
    let title_lines = title.lines().count() as u32;
    let size = (
        panel_size.0 * panels.len().max(1) as u32 + bar,
        panel_size.1 + 30 * title_lines,
    );
    let scale = ColourScale::over(panels);
    write_figure(path, size, (title, 20), |body| {
        let (panel_area, bar_area) = body.split_horizontally(size.0 - bar);
        let areas = panel_area.split_evenly((1, panels.len().max(1)));
        for (panel, area) in panels.iter().zip(&areas) {
            match two_inputs {
                true => heat_map(area, panel, &scale, path)?,
                false => line(area, panel, &scale, value_label, path)?,
            }
        }
        if two_inputs {
            scale_bar(&bar_area, &scale, value_label, path)?;
        }
        Ok(())
    })
}

/// What the surface figure's charts share: a 10 px margin, text a size smaller than elsewhere.
fn surface_frame<'a>() -> Frame<'a> {
    Frame {
        margin: Margin::all(10),
        font_sizes: (13, 14),
        ..Frame::default()
    }
}

fn heat_map<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    panel: &SurfacePanel,
    scale: &ColourScale,
    path: &Path,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let error = drawing_error(path);
    let surface = panel.surface;
    let (x, y) = (
        &surface.x,
        surface.y.as_ref().expect("a surface over two inputs"),
    );
    let (nx, ny) = (x.points.len(), y.points.len());
    let (dx, dy) = (
        f64::from(x.hi - x.lo) / nx as f64,
        f64::from(y.hi - y.lo) / ny as f64,
    );
    let (x_range, y_range) = (
        f64::from(x.lo)..f64::from(x.hi),
        f64::from(y.lo)..f64::from(y.hi),
    );
    let (x_label, y_label) = (x.label(), y.label());
    let x_format = tick_formatter(x_range.end - x_range.start);
    let y_format = tick_formatter(y_range.end - y_range.start);
    let frame = Frame {
        caption: Some((&panel.caption, 15)),
        label_areas: (42, 58),
        x: Axis::described(&x_label).format(&x_format),
        y: Axis::described(&y_label).format(&y_format),
        grid: false,
        ..surface_frame()
    };
    let mut chart = chart_in(area, &frame, x_range.clone(), y_range.clone(), path)?;
    let cells = (0..ny).flat_map(|j| {
        (0..nx).map(move |i| {
            let (x0, y0) = (x_range.start + i as f64 * dx, y_range.start + j as f64 * dy);
            let colour = scale.colour(surface.values[j * nx + i]);
            Rectangle::new([(x0, y0), (x0 + dx, y0 + dy)], colour.filled())
        })
    });
    chart.draw_series(cells).map_err(&error)?;
    // Marching squares on the builder's unit grid, where value k sits at k + ½ (a cell
    // centre); its rings close along the grid's border, which is the frame, so those
    // segments are left out.
    let levels = contour::ContourBuilder::new(nx, ny, true)
        .lines(&surface.values, &scale.contour_levels())
        .map_err(|e| Error::Run(format!("{}: contours: {e}", path.display())))?;
    let on_border =
        |a: f64, b: f64, n: usize| (a == 0.0 && b == 0.0) || (a == n as f64 && b == n as f64);
    let at = |x: f64, y: f64| (x_range.start + x * dx, y_range.start + y * dy);
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    for line in levels.iter().flat_map(|level| level.geometry()) {
        let mut run = Vec::new();
        for pair in line.0.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            if on_border(a.x, b.x, nx) || on_border(a.y, b.y, ny) {
                runs.push(std::mem::take(&mut run));
                continue;
            }
            if run.is_empty() {
                run.push(at(a.x, a.y));
            }
            run.push(at(b.x, b.y));
        }
        runs.push(run);
    }
    let style = BLACK.mix(0.7).stroke_width(1);
    chart
        .draw_series(
            runs.into_iter()
                .filter(|run| run.len() > 1)
                .map(|run| PathElement::new(run, style)),
        )
        .map_err(&error)?;
    Ok(())
}

fn line<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    panel: &SurfacePanel,
    scale: &ColourScale,
    value_label: &str,
    path: &Path,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let error = drawing_error(path);
    let x = &panel.surface.x;
    let x_label = x.label();
    let x_format = tick_formatter(f64::from(x.hi - x.lo));
    let y_format = tick_formatter(scale.hi - scale.lo);
    let frame = Frame {
        caption: Some((&panel.caption, 15)),
        label_areas: (42, 70),
        x: Axis::described(&x_label).format(&x_format),
        y: Axis::described(value_label).format(&y_format),
        ..surface_frame()
    };
    let mut chart = chart_in(
        area,
        &frame,
        f64::from(x.lo)..f64::from(x.hi),
        scale.lo..scale.hi,
        path,
    )?;
    let points = x
        .points
        .iter()
        .zip(&panel.surface.values)
        .map(|(&x, &v)| (f64::from(x), v));
    chart
        .draw_series(LineSeries::new(
            points,
            super::TRANSFER_COLOUR.stroke_width(2),
        ))
        .map_err(&error)?;
    Ok(())
}

/// The colour scale from low (bottom) to high, with the contour levels marked across it.
fn scale_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    scale: &ColourScale,
    value_label: &str,
    path: &Path,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let error = drawing_error(path);
    let y_format = tick_formatter(scale.hi - scale.lo);
    let frame = Frame {
        margin: Margin {
            top: 34,
            bottom: 52,
            left: 0,
            right: 8,
        },
        label_areas: (0, 66),
        y: Axis::described(value_label).format(&y_format),
        ..surface_frame()
    };
    let colour = |v| scale.colour(v);
    let mut chart = colour_bar(area, &frame, (scale.lo, scale.hi), 200, colour, path)?;
    chart
        .draw_series(
            scale
                .contour_levels()
                .into_iter()
                .map(|v| PathElement::new(vec![(0.0, v), (1.0, v)], BLACK.mix(0.7))),
        )
        .map_err(&error)?;
    Ok(())
}
