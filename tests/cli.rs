//! The `raycsg` command, run as a user runs it: every subcommand on model
//! files written to a temporary directory, checked against answers computed
//! here in closed form, and every class of bad input, which must fail with
//! a message that says where, and never with a panic.

use std::f64::consts::PI;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use serde_json::Value;

/// A fresh directory for one test, removed when the test ends.
struct Dir(PathBuf);

impl Dir {
    fn new(test: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("raycsg-cli-{}-{test}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create the test directory");
        Self(dir)
    }

    /// Writes `name` in the directory; returns `name` (commands run there).
    fn write(&self, name: &str, text: &str) -> String {
        std::fs::write(self.0.join(name), text).expect("write a test file");
        name.to_owned()
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs the binary in `dir` with `args`, feeding `stdin`.
fn run(dir: &Path, args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_raycsg"))
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start raycsg");
    // A command that fails early may close stdin first: that is not an error here.
    let _ = child.stdin.take().expect("piped stdin").write_all(stdin.as_bytes());
    child.wait_with_output().expect("wait for raycsg")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8(bytes.to_vec()).expect("UTF-8 output")
}

/// Runs a command that must succeed; returns its standard output.
#[track_caller]
fn ok(dir: &Dir, args: &[&str], stdin: &str) -> String {
    let out = run(&dir.0, args, stdin);
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert!(out.status.success(), "raycsg {args:?} failed ({}):\n{stderr}", out.status);
    assert!(!stderr.contains("panicked"), "raycsg {args:?} panicked:\n{stderr}");
    stdout
}

/// Runs a command that must fail with exit code `code` and no panic;
/// returns its standard error.
#[track_caller]
fn fails_with(dir: &Dir, code: i32, args: &[&str], stdin: &str) -> (String, String) {
    let out = run(&dir.0, args, stdin);
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert_eq!(out.status.code(), Some(code), "raycsg {args:?}: stdout {stdout:?}, stderr {stderr:?}");
    assert!(!stderr.contains("panicked"), "raycsg {args:?} panicked:\n{stderr}");
    assert!(!stderr.trim().is_empty(), "raycsg {args:?} failed without a message");
    (stdout, stderr)
}

/// A failure of the input or query (exit 1) with nothing on stdout; returns stderr.
#[track_caller]
fn fails(dir: &Dir, args: &[&str], stdin: &str) -> String {
    let (stdout, stderr) = fails_with(dir, 1, args, stdin);
    assert_eq!(stdout, "", "raycsg {args:?} printed before failing");
    stderr
}

/// Asserts that `stderr` holds `want` (for example `file:3:11`).
#[track_caller]
fn says(stderr: &str, want: &[&str]) {
    for w in want {
        assert!(stderr.contains(w), "expected {w:?} in the message {stderr:?}");
    }
}

/// The column printed after `prefix` (`file:line:`) in an error message.
#[track_caller]
fn column_after(stderr: &str, prefix: &str) -> u32 {
    let at = stderr.find(prefix).unwrap_or_else(|| panic!("expected {prefix:?} in {stderr:?}"));
    let rest = &stderr[at + prefix.len()..];
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    assert!(rest[digits.len()..].starts_with(':'), "no column after {prefix:?} in {stderr:?}");
    digits.parse().unwrap_or_else(|_| panic!("no column after {prefix:?} in {stderr:?}"))
}

#[track_caller]
fn close(found: f64, want: f64, what: &str) {
    assert!((found - want).abs() <= 1e-9 * want.abs().max(1.0), "{what}: found {found}, expected {want}");
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("expected a number, found {v}"))
}

#[track_caller]
fn vec3(v: &Value, want: [f64; 3], what: &str) {
    let a = v.as_array().unwrap_or_else(|| panic!("{what}: expected an array, found {v}"));
    assert_eq!(a.len(), 3, "{what}: {v}");
    for (i, (x, w)) in a.iter().zip(want).enumerate() {
        close(num(x), w, &format!("{what}[{i}]"));
    }
}

/// The JSON objects of `--json` output, one per line.
fn json_lines(stdout: &str) -> Vec<Value> {
    stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("line {l:?} is not JSON: {e}")))
        .collect()
}

/// The rows of a ray table: (in, out, thickness, entered, left).
fn table_rows(stdout: &str) -> Vec<(f64, f64, f64, String, String)> {
    stdout
        .lines()
        .filter(|l| l.starts_with("    ") && !l.contains("Thickness") && !l.contains("(no hit)"))
        .map(|l| {
            let mut words = l.split_whitespace();
            let mut next = || words.next().expect("a column").parse::<f64>().expect("a number");
            let (t_in, t_out, thick) = (next(), next(), next());
            // Two label columns of 28 characters after the numbers.
            let labels = &l[4 + 3 * 13 + 1..];
            let (entered, left) = labels.split_at(29.min(labels.len()));
            (t_in, t_out, thick, entered.trim().to_owned(), left.trim().to_owned())
        })
        .collect()
}

/// A sphere of radius 2 about (1, 2, 3).
const SPHERE: &str = "Sphere(r: 2, translate: (1, 2, 3))\n";

/// A 4×4×4 box about the origin with a ball of radius 1 cut from its centre.
const HOLLOW_RON: &str = "\
// A box with a spherical hole.
Difference(name: \"part\", children: [
    Box(size: 4, center: true),
    Sphere(name: \"hole\", r: 1),
])
";
const HOLLOW_SCAD: &str = "difference() {\n  cube(4, center = true);\n  sphere(r = 1);\n}\n";

// ---------------------------------------------------------------------------
// check

#[test]
fn check_prints_primitives_depth_bounds_and_tolerance() {
    let dir = Dir::new("check");
    let ron = dir.write(
        "two.ron",
        "Union(children: [\n  Box(size: (2, 4, 6), center: true, translate: (1, 1, 1)),\n  Sphere(r: 1, translate: (5, 0, 0)),\n])\n",
    );
    let scad = dir.write(
        "two.scad",
        "translate([1, 1, 1]) cube([2, 4, 6], center = true);\ntranslate([5, 0, 0]) sphere(1);\n",
    );
    // The box spans [0, 2] × [-1, 3] × [-2, 4]; the ball [4, 6] × [-1, 1] × [-1, 1].
    let diagonal = (6f64 * 6.0 + 4.0 * 4.0 + 6.0 * 6.0).sqrt();
    let tolerance = format!("{:.1e}", raycsg::tol::REL_MODEL * diagonal);
    // The OpenSCAD file nests one level more: its root union holds the translates.
    for (file, depth) in [(&ron, "depth 2 (compiled 2)"), (&scad, "depth 3 (compiled 2)")] {
        let out = ok(&dir, &["check", file], "");
        assert_eq!(out.lines().count(), 1, "{out}");
        let line = out.trim_end();
        assert!(line.starts_with(&format!("{file}: ok: 2 primitives, ")), "{line}");
        says(line, &[depth, "bounds [0, -1, -2] .. [6, 3, 4]", &format!("tolerance {tolerance}")]);
    }
    let empty = dir.write("empty.ron", "Union(children: [])\n");
    let out = ok(&dir, &["check", &empty], "");
    says(&out, &["empty.ron: ok: 0 primitives", "bounds empty"]);
}

#[test]
fn check_counts_a_deeper_tree_after_flattening() {
    let dir = Dir::new("check-flat");
    // (A ∪ B) ∪ C flattens to one union of three: compiled depth 2.
    let file = dir.write(
        "nested.scad",
        "union() { union() { cube(1); translate([2, 0, 0]) cube(1); } translate([0, 0, 5]) sphere(0.5); }\n",
    );
    let out = ok(&dir, &["check", &file], "");
    says(&out, &["3 primitives", "(compiled 2)", "bounds [-0.5, -0.5, 0] .. [3, 1, 5.5]"]);
}

// ---------------------------------------------------------------------------
// classify

#[test]
fn classify_points_of_a_sphere_from_a_file_and_stdin() {
    let dir = Dir::new("classify");
    let model = dir.write("ball.ron", SPHERE);
    let s = std::f64::consts::SQRT_2;
    // (point, answer) with the sphere |p - (1, 2, 3)| <= 2.
    let cases = [
        ([1.0, 2.0, 3.0], "in"),
        ([1.0, 2.0, 4.9], "in"),
        ([3.0, 2.0, 3.0], "on"),
        ([1.0, 0.0, 3.0], "on"),
        ([1.0 + s, 2.0 + s, 3.0], "on"),
        ([3.5, 2.0, 3.0], "out"),
        ([2.2, 3.2, 4.2], "out"), // √3 · 1.2 ≈ 2.08 from the centre
        ([-100.0, 0.0, 0.0], "out"),
    ];
    let mut points = String::from("# x y z\n\n");
    for (p, _) in &cases {
        points += &format!("{:?} {:?}\t{:?}   # a comment\n", p[0], p[1], p[2]);
    }
    let want: String = cases.iter().map(|(_, c)| format!("{c}\n")).collect();
    let file = dir.write("points.txt", &points);
    assert_eq!(ok(&dir, &["classify", &model, "--points", &file], ""), want);
    assert_eq!(ok(&dir, &["classify", &model, "--points", "-"], &points), want);
}

#[test]
fn classify_a_hollow_box_in_both_formats() {
    let dir = Dir::new("classify-hollow");
    let points = "0 0 0\n0.5 0.5 0.5\n1 0 0\n1.5 0 0\n0 -1.5 1.5\n2 0 0\n2 2 2\n-2 1 -1\n3 0 0\n0 0 -2.5\n";
    let want = "out\nout\non\nin\nin\non\non\non\nout\nout\n";
    for (name, text) in [("hollow.ron", HOLLOW_RON), ("hollow.scad", HOLLOW_SCAD)] {
        let model = dir.write(name, text);
        assert_eq!(ok(&dir, &["classify", &model, "--points", "-"], points), want, "{name}");
    }
}

// ---------------------------------------------------------------------------
// ray

#[test]
fn ray_table_for_a_sphere() {
    let dir = Dir::new("ray-table");
    let model = dir.write("ball.ron", SPHERE);
    // A non-unit direction is normalized: t is a distance.
    let out = ok(&dir, &["ray", &model, "--origin", "-5,2,3", "--dir", "2,0,0"], "");
    assert_eq!(out.lines().next(), Some("Origin (-5, 2, 3)  Direction (1, 0, 0)"), "{out}");
    let rows = table_rows(&out);
    assert_eq!(rows.len(), 1, "{out}");
    let (t_in, t_out, thick, entered, left) = &rows[0];
    close(*t_in, 4.0, "in");
    close(*t_out, 8.0, "out");
    close(*thick, 4.0, "thickness");
    assert_eq!((entered.as_str(), left.as_str()), ("sphere#1 (surface)", "sphere#1 (surface)"));

    // From the centre: the origin is inside.
    let out = ok(&dir, &["ray", &model, "--origin", "1,2,3", "--dir", "0,0,-1"], "");
    let rows = table_rows(&out);
    assert_eq!(rows.len(), 1, "{out}");
    close(rows[0].0, 0.0, "in");
    close(rows[0].1, 2.0, "out");
    assert_eq!(rows[0].3, "(origin inside)");

    // Behind the ray, and beside it: no hit.
    for origin in ["4,2,3", "-5,4.5,3"] {
        let out = ok(&dir, &["ray", &model, "--origin", origin, "--dir", "1,0,0"], "");
        assert!(out.contains("(no hit)") && table_rows(&out).is_empty(), "{origin}: {out}");
    }
}

#[test]
fn ray_json_through_a_hollow_box() {
    let dir = Dir::new("ray-json");
    let model = dir.write("hollow.ron", HOLLOW_RON);
    let out = ok(&dir, &["ray", &model, "--origin", "-5,0,0", "--dir", "1,0,0", "--json"], "");
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 1, "{out}");
    let segs = lines[0]["segments"].as_array().expect("segments");
    assert_eq!(segs.len(), 2, "{out}");
    // Box wall from x = -2 to the hole at x = -1, then from 1 to 2.
    let (a, b) = (&segs[0], &segs[1]);
    close(num(&a["t_in"]), 3.0, "t_in");
    close(num(&a["t_out"]), 4.0, "t_out");
    vec3(&a["in_point"], [-2.0, 0.0, 0.0], "in_point");
    vec3(&a["out_point"], [-1.0, 0.0, 0.0], "out_point");
    vec3(&a["in_normal"], [-1.0, 0.0, 0.0], "in_normal");
    // The hole's wall faces into the hole.
    vec3(&a["out_normal"], [1.0, 0.0, 0.0], "out_normal");
    assert_eq!((a["in_leaf"].as_str(), a["out_leaf"].as_str()), (Some("part/box#1"), Some("hole")));
    assert_eq!((a["in_part"].as_str(), a["out_part"].as_str()), (Some("-x face"), Some("surface")));
    close(num(&b["t_in"]), 6.0, "t_in");
    close(num(&b["t_out"]), 7.0, "t_out");
    vec3(&b["in_point"], [1.0, 0.0, 0.0], "in_point");
    vec3(&b["in_normal"], [-1.0, 0.0, 0.0], "in_normal");
    vec3(&b["out_normal"], [1.0, 0.0, 0.0], "out_normal");
    assert_eq!((b["in_leaf"].as_str(), b["out_leaf"].as_str()), (Some("hole"), Some("part/box#1")));
    assert_eq!(b["out_part"].as_str(), Some("+x face"));
}

#[test]
fn ray_json_oblique_and_from_inside() {
    let dir = Dir::new("ray-oblique");
    let model = dir.write("ball.ron", SPHERE);
    // From (1, 2, 3) - 4·(1, 1, 0) along (1, 1, 0): the centre is at t = 4√2.
    let out = ok(&dir, &["ray", &model, "--origin", "-3,-2,3", "--dir", "1,1,0", "--json"], "");
    let v = &json_lines(&out)[0]["segments"];
    assert_eq!(v.as_array().map(Vec::len), Some(1), "{out}");
    let (c, h) = (4.0 * 2f64.sqrt(), 2f64.sqrt());
    close(num(&v[0]["t_in"]), c - 2.0, "t_in");
    close(num(&v[0]["t_out"]), c + 2.0, "t_out");
    vec3(&v[0]["in_point"], [1.0 - h, 2.0 - h, 3.0], "in_point");
    vec3(&v[0]["out_point"], [1.0 + h, 2.0 + h, 3.0], "out_point");
    vec3(&v[0]["in_normal"], [-h / 2.0, -h / 2.0, 0.0], "in_normal");
    vec3(&v[0]["out_normal"], [h / 2.0, h / 2.0, 0.0], "out_normal");

    // Starting inside: no entry hit.
    let out = ok(&dir, &["ray", &model, "--origin", "1,2,3", "--dir", "0,1,0", "--json"], "");
    let s = &json_lines(&out)[0]["segments"][0];
    close(num(&s["t_in"]), 0.0, "t_in");
    close(num(&s["t_out"]), 2.0, "t_out");
    assert!(s["in_normal"].is_null() && s["in_leaf"].is_null() && s["in_part"].is_null(), "{s}");
    vec3(&s["out_point"], [1.0, 4.0, 3.0], "out_point");
    vec3(&s["out_normal"], [0.0, 1.0, 0.0], "out_normal");
    assert_eq!(s["out_leaf"].as_str(), Some("sphere#1"));
}

#[test]
fn ray_file_gives_one_json_object_per_ray() {
    let dir = Dir::new("ray-file");
    let model = dir.write("hollow.scad", HOLLOW_SCAD);
    let rays = "# ox oy oz dx dy dz\n0 0 0 1 0 0\n\n9 9 9 1 0 0\n-5 0 0 1 0 0\n0 0 -10 0 0 3\n";
    let file = dir.write("rays.txt", rays);
    // Expected (t_in, t_out) per ray, in order.
    let want: [&[(f64, f64)]; 4] =
        [&[(1.0, 2.0)], &[], &[(3.0, 4.0), (6.0, 7.0)], &[(8.0, 9.0), (11.0, 12.0)]];
    for source in [file.as_str(), "-"] {
        let out = ok(&dir, &["ray", &model, "--rays", source, "--json"], rays);
        let lines = json_lines(&out);
        assert_eq!(lines.len(), want.len(), "{source}: {out}");
        for (line, want) in lines.iter().zip(want) {
            let segs = line["segments"].as_array().expect("segments");
            let found: Vec<(f64, f64)> = segs.iter().map(|s| (num(&s["t_in"]), num(&s["t_out"]))).collect();
            assert_eq!(found.len(), want.len(), "{source}: {line}");
            for (f, w) in found.iter().zip(want) {
                close(f.0, w.0, "t_in");
                close(f.1, w.1, "t_out");
            }
        }
    }
    // Without --json: one table per ray.
    let out = ok(&dir, &["ray", &model, "--rays", &file], "");
    assert_eq!(out.matches("Origin (").count(), 4, "{out}");
    assert_eq!(table_rows(&out).len(), 5, "{out}");
    assert_eq!(out.matches("(no hit)").count(), 1, "{out}");
}

// ---------------------------------------------------------------------------
// volume

fn volume_json(dir: &Dir, model: &str, extra: &[&str]) -> (f64, f64) {
    let mut args = vec!["volume", model, "--json"];
    args.extend_from_slice(extra);
    let out = ok(dir, &args, "");
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 1, "{out}");
    let v = &lines[0];
    let keys: Vec<&str> = v.as_object().expect("an object").keys().map(String::as_str).collect();
    let mut sorted = keys.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, ["error_bound", "rays", "seconds", "volume"], "{out}");
    assert!(v["rays"].as_u64().is_some_and(|n| n > 0), "{out}");
    assert!(num(&v["seconds"]) >= 0.0, "{out}");
    let bound = num(&v["error_bound"]);
    assert!(bound >= 0.0, "{out}");
    (num(&v["volume"]), bound)
}

#[test]
fn volume_contains_the_exact_value() {
    let dir = Dir::new("volume");
    let ball = dir.write("ball.ron", SPHERE);
    let hollow = dir.write("hollow.scad", HOLLOW_SCAD);
    let can = dir.write("can.scad", "rotate([30, 45, 0]) cylinder(h = 3, r = 0.5, center = true);\n");
    // (model, exact volume, the tolerances to ask for). The tilted can
    // is not asked for 1e-6: its bound stalls near 1e-5 (at 60 M rays).
    let cases = [
        (ball, 32.0 / 3.0 * PI, &[None, Some("1e-6")][..]),
        (hollow, 64.0 - 4.0 / 3.0 * PI, &[None, Some("1e-6")][..]),
        (can, PI * 0.25 * 3.0, &[None][..]),
    ];
    for &(ref model, exact, tols) in &cases {
        for &rel in tols {
            let extra: Vec<&str> = rel.map(|r| vec!["--rel-tol", r]).unwrap_or_default();
            let (v, bound) = volume_json(&dir, model, &extra);
            assert!((v - exact).abs() <= bound, "{model}: {v} ± {bound} misses {exact}");
            // The bound is of the order asked for (1e-4 by default).
            let asked: f64 = rel.map_or(1e-4, |r| r.parse().expect("a number"));
            assert!(bound <= 2.0 * asked * exact, "{model}: bound {bound} for rel-tol {asked}");
        }
    }
    let out = ok(&dir, &["volume", &cases[0].0], "");
    assert!(out.starts_with("volume ") && out.contains(" ± ") && out.contains(" rays"), "{out}");
    let v: f64 = out.split_whitespace().nth(1).expect("a value").parse().expect("a number");
    assert!((v - cases[0].1).abs() < 1e-3, "{out}");
}

// ---------------------------------------------------------------------------
// bench and the built-in example

#[test]
fn bench_runs_every_workload() {
    let dir = Dir::new("bench");
    let out = ok(&dir, &["bench", "--runs", "1", "--width", "32", "--height", "24"], "");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines[0], "primary-ray classification at 32x24, best of 1");
    // Each workload once on one thread and once on all cores.
    let names = [
        "bench1 (CAD scene)",
        "union of 10 spheres",
        "union of 100 spheres",
        "union of 1000 spheres",
        "union of 10000 spheres",
    ];
    // Then the analytic sphere and three mesh spheres, on one thread.
    let spheres =
        ["analytic sphere", "mesh sphere, 2048 tris", "mesh sphere, 32768 tris", "mesh sphere, 524288 tris"];
    assert_eq!(lines.len(), 1 + 2 * names.len() + spheres.len() + 3, "{out}");
    for (line, name) in lines[11..15].iter().zip(spheres) {
        assert!(line.starts_with(name) && line.contains(" 1 thr ") && line.contains(" 768 rays "), "{line}");
    }
    // Then the render of bench1.ron, on one thread and on all cores.
    assert!(lines[15].starts_with("rendering csg-scenes/bench1.ron at 32x24"), "{out}");
    for line in &lines[16..] {
        assert!(
            line.starts_with("bench1 render") && line.contains(" 768 rays ") && line.contains("shadow rays"),
            "{line}"
        );
    }
    for (i, line) in lines[1..11].iter().enumerate() {
        assert!(line.starts_with(names[i / 2]), "line {i}: {line}");
        assert!(line.contains(" 768 rays ") && line.contains("Mrays/s"), "{line}");
        let hit: f64 = line
            .rsplit('(')
            .next()
            .and_then(|s| s.strip_suffix("% hit)"))
            .expect("hit %")
            .parse()
            .expect("a number");
        assert!((0.0..=100.0).contains(&hit), "{line}");
    }
    for (n, line) in [10, 100, 1000, 10_000].iter().zip(lines[3..].iter().step_by(2)) {
        assert!(line.contains(&format!(" {n} prims ")), "{line}");
    }
    // With a model of one's own.
    let ball = dir.write("ball.ron", SPHERE);
    let out = ok(&dir, &["bench", "--runs", "1", "--width", "8", "--height", "4", "--model", &ball], "");
    assert!(out.lines().nth(1).is_some_and(|l| l.contains(" 1 prims ") && l.contains(" 32 rays ")), "{out}");
}

/// `bench accuracy --quick --out`: a well-formed page whose every plot is a
/// real PNG beside it. Without manifold3d the command must fail, saying how
/// to install it.
#[test]
fn bench_accuracy_writes_a_page_and_its_plots() {
    let dir = Dir::new("accuracy");
    // The options of `bench` itself do not mix with its subcommands.
    fails_with(&dir, 2, &["bench", "--runs", "1", "accuracy"], "");
    fails_with(&dir, 2, &["bench", "accuracy", "--runs", "1"], "");
    let args = ["bench", "accuracy", "--quick", "--out", "docs/ACCURACY.md"];
    let has_manifold =
        Command::new("python3").args(["-c", "import manifold3d"]).output().is_ok_and(|o| o.status.success());
    if !has_manifold {
        let (_, stderr) = fails_with(&dir, 1, &args, "");
        says(&stderr, &["manifold3d", "pip install manifold3d"]);
        eprintln!(
            "skipped the rest of bench_accuracy_writes_a_page_and_its_plots: manifold3d is not installed"
        );
        return;
    }
    let out = ok(&dir, &args, "");
    says(&out, &["wrote docs/ACCURACY.md"]);
    let page = std::fs::read_to_string(dir.0.join("docs/ACCURACY.md")).expect("the page was written");
    assert!(page.starts_with("# Accuracy"), "{page}");
    says(
        &page,
        &[
            "--quick",
            "| machine |",
            "## 1 Volume",
            "## 2 Images",
            "## 3 The naive against the stable quadratic",
            "## 4 Tolerance",
            "## 5 f32 against f64",
            "## 6 What depth and width cost",
            "manifold3d",
        ],
    );
    assert!(!page.contains("NaN") && !page.contains("| inf"), "{page}");
    // Every table row has as many cells as its header.
    let mut cells = None;
    for line in page.lines() {
        if line.starts_with('|') {
            let n = line.matches('|').count();
            match cells {
                None => cells = Some(n),
                Some(c) => assert_eq!(n, c, "a ragged table row: {line}"),
            }
        } else {
            cells = None;
        }
    }
    // Every plot linked is a PNG in docs/accuracy, and every PNG there is linked.
    let links: Vec<&str> = page
        .match_indices("](accuracy/")
        .map(|(i, _)| &page[i + 2..i + 2 + page[i + 2..].find(')').unwrap()])
        .collect();
    assert!(links.len() >= 7, "{links:?}");
    for link in &links {
        let path = dir.0.join("docs").join(link);
        let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{link} is not a PNG");
        let img = image::load_from_memory(&bytes).expect("the plot decodes").into_rgb8();
        assert_eq!(img.dimensions(), (900, 560), "{link}");
        let distinct: std::collections::HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
        assert!(distinct.len() > 20, "{link} is nearly blank");
    }
    let files = std::fs::read_dir(dir.0.join("docs/accuracy")).expect("the plot folder").count();
    assert_eq!(files, links.len(), "{links:?}");
}

#[test]
fn no_arguments_renders_the_demo_and_says_where() {
    let dir = Dir::new("demo");
    let out = ok(&dir, &[], "");
    let png = dir.0.join("raycsg-demo.png");
    says(&out, &["csg-scenes/demo.ron", "640x480", &png.display().to_string()]);
    let img = image::open(&png).expect("the demo image decodes").into_rgb8();
    assert_eq!(img.dimensions(), (640, 480));
    // Not a blank frame: the demo's objects and floor give many colours.
    let distinct: std::collections::HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    assert!(distinct.len() > 1000, "only {} distinct colours", distinct.len());
}

// ---------------------------------------------------------------------------
// Errors: each fails with a message that says where, and never panics.

#[test]
fn missing_model_file() {
    let dir = Dir::new("err-missing");
    let err = fails(&dir, &["check", "missing.ron"], "");
    says(&err, &["missing.ron"]);
    let err = fails(&dir, &["classify", "missing.scad", "--points", "-"], "0 0 0\n");
    says(&err, &["missing.scad"]);
    let model = dir.write("ball.ron", SPHERE);
    let err = fails(&dir, &["classify", &model, "--points", "nowhere.txt"], "");
    says(&err, &["nowhere.txt"]);
}

#[test]
fn unknown_extension() {
    let dir = Dir::new("err-ext");
    let model = dir.write("ball.stl", SPHERE);
    let err = fails(&dir, &["check", &model], "");
    says(&err, &["ball.stl", ".ron", ".scad", ".csg"]);
}

#[test]
fn ron_syntax_error() {
    let dir = Dir::new("err-ron-syntax");
    let model = dir.write("syntax.ron", "Union(children: [\n  Sphere(r: 1),\n  Sphere(r 2),\n])\n");
    let err = fails(&dir, &["check", &model], "");
    // Between the field name (column 10) and the value (column 12).
    let col = column_after(&err, "syntax.ron:3:");
    assert!((10..=12).contains(&col), "{err}");
    let model = dir.write("open.ron", "Union(children: [\n  Sphere(r: 1),\n");
    let err = fails(&dir, &["check", &model], "");
    says(&err, &["open.ron:"]);
}

#[test]
fn unknown_ron_field() {
    let dir = Dir::new("err-ron-field");
    let model = dir.write("field.ron", "Union(children: [\n  Sphere(r: 1, radius: 3),\n])\n");
    let err = fails(&dir, &["check", &model], "");
    says(&err, &["field.ron:2:16:", "radius"]);
    let model = dir.write("variant.ron", "Union(children: [\n  Torus(r: 1),\n])\n");
    let err = fails(&dir, &["check", &model], "");
    says(&err, &["variant.ron:2:", "Torus"]);
}

#[test]
fn negative_radius() {
    let dir = Dir::new("err-negative");
    let model = dir.write("neg.ron", "Union(children: [\n  Sphere(r: -1),\n])\n");
    let err = fails(&dir, &["check", &model], "");
    column_after(&err, "neg.ron:2:");
    says(&err, &["-1"]);
    let model = dir.write("neg.scad", "// a comment\nsphere(r = -1);\n");
    let err = fails(&dir, &["check", &model], "");
    says(&err, &["neg.scad:2:1:", "radius", "-1"]);
    let model = dir.write("neg-cyl.scad", "union() {\n  cylinder(h = 1, r = -0.5);\n}\n");
    let err = fails(&dir, &["ray", &model, "--origin", "0,0,0", "--dir", "1,0,0"], "");
    says(&err, &["neg-cyl.scad:2:3:", "radius"]);
}

#[test]
fn non_finite_number() {
    let dir = Dir::new("err-inf");
    let model = dir.write("inf.ron", "Sphere(r: 1e999)\n");
    let err = fails(&dir, &["check", &model], "");
    column_after(&err, "inf.ron:1:");
    says(&err, &["finite"]);
    let model = dir.write("inf.scad", "sphere(r = 1e999);\n");
    let err = fails(&dir, &["check", &model], "");
    says(&err, &["inf.scad:1:12:", "1e999", "finite"]);
    let model = dir.write("inf-translate.ron", "Box(\n  translate: (0, 1e999, 0),\n)\n");
    let err = fails(&dir, &["check", &model], "");
    column_after(&err, "inf-translate.ron:");
}

#[test]
fn singular_scale() {
    let dir = Dir::new("err-singular");
    let model = dir.write("flat.ron", "Union(children: [\n  Box(size: 1, scale: (1, 0, 1)),\n])\n");
    let err = fails(&dir, &["check", &model], "");
    column_after(&err, "flat.ron:2:");
    says(&err, &["scale"]);
    let model = dir.write("flat.scad", "\nscale([1, 0, 1]) cube(1);\n");
    let err = fails(&dir, &["check", &model], "");
    says(&err, &["flat.scad:2:1:", "scale"]);
    let model =
        dir.write("flat-matrix.scad", "multmatrix([[1, 0, 0, 0], [2, 0, 0, 0], [0, 0, 1, 0]]) cube(1);\n");
    let err = fails(&dir, &["check", &model], "");
    says(&err, &["flat-matrix.scad:1:1:", "singular"]);
}

#[test]
fn unsupported_openscad_construct() {
    let dir = Dir::new("err-hull");
    let model = dir.write("hull.scad", "union() {\n  hull() { cube(1); sphere(1); }\n}\n");
    let err = fails(&dir, &["check", &model], "");
    says(&err, &["hull.scad:2:3:", "hull"]);
    let model = dir.write("module.scad", "module m() { cube(1); }\nm();\n");
    let err = fails(&dir, &["check", &model], "");
    says(&err, &["module.scad:1:1:", "module"]);
}

#[test]
fn bad_points_lines() {
    let dir = Dir::new("err-points");
    let model = dir.write("ball.ron", SPHERE);
    let err = fails(&dir, &["classify", &model, "--points", "-"], "1 2 x\n");
    says(&err, &["<stdin>:1:5:", "`x`"]);
    // Too few numbers: the position is the end of the line.
    let err = fails(&dir, &["classify", &model, "--points", "-"], "1 2\n");
    says(&err, &["<stdin>:1:4:", "3 numbers"]);
    let err = fails(&dir, &["classify", &model, "--points", "-"], "1 2 3 4\n");
    says(&err, &["<stdin>:1:7:", "`4`"]);
    let err = fails(&dir, &["classify", &model, "--points", "-"], "1 2 1e999\n");
    says(&err, &["<stdin>:1:5:", "1e999"]);
    // In a file, after a comment and a good line: the good line was answered.
    let file = dir.write("points.txt", "# header\n1 2 3\n  1 2 x\n");
    let (stdout, stderr) = fails_with(&dir, 1, &["classify", &model, "--points", &file], "");
    assert_eq!(stdout, "in\n");
    says(&stderr, &["points.txt:3:7:", "`x`"]);
}

#[test]
fn bad_rays() {
    let dir = Dir::new("err-rays");
    let model = dir.write("ball.ron", SPHERE);
    let err = fails(&dir, &["ray", &model, "--origin", "0,0,0", "--dir", "0,0,0"], "");
    says(&err, &["--dir"]);
    let err = fails(&dir, &["ray", &model, "--origin", "0,a,0", "--dir", "0,0,1"], "");
    says(&err, &["--origin", "0,a,0"]);
    for origin in ["1,2", "1,2,3,4", "1,2,inf", ""] {
        let err = fails(&dir, &["ray", &model, &format!("--origin={origin}"), "--dir", "0,0,1"], "");
        says(&err, &["--origin"]);
    }
    let err = fails(&dir, &["ray", &model, "--origin", "0,0,0", "--dir", "1,NaN,0"], "");
    says(&err, &["--dir"]);
    let (stdout, err) =
        fails_with(&dir, 1, &["ray", &model, "--rays", "-", "--json"], "-5 2 3 1 0 0\n0 0 0 0 0 0\n");
    assert_eq!(json_lines(&stdout).len(), 1, "the first ray is answered: {stdout}");
    says(&err, &["<stdin>:2:", "direction"]);
    let err = fails(&dir, &["ray", &model, "--rays", "-"], "0 0 0 1 0\n");
    says(&err, &["<stdin>:1:", "6 numbers"]);
    let err = fails(&dir, &["ray", &model], "");
    says(&err, &["--origin", "--rays"]);
}

#[test]
fn rel_tol_out_of_range() {
    let dir = Dir::new("err-reltol");
    let model = dir.write("ball.ron", SPHERE);
    for bad in ["0", "1", "2", "-1", "NaN"] {
        let err = fails(&dir, &["volume", &model, &format!("--rel-tol={bad}")], "");
        says(&err, &["--rel-tol"]);
    }
}

/// `volume --rel-model` builds with a chosen model tolerance: a coarse one
/// still answers the sphere, and one out of range is refused.
#[test]
fn rel_model_chooses_the_model_tolerance() {
    let dir = Dir::new("rel-model");
    let model = dir.write("ball.ron", SPHERE);
    let out = ok(&dir, &["volume", &model, "--rel-model", "1e-6", "--json"], "");
    let v: Value = serde_json::from_str(out.trim()).expect("one JSON object");
    let exact = 4.0 / 3.0 * PI * 8.0;
    assert!((v["volume"].as_f64().expect("a volume") - exact).abs() < 1e-3 * exact, "{out}");
    for bad in ["0", "0.5", "-1e-9", "NaN"] {
        let err = fails(&dir, &["volume", &model, &format!("--rel-model={bad}")], "");
        says(&err, &["--rel-model", "1e-2"]);
    }
}

#[test]
fn bad_command_lines_exit_2() {
    let dir = Dir::new("err-usage");
    let model = dir.write("ball.ron", SPHERE);
    let (_, err) = fails_with(&dir, 2, &["classify", &model], "");
    says(&err, &["--points"]);
    let (_, err) = fails_with(&dir, 2, &["frobnicate"], "");
    says(&err, &["frobnicate"]);
    let (_, err) = fails_with(&dir, 2, &["volume", &model, "--rel-tol", "abc"], "");
    says(&err, &["abc"]);
}

/// Models beyond what f64 can answer for are refused with a message, not a
/// panic or a run that never ends: coordinates past 1e100, sizes below
/// 1e-100, and primitives thinner than the model tolerance (regularization
/// would remove them). A `--rel-tol` below 1e-12 is refused too.
#[test]
fn out_of_range_scales_and_tolerances() {
    let dir = Dir::new("err-scale");
    let huge = dir.write("huge.ron", "Sphere(r: 1e300)\n");
    says(&fails(&dir, &["volume", &huge], ""), &["huge.ron", "coordinate", "1e100"]);
    let tiny = dir.write("tiny.ron", "Sphere(r: 1e-300)\n");
    says(&fails(&dir, &["check", &tiny], ""), &["tiny.ron", "across", "1e-100"]);
    let flat = dir.write("flat.scad", "union() {\n  sphere(1);\n  cube([1, 1e-12, 1]);\n}\n");
    says(&fails(&dir, &["check", &flat], ""), &["flat.scad:3:3:", "box", "thick", "tolerance"]);
    let ok_model = dir.write("ball.ron", "Sphere(r: 1)\n");
    says(&fails(&dir, &["volume", &ok_model, "--rel-tol", "1e-15"], ""), &["--rel-tol", "1e-12"]);
}

/// `bench compare --quick`: every scene gives a row of the render table,
/// with POV-Ray a row of the side-by-side and one-core tables, the sphere unions a row of
/// time per ray, bench1 and the small unions a row of the mesh table;
/// without POV-Ray or the Python libraries those parts say they were
/// skipped, and the rest still runs. Nothing is left in the working
/// directory.
#[test]
fn bench_compare_quick_renders_every_scene() {
    let dir = Dir::new("compare");
    let has =
        |args: &[&str]| Command::new(args[0]).args(&args[1..]).output().is_ok_and(|o| o.status.success());
    let has_pov = has(&["povray", "--version"]);
    let has_mesh = has(&["python3", "-c", "import manifold3d, embreex, numpy"]);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let pins = has(&["taskset", "-c", &(cores - 1).to_string(), "true"]);
    let out = ok(&dir, &["bench", "compare", "--quick"], "");
    says(
        &out,
        &[
            "raycsg bench compare --quick",
            "160x120, 1 sample per pixel, no antialiasing; threads 1; 1 round(s)",
            "scene             prims  thr  runs  raycsg s  POV s  POV/raycsg  raycsg trace s  POV trace s",
            "render time per camera ray",
            "raycsg, spheres-1000 against spheres-100, per camera ray: ",
            "raycsg, spheres-1000 against spheres-100, per camera ray, the two alternated round by round \
             (median of the rounds' ratios): ",
            "targets:",
            "whole run: ",
        ],
    );
    let row = |name: &str, rows: usize| {
        let n = out.lines().filter(|l| l.starts_with(&format!("{name} "))).count();
        assert_eq!(n, rows, "{name}: {rows} rows expected in\n{out}");
    };
    // The render table, with POV-Ray the side-by-side table and (where
    // processes can be pinned) the one-core table, and the table of time
    // per ray; the mesh table for bench1 and up to 100 spheres.
    let (mesh, pov) = (usize::from(has_mesh), usize::from(has_pov));
    let pin = usize::from(has_pov && pins);
    row("bench1", 1 + pov + pin + mesh);
    row("spheres-10", 2 + pov + pin + mesh);
    row("spheres-100", 2 + pov + pin + mesh);
    row("spheres-1000", 2 + pov + pin);
    row("glass-and-mirror", 1 + pov + pin);
    if has_pov {
        assert!(!out.contains("skipped: POV-Ray"), "{out}");
        says(
            &out,
            &[
                "side by side at 1 thread: both renderers at once, each back to back for 2 s",
                "scene             raycsg runs  raycsg trace s  POV runs  POV trace s  POV/raycsg",
                "bench1 at 1 thread(s), POV-Ray trace / raycsg trace >= 3: ",
                "bench1 at 1 thread, side by side, POV-Ray trace / raycsg trace >= 3: ",
            ],
        );
        // Pinning needs taskset (util-linux) and a system that allows it;
        // without them the run says so and goes on.
        if pins {
            let core = cores - 1;
            let pinned = format!(
                "one core each at 1 thread: both renderers pinned to core {core} (taskset -c {core}), \
                 alternated for 1 round(s)"
            );
            says(
                &out,
                &[
                    pinned.as_str(),
                    "scene             runs  raycsg trace s  POV trace s  POV/raycsg  raycsg pinned/free  POV \
                     pinned/free",
                    "bench1 at 1 thread, one core each, POV-Ray trace / raycsg trace >= 3: ",
                ],
            );
        } else {
            says(&out, &["skipped: one core each, every scene: "]);
        }
    } else {
        says(&out, &["skipped: POV-Ray, every scene: povray does not run", "apt-get install povray"]);
        eprintln!(
            "bench_compare_quick_renders_every_scene: POV-Ray is not installed; checked the skipped line"
        );
    }
    if has_mesh {
        says(
            &out,
            &[
                "the mesh approach: manifold3d",
                "Embree Mray/s",
                "volume error",
                "raycsg/Embree",
                "first-hit/Embree",
            ],
        );
        says(
            &out,
            &[
                "bench1 primary rays, raycsg / Embree mesh casting (1 thread) >= 0.5: ",
                " for the first crossing, ",
            ],
        );
        says(&out, &["spheres-1000: skipped the mesh approach: more than --mesh-max 100 spheres"]);
    } else {
        says(&out, &["skipped: the mesh approach (manifold3d + Embree): python3"]);
    }
    let left: Vec<_> = std::fs::read_dir(&dir.0).expect("the test directory").collect();
    assert!(left.is_empty(), "bench compare left files in its working directory: {left:?}");

    // Bad input: a clear message and exit 2, never a panic.
    let (_, stderr) = fails_with(&dir, 2, &["bench", "compare", "--scene", "spheres-0"], "");
    says(&stderr, &["unknown scene 'spheres-0'", "bench1, glass-and-mirror or spheres-N"]);
    fails_with(&dir, 2, &["bench", "compare", "--threads", "0"], "");
    fails_with(&dir, 2, &["bench", "compare", "--threads", "1,x"], "");
    let (_, stderr) = fails_with(&dir, 2, &["bench", "compare", "--pov-cap", "0"], "");
    says(&stderr, &["expected seconds above 0"]);
    let (_, stderr) = fails_with(&dir, 2, &["bench", "compare", "--side-by-side=-1"], "");
    says(&stderr, &["expected seconds from 0 to 1e6, found '-1'"]);
    let (_, stderr) = fails_with(&dir, 2, &["bench", "compare", "--one-core", "1001"], "");
    says(&stderr, &["--one-core", "1001"]);
}
