//! `PointSet`: N unit vectors in f64, and the file formats users exchange them in (CSV with
//! `x,y,z`, `theta,phi` or `lon,lat` columns, whitespace or molecular `.xyz`, numpy `.npy`
//! float64 (N,3), JSON); see [`Format`].

use crate::error::{FormatError, ParseError, PointsErrorKind, RowError};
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

/// An error in a point file: which file, which line (1-based, when there is one) and what is
/// wrong (worded as `path:line: what`).
#[derive(Debug, thiserror::Error)]
pub struct PointsError {
    pub path: PathBuf,
    pub line: Option<usize>,
    /// What is wrong. Not a `#[source]`: the message already says it, and a chain printer
    /// (anyhow's `{:#}`) would say it twice.
    pub kind: PointsErrorKind,
}

impl fmt::Display for PointsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{}: {}", self.path.display(), l, self.kind),
            None => write!(f, "{}: {}", self.path.display(), self.kind),
        }
    }
}

/// File formats. Reading tells the variants of one extension apart by their content;
/// writing takes the variant asked for (the extension's default otherwise).
///
/// - `csv`: a header, then one point a line. `x,y,z` are Cartesian coordinates;
///   `theta,phi` are healpy's spherical coordinates in radians (θ the colatitude in [0, π],
///   from +z; φ the longitude from +x towards +y); `lon,lat` are degrees (lat = 90° − θ).
/// - `xyz`: whitespace-separated `x y z` lines (`.txt` too), or molecular XYZ as the
///   Cambridge Cluster Database and molecular viewers write it: a count line, a comment
///   line, then `symbol x y z` lines (written with the symbol `X`).
/// - `npy`: numpy float64 (or float32) arrays of shape (N, 3).
/// - `json`: `[[x, y, z], …]` or `{"points": [[x, y, z], …]}`.
///
/// `.dat` is refused: it names no layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum Format {
    /// CSV with an `x,y,z` header.
    Csv,
    /// CSV with a `theta,phi` header: healpy's colatitude and longitude in radians.
    #[cfg_attr(feature = "cli", value(name = "theta-phi"))]
    ThetaPhi,
    /// CSV with a `lon,lat` header, in degrees.
    #[cfg_attr(feature = "cli", value(name = "lon-lat"))]
    LonLat,
    /// Whitespace-separated `x y z` lines.
    Xyz,
    /// Molecular XYZ: a count line, a comment line, `symbol x y z` lines.
    #[cfg_attr(feature = "cli", value(name = "xyz-molecular"))]
    XyzMolecular,
    /// numpy `.npy`, float64, shape (N, 3).
    Npy,
    /// JSON `{"n": N, "points": [[x, y, z], …]}`.
    Json,
}

impl Format {
    /// The format an extension names (its default variant), or why there is none.
    pub fn from_path(path: &Path) -> Result<Format, FormatError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("csv") => Ok(Format::Csv),
            Some("xyz") | Some("txt") => Ok(Format::Xyz),
            Some("npy") => Ok(Format::Npy),
            Some("json") => Ok(Format::Json),
            Some("dat") => Err(FormatError::Dat),
            _ => Err(FormatError::Unknown),
        }
    }

    /// Formats that share a reader: the content tells them apart.
    fn family(self) -> Format {
        match self {
            Format::Csv | Format::ThetaPhi | Format::LonLat => Format::Csv,
            Format::Xyz | Format::XyzMolecular => Format::Xyz,
            f => f,
        }
    }
}

/// `<out>.partial.<ext>`: where an interrupted run leaves its best points, next to `out`
/// (`best.npy` → `best.partial.npy`). None for stdout.
pub fn partial_path(out: &Path) -> Option<PathBuf> {
    if out.as_os_str() == "-" {
        return None;
    }
    let stem = out.file_stem()?.to_str()?;
    let name = match out.extension().and_then(|e| e.to_str()) {
        Some(ext) => format!("{stem}.partial.{ext}"),
        None => format!("{stem}.partial"),
    };
    Some(out.with_file_name(name))
}

/// Checks, before any work, that `path` can take the points: a known format, not a
/// directory, in a directory that exists. Returns the format it will be written in.
pub fn check_output(path: &Path, format: Option<Format>) -> Result<Format, PointsError> {
    let err = |kind: PointsErrorKind| PointsError {
        path: path.to_path_buf(),
        line: None,
        kind,
    };
    if path.as_os_str() == "-" {
        return Ok(format.unwrap_or(Format::Csv));
    }
    if path.is_dir() {
        return Err(err(PointsErrorKind::OutputIsDirectory));
    }
    let format = match format {
        Some(f) => f,
        None => Format::from_path(path).map_err(|e| err(e.into()))?,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            return Err(err(PointsErrorKind::NoDirectory(dir.to_path_buf())));
        }
    }
    check_writable(path).map_err(|e| err(PointsErrorKind::NotWritable(e)))?;
    Ok(format)
}

/// The point count a file declares in its header, read without the data: `.npy` only (its
/// shape), None otherwise or when the header does not parse. For guards that must refuse
/// a size before reading a large file.
pub fn peek_len(path: &Path) -> Option<usize> {
    if Format::from_path(path).ok()? != Format::Npy {
        return None;
    }
    let file = std::fs::File::open(path).ok()?;
    let npy = npyz::NpyFile::new(std::io::BufReader::new(file)).ok()?;
    match npy.shape() {
        [n, 3] => usize::try_from(*n).ok(),
        _ => None,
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

    /// Reads a point file; the format comes from the extension, the variant from the content.
    pub fn read(path: &Path) -> Result<(PointSet, ReadReport), PointsError> {
        PointSet::read_as(path, None)
    }

    /// Reads a point file in `format` (None: from the extension); `-` reads stdin, which
    /// needs the format.
    pub fn read_as(
        path: &Path,
        format: Option<Format>,
    ) -> Result<(PointSet, ReadReport), PointsError> {
        let err = |kind: PointsErrorKind| PointsError {
            path: path.to_path_buf(),
            line: None,
            kind,
        };
        let stdin = path.as_os_str() == "-";
        let format = match (format, stdin) {
            (Some(f), _) => f,
            (None, true) => return Err(err(PointsErrorKind::StdinNeedsFormat)),
            (None, false) => Format::from_path(path).map_err(|e| err(e.into()))?,
        };
        if !stdin && path.is_dir() {
            return Err(err(PointsErrorKind::InputIsDirectory));
        }
        let mut bytes = Vec::new();
        let read = if stdin {
            std::io::stdin().lock().read_to_end(&mut bytes)
        } else {
            std::fs::File::open(path).and_then(|mut f| f.read_to_end(&mut bytes))
        };
        read.map_err(|e| err(PointsErrorKind::Read(e)))?;
        PointSet::parse(&bytes, format).map_err(|(line, e)| PointsError {
            path: path.to_path_buf(),
            line,
            kind: e.into(),
        })
    }

    /// Parses the bytes of a point file in `format` (its variant from the content). Errors
    /// carry the 1-based line where there is one. Never panics, whatever the bytes.
    pub fn parse(
        bytes: &[u8],
        format: Format,
    ) -> Result<(PointSet, ReadReport), (Option<usize>, ParseError)> {
        // Each row remembers the line it came from, so later checks can point at it.
        let rows = match format.family() {
            Format::Csv => parse_csv(bytes)?,
            Format::Xyz => parse_xyz(bytes)?,
            Format::Npy => parse_npy(bytes)?,
            _ => parse_json(bytes)?,
        };
        validate(rows).map_err(|(line, e)| (line, e.into()))
    }

    /// Writes a point file atomically: a temporary file next to the target, then a rename,
    /// so a failed run never leaves a half-written output. `-` writes CSV to stdout.
    pub fn write(&self, path: &Path) -> Result<(), PointsError> {
        self.write_as(path, None)
    }

    /// As [`PointSet::write`], in `format` (None: the extension's).
    pub fn write_as(&self, path: &Path, format: Option<Format>) -> Result<(), PointsError> {
        self.write_stoppable(path, format, &|| false).map(|_| ())
    }

    /// As [`PointSet::write_as`], and abandoned (the temporary file removed, the target
    /// untouched) as soon as `stop()` says so, checked at every buffer flush: then
    /// `Ok(Written::Abandoned)`. An abandoned write is an outcome, not an error.
    pub fn write_stoppable(
        &self,
        path: &Path,
        format: Option<Format>,
        stop: &dyn Fn() -> bool,
    ) -> Result<Written, PointsError> {
        let format = check_output(path, format)?;
        let body = |w: &mut dyn Write| match format {
            Format::Csv => write_csv(self, w),
            Format::ThetaPhi => write_theta_phi(self, w),
            Format::LonLat => write_lon_lat(self, w),
            Format::Xyz => write_xyz(self, w),
            Format::XyzMolecular => write_xyz_molecular(self, w),
            Format::Npy => write_npy(self, w),
            Format::Json => write_json(self, w),
        };
        let fail = |e: std::io::Error| PointsError {
            path: path.into(),
            line: None,
            kind: if path.as_os_str() == "-" {
                PointsErrorKind::WriteStdout(e)
            } else {
                PointsErrorKind::Write(e)
            },
        };
        let done = if path.as_os_str() == "-" {
            let stdout = std::io::stdout();
            let mut w = BufWriter::new(Stoppable {
                inner: stdout.lock(),
                stop,
            });
            body(&mut w).and_then(|_| w.flush())
        } else {
            write_atomic_stoppable(path, stop, body)
        };
        match done {
            Ok(()) => Ok(Written::Whole),
            Err(e) if is_stopped(&e) => Ok(Written::Abandoned),
            Err(e) => Err(fail(e)),
        }
    }
}

/// What a stoppable write did: wrote the whole file, or abandoned it on request (nothing
/// written, no temporary file left).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Written {
    Whole,
    Abandoned,
}

/// The error of a write abandoned on request. Not `ErrorKind::Interrupted`: `write_all`
/// retries those forever.
#[derive(Debug)]
struct StopWrite;

impl fmt::Display for StopWrite {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("write abandoned on request")
    }
}

impl std::error::Error for StopWrite {}

fn stop_error() -> std::io::Error {
    std::io::Error::other(StopWrite)
}

/// Whether `e` is a write abandoned on request (by [`write_atomic_stoppable`]).
pub fn is_stopped(e: &std::io::Error) -> bool {
    e.get_ref().is_some_and(|r| r.is::<StopWrite>())
}

/// A writer that fails with [`StopWrite`] once `stop()` is true.
struct Stoppable<'s, W> {
    inner: W,
    stop: &'s dyn Fn() -> bool,
}

impl<W: Write> Write for Stoppable<'_, W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if (self.stop)() {
            return Err(stop_error());
        }
        self.inner.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Where a write goes. Only a regular file is written through a temporary file and a
/// rename: a device, a FIFO or a `/dev/fd/N` (a shell's `>(…)`) is written in place (a
/// rename would replace it by a regular file and its reader would get nothing), and a
/// symbolic link is followed, its target replaced atomically and the link kept.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Destination {
    /// Written in place: not a regular file, or a `/dev/fd/N` (`/proc/self/fd/N`) name.
    InPlace(PathBuf),
    /// Written to a temporary file in this file's folder, then renamed onto it.
    Atomic(PathBuf),
}

/// Whether `path` names an open file descriptor (`/dev/fd/N`, `/proc/self/fd/N`,
/// `/dev/stdout`): such a name is written in place whatever it points to.
fn names_descriptor(path: &Path) -> bool {
    let s = path.to_string_lossy();
    s.starts_with("/dev/fd/")
        || s.starts_with("/proc/self/fd/")
        || matches!(&*s, "/dev/stdout" | "/dev/stderr")
}

/// Where a write to `path` goes (see [`Destination`]).
pub fn destination(path: &Path) -> std::io::Result<Destination> {
    if names_descriptor(path) {
        return Ok(Destination::InPlace(path.to_path_buf()));
    }
    match std::fs::metadata(path) {
        Ok(m) if m.is_dir() => Err(std::io::Error::other(
            "is a directory; give a file name in it",
        )),
        Ok(m) if !m.is_file() => Ok(Destination::InPlace(path.to_path_buf())),
        // A regular file, perhaps through links: replace the file they lead to.
        Ok(_) => Ok(Destination::Atomic(std::fs::canonicalize(path)?)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            // A dangling link: create its target (relative links are relative to the
            // link's folder), as writing through it would.
            let mut p = path.to_path_buf();
            for _ in 0..40 {
                match std::fs::symlink_metadata(&p) {
                    Ok(m) if m.file_type().is_symlink() => {
                        let to = std::fs::read_link(&p)?;
                        p = match p.parent() {
                            Some(dir) if to.is_relative() => dir.join(to),
                            _ => to,
                        };
                    }
                    _ => return Ok(Destination::Atomic(p)),
                }
            }
            Err(std::io::Error::other("too many levels of symbolic links"))
        }
        Err(e) => Err(e),
    }
}

/// A temporary file's name beside `target` (hidden, with the process id).
fn temp_beside(target: &Path, tag: &str) -> PathBuf {
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = target.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    dir.join(format!(".{name}.{tag}{}", std::process::id()))
}

/// Checks, before any work, that a write to `path` can succeed where it can be known: a
/// regular target's folder takes a new file (a probe file is created and removed, which
/// catches read-only file systems, permissions and missing folders, root's included); a
/// device or descriptor opens for writing; a FIFO is not opened (that would block until a
/// reader comes, then hand it an end of file), only its permission bits are read.
pub fn check_writable(path: &Path) -> std::io::Result<()> {
    if path.as_os_str() == "-" {
        return Ok(());
    }
    match destination(path)? {
        Destination::InPlace(p) => {
            #[cfg(unix)]
            {
                use std::os::unix::fs::FileTypeExt;
                let m = std::fs::metadata(&p)?;
                if m.file_type().is_fifo() || m.file_type().is_socket() {
                    return if m.permissions().readonly() {
                        Err(std::io::Error::from(std::io::ErrorKind::PermissionDenied))
                    } else {
                        Ok(())
                    };
                }
            }
            std::fs::OpenOptions::new().write(true).open(&p).map(drop)
        }
        Destination::Atomic(target) => {
            let probe = temp_beside(&target, "probe");
            std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&probe)?;
            std::fs::remove_file(&probe)?;
            Ok(())
        }
    }
}

/// Writes through a temporary file in the target's directory and renames it into place
/// (a regular file; other targets as [`destination`] says).
pub fn write_atomic(
    path: &Path,
    body: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    write_atomic_stoppable(path, &|| false, body)
}

/// As [`write_atomic`], abandoned as soon as `stop()` is true (checked at every buffer
/// flush): the temporary file is removed and the target left as it was (a device or pipe
/// written in place keeps what it was given).
pub fn write_atomic_stoppable(
    path: &Path,
    stop: &dyn Fn() -> bool,
    body: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let target = match destination(path)? {
        Destination::InPlace(p) => {
            let file = std::fs::OpenOptions::new()
                .write(true)
                .truncate(std::fs::metadata(&p).is_ok_and(|m| m.is_file()))
                .open(&p)?;
            let mut w = BufWriter::new(Stoppable { inner: file, stop });
            body(&mut w)?;
            return w.flush();
        }
        Destination::Atomic(t) => t,
    };
    let tmp = temp_beside(&target, "tmp");
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut w = BufWriter::new(Stoppable { inner: file, stop });
        body(&mut w)?;
        w.flush()?;
        let file = w.into_inner().map_err(|e| e.into_error())?.inner;
        if stop() {
            return Err(stop_error());
        }
        file.sync_all()?;
        std::fs::rename(&tmp, &target)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

type RowResult = Result<Vec<(Option<usize>, [f64; 3])>, (Option<usize>, ParseError)>;

fn utf8(bytes: &[u8]) -> Result<&str, (Option<usize>, ParseError)> {
    // A UTF-8 byte-order mark (Excel and Notepad write one) is not part of the header.
    let bytes = bytes.strip_prefix("\u{feff}".as_bytes()).unwrap_or(bytes);
    std::str::from_utf8(bytes).map_err(|e| {
        let line = bytes[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1;
        (Some(line), ParseError::NotUtf8)
    })
}

/// Lines that carry content: (1-based line number, trimmed text), blanks and `#` comments
/// skipped.
fn content_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
}

/// Parses `fields` as numbers; `first` is the column number of the first one.
fn numbers<const K: usize>(
    fields: &[&str],
    lineno: usize,
    first: usize,
) -> Result<[f64; K], (Option<usize>, ParseError)> {
    let mut v = [0.0; K];
    for (k, f) in fields.iter().enumerate() {
        v[k] = f.parse::<f64>().map_err(|_| {
            (
                Some(lineno),
                ParseError::NotANumber {
                    column: k + first,
                    field: f.to_string(),
                },
            )
        })?;
    }
    Ok(v)
}

/// CSV; the header names the coordinates: `x,y,z`, `theta,phi` (radians) or `lon,lat`
/// (degrees).
fn parse_csv(bytes: &[u8]) -> RowResult {
    let text = utf8(bytes)?;
    let mut lines = content_lines(text);
    let Some((hline, header)) = lines.next() else {
        return Ok(Vec::new());
    };
    let names: Vec<String> = header
        .split(',')
        .map(|f| f.trim().to_ascii_lowercase())
        .collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let kind = match names.as_slice() {
        ["x", "y", "z"] => Format::Csv,
        ["theta", "phi"] => Format::ThetaPhi,
        ["lon", "lat"] => Format::LonLat,
        _ if header.split(',').all(|f| f.trim().parse::<f64>().is_ok()) => {
            return Err((Some(hline), ParseError::CsvNoHeader))
        }
        _ => return Err((Some(hline), ParseError::CsvHeader(header.to_string()))),
    };
    let mut rows = Vec::new();
    for (lineno, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let want = if kind == Format::Csv { 3 } else { 2 };
        if fields.len() != want {
            return Err((
                Some(lineno),
                ParseError::CsvColumns {
                    want,
                    names: names.join(", "),
                    found: fields.len(),
                    line: line.to_string(),
                },
            ));
        }
        let v = match kind {
            Format::Csv => numbers::<3>(&fields, lineno, 1)?,
            Format::ThetaPhi => {
                let [t, p] = numbers::<2>(&fields, lineno, 1)?;
                from_theta_phi(t, p).map_err(|e| (Some(lineno), e.into()))?
            }
            _ => {
                let [lon, lat] = numbers::<2>(&fields, lineno, 1)?;
                from_lon_lat(lon, lat).map_err(|e| (Some(lineno), e.into()))?
            }
        };
        rows.push((Some(lineno), v));
    }
    Ok(rows)
}

/// healpy's ang2vec: θ the colatitude in [0, π], φ the longitude (radians).
fn from_theta_phi(theta: f64, phi: f64) -> Result<[f64; 3], RowError> {
    if !(0.0..=std::f64::consts::PI).contains(&theta) || !phi.is_finite() {
        return Err(RowError::ThetaPhi { theta, phi });
    }
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    Ok([st * cp, st * sp, ct])
}

fn from_lon_lat(lon: f64, lat: f64) -> Result<[f64; 3], RowError> {
    if !(-90.0..=90.0).contains(&lat) || !lon.is_finite() {
        return Err(RowError::LonLat { lon, lat });
    }
    from_theta_phi((90.0 - lat).to_radians(), lon.to_radians())
}

/// θ ∈ [0, π] and φ ∈ [0, 2π) of a unit vector (healpy's vec2ang).
fn to_theta_phi(p: DVec3) -> (f64, f64) {
    let theta = p.z.clamp(-1.0, 1.0).acos();
    let mut phi = p.y.atan2(p.x);
    if phi < 0.0 {
        phi += 2.0 * std::f64::consts::PI;
    }
    (theta, phi)
}

/// Whitespace `x y z` lines (an optional `x y z` header line), or molecular XYZ, told by a
/// first line holding one integer (the count).
fn parse_xyz(bytes: &[u8]) -> RowResult {
    let text = utf8(bytes)?;
    let first = text.lines().next().unwrap_or("").trim();
    if !first.is_empty() && first.split_whitespace().count() == 1 && first.parse::<u64>().is_ok() {
        return parse_xyz_molecular(text);
    }
    let mut rows = Vec::new();
    for (k, (lineno, line)) in content_lines(text).enumerate() {
        let fields: Vec<&str> = line.split_whitespace().collect();
        if k == 0 && fields.iter().all(|f| f.parse::<f64>().is_err()) {
            let lower: Vec<String> = fields.iter().map(|f| f.to_ascii_lowercase()).collect();
            if lower != ["x", "y", "z"] {
                return Err((Some(lineno), ParseError::XyzHeader(line.to_string())));
            }
            continue;
        }
        if fields.len() != 3 {
            return Err((
                Some(lineno),
                ParseError::XyzColumns {
                    found: fields.len(),
                    line: line.to_string(),
                },
            ));
        }
        rows.push((Some(lineno), numbers::<3>(&fields, lineno, 1)?));
    }
    Ok(rows)
}

/// Molecular XYZ, one frame: line 1 the count N, line 2 a comment, then N lines
/// `symbol x y z` (further columns, as extended XYZ has, are ignored).
fn parse_xyz_molecular(text: &str) -> RowResult {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim()));
    let (_, count) = lines.next().unwrap_or((1, ""));
    let n: u64 = count
        .parse()
        .map_err(|_| (Some(1), ParseError::XyzCount(count.to_string())))?;
    if lines.next().is_none() {
        return Err((Some(2), ParseError::XyzNoComment));
    }
    let mut rows = Vec::new();
    for (lineno, line) in lines.by_ref() {
        if rows.len() as u64 == n {
            if line.is_empty() {
                continue;
            }
            return Err((
                Some(lineno),
                ParseError::XyzMoreLines {
                    count: n,
                    line: line.to_string(),
                },
            ));
        }
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.len() < 4 || fields[0].parse::<f64>().is_ok() {
            return Err((Some(lineno), ParseError::XyzSymbol(line.to_string())));
        }
        rows.push((Some(lineno), numbers::<3>(&fields[1..4], lineno, 2)?));
    }
    if (rows.len() as u64) < n {
        return Err((
            None,
            ParseError::XyzFewerLines {
                count: n,
                found: rows.len(),
            },
        ));
    }
    Ok(rows)
}

fn parse_npy(bytes: &[u8]) -> RowResult {
    let npy = npyz::NpyFile::new(bytes).map_err(|e| (None, ParseError::Npy(e.to_string())))?;
    let shape = npy.shape().to_vec();
    if shape.len() != 2 || shape[1] != 3 {
        return Err((None, ParseError::NpyShape(shape)));
    }
    if npy.order() != npyz::Order::C {
        return Err((None, ParseError::NpyFortran));
    }
    // The dtype first: a size check in the wrong item size says nothing useful.
    let descr = npy.dtype().descr();
    let itemsize = match descr.trim_matches('\'') {
        "<f8" | ">f8" => 8,
        "<f4" | ">f4" => 4,
        other => return Err((None, ParseError::NpyDtype(other.to_string()))),
    };
    // The header's shape is not to be trusted: no more values than the bytes can hold.
    let values_declared = shape[0].saturating_mul(3);
    if values_declared.saturating_mul(itemsize) > bytes.len() as u64 {
        return Err((
            None,
            ParseError::NpyTooShort {
                points: shape[0],
                bytes: bytes.len(),
            },
        ));
    }
    let data = |dtype: &'static str| {
        move |e: std::io::Error| {
            let reason = e.to_string();
            (None, ParseError::NpyData { dtype, reason })
        }
    };
    let values: Vec<f64> = if itemsize == 8 {
        npy.into_vec::<f64>().map_err(data("float64"))?
    } else {
        npy.into_vec::<f32>()
            .map_err(data("float32"))?
            .into_iter()
            .map(f64::from)
            .collect()
    };
    Ok(values
        .chunks_exact(3)
        .map(|c| (None, [c[0], c[1], c[2]]))
        .collect())
}

fn parse_json(bytes: &[u8]) -> RowResult {
    // Accepts `[[x,y,z], …]` or `{"points": [[x,y,z], …], …}`.
    let value: serde_json::Value =
        serde_json::from_slice(bytes).map_err(|e| (None, ParseError::Json(e.to_string())))?;
    let array = match &value {
        serde_json::Value::Array(a) => a,
        serde_json::Value::Object(o) => match o.get("points") {
            Some(serde_json::Value::Array(a)) => {
                // A count that disagrees with the points is a truncated or edited file.
                if let Some(n) = o.get("n") {
                    if n.as_u64() != Some(a.len() as u64) {
                        return Err((
                            None,
                            ParseError::JsonCount {
                                n: n.to_string(),
                                found: a.len(),
                            },
                        ));
                    }
                }
                a
            }
            _ => return Err((None, ParseError::JsonNoPoints)),
        },
        _ => return Err((None, ParseError::JsonShape)),
    };
    array
        .iter()
        .enumerate()
        .map(|(i, row)| {
            let nums = row.as_array().filter(|r| r.len() == 3).ok_or_else(|| {
                let row = row.to_string();
                (None, ParseError::JsonRow { point: i, row })
            })?;
            let mut v = [0.0; 3];
            for (k, n) in nums.iter().enumerate() {
                v[k] = n.as_f64().ok_or_else(|| {
                    let value = n.to_string();
                    (None, ParseError::JsonNumber { point: i, value })
                })?;
            }
            Ok((None, v))
        })
        .collect()
}

/// Checks coordinates that come from memory (numpy arrays, other bindings) exactly as
/// [`PointSet::read`] checks a file's rows, with the same messages ("point 3: …"): finite,
/// not zero, renormalized when off the sphere by more than [`NORM_TOLERANCE`], no duplicates.
pub fn validate_rows(rows: &[[f64; 3]]) -> Result<(PointSet, ReadReport), RowError> {
    validate(rows.iter().map(|&r| (None, r)).collect()).map_err(|(_, e)| e)
}

/// The rows' points, or the first bad row: its line (where it came from a file) and what
/// is wrong.
fn validate(
    rows: Vec<(Option<usize>, [f64; 3])>,
) -> Result<(PointSet, ReadReport), (Option<usize>, RowError)> {
    if rows.is_empty() {
        return Err((None, RowError::Empty));
    }
    let mut report = ReadReport::default();
    let mut points = Vec::with_capacity(rows.len());
    for (i, (line, v)) in rows.iter().enumerate() {
        let p = DVec3::from_array(*v);
        if !p.is_finite() {
            return Err((
                *line,
                RowError::NotFinite {
                    point: i,
                    coords: *v,
                },
            ));
        }
        let norm = p.length();
        if norm == 0.0 || !norm.is_normal() {
            return Err((*line, RowError::Zero(i)));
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
        return Err((line, RowError::Duplicate { a, b }));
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

fn write_theta_phi(set: &PointSet, w: &mut dyn Write) -> std::io::Result<()> {
    writeln!(w, "theta,phi")?;
    for &p in &set.points {
        let (t, f) = to_theta_phi(p);
        writeln!(w, "{t:.16e},{f:.16e}")?;
    }
    Ok(())
}

fn write_lon_lat(set: &PointSet, w: &mut dyn Write) -> std::io::Result<()> {
    writeln!(w, "lon,lat")?;
    for &p in &set.points {
        let (t, f) = to_theta_phi(p);
        writeln!(w, "{:.16e},{:.16e}", f.to_degrees(), 90.0 - t.to_degrees())?;
    }
    Ok(())
}

fn write_xyz_molecular(set: &PointSet, w: &mut dyn Write) -> std::io::Result<()> {
    writeln!(w, "{}", set.len())?;
    writeln!(w, "unisphere: {} points on the unit sphere", set.len())?;
    for p in &set.points {
        writeln!(w, "X {:.16e} {:.16e} {:.16e}", p.x, p.y, p.z)?;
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
