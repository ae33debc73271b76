//! The interactive viewer: one self-contained HTML file (WebGL2, no network, no CDN, works
//! from `file://` and inline in a notebook) that shows point sets on a sphere one can rotate,
//! with their Voronoi cells coloured by neighbour count, energy share or nearest distance.
//!
//! Everything the page shows is computed here, in f64, and embedded compactly: per point its
//! f32 coordinates, neighbour count (u8), nearest distance and energy share (f32), and the
//! exact Voronoi cells of [`crate::measure::voronoi::cells`] (the Voronoi vertices as f32 and
//! each cell's ring of vertex indices), as one little-endian blob per panel, base64 in a
//! `<script type="application/octet-stream">`. The page only draws: it never decides a
//! neighbour count. The palette of the neighbour counts is [`neighbour_colour`] (that of
//! `plot voronoi`), the continuous one [`colour_map`], both sent as tables.
//!
//! Plain WebGL2 rather than three.js: the page needs a few hundred lines of drawing (flat
//! triangles, lines, points, one orthographic camera), which is less than a vendored library
//! and keeps the file small and every line of it ours to read and test.
//!
//! Scale: up to [`Options::cells_up_to`] points every cell is drawn; above it only the
//! defect cells (k ≠ 6), which the page says in a note. 10⁶ points embed as ≈ 30 MB.
//! Above [`Options::points_up_to`] the page opens with the points off (they would cover the
//! sphere), and wherever the cells are under a few pixels across it draws each defect as a
//! mark of a few pixels instead of its edges; hover finds the nearest point through a hashed
//! grid of cubes, not by brute force.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use glam::DVec3;
use rayon::prelude::*;
use thiserror::Error;

use crate::measure::voronoi;
use crate::potential::Potential;
use crate::report::palette::{colour_map, neighbour_colour};

const HTML: &str = include_str!("../../assets/view/viewer.html");
const CSS: &str = include_str!("../../assets/view/viewer.css");
const JS: &str = include_str!("../../assets/view/viewer.js");

/// Up to this many points every Voronoi cell is embedded and drawn; above, only defects.
pub const CELLS_UP_TO: usize = 200_000;

/// Above this many points (in the largest panel) the page opens with the points off: at the
/// first view a point is then under ~5 px apart and the dots would hide the cells (at 10⁶
/// they paint the sphere black). The cells and the defect marks show instead; the points
/// toggle brings them back.
pub const POINTS_UP_TO: usize = 50_000;

/// Up to this many points the energy share is the exact all-pairs sum; above it, pairs
/// within [`ENERGY_CUTOFF`] spacings plus the continuum tail beyond (the same for every
/// point, so the share's variations are the local ones).
pub const EXACT_ENERGY_UP_TO: usize = 10_000;

/// The energy cutoff above [`EXACT_ENERGY_UP_TO`], in mean spacings √(4π/N).
pub const ENERGY_CUTOFF: f64 = 4.0;

/// What the cells and points are coloured by when the page opens (the page can switch).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum Colour {
    /// Neighbour count (Voronoi cell degree), in the palette of `plot voronoi`.
    #[default]
    Degree,
    /// Each point's share of the energy, E_i / mean (E_i = ½ Σ_j V(r_ij)).
    Energy,
    /// Each point's nearest-neighbour distance (chord), in mean spacings √(4π/N).
    Spacing,
}

impl Colour {
    fn name(self) -> &'static str {
        match self {
            Colour::Degree => "degree",
            Colour::Energy => "energy",
            Colour::Spacing => "spacing",
        }
    }
}

/// One panel: a point set with a title, and the potential its energy share is taken in.
#[derive(Clone, Debug)]
pub struct Input<'a> {
    pub title: String,
    pub points: &'a [DVec3],
    pub potential: Potential,
}

#[derive(Clone, Debug)]
pub struct Options {
    pub colour: Colour,
    /// Every cell is drawn up to this N; above, only the defect cells.
    pub cells_up_to: usize,
    /// The page opens with the points shown up to this N (in the largest panel), off above.
    pub points_up_to: usize,
    /// The page's title.
    pub title: String,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            colour: Colour::Degree,
            cells_up_to: CELLS_UP_TO,
            points_up_to: POINTS_UP_TO,
            title: "unisphere viewer".into(),
        }
    }
}

#[derive(Debug, Error)]
pub enum ViewError {
    /// Input that cannot be shown as given; `place` says which panel or point.
    #[error("{place}: {message}")]
    Input { place: String, message: String },
    /// The Voronoi cells could not be built.
    #[error("{place}: {source}")]
    Voronoi {
        place: String,
        #[source]
        source: crate::Error,
    },
}

/// Which cells a panel embeds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CellsShown {
    All,
    Defects,
}

/// What went into one panel (for the command's report and the tests).
#[derive(Clone, Debug)]
pub struct PanelInfo {
    pub n: usize,
    pub counts: BTreeMap<usize, usize>,
    pub defects: usize,
    pub cells: CellsShown,
    /// The embedded blob's size before base64.
    pub bytes: usize,
    /// How the energy share was computed, in words.
    pub energy: String,
}

/// The page and what is in it.
#[derive(Clone, Debug)]
pub struct Viewer {
    pub html: String,
    pub panels: Vec<PanelInfo>,
}

/// Per-point values of one panel, computed in f64.
struct Data {
    degree: Vec<u8>,
    nearest: Vec<f64>,
    energy: Vec<f64>,
    cells: voronoi::Cells,
}

/// Builds the page for one or more panels (side by side, rotation linked).
pub fn build(inputs: &[Input], o: &Options) -> Result<Viewer, ViewError> {
    if inputs.is_empty() {
        return Err(ViewError::Input {
            place: "viewer".into(),
            message: "no point sets to show; give at least one".into(),
        });
    }
    let mut datas = Vec::with_capacity(inputs.len());
    for (k, inp) in inputs.iter().enumerate() {
        let place = format!("panel {} \"{}\"", k + 1, inp.title);
        check_points(&place, inp.points)?;
        let cells = voronoi::cells(inp.points).map_err(|source| ViewError::Voronoi {
            place: place.clone(),
            source,
        })?;
        let degree = cells
            .voronoi
            .degree
            .iter()
            .map(|&d| d.min(255) as u8)
            .collect();
        datas.push(Data {
            degree,
            nearest: nearest_distances(inp.points, &cells),
            energy: energy_shares(inp.points, &inp.potential),
            cells,
        });
    }
    // One colour scale for all panels (before and after compare), clipped at the 1st and
    // 99th percentiles so a few outliers do not wash out the rest.
    let spacing_of = |n: usize| (4.0 * std::f64::consts::PI / n as f64).sqrt();
    let all_spacing: Vec<f64> = datas
        .iter()
        .zip(inputs)
        .flat_map(|(d, i)| {
            let s = spacing_of(i.points.len());
            d.nearest.iter().map(move |v| v / s)
        })
        .collect();
    let all_energy: Vec<f64> = datas
        .iter()
        .flat_map(|d| d.energy.iter().copied())
        .collect();
    let (slo, shi) = percentile_range(&all_spacing);
    let (elo, ehi) = percentile_range(&all_energy);

    let mut panels_json = Vec::new();
    let mut blobs = String::new();
    let mut infos = Vec::new();
    for (k, (inp, d)) in inputs.iter().zip(&datas).enumerate() {
        let n = inp.points.len();
        let shown = if n <= o.cells_up_to {
            CellsShown::All
        } else {
            CellsShown::Defects
        };
        let (blob, layout) = pack(inp.points, d, shown, spacing_of(n));
        let energy_words = if n <= EXACT_ENERGY_UP_TO {
            format!(
                "{} α = {}, all pairs",
                inp.potential.kind, inp.potential.alpha
            )
        } else {
            format!(
                "{} α = {}, pairs within {} spacings + continuum tail",
                inp.potential.kind, inp.potential.alpha, ENERGY_CUTOFF
            )
        };
        infos.push(PanelInfo {
            n,
            counts: d.cells.voronoi.counts.clone(),
            defects: d.cells.voronoi.defects.len(),
            cells: shown,
            bytes: blob.len(),
            energy: energy_words.clone(),
        });
        panels_json.push(serde_json::json!({
            "title": inp.title,
            "n": n,
            "cells": shown,
            "layout": layout,
            "energy": energy_words,
            "degenerate_vertices": d.cells.voronoi.degenerate_vertex_count,
        }));
        use base64::Engine;
        let b64 = base64::engine::general_purpose::STANDARD.encode(&blob);
        let _ = writeln!(
            blobs,
            "<script type=\"application/octet-stream\" id=\"blob{k}\">{b64}</script>"
        );
    }
    let palette: BTreeMap<String, [u8; 3]> = (0..=12)
        .map(|k| (k.to_string(), neighbour_colour(k)))
        .collect();
    let lut: Vec<[u8; 3]> = (0..256).map(|i| colour_map(i as f64 / 255.0)).collect();
    let meta = serde_json::json!({
        "title": o.title,
        "colour": o.colour.name(),
        "cells_up_to": o.cells_up_to,
        "points_up_to": o.points_up_to,
        "palette": palette,
        "other": neighbour_colour(usize::MAX),
        "lut": lut,
        "spacing": {"lo": slo, "hi": shi, "label": "nearest distance / mean spacing √(4π/N)"},
        "energy": {"lo": elo, "hi": ehi, "label": "energy share E_i / mean"},
        "panels": panels_json,
    });
    let html = HTML
        .replace("{{TITLE}}", &escape_html(&o.title))
        .replace("/*{{CSS}}*/", CSS)
        .replace("{{META}}", &script_safe(&meta.to_string()))
        .replace("<!--{{BLOBS}}-->", &blobs)
        .replace("/*{{JS}}*/", JS);
    Ok(Viewer {
        html,
        panels: infos,
    })
}

/// The page inside an `<iframe srcdoc>`: what a notebook shows inline (`_repr_html_`), its
/// scripts and styles kept apart from the notebook's own; `height` in CSS pixels.
pub fn iframe(html: &str, height: u32) -> String {
    let doc = html.replace('&', "&amp;").replace('"', "&quot;");
    format!(
        "<iframe srcdoc=\"{doc}\" style=\"width: 100%; height: {height}px; border: 0\" \
         sandbox=\"allow-scripts\" title=\"unisphere viewer\"></iframe>"
    )
}

fn check_points(place: &str, points: &[DVec3]) -> Result<(), ViewError> {
    if points.len() < 4 {
        return Err(ViewError::Input {
            place: place.into(),
            message: format!(
                "{} points; the viewer needs at least 4 (a Voronoi diagram)",
                points.len()
            ),
        });
    }
    if points.len() > u32::MAX as usize / 8 {
        return Err(ViewError::Input {
            place: place.into(),
            message: format!("{} points are more than the viewer indexes", points.len()),
        });
    }
    if let Some((i, p)) = points
        .iter()
        .enumerate()
        .find(|(_, p)| !p.is_finite() || (p.length() - 1.0).abs() > 1e-6)
    {
        return Err(ViewError::Input {
            place: format!("{place}, point {i}"),
            message: format!("{p} is not a unit vector; normalise the points first"),
        });
    }
    Ok(())
}

/// `<` never appears raw inside the page's JSON script (no `</script>` can end it early).
fn script_safe(json: &str) -> String {
    json.replace('<', "\\u003c")
}

fn escape_html(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The 1st and 99th percentiles (min and max when they coincide).
fn percentile_range(v: &[f64]) -> (f64, f64) {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return (0.0, 1.0);
    }
    s.sort_by(f64::total_cmp);
    let at = |q: f64| s[((s.len() - 1) as f64 * q).round() as usize];
    let (lo, hi) = (at(0.01), at(0.99));
    if hi > lo {
        (lo, hi)
    } else if s[s.len() - 1] > s[0] {
        (s[0], s[s.len() - 1])
    } else {
        (
            lo - 0.5 * lo.abs().max(1e-12),
            hi + 0.5 * hi.abs().max(1e-12),
        )
    }
}

/// Each point's nearest distance (chord): the nearest neighbour is a Delaunay neighbour, so
/// the faces around a point hold it.
pub fn nearest_distances(points: &[DVec3], cells: &voronoi::Cells) -> Vec<f64> {
    let mut best = vec![f64::INFINITY; points.len()];
    for t in &cells.triangles {
        for k in 0..3 {
            let (a, b) = (t[k] as usize, t[(k + 1) % 3] as usize);
            let d = points[a].distance(points[b]);
            best[a] = best[a].min(d);
            best[b] = best[b].min(d);
        }
    }
    best
}

/// Each point's energy E_i = ½ Σ_{j≠i} V(r_ij) (so Σ E_i = E) divided by the mean E/N.
/// Exact up to [`EXACT_ENERGY_UP_TO`] points; above, pairs within [`ENERGY_CUTOFF`] mean
/// spacings plus the continuum tail ½ ∫_rc^2 V(r) (N/2) r dr, the same for every point.
pub fn energy_shares(points: &[DVec3], pot: &Potential) -> Vec<f64> {
    let n = points.len();
    let pair = pot.pair();
    let e: Vec<f64> = if n <= EXACT_ENERGY_UP_TO {
        (0..n)
            .into_par_iter()
            .map(|i| {
                let mut s = crate::sum::NeumaierSum::default();
                for (j, &q) in points.iter().enumerate() {
                    if j != i {
                        s.add(pair.value(points[i].distance(q)));
                    }
                }
                0.5 * s.value()
            })
            .collect()
    } else {
        let rc = ENERGY_CUTOFF * (4.0 * std::f64::consts::PI / n as f64).sqrt();
        let tail = {
            // Simpson on [rc, 2] (V is smooth there).
            let m = 2000;
            let h = (2.0 - rc) / m as f64;
            let f = |r: f64| pair.value(r) * 0.5 * n as f64 * r;
            let mut s = f(rc) + f(2.0);
            for k in 1..m {
                s += f(rc + k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
            }
            0.5 * s * h / 3.0
        };
        // Each pair within rc once (the measure's cell-grid search), its term to both ends.
        let mut sums = vec![crate::sum::NeumaierSum::default(); n];
        for (d, i, j) in crate::measure::distances::pairs_within(points, rc) {
            let v = pair.value(d);
            sums[i as usize].add(v);
            sums[j as usize].add(v);
        }
        sums.iter().map(|s| 0.5 * s.value() + tail).collect()
    };
    let mean = e.iter().sum::<f64>() / n as f64;
    e.iter().map(|v| v / mean).collect()
}

/// The panel's blob and the byte offsets of its sections (all 4-aligned, little-endian):
/// points f32×3N, degree u8×N, nearest/spacing f32×N, energy f32×N, and the cells:
/// `cell_points` u32×C (which points have a cell drawn, defects first), `ring_start`
/// u32×(C+1), `ring` u32, `vertices` f32×3V.
fn pack(
    points: &[DVec3],
    d: &Data,
    shown: CellsShown,
    spacing: f64,
) -> (Vec<u8>, serde_json::Value) {
    let n = points.len();
    let mut b: Vec<u8> = Vec::with_capacity(n * 60);
    let mut layout = serde_json::Map::new();
    let mut section = |b: &mut Vec<u8>, name: &str, count: usize| {
        while !b.len().is_multiple_of(4) {
            b.push(0);
        }
        layout.insert(name.into(), serde_json::json!([b.len(), count]));
    };
    section(&mut b, "points", 3 * n);
    for p in points {
        for c in [p.x, p.y, p.z] {
            b.extend_from_slice(&(c as f32).to_le_bytes());
        }
    }
    section(&mut b, "degree", n);
    b.extend_from_slice(&d.degree);
    section(&mut b, "spacing", n);
    for v in &d.nearest {
        b.extend_from_slice(&((v / spacing) as f32).to_le_bytes());
    }
    section(&mut b, "energy", n);
    for v in &d.energy {
        b.extend_from_slice(&(*v as f32).to_le_bytes());
    }
    // Defect cells first, so "defects only" draws a prefix of the page's buffers.
    let defects = &d.cells.voronoi.defects;
    let cell_points: Vec<u32> = match shown {
        CellsShown::All => defects
            .iter()
            .map(|&i| i as u32)
            .chain((0..n as u32).filter(|&i| d.degree[i as usize] == 6))
            .collect(),
        CellsShown::Defects => defects.iter().map(|&i| i as u32).collect(),
    };
    // Only the vertices the drawn cells use, renumbered.
    let mut remap = vec![u32::MAX; d.cells.vertices.len()];
    let mut vertices: Vec<DVec3> = Vec::new();
    let mut ring_start = vec![0u32];
    let mut ring: Vec<u32> = Vec::new();
    for &i in &cell_points {
        let (s, e) = (
            d.cells.ring_start[i as usize] as usize,
            d.cells.ring_start[i as usize + 1] as usize,
        );
        for &v in &d.cells.ring[s..e] {
            if remap[v as usize] == u32::MAX {
                remap[v as usize] = vertices.len() as u32;
                vertices.push(d.cells.vertices[v as usize]);
            }
            ring.push(remap[v as usize]);
        }
        ring_start.push(ring.len() as u32);
    }
    let mut put_u32 = |b: &mut Vec<u8>, name: &str, v: &[u32]| {
        section(b, name, v.len());
        for x in v {
            b.extend_from_slice(&x.to_le_bytes());
        }
    };
    put_u32(&mut b, "cell_points", &cell_points);
    put_u32(&mut b, "ring_start", &ring_start);
    put_u32(&mut b, "ring", &ring);
    section(&mut b, "vertices", 3 * vertices.len());
    for p in &vertices {
        for c in [p.x, p.y, p.z] {
            b.extend_from_slice(&(c as f32).to_le_bytes());
        }
    }
    layout.insert("defect_cells".into(), serde_json::json!(defects.len()));
    (b, serde_json::Value::Object(layout))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::potential::Kind;

    #[test]
    fn energy_shares_sum_to_n_and_equal_the_total_energy() {
        let set = crate::generate::lp(3, 2).unwrap();
        let pot = Potential::new(Kind::V3, Some(7.0), None, set.len()).unwrap();
        let s = energy_shares(&set.points, &pot);
        let total: f64 = s.iter().sum();
        assert!((total - set.len() as f64).abs() < 1e-9 * set.len() as f64);
        // Brute force for point 0, independently of the share's mean.
        let (e, _) = crate::measure::energy::energy_and_min_distance(&pot, &set.points);
        let pair = pot.pair();
        let e0: f64 = 0.5
            * (1..set.len())
                .map(|j| pair.value(set.points[0].distance(set.points[j])))
                .sum::<f64>();
        assert!((s[0] - e0 / (e / set.len() as f64)).abs() < 1e-12);
    }

    #[test]
    fn nearest_distances_equal_brute_force() {
        let set = crate::generate::random(2000, 5).unwrap();
        let cells = voronoi::cells(&set.points).unwrap();
        let near = nearest_distances(&set.points, &cells);
        for (i, p) in set.points.iter().enumerate() {
            let brute = set
                .points
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, q)| p.distance(*q))
                .fold(f64::INFINITY, f64::min);
            assert_eq!(near[i], brute, "point {i}");
        }
    }

    #[test]
    fn cutoff_energy_shares_track_the_exact_ones() {
        // Above the exact limit the share is local + tail; at the limit both ways are
        // computable: they must agree closely for a short-range potential.
        let set = crate::generate::random(EXACT_ENERGY_UP_TO + 1, 9).unwrap();
        let pot = Potential::new(Kind::V3, Some(7.0), None, set.len()).unwrap();
        let approx = energy_shares(&set.points, &pot);
        let pair = pot.pair();
        let exact: Vec<f64> = (0..set.len())
            .into_par_iter()
            .map(|i| {
                0.5 * (0..set.len())
                    .filter(|&j| j != i)
                    .map(|j| pair.value(set.points[i].distance(set.points[j])))
                    .sum::<f64>()
            })
            .collect();
        let mean = exact.iter().sum::<f64>() / exact.len() as f64;
        let worst = approx
            .iter()
            .zip(&exact)
            .map(|(a, e)| (a - e / mean).abs())
            .fold(0.0, f64::max);
        assert!(worst < 2e-3, "cutoff share off by {worst}");
    }

    #[test]
    fn cells_rings_have_the_neighbour_count_for_generic_points() {
        let set = crate::generate::random(3000, 11).unwrap();
        let cells = voronoi::cells(&set.points).unwrap();
        for i in 0..set.len() {
            let len = cells.ring_start[i + 1] - cells.ring_start[i];
            assert_eq!(len as usize, cells.voronoi.degree[i], "point {i}");
            // Every corner of the ring is a Voronoi vertex of this cell: no point is
            // nearer to it than point i (brute force over all points).
            let s = cells.ring_start[i] as usize;
            let e = cells.ring_start[i + 1] as usize;
            for &v in &cells.ring[s..e] {
                let c = cells.vertices[v as usize];
                let own = c.distance(set.points[i]);
                let nearest = set
                    .points
                    .iter()
                    .map(|q| c.distance(*q))
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    own - nearest < 1e-12,
                    "point {i}: corner {v} is not its own"
                );
            }
        }
    }
}
