//! raycsg against an independent mesh kernel: manifold3d.
//!
//! The named trees below are converted to the JSON tree format documented at
//! the top of `tests/oracle/manifold_oracle.py`. For each, manifold3d's mesh
//! volume at 32 to 512 circular segments, its 1/n² Richardson extrapolation
//! and the classes of a few points on the 256-segment mesh are kept in the
//! committed corpus `tests/fixtures/oracle_volumes.json`, so the ordinary
//! test ([`volumes_agree_with_manifold`], [`points_agree_with_manifold`])
//! needs no Python.
//!
//! Live check (needs `pip install manifold3d numpy`): recomputes the
//! corpus with Python and compares it with the committed one:
//!
//! ```text
//! cargo test --release --test oracle -- --ignored
//! ```
//!
//! Regenerate the corpus (after changing a tree here):
//!
//! ```text
//! RAYCSG_REGENERATE_ORACLE=1 cargo test --release --test oracle -- --ignored
//! ```

mod common;
#[path = "oracle/support.rs"]
mod support;

use std::io::Write;
use std::path::{Path, PathBuf};

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use common::{combine, inter, leaf, minus, placed, union};
use glam::{DAffine3, DVec3};
use raycsg::csg::Solid;
use raycsg::error::SourcePos;
use raycsg::model::{BoolOp, Model, ModelNode, NodeKind, Primitive};
use raycsg::query::Class;
use raycsg::transform::{from_rows, mirror, rotate_xyz, scale, translate};
use serde_json::{Value, json};
use support::{SplitMix, class_is_certain, model_json, same_tree, tessellation_error};

/// The relative tolerance raycsg's volume is asked for.
const VOLUME_REL_TOL: f64 = 1e-6;

/// The least disagreement allowed, relative to the volume, whatever the
/// extrapolation's own estimate says.
///
/// Reason: the estimate is the distance between the extrapolations from
/// (128, 256) and (256, 512). It can vanish by accident: for polyhedral
/// trees the mesh is exact and every V(n) is equal, and where two
/// primitives' errors cancel the difference can pass through zero. What is
/// left after extrapolation is the 1/n⁴ term and manifold3d's own
/// rounding; on a unit sphere the first is 2e-8 of the volume (measured:
/// V(512) is 3.7e-4 short, the extrapolation 8.6e-8), the second about
/// 1e-14. 1e-6 sits fifty times above that residual and a hundred times
/// below the smallest raw tessellation error at 512 segments (about 1e-4),
/// so a real disagreement (a missing, doubled or mis-signed piece of the
/// solid) cannot hide under it.
const EXTRAPOLATION_REL_FLOOR: f64 = 1e-6;

/// Circular segments of the mesh whose point classes the corpus holds
/// (`contains_segments` in the corpus, checked when it is read).
const CONTAINS_SEGMENTS: f64 = 256.0;

/// Random points drawn per tree for the classification check.
const POINTS_PER_TREE: usize = 48;

// ---------------------------------------------------------------------------
// Model → oracle JSON
// ---------------------------------------------------------------------------

// ---------------------------------------------------------------------------
// The named trees
// ---------------------------------------------------------------------------

fn t(x: f64, y: f64, z: f64) -> DAffine3 {
    translate(DVec3::new(x, y, z)).expect("finite")
}

fn rot(x: f64, y: f64, z: f64) -> DAffine3 {
    rotate_xyz(DVec3::new(x, y, z)).expect("finite")
}

fn sc(x: f64, y: f64, z: f64) -> DAffine3 {
    scale(DVec3::new(x, y, z)).expect("non-zero")
}

fn sphere(r: f64, at: DAffine3) -> Model {
    leaf(Primitive::sphere(r).expect("r > 0"), at)
}

fn cuboid(min: [f64; 3], max: [f64; 3]) -> Model {
    leaf(Primitive::Cuboid { min: DVec3::from(min), max: DVec3::from(max) }, DAffine3::IDENTITY)
}

fn cuboid_at(size: [f64; 3], center: bool, at: DAffine3) -> Model {
    leaf(Primitive::cuboid(DVec3::from(size), center).expect("sides > 0"), at)
}

fn cylinder(h: f64, r: f64, center: bool, at: DAffine3) -> Model {
    leaf(Primitive::cylinder(h, r, center).expect("h, r > 0"), at)
}

fn cone(h: f64, r0: f64, r1: f64, center: bool, at: DAffine3) -> Model {
    leaf(Primitive::cone(h, r0, r1, center).expect("valid cone"), at)
}

/// The CSG logo: (cube ∩ sphere) − (three axis cylinders).
fn csg_logo() -> Model {
    let body = inter(&cuboid_at([2.0, 2.0, 2.0], true, DAffine3::IDENTITY), &sphere(1.3, DAffine3::IDENTITY));
    let bar = |at| cylinder(3.0, 0.6, true, at);
    let bars = combine(
        BoolOp::Union,
        &[&bar(DAffine3::IDENTITY), &bar(rot(90.0, 0.0, 0.0)), &bar(rot(0.0, 90.0, 0.0))],
    );
    minus(&body, &bars)
}

/// Six nested booleans, cycling through the operators, each level placed
/// with its own rotation and offset.
fn deep_tree() -> Model {
    let mut m = sphere(1.0, DAffine3::IDENTITY);
    for level in 0..6 {
        let k = f64::from(level);
        let other = match level % 3 {
            0 => cuboid_at([1.4, 1.1, 1.2], true, t(0.5, 0.1 * k, -0.2)),
            1 => cylinder(2.5, 0.35, true, rot(90.0, 10.0 * k, 0.0)),
            _ => cone(1.6, 0.9, 0.2, true, t(-0.3, 0.2, 0.1 * k)),
        };
        let op = [BoolOp::Union, BoolOp::Difference, BoolOp::Intersection][level as usize % 3];
        m = placed(&combine(op, &[&m, &other]), rot(7.0 * k, 11.0, 5.0 * k) * t(0.02 * k, -0.03, 0.01));
    }
    m
}

/// A shear that is not a product of the named transforms.
fn shear() -> DAffine3 {
    from_rows([[1.0, 0.4, -0.2, 0.1], [0.0, 0.9, 0.3, -0.2], [0.1, 0.0, 1.2, 0.3], [0.0, 0.0, 0.0, 1.0]])
        .expect("invertible")
}

/// Every named tree, with its name.
fn named_trees() -> Vec<(&'static str, Model)> {
    let off = t(0.3, -0.2, 0.45);
    let id = DAffine3::IDENTITY;
    vec![
        ("sphere", sphere(1.3, off)),
        ("box", cuboid_at([1.2, 0.7, 2.1], false, off)),
        ("cylinder", cylinder(1.7, 0.6, false, off)),
        ("cone_frustum", cone(1.5, 1.0, 0.4, false, off)),
        ("cone_apex_up", cone(1.5, 0.8, 0.0, false, off)),
        ("cone_apex_down", cone(1.2, 0.0, 0.7, true, off)),
        ("union_sphere_box", union(&sphere(1.0, id), &cuboid_at([1.2, 1.2, 1.2], false, id))),
        (
            "intersection_sphere_box",
            inter(&sphere(1.0, id), &cuboid_at([1.2, 1.2, 1.2], false, t(-0.3, -0.3, -0.3))),
        ),
        (
            "difference_box_sphere",
            minus(&cuboid_at([2.0, 2.0, 2.0], true, id), &sphere(1.2, t(0.4, 0.3, 0.2))),
        ),
        (
            "union_of_three_cylinders",
            combine(
                BoolOp::Union,
                &[
                    &cylinder(2.0, 0.5, true, id),
                    &cylinder(2.0, 0.4, true, rot(90.0, 0.0, 0.0)),
                    &cylinder(2.0, 0.3, true, rot(0.0, 90.0, 0.0)),
                ],
            ),
        ),
        (
            "steinmetz_triple",
            combine(
                BoolOp::Intersection,
                &[
                    &cylinder(3.0, 1.0, true, id),
                    &cylinder(3.0, 1.0, true, rot(90.0, 0.0, 0.0)),
                    &cylinder(3.0, 1.0, true, rot(0.0, 90.0, 0.0)),
                ],
            ),
        ),
        ("ellipsoid", sphere(1.0, t(0.1, 0.2, 0.3) * sc(1.5, 0.6, 0.9))),
        ("rotated_box", cuboid_at([1.3, 0.8, 0.5], true, rot(30.0, 45.0, 60.0))),
        ("rotated_stretched_cylinder", cylinder(1.4, 0.5, true, rot(20.0, -35.0, 50.0) * sc(1.0, 2.0, 0.7))),
        (
            "sheared_box_minus_sphere",
            placed(&minus(&cuboid_at([1.5, 1.5, 1.5], true, id), &sphere(0.9, id)), shear()),
        ),
        ("sheared_cone", cone(1.5, 0.8, 0.0, true, shear())),
        (
            "mirrored_cone_union",
            union(
                &cone(1.0, 0.6, 0.2, false, id),
                &cone(1.0, 0.6, 0.2, false, mirror(DVec3::Z).expect("non-zero")),
            ),
        ),
        (
            "coincident_faces",
            minus(&cuboid([0.0, 0.0, 0.0], [2.0, 2.0, 2.0]), &cuboid([0.0, 0.0, 0.0], [1.0, 2.0, 2.0])),
        ),
        (
            "flush_notch",
            minus(&cuboid([0.0, 0.0, 0.0], [2.0, 2.0, 2.0]), &cuboid([0.5, 0.5, 1.0], [1.5, 1.5, 2.0])),
        ),
        (
            "flush_cut_cylinder",
            minus(&cylinder(2.0, 1.0, false, id), &cuboid([0.0, -1.5, 1.0], [1.5, 1.5, 2.0])),
        ),
        (
            "union_sharing_a_face",
            union(&cuboid([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]), &cuboid([1.0, 0.0, 0.0], [2.0, 1.0, 1.0])),
        ),
        ("tangent_spheres", union(&sphere(1.0, id), &sphere(0.7, t(1.7, 0.0, 0.0)))),
        ("tangent_sphere_in_box", minus(&cuboid_at([2.0, 2.0, 2.0], true, id), &sphere(1.0, id))),
        ("thin_shell_1e-3", minus(&sphere(1.0, id), &sphere(1.0 - 1e-3, id))),
        // Not here: a shell 1e-6 thick. manifold3d handles it (its booleans
        // are exact on the meshes; the extrapolation is as good as for
        // 1e-3), but raycsg's volume(1e-6) of it ran over ten minutes.
        ("drilled_sphere", minus(&sphere(1.0, id), &cylinder(3.0, 0.4, true, rot(0.0, 30.0, 0.0)))),
        (
            "countersink",
            minus(&cuboid_at([2.0, 2.0, 1.0], true, id), &cone(0.6, 0.2, 0.8, false, t(0.0, 0.0, -0.1))),
        ),
        ("cone_apex_in_sphere", inter(&cone(2.0, 1.0, 0.0, true, id), &sphere(0.9, t(0.0, 0.0, 0.3)))),
        (
            "cones_apex_to_apex",
            union(&cone(1.0, 0.7, 0.0, false, id), &cone(1.0, 0.0, 0.7, false, t(0.0, 0.0, 1.0))),
        ),
        (
            "nested_difference",
            minus(&cuboid_at([2.0, 2.0, 2.0], true, id), &minus(&sphere(1.2, id), &sphere(0.6, id))),
        ),
        ("csg_logo", csg_logo()),
        ("csg_logo_small_far", placed(&csg_logo(), t(100.0, -50.0, 20.0) * sc(0.01, 0.01, 0.01))),
        ("deep_tree", deep_tree()),
    ]
}

// ---------------------------------------------------------------------------
// Random points
// ---------------------------------------------------------------------------

/// [`POINTS_PER_TREE`] points in the solid's box grown by a tenth.
fn points_for(name: &str, s: &Solid) -> Vec<[f64; 3]> {
    let seed = name
        .bytes()
        .fold(0xcbf2_9ce4_8422_2325_u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3));
    let mut rng = SplitMix(seed);
    let b = s.bounds();
    let pad = (b.max - b.min) * 0.1;
    let (lo, size) = (b.min - pad, b.max - b.min + pad * 2.0);
    (0..POINTS_PER_TREE)
        .map(|_| {
            let u = DVec3::new(rng.unit(), rng.unit(), rng.unit());
            (lo + size * u).to_array()
        })
        .collect()
}

// ---------------------------------------------------------------------------
// The corpus
// ---------------------------------------------------------------------------

fn corpus_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/oracle_volumes.json")
}

fn read_corpus() -> Value {
    let text =
        std::fs::read_to_string(corpus_path()).expect("tests/fixtures/oracle_volumes.json is committed");
    serde_json::from_str(&text).expect("the corpus is JSON")
}

/// The corpus entry named `name`.
///
/// # Panics
/// If it is missing, or its tree is not the one built here (the corpus is
/// stale: regenerate it, see the file's docs).
fn entry<'a>(corpus: &'a Value, name: &str, model: &Model) -> &'a Value {
    let e = corpus["trees"]
        .as_array()
        .expect("a list of trees")
        .iter()
        .find(|e| e["name"] == name)
        .unwrap_or_else(|| panic!("{name} is not in the corpus: regenerate it (see tests/oracle.rs)"));
    assert!(
        same_tree(&e["tree"], &model_json(model)),
        "{name}: the corpus holds another tree: regenerate it (see tests/oracle.rs)\n  corpus: {}\n  here:   {}",
        e["tree"],
        model_json(model)
    );
    e
}

fn num(v: &Value) -> f64 {
    v.as_f64().expect("a number")
}

/// The depth of the chain [`conversion_is_iterative_and_keeps_every_field`]
/// converts.
const DEEP_CHAIN: usize = 2_000;

#[test]
fn conversion_is_iterative_and_keeps_every_field() {
    let m = placed(
        &minus(&cuboid([0.0, 0.0, 0.0], [1.0, 2.0, 3.0]), &cone(1.0, 0.5, 0.0, false, t(1.0, 2.0, 3.0))),
        sc(2.0, 1.0, 1.0),
    );
    let expected = json!({
        "op": "union", "matrix": [2.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        "children": [{"op": "difference", "children": [
            {"prim": "cuboid", "min": [0.0, 0.0, 0.0], "max": [1.0, 2.0, 3.0]},
            {"prim": "cone", "r0": 0.5, "r1": 0.0, "z0": 0.0, "z1": 1.0,
             "matrix": [1.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 2.0, 0.0, 0.0, 1.0, 3.0]}]}]
    });
    assert_eq!(model_json(&m), expected);
    // A chain of one-child unions, built straight into the arena. (Not far
    // deeper: dropping a serde_json `Value` recurses.)
    let mut deep = sphere(1.0, DAffine3::IDENTITY);
    for _ in 0..DEEP_CHAIN {
        let below = deep.root.expect("a root");
        let top = deep.push(ModelNode::new(NodeKind::Bool(BoolOp::Union), SourcePos::default()));
        deep.add_child(top, below);
        deep.root = Some(top);
    }
    let mut v = &model_json(&deep);
    let mut depth = 0;
    while let Some(c) = v.get("children") {
        v = &c[0];
        depth += 1;
    }
    assert_eq!((depth, v["prim"].as_str()), (DEEP_CHAIN, Some("sphere")));
}

/// raycsg's volume of every named tree, computed on all cores (the
/// integration is serial per tree).
fn raycsg_volumes(trees: &[(&'static str, Model)]) -> Vec<raycsg::query::Volume> {
    let next = AtomicUsize::new(0);
    let workers = std::thread::available_parallelism().map_or(2, |n| n.get()).min(trees.len());
    let mut out: Vec<Option<raycsg::query::Volume>> = vec![None; trees.len()];
    let done = Mutex::new(&mut out);
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some((_, model)) = trees.get(i) else { break };
                    let v = Solid::build(model).expect("the named trees are regular").volume(VOLUME_REL_TOL);
                    done.lock().expect("no worker panics holding it")[i] = Some(v);
                }
            });
        }
    });
    out.into_iter().map(|v| v.expect("every tree was integrated")).collect()
}

#[test]
fn volumes_agree_with_manifold() {
    let corpus = read_corpus();
    let trees = named_trees();
    let volumes = raycsg_volumes(&trees);
    let mut failures = Vec::new();
    println!(
        "{:<30} {:>22} {:>10} {:>22} {:>10} {:>10} {:>10} {:>7}",
        "tree", "raycsg", "± bound", "manifold ∞", "± est", "rel diff", "allowed", "seconds"
    );
    for ((name, model), v) in trees.iter().zip(&volumes) {
        let e = entry(&corpus, name, model);
        let (oracle, est) = (num(&e["extrapolated"]), num(&e["estimate"]));
        let allowed = v.error_bound + est.max(EXTRAPOLATION_REL_FLOOR * oracle.abs());
        let diff = (v.volume - oracle).abs();
        println!(
            "{name:<30} {:>22.15e} {:>10.2e} {:>22.15e} {:>10.2e} {:>10.2e} {:>10.2e} {:>7.2}",
            v.volume,
            v.error_bound,
            oracle,
            est,
            diff / oracle.abs(),
            allowed / oracle.abs(),
            v.seconds
        );
        let agree = diff <= allowed; // false for a NaN
        if !agree {
            failures.push(format!(
                "{name}: raycsg {} ± {:e}, manifold {oracle} ± {est:e}: differ by {diff:e} > {allowed:e}",
                v.volume, v.error_bound
            ));
        }
    }
    assert!(failures.is_empty(), "volumes disagree:\n{}", failures.join("\n"));
}

#[test]
fn points_agree_with_manifold() {
    let corpus = read_corpus();
    assert_eq!(num(&corpus["contains_segments"]), CONTAINS_SEGMENTS, "the corpus's mesh for points");
    let (mut checked, mut skipped, mut failures) = (0, 0, Vec::new());
    for (name, model) in named_trees() {
        let e = entry(&corpus, name, &model);
        let s = Solid::build(&model).expect("the named trees are regular");
        let points = e["points"].as_array().expect("points");
        let inside = e["inside"].as_array().expect("classes");
        assert_eq!(points.len(), inside.len(), "{name}: one class per point");
        for (p, inside) in points.iter().zip(inside) {
            let p = DVec3::new(num(&p[0]), num(&p[1]), num(&p[2]));
            if !class_is_certain(&s, p, CONTAINS_SEGMENTS, 0.0) {
                skipped += 1;
                continue;
            }
            checked += 1;
            let expected = if inside.as_bool().expect("a bool") { Class::In } else { Class::Out };
            let got = s.classify(p);
            if got != expected {
                failures.push(format!("{name}: {p} is {got:?} in raycsg, {expected:?} in the mesh"));
            }
        }
    }
    println!("{checked} points checked, {skipped} too near a surface for the mesh to decide");
    assert!(checked > 20 * named_trees().len(), "too few points far enough from surfaces: {checked}");
    assert!(failures.is_empty(), "classes disagree:\n{}", failures.join("\n"));
}

// ---------------------------------------------------------------------------
// Ray crossings against the committed meshes, read as mesh leaves
// ---------------------------------------------------------------------------

/// Random rays cast per tree in [`ray_crossings_agree_with_manifold_meshes`].
const RAYS_PER_TREE: usize = 1000;

/// A crossing is compared only where the ray meets the surface at least
/// this steeply (|cos| between the ray and the normal): at a grazing angle
/// the tessellation moves the crossing along the ray by δ / |cos|, without
/// bound at a silhouette, where the count can change too.
const MIN_CROSSING_COS: f64 = 0.25;

/// Crossings and gaps are compared only where every span and gap of the
/// exact ray is longer than this many times the largest move a crossing
/// can make (δ / |cos|): closer, the mesh may fuse or split them.
const SEPARATION_MOVES: f64 = 4.0;

/// The meshes' index: `tests/fixtures/oracle_meshes/index.json`.
fn mesh_index() -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/oracle_meshes/index.json");
    let text = std::fs::read_to_string(&path).expect("tests/fixtures/oracle_meshes/index.json is committed");
    serde_json::from_str(&text).expect("the index is JSON")
}

/// Casts random rays at each corpus tree and at manifold3d's mesh of it,
/// read by raycsg's OFF reader as one mesh leaf: the mesh leaf's spans must
/// match the exact spans in number, with every end within δ / |cos θ| (δ
/// the tessellation error of the tree's curved leaves, θ the angle between
/// the ray and the exact normal), wherever the ray is away from silhouettes
/// and creases: every exact crossing steeper than [`MIN_CROSSING_COS`],
/// farther than 4δ from every other leaf's surface (where two surfaces
/// meet, the mesh's crease is cut elsewhere), spans and gaps longer than
/// [`SEPARATION_MOVES`] moves, and, away from its crossings, the ray more
/// than 2δ from every leaf's surface (no tangency or crease nearby).
#[test]
fn ray_crossings_agree_with_manifold_meshes() {
    let index = mesh_index();
    let segments = num(&index["segments"]);
    let trees = named_trees();
    let (mut compared, mut skipped, mut worst, mut failures) = (0usize, 0usize, 0.0f64, Vec::new());
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/oracle_meshes");
    let meshes = index["meshes"].as_array().expect("a list of meshes");
    let mut per_tree = Vec::new();
    for m in meshes {
        let name = m["name"].as_str().expect("a name");
        per_tree.push((name, compared));
        let (_, model) = trees.iter().find(|(n, _)| *n == name).expect("every mesh is of a corpus tree");
        let exact = Solid::build(model).expect("the named trees are regular");
        let mesh = raycsg::mesh::load_file(&dir.join(m["file"].as_str().expect("a file")), false)
            .unwrap_or_else(|e| panic!("{name}: the committed mesh does not load: {e}"));
        assert_eq!(mesh.triangles().len() as f64, num(&m["triangles"]), "{name}: triangle count");
        let mut mm = Model::new(name);
        let prim = Primitive::Mesh(raycsg::model::MeshRef(std::sync::Arc::new(mesh)));
        mm.root = Some(mm.push(ModelNode::new(NodeKind::Primitive(prim), SourcePos::default())));
        let meshed = Solid::build(&mm).expect("a mesh leaf builds");
        let delta = exact.leaves().iter().map(|l| tessellation_error(l, segments)).fold(0.0, f64::max);
        let floor = 1e-9 * exact.bounds().diagonal();
        let seed =
            name.bytes().fold(0x9e37_79b9_u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3));
        let mut rng = SplitMix(seed);
        let b = exact.bounds();
        for _ in 0..RAYS_PER_TREE {
            let target = b.min + (b.max - b.min) * DVec3::new(rng.unit(), rng.unit(), rng.unit());
            let dir = DVec3::new(rng.unit() - 0.5, rng.unit() - 0.5, rng.unit() - 0.5);
            let Some(dir) = dir.try_normalize() else { continue };
            let ray = raycsg::ray::Ray::new(target - dir * 2.0 * b.diagonal(), dir);
            let a = exact.spans(&ray, f64::NEG_INFINITY, f64::INFINITY);
            let c = meshed.spans(&ray, f64::NEG_INFINITY, f64::INFINITY);
            // How far each exact crossing may move, or None where it is not
            // comparable (grazing, or near another leaf's surface).
            let moves: Option<Vec<f64>> =
                a.as_slice()
                    .iter()
                    .flat_map(|s| [s.enter, s.exit])
                    .map(|h| {
                        let cos = exact.normal(&ray, &h).dot(ray.dir).abs();
                        let p = ray.at(h.t);
                        let near_other =
                            exact.leaves().iter().enumerate().any(|(i, l)| {
                                i as u32 != h.leaf && l.surface_distance_bound(p) <= 4.0 * delta
                            });
                        (cos >= MIN_CROSSING_COS && !near_other).then_some(delta / cos + floor)
                    })
                    .collect();
            let Some(moves) = moves else {
                skipped += 1;
                continue;
            };
            // Near a silhouette or a crease the ray may cross the mesh where
            // it does not cross the solid: away from its exact crossings it
            // must stay more than 2δ from every leaf's surface. Sampled every
            // δ along the ray; the distance bounds are 1-Lipschitz lower
            // bounds, so no closer approach hides between samples.
            let ends_at: Vec<f64> = a.as_slice().iter().flat_map(|s| [s.enter.t, s.exit.t]).collect();
            // (Polyhedral trees are meshed exactly: nothing to sample.)
            let step = delta;
            let clear = delta == 0.0
                || b.clip(&ray, f64::NEG_INFINITY, f64::INFINITY).is_none_or(|(t0, t1)| {
                    let n = ((t1 - t0) / step).ceil() as usize;
                    (0..=n).all(|k| {
                        let t = t0 + step * k as f64;
                        if ends_at.iter().zip(&moves).any(|(e, m)| (t - e).abs() <= 4.0 * (m + step)) {
                            return true;
                        }
                        let p = ray.at(t);
                        exact.leaves().iter().all(|l| l.surface_distance_bound(p) > 2.0 * delta + step)
                    })
                });
            if !clear {
                skipped += 1;
                continue;
            }
            let ends: Vec<f64> = a.as_slice().iter().flat_map(|s| [s.enter.t, s.exit.t]).collect();
            let biggest = moves.iter().copied().fold(floor, f64::max);
            if ends.windows(2).any(|w| w[1] - w[0] <= SEPARATION_MOVES * biggest) {
                skipped += 1;
                continue;
            }
            compared += 1;
            let got: Vec<f64> = c.as_slice().iter().flat_map(|s| [s.enter.t, s.exit.t]).collect();
            if got.len() != ends.len() {
                let jig: Vec<usize> = (1..6)
                    .map(|k| {
                        let r = raycsg::ray::Ray::new(
                            ray.origin + ray.dir.any_orthonormal_vector() * (1e-7 * f64::from(k)),
                            ray.dir,
                        );
                        meshed.spans(&r, f64::NEG_INFINITY, f64::INFINITY).len()
                    })
                    .collect();
                let pts: Vec<String> = got
                    .iter()
                    .map(|&t| {
                        let p = ray.at(t);
                        let d: Vec<String> = exact
                            .leaves()
                            .iter()
                            .map(|l| format!("{:.2e}", l.surface_distance_bound(p)))
                            .collect();
                        format!("t={t} dist=[{}] class={:?}", d.join(","), exact.classify(p))
                    })
                    .collect();
                failures.push(format!(
                    "{name}: {ray:?}: {} ends exact, {} on the mesh: exact {ends:?}\n  {}\n  jiggled counts {jig:?} delta {delta}",
                    ends.len(),
                    got.len(),
                    pts.join("\n  ")
                ));
                continue;
            }
            for ((e, g), m) in ends.iter().zip(&got).zip(&moves) {
                let d = (e - g).abs();
                worst = worst.max(if delta > 0.0 { d / (m - floor).max(floor) } else { 0.0 });
                if d.is_nan() || d > *m {
                    failures.push(format!("{name}: {ray:?}: end {e} exact, {g} on the mesh, allowed {m:e}"));
                }
            }
        }
    }
    println!(
        "{compared} rays compared over {} meshes, {skipped} skipped near silhouettes, creases or thin parts; \
         largest end error {worst:.3} of its allowance",
        meshes.len()
    );
    let counts: Vec<(&str, usize)> = per_tree
        .iter()
        .enumerate()
        .map(|(i, &(name, before))| (name, per_tree.get(i + 1).map_or(compared, |n| n.1) - before))
        .collect();
    println!("rays compared per tree: {counts:?}");
    assert!(compared >= RAYS_PER_TREE * meshes.len() / 5, "too few rays compared: {compared}");
    assert!(failures.is_empty(), "{} disagreements:\n{}", failures.len(), failures.join("\n"));
}

// ---------------------------------------------------------------------------
// Live: manifold3d through Python
// ---------------------------------------------------------------------------

/// The corpus, computed afresh by `tests/oracle/make_fixtures.py`.
fn compute_corpus() -> Value {
    let trees: Vec<Value> = named_trees()
        .into_iter()
        .map(|(name, model)| {
            let s = Solid::build(&model).expect("the named trees are regular");
            json!({"name": name, "tree": model_json(&model), "points": points_for(name, &s)})
        })
        .collect();
    let mut child = support::spawn_oracle("make_fixtures.py");
    let request = serde_json::to_vec(&json!({ "trees": trees })).expect("serializable");
    child.stdin.take().expect("piped").write_all(&request).expect("the oracle reads its input");
    let out = child.wait_with_output().expect("the oracle finishes");
    assert!(out.status.success(), "make_fixtures.py failed ({})", out.status);
    serde_json::from_slice(&out.stdout).expect("the oracle writes JSON")
}

/// Relative agreement asked of a recomputed manifold volume: manifold3d is
/// deterministic for one version, but another version or platform may
/// round a few ulps differently in its booleans.
const LIVE_REL: f64 = 1e-9;

#[test]
#[ignore = "needs python3 with manifold3d and numpy; run with -- --ignored"]
fn live_manifold_matches_corpus() {
    if let Some(why) = support::manifold_missing() {
        println!("skipped: {why} (pip install manifold3d numpy)");
        return;
    }
    let fresh = compute_corpus();
    if std::env::var_os("RAYCSG_REGENERATE_ORACLE").is_some() {
        let text = serde_json::to_string_pretty(&fresh).expect("serializable") + "\n";
        std::fs::write(corpus_path(), text).expect("the corpus is writable");
        println!("wrote {}", corpus_path().display());
        return;
    }
    let committed = read_corpus();
    let mut failures = Vec::new();
    for (name, model) in named_trees() {
        let (old, new) = (entry(&committed, name, &model), entry(&fresh, name, &model));
        let pairs = old["volumes"]
            .as_array()
            .expect("volumes")
            .iter()
            .zip(new["volumes"].as_array().expect("volumes"));
        for (seg, (a, b)) in committed["segments"].as_array().expect("segments").iter().zip(pairs) {
            let (a, b) = (num(a), num(b));
            if (a - b).abs() > LIVE_REL * a.abs().max(b.abs()) {
                failures.push(format!("{name} at {seg} segments: committed {a}, now {b}"));
            }
        }
        if old["inside"] != new["inside"] {
            failures.push(format!("{name}: point classes changed"));
        }
    }
    assert!(failures.is_empty(), "the corpus is stale or manifold3d changed:\n{}", failures.join("\n"));
}
