//! Set identities, checked on span lists: for random trees A, B, C and
//! random rays, both sides of every law must give the same regular span
//! lists.
//!
//! A law holds exactly for point sets; on span lists it holds up to the
//! regularization tolerance, and only away from features that sit within a
//! tolerance of each other without coinciding. Every law runs in three
//! domains (see [`Domain`]): generic trees, where such near-coincidences
//! have a probability of about 1e-9 per span end, and grid trees, where
//! features coincide exactly or are far apart. A mismatch is a finding, not
//! noise.
//!
//! Minimal failing cases print as RON: the trees (`Debug` of
//! [`common::Tree`]) load with `raycsg::load::parse_model(.., Format::Ron)`.

mod common;

use std::cell::Cell;
use std::fmt;

use common::{
    GridRaySeed, Placement, RaySeed, Tree, check, combine, empty, grid_ray_seed, inter, minus, placed,
    ray_seed, snapped_tree, tree, union, unit,
};
use glam::{DAffine3, DVec3};
use proptest::prelude::*;
use raycsg::csg::Solid;
use raycsg::load::{Format, parse_model};
use raycsg::model::{BoolOp, Model};
use raycsg::ray::Ray;
use raycsg::span::SpanList;

/// Span ends of the two sides of a law may differ by this many model
/// tolerances.
///
/// Reason: both sides of a set law take their ends from the same leaf
/// solves, so they agree to rounding (a few ulps). The similarity law
/// moves the model and the ray, and a parsed tree may compose its
/// transforms in another order; that costs a few ulps of the coordinates,
/// about 1e-15 of the model size, where the model tolerance is 1e-9 of it.
/// Four tolerances is far above that noise and far below any span a random
/// tree makes, so a misplaced end cannot hide in it.
const MATCH_TOLS: f64 = 4.0;

/// Cases per law and domain; each case casts [`RAYS`] rays.
const CASES: u32 = 256;
/// Rays per case.
const RAYS: usize = 16;
/// Every law and domain must see at least this many rays meet the solid
/// under test (out of `CASES × RAYS`), so that no check is vacuous.
const MIN_HITS: usize = 40;

/// Where the trees and rays of a law come from.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Domain {
    /// Continuous sizes and placements (rotations by any angle, non-uniform
    /// scales, mirrors) and rays aimed at random points of the bounds.
    Generic,
    /// Sizes, offsets and scales on a grid, rotations by multiples of 90°
    /// (all exact), and rays through grid points along axes and diagonals:
    /// faces coincide, solids touch, rays run along faces, through edges,
    /// along generators and tangent to spheres, all exactly.
    Grid,
    /// The grid trees under one generic similarity, with random rays: the
    /// coincidences now hold only up to rounding.
    MovedGrid,
}

const DOMAINS: [Domain; 3] = [Domain::Generic, Domain::Grid, Domain::MovedGrid];

/// A ray of a case, aimed at the bounds of the solid under test.
#[derive(Clone, Copy)]
enum Aim {
    Seed(RaySeed),
    Grid(GridRaySeed),
}

impl Aim {
    fn ray(&self, solid: &Solid) -> Ray {
        match self {
            Self::Seed(s) => s.aim(&solid.bounds()),
            Self::Grid(s) => s.aim(&solid.bounds()),
        }
    }
}

impl fmt::Debug for Aim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Seed(s) => s.fmt(f),
            Self::Grid(s) => s.fmt(f),
        }
    }
}

/// A similarity: an isometry (any rotation, sometimes a mirror, a
/// translation within ±50) with a uniform scale in 0.1..10, returned with
/// its scale.
fn similarity() -> impl Strategy<Value = (Placement, f64)> {
    (
        0.1..10.0f64,
        proptest::option::weighted(0.3, unit()),
        common::vec3(0.0..360.0),
        common::vec3(-50.0..50.0),
    )
        .prop_map(|(s, mirror, rotate, translate)| {
            (Placement { scale: DVec3::splat(s), mirror, rotate, translate }, s)
        })
}

/// One case of a law: operands, a similarity (applied to every operand in
/// [`Domain::MovedGrid`]; the similarity law applies it to the result) and
/// the rays.
#[derive(Clone, Debug)]
struct Case {
    trees: Vec<Tree>,
    moved_by: (Placement, f64),
    rays: Vec<Aim>,
}

impl Case {
    /// The operands as models, moved in [`Domain::MovedGrid`].
    fn models(&self, domain: Domain) -> Vec<Model> {
        let world = self.moved_by.0.parent_from_local();
        self.trees
            .iter()
            .map(|t| if domain == Domain::MovedGrid { placed(&t.model(), world) } else { t.model() })
            .collect()
    }
}

/// Cases of `n` operand trees from `domain`.
fn cases(domain: Domain, n: usize) -> BoxedStrategy<Case> {
    let trees = match domain {
        Domain::Generic => proptest::collection::vec(tree(), n).boxed(),
        Domain::Grid | Domain::MovedGrid => proptest::collection::vec(snapped_tree(), n).boxed(),
    };
    let rays = match domain {
        Domain::Grid => proptest::collection::vec(grid_ray_seed().prop_map(Aim::Grid), RAYS).boxed(),
        Domain::Generic | Domain::MovedGrid => {
            proptest::collection::vec(ray_seed().prop_map(Aim::Seed), RAYS).boxed()
        }
    };
    (trees, similarity(), rays).prop_map(|(trees, moved_by, rays)| Case { trees, moved_by, rays }).boxed()
}

/// A compiled model.
fn build(m: &Model) -> Solid {
    Solid::build(m).expect("random trees are well conditioned")
}

/// All spans of `ray` (an unbounded window, so every end is exact), after
/// checking that they are regular at the fusion tolerance of that ray.
fn spans(solid: &Solid, ray: &Ray, side: &str) -> Result<SpanList, TestCaseError> {
    let s = solid.spans(ray, f64::NEG_INFINITY, f64::INFINITY);
    let eps = solid.tolerance().for_ray(ray.origin);
    prop_assert!(
        s.is_regular(eps),
        "{side}: spans not regular at {eps:e}: {:?} for {ray:?}",
        common::ends(&s)
    );
    Ok(s)
}

/// Counts the rays that met the solid under test, to prove a law is not
/// checked vacuously.
#[derive(Default)]
struct Tally {
    rays: Cell<usize>,
    hits: Cell<usize>,
}

impl Tally {
    fn add(&self, hit: bool) {
        self.rays.set(self.rays.get() + 1);
        self.hits.set(self.hits.get() + usize::from(hit));
    }

    #[track_caller]
    fn assert_not_vacuous(&self, name: &str) {
        let (n, hits) = (self.rays.get(), self.hits.get());
        assert!(hits >= MIN_HITS, "{name}: only {hits} of {n} rays met the solid");
    }
}

type Build = fn(&[Model]) -> Model;

/// Checks `lhs(A, B, C) = rhs(A, B, C)` in every domain. Random rays are
/// aimed at the left side's bounds, or at the operands' union when the left
/// side is empty by construction.
fn law(name: &str, lhs: Build, rhs: Build) {
    law_with_cases(name, CASES, lhs, rhs);
}

/// [`law`] with `cases` cases per domain, for laws whose sides are often
/// empty.
fn law_with_cases(name: &str, cases_per_domain: u32, lhs: Build, rhs: Build) {
    for domain in DOMAINS {
        let name = format!("{name} ({domain:?})");
        let tally = Tally::default();
        check(&name, cases_per_domain, cases(domain, 3), |case: Case| {
            let ops = case.models(domain);
            let (l, r) = (build(&lhs(&ops)), build(&rhs(&ops)));
            let aim = if l.is_empty() {
                build(&combine(BoolOp::Union, &[&ops[0], &ops[1], &ops[2]]))
            } else {
                l.clone()
            };
            let tol = MATCH_TOLS * l.tolerance().linear.max(r.tolerance().linear);
            for a in &case.rays {
                let ray = a.ray(&aim);
                let (sl, sr) = (spans(&l, &ray, "left")?, spans(&r, &ray, "right")?);
                tally.add(!sl.is_empty());
                if let Err(e) = common::same_spans(&sl, &sr, |t| t, tol) {
                    return Err(TestCaseError::fail(format!("{e}\nfor {ray:?}")));
                }
            }
            Ok(())
        });
        tally.assert_not_vacuous(&name);
    }
}

#[test]
fn union_commutes() {
    law("union_commutes", |o| union(&o[0], &o[1]), |o| union(&o[1], &o[0]));
}

#[test]
fn intersection_commutes() {
    law("intersection_commutes", |o| inter(&o[0], &o[1]), |o| inter(&o[1], &o[0]));
}

#[test]
fn union_associates() {
    law("union_associates", |o| union(&union(&o[0], &o[1]), &o[2]), |o| union(&o[0], &union(&o[1], &o[2])));
}

/// Three random trees rarely share a point, so this law gets more cases.
#[test]
fn intersection_associates() {
    law_with_cases(
        "intersection_associates",
        4 * CASES,
        |o| inter(&inter(&o[0], &o[1]), &o[2]),
        |o| inter(&o[0], &inter(&o[1], &o[2])),
    );
}

#[test]
fn intersection_distributes_over_union() {
    law(
        "intersection_distributes_over_union",
        |o| inter(&o[0], &union(&o[1], &o[2])),
        |o| union(&inter(&o[0], &o[1]), &inter(&o[0], &o[2])),
    );
}

#[test]
fn union_distributes_over_intersection() {
    law(
        "union_distributes_over_intersection",
        |o| union(&o[0], &inter(&o[1], &o[2])),
        |o| inter(&union(&o[0], &o[1]), &union(&o[0], &o[2])),
    );
}

/// `A − (B ∪ C) = (A − B) − C`. The compiler flattens both sides to
/// `−(A, B, C)`, so this checks the flattening more than the sweep.
#[test]
fn difference_of_a_union_is_a_chain() {
    law(
        "difference_of_a_union_is_a_chain",
        |o| minus(&o[0], &union(&o[1], &o[2])),
        |o| minus(&minus(&o[0], &o[1]), &o[2]),
    );
}

/// De Morgan inside a difference: `A − (B ∩ C) = (A − B) ∪ (A − C)`. No
/// flattening turns one side into the other, so the two evaluations differ.
#[test]
fn difference_of_an_intersection_is_a_union() {
    law(
        "difference_of_an_intersection_is_a_union",
        |o| minus(&o[0], &inter(&o[1], &o[2])),
        |o| union(&minus(&o[0], &o[1]), &minus(&o[0], &o[2])),
    );
}

/// `A − B = A − (A ∩ B)`: only the part of B inside A matters.
#[test]
fn difference_sees_only_the_overlap() {
    law("difference_sees_only_the_overlap", |o| minus(&o[0], &o[1]), |o| minus(&o[0], &inter(&o[0], &o[1])));
}

#[test]
fn union_absorbs_intersection() {
    law("union_absorbs_intersection", |o| union(&o[0], &inter(&o[0], &o[1])), |o| o[0].clone());
}

#[test]
fn intersection_absorbs_union() {
    law("intersection_absorbs_union", |o| inter(&o[0], &union(&o[0], &o[1])), |o| o[0].clone());
}

#[test]
fn union_is_idempotent() {
    law("union_is_idempotent", |o| union(&o[0], &o[0]), |o| o[0].clone());
}

#[test]
fn intersection_is_idempotent() {
    law("intersection_is_idempotent", |o| inter(&o[0], &o[0]), |o| o[0].clone());
}

#[test]
fn union_with_empty_is_identity() {
    law("union_with_empty_is_identity", |o| union(&o[0], &empty()), |o| o[0].clone());
}

#[test]
fn difference_of_empty_is_identity() {
    law("difference_of_empty_is_identity", |o| minus(&o[0], &empty()), |o| o[0].clone());
}

/// Checks that `must_be_empty(A)` has no span along rays on which `A` has
/// some, in every domain.
fn empty_law(name: &str, must_be_empty: fn(&Model) -> Model) {
    for domain in DOMAINS {
        let name = format!("{name} ({domain:?})");
        let tally = Tally::default();
        check(&name, CASES, cases(domain, 1), |case: Case| {
            let a = &case.models(domain)[0];
            let (e, w) = (build(&must_be_empty(a)), build(a));
            for aim in &case.rays {
                let ray = aim.ray(&w);
                let (se, sw) = (spans(&e, &ray, "empty side")?, spans(&w, &ray, "operand")?);
                tally.add(!sw.is_empty());
                prop_assert!(se.is_empty(), "expected no span, found {:?} for {ray:?}", common::ends(&se));
            }
            Ok(())
        });
        tally.assert_not_vacuous(&name);
    }
}

#[test]
fn self_difference_is_empty() {
    empty_law("self_difference_is_empty", |a| minus(a, a));
}

#[test]
fn intersection_with_empty_is_empty() {
    empty_law("intersection_with_empty_is_empty", |a| inter(a, &empty()));
}

#[test]
fn empty_minus_anything_is_empty() {
    empty_law("empty_minus_anything_is_empty", |a| minus(&empty(), a));
}

/// Moving a model by a similarity `T` and the ray by `T` scales every span
/// end by the scale factor, since t values are distances along unit rays.
/// Rays are generic here (see [`spans_follow_similarities_on_grid_rays`]
/// for rays that lie in faces).
fn similarity_law(name: &str, domain: Domain) {
    let tally = Tally::default();
    check(name, CASES, cases(domain, 1), |case: Case| {
        let (at, s) = case.moved_by;
        let world_from_model = at.parent_from_local();
        let model = case.trees[0].model();
        let (orig, moved) = (build(&model), build(&placed(&model, world_from_model)));
        let tol = MATCH_TOLS * (s * orig.tolerance().linear).max(moved.tolerance().linear);
        for aim in &case.rays {
            let ray = aim.ray(&orig);
            let moved_ray = move_ray(&world_from_model, &ray);
            let (s1, s2) = (spans(&orig, &ray, "original")?, spans(&moved, &moved_ray, "moved")?);
            tally.add(!s1.is_empty());
            if let Err(e) = common::same_spans(&s2, &s1, |t| t * s, tol) {
                return Err(TestCaseError::fail(format!("{e}\nfor {ray:?}\nmoved {moved_ray:?}")));
            }
        }
        Ok(())
    });
    tally.assert_not_vacuous(name);
}

/// `ray` mapped by `world_from_model` (its direction renormalized).
fn move_ray(world_from_model: &DAffine3, ray: &Ray) -> Ray {
    Ray::new(world_from_model.transform_point3(ray.origin), world_from_model.transform_vector3(ray.dir))
}

#[test]
fn spans_follow_similarities() {
    similarity_law("spans_follow_similarities", Domain::Generic);
}

/// Grid trees, whose coincident faces are exact before the move and only
/// close to rounding after it.
#[test]
fn spans_follow_similarities_of_grid_trees() {
    similarity_law("spans_follow_similarities_of_grid_trees", Domain::MovedGrid);
}

/// Grid rays that lie in a face plane, run along a generator or touch a
/// sphere are on the boundary along their whole length; moved by a generic
/// similarity they are within rounding of it, and the kernel then answers
/// by the sign of that rounding: the whole chord, nothing, or a part of it
/// (see `closed_form.rs`, `ray_in_a_rotated_face_plane_*` and
/// `tangent_ray_in_general_position_has_no_span`, for minimal cases).
#[test]
fn spans_follow_similarities_on_grid_rays() {
    similarity_law("spans_follow_similarities_on_grid_rays", Domain::Grid);
}

/// The printed form of a random tree (used to report minimal cases) reads
/// back as the same solid. The reader may compose a node's transforms in
/// another order, so the spans agree to rounding, not bit for bit.
#[test]
fn printed_trees_read_back_identically() {
    let name = "printed_trees_read_back_identically";
    for domain in [Domain::Generic, Domain::Grid] {
        let tally = Tally::default();
        check(name, 64, cases(domain, 1), |case: Case| {
            let text = case.trees[0].ron();
            let parsed = parse_model("case.ron", &text, Format::Ron)
                .map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
            let (x, y) = (build(&case.trees[0].model()), build(&parsed));
            for aim in &case.rays {
                let ray = aim.ray(&x);
                let (sx, sy) = (spans(&x, &ray, "built")?, spans(&y, &ray, "parsed")?);
                tally.add(!sx.is_empty());
                let tol = MATCH_TOLS * x.tolerance().linear;
                if let Err(e) = common::same_spans(&sx, &sy, |t| t, tol) {
                    return Err(TestCaseError::fail(format!("{e}\nfor {ray:?}")));
                }
            }
            Ok(())
        });
        tally.assert_not_vacuous(name);
    }
}
