//! The exporters: OpenSCAD text reads back as the same solid, and POV-Ray
//! renders the exported scene as raycsg does.

use std::path::{Path, PathBuf};
use std::process::Command;

use glam::{DAffine3, DVec3};
use raycsg::csg::Solid;
use raycsg::error::SourcePos;
use raycsg::export::{pov::to_pov, scad::to_scad};
use raycsg::load::{Format, load_model, load_scene, parse_model};
use raycsg::model::{BoolOp, Model, ModelNode, NodeKind, Primitive};
use raycsg::ray::Ray;
use raycsg::rng::Rng;

/// Compares the span lists of `a` and `b` on `n` rays aimed at random
/// points of `a`'s bounds from outside them: the same number of segments,
/// with ends within 1e-9 of the bounds' diagonal.
fn assert_same_spans(name: &str, a: &Solid, b: &Solid, n: usize) {
    let bounds = a.bounds();
    if bounds.is_empty() {
        assert!(b.bounds().is_empty(), "{name}: the export of an empty solid is not empty");
        return;
    }
    let (centre, diag) = (bounds.center(), bounds.diagonal());
    let limit = 1e-9 * diag;
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    for k in 0..n {
        let dir = rng.in_box(DVec3::splat(-1.0), DVec3::ONE).normalize_or(DVec3::Z);
        let origin = centre + dir * diag;
        let target = rng.in_box(bounds.min, bounds.max);
        let ray = Ray::new(origin, target - origin);
        let (sa, sb) = (a.segments(&ray), b.segments(&ray));
        let ends = |s: &[raycsg::query::Segment]| s.iter().map(|g| (g.t_in(), g.t_out())).collect::<Vec<_>>();
        assert_eq!(sa.len(), sb.len(), "{name}: ray {k} {ray:?}: {:?} vs {:?}", ends(&sa), ends(&sb));
        for (x, y) in sa.iter().zip(&sb) {
            let d = (x.t_in() - y.t_in()).abs().max((x.t_out() - y.t_out()).abs());
            assert!(d <= limit, "{name}: ray {k}: {:?} vs {:?} (apart by {d:e})", ends(&sa), ends(&sb));
        }
    }
}

fn scene_files() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("csg-scenes");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("csg-scenes/")
        .map(|e| e.expect("directory entry").path())
        .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("ron" | "scad" | "csg")))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "expected the example scenes in {}", dir.display());
    files
}

#[test]
fn every_example_round_trips_through_openscad() {
    for path in scene_files() {
        let name = path.display().to_string();
        let model = load_model(&path).unwrap_or_else(|e| panic!("{e}"));
        let original = Solid::build(&model).unwrap_or_else(|e| panic!("{e}"));
        let text = to_scad(&model);
        let back = parse_model("export.scad", &text, Format::Scad)
            .unwrap_or_else(|e| panic!("{name}: the export does not read back: {e}\n{text}"));
        let exported = Solid::build(&back).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(original.primitive_count(), exported.primitive_count(), "{name}");
        assert_same_spans(&name, &original, &exported, 200);
    }
}

#[test]
fn colours_and_numbers_survive_exactly() {
    let text = "color([0.1, 0.2, 0.3, 0.4]) multmatrix([[1, 1e-05, 0, 1e-300], [0, 1, 0, 0.1], [0, 0, 1, 1e20], [0, 0, 0, 1]]) cylinder(h = 0.3, r1 = 0.7, r2 = 0, center = true);";
    let model = parse_model("c.scad", text, Format::Scad).unwrap();
    let back = parse_model("back.scad", &to_scad(&model), Format::Scad).unwrap();
    let pick = |m: &Model, f: &dyn Fn(&ModelNode) -> bool| m.nodes.iter().find(|n| f(n)).cloned().unwrap();
    let colour = |n: &ModelNode| n.color.is_some();
    let moved = |n: &ModelNode| n.parent_from_local != DAffine3::IDENTITY;
    let cone = |n: &ModelNode| matches!(n.kind, NodeKind::Primitive(_));
    assert_eq!(pick(&model, &colour).color, pick(&back, &colour).color);
    assert_eq!(pick(&model, &moved).parent_from_local, pick(&back, &moved).parent_from_local);
    // The cone's centring moves into a translate, exactly.
    let (NodeKind::Primitive(Primitive::Cone { z0, z1, .. }), Some(t)) =
        (pick(&model, &cone).kind, back.nodes.iter().filter(|n| moved(n)).nth(1))
    else {
        panic!("expected a cone and its translate")
    };
    assert_eq!(t.parent_from_local.translation.z, z0);
    assert_eq!(z1, 0.15);
}

/// A sphere inside `depth` nested unions, each moving it by 1e-5 along x.
fn deep_model(depth: usize) -> Model {
    let mut m = Model::new("deep");
    let mut child =
        m.push(ModelNode::new(NodeKind::Primitive(Primitive::sphere(1.0).unwrap()), SourcePos::default()));
    for _ in 0..depth {
        let mut n = ModelNode::new(NodeKind::Bool(BoolOp::Union), SourcePos::default());
        n.parent_from_local = DAffine3::from_translation(DVec3::new(1e-5, 0.0, 0.0));
        n.children.push(child);
        child = m.push(n);
    }
    m.root = Some(child);
    m
}

#[test]
fn a_model_100_000_levels_deep_round_trips() {
    let model = deep_model(100_000);
    let text = to_scad(&model);
    assert!(text.contains("1e-5"), "exponents are written in the reader's form");
    let back = parse_model("deep.scad", &text, Format::Scad).unwrap();
    // Each moved union reads back as a multmatrix around a union, under the reader's root.
    assert_eq!(back.nodes.len(), 2 * 100_000 + 2);
    let (a, b) = (Solid::build(&model).unwrap(), Solid::build(&back).unwrap());
    assert_same_spans("deep", &a, &b, 20);
}

fn bench1_ron() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("csg-scenes/bench1.ron")
}

#[test]
fn bench1_exports_to_pov_ray() {
    let pov = to_pov(&load_scene(&bench1_ron()).unwrap()).unwrap();
    for want in [
        "#version 3.7;",
        "global_settings { assumed_gamma 1.0 max_trace_level 5",
        "location <0.3, -10.0, 7.0>",
        "sky <0.0, 0.0, 1.0>",
        "right -x*image_width/image_height",
        "angle 57.0",
        "look_at <0.1, 1.0, 0.4>",
        "light_source { <-6.0, -9.0, 14.0> color rgb <1.0, 1.0, 1.0> }",
        "background { color rgb <0.0, 0.0, 0.0> }",
        "checker color rgb <0.8, 0.8, 0.8> color rgb <0.35, 0.35, 0.4>",
        "// logo\n",
        "// plate\n",
        "// cones\n",
        "// ring\n",
        "pigment { color rgb <0.85, 0.2, 0.2> } finish { ambient 0.1 diffuse 0.7 phong 0.5 phong_size 40.0",
        // The logo's rotation of 30° about z: the images of x and y, then the lift.
        "matrix <0.8660254037844386, 0.5, 0.0, -0.5, 0.8660254037844386, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0>",
    ] {
        assert!(pov.contains(want), "missing `{want}` in\n{pov}");
    }
    let count = |s: &str| pov.matches(s).count();
    assert_eq!(count("difference {"), 2, "{pov}");
    assert_eq!(count("intersection {"), 1, "{pov}");
    assert_eq!(count("cone {"), 4, "{pov}");
    assert_eq!(count("sphere {"), 21, "{pov}");
    assert_eq!(count("cylinder {"), 8, "{pov}");
    assert_eq!(count("box {"), 3, "{pov}");
}

fn tmp(name: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("export-{}-{name}", std::process::id()))
}

fn rgb(path: &Path) -> image::RgbImage {
    image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_rgb8()
}

#[test]
fn pov_ray_renders_the_export_like_raycsg() {
    assert_pov_ray_agrees(&bench1_ron(), "bench1");
}

/// The torus gallery scene: POV-Ray's `torus`, turned from its y axis to
/// z, covers the same pixels and shades them alike.
#[test]
fn pov_ray_renders_the_exported_tori_like_raycsg() {
    assert_pov_ray_agrees(&torus_ron(), "torus");
}

fn torus_ron() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("csg-scenes/torus.ron")
}

/// Renders `scene` at 64×48 with POV-Ray (from the export) and with raycsg,
/// and compares the images: coverage pixel by pixel, and the mean colour
/// difference. Skipped when POV-Ray is not installed.
fn assert_pov_ray_agrees(scene: &Path, name: &str) {
    let has_povray = Command::new("which").arg("povray").output().is_ok_and(|o| o.status.success());
    if !has_povray {
        println!("skipped: povray not installed (apt-get install povray)");
        return;
    }
    let (w, h) = (64, 48);
    let (pov, pov_png, ours_png) =
        (tmp(&format!("{name}.pov")), tmp(&format!("{name}-pov.png")), tmp(&format!("{name}-raycsg.png")));
    std::fs::write(&pov, to_pov(&load_scene(scene).unwrap()).unwrap()).unwrap();
    let run = Command::new("povray")
        .arg(format!("+I{}", pov.display()))
        .arg(format!("+O{}", pov_png.display()))
        .args([&format!("+W{w}"), &format!("+H{h}"), "-D", "-A", "+WT1"])
        .output()
        .unwrap();
    assert!(run.status.success(), "povray failed:\n{}", String::from_utf8_lossy(&run.stderr));
    let ours = Command::new(env!("CARGO_BIN_EXE_raycsg"))
        .arg("render")
        .arg(scene)
        .arg("-o")
        .arg(&ours_png)
        .args(["--width", &w.to_string(), "--height", &h.to_string()])
        .output()
        .unwrap();
    assert!(ours.status.success(), "{}", String::from_utf8_lossy(&ours.stderr));
    let (a, b) = (rgb(&pov_png), rgb(&ours_png));
    assert_eq!(a.dimensions(), b.dimensions());
    // Background (black) or object, pixel by pixel; and the mean difference
    // (which alone speaks for a scene with a coloured sky, like the tori's).
    let is_background = |p: &image::Rgb<u8>| p.0.iter().all(|&c| c <= 2);
    let pixels = (w * h) as f64;
    let agree = a.pixels().zip(b.pixels()).filter(|(p, q)| is_background(p) == is_background(q)).count();
    let diff: u64 = a
        .pixels()
        .zip(b.pixels())
        .flat_map(|(p, q)| (0..3).map(move |c| u64::from(p.0[c].abs_diff(q.0[c]))))
        .sum();
    let max =
        a.pixels().zip(b.pixels()).flat_map(|(p, q)| (0..3).map(move |c| p.0[c].abs_diff(q.0[c]))).max();
    let agreement = agree as f64 / pixels;
    let mad = diff as f64 / (3.0 * pixels);
    println!(
        "{name}: POV-Ray vs raycsg at {w}x{h}: coverage agrees on {:.2}% of pixels, mean |sRGB difference| {mad:.3}/255, largest {}/255",
        100.0 * agreement,
        max.unwrap_or(0)
    );
    assert!(agreement >= 0.97, "{name}: coverage agrees on only {:.2}% of pixels", 100.0 * agreement);
    // On bench1 POV-Ray 3.7.0 and raycsg agree to the last bit (measured:
    // 0/255); the margin leaves room for other POV-Ray builds' rounding.
    assert!(mad < 4.0, "{name}: mean sRGB difference {mad:.2}/255");
    for p in [pov, pov_png, ours_png] {
        let _ = std::fs::remove_file(p);
    }
}

#[test]
fn the_export_commands_run() {
    let bin = env!("CARGO_BIN_EXE_raycsg");
    let scad = Command::new(bin).arg("export-scad").arg(bench1_ron()).output().unwrap();
    assert!(scad.status.success(), "{}", String::from_utf8_lossy(&scad.stderr));
    let text = String::from_utf8(scad.stdout).unwrap();
    assert!(text.contains("$fn = 128;") && text.contains("difference() {"), "{text}");

    let out = tmp("cli.pov");
    let pov = Command::new(bin).arg("export-pov").arg(bench1_ron()).arg("-o").arg(&out).output().unwrap();
    assert!(pov.status.success(), "{}", String::from_utf8_lossy(&pov.stderr));
    let written = std::fs::read_to_string(&out).unwrap();
    assert!(written.starts_with("// ") && written.contains("#version 3.7;"), "{written}");
    let _ = std::fs::remove_file(&out);

    for cmd in ["export-scad", "export-pov"] {
        let missing = Command::new(bin).args([cmd, "no-such-model.scad"]).output().unwrap();
        assert_eq!(missing.status.code(), Some(1), "{cmd}");
        let err = String::from_utf8_lossy(&missing.stderr);
        assert!(err.contains("no-such-model.scad"), "{cmd}: {err}");
    }
}

/// A model of tori under every kind of placement exports as the
/// `rotate_extrude` idiom and reads back as the same tori and the same solid.
#[test]
fn tori_round_trip_through_openscad() {
    let text = "Difference(children: [
        Union(children: [
            Torus(major: 2, minor: 0.5),
            Torus(major: 1.25, minor: 0.3, rotate: (90, 0, 0), translate: (2, 0, 0)),
            Torus(major: 1, minor: 0.1, scale: (1, 2, 0.5), rotate: (10, 20, 30), translate: (0, 0, 1)),
        ]),
        Box(size: (1, 1, 3), center: true, translate: (2, 0, 0)),
    ])";
    let model = parse_model("tori.ron", text, Format::Ron).unwrap();
    let scad = to_scad(&model);
    for want in [
        "rotate_extrude($fn = 128) translate([2.0, 0]) circle(r = 0.5, $fn = 128);",
        "rotate_extrude($fn = 128) translate([1.25, 0]) circle(r = 0.3, $fn = 128);",
        "rotate_extrude($fn = 128) translate([1.0, 0]) circle(r = 0.1, $fn = 128);",
    ] {
        assert!(scad.contains(want), "missing `{want}` in\n{scad}");
    }
    let back = parse_model("back.scad", &scad, Format::Scad).unwrap_or_else(|e| panic!("{e}\n{scad}"));
    let tori = |m: &Model| -> Vec<Primitive> {
        m.nodes
            .iter()
            .filter_map(|n| match &n.kind {
                NodeKind::Primitive(p @ Primitive::Torus { .. }) => Some(p.clone()),
                _ => None,
            })
            .collect()
    };
    assert_eq!(tori(&model), tori(&back));
    let (a, b) = (Solid::build(&model).unwrap(), Solid::build(&back).unwrap());
    assert_same_spans("tori", &a, &b, 400);
}

/// POV-Ray's torus lies in its x–z plane: each is written with the
/// quarter turn about x that stands its axis on z, then its placement.
#[test]
fn tori_export_to_pov_ray_turned_onto_z() {
    let pov = to_pov(&load_scene(&torus_ron()).unwrap()).unwrap();
    // The cut ring, the wheel's rim, four links and the doughnut.
    assert_eq!(pov.matches("torus {").count(), 7, "{pov}");
    // The second link, turned 90° about x (y to z, z to −y) and moved 0.85
    // along x, after the quarter turn.
    let link = "torus { 0.6, 0.15 rotate <90, 0, 0>\n    matrix <1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.85, 0.0, 0.0>";
    for want in ["torus { 1.1, 0.4 rotate <90, 0, 0>", link] {
        assert!(pov.contains(want), "missing `{want}` in\n{pov}");
    }
}
