//! Bad input and limits, through the `raycsg` command: one test per class
//! of bad input (syntax, unknown constructs, non-finite numbers, degenerate
//! sizes and transforms, unsupported OpenSCAD, broken meshes, missing files,
//! unreadable images), one per resource limit (image size, reflection
//! depth, nesting depth, file size), and one for atomic output. Each covers
//! the formats and commands that `cli.rs` and `render_cli.rs` do not.
//!
//! A located error must name the file and the line and column of the bad
//! token, found here by searching the text written, and exit with 1.

#[path = "common/render.rs"]
mod render_common;

use raycsg::load::MAX_MODEL_BYTES;
use raycsg::mesh::read::MAX_MESH_BYTES;
use render_common::{Dir, fails_with, ok, says};

/// A fresh directory for one test of this file.
fn dir(test: &str) -> Dir {
    Dir::new("bad", test)
}

#[track_caller]
fn fails(dir: &Dir, args: &[&str]) -> String {
    fails_with(dir, 1, args)
}

/// The line of the only occurrence of `token` in `text`, and the column
/// of its first character (1-based, in characters).
#[track_caller]
fn token_at(text: &str, token: &str) -> (u32, u32) {
    assert_eq!(text.matches(token).count(), 1, "{token:?} must occur once in {text:?}");
    let at = text.find(token).expect("the token");
    let line = text[..at].matches('\n').count() as u32 + 1;
    let col = text[..at].rsplit('\n').next().expect("a line").chars().count() as u32 + 1;
    (line, col)
}

/// The line and column `stderr` reports for `file`.
#[track_caller]
fn reported(stderr: &str, file: &str) -> (u32, u32) {
    let prefix = format!("{file}:");
    let at = stderr.find(&prefix).unwrap_or_else(|| panic!("no {prefix:?} in {stderr:?}"));
    let mut parts = stderr[at + prefix.len()..].splitn(3, ':');
    let mut number = |what: &str| -> u32 {
        let s = parts.next().unwrap_or("");
        s.parse().unwrap_or_else(|_| panic!("no {what} after {prefix:?} in {stderr:?}"))
    };
    (number("line"), number("column"))
}

/// Asserts that `stderr` reports `file` at the first character of `token`
/// in `text` (the OpenSCAD reader points at the start of what it refuses).
#[track_caller]
fn at_start(stderr: &str, file: &str, text: &str, token: &str) {
    let (line, col) = token_at(text, token);
    assert!(
        stderr.contains(&format!("{file}:{line}:{col}: ")),
        "expected {file}:{line}:{col}: in {stderr:?}"
    );
}

/// Asserts that `stderr` reports `file` on `token` in `text`: its line, and
/// a column from the white space before it to just after its last character
/// (the RON reader reports a syntax error where the white space before the
/// token starts, and a bad value where it has read it, which may be its end).
#[track_caller]
fn on_token(stderr: &str, file: &str, text: &str, token: &str) {
    let (line, col) = token_at(text, token);
    let before = text[..text.find(token).expect("the token")].rsplit('\n').next().expect("a line");
    let first = col - before.chars().rev().take_while(|c| c.is_whitespace()).count() as u32;
    let last = col + token.chars().count() as u32;
    let (l, c) = reported(stderr, file);
    assert!(
        l == line && (first..=last).contains(&c),
        "{file}: reported at {l}:{c}, but {token:?} is at line {line}, columns {first} to {last}: {stderr}"
    );
}

/// Writes `text` as `file`, runs `args` (with the file name after the
/// command) and checks that it fails at the start of `token`, saying `want`.
#[track_caller]
fn scad_fails_at(dir: &Dir, cmd: &[&str], file: &str, text: &str, token: &str, want: &[&str]) {
    dir.write(file, text);
    let args: Vec<&str> = [&cmd[..1], &[file], &cmd[1..]].concat();
    let stderr = fails(dir, &args);
    at_start(&stderr, file, text, token);
    says(&stderr, want);
}

/// As [`scad_fails_at`], for RON: the column is on the token.
#[track_caller]
fn ron_fails_on(dir: &Dir, cmd: &[&str], file: &str, text: &str, token: &str, want: &[&str]) {
    dir.write(file, text);
    let args: Vec<&str> = [&cmd[..1], &[file], &cmd[1..]].concat();
    let stderr = fails(dir, &args);
    on_token(&stderr, file, text, token);
    says(&stderr, want);
}

const RAY: &[&str] = &["ray", "--origin", "-5,0,0", "--dir", "1,0,0"];
const VOLUME: &[&str] = &["volume"];
const CHECK: &[&str] = &["check"];
const RENDER: &[&str] = &["render", "-o", "out.png", "--width", "8", "--height", "6"];
const PREVIEW: &[&str] = &["preview", "-o", "out.png", "--width", "8", "--height", "6"];

// ---------------------------------------------------------------------------
// Classes of bad input.

#[test]
fn openscad_syntax_errors_are_located_for_every_query() {
    let dir = dir("syntax");
    dir.write("p.txt", "0 0 0\n");
    let classify: &[&str] = &["classify", "--points", "p.txt"];
    let missing_semicolon = "union() {\n  sphere(1)\n  cube(2);\n}\n";
    scad_fails_at(&dir, classify, "semi.scad", missing_semicolon, "cube", &["`sphere`", "found `cube`"]);
    let unclosed = "union() {\n  sphere(r = 1);\n";
    let stderr = {
        dir.write("open.csg", unclosed);
        fails(&dir, &["ray", "open.csg", "--origin", "0,0,0", "--dir", "1,0,0"])
    };
    // The end of the file: the line after the last newline, column 1.
    let end_line = unclosed.matches('\n').count() + 1;
    says(&stderr, &[&format!("open.csg:{end_line}:1: "), "expected `}`", "found end of file"]);
    let stray = "difference() {\n  cube(2);\n  sphere(1) @;\n}\n";
    scad_fails_at(&dir, VOLUME, "stray.scad", stray, "@", &["unexpected character `@`"]);
    let bad_arg = "cube(size = [1, 2]);\n";
    scad_fails_at(&dir, RENDER, "arg.scad", bad_arg, "[1, 2]", &["vector of 3 numbers", "length 2"]);
    let ron = "Union(children: [\n  Sphere(r: 1) Box(),\n])\n";
    ron_fails_on(&dir, RAY, "comma.ron", ron, "Box", &["Expected comma", "found `Box`"]);
    let ron = "Sphere(\n  r: \"one\",\n)\n";
    ron_fails_on(&dir, VOLUME, "string.ron", ron, "\"one\"", &["Expected float", "found `\"one\"`"]);
    let ron = "Union(children: [\n  Sphere(r: 1),\n";
    dir.write("open.ron", ron);
    says(&fails(&dir, &["check", "open.ron"]), &["open.ron:", "found the end of the file"]);
}

#[test]
fn unknown_constructs_are_named_where_they_are() {
    let dir = dir("unknown");
    let module = "union() {\n  cube(1);\n  gear(teeth = 12);\n}\n";
    scad_fails_at(&dir, RENDER, "module.scad", module, "gear", &["`gear`", "user-defined module"]);
    let field = "Scene(\n  objects: [Sphere(r: 1)],\n  fog: 0.5,\n)\n";
    ron_fails_on(
        &dir,
        &["export-pov", "-o", "out.pov"],
        "field.ron",
        field,
        "fog",
        &["`fog`", "expected one of"],
    );
    let variant = "Difference(children: [\n  Box(size: 2),\n  Blob(r: 1),\n])\n";
    ron_fails_on(&dir, VOLUME, "variant.ron", variant, "Blob", &["`Blob`", "expected one of", "`Sphere`"]);
    assert!(!dir.path("out.pov").exists());
}

#[test]
fn non_finite_numbers_in_every_format() {
    let dir = dir("non-finite");
    let nan = "Union(children: [\n  Sphere(r: NaN),\n])\n";
    ron_fails_on(&dir, RAY, "nan.ron", nan, "NaN", &["finite", "NaN"]);
    let inf = "Box(\n  translate: (0, inf, 0),\n)\n";
    ron_fails_on(&dir, VOLUME, "inf.ron", inf, "(0, inf, 0)", &["finite", "inf"]);
    let csg = "union() {\n  translate([0, 1e999, 0]) cube(1);\n}\n";
    scad_fails_at(&dir, VOLUME, "huge.csg", csg, "1e999", &["`1e999`", "not finite"]);
    let product = "sphere(r = 1e308 * 10);\n";
    scad_fails_at(&dir, RAY, "product.scad", product, "* 10", &["`1e308 * 10` is not a finite number"]);
    // OpenSCAD has no `nan` literal: it is read as a variable, which the subset refuses.
    let word = "sphere(r = nan);\n";
    scad_fails_at(&dir, CHECK, "word.scad", word, "nan", &["variables are not supported", "`nan`"]);
    // In a mesh: both the model and the mesh file are located.
    let obj = "v 0 0 0\nv 1 0 nan\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    dir.write("nan.obj", obj);
    let scad = "union() {\n  sphere(1);\n  import(\"nan.obj\");\n}\n";
    dir.write("mesh.scad", scad);
    let stderr = fails(&dir, &["check", "mesh.scad"]);
    at_start(&stderr, "mesh.scad", scad, "\"nan.obj\"");
    at_start(&stderr, "nan.obj", obj, "nan");
    says(&stderr, &["expected a finite coordinate", "found `nan`"]);
}

#[test]
fn degenerate_sizes_and_transforms_in_both_formats() {
    let dir = dir("degenerate");
    let scad: &[(&str, &str, &[&str])] = &[
        ("sphere(r = 0);", "sphere", &["radius", "greater than 0", "found 0"]),
        ("cube(0);", "cube", &["box size along x", "found 0"]),
        ("cube([1, 0, 1]);", "cube", &["box size along y", "found 0"]),
        ("cylinder(h = 0, r = 1);", "cylinder", &["height", "found 0"]),
        ("cylinder(h = 1, r1 = 0, r2 = 0);", "cylinder", &["radius greater than 0 at one end"]),
        ("scale([0, 1, 1]) cube(1);", "scale", &["scale must not be zero", "[0, 1, 1]"]),
        ("scale(1e200) cube(1);", "scale", &["out of range", "finite determinant", "inf"]),
        (
            "multmatrix([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]) cube(1);",
            "multmatrix",
            &["not affine", "last row must be [0, 0, 0, 1]", "found"],
        ),
        ("mirror([0, 0, 0]) cube(1);", "mirror", &["mirror normal must not be zero"]),
    ];
    for (i, (stmt, token, want)) in scad.iter().enumerate() {
        let text = format!("union() {{\n  sphere(1);\n  {stmt}\n}}\n");
        let cmd = if i % 2 == 0 { CHECK } else { RAY };
        assert!(stmt.starts_with(token));
        scad_fails_at(&dir, cmd, &format!("d{i}.scad"), &text, stmt, want);
    }
    let ron: &[(&str, &str, &[&str])] = &[
        ("Sphere(r: 0)", "0", &["greater than 0", "found 0"]),
        ("Box(size: (1, 0, 1))", "(1, 0, 1)", &["box size along y", "found 0"]),
        ("Cylinder(h: 0, r: 1)", "0", &["greater than 0", "found 0"]),
        ("Cone(h: 1, r1: 0, r2: 0)", "Cone(h: 1, r1: 0, r2: 0)", &["radius greater than 0 at one end"]),
        ("Box(scale: (1, 0, 1))", "(1, 0, 1)", &["scale must not be zero"]),
        ("Box(scale: 1e200)", "1e200", &["out of range", "finite determinant"]),
        (
            "Box(rotate_about: (axis: (0, 0, 0), angle: 30))",
            "(axis: (0, 0, 0), angle: 30)",
            &["axis", "zero"],
        ),
        (
            "Box(matrix: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]])",
            "[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]",
            &["not affine", "last row"],
        ),
        (
            "Box(matrix: [[1, 0, 0, 0], [2, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])",
            "[[1, 0, 0, 0], [2, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]",
            &["singular"],
        ),
    ];
    for (i, (node, token, want)) in ron.iter().enumerate() {
        let text = format!("Union(children: [\n  Sphere(r: 2),\n  {node},\n])\n");
        // The token must be unique in the file: search from the node.
        let (line, col) = token_at(&text, node);
        let cmd = if i % 2 == 0 { VOLUME } else { CHECK };
        let file = format!("d{i}.ron");
        dir.write(&file, &text);
        let stderr = fails(&dir, &[cmd[0], &file]);
        let first = col + node.find(token).expect("the token in its node") as u32;
        let last = first + token.chars().count() as u32;
        let (l, c) = reported(&stderr, &file);
        assert!(l == line && (first..=last).contains(&c), "{file}: {token:?} is at {line}:{first}: {stderr}");
        says(&stderr, want);
    }
}

#[test]
fn a_model_beyond_the_coordinate_limit_names_its_farthest_leaf() {
    let dir = dir("far");
    let scad = "union() {\n  sphere(1e99);\n  translate([0, 0, 1e200]) cube(1);\n}\n";
    scad_fails_at(
        &dir,
        CHECK,
        "far.scad",
        scad,
        "cube(1)",
        &["reaches coordinate 1e200 at `box#2`", "1e100"],
    );
    let ron = "Union(children: [\n  Sphere(r: 1e99),\n  Box(size: 1e200),\n])\n";
    dir.write("far.ron", ron);
    let stderr = fails(&dir, &["volume", "far.ron"]);
    at_end(&stderr, "far.ron", ron, "Box(size: 1e200)", 0);
    says(&stderr, &["1e200 at `box#2`", "1e100"]);
}

/// Asserts that `stderr` reports `file` at the last character of the
/// `nth` occurrence (from 0) of `token` in `text`: where the RON reader
/// stands when it has read a primitive.
#[track_caller]
fn at_end(stderr: &str, file: &str, text: &str, token: &str, nth: usize) {
    let (at, _) =
        text.match_indices(token).nth(nth).unwrap_or_else(|| panic!("{token:?} #{nth} in {text:?}"));
    let end = &text[..at + token.len()];
    let line = end.matches('\n').count() as u32 + 1;
    let col = end.rsplit('\n').next().expect("a line").chars().count() as u32;
    assert!(
        stderr.contains(&format!("{file}:{line}:{col}: ")),
        "expected {file}:{line}:{col}: (the end of {token:?} #{nth}) in {stderr:?}"
    );
}

/// Errors found only when a RON model is compiled (the reader keeps no
/// positions past parsing) are placed at their primitive all the same, by
/// its ordinal in the file, also when an identical primitive comes first.
#[test]
fn errors_found_when_compiling_a_ron_model_are_placed_at_their_primitive() {
    let dir = dir("compiled");
    let thin = "Box(size: (1, 1, 1e-12))";
    let text = format!("Union(children: [\n  Sphere(r: 1),\n  {thin},\n])\n");
    dir.write("thin.ron", &text);
    let stderr = fails(&dir, &["check", "thin.ron"]);
    at_end(&stderr, "thin.ron", &text, thin, 0);
    says(&stderr, &["`box#2`", "thick", "model tolerance", "vanish"]);

    // Far from the origin the tolerance outgrows a small primitive (its
    // bounds are rounded away too; the message says what is wrong).
    let small = "Sphere(r: 2, translate: (0, 0, 5e99))";
    let text = format!("Union(children: [\n  Sphere(r: 1e90, translate: (0, 0, 5e99)),\n  {small},\n])\n");
    dir.write("small.ron", &text);
    let stderr = fails(&dir, &["volume", "small.ron"]);
    at_end(&stderr, "small.ron", &text, small, 0);
    // The tolerance there is 64 ulps of 5e99: 64 * 2^-52 * 5e99.
    says(&stderr, &["`sphere#2` is at most", "thick", "model tolerance 7.105e85", "vanish"]);

    // Each scale is fine, their product per axis (1e-120) is not.
    let inner = "Box(size: 2, scale: 1e-60)";
    let text =
        format!("Union(children: [\n  Sphere(r: 1),\n  Union(scale: 1e-60, children: [{inner}]),\n])\n");
    dir.write("composed.ron", &text);
    let stderr = fails(&dir, &["ray", "composed.ron", "--origin", "-5,0,0", "--dir", "1,0,0"]);
    at_end(&stderr, "composed.ron", &text, inner, 0);
    says(&stderr, &["singular"]);

    // In a scene, primitives count across its objects: the second of two
    // identical spheres is the one too far away.
    let far = "Sphere(r: 1e90, translate: (0, 0, 5e99))";
    let text = format!(
        "Scene(\n  camera: (eye: (5, 5, 5), look_at: (0, 0, 0), fov: 40, width: 8, height: 6),\n  objects: [\n    \
         {far},\n    Union(translate: (0, 0, 6e99), children: [\n      {far},\n    ]),\n  ],\n)\n"
    );
    dir.write("scene.ron", &text);
    let stderr = fails(&dir, &["render", "scene.ron", "-o", "out.png"]);
    at_end(&stderr, "scene.ron", &text, far, 1);
    says(&stderr, &["beyond the supported 1e100"]);
    assert!(!dir.0.join("out.png").exists(), "a failed render writes no image");
}

#[test]
fn unsupported_openscad_features_are_named_at_their_keyword() {
    let dir = dir("unsupported");
    let subset = "only the CSG subset";
    let cases: &[(&str, &str, &str)] = &[
        ("linear_extrude(height = 2) square(1);", "linear_extrude", subset),
        ("text(\"raycsg\");", "text", subset),
        ("minkowski() { cube(1); sphere(0.1); }", "minkowski", subset),
        ("for (i = [0:3]) translate([i, 0, 0]) cube(1);", "for", subset),
        ("if (true) cube(1);", "if", subset),
        ("function f(x) = 2 * x;", "function", subset),
        ("include <parts.scad>", "include", subset),
        ("use <parts.scad>", "use", subset),
        ("echo(\"hello\");", "echo", subset),
        ("surface(file = \"height.dat\");", "surface", subset),
        ("size = 3;", "size", "variables are not supported"),
        ("rotate_extrude() circle(1);", "circle", "torus idiom"),
    ];
    for (i, (stmt, token, want)) in cases.iter().enumerate() {
        let ext = if i % 2 == 0 { "scad" } else { "csg" };
        let text = format!("// feature {i}\nunion() {{\n  cube(4);\n  {stmt}\n}}\n");
        let cmd = [CHECK, VOLUME, PREVIEW][i % 3];
        scad_fails_at(&dir, cmd, &format!("u{i}.{ext}"), &text, token, &[&format!("`{token}`"), want]);
    }
    assert!(!dir.path("out.png").exists(), "a preview was written");
}

/// A binary STL of `triangles` (each 3 corners), with the count the header gives.
fn binary_stl(count: u32, triangles: &[[[f32; 3]; 3]]) -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b.extend_from_slice(&count.to_le_bytes());
    for t in triangles {
        b.extend_from_slice(&[0u8; 12]);
        for p in t {
            for x in p {
                b.extend_from_slice(&x.to_le_bytes());
            }
        }
        b.extend_from_slice(&[0u8; 2]);
    }
    b
}

/// A broken mesh file, its text and the token its fault is reported at
/// (none for a binary file), and what is said.
type MeshCase<'a> = (&'a str, Option<(&'a str, &'a str)>, &'a [&'a str]);

#[test]
fn broken_meshes_from_either_format_name_both_files() {
    let dir = dir("meshes");
    let tri = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    dir.write("cut.stl", binary_stl(4, &[tri, tri]));
    let off = "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 7\n";
    dir.write("index.off", off);
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 x\n";
    dir.write("face.obj", obj);
    let open = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\n";
    dir.write("open.obj", open);
    let ascii = "solid s\nfacet normal 0 0 1\n outer loop\n  vertex 0 0 zz\n";
    dir.write("ascii.stl", ascii);
    let cases: &[MeshCase] = &[
        ("cut.stl", None, &["truncated", "promises 4 triangles", "byte offset"]),
        ("index.off", Some((off, "7")), &["vertex index 7 out of range", "4 vertices"]),
        ("face.obj", Some((obj, "x")), &["expected a vertex index", "found `x`"]),
        ("open.obj", Some((open, "f 1 3 2")), &["closed", "open edge"]),
        ("ascii.stl", Some((ascii, "zz")), &["expected a number", "found `zz`"]),
    ];
    for (i, (mesh, inside, want)) in cases.iter().enumerate() {
        let scad = format!("union() {{\n  sphere(1);\n  translate([1, 0, 0]) import(\"{mesh}\");\n}}\n");
        let ron = format!("Union(children: [\n  Sphere(r: 1),\n  Mesh(file: \"{mesh}\"),\n])\n");
        let quoted = format!("\"{mesh}\"");
        for (model, text) in [(format!("m{i}.scad"), &scad), (format!("m{i}.ron"), &ron)] {
            dir.write(&model, text);
            let cmd = [CHECK, VOLUME, RENDER][i % 3];
            let stderr = fails(&dir, &[&cmd[..1], &[model.as_str()], &cmd[1..]].concat());
            if model.ends_with(".scad") {
                at_start(&stderr, &model, text, &quoted);
            } else {
                on_token(&stderr, &model, text, &format!("Mesh(file: {quoted})"));
            }
            if let Some((mesh_text, token)) = inside {
                at_start(&stderr, mesh, mesh_text, token);
            }
            says(&stderr, want);
        }
    }
    assert!(!dir.path("out.png").exists(), "an image was written");
}

#[test]
fn missing_files_for_every_command() {
    let dir = dir("missing");
    for cmd in [
        RAY,
        VOLUME,
        RENDER,
        PREVIEW,
        &["export-scad", "-o", "out.scad"],
        &["export-pov", "-o", "out.pov"],
        &["export-mesh", "-o", "out.stl"],
    ] {
        let args: Vec<&str> = [&cmd[..1], &["gone.scad"], &cmd[1..]].concat();
        let stderr = fails(&dir, &args);
        says(&stderr, &["gone.scad", "No such file"]);
    }
    // A folder where the model should be.
    std::fs::create_dir(dir.path("folder.ron")).expect("make a folder");
    says(&fails(&dir, &["volume", "folder.ron"]), &["folder.ron", "directory"]);
    // A mesh the model refers to.
    let scad = "difference() {\n  cube(2);\n  import(\"gone.stl\");\n}\n";
    scad_fails_at(
        &dir,
        RAY,
        "mesh.scad",
        scad,
        "\"gone.stl\"",
        &["cannot import `gone.stl`", "No such file"],
    );
    let ron = "Difference(children: [\n  Box(size: 2),\n  Mesh(file: \"gone.off\"),\n])\n";
    ron_fails_on(&dir, RENDER, "mesh.ron", ron, "Mesh(file: \"gone.off\")", &["gone.off", "No such file"]);
    // A model that is not text.
    let latin1 = b"union() {\n  cube(1); // caf\xe9\n}\n";
    dir.write("latin1.scad", latin1);
    let stderr = fails(&dir, &["check", "latin1.scad"]);
    let text = String::from_utf8_lossy(latin1);
    at_start(&stderr, "latin1.scad", &text, "\u{fffd}");
    says(&stderr, &["expected UTF-8 text", "0xe9"]);
    assert_eq!(
        dir.entries(),
        ["folder.ron", "latin1.scad", "mesh.ron", "mesh.scad"],
        "an output was written"
    );
}

/// A PNG header that claims `w` by `h` RGB pixels, with a tiny image body.
fn png_claiming(w: u32, h: u32) -> Vec<u8> {
    fn crc(bytes: &[u8]) -> u32 {
        let mut c = !0u32;
        for &b in bytes {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 { 0xedb8_8320 ^ (c >> 1) } else { c >> 1 };
            }
        }
        !c
    }
    let chunk = |kind: &[u8], data: &[u8]| {
        let mut c = (data.len() as u32).to_be_bytes().to_vec();
        let body = [kind, data].concat();
        c.extend_from_slice(&body);
        c.extend_from_slice(&crc(&body).to_be_bytes());
        c
    };
    let mut ihdr = w.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    // A stored (uncompressed) zlib stream of one empty block.
    let idat = [0x78, 0x01, 0x01, 0x00, 0x00, 0xff, 0xff, 0x00, 0x00, 0x00, 0x01];
    [b"\x89PNG\r\n\x1a\n".to_vec(), chunk(b"IHDR", &ihdr), chunk(b"IDAT", &idat), chunk(b"IEND", &[])]
        .concat()
}

#[test]
fn unreadable_images_are_named_at_their_file_name() {
    let dir = dir("images");
    std::fs::create_dir(dir.path("folder.png")).expect("make a folder");
    dir.write("vast.png", png_claiming(60_000, 60_000));
    dir.write("junk.png", b"GIF89a, not a PNG at all");
    let cases: &[(&str, &[&str], &[&str])] = &[
        ("folder.png", RENDER, &["cannot read texture image folder.png", "directory"]),
        ("vast.png", RENDER, &["cannot decode texture image vast.png", "limit"]),
        ("junk.png", &["export-pov", "-o", "out.pov"], &["cannot decode texture image junk.png"]),
    ];
    for (image, cmd, want) in cases {
        let scene = format!(
            "Scene(\n  textures: {{\n    \"map\": Image(file: \"{image}\"),\n  }},\n  materials: {{ \"m\": Material(texture: \"map\") }},\n  objects: [Sphere(r: 1, material: \"m\")],\n)\n"
        );
        ron_fails_on(&dir, cmd, "scene.ron", &scene, &format!("\"{image}\""), want);
    }
    assert!(!dir.path("out.png").exists() && !dir.path("out.pov").exists(), "an output was written");
}

// ---------------------------------------------------------------------------
// Resources: refused with a message naming the limit, before allocating.

#[test]
fn huge_images_are_refused_before_allocating() {
    let dir = dir("huge-image");
    let wide = "Scene(\n  camera: Camera(width: 100000, height: 100),\n  objects: [Sphere(r: 1)],\n)\n";
    ron_fails_on(&dir, RENDER[..3].as_ref(), "wide.ron", wide, "100000", &["width", "16384", "found 100000"]);
    let many = "Scene(\n  camera: Camera(width: 16000, height: 16000),\n  objects: [Sphere(r: 1)],\n)\n";
    ron_fails_on(
        &dir,
        &["render", "-o", "out.png"],
        "many.ron",
        many,
        "Camera(width: 16000, height: 16000)",
        &["256000000 pixels", "67108864"],
    );
    dir.write("ball.scad", "sphere(1);\n");
    let stderr =
        fails(&dir, &["preview", "ball.scad", "-o", "out.png", "--width", "16384", "--height", "16384"]);
    says(&stderr, &["268435456 pixels", "67108864"]);
    let stderr = fails_with(&dir, 2, &["render", "ball.scad", "-o", "out.png", "--width", "100000"]);
    says(&stderr, &["100000", "16384"]);
    assert!(!dir.path("out.png").exists(), "an image was written");
}

#[test]
fn reflection_depth_is_capped_and_facing_mirrors_render() {
    let dir = dir("mirrors");
    let mirrors = |depth: &str| {
        format!(
            "Scene(
  camera: Camera(eye: (0, 0, 0.5), look_at: (1, 0, 0.5), width: 16, height: 12),
  max_depth: {depth},
  materials: {{ \"mirror\": Material(reflect: 1, diffuse: 0) }},
  objects: [
    Box(size: (0.1, 10, 10), center: true, translate: (2, 0, 0), material: \"mirror\"),
    Box(size: (0.1, 10, 10), center: true, translate: (-2, 0, 0), material: \"mirror\"),
  ],
)
"
        )
    };
    let deep = mirrors("1000000000");
    ron_fails_on(
        &dir,
        &["render", "-o", "out.png"],
        "deep.ron",
        &deep,
        "1000000000",
        &["`max_depth`", "at most 64"],
    );
    assert!(!dir.path("out.png").exists());
    dir.write("capped.ron", mirrors("64"));
    ok(&dir, &["render", "capped.ron", "-o", "out.png", "--spp", "2"]);
    assert!(dir.path("out.png").exists());
}

#[test]
fn nesting_300000_deep_loads_answers_queries_or_names_the_limit() {
    let dir = dir("nesting");
    let n = 300_000;
    let scad = format!("{}sphere(1);\n{}", "union() {\n".repeat(n), "}\n".repeat(n));
    dir.write("deep.scad", &scad);
    let csg = format!("{}sphere(r = 2);\n{}", "translate([0, 0, 0]) ".repeat(n), "\n");
    dir.write("deep.csg", &csg);
    dir.write("p.txt", "0 0 0\n3 0 0\n");
    let out = ok(&dir, &["check", "deep.scad"]);
    assert!(out.contains(&format!("depth {}", n + 2)), "{out}");
    assert_eq!(ok(&dir, &["classify", "deep.csg", "--points", "p.txt"]), "in\nout\n");
    let out = ok(&dir, &["ray", "deep.scad", "--origin", "-5,0,0", "--dir", "1,0,0", "--json"]);
    assert!(out.contains("\"t_in\":4") && out.contains("\"t_out\":6"), "{out}");
    let out = ok(&dir, &["volume", "deep.csg"]);
    let volume: f64 = out.split_whitespace().nth(1).and_then(|v| v.parse().ok()).expect("a volume");
    let want = 4.0 / 3.0 * std::f64::consts::PI * 8.0;
    assert!((volume - want).abs() < 1e-4 * want, "{out}");

    // RON past its cap: an error that names the cap, not a stack overflow.
    let ron = format!("{}Sphere(r: 1)\n{}", "Union(children: [\n".repeat(n), "])\n".repeat(n));
    dir.write("deep.ron", &ron);
    let stderr = fails(&dir, &["check", "deep.ron"]);
    says(&stderr, &["deep.ron:", "nests deeper than 100000 levels"]);
    // Brackets within one expression have their own cap.
    let expr = format!("sphere({}1{});\n", "(".repeat(n), ")".repeat(n));
    dir.write("expr.scad", &expr);
    let stderr = fails(&dir, &["check", "expr.scad"]);
    says(&stderr, &["expr.scad:1:", "more than 256 levels"]);
}

#[test]
fn files_over_the_size_limits_are_refused_before_reading() {
    let dir = dir("large");
    // Sparse files: their length is set, nothing is written.
    let model = std::fs::File::create(dir.path("vast.scad")).expect("create");
    model.set_len(MAX_MODEL_BYTES + 1).expect("set the length");
    let mesh = std::fs::File::create(dir.path("vast.stl")).expect("create");
    mesh.set_len(MAX_MESH_BYTES + 1).expect("set the length");
    let host = "union() {\n  sphere(1);\n  import(\"vast.stl\");\n}\n";
    dir.write("host.scad", host);
    let stderr = fails(&dir, &["check", "vast.scad"]);
    says(
        &stderr,
        &[
            "vast.scad: ",
            &format!("at most {MAX_MODEL_BYTES} bytes (256 MiB)"),
            &format!("found {} bytes", MAX_MODEL_BYTES + 1),
        ],
    );
    let stderr = fails(&dir, &["volume", "host.scad"]);
    at_start(&stderr, "host.scad", host, "\"vast.stl\"");
    says(&stderr, &["vast.stl: ", &format!("at most {MAX_MESH_BYTES} bytes (1024 MiB)")]);
}

// ---------------------------------------------------------------------------
// Output: written atomically by every command that writes a file.

#[test]
fn every_writer_leaves_a_good_file_in_place_when_it_fails() {
    let dir = dir("atomic");
    dir.write("good.scad", "sphere(1);\n");
    dir.write("bad.scad", "sphere(r = -1);\n");
    std::fs::create_dir(dir.path("sub")).expect("make a folder");
    dir.write("sub/keep", "x");
    let writers: &[(&str, &[&str])] = &[
        ("preview", &["--width", "8", "--height", "6"]),
        ("export-scad", &[]),
        ("export-pov", &[]),
        ("export-mesh", &["--resolution", "8"]),
    ];
    for (cmd, extra) in writers {
        let old = format!("the previous output of {cmd}, to be kept");
        dir.write("out", &old);
        let before = dir.entries();
        let with = |model: &str, output: &str| -> Vec<String> {
            [*cmd, model, "-o", output].iter().chain(extra.iter()).map(|s| (*s).to_owned()).collect()
        };
        let args = with("bad.scad", "out");
        let stderr = fails(&dir, &args.iter().map(String::as_str).collect::<Vec<_>>());
        says(&stderr, &["bad.scad:1:1:"]);
        let args = with("good.scad", "nowhere/out");
        let stderr = fails(&dir, &args.iter().map(String::as_str).collect::<Vec<_>>());
        says(&stderr, &["cannot write nowhere/out: ", "No such file"]);
        let args = with("good.scad", "sub");
        let stderr = fails(&dir, &args.iter().map(String::as_str).collect::<Vec<_>>());
        says(&stderr, &["cannot write sub: ", "directory"]);
        assert_eq!(std::fs::read_to_string(dir.path("out")).expect("the old output"), old, "{cmd}");
        assert_eq!(std::fs::read_to_string(dir.path("sub/keep")).expect("the folder's file"), "x", "{cmd}");
        assert_eq!(dir.entries(), before, "{cmd} left a file behind");
        // And a good run replaces the file.
        let args = with("good.scad", "out");
        ok(&dir, &args.iter().map(String::as_str).collect::<Vec<_>>());
        assert_ne!(std::fs::read_to_string(dir.path("out")).unwrap_or_default(), old, "{cmd}");
        assert_eq!(dir.entries(), before, "{cmd} left a file behind");
    }
}
