//! The OpenSCAD reader: every primitive form, transform, modifier and error
//! class, real `.csg` exports, and inputs built to break a parser.

use glam::{DAffine3, DVec3};
use proptest::prelude::*;
use raycsg::error::{Error, SourcePos};
use raycsg::model::*;
use raycsg::scene::scad::{MAX_EXPR_DEPTH, parse_scad};

fn parse(text: &str) -> Model {
    match parse_scad("t.scad", text) {
        Ok(m) => m,
        Err(e) => panic!("{text:?} should parse: {e}"),
    }
}

/// The message and position of the error `text` gives.
fn fail(text: &str) -> (String, SourcePos) {
    match parse_scad("t.scad", text) {
        Err(Error::At { file, pos, message }) => {
            assert_eq!(file, "t.scad");
            (message, pos)
        }
        Err(e) => panic!("{text:?}: unexpected error kind {e}"),
        Ok(m) => panic!("{text:?} should fail, gave {m:?}"),
    }
}

/// Asserts that `text` fails at `line:col` with a message containing `msg`.
#[track_caller]
fn fails_at(text: &str, line: u32, col: u32, msg: &str) {
    let (message, pos) = fail(text);
    assert_eq!(pos, SourcePos::new(line, col), "{text:?}: {message}");
    assert!(message.contains(msg), "{text:?}: message {message:?} lacks {msg:?}");
}

fn root(m: &Model) -> &ModelNode {
    &m.nodes[m.root.expect("a root")]
}

/// The primitives of a model with their world transforms, in source order.
fn leaves(m: &Model) -> Vec<(Primitive, DAffine3)> {
    let mut out = Vec::new();
    let mut stack = vec![(m.root.expect("a root"), DAffine3::IDENTITY)];
    while let Some((i, world_from_parent)) = stack.pop() {
        let node = &m.nodes[i];
        let world_from_local = world_from_parent * node.parent_from_local;
        if let NodeKind::Primitive(p) = &node.kind {
            out.push((p.clone(), world_from_local));
        }
        stack.extend(node.children.iter().rev().map(|&c| (c, world_from_local)));
    }
    out
}

/// The one primitive of `text`.
fn prim(text: &str) -> Primitive {
    let l = leaves(&parse(text));
    assert_eq!(l.len(), 1, "{text:?}");
    l[0].0.clone()
}

/// The world transform of the one primitive of `text`.
fn xf(text: &str) -> DAffine3 {
    let l = leaves(&parse(text));
    assert_eq!(l.len(), 1, "{text:?}");
    l[0].1
}

#[track_caller]
fn close(a: DVec3, b: DVec3) {
    assert!((a - b).length() < 1e-12, "{a} != {b}");
}

fn cuboid(min: [f64; 3], max: [f64; 3]) -> Primitive {
    Primitive::Cuboid { min: DVec3::from(min), max: DVec3::from(max) }
}

// ---------------------------------------------------------------- primitives

#[test]
fn sphere_forms_and_default() {
    assert_eq!(prim("sphere();"), Primitive::Sphere { r: 1.0 });
    assert_eq!(prim("sphere(2);"), Primitive::Sphere { r: 2.0 });
    assert_eq!(prim("sphere(r = 3);"), Primitive::Sphere { r: 3.0 });
    assert_eq!(prim("sphere(d = 4);"), Primitive::Sphere { r: 2.0 });
    assert_eq!(prim("sphere(r = 1, d = 6);"), Primitive::Sphere { r: 3.0 });
}

#[test]
fn cube_forms_and_default() {
    assert_eq!(prim("cube();"), cuboid([0.0; 3], [1.0; 3]));
    assert_eq!(prim("cube(2);"), cuboid([0.0; 3], [2.0; 3]));
    assert_eq!(prim("cube([1, 2, 3]);"), cuboid([0.0; 3], [1.0, 2.0, 3.0]));
    assert_eq!(prim("cube([2, 4, 6], true);"), cuboid([-1.0, -2.0, -3.0], [1.0, 2.0, 3.0]));
    assert_eq!(prim("cube(size = 2, center = true);"), cuboid([-1.0; 3], [1.0; 3]));
    assert_eq!(prim("cube(center = false, size = [1, 1, 2]);"), cuboid([0.0; 3], [1.0, 1.0, 2.0]));
}

#[test]
fn cylinder_forms_and_defaults() {
    let cyl = |r, z0, z1| Primitive::Cylinder { r, z0, z1 };
    let cone = |r0, r1, z0, z1| Primitive::Cone { r0, r1, z0, z1 };
    assert_eq!(prim("cylinder();"), cyl(1.0, 0.0, 1.0));
    assert_eq!(prim("cylinder(h = 3, r = 0.5);"), cyl(0.5, 0.0, 3.0));
    assert_eq!(prim("cylinder(4, 2, 2, true);"), cyl(2.0, -2.0, 2.0));
    // As in OpenSCAD, the second positional argument is r1, and r2 keeps its default.
    assert_eq!(prim("cylinder(5, 2);"), cone(2.0, 1.0, 0.0, 5.0));
    assert_eq!(prim("cylinder(2, 1, 0, center = true);"), cone(1.0, 0.0, -1.0, 1.0));
    assert_eq!(prim("cylinder(h = 2, d = 3);"), cyl(1.5, 0.0, 2.0));
}

#[test]
fn cylinder_radius_precedence() {
    let cone = |r0, r1| Primitive::Cone { r0, r1, z0: 0.0, z1: 2.0 };
    // d overrides r.
    assert_eq!(prim("cylinder(h = 2, r = 1, d = 4);"), Primitive::Cylinder { r: 2.0, z0: 0.0, z1: 2.0 });
    // r1 / r2 default to r (or d / 2).
    assert_eq!(prim("cylinder(h = 2, r = 3, r1 = 1);"), cone(1.0, 3.0));
    assert_eq!(prim("cylinder(h = 2, d = 6, r2 = 1);"), cone(3.0, 1.0));
    // d1 / d2 override r1 / r2.
    assert_eq!(prim("cylinder(h = 2, r1 = 5, d1 = 2, r2 = 7, d2 = 1);"), cone(1.0, 0.5));
    // r1 alone leaves r2 at OpenSCAD's default of 1.
    assert_eq!(prim("cylinder(h = 2, r1 = 3);"), cone(3.0, 1.0));
    // Equal ends make a cylinder, whatever the spelling.
    assert_eq!(prim("cylinder(h = 2, r1 = 2, d2 = 4);"), Primitive::Cylinder { r: 2.0, z0: 0.0, z1: 2.0 });
}

// ---------------------------------------------------------------- transforms

#[test]
fn translate_moves_points() {
    close(xf("translate([1, 2, 3]) sphere();").transform_point3(DVec3::ZERO), DVec3::new(1.0, 2.0, 3.0));
    close(xf("translate(v = [1, 2]) sphere();").transform_point3(DVec3::ONE), DVec3::new(2.0, 3.0, 1.0));
}

#[test]
fn rotate_forms() {
    let p = |text: &str, v: [f64; 3]| xf(text).transform_point3(DVec3::from(v));
    close(p("rotate([0, 0, 90]) sphere();", [1.0, 0.0, 0.0]), DVec3::Y);
    close(p("rotate(90) sphere();", [1.0, 0.0, 0.0]), DVec3::Y);
    close(p("rotate(a = 90) sphere();", [1.0, 0.0, 0.0]), DVec3::Y);
    close(p("rotate([90, 0, 0]) sphere();", [0.0, 1.0, 0.0]), DVec3::Z);
    close(p("rotate([0, 90, 0]) sphere();", [1.0, 0.0, 0.0]), -DVec3::Z);
    // x first, then z: (0,0,1) -> (0,-1,0) -> (1,0,0).
    close(p("rotate(a = [90, 0, 90]) sphere();", [0.0, 0.0, 1.0]), DVec3::X);
    close(p("rotate(90, [1, 0, 0]) sphere();", [0.0, 1.0, 0.0]), DVec3::Z);
    close(p("rotate(a = -90, v = [0, 0, 1]) sphere();", [1.0, 0.0, 0.0]), -DVec3::Y);
    // A third of a turn about the diagonal permutes the axes.
    let q = p("rotate(a = 120, v = [1, 1, 1]) sphere();", [1.0, 0.0, 0.0]);
    assert!((q - DVec3::Y).length() < 1e-15, "{q}");
}

#[test]
fn scale_mirror_multmatrix() {
    let p = |text: &str, v: [f64; 3]| xf(text).transform_point3(DVec3::from(v));
    close(p("scale(2) sphere();", [1.0, 1.0, 1.0]), DVec3::splat(2.0));
    close(p("scale([1, 2, 3]) sphere();", [1.0, 1.0, 1.0]), DVec3::new(1.0, 2.0, 3.0));
    close(p("scale([2, 3]) sphere();", [1.0, 1.0, 1.0]), DVec3::new(2.0, 3.0, 1.0));
    close(p("mirror([1, 0, 0]) sphere();", [1.0, 2.0, 3.0]), DVec3::new(-1.0, 2.0, 3.0));
    close(p("mirror([1, 1, 0]) sphere();", [1.0, 0.0, 0.0]), -DVec3::Y);
    close(p("mirror() sphere();", [1.0, 2.0, 3.0]), DVec3::new(-1.0, 2.0, 3.0));
    let m = "multmatrix([[2, 0, 0, 1], [0, 1, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1]]) sphere();";
    close(p(m, [1.0, 1.0, 1.0]), DVec3::new(3.0, 3.0, 4.0));
    let m3x4 = "multmatrix(m = [[0, -1, 0, 5], [1, 0, 0, 0], [0, 0, 1, 0]]) sphere();";
    close(p(m3x4, [1.0, 0.0, 0.0]), DVec3::new(5.0, 1.0, 0.0));
}

#[test]
fn transforms_compose_outside_in() {
    let p = xf("translate([1, 0, 0]) rotate([0, 0, 90]) sphere();").transform_point3(DVec3::X);
    close(p, DVec3::new(1.0, 1.0, 0.0));
    let p = xf("rotate([0, 0, 90]) { translate([1, 0, 0]) { sphere(); } }").transform_point3(DVec3::ZERO);
    close(p, DVec3::Y);
}

#[test]
fn transform_with_no_arguments_is_identity() {
    for op in ["translate()", "rotate()", "scale()", "multmatrix()"] {
        assert_eq!(xf(&format!("{op} sphere();")), DAffine3::IDENTITY, "{op}");
    }
}

// ---------------------------------------------------------------- booleans, colour

#[test]
fn booleans_and_groups() {
    let m = parse(
        "difference() { cube(); sphere(); cylinder(); } intersection() cube(); group(); render(convexity = 4) union();",
    );
    let kinds: Vec<_> = root(&m).children.iter().map(|&c| m.nodes[c].kind.clone()).collect();
    assert_eq!(
        kinds,
        [BoolOp::Difference, BoolOp::Intersection, BoolOp::Union, BoolOp::Union].map(NodeKind::Bool)
    );
    assert_eq!(m.nodes[root(&m).children[0]].children.len(), 3);
    let render = &m.nodes[root(&m).children[3]];
    assert_eq!(m.nodes[render.children[0]].kind, NodeKind::Bool(BoolOp::Union));
}

#[test]
fn root_is_a_union_at_the_first_statement() {
    let m = parse("\n  // a comment\n  sphere(); cube();");
    assert_eq!(m.source, "t.scad");
    assert_eq!(root(&m).kind, NodeKind::Bool(BoolOp::Union));
    assert_eq!(root(&m).pos, SourcePos::new(3, 3));
    assert_eq!(root(&m).children.len(), 2);
    // Each node sits at its module name.
    assert_eq!(m.nodes[root(&m).children[1]].pos, SourcePos::new(3, 13));
    let empty = parse("  /* nothing */ ");
    assert_eq!(root(&empty).pos, SourcePos::new(1, 1));
    assert!(root(&empty).children.is_empty());
    assert_eq!(empty.nodes.len(), 1);
}

#[test]
fn children_forms() {
    let m = parse(
        "union(); union() sphere(); union() { } union() { cube(); ; sphere(); } union() { { cube(); } sphere(); }",
    );
    let counts: Vec<_> = root(&m).children.iter().map(|&c| m.nodes[c].children.len()).collect();
    assert_eq!(counts, [0, 1, 0, 2, 2]);
    // A block's own children sit directly under its node; so do a bare block's.
    let m = parse("difference() { cube(); { sphere(); cylinder(); } }");
    assert_eq!(m.nodes[root(&m).children[0]].children.len(), 3);
    // A primitive may have an empty body, as in OpenSCAD.
    assert_eq!(leaves(&parse("sphere() { }")).len(), 1);
}

#[test]
fn colour_forms() {
    let colour = |text: &str| {
        let m = parse(&format!("{text} cube();"));
        m.nodes[root(&m).children[0]].color
    };
    assert_eq!(colour("color([1, 0, 0])"), Some([1.0, 0.0, 0.0, 1.0]));
    assert_eq!(colour("color([0, 0.5, 1, 0.25])"), Some([0.0, 0.5, 1.0, 0.25]));
    assert_eq!(colour("color([0, 0.5, 1], 0.25)"), Some([0.0, 0.5, 1.0, 0.25]));
    assert_eq!(colour("color(\"red\")"), Some([1.0, 0.0, 0.0, 1.0]));
    assert_eq!(colour("color(\"Red\", 0.5)"), Some([1.0, 0.0, 0.0, 0.5]));
    assert_eq!(colour("color(c = \"LIME\", alpha = 0.5)"), Some([0.0, 1.0, 0.0, 0.5]));
    assert_eq!(colour("color(\"RebeccaPurple\")"), Some([0x66 as f64 / 255.0, 0.2, 0.6, 1.0]));
    assert_eq!(
        colour("color(\"lightgoldenrodyellow\")"),
        Some([250.0 / 255.0, 250.0 / 255.0, 210.0 / 255.0, 1.0])
    );
    assert_eq!(colour("color(\"transparent\")"), Some([0.0; 4]));
    assert_eq!(colour("color(\"#ff000080\")"), Some([1.0, 0.0, 0.0, 128.0 / 255.0]));
    assert_eq!(colour("color(\"#00FF00\")"), Some([0.0, 1.0, 0.0, 1.0]));
    assert_eq!(colour("color(\"#00f\")"), Some([0.0, 0.0, 1.0, 1.0]));
    assert_eq!(colour("color(\"#00f8\")"), Some([0.0, 0.0, 1.0, 136.0 / 255.0]));
    // OpenSCAD's export writes an unknown or unset colour as -1s.
    assert_eq!(colour("color([-1, -1, -1, 1])"), None);
    assert_eq!(colour("color()"), None);
    // A colour node is a union of its children.
    let m = parse("color(\"red\") { cube(); sphere(); }");
    assert_eq!(m.nodes[root(&m).children[0]].kind, NodeKind::Bool(BoolOp::Union));
    assert_eq!(leaves(&m).len(), 2);
}

// ---------------------------------------------------------------- modifiers, comments, $fn

#[test]
fn disable_and_background_drop_the_subtree() {
    for m in ["*", "%", "* %", "#*"] {
        let model = parse(&format!("{m} translate([1, 0, 0]) {{ sphere(); cube(); }} cylinder();"));
        assert_eq!(leaves(&model).len(), 1, "{m}");
        assert!(matches!(leaves(&model)[0].0, Primitive::Cylinder { .. }));
        // Nothing is left behind in the arena.
        assert_eq!(model.nodes.len(), 2, "{m}");
    }
    let m = parse("difference() { cube(); *sphere(); %cylinder(); sphere(0.5); }");
    assert_eq!(m.nodes[root(&m).children[0]].children.len(), 2);
    assert_eq!(m.nodes.len(), 4);
}

#[test]
fn debug_modifier_keeps_the_subtree() {
    let m = parse("difference() { cube(); # sphere(); }");
    assert_eq!(leaves(&m).len(), 2);
}

#[test]
fn root_modifier_keeps_only_that_subtree() {
    let m = parse("cube(); translate([5, 0, 0]) { !rotate(90) sphere(2); cylinder(); } cube(3);");
    assert_eq!(root(&m).children.len(), 1);
    assert_eq!(m.nodes.len(), 3);
    let l = leaves(&m);
    assert_eq!(l.len(), 1);
    assert_eq!(l[0].0, Primitive::Sphere { r: 2.0 });
    // Its own transform stays; its ancestors' go, as in OpenSCAD.
    close(l[0].1.transform_point3(DVec3::X), DVec3::Y);
    // The first one in the file wins.
    let m = parse("!union() { !sphere(); cube(); } !cylinder();");
    assert_eq!(leaves(&m).len(), 2);
    // A `!` inside a disabled subtree does nothing.
    assert_eq!(leaves(&parse("*!sphere(); cube();")).len(), 1);
}

#[test]
fn comments_are_skipped() {
    let m = parse(
        "// sphere();\n/* cube();\n cube(); */ sphere(/* r = */ 2); // trailing\n/**/cube(/*\n*/1);// end",
    );
    assert_eq!(
        leaves(&m).iter().map(|l| l.0.clone()).collect::<Vec<_>>(),
        [Primitive::Sphere { r: 2.0 }, cuboid([0.0; 3], [1.0; 3])]
    );
    assert_eq!(m.nodes[root(&m).children[1]].pos, SourcePos::new(4, 5));
}

#[test]
fn special_variables_are_ignored() {
    let m = parse(
        "$fn = 32; $fa = 12; $fs = 2; $t = 0.5; sphere($fn = 64, r = 2); union($fn = 3) { $fn = 8; cube($fa = 1, 2); }",
    );
    assert_eq!(
        leaves(&m).iter().map(|l| l.0.clone()).collect::<Vec<_>>(),
        [Primitive::Sphere { r: 2.0 }, cuboid([0.0; 3], [2.0; 3])]
    );
}

#[test]
fn constant_expressions_fold() {
    assert_eq!(prim("sphere(1 + 2 * 3);"), Primitive::Sphere { r: 7.0 });
    assert_eq!(prim("sphere((1 + 2) * 3);"), Primitive::Sphere { r: 9.0 });
    assert_eq!(prim("sphere(10 - 4 - 3);"), Primitive::Sphere { r: 3.0 });
    assert_eq!(prim("sphere(8 / 2 / 2);"), Primitive::Sphere { r: 2.0 });
    assert_eq!(prim("sphere(-(-2));"), Primitive::Sphere { r: 2.0 });
    assert_eq!(prim("sphere(- -+2);"), Primitive::Sphere { r: 2.0 });
    assert_eq!(prim("sphere(.5);"), Primitive::Sphere { r: 0.5 });
    assert_eq!(prim("sphere(1e-05);"), Primitive::Sphere { r: 1e-5 });
    assert_eq!(prim("sphere(2.5E+1);"), Primitive::Sphere { r: 25.0 });
    assert_eq!(prim("cube([2, 4, 6] / 2);"), cuboid([0.0; 3], [1.0, 2.0, 3.0]));
    assert_eq!(prim("cube(2 * [1, 2, 3] - [1, 1, 1]);"), cuboid([0.0; 3], [1.0, 3.0, 5.0]));
    assert_eq!(prim("cube(-[-1, -2, -3]);"), cuboid([0.0; 3], [1.0, 2.0, 3.0]));
    let m = "multmatrix([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]] * 2 - [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) sphere();";
    assert_eq!(xf(m), DAffine3::IDENTITY);
    assert_eq!(xf("translate([1, 2, 3,]) sphere();").translation.to_array(), [1.0, 2.0, 3.0]);
    let depth = MAX_EXPR_DEPTH;
    assert_eq!(
        prim(&format!("sphere({}2{});", "(".repeat(depth), ")".repeat(depth))),
        Primitive::Sphere { r: 2.0 }
    );
}

// ---------------------------------------------------------------- real exports

/// `small.scad`, written by hand, and what `openscad -o small.csg small.scad`
/// (OpenSCAD 2021.01) makes of it.
const SMALL_SCAD: &str = r#"$fn = 16;
color("red") render(convexity = 2) difference() {
  cube(2, center = true);
  # sphere(d = 2.5);
  % cylinder(h = 4, r = 0.2);
}
color([0, 0.5, 1, 0.5]) translate([3, 0, 0]) scale([1, 2, 1]) mirror([1, 0, 0]) rotate(45, [0, 0, 1]) cylinder(h = 2, r1 = 1, r2 = 0.5, center = true);
group() { rotate(30) sphere(1); }
* cube(5);
"#;

const SMALL_CSG: &str = r#"color([1, 0, 0, 1]) {
	render(convexity = 2) {
		difference() {
			cube(size = [2, 2, 2], center = true);
#			sphere($fn = 16, $fa = 12, $fs = 2, r = 1.25);
%			cylinder($fn = 16, $fa = 12, $fs = 2, h = 4, r1 = 0.2, r2 = 0.2, center = false);
		}
	}
}
color([0, 0.5, 1, 0.5]) {
	multmatrix([[1, 0, 0, 3], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {
		multmatrix([[1, 0, 0, 0], [0, 2, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {
			multmatrix([[-1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {
				multmatrix([[0.707107, -0.707107, 0, 0], [0.707107, 0.707107, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {
					cylinder($fn = 16, $fa = 12, $fs = 2, h = 2, r1 = 1, r2 = 0.5, center = true);
				}
			}
		}
	}
}
group() {
	multmatrix([[0.866025, -0.5, 0, 0], [0.5, 0.866025, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {
		sphere($fn = 16, $fa = 12, $fs = 2, r = 1);
	}
}

"#;

/// `bench/bench1.scad` and its export by OpenSCAD 2021.01.
const BENCH1_SCAD: &str = r#"// bench1: CSG logo (cube^sphere)-3 cyl, drilled plate, 4 cones, union of 20 spheres
// The same geometry as bench1.pov (which adds a ground plane, camera and light).
// Override tessellation with: openscad -D '$fn=64' -o out.stl this.scad
$fn = 32;

union() {
  translate([0, 0, 1]) rotate([0, 0, 30]) {
    difference() {
      intersection() {
        translate([-1, -1, -1]) cube([2, 2, 2]);
        translate([0, 0, 0]) sphere(r=1.3);
      }
      translate([-1.5, 0, 0]) rotate([0, 90, 0]) cylinder(h=3, r=0.5);
      translate([0, -1.5, 0]) rotate([0, 90, 90]) cylinder(h=3, r=0.5);
      translate([0, 0, -1.5]) cylinder(h=3, r=0.5);
    }
  }
  difference() {
    translate([-5.5, -1.5, 0]) cube([3, 3, 0.6]);
    translate([-4.8, -0.8, -0.5]) cylinder(h=1.6, r=0.35);
    translate([-3.2, -0.8, -0.5]) cylinder(h=1.6, r=0.35);
    translate([-4.8, 0.8, -0.5]) cylinder(h=1.6, r=0.35);
    translate([-3.2, 0.8, -0.5]) cylinder(h=1.6, r=0.35);
    translate([-4, 0, -0.5]) cylinder(h=1.6, r=0.5);
  }
  union() {
    translate([-2, 3.5, 0]) cylinder(h=1.8, r1=0.7, r2=0);
    translate([0, 3.5, 0]) cylinder(h=1.4, r1=0.6, r2=0.25);
    translate([2, 3.5, 0]) cylinder(h=1.2, r1=0.5, r2=0);
    translate([3.5, 3.5, 0.45]) rotate([0, 90, 0]) cylinder(h=1.5, r1=0.4, r2=0);
  }
  union() {
    translate([5.5, 0, 0.35]) sphere(r=0.35);
    translate([5.426585, 0.463525, 0.35]) sphere(r=0.35);
    translate([5.213525, 0.881678, 0.35]) sphere(r=0.35);
    translate([4.881678, 1.213525, 0.35]) sphere(r=0.35);
    translate([4.463525, 1.426585, 0.35]) sphere(r=0.35);
    translate([4, 1.5, 0.35]) sphere(r=0.35);
    translate([3.536475, 1.426585, 0.35]) sphere(r=0.35);
    translate([3.118322, 1.213525, 0.35]) sphere(r=0.35);
    translate([2.786475, 0.881678, 0.35]) sphere(r=0.35);
    translate([2.573415, 0.463525, 0.35]) sphere(r=0.35);
    translate([2.5, 0, 0.35]) sphere(r=0.35);
    translate([2.573415, -0.463525, 0.35]) sphere(r=0.35);
    translate([2.786475, -0.881678, 0.35]) sphere(r=0.35);
    translate([3.118322, -1.213525, 0.35]) sphere(r=0.35);
    translate([3.536475, -1.426585, 0.35]) sphere(r=0.35);
    translate([4, -1.5, 0.35]) sphere(r=0.35);
    translate([4.463525, -1.426585, 0.35]) sphere(r=0.35);
    translate([4.881678, -1.213525, 0.35]) sphere(r=0.35);
    translate([5.213525, -0.881678, 0.35]) sphere(r=0.35);
    translate([5.426585, -0.463525, 0.35]) sphere(r=0.35);
  }
}
"#;

const BENCH1_CSG: &str = r#"union() {
	multmatrix([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 1], [0, 0, 0, 1]]) {
		multmatrix([[0.866025, -0.5, 0, 0], [0.5, 0.866025, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {
			difference() {
				intersection() {
					multmatrix([[1, 0, 0, -1], [0, 1, 0, -1], [0, 0, 1, -1], [0, 0, 0, 1]]) {
						cube(size = [2, 2, 2], center = false);
					}
					multmatrix([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {
						sphere($fn = 32, $fa = 12, $fs = 2, r = 1.3);
					}
				}
				multmatrix([[1, 0, 0, -1.5], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {
					multmatrix([[0, 0, 1, 0], [0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 0, 1]]) {
						cylinder($fn = 32, $fa = 12, $fs = 2, h = 3, r1 = 0.5, r2 = 0.5, center = false);
					}
				}
				multmatrix([[1, 0, 0, 0], [0, 1, 0, -1.5], [0, 0, 1, 0], [0, 0, 0, 1]]) {
					multmatrix([[0, -1, 0, 0], [0, 0, 1, 0], [-1, 0, 0, 0], [0, 0, 0, 1]]) {
						cylinder($fn = 32, $fa = 12, $fs = 2, h = 3, r1 = 0.5, r2 = 0.5, center = false);
					}
				}
				multmatrix([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -1.5], [0, 0, 0, 1]]) {
					cylinder($fn = 32, $fa = 12, $fs = 2, h = 3, r1 = 0.5, r2 = 0.5, center = false);
				}
			}
		}
	}
	difference() {
		multmatrix([[1, 0, 0, -5.5], [0, 1, 0, -1.5], [0, 0, 1, 0], [0, 0, 0, 1]]) {
			cube(size = [3, 3, 0.6], center = false);
		}
		multmatrix([[1, 0, 0, -4.8], [0, 1, 0, -0.8], [0, 0, 1, -0.5], [0, 0, 0, 1]]) {
			cylinder($fn = 32, $fa = 12, $fs = 2, h = 1.6, r1 = 0.35, r2 = 0.35, center = false);
		}
		multmatrix([[1, 0, 0, -3.2], [0, 1, 0, -0.8], [0, 0, 1, -0.5], [0, 0, 0, 1]]) {
			cylinder($fn = 32, $fa = 12, $fs = 2, h = 1.6, r1 = 0.35, r2 = 0.35, center = false);
		}
		multmatrix([[1, 0, 0, -4.8], [0, 1, 0, 0.8], [0, 0, 1, -0.5], [0, 0, 0, 1]]) {
			cylinder($fn = 32, $fa = 12, $fs = 2, h = 1.6, r1 = 0.35, r2 = 0.35, center = false);
		}
		multmatrix([[1, 0, 0, -3.2], [0, 1, 0, 0.8], [0, 0, 1, -0.5], [0, 0, 0, 1]]) {
			cylinder($fn = 32, $fa = 12, $fs = 2, h = 1.6, r1 = 0.35, r2 = 0.35, center = false);
		}
		multmatrix([[1, 0, 0, -4], [0, 1, 0, 0], [0, 0, 1, -0.5], [0, 0, 0, 1]]) {
			cylinder($fn = 32, $fa = 12, $fs = 2, h = 1.6, r1 = 0.5, r2 = 0.5, center = false);
		}
	}
	union() {
		multmatrix([[1, 0, 0, -2], [0, 1, 0, 3.5], [0, 0, 1, 0], [0, 0, 0, 1]]) {
			cylinder($fn = 32, $fa = 12, $fs = 2, h = 1.8, r1 = 0.7, r2 = 0, center = false);
		}
		multmatrix([[1, 0, 0, 0], [0, 1, 0, 3.5], [0, 0, 1, 0], [0, 0, 0, 1]]) {
			cylinder($fn = 32, $fa = 12, $fs = 2, h = 1.4, r1 = 0.6, r2 = 0.25, center = false);
		}
		multmatrix([[1, 0, 0, 2], [0, 1, 0, 3.5], [0, 0, 1, 0], [0, 0, 0, 1]]) {
			cylinder($fn = 32, $fa = 12, $fs = 2, h = 1.2, r1 = 0.5, r2 = 0, center = false);
		}
		multmatrix([[1, 0, 0, 3.5], [0, 1, 0, 3.5], [0, 0, 1, 0.45], [0, 0, 0, 1]]) {
			multmatrix([[0, 0, 1, 0], [0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 0, 1]]) {
				cylinder($fn = 32, $fa = 12, $fs = 2, h = 1.5, r1 = 0.4, r2 = 0, center = false);
			}
		}
	}
	union() {
		multmatrix([[1, 0, 0, 5.5], [0, 1, 0, 0], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 5.42659], [0, 1, 0, 0.463525], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 5.21352], [0, 1, 0, 0.881678], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 4.88168], [0, 1, 0, 1.21352], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 4.46352], [0, 1, 0, 1.42658], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 4], [0, 1, 0, 1.5], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 3.53647], [0, 1, 0, 1.42658], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 3.11832], [0, 1, 0, 1.21352], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 2.78647], [0, 1, 0, 0.881678], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 2.57341], [0, 1, 0, 0.463525], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 2.5], [0, 1, 0, 0], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 2.57341], [0, 1, 0, -0.463525], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 2.78647], [0, 1, 0, -0.881678], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 3.11832], [0, 1, 0, -1.21352], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 3.53647], [0, 1, 0, -1.42658], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 4], [0, 1, 0, -1.5], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 4.46352], [0, 1, 0, -1.42658], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 4.88168], [0, 1, 0, -1.21352], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 5.21352], [0, 1, 0, -0.881678], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
		multmatrix([[1, 0, 0, 5.42659], [0, 1, 0, -0.463525], [0, 0, 1, 0.35], [0, 0, 0, 1]]) {
			sphere($fn = 32, $fa = 12, $fs = 2, r = 0.35);
		}
	}
}

"#;

/// Parameters of a primitive, to compare within the export's 6 digits.
fn params(p: &Primitive) -> (&'static str, Vec<f64>) {
    let v = match *p {
        Primitive::Sphere { r } => vec![r],
        Primitive::Cuboid { min, max } => [min.to_array(), max.to_array()].concat(),
        Primitive::Cylinder { r, z0, z1 } => vec![r, z0, z1],
        Primitive::Cone { r0, r1, z0, z1 } => vec![r0, r1, z0, z1],
        Primitive::Torus { major, minor } => vec![major, minor],
        Primitive::Mesh(ref m) => m.vertices().iter().flat_map(|v| v.to_array()).collect(),
    };
    (p.kind_name(), v)
}

/// Colours in the order they are written.
fn colours_of(m: &Model) -> Vec<Rgba> {
    let mut out = Vec::new();
    let mut stack = vec![m.root.expect("a root")];
    while let Some(i) = stack.pop() {
        out.extend(m.nodes[i].color);
        stack.extend(m.nodes[i].children.iter().rev());
    }
    out
}

/// The two texts give the same primitives, placed the same, within `tol`.
fn same_solids(scad: &str, csg: &str, count: usize) {
    let (a, b) = (parse(scad), parse(csg));
    let (la, lb) = (leaves(&a), leaves(&b));
    assert_eq!(la.len(), count);
    assert_eq!(lb.len(), count);
    let near =
        |x: &[f64], y: &[f64]| x.len() == y.len() && x.iter().zip(y).all(|(p, q)| (p - q).abs() < 1e-5);
    for ((pa, xa), (pb, xb)) in la.iter().zip(&lb) {
        let ((ka, va), (kb, vb)) = (params(pa), params(pb));
        assert!(ka == kb && near(&va, &vb), "{pa:?} != {pb:?}");
        assert!(near(&xa.to_cols_array(), &xb.to_cols_array()), "{xa} != {xb}");
    }
    let (ca, cb) = (colours_of(&a), colours_of(&b));
    assert!(near(&ca.concat(), &cb.concat()), "{ca:?} != {cb:?}");
}

#[test]
fn small_export_matches_its_source() {
    same_solids(SMALL_SCAD, SMALL_CSG, 4);
}

#[test]
fn bench1_export_matches_its_source() {
    same_solids(BENCH1_SCAD, BENCH1_CSG, 35);
}

#[test]
fn every_prefix_of_a_real_file_is_handled() {
    // Truncated input must give a model or an error, never a panic.
    for (i, _) in BENCH1_SCAD.char_indices().step_by(7) {
        let _ = parse_scad("t.scad", &BENCH1_SCAD[..i]);
    }
    for (i, _) in SMALL_CSG.char_indices() {
        let _ = parse_scad("t.csg", &SMALL_CSG[..i]);
    }
}

// ---------------------------------------------------------------- depth

const DEEP: usize = 200_000;

#[test]
fn deep_block_nesting_parses() {
    let text = format!("{}sphere();{}", "union() {\n".repeat(DEEP), "}".repeat(DEEP));
    let m = parse(&text);
    assert_eq!(m.nodes.len(), DEEP + 2);
    assert_eq!(leaves(&m).len(), 1);
}

#[test]
fn deep_single_child_nesting_parses() {
    let text = format!("{}sphere();", "translate([1, 0, 0]) ".repeat(DEEP));
    let m = parse(&text);
    assert_eq!(m.nodes.len(), DEEP + 2);
    let l = leaves(&m);
    assert_eq!(l[0].1.translation, DVec3::new(DEEP as f64, 0.0, 0.0));
}

#[test]
fn deep_bare_blocks_and_disabled_subtrees_parse() {
    let text = format!("{}cube();{} cube();", "{".repeat(DEEP), "}".repeat(DEEP));
    assert_eq!(leaves(&parse(&text)).len(), 2);
    let text = format!("*{}sphere();{} cube();", "union() {".repeat(DEEP), "}".repeat(DEEP));
    let m = parse(&text);
    assert_eq!((m.nodes.len(), leaves(&m).len()), (2, 1));
}

#[test]
fn deep_unclosed_nesting_is_an_error() {
    let text = "union() {".repeat(DEEP);
    let (msg, pos) = fail(&text);
    assert_eq!(pos, SourcePos::new(1, 9 * DEEP as u32 + 1));
    assert!(
        msg.contains(&format!("expected `}}` to close the `{{` at 1:{}, found end of file", 9 * DEEP)),
        "{msg}"
    );
}

#[test]
fn deep_expressions_are_limited() {
    let n = MAX_EXPR_DEPTH + 1;
    fails_at(
        &format!("sphere({}1{});", "[".repeat(n), "]".repeat(n)),
        1,
        8 + MAX_EXPR_DEPTH as u32,
        "nested too deeply",
    );
    fails_at(
        &format!("sphere({}1);", "(".repeat(100_000)),
        1,
        8 + MAX_EXPR_DEPTH as u32,
        "nested too deeply",
    );
    // Arithmetic on the deepest vectors allowed is fine; only the type is wrong.
    let deepest = format!("{}1{}", "[".repeat(MAX_EXPR_DEPTH), "]".repeat(MAX_EXPR_DEPTH));
    fails_at(
        &format!("sphere(-2 * {deepest} + {deepest});"),
        1,
        8,
        "must be a number, found a vector of length 1",
    );
    // Signs are read in a loop, not by recursion.
    assert_eq!(prim(&format!("sphere({}2);", "-".repeat(100_000))), Primitive::Sphere { r: 2.0 });
    let long_sum = format!("sphere(1{});", " + 1".repeat(100_000));
    assert_eq!(prim(&long_sum), Primitive::Sphere { r: 100_001.0 });
}

// ---------------------------------------------------------------- errors, one per class

#[test]
fn syntax_errors() {
    fails_at("sphere(1));", 1, 10, "expected `;` or `{` after `sphere(...)`, found `)`");
    fails_at("union() {\n  sphere();\n", 3, 1, "expected `}` to close the `{` at 1:9, found end of file");
    fails_at("sphere(1", 1, 9, "expected `,` or `)` in the arguments of `sphere(...)`, found end of file");
    fails_at(
        "translate([1, 2 3]) cube();",
        1,
        17,
        "expected `,` or `]` in the vector opened at 1:11, found `3`",
    );
    fails_at("cube();\n}", 2, 1, "expected a statement, found `}`");
    fails_at("sphere;", 1, 7, "expected `(` after `sphere`, found `;`");
    fails_at("# ;", 1, 3, "expected a module after the modifier, found `;`");
    fails_at("sphere(r = );", 1, 12, "expected an expression, found `)`");
    fails_at("cube() @", 1, 8, "unexpected character `@`");
    fails_at("color(\"red) cube();", 1, 7, "unterminated string");
    fails_at("sphere(1 % 2);", 1, 10, "operator `%` is not supported");
    fails_at("sphere(1 == 2);", 1, 10, "operator `==` is not supported");
    fails_at("cube([1, 2, 3][0]);", 1, 15, "indexing with `[` is not supported");
    fails_at("translate([0 : 3]) cube();", 1, 14, "ranges (`[a : b]`) are not supported");
    fails_at("sphere(1.5e);", 1, 8, "malformed number `1.5e`");
}

#[test]
fn unsupported_constructs() {
    let subset = "only the CSG subset (sphere, cube, cylinder, polyhedron, import, the torus idiom `rotate_extrude() translate([R, 0]) circle(r)`, booleans, transforms, color) is supported";
    fails_at(
        "union() {\n  hull() sphere();\n}",
        2,
        3,
        &format!("unsupported OpenSCAD construct `hull`: {subset}"),
    );
    for name in [
        "module",
        "function",
        "for",
        "if",
        "let",
        "each",
        "minkowski",
        "linear_extrude",
        "rotate_extrude",
        "surface",
        "text",
        "square",
        "circle",
        "polygon",
        "offset",
        "projection",
        "resize",
        "echo",
        "assert",
        "children",
        "include",
        "use",
    ] {
        fails_at(
            &format!("cube();\n   {name} stuff"),
            2,
            4,
            &format!("unsupported OpenSCAD construct `{name}`"),
        );
    }
    fails_at("include <MCAD/gears.scad>", 1, 1, "unsupported OpenSCAD construct `include`");
    fails_at("  gear(teeth = 12);", 1, 3, "unsupported OpenSCAD construct `gear` (a user-defined module?)");
    fails_at("translate([for (i = [0 : 2]) i]) cube();", 1, 12, "unsupported OpenSCAD construct `for`");
    fails_at("sphere(sin(30));", 1, 8, "function calls are not supported (found `sin`)");
    fails_at("sphere() cube();", 1, 10, "`sphere` cannot have children, found `cube`");
    fails_at("cube() { { sphere(); } }", 1, 12, "`cube` cannot have children, found `sphere`");
}

#[test]
fn variables_are_errors() {
    fails_at("cube();\nsphere(r = x);", 2, 12, "variables are not supported (found `x`)");
    fails_at("\n  size = 3;", 2, 3, "variables are not supported (assignment to `size`)");
    fails_at("sphere(r = $fn);", 1, 12, "variables are not supported (found `$fn`)");
    fails_at("sphere(undef);", 1, 8, "`undef` is not supported");
    fails_at("translate([1, 0, 0]) $fn = 3;", 1, 22, "expected a module, found an assignment to `$fn`");
}

#[test]
fn unknown_arguments() {
    fails_at("sphere(radius = 2);", 1, 8, "unknown argument `radius` to `sphere`: expected one of `r`, `d`");
    fails_at("union(x = 1) cube();", 1, 7, "`union` takes no arguments, found `x`");
    fails_at("sphere(1, 2);", 1, 11, "too many positional arguments to `sphere`: it takes at most 1");
    fails_at("union(1) cube();", 1, 7, "too many positional arguments to `union`: it takes at most 0");
    fails_at("cylinder(2, h = 3);", 1, 13, "argument `h` of `cylinder` is given twice");
}

#[test]
fn bad_argument_types() {
    fails_at("sphere(r = \"big\");", 1, 12, "argument `r` of `sphere` must be a number, found a string");
    fails_at(
        "cube(2, center = 1);",
        1,
        18,
        "argument `center` of `cube` must be `true` or `false`, found a number",
    );
    fails_at("cube([1, 2]);", 1, 6, "must be a number or a vector of 3 numbers, found a vector of length 2");
    fails_at("translate(1) cube();", 1, 11, "argument `v` of `translate` must be a vector of 2 or 3 numbers");
    fails_at(
        "rotate(a = [0, \"y\", 0]) cube();",
        1,
        12,
        "argument `a` of `rotate` must be a vector of 1 to 3 numbers",
    );
    fails_at(
        "multmatrix([1, 2, 3]) cube();",
        1,
        12,
        "argument `m` of `multmatrix` must be a 4x4 or 3x4 matrix",
    );
    fails_at(
        "color(true) cube();",
        1,
        7,
        "argument `c` of `color` must be a colour name or a vector of 3 or 4 numbers",
    );
    fails_at("sphere(\"a\" + 1);", 1, 12, "cannot apply `+` to a string and a number");
    fails_at(
        "cube([1, 2] + [1, 2, 3]);",
        1,
        13,
        "cannot apply `+` to vectors of different lengths (2 and 3)",
    );
    fails_at("sphere(-true);", 1, 8, "cannot apply a sign to a boolean");
    fails_at("color([2, 0, 0]) cube();", 1, 7, "colour components must be between 0 and 1, found 2");
    fails_at("color(\"red\", 1.5) cube();", 1, 14, "colour components must be between 0 and 1, found 1.5");
}

#[test]
fn non_finite_numbers() {
    fails_at("cube();\n  sphere(1e999);", 2, 10, "number `1e999` is not finite");
    fails_at("sphere(1 / 0);", 1, 10, "`1 / 0` is not a finite number");
    fails_at("sphere(1e300 * 1e300);", 1, 14, "is not a finite number");
    fails_at("sphere(-1e308 - 1e308);", 1, 15, "is not a finite number");
}

#[test]
fn zero_or_negative_sizes() {
    fails_at("cube([1, 0, 1]);", 1, 1, "box size along y must be greater than 0, found 0");
    fails_at("translate([1, 0, 0])\n  sphere(-1);", 2, 3, "sphere radius must be greater than 0, found -1");
    fails_at("sphere(d = 0);", 1, 1, "sphere radius must be greater than 0, found 0");
    fails_at("cylinder(h = -1);", 1, 1, "height must be greater than 0, found -1");
    fails_at("cylinder(r = 0);", 1, 1, "a cone needs a radius greater than 0");
    fails_at("cylinder(r1 = -1, r2 = 1);", 1, 1, "cone bottom radius must be a finite number >= 0, found -1");
    fails_at("union() {\n    scale([1, 0, 1]) cube();\n}", 2, 5, "scale must not be zero on any axis");
    fails_at("mirror([0, 0, 0]) cube();", 1, 1, "mirror normal must not be zero");
    fails_at("rotate(45, [0, 0, 0]) cube();", 1, 1, "rotation axis must not be zero");
}

#[test]
fn singular_multmatrix() {
    fails_at(
        "cube();\nmultmatrix([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1]]) cube();",
        2,
        1,
        "transform is singular",
    );
}

#[test]
fn non_affine_multmatrix() {
    fails_at(
        "  multmatrix([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]) cube();",
        1,
        3,
        "matrix is not affine: its last row must be [0, 0, 0, 1]",
    );
}

#[test]
fn unterminated_comment() {
    fails_at("sphere();\n  /* cube();\n cube();", 2, 3, "unterminated comment: `/*` is never closed by `*/`");
}

#[test]
fn unknown_colour() {
    fails_at("color(\n  \"blurple\") cube();", 2, 3, "unknown colour `blurple`");
    fails_at("color(\"#12345\") cube();", 1, 7, "unknown colour `#12345`");
    fails_at("color(\"#+f+f+f\") cube();", 1, 7, "unknown colour");
}

#[test]
fn columns_count_characters_not_bytes() {
    fails_at("/* é ü */ sphere(x);", 1, 18, "variables are not supported");
    fails_at("\t\u{feff}", 1, 2, "unexpected character");
}

// ---------------------------------------------------------------- no input panics

fn token_soup() -> impl Strategy<Value = String> {
    let tokens = prop::sample::select(vec![
        "sphere",
        "cube",
        "cylinder",
        "union",
        "difference",
        "color",
        "translate",
        "rotate",
        "multmatrix",
        "(",
        ")",
        "[",
        "]",
        "{",
        "}",
        ",",
        ";",
        "=",
        "+",
        "-",
        "*",
        "/",
        "%",
        "#",
        "!",
        "r",
        "$fn",
        "center",
        "true",
        "1",
        "0",
        "-1",
        "1e308",
        ".5",
        "\"red\"",
        "\"#ff0\"",
        "/*",
        "*/",
        "//",
        "\n",
        "\"",
        "é",
        "x",
        "[1, 2, 3]",
        "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]",
    ]);
    prop::collection::vec(tokens, 0..40).prop_map(|t| t.join(" "))
}

proptest! {
    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,60}") {
        let _ = parse_scad("fuzz.scad", &text);
    }

    #[test]
    fn token_soup_never_panics(text in token_soup()) {
        if let Ok(m) = parse_scad("fuzz.scad", &text) {
            // Every child index points into the arena, and every node but the root has one parent.
            let mut parents = vec![0usize; m.nodes.len()];
            for n in &m.nodes {
                for &c in &n.children {
                    prop_assert!(c < m.nodes.len());
                    parents[c] += 1;
                }
            }
            prop_assert_eq!(m.root, Some(0));
            prop_assert!(parents.iter().skip(1).all(|&p| p == 1), "{:?}", parents);
        }
    }
}

// --------------------------------------------------------------------- torus

/// OpenSCAD's idiom for a torus, in its written forms, reads as an exact
/// torus; the transforms around it apply as to any primitive.
#[test]
fn rotate_extrude_of_a_moved_circle_is_a_torus() {
    let torus = |major, minor| Primitive::Torus { major, minor };
    assert_eq!(prim("rotate_extrude() translate([2, 0]) circle(0.5);"), torus(2.0, 0.5));
    assert_eq!(prim("rotate_extrude() translate([2, 0, 0]) circle(r = 0.5);"), torus(2.0, 0.5));
    assert_eq!(prim("rotate_extrude($fn = 64) translate([3, 0]) circle(d = 2, $fn = 32);"), torus(3.0, 1.0));
    assert_eq!(prim("rotate_extrude(convexity = 10) translate([3, 0]) circle();"), torus(3.0, 1.0));
    assert_eq!(
        prim("rotate_extrude(angle = 360) { translate([1.5, 0]) { circle(1 / 2); } }"),
        torus(1.5, 0.5)
    );
    // OpenSCAD's own `.csg` export of the idiom.
    let csg = "rotate_extrude(angle = 360, convexity = 2, $fn = 0, $fa = 12, $fs = 2) {
	multmatrix([[1, 0, 0, 2], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {
		circle($fn = 0, $fa = 12, $fs = 2, r = 0.5);
	}
}";
    assert_eq!(prim(csg), torus(2.0, 0.5));
    // A circle on the negative side sweeps the same torus.
    assert_eq!(prim("rotate_extrude() translate([-2, 0]) circle(0.5);"), torus(2.0, 0.5));
    let at = xf("translate([1, 2, 3]) rotate([90, 0, 0]) rotate_extrude() translate([2, 0]) circle(0.5);");
    close(at.transform_point3(DVec3::ZERO), DVec3::new(1.0, 2.0, 3.0));
    close(at.transform_vector3(DVec3::Z), DVec3::new(0.0, -1.0, 0.0));
    // With modifiers and among other statements.
    let m = parse(
        "cube(); %rotate_extrude() translate([2, 0]) circle(0.5);\nrotate_extrude() translate([4, 0]) circle(1);",
    );
    assert_eq!(
        leaves(&m).iter().map(|l| l.0.clone()).collect::<Vec<_>>(),
        [cuboid([0.0; 3], [1.0; 3]), torus(4.0, 1.0)]
    );
}

/// Any other `rotate_extrude` is an error naming where it went wrong.
#[test]
fn other_rotate_extrudes_are_errors() {
    let idiom = "only the torus idiom `rotate_extrude() translate([R, 0]) circle(r);` is read";
    fails_at(
        "rotate_extrude() square(1);",
        1,
        18,
        "unsupported OpenSCAD construct `rotate_extrude` of `square`",
    );
    fails_at("rotate_extrude() circle(1);", 1, 18, idiom);
    fails_at("rotate_extrude()\n  translate([2, 0]) square(1);", 2, 21, idiom);
    fails_at("rotate_extrude() translate([2, 0]) { circle(1); cube(); }", 1, 49, "expected `}`");
    fails_at("rotate_extrude() translate([2, 1]) circle(0.5);", 1, 18, "moved along x only");
    fails_at("rotate_extrude() translate([2, 0, 1]) circle(0.5);", 1, 18, "moved along x only");
    fails_at("rotate_extrude(angle = 90) translate([2, 0]) circle(0.5);", 1, 24, "partial turn (angle = 90)");
    fails_at("rotate_extrude() #translate([2, 0]) circle(0.5);", 1, 18, idiom);
    fails_at(
        "rotate_extrude() multmatrix([[1, 0, 0, 2], [0, 2, 0, 0], [0, 0, 1, 0]]) circle(0.5);",
        1,
        18,
        "not a move along x",
    );
    fails_at("rotate_extrude() translate([2, 0]) circle(0.5)", 1, 47, "expected `;` after `circle(...)`");
    fails_at("rotate_extrude() translate([2, 0]) circle(q = 1);", 1, 43, "unknown argument `q` to `circle`");
    fails_at("rotate_extrude(scale = 2) translate([2, 0]) circle(1);", 1, 16, "unknown argument `scale`");
    fails_at("  rotate_extrude() translate([1, 0]) circle(1);", 1, 3, "horn and spindle tori");
    fails_at("rotate_extrude() translate([1, 0]) circle(2);", 1, 1, "horn and spindle tori");
    fails_at(
        "rotate_extrude() translate([2, 0]) circle(-1);",
        1,
        1,
        "torus minor radius must be greater than 0",
    );
    fails_at(
        "sphere() rotate_extrude() translate([2, 0]) circle(1);",
        1,
        10,
        "`sphere` cannot have children",
    );
    fails_at("rotate_extrude;", 1, 1, idiom);
}
