use crate::common;

use common::{run, stderr, stdout, tmp};
use std::fs;
use unisphere::{generate, PointSet};

#[test]
fn every_format_round_trips_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let set = generate::random(257, 11).unwrap();
    for ext in ["csv", "xyz", "npy", "json"] {
        let path = tmp(&dir, &format!("p.{ext}"));
        set.write(&path).unwrap();
        let (back, report) = PointSet::read(&path).unwrap();
        assert!(back == set, "{ext} round trip is not exact");
        assert_eq!(report.normalized, 0);
    }
    // CSV carries the header numpy/pandas expect.
    let csv = fs::read_to_string(tmp(&dir, "p.csv")).unwrap();
    assert!(csv.starts_with("x,y,z\n"));
    // No temporary file is left behind.
    let leftovers: Vec<_> = fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn npy_header_is_numpy_float64() {
    let dir = tempfile::tempdir().unwrap();
    let path = tmp(&dir, "p.npy");
    generate::lp(1, 0).unwrap().write(&path).unwrap();
    let bytes = fs::read(&path).unwrap();
    assert_eq!(&bytes[..6], b"\x93NUMPY");
    let header = String::from_utf8_lossy(&bytes[10..80]);
    assert!(
        header.contains("'descr': '<f8'") && header.contains("(12, 3"),
        "{header}"
    );
}

fn read_err(dir: &tempfile::TempDir, name: &str, content: &str) -> String {
    let path = tmp(dir, name);
    fs::write(&path, content).unwrap();
    PointSet::read(&path).unwrap_err().to_string()
}

#[test]
fn bad_inputs_name_file_line_and_problem() {
    let dir = tempfile::tempdir().unwrap();
    let e = read_err(&dir, "empty.csv", "");
    assert!(e.contains("empty.csv") && e.contains("empty"), "{e}");
    let e = read_err(&dir, "cols.csv", "x,y,z\n1,0,0\n0,1\n");
    assert!(e.contains("cols.csv:3") && e.contains("3 columns"), "{e}");
    let e = read_err(&dir, "nan.csv", "x,y,z\n1,0,0\nnan,0,1\n");
    assert!(e.contains("nan.csv:3") && e.contains("finite"), "{e}");
    let e = read_err(&dir, "inf.xyz", "1 0 0\n0 inf 1\n");
    assert!(e.contains("inf.xyz:2") && e.contains("finite"), "{e}");
    let e = read_err(&dir, "text.csv", "x,y,z\n1,0,0\n0,abc,1\n");
    assert!(
        e.contains("text.csv:3") && e.contains("not a number: `abc`"),
        "{e}"
    );
    let e = read_err(&dir, "zero.csv", "x,y,z\n1,0,0\n0,0,0\n");
    assert!(e.contains("zero.csv:3") && e.contains("zero vector"), "{e}");
    let e = read_err(&dir, "dup.csv", "x,y,z\n1,0,0\n0,1,0\n2,0,0\n");
    assert!(e.contains("dup.csv:4") && e.contains("duplicates"), "{e}");
    let e = read_err(&dir, "header.csv", "a,b,c\n1,0,0\n");
    assert!(e.contains("header.csv:1") && e.contains("x,y,z"), "{e}");
    let e = read_err(&dir, "bad.json", "{\"points\": [[1,0]]}");
    assert!(e.contains("bad.json") && e.contains("point 0"), "{e}");
    let e = read_err(&dir, "bad.npy", "not numpy");
    assert!(e.contains("bad.npy") && e.contains(".npy"), "{e}");
    let e = read_err(&dir, "points.txtx", "1 0 0");
    assert!(e.contains("extension"), "{e}");
}

#[test]
fn off_sphere_points_are_normalized_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let path = tmp(&dir, "off.csv");
    fs::write(&path, "x,y,z\n2,0,0\n0,1,0\n0,0,0.5\n").unwrap();
    let (set, report) = PointSet::read(&path).unwrap();
    assert_eq!(report.normalized, 2);
    assert!(set.points.iter().all(|p| (p.length() - 1.0).abs() < 1e-15));
}

#[test]
fn cli_generate_writes_files_and_stdout() {
    let dir = tempfile::tempdir().unwrap();
    let path = tmp(&dir, "lp.npy");
    let o = run(&[
        "generate",
        "lp",
        "--m",
        "3",
        "--n",
        "2",
        "-o",
        path.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(PointSet::read(&path).unwrap().0 == generate::lp(3, 2).unwrap());
    let o = run(&["generate", "ieap", "--res", "2", "-o", "-"]);
    assert!(o.status.success());
    assert_eq!(stdout(&o).lines().count(), 93);
    let o = run(&["generate", "lp", "--count", "4000"]);
    assert!(o.status.success() && stderr(&o).contains("(20, 0)"));
}

#[test]
fn cli_generate_errors_exit_nonzero_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = tmp(&dir, "x.csv");
    let o = run(&[
        "generate",
        "lp",
        "--m",
        "2",
        "--n",
        "5",
        "-o",
        path.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("0 ≤ n ≤ m"));
    assert!(!path.exists());
    let o = run(&[
        "generate",
        "healpix",
        "--nside",
        "3",
        "--nested",
        "-o",
        path.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("power of 2"));
    let o = run(&[
        "generate",
        "lp",
        "--m",
        "2",
        "-o",
        dir.path().join("nope/x.csv").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let o = run(&["generate", "bogus"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn cli_list_reports_sizes() {
    let o = run(&["generate", "--list", "1000", "--json"]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let lp: Vec<u64> = v["candidates"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["method"] == "lp")
        .map(|c| c["n"].as_u64().unwrap())
        .collect();
    assert_eq!(lp, vec![972, 1002]);
}

/// Issue 17, item 11: a reader's errors are typed (what, and the line it was on), and their
/// words are the ones users and the tests above match.
#[test]
fn read_errors_are_typed_with_the_same_words() {
    use unisphere::error::{ParseError, PointsErrorKind, RowError};
    use unisphere::points::Format;
    let cases: [(&[u8], Format, Option<usize>, ParseError, &str); 6] = [
        (
            b"x,y,z\n1,0,0\n0,zz,1\n",
            Format::Csv,
            Some(3),
            ParseError::NotANumber {
                column: 2,
                field: "zz".into(),
            },
            "column 2 is not a number: `zz`",
        ),
        (
            b"x,y\n1,0\n",
            Format::Csv,
            Some(1),
            ParseError::CsvHeader("x,y".into()),
            "header must be `x,y,z`, `theta,phi` (radians) or `lon,lat` (degrees), found `x,y`",
        ),
        (
            b"theta,phi\n4,0\n",
            Format::Csv,
            Some(2),
            ParseError::Row(RowError::ThetaPhi {
                theta: 4.0,
                phi: 0.0,
            }),
            "theta = 4, phi = 0: theta is the colatitude in radians, in [0, π] (degrees? use a \
             lon,lat header)",
        ),
        (
            b"3\ncomment\nX 1 0 0\n",
            Format::Xyz,
            None,
            ParseError::XyzFewerLines { count: 3, found: 1 },
            "the count line says 3 points, but the file has 1",
        ),
        (
            b"{\"n\": 2, \"points\": [[1, 0, 0]]}",
            Format::Json,
            None,
            ParseError::JsonCount {
                n: "2".into(),
                found: 1,
            },
            "\"n\" says 2 points but \"points\" holds 1: a truncated or edited file; fix \"n\" \
             or drop it",
        ),
        (
            b"1 0 0\n1 0 0\n",
            Format::Xyz,
            Some(2),
            ParseError::Row(RowError::Duplicate { a: 0, b: 1 }),
            "points 0 and 1 are duplicates (closer than 1e-12)",
        ),
    ];
    let dir = tempfile::tempdir().unwrap();
    for (k, (bytes, format, line, want, words)) in cases.into_iter().enumerate() {
        let (got_line, got) = PointSet::parse(bytes, format).unwrap_err();
        assert_eq!((got_line, &got), (line, &want), "case {k}");
        assert_eq!(got.to_string(), words, "case {k}");
        // Through a file: the same kind, with the file and line in front.
        let ext = if format == Format::Csv { "csv" } else { "json" };
        let ext = if format == Format::Xyz { "xyz" } else { ext };
        let path = tmp(&dir, &format!("bad{k}.{ext}"));
        fs::write(&path, bytes).unwrap();
        let e = PointSet::read(&path).unwrap_err();
        assert!(
            matches!(&e.kind, PointsErrorKind::Parse(p) if *p == want),
            "case {k}: {e:?}"
        );
        let at = match line {
            Some(l) => format!("{}:{l}: {words}", path.display()),
            None => format!("{}: {words}", path.display()),
        };
        assert_eq!(e.to_string(), at, "case {k}");
        // The command line says it once (its error chain holds no second copy).
        let o = run(&["measure", "-i", path.to_str().unwrap()]);
        assert!(!o.status.success(), "case {k}");
        assert_eq!(stderr(&o), format!("error: {at}\n"), "case {k}");
    }
    let e = PointSet::read(std::path::Path::new("points.dat")).unwrap_err();
    assert!(matches!(e.kind, PointsErrorKind::Format(_)), "{e:?}");
}
