//! rtarm-plot: line plots and heat maps rendered to PNG, with a title,
//! axis labels, numbered ticks and a legend (line plots) or a colour bar
//! (heat maps). Text is drawn in DejaVu Sans, compiled into the library
//! (`fonts/`), so no system font, fontconfig or freetype is needed.
//!
//! - [`LinePlot`]: named [`Series`] against a common x axis, linear or
//!   log-scale y; small numbers are labelled as mantissas with a common
//!   ×10ᵏ (errors of 1e-4 rad read −4, −2, 0, 2, 4 and ×10⁻⁴).
//! - [`HeatMap`]: a grid of [`Cell`]s with labelled rows and columns and a
//!   colour bar saying what colour means.
//!
//! Rendering is deterministic: the same plot gives the same bytes.
//!
//! ```
//! use rtarm_plot::{LinePlot, Series};
//!
//! let t: Vec<f64> = (0..100).map(|i| i as f64 * 0.01).collect();
//! let e: Vec<f64> = t.iter().map(|t| 3e-4 * (6.0 * t).sin()).collect();
//! let plot = LinePlot::new()
//!     .title("Joint 2 error")
//!     .x_label("time (s)")
//!     .y_label("error (rad)")
//!     .series(Series::new("CT", t, e));
//! let image = plot.render_bitmap()?;
//! assert_eq!((image.width, image.height), (800, 450));
//! # let path = std::env::temp_dir().join(format!("rtarm-plot-doc-{}.png", std::process::id()));
//! plot.render(&path)?;
//! # std::fs::remove_file(&path).ok();
//! # Ok::<(), rtarm_plot::PlotError>(())
//! ```

#![deny(missing_docs)]

mod canvas;
mod heat;
mod line;
mod ticks;

use std::fmt;
use std::path::PathBuf;

pub use canvas::{Bitmap, DrawError};
pub use heat::{Cell, HeatMap};
pub use line::{LinePlot, Series};
pub use ticks::Range;

/// A colour, 8 bits per channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    fn rgb(self) -> plotters::style::RGBColor {
        plotters::style::RGBColor(self.0, self.1, self.2)
    }
}

/// Blue of the palette.
pub const BLUE: Rgb = Rgb(31, 119, 180);
/// Orange of the palette.
pub const ORANGE: Rgb = Rgb(255, 127, 14);
/// Green of the palette.
pub const GREEN: Rgb = Rgb(44, 160, 44);
/// Red of the palette.
pub const RED: Rgb = Rgb(214, 39, 40);
/// Purple of the palette.
pub const PURPLE: Rgb = Rgb(148, 103, 189);
/// Brown of the palette.
pub const BROWN: Rgb = Rgb(140, 86, 75);
/// Pink of the palette.
pub const PINK: Rgb = Rgb(227, 119, 194);
/// Grey of the palette.
pub const GREY: Rgb = Rgb(127, 127, 127);

/// The colours series get in order when they name none (then again from
/// the start).
pub const PALETTE: [Rgb; 8] = [BLUE, ORANGE, GREEN, RED, PURPLE, BROWN, PINK, GREY];

/// Why a plot could not be rendered or written.
#[derive(Debug)]
#[non_exhaustive]
pub enum PlotError {
    /// The bundled font did not load (a broken build).
    Font,
    /// The image size is outside 240 × 160 … 20000 × 20000 pixels.
    Size {
        /// Asked width.
        width: u32,
        /// Asked height.
        height: u32,
    },
    /// A series has not as many x as y values.
    LengthMismatch {
        /// Index of the series, in the order added.
        series: usize,
        /// Number of x values.
        x: usize,
        /// Number of y values.
        y: usize,
    },
    /// A heat map cell outside its grid.
    OutsideGrid {
        /// Column asked.
        column: usize,
        /// Row asked.
        row: usize,
    },
    /// Drawing failed.
    Draw(DrawError),
    /// PNG encoding failed.
    Encode,
    /// The file could not be written.
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlotError::Font => f.write_str("the bundled font does not load"),
            PlotError::Size { width, height } => {
                write!(
                    f,
                    "image size {width} × {height} outside 240 × 160 … 20000 × 20000"
                )
            }
            PlotError::LengthMismatch { series, x, y } => {
                write!(f, "series {} has {x} x values and {y} y values", series + 1)
            }
            PlotError::OutsideGrid { column, row } => {
                write!(f, "cell ({column}, {row}) is outside the heat map's grid")
            }
            PlotError::Draw(e) => write!(f, "drawing failed: {e}"),
            PlotError::Encode => f.write_str("PNG encoding failed"),
            PlotError::Io { path, source } => write!(f, "cannot write {}: {source}", path.display()),
        }
    }
}

impl std::error::Error for PlotError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            PlotError::Draw(e) => Some(e),
            PlotError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}
