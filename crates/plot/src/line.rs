//! Line plots: named series against a common x axis.

use std::path::Path;

use plotters::element::DashedPathElement;
use plotters::prelude::*;

use crate::canvas::{self, ASCENT, Align, Area, Bitmap, CAP, DESCENT, DrawResult, text, text_up, text_width};
use crate::ticks::{self, Range, Ticks};
use crate::{PALETTE, PlotError, Rgb};

const TITLE: f64 = 16.0;
const LABEL: f64 = 14.0;
const TICK: f64 = 12.0;
const LEGEND: f64 = 13.0;
const TICK_LEN: i32 = 5;
/// Series with at most this many points get a marker at each point.
const MARKED_POINTS: usize = 40;

pub(crate) const INK: Rgb = Rgb(30, 30, 30);
const FRAME: Rgb = Rgb(60, 60, 60);
const GRID: Rgb = Rgb(222, 222, 222);
const ZERO: Rgb = Rgb(120, 120, 120);
/// A dashed series' dash and gap (pixels).
const DASH: i32 = 9;
const GAP: i32 = 6;

/// One named curve of a [`LinePlot`].
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// The legend's text; series with an empty name are left out of it.
    pub name: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates, one per abscissa; non-finite values (and on a log axis
    /// values ≤ 0) are left out and break the line.
    pub y: Vec<f64>,
    /// The curve's colour; `None` takes the next of [`PALETTE`].
    pub color: Option<Rgb>,
    /// Drawn dashed (a curve that may lie on another shows it through the gaps).
    pub dashed: bool,
}

impl Series {
    /// The series `name` through the points (`x[i]`, `y[i]`).
    pub fn new(name: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Series {
            name: name.into(),
            x,
            y,
            color: None,
            dashed: false,
        }
    }

    /// The series in colour `color`.
    pub fn color(mut self, color: Rgb) -> Self {
        self.color = Some(color);
        self
    }

    /// The series drawn dashed.
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
}

/// A line plot: title, x and y labels, numbered ticks with grid lines, a
/// legend above the plot area (one entry per named series), linear or
/// log-scale y. Series of at most 40 points get a marker at each point.
#[derive(Clone, Debug, PartialEq)]
pub struct LinePlot {
    title: String,
    x_label: String,
    y_label: String,
    series: Vec<Series>,
    log_y: bool,
    with_zero: bool,
    size: (u32, u32),
}

impl Default for LinePlot {
    fn default() -> Self {
        LinePlot::new()
    }
}

impl LinePlot {
    /// An empty 800 × 450 plot with no text.
    pub fn new() -> Self {
        LinePlot {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            series: Vec::new(),
            log_y: false,
            with_zero: false,
            size: (800, 450),
        }
    }

    /// The title, above the legend.
    pub fn title(mut self, title: impl Into<String>) -> Self {
        self.title = title.into();
        self
    }

    /// The x axis's label, with its unit: "time (s)".
    pub fn x_label(mut self, label: impl Into<String>) -> Self {
        self.x_label = label.into();
        self
    }

    /// The y axis's label, with its unit: "error (rad)".
    pub fn y_label(mut self, label: impl Into<String>) -> Self {
        self.y_label = label.into();
        self
    }

    /// Adds a series (drawn in the order added, the last on top).
    pub fn series(mut self, series: Series) -> Self {
        self.series.push(series);
        self
    }

    /// A log-scale y axis (decades labelled 10ᵏ).
    pub fn log_y(mut self, log: bool) -> Self {
        self.log_y = log;
        self
    }

    /// Whether the y range (when linear) includes 0.
    pub fn include_zero(mut self, with_zero: bool) -> Self {
        self.with_zero = with_zero;
        self
    }

    /// The image size in pixels (at least 240 × 160).
    pub fn size(mut self, width: u32, height: u32) -> Self {
        self.size = (width, height);
        self
    }

    /// The x range drawn: the data's, padded by 5 %.
    pub fn x_range(&self) -> Range {
        ticks::data_range(self.series.iter().flat_map(|s| s.x.iter().copied()), false, false)
    }

    /// The y range drawn: the data's, padded by 5 % (of the decades on a
    /// log axis), with 0 if asked and linear.
    pub fn y_range(&self) -> Range {
        let values = self.series.iter().flat_map(|s| {
            s.x.iter()
                .zip(&s.y)
                .filter(|(x, _)| x.is_finite())
                .map(|(_, y)| *y)
        });
        ticks::data_range(values, self.with_zero, self.log_y)
    }

    /// Draws the plot into a bitmap.
    pub fn render_bitmap(&self) -> Result<Bitmap, PlotError> {
        for (i, s) in self.series.iter().enumerate() {
            if s.x.len() != s.y.len() {
                return Err(PlotError::LengthMismatch {
                    series: i,
                    x: s.x.len(),
                    y: s.y.len(),
                });
            }
        }
        let (w, h) = self.size;
        canvas::render(w, h, |area| self.draw(area))
    }

    /// Draws the plot as a PNG file at `path`.
    pub fn render(&self, path: &Path) -> Result<(), PlotError> {
        self.render_bitmap()?.write_png(path)
    }

    /// The legend's rows: (colour, name) entries, each row within `width`.
    fn legend_rows(&self, width: i32) -> Vec<Vec<(Rgb, bool, &str)>> {
        let mut rows: Vec<Vec<(Rgb, bool, &str)>> = Vec::new();
        let mut used = width;
        for (i, s) in self.series.iter().enumerate() {
            if s.name.is_empty() {
                continue;
            }
            let entry = legend_entry_width(&s.name);
            if used + entry > width && !rows.last().is_some_and(Vec::is_empty) {
                rows.push(Vec::new());
                used = 0;
            }
            used += entry;
            let color = s.color.unwrap_or(PALETTE[i % PALETTE.len()]);
            if let Some(row) = rows.last_mut() {
                row.push((color, s.dashed, s.name.as_str()));
            }
        }
        rows
    }

    fn draw(&self, area: &Area) -> DrawResult {
        let (w, h) = (self.size.0 as i32, self.size.1 as i32);
        let (xr, yr) = (self.x_range(), self.y_range());

        // Vertical layout, top down: title, legend, y factor, plot, x ticks, x label.
        let mut top = 8;
        let title_baseline = top + (ASCENT * TITLE).round() as i32;
        if !self.title.is_empty() {
            top = title_baseline + (DESCENT * TITLE).round() as i32 + 6;
        }
        let legend = self.legend_rows(w - 80);
        let legend_top = top;
        top += 20 * legend.len() as i32;
        top += 22; // the y factor's line, half a tick label
        let mut bottom = h - 8 - TICK_LEN - 4 - ((ASCENT + DESCENT) * TICK).round() as i32;
        if !self.x_label.is_empty() {
            bottom -= ((ASCENT + DESCENT) * LABEL).round() as i32 + 6;
        }
        let plot_h = (bottom - top).max(10);

        let y_ticks = if self.log_y {
            ticks::log(yr, (plot_h / 40).clamp(2, 10) as usize)
        } else {
            ticks::linear(yr, (plot_h / 45).clamp(2, 10) as usize)
        };
        let label_w = y_ticks
            .major
            .iter()
            .map(|(_, l)| text_width(l, TICK))
            .max()
            .unwrap_or(0);
        let mut left = 10 + label_w + 4 + TICK_LEN;
        if !self.y_label.is_empty() {
            left += (LABEL * (ASCENT + DESCENT)).round() as i32 + 8;
        }
        let right = w - 28;
        let plot_w = (right - left).max(10);
        let x_ticks = x_ticks(xr, plot_w);

        let fx = |x: f64| left + ((x - xr.0) / (xr.1 - xr.0) * plot_w as f64).round() as i32;
        let (ylo, yhi) = if self.log_y {
            (yr.0.log10(), yr.1.log10())
        } else {
            yr
        };
        let fy = |y: f64| {
            let v = if self.log_y { y.log10() } else { y };
            bottom - ((v - ylo) / (yhi - ylo) * plot_h as f64).round() as i32
        };

        // Grid, zero line.
        for (x, _) in &x_ticks.major {
            area.draw(&PathElement::new([(fx(*x), top), (fx(*x), bottom)], GRID.rgb()))?;
        }
        for (y, _) in &y_ticks.major {
            area.draw(&PathElement::new([(left, fy(*y)), (right, fy(*y))], GRID.rgb()))?;
        }
        if !self.log_y && yr.0 < 0.0 && yr.1 > 0.0 {
            area.draw(&PathElement::new([(left, fy(0.0)), (right, fy(0.0))], ZERO.rgb()))?;
        }

        // The series, broken where a value is left out.
        for (i, s) in self.series.iter().enumerate() {
            let color = s.color.unwrap_or(PALETTE[i % PALETTE.len()]).rgb();
            let shown = |y: f64| y.is_finite() && (!self.log_y || y > 0.0);
            let mut run: Vec<(i32, i32)> = Vec::new();
            let mut runs = Vec::new();
            for (x, y) in s.x.iter().zip(&s.y) {
                if x.is_finite() && shown(*y) {
                    run.push((fx(*x), fy(*y)));
                } else if !run.is_empty() {
                    runs.push(std::mem::take(&mut run));
                }
            }
            runs.push(run);
            let points: usize = runs.iter().map(Vec::len).sum();
            for run in &runs {
                if run.len() >= 2 {
                    if s.dashed {
                        area.draw(&DashedPathElement::new(
                            run.iter().copied(),
                            DASH,
                            GAP,
                            color.stroke_width(2),
                        ))?;
                    } else {
                        area.draw(&PathElement::new(run.clone(), color.stroke_width(2)))?;
                    }
                }
                if points <= MARKED_POINTS || run.len() == 1 {
                    for p in run {
                        area.draw(&Circle::new(*p, 3, color.filled()))?;
                    }
                }
            }
        }

        area.draw(&Rectangle::new([(left, top), (right, bottom)], FRAME.rgb()))?;

        // Ticks and their labels.
        let tick_baseline = bottom + TICK_LEN + 4 + (ASCENT * TICK).round() as i32;
        for (x, label) in &x_ticks.major {
            area.draw(&PathElement::new(
                [(fx(*x), bottom), (fx(*x), bottom + TICK_LEN)],
                FRAME.rgb(),
            ))?;
            text(area, label, (fx(*x), tick_baseline), TICK, Align::Center, INK)?;
        }
        for (y, label) in &y_ticks.major {
            area.draw(&PathElement::new(
                [(left - TICK_LEN, fy(*y)), (left, fy(*y))],
                FRAME.rgb(),
            ))?;
            let baseline = fy(*y) + (CAP * TICK / 2.0).round() as i32;
            text(
                area,
                label,
                (left - TICK_LEN - 4, baseline),
                TICK,
                Align::Right,
                INK,
            )?;
        }
        for y in &y_ticks.minor {
            area.draw(&PathElement::new(
                [(left - 3, fy(*y)), (left, fy(*y))],
                FRAME.rgb(),
            ))?;
        }
        draw_factors(area, &x_ticks, &y_ticks, (left, top, right), h)?;

        // Axis labels, legend, title.
        if !self.x_label.is_empty() {
            let baseline = h - 8 - (DESCENT * LABEL).round() as i32;
            text(
                area,
                &self.x_label,
                ((left + right) / 2, baseline),
                LABEL,
                Align::Center,
                INK,
            )?;
        }
        if !self.y_label.is_empty() {
            let baseline = 10 + (ASCENT * LABEL).round() as i32;
            text_up(area, &self.y_label, (baseline, (top + bottom) / 2), LABEL, INK)?;
        }
        for (r, row) in legend.iter().enumerate() {
            let baseline = legend_top + 20 * r as i32 + (ASCENT * LEGEND).round() as i32;
            let mut x = left;
            for (color, dashed, name) in row {
                let mid = baseline - (CAP * LEGEND / 2.0).round() as i32;
                let sample = [(x, mid), (x + 24, mid)];
                if *dashed {
                    area.draw(&DashedPathElement::new(
                        sample,
                        DASH,
                        GAP,
                        color.rgb().stroke_width(3),
                    ))?;
                } else {
                    area.draw(&PathElement::new(sample, color.rgb().stroke_width(3)))?;
                }
                text(area, name, (x + 30, baseline), LEGEND, Align::Left, INK)?;
                x += legend_entry_width(name);
            }
        }
        if !self.title.is_empty() {
            text(
                area,
                &self.title,
                ((left + right) / 2, title_baseline),
                TITLE,
                Align::Center,
                INK,
            )?;
        }
        Ok(())
    }
}

/// Width of a legend entry: swatch, gap, name, space to the next.
fn legend_entry_width(name: &str) -> i32 {
    30 + text_width(name, LEGEND) + 22
}

/// Ticks of the x axis over `range`, as many as fit `width` pixels
/// without their labels touching.
fn x_ticks(range: Range, width: i32) -> Ticks {
    let mut target = (width / 90).clamp(2, 10) as usize;
    loop {
        let t = ticks::linear(range, target);
        let widest = t
            .major
            .iter()
            .map(|(_, l)| text_width(l, TICK))
            .max()
            .unwrap_or(0);
        let gaps = t.major.len().saturating_sub(1).max(1) as i32;
        if target <= 2 || widest + 12 < width / gaps {
            return t;
        }
        target -= 1;
    }
}

/// The common factors of the tick labels: y's above the plot's top left
/// corner, x's at the right end of the x label's line.
fn draw_factors(
    area: &Area,
    x: &Ticks,
    y: &Ticks,
    (left, top, right): (i32, i32, i32),
    h: i32,
) -> DrawResult {
    if let Some(f) = &y.factor {
        text(area, f, (left, top - 8), TICK, Align::Left, INK)?;
    }
    if let Some(f) = &x.factor {
        let baseline = h - 8 - (DESCENT * LABEL).round() as i32;
        text(area, f, (right, baseline), TICK, Align::Right, INK)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BLUE, RED};

    fn wave(n: usize, amplitude: f64) -> (Vec<f64>, Vec<f64>) {
        let x: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
        let y = x.iter().map(|t| amplitude * (5.0 * t).sin()).collect();
        (x, y)
    }

    fn count(b: &Bitmap, color: Rgb) -> usize {
        b.rgb
            .chunks(3)
            .filter(|p| *p == [color.0, color.1, color.2])
            .count()
    }

    fn dark_in_rows(b: &Bitmap, rows: std::ops::Range<u32>) -> usize {
        rows.flat_map(|y| (0..b.width).map(move |x| (x, y)))
            .filter(|&(x, y)| {
                b.pixel(x, y)
                    .is_some_and(|p| (p.0 as u32 + p.1 as u32 + p.2 as u32) < 300)
            })
            .count()
    }

    #[test]
    fn the_plot_has_its_size_and_draws_each_series_in_its_colour() {
        let (x, y) = wave(300, 3e-4);
        let plot = LinePlot::new()
            .size(640, 360)
            .series(Series::new("a", x.clone(), y.clone()).color(BLUE))
            .series(Series::new("b", x, y.iter().map(|v| -v).collect()).color(RED));
        let b = plot.render_bitmap().unwrap();
        assert_eq!((b.width, b.height, b.rgb.len()), (640, 360, 640 * 360 * 3));
        assert!(count(&b, BLUE) > 300 && count(&b, RED) > 300);
    }

    #[test]
    fn a_dashed_series_on_top_lets_the_one_below_show() {
        let (x, y) = wave(300, 3e-4);
        let under = Series::new("design", x.clone(), y.clone()).color(BLUE);
        let solid = LinePlot::new()
            .series(under.clone())
            .series(Series::new("both", x.clone(), y.clone()).color(RED));
        let dashed = LinePlot::new()
            .series(under)
            .series(Series::new("both", x, y).color(RED).dashed());
        let (b0, b1) = (solid.render_bitmap().unwrap(), dashed.render_bitmap().unwrap());
        // Solid on top hides the curve below but for its legend sample.
        let legend = count(&b0, BLUE);
        assert!(legend < 200, "{legend}");
        assert!(
            count(&b1, BLUE) > legend + 200,
            "{} vs {legend}",
            count(&b1, BLUE)
        );
        assert!(count(&b1, RED) > 200 && count(&b1, RED) < count(&b0, RED));
    }

    #[test]
    fn a_title_puts_ink_at_the_top() {
        let (x, y) = wave(100, 1.0);
        let bare = LinePlot::new().series(Series::new("", x.clone(), y.clone()));
        let titled = bare.clone().title("Joint 2 error on T1");
        let (b0, b1) = (bare.render_bitmap().unwrap(), titled.render_bitmap().unwrap());
        assert_eq!(dark_in_rows(&b0, 0..24), 0);
        assert!(dark_in_rows(&b1, 0..24) > 100, "{}", dark_in_rows(&b1, 0..24));
    }

    #[test]
    fn rendering_is_deterministic() {
        let (x, y) = wave(200, 2.0);
        let plot = LinePlot::new()
            .title("t")
            .x_label("x (s)")
            .y_label("y (m)")
            .series(Series::new("s", x, y));
        assert_eq!(plot.render_bitmap().unwrap(), plot.render_bitmap().unwrap());
    }

    #[test]
    fn mismatched_series_and_tiny_images_are_refused() {
        let plot = LinePlot::new().series(Series::new("s", vec![1.0, 2.0], vec![1.0]));
        assert!(matches!(
            plot.render_bitmap(),
            Err(PlotError::LengthMismatch {
                series: 0,
                x: 2,
                y: 1
            })
        ));
        assert!(matches!(
            LinePlot::new().size(100, 50).render_bitmap(),
            Err(PlotError::Size {
                width: 100,
                height: 50
            })
        ));
    }

    #[test]
    fn log_y_leaves_out_non_positive_values() {
        let plot = LinePlot::new().log_y(true).series(Series::new(
            "rmse",
            vec![1.0, 2.0, 3.0, 4.0],
            vec![1e-2, 0.0, 1e-4, f64::NAN],
        ));
        let (lo, hi) = plot.y_range();
        assert!(lo < 1e-4 && lo > 5e-5 && hi > 1e-2 && hi < 2e-2, "{lo} {hi}");
        assert!(plot.render_bitmap().is_ok());
    }

    #[test]
    fn the_legend_wraps_to_rows_that_fit() {
        let mut plot = LinePlot::new();
        for i in 0..12 {
            plot = plot.series(Series::new(format!("series number {i}"), vec![0.0], vec![0.0]));
        }
        let rows = plot.legend_rows(700);
        assert!(rows.len() >= 2);
        for row in &rows {
            let width: i32 = row.iter().map(|(_, _, n)| legend_entry_width(n)).sum();
            assert!(width <= 700, "{width}");
        }
        assert_eq!(rows.iter().map(Vec::len).sum::<usize>(), 12);
    }

    #[test]
    fn x_tick_labels_do_not_touch() {
        let t = x_ticks((0.0, 2000.0), 300);
        let widest = t.major.iter().map(|(_, l)| text_width(l, TICK)).max().unwrap();
        assert!(t.major.len() >= 2);
        assert!((widest + 12) * (t.major.len() as i32 - 1) <= 300);
    }
}
