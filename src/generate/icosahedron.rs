//! The regular icosahedron shared by the LP and IEAP generators: 12 unit vertices and
//! 20 faces, each listed counter-clockwise seen from outside.

use glam::DVec3;

pub struct Icosahedron {
    pub vertices: [DVec3; 12],
    pub faces: Vec<[usize; 3]>,
}

impl Icosahedron {
    /// Vertices at the cyclic permutations of (0, ±1, ±φ), normalized: the set is closed
    /// under exact negation, so antipodal symmetry survives floating point.
    pub fn new() -> Icosahedron {
        let phi = (1.0 + 5f64.sqrt()) / 2.0;
        let mut vertices = [DVec3::ZERO; 12];
        let mut k = 0;
        for &a in &[-1.0, 1.0] {
            for &b in &[-phi, phi] {
                vertices[k] = DVec3::new(0.0, a, b).normalize();
                vertices[k + 1] = DVec3::new(a, b, 0.0).normalize();
                vertices[k + 2] = DVec3::new(b, 0.0, a).normalize();
                k += 3;
            }
        }
        // Faces are the triples of mutually adjacent vertices (edge = the shortest distance).
        let edge = (1..12)
            .map(|j| vertices[0].distance(vertices[j]))
            .fold(f64::INFINITY, f64::min);
        let adjacent = |i: usize, j: usize| (vertices[i].distance(vertices[j]) - edge).abs() < 1e-9;
        let mut faces = Vec::with_capacity(20);
        for i in 0..12 {
            for j in i + 1..12 {
                for k in j + 1..12 {
                    if adjacent(i, j) && adjacent(j, k) && adjacent(i, k) {
                        let (a, b, c) = (vertices[i], vertices[j], vertices[k]);
                        // Counter-clockwise from outside: (b−a)×(c−a) points away from the centre.
                        if (b - a).cross(c - a).dot(a + b + c) > 0.0 {
                            faces.push([i, j, k]);
                        } else {
                            faces.push([i, k, j]);
                        }
                    }
                }
            }
        }
        assert_eq!(faces.len(), 20, "icosahedron must have 20 faces");
        Icosahedron { vertices, faces }
    }
}

impl Default for Icosahedron {
    fn default() -> Self {
        Self::new()
    }
}

/// A point of a subdivided icosahedron named exactly by integer barycentric weights on
/// icosahedron vertices: a point on an edge or vertex has the same key from every face,
/// so shared points are counted once and always get the same coordinates.
pub type VertexKey = Vec<(usize, i64)>;

pub fn vertex_key(face: [usize; 3], weights: [i64; 3]) -> VertexKey {
    let mut key: VertexKey = face
        .iter()
        .zip(weights)
        .filter(|(_, w)| *w != 0)
        .map(|(&v, w)| (v, w))
        .collect();
    key.sort_unstable();
    key
}
