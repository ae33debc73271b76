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
    "max_steps",
    "nu",
    "cutoff",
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
    "case",
    "cases",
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
        return Err(table_error(path, column_difference(&headers)));
    }
    for (i, rec) in r.deserialize().enumerate() {
        let row: Row = rec.map_err(|e| table_error(path, format!("row {}: {e}", i + 1)))?;
        rows.push(row);
    }
    Ok(rows)
}

/// Which columns a header lacks or has beyond this version's, in words.
fn column_difference(headers: &csv::StringRecord) -> String {
    let have: Vec<&str> = headers.iter().collect();
    let missing: Vec<&str> = COLUMNS
        .iter()
        .copied()
        .filter(|c| !have.contains(c))
        .collect();
    let extra: Vec<&str> = have
        .iter()
        .copied()
        .filter(|c| !COLUMNS.contains(c))
        .collect();
    let mut parts = Vec::new();
    if !missing.is_empty() {
        parts.push(format!("lacks the column(s) {}", missing.join(", ")));
    }
    if !extra.is_empty() {
        parts.push(format!(
            "has column(s) this version does not know: {}",
            extra.join(", ")
        ));
    }
    if parts.is_empty() {
        parts.push("has this version's columns in another order".into());
    }
    format!(
        "is not a sweep table of this version of unisphere: it {} (made by another \
         version, or edited?)",
        parts.join(" and ")
    )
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

/// Appends rows to a table as cases finish, holding the table's lock.
pub struct Appender {
    file: std::fs::File,
    path: PathBuf,
    jsonl: bool,
    _lock: TableLock,
}

/// An advisory lock (flock) on a table, held from reading it to the last append: two
/// sweeps on one table would each run every case and write it twice. The lock lives on a
/// hidden file beside the table (`.NAME.lock`, left in place), not on the table itself,
/// which a rerun of stale rows replaces by a new file.
pub struct TableLock {
    _file: std::fs::File,
}

impl TableLock {
    /// Takes the lock or refuses at once, saying what holds it.
    pub fn take(path: &Path) -> Result<TableLock> {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("table");
        let lock_path = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.join(format!(".{name}.lock")),
            _ => PathBuf::from(format!(".{name}.lock")),
        };
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&lock_path)
            .map_err(io_error(&lock_path))?;
        match file.try_lock() {
            Ok(()) => Ok(TableLock { _file: file }),
            Err(std::fs::TryLockError::WouldBlock) => Err(table_error(
                path,
                format!(
                    "is in use by another sweep (it holds {}); wait for that one to end, \
                     or give this one its own table (split a grid with --shard I/K and \
                     join the parts with `sweep merge`)",
                    lock_path.display()
                ),
            )),
            Err(std::fs::TryLockError::Error(e)) => Err(io_error(&lock_path)(e)),
        }
    }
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
        let lock = TableLock::take(path)?;
        let existing = match std::fs::read_to_string(path) {
            Ok(t) => Some(t),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => return Err(io_error(path)(e)),
        };
        let rows = match &existing {
            Some(t) => {
                let done = complete_part(t);
                let rows = parse(path, done).map_err(|e| match e {
                    ExperimentError::Table { path, why } => ExperimentError::Table {
                        path,
                        why: format!("{why}; give the sweep a new -o file"),
                    },
                    e => e,
                })?;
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
                _lock: lock,
            },
            rows,
        ))
    }

    /// Replaces the table by `rows` (atomically, under the lock) and appends after them:
    /// for a resume that reruns stale rows.
    pub fn replace_rows(&mut self, rows: &[Row]) -> Result<()> {
        write(&self.path, rows)?;
        self.file = std::fs::OpenOptions::new()
            .append(true)
            .open(&self.path)
            .map_err(io_error(&self.path))?;
        Ok(())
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

/// What a set of shard tables of one grid lacks: (the grid's case count, the missing cases
/// by their place in the grid, and K when the tables tell it: each shard's cases are
/// congruent mod K, so K is the gcd of the gaps within the tables, if the tables' residues
/// mod it differ). Rows record `case` and `cases`; tables of different grids are an error.
pub fn missing_cases(paths: &[PathBuf]) -> Result<(usize, Vec<usize>, Option<usize>)> {
    let mut total = None;
    let mut have = Vec::new();
    let mut k = 0usize;
    let mut residues = Vec::new();
    for p in paths {
        let rows = read(p)?;
        let mut cases: Vec<usize> = rows.iter().map(|r| r.case).collect();
        cases.sort_unstable();
        for r in &rows {
            match total {
                None => total = Some(r.cases),
                Some(t) if t != r.cases => {
                    return Err(table_error(
                        p,
                        format!(
                            "comes from another grid ({} cases, the others {t}); merge tables \
                             of one sweep",
                            r.cases
                        ),
                    ))
                }
                _ => {}
            }
        }
        for w in cases.windows(2) {
            k = gcd(k, w[1] - w[0]);
        }
        if let Some(&c) = cases.first() {
            residues.push(c);
        }
        have.extend(cases);
    }
    let total = total.unwrap_or(0);
    let mut seen = vec![false; total];
    for c in have {
        if let Some(s) = seen.get_mut(c) {
            *s = true;
        }
    }
    let missing: Vec<usize> = (0..total).filter(|&c| !seen[c]).collect();
    let shards = (k > 1).then_some(k).filter(|&k| {
        let mut r: Vec<usize> = residues.iter().map(|c| c % k).collect();
        r.sort_unstable();
        r.windows(2).all(|w| w[0] != w[1])
    });
    Ok((total, missing, shards))
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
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
