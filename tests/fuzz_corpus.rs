//! Replays every input of every fuzz target's corpus (`fuzz/corpus/<target>/`)
//! and every pinned crash (`tests/regressions/`) through the same bodies the
//! fuzzer runs, so that `cargo test` exercises the targets without a fuzzer.

use std::path::{Path, PathBuf};

use raycsg::fuzzing;

/// The files of a directory, sorted; none if it does not exist.
fn files(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut out: Vec<PathBuf> = entries
        .map(|e| e.expect("a readable directory entry").path())
        .filter(|p| p.is_file() && !p.file_name().is_some_and(|n| n.to_string_lossy().starts_with('.')))
        .collect();
    out.sort();
    out
}

/// Runs `target` on every file of `fuzz/corpus/<name>/` and returns how many.
fn replay(name: &str, target: fn(&[u8])) -> usize {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus").join(name);
    let inputs = files(&dir);
    for path in &inputs {
        let data = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        // Name the input before running it, so a failure says which one.
        eprintln!("{}", path.display());
        target(&data);
    }
    inputs.len()
}

#[test]
fn scad_corpus() {
    assert!(replay("scad", fuzzing::scad) >= 4, "the scad corpus has its seeds");
}

#[test]
fn ron_corpus() {
    assert!(replay("ron", fuzzing::ron) >= 4, "the ron corpus has its seeds");
}

#[test]
fn classify_corpus() {
    assert!(replay("classify", fuzzing::classify) >= 8, "the classify corpus has its seeds");
}

#[test]
fn mesh_corpus() {
    assert!(replay("mesh", fuzzing::mesh) >= 12, "the mesh corpus has its seeds");
}

#[test]
fn spans_corpus() {
    assert!(replay("spans", fuzzing::spans) >= 4, "the spans corpus has its seeds");
}

/// Pinned crash inputs of bugs still open: each has its own ignored test
/// below, and `regressions` skips it until the bug is fixed.
const OPEN: &[&str] = &[];

fn regression(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/regressions").join(name)
}

/// Runs one pinned input through the target its extension names: `.scad`
/// and `.csg` the OpenSCAD reader, `.ron` the RON reader, `.bin` `classify`,
/// `.mesh` the mesh readers (selector byte first, see `fuzzing::mesh`).
fn replay_regression(path: &Path) {
    let data = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    eprintln!("{}", path.display());
    match path.extension().and_then(|e| e.to_str()) {
        Some("scad" | "csg") => fuzzing::scad(&data),
        Some("ron") => fuzzing::ron(&data),
        Some("bin") => fuzzing::classify(&data),
        Some("mesh") => fuzzing::mesh(&data),
        _ => {
            panic!("{}: unknown regression kind (expected .scad, .csg, .ron, .bin or .mesh)", path.display())
        }
    }
}

/// Every pinned crash input of a fixed bug (`tests/regressions/`).
#[test]
fn regressions() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/regressions");
    for path in files(&dir) {
        let open = path.file_name().and_then(|n| n.to_str()).is_some_and(|n| OPEN.contains(&n));
        if !open {
            replay_regression(&path);
        }
    }
    for name in OPEN {
        assert!(regression(name).is_file(), "{name} is listed as open but missing");
    }
}

/// Regression (fixed), found by `classify`: the midpoint of a ray's span through a ball lies on
/// the corner where two subtracted boxes touch, and classifies as `out`.
///
/// The minimal case: a ball less two boxes that share only the z axis,
/// one in the octant (+x, −y, +z), one in (−x, +y, ±z). The origin lies on
/// the boundary of the result, so it is `on`; but each of the three axis
/// rays through it lies in faces of both boxes, whose closed spans fuse
/// across the origin, so every ray votes "outside" and no span end is near.
/// A point 1e-12 away along (1, 1, 1) classifies as `on`.
#[test]
fn classify_point_where_two_cutter_boxes_meet() {
    use glam::DVec3;
    use raycsg::csg::Solid;
    use raycsg::load::{Format, parse_model};
    use raycsg::query::Class;

    let text = "difference() {
        sphere(2);
        translate([0, -1, 0]) cube(1);
        translate([-1, 0, -1]) cube([1, 1, 2]);
    }";
    let solid = Solid::build(&parse_model("edge.scad", text, Format::Scad).expect("parses")).expect("builds");
    assert_eq!(solid.classify(DVec3::splat(1e-12)), Class::On);
    assert_eq!(solid.classify(DVec3::splat(0.5)), Class::In);
    assert_eq!(solid.classify(DVec3::new(0.5, -0.5, 0.5)), Class::Out);
    assert_eq!(solid.classify(DVec3::ZERO), Class::On, "the origin is on the boundary");
    replay_regression(&regression("classify_point_where_two_cutter_boxes_meet.bin"));
}

/// Regression (fixed), found while writing `mesh`: every crossing of a
/// mesh was flagged the wrong way round (`Shear::cross` returned
/// `enters = su < 0` where a positive edge sign means the facet faces the
/// ray). Winding numbers came out negated, which left "winding not zero"
/// unchanged, but the tie-break in `TriMesh::spans` ("entries before exits
/// at equal t: touching pieces stay joined") then put exits first: two
/// cubes sharing a face gave two spans meeting at the face instead of one.
/// The pinned input is that pair (OFF, non-manifold allowed).
#[test]
fn mesh_crossings_flag_entries_as_exits() {
    use glam::DVec3;
    use raycsg::mesh::from_soup;
    use raycsg::mesh::read::parse_off;
    use raycsg::mesh::trimesh::Crossing;

    let path = regression("mesh_crossings_flag_entries_as_exits.mesh");
    let data = std::fs::read(&path).expect("the pinned input");
    let text = std::str::from_utf8(&data[1..]).expect("OFF text");
    let m = from_soup(&parse_off(text, "pair.off").expect("reads"), true, "pair.off").expect("builds");
    let (o, d) = (DVec3::new(-1.0, 0.25, 0.625), DVec3::X);
    let mut xs: Vec<Crossing> = Vec::new();
    m.crossings(o, d, &mut xs);
    xs.sort_by(|a, b| a.t.total_cmp(&b.t));
    assert_eq!(xs.iter().map(|x| x.t).collect::<Vec<_>>(), vec![1.0, 2.0, 2.0, 3.0]);
    for x in &xs {
        assert_eq!(x.enters, m.normal(x.tri).dot(d) < 0.0, "{x:?} against the normal {}", m.normal(x.tri));
    }
    let mut spans = smallvec::SmallVec::new();
    m.spans(o, d, &mut spans);
    assert_eq!(spans.iter().map(|s| (s.t0, s.t1)).collect::<Vec<_>>(), vec![(1.0, 3.0)], "{spans:?}");
    replay_regression(&path);
}

/// The generator of `classify` writes models both readers accept, and the
/// checks run: an all-zero input is a sphere of radius 1/4 and one ray.
#[test]
fn classify_smallest_input() {
    fuzzing::classify(&[]);
    fuzzing::classify(&[0; 64]);
}
