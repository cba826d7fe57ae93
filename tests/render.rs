//! The renderer against known answers: radiance computed here from the
//! shading model in closed form (Lambert, shadows, mirrors, Snell's law),
//! secondary rays counted by kind, silhouettes as inline ASCII pictures,
//! materials and textures looked up at points whose answer follows from
//! the scene's text, and every scene of `csg-scenes/` rendered once.
//!
//! Scenes emit light only through their ambient term where a test needs a
//! known colour: a material with `ambient: 1, diffuse: 0` under the ambient
//! light `(1, 1, 1)` and no lights shows exactly its base colour.

#[path = "common/render.rs"]
mod render_common;

use std::f64::consts::PI;

use glam::DVec3;
use raycsg::csg::{Scratch, Solid};
use raycsg::load::{Format, load_scene, parse_model, parse_scene};
use raycsg::ray::Ray;
use raycsg::render::camera::Camera;
use raycsg::render::job::{self, Job};
use raycsg::render::scene::Scene;
use raycsg::render::trace::{
    Effects, FirstHit, Frame, RayCounts, Shading, Tracer, reflect, refract, render, schlick,
};
use render_common::{Dir, read_rgb8, srgb8_to_linear};

// ---------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------

/// Builds a scene from RON text.
#[track_caller]
fn scene(text: &str) -> Scene {
    scene_named("test.ron", text)
}

/// Builds a scene from RON text read as the file `name` (relative texture
/// paths are resolved from its folder).
#[track_caller]
fn scene_named(name: &str, text: &str) -> Scene {
    let desc = parse_scene(name, text, Format::Ron).unwrap_or_else(|e| panic!("{e}\n{text}"));
    Scene::build(desc).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

/// What a camera ray from `origin` towards the point `at` sees.
fn look(scene: &Scene, origin: DVec3, at: DVec3) -> (DVec3, Option<FirstHit>, RayCounts) {
    look_along(scene, origin, at - origin)
}

/// What a camera ray from `origin` along `dir` sees.
fn look_along(scene: &Scene, origin: DVec3, dir: DVec3) -> (DVec3, Option<FirstHit>, RayCounts) {
    let tracer = Tracer::new(scene, Shading::Whitted);
    let mut counts = RayCounts::default();
    let (color, hit) = tracer.camera_ray(&Ray::new(origin, dir), &mut Scratch::default(), &mut counts);
    (color, hit, counts)
}

/// A number as RON text that reads back as the same `f64`.
fn n(x: f64) -> String {
    format!("{x:?}")
}

/// Asserts that two colours agree to `rel` relative to the larger channel
/// of `want` (exactly, when `want` is black).
#[track_caller]
fn close3(found: DVec3, want: DVec3, rel: f64, what: &str) {
    let tol = rel * want.abs().max_element();
    assert!(
        (found - want).abs().max_element() <= tol,
        "{what}: found {found}, expected {want} (difference {})",
        found - want
    );
}

/// The camera of `scene` for a `w × h` image.
fn camera(scene: &Scene, w: u32, h: u32) -> Camera {
    scene.camera.unwrap_or_default().resolve(&scene.framed_bounds(), w, h)
}

/// Renders `scene` at `w × h` with `spp` samples per pixel.
fn frame(scene: &Scene, shading: Shading, w: u32, h: u32, spp: u32) -> (Frame, Effects) {
    let tracer = Tracer::new(scene, shading);
    let frame = render(&tracer, &camera(scene, w, h), spp, &|_| {});
    (frame, tracer.effects())
}

/// One character per pixel centre: `#` where the ray hits a surface, `.`
/// where it sees the background.
fn silhouette(scene: &Scene, w: u32, h: u32) -> String {
    let cam = camera(scene, w, h);
    let tracer = Tracer::new(scene, Shading::Headlight);
    let mut scratch = Scratch::default();
    picture(w, h, |i, j| {
        let ray = cam.ray(f64::from(i) + 0.5, f64::from(j) + 0.5);
        if tracer.nearest(&ray, &mut scratch).is_some() { '#' } else { '.' }
    })
}

fn picture(w: u32, h: u32, mut pixel: impl FnMut(u32, u32) -> char) -> String {
    (0..h).map(|j| (0..w).map(|i| pixel(i, j)).collect::<String>()).collect::<Vec<_>>().join("\n")
}

/// Compares a picture with an inline golden (leading blanks of its lines
/// ignored); on failure prints both side by side, marking differing rows.
#[track_caller]
fn assert_picture(found: &str, golden: &str, what: &str) {
    let want: Vec<&str> = golden.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
    let got: Vec<&str> = found.lines().collect();
    if want == got {
        return;
    }
    let width = want.iter().chain(&got).map(|l| l.chars().count()).max().unwrap_or(0);
    let mut diff = format!("{what}: the picture differs from the golden\n  {:<width$}  found\n", "expected");
    for k in 0..want.len().max(got.len()) {
        let (a, b) = (want.get(k).copied().unwrap_or(""), got.get(k).copied().unwrap_or(""));
        let mark = if a == b { ' ' } else { '<' };
        let marks: String =
            a.chars().zip(b.chars()).map(|(x, y)| if x == y { ' ' } else { '^' }).collect::<String>();
        diff += &format!("  {a:<width$}  {b:<width$} {mark}\n");
        if a != b {
            diff += &format!("  {:width$}  {marks}\n", "");
        }
    }
    panic!("{diff}");
}

// ---------------------------------------------------------------------------
// Lambert: radiance · k · c · cos θ
// ---------------------------------------------------------------------------

/// A Lambert plane (the top face z = 0 of a thin slab) under one directional
/// light of colour (0.5, 1, 0.25) × intensity 2, arriving at `theta` from
/// the normal.
fn lambert_scene(theta: f64, azimuth: f64) -> String {
    let (s, c) = theta.sin_cos();
    let dir = DVec3::new(s * azimuth.cos(), s * azimuth.sin(), -c);
    format!(
        "Scene(
            ambient: (1, 1, 1),
            lights: [Directional(direction: ({}, {}, {}), color: (0.5, 1, 0.25), intensity: 2, shadows: false)],
            materials: {{
                \"lambert\": Material(color: (0.8, 0.5, 0.25), ambient: 0, diffuse: 0.6, phong: 0),
            }},
            objects: [Box(size: (100, 100, 0.1), translate: (-50, -50, -0.1), material: \"lambert\")],
        )",
        n(dir.x),
        n(dir.y),
        n(dir.z)
    )
}

#[test]
fn lambert_plane_under_a_directional_light_is_k_c_cos_theta() {
    let (k, c, radiance) = (0.6, DVec3::new(0.8, 0.5, 0.25), DVec3::new(0.5, 1.0, 0.25) * 2.0);
    for (deg, azimuth) in
        [(0.0, 0.0), (15.0, 1.0), (30.0, 2.0), (45.0, -0.5), (60.0, 3.0), (75.0, 0.3), (89.0, -2.0)]
    {
        let theta = f64::to_radians(deg);
        let s = scene(&lambert_scene(theta, azimuth));
        let want = radiance * c * (k * theta.cos());
        // Lambert's law does not depend on where the plane is seen from.
        for (origin, at) in [
            (DVec3::new(0.0, 0.0, 5.0), DVec3::ZERO),
            (DVec3::new(-7.0, 3.0, 2.0), DVec3::new(1.5, -2.0, 0.0)),
            (DVec3::new(20.0, 20.0, 0.5), DVec3::new(-3.0, 4.0, 0.0)),
        ] {
            let (color, hit, counts) = look(&s, origin, at);
            let hit = hit.unwrap_or_else(|| panic!("θ = {deg}°: the ray from {origin} misses the plane"));
            assert!((hit.distance - (at - origin).length()).abs() < 1e-9, "θ = {deg}°: {hit:?}");
            close3(color, want, 1e-9, &format!("θ = {deg}° seen from {origin}"));
            assert_eq!(counts, RayCounts { camera: 1, ..RayCounts::default() }, "θ = {deg}°");
        }
    }
    // A light from below the plane adds nothing to its top face.
    let s = scene(&lambert_scene(f64::to_radians(120.0), 0.4));
    close3(look(&s, DVec3::new(0.0, 0.0, 5.0), DVec3::ZERO).0, DVec3::ZERO, 0.0, "light from below");
}

// ---------------------------------------------------------------------------
// Shadows
// ---------------------------------------------------------------------------

#[test]
fn a_point_in_shadow_gets_the_ambient_term_only() {
    // The plane z = 0, a point light at height 10, and a 2 × 2 blocker at
    // heights 4 to 4.5 above the origin. A point (x, 0, 0) is in its shadow
    // when the segment to the light crosses |x| <= 1 at both of the
    // blocker's heights: x (1 - h/10) <= 1, so for x below 1/0.55 ≈ 1.82.
    let s = scene(
        "Scene(
            ambient: (0.5, 0.6, 0.7),
            lights: [Point(position: (0, 0, 10), shadows: true)],
            materials: {
                \"plane\": Material(color: (0.8, 0.5, 0.25), ambient: 0.3, diffuse: 0.6, phong: 0),
            },
            objects: [
                Box(size: (100, 100, 0.1), translate: (-50, -50, -0.1), material: \"plane\"),
                Box(name: \"blocker\", size: (2, 2, 0.5), translate: (-1, -1, 4)),
            ],
        )",
    );
    let (c, k) = (DVec3::new(0.8, 0.5, 0.25), 0.6);
    let ambient = DVec3::new(0.5, 0.6, 0.7) * 0.3 * c;
    // Seen from the side, so the camera rays pass under the blocker.
    let eye = DVec3::new(10.0, 0.0, 5.0);
    for x in [0.0, 1.5] {
        let (color, hit, counts) = look(&s, eye, DVec3::new(x, 0.0, 0.0));
        assert!(hit.is_some(), "x = {x}");
        close3(color, ambient, 1e-12, &format!("shadowed point x = {x}"));
        assert_eq!(counts.shadow, 1, "x = {x}: one shadow ray per light");
    }
    for x in [2.5, 5.0] {
        let (color, _, counts) = look(&s, eye, DVec3::new(x, 0.0, 0.0));
        // No fall-off: the light's radiance is 1 at any distance.
        let cos = 10.0 / (x * x + 100.0_f64).sqrt();
        close3(color, ambient + c * (k * cos), 1e-9, &format!("lit point x = {x}"));
        assert_eq!(counts.shadow, 1, "x = {x}");
    }
}

#[test]
fn a_pane_scales_its_own_light_by_one_minus_transmit_and_passes_the_rest() {
    // A pane (transmit 0.4, index 1) 1 above a floor, a light straight
    // above, a camera ray straight down. Each of the pane's two faces adds
    // (1 − t)(ambient + diffuse × light reaching it) and passes t of what
    // lies behind; a shadow ray through the pane keeps t of the light.
    let s = scene(
        "Scene(
            ambient: (1, 1, 1),
            lights: [Directional(direction: (0, 0, -1), shadows: true)],
            materials: {
                \"pane\": Material(color: (0.8, 0.5, 0.25), ambient: 0.3, diffuse: 0.6, transmit: 0.4),
                \"floor\": Material(color: (0.2, 0.4, 0.6), ambient: 0.5, diffuse: 0.5),
            },
            objects: [
                Box(size: (10, 10, 0.1), translate: (-5, -5, 1), material: \"pane\"),
                Box(size: (100, 100, 1), translate: (-50, -50, -1), material: \"floor\"),
            ],
        )",
    );
    let (c, f, t) = (DVec3::new(0.8, 0.5, 0.25), DVec3::new(0.2, 0.4, 0.6), 0.4);
    let floor = f * 0.5 + f * (0.5 * t);
    let bottom = (c * 0.3 + c * (0.6 * t)) * (1.0 - t) + floor * t;
    let top = (c * 0.3 + c * 0.6) * (1.0 - t) + bottom * t;
    let (color, _, counts) = look(&s, DVec3::new(0.0, 0.0, 5.0), DVec3::ZERO);
    close3(color, top, 1e-12, "through the pane");
    assert_eq!(counts, RayCounts { camera: 1, shadow: 3, reflection: 0, refraction: 2 });
}

// ---------------------------------------------------------------------------
// Mirrors
// ---------------------------------------------------------------------------

/// A mirror of `reflect` (its own colour and finish otherwise black), its
/// top face tilted 45° towards −x, under a glowing slab of colour
/// (0.3, 0.6, 0.9) whose underside is z = 5.
fn mirror_scene(reflect: f64, max_depth: u32) -> String {
    format!(
        "Scene(
            ambient: (1, 1, 1),
            background: (0, 0, 0),
            max_depth: {max_depth},
            lights: [],
            materials: {{
                \"mirror\": Material(color: (0.2, 0.9, 0.3), reflect: {}, ambient: 0, diffuse: 0, phong: 0),
                \"glow\": Material(color: (0.3, 0.6, 0.9), ambient: 1, diffuse: 0, phong: 0),
            }},
            objects: [
                Box(name: \"mirror\", size: (6, 6, 0.2), center: true, rotate: (0, -45, 0), material: \"mirror\"),
                Box(name: \"target\", size: (20, 20, 1), translate: (-10, -10, 5), material: \"glow\"),
            ],
        )",
        n(reflect)
    )
}

#[test]
fn a_mirror_shows_the_colour_behind_it_untinted() {
    // The mirror's normal is (−1, 0, 1)/√2: a ray along +x turns to +z.
    let target = DVec3::new(0.3, 0.6, 0.9);
    let origin = DVec3::new(-10.0, 0.0, 0.0);
    let s = scene(&mirror_scene(1.0, 5));
    let (color, hit, counts) = look_along(&s, origin, DVec3::X);
    let hit = hit.expect("the ray hits the mirror");
    close3(hit.normal, DVec3::new(-1.0, 0.0, 1.0).normalize(), 1e-12, "the mirror's normal");
    close3(color, target, 1e-9, "a perfect mirror");
    assert_eq!((counts.reflection, counts.refraction, counts.shadow), (1, 0, 0));
    // Half a mirror shows half the colour; its own colour plays no part.
    let (color, _, _) = look_along(&scene(&mirror_scene(0.5, 5)), origin, DVec3::X);
    close3(color, target * 0.5, 1e-9, "a half mirror");
    // Without bounces the mirror is black (its ambient and diffuse are 0).
    let (color, _, counts) = look_along(&scene(&mirror_scene(1.0, 0)), origin, DVec3::X);
    close3(color, DVec3::ZERO, 0.0, "max_depth 0");
    assert_eq!(counts.reflection, 0);
    // The reflection law itself: the angle of incidence is kept.
    let nrm = DVec3::new(-1.0, 0.0, 1.0).normalize();
    close3(reflect(DVec3::X, nrm), DVec3::Z, 1e-15, "reflect(+x) about the tilted normal");
}

// ---------------------------------------------------------------------------
// Refraction
// ---------------------------------------------------------------------------

const IOR: f64 = 1.5;
/// The slab's thickness.
const SLAB: f64 = 2.0;

/// The angle of the refracted ray inside a medium of index `IOR`, from air.
fn snell(theta: f64) -> f64 {
    (theta.sin() / IOR).asin()
}

#[test]
fn a_ray_through_a_slab_leaves_parallel_shifted_by_d_sin_over_cos() {
    // Followed through the kernel's segments with `refract` at each face.
    let slab = Solid::build(
        &parse_model("slab.ron", "Box(size: (200, 200, 2), translate: (-100, -100, -2))", Format::Ron)
            .expect("the slab parses"),
    )
    .expect("the slab builds");
    for deg in [10.0, 35.0, 60.0, 80.0] {
        let theta = f64::to_radians(deg);
        let d_in = DVec3::new(theta.sin(), 0.3 * theta.sin(), -theta.cos()).normalize();
        // The incidence angle of that direction to the normal +z.
        let theta = (-d_in.z).acos();
        let ray = Ray::new(DVec3::new(-3.0, 1.0, 5.0), d_in);
        let enter = slab.segments(&ray)[0].enter.expect("the ray enters the slab");
        let p_in = ray.at(enter.t);
        let n_in = slab.normal(&ray, &enter);
        close3(n_in, DVec3::Z, 1e-15, "the top face's normal");
        let t1 = refract(ray.dir, n_in, 1.0 / IOR).expect("air to glass always refracts");
        close3(t1, t1.normalize(), 1e-15, "the refracted direction is unit");
        assert!((t1.z.abs().acos() - snell(theta)).abs() < 1e-12, "{deg}°: Snell's law at entry");
        let inner = Ray::new(p_in, t1);
        let exit = slab.segments(&inner)[0].exit;
        let p_out = inner.at(exit.t);
        assert!((p_out.z + SLAB).abs() < 1e-12, "{deg}°: leaves by the bottom face at {p_out}");
        let n_out = slab.normal(&inner, &exit);
        close3(n_out, -DVec3::Z, 1e-15, "the bottom face's outward normal");
        // Glass to air, with the normal facing the incoming (inside) side.
        let d_out = refract(inner.dir, -n_out, IOR).expect("below the critical angle");
        close3(d_out, d_in, 1e-12, &format!("{deg}°: the ray leaves parallel"));
        let theta_t = snell(theta);
        let shift = SLAB * (theta - theta_t).sin() / theta_t.cos();
        let found = (p_out - ray.origin).cross(d_in).length();
        assert!((found - shift).abs() < 1e-12, "{deg}°: lateral shift {found}, expected {shift}");
    }
}

/// The slab `z ∈ [−2, 0]` of index `ior` over a glowing floor whose top is
/// z = −3, colour `A` for x < 0 and `B` for x > 0; no lights.
fn slab_scene(ior: f64) -> String {
    format!(
        "Scene(
            ambient: (1, 1, 1),
            background: (0, 0, 0),
            lights: [],
            materials: {{
                \"glass\": Material(color: (1, 1, 1), transmit: 1, ior: {}, ambient: 0, diffuse: 0, phong: 0),
                \"a\": Material(color: (0.9, 0.2, 0.1), ambient: 1, diffuse: 0),
                \"b\": Material(color: (0.1, 0.3, 0.8), ambient: 1, diffuse: 0),
            }},
            objects: [
                Box(size: (40, 40, 2), translate: (-20, -20, -2), material: \"glass\"),
                Box(size: (20, 40, 1), translate: (-20, -20, -4), material: \"a\"),
                Box(size: (20, 40, 1), translate: (0, -20, -4), material: \"b\"),
            ],
        )",
        n(ior)
    )
}

#[test]
fn a_boundary_seen_through_a_slab_moves_by_the_predicted_shift() {
    let (a, b) = (DVec3::new(0.9, 0.2, 0.1), DVec3::new(0.1, 0.3, 0.8));
    let glass = scene(&slab_scene(IOR));
    let air = scene(&slab_scene(1.0));
    for deg in [20.0, 40.0, 55.0] {
        let theta = f64::to_radians(deg);
        let dir = DVec3::new(theta.sin(), 0.0, -theta.cos());
        // The perpendicular shift, along the floor: it lands this much
        // nearer the foot of the ray than a ray through air would.
        let theta_t = snell(theta);
        let along = SLAB * (theta - theta_t).sin() / theta_t.cos() / theta.cos();
        // A ray from height 5 that, through air, would land at x = `land`.
        let from = |land: f64| DVec3::new(land - 8.0 * theta.tan(), 0.0, 5.0);
        let delta = 0.01;
        for (land, through_glass, through_air) in
            [(along - delta, a, b), (along + delta, b, b), (-delta, a, a), (delta, a, b)]
        {
            let (color, _, counts) = look_along(&glass, from(land), dir);
            close3(color, through_glass, 1e-12, &format!("{deg}°: through glass, aimed at x = {land}"));
            assert_eq!((counts.refraction, counts.reflection), (2, 0), "{deg}°: in and out, no Fresnel");
            let (color, _, _) = look_along(&air, from(land), dir);
            close3(color, through_air, 1e-12, &format!("{deg}°: through ior 1, aimed at x = {land}"));
        }
    }
}

#[test]
fn total_internal_reflection_beyond_the_critical_angle() {
    let critical = (1.0 / IOR).asin();
    let up = DVec3::Z;
    // From inside the glass towards the face whose normal (facing the ray) is −z.
    let at = |theta: f64| DVec3::new(theta.sin(), 0.0, theta.cos());
    for eps in [1e-3, 1e-7] {
        assert!(refract(at(critical + eps), -up, IOR).is_none(), "just above the critical angle");
        let t = refract(at(critical - eps), -up, IOR).expect("just below the critical angle");
        // Snell: sin θt = n sin θ, near grazing.
        assert!((t.x - IOR * (critical - eps).sin()).abs() < 1e-12, "{t}");
    }
    // Schlick's Fresnel term: r0 = ((n1 − n2)/(n1 + n2))² head-on, 1 at grazing.
    assert!((schlick(1.0, IOR, 1.0, 1.0) - 0.04).abs() < 1e-15);
    assert!((schlick(1.0, IOR, 0.0, 0.5) - 1.0).abs() < 1e-15);

    // In a slab, a ray beyond the critical angle bounces between its
    // parallel faces until `max_depth`: reflections only.
    let s = scene(
        "Scene(
            lights: [],
            max_depth: 3,
            materials: { \"glass\": Material(transmit: 1, ior: 1.5, ambient: 0, diffuse: 0) },
            objects: [Box(size: (100, 100, 2), translate: (-50, -50, -1), material: \"glass\")],
        )",
    );
    let inside = DVec3::ZERO;
    for deg in [45.0, 60.0, 80.0] {
        let (_, hit, counts) = look_along(&s, inside, at(f64::to_radians(deg)));
        assert!(hit.is_some(), "{deg}°");
        assert_eq!(
            (counts.reflection, counts.refraction),
            (3, 0),
            "{deg}°: beyond {}°",
            critical.to_degrees()
        );
    }
    for deg in [0.0, 30.0, 41.0] {
        let (_, _, counts) = look_along(&s, inside, at(f64::to_radians(deg)));
        assert_eq!(
            (counts.reflection, counts.refraction),
            (0, 1),
            "{deg}°: below {}°",
            critical.to_degrees()
        );
    }
}

// ---------------------------------------------------------------------------
// Only the rays the scene calls for
// ---------------------------------------------------------------------------

/// A floor and a sphere of material `sphere`, lit by two lights.
fn gating_scene(materials: &str, sphere: &str, shadows: bool, max_depth: u32) -> String {
    format!(
        "Scene(
            camera: Camera(eye: (0, -6, 3), look_at: (0, 0, 0.5), fov: 40),
            max_depth: {max_depth},
            lights: [
                Point(position: (-3, -4, 6), shadows: {shadows}),
                Directional(direction: (1, 1, -1), intensity: 0.5, shadows: {shadows}),
            ],
            textures: {{ \"tiles\": Checker(a: (1, 1, 1), b: (0, 0, 0)) }},
            materials: {{
                \"matte\": Material(color: (0.7, 0.6, 0.5)),
                {materials}
            }},
            objects: [
                Box(size: (10, 10, 1), translate: (-5, -5, -1), material: \"matte\"),
                Sphere(r: 1, translate: (0, 0, 1), material: \"{sphere}\"),
            ],
        )"
    )
}

#[test]
fn each_kind_of_ray_is_traced_only_when_the_scene_calls_for_it() {
    let (w, h) = (20, 15);
    let none = RayCounts { camera: u64::from(w * h), ..RayCounts::default() };

    // Diffuse, no shadows: camera rays only, no stages.
    let s = scene(&gating_scene("", "matte", false, 5));
    let (f, effects) = frame(&s, Shading::Whitted, w, h, 1);
    assert_eq!(f.counts, none);
    assert!(effects.names().is_empty(), "{:?}", effects.names());

    // Shadowing lights: one shadow ray per hit and light facing it.
    let s = scene(&gating_scene("", "matte", true, 5));
    let (f, effects) = frame(&s, Shading::Whitted, w, h, 1);
    assert_eq!(effects.names(), ["shadows"]);
    let cam = camera(&s, w, h);
    let hits = f.first.iter().flatten().count() as u64;
    let mut facing = 0;
    for (k, hit) in f.first.iter().enumerate() {
        let Some(hit) = hit else { continue };
        let (i, j) = (k as u32 % w, k as u32 / w);
        let ray = cam.ray(f64::from(i) + 0.5, f64::from(j) + 0.5);
        let p = ray.at(hit.distance);
        let to_point = (DVec3::new(-3.0, -4.0, 6.0) - p).normalize();
        let to_sun = -DVec3::new(1.0, 1.0, -1.0).normalize();
        facing += u64::from(hit.normal.dot(to_point) > 0.0) + u64::from(hit.normal.dot(to_sun) > 0.0);
    }
    assert!(hits > 0 && f.counts.shadow > 0 && f.counts.shadow <= hits * 2, "{:?}, {hits} hits", f.counts);
    assert_eq!(f.counts, RayCounts { shadow: facing, ..none });

    // A mirror: reflections, no refraction.
    let s = scene(&gating_scene("\"mirror\": Material(reflect: 0.8),", "mirror", false, 5));
    let (f, effects) = frame(&s, Shading::Whitted, w, h, 1);
    assert_eq!(effects.names(), ["reflection"]);
    assert!(f.counts.reflection > 0 && f.counts.refraction == 0 && f.counts.shadow == 0, "{:?}", f.counts);
    // ... unless bounces are switched off, or the preview's headlight is used.
    let s0 = scene(&gating_scene("\"mirror\": Material(reflect: 0.8),", "mirror", true, 0));
    let (f, effects) = frame(&s0, Shading::Whitted, w, h, 1);
    assert_eq!((effects.names(), f.counts.reflection), (vec!["shadows"], 0));
    let (f, effects) = frame(&s, Shading::Headlight, w, h, 1);
    assert_eq!((effects.names(), f.counts), (vec![], none));

    // Glass: refraction (and reflection, for total internal reflection).
    let s = scene(&gating_scene("\"glass\": Material(transmit: 0.9, ior: 1.5),", "glass", false, 5));
    let (f, effects) = frame(&s, Shading::Whitted, w, h, 1);
    assert_eq!(effects.names(), ["reflection", "refraction"]);
    assert!(f.counts.refraction > 0, "{:?}", f.counts);
    // Glass of index 1 without Fresnel cannot reflect.
    let s = scene(&gating_scene("\"thin\": Material(transmit: 0.9),", "thin", false, 5));
    let (f, effects) = frame(&s, Shading::Whitted, w, h, 1);
    assert_eq!((effects.names(), f.counts.reflection), (vec!["refraction"], 0));
    assert!(f.counts.refraction > 0);

    // A texture in use enables texturing; one only defined does not.
    let s = scene(&gating_scene("\"tiled\": Material(texture: \"tiles\"),", "tiled", false, 5));
    assert_eq!(frame(&s, Shading::Whitted, w, h, 1).1.names(), ["textures"]);
    // Materials defined but unused enable nothing.
    let unused = "\"tiled\": Material(texture: \"tiles\"), \"mirror\": Material(reflect: 1), \
                  \"glass\": Material(transmit: 1, ior: 2, fresnel: true),";
    let s = scene(&gating_scene(unused, "matte", false, 5));
    let (f, effects) = frame(&s, Shading::Whitted, w, h, 1);
    assert_eq!((effects.names(), f.counts), (vec![], none));

    // A material that only cut faces could show counts only when they show it:
    // here the union's glass is the host of the cut, but every leaf is matte.
    let cut = |mode: &str| {
        scene(&format!(
            "Scene(cut_faces: {mode}, lights: [],
                materials: {{ \"matte\": Material(), \"glass\": Material(transmit: 0.5) }},
                objects: [Difference(children: [
                    Union(material: \"glass\", children: [Box(size: 2, center: true, material: \"matte\")]),
                    Cylinder(h: 3, r: 0.5, center: true, material: \"matte\"),
                ])],
            )"
        ))
    };
    assert_eq!(frame(&cut("Cutter"), Shading::Whitted, w, h, 1).1.names(), Vec::<&str>::new());
    let (f, effects) = frame(&cut("Host"), Shading::Whitted, w, h, 1);
    assert_eq!(effects.names(), ["refraction"]);
    assert!(f.counts.refraction > 0, "the hole's wall is in view: {:?}", f.counts);

    // A bare model gets a default light, which casts shadows, and a checkered ground.
    let bare =
        Scene::build(parse_scene("bare.ron", "Sphere(r: 1)", Format::Ron).expect("parses")).expect("builds");
    assert_eq!(frame(&bare, Shading::Whitted, 8, 6, 1).1.names(), ["shadows", "textures"]);

    // Camera rays: exactly width × height × spp, for square and other counts.
    let s = scene(&gating_scene("", "matte", true, 5));
    for spp in [1, 2, 3, 4, 5] {
        let (f, _) = frame(&s, Shading::Whitted, 7, 5, spp);
        assert_eq!(f.counts.camera, u64::from(7 * 5 * spp), "spp {spp}");
    }
}

// ---------------------------------------------------------------------------
// Silhouettes
// ---------------------------------------------------------------------------

/// A camera 1000 above `z`, looking straight down at `(x, y)`, whose 12
/// pixel rows span 6 units at that height: pixels are ½ × ½ there. So
/// narrow a field of view is nearly orthographic: a ray drifts sideways by
/// under 0.01 across the 2-unit height of the models below.
fn top_camera(x: f64, y: f64, z: f64, dz: f64) -> String {
    let fov = 2.0 * (3.0_f64 / 1000.0).atan().to_degrees();
    format!(
        "Camera(eye: ({}, {}, {}), look_at: ({}, {}, {}), up: (0, 1, 0), fov: {}, width: 24, height: 12)",
        n(x),
        n(y),
        n(z + dz),
        n(x),
        n(y),
        n(z),
        n(fov)
    )
}

#[test]
fn flush_cuts_leave_no_speckles() {
    // A 10 × 4 × 2 block (x ∈ [−5, 5], y ∈ [−2, 2], z ∈ [0, 2]) with a
    // slot x ∈ [−4, −1], y ∈ [−1, 1] cut by a box that shares the block's
    // top face and passes out of its bottom, and a round hole of radius
    // 1.5 about (2.5, 0) cut by a cylinder exactly as tall as the block
    // (its caps lie in the block's top and bottom faces). Seen from above
    // and from below, both holes are open: every pixel centre inside one
    // sees the background. The image spans x ∈ [−6, 6], y ∈ [−3, 3], half
    // a unit per pixel; no pixel centre lies within 0.04 of an edge.
    let objects = "objects: [Difference(children: [
        Box(size: (10, 4, 2), translate: (-5, -2, 0)),
        Box(size: (3, 2, 3), translate: (-4, -1, -1)),
        Cylinder(h: 2, r: 1.5, translate: (2.5, 0, 0)),
    ])]";
    let top = scene(&format!("Scene(camera: {}, lights: [], {objects})", top_camera(0.0, 0.0, 2.0, 1000.0)));
    assert_picture(
        &silhouette(&top, 24, 12),
        "
        ........................
        ........................
        ..####################..
        ..#############....###..
        ..##......####......##..
        ..##......####......##..
        ..##......####......##..
        ..##......####......##..
        ..#############....###..
        ..####################..
        ........................
        ........................
        ",
        "from above",
    );
    // From below (z = 0 is 1000 away), with +x to the left.
    let below =
        scene(&format!("Scene(camera: {}, lights: [], {objects})", top_camera(0.0, 0.0, 0.0, -1000.0)));
    assert_picture(
        &silhouette(&below, 24, 12),
        "
        ........................
        ........................
        ..####################..
        ..###....#############..
        ..##......####......##..
        ..##......####......##..
        ..##......####......##..
        ..##......####......##..
        ..###....#############..
        ..####################..
        ........................
        ........................
        ",
        "from below",
    );
}

#[test]
fn a_solid_minus_itself_is_empty_from_every_side() {
    let camera = "camera: Camera(eye: (4, -5, 3), look_at: (0, 0, 0), fov: 25)";
    let logo = "Difference(children: [
        Intersection(children: [Box(size: 2, center: true), Sphere(r: 1.3)]),
        Cylinder(h: 3, r: 0.5, center: true, rotate: (90, 0, 0)),
    ])";
    let blank = "
        ........................
        ........................
        ........................
        ........................
        ........................
        ........................
        ........................
        ........................
        ........................
        ........................
        ........................
        ........................
    ";
    // The control: the solid alone is in view.
    let alone = silhouette(&scene(&format!("Scene({camera}, lights: [], objects: [{logo}])")), 24, 12);
    assert!(alone.matches('#').count() > 40, "the solid is not in view:\n{alone}");
    let twice = [
        format!("Difference(children: [{logo}, {logo}])"),
        format!("Difference(rotate: (0, 0, 30), children: [{logo}, {logo}])"),
        format!(
            "Difference(children: [Union(rotate: (30, 0, 0), children: [{logo}]), \
             Union(rotate: (30, 0, 0), children: [{logo}])])"
        ),
        // The same set written two ways: centred, and placed by a translation.
        "Difference(rotate: (0, 0, 30), children: [
            Box(size: 2, center: true), Box(size: 2, translate: (-1, -1, -1))])"
            .to_owned(),
        "Difference(rotate_about: (axis: (1, 1, 1), angle: 30), children: [
            Cylinder(h: 2, r: 1, center: true), Cylinder(h: 2, r: 1, translate: (0, 0, -1))])"
            .to_owned(),
    ];
    for model in &twice {
        let s = scene(&format!("Scene({camera}, lights: [], objects: [{model}])"));
        assert_picture(&silhouette(&s, 24, 12), blank, model);
    }
}

#[test]
fn touching_boxes_show_no_seam() {
    // Two 1 × 1.2 × 0.8 boxes side by side, sharing the face x = 1. Seen
    // nearly orthographically at 0.4 units per pixel, the middle column of
    // pixel centres lies on the shared face (x = 1) and the box edges fall
    // between pixel centres. Every pixel of a face must show that face's
    // Lambert colour: `T` on top, `F` in front; `?` is anything else.
    let objects = "lights: [Directional(direction: (-0.3, 0.5, -1), shadows: true)],
        ambient: (1, 1, 1),
        materials: { \"m\": Material(color: (0.6, 0.5, 0.4), ambient: 0.2, diffuse: 0.7, phong: 0) },
        objects: [Union(material: \"m\", children: [
            Box(size: (1, 1.2, 0.8)),
            Box(size: (1, 1.2, 0.8), translate: (1, 0, 0)),
        ])]";
    let c = DVec3::new(0.6, 0.5, 0.4);
    let l = DVec3::new(0.3, -0.5, 1.0).normalize();
    let top_color = c * (0.2 + 0.7 * l.z);
    let front_color = c * (0.2 + 0.7 * -l.y);
    let classify = |s: &Scene, w: u32, h: u32| {
        let (f, _) = frame(s, Shading::Whitted, w, h, 1);
        picture(w, h, |i, j| {
            let k = (j * w + i) as usize;
            let color = f.color[k];
            let near = |want: DVec3| (color - want).abs().max_element() < 1e-12;
            match f.first[k] {
                None => '.',
                Some(_) if near(top_color) => 'T',
                Some(_) if near(front_color) => 'F',
                Some(_) => '?',
            }
        })
    };
    let half = |pixels: f64| 2.0 * (pixels * 0.4 / 2.0 / 1000.0_f64).atan().to_degrees();
    let top = scene(&format!(
        "Scene(camera: Camera(eye: (1, 0.6, 1000.8), look_at: (1, 0.6, 0.8), up: (0, 1, 0), fov: {}, \
         width: 9, height: 7), {objects})",
        n(half(7.0))
    ));
    assert_picture(
        &classify(&top, 9, 7),
        "
        .........
        .........
        ..TTTTT..
        ..TTTTT..
        ..TTTTT..
        .........
        .........
        ",
        "the top faces",
    );
    let front = scene(&format!(
        "Scene(camera: Camera(eye: (1, -1000, 0.4), look_at: (1, 0, 0.4), up: (0, 0, 1), fov: {}, \
         width: 9, height: 6), {objects})",
        n(half(6.0))
    ));
    assert_picture(
        &classify(&front, 9, 6),
        "
        .........
        .........
        ..FFFFF..
        ..FFFFF..
        .........
        .........
        ",
        "the front faces",
    );
}

// ---------------------------------------------------------------------------
// The gallery
// ---------------------------------------------------------------------------

#[test]
fn every_scene_in_the_gallery_renders() {
    let gallery = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("csg-scenes");
    let mut files: Vec<_> = std::fs::read_dir(&gallery)
        .expect("list csg-scenes")
        .map(|e| e.expect("a directory entry").path())
        .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("ron" | "scad" | "csg")))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no scenes in {}", gallery.display());
    let dir = Dir::new("render", "gallery");
    for file in &files {
        let name = file.file_name().expect("a file name").to_string_lossy().into_owned();
        let job = Job {
            output: dir.path(&format!("{name}.png")),
            width: Some(64),
            height: Some(48),
            spp: 1,
            threads: None,
            depth: None,
            normals: None,
            shading: Shading::Whitted,
            progress: false,
        };
        let report = job::run(&job, || load_scene(file)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!((report.width, report.height, report.rays.camera), (64, 48, 64 * 48), "{name}");
        let img = read_rgb8(&job.output);
        assert_eq!(img.dimensions(), (64, 48), "{name}");
        let first = img.get_pixel(0, 0);
        assert!(img.pixels().any(|p| p != first), "{name}: the image is one colour {first:?}");
    }
}

// ---------------------------------------------------------------------------
// Materials down the tree, and on cut faces
// ---------------------------------------------------------------------------

/// Glowing materials: each shows exactly its colour.
const GLOW: &str = "materials: {
    \"red\": Material(color: (0.9, 0.1, 0.1), ambient: 1, diffuse: 0),
    \"green\": Material(color: (0.1, 0.9, 0.1), ambient: 1, diffuse: 0),
    \"blue\": Material(color: (0.1, 0.1, 0.9), ambient: 1, diffuse: 0),
}";
const RED: DVec3 = DVec3::new(0.9, 0.1, 0.1);
const GREEN: DVec3 = DVec3::new(0.1, 0.9, 0.1);
const BLUE: DVec3 = DVec3::new(0.1, 0.1, 0.9);

#[test]
fn materials_inherit_down_the_tree_and_a_leaf_s_own_wins() {
    let s = scene(&format!(
        "Scene(lights: [], {GLOW}, objects: [
            Union(material: \"red\", children: [
                Box(size: 1),
                Box(size: 1, translate: (2, 0, 0), material: \"green\"),
                Union(material: \"blue\", children: [Box(size: 1, translate: (4, 0, 0))]),
                Difference(children: [Box(size: 1, translate: (6, 0, 0)), Sphere(r: 0.1, translate: (9, 9, 9))]),
            ]),
            Box(size: 1, translate: (8, 0, 0)),
        ])"
    ));
    // The default material: colour 0.8, ambient 0.1.
    let default = DVec3::splat(0.8 * 0.1);
    for (x, want, what) in [
        (0.5, RED, "inherited from the union"),
        (2.5, GREEN, "the leaf's own"),
        (4.5, BLUE, "the nearest ancestor's"),
        (6.5, RED, "inherited through a difference"),
        (8.5, default, "none anywhere: the default"),
    ] {
        let (color, hit, _) = look(&s, DVec3::new(x, 0.5, 5.0), DVec3::new(x, 0.5, 0.0));
        assert!(hit.is_some(), "{what}");
        close3(color, want, 1e-12, what);
    }
}

#[test]
fn cut_faces_show_the_cutter_s_material_or_the_host_s() {
    // A red block with a blue-material hole of radius 1 along z; a ray
    // from above the hole, through its opening, to the wall point (1, 0, 0).
    let block = |cut_faces: &str, cutter: &str| {
        scene(&format!(
            "Scene(lights: [], {cut_faces} {GLOW}, objects: [
                Difference(material: \"red\", children: [
                    Box(size: 4, center: true),
                    Cylinder(h: 6, r: 1, center: true{cutter}),
                ]),
            ])"
        ))
    };
    let eye = DVec3::new(0.0, 0.0, 5.0);
    let wall = DVec3::new(1.0, 0.0, 0.0);
    let top = DVec3::new(1.5, 1.5, 2.0);
    for (cut_faces, cutter, on_wall) in [
        ("", ", material: \"blue\"", BLUE),
        ("cut_faces: Cutter,", ", material: \"blue\"", BLUE),
        ("cut_faces: Host,", ", material: \"blue\"", RED),
        // A cutter without a material of its own inherits the host's.
        ("", "", RED),
    ] {
        let s = block(cut_faces, cutter);
        let (color, hit, _) = look(&s, eye, wall);
        let hit = hit.expect("the ray hits the hole's wall");
        assert!((hit.distance - (wall - eye).length()).abs() < 1e-9, "{hit:?}");
        close3(hit.normal, -DVec3::X, 1e-12, "the wall's outward normal faces the axis");
        close3(color, on_wall, 1e-12, &format!("the wall with {cut_faces:?}{cutter:?}"));
        // The block's own top face is red whatever cut faces show.
        close3(look(&s, eye, top).0, RED, 1e-12, &format!("the top with {cut_faces:?}"));
    }
}

// ---------------------------------------------------------------------------
// Texture mappings
// ---------------------------------------------------------------------------

#[test]
fn a_planar_checker_alternates_in_the_frame_of_its_node() {
    let (a, b) = (DVec3::new(0.9, 0.8, 0.7), DVec3::new(0.1, 0.2, 0.3));
    let ground = |material: &str, node: &str| {
        scene(&format!(
            "Scene(lights: [],
                textures: {{ \"check\": Checker(a: (0.9, 0.8, 0.7), b: (0.1, 0.2, 0.3)) }},
                materials: {{ \"m\": Material(texture: \"check\", ambient: 1, diffuse: 0{material}) }},
                objects: [{node}],
            )"
        ))
    };
    let at = |s: &Scene, x: f64, y: f64| look(s, DVec3::new(x, y, 5.0), DVec3::new(x, y, 0.0)).0;
    // Set on an untransformed parent: world squares, `a` where ⌊x⌋ + ⌊y⌋ is even.
    let world =
        ground("", "Union(material: \"m\", children: [Box(size: (8, 8, 1), translate: (-4, -4, -1))])");
    for (x, y, want) in
        [(0.5, 0.5, a), (1.5, 0.5, b), (-0.5, 0.5, b), (-0.5, -0.5, a), (2.5, 1.5, b), (-3.5, 2.5, a)]
    {
        close3(at(&world, x, y), want, 0.0, &format!("world checker at ({x}, {y})"));
    }
    // Set on the box itself: its frame is moved by (−3, −4, −1), so the
    // squares are counted from x = −3 (an odd shift flips their parity).
    let own = ground("", "Box(size: (8, 8, 1), translate: (-3, -4, -1), material: \"m\")");
    for (x, y, want) in [(0.5, 0.5, b), (1.5, 0.5, a), (-0.5, -0.5, b), (2.5, 1.5, a)] {
        close3(at(&own, x, y), want, 0.0, &format!("the node's checker at ({x}, {y})"));
    }
    // uv = (x, y) × uv_scale + uv_offset: squares 2 wide, shifted by ½ in u.
    let scaled = ground(
        ", uv_scale: (0.5, 0.5), uv_offset: (0.5, 0)",
        "Union(material: \"m\", children: [Box(size: (8, 8, 1), translate: (-4, -4, -1))])",
    );
    // (0.4, 0.5) → (0.7, 0.25): a; (1.2, 0.5) → (1.1, 0.25): b; (−1.2, 2.5) → (−0.1, 1.25): a;
    // (3.5, −1.5) → (2.25, −0.75): b.
    for (x, y, want) in [(0.4, 0.5, a), (1.2, 0.5, b), (-1.2, 2.5, a), (3.5, -1.5, b)] {
        close3(at(&scaled, x, y), want, 0.0, &format!("the scaled checker at ({x}, {y})"));
    }
}

#[test]
fn a_spherical_image_shows_the_texel_at_its_longitude_and_latitude() {
    let dir = Dir::new("render", "spherical");
    // 4 × 2 texels: the top row is the northern hemisphere. Columns run
    // east from longitude −180°; their centres are at u = 1/8, 3/8, 5/8, 7/8.
    let texels: [[u8; 3]; 8] = [
        [255, 0, 0],
        [0, 255, 0],
        [0, 0, 255],
        [255, 255, 0],
        [0, 255, 255],
        [255, 0, 255],
        [128, 128, 128],
        [64, 32, 200],
    ];
    let img = image::RgbImage::from_raw(4, 2, texels.concat()).expect("a 4 × 2 image");
    img.save(dir.path("map.png")).expect("write the texture");
    let linear = |t: [u8; 3]| DVec3::from_array(t.map(srgb8_to_linear));
    let scene_file = dir.path("globe.ron");
    let s = scene_named(
        &scene_file.display().to_string(),
        "Scene(lights: [],
            textures: { \"map\": Image(file: \"map.png\") },
            materials: { \"globe\": Material(texture: \"map\", mapping: Spherical, ambient: 1, diffuse: 0) },
            objects: [Sphere(r: 1, material: \"globe\")],
        )",
    );
    let on_sphere = |u: f64, v: f64| {
        let (lon, lat) = (2.0 * PI * u - PI, PI * (v - 0.5));
        DVec3::new(lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin())
    };
    let seen = |u: f64, v: f64| {
        let p = on_sphere(u, v);
        look(&s, 4.0 * p, p).0
    };
    for (k, texel) in texels.iter().enumerate() {
        let (col, row) = (k % 4, k / 4);
        let (u, v) = ((col as f64 + 0.5) / 4.0, if row == 0 { 0.75 } else { 0.25 });
        close3(seen(u, v), linear(*texel), 1e-9, &format!("texel ({col}, {row}) at u = {u}, v = {v}"));
    }
    // Halfway between two texel centres, bilinear filtering gives their mean.
    let mean = (linear(texels[0]) + linear(texels[1])) / 2.0;
    close3(seen(0.25, 0.75), mean, 1e-9, "between texels (0, 0) and (1, 0)");
    // Across the seam at longitude ±180° the first and last columns meet.
    let seam = (linear(texels[4]) + linear(texels[7])) / 2.0;
    close3(seen(0.0, 0.25), seam, 1e-9, "on the seam, southern row");
}

#[test]
fn cylindrical_stripes_follow_the_angle_about_z() {
    let (a, b) = (DVec3::new(1.0, 0.5, 0.0), DVec3::new(0.0, 0.5, 1.0));
    let post = |scale: &str| {
        scene(&format!(
            "Scene(lights: [],
                textures: {{ \"s\": Stripes(a: (1, 0.5, 0), b: (0, 0.5, 1)) }},
                materials: {{ \"m\": Material(texture: \"s\", mapping: Cylindrical, ambient: 1, diffuse: 0{scale}) }},
                objects: [Cylinder(h: 2, r: 1, material: \"m\")],
            )"
        ))
    };
    // u = (angle + 180°) / 360°: `a` on u ∈ [0, ½), the half y < 0.
    let at = |s: &Scene, deg: f64| {
        let p = DVec3::new(deg.to_radians().cos(), deg.to_radians().sin(), 1.0);
        look(s, p * DVec3::new(5.0, 5.0, 1.0), p).0
    };
    let plain = post("");
    for (deg, want) in [(-90.0, a), (-20.0, a), (-160.0, a), (90.0, b), (20.0, b), (160.0, b)] {
        close3(at(&plain, deg), want, 0.0, &format!("stripes at {deg}°"));
    }
    // Twice as many stripes: u × 2 puts `b` on (−90°, 0°) and `a` on (−180°, −90°).
    let doubled = post(", uv_scale: (2, 1)");
    for (deg, want) in [(-135.0, a), (-45.0, b), (45.0, a), (135.0, b)] {
        close3(at(&doubled, deg), want, 0.0, &format!("doubled stripes at {deg}°"));
    }
}
