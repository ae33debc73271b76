//! Figures: the figure engine (`unisphere-plot`: panels, ticks, legends, layout, PNG and
//! SVG, the embedded font; see its docs for what it promises), re-exported here whole, plus
//! what needs the library: the paper's Voronoi spheres ([`voronoi_sphere`], on
//! `measure::voronoi` and the engine's canvas) and files written atomically ([`render`]).
//!
//! ```no_run
//! use unisphere::report::plot::{render, Figure, Layer, Mark, Panel, Scale, Series};
//! let n: Vec<f64> = (1..=20).map(|k| 100.0 * k as f64).collect();
//! let std: Vec<f64> = n.iter().map(|n| 0.02 + 0.5 / n.sqrt()).collect();
//! let mut panel = Panel::new("STD/mean vs N", "N", "STD/mean");
//! panel.x_scale = Scale::Log;
//! panel.layers.push(Layer::Series(Series::new("V3, α = 7", n, std, Mark::LinePoints)));
//! render(&Figure::new("finite-N effect", vec![panel]), "fig.png".as_ref()).unwrap();
//! ```
//!
//! Files are written atomically (temporary file + rename, `points::write_atomic`; devices
//! and pipes in place) into a folder that must exist.
//!
//! The Voronoi sphere ([`voronoi_sphere`]) rasterises each visible pixel's nearest point
//! exactly (a cell grid keeps N = 10⁴ well under a second) and colours it by that point's
//! neighbour count ([`neighbour_colour`]); [`rasterise_hemisphere`] exposes the raster;
//! [`voronoi_sphere_sized`] sets the disc's size.

mod voronoi;

use std::path::Path;

pub use crate::report::palette::neighbour_colour;
pub use unisphere_plot::*;
pub use voronoi::{rasterise_hemisphere, voronoi_sphere, voronoi_sphere_sized, Hemisphere};

/// Draws `fig` into `path`; the format comes from the extension (.png / .svg). The file is
/// written atomically (temporary file + rename) and its folder must exist.
pub fn render(fig: &Figure, path: &Path) -> Result<(), PlotError> {
    render_with(fig, path, write_file)
}

/// The library's figure write: atomic for regular files.
fn write_file(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    crate::points::write_atomic(path, |w| w.write_all(bytes))
}

fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), PlotError> {
    write_file(path, bytes).map_err(|e| PlotError::write(path, e))
}
