//! `raycsg render` and `raycsg preview`, run as a user runs them: the
//! images they write (colour, 16-bit depth, normals) decoded and checked
//! against the scene's geometry, the ray counts of `--stats --json`
//! against a count made by hand, every class of bad scene (which must fail
//! at the offending token and say what was expected), outputs that a
//! failed render must leave alone, and the `--watch` loop.

#[path = "common/render.rs"]
mod render_common;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant, SystemTime};

use glam::DVec3;
use serde_json::Value;

use render_common::{Dir, fails_with, ok, read_rgb8, says};

// ---------------------------------------------------------------------------
// Running the binary
// ---------------------------------------------------------------------------

fn dir(test: &str) -> Dir {
    Dir::new("render-cli", test)
}

/// The `LINE:COL` an error message gives after `error: FILE:`.
#[track_caller]
fn reported(stderr: &str, file: &str) -> (u32, u32) {
    let prefix = format!("error: {file}:");
    let rest =
        stderr.strip_prefix(&prefix).unwrap_or_else(|| panic!("expected {prefix:?} to open {stderr:?}"));
    let mut parts = rest.splitn(3, ':');
    let mut number = |what: &str| -> u32 {
        let s = parts.next().unwrap_or("");
        s.parse().unwrap_or_else(|_| panic!("no {what} after {prefix:?} in {stderr:?}"))
    };
    (number("line"), number("column"))
}

/// The line of the only occurrence of `token` in `text`, and the columns
/// of its first and last characters (1-based).
#[track_caller]
fn token_at(text: &str, token: &str) -> (u32, u32, u32) {
    assert_eq!(text.matches(token).count(), 1, "{token:?} must occur once in the test scene");
    let at = text.find(token).expect("the token");
    let line = text[..at].matches('\n').count() as u32 + 1;
    let col = text[..at].rsplit('\n').next().expect("a line").chars().count() as u32 + 1;
    (line, col, col + token.chars().count() as u32 - 1)
}

/// Renders the scene `text` (written as `file`), which must fail with exit
/// code 1 at `token` (its line, and a column on it) and say `message`.
#[track_caller]
fn fails_at_token(dir: &Dir, file: &str, text: &str, token: &str, message: &[&str]) -> String {
    dir.write(file, text);
    let stderr = fails_with(dir, 1, &["render", file, "-o", "out.png", "--width", "8", "--height", "6"]);
    let (line, col) = reported(&stderr, file);
    let (want_line, first, last) = token_at(text, token);
    assert!(
        line == want_line && (first..=last).contains(&col),
        "{file}: reported at {line}:{col}, but {token:?} is at line {want_line}, columns {first} to {last}: {stderr}"
    );
    says(&stderr, message);
    assert!(!dir.path("out.png").exists(), "{file}: an image was written");
    stderr
}

/// The number after `"key":` in JSON text, read with Rust's correctly
/// rounded parser (`serde_json`'s default one may be an ulp off).
#[track_caller]
fn raw_number(json: &str, key: &str) -> f64 {
    let pattern = format!("\"{key}\":");
    assert_eq!(json.matches(&pattern).count(), 1, "{pattern} once in {json}");
    let at = json.find(&pattern).expect("the key") + pattern.len();
    let digits: String = json[at..].chars().take_while(|c| !matches!(c, ',' | '}')).collect();
    digits.trim().parse().unwrap_or_else(|_| panic!("{key}: {digits:?} is not a number"))
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("expected a number, found {v}"))
}

/// A 16-bit greyscale PNG: its size, samples and text chunks.
struct Grey16 {
    width: u32,
    height: u32,
    samples: Vec<u16>,
    text: Vec<(String, String)>,
}

#[track_caller]
fn read_grey16(path: &Path) -> Grey16 {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(BufReader::new(file)).read_info().expect("a PNG header");
    let mut buf = vec![0; reader.output_buffer_size().expect("a buffer size")];
    let info = reader.next_frame(&mut buf).expect("PNG image data");
    assert_eq!(
        (info.color_type, info.bit_depth),
        (png::ColorType::Grayscale, png::BitDepth::Sixteen),
        "{}: not 16-bit grey",
        path.display()
    );
    let samples = buf[..info.line_size * info.height as usize]
        .chunks_exact(2)
        .map(|b| u16::from_be_bytes([b[0], b[1]]))
        .collect();
    let text =
        reader.info().uncompressed_latin1_text.iter().map(|t| (t.keyword.clone(), t.text.clone())).collect();
    Grey16 { width: info.width, height: info.height, samples, text }
}

// ---------------------------------------------------------------------------
// The images
// ---------------------------------------------------------------------------

const SPHERE_SCENE: &str = "Scene(
    camera: Camera(eye: (0, -4, 1), look_at: (0, 0, 0), width: 64, height: 48),
    lights: [Point(position: (-3, -5, 6))],
    objects: [
        Box(size: (20, 20, 1), translate: (-10, -10, -2)),
        Sphere(r: 1),
    ],
)
";

#[test]
fn render_writes_a_png_of_the_requested_size() {
    let dir = dir("size");
    dir.write("s.ron", SPHERE_SCENE);
    for (args, size) in [
        (&["--width", "40", "--height", "10"][..], (40, 10)),
        // One side given: the other follows the camera's 64 × 48 aspect.
        (&["--width", "40"][..], (40, 30)),
        (&["--height", "15"][..], (20, 15)),
        // Neither: the camera's own size.
        (&[][..], (64, 48)),
    ] {
        let mut all = vec!["render", "s.ron", "-o", "out.png"];
        all.extend_from_slice(args);
        let stdout = ok(&dir, &all);
        assert_eq!(stdout, "wrote out.png\n", "{args:?}");
        let img = read_rgb8(&dir.path("out.png"));
        assert_eq!(img.dimensions(), size, "{args:?}");
        let first = img.get_pixel(0, 0);
        assert!(img.pixels().any(|p| p != first), "{args:?}: a uniform image");
    }
    // Without -o: the scene's name with .png, in the current folder.
    ok(&dir, &["render", "s.ron", "--width", "8", "--height", "6"]);
    assert_eq!(read_rgb8(&dir.path("s.png")).dimensions(), (8, 6));
}

/// The depth scene: a camera 10 above the floor z = 0 looking straight
/// down; a block 4 high covers x <= −1.5; the floor ends at x = 3.
const DEPTH_SCENE: &str = "Scene(
    camera: Camera(eye: (0, 0, 10), look_at: (0, 0, 0), up: (0, 1, 0), fov: 60, width: 9, height: 7),
    lights: [],
    objects: [
        Box(name: \"floor\", size: (103, 200, 1), translate: (-100, -100, -1)),
        Box(name: \"block\", size: (50, 200, 4), translate: (-51.5, -100, 0)),
    ],
)
";

/// The entry distance of a ray (unit `d`) into an axis-aligned box, and
/// the outward normal of the face it enters by (the slab method).
fn ray_box(o: DVec3, d: DVec3, lo: DVec3, hi: DVec3) -> Option<(f64, DVec3)> {
    let (mut t0, mut t1, mut normal) = (f64::NEG_INFINITY, f64::INFINITY, DVec3::ZERO);
    for k in 0..3 {
        if d[k] == 0.0 {
            if o[k] < lo[k] || o[k] > hi[k] {
                return None;
            }
            continue;
        }
        let (a, b) = ((lo[k] - o[k]) / d[k], (hi[k] - o[k]) / d[k]);
        let (near, far) = (a.min(b), a.max(b));
        if near > t0 {
            t0 = near;
            normal = DVec3::ZERO;
            normal[k] = -d[k].signum();
        }
        t1 = t1.min(far);
    }
    (t0 <= t1 && t0 > 0.0).then_some((t0, normal))
}

/// Pixel `(i, j)`'s first hit in the depth scene, from the pinhole model:
/// a vertical field of view of 60° across 7 rows, +x to the right and +y up.
fn depth_scene_hit(i: u32, j: u32) -> Option<(f64, DVec3)> {
    let (w, h) = (9.0, 7.0);
    let half_h = 30f64.to_radians().tan();
    let half_w = half_h * w / h;
    let x = half_w * (2.0 * (f64::from(i) + 0.5) / w - 1.0);
    let y = half_h * (1.0 - 2.0 * (f64::from(j) + 0.5) / h);
    let d = DVec3::new(x, y, -1.0).normalize();
    let eye = DVec3::new(0.0, 0.0, 10.0);
    let floor = ray_box(eye, d, DVec3::new(-100.0, -100.0, -1.0), DVec3::new(3.0, 100.0, 0.0));
    let block = ray_box(eye, d, DVec3::new(-51.5, -100.0, 0.0), DVec3::new(-1.5, 100.0, 4.0));
    [floor, block].into_iter().flatten().min_by(|a, b| a.0.total_cmp(&b.0))
}

#[test]
fn depth_and_normal_images_decode_to_the_scene_s_geometry() {
    let dir = dir("depth");
    dir.write("d.ron", DEPTH_SCENE);
    let stdout = ok(
        &dir,
        &[
            "render",
            "d.ron",
            "-o",
            "c.png",
            "--depth",
            "depth.png",
            "--normals",
            "n.png",
            "--stats",
            "--json",
        ],
    );
    let report: Value = serde_json::from_str(stdout.trim()).expect("one JSON object");
    let depth = &report["depth"];
    assert_eq!(depth["path"], "depth.png", "{report}");
    assert!(depth["near"].is_number() && depth["far"].is_number(), "{report}");
    let (near, far) = (raw_number(&stdout, "near"), raw_number(&stdout, "far"));

    let want: Vec<Option<(f64, DVec3)>> =
        (0..7).flat_map(|j| (0..9).map(move |i| depth_scene_hit(i, j))).collect();
    // The scene has all three kinds of pixel: floor, block (top and side) and nothing.
    assert!(want.iter().any(Option::is_none) && want.iter().any(|h| h.is_some_and(|h| h.1 == DVec3::X)));
    let dists = want.iter().flatten().map(|h| h.0);
    let (want_near, want_far) = (dists.clone().fold(f64::INFINITY, f64::min), dists.fold(0.0, f64::max));
    assert!((near - want_near).abs() < 1e-9 * want_near, "near {near}, expected {want_near}");
    assert!((far - want_far).abs() < 1e-9 * want_far, "far {far}, expected {want_far}");

    let img = read_grey16(&dir.path("depth.png"));
    assert_eq!((img.width, img.height), (9, 7));
    let chunk = |k: &str| -> f64 {
        let t = img.text.iter().find(|(key, _)| key == k).unwrap_or_else(|| panic!("no {k:?} text chunk"));
        t.1.parse().unwrap_or_else(|_| panic!("the {k:?} chunk {:?} is not a number", t.1))
    };
    // The chunks and the report agree exactly.
    assert_eq!((chunk("near"), chunk("far")), (near, far));
    let step = (far - near) / 65534.0;
    let normals = read_rgb8(&dir.path("n.png"));
    assert_eq!(normals.dimensions(), (9, 7));
    assert_eq!(read_rgb8(&dir.path("c.png")).dimensions(), (9, 7));
    for (k, hit) in want.iter().enumerate() {
        let (i, j) = (k as u32 % 9, k as u32 / 9);
        let (v, rgb) = (img.samples[k], normals.get_pixel(i, j).0);
        match hit {
            None => {
                assert_eq!(v, 65535, "pixel ({i}, {j}) sees nothing");
                assert_eq!(rgb, [0, 0, 0], "pixel ({i}, {j}) sees nothing");
            }
            Some((d, normal)) => {
                // Rounded to the nearest step: within half a step.
                let decoded = near + f64::from(v) * step;
                assert!(
                    (decoded - d).abs() <= 0.5 * step + 1e-12,
                    "pixel ({i}, {j}): depth {decoded}, expected {d}"
                );
                let n = DVec3::from_array(rgb.map(|c| f64::from(c) / 127.5 - 1.0));
                assert!(
                    (n - *normal).abs().max_element() <= 0.5 / 127.5 + 1e-12,
                    "pixel ({i}, {j}): normal {n} ({rgb:?}), expected {normal}"
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------
// --stats --json
// ---------------------------------------------------------------------------

/// A unit sphere seen from 3 away through a 20° field of view: its
/// silhouette (19.5° across the radius) covers the whole image, whose
/// corners are 14° off the axis. Every visible point faces a light at the eye.
fn stats_scene(light: &str) -> String {
    format!(
        "Scene(
            camera: Camera(eye: (0, 0, 3), look_at: (0, 0, 0), up: (0, 1, 0), fov: 20),
            lights: [Point(position: {light}, shadows: true)],
            objects: [Sphere(r: 1)],
        )"
    )
}

#[test]
fn stats_json_is_one_object_with_hand_counted_rays() {
    let dir = dir("stats");
    dir.write("eye.ron", stats_scene("(0, 0, 3)"));
    let args = ["render", "eye.ron", "-o", "s.png", "--width", "8", "--height", "8", "--spp", "2"];
    let stdout = ok(&dir, &[&args[..], &["--stats", "--json"]].concat());
    assert_eq!(stdout.lines().count(), 1, "one line: {stdout:?}");
    let report: Value = serde_json::from_str(&stdout).expect("one JSON object");
    for key in ["rays", "effects", "seconds", "stages", "depth"] {
        assert!(report.get(key).is_some(), "no {key:?} in {report}");
    }
    // 8 × 8 pixels × 2 samples; each hits the sphere and faces the light.
    assert_eq!(
        report["rays"],
        serde_json::json!({"camera": 128, "shadow": 128, "reflection": 0, "refraction": 0})
    );
    assert_eq!(report["effects"], serde_json::json!(["shadows"]));
    assert_eq!(report["depth"], Value::Null);
    let stages = report["stages"].as_object().expect("stages by name");
    let names: Vec<&str> = stages.keys().map(String::as_str).collect();
    for stage in ["load", "build", "trace", "write"] {
        assert!(names.contains(&stage), "no stage {stage:?} in {names:?}");
    }
    let sum: f64 = stages.values().map(num).sum();
    assert!(stages.values().all(|v| num(v) >= 0.0), "{report}");
    assert!((num(&report["seconds"]) - sum).abs() <= 1e-9 * sum.max(1.0), "{report}");

    // A light behind the sphere faces no visible point (they all have
    // z > 1/3, the light needs z < −1/10): no shadow rays, though shadows are on.
    dir.write("behind.ron", stats_scene("(0, 0, -10)"));
    let stdout = ok(
        &dir,
        &[
            "render",
            "behind.ron",
            "-o",
            "s.png",
            "--width",
            "8",
            "--height",
            "8",
            "--spp",
            "2",
            "--stats",
            "--json",
        ],
    );
    let report: Value = serde_json::from_str(&stdout).expect("one JSON object");
    assert_eq!(report["rays"]["camera"], 128);
    assert_eq!(report["rays"]["shadow"], 0);
    assert_eq!(report["effects"], serde_json::json!(["shadows"]));

    // Without --json: the same counts as text.
    let stdout = ok(&dir, &[&args[..], &["--stats"]].concat());
    says(
        &stdout,
        &["wrote s.png", "rays: camera 128, shadow 128, reflection 0, refraction 0", "effects: shadows"],
    );
}

// ---------------------------------------------------------------------------
// Bad input
// ---------------------------------------------------------------------------

#[test]
fn an_unknown_material_field_is_named_where_it_is() {
    let dir = dir("err-field");
    let scene = "Scene(
    materials: {
        \"red\": Material(color: (1, 0, 0), shiny: 1),
    },
    objects: [Sphere(material: \"red\")],
)
";
    fails_at_token(
        &dir,
        "field.ron",
        scene,
        "shiny",
        &["`shiny`", "expected one of", "`color`", "`fresnel`"],
    );
}

#[test]
fn an_unknown_material_name_is_reported_in_either_order() {
    let dir = dir("err-material");
    let before = "Scene(
    materials: { \"red\": Material(color: (1, 0, 0)) },
    objects: [
        Sphere(material: \"bleu\"),
    ],
)
";
    let after = "Scene(
    objects: [
        Box(size: 1),
        Sphere(material: \"bleu\", translate: (2, 0, 0)),
    ],
    materials: { \"red\": Material(color: (1, 0, 0)), \"blue\": Material(color: (0, 0, 1)) },
)
";
    fails_at_token(
        &dir,
        "before.ron",
        before,
        "\"bleu\"",
        &["unknown material `bleu`", "expected one of `red`"],
    );
    fails_at_token(
        &dir,
        "after.ron",
        after,
        "\"bleu\"",
        &["unknown material `bleu`", "expected one of `blue`, `red`"],
    );
    // A name on a boolean node, in a scene with no materials at all.
    let none = "Scene(objects: [Union(material: \"red\", children: [Sphere()])])\n";
    fails_at_token(&dir, "none.ron", none, "\"red\"", &["unknown material `red`", "defines no materials"]);
}

#[test]
fn an_unknown_texture_name_is_reported_where_it_is() {
    let dir = dir("err-texture");
    let scene = "Scene(
    textures: { \"tiles\": Checker(a: (1, 1, 1), b: (0, 0, 0)) },
    materials: { \"m\": Material(texture: \"tile\") },
    objects: [Sphere(material: \"m\")],
)
";
    fails_at_token(
        &dir,
        "tex.ron",
        scene,
        "\"tile\"",
        &["unknown texture `tile`", "expected one of `tiles`"],
    );
}

#[test]
fn a_missing_or_unreadable_texture_image_is_named() {
    let dir = dir("err-image");
    let missing = "Scene(
    textures: { \"map\": Image(file: \"missing.png\") },
    objects: [Sphere()],
)
";
    dir.write("missing.ron", missing);
    let stderr = fails_with(&dir, 1, &["render", "missing.ron", "-o", "out.png"]);
    assert_eq!(reported(&stderr, "missing.ron").0, 2, "{stderr}");
    says(&stderr, &["missing.png", "cannot open texture image"]);

    std::fs::write(dir.path("junk.png"), b"\x89PNG but not really an image").expect("write junk");
    let junk = "Scene(
    textures: { \"map\": Image(file: \"junk.png\") },
    objects: [Sphere()],
)
";
    dir.write("junk.ron", junk);
    let stderr = fails_with(&dir, 1, &["render", "junk.ron", "-o", "out.png"]);
    assert_eq!(reported(&stderr, "junk.ron").0, 2, "{stderr}");
    says(&stderr, &["junk.png", "cannot decode texture image"]);
    assert!(!dir.path("out.png").exists());
}

#[test]
fn a_missing_texture_image_is_reported_at_its_file_name() {
    let dir = dir("err-image-pos");
    let scene = "Scene(
    textures: {
        \"map\": Image(
            file: \"missing.png\",
        ),
    },
    objects: [Sphere()],
)
";
    fails_at_token(&dir, "missing.ron", scene, "\"missing.png\"", &["missing.png"]);
}

#[test]
fn out_of_range_values_are_reported_at_the_value() {
    let dir = dir("err-range");
    let cases: [(&str, &str, &[&str]); 8] = [
        ("materials: { \"m\": Material(diffuse: 1.5) }", "1.5", &["expected a number in [0, 1]", "1.5"]),
        ("materials: { \"m\": Material(ior: 0.5) }", "0.5", &["expected a number in [1, 10]", "0.5"]),
        ("materials: { \"m\": Material(phong_size: -3) }", "-3", &["greater than 0", "-3"]),
        (
            "materials: { \"m\": Material(color: (1, -0.5, 0)) }",
            "(1, -0.5, 0)",
            &["expected a colour (r, g, b) with each in [0, 1]", "-0.5"],
        ),
        ("background: (0, 0, -1)", "(0, 0, -1)", &["each in [0, 1]"]),
        ("lights: [Point(position: (0, 0, 5), color: (2, 0, 0))]", "(2, 0, 0)", &["each in [0, 1]"]),
        ("lights: [Point(position: (0, 0, 5), intensity: -1)]", "-1", &["expected a number in [0, "]),
        ("max_depth: 1000", "1000", &["`max_depth` must be at most 64", "1000"]),
    ];
    for (k, (field, token, message)) in cases.iter().enumerate() {
        let scene = format!("Scene(\n    {field},\n    objects: [Sphere()],\n)\n");
        fails_at_token(&dir, &format!("range{k}.ron"), &scene, token, message);
    }
}

#[test]
fn a_camera_with_no_field_of_view_or_no_pixels_is_refused() {
    let dir = dir("err-camera");
    for (k, (camera, message)) in [
        ("Camera(fov: 0)", "the field of view must be above 0"),
        ("Camera(hfov: 0)", "the field of view must be above 0"),
        ("Camera(width: 0)", "the image width must be 1 to 16384, found 0"),
        ("Camera(height: 0)", "the image height must be 1 to 16384, found 0"),
    ]
    .into_iter()
    .enumerate()
    {
        let file = format!("camera{k}.ron");
        dir.write(&file, format!("Scene(\n    camera: {camera},\n    objects: [Sphere()],\n)\n"));
        let stderr = fails_with(&dir, 1, &["render", &file, "-o", "out.png"]);
        assert_eq!(reported(&stderr, &file).0, 2, "{stderr}");
        says(&stderr, &[message]);
    }
}

#[test]
fn a_zero_field_of_view_is_reported_at_the_value() {
    let dir = dir("err-fov-pos");
    let scene = "Scene(
    camera: Camera(
        eye: (0, -5, 2),
        fov: 0,
    ),
    objects: [Sphere()],
)
";
    fails_at_token(&dir, "fov.ron", scene, "fov: 0", &["field of view"]);
}

#[test]
fn a_zero_image_width_is_reported_at_the_value() {
    let dir = dir("err-width-pos");
    let scene = "Scene(
    camera: Camera(
        width: 0,
        height: 48,
    ),
    objects: [Sphere()],
)
";
    fails_at_token(&dir, "width.ron", scene, "width: 0", &["the image width must be 1 to 16384, found 0"]);
}

#[test]
fn zero_samples_or_pixels_on_the_command_line_are_usage_errors() {
    let dir = dir("err-usage");
    dir.write("s.ron", "Sphere()\n");
    for args in [
        &["render", "s.ron", "--spp", "0"][..],
        &["render", "s.ron", "--width", "0"],
        &["render", "s.ron", "--height", "0"],
        &["render", "s.ron", "--threads", "0"],
        &["render", "s.ron", "--json"],
        &["preview", "s.ron", "--width", "0"],
    ] {
        let stderr = fails_with(&dir, 2, args);
        says(&stderr, &[args[2]]);
    }
    assert_eq!(dir.entries(), ["s.ron"], "a usage error wrote a file");
}

#[test]
fn a_failed_render_leaves_the_output_folder_as_it_was() {
    let dir = dir("untouched");
    dir.write("good.ron", "Sphere()\n");
    dir.write("bad.ron", "Sphere(r: -1)\n");
    let old = b"the previous image, to be kept".to_vec();
    std::fs::write(dir.path("out.png"), &old).expect("write the old output");
    std::fs::create_dir(dir.path("sub")).expect("make a folder");
    std::fs::write(dir.path("sub/keep"), b"x").expect("fill it");
    let before = dir.entries();
    let small = ["--width", "8", "--height", "6"];

    // A scene error: nothing is written.
    let stderr = fails_with(&dir, 1, &[&["render", "bad.ron", "-o", "out.png"][..], &small].concat());
    says(&stderr, &["bad.ron:1:"]);
    // An output in a folder that does not exist.
    let stderr =
        fails_with(&dir, 1, &[&["render", "good.ron", "-o", "nowhere/out.png"][..], &small].concat());
    says(&stderr, &["nowhere/out.png"]);
    // An output that is a folder: the image is written beside it, then cannot replace it.
    let stderr = fails_with(&dir, 1, &[&["render", "good.ron", "-o", "sub"][..], &small].concat());
    says(&stderr, &["sub"]);

    assert_eq!(std::fs::read(dir.path("out.png")).expect("the old output"), old);
    assert_eq!(std::fs::read(dir.path("sub/keep")).expect("the folder's file"), b"x");
    assert_eq!(dir.entries(), before, "a temporary file was left behind");
}

#[test]
fn a_failed_depth_or_normals_write_leaves_the_colour_image_untouched() {
    let dir = dir("untouched-depth");
    dir.write("good.ron", "Sphere()\n");
    let old = b"the previous image, to be kept".to_vec();
    std::fs::write(dir.path("out.png"), &old).expect("write the old output");
    for extra in ["--depth", "--normals"] {
        let args =
            ["render", "good.ron", "-o", "out.png", "--width", "8", "--height", "6", extra, "nowhere/x.png"];
        let stderr = fails_with(&dir, 1, &args);
        says(&stderr, &["nowhere/x.png"]);
        let now = std::fs::read(dir.path("out.png")).expect("the output");
        assert!(
            now == old,
            "{extra}: out.png was replaced by {} bytes starting {:?}",
            now.len(),
            &now[..8.min(now.len())]
        );
    }
    assert_eq!(dir.entries(), ["good.ron", "out.png"], "a temporary file was left behind");
}

// ---------------------------------------------------------------------------
// preview, and preview --watch
// ---------------------------------------------------------------------------

#[test]
fn preview_writes_an_image() {
    let dir = dir("preview");
    dir.write("m.ron", "Difference(children: [Box(size: 2, center: true), Sphere(r: 1.3)])\n");
    let stdout = ok(&dir, &["preview", "m.ron", "-o", "p.png", "--width", "32", "--height", "24"]);
    assert!(stdout.starts_with("wrote p.png (32x24, "), "{stdout:?}");
    let img = read_rgb8(&dir.path("p.png"));
    assert_eq!(img.dimensions(), (32, 24));
    let first = img.get_pixel(0, 0);
    assert!(img.pixels().any(|p| p != first), "a uniform preview");
}

/// A child process killed (and reaped) when the test ends, however it ends.
struct Running(std::process::Child);

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Lines from the child's stdout (`true`) or stderr (`false`).
type Lines = mpsc::Receiver<(bool, String)>;

/// Waits up to `timeout` for a line from stdout (`out`) or stderr that
/// starts with `prefix`; returns the lines seen meanwhile on failure.
fn wait_for(lines: &Lines, out: bool, prefix: &str, timeout: Duration) -> Result<String, Vec<String>> {
    let deadline = Instant::now() + timeout;
    let mut seen = Vec::new();
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match lines.recv_timeout(left) {
            Ok((from_out, line)) if from_out == out && line.starts_with(prefix) => return Ok(line),
            Ok((_, line)) => seen.push(line),
            Err(_) => return Err(seen),
        }
    }
}

/// Replaces `path` by `text` stamped `at`, in one step (written beside it,
/// then renamed over it), so that the watcher sees exactly one change even
/// on file systems with coarse timestamps.
fn replace(path: &Path, text: &str, at: SystemTime) {
    let new = path.with_extension("new");
    std::fs::write(&new, text).expect("write the new model");
    std::fs::File::options().write(true).open(&new).and_then(|f| f.set_modified(at)).expect("stamp it");
    std::fs::rename(&new, path).expect("replace the model");
}

#[test]
fn preview_watch_renders_again_after_each_change() {
    let dir = dir("watch");
    let model = dir.path("m.ron");
    dir.write("m.ron", "Sphere(r: 1)\n");
    // Killed when the test ends, however it ends (before `dir` is removed).
    let mut running = Running(
        Command::new(env!("CARGO_BIN_EXE_raycsg"))
            .args(["preview", "m.ron", "-o", "w.png", "--width", "16", "--height", "12", "--watch"])
            .current_dir(&dir.0)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start raycsg preview --watch"),
    );
    let (tx, lines) = mpsc::channel();
    for (out, stream) in [
        (true, Box::new(running.0.stdout.take().expect("piped stdout")) as Box<dyn std::io::Read + Send>),
        (false, Box::new(running.0.stderr.take().expect("piped stderr"))),
    ] {
        let tx = tx.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(stream).lines().map_while(Result::ok) {
                let _ = tx.send((out, line));
            }
        });
    }
    let wait = Duration::from_secs(20);
    let first = wait_for(&lines, true, "wrote w.png (16x12", wait)
        .unwrap_or_else(|seen| panic!("no first render; the child printed {seen:?}"));
    let sphere = std::fs::read(dir.path("w.png")).expect("the first image");
    let start = SystemTime::now();

    replace(&model, "Box(size: (2, 1, 0.5), center: true)\n", start + Duration::from_secs(10));
    let second = wait_for(&lines, true, "wrote w.png (16x12", wait);
    assert!(second.is_ok(), "no render after the change (after {first:?}): {second:?}");
    let cube = std::fs::read(dir.path("w.png")).expect("the second image");
    assert_ne!(sphere, cube, "the image did not change with the model");

    // A bad edit is reported, and the watch goes on.
    replace(&model, "Box(size: (2, 1, 0.5), centre: true)\n", start + Duration::from_secs(20));
    let error = wait_for(&lines, false, "error: m.ron:1:", wait);
    assert!(error.as_ref().is_ok_and(|e| e.contains("centre")), "no error for the bad edit: {error:?}");
    replace(&model, "Sphere(r: 1)\n", start + Duration::from_secs(30));
    let third = wait_for(&lines, true, "wrote w.png (16x12", wait);
    assert!(third.is_ok(), "no render after the fix: {third:?}");
    assert_eq!(std::fs::read(dir.path("w.png")).expect("the third image"), sphere, "the sphere again");
}

// ---------------------------------------------------------------------------
// OpenSCAD colours
// ---------------------------------------------------------------------------

#[test]
fn openscad_colours_show_in_the_render_and_the_preview() {
    let dir = dir("scad");
    dir.write("red.scad", "$fn = 32;\ncolor([1, 0, 0]) cube(2, center = true);\n");
    ok(&dir, &["render", "red.scad", "-o", "red.png", "--width", "48", "--height", "36"]);
    // The default camera looks at the middle of the cube.
    let [r, g, b] = read_rgb8(&dir.path("red.png")).get_pixel(24, 18).0;
    assert!(u16::from(r) > 2 * u16::from(g.max(b)) && r > 100, "not red: ({r}, {g}, {b})");

    dir.write("blue.scad", "color(\"blue\") sphere(r = 1);\n");
    ok(&dir, &["preview", "blue.scad", "-o", "blue.png", "--width", "48", "--height", "36"]);
    // Headlight shading scales the colour: pure blue stays pure blue.
    let [r, g, b] = read_rgb8(&dir.path("blue.png")).get_pixel(24, 18).0;
    assert!(r == 0 && g == 0 && b > 100, "not blue: ({r}, {g}, {b})");
}
