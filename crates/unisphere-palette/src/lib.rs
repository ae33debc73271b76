//! The colours every picture shares, figures (`plot`) and the HTML viewer (`view`) alike:
//! the neighbour-count palette of the Voronoi cells, and the one continuous colour map
//! (viridis, perceptually uniform and colour-blind safe) of the colour bars and the viewer's
//! energy and spacing colours. Below the figure engine, so the viewer needs no plotters.

/// Viridis at eleven evenly spaced stops (matplotlib's values, rounded to 8 bits).
const STOPS: [[u8; 3]; 11] = [
    [68, 1, 84],
    [72, 35, 116],
    [64, 67, 135],
    [52, 94, 141],
    [41, 120, 142],
    [32, 144, 140],
    [34, 167, 132],
    [68, 190, 112],
    [121, 209, 81],
    [189, 222, 38],
    [253, 231, 37],
];

/// The colour of `t` in [0, 1] (clamped; NaN gives the low end).
pub fn colour_map(t: f64) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    std::array::from_fn(|c| (a[c] as f64 + f * (b[c] as f64 - a[c] as f64)).round() as u8)
}

/// The fill of a cell with `k` neighbours: hexagons calm, each defect kind its own colour.
pub fn neighbour_colour(k: usize) -> [u8; 3] {
    match k {
        6 => [218, 226, 236],
        5 => [214, 39, 40],
        7 => [31, 119, 180],
        4 => [255, 165, 0],
        8 => [44, 160, 44],
        3 => [140, 86, 75],
        9 => [148, 103, 189],
        10 => [227, 119, 194],
        11 => [188, 189, 34],
        _ => [23, 190, 207],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_and_stops_are_viridis_and_luminance_grows() {
        assert_eq!(colour_map(0.0), STOPS[0]);
        assert_eq!(colour_map(1.0), STOPS[10]);
        assert_eq!(colour_map(0.5), STOPS[5]);
        assert_eq!(colour_map(-3.0), STOPS[0]);
        let lum = |c: [u8; 3]| 0.2126 * c[0] as f64 + 0.7152 * c[1] as f64 + 0.0722 * c[2] as f64;
        let mut last = -1.0;
        for k in 0..=100 {
            let l = lum(colour_map(k as f64 / 100.0));
            assert!(l > last, "luminance must grow along the map (t = {k}/100)");
            last = l;
        }
    }
}
