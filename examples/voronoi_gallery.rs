//! The paper's Voronoi spheres (its Figs. 1–2), as PNG and SVG: 1000 random points (many
//! defects), LP(10, 0) (12 pentagons), and the timing at N = 10⁴:
//!
//! `cargo run --release --example voronoi_gallery -- DIR`
//!
//! The chart figures' gallery is the figure engine's: `cargo run --release -p unisphere-plot
//! --example plot_gallery -- DIR`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::DVec3;
use unisphere::report::plot::voronoi_sphere;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: voronoi_gallery DIR (the folder must exist)")?,
    );
    spheres(&dir)
}

/// (h) Voronoi spheres: 1000 random points (many defects) and LP(10, 0) (12 pentagons).
fn spheres(dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let random = unisphere::generate::random(1000, 7)?.points;
    let lp = unisphere::generate::lp(10, 0)?.points;
    let view = DVec3::new(0.3, -1.0, 0.45);
    for (name, pts, title) in [
        ("h_voronoi_random", &random, "1000 random points"),
        ("h_voronoi_lp", &lp, "LP(10, 0), N = 1002"),
    ] {
        let v = unisphere::measure::voronoi::voronoi(pts)?;
        for ext in ["png", "svg"] {
            let path = dir.join(format!("{name}.{ext}"));
            let t = Instant::now();
            voronoi_sphere(pts, &v.degree, view, title, &path)?;
            println!("{} ({:.2} s)", path.display(), t.elapsed().as_secs_f64());
        }
    }
    // The timing the brief asks for: N = 10⁴.
    let big = unisphere::generate::random(10_000, 8)?.points;
    let v = unisphere::measure::voronoi::voronoi(&big)?;
    let path = dir.join("h_voronoi_random_10k.png");
    let t = Instant::now();
    voronoi_sphere(&big, &v.degree, view, "10 000 random points", &path)?;
    println!("{} ({:.2} s)", path.display(), t.elapsed().as_secs_f64());
    Ok(())
}
