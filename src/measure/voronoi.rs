//! Voronoi neighbours on the sphere, from the convex hull of the points (the spherical
//! Delaunay triangulation is the hull, and the Voronoi diagram is its dual).
//!
//! 1. A start triangulation: the points are projected stereographically from an auxiliary
//!    direction q far from all of them (circles map to circles), delaunator triangulates the
//!    plane, and q's fan closes the sphere; then q is deleted again and its hole is filled
//!    by ear clipping.
//! 2. Exact flips: every edge whose opposite vertex lies outside the plane of a face (robust
//!    `orient3d`, Shewchuk's adaptive exact predicate) is flipped until the triangulation is
//!    the hull of the f64 input. No tie-breaking by floating point decides anything here.
//! 3. Counting: a cell's neighbours are the cells it shares an edge of positive length with.
//!    Four points are co-circular on the sphere exactly when they are coplanar; the Voronoi
//!    edge dual to a hull edge between two coplanar faces has length zero. Such edges are not
//!    counted, and the faces they join form one Voronoi vertex of degree > 3 (a cube's six
//!    face centres, HEALPix and PCS quadruples), reported separately.
//!
//! Zero length is decided with a tolerance as well as exactly: points that are co-circular
//! in exact arithmetic (the cube rotated, HEALPix rings) are coplanar only to the rounding
//! of their f64 coordinates, which leaves Voronoi edges of ~1e-16 / spacing. Edges shorter
//! than [`EDGE_TOLERANCE`] × the mean spacing count as zero, so the counts do not depend on
//! how rounding (or the input's order or orientation) breaks such ties.

use crate::error::{Error, Result};
use glam::{DQuat, DVec3};
use robust::{orient3d, Coord3D};
use std::collections::{BTreeMap, HashMap};

#[derive(Clone, Debug, serde::Serialize)]
pub struct Voronoi {
    /// V_k: how many points have k neighbours, keyed by k.
    pub counts: BTreeMap<usize, usize>,
    /// Indices of the points with k ≠ 6.
    pub defects: Vec<usize>,
    /// Σ_k (6 − k) V_k = 12 + 2 Σ_v (deg v − 3) over the Voronoi vertices v: 12 when every
    /// vertex has degree 3.
    pub euler_sum: i64,
    /// Voronoi vertices where more than three cells meet (co-circular points), by degree.
    pub degenerate_vertices: BTreeMap<usize, usize>,
    /// Their number.
    pub degenerate_vertex_count: usize,
    #[serde(skip)]
    pub degree: Vec<usize>,
    /// The covering radius: the farthest Voronoi vertex from its generators.
    #[serde(skip)]
    pub covering: super::qmc::Covering,
    /// The defects grouped by the Voronoi edges between them.
    pub clusters: DefectClusters,
}

/// The defects in connected groups: two defects sharing a Voronoi edge (of positive length)
/// are in one cluster, whose charge is Σ(6 − k) over its points. A lone 5 is a disclination
/// (charge +1), a 5–7 pair a dislocation (0); on large-N Thomson minima the 12 disclinations
/// grow into scars, chains of alternating 5s and 7s of charge +1 each (Bowick, Nelson and
/// Travesset 2000; Bausch et al. 2003).
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct DefectClusters {
    pub count: usize,
    /// How many clusters have each net charge.
    pub by_charge: BTreeMap<i64, usize>,
    /// How many clusters have each size (defects in the cluster).
    pub by_size: BTreeMap<usize, usize>,
    /// The size of the largest cluster (0 without defects).
    pub largest: usize,
}

impl DefectClusters {
    /// The clusters of the points whose `degree` ≠ 6, joined along `edges` (Voronoi
    /// neighbours, each pair once or twice).
    pub fn new(degree: &[usize], edges: impl IntoIterator<Item = (usize, usize)>) -> Self {
        let defect = |i: usize| degree[i] != 6;
        let mut uf = UnionFind::new(degree.len());
        for (a, b) in edges {
            if defect(a) && defect(b) {
                uf.union(a, b);
            }
        }
        // (size, charge) per root, in index order of the roots.
        let mut of_root: BTreeMap<usize, (usize, i64)> = BTreeMap::new();
        for i in (0..degree.len()).filter(|&i| defect(i)) {
            let c = of_root.entry(uf.find(i)).or_insert((0, 0));
            c.0 += 1;
            c.1 += 6 - degree[i] as i64;
        }
        let mut out = DefectClusters {
            count: of_root.len(),
            ..Default::default()
        };
        for &(size, charge) in of_root.values() {
            *out.by_charge.entry(charge).or_insert(0) += 1;
            *out.by_size.entry(size).or_insert(0) += 1;
            out.largest = out.largest.max(size);
        }
        out
    }
}

/// Voronoi edges shorter than this times the mean spacing √(4π/N) count as length zero.
pub const EDGE_TOLERANCE: f64 = 1e-8;

/// Tries with other auxiliary directions before giving up.
const TRIES: u64 = 6;

pub fn voronoi(pts: &[DVec3]) -> Result<Voronoi> {
    let n = pts.len();
    if n < 4 {
        return Err(Error::TooFewPoints {
            what: "Voronoi neighbours",
            min: 4,
            got: n,
        });
    }
    let hull = (0..TRIES)
        .find_map(|seed| Hull::build(pts, seed))
        .ok_or(Error::Triangulation)?;
    Ok(hull.count(pts))
}

/// The Voronoi cells themselves (for drawing): every Voronoi vertex (the circumcentre of a
/// Delaunay face, on the sphere) and, per point, the ring of vertices around its cell in
/// order. Built on the same exact hull as [`voronoi`], whose counts come along.
#[derive(Clone, Debug)]
pub struct Cells {
    pub voronoi: Voronoi,
    /// Voronoi vertices, one per Delaunay face (unit vectors).
    pub vertices: Vec<DVec3>,
    /// Point i's cell is the polygon `ring[ring_start[i]..ring_start[i + 1]]` (indices into
    /// `vertices`), in one consistent turning sense. Zero-length edges (co-circular points)
    /// appear as repeated positions.
    pub ring_start: Vec<u32>,
    pub ring: Vec<u32>,
    /// The Delaunay faces (point indices); face t's Voronoi vertex is `vertices[t]`.
    pub triangles: Vec<[u32; 3]>,
}

/// The Voronoi cells of `pts` with their neighbour counts (see [`Cells`]).
pub fn cells(pts: &[DVec3]) -> Result<Cells> {
    let n = pts.len();
    if n < 4 {
        return Err(Error::TooFewPoints {
            what: "Voronoi cells",
            min: 4,
            got: n,
        });
    }
    let hull = (0..TRIES)
        .find_map(|seed| Hull::build(pts, seed))
        .ok_or(Error::Triangulation)?;
    let voronoi = hull.count(pts);
    let vertices: Vec<DVec3> = (0..hull.tri.len()).map(|t| hull.centre(pts, t)).collect();
    let mut out = vec![NONE; n];
    for e in 0..hull.twin.len() {
        out[hull.from(e)] = e;
    }
    let mut ring_start = Vec::with_capacity(n + 1);
    let mut ring = Vec::with_capacity(hull.twin.len());
    ring_start.push(0);
    for &first in &out {
        if first == NONE {
            // Not a hull vertex (a duplicate point, say): no cell to draw.
            return Err(Error::Triangulation);
        }
        // Halfedges leaving a point: e, twin(prev(e)), … until e again.
        let mut e = first;
        loop {
            ring.push((e / 3) as u32);
            e = hull.twin[prev(e)];
            if e == first || ring.len() > hull.twin.len() {
                break;
            }
        }
        ring_start.push(ring.len() as u32);
    }
    Ok(Cells {
        voronoi,
        vertices,
        ring_start,
        ring,
        triangles: hull.tri,
    })
}

fn c3(p: DVec3) -> Coord3D<f64> {
    Coord3D {
        x: p.x,
        y: p.y,
        z: p.z,
    }
}

fn orient(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> f64 {
    orient3d(c3(a), c3(b), c3(c), c3(d))
}

const NONE: usize = usize::MAX;

/// A closed triangulated surface: halfedge 3t + k runs from `tri[t][k]` to `tri[t][(k+1)%3]`,
/// and `twin` is the opposite halfedge.
struct Hull {
    tri: Vec<[u32; 3]>,
    twin: Vec<usize>,
    /// +1 or −1: `sign · orient3d(a, b, c, d) > 0` for a face (a, b, c) and a point d inside.
    sign: f64,
}

fn next(e: usize) -> usize {
    if e % 3 == 2 {
        e - 2
    } else {
        e + 1
    }
}

fn prev(e: usize) -> usize {
    if e.is_multiple_of(3) {
        e + 2
    } else {
        e - 1
    }
}

impl Hull {
    fn from(&self, e: usize) -> usize {
        self.tri[e / 3][e % 3] as usize
    }

    /// The exact hull of `pts`, or None when this auxiliary direction failed (the caller tries
    /// another).
    fn build(pts: &[DVec3], seed: u64) -> Option<Hull> {
        let n = pts.len();
        let q = auxiliary_direction(pts, seed);
        let rot = DQuat::from_rotation_arc(q, DVec3::Z);
        let planar: Vec<delaunator::Point> = pts
            .iter()
            .map(|&p| {
                let r = rot * p;
                let s = 1.0 - r.z;
                delaunator::Point {
                    x: r.x / s,
                    y: r.y / s,
                }
            })
            .collect();
        let t = delaunator::triangulate(&planar);
        // With q added, a closed triangulation of n + 1 points has 2(n + 1) − 4 faces, q's
        // fan has one per hull edge; a point delaunator skipped breaks the count.
        if t.triangles.is_empty() || t.triangles.len() / 3 + t.hull.len() != 2 * n - 2 {
            return None;
        }
        let mut h = Hull {
            tri: t
                .triangles
                .chunks_exact(3)
                .map(|c| [c[0] as u32, c[1] as u32, c[2] as u32])
                .collect(),
            twin: t
                .halfedges
                .iter()
                .map(|&e| if e == delaunator::EMPTY { NONE } else { e })
                .collect(),
            sign: 1.0,
        };
        h.fill_hole(pts)?;
        if h.tri.len() != 2 * n - 4 {
            return None;
        }
        h.sign = orientation_sign(pts, &h.tri)?;
        h.flip_to_hull(pts)?;
        Some(h)
    }

    /// Deleting q leaves a hole bounded by the halfedges without a twin; fill it by ear
    /// clipping, each ear chosen with no other hole vertex outside its plane (the hole's own
    /// hull), so the flips that follow have little left to do.
    fn fill_hole(&mut self, pts: &[DVec3]) -> Option<()> {
        let mut open: HashMap<(u32, u32), usize> = HashMap::new();
        let mut succ: HashMap<u32, u32> = HashMap::new();
        for e in 0..self.twin.len() {
            if self.twin[e] == NONE {
                let (a, b) = (self.from(e) as u32, self.from(next(e)) as u32);
                open.insert((a, b), e);
                succ.insert(a, b);
            }
        }
        let start = *succ.keys().min()?;
        let mut ring = vec![start];
        while let Some(&v) = succ.get(ring.last()?) {
            if v == start {
                break;
            }
            ring.push(v);
            if ring.len() > succ.len() {
                return None;
            }
        }
        if ring.len() != succ.len() || ring.len() < 3 {
            return None;
        }
        // The orientation of the delaunator faces, to orient the ears like them.
        let sign = orientation_sign(pts, &self.tri)?;
        let p = |v: u32| pts[v as usize];
        while ring.len() > 3 {
            let k = ring.len();
            let ear = (0..k).find(|&i| {
                let (u0, u1, u2) = (ring[i], ring[(i + 1) % k], ring[(i + 2) % k]);
                let (a, b, c) = (p(u2), p(u1), p(u0));
                ring.iter()
                    .filter(|&&v| v != u0 && v != u1 && v != u2)
                    .all(|&v| sign * orient(a, b, c, p(v)) >= 0.0)
            })?;
            let (u0, u1, u2) = (ring[ear], ring[(ear + 1) % k], ring[(ear + 2) % k]);
            self.add_face([u2, u1, u0], &mut open);
            ring.remove((ear + 1) % k);
        }
        self.add_face([ring[2], ring[1], ring[0]], &mut open);
        open.is_empty().then_some(())
    }

    fn add_face(&mut self, f: [u32; 3], open: &mut HashMap<(u32, u32), usize>) {
        let base = 3 * self.tri.len();
        self.tri.push(f);
        self.twin.extend([NONE; 3]);
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            let e = base + k;
            match open.remove(&(b, a)) {
                Some(o) => {
                    self.twin[e] = o;
                    self.twin[o] = e;
                }
                None => {
                    open.insert((a, b), e);
                }
            }
        }
    }

    /// Lawson flips decided by the exact predicate: an edge whose opposite vertex lies
    /// outside the plane of the face across it is not a hull edge.
    fn flip_to_hull(&mut self, pts: &[DVec3]) -> Option<()> {
        let mut stack: Vec<usize> = (0..self.twin.len()).filter(|&e| e < self.twin[e]).collect();
        let mut budget = 10 * pts.len() + 1000;
        while let Some(e) = stack.pop() {
            let f = self.twin[e];
            let (a, b, c, d) = (
                self.from(e),
                self.from(next(e)),
                self.from(prev(e)),
                self.from(prev(f)),
            );
            if c == d || self.sign * orient(pts[a], pts[b], pts[c], pts[d]) >= 0.0 {
                continue;
            }
            budget = budget.checked_sub(1)?;
            stack.extend(self.flip(e));
        }
        Some(())
    }

    /// Flips the edge of halfedge e: faces (a, b, c) and (b, a, d) become (a, d, c) and
    /// (d, b, c). Returns the four outer halfedges to check again.
    fn flip(&mut self, e: usize) -> [usize; 4] {
        let f = self.twin[e];
        let (t1, t2) = (e / 3, f / 3);
        let (a, b, c, d) = (
            self.from(e) as u32,
            self.from(next(e)) as u32,
            self.from(prev(e)) as u32,
            self.from(prev(f)) as u32,
        );
        let x_bc = self.twin[next(e)];
        let x_ca = self.twin[prev(e)];
        let x_ad = self.twin[next(f)];
        let x_db = self.twin[prev(f)];
        self.tri[t1] = [a, d, c];
        self.tri[t2] = [d, b, c];
        let link = |h: &mut Hull, x: usize, y: usize| {
            h.twin[x] = y;
            h.twin[y] = x;
        };
        link(self, 3 * t1, x_ad);
        link(self, 3 * t1 + 1, 3 * t2 + 2);
        link(self, 3 * t1 + 2, x_ca);
        link(self, 3 * t2, x_db);
        link(self, 3 * t2 + 1, x_bc);
        [3 * t1, 3 * t1 + 2, 3 * t2, 3 * t2 + 1]
    }

    /// The Voronoi vertex of face t: its outward normal, the circumcentre of its cap.
    fn centre(&self, pts: &[DVec3], t: usize) -> DVec3 {
        let [a, b, c] = self.tri[t].map(|v| pts[v as usize]);
        (self.sign * (b - a).cross(c - a)).normalize_or_zero()
    }

    /// Neighbour counts over edges of positive length, and the degenerate Voronoi vertices.
    fn count(&self, pts: &[DVec3]) -> Voronoi {
        let n = pts.len();
        let spacing = (4.0 * std::f64::consts::PI / n as f64).sqrt();
        let centres: Vec<DVec3> = (0..self.tri.len()).map(|t| self.centre(pts, t)).collect();
        let zero_length = |e: usize| {
            let f = self.twin[e];
            let (a, b, c, d) = (
                self.from(e),
                self.from(next(e)),
                self.from(prev(e)),
                self.from(prev(f)),
            );
            orient(pts[a], pts[b], pts[c], pts[d]) == 0.0
                || centres[e / 3].distance(centres[f / 3]) <= EDGE_TOLERANCE * spacing
        };
        let mut degree = vec![0usize; n];
        let mut cluster = UnionFind::new(self.tri.len());
        let mut real = vec![false; self.twin.len()];
        for e in 0..self.twin.len() {
            let f = self.twin[e];
            if e > f {
                continue;
            }
            if zero_length(e) {
                cluster.union(e / 3, f / 3);
            } else {
                real[e] = true;
                real[f] = true;
                degree[self.from(e)] += 1;
                degree[self.from(f)] += 1;
            }
        }
        // A Voronoi vertex's degree: the edges of positive length around its cluster of faces.
        let mut vertex_degree: HashMap<usize, usize> = HashMap::new();
        for (e, _) in real.iter().enumerate().filter(|(_, &r)| r) {
            *vertex_degree.entry(cluster.find(e / 3)).or_insert(0) += 1;
        }
        let mut degenerate_vertices = BTreeMap::new();
        for &d in vertex_degree.values().filter(|&&d| d > 3) {
            *degenerate_vertices.entry(d).or_insert(0) += 1;
        }
        let mut counts = BTreeMap::new();
        for &d in &degree {
            *counts.entry(d).or_insert(0) += 1;
        }
        let edges = (0..self.twin.len())
            .filter(|&e| real[e])
            .map(|e| (self.from(e), self.from(next(e))));
        let clusters = DefectClusters::new(&degree, edges);
        Voronoi {
            counts,
            defects: (0..n).filter(|&i| degree[i] != 6).collect(),
            euler_sum: degree.iter().map(|&d| 6 - d as i64).sum(),
            degenerate_vertex_count: degenerate_vertices.values().sum(),
            degenerate_vertices,
            degree,
            covering: super::qmc::covering_from_faces(pts, &self.tri, &centres),
            clusters,
        }
    }
}

/// The sign that makes `orient3d(face, inside) > 0`, from the face that decides it most
/// clearly (an inside point: the centroid). None when the points are all coplanar.
fn orientation_sign(pts: &[DVec3], tri: &[[u32; 3]]) -> Option<f64> {
    let centroid = pts.iter().copied().sum::<DVec3>() / pts.len() as f64;
    let best = tri
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|v| pts[v as usize]);
            orient(a, b, c, centroid)
        })
        .max_by(|x, y| x.abs().total_cmp(&y.abs()))?;
    (best != 0.0).then_some(best.signum())
}

/// A direction far from every point (the best of a few seeded candidates), to project from.
fn auxiliary_direction(pts: &[DVec3], seed: u64) -> DVec3 {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed_0000 + seed);
    let mut best = (f64::NEG_INFINITY, DVec3::Z);
    for _ in 0..8 {
        let v = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if !(0.1..=1.0).contains(&v.length()) {
            continue;
        }
        let v = v.normalize();
        let nearest = pts
            .iter()
            .map(|p| p.distance_squared(v))
            .fold(f64::INFINITY, f64::min);
        if nearest > best.0 {
            best = (nearest, v);
        }
    }
    best.1
}

struct UnionFind(Vec<usize>);

impl UnionFind {
    fn new(n: usize) -> UnionFind {
        UnionFind((0..n).collect())
    }
    fn find(&mut self, mut x: usize) -> usize {
        while self.0[x] != x {
            self.0[x] = self.0[self.0[x]];
            x = self.0[x];
        }
        x
    }
    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        self.0[ra] = rb;
    }
}
