//! The colours every picture shares, figures (`plot`) and the HTML viewer (`view`) alike:
//! the neighbour-count palette of the Voronoi cells and the one continuous colour map
//! (viridis). They live in the dependency-free `unisphere-palette` crate, below the figure
//! engine (`unisphere-plot`), so the viewer has them without the `plot` feature.

pub use unisphere_palette::{colour_map, neighbour_colour};
