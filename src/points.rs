//! `PointSet`: N unit vectors in f64, and the file formats users exchange them in
//! (CSV with an `x,y,z` header, whitespace `.xyz`, numpy `.npy` float64 (N,3), JSON).

use glam::DVec3;
use std::fmt;
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};

/// Points farther than this from the unit sphere are normalized on read, with a warning.
pub const NORM_TOLERANCE: f64 = 1e-9;
/// Two points closer than this (chord) are duplicates: energies and Voronoi cells break.
pub const DUPLICATE_TOLERANCE: f64 = 1e-12;

/// A set of points on the unit sphere, stored as f64 unit vectors.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct PointSet {
    pub points: Vec<DVec3>,
}

/// An error in a point file: which file, which line (1-based, when there is one) and what is wrong.
#[derive(Debug, thiserror::Error)]
pub struct PointsError {
    pub path: PathBuf,
    pub line: Option<usize>,
    pub message: String,
}

impl fmt::Display for PointsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{}: {}", self.path.display(), l, self.message),
            None => write!(f, "{}: {}", self.path.display(), self.message),
        }
    }
}

/// File formats, chosen by extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Csv,
    Xyz,
    Npy,
    Json,
}

impl Format {
    pub fn from_path(path: &Path) -> Result<Format, String> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("csv") => Ok(Format::Csv),
            Some("xyz") | Some("txt") | Some("dat") => Ok(Format::Xyz),
            Some("npy") => Ok(Format::Npy),
            Some("json") => Ok(Format::Json),
            _ => Err(format!(
                "{}: unknown point-file extension; use .csv, .xyz (or .txt), .npy or .json",
                path.display()
            )),
        }
    }
}

/// What reading a file found besides the points: how many were renormalized onto the sphere.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReadReport {
    pub normalized: usize,
}

impl PointSet {
    pub fn new(points: Vec<DVec3>) -> PointSet {
        PointSet { points }
    }

    /// Normalizes every vector (for generators that build off-sphere points).
    pub fn from_directions(points: impl IntoIterator<Item = DVec3>) -> PointSet {
        PointSet {
            points: points.into_iter().map(|p| p.normalize()).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Flat `[x0, y0, z0, x1, …]` view, the layout of `.npy` files and of optimizer state.
    pub fn to_flat(&self) -> Vec<f64> {
        self.points.iter().flat_map(|p| p.to_array()).collect()
    }

    pub fn from_flat(flat: &[f64]) -> PointSet {
        PointSet {
            points: flat
                .chunks_exact(3)
                .map(|c| DVec3::new(c[0], c[1], c[2]))
                .collect(),
        }
    }

    /// Rotates every point by the same rotation (used by symmetry and invariance tests).
    pub fn rotated(&self, q: glam::DQuat) -> PointSet {
        PointSet {
            points: self.points.iter().map(|&p| q * p).collect(),
        }
    }

    /// Finds a pair of points closer than [`DUPLICATE_TOLERANCE`], if any.
    /// Sorting by x and sweeping a window keeps this O(N log N) for sets that are not degenerate.
    pub fn find_duplicate(&self) -> Option<(usize, usize)> {
        let mut idx: Vec<usize> = (0..self.len()).collect();
        idx.sort_by(|&a, &b| self.points[a].x.total_cmp(&self.points[b].x));
        for (k, &a) in idx.iter().enumerate() {
            for &b in &idx[k + 1..] {
                if self.points[b].x - self.points[a].x > DUPLICATE_TOLERANCE {
                    break;
                }
                if self.points[a].distance(self.points[b]) <= DUPLICATE_TOLERANCE {
                    return Some((a.min(b), a.max(b)));
                }
            }
        }
        None
    }

    /// Reads a point file; the format comes from the extension.
    pub fn read(path: &Path) -> Result<(PointSet, ReadReport), PointsError> {
        let err = |line: Option<usize>, message: String| PointsError {
            path: path.to_path_buf(),
            line,
            message,
        };
        let format = Format::from_path(path).map_err(|m| err(None, m))?;
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .and_then(|mut f| f.read_to_end(&mut bytes))
            .map_err(|e| err(None, format!("cannot read: {e}")))?;
        // Each row remembers the line it came from, so later checks can point at it.
        let rows: Vec<(Option<usize>, [f64; 3])> = match format {
            Format::Csv | Format::Xyz => parse_text(&bytes, format).map_err(|(l, m)| err(l, m))?,
            Format::Npy => parse_npy(&bytes).map_err(|(l, m)| err(l, m))?,
            Format::Json => parse_json(&bytes).map_err(|(l, m)| err(l, m))?,
        };
        validate(rows).map_err(|(l, m)| err(l, m))
    }

    /// Writes a point file atomically: a temporary file next to the target, then a rename,
    /// so a failed run never leaves a half-written output. `-` writes CSV to stdout.
    pub fn write(&self, path: &Path) -> Result<(), PointsError> {
        if path.as_os_str() == "-" {
            let stdout = std::io::stdout();
            let mut w = BufWriter::new(stdout.lock());
            return write_csv(self, &mut w)
                .and_then(|_| w.flush())
                .map_err(|e| PointsError {
                    path: path.into(),
                    line: None,
                    message: format!("cannot write to stdout: {e}"),
                });
        }
        let format = Format::from_path(path).map_err(|m| PointsError {
            path: path.into(),
            line: None,
            message: m,
        })?;
        write_atomic(path, |w| match format {
            Format::Csv => write_csv(self, w),
            Format::Xyz => write_xyz(self, w),
            Format::Npy => write_npy(self, w),
            Format::Json => write_json(self, w),
        })
        .map_err(|e| PointsError {
            path: path.into(),
            line: None,
            message: format!("cannot write: {e}"),
        })
    }
}

/// Writes through a temporary file in the target's directory and renames it into place.
pub fn write_atomic(
    path: &Path,
    body: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut w = BufWriter::new(file);
        body(&mut w)?;
        w.flush()?;
        w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

type RowResult = Result<Vec<(Option<usize>, [f64; 3])>, (Option<usize>, String)>;

fn parse_text(bytes: &[u8], format: Format) -> RowResult {
    let text = std::str::from_utf8(bytes).map_err(|_| (None, "file is not UTF-8 text".into()))?;
    let mut rows = Vec::new();
    let mut seen_content = false;
    for (i, raw) in text.lines().enumerate() {
        let lineno = i + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = if format == Format::Csv {
            line.split(',').map(str::trim).collect()
        } else {
            line.split_whitespace().collect()
        };
        // A first non-numeric line is a header (CSV `x,y,z`, or column names in .xyz).
        let first = !seen_content;
        seen_content = true;
        if first && fields.iter().all(|f| f.parse::<f64>().is_err()) {
            let lower: Vec<String> = fields.iter().map(|f| f.to_ascii_lowercase()).collect();
            if lower != ["x", "y", "z"] {
                return Err((
                    Some(lineno),
                    format!("header must be `x,y,z`, found `{line}`"),
                ));
            }
            continue;
        }
        if fields.len() != 3 {
            return Err((
                Some(lineno),
                format!(
                    "expected 3 columns (x, y, z), found {}: `{line}`",
                    fields.len()
                ),
            ));
        }
        let mut v = [0.0; 3];
        for (k, f) in fields.iter().enumerate() {
            v[k] = f.parse::<f64>().map_err(|_| {
                (
                    Some(lineno),
                    format!("column {} is not a number: `{f}`", k + 1),
                )
            })?;
        }
        rows.push((Some(lineno), v));
    }
    Ok(rows)
}

fn parse_npy(bytes: &[u8]) -> RowResult {
    let npy =
        npyz::NpyFile::new(bytes).map_err(|e| (None, format!("not a valid .npy file: {e}")))?;
    let shape = npy.shape().to_vec();
    if shape.len() != 2 || shape[1] != 3 {
        return Err((
            None,
            format!("expected an array of shape (N, 3), found {shape:?}"),
        ));
    }
    if npy.order() != npyz::Order::C {
        return Err((
            None,
            "Fortran-ordered arrays are not supported; save with np.ascontiguousarray".into(),
        ));
    }
    let dtype = npy.dtype();
    let descr = dtype.descr();
    let values: Vec<f64> = match descr.trim_matches('\'') {
        "<f8" | ">f8" => npy
            .into_vec::<f64>()
            .map_err(|e| (None, format!("cannot read float64 data: {e}")))?,
        "<f4" | ">f4" => npy
            .into_vec::<f32>()
            .map_err(|e| (None, format!("cannot read float32 data: {e}")))?
            .into_iter()
            .map(f64::from)
            .collect(),
        other => {
            return Err((
                None,
                format!("dtype {other} is not supported; use float64 or float32"),
            ))
        }
    };
    Ok(values
        .chunks_exact(3)
        .map(|c| (None, [c[0], c[1], c[2]]))
        .collect())
}

fn parse_json(bytes: &[u8]) -> RowResult {
    // Accepts `[[x,y,z], …]` or `{"points": [[x,y,z], …], …}`.
    let value: serde_json::Value =
        serde_json::from_slice(bytes).map_err(|e| (None, format!("invalid JSON: {e}")))?;
    let array = match &value {
        serde_json::Value::Array(a) => a,
        serde_json::Value::Object(o) => match o.get("points") {
            Some(serde_json::Value::Array(a)) => a,
            _ => return Err((None, "JSON object has no \"points\" array".into())),
        },
        _ => {
            return Err((
                None,
                "JSON must be an array of [x,y,z] or {\"points\": …}".into(),
            ))
        }
    };
    array
        .iter()
        .enumerate()
        .map(|(i, row)| {
            let nums = row
                .as_array()
                .filter(|r| r.len() == 3)
                .ok_or_else(|| (None, format!("point {i}: expected [x, y, z], found {row}")))?;
            let mut v = [0.0; 3];
            for (k, n) in nums.iter().enumerate() {
                v[k] = n
                    .as_f64()
                    .ok_or_else(|| (None, format!("point {i}: `{n}` is not a number")))?;
            }
            Ok((None, v))
        })
        .collect()
}

/// Checks coordinates that come from memory (numpy arrays, other bindings) exactly as
/// [`PointSet::read`] checks a file's rows, with the same messages ("point 3: …"): finite,
/// not zero, renormalized when off the sphere by more than [`NORM_TOLERANCE`], no duplicates.
pub fn validate_rows(rows: &[[f64; 3]]) -> Result<(PointSet, ReadReport), String> {
    validate(rows.iter().map(|&r| (None, r)).collect()).map_err(|(_, m)| m)
}

fn validate(
    rows: Vec<(Option<usize>, [f64; 3])>,
) -> Result<(PointSet, ReadReport), (Option<usize>, String)> {
    if rows.is_empty() {
        return Err((None, "no points: the file is empty".into()));
    }
    let mut report = ReadReport::default();
    let mut points = Vec::with_capacity(rows.len());
    for (i, (line, v)) in rows.iter().enumerate() {
        let p = DVec3::from_array(*v);
        let at = |m: String| (*line, format!("point {i}: {m}"));
        if !p.is_finite() {
            return Err(at(format!("coordinates must be finite, found {v:?}")));
        }
        let norm = p.length();
        if norm == 0.0 || !norm.is_normal() {
            return Err(at("zero vector: a point needs a direction".into()));
        }
        let off = (norm - 1.0).abs();
        if off > NORM_TOLERANCE {
            report.normalized += 1;
        }
        // Leave rounding-level norms alone so that files round-trip bit for bit.
        points.push(if off > 4.0 * f64::EPSILON {
            p / norm
        } else {
            p
        });
    }
    let set = PointSet { points };
    if let Some((a, b)) = set.find_duplicate() {
        let line = rows[b].0;
        return Err((
            line,
            format!("points {a} and {b} are duplicates (closer than {DUPLICATE_TOLERANCE:e})"),
        ));
    }
    Ok((set, report))
}

fn write_csv(set: &PointSet, w: &mut dyn Write) -> std::io::Result<()> {
    writeln!(w, "x,y,z")?;
    for p in &set.points {
        // 17 significant digits make the decimal round trip exact.
        writeln!(w, "{:.16e},{:.16e},{:.16e}", p.x, p.y, p.z)?;
    }
    Ok(())
}

fn write_xyz(set: &PointSet, w: &mut dyn Write) -> std::io::Result<()> {
    for p in &set.points {
        writeln!(w, "{:.16e} {:.16e} {:.16e}", p.x, p.y, p.z)?;
    }
    Ok(())
}

fn write_npy(set: &PointSet, w: &mut dyn Write) -> std::io::Result<()> {
    use npyz::WriterBuilder;
    let mut writer = npyz::WriteOptions::<f64>::new()
        .default_dtype()
        .shape(&[set.len() as u64, 3])
        .writer(w)
        .begin_nd()?;
    writer.extend(set.to_flat())?;
    writer.finish()
}

fn write_json(set: &PointSet, w: &mut dyn Write) -> std::io::Result<()> {
    let pts: Vec<[f64; 3]> = set.points.iter().map(|p| p.to_array()).collect();
    serde_json::to_writer(&mut *w, &serde_json::json!({"n": set.len(), "points": pts}))?;
    writeln!(w)
}
