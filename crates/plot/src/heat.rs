//! Heat maps: a grid of values with labelled columns and rows and a colour
//! bar.

use std::path::Path;

use plotters::prelude::*;

use crate::canvas::{self, ASCENT, Align, Area, Bitmap, CAP, DESCENT, DrawResult, text, text_up, text_width};
use crate::line::INK;
use crate::ticks::{self, Range};
use crate::{PlotError, RED, Rgb};

const TITLE: f64 = 16.0;
const LABEL: f64 = 14.0;
const TICK: f64 = 12.0;
const BAR_W: i32 = 18;
const EMPTY: Rgb = Rgb(235, 235, 235);

/// One cell of a [`HeatMap`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Cell {
    /// A value, coloured on the colour bar's scale (non-finite values, and
    /// values ≤ 0 on a log scale, are drawn as `Empty`).
    Value(f64),
    /// A cell with no value to colour but a meaning (a run that diverged),
    /// drawn red with its own legend entry.
    Marked,
    /// Nothing there: light grey.
    Empty,
}

/// A heat map: columns left to right, rows bottom to top, a title, axis
/// labels, the columns' and rows' labels as ticks, and a colour bar from
/// dark blue (low) to yellow (high) with numbered ticks and its label.
#[derive(Clone, Debug, PartialEq)]
pub struct HeatMap {
    title: String,
    x_label: String,
    y_label: String,
    colour_label: String,
    marked_label: String,
    columns: Vec<String>,
    rows: Vec<String>,
    /// Row-major, row 0 at the bottom.
    cells: Vec<Cell>,
    log: bool,
}

impl HeatMap {
    /// An empty map (every cell [`Cell::Empty`]) with these column and row
    /// labels.
    pub fn new(columns: Vec<String>, rows: Vec<String>) -> Self {
        let n = columns.len() * rows.len();
        HeatMap {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            colour_label: String::new(),
            marked_label: String::new(),
            columns,
            rows,
            cells: vec![Cell::Empty; n],
            log: false,
        }
    }

    /// The title.
    pub fn title(mut self, title: impl Into<String>) -> Self {
        self.title = title.into();
        self
    }

    /// The label under the columns, with its unit.
    pub fn x_label(mut self, label: impl Into<String>) -> Self {
        self.x_label = label.into();
        self
    }

    /// The label beside the rows, with its unit.
    pub fn y_label(mut self, label: impl Into<String>) -> Self {
        self.y_label = label.into();
        self
    }

    /// What colour means, beside the colour bar: "system RMSE (°)".
    pub fn colour_label(mut self, label: impl Into<String>) -> Self {
        self.colour_label = label.into();
        self
    }

    /// The legend of [`Cell::Marked`] cells ("diverged"), shown above the
    /// colour bar when a cell is marked.
    pub fn marked_label(mut self, label: impl Into<String>) -> Self {
        self.marked_label = label.into();
        self
    }

    /// Colours on a log scale of the values.
    pub fn log_colour(mut self, log: bool) -> Self {
        self.log = log;
        self
    }

    /// Sets the cell of `column` (from the left) and `row` (from the bottom).
    pub fn set(&mut self, column: usize, row: usize, cell: Cell) -> Result<(), PlotError> {
        if column >= self.columns.len() || row >= self.rows.len() {
            return Err(PlotError::OutsideGrid { column, row });
        }
        self.cells[row * self.columns.len() + column] = cell;
        Ok(())
    }

    /// The cell of `column` and `row`, if inside the grid.
    pub fn get(&self, column: usize, row: usize) -> Option<Cell> {
        if column >= self.columns.len() || row >= self.rows.len() {
            return None;
        }
        Some(self.cells[row * self.columns.len() + column])
    }

    /// The smallest and largest coloured value, if any.
    pub fn colour_range(&self) -> Option<Range> {
        let (lo, hi) = self
            .cells
            .iter()
            .filter_map(|c| match c {
                Cell::Value(v) if self.coloured(*v) => Some(*v),
                _ => None,
            })
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        lo.is_finite().then_some((lo, hi))
    }

    fn coloured(&self, v: f64) -> bool {
        v.is_finite() && (!self.log || v > 0.0)
    }

    /// Cell size in pixels: at least 40 × 30, the grid at least 480 × 240.
    fn cell_size(&self) -> (i32, i32) {
        let (c, r) = (self.columns.len().max(1) as i32, self.rows.len().max(1) as i32);
        ((480 / c).clamp(40, 120), (240 / r).clamp(30, 120))
    }

    fn any_marked(&self) -> bool {
        !self.marked_label.is_empty() && self.cells.contains(&Cell::Marked)
    }

    /// (left margin, top margin, grid width, grid height, image width, image height).
    fn layout(&self) -> (i32, i32, i32, i32, i32, i32) {
        let (cw, ch) = self.cell_size();
        let (gw, gh) = (cw * self.columns.len() as i32, ch * self.rows.len() as i32);
        let row_w = self.rows.iter().map(|l| text_width(l, TICK)).max().unwrap_or(0);
        let mut left = 10 + row_w + 6;
        if !self.y_label.is_empty() {
            left += (LABEL * (ASCENT + DESCENT)).round() as i32 + 8;
        }
        let mut top = 10 + (TICK / 2.0) as i32;
        if !self.title.is_empty() {
            top += ((ASCENT + DESCENT) * TITLE).round() as i32 + 6;
        }
        let mut bottom = 6 + ((ASCENT + DESCENT) * TICK).round() as i32 + 8;
        if !self.x_label.is_empty() {
            bottom += ((ASCENT + DESCENT) * LABEL).round() as i32 + 6;
        }
        let bar_labels = self
            .bar_ticks(gh)
            .major
            .iter()
            .map(|(_, l)| text_width(l, TICK))
            .max()
            .unwrap_or(0);
        let mut right = 24 + BAR_W + 4 + bar_labels + 10;
        if !self.colour_label.is_empty() {
            right += (LABEL * (ASCENT + DESCENT)).round() as i32 + 4;
        }
        if self.any_marked() {
            right = right.max(24 + BAR_W + 6 + text_width(&self.marked_label, TICK) + 10);
        }
        let width = (left + gw + right).max(text_width(&self.title, TITLE) + 20);
        (left, top, gw, gh, width, top + gh + bottom)
    }

    /// The colour bar's ticks for a bar of about `height` pixels.
    fn bar_ticks(&self, height: i32) -> ticks::Ticks {
        let Some(range) = self.colour_range() else {
            return ticks::Ticks {
                major: Vec::new(),
                minor: Vec::new(),
                factor: None,
            };
        };
        let range = if range.1 > range.0 {
            range
        } else if self.log {
            (range.0 / 2.0, range.1 * 2.0)
        } else {
            (range.0 - 0.5, range.1 + 0.5)
        };
        if self.log {
            ticks::log(range, (height / 40).clamp(2, 8) as usize)
        } else {
            ticks::linear(range, (height / 40).clamp(2, 8) as usize)
        }
    }

    /// Position on the colour scale, 0 (lowest) to 1 (highest).
    fn scale(&self, v: f64) -> f64 {
        let Some((lo, hi)) = self.colour_range() else {
            return 0.5;
        };
        let f = |x: f64| if self.log { x.log10() } else { x };
        if hi > lo {
            (f(v) - f(lo)) / (f(hi) - f(lo))
        } else {
            0.5
        }
    }

    /// Draws the map into a bitmap (its size follows from the grid and
    /// the labels).
    pub fn render_bitmap(&self) -> Result<Bitmap, PlotError> {
        let (.., w, h) = self.layout();
        canvas::render(
            w.max(canvas::MIN_SIZE.0 as i32) as u32,
            h.max(canvas::MIN_SIZE.1 as i32) as u32,
            |a| self.draw(a),
        )
    }

    /// Draws the map as a PNG file at `path`.
    pub fn render(&self, path: &Path) -> Result<(), PlotError> {
        self.render_bitmap()?.write_png(path)
    }

    fn draw(&self, area: &Area) -> DrawResult {
        let (left, top, gw, gh, w, h) = self.layout();
        let (cw, ch) = self.cell_size();
        let (right, bottom) = (left + gw, top + gh);
        let ncols = self.columns.len();
        for (i, cell) in self.cells.iter().enumerate() {
            let (c, r) = ((i % ncols.max(1)) as i32, (i / ncols.max(1)) as i32);
            let color = match cell {
                Cell::Value(v) if self.coloured(*v) => heat(self.scale(*v)),
                Cell::Marked => RED,
                _ => EMPTY,
            };
            let (x0, y0) = (left + c * cw, bottom - (r + 1) * ch);
            area.draw(&Rectangle::new(
                [(x0 + 1, y0 + 1), (x0 + cw - 1, y0 + ch - 1)],
                color.rgb().filled(),
            ))?;
        }

        // Column labels (as many as fit) and row labels.
        let widest = self
            .columns
            .iter()
            .map(|l| text_width(l, TICK))
            .max()
            .unwrap_or(0);
        let every = ((widest + 8) / cw.max(1) + 1).max(1) as usize;
        let baseline = bottom + 6 + (ASCENT * TICK).round() as i32;
        for (c, label) in self.columns.iter().enumerate().step_by(every) {
            text(
                area,
                label,
                (left + c as i32 * cw + cw / 2, baseline),
                TICK,
                Align::Center,
                INK,
            )?;
        }
        for (r, label) in self.rows.iter().enumerate() {
            let y = bottom - r as i32 * ch - ch / 2 + (CAP * TICK / 2.0).round() as i32;
            text(area, label, (left - 6, y), TICK, Align::Right, INK)?;
        }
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
        if !self.title.is_empty() {
            let baseline = 10 + (ASCENT * TITLE).round() as i32;
            text(area, &self.title, (w / 2, baseline), TITLE, Align::Center, INK)?;
        }
        self.draw_bar(area, right + 24, top, bottom)
    }

    /// The colour bar at `x` from `top` to `bottom`, its ticks, its label
    /// and, above it, the marked cells' legend.
    fn draw_bar(&self, area: &Area, x: i32, top: i32, bottom: i32) -> DrawResult {
        let mut bar_top = top;
        if self.any_marked() {
            area.draw(&Rectangle::new(
                [(x, top), (x + BAR_W, top + 14)],
                RED.rgb().filled(),
            ))?;
            let baseline = top + 7 + (CAP * TICK / 2.0).round() as i32;
            text(
                area,
                &self.marked_label,
                (x + BAR_W + 6, baseline),
                TICK,
                Align::Left,
                INK,
            )?;
            bar_top = top + 30;
        }
        let Some((lo, hi)) = self.colour_range() else {
            return Ok(());
        };
        let height = (bottom - bar_top).max(1);
        for k in 0..height {
            let t = (k as f64 + 0.5) / height as f64;
            let y = bottom - 1 - k;
            area.draw(&Rectangle::new(
                [(x, y), (x + BAR_W, y + 1)],
                heat(t).rgb().filled(),
            ))?;
        }
        area.draw(&Rectangle::new([(x, bar_top), (x + BAR_W, bottom)], INK.rgb()))?;
        let ticks = self.bar_ticks(height);
        let f = |v: f64| if self.log { v.log10() } else { v };
        let (flo, fhi) = if hi > lo {
            (f(lo), f(hi))
        } else {
            (f(lo) - 0.5, f(lo) + 0.5)
        };
        let at = |v: f64| bottom - ((f(v) - flo) / (fhi - flo) * height as f64).round() as i32;
        let mut labels_w = 0;
        for (v, label) in &ticks.major {
            let y = at(*v);
            area.draw(&PathElement::new([(x + BAR_W, y), (x + BAR_W + 4, y)], INK.rgb()))?;
            let baseline = y + (CAP * TICK / 2.0).round() as i32;
            text(area, label, (x + BAR_W + 7, baseline), TICK, Align::Left, INK)?;
            labels_w = labels_w.max(text_width(label, TICK));
        }
        for v in &ticks.minor {
            let y = at(*v);
            area.draw(&PathElement::new([(x + BAR_W, y), (x + BAR_W + 2, y)], INK.rgb()))?;
        }
        if let Some(factor) = &ticks.factor {
            text(area, factor, (x, bar_top - 6), TICK, Align::Left, INK)?;
        }
        if !self.colour_label.is_empty() {
            let baseline = x + BAR_W + 7 + labels_w + 8 + (ASCENT * LABEL).round() as i32;
            text_up(
                area,
                &self.colour_label,
                (baseline, (bar_top + bottom) / 2),
                LABEL,
                INK,
            )?;
        }
        Ok(())
    }
}

/// A colour from low (dark blue) to high (yellow) for t ∈ [0, 1].
fn heat(t: f64) -> Rgb {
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
    Rgb(
        mix(stops[i].0, stops[i + 1].0),
        mix(stops[i].1, stops[i + 1].1),
        mix(stops[i].2, stops[i + 1].2),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(n: usize) -> Vec<String> {
        (0..n).map(|i| i.to_string()).collect()
    }

    #[test]
    fn heat_runs_from_dark_blue_to_yellow_and_clamps() {
        let (low, high) = (heat(0.0), heat(1.0));
        assert!(low.2 > low.0 && low.2 > low.1);
        assert!(high.0 > high.2 && high.1 > high.2);
        let brightness = |c: Rgb| c.0 as u32 + c.1 as u32 + c.2 as u32;
        assert!(brightness(low) < brightness(heat(0.5)) && brightness(heat(0.5)) < brightness(high));
        assert_eq!(heat(-3.0), low);
        assert_eq!(heat(7.0), high);
    }

    #[test]
    fn cells_outside_the_grid_are_refused() {
        let mut map = HeatMap::new(labels(3), labels(2));
        assert!(map.set(2, 1, Cell::Marked).is_ok());
        assert_eq!(map.get(2, 1), Some(Cell::Marked));
        assert!(matches!(
            map.set(3, 0, Cell::Empty),
            Err(PlotError::OutsideGrid { column: 3, row: 0 })
        ));
        assert_eq!(map.get(0, 2), None);
    }

    #[test]
    fn the_colour_range_leaves_out_marked_and_non_positive_cells_on_a_log_scale() {
        let mut map = HeatMap::new(labels(2), labels(2)).log_colour(true);
        map.set(0, 0, Cell::Value(0.1)).unwrap();
        map.set(1, 0, Cell::Value(3.0)).unwrap();
        map.set(0, 1, Cell::Value(0.0)).unwrap();
        map.set(1, 1, Cell::Marked).unwrap();
        assert_eq!(map.colour_range(), Some((0.1, 3.0)));
        assert_eq!(HeatMap::new(labels(1), labels(1)).colour_range(), None);
    }

    #[test]
    fn lowest_and_highest_cells_take_the_ends_of_the_scale_and_marked_ones_red() {
        let mut map = HeatMap::new(labels(3), labels(1))
            .title("sweep")
            .colour_label("RMSE (°)")
            .marked_label("diverged")
            .log_colour(true);
        map.set(0, 0, Cell::Value(0.01)).unwrap();
        map.set(1, 0, Cell::Value(1.0)).unwrap();
        map.set(2, 0, Cell::Marked).unwrap();
        let b = map.render_bitmap().unwrap();
        let (left, top, gw, gh, w, h) = map.layout();
        assert_eq!((b.width as i32, b.height as i32), (w, h));
        let cw = gw / 3;
        let centre = |c: i32| {
            b.pixel((left + c * cw + cw / 2) as u32, (top + gh / 2) as u32)
                .unwrap()
        };
        assert_eq!(centre(0), heat(0.0));
        assert_eq!(centre(1), heat(1.0));
        assert_eq!(centre(2), RED);
    }
}
