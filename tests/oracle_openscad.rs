//! raycsg against OpenSCAD (CGAL's exact Nef polyhedra), through raycsg's
//! own OpenSCAD export.
//!
//! For a subset of the committed oracle corpus (`tests/fixtures/
//! oracle_volumes.json`) chosen for its hard cases (coincident faces,
//! flush cuts, a shared face, a thin shell, apexes, shears), each tree is
//! written with [`raycsg::export::scad::to_scad`] at several `$fn`, meshed
//! by `openscad` as binary STL, and compared with raycsg:
//!
//! - the volume: raycsg's `Solid::volume` with its error bound against the
//!   mesh volumes at `$fn` = 32, 64 and 128, extrapolated in 1/n²;
//! - the class of random points far enough from every leaf surface for
//!   the 128-segment mesh to decide, against its winding number.
//!
//! This checks the exporter as well as the kernel: a transform written
//! wrongly, a primitive's parameters swapped or a boolean's operands
//! reordered would show as a volume or a class that disagrees.
//!
//! Needs `openscad` (2021.01 is what CI installs); skipped, saying why,
//! without it:
//!
//! ```text
//! cargo test --release --test oracle_openscad -- --ignored
//! ```

#[path = "oracle/support.rs"]
mod support;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use raycsg::csg::Solid;
use raycsg::export::scad::to_scad;
use raycsg::query::Class;
use serde_json::Value;
use support::{Mesh, SplitMix, class_is_certain, json_model, points_in};

/// The corpus trees compared: the hard cases and a few smooth ones.
const TREES: [&str; 12] = [
    "cone_apex_up",
    "ellipsoid",
    "difference_box_sphere",
    "steinmetz_triple",
    "sheared_box_minus_sphere",
    "coincident_faces",
    "flush_notch",
    "flush_cut_cylinder",
    "union_sharing_a_face",
    "thin_shell_1e-3",
    "countersink",
    "csg_logo",
];

/// The `$fn` of the meshes, each twice the last: the volume is
/// extrapolated from the last two, its error estimated from the first two.
/// Modest, since CGAL's booleans are slow (the thin shell takes 14 s at
/// 128, the whole test about a minute and a half on two cores).
const FN: [u32; 3] = [32, 64, 128];

/// The relative tolerance raycsg's volume is asked for.
const VOLUME_REL_TOL: f64 = 1e-6;

/// Points drawn per tree, classified on the finest mesh.
const POINTS_PER_TREE: usize = 48;

/// The least disagreement allowed, relative to the volume, whatever the
/// extrapolation's estimate says.
///
/// Reason: the estimate vanishes for trees of boxes (every mesh is exact)
/// and can pass through zero where two primitives' errors cancel. The
/// residual 1/n⁴ term is then what is left; at (64, 128) it is about 2e-5
/// of a unit sphere (8.6e-8 at (256, 512), measured, times 4⁴), but in
/// that case the estimate, from (32, 64), is about fifteen times the
/// residual and covers it. 1e-6 is for the polyhedral trees, where CGAL's
/// arithmetic is exact and only the STL's rounding (counted separately)
/// moves the volume.
const EXTRAPOLATION_REL_FLOOR: f64 = 1e-6;

/// A binary STL stores each coordinate as float32: rounded by at most
/// this fraction of its magnitude.
const F32_REL: f64 = f32::EPSILON as f64 / 2.0;

/// How far the STL's rounding can move each vertex, and so the surface:
/// `F32_REL` of the largest coordinate on each of three axes.
fn stl_rounding(mesh: &Mesh) -> f64 {
    3f64.sqrt() * F32_REL * mesh.max_coordinate()
}

fn corpus() -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/oracle_volumes.json");
    let text = std::fs::read_to_string(&path).expect("tests/fixtures/oracle_volumes.json is committed");
    serde_json::from_str(&text).expect("the corpus is JSON")
}

/// A directory for this run's files, removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new() -> Self {
        let dir = std::env::temp_dir().join(format!("raycsg-oracle-openscad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("a scratch directory");
        Self(dir)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The model's OpenSCAD source, with `$fn` set to `segments`.
///
/// # Panics
/// If the exporter no longer writes a `$fn` line of its own.
fn scad_at(text: &str, segments: u32) -> String {
    let line = text.lines().find(|l| l.starts_with("$fn = ")).expect("the exporter sets $fn");
    text.replacen(line, &format!("$fn = {segments};"), 1)
}

/// OpenSCAD's mesh of `scad`, and the seconds it took.
fn openscad_mesh(dir: &Path, stem: &str, scad: &str) -> Result<(Mesh, f64), String> {
    let (src, out) = (dir.join(format!("{stem}.scad")), dir.join(format!("{stem}.stl")));
    std::fs::write(&src, scad).map_err(|e| format!("writing {}: {e}", src.display()))?;
    let start = Instant::now();
    let o = Command::new("openscad")
        .args(["--export-format", "binstl", "-o"])
        .arg(&out)
        .arg(&src)
        .output()
        .map_err(|e| format!("running openscad: {e}"))?;
    let seconds = start.elapsed().as_secs_f64();
    if !o.status.success() {
        return Err(format!("openscad failed ({}): {}", o.status, String::from_utf8_lossy(&o.stderr).trim()));
    }
    let bytes = std::fs::read(&out).map_err(|e| format!("reading {}: {e}", out.display()))?;
    Ok((Mesh::from_binary_stl(&bytes)?, seconds))
}

/// What one tree gave.
struct Outcome {
    report: String,
    rel_diff: f64,
    checked: usize,
    skipped: usize,
    openscad_seconds: f64,
    failures: Vec<String>,
}

fn compare(dir: &Path, name: &str, tree: &Value) -> Result<Outcome, String> {
    let model = json_model(tree);
    let s = Solid::build(&model).map_err(|e| format!("{name}: build failed: {e}"))?;
    let text = to_scad(&model);
    let mut meshes = Vec::new();
    let mut openscad_seconds = 0.0;
    for n in FN {
        let (mesh, seconds) = openscad_mesh(dir, &format!("{name}-{n}"), &scad_at(&text, n))
            .map_err(|e| format!("{name} at $fn = {n}: {e}"))?;
        openscad_seconds += seconds;
        meshes.push(mesh);
    }
    let volumes: Vec<f64> = meshes.iter().map(Mesh::volume).collect();
    let richardson = |coarse: f64, fine: f64| (4.0 * fine - coarse) / 3.0;
    let best = richardson(volumes[1], volumes[2]);
    let est = (best - richardson(volumes[0], volumes[1])).abs();
    // Each mesh's volume moves by at most its area times the rounding of
    // its vertices; the extrapolation weighs them by 4/3 and 1/3.
    let rounding: Vec<f64> = meshes.iter().map(|m| m.area() * stl_rounding(m)).collect();
    let rounding = (4.0 * rounding[2] + rounding[1]) / 3.0;
    let v = s.volume(VOLUME_REL_TOL);
    let allowed = v.error_bound + est + rounding + EXTRAPOLATION_REL_FLOOR * best.abs();
    let diff = (v.volume - best).abs();
    let mut failures = Vec::new();
    let agree = diff <= allowed; // false for a NaN
    if !agree {
        failures.push(format!(
            "{name}: raycsg {} ± {:e}, OpenSCAD {best} ± {est:e} (+ {rounding:e} rounding; V($fn) = {volumes:?}): \
             differ by {diff:e} > {allowed:e}\n{}",
            v.volume,
            v.error_bound,
            scad_at(&text, FN[2])
        ));
    }
    let finest = &meshes[2];
    let extra = stl_rounding(finest);
    let (mut checked, mut skipped) = (0, 0);
    for p in points_in(&s, &mut SplitMix::from_name(name), POINTS_PER_TREE) {
        if !class_is_certain(&s, p, f64::from(FN[2]), extra) {
            skipped += 1;
            continue;
        }
        checked += 1;
        let w = finest.winding_number(p);
        let expected = if w > 0.5 { Class::In } else { Class::Out };
        let got = s.classify(p);
        if got != expected {
            failures.push(format!(
                "{name}: {p} is {got:?} in raycsg, {expected:?} in OpenSCAD's mesh (winding {w})"
            ));
        }
    }
    let report = format!(
        "{name:<26} {:>20.13e} {:>9.2e} {best:>20.13e} {est:>9.2e} {rounding:>9.2e} {:>9.2e} {:>9.2e} {:>6.1} {:>6.1}",
        v.volume,
        v.error_bound,
        diff / best.abs(),
        allowed / best.abs(),
        v.seconds,
        openscad_seconds
    );
    Ok(Outcome { report, rel_diff: diff / best.abs(), checked, skipped, openscad_seconds, failures })
}

#[test]
#[ignore = "needs openscad; run with -- --ignored"]
fn corpus_agrees_with_openscad() {
    if let Some(why) = support::openscad_missing() {
        println!("skipped: {why} (apt-get install openscad)");
        return;
    }
    let start = Instant::now();
    let corpus = corpus();
    let entries: Vec<(&str, &Value)> = TREES
        .iter()
        .map(|&name| {
            let e = corpus["trees"]
                .as_array()
                .expect("a list of trees")
                .iter()
                .find(|e| e["name"] == name)
                .unwrap_or_else(|| panic!("{name} is not in the corpus"));
            (name, &e["tree"])
        })
        .collect();
    let scratch = Scratch::new();
    // Two workers: one tree's OpenSCAD runs while another's volume is
    // integrated.
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Outcome, String>>>> =
        Mutex::new((0..entries.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..2 {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&(name, tree)) = entries.get(i) else { break };
                    let r = compare(&scratch.0, name, tree);
                    results.lock().expect("no worker panics holding it")[i] = Some(r);
                }
            });
        }
    });
    println!(
        "{:<26} {:>20} {:>9} {:>20} {:>9} {:>9} {:>9} {:>9} {:>6} {:>6}",
        "tree", "raycsg", "± bound", "OpenSCAD ∞", "± est", "rounding", "rel diff", "allowed", "s", "scad s"
    );
    let (mut failures, mut checked, mut skipped, mut max_rel, mut scad_seconds) =
        (Vec::new(), 0, 0, 0f64, 0.0);
    for r in results.into_inner().expect("no worker panicked") {
        match r.expect("every tree was compared") {
            Ok(o) => {
                println!("{}", o.report);
                checked += o.checked;
                skipped += o.skipped;
                max_rel = max_rel.max(o.rel_diff);
                scad_seconds += o.openscad_seconds;
                failures.extend(o.failures);
            }
            Err(e) => failures.push(e),
        }
    }
    println!(
        "{} trees in {:.1} s (OpenSCAD {scad_seconds:.1} s); largest volume difference {max_rel:.2e} of the volume; \
         {checked} points compared, {skipped} too near a surface for the mesh to decide",
        entries.len(),
        start.elapsed().as_secs_f64()
    );
    assert!(failures.is_empty(), "raycsg and OpenSCAD disagree:\n{}", failures.join("\n"));
    assert!(checked > 10 * entries.len(), "too few points far enough from surfaces: {checked}");
}
