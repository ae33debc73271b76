//! Drawing a [`Figure`] on any plotters backend. The panel's frame, ticks, legend and insets
//! are laid out here in pixels; data are mapped by [`Frame`] and clipped to the axes before
//! they reach plotters, so nothing is drawn outside a panel whatever the values.

use std::collections::HashMap;

use plotters::coord::Shift;
use plotters::drawing::DrawingAreaErrorKind;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::axis::{self, fwd, Axis, Ticks};
use super::font::{self, Anchor};
use super::{Bars, ColourBar, Corner, Figure, Layer, Mark, Panel, PlotError, Scale, Series};

type Area<DB> = DrawingArea<DB, Shift>;
type Px = (f64, f64);

/// A canvas failure as a [`PlotError::Draw`].
pub fn draw_err<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> PlotError {
    PlotError::Draw(e.to_string())
}

/// The figure sizes we draw: big enough for one readable panel, small enough for memory.
const MIN_SIZE: u32 = 64;
const MAX_SIZE: u32 = 16384;

/// Colour-blind-safe (Okabe–Ito, yellow darkened for white paper), then two extras.
const PALETTE: [RGBColor; 10] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(230, 159, 0),   // orange
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(0, 0, 0),       // black
    RGBColor(170, 150, 0),   // dark yellow
    RGBColor(127, 127, 127), // grey
    RGBColor(140, 86, 75),   // brown
];

const INK: RGBColor = RGBColor(30, 30, 30);
const GRID: RGBColor = RGBColor(225, 225, 225);
const GRID_MINOR: RGBColor = RGBColor(242, 242, 242);

fn colour(slot: usize) -> RGBColor {
    PALETTE[slot % PALETTE.len()]
}

/// A series' colour: its shade on the continuous map, else its palette slot.
fn series_colour(sr: &Series, slot: usize) -> RGBColor {
    match sr.shade {
        Some(t) => {
            let [r, g, b] = super::colour_map(t);
            RGBColor(r, g, b)
        }
        None => colour(slot),
    }
}

// ---------------------------------------------------------------------------------------
// Validation: structural mistakes are errors, odd values are not.

pub(super) fn check_figure(fig: &Figure) -> Result<(), PlotError> {
    if fig.columns == 0 {
        return Err(PlotError::input(
            "figure",
            "columns is 0; give at least 1 column",
        ));
    }
    let (w, h) = fig.size;
    if !(MIN_SIZE..=MAX_SIZE).contains(&w) || !(MIN_SIZE..=MAX_SIZE).contains(&h) {
        return Err(PlotError::input(
            "figure",
            format!("size {w} × {h} pixels is outside {MIN_SIZE} … {MAX_SIZE} per side"),
        ));
    }
    for (i, p) in fig.panels.iter().enumerate() {
        check_panel(p, &format!("panel {} \"{}\"", i + 1, p.title))?;
    }
    Ok(())
}

fn check_panel(p: &Panel, place: &str) -> Result<(), PlotError> {
    for (name, scale, range) in [("x", p.x_scale, p.x_range), ("y", p.y_scale, p.y_range)] {
        if let Some(r) = range {
            axis::fixed_range(scale, r)
                .map_err(|m| PlotError::input(place, format!("{name}_range: {m}")))?;
        }
    }
    for layer in &p.layers {
        match layer {
            Layer::Series(s) => {
                let here = || format!("{place}, series \"{}\"", s.label);
                if s.x.len() != s.y.len() {
                    return Err(PlotError::input(
                        here(),
                        format!(
                            "{} x values but {} y values; give one y per x",
                            s.x.len(),
                            s.y.len()
                        ),
                    ));
                }
                if let Some(e) = &s.y_err {
                    if e.len() != s.y.len() {
                        return Err(PlotError::input(
                            here(),
                            format!(
                                "{} error bars for {} points; give one per point (NaN for none)",
                                e.len(),
                                s.y.len()
                            ),
                        ));
                    }
                }
            }
            Layer::Histogram { bars, stacked } => {
                for b in bars {
                    if b.edges.len() != b.counts.len() + 1 {
                        return Err(PlotError::input(
                            format!("{place}, histogram \"{}\"", b.label),
                            format!(
                                "{} edges for {} counts; give counts + 1 edges",
                                b.edges.len(),
                                b.counts.len()
                            ),
                        ));
                    }
                }
                if *stacked {
                    let same = |a: &Bars, b: &Bars| {
                        a.edges.len() == b.edges.len()
                            && a.edges
                                .iter()
                                .zip(&b.edges)
                                .all(|(x, y)| x.to_bits() == y.to_bits())
                    };
                    if let Some(b) = bars.iter().find(|b| !same(b, &bars[0])) {
                        return Err(PlotError::input(
                            format!("{place}, stacked histogram \"{}\"", b.label),
                            format!(
                                "its edges differ from those of \"{}\"; stacked bars must share their edges",
                                bars[0].label
                            ),
                        ));
                    }
                }
            }
            Layer::HLine { .. } => {}
        }
    }
    if let Some(inset) = &p.inset {
        let ok = |f: f64| f.is_finite() && f > 0.0 && f <= 1.0;
        if !ok(inset.width) || !ok(inset.height) {
            return Err(PlotError::input(
                format!("{place}, inset"),
                format!(
                    "width {} and height {} must be fractions in (0, 1] of the parent's plot area",
                    inset.width, inset.height
                ),
            ));
        }
        check_panel(&inset.panel, &format!("{place}, inset"))?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Colours: one per label across the figure.

/// Palette slots by label. A fixed slot also claims its label, and automatic labels skip
/// the slots taken, so fixed and automatic colours can be mixed without clashing.
#[derive(Default)]
struct Colours {
    by_label: HashMap<String, usize>,
    taken: Vec<usize>,
    next: usize,
}

impl Colours {
    fn slot(&mut self, label: &str, fixed: Option<usize>) -> usize {
        if let Some(k) = fixed {
            if !label.is_empty() {
                self.by_label.entry(label.to_string()).or_insert(k);
            }
            self.taken.push(k % PALETTE.len());
            return k;
        }
        if let Some(&k) = self.by_label.get(label) {
            return k;
        }
        // The next slot no one has claimed (once all are, colours repeat).
        let free = (0..PALETTE.len())
            .map(|d| (self.next + d) % PALETTE.len())
            .find(|k| !self.taken.contains(k))
            .unwrap_or(self.next % PALETTE.len());
        self.next = free + 1;
        self.taken.push(free);
        if !label.is_empty() {
            self.by_label.insert(label.to_string(), free);
        }
        free
    }
}

/// A layer with its colours resolved.
enum Item<'a> {
    Series(&'a Series, usize),
    Hist(Vec<(&'a Bars, usize)>, bool),
    HLine(f64, &'a str, usize),
}

fn items<'a>(p: &'a Panel, colours: &mut Colours) -> Vec<Item<'a>> {
    p.layers
        .iter()
        .map(|l| match l {
            Layer::Series(s) => Item::Series(s, colours.slot(&s.label, s.colour)),
            Layer::Histogram { bars, stacked } => Item::Hist(
                bars.iter()
                    .map(|b| (b, colours.slot(&b.label, b.colour)))
                    .collect(),
                *stacked,
            ),
            Layer::HLine { y, label, colour } => {
                Item::HLine(*y, label, colours.slot(label, *colour))
            }
        })
        .collect()
}

// ---------------------------------------------------------------------------------------
// Sizes of text and strokes, from the space a panel has.

#[derive(Clone, Copy)]
struct Style {
    /// Text rasterised into a bitmap (PNG) rather than written as SVG text.
    raster: bool,
    tick: f64,
    desc: f64,
    title: f64,
    legend: f64,
    line: u32,
}

impl Style {
    fn for_cell(w: f64, h: f64, raster: bool) -> Style {
        let tick = (w.min(h * 1.3) / 32.0).clamp(9.0, 22.0);
        Style {
            raster,
            tick,
            desc: tick * 1.12,
            title: tick * 1.25,
            legend: tick * 0.95,
            line: (tick / 7.0).round().max(1.0) as u32,
        }
    }

    fn scaled(self, f: f64) -> Style {
        Style {
            raster: self.raster,
            tick: (self.tick * f).max(8.0),
            desc: (self.desc * f).max(8.0),
            title: (self.title * f).max(8.0),
            legend: (self.legend * f).max(8.0),
            line: self.line,
        }
    }
}

fn text<DB: DrawingBackend>(
    area: &Area<DB>,
    s: Style,
    t: &str,
    size: f64,
    pos: Px,
    a: Anchor,
) -> Result<(), PlotError> {
    font::draw(area, s.raster, t, size, pos, a, INK)
}

fn ip((x, y): Px) -> (i32, i32) {
    (x.round() as i32, y.round() as i32)
}

// ---------------------------------------------------------------------------------------
// The figure.

/// Draws `fig` on `root`; `raster`: the backend is a bitmap (text is rasterised).
pub(super) fn figure<DB: DrawingBackend>(
    root: &Area<DB>,
    fig: &Figure,
    raster: bool,
) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(draw_err)?;
    let (w, h) = (fig.size.0 as f64, fig.size.1 as f64);
    let n = fig.panels.len();
    let columns = fig.columns.min(n).max(1);
    let rows = n.div_ceil(columns).max(1);
    let cell_w = w / columns as f64;
    let style = Style::for_cell(cell_w, h / rows as f64, raster);
    let mut top = 0.0;
    if !fig.title.is_empty() {
        let size = style.title * 1.15;
        text(
            root,
            style,
            &fig.title,
            size,
            (w / 2.0, size * 0.45),
            Anchor::new(HPos::Center, VPos::Top),
        )?;
        top = size * 1.7;
    }
    let cell_h = (h - top) / rows as f64;
    let mut colours = Colours::default();
    for (i, p) in fig.panels.iter().enumerate() {
        let (r, c) = (i / columns, i % columns);
        let (x0, y0) = (c as f64 * cell_w, top + r as f64 * cell_h);
        let sub = root.clone().shrink(
            ip((x0, y0)),
            (
                cell_w.floor().max(1.0) as u32,
                cell_h.floor().max(1.0) as u32,
            ),
        );
        panel(&sub, p, style, &mut colours)?;
    }
    Ok(())
}

/// The pixel rectangle of the plot area and the axes mapped onto it.
#[derive(Clone, Copy)]
struct Frame {
    x0: f64,
    y0: f64,
    w: f64,
    h: f64,
    xa: Axis,
    ya: Axis,
}

impl Frame {
    fn px(&self, tx: f64, ty: f64) -> Px {
        (
            self.x0 + self.xa.frac(tx) * self.w,
            self.y0 + (1.0 - self.ya.frac(ty)) * self.h,
        )
    }

    fn contains(&self, (x, y): Px) -> bool {
        x >= self.x0 - 0.5
            && x <= self.x0 + self.w + 0.5
            && y >= self.y0 - 0.5
            && y <= self.y0 + self.h + 0.5
    }
}

/// Where everything of one panel goes.
struct Layout {
    frame: Frame,
    xt: Ticks,
    yt: Ticks,
    /// Room kept under the x label (a legend under the axes).
    below: f64,
}

/// `reserve`: room kept free right of the axes (an outside legend, a colour bar).
fn layout<DB: DrawingBackend>(
    area: &Area<DB>,
    p: &Panel,
    s: Style,
    xa: Axis,
    ya: Axis,
    reserve: f64,
    reserve_below: f64,
) -> Layout {
    let (aw, ah) = area.dim_in_pixel();
    let (aw, ah) = (aw as f64, ah as f64);
    let pad = s.tick * 0.6;
    let tick_len = (s.tick * 0.35).max(3.0);
    let top = pad
        + if p.title.is_empty() {
            s.tick * 0.4
        } else {
            s.title * 1.45
        };
    let bottom = pad
        + tick_len
        + s.tick * 1.35
        + if p.x_label.is_empty() {
            0.0
        } else {
            s.desc * 1.35
        };
    let bottom = bottom + reserve_below;
    let plot_h = (ah - top - bottom).max(4.0);
    let yt = axis::ticks(&ya, (plot_h / (s.tick * 2.6)).floor() as usize);
    let y_label_w = yt
        .major
        .iter()
        .map(|(_, t)| font::width(t, s.tick))
        .fold(0.0, f64::max);
    let left =
        pad + if p.y_label.is_empty() {
            0.0
        } else {
            s.desc * 1.45
        } + y_label_w
            + tick_len
            + s.tick * 0.35;
    let right = pad + s.tick * 1.2 + reserve;
    let plot_w = (aw - left - right).max(4.0);
    // As many x ticks as fit without their labels touching.
    let mut max_x = (plot_w / (s.tick * 3.0)).floor().max(2.0) as usize;
    let xt = loop {
        let t = axis::ticks(&xa, max_x);
        let widest = t
            .major
            .iter()
            .map(|(_, l)| font::width(l, s.tick))
            .fold(0.0, f64::max);
        let needed = t.major.len() as f64 * (widest + s.tick * 1.2);
        if needed <= plot_w || max_x <= 2 {
            break t;
        }
        max_x -= 1;
    };
    // A long last tick label (e.g. 1.1×10⁻²⁹⁹) needs more room on the right.
    let overhang = xt.major.last().map_or(0.0, |(t, l)| {
        let x = xa.frac(*t) * plot_w;
        x + font::width(l, s.tick) / 2.0 - plot_w
    });
    let right = right.max(overhang + pad * 0.5 + reserve);
    let plot_w = (aw - left - right).max(4.0);
    Layout {
        frame: Frame {
            x0: left,
            y0: top,
            w: plot_w,
            h: plot_h,
            xa,
            ya,
        },
        xt,
        yt,
        below: reserve_below,
    }
}

/// The x range, then the y range from what lies inside it.
fn ranges(p: &Panel, items: &[Item]) -> (Axis, Axis) {
    let (xs, ys) = (p.x_scale, p.y_scale);
    let mut xt = Vec::new();
    let mut any_series = false;
    for it in items {
        match it {
            Item::Series(s, _) => {
                any_series |= !s.x.is_empty();
                xt.extend(s.x.iter().zip(&s.y).filter_map(|(&x, &y)| {
                    fwd(ys, y)?;
                    fwd(xs, x)
                }));
            }
            Item::Hist(bars, _) => {
                for (b, _) in bars {
                    xt.extend(b.edges.iter().filter_map(|&e| fwd(xs, e)));
                }
            }
            Item::HLine(..) => {}
        }
    }
    let (xlo, xhi) = match p.x_range {
        Some(r) => axis::fixed_range(xs, r).unwrap_or((0.0, 1.0)),
        None => axis::auto_range(xs, xt, if any_series { 0.03 } else { 0.0 }, false),
    };
    let xa = Axis {
        scale: xs,
        lo: xlo,
        hi: xhi,
    };
    let inside = |x: f64| fwd(xs, x).is_some_and(|t| xa.contains(t));
    let mut yt = Vec::new();
    let mut any_hist = false;
    for it in items {
        match it {
            Item::Series(s, _) => {
                for (i, (&x, &y)) in s.x.iter().zip(&s.y).enumerate() {
                    if !inside(x) {
                        continue;
                    }
                    let Some(t) = fwd(ys, y) else { continue };
                    yt.push(t);
                    let e = s.y_err.as_ref().map_or(f64::NAN, |e| e[i].abs());
                    yt.extend(fwd(ys, y + e));
                    yt.extend(fwd(ys, y - e));
                }
            }
            Item::Hist(bars, stacked) => {
                any_hist = true;
                let mut base = vec![0.0; bars.first().map_or(0, |(b, _)| b.counts.len())];
                for (b, _) in bars {
                    for (i, &c) in b.counts.iter().enumerate() {
                        let (e0, e1) = (b.edges[i], b.edges[i + 1]);
                        let shown = inside(e0) || inside(e1) || (inside(0.5 * (e0 + e1)));
                        let top = if *stacked {
                            base[i] + finite_or_zero(c)
                        } else {
                            c
                        };
                        if shown {
                            yt.extend(fwd(ys, top));
                        }
                        if *stacked {
                            base[i] = top;
                        }
                    }
                }
            }
            Item::HLine(y, ..) => yt.extend(fwd(ys, *y)),
        }
    }
    let (ylo, yhi) = match p.y_range {
        Some(r) => axis::fixed_range(ys, r).unwrap_or((0.0, 1.0)),
        None => axis::auto_range(ys, yt, 0.05, any_hist),
    };
    (
        xa,
        Axis {
            scale: ys,
            lo: ylo,
            hi: yhi,
        },
    )
}

fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() {
        v
    } else {
        0.0
    }
}

// ---------------------------------------------------------------------------------------
// One panel.

fn panel<DB: DrawingBackend>(
    area: &Area<DB>,
    p: &Panel,
    s: Style,
    colours: &mut Colours,
) -> Result<(), PlotError> {
    let items = items(p, colours);
    let (xa, ya) = ranges(p, &items);
    let entries = legend_entries(&items);
    let bar_w = p
        .colour_bar
        .as_ref()
        .map_or(0.0, |b| colour_bar_width(b, s));
    let mut lay = layout(area, p, s, xa, ya, bar_w, 0.0);
    let mut legend = None;
    if !entries.is_empty() {
        let l = place_legend(&lay.frame, &items, p, &entries, s);
        if l.outside && l.below {
            // No corner is free and the legend is wide: it goes under the axes.
            lay = layout(area, p, s, xa, ya, bar_w, l.size.1 + s.legend * 0.6);
        } else if l.outside {
            // No corner is free of data: the legend goes right of the axes (above the
            // colour bar, in one column with it).
            lay = layout(
                area,
                p,
                s,
                xa,
                ya,
                bar_w.max(l.size.0 + s.legend * 0.8),
                0.0,
            );
        }
        legend = Some(l);
    }
    let f = lay.frame;
    draw_axes(area, p, s, &lay)?;
    for it in &items {
        match it {
            Item::Hist(bars, stacked) => draw_histogram(area, &f, bars, *stacked, s)?,
            Item::Series(series, slot) => draw_series(area, &f, series, *slot, s)?,
            Item::HLine(y, _, slot) => draw_hline(area, &f, *y, *slot, s)?,
        }
    }
    // The frame last, over the data's edges.
    area.draw(&Rectangle::new(
        [ip((f.x0, f.y0)), ip((f.x0 + f.w, f.y0 + f.h))],
        INK.stroke_width(1),
    ))
    .map_err(draw_err)?;
    if let Some(l) = legend {
        let rect = if l.outside && l.below {
            let ah = area.dim_in_pixel().1 as f64;
            (f.x0, ah - l.size.1 - s.legend * 0.3, l.size.0, l.size.1)
        } else if l.outside {
            (f.x0 + f.w + s.legend * 0.8, f.y0, l.size.0, l.size.1)
        } else {
            legend_rect(&f, l.corner, l.size, s)
        };
        draw_legend(area, &entries, rect, l.columns, s)?;
    }
    if let Some(b) = &p.colour_bar {
        let x = f.x0 + f.w + s.tick * 0.2;
        let below = legend
            .filter(|l| l.outside && !l.below)
            .map_or(0.0, |l| l.size.1 + s.tick * 0.6);
        draw_colour_bar(area, b, x, below, &f, s)?;
    }
    if let Some(inset) = &p.inset {
        let (x, y, w, h) = inset_rect(&f, inset.corner, inset.width, inset.height, s);
        let sub = area
            .clone()
            .shrink(ip((x, y)), (w.max(1.0) as u32, h.max(1.0) as u32));
        sub.fill(&WHITE).map_err(draw_err)?;
        panel(&sub, &inset.panel, s.scaled(0.75), colours)?;
        area.draw(&Rectangle::new(
            [ip((x, y)), ip((x + w, y + h))],
            INK.mix(0.6).stroke_width(1),
        ))
        .map_err(draw_err)?;
    }
    Ok(())
}

fn draw_axes<DB: DrawingBackend>(
    area: &Area<DB>,
    p: &Panel,
    s: Style,
    lay: &Layout,
) -> Result<(), PlotError> {
    let f = &lay.frame;
    let (x1, y1) = (f.x0 + f.w, f.y0 + f.h);
    let tick_len = (s.tick * 0.35).max(3.0);
    // Grid lines first, then ticks and labels.
    for &t in &lay.xt.minor {
        let (x, _) = f.px(t, f.ya.lo);
        line(area, s.raster, &[(x, f.y0), (x, y1)], GRID_MINOR, 1)?;
    }
    for &t in &lay.yt.minor {
        let (_, y) = f.px(f.xa.lo, t);
        line(area, s.raster, &[(f.x0, y), (x1, y)], GRID_MINOR, 1)?;
    }
    for (t, _) in &lay.xt.major {
        let (x, _) = f.px(*t, f.ya.lo);
        line(area, s.raster, &[(x, f.y0), (x, y1)], GRID, 1)?;
    }
    for (t, _) in &lay.yt.major {
        let (_, y) = f.px(f.xa.lo, *t);
        line(area, s.raster, &[(f.x0, y), (x1, y)], GRID, 1)?;
    }
    for (t, label) in &lay.xt.major {
        let (x, _) = f.px(*t, f.ya.lo);
        line(area, s.raster, &[(x, y1), (x, y1 + tick_len)], INK, 1)?;
        let at = (x, y1 + tick_len + s.tick * 0.3);
        text(
            area,
            s,
            label,
            s.tick,
            at,
            Anchor::new(HPos::Center, VPos::Top),
        )?;
    }
    for (t, label) in &lay.yt.major {
        let (_, y) = f.px(f.xa.lo, *t);
        line(area, s.raster, &[(f.x0 - tick_len, y), (f.x0, y)], INK, 1)?;
        let at = (f.x0 - tick_len - s.tick * 0.35, y);
        text(
            area,
            s,
            label,
            s.tick,
            at,
            Anchor::new(HPos::Right, VPos::Center),
        )?;
    }
    let (_, ah) = area.dim_in_pixel();
    let at = (f.x0 + f.w / 2.0, ah as f64 - lay.below - s.tick * 0.5);
    text(
        area,
        s,
        &p.x_label,
        s.desc,
        at,
        Anchor::new(HPos::Center, VPos::Bottom),
    )?;
    let up = Anchor {
        up: true,
        ..Anchor::new(HPos::Center, VPos::Center)
    };
    let at = (s.tick * 0.6 + s.desc * 0.55, f.y0 + f.h / 2.0);
    text(area, s, &p.y_label, s.desc, at, up)?;
    let at = (f.x0 + f.w / 2.0, s.tick * 0.5);
    text(
        area,
        s,
        &p.title,
        s.title,
        at,
        Anchor::new(HPos::Center, VPos::Top),
    )?;
    Ok(())
}

/// A polyline. On a bitmap, wide lines go segment by segment: plotters fills a wide
/// polyline as one polygon, which a zig-zag (noisy data) turns inside out into holes.
fn line<DB: DrawingBackend>(
    area: &Area<DB>,
    raster: bool,
    pts: &[Px],
    c: RGBColor,
    width: u32,
) -> Result<(), PlotError> {
    let mut path: Vec<(i32, i32)> = pts.iter().map(|&p| ip(p)).collect();
    path.dedup();
    if path.len() < 2 {
        return Ok(());
    }
    let style = c.stroke_width(width);
    if raster && width > 1 {
        for w in path.windows(2) {
            area.draw(&PathElement::new(vec![w[0], w[1]], style))
                .map_err(draw_err)?;
        }
        // Round the joins so that bends show no notches.
        if width >= 3 {
            for &p in &path[1..path.len() - 1] {
                area.draw(&Circle::new(p, (width / 2) as i32, c.filled()))
                    .map_err(draw_err)?;
            }
        }
        return Ok(());
    }
    area.draw(&PathElement::new(path, style)).map_err(draw_err)
}

/// Cuts a pixel polyline into dashes of `on` pixels with `off` pixel gaps.
fn dashes(pts: &[Px], on: f64, off: f64) -> Vec<Vec<Px>> {
    let mut out = Vec::new();
    let mut cur: Vec<Px> = vec![pts[0]];
    let (mut drawing, mut left) = (true, on);
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        let mut pos = 0.0;
        while len - pos > left {
            pos += left;
            let t = pos / len;
            let p = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
            if drawing {
                cur.push(p);
                out.push(std::mem::take(&mut cur));
            } else {
                cur = vec![p];
            }
            drawing = !drawing;
            left = if drawing { on } else { off };
        }
        left -= len - pos;
        if drawing {
            cur.push(b);
        }
    }
    if drawing && cur.len() >= 2 {
        out.push(cur);
    }
    out
}

/// The part of segment a–b (transformed units) inside the axes (Liang–Barsky), or `None`.
fn clip(a: Px, b: Px, xa: &Axis, ya: &Axis) -> Option<(Px, Px)> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - xa.lo),
        (dx, xa.hi - a.0),
        (-dy, a.1 - ya.lo),
        (dy, ya.hi - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then_some((
        (a.0 + t0 * dx, a.1 + t0 * dy),
        (a.0 + t1 * dx, a.1 + t1 * dy),
    ))
}

/// The drawable pieces of a series as pixel polylines: broken at values that cannot be
/// shown and clipped at the frame.
fn polylines(f: &Frame, s: &Series) -> Vec<Vec<Px>> {
    let mut out: Vec<Vec<Px>> = Vec::new();
    let mut cur: Vec<Px> = Vec::new();
    let mut prev: Option<Px> = None;
    for (&x, &y) in s.x.iter().zip(&s.y) {
        let here = fwd(f.xa.scale, x).zip(fwd(f.ya.scale, y));
        match (prev, here) {
            (Some(a), Some(b)) => match clip(a, b, &f.xa, &f.ya) {
                Some((c, d)) => {
                    if c != a && cur.len() >= 2 {
                        out.push(std::mem::take(&mut cur));
                    }
                    if c != a || cur.is_empty() {
                        cur = vec![f.px(c.0, c.1)];
                    }
                    cur.push(f.px(d.0, d.1));
                    if d != b {
                        out.push(std::mem::take(&mut cur));
                    }
                }
                None => {
                    if cur.len() >= 2 {
                        out.push(std::mem::take(&mut cur));
                    }
                    cur.clear();
                }
            },
            (_, None) => {
                if cur.len() >= 2 {
                    out.push(std::mem::take(&mut cur));
                }
                cur.clear();
            }
            (None, Some(_)) => {}
        }
        prev = here;
    }
    if cur.len() >= 2 {
        out.push(cur);
    }
    out
}

fn marker_radius(s: Style) -> f64 {
    (s.tick * 0.26).max(2.5)
}

/// A marker whose shape follows the colour slot, so series differ in greyscale too.
fn marker<DB: DrawingBackend>(
    area: &Area<DB>,
    (x, y): Px,
    slot: usize,
    c: RGBColor,
    r: f64,
) -> Result<(), PlotError> {
    let st = c.filled();
    let res = match slot % 4 {
        0 => area.draw(&Circle::new(ip((x, y)), r.round() as i32, st)),
        1 => {
            let q = r * 0.85;
            area.draw(&Rectangle::new(
                [ip((x - q, y - q)), ip((x + q, y + q))],
                st,
            ))
        }
        2 => {
            let q = r * 1.2;
            area.draw(&Polygon::new(
                vec![
                    ip((x, y - q)),
                    ip((x + q * 0.95, y + q * 0.6)),
                    ip((x - q * 0.95, y + q * 0.6)),
                ],
                st,
            ))
        }
        _ => {
            let q = r * 1.2;
            area.draw(&Polygon::new(
                vec![
                    ip((x, y - q)),
                    ip((x + q, y)),
                    ip((x, y + q)),
                    ip((x - q, y)),
                ],
                st,
            ))
        }
    };
    res.map_err(draw_err)
}

fn draw_series<DB: DrawingBackend>(
    area: &Area<DB>,
    f: &Frame,
    sr: &Series,
    slot: usize,
    s: Style,
) -> Result<(), PlotError> {
    let c = series_colour(sr, slot);
    let lw = s.line.max(1) as f64;
    let r = marker_radius(s);
    // Error bars under the marks.
    if let Some(errs) = &sr.y_err {
        let cap = r * 1.3;
        for ((&x, &y), &e) in sr.x.iter().zip(&sr.y).zip(errs) {
            let (Some(tx), Some(_)) = (fwd(f.xa.scale, x), fwd(f.ya.scale, y)) else {
                continue;
            };
            if !e.is_finite() || !f.xa.contains(tx) {
                continue;
            }
            let e = e.abs();
            // A lower end ≤ 0 on a log axis runs off the bottom.
            let lo = fwd(f.ya.scale, y - e).unwrap_or(f64::NEG_INFINITY);
            let Some(hi) = fwd(f.ya.scale, y + e) else {
                continue;
            };
            let (clo, chi) = (lo.max(f.ya.lo), hi.min(f.ya.hi));
            if clo > chi {
                continue;
            }
            let (px, plo) = f.px(tx, clo);
            let (_, phi) = f.px(tx, chi);
            line(area, s.raster, &[(px, plo), (px, phi)], c, 1)?;
            if lo >= f.ya.lo {
                line(area, s.raster, &[(px - cap, plo), (px + cap, plo)], c, 1)?;
            }
            if hi <= f.ya.hi {
                line(area, s.raster, &[(px - cap, phi), (px + cap, phi)], c, 1)?;
            }
        }
    }
    match sr.mark {
        Mark::Line | Mark::LinePoints => {
            for pl in polylines(f, sr) {
                line(area, s.raster, &pl, c, s.line)?;
            }
        }
        Mark::Dashed => {
            for pl in polylines(f, sr) {
                for d in dashes(&pl, 4.0 * lw + 4.0, 2.5 * lw + 2.0) {
                    line(area, s.raster, &d, c, s.line)?;
                }
            }
        }
        Mark::Points => {}
    }
    if matches!(sr.mark, Mark::Line | Mark::Dashed) {
        // A point with no drawable neighbour makes no segment: show it as a dot, or a
        // sweep with failed (NaN) cases around a good one would hide it.
        let ok =
            |i: usize| fwd(f.xa.scale, sr.x[i]).is_some() && fwd(f.ya.scale, sr.y[i]).is_some();
        for i in 0..sr.x.len() {
            let lonely = ok(i) && (i == 0 || !ok(i - 1)) && (i + 1 == sr.x.len() || !ok(i + 1));
            if !lonely {
                continue;
            }
            let (tx, ty) = (fwd(f.xa.scale, sr.x[i]), fwd(f.ya.scale, sr.y[i]));
            if let (Some(tx), Some(ty)) = (tx, ty) {
                if f.xa.contains(tx) && f.ya.contains(ty) {
                    let r = (lw * 1.5).round().max(2.0) as i32;
                    area.draw(&Circle::new(ip(f.px(tx, ty)), r, c.filled()))
                        .map_err(draw_err)?;
                }
            }
        }
    }
    if matches!(sr.mark, Mark::Points | Mark::LinePoints) {
        for (&x, &y) in sr.x.iter().zip(&sr.y) {
            if let (Some(tx), Some(ty)) = (fwd(f.xa.scale, x), fwd(f.ya.scale, y)) {
                if f.xa.contains(tx) && f.ya.contains(ty) {
                    marker(area, f.px(tx, ty), slot, c, r)?;
                }
            }
        }
    }
    Ok(())
}

fn draw_hline<DB: DrawingBackend>(
    area: &Area<DB>,
    f: &Frame,
    y: f64,
    slot: usize,
    s: Style,
) -> Result<(), PlotError> {
    let Some(t) = fwd(f.ya.scale, y) else {
        return Ok(());
    };
    if !f.ya.contains(t) {
        return Ok(());
    }
    let (_, py) = f.px(f.xa.lo, t);
    let lw = s.line.max(1) as f64;
    for d in dashes(
        &[(f.x0, py), (f.x0 + f.w, py)],
        1.5 * lw + 1.0,
        2.0 * lw + 2.0,
    ) {
        line(area, s.raster, &d, colour(slot), s.line)?;
    }
    Ok(())
}

/// The bars of one histogram as (x0, x1, bottom, top) in transformed units, clamped to the
/// axes; bins that cannot be shown (non-finite, ≤ 0 on a log axis, outside) are left out.
fn bar_rects(f: &Frame, b: &Bars, base: &[f64]) -> Vec<Option<(f64, f64, f64, f64)>> {
    (0..b.counts.len())
        .map(|i| {
            let c = b.counts[i];
            if !c.is_finite() || c == 0.0 {
                return None;
            }
            let x0 = fwd(f.xa.scale, b.edges[i])?;
            let x1 = fwd(f.xa.scale, b.edges[i + 1])?;
            let (x0, x1) = (x0.min(x1), x0.max(x1));
            if x1 < f.xa.lo || x0 > f.xa.hi {
                return None;
            }
            let bottom = fwd(f.ya.scale, base[i]).unwrap_or(f.ya.lo);
            let top = fwd(f.ya.scale, base[i] + c)?;
            let (lo, hi) = (bottom.min(top), bottom.max(top));
            if hi < f.ya.lo || lo > f.ya.hi {
                return None;
            }
            Some((
                x0.max(f.xa.lo),
                x1.min(f.xa.hi),
                lo.max(f.ya.lo),
                hi.min(f.ya.hi),
            ))
        })
        .collect()
}

fn draw_histogram<DB: DrawingBackend>(
    area: &Area<DB>,
    f: &Frame,
    bars: &[(&Bars, usize)],
    stacked: bool,
    s: Style,
) -> Result<(), PlotError> {
    let bins = bars.first().map_or(0, |(b, _)| b.counts.len());
    let mut base = vec![0.0; bins];
    let fill = if stacked {
        0.85
    } else if bars.len() > 1 {
        0.28
    } else {
        0.5
    };
    for (b, slot) in bars {
        let c = colour(*slot);
        let zero = vec![0.0; b.counts.len()];
        let rects = bar_rects(f, b, if stacked { &base } else { &zero });
        for &(x0, x1, lo, hi) in rects.iter().flatten() {
            let (a, bb) = (f.px(x0, hi), f.px(x1, lo));
            area.draw(&Rectangle::new([ip(a), ip(bb)], c.mix(fill).filled()))
                .map_err(draw_err)?;
            if stacked {
                area.draw(&Rectangle::new([ip(a), ip(bb)], WHITE.stroke_width(1)))
                    .map_err(draw_err)?;
            }
        }
        if !stacked {
            // A step outline reads better than overlapping fills alone.
            for run in step_outline(f, &rects) {
                line(area, s.raster, &run, c, s.line)?;
            }
        }
        if stacked {
            for (i, &cnt) in b.counts.iter().enumerate() {
                base[i] += finite_or_zero(cnt);
            }
        }
    }
    Ok(())
}

/// Outline of consecutive bars: up the first bar's left side, along the tops, down the last.
fn step_outline(f: &Frame, rects: &[Option<(f64, f64, f64, f64)>]) -> Vec<Vec<Px>> {
    let mut out = Vec::new();
    let mut cur: Vec<Px> = Vec::new();
    let mut last: Option<(f64, f64, f64, f64)> = None;
    for r in rects {
        match (r, last) {
            (&Some((x0, x1, lo, hi)), prev) => {
                let joined = prev.is_some_and(|p| (p.1 - x0).abs() <= 1e-12 * (1.0 + x0.abs()));
                if !joined {
                    if let Some(p) = prev {
                        cur.push(f.px(p.1, p.2));
                        out.push(std::mem::take(&mut cur));
                    }
                    cur.push(f.px(x0, lo));
                }
                cur.push(f.px(x0, hi));
                cur.push(f.px(x1, hi));
                last = Some((x0, x1, lo, hi));
            }
            (None, Some(p)) => {
                cur.push(f.px(p.1, p.2));
                out.push(std::mem::take(&mut cur));
                last = None;
            }
            (None, None) => {}
        }
    }
    if let Some(p) = last {
        cur.push(f.px(p.1, p.2));
        out.push(cur);
    }
    out
}

// ---------------------------------------------------------------------------------------
// Legends.

#[derive(Clone, PartialEq)]
enum Swatch {
    Line {
        dashed: bool,
        marker: bool,
        line: bool,
    },
    Bar {
        stacked: bool,
    },
    Ref,
}

#[derive(Clone, PartialEq)]
struct Entry {
    label: String,
    slot: usize,
    swatch: Swatch,
}

fn legend_entries(items: &[Item]) -> Vec<Entry> {
    let mut out: Vec<Entry> = Vec::new();
    let mut push = |e: Entry| {
        if !e.label.is_empty() && !out.contains(&e) {
            out.push(e);
        }
    };
    for it in items {
        match it {
            Item::Series(s, _) if s.shade.is_some() => {}
            Item::Series(s, slot) => push(Entry {
                label: s.label.clone(),
                slot: *slot,
                swatch: Swatch::Line {
                    dashed: s.mark == Mark::Dashed,
                    marker: matches!(s.mark, Mark::Points | Mark::LinePoints),
                    line: s.mark != Mark::Points,
                },
            }),
            Item::Hist(bars, stacked) => {
                // Stacked: top layer first, as the bars read from the top down.
                let order: Vec<_> = if *stacked {
                    bars.iter().rev().collect()
                } else {
                    bars.iter().collect()
                };
                for (b, slot) in order {
                    push(Entry {
                        label: b.label.clone(),
                        slot: *slot,
                        swatch: Swatch::Bar { stacked: *stacked },
                    });
                }
            }
            Item::HLine(_, label, slot) => push(Entry {
                label: label.to_string(),
                slot: *slot,
                swatch: Swatch::Ref,
            }),
        }
    }
    out
}

/// The geometry of a legend box with its entries row by row in `columns` columns.
struct LegendGrid {
    col_w: Vec<f64>,
    pad: f64,
    row: f64,
    swatch: f64,
}

fn legend_grid(entries: &[Entry], s: Style, columns: usize) -> LegendGrid {
    let pad = s.legend * 0.5;
    let swatch = s.legend * 2.2;
    let mut col_w = vec![0.0f64; columns.max(1)];
    for (i, e) in entries.iter().enumerate() {
        let w = swatch + pad * 0.8 + font::width(&e.label, s.legend) + pad;
        let c = i % col_w.len();
        col_w[c] = col_w[c].max(w);
    }
    LegendGrid {
        col_w,
        pad,
        row: s.legend * 1.35,
        swatch,
    }
}

fn legend_size(entries: &[Entry], s: Style, columns: usize) -> (f64, f64) {
    let g = legend_grid(entries, s, columns);
    let rows = entries.len().div_ceil(g.col_w.len());
    (
        g.pad + g.col_w.iter().sum::<f64>(),
        g.pad * 1.2 + rows as f64 * g.row,
    )
}

#[derive(Clone, Copy)]
struct Legend {
    corner: Corner,
    columns: usize,
    size: (f64, f64),
    /// Outside the axes instead of in a corner: right of them, or under them (`below`).
    outside: bool,
    below: bool,
}

/// Where the legend goes: a corner that covers no data, with as few columns as that
/// takes; else outside, right of the axes, in one column (two when one is taller than the
/// plot).
fn place_legend(f: &Frame, items: &[Item], p: &Panel, entries: &[Entry], s: Style) -> Legend {
    let mut options: Vec<(usize, (f64, f64))> = (1..=3.min(entries.len()))
        .map(|c| (c, legend_size(entries, s, c)))
        .filter(|(c, (w, _))| *c == 1 || *w <= 0.95 * f.w)
        .collect();
    options.dedup_by_key(|o| o.1);
    for &(columns, size) in &options {
        let (corner, score) = best_corner(f, items, p, size, s, &PLACES);
        if score == 0 {
            return Legend {
                corner,
                columns,
                size,
                outside: false,
                below: false,
            };
        }
    }
    let mut columns = 1;
    let mut size = legend_size(entries, s, 1);
    while size.1 > f.h && columns < 4 && columns < entries.len() {
        columns += 1;
        size = legend_size(entries, s, columns);
    }
    if size.0 <= 0.4 * f.w {
        return Legend {
            corner: Corner::UpperRight,
            columns,
            size,
            outside: true,
            below: false,
        };
    }
    // Too wide to sit beside the axes without squeezing them: under them, in as many
    // columns as the width takes.
    let mut columns = 1;
    while columns < entries.len() && legend_size(entries, s, columns + 1).0 <= f.w {
        columns += 1;
    }
    Legend {
        corner: Corner::LowerLeft,
        columns,
        size: legend_size(entries, s, columns),
        outside: true,
        below: true,
    }
}

/// The width a colour bar takes right of the axes: gap, bar, ticks and their labels.
fn colour_bar_width(b: &ColourBar, s: Style) -> f64 {
    let labels = colour_bar_ticks(b)
        .iter()
        .map(|(_, l)| font::width(l, s.tick))
        .fold(font::width(&b.label, s.tick) * 0.5, f64::max);
    s.tick * 0.8 + s.tick * 1.1 + s.tick * 0.5 + labels + s.tick * 0.4
}

fn colour_bar_ticks(b: &ColourBar) -> Vec<(f64, String)> {
    let (lo, hi) = if b.hi > b.lo {
        (b.lo, b.hi)
    } else {
        (b.lo, b.lo + 1.0)
    };
    let axis = match b.scale {
        Scale::Linear => Axis {
            lo,
            hi,
            scale: Scale::Linear,
        },
        Scale::Log => Axis {
            lo: lo.max(f64::MIN_POSITIVE).log10(),
            hi: hi.max(f64::MIN_POSITIVE).log10(),
            scale: Scale::Log,
        },
    };
    let t = axis::ticks(&axis, 6);
    t.major
        .into_iter()
        .map(|(v, l)| {
            let value = match b.scale {
                Scale::Linear => v,
                Scale::Log => 10f64.powf(v),
            };
            (value, l)
        })
        .filter(|(v, _)| *v >= lo.min(hi) * (1.0 - 1e-12) && *v <= hi.max(lo) * (1.0 + 1e-12))
        .collect()
}

/// The colour bar: a column of the map from `lo` (bottom) to `hi` (top), ticks, and its
/// label above.
fn draw_colour_bar<DB: DrawingBackend>(
    area: &Area<DB>,
    b: &ColourBar,
    x: f64,
    below: f64,
    f: &Frame,
    s: Style,
) -> Result<(), PlotError> {
    let x0 = x + s.tick * 0.8;
    let w = s.tick * 1.1;
    let top = f.y0 + below + s.tick * 1.4;
    let h = (f.h - below - s.tick * 1.4).max(4.0);
    let steps = (h.round() as usize).clamp(16, 400);
    for k in 0..steps {
        let t0 = k as f64 / steps as f64;
        let [r, g, bl] = super::colour_map((k as f64 + 0.5) / steps as f64);
        let y1 = top + h * (1.0 - t0);
        let y0 = top + h * (1.0 - (k + 1) as f64 / steps as f64);
        area.draw(&Rectangle::new(
            [ip((x0, y0)), ip((x0 + w, y1 + 0.5))],
            RGBColor(r, g, bl).filled(),
        ))
        .map_err(draw_err)?;
    }
    area.draw(&Rectangle::new(
        [ip((x0, top)), ip((x0 + w, top + h))],
        INK.stroke_width(1),
    ))
    .map_err(draw_err)?;
    for (v, label) in colour_bar_ticks(b) {
        let y = top + h * (1.0 - b.shade(v));
        line(
            area,
            s.raster,
            &[(x0 + w, y), (x0 + w + s.tick * 0.3, y)],
            INK,
            1,
        )?;
        text(
            area,
            s,
            &label,
            s.tick,
            (x0 + w + s.tick * 0.45, y),
            Anchor::new(HPos::Left, VPos::Center),
        )?;
    }
    text(
        area,
        s,
        &b.label,
        s.tick,
        (x0 + w / 2.0, f.y0 + below + s.tick * 0.55),
        Anchor::new(HPos::Center, VPos::Center),
    )?;
    Ok(())
}

/// Where a legend may sit inside the axes, in order of preference: the corners, then the
/// middles of the side edges (free, e.g., between a start curve high up and the optimized
/// ones low down, where no corner is).
const PLACES: [Corner; 6] = [
    Corner::UpperRight,
    Corner::UpperLeft,
    Corner::LowerRight,
    Corner::LowerLeft,
    Corner::Right,
    Corner::Left,
];

fn corner_rect(f: &Frame, c: Corner, (w, h): (f64, f64), m: f64) -> (f64, f64, f64, f64) {
    let x = match c {
        Corner::UpperLeft | Corner::LowerLeft | Corner::Left => f.x0 + m,
        Corner::UpperRight | Corner::LowerRight | Corner::Right => f.x0 + f.w - m - w,
    };
    let y = match c {
        Corner::UpperLeft | Corner::UpperRight => f.y0 + m,
        Corner::Left | Corner::Right => f.y0 + (f.h - h) / 2.0,
        Corner::LowerLeft | Corner::LowerRight => f.y0 + f.h - m - h,
    };
    (x, y, w, h)
}

fn legend_rect(f: &Frame, c: Corner, size: (f64, f64), s: Style) -> (f64, f64, f64, f64) {
    corner_rect(f, c, size, s.legend * 0.5)
}

fn inset_rect(f: &Frame, c: Corner, wf: f64, hf: f64, s: Style) -> (f64, f64, f64, f64) {
    let m = s.tick * 0.4;
    let w = (f.w * wf - m).max(8.0);
    let h = (f.h * hf - m).max(8.0);
    corner_rect(f, c, (w, h), m)
}

/// Pixel samples of the data's ink: points, lines every few pixels, bars, reference lines.
fn ink_samples(f: &Frame, items: &[Item]) -> Vec<Px> {
    let mut out = Vec::new();
    let step = 4.0;
    let along = |pts: &[Px], out: &mut Vec<Px>| {
        for w in pts.windows(2) {
            let len = ((w[1].0 - w[0].0).powi(2) + (w[1].1 - w[0].1).powi(2)).sqrt();
            let n = ((len / step).ceil() as usize).clamp(1, 2000);
            for k in 0..=n {
                let t = k as f64 / n as f64;
                out.push((
                    w[0].0 + (w[1].0 - w[0].0) * t,
                    w[0].1 + (w[1].1 - w[0].1) * t,
                ));
            }
        }
    };
    for it in items {
        match it {
            Item::Series(s, _) => {
                if s.mark != Mark::Points {
                    for pl in polylines(f, s) {
                        along(&pl, &mut out);
                    }
                }
                for (&x, &y) in s.x.iter().zip(&s.y) {
                    if let (Some(tx), Some(ty)) = (fwd(f.xa.scale, x), fwd(f.ya.scale, y)) {
                        let p = f.px(tx, ty);
                        if f.contains(p) {
                            out.push(p);
                        }
                    }
                }
            }
            Item::Hist(bars, stacked) => {
                let mut base = vec![0.0; bars.first().map_or(0, |(b, _)| b.counts.len())];
                for (b, _) in bars {
                    let zero = vec![0.0; b.counts.len()];
                    let rects = bar_rects(f, b, if *stacked { &base } else { &zero });
                    for &(x0, x1, lo, hi) in rects.iter().flatten() {
                        let (a, bb) = (f.px(x0, hi), f.px(x1, lo));
                        // A coarse grid over the bar: all of it is ink.
                        let nx = (((bb.0 - a.0) / 6.0).ceil() as usize).clamp(1, 50);
                        let ny = (((bb.1 - a.1) / 6.0).ceil() as usize).clamp(1, 200);
                        for i in 0..=nx {
                            for j in 0..=ny {
                                out.push((
                                    a.0 + (bb.0 - a.0) * i as f64 / nx as f64,
                                    a.1 + (bb.1 - a.1) * j as f64 / ny as f64,
                                ));
                            }
                        }
                    }
                    if *stacked {
                        for (i, &c) in b.counts.iter().enumerate() {
                            base[i] += finite_or_zero(c);
                        }
                    }
                }
            }
            Item::HLine(y, ..) => {
                if let Some(t) = fwd(f.ya.scale, *y) {
                    if f.ya.contains(t) {
                        let (_, py) = f.px(f.xa.lo, t);
                        along(&[(f.x0, py), (f.x0 + f.w, py)], &mut out);
                    }
                }
            }
        }
    }
    out
}

/// The corner whose legend box covers the fewest ink samples (an inset counts as all ink).
fn best_corner(
    f: &Frame,
    items: &[Item],
    p: &Panel,
    size: (f64, f64),
    s: Style,
    candidates: &[Corner],
) -> (Corner, usize) {
    let ink = ink_samples(f, items);
    let inset = p
        .inset
        .as_ref()
        .map(|i| inset_rect(f, i.corner, i.width, i.height, s));
    let overlaps = |a: (f64, f64, f64, f64), b: (f64, f64, f64, f64)| {
        a.0 < b.0 + b.2 && b.0 < a.0 + a.2 && a.1 < b.1 + b.3 && b.1 < a.1 + a.3
    };
    candidates
        .iter()
        .map(|&c| {
            let r = legend_rect(f, c, size, s);
            let (m, grow) = (r, 2.0);
            let mut score = ink
                .iter()
                .filter(|q| {
                    q.0 >= m.0 - grow
                        && q.0 <= m.0 + m.2 + grow
                        && q.1 >= m.1 - grow
                        && q.1 <= m.1 + m.3 + grow
                })
                .count();
            if inset.is_some_and(|i| overlaps(i, r)) {
                score += 1_000_000;
            }
            (c, score)
        })
        .min_by_key(|&(_, score)| score)
        .unwrap_or((Corner::UpperRight, 0))
}

fn draw_legend<DB: DrawingBackend>(
    area: &Area<DB>,
    entries: &[Entry],
    (x, y, w, h): (f64, f64, f64, f64),
    columns: usize,
    s: Style,
) -> Result<(), PlotError> {
    area.draw(&Rectangle::new(
        [ip((x, y)), ip((x + w, y + h))],
        WHITE.mix(0.88).filled(),
    ))
    .map_err(draw_err)?;
    area.draw(&Rectangle::new(
        [ip((x, y)), ip((x + w, y + h))],
        RGBColor(170, 170, 170).stroke_width(1),
    ))
    .map_err(draw_err)?;
    let g = legend_grid(entries, s, columns);
    let lw = s.line as f64;
    for (i, e) in entries.iter().enumerate() {
        let (r, c) = (i / g.col_w.len(), i % g.col_w.len());
        let cy = y + g.pad * 0.6 + g.row * (r as f64 + 0.5);
        let sx0 = x + g.pad + g.col_w[..c].iter().sum::<f64>();
        let sx1 = sx0 + g.swatch;
        let colour = colour(e.slot);
        match e.swatch {
            Swatch::Line {
                dashed,
                marker: m,
                line: l,
            } => {
                let pts = [(sx0, cy), (sx1, cy)];
                if l && dashed {
                    for d in dashes(&pts, 4.0 * lw + 4.0, 2.5 * lw + 2.0) {
                        line(area, s.raster, &d, colour, s.line)?;
                    }
                } else if l {
                    line(area, s.raster, &pts, colour, s.line)?;
                }
                if m {
                    marker(
                        area,
                        ((sx0 + sx1) / 2.0, cy),
                        e.slot,
                        colour,
                        marker_radius(s),
                    )?;
                }
            }
            Swatch::Bar { stacked } => {
                let hh = s.legend * 0.42;
                let alpha = if stacked { 0.85 } else { 0.5 };
                let r = [
                    ip((sx0 + g.swatch * 0.15, cy - hh)),
                    ip((sx1 - g.swatch * 0.15, cy + hh)),
                ];
                area.draw(&Rectangle::new(r, colour.mix(alpha).filled()))
                    .map_err(draw_err)?;
                area.draw(&Rectangle::new(r, colour.stroke_width(1)))
                    .map_err(draw_err)?;
            }
            Swatch::Ref => {
                for d in dashes(&[(sx0, cy), (sx1, cy)], 1.5 * lw + 1.0, 2.0 * lw + 2.0) {
                    line(area, s.raster, &d, colour, s.line)?;
                }
            }
        }
        let at = (sx1 + g.pad * 0.8, cy);
        text(
            area,
            s,
            &e.label,
            s.legend,
            at,
            Anchor::new(HPos::Left, VPos::Center),
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::Scale;
    use super::*;

    #[test]
    fn clipping_keeps_the_inside_part() {
        let ax = Axis {
            scale: Scale::Linear,
            lo: 0.0,
            hi: 1.0,
        };
        let (a, b) = clip((-1.0, 0.5), (2.0, 0.5), &ax, &ax).unwrap();
        assert_eq!((a, b), ((0.0, 0.5), (1.0, 0.5)));
        assert!(clip((-1.0, 2.0), (2.0, 2.0), &ax, &ax).is_none());
        let (a, b) = clip((0.5, 0.5), (0.5, 3.0), &ax, &ax).unwrap();
        assert_eq!((a, b), ((0.5, 0.5), (0.5, 1.0)));
    }

    #[test]
    fn dashes_alternate_along_the_path() {
        let d = dashes(&[(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)], 3.0, 2.0);
        // 20 px of path: on 3, off 2, … → dashes start at 0, 5, 10, 15.
        assert_eq!(d.len(), 4);
        assert_eq!(d[0], vec![(0.0, 0.0), (3.0, 0.0)]);
        assert_eq!(d[2], vec![(10.0, 0.0), (10.0, 3.0)]);
        let total: f64 = d
            .iter()
            .flat_map(|p| {
                p.windows(2)
                    .map(|w| ((w[1].0 - w[0].0).powi(2) + (w[1].1 - w[0].1).powi(2)).sqrt())
            })
            .sum();
        assert!((total - 12.0).abs() < 1e-9);
    }
}
