//! The HTML viewer, in a real browser: headless Chromium (software WebGL, SwiftShader) opens
//! the page the `view` command wrote, from `file://`, and the page's self-test (`#selftest`)
//! writes what it decoded, counted and drew into the DOM, read back with `--dump-dom`; the
//! pictures are read back as screenshots. Expectations are computed here, independently:
//! f32 bits of the input, `measure`'s Voronoi counts, and the nearest point per pixel.
//!
//! Chromium: `$UNISPHERE_CHROMIUM`, else `chromium`, `chromium-browser` or `google-chrome`
//! on PATH; when none is there and we are root with apt-get, Debian's `chromium` is
//! installed (as scripts/test does). Only when that fails too are the browser tests skipped,
//! with a loud message.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

use glam::DVec3;
use unisphere::measure::voronoi::voronoi;
use unisphere::potential::{Kind, Potential};
use unisphere::report::plot::{neighbour_colour, png, rasterise_hemisphere};
use unisphere::{generate, view, PointSet};

/// The view the page opens with (that of `plot voronoi`).
const VIEW: DVec3 = DVec3::new(0.30, -0.89, 0.34);

fn find_chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("UNISPHERE_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    for name in ["chromium", "chromium-browser", "google-chrome"] {
        for dir in std::env::split_paths(&path) {
            let p = dir.join(name);
            if p.is_file() {
                return Some(p);
            }
        }
    }
    None
}

/// Chromium, installed when missing and possible; None (after a loud message) otherwise.
fn chromium() -> Option<&'static Path> {
    static FOUND: OnceLock<Option<PathBuf>> = OnceLock::new();
    FOUND
        .get_or_init(|| {
            if let Some(p) = find_chromium() {
                return Some(p);
            }
            let root = unsafe { libc::geteuid() } == 0;
            if root && Path::new("/usr/bin/apt-get").exists() {
                eprintln!("tests/view: no chromium found; installing Debian's chromium");
                let ok = Command::new("sh")
                    .args([
                        "-c",
                        "DEBIAN_FRONTEND=noninteractive apt-get update -qq && \
                         DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null",
                    ])
                    .status()
                    .is_ok_and(|s| s.success());
                if ok {
                    if let Some(p) = find_chromium() {
                        return Some(p);
                    }
                }
            }
            eprintln!(
                "\n==========================================================================\n\
                 tests/view: SKIPPED: no Chromium found and it could not be installed.\n\
                 Install Debian's `chromium` (or set UNISPHERE_CHROMIUM) to run the browser tests.\n\
                 ==========================================================================\n"
            );
            None
        })
        .as_deref()
}

/// One browser at a time: they are heavy, and timings should not race each other.
fn browser_lock() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

struct Run {
    stdout: String,
    stderr: String,
    wall: Duration,
}

/// Runs headless Chromium with `args` (a fresh profile each time), killed after 180 s.
fn headless(chrome: &Path, args: &[String]) -> Run {
    let profile = tempfile::tempdir().unwrap();
    let mut cmd = Command::new(chrome);
    cmd.args([
        "--headless=new",
        "--no-sandbox",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--disable-gpu-sandbox",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--hide-scrollbars",
        "--force-device-scale-factor=1",
        "--enable-logging=stderr",
        "--v=0",
    ])
    .arg(format!("--user-data-dir={}", profile.path().display()))
    .args(args)
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    let start = Instant::now();
    let mut child = cmd.spawn().expect("chromium starts");
    let (mut out, mut err) = (child.stdout.take().unwrap(), child.stderr.take().unwrap());
    let t_out = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut out, &mut s).ok();
        s
    });
    let t_err = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut err, &mut s).ok();
        s
    });
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if start.elapsed() > Duration::from_secs(180) {
            child.kill().ok();
            child.wait().ok();
            panic!("chromium ran past 180 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    Run {
        stdout: t_out.join().unwrap(),
        stderr: t_err.join().unwrap(),
        wall: start.elapsed(),
    }
}

fn url(page: &Path, fragment: &str) -> String {
    let abs = std::fs::canonicalize(page).unwrap();
    format!("file://{}#{fragment}", abs.display())
}

/// Console messages Chromium logged (any level: the page logs nothing when all is well).
fn console_lines(stderr: &str) -> Vec<&str> {
    stderr.lines().filter(|l| l.contains(":CONSOLE")).collect()
}

/// The page's self-test report, from the dumped DOM.
fn selftest(chrome: &Path, page: &Path, budget_ms: u32) -> (serde_json::Value, Run) {
    let run = headless(
        chrome,
        &[
            "--dump-dom".into(),
            format!("--virtual-time-budget={budget_ms}"),
            "--window-size=900,800".into(),
            url(page, "selftest"),
        ],
    );
    let dom = &run.stdout;
    let open = dom
        .find("id=\"selftest\"")
        .unwrap_or_else(|| panic!("no #selftest in the DOM; stderr:\n{}", run.stderr));
    let start = open + dom[open..].find('>').unwrap() + 1;
    let end = start + dom[start..].find("</pre>").unwrap();
    let text = dom[start..end]
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&amp;", "&");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| {
        panic!(
            "self-test output is not JSON ({e}): {text:?}\nstderr:\n{}",
            run.stderr
        )
    });
    (v, run)
}

/// FNV-1a over the f32 little-endian bytes of the points: what the page must have decoded.
fn f32_hash(points: &[DVec3]) -> u64 {
    let mut h: u32 = 0x811c9dc5;
    for p in points {
        for c in [p.x, p.y, p.z] {
            for b in (c as f32).to_le_bytes() {
                h ^= b as u32;
                h = h.wrapping_mul(0x01000193);
            }
        }
    }
    h as u64
}

fn write_npy(set: &PointSet, dir: &Path, name: &str) -> PathBuf {
    let p = dir.join(name);
    set.write(&p).unwrap();
    p
}

/// `unisphere view` with `args`; the page's path and the command's stderr.
fn view_cli(dir: &Path, inputs: &[&Path], extra: &[&str]) -> (PathBuf, String) {
    let page = dir.join("page.html");
    let mut args: Vec<String> = vec!["view".into()];
    for i in inputs {
        args.push("-i".into());
        args.push(i.display().to_string());
    }
    args.push("-o".into());
    args.push(page.display().to_string());
    args.extend(extra.iter().map(|s| s.to_string()));
    let out = common::bin().args(&args).output().unwrap();
    let err = common::stderr(&out);
    assert!(out.status.success(), "view failed: {err}");
    (page, err)
}

fn counts_json(counts: &std::collections::BTreeMap<usize, usize>) -> serde_json::Value {
    serde_json::Value::Object(
        counts
            .iter()
            .map(|(k, v)| (k.to_string(), serde_json::json!(v)))
            .collect(),
    )
}

fn assert_clean(report: &serde_json::Value, run: &Run) {
    assert_eq!(
        report["errors"],
        serde_json::json!([]),
        "the page reported errors"
    );
    assert!(report.get("failed").is_none(), "the page failed: {report}");
    assert_eq!(report["glError"], 0, "a WebGL error");
    let console = console_lines(&run.stderr);
    assert!(console.is_empty(), "console messages: {console:#?}");
}

#[test]
fn page_has_no_external_references() {
    let set = generate::lp(4, 4).unwrap();
    let pot = Potential::new(Kind::V3, Some(7.0), None, set.len()).unwrap();
    let v = view::build(
        &[view::Input {
            title: "lp \"4,4\" </script>".into(),
            points: &set.points,
            potential: pot,
        }],
        &view::Options {
            title: "a <b> & \"c\"".into(),
            ..view::Options::default()
        },
    )
    .unwrap();
    let html = &v.html;
    let lower = html.to_lowercase();
    assert!(
        !lower.contains("http:") && !lower.contains("https:"),
        "a URL"
    );
    // Every src= / href= value (quoted or not), and CSS url(…): none may leave the file.
    let mut values = Vec::new();
    for attr in ["src=", "href=", "url("] {
        let mut at = 0;
        while let Some(i) = lower[at..].find(attr) {
            let s = at + i + attr.len();
            let rest = &html[s..];
            let v: String = rest
                .trim_start_matches(['"', '\''])
                .chars()
                .take_while(|c| !matches!(c, '"' | '\'' | ' ' | '>' | ')'))
                .collect();
            values.push(v);
            at = s;
        }
    }
    for v in &values {
        assert!(
            !v.starts_with("//") && !v.contains("://"),
            "external reference {v:?}"
        );
    }
    // Nothing the page could fetch: no fetch/XHR/import/worker script.
    for api in [
        "fetch(",
        "xmlhttprequest",
        "import(",
        "new worker",
        "<link",
        "@import",
    ] {
        assert!(!lower.contains(api), "the page uses {api}");
    }
    // The title was escaped: one closing </script> per opening <script>.
    assert_eq!(
        html.matches("<script").count(),
        html.matches("</script>").count()
    );
    assert!(html.contains("\\u003c/script>"), "the JSON escapes <");
    assert!(html.contains("<title>a &lt;b&gt; &amp; &quot;c&quot;</title>"));
}

/// The page decodes the embedded points to the input's f32 bits, counts the neighbours as
/// `measure` does, shows those counts in its legend, draws a picture that is not blank,
/// reacts to a scripted drag and logs nothing.
#[test]
fn lp44_selftest_in_the_browser() {
    let Some(chrome) = chromium() else { return };
    let dir = tempfile::tempdir().unwrap();
    let set = generate::lp(4, 4).unwrap();
    let input = write_npy(&set, dir.path(), "lp44.npy");
    let (page, err) = view_cli(dir.path(), &[&input], &[]);
    assert!(
        err.contains("wrote") && (err.contains(" kB)") || err.contains(" MB)")),
        "the command states the size: {err}"
    );
    let _guard = browser_lock();
    let (r, run) = selftest(chrome, &page, 20_000);
    assert_clean(&r, &run);
    let vor = voronoi(&set.points).unwrap();
    let p = &r["panels"][0];
    assert_eq!(p["n"], set.len());
    assert_eq!(
        p["hash"].as_u64().unwrap(),
        f32_hash(&set.points),
        "decoded bits"
    );
    let first = p["first"].as_array().unwrap();
    for (k, c) in [set.points[0].x, set.points[0].y, set.points[0].z]
        .iter()
        .enumerate()
    {
        assert_eq!(first[k].as_f64().unwrap(), *c as f32 as f64, "point 0");
    }
    let sum: f64 = set
        .points
        .iter()
        .map(|p| (p.x as f32 as f64) + (p.y as f32 as f64) + (p.z as f32 as f64))
        .sum();
    assert!((p["sum"].as_f64().unwrap() - sum).abs() < 1e-9);
    assert_eq!(p["counts"], counts_json(&vor.counts), "decoded degrees");
    assert_eq!(p["legend"], counts_json(&vor.counts), "legend counts");
    assert_eq!(vor.counts[&5], 12);
    assert_eq!(p["cells"], "all");
    // Σ over cells of their corners = 6N − 12 fan triangles for a simple triangulation.
    assert_eq!(p["cellTris"], 6 * set.len() - 12);
    let lit = p["litFraction"].as_f64().unwrap();
    // The disc covers π/4 of a square canvas: most of it must be drawn.
    assert!(lit > 0.6 && lit < 0.8, "lit fraction {lit}");
    assert_eq!(r["dragRotated"], true);
    let changed = r["dragChanged"].as_f64().unwrap();
    assert!(changed > 0.1, "a drag changed only {changed} of the pixels");
}

fn decode_png(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let bytes = std::fs::read(path).unwrap();
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let ch = info.color_type.samples();
    let px = buf[..info.buffer_size()]
        .chunks(ch)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    (info.width, info.height, px)
}

fn screenshot(chrome: &Path, page: &Path, fragment: &str, size: u32, out: &Path) -> Run {
    let run = headless(
        chrome,
        &[
            format!("--screenshot={}", out.display()),
            format!("--window-size={size},{size}"),
            "--virtual-time-budget=20000".into(),
            url(page, fragment),
        ],
    );
    assert!(out.exists(), "no screenshot; stderr:\n{}", run.stderr);
    run
}

/// LP(4,4) seen from the default view, flat colours, no edges or points: the pixels in the
/// five-neighbour colour are where the nearest point (brute force per pixel, through the
/// plot module's exact raster of the same orthographic view) is a pentagon's centre.
#[test]
fn lp44_defect_colour_covers_the_expected_pixels() {
    let Some(chrome) = chromium() else { return };
    let dir = tempfile::tempdir().unwrap();
    let set = generate::lp(4, 4).unwrap();
    let input = write_npy(&set, dir.path(), "lp44.npy");
    let (page, _) = view_cli(dir.path(), &[&input], &[]);
    let size = 480;
    let shot = dir.path().join("flat.png");
    let run = {
        let _guard = browser_lock();
        screenshot(chrome, &page, "bare&flat&edges=0&points=0", size, &shot)
    };
    let console = console_lines(&run.stderr);
    assert!(console.is_empty(), "console messages: {console:#?}");
    let (w, h, px) = decode_png(&shot);
    assert_eq!((w, h), (size, size));
    let red = neighbour_colour(5);
    let vor = voronoi(&set.points).unwrap();
    let hemi = rasterise_hemisphere(&set.points, VIEW, size).unwrap();
    let (mut expected, mut seen, mut both) = (0usize, 0usize, 0usize);
    for y in 0..size {
        for x in 0..size {
            let want = hemi.cell(x, y).is_some_and(|c| vor.degree[c] == 5);
            let got = px[(y * size + x) as usize] == red;
            expected += want as usize;
            seen += got as usize;
            both += (want && got) as usize;
        }
    }
    std::fs::copy(
        &shot,
        std::env::temp_dir().join("unisphere-view-lp44-flat.png"),
    )
    .ok();
    let share = |c: usize| c as f64 / (size * size) as f64;
    eprintln!(
        "LP(4,4) defect colour: {:.4} of the pixels, expected {:.4}, both {:.4}",
        share(seen),
        share(expected),
        share(both)
    );
    assert!(
        expected > 1000,
        "the view shows pentagons ({expected} pixels)"
    );
    let rel = (seen as f64 - expected as f64).abs() / expected as f64;
    assert!(
        rel < 0.04,
        "defect share {} vs {} expected",
        share(seen),
        share(expected)
    );
    // And in the same places, not just as many.
    assert!(
        both as f64 > 0.95 * expected as f64,
        "overlap {both} of {expected}"
    );
    // The hexagon colour fills most of the rest of the disc.
    let calm = px.iter().filter(|&&c| c == neighbour_colour(6)).count();
    assert!(share(calm) > 0.6, "hexagons cover {}", share(calm));
}

/// A scripted drag (real pointer events through the page's handlers) turns the sphere; the
/// same page without it gives the same picture twice.
#[test]
fn scripted_drag_changes_the_screenshot() {
    let Some(chrome) = chromium() else { return };
    let dir = tempfile::tempdir().unwrap();
    let set = generate::lp(4, 4).unwrap();
    let input = write_npy(&set, dir.path(), "lp44.npy");
    let (page, _) = view_cli(dir.path(), &[&input], &[]);
    let (a, b, c) = (
        dir.path().join("a.png"),
        dir.path().join("b.png"),
        dir.path().join("c.png"),
    );
    {
        let _guard = browser_lock();
        screenshot(chrome, &page, "bare", 360, &a);
        screenshot(chrome, &page, "bare", 360, &b);
        screenshot(chrome, &page, "bare&drag=90,35", 360, &c);
    }
    let (pa, pb, pc) = (decode_png(&a).2, decode_png(&b).2, decode_png(&c).2);
    let differ = |x: &[[u8; 3]], y: &[[u8; 3]]| {
        x.iter().zip(y).filter(|(p, q)| p != q).count() as f64 / x.len() as f64
    };
    assert_eq!(differ(&pa, &pb), 0.0, "the same view twice differs");
    // Nothing reaches past the silhouette (the disc of radius 360/2 − 1 px): dots at the limb
    // are squeezed as discs on the sphere, and clipped to its disc. (They used to stick out
    // by up to half a dot, 2.5 px here.)
    let rad = 360.0 / 2.0 - 1.0;
    let outside = pa
        .iter()
        .enumerate()
        .filter(|(i, c)| {
            let (x, y) = ((i % 360) as f64 + 0.5, (i / 360) as f64 + 0.5);
            ((x - 180.0).powi(2) + (y - 180.0).powi(2)).sqrt() > rad + 1.0 && **c != [255, 255, 255]
        })
        .count();
    assert_eq!(
        outside, 0,
        "{outside} pixels drawn outside the sphere's silhouette"
    );
    let d = differ(&pa, &pc);
    assert!(d > 0.1, "the drag changed {d} of the pixels");
    std::fs::copy(
        &c,
        std::env::temp_dir().join("unisphere-view-lp44-dragged.png"),
    )
    .ok();
    std::fs::copy(&a, std::env::temp_dir().join("unisphere-view-lp44.png")).ok();
}

/// Two inputs side by side (random start, LP): each panel decodes its own points and counts.
/// With --cells-up-to below N, only the defect cells are embedded and drawn.
#[test]
fn two_panels_and_defect_only_cells() {
    let Some(chrome) = chromium() else { return };
    let dir = tempfile::tempdir().unwrap();
    let start = generate::random(700, 3).unwrap();
    let best = generate::lp(4, 4).unwrap();
    let a = write_npy(&start, dir.path(), "start.npy");
    let b = write_npy(&best, dir.path(), "best.npy");
    let (page, err) = view_cli(dir.path(), &[&a, &b], &["--cells-up-to", "600"]);
    assert!(
        err.contains("only the"),
        "the command says which cells: {err}"
    );
    let _guard = browser_lock();
    let (r, run) = selftest(chrome, &page, 20_000);
    assert_clean(&r, &run);
    for (k, set) in [&start, &best].iter().enumerate() {
        let p = &r["panels"][k];
        let vor = voronoi(&set.points).unwrap();
        assert_eq!(
            p["hash"].as_u64().unwrap(),
            f32_hash(&set.points),
            "panel {k}"
        );
        assert_eq!(p["legend"], counts_json(&vor.counts), "panel {k}");
        let defect_tris: usize = vor.defects.iter().map(|&i| vor.degree[i]).sum();
        if set.len() > 600 {
            assert_eq!(p["cells"], "defects", "panel {k}");
            assert_eq!(p["cellTris"], defect_tris, "panel {k}");
        } else {
            assert_eq!(p["cells"], "all", "panel {k}");
        }
        assert_eq!(p["defectTris"], defect_tris, "panel {k}");
    }
}

/// The command's limit on load time: a page of N ≈ 10⁵ points with every cell opens (decoded,
/// buffers built, first frame finished) within 15 s of software WebGL on a loaded CI core.
const LOAD_LIMIT_MS: f64 = 15_000.0;

#[test]
fn n_1e5_with_cells_loads_within_the_stated_time() {
    let Some(chrome) = chromium() else { return };
    let dir = tempfile::tempdir().unwrap();
    let (m, n) = generate::lp_nearest(100_000);
    let set = generate::lp(m, n).unwrap();
    let input = write_npy(&set, dir.path(), "big.npy");
    let t = Instant::now();
    let (page, err) = view_cli(dir.path(), &[&input], &[]);
    let build = t.elapsed();
    let size = std::fs::metadata(&page).unwrap().len();
    let _guard = browser_lock();
    let (r, run) = selftest(chrome, &page, 60_000);
    assert_clean(&r, &run);
    let p = &r["panels"][0];
    assert_eq!(p["cells"], "all");
    assert_eq!(p["hash"].as_u64().unwrap(), f32_hash(&set.points));
    let vor = voronoi(&set.points).unwrap();
    assert_eq!(p["legend"], counts_json(&vor.counts));
    let load = r["loadMs"].as_f64().unwrap();
    eprintln!(
        "N = {}: page {:.1} MB built in {:.1} s; the browser loaded it in {:.0} ms \
         (Chromium's whole run {:.1} s); {err}",
        set.len(),
        size as f64 / 1e6,
        build.as_secs_f64(),
        load,
        run.wall.as_secs_f64()
    );
    assert!(
        load < LOAD_LIMIT_MS,
        "N = {} loaded in {load} ms",
        set.len()
    );
}

/// Camera coordinates (right, up, towards the viewer) of the page's first view.
fn camera(p: DVec3) -> DVec3 {
    let v = VIEW.normalize();
    let reference = if v.z.abs() < 0.9 { DVec3::Z } else { DVec3::Y };
    let right = reference.cross(v).normalize();
    let up = v.cross(right);
    DVec3::new(p.dot(right), p.dot(up), p.dot(v))
}

/// Large N, as a user first sees it: above `--points-up-to` (default 50 000) the points start
/// off, and where cells are under 4 px across (here N = 60 000 on a 300 px canvas: 2.2 px,
/// what 10⁶ is on the default 640 px one) each defect is drawn as a mark in its colour on
/// a plainly shaded sphere. Only defect cells are embedded (`--cells-up-to` below N), as at
/// 10⁶. Before, the dots painted the disc black and no defect could be seen. Checked against
/// the defects' own projections: (a) nearly every defect on the front half has a defect
/// colour within a pixel of where it projects, (b) away from the defects the sphere is a
/// light grey, never dark; and the page's hover lookup agrees with brute force.
#[test]
fn large_n_shows_the_defects_by_default() {
    let Some(chrome) = chromium() else { return };
    let t = Instant::now();
    let dir = tempfile::tempdir().unwrap();
    let set = generate::fibonacci(60_000).unwrap();
    let input = write_npy(&set, dir.path(), "fib.npy");
    let (page, _) = view_cli(dir.path(), &[&input], &["--cells-up-to", "20000"]);
    let vor = voronoi(&set.points).unwrap();
    let size = 300u32;
    let shot = dir.path().join("large.png");
    let (r, run) = {
        let _guard = browser_lock();
        let run = screenshot(chrome, &page, "bare", size, &shot);
        let console = console_lines(&run.stderr);
        assert!(console.is_empty(), "console messages: {console:#?}");
        selftest(chrome, &page, 30_000)
    };
    assert_clean(&r, &run);
    assert_eq!(r["state"]["points"], false, "points start off above 50 000");
    // (The self-test's 640 px canvas has 4.6 px cells at this N, so no marks there; the
    // 300 px screenshot below has 2.2 px ones.)
    assert!(r["note"].as_str().unwrap().contains("points start off"));
    let pick = &r["panels"][0]["pick"];
    assert_eq!(
        pick["agree"], pick["queries"],
        "hover lookup vs brute force: {pick}"
    );

    let (w, h, px) = decode_png(&shot);
    assert_eq!((w, h), (size, size));
    // The page's disc: radius min(W, H)/2 − 1 device pixels, centred; marks lifted by 1.004.
    let rad = size as f64 / 2.0 - 1.0;
    let centre = size as f64 / 2.0;
    let defect_colours: Vec<[u8; 3]> = vor
        .counts
        .keys()
        .filter(|&&k| k != 6)
        .map(|&k| neighbour_colour(k))
        .collect();
    // A defect colour under the page's shading (0.8 + 0.2 cos θ, θ from the view axis).
    let is_defect = |c: [u8; 3]| {
        defect_colours.iter().any(|d| {
            (80..=100).any(|s| {
                (0..3).all(|k| (c[k] as f64 - d[k] as f64 * s as f64 / 100.0).abs() <= 4.0)
            })
        })
    };
    let mut projected = Vec::new();
    let (mut front, mut found) = (0usize, 0usize);
    for &i in &vor.defects {
        let c = camera(set.points[i]);
        if c.z <= 0.0 {
            continue;
        }
        let (x, y) = (centre + 1.004 * c.x * rad, centre - 1.004 * c.y * rad);
        projected.push((x, y));
        if c.z < 0.5 {
            continue; // squeezed towards the limb
        }
        front += 1;
        let (xi, yi) = (x.floor() as i64, y.floor() as i64);
        let hit = (-1..=1).any(|dy| {
            (-1..=1).any(|dx| {
                let (xx, yy) = (xi + dx, yi + dy);
                xx >= 0
                    && yy >= 0
                    && xx < size as i64
                    && yy < size as i64
                    && is_defect(px[(yy as u32 * size + xx as u32) as usize])
            })
        });
        found += hit as usize;
    }
    // Pixels far from every defect, inside the disc: the bare shaded sphere.
    let (mut far, mut plain, mut dark, mut defect_px) = (0usize, 0usize, 0usize, 0usize);
    for y in 0..size {
        for x in 0..size {
            let c = px[(y * size + x) as usize];
            let (fx, fy) = (x as f64 + 0.5, y as f64 + 0.5);
            let rr = ((fx - centre).powi(2) + (fy - centre).powi(2)).sqrt();
            if rr > rad - 2.0 {
                continue;
            }
            defect_px += is_defect(c) as usize;
            if c.iter().all(|&v| v < 100) {
                dark += 1;
            }
            let near = projected
                .iter()
                .any(|&(px_, py_)| (px_ - fx).powi(2) + (py_ - fy).powi(2) < 16.0);
            if near {
                continue;
            }
            far += 1;
            let grey = c.iter().max().unwrap() - c.iter().min().unwrap() <= 12;
            plain += (grey && c.iter().all(|&v| v >= 170)) as usize;
        }
    }
    std::fs::copy(
        &shot,
        std::env::temp_dir().join("unisphere-view-large-n.png"),
    )
    .ok();
    eprintln!(
        "N = {}: {} defects, {front} on the front half: {found} show their colour; \
         {defect_px} defect-coloured pixels; {plain} of {far} pixels away from defects plain, \
         {dark} dark; hover lookup {pick}; whole test {:.1} s",
        set.len(),
        vor.defects.len(),
        t.elapsed().as_secs_f64()
    );
    assert!(front > 50, "the view shows defects ({front})");
    assert!(
        found as f64 >= 0.95 * front as f64,
        "only {found} of {front} front defects show a defect colour"
    );
    assert_eq!(dark, 0, "dark pixels on the sphere: the points cover it");
    assert!(
        plain as f64 > 0.99 * far as f64,
        "away from defects only {plain} of {far} pixels are the plain sphere"
    );
}
