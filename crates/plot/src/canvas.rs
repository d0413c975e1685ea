//! The pixel side: the bundled font, text placed by its baseline, the RGB
//! buffer and its PNG encoding.

use std::fmt;
use std::path::Path;
use std::sync::OnceLock;

use ab_glyph::{Font, FontRef, GlyphId, OutlinedGlyph, PxScale, ScaleFont, point};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{PlotError, Rgb};

/// DejaVu Sans 2.37 (fonts/LICENSE-DejaVu.txt).
static DEJAVU_SANS: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

/// The backend's error type.
type BackendError = <BitMapBackend<'static> as DrawingBackend>::ErrorType;

/// The drawing area of a plot.
pub(crate) type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// What drawing returns.
pub(crate) type DrawResult = Result<(), DrawingAreaErrorKind<BackendError>>;

/// The drawing backend failed (a shape, a pixel); opaque, with the
/// backend's message.
#[derive(Debug)]
pub struct DrawError(DrawingAreaErrorKind<BackendError>);

impl fmt::Display for DrawError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

impl std::error::Error for DrawError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.0)
    }
}

/// The bundled font, parsed once; `None` if its bytes do not parse.
fn font() -> Option<&'static FontRef<'static>> {
    static FONT: OnceLock<Option<FontRef<'static>>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(DEJAVU_SANS).ok())
        .as_ref()
}

/// Height above the baseline of capitals, as a fraction of the em.
pub(crate) const CAP: f64 = 0.73;
/// Height above the baseline of the tallest glyphs (accents, superscripts).
pub(crate) const ASCENT: f64 = 0.93;
/// Depth below the baseline of descenders.
pub(crate) const DESCENT: f64 = 0.24;

/// The glyphs of `s` at `size` (pixels per em) on a baseline at y = 0
/// from x = 0, kerned, and the advance width.
fn layout(s: &str, size: f64) -> (Vec<OutlinedGlyph>, f32) {
    let Some(font) = font() else {
        return (Vec::new(), 0.0);
    };
    let em = font.units_per_em().unwrap_or(2048.0);
    let scale = PxScale::from(size as f32 * font.height_unscaled() / em);
    let scaled = font.as_scaled(scale);
    let (mut pen, mut prev): (f32, Option<GlyphId>) = (0.0, None);
    let mut glyphs = Vec::new();
    for c in s.chars() {
        let id = scaled.glyph_id(c);
        if let Some(p) = prev {
            pen += scaled.kern(p, id);
        }
        if let Some(g) = font.outline_glyph(id.with_scale_and_position(scale, point(pen, 0.0))) {
            glyphs.push(g);
        }
        pen += scaled.h_advance(id);
        prev = Some(id);
    }
    (glyphs, pen)
}

/// Width in pixels of `text` at `size`.
pub(crate) fn text_width(text: &str, size: f64) -> i32 {
    layout(text, size).1.ceil() as i32
}

/// Horizontal alignment of a text on its anchor.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Align {
    Left,
    Center,
    Right,
}

/// Draws the glyphs of `s`, mapping a glyph pixel (x along the text, y
/// down from the baseline) to the image by `to`, blended by coverage.
fn draw_glyphs(
    area: &Area,
    s: &str,
    size: f64,
    color: Rgb,
    to: impl Fn(i32, i32) -> (i32, i32),
) -> DrawResult {
    let mut result = Ok(());
    for g in layout(s, size).0 {
        let b = g.px_bounds();
        let (x0, y0) = (b.min.x as i32, b.min.y as i32);
        g.draw(|x, y, coverage| {
            if result.is_ok() && coverage > 0.0 {
                let at = to(x0 + x as i32, y0 + y as i32);
                result = area.draw_pixel(at, &color.rgb().mix(coverage.min(1.0) as f64));
            }
        });
    }
    result
}

/// Draws `text` with its baseline at `y`, aligned on `x`.
pub(crate) fn text(
    area: &Area,
    s: &str,
    (x, y): (i32, i32),
    size: f64,
    align: Align,
    color: Rgb,
) -> DrawResult {
    let w = text_width(s, size);
    let left = match align {
        Align::Left => x,
        Align::Center => x - w / 2,
        Align::Right => x - w,
    };
    draw_glyphs(area, s, size, color, |gx, gy| (left + gx, y + gy))
}

/// Draws `text` reading upwards, centred on `y`, with its baseline at `x`
/// (the letters stand left of it).
pub(crate) fn text_up(area: &Area, s: &str, (x, y): (i32, i32), size: f64, color: Rgb) -> DrawResult {
    let start = y + text_width(s, size) / 2;
    draw_glyphs(area, s, size, color, |gx, gy| (x + gy, start - gx))
}

/// An RGB image, 3 bytes per pixel, rows top to bottom.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Bitmap {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width × height × 3` bytes.
    pub rgb: Vec<u8>,
}

impl Bitmap {
    /// The pixel at (`x`, `y`), if inside.
    pub fn pixel(&self, x: u32, y: u32) -> Option<Rgb> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = 3 * (y as usize * self.width as usize + x as usize);
        Some(Rgb(self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]))
    }

    /// The image as PNG bytes.
    pub fn to_png(&self) -> Result<Vec<u8>, PlotError> {
        let mut out = Vec::new();
        let mut encoder = png::Encoder::new(&mut out, self.width, self.height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Best);
        let mut writer = encoder.write_header().map_err(|_| PlotError::Encode)?;
        writer
            .write_image_data(&self.rgb)
            .map_err(|_| PlotError::Encode)?;
        writer.finish().map_err(|_| PlotError::Encode)?;
        Ok(out)
    }

    /// Writes the image as a PNG file at `path`.
    pub fn write_png(&self, path: &Path) -> Result<(), PlotError> {
        let bytes = self.to_png()?;
        std::fs::write(path, bytes).map_err(|source| PlotError::Io {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// Smallest image a plot draws into.
pub(crate) const MIN_SIZE: (u32, u32) = (240, 160);

/// A white `width × height` image with `draw` applied.
pub(crate) fn render(
    width: u32,
    height: u32,
    draw: impl FnOnce(&Area) -> DrawResult,
) -> Result<Bitmap, PlotError> {
    if width < MIN_SIZE.0 || height < MIN_SIZE.1 || width > 20_000 || height > 20_000 {
        return Err(PlotError::Size { width, height });
    }
    if font().is_none() {
        return Err(PlotError::Font);
    }
    let mut rgb = vec![255u8; 3 * width as usize * height as usize];
    {
        let area = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        draw(&area).map_err(|e| PlotError::Draw(DrawError(e)))?;
        area.present().map_err(|e| PlotError::Draw(DrawError(e)))?;
    }
    Ok(Bitmap { width, height, rgb })
}
