//! Sweep tables: CSV (pandas reads it as is) or JSON lines (`.jsonl`), one [`Row`] per case.
//!
//! A sweep appends each row as its case finishes, so an interrupted sweep loses only the
//! cases that were running; [`Appender::open`] reads what is there (the rows a rerun skips)
//! and cuts a half-written last line off.

use super::sweep::Row;
use super::{ExperimentError, Result};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The columns of a CSV table, in order.
pub const COLUMNS: &[&str] = &[
    "family",
    "m",
    "n",
    "n_points",
    "potential",
    "alpha",
    "r0",
    "method",
    "backend",
    "noise",
    "pre_gd",
    "repeat",
    "seed",
    "gtol",
    "energy",
    "rel_grad",
    "stop",
    "steps",
    "seconds",
    "fp_mean",
    "fp_min",
    "fp_max",
    "fp_mean_minus_min",
    "fp_std",
    "fp_std_over_mean",
    "R",
    "R_alt",
    "v5",
    "v6",
    "v7",
    "defects",
    "start_fp_mean",
    "start_fp_min",
    "start_fp_max",
    "start_fp_mean_minus_min",
    "start_fp_std",
    "start_fp_std_over_mean",
    "start_R",
];

fn is_jsonl(path: &Path) -> bool {
    matches!(
        path.extension().and_then(|e| e.to_str()),
        Some("jsonl") | Some("ndjson")
    )
}

fn table_error(path: &Path, why: impl Into<String>) -> ExperimentError {
    ExperimentError::Table {
        path: path.to_path_buf(),
        why: why.into(),
    }
}

fn io_error(path: &Path) -> impl Fn(std::io::Error) -> ExperimentError + '_ {
    move |source| ExperimentError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// One row as a line of the table (with its newline).
fn line(row: &Row, jsonl: bool) -> String {
    if jsonl {
        let mut s = serde_json::to_string(row).expect("a row serializes");
        s.push('\n');
        return s;
    }
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    w.serialize(row).expect("a row serializes");
    String::from_utf8(w.into_inner().expect("in memory")).expect("UTF-8")
}

fn header() -> String {
    format!("{}\n", COLUMNS.join(","))
}

/// Parses a whole table. `complete`: the text ends with a newline (a last line without one
/// was cut short by an interrupt and is not a row).
fn parse(path: &Path, text: &str) -> Result<Vec<Row>> {
    let jsonl = is_jsonl(path);
    let mut rows = Vec::new();
    if jsonl {
        for (i, l) in text.lines().enumerate() {
            if l.trim().is_empty() {
                continue;
            }
            let row: Row = serde_json::from_str(l)
                .map_err(|e| table_error(path, format!("line {}: {e}", i + 1)))?;
            rows.push(row);
        }
        return Ok(rows);
    }
    let mut r = csv::ReaderBuilder::new().from_reader(text.as_bytes());
    let headers = r
        .headers()
        .map_err(|e| table_error(path, e.to_string()))?
        .clone();
    if headers.iter().ne(COLUMNS.iter().copied()) {
        return Err(table_error(
            path,
            "is not a sweep table of this version (its columns differ); write to a new file",
        ));
    }
    for (i, rec) in r.deserialize().enumerate() {
        let row: Row = rec.map_err(|e| table_error(path, format!("row {}: {e}", i + 1)))?;
        rows.push(row);
    }
    Ok(rows)
}

/// Reads a sweep table (CSV, or JSON lines for `.jsonl`).
pub fn read(path: &Path) -> Result<Vec<Row>> {
    let text = std::fs::read_to_string(path).map_err(io_error(path))?;
    parse(path, complete_part(&text))
}

/// The text up to its last newline.
fn complete_part(text: &str) -> &str {
    match text.rfind('\n') {
        Some(i) => &text[..=i],
        None => "",
    }
}

/// Appends rows to a table as cases finish.
pub struct Appender {
    file: std::fs::File,
    path: PathBuf,
    jsonl: bool,
}

impl Appender {
    /// Opens `path` for appending (creating it with its header), and returns the rows
    /// already in it. A half-written last line (an interrupted write) is removed.
    pub fn open(path: &Path) -> Result<(Appender, Vec<Row>)> {
        let jsonl = is_jsonl(path);
        if path.is_dir() {
            return Err(table_error(
                path,
                "is a directory; give a file name for the table",
            ));
        }
        let existing = match std::fs::read_to_string(path) {
            Ok(t) => Some(t),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => return Err(io_error(path)(e)),
        };
        let rows = match &existing {
            Some(t) => {
                let done = complete_part(t);
                let rows = parse(path, done)?;
                if done.len() < t.len() {
                    let f = std::fs::OpenOptions::new()
                        .write(true)
                        .open(path)
                        .map_err(io_error(path))?;
                    f.set_len(done.len() as u64).map_err(io_error(path))?;
                }
                rows
            }
            None => Vec::new(),
        };
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(io_error(path))?;
        if !jsonl
            && existing
                .as_deref()
                .is_none_or(|t| complete_part(t).is_empty())
        {
            file.write_all(header().as_bytes())
                .map_err(io_error(path))?;
        }
        Ok((
            Appender {
                file,
                path: path.to_path_buf(),
                jsonl,
            },
            rows,
        ))
    }

    /// Appends one row in one write, flushed.
    pub fn append(&mut self, row: &Row) -> Result<()> {
        self.file
            .write_all(line(row, self.jsonl).as_bytes())
            .and_then(|_| self.file.flush())
            .map_err(io_error(&self.path))
    }
}

/// Writes a whole table atomically (temp file + rename).
pub fn write(path: &Path, rows: &[Row]) -> Result<()> {
    let jsonl = is_jsonl(path);
    crate::points::write_atomic(path, |w| {
        if !jsonl {
            w.write_all(header().as_bytes())?;
        }
        for r in rows {
            w.write_all(line(r, jsonl).as_bytes())?;
        }
        Ok(())
    })
    .map_err(io_error(path))
}

/// The union of several tables, one row per case key (a key in two tables must have the
/// same row), sorted by family, N, potential, α, method, noise, repeat.
pub fn merge(paths: &[PathBuf]) -> Result<Vec<Row>> {
    let mut by_key: BTreeMap<String, (Row, PathBuf)> = BTreeMap::new();
    for p in paths {
        for row in read(p)? {
            let k = row.key();
            match by_key.get(&k) {
                Some((old, from)) if old != &row && !same_case_result(old, &row) => {
                    return Err(table_error(
                        p,
                        format!(
                            "case {k} is also in {} with different results; merge tables of one sweep",
                            from.display()
                        ),
                    ));
                }
                Some(_) => {}
                None => {
                    by_key.insert(k, (row, p.clone()));
                }
            }
        }
    }
    let mut rows: Vec<Row> = by_key.into_values().map(|(r, _)| r).collect();
    sort(&mut rows);
    Ok(rows)
}

/// The same case run twice gives the same results but not the same seconds.
fn same_case_result(a: &Row, b: &Row) -> bool {
    Row {
        seconds: 0.0,
        ..a.clone()
    } == Row {
        seconds: 0.0,
        ..b.clone()
    }
}

pub fn sort(rows: &mut [Row]) {
    rows.sort_by(|a, b| {
        (
            a.family.as_str(),
            a.n_points,
            a.potential.to_string(),
            a.method as u8,
        )
            .cmp(&(
                b.family.as_str(),
                b.n_points,
                b.potential.to_string(),
                b.method as u8,
            ))
            .then(a.alpha.total_cmp(&b.alpha))
            .then(a.noise.total_cmp(&b.noise))
            .then((a.pre_gd, a.repeat, a.seed).cmp(&(b.pre_gd, b.repeat, b.seed)))
    });
}
