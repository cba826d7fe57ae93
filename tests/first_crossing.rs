//! `Solid::first_crossing` (unions open their BVH near to far and stop once
//! their first end is settled) finds the same first crossing as the full
//! classification, on wide random trees whose unions have BVHs, on a large
//! sphere union minus cylinders, and with windows starting anywhere.

mod common;

use std::f64::consts::FRAC_PI_2;

use common::{Tree, direction, leaf_placement, node_placement, op, shape, snapped_placement, snapped_shape};
use glam::{DAffine3, DVec3};
use proptest::prelude::*;
use raycsg::bench::sphere_union;
use raycsg::csg::Solid;
use raycsg::fuzzing::check_first_crossing;
use raycsg::model::{BoolOp, Model, Primitive};
use raycsg::ray::Ray;
use raycsg::rng::Rng;

/// How far from a span end (in tolerances) a first crossing may differ:
/// that of the fuzz checks.
const MARGIN: f64 = 1e3;

/// Random trees whose booleans have up to 12 children, so that unions of 6
/// or more get a BVH.
fn wide_tree(leaf: impl Strategy<Value = Tree> + 'static) -> impl Strategy<Value = Tree> {
    leaf.prop_recursive(3, 64, 12, |inner| {
        (op(), proptest::collection::vec(inner, 1..=12), node_placement())
            .prop_map(|(op, kids, at)| Tree::Bool(op, kids, at))
    })
}

fn check(solid: &Solid, ray: &Ray, lo: f64, hi: f64, what: &dyn Fn() -> String) {
    let eps = solid.tolerance().for_ray(ray.origin);
    let full = solid.spans(ray, f64::NEG_INFINITY, f64::INFINITY);
    check_first_crossing(solid, ray, &full, lo, hi, MARGIN * eps, &|| format!("on {ray:?}\n{}", what()));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 192, ..ProptestConfig::default() })]

    #[test]
    fn first_crossing_on_wide_random_trees(
        tree in wide_tree((shape(), leaf_placement()).prop_map(|(s, p)| Tree::Leaf(s, p))),
        origin in common::vec3(-3.0..3.0),
        dirs in proptest::collection::vec(direction(), 4),
        lo in prop_oneof![Just(0.0), Just(-1.0), -2.0..4.0],
        len in prop_oneof![Just(f64::INFINITY), 0.1..6.0],
    ) {
        let solid = Solid::build(&tree.model()).expect("random trees build");
        for d in dirs {
            check(&solid, &Ray::new(origin, d), lo, lo + len, &|| format!("{tree:?}"));
        }
    }

    #[test]
    fn first_crossing_on_wide_coincident_trees(
        tree in wide_tree((snapped_shape(), snapped_placement()).prop_map(|(s, p)| Tree::Leaf(s, p))),
        origin in common::vec3(-3.0..3.0),
        axis in 0..3usize,
        lo in prop_oneof![Just(0.0), -2.0..4.0],
    ) {
        // Rays along the grid's axes run along faces and through edges.
        let solid = Solid::build(&tree.model()).expect("random trees build");
        let origin = (origin * 4.0).round() / 4.0;
        let mut d = DVec3::ZERO;
        d[axis] = 1.0;
        for dir in [d, -d] {
            check(&solid, &Ray::new(origin, dir), lo, f64::INFINITY, &|| format!("{tree:?}"));
        }
    }
}

/// `sphere_union(n)` minus three cylinders along the axes: the benchmark
/// solid, whose rays see many spheres.
fn drilled(n: usize) -> Model {
    let spheres = sphere_union(n);
    let mut cutters = Vec::new();
    for rotate in
        [DAffine3::IDENTITY, DAffine3::from_rotation_x(FRAC_PI_2), DAffine3::from_rotation_y(FRAC_PI_2)]
    {
        let c = common::leaf(
            Primitive::cylinder(3.0, 0.35, true).expect("valid cylinder"),
            rotate * DAffine3::from_translation(DVec3::new(0.1, -0.2, 0.0)),
        );
        cutters.push(c);
    }
    let mut operands = vec![&spheres];
    operands.extend(cutters.iter());
    common::combine(BoolOp::Difference, &operands)
}

#[test]
fn first_crossing_through_a_drilled_union_of_many_spheres() {
    for n in [100, 3000] {
        let solid = Solid::build(&drilled(n)).expect("builds");
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        for _ in 0..3000 {
            // From outside, from inside the cube, and along the drill holes.
            let origin = match rng.range(0.0, 3.0) as u32 {
                0 => rng.dir() * 4.0,
                1 => rng.in_box(DVec3::splat(-1.0), DVec3::ONE),
                _ => DVec3::new(0.1 + rng.range(-0.3, 0.3), -3.0, rng.range(-0.3, 0.3)),
            };
            let ray = Ray::new(origin, rng.dir());
            let lo = if rng.unit() < 0.5 { 0.0 } else { rng.range(-1.0, 3.0) };
            check(&solid, &ray, lo, f64::INFINITY, &|| format!("drilled union of {n} spheres"));
        }
    }
}

#[test]
fn first_crossing_in_a_union_of_drilled_unions() {
    // Unions with BVHs under a difference under a union with a BVH: the
    // inner stops are removed by the cutters, and the walk goes on.
    let part = drilled(200);
    let copies: Vec<Model> = (0..8)
        .map(|k| common::placed(&part, DAffine3::from_translation(DVec3::new(2.1 * f64::from(k), 0.0, 0.0))))
        .collect();
    let refs: Vec<&Model> = copies.iter().collect();
    let solid = Solid::build(&common::combine(BoolOp::Union, &refs)).expect("builds");
    let mut rng = Rng(0x2545_F491_4F6C_DD1D);
    for _ in 0..3000 {
        let origin = DVec3::new(-3.0, rng.range(-0.6, 0.6), rng.range(-0.6, 0.6));
        let ray = Ray::new(origin, DVec3::new(1.0, rng.range(-0.02, 0.02), rng.range(-0.02, 0.02)));
        check(&solid, &ray, 0.0, f64::INFINITY, &|| "a union of 8 drilled unions".into());
    }
}
