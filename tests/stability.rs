//! The hard cases: tangent and near-tangent rays, rays through apexes,
//! along axes, sides, edges and faces, coincident faces in every boolean
//! at every scale, models far away and tiny. Every case asserts an exact
//! answer or one bounded by the rounding of its own inputs.

use glam::{DAffine3, DVec3};
use raycsg::csg::{Scratch, Solid};
use raycsg::load::{Format, parse_model, parse_scene};
use raycsg::query::Class;
use raycsg::ray::Ray;
use raycsg::render::scene::Scene;
use raycsg::render::trace::{RayCounts, Shading, Tracer, spawn, spawn_offset};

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
// Secondary rays leave their hit points cleanly
// ---------------------------------------------------------------------------

/// Convex primitives about the origin, about 2 across, each as a union with
/// a small sphere inside it: the same solid, but no longer one primitive,
/// so the renderer casts its shadow rays against it instead of skipping it.
const CONVEX: [(&str, &str); 6] = [
    ("sphere", "Sphere(r: 1)"),
    ("box", "Box(size: (2, 1.5, 1), center: true)"),
    ("cylinder", "Cylinder(h: 2, r: 0.8, center: true)"),
    ("cone", "Cone(h: 2, r1: 1, r2: 0, center: true)"),
    ("frustum", "Cone(h: 1.5, r1: 1, r2: 0.4, center: true)"),
    ("mesh", "Mesh(file: \"icosahedron.off\")"),
];

/// A regular icosahedron of circumradius ≈ 1.9, as OFF text: a convex mesh.
fn icosahedron_off() -> String {
    let phi = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v = Vec::new();
    for (a, b) in [(1.0, phi), (1.0, -phi), (-1.0, phi), (-1.0, -phi)] {
        v.push([0.0, a, b]);
        v.push([a, b, 0.0]);
        v.push([b, 0.0, a]);
    }
    // The faces are the vertex triples at mutual distance 2 (the edge),
    // turned outward.
    let p = |i: usize| DVec3::from(v[i]);
    let mut faces = Vec::new();
    for i in 0..12 {
        for j in i + 1..12 {
            for k in j + 1..12 {
                let edge = |a: usize, b: usize| ((p(a) - p(b)).length() - 2.0).abs() < 1e-9;
                if edge(i, j) && edge(j, k) && edge(i, k) {
                    let outward = (p(j) - p(i)).cross(p(k) - p(i)).dot(p(i)) > 0.0;
                    faces.push(if outward { [i, j, k] } else { [i, k, j] });
                }
            }
        }
    }
    assert_eq!(faces.len(), 20);
    let mut text = "OFF\n12 20 0\n".to_string();
    for q in &v {
        text += &format!("{:?} {:?} {:?}\n", q[0], q[1], q[2]);
    }
    for f in &faces {
        text += &format!("3 {} {} {}\n", f[0], f[1], f[2]);
    }
    text
}

/// Where the secondary-ray cases put the solids: scale, rotation (degrees)
/// and translation.
const PLACEMENTS: [(f64, (f64, f64, f64), f64); 7] = [
    (1.0, (0.0, 0.0, 0.0), 0.0),
    (1.0, (30.0, 40.0, 50.0), 0.0),
    (1e-6, (30.0, 40.0, 50.0), 0.0),
    (1e6, (90.0, 0.0, 45.0), 0.0),
    (1.0, (10.0, 70.0, 20.0), 1e7),
    (1e-3, (10.0, 70.0, 20.0), 1e4),
    (1e3, (0.0, 0.0, 0.0), -1e9),
];

/// A lit white Lambert scene of one convex solid, placed, under a
/// directional light with shadows and no ambient light: wherever the light
/// reaches, a pixel's colour is exactly the cosine between its normal and
/// the light, and a convex solid cannot shadow itself.
fn lambert_solid(prim: &str, scale: f64, rot: (f64, f64, f64), shift: f64, light: DVec3) -> Scene {
    // A torus is not convex, so it is never skipped and needs no company
    // (a ball at its centre would stand in its hole).
    let companion = if prim.starts_with("Torus") { "" } else { ", Sphere(r: 0.1)" };
    let text = format!(
        "Scene(
            ambient: (0, 0, 0),
            lights: [Directional(direction: ({}, {}, {}), color: (1, 1, 1), intensity: 1, shadows: true)],
            materials: {{ \"white\": Material(color: (1, 1, 1), ambient: 0, diffuse: 1, phong: 0) }},
            objects: [Union(
                material: \"white\",
                children: [{prim}{companion}],
                scale: {}, rotate: ({}, {}, {}), translate: ({}, {}, {}),
            )],
        )",
        n(light.x),
        n(light.y),
        n(light.z),
        n(scale),
        n(rot.0),
        n(rot.1),
        n(rot.2),
        n(shift),
        n(shift * 0.5),
        n(-shift * 0.25),
    );
    let dir = std::env::temp_dir().join(format!("raycsg-stability-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("icosahedron.off"), icosahedron_off()).unwrap();
    let name = dir.join("secondary.ron");
    let desc = parse_scene(&name.display().to_string(), &text, Format::Ron).unwrap_or_else(|e| panic!("{e}"));
    Scene::build(desc).unwrap_or_else(|e| panic!("{e}"))
}

/// A deterministic stream of numbers in [0, 1).
fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// No shadow acne: on every convex primitive, at every scale, under
/// rotation and far from the origin, seen from near and from 10⁸ sizes
/// away, every lit point gets exactly its Lambert cosine. A shadow ray
/// that met the surface it leaves would give 0.
#[test]
fn shadow_rays_never_meet_the_surface_they_leave() {
    let mut unit = uniform(7);
    let mut checked = 0;
    for (name, prim) in CONVEX {
        for (scale, rot, shift) in PLACEMENTS {
            for _ in 0..2 {
                let light = DVec3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5).normalize();
                let scene = lambert_solid(prim, scale, rot, shift, light);
                let tracer = Tracer::new(&scene, Shading::Whitted);
                let b = scene.objects[0].solid.bounds();
                let (c, size) = (b.center(), b.diagonal());
                let mut scratch = Scratch::default();
                for far in [4.0, 1e8] {
                    for _ in 0..150 {
                        let target = c + (DVec3::new(unit(), unit(), unit()) - 0.5) * (b.max - b.min) * 0.8;
                        let d = DVec3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5).normalize();
                        let ray = Ray::new(target - d * (size * far), d);
                        let mut counts = RayCounts::default();
                        let (color, hit) = tracer.camera_ray(&ray, &mut scratch, &mut counts);
                        let Some(hit) = hit else { continue };
                        let cos = hit.normal.dot(-light);
                        // Near the terminator the normal's own rounding decides.
                        if cos.abs() < 1e-6 {
                            continue;
                        }
                        let want = cos.max(0.0);
                        assert!(
                            (color.x - want).abs() <= 1e-9,
                            "{name} at scale {scale:e}, rotated {rot:?}, moved {shift:e}, seen from \
                             {far:e} sizes: colour {} where the light's cosine is {want} ({counts:?})",
                            color.x
                        );
                        checked += 1;
                    }
                }
            }
        }
    }
    assert!(checked > 5000, "only {checked} hits checked");
}

/// No self-intersection, below the renderer: from every hit, on every
/// convex primitive and placement, a ray started by `spawn` on the outer
/// side and leaving into that side never meets the solid again, and one
/// started on the inner side and going in starts inside it, down to grazing
/// angles of 10⁻³ rad. The start stays within 10⁻⁶ of the size of the
/// hit point, so it cannot jump across any wall the kernel keeps.
#[test]
fn spawned_rays_leave_the_surface_on_the_side_they_start() {
    let mut unit = uniform(11);
    let mut checked = 0;
    for (name, prim) in CONVEX {
        for (scale, rot, shift) in PLACEMENTS {
            let scene = lambert_solid(prim, scale, rot, shift, DVec3::Z);
            let solid = &scene.objects[0].solid;
            let b = solid.bounds();
            let (c, size) = (b.center(), b.diagonal());
            let fused = solid.tolerance().linear;
            for _ in 0..200 {
                let target = c + (DVec3::new(unit(), unit(), unit()) - 0.5) * (b.max - b.min) * 0.8;
                let d = DVec3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5).normalize();
                let ray = Ray::new(target - d * (size * 4.0), d);
                let spans = solid.spans(&ray, 0.0, f64::INFINITY);
                let Some(first) = spans.as_slice().first() else { continue };
                let p = ray.at(first.enter.t);
                let n = solid.normal(&ray, &first.enter);
                let off = spawn_offset(&ray, p, n, fused);
                let (out, inn) = (spawn(p, n, off), spawn(p, -n, off));
                assert!((out - p).length() <= 1e-6 * size && (inn - p).length() <= 1e-6 * size, "{name}");
                for grazing in [1.0_f64, 0.3, 1e-3] {
                    // A direction at angle ≈ acos(grazing) from the tangent plane.
                    let t = n.any_orthonormal_vector();
                    let dir = (t * (1.0 - grazing * grazing).sqrt() + n * grazing).normalize();
                    let away = solid.spans(&Ray::from_unit(out, dir), 0.0, f64::INFINITY);
                    let at = |s: &raycsg::span::Span| (s.enter.t, s.exit.t);
                    assert!(
                        away.as_slice().iter().all(|s| s.exit.t <= 0.0),
                        "{name} at scale {scale:e}, rotated {rot:?}, moved {shift:e}: a ray leaving {p} \
                         at {grazing} meets the solid again: {:?}",
                        away.as_slice().iter().map(at).collect::<Vec<_>>()
                    );
                    let dir_in = (t * (1.0 - grazing * grazing).sqrt() - n * grazing).normalize();
                    let into = solid.spans(&Ray::from_unit(inn, dir_in), f64::NEG_INFINITY, f64::INFINITY);
                    assert!(
                        into.as_slice().iter().any(|s| s.enter.t <= 0.0 && 0.0 < s.exit.t),
                        "{name} at scale {scale:e}, rotated {rot:?}, moved {shift:e}: a ray entering at {p} \
                         at {grazing} does not start inside: {:?}",
                        into.as_slice().iter().map(at).collect::<Vec<_>>()
                    );
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 10_000, "only {checked} rays checked");
}

/// The same for the torus, which is not convex: a ray spawned outside and
/// leaving along the normal meets the torus again only across the hole
/// (at least 2(R − r) away), and one spawned inside and going in at any
/// angle starts inside.
#[test]
fn spawned_rays_leave_a_torus_cleanly() {
    let mut unit = uniform(13);
    let (big, small) = (1.0, 0.3);
    let mut checked = 0;
    for (scale, rot, shift) in PLACEMENTS {
        let prim = format!("Torus(major: {big}, minor: {small})");
        let scene = lambert_solid(&prim, scale, rot, shift, DVec3::Z);
        let solid = &scene.objects[0].solid;
        let b = solid.bounds();
        let (c, size) = (b.center(), b.diagonal());
        let fused = solid.tolerance().linear;
        for _ in 0..400 {
            let target = c + (DVec3::new(unit(), unit(), unit()) - 0.5) * (b.max - b.min) * 0.8;
            let d = DVec3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5).normalize();
            let ray = Ray::new(target - d * (size * 4.0), d);
            let spans = solid.spans(&ray, 0.0, f64::INFINITY);
            let Some(first) = spans.as_slice().first() else { continue };
            let p = ray.at(first.enter.t);
            let n = solid.normal(&ray, &first.enter);
            let off = spawn_offset(&ray, p, n, fused);
            let (out, inn) = (spawn(p, n, off), spawn(p, -n, off));
            let away = solid.spans(&Ray::from_unit(out, n), 0.0, f64::INFINITY);
            let across = 2.0 * (big - small) * scale * (1.0 - 1e-9);
            assert!(
                away.as_slice().iter().all(|s| s.exit.t <= 0.0 || s.enter.t >= across),
                "scale {scale:e}, rotated {rot:?}, moved {shift:e}: a ray leaving {p} along the normal meets \
                 the torus within {across:e}"
            );
            for grazing in [1.0_f64, 0.3, 1e-3] {
                let t = n.any_orthonormal_vector();
                let dir_in = (t * (1.0 - grazing * grazing).sqrt() - n * grazing).normalize();
                let into = solid.spans(&Ray::from_unit(inn, dir_in), f64::NEG_INFINITY, f64::INFINITY);
                assert!(
                    into.as_slice().iter().any(|s| s.enter.t <= 0.0 && 0.0 < s.exit.t),
                    "scale {scale:e}, rotated {rot:?}, moved {shift:e}: a ray entering at {p} at {grazing} \
                     does not start inside"
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 2_000, "only {checked} rays checked");
}

/// A 20 × 20 grid of rays, made by `ray` from points spaced 0.09 apart
/// in [−0.9, 0.81]².
fn grid_20x20(ray: impl Fn(f64, f64) -> Ray) -> Vec<Ray> {
    (0..20)
        .flat_map(|i| (0..20).map(move |j| (-0.9 + 0.09 * f64::from(i), -0.9 + 0.09 * f64::from(j))))
        .map(|(x, y)| ray(x, y))
        .collect()
}

/// Every ray of `rays` hits a surface facing the directional `light`
/// (cosine above 0.5), and with `shadows` every such pixel is dark, without
/// them every one is lit by exactly its Lambert cosine (white, diffuse 1).
#[track_caller]
fn assert_shadowed_exactly(tracer: &Tracer, rays: Vec<Ray>, light: DVec3, shadows: bool, what: &str) {
    let (mut lit, mut dark) = (0, 0);
    let mut scratch = Scratch::default();
    for ray in &rays {
        let (color, hit) = tracer.camera_ray(ray, &mut scratch, &mut RayCounts::default());
        let Some(hit) = hit else { panic!("{what} is missed by {ray:?}") };
        let cos = hit.normal.dot(-light);
        assert!(cos > 0.5, "{what} faces the light: {cos}");
        if color.x == 0.0 {
            dark += 1;
        } else if (color.x - cos).abs() <= 1e-9 {
            lit += 1;
        }
    }
    let n = rays.len();
    if shadows {
        assert_eq!((dark, lit), (n, 0), "{what}: light leaks in");
    } else {
        assert_eq!((dark, lit), (0, n), "{what}: not lit without shadows");
    }
}

/// No light leaks through thin walls: inside a hollow box whose walls are
/// 10⁻⁶ of its size thick, at every scale and far from the origin, the
/// floor of the cavity lies in the shadow of its ceiling, pixel by pixel,
/// under a light from above; with the ceiling's shadow off (no lights'
/// shadows), the same pixels are lit.
#[test]
fn thin_walls_keep_the_light_out() {
    for (scale, rot, shift) in PLACEMENTS {
        for shadows in [true, false] {
            let wall = 1e-6;
            let inner = 2.0 - 2.0 * wall;
            // The scene's order: scale, then rotate, then translate.
            let r = raycsg::transform::rotate_xyz(DVec3::new(rot.0, rot.1, rot.2)).unwrap();
            let world = |v: DVec3| r.transform_vector3(v * scale);
            // From above, as the cavity is turned.
            let light = world(DVec3::new(0.1, 0.2, -1.0)).normalize();
            let text = format!(
                "Scene(
                    ambient: (0, 0, 0),
                    lights: [Directional(direction: ({}, {}, {}), color: (1, 1, 1), intensity: 1, shadows: {shadows})],
                    materials: {{ \"white\": Material(color: (1, 1, 1), ambient: 0, diffuse: 1, phong: 0) }},
                    objects: [Difference(
                        material: \"white\",
                        children: [Box(size: 2, center: true), Box(size: {}, center: true)],
                        scale: {}, rotate: ({}, {}, {}), translate: ({}, {}, {}),
                    ),]
                )",
                n(light.x),
                n(light.y),
                n(light.z),
                n(inner),
                n(scale),
                n(rot.0),
                n(rot.1),
                n(rot.2),
                n(shift),
                n(shift * 0.5),
                n(-shift * 0.25),
            );
            let scene = Scene::build(parse_scene("cavity.ron", &text, Format::Ron).unwrap()).unwrap();
            let tracer = Tracer::new(&scene, Shading::Whitted);
            let solid = &scene.objects[0].solid;
            let c = solid.bounds().center();
            // From the cavity's centre, rays down to its floor (local z = −1 + wall).
            let rays = grid_20x20(|x, y| Ray::new(c, world(DVec3::new(x, y, -1.0))));
            let what =
                format!("scale {scale:e}, rotated {rot:?}, moved {shift:e}, shadows {shadows}: the floor");
            assert_shadowed_exactly(&tracer, rays, light, shadows, &what);
        }
    }
}

/// No light leaks into a narrow gap: a block under a lid 10⁻⁶ of its
/// size thick, 10⁻⁶ above it, is dark under a light from above, pixel by
/// pixel, at every scale and far from the origin, while a ball 10⁵ times
/// larger stands in the same scene (its tolerance, 10³ times the gap, is
/// not the block's: an offset of the scene's largest tolerance would start
/// the shadow rays above the lid). Without shadows the same pixels are lit.
#[test]
fn light_does_not_leak_between_a_lid_and_its_block() {
    for (scale, rot, shift) in PLACEMENTS {
        for shadows in [true, false] {
            let gap = 1e-6;
            let r = raycsg::transform::rotate_xyz(DVec3::new(rot.0, rot.1, rot.2)).unwrap();
            let shift3 = DVec3::new(shift, shift * 0.5, -shift * 0.25);
            let world_point = |v: DVec3| shift3 + r.transform_vector3(v * scale);
            let light = r.transform_vector3(DVec3::new(0.1, 0.2, -1.0)).normalize();
            let ball = world_point(DVec3::new(0.0, 0.0, -3e5));
            let place = format!(
                "scale: {}, rotate: ({}, {}, {}), translate: ({}, {}, {})",
                n(scale),
                n(rot.0),
                n(rot.1),
                n(rot.2),
                n(shift3.x),
                n(shift3.y),
                n(shift3.z)
            );
            let text = format!(
                "Scene(
                    ambient: (0, 0, 0),
                    lights: [Directional(direction: ({}, {}, {}), color: (1, 1, 1), intensity: 1, shadows: {shadows})],
                    materials: {{ \"white\": Material(color: (1, 1, 1), ambient: 0, diffuse: 1, phong: 0) }},
                    objects: [
                        Union(children: [Box(size: (2, 2, 1), translate: (-1, -1, -1))], material: \"white\", {place}),
                        Union(children: [Box(size: (2, 2, {}), translate: (-1, -1, {}))], material: \"white\", {place}),
                        Sphere(r: {}, translate: ({}, {}, {}), material: \"white\"),
                    ],
                )",
                n(light.x),
                n(light.y),
                n(light.z),
                n(gap),
                n(gap),
                n(1e5 * scale),
                n(ball.x),
                n(ball.y),
                n(ball.z),
            );
            let scene = Scene::build(parse_scene("lid.ron", &text, Format::Ron).unwrap()).unwrap();
            let tracer = Tracer::new(&scene, Shading::Whitted);
            // From the middle of the gap, rays down to the block's top.
            let eye = world_point(DVec3::new(0.0, 0.0, gap / 2.0));
            let rays = grid_20x20(|x, y| Ray::new(eye, world_point(DVec3::new(x, y, 0.0)) - eye));
            let what = format!(
                "scale {scale:e}, rotated {rot:?}, moved {shift:e}, shadows {shadows}: the block's top"
            );
            assert_shadowed_exactly(&tracer, rays, light, shadows, &what);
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

/// The volume of a sphere minus a sphere 10⁻⁶ smaller, centred and moved
/// off centre by a tenth of the gap (the same volume): the closed form
/// `4π/3 (1 − r³)` within the reported bound, and the bound within the
/// request.
#[test]
fn a_shell_one_millionth_thick_has_its_closed_form_volume() {
    let inner = 0.999_999_f64;
    // 1 − r³ = (1 − r)(1 + r + r²), with 1 − r exact (Sterbenz).
    let exact = 4.0 / 3.0 * std::f64::consts::PI * (1.0 - inner) * (1.0 + inner + inner * inner);
    for shift in [0.0, 1e-7] {
        let s = solid(&format!(
            "Difference(children: [Sphere(r: 1), Sphere(r: {}, translate: ({}, 0, 0))])",
            n(inner),
            n(shift)
        ));
        let v = s.volume(1e-4);
        let err = (v.volume - exact).abs();
        assert!(
            err <= v.error_bound,
            "shift {shift}: {} is {err:e} from {exact}, bound {:e}",
            v.volume,
            v.error_bound
        );
        assert!(v.error_bound <= 1e-4 * exact, "shift {shift}: bound {:e}", v.error_bound);
    }
}

/// Grazing rays on a wall 10⁻⁶ thick, at every scale: a ray at angle θ to
/// the wall crosses it along `h / sin θ` down to θ = 10⁻⁶ rad (a chord a
/// million times the thickness); a ray parallel to it inside the wall is
/// inside along its whole width, and one parallel just outside misses.
#[test]
fn grazing_rays_cross_a_thin_wall_along_the_closed_form_length() {
    let h = 1e-6;
    for scale in SCALES {
        let s = solid(&format!(
            "Union(children: [Box(size: (2, 2, {}), translate: (-1, -1, {}))], scale: {})",
            n(h),
            n(-h / 2.0),
            n(scale)
        ));
        for theta in [0.5_f64, 1e-2, 1e-4, 1e-6] {
            let d = DVec3::new(theta.cos(), 0.0, theta.sin());
            // Through the wall's middle at x = 0.
            let o = -d * (0.5 * scale);
            let got = ends(&s, o, d);
            assert_eq!(got.len(), 1, "scale {scale:e}, θ {theta:e}: {got:?}");
            let (t0, t1) = got[0];
            let want = h * scale / theta.sin();
            // The crossing's ends move by the wall planes' rounding over sin θ.
            let bound = 64.0 * f64::EPSILON * scale / theta.sin();
            assert!(
                ((t1 - t0) - want).abs() <= bound && ((t0 + t1) / 2.0 - 0.5 * scale).abs() <= bound,
                "scale {scale:e}, θ {theta:e}: [{t0}, {t1}] against a chord of {want:e} ± {bound:e}"
            );
        }
        for (z, inside) in [(0.0, true), (0.4 * h, true), (0.6 * h, false), (-0.6 * h, false)] {
            let got = ends(&s, DVec3::new(-2.0, 0.3, z) * scale, DVec3::X);
            let want: &[(f64, f64)] = if inside { &[(1.0, 3.0)] } else { &[] };
            assert_eq!(got.len(), want.len(), "scale {scale:e}, parallel at z = {z:e}: {got:?}");
            for (g, w) in got.iter().zip(want) {
                assert!((g.0 - w.0 * scale).abs() <= 4.0 * f64::EPSILON * scale, "{g:?}");
                assert!((g.1 - w.1 * scale).abs() <= 4.0 * f64::EPSILON * scale, "{g:?}");
            }
        }
    }
}

// ===========================================================================
// Span ends against a double-double reference
//
// Self-contained: everything this block needs is defined in it. For each
// hard case the kernel's span ends (Solid::build + spans, a lone primitive)
// are compared with the same crossings computed in double-double
// (twofloat, about 106 bits) from the same f64 inputs: the world ray and
// the leaf's composed `world_from_local` as stored; the inverse map, the
// move into the local frame and the solve are all done in double-double.
//
// The error of an end is |t − t_ref| in units of
//
//     ε · (M + κ · L / |d_local|)
//
// where ε is f64's machine epsilon, M the magnitude of the hit (the largest
// of |t|, the origin's and the hit point's largest coordinate), κ the
// crossing's condition number (1/|cos| of the angle at a plane; R/√disc
// for a quadric of largest radius R, which is r/h for a chord of half
// length h, the existing tests' d/√(r² − d²)), and L the magnitude of the
// local origin's terms (what the kernel's own noise estimate uses). So a
// well-conditioned crossing is held to a fixed number of ulps of the hit's
// magnitude, and a near-tangent one to that many times its condition.
//
// Worst errors measured (`cargo test --release --test stability
// span_ends -- --nocapture` prints this table), against a bound of
// REF_BOUND = 4 units:
//
//   class                                      units   ulps of M   dropped
//   scales 1e-6 … 1e6 (4 primitives, rotated)   0.71    15          0
//   translations 1e3 … 1e7                      0.39    21          0
//   rotated frames                              0.69    3.0         0
//   near-tangent r(1 − 1e-12)                   0.26    2.4e5       0
//   near-tangent r(1 − 1e-12), rotated          0.59    6.6e5       0
//   near-tangent r(1 − 1e-9), 1e3 r away        0.37    2.2e4       0
//   near-tangent r(1 − 1e-12), 1e3 r away       -       -           all 180
//   near-tangent r(1 + 1e-12), all placements   no span, as the reference
//   cone rays near the apex (1e-3 … 1e-12)      0.60    2.5e7       0
//   cylinder side rays (1e-2 … 1e-8 rad, axis)  0.47    8.7e7       0
//   cone rays along a generator (± 1e-3 … 0)    0.50    1.2e2       0
//   rays from 1e3 … 1e6 away (rotated)          0.91    6.4         0
//
// Every end is within one unit: the kernel's span ends are as accurate as
// the rounding of its inputs allows. The large values in ulps of M are
// the condition numbers at work (κ ≈ 7e5 at a 1e-12 gap, 1e8 at a 1e-8
// grazing angle), not kernel error. The chords 1e-12 inside a primitive
// 1e3 radii from the origin are dropped by policy: the gap is 9 ulps of
// the coordinates, within the kernel's noise of tangency (TANGENT_ULPS).
// ===========================================================================

mod reference {
    use glam::{DAffine3, DVec3};
    use raycsg::model::Primitive;
    use twofloat::TwoFloat as Dd;

    fn dd(x: f64) -> Dd {
        Dd::from(x)
    }

    /// A 3-vector in double-double.
    #[derive(Clone, Copy)]
    pub struct V([Dd; 3]);

    impl V {
        pub fn of(v: DVec3) -> Self {
            Self([dd(v.x), dd(v.y), dd(v.z)])
        }
        pub fn hi(&self) -> DVec3 {
            DVec3::new(self.0[0].hi(), self.0[1].hi(), self.0[2].hi())
        }
    }

    /// The local ray of the world ray `(o, d)` under `world_from_local`,
    /// inverted in double-double: `(o_local, d_local)`.
    pub fn local_ray(m: &DAffine3, o: DVec3, d: DVec3) -> (V, V) {
        let c = [m.matrix3.x_axis, m.matrix3.y_axis, m.matrix3.z_axis];
        // a[i][j]: row i, column j.
        let a = |i: usize, j: usize| dd(c[j][i]);
        let cof = |i: usize, j: usize| {
            let (r0, r1) = ((i + 1) % 3, (i + 2) % 3);
            let (c0, c1) = ((j + 1) % 3, (j + 2) % 3);
            a(r0, c0) * a(r1, c1) - a(r0, c1) * a(r1, c0)
        };
        let det = a(0, 0) * cof(0, 0) + a(0, 1) * cof(0, 1) + a(0, 2) * cof(0, 2);
        // inverse[i][j] = cof(j, i) / det.
        let inv = |i: usize, j: usize| cof(j, i) / det;
        let apply = |v: [Dd; 3]| {
            let mut out = [dd(0.0); 3];
            for (i, o) in out.iter_mut().enumerate() {
                *o = inv(i, 0) * v[0] + inv(i, 1) * v[1] + inv(i, 2) * v[2];
            }
            V(out)
        };
        let t = m.translation;
        let rel = [dd(o.x) - dd(t.x), dd(o.y) - dd(t.y), dd(o.z) - dd(t.z)];
        (apply(rel), apply(V::of(d).0))
    }

    /// One end of the reference span: t and the condition number.
    #[derive(Clone, Copy, Debug)]
    pub struct End {
        pub t: Dd,
        pub kappa: f64,
    }

    /// An interval with its ends.
    type Iv = (End, End);

    /// `a < b`, also for infinities (which twofloat orders as invalid).
    fn lt(a: Dd, b: Dd) -> bool {
        if a.hi() == b.hi() { a.lo() < b.lo() } else { a.hi() < b.hi() }
    }

    fn inf(sign: f64) -> End {
        End { t: dd(sign * f64::INFINITY), kappa: 0.0 }
    }

    fn clip(s: Iv, o: Dd, d: Dd, lo: f64, hi: f64, dlen: f64) -> Option<Iv> {
        if d.hi() == 0.0 {
            return (!lt(o, dd(lo)) && !lt(dd(hi), o)).then_some(s);
        }
        let kappa = dlen / d.hi().abs();
        let ta = End { t: (dd(lo) - o) / d, kappa };
        let tb = End { t: (dd(hi) - o) / d, kappa };
        let (n, f) = if d.hi() > 0.0 { (ta, tb) } else { (tb, ta) };
        let t0 = if lt(s.0.t, n.t) { n } else { s.0 };
        let t1 = if lt(f.t, s.1.t) { f } else { s.1 };
        (!lt(t1.t, t0.t)).then_some((t0, t1))
    }

    /// The quadric side `x² + y² + s z² − (w0 + wd t)²` along the ray:
    /// the pieces of the line inside it (`<= 0`).
    fn quadric(o: &V, d: &V, s: f64, w0: Dd, wd: Dd, big_r: f64) -> Vec<Iv> {
        let [ox, oy, oz] = o.0;
        let [dx, dy, dz] = d.0;
        let s = dd(s);
        let a = dx * dx + dy * dy + s * dz * dz - wd * wd;
        let b = ox * dx + oy * dy + s * oz * dz - w0 * wd;
        let c = ox * ox + oy * oy + s * oz * oz - w0 * w0;
        if a.hi() == 0.0 {
            // Parallel to the axis (cylinder) or to a generator (cone).
            if b.hi() == 0.0 {
                return if c.hi() <= 0.0 { vec![(inf(-1.0), inf(1.0))] } else { vec![] };
            }
            let t = End { t: -c / (dd(2.0) * b), kappa: f64::INFINITY };
            return if b.hi() > 0.0 { vec![(inf(-1.0), t)] } else { vec![(t, inf(1.0))] };
        }
        let disc = b * b - a * c;
        if disc.hi() <= 0.0 {
            return if a.hi() > 0.0 { vec![] } else { vec![(inf(-1.0), inf(1.0))] };
        }
        let sq = disc.sqrt();
        let q = if b.hi() >= 0.0 { -(b + sq) } else { sq - b };
        let (mut x, mut y) = (q / a, c / q);
        if lt(y, x) {
            std::mem::swap(&mut x, &mut y);
        }
        let kappa = big_r * d.hi().length() / sq.hi();
        let (x, y) = (End { t: x, kappa }, End { t: y, kappa });
        if a.hi() > 0.0 { vec![(x, y)] } else { vec![(inf(-1.0), x), (y, inf(1.0))] }
    }

    /// The span of the local ray inside `prim`, if any.
    pub fn span(prim: &Primitive, o: &V, d: &V) -> Option<Iv> {
        let everything = (inf(-1.0), inf(1.0));
        let dlen = d.hi().length();
        let [ox, oy, oz] = o.0;
        let [dx, dy, dz] = d.0;
        match *prim {
            Primitive::Sphere { r } => quadric(o, d, 1.0, dd(r), dd(0.0), r).pop(),
            Primitive::Cuboid { min, max } => {
                let s = clip(everything, ox, dx, min.x, max.x, dlen)?;
                let s = clip(s, oy, dy, min.y, max.y, dlen)?;
                clip(s, oz, dz, min.z, max.z, dlen)
            }
            Primitive::Cylinder { r, z0, z1 } => {
                let side = quadric(o, d, 0.0, dd(r), dd(0.0), r).pop()?;
                clip(side, oz, dz, z0, z1, dlen)
            }
            Primitive::Cone { r0, r1, z0, z1 } => {
                let k = (dd(r1) - dd(r0)) / (dd(z1) - dd(z0));
                let w0 = dd(r0) + k * (oz - dd(z0));
                let wd = k * dz;
                let mut hull: Option<Iv> = None;
                for p in quadric(o, d, 0.0, w0, wd, r0.max(r1)) {
                    let Some(p) = clip(p, oz, dz, z0, z1, dlen) else { continue };
                    hull = Some(match hull {
                        None => p,
                        Some(h) => (
                            if lt(p.0.t, h.0.t) { p.0 } else { h.0 },
                            if lt(h.1.t, p.1.t) { p.1 } else { h.1 },
                        ),
                    });
                }
                hull.filter(|h| h.0.t.hi().is_finite() && h.1.t.hi().is_finite())
            }
            _ => None,
        }
    }
}

/// The unit of the reference errors (see the block's comment), measured,
/// and the bound each class must meet in it.
const REF_BOUND: f64 = 4.0;

/// One class of hard cases: its worst error, the rays checked, and the
/// number whose hit or miss the kernel decided differently from the
/// reference within its stated tolerance (allowed: a span shorter than the
/// tolerance is dropped, a chord within the noise of tangency is none).
#[derive(Debug, Default)]
struct RefWorst {
    worst: f64,
    worst_ulps: f64,
    rays: usize,
    ends: usize,
    dropped: usize,
}

/// Checks every ray of `rays` against `s` (a lone primitive), updates
/// `acc`, and panics naming `what` if an end is off by more than the bound.
fn check_against_reference(what: &str, s: &Solid, rays: &[Ray], acc: &mut RefWorst) {
    use twofloat::TwoFloat;
    assert_eq!(s.leaves().len(), 1, "{what}: a lone primitive");
    let leaf = &s.leaves()[0];
    let m = &leaf.world_from_local;
    let inv = &leaf.local_from_world;
    let size = leaf.prim.local_bounds().diagonal();
    for ray in rays {
        acc.rays += 1;
        let (o, d) = reference::local_ray(m, ray.origin, ray.dir);
        let want = reference::span(&leaf.prim, &o, &d);
        let got = s.spans(ray, f64::NEG_INFINITY, f64::INFINITY);
        let eps = s.tolerance().for_ray(ray.origin);
        let got: Vec<_> = got.as_slice().iter().map(|x| (x.enter.t, x.exit.t)).collect();
        let mag = (inv.matrix3.abs() * ray.origin.abs() + inv.translation.abs()).max_element() + size;
        let noise = raycsg::tol::TANGENT_ULPS * f64::EPSILON * mag;
        let dlen = d.hi().length();
        match (want, got.as_slice()) {
            (None, []) => {}
            (Some((a, b)), []) => {
                // Allowed only when the tolerance drops it or the kernel's
                // noise says tangent: a chord no longer than what a move of
                // the ray by `noise` can close.
                let len = (b.t - a.t).hi();
                let closable = len <= eps || 0.5 * len * dlen <= (2.0 * size * noise).sqrt();
                assert!(closable, "{what}: kernel lost a span of length {len:e} on {ray:?}");
                acc.dropped += 1;
            }
            (None, [g]) => panic!("{what}: kernel found {g:?} where the reference has none, on {ray:?}"),
            (Some((a, b)), [g]) => {
                for (got, end) in [(g.0, a), (g.1, b)] {
                    let t = end.t.hi();
                    let hit = ray.origin + ray.dir * t;
                    let big_m = t.abs().max(ray.origin.abs().max_element()).max(hit.abs().max_element());
                    let unit = f64::EPSILON * (big_m + end.kappa * mag / dlen);
                    let err = (TwoFloat::from(got) - end.t).hi().abs();
                    let e = err / unit;
                    assert!(
                        e <= REF_BOUND,
                        "{what}: end {got} vs reference {t} (κ {:.3e}): {e:.1} units > {REF_BOUND}, on {ray:?}",
                        end.kappa
                    );
                    acc.worst = acc.worst.max(e);
                    acc.worst_ulps = acc.worst_ulps.max(err / (f64::EPSILON * big_m));
                    acc.ends += 1;
                }
            }
            (_, many) => panic!("{what}: a lone convex primitive gave {many:?}"),
        }
    }
}

/// A reproducible stream in [0, 1).
struct RefRng(u64);

impl RefRng {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn dir(&mut self) -> DVec3 {
        let z = 2.0 * self.unit() - 1.0;
        let phi = std::f64::consts::TAU * self.unit();
        let s = (1.0 - z * z).sqrt();
        DVec3::new(s * phi.cos(), s * phi.sin(), z)
    }
}

/// `n` rays aimed at random points of the solid's box, from twice its size away.
fn ref_probe_rays(s: &Solid, n: usize, rng: &mut RefRng) -> Vec<Ray> {
    let b = s.bounds();
    let (c, size) = (b.center(), b.diagonal());
    (0..n)
        .map(|_| {
            let p = DVec3::new(rng.unit(), rng.unit(), rng.unit()) - 0.5;
            let target = c + p * (b.max - b.min) * 0.9;
            let d = rng.dir();
            Ray::new(target - d * size * 2.0, d)
        })
        .collect()
}

const REF_PRIMS: [&str; 4] = [
    "Sphere(r: 1)",
    "Box(size: (1, 2, 3), center: true)",
    "Cylinder(r: 1, h: 2, center: true)",
    "Cone(r1: 1, r2: 0.25, h: 2, center: true)",
];

fn ref_placed(p: &str, scale: f64, rot: (f64, f64, f64), shift: DVec3) -> Solid {
    solid(&format!(
        "Union(children: [{p}], scale: {}, rotate: ({}, {}, {}), translate: ({}, {}, {}))",
        n(scale),
        n(rot.0),
        n(rot.1),
        n(rot.2),
        n(shift.x),
        n(shift.y),
        n(shift.z)
    ))
}

#[test]
fn span_ends_match_a_double_double_reference() {
    let mut rng = RefRng(0xD1B5_4A32_D192_ED03);
    let mut table: Vec<(String, RefWorst)> = Vec::new();
    let zero = DVec3::ZERO;
    let rots = [(0.0, 0.0, 0.0), (30.0, 40.0, 50.0), (90.0, 0.0, 45.0), (0.1, 33.3, 77.7)];

    // Scales 1e-6 … 1e6, every primitive, unrotated and rotated.
    let mut acc = RefWorst::default();
    for p in REF_PRIMS {
        for scale in [1e-6, 1e-3, 1.0, 1e3, 1e6] {
            for rot in [rots[0], rots[3]] {
                let s = ref_placed(p, scale, rot, zero);
                let rays = ref_probe_rays(&s, 60, &mut rng);
                check_against_reference(&format!("{p} at scale {scale} {rot:?}"), &s, &rays, &mut acc);
            }
        }
    }
    table.push(("scales 1e-6 … 1e6".into(), acc));

    // Translations up to 1e7 (rays from near the model).
    let mut acc = RefWorst::default();
    for p in REF_PRIMS {
        for shift in [1e3, 1e5, 1e7] {
            let offset = DVec3::new(shift, -0.5 * shift, 0.25 * shift);
            let s = ref_placed(p, 1.0, rots[1], offset);
            let rays = ref_probe_rays(&s, 60, &mut rng);
            check_against_reference(&format!("{p} at {offset}"), &s, &rays, &mut acc);
        }
    }
    table.push(("translations 1e3 … 1e7".into(), acc));

    // Rotated frames, at unit scale.
    let mut acc = RefWorst::default();
    for p in REF_PRIMS {
        for rot in rots {
            let s = ref_placed(p, 1.0, rot, zero);
            let rays = ref_probe_rays(&s, 60, &mut rng);
            check_against_reference(&format!("{p} rotated {rot:?}"), &s, &rays, &mut acc);
        }
    }
    table.push(("rotated frames".into(), acc));

    // Near-tangent rays, r(1 − 1e-12) and r(1 + 1e-12), from random
    // directions, for the sphere, the cylinder side and the cone side (at
    // the height where its radius is 3r/4), under rotation and translation.
    for (place, rot, far) in [("", rots[0], 0.0), (", rotated", rots[1], 0.0), (", 1e3 r away", rots[3], 1e3)]
    {
        let (mut inside, mut outside, mut wider) =
            (RefWorst::default(), RefWorst::default(), RefWorst::default());
        for r in [1e-6, 1.0, 1e6] {
            let shift = far * r;
            let offset = DVec3::new(shift, 0.3 * shift, -0.7 * shift);
            let ball = ref_placed(&format!("Sphere(r: {})", n(r)), 1.0, rot, offset);
            let tube = ref_placed(
                &format!("Cylinder(r: {}, h: {}, center: true)", n(r), n(4.0 * r)),
                1.0,
                rot,
                offset,
            );
            let cone = ref_placed(&format!("Cone(r1: {}, r2: 0, h: {})", n(r), n(r)), 1.0, rot, offset);
            for (what, s, rc, z) in
                [("sphere", &ball, r, 0.0), ("cylinder", &tube, r, 0.0), ("cone", &cone, 0.75 * r, 0.25 * r)]
            {
                let m = s.leaves()[0].world_from_local;
                let mut gaps = vec![(1.0 - 1e-12, &mut inside), (1.0 + 1e-12, &mut outside)];
                if far > 0.0 {
                    gaps.push((1.0 - 1e-9, &mut wider));
                }
                for (q, acc) in gaps {
                    let rays: Vec<Ray> = (0..20)
                        .map(|_| {
                            let phi = std::f64::consts::TAU * rng.unit();
                            let (d, u) = if what == "sphere" {
                                let d = rng.dir();
                                let u = d.any_orthonormal_vector();
                                let w = d.cross(u);
                                (d, u * phi.cos() + w * phi.sin())
                            } else {
                                let d = DVec3::new(phi.cos(), phi.sin(), 0.0);
                                (d, DVec3::new(-d.y, d.x, 0.0))
                            };
                            let p = u * (rc * q) + DVec3::new(0.0, 0.0, z);
                            let o = p - d * (10.0 * r);
                            Ray::new(m.transform_point3(o), m.transform_vector3(d))
                        })
                        .collect();
                    let label = format!("{what} r {r} at {q} {rot:?} + {offset}");
                    check_against_reference(&label, s, &rays, acc);
                }
            }
        }
        // Near the origin every chord 1e-12 inside is kept; 1e3 radii away
        // the gap (9 ulps of the coordinates) is within the kernel's noise
        // of tangency, and check_against_reference has checked that each
        // dropped chord is one that noise can close.
        if far == 0.0 {
            assert_eq!(inside.dropped, 0, "near-tangent{place}: chords lost");
        } else {
            assert_eq!(wider.dropped, 0, "near-tangent 1e-9{place}: chords lost");
            table.push((format!("near-tangent r(1 − 1e-9){place}"), wider));
        }
        assert_eq!(outside.ends, 0, "near-tangent{place}: spans outside");
        table.push((format!("near-tangent r(1 − 1e-12){place}"), inside));
        table.push((format!("near-tangent r(1 + 1e-12){place}"), outside));
    }

    // Cone rays near the apex: from above, down into the cone within its
    // half-angle, passing 1e-3 … 1e-12 of the height from the apex.
    let mut acc = RefWorst::default();
    for (rot, scale) in [(rots[0], 1.0), (rots[1], 1.0), (rots[3], 1e3)] {
        let cone = ref_placed("Cone(r1: 1, r2: 0, h: 2)", scale, rot, zero);
        let m = cone.leaves()[0].world_from_local;
        let apex = DVec3::new(0.0, 0.0, 2.0);
        for delta in [1e-3, 1e-6, 1e-9, 1e-12] {
            let rays: Vec<Ray> = (0..20)
                .map(|_| {
                    let phi = std::f64::consts::TAU * rng.unit();
                    // Half-angle atan(1/2): slopes below 0.4 enter by the side.
                    let slope = 0.4 * rng.unit();
                    let d = DVec3::new(slope * phi.cos(), slope * phi.sin(), -1.0).normalize();
                    let off = d.any_orthonormal_vector() * (2.0 * delta);
                    let o = apex + off - d * 3.0;
                    Ray::new(m.transform_point3(o), m.transform_vector3(d))
                })
                .collect();
            check_against_reference(
                &format!("cone apex δ {delta} {rot:?} × {scale}"),
                &cone,
                &rays,
                &mut acc,
            );
        }
    }
    table.push(("cone rays near the apex".into(), acc));

    // Cylinder side rays: nearly along the axis (angles 1e-2 … 1e-8),
    // entering or leaving through the side at a grazing angle, and exactly
    // along the axis at half the radius.
    let mut acc = RefWorst::default();
    for (rot, scale) in [(rots[0], 1.0), (rots[1], 1.0), (rots[3], 1e-3)] {
        let tube = ref_placed("Cylinder(r: 1, h: 2, center: true)", scale, rot, zero);
        let m = tube.leaves()[0].world_from_local;
        for theta in [1e-2, 1e-4, 1e-6, 1e-8, 0.0] {
            let rays: Vec<Ray> = (0..20)
                .map(|_| {
                    let phi = std::f64::consts::TAU * rng.unit();
                    let d = DVec3::new(theta * phi.cos(), theta * phi.sin(), 1.0).normalize();
                    // Crossing the side at a random height.
                    let rho = if theta == 0.0 { 0.5 } else { 1.0 };
                    let p = DVec3::new(rho * phi.cos(), rho * phi.sin(), 2.0 * rng.unit() - 1.0);
                    let o = p - d * 3.0;
                    Ray::new(m.transform_point3(o), m.transform_vector3(d))
                })
                .collect();
            check_against_reference(
                &format!("cylinder side θ {theta} {rot:?} × {scale}"),
                &tube,
                &rays,
                &mut acc,
            );
        }
    }
    table.push(("cylinder side rays".into(), acc));

    // Cone rays nearly along a generator (a ≈ 0 in the quadratic), for a
    // cone and a frustum, within 1e-3 … 1e-12 rad of it and exactly along it.
    let mut acc = RefWorst::default();
    for (rot, scale) in [(rots[0], 1.0), (rots[1], 1.0), (rots[3], 1e3)] {
        for p in ["Cone(r1: 1, r2: 0, h: 2)", "Cone(r1: 1, r2: 0.5, h: 2)"] {
            let cone = ref_placed(p, scale, rot, zero);
            let m = cone.leaves()[0].world_from_local;
            let slope = if p.contains("0.5") { 0.5 } else { 1.0 };
            for ang in [1e-3, 1e-6, 1e-9, 1e-12, 0.0] {
                let rays: Vec<Ray> = (0..20)
                    .map(|_| {
                        let phi = std::f64::consts::TAU * rng.unit();
                        let rim = DVec3::new(phi.cos(), phi.sin(), 0.0);
                        // From the base rim up the side: −slope per 2 of height.
                        let g = (DVec3::new(0.0, 0.0, 2.0) - rim * slope).normalize();
                        let d = (g + g.any_orthonormal_vector() * (ang * (rng.unit() - 0.5))).normalize();
                        // A point at height 0.5, from 0.9 to 1.05 of the radius there.
                        let w = 1.0 - 0.25 * slope;
                        let o = rim * (w * (0.9 + 0.15 * rng.unit())) + DVec3::new(0.0, 0.0, 0.5) - d * 3.0;
                        Ray::new(m.transform_point3(o), m.transform_vector3(d))
                    })
                    .collect();
                check_against_reference(
                    &format!("{p} along a generator ± {ang} {rot:?}"),
                    &cone,
                    &rays,
                    &mut acc,
                );
            }
        }
    }
    table.push(("cone rays along a generator".into(), acc));

    // Rays from far away: 1e3 … 1e6 model sizes, every primitive, rotated.
    let mut acc = RefWorst::default();
    for p in REF_PRIMS {
        for far in [1e3, 1e5, 1e6] {
            let s = ref_placed(p, 1.0, rots[1], DVec3::new(10.0, 5.0, 3.0));
            let rays: Vec<Ray> = ref_probe_rays(&s, 40, &mut rng)
                .into_iter()
                .map(|r| Ray::new(r.origin - r.dir * far, r.dir))
                .collect();
            check_against_reference(&format!("{p}, rays from {far} away"), &s, &rays, &mut acc);
        }
    }
    table.push(("rays from 1e3 … 1e6 away".into(), acc));

    println!("| class | worst, units of ε(M + κL/|d|) | worst, ulps of M | rays | ends | spans dropped |");
    println!("|---|---|---|---|---|---|");
    for (class, w) in &table {
        println!(
            "| {class} | {:.2} | {:.2e} | {} | {} | {} |",
            w.worst, w.worst_ulps, w.rays, w.ends, w.dropped
        );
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

// ---------------------------------------------------------------------------
// Coincident faces that differ by a few ulps
// ---------------------------------------------------------------------------

/// `A ∩ A'` and `A ∪ A'`, where `A'` is `A` rotated in two steps instead
/// of one (the same solid, its faces off by a few ulps): every span names
/// the faces of the first copy, whichever copy's face rounding puts first,
/// so the names do not flicker from ray to ray; and the volume, which
/// compares those names between samples, finishes with its usual work.
#[test]
fn ulp_different_copies_report_one_copy_and_integrate() {
    let cube = "Box(size: 1)";
    let once = format!("Union(children: [{cube}], rotate_about: (axis: (1, 2, 3), angle: 37))");
    let twice = format!(
        "Union(children: [Union(children: [{cube}], rotate_about: (axis: (1, 2, 3), angle: 20))], \
         rotate_about: (axis: (1, 2, 3), angle: 17))"
    );
    let single = solid(&once);
    let reference = single.volume(1e-4);
    for op in ["Intersection", "Union"] {
        let s = solid(&format!("{op}(children: [{once}, {twice}])"));
        let mut firsts = 0;
        for ray in probe_rays(&s) {
            let spans = s.spans(&ray, f64::NEG_INFINITY, f64::INFINITY);
            for sp in spans.as_slice() {
                assert_eq!((sp.enter.leaf, sp.exit.leaf), (0, 0), "{op}: a span names the second copy");
                firsts += 1;
            }
        }
        assert!(firsts > 100, "{op}: only {firsts} spans");
        let v = s.volume(1e-4);
        assert!((v.volume - 1.0).abs() <= v.error_bound, "{op}: {} ± {:e}", v.volume, v.error_bound);
        // About the work of the single cube (it never finished before the
        // tie rule: the names flickered, so every row looked like an edge).
        assert!(
            v.rays <= 3 * reference.rays,
            "{op}: {} rays against {} for one cube",
            v.rays,
            reference.rays
        );
    }
}
