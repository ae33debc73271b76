//! unisphere's figure engine: line, point and histogram panels in grids, with insets, error
//! bars, log axes, reference lines and colour bars, written as PNG or SVG.
//!
//! The data side builds a [`Figure`] (panels of [`Layer`]s) and calls [`render_bytes`] (or
//! [`render_with`], which checks the path first and hands the bytes to a writer); this crate
//! owns every pixel decision: ranges, ticks, colours, legends, layout. It knows nothing of
//! points, sweeps or fits: the `unisphere` library builds its figures (and its Voronoi
//! spheres, on [`plotters`], [`font`] and [`encode_png`]) on top of it, and its
//! `report::plot::render` writes files atomically.
//!
//! ```no_run
//! use unisphere_plot::{render_with, Figure, Layer, Mark, Panel, Scale, Series};
//! let n: Vec<f64> = (1..=20).map(|k| 100.0 * k as f64).collect();
//! let std: Vec<f64> = n.iter().map(|n| 0.02 + 0.5 / n.sqrt()).collect();
//! let mut panel = Panel::new("STD/mean vs N", "N", "STD/mean");
//! panel.x_scale = Scale::Log;
//! panel.layers.push(Layer::Series(Series::new("V3, α = 7", n, std, Mark::LinePoints)));
//! let fig = Figure::new("finite-N effect", vec![panel]);
//! render_with(&fig, "fig.png".as_ref(), |path, bytes| std::fs::write(path, bytes)).unwrap();
//! ```
//!
//! # What the renderer promises
//! - **Formats** from the extension: `.png` (RGB, the figure's `size` in pixels) or `.svg`
//!   (text as `<text>` elements, so labels stay searchable). [`render_with`] checks the
//!   extension and that the folder exists before drawing; where the bytes go (and whether
//!   atomically) is its writer's business.
//! - **Text** uses DejaVu Sans, embedded in the crate (`assets/fonts/`): no system fonts.
//!   PNG text is rasterised from it with ab_glyph; SVG text is `<text>` in "sans-serif"
//!   at the same em size, so any viewer shows it (and it can be searched and tested).
//! - **Data are never a reason to panic.** NaN and ±∞ are skipped (a line breaks there),
//!   as are values ≤ 0 on a log axis; empty series, empty panels, single points and
//!   all-equal values (zero range) draw a sensible frame. Only structural mistakes are errors
//!   ([`PlotError::Input`]): x and y of different lengths, histogram edges that do not number
//!   counts + 1, an explicit range that is empty or not positive on a log axis, no columns.
//! - **Ranges** are the data's (padded a little) unless `x_range` / `y_range` fix them; the
//!   automatic y range only looks at points inside the x range, so a zoomed inset scales its
//!   y axis to what it shows. Histograms on a linear axis start at 0.
//! - **Ticks**: plain decimals, switching to `a×10ᵏ` for very large or small values; log axes
//!   show decades as `10ᵏ` (plain `1, 2, 5…` when the range spans less than two decades).
//! - **Colours** come from a colour-blind-safe palette (Okabe–Ito, 10 slots), one per label
//!   across the whole figure, so a series keeps its colour in every panel. `colour: Some(k)`
//!   picks slot k instead (e.g. "before" and "after" of one potential in one colour with
//!   different marks); it also claims the slot, so automatic colours avoid it. Markers
//!   change shape with the slot, so series differ in greyscale too.
//! - **Legends** list every labelled layer (empty label: not listed). A legend goes into a
//!   corner of the plot where it covers no data (measured on samples of the drawn ink);
//!   when every corner would cover some, it goes outside, right of the axes, which shrink
//!   to make room. To show one legend for a grid, label the layers of one panel only.
//! - **Colour bars**: series with a `shade` take their colour from the continuous map
//!   ([`colour_map`], viridis, from `unisphere-palette`, which the library's viewer shares)
//!   and the panel's [`ColourBar`] (right of the axes) says what the colours mean; they are
//!   not listed in the legend. Past ~10 series of one ordered quantity the palette would
//!   repeat: use shades.
//! - **Insets** sit in a corner of their parent's plot area, sized as fractions of it.
//!
//! # Refinements of the first sketch of this API
//! `Series`, `Bars` and `Layer::HLine` carry `colour: Option<usize>` (palette slot);
//! `Inset` has `corner`, `width`, `height`; [`render_bytes`] renders into memory.
//! Constructors (`Series::new`, `Bars::uniform`, `Layer::hline`, `Panel::new`,
//! `Inset::new`, `Figure::new`) fill in the defaults.

mod axis;
mod draw;
mod error;
pub mod font;

use std::path::{Path, PathBuf};

pub use draw::draw_err;
pub use error::PlotError;
pub use unisphere_palette::colour_map;
/// The canvas, and the PNG codec, for renderers built on this crate (the same versions).
pub use {plotters, png};

/// How an axis maps values: evenly, or by decades.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scale {
    #[default]
    Linear,
    /// Values ≤ 0 cannot be shown and are skipped.
    Log,
}

/// How a series is drawn. Colours are assigned per label (see the module notes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mark {
    /// A solid line through the points, in order; NaN breaks it.
    #[default]
    Line,
    /// A dashed line: reference laws and fitted curves.
    Dashed,
    /// Markers only: measurements.
    Points,
    /// Markers joined by a solid line.
    LinePoints,
}

/// One curve or set of points. `y_err`, when given, is a symmetric error bar (±) per point.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    pub label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub y_err: Option<Vec<f64>>,
    pub mark: Mark,
    /// Palette slot; `None` gives each new label the next free colour.
    pub colour: Option<usize>,
    /// A position in [0, 1] on the continuous colour map ([`colour_map`]): the series takes
    /// that colour (the slot still picks its marker) and stays out of the legend, which the
    /// panel's [`ColourBar`] replaces. For many series of one ordered quantity (N, α).
    pub shade: Option<f64>,
}

impl Series {
    pub fn new(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>, mark: Mark) -> Self {
        Series {
            label: label.into(),
            x,
            y,
            y_err: None,
            mark,
            colour: None,
            shade: None,
        }
    }

    /// The same series coloured at `t` ∈ [0, 1] of the continuous colour map.
    pub fn with_shade(mut self, t: f64) -> Self {
        self.shade = Some(t);
        self
    }

    /// The same series with error bars.
    pub fn with_err(mut self, y_err: Vec<f64>) -> Self {
        self.y_err = Some(y_err);
        self
    }

    /// The same series in palette slot `slot`.
    pub fn with_colour(mut self, slot: usize) -> Self {
        self.colour = Some(slot);
        self
    }
}

/// One histogram: `counts[i]` points in `[edges[i], edges[i+1])`. Counts, not densities.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Bars {
    pub label: String,
    /// Bin edges, one more than `counts`.
    pub edges: Vec<f64>,
    pub counts: Vec<f64>,
    /// Palette slot; `None` gives each new label the next free colour.
    pub colour: Option<usize>,
}

impl Bars {
    pub fn new(label: impl Into<String>, edges: Vec<f64>, counts: Vec<f64>) -> Self {
        Bars {
            label: label.into(),
            edges,
            counts,
            colour: None,
        }
    }

    /// Equal bins of width `(hi − lo) / counts.len()` over `[lo, hi]`.
    pub fn uniform(label: impl Into<String>, lo: f64, hi: f64, counts: Vec<f64>) -> Self {
        let n = counts.len().max(1);
        let edges = (0..=counts.len())
            .map(|i| lo + (hi - lo) * i as f64 / n as f64)
            .collect();
        Bars::new(label, edges, counts)
    }
}

/// What a panel draws, in order (later layers on top).
#[derive(Debug, Clone, PartialEq)]
pub enum Layer {
    Series(Series),
    /// Several histograms, overlaid (translucent, with outlines) or, when `stacked`, each on
    /// top of the previous ones bin by bin (all `Bars` must then share their edges).
    Histogram {
        bars: Vec<Bars>,
        stacked: bool,
    },
    /// A horizontal reference line across the panel (dotted), e.g. an unperturbed value.
    HLine {
        y: f64,
        label: String,
        colour: Option<usize>,
    },
}

impl Layer {
    /// A reference line with the label's automatic colour.
    pub fn hline(y: f64, label: impl Into<String>) -> Self {
        Layer::HLine {
            y,
            label: label.into(),
            colour: None,
        }
    }
}

/// A corner of a plot area, or the middle of its left or right edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Corner {
    #[default]
    UpperRight,
    UpperLeft,
    LowerRight,
    LowerLeft,
    /// Halfway up the right edge.
    Right,
    /// Halfway up the left edge.
    Left,
}

/// A small panel drawn inside its parent's plot area: in `corner`, `width` × `height` as
/// fractions (0, 1] of that area, e.g. S(ℓ) for ℓ ≤ 100 in the corner of the full S(ℓ).
#[derive(Debug, Clone, PartialEq)]
pub struct Inset {
    pub panel: Box<Panel>,
    pub corner: Corner,
    pub width: f64,
    pub height: f64,
}

impl Inset {
    /// An inset taking 45 % × 45 % of the parent's upper-right corner.
    pub fn new(panel: Panel) -> Self {
        Inset {
            panel: Box::new(panel),
            corner: Corner::UpperRight,
            width: 0.45,
            height: 0.45,
        }
    }
}

/// One set of axes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_scale: Scale,
    pub y_scale: Scale,
    /// Fixed range (lo < hi, both > 0 on a log axis); `None`: from the data.
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
    pub layers: Vec<Layer>,
    pub inset: Option<Inset>,
    /// A colour bar right of the axes, for series with a `shade`.
    pub colour_bar: Option<ColourBar>,
}

/// What the shades of a panel's series mean: `lo` at 0, `hi` at 1, on `scale`.
#[derive(Debug, Clone, PartialEq)]
pub struct ColourBar {
    pub label: String,
    pub lo: f64,
    pub hi: f64,
    pub scale: Scale,
}

impl ColourBar {
    /// The shade of `v` on this bar (0 at `lo`, 1 at `hi`).
    pub fn shade(&self, v: f64) -> f64 {
        let f = |x: f64| match self.scale {
            Scale::Linear => x,
            Scale::Log => x.max(f64::MIN_POSITIVE).ln(),
        };
        let (a, b) = (f(self.lo), f(self.hi));
        if b == a {
            0.5
        } else {
            ((f(v) - a) / (b - a)).clamp(0.0, 1.0)
        }
    }
}

impl Panel {
    /// A linear, automatically ranged panel with no layers yet.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Panel {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Panel::default()
        }
    }
}

/// Panels in a grid, `columns` wide, filled row by row; `size` is the whole image in pixels
/// (SVG: user units).
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub title: String,
    pub panels: Vec<Panel>,
    pub columns: usize,
    pub size: (u32, u32),
}

impl Figure {
    /// One column per panel up to two, 640 × 480 pixels per panel.
    pub fn new(title: impl Into<String>, panels: Vec<Panel>) -> Self {
        let columns = panels.len().clamp(1, 2);
        let rows = panels.len().div_ceil(columns).max(1);
        Figure {
            title: title.into(),
            panels,
            columns,
            size: (640 * columns as u32, 480 * rows as u32 + 40),
        }
    }
}

/// An output format, from a file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Png,
    Svg,
}

impl Format {
    /// `.png` or `.svg` (any case); anything else is an error that says so.
    pub fn from_path(path: &Path) -> Result<Format, PlotError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("png") => Ok(Format::Png),
            Some("svg") => Ok(Format::Svg),
            _ => Err(PlotError::Format { path: path.into() }),
        }
    }
}

/// Draws `fig` into `path` through `write` (given the path and the file's bytes); the format
/// comes from the extension (.png / .svg), which is checked, as is the folder's existence,
/// before any drawing. A failed write is [`PlotError::Write`].
pub fn render_with(
    fig: &Figure,
    path: &Path,
    write: impl FnOnce(&Path, &[u8]) -> std::io::Result<()>,
) -> Result<(), PlotError> {
    let format = Format::from_path(path)?;
    check_folder(path)?;
    let bytes = render_bytes(fig, format)?;
    write(path, &bytes).map_err(|e| PlotError::write(path, e))
}

/// Draws `fig` into memory: the bytes of a PNG file, or an SVG document's UTF-8 text.
pub fn render_bytes(fig: &Figure, format: Format) -> Result<Vec<u8>, PlotError> {
    draw::check_figure(fig)?;
    font::ensure()?;
    match format {
        Format::Png => {
            let (w, h) = fig.size;
            let mut rgb = vec![255u8; w as usize * h as usize * 3];
            {
                use plotters::prelude::*;
                let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
                draw::figure(&root, fig, true)?;
                root.present().map_err(draw::draw_err)?;
            }
            encode_png(&rgb, w, h, png::ColorType::Rgb)
        }
        Format::Svg => {
            let mut text = String::new();
            {
                use plotters::prelude::*;
                let root = SVGBackend::with_string(&mut text, fig.size).into_drawing_area();
                draw::figure(&root, fig, false)?;
                root.present().map_err(draw::draw_err)?;
            }
            Ok(text.into_bytes())
        }
    }
}

/// A folder that does not exist is named in the error, before any drawing is done.
pub fn check_folder(path: &Path) -> Result<(), PlotError> {
    let folder = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if folder.is_dir() {
        Ok(())
    } else {
        Err(PlotError::MissingFolder {
            path: path.into(),
            folder,
        })
    }
}

/// PNG bytes of an 8-bit RGB or RGBA image.
pub fn encode_png(
    data: &[u8],
    w: u32,
    h: u32,
    colour: png::ColorType,
) -> Result<Vec<u8>, PlotError> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(colour);
    enc.set_depth(png::BitDepth::Eight);
    let result = enc
        .write_header()
        .and_then(|mut writer| writer.write_image_data(data));
    result.map_err(|e| PlotError::Draw(format!("PNG encoding failed: {e}")))?;
    Ok(out)
}
