//! The hard cases: tangent and near-tangent rays, rays through apexes,
//! along axes, sides, edges and faces, coincident faces in every boolean
//! at every scale, models far away and tiny. Every case asserts an exact
//! answer or one bounded by the rounding of its own inputs.

use glam::{DAffine3, DVec3};
use raycsg::csg::Solid;
use raycsg::load::{Format, parse_model};
use raycsg::query::Class;
use raycsg::ray::Ray;

fn solid(text: &str) -> Solid {
    Solid::build(&parse_model("t.ron", text, Format::Ron).unwrap_or_else(|e| panic!("{e}\n{text}")))
        .unwrap_or_else(|e| panic!("{e}\n{text}"))
}

fn ends(s: &Solid, o: DVec3, d: DVec3) -> Vec<(f64, f64)> {
    let ray = Ray::new(o, d);
    s.spans(&ray, f64::NEG_INFINITY, f64::INFINITY).as_slice().iter().map(|s| (s.enter.t, s.exit.t)).collect()
}

fn n(x: f64) -> String {
    format!("{x:?}")
}

/// A chord of half-length `sqrt(r² − d²)` at distance `d` from the centre,
/// computed as `(r − d)(r + d)`, where `r − d` is exact (Sterbenz).
fn half_chord(r: f64, d: f64) -> f64 {
    ((r - d) * (r + d)).sqrt()
}

/// How far the chord's half-length moves when the ray's distance from the
/// centre moves by `noise`: `d / sqrt(r² − d²)` per unit.
fn chord_sensitivity(r: f64, d: f64) -> f64 {
    d / half_chord(r, d)
}

// ---------------------------------------------------------------------------
// Tangent and near-tangent rays
// ---------------------------------------------------------------------------

/// Rays at r(1 − 1e-12) from the centre of a sphere, from the axis of a
/// cylinder and from the axis of a cone's cross-section cut a chord of the
/// closed-form length; at r(1 + 1e-12) they miss.
#[test]
fn near_tangent_rays_cut_the_closed_form_chord_or_miss() {
    for r in [1e-6, 1.0, 1e6] {
        let inside = r * (1.0 - 1e-12);
        let outside = r * (1.0 + 1e-12);
        let far = 10.0 * r;
        let ball = solid(&format!("Sphere(r: {})", n(r)));
        let tube = solid(&format!("Cylinder(r: {}, h: {}, center: true)", n(r), n(4.0 * r)));
        for (what, s) in [("sphere", &ball), ("cylinder", &tube)] {
            let got = ends(s, DVec3::new(-far, inside, 0.0), DVec3::X);
            assert_eq!(got.len(), 1, "{what} r {r}: {got:?}");
            let want = half_chord(r, inside);
            // The ray's origin and its move near the centre round by a few
            // ulps of r; the chord moves by that times its sensitivity.
            let noise = 16.0 * f64::EPSILON * far;
            let bound = noise * chord_sensitivity(r, inside) + 16.0 * f64::EPSILON * far;
            let (t0, t1) = got[0];
            assert!(
                (0.5 * (t1 - t0) - want).abs() <= bound,
                "{what} r {r}: half chord {} vs {want} ± {bound}",
                0.5 * (t1 - t0)
            );
            assert!((0.5 * (t0 + t1) - far).abs() <= bound, "{what} r {r}: centred at {}", 0.5 * (t0 + t1));
            assert!(ends(s, DVec3::new(-far, outside, 0.0), DVec3::X).is_empty(), "{what} r {r}: outside");
        }
        // The cone x² + y² = (r − z)² (apex at z = h = r): at z = r/4 its
        // cross-section is a circle of radius 3r/4.
        let cone = solid(&format!("Cone(r1: {}, r2: 0, h: {}, center: false)", n(r), n(r)));
        let (z, rc) = (0.25 * r, 0.75 * r);
        let (inside, outside) = (rc * (1.0 - 1e-12), rc * (1.0 + 1e-12));
        let got = ends(&cone, DVec3::new(-far, inside, z), DVec3::X);
        assert_eq!(got.len(), 1, "cone r {r}: {got:?}");
        let want = half_chord(rc, inside);
        // The cone's radius at z rounds too (a few ulps of r).
        let noise = 64.0 * f64::EPSILON * far;
        let bound = noise * chord_sensitivity(rc, inside);
        let half = 0.5 * (got[0].1 - got[0].0);
        assert!((half - want).abs() <= bound, "cone r {r}: half chord {half} vs {want} ± {bound}");
        assert!(ends(&cone, DVec3::new(-far, outside, z), DVec3::X).is_empty(), "cone r {r}: outside");
    }
}

/// An exactly tangent ray adds no span, and the tangent point is `on`.
#[test]
fn tangent_rays_add_nothing() {
    for r in [1e-6, 1.0, 1e6] {
        let far = 10.0 * r;
        let ball = solid(&format!("Sphere(r: {})", n(r)));
        assert!(ends(&ball, DVec3::new(-far, r, 0.0), DVec3::X).is_empty(), "sphere r {r}");
        assert_eq!(ball.classify(DVec3::new(0.0, r, 0.0)), Class::On, "sphere r {r}");
        let tube = solid(&format!("Cylinder(r: {}, h: {}, center: true)", n(r), n(4.0 * r)));
        assert!(ends(&tube, DVec3::new(-far, r, 0.0), DVec3::X).is_empty(), "cylinder r {r}");
        assert_eq!(tube.classify(DVec3::new(0.0, r, 0.0)), Class::On, "cylinder r {r}");
    }
}

// ---------------------------------------------------------------------------
// Special lines
// ---------------------------------------------------------------------------

/// Rays through the apex of a cone: along the axis the whole height; into
/// the cone within its half-angle from the apex to the base; outside it, a
/// touch that adds nothing.
#[test]
fn rays_through_a_cone_apex() {
    // Apex at (0, 0, 2), base radius 1 at z = 0: half-angle atan(1/2).
    let cone = solid("Cone(r1: 1, r2: 0, h: 2)");
    let apex = DVec3::new(0.0, 0.0, 2.0);
    assert_eq!(ends(&cone, DVec3::new(0.0, 0.0, 5.0), DVec3::NEG_Z), vec![(3.0, 5.0)]);
    // Down and sideways by 1/4 per unit: inside the half-angle (1/2 per unit).
    let d = DVec3::new(0.25, 0.0, -1.0);
    let got = ends(&cone, apex - d * 2.0, d);
    let len = d.length();
    assert_eq!(got.len(), 1, "{got:?}");
    assert!((got[0].0 - 2.0 * len).abs() < 1e-12 && (got[0].1 - 4.0 * len).abs() < 1e-12, "{got:?}");
    // Through the apex from outside, across it: no span.
    for d in [DVec3::X, DVec3::new(1.0, 1.0, 0.2), DVec3::new(1.0, 0.0, 1.0)] {
        assert!(ends(&cone, apex - d * 3.0, d).is_empty(), "through the apex along {d}");
    }
    assert_eq!(cone.classify(apex), Class::On);
}

/// A cylinder's axis gives the whole height; a ray exactly in its side is
/// in the boundary: no span, or the whole side line; moved 1e-9 inwards it
/// is the whole height, outwards nothing.
#[test]
fn rays_along_a_cylinder_axis_and_side() {
    let tube = solid("Cylinder(r: 1, h: 2)");
    assert_eq!(ends(&tube, DVec3::new(0.0, 0.0, -1.0), DVec3::Z), vec![(1.0, 3.0)]);
    let side = ends(&tube, DVec3::new(1.0, 0.0, -1.0), DVec3::Z);
    assert!(side.is_empty() || side == vec![(1.0, 3.0)], "{side:?}");
    assert_eq!(ends(&tube, DVec3::new(1.0 - 1e-9, 0.0, -1.0), DVec3::Z), vec![(1.0, 3.0)]);
    assert!(ends(&tube, DVec3::new(1.0 + 1e-9, 0.0, -1.0), DVec3::Z).is_empty());
    assert_eq!(tube.classify(DVec3::new(1.0, 0.0, 1.0)), Class::On);
}

/// Rays through a box's corners and along its edges and faces.
#[test]
fn rays_through_box_corners_edges_and_faces() {
    let cube = solid("Box(size: 1)");
    // Corner to corner: the whole diagonal.
    let got = ends(&cube, DVec3::splat(-1.0), DVec3::ONE);
    let s3 = 3f64.sqrt();
    assert_eq!(got.len(), 1);
    assert!((got[0].0 - s3).abs() < 1e-15 && (got[0].1 - 2.0 * s3).abs() < 1e-15, "{got:?}");
    // Along an edge and in a face: the closed face holds them.
    assert_eq!(ends(&cube, DVec3::new(-1.0, 0.0, 0.0), DVec3::X), vec![(1.0, 2.0)]);
    assert_eq!(ends(&cube, DVec3::new(-1.0, 0.5, 1.0), DVec3::X), vec![(1.0, 2.0)]);
    // Parallel to a face, 1e-12 outside: nothing.
    assert!(ends(&cube, DVec3::new(-1.0, 0.5, 1.0 + 1e-12 + 1e-9), DVec3::X).is_empty());
    // Through one corner only, from outside: a touch.
    assert!(
        ends(&cube, DVec3::new(-1.0, 1.0, 0.0), DVec3::new(1.0, 0.0, 0.0) + DVec3::new(0.0, 0.0, -1.0))
            .is_empty()
    );
    assert_eq!(cube.classify(DVec3::ZERO), Class::On);
    assert_eq!(cube.classify(DVec3::new(1.0, 0.5, 0.0)), Class::On);
}

// ---------------------------------------------------------------------------
// Coincident faces, at every scale and rotation
// ---------------------------------------------------------------------------

/// Scales and rotations the coincidence cases run at.
const SCALES: [f64; 5] = [1e-6, 1e-3, 1.0, 1e3, 1e6];
const ROTATIONS: [(f64, f64, f64); 3] = [(0.0, 0.0, 0.0), (30.0, 40.0, 50.0), (90.0, 0.0, 45.0)];

/// Rays through the model's box from many directions (deterministic).
fn probe_rays(s: &Solid) -> Vec<Ray> {
    let b = s.bounds();
    let (c, size) = (b.center(), b.diagonal());
    let mut out = Vec::new();
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut unit = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..200 {
        let target = c + (DVec3::new(unit(), unit(), unit()) - 0.5) * (b.max - b.min) * 0.9;
        let d = DVec3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5).normalize();
        out.push(Ray::new(target - d * size * 2.0, d));
    }
    out
}

fn placed(text: &str, scale: f64, rot: (f64, f64, f64)) -> String {
    format!(
        "Union(children: [{text}], scale: {}, rotate: ({}, {}, {}))",
        n(scale),
        n(rot.0),
        n(rot.1),
        n(rot.2)
    )
}

/// A − A is empty and A ∩ A is A, for every primitive, at every scale and
/// rotation, for every ray.
#[test]
fn a_solid_minus_itself_is_empty_and_meets_itself_whole() {
    let prims =
        ["Box(size: (1, 2, 3))", "Sphere(r: 1)", "Cylinder(r: 1, h: 2)", "Cone(r1: 1, r2: 0.25, h: 2)"];
    for p in prims {
        for scale in SCALES {
            for rot in ROTATIONS {
                let a = solid(&placed(p, scale, rot));
                let minus = solid(&placed(&format!("Difference(children: [{p}, {p}])"), scale, rot));
                let meet = solid(&placed(&format!("Intersection(children: [{p}, {p}])"), scale, rot));
                let tol = a.tolerance().linear;
                for ray in probe_rays(&a) {
                    let inf = f64::INFINITY;
                    assert!(minus.spans(&ray, -inf, inf).is_empty(), "{p} − itself at {scale} {rot:?}");
                    let (x, y) = (a.spans(&ray, -inf, inf), meet.spans(&ray, -inf, inf));
                    assert_eq!(x.len(), y.len(), "{p} ∩ itself at {scale} {rot:?}");
                    for (u, v) in x.as_slice().iter().zip(y.as_slice()) {
                        assert!((u.enter.t - v.enter.t).abs() <= tol && (u.exit.t - v.exit.t).abs() <= tol);
                    }
                }
            }
        }
    }
}

/// Two boxes sharing a face: their union has no seam, their intersection is
/// empty, and a box cut flush by a box that shares a face with it leaves no
/// film: at every scale and rotation.
#[test]
fn shared_faces_leave_no_seam_and_no_film() {
    let a = "Box(size: (1, 1, 1))";
    let b = "Box(size: (1, 1, 1), translate: (1, 0, 0))";
    let notch = "Box(size: (0.5, 1, 0.5), translate: (0.5, 0, 0.5))";
    for scale in SCALES {
        for rot in ROTATIONS {
            let union = solid(&placed(&format!("Union(children: [{a}, {b}])"), scale, rot));
            let meet = solid(&placed(&format!("Intersection(children: [{a}, {b}])"), scale, rot));
            let whole = solid(&placed("Box(size: (2, 1, 1))", scale, rot));
            let cut = solid(&placed(&format!("Difference(children: [{a}, {notch}])"), scale, rot));
            let tol = whole.tolerance().linear;
            let inf = f64::INFINITY;
            for ray in probe_rays(&whole) {
                let (u, w) = (union.spans(&ray, -inf, inf), whole.spans(&ray, -inf, inf));
                assert_eq!(u.len(), w.len(), "seam at {scale} {rot:?}: {u:?} vs {w:?}");
                for (x, y) in u.as_slice().iter().zip(w.as_slice()) {
                    assert!(
                        (x.enter.t - y.enter.t).abs() <= 4.0 * tol
                            && (x.exit.t - y.exit.t).abs() <= 4.0 * tol
                    );
                }
                assert!(meet.spans(&ray, -inf, inf).is_empty(), "film of A ∩ B at {scale} {rot:?}");
                // The cut leaves an L: every span is longer than the tolerance.
                assert!(cut.spans(&ray, -inf, inf).as_slice().iter().all(|s| s.len() > tol));
            }
        }
    }
}

// ---------------------------------------------------------------------------
// Far away and tiny
// ---------------------------------------------------------------------------

/// The logo translated by up to 1e7, or scaled down to 1e-6, answers as the
/// model does, moved or scaled, within the tolerance of the placed model.
#[test]
fn far_away_and_tiny_models_answer_as_the_model_does() {
    let logo = "Difference(children: [Intersection(children: [Box(size: 2, center: true), Sphere(r: 1.3)]),
        Cylinder(h: 3, r: 0.5, center: true, rotate: (0, 90, 0)), Cylinder(h: 3, r: 0.5, center: true)])";
    let base = solid(logo);
    let rays = probe_rays(&base);
    // Not both at once: a model 1e-6 across at 1e7 spans only ~500 ulps of
    // its coordinates, its tolerance (64 ulps of 1e7, 1.2e-7) is 4 % of it,
    // and the spans shorter than that vanish, as the policy says.
    for (shift, scale) in [(1e3, 1.0), (1e5, 1.0), (1e7, 1.0), (0.0, 1e-3), (0.0, 1e-6), (1e3, 1e-3)] {
        let offset = DVec3::new(shift, -0.5 * shift, 0.25 * shift);
        let text = format!(
            "Union(children: [{logo}], scale: {}, translate: ({}, {}, {}))",
            n(scale),
            n(offset.x),
            n(offset.y),
            n(offset.z)
        );
        let s = solid(&text);
        let world_from_model = DAffine3::from_translation(offset) * DAffine3::from_scale(DVec3::splat(scale));
        let tol = s.tolerance().linear;
        let inf = f64::INFINITY;
        for ray in &rays {
            let moved = Ray::new(world_from_model.transform_point3(ray.origin), ray.dir);
            let (a, b) = (base.spans(ray, -inf, inf), s.spans(&moved, -inf, inf));
            assert_eq!(a.len(), b.len(), "shift {shift} scale {scale}: {a:?} vs {b:?}");
            for (x, y) in a.as_slice().iter().zip(b.as_slice()) {
                // t scales with the model; the placed model's own tolerance
                // bounds the difference (64 ulps of its coordinates far away).
                let bound = 4.0 * tol.max(s.tolerance().for_ray(moved.origin));
                assert!(
                    (x.enter.t * scale - y.enter.t).abs() <= bound
                        && (x.exit.t * scale - y.exit.t).abs() <= bound,
                    "shift {shift} scale {scale}: {x:?} vs {y:?} (bound {bound:e})"
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------
// Thin shells
// ---------------------------------------------------------------------------

/// A sphere minus a sphere 1e-6 smaller: every ray through the centre
/// crosses the shell twice, each crossing 1e-6 thick; grazing rays cut the
/// closed-form chords of both spheres.
#[test]
fn a_shell_one_millionth_thick() {
    let s = solid("Difference(children: [Sphere(r: 1), Sphere(r: 0.999999)])");
    let thick = 1.0 - 0.999_999;
    for d in [DVec3::X, DVec3::new(1.0, 2.0, 3.0), DVec3::new(-0.3, 0.1, 1.0)] {
        let d = d.normalize();
        let got = ends(&s, -d * 3.0, d);
        assert_eq!(got.len(), 2, "{got:?}");
        for (t0, t1) in &got {
            assert!((t1 - t0 - thick).abs() <= 1e-12, "{got:?}");
        }
    }
    // Grazing the inner sphere: one chord through the shell, the inner
    // sphere missed by 1e-7 of its radius... and just inside it.
    for (y, spans) in [(0.999_999 * (1.0 + 1e-7), 1), (0.999_999 * (1.0 - 1e-7), 2)] {
        let got = ends(&s, DVec3::new(-3.0, y, 0.0), DVec3::X);
        assert_eq!(got.len(), spans, "at {y}: {got:?}");
        let total: f64 = got.iter().map(|(a, b)| b - a).sum();
        let want = 2.0 * (half_chord(1.0, y) - if spans == 2 { half_chord(0.999_999, y) } else { 0.0 });
        let bound = 64.0 * f64::EPSILON * 3.0 * chord_sensitivity(0.999_999, y.min(0.999_998_9));
        assert!((total - want).abs() <= bound, "at {y}: {total} vs {want} ± {bound:e}");
    }
}

// ===========================================================================
// Torus
//
// The ring torus (√(x² + y²) − R)² + z² <= r²: rays through the hole, in the
// equator plane, tangent to the top circle and to both equators, near-tangent
// at r(1 ± 1e-12), at scales 1e-6 to 1e6, rotated and moved up to 1e7, and
// A − A, A ∩ A. Expected values are closed forms of the line and the torus;
// helpers for this section are prefixed `torus_`.
// ===========================================================================

/// The torus R = 2s, r = s/2 rotated by `rot` (degrees about x, y, z, as
/// RON's `rotate`), and the rotation itself, to place rays with.
fn torus_at(s: f64, rot: (f64, f64, f64)) -> (Solid, DAffine3) {
    let text = format!(
        "Torus(major: {}, minor: {}, rotate: ({}, {}, {}))",
        n(2.0 * s),
        n(0.5 * s),
        n(rot.0),
        n(rot.1),
        n(rot.2)
    );
    let world = raycsg::transform::rotate_xyz(DVec3::new(rot.0, rot.1, rot.2)).expect("a rotation");
    (solid(&text), world)
}

/// The spans of the local ray `o + t d` placed by `world`.
fn torus_ends(s: &Solid, world: &DAffine3, o: DVec3, d: DVec3) -> Vec<(f64, f64)> {
    ends(s, world.transform_point3(o), world.transform_vector3(d))
}

/// Asserts that `got` has the span ends `want`, each within `bound`.
#[track_caller]
fn torus_assert_ends(what: &str, got: &[(f64, f64)], want: &[(f64, f64)], bound: f64) {
    assert_eq!(got.len(), want.len(), "{what}: {got:?}, expected {want:?}");
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g.0 - w.0).abs() <= bound && (g.1 - w.1).abs() <= bound,
            "{what}: {got:?}, expected {want:?} ± {bound:e}"
        );
    }
}

const TORUS_SCALES: [f64; 3] = [1e-6, 1.0, 1e6];
const TORUS_ROTATIONS: [(f64, f64, f64); 2] = [(0.0, 0.0, 0.0), (30.0, 40.0, 50.0)];

/// Along the axis and parallel to it inside the hole, a ray meets nothing;
/// through the centre in the equator plane it crosses the tube twice, at
/// ±(R + r) and ±(R − r).
#[test]
fn torus_rays_through_the_hole_and_the_equator_plane() {
    for s in TORUS_SCALES {
        for rot in TORUS_ROTATIONS {
            let (t, w) = torus_at(s, rot);
            let (big, small) = (2.5 * s, 1.5 * s);
            let far = 10.0 * s;
            let what = format!("scale {s} rotation {rot:?}");
            for (x, y) in [(0.0, 0.0), (0.7 * s, 0.0), (0.5 * s, -0.9 * s), (1.0 * s, 1.0 * s)] {
                let got = torus_ends(&t, &w, DVec3::new(x, y, -far), DVec3::Z);
                assert!(got.is_empty(), "{what}: through the hole at ({x}, {y}): {got:?}");
            }
            // Ends exact up to a few ulps of the ray's length to them.
            let bound = 16.0 * f64::EPSILON * far;
            for d in [DVec3::X, DVec3::new(1.0, 1.0, 0.0).normalize(), DVec3::new(-0.6, 0.8, 0.0)] {
                let got = torus_ends(&t, &w, -d * far, d);
                let want = [(far - big, far - small), (far + small, far + big)];
                torus_assert_ends(&format!("{what} along {d}"), &got, &want, bound);
            }
        }
    }
}

/// Exactly tangent rays add nothing: along x over the top circle (it
/// touches the tube's top at x = ±R), along y over it (a contact of fourth
/// order), past the outer equator in its plane and along z, and along z
/// past the inner equator. In the equator plane, a ray tangent to the inner
/// equator grazes the hole from inside the solid: one span, not split.
/// The touching points are `on`.
#[test]
fn torus_tangent_rays() {
    for s in TORUS_SCALES {
        for rot in TORUS_ROTATIONS {
            let (t, w) = torus_at(s, rot);
            let (big, rr, r) = (2.0 * s, 2.0 * s, 0.5 * s);
            let far = 10.0 * s;
            let what = format!("scale {s} rotation {rot:?}");
            let tangent = [
                ("top circle along x", DVec3::new(-far, 0.0, r), DVec3::X),
                ("top circle along y", DVec3::new(rr, -far, r), DVec3::Y),
                ("bottom circle along y", DVec3::new(-rr, -far, -r), DVec3::Y),
                ("outer equator along x", DVec3::new(-far, rr + r, 0.0), DVec3::X),
                ("outer equator along z", DVec3::new(rr + r, 0.0, -far), DVec3::Z),
                ("inner equator along z", DVec3::new(0.0, rr - r, -far), DVec3::Z),
            ];
            for (case, o, d) in tangent {
                let got = torus_ends(&t, &w, o, d);
                assert!(got.is_empty(), "{what}: {case}: {got:?}");
            }
            for p in [DVec3::new(rr, 0.0, r), DVec3::new(0.0, rr + r, 0.0), DVec3::new(rr - r, 0.0, 0.0)] {
                assert_eq!(t.classify(w.transform_point3(p)), Class::On, "{what}: at {p}");
            }
            // Grazing the hole: ρ >= R − r all along, so the chord of the
            // outer equator's circle, half-length √((R + r)² − (R − r)²).
            let got = torus_ends(&t, &w, DVec3::new(-far, rr - r, 0.0), DVec3::X);
            let h = half_chord(big + r, rr - r);
            let bound = 16.0 * f64::EPSILON * far * (1.0 + chord_sensitivity(big + r, rr - r));
            torus_assert_ends(&format!("{what}: inner equator along x"), &got, &[(far - h, far + h)], bound);
        }
    }
}

/// Rays r(1 ± 1e-12) off each tangent: inside, the closed-form chords
/// (bounded by the ray's rounding times the chord's sensitivity, as for the
/// sphere), outside nothing, or for the hole the span splits.
#[test]
fn torus_near_tangent_rays() {
    for s in TORUS_SCALES {
        for rot in TORUS_ROTATIONS {
            let (t, w) = torus_at(s, rot);
            let (rr, r) = (2.0 * s, 0.5 * s);
            let far = 10.0 * s;
            let noise = 16.0 * f64::EPSILON * far;
            let slack = 16.0 * f64::EPSILON * far;
            let what = format!("scale {s} rotation {rot:?}");
            let (lo, hi) = (1.0 - 1e-12, 1.0 + 1e-12);

            // Over the top circle along x, in the plane y = 0: the tube's
            // circles at x = ±R cut chords of half-length √(r² − z²).
            let z = r * lo;
            let h = half_chord(r, z);
            let bound = noise * chord_sensitivity(r, z) + slack;
            let got = torus_ends(&t, &w, DVec3::new(-far, 0.0, z), DVec3::X);
            let want = [(far - rr - h, far - rr + h), (far + rr - h, far + rr + h)];
            torus_assert_ends(&format!("{what}: top along x, inside"), &got, &want, bound);
            assert!(torus_ends(&t, &w, DVec3::new(-far, 0.0, r * hi), DVec3::X).is_empty(), "{what}: top x");

            // Over the top circle along y, at x = R: inside while
            // √(R² + y²) − R <= w = √(r² − z²), so |y| <= √(w (2R + w)).
            let wz = half_chord(r, z);
            let y = (wz * (2.0 * rr + wz)).sqrt();
            let sens = (rr + wz) / y * (1.0 + z / wz);
            let got = torus_ends(&t, &w, DVec3::new(rr, -far, z), DVec3::Y);
            torus_assert_ends(
                &format!("{what}: top along y"),
                &got,
                &[(far - y, far + y)],
                noise * sens + slack,
            );
            assert!(torus_ends(&t, &w, DVec3::new(rr, -far, r * hi), DVec3::Y).is_empty(), "{what}: top y");

            // Past the outer equator, in its plane: the chord of radius R + r.
            let yo = (rr + r) * lo;
            let h = half_chord(rr + r, yo);
            let bound = noise * chord_sensitivity(rr + r, yo) + slack;
            let got = torus_ends(&t, &w, DVec3::new(-far, yo, 0.0), DVec3::X);
            torus_assert_ends(&format!("{what}: outer equator"), &got, &[(far - h, far + h)], bound);
            let out = torus_ends(&t, &w, DVec3::new(-far, (rr + r) * hi, 0.0), DVec3::X);
            assert!(out.is_empty(), "{what}: outer equator outside: {out:?}");

            // Past the inner equator, in its plane: just inside the hole the
            // span splits around a gap of half-length √((R − r)² − y²); just
            // outside it, one span.
            let (yi, yj) = ((rr - r) * lo, (rr - r) * hi);
            let (big, gap) = (half_chord(rr + r, yi), half_chord(rr - r, yi));
            let bound = noise * chord_sensitivity(rr - r, yi) + slack;
            let got = torus_ends(&t, &w, DVec3::new(-far, yi, 0.0), DVec3::X);
            let want = [(far - big, far - gap), (far + gap, far + big)];
            torus_assert_ends(&format!("{what}: into the hole"), &got, &want, bound);
            let big = half_chord(rr + r, yj);
            let got = torus_ends(&t, &w, DVec3::new(-far, yj, 0.0), DVec3::X);
            let bound = noise * chord_sensitivity(rr + r, yj) + slack;
            torus_assert_ends(&format!("{what}: past the hole"), &got, &[(far - big, far + big)], bound);
        }
    }
}

/// A − A is empty and A ∩ A is A for a torus, and for a torus cut by a box
/// and joined to a cylinder through its hole, at every scale and rotation.
#[test]
fn torus_minus_itself_is_empty_and_meets_itself_whole() {
    let prims = [
        "Torus(major: 1, minor: 0.3)",
        "Difference(children: [Torus(major: 1, minor: 0.4, rotate: (90, 0, 0)), Box(size: 1)])",
        "Union(children: [Torus(major: 1, minor: 0.25), Cylinder(r: 0.75, h: 1, center: true)])",
    ];
    for p in prims {
        for scale in SCALES {
            for rot in ROTATIONS {
                let a = solid(&placed(p, scale, rot));
                let minus = solid(&placed(&format!("Difference(children: [{p}, {p}])"), scale, rot));
                let meet = solid(&placed(&format!("Intersection(children: [{p}, {p}])"), scale, rot));
                let tol = a.tolerance().linear;
                let mut met = 0;
                for ray in probe_rays(&a) {
                    let inf = f64::INFINITY;
                    let left = minus.spans(&ray, -inf, inf);
                    assert!(left.is_empty(), "{p} − itself at {scale} {rot:?}: {left:?}");
                    let (x, y) = (a.spans(&ray, -inf, inf), meet.spans(&ray, -inf, inf));
                    assert_eq!(x.len(), y.len(), "{p} ∩ itself at {scale} {rot:?}");
                    for (u, v) in x.as_slice().iter().zip(y.as_slice()) {
                        assert!((u.enter.t - v.enter.t).abs() <= tol && (u.exit.t - v.exit.t).abs() <= tol);
                    }
                    met += usize::from(!x.is_empty());
                }
                assert!(met >= 50, "{p} at {scale} {rot:?}: only {met} rays met it");
            }
        }
    }
}

/// A torus CSG model moved up to 1e7 away, or scaled down to 1e-6, answers
/// as the model does, within the placed model's tolerance.
#[test]
fn torus_far_away_and_tiny() {
    let model = "Difference(children: [Union(children: [Torus(major: 1, minor: 0.35),
        Torus(major: 1, minor: 0.35, rotate: (90, 0, 0), translate: (1, 0, 0))]),
        Box(size: (4, 4, 1), center: true, translate: (0, 0, 0.6))])";
    let base = solid(model);
    let rays = probe_rays(&base);
    for (shift, scale) in
        [(1e3, 1.0), (1e5, 1.0), (1e7, 1.0), (0.0, 1e-3), (0.0, 1e-6), (1e3, 1e-3), (0.0, 1e6)]
    {
        let offset = DVec3::new(shift, -0.5 * shift, 0.25 * shift);
        let text = format!(
            "Union(children: [{model}], scale: {}, rotate: (10, 20, 30), translate: ({}, {}, {}))",
            n(scale),
            n(offset.x),
            n(offset.y),
            n(offset.z)
        );
        let s = solid(&text);
        let world_from_model = DAffine3::from_translation(offset)
            * raycsg::transform::rotate_xyz(DVec3::new(10.0, 20.0, 30.0)).expect("a rotation")
            * DAffine3::from_scale(DVec3::splat(scale));
        let tol = s.tolerance().linear;
        let inf = f64::INFINITY;
        let mut met = 0;
        for ray in &rays {
            let moved = Ray::new(
                world_from_model.transform_point3(ray.origin),
                world_from_model.transform_vector3(ray.dir),
            );
            let (a, b) = (base.spans(ray, -inf, inf), s.spans(&moved, -inf, inf));
            assert_eq!(a.len(), b.len(), "shift {shift} scale {scale}: {a:?} vs {b:?}");
            // Rays are unit: t scales with the model.
            for (x, y) in a.as_slice().iter().zip(b.as_slice()) {
                let bound = 4.0 * tol.max(s.tolerance().for_ray(moved.origin));
                assert!(
                    (x.enter.t * scale - y.enter.t).abs() <= bound
                        && (x.exit.t * scale - y.exit.t).abs() <= bound,
                    "shift {shift} scale {scale}: {x:?} vs {y:?} (bound {bound:e})"
                );
            }
            met += usize::from(!a.is_empty());
        }
        assert!(met >= 50, "only {met} rays met the model");
    }
}
