//! Meshes by dual contouring: their volumes against closed forms, their
//! topology (closed, outward, and how often not manifold), the distance of
//! their vertices from the true surface, exact boxes, and the command line.

use std::collections::HashMap;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use glam::DVec3;
use raycsg::csg::Solid;
use raycsg::export::mesh::{Mesh, mesh_solid, mesh_volume};
use raycsg::load::{Format, load_solid, parse_model};
use raycsg::ray::Ray;

fn solid(text: &str) -> Solid {
    Solid::build(&parse_model("test.scad", text, Format::Scad).expect("parse")).expect("build")
}

/// What welding a mesh's identical positions shows of its topology.
#[derive(Debug, Default, PartialEq)]
struct Topology {
    /// Welded vertices.
    vertices: usize,
    /// Directed edges `a → b` whose count differs from that of `b → a`.
    unmatched: usize,
    /// Directed edges used by more than one triangle (so the undirected
    /// edge bounds four faces or more).
    shared: usize,
    /// Triangles with two corners at one position.
    degenerate: usize,
    /// Vertices whose triangles form more than one fan.
    pinched: usize,
}

impl Topology {
    /// Closed and manifold: every directed edge matched by exactly one reversed edge.
    fn is_closed_manifold(&self) -> bool {
        self.unmatched == 0 && self.shared == 0 && self.degenerate == 0 && self.pinched == 0
    }
}

fn topology(mesh: &Mesh) -> Topology {
    let mut ids: HashMap<[u64; 3], u32> = HashMap::new();
    let tris: Vec<[u32; 3]> = mesh
        .triangle_points()
        .map(|t| {
            t.map(|p| {
                let n = ids.len() as u32;
                *ids.entry(p.to_array().map(f64::to_bits)).or_insert(n)
            })
        })
        .collect();
    let mut directed: HashMap<(u32, u32), u32> = HashMap::new();
    let mut link: HashMap<u32, Vec<(u32, u32)>> = HashMap::new();
    let mut topo = Topology { vertices: ids.len(), ..Topology::default() };
    for &[a, b, c] in &tris {
        if a == b || b == c || c == a {
            topo.degenerate += 1;
            continue;
        }
        for (p, q, r) in [(a, b, c), (b, c, a), (c, a, b)] {
            *directed.entry((p, q)).or_default() += 1;
            link.entry(p).or_default().push((q, r));
        }
    }
    for (&(a, b), &n) in &directed {
        if directed.get(&(b, a)).copied().unwrap_or(0) != n {
            topo.unmatched += 1;
        }
        if n > 1 {
            topo.shared += 1;
        }
    }
    // Around a manifold vertex the far edges of its triangles form one cycle.
    for edges in link.values() {
        let next: HashMap<u32, u32> = edges.iter().copied().collect();
        if next.len() != edges.len() {
            topo.pinched += 1;
            continue;
        }
        let (start, mut at, mut steps) = (edges[0].0, edges[0].1, 1);
        while at != start && steps <= edges.len() {
            at = next.get(&at).copied().unwrap_or(start);
            steps += 1;
        }
        if steps != edges.len() {
            topo.pinched += 1;
        }
    }
    topo
}

/// Thirteen directions: the axes, the face diagonals and the body diagonals.
fn directions() -> Vec<DVec3> {
    let mut out = Vec::new();
    for x in -1i32..=1 {
        for y in -1i32..=1 {
            for z in -1i32..=1 {
                let d = DVec3::new(x.into(), y.into(), z.into());
                // One of each opposite pair.
                if d != DVec3::ZERO && [x, y, z].into_iter().find(|&c| c != 0) == Some(1) {
                    out.push(d.normalize());
                }
            }
        }
    }
    out
}

/// An upper bound on the distance from `p` to the solid's surface, by the
/// kernel: the nearest span end on lines through `p` in thirteen directions
/// (infinite when no line meets the solid).
fn surface_distance_above(solid: &Solid, p: DVec3, dirs: &[DVec3]) -> f64 {
    let mut best = f64::INFINITY;
    for &d in dirs {
        let ray = Ray::new(p, d);
        for s in solid.spans(&ray, f64::NEG_INFINITY, f64::INFINITY).as_slice() {
            best = best.min(s.enter.t.abs()).min(s.exit.t.abs());
        }
    }
    best
}

/// Triangles that face against the surface they stand for (folds, the
/// usual sign of a self-intersection): the kernel's normal at the nearest
/// crossing of the line through the centroid along the triangle's normal
/// points the other way. Degenerate triangles are not counted.
fn flipped_triangles(solid: &Solid, mesh: &Mesh) -> usize {
    mesh.triangle_points()
        .filter(|&[a, b, c]| {
            let Some(n) = (b - a).cross(c - a).try_normalize() else { return false };
            let ray = Ray::new((a + b + c) / 3.0, n);
            let spans = solid.spans(&ray, f64::NEG_INFINITY, f64::INFINITY);
            let nearest = spans
                .as_slice()
                .iter()
                .flat_map(|s| [s.enter, s.exit])
                .min_by(|x, y| x.t.abs().total_cmp(&y.t.abs()));
            nearest.is_some_and(|h| solid.normal(&ray, &h).dot(n) < 0.0)
        })
        .count()
}

/// The shapes with closed-form volumes, as OpenSCAD text.
fn shapes() -> Vec<(&'static str, &'static str, f64)> {
    vec![
        ("sphere", "sphere(r = 1);", 4.0 / 3.0 * PI),
        ("box", "translate([0.3, -1.7, 2.1]) cube([2, 1, 0.5]);", 1.0),
        ("cylinder", "cylinder(h = 2, r = 0.5);", PI * 0.25 * 2.0),
        ("cone", "cylinder(h = 2, r1 = 1, r2 = 0);", PI * 2.0 / 3.0),
        (
            "box minus cylinder",
            "difference() { cube(2, center = true); cylinder(h = 3, r = 0.5, center = true); }",
            8.0 - PI * 0.25 * 2.0,
        ),
        ("torus", "rotate_extrude() translate([2, 0]) circle(r = 0.5);", 2.0 * PI * PI * 2.0 * 0.25),
    ]
}

const RESOLUTIONS: [u32; 4] = [16, 32, 64, 128];

/// The relative volume error at `RESOLUTIONS`, with each mesh's topology.
fn convergence(text: &str, exact: f64) -> Vec<(u32, f64, Topology, usize)> {
    let s = solid(text);
    RESOLUTIONS
        .iter()
        .map(|&r| {
            let mesh = mesh_solid(&s, r).expect("mesh");
            let err = (mesh_volume(mesh.triangle_points()) - exact).abs() / exact;
            (r, err, topology(&mesh), mesh.triangles.len())
        })
        .collect()
}

#[test]
fn volumes_converge_to_the_closed_forms() {
    // Bounds at resolution 128, about twice what was measured (5.5e-5,
    // 8.2e-5, 3.7e-5, 2.1e-5); the error of curved surfaces falls as 1/R²
    // (each doubling divides it by 2.4 to 4.4), which is asserted as at
    // least a halving.
    let bounds = [
        ("sphere", 1.2e-4),
        ("box", 1e-12),
        ("cylinder", 1.7e-4),
        ("cone", 8e-5),
        ("box minus cylinder", 5e-5),
        // Measured 4.6e-4: the tube is 1/10 of the extent, a few cells across.
        ("torus", 1e-3),
    ];
    for (name, text, exact) in shapes() {
        let rows = convergence(text, exact);
        for (r, err, topo, tris) in &rows {
            println!("{name:<20} R {r:>4}: {tris:>7} triangles, volume error {err:.3e}, {topo:?}");
        }
        let bound = bounds.iter().find(|b| b.0 == name).expect("a bound").1;
        let last = rows.last().expect("rows").1;
        assert!(last <= bound, "{name}: relative error {last:e} at 128 above {bound:e}");
        if name != "box" {
            for w in rows.windows(2) {
                assert!(
                    w[1].1 < w[0].1 / 2.0,
                    "{name}: the error does not fall with resolution: {:e} at {} then {:e} at {}",
                    w[0].1,
                    w[0].0,
                    w[1].1,
                    w[1].0
                );
            }
        }
    }
}

#[test]
fn meshes_are_closed_and_manifold() {
    for (name, text, _) in shapes() {
        for (r, _, topo, _) in convergence(text, 1.0) {
            assert!(topo.is_closed_manifold(), "{name} at {r}: {topo:?}");
        }
    }
}

#[test]
fn meshes_face_outwards() {
    // A closed mesh facing inwards has negative volume.
    for (name, text, _) in shapes() {
        let s = solid(text);
        for r in [16, 64] {
            let mesh = mesh_solid(&s, r).expect("mesh");
            assert!(mesh_volume(mesh.triangle_points()) > 0.0, "{name}");
            // And every triangle faces the way the surface it stands for does.
            assert_eq!(flipped_triangles(&s, &mesh), 0, "{name} at {r}");
        }
    }
}

#[test]
fn sphere_vertices_lie_near_the_sphere() {
    let s = solid("sphere(r = 1);");
    for r in RESOLUTIONS {
        let mesh = mesh_solid(&s, r).expect("mesh");
        let h = mesh.stats.cell_size;
        let worst = mesh.vertices.iter().map(|v| (v.length() - 1.0).abs()).fold(0.0, f64::max);
        println!("sphere R {r}: farthest vertex {:.3e} cells from the surface", worst / h);
        // The QEF puts vertices on tangent planes: off by about h²/2 at most.
        assert!(worst <= 0.5 * h * h + 1e-12, "R {r}: a vertex {worst:e} from the sphere (cell {h:e})");
    }
}

#[test]
fn vertices_lie_within_a_cell_of_the_surface() {
    let dirs = directions();
    for (name, text, _) in shapes() {
        let s = solid(text);
        for r in [16, 64] {
            let mesh = mesh_solid(&s, r).expect("mesh");
            let h = mesh.stats.cell_size;
            let worst =
                mesh.vertices.iter().map(|&v| surface_distance_above(&s, v, &dirs)).fold(0.0, f64::max);
            println!("{name:<20} R {r:>3}: farthest vertex at most {:.3} cells off", worst / h);
            assert!(worst <= h, "{name} R {r}: a vertex up to {worst:e} from the surface (cell {h:e})");
        }
    }
}

#[test]
fn boxes_are_reproduced_exactly() {
    // At 16 the box's sides are whole numbers of cells, at 13 they are not:
    // the QEF puts the corners exactly where they are in both.
    let (lo, size) = (DVec3::new(0.3, -1.7, 2.1), DVec3::new(2.0, 1.0, 0.5));
    let hi = lo + size;
    let s = solid("translate([0.3, -1.7, 2.1]) cube([2, 1, 0.5]);");
    let scale = hi.abs().max_element();
    for r in [16, 13, 64] {
        let mesh = mesh_solid(&s, r).expect("mesh");
        let v = mesh_volume(mesh.triangle_points());
        assert!((v - 1.0).abs() <= 1e-9, "R {r}: volume {v}");
        for v in &mesh.vertices {
            let inside = v.cmpge(lo - 1e-12 * scale).all() && v.cmple(hi + 1e-12 * scale).all();
            let on_face = (*v - lo).abs().min_element().min((*v - hi).abs().min_element()) <= 1e-12 * scale;
            assert!(inside && on_face, "R {r}: vertex {v} is off the box");
        }
        for k in 0..8 {
            let c = DVec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            );
            let near = mesh.vertices.iter().map(|v| v.distance(c)).fold(f64::INFINITY, f64::min);
            assert!(near <= 1e-12 * scale, "R {r}: no vertex at corner {c} (nearest {near:e})");
        }
        assert!(topology(&mesh).is_closed_manifold(), "R {r}");
    }
}

#[test]
fn faces_on_corner_planes_are_exact() {
    // The notch's faces lie exactly on planes of grid corners at 16
    // (corners at odd multiples of 1/16): corners on the surface are
    // decided by the half-open spans, and the QEF still finds every corner.
    let s = solid("difference() { cube(2); translate([0.9375, 0.9375, 0.9375]) cube(2); }");
    let mesh = mesh_solid(&s, 16).expect("mesh");
    let v = mesh_volume(mesh.triangle_points());
    let exact = 8.0 - 1.0625f64.powi(3);
    assert!((v - exact).abs() <= 1e-9 * exact, "{v} vs {exact}");
    assert!(topology(&mesh).is_closed_manifold());
    assert_eq!(mesh.stats.inconsistent_edges, 0);
}

#[test]
fn far_from_the_origin_the_mesh_is_the_same() {
    let near = solid("rotate([10, 20, 30]) cube([1, 2, 3]);");
    let far = solid("translate([1e6, -1e6, 3e6]) rotate([10, 20, 30]) cube([1, 2, 3]);");
    let (a, b) = (mesh_solid(&near, 64).expect("mesh"), mesh_solid(&far, 64).expect("mesh"));
    assert_eq!(a.triangles.len(), b.triangles.len());
    let (va, vb) = (mesh_volume(a.triangle_points()), mesh_volume(b.triangle_points()));
    assert!((va - vb).abs() <= 1e-8 * va, "{va} vs {vb}");
    // A rotated box loses a little at edges no cell sees both faces of.
    assert!((va - 6.0).abs() <= 1e-3 * 6.0, "{va}");
    // Closed, and the same topology; near its acute sections (a plane
    // through a box corner cuts a sharp triangle) cells see two sheets, so
    // even this mesh has a few non-manifold edges (10 of them).
    let (ta, tb) = (topology(&a), topology(&b));
    println!("rotated box: {ta:?}, far from the origin: {tb:?}");
    assert_eq!(ta, tb);
    assert_eq!(tb.unmatched, 0);
    assert!(tb.shared <= 20, "{tb:?}");
}

#[test]
fn bad_resolutions_and_empty_solids_are_errors() {
    let s = solid("sphere(r = 1);");
    for r in [0, 1, 2049] {
        let e = mesh_solid(&s, r).expect_err("out of range").to_string();
        assert!(e.contains("resolution") && e.contains(&r.to_string()), "{e}");
    }
    assert!(mesh_solid(&s, 2).is_ok());
    let empty = solid("intersection() { sphere(r = 1); translate([5, 0, 0]) sphere(r = 1); }");
    let e = mesh_solid(&empty, 16).expect_err("empty").to_string();
    assert!(e.contains("empty"), "{e}");
}

#[test]
fn csg_scenes_mesh_closed() {
    // The CAD-like scenes: closed always; how often not manifold, measured.
    for name in ["bench1.scad", "bracket.scad"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("csg-scenes").join(name);
        let s = load_solid(&path).expect("load");
        for r in [32, 128] {
            let mesh = mesh_solid(&s, r).expect("mesh");
            let topo = topology(&mesh);
            println!(
                "{name} R {r}: {} triangles, {} flipped, {} inconsistent edges, {} clamped, {topo:?}",
                mesh.triangles.len(),
                flipped_triangles(&s, &mesh),
                mesh.stats.inconsistent_edges,
                mesh.stats.clamped
            );
            assert_eq!(topo.unmatched, 0, "{name} R {r}: {topo:?}");
            assert!(mesh_volume(mesh.triangle_points()) > 0.0);
        }
    }
}

/// Volume error and time against `Solid::volume` on the CAD-like scenes.
/// Run with `cargo test --release --test export_mesh -- --ignored --nocapture`.
#[test]
#[ignore = "a measurement, printed as a table"]
fn resolution_table() {
    for name in ["bench1.scad", "bracket.scad"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("csg-scenes").join(name);
        let s = load_solid(&path).expect("load");
        let exact = s.volume(1e-6);
        println!("{name}: volume {} ± {:.1e} ({:.2} s)", exact.volume, exact.error_bound, exact.seconds);
        println!(
            "| resolution | triangles | volume rel. error (signed) | seconds | non-manifold edges | pinched vertices | flipped triangles |"
        );
        println!("|---:|---:|---:|---:|---:|---:|---:|");
        for r in [16, 32, 64, 128, 256] {
            let mesh = mesh_solid(&s, r).expect("mesh");
            let v = mesh_volume(mesh.triangle_points());
            let topo = topology(&mesh);
            println!(
                "| {r} | {} | {:+.2e} | {:.3} | {} | {} | {} |",
                mesh.triangles.len(),
                (v - exact.volume) / exact.volume,
                mesh.stats.seconds,
                topo.shared,
                topo.pinched,
                flipped_triangles(&s, &mesh)
            );
        }
    }
}

// The command line.

/// A fresh directory for one test, removed when the test ends.
struct Dir(PathBuf);

impl Dir {
    fn new(test: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("raycsg-mesh-{}-{test}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create the test directory");
        Self(dir)
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn run(dir: &Dir, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_raycsg")).args(args).current_dir(&dir.0).output().expect("run raycsg")
}

/// The triangles of a binary STL, after checking its size against its
/// count, and each stored normal against the triangle's winding.
fn read_stl(bytes: &[u8]) -> Vec<[DVec3; 3]> {
    assert!(bytes.len() >= 84, "{} bytes", bytes.len());
    assert!(!bytes.starts_with(b"solid"), "a binary STL must not look like an ASCII one");
    let n = u32::from_le_bytes(bytes[80..84].try_into().expect("4 bytes")) as usize;
    assert_eq!(bytes.len(), 84 + 50 * n, "{n} triangles");
    let f = |at: usize| f64::from(f32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes")));
    let vec = |at: usize| DVec3::new(f(at), f(at + 4), f(at + 8));
    (0..n)
        .map(|t| {
            let base = 84 + 50 * t;
            let [a, b, c] = [1, 2, 3].map(|k| vec(base + 12 * k));
            let winding = (b - a).cross(c - a);
            if winding.length() > 1e-9 {
                assert!(vec(base).dot(winding) > 0.0, "triangle {t}: the normal disagrees with the winding");
            }
            [a, b, c]
        })
        .collect()
}

#[test]
fn cli_writes_a_binary_stl() {
    let dir = Dir::new("writes");
    std::fs::write(dir.0.join("ball.scad"), "sphere(r = 2);").expect("write the model");
    let out = run(&dir, &["export-mesh", "ball.scad", "--resolution", "24"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("ball.stl") && stdout.contains("triangles"), "{stdout}");
    let tris = read_stl(&std::fs::read(dir.0.join("ball.stl")).expect("the default output"));
    assert!(stdout.contains(&format!("{} triangles", tris.len())), "{stdout}");
    let v = mesh_volume(tris);
    let exact = 4.0 / 3.0 * PI * 8.0;
    assert!((v - exact).abs() < 0.01 * exact, "{v} vs {exact}");
    // -o names the file; no temporary file is left behind.
    let out = run(&dir, &["export-mesh", "ball.scad", "-o", "named.stl", "--resolution", "8"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    read_stl(&std::fs::read(dir.0.join("named.stl")).expect("the named output"));
    let names: Vec<String> = std::fs::read_dir(&dir.0)
        .expect("list")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
}

#[test]
fn cli_rejects_bad_input() {
    let dir = Dir::new("rejects");
    std::fs::write(dir.0.join("ball.scad"), "sphere(r = 2);").expect("write the model");
    for r in ["1", "4096"] {
        let out = run(&dir, &["export-mesh", "ball.scad", "--resolution", r]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "resolution {r}");
        assert!(stderr.contains("resolution") && stderr.contains(r), "{stderr}");
        assert!(!dir.0.join("ball.stl").exists());
    }
    let out = run(&dir, &["export-mesh", "missing.scad"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr.contains("missing.scad"), "{stderr}");
    std::fs::write(dir.0.join("empty.scad"), "intersection() { sphere(1); translate([5, 0, 0]) sphere(1); }")
        .expect("write the model");
    let out = run(&dir, &["export-mesh", "empty.scad"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("empty"));
    assert!(!dir.0.join("empty.stl").exists());
    std::fs::write(dir.0.join("bad.scad"), "sphere(r = );").expect("write the model");
    let out = run(&dir, &["export-mesh", "bad.scad"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.scad"));
}
