//! The paper's Figs. 1–2: the hemisphere seen from a direction, in orthographic projection,
//! each point's Voronoi cell filled by its neighbour count.
//!
//! A pixel belongs to the cell of the point nearest (by chord) to the sphere point under it,
//! which is exactly the spherical Voronoi cell, so no polygons are needed: only the points
//! and their neighbour counts. The spatial index ([`CellGrid`], a uniform cell grid over
//! [−1, 1]³) finds the nearest point with a ring search that is exact, not approximate
//! (see [`CellGrid::nearest`]).

use crate::grid::CellGrid;
use crate::report::palette::neighbour_colour;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use glam::DVec3;
use rayon::prelude::*;
use unisphere_plot::font::{self, Anchor};
use unisphere_plot::plotters::coord::Shift;
use unisphere_plot::plotters::prelude::*;
use unisphere_plot::plotters::style::text_anchor::{HPos, VPos};
use unisphere_plot::{check_folder, draw_err, encode_png, png, Format, PlotError};

use super::write_bytes;

/// Outside the disc.
const NONE: u32 = u32::MAX;

/// The default disc diameter in pixels.
const DISC: u32 = 900;

/// The visible hemisphere rasterised: for each pixel of a `size` × `size` square holding the
/// disc, the index of the nearest point, or none outside the disc.
#[derive(Debug, Clone)]
pub struct Hemisphere {
    size: u32,
    view: DVec3,
    right: DVec3,
    up: DVec3,
    cells: Vec<u32>,
}

impl Hemisphere {
    pub fn size(&self) -> u32 {
        self.size
    }

    /// The unit view direction (towards the viewer) and the screen's right and up directions.
    pub fn basis(&self) -> (DVec3, DVec3, DVec3) {
        (self.view, self.right, self.up)
    }

    /// The sphere point under the centre of pixel (`px`, `py`) (y grows downwards), or
    /// `None` outside the disc.
    pub fn pixel_point(&self, px: u32, py: u32) -> Option<DVec3> {
        pixel_point(self.size, self.view, self.right, self.up, px, py)
    }

    /// The index of the point whose cell covers pixel (`px`, `py`), or `None` outside.
    pub fn cell(&self, px: u32, py: u32) -> Option<usize> {
        if px >= self.size || py >= self.size {
            return None;
        }
        let c = self.cells[(py * self.size + px) as usize];
        (c != NONE).then_some(c as usize)
    }
}

fn radius(size: u32) -> f64 {
    // One pixel of margin for the outline.
    (size as f64 / 2.0 - 1.0).max(0.5)
}

fn pixel_point(size: u32, view: DVec3, right: DVec3, up: DVec3, px: u32, py: u32) -> Option<DVec3> {
    let c = size as f64 / 2.0;
    let r = radius(size);
    let u = (px as f64 + 0.5 - c) / r;
    let w = (c - (py as f64 + 0.5)) / r;
    let rr = u * u + w * w;
    (rr <= 1.0).then(|| u * right + w * up + (1.0 - rr).sqrt() * view)
}

/// A right-handed screen basis for a viewer at +`view`: right, up, and `view` itself.
fn basis(view: DVec3) -> (DVec3, DVec3, DVec3) {
    let v = view.normalize();
    let reference = if v.z.abs() < 0.9 { DVec3::Z } else { DVec3::Y };
    let right = reference.cross(v).normalize();
    let up = v.cross(right);
    (v, right, up)
}

/// The points in the spatial index for the pixels' nearest-point search: about three points
/// per occupied cube (the surface 4π holds N points, a cube of side h meets about h² of it).
fn pixel_grid(points: &[DVec3]) -> CellGrid {
    let n = points.len().max(1) as f64;
    CellGrid::of_points(points, (4.0 * std::f64::consts::PI * 3.0 / n).sqrt())
}

fn check_points(points: &[DVec3], view: DVec3) -> Result<(), PlotError> {
    if points.is_empty() {
        return Err(PlotError::input("Voronoi sphere", "no points to draw"));
    }
    if let Some((i, p)) = points
        .iter()
        .enumerate()
        .find(|(_, p)| !p.is_finite() || (p.length() - 1.0).abs() > 1e-6)
    {
        return Err(PlotError::input(
            format!("Voronoi sphere, point {i}"),
            format!("{p} is not a unit vector; normalise the points first"),
        ));
    }
    if !view.is_finite() || view.length() == 0.0 {
        return Err(PlotError::input(
            "Voronoi sphere",
            format!("the view direction {view} must be a finite, non-zero vector"),
        ));
    }
    Ok(())
}

/// Assigns every pixel of a `size` × `size` image of the hemisphere facing `view` to its
/// nearest point. Points must be unit vectors.
pub fn rasterise_hemisphere(
    points: &[DVec3],
    view: DVec3,
    size: u32,
) -> Result<Hemisphere, PlotError> {
    check_points(points, view)?;
    if !(8..=8192).contains(&size) {
        return Err(PlotError::input(
            "Voronoi sphere",
            format!("a disc of {size} pixels is outside 8 … 8192"),
        ));
    }
    let (view, right, up) = basis(view);
    let grid = pixel_grid(points);
    let mut cells = vec![NONE; size as usize * size as usize];
    cells
        .par_chunks_mut(size as usize)
        .enumerate()
        .for_each(|(py, row)| {
            for (px, c) in row.iter_mut().enumerate() {
                if let Some(q) = pixel_point(size, view, right, up, px as u32, py as u32) {
                    *c = grid.nearest(q.to_array()).map_or(NONE, |i| i as u32);
                }
            }
        });
    Ok(Hemisphere {
        size,
        view,
        right,
        up,
        cells,
    })
}

const BORDER: [u8; 3] = [70, 70, 70];

/// The disc's pixels: RGBA, transparent outside, cell borders dark, a little shading so the
/// sphere reads as round.
fn disc_pixels(hemi: &Hemisphere, neighbours: &[usize]) -> Vec<u8> {
    let s = hemi.size as usize;
    let mut out = vec![0u8; s * s * 4];
    out.par_chunks_mut(s * 4).enumerate().for_each(|(py, row)| {
        for px in 0..s {
            let Some(c) = hemi.cell(px as u32, py as u32) else {
                continue;
            };
            let differs =
                |x: usize, y: usize| hemi.cell(x as u32, y as u32).is_some_and(|d| d != c);
            let border = differs(px + 1, py) || differs(px, py + 1);
            let rgb = if border {
                BORDER
            } else {
                let p = hemi.pixel_point(px as u32, py as u32).unwrap_or(hemi.view);
                let shade = 0.8 + 0.2 * p.dot(hemi.view);
                neighbour_colour(neighbours[c]).map(|v| (v as f64 * shade).round() as u8)
            };
            row[px * 4..px * 4 + 3].copy_from_slice(&rgb);
            row[px * 4 + 3] = 255;
        }
    });
    out
}

/// The paper's Voronoi sphere for `points` (unit vectors) with `neighbours[i]` the
/// neighbour count of point i, seen from `view`: a 900-pixel disc, the legend with how many
/// cells of each count the whole sphere has. PNG or SVG by the extension. The SVG draws
/// each visible cell as a vector polygon: the exact Voronoi vertices
/// ([`crate::measure::voronoi::cells`]), edges along their great circles, projected and
/// clipped at the limb, one `<polygon>` per cell (`data-point`, `data-k`), so it scales
/// and its cells can be edited; title and legend stay text.
pub fn voronoi_sphere(
    points: &[DVec3],
    neighbours: &[usize],
    view: DVec3,
    title: &str,
    path: &Path,
) -> Result<(), PlotError> {
    voronoi_sphere_sized(points, neighbours, view, title, DISC, path)
}

/// [`voronoi_sphere`] with the disc `disc` pixels across.
pub fn voronoi_sphere_sized(
    points: &[DVec3],
    neighbours: &[usize],
    view: DVec3,
    title: &str,
    disc: u32,
    path: &Path,
) -> Result<(), PlotError> {
    let format = Format::from_path(path)?;
    check_folder(path)?;
    if neighbours.len() != points.len() {
        return Err(PlotError::input(
            "Voronoi sphere",
            format!(
                "{} neighbour counts for {} points; give one count per point",
                neighbours.len(),
                points.len()
            ),
        ));
    }
    let hemi = rasterise_hemisphere(points, view, disc)?;
    font::ensure()?;
    let layout = SphereLayout::new(disc, !title.is_empty());
    let mut counts = BTreeMap::new();
    for &k in neighbours {
        *counts.entry(k).or_insert(0usize) += 1;
    }
    let legend: Vec<(usize, String)> = counts
        .iter()
        .map(|(&k, &n)| (k, format!("{k} neighbours: {n}")))
        .collect();
    let bytes = match format {
        Format::Png => {
            let pixels = disc_pixels(&hemi, neighbours);
            let (w, h) = (layout.width, layout.height);
            let mut rgb = vec![255u8; w as usize * h as usize * 3];
            for y in 0..disc as usize {
                for x in 0..disc as usize {
                    let s = &pixels[(y * disc as usize + x) * 4..][..4];
                    if s[3] == 255 {
                        let (cx, cy) = (layout.disc_x as usize + x, layout.disc_y as usize + y);
                        rgb[(cy * w as usize + cx) * 3..][..3].copy_from_slice(&s[..3]);
                    }
                }
            }
            {
                let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
                chrome(&root, true, &layout, title, &legend, points.len())?;
                root.present().map_err(draw_err)?;
            }
            encode_png(&rgb, w, h, png::ColorType::Rgb)?
        }
        Format::Svg => {
            let cells = crate::measure::voronoi::cells(points).map_err(|e| {
                PlotError::input("Voronoi sphere", format!("the Voronoi cells: {e}"))
            })?;
            let polygons = cell_polygons(&cells, neighbours, &hemi, &layout);
            let mut text = String::new();
            {
                let root = SVGBackend::with_string(&mut text, (layout.width, layout.height))
                    .into_drawing_area();
                chrome(&root, false, &layout, title, &legend, points.len())?;
                root.present().map_err(draw_err)?;
            }
            embed_under(&text, &layout, &polygons)?.into_bytes()
        }
    };
    write_bytes(path, &bytes)
}

/// Where the disc, title and legend go.
struct SphereLayout {
    width: u32,
    height: u32,
    disc: u32,
    disc_x: u32,
    disc_y: u32,
    font: f64,
}

impl SphereLayout {
    fn new(disc: u32, titled: bool) -> Self {
        let font = (disc as f64 / 40.0).clamp(10.0, 28.0);
        let margin = (disc as f64 * 0.03).round().max(4.0) as u32;
        let title_h = if titled { (font * 2.4) as u32 } else { margin };
        let legend_w = (font * 12.0) as u32;
        SphereLayout {
            width: margin + disc + margin + legend_w + margin,
            height: title_h + disc + margin,
            disc,
            disc_x: margin,
            disc_y: title_h,
            font,
        }
    }
}

/// Title, outline and legend: everything but the disc's pixels.
fn chrome<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    raster: bool,
    lay: &SphereLayout,
    title: &str,
    legend: &[(usize, String)],
    n: usize,
) -> Result<(), PlotError> {
    let ink = RGBColor(30, 30, 30);
    let text = |t: &str, size: f64, h: HPos, at: (f64, f64)| {
        font::draw(root, raster, t, size, at, Anchor::new(h, VPos::Center), ink)
    };
    let r = lay.disc as f64 / 2.0;
    let (cx, cy) = (lay.disc_x as f64 + r, lay.disc_y as f64 + r);
    root.draw(&Circle::new(
        (cx.round() as i32, cy.round() as i32),
        (r - 1.0).round() as i32,
        ink.stroke_width(2),
    ))
    .map_err(draw_err)?;
    if !title.is_empty() {
        text(
            title,
            lay.font * 1.15,
            HPos::Center,
            (cx, lay.disc_y as f64 * 0.5),
        )?;
    }
    let x0 = lay.disc_x as f64 + lay.disc as f64 + lay.font * 1.2;
    let row = lay.font * 1.6;
    let mut y = lay.disc_y as f64 + lay.font;
    text(&format!("N = {n}"), lay.font, HPos::Left, (x0, y))?;
    y += row * 1.2;
    for (k, label) in legend {
        let [r, g, b] = neighbour_colour(*k);
        let sw = lay.font * 0.9;
        let rect = [
            (x0 as i32, (y - sw / 2.0) as i32),
            ((x0 + sw * 1.4) as i32, (y + sw / 2.0) as i32),
        ];
        root.draw(&Rectangle::new(rect, RGBColor(r, g, b).filled()))
            .map_err(draw_err)?;
        root.draw(&Rectangle::new(
            rect,
            RGBColor(BORDER[0], BORDER[1], BORDER[2]).stroke_width(1),
        ))
        .map_err(draw_err)?;
        text(label, lay.font, HPos::Left, (x0 + sw * 2.0, y))?;
        y += row;
    }
    Ok(())
}

/// Great-circle steps per Voronoi edge in the SVG (the edges are arcs, not chords).
const ARC_STEPS: usize = 4;

/// One SVG `<polygon>` per cell that shows on the visible hemisphere: the ring of exact
/// Voronoi vertices with each edge followed along its great circle, clipped by the plane
/// of the limb (points on the clipped side are replaced by the limb's arc), projected.
fn cell_polygons(
    cells: &crate::measure::voronoi::Cells,
    neighbours: &[usize],
    hemi: &Hemisphere,
    lay: &SphereLayout,
) -> String {
    let (view, right, up) = hemi.basis();
    let r = radius(lay.disc);
    let (cx, cy) = (
        lay.disc_x as f64 + lay.disc as f64 / 2.0,
        lay.disc_y as f64 + lay.disc as f64 / 2.0,
    );
    let mut out = String::new();
    for (i, &k) in neighbours.iter().enumerate() {
        let (s, e) = (
            cells.ring_start[i] as usize,
            cells.ring_start[i + 1] as usize,
        );
        let ring: Vec<DVec3> = cells.ring[s..e]
            .iter()
            .map(|&v| cells.vertices[v as usize])
            .collect();
        if ring.iter().all(|v| v.dot(view) <= 0.0) {
            continue;
        }
        // The edges as arcs.
        let mut arc = Vec::with_capacity(ring.len() * ARC_STEPS);
        for k in 0..ring.len() {
            let (a, b) = (ring[k], ring[(k + 1) % ring.len()]);
            for t in 0..ARC_STEPS {
                arc.push(a.lerp(b, t as f64 / ARC_STEPS as f64).normalize_or(a));
            }
        }
        let clipped = clip_hemisphere(&arc, view);
        if clipped.len() < 3 {
            continue;
        }
        let centre = ring.iter().copied().sum::<DVec3>().normalize_or(view);
        let shade = 0.8 + 0.2 * centre.dot(view).max(0.0);
        let [red, green, blue] = neighbour_colour(k).map(|v| (v as f64 * shade).round() as u8);
        let _ = write!(
            out,
            "<polygon data-point=\"{i}\" data-k=\"{k}\" fill=\"#{red:02X}{green:02X}{blue:02X}\" points=\""
        );
        for (n, p) in clipped.iter().enumerate() {
            let x = cx + r * p.dot(right);
            let y = cy - r * p.dot(up);
            let sep = if n == 0 { "" } else { " " };
            let _ = write!(out, "{sep}{x:.2},{y:.2}");
        }
        out.push_str("\"/>\n");
    }
    out
}

/// Sutherland–Hodgman against the plane p·view ≥ 0; where the polygon runs along the limb
/// the arc of the limb is followed (points on the circle p·view = 0).
fn clip_hemisphere(poly: &[DVec3], view: DVec3) -> Vec<DVec3> {
    let mut out: Vec<DVec3> = Vec::with_capacity(poly.len() + 8);
    let n = poly.len();
    let cross_at = |a: DVec3, b: DVec3| {
        let (da, db) = (a.dot(view), b.dot(view));
        let t = da / (da - db);
        let q = a.lerp(b, t);
        // On the limb exactly: remove any residue along view, then back onto the sphere.
        (q - q.dot(view) * view).normalize_or(q)
    };
    let mut exit: Option<DVec3> = None;
    for k in 0..n {
        let (a, b) = (poly[k], poly[(k + 1) % n]);
        let (ia, ib) = (a.dot(view) >= 0.0, b.dot(view) >= 0.0);
        if ia {
            out.push(a);
        }
        if ia != ib {
            let q = cross_at(a, b);
            if ia {
                exit = Some(q);
                out.push(q);
            } else {
                // Entering again: follow the limb from where the polygon left it.
                if let Some(x) = exit.take() {
                    limb_arc(x, q, &mut out);
                }
                out.push(q);
            }
        }
    }
    // A polygon that left the hemisphere last and entered at its start: close along the limb.
    if let (Some(x), Some(&first)) = (exit, out.first()) {
        if first.dot(view).abs() < 1e-12 {
            limb_arc(x, first, &mut out);
        }
    }
    out
}

/// Points strictly between `a` and `b` along the (shorter) limb arc.
fn limb_arc(a: DVec3, b: DVec3, out: &mut Vec<DVec3>) {
    let angle = a.angle_between(b);
    let steps = (angle / 0.02).ceil() as usize;
    for t in 1..steps {
        out.push(a.lerp(b, t as f64 / steps as f64).normalize_or(a));
    }
}

/// Puts a white page, the cells and the disc's outline under everything plotters drew.
fn embed_under(svg: &str, lay: &SphereLayout, polygons: &str) -> Result<String, PlotError> {
    let open = svg
        .find("<svg")
        .and_then(|i| svg[i..].find('>').map(|j| i + j + 1))
        .ok_or_else(|| PlotError::Draw("the SVG backend wrote no <svg> element".into()))?;
    let [br, bg, bb] = BORDER;
    let under = format!(
        "\n<rect x=\"0\" y=\"0\" width=\"{w}\" height=\"{h}\" fill=\"#FFFFFF\"/>\n\
         <g id=\"cells\" data-cx=\"{cx}\" data-cy=\"{cy}\" data-r=\"{r}\" stroke=\"#{br:02X}{bg:02X}{bb:02X}\" stroke-width=\"0.7\" stroke-linejoin=\"round\">\n{polygons}</g>",
        w = lay.width,
        h = lay.height,
        cx = lay.disc_x as f64 + lay.disc as f64 / 2.0,
        cy = lay.disc_y as f64 + lay.disc as f64 / 2.0,
        r = radius(lay.disc),
    );
    let mut out = String::with_capacity(svg.len() + under.len());
    out.push_str(&svg[..open]);
    out.push_str(&under);
    out.push_str(&svg[open..]);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_points(n: usize, seed: u64) -> Vec<DVec3> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| loop {
                let v = DVec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                let l = v.length();
                if l > 0.1 && l <= 1.0 {
                    break v / l;
                }
            })
            .collect()
    }

    #[test]
    fn grid_search_equals_brute_force_anywhere() {
        // Queries anywhere in the cube, not only on the sphere: the ring search must stay
        // exact far from every point too.
        for (n, seed) in [(1, 1), (7, 2), (500, 3), (5000, 4)] {
            let pts = random_points(n, seed);
            let grid = pixel_grid(&pts);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed + 100);
            for _ in 0..2000 {
                let q = DVec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                let brute = (0..n)
                    .min_by(|&a, &b| {
                        (pts[a] - q)
                            .length_squared()
                            .total_cmp(&(pts[b] - q).length_squared())
                            .then(a.cmp(&b))
                    })
                    .unwrap();
                assert_eq!(grid.nearest(q.to_array()), Some(brute), "n = {n}, q = {q}");
            }
        }
    }

    #[test]
    fn basis_is_right_handed_and_orthonormal() {
        for v in [DVec3::X, DVec3::Z, -DVec3::Z, DVec3::new(1.0, 2.0, 3.0)] {
            let (v, r, u) = basis(v);
            assert!((r.cross(u) - v).length() < 1e-12, "right × up = view");
            assert!(r.dot(v).abs() < 1e-12 && u.dot(v).abs() < 1e-12);
        }
    }
}
