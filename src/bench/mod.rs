//! `raycsg bench`: rays per second of ray classification on fixed workloads.

pub mod accuracy;
pub mod alloc;
pub mod compare;
pub mod images;
pub mod plot;
pub mod precision;
pub mod report;
pub mod scaling;
pub mod solver;
pub mod tolerance;
pub mod volume;

use std::time::Instant;

use glam::DVec3;
use rayon::prelude::*;

use crate::csg::{Scratch, Solid};
use crate::error::SourcePos;
use crate::model::{BoolOp, Model, ModelNode, NodeKind, Primitive};
use crate::ray::Ray;

/// A pinhole camera for benchmark rays: like POV-Ray's, with a horizontal
/// field of view.
#[derive(Clone, Copy, Debug)]
pub struct BenchCamera {
    /// Eye position.
    pub eye: DVec3,
    /// The point looked at.
    pub look_at: DVec3,
    /// The up direction.
    pub up: DVec3,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
}

impl BenchCamera {
    /// The camera of the reference scene `bench1` (as in its POV-Ray file).
    pub const BENCH1: Self = Self {
        eye: DVec3::new(0.3, -10.0, 7.0),
        look_at: DVec3::new(0.1, 1.0, 0.4),
        up: DVec3::Z,
        hfov_deg: 57.0,
    };

    /// The primary ray through the centre of pixel `(i, j)` of `w × h`.
    #[must_use]
    pub fn ray(&self, i: u32, j: u32, w: u32, h: u32) -> Ray {
        self.frame(w, h).ray(i, j)
    }

    /// The camera's frame for a `w × h` image, computed once per image.
    #[must_use]
    pub fn frame(&self, w: u32, h: u32) -> CameraFrame {
        let fwd = (self.look_at - self.eye).normalize();
        let right = fwd.cross(self.up).normalize();
        let up = right.cross(fwd);
        let half = (self.hfov_deg.to_radians() / 2.0).tan();
        let (fw, fh) = (f64::from(w), f64::from(h));
        CameraFrame {
            eye: self.eye,
            corner: fwd - right * half + up * (half * fh / fw),
            dx: right * (2.0 * half / fw),
            dy: -up * (2.0 * half / fw),
        }
    }
}

/// A camera's pixel grid in world space.
#[derive(Clone, Copy, Debug)]
pub struct CameraFrame {
    eye: DVec3,
    /// The direction through the image's top-left corner.
    corner: DVec3,
    /// One pixel to the right.
    dx: DVec3,
    /// One pixel down.
    dy: DVec3,
}

impl CameraFrame {
    /// The primary ray through the centre of pixel `(i, j)`.
    #[must_use]
    pub fn ray(&self, i: u32, j: u32) -> Ray {
        Ray::new(self.eye, self.corner + self.dx * (f64::from(i) + 0.5) + self.dy * (f64::from(j) + 0.5))
    }
}

/// The result of one workload.
#[derive(Clone, Debug)]
pub struct BenchResult {
    /// What was measured.
    pub name: String,
    /// Primitives in the model.
    pub primitives: usize,
    /// Rays per run.
    pub rays: u64,
    /// Rays that hit the solid.
    pub hits: u64,
    /// Best seconds over the runs.
    pub seconds: f64,
    /// Threads used.
    pub threads: usize,
}

impl BenchResult {
    /// Rays per second.
    #[must_use]
    pub fn rays_per_second(&self) -> f64 {
        self.rays as f64 / self.seconds
    }
}

/// Classifies every primary ray of a `w × h` image (first hit: the spans
/// over `[0, ∞)`), `runs` times, on `threads` threads; keeps the best time.
#[must_use]
pub fn primary_rays(
    name: &str,
    solid: &Solid,
    cam: &BenchCamera,
    w: u32,
    h: u32,
    threads: usize,
    runs: u32,
) -> BenchResult {
    primary(name, solid, cam, (w, h), threads, runs, |ray, scratch| {
        let spans = solid.spans_with(ray, 0.0, f64::INFINITY, scratch);
        let hit = !spans.is_empty();
        scratch.recycle(spans);
        hit
    })
}

/// As [`primary_rays`], but each ray asks only for its first crossing
/// ([`Solid::first_crossing`]): what a renderer's camera ray needs, and
/// what a mesh engine's closest-hit query gives.
#[must_use]
pub fn primary_first_crossings(
    name: &str,
    solid: &Solid,
    cam: &BenchCamera,
    w: u32,
    h: u32,
    threads: usize,
    runs: u32,
) -> BenchResult {
    primary(name, solid, cam, (w, h), threads, runs, |ray, scratch| {
        solid.first_crossing(ray, 0.0, f64::INFINITY, scratch).is_some()
    })
}

/// Times `hit` over one primary ray per pixel, counting the rays it says hit.
/// The rays are made before the clock starts (the mesh harness, too, hands
/// Embree its rays outside the stage it times): what is timed is the
/// classification alone.
fn primary(
    name: &str,
    solid: &Solid,
    cam: &BenchCamera,
    (w, h): (u32, u32),
    threads: usize,
    runs: u32,
    hit: impl Fn(&Ray, &mut Scratch) -> bool + Sync,
) -> BenchResult {
    let pool = pool(threads);
    let frame = cam.frame(w, h);
    let rays: Vec<Ray> = (0..h).flat_map(|j| (0..w).map(move |i| frame.ray(i, j))).collect();
    let (best, hits) = best_of(runs, || {
        let start = Instant::now();
        let hits = pool.install(|| {
            rays.par_chunks(w.max(1) as usize)
                .map_init(Scratch::default, |scratch, row| {
                    row.iter().filter(|r| hit(r, scratch)).count() as u64
                })
                .sum()
        });
        (start.elapsed().as_secs_f64(), hits)
    });
    BenchResult {
        name: name.to_owned(),
        primitives: solid.primitive_count(),
        rays: u64::from(w) * u64::from(h),
        hits,
        seconds: best,
        threads,
    }
}

/// The CPU's model name, as `/proc/cpuinfo` gives it (None elsewhere), for
/// the headers of benchmark reports.
#[must_use]
pub fn cpu_name() -> Option<String> {
    let info = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("model name"))?;
    Some(line.split(':').nth(1)?.trim().to_owned())
}

/// A thread pool of `threads` workers for one workload.
fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool")
}

/// Runs `run` (which returns its seconds and a count) `runs` times, at
/// least once; keeps the best seconds and the last count.
fn best_of(runs: u32, mut run: impl FnMut() -> (f64, u64)) -> (f64, u64) {
    (0..runs.max(1)).map(|_| run()).fold((f64::INFINITY, 0), |(best, _), (s, n)| (best.min(s), n))
}

/// A union of `n` spheres on a jittered grid filling the cube `[-1, 1]³`,
/// their radius shrinking with `n` so the cube stays about as full.
#[must_use]
pub fn sphere_union(n: usize) -> Model {
    let mut m = Model::new(format!("union of {n} spheres"));
    let root = m.push(ModelNode::new(NodeKind::Bool(BoolOp::Union), SourcePos::default()));
    m.root = Some(root);
    let side = (n as f64).cbrt().ceil() as usize;
    let cell = 2.0 / side as f64;
    let mut rng = crate::rng::Rng(0x2545_F491_4F6C_DD1D);
    let mut rnd = || rng.unit();
    for k in 0..n {
        let (i, j, l) = (k % side, (k / side) % side, k / (side * side));
        let c = DVec3::new(i as f64, j as f64, l as f64) * cell - DVec3::ONE
            + DVec3::new(rnd(), rnd(), rnd()) * cell * 0.5
            + DVec3::splat(cell * 0.25);
        let mut s = ModelNode::new(
            NodeKind::Primitive(Primitive::sphere(cell * (0.3 + 0.3 * rnd())).expect("positive radius")),
            SourcePos::default(),
        );
        s.parent_from_local = glam::DAffine3::from_translation(c);
        let id = m.push(s);
        m.add_child(root, id);
    }
    m
}

/// A unit sphere as a closed triangle mesh of `8 n²` triangles (`n` rings
/// of `2n` segments between the poles), as one mesh leaf: how the cost of a
/// mesh ray grows with its size (the BVH keeps it near logarithmic).
///
/// # Panics
/// If `n < 2`.
#[must_use]
pub fn mesh_sphere(n: usize) -> Model {
    assert!(n >= 2, "a mesh sphere needs two rings at least");
    use std::f64::consts::{PI, TAU};
    let seg = 2 * n;
    let mut v = vec![DVec3::Z, DVec3::NEG_Z];
    for k in 1..n {
        let (s, c) = (PI * k as f64 / n as f64).sin_cos();
        v.extend((0..seg).map(|i| {
            let (sa, ca) = (TAU * i as f64 / seg as f64).sin_cos();
            DVec3::new(s * ca, s * sa, c)
        }));
    }
    let at = |ring: usize, i: usize| (2 + (ring - 1) * seg + i % seg) as u32;
    let mut t = Vec::new();
    for i in 0..seg {
        t.push([0, at(1, i), at(1, i + 1)]);
        t.push([1, at(n - 1, i + 1), at(n - 1, i)]);
        for ring in 1..n - 1 {
            t.push([at(ring, i), at(ring + 1, i), at(ring + 1, i + 1)]);
            t.push([at(ring, i), at(ring + 1, i + 1), at(ring, i + 1)]);
        }
    }
    let faces = (0..t.len() as u32).collect();
    let mesh = crate::mesh::trimesh::TriMesh::new(v, t, faces).expect("a closed sphere mesh");
    let mut m = Model::new(format!("mesh sphere of {} triangles", 8 * n * n));
    let prim = Primitive::Mesh(crate::model::MeshRef(std::sync::Arc::new(mesh)));
    m.root = Some(m.push(ModelNode::new(NodeKind::Primitive(prim), SourcePos::default())));
    m
}

/// The camera used for the sphere unions: looking at the cube from outside.
pub const SPHERES_CAMERA: BenchCamera =
    BenchCamera { eye: DVec3::new(2.5, -4.0, 2.0), look_at: DVec3::ZERO, up: DVec3::Z, hfov_deg: 40.0 };

/// The reference scene of the render benchmark: bench1's solids with the
/// camera, light and checkered ground of its POV-Ray file.
pub const BENCH1_SCENE_NAME: &str = "csg-scenes/bench1.ron";
/// Its text.
pub const BENCH1_SCENE: &str = include_str!("../../csg-scenes/bench1.ron");

/// Renders `scene` (shaded, with every effect it calls for) at `w × h`,
/// one sample per pixel, `runs` times on `threads` threads; keeps the best
/// trace time. `rays` counts camera rays, `hits` the shadow rays.
#[must_use]
pub fn render_scene(
    name: &str,
    scene: &crate::render::scene::Scene,
    w: u32,
    h: u32,
    threads: usize,
    runs: u32,
) -> BenchResult {
    use crate::render::trace::{Shading, Tracer, render_with};
    let pool = pool(threads);
    let camera = scene.camera.unwrap_or_default().resolve(&scene.framed_bounds(), w, h);
    let tracer = Tracer::new(scene, Shading::Whitted);
    let (best, shadow) = best_of(runs, || {
        let frame = pool.install(|| render_with(&tracer, &camera, 1, false, &|_| {}));
        (frame.seconds, frame.counts.shadow)
    });
    BenchResult {
        name: name.to_owned(),
        primitives: scene.objects.iter().map(|o| o.solid.primitive_count()).sum(),
        rays: u64::from(w) * u64::from(h),
        hits: shadow,
        seconds: best,
        threads,
    }
}
