//! Answers known in closed form: volumes, coincident and touching solids,
//! tangent rays, far and tiny models, point classes. Every expected value is
//! computed here from its formula, never by asking the kernel.
//!
//! Tests that say "Regression (fixed)" pin kernel bugs these tests found,
//! each with its minimal case.

mod common;

use std::f64::consts::PI;

use common::{combine, empty, leaf, minus, placed, ray_seed, union};
use glam::{DAffine3, DVec3};
use proptest::strategy::{Strategy, ValueTree};
use proptest::test_runner::{Config, RngSeed, TestRunner};
use raycsg::csg::Solid;
use raycsg::load::{Format, parse_model};
use raycsg::model::{BoolOp, Model, Primitive};
use raycsg::query::Class;
use raycsg::ray::Ray;
use raycsg::span::SpanList;
use raycsg::transform::{rotate_axis, rotate_xyz, scale, translate};

/// Span ends may differ from their closed forms by this many model
/// tolerances. Reason: ends are exact up to rounding (a few ulps of the
/// coordinates, about 1e-15 of the model size, or of 1e6 for the far
/// models, which the tolerance's ulp floor covers); two tolerances leave
/// room for that noise and for an end that regularization moved across a
/// fused gap, and nothing more.
const END_TOLS: f64 = 2.0;

/// The relative tolerances every volume is asked for.
const VOLUME_REL_TOLS: [f64; 2] = [1e-4, 1e-6];

fn build(m: &Model) -> Solid {
    Solid::build(m).expect("the models here are regular")
}

fn solid_of(prim: Primitive, world_from_local: DAffine3) -> Solid {
    build(&leaf(prim, world_from_local))
}

fn all_spans(s: &Solid, ray: &Ray) -> SpanList {
    s.spans(ray, f64::NEG_INFINITY, f64::INFINITY)
}

/// Asserts that `ray` through `s` gives exactly the spans `expected`
/// (closed forms), within [`END_TOLS`] tolerances, and that they are regular.
#[track_caller]
fn assert_spans(s: &Solid, ray: &Ray, expected: &[(f64, f64)]) {
    let got = all_spans(s, ray);
    let eps = s.tolerance().for_ray(ray.origin);
    assert!(got.is_regular(eps), "irregular spans {:?} for {ray:?}", common::ends(&got));
    let ends = common::ends(&got);
    let tol = END_TOLS * eps;
    let same = ends.len() == expected.len()
        && ends.iter().zip(expected).all(|(a, b)| (a.0 - b.0).abs() <= tol && (a.1 - b.1).abs() <= tol);
    assert!(same, "spans {ends:?}, expected {expected:?} (within {tol:e}) for {ray:?}");
}

/// `n` deterministic random values of `strategy` (seeded by `seed`).
fn samples<S: Strategy>(strategy: S, n: usize, seed: u64) -> Vec<S::Value> {
    let config = Config { rng_seed: RngSeed::Fixed(seed), failure_persistence: None, ..Config::default() };
    let mut runner = TestRunner::new(config);
    (0..n).map(|_| strategy.new_tree(&mut runner).expect("strategies here never reject").current()).collect()
}

// ---------------------------------------------------------------------------
// Volumes
// ---------------------------------------------------------------------------

/// Asserts, for every tolerance of [`VOLUME_REL_TOLS`], that the exact
/// volume lies within the reported bound and that the bound meets the
/// request.
#[track_caller]
fn assert_volume(name: &str, s: &Solid, exact: f64) {
    for rel_tol in VOLUME_REL_TOLS {
        let v = s.volume(rel_tol);
        let err = (v.volume - exact).abs();
        assert!(
            err <= v.error_bound,
            "{name} at {rel_tol:e}: volume {} is {err:e} from the exact {exact}, beyond its bound {:e}",
            v.volume,
            v.error_bound
        );
        assert!(
            v.error_bound <= rel_tol * exact,
            "{name} at {rel_tol:e}: bound {:e} misses the request {:e} ({} rays)",
            v.error_bound,
            rel_tol * exact,
            v.rays
        );
        assert!(v.rays > 0, "{name}: no rays cast");
    }
}

/// Off the origin, so that no bound sits at a symmetric sample point.
fn offset() -> DAffine3 {
    translate(DVec3::new(0.3, -0.2, 0.45)).expect("finite")
}

#[test]
fn volume_of_a_sphere() {
    let r = 1.3;
    assert_volume("sphere", &solid_of(Primitive::sphere(r).unwrap(), offset()), 4.0 / 3.0 * PI * r * r * r);
}

#[test]
fn volume_of_a_box() {
    let size = DVec3::new(1.2, 0.7, 2.1);
    assert_volume("box", &solid_of(Primitive::cuboid(size, false).unwrap(), offset()), 1.2 * 0.7 * 2.1);
}

#[test]
fn volume_of_a_cylinder() {
    let (h, r) = (1.7, 0.6);
    assert_volume("cylinder", &solid_of(Primitive::cylinder(h, r, false).unwrap(), offset()), PI * r * r * h);
}

#[test]
fn volume_of_a_cone() {
    let (h, r) = (1.4, 0.9);
    let cone = Primitive::cone(h, r, 0.0, false).unwrap();
    assert_volume("cone", &solid_of(cone, offset()), PI * r * r * h / 3.0);
}

#[test]
fn volume_of_a_frustum() {
    let (h, r1, r2) = (1.2, 0.5, 0.9);
    let frustum = Primitive::cone(h, r1, r2, true).unwrap();
    assert_volume("frustum", &solid_of(frustum, offset()), PI * h / 3.0 * (r1 * r1 + r1 * r2 + r2 * r2));
}

/// A non-uniform scale multiplies the volume by its determinant; rotating
/// about x keeps the solid's shadow on the xy plane axis-aligned.
#[test]
fn volume_of_a_scaled_sphere_and_a_box_tilted_about_x() {
    let ellipsoid = solid_of(Primitive::sphere(1.0).unwrap(), scale(DVec3::new(1.5, 0.5, 1.2)).unwrap());
    assert_volume("ellipsoid", &ellipsoid, 4.0 / 3.0 * PI * 1.5 * 0.5 * 1.2);
    let tilted = solid_of(
        Primitive::cuboid(DVec3::new(1.2, 0.7, 2.1), false).unwrap(),
        rotate_xyz(DVec3::new(17.0, 0.0, 0.0)).unwrap(),
    );
    assert_volume("box tilted about x", &tilted, 1.2 * 0.7 * 2.1);
}

/// A cylinder of radius `r`, long enough (4r) to cross the others whole,
/// centred on the origin along `axis`.
fn long_cylinder(r: f64, axis: DVec3) -> Model {
    let along = match axis {
        a if a == DVec3::Z => DAffine3::IDENTITY,
        a if a == DVec3::X => rotate_xyz(DVec3::new(0.0, 90.0, 0.0)).unwrap(),
        _ => rotate_xyz(DVec3::new(90.0, 0.0, 0.0)).unwrap(),
    };
    leaf(Primitive::cylinder(4.0 * r, r, true).unwrap(), along)
}

/// The Steinmetz solid of two perpendicular cylinders: 16 r³ / 3.
#[test]
fn volume_of_two_perpendicular_cylinders() {
    let r = 0.75;
    let m = combine(BoolOp::Intersection, &[&long_cylinder(r, DVec3::Z), &long_cylinder(r, DVec3::Y)]);
    assert_volume("bicylinder", &build(&m), 16.0 / 3.0 * r * r * r);
}

/// The Steinmetz solid of three perpendicular cylinders: 8 (2 − √2) r³.
#[test]
fn volume_of_three_perpendicular_cylinders() {
    let r = 0.75;
    let cyls = [DVec3::Z, DVec3::X, DVec3::Y].map(|a| long_cylinder(r, a));
    let m = combine(BoolOp::Intersection, &[&cyls[0], &cyls[1], &cyls[2]]);
    assert_volume("tricylinder", &build(&m), 8.0 * (2.0 - 2f64.sqrt()) * r * r * r);
}

/// A box rotated 30° about z (the axis of the volume's rays), alone and
/// with a sphere of radius 1e-3 far off in its union (which only widens the
/// integration domain).
///
/// Regression (fixed). Before the fix: alone, the volume is 7.1e-5 (relative) below the exact one while
/// the reported bound is 1.5e-5 at `rel_tol = 1e-4`; at 1e-6 the estimate
/// does not move and the bound is 1.1e-5. With the far sphere the error is
/// 2.2e-3 against a bound of 1e-5. The spans are right: a midpoint sum of
/// the same spans on a 2000² grid is within 1.4e-10 of the exact volume.
/// Cause: rows (lines of constant y) near the box's lowest corner cross it
/// over a short x interval around x = 0 (0.046 long at y = 0.02), and the
/// row's samples (32 over the domain, plus the leaf's bounds min, middle and
/// max x: −0.35, 0.35, 1.04) all miss it, so the row is taken as empty with
/// no error. The x hints are the leaf's whole extent, not its extent in the
/// row, so "no primitive hides between samples" fails for rotated leaves.
#[test]
fn volume_bound_holds_for_a_box_rotated_about_z() {
    let size = DVec3::new(1.2, 0.7, 2.1);
    let turned =
        leaf(Primitive::cuboid(size, false).unwrap(), rotate_xyz(DVec3::new(0.0, 0.0, 30.0)).unwrap());
    assert_volume("box turned 30° about z", &build(&turned), 1.2 * 0.7 * 2.1);
    let speck = leaf(Primitive::sphere(1e-3).unwrap(), translate(DVec3::new(3.0, 3.0, 1.0)).unwrap());
    let exact = 1.2 * 0.7 * 2.1 + 4.0 / 3.0 * PI * 1e-9;
    assert_volume("box turned 30° about z, and a far speck", &build(&union(&turned, &speck)), exact);
}

/// The same with a sphere under a non-uniform scale and a rotation about z
/// (an ellipsoid whose axes are not along x and y).
///
/// Regression (fixed). Before the fix: at `rel_tol = 1e-6` the volume is off by 6.3e-7 relative with a
/// reported bound of 5.2e-9 relative (likely the same cause: rows near the
/// ellipse's y extremes cross it away from the sampled x values).
#[test]
fn volume_bound_holds_for_an_ellipsoid_turned_about_z() {
    let at = rotate_xyz(DVec3::new(0.0, 0.0, 30.0)).unwrap() * scale(DVec3::new(1.5, 0.5, 1.2)).unwrap();
    assert_volume(
        "ellipsoid",
        &solid_of(Primitive::sphere(1.0).unwrap(), at),
        4.0 / 3.0 * PI * 1.5 * 0.5 * 1.2,
    );
}

/// A cylinder rotated about all three axes.
///
/// Regression (fixed). Before the fix: at `rel_tol = 1e-6` the call casts 2.7e7 rays (seconds, against
/// milliseconds upright) and returns a bound of 4.4e-6 relative, 4.4 times
/// the request, although the estimate is within 4e-11 of the exact volume.
/// Rotated cones and frustums behave alike.
#[test]
fn volume_of_a_rotated_cylinder_meets_the_requested_tolerance() {
    let (h, r) = (1.7, 0.6);
    let at = rotate_xyz(DVec3::new(20.0, 35.0, 50.0)).unwrap();
    assert_volume(
        "rotated cylinder",
        &solid_of(Primitive::cylinder(h, r, false).unwrap(), at),
        PI * r * r * h,
    );
}

// ---------------------------------------------------------------------------
// Coincident surfaces
// ---------------------------------------------------------------------------

/// A 2 × 2 × 1.5 box with a corner at the origin, minus a cylinder of radius
/// 0.6 through its middle, exactly as tall as the box: the caps coincide.
fn drilled_box() -> (Model, f64) {
    let (h, r) = (1.5, 0.6);
    let block = leaf(Primitive::cuboid(DVec3::new(2.0, 2.0, h), false).unwrap(), DAffine3::IDENTITY);
    let hole = leaf(Primitive::cylinder(h, r, false).unwrap(), translate(DVec3::new(1.0, 1.0, 0.0)).unwrap());
    (minus(&block, &hole), 2.0 * 2.0 * h - PI * r * r * h)
}

/// Points `(x, y)` of a cross-section.
type Points = Vec<(f64, f64)>;

/// Points of the hole's cross-section, from its axis out to 0.9 of its
/// radius, and of the wall, at 1.1 of the radius.
fn hole_and_wall_points() -> (Points, Points) {
    let (mut hole, mut wall) = (Vec::new(), Vec::new());
    for k in 0..12 {
        let a = f64::from(k) * PI / 6.0 + 0.1;
        for f in [0.0, 0.3, 0.6, 0.9] {
            hole.push((1.0 + 0.6 * f * a.cos(), 1.0 + 0.6 * f * a.sin()));
        }
        wall.push((1.0 + 0.66 * a.cos(), 1.0 + 0.66 * a.sin()));
    }
    (hole, wall)
}

#[test]
fn box_minus_flush_cylinder_has_the_closed_form_volume() {
    let (m, exact) = drilled_box();
    assert_volume("drilled box", &build(&m), exact);
}

/// Rays down the hole meet no zero-thickness film at the coincident caps;
/// rays down the wall cross the whole block.
#[test]
fn box_minus_flush_cylinder_leaves_no_film() {
    let (m, _) = drilled_box();
    let s = build(&m);
    let (hole, wall) = hole_and_wall_points();
    for (x, y) in hole {
        assert_spans(&s, &Ray::new(DVec3::new(x, y, -1.0), DVec3::Z), &[]);
        assert_spans(&s, &Ray::new(DVec3::new(x, y, 3.0), DVec3::NEG_Z), &[]);
    }
    for (x, y) in wall {
        assert_spans(&s, &Ray::new(DVec3::new(x, y, -1.0), DVec3::Z), &[(1.0, 2.5)]);
    }
}

/// The same, with the drilled box rotated off the axes and moved: the caps
/// now coincide only up to rounding.
#[test]
fn rotated_box_minus_flush_cylinder_leaves_no_film() {
    let (m, _) = drilled_box();
    let world =
        translate(DVec3::new(-3.0, 5.0, 2.0)).unwrap() * rotate_xyz(DVec3::new(23.0, -41.0, 67.0)).unwrap();
    let s = build(&placed(&m, world));
    let (hole, wall) = hole_and_wall_points();
    let axis = world.transform_vector3(DVec3::Z);
    for (x, y) in hole {
        assert_spans(&s, &Ray::new(world.transform_point3(DVec3::new(x, y, -1.0)), axis), &[]);
        assert_spans(&s, &Ray::new(world.transform_point3(DVec3::new(x, y, 3.0)), -axis), &[]);
    }
    for (x, y) in wall {
        assert_spans(&s, &Ray::new(world.transform_point3(DVec3::new(x, y, -1.0)), axis), &[(1.0, 2.5)]);
    }
}

/// The seven primitives of the conformance suite.
fn every_primitive() -> Vec<(&'static str, Primitive)> {
    vec![
        ("sphere", Primitive::sphere(0.8).unwrap()),
        ("box", Primitive::cuboid(DVec3::new(1.2, 0.7, 0.4), false).unwrap()),
        ("centred box", Primitive::cuboid(DVec3::new(0.9, 1.6, 0.5), true).unwrap()),
        ("cylinder", Primitive::cylinder(1.3, 0.45, false).unwrap()),
        ("cone, apex up", Primitive::cone(1.1, 0.6, 0.0, false).unwrap()),
        ("cone, apex down", Primitive::cone(0.9, 0.0, 0.7, true).unwrap()),
        ("frustum", Primitive::cone(1.5, 0.3, 0.8, true).unwrap()),
    ]
}

/// `A − A` is empty for every primitive, placed as written, rotated by 30°
/// (about z, where sin and cos are exact, and about a skew axis), moved 1e6
/// away, and both. The subtracted copy is placed once as one transform and
/// once through nested nodes (translate, then 10°, then 20°), so that its
/// surfaces match the first copy's only up to rounding.
#[test]
fn self_difference_is_empty_for_every_primitive() {
    let skew = DVec3::new(1.0, 2.0, 3.0);
    let far = DVec3::new(1e6, -1e6, 1e6);
    let placements: [(&str, f64, DVec3, DVec3); 5] = [
        ("as written", 0.0, DVec3::Z, DVec3::ZERO),
        ("30° about z", 30.0, DVec3::Z, DVec3::ZERO),
        ("30° about a skew axis", 30.0, skew, DVec3::ZERO),
        ("moved 1e6", 0.0, DVec3::Z, far),
        ("30° about a skew axis, moved 1e6", 30.0, skew, far),
    ];
    let seeds = samples(ray_seed(), 64, 7);
    for (name, prim) in every_primitive() {
        for &(how, deg, axis, shift) in &placements {
            let whole = translate(shift).unwrap() * rotate_axis(deg, axis).unwrap();
            let a = leaf(prim.clone(), whole);
            let mut nested = placed(
                &leaf(prim.clone(), rotate_axis(deg * 2.0 / 3.0, axis).unwrap()),
                rotate_axis(deg / 3.0, axis).unwrap(),
            );
            nested = placed(&nested, translate(shift).unwrap());
            let sa = build(&a);
            let mut met = 0;
            for (copy, b) in [("the same copy", &a), ("a nested copy", &nested)] {
                let d = build(&minus(&a, b));
                for seed in &seeds {
                    let ray = seed.aim(&sa.bounds());
                    let left = all_spans(&d, &ray);
                    assert!(
                        left.is_empty(),
                        "{name} {how} minus {copy}: {:?} along {ray:?}",
                        common::ends(&left)
                    );
                    met += usize::from(!all_spans(&sa, &ray).is_empty());
                }
            }
            assert!(met >= seeds.len() / 2, "{name} {how}: only {met} rays met the primitive");
        }
    }
}

/// Two unit cubes sharing the face x = 1.
fn twin_cubes() -> Model {
    let cube = Primitive::cuboid(DVec3::ONE, false).unwrap();
    union(&leaf(cube.clone(), DAffine3::IDENTITY), &leaf(cube, translate(DVec3::X).unwrap()))
}

/// Where a ray `o + t d` is inside the box `[0, 2] × [0, 1] × [0, 1]`: the
/// slab method, written out.
fn twin_cubes_span(o: DVec3, d: DVec3) -> (f64, f64) {
    let (lo, hi) = (DVec3::ZERO, DVec3::new(2.0, 1.0, 1.0));
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for i in 0..3 {
        let (a, b) = ((lo[i] - o[i]) / d[i], (hi[i] - o[i]) / d[i]);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t0, t1)
}

/// Rays through the shared face (in the cubes' frame): along x, and
/// oblique ones through random points of the face's inner part.
fn rays_through_shared_face() -> Vec<(DVec3, DVec3)> {
    let mut rays = Vec::new();
    for &(y, z) in &[(0.5, 0.5), (0.1, 0.9), (0.73, 0.21), (0.999, 0.001)] {
        rays.push((DVec3::new(-1.0, y, z), DVec3::X));
        rays.push((DVec3::new(3.0, y, z), DVec3::NEG_X));
    }
    let face = (0.05..0.95f64, 0.05..0.95f64);
    for ((y, z), d) in samples((face, common::unit()), 32, 11) {
        // Lean at most about 60° off the face normal, so that the ray
        // crosses the face clearly.
        let d = if d.x.abs() < 0.5 { DVec3::new(0.5f64.copysign(d.x), d.y, d.z).normalize() } else { d };
        rays.push((DVec3::new(1.0, y, z) - d * 4.0, d));
    }
    rays
}

#[test]
fn union_of_boxes_sharing_a_face_is_one_span() {
    let s = build(&twin_cubes());
    for (o, d) in rays_through_shared_face() {
        let (t0, t1) = twin_cubes_span(o, d);
        assert_spans(&s, &Ray::new(o, d), &[(t0, t1)]);
    }
}

#[test]
fn rotated_union_of_boxes_sharing_a_face_is_one_span() {
    let world =
        translate(DVec3::new(2.0, -1.0, 0.5)).unwrap() * rotate_xyz(DVec3::new(31.0, 47.0, -12.0)).unwrap();
    let s = build(&placed(&twin_cubes(), world));
    for (o, d) in rays_through_shared_face() {
        let (t0, t1) = twin_cubes_span(o, d);
        let ray = Ray::new(world.transform_point3(o), world.transform_vector3(d));
        assert_spans(&s, &ray, &[(t0, t1)]);
    }
}

// ---------------------------------------------------------------------------
// Touching and tangent
// ---------------------------------------------------------------------------

/// Spheres of radius `r` centred at `c` and `c + 2 r u`: externally
/// tangent at `c + r u`.
fn touching_spheres(r: f64, c: DVec3, u: DVec3) -> Model {
    let ball = Primitive::sphere(r).unwrap();
    union(&leaf(ball.clone(), translate(c).unwrap()), &leaf(ball, translate(c + u * (2.0 * r)).unwrap()))
}

/// Touching pairs: centre, line of centres, radius. Two along axes, one
/// along a skew line.
fn touching_pairs() -> [(DVec3, DVec3, f64); 3] {
    [
        (DVec3::ZERO, DVec3::X, 1.0),
        (DVec3::new(0.25, -0.5, 1.0), DVec3::NEG_Z, 0.5),
        (DVec3::new(0.3, 0.1, -0.2), DVec3::new(1.0, 2.0, 3.0).normalize(), 0.7),
    ]
}

/// Along the line of centres, the two chords `[a, c]` and `[c, b]` meet at
/// the contact point with a gap of zero, so regularization fuses them into
/// one span `[a, b]`.
#[test]
fn touching_spheres_fuse_along_the_line_of_centres() {
    for (c, u, r) in touching_pairs() {
        let s = build(&touching_spheres(r, c, u));
        let back = 3.0;
        let ray = Ray::new(c - u * back, u);
        assert_spans(&s, &ray, &[(back - r, back + 3.0 * r)]);
    }
}

/// The contact point of two touching spheres is on the boundary of their
/// union (every neighbourhood of it holds outside points), so it is `On`.
///
/// Regression (fixed). Before the fix: `classify` gives `Out` for the pairs along axes and `In` for the
/// skew pair. It finds `On` only through span ends near the point on its
/// three axis rays, and here there are none: an axis ray along the line of
/// centres, or any axis ray when the line is skew, crosses both spheres,
/// and their chords meet at the point with a gap of zero, so they are
/// fused and the ends vanish; axis rays perpendicular to the line are
/// tangent to both and have no span. The votes then say `In` (three fused
/// spans) or `Out` (one of three).
#[test]
fn contact_point_of_touching_spheres_is_on() {
    let got: Vec<Class> = touching_pairs()
        .iter()
        .map(|&(c, u, r)| build(&touching_spheres(r, c, u)).classify(c + u * r))
        .collect();
    assert_eq!(got, [Class::On; 3], "classes of the contact points of {:?}", touching_pairs());
}

/// Off the line of centres by `δ`, the chords end at `x = ±√(r² − δ²)` from
/// their centres, leaving a gap of `2 (r − √(r² − δ²)) ≈ δ² / r` at the
/// contact: two spans when that gap is well above the tolerance, one when
/// it is well below.
#[test]
fn touching_spheres_off_the_line_of_centres() {
    let r = 1.0;
    let s = build(&touching_spheres(r, DVec3::ZERO, DVec3::X));
    let tol = s.tolerance().linear;
    for delta in [1e-3, 1e-2, 0.3] {
        let half = (r * r - delta * delta).sqrt();
        let gap = 2.0 * (r - half);
        assert!(gap > 100.0 * tol, "the gap {gap:e} is resolvable");
        let ray = Ray::new(DVec3::new(-3.0, delta, 0.0), DVec3::X);
        assert_spans(&s, &ray, &[(3.0 - half, 3.0 + half), (5.0 - half, 5.0 + half)]);
    }
    for delta in [1e-6, 1e-5] {
        let half = (r * r - delta * delta).sqrt();
        assert!(2.0 * (r - half) < 0.1 * tol, "the gap is below the tolerance");
        let ray = Ray::new(DVec3::new(-3.0, 0.0, delta), DVec3::X);
        assert_spans(&s, &ray, &[(3.0 - half, 5.0 + half)]);
    }
}

/// Rays exactly tangent to a sphere (at distance r from its centre, with
/// every coordinate exact) touch it at one point: no span.
#[test]
fn tangent_ray_has_no_span() {
    for (r, c) in [(1.0, DVec3::ZERO), (0.75, DVec3::new(2.0, -1.5, 0.5)), (3.0, DVec3::new(0.0, 0.0, 1e3))] {
        let s = solid_of(Primitive::sphere(r).unwrap(), translate(c).unwrap());
        for (o, d) in [
            (DVec3::new(-5.0, r, 0.0), DVec3::X),
            (DVec3::new(0.0, -r, 7.0), DVec3::NEG_Z),
            (DVec3::new(r, 4.0, 0.0), DVec3::NEG_Y),
            (DVec3::new(-4.0, -4.0, r), DVec3::new(1.0, 1.0, 0.0)),
        ] {
            assert_spans(&s, &Ray::new(c + o, d), &[]);
        }
    }
}

/// A ray `r (1 − 1e-9)` from the centre cuts a chord of length
/// `2 √(r² − y²) ≈ 2 r √(2e-9)`: tiny (about 9e-5 r) but far longer than
/// the tolerance (3.5e-9 r), so it is present. Just outside, at
/// `r (1 + 1e-9)`, there is nothing.
#[test]
fn ray_just_inside_tangent_has_a_tiny_span() {
    for r in [1.0, 0.3, 20.0] {
        let s = solid_of(Primitive::sphere(r).unwrap(), DAffine3::IDENTITY);
        let y = r * (1.0 - 1e-9);
        // r − y is exact (Sterbenz), so the half chord is accurate.
        let half = ((r - y) * (r + y)).sqrt();
        assert!((2.0 * half / (2.0 * r * 2e-9f64.sqrt()) - 1.0).abs() < 1e-6, "closed forms agree");
        let list = all_spans(&s, &Ray::new(DVec3::new(-3.0 * r, y, 0.0), DVec3::X));
        let ends = common::ends(&list);
        assert_eq!(ends.len(), 1, "r = {r}: expected one span, got {ends:?}");
        let len = ends[0].1 - ends[0].0;
        assert!((len / (2.0 * half) - 1.0).abs() < 1e-6, "r = {r}: chord {len:e}, expected {:e}", 2.0 * half);
        assert!(
            ((ends[0].0 + ends[0].1) / 2.0 - 3.0 * r).abs() < 1e-12 * r,
            "r = {r}: chord centred at {ends:?}"
        );
        let outside = Ray::new(DVec3::new(-3.0 * r, r * (1.0 + 1e-9), 0.0), DVec3::X);
        assert_spans(&s, &outside, &[]);
    }
}

/// A ray tangent to a unit sphere, turned by a rotation whose matrix is
/// rounded: it is tangent to rounding (about 1e-16 off), and must give no
/// span, like the exact tangent rays above.
///
/// Regression (fixed). Before the fix: for 43 of these 200 angles the kernel returns a span of length
/// 2.98e-8, 8.6 times the tolerance (3.46e-9); the first is 4.77° (about
/// the axis (1, 2, 3)), with span (2.999999985098839, 3.000000014901161).
/// The span is exact for the rounded ray, which dips 1.1e-16 into the
/// sphere; but a chord of depth δ is `2 √(2 r δ)` long, so rounding noise
/// of one ulp makes a chord far above the tolerance, and regularization,
/// which drops spans by length only, keeps it.
#[test]
fn tangent_ray_in_general_position_has_no_span() {
    let s = solid_of(Primitive::sphere(1.0).unwrap(), DAffine3::IDENTITY);
    let mut found = Vec::new();
    for k in 0..200 {
        let deg = 3.0 + 1.77 * f64::from(k);
        let turn = rotate_axis(deg, DVec3::new(1.0, 2.0, 3.0)).unwrap();
        let ray =
            Ray::new(turn.transform_point3(DVec3::new(-3.0, 1.0, 0.0)), turn.transform_vector3(DVec3::X));
        let list = all_spans(&s, &ray);
        if !list.is_empty() {
            found.push((deg, common::ends(&list)));
        }
    }
    assert!(found.is_empty(), "{} tangent rays got spans, first {:?}", found.len(), found.first());
}

/// A ray in the plane of a face of a unit cube: the kernel counts the
/// closed face as inside, so the span is the face's chord [1, 2]. Rotate
/// cube and ray together by a rounded rotation and the ray lies in the
/// face only up to rounding; the span must not change.
///
/// Regression (fixed). Before the fix: over 40 angles about the axis (1, 2, 3), 28 give [1, 2], 10 give
/// nothing, and 2 give part of the chord: at 44.2° the span is
/// (1.6667, 2.0), at 341.8° it is (1.0, 1.0909). In the local frame the
/// ray's direction is off the face by about 1e-17 and its origin by about
/// as much, so it crosses the face plane at an arbitrary t, and
/// `clip_slab` only treats an exactly zero direction as parallel.
#[test]
fn ray_in_a_rotated_face_plane_keeps_its_span() {
    let cube = Primitive::cuboid(DVec3::ONE, false).unwrap();
    let upright = solid_of(cube.clone(), DAffine3::IDENTITY);
    assert_spans(&upright, &Ray::new(DVec3::new(-1.0, 0.0, 0.5), DVec3::X), &[(1.0, 2.0)]);
    let mut wrong = Vec::new();
    for k in 0..40 {
        let deg = 7.0 + 9.3 * f64::from(k);
        let turn = rotate_axis(deg, DVec3::new(1.0, 2.0, 3.0)).unwrap();
        let s = solid_of(cube.clone(), turn);
        let ray =
            Ray::new(turn.transform_point3(DVec3::new(-1.0, 0.0, 0.5)), turn.transform_vector3(DVec3::X));
        let ends = common::ends(&all_spans(&s, &ray));
        let tol = END_TOLS * s.tolerance().linear;
        if !(ends.len() == 1 && (ends[0].0 - 1.0).abs() <= tol && (ends[0].1 - 2.0).abs() <= tol) {
            wrong.push((deg, ends));
        }
    }
    assert!(wrong.is_empty(), "{} of 40 rotations changed the span: {wrong:?}", wrong.len());
}

// ---------------------------------------------------------------------------
// Far and small
// ---------------------------------------------------------------------------

/// A drilled, rounded block (the RON reader's documentation example).
const BLOCK: &str = r#"
Difference(
    children: [
        Intersection(children: [Box(size: 2, center: true), Sphere(r: 1.3)]),
        Cylinder(h: 3, r: 0.5, center: true),
        Cylinder(h: 3, r: 0.5, center: true, rotate: (90, 0, 0)),
    ],
    rotate: (0, 0, 30),
    translate: (0, 0, 1),
)
"#;

/// The block scaled by 1e-4 and moved 1e6 away gives the same spans mapped
/// the same way: every t scales by 1e-4 (to the far model's tolerance,
/// which its 64-ulp floor sets at 1.4e-8).
#[test]
fn far_and_small_model_gives_the_same_spans() {
    let block = parse_model("block.ron", BLOCK, Format::Ron).expect("the example parses");
    let k = 1e-4;
    let world = translate(DVec3::new(1e6, -1e6, 1e6)).unwrap() * scale(DVec3::splat(k)).unwrap();
    let (near, far) = (build(&block), build(&placed(&block, world)));
    assert!(far.tolerance().linear > 1e-8, "the far model's tolerance is its ulp floor");
    let mut met = 0;
    for seed in samples(ray_seed(), 256, 3) {
        let ray = seed.aim(&near.bounds());
        let moved = Ray::new(world.transform_point3(ray.origin), world.transform_vector3(ray.dir));
        let (a, b) = (all_spans(&near, &ray), all_spans(&far, &moved));
        assert!(
            b.is_regular(far.tolerance().for_ray(moved.origin)),
            "irregular far spans {:?}",
            common::ends(&b)
        );
        let tol = END_TOLS * far.tolerance().for_ray(moved.origin);
        if let Err(e) = common::same_spans(&b, &a, |t| t * k, tol) {
            panic!("{e}\nfor {ray:?}");
        }
        met += usize::from(!a.is_empty());
    }
    assert!(met >= 64, "only {met} rays met the block");
}

/// A unit sphere moved 1e6 away along each axis: a ray through its centre
/// gives the diameter, to the tolerance the ulp floor gives.
#[test]
fn far_sphere_gives_its_diameter() {
    let c = DVec3::new(1e6, 2e6, -3e6);
    let s = solid_of(Primitive::sphere(1.0).unwrap(), translate(c).unwrap());
    for d in [DVec3::X, DVec3::NEG_Y, DVec3::new(1.0, -2.0, 2.0) / 3.0] {
        assert_spans(&s, &Ray::new(c - d * 10.0, d), &[(9.0, 11.0)]);
    }
}

// ---------------------------------------------------------------------------
// Point classes
// ---------------------------------------------------------------------------

/// Unit directions: the axes, a diagonal and two skew ones.
fn directions() -> Vec<DVec3> {
    let mut v = vec![DVec3::X, DVec3::NEG_Y, DVec3::Z, DVec3::new(1.0, 1.0, 1.0).normalize()];
    v.push(DVec3::new(0.2, -0.7, 0.4).normalize());
    v.push(DVec3::new(-3.0, 1.0, 2.0).normalize());
    v
}

#[test]
fn sphere_classifies_centre_surface_and_far_points() {
    let (r, c) = (1.5, DVec3::new(0.25, -0.5, 0.75));
    let s = solid_of(Primitive::sphere(r).unwrap(), translate(c).unwrap());
    assert_eq!(s.classify(c), Class::In, "centre");
    for u in directions() {
        assert_eq!(s.classify(c + u * (0.5 * r)), Class::In, "halfway out along {u}");
        assert_eq!(s.classify(c + u * r), Class::On, "surface along {u}");
        assert_eq!(s.classify(c + u * (2.0 * r)), Class::Out, "2r out along {u}");
    }
}

#[test]
fn box_classifies_centre_faces_edges_corners_and_far_points() {
    let size = DVec3::new(2.0, 1.0, 0.5);
    let s = solid_of(Primitive::cuboid(size, true).unwrap(), DAffine3::IDENTITY);
    let h = size / 2.0;
    assert_eq!(s.classify(DVec3::ZERO), Class::In, "centre");
    for sign in [-1.0, 1.0] {
        for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
            assert_eq!(s.classify(axis * h * sign), Class::On, "face centre {}", axis * h * sign);
            assert_eq!(s.classify(axis * h * sign * 2.0), Class::Out, "beyond face {}", axis * h * sign);
            assert_eq!(s.classify(axis * h * sign * 0.5), Class::In, "inside face {}", axis * h * sign);
        }
    }
    for corner in [DVec3::new(1.0, 1.0, 1.0), DVec3::new(-1.0, 1.0, -1.0), DVec3::new(1.0, -1.0, 1.0)] {
        assert_eq!(s.classify(corner * h), Class::On, "corner {}", corner * h);
        assert_eq!(s.classify(DVec3::new(corner.x, corner.y, 0.0) * h), Class::On, "edge {}", corner * h);
        assert_eq!(s.classify(corner * h * 1.1), Class::Out, "past corner {}", corner * h);
    }
}

#[test]
fn cylinder_classifies_axis_rim_and_side_points() {
    let (h, r) = (2.0, 0.5);
    let s = solid_of(Primitive::cylinder(h, r, false).unwrap(), DAffine3::IDENTITY);
    for z in [0.25, 1.0, 1.75] {
        assert_eq!(s.classify(DVec3::new(0.0, 0.0, z)), Class::In, "axis at z = {z}");
    }
    for a in [0.0, 1.0, 2.5, 4.0] {
        let rim = DVec3::new(r * f64::cos(a), r * f64::sin(a), 0.0);
        assert_eq!(s.classify(rim), Class::On, "bottom rim {rim}");
        assert_eq!(s.classify(rim + DVec3::Z * h), Class::On, "top rim");
        assert_eq!(s.classify(rim + DVec3::Z * 1.0), Class::On, "side");
        assert_eq!(s.classify(rim * 2.0 + DVec3::Z), Class::Out, "outside the side");
    }
    assert_eq!(s.classify(DVec3::new(0.0, 0.0, 0.0)), Class::On, "bottom centre");
    assert_eq!(s.classify(DVec3::new(0.0, 0.0, -0.5)), Class::Out, "below");
    assert_eq!(s.classify(DVec3::new(0.0, 0.0, 2.5)), Class::Out, "above");
}

/// The empty model classifies everything outside and has no volume.
#[test]
fn empty_model_has_nothing() {
    let s = build(&empty());
    assert!(s.is_empty());
    assert_eq!(s.classify(DVec3::ZERO), Class::Out);
    assert_eq!(s.volume(1e-6).volume, 0.0);
    assert!(all_spans(&s, &Ray::new(DVec3::ZERO, DVec3::X)).is_empty());
}

/// The volume of a cube of side 2 cut by a concentric ball of radius 1.3:
/// the ball minus six caps of height 0.3 (the caps do not meet, since the
/// ball does not reach the cube's edges at distance √2).
fn rounded_cube_volume() -> f64 {
    let (r, h) = (1.3f64, 0.3f64);
    4.0 / 3.0 * PI * r.powi(3) - 6.0 * PI * h * h * (3.0 * r - h) / 3.0
}

fn rounded_cube(rotate: &str) -> Solid {
    let text = format!("rotate([{rotate}]) intersection() {{ cube(2, center = true); sphere(r = 1.3); }}");
    Solid::build(&parse_model("rounded.scad", &text, Format::Scad).unwrap()).unwrap()
}

/// Regression (fixed). Before the fix, turned 30° about z (the rays' axis),
/// the rounded cube came out 5.5e-5 below the exact volume with a bound of
/// 5e-8: rows near the cube's corners met the intersection over a short x
/// interval that no primitive's spine point fell in. Rays across each row now
/// find where the solid is.
#[test]
fn volume_of_a_rounded_cube_turned_about_the_ray_axis() {
    assert_volume("rounded cube turned 30° about z", &rounded_cube("0, 0, 30"), rounded_cube_volume());
    assert_volume("rounded cube upright", &rounded_cube("0, 0, 0"), rounded_cube_volume());
}

/// Regression (fixed). Before the fix: turned about a general axis, the
/// rounded cube came out 4.4e-7 (6e-8 relative) below the exact volume, with
/// a bound of 5.3e-8 at `rel_tol = 1e-6`: rows near the solid's extreme y
/// met a cross-section too small for any hint. Climbing to the solid's own
/// extreme points in y now supplies lines inside those tips.
#[test]
fn volume_of_a_rounded_cube_turned_about_a_general_axis() {
    assert_volume("rounded cube turned (17, 29, 41)", &rounded_cube("17, 29, 41"), rounded_cube_volume());
}

/// Points within the tolerance of a cone's apex or a box's corner, outside
/// the solid, are `on`, although no axis ray through them meets the solid
/// (or meets it over less than the tolerance). Slightly farther, `out`.
/// Regression (fixed): a point 2.4e-9 from an apex, with a tolerance of
/// 6e-9, classified `out`.
#[test]
fn points_near_an_apex_or_a_corner_are_on() {
    let cone =
        Solid::build(&parse_model("apex.ron", "Cone(h: 1, r1: 1, r2: 0)", Format::Ron).unwrap()).unwrap();
    let tol = cone.tolerance().linear;
    let apex = DVec3::new(0.0, 0.0, 1.0);
    assert_eq!(cone.classify(apex + DVec3::Z * (0.5 * tol)), Class::On);
    assert_eq!(cone.classify(apex + DVec3::Z * (10.0 * tol)), Class::Out);
    let cube = Solid::build(&parse_model("corner.ron", "Box(size: 1)", Format::Ron).unwrap()).unwrap();
    let tol = cube.tolerance().linear;
    // Along the diagonal, the distance to the corner is √3 times the offset.
    let off = |k: f64| DVec3::ONE + DVec3::ONE * (k * tol / 3f64.sqrt());
    assert_eq!(cube.classify(off(0.5)), Class::On);
    assert_eq!(cube.classify(off(10.0)), Class::Out);
}

// ---------------------------------------------------------------------------
// The torus
// ---------------------------------------------------------------------------

/// The volume of the part of a torus (R, r) with `a <= z <= b`: each slice
/// is an annulus of area `4πR √(r² − z²)`, integrated in closed form.
fn torus_slab_volume(big: f64, r: f64, a: f64, b: f64) -> f64 {
    let f = |z: f64| 0.5 * (z * (r * r - z * z).max(0.0).sqrt() + r * r * (z / r).clamp(-1.0, 1.0).asin());
    4.0 * PI * big * (f(b) - f(a))
}

/// A torus tilted off every axis and moved, so that no feature sits on a
/// sample grid.
fn tilted() -> DAffine3 {
    translate(DVec3::new(0.3, -0.2, 0.45)).unwrap() * rotate_xyz(DVec3::new(20.0, 35.0, 10.0)).unwrap()
}

#[test]
fn torus_volume_is_two_pi_squared_r_r_squared() {
    let (big, r) = (1.3, 0.4);
    let exact = 2.0 * PI * PI * big * r * r;
    // The slab formula over the whole height is the same number.
    assert!((torus_slab_volume(big, r, -r, r) - exact).abs() <= 1e-14 * exact);
    for (how, at) in [("as written", offset()), ("tilted", tilted())] {
        let s = solid_of(Primitive::torus(big, r).unwrap(), at);
        let start = std::time::Instant::now();
        assert_volume(&format!("torus {how}"), &s, exact);
        println!("torus {how}: volume at 1e-4 and 1e-6 in {:.2} s", start.elapsed().as_secs_f64());
    }
    // A thin ring: the tube is 1/20 of the major radius.
    let thin = solid_of(Primitive::torus(2.0, 0.1).unwrap(), tilted());
    assert_volume("thin torus", &thin, 2.0 * PI * PI * 2.0 * 0.01);
}

/// A torus minus a box that removes everything above z = h: the slab of
/// the torus below h, as written and tilted.
#[test]
fn torus_minus_a_box_has_the_closed_form_volume() {
    let (big, r, h) = (1.3, 0.4, 0.15);
    let exact = torus_slab_volume(big, r, -r, h);
    let ring = leaf(Primitive::torus(big, r).unwrap(), DAffine3::IDENTITY);
    let lid = leaf(
        Primitive::cuboid(DVec3::new(4.0, 4.0, 1.0), false).unwrap(),
        translate(DVec3::new(-2.0, -2.0, h)).unwrap(),
    );
    let cut = minus(&ring, &lid);
    for (how, at) in [("as written", offset()), ("tilted", tilted())] {
        let s = build(&placed(&cut, at));
        let start = std::time::Instant::now();
        assert_volume(&format!("torus minus box {how}"), &s, exact);
        println!("torus minus box {how}: volume at 1e-4 and 1e-6 in {:.2} s", start.elapsed().as_secs_f64());
    }
}

/// Points classified against the closed-form distance to the tube: on the
/// centre circle and 0.99 r from it `in`, at 1.01 r and in the hole `out`,
/// on the surface `on`; with the box cut, above the cut `out` and on the
/// cut face `on`.
#[test]
fn torus_points_classify_by_their_distance_to_the_tube() {
    let (big, r, h) = (1.3, 0.4, 0.15);
    let ring = leaf(Primitive::torus(big, r).unwrap(), DAffine3::IDENTITY);
    let lid = leaf(
        Primitive::cuboid(DVec3::new(4.0, 4.0, 1.0), false).unwrap(),
        translate(DVec3::new(-2.0, -2.0, h)).unwrap(),
    );
    let at = tilted();
    let (whole, cut) = (build(&placed(&ring, at)), build(&placed(&minus(&ring, &lid), at)));
    // The point at angle `a` around the axis, `d` from the centre circle in
    // the direction at angle `b` in the tube's section.
    let point = |a: f64, b: f64, d: f64| {
        let rho = big + d * b.cos();
        DVec3::new(rho * a.cos(), rho * a.sin(), d * b.sin())
    };
    let mut checked = 0;
    for i in 0..12 {
        let a = f64::from(i) * PI / 6.0 + 0.05;
        assert_eq!(
            whole.classify(at.transform_point3(DVec3::new(0.3 * a.cos(), 0.3 * a.sin(), 0.0))),
            Class::Out
        );
        for j in 0..8 {
            let b = f64::from(j) * PI / 4.0 + 0.1;
            for (d, want) in [(0.0, Class::In), (0.99 * r, Class::In), (r, Class::On), (1.01 * r, Class::Out)]
            {
                let p = point(a, b, d);
                assert_eq!(whole.classify(at.transform_point3(p)), want, "torus at {p}");
                let want_cut = match (want, p.z) {
                    (Class::In, z) if z > h + 1e-6 => Class::Out,
                    (Class::On, z) if z > h => Class::Out,
                    (w, _) => w,
                };
                if (p.z - h).abs() > 1e-6 {
                    assert_eq!(cut.classify(at.transform_point3(p)), want_cut, "cut torus at {p}");
                }
                checked += 1;
            }
        }
        // On the cut face, inside the tube's section there.
        let w = (r * r - h * h).sqrt();
        let face = DVec3::new((big + 0.5 * w) * a.cos(), (big + 0.5 * w) * a.sin(), h);
        assert_eq!(cut.classify(at.transform_point3(face)), Class::On, "on the cut at {face}");
    }
    assert_eq!(checked, 12 * 8 * 4);
}
