//! The report's figures: each a file name and a line plot or heat map of
//! `rtarm-plot` (title, axes with units, legend or colour bar), rendered
//! into a file the caller picks.

use std::path::Path;

pub use rtarm_plot::{HeatMap, LinePlot, PlotError};

/// What a figure draws.
#[derive(Clone, Debug)]
pub enum Figure {
    /// Curves against a common axis.
    Line(LinePlot),
    /// A grid of values (the Φ × l sweep).
    Heat(HeatMap),
}

/// A named figure, rendered by [`Plot::render`].
#[derive(Clone, Debug)]
pub struct Plot {
    /// File name the report links to (e.g. `seed001_rmse.png`).
    pub file_name: &'static str,
    /// What to draw.
    pub figure: Figure,
}

impl Plot {
    /// Draws the figure as a PNG at `path` (line plots 800 × 450; the heat
    /// map's size follows from its grid).
    pub fn render(&self, path: &Path) -> Result<(), PlotError> {
        match &self.figure {
            Figure::Line(p) => p.render(path),
            Figure::Heat(h) => h.render(path),
        }
    }
}
