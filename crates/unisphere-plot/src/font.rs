//! Text: one font, compiled into the crate, so figures render the same on a fresh machine
//! (no fontconfig, no system fonts). Public for renderers built on this crate's canvas (the
//! library's Voronoi sphere): [`ensure`], [`draw`] and [`Anchor`].
//!
//! PNG text is rasterised here with ab_glyph (exact advances, kerning and side bearings;
//! plotters' own ab_glyph path drops the side bearings and spaces letters unevenly). SVG
//! text stays `<text>` elements in family "sans-serif", sized so that the viewer's font has
//! the same em as ours.

use std::sync::OnceLock;

use ab_glyph::{point, Font, FontRef, PxScale, ScaleFont};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::FontTransform;

use super::draw::draw_err;
use super::PlotError;

/// DejaVu Sans (Bitstream Vera licence, `assets/fonts/LICENSE-DejaVu.txt`): it covers the
/// Greek letters, ℓ, ×, √, sub- and superscripts and the minus sign the figures use.
static DEJAVU_SANS: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// The family the SVG names.
const FAMILY: &str = "sans-serif";

fn font() -> Result<&'static FontRef<'static>, PlotError> {
    static FONT: OnceLock<Result<FontRef<'static>, String>> = OnceLock::new();
    FONT.get_or_init(|| {
        FontRef::try_from_slice(DEJAVU_SANS).map_err(|e| format!("DejaVuSans.ttf: {e}"))
    })
    .as_ref()
    .map_err(|e| PlotError::Font(e.clone()))
}

/// Loads the embedded font (once); a failure is a broken build, reported, not a panic.
pub fn ensure() -> Result<(), PlotError> {
    font().map(|_| ())
}

/// `size` is the line height in pixels (ascent − descent); the em is a little smaller.
fn em(f: &FontRef, size: f64) -> f64 {
    let upem = f.units_per_em().unwrap_or(2048.0) as f64;
    size * upem / f.height_unscaled() as f64
}

/// The advance width of `text` at `size`, in pixels.
pub(super) fn width(text: &str, size: f64) -> f64 {
    let Ok(f) = font() else {
        return text.chars().count() as f64 * size * 0.5;
    };
    let sf = f.as_scaled(PxScale::from(size as f32));
    let mut pen = 0.0f32;
    let mut prev = None;
    for c in text.chars() {
        let id = sf.glyph_id(c);
        if let Some(p) = prev {
            pen += sf.kern(p, id);
        }
        pen += sf.h_advance(id);
        prev = Some(id);
    }
    pen as f64
}

/// How a label sits on its anchor point.
#[derive(Clone, Copy)]
pub struct Anchor {
    pub h: HPos,
    pub v: VPos,
    /// Reads upwards (a y-axis label).
    pub up: bool,
}

impl Anchor {
    pub const fn new(h: HPos, v: VPos) -> Self {
        Anchor { h, v, up: false }
    }
}

/// Draws `text` with its anchor at `pos` (pixels of `area`): rasterised for a bitmap
/// (`raster`), as an SVG `<text>` element otherwise.
#[allow(clippy::too_many_arguments)]
pub fn draw<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    raster: bool,
    text: &str,
    size: f64,
    pos: (f64, f64),
    a: Anchor,
    colour: RGBColor,
) -> Result<(), PlotError> {
    if text.is_empty() {
        return Ok(());
    }
    let f = font()?;
    let em = em(f, size);
    let origin = (pos.0.round() as i32, pos.1.round() as i32);
    if !raster {
        // plotters writes font-size = size / 1.24 and places the anchors with dy.
        let style = TextStyle::from((FAMILY, em * 1.24).into_font())
            .color(&colour)
            .pos(Pos::new(a.h, a.v))
            .transform(if a.up {
                FontTransform::Rotate270
            } else {
                FontTransform::None
            });
        return area.draw_text(text, &style, origin).map_err(draw_err);
    }
    let sf = f.as_scaled(PxScale::from(size as f32));
    let w = width(text, size);
    let dx = match a.h {
        HPos::Left => 0.0,
        HPos::Center => -w / 2.0,
        HPos::Right => -w,
    };
    // The same baselines as the SVG's dy: caps hang from Top, sit centred on Center,
    // descenders end at Bottom.
    let baseline = match a.v {
        VPos::Top => 0.76 * em,
        VPos::Center => 0.36 * em,
        VPos::Bottom => -0.24 * em,
    };
    let mut pixels: Vec<((i32, i32), f32)> = Vec::new();
    let mut pen = 0.0f32;
    let mut prev = None;
    for c in text.chars() {
        let id = sf.glyph_id(c);
        if let Some(p) = prev {
            pen += sf.kern(p, id);
        }
        let glyph = id.with_scale_and_position(sf.scale(), point(dx as f32 + pen, baseline as f32));
        if let Some(outline) = f.outline_glyph(glyph) {
            let b = outline.px_bounds();
            outline.draw(|x, y, cov| {
                if cov > 0.02 {
                    let (fx, fy) = ((b.min.x + x as f32) as i32, (b.min.y + y as f32) as i32);
                    let (rx, ry) = if a.up { (fy, -fx) } else { (fx, fy) };
                    pixels.push(((origin.0 + rx, origin.1 + ry), cov.min(1.0)));
                }
            });
        }
        pen += sf.h_advance(id);
        prev = Some(id);
    }
    for (p, cov) in pixels {
        area.draw_pixel(p, &colour.mix(cov as f64))
            .map_err(draw_err)?;
    }
    Ok(())
}
