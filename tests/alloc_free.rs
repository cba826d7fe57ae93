//! Classifying rays allocates nothing once a worker's buffers have grown:
//! span lists that outgrow their inline room are kept in `Scratch` for
//! reuse, and so are the walk's stacks. Checked by counting every
//! allocation (this test binary installs the counting allocator) over a
//! later pass of the same rays, for the kernel's queries and for whole
//! camera paths through the renderer (shadows, texture, reflection,
//! refraction and mesh leaves). This file holds one test, so no other test allocates
//! beside it.

use std::f64::consts::FRAC_PI_2;

use glam::{DAffine3, DVec3};
use raycsg::bench::alloc::{self, Counting};
use raycsg::bench::{BenchCamera, sphere_union};
use raycsg::csg::{Scratch, Solid};
use raycsg::load::{Format, parse_model, parse_scene};
use raycsg::model::{BoolOp, ModelNode, NodeKind, Primitive};
use raycsg::ray::Ray;
use raycsg::render::scene::Scene;
use raycsg::render::trace::{RayCounts, Shading, Tracer};

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The allocations `f` makes.
fn allocations(f: impl FnOnce()) -> usize {
    let before = alloc::count();
    f();
    alloc::count() - before
}

/// `sphere_union(n)` minus three cylinders along the axes.
fn drilled(n: usize) -> Solid {
    let mut m = sphere_union(n);
    let spheres = m.root.expect("a union");
    let d = m.push(ModelNode::new(NodeKind::Bool(BoolOp::Difference), Default::default()));
    m.add_child(d, spheres);
    for turn in
        [DAffine3::IDENTITY, DAffine3::from_rotation_x(FRAC_PI_2), DAffine3::from_rotation_y(FRAC_PI_2)]
    {
        let mut c = ModelNode::new(
            NodeKind::Primitive(Primitive::cylinder(3.0, 0.35, true).expect("valid")),
            Default::default(),
        );
        c.parent_from_local = turn;
        let id = m.push(c);
        m.add_child(d, id);
    }
    m.root = Some(d);
    Solid::build(&m).expect("builds")
}

fn rays(camera: &BenchCamera, w: u32, h: u32) -> Vec<Ray> {
    let frame = camera.frame(w, h);
    (0..h).flat_map(|j| (0..w).map(move |i| (i, j))).map(|(i, j)| frame.ray(i, j)).collect()
}

#[test]
fn classification_and_camera_paths_allocate_nothing_once_warm() {
    alloc::mark_installed();
    // The kernel: every span, and the first crossing, through the CAD scene
    // and through a drilled union of many spheres (whose unions gather
    // more spans than fit inline).
    let model = parse_model("bench1.scad", include_str!("../csg-scenes/bench1.scad"), Format::Scad);
    let bench1 = Solid::build(&model.expect("bench1 parses")).expect("bench1 builds");
    let cases = [
        ("bench1", bench1, rays(&BenchCamera::BENCH1, 96, 72)),
        (
            "drilled union of 2000 spheres",
            drilled(2000),
            rays(
                &BenchCamera {
                    eye: DVec3::new(2.0, -4.0, 2.5),
                    look_at: DVec3::ZERO,
                    up: DVec3::Z,
                    hfov_deg: 40.0,
                },
                96,
                72,
            ),
        ),
    ];
    for (name, solid, rays) in &cases {
        let mut scratch = Scratch::default();
        let pass = |scratch: &mut Scratch| {
            let mut spans = 0;
            for r in rays {
                // The caller owns the full list, and hands it back.
                let list = solid.spans_with(r, f64::NEG_INFINITY, f64::INFINITY, scratch);
                spans += list.len();
                scratch.recycle(list);
                spans += usize::from(solid.first_crossing(r, 0.0, f64::INFINITY, scratch).is_some());
            }
            spans
        };
        // Two passes to warm up: the reused lists trade places between
        // roles, so the longest a role needs can meet a shorter buffer once
        // more before every buffer has grown.
        let spans = pass(&mut scratch);
        pass(&mut scratch);
        assert!(spans > rays.len() / 4, "{name}: too few spans ({spans}) for the test to mean anything");
        let n = allocations(|| {
            pass(&mut scratch);
        });
        assert_eq!(n, 0, "{name}: {n} allocations in a third pass of {} rays", rays.len());
        let n = allocations(|| {
            for r in rays {
                std::hint::black_box(solid.first_crossing(r, 0.0, f64::INFINITY, &mut scratch));
            }
        });
        assert_eq!(n, 0, "{name}: {n} allocations in {} first crossings", rays.len());
    }

    // Whole camera paths through the renderer.
    for (name, text) in [
        ("bench1.ron", include_str!("../csg-scenes/bench1.ron")),
        ("glass-and-mirror.ron", include_str!("../csg-scenes/glass-and-mirror.ron")),
        ("meshes.ron", ""),
    ] {
        // The mesh scene names its files relative to itself: load it from disk.
        let desc = if text.is_empty() {
            raycsg::load::load_scene(std::path::Path::new(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/csg-scenes/meshes.ron"
            )))
        } else {
            parse_scene(name, text, Format::Ron)
        };
        let scene = Scene::build(desc.expect("parses")).expect("builds");
        let tracer = Tracer::new(&scene, Shading::Whitted);
        let camera = scene.camera.unwrap_or_default().resolve(&scene.framed_bounds(), 96, 72);
        let mut scratch = Scratch::default();
        let mut counts = RayCounts::default();
        let pass = |scratch: &mut Scratch, counts: &mut RayCounts| {
            for j in 0..72 {
                for i in 0..96 {
                    let ray = camera.ray(f64::from(i) + 0.5, f64::from(j) + 0.5);
                    std::hint::black_box(tracer.camera_ray(&ray, scratch, counts));
                }
            }
        };
        pass(&mut scratch, &mut counts);
        let secondary = counts.shadow + counts.reflection + counts.refraction;
        assert!(secondary > 0, "{name}: no secondary rays, so the test would not cover them");
        let n = allocations(|| pass(&mut scratch, &mut counts));
        assert_eq!(n, 0, "{name}: {n} allocations in a second pass of {} camera paths", 96 * 72);
    }
}
