//! The PNG plots of the experiments' report: line plots and the Φ × l
//! heat map, as data (series, ranges, colours) that render to a file.
//!
//! The plots carry no text (no font backend, so no system fonts are
//! needed): the report's captions give the axes, ranges and colours, which
//! is why the ranges are computed when the plot is built, before rendering.

use std::fmt;
use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::palletizer::{DEG_PER_RAD, SweepCell};

pub(crate) const BLUE: RGBColor = RGBColor(31, 119, 180);
pub(crate) const RED: RGBColor = RGBColor(214, 39, 40);
pub(crate) const GREEN: RGBColor = RGBColor(44, 160, 44);
pub(crate) const ORANGE: RGBColor = RGBColor(255, 127, 14);
pub(crate) const PURPLE: RGBColor = RGBColor(148, 103, 189);
const GREY: RGBColor = RGBColor(200, 200, 200);

/// (low, high) of an axis.
pub type Range = (f64, f64);

/// What rendering a plot failed on.
#[derive(Debug)]
pub struct PlotError {
    /// The file that was being drawn.
    pub path: PathBuf,
    /// The backend's error (I/O or PNG encoding, mostly).
    pub source: DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>,
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "cannot draw {}: {}", self.path.display(), self.source)
    }
}

impl std::error::Error for PlotError {}

/// One curve of a line plot.
#[derive(Clone, Debug)]
pub struct Series {
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates; non-finite values are left out.
    pub y: Vec<f64>,
    /// Colour of the curve.
    pub color: RGBColor,
}

/// Line plot with a frame, a zero line and 4 × 4 grid lines.
#[derive(Clone, Debug)]
pub struct LinePlot {
    series: Vec<Series>,
    x_range: Range,
    y_range: Range,
}

/// Heat map of log10(system RMSE in degrees) over (Φ column, l row);
/// diverged cells are red.
#[derive(Clone, Debug)]
pub struct HeatMap {
    phis: Vec<f64>,
    leads: Vec<usize>,
    cells: Vec<SweepCell>,
    colour_range: Range,
}

/// A plot of the report and the file name it goes to.
#[derive(Clone, Debug)]
pub enum Figure {
    /// Curves against a common axis.
    Line(LinePlot),
    /// The Φ × l sweep.
    Heat(HeatMap),
}

/// A named plot, rendered by [`Plot::render`] into a file the caller picks.
#[derive(Clone, Debug)]
pub struct Plot {
    /// File name the report links to (e.g. `seed001_rmse.png`).
    pub file_name: &'static str,
    /// What to draw.
    pub figure: Figure,
}

impl Plot {
    /// Draws the plot as a PNG at `path` (720 × 360 for line plots, 40
    /// pixels per cell for the heat map).
    pub fn render(&self, path: &Path) -> Result<(), PlotError> {
        let drawn = match &self.figure {
            Figure::Line(p) => p.draw(path),
            Figure::Heat(h) => h.draw(path),
        };
        drawn.map_err(|source| PlotError {
            path: path.to_path_buf(),
            source,
        })
    }
}

type DrawResult = Result<(), DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>>;

/// Ranges of the data, padded by 5 %; the range always contains 0 when
/// `with_zero`.
fn range(values: impl Iterator<Item = f64>, with_zero: bool) -> Range {
    let (mut lo, mut hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if with_zero {
        lo = lo.min(0.0);
        hi = hi.max(0.0);
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-300 {
        hi = lo + 1.0;
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

impl LinePlot {
    /// The plot of `series`; its y range contains 0 when `with_zero`.
    pub fn new(series: Vec<Series>, with_zero: bool) -> Self {
        let x_range = range(series.iter().flat_map(|s| s.x.iter().copied()), false);
        let y_range = range(series.iter().flat_map(|s| s.y.iter().copied()), with_zero);
        LinePlot {
            series,
            x_range,
            y_range,
        }
    }

    /// (x range, y range), for the caption.
    pub fn ranges(&self) -> (Range, Range) {
        (self.x_range, self.y_range)
    }

    fn draw(&self, path: &Path) -> DrawResult {
        let (xr, yr) = (self.x_range, self.y_range);
        let root = BitMapBackend::new(path, (720, 360)).into_drawing_area();
        root.fill(&WHITE)?;
        let area = root.margin(12, 12, 12, 12);
        let mut chart = ChartBuilder::on(&area).build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
        for i in 1..4 {
            let x = xr.0 + (xr.1 - xr.0) * i as f64 / 4.0;
            let y = yr.0 + (yr.1 - yr.0) * i as f64 / 4.0;
            chart.draw_series(LineSeries::new([(x, yr.0), (x, yr.1)], GREY))?;
            chart.draw_series(LineSeries::new([(xr.0, y), (xr.1, y)], GREY))?;
        }
        if yr.0 < 0.0 && yr.1 > 0.0 {
            chart.draw_series(LineSeries::new([(xr.0, 0.0), (xr.1, 0.0)], BLACK))?;
        }
        for s in &self.series {
            let points =
                s.x.iter()
                    .zip(&s.y)
                    .filter(|(_, y)| y.is_finite())
                    .map(|(x, y)| (*x, *y));
            chart.draw_series(LineSeries::new(points, s.color.stroke_width(2)))?;
        }
        chart.draw_series(LineSeries::new(
            [
                (xr.0, yr.0),
                (xr.1, yr.0),
                (xr.1, yr.1),
                (xr.0, yr.1),
                (xr.0, yr.0),
            ],
            BLACK,
        ))?;
        root.present()?;
        Ok(())
    }
}

/// A colour from low (dark blue) to high (yellow) for t ∈ [0, 1].
fn heat(t: f64) -> RGBColor {
    let stops = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = t.clamp(0.0, 1.0) * (stops.len() - 1) as f64;
    let i = (t.floor() as usize).min(stops.len() - 2);
    let f = t - i as f64;
    let mix = |a: f64, b: f64| (a + (b - a) * f).round() as u8;
    RGBColor(
        mix(stops[i].0, stops[i + 1].0),
        mix(stops[i].1, stops[i + 1].1),
        mix(stops[i].2, stops[i + 1].2),
    )
}

impl HeatMap {
    /// The map of `cells` on the grid `phis` × `leads`.
    pub fn new(phis: Vec<f64>, leads: Vec<usize>, cells: Vec<SweepCell>) -> Self {
        let logs: Vec<f64> = cells
            .iter()
            .filter(|c| !c.diverged && c.system_rmse.is_finite())
            .map(|c| (c.system_rmse * DEG_PER_RAD).log10())
            .collect();
        let (lo, hi) = logs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
        let colour_range = if lo.is_finite() {
            (lo, hi.max(lo + 1e-9))
        } else {
            (0.0, 1.0)
        };
        HeatMap {
            phis,
            leads,
            cells,
            colour_range,
        }
    }

    /// The colour range, log10 of degrees.
    pub fn colour_range(&self) -> Range {
        self.colour_range
    }

    fn draw(&self, path: &Path) -> DrawResult {
        let (phis, leads) = (&self.phis, &self.leads);
        let (lo, hi) = self.colour_range;
        let root = BitMapBackend::new(path, (40 * phis.len() as u32 + 24, 40 * leads.len() as u32 + 24))
            .into_drawing_area();
        root.fill(&WHITE)?;
        let area = root.margin(12, 12, 12, 12);
        let mut chart =
            ChartBuilder::on(&area).build_cartesian_2d(0.0..phis.len() as f64, 0.0..leads.len() as f64)?;
        for c in &self.cells {
            let (Some(i), Some(j)) = (
                phis.iter().position(|p| *p == c.phi),
                leads.iter().position(|l| *l == c.lead),
            ) else {
                continue;
            };
            let color = if c.diverged || !c.system_rmse.is_finite() {
                RED
            } else {
                heat(((c.system_rmse * DEG_PER_RAD).log10() - lo) / (hi - lo))
            };
            let (x, y) = (i as f64, j as f64);
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x, y), (x + 1.0, y + 1.0)],
                color.filled(),
            )))?;
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x, y), (x + 1.0, y + 1.0)],
                WHITE,
            )))?;
        }
        root.present()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_are_padded_and_contain_zero_when_asked() {
        let (lo, hi) = range([1.0, 3.0].into_iter(), false);
        assert!(lo < 1.0 && hi > 3.0 && lo > 0.0);
        let (lo, hi) = range([1.0, 3.0].into_iter(), true);
        assert!(lo < 0.0 && hi > 3.0);
        assert_eq!(range([f64::NAN].into_iter(), false), (0.0, 1.0));
    }

    #[test]
    fn heat_runs_from_dark_blue_to_yellow_and_clamps() {
        let (low, high) = (heat(0.0), heat(1.0));
        // Dark blue: blue dominates and it is darker than the yellow end.
        assert!(low.2 > low.0 && low.2 > low.1);
        assert!(high.0 > high.2 && high.1 > high.2);
        let brightness = |c: RGBColor| c.0 as u32 + c.1 as u32 + c.2 as u32;
        assert!(brightness(low) < brightness(heat(0.5)) && brightness(heat(0.5)) < brightness(high));
        assert_eq!(heat(-3.0), low);
        assert_eq!(heat(7.0), high);
    }
}
