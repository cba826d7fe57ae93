//! One conformance suite, stamped on every primitive by [`conformance!`]:
//! each primitive as written, and under random transforms with a mirror and
//! a non-uniform scale, is checked along random rays against its closed-form
//! signed distance (written here, independently of the kernel).
//!
//! What the suite asserts:
//! * spans are regular (sorted, disjoint, longer than the tolerance), and
//!   there is at most one, since every primitive but the torus is convex
//!   (a torus: two at most);
//! * span ends lie on the surface;
//! * entry normals face the ray, exit normals point along it;
//! * span midpoints classify `In`, points just outside the span ends `Out`;
//! * sampled along the ray, points clearly inside lie in a span and points
//!   clearly outside do not;
//! * points far outside the bounds classify `Out`, and rays leaving from
//!   them find nothing.

mod common;

use std::cell::Cell;

use common::{Placement, RaySeed, Shape, check, ray_seed, unit, vec3};
use glam::{DAffine3, DVec3};
use proptest::prelude::*;
use raycsg::csg::Solid;
use raycsg::query::Class;
use raycsg::ray::Ray;

/// Points are stepped this many model tolerances outside a span end before
/// being classified. Reason: ten tolerances is clear of the `On` band (one
/// tolerance along the normal, `√3` along an axis ray) for any ray that is
/// not grazing, and still local to the end it tests.
const STEP_TOLS: f64 = 10.0;

/// A point is "clearly" inside or outside when the closed-form distance
/// bound puts it this many tolerances from the surface. Reason: `classify`
/// answers `On` only for span ends within `√3` tolerances of the point along
/// an axis ray, so a point farther than that from the surface must get a
/// definite answer.
const CLEAR_TOLS: f64 = 2.0;

/// A span end may lie this many tolerances off the closed-form surface.
/// Reason: ends are exact up to rounding (about 1e-15 of the model size),
/// and a point within one tolerance of the surface is on it by the kernel's
/// own definition.
const ON_SURFACE_TOLS: f64 = 1.0;

/// Cases per property and placement; each casts [`RAYS`] rays.
const CASES: u32 = 64;
/// Rays per case.
const RAYS: usize = 8;

/// A random transform with every ingredient the conformance suite must
/// survive: a non-uniform scale (0.4..2.5 per axis), a mirror, any rotation
/// and a translation within ±3.
fn twisted() -> impl Strategy<Value = Placement> {
    (vec3(0.4..2.5), unit(), vec3(0.0..360.0), vec3(-3.0..3.0))
        .prop_map(|(scale, n, rotate, translate)| Placement { scale, mirror: Some(n), rotate, translate })
}

/// How a primitive is placed in a case.
#[derive(Clone, Copy, Debug)]
enum Placing {
    /// As written: no transform.
    Plain,
    /// Under a random [`twisted`] transform.
    Twisted,
}

fn placements(placing: Placing) -> BoxedStrategy<Placement> {
    match placing {
        Placing::Plain => Just(Placement::IDENTITY).boxed(),
        Placing::Twisted => twisted().boxed(),
    }
}

/// A primitive placed in the world, with what the checks need.
struct Subject {
    shape: Shape,
    solid: Solid,
    local_from_world: DAffine3,
    /// The least and greatest stretch of `world_from_local`: a local
    /// distance `d` is a world distance in `[d · stretch.0, d · stretch.1]`.
    stretch: (f64, f64),
    tol: f64,
}

impl Subject {
    fn new(shape: Shape, at: &Placement) -> Self {
        let world_from_local = at.parent_from_local();
        let solid =
            Solid::build(&common::leaf(shape.primitive(), world_from_local)).expect("placements are regular");
        // Rotations and mirrors keep lengths, so the scale alone stretches;
        // the margin covers the rounding of the composed matrix.
        let s = at.scale.abs();
        let stretch = (s.min_element() * (1.0 - 1e-12), s.max_element() * (1.0 + 1e-12));
        let tol = solid.tolerance().linear;
        Self { shape, solid, local_from_world: world_from_local.inverse(), stretch, tol }
    }

    /// The signed distance of world point `p` to the surface, as an
    /// interval `[lo, hi]` from the exact local distance.
    fn distance(&self, p: DVec3) -> (f64, f64) {
        let d = self.shape.signed_distance(self.local_from_world.transform_point3(p));
        if d >= 0.0 {
            (d * self.stretch.0, d * self.stretch.1)
        } else {
            (d * self.stretch.1, d * self.stretch.0)
        }
    }

    /// Whether world point `p` is clearly outside (`Some(Out)`), clearly
    /// inside (`Some(In)`), or too near the surface to say.
    fn clearly(&self, p: DVec3) -> Option<Class> {
        let (lo, hi) = self.distance(p);
        let clear = CLEAR_TOLS * self.tol;
        if lo > clear {
            Some(Class::Out)
        } else if hi < -clear {
            Some(Class::In)
        } else {
            None
        }
    }
}

/// Counts of strict checks made, to prove a property is not vacuous.
#[derive(Default)]
struct Tally(Cell<usize>);

impl Tally {
    fn add(&self) {
        self.0.set(self.0.get() + 1);
    }

    #[track_caller]
    fn at_least(&self, name: &str, what: &str, n: usize) {
        assert!(self.0.get() >= n, "{name}: only {} {what}", self.0.get());
    }
}

/// Runs `test` on random placements of `shape` and rays aimed at it.
fn run(
    name: &str,
    shape: Shape,
    placing: Placing,
    test: impl Fn(&Subject, &Ray) -> Result<(), TestCaseError>,
) {
    let strategy = (placements(placing), proptest::collection::vec(ray_seed(), RAYS));
    check(name, CASES, strategy, |(at, seeds): (Placement, Vec<RaySeed>)| {
        let subject = Subject::new(shape, &at);
        for seed in &seeds {
            let ray = seed.aim(&subject.solid.bounds());
            test(&subject, &ray)?;
        }
        Ok(())
    });
}

/// The spans of `ray`, whole.
fn spans(s: &Subject, ray: &Ray) -> Vec<raycsg::span::Span> {
    s.solid.spans(ray, f64::NEG_INFINITY, f64::INFINITY).as_slice().to_vec()
}

fn spans_are_regular(name: &str, shape: Shape, placing: Placing) {
    let hits = Tally::default();
    run(name, shape, placing, |s, ray| {
        let list = s.solid.spans(ray, f64::NEG_INFINITY, f64::INFINITY);
        let eps = s.solid.tolerance().for_ray(ray.origin);
        prop_assert!(list.is_regular(eps), "not regular at {eps:e}: {:?} for {ray:?}", common::ends(&list));
        prop_assert!(
            list.len() <= shape.max_spans(),
            "{shape:?} gave {} spans: {:?}",
            list.len(),
            common::ends(&list)
        );
        if !list.is_empty() {
            hits.add();
        }
        Ok(())
    });
    hits.at_least(name, "rays met the primitive", (CASES as usize * RAYS) / 4);
}

fn ends_lie_on_the_surface(name: &str, shape: Shape, placing: Placing) {
    let ends = Tally::default();
    run(name, shape, placing, |s, ray| {
        for span in spans(s, ray) {
            for hit in [span.enter, span.exit] {
                // The farthest the end can be from the surface.
                let (lo, hi) = s.distance(ray.at(hit.t));
                let off = lo.abs().max(hi.abs());
                prop_assert!(
                    off <= ON_SURFACE_TOLS * s.tol,
                    "end at t = {} ({:?}) is {off:e} off the surface (tolerance {:e}) for {ray:?}",
                    hit.t,
                    hit.part,
                    s.tol
                );
                ends.add();
            }
        }
        Ok(())
    });
    ends.at_least(name, "span ends", (CASES as usize * RAYS) / 2);
}

fn normals_face_the_ray(name: &str, shape: Shape, placing: Placing) {
    let ends = Tally::default();
    run(name, shape, placing, |s, ray| {
        for span in spans(s, ray) {
            let (n_in, n_out) = (s.solid.normal(ray, &span.enter), s.solid.normal(ray, &span.exit));
            for n in [n_in, n_out] {
                prop_assert!((n.length() - 1.0).abs() < 1e-12, "normal {n} is not unit for {ray:?}");
            }
            prop_assert!(
                n_in.dot(ray.dir) < 0.0,
                "entry normal {n_in} ({:?}) faces away from {ray:?}",
                span.enter.part
            );
            prop_assert!(
                n_out.dot(ray.dir) > 0.0,
                "exit normal {n_out} ({:?}) faces {ray:?}",
                span.exit.part
            );
            ends.add();
        }
        Ok(())
    });
    ends.at_least(name, "spans", (CASES as usize * RAYS) / 4);
}

fn midpoints_are_inside(name: &str, shape: Shape, placing: Placing) {
    let strict = Tally::default();
    run(name, shape, placing, |s, ray| {
        for span in spans(s, ray) {
            let p = ray.at(0.5 * (span.enter.t + span.exit.t));
            let (lo, _) = s.distance(p);
            prop_assert!(lo <= s.tol, "midpoint {p} of {span:?} is {lo:e} outside for {ray:?}");
            if s.clearly(p) == Some(Class::In) {
                prop_assert_eq!(s.solid.classify(p), Class::In, "midpoint {} of {:?} for {:?}", p, span, ray);
                strict.add();
            }
        }
        Ok(())
    });
    strict.at_least(name, "midpoints clearly inside", (CASES as usize * RAYS) / 5);
}

fn points_beyond_the_ends_are_outside(name: &str, shape: Shape, placing: Placing) {
    let strict = Tally::default();
    run(name, shape, placing, |s, ray| {
        let step = STEP_TOLS * s.tol;
        for span in spans(s, ray) {
            for (what, t) in [("before entry", span.enter.t - step), ("after exit", span.exit.t + step)] {
                let p = ray.at(t);
                let (_, hi) = s.distance(p);
                prop_assert!(hi >= -s.tol, "point {what} {p} is {hi:e} inside for {ray:?}");
                if s.clearly(p) == Some(Class::Out) {
                    prop_assert_eq!(s.solid.classify(p), Class::Out, "point {} {} for {:?}", what, p, ray);
                    strict.add();
                }
            }
        }
        Ok(())
    });
    strict.at_least(name, "points clearly outside", (CASES as usize * RAYS) / 4);
}

/// Samples along the ray: a point clearly inside must lie in a span, one
/// clearly outside in none.
fn ray_agrees_with_the_closed_form(name: &str, shape: Shape, placing: Placing) {
    const SAMPLES: usize = 48;
    let (inside, outside) = (Tally::default(), Tally::default());
    run(name, shape, placing, |s, ray| {
        let list = spans(s, ray);
        let reach = 2.0 * (s.solid.bounds().diagonal() + 1.0);
        for k in 0..SAMPLES {
            let t = reach * (k as f64 + 0.5) / SAMPLES as f64;
            let covered = list.iter().any(|sp| sp.enter.t <= t && t <= sp.exit.t);
            match s.clearly(ray.at(t)) {
                Some(Class::In) => {
                    prop_assert!(covered, "t = {t} is inside but in no span of {list:?} for {ray:?}");
                    inside.add();
                }
                Some(Class::Out) => {
                    prop_assert!(!covered, "t = {t} is outside but in a span of {list:?} for {ray:?}");
                    outside.add();
                }
                _ => {}
            }
        }
        Ok(())
    });
    inside.at_least(name, "samples clearly inside", CASES as usize * RAYS / 4);
    outside.at_least(name, "samples clearly outside", CASES as usize * RAYS);
}

fn far_points_are_outside(name: &str, shape: Shape, placing: Placing) {
    let strategy = (placements(placing), proptest::collection::vec(unit(), RAYS));
    check(name, CASES, strategy, |(at, dirs): (Placement, Vec<DVec3>)| {
        let s = Subject::new(shape, &at);
        let b = s.solid.bounds();
        for u in dirs {
            let p = b.center() + u * (3.0 * b.diagonal());
            prop_assert_eq!(s.clearly(p), Some(Class::Out), "closed form: {} should be far outside", p);
            prop_assert_eq!(s.solid.classify(p), Class::Out, "far point {}", p);
            let away = s.solid.segments(&Ray::new(p, u));
            prop_assert!(away.is_empty(), "a ray leaving {p} along {u} found {away:?}");
        }
        Ok(())
    });
}

/// Stamps the suite on a primitive: a module per primitive, with one
/// module per placement and one test per property.
macro_rules! conformance {
    ($($prim:ident: $shape:expr;)*) => {$(
        mod $prim {
            use super::*;
            conformance!(@placing $prim, plain, Placing::Plain, $shape);
            conformance!(@placing $prim, twisted, Placing::Twisted, $shape);
        }
    )*};
    (@placing $prim:ident, $placing:ident, $p:expr, $shape:expr) => {
        mod $placing {
            use super::*;
            conformance!(@tests $prim, $placing, $p, $shape,
                spans_are_regular,
                ends_lie_on_the_surface,
                normals_face_the_ray,
                midpoints_are_inside,
                points_beyond_the_ends_are_outside,
                ray_agrees_with_the_closed_form,
                far_points_are_outside,
            );
        }
    };
    (@tests $prim:ident, $placing:ident, $p:expr, $shape:expr, $($test:ident,)*) => {$(
        #[test]
        fn $test() {
            let name = concat!(stringify!($prim), "::", stringify!($placing), "::", stringify!($test));
            super::super::$test(name, $shape, $p);
        }
    )*};
}

conformance! {
    sphere: Shape::Sphere { r: 0.8 };
    cuboid: Shape::Box { size: DVec3::new(1.2, 0.7, 0.4), center: false };
    centred_cuboid: Shape::Box { size: DVec3::new(0.9, 1.6, 0.5), center: true };
    cylinder: Shape::Cylinder { h: 1.3, r: 0.45, center: false };
    cone_apex_up: Shape::Cone { h: 1.1, r1: 0.6, r2: 0.0, center: false };
    cone_apex_down: Shape::Cone { h: 0.9, r1: 0.0, r2: 0.7, center: true };
    frustum: Shape::Cone { h: 1.5, r1: 0.3, r2: 0.8, center: true };
    torus: Shape::Torus { major: 0.6, minor: 0.25 };
    thin_torus: Shape::Torus { major: 0.7, minor: 0.15 };
}
