//! Deep and wide trees: models nested tens of thousands of levels deep, in
//! both formats, and a union of 100 000 primitives load, compile and answer
//! queries without recursion. These run on the test harness's own threads
//! (2 MiB of stack), so a recursive walk anywhere after parsing overflows.
//!
//! Each model is built so that its answer is known in closed form.

use glam::{DAffine3, DVec3};
use raycsg::csg::Solid;
use raycsg::error::SourcePos;
use raycsg::load::{Format, parse_model};
use raycsg::model::{BoolOp, Model, ModelNode, NodeKind, Primitive};
use raycsg::query::Class;
use raycsg::ray::Ray;

fn solid(name: &str, text: &str, format: Format) -> Solid {
    let model = parse_model(name, text, format).unwrap_or_else(|e| panic!("{name}: {e}"));
    Solid::build(&model).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The (t_in, t_out) of the ray's segments.
fn segments(solid: &Solid, origin: DVec3, dir: DVec3) -> Vec<(f64, f64)> {
    solid.segments(&Ray::new(origin, dir)).iter().map(|s| (s.t_in(), s.t_out())).collect()
}

#[track_caller]
fn assert_segments(found: &[(f64, f64)], want: &[(f64, f64)]) {
    assert_eq!(found.len(), want.len(), "segment count");
    for (i, (f, w)) in found.iter().zip(want).enumerate() {
        assert!((f.0 - w.0).abs() < 1e-7 && (f.1 - w.1).abs() < 1e-7, "segment {i}: {f:?}, expected {w:?}");
    }
}

#[track_caller]
fn assert_classes(solid: &Solid, cases: &[([f64; 3], Class)]) {
    for &(p, want) in cases {
        assert_eq!(solid.classify(DVec3::from_array(p)), want, "classify {p:?}");
    }
}

// ---------------------------------------------------------------------------
// Nested unions: 20 000 levels of RON, 100 000 of OpenSCAD

const RON_UNION_DEPTH: usize = 20_000;

/// `Union(translate: (1, 0, 0), children: [` repeated, around one ball of
/// radius 0.5: the translations add up, so the ball is at x = depth.
#[test]
fn ron_union_nested_20000_deep() {
    let mut text = String::with_capacity(RON_UNION_DEPTH * 48);
    for _ in 0..RON_UNION_DEPTH {
        text.push_str("Union(translate: (1, 0, 0), children: [\n");
    }
    text.push_str("Sphere(r: 0.5)\n");
    for _ in 0..RON_UNION_DEPTH {
        text.push_str("])\n");
    }
    let s = solid("deep-union.ron", &text, Format::Ron);
    assert_eq!(s.primitive_count(), 1);
    assert_eq!(s.model_depth(), RON_UNION_DEPTH + 1);
    assert_eq!(s.tree_depth(), 1, "one-child unions vanish");
    let x = RON_UNION_DEPTH as f64;
    assert_segments(&segments(&s, DVec3::ZERO, DVec3::X), &[(x - 0.5, x + 0.5)]);
    assert_segments(&segments(&s, DVec3::new(x, -3.0, 0.0), DVec3::Y), &[(2.5, 3.5)]);
    assert_classes(
        &s,
        &[
            ([x, 0.0, 0.0], Class::In),
            ([x + 0.5, 0.0, 0.0], Class::On),
            ([x, 0.6, 0.0], Class::Out),
            ([0.0; 3], Class::Out),
        ],
    );
}

/// A ball at every level, `Union(children: [Sphere(.., translate: (3k, 3k, 0)), Union(..)])`:
/// flattened into one union of 20 000 balls on a diagonal. (Along the
/// diagonal a ray meets all of them; see the note on cost at the end.)
#[test]
fn ron_union_of_a_ball_per_level_20000_deep() {
    let mut text = String::with_capacity(RON_UNION_DEPTH * 64);
    for k in 0..RON_UNION_DEPTH - 1 {
        text.push_str(&format!("Union(children: [Sphere(r: 1, translate: ({0}, {0}, 0)),\n", 3 * k));
    }
    text.push_str(&format!("Sphere(r: 1, translate: ({0}, {0}, 0))\n", 3 * (RON_UNION_DEPTH - 1)));
    for _ in 0..RON_UNION_DEPTH - 1 {
        text.push_str("])\n");
    }
    let s = solid("ball-per-level.ron", &text, Format::Ron);
    assert_eq!(s.primitive_count(), RON_UNION_DEPTH);
    assert_eq!(s.tree_depth(), 2, "nested unions flatten into one");
    // Ball k is at (3k, 3k, 0); ten from the far end, along the diagonal
    // from its centre: balls k .. k + 9 at distances 3√2 · j.
    let k = RON_UNION_DEPTH - 10;
    let c = 3.0 * k as f64;
    let step = 3.0 * 2f64.sqrt();
    let want: Vec<(f64, f64)> =
        (0..10).map(|j| (if j == 0 { 0.0 } else { step * j as f64 - 1.0 }, step * j as f64 + 1.0)).collect();
    assert_segments(&segments(&s, DVec3::new(c, c, 0.0), DVec3::new(1.0, 1.0, 0.0)), &want);
    assert_segments(&segments(&s, DVec3::new(c - 5.0, c, 0.0), DVec3::X), &[(4.0, 6.0)]);
    assert_segments(&segments(&s, DVec3::new(3.0, 3.0, 5.0), DVec3::NEG_Z), &[(4.0, 6.0)]);
    assert_classes(
        &s,
        &[
            ([c, c, 0.0], Class::In),
            ([c + 1.5, c, 0.0], Class::Out),
            ([c + 1.0, c, 0.0], Class::On),
            ([1.5, 1.5, 0.0], Class::Out),
        ],
    );
}

const SCAD_UNION_DEPTH: usize = 100_000;

/// `translate([1, 0, 0]) union() {` repeated 100 000 times around one ball.
#[test]
fn scad_union_nested_100000_deep() {
    let mut text = String::with_capacity(SCAD_UNION_DEPTH * 40);
    for _ in 0..SCAD_UNION_DEPTH {
        text.push_str("translate([1, 0, 0]) union() {\n");
    }
    text.push_str("sphere(r = 2);\n");
    for _ in 0..SCAD_UNION_DEPTH {
        text.push_str("}\n");
    }
    let s = solid("deep-union.scad", &text, Format::Scad);
    assert_eq!(s.primitive_count(), 1);
    assert!(s.model_depth() >= 2 * SCAD_UNION_DEPTH, "depth {}", s.model_depth());
    assert_eq!(s.tree_depth(), 1);
    let x = SCAD_UNION_DEPTH as f64;
    assert_segments(&segments(&s, DVec3::new(x, 0.0, -10.0), DVec3::Z), &[(8.0, 12.0)]);
    assert_segments(
        &segments(&s, DVec3::new(x - 5.0, 1.0, 1.0), DVec3::X),
        &[(5.0 - 2f64.sqrt(), 5.0 + 2f64.sqrt())],
    );
    assert_classes(
        &s,
        &[([x, 0.0, 0.0], Class::In), ([x, 2.0, 0.0], Class::On), ([x - 2.1, 0.0, 0.0], Class::Out)],
    );
}

/// The same nesting without the transforms, and a bare `{ }` block per
/// level as well.
#[test]
fn scad_bare_unions_and_blocks_100000_deep() {
    let mut text = String::with_capacity(SCAD_UNION_DEPTH * 14);
    for _ in 0..SCAD_UNION_DEPTH {
        text.push_str("union() { {\n");
    }
    text.push_str("cube(2, center = true);\n");
    for _ in 0..SCAD_UNION_DEPTH {
        text.push_str("} }\n");
    }
    let s = solid("bare.scad", &text, Format::Scad);
    assert_eq!(s.primitive_count(), 1);
    assert_segments(&segments(&s, DVec3::new(-3.0, 0.5, 0.5), DVec3::X), &[(2.0, 4.0)]);
    assert_classes(&s, &[([0.0; 3], Class::In), ([1.0, 0.0, 0.0], Class::On), ([1.5, 0.0, 0.0], Class::Out)]);
}

// ---------------------------------------------------------------------------
// Right-nested differences, which cannot be flattened: 10 000 levels

const DIFF_DEPTH: usize = 10_000;

/// The half-width of the `k`-th box of the difference chain.
fn half(k: usize) -> f64 {
    (DIFF_DEPTH - k) as f64
}

/// `B0 − (B1 − (B2 − ... B9999))` for boxes centred on the origin with
/// half-widths 10 000, 9 999, ..., 1. A point lies in it when the number of
/// boxes holding it is odd: the shells `h(k+1) < |x|∞ < h(k)` for even `k`.
fn check_difference_chain(s: &Solid) {
    assert_eq!(s.primitive_count(), DIFF_DEPTH);
    assert_eq!(s.tree_depth(), DIFF_DEPTH, "a right-nested difference keeps its depth");
    // Along x at y = z = 0.5, from x = -20 000: a shell every other unit,
    // and none in the innermost box, which all 10 000 boxes hold.
    let mut want = Vec::new();
    for k in (0..DIFF_DEPTH).step_by(2) {
        want.push((-half(k), -half(k + 1)));
    }
    for k in (0..DIFF_DEPTH).step_by(2).rev() {
        want.push((half(k + 1), half(k)));
    }
    let origin = -2.0 * half(0);
    let want: Vec<(f64, f64)> = want.iter().map(|&(a, b)| (a - origin, b - origin)).collect();
    assert_eq!(want.len(), DIFF_DEPTH);
    assert_segments(&segments(s, DVec3::new(origin, 0.5, 0.5), DVec3::X), &want);
    // Each query that reaches the innermost box costs time quadratic in the
    // depth (see the end of the file): unoptimized builds run one.
    if cfg!(debug_assertions) {
        return;
    }
    // Starting at the centre, up z: the shells from (1, 2) outwards.
    let up = segments(s, DVec3::new(0.5, -0.5, 0.0), DVec3::Z);
    assert_eq!(up.len(), DIFF_DEPTH / 2);
    assert_segments(&up[..2], &[(1.0, 2.0), (3.0, 4.0)]);
    // Points near the centre cost three full rays each; those near the
    // outside, one.
    assert_classes(
        s,
        &[
            ([half(0) - 0.5, 0.5, 0.5], Class::In),
            ([half(1) - 0.5, 0.5, 0.5], Class::Out),
            ([0.5, -1.5, 0.5], Class::In),
            ([0.5, 0.5, -2.5], Class::Out),
            ([half(0), 0.0, 0.0], Class::On),
            ([half(0) + 1.0, 0.0, 0.0], Class::Out),
        ],
    );
}

#[test]
fn ron_difference_right_nested_10000_deep() {
    let mut text = String::with_capacity(DIFF_DEPTH * 64);
    for k in 0..DIFF_DEPTH - 1 {
        text.push_str(&format!("Difference(children: [Box(size: {}, center: true),\n", 2.0 * half(k)));
    }
    text.push_str(&format!("Box(size: {}, center: true)\n", 2.0 * half(DIFF_DEPTH - 1)));
    for _ in 0..DIFF_DEPTH - 1 {
        text.push_str("])\n");
    }
    check_difference_chain(&solid("chain.ron", &text, Format::Ron));
}

#[test]
fn scad_difference_right_nested_10000_deep() {
    let mut text = String::with_capacity(DIFF_DEPTH * 64);
    for k in 0..DIFF_DEPTH - 1 {
        text.push_str(&format!("difference() {{ cube({}, center = true);\n", 2.0 * half(k)));
    }
    text.push_str(&format!("cube({}, center = true);\n", 2.0 * half(DIFF_DEPTH - 1)));
    for _ in 0..DIFF_DEPTH - 1 {
        text.push_str("}\n");
    }
    check_difference_chain(&solid("chain.scad", &text, Format::Scad));
}

// ---------------------------------------------------------------------------
// A wide union, built in code

/// 100 000 unit balls on a 100 × 1000 grid of spacing 3 in the plane z = 0.
#[test]
fn union_of_100000_spheres() {
    const NX: usize = 100;
    const NY: usize = 1000;
    let mut model = Model::new("grid");
    let root = model.push(ModelNode::new(NodeKind::Bool(BoolOp::Union), SourcePos::default()));
    model.root = Some(root);
    let ball = Primitive::sphere(1.0).expect("a valid radius");
    for j in 0..NY {
        for i in 0..NX {
            let mut node = ModelNode::new(NodeKind::Primitive(ball.clone()), SourcePos::default());
            node.parent_from_local =
                DAffine3::from_translation(DVec3::new(3.0 * i as f64, 3.0 * j as f64, 0.0));
            let id = model.push(node);
            model.add_child(root, id);
        }
    }
    let s = Solid::build(&model).expect("the grid builds");
    assert_eq!(s.primitive_count(), NX * NY);
    // Down through ball (37, 512).
    let (x, y) = (3.0 * 37.0, 3.0 * 512.0);
    assert_segments(&segments(&s, DVec3::new(x, y, 10.0), DVec3::NEG_Z), &[(9.0, 11.0)]);
    // Along row 999: all 100 balls.
    let row = segments(&s, DVec3::new(-5.0, 3.0 * 999.0, 0.0), DVec3::X);
    let want: Vec<(f64, f64)> = (0..NX).map(|i| (3.0 * i as f64 + 4.0, 3.0 * i as f64 + 6.0)).collect();
    assert_segments(&row, &want);
    // Between four balls, and past the last: nothing.
    assert!(segments(&s, DVec3::new(x + 1.5, y + 1.5, -10.0), DVec3::Z).is_empty());
    assert!(segments(&s, DVec3::new(3.0 * NX as f64, 0.0, 0.0), DVec3::X).is_empty());
    assert_classes(
        &s,
        &[
            ([x, y, 0.0], Class::In),
            ([x + 1.0, y, 0.0], Class::On),
            ([x + 1.5, y, 0.0], Class::Out),
            ([x, y, 1.2], Class::Out),
        ],
    );
}

// ---------------------------------------------------------------------------
// Cost
//
// Nothing above recurses, but three costs grow with the square of the size:
// a ray through n children of one union, compiling n nested unions that
// each add a child, and a ray through all n levels of the difference chain
// (about 0.8 s for 10 000 levels in a release build, ten times that
// unoptimized). The models above keep their rays off the first path where
// the answer does not need it.

/// 100 000 nested intersections, each of a ball of radius 2 + k/100 000 about
/// the origin with the next level: their intersection is the smallest ball,
/// radius 2. Flattening merges the chain into one n-ary intersection.
#[test]
fn scad_intersection_nested_100000_deep() {
    const DEPTH: usize = 100_000;
    let mut text = String::with_capacity(DEPTH * 40);
    for k in 0..DEPTH {
        text.push_str(&format!(
            "intersection() {{ sphere(r = {});\n",
            2.0 + (DEPTH - k) as f64 / DEPTH as f64
        ));
    }
    text.push_str("sphere(r = 2);\n");
    for _ in 0..DEPTH {
        text.push_str("}\n");
    }
    let s = solid("deep-intersection.scad", &text, Format::Scad);
    assert_eq!(s.primitive_count(), DEPTH + 1);
    assert!(s.tree_depth() <= 2, "the chain flattens: depth {}", s.tree_depth());
    assert_segments(&segments(&s, DVec3::new(-10.0, 0.0, 0.0), DVec3::X), &[(8.0, 12.0)]);
    assert_classes(&s, &[([0.0, 0.0, 1.9], Class::In), ([0.0, 2.05, 0.0], Class::Out)]);
}

/// A whole scene whose object nests 99 999 unions around one ball with a
/// material (100 000 nodes, the reader's cap): it loads (both passes of the
/// scene reader), compiles and renders; the ball fills the image centre.
#[test]
fn ron_scene_with_an_object_100000_deep_renders() {
    use raycsg::load::parse_scene;
    use raycsg::render::scene::Scene;
    use raycsg::render::trace::{RayCounts, Shading, Tracer};
    const DEPTH: usize = 100_000;
    let mut text = String::from(
        "Scene(camera: Camera(eye: (0, -5, 0), look_at: (0, 0, 0), fov: 30, width: 8, height: 8),\n\
         materials: {\"m\": Material(color: (1, 0, 0), ambient: 1, diffuse: 0)},\nobjects: [\n",
    );
    for _ in 1..DEPTH {
        text.push_str("Union(children: [");
    }
    text.push_str("Sphere(r: 1, material: \"m\")");
    for _ in 1..DEPTH {
        text.push_str("])");
    }
    text.push_str("])\n");
    let desc = parse_scene("deep-scene.ron", &text, Format::Ron).unwrap_or_else(|e| panic!("{e}"));
    let scene = Scene::build(desc).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(scene.objects[0].solid.model_depth(), DEPTH);
    let tracer = Tracer::new(&scene, Shading::Whitted);
    let ray = Ray::new(DVec3::new(0.0, -5.0, 0.0), DVec3::Y);
    let (color, first) = tracer.camera_ray(&ray, &mut Default::default(), &mut RayCounts::default());
    // Ambient 1 under the default ambient light (1, 1, 1): exactly the material's red.
    assert_eq!(color, DVec3::new(1.0, 0.0, 0.0));
    assert!((first.expect("the ball is hit").distance - 4.0).abs() < 1e-12);
    // One node more is refused with the cap in the message, not a crash.
    let deeper =
        text.replacen("objects: [\n", "objects: [\nUnion(children: [", 1).replacen("])\n", "])])\n", 1);
    let err = parse_scene("deeper.ron", &deeper, Format::Ron).expect_err("over the cap");
    assert!(err.to_string().contains("deeper than 100000 levels"), "{err}");
}
