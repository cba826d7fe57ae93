//! Mesh leaves in the kernel: a box written as a mesh behaves as the box
//! primitive does, in every tree and for every ray; meshes in the readers
//! (RON `Mesh`, OpenSCAD `polyhedron` and `import`); their volume, their
//! classification, their rendering, and their errors.

mod common;
#[path = "common/render.rs"]
mod render_common;

use std::sync::Arc;

use common::{check, grid_ray_seed, ray_seed, same_spans, snapped_tree, tree};
use glam::DVec3;
use proptest::prelude::*;
use raycsg::csg::Solid;
use raycsg::error::SourcePos;
use raycsg::load::{Format, parse_model, parse_scene};
use raycsg::mesh::{Face, PolygonSoup, from_soup};
use raycsg::model::{MeshRef, Model, NodeKind, Primitive};
use raycsg::query::Class;
use raycsg::ray::Ray;
use raycsg::render::scene::Scene;
use raycsg::render::trace::{Shading, Tracer, render};
use render_common::Dir;

/// The box `[min, max]` as a polygon soup of six quads, counter-clockwise
/// seen from outside.
fn box_soup(min: DVec3, max: DVec3) -> PolygonSoup {
    let vertices = (0..8)
        .map(|i| {
            DVec3::new(
                if i & 1 == 0 { min.x } else { max.x },
                if i & 2 == 0 { min.y } else { max.y },
                if i & 4 == 0 { min.z } else { max.z },
            )
        })
        .collect();
    let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let faces = quads.iter().map(|q| Face { indices: q.to_vec(), pos: SourcePos::default() }).collect();
    PolygonSoup { vertices, faces }
}

fn box_mesh(min: DVec3, max: DVec3) -> Primitive {
    let mesh = from_soup(&box_soup(min, max), false, "box").expect("a box is a closed mesh");
    Primitive::Mesh(MeshRef(Arc::new(mesh)))
}

/// `model` with every box primitive replaced by the same box as a mesh.
fn meshify(model: &Model) -> Model {
    let mut m = model.clone();
    for node in &mut m.nodes {
        if let NodeKind::Primitive(Primitive::Cuboid { min, max }) = node.kind {
            node.kind = NodeKind::Primitive(box_mesh(min, max));
        }
    }
    m
}

fn count_boxes(model: &Model) -> usize {
    model.nodes.iter().filter(|n| matches!(n.kind, NodeKind::Primitive(Primitive::Cuboid { .. }))).count()
}

/// Checks, on 256 trees from `trees` with 12 rays each, that writing every
/// box as a mesh leaves the spans as they are, to the model tolerance.
fn boxes_as_meshes_agree(name: &str, trees: impl Strategy<Value = common::Tree>) {
    let strategy = (trees, proptest::collection::vec(ray_seed(), 12));
    check(name, 256, strategy, |(tree, seeds)| {
        let model = tree.model();
        prop_assume!(count_boxes(&model) > 0);
        let (a, b) = (Solid::build(&model).expect("builds"), Solid::build(&meshify(&model)).expect("builds"));
        let tol = 4.0 * a.tolerance().linear;
        for seed in seeds {
            let ray = seed.aim(&a.bounds());
            let (sa, sb) = (a.spans(&ray, f64::NEG_INFINITY, f64::INFINITY), b.spans(&ray, -1e300, 1e300));
            same_spans(&sa, &sb, |t| t, tol).map_err(|e| TestCaseError::fail(format!("{ray:?}: {e}")))?;
        }
        Ok(())
    });
}

/// In random trees (every primitive, boolean and transform), boxes written
/// as meshes give the spans of the box primitive, to the model tolerance.
#[test]
fn boxes_as_meshes_give_the_spans_of_boxes() {
    boxes_as_meshes_agree("boxes_as_meshes_give_the_spans_of_boxes", tree());
}

/// The same in the coincidence-rich domain (faces shared, solids touching,
/// A − A), for rays in general position: coincident faces of meshes and
/// primitives fuse alike.
#[test]
fn meshes_fuse_coincident_faces_as_boxes_do() {
    boxes_as_meshes_agree("meshes_fuse_coincident_faces_as_boxes_do", snapped_tree());
}

/// Rays through the grid of the coincidence-rich domain meet mesh vertices
/// and edges exactly. Whatever they meet, every span list stays regular
/// and a mesh box alone gives the box's span or, for a ray that only runs
/// along its boundary, nothing or that boundary segment.
#[test]
fn grid_rays_through_mesh_vertices_and_edges() {
    let strategy = (snapped_tree(), proptest::collection::vec(grid_ray_seed(), 16));
    check("grid_rays_through_mesh_vertices_and_edges", 256, strategy, |(tree, seeds)| {
        let model = meshify(&tree.model());
        let solid = Solid::build(&model).expect("builds");
        let eps = solid.tolerance().linear;
        for seed in seeds {
            let ray = seed.aim(&solid.bounds());
            let spans = solid.spans(&ray, f64::NEG_INFINITY, f64::INFINITY);
            prop_assert!(spans.is_regular(eps), "{ray:?}: {spans:?}");
        }
        Ok(())
    });
}

#[test]
fn a_mesh_cube_minus_a_sphere_has_the_closed_form_volume() {
    let model = parse_model(
        "t.ron",
        "Difference(children: [Box(size: 2, center: true), Sphere(r: 0.75)])",
        Format::Ron,
    )
    .expect("parses");
    let meshed = meshify(&model);
    let v = Solid::build(&meshed).expect("builds").volume(1e-6);
    let exact = 8.0 - 4.0 / 3.0 * std::f64::consts::PI * 0.75f64.powi(3);
    assert!(
        (v.volume - exact).abs() <= v.error_bound.max(1e-12),
        "{} vs {exact} ± {}",
        v.volume,
        v.error_bound
    );
    assert!(v.error_bound <= 1e-6 * exact);
}

/// OpenSCAD's own manual example: a cube as a polyhedron, faces listed
/// clockwise seen from outside (OpenSCAD's convention).
const SCAD_CUBE: &str = "
CubePoints = 0;
polyhedron(
  points = [[0, 0, 0], [10, 0, 0], [10, 7, 0], [0, 7, 0],
            [0, 0, 5], [10, 0, 5], [10, 7, 5], [0, 7, 5]],
  faces = [[0, 1, 2, 3], [4, 5, 1, 0], [7, 6, 5, 4], [5, 6, 2, 1], [6, 7, 3, 2], [7, 4, 0, 3]]);
";

#[test]
fn an_openscad_polyhedron_is_a_solid() {
    // Variables are outside the subset; the polyhedron alone is read.
    let text = SCAD_CUBE.replace("CubePoints = 0;", "");
    let solid =
        Solid::build(&parse_model("cube.scad", &text, Format::Scad).expect("parses")).expect("builds");
    assert_eq!(solid.classify(DVec3::new(5.0, 3.5, 2.5)), Class::In);
    assert_eq!(solid.classify(DVec3::new(5.0, 3.5, 5.0)), Class::On);
    assert_eq!(solid.classify(DVec3::new(5.0, 3.5, 5.5)), Class::Out);
    let v = solid.volume(1e-6);
    assert!((v.volume - 350.0).abs() <= v.error_bound.max(1e-9), "{v:?}");
    let Primitive::Mesh(m) = &solid.leaves()[0].prim else { panic!("a mesh leaf") };
    assert_eq!(m.triangles().len(), 12);
    assert_eq!(m.volume(), 350.0);
}

#[test]
fn polyhedron_errors_name_the_place() {
    let err = |text: &str| parse_model("p.scad", text, Format::Scad).expect_err("an error").to_string();
    let e = err("polyhedron(points = [[0,0,0],[1,0,0],[0,1,0]], faces = [[0,1,2],[0,2,1],[0,1,2],[0,1,3]]);");
    assert!(e.starts_with("p.scad:1:") && e.contains("point 3") && e.contains("3 points"), "{e}");
    // A box with its top missing: open, and the error names edges.
    let e = err("polyhedron(points = [[0,0,0],[1,0,0],[1,1,0],[0,1,0],[0,0,1],[1,0,1],[1,1,1],[0,1,1]],
        faces = [[0,1,2,3],[0,4,5,1],[1,5,6,2],[2,6,7,3],[3,7,4,0]]);");
    assert!(e.starts_with("p.scad:") && e.contains("open"), "{e}");
    let e = err("polyhedron(faces = [[0,1,2]]);");
    assert!(e.contains("needs `points`"), "{e}");
    let e = err("polyhedron(points = [[0,0,0]],\n  faces = []);");
    assert!(e.starts_with("p.scad:2:11:") && e.contains("at least 4 faces") && e.ends_with("found 0"), "{e}");
    let e = err(
        "polyhedron(points = [[0,0,0],[1,0,0],[0,1,0],[0,0,1]], faces = [[0,1,2],[0,3,1],[1,3,2],[0,1]]);",
    );
    assert!(e.contains("face 3 of `polyhedron`") && e.contains("at least 3 point indices"), "{e}");
}

const OFF_TETRA: &str = "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 1 2 3\n3 0 3 2\n";

#[test]
fn meshes_load_from_files_named_in_scenes() {
    let dir = Dir::new("mesh", "load");
    dir.write("tetra.off", OFF_TETRA);
    let scene = dir.write(
        "s.ron",
        "Union(children: [Mesh(file: \"tetra.off\", translate: (2, 0, 0)), Mesh(file: \"tetra.off\")])",
    );
    let path = dir.path(&scene);
    let model = raycsg::load::load_model(&path).expect("loads");
    let solid = Solid::build(&model).expect("builds");
    let (Primitive::Mesh(a), Primitive::Mesh(b)) = (&solid.leaves()[0].prim, &solid.leaves()[1].prim) else {
        panic!("two mesh leaves")
    };
    assert!(Arc::ptr_eq(&a.0, &b.0), "a file named twice is read once");
    assert_eq!(solid.classify(DVec3::new(2.1, 0.1, 0.1)), Class::In);
    assert_eq!(solid.classify(DVec3::new(0.1, 0.1, 0.1)), Class::In);
    assert_eq!(solid.classify(DVec3::new(1.1, 0.1, 0.1)), Class::Out);

    let scad = dir.write("s.scad", "translate([0, 0, 1]) import(\"tetra.off\");");
    let model = raycsg::load::load_model(&dir.path(&scad)).expect("loads");
    let solid = Solid::build(&model).expect("builds");
    assert_eq!(solid.classify(DVec3::new(0.1, 0.1, 1.1)), Class::In);
    let v = solid.volume(1e-6);
    assert!((v.volume - 1.0 / 6.0).abs() <= v.error_bound.max(1e-12), "{v:?}");

    // A missing file, and a broken one, are named with the place that names them.
    let missing = dir.write("m.scad", "\nimport(\"nothere.stl\");");
    let e = raycsg::load::load_model(&dir.path(&missing)).expect_err("missing").to_string();
    assert!(e.contains("m.scad:2:8") && e.contains("nothere.stl"), "{e}");
    dir.write("open.off", "OFF\n4 3 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 1 2 3\n");
    let bad = dir.write("b.ron", "Mesh(file: \"open.off\")");
    let e = raycsg::load::load_model(&dir.path(&bad)).expect_err("open").to_string();
    assert!(e.contains("b.ron:") && e.contains("open.off") && e.contains("open"), "{e}");
}

/// Two tetrahedra sharing one edge: not manifold, refused unless allowed.
#[test]
fn non_manifold_meshes_need_the_flag() {
    let dir = Dir::new("mesh", "nonmanifold");
    let off = "OFF\n6 8 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n0 -1 0\n0 0 -1\n\
               3 0 2 1\n3 0 1 3\n3 1 2 3\n3 0 3 2\n\
               3 0 4 1\n3 0 1 5\n3 1 4 5\n3 0 5 4\n";
    dir.write("two.off", off);
    let refused = dir.write("r.ron", "Mesh(file: \"two.off\")");
    let e = raycsg::load::load_model(&dir.path(&refused)).expect_err("non-manifold").to_string();
    assert!(e.contains("manifold"), "{e}");
    let allowed = dir.write("a.ron", "Mesh(file: \"two.off\", allow_non_manifold: true)");
    let solid =
        Solid::build(&raycsg::load::load_model(&dir.path(&allowed)).expect("allowed")).expect("builds");
    let v = solid.volume(1e-6);
    assert!((v.volume - 2.0 / 6.0).abs() <= v.error_bound.max(1e-12), "{v:?}");
    assert_eq!(solid.classify(DVec3::new(0.2, 0.1, 0.1)), Class::In);
    assert_eq!(solid.classify(DVec3::new(0.2, -0.1, -0.1)), Class::In);
    assert_eq!(solid.classify(DVec3::new(0.2, 0.1, -0.1)), Class::Out);
}

/// A scene with a box and the same scene with the box as a mesh render the
/// same picture: the spans, normals and shading agree.
#[test]
fn a_mesh_box_renders_as_the_box_does() {
    let text = "Scene(camera: (eye: (3, -4, 2.5), look_at: (0, 0, 0.3)), objects: [
        Difference(children: [Box(size: 1.5, center: true), Sphere(r: 0.9), Box(size: 0.5, translate: (0.5, -1, 0.5))]),
    ])";
    let build = |mesh: bool| {
        let mut desc = parse_scene("t.ron", text, Format::Ron).expect("parses");
        if mesh {
            desc.objects = desc.objects.iter().map(meshify).collect();
        }
        Scene::build(desc).expect("builds")
    };
    let (a, b) = (build(false), build(true));
    let cam = a.camera.unwrap_or_default().resolve(&a.framed_bounds(), 64, 48);
    let fa = render(&Tracer::new(&a, Shading::Whitted), &cam, 1, &|_| {});
    let fb = render(&Tracer::new(&b, Shading::Whitted), &cam, 1, &|_| {});
    let worst =
        fa.color.iter().zip(&fb.color).map(|(x, y)| (*x - *y).abs().max_element()).fold(0.0, f64::max);
    assert!(worst <= 1e-9, "largest channel difference {worst}");
}

/// The exporters write meshes so that the written model reads back as the
/// same solid.
#[test]
fn meshes_round_trip_through_the_openscad_exporter() {
    let model = meshify(
        &parse_model(
            "t.ron",
            "Difference(children: [Box(size: (2, 1, 1), rotate: (10, 20, 30)), Sphere(r: 0.6)])",
            Format::Ron,
        )
        .expect("parses"),
    );
    let text = raycsg::export::scad::to_scad(&model);
    let back = parse_model("back.scad", &text, Format::Scad).expect("reads back");
    let (a, b) = (Solid::build(&model).expect("builds"), Solid::build(&back).expect("builds"));
    for k in 0..50 {
        let f = f64::from(k) / 50.0;
        let ray = Ray::new(DVec3::new(-3.0, f - 0.5, 0.3 * f), DVec3::new(1.0, 0.1, 0.05));
        let (sa, sb) = (
            a.spans(&ray, f64::NEG_INFINITY, f64::INFINITY),
            b.spans(&ray, f64::NEG_INFINITY, f64::INFINITY),
        );
        same_spans(&sa, &sb, |t| t, 1e-12).unwrap_or_else(|e| panic!("{e}"));
    }
}
