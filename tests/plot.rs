//! The library's figures on the engine (crates/unisphere-plot, whose own tests cover the
//! charts): the Voronoi sphere renders to valid PNG and SVG, its raster is the brute-force
//! nearest point, bad input gives errors, and figures are written atomically: unwritable
//! paths give errors and leave no files.

#[path = "../crates/unisphere-plot/tests/common/mod.rs"]
mod shared;

use glam::DVec3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use shared::{assert_no_temp_files, close, decode_png, parse_svg, rng};
use unisphere::report::plot::{
    png, rasterise_hemisphere, render, voronoi_sphere, voronoi_sphere_sized, Figure, Panel,
    PlotError,
};

fn random_unit(rng: &mut ChaCha8Rng, n: usize) -> Vec<DVec3> {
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
fn a_voronoi_sphere_renders_to_png_and_svg() {
    let dir = tempfile::tempdir().unwrap();
    let mut r = rng(1);

    // (h) a Voronoi sphere.
    let pts = random_unit(&mut r, 600);
    let nb = unisphere::measure::voronoi::voronoi(&pts).unwrap().degree;
    let png_path = dir.path().join("h.png");
    voronoi_sphere_sized(&pts, &nb, DVec3::X, "random", 300, &png_path).unwrap();
    let (w, h, _) = decode_png(&std::fs::read(&png_path).unwrap());
    assert!(w > 300 && h > 300, "the disc and the legend fit: {w} × {h}");
    let svg_path = dir.path().join("h.svg");
    voronoi_sphere(&pts, &nb, DVec3::X, "random", &svg_path).unwrap();
    let svg = std::fs::read(&svg_path).unwrap();
    let (_, _, all) = parse_svg(&svg);
    assert!(all.contains("random") && all.contains("6 neighbours"));
    check_vector_cells(&svg, &pts, &nb, DVec3::X, 900);
    assert_no_temp_files(dir.path());
}

#[test]
fn voronoi_raster_is_the_brute_force_nearest_point() {
    let mut r = rng(7);
    for (n, view) in [
        (1usize, DVec3::Z),
        (40, DVec3::new(1.0, -2.0, 0.5)),
        (3000, DVec3::new(-0.3, 0.1, -1.0)),
    ] {
        let pts = random_unit(&mut r, n);
        let size = 257;
        let hemi = rasterise_hemisphere(&pts, view, size).unwrap();
        let (v, right, up) = hemi.basis();
        assert!(
            (v - view.normalize()).length() < 1e-12,
            "the view is the viewer's direction"
        );
        assert!(right.dot(up).abs() < 1e-12 && right.dot(v).abs() < 1e-12);
        assert!(
            (right.cross(up) - v).length() < 1e-12,
            "right-handed screen"
        );
        let radius = size as f64 / 2.0 - 1.0;
        let mut inside = 0;
        for _ in 0..4000 {
            let (px, py) = (r.random_range(0..size), r.random_range(0..size));
            // The orthographic projection, written out here independently.
            let u = (px as f64 + 0.5 - size as f64 / 2.0) / radius;
            let w = (size as f64 / 2.0 - (py as f64 + 0.5)) / radius;
            if u * u + w * w > 1.0 {
                assert_eq!(hemi.cell(px, py), None, "outside the disc");
                continue;
            }
            inside += 1;
            let q = u * right + w * up + (1.0 - u * u - w * w).sqrt() * v;
            let got = hemi.pixel_point(px, py).unwrap();
            assert!((got - q).length() < 1e-12);
            let cell = hemi.cell(px, py).unwrap();
            let (best, d) = pts
                .iter()
                .enumerate()
                .map(|(i, p)| (i, p.distance(q)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            // Equal only up to a tie of exactly equal chords.
            assert!(
                cell == best || (pts[cell].distance(q) - d).abs() < 1e-15,
                "pixel ({px}, {py}): cell {cell}, nearest {best}"
            );
        }
        assert!(inside > 2500, "π/4 of the pixels lie in the disc: {inside}");
    }
}

#[test]
fn voronoi_sphere_colours_cells_by_neighbour_count() {
    // Two points, ±z; seen from +z the whole disc is the cell of point 0. With 5
    // neighbours it is red (shaded), with 6 the calm colour.
    let pts = [DVec3::Z, -DVec3::Z];
    let dir = tempfile::tempdir().unwrap();
    for (k, rgb) in [(5usize, [214u8, 39, 40]), (6, [218, 226, 236])] {
        let path = dir.path().join(format!("two{k}.png"));
        voronoi_sphere_sized(&pts, &[k, 3], DVec3::Z, "", 101, &path).unwrap();
        let (w, _, px) = decode_png(&std::fs::read(&path).unwrap());
        // The disc's centre, 4-pixel margin (3 % of 101 → at least 4), no title.
        let margin = 4;
        let centre = px[(margin + 50) * w as usize + margin + 50];
        assert!(
            close(centre, rgb),
            "k = {k}: centre is {centre:?}, want {rgb:?}"
        );
    }
}

#[test]
fn voronoi_input_errors() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v.png");
    let pts = vec![DVec3::X, DVec3::Y, DVec3::Z, -DVec3::X];
    let err =
        |pts: &[DVec3], nb: &[usize], view: DVec3| match voronoi_sphere(pts, nb, view, "", &path) {
            Err(e @ PlotError::Input { .. }) => e.to_string(),
            other => panic!("expected an input error, got {other:?}"),
        };
    assert!(err(&[], &[], DVec3::Z).contains("no points"));
    assert!(err(&pts, &[6, 6], DVec3::Z).contains("2 neighbour counts for 4 points"));
    let mut bad = pts.clone();
    bad[2] = DVec3::new(f64::NAN, 0.0, 0.0);
    assert!(err(&bad, &[6; 4], DVec3::Z).contains("point 2"));
    bad[2] = DVec3::new(0.0, 0.0, 2.0);
    assert!(err(&bad, &[6; 4], DVec3::Z).contains("not a unit vector"));
    assert!(err(&pts, &[6; 4], DVec3::ZERO).contains("view direction"));
    assert!(!path.exists());
    assert_no_temp_files(dir.path());
}

#[test]
fn unwritable_paths_give_errors_and_leave_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let fig = Figure::new("t", vec![Panel::new("p", "x", "y")]);
    let pts = vec![DVec3::X, DVec3::Y, DVec3::Z, -DVec3::X];

    // The target is a folder: the temporary file is written, the rename fails.
    let folder = dir.path().join("taken.png");
    std::fs::create_dir(&folder).unwrap();
    match render(&fig, &folder) {
        Err(PlotError::Write { path, .. }) => assert_eq!(path, folder),
        other => panic!("expected a write error, got {other:?}"),
    }
    let folder_svg = dir.path().join("taken.svg");
    std::fs::create_dir(&folder_svg).unwrap();
    assert!(matches!(
        voronoi_sphere_sized(&pts, &[6; 4], DVec3::Z, "", 64, &folder_svg),
        Err(PlotError::Write { .. })
    ));
    assert_no_temp_files(dir.path());

    // A missing folder is named.
    let missing = dir.path().join("no/such/dir/fig.png");
    let e = render(&fig, &missing).unwrap_err();
    assert!(matches!(e, PlotError::MissingFolder { .. }), "{e:?}");
    assert!(e.to_string().contains("does not exist"), "{e}");
    assert!(matches!(
        voronoi_sphere(&pts, &[6; 4], DVec3::Z, "", &missing),
        Err(PlotError::MissingFolder { .. })
    ));

    // An unknown extension says which ones work.
    for name in ["fig.jpg", "fig"] {
        let e = render(&fig, &dir.path().join(name)).unwrap_err();
        assert!(e.to_string().contains(".png or .svg"), "{e}");
    }
    assert_no_temp_files(dir.path());
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(left.len(), 2, "only the two folders made here");
}

#[test]
fn voronoi_ten_thousand_points_is_quick() {
    // The brief's budget: N = 10⁴ in about a second (a 900-pixel disc). Generous bound for
    // a shared 2-core machine; the point is the grid search, not brute force (~10× slower).
    let mut r = rng(11);
    let pts = random_unit(&mut r, 10_000);
    let nb = vec![6; pts.len()];
    let dir = tempfile::tempdir().unwrap();
    let t = std::time::Instant::now();
    voronoi_sphere(
        &pts,
        &nb,
        DVec3::new(1.0, 1.0, 1.0),
        "10⁴",
        &dir.path().join("big.png"),
    )
    .unwrap();
    let secs = t.elapsed().as_secs_f64();
    assert!(secs < 10.0, "N = 10⁴ took {secs:.2} s");
}

/// The Voronoi SVG is vector cells: no embedded image; one polygon per visible cell, inside
/// the disc; and the polygon under a pixel is the cell of the nearest point there (the
/// exact raster, brute-force-tested) for all but the pixels on cell borders.
fn check_vector_cells(svg: &[u8], pts: &[DVec3], nb: &[usize], view: DVec3, disc: u32) {
    let text = std::str::from_utf8(svg).unwrap();
    assert!(
        !text.contains("<image") && !text.contains("base64"),
        "a raster in the SVG"
    );
    let doc = roxmltree::Document::parse(text).unwrap();
    let g = doc
        .descendants()
        .find(|n| n.attribute("id") == Some("cells"))
        .expect("the cells group");
    let num = |n: roxmltree::Node, a: &str| n.attribute(a).unwrap().parse::<f64>().unwrap();
    let (cx, cy, r) = (num(g, "data-cx"), num(g, "data-cy"), num(g, "data-r"));
    let mut polys: Vec<(usize, Vec<(f64, f64)>)> = Vec::new();
    for p in g.children().filter(|n| n.has_tag_name("polygon")) {
        let i: usize = p.attribute("data-point").unwrap().parse().unwrap();
        let k: usize = p.attribute("data-k").unwrap().parse().unwrap();
        assert_eq!(k, nb[i], "polygon {i}'s count");
        let v: Vec<(f64, f64)> = p
            .attribute("points")
            .unwrap()
            .split(' ')
            .map(|xy| {
                let (x, y) = xy.split_once(',').unwrap();
                (x.parse().unwrap(), y.parse().unwrap())
            })
            .collect();
        for &(x, y) in &v {
            assert!(
                ((x - cx).powi(2) + (y - cy).powi(2)).sqrt() <= r + 0.02,
                "polygon {i} leaves the disc at ({x}, {y})"
            );
        }
        polys.push((i, v));
    }
    let inside = |(x, y): (f64, f64), v: &[(f64, f64)]| {
        let mut c = false;
        for k in 0..v.len() {
            let (a, b) = (v[k], v[(k + 1) % v.len()]);
            if (a.1 > y) != (b.1 > y) && x < a.0 + (y - a.1) * (b.0 - a.0) / (b.1 - a.1) {
                c = !c;
            }
        }
        c
    };
    let hemi = rasterise_hemisphere(pts, view, disc).unwrap();
    let (mut agree, mut total) = (0usize, 0usize);
    let half = disc as f64 / 2.0;
    for py in (0..disc).step_by(7) {
        for px in (0..disc).step_by(7) {
            let Some(c) = hemi.cell(px, py) else { continue };
            let q = (cx + px as f64 + 0.5 - half, cy + py as f64 + 0.5 - half);
            let hit: Vec<usize> = polys
                .iter()
                .filter(|(_, v)| inside(q, v))
                .map(|(i, _)| *i)
                .collect();
            total += 1;
            agree += (hit == [c]) as usize;
        }
    }
    let share = agree as f64 / total as f64;
    assert!(
        total > 10_000 && share > 0.97,
        "polygons agree with the raster at {share} of {total} pixels"
    );
}
