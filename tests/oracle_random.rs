//! Random CSG trees against manifold3d.
//!
//! Trees of every primitive (spheres, boxes, cylinders, frustums and cones
//! with an apex at either end) under unions, intersections and
//! differences of two or three operands, up to six levels deep, each node
//! placed by a random affine map (non-uniform scale, mirror, rotation,
//! translation), are drawn from a bounded domain of good numbers: sizes
//! 0.2 to 2, leaf scales 0.5 to 2, translations within 0.8 of the parent's
//! origin (0.3 for booleans), so that every subtree sits near its parent's
//! origin and the operands of an intersection usually overlap.
//!
//! Each tree goes to manifold3d as the JSON tree of
//! `tests/oracle/manifold_oracle.py`, through one long-running
//! `tests/oracle/oracle_server.py`. Checked:
//!
//! - the volume: raycsg's `Solid::volume` with its error bound against
//!   manifold3d's mesh volumes at 128, 256 and 512 circular segments,
//!   extrapolated in 1/n² as `tests/oracle/make_fixtures.py` does;
//! - the class of random points in the solid's box whose answer the
//!   256-segment mesh must give (far enough from every leaf surface, see
//!   `support::class_is_certain`), against the mesh's winding number.
//!
//! Needs python3 with manifold3d and numpy; skipped, saying why, without
//! them:
//!
//! ```text
//! cargo test --release --test oracle_random -- --ignored --nocapture
//! PROPTEST_CASES=200 cargo test --release --test oracle_random -- --ignored
//! ```
//!
//! Every tree is checked and every disagreement reported with the tree's
//! JSON; one saved to a file is checked alone with
//! `RAYCSG_ORACLE_TREE=file.json` (a tree, or `{"trees": [{"tree": ..},
//! ..]}` such as `tests/fixtures/oracle_random_disagreements.json`, the
//! trees this test found raycsg's volume bound too small for).

mod common;
#[path = "oracle/support.rs"]
mod support;

use std::cell::RefCell;
use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, ChildStdout};
use std::time::Instant;

use common::{Tree, leaf_placement, node_placement, op, shape};
use proptest::strategy::Strategy;
use proptest::test_runner::{Config, RngSeed, TestRunner};
use raycsg::csg::Solid;
use raycsg::model::Model;
use raycsg::query::Class;
use serde_json::{Value, json};
use support::{SplitMix, class_is_certain, json_model, model_json, points_in, same_tree};

/// Trees checked when `PROPTEST_CASES` does not say otherwise.
const CASES: u32 = 24;

/// The proptest seed, fixed so that a failure repeats.
const SEED: u64 = 0x0A11_CE5E_ED00_0001;

/// The relative tolerance raycsg's volume is asked for (its error bound,
/// not this, is what the comparison allows).
const VOLUME_REL_TOL: f64 = 1e-5;

/// The mesh counts of the extrapolation: (4 V(512) − V(256)) / 3, with the
/// distance from (4 V(256) − V(128)) / 3 as its error estimate.
const SEGMENTS: [u32; 3] = [128, 256, 512];

/// The mesh the points are classified on.
const CONTAINS_SEGMENTS: u32 = 256;

/// Points drawn per tree.
const POINTS_PER_TREE: usize = 40;

/// The least disagreement allowed, relative to the volume, whatever the
/// extrapolation's estimate says.
///
/// Reason (as in `tests/oracle.rs`): the estimate can vanish by accident,
/// exactly for trees of boxes (every V(n) equal) and where two primitives'
/// errors cancel. What is left after extrapolation is the 1/n⁴ term, about
/// 1e-7 of a unit sphere's volume at (256, 512), and manifold3d's rounding,
/// about 1e-14. 1e-6 is ten times that and a hundred times below the raw
/// tessellation error at 512 segments, so a missing or doubled piece of
/// the solid cannot hide under it.
const EXTRAPOLATION_REL_FLOOR: f64 = 1e-6;

/// The least disagreement allowed, relative to the volume of the box
/// around the tree's leaves, for results that are nearly or exactly empty
/// (where a relative floor is no floor).
///
/// Reason: manifold3d's booleans are exact on the meshes, so the only
/// volume an empty result can gain is rounding of vertex positions, about
/// 1e-15 of the box per vertex; 1e-9 is far above it and far below any
/// solid piece the domain can make (sizes are at least 0.2·0.5³ of a box
/// at most ten units across).
const EMPTY_REL_FLOOR: f64 = 1e-9;

/// The most leaves a tree may have: raycsg's volume takes about a second
/// per leaf on these trees, and much more now and then (13 leaves once
/// took 50 s of CPU).
const MAX_LEAVES: usize = 8;

fn leaf_count(tree: &Tree) -> usize {
    let mut stack = vec![tree];
    let mut n = 0;
    while let Some(t) = stack.pop() {
        match t {
            Tree::Leaf(..) => n += 1,
            Tree::Bool(_, kids, _) => stack.extend(kids),
        }
    }
    n
}

/// A random tree: leaves of every primitive kind under booleans of two or
/// three operands, at most six levels deep (five of booleans over leaves)
/// and [`MAX_LEAVES`] leaves.
fn random_tree() -> impl Strategy<Value = Tree> {
    let leaf = (shape(), leaf_placement()).prop_map(|(s, p)| Tree::Leaf(s, p));
    leaf.prop_recursive(5, 16, 3, |inner| {
        (op(), proptest::collection::vec(inner, 2..=3), node_placement())
            .prop_map(|(op, kids, at)| Tree::Bool(op, kids, at))
    })
    .prop_filter("too many leaves", |t| leaf_count(t) <= MAX_LEAVES)
}

// ---------------------------------------------------------------------------
// The oracle process
// ---------------------------------------------------------------------------

/// A running `oracle_server.py`: a request is written, and its answer read
/// later, so that raycsg integrates while manifold3d meshes.
struct Oracle {
    child: Child,
    to: ChildStdin,
    from: BufReader<ChildStdout>,
    /// A request whose answer has not been read (a case that failed between
    /// the two leaves it there).
    pending: bool,
}

impl Oracle {
    fn start() -> Self {
        let mut child = support::spawn_oracle("oracle_server.py");
        let to = child.stdin.take().expect("piped");
        let from = BufReader::new(child.stdout.take().expect("piped"));
        Self { child, to, from, pending: false }
    }

    fn send(&mut self, request: &Value) {
        if self.pending {
            let _ = self.receive();
        }
        let mut line = serde_json::to_vec(request).expect("serializable");
        line.push(b'\n');
        self.to.write_all(&line).and_then(|()| self.to.flush()).expect("the oracle reads its input");
        self.pending = true;
    }

    fn receive(&mut self) -> Result<Value, String> {
        self.pending = false;
        let mut line = String::new();
        match self.from.read_line(&mut line) {
            Ok(0) => return Err("the oracle exited".into()),
            Err(e) => return Err(format!("reading the oracle: {e}")),
            Ok(_) => {}
        }
        let v: Value = serde_json::from_str(&line).map_err(|e| format!("the oracle wrote {line:?}: {e}"))?;
        match v.get("error") {
            Some(e) => Err(format!("the oracle failed: {}", e.as_str().unwrap_or_default())),
            None => Ok(v),
        }
    }
}

impl Drop for Oracle {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

// ---------------------------------------------------------------------------
// One tree
// ---------------------------------------------------------------------------

/// Totals over the run, for the report.
#[derive(Default)]
struct Stats {
    trees: usize,
    empty: usize,
    leaves: usize,
    max_depth: usize,
    max_rel_diff: f64,
    max_diff_over_allowed: f64,
    points_checked: usize,
    points_skipped: usize,
    points_wrong: usize,
    raycsg_seconds: f64,
    oracle_seconds: f64,
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// Checks one tree; a failure's message carries the tree's JSON.
fn check_tree(oracle: &mut Oracle, stats: &mut Stats, model: &Model) -> Result<(), String> {
    let json = model_json(model);
    let text = json.to_string();
    let s = Solid::build(model).map_err(|e| format!("build failed: {e}\ntree: {text}"))?;
    let mut rng = SplitMix::from_name(&text);
    let mut certain = Vec::new();
    let mut skipped = 0;
    for p in points_in(&s, &mut rng, POINTS_PER_TREE) {
        if class_is_certain(&s, p, f64::from(CONTAINS_SEGMENTS), 0.0) {
            certain.push(p);
        } else {
            skipped += 1;
        }
    }
    let points: Vec<[f64; 3]> = certain.iter().map(|p| p.to_array()).collect();
    oracle.send(&json!({
        "tree": json, "segments": SEGMENTS, "contains_segments": CONTAINS_SEGMENTS, "points": points,
    }));
    let v = s.volume(VOLUME_REL_TOL);
    let answer = oracle.receive().map_err(|e| format!("{e}\ntree: {text}"))?;
    let (mesh, est) = (num(&answer["extrapolated"]), num(&answer["estimate"]));
    let leaf_box = s.leaves().iter().map(|l| l.bounds).reduce(|a, b| a.union(&b));
    let box_volume = leaf_box.map_or(0.0, |b| (b.max - b.min).element_product());
    let allowed = v.error_bound + est + EXTRAPOLATION_REL_FLOOR * mesh.abs() + EMPTY_REL_FLOOR * box_volume;
    let diff = (v.volume - mesh).abs();
    stats.trees += 1;
    stats.leaves += s.leaves().len();
    stats.max_depth = stats.max_depth.max(s.model_depth());
    stats.empty += usize::from(mesh == 0.0);
    stats.raycsg_seconds += v.seconds;
    stats.oracle_seconds += num(&answer["seconds"]);
    if mesh != 0.0 {
        stats.max_rel_diff = stats.max_rel_diff.max(diff / mesh.abs());
    }
    stats.max_diff_over_allowed = stats.max_diff_over_allowed.max(diff / allowed);
    println!(
        "tree {:>3}: {:>2} leaves, depth {}, raycsg {:.12e} ± {:.1e} ({:.1} s), manifold3d {mesh:.12e} ± {est:.1e} ({:.1} s), \
         {} of {POINTS_PER_TREE} points",
        stats.trees,
        s.leaves().len(),
        s.model_depth(),
        v.volume,
        v.error_bound,
        v.seconds,
        num(&answer["seconds"]),
        certain.len()
    );
    let mut problems = Vec::new();
    let agree = diff <= allowed; // false for a NaN
    if !agree {
        problems.push(format!(
            "volumes disagree: raycsg {} ± {:e}, manifold3d {mesh} ± {est:e} (V(n) = {}): \
             differ by {diff:e} > {allowed:e}",
            v.volume, v.error_bound, answer["volumes"]
        ));
    }
    let winding = answer["winding"].as_array().cloned().unwrap_or_default();
    if winding.len() != certain.len() {
        problems.push(format!("{} winding numbers for {} points", winding.len(), certain.len()));
    }
    for (p, w) in certain.iter().zip(&winding) {
        let expected = if num(w) > 0.5 { Class::In } else { Class::Out };
        let got = s.classify(*p);
        if got != expected {
            stats.points_wrong += 1;
            problems.push(format!("  {p}: raycsg {got:?}, mesh {expected:?} (winding number {w})"));
        }
    }
    stats.points_checked += certain.len();
    stats.points_skipped += skipped;
    if problems.is_empty() { Ok(()) } else { Err(format!("{}\ntree: {text}", problems.join("\n"))) }
}

/// The trees in the JSON file `RAYCSG_ORACLE_TREE` names, if it names one:
/// one tree, or an object whose `"trees"` are entries each with a
/// `"tree"` (as in `tests/fixtures/oracle_random_disagreements.json`), to
/// check alone.
fn trees_from_env() -> Option<Vec<Model>> {
    let path = std::env::var_os("RAYCSG_ORACLE_TREE")?;
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    let v: Value = serde_json::from_str(&text).expect("RAYCSG_ORACLE_TREE holds JSON");
    Some(match v.get("trees").and_then(Value::as_array) {
        Some(entries) => entries.iter().map(|e| json_model(&e["tree"])).collect(),
        None => vec![json_model(&v)],
    })
}

/// The trees of `tests/fixtures/<name>`, a file such as
/// `oracle_random_disagreements.json`.
fn fixture_trees(name: &str) -> Vec<Value> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    let v: Value = serde_json::from_str(&text).expect("the fixture is JSON");
    v["trees"].as_array().expect("a list of trees").clone()
}

/// A tree this test found raycsg's volume bound too small for: still a
/// defect of the kernel, listed in `tests/fixtures/oracle_random_disagreements.json`
/// and reported, not failed, when the random trees meet it again; once it
/// agrees, the test fails until it is taken off the list.
fn is_known_defect(known: &[Value], model: &Model) -> bool {
    let json = model_json(model);
    known.iter().any(|e| same_tree(&e["tree"], &json))
}

/// Trees this test once found raycsg's volume bound too small for, each
/// against manifold3d's volume extrapolated from 128–512 segments: a sliver
/// of a frustum left by a cylinder that nearly covers it (raycsg said
/// 0.6853458 ± 2e-8 until the ends of each primitive's cross-section were
/// sampled in every row), and the tips of two small intersections whose
/// rows no hint met (0.0011104315 ± 5e-11 for 0.0011111094, until the rows
/// followed a trail of points found inside by a first pass).
#[test]
fn once_missed_volumes_stay_found() {
    let fixed = fixture_trees("oracle_random_fixed.json");
    for e in fixed {
        let model = json_model(&e["tree"]);
        let v = Solid::build(&model).expect("builds").volume(VOLUME_REL_TOL);
        let (mesh, est) = (num(&e["manifold_extrapolated"]), num(&e["manifold_estimate"]));
        let allowed = v.error_bound + est + EXTRAPOLATION_REL_FLOOR * mesh.abs();
        assert!(
            (v.volume - mesh).abs() <= allowed,
            "raycsg {} ± {:e}, manifold3d {mesh} ± {est:e}",
            v.volume,
            v.error_bound
        );
    }
}

#[test]
#[ignore = "needs python3 with manifold3d and numpy, and a few minutes; run with -- --ignored"]
fn random_trees_agree_with_manifold() {
    if let Some(why) = support::manifold_missing() {
        println!("skipped: {why} (pip install manifold3d numpy)");
        return;
    }
    let start = Instant::now();
    let oracle = RefCell::new(Oracle::start());
    let stats = RefCell::new(Stats::default());
    let failures = RefCell::new(Vec::new());
    let known_met = RefCell::new(Vec::new());
    let known = fixture_trees("oracle_random_disagreements.json");
    let from_env = std::env::var_os("RAYCSG_ORACLE_TREE").is_some();
    let check = |model: &Model| {
        let result = check_tree(&mut oracle.borrow_mut(), &mut stats.borrow_mut(), model);
        match (result, !from_env && is_known_defect(&known, model)) {
            (Err(e), true) => known_met.borrow_mut().push(e),
            (Err(e), false) => failures.borrow_mut().push(e),
            (Ok(()), true) => failures.borrow_mut().push(format!(
                "a known disagreement now agrees: take it off tests/fixtures/oracle_random_disagreements.json\ntree: {}",
                model_json(model)
            )),
            (Ok(()), false) => {}
        }
    };
    if let Some(models) = trees_from_env() {
        models.iter().for_each(check);
    } else {
        let cases = std::env::var("PROPTEST_CASES").ok().and_then(|c| c.parse().ok()).unwrap_or(CASES);
        let config =
            Config { cases, failure_persistence: None, rng_seed: RngSeed::Fixed(SEED), ..Config::default() };
        // Every tree is checked and every failure reported, rather than the
        // first one shrunk: each shrinking step costs seconds, and the
        // trees are small enough to read.
        TestRunner::new(config)
            .run(&random_tree(), |tree| {
                check(&tree.model());
                Ok(())
            })
            .expect("cases never fail: failures are gathered");
    }
    let st = stats.borrow();
    println!(
        "{} trees ({} leaves, deepest {} levels, {} empty in the mesh) in {:.1} s (raycsg volumes {:.1} s, manifold3d {:.1} s); \
         largest volume difference {:.2e} of the volume, {:.2} of the allowed; \
         {} points compared ({} disagree), {} too near a surface for the mesh to decide",
        st.trees,
        st.leaves,
        st.max_depth,
        st.empty,
        start.elapsed().as_secs_f64(),
        st.raycsg_seconds,
        st.oracle_seconds,
        st.max_rel_diff,
        st.max_diff_over_allowed,
        st.points_checked,
        st.points_wrong,
        st.points_skipped,
    );
    for e in known_met.borrow().iter() {
        println!("known defect, still present (tests/fixtures/oracle_random_disagreements.json):\n{e}\n");
    }
    let failures = failures.borrow();
    assert!(
        failures.is_empty(),
        "{} of {} trees disagree with manifold3d (check one alone with RAYCSG_ORACLE_TREE=file.json):\n\n{}",
        failures.len(),
        st.trees,
        failures.join("\n\n")
    );
    assert!(st.points_checked > 10 * st.trees, "too few points far enough from surfaces");
}
