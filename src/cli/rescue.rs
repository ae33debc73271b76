//! Finished work is never lost to an output that cannot be written: every command checks
//! its outputs before any work (`points::check_writable`), and when a write still fails at
//! the end (a full disk, a folder made read-only meanwhile) the result goes to
//! `<stem>.rescued-<pid>.<ext>`, in the current folder or else the temporary one, and the
//! command says where and exits 1.

use std::path::{Path, PathBuf};
use unisphere::points::{self, Format};
use unisphere::PointSet;

/// `<stem>.rescued-<pid>.<ext>` for the output `path` (stem `fallback` when it has none).
pub fn rescue_name(path: &Path, ext: &str, fallback: &str) -> String {
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .filter(|s| !s.is_empty() && *s != "-")
        .unwrap_or(fallback);
    format!("{stem}.rescued-{}.{ext}", std::process::id())
}

/// Writes with `write` to the rescue file of `path`, in `.` and then the temporary folder;
/// the line to report: `failure`, then where the result went (or that it is lost).
pub fn rescue_with<E>(
    path: &Path,
    ext: &str,
    what: &str,
    failure: &str,
    write: impl Fn(&Path) -> Result<(), E>,
) -> String {
    let name = rescue_name(path, ext, "output");
    for dir in [PathBuf::from("."), std::env::temp_dir()] {
        let p = dir.join(&name);
        if write(&p).is_ok() {
            return format!(
                "{failure}\n{what} saved in {} instead; move it where it belongs",
                p.display()
            );
        }
    }
    format!(
        "{failure}\nand no rescue file could be written (in . or the temporary folder): {what} \
         is lost"
    )
}

/// The file extension a point format is written with.
fn extension(format: Format) -> &'static str {
    match format {
        Format::Npy => "npy",
        Format::Json => "json",
        Format::Xyz | Format::XyzMolecular => "xyz",
        _ => "csv",
    }
}

/// Writes `points` to a rescue file when `path` failed with `e`, and says where. Returns the
/// line to report.
pub fn rescue(points: &PointSet, format: Format, path: &Path, e: &points::PointsError) -> String {
    let name = rescue_name(path, extension(format), "points");
    for dir in [PathBuf::from("."), std::env::temp_dir()] {
        let p = dir.join(&name);
        if points.write_as(&p, Some(format)).is_ok() {
            return format!(
                "{e}\nthe {} points are saved in {} instead; move them where they belong",
                points.len(),
                p.display()
            );
        }
    }
    format!("{e}\nand no rescue file could be written (in . or the temporary folder): the points are lost")
}
